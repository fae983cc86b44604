/* The Moreau-Jean midpoint stepper of docs/design.md §2-§4 and the runs built on it.
 *
 *   q_M = q_k + h/2 u_k
 *   M (u_{k+1} - u_k) = h (B F - C (u_k + u_{k+1})/2 - K q_M) + W_A P_A + W_T P_T
 *   q_{k+1} = q_M + h/2 u_{k+1}
 *
 * with Newton's law on the active set A and Coulomb friction with known normal forces.
 * Geometric mode (the rigid plant): A = {i : g_i(q_M) <= 0}; switched mode (the observer):
 * A = {i : chi_i = 1}, and a rising edge first records g_pre and makes the position jump;
 * compliant mode (the "real" system): no constraint, a Kelvin-Voigt force while g(q_M) < 0. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

/* The phases of a step are inlined into the step of each mode (the mode a constant there). */
#if defined(__GNUC__)
#define SO_INLINE static inline __attribute__((always_inline))
#else
#define SO_INLINE static inline
#endif

/* Contacts closed for the step that starts at s (mode: integ->mode): geometric g(q + h/2 u) <= 0, switched
 * chi = 1 (and no rejected onset held open), compliant g(q) <= 0 (the stop is being compressed). */
SO_INLINE void active_set(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                          const double *chi, double *out, int32_t mode)
{
    const so_dims *d = &integ->d;
    const int32_t n = d->n, c = integ->c;
    int32_t i, l;
    for (i = 0; i < d->m; i++) {
        double g;
        if (mode == SO_MODE_SWITCHED) {
            out[i] = chi[i] > 0.5 && !(s->gate_hold[i] > 0.5) ? 1.0 : 0.0;
            continue;
        }
        g = k->v.w[i];
        if (mode == SO_MODE_GEOMETRIC && !integ->locate)
            for (l = 0; l < n; l++) g += k->v.H[l * c + i] * (s->q[l] + 0.5 * k->h * s->u[l]);
        else
            for (l = 0; l < n; l++) g += k->v.H[l * c + i] * s->q[l];
        out[i] = g <= 0.0 ? 1.0 : 0.0;
    }
}

/* The time of an onset of contact i in the step that starts at s (at t_start since the run's start): the
 * rigid plant locates it at the crossing g(q_k) + t gamma(u_k) = 0 (within a step either side: g < 0
 * already puts it behind); the observer's collisions are at the start. */
static double onset_time(const so_integrator *integ, const so_constants *k, const so_state_view *s, int32_t i,
                         double t_start)
{
    const so_dims *d = &integ->d;
    if (integ->mode == SO_MODE_GEOMETRIC) {
        const double g = so_gap(k, d, integ->c, i, s->q), gam = so_contact_velocity(k, d, integ->c, i, s->u);
        return t_start + (gam < 0.0 ? fmin(fmax(g / -gam, -k->h), k->h) : 0.0);
    }
    return t_start;
}

/* The compliant stop's onsets, located inside the step just taken (from t_start): g(q_k) = g0 > 0 >=
 * g(q_{k+1}) = g1 at the linear crossing t_start + h g0 / (g0 - g1); counted in this step. */
static void compliant_onsets(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                             const double *g0, double t_start)
{
    int32_t i;
    for (i = 0; i < integ->d.m; i++) {
        const double g1 = so_gap(k, &integ->d, integ->c, i, s->q);
        if (g1 <= 0.0 && s->chi_prev[i] < 0.5) {
            s->impacts[i] += 1.0;
            s->onset_time[i] = t_start + (g0[i] > 0.0 ? k->h * (g0[i] / (g0[i] - g1)) : 0.0);
        }
        s->chi_prev[i] = g1 <= 0.0 ? 1.0 : 0.0;
    }
}

/* Free flight over the step (the state before the contact impulses): q_M = q + h/2 u,
 * u_f = M~^-1 ((M - h/2 C) u + h (B F - K q_M)); in compliant mode gam_k = H^T u and the stops' impulses in u_f.
 * d: the dimensions (integ->d, or a copy with constants the compiler folds, see kernel). */
SO_INLINE void free_state(const so_dims *d, const so_constants *k, const so_state_view *s, const double *F,
                          so_work *w, int32_t mode)
{
    const int32_t n = d->n, r = d->r, c = d->m + d->p;
    const double h = k->h;
    const so_constant_view *v = &k->v;
    const double *restrict q = s->q, *restrict u = s->u;
    double *restrict qm = w->qm, *restrict uf = w->uf;
    int32_t j, l;
    for (l = 0; l < n; l++) qm[l] = q[l] + 0.5 * h * u[l];
    for (l = 0; l < n; l++) {
        const double *au = v->A_u + l * n, *aq = v->A_q + l * n, *af = v->A_F + l * r;
        double acc = 0.0;
        for (j = 0; j < n; j++) acc += au[j] * u[j] - aq[j] * qm[j];
        for (j = 0; j < r; j++) acc += af[j] * F[j];
        uf[l] = acc;
    }
    if (mode == SO_MODE_COMPLIANT) {
        so_contact_velocities(k, d, c, u, w->gam_k);
        so_compliant_stops(k, d, c, qm, w->gam_k, w->b, uf);
    }
}

/* Newton's impact law: a row of the contact problem per closed normal contact (w->closed), from nact on, with
 * gam_k = H^T u_k (s, before the update). Returns the rows' end. */
SO_INLINE int32_t newton_rows(const so_dims *d, const so_constants *k, const so_state_view *s, so_work *w,
                              int32_t nact)
{
    int32_t i, any = 0;
    for (i = 0; i < d->m; i++)
        if (w->closed[i] > 0.5) {
            if (!any++) so_contact_velocities(k, d, d->m + d->p, s->u, w->gam_k);
            so_newton_impact_row(k, i, w->gam_k[i], w->gam_f[i], w->y0 + nact, w->lo + nact, w->hi + nact);
            w->idx[nact++] = i;
        }
    return nact;
}

/* Coulomb's law with known normal forces: a row per friction contact that can stick, from nact on. Returns the
 * rows' end. */
SO_INLINE int32_t coulomb_rows(const so_dims *d, const so_constants *k, so_work *w, int32_t nact)
{
    const int32_t m = d->m;
    int32_t j;
    for (j = 0; j < d->p; j++)
        if (so_coulomb_row(k, j, w->gam_f[m + j], w->y0 + nact, w->lo + nact, w->hi + nact)) w->idx[nact++] = m + j;
    return nact;
}

