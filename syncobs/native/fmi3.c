/* The FMI 3.0 co-simulation interface of the native FMUs, over the same instance as the FMI 2.0 layer
 * (fmu_instance.c: binding file, messages, FMU state) and the same kinds (SO_FMU_KINDS in fmu.h). An FMI 3.0
 * variable is an array when its binding file says so ("array <vr> <count>"): its value reference is that of its
 * first entry, and it addresses `count` consecutive values. The independent variable, time, has the value
 * reference one past the last (nvars; read only).
 *
 * Collisions as a clock: a kind with an output field `collisions` (the plant, the replay) has the output clock
 * `collision` (value reference nvars + 1), which ticks at the end of a doStep in which a counter rose, and the
 * clocked Int32 output `collision_contact` (nvars + 2: the contact of the latest onset, 1 ... m; 0 before any); a
 * kind with an input field `collisions` (the observers) has the input clock `collision`, whose clocked inputs are
 * `collisions` and `t_collision`. With eventModeUsed, a tick sets eventHandlingNeeded, and the master reads the
 * clock (fmi3GetClock, which deactivates it) and its variables in event mode. With earlyReturnAllowed, a kind with
 * the output clock and an internal step (the plant) returns early from fmi3DoStep at the end of the internal step
 * in which a counter rose (earlyReturn, lastSuccessfulTime), when its input rates F_rate are zero (held inputs:
 * each internal step then is the one of a whole step; a step with a slope runs whole).
 *
 * A bad call returns fmi3Error with a logged message and leaves the instance usable; NULL arguments never crash;
 * what the FMUs do not provide (model exchange, scheduled execution, intermediate update, clock intervals,
 * derivatives) returns fmi3Error and says so. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"
#include "fmi3Functions.h"

#define SO_FAIL (fmi3Status)so_fmu_fail
#define IN(mode) (1 << (mode))

/* The slow paths stay out of line, so that the usual call's one pass has a function of its own to be fast in. */
#if defined(__GNUC__)
#define SO_NOINLINE __attribute__((noinline))
#else
#define SO_NOINLINE
#endif
/* An array's few values (the positions, the contacts) copied without the unrolled loop's set-up. */
#if defined(__clang__)
#define SO_NO_UNROLL _Pragma("clang loop unroll(disable)")
#else
#define SO_NO_UNROLL
#endif

/* The layer's sender of so_fmu (fmu.h): logMessage, which takes plain text. */
static void send_fmi3(const so_fmu *fmu, fmi2Status status, const char *category, const char *text)
{
    ((fmi3LogMessageCallback)fmu->host_log)(fmu->host_env, (fmi3Status)status, category, text);
}

static fmi3Status require_mode(so_fmu *fmu, const char *call, int allowed)
{
    if (fmu == NULL) return fmi3Error;
    if (!(allowed & (1 << fmu->mode)))
        return SO_FAIL(fmu, "%s is not allowed in %s", call, so_fmu_mode_name(fmu->mode));
    return fmi3OK;
}

/* ---- life cycle -------------------------------------------------------------------- */

static int make_access(so_fmu *fmu);

/* The collision clock of an instance (fmu->layer). */
typedef struct {
    int32_t collisions, t_collision;  /* the kind's fields (collisions -1: no clock) */
    int32_t output;                   /* an output clock (plant, replay); else an input clock (observers) */
    int32_t event_mode;               /* the master uses event mode (eventModeUsed) */
    int32_t early_return;             /* the master allows an early return (earlyReturnAllowed) */
    int32_t rate;                     /* the kind's input field F_rate (-1: none) */
    int32_t n_rate;                   /* its entries (0: none) */
    const int32_t *rate_vr;           /* their value references */
    const int32_t *count_vr;          /* the value references of the m counters (NULL: no clock) */
    int32_t active;                   /* an output clock: ticked and not read since; an input clock: set */
    double before[];                  /* m: the counters at the step's start */
} clock3;

static int32_t field_of(const so_fmu_kind *kind, const char *name)
{
    int32_t f;
    for (f = 0; f < kind->nfields; f++)
        if (strcmp(kind->fields[f].name, name) == 0) return f;
    return -1;
}

/* The clock of a new instance: 0, or -1 when out of memory. */
static int make_clock(so_fmu *fmu, int event_mode, int early_return)
{
    clock3 *clock = calloc(1, sizeof(clock3) + sizeof(double) * (size_t)(fmu->d.m + 1));
    if (clock == NULL) return -1;
    clock->collisions = field_of(fmu->kind, "collisions");
    clock->t_collision = field_of(fmu->kind, "t_collision");
    if (clock->t_collision < 0) clock->collisions = -1;
    clock->output = clock->collisions >= 0 && fmu->kind->fields[clock->collisions].causality == SO_OUTPUT;
    clock->event_mode = event_mode;
    clock->early_return = early_return && clock->output;
    clock->rate = field_of(fmu->kind, "F_rate");
    if (clock->rate >= 0 && fmu->kind->fields[clock->rate].causality != SO_INPUT) clock->rate = -1;
    clock->n_rate = clock->rate >= 0 ? (int32_t)so_dim(fmu->kind->fields[clock->rate].size, &fmu->d) : 0;
    clock->rate_vr = clock->rate >= 0 ? fmu->vr_of[clock->rate] : NULL;
    clock->count_vr = clock->collisions >= 0 ? fmu->vr_of[clock->collisions] : NULL;
    fmu->layer = clock;
    return 0;
}

