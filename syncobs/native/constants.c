/* The integrator: the model checked (docs/design.md §1) and everything constant computed once
 * per system and step size (docs/design.md §2), from the raw matrices. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

#define SO_PI 3.14159265358979323846

static double max_abs(const double *a, int64_t len)
{
    double s = 0.0;
    int64_t k;
    for (k = 0; k < len; k++) s = fmax(s, fabs(a[k]));
    return s;
}

static double min_eigenvalue(int32_t s, const double *A)
{
    double *buf = malloc(sizeof(double) * (size_t)(s * s + s));
    double lo = 0.0;
    int32_t i;
    if (buf == NULL) return NAN;
    so_symmetric_eigenvalues(s, A, buf + s * s, buf);
    for (i = 0; i < s; i++) lo = (i == 0 || buf[s * s + i] < lo) ? buf[s * s + i] : lo;
    free(buf);
    return lo;
}

static int symmetric(int32_t s, const double *A)
{
    int32_t i, j;
    const double scale = fmax(max_abs(A, (int64_t)s * s), 1e-300);
    for (i = 0; i < s; i++)
        for (j = 0; j < i; j++)
            if (fabs(A[i * s + j] - A[j * s + i]) > 1e-12 * scale) return 0;
    return 1;
}

/* The entry k of a field as its FMU parameter names it: "K[1,2]", "mu[2]" (1-based). */
static const char *entry_name(char *buf, size_t len, const char *field, so_size size, int64_t k, const so_dims *d)
{
    const int64_t cols = so_columns(size, d);
    if (cols > 0) snprintf(buf, len, "%s[%lld,%lld]", field, (long long)(k / cols + 1), (long long)(k % cols + 1));
    else snprintf(buf, len, "%s[%lld]", field, (long long)(k + 1));
    return buf;
}

static const char *const fault_names[] = {
#define SO_FAULT_NAME(fault, exception) exception,
    SO_FAULTS(SO_FAULT_NAME)
#undef SO_FAULT_NAME
};

const char *so_fault_name(int32_t fault) { return fault >= 0 && fault < SO_FAULT_COUNT ? fault_names[fault] : NULL; }

/* M positive definite and well conditioned (its eigenvalues within 1e12 of each other), K and C positive
 * semidefinite (C: its symmetric part) to 1e-12 of their largest entry (1 at least). */
static int32_t check_definite(int32_t n, const so_model_view *v, char *err, size_t errlen)
{
    double *buf = malloc(sizeof(double) * (size_t)(n * n + n)), *eig, lo, hi;
    int32_t i;
    if (buf == NULL) { so_message(err, errlen, "out of memory"); return SO_FAULT_RANGE; }
    eig = buf + n * n;
    so_symmetric_eigenvalues(n, v->M, eig, buf);
    for (lo = hi = eig[0], i = 1; i < n; i++) { lo = fmin(lo, eig[i]); hi = fmax(hi, eig[i]); }
    free(buf);
    if (!(lo > 1e-12 * hi)) {
        so_message(err, errlen, "M must be positive definite; its smallest eigenvalue is %.3g (largest %.3g)", lo, hi);
        return SO_FAULT_DEFINITENESS;
    }
    if (min_eigenvalue(n, v->K) < -1e-12 * fmax(max_abs(v->K, (int64_t)n * n), 1.0)) {
        so_message(err, errlen, "K must be positive semidefinite; its smallest eigenvalue is %.3g", min_eigenvalue(n, v->K));
        return SO_FAULT_DEFINITENESS;
    }
    if (min_eigenvalue(n, v->C) < -1e-12 * fmax(max_abs(v->C, (int64_t)n * n), 1.0)) {
        so_message(err, errlen, "C must be positive semidefinite (symmetric part); its smallest eigenvalue is %.3g",
                   min_eigenvalue(n, v->C));
        return SO_FAULT_DEFINITENESS;
    }
    return SO_FAULT_NONE;
}

/* The m columns of W linearly independent: the smallest eigenvalue of W^T W above max(n, m) DBL_EPSILON times
 * its largest (the singular values of W: sigma_min > sqrt(max(n, m) DBL_EPSILON) sigma_max). */
