/* syncobs native core: the measurement file of docs/design.md §8 (csv.h) — reader with validation, and writer.
 *
 * The reader reads the file in blocks into one buffer and parses it line by line in place, no allocation
 * per value. The order of the checks: the header (empty, a name twice, then the families of
 * SO_CSV_COLUMNS in order); line by line, the count of values, then a value that is not a number, then
 * one not finite; no data line, one data line; over all rows: time increases, then time uniform; chi 0
 * or 1; collisions whole, >= 0 and <= 2^31 - 1 (an FMI Integer), then non-decreasing; t_collision <= t,
 * then non-decreasing (each in row order, then in the order of the contacts).
 *
 * Numbers: the grammar is checked here. The common magnitudes are converted exactly in 128-bit integer
 * arithmetic (no tables); the rest by the C library: strtod_l (_strtod_l on Windows) in a "C" locale
 * object, and snprintf with the radix of the host's numeric locale written '.'. Why not the C library
 * alone: benchmarks/README.md (bench_csv.py). IEEE binary64 doubles, floating-point contraction off
 * (-ffp-contract=off; for clang also the pragma below), so that the uniformity test rounds as numpy's.
 */
#if defined(__linux__) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L   /* locale_t, newlocale */
#endif
#include "csv.h"

#include <errno.h>
#include <float.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#include <windows.h>
#include <wchar.h>
typedef _locale_t so_locale;
#define so_c_locale() _create_locale(LC_NUMERIC, "C")
#define so_free_locale _free_locale
#define so_strtod _strtod_l
#else
#ifdef __APPLE__
#include <xlocale.h>
#endif
#if defined(__GLIBC__) && !defined(__USE_GNU)
extern double strtod_l(const char *nptr, char **endptr, locale_t loc);   /* glibc's, declared for _GNU_SOURCE only */
#endif
typedef locale_t so_locale;
#define so_c_locale() newlocale(LC_NUMERIC_MASK, "C", (locale_t)0)
#define so_free_locale freelocale
#define so_strtod strtod_l
#endif

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define SO_DIGIT(c) ((unsigned)(unsigned char)(c) - 48u)
#define SO_BLANK(c) ((c) == ' ' || (c) == '\t' || (c) == '\r' || (c) == '\v' || (c) == '\f')

/* ======================================================================== the columns */

enum { SO_ONE, SO_FAMILY, SO_INDEXED, SO_PARTNER };

/* X(name, count, naming, partner, required, integer, flag). name: the so_measurement array and the
   header's base name; count: the member giving the width (rows for t: one column); naming — SO_ONE: the
   name alone; SO_FAMILY: the name alone if present, else every name<digits> sorted by number (written:
   alone when the count is 1); SO_INDEXED: name1…name<count>, exactly; SO_PARTNER: one per column of the
   family partner, with its suffix. required: must be there (a partner: whenever its partner is);
   otherwise present when any column of it is. integer: written as "%d"; flag: the member that says
   the family is present, or rows (always, when its count is not 0). */
#define SO_CSV_COLUMNS(X) \
    X(t,           rows, SO_ONE,      t,   1, 0, rows) \
    X(F,           r,    SO_FAMILY,   F,   1, 0, rows) \
    X(chi,         m,    SO_FAMILY,   chi, 1, 1, rows) \
    X(collisions,  m,    SO_PARTNER,  chi, 0, 1, has_collisions) \
    X(t_collision, m,    SO_PARTNER,  chi, 0, 0, has_t_collision) \
    X(q,           n,    SO_INDEXED,  q,   0, 0, rows) \
    X(u,           n,    SO_PARTNER,  q,   1, 0, rows)

enum {
#define SO_X(name, count, naming, partner, required, integer, flag) SO_COL_##name,
    SO_CSV_COLUMNS(SO_X)
#undef SO_X
    SO_NCOL
};

typedef struct {
    const char *name, *count;
    size_t array, width, flag;   /* offsets in so_measurement */
    int naming, partner, required, integer;
} so_column;

