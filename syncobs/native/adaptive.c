/* The adaptive observer of docs/design.md §11: model parameters theta updated from the pre-impact gap.
 *
 * At a detected collision the real system is on its contact surface and the adapted slave is at
 * g_pre; the innovation is the gap the real system is expected to have at the detection (0 for a collision
 * its time stamp placed, h gamma / 2 for one applied at a sample's start) minus g_pre. One perturbed slave per
 * parameter (theta + delta_j e_j, the same inputs, jumps included) gives the sensitivities J = d g_pre / d theta
 * by finite differences; an extended Kalman (recursive Gauss-Newton) update moves the prior-whitened coordinates
 * z of theta = theta_0 + diag(prior) T z:
 *
 *   s = Jz P Jz^T + R,  z <- z - P Jz^T innovation / s,  P <- Joseph form, then forgotten (forget()),
 *
 * with R = sigma_g^2 estimated from the innovations (Sage-Husa), floored by the sampling's timing error
 * (h gamma)^2 / 12 plus noise_floor^2. Every slave jumps at every detected collision (the options should
 * set a jump tolerance of 0), so the finite differences see the same discrete decisions. After an update
 * every slave gets the matrices of its new theta (so_scale_model, so_integrator_new); the states carry on.
 *
 * The DAQ's force chain: a first-order high-pass of pole a = exp(-2 pi f_a h) inverted with the pole
 * b of the corner f_b it was believed to have gives F_m = F (1 - b/z) / (1 - a/z); each slave takes
 * F = F_m (1 - a'/z) / (1 - b/z) with a' from its force_highpass theta (f_a = theta f_b), from rest.
 *
 * The model-misfit test: within the model class the innovation's variance is at most the predicted
 * Jz P Jz^T + R_0, R_0 = the timing floor plus noise_floor^2 (what no parameter explains). The normalized
 * innovation squared nu^2 / (Jz P Jz^T + R_0) of each collision after the warm-up (capped at gate^2, so that
 * one outlier does not decide) is averaged over the last W collisions; from the 2W-th on (the first W let a
 * wrong initial state synchronize and the estimate settle), above the upper end of the
 * chi-square band, chi^2_{W, 1-alpha} / W, the collisions are not explained by any theta of the class: theta
 * is still the best fit, but its sigma is not a confidence. Once raised, the verdict stays (a misfit shows
 * where the operating point reaches what the class lacks, and it is no less there when the motion moves
 * elsewhere). sigma_g (estimated from the same innovations) rises with it; the test is what says so. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

#define M_PI_SO 3.14159265358979323846

typedef struct {
    const char *name, *unit, *display_unit, *description;
    double nominal, display_scale, prior_std, additive, lo, hi;
} so_theta_entry;

#define SO_THETA_ENTRY(name, nominal, unit, scale, display_unit, prior_std, additive, lo, hi, description) \
    {#name, unit, display_unit, description, nominal, scale, prior_std, additive, lo, hi},
static const so_theta_entry theta_table[SO_THETA_COUNT] = {SO_THETA_TABLE(SO_THETA_ENTRY)};
#undef SO_THETA_ENTRY

const char *so_theta_name(int32_t i) { return i >= 0 && i < SO_THETA_COUNT ? theta_table[i].name : NULL; }

const char *so_theta_text(int32_t i, const char *key)
{
    if (i < 0 || i >= SO_THETA_COUNT || key == NULL) return NULL;
    if (strcmp(key, "unit") == 0) return theta_table[i].unit;
    if (strcmp(key, "display_unit") == 0) return theta_table[i].display_unit;
    if (strcmp(key, "description") == 0) return theta_table[i].description;
    return NULL;
}

double so_theta_value(int32_t i, const char *key)
{
    if (i < 0 || i >= SO_THETA_COUNT || key == NULL) return NAN;
    if (strcmp(key, "nominal") == 0) return theta_table[i].nominal;
    if (strcmp(key, "display_scale") == 0) return theta_table[i].display_scale;
    if (strcmp(key, "prior_std") == 0) return theta_table[i].prior_std;
    if (strcmp(key, "additive") == 0) return theta_table[i].additive;
    if (strcmp(key, "lo") == 0) return theta_table[i].lo;
    if (strcmp(key, "hi") == 0) return theta_table[i].hi;
    return NAN;
}

void so_theta_nominal(double *theta)
{
    int32_t i;
    for (i = 0; i < SO_THETA_COUNT; i++) theta[i] = theta_table[i].nominal;
}

void so_scale_model(const so_dims *d, const double *model, const double *theta, double *out)
{
    const int64_t size = so_layout_size(SO_LAYOUT_MODEL, d);
    so_model_view v;
    int32_t i, j;
    memcpy(out, model, sizeof(double) * (size_t)size);
    so_bind_model(&v, out, d);
    for (i = 0; i < d->n; i++)
        for (j = 0; j < d->n; j++) {
            v.M[i * d->n + j] *= theta[SO_THETA_mass];
            v.C[i * d->n + j] *= theta[SO_THETA_damping];
            v.K[i * d->n + j] *= theta[SO_THETA_stiffness] * (i != j ? theta[SO_THETA_coupling_stiffness] : 1.0);
        }
    for (i = 0; i < d->n * d->r; i++) v.B[i] *= theta[SO_THETA_force_gain];
    for (i = 0; i < d->m; i++) {
        v.w[i] += theta[SO_THETA_stop_offset];
        v.restitution[i] = fmin(fmax(v.restitution[i] * theta[SO_THETA_restitution], 0.0), 1.0);
    }
    for (j = 0; j < d->p; j++) {
        v.mu[j] *= theta[SO_THETA_friction];
        v.lambda_N[j] *= theta[SO_THETA_mass];
    }
}

typedef struct {
    int64_t capacity, *count;
    double *t, *g, *J, *theta, *theta_std, *sigma;
    int32_t *contact;
    int8_t *accepted;
    double *statistic;           /* NULL unless so_adaptive_log_misfit_to */
    int8_t *misfit;
} so_adaptive_log;

