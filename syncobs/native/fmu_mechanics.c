/* What the observer and the plant FMUs share: the model of docs/design.md §1 from their parameters,
 * the integrator, the state it advances and the kinematic outputs. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

int so_fmu_parameter(so_fmu *fmu, int32_t field, int lower, double lo, double *out)
{
    const double v = so_fmu_value(fmu, field, 0);
    char text[32];
    if (!isfinite(v) || (lower && !(v >= lo))) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter %s = %s must be %s", fmu->kind->fields[field].name,
                   so_repr_double(v, text, sizeof text),
                   !lower ? "finite" : lo == 0.0 ? "finite and >= 0" : "positive and finite");
        return -1;
    }
    *out = v;
    return 0;
}

double *so_fmu_model_block(const so_fmu *fmu)
{
    const so_dims *d = &fmu->d;
    double *model = calloc((size_t)so_layout_size(SO_LAYOUT_MODEL, d) + 1, sizeof(double));
    int32_t f, i;
    int64_t off = 0;
    if (model == NULL) return NULL;
    /* the model fields come first in the kind's table, in the order of SO_MODEL_FIELDS */
    for (f = 0; f < SO_MODEL_FIELD_COUNT; f++) {
        const int64_t len = so_dim(fmu->kind->fields[f].size, d);
        for (i = 0; i < len; i++) model[off + i] = so_fmu_value(fmu, f, i);
        off += len;
    }
    return model;
}

int so_fmu_jump_option(so_fmu *fmu, int32_t field, double *out)
{
    const char *jump = so_fmu_item(fmu, field);
    if (strcmp(jump, "K") == 0) *out = SO_JUMP_K;
    else if (strcmp(jump, "M") == 0) *out = SO_JUMP_M;
    else if (strcmp(jump, "none") == 0) *out = SO_JUMP_NONE;
    else {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter jump = '%s' is not one of K, M, none", jump);
        return -1;
    }
    return 0;
}

void so_fmu_observer_options(so_option_view *ov)
{
    *ov->mode = SO_MODE_SWITCHED;
    *ov->contact_stiffness = SO_CONTACT_STIFFNESS;
    *ov->substeps = 1;
    *ov->adaptive = 1;
    *ov->tol = 1e-12;
    *ov->alpha = 1.0;
    *ov->max_iter = 1000;
    *ov->stamp_latency = 20;
}

int so_fmu_stamp_latency(so_fmu *fmu, double *out)
{
    const double v = so_fmu_value(fmu, SO_OBS_stamp_latency, 0);
    char err[256];
    if (so_check_setting(SO_LAYOUT_OPTIONS, "stamp_latency", v, err, sizeof err) != SO_FAULT_NONE) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "%s", err);
        return -1;
    }
    *out = v;
    return 0;
}

void so_fmu_observer_inputs(so_fmu *fmu, so_fmu_held *in)
{
    int32_t i;
    for (i = 0; i < fmu->d.r; i++) {
        in->F[i] = so_fmu_value(fmu, SO_OBS_F, i);
        in->Fdot[i] = so_fmu_input_rate(fmu, SO_OBS_F, SO_OBS_F_rate, i);
    }
    for (i = 0; i < fmu->d.m; i++) {
        const double tc = so_fmu_value(fmu, SO_OBS_t_collision, i);
        in->chi[i] = so_fmu_value(fmu, SO_OBS_chi, i) != 0.0;
        in->count[i] = so_fmu_value(fmu, SO_OBS_collisions, i);
        in->onset[i] = tc >= 0.0 ? tc - fmu->time : NAN;
    }
}

int so_fmu_held_new(so_fmu_held *held, const so_dims *d)
{
    double *block = calloc((size_t)(2 * d->r + 4 * d->m) + 1, sizeof(double));
    memset(held, 0, sizeof *held);
    if (block == NULL) return -1;
    held->F = block;
    held->Fdot = held->F + d->r;
    held->chi = held->Fdot + d->r;
    held->count = held->chi + d->m;
    held->onset = held->count + d->m;
    held->g = held->onset + d->m;
    return 0;
}

void so_fmu_held_free(so_fmu_held *held)
{
    free(held->F);
    memset(held, 0, sizeof *held);
}

int so_fmu_mechanics_create(so_fmu *fmu, so_fmu_mechanics *mech, double *options, int32_t q0_field,
                            int32_t u0_field)
{
    const so_dims *d = &fmu->d;
    double *model = so_fmu_model_block(fmu);
    char err[1024];
    int32_t i;
    so_option_view ov;
    memset(mech, 0, sizeof *mech);
    if (model == NULL) return so_fmu_log(fmu, fmi2Error, "logStatusError", "out of memory"), -1;
    mech->integ = so_integrator_new(d, model, options, err, sizeof err);
    free(model);
    if (mech->integ == NULL) return so_fmu_log(fmu, fmi2Error, "logStatusError", "bad parameters: %s", err), -1;
    so_bind_options(&ov, options, d);
    mech->h = *ov.h;
    mech->state_size = so_state_size(d);
    mech->state = calloc((size_t)mech->state_size, sizeof(double));
    mech->work = malloc((size_t)so_work_bytes(d));
    mech->run = malloc(so_run_bytes());
    if (so_fmu_held_new(&mech->in, d) != 0 || !mech->state || !mech->work || !mech->run)
        return so_fmu_log(fmu, fmi2Error, "logStatusError", "out of memory"), -1;
    so_bind_state(&mech->s, mech->state, d);
    so_run_bind(mech->run, mech->integ, mech->state, mech->work);
    for (i = 0; i < d->n; i++) {
        mech->s.q[i] = so_fmu_value(fmu, q0_field, i);
        mech->s.u[i] = so_fmu_value(fmu, u0_field, i);
    }
    for (i = 0; i < d->m; i++) mech->s.onset_time[i] = mech->s.count_seen[i] = mech->s.stamp_time[i] = -1.0;
    return 0;
}

double *so_fmu_options_new(so_fmu *fmu, size_t model_size, int32_t h_field, so_option_view *ov)
{
    double *options = calloc((size_t)so_layout_size(SO_LAYOUT_OPTIONS, &fmu->d) + 1, sizeof(double));
    fmu->model = calloc(1, model_size);
    if (fmu->model == NULL || options == NULL) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "out of memory");
        free(options);
        return NULL;
    }
    so_bind_options(ov, options, &fmu->d);
    if (so_fmu_parameter(fmu, h_field, 1, 1e-300, ov->h) != 0) {
        free(options);
        return NULL;
    }
    return options;
}

void so_fmu_mechanics_destroy(so_fmu_mechanics *mech)
{
    so_integrator_free(mech->integ);
    free(mech->state);
    free(mech->work);
    free(mech->run);
    so_fmu_held_free(&mech->in);
    memset(mech, 0, sizeof *mech);
}

void so_fmu_mechanics_outputs(so_fmu *fmu, so_fmu_mechanics *mech, int32_t q_field, int32_t u_field,
                              int32_t g_field)
{
    const so_dims *d = &fmu->d;
    int32_t i;
    for (i = 0; i < d->n; i++) {
        so_fmu_set_output(fmu, q_field, i, mech->s.q[i]);
        so_fmu_set_output(fmu, u_field, i, mech->s.u[i]);
    }
    so_gaps(mech->integ, mech->s.q, mech->in.g);
    for (i = 0; i < d->m; i++) so_fmu_set_output(fmu, g_field, i, mech->in.g[i]);
}
