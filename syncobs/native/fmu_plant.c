/* The ImpactPlant FMU (docs/design.md §4, §7): the rigid or compliant plant fed F, and its sensors.
 *
 * Outputs q, u (with white noise), g (noise-free), chi and the collision outputs: collisions (the
 * contact onsets counted by the integrator) and t_collision (the time of the latest, located inside its
 * step; -1 before one). chi: for the rigid plant the contacts closed in the coming step
 * (g(q + h/2 u) <= 0), for the compliant plant g <= chi_threshold, delayed by round(chi_delay / h)
 * internal steps. F may come with its time derivative (fmi2SetRealInputDerivatives). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"
#include "sensors.h"

#define SO_PLANT_FIELDS(X) \
    X(q0, SO_N, SO_PARAMETER) X(u0, SO_N, SO_PARAMETER) X(h, SO_ONE, SO_PARAMETER) X(contact, SO_ONE, SO_PARAMETER) \
    X(contact_stiffness, SO_ONE, SO_PARAMETER) X(substeps, SO_ONE, SO_PARAMETER) \
    X(chi_threshold, SO_ONE, SO_PARAMETER) X(chi_delay, SO_ONE, SO_PARAMETER) X(noise_q, SO_ONE, SO_PARAMETER) \
    X(noise_u, SO_ONE, SO_PARAMETER) X(seed, SO_ONE, SO_PARAMETER) \
    X(F, SO_R, SO_INPUT) X(F_rate, SO_R, SO_INPUT) \
    X(q, SO_N, SO_OUTPUT, SO_REAL, "m", "measured position q[{i}]") \
    X(u, SO_N, SO_OUTPUT, SO_REAL, "m/s", "measured velocity u[{i}]") \
    X(g, SO_M, SO_OUTPUT, SO_REAL, "m", "contact distance g[{i}] (noise-free)") \
    X(chi, SO_M, SO_OUTPUT, SO_BOOLEAN, NULL, "detected contact signal of contact {i} (after threshold and delay)") \
    X(collisions, SO_M, SO_OUTPUT, SO_INTEGER, NULL, "onsets of contact {i} so far (the stop closing: g <= 0; a DAQ " \
      "counter channel)") \
    X(t_collision, SO_M, SO_OUTPUT, SO_REAL, "s", "time of the latest onset of contact {i}, located inside its step " \
      "(-1 before one)")

enum { F_FIRST = SO_MODEL_FIELD_COUNT - 1, SO_PLANT_FIELDS(SO_FMU_FIELD_ENUM) F_COUNT };
static const so_fmu_field fields[] = {SO_MODEL_FIELDS(SO_FMU_MODEL_FIELD) SO_PLANT_FIELDS(SO_FMU_FIELD_ENTRY)};

typedef struct {
    so_fmu_mechanics mech;
    int32_t compliant;
    double chi_threshold, noise_q, noise_u;
    so_delay_line delay;
    so_rng rng;
    double *chi;            /* m: the contact signal of the current step */
} so_plant;

/* The contact signal of the current state, before the sensor stage. */
static void contact_signal(so_fmu *fmu, so_plant *plant)
{
    so_fmu_mechanics *mech = &plant->mech;
    int32_t i;
    if (plant->compliant) {
        so_gaps(mech->integ, mech->s.q, mech->in.g);
        for (i = 0; i < fmu->d.m; i++) plant->chi[i] = mech->in.g[i] <= plant->chi_threshold ? 1.0 : 0.0;
    } else {
        so_run_active_set(mech->integ, mech->run, mech->in.chi, plant->chi);
    }
}