struct so_adaptive {
    so_dims d;
    int32_t np, nd, ns;          /* parameters, directions, slaves (1 + np) */
    int32_t params[SO_THETA_COUNT];
    double *nominal, *options, *scaled; /* model blocks: as given, scratch; the options block */
    so_adaptive_view set;
    double *settings;
    double *prior, *step, *lo, *hi; /* np each */
    double *T;                   /* np x nd: theta = theta_0 + T z (prior folded in) */
    double *z, *P, *theta, *std; /* nd, nd x nd, np, np (sqrt diag(T P T^T), kept with P) */
    double R, t0, h, pole_inverse; /* pole_inverse: b, of the corner the DAQ inverted with */
    int64_t k;                   /* samples done: t = t0 + k h */
    so_integrator **integ;       /* ns */
    double **state;              /* ns */
    char *runs;                  /* ns so_runs (so_run_bytes() each): the states bound to the shared work */
    double *pole;                /* ns: the force correction's pole a' of each slave */
    void *work;
    double *u_before, *impacts_before, *J, *Jz, *PJ, *A, *tmp, *Fk, *stamps; /* scratch */
    double *fx, *fy;             /* ns x r: the force correction's last input and output per slave */
    int32_t window;              /* W: collisions in the misfit test */
    double *nis;                 /* W: the last normalized innovations squared (a ring) */
    int64_t nis_count;           /* collisions in it so far (the ring position is nis_count mod W) */
    int32_t misfit_seen;         /* the test was raised at a collision so far */
    so_adaptive_log log;
    char error[256];             /* so_adaptive_error: the latest failure's message */
};

static void *zeros(size_t count, size_t size) { return calloc(count > 0 ? count : 1, size); }

void so_adaptive_free(so_adaptive *a)
{
    int32_t s;
    if (a == NULL) return;
    if (a->integ != NULL)
        for (s = 0; s < a->ns; s++) so_integrator_free(a->integ[s]);
    if (a->state != NULL)
        for (s = 0; s < a->ns; s++) free(a->state[s]);
    free(a->integ); free(a->state); free(a->work); free(a->runs); free(a->pole);
    free(a->nominal); free(a->options); free(a->scaled); free(a->settings);
    free(a->prior); free(a->step); free(a->lo); free(a->hi); free(a->T); free(a->z); free(a->P); free(a->theta); free(a->std);
    free(a->u_before); free(a->impacts_before); free(a->J); free(a->Jz); free(a->PJ); free(a->A); free(a->tmp);
    free(a->Fk); free(a->stamps); free(a->fx); free(a->fy); free(a->nis);
    free(a);
}

static so_run *slave_run(so_adaptive *a, int32_t s) { return (so_run *)(a->runs + (size_t)s * so_run_bytes()); }

