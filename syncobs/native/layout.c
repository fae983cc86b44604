/* The named blocks of syncobs.h: sizes, field tables for Python, binders for C. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>

#include "core.h"

const char *so_version(void) { return SO_VERSION; }

int64_t so_dim(so_size size, const so_dims *d)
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
#define SO_SUM_FIELD(name, size) + so_dim(size, d)
    case SO_CORE: return 0 SO_STATE_CORE_FIELDS(SO_SUM_FIELD);
    case SO_THETA: return SO_THETA_COUNT;
    case SO_RING: return (SO_STAMP_LATENCY_MAX + 1) * (so_dim(SO_CORE, d) + 2 * r + 4 * m);
#undef SO_SUM_FIELD
    }
    return 0;
}

typedef struct {
    const char *name;
    so_size size;
} so_field;

#define SO_FIELD_ENTRY(name, size) {#name, size},
#define SO_LAYOUT_TABLE(id, name, fields) static const so_field name##_fields[] = {fields(SO_FIELD_ENTRY)};
SO_LAYOUTS(SO_LAYOUT_TABLE)
#undef SO_LAYOUT_TABLE
#undef SO_FIELD_ENTRY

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

#define SO_BIND_FIELD(name, size) v->name = base + off; off += so_dim(size, d);
void so_bind_model(so_model_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_MODEL_FIELDS(SO_BIND_FIELD) }
void so_bind_options(so_option_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_OPTION_FIELDS(SO_BIND_FIELD) }
void so_bind_constants(so_constant_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_CONSTANT_FIELDS(SO_BIND_FIELD) }
void so_bind_state(so_state_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_STATE_FIELDS(SO_BIND_FIELD) }
void so_bind_info(so_info_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_INFO_FIELDS(SO_BIND_FIELD) }
void so_bind_sensors(so_sensor_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_SENSOR_FIELDS(SO_BIND_FIELD) }
void so_bind_adaptive(so_adaptive_view *v, double *base, const so_dims *d) { int64_t off = 0; SO_ADAPTIVE_FIELDS(SO_BIND_FIELD) }

int64_t so_state_size(const so_dims *d) { return so_layout_size(SO_LAYOUT_STATE, d); }

/* Scratch layout: the doubles first (8-byte aligned), then the int32 index arrays. */
static int64_t work_doubles(const so_dims *d)
{
    const int64_t n = d->n, m = d->m, c = d->m + d->p;
    return 2 * n + 6 * c + 2 * m + so_dim(SO_CORE, d) + m * m + 2 * m + 2 * d->r + 4 * m
           + so_layout_size(SO_LAYOUT_CONSTANTS, d) + 2 * n * n + m;
}

int64_t so_work_bytes(const so_dims *d)
{
    const int64_t c = d->m + d->p;
    return 8 * work_doubles(d) + 4 * (c + d->m) + 8;
}

void so_work_bind(so_work *w, void *bytes, const so_dims *d)
{
    double *x = (double *)bytes;
    int64_t i;
    const int64_t n = d->n, m = d->m, c = d->m + d->p;
    w->qm = x; x += n;
    w->uf = x; x += n;
    w->gam_k = x; x += c;
    w->gam_f = x; x += c;
    w->y0 = x; x += c;
    w->lo = x; x += c;
    w->hi = x; x += c;
    w->P = x; x += c;
    w->closed = x; x += m;
    w->rise = x; x += m;
    w->saved = x; x += so_dim(SO_CORE, d);
    w->A = x; x += m * m;
    w->b = x; x += m;
    w->z = x; x += m;
    w->Fm = x; x += d->r;
    w->Fs = x; x += d->r;
    w->target = x; x += m;
    w->again = x; x += m;
    w->stamped = x; x += m;
    w->located = x; x += m;
    w->no_stamps = x; x += m;
    for (i = 0; i < m; i++) w->no_stamps[i] = NAN;
    w->any_located = 0;
    w->part_storage = x; x += so_layout_size(SO_LAYOUT_CONSTANTS, d);
    w->scratch = x; x += 2 * n * n;
    w->idx = (int32_t *)x;
    w->jumped = w->idx + c;
}

void so_message(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    if (err == NULL || errlen == 0) return;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}
