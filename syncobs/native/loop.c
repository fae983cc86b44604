/* The co-simulation master's step loop (docs/design.md §7): FMI 2.0 or FMI 3.0 calls through plain C function
 * pointers.
 *
 * For a range of communication points t_k = t0 + k h: every instance's outputs in dependency order
 * (fmi2GetReal / fmi3GetFloat64 straight into the row of the block buffer, Integers and Booleans through an int
 * buffer), the moves along the connections, the inputs (Set from the row, the discrete ones only when they
 * changed: the FMU holds the last value set), the slopes of inputs the master knows (fmi2SetRealInputDerivatives,
 * first order, for an FMU that interpolates its inputs) and the DoStep of every instance.
 *
 * FMI 3.0 (so_run_steps3): the same exchange with the FMI 3.0 getters and setters (an array variable is one value
 * reference for its consecutive values, Booleans are bytes), fmi3DoStep, and the events. A variable clocked by a
 * clock is not exchanged at the points: an instance whose fmi3DoStep says eventHandlingNeeded enters event mode
 * after the step; if its output clock ticked (fmi3GetClock), its clocked outputs are read into the clock buffer
 * (cbuf), moved along the clocked connections, and every target enters event mode, gets its input clock set
 * (fmi3SetClock) and its clocked inputs; then each instance in event mode updates its discrete states
 * (fmi3UpdateDiscreteStates until no further update is needed) and enters step mode again. The clocked outputs
 * are held in cbuf between ticks, and copied into every row. An instance that returns early from fmi3DoStep (at
 * the end of its internal step in which a contact closed) ends the step there for the instances after it in the
 * stepping order: they step to that time, the events are handled there, and every instance goes on to t_{k+1}.
 *
 * The plan is one row of SO_PLAN_COLUMNS int64 per instance, in stepping order (see SO_PLAN_FIELDS);
 * loop_state is {next point k, rows filled in the block, steps done, failed call}. It is updated in
 * place as the loop goes, so it is right whatever stops the caller. */
#include <stdbool.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "fmi3FunctionTypes.h"
#include "syncobs.h"

/* The columns of a plan row: per instance its component, the numbers, value references (addresses
 * of uint32 arrays) and block columns of its Real, Integer and Boolean outputs and connected inputs,
 * the slots of its discrete values in the int buffer, its range of moves along the connections
 * (rows of source column, target column), the input derivatives it is handed (their number, value
 * references, the block columns they come from (int64), their orders (fmi2Integer, all 1) and a
 * buffer of doubles for them), and the addresses of its FMI 2.0 functions. Then what FMI 3.0 adds: the numbers
 * of value references of each group (an array is one), a byte buffer for the Booleans, the instance's clock (its
 * value reference, -1: none), its clocked outputs (Float64, Int32: number of values, of value references, value
 * references), their slots in cbuf and their first block column, its clocked inputs (the same, their slots in
 * cbuf), its int buffer slots for the clocked Int32 values, its range of clocked moves (rows of source slot,
 * target slot in cbuf) and of targets (rows of the instance indices its clock reaches), and the addresses of its
 * FMI 3.0 functions. */
#define SO_PLAN_FIELDS(X) \
    X(component) X(n_out_real) X(vr_out_real) X(col_out_real) \
    X(n_out_int) X(vr_out_int) X(n_out_bool) X(vr_out_bool) X(ibuf_out) X(col_out_discrete) \
    X(n_in_real) X(vr_in_real) X(col_in_real) \
    X(n_in_int) X(vr_in_int) X(n_in_bool) X(vr_in_bool) X(ibuf_in) X(col_in_discrete) \
    X(moves_first) X(moves_end) \
    X(n_in_der) X(vr_in_der) X(col_in_der) X(order_in_der) X(buf_in_der) \
    X(fmi2GetReal) X(fmi2SetReal) X(fmi2GetInteger) X(fmi2SetInteger) X(fmi2GetBoolean) X(fmi2SetBoolean) \
    X(fmi2DoStep) X(fmi2SetRealInputDerivatives) \
    X(nvr_out_real) X(nvr_out_int) X(nvr_out_bool) X(nvr_in_real) X(nvr_in_int) X(nvr_in_bool) X(bbuf) \
    X(clock) X(n_clk_out_real) X(nvr_clk_out_real) X(vr_clk_out_real) X(n_clk_out_int) X(nvr_clk_out_int) \
    X(vr_clk_out_int) X(cbuf_out) X(col_clk_out) \
    X(n_clk_in_real) X(nvr_clk_in_real) X(vr_clk_in_real) X(n_clk_in_int) X(nvr_clk_in_int) X(vr_clk_in_int) \
    X(cbuf_in) X(ibuf_clk) X(cmoves_first) X(cmoves_end) X(targets_first) X(targets_end) \
    X(fmi3GetFloat64) X(fmi3SetFloat64) X(fmi3GetInt32) X(fmi3SetInt32) X(fmi3GetBoolean) X(fmi3SetBoolean) \
    X(fmi3DoStep) X(fmi3EnterEventMode) X(fmi3GetClock) X(fmi3SetClock) X(fmi3UpdateDiscreteStates) \
    X(fmi3EnterStepMode)

