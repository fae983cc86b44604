/* Internal declarations shared by the C files of the core: the integrator, its scratch
 * space, and one function per concept (laws.c, solver.c, linalg.c, constants.c). */
#ifndef SYNCOBS_CORE_H
#define SYNCOBS_CORE_H

#include <math.h>

#include "syncobs.h"

/* One set of constants for one step size. */
typedef struct {
    double h, tol, alpha;
    int32_t uncoupled;      /* alpha = 1 and G diagonal: every contact problem in closed form (so_pgs_uncoupled) */
    int32_t slip_uncoupled; /* alpha = 1 and G's friction block diagonal: those without a normal row too */
    so_constant_view v;
} so_constants;

struct so_integrator {
    so_dims d;
    int32_t c;              /* m + p */
    int32_t mode;           /* SO_MODE_* */
    int32_t jump;           /* the option: SO_JUMP_NONE, _K, _M */
    int32_t jump_metric;    /* the metric used: SO_JUMP_NONE, _K or _M (K singular -> M) */
    int32_t delta_auto;     /* add h |gamma| to the jump tolerance */
    int32_t max_iter;
    int32_t substeps;       /* kernel steps per sample */
    int32_t has_coarse;     /* compliant, adaptive, substeps > 1: a second set for the sample period */
    int32_t locate;         /* geometric mode: impacts located inside the step (applied at t_c) */
    int32_t latency;        /* stamp_latency: samples a time stamp may come late and still be applied */
    double gate, gate_floor, gate_warmup, sync_multiple, sync_rejected;  /* the onset gate (syncobs.h options) */
    int64_t core_len;       /* so_dim(SO_CORE) */
    int64_t slot_len;       /* doubles of one sample in the observer's ring (stepper.c) */
    so_constants fine, coarse;
    so_constants impact;    /* the set of a step of length 0: the impact law alone (u+ = u- + M^-1 H P) */
    so_model_view mv;       /* the raw model, for the constants of a partial step */
    double *storage;        /* the sets of constants and the model */
};

/* Scratch of one caller, carved out of so_work_bytes() bytes by so_work_bind (layout.c): the doubles first (8-byte
 * aligned), then the int32 index arrays. Each X(name, length), the length in n, r, m, c (= m + p), core
 * (so_dim(SO_CORE)) and consts (a constant set, so_layout_size(SO_LAYOUT_CONSTANTS)):
 * qm, uf: midpoint positions, free-flight velocity; gam_k, gam_f: contact velocities H^T u_k and H^T u_free;
 * y0, lo, hi, P: the contact problem of the step; closed: contacts closed at t_k; rise: g_pre of a rising edge, NaN
 * elsewhere; saved: the core state before a coarse step; A, b, z: the multi-contact position jump; Fm, Fs: F at the
 * midpoint of a kernel step, at the start of a sample; target, again: the collision targets of a sample (see
 * so_advance), of its retake; stamped: 1 where a rising edge is a time-stamped collision (no timing allowance);
 * located: the offset of a located impact in the kernel step, NaN: none; no_stamps: NaN, the stamps of a sample
 * that brings none; part_storage: the constants of a partial step (so_constants_partial), scratch: their
 * factorization; idx: active unknowns; jumped: contacts that jump. */
#define SO_WORK_DOUBLES(X) \
    X(qm, n) X(uf, n) X(gam_k, c) X(gam_f, c) X(y0, c) X(lo, c) X(hi, c) X(P, c) X(closed, m) X(rise, m) \
    X(saved, core) X(A, m * m) X(b, m) X(z, m) X(Fm, r) X(Fs, r) X(target, m) X(again, m) X(stamped, m) \
    X(located, m) X(no_stamps, m) X(part_storage, consts) X(scratch, 2 * n * n)
#define SO_WORK_INDICES(X) X(idx, c) X(jumped, m)

#define SO_WORK_DOUBLE(name, length) double *name;
#define SO_WORK_INDEX(name, length) int32_t *name;
typedef struct {
    SO_WORK_DOUBLES(SO_WORK_DOUBLE)
    SO_WORK_INDICES(SO_WORK_INDEX)
    int32_t any_located;        /* whether located holds the step's located impacts (else none) */
} so_work;
#undef SO_WORK_DOUBLE
#undef SO_WORK_INDEX

