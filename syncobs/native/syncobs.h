/* syncobs native core: the numerics of docs/design.md §2–§6 in C99.
 *
 * Every function the host library exports is declared here (or in csv.h, fmu.h) with what it returns, and typed
 * once for Python in native/declarations.py; tests/test_declarations.py compares the three. Integer constants
 * a caller needs (the blocks, modes, jump metrics, status codes) it looks up by name (so_named_constant).
 *
 * Everything that crosses the boundary (to Python through ctypes, to the FMI
 * layer) is a block of doubles with named fields. Each block's fields are
 * declared once, in the X-macro lists below; from a list the C code gets a
 * struct of pointers (so_<block>_view) and a binder, and Python gets the names,
 * offsets and lengths through so_layout_field(). No offset is written twice.
 *
 * Sizes are run-time: n coordinates, r inputs, m unilateral contacts, p friction
 * contacts, c = m + p contact unknowns.
 */
#ifndef SYNCOBS_H
#define SYNCOBS_H

#include <stddef.h>
#include <stdint.h>

#include "so_prefix.h"

/* SO_EXPORT_API is defined when compiling libsyncobs, the library Python loads with ctypes: it
 * exports the so_* functions. In an FMU nothing is marked for export but the fmi2 functions
 * (FMI2_Export of fmi2Functions.h); build.py compiles the FMU binaries with -fvisibility=hidden. */
#if !defined(SO_EXPORT_API)
#define SO_API
#elif defined(_WIN32)
#define SO_API __declspec(dllexport)
#else
#define SO_API __attribute__((visibility("default")))
#endif

#define SO_VERSION "0.2.0"

typedef struct {
    int32_t n, r, m, p;
} so_dims;

/* The size of a field, in terms of the dimensions. */
typedef enum {
    SO_ONE, SO_N, SO_R, SO_M, SO_P, SO_C, SO_NN, SO_NR, SO_NM, SO_NP, SO_NC, SO_CC, SO_MM, SO_CORE, SO_THETA,
    SO_RING
} so_size;

/* The onset gate's weight of a collision in its running statistics (scale and rejected share), and the
 * rejections in a row after which a contact's gate starts again from its warm-up (a slave that lost the events
 * must be able to take them again). */
#define SO_GATE_WEIGHT 0.125
#define SO_GATE_PATIENCE 4

/* The default stiffness k_c of the compliant stop, N/m (about 0.3 ms of contact for the paper's mass 2); a
 * valid placeholder where the mode is not compliant. A whole number: callers read it as an integer constant
 * (so_named_constant, group "default"). */
#define SO_CONTACT_STIFFNESS 1e8

/* The largest declared stamp latency (samples): the observer keeps the last SO_STAMP_LATENCY_MAX + 1 samples. */
#define SO_STAMP_LATENCY_MAX 64

/* ---- the blocks ------------------------------------------------------------ */

/* The raw model of docs/design.md §1, row-major matrices (what a user or an FMU host sets): each field's name, size,
 * SI unit (a key of syncobs/fmi/units.py), whether it may be omitted (1: zeros, a dimension no given field
 * sets then 0, as the friction contacts' p) and the description of one entry. Python reads the table through
 * so_layout_field and so_layout_field_doc (the dataclass, the TOML table, the FMU parameters); so_check_model
 * checks it. SO_MODEL_FIELDS(X) gives X(name, size) as the other blocks do. */
#define SO_MODEL_TABLE(Y, X) \
    Y(X, M, SO_NN, "kg", 0, "mass matrix entry") \
    Y(X, C, SO_NN, "N.s/m", 0, "damping matrix entry") \
    Y(X, K, SO_NN, "N/m", 0, "stiffness matrix entry") \
    Y(X, B, SO_NR, "1", 0, "input matrix entry (generalized force per input)") \
    Y(X, W, SO_NM, "1", 0, "contact direction entry (g = W^T q + w)") \
    Y(X, w, SO_M, "m", 0, "contact distance offset") \
    Y(X, restitution, SO_M, "1", 0, "Newton restitution coefficient, in [0, 1]") \
    Y(X, W_T, SO_NP, "1", 1, "friction direction entry (gamma_T = W_T^T u)") \
    Y(X, mu, SO_P, "1", 1, "Coulomb friction coefficient") \
    Y(X, lambda_N, SO_P, "N", 1, "known normal force of the friction contact")
#define SO_FIELD_ONLY(X, name, size, unit, optional, description) X(name, size)
#define SO_FIELD_DOCUMENTED(X, name, size, unit, optional, description) X(name, size, unit, optional, description)
#define SO_MODEL_FIELDS(X) SO_MODEL_TABLE(SO_FIELD_ONLY, X)
#define SO_MODEL_DOCUMENTED(X) SO_MODEL_TABLE(SO_FIELD_DOCUMENTED, X)

/* Settings of an integrator (integers are stored as doubles). The switched mode's onset gate (docs/design.md §3,
 * stepper.c gate_onset): gate, the multiple of a contact's robust g_pre scale beyond which an onset is
 * rejected (0: none); gate_floor (m), the noise floor the gate is never below; gate_warmup, the accepted
 * collisions of a contact before its gate acts; the synchronization signal: sync_multiple, the multiple of
 * gate_floor the robust scale must be within, sync_rejected, the largest share of onsets rejected. */
