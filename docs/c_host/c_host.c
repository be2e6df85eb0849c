/* A minimal FMI 2.0 Co-Simulation host in C, to show how a non-Python host runs quad.fmu or
 * quad_native.fmu.
 * Build:  gcc -O2 -o c_host c_host.c -ldl -I<fmpy>/c-code
 * Run:    ./c_host <unzipped quad_native.fmu> GUID quad_native VR_phi0 VR_z VR_phi [STEPS]
 *         LD_PRELOAD=<libpython3.x.so> ./c_host <unzipped quad.fmu> GUID quad VR_phi0 VR_z VR_phi [STEPS]
 * quad_native.fmu is compiled C: nothing to preload. pythonfmu's binary (quad.fmu) is not linked
 * against libpython: the host must load it first (LD_PRELOAD); it needs nothing beyond the Python
 * standard library (its code is in resources/).
 * STEPS (default 500) steps of 10 ms are taken; the wall time of the stepping loop is printed. */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    printf("[%s|%d|%s] %s\n", name, status, category ? category : "", message);
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR GUID MODEL_IDENTIFIER VR_phi0 VR_z VR_phi [STEPS]\n", argv[0]);
        return 2;
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[3]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) { fprintf(stderr, "no %s\n", #name); return 1; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal)
    LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("c_host", fmi2CoSimulation, argv[2], uri, &callbacks, fmi2False, fmi2True);
    if (!c) { fprintf(stderr, "instantiate failed\n"); return 1; }
    /* value references, from modelDescription.xml */
    fmi2ValueReference phi0 = (fmi2ValueReference)atoi(argv[4]), z = (fmi2ValueReference)atoi(argv[5]),
                       phi = (fmi2ValueReference)atoi(argv[6]);
    fmi2Real start = 0.3;
    const int steps = argc > 7 ? atoi(argv[7]) : 500;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, steps * 0.01);
    fmi2EnterInitializationMode(c);
    fmi2SetReal(c, &phi0, 1, &start);
    fmi2ExitInitializationMode(c);
    fmi2Real values[2];
    fmi2ValueReference refs[2] = {z, phi};
    struct timespec t0, t1, c0, c1; /* wall time, and this process's CPU time (a shared machine) */
    clock_gettime(CLOCK_MONOTONIC, &t0);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
    for (int i = 0; i < steps; ++i) {
        if (fmi2DoStep(c, i * 0.01, 0.01, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed\n"); return 1; }
        fmi2GetReal(c, refs, 2, values); /* a host reads outputs after every step */
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
    const double wall = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    const double cpu = (double)(c1.tv_sec - c0.tv_sec) + 1e-9 * (double)(c1.tv_nsec - c0.tv_nsec);
    printf("t=%g z=%.6f phi=%.6f\n", steps * 0.01, values[0], values[1]);
    printf("wall=%.6f s cpu=%.6f s for %d steps of 10 ms: %.0fx real time\n", wall, cpu, steps, steps * 0.01 / wall);
    fflush(stdout);
    fmi2Terminate(c);
    fprintf(stderr, "terminated\n");
    fmi2FreeInstance(c);
    fprintf(stderr, "freed\n");
    return 0;
}
