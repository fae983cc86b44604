/* The error measures of DESIGN §6 over whole records: Euclidean and energy norms of the
 * error, and the one pass behind the peaking-free measure. */
#include <math.h>
#include <stdlib.h>

#include "syncobs.h"

void so_row_norms(int64_t N, int32_t n, const double *a, const double *b, double *out)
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

static double quadratic(int32_t n, const double *A, const double *x)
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

void so_energy_norms(int64_t N, int32_t n, const double *M, const double *K, const double *dq, const double *du,
                     double *out)
{
    int64_t k;
    for (k = 0; k < N; k++) out[k] = sqrt(fmax(quadratic(n, M, du + k * n) + quadratic(n, K, dq + k * n), 0.0));
}

/* d_k = min(||x^ - x||_E, ||x^ - J(x)||_E, ||J(x^) - x||_E) into d_out; the minimum of the three is
 * sqrt(dq^T K dq + min du^T M du), the square root being monotone. sums = sums of ||dq||_2, ||du||_2,
 * ||dx||_E and d (NaN when out of memory). */
void so_error_terms(int64_t N, int32_t n, const double *M, const double *K, const double *q_hat,
                    const double *u_hat, const double *u_hat_reset, const double *q, const double *u,
                    const double *u_reset, double *d_out, double *sums)
{
    double *dq = malloc(sizeof(double) * 4 * (size_t)n), *d1 = dq + n, *d2 = d1 + n, *d3 = d2 + n;
    double s_q = 0.0, s_u = 0.0, s_e = 0.0, s_d = 0.0;
    int64_t k;
    int32_t i;
    if (dq == NULL) {
        sums[0] = sums[1] = sums[2] = sums[3] = NAN;
        return;
    }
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
    free(dq);
}