#define CLOCK(fmu) ((clock3 *)(fmu)->layer)
#define VR_CLOCK(fmu) ((fmu)->nvars + 1)
#define VR_CONTACT(fmu) ((fmu)->nvars + 2)

/* The contact of the latest onset (1 ... m; 0 before any): the one of the largest t_collision >= 0. */
static int32_t latest_contact(const so_fmu *fmu)
{
    const clock3 *clock = CLOCK(fmu);
    int32_t i, contact = 0;
    double latest = -1.0;
    for (i = 0; i < fmu->d.m; i++) {
        const double t = so_fmu_value(fmu, clock->t_collision, i);
        if (t >= 0.0 && t > latest) {
            latest = t;
            contact = i + 1;
        }
    }
    return contact;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    char err[2 * SO_STRING_MAX] = "";
    char *dir = NULL;
    so_fmu *fmu = NULL;
    (void)visible;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instanceName == NULL || instanceName[0] == 0) {
        so_message(err, sizeof err, "the instance name must be a non-empty string");
    } else if (nRequiredIntermediateVariables > 0) {
        so_message(err, sizeof err, "this FMU provides no intermediate update: no intermediate variable can be required");
    } else if (resourcePath == NULL || (dir = so_fmu_path_of_uri(resourcePath)) == NULL) {
        so_message(err, sizeof err, "bad resource path %s (expected the FMU's resources folder)",
                   resourcePath ? resourcePath : "(NULL)");
    } else {
        fmu = so_fmu_read_binding(dir, instantiationToken, err, sizeof err);
        if (fmu != NULL && !fmu->fmi3) {
            so_fmu_free(fmu);
            fmu = NULL;
            so_message(err, sizeof err, "the binding file in %s is not one of an FMI 3.0 FMU", dir);
        } else if (fmu != NULL && make_clock(fmu, eventModeUsed, earlyReturnAllowed) != 0) {
            so_fmu_free(fmu);
            fmu = NULL;
            so_message(err, sizeof err, "out of memory");
        } else if (fmu != NULL && eventModeUsed && CLOCK(fmu)->collisions < 0) {
            so_fmu_free(fmu);
            fmu = NULL;
            so_message(err, sizeof err, "this FMU has no clock and no event mode: eventModeUsed must be false");
        }
    }
    if (fmu != NULL) {
        fmu->instance_name = so_fmu_copy_string(instanceName);
        fmu->resource_dir = dir;
        dir = NULL;
        if (logMessage != NULL) {
            fmu->send = send_fmi3;
            fmu->state_calls = "fmi3GetFMUState or fmi3DeserializeFMUState";
            fmu->host_env = instanceEnvironment;
            fmu->host_log = (void (*)(void))logMessage;
        }
        fmu->logging_on = loggingOn;
        fmu->mode = SO_MODE_INSTANTIATED;
        if (fmu->instance_name == NULL || so_fmu_restore_start(fmu) != 0 || make_access(fmu) != 0) {
            so_fmu_free(fmu);
            fmu = NULL;
            so_message(err, sizeof err, "out of memory");
        }
    }
    free(dir);
    if (fmu == NULL && logMessage != NULL) {
        char message[sizeof err + 40];
        snprintf(message, sizeof message, "fmi3InstantiateCoSimulation: %s", err);
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", message);
    }
    return fmu;
}