static const so_column so_columns[SO_NCOL] = {
#define SO_X(name, count, naming, partner, required, integer, flag) \
    {#name, #count, offsetof(so_measurement, name), offsetof(so_measurement, count), \
     offsetof(so_measurement, flag), naming, SO_COL_##partner, required, integer},
    SO_CSV_COLUMNS(SO_X)
#undef SO_X
};

#define SO_ROWS offsetof(so_measurement, rows)
#define SO_MEMBER(M, off) (*(int32_t *)((char *)(M) + (off)))

static double **col_array(const so_measurement *M, int f) { return (double **)((char *)M + so_columns[f].array); }

static int64_t col_width(const so_measurement *M, int f)
{
    return so_columns[f].width == SO_ROWS ? 1 : SO_MEMBER(M, so_columns[f].width);
}

static int col_present(const so_measurement *M, int f)
{
    return (so_columns[f].flag == SO_ROWS || SO_MEMBER(M, so_columns[f].flag)) && col_width(M, f) > 0;
}

const char *so_csv_column(int32_t i, const char **count)
{
    if (i < 0 || i >= SO_NCOL) return NULL;
    if (count) *count = so_columns[i].width == SO_ROWS ? "" : so_columns[i].count;
    return so_columns[i].name;
}

/* ======================================================================== messages */

typedef struct {
    char *buf;     /* NULL when there is no room at all */
    size_t cap;    /* bytes available, NUL included */
    size_t len;
} so_msg;

static void msg_init(so_msg *m, char *buf, size_t cap)
{
    m->buf = (buf && cap) ? buf : NULL;
    m->cap = m->buf ? cap : 0;
    m->len = 0;
    if (m->buf) m->buf[0] = '\0';
}

/* Appends printf(fmt, …) (no floating-point conversions: those depend on the locale), truncated. */
static void msg_add(so_msg *m, const char *fmt, ...)
{
    va_list ap;
    int n;
    if (!m->buf || m->len + 1 >= m->cap) return;
    va_start(ap, fmt);
    n = vsnprintf(m->buf + m->len, m->cap - m->len, fmt, ap);
    va_end(ap);
    if (n > 0) m->len = m->len + (size_t)n < m->cap ? m->len + (size_t)n : m->cap - 1;
}

/* Python's repr() of a str (the bytes taken as UTF-8 text; non-ASCII bytes passed through). */
static void msg_repr_text(so_msg *m, const char *s, size_t n)
{
    char quote = memchr(s, '\'', n) && !memchr(s, '"', n) ? '"' : '\'';
    size_t i;
    msg_add(m, "%c", quote);
    for (i = 0; i < n; i++) {
        unsigned char c = (unsigned char)s[i];
        if (c == (unsigned char)quote || c == '\\') msg_add(m, "\\%c", c);
        else if (c == '\t') msg_add(m, "\\t");
        else if (c == '\n') msg_add(m, "\\n");
        else if (c == '\r') msg_add(m, "\\r");
        else if (c < 0x20 || c == 0x7f) msg_add(m, "\\x%02x", c);
        else msg_add(m, "%c", c);
    }
    msg_add(m, "%c", quote);
}

/* "{path}, line {L}, column {j} ({name}): " (without the column for j = 0). */
static void msg_at(so_msg *m, const char *path, int64_t line, int64_t col, const char *name, size_t name_len)
{
    msg_add(m, "%s, line %lld", path, (long long)line);
    if (col > 0) msg_add(m, ", column %lld (%.*s)", (long long)col, (int)name_len, name);
    msg_add(m, ": ");
}

/* ======================================================================== numbers */

/* snprintf(fmt, p, x) for a finite x, fmt one of "%.*e", "%.*g": the digits of the C library, the
   radix of the numeric locale written '.'. Returns the length (out: 40 bytes). */
static size_t format_double(char *out, const char *fmt, int p, double x)
{
    char tmp[48];
    int i, n = snprintf(tmp, sizeof tmp, fmt, p, x);
    size_t k = 0;
    for (i = 0; i < n && i < (int)sizeof tmp - 1; i++) {
        char c = tmp[i];
        if (SO_DIGIT(c) < 10u || c == '-' || c == '+' || c == 'e') out[k++] = c;
        else if (k && out[k - 1] != '.') out[k++] = '.';   /* the radix: one or more bytes */
    }
    out[k] = '\0';
    return k;
}

#if defined(__SIZEOF_INT128__) && !defined(SO_CSV_LIBC)   /* -DSO_CSV_LIBC: the C library alone */
__extension__ typedef unsigned __int128 so_u128;
#define SO_E16 UINT64_C(10000000000000000)

static uint64_t pow5(int k)   /* k <= 27 */
{
    uint64_t r = 1, b = 5;
    for (; k; k >>= 1, b *= b)
        if (k & 1) r *= b;
    return r;
}

/* The sign of w / 10^K - c 2^e (c < 2^56, K <= 27, p5 = 5^K): w against c 5^K 2^(e+K); 2 when 128 bits
   do not hold it. */
static int cmp_scaled(uint64_t w, int K, uint64_t p5, uint64_t c, int e)
{
    so_u128 a = w, b = (so_u128)c * p5;
    int s = e + K;
    if (s > 8 || s < -63) return 2;
    if (s >= 0) b <<= s;
    else a <<= -s;
    return a < b ? -1 : a > b;
}

static const double so_pow10[23] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13,
                                    1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* w 10^q correctly rounded (w < 2^64), or 0 when left to strtod: w <= 2^53 and |q| <= 22 is one
   rounding of exact operands (Clinger); for -27 <= q < 0 a close guess is moved to the double whose
   rounding interval holds w 10^q, by exact comparisons with the midpoints on either side. */
static int decimal_fast(uint64_t w, int64_t q, double *out)
{
    uint64_t bits, p5;
    double d;
    int K, step;
    if (w == 0) { *out = 0.0; return 1; }
    if (FLT_EVAL_METHOD != 0 || q > 22 || q < -27) return 0;
    if (w <= (UINT64_C(1) << 53) && q >= -22) {
        *out = q < 0 ? (double)w / so_pow10[-q] : (double)w * so_pow10[q];
        return 1;
    }
    if (q >= 0) return 0;
    K = (int)-q;
    p5 = pow5(K);
    d = K <= 22 ? (double)w / so_pow10[K] : (double)w / so_pow10[22] / so_pow10[K - 22];
    memcpy(&bits, &d, sizeof bits);
    for (step = 0; step < 4 && (bits >> 52) > 1; step++) {
        uint64_t D = (bits & ((UINT64_C(1) << 52) - 1)) | (UINT64_C(1) << 52);
        int F = (int)(bits >> 52) - 1075;
        int up = cmp_scaled(w, K, p5, 2 * D + 1, F - 1);
        int down = D == (UINT64_C(1) << 52) ? cmp_scaled(w, K, p5, 4 * D - 1, F - 2) : cmp_scaled(w, K, p5, 2 * D - 1, F - 1);
        if (up == 2 || down == 2) return 0;
        if (up > 0 || (up == 0 && (D & 1))) bits++;
        else if (down < 0 || (down == 0 && (D & 1))) bits--;
        else { memcpy(out, &bits, sizeof bits); return 1; }
    }
    return 0;
}

/* "%.17g" of |x| (normal, about 1e-11 <= |x| < 1e17: 10^p with 0 <= p <= 27 scales it to 17 digits)
   into o: N = round(|x| 10^p), exact from |x| = M 2^E as (M 5^p) 2^(E+p), ties to even. Returns the
   length, or 0 when left to snprintf. */
static size_t format_17g_fast(double x, char *o)
{
    uint64_t bits, M, N;
    so_u128 P = 0;
    int E, k, p, i, nd = 17;
    char d[17];
    size_t n = 0;
    memcpy(&bits, &x, sizeof bits);
    if (((bits >> 52) & 0x7ff) == 0) return 0;
    M = (bits & ((UINT64_C(1) << 52) - 1)) | (UINT64_C(1) << 52);
    E = (int)((bits >> 52) & 0x7ff) - 1075;
    k = E + 52 >= 0 ? ((E + 52) * 78913) >> 18 : -((-(E + 52) * 78913 + 262143) >> 18);   /* floor(log10 2^(E+52)) */
    for (i = 0; i < 2; i++, k++) {   /* k is floor(log10 |x|) or one less */
        int s;
        p = 16 - k;
        if (p < 0 || p > 27) return 0;
        P = (so_u128)M * pow5(p);
        s = E + p;
        if (s >= 0) {
            if (s > 8) return 0;
            P <<= s;
        } else {
            so_u128 rem = P & (((so_u128)1 << -s) - 1), half = (so_u128)1 << (-s - 1);
            P >>= -s;
            if (rem > half || (rem == half && (P & 1))) P++;
        }
        if (P <= 10 * SO_E16) break;
    }
    if (P > 10 * SO_E16 || P < SO_E16) return 0;
    N = (uint64_t)P;
    if (N == 10 * SO_E16) { N = SO_E16; k++; }
    if (k > 16) return 0;   /* 1e+17: exponent notation, left to snprintf */
    for (i = 16; i >= 0; i--, N /= 10) d[i] = (char)('0' + (int)(N % 10));
    while (nd > 1 && d[nd - 1] == '0') nd--;
    if (x < 0) o[n++] = '-';
    if (k < -4) {   /* only down to 1e-11 here: a two-digit exponent */
        o[n++] = d[0];
        if (nd > 1) { o[n++] = '.'; memcpy(o + n, d + 1, (size_t)nd - 1); n += (size_t)nd - 1; }
        o[n++] = 'e'; o[n++] = '-'; o[n++] = (char)('0' + -k / 10); o[n++] = (char)('0' + -k % 10);
    } else if (k >= 0) {
        memcpy(o + n, d, (size_t)k + 1);
        n += (size_t)k + 1;
        if (nd > k + 1) { o[n++] = '.'; memcpy(o + n, d + k + 1, (size_t)(nd - k - 1)); n += (size_t)(nd - k - 1); }
    } else {
        o[n++] = '0'; o[n++] = '.';
        for (i = 0; i < -k - 1; i++) o[n++] = '0';
        memcpy(o + n, d, (size_t)nd);
        n += (size_t)nd;
    }
    return n;
}
#else
static int decimal_fast(uint64_t w, int64_t q, double *out) { (void)w; (void)q; (void)out; return 0; }
static size_t format_17g_fast(double x, char *o) { (void)x; (void)o; return 0; }
#endif

/* x as C's (and Python's) "%.17g"; "nan" for every NaN. Returns the length (out: 40 bytes). */
static size_t format_17g(double x, char *out)
{
    size_t n;
    if (x != x || x == HUGE_VAL || x == -HUGE_VAL || x == 0.0) {
        const char *s = x != x ? "nan" : x > 0 ? "inf" : x < 0 ? "-inf" : signbit(x) ? "-0" : "0";
        n = strlen(s);
        memcpy(out, s, n + 1);
        return n;
    }
    n = format_17g_fast(x, out);
    return n ? n : format_double(out, "%.*g", 17, x);
}

/* Python's "%d" % x for a float: int(x) (truncation). Returns the length, or 0 for a NaN or infinity
   (out: 400 bytes). */
static size_t format_int(double x, char *out)
{
    double t;
    int n;
    if (!isfinite(x)) return 0;
    t = x < 0 ? ceil(x) : floor(x);
    if (t == 0.0) t = 0.0;   /* -0.0 is written 0 */
    if (t > -9.2e18 && t < 9.2e18) {
        char tmp[24];
        int64_t v = (int64_t)t;
        uint64_t u = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
        size_t k = 0, len = 0;
        do { tmp[k++] = (char)('0' + (int)(u % 10u)); u /= 10u; } while (u);
        if (v < 0) out[len++] = '-';
        while (k) out[len++] = tmp[--k];
        return len;
    }
    n = snprintf(out, 400, "%.0f", t);   /* a whole double: exact digits, no radix */
    return n > 0 ? (size_t)n : 0;
}

enum { SO_NUM_OK = 0, SO_NUM_NONFINITE = 1, SO_NUM_BAD = -1 };

static int lower_is(const char *p, const char *word)
{
    for (; *word; p++, word++)
        if (*p != *word && *p != (char)(*word - 32)) return 0;
    return 1;
}

/* Parses one number at p (Python's float() grammar for decimals) and returns the end of it; kind
   SO_NUM_BAD (and p) when there is none. What follows is for the caller to check. The text must end
   in a byte that is not part of a number (a NUL at the latest). */
static char *parse_number(char *p, so_locale loc, double *out, int *kind)
{
    char *start = p, *digits, *end;
    size_t nd = 0;
    uint64_t w = 0;
    int64_t ex = 0, nfrac = 0;
    int nsig = 0, neg = *p == '-', eneg = 0;
    if (*p == '-' || *p == '+') p++;
    digits = p;
    for (; SO_DIGIT(*p) < 10u; p++, nd++)
        if ((w || *p != '0') && ++nsig <= 19) w = w * 10u + SO_DIGIT(*p);
    if (*p == '.')
        for (p++; SO_DIGIT(*p) < 10u; p++, nd++, nfrac++)
            if ((w || *p != '0') && ++nsig <= 19) w = w * 10u + SO_DIGIT(*p);
    if (nd == 0) {
        *kind = SO_NUM_NONFINITE;
        *out = neg ? -HUGE_VAL : HUGE_VAL;
        if (lower_is(digits, "infinity")) return digits + 8;
        if (lower_is(digits, "inf")) return digits + 3;
        *out = NAN;
        if (lower_is(digits, "nan")) return digits + 3;
        *kind = SO_NUM_BAD;
        return start;
    }
    if (*p == 'e' || *p == 'E') {
        char *x = p + 1;
        if (*x == '-' || *x == '+') eneg = *x++ == '-';
        if (SO_DIGIT(*x) < 10u) {
            for (; SO_DIGIT(*x) < 10u; x++)
                if (ex < 100000) ex = ex * 10 + (int64_t)SO_DIGIT(*x);
            p = x;
        }   /* else "1e": p stays at the 'e', which the caller refuses */
    }
    if (nsig <= 19 && decimal_fast(w, (eneg ? -ex : ex) - nfrac, out)) {
        if (neg) *out = -*out;
        *kind = SO_NUM_OK;
        return p;
    }
    *out = so_strtod(start, &end, loc);
    if (end != p) { *kind = SO_NUM_BAD; return start; }   /* strtod read on: "0x1p3" */
    *kind = isfinite(*out) ? SO_NUM_OK : SO_NUM_NONFINITE;
    return p;
}

/* s ("d.ddd…e±x", p digits) plus or minus one unit in its last place; 0 when a step down leaves fewer
   digits (those were tried with a shorter p). A carry out of the first digit leaves "10.0…". */
static int step_last_digit(char *s, int p, int up)
{
    char *d = s + (p > 1 ? p : 0);   /* the last digit */
    for (; d >= s && (*d == '.' || *d == (up ? '9' : '0')); d--)
        if (*d != '.') *d = up ? '0' : '9';
    if (d >= s) {
        *d = (char)(*d + (up ? 1 : -1));
        return s[0] != '0';
    }
    if (!up) return 0;
    memmove(s + 1, s, strlen(s) + 1);
    s[0] = '1';
    return 1;
}

/* Python's repr() of a float: the shortest digits that read back, the closest of those (at a power of
   two the closest 16 digits may miss where a neighbour reads back); fixed-point with ".0" for
   -4 <= exponent < 16, else d.ddde±XX. */
static void msg_repr_double(so_msg *m, double x)
{
    char s[48], ds[20];
    int p = 1, e, nd = 0, i, up;
    so_locale loc;
    if (x != x || x == HUGE_VAL || x == -HUGE_VAL || x == 0.0) {
        msg_add(m, "%s", x != x ? "nan" : x > 0 ? "inf" : x < 0 ? "-inf" : signbit(x) ? "-0.0" : "0.0");
        return;
    }
    if (x < 0) msg_add(m, "-");
    x = fabs(x);
    if (!(loc = so_c_locale())) {   /* no locale object: the 17 digits, which always read back */
        msg_add(m, "%.*s", (int)format_17g(x, s), s);
        return;
    }
    for (; p <= 17; p++) {
        format_double(s, "%.*e", p - 1, x);
        if (so_strtod(s, NULL, loc) == x) break;
        if (p == 16) {
            char alt[48];
            for (up = 0; up < 2; up++) {
                memcpy(alt, s, sizeof alt);
                if (step_last_digit(alt, p, up) && so_strtod(alt, NULL, loc) == x) break;
            }
            if (up < 2) { memcpy(s, alt, sizeof alt); break; }
        }
    }
    so_free_locale(loc);
    for (i = 0; s[i] && s[i] != 'e'; i++)
        if (SO_DIGIT(s[i]) < 10u && nd < 18) ds[nd++] = s[i];
    e = atoi(s + i + 1) + (nd > p);   /* a carry: "10.0…" */
    while (nd > 1 && ds[nd - 1] == '0') nd--;
    if (e >= 16 || e < -4) {
        msg_add(m, "%c%s%.*se%c%02d", ds[0], nd > 1 ? "." : "", nd - 1, ds + 1, e < 0 ? '-' : '+', e < 0 ? -e : e);
    } else if (e >= 0) {
        for (i = 0; i <= e; i++) msg_add(m, "%c", i < nd ? ds[i] : '0');
        msg_add(m, ".%.*s", nd > e + 1 ? nd - e - 1 : 1, nd > e + 1 ? ds + e + 1 : "0");
    } else {
        msg_add(m, "0.%.*s%.*s", -e - 1, "0000", nd, ds);
    }
}

/* Python's repr() of a double into out (at least 32 bytes): for messages elsewhere in the core. */
const char *so_repr_double(double x, char *out, size_t len)
{
    so_msg m;
    msg_init(&m, out, len);
    msg_repr_double(&m, x);
    return out;
}

double so_strtod_c(const char *s, char **end)
{
    so_locale loc = so_c_locale();
    double v = loc ? so_strtod(s, end, loc) : strtod(s, end);
    if (loc) so_free_locale(loc);
    return v;
}

/* ======================================================================== files */

#ifdef _WIN32
static wchar_t *so_widen(const char *s)
{
    wchar_t *w;
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, NULL, 0);
    if (n <= 0) return NULL;
    w = (wchar_t *)malloc((size_t)n * sizeof(wchar_t));
    if (w) MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, w, n);
    return w;
}

