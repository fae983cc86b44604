/* The run log's messages (docs/design.md §9) as MCAP Message records, built without the GIL.
 *
 * A chunk (so_chunk) gathers Message records (MCAP opcode 0x05: op u8, record length u64, channel u16,
 * sequence u32 (0), log_time u64, publish_time u64, then the message data; little-endian) one after the
 * other, with one (channel, log_time, offset) entry per message for the chunk's MessageIndex records.
 * The writer thread of syncobs/mcaplog/writer.py compresses a chunk's bytes, takes their CRC-32 (so_crc32,
 * below) and writes the records around it.
 *
 * The messages, in the protobuf wire format of the schemas of syncobs/mcaplog/schema.py:
 * - syncobs.Block: instance (1, string), first_step (2, varint), step (3, double), t (4, packed doubles),
 *   then per signal a syncobs.Signal (5): name (1, string), values (2, packed doubles);
 * - a per-sample message: field 1 the time t, field 1 + j the j-th value, every field a double (wire type 1).
 *
 * Sample k of a block is at t_k = t0 + (first_step + k) h; its log time is log_origin + rint(t_k 1e9) ns.
 * The values are a strided array: value (k, j) at values[k * row_stride + j * col_stride].
 *
 * Beside them, the error signals the master logs (so_column_distances): the Euclidean distance of column groups
 * of its block buffer, row by row. */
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

SO_API void so_column_distances(const double *values, int64_t row_stride, int64_t n, int32_t groups,
                                const int64_t *ends, const int64_t *a, const int64_t *b, double *out)
{
    int64_t k, i;
    int32_t g;
    for (g = 0; g < groups; g++) {
        const int64_t first = g ? ends[g - 1] : 0;
        double *norms = out + g * n;
        for (k = 0; k < n; k++) {
            const double *row = values + k * row_stride;
            double acc = 0.0;
            for (i = first; i < ends[g]; i++) {
                const double d = row[a[i]] - row[b[i]];
                acc += d * d;
            }
            norms[k] = sqrt(acc);
        }
    }
}

/* ---- CRC-32 (ISO-HDLC, zlib's crc32) of a chunk ------------------------------------------------------------
 * On x86-64 with PCLMULQDQ and SSE4.1: folding by carry-less multiplication, four 128-bit lanes over 64 bytes at a
 * time, then Barrett reduction (Gopal et al., "Fast CRC computation for generic polynomials using PCLMULQDQ",
 * Intel 2009; the bit-reflected constants of its appendix); the bytes it leaves (fewer than 16), and every byte
 * elsewhere, with the byte-wise table. The state is the inverted CRC throughout. */