/* The contact impulses: the contact problem of the closed normal contacts (not in compliant mode) and the friction
 * contacts at gam_f = H^T u_f, solved (PGS; in closed form where the rows' block of G is diagonal) and applied,
 * u_f += M~^-1 H P. Returns the number of normal rows. */
SO_INLINE int32_t contact_impulses(const so_integrator *integ, const so_dims *d, const so_constants *k,
                                   const so_state_view *s, so_work *w, int32_t mode)
{
    const int32_t n = d->n, c = d->m + d->p;
    double *restrict uf = w->uf, *restrict P = w->P;
    int32_t a, l, nact = 0, n_normal;
    so_contact_velocities(k, d, c, uf, w->gam_f);
    if (mode != SO_MODE_COMPLIANT) nact = newton_rows(d, k, s, w, nact);
    n_normal = nact;
    nact = coulomb_rows(d, k, w, nact);
    if (nact > 0) {
        int32_t sweeps;
        if (k->uncoupled || (n_normal == 0 && k->slip_uncoupled)) {
            sweeps = so_pgs_uncoupled(k->v.G, c, w->idx, nact, w->y0, w->lo, w->hi, P);
        } else {
            for (a = 0; a < nact; a++) P[a] = 0.0;
            sweeps = so_pgs(k->v.G, c, w->idx, nact, w->y0, w->lo, w->hi, P, k->tol, k->alpha, integ->max_iter);
        }
        if (sweeps > integ->max_iter) *s->unconverged += 1.0;
        for (a = 0; a < nact; a++) {
            const int32_t col = w->idx[a];
            for (l = 0; l < n; l++) uf[l] += k->v.MinvH[l * c + col] * P[a];
        }
    }
    return n_normal;
}

/* The update: u_{k+1} = u_f, q_{k+1} = q_M + h/2 u_{k+1}. */
SO_INLINE void update(const so_dims *d, const so_constants *k, const so_state_view *s, const so_work *w)
{
    const double *restrict uf = w->uf, *restrict qm = w->qm;
    double *restrict q = s->q, *restrict u = s->u;
    int32_t l;
    for (l = 0; l < d->n; l++) {
        u[l] = uf[l];
        q[l] = qm[l] + 0.5 * k->h * uf[l];
    }
}

/* The kernel for the dimensions d. */
SO_INLINE int32_t kernel_of(const so_integrator *integ, const so_dims *d, const so_constants *k,
                            const so_state_view *s, const double *F, so_work *w, int32_t mode)
{
    int32_t n_normal;
    free_state(d, k, s, F, w, mode);
    n_normal = contact_impulses(integ, d, k, s, w, mode);
    update(d, k, s, w);
    return n_normal;
}

/* The kernel of a step of k->h from s with the contacts w->closed: free state, contact impulses, update (no
 * onsets, no clock). k = &integ->impact (a step of length 0) is the impact law alone. Returns the number of
 * active unilateral contacts. Two degrees of freedom and one input (the paper's systems: one stop, two friction
 * contacts) have copies of their own, their loops of known length unrolled: the same operations in the same order. */
SO_INLINE int32_t kernel(const so_integrator *integ, const so_constants *k, const so_state_view *s, const double *F,
                         so_work *w, int32_t mode)
{
    static const so_dims paper = {2, 1, 1, 2};
    if (integ->d.n == 2 && integ->d.r == 1) {
        const so_dims d2 = {2, 1, integ->d.m, integ->d.p};
        if (d2.m == paper.m && d2.p == paper.p) return kernel_of(integ, &paper, k, s, F, w, mode);
        return kernel_of(integ, &d2, k, s, F, w, mode);
    }
    return kernel_of(integ, &integ->d, k, s, F, w, mode);
}

/* F at the midpoint of a part [t0, t0 + tau] of the sample (t0 from t_k): F + Fdot (t0 + tau/2), into w->Fm. */
static const double *part_force(const so_integrator *integ, so_work *w, const double *F, const double *Fdot,
                                double t0, double tau)
{
    int32_t j;
    if (Fdot == NULL) return F;
    for (j = 0; j < integ->d.r; j++) w->Fm[j] = F[j] + Fdot[j] * (t0 + 0.5 * tau);
    return w->Fm;
}

/* A partial kernel step of tau (> 0) with the contacts w->closed, F at its midpoint (offset t0 in the sample). */
static void partial_kernel(const so_integrator *integ, const so_state_view *s, const double *F, const double *Fdot,
                           double t0, double tau, so_work *w)
{
    so_constants part;
    if (!(tau > 0.0)) return;
    so_bind_constants(&part.v, w->part_storage, &integ->d);
    if (so_constants_partial(integ, &part, tau, w->scratch) != 0) {
        *s->unconverged += 1.0;  /* M + tau/2 C singular: cannot happen for M > 0, C >= 0 */
        return;
    }
    kernel(integ, &part, s, part_force(integ, w, F, Fdot, t0, tau), w, integ->mode);
}

/* The gate in force for contact i: max(gate scale, gate_floor) once gate_warmup collisions are accepted, +inf
 * before (a wrong initial state must be able to synchronize) or without a gate. */
static double gate_in_force(const so_integrator *integ, const so_state_view *s, int32_t i)
{
    if (!(integ->gate > 0.0) || s->gate_accepted[i] < integ->gate_warmup) return INFINITY;
    return fmax(integ->gate * s->gate_scale[i], integ->gate_floor);
}

/* The synchronization signal: some contact has had onsets, and each that has is warm (gate_warmup collisions
 * accepted), its robust scale within sync_multiple gate_floor and its share rejected at most sync_rejected. */
static void update_synchronized(const so_integrator *integ, const so_state_view *s)
{
    int32_t i, seen = 0, fit = 1;
    for (i = 0; i < integ->d.m; i++) {
        if (s->gate_accepted[i] + s->rejected[i] + s->impacts[i] <= 0.0) continue;
        seen = 1;
        fit &= s->gate_accepted[i] >= integ->gate_warmup && s->gate_accepted[i] > 0.0
               && s->gate_scale[i] <= integ->sync_multiple * integ->gate_floor
               && s->gate_share[i] <= integ->sync_rejected;
    }
    s->synchronized[0] = seen && fit ? 1.0 : 0.0;
}