void fmi3FreeInstance(fmi3Instance instance) { so_fmu_free((so_fmu *)instance); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    so_fmu *fmu = (so_fmu *)instance;
    (void)nCategories;
    (void)categories;
    if (fmu == NULL) return fmi3Error;
    fmu->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    so_fmu *fmu = (so_fmu *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    if (require_mode(fmu, "fmi3EnterInitializationMode", IN(SO_MODE_INSTANTIATED)) != fmi3OK) return fmi3Error;
    if (!isfinite(startTime)) return SO_FAIL(fmu, "start time %g must be finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return SO_FAIL(fmu, "stop time %g before the start time %g", stopTime, startTime);
    fmu->t0 = startTime;
    fmu->stop_defined = stopTimeDefined;
    fmu->stop_time = stopTime;
    fmu->mode = SO_MODE_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3ExitInitializationMode", IN(SO_MODE_INITIALIZATION)) != fmi3OK) return fmi3Error;
    if (so_fmu_exit_initialization(fmu) != fmi2OK) return fmi3Error;
    CLOCK(fmu)->active = 0;
    if (CLOCK(fmu)->event_mode) fmu->mode = SO_MODE_EVENT;  /* the master updates the discrete states first */
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3Terminate", IN(SO_MODE_STEPPING) | IN(SO_MODE_INITIALIZATION) | IN(SO_MODE_EVENT))
        != fmi3OK)
        return fmi3Error;
    fmu->mode = SO_MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (fmu == NULL) return fmi3Error;
    CLOCK(fmu)->active = 0;
    return (fmi3Status)so_fmu_reset(fmu);
}

/* ---- values ------------------------------------------------------------------------ */

/* The FMI 3.0 type of a variable: Float64, Int32, Enumeration (an Int64 at the interface), Boolean, String. */
typedef enum { T_FLOAT64, T_INT32, T_ENUMERATION, T_BOOLEAN, T_STRING, T_CLOCK } type3;
static const char *const type3_names[] = {"Float64", "Int32", "Enumeration", "Boolean", "String", "Clock"};

static type3 type_of(const so_var *v)
{
    switch (v->type) {
    case SO_REAL: return T_FLOAT64;
    case SO_INTEGER: return v->n_items > 0 ? T_ENUMERATION : T_INT32;
    case SO_BOOLEAN: return T_BOOLEAN;
    case SO_STRING: return T_STRING;
    }
    return T_FLOAT64;
}

/* Whether the variable at vr may be set now: no outputs; fixed parameters before initialization ends (the
 * instance not terminated: check_vr). */
static fmi3Status check_settable(so_fmu *fmu, const char *call, fmi3ValueReference vr)
{
    const so_var *v = &fmu->vars[vr];
    if (v->causality == SO_OUTPUT) return SO_FAIL(fmu, "%s: %s is an output and cannot be set", call, v->name);
    if (v->causality == SO_PARAMETER && v->fixed && (fmu->mode == SO_MODE_STEPPING || fmu->mode == SO_MODE_EVENT))
        return SO_FAIL(fmu, "%s: %s is a fixed parameter: it can only be set before fmi3ExitInitializationMode",
                       call, v->name);
    return fmi3OK;
}

/* The values the variable at value reference vr addresses (1 for time). */
/* fmu->access3[vr]: the type code (type3 + 1; 0: no FMI 3.0 variable at vr) and what may not set it. */
enum { ACCESS_TYPE = 7, ACCESS_OUTPUT = 8, ACCESS_FIXED = 16 };

/* fmu->access3 and the extents of time, the clock and the contact, for an instance just read. */
static int make_access(so_fmu *fmu)
{
    const clock3 *clock = CLOCK(fmu);
    int32_t *extent = realloc(fmu->extent, sizeof(int32_t) * ((size_t)fmu->nvars + 3));
    int32_t i;
    if (extent == NULL) return -1;
    fmu->extent = extent;
    fmu->access3 = malloc((size_t)fmu->nvars + 3);
    if (fmu->access3 == NULL) return -1;
    for (i = 0; i < fmu->nvars; i++) {
        const so_var *v = &fmu->vars[i];
        fmu->access3[i] = (uint8_t)(fmu->extent[i] == 0 ? 0
                                   : (type_of(v) + 1) | (v->causality == SO_OUTPUT ? ACCESS_OUTPUT : 0)
                                         | (v->causality == SO_PARAMETER && v->fixed ? ACCESS_FIXED : 0));
    }
    fmu->access3[fmu->nvars] = (T_FLOAT64 + 1) | ACCESS_OUTPUT;
    fmu->access3[VR_CLOCK(fmu)] = clock->collisions < 0 ? 0 : (T_CLOCK + 1) | (clock->output ? ACCESS_OUTPUT : 0);
    fmu->access3[VR_CONTACT(fmu)] = clock->output ? (T_INT32 + 1) | ACCESS_OUTPUT : 0;
    for (i = fmu->nvars; i < fmu->nvars + 3; i++) fmu->extent[i] = 1;
    return 0;
}

/* Why the variable at vr cannot be read as a `type`, or set now: logged, fmi3Error. */
static fmi3Status refuse(so_fmu *fmu, const char *call, fmi3ValueReference vr, type3 type)
{
    if (vr == (fmi3ValueReference)fmu->nvars) {
        if (type != T_FLOAT64) return SO_FAIL(fmu, "%s: time (value reference %u) is a Float64", call, vr);
        return SO_FAIL(fmu, "%s: time (value reference %u) is the independent variable", call, vr);
    }
    if (vr > (fmi3ValueReference)VR_CONTACT(fmu) || fmu->access3[vr] == 0)
        return SO_FAIL(fmu, "%s: unknown value reference %u", call, vr);
    if (vr == (fmi3ValueReference)VR_CLOCK(fmu))
        return SO_FAIL(fmu, "%s: collision (value reference %u) is a clock: fmi3%sClock", call, vr,
                       type == T_CLOCK ? "Get" : "Set/Get");
    if (vr == (fmi3ValueReference)VR_CONTACT(fmu))
        return SO_FAIL(fmu, "%s: collision_contact (value reference %u) is an Int32 output", call, vr);
    if (type_of(&fmu->vars[vr]) != type)
        return SO_FAIL(fmu, "%s: the variable of value reference %u (%s) is a %s, not a %s", call, vr,
                       fmu->vars[vr].name, type3_names[type_of(&fmu->vars[vr])], type3_names[type]);
    return check_settable(fmu, call, vr);
}

/* The value references name variables of `type` (time only to read it; when setting, variables that may be set
 * now), and nValues is the number of values they address. */
SO_NOINLINE static fmi3Status check_vr(so_fmu *fmu, const char *call, const fmi3ValueReference vr[], size_t nvr,
                           const void *values, size_t nValues, type3 type, int setting)
{
    size_t i, total = 0;
    unsigned refused = 0;
    if (fmu == NULL) return fmi3Error;
    if (nvr > 0 && (vr == NULL || values == NULL)) return SO_FAIL(fmu, "%s: NULL value reference or value array", call);
    if (setting) {
        if (fmu->mode == SO_MODE_TERMINATED) return SO_FAIL(fmu, "%s: the instance is terminated", call);
        refused = ACCESS_OUTPUT | (fmu->mode == SO_MODE_STEPPING || fmu->mode == SO_MODE_EVENT ? ACCESS_FIXED : 0);
    }
    for (i = 0; i < nvr; i++) {
        const unsigned a = vr[i] <= (fmi3ValueReference)VR_CONTACT(fmu) ? fmu->access3[vr[i]] : 0;
        if ((a & ACCESS_TYPE) != (unsigned)type + 1 || (a & refused)) return refuse(fmu, call, vr[i], type);
        total += (size_t)fmu->extent[vr[i]];
    }
    if (total != nValues)
        return SO_FAIL(fmu, "%s: %zu values for value references that address %zu", call, nValues, total);
    return fmi3OK;
}

/* Each value of the variables, in order: the loop of the getters and setters. */
#define FOR_VALUES(body)                                                       \
    {                                                                          \
        size_t i_, k_ = 0;                                                     \
        for (i_ = 0; i_ < nValueReferences; i_++) {                            \
            const int32_t first_ = (int32_t)valueReferences[i_];               \
            const int32_t n_ = fmu->extent[first_];                            \
            int32_t e_;                                                        \
            for (e_ = 0; e_ < n_; e_++, k_++) {                                \
                const int32_t at = first_ + e_;                                \
                const size_t k = k_;                                           \
                body;                                                          \
            }                                                                  \
        }                                                                      \
    }

/* The usual call, which passes, in one pass over its vector: 1 when every value reference names a variable of
 * `type` below nvars (not time, the clock or the contact) with none of the access bits `forbidden`, and they
 * address nValues values. 0 sends the call through check_vr, which says what is wrong (when anything is), and the
 * values through FOR_VALUES. */
static inline int passes(const so_fmu *fmu, const fmi3ValueReference vr[], size_t nvr, const void *values,
                         size_t nValues, type3 type, unsigned forbidden)
{
    const uint8_t *access;
    const int32_t *extent;
    fmi3ValueReference n;
    const unsigned mask = ACCESS_TYPE | forbidden;
    unsigned bad = 0;
    size_t i, total = 0;
    if (fmu == NULL || (nvr > 0 && (vr == NULL || values == NULL))) return 0;
    access = fmu->access3;
    extent = fmu->extent;
    n = (fmi3ValueReference)fmu->nvars;
    for (i = 0; i < nvr; i++) {
        const fmi3ValueReference r = vr[i];
        if (r >= n) return 0;
        bad |= ((unsigned)access[r] & mask) ^ ((unsigned)type + 1);
        total += (size_t)extent[r];
    }
    return bad == 0 && total == nValues;
}

/* The access bits that make a variable unsettable now (check_vr's `refused`; a terminated instance sets none). */
static inline unsigned unsettable(const so_fmu *fmu)
{
    return ACCESS_OUTPUT | (fmu->mode == SO_MODE_STEPPING || fmu->mode == SO_MODE_EVENT ? ACCESS_FIXED : 0);
}

static inline int all_finite(const fmi3Float64 x[], size_t n)
{
    size_t i;
    int finite = 1;
    for (i = 0; i < n; i++) finite &= isfinite(x[i]) != 0;
    return finite;
}

/* The values of a call that passes (a Float64, Int32 or Boolean, held as doubles) copied out: nValues == nvr
 * (scalars) value by value, else array by array. */
static inline void copy_out(const so_fmu *fmu, const fmi3ValueReference vr[], size_t nvr, void *values,
                            size_t nValues, type3 type)
{
    const double *x = fmu->values;
    size_t i, k = 0;
#define PUT(k, value)                                                          \
    do {                                                                       \
        if (type == T_FLOAT64) ((fmi3Float64 *)values)[k] = (value);           \
        else if (type == T_INT32) ((fmi3Int32 *)values)[k] = (fmi3Int32)(value); \
        else ((fmi3Boolean *)values)[k] = (value) != 0.0;                      \
    } while (0)
    if (nValues == nvr) {
        for (i = 0; i < nvr; i++) PUT(i, x[vr[i]]);
        return;
    }
    for (i = 0; i < nvr; i++) {
        const double *from = x + vr[i];
        const int32_t n = fmu->extent[vr[i]];
        int32_t e;
        SO_NO_UNROLL
        for (e = 0; e < n; e++, k++) PUT(k, from[e]);
    }
#undef PUT
}

/* The values of a call that passes, copied in (as copy_out). */
static inline void copy_in(so_fmu *fmu, const fmi3ValueReference vr[], size_t nvr, const void *values,
                           size_t nValues, type3 type)
{
    double *x = fmu->values;
    size_t i, k = 0;
#define GET(k)                                                                 \
    (type == T_FLOAT64 ? ((const fmi3Float64 *)values)[k]                      \
     : type == T_INT32 ? (double)((const fmi3Int32 *)values)[k]                \
     : ((const fmi3Boolean *)values)[k] ? 1.0 : 0.0)
    if (nValues == nvr) {
        for (i = 0; i < nvr; i++) x[vr[i]] = GET(i);
        return;
    }
    for (i = 0; i < nvr; i++) {
        double *to = x + vr[i];
        const int32_t n = fmu->extent[vr[i]];
        int32_t e;
        SO_NO_UNROLL
        for (e = 0; e < n; e++, k++) to[e] = GET(k);
    }
#undef GET
}

/* A getter: the usual call (fast: 1 for a Float64, Int32 or Boolean getter) in one pass, any other through
 * check_vr. */
#define GETTER(Name, ctype, type, expr, fast)                                                                   \
    SO_NOINLINE static fmi3Status get_checked_##Name(so_fmu *fmu, const fmi3ValueReference valueReferences[],    \
                                                     size_t nValueReferences, ctype values[], size_t nValues)    \
    {                                                                                                             \
        if (check_vr(fmu, "fmi3Get" #Name, valueReferences, nValueReferences, values, nValues, type, 0) != fmi3OK) \
            return fmi3Error;                                                                                     \
        FOR_VALUES(values[k] = (expr))                                                                            \
        return fmi3OK;                                                                                            \
    }                                                                                                             \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference valueReferences[],                   \
                             size_t nValueReferences, ctype values[], size_t nValues)                             \
    {                                                                                                             \
        so_fmu *fmu = (so_fmu *)instance;                                                                         \
        if ((fast) && passes(fmu, valueReferences, nValueReferences, values, nValues, type, 0)) {                 \
            copy_out(fmu, valueReferences, nValueReferences, values, nValues, type);                              \
            return fmi3OK;                                                                                        \
        }                                                                                                         \
        return get_checked_##Name(fmu, valueReferences, nValueReferences, values, nValues);                       \
    }

GETTER(Float64, fmi3Float64, T_FLOAT64, at == fmu->nvars ? fmu->time : fmu->values[at], 1)
GETTER(Int32, fmi3Int32, T_INT32, at == VR_CONTACT(fmu) ? latest_contact(fmu) : (fmi3Int32)fmu->values[at], 1)
GETTER(Int64, fmi3Int64, T_ENUMERATION, (fmi3Int64)fmu->values[at], 0)
GETTER(Boolean, fmi3Boolean, T_BOOLEAN, fmu->values[at] != 0.0, 1)
GETTER(String, fmi3String, T_STRING, fmu->strings[at] != NULL ? fmu->strings[at] : "", 0)

/* A setter: the usual call (fast: 1 for a Float64, Int32 or Boolean setter, whose `check` is finiteness or none)
 * in one pass; any other: `check` on each value (k, at) before anything is stored. */
#define SETTER(Name, ctype, type, check, store, fast)                                                     \
    SO_NOINLINE static fmi3Status set_checked_##Name(so_fmu *fmu, const fmi3ValueReference valueReferences[],    \
                                                     size_t nValueReferences, const ctype values[],             \
                                                     size_t nValues)                                              \
    {                                                                                                             \
        if (check_vr(fmu, "fmi3Set" #Name, valueReferences, nValueReferences, values, nValues, type, 1) != fmi3OK) \
            return fmi3Error;                                                                                     \
        FOR_VALUES(check)                                                                                         \
        FOR_VALUES(store)                                                                                         \
        return fmi3OK;                                                                                            \
    }                                                                                                             \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference valueReferences[],                   \
                             size_t nValueReferences, const ctype values[], size_t nValues)                       \
    {                                                                                                             \
        so_fmu *fmu = (so_fmu *)instance;                                                                         \
        if ((fast) && fmu != NULL && fmu->mode != SO_MODE_TERMINATED                                              \
            && passes(fmu, valueReferences, nValueReferences, values, nValues, type, unsettable(fmu))             \
            && (type != T_FLOAT64 || all_finite((const fmi3Float64 *)(const void *)values, nValues))) {           \
            copy_in(fmu, valueReferences, nValueReferences, values, nValues, type);                               \
            return fmi3OK;                                                                                        \
        }                                                                                                         \
        return set_checked_##Name(fmu, valueReferences, nValueReferences, values, nValues);                       \
    }

static fmi3Status bad_float(so_fmu *fmu, int32_t at, double x)
{
    char a[32];
    return SO_FAIL(fmu, "fmi3SetFloat64: %s = %s is not finite", fmu->vars[at].name, so_repr_double(x, a, sizeof a));
}

static fmi3Status bad_item(so_fmu *fmu, int32_t at, long long x)
{
    const so_var *v = &fmu->vars[at];
    char items[1024] = "";
    int32_t j;
    for (j = 0; j < v->n_items; j++) {
        size_t used = strlen(items);
        snprintf(items + used, sizeof items - used, "%s%d (%s)", j ? ", " : "", (int)(j + 1), v->items[j]);
    }
    return SO_FAIL(fmu, "fmi3SetInt64: %s = %lld is not an item of its Enumeration: %s", v->name, x, items);
}

static fmi3Status bad_string(so_fmu *fmu, int32_t at, const char *s)
{
    if (s == NULL) return SO_FAIL(fmu, "fmi3SetString: NULL string for %s", fmu->vars[at].name);
    return SO_FAIL(fmu, "fmi3SetString: %s is longer than %d bytes", fmu->vars[at].name, SO_STRING_MAX - 1);
}

static fmi3Status store_string(so_fmu *fmu, int32_t at, const char *s)
{
    char *copy = so_fmu_copy_string(s);
    if (copy == NULL) return SO_FAIL(fmu, "out of memory");
    free(fmu->strings[at]);
    fmu->strings[at] = copy;
    return fmi3OK;
}

SETTER(Float64, fmi3Float64, T_FLOAT64, if (!isfinite(values[k])) return bad_float(fmu, at, values[k]),
       fmu->values[at] = values[k], 1)
SETTER(Int32, fmi3Int32, T_INT32, ((void)at, (void)k), fmu->values[at] = values[k], 1)
SETTER(Int64, fmi3Int64, T_ENUMERATION,
       if (values[k] < 1 || values[k] > fmu->vars[at].n_items) return bad_item(fmu, at, (long long)values[k]),
       fmu->values[at] = (double)values[k], 0)
SETTER(Boolean, fmi3Boolean, T_BOOLEAN, ((void)at, (void)k), fmu->values[at] = values[k] ? 1.0 : 0.0, 1)
SETTER(String, fmi3String, T_STRING,
       if (values[k] == NULL || strlen(values[k]) >= SO_STRING_MAX) return bad_string(fmu, at, values[k]),
       if (store_string(fmu, at, values[k]) != fmi3OK) return fmi3Error, 0)

/* ---- stepping ---------------------------------------------------------------------- */

/* Whether a collisions counter rose since clock->before. */
static int counter_rose(const so_fmu *fmu)
{
    const clock3 *clock = CLOCK(fmu);
    int32_t i;
    for (i = 0; i < fmu->d.m; i++)
        if (fmu->values[clock->count_vr[i]] > clock->before[i]) return 1;
    return 0;
}

/* Whether this step may return early: allowed, an internal step, held inputs. */
static int may_return_early(const so_fmu *fmu)
{
    const clock3 *clock = CLOCK(fmu);
    int32_t i;
    if (!clock->early_return) return 0;
    for (i = 0; i < clock->n_rate; i++)
        if (fmu->values[clock->rate_vr[i]] != 0.0) return 0;
    return fmu->kind->internal_step(fmu) > 0.0;
}

/* The step one internal step at a time, up to the end of the one in which a counter rose: *early when that is
 * before the step's end. */
static fmi3Status step_to_onset(so_fmu *fmu, double t, double step, fmi3Boolean *early)
{
    const double h = fmu->kind->internal_step(fmu);
    int64_t j, n;
    char a[32], b[32];
    if (!isfinite(t) || fabs(t - fmu->time) > 1e-9 * fmax(fabs(fmu->time), 1.0) + 1e-3 * h)
        return SO_FAIL(fmu, "fmi3DoStep at t = %s s, but the FMU is at t = %s s", so_repr_double(t, a, sizeof a),
                       so_repr_double(fmu->time, b, sizeof b));
    if ((n = so_fmu_steps_in(fmu, step, h)) < 0) return fmi3Error;
    for (j = 0; j < n; j++) {
        if (so_fmu_do_step(fmu, "fmi3DoStep", fmu->time, h) != fmi2OK) return fmi3Error;
        if (counter_rose(fmu)) {
            *early = j < n - 1;
            return fmi3OK;
        }
    }
    return fmi3OK;
}


fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    so_fmu *fmu = (so_fmu *)instance;
    fmi3Status status;
    clock3 *clock;
    int32_t i;
    int ticked;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (require_mode(fmu, "fmi3DoStep", IN(SO_MODE_STEPPING)) != fmi3OK) return fmi3Error;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL || lastSuccessfulTime == NULL)
        return SO_FAIL(fmu, "fmi3DoStep: NULL output argument");
    clock = CLOCK(fmu);
    *earlyReturn = fmi3False;
    if (clock->output)
        for (i = 0; i < fmu->d.m; i++) clock->before[i] = fmu->values[clock->count_vr[i]];
    if (may_return_early(fmu))
        status = step_to_onset(fmu, currentCommunicationPoint, communicationStepSize, earlyReturn);
    else
        status = (fmi3Status)so_fmu_do_step(fmu, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    ticked = clock->output && status == fmi3OK && counter_rose(fmu);
    if (ticked) clock->active = 1;
    *eventHandlingNeeded = clock->event_mode && ticked;  /* an event of this step only, read or not */
    *terminateSimulation = fmi3False;
    *lastSuccessfulTime = fmu->time;
    return status;
}

