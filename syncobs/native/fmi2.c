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

/* The shared machinery of fmu_instance.c, under the names of this layer's calls. */
#define SO_FAIL so_fmu_fail
#define copy_string so_fmu_copy_string
#define mode_name so_fmu_mode_name
#define path_of_uri so_fmu_path_of_uri
#define read_binding so_fmu_read_binding
#define free_fmu so_fmu_free
#define destroy_model so_fmu_destroy_model
#define restore_start so_fmu_restore_start
#define serialize so_fmu_serialize
#define check_serialized so_fmu_check_serialized
#define set_serialized so_fmu_set_serialized
#define new_state so_fmu_new_state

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
    } else if (fmuResourceLocation == NULL || (dir = path_of_uri(fmuResourceLocation)) == NULL) {
        so_message(err, sizeof err, "bad resource location %s (expected a file:// URI of the FMU's resources folder)",
                   fmuResourceLocation ? fmuResourceLocation : "(NULL)");
    } else {
        fmu = read_binding(dir, fmuGUID, err, sizeof err);
    }
    if (fmu != NULL) {
        fmu->instance_name = copy_string(instanceName);
        fmu->resource_dir = dir;
        dir = NULL;
        if (functions != NULL) fmu->callbacks = *functions;
        fmu->send = send_fmi2;
        fmu->logging_on = loggingOn != fmi2False;
        fmu->mode = SO_MODE_INSTANTIATED;
        if (fmu->instance_name == NULL || restore_start(fmu) != 0) {
            free_fmu(fmu);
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
    free_fmu((so_fmu *)c);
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
        return SO_FAIL(fmu, "%s is not allowed in %s", call, mode_name(fmu->mode));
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
    if (!isfinite(startTime)) return SO_FAIL(fmu, "start time %g must be finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime)) return SO_FAIL(fmu, "stop time %g before the start time %g", stopTime, startTime);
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
    fmu->k = 0;
    fmu->time = fmu->t0;
    if (fmu->kind->create(fmu) != 0) {
        destroy_model(fmu);
        return fmi2Error;  /* create logged why; the parameters can be corrected and the call repeated */
    }
    fmu->mode = SO_MODE_STEPPING;
    return fmi2OK;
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
    if (fmu == NULL) return fmi2Error;
    destroy_model(fmu);
    fmu->k = 0;
    fmu->t0 = fmu->time = 0.0;
    fmu->stop_defined = 0;
    if (restore_start(fmu) != 0) return SO_FAIL(fmu, "out of memory");
    fmu->mode = SO_MODE_INSTANTIATED;
    return fmi2OK;
}

/* ---- values ------------------------------------------------------------------------ */

static const char *type_name(so_type t)
{
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    return names[t];
}

static fmi2Status check_vr(so_fmu *fmu, const char *call, const fmi2ValueReference vr[], size_t nvr,
                           const void *values, so_type type)
{
    size_t i;
    if (fmu == NULL) return fmi2Error;
    if (nvr > 0 && (vr == NULL || values == NULL)) return SO_FAIL(fmu, "%s: NULL value reference or value array", call);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)fmu->nvars) return SO_FAIL(fmu, "%s: unknown value reference %u", call, vr[i]);
        if (fmu->vars[vr[i]].type != type)
            return SO_FAIL(fmu, "%s: %s (value reference %u) is a %s, not a %s", call, fmu->vars[vr[i]].name, vr[i],
                           type_name(fmu->vars[vr[i]].type), type_name(type));
    }
    return fmi2OK;
}

