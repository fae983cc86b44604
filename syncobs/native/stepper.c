/* The Moreau-Jean midpoint stepper of DESIGN §2-§4 and the runs built on it.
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

/* Contacts closed for the step that starts at s: geometric g(q + h/2 u) <= 0, switched chi = 1,
 * compliant g(q) <= 0 (the stop is being compressed). */
static void active_set(const so_integrator *integ, const so_constants *k, const so_state_view *s,
                       const double *chi, double *out)
{
    const so_dims *d = &integ->d;
    const int32_t n = d->n, c = integ->c;
    int32_t i, l;
    for (i = 0; i < d->m; i++) {
        double g;
        if (integ->mode == SO_MODE_SWITCHED) {
            out[i] = chi[i] > 0.5 ? 1.0 : 0.0;
            continue;
        }
        g = k->v.w[i];
        if (integ->mode == SO_MODE_GEOMETRIC)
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

/* One step in place on s; returns the number of active unilateral contacts. target (m, or NULL): the
 * collisions of the step (see so_advance), their contacts closed and their position jump made with the
 * target gap target_i (0 for a counted collision: +INFINITY in the onset encoding). */
static int32_t step(const so_integrator *integ, const so_constants *k, const so_state_view *s, const double *F,
                    const double *chi, const double *target, so_work *w)
{
    const so_dims *d = &integ->d;
    const int32_t n = d->n, r = d->r, m = d->m, p = d->p, c = integ->c;
    const double h = k->h;
    const so_constant_view *v = &k->v;
    const double t_start = s->clock[0] * integ->fine.h;
    int32_t i, j, l, nact = 0, n_normal, edges = 0;

    s->clock[0] += k == &integ->fine ? 1.0 : (double)integ->substeps;  /* the time in kernel steps of the fine set */
    /* contacts closed and rising edges (collisions) at t_k */
    active_set(integ, k, s, chi, w->closed);
    for (i = 0; i < m; i++) {
        const int forced = target != NULL && !isnan(target[i]);
        if (forced) w->closed[i] = 1.0;
        if (integ->mode == SO_MODE_COMPLIANT) {
            w->rise[i] = NAN;  /* the stop's onsets are located after the step (compliant_onsets) */
            continue;
        }
        if (w->closed[i] > 0.5 && (s->chi_prev[i] < 0.5 || forced)) {
            w->rise[i] = forced && isfinite(target[i]) ? target[i] : 0.0;
            w->stamped[i] = forced && isfinite(target[i]) ? 1.0 : 0.0;
            s->impacts[i] += 1.0;
            if (!forced && s->count_seen[i] >= 0.0) s->count_seen[i] += 1.0;  /* the counter will count it too */
            s->onset_time[i] = onset_time(integ, k, s, i, t_start);
            edges++;
        } else {
            w->rise[i] = NAN;
        }
        s->chi_prev[i] = w->closed[i];
    }
    if (edges > 0 && integ->mode == SO_MODE_SWITCHED) {
        const int32_t nj = so_position_jump(integ, k, s->q, s->u, w);
        for (i = 0; i < m; i++)
            if (!isnan(w->rise[i])) {
                s->g_pre[i] = w->rise[i];
                s->jumped[i] = 0.0;
            }
        for (j = 0; j < nj; j++) s->jumped[w->jumped[j]] = 1.0;
    }

    /* free flight: u_f = M~^-1 ((M - h/2 C) u + h (B F - K q_M)) */
    for (l = 0; l < n; l++) w->qm[l] = s->q[l] + 0.5 * h * s->u[l];
    for (l = 0; l < n; l++) {
        const double *au = v->A_u + l * n, *aq = v->A_q + l * n, *af = v->A_F + l * r;
        double acc = 0.0;
        for (j = 0; j < n; j++) acc += au[j] * s->u[j] - aq[j] * w->qm[j];
        for (j = 0; j < r; j++) acc += af[j] * F[j];
        w->uf[l] = acc;
    }
    so_contact_velocities(k, d, c, s->u, w->gam_k);
    if (integ->mode == SO_MODE_COMPLIANT)
        so_compliant_stops(k, d, c, w->qm, w->gam_k, w->b, w->uf);

    /* the contact problem on the closed normal contacts and the friction contacts */
    so_contact_velocities(k, d, c, w->uf, w->gam_f);
    if (integ->mode != SO_MODE_COMPLIANT)
        for (i = 0; i < m; i++)
            if (w->closed[i] > 0.5) {
                so_newton_impact_row(k, i, w->gam_k[i], w->gam_f[i], w->y0 + nact, w->lo + nact, w->hi + nact);
                w->idx[nact++] = i;
            }
    n_normal = nact;
    for (j = 0; j < p; j++)
        if (so_coulomb_row(k, j, w->gam_f[m + j], w->y0 + nact, w->lo + nact, w->hi + nact)) w->idx[nact++] = m + j;
    if (nact > 0) {
        int32_t a;
        for (a = 0; a < nact; a++) w->P[a] = 0.0;
        if (so_pgs(v->G, c, w->idx, nact, w->y0, w->lo, w->hi, w->P, k->tol, k->alpha, integ->max_iter)
            > integ->max_iter)
            *s->unconverged += 1.0;
        for (a = 0; a < nact; a++) {
            const int32_t col = w->idx[a];
            for (l = 0; l < n; l++) w->uf[l] += v->MinvH[l * c + col] * w->P[a];
        }
    }
    if (integ->mode == SO_MODE_COMPLIANT)
        for (i = 0; i < m; i++) w->z[i] = so_gap(k, d, c, i, s->q);  /* g(q_k), for the onsets below */
    for (l = 0; l < n; l++) {
        s->u[l] = w->uf[l];
        s->q[l] = w->qm[l] + 0.5 * h * w->uf[l];
    }
    if (integ->mode == SO_MODE_COMPLIANT)
        compliant_onsets(integ, k, s, w->z, t_start);
    return n_normal;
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

/* F at the midpoint of a kernel step that starts `offset` after the sample's t_k (F + Fdot (offset + hk/2)). */
static const double *midpoint_force(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                                    double offset, double hk)
{
    int32_t j;
    if (Fdot == NULL) return F;
    for (j = 0; j < integ->d.r; j++) run->w.Fm[j] = F[j] + Fdot[j] * (offset + 0.5 * hk);
    return run->w.Fm;
}

/* One sample of the coarse set, kept if stays_open, else undone. */
static int coarse_sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                         const double *chi, const double *target)
{
    memcpy(run->w.saved, run->state, sizeof(double) * (size_t)run->state_size);
    step(integ, &integ->coarse, &run->s, midpoint_force(integ, run, F, Fdot, 0.0, integ->coarse.h), chi, target,
         &run->w);
    if (stays_open(integ, &integ->coarse, &run->s, &run->saved)) return 1;
    memcpy(run->state, run->w.saved, sizeof(double) * (size_t)run->state_size);
    return 0;
}

/* The kernel steps of one sample: one coarse step while the stops stay open, else substeps fine steps;
 * the collision targets (m or NULL) act on its first step. `each`, if given, is called after the first
 * fine step (the records take the contacts there). */
static void sample_steps(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                         const double *chi, const double *target, void (*each)(so_run *, void *), void *arg)
{
    const double hk = integ->fine.h;
    int32_t s;
    if (integ->has_coarse && coarse_sample(integ, run, F, Fdot, chi, target)) {
        if (each != NULL) each(run, arg);
        return;
    }
    for (s = 0; s < integ->substeps; s++) {
        step(integ, &integ->fine, &run->s, midpoint_force(integ, run, F, Fdot, s * hk, hk), chi,
             s == 0 ? target : NULL, &run->w);
        if (s == 0 && each != NULL) each(run, arg);
    }
}

/* Which time stamps (relative to t_k) are new this sample: a more recent onset than the last one seen
 * (whose age s->stamp_age keeps, -1 before one), at most two samples old (an onset located just before
 * the start of the sample it belongs to). Marks them in w->retaken, returns whether any is new. */
static int new_stamps(const so_integrator *integ, so_run *run, const double *stamps)
{
    const double P = sample_period(integ);
    int32_t i;
    int any = 0;
    for (i = 0; i < integ->d.m; i++) {
        const double age = stamps != NULL && !isnan(stamps[i]) ? -stamps[i] : -1.0;
        const double last = run->s.stamp_age[i];
        run->w.retaken[i] = 0.0;
        if (age >= 0.0 && (last < 0.0 || age < last + P * (1.0 - 1e-9))) {
            if (integ->mode == SO_MODE_SWITCHED && run->s.back_valid[0] > 0.5 && age < 2.0 * P) {
                run->w.retaken[i] = 1.0;
                any = 1;
            }
        }
        run->s.stamp_age[i] = age >= 0.0 ? age : last;
    }
    return any;
}

/* A time-stamped collision reported at t_k happened during the last sample [t_{k-1}, t_k] (or just before
 * it): take that sample again from its start with the contact closed and the position jump made onto the
 * gap the real system had at t_{k-1}, gamma(u_{k-1}) (t_{k-1} - t_c) (it reaches the stop at t_c). The
 * stamps made new by new_stamps (w->retaken). */
static void take_again(const so_integrator *integ, so_run *run, const double *stamps)
{
    const so_dims *d = &integ->d;
    const double P = sample_period(integ);
    double *target = run->w.again;
    int32_t i;
    memcpy(run->state, run->s.back_core, sizeof(double) * (size_t)so_dim(SO_CORE, d));
    for (i = 0; i < d->m; i++) {
        target[i] = run->s.back_target[i] > 0.5 ? INFINITY : NAN;  /* the sample's counted collisions */
        if (run->w.retaken[i] > 0.5) {
            const double gam = so_contact_velocity(&integ->fine, d, integ->c, i, run->s.u);
            target[i] = -gam * (P + stamps[i]);
        }
    }
    memcpy(run->w.saved_counts, run->s.count_seen, sizeof(double) * (size_t)d->m);  /* its edges are counted */
    sample_steps(integ, run, run->s.back_F, run->s.back_Fdot, run->s.back_chi, target, NULL, NULL);
    memcpy(run->s.count_seen, run->w.saved_counts, sizeof(double) * (size_t)d->m);
}

/* The collisions a counter reports at t_k (counts, m, or NULL): where it rose above what the observer
 * has seen (its own edges included), a collision for this sample, closed and jumped at t_k (target
 * +INFINITY; NaN elsewhere); a contact whose collision was just placed by take_again is not taken twice.
 * The first value only sets the counter's origin. Returns whether any target is set. */
static int counted_targets(const so_integrator *integ, so_run *run, const double *counts, const double *retaken,
                           double *target)
{
    int32_t i;
    int any = 0;
    for (i = 0; i < integ->d.m; i++) {
        target[i] = NAN;
        if (counts == NULL) continue;
        if (run->s.count_seen[i] >= 0.0 && counts[i] > run->s.count_seen[i] && !(retaken[i] > 0.5)) {
            target[i] = INFINITY;
            any = 1;
        }
        run->s.count_seen[i] = counts[i];
    }
    return any;
}

/* Whether time stamps come (one has been seen, or comes now): only then can a sample be taken again, so
 * only then is it remembered. */
static int stamps_flowing(const so_integrator *integ, const so_run *run, const double *stamps)
{
    int32_t i;
    if (stamps == NULL) return 0;
    for (i = 0; i < integ->d.m; i++)
        if (run->s.stamp_age[i] >= 0.0) return 1;
    return 0;
}

/* Remember the sample about to be taken (the observer only), for take_again. */
static void keep_back(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                      const double *chi, const double *target)
{
    const so_dims *d = &integ->d;
    int32_t j;
    if (integ->mode != SO_MODE_SWITCHED) return;
    memcpy(run->s.back_core, run->state, sizeof(double) * (size_t)so_dim(SO_CORE, d));
    for (j = 0; j < d->r; j++) {
        run->s.back_F[j] = F[j];
        run->s.back_Fdot[j] = Fdot != NULL ? Fdot[j] : 0.0;
    }
    for (j = 0; j < d->m; j++) {
        run->s.back_chi[j] = chi[j];
        run->s.back_target[j] = isinf(target[j]) ? 1.0 : 0.0;  /* finite in the state: 1 a counted collision */
    }
    run->s.back_valid[0] = 1.0;
}

/* One sample with its collision inputs (see so_advance): the last sample again first for time-stamped
 * ones, then the counted ones at t_k. */
static void sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot,
                   const double *chi, const double *counts, const double *stamps, void (*each)(so_run *, void *),
                   void *arg)
{
    double *target = run->w.target;
    int forced;
    const int again = new_stamps(integ, run, stamps);
    if (again) take_again(integ, run, stamps);
    forced = counted_targets(integ, run, counts, run->w.retaken, target);
    if (stamps_flowing(integ, run, stamps)) keep_back(integ, run, F, Fdot, chi, target);
    sample_steps(integ, run, F, Fdot, chi, forced ? target : NULL, each, arg);
}

void so_advance(const so_integrator *integ, double *state, const double *F, const double *Fdot, const double *chi,
                const double *counts, const double *stamps, int64_t nsamples, void *work)
{
    so_run run;
    int64_t k;
    int32_t j;
    so_run_bind(&run, integ, state, work);
    run.w.stamp_age = stamps != NULL ? run.s.stamp_age : NULL;
    for (k = 0; k < nsamples; k++) {
        const double *Fk = F;
        if (Fdot != NULL && k > 0) {  /* F at the sample's start: F + Fdot k h */
            for (j = 0; j < integ->d.r; j++) run.w.Fs[j] = F[j] + Fdot[j] * ((double)k * sample_period(integ));
            Fk = run.w.Fs;
        }
        sample(integ, &run, Fk, Fdot, chi, counts, k == 0 ? stamps : NULL, NULL, NULL);
    }
}

void so_run_sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot, const double *chi,
                   const double *counts, const double *stamps)
{
    run->w.stamp_age = stamps != NULL ? run->s.stamp_age : NULL;
    sample(integ, run, F, Fdot, chi, counts, stamps, NULL, NULL);
}