/* ---- event mode and the collision clock ------------------------------------------------ */

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3EnterEventMode", IN(SO_MODE_STEPPING)) != fmi3OK) return fmi3Error;
    if (!CLOCK(fmu)->event_mode)
        return SO_FAIL(fmu, "fmi3EnterEventMode: the instance was made with eventModeUsed false");
    fmu->mode = SO_MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3EnterStepMode", IN(SO_MODE_EVENT)) != fmi3OK) return fmi3Error;
    if (!CLOCK(fmu)->output) CLOCK(fmu)->active = 0;  /* an input clock ticks for one event */
    fmu->mode = SO_MODE_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3UpdateDiscreteStates", IN(SO_MODE_EVENT)) != fmi3OK) return fmi3Error;
    if (discreteStatesNeedUpdate == NULL || terminateSimulation == NULL || nominalsOfContinuousStatesChanged == NULL
        || valuesOfContinuousStatesChanged == NULL || nextEventTimeDefined == NULL || nextEventTime == NULL)
        return SO_FAIL(fmu, "fmi3UpdateDiscreteStates: NULL output argument");
    *discreteStatesNeedUpdate = *terminateSimulation = *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* The value references are the collision clock (of the causality `output`), in event mode. */
static fmi3Status check_clock(so_fmu *fmu, const char *call, const fmi3ValueReference vr[], size_t nvr,
                              const void *values, int output)
{
    size_t i;
    if (require_mode(fmu, call, IN(SO_MODE_EVENT)) != fmi3OK) return fmi3Error;
    if (nvr > 0 && (vr == NULL || values == NULL)) return SO_FAIL(fmu, "%s: NULL value reference or value array", call);
    for (i = 0; i < nvr; i++) {
        if (vr[i] != (fmi3ValueReference)VR_CLOCK(fmu) || CLOCK(fmu)->collisions < 0)
            return SO_FAIL(fmu, "%s: value reference %u is not a clock (the collision clock is %d)", call, vr[i],
                           (int)VR_CLOCK(fmu));
        if (CLOCK(fmu)->output != output)
            return SO_FAIL(fmu, "%s: the collision clock of this FMU is an %s clock", call,
                           CLOCK(fmu)->output ? "output" : "input");
    }
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    so_fmu *fmu = (so_fmu *)instance;
    size_t i;
    if (check_clock(fmu, "fmi3GetClock", valueReferences, nValueReferences, values, 1) != fmi3OK) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) values[i] = CLOCK(fmu)->active;
    CLOCK(fmu)->active = 0;  /* an output clock is deactivated by reading it */
    return fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    so_fmu *fmu = (so_fmu *)instance;
    size_t i;
    if (check_clock(fmu, "fmi3SetClock", valueReferences, nValueReferences, values, 0) != fmi3OK) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) CLOCK(fmu)->active = CLOCK(fmu)->active || values[i];
    return fmi3OK;
}

