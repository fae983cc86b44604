/* The contact laws of DESIGN §2–§4, one function each: the kinematics of a contact, Newton's
 * impact law and Coulomb friction as rows of the step's contact problem, the compliant stop,
 * and the observer's position jump. */
#include <math.h>

#include "core.h"

/* Generalized Newton law on a closed contact: 0 <= P _|_ xi >= 0 with xi = gamma(u_{k+1}) + eps gamma(u_k),
 * the free xi = gamma(u_free) + eps gamma(u_k). */
void so_newton_impact_row(const so_constants *k, int32_t i, double gam_k, double gam_free, double *y0, double *lo,
                          double *hi)
{
    *y0 = gam_free + k->v.eps[i] * gam_k;
    *lo = 0.0;
    *hi = INFINITY;
}

/* Coulomb friction with the known normal force: -P_T in h mu lambda_N Sign(gamma_T(u_{k+1})),
 * a box [-h mu lambda_N, h mu lambda_N] on the free gamma_T. */
int so_coulomb_row(const so_constants *k, int32_t j, double gam_free, double *y0, double *lo, double *hi)
{
    const double b = k->v.bound[j];
    if (!(b > 0.0)) return 0;
    *y0 = gam_free;
    *lo = -b;
    *hi = b;
    return 1;
}

/* Unilateral Kelvin-Voigt stop: lambda = max(0, -k_c g - d_c gamma) while g(q_M) < 0 (it pushes, never
 * pulls), its impulse h lambda into u_free. */
void so_compliant_stop(const so_constants *k, const so_dims *d, int32_t c, int32_t i, const double *q_mid,
                       double gam_k, double *u_free)
{
    const double g = so_gap(k, d, c, i, q_mid);
    double lam;
    int32_t l;
    if (!(g < 0.0)) return;
    lam = fmax(0.0, -k->v.k_c[i] * g - k->v.d_c[i] * gam_k);
    for (l = 0; l < d->n; l++) u_free[l] += k->h * lam * k->v.MinvH[l * c + i];
}

int so_project_contacts(const so_integrator *integ, const so_constants *k, double *q, const double *g, int32_t nj,
                        so_work *w)
{
    const int32_t n = integ->d.n, m = integ->d.m;
    int32_t a, e, l;
    if (nj == 1) {
        const int32_t i = w->jumped[0];
        const double z = g[i] / k->v.S[i * m + i];
        for (l = 0; l < n; l++) q[l] -= k->v.XW[l * m + i] * z;
        return 0;
    }
    for (a = 0; a < nj; a++) {
        w->z[a] = g[w->jumped[a]];
        for (e = 0; e < nj; e++) w->A[a * nj + e] = k->v.S[w->jumped[a] * m + w->jumped[e]];
    }
    if (so_lu_solve(nj, w->A, w->z, 1) != 0) return -1;
    for (a = 0; a < nj; a++)
        for (l = 0; l < n; l++) q[l] -= k->v.XW[l * m + w->jumped[a]] * w->z[a];
    return 0;
}

/* At the rising edges (w->rise[i] = the real system's gap on entry: 0 at a sampled or counted
 * collision, -gamma (t_c - t) at a time-stamped one; NaN elsewhere): record
 * g_pre,i = g_i(q^-) - target_i into w->rise and jump onto {g_J = target_J} for the edges J with
 * |g_pre,i| > delta_i (+ h |gamma_i(u^-)| when automatic and the collision time is known only to the
 * sample; a time-stamped collision has no timing error to allow for). Once time stamps have come for
 * a contact (w->stamp_age), a sampled edge makes no jump: the sample is taken again when its stamp arrives. */
int32_t so_position_jump(const so_integrator *integ, const so_constants *k, double *q, const double *u, so_work *w)
{
    const so_dims *d = &integ->d;
    const int32_t c = integ->c;
    int32_t i, nj = 0;
    for (i = 0; i < d->m; i++) {
        double g_pre, tol;
        if (isnan(w->rise[i])) continue;
        g_pre = so_gap(k, d, c, i, q) - w->rise[i];
        w->rise[i] = g_pre;
        tol = k->v.delta[i];
        if (integ->delta_auto && !(w->stamped[i] > 0.5)) tol += k->h * fabs(so_contact_velocity(k, d, c, i, u));
        if (integ->jump != SO_JUMP_NONE && fabs(g_pre) > tol
            && (w->stamped[i] > 0.5 || w->stamp_age == NULL || w->stamp_age[i] < 0.0))
            w->jumped[nj++] = i;
    }
    if (nj > 0) so_project_contacts(integ, k, q, w->rise, nj, w);
    return nj;
}
