/* A minimal FMI 2.0 Co-Simulation host in C, to show how a non-Python host runs quad.fmu or
 * quad_native.fmu.
 * Build:  gcc -O2 -o c_host c_host.c -ldl -I<fmpy>/c-code
 *         (Windows, aarch64 Linux, macOS: the same source, e.g. with zig cc -target x86_64-windows-gnu)
 * Run:    ./c_host <unzipped quad_native.fmu> GUID quad_native VR_phi0 VR_z VR_phi [STEPS]
 *         LD_PRELOAD=<libpython3.x.so> ./c_host <unzipped quad.fmu> GUID quad VR_phi0 VR_z VR_phi [STEPS]
 * quad_native.fmu is compiled C: nothing to preload. pythonfmu's binary (quad.fmu) is not linked
 * against libpython: the host must load it first (LD_PRELOAD); it needs nothing beyond the Python
 * standard library (its code is in resources/).
 * STEPS (default 500) steps of 10 ms are taken; the wall time of the stepping loop is printed. */
#define _POSIX_C_SOURCE 199309L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

/* the FMU's binaries/ folder for this platform, and how a library is loaded here */
#ifdef _WIN32
#include <windows.h>
#define PLATFORM "win64"
#define SUFFIX ".dll"
#define LOAD_LIBRARY(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#define LOAD_ERROR() "LoadLibrary failed"
static double seconds(int cpu) {
    if (cpu) {
        FILETIME created, exited, kernel, user;
        GetProcessTimes(GetCurrentProcess(), &created, &exited, &kernel, &user);
        return 1e-7 * (double)(((unsigned long long)user.dwHighDateTime << 32 | user.dwLowDateTime) +
                               ((unsigned long long)kernel.dwHighDateTime << 32 | kernel.dwLowDateTime));
    }
    LARGE_INTEGER now, frequency;
    QueryPerformanceCounter(&now);
    QueryPerformanceFrequency(&frequency);
    return (double)now.QuadPart / (double)frequency.QuadPart;
}
#else
#include <dlfcn.h>
#include <time.h>
#if defined(__APPLE__)
#define PLATFORM "darwin64"
#define SUFFIX ".dylib"
#elif defined(__aarch64__)
#define PLATFORM "aarch64-linux"
#define SUFFIX ".so"
#else
#define PLATFORM "linux64"
#define SUFFIX ".so"
#endif
#define LOAD_LIBRARY(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#define LOAD_ERROR() dlerror()
static double seconds(int cpu) { /* wall time, or this process's CPU time (a shared machine) */
    struct timespec t;
    clock_gettime(cpu ? CLOCK_PROCESS_CPUTIME_ID : CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
#endif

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
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM "/%s" SUFFIX, argv[1], argv[3]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void *lib = LOAD_LIBRARY(path);
    if (!lib) { fprintf(stderr, "loading %s: %s\n", path, LOAD_ERROR()); return 1; }
#define LOAD(name) name##TYPE *name = (name##TYPE *)SYMBOL(lib, #name); if (!name) { fprintf(stderr, "no %s\n", #name); return 1; }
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
    const double t0 = seconds(0), c0 = seconds(1);
    for (int i = 0; i < steps; ++i) {
        if (fmi2DoStep(c, i * 0.01, 0.01, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed\n"); return 1; }
        fmi2GetReal(c, refs, 2, values); /* a host reads outputs after every step */
    }
    const double wall = seconds(0) - t0, cpu = seconds(1) - c0;
    printf("t=%g z=%.6f phi=%.6f\n", steps * 0.01, values[0], values[1]);
    printf("exact z=%a phi=%a\n", values[0], values[1]); /* every bit, to compare platforms */
    printf("wall=%.6f s cpu=%.6f s for %d steps of 10 ms: %.0fx real time\n", wall, cpu, steps, steps * 0.01 / wall);
    fflush(stdout);
    fmi2Terminate(c);
    fprintf(stderr, "terminated\n");
    fmi2FreeInstance(c);
    fprintf(stderr, "freed\n");
    return 0;
}
