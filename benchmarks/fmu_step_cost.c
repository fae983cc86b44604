/*
 * fmu_step_cost.c - one communication step of a native syncobs FMU, FMI 2.0 or FMI 3.0, for callgrind:
 * bench_fmi3_cost.py runs it under valgrind --tool=callgrind --toggle-collect=one_step and reports the
 * instructions per step (the inputs set, the doStep) of both versions of the same FMU.
 *
 * Usage: fmu_step_cost 2|3 UNZIPPED_FMU_DIR MODEL_IDENTIFIER TOKEN VR_F VR_CHI N_STEPS
 * Per step k: F = 2, chi = (k / 100) % 2 == 1, doStep(k h, h) with h = 5e-5; prints the steps done and the last
 * status. Nothing of syncobs is linked: the FMU binary is dlopen()ed, its functions resolved before the steps.
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef int (*set_real2)(void *, const unsigned *, size_t, const double *);
typedef int (*set_bool2)(void *, const unsigned *, size_t, const int *);
typedef int (*do_step2)(void *, double, double, int);
typedef int (*set_f64_3)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*set_bool3)(void *, const unsigned *, size_t, const bool *, size_t);
typedef int (*do_step3)(void *, double, double, bool, bool *, bool *, bool *, double *);

static void logger2(void *env, const char *name, int status, const char *category, const char *message, ...)
{
    (void)env; (void)category;
    fprintf(stderr, "%s [%d]: %s\n", name, status, message);
}

static void logger3(void *env, int status, const char *category, const char *message)
{
    (void)env; (void)category;
    fprintf(stderr, "[%d]: %s\n", status, message);
}

typedef struct {
    void *(*allocate)(size_t, size_t);
    void (*free_memory)(void *);
    void *step_finished;
    void *env;
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
} callbacks2;

static void *lib;
static void *c;
static int version;
static unsigned vr_f, vr_chi;
static set_real2 set_real;
static set_bool2 set_bool;
static do_step2 step2;
static set_f64_3 set_f64;
static set_bool3 set_bool_3;
static do_step3 step3;

static void *sym(const char *name)
{
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "no %s\n", name);
        exit(2);
    }
    return f;
}

__attribute__((noinline)) int one_step(long k, double h)
{
    const double F = 2.0;
    const int chi = (k / 100) % 2 == 1;
    if (version == 2) {
        set_real(c, &vr_f, 1, &F);
        set_bool(c, &vr_chi, 1, &chi);
        return step2(c, (double)k * h, h, 1);
    } else {
        const bool chi3 = chi;
        bool event, terminate, early;
        double last;
        set_f64(c, &vr_f, 1, &F, 1);
        set_bool_3(c, &vr_chi, 1, &chi3, 1);
        return step3(c, (double)k * h, h, true, &event, &terminate, &early, &last);
    }
}

int main(int argc, char **argv)
{
    char path[4096], resources[4096];
    long k, n;
    int status = 0;
    const double h = 5e-5;
    if (argc != 8) {
        fprintf(stderr, "usage: %s 2|3 DIR MODEL_IDENTIFIER TOKEN VR_F VR_CHI N_STEPS\n", argv[0]);
        return 2;
    }
    version = atoi(argv[1]);
    vr_f = (unsigned)atoi(argv[5]);
    vr_chi = (unsigned)atoi(argv[6]);
    n = atol(argv[7]);
    snprintf(path, sizeof path, "%s/binaries/%s/%s.so", argv[2], version == 2 ? "linux64" : "x86_64-linux", argv[3]);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    if (version == 2) {
        callbacks2 cb = {calloc, free, NULL, NULL, logger2};
        snprintf(resources, sizeof resources, "file://%s/resources", argv[2]);
        c = ((void *(*)(const char *, int, const char *, const char *, const void *, int, int))sym("fmi2Instantiate"))(
            "cost", 1, argv[4], resources, &cb, 0, 0);
        if (c == NULL) return 2;
        ((int (*)(void *, int, double, double, int, double))sym("fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0);
        ((int (*)(void *))sym("fmi2EnterInitializationMode"))(c);
        ((int (*)(void *))sym("fmi2ExitInitializationMode"))(c);
        set_real = (set_real2)sym("fmi2SetReal");
        set_bool = (set_bool2)sym("fmi2SetBoolean");
        step2 = (do_step2)sym("fmi2DoStep");
    } else {
        snprintf(resources, sizeof resources, "%s/resources/", argv[2]);
        c = ((void *(*)(const char *, const char *, const char *, bool, bool, bool, bool, const unsigned *, size_t,
                        void *, void *, void *))sym("fmi3InstantiateCoSimulation"))(
            "cost", argv[4], resources, false, false, false, false, NULL, 0, NULL, (void *)logger3, NULL);
        if (c == NULL) return 2;
        ((int (*)(void *, bool, double, double, bool, double))sym("fmi3EnterInitializationMode"))(c, false, 0.0, 0.0,
                                                                                                     false, 0.0);
        ((int (*)(void *))sym("fmi3ExitInitializationMode"))(c);
        set_f64 = (set_f64_3)sym("fmi3SetFloat64");
        set_bool_3 = (set_bool3)sym("fmi3SetBoolean");
        step3 = (do_step3)sym("fmi3DoStep");
    }
    for (k = 0; k < n && status == 0; k++) status = one_step(k, h);
    printf("steps=%ld status=%d\n", k, status);
    return status;
}
