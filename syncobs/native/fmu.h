/* The FMI layers of the native FMUs (fmi2.c for FMI 2.0, fmi3.c for FMI 3.0, over the shared instance of
 * fmu_instance.c)
 * and the kinds of FMU behind them (SO_FMU_KINDS: fmu_observer.c, fmu_plant.c, fmu_replay.c, fmu_adaptive.c).
 *
 * An FMU's variables are not declared here: its resources hold a binding file, written by
 * syncobs from the same interface declaration that makes the modelDescription, that lists each
 * variable (value reference, type, causality, variability, start) and the field of the kind it
 * is bound to (a name of the kind's field table below, and an index into it). Every value lives
 * in one array indexed by value reference; a kind reads its parameters and inputs from it and
 * writes its outputs into it.
 */
#ifndef SYNCOBS_FMU_H
#define SYNCOBS_FMU_H

#include <stdarg.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "core.h"

#define SO_BINDING_FILE "syncobs_fmu.txt"
#define SO_BINDING_MAGIC "syncobs-fmu 1"
#define SO_STRING_MAX 4096
/* The most internal steps one fmi2DoStep may take (2^20: 52 s of simulated time at h = 50 us); a longer
 * communication step is refused with fmi2Error rather than run for minutes without a way to cancel it. */
#define SO_FMU_MAX_STEPS (1 << 20)

typedef enum { SO_REAL, SO_INTEGER, SO_BOOLEAN, SO_STRING } so_type;
typedef enum { SO_PARAMETER, SO_INPUT, SO_OUTPUT } so_causality;
/* SO_MODE_EVENT: FMI 3.0's event mode (fmi3.c), between steps. */
typedef enum { SO_MODE_INSTANTIATED, SO_MODE_INITIALIZATION, SO_MODE_STEPPING, SO_MODE_TERMINATED, SO_MODE_EVENT } so_fmu_mode;

/* A field of a kind: its name in binding files, its length, and what it is. An output declares its FMU
 * variables here too (syncobs.fmi.interface reads them with so_fmu_kind_output): their type, unit (NULL: none)
 * and description ({i}: the entry's 1-based index; a field of size SO_THETA is one variable <name>_<theta name>
 * per parameter, {theta} and {theta_description} its name and description, its unit the parameter's). */
typedef struct {
    const char *name;
    so_size size;
    so_causality causality;
    so_type type;
    const char *unit;
    const char *description;
} so_fmu_field;

typedef struct so_fmu so_fmu;

/* How a layer hands a message (plain text) to its host: FMI 2.0's logger takes a format string, FMI 3.0's
 * logMessage plain text. Set by the layer at instantiation. */
typedef void (*so_fmu_sender)(const so_fmu *fmu, fmi2Status status, const char *category, const char *text);

typedef struct {
    const char *name;                 /* "observer", "plant", "replay", "adaptive" */
    const so_fmu_field *fields;
    int32_t nfields;
    /* exitInitializationMode: the model from the parameters (fmu->model, malloc'd), outputs at t0 */
    int (*create)(so_fmu *fmu);
    /* Frees what the model fmu->model holds (also one whose create failed); fmi2.c then frees the model. */
    void (*destroy)(void *model);
    /* Advance by nsteps internal steps (kinds with an internal step) to the time t_end. */
    int (*do_step)(so_fmu *fmu, int64_t nsteps, double t_end);
    /* The dynamic state beyond the values (doubles): size, and copies out and in. */
    int64_t (*state_size)(const so_fmu *fmu);
    void (*get_state)(const so_fmu *fmu, double *out);
    int (*set_state)(so_fmu *fmu, const double *in);
    /* Whether `in` (state_size values) is a state the model can take, before any change: 0, or -1 with the
     * reason logged (NULL: set_state checks). Called before set_state, and by fmi2DeSerializeFMUstate. */
    int (*check_state)(const so_fmu *fmu, const double *in);
    /* The internal step a communication step must be a multiple of (0: any step). */
    double (*internal_step)(const so_fmu *fmu);
} so_fmu_kind;

