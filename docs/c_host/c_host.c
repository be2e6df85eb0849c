/* A minimal FMI 2.0 Co-Simulation host in C, to show how a non-Python host runs quad.fmu.
 * Build:  gcc -o c_host c_host.c -ldl -I<fmpy>/c-code
 * Run:    LD_PRELOAD=<libpython3.x.so> ./c_host <unzipped quad.fmu> GUID quad VR_phi0 VR_z VR_phi
 * pythonfmu's binary is not linked against libpython: the host must load it first (LD_PRELOAD).
 * quad.fmu needs nothing beyond the Python standard library (its code is in resources/). */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    printf("[%s|%d|%s] %s\n", name, status, category ? category : "", message);
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPPED_FMU_DIR GUID MODEL_IDENTIFIER VR_phi0 VR_z VR_phi\n", argv[0]);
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
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 5.0);
    fmi2EnterInitializationMode(c);
    fmi2SetReal(c, &phi0, 1, &start);
    fmi2ExitInitializationMode(c);
    for (int i = 0; i < 500; ++i) {
        if (fmi2DoStep(c, i * 0.01, 0.01, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed\n"); return 1; }
    }
    fmi2Real values[2];
    fmi2ValueReference refs[2] = {z, phi};
    fmi2GetReal(c, refs, 2, values);
    printf("t=5 z=%.6f phi=%.6f\n", values[0], values[1]);
    fflush(stdout);
    fmi2Terminate(c);
    fprintf(stderr, "terminated\n");
    fmi2FreeInstance(c);
    fprintf(stderr, "freed\n");
    return 0;
}