/* The sensor stage at step k: delay line, then the outputs with noise. */
static void outputs(so_fmu *fmu, so_plant *plant, int64_t k)
{
    const so_dims *d = &fmu->d;
    int32_t i;
    so_delay_line_push(&plant->delay, plant->chi, k);
    so_fmu_mechanics_outputs(fmu, &plant->mech, F_q, F_u, F_g);
    for (i = 0; i < d->m; i++) {
        const double onset = plant->mech.s.onset_time[i];
        so_fmu_set_output(fmu, F_chi, i, plant->chi[i]);
        so_fmu_set_output(fmu, F_collisions, i, plant->mech.s.impacts[i]);
        so_fmu_set_output(fmu, F_t_collision, i, onset >= 0.0 ? fmu->t0 + onset : -1.0);
    }
    if (plant->noise_q > 0.0)
        for (i = 0; i < d->n; i++)
            so_fmu_set_output(fmu, F_q, i, plant->mech.s.q[i] + plant->noise_q * so_rng_normal(&plant->rng));
    if (plant->noise_u > 0.0)
        for (i = 0; i < d->n; i++)
            so_fmu_set_output(fmu, F_u, i, plant->mech.s.u[i] + plant->noise_u * so_rng_normal(&plant->rng));
}

static int create(so_fmu *fmu)
{
    so_option_view ov;
    double *options = so_fmu_options_new(fmu, sizeof(so_plant), F_h, &ov);
    so_plant *plant = fmu->model;
    const char *contact = so_fmu_item(fmu, F_contact);
    const double substeps = so_fmu_value(fmu, F_substeps, 0), seed = so_fmu_value(fmu, F_seed, 0);
    double delay;
    int status = -1;
    if (options == NULL || so_fmu_parameter(fmu, F_chi_threshold, 0, 0.0, &plant->chi_threshold) != 0
        || so_fmu_parameter(fmu, F_chi_delay, 1, 0.0, &delay) != 0
        || so_fmu_parameter(fmu, F_noise_q, 1, 0.0, &plant->noise_q) != 0
        || so_fmu_parameter(fmu, F_noise_u, 1, 0.0, &plant->noise_u) != 0)
        goto done;
    if (strcmp(contact, "rigid") == 0) {
        *ov.mode = SO_MODE_GEOMETRIC;
        *ov.substeps = 1;
        *ov.contact_stiffness = SO_CONTACT_STIFFNESS;
    } else if (strcmp(contact, "compliant") == 0) {
        *ov.mode = SO_MODE_COMPLIANT;
        if (!(substeps >= 1.0)) {
            so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter substeps = %g must be >= 1", substeps);
            goto done;
        }
        *ov.substeps = substeps;
        if (so_fmu_parameter(fmu, F_contact_stiffness, 1, 1e-300, ov.contact_stiffness) != 0) goto done;
    } else {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter contact = '%s' is not one of rigid, compliant", contact);
        goto done;
    }
    *ov.jump = SO_JUMP_K;
    *ov.adaptive = 1;
    *ov.tol = 1e-12;
    *ov.alpha = 1.0;
    *ov.max_iter = 1000;
    plant->compliant = *ov.mode == SO_MODE_COMPLIANT;
    if (!(delay / *ov.h < 1e7)) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "parameter chi_delay = %g s is more than 1e7 steps", delay);
        goto done;
    }
    plant->delay.delay = (int32_t)floor(delay / *ov.h + 0.5);
    plant->delay.m = fmu->d.m;
    plant->delay.history = calloc((size_t)((plant->delay.delay + 1) * fmu->d.m) + 1, sizeof(double));
    plant->chi = calloc((size_t)fmu->d.m + 1, sizeof(double));
    if (plant->delay.history == NULL || plant->chi == NULL) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "out of memory");
        goto done;
    }
    so_rng_seed(&plant->rng, (uint64_t)(int64_t)seed);
    if (so_fmu_mechanics_create(fmu, &plant->mech, options, F_q0, F_u0) != 0) goto done;
    contact_signal(fmu, plant);
    outputs(fmu, plant, 0);
    status = 0;
done:
    free(options);
    return status;
}

static void destroy(void *model)
{
    so_plant *plant = model;
    so_fmu_mechanics_destroy(&plant->mech);
    free(plant->delay.history);
    free(plant->chi);
}

