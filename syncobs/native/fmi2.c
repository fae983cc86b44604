/* The FMI 2.0 co-simulation interface of the native FMUs: the state machine, the checks of every
 * call and the values by value reference, over the instance of fmu_instance.c (binding file, messages,
 * FMU state). Written once for all the kinds (SO_FMU_KINDS in fmu.h); a bad call returns fmi2Error with a
 * logged message and leaves the instance usable; NULL arguments never crash. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

/* ---- messages ------------------------------------------------------------------ */

/* The logger's message is a format string (FMI 2.0): the text goes with every '%' doubled, and no
 * further argument, which also suits hosts that print it as it is. */
static void send_to_logger(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status, const char *category,
                 const char *text)
{
    char escaped[4 * SO_STRING_MAX];
    size_t i = 0;
    for (; *text && i + 2 < sizeof escaped; text++) {
        if (*text == '%') escaped[i++] = '%';
        escaped[i++] = *text;
    }
    escaped[i] = 0;
    cb->logger(cb->componentEnvironment, name, status, category, escaped);
}

/* The layer's sender of so_fmu (fmu.h): the instance's FMI 2.0 logger. */
static void send_fmi2(const so_fmu *fmu, fmi2Status status, const char *category, const char *text)
{
    if (fmu->callbacks.logger != NULL) send_to_logger(&fmu->callbacks, fmu->instance_name, status, category, text);
}

/* ---- life cycle -------------------------------------------------------------------- */

static int index_access(so_fmu *fmu);

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char err[2 * SO_STRING_MAX] = "";
    char *dir = NULL;
    so_fmu *fmu = NULL;
    const char *name = instanceName != NULL ? instanceName : "(NULL)";
    (void)visible;
    if (instanceName == NULL || instanceName[0] == 0) {
        so_message(err, sizeof err, "the instance name must be a non-empty string");
    } else if (fmuType != fmi2CoSimulation) {
        so_message(err, sizeof err, "this FMU supports co-simulation only");
    } else if (fmuResourceLocation == NULL || (dir = so_fmu_path_of_uri(fmuResourceLocation)) == NULL) {
        so_message(err, sizeof err, "bad resource location %s (expected a file:// URI of the FMU's resources folder)",
                   fmuResourceLocation ? fmuResourceLocation : "(NULL)");
    } else {
        fmu = so_fmu_read_binding(dir, fmuGUID, err, sizeof err);
    }
    if (fmu != NULL) {
        fmu->instance_name = so_fmu_copy_string(instanceName);
        fmu->resource_dir = dir;
        dir = NULL;
        if (functions != NULL) fmu->callbacks = *functions;
        fmu->send = send_fmi2;
        fmu->state_calls = "fmi2GetFMUstate or fmi2DeSerializeFMUstate";
        fmu->logging_on = loggingOn != fmi2False;
        fmu->mode = SO_MODE_INSTANTIATED;
        if (fmu->instance_name == NULL || so_fmu_restore_start(fmu) != 0 || index_access(fmu) != 0) {
            so_fmu_free(fmu);
            fmu = NULL;
            so_message(err, sizeof err, "out of memory");
        }
    }
    free(dir);
    if (fmu == NULL && functions != NULL && functions->logger != NULL) {
        char message[sizeof err + 32];
        snprintf(message, sizeof message, "fmi2Instantiate: %s", err);
        send_to_logger(functions, name, fmi2Error, "logStatusError", message);
    }
    return fmu;
}

