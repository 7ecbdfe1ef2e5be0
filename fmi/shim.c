/* The C layer of cosim's exported FMUs: binaries/linux64/<id>.so.
 *
 * pythonfmu's binary (shipped beside it as <id>_pythonfmu.so) calls libpython's C API but does not
 * load libpython: in a Python host the symbols are there, in any other host its dlopen fails. This
 * layer, at fmi2Instantiate, loads libpython with RTLD_GLOBAL, starts the interpreter as the Python
 * that has cosim installed (unless the host already runs one), then loads pythonfmu's binary and
 * forwards every FMI 2.0 call to it. A step the model refuses (pythonfmu's Discard) is reported as
 * Error: cosim's FMUs never ask for a smaller step.
 *
 * pythonfmu logs a Python exception (the model's "needs a Python with cosim installed" line, say)
 * only while debug logging is on, so a host that instantiates with loggingOn false learnt only that
 * fmi2Instantiate returned NULL. This layer instantiates pythonfmu's model with logging on and a
 * logger of its own, which forwards to the host's logger every message of status Warning or worse,
 * and the others only while the host asked for logging (loggingOn, fmi2SetDebugLogging; the
 * categories are not filtered).
 *
 * COSIM_LIBPYTHON and COSIM_PYTHON (the paths of libpython and of the Python executable, set when
 * the FMU is exported) can be overridden by the environment variables of the same names. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "fmi2Functions.h"

#ifndef COSIM_FMU_ID
#error "COSIM_FMU_ID must name the model identifier"
#endif
#define STR2(x) #x
#define STR(x) STR2(x)

static void *impl;
static void *py;
static char why[1400];

/* pythonfmu 0.7.0 tears its interpreter state down in a library destructor that runs after the C++
 * destructors of that state (a use after free at exit, in hosts that are not Python). This layer
 * calls pythonfmu's own teardown first, from an exit handler registered after that state exists. */
static void teardown_first(void) {
    void (*teardown)(void) = (void (*)(void))dlsym(impl, "finalizePythonInterpreter");
    if (teardown) teardown();
}

static const char *setting(const char *name, const char *built_in) {
    const char *v = getenv(name);
    return v && *v ? v : built_in;
}

static int started;

static int start_python(void) {
    const char *lib = setting("COSIM_LIBPYTHON", COSIM_LIBPYTHON);
    py = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
    if (!py) { snprintf(why, sizeof why, "cannot load libpython %s: %s", lib, dlerror()); return 0; }
    int (*is_initialized)(void) = (int (*)(void))dlsym(py, "Py_IsInitialized");
    wchar_t *(*decode)(const char *, size_t *) = (wchar_t *(*)(const char *, size_t *))dlsym(py, "Py_DecodeLocale");
    void (*set_program_name)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(py, "Py_SetProgramName");
    void (*initialize)(int) = (void (*)(int))dlsym(py, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(py, "PyEval_SaveThread");
    if (!is_initialized || !decode || !set_program_name || !initialize || !save_thread) {
        snprintf(why, sizeof why, "%s lacks the Python C API this layer needs", lib);
        return 0;
    }
    if (!is_initialized()) {
        started = 1;
        /* the program name makes the interpreter find the virtual environment (pyvenv.cfg) */
        set_program_name(decode(setting("COSIM_PYTHON", COSIM_PYTHON), NULL));
        initialize(0);
        save_thread(); /* release the GIL: pythonfmu takes it for each call */
    }
    return 1;
}

static int load(void) {
    if (impl) return 1;
    Dl_info self;
    if (!dladdr((void *)&load, &self) || !self.dli_fname) { snprintf(why, sizeof why, "cannot find myself"); return 0; }
    char path[4096];
    snprintf(path, sizeof path, "%s", self.dli_fname);
    char *slash = strrchr(path, '/');
    snprintf(slash ? slash + 1 : path, sizeof path - (slash ? (size_t)(slash + 1 - path) : 0),
             "%s_pythonfmu.so", STR(COSIM_FMU_ID));
    if (!start_python()) return 0;
    impl = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!impl) { snprintf(why, sizeof why, "cannot load %s: %s", path, dlerror()); return 0; }
    return 1;
}

/* One instance's logging: the host's callbacks, whether it asked for logging, and the callbacks
 * pythonfmu's model is given (its logger forwards to the host's). */
typedef struct Wrap {
    fmi2CallbackFunctions host, ours;
    int host_logging;
    fmi2Component c;
    struct Wrap *next;
} Wrap;

static Wrap *wraps;
static pthread_mutex_t wraps_lock = PTHREAD_MUTEX_INITIALIZER;