static FILE *so_fopen(const char *path, const char *mode)
{
    wchar_t *w = so_widen(path);
    FILE *f = w ? _wfopen(w, mode[0] == 'r' ? L"rb" : L"wb") : NULL;
    free(w);
    return f;
}

static void so_remove(const char *path)
{
    wchar_t *w = so_widen(path);
    if (w) _wremove(w);
    free(w);
}

static int so_replace(const char *from, const char *to)
{
    wchar_t *wf = so_widen(from), *wt = so_widen(to);
    int ok = wf && wt && MoveFileExW(wf, wt, MOVEFILE_REPLACE_EXISTING);
    free(wf);
    free(wt);
    return ok ? 0 : -1;
}
#else
#define so_fopen fopen
#define so_remove remove
#define so_replace rename
#endif

static int out_of_memory(so_msg *msg, const char *path)
{
    msg_init(msg, msg->buf, msg->cap);
    msg_add(msg, "%s: out of memory", path);
    return SO_CSV_ENOMEM;
}

/* ======================================================================== the reader */

#define SO_BLOCK ((size_t)1 << 20)
#define SO_PAD 16   /* zero bytes after the data in the buffer: what the parsers may look at past a line */

typedef struct {
    const char *s;     /* the stripped header name (in the names buffer) */
    size_t len;
    int32_t col;       /* 0-based header position */
    int32_t fam;       /* its family, or -1 (ignored) */
    size_t stride;     /* the width of its family (0: ignored) */
    double *dst;       /* where its next value goes */
} so_field;