/* ---- FMU state ----------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3GetFMUState", ~IN(SO_MODE_EVENT)) != fmi3OK) return fmi3Error;
    return (fmi3Status)so_fmu_get_state(fmu, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (require_mode(fmu, "fmi3SetFMUState", ~IN(SO_MODE_EVENT)) != fmi3OK) return fmi3Error;
    CLOCK(fmu)->active = 0;
    return (fmi3Status)so_fmu_set_state(fmu, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (fmu == NULL) return fmi3Error;
    return (fmi3Status)so_fmu_free_state(fmu, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (fmu == NULL) return fmi3Error;
    if (size == NULL) return SO_FAIL(fmu, "fmi3SerializedFMUStateSize: NULL argument");
    return (fmi3Status)so_fmu_state_bytes(fmu, "fmi3SerializedFMUStateSize", FMUState, NULL, 0, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (fmu == NULL) return fmi3Error;
    if (serializedState == NULL) return SO_FAIL(fmu, "fmi3SerializeFMUState: NULL argument");
    return (fmi3Status)so_fmu_state_bytes(fmu, "fmi3SerializeFMUState", FMUState, serializedState, size, NULL);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    so_fmu *fmu = (so_fmu *)instance;
    if (fmu == NULL) return fmi3Error;
    return (fmi3Status)so_fmu_deserialize_state(fmu, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---- what the FMUs do not provide ------------------------------------------------------- */

