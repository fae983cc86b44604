/* The sensor stage of docs/design.md §4 on the hot path of the plant FMU: a seeded normal random
 * generator for the measurement noise and the delay line of the contact signal. */
#include <math.h>
#include <string.h>

#include "sensors.h"
#include "syncobs.h"

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

void so_rng_seed(so_rng *rng, uint64_t seed)
{
    int i;
    for (i = 0; i < 4; i++) rng->s[i] = splitmix64(&seed);
    rng->spare = 0.0;
    rng->has_spare = 0;
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

/* xoshiro256** (Blackman & Vigna) */
static uint64_t next(so_rng *rng)
{
    uint64_t *s = rng->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double so_rng_uniform(so_rng *rng) { return (double)(next(rng) >> 11) * 0x1.0p-53; }

/* Marsaglia's polar method; the second deviate of a pair is kept for the next call. */
double so_rng_normal(so_rng *rng)
{
    double x, y, r2;
    if (rng->has_spare) {
        rng->has_spare = 0;
        return rng->spare;
    }
    do {
        x = 2.0 * so_rng_uniform(rng) - 1.0;
        y = 2.0 * so_rng_uniform(rng) - 1.0;
        r2 = x * x + y * y;
    } while (r2 >= 1.0 || r2 == 0.0);
    r2 = sqrt(-2.0 * log(r2) / r2);
    rng->spare = y * r2;
    rng->has_spare = 1;
    return x * r2;
}

/* The state as doubles (the four words bit for bit, then the spare and its flag): SO_RNG_DOUBLES. */
void so_rng_save(const so_rng *rng, double *out)
{
    memcpy(out, rng->s, sizeof rng->s);
    out[4] = rng->spare;
    out[5] = rng->has_spare;
}

void so_rng_load(so_rng *rng, const double *in)
{
    memcpy(rng->s, in, sizeof rng->s);
    rng->spare = in[4];
    rng->has_spare = in[5] != 0.0;
}

void so_delay_line_push(so_delay_line *line, double *chi, int64_t k)
{
    int32_t i;
    const int32_t len = line->delay + 1;
    if (line->delay == 0) return;
    line->pos = (line->pos + 1) % len;
    for (i = 0; i < line->m; i++) line->history[line->pos * line->m + i] = chi[i];
    for (i = 0; i < line->m; i++)
        chi[i] = k >= line->delay ? line->history[((line->pos + 1) % len) * line->m + i] : 0.0;
}

/* A first-order filter y_k = b0 x_k + b1 x_{k-1} - a1 y_{k-1} along the N rows of each of the r columns of
 * x (row-major), from rest (x_{-1} = y_{-1} = 0), in the transposed direct form (as scipy's lfilter):
 * y_k = b0 x_k + z, z = b1 x_k - a1 y_k. The DAQ's high-pass is (1, -1, -a), its inverse (1, -a, -1),
 * a = exp(-2 pi f_c h). */
SO_API void so_first_order_filter(int64_t N, int32_t r, double b0, double b1, double a1, const double *x,
                                  double *y)
{
    int32_t j;
    int64_t k;
    for (j = 0; j < r; j++) {
        double z = 0.0;
        for (k = 0; k < N; k++) {
            const double xk = x[k * r + j], yk = b0 * xk + z;
            y[k * r + j] = yk;
            z = b1 * xk - a1 * yk;
        }
    }
}

/* Each rising edge of chi (column i of N x m) seen a random 0 ... max_shift samples later, within its contact. */
static void jitter_edges(int64_t N, int32_t m, int8_t *chi, int64_t max_shift, so_rng *rng)
{
    int32_t i;
    int64_t k;
    for (i = 0; i < m; i++)
        for (k = 1; k < N; k++)
            if (chi[k * m + i] == 1 && chi[(k - 1) * m + i] == 0) {
                const int64_t shift = (int64_t)(so_rng_uniform(rng) * (double)(max_shift + 1));
                int64_t end = k, j;
                while (end < N && chi[end * m + i] == 1) end++;
                for (j = k; j < k + shift && j < end; j++) chi[j * m + i] = 0;
                k = end - 1;  /* the next edge comes after this contact */
            }
}

int so_measure(const so_dims *d, int64_t N, const double *sensors, const double *q, const double *u, const double *g,
               const double *F, double *q_out, double *u_out, double *F_out, int8_t *chi_out)
{
    const int32_t n = d->n, r = d->r, m = d->m;
    so_sensor_view s;
    so_rng rng, jitter;
    int64_t k, delay;
    int32_t i;
    so_bind_sensors(&s, (double *)sensors, d);
    delay = (int64_t)*s.chi_delay;
    for (k = 0; k < N; k++)
        for (i = 0; i < m; i++)
            chi_out[k * m + i] = (int8_t)(k >= delay && g[(k - delay) * m + i] <= *s.chi_threshold);
    so_rng_seed(&rng, (uint64_t)(int64_t)*s.seed);
    so_rng_seed(&jitter, (uint64_t)(int64_t)*s.seed ^ 0x6A09E667F3BCC908ULL);
    if (*s.chi_jitter > 0.0) jitter_edges(N, m, chi_out, (int64_t)*s.chi_jitter, &jitter);
    if (*s.highpass_pole > 0.0) {
        so_first_order_filter(N, r, 1.0, -1.0, -*s.highpass_pole, F, F_out);
        if (*s.inverse_pole > 0.0) so_first_order_filter(N, r, 1.0, -*s.inverse_pole, -1.0, F_out, F_out);
    } else {
        for (k = 0; k < N * r; k++) F_out[k] = F[k];
    }
    for (k = 0; k < N; k++) {
        for (i = 0; i < r; i++) {
            F_out[k * r + i] *= *s.gain;
            if (*s.noise_F > 0.0) F_out[k * r + i] += *s.noise_F * so_rng_normal(&rng);
        }
        for (i = 0; i < n; i++)
            q_out[k * n + i] = q[k * n + i] + (*s.noise_q > 0.0 ? *s.noise_q * so_rng_normal(&rng) : 0.0);
        for (i = 0; i < n; i++)
            u_out[k * n + i] = u[k * n + i] + (*s.noise_u > 0.0 ? *s.noise_u * so_rng_normal(&rng) : 0.0);
    }
    return 0;
}