void fmi2FreeInstance(fmi2Component c)
{
    so_fmu_free((so_fmu *)c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    so_fmu *fmu = (so_fmu *)c;
    (void)nCategories;
    (void)categories;
    if (fmu == NULL) return fmi2Error;
    fmu->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

static fmi2Status require_mode(so_fmu *fmu, const char *call, int allowed)
{
    if (fmu == NULL) return fmi2Error;
    if (!(allowed & (1 << fmu->mode)))
        return so_fmu_fail(fmu, "%s is not allowed in %s", call, so_fmu_mode_name(fmu->mode));
    return fmi2OK;
}

#define IN(mode) (1 << (mode))

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    so_fmu *fmu = (so_fmu *)c;
    (void)toleranceDefined;
    (void)tolerance;
    if (require_mode(fmu, "fmi2SetupExperiment", IN(SO_MODE_INSTANTIATED)) != fmi2OK) return fmi2Error;
    if (!isfinite(startTime)) return so_fmu_fail(fmu, "start time %g must be finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime)) return so_fmu_fail(fmu, "stop time %g before the start time %g", stopTime, startTime);
    fmu->t0 = startTime;
    fmu->stop_defined = stopTimeDefined != fmi2False;
    fmu->stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    so_fmu *fmu = (so_fmu *)c;
    if (require_mode(fmu, "fmi2EnterInitializationMode", IN(SO_MODE_INSTANTIATED)) != fmi2OK) return fmi2Error;
    fmu->mode = SO_MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    so_fmu *fmu = (so_fmu *)c;
    if (require_mode(fmu, "fmi2ExitInitializationMode", IN(SO_MODE_INITIALIZATION)) != fmi2OK) return fmi2Error;
    return so_fmu_exit_initialization(fmu);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    so_fmu *fmu = (so_fmu *)c;
    if (require_mode(fmu, "fmi2Terminate", IN(SO_MODE_STEPPING) | IN(SO_MODE_INITIALIZATION)) != fmi2OK)
        return fmi2Error;
    fmu->mode = SO_MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    so_fmu *fmu = (so_fmu *)c;
    return fmu == NULL ? fmi2Error : so_fmu_reset(fmu);
}

/* ---- values ------------------------------------------------------------------------ */

static const char *type_name(so_type t)
{
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    return names[t];
}

/* A variable's access for the checks of a call, by value reference (fmu->access; the entry past the last is 0): its
 * type, and the bits a call may forbid. */
enum {
    SO_ACCESS_TYPE = 3,               /* its so_type */
    SO_ACCESS_OUTPUT = 4,             /* an output: never set */
    SO_ACCESS_FIXED = 8,              /* a fixed parameter: set only before fmi2ExitInitializationMode */
    SO_ACCESS_NOT_INPUT = 16,         /* no input: no derivative */
    SO_ACCESS_ITEMS = 32,             /* an Enumeration: its value checked against its items */
    SO_ACCESS_VAR = 64                /* every variable */
};

static int index_access(so_fmu *fmu)
{
    int32_t i;
    fmu->access = calloc((size_t)fmu->nvars + 1, 1);
    if (fmu->access == NULL) return -1;
    for (i = 0; i < fmu->nvars; i++) {
        const so_var *v = &fmu->vars[i];
        fmu->access[i] = (uint8_t)((unsigned)v->type | SO_ACCESS_VAR
                                   | (v->causality == SO_OUTPUT ? SO_ACCESS_OUTPUT : 0)
                                   | (v->causality == SO_PARAMETER && v->fixed ? SO_ACCESS_FIXED : 0)
                                   | (v->causality != SO_INPUT ? SO_ACCESS_NOT_INPUT : 0)
                                   | (v->n_items > 0 ? SO_ACCESS_ITEMS : 0));
    }
    return 0;
}

/* The usual call, which passes, in one pass over its vector: 1 when every value reference names a variable of
 * `type` with none of the access bits `forbidden`. 0 sends the call through the checks value by value, which say
 * what is wrong (when anything is). */
static inline int passes(const so_fmu *fmu, const fmi2ValueReference vr[], size_t nvr, const void *values,
                         so_type type, unsigned forbidden)
{
    const uint8_t *access;
    fmi2ValueReference n;
    const unsigned mask = SO_ACCESS_TYPE | forbidden;
    unsigned bad = 0;
    size_t i;
    if (fmu == NULL || (nvr > 0 && (vr == NULL || values == NULL))) return 0;
    access = fmu->access;
    n = (fmi2ValueReference)fmu->nvars;
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r >= n) return 0;
        bad |= ((unsigned)access[r] & mask) ^ (unsigned)type;
    }
    return bad == 0;
}

static inline int all_finite(const fmi2Real x[], size_t n)
{
    size_t i;
    int finite = 1;
    for (i = 0; i < n; i++) finite &= isfinite(x[i]) != 0;
    return finite;
}

/* The slow paths of the checks stay out of line, so that the usual call's one pass inlines into each entry point. */
#if defined(__GNUC__)
#define SO_NOINLINE __attribute__((noinline))
#else
#define SO_NOINLINE
#endif

SO_NOINLINE static fmi2Status check_vr(so_fmu *fmu, const char *call, const fmi2ValueReference vr[], size_t nvr,
                                       const void *values, so_type type)
{
    size_t i;
    if (fmu == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || values == NULL)) return so_fmu_fail(fmu, "%s: NULL value reference or value array", call);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)fmu->nvars) return so_fmu_fail(fmu, "%s: unknown value reference %u", call, vr[i]);
        if (fmu->vars[vr[i]].type != type)
            return so_fmu_fail(fmu, "%s: %s (value reference %u) is a %s, not a %s", call, fmu->vars[vr[i]].name, vr[i],
                           type_name(fmu->vars[vr[i]].type), type_name(type));
    }
    return fmi2OK;
}