static fmi3Status not_provided(fmi3Instance instance, const char *call, const char *what)
{
    return SO_FAIL((so_fmu *)instance, "%s: %s", call, what);
}

#define NO_ME "this FMU is for co-simulation only (no model exchange)"
#define NO_SE "this FMU is for co-simulation only (no scheduled execution)"
#define NO_CLOCK "the collision clock is triggered: it has no interval or shift"
#define NO_EVENT "this FMU has no event mode (hasEventMode=\"false\")"
#define NO_TYPE "this FMU has no variable of this type"
#define NOT_PROVIDED(call, what, params, ...) \
    fmi3Status call params { __VA_ARGS__; return not_provided(instance, #call, what); }
#define UNUSED_VALUES (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateModelExchange: " NO_ME);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateScheduledExecution: " NO_SE);
    return NULL;
}

NOT_PROVIDED(fmi3EnterConfigurationMode, "this FMU has no structural parameters", (fmi3Instance instance), (void)0)
NOT_PROVIDED(fmi3ExitConfigurationMode, "this FMU has no structural parameters", (fmi3Instance instance), (void)0)
NOT_PROVIDED(fmi3EvaluateDiscreteStates, NO_EVENT, (fmi3Instance instance), (void)0)

#define NO_GETTER(Name, ctype) \
    NOT_PROVIDED(fmi3Get##Name, NO_TYPE, (fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                 size_t nValueReferences, ctype values[], size_t nValues), UNUSED_VALUES)
#define NO_SETTER(Name, ctype) \
    NOT_PROVIDED(fmi3Set##Name, NO_TYPE, (fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                 size_t nValueReferences, const ctype values[], size_t nValues), UNUSED_VALUES)
#define NO_TYPE_ACCESS(Name, ctype) NO_GETTER(Name, ctype) NO_SETTER(Name, ctype)
NO_TYPE_ACCESS(Float32, fmi3Float32)
NO_TYPE_ACCESS(Int8, fmi3Int8)
NO_TYPE_ACCESS(UInt8, fmi3UInt8)
NO_TYPE_ACCESS(Int16, fmi3Int16)
NO_TYPE_ACCESS(UInt16, fmi3UInt16)
NO_TYPE_ACCESS(UInt32, fmi3UInt32)
NO_TYPE_ACCESS(UInt64, fmi3UInt64)

NOT_PROVIDED(fmi3GetBinary, NO_TYPE,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              size_t valueSizes[], fmi3Binary values[], size_t nValues),
             UNUSED_VALUES; (void)valueSizes)
NOT_PROVIDED(fmi3SetBinary, NO_TYPE,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const size_t valueSizes[], const fmi3Binary values[], size_t nValues),
             UNUSED_VALUES; (void)valueSizes)
NOT_PROVIDED(fmi3GetIntervalDecimal, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]),
             (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers)