typedef struct {
    const char *path;
    so_msg *msg;
    so_locale loc;
    FILE *f;
    char *buf;                  /* [pos, len) not yet consumed, then a NUL and SO_PAD zero bytes */
    size_t cap, len, pos;
    int eof;
    char *names;
    so_field *cols, *sorted, *tmp;   /* the header; sorted by name; scratch */
    int32_t c;                  /* header columns */
    int32_t *idx;               /* family f: the header positions of its columns at idx + f c */
    double sink;                /* the values of ignored columns */
    size_t cap_rows;
    int64_t rows, line;         /* data rows so far; the physical line read last */
    so_measurement meas;
} so_reader;

/* The next line [*ls, *le) (*le its '\n', or the NUL after the last line): 1, or 0 at the end of the
   file, or an SO_CSV_* code (negated). */
static int next_line(so_reader *R, char **ls, char **le)
{
    size_t from = R->pos;
    char *nl;
    while (!(nl = (char *)memchr(R->buf + from, '\n', R->len - from)) && !R->eof) {
        size_t got;
        memmove(R->buf, R->buf + R->pos, R->len - R->pos);
        R->len -= R->pos;
        from = R->len;
        R->pos = 0;
        if (R->len == R->cap) {
            char *nb = R->cap < ((size_t)-1 - SO_PAD) / 4 ? (char *)realloc(R->buf, 2 * R->cap + 1 + SO_PAD) : NULL;
            if (!nb) return -out_of_memory(R->msg, R->path);
            R->buf = nb;
            R->cap *= 2;
        }
        got = fread(R->buf + R->len, 1, R->cap - R->len, R->f);
        R->len += got;
        memset(R->buf + R->len, 0, 1 + SO_PAD);
        if (got == 0 && ferror(R->f)) {
#ifdef EISDIR
            if (errno == EISDIR) return msg_add(R->msg, "%s: no such file", R->path), -SO_CSV_ENOFILE;
#endif
            return msg_add(R->msg, "%s: read error", R->path), -SO_CSV_EIO;
        }
        R->eof = got == 0;
    }
    if (!nl && R->pos == R->len) return 0;
    *ls = R->buf + R->pos;
    *le = nl ? nl : R->buf + R->len;
    R->pos = nl ? (size_t)(nl + 1 - R->buf) : R->len;
    R->line++;
    return 1;
}