/* The onset gate of docs/design.md §3 on an onset of contact i with predicted gap g_pre (switched mode): accepted (1)
 * when |g_pre| <= gate_in_force; then |g_pre| enters the contact's robust scale (a running mean over its first
 * collisions, then the weight SO_GATE_WEIGHT). Rejected (0): counted, g_pre kept in rejected_g, the contact held
 * open while its level stays closed; SO_GATE_PATIENCE rejections in a row start its warm-up again. */
static int gate_onset(const so_integrator *integ, const so_state_view *s, int32_t i, double g_pre)
{
    const double a = fabs(g_pre), n = s->gate_accepted[i];
    const int accept = a <= gate_in_force(integ, s, i);
    if (accept) {
        s->gate_scale[i] += fmax(1.0 / (n + 1.0), SO_GATE_WEIGHT) * (a - s->gate_scale[i]);
        s->gate_accepted[i] = n + 1.0;
        s->gate_streak[i] = 0.0;
    } else {
        s->rejected[i] += 1.0;
        s->rejected_g[i] = g_pre;
        s->gate_hold[i] = 1.0;
        s->gate_streak[i] += 1.0;
        if (s->gate_streak[i] >= SO_GATE_PATIENCE) s->gate_accepted[i] = s->gate_streak[i] = 0.0;
    }
    s->gate_share[i] += SO_GATE_WEIGHT * ((accept ? 0.0 : 1.0) - s->gate_share[i]);
    update_synchronized(integ, s);
    return accept;
}

/* The impact of contact i at time t (since the run's start), the slave at q(t^-), u(t^-) (docs/design.md §3): the
 * observer records g_pre = g_i(q^-) and jumps onto {g_i = 0} beyond the fixed tolerance (the time is known); the
 * impact law acts with the contacts closed (w->closed, i among them) in a step of length 0. */
static void impact_at(const so_integrator *integ, const so_state_view *s, int32_t i, double t, const double *F,
                      so_work *w)
{
    int32_t j;
    if (integ->mode == SO_MODE_SWITCHED) {
        if (!gate_onset(integ, s, i, so_gap(&integ->fine, &integ->d, integ->c, i, s->q))) return;
        for (j = 0; j < integ->d.m; j++) w->rise[j] = NAN;
        w->rise[i] = 0.0;
        w->stamped[i] = 1.0;
        s->jumped[i] = so_position_jump(integ, &integ->fine, s->q, s->u, w) > 0 ? 1.0 : 0.0;
        s->g_pre[i] = w->rise[i];
        s->impacts[i] += 1.0;
        s->onset_time[i] = t;
    }
    w->closed[i] = 1.0;
    kernel(integ, &integ->impact, s, F, w, integ->mode);
}

/* The rest of a kernel step of hk (from offset t0 in its sample, at t_start since the run's start) with the
 * impacts located at w->located[i] (offsets in the step, NaN: none): partial steps to each in time order with its
 * contact open, the impact there, its contact closed for the rest of the step. */
static void located_kernel(const so_integrator *integ, const so_state_view *s, const double *F, const double *Fdot,
                           double t0, double t_start, so_work *w)
{
    const int32_t m = integ->d.m;
    const double hk = integ->fine.h;
    double t_cur = 0.0;
    int32_t i;
    for (i = 0; i < m; i++)
        if (!isnan(w->located[i])) w->closed[i] = 0.0;
    for (;;) {
        int32_t next = -1;
        for (i = 0; i < m; i++)
            if (!isnan(w->located[i]) && (next < 0 || w->located[i] < w->located[next])) next = i;
        if (next < 0) break;
        partial_kernel(integ, s, F, Fdot, t0 + t_cur, w->located[next] - t_cur, w);
        t_cur = fmax(t_cur, w->located[next]);
        w->located[next] = NAN;
        impact_at(integ, s, next, t_start + t_cur, part_force(integ, w, F, Fdot, t0 + t_cur, 0.0), w);
    }
    partial_kernel(integ, s, F, Fdot, t0 + t_cur, hk - t_cur, w);
}

/* The located plant (geometric mode, locate_impacts): the time tau in (0, hk] at which contact i, open, reaches
 * g_i = 0 in a partial step from s (the root of g_i(q(tau)) by the Illinois method), or -1 when the free step
 * does not reach it. s is left as it was. */
static double crossing_time(const so_integrator *integ, const so_state_view *s, int32_t i, const double *F,
                            const double *Fdot, double t0, so_work *w)
{
    const so_dims *d = &integ->d;
    const int32_t n = d->n, c = integ->c;
    const double hk = integ->fine.h;
    double a = 0.0, b = hk, fa = so_gap(&integ->fine, d, c, i, s->q), fb, tau = 0.0;
    int side = 0, it;
    double *keep = w->saved, closed_i = w->closed[i];
    memcpy(keep, s->q, sizeof(double) * (size_t)n);
    memcpy(keep + n, s->u, sizeof(double) * (size_t)n);
    keep[2 * n] = *s->unconverged;
    w->closed[i] = 0.0;
#define SO_GAP_AFTER(t, out) do { \
        partial_kernel(integ, s, F, Fdot, t0, (t), w); \
        (out) = so_gap(&integ->fine, d, c, i, s->q); \
        memcpy(s->q, keep, sizeof(double) * (size_t)n); \
        memcpy(s->u, keep + n, sizeof(double) * (size_t)n); \
    } while (0)
    SO_GAP_AFTER(b, fb);
    if (fb > 0.0) tau = -1.0;
    else
        for (it = 0; it < 100; it++) {
            double fc;
            tau = (a * fb - b * fa) / (fb - fa);
            if (!(tau > a && tau < b)) tau = 0.5 * (a + b);
            SO_GAP_AFTER(tau, fc);
            if (fc == 0.0 || b - a <= 1e-15 * hk) break;
            if (fc > 0.0) {
                a = tau, fa = fc;
                if (side == 1) fb *= 0.5;
                side = 1;
            } else {
                b = tau, fb = fc;
                if (side == -1) fa *= 0.5;
                side = -1;
            }
            if (fabs(fc) <= 1e-15 * fmax(fabs(so_gap(&integ->fine, d, c, i, keep)), 1e-300)) break;
        }
#undef SO_GAP_AFTER
    *s->unconverged = keep[2 * n];
    w->closed[i] = closed_i;
    return tau;
}

/* The located plant's step (geometric mode, locate_impacts; its contacts closed at the start are those with
 * g(q_k) <= 0): the step with the others open; where one of them ends it with g <= 0, the step again from its
 * start with that impact located at the crossing (crossing_time) and applied there. */