#define SO_OPTION_FIELDS(X) \
    X(h, SO_ONE) X(mode, SO_ONE) X(jump, SO_ONE) X(jump_tolerance, SO_M) X(jump_tolerance_auto, SO_ONE) \
    X(contact_stiffness, SO_ONE) X(substeps, SO_ONE) X(adaptive, SO_ONE) X(tol, SO_ONE) X(alpha, SO_ONE) \
    X(max_iter, SO_ONE) X(locate_impacts, SO_ONE) X(stamp_latency, SO_ONE) \
    X(gate, SO_ONE) X(gate_floor, SO_ONE) X(gate_warmup, SO_ONE) X(sync_multiple, SO_ONE) X(sync_rejected, SO_ONE)

/* The constants of one step size hk (docs/design.md §2), computed from the model:
 * M~ = M + hk/2 C (damping at the midpoint velocity), A_u = M~^-1 (M - hk/2 C), A_F = hk M~^-1 B,
 * A_q = hk M~^-1 K, H = [W W_T], MinvH = M~^-1 H, G = H^T M~^-1 H, bound = hk mu lambda_N,
 * XW = X^-1 W and S = W^T X^-1 W (X the jump metric), delta the fixed jump tolerance,
 * k_c, d_c the compliant stop. */
#define SO_CONSTANT_FIELDS(X) \
    X(A_u, SO_NN) X(A_F, SO_NR) X(A_q, SO_NN) X(H, SO_NC) X(MinvH, SO_NC) X(G, SO_CC) X(w, SO_M) \
    X(eps, SO_M) X(bound, SO_P) X(XW, SO_NM) X(S, SO_MM) X(delta, SO_M) X(k_c, SO_M) X(d_c, SO_M)

/* The state an integrator advances: positions, velocities, the pre-jump gap of the latest
 * collision and whether it jumped (1) or was within the tolerance (0), the contacts closed in the
 * previous step, collision counts, the time of each contact's latest onset since the run's start (-1
 * before the first: a plant's impact located inside its step), the time since the start in kernel steps of
 * the fine set (an integer), unconverged steps; the onset gate (switched mode, stepper.c gate_onset): the onsets
 * rejected, the robust scale of the accepted g_pre (an exponentially weighted mean |g_pre|, m), the collisions
 * accepted since the contact's gate (re)started, the weighted share of onsets rejected, the rejections in a row,
 * 1 while the level of a rejected onset stays closed (the contact kept open), the g_pre of the latest rejected
 * onset (m), and the synchronization signal (0/1). SO_CORE is their length. */
#define SO_STATE_CORE_FIELDS(X) \
    X(q, SO_N) X(u, SO_N) X(g_pre, SO_M) X(jumped, SO_M) X(chi_prev, SO_M) X(impacts, SO_M) \
    X(onset_time, SO_M) X(clock, SO_ONE) X(unconverged, SO_ONE) X(rejected, SO_M) X(gate_scale, SO_M) \
    X(gate_accepted, SO_M) X(gate_share, SO_M) X(gate_streak, SO_M) X(gate_hold, SO_M) X(rejected_g, SO_M) \
    X(synchronized, SO_ONE)

/* ... the observer's account of its collision inputs (docs/design.md §3): the counter value last seen (-1 before the
 * first), the time of the latest time stamp seen since the run's start (-1 before one), the stamps that came
 * later than the declared latency (counted, not applied); the ring of its last samples, one slot per sample (stepper.c: the core state at its start, its
 * inputs F, Fdot, chi and the collision applied in it per contact, with its offset and the signals that
 * reported it), and the samples held in the ring. */
#define SO_STATE_FIELDS(X) \
    SO_STATE_CORE_FIELDS(X) X(count_seen, SO_M) X(stamp_time, SO_M) X(stamps_dropped, SO_M) \
    X(ring, SO_RING) X(ring_valid, SO_ONE)

/* What an integrator reports about itself. */
#define SO_INFO_FIELDS(X) \
    X(kernel_step, SO_ONE) X(jump_metric, SO_ONE) X(coarse, SO_ONE) X(substeps, SO_ONE)

/* The measurement chain of docs/design.md §4 (sensors.c): chi from g <= chi_threshold, delayed by whole
 * samples and each detected collision by a random 0 ... chi_jitter samples more; F through the DAQ's
 * first-order high-pass (pole a = exp(-2 pi f_c h), 0: none) and its inversion (0: none), a gain,
 * noise; white noise on q and u. One seeded generator: per sample the noise of F, then q, then u
 * (the plant FMU's order); the jitter from a stream of its own. */
#define SO_SENSOR_FIELDS(X) \
    X(chi_threshold, SO_ONE) X(chi_delay, SO_ONE) X(chi_jitter, SO_ONE) X(noise_q, SO_ONE) X(noise_u, SO_ONE) \
    X(noise_F, SO_ONE) X(highpass_pole, SO_ONE) X(inverse_pole, SO_ONE) X(gain, SO_ONE) X(seed, SO_ONE)

/* The adaptive observer of docs/design.md §11 (adaptive.c): its settings. The initial sigma_g of the pre-impact
 * gap and its floor (m), the weight of a collision in the running sigma_g^2, the forgetting factor, the
 * finite-difference step of the perturbed slaves (a fraction of each prior sigma), the outlier gate
 * (predicted standard deviations; inf: none), the seconds before the first update, whether to update (0:
 * sensitivities only), and the corner (Hz) with which the DAQ inverted its force high-pass (0: none; the
 * parameter force_highpass then corrects F for the real corner, force_highpass times that); the model-misfit
 * test: its window (collisions) and the one-sided normal quantile of its chi-square band (3.09: 1e-3). */
