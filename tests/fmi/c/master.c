/* A C master of a cosim controller FMU, with no Python of its own: it dlopens the FMU's binary and
 * runs it through the FMI 2.0 C API (instantiate, setup, enter and exit initialisation, set, doStep,
 * get, terminate, free).
 *
 *   master BINARY RESOURCE_URI GUID TASK_VR TASK_FILE DT V_VR W_VR < inputs
 *
 * TASK_FILE holds the task as JSON (the String parameter task_json). stdin: a first line with the
 * count n of input value references and the references, then one line of n values per step. stdout:
 * "k v_cmd w_cmd" per step, the values with 17 significant digits (exact for doubles). */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    fprintf(stderr, "[%s %d] %s\n", name, (int)status, message);
}

#define GET(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) { fprintf(stderr, "no %s\n", #name); return 3; }
#define CHECK(call) do { fmi2Status s_ = (call); if (s_ > fmi2Warning) { fprintf(stderr, "%s: status %d\n", #call, (int)s_); return 4; } } while (0)

int main(int argc, char **argv) {
    if (argc != 9) { fprintf(stderr, "usage: master BINARY URI GUID TASK_VR TASK_FILE DT V_VR W_VR\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    GET(fmi2Instantiate) GET(fmi2SetupExperiment) GET(fmi2EnterInitializationMode) GET(fmi2ExitInitializationMode)
    GET(fmi2SetString) GET(fmi2SetReal) GET(fmi2GetReal) GET(fmi2DoStep) GET(fmi2Terminate) GET(fmi2FreeInstance)

    FILE *tf = fopen(argv[5], "rb");
    if (!tf) { perror(argv[5]); return 2; }
    fseek(tf, 0, SEEK_END); long size = ftell(tf); fseek(tf, 0, SEEK_SET);
    char *task = calloc(size + 1, 1);
    if (fread(task, 1, size, tf) != (size_t)size) return 2;
    fclose(tf);

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("controller", fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
    fmi2ValueReference task_vr = (fmi2ValueReference)atol(argv[4]);
    double dt = atof(argv[6]);
    fmi2ValueReference out[2] = {(fmi2ValueReference)atol(argv[7]), (fmi2ValueReference)atol(argv[8])};
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    fmi2String task_value = task;
    CHECK(fmi2SetString(c, &task_vr, 1, &task_value));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));

    size_t n;
    if (scanf("%zu", &n) != 1 || n == 0) return 2;
    fmi2ValueReference *vr = calloc(n, sizeof *vr);
    double *values = calloc(n, sizeof *values);
    for (size_t i = 0; i < n; i++) if (scanf("%u", &vr[i]) != 1) return 2;
    for (long k = 0;; k++) {
        for (size_t i = 0; i < n; i++) if (scanf("%lf", &values[i]) != 1) goto done;
        CHECK(fmi2SetReal(c, vr, n, values));
        CHECK(fmi2DoStep(c, k * dt, dt, fmi2True));
        double cmd[2];
        CHECK(fmi2GetReal(c, out, 2, cmd));
        printf("%ld %.17g %.17g\n", k, cmd[0], cmd[1]);
    }
done:
    fflush(stdout);
    CHECK(fmi2Terminate(c));
    fprintf(stderr, "terminated\n");
    fmi2FreeInstance(c);
    fprintf(stderr, "freed\n");
    return 0;
}