#define SO_PLAN_ENUM(name) P_##name,
#define SO_PLAN_NAME(name) #name,
enum { SO_PLAN_FIELDS(SO_PLAN_ENUM) SO_PLAN_COLUMNS };

SO_API int32_t so_plan_columns(void) { return SO_PLAN_COLUMNS; }

SO_API const char *so_plan_column_name(int32_t i)
{
    static const char *const names[SO_PLAN_COLUMNS] = {SO_PLAN_FIELDS(SO_PLAN_NAME)};
    return i >= 0 && i < SO_PLAN_COLUMNS ? names[i] : NULL;
}

/* The exchange and the stepping are written once for both versions and compiled twice, v3 a constant in each
 * (the FMI 2.0 loop has no FMI 3.0 branch left to test). */
#if defined(__GNUC__) || defined(__clang__)
#define SO_SPECIALIZE static inline __attribute__((always_inline))
#else
#define SO_SPECIALIZE static inline
#endif

#define FN(p, col, type) ((type)(intptr_t)(p)[col])
#define PTR(p, col, type) ((type)(intptr_t)(p)[col])

/* Where the clocks' values go between the calls: the clock buffer, the clocked moves (source slot, target slot),
 * the targets of each clock (instance indices), a flag word per instance (EVENT_*) and the time each instance is
 * at within a step (an early return). */
typedef struct {
    double *cbuf;
    const int64_t *cmoves;
    const int64_t *targets;
    int32_t *flags;
    double *times;
} so_clocks;

enum { EVENT_PENDING = 1, EVENT_MODE = 2 };

/* The failed call: instance u, the plan column of its function. */
static int32_t fail(int64_t *loop_state, int64_t u, int32_t column)
{
    loop_state[3] = 1 + SO_PLAN_COLUMNS * u + column;
    return 0;
}

/* Of instance u (plan row p, component c): fmi2<T2>(c, vr, n, values) or fmi3<T3>(c, vr, nvr, values, n) on the
 * value references of plan column vr_col (n == 0: no call); the caller fails where the call returns an error. */
