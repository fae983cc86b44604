/* What the FMI layers of the native FMUs (fmi2.c, fmi3.c) share: the instance read from the binding file,
 * its life cycle below the state machine, the messages through the layer's logger, the access of the kinds
 * (SO_FMU_KINDS in fmu.h) to the values, and the serialized FMU state. Statuses are fmi2Status values (FMI 3.0's
 * fmi3Status has the same numbers for OK ... Fatal). */
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

#define SO_FMU_KIND_ENTRY(name) &so_##name##_kind,
static const so_fmu_kind *const kinds[] = {SO_FMU_KINDS(SO_FMU_KIND_ENTRY)};
static const char *const type_names[] = {"Real", "Integer", "Boolean", "String"}; /* by so_type */
static const char *const causality_names[] = {"parameter", "input", "output"}; /* by so_causality */

/* ---- messages ------------------------------------------------------------------ */

void so_fmu_vlog(const so_fmu *fmu, fmi2Status status, const char *category, const char *fmt, va_list ap)
{
    char message[2 * SO_STRING_MAX];
    if (fmu == NULL || fmu->send == NULL) return;
    if (status == fmi2OK && !fmu->logging_on) return;
    vsnprintf(message, sizeof message, fmt, ap);
    fmu->send(fmu, status, category, message);
}

void so_fmu_log(const so_fmu *fmu, fmi2Status status, const char *category, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    so_fmu_vlog(fmu, status, category, fmt, ap);
    va_end(ap);
}

