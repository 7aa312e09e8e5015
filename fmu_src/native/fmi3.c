/* FMI 3.0 co-simulation glue of the native VFSBearing FMU (the core is vfs_fmu.c).
 *
 * Variables as in FMI 2 (Real -> Float64, Integer -> Int32), plus the independent variable
 * `time` that FMI 3 requires (value reference VFS_NV, after the shared table). Model exchange
 * and scheduled execution are not provided (their instantiate returns NULL); every other
 * function the standard lists is exported and answers fmi3Error with a message when it does
 * not apply. A freed or foreign instance handle is refused (the registry).
 *
 * Only the functions with logic of their own are here: the plain ones (forwarded to the core,
 * or not provided) are generated from the standard's function types into vfs_fmi3_entry.c
 * (fmu_src/fmi_entry.py), which also checks that every function is defined once. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "vfs_fmu.h"
#include "vfs_fmu_vars.h"

#define VR_TIME ((fmi3ValueReference)VFS_NV)

typedef struct {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
} host3;

static void log3(void *ctx, int status, const char *category, const char *message) {
    host3 *h = (host3 *)ctx;
    if (h->log != NULL) h->log(h->env, (fmi3Status)status, category, message);
}

/* The handle is looked up in the registry of live instances before anything is touched: a
 * NULL, freed, stale or foreign handle is fmi3Error (no instance to log through). */
#define INST(c) inst_
#define CHECK(c)                                                                             \
    vfs_inst *const inst_ = vfs_lookup(c);                                                \
    if (inst_ == NULL) return fmi3Error
#define NOPE(c, fn, why) return (fmi3Status)vfs_error(INST(c), fn, why)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories, (void)categories;
    CHECK(c);
    vfs_set_logging(INST(c), loggingOn != 0);
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: VFSBearing is a co-simulation FMU");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    host3 *h;
    (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    h = (host3 *)calloc(1, sizeof *h);
    if (h == NULL) return NULL;
    h->log = logMessage;
    h->env = instanceEnvironment;
    return vfs_new(3, instanceName, instantiationToken, resourcePath, 0, log3, h, loggingOn != 0,
                   eventModeUsed ? "fmi3InstantiateCoSimulation: event mode is not supported "
                                   "(hasEventMode=false)" : NULL);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: VFSBearing is a co-simulation FMU");
    return NULL;
}

/* freed twice, or not ours: ignored (FMI: no status), nothing touched */
void fmi3FreeInstance(fmi3Instance c) { vfs_release(c); }

/* ---- Float64, with `time` (the other types' accessors are generated) --------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    size_t i;
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3GetFloat64", "nValues < nValueReferences");
    if (vfs_check_arrays(INST(c), "fmi3GetFloat64", vr, nvr, values)) return fmi3Error;
    for (i = 0; i < nvr; i++)
        if (vr[i] == VR_TIME) break;
    if (i == nvr) return (fmi3Status)vfs_get_real(INST(c), vr, nvr, values);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) {
            if (vfs_allowed(INST(c), "fmi3GetFloat64", VFS_MODE_GET)) return fmi3Error;
            values[i] = vfs_time(INST(c));
        } else if (vfs_get_real(INST(c), &vr[i], 1, &values[i])) {
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    size_t i;
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3SetFloat64", "nValues < nValueReferences");
    if (vfs_check_arrays(INST(c), "fmi3SetFloat64", vr, nvr, values)) return fmi3Error;
    for (i = 0; i < nvr; i++)
        if (vr[i] == VR_TIME) NOPE(c, "fmi3SetFloat64", "time is the independent variable");
    return (fmi3Status)vfs_set_real(INST(c), vr, nvr, values);
}

/* ---- dependencies ------------------------------------------------------------------------ */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr,
                                               size_t *nDependencies) {
    CHECK(c);
    if (vr > VR_TIME) NOPE(c, "fmi3GetNumberOfVariableDependencies", "unknown value reference");
    if (nDependencies == NULL) NOPE(c, "fmi3GetNumberOfVariableDependencies", "NULL nDependencies");
    *nDependencies = 0; /* no direct feed-through: outputs depend on nothing at the same time */
    return fmi3OK;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds;
    CHECK(c);
    if (dependent > VR_TIME) NOPE(c, "fmi3GetVariableDependencies", "unknown value reference");
    if (nDependencies != 0) NOPE(c, "fmi3GetVariableDependencies", "no dependencies");
    return fmi3OK;
}

/* ---- model exchange's counts: none (its other functions are generated) ------------------- */

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    CHECK(c);
    if (n == NULL) NOPE(c, "fmi3GetNumberOfEventIndicators", "NULL n");
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    CHECK(c);
    if (n == NULL) NOPE(c, "fmi3GetNumberOfContinuousStates", "NULL n");
    *n = 0;
    return fmi3OK;
}

/* ---- co-simulation ------------------------------------------------------------------------ */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int r;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c);
    r = vfs_do_step(INST(c), currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = vfs_time(INST(c));
    return (fmi3Status)r;
}
