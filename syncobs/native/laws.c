/* The contact laws of docs/design.md §2–§4, one function each: the compliant stop and the observer's position
 * jump (the kinematics of a contact, Newton's impact law and Coulomb friction as rows of the step's contact
 * problem are inline, in core.h). */
#include <math.h>

#include "core.h"

/* Unilateral Kelvin-Voigt stops: lambda_i = max(0, -k_c g_i(q_M) - d_c (gamma_i,k + gamma_i,k+1) / 2) while
 * g_i(q_M) < 0 (they push, never pull), their impulses h lambda into u_free. The spring acts at the midpoint
 * position, the damper at the mean of the step's start and end velocities (the end velocity depends on the
 * impulses: gamma_k+1 = gamma_free + h G lambda, solved by projected Gauss-Seidel, one sweep exact for one stop in
 * contact): second order, so an isolated mass rebounds with the restitution the damping was chosen for. */
void so_compliant_stops(const so_constants *k, const so_dims *d, int32_t c, const double *q_mid, const double *gam_k,
                        double *lam, double *u_free)
{
    int32_t i, l, sweep, touching = 0;
    for (i = 0; i < d->m; i++) {
        lam[i] = so_gap(k, d, c, i, q_mid) < 0.0 ? 0.0 : NAN;  /* NaN: open */
        touching += !isnan(lam[i]);
    }
    for (sweep = 0; touching > 0 && sweep < (touching > 1 ? 50 : 1); sweep++) {
        double change = 0.0, size = 0.0;
        for (i = 0; i < d->m; i++) {
            double target, next;
            if (isnan(lam[i])) continue;
            target = -k->v.k_c[i] * so_gap(k, d, c, i, q_mid)
                     - 0.5 * k->v.d_c[i] * (gam_k[i] + so_contact_velocity(k, d, c, i, u_free));
            next = fmax(0.0, lam[i] + (target - lam[i]) / (1.0 + 0.5 * k->h * k->v.d_c[i] * k->v.G[i * c + i]));
            for (l = 0; l < d->n; l++) u_free[l] += k->h * (next - lam[i]) * k->v.MinvH[l * c + i];
            change = fmax(change, fabs(next - lam[i]));
            size = fmax(size, next);
            lam[i] = next;
        }
        if (change <= 1e-13 * size) break;
    }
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
 * sample; a time-stamped collision has no timing error to allow for). */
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
        if (integ->jump != SO_JUMP_NONE && fabs(g_pre) > tol) w->jumped[nj++] = i;
    }
    if (nj > 0) so_project_contacts(integ, k, q, w->rise, nj, w);
    return nj;
}
