/* The FMI 2.0 co-simulation interface of the native FMUs: the state machine, the checks of every
 * call, the values by value reference, logging and the FMU state. Written once for the three
 * kinds (fmu.h); a bad call returns fmi2Error with a logged message and leaves the instance
 * usable; NULL arguments never crash. */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

#define SO_STATE_MAGIC 0x53594e434f425354ULL /* "SYNCOBST" */
#define SO_STATE_VERSION 1

static const so_fmu_kind *const kinds[] = {&so_observer_kind, &so_plant_kind, &so_replay_kind, &so_adaptive_kind};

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

void so_fmu_log(const so_fmu *fmu, fmi2Status status, const char *category, const char *fmt, ...)
{
    char message[2 * SO_STRING_MAX];
    va_list ap;
    if (fmu == NULL || fmu->callbacks.logger == NULL) return;
    if (status == fmi2OK && !fmu->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(message, sizeof message, fmt, ap);
    va_end(ap);
    send_to_logger(&fmu->callbacks, fmu->instance_name, status, category, message);
}

/* Log an error and return fmi2Error. */
static fmi2Status fail(const so_fmu *fmu, const char *fmt, ...)
{
    char message[2 * SO_STRING_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(message, sizeof message, fmt, ap);
    va_end(ap);
    if (fmu != NULL && fmu->callbacks.logger != NULL)
        send_to_logger(&fmu->callbacks, fmu->instance_name, fmi2Error, "logStatusError", message);
    return fmi2Error;
}
#define SO_FAIL fail

static char *copy_string(const char *s)
{
    char *out = malloc(strlen(s) + 1);
    if (out != NULL) strcpy(out, s);
    return out;
}

static const char *mode_name(so_fmu_mode mode)
{
    switch (mode) {
    case SO_MODE_INSTANTIATED: return "instantiated";
    case SO_MODE_INITIALIZATION: return "initialization mode";
    case SO_MODE_STEPPING: return "step mode";
    case SO_MODE_TERMINATED: return "terminated";
    }
    return "?";
}

/* ---- access for the kinds -------------------------------------------------------- */

double so_fmu_value(const so_fmu *fmu, int32_t field, int32_t index)
{
    return fmu->values[fmu->vr_of[field][index]];
}

const char *so_fmu_string(const so_fmu *fmu, int32_t field)
{
    return fmu->strings[fmu->vr_of[field][0]];
}

double so_fmu_input_rate(const so_fmu *fmu, int32_t field, int32_t rate_field, int32_t index)
{
    const int32_t vr = fmu->vr_of[field][index];
    return fmu->derivs_set[vr] ? fmu->derivs[vr] : so_fmu_value(fmu, rate_field, index);
}

const char *so_fmu_item(const so_fmu *fmu, int32_t field)
{
    const so_var *v = &fmu->vars[fmu->vr_of[field][0]];
    const int32_t value = (int32_t)fmu->values[fmu->vr_of[field][0]];
    return v->n_items > 0 && value >= 1 && value <= v->n_items ? v->items[value - 1] : "";
}

void so_fmu_set_output(so_fmu *fmu, int32_t field, int32_t index, double value)
{
    fmu->values[fmu->vr_of[field][index]] = value;
}

int64_t so_fmu_steps_in(so_fmu *fmu, double step, double h)
{
    double ratio;
    int64_t n;
    char a[32], b[32];
    if (!(step > 0.0 && isfinite(step))) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "communication step %s must be positive and finite",
                   so_repr_double(step, a, sizeof a));
        return -1;
    }
    ratio = step / h;
    n = (int64_t)floor(ratio + 0.5);
    if (n < 1 || fabs((double)n * h - step) > 1e-8 * fmax(step, h)) {
        so_fmu_log(fmu, fmi2Error, "logStatusError",
                   "communication step %s s is not a whole multiple of the internal step h = %s s",
                   so_repr_double(step, a, sizeof a), so_repr_double(h, b, sizeof b));
        return -1;
    }
    return n;
}

