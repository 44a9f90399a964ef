/*
 * fmu_runner.c - run a Co-Simulation FMU binary with no Python at all.
 *
 *   fmu_runner LIBRARY GUID STEPS STEP_SIZE OUTPUTS [VR=VALUE]...
 *
 * dlopen()s LIBRARY (binaries/linux64/<id>.so of an extracted FMU), instantiates it for
 * Co-Simulation with GUID, sets each real VR=VALUE before initialization, then calls
 * fmi2DoStep STEPS times with STEP_SIZE and prints the real variables OUTPUTS (a comma
 * separated list of value references) as CSV: a header "time,<vr>,...", the initial row,
 * one row per step. FMU messages go to stderr. Exit status: 0 success, 1 an FMI call or the
 * library failed, 2 bad command line. Its purpose is to prove an FMU runs standalone and,
 * under valgrind, that it neither leaks nor touches memory it does not own.
 */
#define _POSIX_C_SOURCE 200809L

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
} Api;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    (void)status;
    fprintf(stderr, "[%s] %s: ", category, instance);
    /* FMI 2.0: the message is a printf format for the variadic arguments. */
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

/* Resolve one function into *out (a function pointer of `size` bytes); 0 (reported) if the
   library lacks it. ISO C has no conversion between object and function pointers, but POSIX
   guarantees that dlsym's void * holds the function's address: copying its bytes is the
   conversion POSIX itself describes, and it compiles under -Wpedantic. */
static int resolve(void *library, const char *name, void *out, size_t size)
{
    void *address = dlsym(library, name);
    if (address == NULL || size != sizeof address) {
        fprintf(stderr, "fmu_runner: %s not found: %s\n", name, address == NULL ? dlerror() : "odd pointer size");
        return 0;
    }
    memcpy(out, &address, size);
    return 1;
}

#define RESOLVE(field, name) resolve(library, name, &api->field, sizeof api->field)

static int load_api(void *library, Api *api)
{
    /* & not &&: report every missing function, not only the first. */
    return RESOLVE(instantiate, "fmi2Instantiate") & RESOLVE(free_instance, "fmi2FreeInstance") &
           RESOLVE(setup_experiment, "fmi2SetupExperiment") &
           RESOLVE(enter_initialization, "fmi2EnterInitializationMode") &
           RESOLVE(exit_initialization, "fmi2ExitInitializationMode") & RESOLVE(set_real, "fmi2SetReal") &
           RESOLVE(get_real, "fmi2GetReal") & RESOLVE(do_step, "fmi2DoStep") & RESOLVE(terminate, "fmi2Terminate");
}

/* Parse "7,8,9" into a new array; its length in *n. NULL on a malformed list. */
static fmi2ValueReference *parse_refs(const char *text, size_t *n)
{
    size_t count = 1, i = 0;
    const char *p;
    fmi2ValueReference *refs;
    for (p = text; *p; ++p) {
        count += *p == ',';
    }
    refs = malloc(count * sizeof *refs);
    if (refs == NULL) {
        return NULL;
    }
    for (p = text; i < count; ++i) {
        char *end;
        unsigned long value = strtoul(p, &end, 10);
        if (end == p || (*end != ',' && *end != '\0')) {
            free(refs);
            return NULL;
        }
        refs[i] = (fmi2ValueReference)value;
        p = end + (*end == ',');
    }
    *n = count;
    return refs;
}

/* Apply each "VR=VALUE" argument; 0 on a malformed argument or a refused value. */
static int set_values(const Api *api, fmi2Component c, int argc, char **argv)
{
    int i;
    for (i = 0; i < argc; ++i) {
        char *end, *value_end;
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], &end, 10);
        fmi2Real value;
        if (end == argv[i] || *end != '=') {
            fprintf(stderr, "fmu_runner: expected VR=VALUE, got %s\n", argv[i]);
            return 0;
        }
        value = strtod(end + 1, &value_end);
        if (value_end == end + 1 || *value_end != '\0') {
            fprintf(stderr, "fmu_runner: VALUE of %s is not a number\n", argv[i]);
            return 0;
        }
        if (api->set_real(c, &vr, 1, &value) != fmi2OK) {
            return 0;
        }
    }
    return 1;
}

static int print_row(const Api *api, fmi2Component c, double time, const fmi2ValueReference *refs,
                     size_t n, fmi2Real *values)
{
    size_t i;
    if (api->get_real(c, refs, n, values) != fmi2OK) {
        return 0;
    }
    printf("%.17g", time);
    for (i = 0; i < n; ++i) {
        printf(",%.17g", values[i]);
    }
    printf("\n");
    return 1;
}

/* Initialize, step and print; 1 on success. */
static int simulate(const Api *api, fmi2Component c, long steps, double dt, const fmi2ValueReference *refs,
                    size_t n, int argc, char **argv)
{
    fmi2Real *values = malloc(n * sizeof *values);
    long k;
    size_t i;
    int ok = values != NULL && api->setup_experiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK &&
             set_values(api, c, argc, argv) && api->enter_initialization(c) == fmi2OK &&
             api->exit_initialization(c) == fmi2OK;
    if (ok) {
        printf("time");
        for (i = 0; i < n; ++i) {
            printf(",%u", refs[i]);
        }
        printf("\n");
        ok = print_row(api, c, 0.0, refs, n, values);
    }
    for (k = 0; ok && k < steps; ++k) {
        ok = api->do_step(c, (double)k * dt, dt, fmi2True) == fmi2OK &&
             print_row(api, c, (double)(k + 1) * dt, refs, n, values);
    }
    ok = ok && api->terminate(c) == fmi2OK;
    free(values);
    return ok;
}

int main(int argc, char **argv)
{
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference *refs;
    size_t n = 0;
    long steps;
    double dt;
    void *library;
    Api api;
    fmi2Component c;
    int ok;
    if (argc < 6) {
        fprintf(stderr, "usage: fmu_runner LIBRARY GUID STEPS STEP_SIZE OUTPUTS [VR=VALUE]...\n");
        return 2;
    }
    steps = strtol(argv[3], NULL, 10);
    dt = strtod(argv[4], NULL);
    refs = parse_refs(argv[5], &n);
    if (refs == NULL || steps < 0 || !(dt > 0)) {
        fprintf(stderr, "fmu_runner: bad STEPS, STEP_SIZE or OUTPUTS\n");
        free(refs);
        return 2;
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "fmu_runner: %s\n", dlerror());
        free(refs);
        return 1;
    }
    c = load_api(library, &api) ? api.instantiate("fmu_runner", fmi2CoSimulation, argv[2], "", &callbacks,
                                                  fmi2False, fmi2False)
                                : NULL;
    ok = c != NULL && simulate(&api, c, steps, dt, refs, n, argc - 6, argv + 6);
    if (c != NULL) {
        api.free_instance(c);
    }
    dlclose(library);
    free(refs);
    return ok ? 0 : 1;
}