#define SO_ADAPTIVE_FIELDS(X) \
    X(gap_noise, SO_ONE) X(noise_floor, SO_ONE) X(noise_adaptation, SO_ONE) X(forgetting, SO_ONE) \
    X(fd_fraction, SO_ONE) X(gate, SO_ONE) X(warmup, SO_ONE) X(adapt, SO_ONE) X(force_highpass_inverse, SO_ONE) \
    X(misfit_window, SO_ONE) X(misfit_z, SO_ONE)

/* The parameters theta it can adapt, declared once: name; nominal value (the model as given); SI unit; the
 * scale and unit they are shown in; the prior standard deviation of the adaptive observer (that of the twin's
 * identification uncertainty, syncobs/twin.py: a uniform on [a, b] has (b - a)/sqrt(12)); whether additive (an
 * offset, 1) or relative (a factor on the model, 0); the bounds an update keeps it in; the description. Factors
 * on the model's matrices and the stop offset (m) act through so_scale_model; force_highpass, the real corner of
 * the DAQ's force high-pass as a factor on the corner it was inverted with, corrects the measured F instead
 * (adaptive.c). The restitution factor is also capped at 1 / max eps. Python reads the table through
 * so_theta_name, so_theta_text and so_theta_value. */
#define SO_THETA_TABLE(X) \
    X(stiffness, 1.0, "1", 1.0, "factor", 0.03, 0, 0.2, 5.0, "factor on the model's stiffness K") \
    X(coupling_stiffness, 1.0, "1", 1.0, "factor", 0.05, 0, 0.2, 5.0, \
      "factor on the off-diagonal entries of K (the mode shapes), after stiffness") \
    X(damping, 1.0, "1", 1.0, "factor", 0.1299038105676658 /* 0.45/sqrt(12) */, 0, 0.0, 20.0, \
      "factor on the model's damping C") \
    X(friction, 1.0, "1", 1.0, "factor", 0.17320508075688773 /* 0.6/sqrt(12) */, 0, 0.0, 20.0, \
      "factor on the friction coefficients mu") \
    X(restitution, 1.0, "1", 1.0, "factor", 0.2886751345948129 /* 1/sqrt(12) */, 0, 0.0, INFINITY, \
      "factor on the restitution coefficients (clipped to [0, 1])") \
    X(stop_offset, 0.0, "m", 1e6, "\xc2\xb5m", 2e-5, 1, -INFINITY, INFINITY, \
      "offset added to the contact distances w") \
    X(force_gain, 1.0, "1", 1.0, "factor", 0.01, 0, 0.2, 5.0, "factor on the input matrix B (the force sensor's gain)") \
    X(force_highpass, 1.0, "1", 1.0, "factor", 0.5, 0, 0.1, 10.0, \
      "real corner of the force high-pass over force_highpass_inverse") \
    X(mass, 1.0, "1", 1.0, "factor", 0.01, 0, 0.2, 5.0, "factor on the masses M and the normal forces lambda_N")
#define SO_THETA_ENUM(name, ...) SO_THETA_##name,
enum { SO_THETA_TABLE(SO_THETA_ENUM) SO_THETA_COUNT };
#undef SO_THETA_ENUM

/* The blocks: the enumerator SO_LAYOUT_<ID>, the name callers look it up by (so_named_constant, group
 * "layout") and its field list. A block is added here, with its list above and its view and binder below. */
#define SO_LAYOUTS(X) \
    X(MODEL, model, SO_MODEL_DOCUMENTED) X(OPTIONS, options, SO_OPTION_FIELDS) \
    X(CONSTANTS, constants, SO_CONSTANT_FIELDS) X(STATE, state, SO_STATE_FIELDS) X(INFO, info, SO_INFO_FIELDS) \
    X(SENSORS, sensors, SO_SENSOR_FIELDS) X(ADAPTIVE, adaptive, SO_ADAPTIVE_FIELDS)
#define SO_LAYOUT_ENUM(id, name, fields) SO_LAYOUT_##id,
typedef enum { SO_LAYOUTS(SO_LAYOUT_ENUM) SO_LAYOUT_COUNT } so_layout;
#undef SO_LAYOUT_ENUM

#define SO_DECLARE_POINTER(name, size) double *name;
typedef struct { SO_MODEL_FIELDS(SO_DECLARE_POINTER) } so_model_view;
typedef struct { SO_OPTION_FIELDS(SO_DECLARE_POINTER) } so_option_view;
typedef struct { SO_CONSTANT_FIELDS(SO_DECLARE_POINTER) } so_constant_view;
typedef struct { SO_STATE_FIELDS(SO_DECLARE_POINTER) } so_state_view;
typedef struct { SO_INFO_FIELDS(SO_DECLARE_POINTER) } so_info_view;
typedef struct { SO_SENSOR_FIELDS(SO_DECLARE_POINTER) } so_sensor_view;
typedef struct { SO_ADAPTIVE_FIELDS(SO_DECLARE_POINTER) } so_adaptive_view;

