/* The error measures of docs/design.md §6 over whole records: Euclidean and energy norms of the
 * error, and the one pass behind the peaking-free measure. Each pass is an always-inline function of the
 * dimensions, called with n = 2 (and m = 1: the paper's systems) as constants so that their loops of known
 * length unroll, and with the caller's dimensions otherwise: the same operations in the same order. */
#include <math.h>
#include <stdlib.h>

#include "core.h"

#if defined(__GNUC__)
#define SO_INLINE static inline __attribute__((always_inline))
#else
#define SO_INLINE static inline
#endif

SO_INLINE void row_norms_of(int64_t N, int32_t n, const double *a, const double *b, double *out)
{
    int64_t k;
    int32_t i;
    for (k = 0; k < N; k++) {
        double acc = 0.0;
        for (i = 0; i < n; i++) {
            const double d = a[k * n + i] - b[k * n + i];
            acc += d * d;
        }
        out[k] = sqrt(acc);
    }
}

void so_row_norms(int64_t N, int32_t n, const double *a, const double *b, double *out)
{
    if (n == 2) row_norms_of(N, 2, a, b, out);
    else row_norms_of(N, n, a, b, out);
}

SO_INLINE double quadratic(int32_t n, const double *A, const double *x)
{
    double acc = 0.0;
    int32_t i, j;
    for (i = 0; i < n; i++) {
        double row = 0.0;
        for (j = 0; j < n; j++) row += A[i * n + j] * x[j];
        acc += x[i] * row;
    }
    return acc;
}

SO_INLINE void energy_norms_of(int64_t N, int32_t n, const double *M, const double *K, const double *dq,
                               const double *du, double *out)
{
    int64_t k;
    for (k = 0; k < N; k++) out[k] = sqrt(fmax(quadratic(n, M, du + k * n) + quadratic(n, K, dq + k * n), 0.0));
}

void so_energy_norms(int64_t N, int32_t n, const double *M, const double *K, const double *dq, const double *du,
                     double *out)
{
    if (n == 2) energy_norms_of(N, 2, M, K, dq, du, out);
    else energy_norms_of(N, n, M, K, dq, du, out);
}

/* so_error_terms for the dimension n, with scratch of 4 n doubles. */
SO_INLINE void error_terms_of(int64_t N, int32_t n, const double *M, const double *K, const double *q_hat,
                              const double *u_hat, const double *u_hat_reset, const double *q, const double *u,
                              const double *u_reset, double *d_out, double *sums, double *dq)
{
    double *d1 = dq + n, *d2 = d1 + n, *d3 = d2 + n;
    double s_q = 0.0, s_u = 0.0, s_e = 0.0, s_d = 0.0;
    int64_t k;
    int32_t i;
    for (k = 0; k < N; k++) {
        const int64_t o = k * n;
        double nq = 0.0, nu = 0.0, eq, e1, e2, e3, dk;
        for (i = 0; i < n; i++) {
            dq[i] = q_hat[o + i] - q[o + i];
            d1[i] = u_hat[o + i] - u[o + i];
            d2[i] = u_hat[o + i] - u_reset[o + i];
            d3[i] = u_hat_reset[o + i] - u[o + i];
            nq += dq[i] * dq[i];
            nu += d1[i] * d1[i];
        }
        eq = quadratic(n, K, dq);
        e1 = quadratic(n, M, d1);
        e2 = quadratic(n, M, d2);
        e3 = quadratic(n, M, d3);
        dk = sqrt(fmax(eq + fmin(e1, fmin(e2, e3)), 0.0));
        d_out[k] = dk;
        s_q += sqrt(nq);
        s_u += sqrt(nu);
        s_e += sqrt(fmax(eq + e1, 0.0));
        s_d += dk;
    }
    sums[0] = s_q;
    sums[1] = s_u;
    sums[2] = s_e;
    sums[3] = s_d;
}

/* d_k = min(||x^ - x||_E, ||x^ - J(x)||_E, ||J(x^) - x||_E) into d_out; the minimum of the three is
 * sqrt(dq^T K dq + min du^T M du), the square root being monotone. sums = sums of ||dq||_2, ||du||_2,
 * ||dx||_E and d (NaN when out of memory). */
void so_error_terms(int64_t N, int32_t n, const double *M, const double *K, const double *q_hat,
                    const double *u_hat, const double *u_hat_reset, const double *q, const double *u,
                    const double *u_reset, double *d_out, double *sums)
{
    double scratch[4 * 2], *dq;
    if (n == 2) {
        error_terms_of(N, 2, M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset, d_out, sums, scratch);
        return;
    }
    dq = malloc(sizeof(double) * 4 * (size_t)n);
    if (dq == NULL) {
        sums[0] = sums[1] = sums[2] = sums[3] = NAN;
        return;
    }
    error_terms_of(N, n, M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset, d_out, sums, dq);
    free(dq);
}

/* so_reset_map for the dimensions n, m, with scratch gam (m*m + 3m + 1 doubles) and near (m + 1). */
SO_INLINE int reset_map_of(int64_t N, int32_t n, int32_t m, const double *W, const double *w, const double *eps,
                           const double *MinvW, const double *G, double window, const double *q, const double *u,
                           double *u_out, double *gam, int32_t *near)
{
    double *A = gam + m, *b = A + m * m;
    int64_t k;
    int status = 0;
    for (k = 0; k < N && status == 0; k++) {
        const double *qk = q + k * n, *uk = u + k * n;
        double *out = u_out + k * n;
        int32_t i, j, l, na = 0;
        for (l = 0; l < n; l++) out[l] = uk[l];
        for (i = 0; i < m; i++) {
            double g = w[i], v = 0.0;
            for (l = 0; l < n; l++) {
                g += W[l * m + i] * qk[l];
                v += W[l * m + i] * uk[l];
            }
            gam[i] = v;
            if (v < 0.0 && g <= window * fabs(v)) near[na++] = i;
        }
        if (na == 0) continue;
        for (i = 0; i < na; i++) {
            b[i] = -(1.0 + eps[near[i]]) * gam[near[i]];
            for (j = 0; j < na; j++) A[i * na + j] = G[near[i] * m + near[j]];
        }
        if (so_lu_solve(na, A, b, 1) != 0) status = SO_FAILED;
        for (i = 0; i < na && status == 0; i++)
            for (l = 0; l < n; l++) out[l] += MinvW[l * m + near[i]] * b[i];
    }
    return status;
}

SO_API int so_reset_map(int64_t N, int32_t n, int32_t m, const double *W, const double *w, const double *eps,
                        const double *MinvW, const double *G, double window, const double *q, const double *u,
                        double *u_out)
{
    double *gam = malloc(sizeof(double) * (size_t)(m * m + 3 * m + 1));
    int32_t *near = malloc(sizeof(int32_t) * (size_t)(m + 1));
    int status;
    if (gam == NULL || near == NULL) {
        free(gam);
        free(near);
        return SO_FAILED;
    }
    if (n == 2 && m == 1)
        status = reset_map_of(N, 2, 1, W, w, eps, MinvW, G, window, q, u, u_out, gam, near);
    else
        status = reset_map_of(N, n, m, W, w, eps, MinvW, G, window, q, u, u_out, gam, near);
    free(gam);
    free(near);
    return status;
}
