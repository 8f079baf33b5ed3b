/* The native plant FMU stepped from C through FMI 2.0: the scenario of
 * benchmarks/plant_reference.c (no control, the explicit scheme) run on the binary of
 * the native riser_plant.fmu, to weigh the native plant's step against plain C.
 *
 * The binary is loaded with dlopen, instantiated, given n_segments and integrator = 0
 * (fmi2SetInteger in initialisation mode; every other parameter keeps its default, the
 * values plant_reference.c has), and stepped to the stop time at h; after every step
 * the outputs are read with fmi2GetReal, as a host reads them.
 *
 *     ./plant_step BINARY GUID RESOURCE_URI N_SEGMENTS STOP STEP REPEAT \
 *                  VR_N_SEGMENTS VR_INTEGRATOR VR_OUTPUT...
 *
 * prints, per repeat, one line "wall_s cpu_s" of the stepping alone (as plant_reference
 * times its own), then one line "final" with the outputs at the stop time (%.17g).
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String format, ...)
{
    (void)env;
    (void)category;
    va_list args;
    va_start(args, format);
    fprintf(stderr, "%s (status %d): ", instance, (int)status);
    vfprintf(stderr, format, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void *symbol(void *library, const char *name)
{
    void *found = dlsym(library, name);
    if (found == NULL) {
        fprintf(stderr, "plant_step: the binary has no %s\n", name);
        exit(2);
    }
    return found;
}

static void ok(fmi2Status status, const char *call)
{
    if (status > fmi2Warning) {
        fprintf(stderr, "plant_step: %s returned status %d\n", call, (int)status);
        exit(1);
    }
}

static double seconds(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc < 11) {
        fprintf(stderr, "usage: %s BINARY GUID RESOURCE_URI N_SEGMENTS STOP STEP REPEAT "
                "VR_N_SEGMENTS VR_INTEGRATOR VR_OUTPUT...\n", argv[0]);
        return 2;
    }
    const int segments = atoi(argv[4]), repeat = atoi(argv[7]);
    const double stop = atof(argv[5]), h = atof(argv[6]);
    const fmi2ValueReference settings[2] = {(fmi2ValueReference)strtoul(argv[8], NULL, 10),
                                            (fmi2ValueReference)strtoul(argv[9], NULL, 10)};
    const size_t n_out = (size_t)(argc - 10);
    fmi2ValueReference *vr = malloc(n_out * sizeof *vr);
    double *out = malloc(n_out * sizeof *out), sink = 0.0;
    for (size_t k = 0; k < n_out; k++)
        vr[k] = (fmi2ValueReference)strtoul(argv[10 + k], NULL, 10);
    if (segments < 3 || !(stop > 0.0) || !(h > 0.0) || repeat < 1) {
        fprintf(stderr, "plant_step: bad arguments\n");
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "plant_step: %s\n", dlerror());
        return 2;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)symbol(library, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)symbol(library,
                                                                       "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)symbol(
        library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)symbol(
        library, "fmi2ExitInitializationMode");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)symbol(library, "fmi2SetInteger");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)symbol(library, "fmi2DoStep");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)symbol(library, "fmi2GetReal");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)symbol(library, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)symbol(library,
                                                                          "fmi2FreeInstance");
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    const long n_steps = lround(stop / h);
    const fmi2Integer values[2] = {segments, 0};
    for (int rep = 0; rep < repeat; rep++) {
        fmi2Component c = instantiate("plant", fmi2CoSimulation, argv[2], argv[3], &callbacks,
                                      fmi2False, fmi2False);
        if (c == NULL) {
            fprintf(stderr, "plant_step: fmi2Instantiate failed\n");
            return 1;
        }
        ok(setup(c, fmi2False, 0.0, 0.0, fmi2True, n_steps * h), "fmi2SetupExperiment");
        ok(enter(c), "fmi2EnterInitializationMode");
        ok(set_integer(c, settings, 2, values), "fmi2SetInteger");
        ok(leave(c), "fmi2ExitInitializationMode");
        const double wall0 = seconds(CLOCK_MONOTONIC), cpu0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
        double t = 0.0;
        for (long s = 0; s < n_steps; s++) {
            if (do_step(c, t, h, fmi2True) > fmi2Warning) {
                fprintf(stderr, "plant_step: fmi2DoStep at t = %g failed\n", t);
                return 1;
            }
            t += h;                           /* as plant_reference.c: t = t0 + h */
            get_real(c, vr, n_out, out);
            sink += out[0];
        }
        const double wall = seconds(CLOCK_MONOTONIC) - wall0;
        const double cpu = seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0;
        printf("%.9f %.9f\n", wall, cpu);
        ok(terminate(c), "fmi2Terminate");
        free_instance(c);
    }
    printf("final");
    for (size_t k = 0; k < n_out; k++)
        printf(" %.17g", out[k]);
    printf("\n");
    return sink == sink ? 0 : 1;
}