/* crc_table[i]: the CRC of byte i, c = c & 1 ? 0xEDB88320 ^ (c >> 1) : c >> 1 eight times from c = i. */
static const uint32_t crc_table[256] = {
    0x00000000u, 0x77073096u, 0xee0e612cu, 0x990951bau, 0x076dc419u, 0x706af48fu, 0xe963a535u, 0x9e6495a3u,
    0x0edb8832u, 0x79dcb8a4u, 0xe0d5e91eu, 0x97d2d988u, 0x09b64c2bu, 0x7eb17cbdu, 0xe7b82d07u, 0x90bf1d91u,
    0x1db71064u, 0x6ab020f2u, 0xf3b97148u, 0x84be41deu, 0x1adad47du, 0x6ddde4ebu, 0xf4d4b551u, 0x83d385c7u,
    0x136c9856u, 0x646ba8c0u, 0xfd62f97au, 0x8a65c9ecu, 0x14015c4fu, 0x63066cd9u, 0xfa0f3d63u, 0x8d080df5u,
    0x3b6e20c8u, 0x4c69105eu, 0xd56041e4u, 0xa2677172u, 0x3c03e4d1u, 0x4b04d447u, 0xd20d85fdu, 0xa50ab56bu,
    0x35b5a8fau, 0x42b2986cu, 0xdbbbc9d6u, 0xacbcf940u, 0x32d86ce3u, 0x45df5c75u, 0xdcd60dcfu, 0xabd13d59u,
    0x26d930acu, 0x51de003au, 0xc8d75180u, 0xbfd06116u, 0x21b4f4b5u, 0x56b3c423u, 0xcfba9599u, 0xb8bda50fu,
    0x2802b89eu, 0x5f058808u, 0xc60cd9b2u, 0xb10be924u, 0x2f6f7c87u, 0x58684c11u, 0xc1611dabu, 0xb6662d3du,
    0x76dc4190u, 0x01db7106u, 0x98d220bcu, 0xefd5102au, 0x71b18589u, 0x06b6b51fu, 0x9fbfe4a5u, 0xe8b8d433u,
    0x7807c9a2u, 0x0f00f934u, 0x9609a88eu, 0xe10e9818u, 0x7f6a0dbbu, 0x086d3d2du, 0x91646c97u, 0xe6635c01u,
    0x6b6b51f4u, 0x1c6c6162u, 0x856530d8u, 0xf262004eu, 0x6c0695edu, 0x1b01a57bu, 0x8208f4c1u, 0xf50fc457u,
    0x65b0d9c6u, 0x12b7e950u, 0x8bbeb8eau, 0xfcb9887cu, 0x62dd1ddfu, 0x15da2d49u, 0x8cd37cf3u, 0xfbd44c65u,
    0x4db26158u, 0x3ab551ceu, 0xa3bc0074u, 0xd4bb30e2u, 0x4adfa541u, 0x3dd895d7u, 0xa4d1c46du, 0xd3d6f4fbu,
    0x4369e96au, 0x346ed9fcu, 0xad678846u, 0xda60b8d0u, 0x44042d73u, 0x33031de5u, 0xaa0a4c5fu, 0xdd0d7cc9u,
    0x5005713cu, 0x270241aau, 0xbe0b1010u, 0xc90c2086u, 0x5768b525u, 0x206f85b3u, 0xb966d409u, 0xce61e49fu,
    0x5edef90eu, 0x29d9c998u, 0xb0d09822u, 0xc7d7a8b4u, 0x59b33d17u, 0x2eb40d81u, 0xb7bd5c3bu, 0xc0ba6cadu,
    0xedb88320u, 0x9abfb3b6u, 0x03b6e20cu, 0x74b1d29au, 0xead54739u, 0x9dd277afu, 0x04db2615u, 0x73dc1683u,
    0xe3630b12u, 0x94643b84u, 0x0d6d6a3eu, 0x7a6a5aa8u, 0xe40ecf0bu, 0x9309ff9du, 0x0a00ae27u, 0x7d079eb1u,
    0xf00f9344u, 0x8708a3d2u, 0x1e01f268u, 0x6906c2feu, 0xf762575du, 0x806567cbu, 0x196c3671u, 0x6e6b06e7u,
    0xfed41b76u, 0x89d32be0u, 0x10da7a5au, 0x67dd4accu, 0xf9b9df6fu, 0x8ebeeff9u, 0x17b7be43u, 0x60b08ed5u,
    0xd6d6a3e8u, 0xa1d1937eu, 0x38d8c2c4u, 0x4fdff252u, 0xd1bb67f1u, 0xa6bc5767u, 0x3fb506ddu, 0x48b2364bu,
    0xd80d2bdau, 0xaf0a1b4cu, 0x36034af6u, 0x41047a60u, 0xdf60efc3u, 0xa867df55u, 0x316e8eefu, 0x4669be79u,
    0xcb61b38cu, 0xbc66831au, 0x256fd2a0u, 0x5268e236u, 0xcc0c7795u, 0xbb0b4703u, 0x220216b9u, 0x5505262fu,
    0xc5ba3bbeu, 0xb2bd0b28u, 0x2bb45a92u, 0x5cb36a04u, 0xc2d7ffa7u, 0xb5d0cf31u, 0x2cd99e8bu, 0x5bdeae1du,
    0x9b64c2b0u, 0xec63f226u, 0x756aa39cu, 0x026d930au, 0x9c0906a9u, 0xeb0e363fu, 0x72076785u, 0x05005713u,
    0x95bf4a82u, 0xe2b87a14u, 0x7bb12baeu, 0x0cb61b38u, 0x92d28e9bu, 0xe5d5be0du, 0x7cdcefb7u, 0x0bdbdf21u,
    0x86d3d2d4u, 0xf1d4e242u, 0x68ddb3f8u, 0x1fda836eu, 0x81be16cdu, 0xf6b9265bu, 0x6fb077e1u, 0x18b74777u,
    0x88085ae6u, 0xff0f6a70u, 0x66063bcau, 0x11010b5cu, 0x8f659effu, 0xf862ae69u, 0x616bffd3u, 0x166ccf45u,
    0xa00ae278u, 0xd70dd2eeu, 0x4e048354u, 0x3903b3c2u, 0xa7672661u, 0xd06016f7u, 0x4969474du, 0x3e6e77dbu,
    0xaed16a4au, 0xd9d65adcu, 0x40df0b66u, 0x37d83bf0u, 0xa9bcae53u, 0xdebb9ec5u, 0x47b2cf7fu, 0x30b5ffe9u,
    0xbdbdf21cu, 0xcabac28au, 0x53b39330u, 0x24b4a3a6u, 0xbad03605u, 0xcdd70693u, 0x54de5729u, 0x23d967bfu,
    0xb3667a2eu, 0xc4614ab8u, 0x5d681b02u, 0x2a6f2b94u, 0xb40bbe37u, 0xc30c8ea1u, 0x5a05df1bu, 0x2d02ef8du
};

