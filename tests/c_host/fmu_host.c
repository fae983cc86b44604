/*
 * fmu_host.c - a minimal, Python-free FMI 2.0 co-simulation host for the syncobs FMUs.
 *
 * It proves that the pythonfmu-built FMUs run from a plain C process: dlopen() the FMU
 * binary, resolve the FMI 2.0 functions, instantiate, initialize, step, read outputs.
 * Driven by tests/test_fmu_c_host.py, whose docstring has the run-time recipe.
 *
 * Usage:
 *   fmu_host [--libpython PATH] [--no-finalize] [--instances N] UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID
 *            VR_F1 VR_CHI1 VR_Q1 VR_Q2 [N_STEPS [DT [TOGGLE_EVERY]]]
 *
 * The step sequence (reproduced through fmpy by the test):
 *   fmi2Instantiate(fmi2CoSimulation, GUID, "file://<dir>/resources");
 *   fmi2SetupExperiment(no tolerance, start 0, no stop); Enter/ExitInitializationMode;
 *   for k in 0 .. N_STEPS-1:
 *       F[1] = 2.0;  chi[1] = (k / TOGGLE_EVERY) % 2 == 1;  fmi2DoStep(k*DT, DT)
 *   print "q[1]=%.17g" and "q[2]=%.17g"; fmi2Terminate; fmi2FreeInstance.
 * Defaults: N_STEPS 2000, DT 5e-5, TOGGLE_EVERY 100. With --instances N (1 to 16), N
 * instances of the FMU (one library) are stepped in lockstep; the others' q are printed as
 * "instance I: q[1]=... q[2]=..." and every instance is freed before the finalizer runs.
 *
 * Two things a host of a pythonfmu 0.7 FMU has to do that plain FMI does not say:
 *
 * 1. The FMU binary embeds CPython but is not linked against libpython (it references
 *    _Py_NoneStruct, Py_Initialize, ... as undefined symbols), so libpython must already be
 *    loaded with global symbol visibility when the FMU is dlopen()ed: either the process
 *    is started with LD_PRELOAD=<libpython3.X.so.1.0>, or (--libpython PATH) the host
 *    dlopen()s it with RTLD_NOW | RTLD_GLOBAL first. Otherwise dlopen() of the FMU fails
 *    with "undefined symbol: _Py_NoneStruct".
 *
 * 2. Shut the embedded interpreter down before exit(). pythonfmu keeps the interpreter in a
 *    global std::shared_ptr<PyState>; left alone, its C++ destructor runs Py_Finalize()
 *    from inside exit() (on pythonfmu's worker thread, after the exit handlers registered
 *    later have run), and the library's __attribute__((destructor)) then assigns nullptr
 *    to that already-destroyed shared_ptr, releasing the freed control block again. With
 *    numpy/scipy/numba loaded the process then dies at exit - SIGSEGV inside Py_Finalize,
 *    or "free(): corrupted unsorted chunks" (SIGABRT) in a later library destructor - in
 *    most runs, after all results were produced (a pythonfmu-only FMU importing
 *    numpy.random is enough to reproduce it). The FMU exports the extern "C" function
 *    finalizePythonInterpreter(), which releases the shared_ptr now (Py_Finalize while
 *    every library is intact, and the later destructors find it empty); calling it after
 *    the last fmi2FreeInstance makes the exit clean. --no-finalize skips it, to show the
 *    crash. (A host that cannot do this can leave with _exit() after freeing its instances.)
 *
 * Build: gcc -O2 -Wall -Wextra -o fmu_host fmu_host.c -ldl
 */

#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 2.0 types (fmi2TypesPlatform.h / fmi2FunctionTypes.h), written out here ---- */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef const char *fmi2String;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef unsigned int fmi2ValueReference;

#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment componentEnvironment, fmi2String instanceName,
                                   fmi2Status status, fmi2String category, fmi2String message, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t nobj, size_t size);
typedef void (*fmi2CallbackFreeMemory)(void *obj);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment componentEnvironment, fmi2Status status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*fmi2InstantiateTYPE)(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                             fmi2String fmuResourceLocation,
                                             const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                             fmi2Boolean loggingOn);