typedef struct {
    so_type type;
    so_causality causality;
    int32_t fixed;                    /* variability fixed: settable only before exitInitializationMode */
    int32_t field, index;             /* in the kind's field table */
    char *name;                       /* the FMI name, for messages */
    int32_t n_items;                  /* an Enumeration (stored as an Integer of 1 … n_items): its items */
    char **items;
} so_var;

struct so_fmu {
    const so_fmu_kind *kind;
    char *instance_name;
    char *resource_dir;
    fmi2CallbackFunctions callbacks;
    so_fmu_sender send;               /* the layer's way to the host's logger (NULL: none) */
    const char *state_calls;          /* the layer's calls that make FMU states, for the message on a foreign one */
    void *host_env;                   /* FMI 3.0: the instanceEnvironment of logMessage */
    void (*host_log)(void);           /* FMI 3.0: logMessage (fmi3.c casts it back) */
    int32_t fmi3;                     /* the binding file is one of an FMI 3.0 FMU ("fmi 3") */
    int32_t *extent;                  /* by value reference: how many values the FMI 3.0 variable there
                                       * addresses (an array's size; 1 for a scalar; 0 inside an array) */
    uint8_t *access3;                 /* FMI 3.0, by value reference (and time at nvars): fmi3.c's type code and
                                       * what may set it, made at instantiation */
    void *layer;                      /* the layer's own data (fmi3.c: the collision clock; one block, freed with
                                       * the instance) */
    int32_t logging_on;
    so_fmu_mode mode;
    so_dims d;
    int32_t nvars;
    so_var *vars;                     /* by value reference */
    double *values;                   /* by value reference: Reals, Integers and Booleans */
    double *start;                    /* the start values, for fmi2Reset */
    double *derivs;                   /* by value reference: dx/dt of Real inputs for the coming step */
    int8_t *derivs_set;               /* ... and whether the master set it for this step */
    char **strings;                   /* by value reference: Strings (NULL elsewhere) */
    char **start_strings;
    int32_t **vr_of;                  /* per field of the kind: the value reference of each entry */
    uint8_t *access;                  /* by value reference, for the checks of Get/Set: SO_ACCESS_* (fmi2.c) */
    int32_t derivs_lo, derivs_hi;     /* the value references [lo, hi) that hold derivatives set for this step */
    double steps_of[2], steps_h[2];   /* the last two communication steps and internal steps a doStep checked
                                       * (the FMI 3.0 master's t_{k+1} - t_k takes two bit patterns in turn) ... */
    int64_t steps_n[2];               /* ... and their internal steps */
    double t0, stop_time;
    int32_t stop_defined;
    int64_t k;                        /* internal steps done: t = t0 + k h */
    double time;                      /* the current communication point */
    void *model;                      /* the kind's own data, made by create */
};

/* The fields every mechanical kind (observer, plant) starts with: the model of docs/design.md §1. */
#define SO_FMU_MODEL_FIELD(name, size) {#name, size, SO_PARAMETER, SO_REAL, NULL, NULL},
#define SO_FMU_MODEL_ENUM(name, size) SO_FIELD_##name,
enum { SO_MODEL_FIELDS(SO_FMU_MODEL_ENUM) SO_MODEL_FIELD_COUNT };

/* A kind's own fields, X(name, size, causality) or, for an output, X(name, size, SO_OUTPUT, type, unit,
 * description): its table entries and its enum F_<name>. */