#define CALL_OR_FAIL(v3, T2, T3, vr_col, nvr, n, values2, values3)                                                \
    do {                                                                                                        \
        if ((n) > 0                                                                                             \
            && ((v3) ? FN(p, P_fmi3##T3, fmi3##T3##TYPE *)(c, PTR(p, vr_col, const fmi3ValueReference *),       \
                                                           (size_t)(nvr), values3, (size_t)(n)) > fmi3Warning   \
                     : FN(p, P_fmi2##T2, fmi2##T2##TYPE *)(c, PTR(p, vr_col, const fmi2ValueReference *),       \
                                                           (size_t)(n), values2) > fmi2Warning))                \
            return fail(loop_state, u, (v3) ? P_fmi3##T3 : P_fmi2##T2);                                         \
    } while (0)

/* Outputs, moves and inputs of every instance at one communication point (v3: through the FMI 3.0 functions, the
 * clocked outputs held in cbuf copied into the row); 0 on a failed call. */
SO_SPECIALIZE int32_t exchange(const int64_t *plan, int64_t U, double *block, int64_t C, int32_t *ibuf,
                              const int64_t *moves, int64_t row, int first, int64_t *loop_state, const int v3,
                              const double *cbuf)
{
    double *r = block + row * C;
    int64_t u, j;
    for (u = 0; u < U; u++) {
        const int64_t *p = plan + u * SO_PLAN_COLUMNS;
        void *const c = PTR(p, P_component, void *);
        const int64_t n_oi = p[P_n_out_int], n_ob = p[P_n_out_bool];
        int32_t *ib = ibuf + p[P_ibuf_out];
        bool *bb = v3 ? PTR(p, P_bbuf, bool *) : NULL;
        CALL_OR_FAIL(v3, GetReal, GetFloat64, P_vr_out_real, p[P_nvr_out_real], p[P_n_out_real],
                     r + p[P_col_out_real], r + p[P_col_out_real]);
        CALL_OR_FAIL(v3, GetInteger, GetInt32, P_vr_out_int, p[P_nvr_out_int], n_oi, ib, ib);
        CALL_OR_FAIL(v3, GetBoolean, GetBoolean, P_vr_out_bool, p[P_nvr_out_bool], n_ob, ib + n_oi, bb);
        if (v3) {
            const int64_t n_clk = p[P_n_clk_out_real] + p[P_n_clk_out_int];
            for (j = 0; j < n_ob; j++) ib[n_oi + j] = bb[j];
            for (j = 0; j < n_clk; j++) r[p[P_col_clk_out] + j] = cbuf[p[P_cbuf_out] + j];
        }
        for (j = 0; j < n_oi + n_ob; j++) r[p[P_col_out_discrete] + j] = ib[j];
        for (j = p[P_moves_first]; j < p[P_moves_end]; j++) r[moves[2 * j + 1]] = r[moves[2 * j]];
    }
    for (u = 0; u < U; u++) {
        const int64_t *p = plan + u * SO_PLAN_COLUMNS;
        void *const c = PTR(p, P_component, void *);
        const int64_t n_ii = p[P_n_in_int], n_ib = p[P_n_in_bool];
        int32_t *ib = ibuf + p[P_ibuf_in];
        bool *bb = v3 ? PTR(p, P_bbuf, bool *) : NULL;
        int changed = first;
        CALL_OR_FAIL(v3, SetReal, SetFloat64, P_vr_in_real, p[P_nvr_in_real], p[P_n_in_real], r + p[P_col_in_real],
                     r + p[P_col_in_real]);
        if (!v3 && p[P_n_in_der] > 0) {
            const int64_t *cols = PTR(p, P_col_in_der, const int64_t *);
            double *slopes = PTR(p, P_buf_in_der, double *);
            for (j = 0; j < p[P_n_in_der]; j++) slopes[j] = r[cols[j]];
            if (FN(p, P_fmi2SetRealInputDerivatives, fmi2SetRealInputDerivativesTYPE *)(
                    c, PTR(p, P_vr_in_der, const fmi2ValueReference *), (size_t)p[P_n_in_der],
                    PTR(p, P_order_in_der, const fmi2Integer *), slopes) > fmi2Warning)
                return fail(loop_state, u, P_fmi2SetRealInputDerivatives);
        }
        if (n_ii + n_ib == 0) continue;
        for (j = 0; j < n_ii + n_ib; j++) {
            const int32_t value = (int32_t)r[p[P_col_in_discrete] + j];
            if (ib[j] != value) {
                ib[j] = value;
                changed = 1;
            }
        }
        if (!changed) continue;
        if (v3)
            for (j = 0; j < n_ib; j++) bb[j] = ib[n_ii + j] != 0;
        CALL_OR_FAIL(v3, SetInteger, SetInt32, P_vr_in_int, p[P_nvr_in_int], n_ii, ib, ib);
        CALL_OR_FAIL(v3, SetBoolean, SetBoolean, P_vr_in_bool, p[P_nvr_in_bool], n_ib, ib + n_ii, bb);
    }
    return 1;
}

/* ---- FMI 3.0: the events ------------------------------------------------------------------------------------ */

#define CALL3(fn, ...) (FN(p, P_fmi3##fn, fmi3##fn##TYPE *)(c, __VA_ARGS__) <= fmi3Warning)

/* Instance u in event mode (entered once per event); 0 on a failed call. */
static int32_t enter_event_mode(const int64_t *plan, int64_t u, int32_t *flags, int64_t *loop_state)
{
    const int64_t *p = plan + u * SO_PLAN_COLUMNS;
    if (flags[u] & EVENT_MODE) return 1;
    if (FN(p, P_fmi3EnterEventMode, fmi3EnterEventModeTYPE *)(PTR(p, P_component, void *)) > fmi3Warning)
        return fail(loop_state, u, P_fmi3EnterEventMode);
    flags[u] |= EVENT_MODE;
    return 1;
}

/* The clocked outputs of instance u (plan row p), its clock just ticked, into cbuf; 0 on a failed call. */
static int32_t get_clocked(const int64_t *p, int64_t u, double *cbuf, int32_t *ibuf, int64_t *loop_state)
{
    void *const c = PTR(p, P_component, void *);
    const int64_t n_r = p[P_n_clk_out_real], n_i = p[P_n_clk_out_int];
    double *out = cbuf + p[P_cbuf_out];
    int32_t *ib = ibuf + p[P_ibuf_clk];
    int64_t j;
    if (n_r > 0 && !CALL3(GetFloat64, PTR(p, P_vr_clk_out_real, const fmi3ValueReference *),
                          (size_t)p[P_nvr_clk_out_real], out, (size_t)n_r))
        return fail(loop_state, u, P_fmi3GetFloat64);
    if (n_i > 0 && !CALL3(GetInt32, PTR(p, P_vr_clk_out_int, const fmi3ValueReference *),
                          (size_t)p[P_nvr_clk_out_int], ib, (size_t)n_i))
        return fail(loop_state, u, P_fmi3GetInt32);
    for (j = 0; j < n_i; j++) out[n_r + j] = ib[j];
    return 1;
}

/* Instance t (plan row p) in event mode, its input clock set and its clocked inputs from cbuf; 0 on a failed
 * call. */
static int32_t set_clocked(const int64_t *plan, int64_t t, double *cbuf, int32_t *ibuf, int32_t *flags,
                           int64_t *loop_state)
{
    const int64_t *p = plan + t * SO_PLAN_COLUMNS;
    void *const c = PTR(p, P_component, void *);
    const fmi3ValueReference clock = (fmi3ValueReference)p[P_clock];
    const fmi3Clock ticks = true;
    const int64_t n_r = p[P_n_clk_in_real], n_i = p[P_n_clk_in_int];
    const double *in = cbuf + p[P_cbuf_in];
    int32_t *ib = ibuf + p[P_ibuf_clk];
    int64_t j;
    if (!enter_event_mode(plan, t, flags, loop_state)) return 0;
    if (!CALL3(SetClock, &clock, 1, &ticks)) return fail(loop_state, t, P_fmi3SetClock);
    if (n_r > 0 && !CALL3(SetFloat64, PTR(p, P_vr_clk_in_real, const fmi3ValueReference *),
                          (size_t)p[P_nvr_clk_in_real], in, (size_t)n_r))
        return fail(loop_state, t, P_fmi3SetFloat64);
    for (j = 0; j < n_i; j++) ib[j] = (int32_t)in[n_r + j];
    if (n_i > 0 && !CALL3(SetInt32, PTR(p, P_vr_clk_in_int, const fmi3ValueReference *),
                          (size_t)p[P_nvr_clk_in_int], ib, (size_t)n_i))
        return fail(loop_state, t, P_fmi3SetInt32);
    return 1;
}

/* The discrete states of instance u (in event mode) updated until no further update is needed, then step mode; 0
 * on a failed call, or a request to terminate. */
static int32_t leave_event_mode(const int64_t *p, int64_t u, int64_t *loop_state)
{
    void *const c = PTR(p, P_component, void *);
    fmi3Boolean again = true, terminate = false, nominals, values, next_defined;
    fmi3Float64 next;
    int32_t round;
    for (round = 0; again; round++) {
        if (round == 100 || !CALL3(UpdateDiscreteStates, &again, &terminate, &nominals, &values, &next_defined, &next)
            || terminate)
            return fail(loop_state, u, P_fmi3UpdateDiscreteStates);
    }
    if (FN(p, P_fmi3EnterStepMode, fmi3EnterStepModeTYPE *)(c) > fmi3Warning)
        return fail(loop_state, u, P_fmi3EnterStepMode);
    return 1;
}

/* After the steps to a point: the events of the instances that asked for them; 0 on a failed call. */
static int32_t events(const int64_t *plan, int64_t U, int32_t *ibuf, const so_clocks *clocks, int64_t *loop_state)
{
    int64_t u, j;
    for (u = 0; u < U; u++) {
        const int64_t *p = plan + u * SO_PLAN_COLUMNS;
        void *const c = PTR(p, P_component, void *);
        const fmi3ValueReference clock = (fmi3ValueReference)p[P_clock];
        fmi3Clock ticked = false;
        if (!(clocks->flags[u] & EVENT_PENDING)) continue;
        if (!enter_event_mode(plan, u, clocks->flags, loop_state)) return 0;
        if (p[P_cbuf_out] >= 0 && !CALL3(GetClock, &clock, 1, &ticked)) return fail(loop_state, u, P_fmi3GetClock);
        if (!ticked) continue;
        if (!get_clocked(p, u, clocks->cbuf, ibuf, loop_state)) return 0;
        for (j = p[P_cmoves_first]; j < p[P_cmoves_end]; j++)
            clocks->cbuf[clocks->cmoves[2 * j + 1]] = clocks->cbuf[clocks->cmoves[2 * j]];
        for (j = p[P_targets_first]; j < p[P_targets_end]; j++)
            if (!set_clocked(plan, clocks->targets[j], clocks->cbuf, ibuf, clocks->flags, loop_state)) return 0;
    }
    for (u = 0; u < U; u++) {
        if (clocks->flags[u] & EVENT_MODE && !leave_event_mode(plan + u * SO_PLAN_COLUMNS, u, loop_state)) return 0;
        clocks->flags[u] = 0;
    }
    return 1;
}

/* fmi2DoStep of every instance over [t, t + h]; 0 on a failed call. */
static inline int32_t steps2(const int64_t *plan, int64_t U, double t, double h, int64_t *loop_state)
{
    int64_t u;
    for (u = 0; u < U; u++) {
        const int64_t *p = plan + u * SO_PLAN_COLUMNS;
        if (FN(p, P_fmi2DoStep, fmi2DoStepTYPE *)(PTR(p, P_component, fmi2Component), t, h, fmi2True) > fmi2Warning)
            return fail(loop_state, u, P_fmi2DoStep);
    }
    return 1;
}

/* fmi3DoStep of every instance from t to end, in stepping order, and the events. An instance that returns early
 * (earlyReturn, at lastSuccessfulTime t') ends the step at t' for the instances after it: the events are handled
 * at t', and every instance not at end yet goes on from where it is. 0 on a failed call, or a request to
 * terminate. */
static int32_t steps3(const int64_t *plan, int64_t U, double t, double end, int32_t *ibuf, const so_clocks *clocks,
                      int64_t *loop_state)
{
    double *at = clocks->times;
    int64_t u;
    int32_t reached = 0;
    for (u = 0; u < U; u++) at[u] = t;
    while (!reached) {
        double target = end;
        reached = 1;
        for (u = 0; u < U; u++) {
            const int64_t *p = plan + u * SO_PLAN_COLUMNS;
            void *const c = PTR(p, P_component, void *);
            fmi3Boolean event = false, terminate = false, early = false;
            fmi3Float64 last = target;
            if (!(at[u] < target)) continue;
            if (!CALL3(DoStep, at[u], target - at[u], true, &event, &terminate, &early, &last) || terminate)
                return fail(loop_state, u, P_fmi3DoStep);
            if (event) clocks->flags[u] |= EVENT_PENDING;
            if (early && last > at[u] && last < target) {
                target = last;
                reached = 0;
            }
            at[u] = early ? last : target;
        }
        if (!events(plan, U, ibuf, clocks, loop_state)) return 0;
    }
    return 1;
}
#undef CALL3
#undef CALL_OR_FAIL

SO_SPECIALIZE int32_t run_steps(const int64_t *plan, int64_t U, double *block, int64_t B, int64_t C, int32_t *ibuf,
                                const int64_t *moves, int64_t *loop_state, int64_t n_steps, double t0, double h,
                                int64_t every, const int v3, const so_clocks *clocks)
{
    for (;;) {
        const int64_t k = loop_state[0], row = loop_state[1];
        double t;
        if (!exchange(plan, U, block, C, ibuf, moves, row, k == 0, loop_state, v3, v3 ? clocks->cbuf : NULL))
            return -1;
        loop_state[1] = row + 1;
        if (k == n_steps) return 1;
        t = t0 + (double)k * h;
        if (v3 ? !steps3(plan, U, t, t0 + (double)(k + 1) * h, ibuf, clocks, loop_state)
               : !steps2(plan, U, t, h, loop_state))
            return -1;
        loop_state[0] = k + 1;
        loop_state[2] = k + 1;
        if (loop_state[1] == B || (k + 1) % every == 0) return 0;
    }
}

/* See syncobs.h. */
SO_API int32_t so_run_steps(const int64_t *plan, int64_t U, double *block, int64_t B, int64_t C, int32_t *ibuf,
                            const int64_t *moves, int64_t *loop_state, int64_t n_steps, double t0, double h,
                            int64_t every)
{
    return run_steps(plan, U, block, B, C, ibuf, moves, loop_state, n_steps, t0, h, every, 0, NULL);
}

/* See syncobs.h. */
SO_API int32_t so_run_steps3(const int64_t *plan, int64_t U, double *block, int64_t B, int64_t C, int32_t *ibuf,
                             const int64_t *moves, int64_t *loop_state, int64_t n_steps, double t0, double h,
                             int64_t every, double *cbuf, const int64_t *cmoves, const int64_t *targets,
                             int32_t *flags, double *times)
{
    const so_clocks clocks = {cbuf, cmoves, targets, flags, times};
    return run_steps(plan, U, block, B, C, ibuf, moves, loop_state, n_steps, t0, h, every, 1, &clocks);
}
