/* The AdaptiveSyncObserver FMU (docs/design.md §11): the observer of fmu_observer.c whose model parameters theta
 * are updated at every detected collision from its pre-impact gap (adaptive.c). Parameters beyond the
 * observer's: the prior standard deviation of each of the SO_THETA_TABLE parameters (0: held at the model's
 * value; force_highpass needs force_highpass_inverse > 0) and the settings of SO_ADAPTIVE_FIELDS; outputs theta and theta_std of all of them (theta_<name>, theta_std_<name>) (the held
 * ones at 1, the offset at 0, with sigma 0) and sigma_g; the model-misfit test (model_misfit: its sigma is then no
 * confidence) and its statistic. stamp_latency and stamps_dropped as the observer's. The slaves jump at every
 * detected collision. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

#define SO_ADAPTIVE_FMU_FIELDS(X) \
    X(prior_std, SO_THETA, SO_PARAMETER) X(gap_noise, SO_ONE, SO_PARAMETER) X(noise_floor, SO_ONE, SO_PARAMETER) \
    X(noise_adaptation, SO_ONE, SO_PARAMETER) X(forgetting, SO_ONE, SO_PARAMETER) \
    X(fd_fraction, SO_ONE, SO_PARAMETER) X(gate, SO_ONE, SO_PARAMETER) X(warmup, SO_ONE, SO_PARAMETER) \
    X(force_highpass_inverse, SO_ONE, SO_PARAMETER) X(misfit_window, SO_ONE, SO_PARAMETER) \
    X(misfit_z, SO_ONE, SO_PARAMETER) \
    X(theta, SO_THETA, SO_OUTPUT, SO_REAL, NULL, "adapted {theta}: {theta_description}") \
    X(theta_std, SO_THETA, SO_OUTPUT, SO_REAL, NULL, "standard deviation of theta_{theta} (0: held)") \
    X(sigma_g, SO_ONE, SO_OUTPUT, SO_REAL, "m", "estimated standard deviation of the pre-impact gap") \
    X(model_misfit, SO_ONE, SO_OUTPUT, SO_BOOLEAN, NULL, "the model-misfit test is raised: the collisions are not " \
      "explained by any theta of the model class, theta_std is no confidence") \
    X(misfit_statistic, SO_ONE, SO_OUTPUT, SO_REAL, "1", "mean normalized innovation squared over the misfit window " \
      "(the test is raised above the upper end of its chi-square band)")

enum { F_FIRST = SO_MODEL_FIELD_COUNT - 1, SO_OBSERVER_IO_FIELDS(SO_FMU_FIELD_ENUM)
       SO_ADAPTIVE_FMU_FIELDS(SO_FMU_FIELD_ENUM) F_COUNT };
static const so_fmu_field fields[] = {SO_MODEL_FIELDS(SO_FMU_MODEL_FIELD) SO_OBSERVER_IO_FIELDS(SO_FMU_FIELD_ENTRY)
                                      SO_ADAPTIVE_FMU_FIELDS(SO_FMU_FIELD_ENTRY)};

typedef struct {
    so_adaptive *a;
    int32_t np, params[SO_THETA_COUNT];
    double theta[SO_THETA_COUNT], std[SO_THETA_COUNT];
    so_fmu_held in;
    double h;
} so_fmu_adaptive;

static void outputs(so_fmu *fmu, so_fmu_adaptive *ad)
{
    const so_dims *d = &fmu->d;
    so_state_view s;
    double full[SO_THETA_COUNT], full_std[SO_THETA_COUNT], sigma, statistic;
    int32_t i;
    so_bind_state(&s, so_adaptive_state(ad->a), d);
    for (i = 0; i < d->n; i++) {
        so_fmu_set_output(fmu, F_q, i, s.q[i]);
        so_fmu_set_output(fmu, F_u, i, s.u[i]);
    }
    so_adaptive_gaps(ad->a, s.q, ad->in.g);
    for (i = 0; i < d->m; i++) {
        so_fmu_set_output(fmu, F_g, i, ad->in.g[i]);
        so_fmu_set_output(fmu, F_g_pre, i, s.g_pre[i]);
        so_fmu_set_output(fmu, F_impacts, i, s.impacts[i]);
        so_fmu_set_output(fmu, F_stamps_dropped, i, s.stamps_dropped[i]);
    }
    so_adaptive_estimate(ad->a, ad->theta, ad->std, &sigma);
    so_theta_nominal(full);
    for (i = 0; i < SO_THETA_COUNT; i++) full_std[i] = 0.0;
    for (i = 0; i < ad->np; i++) {
        full[ad->params[i]] = ad->theta[i];
        full_std[ad->params[i]] = ad->std[i];
    }
    for (i = 0; i < SO_THETA_COUNT; i++) {
        so_fmu_set_output(fmu, F_theta, i, full[i]);
        so_fmu_set_output(fmu, F_theta_std, i, full_std[i]);
    }
    so_fmu_set_output(fmu, F_sigma_g, 0, sigma);
    so_fmu_set_output(fmu, F_model_misfit, 0, (double)so_adaptive_misfit(ad->a, &statistic, NULL));
    so_fmu_set_output(fmu, F_misfit_statistic, 0, statistic);
}

static int create(so_fmu *fmu)
{
    const so_dims *d = &fmu->d;
    so_fmu_adaptive *ad = calloc(1, sizeof(so_fmu_adaptive));
    double *options = calloc((size_t)so_layout_size(SO_LAYOUT_OPTIONS, d) + 1, sizeof(double));
    double *settings = calloc((size_t)so_layout_size(SO_LAYOUT_ADAPTIVE, d) + 1, sizeof(double));
    double *model = so_fmu_model_block(fmu);
    double *q0 = calloc((size_t)d->n, sizeof(double)), *u0 = calloc((size_t)d->n, sizeof(double));
    double prior[SO_THETA_COUNT];
    so_option_view ov;
    so_adaptive_view sv;
    char err[1024];
    int32_t i;
    int status = -1;
    fmu->model = ad;
    if (ad == NULL || options == NULL || settings == NULL || model == NULL || q0 == NULL || u0 == NULL
        || so_fmu_held_new(&ad->in, d) != 0) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "out of memory");
        goto done;
    }
    so_bind_options(&ov, options, d);
    so_bind_adaptive(&sv, settings, d);
    if (so_fmu_parameter(fmu, F_h, 1, 1e-300, ov.h) != 0 || so_fmu_jump_option(fmu, F_jump, ov.jump) != 0) goto done;
    /* the settings as set: so_adaptive_new checks them (so_check_settings) */