typedef fmi2Status (*fmi2SetupExperimentTYPE)(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                              fmi2Real startTime, fmi2Boolean stopTimeDefined,
                                              fmi2Real stopTime);
typedef fmi2Status (*fmi2EnterInitializationModeTYPE)(fmi2Component c);
typedef fmi2Status (*fmi2ExitInitializationModeTYPE)(fmi2Component c);
typedef fmi2Status (*fmi2SetRealTYPE)(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Real value[]);
typedef fmi2Status (*fmi2SetBooleanTYPE)(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                         const fmi2Boolean value[]);
typedef fmi2Status (*fmi2GetRealTYPE)(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Real value[]);
typedef fmi2Status (*fmi2DoStepTYPE)(fmi2Component c, fmi2Real currentCommunicationPoint,
                                     fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint);
typedef fmi2Status (*fmi2TerminateTYPE)(fmi2Component c);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component c);

/* ---- callbacks ---- */

static const char *status_name(fmi2Status s) {
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (s >= fmi2OK && s <= fmi2Pending) ? names[s] : "?";
}

/* FMI 2.0 logger: message is a printf format, the variadic arguments its values. */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s][%s][%s] ", instance ? instance : "", status_name(status), category ? category : "");
    vfprintf(stderr, message ? message : "", args);
    fputc('\n', stderr);
    va_end(args);
}

/* ---- helpers ---- */

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "fmu_host: cannot resolve %s: %s\n", name, dlerror());
        exit(3);
    }
    return p;
}