static int header_error(so_reader *R, const char *what, const char *name, size_t len)
{
    msg_add(R->msg, "%s, line 1: %s", R->path, what);
    if (name) msg_add(R->msg, "'%.*s'", (int)len, name);
    return SO_CSV_EFORMAT;
}

static int is_blank_byte(unsigned char c) { return c == ' ' || (c >= 9 && c <= 13) || (c >= 0x1c && c <= 0x1f); }

/* The fields of the header line, as Python's csv.reader splits them (quotes, "" inside quotes), then
   stripped: R->cols, R->c. */
static int split_header(so_reader *R, const char *q, const char *hend)
{
    const char *p;
    char *w;
    int32_t c = 1, k;
    for (p = q; p < hend; p++) c += (*p == ',');   /* an upper bound */
    R->names = w = (char *)malloc((size_t)(hend - q) + 1);
    R->cols = (so_field *)calloc((size_t)c, sizeof(so_field));
    R->sorted = (so_field *)calloc((size_t)c, sizeof(so_field));
    R->tmp = (so_field *)calloc((size_t)c, sizeof(so_field));
    R->idx = (int32_t *)calloc((size_t)c * SO_NCOL, sizeof(int32_t));
    if (!R->names || !R->cols || !R->sorted || !R->tmp || !R->idx) return out_of_memory(R->msg, R->path);
    for (k = 0; k < c;) {
        char *a = w, *b;
        int state = 0;   /* 0 start, 1 unquoted, 2 quoted, 3 quote in quoted */
        while (q < hend) {
            char ch = *q++;
            if (state == 2 && ch == '"') state = 3;
            else if (state == 2 || (state == 3 && ch == '"')) { *w++ = ch; state = 2; }
            else if (ch == ',') break;
            else if (state == 0 && ch == '"') state = 2;
            else { *w++ = ch; state = 1; }
        }
        for (b = w; a < b && is_blank_byte((unsigned char)*a);) a++;
        while (b > a && is_blank_byte((unsigned char)b[-1])) b--;
        R->cols[k].s = a;
        R->cols[k].len = (size_t)(b - a);
        R->cols[k].col = k;
        R->cols[k].fam = -1;
        k++;
        if (q >= hend) break;
    }
    R->c = k;
    return 0;
}

static int cmp_name(const void *a, const void *b)   /* by name, then by header position */
{
    const so_field *x = (const so_field *)a, *y = (const so_field *)b;
    int c = memcmp(x->s, y->s, x->len < y->len ? x->len : y->len);
    if (c || x->len != y->len) return c ? c : x->len < y->len ? -1 : 1;
    return x->col < y->col ? -1 : x->col > y->col;
}

static int32_t find_name(const so_reader *R, const char *s, size_t len)   /* the header position, or -1 */
{
    int32_t lo = 0, hi = R->c;
    so_field key;
    key.s = s;
    key.len = len;
    key.col = -1;
    while (lo < hi) {   /* the first entry not before (s, -1) */
        int32_t mid = lo + (hi - lo) / 2;
        if (cmp_name(&R->sorted[mid], &key) < 0) lo = mid + 1;
        else hi = mid;
    }
    return lo < R->c && R->sorted[lo].len == len && !memcmp(R->sorted[lo].s, s, len) ? R->sorted[lo].col : -1;
}

static int is_member(const so_field *nm, const char *base, size_t plen)   /* base<digits> */
{
    size_t i;
    if (nm->len <= plen || memcmp(nm->s, base, plen) != 0) return 0;
    for (i = plen; i < nm->len; i++)
        if (SO_DIGIT(nm->s[i]) >= 10u) return 0;
    return 1;
}

/* Sort key of a family member (s, len: its digits): their number, ties by header position. */
static int cmp_suffix(const void *a, const void *b)
{
    const so_field *x = (const so_field *)a, *y = (const so_field *)b;
    const char *p = x->s, *q = y->s;
    size_t n = x->len, m = y->len;
    int c;
    while (n > 1 && *p == '0') { p++; n--; }
    while (m > 1 && *q == '0') { q++; m--; }
    if (n != m) return n < m ? -1 : 1;
    if ((c = memcmp(p, q, n)) != 0) return c;
    return x->col < y->col ? -1 : x->col > y->col;
}

/* The columns of family f into its idx; their count, or -1 after an error. */
static int32_t find_family(so_reader *R, int f, int32_t expect_n)
{
    const so_column *col = &so_columns[f];
    const char *base = col->name;
    size_t bl = strlen(base);
    int32_t j, k = 0, c = R->c, *idx = R->idx + (size_t)f * (size_t)c;
    char nm[64];
    if (col->naming == SO_ONE || col->naming == SO_FAMILY) {
        if ((idx[0] = find_name(R, base, bl)) >= 0) return 1;
        if (col->naming == SO_ONE) return header_error(R, "missing column ", base, bl), -1;
    }
    if (col->naming == SO_PARTNER) {
        const int32_t *of = R->idx + (size_t)col->partner * (size_t)c;
        int32_t np = (int32_t)col_width(&R->meas, col->partner);
        size_t ol = strlen(so_columns[col->partner].name);
        int present = col->required && np > 0;
        for (j = 0; j < c && !present; j++)
            present = (R->cols[j].len == bl && !memcmp(R->cols[j].s, base, bl)) || is_member(&R->cols[j], base, bl);
        for (k = 0; present && k < np; k++) {   /* base + the suffix of the partner's column */
            const so_field *pn = &R->cols[of[k]];
            size_t len = bl + pn->len - ol < sizeof nm ? bl + pn->len - ol : sizeof nm - 1;
            memcpy(nm, base, bl);
            memcpy(nm + bl, pn->s + ol, len - bl);
            if ((idx[k] = find_name(R, nm, len)) < 0) return header_error(R, "missing column ", nm, len), -1;
        }
        if (present && col->flag != SO_ROWS) SO_MEMBER(&R->meas, col->flag) = 1;
        return k;
    }
    for (j = 0; j < c; j++)   /* base<digits>, sorted by number */
        if (is_member(&R->cols[j], base, bl)) {
            R->tmp[k] = R->cols[j];
            R->tmp[k].s += bl;
            R->tmp[k++].len -= bl;
        }
    qsort(R->tmp, (size_t)k, sizeof *R->tmp, cmp_suffix);
    for (j = 0; j < k; j++) idx[j] = R->tmp[j].col;
    if (k == 0 && col->required) return header_error(R, "missing column ", base, bl), -1;
    if (col->naming != SO_INDEXED) return k;
    if (expect_n >= 0 && k != 0 && k != expect_n) {
        msg_add(R->msg, "%s, line 1: expected columns %s1\xE2\x80\xA6%s%ld, found [", R->path, base, base, (long)expect_n);
        for (j = 0; j < k; j++) {
            if (j) msg_add(R->msg, ", ");
            msg_repr_text(R->msg, R->cols[idx[j]].s, R->cols[idx[j]].len);
        }
        msg_add(R->msg, "]");
        return -1;
    }
    for (j = 0; j < k; j++) {   /* exactly base1…base<k> */
        int len = snprintf(nm, sizeof nm, "%s%ld", base, (long)(j + 1));
        if ((idx[j] = find_name(R, nm, (size_t)len)) < 0) return header_error(R, "missing column ", nm, (size_t)len), -1;
    }
    return k;
}