/* Sample k of the outputs is the state at t_k: q, u (N x n), g(q) (N x m); g_pre (NaN before the
 * first collision) and jumped held after the edge at t_k, the impact count and the contacts closed at
 * t_k (N x m). F[k] and chi[k] are held over [t_k, t_k+1]; at the last sample no step is taken (its
 * edge is counted, no jump made). */
static void record_sample(const so_integrator *integ, const so_run *run, int64_t k, double *q_out, double *u_out,
                          double *g_out)
{
    const so_dims *d = &integ->d;
    int32_t i;
    for (i = 0; i < d->n; i++) {
        q_out[k * d->n + i] = run->s.q[i];
        u_out[k * d->n + i] = run->s.u[i];
    }
    for (i = 0; i < d->m; i++) g_out[k * d->m + i] = so_gap(&integ->fine, d, integ->c, i, run->s.q);
}

static void record_contacts(const so_run *run, int32_t m, int64_t k, int32_t edge_at_end, const double *closed,
                            double *g_pre_out, int8_t *jumped_out, int64_t *impacts_out, int8_t *closed_out)
{
    int32_t i;
    for (i = 0; i < m; i++) {
        const int64_t impacts = (int64_t)run->s.impacts[i] + (edge_at_end && closed[i] > 0.5
                                                             && run->s.chi_prev[i] < 0.5);
        closed_out[k * m + i] = (int8_t)(closed[i] > 0.5);
        impacts_out[k * m + i] = impacts;
        g_pre_out[k * m + i] = run->s.impacts[i] > 0.0 ? run->s.g_pre[i] : NAN;
        jumped_out[k * m + i] = (int8_t)(run->s.jumped[i] > 0.5);
    }
}