static int do_step(so_fmu *fmu, int64_t nsteps, double t_end)
{
    so_plant *plant = fmu->model;
    so_fmu_mechanics *mech = &plant->mech;
    int64_t i;
    int32_t j;
    (void)t_end;
    for (j = 0; j < fmu->d.r; j++) {
        mech->in.F[j] = so_fmu_value(fmu, F_F, j);
        mech->in.Fdot[j] = so_fmu_input_rate(fmu, F_F, F_F_rate, j);
    }
    if (plant->delay.delay == 0) {
        so_run_advance(mech->integ, mech->run, mech->in.F, mech->in.Fdot, mech->in.chi, NULL, NULL, nsteps);
    } else {
        /* the delayed signal moves one entry per internal step */
        for (i = 0; i < nsteps; i++) {
            for (j = 0; j < fmu->d.r; j++)
                mech->in.F[j] = so_fmu_value(fmu, F_F, j) + mech->in.Fdot[j] * ((double)i * mech->h);
            so_run_advance(mech->integ, mech->run, mech->in.F, mech->in.Fdot, mech->in.chi, NULL, NULL, 1);
            if (i < nsteps - 1) {
                contact_signal(fmu, plant);
                so_delay_line_push(&plant->delay, plant->chi, fmu->k + i + 1);
            }
        }
    }
    contact_signal(fmu, plant);
    outputs(fmu, plant, fmu->k + nsteps);
    return 0;
}

static int64_t state_size(const so_fmu *fmu)
{
    const so_plant *plant = fmu->model;
    return plant->mech.state_size + (plant->delay.delay + 1) * fmu->d.m + 1 + SO_RNG_DOUBLES;
}

static void get_state(const so_fmu *fmu, double *out)
{
    const so_plant *plant = fmu->model;
    const int64_t hist = (plant->delay.delay + 1) * fmu->d.m;
    memcpy(out, plant->mech.state, sizeof(double) * (size_t)plant->mech.state_size);
    out += plant->mech.state_size;
    memcpy(out, plant->delay.history, sizeof(double) * (size_t)hist);
    out[hist] = plant->delay.pos;
    so_rng_save(&plant->rng, out + hist + 1);
}

/* The state and the delay line must be finite; the RNG words are any bits. */
static int check_state(const so_fmu *fmu, const double *in)
{
    const so_plant *plant = fmu->model;
    const int64_t hist = (plant->delay.delay + 1) * fmu->d.m;
    const double pos = in[plant->mech.state_size + hist];
    int64_t i;
    for (i = 0; i < plant->mech.state_size + hist; i++)
        if (!isfinite(in[i])) {
            so_fmu_log(fmu, fmi2Error, "logStatusError", "the FMU state is refused: state value %lld is not finite",
                       (long long)i);
            return -1;
        }
    if (!(pos >= 0 && pos <= plant->delay.delay && floor(pos) == pos)) {
        so_fmu_log(fmu, fmi2Error, "logStatusError", "the FMU state is refused: delay line position %g", pos);
        return -1;
    }
    return 0;
}

static int set_state(so_fmu *fmu, const double *in)
{
    so_plant *plant = fmu->model;
    const int64_t hist = (plant->delay.delay + 1) * fmu->d.m;
    const double pos = in[plant->mech.state_size + hist];
    memcpy(plant->mech.state, in, sizeof(double) * (size_t)plant->mech.state_size);
    memcpy(plant->delay.history, in + plant->mech.state_size, sizeof(double) * (size_t)hist);
    plant->delay.pos = (int32_t)pos;
    so_rng_load(&plant->rng, in + plant->mech.state_size + hist + 1);
    return 0;
}

static double internal_step(const so_fmu *fmu)
{
    return fmu->model != NULL ? ((const so_plant *)fmu->model)->mech.h : 0.0;
}

const so_fmu_kind so_plant_kind = {"plant", fields, F_COUNT, create, destroy, do_step, state_size, get_state,
                                   set_state, check_state, internal_step};