static int32_t located_plant_step(const so_integrator *integ, const so_state_view *s, const double *F,
                                  const double *Fdot, double t0, double t_start, so_work *w)
{
    const so_dims *d = &integ->d;
    const int32_t m = d->m;
    const size_t core = sizeof(double) * (size_t)integ->core_len;
    double *start = w->saved;
    int32_t i, n_normal, crossings = 0;
    for (i = 0; i < m; i++) {
        w->z[i] = so_gap(&integ->fine, d, integ->c, i, s->q);
        s->chi_prev[i] = w->closed[i];
    }
    memcpy(start, s->q, core);  /* q is the core's first field */
    n_normal = kernel(integ, &integ->fine, s, part_force(integ, w, F, Fdot, t0, integ->fine.h), w,
                      SO_MODE_GEOMETRIC);
    for (i = 0; i < m; i++) {
        w->located[i] = NAN;
        if (w->closed[i] < 0.5 && w->z[i] > 0.0 && so_gap(&integ->fine, d, integ->c, i, s->q) <= 0.0) crossings++;
        else w->z[i] = -1.0;  /* not a crossing */
    }
    if (crossings == 0) return n_normal;
    memcpy(s->q, start, core);
    for (i = 0; i < m; i++)
        if (w->z[i] > 0.0) {
            const double tau = crossing_time(integ, s, i, F, Fdot, t0, w);
            w->located[i] = tau >= 0.0 ? tau : integ->fine.h;
            s->impacts[i] += 1.0;
            s->onset_time[i] = t_start + w->located[i];
        }
    located_kernel(integ, s, F, Fdot, t0, t_start, w);
    for (i = 0; i < m; i++) s->chi_prev[i] = w->closed[i];
    return 0;
}

/* The kernel's step of k with the contacts w->closed, which the next step finds in chi_prev. */
SO_INLINE int32_t closed_step(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                              const double *F, const double *Fdot, double t0, so_work *w, int32_t mode)
{
    const int32_t m = integ->d.m;
    int32_t i;
    for (i = 0; i < m; i++) s->chi_prev[i] = w->closed[i];
    return kernel(integ, k, s, part_force(integ, w, F, Fdot, t0, k->h), w, mode);
}

/* The observer's step (switched mode): the contacts closed at t_k from chi; the collisions of target at its start
 * (decided by sample(): +INFINITY a counted collision, else the stamped target gap), each through the onset gate
 * (rejected: left open) and with its position jump; then the located impacts (w->located, NaN: none) or the
 * kernel. */
static int32_t switched_step(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                             const double *F, const double *Fdot, double t0, double t_start, const double *chi,
                             const double *target, so_work *w)
{
    const int32_t m = integ->d.m;
    int32_t i, j, edges = 0, located = 0;
    for (i = 0; i < m; i++)
        if (!(chi[i] > 0.5)) s->gate_hold[i] = 0.0;  /* the level of a rejected onset has opened */
    active_set(integ, k, s, chi, w->closed, SO_MODE_SWITCHED);
    for (i = 0; i < m; i++) {
        if (target == NULL || isnan(target[i])) {
            w->rise[i] = NAN;
            continue;
        }
        w->closed[i] = 1.0;
        w->rise[i] = isfinite(target[i]) ? target[i] : 0.0;
        if (!gate_onset(integ, s, i, so_gap(k, &integ->d, integ->c, i, s->q) - w->rise[i])) {
            w->closed[i] = 0.0;
            w->rise[i] = NAN;
            continue;
        }
        w->stamped[i] = isfinite(target[i]) ? 1.0 : 0.0;
        s->impacts[i] += 1.0;
        s->onset_time[i] = onset_time(integ, k, s, i, t_start);
        edges++;
    }
    if (edges > 0) {
        const int32_t nj = so_position_jump(integ, k, s->q, s->u, w);
        for (i = 0; i < m; i++)
            if (!isnan(w->rise[i])) {
                s->g_pre[i] = w->rise[i];
                s->jumped[i] = 0.0;
            }
        for (j = 0; j < nj; j++) s->jumped[w->jumped[j]] = 1.0;
    }
    if (w->any_located)
        for (i = 0; i < m; i++) located += !isnan(w->located[i]);
    if (located > 0) {
        for (i = 0; i < m; i++) w->z[i] = w->closed[i];
        located_kernel(integ, s, F, Fdot, t0, t_start, w);
        for (i = 0; i < m; i++) s->chi_prev[i] = w->closed[i] > 0.5 || w->z[i] > 0.5 ? 1.0 : 0.0;
        return 0;
    }
    return closed_step(integ, k, s, F, Fdot, t0, w, SO_MODE_SWITCHED);
}

/* The rigid plant's step (geometric mode): the contacts closed from the gaps (and target), an onset where one
 * closes (counted, its time located); the located plant's step, or the kernel. */
static int32_t geometric_step(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                              const double *F, const double *Fdot, double t0, double t_start, const double *target,
                              so_work *w)
{
    const int32_t m = integ->d.m;
    int32_t i;
    active_set(integ, k, s, NULL, w->closed, SO_MODE_GEOMETRIC);
    for (i = 0; i < m; i++) {
        const int forced = target != NULL && !isnan(target[i]);
        if (forced) w->closed[i] = 1.0;
        if (w->closed[i] > 0.5 && s->chi_prev[i] < 0.5) {
            w->rise[i] = forced && isfinite(target[i]) ? target[i] : 0.0;
            w->stamped[i] = forced && isfinite(target[i]) ? 1.0 : 0.0;
            s->impacts[i] += 1.0;
            s->onset_time[i] = onset_time(integ, k, s, i, t_start);
        } else {
            w->rise[i] = NAN;
        }
    }
    if (integ->locate) return located_plant_step(integ, s, F, Fdot, t0, t_start, w);
    return closed_step(integ, k, s, F, Fdot, t0, w, SO_MODE_GEOMETRIC);
}

/* The "real" system's step (compliant mode): no constraint, the stops' force in the kernel; the onsets located
 * after the step (compliant_onsets). */
static int32_t compliant_step(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                              const double *F, const double *Fdot, double t0, double t_start, const double *target,
                              so_work *w)
{
    const int32_t m = integ->d.m;
    int32_t i, n_normal;
    active_set(integ, k, s, NULL, w->closed, SO_MODE_COMPLIANT);
    for (i = 0; i < m; i++) {
        if (target != NULL && !isnan(target[i])) w->closed[i] = 1.0;
        w->rise[i] = NAN;
        w->z[i] = so_gap(k, &integ->d, integ->c, i, s->q);  /* g(q_k), for the onsets */
    }
    n_normal = kernel(integ, k, s, part_force(integ, w, F, Fdot, t0, k->h), w, SO_MODE_COMPLIANT);
    compliant_onsets(integ, k, s, w->z, t_start);
    return n_normal;
}