static int32_t check_rank(int32_t n, int32_t m, const double *W, char *err, size_t errlen)
{
    double *gram, *eig, lo, hi;
    int32_t i, j, k;
    if (m == 0) return SO_FAULT_NONE;
    gram = malloc(sizeof(double) * (size_t)(2 * m * m + m));
    if (gram == NULL) { so_message(err, errlen, "out of memory"); return SO_FAULT_RANGE; }
    eig = gram + m * m;
    for (i = 0; i < m; i++)
        for (j = 0; j < m; j++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc += W[k * m + i] * W[k * m + j];
            gram[i * m + j] = acc;
        }
    so_symmetric_eigenvalues(m, gram, eig, eig + m);
    for (lo = hi = eig[0], i = 1; i < m; i++) { lo = fmin(lo, eig[i]); hi = fmax(hi, eig[i]); }
    free(gram);
    if (!(lo > (double)(n > m ? n : m) * DBL_EPSILON * hi)) {
        so_message(err, errlen, "the %d columns of W must be linearly independent (W^T W has eigenvalues from %.3g "
                   "to %.3g)", m, lo, hi);
        return SO_FAULT_DEPENDENT;
    }
    return SO_FAULT_NONE;
}

int32_t so_check_model(const so_dims *d, const double *model, char *err, size_t errlen)
{
    const int32_t n = d->n, m = d->m, p = d->p;
    so_model_view view, *v = &view;
    char entry[96];
    int32_t i, j, status;
    int64_t k;
    so_bind_model(v, (double *)model, d);
#define SO_CHECK_FINITE(name, size) \
    for (k = 0; k < so_dim(size, d); k++) \
        if (!isfinite(v->name[k])) { \
            so_message(err, errlen, "%s = %g is not finite", entry_name(entry, sizeof entry, #name, size, k, d), \
                       v->name[k]); \
            return SO_FAULT_NONFINITE; \
        }
    SO_MODEL_FIELDS(SO_CHECK_FINITE)
#undef SO_CHECK_FINITE
    if (!symmetric(n, v->M)) { so_message(err, errlen, "M must be symmetric"); return SO_FAULT_SYMMETRY; }
    if (!symmetric(n, v->K)) { so_message(err, errlen, "K must be symmetric"); return SO_FAULT_SYMMETRY; }
    if ((status = check_definite(n, v, err, errlen)) != SO_FAULT_NONE) return status;
    if ((status = check_rank(n, m, v->W, err, errlen)) != SO_FAULT_NONE) return status;
    for (j = 0; j < p; j++) {
        int32_t nonzero = 0;
        for (i = 0; i < n; i++) nonzero |= v->W_T[i * p + j] != 0.0;
        if (!nonzero) {
            so_message(err, errlen, "column %d of W_T is zero: a friction contact needs a direction", j + 1);
            return SO_FAULT_SHAPE;
        }
    }
    for (i = 0; i < m; i++)
        if (!(v->restitution[i] >= 0.0 && v->restitution[i] <= 1.0)) {
            so_message(err, errlen, "restitution[%d] = %g is outside [0, 1]", i + 1, v->restitution[i]);
            return SO_FAULT_RANGE;
        }
    for (j = 0; j < p; j++)
        if (v->mu[j] < 0.0) {
            so_message(err, errlen, "mu[%d] = %g is negative; friction coefficients must be >= 0", j + 1, v->mu[j]);
            return SO_FAULT_RANGE;
        }
    for (j = 0; j < p; j++)
        if (v->lambda_N[j] < 0.0) {
            so_message(err, errlen, "lambda_N[%d] = %g is negative; normal forces must be >= 0", j + 1, v->lambda_N[j]);
            return SO_FAULT_RANGE;
        }
    return SO_FAULT_NONE;
}
/* The admissible values of the settings, entry by entry: X(layout, field, label, lo, hi, flags, text). An entry v
 * passes if lo <= v <= hi (lo < v with SO_ABOVE, v < hi with SO_BELOW), v is finite (or +inf with SO_INF_OK)
 * and, with SO_WHOLE, a whole number; else the message is "<label> = <v> <text>". Every field of the layouts
 * OPTIONS (SO_OPTION_FIELDS) and ADAPTIVE (SO_ADAPTIVE_FIELDS) has its row. */
#define SO_ABOVE 1
#define SO_BELOW 2
#define SO_WHOLE 4
#define SO_INF_OK 8
#define SO_STR(x) SO_STR_(x)
#define SO_STR_(x) #x
#define SO_SETTING_RANGES(X) \
    X(OPTIONS, h, "step size h", 0.0, HUGE_VAL, SO_ABOVE, "must be positive and finite") \
    X(OPTIONS, mode, "mode", 0.0, SO_MODE_COUNT - 1, SO_WHOLE, "is not one of 0 (geometric), 1 (switched), 2 (compliant)") \
    X(OPTIONS, jump, "jump", 0.0, SO_JUMP_COUNT - 1, SO_WHOLE, "is not one of 0 (none), 1 (K), 2 (M)") \
    X(OPTIONS, jump_tolerance, "jump_tolerance", 0.0, HUGE_VAL, 0, "must be >= 0 and finite") \
    X(OPTIONS, jump_tolerance_auto, "jump_tolerance_auto", 0.0, 1.0, SO_WHOLE, "must be 0 or 1") \
    X(OPTIONS, contact_stiffness, "contact_stiffness", 0.0, HUGE_VAL, SO_ABOVE, "must be positive and finite") \
    X(OPTIONS, substeps, "substeps", 1.0, 1e6, SO_WHOLE, "must be a positive integer") \
    X(OPTIONS, adaptive, "adaptive", 0.0, 1.0, SO_WHOLE, "must be 0 or 1") \
    X(OPTIONS, tol, "solver tol", 0.0, 1.0, SO_ABOVE | SO_BELOW, "must lie in (0, 1)") \
    X(OPTIONS, alpha, "solver alpha", 0.0, 2.0, SO_ABOVE | SO_BELOW, "must lie in (0, 2)") \
    X(OPTIONS, max_iter, "solver max_iter", 1.0, 1e9, SO_WHOLE, "must be an integer >= 1") \
    X(OPTIONS, locate_impacts, "locate_impacts", 0.0, 1.0, SO_WHOLE, "must be 0 or 1") \
    X(OPTIONS, stamp_latency, "stamp_latency", 0.0, SO_STAMP_LATENCY_MAX, SO_WHOLE, \
      "must be an integer in 0 ... " SO_STR(SO_STAMP_LATENCY_MAX) " samples") \
    X(OPTIONS, gate, "gate", 0.0, HUGE_VAL, SO_INF_OK, "must be >= 0 (0 or inf: none rejected)") \
    X(OPTIONS, gate_floor, "gate_floor", 0.0, HUGE_VAL, 0, "must be >= 0 and finite") \
    X(OPTIONS, gate_warmup, "gate_warmup", 0.0, 1e9, SO_WHOLE, "must be an integer >= 0 collisions") \
    X(OPTIONS, sync_multiple, "sync_multiple", 0.0, HUGE_VAL, 0, "must be >= 0 and finite") \
    X(OPTIONS, sync_rejected, "sync_rejected", 0.0, 1.0, 0, "must lie in [0, 1]") \
    X(ADAPTIVE, gap_noise, "gap_noise", 0.0, HUGE_VAL, SO_ABOVE, "must be positive and finite") \
    X(ADAPTIVE, noise_floor, "noise_floor", 0.0, HUGE_VAL, 0, "must be >= 0 and finite") \
    X(ADAPTIVE, noise_adaptation, "noise_adaptation", 0.0, 1.0, SO_BELOW, "must lie in [0, 1)") \
    X(ADAPTIVE, forgetting, "forgetting", 0.0, 1.0, SO_ABOVE, "must lie in (0, 1]") \
    X(ADAPTIVE, fd_fraction, "fd_fraction", 0.0, 1.0, SO_ABOVE, "must lie in (0, 1]") \
    X(ADAPTIVE, gate, "gate", 0.0, HUGE_VAL, SO_ABOVE | SO_INF_OK, "must be positive (inf: none rejected)") \
    X(ADAPTIVE, warmup, "warmup", 0.0, HUGE_VAL, 0, "must be >= 0 and finite") \
    X(ADAPTIVE, adapt, "adapt", 0.0, 1.0, SO_WHOLE, "must be 0 or 1") \
    X(ADAPTIVE, force_highpass_inverse, "force_highpass_inverse", 0.0, HUGE_VAL, 0, "must be >= 0 and finite") \
    X(ADAPTIVE, misfit_window, "misfit_window", 1.0, 1e6, SO_WHOLE, "must be a whole number of collisions in [1, 1e6]") \
    X(ADAPTIVE, misfit_z, "misfit_z", -HUGE_VAL, HUGE_VAL, 0, "must be finite")

typedef struct {
    int32_t layout;
    const char *field, *label;
    double lo, hi;
    int32_t flags;
    const char *text;
} so_setting_range;

static const so_setting_range setting_ranges[] = {
#define SO_SETTING_ROW(layout, field, label, lo, hi, flags, text) {SO_LAYOUT_##layout, #field, label, lo, hi, flags, text},
    SO_SETTING_RANGES(SO_SETTING_ROW)
#undef SO_SETTING_ROW
};

static const so_setting_range *setting_range(int32_t layout, const char *name)
{
    size_t i;
    for (i = 0; name != NULL && i < sizeof setting_ranges / sizeof setting_ranges[0]; i++)
        if (setting_ranges[i].layout == layout && strcmp(setting_ranges[i].field, name) == 0) return &setting_ranges[i];
    return NULL;
}

/* Entry `entry` (-1: the only one) of a setting against its range. */
static int32_t check_entry(const so_setting_range *s, int64_t entry, double v, char *err, size_t errlen)
{
    char label[96];
    const int ok = !isnan(v) && ((s->flags & SO_ABOVE) ? v > s->lo : v >= s->lo)
                   && ((s->flags & SO_BELOW) ? v < s->hi : v <= s->hi) && (isfinite(v) || (s->flags & SO_INF_OK))
                   && (!(s->flags & SO_WHOLE) || floor(v) == v);
    if (ok) return SO_FAULT_NONE;
    if (entry < 0) snprintf(label, sizeof label, "%s", s->label);
    else snprintf(label, sizeof label, "%s[%lld]", s->label, (long long)(entry + 1));
    so_message(err, errlen, "%s = %g %s", label, v, s->text);
    return SO_FAULT_RANGE;
}

int32_t so_check_setting(int32_t layout, const char *name, double value, char *err, size_t errlen)
{
    const so_setting_range *s = setting_range(layout, name);
    if (s == NULL) {
        so_message(err, errlen, "no setting %s in layout %d", name != NULL ? name : "(NULL)", layout);
        return -1;
    }
    return check_entry(s, -1, value, err, errlen);
}

int32_t so_check_settings(int32_t layout, const so_dims *d, const double *block, char *err, size_t errlen)
{
    const char *name;
    int64_t offset, length, k;
    int32_t index, fault;
    if (d == NULL || block == NULL || (layout != SO_LAYOUT_OPTIONS && layout != SO_LAYOUT_ADAPTIVE)) {
        so_message(err, errlen, "no settings block %d", layout);
        return -1;
    }
    for (index = 0; so_layout_field(layout, index, d, &name, &offset, &length) == 0; index++) {
        const so_setting_range *s = setting_range(layout, name);
        if (s == NULL) { so_message(err, errlen, "setting %s has no range", name); return -1; }
        for (k = 0; k < length; k++)
            if ((fault = check_entry(s, length > 1 ? k : -1, block[offset + k], err, errlen)) != SO_FAULT_NONE)
                return fault;
    }
    return SO_FAULT_NONE;
}

/* Restitution of a mass on a unilateral spring-damper of damping ratio zeta (omega = 1): the
 * penetration x(t) of the linear oscillator from x = 0, x' = 1, until the force x + 2 zeta x' returns
 * to zero at t*; eps = -x'(t*). Underdamped: omega_d t* = pi - atan2(2 zeta s, 1 - 2 zeta^2), s =
 * sqrt(1 - zeta^2); overdamped: t* = ln(a2 / a1) / (r1 - r2), r = -zeta +- s, a = 1 + 2 zeta r. */
static double unilateral_restitution(double zeta)
{
    if (zeta < 1.0 - 1e-9) {
        const double s = sqrt(1.0 - zeta * zeta), th = SO_PI - atan2(2.0 * zeta * s, 1.0 - 2.0 * zeta * zeta);
        return -exp(-zeta * th / s) * (cos(th) - zeta / s * sin(th));
    } else {
        const double z = fmax(zeta, 1.0 + 1e-9), s = sqrt(z * z - 1.0), r1 = -z + s, r2 = -z - s;
        const double t = log((1.0 + 2.0 * z * r2) / (1.0 + 2.0 * z * r1)) / (r1 - r2);
        return -(r1 * exp(r1 * t) - r2 * exp(r2 * t)) / (r1 - r2);
    }
}

/* The damping ratio for restitution eps (bisection; unilateral_restitution falls from 1 at zeta = 0).
 * Capped at zeta = SO_ZETA_MAX (eps = 0.0024): more damping than that is not resolved by the sub-steps. */
#define SO_ZETA_MAX 10.0
static double damping_ratio_for(double eps)
{
    double lo = 0.0, hi = SO_ZETA_MAX;
    int it;
    if (eps >= 1.0) return 0.0;
    if (eps <= unilateral_restitution(SO_ZETA_MAX)) return SO_ZETA_MAX;
    for (it = 0; it < 200; it++) {
        const double mid = 0.5 * (lo + hi);
        if (unilateral_restitution(mid) > eps) lo = mid; else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* The part of a constant set that depends on the step hk: A_u, A_q, A_F, H, MinvH, G and bound (docs/design.md §2);
 * Mt and Minv: n*n scratch each. Returns -1 if M + hk/2 C is singular. */
static int step_matrices(const so_dims *d, so_constant_view *v, double hk, const so_model_view *mv, double *Mt,
                         double *Minv)
{
    const int32_t n = d->n, r = d->r, m = d->m, p = d->p, c = m + p;
    int32_t i, j, l;
    /* M~ = M + hk/2 C, its inverse by LU */
    for (i = 0; i < n * n; i++) Mt[i] = mv->M[i] + 0.5 * hk * mv->C[i];
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) Minv[i * n + j] = i == j ? 1.0 : 0.0;
    if (so_lu_solve(n, Mt, Minv, n) != 0) return -1;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double au = 0.0, aq = 0.0;
            for (l = 0; l < n; l++) {
                au += Minv[i * n + l] * (mv->M[l * n + j] - 0.5 * hk * mv->C[l * n + j]);
                aq += Minv[i * n + l] * mv->K[l * n + j];
            }
            v->A_u[i * n + j] = au;
            v->A_q[i * n + j] = hk * aq;
        }
        for (j = 0; j < r; j++) {
            double af = 0.0;
            for (l = 0; l < n; l++) af += Minv[i * n + l] * mv->B[l * r + j];
            v->A_F[i * r + j] = hk * af;
        }
        for (j = 0; j < m; j++) v->H[i * c + j] = mv->W[i * m + j];
        for (j = 0; j < p; j++) v->H[i * c + m + j] = mv->W_T[i * p + j];
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < c; j++) {
            double acc = 0.0;
            for (l = 0; l < n; l++) acc += Minv[i * n + l] * v->H[l * c + j];
            v->MinvH[i * c + j] = acc;
        }
    for (i = 0; i < c; i++)
        for (j = 0; j < c; j++) {
            double acc = 0.0;
            for (l = 0; l < n; l++) acc += v->H[l * c + i] * v->MinvH[l * c + j];
            v->G[i * c + j] = acc;
        }
    for (j = 0; j < p; j++) v->bound[j] = hk * mv->mu[j] * mv->lambda_N[j];
    return 0;
}

