/* The named blocks of syncobs.h: sizes, field tables for Python, binders for C. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>

#include "core.h"

const char *so_version(void) { return SO_VERSION; }

/* The sizes but the sums SO_CORE and SO_RING (not recursive: so_dim inlines into the binders, a run's binding
 * costs a few additions). */
static int64_t base_dim(so_size size, const so_dims *d)
{
    const int64_t n = d->n, r = d->r, m = d->m, p = d->p, c = d->m + d->p;
    switch (size) {
    case SO_ONE: return 1;
    case SO_N: return n;
    case SO_R: return r;
    case SO_M: return m;
    case SO_P: return p;
    case SO_C: return c;
    case SO_NN: return n * n;
    case SO_NR: return n * r;
    case SO_NM: return n * m;
    case SO_NP: return n * p;
    case SO_NC: return n * c;
    case SO_CC: return c * c;
    case SO_MM: return m * m;
    case SO_THETA: return SO_THETA_COUNT;
    case SO_CORE: case SO_RING: break;
    }
    return 0;
}

#define SO_SUM_BASE(name, size) + base_dim(size, d)
int64_t so_dim(so_size size, const so_dims *d)
{
    const int64_t core = 0 SO_STATE_CORE_FIELDS(SO_SUM_BASE);
    switch (size) {
    case SO_CORE: return core;
    case SO_RING: return (SO_STAMP_LATENCY_MAX + 1) * (core + 2 * (int64_t)d->r + 4 * (int64_t)d->m);
    default: return base_dim(size, d);
    }
}
#undef SO_SUM_BASE

int64_t so_columns(so_size size, const so_dims *d)
{
    switch (size) {
    case SO_NN: return d->n;
    case SO_NR: return d->r;
    case SO_NM: case SO_MM: return d->m;
    case SO_NP: return d->p;
    case SO_NC: case SO_CC: return d->m + d->p;
    default: return 0;
    }
}

static const char *shape_of(so_size size)
{
    switch (size) {
    case SO_ONE: return "";
    case SO_N: return "n";
    case SO_R: return "r";
    case SO_M: return "m";
    case SO_P: return "p";
    case SO_C: return "c";
    case SO_NN: return "n,n";
    case SO_NR: return "n,r";
    case SO_NM: return "n,m";
    case SO_NP: return "n,p";
    case SO_NC: return "n,c";
    case SO_CC: return "c,c";
    case SO_MM: return "m,m";
    case SO_CORE: return "core";
    case SO_THETA: return "theta";
    case SO_RING: return "ring";
    }
    return "";
}

const char *so_shape_name(so_size size) { return shape_of(size); }

typedef struct {
    const char *name;
    so_size size;
    const char *unit;
    int32_t optional;
    const char *description;
} so_field;

/* An entry of a field table: the model's fields carry their unit, optional flag and description
   (SO_MODEL_DOCUMENTED), the other blocks' names and sizes only (the rest NULL, 0, NULL). */
#define SO_FIELD_ROW(name, size, unit, optional, description, ...) {#name, size, unit, optional, description},
#define SO_FIELD_ENTRY(...) SO_FIELD_ROW(__VA_ARGS__, NULL, 0, NULL, 0)
#define SO_LAYOUT_TABLE(id, name, fields) static const so_field name##_fields[] = {fields(SO_FIELD_ENTRY)};
SO_LAYOUTS(SO_LAYOUT_TABLE)
#undef SO_LAYOUT_TABLE
#undef SO_FIELD_ENTRY
#undef SO_FIELD_ROW

static const so_field *fields_of(int32_t layout, int32_t *count)
{
#define SO_LAYOUT_CASE(id, name, fields) \
    case SO_LAYOUT_##id: *count = (int32_t)(sizeof(name##_fields) / sizeof(name##_fields[0])); return name##_fields;
    switch (layout) {
    SO_LAYOUTS(SO_LAYOUT_CASE)
    default: *count = 0; return NULL;
    }
#undef SO_LAYOUT_CASE
}

typedef struct {
    const char *group, *name;
    int64_t value;
} so_named;

#define SO_NAMED_LAYOUT(id, name, fields) {"layout", #name, SO_LAYOUT_##id},
#define SO_NAMED_MODE(id, name) {"mode", #name, SO_MODE_##id},
#define SO_NAMED_JUMP(id, name) {"jump", #name, SO_JUMP_##id},
#define SO_NAMED_STATUS(id, name, value) {"status", #name, SO_##id},
static const so_named named_constants[] = {
    SO_LAYOUTS(SO_NAMED_LAYOUT) SO_MODES(SO_NAMED_MODE) SO_JUMPS(SO_NAMED_JUMP) SO_STATUSES(SO_NAMED_STATUS)
    {"limit", "stamp_latency_max", SO_STAMP_LATENCY_MAX},
    {"default", "contact_stiffness", (int64_t)SO_CONTACT_STIFFNESS},
};
#undef SO_NAMED_LAYOUT
#undef SO_NAMED_MODE
#undef SO_NAMED_JUMP
#undef SO_NAMED_STATUS