/* The integrator modes (option `mode`) and position-jump metrics (option `jump`, info `jump_metric`): the
 * enumerator SO_MODE_<ID> / SO_JUMP_<ID> (0, 1, 2 in this order) and the name callers look it up by
 * (so_named_constant, groups "mode" and "jump"). */
#define SO_MODES(X) X(GEOMETRIC, geometric) X(SWITCHED, switched) X(COMPLIANT, compliant)
#define SO_JUMPS(X) X(NONE, none) X(K, K) X(M, M)
#define SO_MODE_ENUM(id, name) SO_MODE_##id,
#define SO_JUMP_ENUM(id, name) SO_JUMP_##id,
enum { SO_MODES(SO_MODE_ENUM) SO_MODE_COUNT };
enum { SO_JUMPS(SO_JUMP_ENUM) SO_JUMP_COUNT };
#undef SO_MODE_ENUM
#undef SO_JUMP_ENUM

/* The status codes of the functions below that return one (each lists those it can return), with the name
 * callers look them up by (so_named_constant, group "status"): SO_OK; SO_FAILED, a call that could not be
 * done (out of memory, an argument out of range, a singular system; the function says which); SO_MODEL_REFUSED,
 * the adaptive observer's model at a new theta failed the checks of so_integrator_new (the slaves keep the
 * model they had; the reason in so_adaptive_error). */
#define SO_STATUSES(X) X(OK, ok, 0) X(FAILED, failed, -1) X(MODEL_REFUSED, model_refused, -2)
#define SO_STATUS_ENUM(id, name, value) SO_##id = value,
enum { SO_STATUSES(SO_STATUS_ENUM) };
#undef SO_STATUS_ENUM

/* Tangential velocity below which a friction contact counts as stuck, m/s. */
#define SO_STICK_VELOCITY 1e-12

/* ---- layouts ------------------------------------------------------------------ */

SO_API const char *so_version(void);
SO_API int64_t so_dim(so_size size, const so_dims *d);
/* Doubles in a block (0 for a layout that is not one of SO_LAYOUTS). */
SO_API int64_t so_layout_size(int32_t layout, const so_dims *d);
/* Field `index` of a block: its name, offset and length. Returns SO_OK, or SO_FAILED past the last field (or
 * for a layout that is not one of SO_LAYOUTS). */
SO_API int32_t so_layout_field(int32_t layout, int32_t index, const so_dims *d, const char **name,
                               int64_t *offset, int64_t *length);
/* Entry `index` of the integer constants callers look up by name instead of by value: its name, returned, its
 * group ("layout": SO_LAYOUTS, "mode": SO_MODES, "jump": SO_JUMPS, "status": SO_STATUSES, "limit":
 * stamp_latency_max, the SO_STAMP_LATENCY_MAX above; "default": contact_stiffness, SO_CONTACT_STIFFNESS) and its
 * value. NULL past the last entry. */
SO_API const char *so_named_constant(int32_t index, const char **group, int64_t *value);

void so_bind_model(so_model_view *v, double *base, const so_dims *d);
void so_bind_options(so_option_view *v, double *base, const so_dims *d);
void so_bind_constants(so_constant_view *v, double *base, const so_dims *d);
void so_bind_state(so_state_view *v, double *base, const so_dims *d);
void so_bind_info(so_info_view *v, double *base, const so_dims *d);
void so_bind_sensors(so_sensor_view *v, double *base, const so_dims *d);
void so_bind_adaptive(so_adaptive_view *v, double *base, const so_dims *d);

/* The SI unit, whether it may be omitted (0 where the block does not say) and the description of field `index`
 * of a block (NULL where the block does not document them: all but the model), and its shape, the dimension
 * of each index ("n,n", "n,r", "m"; "" for one number). Returns 0, or -1 past the last field. */
SO_API int32_t so_layout_field_doc(int32_t layout, int32_t index, const char **shape, const char **unit,
                                   int32_t *optional, const char **description);

/* ---- the checks -------------------------------------------------------------------- */

/* What a check found: SO_FAULT_NONE, or the fault and the syncobs exception (syncobs/exceptions.py) it is
 * raised as in Python. */
#define SO_FAULTS(X) \
    X(NONE, "") X(NONFINITE, "NonFiniteError") X(SYMMETRY, "SymmetryError") X(DEFINITENESS, "DefinitenessError") \
    X(DEPENDENT, "DependentConstraintsError") X(RANGE, "ParameterRangeError") X(SHAPE, "ShapeError")
#define SO_FAULT_ENUM(fault, exception) SO_FAULT_##fault,
typedef enum { SO_FAULTS(SO_FAULT_ENUM) SO_FAULT_COUNT } so_fault;
#undef SO_FAULT_ENUM

/* docs/design.md §1 on a model block (SO_MODEL_FIELDS): SO_FAULT_NONE, or the fault with a message naming the field and
 * its entry (1-based, the FMU parameters' names: "K[1,2]", "mu[2]"). The one check of a model: the integrator,
 * the FMUs and VibroImpactSystem make it. */
SO_API int32_t so_check_model(const so_dims *d, const double *model, char *err, size_t errlen);
/* The one check of the settings: every entry of a block of the layout SO_LAYOUT_OPTIONS (an integrator's options)
 * or SO_LAYOUT_ADAPTIVE (the adaptive observer's settings) in its range. SO_FAULT_NONE, or SO_FAULT_RANGE with a
 * message naming the setting and the value ("gate_floor = -1 must be >= 0 and finite"; an entry of a longer field
 * 1-based: "jump_tolerance[2]"); -1 for another layout or a NULL argument. The integrator, the adaptive observer,
 * the FMUs and the Python settings classes make it. */