int so_constants_partial(const so_integrator *integ, so_constants *k, double hk, double *scratch)
{
    const int32_t n = integ->d.n;
    memcpy(k->v.A_u, integ->fine.v.A_u, sizeof(double) * (size_t)so_layout_size(SO_LAYOUT_CONSTANTS, &integ->d));
    k->h = hk;
    k->tol = integ->fine.tol;
    k->alpha = integ->fine.alpha;
    if (step_matrices(&integ->d, &k->v, hk, &integ->mv, scratch, scratch + n * n) != 0) return -1;
    k->uncoupled = so_uncoupled(integ->c, k->v.G, k->alpha, 0);
    k->slip_uncoupled = so_uncoupled(integ->c, k->v.G, k->alpha, integ->d.m);
    return 0;
}

int so_constants_compute(so_integrator *integ, so_constants *k, double hk, const so_model_view *mv,
                         const double *delta, double contact_stiffness, char *err, size_t errlen)
{
    const so_dims *d = &integ->d;
    const int32_t n = d->n, m = d->m, p = d->p, c = m + p;
    so_constant_view *v = &k->v;
    double *Mt = malloc(sizeof(double) * (size_t)(2 * n * n + m * m + 1));
    double *Minv = Mt + n * n, *X = Minv, *S = X + n * n;  /* X reuses Minv's storage once it is done */
    int32_t i, j, l;
    int status = 0;
    if (Mt == NULL) { so_message(err, errlen, "out of memory"); return -1; }
    k->h = hk;
    if (step_matrices(d, v, hk, mv, Mt, Minv) != 0) {
        so_message(err, errlen, "M + h/2 C is singular");
        status = -1;
        goto done;
    }
    k->uncoupled = so_uncoupled(c, v->G, k->alpha, 0);
    k->slip_uncoupled = so_uncoupled(c, v->G, k->alpha, m);
    for (i = 0; i < m; i++) {
        v->w[i] = mv->w[i];
        v->eps[i] = mv->restitution[i];
        v->delta[i] = delta[i];
    }

    /* the jump metric X (K, or M when K is singular): XW = X^-1 W, S = W^T X^-1 W */
    if (m > 0) {
        const double *metric = integ->jump_metric == SO_JUMP_K ? mv->K : mv->M;
        memcpy(X, metric, sizeof(double) * (size_t)(n * n));
        if (so_cholesky(n, X, 1e-14) != 0) {
            so_message(err, errlen, "the jump metric %s is singular", integ->jump_metric == SO_JUMP_K ? "K" : "M");
            status = -1;
            goto done;
        }
        memcpy(v->XW, mv->W, sizeof(double) * (size_t)(n * m));
        so_cholesky_solve(n, X, v->XW, m);
        for (i = 0; i < m; i++)
            for (j = 0; j < m; j++) {
                double acc = 0.0;
                for (l = 0; l < n; l++) acc += mv->W[l * m + i] * v->XW[l * m + j];
                v->S[i * m + j] = acc;
            }
        memcpy(S, v->S, sizeof(double) * (size_t)(m * m));
        if (so_cholesky(m, S, 1e-12) != 0) {
            so_message(err, errlen, "the %d columns of W must be linearly independent", m);
            status = -1;
            goto done;
        }
    }
    /* Damping of the unilateral Kelvin-Voigt stop for restitution eps on the contact's effective mass:
     * d_c = 2 zeta sqrt(k_c m_eff) with zeta solving unilateral_restitution(zeta) = eps (the contact ends
     * when the force, not the penetration, returns to zero). */
    for (i = 0; i < m; i++) {
        const double m_eff = 1.0 / v->G[i * c + i];
        v->k_c[i] = contact_stiffness;
        v->d_c[i] = 2.0 * damping_ratio_for(mv->restitution[i]) * sqrt(contact_stiffness * m_eff);
    }
    for (i = 0; i < c; i++)
        if (!(v->G[i * c + i] > 0.0)) {
            so_message(err, errlen, "contact %d has no direction (a zero column of W or W_T)", i + 1);
            status = -1;
            goto done;
        }
done:
    free(Mt);
    return status;
}