/* The full SO_THETA_COUNT vector of slave s: theta, plus delta_j on parameter j for perturbed slave j + 1. */
static void full_theta(const so_adaptive *a, int32_t s, double *full)
{
    int32_t i;
    so_theta_nominal(full);
    for (i = 0; i < a->np; i++) full[a->params[i]] = a->theta[i] + (s == i + 1 ? a->step[i] : 0.0);
}

/* Slave s with the matrices of its theta (a new integrator; the state carries on). */
static int retune(so_adaptive *a, int32_t s, char *err, size_t errlen)
{
    double full[SO_THETA_COUNT];
    so_integrator *integ;
    full_theta(a, s, full);
    so_scale_model(&a->d, a->nominal, full, a->scaled);
    integ = so_integrator_new(&a->d, a->scaled, a->options, err, errlen);
    if (integ == NULL) return -1;
    so_integrator_free(a->integ[s]);
    a->integ[s] = integ;
    a->pole[s] = exp(-2.0 * M_PI_SO * full[SO_THETA_force_highpass] * *a->set.force_highpass_inverse * a->h);
    return 0;
}

/* theta = clip(theta_0 + T z) */
static void theta_of_z(so_adaptive *a)
{
    int32_t i, j;
    for (i = 0; i < a->np; i++) {
        double v = theta_table[a->params[i]].nominal;
        for (j = 0; j < a->nd; j++) v += a->T[i * a->nd + j] * a->z[j];
        a->theta[i] = fmin(fmax(v, a->lo[i]), a->hi[i]);
    }
}

/* std = sqrt(diag(T P T^T)), after P changed */
static void std_of_P(so_adaptive *a)
{
    int32_t i, j, l;
    for (i = 0; i < a->np; i++) {
        double v = 0.0;
        for (j = 0; j < a->nd; j++) {
            double tp = 0.0;
            for (l = 0; l < a->nd; l++) tp += a->T[i * a->nd + l] * a->P[l * a->nd + j];
            v += tp * a->T[i * a->nd + j];
        }
        a->std[i] = sqrt(fmax(v, 0.0));
    }
}

void so_adaptive_estimate(const so_adaptive *a, double *theta, double *theta_std, double *gap_noise)
{
    if (theta != NULL) memcpy(theta, a->theta, sizeof(double) * (size_t)a->np);
    if (theta_std != NULL) memcpy(theta_std, a->std, sizeof(double) * (size_t)a->np);
    if (gap_noise != NULL) *gap_noise = sqrt(a->R);
}