/* Whether variable vr may be set now (FMI 2.0: no outputs; fixed parameters before initialization ends). */
static fmi2Status check_settable(so_fmu *fmu, const char *call, fmi2ValueReference vr)
{
    const so_var *v = &fmu->vars[vr];
    if (fmu->mode == SO_MODE_TERMINATED) return so_fmu_fail(fmu, "%s: the instance is terminated", call);
    if (v->causality == SO_OUTPUT) return so_fmu_fail(fmu, "%s: %s is an output and cannot be set", call, v->name);
    if (v->causality == SO_PARAMETER && v->fixed && fmu->mode == SO_MODE_STEPPING)
        return so_fmu_fail(fmu, "%s: %s is a fixed parameter: it can only be set before fmi2ExitInitializationMode",
                       call, v->name);
    return fmi2OK;
}

/* The access bits that make a variable unsettable now (check_settable), and those whose value needs a check of its
 * own (an Enumeration's items). */
static unsigned unsettable(const so_fmu *fmu)
{
    if (fmu->mode == SO_MODE_TERMINATED) return SO_ACCESS_VAR;
    return SO_ACCESS_OUTPUT | SO_ACCESS_ITEMS | (fmu->mode == SO_MODE_STEPPING ? SO_ACCESS_FIXED : 0);
}

/* The check of value i of an fmi2Set<type> call beyond its variable being settable (NULL: none). */
typedef fmi2Status (*so_value_check)(so_fmu *fmu, const so_var *v, const void *values, size_t i);

static fmi2Status real_value(so_fmu *fmu, const so_var *v, const void *values, size_t i)
{
    const fmi2Real x = ((const fmi2Real *)values)[i];
    char a[32];
    if (!isfinite(x))
        return so_fmu_fail(fmu, "fmi2SetReal: %s = %s is not finite", v->name, so_repr_double(x, a, sizeof a));
    return fmi2OK;
}

static fmi2Status integer_value(so_fmu *fmu, const so_var *v, const void *values, size_t i)
{
    const fmi2Integer x = ((const fmi2Integer *)values)[i];
    if (v->n_items > 0 && (x < 1 || x > v->n_items)) {
        char items[1024] = "";
        int32_t k;
        for (k = 0; k < v->n_items; k++) {
            size_t used = strlen(items);
            snprintf(items + used, sizeof items - used, "%s%d (%s)", k ? ", " : "", (int)(k + 1), v->items[k]);
        }
        return so_fmu_fail(fmu, "fmi2SetInteger: %s = %d is not an item of its Enumeration: %s", v->name, (int)x, items);
    }
    return fmi2OK;
}

static fmi2Status string_value(so_fmu *fmu, const so_var *v, const void *values, size_t i)
{
    const fmi2String x = ((const fmi2String *)values)[i];
    if (x == NULL) return so_fmu_fail(fmu, "fmi2SetString: NULL string for %s", v->name);
    if (strlen(x) >= SO_STRING_MAX)
        return so_fmu_fail(fmu, "fmi2SetString: %s is longer than %d bytes", v->name, SO_STRING_MAX - 1);
    return fmi2OK;
}

/* The checks of an fmi2Set<type> call before anything is set: the value references (check_vr), then value by
 * value its variable settable now (check_settable) and the value itself (check). */