NOT_PROVIDED(fmi3GetIntervalFraction, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]),
             (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers)
NOT_PROVIDED(fmi3GetShiftDecimal, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3Float64 shifts[]),
             (void)valueReferences; (void)nValueReferences; (void)shifts)
NOT_PROVIDED(fmi3GetShiftFraction, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
             (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions)
NOT_PROVIDED(fmi3SetIntervalDecimal, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3Float64 intervals[]),
             (void)valueReferences; (void)nValueReferences; (void)intervals)
NOT_PROVIDED(fmi3SetIntervalFraction, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
             (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions)
NOT_PROVIDED(fmi3SetShiftDecimal, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3Float64 shifts[]),
             (void)valueReferences; (void)nValueReferences; (void)shifts)
NOT_PROVIDED(fmi3SetShiftFraction, NO_CLOCK,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
             (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions)
NOT_PROVIDED(fmi3ActivateModelPartition, NO_SE,
             (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime),
             (void)clockReference; (void)activationTime)

NOT_PROVIDED(fmi3GetNumberOfVariableDependencies, "variable dependencies are in the modelDescription only",
             (fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies),
             (void)valueReference; (void)nDependencies)
NOT_PROVIDED(fmi3GetVariableDependencies, "variable dependencies are in the modelDescription only",
             (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
              fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
              fmi3DependencyKind dependencyKinds[], size_t nDependencies),
             (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
             (void)dependencyKinds; (void)nDependencies)
#define DERIVATIVE_PARAMS                                                                                      \
    (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], \
     size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
#define DERIVATIVE_UNUSED \
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; \
    (void)nSensitivity
NOT_PROVIDED(fmi3GetDirectionalDerivative, "directional derivatives are not provided", DERIVATIVE_PARAMS,
             DERIVATIVE_UNUSED)
NOT_PROVIDED(fmi3GetAdjointDerivative, "adjoint derivatives are not provided", DERIVATIVE_PARAMS, DERIVATIVE_UNUSED)
NOT_PROVIDED(fmi3GetOutputDerivatives, "output derivatives are not provided",
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues),
             UNUSED_VALUES; (void)orders)

NOT_PROVIDED(fmi3EnterContinuousTimeMode, NO_ME, (fmi3Instance instance), (void)0)
NOT_PROVIDED(fmi3CompletedIntegratorStep, NO_ME,
             (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
              fmi3Boolean *terminateSimulation),
             (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation)
NOT_PROVIDED(fmi3SetTime, NO_ME, (fmi3Instance instance, fmi3Float64 time), (void)time)
NOT_PROVIDED(fmi3SetContinuousStates, NO_ME,
             (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates),
             (void)continuousStates; (void)nContinuousStates)
NOT_PROVIDED(fmi3GetContinuousStateDerivatives, NO_ME,
             (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates),
             (void)derivatives; (void)nContinuousStates)
NOT_PROVIDED(fmi3GetEventIndicators, NO_ME,
             (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators),
             (void)eventIndicators; (void)nEventIndicators)
NOT_PROVIDED(fmi3GetContinuousStates, NO_ME,
             (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates),
             (void)continuousStates; (void)nContinuousStates)
NOT_PROVIDED(fmi3GetNominalsOfContinuousStates, NO_ME,
             (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates),
             (void)nominals; (void)nContinuousStates)
NOT_PROVIDED(fmi3GetNumberOfEventIndicators, NO_ME, (fmi3Instance instance, size_t *nEventIndicators),
             (void)nEventIndicators)
NOT_PROVIDED(fmi3GetNumberOfContinuousStates, NO_ME, (fmi3Instance instance, size_t *nContinuousStates),
             (void)nContinuousStates)