#define SO_FMU_FIELD_ROW(name, size, causality, type, unit, description, ...) \
    {#name, size, causality, type, unit, description},
#define SO_FMU_FIELD_ENTRY(...) SO_FMU_FIELD_ROW(__VA_ARGS__, SO_REAL, NULL, NULL, 0)
#define SO_FMU_FIELD_NAME(name, ...) F_##name,
#define SO_FMU_FIELD_ENUM(...) SO_FMU_FIELD_NAME(__VA_ARGS__, 0)

/* The fields both observer kinds (fmu_observer.c, fmu_adaptive.c) have, right after the model fields: the
 * shared observer I/O block (its variables: syncobs.fmi.interface._observer_io). */
#define SO_OBSERVER_IO_FIELDS(X) \
    X(q0, SO_N, SO_PARAMETER) X(u0, SO_N, SO_PARAMETER) X(h, SO_ONE, SO_PARAMETER) X(jump, SO_ONE, SO_PARAMETER) \
    X(stamp_latency, SO_ONE, SO_PARAMETER) \
    X(F, SO_R, SO_INPUT) X(F_rate, SO_R, SO_INPUT) X(chi, SO_M, SO_INPUT) X(collisions, SO_M, SO_INPUT) \
    X(t_collision, SO_M, SO_INPUT) \
    X(q, SO_N, SO_OUTPUT, SO_REAL, "m", "estimated position q[{i}]") \
    X(u, SO_N, SO_OUTPUT, SO_REAL, "m/s", "estimated velocity u[{i}]") \
    X(g, SO_M, SO_OUTPUT, SO_REAL, "m", "estimated contact distance g[{i}]") \
    X(g_pre, SO_M, SO_OUTPUT, SO_REAL, "m", "pre-jump contact distance at the latest detected collision of contact {i} " \
      "(0 before any; updated by the doStep that sees the collision)") \
    X(impacts, SO_M, SO_OUTPUT, SO_INTEGER, NULL, "detected collisions of contact {i} so far") \
    X(stamps_dropped, SO_M, SO_OUTPUT, SO_INTEGER, NULL, "time stamps of contact {i} that came later than " \
      "stamp_latency samples: counted, not applied")
#define SO_FMU_OBSERVER_NAME(name, ...) SO_OBS_##name,
#define SO_FMU_OBSERVER_ENUM(...) SO_FMU_OBSERVER_NAME(__VA_ARGS__, 0)
enum { SO_OBS_FIRST = SO_MODEL_FIELD_COUNT - 1, SO_OBSERVER_IO_FIELDS(SO_FMU_OBSERVER_ENUM) SO_OBSERVER_IO_COUNT };

/* The inputs of a doStep as so_advance takes them, and the contact distances. */
typedef struct {
    double *F, *Fdot, *chi;           /* r, r, m: the held inputs, dF/dt over the step (0: zoh) */
    double *count, *onset;            /* m, m: the observer's collision counters and onset times (so_advance) */
    double *g;                        /* m: contact distances */
} so_fmu_held;
/* Allocate them (one block): 0, or -1 when out of memory. */
int so_fmu_held_new(so_fmu_held *held, const so_dims *d);
void so_fmu_held_free(so_fmu_held *held);

/* What the observer and the plant share: an integrator made from the model fields, its state
 * and scratch, the held inputs. */
typedef struct {
    so_integrator *integ;
    double *state;
    int64_t state_size;
    so_state_view s;
    void *work;
    so_fmu_held in;
    so_run *run;                      /* state and work bound once, for so_run_advance */
    double h;                         /* the internal step */
} so_fmu_mechanics;

/* The integrator with `options` (an SO_OPTION_FIELDS block), the state at (q0, u0) from the fields
 * q0_field, u0_field; 0, or -1 with the reason logged. */
int so_fmu_mechanics_create(so_fmu *fmu, so_fmu_mechanics *mech, double *options, int32_t q0_field,
                            int32_t u0_field);
void so_fmu_mechanics_destroy(so_fmu_mechanics *mech);
/* The start of an observer's or a plant's create: its model of model_size bytes (zeroed, into fmu->model) and an
 * options block bound to *ov holding the internal step h from the parameter field h_field. The block (the caller
 * frees it), or NULL with the reason logged. */
double *so_fmu_options_new(so_fmu *fmu, size_t model_size, int32_t h_field, so_option_view *ov);
/* The model block (SO_MODEL_FIELDS) from the kind's first fields (malloc'd; NULL: out of memory). */
double *so_fmu_model_block(const so_fmu *fmu);
/* The jump option of an Enumeration parameter into *out; -1 (logged) for an unknown item. */
int so_fmu_jump_option(so_fmu *fmu, int32_t field, double *out);
/* The options of an observer's switched slave beyond h, jump and its tolerance. */
void so_fmu_observer_options(so_option_view *ov);
/* The Integer parameter stamp_latency of an observer kind (0 ... SO_STAMP_LATENCY_MAX samples) into *out; -1
 * (logged) outside. */
int so_fmu_stamp_latency(so_fmu *fmu, double *out);
/* The inputs of a doStep of an observer kind for so_advance, from its SO_OBSERVER_IO_FIELDS: F and its rate
 * (r), chi (m), the counter values, and the time of the latest onset relative to the step's start (NaN while
 * t_collision is negative: no onset yet) (m). */
void so_fmu_observer_inputs(so_fmu *fmu, so_fmu_held *in);
/* Outputs q, u and g of the current state into the fields. */
void so_fmu_mechanics_outputs(so_fmu *fmu, so_fmu_mechanics *mech, int32_t q_field, int32_t u_field,
                              int32_t g_field);
/* A parameter that must be finite (and >= lo when lower is set); -1 with a message otherwise. */
int so_fmu_parameter(so_fmu *fmu, int32_t field, int lower, double lo, double *out);

/* The kinds, so_<name>_kind, each in fmu_<name>.c: fmi2.c's table of kinds, read by so_fmu_kind_field. */
#define SO_FMU_KINDS(X) X(observer) X(plant) X(replay) X(adaptive)
#define SO_FMU_KIND_EXTERN(name) extern const so_fmu_kind so_##name##_kind;
SO_FMU_KINDS(SO_FMU_KIND_EXTERN)

/* Field `index` of the kind named `kind`: its name and causality ("parameter", "input" or "output"; static
 * strings); 1, or 0 past its last field, or -1 for an unknown kind or a NULL argument. What syncobs checks its
 * FMU declarations against. */
SO_API int32_t so_fmu_kind_field(const char *kind, int32_t index, const char **name, const char **causality);
/* The FMU variables field `index` of the kind named `kind` declares, if it is an output: the dimension its entries
 * run over (so_layout_field_doc's shape: "" for one variable, "n", "m", "r", "theta"), the type ("Real",
 * "Integer", "Boolean"), the unit ("" for none) and the description (so_fmu_field); static strings. 1 for an
 * output, 0 for another field or past the last, -1 for an unknown kind or a NULL argument. */
SO_API int32_t so_fmu_kind_output(const char *kind, int32_t index, const char **shape, const char **vartype,
                                  const char **unit, const char **description);

/* Messages through the layer's sender: errors always, the rest when logging is on. */
void so_fmu_log(const so_fmu *fmu, fmi2Status status, const char *category, const char *fmt, ...);
void so_fmu_vlog(const so_fmu *fmu, fmi2Status status, const char *category, const char *fmt, va_list ap);
/* Log an error (category logStatusError) and return fmi2Error; a NULL fmu logs nothing. */
fmi2Status so_fmu_fail(const so_fmu *fmu, const char *fmt, ...);
/* The value of entry `index` of field `field` (a parameter or an input). Inline, as the other two accessors of
 * every step below: a call each would cost more than the access. */
static inline double so_fmu_value(const so_fmu *fmu, int32_t field, int32_t index)
{
    return fmu->values[fmu->vr_of[field][index]];
}
const char *so_fmu_string(const so_fmu *fmu, int32_t field);
/* The time derivative of entry `index` of input field `field` over the coming step: the one the master
 * passed with fmi2SetRealInputDerivatives for this step, else the input field `rate_field` (0 unless connected). */
static inline double so_fmu_input_rate(const so_fmu *fmu, int32_t field, int32_t rate_field, int32_t index)
{
    const int32_t vr = fmu->vr_of[field][index];
    return fmu->derivs_set[vr] ? fmu->derivs[vr] : so_fmu_value(fmu, rate_field, index);
}
/* The name of the item an Enumeration parameter is set to (its values are checked when set). */
const char *so_fmu_item(const so_fmu *fmu, int32_t field);
/* Write an output. */
static inline void so_fmu_set_output(so_fmu *fmu, int32_t field, int32_t index, double value)
{
    fmu->values[fmu->vr_of[field][index]] = value;
}
/* Whole communication steps of the internal step h in `step`, or -1 (logged). */
int64_t so_fmu_steps_in(so_fmu *fmu, double step, double h);

/* ---- the instance below the layers (fmu_instance.c) ---- */

char *so_fmu_copy_string(const char *s);
const char *so_fmu_mode_name(so_fmu_mode mode);
/* The path of a resource location: file:///C:/x, file:/x, file://localhost/x or a plain path, percent-decoded
 * (malloc'd; NULL for another host or out of memory). */
char *so_fmu_path_of_uri(const char *uri);
/* A new instance from resource_dir/syncobs_fmu.txt, whose GUID (instantiation token) must be `guid`; NULL with a
 * message in err. The caller sets its name, sender and mode, and its values with so_fmu_restore_start. */
so_fmu *so_fmu_read_binding(const char *resource_dir, const char *guid, char *err, size_t errlen);
void so_fmu_free(so_fmu *fmu);
/* The kind's model, destroyed and freed (none: nothing to do). */
void so_fmu_destroy_model(so_fmu *fmu);
/* Every value back at its start value, no input derivative set: 0, or -1 when out of memory. */
int so_fmu_restore_start(so_fmu *fmu);

/* An FMU state (fmi2FMUstate, fmi3FMUState): the serialized form of fmu_instance.c, tagged while alive. */
typedef struct {
    uint64_t tag;                     /* SO_STATE_TAG while the state is alive */
    const so_fmu_kind *kind;          /* made by an instance of this kind (of this binary) */
    size_t size;
    unsigned char *bytes;
} so_fmu_state;
#define SO_STATE_TAG 0x736f2d7374617465ULL /* the tag of a so_fmu_state made here */

/* A new, empty state of the instance's kind (NULL: out of memory). */
so_fmu_state *so_fmu_new_state(const so_fmu *fmu);
/* The instance into `state` (its bytes resized): fmi2OK, or fmi2Error when out of memory (nothing logged). */
fmi2Status so_fmu_serialize(const so_fmu *fmu, so_fmu_state *state);
/* Whether bytes[size] is a state this instance can take, before anything changes (else logged, naming `call`). */
fmi2Status so_fmu_check_serialized(so_fmu *fmu, const char *call, const unsigned char *bytes, size_t size);
/* Set a serialized state (checked first); on failure the instance returns to the state it had. */
fmi2Status so_fmu_set_serialized(so_fmu *fmu, const char *call, const unsigned char *bytes, size_t size);

/* The shared steps of the state machines: exitInitializationMode (the model made; fmi2Error, logged by the
 * kind, leaves it unmade), reset (back to instantiated at the start values), and doStep from t by `step` (the
 * checks of the times, logged naming `call`; the inputs' derivatives hold for one step). */
fmi2Status so_fmu_exit_initialization(so_fmu *fmu);
fmi2Status so_fmu_reset(so_fmu *fmu);
fmi2Status so_fmu_do_step(so_fmu *fmu, const char *call, double t, double step);

/* FMU states handed to the host, for the layer's calls (named `call` in messages); *slot is the host's state
 * pointer (NULL: a new state). A state pointer must be one of so_fmu_state made by an instance of this kind. */
fmi2Status so_fmu_check_state_pointer(so_fmu *fmu, const char *call, const so_fmu_state *state);
fmi2Status so_fmu_get_state(so_fmu *fmu, const char *call, void **slot);
fmi2Status so_fmu_set_state(so_fmu *fmu, const char *call, const void *state);
fmi2Status so_fmu_free_state(so_fmu *fmu, const char *call, void **slot);
/* Its size into *needed (when not NULL) and its bytes into out[size] (when not NULL). */
fmi2Status so_fmu_state_bytes(so_fmu *fmu, const char *call, const void *state, unsigned char *out, size_t size,
                              size_t *needed);
fmi2Status so_fmu_deserialize_state(so_fmu *fmu, const char *call, const unsigned char *bytes, size_t size,
                                    void **slot);

/* The values of an instance, by value reference (Reals, Integers, Booleans as doubles), read-only for the
 * caller (the host library's Python side); *nvars receives their number. NULL for a NULL argument. */
SO_API const double *so_fmu_values(fmi2Component c, int32_t *nvars);

#endif