/* Whether variable vr may be set now (FMI 2.0: no outputs; fixed parameters before initialization ends). */
static fmi2Status check_settable(so_fmu *fmu, const char *call, fmi2ValueReference vr)
{
    const so_var *v = &fmu->vars[vr];
    if (fmu->mode == SO_MODE_TERMINATED) return SO_FAIL(fmu, "%s: the instance is terminated", call);
    if (v->causality == SO_OUTPUT) return SO_FAIL(fmu, "%s: %s is an output and cannot be set", call, v->name);
    if (v->causality == SO_PARAMETER && v->fixed && fmu->mode == SO_MODE_STEPPING)
        return SO_FAIL(fmu, "%s: %s is a fixed parameter: it can only be set before fmi2ExitInitializationMode",
                       call, v->name);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2GetReal", vr, nvr, value, SO_REAL) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = fmu->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2GetInteger", vr, nvr, value, SO_INTEGER) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)fmu->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2GetBoolean", vr, nvr, value, SO_BOOLEAN) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = fmu->values[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2GetString", vr, nvr, value, SO_STRING) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = fmu->strings[vr[i]] != NULL ? fmu->strings[vr[i]] : "";
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2SetReal", vr, nvr, value, SO_REAL) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (check_settable(fmu, "fmi2SetReal", vr[i]) != fmi2OK) return fmi2Error;
        if (!isfinite(value[i])) {
            char a[32];
            return SO_FAIL(fmu, "fmi2SetReal: %s = %s is not finite", fmu->vars[vr[i]].name,
                           so_repr_double(value[i], a, sizeof a));
        }
    }
    for (i = 0; i < nvr; i++) fmu->values[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2SetInteger", vr, nvr, value, SO_INTEGER) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const so_var *v = &fmu->vars[vr[i]];
        if (check_settable(fmu, "fmi2SetInteger", vr[i]) != fmi2OK) return fmi2Error;
        if (v->n_items > 0 && (value[i] < 1 || value[i] > v->n_items)) {
            char items[1024] = "";
            int32_t k;
            for (k = 0; k < v->n_items; k++) {
                size_t used = strlen(items);
                snprintf(items + used, sizeof items - used, "%s%d (%s)", k ? ", " : "", (int)(k + 1), v->items[k]);
            }
            return SO_FAIL(fmu, "fmi2SetInteger: %s = %d is not an item of its Enumeration: %s", v->name,
                           (int)value[i], items);
        }
    }
    for (i = 0; i < nvr; i++) fmu->values[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2SetBoolean", vr, nvr, value, SO_BOOLEAN) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (check_settable(fmu, "fmi2SetBoolean", vr[i]) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) fmu->values[vr[i]] = value[i] != fmi2False ? 1.0 : 0.0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    if (check_vr(fmu, "fmi2SetString", vr, nvr, value, SO_STRING) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (check_settable(fmu, "fmi2SetString", vr[i]) != fmi2OK) return fmi2Error;
        if (value[i] == NULL) return SO_FAIL(fmu, "fmi2SetString: NULL string for %s", fmu->vars[vr[i]].name);
        if (strlen(value[i]) >= SO_STRING_MAX)
            return SO_FAIL(fmu, "fmi2SetString: %s is longer than %d bytes", fmu->vars[vr[i]].name, SO_STRING_MAX - 1);
    }
    for (i = 0; i < nvr; i++) {
        char *copy = copy_string(value[i]);
        if (copy == NULL) return SO_FAIL(fmu, "out of memory");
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
    double h;
    int64_t nsteps = 0;
    char a[32], b[32];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (require_mode(fmu, "fmi2DoStep", IN(SO_MODE_STEPPING)) != fmi2OK) return fmi2Error;
    h = fmu->kind->internal_step(fmu);
    if (!isfinite(currentCommunicationPoint))
        return SO_FAIL(fmu, "fmi2DoStep: current time %g is not finite", currentCommunicationPoint);
    if (!(communicationStepSize > 0.0 && isfinite(communicationStepSize)))
        return SO_FAIL(fmu, "fmi2DoStep: communication step %s must be positive and finite",
                       so_repr_double(communicationStepSize, a, sizeof a));
    if (fabs(currentCommunicationPoint - fmu->time) > 1e-9 * fmax(fabs(fmu->time), 1.0) + (h > 0.0 ? 1e-3 * h : 0.0))
        return SO_FAIL(fmu, "fmi2DoStep at t = %s s, but the FMU is at t = %s s",
                       so_repr_double(currentCommunicationPoint, a, sizeof a), so_repr_double(fmu->time, b, sizeof b));
    if (h > 0.0 && (nsteps = so_fmu_steps_in(fmu, communicationStepSize, h)) < 0) return fmi2Error;
    if (fmu->kind->do_step(fmu, nsteps, currentCommunicationPoint + communicationStepSize) != 0) return fmi2Error;
    memset(fmu->derivs, 0, sizeof(double) * (size_t)fmu->nvars);  /* they hold for one step */
    memset(fmu->derivs_set, 0, (size_t)fmu->nvars);
    fmu->k += nsteps;
    fmu->time = h > 0.0 ? fmu->t0 + (double)fmu->k * h : currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return SO_FAIL((so_fmu *)c, "fmi2CancelStep: doStep always completes synchronously");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    so_fmu *fmu = (so_fmu *)c;
    size_t i;
    char text[32];
    if (require_mode(fmu, "fmi2SetRealInputDerivatives", IN(SO_MODE_INITIALIZATION) | IN(SO_MODE_STEPPING)) != fmi2OK)
        return fmi2Error;
    if (check_vr(fmu, "fmi2SetRealInputDerivatives", vr, nvr, value, SO_REAL) != fmi2OK) return fmi2Error;
    if (nvr > 0 && order == NULL) return SO_FAIL(fmu, "fmi2SetRealInputDerivatives: NULL order");
    for (i = 0; i < nvr; i++) {
        const so_var *v = &fmu->vars[vr[i]];
        if (v->causality != SO_INPUT)
            return SO_FAIL(fmu, "fmi2SetRealInputDerivatives: %s is not an input", v->name);
        if (order[i] != 1)
            return SO_FAIL(fmu, "fmi2SetRealInputDerivatives: order %d of %s: only the first derivative is used",
                           (int)order[i], v->name);
        if (!isfinite(value[i]))
            return SO_FAIL(fmu, "fmi2SetRealInputDerivatives: der(%s) = %s is not finite", v->name,
                           so_repr_double(value[i], text, sizeof text));
    }
    for (i = 0; i < nvr; i++) {
        fmu->derivs[vr[i]] = value[i];
        fmu->derivs_set[vr[i]] = 1;
    }
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return SO_FAIL((so_fmu *)c, "fmi2GetRealOutputDerivatives: output derivatives are not provided");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return SO_FAIL((so_fmu *)c, "fmi2GetDirectionalDerivative: directional derivatives are not provided");
}