static int parse_header(so_reader *R, const char *p, const char *hend, int32_t expect_n)
{
    int32_t j, k;
    int f, rc;
    if (hend - p >= 3 && !memcmp(p, "\xEF\xBB\xBF", 3)) p += 3;
    if (hend > p && hend[-1] == '\r') hend--;
    if ((rc = split_header(R, p, hend)) != 0) return rc;
    if (R->c == 1 && R->cols[0].len == 0)
        return header_error(R, "empty file, expected the header t,F,chi,\xE2\x80\xA6", NULL, 0);
    memcpy(R->sorted, R->cols, (size_t)R->c * sizeof(so_field));
    qsort(R->sorted, (size_t)R->c, sizeof(so_field), cmp_name);
    for (j = 1; j < R->c; j++)
        if (R->sorted[j].len == R->sorted[j - 1].len && !memcmp(R->sorted[j].s, R->sorted[j - 1].s, R->sorted[j].len)) {
            while (p < hend && is_blank_byte((unsigned char)*p)) p++;
            while (hend > p && is_blank_byte((unsigned char)hend[-1])) hend--;
            msg_add(R->msg, "%s, line 1: a column name appears twice in ", R->path);
            msg_repr_text(R->msg, p, (size_t)(hend - p));
            return SO_CSV_EFORMAT;
        }
    for (f = 0; f < SO_NCOL; f++) {
        if ((k = find_family(R, f, expect_n)) < 0) return SO_CSV_EFORMAT;
        if (so_columns[f].naming != SO_PARTNER && so_columns[f].width != SO_ROWS) SO_MEMBER(&R->meas, so_columns[f].width) = k;
    }
    for (f = 0; f < SO_NCOL; f++)
        for (j = 0; col_present(&R->meas, f) && j < col_width(&R->meas, f); j++) {
            so_field *fd = &R->cols[R->idx[(size_t)f * (size_t)R->c + (size_t)j]];
            fd->fam = f;
            fd->col = j;   /* now: the place in its family's row */
            fd->stride = (size_t)col_width(&R->meas, f);
        }
    return 0;
}

/* Room for rows rows in every array present, and every column's dst at row R->rows. */
static int reserve_rows(so_reader *R, size_t rows)
{
    so_measurement *M = &R->meas;
    int f;
    int32_t j;
    for (f = 0; f < SO_NCOL; f++) {
        double **a = col_array(M, f), *p;
        size_t w = (size_t)col_width(M, f);
        if (!col_present(M, f)) continue;
        if (rows > ((size_t)-1 / sizeof(double)) / w || !(p = (double *)realloc(*a, rows * w * sizeof(double))))
            return out_of_memory(R->msg, R->path);
        *a = p;
    }
    R->cap_rows = rows;
    for (j = 0; j < R->c; j++) {
        so_field *fd = &R->cols[j];
        fd->dst = fd->fam < 0 ? &R->sink : *col_array(M, fd->fam) + (size_t)R->rows * fd->stride + (size_t)fd->col;
    }
    return 0;
}

/* A data line [ls, le) with an error at value j (at a), or with a wrong count of values (j < 0): the
   first of them in the order of the checks. */
static int line_error(so_reader *R, const char *ls, const char *le, int32_t j, const char *a)
{
    int64_t count = 1;
    const char *b, *ce = (const char *)memchr(ls, '#', (size_t)(le - ls));
    if (!ce) ce = le;
    for (b = ls; b < ce; b++) count += (*b == ',');
    if (count != R->c || j < 0) {
        msg_at(R->msg, R->path, R->line, 0, NULL, 0);
        msg_add(R->msg, "%lld values, the header has %ld columns", (long long)count, (long)R->c);
        return SO_CSV_EFORMAT;
    }
    if (!(b = (const char *)memchr(a, ',', (size_t)(ce - a)))) b = ce;
    while (b > a && SO_BLANK(b[-1])) b--;
    msg_at(R->msg, R->path, R->line, j + 1, R->cols[j].s, R->cols[j].len);
    msg_repr_text(R->msg, a, (size_t)(b - a));
    msg_add(R->msg, " is not a number");
    return SO_CSV_EFORMAT;
}

/* Where the values of line [ls, le) start, or NULL when it is white or a comment ('#' starts one). */
static char *data_start(char *ls, const char *le)
{
    while (SO_BLANK(*ls)) ls++;
    return ls == le || *ls == '#' ? NULL : ls;
}

/* One line [ls, le) into the next row, unless it is skipped. */
static int parse_line(so_reader *R, char *ls, char *le)
{
    char *p = data_start(ls, le), *a, *q;
    int32_t j, bad = -1;
    int kind;
    double v, bad_v = 0.0;
    if (!p) return 0;
    if ((size_t)R->rows == R->cap_rows && reserve_rows(R, R->cap_rows + (R->cap_rows / 2 > 4096 ? R->cap_rows / 2 : 4096)))
        return SO_CSV_ENOMEM;
    for (j = 0;; j++) {
        while (SO_BLANK(*p)) p++;
        q = parse_number(a = p, R->loc, &v, &kind);
        if (kind == SO_NUM_BAD) return line_error(R, ls, le, j, a);
        if (kind == SO_NUM_NONFINITE && bad < 0) { bad = j; bad_v = v; }
        while (SO_BLANK(*q)) q++;
        *R->cols[j].dst = v;
        if (q == le || *q == '#') break;
        if (*q != ',' || j + 1 == R->c) return line_error(R, ls, le, j, a);
        p = q + 1;
    }
    if (j + 1 != R->c) return line_error(R, ls, le, -1, NULL);
    if (bad >= 0) {
        msg_at(R->msg, R->path, R->line, bad + 1, R->cols[bad].s, R->cols[bad].len);
        msg_add(R->msg, "%s is not finite", bad_v != bad_v ? "nan" : bad_v > 0 ? "inf" : "-inf");
        return SO_CSV_EFORMAT;
    }
    for (j = 0; j < R->c; j++) R->cols[j].dst += R->cols[j].stride;
    R->rows++;
    return 0;
}