so_adaptive *so_adaptive_new(const so_dims *d, const double *model, const double *options, const double *settings,
                             int32_t np, const int32_t *params, const double *prior, int32_t nd, const double *T,
                             const double *q0, const double *u0, double t0, char *err, size_t errlen)
{
    const int64_t msize = so_layout_size(SO_LAYOUT_MODEL, d), osize = so_layout_size(SO_LAYOUT_OPTIONS, d);
    const int64_t ssize = so_layout_size(SO_LAYOUT_ADAPTIVE, d), state_size = so_state_size(d);
    so_adaptive *a;
    so_option_view ov;
    so_model_view mv;
    double eps_max = 0.0;
    int32_t i, j, s;
    if (np < 1 || np > SO_THETA_COUNT || (T != NULL && (nd < 1 || nd > np))) {
        so_message(err, errlen, "%d parameters and %d directions: need 1 <= directions <= parameters <= %d", np, nd,
                   SO_THETA_COUNT);
        return NULL;
    }
    a = calloc(1, sizeof(*a));
    if (a == NULL) { so_message(err, errlen, "out of memory"); return NULL; }
    a->d = *d;
    a->np = np;
    a->nd = T != NULL ? nd : np;
    a->ns = np + 1;
    a->nominal = zeros((size_t)msize, sizeof(double));
    a->scaled = zeros((size_t)msize, sizeof(double));
    a->options = zeros((size_t)osize, sizeof(double));
    a->settings = zeros((size_t)ssize, sizeof(double));
    a->prior = zeros((size_t)np, sizeof(double));
    a->step = zeros((size_t)np, sizeof(double));
    a->lo = zeros((size_t)np, sizeof(double));
    a->hi = zeros((size_t)np, sizeof(double));
    a->T = zeros((size_t)np * a->nd, sizeof(double));
    a->z = zeros((size_t)a->nd, sizeof(double));
    a->P = zeros((size_t)a->nd * a->nd, sizeof(double));
    a->theta = zeros((size_t)np, sizeof(double));
    a->std = zeros((size_t)np, sizeof(double));
    a->integ = zeros((size_t)a->ns, sizeof(so_integrator *));
    a->state = zeros((size_t)a->ns, sizeof(double *));
    a->work = zeros((size_t)so_work_bytes(d), 1);
    a->runs = zeros((size_t)a->ns, so_run_bytes());
    a->pole = zeros((size_t)a->ns, sizeof(double));
    a->u_before = zeros((size_t)d->n, sizeof(double));
    a->impacts_before = zeros((size_t)d->m, sizeof(double));
    a->J = zeros((size_t)np, sizeof(double));
    a->Jz = zeros((size_t)a->nd, sizeof(double));
    a->PJ = zeros((size_t)a->nd, sizeof(double));
    a->A = zeros((size_t)a->nd * a->nd, sizeof(double));
    a->tmp = zeros((size_t)a->nd * (a->nd + 1), sizeof(double));
    a->Fk = zeros((size_t)d->r, sizeof(double));
    a->fx = zeros((size_t)a->ns * (size_t)d->r, sizeof(double));
    a->fy = zeros((size_t)a->ns * (size_t)d->r, sizeof(double));
    a->stamps = zeros((size_t)d->m, sizeof(double));
    if (!a->nominal || !a->scaled || !a->options || !a->settings || !a->prior || !a->step || !a->lo || !a->hi
        || !a->T || !a->z || !a->P || !a->theta || !a->std || !a->integ || !a->state || !a->work || !a->runs || !a->pole || !a->u_before
        || !a->impacts_before || !a->J || !a->Jz || !a->PJ || !a->A || !a->tmp || !a->Fk || !a->stamps || !a->fx || !a->fy) {
        so_message(err, errlen, "out of memory");
        goto fail;
    }
    memcpy(a->nominal, model, sizeof(double) * (size_t)msize);
    memcpy(a->options, options, sizeof(double) * (size_t)osize);
    memcpy(a->settings, settings, sizeof(double) * (size_t)ssize);
    so_bind_adaptive(&a->set, a->settings, d);
    so_bind_options(&ov, a->options, d);
    so_bind_model(&mv, a->nominal, d);
    if (*ov.mode != SO_MODE_SWITCHED) { so_message(err, errlen, "the adaptive observer is a switched slave"); goto fail; }
    if (so_check_settings(SO_LAYOUT_ADAPTIVE, d, a->settings, err, errlen) != SO_FAULT_NONE) goto fail;
    a->window = (int32_t)*a->set.misfit_window;
    a->nis = zeros((size_t)a->window, sizeof(double));
    if (a->nis == NULL) { so_message(err, errlen, "out of memory"); goto fail; }
    for (i = 0; i < d->m; i++) eps_max = fmax(eps_max, mv.restitution[i]);
    for (i = 0; i < np; i++) {
        const int32_t q = params[i];
        if (q < 0 || q >= SO_THETA_COUNT || !(prior[i] > 0.0) || !isfinite(prior[i])) {
            so_message(err, errlen, "parameter %d: index %d or prior sigma %g out of range", i + 1, q, prior[i]);
            goto fail;
        }
        for (j = 0; j < i; j++)
            if (params[j] == q) { so_message(err, errlen, "parameter %s named twice", theta_table[q].name); goto fail; }
        if (q == SO_THETA_force_highpass && !(*a->set.force_highpass_inverse > 0.0)) {
            so_message(err, errlen, "force_highpass needs the corner the force high-pass was inverted with (> 0 Hz)");
            goto fail;
        }
        a->params[i] = q;
        a->prior[i] = prior[i];
        a->step[i] = *a->set.fd_fraction * prior[i];
        a->lo[i] = theta_table[q].lo;
        a->hi[i] = q == SO_THETA_restitution && eps_max > 0.0 ? 1.0 / eps_max : theta_table[q].hi;
        for (j = 0; j < a->nd; j++) a->T[i * a->nd + j] = prior[i] * (T != NULL ? T[i * nd + j] : (double)(i == j));
    }
    for (j = 0; j < a->nd; j++) a->P[j * a->nd + j] = 1.0;
    a->R = *a->set.gap_noise * *a->set.gap_noise;
    a->t0 = t0;
    a->h = *ov.h;
    a->pole_inverse = exp(-2.0 * M_PI_SO * *a->set.force_highpass_inverse * a->h);
    theta_of_z(a);
    std_of_P(a);
    for (s = 0; s < a->ns; s++) {
        so_state_view sv;
        a->state[s] = zeros((size_t)state_size, sizeof(double));
        if (a->state[s] == NULL) { so_message(err, errlen, "out of memory"); goto fail; }
        so_bind_state(&sv, a->state[s], d);
        for (i = 0; i < d->n; i++) {
            sv.q[i] = q0 != NULL ? q0[i] : 0.0;
            sv.u[i] = u0 != NULL ? u0[i] : 0.0;
        }
        for (i = 0; i < d->m; i++) sv.onset_time[i] = sv.count_seen[i] = sv.stamp_time[i] = -1.0;
        if (retune(a, s, err, errlen) != 0) goto fail;
        so_run_bind(slave_run(a, s), a->integ[s], a->state[s], a->work);
    }
    return a;
fail:
    so_adaptive_free(a);
    return NULL;
}

