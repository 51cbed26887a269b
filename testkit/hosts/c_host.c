/*
 * A minimal FMI 2.0 co-simulation master in C (no Python in the process), used by rom2fmu's
 * tests and benchmarks to drive an extracted FMU the way C masters do. Not copied into FMUs.
 *
 *   c_host DIR MODEL_IDENTIFIER GUID H NSTEPS INPUT_VR INPUT_FILE OUT_VRS [--bench]
 *
 * DIR: the extracted FMU; INPUT_FILE: one input value per line, one line per step (held
 * over the step); OUT_VRS: comma-separated value references. Prints "t y1 y2 ..." after
 * initialisation and after every step (%.17g), or with --bench only
 * "us_per_step <mean> median <median>" (microseconds per setReal + doStep + getReal).
 * Exit status: 0 on success, 1 on bad usage, 2 when a call returns a status above warning.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

/* Under valgrind --collect-atstart=no (benchmarks/bench_fmu.py --callgrind) only the step loop
 * is counted; without valgrind the macro does nothing. */
#if defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#endif
#endif
#ifndef CALLGRIND_TOGGLE_COLLECT
#define CALLGRIND_TOGGLE_COLLECT
#endif

static int compare_doubles(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "[%d] %s %s: %s\n", (int)status, name, category, message);
}

#define CHECK(call)                                                             \
    do {                                                                        \
        fmi2Status s_ = (call);                                                 \
        if (s_ > fmi2Warning) {                                                 \
            fprintf(stderr, "%s returned status %d\n", #call, (int)s_);       \
            return 2;                                                           \
        }                                                                       \
    } while (0)

#define SYMBOL(type, name)                                                      \
    type *name = (type *)dlsym(lib, #name);                                     \
    if (name == NULL) {                                                         \
        fprintf(stderr, "missing symbol %s\n", #name);                         \
        return 1;                                                               \
    }

int main(int argc, char **argv)
{
    char path[4096], uri[4200];
    fmi2ValueReference out_vrs[1024], in_vr;
    fmi2Real out[1024], *inputs;
    size_t n_out = 0;
    int bench = argc > 9 && strcmp(argv[9], "--bench") == 0;
    if (argc < 9) {
        fprintf(stderr, "usage: %s DIR MODEL_IDENTIFIER GUID H NSTEPS INPUT_VR INPUT_FILE OUT_VRS [--bench]\n", argv[0]);
        return 1;
    }
    double h = atof(argv[4]);
    long n_steps = atol(argv[5]);
    in_vr = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    for (char *tok = strtok(argv[8], ","); tok && n_out < 1024; tok = strtok(NULL, ","))
        out_vrs[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);

    inputs = (fmi2Real *)malloc(sizeof(fmi2Real) * (size_t)(n_steps > 0 ? n_steps : 1));
    FILE *f = fopen(argv[7], "r");
    if (f == NULL || inputs == NULL) {
        fprintf(stderr, "cannot read %s\n", argv[7]);
        return 1;
    }
    for (long i = 0; i < n_steps; ++i)
        if (fscanf(f, "%lf", &inputs[i]) != 1) {
            fprintf(stderr, "%s: fewer than %ld values\n", argv[7], n_steps);
            return 1;
        }
    fclose(f);

    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen %s: %s\n", path, dlerror());
        return 1;
    }
    SYMBOL(fmi2InstantiateTYPE, fmi2Instantiate)
    SYMBOL(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    SYMBOL(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    SYMBOL(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    SYMBOL(fmi2SetRealTYPE, fmi2SetReal)
    SYMBOL(fmi2GetRealTYPE, fmi2GetReal)
    SYMBOL(fmi2DoStepTYPE, fmi2DoStep)
    SYMBOL(fmi2TerminateTYPE, fmi2Terminate)
    SYMBOL(fmi2FreeInstanceTYPE, fmi2FreeInstance)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    fmi2Component c = fmi2Instantiate("c_host", fmi2CoSimulation, argv[3], uri, &callbacks, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 2;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));
    CHECK(fmi2GetReal(c, out_vrs, n_out, out));
    if (!bench) {
        printf("%.17g", 0.0);
        for (size_t j = 0; j < n_out; ++j) printf(" %.17g", out[j]);
        printf("\n");
    }
    double *durations = (double *)malloc(sizeof(double) * (size_t)(n_steps > 0 ? n_steps : 1));
    double t = 0.0, total = 0.0;
    CALLGRIND_TOGGLE_COLLECT;
    for (long i = 0; i < n_steps; ++i) {
        double start = seconds();
        CHECK(fmi2SetReal(c, &in_vr, 1, &inputs[i]));
        CHECK(fmi2DoStep(c, t, h, fmi2True));
        t = (double)(i + 1) * h;
        CHECK(fmi2GetReal(c, out_vrs, n_out, out));
        durations[i] = seconds() - start;
        total += durations[i];
        if (!bench) {
            printf("%.17g", t);
            for (size_t j = 0; j < n_out; ++j) printf(" %.17g", out[j]);
            printf("\n");
        }
    }
    CALLGRIND_TOGGLE_COLLECT;
    if (bench && n_steps > 0) {
        qsort(durations, (size_t)n_steps, sizeof(double), compare_doubles);
        printf("us_per_step %.3f median %.3f\n", 1e6 * total / n_steps, 1e6 * durations[n_steps / 2]);
    }
    free(durations);
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    free(inputs);
    return 0;
}