/* ---- the binding file -------------------------------------------------------------- */

/* file:///C:/x, file:/x, file://host/x and plain paths, percent-decoded. */
static char *path_of_uri(const char *uri)
{
    const char *p = uri;
    char *out, *o;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (*p != '/') {        /* file://host/path: only localhost */
            if (strncmp(p, "localhost/", 10) == 0) p += 9;
            else return NULL;
        }
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
#ifdef _WIN32
    if (p[0] == '/' && isalpha((unsigned char)p[1]) && p[2] == ':') p++;  /* /C:/... */
#endif
    out = o = malloc(strlen(p) + 1);
    if (out == NULL) return NULL;
    while (*p) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            p += 3;
        } else {
            *o++ = *p++;
        }
    }
    *o = 0;
    while (o > out + 1 && (o[-1] == '/' || o[-1] == '\\')) *--o = 0;
    return out;
}

static FILE *open_utf8(const char *path, const char *mode);

/* The start value of a String: '=' then the text, percent-encoded. */
static char *decode_string(const char *text)
{
    char *out, *o;
    if (text[0] != '=') return NULL;
    text++;
    out = o = malloc(strlen(text) + 1);
    if (out == NULL) return NULL;
    while (*text && *text != '\n' && *text != '\r') {
        if (text[0] == '%' && isxdigit((unsigned char)text[1]) && isxdigit((unsigned char)text[2])) {
            char hex[3] = {text[1], text[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            text += 3;
        } else {
            *o++ = *text++;
        }
    }
    *o = 0;
    return out;
}

static int parse_enum(const char *word, const char *const *names, int count)
{
    int i;
    for (i = 0; i < count; i++)
        if (strcmp(word, names[i]) == 0) return i;
    return -1;
}

static void free_fmu(so_fmu *fmu)
{
    int32_t i;
    if (fmu == NULL) return;
    if (fmu->kind != NULL && fmu->model != NULL) fmu->kind->destroy(fmu);
    if (fmu->vars != NULL)
        for (i = 0; i < fmu->nvars; i++) {
            int32_t k;
            for (k = 0; k < fmu->vars[i].n_items; k++) free(fmu->vars[i].items[k]);
            free(fmu->vars[i].items);
            free(fmu->vars[i].name);
            if (fmu->strings) free(fmu->strings[i]);
            if (fmu->start_strings) free(fmu->start_strings[i]);
        }
    if (fmu->vr_of != NULL && fmu->kind != NULL)
        for (i = 0; i < fmu->kind->nfields; i++) free(fmu->vr_of[i]);
    free(fmu->vr_of);
    free(fmu->vars);
    free(fmu->values);
    free(fmu->derivs);
    free(fmu->derivs_set);
    free(fmu->start);
    free(fmu->strings);
    free(fmu->start_strings);
    free(fmu->instance_name);
    free(fmu->resource_dir);
    free(fmu);
}

/* "items <vr> <name> <name> …" (names percent-encoded): the items of an Enumeration variable. */
static int read_items(so_fmu *fmu, const char *line)
{
    char word[2 * SO_STRING_MAX + 2];
    const char *p = line + strlen("items");
    int32_t vr, used, count = 0;
    so_var *v;
    if (sscanf(p, "%d%n", &vr, &used) != 1 || vr < 0 || vr >= fmu->nvars) return -1;
    v = &fmu->vars[vr];
    if (v->name == NULL || v->type != SO_INTEGER || v->items != NULL) return -1;
    p += used;
    v->items = calloc(64, sizeof(char *));
    if (v->items == NULL) return -1;
    while (count < 64 && sscanf(p, " %8191s%n", word + 1, &used) == 1) {
        word[0] = '=';
        if ((v->items[count] = decode_string(word)) == NULL) return -1;
        v->n_items = ++count;
        p += used;
    }
    return count > 0 && fmu->start[vr] >= 1 && fmu->start[vr] <= count ? 0 : -1;
}

/* Read resources/syncobs_fmu.txt into a new instance; NULL with a message in err. */
static so_fmu *read_binding(const char *resource_dir, const char *guid, char *err, size_t errlen)
{
    static const char *const type_names[] = {"Real", "Integer", "Boolean", "String"};
    static const char *const causality_names[] = {"parameter", "input", "output"};
    char path[SO_STRING_MAX + 64], line[2 * SO_STRING_MAX], word[64], file_guid[128] = "";
    FILE *fh;
    so_fmu *fmu = calloc(1, sizeof(so_fmu));
    int line_no = 0, have_dims = 0, ok = 0;
    int32_t i, j;
    if (fmu == NULL) { so_message(err, errlen, "out of memory"); return NULL; }
    snprintf(path, sizeof path, "%s/%s", resource_dir, SO_BINDING_FILE);
    fh = open_utf8(path, "rb");
    if (fh == NULL) {
        so_message(err, errlen, "cannot open %s: is the resource location (%s) the FMU's resources folder?", path,
                   resource_dir);
        free(fmu);
        return NULL;
    }
    while (fgets(line, sizeof line, fh) != NULL) {
        line_no++;
        if (line_no == 1) {
            if (strncmp(line, SO_BINDING_MAGIC, strlen(SO_BINDING_MAGIC)) != 0) {
                so_message(err, errlen, "%s: not a syncobs binding file", path);
                goto done;
            }
            continue;
        }
        if (sscanf(line, "%63s", word) != 1) continue;
        if (strcmp(word, "kind") == 0) {
            char name[64] = "";
            if (sscanf(line, "kind %63s", name) == 1)
                for (i = 0; i < (int32_t)(sizeof kinds / sizeof kinds[0]); i++)
                    if (strcmp(kinds[i]->name, name) == 0) fmu->kind = kinds[i];
            if (fmu->kind == NULL) { so_message(err, errlen, "%s, line %d: unknown kind", path, line_no); goto done; }
        } else if (strcmp(word, "guid") == 0) {
            sscanf(line, "guid %127s", file_guid);
        } else if (strcmp(word, "dims") == 0) {
            int32_t n, r, m, p;
            if (sscanf(line, "dims %d %d %d %d", &n, &r, &m, &p) != 4 || n < 1 || r < 0 || m < 0 || p < 0) {
                so_message(err, errlen, "%s, line %d: bad dims", path, line_no);
                goto done;
            }
            fmu->d.n = n; fmu->d.r = r; fmu->d.m = m; fmu->d.p = p;
            have_dims = 1;
        } else if (strcmp(word, "vars") == 0) {
            if (sscanf(line, "vars %d", &fmu->nvars) != 1 || fmu->nvars < 0 || fmu->nvars > 1000000) {
                so_message(err, errlen, "%s, line %d: bad vars", path, line_no);
                goto done;
            }
            fmu->vars = calloc((size_t)fmu->nvars + 1, sizeof(so_var));
            fmu->values = calloc((size_t)fmu->nvars + 1, sizeof(double));
            fmu->derivs = calloc((size_t)fmu->nvars + 1, sizeof(double));
            fmu->derivs_set = calloc((size_t)fmu->nvars + 1, sizeof(int8_t));
            fmu->start = calloc((size_t)fmu->nvars + 1, sizeof(double));
            fmu->strings = calloc((size_t)fmu->nvars + 1, sizeof(char *));
            fmu->start_strings = calloc((size_t)fmu->nvars + 1, sizeof(char *));
            if (!fmu->vars || !fmu->values || !fmu->derivs || !fmu->derivs_set || !fmu->start || !fmu->strings || !fmu->start_strings) {
                so_message(err, errlen, "out of memory");
                goto done;
            }
            for (i = 0; i < fmu->nvars; i++) fmu->vars[i].field = -1;
        } else if (strcmp(word, "var") == 0) {
            char type[16], causality[16], variability[16], name[512], field[64], start[2 * SO_STRING_MAX];
            int32_t vr, index, f;
            so_var *v;
            if (fmu->kind == NULL || fmu->vars == NULL) {
                so_message(err, errlen, "%s, line %d: var before kind and vars", path, line_no);
                goto done;
            }
            start[0] = 0;
            if (sscanf(line, "var %d %15s %15s %15s %511s %63s %d %8191[^\n]", &vr, type, causality, variability,
                       name, field, &index, start) < 7 || vr < 0 || vr >= fmu->nvars) {
                so_message(err, errlen, "%s, line %d: bad var line", path, line_no);
                goto done;
            }
            v = &fmu->vars[vr];
            v->type = (so_type)parse_enum(type, type_names, 4);
            v->causality = (so_causality)parse_enum(causality, causality_names, 3);
            v->fixed = strcmp(variability, "fixed") == 0;
            v->index = index;
            v->name = copy_string(name);
            for (f = 0; f < fmu->kind->nfields; f++)
                if (strcmp(fmu->kind->fields[f].name, field) == 0) v->field = f;
            if ((int)v->type < 0 || (int)v->causality < 0 || v->field < 0 || v->name == NULL) {
                so_message(err, errlen, "%s, line %d: unknown type, causality or field of %s", path, line_no, name);
                goto done;
            }
            if (v->type == SO_STRING) {
                fmu->start_strings[vr] = decode_string(start);
                if (fmu->start_strings[vr] == NULL) {
                    so_message(err, errlen, "%s, line %d: bad String start of %s", path, line_no, name);
                    goto done;
                }
            } else {
                fmu->start[vr] = start[0] ? strtod(start, NULL) : 0.0;
            }
        } else if (strcmp(word, "items") == 0) {
            if (read_items(fmu, line) != 0) {
                so_message(err, errlen, "%s, line %d: bad items line", path, line_no);
                goto done;
            }
        }
    }
    if (fmu->kind == NULL || !have_dims || fmu->vars == NULL) {
        so_message(err, errlen, "%s: incomplete (kind, dims or vars missing)", path);
        goto done;
    }
    if (guid == NULL || strcmp(guid, file_guid) != 0) {
        so_message(err, errlen, "GUID %s does not match this FMU's %s", guid ? guid : "(NULL)", file_guid);
        goto done;
    }
    /* each entry of each field bound to exactly one variable */
    fmu->vr_of = calloc((size_t)fmu->kind->nfields, sizeof(int32_t *));
    if (fmu->vr_of == NULL) { so_message(err, errlen, "out of memory"); goto done; }
    for (j = 0; j < fmu->kind->nfields; j++) {
        const int64_t len = so_dim(fmu->kind->fields[j].size, &fmu->d);
        fmu->vr_of[j] = malloc(sizeof(int32_t) * (size_t)(len > 0 ? len : 1));
        if (fmu->vr_of[j] == NULL) { so_message(err, errlen, "out of memory"); goto done; }
        for (i = 0; i < len; i++) fmu->vr_of[j][i] = -1;
    }
    for (i = 0; i < fmu->nvars; i++) {
        so_var *v = &fmu->vars[i];
        const int64_t len = v->field >= 0 ? so_dim(fmu->kind->fields[v->field].size, &fmu->d) : 0;
        if (v->name == NULL) { so_message(err, errlen, "%s: value reference %d is not declared", path, i); goto done; }
        if (v->index < 0 || v->index >= len || fmu->vr_of[v->field][v->index] >= 0) {
            so_message(err, errlen, "%s: %s binds entry %d of %s twice or out of range", path, v->name, v->index,
                       fmu->kind->fields[v->field].name);
            goto done;
        }
        fmu->vr_of[v->field][v->index] = i;
    }
    for (j = 0; j < fmu->kind->nfields; j++)
        for (i = 0; i < so_dim(fmu->kind->fields[j].size, &fmu->d); i++)
            if (fmu->vr_of[j][i] < 0) {
                so_message(err, errlen, "%s: entry %d of field %s is bound to no variable", path, i,
                           fmu->kind->fields[j].name);
                goto done;
            }
    ok = 1;
done:
    fclose(fh);
    if (!ok) {
        free_fmu(fmu);
        return NULL;
    }
    return fmu;
}

static int restore_start(so_fmu *fmu)
{
    int32_t i;
    memcpy(fmu->values, fmu->start, sizeof(double) * (size_t)fmu->nvars);
    memset(fmu->derivs, 0, sizeof(double) * (size_t)fmu->nvars);
    memset(fmu->derivs_set, 0, (size_t)fmu->nvars);
    for (i = 0; i < fmu->nvars; i++) {
        free(fmu->strings[i]);
        fmu->strings[i] = NULL;
        if (fmu->start_strings[i] != NULL && (fmu->strings[i] = copy_string(fmu->start_strings[i])) == NULL) return -1;
    }
    return 0;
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
        fmu->kind->destroy(fmu);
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
    fmu->kind->destroy(fmu);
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

/* The serialized state: a header of doubles, the values, the Strings (SO_STRING_MAX bytes each), then
 * the kind's dynamic state. Its size is fixed for an instance with given parameters. */
enum { H_MAGIC, H_VERSION, H_NVARS, H_MODE, H_K, H_T0, H_TIME, H_STOP, H_STOP_DEFINED, H_CREATED, H_KIND_SIZE, H_COUNT };

typedef struct {
    size_t size;
    unsigned char *bytes;
} so_fmu_state;

static int32_t string_count(const so_fmu *fmu)
{
    int32_t i, count = 0;
    for (i = 0; i < fmu->nvars; i++) count += fmu->vars[i].type == SO_STRING;
    return count;
}

static size_t serialized_size(const so_fmu *fmu)
{
    const int64_t kind_size = fmu->model != NULL ? fmu->kind->state_size(fmu) : 0;
    return sizeof(double) * (size_t)(H_COUNT + fmu->nvars + kind_size) + (size_t)string_count(fmu) * SO_STRING_MAX;
}

static fmi2Status serialize(const so_fmu *fmu, so_fmu_state *state)
{
    const size_t size = serialized_size(fmu);
    double header[H_COUNT];
    unsigned char *p;
    int32_t i;
    uint64_t magic = SO_STATE_MAGIC;
    if (state->size != size) {
        unsigned char *bytes = realloc(state->bytes, size);
        if (bytes == NULL) return fmi2Error;
        state->bytes = bytes;
        state->size = size;
    }
    memset(state->bytes, 0, size);
    memcpy(&header[H_MAGIC], &magic, sizeof magic);
    header[H_VERSION] = SO_STATE_VERSION;
    header[H_NVARS] = fmu->nvars;
    header[H_MODE] = fmu->mode;
    header[H_K] = (double)fmu->k;
    header[H_T0] = fmu->t0;
    header[H_TIME] = fmu->time;
    header[H_STOP] = fmu->stop_time;
    header[H_STOP_DEFINED] = fmu->stop_defined;
    header[H_CREATED] = fmu->model != NULL;
    header[H_KIND_SIZE] = fmu->model != NULL ? (double)fmu->kind->state_size(fmu) : 0.0;
    p = state->bytes;
    memcpy(p, header, sizeof header);
    p += sizeof header;
    memcpy(p, fmu->values, sizeof(double) * (size_t)fmu->nvars);
    p += sizeof(double) * (size_t)fmu->nvars;
    for (i = 0; i < fmu->nvars; i++)
        if (fmu->vars[i].type == SO_STRING) {
            if (fmu->strings[i] != NULL) memcpy(p, fmu->strings[i], strlen(fmu->strings[i]));
            p += SO_STRING_MAX;
        }
    if (fmu->model != NULL) {
        double *kind_state = malloc(sizeof(double) * (size_t)(fmu->kind->state_size(fmu) + 1));
        if (kind_state == NULL) return fmi2Error;
        fmu->kind->get_state(fmu, kind_state);
        memcpy(p, kind_state, sizeof(double) * (size_t)fmu->kind->state_size(fmu));
        free(kind_state);
    }
    return fmi2OK;
}

/* Check a serialized state against this instance before anything is changed. */
static fmi2Status check_serialized(so_fmu *fmu, const unsigned char *bytes, size_t size)
{
    double header[H_COUNT];
    uint64_t magic;
    const unsigned char *p;
    int32_t i;
    size_t expected;
    if (bytes == NULL || size < sizeof header) return SO_FAIL(fmu, "the FMU state is too short (%zu bytes)", size);
    memcpy(header, bytes, sizeof header);
    memcpy(&magic, &header[H_MAGIC], sizeof magic);
    if (magic != SO_STATE_MAGIC || header[H_VERSION] != SO_STATE_VERSION)
        return SO_FAIL(fmu, "not an FMU state of this FMU (bad magic or version)");
    if (header[H_NVARS] != fmu->nvars) return SO_FAIL(fmu, "the FMU state holds %g variables, this FMU %d",
                                                       header[H_NVARS], fmu->nvars);
    if (!(header[H_MODE] >= 0 && header[H_MODE] <= SO_MODE_TERMINATED && header[H_K] >= 0 && header[H_K] < 9e15
          && isfinite(header[H_T0]) && isfinite(header[H_TIME]) && (header[H_CREATED] == 0 || header[H_CREATED] == 1)
          && header[H_KIND_SIZE] >= 0 && header[H_KIND_SIZE] < 1e9))
        return SO_FAIL(fmu, "the FMU state is corrupt (header)");
    expected = sizeof(double) * (size_t)(H_COUNT + fmu->nvars + header[H_KIND_SIZE])
               + (size_t)string_count(fmu) * SO_STRING_MAX;
    if (size != expected) return SO_FAIL(fmu, "the FMU state has %zu bytes, expected %zu", size, expected);
    p = bytes + sizeof header + sizeof(double) * (size_t)fmu->nvars;
    for (i = 0; i < fmu->nvars; i++)
        if (fmu->vars[i].type == SO_STRING) {
            if (memchr(p, 0, SO_STRING_MAX) == NULL) return SO_FAIL(fmu, "the FMU state is corrupt (a String)");
            p += SO_STRING_MAX;
        }
    return fmi2OK;
}

static fmi2Status deserialize_into(so_fmu *fmu, const unsigned char *bytes)
{
    double header[H_COUNT];
    const unsigned char *p;
    int32_t i;
    int64_t kind_size;
    memcpy(header, bytes, sizeof header);
    p = bytes + sizeof header;
    /* parameters and inputs first: the model is made from them */
    memcpy(fmu->values, p, sizeof(double) * (size_t)fmu->nvars);
    p += sizeof(double) * (size_t)fmu->nvars;
    for (i = 0; i < fmu->nvars; i++)
        if (fmu->vars[i].type == SO_STRING) {
            char *copy = copy_string((const char *)p);
            if (copy == NULL) return SO_FAIL(fmu, "out of memory");
            free(fmu->strings[i]);
            fmu->strings[i] = copy;
            p += SO_STRING_MAX;
        }
    fmu->t0 = header[H_T0];
    fmu->stop_time = header[H_STOP];
    fmu->stop_defined = header[H_STOP_DEFINED] != 0.0;
    fmu->mode = (so_fmu_mode)(int)header[H_MODE];
    fmu->k = 0;
    fmu->kind->destroy(fmu);
    if (header[H_CREATED] != 0.0) {
        if (fmu->kind->create(fmu) != 0) return fmi2Error;
        kind_size = fmu->kind->state_size(fmu);
        if (kind_size != (int64_t)header[H_KIND_SIZE])
            return SO_FAIL(fmu, "the FMU state's model part has %g values, the model %lld", header[H_KIND_SIZE],
                           (long long)kind_size);
        {
            double *kind_state = malloc(sizeof(double) * (size_t)(kind_size + 1));
            int status;
            if (kind_state == NULL) return SO_FAIL(fmu, "out of memory");
            memcpy(kind_state, p, sizeof(double) * (size_t)kind_size);
            status = fmu->kind->set_state(fmu, kind_state);
            free(kind_state);
            if (status != 0) return fmi2Error;
        }
        /* the outputs as they were (create recomputed them) */
        memcpy(fmu->values, bytes + sizeof header, sizeof(double) * (size_t)fmu->nvars);
    }
    fmu->k = (int64_t)header[H_K];
    fmu->time = header[H_TIME];
    return fmi2OK;
}

/* Set a state; on failure the instance returns to the state it had. */
static fmi2Status set_serialized(so_fmu *fmu, const unsigned char *bytes, size_t size)
{
    so_fmu_state backup = {0, NULL};
    fmi2Status status;
    if (check_serialized(fmu, bytes, size) != fmi2OK) return fmi2Error;
    if (serialize(fmu, &backup) != fmi2OK) return SO_FAIL(fmu, "out of memory");
    status = deserialize_into(fmu, bytes);
    if (status != fmi2OK) deserialize_into(fmu, backup.bytes);
    free(backup.bytes);
    return status;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    so_fmu *fmu = (so_fmu *)c;
    so_fmu_state *state;
    if (fmu == NULL) return fmi2Error;
    if (FMUstate == NULL) return SO_FAIL(fmu, "fmi2GetFMUstate: NULL FMUstate pointer");
    state = (so_fmu_state *)*FMUstate;
    if (state == NULL && (state = calloc(1, sizeof(so_fmu_state))) == NULL) return SO_FAIL(fmu, "out of memory");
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
    return set_serialized(fmu, state->bytes, state->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    so_fmu_state *state;
    if (c == NULL) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    state = (so_fmu_state *)*FMUstate;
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
    *size = ((so_fmu_state *)FMUstate)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    so_fmu *fmu = (so_fmu *)c;
    const so_fmu_state *state = (const so_fmu_state *)FMUstate;
    if (fmu == NULL) return fmi2Error;
    if (state == NULL || serializedState == NULL) return SO_FAIL(fmu, "fmi2SerializeFMUstate: NULL argument");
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
    if (check_serialized(fmu, (const unsigned char *)serializedState, size) != fmi2OK) return fmi2Error;
    state = (so_fmu_state *)*FMUstate;
    if (state == NULL && (state = calloc(1, sizeof(so_fmu_state))) == NULL) return SO_FAIL(fmu, "out of memory");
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

/* ---- files with UTF-8 names ------------------------------------------------------------ */

#ifdef _WIN32
#include <windows.h>
static FILE *open_utf8(const char *path, const char *mode)
{
    wchar_t wpath[SO_STRING_MAX], wmode[8];
    if (MultiByteToWideChar(CP_UTF8, 0, path, -1, wpath, SO_STRING_MAX) == 0) return NULL;
    if (MultiByteToWideChar(CP_UTF8, 0, mode, -1, wmode, 8) == 0) return NULL;
    return _wfopen(wpath, wmode);
}
#else
static FILE *open_utf8(const char *path, const char *mode) { return fopen(path, mode); }
#endif

/* ---- for the pythonfmu FMUs, which drive this layer from Python --------------------------- */

/* The values of an instance, by value reference (Reals, Integers, Booleans as doubles): read-only for
 * the caller. nvars receives their number. */
SO_API const double *so_fmu_values(fmi2Component c, int32_t *nvars)
{
    const so_fmu *fmu = (const so_fmu *)c;
    if (fmu == NULL || nvars == NULL) return NULL;
    *nvars = fmu->nvars;
    return fmu->values;
}