typedef struct {
    int64_t k;
    int32_t m;
    double *g_pre_out;
    int8_t *jumped_out, *closed_out;
    int64_t *impacts_out;
} so_contact_record;

static void record_first_step(so_run *run, void *arg)
{
    const so_contact_record *rec = arg;
    record_contacts(run, rec->m, rec->k, 0, run->s.chi_prev, rec->g_pre_out, rec->jumped_out, rec->impacts_out,
                    rec->closed_out);
}

int so_run_record(const so_integrator *integ, double *state, const double *F, const double *Fdot, const double *chi,
                  const double *counts, const double *t_collision, double t0, int64_t N, double *q_out, double *u_out, double *g_out, double *g_pre_out,
                  int8_t *jumped_out, int64_t *impacts_out, int8_t *closed_out, double *since_out,
                  double *count_out)
{
    const so_dims *d = &integ->d;
    const int32_t r = d->r, m = d->m;
    void *work = malloc((size_t)so_work_bytes(d));
    double *stamps = t_collision != NULL ? malloc(sizeof(double) * (size_t)(m > 0 ? m : 1)) : NULL;
    so_contact_record rec = {0, m, g_pre_out, jumped_out, closed_out, impacts_out};
    so_run run;
    int64_t k;
    int32_t i;
    if (work == NULL || (t_collision != NULL && stamps == NULL)) {
        free(work);
        free(stamps);
        return -1;
    }
    so_run_bind(&run, integ, state, work);
    run.w.stamp_age = stamps != NULL ? run.s.stamp_age : NULL;
    for (k = 0; k < N; k++) {
        const double *chik = chi + k * m;
        if (stamps != NULL)  /* relative to t_k = t0 + k h, as the observer FMU takes them; negative: none */
            for (i = 0; i < m; i++) {
                const double tc = t_collision[k * m + i];
                stamps[i] = tc >= 0.0 ? tc - (t0 + (double)k * sample_period(integ)) : NAN;
            }
        record_sample(integ, &run, k, q_out, u_out, g_out);
        if (since_out != NULL)
            for (i = 0; i < m; i++) {
                since_out[k * m + i] = run.s.onset_time[i];
                count_out[k * m + i] = run.s.impacts[i];
            }
        if (k == N - 1) {
            active_set(integ, &integ->fine, &run.s, chik, run.w.closed);
            record_contacts(&run, m, k, 1, run.w.closed, g_pre_out, jumped_out, impacts_out, closed_out);
            break;
        }
        rec.k = k;
        sample(integ, &run, F + k * r, Fdot != NULL ? Fdot + k * r : NULL, chik, counts != NULL ? counts + k * m : NULL,
               stamps, record_first_step, &rec);
    }
    free(work);
    free(stamps);
    return 0;
}

void so_active_set(const so_integrator *integ, const double *state, const double *chi, double *out)
{
    so_state_view s;
    so_bind_state(&s, (double *)state, &integ->d);
    active_set(integ, &integ->fine, &s, chi, out);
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