double *so_adaptive_state(so_adaptive *a) { return a->state[0]; }
void so_adaptive_gaps(const so_adaptive *a, const double *q, double *g) { so_gaps(a->integ[0], q, g); }
int64_t so_adaptive_state_size(const so_adaptive *a) { return so_state_size(&a->d); }

void so_adaptive_log_to(so_adaptive *a, int64_t capacity, double *t, int32_t *contact, double *g, double *J,
                        double *theta, double *theta_std, double *sigma, int8_t *accepted, int64_t *count)
{
    so_adaptive_log log = {capacity, count, t, g, J, theta, theta_std, sigma, contact, accepted, NULL, NULL};
    a->log = log;
    if (count != NULL) *count = 0;
}

void so_adaptive_log_misfit_to(so_adaptive *a, double *statistic, int8_t *misfit)
{
    a->log.statistic = statistic;
    a->log.misfit = misfit;
}

double so_chi2_upper(double k, double z)
{
    const double c = 2.0 / (9.0 * k), b = 1.0 - c + z * sqrt(c);
    return k * b * b * b;
}

/* The mean of the misfit window (of the collisions so far while fewer than W). */
static double window_mean(const so_adaptive *a)
{
    const int64_t n = a->nis_count < a->window ? a->nis_count : a->window;
    double sum = 0.0;
    int64_t l;
    for (l = 0; l < n; l++) sum += a->nis[l];
    return n > 0 ? sum / (double)n : 0.0;
}

static double misfit_band(const so_adaptive *a)
{
    return so_chi2_upper((double)a->window, *a->set.misfit_z) / (double)a->window;
}

int32_t so_adaptive_misfit(const so_adaptive *a, double *statistic, double *band)
{
    if (statistic != NULL) *statistic = window_mean(a);
    if (band != NULL) *band = misfit_band(a);
    return a->misfit_seen;
}

/* Stabilized forgetting (Kulhavy & Zarrop): the posterior raised to lambda times the prior to 1 - lambda. In the
 * prior-whitened z (prior N(0, I)) the information of the collisions so far decays by lambda and the prior's is
 * restored in its place: P^-1 <- lambda P^-1 + (1 - lambda) I and P^-1 z <- lambda P^-1 z, i.e. with
 * A = lambda I + (1 - lambda) P, P <- A^-1 P and z <- lambda A^-1 z. P never exceeds the prior and a direction
 * the collisions do not determine returns to it (no wind-up, no drift); about the last 1 / (1 - lambda)
 * collisions count. */
static void forget(so_adaptive *a)
{
    const int32_t nd = a->nd, w = nd + 1;
    const double lambda = *a->set.forgetting;
    int32_t l, c;
    for (l = 0; l < nd; l++) {
        for (c = 0; c < nd; c++) {
            a->A[l * nd + c] = (1.0 - lambda) * a->P[l * nd + c] + (l == c ? lambda : 0.0);
            a->tmp[l * w + c] = a->P[l * nd + c];
        }
        a->tmp[l * w + nd] = lambda * a->z[l];
    }
    if (so_lu_solve(nd, a->A, a->tmp, w) != 0) return;  /* A is positive definite */
    for (l = 0; l < nd; l++) {
        for (c = 0; c < nd; c++) a->P[l * nd + c] = 0.5 * (a->tmp[l * w + c] + a->tmp[c * w + l]);
        a->z[l] = a->tmp[l * w + nd];
    }
}

/* The update of one collision at contact i, detected in the sample that starts at t; returns whether
 * theta moved. */