SO_NOINLINE static fmi2Status check_set_values(so_fmu *fmu, const char *call, const fmi2ValueReference vr[],
                                               size_t nvr, const void *values, so_type type, so_value_check check)
{
    size_t i;
    if (check_vr(fmu, call, vr, nvr, values, type) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (check_settable(fmu, call, vr[i]) != fmi2OK) return fmi2Error;
        if (check != NULL && check(fmu, &fmu->vars[vr[i]], values, i) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

/* Whether an fmi2Set<type> call of Reals, Integers or Booleans passes check_set_values: the usual call, in one pass. */
static inline int settable(const so_fmu *fmu, const fmi2ValueReference vr[], size_t nvr, const void *values,
                           so_type type)
{
    return fmu != NULL && passes(fmu, vr, nvr, values, type, unsettable(fmu))
           && (type != SO_REAL || all_finite(values, nvr));
}

/* The values of an fmi2Get<type> call of Reals, Integers or Booleans (held as doubles), copied out. */
static inline void copy_out(const so_fmu *fmu, const fmi2ValueReference vr[], size_t nvr, void *values, so_type type)
{
    size_t i;
    for (i = 0; i < nvr; i++) {
        const double x = fmu->values[vr[i]];
        if (type == SO_REAL) ((fmi2Real *)values)[i] = x;
        else if (type == SO_INTEGER) ((fmi2Integer *)values)[i] = (fmi2Integer)x;
        else ((fmi2Boolean *)values)[i] = x != 0.0 ? fmi2True : fmi2False;
    }
}

SO_NOINLINE static fmi2Status get_checked(so_fmu *fmu, const char *call, const fmi2ValueReference vr[], size_t nvr,
                                          void *values, so_type type)
{
    if (check_vr(fmu, call, vr, nvr, values, type) != fmi2OK) return fmi2Error;
    copy_out(fmu, vr, nvr, values, type);
    return fmi2OK;
}

/* An fmi2Get<type> call of Reals, Integers or Booleans: the usual call in one pass, calling nothing (any other
 * through check_vr). */
static inline fmi2Status get_values(fmi2Component c, const char *call, const fmi2ValueReference vr[], size_t nvr,
                                    void *values, so_type type)
{
    so_fmu *fmu = (so_fmu *)c;
    if (!passes(fmu, vr, nvr, values, type, 0)) return get_checked(fmu, call, vr, nvr, values, type);
    copy_out(fmu, vr, nvr, values, type);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, "fmi2GetReal", vr, nvr, value, SO_REAL);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values(c, "fmi2GetInteger", vr, nvr, value, SO_INTEGER);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_values(c, "fmi2GetBoolean", vr, nvr, value, SO_BOOLEAN);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (!passes(fmu, vr, nvr, value, SO_STRING, 0)
        && check_vr(fmu, "fmi2GetString", vr, nvr, value, SO_STRING) != fmi2OK)
        return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = fmu->strings[vr[i]] != NULL ? fmu->strings[vr[i]] : "";
    return fmi2OK;
}

/* The values of an fmi2Set<type> call of Reals, Integers or Booleans (held as doubles), copied in. */
static inline void copy_in(so_fmu *fmu, const fmi2ValueReference vr[], size_t nvr, const void *values, so_type type)
{
    size_t i;
    for (i = 0; i < nvr; i++)
        fmu->values[vr[i]] = type == SO_REAL      ? ((const fmi2Real *)values)[i]
                             : type == SO_INTEGER ? (double)((const fmi2Integer *)values)[i]
                             : ((const fmi2Boolean *)values)[i] != fmi2False ? 1.0 : 0.0;
}

SO_NOINLINE static fmi2Status set_checked(so_fmu *fmu, const char *call, const fmi2ValueReference vr[], size_t nvr,
                                          const void *values, so_type type, so_value_check check)
{
    if (check_set_values(fmu, call, vr, nvr, values, type, check) != fmi2OK) return fmi2Error;
    copy_in(fmu, vr, nvr, values, type);
    return fmi2OK;
}

/* An fmi2Set<type> call of Reals, Integers or Booleans: the usual call in one pass, calling nothing (any other
 * through check_set_values). */
static inline fmi2Status set_values(fmi2Component c, const char *call, const fmi2ValueReference vr[], size_t nvr,
                                    const void *values, so_type type, so_value_check check)
{
    so_fmu *fmu = (so_fmu *)c;
    if (!settable(fmu, vr, nvr, values, type)) return set_checked(fmu, call, vr, nvr, values, type, check);
    copy_in(fmu, vr, nvr, values, type);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, "fmi2SetReal", vr, nvr, value, SO_REAL, real_value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values(c, "fmi2SetInteger", vr, nvr, value, SO_INTEGER, integer_value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return set_values(c, "fmi2SetBoolean", vr, nvr, value, SO_BOOLEAN, NULL);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_set_values(fmu, "fmi2SetString", vr, nvr, value, SO_STRING, string_value) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        char *copy = so_fmu_copy_string(value[i]);
        if (copy == NULL) return so_fmu_fail(fmu, "out of memory");
        free(fmu->strings[vr[i]]);
        fmu->strings[vr[i]] = copy;
    }
    return fmi2OK;
}

/* ---- stepping ---------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    so_fmu *fmu = (so_fmu *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (require_mode(fmu, "fmi2DoStep", IN(SO_MODE_STEPPING)) != fmi2OK) return fmi2Error;
    return so_fmu_do_step(fmu, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return so_fmu_fail((so_fmu *)c, "fmi2CancelStep: doStep always completes synchronously");
}

/* The checks of fmi2SetRealInputDerivatives value by value: an input, the first derivative, finite. */
SO_NOINLINE static fmi2Status check_derivatives(so_fmu *fmu, const fmi2ValueReference vr[], size_t nvr,
                                                const fmi2Integer order[], const fmi2Real value[])
{
    size_t i;
    char text[32];
    if (check_vr(fmu, "fmi2SetRealInputDerivatives", vr, nvr, value, SO_REAL) != fmi2OK) return fmi2Error;
    if (nvr > 0 && order == NULL) return so_fmu_fail(fmu, "fmi2SetRealInputDerivatives: NULL order");
    for (i = 0; i < nvr; i++) {
        const so_var *v = &fmu->vars[vr[i]];
        if (v->causality != SO_INPUT)
            return so_fmu_fail(fmu, "fmi2SetRealInputDerivatives: %s is not an input", v->name);
        if (order[i] != 1)
            return so_fmu_fail(fmu, "fmi2SetRealInputDerivatives: order %d of %s: only the first derivative is used",
                           (int)order[i], v->name);
        if (!isfinite(value[i]))
            return so_fmu_fail(fmu, "fmi2SetRealInputDerivatives: der(%s) = %s is not finite", v->name,
                           so_repr_double(value[i], text, sizeof text));
    }
    return fmi2OK;
}

static int first_orders(const fmi2Integer order[], size_t n)
{
    size_t i;
    int first = 1;
    for (i = 0; i < n; i++) first &= order[i] == 1;
    return first;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (require_mode(fmu, "fmi2SetRealInputDerivatives", IN(SO_MODE_INITIALIZATION) | IN(SO_MODE_STEPPING)) != fmi2OK)
        return fmi2Error;
    if (!(passes(fmu, vr, nvr, value, SO_REAL, SO_ACCESS_NOT_INPUT) && (nvr == 0 || order != NULL)
          && first_orders(order, nvr) && all_finite(value, nvr))
        && check_derivatives(fmu, vr, nvr, order, value) != fmi2OK)
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const int32_t r = (int32_t)vr[i];
        fmu->derivs[r] = value[i];
        fmu->derivs_set[r] = 1;
        if (fmu->derivs_hi <= fmu->derivs_lo) {
            fmu->derivs_lo = r;
            fmu->derivs_hi = r + 1;
        } else {
            if (r < fmu->derivs_lo) fmu->derivs_lo = r;
            if (r >= fmu->derivs_hi) fmu->derivs_hi = r + 1;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return so_fmu_fail((so_fmu *)c, "fmi2GetRealOutputDerivatives: output derivatives are not provided");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return so_fmu_fail((so_fmu *)c, "fmi2GetDirectionalDerivative: directional derivatives are not provided");
}

static fmi2Status no_status(fmi2Component c, const char *call)
{
    return so_fmu_fail((so_fmu *)c, "%s: doStep never runs asynchronously; there is no pending status", call);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    so_fmu *fmu = (so_fmu *)c;
    if (fmu != NULL && s == fmi2LastSuccessfulTime && value != NULL) {
        *value = fmu->time;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

/* ---- FMU state ----------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return c == NULL ? fmi2Error : so_fmu_get_state((so_fmu *)c, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return c == NULL ? fmi2Error : so_fmu_set_state((so_fmu *)c, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return c == NULL ? fmi2Error : so_fmu_free_state((so_fmu *)c, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    if (c == NULL) return fmi2Error;
    if (size == NULL) return so_fmu_fail((so_fmu *)c, "fmi2SerializedFMUstateSize: NULL argument");
    return so_fmu_state_bytes((so_fmu *)c, "fmi2SerializedFMUstateSize", FMUstate, NULL, 0, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    if (c == NULL) return fmi2Error;
    if (serializedState == NULL) return so_fmu_fail((so_fmu *)c, "fmi2SerializeFMUstate: NULL argument");
    return so_fmu_state_bytes((so_fmu *)c, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size,
                              NULL);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return c == NULL ? fmi2Error
                     : so_fmu_deserialize_state((so_fmu *)c, "fmi2DeSerializeFMUstate",
                                                (const unsigned char *)serializedState, size, FMUstate);
}

/* ---- model exchange: not provided ---------------------------------------------------- */
/* (fmi2Functions.h declares them; a co-simulation FMU need not export them.) */
