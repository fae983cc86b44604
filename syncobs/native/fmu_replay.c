/* The MeasurementReplay FMU (docs/design.md §7, §8): a measurement file played back at the
 * communication points. Reals are held (the last sample at or before t) or linearly
 * interpolated; chi and the collision counter are always held, and so is the time of the
 * latest onset (0 and -1 when the file has no collision columns). der(F) is the slope of F
 * from the sample at or before t to the next (0 at the last): what a master passes to an FMU
 * that interpolates its inputs (fmi2SetRealInputDerivatives). The file is the parameter
 * `file`, or the one embedded in the resources at build time (data.csv). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csv.h"
#include "fmu.h"

#define SO_REPLAY_FIELDS(X) \
    X(file, SO_ONE, SO_PARAMETER) X(interpolation, SO_ONE, SO_PARAMETER) \
    X(F, SO_R, SO_OUTPUT, SO_REAL, "N", "measured input force F[{i}]") \
    X(chi, SO_M, SO_OUTPUT, SO_BOOLEAN, NULL, "measured contact signal of contact {i} (held)") \
    X(q, SO_N, SO_OUTPUT, SO_REAL, "m", "measured position q[{i}]") \
    X(u, SO_N, SO_OUTPUT, SO_REAL, "m/s", "measured velocity u[{i}]") \
    X(collisions, SO_M, SO_OUTPUT, SO_INTEGER, NULL, "measured onset counter of contact {i} (0 without collision " \
      "columns)") \
    X(t_collision, SO_M, SO_OUTPUT, SO_REAL, "s", "measured time of the latest onset of contact {i} (-1 before one " \
      "or without the column)") \
    X(F_rate, SO_R, SO_OUTPUT, SO_REAL, "N/s", "slope of F[{i}] to the next sample (connect it to an FMU's F_rate: " \
      "F at the steps' midpoints, second order)")

enum { SO_REPLAY_FIELDS(SO_FMU_FIELD_ENUM) F_COUNT };
static const so_fmu_field fields[] = {SO_REPLAY_FIELDS(SO_FMU_FIELD_ENTRY)};

#define SO_EMBEDDED_DATA "data.csv"
#define SO_REPLAY_SNAP 1e-3 /* samples: as the observer's tolerance on communication points, 1e-3 h */

typedef struct {
    so_measurement data;
    int32_t linear;
    double t_end;           /* the last sample, with the tolerance of a step that lands on it */
} so_replay;

static void put(so_fmu *fmu, int32_t field, int32_t width, const double *rows, int64_t k, double frac, int linear)
{
    int32_t i;
    for (i = 0; i < width; i++) {
        const double a = rows[k * width + i];
        so_fmu_set_output(fmu, field, i, linear ? (1.0 - frac) * a + frac * rows[(k + 1) * width + i] : a);
    }
}

/* The position of time t in samples: a time within SO_REPLAY_SNAP samples of a sample is that sample, so that
 * a master that adds up its time (t += h, drifting by rounding) gets the samples of one that counts them. */
static double position(const so_measurement *d, double t)
{
    const double pos = (t - d->t[0]) / d->h, nearest = floor(pos + 0.5);
    return fabs(pos - nearest) <= SO_REPLAY_SNAP ? nearest : pos;
}

/* The outputs at time t. */
static void update(so_fmu *fmu, so_replay *replay, double t)
{
    const so_measurement *d = &replay->data;
    const double pos = position(d, t);
    int64_t k = pos > 0.0 ? (int64_t)pos : 0;
    double frac;
    int linear;
    int32_t i;
    if (k > d->rows - 1) k = d->rows - 1;
    frac = pos - (double)k;
    linear = replay->linear && k < d->rows - 1 && frac > 0.0;
    put(fmu, F_F, d->r, d->F, k, frac, linear);
    put(fmu, F_chi, d->m, d->chi, k, frac, 0);
    if (d->n > 0) {
        put(fmu, F_q, d->n, d->q, k, frac, linear);
        put(fmu, F_u, d->n, d->u, k, frac, linear);
    }
    for (i = 0; i < d->m; i++) {
        so_fmu_set_output(fmu, F_collisions, i, d->collisions != NULL ? d->collisions[k * d->m + i] : 0.0);
        so_fmu_set_output(fmu, F_t_collision, i, d->t_collision != NULL ? d->t_collision[k * d->m + i] : -1.0);
    }
    for (i = 0; i < d->r; i++)
        so_fmu_set_output(fmu, F_F_rate, i, k < d->rows - 1 ? (d->F[(k + 1) * d->r + i] - d->F[k * d->r + i]) / d->h
                                                               : 0.0);
}

