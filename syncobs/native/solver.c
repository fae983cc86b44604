/* The per-step contact problem (docs/design.md §2): a box-constrained LCP solved by projected
 * Gauss-Seidel with r-factors r = alpha / diag(G).
 *
 * Find P with lo <= P <= hi and, for y = y0 + G P:
 *   P_a = lo_a => y_a >= 0,  P_a = hi_a => y_a <= 0,  otherwise y_a = 0.
 * Normal contacts (Newton) have lo = 0, hi = inf and y0 the free xi; friction contacts
 * -+h mu lambda_N and y0 the free gamma_T. */
#include <math.h>
#include <stdlib.h>

#include "core.h"

/* Sweeps P_a <- proj[lo_a, hi_a](P_a - alpha y_a / G_aa) over the nact active unknowns idx (rows and
 * columns of G, row length ldg), from P as given, until ||dP|| <= tol ||P|| over a sweep. With
 * alpha = 1 and an active block of G that is diagonal the first sweep from P = 0 is exact: it is taken
 * in closed form (P is then overwritten). Returns the sweeps done, max_iter + 1 when not converged. */
int32_t so_pgs(const double *G, int32_t ldg, const int32_t *idx, int32_t nact, const double *y0,
               const double *lo, const double *hi, double *P, double tol, double alpha, int32_t max_iter)
{
    int32_t a, b, it, coupled = 0;
    for (a = 0; a < nact && !coupled; a++)
        for (b = 0; b < nact; b++)
            if (b != a && G[idx[a] * ldg + idx[b]] != 0.0) { coupled = 1; break; }
    if (!coupled && alpha == 1.0) return so_pgs_uncoupled(G, ldg, idx, nact, y0, lo, hi, P);
    for (it = 0; it < max_iter; it++) {
        double d2 = 0.0, p2 = 0.0;
        for (a = 0; a < nact; a++) {
            const double *row = G + (int64_t)idx[a] * ldg;
            double y = y0[a], next, delta;
            for (b = 0; b < nact; b++) y += row[idx[b]] * P[b];
            next = P[a] - alpha * y / row[idx[a]];
            if (next < lo[a]) next = lo[a];
            else if (next > hi[a]) next = hi[a];
            delta = next - P[a];
            d2 += delta * delta;
            p2 += next * next;
            P[a] = next;
        }
        if (d2 <= tol * tol * p2) return it + 1;
    }
    return max_iter + 1;
}

int32_t so_solve_box_lcp(int32_t c, const double *G, const double *y0, const double *lo, const double *hi,
                         double *P, double tol, double alpha, int32_t max_iter)
{
    int32_t a, sweeps;
    int32_t *idx = malloc(sizeof(int32_t) * (size_t)(c > 0 ? c : 1));
    if (idx == NULL) return -1;
    for (a = 0; a < c; a++) idx[a] = a;
    sweeps = so_pgs(G, c, idx, c, y0, lo, hi, P, tol, alpha, max_iter);
    free(idx);
    return sweeps;
}