/* One step in place on s; returns the number of active unilateral contacts. target (m, or NULL): the
 * collisions at its start (the observer's, decided by sample()), their contacts closed and their position jump
 * made with the target gap target_i (0 for a counted collision: +INFINITY in the onset encoding). F is the force
 * at the step's midpoint; Fdot and t0 (the step's offset in its sample) serve the partial steps of a located
 * impact (w->located, NaN: none; the located plant finds its own). */
static int32_t step(const so_integrator *integ, const so_constants *k, const so_state_view *s, const double *F,
                    const double *Fdot, double t0, const double *chi, const double *target, so_work *w)
{
    const double t_start = s->clock[0] * integ->fine.h;
    s->clock[0] += k == &integ->fine ? 1.0 : (double)integ->substeps;  /* the time in kernel steps of the fine set */
    switch (integ->mode) {
    case SO_MODE_SWITCHED: return switched_step(integ, k, s, F, Fdot, t0, t_start, chi, target, w);
    case SO_MODE_COMPLIANT: return compliant_step(integ, k, s, F, Fdot, t0, t_start, target, w);
    default: return geometric_step(integ, k, s, F, Fdot, t0, t_start, target, w);
    }
}

/* Whether a coarse step of H kept every stop open and every friction contact in one state:
 * g_i > 0 at q_k, at the midpoint q_k + H/2 u_k (no contact force acted) and at
 * q_{k+1} + H min(gamma_i(u_{k+1}), 0) (it does not close within another sample); each friction
 * contact stuck at both ends or sliding the same way at both ends (stick-slip transitions are
 * first order in the step). */
static int stays_open(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                      const so_state_view *saved)
{
    const so_dims *d = &integ->d;
    const int32_t c = integ->c;
    const double H = k->h;
    int32_t i, j;
    for (i = 0; i < d->m; i++) {
        const double g0 = so_gap(k, d, c, i, saved->q), gam0 = so_contact_velocity(k, d, c, i, saved->u);
        const double g1 = so_gap(k, d, c, i, s->q), gam1 = so_contact_velocity(k, d, c, i, s->u);
        if (g0 <= 0.0 || g0 + 0.5 * H * gam0 <= 0.0 || g1 + H * fmin(gam1, 0.0) <= 0.0) return 0;
    }
    for (j = 0; j < d->p; j++) {
        double gam0, gam1;
        int stuck0, stuck1;
        if (!(k->v.bound[j] > 0.0)) continue;
        gam0 = so_contact_velocity(k, d, c, d->m + j, saved->u);
        gam1 = so_contact_velocity(k, d, c, d->m + j, s->u);
        stuck0 = fabs(gam0) <= SO_STICK_VELOCITY;
        stuck1 = fabs(gam1) <= SO_STICK_VELOCITY;
        if (stuck0 != stuck1 || (!stuck0 && gam0 * gam1 < 0.0)) return 0;
    }
    return 1;
}

struct so_run {
    so_state_view s, saved;
    double *state;
    int64_t state_size;
    so_work w;
};

/* What is called after the first kernel step of each sample taken (so_run_record's outputs), a sample taken again
 * too; k the sample's index (a sample taken again has its own). What is recorded at t_k as the sample comes is
 * the caller's, before the sample. */
typedef struct {
    void (*fn)(so_run *run, void *arg, int64_t k);
    void *arg;
} so_hook;

size_t so_run_bytes(void) { return sizeof(so_run); }

void so_run_bind(so_run *run, const so_integrator *integ, double *state, void *work)
{
    so_work_bind(&run->w, work, &integ->d);
    so_bind_state(&run->s, state, &integ->d);
    so_bind_state(&run->saved, run->w.saved, &integ->d);
    run->state = state;
    run->state_size = so_state_size(&integ->d);
}

/* The sample period: substeps kernel steps. */
static double sample_period(const so_integrator *integ) { return integ->fine.h * (double)integ->substeps; }

/* One sample of the coarse set, kept if stays_open, else undone (a compliant plant: only the core changes). */
static int coarse_sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                         const double *chi, const double *target)
{
    const size_t core = sizeof(double) * (size_t)integ->core_len;
    memcpy(run->w.saved, run->state, core);
    step(integ, &integ->coarse, &run->s, F, Fdot, 0.0, chi, target, &run->w);
    if (stays_open(integ, &integ->coarse, &run->s, &run->saved)) return 1;
    memcpy(run->state, run->w.saved, core);
    return 0;
}

/* The kernel steps of one sample (F at its start): one coarse step while the stops stay open, else substeps fine
 * steps; the collision targets (m or NULL) act on its first step, the located impacts (offsets in the sample, m
 * or NULL; NaN: none) in the step that holds them. */
static void sample_steps(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                         const double *chi, const double *target, const double *located, const so_hook *hook,
                         int64_t k)
{
    const double hk = integ->fine.h;
    int32_t s, i;
    if (integ->has_coarse && coarse_sample(integ, run, F, Fdot, chi, target)) {
        if (hook != NULL) hook->fn(run, hook->arg, k);
        return;
    }
    for (s = 0; s < integ->substeps; s++) {
        run->w.any_located = located != NULL;
        if (located != NULL)
            for (i = 0; i < integ->d.m; i++) {
                const double o = located[i] - s * hk;
                run->w.located[i] = o >= 0.0 && (o < hk || s == integ->substeps - 1) ? fmin(o, hk) : NAN;
            }
        step(integ, &integ->fine, &run->s, F, Fdot, s * hk, chi, s == 0 ? target : NULL, &run->w);
        if (s == 0 && hook != NULL) hook->fn(run, hook->arg, k);
    }
}

/* ---- the observer's ring of its last samples (docs/design.md §3, late information) ----
 * Slot k mod (SO_STAMP_LATENCY_MAX + 1) holds sample k: the core state at its start, F and Fdot, chi, and per
 * contact the collision applied in it (act: none, at its start, or located at offset off inside it) and the
 * signals that reported that collision (src: level, counter, stamp bits). A signal of a collision matches the
 * earliest collision of its contact within the latency that this signal has not reported yet: the level edge,
 * the counter rise and the stamp of one impact are one collision, in whatever order they come. */