SO_API int32_t so_check_settings(int32_t layout, const so_dims *d, const double *block, char *err, size_t errlen);
/* so_check_settings on one value of the setting `name` of the layout; -1 for a name the layout has no range for. */
SO_API int32_t so_check_setting(int32_t layout, const char *name, double value, char *err, size_t errlen);
/* The exception a fault is raised as ("" for none, NULL past the last). */
SO_API const char *so_fault_name(int32_t fault);

/* ---- the integrator -------------------------------------------------------------- */

typedef struct so_integrator so_integrator;

/* Check the model and the options and compute the constants. NULL on error, with a message in err (errlen
 * bytes, NUL-terminated, truncated to fit). */
SO_API so_integrator *so_integrator_new(const so_dims *d, const double *model, const double *options,
                                        char *err, size_t errlen);
SO_API void so_integrator_free(so_integrator *integ);
SO_API void so_integrator_info(const so_integrator *integ, double *info);
SO_API const so_dims *so_integrator_dims(const so_integrator *integ);
/* Bytes of scratch space one caller of so_advance needs. */
SO_API int64_t so_work_bytes(const so_dims *d);

/* The inputs of a sample beyond F and chi (each may be NULL):
 * Fdot (r): dF/dt over the sample; a kernel step uses F + Fdot (t_mid - t_k) (input_hold "foh");
 * counts (m): a counter of contact onsets (a DAQ counter channel); where it rose above what the
 *   observer has seen (its own edges of chi included), the contact is closed for the sample and the
 *   jump made at t_k, even if chi was never sampled closed;
 * stamps (m): the time of the latest onset relative to t_k (NaN: none); a new one (later than the last seen) is
 *   applied at its instant t_c: the observer goes back to the sample that holds t_c (up to stamp_latency samples;
 *   later: counted in stamps_dropped) and takes the samples since again with the impact placed there.
 * A level edge, a counter rise and a stamp of one impact within stamp_latency samples are one collision. */

/* nsamples samples with F, Fdot (r), chi (m) held, counts and stamps (m) for the first: one
 * communication step of an FMU. */
SO_API void so_advance(const so_integrator *integ, double *state, const double *F, const double *Fdot,
                       const double *chi, const double *counts, const double *stamps, int64_t nsamples, void *work);
/* A whole record (F, Fdot: N x r; chi, counts: N x m; t_collision: N x m, the time of each contact's latest
 * onset at t_k = t0 + k h, negative while none, made into the stamps of so_advance); sample k of the outputs
 * is the state at t_k
 * (see stepper.c); since_out and count_out (N x m): at t_k, before its sample is taken, the time of
 * each contact's latest onset since the start (-1 before one) and the onsets counted (a DAQ's edge
 * capture and counter). Every output but q_out and u_out may be NULL: not recorded. Returns SO_OK, or SO_FAILED
 * (see so_run_record_gated). */
SO_API int so_run_record(const so_integrator *integ, double *state, const double *F, const double *Fdot,
                         const double *chi, const double *counts, const double *t_collision, double t0, int64_t N,
                         double *q_out,
                         double *u_out,
                         double *g_out, double *g_pre_out, int8_t *jumped_out, int64_t *impacts_out,
                         int8_t *closed_out, double *since_out, double *count_out);
/* so_run_record with the onset gate's record (each may be NULL): per sample after its collisions the onsets
 * rejected so far and the g_pre of the latest (N x m), the gate in force (N x m, m; +inf while it does not act)
 * and the synchronization signal (N). Both return SO_OK, or SO_FAILED when out of memory (nothing taken). */
SO_API int so_run_record_gated(const so_integrator *integ, double *state, const double *F, const double *Fdot,
                               const double *chi, const double *counts, const double *t_collision, double t0,
                               int64_t N, double *q_out, double *u_out, double *g_out, double *g_pre_out,
                               int8_t *jumped_out, int64_t *impacts_out, int8_t *closed_out, double *since_out,
                               double *count_out, double *rejected_out, double *rejected_g_out, double *gate_out,
                               int8_t *sync_out);
/* The gate in force for contact i of a state (m): max(gate scale, gate_floor) once warm, +inf before or
 * without a gate. */
SO_API double so_gate_of(const so_integrator *integ, const double *state, int32_t i);
/* Contacts closed for the step that starts at `state`, into out (m). */
SO_API void so_active_set(const so_integrator *integ, const double *state, const double *chi, double *out);
/* Contact distances g = W^T q + w (m) of the positions q (n). */
SO_API void so_gaps(const so_integrator *integ, const double *q, double *g);
/* The position jump alone: project q (n) onto {g_J = 0} in the jump metric; J = contacts (nj, 0-based).
 * Returns SO_OK, or SO_FAILED when out of memory, a contact is outside 0 ... m-1 or W_J^T X^-1 W_J is singular
 * (q then unspecified). */
SO_API int so_project(const so_integrator *integ, double *q, const int32_t *contacts, int32_t nj);