static int collision(so_adaptive *a, int32_t i, double t, int stamped)  /* stamped: placed by a time stamp */
{
    const so_dims *d = &a->d;
    const int32_t nd = a->nd, np = a->np;
    const so_integrator *integ = a->integ[0];
    so_state_view s0, sj;
    double gamma, g0, innovation, predicted = 0.0, floor, s, gain_scale;
    int32_t j, l, c, ok, moved = 0;
    so_bind_state(&s0, a->state[0], d);
    gamma = so_contact_velocity(&integ->fine, d, integ->c, i, a->u_before);
    g0 = s0.g_pre[i];
    innovation = g0 - (stamped ? 0.0 : 0.5 * a->h * gamma);
    for (j = 0; j < np; j++) {
        so_bind_state(&sj, a->state[j + 1], d);
        a->J[j] = (sj.g_pre[i] - g0) / a->step[j];
    }
    for (l = 0; l < nd; l++) {
        a->Jz[l] = 0.0;
        for (j = 0; j < np; j++) a->Jz[l] += a->J[j] * a->T[j * nd + l];
    }
    for (l = 0; l < nd; l++) {
        a->PJ[l] = 0.0;
        for (c = 0; c < nd; c++) a->PJ[l] += a->P[l * nd + c] * a->Jz[c];
        predicted += a->Jz[l] * a->PJ[l];
    }
    s = predicted + a->R;
    ok = innovation * innovation <= *a->set.gate * *a->set.gate * s;
    floor = (stamped ? 0.0 : (a->h * gamma) * (a->h * gamma) / 12.0) + *a->set.noise_floor * *a->set.noise_floor;
    if (t >= a->t0 + *a->set.warmup && predicted + floor > 0.0) {
        const double gate2 = *a->set.gate * *a->set.gate;
        a->nis[a->nis_count % a->window] = fmin(innovation * innovation / (predicted + floor), gate2);
        a->nis_count++;
        if (a->nis_count >= 2 * (int64_t)a->window && window_mean(a) > misfit_band(a)) a->misfit_seen = 1;
    }
    if (ok) {
        const double b = *a->set.noise_adaptation;
        a->R = fmax(floor, (1.0 - b) * a->R + b * (innovation * innovation - predicted));
        s = predicted + a->R;
        if (*a->set.adapt != 0.0 && t >= a->t0 + *a->set.warmup) {
            /* gain K = P Jz / s; z -= K innovation; P = (I - K Jz^T) P (I - K Jz^T)^T + R K K^T, then forgotten */
            gain_scale = 1.0 / s;
            for (l = 0; l < nd; l++) a->z[l] -= a->PJ[l] * gain_scale * innovation;
            for (l = 0; l < nd; l++)
                for (c = 0; c < nd; c++) a->A[l * nd + c] = (double)(l == c) - a->PJ[l] * gain_scale * a->Jz[c];
            for (l = 0; l < nd; l++)
                for (c = 0; c < nd; c++) {
                    double v = 0.0;
                    int32_t e;
                    for (e = 0; e < nd; e++) v += a->A[l * nd + e] * a->P[e * nd + c];
                    a->tmp[l * nd + c] = v;
                }
            for (l = 0; l < nd; l++)
                for (c = 0; c < nd; c++) {
                    double v = 0.0;
                    int32_t e;
                    for (e = 0; e < nd; e++) v += a->tmp[l * nd + e] * a->A[c * nd + e];
                    a->P[l * nd + c] = v + a->R * a->PJ[l] * a->PJ[c] * gain_scale * gain_scale;
                }
            if (*a->set.forgetting < 1.0) forget(a);
            theta_of_z(a);
            std_of_P(a);
            moved = 1;
        }
    }
    if (a->log.count != NULL && *a->log.count < a->log.capacity) {
        const int64_t r = (*a->log.count)++;
        a->log.t[r] = t;
        a->log.contact[r] = i;
        a->log.g[r] = innovation;
        memcpy(a->log.J + r * np, a->J, sizeof(double) * (size_t)np);
        so_adaptive_estimate(a, a->log.theta + r * np, a->log.theta_std + r * np, a->log.sigma + r);
        a->log.accepted[r] = (int8_t)ok;
        if (a->log.statistic != NULL) {
            a->log.statistic[r] = window_mean(a);
            a->log.misfit[r] = (int8_t)(a->nis_count >= 2 * (int64_t)a->window && a->log.statistic[r] > misfit_band(a));
        }
    }
    return moved;
}