enum { SO_ACT_NONE = 0, SO_ACT_START = 1, SO_ACT_LOCATED = 2 };
enum { SO_SRC_LEVEL = 1, SO_SRC_COUNTER = 2, SO_SRC_STAMP = 4 };
#define SO_RING_SLOTS (SO_STAMP_LATENCY_MAX + 1)

typedef struct {
    double *core, *F, *Fdot, *chi, *act, *off, *src;
} so_slot;

static so_slot ring_slot(const so_integrator *integ, const so_run *run, int64_t k)
{
    const so_dims *d = &integ->d;
    so_slot sl;
    sl.core = run->s.ring + (k % SO_RING_SLOTS) * integ->slot_len;
    sl.F = sl.core + integ->core_len;
    sl.Fdot = sl.F + d->r;
    sl.chi = sl.Fdot + d->r;
    sl.act = sl.chi + d->m;
    sl.off = sl.act + d->m;
    sl.src = sl.off + d->m;
    return sl;
}

/* The index of the sample about to be taken. */
static int64_t sample_index(const so_integrator *integ, const so_run *run)
{
    const double clock = run->s.clock[0];
    return integ->substeps == 1 ? (int64_t)clock : (int64_t)llround(clock / (double)integ->substeps);
}

/* The earliest sample in [from, now] (from >= now - SO_STAMP_LATENCY_MAX) whose collision of contact i this signal
 * has not reported (act != none, src without the bit); -1 if none. only_start: only a collision applied at a
 * sample's start. */
static int64_t unreported(const so_integrator *integ, const so_run *run, int64_t now, int64_t from, int32_t i,
                          int bit, int only_start)
{
    int64_t k;
    for (k = from > 0 ? from : 0; k <= now; k++) {
        const so_slot sl = ring_slot(integ, run, k);
        const int act = (int)sl.act[i], src = (int)sl.src[i];
        if (act != SO_ACT_NONE && !(src & bit) && (!only_start || act == SO_ACT_START)) return k;
    }
    return -1;
}

/* A level edge or a counter rise of contact i at sample now: the collision it reports (merged), or a new one at
 * the sample's start. Out of line: it comes with a collision, not with each sample. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void report(const so_integrator *integ, so_run *run, int64_t now, int32_t i, int bit)
{
    const int64_t k = unreported(integ, run, now, now - integ->latency, i, bit, 0);
    const so_slot here = ring_slot(integ, run, now);
    if (k >= 0) {
        const so_slot sl = ring_slot(integ, run, k);
        sl.src[i] = (double)((int)sl.src[i] | bit);
    } else if (here.act[i] == SO_ACT_NONE) {
        here.act[i] = SO_ACT_START;
        here.src[i] = bit;
    }  /* else a second collision of the same signal in one sample: one collision, as a sampled signal shows it */
}

/* The new time stamps at sample now (relative to t_now; NaN: none): each places its collision at t_c in the
 * sample that holds it, merged with a collision of its contact at a sample's start from one sample before t_c to
 * now (the level edge or counter rise of the same impact); a stamp older than the declared latency is counted in
 * stamps_dropped. Returns the earliest sample to take again (now if none). */
static int64_t place_stamps(const so_integrator *integ, so_run *run, int64_t now, const double *stamps)
{
    const double P = sample_period(integ), t_now = run->s.clock[0] * integ->fine.h;
    int64_t first = now;
    int32_t i;
    if (stamps == NULL) return now;
    for (i = 0; i < integ->d.m; i++) {
        double tc;
        int64_t kc, k;
        so_slot sl;
        if (isnan(stamps[i])) continue;
        tc = t_now + stamps[i];
        if (!(run->s.stamp_time[i] < 0.0 || tc > run->s.stamp_time[i] + 1e-9 * P)) continue;  /* not new */
        run->s.stamp_time[i] = tc;
        kc = (int64_t)floor(tc / P);
        if (kc > now) kc = now;
        if (kc < 0 || now - kc > integ->latency || now - kc >= (int64_t)run->s.ring_valid[0]) {
            run->s.stamps_dropped[i] += 1.0;
            continue;
        }
        sl = ring_slot(integ, run, kc);
        k = unreported(integ, run, now, kc - 1, i, SO_SRC_STAMP, 1);
        if (k >= 0) {
            const so_slot old = ring_slot(integ, run, k);
            const double src = old.src[i];
            old.act[i] = SO_ACT_NONE;
            old.src[i] = 0.0;
            sl.src[i] = (double)((int)src | SO_SRC_STAMP);
        } else {
            sl.src[i] = SO_SRC_STAMP;
        }
        sl.act[i] = SO_ACT_LOCATED;
        sl.off[i] = fmin(fmax(tc - (double)kc * P, 0.0), P);
        if (k >= 0 && k < first) first = k;
        if (kc < first) first = kc;
    }
    return first;
}

/* Sample k of the ring (its slot sl) taken from the present state with its inputs and collisions. */
static void take_slot(const so_integrator *integ, so_run *run, int64_t k, const so_slot sl, const double *F,
                      const double *Fdot, const double *chi, const so_hook *hook)
{
    double *target = run->w.target, *located = run->w.again;
    int32_t i;
    int forced = 0, placed = 0;
    for (i = 0; i < integ->d.m; i++) {
        const int act = (int)sl.act[i];
        forced |= act == SO_ACT_START;
        placed |= act == SO_ACT_LOCATED;
    }
    if (forced || placed)
        for (i = 0; i < integ->d.m; i++) {
            const int act = (int)sl.act[i];
            target[i] = act == SO_ACT_START ? INFINITY : NAN;
            located[i] = act == SO_ACT_LOCATED ? sl.off[i] : NAN;
        }
    sample_steps(integ, run, F, Fdot, chi, forced ? target : NULL, placed ? located : NULL, hook, k);
}