static int create(so_fmu *fmu)
{
    so_replay *replay = calloc(1, sizeof(so_replay));
    const char *file = so_fmu_string(fmu, F_file), *interpolation = so_fmu_item(fmu, F_interpolation);
    char path[SO_STRING_MAX + 64], err[2048];
    const so_measurement *d;
    fmu->model = replay;
    if (replay == NULL) return so_fmu_log(fmu, fmi2Error, "logStatusError", "out of memory"), -1;
    if (strcmp(interpolation, "hold") == 0) replay->linear = 0;
    else if (strcmp(interpolation, "linear") == 0) replay->linear = 1;
    else {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter interpolation = '%s' is not one of hold, linear",
                   interpolation);
        return -1;
    }
    if (file[0] != 0) snprintf(path, sizeof path, "%s", file);
    else snprintf(path, sizeof path, "%s/%s", fmu->resource_dir, SO_EMBEDDED_DATA);
    if (file[0] == 0) {
        FILE *probe = fopen(path, "rb");
        if (probe == NULL) {
            so_fmu_log(fmu, fmi2Error, "logStatusError",
                       "no data file: set the parameter 'file' (none was embedded at build time)");
            return -1;
        }
        fclose(probe);
    }
    {
        const size_t len = strlen(path);
        if (len >= 5 && (strcmp(path + len - 5, ".mcap") == 0 || strcmp(path + len - 5, ".MCAP") == 0)) {
            so_fmu_log(fmu, fmi2Error, "logStatusError",
                       "%s: the native replay reads the CSV of docs/design.md §8, not MCAP: convert it first "
                       "(syncobs.measurement.as_csv; syncobs run does it for its replays)", path);
            return -1;
        }
    }
    if (so_csv_read(path, fmu->d.n, &replay->data, err, sizeof err) != 0) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "%s", err);
        return -1;
    }
    d = &replay->data;
    if (d->r != fmu->d.r || d->m != fmu->d.m) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "%s: %d force and %d chi columns, the FMU was built for %d and %d",
                   path, d->r, d->m, fmu->d.r, fmu->d.m);
        return -1;
    }
    if (fmu->t0 < d->t[0] - 1e-9 * fmax(fabs(d->t[0]), d->h)) {
        char a[32], b[32];
        so_fmu_log(fmu, fmi2Error, "logStatusError", "%s: the data start at t = %s s, after the start time %s s",
                   path, so_repr_double(d->t[0], a, sizeof a), so_repr_double(fmu->t0, b, sizeof b));
        return -1;
    }
    replay->t_end = d->t[d->rows - 1] + fmax(1e-9 * fmax(fabs(d->t[d->rows - 1]), 1.0), SO_REPLAY_SNAP * d->h);
    update(fmu, replay, fmu->t0);
    return 0;
}

static void destroy(void *model) { so_measurement_free(&((so_replay *)model)->data); }

static int do_step(so_fmu *fmu, int64_t nsteps, double t_end)
{
    so_replay *replay = fmu->model;
    (void)nsteps;
    if (t_end > replay->t_end) {
        char a[32], b[32];
        so_fmu_log(fmu, fmi2Error, "logStatusError",
                   "step to t = %s s goes past the end of the data (last sample at %s s)",
                   so_repr_double(t_end, a, sizeof a), so_repr_double(replay->data.t[replay->data.rows - 1], b, sizeof b));
        return -1;
    }
    update(fmu, replay, t_end);
    return 0;
}

static int64_t state_size(const so_fmu *fmu)
{
    (void)fmu;
    return 0;
}

static void get_state(const so_fmu *fmu, double *out)
{
    (void)fmu;
    (void)out;
}

static int set_state(so_fmu *fmu, const double *in)
{
    (void)fmu;
    (void)in;
    return 0;
}

static double internal_step(const so_fmu *fmu)
{
    (void)fmu;
    return 0.0;
}

const so_fmu_kind so_replay_kind = {"replay", fields, F_COUNT, create, destroy, do_step, state_size, get_state,
                                    set_state, NULL, internal_step};