/* F for slave s: the measured Fm with the force chain corrected (Fm itself without a correction). Its slope
 * over the sample stays the measured one: the correction is slow (corners below a hertz). */
static const double *corrected_force(so_adaptive *a, int32_t s, const double *Fm)
{
    const int32_t r = a->d.r;
    double *x = a->fx + (int64_t)s * r, *y = a->fy + (int64_t)s * r;
    int32_t j;
    if (!(*a->set.force_highpass_inverse > 0.0)) return Fm;
    for (j = 0; j < r; j++) {
        y[j] = Fm[j] - a->pole[s] * x[j] + a->pole_inverse * y[j];
        x[j] = Fm[j];
    }
    return y;
}

int32_t so_adaptive_advance(so_adaptive *a, const double *F, const double *Fdot, const double *chi,
                            const double *counts, const double *stamps, int64_t nsamples)
{
    const so_dims *d = &a->d;
    double *Fk = a->Fk;
    so_state_view s0;
    int64_t k;
    int32_t i, s, j, found = 0, status = SO_OK;
    so_bind_state(&s0, a->state[0], d);
    for (k = 0; k < nsamples; k++) {
        const double t = a->t0 + (double)a->k * a->h;
        const double start = s0.clock[0] * a->integ[0]->fine.h;  /* as the stepper times a collision at t_k */
        int moved = 0;
        for (j = 0; j < d->r; j++) Fk[j] = F[j] + (Fdot != NULL ? Fdot[j] * ((double)k * a->h) : 0.0);
        memcpy(a->u_before, s0.u, sizeof(double) * (size_t)d->n);
        memcpy(a->impacts_before, s0.impacts, sizeof(double) * (size_t)d->m);
        if (stamps != NULL)  /* relative to this sample's start */
            for (i = 0; i < d->m; i++) a->stamps[i] = stamps[i] - (double)k * a->h;
        for (s = 0; s < a->ns; s++)
            so_run_sample(a->integ[s], slave_run(a, s), corrected_force(a, s, Fk), Fdot, chi, counts,
                          stamps != NULL ? a->stamps : NULL);
        /* Stamped: the collision slave 0 applied was placed by its stamp, i.e. its onset is not this sample's start
         * (the collision table's located). A dropped stamp or one still to come leaves it sampled. A stamp within
         * stamp_latency that arrives after its collision was applied at a sample's start re-places the collision
         * in the slaves, but its update stays the sampled one made here at the first detection. */
        for (i = 0; i < d->m; i++)
            if (s0.impacts[i] > a->impacts_before[i]) {
                moved |= collision(a, i, t, s0.onset_time[i] != start);
                found++;
            }
        if (moved)
            for (s = 0; s < a->ns; s++)
                if (retune(a, s, a->error, sizeof(a->error)) != 0) status = SO_MODEL_REFUSED;
        a->k++;
    }
    return status != SO_OK ? status : found;
}

const char *so_adaptive_error(const so_adaptive *a) { return a->error; }

int64_t so_adaptive_snapshot_size(const so_adaptive *a)
{
    return (int64_t)a->ns * (so_state_size(&a->d) + 2 * a->d.r) + a->nd + (int64_t)a->nd * a->nd + 4 + a->window;
}

void so_adaptive_save(const so_adaptive *a, double *out)
{
    const int64_t size = so_state_size(&a->d);
    int32_t s;
    for (s = 0; s < a->ns; s++, out += size) memcpy(out, a->state[s], sizeof(double) * (size_t)size);
    memcpy(out, a->z, sizeof(double) * (size_t)a->nd);
    out += a->nd;
    memcpy(out, a->P, sizeof(double) * (size_t)a->nd * (size_t)a->nd);
    out += (int64_t)a->nd * a->nd;
    out[0] = a->R;
    out[1] = (double)a->k;
    out[2] = (double)a->nis_count;
    out[3] = (double)a->misfit_seen;
    out += 4;
    memcpy(out, a->nis, sizeof(double) * (size_t)a->window);
    out += a->window;
    memcpy(out, a->fx, sizeof(double) * (size_t)a->ns * (size_t)a->d.r);
    memcpy(out + (int64_t)a->ns * a->d.r, a->fy, sizeof(double) * (size_t)a->ns * (size_t)a->d.r);
}

