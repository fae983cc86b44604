/* The SyncObserver FMU (docs/design.md §3, §7): the slave system driven by F and the collision inputs (the
 * level chi; the onset counter collisions; the time of the latest onset t_collision, applied up to
 * stamp_latency samples late), its outputs q, u, g, g_pre, impacts, jumped and stamps_dropped (the stamps that
 * came later than that), rejected (the onsets the gate refused), rejected_g_pre (the g_pre of the latest) and
 * synchronized; the onset gate's parameters
 * (syncobs.h options; invalid ones are refused when the integrator is made). g_pre, impacts and jumped change in
 * the doStep that sees the collision.
 * F may come with its time derivative (fmi2SetRealInputDerivatives): the steps then use F at their
 * midpoints. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

#define SO_OBSERVER_FIELDS(X) \
    X(jump_tolerance, SO_ONE, SO_PARAMETER) X(jump_tolerance_auto, SO_ONE, SO_PARAMETER) \
    X(gate, SO_ONE, SO_PARAMETER) X(gate_floor, SO_ONE, SO_PARAMETER) \
    X(gate_warmup, SO_ONE, SO_PARAMETER) X(sync_multiple, SO_ONE, SO_PARAMETER) X(sync_rejected, SO_ONE, SO_PARAMETER) \
    X(jumped, SO_M, SO_OUTPUT, SO_BOOLEAN, NULL, "whether the position jump fired at the latest detected collision " \
      "of contact {i} (|g_pre| above the jump tolerance, jump not none)") \
    X(rejected, SO_M, SO_OUTPUT, SO_INTEGER, NULL, "onsets of contact {i} the onset gate rejected (|g_pre| beyond " \
      "the gate): counted, no constraint closed, no jump") \
    X(rejected_g_pre, SO_M, SO_OUTPUT, SO_REAL, "m", "pre-jump contact distance of the latest onset of contact {i} " \
      "the onset gate rejected (0 before any)") \
    X(synchronized, SO_ONE, SO_OUTPUT, SO_BOOLEAN, NULL, "the synchronization signal: every contact with onsets past " \
      "its warm-up, its robust |g_pre| scale within sync_multiple * gate_floor and at most sync_rejected of its " \
      "onsets rejected")

enum { F_FIRST = SO_MODEL_FIELD_COUNT - 1, SO_OBSERVER_IO_FIELDS(SO_FMU_FIELD_ENUM) SO_OBSERVER_FIELDS(SO_FMU_FIELD_ENUM)
       F_COUNT };
static const so_fmu_field fields[] = {SO_MODEL_FIELDS(SO_FMU_MODEL_FIELD) SO_OBSERVER_IO_FIELDS(SO_FMU_FIELD_ENTRY)
                                      SO_OBSERVER_FIELDS(SO_FMU_FIELD_ENTRY)};

static void outputs(so_fmu *fmu, so_fmu_mechanics *mech)
{
    int32_t i;
    so_fmu_mechanics_outputs(fmu, mech, F_q, F_u, F_g);
    for (i = 0; i < fmu->d.m; i++) {
        so_fmu_set_output(fmu, F_g_pre, i, mech->s.g_pre[i]);
        so_fmu_set_output(fmu, F_impacts, i, mech->s.impacts[i]);
        so_fmu_set_output(fmu, F_jumped, i, mech->s.jumped[i] > 0.5 ? 1.0 : 0.0);
        so_fmu_set_output(fmu, F_stamps_dropped, i, mech->s.stamps_dropped[i]);
        so_fmu_set_output(fmu, F_rejected, i, mech->s.rejected[i]);
        so_fmu_set_output(fmu, F_rejected_g_pre, i, mech->s.rejected_g[i]);
    }
    so_fmu_set_output(fmu, F_synchronized, 0, mech->s.synchronized[0] > 0.5 ? 1.0 : 0.0);
}

static int create(so_fmu *fmu)
{
    so_option_view ov;
    double *options = so_fmu_options_new(fmu, sizeof(so_fmu_mechanics), F_h, &ov);
    so_fmu_mechanics *mech = fmu->model;
    double tolerance;
    int32_t i;
    int status = -1;
    if (options == NULL || so_fmu_parameter(fmu, F_jump_tolerance, 1, 0.0, &tolerance) != 0
        || so_fmu_jump_option(fmu, F_jump, ov.jump) != 0)
        goto done;
    so_fmu_observer_options(&ov);
    for (i = 0; i < fmu->d.m; i++) ov.jump_tolerance[i] = tolerance;
    *ov.jump_tolerance_auto = so_fmu_value(fmu, F_jump_tolerance_auto, 0);
    if (so_fmu_stamp_latency(fmu, ov.stamp_latency) != 0) goto done;
    *ov.gate = so_fmu_value(fmu, F_gate, 0);
    *ov.gate_floor = so_fmu_value(fmu, F_gate_floor, 0);
    *ov.gate_warmup = so_fmu_value(fmu, F_gate_warmup, 0);
    *ov.sync_multiple = so_fmu_value(fmu, F_sync_multiple, 0);
    *ov.sync_rejected = so_fmu_value(fmu, F_sync_rejected, 0);
    if (so_fmu_mechanics_create(fmu, mech, options, F_q0, F_u0) != 0) goto done;
    outputs(fmu, mech);
    status = 0;
done:
    free(options);
    return status;
}

static void destroy(void *model) { so_fmu_mechanics_destroy(model); }

static int do_step(so_fmu *fmu, int64_t nsteps, double t_end)
{
    so_fmu_mechanics *mech = fmu->model;
    (void)t_end;
    so_fmu_observer_inputs(fmu, &mech->in);
    so_run_advance(mech->integ, mech->run, mech->in.F, mech->in.Fdot, mech->in.chi, mech->in.count, mech->in.onset,
                   nsteps);
    outputs(fmu, mech);
    return 0;
}

static int64_t state_size(const so_fmu *fmu) { return ((const so_fmu_mechanics *)fmu->model)->state_size; }

static void get_state(const so_fmu *fmu, double *out)
{
    const so_fmu_mechanics *mech = fmu->model;
    memcpy(out, mech->state, sizeof(double) * (size_t)mech->state_size);
}

static int check_state(const so_fmu *fmu, const double *in)
{
    const so_fmu_mechanics *mech = fmu->model;
    int64_t i;
    for (i = 0; i < mech->state_size; i++)
        if (!isfinite(in[i])) {
            so_fmu_log(fmu, fmi2Error, "logStatusError", "the FMU state is refused: state value %lld is not finite",
                       (long long)i);
            return -1;
        }
    return 0;
}

static int set_state(so_fmu *fmu, const double *in)
{
    so_fmu_mechanics *mech = fmu->model;
    memcpy(mech->state, in, sizeof(double) * (size_t)mech->state_size);
    return 0;
}

static double internal_step(const so_fmu *fmu)
{
    return fmu->model != NULL ? ((const so_fmu_mechanics *)fmu->model)->h : 0.0;
}

const so_fmu_kind so_observer_kind = {"observer", fields, F_COUNT, create, destroy, do_step, state_size, get_state,
                                      set_state, check_state, internal_step};
