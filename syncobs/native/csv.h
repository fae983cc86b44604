/* syncobs native core: the measurement file of docs/design.md §8 (CSV), read with validation and written.
 *
 * The format: comma-separated, one header line (line 1), SI units. Columns by name, any order:
 *   t                        required; strictly increasing and uniformly sampled
 *   F | F1 … Fr              required, r >= 1 (F when present, else every F<digits>, sorted by number)
 *   chi | chi1 … chim        required, m >= 1, values 0 or 1 (chi when present, else every chi<digits>)
 *   q1 … qn, u1 … un         optional, both or neither (n = number of q<digits> columns)
 *   collisions | collisions1 … collisionsm      optional, one per contact (suffix of its chi column):
 *                            a non-decreasing whole number >= 0, the contact onsets up to t
 *   t_collision | t_collision1 … t_collisionm   optional, one per contact: the time of the latest onset
 *                            at or before t (<= t + 1e-9 max(|t|, 1)), non-decreasing
 * Other columns are ignored (but their values must be finite numbers, as in every column).
 * After the header, lines that are empty or white, or whose first non-blank character is '#', are
 * skipped, and a '#' ends a data line (a trailing comment, as numpy.loadtxt allows). Line numbers in
 * messages are physical line numbers of the file. \n and \r\n line ends; the last line may lack one;
 * values may have surrounding blanks. A UTF-8 byte order mark before the header is skipped.
 *
 * Numbers follow Python's float() grammar for decimals (no underscores, no hex): [+-]digits[.digits]
 * [e[+-]digits], [+-].digits…, and inf/infinity/nan (parsed, then refused as not finite). The value is
 * the correctly rounded double (as strtod gives it in the "C" locale), so a %.17g round trip is exact;
 * a host that calls setlocale (a decimal comma) changes neither what is read nor what is written.
 *
 * Paths are UTF-8 (on Windows converted for _wfopen / MoveFileExW). No global or static mutable
 * state: the functions may run concurrently on different files.
 */
#ifndef SYNCOBS_CSV_H
#define SYNCOBS_CSV_H

#include <stddef.h>
#include <stdint.h>

#include "so_prefix.h"

#ifndef SO_CSV_API
#if defined(SO_API)
#define SO_CSV_API SO_API
#elif !defined(SO_EXPORT_API)
#define SO_CSV_API
#elif defined(_WIN32)
#define SO_CSV_API __declspec(dllexport)
#else
#define SO_CSV_API __attribute__((visibility("default")))
#endif
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes of so_csv_read and so_csv_write. */
enum {
    SO_CSV_OK = 0,
    SO_CSV_ENOFILE = 1,   /* the file cannot be opened (or is a directory) */
    SO_CSV_EFORMAT = 2,   /* the file is not a valid measurement: header, value, time, chi, collisions */
    SO_CSV_EIO = 3,       /* a read or write error, or the final rename failed */
    SO_CSV_ENOMEM = 4,    /* out of memory */
    SO_CSV_EINVAL = 5     /* bad arguments (NULL pointers, inconsistent measurement to write) */
};

typedef struct {
    int64_t rows;          /* N data lines */
    int32_t r, m, n;       /* force, contact and coordinate counts (n = 0: no q/u columns) */
    int32_t has_collisions, has_t_collision;
    double h;              /* (t[N-1] - t[0]) / (N - 1) */
    double *t;             /* N */
    double *F;             /* N*r, row-major (row k = sample k) */
    double *chi;           /* N*m, 0.0 or 1.0 */
    double *collisions;    /* N*m or NULL */
    double *t_collision;   /* N*m or NULL */
    double *q, *u;         /* N*n each, or NULL */
} so_measurement;

/* The column families, in the order the writer writes them (SO_CSV_COLUMNS in csv.c): i = 0, 1, …
   Returns the family's name (the so_measurement array, and the header's base name) and in *count the
   so_measurement member that gives its width ("r", "m" or "n"; "" for a single column), or NULL
   past the last family. */
SO_CSV_API const char *so_csv_column(int32_t i, const char **count);

/* The header line the writer writes for meas's r, m, n and collision flags (its arrays unused), without
   the line end, into out (NUL-terminated, truncated to outlen). Returns the full length, or -1 for
   counts so_csv_write refuses. */
SO_CSV_API int64_t so_csv_header(const so_measurement *meas, char *out, size_t outlen);

/* Read and validate. expect_n < 0: any n; expect_n >= 0: q columns, if present, must be q1…q{expect_n}.
   Returns 0 on success; otherwise a nonzero SO_CSV_* code, a NUL-terminated message in err (truncated
   to errlen; err may be NULL when errlen is 0), and *out zeroed (nothing allocated). On success the
   arrays are separate malloc blocks, released by so_measurement_free. */
SO_CSV_API int so_csv_read(const char *path, int32_t expect_n, so_measurement *out, char *err, size_t errlen);

/* Frees the arrays and zeroes the struct; safe on a zeroed struct and on NULL. */
SO_CSV_API void so_measurement_free(so_measurement *meas);

/* Write the CSV of docs/design.md §8 byte for byte as numpy.savetxt(..., fmt="%.17g" (chi and collisions
   "%d"), delimiter=",", header=..., comments="") does: the header t, F or F1…Fr, chi or chi1…chim,
   [collisions…], [t_collision…], [q1…qn, u1…un], then one line per sample, "\n" line ends. Writes
   path + ".part", then renames it over path (Windows: MoveFileExW with MOVEFILE_REPLACE_EXISTING;
   elsewhere: rename). Values are written as they are (nan, inf included, as numpy does); a chi or
   collisions value that is not finite is refused, as Python's "%d" refuses it. Returns 0, or a nonzero
   SO_CSV_* code and a message in err (the temporary file removed). */
SO_CSV_API int so_csv_write(const char *path, const so_measurement *meas, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif

#endif /* SYNCOBS_CSV_H */
