/* The error measures of docs/design.md §6 over whole records: Euclidean and energy norms of the
 * error, the velocity reset map, and the one pass behind the peaking-free measure. Each pass is an
 * always-inline function of the dimensions, called with n = 2 (and m = 1: the paper's systems) as constants
 * so that its loops of known length unroll, and with the caller's dimensions otherwise: the same operations in
 * the same order. */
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
            const double d = b == NULL ? a[k * n + i] : a[k * n + i] - b[k * n + i];
            acc += d * d;
        }
        out[k] = sqrt(acc);
    }
}

void so_row_norms(int64_t N, int32_t n, const double *a, const double *b, double *out)
{
    if (b == NULL) {
        if (n == 2) row_norms_of(N, 2, a, NULL, out);
        else row_norms_of(N, n, a, NULL, out);
    } else if (n == 2) {
        row_norms_of(N, 2, a, b, out);
    } else {
        row_norms_of(N, n, a, b, out);
    }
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

/* The row norm of so_row_norms without b and the energy norm of so_energy_norms, one sample. */
SO_INLINE double norm_row(int32_t n, const double *a)
{
    double acc = 0.0;
    int32_t i;
    for (i = 0; i < n; i++) acc += a[i] * a[i];
    return sqrt(acc);
}

SO_INLINE void reference_scales_of(int64_t N, int32_t n, const double *M, const double *K, const double *q,
                                   const double *u, double *out)
{
    double best_q = norm_row(n, q), best_u = norm_row(n, u);
    double best_e = sqrt(fmax(quadratic(n, M, u) + quadratic(n, K, q), 0.0));
    int64_t k;
    for (k = 1; k < N; k++) {
        const double *qk = q + k * n, *uk = u + k * n;
        const double nq = norm_row(n, qk), nu = norm_row(n, uk);
        const double ne = sqrt(fmax(quadratic(n, M, uk) + quadratic(n, K, qk), 0.0));
        if (nq > best_q) best_q = nq;
        if (nu > best_u) best_u = nu;
        if (ne > best_e) best_e = ne;
    }
    out[0] = best_q;
    out[1] = best_u;
    out[2] = best_e;
}

/* The maxima over N >= 1 samples of ||q_k||_2, ||u_k||_2 and sqrt(u_k^T M u_k + q_k^T K q_k) into out[3]; of finite q, u
 * none is NaN (a sum of squares is not; fmax(NaN, 0) is 0), none is -0, so the maxima are those of numpy's max, bit for
 * bit. */
void so_reference_scales(int64_t N, int32_t n, const double *M, const double *K, const double *q, const double *u,
                         double *out)
{
    if (n == 2) reference_scales_of(N, 2, M, K, q, u, out);
    else reference_scales_of(N, n, M, K, q, u, out);
}

/* The running sums of so_error_terms: ||dq||_2, ||du||_2, ||dx||_E and d. */
typedef struct {
    double q, u, e, d;
} error_sums;

/* The terms of one sample (n values of each record from its row): d_k returned, the sums advanced; scratch of
 * 4 n doubles. The minimum of the three energy-norm errors is sqrt(dq^T K dq + min du^T M du), the square root
 * being monotone; where the least du^T M du equals that of du = u^ - u, d_k is ||x^ - x||_E itself, one square
 * root fewer: a quadratic is never -0 (its sums start at +0, and +0 + -0 is +0), so equal values are equal bits. */
SO_INLINE double error_row(int32_t n, const double *M, const double *K, const double *q_hat, const double *u_hat,
                           const double *u_hat_reset, const double *q, const double *u, const double *u_reset,
                           error_sums *s, double *dq)
{
    double *d1 = dq + n, *d2 = d1 + n, *d3 = d2 + n;
    double nq = 0.0, nu = 0.0, eq, e1, e2, e3, least, ek, dk;
    int32_t i;
    for (i = 0; i < n; i++) {
        dq[i] = q_hat[i] - q[i];
        d1[i] = u_hat[i] - u[i];
        d2[i] = u_hat[i] - u_reset[i];
        d3[i] = u_hat_reset[i] - u[i];
        nq += dq[i] * dq[i];
        nu += d1[i] * d1[i];
    }
    eq = quadratic(n, K, dq);
    e1 = quadratic(n, M, d1);
    e2 = quadratic(n, M, d2);
    e3 = quadratic(n, M, d3);
    least = fmin(e1, fmin(e2, e3));
    ek = sqrt(fmax(eq + e1, 0.0));
    dk = least == e1 ? ek : sqrt(fmax(eq + least, 0.0));
    s->q += sqrt(nq);
    s->u += sqrt(nu);
    s->e += ek;
    s->d += dk;
    return dk;
}

SO_INLINE void store_sums(const error_sums *s, double *sums)
{
    sums[0] = s->q;
    sums[1] = s->u;
    sums[2] = s->e;
    sums[3] = s->d;
}

SO_INLINE void error_terms_of(int64_t N, int32_t n, const double *M, const double *K, const double *q_hat,
                              const double *u_hat, const double *u_hat_reset, const double *q, const double *u,
                              const double *u_reset, double *d_out, double *sums, double *scratch)
{
    error_sums s = {0.0, 0.0, 0.0, 0.0};
    int64_t k;
    for (k = 0; k < N; k++) {
        const int64_t o = k * n;
        const double dk = error_row(n, M, K, q_hat + o, u_hat + o, u_hat_reset + o, q + o, u + o, u_reset + o, &s,
                                    scratch);
        if (d_out != NULL) d_out[k] = dk;
    }
    store_sums(&s, sums);
}

/* d_k = min(||x^ - x||_E, ||x^ - J(x)||_E, ||J(x^) - x||_E) into d_out (unless NULL); sums = sums of ||dq||_2,
 * ||du||_2, ||dx||_E and d (NaN when out of memory). */
void so_error_terms(int64_t N, int32_t n, const double *M, const double *K, const double *q_hat,
                    const double *u_hat, const double *u_hat_reset, const double *q, const double *u,
                    const double *u_reset, double *d_out, double *sums)
{
    double scratch2[4 * 2], *scratch;
    if (n == 2) {
        error_terms_of(N, 2, M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset, d_out, sums, scratch2);
        return;
    }
    scratch = malloc(sizeof(double) * 4 * (size_t)n);
    if (scratch == NULL) {
        sums[0] = sums[1] = sums[2] = sums[3] = NAN;
        return;
    }
    error_terms_of(N, n, M, K, q_hat, u_hat, u_hat_reset, q, u, u_reset, d_out, sums, scratch);
    free(scratch);
}

/* The model's side of the reset map: W (n x m), w, eps (m), M^-1 W (n x m), G = W^T M^-1 W (m x m). */
typedef struct {
    const double *W, *w, *eps, *MinvW, *G;
    double window;
} reset_model;

/* u+ of one sample into out (n); scratch gam of m*m + 3m + 1 doubles, near of m + 1. Returns 0 or SO_FAILED
 * (a singular G_AA). */
SO_INLINE int reset_row(int32_t n, int32_t m, const reset_model *r, const double *qk, const double *uk, double *out,
                        double *gam, int32_t *near)
{
    double *A = gam + m, *b = A + m * m;
    int32_t i, j, l, na = 0;
    for (l = 0; l < n; l++) out[l] = uk[l];
    for (i = 0; i < m; i++) {
        double g = r->w[i], v = 0.0;
        for (l = 0; l < n; l++) {
            g += r->W[l * m + i] * qk[l];
            v += r->W[l * m + i] * uk[l];
        }
        gam[i] = v;
        if (v < 0.0 && g <= r->window * fabs(v)) near[na++] = i;
    }
    if (na == 0) return 0;
    for (i = 0; i < na; i++) {
        b[i] = -(1.0 + r->eps[near[i]]) * gam[near[i]];
        for (j = 0; j < na; j++) A[i * na + j] = r->G[near[i] * m + near[j]];
    }
    if (so_lu_solve(na, A, b, 1) != 0) return SO_FAILED;
    for (i = 0; i < na; i++)
        for (l = 0; l < n; l++) out[l] += r->MinvW[l * m + near[i]] * b[i];
    return 0;
}

SO_INLINE int reset_map_of(int64_t N, int32_t n, int32_t m, const reset_model *r, const double *q, const double *u,
                           double *u_out, double *gam, int32_t *near)
{
    int64_t k;
    for (k = 0; k < N; k++)
        if (reset_row(n, m, r, q + k * n, u + k * n, u_out + k * n, gam, near) != 0) return SO_FAILED;
    return 0;
}

SO_API int so_reset_map(int64_t N, int32_t n, int32_t m, const double *W, const double *w, const double *eps,
                        const double *MinvW, const double *G, double window, const double *q, const double *u,
                        double *u_out)
{
    const reset_model r = {W, w, eps, MinvW, G, window};
    double *gam = malloc(sizeof(double) * (size_t)(m * m + 3 * m + 1));
    int32_t *near = malloc(sizeof(int32_t) * (size_t)(m + 1));
    int status;
    if (gam == NULL || near == NULL) {
        free(gam);
        free(near);
        return SO_FAILED;
    }
    if (n == 2 && m == 1) status = reset_map_of(N, 2, 1, &r, q, u, u_out, gam, near);
    else status = reset_map_of(N, n, m, &r, q, u, u_out, gam, near);
    free(gam);
    free(near);
    return status;
}

/* so_summary_terms for the dimensions n, m; scratch of 6 n + m*m + 3m + 1 doubles, near of m + 1. */
SO_INLINE int summary_terms_of(int64_t N, int32_t n, int32_t m, const double *M, const double *K,
                               const reset_model *r, const double *q_hat, const double *u_hat, const double *q,
                               const double *u, double *sums, double *scratch, int32_t *near)
{
    error_sums s = {0.0, 0.0, 0.0, 0.0};
    double *u_reset = scratch, *u_hat_reset = u_reset + n, *terms = u_hat_reset + n, *gam = terms + 4 * n;
    int64_t k;
    for (k = 0; k < N; k++) {
        const int64_t o = k * n;
        if (reset_row(n, m, r, q + o, u + o, u_reset, gam, near) != 0
            || reset_row(n, m, r, q_hat + o, u_hat + o, u_hat_reset, gam, near) != 0)
            return SO_FAILED;
        (void)error_row(n, M, K, q_hat + o, u_hat + o, u_hat_reset, q + o, u + o, u_reset, &s, terms);
    }
    store_sums(&s, sums);
    return 0;
}

SO_API int so_summary_terms(int64_t N, int32_t n, int32_t m, const double *M, const double *K, const double *W,
                            const double *w, const double *eps, const double *MinvW, const double *G, double window,
                            const double *q_hat, const double *u_hat, const double *q, const double *u,
                            double *sums)
{
    const reset_model r = {W, w, eps, MinvW, G, window};
    double scratch21[6 * 2 + 1 + 3 + 1], *scratch;
    int32_t near21[2], *near;
    int status;
    if (n == 2 && m == 1) return summary_terms_of(N, 2, 1, M, K, &r, q_hat, u_hat, q, u, sums, scratch21, near21);
    scratch = malloc(sizeof(double) * (size_t)(6 * n + m * m + 3 * m + 1));
    near = malloc(sizeof(int32_t) * (size_t)(m + 1));
    if (scratch == NULL || near == NULL) status = SO_FAILED;
    else status = summary_terms_of(N, n, m, M, K, &r, q_hat, u_hat, q, u, sums, scratch, near);
    free(scratch);
    free(near);
    return status;
}