/* The physical line of data row k: the file read again (for a message only). */
static int64_t line_of_row(so_reader *R, int64_t k)
{
    char *ls, *le;
    rewind(R->f);
    R->pos = R->len = 0;
    R->eof = 0;
    R->line = 0;
    if (next_line(R, &ls, &le) <= 0) return -1;
    while (next_line(R, &ls, &le) > 0)
        if (data_start(ls, le) && k-- == 0) return R->line;
    return -1;
}

/* "{path}, line {L}, column {j} ({name}): " for row k and the j-th column of family f. */
static void value_error(so_reader *R, int64_t k, int f, int32_t j)
{
    int32_t at = R->idx[(size_t)f * (size_t)R->c + (size_t)j];
    msg_at(R->msg, R->path, line_of_row(R, k), at + 1, R->cols[at].s, R->cols[at].len);
}

static int check_rows(so_reader *R)
{
    so_measurement *M = &R->meas;
    const double *t = M->t;
    int64_t N = M->rows, k;
    int32_t i, m = M->m;
    int f;
    double h;
    char a[400];
    if (N < 2) {
        msg_add(R->msg, "%s: %s", R->path, N ? "only one data line; at least two are needed for the sample period"
                                             : "no data lines after the header");
        return SO_CSV_EFORMAT;
    }
    for (k = 1; k < N; k++)
        if (t[k] - t[k - 1] <= 0.0) {
            value_error(R, k, SO_COL_t, 0);
            msg_add(R->msg, "time ");
            msg_repr_double(R->msg, t[k]);
            msg_add(R->msg, " does not increase (previous ");
            msg_repr_double(R->msg, t[k - 1]);
            msg_add(R->msg, ")");
            return SO_CSV_EFORMAT;
        }
    M->h = h = (t[N - 1] - t[0]) / (double)(N - 1);
    for (k = 1; k < N; k++) {
        double dt = t[k] - t[k - 1], at = fabs(t[k]);
        if (fabs(dt - h) > 1e-6 * h + 4.0 * (nextafter(at, HUGE_VAL) - at)) {   /* numpy.spacing */
            value_error(R, k, SO_COL_t, 0);
            format_double(a, "%.*g", 9, dt);
            msg_add(R->msg, "not uniformly sampled (step %s s, ", a);
            format_double(a, "%.*g", 9, h);
            msg_add(R->msg, "mean step %s s)", a);
            return SO_CSV_EFORMAT;
        }
    }
    for (k = 0; k < N; k++)
        for (i = 0; i < m; i++)
            if (M->chi[k * m + i] != 0.0 && M->chi[k * m + i] != 1.0) {
                value_error(R, k, SO_COL_chi, i);
                msg_add(R->msg, "chi must be 0 or 1, got ");
                msg_repr_double(R->msg, M->chi[k * m + i]);
                return SO_CSV_EFORMAT;
            }
    for (f = SO_COL_collisions; f <= SO_COL_t_collision; f++) {   /* a value, then one that goes down */
        const double *c = *col_array(M, f);
        for (k = 0; c && k < N; k++)
            for (i = 0; i < m; i++) {
                double v = c[k * m + i];
                if (f == SO_COL_collisions ? v >= 0.0 && v == floor(v) && v <= 2147483647.0
                                           : v <= t[k] + 1e-9 * (fabs(t[k]) > 1.0 ? fabs(t[k]) : 1.0)) continue;
                value_error(R, k, f, i);
                if (f == SO_COL_t_collision) {
                    msg_add(R->msg, "t_collision ");
                    msg_repr_double(R->msg, v);
                    msg_add(R->msg, " is later than t = ");
                    msg_repr_double(R->msg, t[k]);
                } else if (v >= 0.0 && v == floor(v)) {
                    a[format_int(v, a)] = '\0';
                    msg_add(R->msg, "collisions %s is beyond 2147483647, the largest count an FMU's Integer holds", a);
                } else {
                    msg_add(R->msg, "collisions must be a whole number >= 0, got ");
                    msg_repr_double(R->msg, v);
                }
                return SO_CSV_EFORMAT;
            }
        for (k = 1; c && k < N; k++)
            for (i = 0; i < m; i++)
                if (c[k * m + i] < c[(k - 1) * m + i]) {
                    value_error(R, k, f, i);
                    msg_add(R->msg, "%s decreases from ", so_columns[f].name);
                    if (so_columns[f].integer) {
                        a[format_int(c[(k - 1) * m + i], a)] = '\0';
                        msg_add(R->msg, "%s to ", a);
                        a[format_int(c[k * m + i], a)] = '\0';
                        msg_add(R->msg, "%s", a);
                    } else {
                        msg_repr_double(R->msg, c[(k - 1) * m + i]);
                        msg_add(R->msg, " to ");
                        msg_repr_double(R->msg, c[k * m + i]);
                    }
                    return SO_CSV_EFORMAT;
                }
    }
    return 0;
}

void so_measurement_free(so_measurement *meas)
{
    int f;
    if (!meas) return;
    for (f = 0; f < SO_NCOL; f++) free(*col_array(meas, f));
    memset(meas, 0, sizeof *meas);
}