#define SO_FMU_SETTING(name) *sv.name = so_fmu_value(fmu, F_##name, 0);
    SO_FMU_SETTING(gap_noise) SO_FMU_SETTING(noise_floor) SO_FMU_SETTING(noise_adaptation) SO_FMU_SETTING(forgetting)
    SO_FMU_SETTING(fd_fraction) SO_FMU_SETTING(warmup) SO_FMU_SETTING(force_highpass_inverse)
    SO_FMU_SETTING(misfit_window) SO_FMU_SETTING(misfit_z) SO_FMU_SETTING(gate)
#undef SO_FMU_SETTING
    *sv.adapt = 1.0;
    so_fmu_observer_options(&ov);
    if (so_fmu_stamp_latency(fmu, ov.stamp_latency) != 0) goto done;
    for (i = 0; i < d->m; i++) ov.jump_tolerance[i] = 0.0;  /* every slave jumps at every collision */
    *ov.jump_tolerance_auto = 0.0;
    for (i = 0; i < SO_THETA_COUNT; i++) {
        const double sd = so_fmu_value(fmu, F_prior_std, i);
        if (!(sd >= 0.0) || !isfinite(sd)) {
            so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter prior_std_%s must be finite and >= 0 (0: held)",
                       so_theta_name(i));
            goto done;
        }
        if (sd > 0.0) {
            ad->params[ad->np] = i;
            prior[ad->np++] = sd;
        }
    }
    if (ad->np == 0) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "every prior_std is 0: nothing to adapt (use SyncObserver)");
        goto done;
    }
    for (i = 0; i < d->n; i++) {
        q0[i] = so_fmu_value(fmu, F_q0, i);
        u0[i] = so_fmu_value(fmu, F_u0, i);
    }
    ad->h = *ov.h;
    ad->a = so_adaptive_new(d, model, options, settings, ad->np, ad->params, prior, 0, NULL, q0, u0, fmu->t0, err,
                            sizeof err);
    if (ad->a == NULL) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "bad parameters: %s", err);
        goto done;
    }
    outputs(fmu, ad);
    status = 0;
done:
    free(options);
    free(settings);
    free(model);
    free(q0);
    free(u0);
    return status;
}

static void destroy(void *model)
{
    so_fmu_adaptive *ad = model;
    so_adaptive_free(ad->a);
    so_fmu_held_free(&ad->in);
}

static int do_step(so_fmu *fmu, int64_t nsteps, double t_end)
{
    so_fmu_adaptive *ad = fmu->model;
    (void)t_end;
    so_fmu_observer_inputs(fmu, &ad->in);
    if (so_adaptive_advance(ad->a, ad->in.F, ad->in.Fdot, ad->in.chi, ad->in.count, ad->in.onset, nsteps) < 0) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "the model at the adapted parameters was refused: %s",
                   so_adaptive_error(ad->a));
        return -1;
    }
    outputs(fmu, ad);
    return 0;
}

static int64_t state_size(const so_fmu *fmu) { return so_adaptive_snapshot_size(((const so_fmu_adaptive *)fmu->model)->a); }

static void get_state(const so_fmu *fmu, double *out) { so_adaptive_save(((const so_fmu_adaptive *)fmu->model)->a, out); }

static int set_state(so_fmu *fmu, const double *in)
{
    so_fmu_adaptive *ad = fmu->model;
    char err[256];
    if (so_adaptive_restore(ad->a, in, err, sizeof err) != 0) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "the FMU state is refused: %s", err);
        return -1;
    }
    outputs(fmu, ad);
    return 0;
}

static double internal_step(const so_fmu *fmu)
{
    return fmu->model != NULL ? ((const so_fmu_adaptive *)fmu->model)->h : 0.0;
}

const so_fmu_kind so_adaptive_kind = {"adaptive", fields, F_COUNT, create, destroy, do_step, state_size, get_state,
                                      set_state, NULL, internal_step};
