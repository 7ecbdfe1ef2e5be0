/* A proportional heading controller as an FMI 2.0 co-simulation FMU, written against FMPy's copy of
 * the FMI 2.0 headers: w = k_theta * theta_e - k_d * d (clipped to max_w), v = v_frac * max_v.
 * A resources/fail.txt holding "STEP MODE" makes doStep at step STEP return Discard (MODE 1) or
 * Error (2), or the output w_cmd NaN (3): the adapter's handling of a failing FMU is tested with it. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum { VR_D, VR_THETA_E, VR_GOAL, VR_MAX_V, VR_MAX_W, VR_V_CMD, VR_W_CMD, VR_K_THETA, VR_K_D, VR_V_FRAC, NREAL };
enum { VR_BEHAVIOUR, VR_FAIL_STEP, VR_FAIL_MODE, NINT };

typedef struct {
    double r[NREAL];
    int i[NINT];
    int fail_step, fail_mode;
    long step;
    const fmi2CallbackFunctions *cb;
    char name[64];
} Heading;

static void start_values(Heading *h) {
    memset(h->r, 0, sizeof h->r);
    h->r[VR_MAX_V] = 0.5; h->r[VR_MAX_W] = 1.0;
    h->r[VR_K_THETA] = 1.5; h->r[VR_K_D] = 1.0; h->r[VR_V_FRAC] = 0.6;
    h->i[VR_BEHAVIOUR] = 0; h->i[VR_FAIL_STEP] = h->fail_step; h->i[VR_FAIL_MODE] = h->fail_mode;
    h->step = 0;
}

static void say(Heading *h, fmi2Status status, const char *message) {
    if (h->cb && h->cb->logger) h->cb->logger(h->cb->componentEnvironment, h->name, status, "logStatusError", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    Heading *h = calloc(1, sizeof *h);
    h->cb = cb;
    strncpy(h->name, name ? name : "heading", sizeof h->name - 1);
    h->fail_step = -1;
    if (resources && strncmp(resources, "file://", 7) == 0) {
        char path[4096];
        snprintf(path, sizeof path, "%s/fail.txt", resources + 7);
        FILE *f = fopen(path, "r");
        if (f) {
            if (fscanf(f, "%d %d", &h->fail_step, &h->fail_mode) != 2) h->fail_step = -1;
            fclose(f);
        }
    }
    start_values(h);
    return h;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real stop) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { start_values((Heading *)c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NREAL) return fmi2Error; v[k] = h->r[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NREAL) return fmi2Error; h->r[vr[k]] = v[k]; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NINT) return fmi2Error; v[k] = h->i[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NINT) return fmi2Error; h->i[vr[k]] = v[k]; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real dt, fmi2Boolean noSetPrior) {
    Heading *h = c;
    double *r = h->r;
    if (h->step == h->i[VR_FAIL_STEP]) {
        int mode = h->i[VR_FAIL_MODE];
        if (mode == 1) { say(h, fmi2Discard, "deliberate discard"); return fmi2Discard; }
        if (mode == 2) { say(h, fmi2Error, "deliberate error"); return fmi2Error; }
        if (mode == 3) { r[VR_W_CMD] = NAN; h->step++; return fmi2OK; }
    }
    double w = r[VR_K_THETA] * r[VR_THETA_E] - r[VR_K_D] * r[VR_D];
    double wmax = r[VR_MAX_W];
    r[VR_W_CMD] = w > wmax ? wmax : (w < -wmax ? -wmax : w);
    r[VR_V_CMD] = r[VR_V_FRAC] * r[VR_MAX_V];
    h->i[VR_BEHAVIOUR] = 0;
    h->step++;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                       const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                        fmi2Real v[]) { return fmi2Error; }