/* The sample about to be taken filed in the ring (slot here) while time stamps come, and the new stamps placed: the
 * samples since the earliest taken again. Only a time stamp can take samples again: without stamps nothing is kept
 * (ring_valid 0). */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void file_and_place(const so_integrator *integ, so_run *run, int64_t now, const double *F, const double *Fdot,
                           const double *chi, const double *stamps, const so_hook *hook)
{
    const so_dims *d = &integ->d;
    const size_t core = sizeof(double) * (size_t)integ->core_len;
    const so_slot here = ring_slot(integ, run, now);
    int64_t first, k;
    int32_t i;
    memcpy(here.F, F, sizeof(double) * (size_t)d->r);
    for (i = 0; i < d->r; i++) here.Fdot[i] = Fdot != NULL ? Fdot[i] : 0.0;  /* none: F held, F + 0 */
    memcpy(here.chi, chi, sizeof(double) * (size_t)d->m);
    if (run->s.ring_valid[0] < SO_RING_SLOTS) run->s.ring_valid[0] += 1.0;
    first = place_stamps(integ, run, now, stamps);
    if (first < now) {
        memcpy(run->state, ring_slot(integ, run, first).core, core);
        for (k = first; k < now; k++) {
            const so_slot sl = ring_slot(integ, run, k);
            memcpy(sl.core, run->state, core);
            take_slot(integ, run, k, sl, sl.F, sl.Fdot, sl.chi, hook);
        }
    }
    memcpy(here.core, run->state, core);
}

/* One sample with its collision inputs (see so_advance). The observer first files the sample in its ring and
 * places the new time stamps (file_and_place), then merges the level edges and counter rises with the collisions
 * they report, and takes the sample. */
static void sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                   const double *chi, const double *counts, const double *stamps, const so_hook *hook, int64_t k_rec)
{
    const so_dims *d = &integ->d;
    int64_t now;
    so_slot here;
    int32_t i;
    if (integ->mode != SO_MODE_SWITCHED) {
        sample_steps(integ, run, F, Fdot, chi, NULL, NULL, hook, k_rec);
        return;
    }
    now = sample_index(integ, run);
    here = ring_slot(integ, run, now);
    for (i = 0; i < d->m; i++) here.act[i] = here.off[i] = here.src[i] = 0.0;
    if (stamps != NULL) file_and_place(integ, run, now, F, Fdot, chi, stamps, hook);
    else run->s.ring_valid[0] = 0.0;
    for (i = 0; i < d->m; i++) {
        if (chi[i] > 0.5 && run->s.chi_prev[i] < 0.5 && !(run->s.gate_hold[i] > 0.5))
            report(integ, run, now, i, SO_SRC_LEVEL);
        if (counts != NULL && !isnan(counts[i])) {
            if (run->s.count_seen[i] >= 0.0) {
                double rise;
                for (rise = counts[i] - run->s.count_seen[i]; rise > 0.5; rise -= 1.0)
                    report(integ, run, now, i, SO_SRC_COUNTER);
            }
            run->s.count_seen[i] = counts[i];
        }
    }
    take_slot(integ, run, now, here, F, Fdot, chi, hook);
}

void so_run_advance(const so_integrator *integ, so_run *run, const double *F, const double *Fdot, const double *chi,
                    const double *counts, const double *stamps, int64_t nsamples)
{
    int64_t k;
    int32_t j;
    run->w.any_located = 0;  /* as a fresh binding: no located impacts left from an earlier call */
    for (k = 0; k < nsamples; k++) {
        const double *Fk = F;
        if (Fdot != NULL && k > 0) {  /* F at the sample's start: F + Fdot k h */
            for (j = 0; j < integ->d.r; j++) run->w.Fs[j] = F[j] + Fdot[j] * ((double)k * sample_period(integ));
            Fk = run->w.Fs;
        }
        sample(integ, run, Fk, Fdot, chi, counts, k == 0 || stamps == NULL ? stamps : run->w.no_stamps, NULL, k);
    }
}

void so_advance(const so_integrator *integ, double *state, const double *F, const double *Fdot, const double *chi,
                const double *counts, const double *stamps, int64_t nsamples, void *work)
{
    so_run run;
    so_run_bind(&run, integ, state, work);
    so_run_advance(integ, &run, F, Fdot, chi, counts, stamps, nsamples);
}

void so_run_active_set(const so_integrator *integ, const so_run *run, const double *chi, double *out)
{
    active_set(integ, &integ->fine, &run->s, chi, out, integ->mode);
}

void so_run_sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot, const double *chi,
                   const double *counts, const double *stamps)
{
    sample(integ, run, F, Fdot, chi, counts, stamps, NULL, 0);
}

/* Sample k of the outputs is the state at t_k: q, u (N x n), g(q) (N x m); g_pre (NaN before the
 * first collision) and jumped held after the collision at t_k, the impact count and the contacts closed at
 * t_k (N x m). F[k] and chi[k] are held over [t_k, t_k+1]; at the last sample no step is taken (its
 * edge is counted, no jump made). The record is causal, what an observer FMU outputs: sample k as it was at t_k
 * (a late time stamp corrects the samples after it arrives, not the record before). */
static void record_sample(const so_integrator *integ, const so_run *run, int64_t k, double *q_out, double *u_out,
                          double *g_out)
{
    const so_dims *d = &integ->d;
    int32_t i;
    for (i = 0; i < d->n; i++) {
        q_out[k * d->n + i] = run->s.q[i];
        u_out[k * d->n + i] = run->s.u[i];
    }
    if (g_out != NULL)
        for (i = 0; i < d->m; i++) g_out[k * d->m + i] = so_gap(&integ->fine, d, integ->c, i, run->s.q);
}

static void record_contacts(const so_run *run, int32_t m, int64_t k, int32_t edge_at_end, const double *closed,
                            double *g_pre_out, int8_t *jumped_out, int64_t *impacts_out, int8_t *closed_out)
{
    int32_t i;
    for (i = 0; i < m; i++) {
        if (closed_out != NULL) closed_out[k * m + i] = (int8_t)(closed[i] > 0.5);
        if (impacts_out != NULL)
            impacts_out[k * m + i] = (int64_t)run->s.impacts[i] + (edge_at_end && closed[i] > 0.5
                                                                   && run->s.chi_prev[i] < 0.5);
        if (g_pre_out != NULL) g_pre_out[k * m + i] = run->s.impacts[i] > 0.0 ? run->s.g_pre[i] : NAN;
        if (jumped_out != NULL) jumped_out[k * m + i] = (int8_t)(run->s.jumped[i] > 0.5);
    }
}

typedef struct {
    const so_integrator *integ;
    int32_t m;
    int64_t live;       /* the sample being taken, in the record */
    int64_t base;       /* the index (sample_index) of the record's first sample */
    double *q_out, *u_out, *g_out, *g_pre_out, *since_out, *count_out;
    int8_t *jumped_out, *closed_out;
    int64_t *impacts_out;
    double *rejected_out, *rejected_g_out, *gate_out;  /* the onset gate's record (NULL: none) */
    int8_t *sync_out;
} so_record;