void so_work_bind(so_work *w, void *bytes, const so_dims *d);

/* A state and a scratch space bound for sampling (stepper.c): the binding depends on the dimensions only, so it
 * holds while the integrator of those dimensions is replaced (the adaptive observer's retuned slaves). */
typedef struct so_run so_run;
size_t so_run_bytes(void);
void so_run_bind(so_run *run, const so_integrator *integ, double *state, void *work);
/* so_advance on a run bound once (so_run_bind) instead of at every call: the same samples. */
void so_run_advance(const so_integrator *integ, so_run *run, const double *F, const double *Fdot, const double *chi,
                    const double *counts, const double *stamps, int64_t nsamples);
/* so_active_set of the run's state. */
void so_run_active_set(const so_integrator *integ, const so_run *run, const double *chi, double *out);
/* One sample, as so_advance with nsamples = 1. */
void so_run_sample(const so_integrator *integ, so_run *run, const double *F, const double *Fdot, const double *chi,
                   const double *counts, const double *stamps);
int64_t so_state_size(const so_dims *d);

/* ---- linalg.c ---- */
/* Solve A X = B in place for a dense s x s A (LU, partial pivoting; A and B overwritten, B has
 * ncol columns, row-major). Returns 0, or -1 for a (numerically) singular A. */
int so_lu_solve(int32_t s, double *A, double *B, int32_t ncol);
/* Cholesky A = L L^T in place (lower triangle); -1 when a pivot is <= tiny * scale. */
int so_cholesky(int32_t s, double *A, double tiny);
/* Solve L L^T X = B (ncol columns) with the factor of so_cholesky. */
void so_cholesky_solve(int32_t s, const double *L, double *B, int32_t ncol);
/* Eigenvalues of the symmetric part of A (Jacobi rotations; work: s*s doubles). */
void so_symmetric_eigenvalues(int32_t s, const double *A, double *eig, double *work);

/* ---- kinematics of the contacts (n = 2, the paper's systems, without the loop: the same sums in the same order) ---- */
/* g_i = W_i^T q + w_i */
static inline double so_gap(const so_constants *k, const so_dims *d, int32_t c, int32_t i, const double *q)
{
    const double *H = k->v.H;
    double g = k->v.w[i];
    int32_t l;
    if (d->n == 2) {
        g += H[i] * q[0];
        return g + H[c + i] * q[1];
    }
    for (l = 0; l < d->n; l++) g += H[l * c + i] * q[l];
    return g;
}
/* gamma_col = H_col^T u (col < m: a unilateral contact, else friction contact col - m) */
static inline double so_contact_velocity(const so_constants *k, const so_dims *d, int32_t c, int32_t col,
                                         const double *u)
{
    const double *H = k->v.H;
    double gam = 0.0;
    int32_t l;
    if (d->n == 2) {
        gam += H[col] * u[0];
        return gam + H[c + col] * u[1];
    }
    for (l = 0; l < d->n; l++) gam += H[l * c + col] * u[l];
    return gam;
}
/* all c contact velocities H^T u */
static inline void so_contact_velocities(const so_constants *k, const so_dims *d, int32_t c, const double *u,
                                         double *out)
{
    int32_t l, i;
    for (i = 0; i < c; i++) out[i] = k->v.H[i] * u[0];
    for (l = 1; l < d->n; l++) {
        const double *row = k->v.H + l * c;
        for (i = 0; i < c; i++) out[i] += row[i] * u[l];
    }
}

/* ---- the laws: one function per law (the rows of a step's contact problem inline, here; laws.c) ---- */
/* Generalized Newton law on a closed contact i: 0 <= P _|_ xi >= 0 with xi = gamma(u_{k+1}) + eps gamma(u_k),
 * the row of the step's LCP from the free xi = gamma_i(u_free) + eps gamma_i(u_k). */
static inline void so_newton_impact_row(const so_constants *k, int32_t i, double gam_k, double gam_free, double *y0,
                                        double *lo, double *hi)
{
    *y0 = gam_free + k->v.eps[i] * gam_k;
    *lo = 0.0;
    *hi = INFINITY;
}
/* Coulomb friction with the known normal force on friction contact j: -P_T in h mu lambda_N Sign(gamma_T(u_{k+1})),
 * a box [-h mu lambda_N, h mu lambda_N] on the free gamma_T; 0 (no row) if mu lambda_N = 0. */