const char *so_named_constant(int32_t index, const char **group, int64_t *value)
{
    if (index < 0 || index >= (int32_t)(sizeof(named_constants) / sizeof(named_constants[0]))) return NULL;
    *group = named_constants[index].group;
    *value = named_constants[index].value;
    return named_constants[index].name;
}

int64_t so_layout_size(int32_t layout, const so_dims *d)
{
    int32_t count, i;
    int64_t total = 0;
    const so_field *f = fields_of(layout, &count);
    for (i = 0; i < count; i++) total += so_dim(f[i].size, d);
    return total;
}

int32_t so_layout_field(int32_t layout, int32_t index, const so_dims *d, const char **name, int64_t *offset,
                        int64_t *length)
{
    int32_t count, i;
    int64_t off = 0;
    const so_field *f = fields_of(layout, &count);
    if (index < 0 || index >= count) return SO_FAILED;
    for (i = 0; i < index; i++) off += so_dim(f[i].size, d);
    *name = f[index].name;
    *offset = off;
    *length = so_dim(f[index].size, d);
    return SO_OK;
}

int32_t so_layout_field_doc(int32_t layout, int32_t index, const char **shape, const char **unit,
                            int32_t *optional, const char **description)
{
    int32_t count;
    const so_field *f = fields_of(layout, &count);
    if (index < 0 || index >= count) return -1;
    *shape = shape_of(f[index].size);
    *unit = f[index].unit;
    *optional = f[index].optional;
    *description = f[index].description;
    return 0;
}

#define SO_BIND_FIELD(name, size) v->name = base + off; off += so_dim(size, d);
void so_bind_model(so_model_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_MODEL_FIELDS(SO_BIND_FIELD) }
void so_bind_options(so_option_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_OPTION_FIELDS(SO_BIND_FIELD) }
void so_bind_constants(so_constant_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_CONSTANT_FIELDS(SO_BIND_FIELD) }
void so_bind_state(so_state_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_STATE_FIELDS(SO_BIND_FIELD) }
void so_bind_info(so_info_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_INFO_FIELDS(SO_BIND_FIELD) }
void so_bind_sensors(so_sensor_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_SENSOR_FIELDS(SO_BIND_FIELD) }
void so_bind_adaptive(so_adaptive_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_ADAPTIVE_FIELDS(SO_BIND_FIELD) }

#define SO_SUM_FIELD(name, size) + so_dim(size, d)
int64_t so_state_size(const so_dims *d) { return 0 SO_STATE_FIELDS(SO_SUM_FIELD); }

/* The lengths the scratch block's fields are declared in (SO_WORK_DOUBLES of core.h). */
#define SO_WORK_LENGTHS(d) \
    const int64_t n = (d)->n, r = (d)->r, m = (d)->m, c = (d)->m + (d)->p, core = so_dim(SO_CORE, d), \
                  consts = 0 SO_CONSTANT_FIELDS(SO_SUM_FIELD)
#define SO_WORK_SUM(name, length) + (length)

/* The doubles, the int32 index arrays and 8 bytes more (never a request of 0 bytes). */
int64_t so_work_bytes(const so_dims *d)
{
    SO_WORK_LENGTHS(d);
    return 8 * (0 SO_WORK_DOUBLES(SO_WORK_SUM)) + 4 * (0 SO_WORK_INDICES(SO_WORK_SUM)) + 8;
}

void so_work_bind(so_work *w, void *bytes, const so_dims *d)
{
    SO_WORK_LENGTHS(d);
    double *x = (double *)bytes;
    int32_t *ix;
    int64_t i;
#define SO_WORK_BIND_DOUBLE(name, length) w->name = x; x += (length);
#define SO_WORK_BIND_INDEX(name, length) w->name = ix; ix += (length);
    SO_WORK_DOUBLES(SO_WORK_BIND_DOUBLE)
    ix = (int32_t *)x;
    SO_WORK_INDICES(SO_WORK_BIND_INDEX)
#undef SO_WORK_BIND_DOUBLE
#undef SO_WORK_BIND_INDEX
    for (i = 0; i < m; i++) w->no_stamps[i] = NAN;
    w->any_located = 0;
}

void so_message(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    if (err == NULL || errlen == 0) return;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}
