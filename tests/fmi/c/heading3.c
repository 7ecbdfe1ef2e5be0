/* The heading controller of heading.c as an FMI 3.0 co-simulation FMU, written against FMPy's copy of
 * the FMI 3.0 headers: w = k_theta * theta_e - k_d * d (clipped to max_w), v = v_frac * max_v. Only
 * the functions a co-simulation master calls are defined (FMPy binds each one when it is first called). */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

enum { VR_D, VR_THETA_E, VR_GOAL, VR_MAX_V, VR_MAX_W, VR_V_CMD, VR_W_CMD, VR_K_THETA, VR_K_D, VR_V_FRAC, NREAL };
enum { VR_BEHAVIOUR = NREAL };  /* FMI 3: one value reference space over every type */

typedef struct {
    double r[NREAL];
    int behaviour;
} Heading;

static void start_values(Heading *h) {
    memset(h->r, 0, sizeof h->r);
    h->r[VR_MAX_V] = 0.5; h->r[VR_MAX_W] = 1.0;
    h->r[VR_K_THETA] = 1.5; h->r[VR_K_D] = 1.0; h->r[VR_V_FRAC] = 0.6;
    h->behaviour = 0;
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cats[]) { return fmi3OK; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean eventMode, fmi3Boolean earlyReturn,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update) {
    if (eventMode || earlyReturn) return NULL;
    Heading *h = calloc(1, sizeof *h);
    start_values(h);
    return h;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stopDef, fmi3Float64 stop) { return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { start_values((Heading *)c); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NREAL) return fmi3Error; v[k] = h->r[vr[k]]; }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NREAL) return fmi3Error; h->r[vr[k]] = v[k]; }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    Heading *h = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] != VR_BEHAVIOUR) return fmi3Error; v[k] = h->behaviour; }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 dt, fmi3Boolean noSetPrior, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    Heading *h = c;
    double *r = h->r;
    double w = r[VR_K_THETA] * r[VR_THETA_E] - r[VR_K_D] * r[VR_D];
    double wmax = r[VR_MAX_W];
    r[VR_W_CMD] = w > wmax ? wmax : (w < -wmax ? -wmax : w);
    r[VR_V_CMD] = r[VR_V_FRAC] * r[VR_MAX_V];
    h->behaviour = 0;
    *event = fmi3False; *terminate = fmi3False; *early = fmi3False; *last = t + dt;
    return fmi3OK;
}