/* The onset gate's record of sample k (after its collisions). */
static void record_gate(const so_integrator *integ, const so_run *run, const so_record *rec, int64_t k)
{
    int32_t i;
    if (rec->sync_out != NULL) rec->sync_out[k] = (int8_t)(run->s.synchronized[0] > 0.5);
    for (i = 0; i < rec->m; i++) {
        if (rec->rejected_out != NULL) rec->rejected_out[k * rec->m + i] = run->s.rejected[i];
        if (rec->rejected_g_out != NULL)
            rec->rejected_g_out[k * rec->m + i] = run->s.rejected[i] > 0.0 ? run->s.rejected_g[i] : NAN;
        if (rec->gate_out != NULL) rec->gate_out[k * rec->m + i] = gate_in_force(integ, &run->s, i);
    }
}

/* Sample k of the record at t_k, as the sample comes (before a late stamp takes samples again). */
static void record_start(const so_run *run, const so_record *rec, int64_t k)
{
    int32_t i;
    record_sample(rec->integ, run, k, rec->q_out, rec->u_out, rec->g_out);
    for (i = 0; i < rec->m; i++) {
        if (rec->since_out != NULL) rec->since_out[k * rec->m + i] = run->s.onset_time[i];
        if (rec->count_out != NULL) rec->count_out[k * rec->m + i] = run->s.impacts[i];
    }
}

/* The hook: sample k's collisions after its first kernel step. */
static void record_first_step(so_run *run, void *arg, int64_t k)
{
    const so_record *rec = arg;
    k -= rec->base;  /* the switched mode's samples count from the state's clock */
    if (k < rec->live) return;  /* a sample taken again: the record keeps what was known when it was taken */
    record_contacts(run, rec->m, k, 0, run->s.chi_prev, rec->g_pre_out, rec->jumped_out, rec->impacts_out,
                    rec->closed_out);
    record_gate(rec->integ, run, rec, k);
}

int so_run_record(const so_integrator *integ, double *state, const double *F, const double *Fdot, const double *chi,
                  const double *counts, const double *t_collision, double t0, int64_t N, double *q_out, double *u_out, double *g_out, double *g_pre_out,
                  int8_t *jumped_out, int64_t *impacts_out, int8_t *closed_out, double *since_out,
                  double *count_out)
{
    return so_run_record_gated(integ, state, F, Fdot, chi, counts, t_collision, t0, N, q_out, u_out, g_out, g_pre_out,
                               jumped_out, impacts_out, closed_out, since_out, count_out, NULL, NULL, NULL, NULL);
}

double so_gate_of(const so_integrator *integ, const double *state, int32_t i)
{
    so_state_view s;
    so_bind_state(&s, (double *)state, &integ->d);
    return gate_in_force(integ, &s, i);
}

int so_run_record_gated(const so_integrator *integ, double *state, const double *F, const double *Fdot,
                        const double *chi, const double *counts, const double *t_collision, double t0, int64_t N,
                        double *q_out, double *u_out, double *g_out, double *g_pre_out, int8_t *jumped_out,
                        int64_t *impacts_out, int8_t *closed_out, double *since_out, double *count_out,
                        double *rejected_out, double *rejected_g_out, double *gate_out, int8_t *sync_out)
{
    const so_dims *d = &integ->d;
    const int32_t r = d->r, m = d->m;
    void *work = malloc((size_t)so_work_bytes(d));
    double *stamps = t_collision != NULL ? malloc(sizeof(double) * (size_t)(m > 0 ? m : 1)) : NULL;
    so_record rec = {integ, m, 0, 0, q_out, u_out, g_out, g_pre_out, since_out, count_out,
                     jumped_out, closed_out, impacts_out, rejected_out, rejected_g_out, gate_out, sync_out};
    const so_hook hook = {record_first_step, &rec};
    so_run run;
    int64_t k;
    int32_t i;
    if (work == NULL || (t_collision != NULL && stamps == NULL)) {
        free(work);
        free(stamps);
        return -1;
    }
    so_run_bind(&run, integ, state, work);
    rec.base = integ->mode == SO_MODE_SWITCHED ? sample_index(integ, &run) : 0;
    for (k = 0; k < N; k++) {
        const double *chik = chi + k * m;
        if (stamps != NULL)  /* relative to t_k = t0 + k h, as the observer FMU takes them; negative: none */
            for (i = 0; i < m; i++) {
                const double tc = t_collision[k * m + i];
                stamps[i] = tc >= 0.0 ? tc - (t0 + (double)k * sample_period(integ)) : NAN;
            }
        rec.live = k;
        record_start(&run, &rec, k);
        if (k == N - 1) {
            active_set(integ, &integ->fine, &run.s, chik, run.w.closed, integ->mode);
            record_contacts(&run, m, k, 1, run.w.closed, g_pre_out, jumped_out, impacts_out, closed_out);
            record_gate(integ, &run, &rec, k);
            break;
        }
        sample(integ, &run, F + k * r, Fdot != NULL ? Fdot + k * r : NULL, chik, counts != NULL ? counts + k * m : NULL,
               stamps, &hook, k);
    }
    free(work);
    free(stamps);
    return 0;
}

void so_active_set(const so_integrator *integ, const double *state, const double *chi, double *out)
{
    so_state_view s;
    so_bind_state(&s, (double *)state, &integ->d);
    active_set(integ, &integ->fine, &s, chi, out, integ->mode);
}

void so_gaps(const so_integrator *integ, const double *q, double *g)
{
    int32_t i;
    for (i = 0; i < integ->d.m; i++) g[i] = so_gap(&integ->fine, &integ->d, integ->c, i, q);
}

int so_project(const so_integrator *integ, double *q, const int32_t *contacts, int32_t nj)
{
    const so_dims *d = &integ->d;
    void *bytes = malloc((size_t)so_work_bytes(d));
    so_work w;
    int32_t a, i, status;
    if (bytes == NULL) return -1;
    so_work_bind(&w, bytes, d);
    for (i = 0; i < d->m; i++) w.rise[i] = so_gap(&integ->fine, d, integ->c, i, q);
    for (a = 0; a < nj; a++) {
        if (contacts[a] < 0 || contacts[a] >= d->m) { free(bytes); return -1; }
        w.jumped[a] = contacts[a];
    }
    status = so_project_contacts(integ, &integ->fine, q, w.rise, nj, &w);
    free(bytes);
    return status;
}