static inline int so_coulomb_row(const so_constants *k, int32_t j, double gam_free, double *y0, double *lo,
                                 double *hi)
{
    const double b = k->v.bound[j];
    if (!(b > 0.0)) return 0;
    *y0 = gam_free;
    *lo = -b;
    *hi = b;
    return 1;
}
/* The compliant (Kelvin-Voigt) stops: impulses h lambda of the compressed ones over the step into u_free (lam: m
 * scratch). */
void so_compliant_stops(const so_constants *k, const so_dims *d, int32_t c, const double *q_mid, const double *gam_k,
                        double *lam, double *u_free);
/* The position jump of docs/design.md §3 at the rising edges in w->rise; g_pre on exit, the contacts
 * that jumped in w->jumped; returns their number. */
int32_t so_position_jump(const so_integrator *integ, const so_constants *k, double *q, const double *u,
                      so_work *w);
/* q <- q - X^-1 W_J (W_J^T X^-1 W_J)^-1 g_J for the nj contacts of w->jumped, g_J in g (indexed by contact). */
int so_project_contacts(const so_integrator *integ, const so_constants *k, double *q, const double *g,
                        int32_t nj, so_work *w);

/* ---- solver.c ---- */
/* The contact problem where the active block of G is diagonal and alpha = 1: so_pgs's first sweep from P = 0 is
 * exact, P_a = proj[lo_a, hi_a](-y0_a / G_aa) (P overwritten). Returns the sweeps, 1. */
static inline int32_t so_pgs_uncoupled(const double *G, int32_t ldg, const int32_t *idx, int32_t nact,
                                       const double *y0, const double *lo, const double *hi, double *P)
{
    int32_t a;
    for (a = 0; a < nact; a++) {
        const double next = -y0[a] / G[idx[a] * ldg + idx[a]];
        P[a] = next < lo[a] ? lo[a] : next > hi[a] ? hi[a] : next;
    }
    return 1;
}
/* 1 if alpha = 1 and the block of rows and columns [from, c) of the c x c G has no off-diagonal entry other than 0:
 * so_pgs_uncoupled solves every contact problem of those rows. */
static inline int32_t so_uncoupled(int32_t c, const double *G, double alpha, int32_t from)
{
    int32_t a, b;
    if (alpha != 1.0) return 0;
    for (a = from; a < c; a++)
        for (b = from; b < c; b++)
            if (b != a && G[a * c + b] != 0.0) return 0;
    return 1;
}
int32_t so_pgs(const double *G, int32_t ldg, const int32_t *idx, int32_t nact, const double *y0,
               const double *lo, const double *hi, double *P, double tol, double alpha, int32_t max_iter);

/* ---- constants.c ---- */
int so_constants_compute(so_integrator *integ, so_constants *k, double hk, const so_model_view *model,
                         const double *delta, double contact_stiffness, char *err, size_t errlen);
/* The fine set with its step-dependent part recomputed for a step of hk (a partial step to or from an impact
 * located inside a step); scratch: 2 n n doubles. -1 if M + hk/2 C is singular. */
int so_constants_partial(const so_integrator *integ, so_constants *k, double hk, double *scratch);

/* ---- messages ---- */
/* Python's repr() of a double into out (32 bytes suffice); returns out (csv.c). */
const char *so_repr_double(double x, char *out, size_t len);
/* strtod in the "C" locale, whatever the host's numeric locale (csv.c). */
double so_strtod_c(const char *s, char **end);
void so_message(char *err, size_t errlen, const char *fmt, ...);
/* The nominal value of every parameter of SO_THETA_TABLE into theta (SO_THETA_COUNT). */
void so_theta_nominal(double *theta);
/* The columns of a matrix of this size (0: a vector or a number). */
int64_t so_columns(so_size size, const so_dims *d);
/* The dimensions an entry of this size runs over, as so_layout_field_doc names them ("", "m", "n,n", "theta"). */
const char *so_shape_name(so_size size);

#endif