so_integrator *so_integrator_new(const so_dims *d, const double *model, const double *options, char *err,
                                 size_t errlen)
{
    so_model_view mv;
    so_option_view ov;
    so_integrator *integ;
    int64_t size;
    double h;
    if (d == NULL || model == NULL || options == NULL) { so_message(err, errlen, "NULL argument"); return NULL; }
    if (d->n < 1 || d->r < 0 || d->m < 0 || d->p < 0 || d->n > 10000 || d->m > 10000 || d->p > 10000 || d->r > 10000) {
        so_message(err, errlen, "bad dimensions n = %d, r = %d, m = %d, p = %d", d->n, d->r, d->m, d->p);
        return NULL;
    }
    so_bind_model(&mv, (double *)model, d);
    so_bind_options(&ov, (double *)options, d);
    if (so_check_model(d, model, err, errlen) != SO_FAULT_NONE || so_check_settings(SO_LAYOUT_OPTIONS, d, options, err, errlen) != SO_FAULT_NONE)
        return NULL;
    integ = calloc(1, sizeof(*integ));
    if (integ == NULL) { so_message(err, errlen, "out of memory"); return NULL; }
    size = so_layout_size(SO_LAYOUT_CONSTANTS, d);
    integ->storage = calloc((size_t)(3 * size + so_layout_size(SO_LAYOUT_MODEL, d)), sizeof(double));
    if (integ->storage == NULL) { free(integ); so_message(err, errlen, "out of memory"); return NULL; }
    integ->d = *d;
    integ->c = d->m + d->p;
    integ->mode = (int32_t)*ov.mode;
    integ->jump = (int32_t)*ov.jump;
    integ->delta_auto = *ov.jump_tolerance_auto != 0.0;
    integ->max_iter = (int32_t)*ov.max_iter;
    integ->substeps = (int32_t)*ov.substeps;
    integ->has_coarse = integ->mode == SO_MODE_COMPLIANT && *ov.adaptive != 0.0 && integ->substeps > 1;
    /* the K metric needs K > 0 (the criterion of model.py: smallest eigenvalue > 1e-12 max(max|K|, 1)) */
    integ->jump_metric = integ->jump;
    if (integ->jump == SO_JUMP_K && d->m > 0
        && !(min_eigenvalue(d->n, mv.K) > 1e-12 * fmax(max_abs(mv.K, (int64_t)d->n * d->n), 1.0)))
        integ->jump_metric = SO_JUMP_M;
    if (integ->jump_metric == SO_JUMP_NONE) integ->jump_metric = SO_JUMP_M;  /* so_project still has a metric */
    so_bind_constants(&integ->fine.v, integ->storage, d);
    so_bind_constants(&integ->coarse.v, integ->storage + size, d);
    so_bind_constants(&integ->impact.v, integ->storage + 2 * size, d);
    memcpy(integ->storage + 3 * size, model, sizeof(double) * (size_t)so_layout_size(SO_LAYOUT_MODEL, d));
    so_bind_model(&integ->mv, integ->storage + 3 * size, d);
    integ->locate = *ov.locate_impacts != 0.0;
    integ->latency = (int32_t)*ov.stamp_latency;
    integ->gate = *ov.gate;
    integ->gate_floor = *ov.gate_floor;
    integ->gate_warmup = *ov.gate_warmup;
    integ->sync_multiple = *ov.sync_multiple;
    integ->sync_rejected = *ov.sync_rejected;
    integ->core_len = so_dim(SO_CORE, d);
    integ->slot_len = integ->core_len + 2 * d->r + 4 * d->m;
    integ->impact.tol = *ov.tol;
    integ->impact.alpha = *ov.alpha;
    integ->fine.tol = integ->coarse.tol = *ov.tol;
    integ->fine.alpha = integ->coarse.alpha = *ov.alpha;
    h = *ov.h;
    if (so_constants_compute(integ, &integ->fine, h / integ->substeps, &mv, ov.jump_tolerance,
                             *ov.contact_stiffness, err, errlen) != 0
        || (integ->has_coarse && so_constants_compute(integ, &integ->coarse, h, &mv, ov.jump_tolerance,
                                                      *ov.contact_stiffness, err, errlen) != 0)
        || so_constants_compute(integ, &integ->impact, 0.0, &mv, ov.jump_tolerance, *ov.contact_stiffness, err,
                                errlen) != 0) {
        so_integrator_free(integ);
        return NULL;
    }
    return integ;
}

void so_integrator_free(so_integrator *integ)
{
    if (integ == NULL) return;
    free(integ->storage);
    free(integ);
}

const so_dims *so_integrator_dims(const so_integrator *integ) { return &integ->d; }

void so_integrator_info(const so_integrator *integ, double *info)
{
    so_info_view v;
    so_bind_info(&v, info, &integ->d);
    *v.kernel_step = integ->fine.h;
    *v.jump_metric = integ->jump == SO_JUMP_NONE ? SO_JUMP_NONE : integ->jump_metric;
    *v.coarse = integ->has_coarse;
    *v.substeps = integ->substeps;
}
