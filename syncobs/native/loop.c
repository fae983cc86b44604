/* The co-simulation master's step loop (docs/design.md §7): FMI 2.0 calls through plain C function pointers.
 *
 * For a range of communication points t_k = t0 + k h: every instance's outputs in dependency order
 * (fmi2GetReal straight into the row of the block buffer, Integers and Booleans through an int
 * buffer), the moves along the connections, the inputs (fmi2SetReal from the row, the discrete ones
 * only when they changed: the FMU holds the last value set), the slopes of inputs the master knows
 * (fmi2SetRealInputDerivatives, first order, for an FMU that interpolates its inputs) and fmi2DoStep
 * of every instance.
 *
 * The plan is one row of SO_PLAN_COLUMNS int64 per instance, in stepping order (see SO_PLAN_FIELDS);
 * loop_state is {next point k, rows filled in the block, steps done, failed call}. It is updated in
 * place as the loop goes, so it is right whatever stops the caller. */
#include <stdint.h>

#include "fmi2Functions.h"
#include "syncobs.h"

/* The columns of a plan row: per instance its component, the numbers, value references (addresses
 * of uint32 arrays) and block columns of its Real, Integer and Boolean outputs and connected inputs,
 * the slots of its discrete values in the int buffer, its range of moves along the connections
 * (rows of source column, target column), the input derivatives it is handed (their number, value
 * references, the block columns they come from (int64), their orders (fmi2Integer, all 1) and a
 * buffer of doubles for them), and the addresses of its FMI functions. */
#define SO_PLAN_FIELDS(X) \
    X(component) X(n_out_real) X(vr_out_real) X(col_out_real) \
    X(n_out_int) X(vr_out_int) X(n_out_bool) X(vr_out_bool) X(ibuf_out) X(col_out_discrete) \
    X(n_in_real) X(vr_in_real) X(col_in_real) \
    X(n_in_int) X(vr_in_int) X(n_in_bool) X(vr_in_bool) X(ibuf_in) X(col_in_discrete) \
    X(moves_first) X(moves_end) \
    X(n_in_der) X(vr_in_der) X(col_in_der) X(order_in_der) X(buf_in_der) \
    X(fmi2GetReal) X(fmi2SetReal) X(fmi2GetInteger) X(fmi2SetInteger) X(fmi2GetBoolean) X(fmi2SetBoolean) \
    X(fmi2DoStep) X(fmi2SetRealInputDerivatives)

#define SO_PLAN_ENUM(name) P_##name,
#define SO_PLAN_NAME(name) #name,
enum { SO_PLAN_FIELDS(SO_PLAN_ENUM) SO_PLAN_COLUMNS };

SO_API int32_t so_plan_columns(void) { return SO_PLAN_COLUMNS; }

SO_API const char *so_plan_column_name(int32_t i)
{
    static const char *const names[SO_PLAN_COLUMNS] = {SO_PLAN_FIELDS(SO_PLAN_NAME)};
    return i >= 0 && i < SO_PLAN_COLUMNS ? names[i] : NULL;
}

#define FN(p, col, type) ((type)(intptr_t)(p)[col])
#define PTR(p, col, type) ((type)(intptr_t)(p)[col])

/* The failed call: instance u, the plan column of its function. */
static int32_t fail(int64_t *loop_state, int64_t u, int32_t column)
{
    loop_state[3] = 1 + SO_PLAN_COLUMNS * u + column;
    return 0;
}

/* In exchange: fmi2<fn> of instance u (plan row p, component c) on its n values at the value references of plan
 * column vr_col (n == 0: no call); exchange fails where the call returns an error. */
#define CALL_OR_FAIL(fn, vr_col, n, values)                                                                     \
    do {                                                                                                        \
        if ((n) > 0 && FN(p, P_fmi2##fn, fmi2##fn##TYPE *)(c, PTR(p, vr_col, const fmi2ValueReference *),     \
                                                           (size_t)(n), values) > fmi2Warning)                 \
            return fail(loop_state, u, P_fmi2##fn);                                                             \
    } while (0)

/* Outputs, moves and inputs of every instance at one communication point; 0 on a failed call. */
static int32_t exchange(const int64_t *plan, int64_t U, double *block, int64_t C, int32_t *ibuf,
                        const int64_t *moves, int64_t row, int first, int64_t *loop_state)
{
    double *r = block + row * C;
    int64_t u, j;
    for (u = 0; u < U; u++) {
        const int64_t *p = plan + u * SO_PLAN_COLUMNS;
        const fmi2Component c = PTR(p, P_component, fmi2Component);
        const int64_t n_oi = p[P_n_out_int], n_ob = p[P_n_out_bool];
        int32_t *ib = ibuf + p[P_ibuf_out];
        CALL_OR_FAIL(GetReal, P_vr_out_real, p[P_n_out_real], r + p[P_col_out_real]);
        CALL_OR_FAIL(GetInteger, P_vr_out_int, n_oi, ib);
        CALL_OR_FAIL(GetBoolean, P_vr_out_bool, n_ob, ib + n_oi);
        for (j = 0; j < n_oi + n_ob; j++) r[p[P_col_out_discrete] + j] = ib[j];
        for (j = p[P_moves_first]; j < p[P_moves_end]; j++) r[moves[2 * j + 1]] = r[moves[2 * j]];
    }
    for (u = 0; u < U; u++) {
        const int64_t *p = plan + u * SO_PLAN_COLUMNS;
        const fmi2Component c = PTR(p, P_component, fmi2Component);
        const int64_t n_ii = p[P_n_in_int], n_ib = p[P_n_in_bool];
        int32_t *ib = ibuf + p[P_ibuf_in];
        int changed = first;
        CALL_OR_FAIL(SetReal, P_vr_in_real, p[P_n_in_real], r + p[P_col_in_real]);
        if (p[P_n_in_der] > 0) {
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
        CALL_OR_FAIL(SetInteger, P_vr_in_int, n_ii, ib);
        CALL_OR_FAIL(SetBoolean, P_vr_in_bool, n_ib, ib + n_ii);
    }
    return 1;
}
#undef CALL_OR_FAIL

/* See syncobs.h. */
SO_API int32_t so_run_steps(const int64_t *plan, int64_t U, double *block, int64_t B, int64_t C, int32_t *ibuf,
                            const int64_t *moves, int64_t *loop_state, int64_t n_steps, double t0, double h,
                            int64_t every)
{
    for (;;) {
        const int64_t k = loop_state[0], row = loop_state[1];
        double t;
        int64_t u;
        if (!exchange(plan, U, block, C, ibuf, moves, row, k == 0, loop_state)) return -1;
        loop_state[1] = row + 1;
        if (k == n_steps) return 1;
        t = t0 + (double)k * h;
        for (u = 0; u < U; u++) {
            const int64_t *p = plan + u * SO_PLAN_COLUMNS;
            if (FN(p, P_fmi2DoStep, fmi2DoStepTYPE *)(PTR(p, P_component, fmi2Component), t, h, fmi2True) > fmi2Warning) {
                fail(loop_state, u, P_fmi2DoStep);
                return -1;
            }
        }
        loop_state[0] = k + 1;
        loop_state[2] = k + 1;
        if (loop_state[1] == B || (k + 1) % every == 0) return 0;
    }
}
