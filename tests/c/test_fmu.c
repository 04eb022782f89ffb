/* A small co-simulation FMU for the master's tests, built by them with the system C compiler.
 *
 * It allocates its instance through the importer's allocateMemory callback (and refuses to
 * instantiate without the memory callbacks), checks that memory is zeroed, and frees it
 * through freeMemory. Variables (value references):
 *   0 u      Real input, start 1
 *   1 y      Real output, y = gain * u + offset (direct feedthrough)
 *   2 x      Real output, x = integral of u (no feedthrough)
 *   3 gain   Real parameter, start 1
 *   4 stop_at Real parameter, start 1e300: a step that reaches it returns fmi2Discard with
 *            fmi2Terminated true (the FMU asks to end the simulation)
 *   5 k      Integer input, start 0
 *   6 n      Integer output, n = k + number of steps taken
 *   7 b      Boolean input, start false
 *   8 nb     Boolean output, nb = !b
 *   9 s      String input, start ""
 *  10 s_out  String output, s_out = s
 *  11 t      Real output, the FMU's time
 *  12 stop_status Integer parameter, start 2: the status of the step that reaches stop_at
 *            (2 fmi2Discard, 3 fmi2Error)
 *  13 offset Real parameter, start 0
 *  16 p_setup Real parameter, start 0, set back to 0 by fmi2SetupExperiment (as 20-sim's
 *            FMUs set every parameter back to its start value there)
 *  17 w      Real output, w = x + u (state and direct feedthrough)
 * FMU states (fmi2GetFMUstate, SetFMUstate, FreeFMUstate) are copies of the instance;
 * fmi2GetInteger of vr 14 counts the fmi2SetFMUstate calls, of vr 15 the fmi2SetString calls.
 */
#include <stdio.h>
#include <string.h>
#include "fmi2_min.h"

#define NR 12

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    double time;
    double u, x, gain, stop_at, offset, p_setup;
    int k, steps, b, terminated, stop_status, restores, string_sets;
    char s[256];
} Instance;

static void log_msg(Instance *inst, fmi2Status status, const char *msg) {
    if (inst->cb.logger)
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, "logStatusError", msg);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats; return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *f,
                                     fmi2Boolean visible, fmi2Boolean logging) {
    (void)type; (void)guid; (void)resources; (void)visible; (void)logging;
    if (!f || !f->allocateMemory || !f->freeMemory) {
        if (f && f->logger)
            f->logger(f->componentEnvironment, name, fmi2Error, "logStatusError",
                      "allocateMemory and freeMemory are required");
        return NULL;
    }
    Instance *inst = f->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    const unsigned char *bytes = (const unsigned char *)inst;
    for (size_t i = 0; i < sizeof(Instance); i++) {
        if (bytes[i] != 0) {
            f->logger(f->componentEnvironment, name, fmi2Error, "logStatusError",
                      "allocateMemory returned memory that is not zeroed");
            f->freeMemory(inst);
            return NULL;
        }
    }
    f->freeMemory(NULL); /* allowed: freeing NULL does nothing */
    inst->cb = *f;
    strncpy(inst->name, name ? name : "", sizeof inst->name - 1);
    inst->u = 1.0;
    inst->gain = 1.0;
    inst->stop_at = 1e300;
    inst->stop_status = fmi2Discard;
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = c;
    if (inst) inst->cb.freeMemory(inst);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    ((Instance *)c)->time = start;
    ((Instance *)c)->p_setup = 0.0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2Error; }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = inst->u; break;
        case 1: v[i] = inst->gain * inst->u + inst->offset; break;
        case 2: v[i] = inst->x; break;
        case 3: v[i] = inst->gain; break;
        case 4: v[i] = inst->stop_at; break;
        case 11: v[i] = inst->time; break;
        case 13: v[i] = inst->offset; break;
        case 16: v[i] = inst->p_setup; break;
        case 17: v[i] = inst->x + inst->u; break;
        default: log_msg(inst, fmi2Error, "no such Real"); return fmi2Error;
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: inst->u = v[i]; break;
        case 3: inst->gain = v[i]; break;
        case 4: inst->stop_at = v[i]; break;
        case 13: inst->offset = v[i]; break;
        case 16: inst->p_setup = v[i]; break;
        default: log_msg(inst, fmi2Error, "cannot set this Real"); return fmi2Error;
        }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 5) v[i] = inst->k;
        else if (vr[i] == 12) v[i] = inst->stop_status;
        else if (vr[i] == 6) v[i] = inst->k + inst->steps;
        else if (vr[i] == 14) v[i] = inst->restores;
        else if (vr[i] == 15) v[i] = inst->string_sets;
        else { log_msg(inst, fmi2Error, "no such Integer"); return fmi2Error; }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 5) inst->k = v[i];
        else if (vr[i] == 12) inst->stop_status = v[i];
        else { log_msg(inst, fmi2Error, "cannot set this Integer"); return fmi2Error; }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 7) v[i] = inst->b;
        else if (vr[i] == 8) v[i] = !inst->b;
        else { log_msg(inst, fmi2Error, "no such Boolean"); return fmi2Error; }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 7) inst->b = v[i] != 0;
        else { log_msg(inst, fmi2Error, "cannot set this Boolean"); return fmi2Error; }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Instance *inst = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 9 || vr[i] == 10) v[i] = inst->s;
        else { log_msg(inst, fmi2Error, "no such String"); return fmi2Error; }
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Instance *inst = c;
    inst->string_sets += 1;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 9) {
            strncpy(inst->s, v[i] ? v[i] : "", sizeof inst->s - 1);
            inst->s[sizeof inst->s - 1] = 0;
        } else { log_msg(inst, fmi2Error, "cannot set this String"); return fmi2Error; }
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *inst = c;
    (void)no_prior;
    if (inst->terminated) return fmi2Error;
    if (t + h > inst->stop_at + 1e-12) {
        char msg[128];
        snprintf(msg, sizeof msg, "the model ends at t = %g s", inst->stop_at);
        log_msg(inst, (fmi2Status)inst->stop_status, msg);
        inst->terminated = 1;
        return (fmi2Status)inst->stop_status;
    }
    inst->x += inst->u * h;
    inst->time = t + h;
    inst->steps += 1;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, fmi2StatusKind k, fmi2Status *v) { (void)c; (void)k; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Error;
    *v = ((Instance *)c)->time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, fmi2StatusKind k, fmi2Integer *v) { (void)c; (void)k; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fmi2Error;
    *v = ((Instance *)c)->terminated;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, fmi2StatusKind k, fmi2String *v) { (void)c; (void)k; (void)v; return fmi2Error; }

/* A state is a copy of the instance (the callbacks and name included); restoring it keeps
 * the count of restores. */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *inst = c;
    if (!*s) *s = inst->cb.allocateMemory(1, sizeof(Instance));
    if (!*s) return fmi2Error;
    memcpy(*s, inst, sizeof(Instance));
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Instance *inst = c;
    int restores = inst->restores;
    if (!s) return fmi2Error;
    memcpy(inst, s, sizeof(Instance));
    inst->restores = restores + 1;
    return fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *inst = c;
    if (s && *s) { inst->cb.freeMemory(*s); *s = NULL; }
    return fmi2OK;
}

/* Optional capabilities the FMU does not have. */
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)c; (void)s; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real du[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz; return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
