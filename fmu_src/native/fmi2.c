/* FMI 2.0 co-simulation glue of the native VFSBearing FMU (the core is vfs_fmu.c).
 *
 * Every call on an instance first looks its handle up in the registry of live instances
 * (vfs_fmu_registry.c: a freed, stale or foreign handle is refused with fmi2Error and never
 * dereferenced); every pointer argument is checked before use; recoverable problems are fmi2Error with a
 * logged message, never fmi2Fatal. Messages are passed to the host's variadic logger with no
 * format directives left in them ('%' doubled). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "vfs_fmu.h"

typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char name[128];
} host2;

static void log2(void *ctx, int status, const char *category, const char *message) {
    host2 *h = (host2 *)ctx;
    char buf[3100];
    size_t i, k = 0;
    if (h->logger == NULL) return;
    for (i = 0; message[i] && k + 2 < sizeof buf; i++) {
        if (message[i] == '%') buf[k++] = '%';
        buf[k++] = message[i];
    }
    buf[k] = 0;
    h->logger(h->env, h->name, (fmi2Status)status, category, buf);
}

/* The handle handed to the host names the core instance; its host callbacks live in a block
 * allocated with it (freed by fmi2FreeInstance). */
/* The handle is looked up in the registry of live instances before anything is touched: a
 * NULL, freed, stale or foreign handle is fmi2Error (no instance to log through). */
#define INST(c) inst_
#define CHECK(c)                                                                             \
    vfs_inst *const inst_ = vfs_lookup(c);                                                \
    if (inst_ == NULL) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK(c);
    vfs_set_logging(INST(c), loggingOn != 0);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    host2 *h = (host2 *)calloc(1, sizeof *h);
    void *handle;
    (void)visible;
    if (h == NULL) return NULL;
    if (functions != NULL) {
        h->logger = functions->logger;
        h->env = functions->componentEnvironment;
    }
    snprintf(h->name, sizeof h->name, "%s", instanceName ? instanceName : "");
    if (fmuType != fmi2CoSimulation) {
        log2(h, fmi2Error, "logStatusError",
             "fmi2Instantiate: VFSBearing is a co-simulation FMU (no model exchange)");
        free(h);
        return NULL;
    }
    handle = vfs_new(2, instanceName, fmuGUID, fmuResourceLocation, 1, log2, h, loggingOn != 0);
    if (handle == NULL) free(h);
    return handle;
}

void fmi2FreeInstance(fmi2Component c) {
    void *h = NULL;
    /* freed twice, or not ours: ignored (FMI: no status), nothing touched */
    if (vfs_release(c, &h) == 0) free(h);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK(c);
    if (vfs_allowed(INST(c), "fmi2SetupExperiment", VFS_MODE_INSTANTIATED)) return fmi2Error;
    return (fmi2Status)vfs_set_start_time(INST(c), startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)vfs_enter_init(INST(c));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)vfs_exit_init(INST(c));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)vfs_terminate(INST(c));
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)vfs_reset(INST(c));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)vfs_get_real(INST(c), vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    CHECK(c);
    return (fmi2Status)vfs_get_int(INST(c), vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    CHECK(c);
    return (fmi2Status)vfs_get_bool(INST(c), vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    CHECK(c);
    return (fmi2Status)vfs_get_string(INST(c), vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)vfs_set_real(INST(c), vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    CHECK(c);
    return (fmi2Status)vfs_set_int(INST(c), vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    CHECK(c);
    return (fmi2Status)vfs_set_bool(INST(c), vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    CHECK(c);
    return (fmi2Status)vfs_set_string(INST(c), vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)vfs_get_state(INST(c), FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(c);
    return (fmi2Status)vfs_set_state(INST(c), FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)vfs_free_state(INST(c), FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK(c);
    if (size == NULL) return (fmi2Status)vfs_error(INST(c), "fmi2SerializedFMUstateSize", "NULL size");
    return (fmi2Status)vfs_state_size(INST(c), FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    CHECK(c);
    return (fmi2Status)vfs_serialize(INST(c), FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK(c);
    return (fmi2Status)vfs_deserialize(INST(c), (const unsigned char *)serializedState, size,
                                       FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown;
    (void)dvUnknown;
    CHECK(c);
    return (fmi2Status)vfs_error(INST(c), "fmi2GetDirectionalDerivative",
                                 "not provided (providesDirectionalDerivative=false); the "
                                 "outputs k_xx, k_xy, k_yy are the tangent");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    CHECK(c);
    return (fmi2Status)vfs_set_input_derivatives(INST(c), vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    CHECK(c);
    return (fmi2Status)vfs_error(INST(c), "fmi2GetRealOutputDerivatives",
                                 "not supported (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c);
    return (fmi2Status)vfs_do_step(INST(c), currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(c);
    return (fmi2Status)vfs_error(INST(c), "fmi2CancelStep", "doStep is synchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    CHECK(c);
    return (fmi2Status)vfs_error(INST(c), "fmi2GetStatus", "doStep is synchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(c);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = vfs_time(INST(c));
        return fmi2OK;
    }
    return (fmi2Status)vfs_error(INST(c), "fmi2GetRealStatus", "only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    CHECK(c);
    return (fmi2Status)vfs_error(INST(c), "fmi2GetIntegerStatus", "doStep is synchronous");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(c);
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False;
        return fmi2OK;
    }
    return (fmi2Status)vfs_error(INST(c), "fmi2GetBooleanStatus", "only fmi2Terminated");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    CHECK(c);
    return (fmi2Status)vfs_error(INST(c), "fmi2GetStringStatus", "doStep is synchronous");
}