static int read_file(so_reader *R, int32_t expect_n)
{
    so_measurement *M = &R->meas;
    char *ls = NULL, *le = NULL;
    int rc, f;
    if (!(R->f = so_fopen(R->path, "rb"))) return msg_add(R->msg, "%s: no such file", R->path), SO_CSV_ENOFILE;
    if (!(R->loc = so_c_locale()) || !(R->buf = (char *)malloc(SO_BLOCK + 1 + SO_PAD))) return out_of_memory(R->msg, R->path);
    R->cap = SO_BLOCK;
    memset(R->buf, 0, 1 + SO_PAD);
    if ((rc = next_line(R, &ls, &le)) < 0) return -rc;
    if (rc == 0) ls = le = R->buf;   /* an empty file: an empty header */
    if ((rc = parse_header(R, ls, le, expect_n)) != 0) return rc;
    while ((rc = next_line(R, &ls, &le)) > 0)
        if ((rc = parse_line(R, ls, le)) != 0) return rc;
    if (rc < 0) return -rc;
    M->rows = R->rows;
    for (f = 0; R->rows > 0 && (size_t)R->rows < R->cap_rows && f < SO_NCOL; f++) {   /* the spare rows back */
        double **a = col_array(M, f), *p;
        if (*a && (p = (double *)realloc(*a, (size_t)R->rows * (size_t)col_width(M, f) * sizeof(double))) != NULL) *a = p;
    }
    return check_rows(R);
}

int so_csv_read(const char *path, int32_t expect_n, so_measurement *out, char *err, size_t errlen)
{
    so_msg msg;
    so_reader R;
    int rc;
    msg_init(&msg, err, errlen);
    if (out) memset(out, 0, sizeof *out);
    if (!out || !path) return msg_add(&msg, "so_csv_read: NULL argument"), SO_CSV_EINVAL;
    memset(&R, 0, sizeof R);
    R.path = path;
    R.msg = &msg;
    if ((rc = read_file(&R, expect_n)) == 0) {
        *out = R.meas;
        memset(&R.meas, 0, sizeof R.meas);
    }
    so_measurement_free(&R.meas);
    if (R.f) fclose(R.f);
    if (R.loc) so_free_locale(R.loc);
    free(R.buf);
    free(R.names);
    free(R.cols);
    free(R.sorted);
    free(R.tmp);
    free(R.idx);
    return rc;
}

/* ======================================================================== the writer */

int64_t so_csv_header(const so_measurement *meas, char *out, size_t outlen)
{
    so_msg msg;
    int f;
    int64_t i, total = 0;
    msg_init(&msg, out, outlen);
    if (!meas || meas->r < 1 || meas->m < 1 || meas->n < 0) return -1;
    for (f = 0; f < SO_NCOL; f++) {
        const so_column *col = &so_columns[f];
        int64_t w = col_width(meas, f);
        int alone = col->naming == SO_ONE || (col->naming != SO_INDEXED && w == 1 &&
                    (col->naming == SO_FAMILY || so_columns[col->partner].naming != SO_INDEXED));
        for (i = 0; col_present(meas, f) && i < w; i++) {
            char tmp[48];
            int n = snprintf(tmp, sizeof tmp, "%s%s", total ? "," : "", col->name);
            if (!alone) n += snprintf(tmp + n, sizeof tmp - (size_t)n, "%lld", (long long)(i + 1));
            msg_add(&msg, "%s", tmp);
            total += n;
        }
    }
    return total;
}

/* The lines of meas into f through buf (cap bytes, the header in its first len); 0, or the family of a
   value that cannot be written (its sample and column in *k, *i), or -1 after a write error. */
static int write_rows(FILE *f, const so_measurement *meas, char *buf, size_t cap, size_t len, int64_t *k, int64_t *i)
{
    int c;
    for (*k = 0; *k < meas->rows; ++*k) {
        for (c = 0; c < SO_NCOL; c++) {
            const double *a = *col_array(meas, c);
            int64_t w = col_width(meas, c);
            for (*i = 0; col_present(meas, c) && *i < w; ++*i) {
                size_t n;
                if (cap - len < 440) {
                    if (fwrite(buf, 1, len, f) != len) return -1;
                    len = 0;
                }
                if (!(n = (so_columns[c].integer ? format_int : format_17g)(a[*k * w + *i], buf + len))) return c;
                len += n;
                buf[len++] = ',';
            }
        }
        buf[len - 1] = '\n';
    }
    return fwrite(buf, 1, len, f) == len ? 0 : -1;
}

int so_csv_write(const char *path, const so_measurement *meas, char *err, size_t errlen)
{
    so_msg msg;
    FILE *f = NULL;
    char *tmp = NULL, *buf = NULL;
    size_t plen, cap;
    int rc = SO_CSV_EIO, c = 0;
    int64_t hlen, k = 0, i = 0;
    const char *bad = NULL;
    msg_init(&msg, err, errlen);
    if (!path || !meas) return msg_add(&msg, "so_csv_write: NULL argument"), SO_CSV_EINVAL;
    if (meas->rows < 0 || meas->r < 1 || meas->m < 1 || meas->n < 0) bad = "rows >= 0, r >= 1, m >= 1 and n >= 0";
    for (c = 0; !bad && meas->rows > 0 && c < SO_NCOL; c++)
        if (col_present(meas, c) && !*col_array(meas, c)) bad = "every array of its columns";
    if (bad) return msg_add(&msg, "%s: cannot write the measurement: it needs %s", path, bad), SO_CSV_EINVAL;
    plen = strlen(path);
    hlen = so_csv_header(meas, NULL, 0);
    cap = ((size_t)1 << 20) + (size_t)hlen + 2;
    if (!(tmp = (char *)malloc(plen + 6)) || !(buf = (char *)malloc(cap))) {
        free(tmp);
        return out_of_memory(&msg, path);
    }
    memcpy(tmp, path, plen);
    memcpy(tmp + plen, ".part", 6);
    if (!(f = so_fopen(tmp, "wb"))) {
        msg_add(&msg, "%s: cannot be created", tmp);
        goto done;
    }
    so_csv_header(meas, buf, cap);
    buf[hlen] = '\n';
    c = write_rows(f, meas, buf, cap, (size_t)hlen + 1, &k, &i);
    if (fclose(f) != 0 && c == 0) c = -1;
    if (c > 0) {
        msg_add(&msg, "%s: sample %lld, %s", path, (long long)k, so_columns[c].name);
        if (meas->m > 1) msg_add(&msg, "%lld", (long long)(i + 1));
        msg_add(&msg, " = ");
        msg_repr_double(&msg, (*col_array(meas, c))[k * col_width(meas, c) + i]);
        msg_add(&msg, " cannot be written as an integer");
        rc = SO_CSV_EINVAL;
    } else if (c < 0) msg_add(&msg, "%s: write error", tmp);
    else if (so_replace(tmp, path) != 0) msg_add(&msg, "%s: cannot be replaced by %s", path, tmp);
    else rc = 0;
    if (rc) so_remove(tmp);
done:
    free(tmp);
    free(buf);
    return rc;
}