int so_adaptive_restore(so_adaptive *a, const double *in, char *err, size_t errlen)
{
    const int64_t size = so_state_size(&a->d), total = so_adaptive_snapshot_size(a);
    const double *p = in;
    int64_t i;
    int32_t s;
    for (i = 0; i < total; i++)
        if (!isfinite(in[i])) { so_message(err, errlen, "the state is corrupt (a non-finite value)"); return -1; }
    for (s = 0; s < a->ns; s++, p += size) memcpy(a->state[s], p, sizeof(double) * (size_t)size);
    memcpy(a->z, p, sizeof(double) * (size_t)a->nd);
    p += a->nd;
    memcpy(a->P, p, sizeof(double) * (size_t)a->nd * (size_t)a->nd);
    p += (int64_t)a->nd * a->nd;
    if (!(p[2] >= 0.0) || p[2] != floor(p[2]) || (p[3] != 0.0 && p[3] != 1.0)) {
        so_message(err, errlen, "the state is corrupt (the misfit window's count)");
        return -1;
    }
    a->R = p[0];
    a->k = (int64_t)p[1];
    a->nis_count = (int64_t)p[2];
    a->misfit_seen = p[3] != 0.0;
    p += 4;
    memcpy(a->nis, p, sizeof(double) * (size_t)a->window);
    p += a->window;
    memcpy(a->fx, p, sizeof(double) * (size_t)a->ns * (size_t)a->d.r);
    memcpy(a->fy, p + (int64_t)a->ns * a->d.r, sizeof(double) * (size_t)a->ns * (size_t)a->d.r);
    theta_of_z(a);
    std_of_P(a);
    for (s = 0; s < a->ns; s++)
        if (retune(a, s, err, errlen) != 0) return -1;
    return 0;
}

int so_adaptive_run_record(so_adaptive *a, const double *F, const double *Fdot, const double *chi,
                           const double *counts, const double *t_collision, int64_t N, double *q_out,
                           double *u_out, double *g_out, double *g_pre_out, int8_t *jumped_out,
                           int64_t *impacts_out, int8_t *closed_out)
{
    const so_dims *d = &a->d;
    const int32_t n = d->n, m = d->m, r = d->r;
    double *stamps = t_collision != NULL ? zeros((size_t)m, sizeof(double)) : NULL;
    double *closed = zeros((size_t)m, sizeof(double));
    so_state_view s0;
    int64_t k;
    int32_t i, status = SO_OK;
    if (closed == NULL || (t_collision != NULL && stamps == NULL)) {
        free(stamps);
        free(closed);
        so_message(a->error, sizeof(a->error), "out of memory");
        return SO_FAILED;
    }
    so_bind_state(&s0, a->state[0], d);
    for (k = 0; k < N; k++) {
        const double tk = a->t0 + (double)a->k * a->h;
        for (i = 0; i < n; i++) {
            q_out[k * n + i] = s0.q[i];
            u_out[k * n + i] = s0.u[i];
        }
        so_gaps(a->integ[0], s0.q, g_out + k * m);
        if (k == N - 1) {  /* the last sample is recorded, not taken: its edge counted, no jump */
            so_active_set(a->integ[0], a->state[0], chi + k * m, closed);
            for (i = 0; i < m; i++) {
                closed_out[k * m + i] = (int8_t)(closed[i] > 0.5);
                impacts_out[k * m + i] = (int64_t)s0.impacts[i] + (closed[i] > 0.5 && s0.chi_prev[i] < 0.5);
                g_pre_out[k * m + i] = s0.impacts[i] > 0.0 ? s0.g_pre[i] : NAN;
                jumped_out[k * m + i] = (int8_t)(s0.jumped[i] > 0.5);
            }
            break;
        }
        if (stamps != NULL)
            for (i = 0; i < m; i++) {
                const double tc = t_collision[k * m + i];
                stamps[i] = tc >= 0.0 ? tc - tk : NAN;
            }
        if (so_adaptive_advance(a, F + k * r, Fdot != NULL ? Fdot + k * r : NULL, chi + k * m,
                                counts != NULL ? counts + k * m : NULL, stamps, 1) < 0)
            status = SO_MODEL_REFUSED;
        for (i = 0; i < m; i++) {
            closed_out[k * m + i] = (int8_t)(s0.chi_prev[i] > 0.5);
            impacts_out[k * m + i] = (int64_t)s0.impacts[i];
            g_pre_out[k * m + i] = s0.impacts[i] > 0.0 ? s0.g_pre[i] : NAN;
            jumped_out[k * m + i] = (int8_t)(s0.jumped[i] > 0.5);
        }
    }
    free(stamps);
    free(closed);
    return status;
}