static uint32_t crc_bytes(uint32_t state, const uint8_t *p, int64_t n)
{
    while (n-- > 0) state = crc_table[(state ^ *p++) & 0xFF] ^ (state >> 8);
    return state;
}

#if defined(__x86_64__) && (defined(__clang__) || defined(__GNUC__))
#include <cpuid.h>
#include <immintrin.h>

static int clmul_usable(void)
{
    unsigned int a, b, c, d;
    return __get_cpuid(1, &a, &b, &c, &d) && (c & bit_PCLMUL) && (c & bit_SSE4_1);
}

/* The state over n bytes, n >= 64 and a multiple of 16. */
__attribute__((target("pclmul,sse4.1"))) static uint32_t crc_clmul(uint32_t state, const uint8_t *p, int64_t n)
{
    const __m128i k1k2 = _mm_set_epi64x(0x01c6e41596, 0x0154442bd4);
    const __m128i k3k4 = _mm_set_epi64x(0x00ccaa009e, 0x01751997d0);
    const __m128i k5k0 = _mm_set_epi64x(0, 0x0163cd6124);
    const __m128i poly = _mm_set_epi64x(0x01f7011641, 0x01db710641);
    const __m128i low32 = _mm_setr_epi32(~0, 0, ~0, 0);
    __m128i x1 = _mm_loadu_si128((const __m128i *)(const void *)p), x2, x3, x4, x5, x6, x7, x8;
    x2 = _mm_loadu_si128((const __m128i *)(const void *)(p + 16));
    x3 = _mm_loadu_si128((const __m128i *)(const void *)(p + 32));
    x4 = _mm_loadu_si128((const __m128i *)(const void *)(p + 48));
    x1 = _mm_xor_si128(x1, _mm_cvtsi32_si128((int)state));
    p += 64;
    n -= 64;
    while (n >= 64) {
        x5 = _mm_clmulepi64_si128(x1, k1k2, 0x00);
        x6 = _mm_clmulepi64_si128(x2, k1k2, 0x00);
        x7 = _mm_clmulepi64_si128(x3, k1k2, 0x00);
        x8 = _mm_clmulepi64_si128(x4, k1k2, 0x00);
        x1 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x1, k1k2, 0x11), x5),
                           _mm_loadu_si128((const __m128i *)(const void *)p));
        x2 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x2, k1k2, 0x11), x6),
                           _mm_loadu_si128((const __m128i *)(const void *)(p + 16)));
        x3 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x3, k1k2, 0x11), x7),
                           _mm_loadu_si128((const __m128i *)(const void *)(p + 32)));
        x4 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x4, k1k2, 0x11), x8),
                           _mm_loadu_si128((const __m128i *)(const void *)(p + 48)));
        p += 64;
        n -= 64;
    }
    x5 = _mm_clmulepi64_si128(x1, k3k4, 0x00);
    x1 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x1, k3k4, 0x11), x2), x5);
    x5 = _mm_clmulepi64_si128(x1, k3k4, 0x00);
    x1 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x1, k3k4, 0x11), x3), x5);
    x5 = _mm_clmulepi64_si128(x1, k3k4, 0x00);
    x1 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x1, k3k4, 0x11), x4), x5);
    while (n >= 16) {
        x5 = _mm_clmulepi64_si128(x1, k3k4, 0x00);
        x1 = _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x1, k3k4, 0x11),
                                         _mm_loadu_si128((const __m128i *)(const void *)p)), x5);
        p += 16;
        n -= 16;
    }
    x2 = _mm_clmulepi64_si128(x1, k3k4, 0x10);
    x1 = _mm_xor_si128(_mm_srli_si128(x1, 8), x2);
    x2 = _mm_srli_si128(x1, 4);
    x1 = _mm_xor_si128(_mm_clmulepi64_si128(_mm_and_si128(x1, low32), k5k0, 0x00), x2);
    x2 = _mm_clmulepi64_si128(_mm_and_si128(x1, low32), poly, 0x10);
    x2 = _mm_clmulepi64_si128(_mm_and_si128(x2, low32), poly, 0x00);
    return (uint32_t)_mm_extract_epi32(_mm_xor_si128(x1, x2), 1);
}
#else
static int clmul_usable(void) { return 0; }
static uint32_t crc_clmul(uint32_t state, const uint8_t *p, int64_t n) { return crc_bytes(state, p, n); }
#endif

SO_API int64_t so_crc32(const void *data, int64_t length, int64_t crc)
{
    const uint8_t *p = data;
    uint32_t state = ~(uint32_t)crc;
    if (length >= 64 && clmul_usable()) {
        const int64_t folded = length & ~(int64_t)15;
        state = crc_clmul(state, p, folded);
        p += folded;
        length -= folded;
    }
    return (int64_t)~crc_bytes(state, p, length);
}