static void forward(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                    fmi2String message, ...) {
    Wrap *w = env;
    if (!w->host.logger || (!w->host_logging && status < fmi2Warning)) return;
    char text[2048], escaped[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    size_t j = 0; /* the host's logger reads a format: every % of the text doubled */
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = 0;
    w->host.logger(w->host.componentEnvironment, name, status, category, escaped);
}

static Wrap *wrap_of(fmi2Component c, int unlink) {
    pthread_mutex_lock(&wraps_lock);
    Wrap **p = &wraps;
    while (*p && (*p)->c != c) p = &(*p)->next;
    Wrap *w = *p;
    if (w && unlink) *p = w->next;
    pthread_mutex_unlock(&wraps_lock);
    return w;
}

#define CALL(name, fail, ...) \
    do { \
        static name##TYPE *f; \
        if (!f && impl) f = (name##TYPE *)dlsym(impl, #name); \
        if (!f) return fail; \
        return f(__VA_ARGS__); \
    } while (0)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (!load()) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Fatal, "logStatusFatal", why);
        else fprintf(stderr, "%s: %s\n", STR(COSIM_FMU_ID), why);
        return NULL;
    }
    static fmi2InstantiateTYPE *f;
    static int registered;
    if (!f) f = (fmi2InstantiateTYPE *)dlsym(impl, "fmi2Instantiate");
    if (!f) return NULL;
    Wrap *w = calloc(1, sizeof *w);
    if (!w) return NULL;
    if (cb) w->host = *cb;
    w->host_logging = logging;
    w->ours = w->host;
    w->ours.logger = forward;
    w->ours.componentEnvironment = w;
    w->ours.stepFinished = NULL; /* pythonfmu steps synchronously */
    fmi2Component c = f(name, type, guid, resources, cb ? &w->ours : NULL, visible, fmi2True);
    if (!c) { free(w); return NULL; }
    w->c = c;
    pthread_mutex_lock(&wraps_lock);
    w->next = wraps;
    wraps = w;
    pthread_mutex_unlock(&wraps_lock);
    if (!registered) registered = !atexit(teardown_first); /* runs before the state's destructors */
    return c;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    static fmi2DoStepTYPE *f;
    if (!f && impl) f = (fmi2DoStepTYPE *)dlsym(impl, "fmi2DoStep");
    if (!f) return fmi2Error;
    fmi2Status status = f(c, t, h, noSetPrior);
    return status == fmi2Discard ? fmi2Error : status;
}

void fmi2FreeInstance(fmi2Component c) {
    static fmi2FreeInstanceTYPE *f;
    if (!f && impl) f = (fmi2FreeInstanceTYPE *)dlsym(impl, "fmi2FreeInstance");
    if (f) f(c);
    free(wrap_of(c, 1));
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    Wrap *w = wrap_of(c, 0);
    if (!w) { CALL(fmi2SetDebugLogging, fmi2Error, c, on, n, cats); }
    w->host_logging = on; /* pythonfmu's model keeps logging: its errors still reach the host */
    CALL(fmi2SetDebugLogging, fmi2Error, c, fmi2True, 0, NULL);
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real stop) {
    CALL(fmi2SetupExperiment, fmi2Error, c, tolDef, tol, t0, stopDef, stop);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { CALL(fmi2EnterInitializationMode, fmi2Error, c); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { CALL(fmi2ExitInitializationMode, fmi2Error, c); }
fmi2Status fmi2Terminate(fmi2Component c) { CALL(fmi2Terminate, fmi2Error, c); }
fmi2Status fmi2Reset(fmi2Component c) { CALL(fmi2Reset, fmi2Error, c); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    CALL(fmi2GetReal, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    CALL(fmi2GetInteger, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    CALL(fmi2GetBoolean, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    CALL(fmi2GetString, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    CALL(fmi2SetReal, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    CALL(fmi2SetInteger, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    CALL(fmi2SetBoolean, fmi2Error, c, vr, n, v);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    CALL(fmi2SetString, fmi2Error, c, vr, n, v);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { CALL(fmi2GetFMUstate, fmi2Error, c, s); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { CALL(fmi2SetFMUstate, fmi2Error, c, s); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { CALL(fmi2FreeFMUstate, fmi2Error, c, s); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    CALL(fmi2SerializedFMUstateSize, fmi2Error, c, s, n);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    CALL(fmi2SerializeFMUstate, fmi2Error, c, s, b, n);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    CALL(fmi2DeSerializeFMUstate, fmi2Error, c, b, n, s);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    CALL(fmi2GetDirectionalDerivative, fmi2Error, c, u, nu, z, nz, dv, dz);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                       const fmi2Real v[]) {
    CALL(fmi2SetRealInputDerivatives, fmi2Error, c, vr, n, o, v);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                        fmi2Real v[]) {
    CALL(fmi2GetRealOutputDerivatives, fmi2Error, c, vr, n, o, v);
}
fmi2Status fmi2CancelStep(fmi2Component c) { CALL(fmi2CancelStep, fmi2Error, c); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { CALL(fmi2GetStatus, fmi2Error, c, s, v); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    CALL(fmi2GetRealStatus, fmi2Error, c, s, v);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    CALL(fmi2GetIntegerStatus, fmi2Error, c, s, v);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    CALL(fmi2GetBooleanStatus, fmi2Error, c, s, v);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    CALL(fmi2GetStringStatus, fmi2Error, c, s, v);
}
