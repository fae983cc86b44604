/*
 * two_fmus.c - two source FMUs compiled into one program, as an importer that links FMUs
 * statically does it: every C file of the first FMU compiled with FMI2_FUNCTION_PREFIX A_, of
 * the second with B_, and this host calling A_fmi2... and B_fmi2... (no dlopen).
 * Driven by tests/test_native_fmus.py.
 *
 * Usage:
 *   two_fmus URI_A GUID_A VR_F_A VR_CHI_A VR_Q1_A VR_Q2_A URI_B GUID_B VR_F_B VR_CHI_B VR_Q1_B VR_Q2_B
 *            N_STEPS DT TOGGLE_EVERY PRINT_EVERY
 * (VR_CHI -1: the FMU has no chi input.) The step sequence, for both FMUs in lockstep:
 *   fmi2Instantiate(fmi2CoSimulation, GUID, URI); fmi2SetupExperiment(no tolerance, start 0, no stop);
 *   Enter/ExitInitializationMode;
 *   for k in 0 .. N_STEPS-1:
 *       F[1] = 2 + (k / TOGGLE_EVERY) % 2;  chi[1] = (k / TOGGLE_EVERY) % 2 == 1;  fmi2DoStep(k*DT, DT)
 *       after every PRINT_EVERY-th step: print "A k+1 q1 q2" and "B k+1 q1 q2" (%.17g)
 *   fmi2Terminate; fmi2FreeInstance.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

#define DECLARE_FMI2(P)                                                                                              \
    fmi2InstantiateTYPE P##fmi2Instantiate;                                                                         \
    fmi2SetupExperimentTYPE P##fmi2SetupExperiment;                                                                 \
    fmi2EnterInitializationModeTYPE P##fmi2EnterInitializationMode;                                                 \
    fmi2ExitInitializationModeTYPE P##fmi2ExitInitializationMode;                                                   \
    fmi2SetRealTYPE P##fmi2SetReal;                                                                                 \
    fmi2SetBooleanTYPE P##fmi2SetBoolean;                                                                           \
    fmi2GetRealTYPE P##fmi2GetReal;                                                                                 \
    fmi2DoStepTYPE P##fmi2DoStep;                                                                                   \
    fmi2TerminateTYPE P##fmi2Terminate;                                                                             \
    fmi2FreeInstanceTYPE P##fmi2FreeInstance;

DECLARE_FMI2(A_)
DECLARE_FMI2(B_)

typedef struct {
    const char *label;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization_mode;
    fmi2ExitInitializationModeTYPE *exit_initialization_mode;
    fmi2SetRealTYPE *set_real;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} fmi2_api;

#define API_OF(P, label)                                                                                             \
    {label, P##fmi2Instantiate, P##fmi2SetupExperiment, P##fmi2EnterInitializationMode,                             \
     P##fmi2ExitInitializationMode, P##fmi2SetReal, P##fmi2SetBoolean, P##fmi2GetReal, P##fmi2DoStep,              \
     P##fmi2Terminate, P##fmi2FreeInstance}

typedef struct {
    const fmi2_api *api;
    fmi2Component c;
    fmi2ValueReference vr_F, vr_chi, vr_q[2];
    int has_chi;
} fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", instance ? instance : "?", (int)status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void check(fmi2Status status, const fmu *f, const char *what)
{
    if (status != fmi2OK) {
        fprintf(stderr, "%s: %s returned %d\n", f->api->label, what, (int)status);
        exit(3);
    }
}

static void open_fmu(fmu *f, const fmi2_api *api, char **argv)
{
    long chi = strtol(argv[3], NULL, 10);
    f->api = api;
    f->vr_F = (fmi2ValueReference)strtoul(argv[2], NULL, 10);
    f->has_chi = chi >= 0;
    f->vr_chi = f->has_chi ? (fmi2ValueReference)chi : 0;
    f->vr_q[0] = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    f->vr_q[1] = (fmi2ValueReference)strtoul(argv[5], NULL, 10);
    f->c = api->instantiate(api->label, fmi2CoSimulation, argv[1], argv[0], &callbacks, fmi2False, fmi2False);
    if (f->c == NULL) {
        fprintf(stderr, "%s: fmi2Instantiate failed\n", api->label);
        exit(3);
    }
    check(api->setup_experiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), f, "fmi2SetupExperiment");
    check(api->enter_initialization_mode(f->c), f, "fmi2EnterInitializationMode");
    check(api->exit_initialization_mode(f->c), f, "fmi2ExitInitializationMode");
}

int main(int argc, char **argv)
{
    static const fmi2_api a_api = API_OF(A_, "A"), b_api = API_OF(B_, "B");
    fmu fmus[2];
    long n_steps, toggle, print_every, k;
    double dt;
    int i;
    if (argc != 17) {
        fprintf(stderr, "usage: two_fmus URI_A GUID_A VR_F_A VR_CHI_A VR_Q1_A VR_Q2_A URI_B ... (see the source)\n");
        return 2;
    }
    open_fmu(&fmus[0], &a_api, argv + 1);
    open_fmu(&fmus[1], &b_api, argv + 7);
    n_steps = strtol(argv[13], NULL, 10);
    dt = strtod(argv[14], NULL);
    toggle = strtol(argv[15], NULL, 10);
    print_every = strtol(argv[16], NULL, 10);
    for (k = 0; k < n_steps; k++) {
        fmi2Real F = 2.0 + (double)((k / toggle) % 2);
        fmi2Boolean chi = (k / toggle) % 2 == 1 ? fmi2True : fmi2False;
        for (i = 0; i < 2; i++) {
            fmu *f = &fmus[i];
            check(f->api->set_real(f->c, &f->vr_F, 1, &F), f, "fmi2SetReal");
            if (f->has_chi) check(f->api->set_boolean(f->c, &f->vr_chi, 1, &chi), f, "fmi2SetBoolean");
            check(f->api->do_step(f->c, (double)k * dt, dt, fmi2True), f, "fmi2DoStep");
        }
        if ((k + 1) % print_every == 0) {
            for (i = 0; i < 2; i++) {
                fmi2Real q[2];
                check(fmus[i].api->get_real(fmus[i].c, fmus[i].vr_q, 2, q), &fmus[i], "fmi2GetReal");
                printf("%s %ld %.17g %.17g\n", fmus[i].api->label, k + 1, q[0], q[1]);
            }
        }
    }
    for (i = 0; i < 2; i++) {
        check(fmus[i].api->terminate(fmus[i].c), &fmus[i], "fmi2Terminate");
        fmus[i].api->free_instance(fmus[i].c);
    }
    return 0;
}