/* Projected Gauss-Seidel for a box LCP (see solver.c); the sweeps done, max_iter + 1 if not converged. */
SO_API int32_t so_solve_box_lcp(int32_t c, const double *G, const double *y0, const double *lo, const double *hi,
                                double *P, double tol, double alpha, int32_t max_iter);

/* ---- the adaptive observer (adaptive.c, docs/design.md §11) ------------------------------------------ */

/* Parameter i of SO_THETA_TABLE: its name (NULL past the last); its "unit", "display_unit" or "description"
 * (NULL for another key or past the last); its "nominal", "display_scale", "prior_std", "additive" (1: an
 * offset, 0: a factor), "lo" or "hi" (NaN for another key or past the last). */
SO_API const char *so_theta_name(int32_t i);
SO_API const char *so_theta_text(int32_t i, const char *key);
SO_API double so_theta_value(int32_t i, const char *key);
/* The model (SO_MODEL_FIELDS) with its parameters changed: theta holds SO_THETA_COUNT values (factors 1 and
 * the offset 0: unchanged). M, lambda_N * mass; C * damping; K * stiffness, its off-diagonal entries also *
 * coupling_stiffness; mu * friction; restitution * restitution clipped to [0, 1]; w + stop_offset;
 * B * force_gain. */
SO_API void so_scale_model(const so_dims *d, const double *model, const double *theta, double *out);

typedef struct so_adaptive so_adaptive;

/* An adaptive observer: the slave at theta_0 (the model as given) and one perturbed slave per adapted
 * parameter, all with `options` (switched mode), from (q0, u0) (NULL: zeros) at t0. np parameters (indices
 * of SO_THETA_TABLE), their prior standard deviations, and nd directions T (np x nd, row-major; NULL:
 * nd = np, the identity) of the prior-whitened theta to update in. NULL on error, with a message. */
SO_API so_adaptive *so_adaptive_new(const so_dims *d, const double *model, const double *options,
                                    const double *settings, int32_t np, const int32_t *params, const double *prior,
                                    int32_t nd, const double *T, const double *q0, const double *u0, double t0,
                                    char *err, size_t errlen);
SO_API void so_adaptive_free(so_adaptive *a);
/* The message of the latest failure of so_adaptive_advance or so_adaptive_run_record ("" before one); it stays
 * valid until the next call on `a`. */
SO_API const char *so_adaptive_error(const so_adaptive *a);
/* nsamples samples of every slave as so_advance; an update of theta at each collision the adapted slave
 * detects (theta, theta_std and sigma_g after it). Returns the collisions processed (>= 0), or
 * SO_MODEL_REFUSED if the model at a new theta was refused (the slaves keep their previous model; the reason
 * in so_adaptive_error). */
SO_API int32_t so_adaptive_advance(so_adaptive *a, const double *F, const double *Fdot, const double *chi,
                                   const double *counts, const double *stamps, int64_t nsamples);
/* Contact distances (m) of the positions q (n) in the adapted slave's model. */
SO_API void so_adaptive_gaps(const so_adaptive *a, const double *q, double *g);
/* The adapted slave's state block (SO_STATE_FIELDS). */
SO_API double *so_adaptive_state(so_adaptive *a);
SO_API int64_t so_adaptive_state_size(const so_adaptive *a);
/* The current estimate: theta (np), its standard deviations (np), sigma_g (1); each may be NULL. */
SO_API void so_adaptive_estimate(const so_adaptive *a, double *theta, double *theta_std, double *gap_noise);
/* Where to log each collision (capacity rows; NULL: no log): its time t_k, contact, innovation g_pre - the
 * expected real gap, sensitivities (np), theta and theta_std after it (np each), sigma_g, accepted (0/1).
 * *count counts the rows written. */
SO_API void so_adaptive_log_to(so_adaptive *a, int64_t capacity, double *t, int32_t *contact, double *g,
                               double *J, double *theta, double *theta_std, double *sigma, int8_t *accepted,
                               int64_t *count);
/* Where to log the model-misfit test at each collision (rows as so_adaptive_log_to, which must be called
 * first): the window's mean normalized innovation squared and whether the test is raised (0/1). */
SO_API void so_adaptive_log_misfit_to(so_adaptive *a, double *statistic, int8_t *misfit);
/* The model-misfit verdict: whether the test has been raised at a collision so far (1; it stays), the
 * window's mean normalized innovation squared now (0 before a collision after the warm-up) and the band's
 * upper end, chi^2_{W, 1-alpha} / W (Wilson-Hilferty); statistic and band may be NULL. */
SO_API int32_t so_adaptive_misfit(const so_adaptive *a, double *statistic, double *band);
/* The upper quantile chi^2_{k, p} of the chi-square distribution with k degrees of freedom, p = Phi(z):
 * the Wilson-Hilferty approximation k (1 - 2/(9k) + z sqrt(2/(9k)))^3. */
SO_API double so_chi2_upper(double k, double z);
/* Everything that evolves (every slave's state, z, P, sigma_g, the sample count, the misfit window): its size in doubles, a copy
 * out, and back in (theta follows from z). so_adaptive_restore returns SO_OK, or SO_FAILED with a message in err
 * when a value is not finite, the misfit window's count is not a count, or the model at the restored theta is
 * refused. */