static fmi2Status no_status(fmi2Component c, const char *call)
{
    return SO_FAIL((so_fmu *)c, "%s: doStep never runs asynchronously; there is no pending status", call);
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

/* A state pointer handed back by the host: one that fmi2GetFMUstate or fmi2DeSerializeFMUstate of an instance
 * of this kind made (and not yet freed). */
static fmi2Status check_state_pointer(so_fmu *fmu, const char *call, const so_fmu_state *state)
{
    if (state->tag != SO_STATE_TAG || state->kind != fmu->kind)
        return SO_FAIL(fmu, "%s: not an FMU state made by fmi2GetFMUstate or fmi2DeSerializeFMUstate of a %s FMU "
                       "of this binary (or one already freed)", call, fmu->kind->name);
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    so_fmu *fmu = (so_fmu *)c;
    so_fmu_state *state;
    if (fmu == NULL) return fmi2Error;
    if (FMUstate == NULL) return SO_FAIL(fmu, "fmi2GetFMUstate: NULL FMUstate pointer");
    state = (so_fmu_state *)*FMUstate;
    if (state != NULL && check_state_pointer(fmu, "fmi2GetFMUstate", state) != fmi2OK) return fmi2Error;
    if (state == NULL && (state = new_state(fmu)) == NULL) return SO_FAIL(fmu, "out of memory");
    if (serialize(fmu, state) != fmi2OK) {
        if (*FMUstate == NULL) free(state);
        return SO_FAIL(fmu, "out of memory");
    }
    *FMUstate = state;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    so_fmu *fmu = (so_fmu *)c;
    const so_fmu_state *state = (const so_fmu_state *)FMUstate;
    if (fmu == NULL) return fmi2Error;
    if (state == NULL) return SO_FAIL(fmu, "fmi2SetFMUstate: NULL FMUstate");
    if (check_state_pointer(fmu, "fmi2SetFMUstate", state) != fmi2OK) return fmi2Error;
    return set_serialized(fmu, "fmi2SetFMUstate", state->bytes, state->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    so_fmu *fmu = (so_fmu *)c;
    so_fmu_state *state;
    if (fmu == NULL) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    state = (so_fmu_state *)*FMUstate;
    if (check_state_pointer(fmu, "fmi2FreeFMUstate", state) != fmi2OK) return fmi2Error;
    state->tag = 0;
    free(state->bytes);
    free(state);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    so_fmu *fmu = (so_fmu *)c;
    if (fmu == NULL) return fmi2Error;
    if (FMUstate == NULL || size == NULL) return SO_FAIL(fmu, "fmi2SerializedFMUstateSize: NULL argument");
    if (check_state_pointer(fmu, "fmi2SerializedFMUstateSize", FMUstate) != fmi2OK) return fmi2Error;
    *size = ((so_fmu_state *)FMUstate)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    so_fmu *fmu = (so_fmu *)c;
    const so_fmu_state *state = (const so_fmu_state *)FMUstate;
    if (fmu == NULL) return fmi2Error;
    if (state == NULL || serializedState == NULL) return SO_FAIL(fmu, "fmi2SerializeFMUstate: NULL argument");
    if (check_state_pointer(fmu, "fmi2SerializeFMUstate", state) != fmi2OK) return fmi2Error;
    if (size < state->size) return SO_FAIL(fmu, "fmi2SerializeFMUstate: %zu bytes given, %zu needed", size, state->size);
    memcpy(serializedState, state->bytes, state->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    so_fmu *fmu = (so_fmu *)c;
    so_fmu_state *state;
    if (fmu == NULL) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL) return SO_FAIL(fmu, "fmi2DeSerializeFMUstate: NULL argument");
    if (check_serialized(fmu, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size) != fmi2OK)
        return fmi2Error;
    state = (so_fmu_state *)*FMUstate;
    if (state != NULL && check_state_pointer(fmu, "fmi2DeSerializeFMUstate", state) != fmi2OK) return fmi2Error;
    if (state == NULL && (state = new_state(fmu)) == NULL) return SO_FAIL(fmu, "out of memory");
    if (state->size != size) {
        unsigned char *bytes = realloc(state->bytes, size);
        if (bytes == NULL) {
            if (*FMUstate == NULL) free(state);
            return SO_FAIL(fmu, "out of memory");
        }
        state->bytes = bytes;
        state->size = size;
    }
    memcpy(state->bytes, serializedState, size);
    *FMUstate = state;
    return fmi2OK;
}

/* ---- model exchange: not provided ---------------------------------------------------- */
/* (fmi2Functions.h declares them; a co-simulation FMU need not export them.) */