/* On an FMI error: report, free the instance, shut Python down, exit status 4. */
#define CHECK(call)                                                                   \
    do {                                                                              \
        fmi2Status st_ = (call);                                                      \
        if (st_ > fmi2Warning) {                                                      \
            fprintf(stderr, "fmu_host: %s returned %s\n", #call, status_name(st_));   \
            rc = 4;                                                                   \
            goto done;                                                                \
        }                                                                             \
    } while (0)

#define MAX_INSTANCES 16

static unsigned int parse_vr(const char *s) { return (unsigned int)strtoul(s, NULL, 10); }

int main(int argc, char **argv) {
    const char *libpython = NULL;
    int finalize = 1;
    int n_instances = 1;
    int a = 1;
    for (;;) {
        if (a + 1 < argc && strcmp(argv[a], "--libpython") == 0) {
            libpython = argv[a + 1];
            a += 2;
        } else if (a < argc && strcmp(argv[a], "--no-finalize") == 0) {
            finalize = 0;
            a += 1;
        } else if (a + 1 < argc && strcmp(argv[a], "--instances") == 0) {
            n_instances = atoi(argv[a + 1]);
            if (n_instances < 1 || n_instances > MAX_INSTANCES) {
                fprintf(stderr, "fmu_host: --instances must be 1 to %d, got %s\n", MAX_INSTANCES, argv[a + 1]);
                return 2;
            }
            a += 2;
        } else {
            break;
        }
    }
    if (argc - a < 7) {
        fprintf(stderr,
                "usage: %s [--libpython PATH] [--no-finalize] [--instances N] FMU_DIR MODEL_IDENTIFIER GUID "
                "VR_F1 VR_CHI1 VR_Q1 VR_Q2 [N_STEPS [DT [TOGGLE_EVERY]]]\n",
                argv[0]);
        return 2;
    }
    const char *fmu_dir_arg = argv[a];
    const char *model_id = argv[a + 1];
    const char *guid = argv[a + 2];
    fmi2ValueReference vr_F = parse_vr(argv[a + 3]);
    fmi2ValueReference vr_chi = parse_vr(argv[a + 4]);
    fmi2ValueReference vr_q[2] = {parse_vr(argv[a + 5]), parse_vr(argv[a + 6])};
    long n_steps = argc - a > 7 ? strtol(argv[a + 7], NULL, 10) : 2000;
    double dt = argc - a > 8 ? strtod(argv[a + 8], NULL) : 5e-5;
    long toggle = argc - a > 9 ? strtol(argv[a + 9], NULL, 10) : 100;
    if (toggle < 1) toggle = 1;

    char fmu_dir[PATH_MAX];
    if (!realpath(fmu_dir_arg, fmu_dir)) {
        perror(fmu_dir_arg);
        return 2;
    }

    if (libpython) {
        /* Make the Python C API visible to the FMU binary (the alternative to LD_PRELOAD). */
        if (!dlopen(libpython, RTLD_NOW | RTLD_GLOBAL)) {
            fprintf(stderr, "fmu_host: cannot load %s: %s\n", libpython, dlerror());
            return 3;
        }
    }

    char so_path[PATH_MAX + 256];
    snprintf(so_path, sizeof so_path, "%s/binaries/linux64/%s.so", fmu_dir, model_id);
    void *lib = dlopen(so_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmu_host: cannot load %s: %s\n", so_path, dlerror());
        return 3;
    }

    fmi2InstantiateTYPE instantiate = (fmi2InstantiateTYPE)sym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE setup = (fmi2SetupExperimentTYPE)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE enter_init =
        (fmi2EnterInitializationModeTYPE)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE exit_init =
        (fmi2ExitInitializationModeTYPE)sym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE set_real = (fmi2SetRealTYPE)sym(lib, "fmi2SetReal");
    fmi2SetBooleanTYPE set_boolean = (fmi2SetBooleanTYPE)sym(lib, "fmi2SetBoolean");
    fmi2GetRealTYPE get_real = (fmi2GetRealTYPE)sym(lib, "fmi2GetReal");
    fmi2DoStepTYPE do_step = (fmi2DoStepTYPE)sym(lib, "fmi2DoStep");
    fmi2TerminateTYPE terminate = (fmi2TerminateTYPE)sym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE free_instance = (fmi2FreeInstanceTYPE)sym(lib, "fmi2FreeInstance");

    /* FMI 2.0: the resource location is a URI of the FMU's resources folder. */
    char resources[PATH_MAX + 64];
    snprintf(resources, sizeof resources, "file://%s/resources", fmu_dir);

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c[MAX_INSTANCES] = {NULL};
    int rc = 0;
    for (int i = 0; i < n_instances; i++) {
        char name[32];
        snprintf(name, sizeof name, "c_host#%d", i + 1);
        c[i] = instantiate(name, fmi2CoSimulation, guid, resources, &callbacks, fmi2False, fmi2True);
        if (!c[i]) {
            fprintf(stderr, "fmu_host: fmi2Instantiate failed\n");
            rc = 4;
            goto done;
        }
    }

    for (int i = 0; i < n_instances; i++) {
        CHECK(setup(c[i], fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(enter_init(c[i]));
        CHECK(exit_init(c[i]));
    }

    const fmi2Real F = 2.0;
    for (long k = 0; k < n_steps; k++) {
        fmi2Boolean chi = ((k / toggle) % 2 == 1) ? fmi2True : fmi2False;
        for (int i = 0; i < n_instances; i++) {
            CHECK(set_real(c[i], &vr_F, 1, &F));
            CHECK(set_boolean(c[i], &vr_chi, 1, &chi));
            CHECK(do_step(c[i], (double)k * dt, dt, fmi2True));
        }
    }

    for (int i = 0; i < n_instances; i++) {
        fmi2Real q[2];
        CHECK(get_real(c[i], vr_q, 2, q));
        if (i == 0) {
            printf("q[1]=%.17g\nq[2]=%.17g\n", q[0], q[1]);
        } else {
            printf("instance %d: q[1]=%.17g q[2]=%.17g\n", i + 1, q[0], q[1]);
        }
    }
    fflush(stdout);

    for (int i = 0; i < n_instances; i++) CHECK(terminate(c[i]));

done:
    for (int i = 0; i < n_instances; i++) {
        if (c[i]) free_instance(c[i]);
    }
    if (finalize) {
        /* pythonfmu-specific, see point 2 above: after the last fmi2FreeInstance (also after a
           failed fmi2Instantiate, which has started the interpreter all the same). */
        void (*finalize_python)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
        if (finalize_python) finalize_python();
    }
    return rc;
}