SO_API int64_t so_adaptive_snapshot_size(const so_adaptive *a);
SO_API void so_adaptive_save(const so_adaptive *a, double *out);
SO_API int so_adaptive_restore(so_adaptive *a, const double *snapshot, char *err, size_t errlen);
/* A whole record as so_run_record, for the adapted slave (outputs as there; since/count not recorded). Returns
 * SO_OK; SO_FAILED when out of memory (nothing taken); SO_MODEL_REFUSED when the model at a new theta was refused
 * (the record is taken to its end all the same, with the model in force; the reason in so_adaptive_error). */
SO_API int so_adaptive_run_record(so_adaptive *a, const double *F, const double *Fdot, const double *chi,
                                  const double *counts, const double *t_collision, int64_t N, double *q_out,
                                  double *u_out, double *g_out, double *g_pre_out, int8_t *jumped_out,
                                  int64_t *impacts_out, int8_t *closed_out);

/* ---- the measurement chain (sensors.c) ---------------------------------------------------- */

/* The measurement of a record of the real system (N samples: q, u (N x n), g (N x m), F (N x r)) with the
 * sensor block `sensors` (SO_SENSOR_FIELDS): q_out, u_out, F_out and chi_out (0/1). Returns SO_OK, or SO_FAILED
 * when out of memory. */
SO_API int so_measure(const so_dims *d, int64_t N, const double *sensors, const double *q, const double *u,
                      const double *g, const double *F, double *q_out, double *u_out, double *F_out, int8_t *chi_out);
/* y_k = b0 x_k + b1 x_{k-1} - a1 y_{k-1} along each of the r columns of x (N x r), from rest. */
SO_API void so_first_order_filter(int64_t N, int32_t r, double b0, double b1, double a1, const double *x, double *y);

/* ---- error measures (docs/design.md §6) ------------------------------------------------------- */

/* ||a_k - b_k||_2 per row; a, b of shape (N, n); b NULL: ||a_k||_2 (a_k - 0 is a_k, bit for bit). */
SO_API void so_row_norms(int64_t N, int32_t n, const double *a, const double *b, double *out);
/* sqrt(du^T M du + dq^T K dq) per row. */
SO_API void so_energy_norms(int64_t N, int32_t n, const double *M, const double *K, const double *dq,
                            const double *du, double *out);
/* max_k ||q_k||_2, max_k ||u_k||_2 and max_k sqrt(u_k^T M u_k + q_k^T K q_k) into out[3], N >= 1 (those of
 * so_row_norms and so_energy_norms, bit for bit). */
SO_API void so_reference_scales(int64_t N, int32_t n, const double *M, const double *K, const double *q,
                                const double *u, double *out);
/* One pass over the samples for the peaking-free measure: d_k into d_out (unless NULL); sums[4] = sums of
 * ||dq||, ||du||, ||dx||_E, d. */
SO_API void so_error_terms(int64_t N, int32_t n, const double *M, const double *K, const double *q_hat,
                           const double *u_hat, const double *u_hat_reset, const double *q, const double *u,
                           const double *u_reset, double *d_out, double *sums);
/* The velocity reset map of the peaking-free measure (docs/design.md §6): per sample, over the contacts A that
 * approach (gamma_i < 0) within `window` seconds of closing (g_i <= window |gamma_i|),
 * u+ = u + M^-1 W_A G_AA^-1 (-(1 + eps_A) gamma_A), G = W^T M^-1 W; other samples are copied. MinvW (n x m)
 * and G (m x m) come from the caller. Returns SO_OK, or SO_FAILED when out of memory or a G_AA is singular. */
SO_API int so_reset_map(int64_t N, int32_t n, int32_t m, const double *W, const double *w, const double *eps,
                        const double *MinvW, const double *G, double window, const double *q, const double *u,
                        double *u_out);
/* so_error_terms' sums (d_k not stored) with the reset maps J(x) of (q, u) and J(x^) of (q_hat, u_hat) taken
 * sample by sample as so_reset_map takes them (W, w, eps, MinvW, G, window as there; m = 0: J the identity), in
 * one pass over the four records. Returns SO_OK, or SO_FAILED when out of memory or a G_AA is singular. */
SO_API int so_summary_terms(int64_t N, int32_t n, int32_t m, const double *M, const double *K, const double *W,
                            const double *w, const double *eps, const double *MinvW, const double *G, double window,
                            const double *q_hat, const double *u_hat, const double *q, const double *u,
                            double *sums);

/* ---- the co-simulation master's step loop (loop.c, docs/design.md §7) ---------------------------------- */

/* The columns of a plan row (SO_PLAN_FIELDS of loop.c): their number, and the name of column i (NULL past the
 * last). */
SO_API int32_t so_plan_columns(void);
SO_API const char *so_plan_column_name(int32_t i);
/* Advance from point loop_state[0] until the block (B rows of C columns) is full, a multiple of `every` steps
 * is done (the caller reports progress) or the run is over. Each point k exchanges the values (a row of the
 * block), then, unless k = n_steps, steps every instance over [t_k, t_k + h] with t_k = t0 + k h. Returns 1 when
 * the run is over, 0 when paused, SO_FAILED when an FMI call failed: then loop_state[3] = 1 + so_plan_columns()
 * instance + the plan column of the failed function (fmi2GetReal ... fmi2SetRealInputDerivatives). */
SO_API int32_t so_run_steps(const int64_t *plan, int64_t U, double *block, int64_t B, int64_t C, int32_t *ibuf,
                            const int64_t *moves, int64_t *loop_state, int64_t n_steps, double t0, double h,
                            int64_t every);
