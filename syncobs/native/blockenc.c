/* The run log's messages (docs/design.md §9) as MCAP Message records, built without the GIL.
 *
 * A chunk (so_chunk) gathers Message records (MCAP opcode 0x05: op u8, record length u64, channel u16,
 * sequence u32 (0), log_time u64, publish_time u64, then the message data; little-endian) one after the
 * other, with one (channel, log_time, offset) entry per message for the chunk's MessageIndex records.
 * The writer thread of syncobs/mcaplog/writer.py compresses a chunk's bytes and writes the records
 * around it.
 *
 * The messages, in the protobuf wire format of the schemas of syncobs/mcaplog/schema.py:
 * - syncobs.Block: instance (1, string), first_step (2, varint), step (3, double), t (4, packed doubles),
 *   then per signal a syncobs.Signal (5): name (1, string), values (2, packed doubles);
 * - a per-sample message: field 1 the time t, field 1 + j the j-th value, every field a double (wire type 1).
 *
 * Sample k of a block is at t_k = t0 + (first_step + k) h; its log time is log_origin + rint(t_k 1e9) ns.
 * The values are a strided array: value (k, j) at values[k * row_stride + j * col_stride]. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "syncobs.h"

/* Bytes of a Message record before its data. */
#define SO_RECORD_HEADER 31

struct so_chunk {
    uint8_t *data;
    int64_t size, capacity;
    int64_t *index; /* (channel, log_time, offset) per message */
    int64_t count, index_capacity;
};

static int grow(so_chunk *c, int64_t bytes, int64_t messages)
{
    if (c->size + bytes > c->capacity) {
        int64_t capacity = c->capacity ? c->capacity : 1 << 16;
        uint8_t *data;
        while (capacity < c->size + bytes) capacity *= 2;
        data = realloc(c->data, (size_t)capacity);
        if (!data) return SO_FAILED;
        c->data = data;
        c->capacity = capacity;
    }
    if (c->count + messages > c->index_capacity) {
        int64_t capacity = c->index_capacity ? c->index_capacity : 1 << 10;
        int64_t *index;
        while (capacity < c->count + messages) capacity *= 2;
        index = realloc(c->index, (size_t)capacity * 3 * sizeof *index);
        if (!index) return SO_FAILED;
        c->index = index;
        c->index_capacity = capacity;
    }
    return SO_OK;
}

static uint8_t *put_le(uint8_t *out, uint64_t value, int bytes)
{
    int i;
    for (i = 0; i < bytes; i++) out[i] = (uint8_t)(value >> (8 * i));
    return out + bytes;
}

static uint8_t *put_double(uint8_t *out, double value)
{
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    memcpy(out, &value, 8);
    return out + 8;
#else
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    return put_le(out, bits, 8);
#endif
}

static int varint_size(uint64_t value)
{
    int n = 1;
    while (value >= 0x80) {
        value >>= 7;
        n++;
    }
    return n;
}

static uint8_t *put_varint(uint8_t *out, uint64_t value)
{
    while (value >= 0x80) {
        *out++ = (uint8_t)(value | 0x80);
        value >>= 7;
    }
    *out++ = (uint8_t)value;
    return out;
}

/* The header of a Message record of `length` data bytes at the chunk's end, and its index entry. */
static uint8_t *put_record(so_chunk *c, int32_t channel, int64_t log_time, int64_t publish_time, int64_t length)
{
    uint8_t *out = c->data + c->size;
    int64_t *entry = c->index + 3 * c->count;
    entry[0] = channel;
    entry[1] = log_time;
    entry[2] = c->size;
    c->count++;
    *out++ = 0x05;
    out = put_le(out, (uint64_t)(SO_RECORD_HEADER - 9 + length), 8);
    out = put_le(out, (uint64_t)channel, 2);
    out = put_le(out, 0, 4);
    out = put_le(out, (uint64_t)log_time, 8);
    return put_le(out, (uint64_t)publish_time, 8);
}

static double time_of(double t0, double step, int64_t first_step, int64_t k)
{
    return t0 + (double)(first_step + k) * step;
}

static int64_t ns_of(double t)
{
    return (int64_t)rint(t * 1e9);
}

SO_API so_chunk *so_chunk_new(void)
{
    return calloc(1, sizeof(so_chunk));
}

SO_API void so_chunk_free(so_chunk *c)
{
    if (!c) return;
    free(c->data);
    free(c->index);
    free(c);
}

SO_API void so_chunk_clear(so_chunk *c)
{
    c->size = 0;
    c->count = 0;
}

SO_API const void *so_chunk_data(const so_chunk *c, int64_t *size)
{
    *size = c->size;
    return c->data;
}

SO_API const int64_t *so_chunk_index(const so_chunk *c, int64_t *count)
{
    *count = c->count;
    return c->index;
}

SO_API int64_t so_chunk_message(so_chunk *c, int32_t channel, int64_t log_time, int64_t publish_time,
                                const char *data, int64_t length)
{
    uint8_t *out;
    if (grow(c, SO_RECORD_HEADER + length, 1)) return SO_FAILED;
    out = put_record(c, channel, log_time, publish_time, length);
    if (length) memcpy(out, data, (size_t)length);
    c->size += SO_RECORD_HEADER + length;
    return c->size;
}