fmi2Status so_fmu_fail(const so_fmu *fmu, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    so_fmu_vlog(fmu, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}
#define SO_FAIL so_fmu_fail

char *so_fmu_copy_string(const char *s)
{
    char *out = malloc(strlen(s) + 1);
    if (out != NULL) strcpy(out, s);
    return out;
}

const char *so_fmu_mode_name(so_fmu_mode mode)
{
    switch (mode) {
    case SO_MODE_INSTANTIATED: return "instantiated";
    case SO_MODE_INITIALIZATION: return "initialization mode";
    case SO_MODE_STEPPING: return "step mode";
    case SO_MODE_TERMINATED: return "terminated";
    case SO_MODE_EVENT: return "event mode";
    }
    return "?";
}

/* ---- access for the kinds -------------------------------------------------------- */

const char *so_fmu_string(const so_fmu *fmu, int32_t field)
{
    return fmu->strings[fmu->vr_of[field][0]];
}

const char *so_fmu_item(const so_fmu *fmu, int32_t field)
{
    const so_var *v = &fmu->vars[fmu->vr_of[field][0]];
    const int32_t value = (int32_t)fmu->values[fmu->vr_of[field][0]];
    return v->n_items > 0 && value >= 1 && value <= v->n_items ? v->items[value - 1] : "";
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
    if (!(ratio < SO_FMU_MAX_STEPS + 0.5)) {
        so_fmu_log(fmu, fmi2Error, "logStatusError",
                   "communication step %s s is %.4g internal steps of h = %s s: a doStep takes at most %d internal "
                   "steps (split it into shorter communication steps)",
                   so_repr_double(step, a, sizeof a), ratio, so_repr_double(h, b, sizeof b), SO_FMU_MAX_STEPS);
        return -1;
    }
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
char *so_fmu_path_of_uri(const char *uri)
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

/* The kind's model, destroyed and freed (none: nothing to do). */
void so_fmu_destroy_model(so_fmu *fmu)
{
    if (fmu->model == NULL) return;
    fmu->kind->destroy(fmu->model);
    free(fmu->model);
    fmu->model = NULL;
}

void so_fmu_free(so_fmu *fmu)
{
    int32_t i;
    if (fmu == NULL) return;
    if (fmu->kind != NULL) so_fmu_destroy_model(fmu);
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
    free(fmu->extent);
    free(fmu->access);
    free(fmu->access3);
    free(fmu->layer);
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

/* "array <vr> <count>": the FMI 3.0 variable at vr addresses the values vr ... vr + count - 1, declared before,
 * alike, and in no other array. */
static int read_array(so_fmu *fmu, const char *line)
{
    int32_t vr, count, i;
    if (fmu->vars == NULL || sscanf(line, "array %d %d", &vr, &count) != 2 || vr < 0 || count < 1
        || count > fmu->nvars - vr)
        return -1;
    for (i = vr; i < vr + count; i++) {
        const so_var *v = &fmu->vars[i], *first = &fmu->vars[vr];
        if (v->name == NULL || fmu->extent[i] != 1 || v->type != first->type || v->causality != first->causality
            || v->fixed != first->fixed || v->n_items != first->n_items)
            return -1;
    }
    for (i = vr; i < vr + count; i++) fmu->extent[i] = 0;
    fmu->extent[vr] = count;
    return 0;
}

/* Read resources/syncobs_fmu.txt into a new instance; NULL with a message in err. */
so_fmu *so_fmu_read_binding(const char *resource_dir, const char *guid, char *err, size_t errlen)
{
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
            fmu->extent = calloc((size_t)fmu->nvars + 1, sizeof(int32_t));
            if (!fmu->vars || !fmu->values || !fmu->derivs || !fmu->derivs_set || !fmu->start || !fmu->strings || !fmu->start_strings
                || !fmu->extent) {
                so_message(err, errlen, "out of memory");
                goto done;
            }
            for (i = 0; i < fmu->nvars; i++) {
                fmu->vars[i].field = -1;
                fmu->extent[i] = 1;
            }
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
            v->name = so_fmu_copy_string(name);
            for (f = 0; f < fmu->kind->nfields; f++)
                if (strcmp(fmu->kind->fields[f].name, field) == 0) v->field = f;
            if ((int)v->type < 0 || (int)v->causality < 0 || v->field < 0 || v->name == NULL) {
                so_message(err, errlen, "%s, line %d: unknown type, causality or field of %s", path, line_no, name);
                goto done;
            }
            if (v->causality != fmu->kind->fields[v->field].causality) {
                so_message(err, errlen, "%s, line %d: %s is declared %s but field %s of the %s kind is %s", path,
                           line_no, name, causality, field, fmu->kind->name,
                           causality_names[fmu->kind->fields[v->field].causality]);
                goto done;
            }
            if (v->type == SO_STRING) {
                fmu->start_strings[vr] = decode_string(start);
                if (fmu->start_strings[vr] == NULL) {
                    so_message(err, errlen, "%s, line %d: bad String start of %s", path, line_no, name);
                    goto done;
                }
            } else {
                fmu->start[vr] = start[0] ? so_strtod_c(start, NULL) : 0.0;
            }
        } else if (strcmp(word, "items") == 0) {
            if (read_items(fmu, line) != 0) {
                so_message(err, errlen, "%s, line %d: bad items line", path, line_no);
                goto done;
            }
        } else if (strcmp(word, "fmi") == 0) {
            fmu->fmi3 = strncmp(line, "fmi 3", 5) == 0;
        } else if (strcmp(word, "array") == 0) {
            if (read_array(fmu, line) != 0) {
                so_message(err, errlen, "%s, line %d: bad array line (after the variables: entries of one type, "
                           "causality and variability, in no other array)", path, line_no);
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
        so_fmu_free(fmu);
        return NULL;
    }
    return fmu;
}

int so_fmu_restore_start(so_fmu *fmu)
{
    int32_t i;
    memcpy(fmu->values, fmu->start, sizeof(double) * (size_t)fmu->nvars);
    memset(fmu->derivs, 0, sizeof(double) * (size_t)fmu->nvars);
    memset(fmu->derivs_set, 0, (size_t)fmu->nvars);
    fmu->derivs_lo = fmu->derivs_hi = 0;
    for (i = 0; i < fmu->nvars; i++) {
        free(fmu->strings[i]);
        fmu->strings[i] = NULL;
        if (fmu->start_strings[i] != NULL && (fmu->strings[i] = so_fmu_copy_string(fmu->start_strings[i])) == NULL) return -1;
    }
    return 0;
}

/* ---- FMU state ----------------------------------------------------------------------- */

/* The serialized state, generic over what a kind keeps (integers and doubles little-endian):
 *
 *   header (SO_STATE_HEADER bytes)
 *     0  "SYNCOBST"                     8  format version (u32)       12  header size (u32)
 *     16 the kind's tag: FNV-1a 64 of its name (u64)
 *     24 bytes of the values (u64)      32 bytes of the Strings (u64) 40 bytes of the kind's state (u64)
 *     48 bytes of the payload (u64): the sum of the three
 *     56 mode (u32)   60 flags (u32: 1 model created, 2 stop time defined)   64 internal steps k (i64)
 *     72 t0, 80 time, 88 stop time (f64)   96 the variables' layout: FNV-1a 64 over their types and bindings
 *   payload: the values by value reference (f64), the Strings (SO_STRING_MAX bytes each, NUL-terminated), the
 *            kind's dynamic state (f64, state_size of them)
 *   checksum: FNV-1a 64 over header and payload (u64)
 *
 * fmi2DeSerializeFMUstate and fmi2SetFMUstate check all of it before anything changes: a state of another
 * kind or model, truncated, damaged (checksum) or with values the instance cannot hold is refused. */
#define SO_STATE_MAGIC "SYNCOBST"
#define SO_STATE_VERSION 2u
#define SO_STATE_HEADER 104
#define SO_STATE_MAX_BYTES (((uint64_t)1) << 40)

enum { SO_STATE_CREATED = 1, SO_STATE_STOP_DEFINED = 2 };

typedef struct {
    uint32_t version, header_size;
    uint64_t kind_tag, values_bytes, strings_bytes, kind_bytes, payload_bytes;
    uint32_t mode, flags;
    int64_t k;
    double t0, time, stop_time;
    uint64_t layout;
} so_state_header;

static uint64_t fnv1a64(uint64_t h, const void *data, size_t size)
{
    const unsigned char *p = data;
    size_t i;
    for (i = 0; i < size; i++) h = (h ^ p[i]) * 0x100000001b3ULL;
    return h;
}
#define SO_FNV_BASIS 0xcbf29ce484222325ULL

static uint64_t kind_tag(const so_fmu_kind *kind) { return fnv1a64(SO_FNV_BASIS, kind->name, strlen(kind->name)); }

static uint64_t layout_tag(const so_fmu *fmu)
{
    uint64_t h = SO_FNV_BASIS;
    int32_t i;
    h = fnv1a64(h, &fmu->nvars, sizeof fmu->nvars);
    for (i = 0; i < fmu->nvars; i++) {
        const so_var *v = &fmu->vars[i];
        const int32_t words[6] = {(int32_t)v->type, (int32_t)v->causality, v->fixed, v->field, v->index, v->n_items};
        h = fnv1a64(h, words, sizeof words);
    }
    return h;
}

static void put_u32(unsigned char *p, uint32_t v) { int i; for (i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static void put_u64(unsigned char *p, uint64_t v) { int i; for (i = 0; i < 8; i++) p[i] = (unsigned char)(v >> (8 * i)); }
static void put_f64(unsigned char *p, double v) { uint64_t u; memcpy(&u, &v, sizeof u); put_u64(p, u); }
static uint32_t get_u32(const unsigned char *p) { uint32_t v = 0; int i; for (i = 3; i >= 0; i--) v = v << 8 | p[i]; return v; }
static uint64_t get_u64(const unsigned char *p) { uint64_t v = 0; int i; for (i = 7; i >= 0; i--) v = v << 8 | p[i]; return v; }
static double get_f64(const unsigned char *p) { const uint64_t u = get_u64(p); double v; memcpy(&v, &u, sizeof v); return v; }

static void write_header(unsigned char *p, const so_state_header *h)
{
    memcpy(p, SO_STATE_MAGIC, 8);
    put_u32(p + 8, h->version);
    put_u32(p + 12, h->header_size);
    put_u64(p + 16, h->kind_tag);
    put_u64(p + 24, h->values_bytes);
    put_u64(p + 32, h->strings_bytes);
    put_u64(p + 40, h->kind_bytes);
    put_u64(p + 48, h->payload_bytes);
    put_u32(p + 56, h->mode);
    put_u32(p + 60, h->flags);
    put_u64(p + 64, (uint64_t)h->k);
    put_f64(p + 72, h->t0);
    put_f64(p + 80, h->time);
    put_f64(p + 88, h->stop_time);
    put_u64(p + 96, h->layout);
}

static void read_header(const unsigned char *p, so_state_header *h)
{
    h->version = get_u32(p + 8);
    h->header_size = get_u32(p + 12);
    h->kind_tag = get_u64(p + 16);
    h->values_bytes = get_u64(p + 24);
    h->strings_bytes = get_u64(p + 32);
    h->kind_bytes = get_u64(p + 40);
    h->payload_bytes = get_u64(p + 48);
    h->mode = get_u32(p + 56);
    h->flags = get_u32(p + 60);
    h->k = (int64_t)get_u64(p + 64);
    h->t0 = get_f64(p + 72);
    h->time = get_f64(p + 80);
    h->stop_time = get_f64(p + 88);
    h->layout = get_u64(p + 96);
}

static int32_t string_count(const so_fmu *fmu)
{
    int32_t i, count = 0;
    for (i = 0; i < fmu->nvars; i++) count += fmu->vars[i].type == SO_STRING;
    return count;
}

fmi2Status so_fmu_serialize(const so_fmu *fmu, so_fmu_state *state)
{
    so_state_header h;
    unsigned char *p;
    size_t size;
    int32_t i;
    h.version = SO_STATE_VERSION;
    h.header_size = SO_STATE_HEADER;
    h.kind_tag = kind_tag(fmu->kind);
    h.values_bytes = sizeof(double) * (uint64_t)fmu->nvars;
    h.strings_bytes = (uint64_t)string_count(fmu) * SO_STRING_MAX;
    h.kind_bytes = fmu->model != NULL ? sizeof(double) * (uint64_t)fmu->kind->state_size(fmu) : 0;
    h.payload_bytes = h.values_bytes + h.strings_bytes + h.kind_bytes;
    h.mode = (uint32_t)fmu->mode;
    h.flags = (fmu->model != NULL ? SO_STATE_CREATED : 0) | (fmu->stop_defined ? SO_STATE_STOP_DEFINED : 0);
    h.k = fmu->k;
    h.t0 = fmu->t0;
    h.time = fmu->time;
    h.stop_time = fmu->stop_defined ? fmu->stop_time : 0.0;
    h.layout = layout_tag(fmu);
    size = SO_STATE_HEADER + (size_t)h.payload_bytes + 8;
    if (state->size != size) {
        unsigned char *bytes = realloc(state->bytes, size);
        if (bytes == NULL) return fmi2Error;
        state->bytes = bytes;
        state->size = size;
    }
    memset(state->bytes, 0, size);
    write_header(state->bytes, &h);
    p = state->bytes + SO_STATE_HEADER;
    for (i = 0; i < fmu->nvars; i++) put_f64(p + 8 * (size_t)i, fmu->values[i]);
    p += h.values_bytes;
    for (i = 0; i < fmu->nvars; i++)
        if (fmu->vars[i].type == SO_STRING) {
            if (fmu->strings[i] != NULL) memcpy(p, fmu->strings[i], strlen(fmu->strings[i]));
            p += SO_STRING_MAX;
        }
    if (h.kind_bytes > 0) {
        const int64_t n = fmu->kind->state_size(fmu);
        double *kind_state = malloc(sizeof(double) * (size_t)(n + 1));
        if (kind_state == NULL) return fmi2Error;
        fmu->kind->get_state(fmu, kind_state);
        for (i = 0; i < n; i++) put_f64(p + 8 * (size_t)i, kind_state[i]);
        free(kind_state);
    }
    put_u64(state->bytes + size - 8, fnv1a64(SO_FNV_BASIS, state->bytes, size - 8));
    return fmi2OK;
}

/* A value that the variable can hold (what fmi2SetXxx would accept), for the checks of a state. */
static int holdable(const so_var *v, double x)
{
    switch (v->type) {
    case SO_REAL: return isfinite(x);
    case SO_INTEGER:
        return x == floor(x) && x >= -2147483648.0 && x <= 2147483647.0 && (v->n_items == 0 || (x >= 1 && x <= v->n_items));
    case SO_BOOLEAN: return x == 0.0 || x == 1.0;
    case SO_STRING: return x == 0.0;
    }
    return 0;
}

static const char *kind_of_tag(uint64_t tag)
{
    size_t i;
    for (i = 0; i < sizeof kinds / sizeof kinds[0]; i++)
        if (kind_tag(kinds[i]) == tag) return kinds[i]->name;
    return NULL;
}

/* Check a serialized state against this instance before anything is changed. */
fmi2Status so_fmu_check_serialized(so_fmu *fmu, const char *call, const unsigned char *bytes, size_t size)
{
    so_state_header h;
    const unsigned char *p;
    uint64_t expected;
    int32_t i;
    char a[32];
    if (bytes == NULL || size < SO_STATE_HEADER + 8)
        return SO_FAIL(fmu, "%s: the FMU state is truncated (%zu bytes; a header alone is %d)", call, size,
                       SO_STATE_HEADER + 8);
    if (memcmp(bytes, SO_STATE_MAGIC, 8) != 0) return SO_FAIL(fmu, "%s: not a syncobs FMU state (bad magic)", call);
    read_header(bytes, &h);
    if (h.version != SO_STATE_VERSION)
        return SO_FAIL(fmu, "%s: an FMU state of format version %u; this FMU reads version %u", call, h.version,
                       SO_STATE_VERSION);
    if (h.header_size != SO_STATE_HEADER)
        return SO_FAIL(fmu, "%s: the FMU state is damaged (header size %u, expected %d)", call, h.header_size,
                       SO_STATE_HEADER);
    if (h.values_bytes >= SO_STATE_MAX_BYTES || h.strings_bytes >= SO_STATE_MAX_BYTES || h.kind_bytes >= SO_STATE_MAX_BYTES
        || h.payload_bytes != h.values_bytes + h.strings_bytes + h.kind_bytes)
        return SO_FAIL(fmu, "%s: the FMU state is damaged (its part sizes do not add up)", call);
    expected = SO_STATE_HEADER + h.payload_bytes + 8;
    if ((uint64_t)size != expected)
        return SO_FAIL(fmu, "%s: the FMU state has %zu bytes, its header states %llu (%s)", call, size,
                       (unsigned long long)expected, (uint64_t)size < expected ? "truncated" : "trailing bytes");
    if (fnv1a64(SO_FNV_BASIS, bytes, size - 8) != get_u64(bytes + size - 8))
        return SO_FAIL(fmu, "%s: the FMU state is damaged (checksum mismatch)", call);
    if (h.kind_tag != kind_tag(fmu->kind)) {
        const char *other = kind_of_tag(h.kind_tag);
        return SO_FAIL(fmu, "%s: an FMU state of another FMU kind (%s), this FMU is of kind %s", call,
                       other != NULL ? other : "unknown", fmu->kind->name);
    }
    if (h.values_bytes != sizeof(double) * (uint64_t)fmu->nvars || h.strings_bytes != (uint64_t)string_count(fmu) * SO_STRING_MAX
        || h.layout != layout_tag(fmu))
        return SO_FAIL(fmu, "%s: an FMU state of another model (%llu values, this FMU %d, or other variables)", call,
                       (unsigned long long)(h.values_bytes / sizeof(double)), fmu->nvars);
    if (h.mode > SO_MODE_TERMINATED || (h.flags & ~(uint32_t)(SO_STATE_CREATED | SO_STATE_STOP_DEFINED)) != 0
        || (h.mode == SO_MODE_STEPPING && !(h.flags & SO_STATE_CREATED))
        || ((h.flags & SO_STATE_CREATED) && h.mode != SO_MODE_STEPPING && h.mode != SO_MODE_TERMINATED)
        || (!(h.flags & SO_STATE_CREATED) && h.kind_bytes != 0) || h.kind_bytes % sizeof(double) != 0)
        return SO_FAIL(fmu, "%s: the FMU state is inconsistent (mode %u, flags %u, %llu bytes of model state)", call,
                       h.mode, h.flags, (unsigned long long)h.kind_bytes);
    if (!(h.k >= 0 && h.k < ((int64_t)1 << 53)) || !isfinite(h.t0) || !isfinite(h.time)
        || ((h.flags & SO_STATE_STOP_DEFINED) && !(h.stop_time >= h.t0)))
        return SO_FAIL(fmu, "%s: the FMU state is inconsistent (step count %lld, t0 %s, time or stop time)", call,
                       (long long)h.k, so_repr_double(h.t0, a, sizeof a));
    p = bytes + SO_STATE_HEADER;
    for (i = 0; i < fmu->nvars; i++) {
        const double x = get_f64(p + 8 * (size_t)i);
        if (!holdable(&fmu->vars[i], x))
            return SO_FAIL(fmu, "%s: the FMU state holds %s = %s, which is not finite or not a value of its type", call,
                           fmu->vars[i].name, so_repr_double(x, a, sizeof a));
    }
    p += h.values_bytes;
    for (i = 0; i < fmu->nvars; i++)
        if (fmu->vars[i].type == SO_STRING) {
            if (memchr(p, 0, SO_STRING_MAX) == NULL)
                return SO_FAIL(fmu, "%s: the FMU state is damaged (String %s is not terminated)", call, fmu->vars[i].name);
            p += SO_STRING_MAX;
        }
    /* the kind's own checks, when the instance's model has the state's shape (else when the state is set) */
    if (h.kind_bytes > 0 && fmu->kind->check_state != NULL && fmu->model != NULL
        && sizeof(double) * (uint64_t)fmu->kind->state_size(fmu) == h.kind_bytes) {
        const int64_t n = (int64_t)(h.kind_bytes / sizeof(double));
        double *kind_state = malloc(sizeof(double) * (size_t)(n + 1));
        int status;
        if (kind_state == NULL) return SO_FAIL(fmu, "%s: out of memory", call);
        for (i = 0; i < n; i++) kind_state[i] = get_f64(p + 8 * (size_t)i);
        status = fmu->kind->check_state(fmu, kind_state);
        free(kind_state);
        if (status != 0) return SO_FAIL(fmu, "%s: the FMU state is refused (see the message before)", call);
    }
    return fmi2OK;
}

static fmi2Status deserialize_into(so_fmu *fmu, const unsigned char *bytes)
{
    so_state_header h;
    const unsigned char *p;
    int32_t i;
    read_header(bytes, &h);
    p = bytes + SO_STATE_HEADER;
    /* parameters and inputs first: the model is made from them */
    for (i = 0; i < fmu->nvars; i++) fmu->values[i] = get_f64(p + 8 * (size_t)i);
    p += h.values_bytes;
    for (i = 0; i < fmu->nvars; i++)
        if (fmu->vars[i].type == SO_STRING) {
            char *copy = so_fmu_copy_string((const char *)p);
            if (copy == NULL) return SO_FAIL(fmu, "out of memory");
            free(fmu->strings[i]);
            fmu->strings[i] = copy;
            p += SO_STRING_MAX;
        }
    fmu->t0 = h.t0;
    fmu->stop_time = h.stop_time;
    fmu->stop_defined = (h.flags & SO_STATE_STOP_DEFINED) != 0;
    fmu->mode = (so_fmu_mode)h.mode;
    fmu->k = 0;
    so_fmu_destroy_model(fmu);
    if (h.flags & SO_STATE_CREATED) {
        const int64_t n = (int64_t)(h.kind_bytes / sizeof(double));
        int64_t kind_size;
        if (fmu->kind->create(fmu) != 0) return fmi2Error;
        kind_size = fmu->kind->state_size(fmu);
        if (kind_size != n)
            return SO_FAIL(fmu, "the FMU state's model part has %lld values, the model %lld", (long long)n,
                           (long long)kind_size);
        {
            double *kind_state = malloc(sizeof(double) * (size_t)(n + 1));
            int status;
            if (kind_state == NULL) return SO_FAIL(fmu, "out of memory");
            for (i = 0; i < n; i++) kind_state[i] = get_f64(p + 8 * (size_t)i);
            status = fmu->kind->check_state != NULL ? fmu->kind->check_state(fmu, kind_state) : 0;
            if (status == 0) status = fmu->kind->set_state(fmu, kind_state);
            free(kind_state);
            if (status != 0) return fmi2Error;
        }
        /* the outputs as they were (create recomputed them) */
        for (i = 0; i < fmu->nvars; i++) fmu->values[i] = get_f64(bytes + SO_STATE_HEADER + 8 * (size_t)i);
    }
    fmu->k = h.k;
    fmu->time = h.time;
    return fmi2OK;
}

/* Set a state; on failure the instance returns to the state it had. */
fmi2Status so_fmu_set_serialized(so_fmu *fmu, const char *call, const unsigned char *bytes, size_t size)
{
    so_fmu_state backup = {SO_STATE_TAG, NULL, 0, NULL};
    fmi2Status status;
    if (so_fmu_check_serialized(fmu, call, bytes, size) != fmi2OK) return fmi2Error;
    if (so_fmu_serialize(fmu, &backup) != fmi2OK) return SO_FAIL(fmu, "out of memory");
    status = deserialize_into(fmu, bytes);
    if (status != fmi2OK) deserialize_into(fmu, backup.bytes);
    free(backup.bytes);
    return status;
}

so_fmu_state *so_fmu_new_state(const so_fmu *fmu)
{
    so_fmu_state *state = calloc(1, sizeof(so_fmu_state));
    if (state != NULL) {
        state->tag = SO_STATE_TAG;
        state->kind = fmu->kind;
    }
    return state;
}

/* ---- the life cycle below the state machines ------------------------------------------ */

fmi2Status so_fmu_exit_initialization(so_fmu *fmu)
{
    fmu->k = 0;
    fmu->time = fmu->t0;
    if (fmu->kind->create(fmu) != 0) {
        so_fmu_destroy_model(fmu);
        return fmi2Error;  /* create logged why; the parameters can be corrected and the call repeated */
    }
    fmu->mode = SO_MODE_STEPPING;
    return fmi2OK;
}

fmi2Status so_fmu_reset(so_fmu *fmu)
{
    so_fmu_destroy_model(fmu);
    fmu->k = 0;
    fmu->t0 = fmu->time = 0.0;
    fmu->stop_defined = 0;
    if (so_fmu_restore_start(fmu) != 0) return SO_FAIL(fmu, "out of memory");
    fmu->mode = SO_MODE_INSTANTIATED;
    return fmi2OK;
}

fmi2Status so_fmu_do_step(so_fmu *fmu, const char *call, double t, double step)
{
    const double h = fmu->kind->internal_step(fmu);
    int64_t nsteps = 0;
    char a[32], b[32];
    if (!isfinite(t)) return SO_FAIL(fmu, "%s: current time %g is not finite", call, t);
    if (!(step > 0.0 && isfinite(step)))
        return SO_FAIL(fmu, "%s: communication step %s must be positive and finite", call,
                       so_repr_double(step, a, sizeof a));
    if (fabs(t - fmu->time) > 1e-9 * fmax(fabs(fmu->time), 1.0) + (h > 0.0 ? 1e-3 * h : 0.0))
        return SO_FAIL(fmu, "%s at t = %s s, but the FMU is at t = %s s", call, so_repr_double(t, a, sizeof a),
                       so_repr_double(fmu->time, b, sizeof b));
    if (h > 0.0) {
        if (step == fmu->steps_of[0] && h == fmu->steps_h[0]) {
            nsteps = fmu->steps_n[0];  /* the step checked before */
        } else if (step == fmu->steps_of[1] && h == fmu->steps_h[1]) {
            nsteps = fmu->steps_n[1];
        } else {
            if ((nsteps = so_fmu_steps_in(fmu, step, h)) < 0) return fmi2Error;
            fmu->steps_of[1] = fmu->steps_of[0];
            fmu->steps_h[1] = fmu->steps_h[0];
            fmu->steps_n[1] = fmu->steps_n[0];
            fmu->steps_of[0] = step;
            fmu->steps_h[0] = h;
            fmu->steps_n[0] = nsteps;
        }
    }
    if (fmu->kind->do_step(fmu, nsteps, t + step) != 0) return fmi2Error;
    if (fmu->derivs_hi > fmu->derivs_lo) {  /* they hold for one step */
        const size_t lo = (size_t)fmu->derivs_lo, count = (size_t)(fmu->derivs_hi - fmu->derivs_lo);
        memset(fmu->derivs + lo, 0, sizeof(double) * count);
        memset(fmu->derivs_set + lo, 0, count);
        fmu->derivs_lo = fmu->derivs_hi = 0;
    }
    fmu->k += nsteps;
    fmu->time = h > 0.0 ? fmu->t0 + (double)fmu->k * h : t + step;
    return fmi2OK;
}

/* ---- FMU states handed to the host -------------------------------------------------------- */

fmi2Status so_fmu_check_state_pointer(so_fmu *fmu, const char *call, const so_fmu_state *state)
{
    if (state->tag != SO_STATE_TAG || state->kind != fmu->kind)
        return SO_FAIL(fmu, "%s: not an FMU state made by %s of a %s FMU of this binary (or one already freed)", call,
                       fmu->state_calls, fmu->kind->name);
    return fmi2OK;
}

fmi2Status so_fmu_get_state(so_fmu *fmu, const char *call, void **slot)
{
    so_fmu_state *state;
    if (slot == NULL) return SO_FAIL(fmu, "%s: NULL FMU state pointer", call);
    state = (so_fmu_state *)*slot;
    if (state != NULL && so_fmu_check_state_pointer(fmu, call, state) != fmi2OK) return fmi2Error;
    if (state == NULL && (state = so_fmu_new_state(fmu)) == NULL) return SO_FAIL(fmu, "out of memory");
    if (so_fmu_serialize(fmu, state) != fmi2OK) {
        if (*slot == NULL) free(state);
        return SO_FAIL(fmu, "out of memory");
    }
    *slot = state;
    return fmi2OK;
}

fmi2Status so_fmu_set_state(so_fmu *fmu, const char *call, const void *pointer)
{
    const so_fmu_state *state = (const so_fmu_state *)pointer;
    if (state == NULL) return SO_FAIL(fmu, "%s: NULL FMU state", call);
    if (so_fmu_check_state_pointer(fmu, call, state) != fmi2OK) return fmi2Error;
    return so_fmu_set_serialized(fmu, call, state->bytes, state->size);
}

fmi2Status so_fmu_free_state(so_fmu *fmu, const char *call, void **slot)
{
    so_fmu_state *state;
    if (slot == NULL || *slot == NULL) return fmi2OK;
    state = (so_fmu_state *)*slot;
    if (so_fmu_check_state_pointer(fmu, call, state) != fmi2OK) return fmi2Error;
    state->tag = 0;
    free(state->bytes);
    free(state);
    *slot = NULL;
    return fmi2OK;
}

fmi2Status so_fmu_state_bytes(so_fmu *fmu, const char *call, const void *pointer, unsigned char *out, size_t size,
                              size_t *needed)
{
    const so_fmu_state *state = (const so_fmu_state *)pointer;
    if (state == NULL || (out == NULL && needed == NULL)) return SO_FAIL(fmu, "%s: NULL argument", call);
    if (so_fmu_check_state_pointer(fmu, call, state) != fmi2OK) return fmi2Error;
    if (needed != NULL) *needed = state->size;
    if (out == NULL) return fmi2OK;
    if (size < state->size) return SO_FAIL(fmu, "%s: %zu bytes given, %zu needed", call, size, state->size);
    memcpy(out, state->bytes, state->size);
    return fmi2OK;
}

fmi2Status so_fmu_deserialize_state(so_fmu *fmu, const char *call, const unsigned char *bytes, size_t size,
                                    void **slot)
{
    so_fmu_state *state;
    if (bytes == NULL || slot == NULL) return SO_FAIL(fmu, "%s: NULL argument", call);
    if (so_fmu_check_serialized(fmu, call, bytes, size) != fmi2OK) return fmi2Error;
    state = (so_fmu_state *)*slot;
    if (state != NULL && so_fmu_check_state_pointer(fmu, call, state) != fmi2OK) return fmi2Error;
    if (state == NULL && (state = so_fmu_new_state(fmu)) == NULL) return SO_FAIL(fmu, "out of memory");
    if (state->size != size) {
        unsigned char *copy = realloc(state->bytes, size);
        if (copy == NULL) {
            if (*slot == NULL) free(state);
            return SO_FAIL(fmu, "out of memory");
        }
        state->bytes = copy;
        state->size = size;
    }
    memcpy(state->bytes, bytes, size);
    *slot = state;
    return fmi2OK;
}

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

SO_API int32_t so_fmu_kind_field(const char *kind, int32_t index, const char **name, const char **causality)
{
    size_t i;
    if (kind == NULL || name == NULL || causality == NULL) return -1;
    for (i = 0; i < sizeof kinds / sizeof kinds[0]; i++)
        if (strcmp(kinds[i]->name, kind) == 0) {
            if (index < 0 || index >= kinds[i]->nfields) return 0;
            *name = kinds[i]->fields[index].name;
            *causality = causality_names[kinds[i]->fields[index].causality];
            return 1;
        }
    return -1;
}

SO_API int32_t so_fmu_kind_output(const char *kind, int32_t index, const char **shape, const char **vartype,
                                  const char **unit, const char **description)
{
    const char *name, *causality;
    const so_fmu_field *f;
    size_t i;
    const int32_t found = so_fmu_kind_field(kind, index, &name, &causality);
    if (found != 1 || shape == NULL || vartype == NULL || unit == NULL || description == NULL)
        return found == 1 ? -1 : found;
    for (i = 0; strcmp(kinds[i]->name, kind) != 0; i++) continue;
    f = &kinds[i]->fields[index];
    if (f->causality != SO_OUTPUT) return 0;
    *shape = so_shape_name(f->size);
    *vartype = type_names[f->type];
    *unit = f->unit != NULL ? f->unit : "";
    *description = f->description != NULL ? f->description : "";
    return 1;
}

SO_API const double *so_fmu_values(fmi2Component c, int32_t *nvars)
{
    const so_fmu *fmu = (const so_fmu *)c;
    if (fmu == NULL || nvars == NULL) return NULL;
    *nvars = fmu->nvars;
    return fmu->values;
}