/* so_run_steps over FMI 3.0 FMUs (the plan's fmi3 columns), with their events after the steps to a point: cbuf
 * holds the clocked values (each instance's clocked outputs as last read, then its clocked inputs as last set),
 * cmoves the clocked connections (rows of source slot, target slot in cbuf), targets the instances each output
 * clock reaches, flags one int32 per instance (0 between calls), times one double per instance (the time it is at
 * within a step an instance returned early from). A failed call is reported as by so_run_steps (fmi3GetFloat64 ...
 * fmi3EnterStepMode). */
SO_API int32_t so_run_steps3(const int64_t *plan, int64_t U, double *block, int64_t B, int64_t C, int32_t *ibuf,
                             const int64_t *moves, int64_t *loop_state, int64_t n_steps, double t0, double h,
                             int64_t every, double *cbuf, const int64_t *cmoves, const int64_t *targets,
                             int32_t *flags, double *times);

/* ---- the run log's Message records (blockenc.c, docs/design.md §9) ------------------------------------ */

/* A chunk being built: MCAP Message records one after the other (opcode 0x05, record length u64, channel u16,
 * sequence u32 = 0, log_time u64, publish_time u64, data), and per message its (channel, log_time, offset in
 * the chunk) for the MessageIndex records. Sample k of a block of steps first_step ... is at
 * t_k = t0 + (first_step + k) step, s; its publish time rint(t_k 1e9) ns, its log time log_origin + that. Values
 * (k, j) of a block are at values[k * row_stride + j * col_stride]. The appending functions return the chunk's
 * size in bytes after the call, or SO_FAILED when out of memory (the chunk is then as it was). */
typedef struct so_chunk so_chunk;

/* A new empty chunk (NULL when out of memory); freed with so_chunk_free. */
SO_API so_chunk *so_chunk_new(void);
SO_API void so_chunk_free(so_chunk *c);
/* Empty the chunk (its memory is kept for the next one). */
SO_API void so_chunk_clear(so_chunk *c);
/* The records (size bytes) and the index entries (count rows of three int64), valid until the next call on c. */
SO_API const void *so_chunk_data(const so_chunk *c, int64_t *size);
SO_API const int64_t *so_chunk_index(const so_chunk *c, int64_t *count);
/* One message of `length` bytes of data. */
SO_API int64_t so_chunk_message(so_chunk *c, int32_t channel, int64_t log_time, int64_t publish_time,
                                const char *data, int64_t length);
/* One syncobs.Block of the n rows of steps first_step ... (its log and publish time t_0's): instance (1), first_step
 * (2), step (3), t (4, packed), one syncobs.Signal (5) per column: its name (1; the n_signals names one after
 * the other in `names`, of name_lengths bytes) and values (2, packed). */
SO_API int64_t so_block_record(so_chunk *c, int32_t channel, int64_t log_origin, const char *instance,
                               int64_t instance_length, const char *names, const int64_t *name_lengths,
                               int32_t n_signals, double t0, double step, int64_t first_step, int64_t n,
                               const double *values, int64_t row_stride, int64_t col_stride);
/* The rows of a block a view keeps, in order, into rows (n at most): those whose step first_step + k is a
 * multiple of stride, and both rows around every change of a discrete column (the n_discrete columns
 * `discrete`; row 0 is compared with `last`, the discrete values of the previous block's last row when
 * *has_last, else with itself). Updates last and has_last to the block's last row. Returns their number. */
SO_API int64_t so_view_rows(const double *values, int64_t row_stride, int64_t col_stride, int64_t n,
                            int64_t first_step, int64_t stride, const int64_t *discrete, int32_t n_discrete,
                            double *last, int32_t *has_last, int64_t *rows);
/* Bytes of a per-sample message of t and n_values doubles (fields 1 ... n_values + 1, each a tag and 8 bytes). */
SO_API int64_t so_sample_size(int32_t n_values);
/* One per-sample message per row rows[0 ... count-1] of a block: t_k (field 1), then the row's n_values values. */
SO_API int64_t so_sample_records(so_chunk *c, int32_t channel, int64_t log_origin, double t0, double step,
                                 int64_t first_step, const int64_t *rows, int64_t count, int32_t n_values,
                                 const double *values, int64_t row_stride, int64_t col_stride);
/* ||v_k[a] - v_k[b]||_2 of each of the n rows v_k = values + k row_stride, over the column pairs (a[i], b[i]) of
 * each group g (i from ends[g-1], 0 for the first, to ends[g] - 1), the squares summed in order from 0, into
 * out[g n + k]: np.linalg.norm(v[:, a] - v[:, b], axis=1) to the bit for fewer than 8 pairs (numpy sums 8 or more
 * terms pairwise in places). */
SO_API void so_column_distances(const double *values, int64_t row_stride, int64_t n, int32_t groups,
                                const int64_t *ends, const int64_t *a, const int64_t *b, double *out);
/* The CRC-32 of zlib's crc32 (ISO-HDLC: reflected polynomial 0xEDB88320, inverted in and out) of `length` bytes,
 * continuing from crc (0 to start; a value 0 ... 2^32 - 1); with carry-less multiplication where the CPU has it. */
SO_API int64_t so_crc32(const void *data, int64_t length, int64_t crc);

#endif