/* Bytes of a syncobs.Signal of a name of name_length bytes and n values: name (1), values (2, packed). */
static int64_t signal_size(int64_t name_length, int64_t n)
{
    return 1 + varint_size((uint64_t)name_length) + name_length + 1 + varint_size(8 * (uint64_t)n) + 8 * n;
}

SO_API int64_t so_block_record(so_chunk *c, int32_t channel, int64_t log_origin, const char *instance,
                               int64_t instance_length, const char *names, const int64_t *name_lengths,
                               int32_t n_signals, double t0, double step, int64_t first_step, int64_t n,
                               const double *values, int64_t row_stride, int64_t col_stride)
{
    const uint64_t packed = 8 * (uint64_t)n;
    const int packed_size = varint_size(packed);
    int64_t length = 1 + varint_size((uint64_t)instance_length) + instance_length + 1 +
                     varint_size((uint64_t)first_step) + 9 + 1 + packed_size + (int64_t)packed;
    int64_t k, offset;
    int32_t j;
    uint8_t *out;
    const double t_first = time_of(t0, step, first_step, 0);
    for (j = 0; j < n_signals; j++) {
        const int64_t signal = signal_size(name_lengths[j], n);
        length += 1 + varint_size((uint64_t)signal) + signal;
    }
    if (grow(c, SO_RECORD_HEADER + length, 1)) return SO_FAILED;
    out = put_record(c, channel, log_origin + ns_of(t_first), ns_of(t_first), length);
    *out++ = 0x0A;
    out = put_varint(out, (uint64_t)instance_length);
    memcpy(out, instance, (size_t)instance_length);
    out += instance_length;
    *out++ = 0x10;
    out = put_varint(out, (uint64_t)first_step);
    *out++ = 0x19;
    out = put_double(out, step);
    *out++ = 0x22;
    out = put_varint(out, packed);
    for (k = 0; k < n; k++) out = put_double(out, time_of(t0, step, first_step, k));
    for (j = 0, offset = 0; j < n_signals; j++) {
        const double *column = values + j * col_stride;
        const int64_t signal = signal_size(name_lengths[j], n);
        *out++ = 0x2A;
        out = put_varint(out, (uint64_t)signal);
        *out++ = 0x0A;
        out = put_varint(out, (uint64_t)name_lengths[j]);
        memcpy(out, names + offset, (size_t)name_lengths[j]);
        out += name_lengths[j];
        offset += name_lengths[j];
        *out++ = 0x12;
        out = put_varint(out, packed);
        for (k = 0; k < n; k++) out = put_double(out, column[k * row_stride]);
    }
    c->size += SO_RECORD_HEADER + length;
    return c->size;
}

/* Whether row k (k > 0: against row k - 1; row 0: against last, or itself) differs in a discrete column. */
static int changed_at(const double *row, int64_t k, int64_t row_stride, int64_t col_stride, const int64_t *discrete,
                      int32_t n_discrete, const double *last, int has_last)
{
    int32_t i;
    for (i = 0; i < n_discrete; i++) {
        const double *value = row + discrete[i] * col_stride;
        const double before = k > 0 ? value[-row_stride] : has_last ? last[i] : *value;
        if (*value != before) return 1;
    }
    return 0;
}

SO_API int64_t so_view_rows(const double *values, int64_t row_stride, int64_t col_stride, int64_t n,
                            int64_t first_step, int64_t stride, const int64_t *discrete, int32_t n_discrete,
                            double *last, int32_t *has_last, int64_t *rows)
{
    int64_t k, count = 0, next = (stride - first_step % stride) % stride;
    int32_t i;
    for (k = 0; k < n; k++) {
        const int changed = n_discrete > 0 && changed_at(values + k * row_stride, k, row_stride, col_stride, discrete,
                                                         n_discrete, last, *has_last);
        if (changed && k > 0 && (count == 0 || rows[count - 1] < k - 1)) rows[count++] = k - 1;
        if (k == next || changed) rows[count++] = k;
        if (k == next) next += stride;
    }
    if (n_discrete > 0 && n > 0) {
        for (i = 0; i < n_discrete; i++) last[i] = values[(n - 1) * row_stride + discrete[i] * col_stride];
        *has_last = 1;
    }
    return count;
}

SO_API int64_t so_sample_size(int32_t n_values)
{
    int64_t size = 0;
    int32_t number;
    for (number = 1; number <= n_values + 1; number++) size += varint_size((uint64_t)number << 3 | 1) + 8;
    return size;
}

SO_API int64_t so_sample_records(so_chunk *c, int32_t channel, int64_t log_origin, double t0, double step,
                                 int64_t first_step, const int64_t *rows, int64_t count, int32_t n_values,
                                 const double *values, int64_t row_stride, int64_t col_stride)
{
    const int64_t size = so_sample_size(n_values);
    int64_t i;
    if (grow(c, count * (SO_RECORD_HEADER + size), count)) return SO_FAILED;
    for (i = 0; i < count; i++) {
        const double t = time_of(t0, step, first_step, rows[i]);
        const double *row = values + rows[i] * row_stride;
        uint8_t *out = put_record(c, channel, log_origin + ns_of(t), ns_of(t), size);
        int32_t j;
        *out++ = 0x09;
        out = put_double(out, t);
        for (j = 0; j < n_values; j++) {
            out = put_varint(out, (uint64_t)(j + 2) << 3 | 1);
            out = put_double(out, row[j * col_stride]);
        }
        c->size += SO_RECORD_HEADER + size;
    }
    return c->size;
}
