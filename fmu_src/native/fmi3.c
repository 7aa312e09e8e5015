/* FMI 3.0 co-simulation glue of the native VFSBearing FMU (the core is vfs_fmu.c).
 *
 * Variables as in FMI 2 (Real -> Float64, Integer -> Int32), plus the independent variable
 * `time` that FMI 3 requires (value reference VFS_NV, after the shared table). Model exchange
 * and scheduled execution are not provided (their instantiate returns NULL); every other
 * function the standard lists is exported and answers fmi3Error with a message when it does
 * not apply. A freed or foreign instance pointer is refused (magic number). */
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
    void *handle;
    (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    h = (host3 *)calloc(1, sizeof *h);
    if (h == NULL) return NULL;
    h->log = logMessage;
    h->env = instanceEnvironment;
    if (eventModeUsed) {
        log3(h, fmi3Error, "logStatusError",
             "fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode=false)");
        free(h);
        return NULL;
    }
    handle = vfs_new(3, instanceName, instantiationToken, resourcePath, 0, log3, h,
                     loggingOn != 0);
    if (handle == NULL) free(h);
    return handle;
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

void fmi3FreeInstance(fmi3Instance c) {
    void *h = NULL;
    /* freed twice, or not ours: ignored (FMI: no status), nothing touched */
    if (vfs_release(c, &h) == 0) free(h);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    CHECK(c);
    if (vfs_allowed(INST(c), "fmi3EnterInitializationMode", VFS_MODE_INSTANTIATED))
        return fmi3Error;
    if (vfs_set_start_time(INST(c), startTime)) return fmi3Error;
    return (fmi3Status)vfs_enter_init(INST(c));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)vfs_exit_init(INST(c));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    CHECK(c);
    NOPE(c, "fmi3EnterEventMode", "event mode is not supported (hasEventMode=false)");
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)vfs_terminate(INST(c));
}

fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK(c);
    return (fmi3Status)vfs_reset(INST(c));
}

/* ---- Float64 (with `time`), Int32, Boolean, String -------------------------------------- */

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

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3GetInt32", "nValues < nValueReferences");
    return (fmi3Status)vfs_get_int(INST(c), vr, nvr, (int *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3SetInt32", "nValues < nValueReferences");
    return (fmi3Status)vfs_set_int(INST(c), vr, nvr, (const int *)values);
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    int tmp[VFS_NV];
    size_t i, k, n;
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3GetBoolean", "nValues < nValueReferences");
    if (vfs_check_arrays(INST(c), "fmi3GetBoolean", vr, nvr, values)) return fmi3Error;
    if (nvr == 0) return (fmi3Status)vfs_get_bool(INST(c), vr, 0, tmp);
    for (k = 0; k < nvr; k += n) { /* repeated references: in chunks of VFS_NV */
        n = nvr - k < VFS_NV ? nvr - k : VFS_NV;
        if (vfs_get_bool(INST(c), vr + k, n, tmp)) return fmi3Error;
        for (i = 0; i < n; i++) values[k + i] = tmp[i] != 0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    int tmp[VFS_NV];
    size_t i, k, n;
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3SetBoolean", "nValues < nValueReferences");
    if (vfs_check_arrays(INST(c), "fmi3SetBoolean", vr, nvr, values)) return fmi3Error;
    if (nvr == 0) return (fmi3Status)vfs_set_bool(INST(c), vr, 0, tmp);
    for (k = 0; k < nvr; k += n) { /* (the only Boolean is an output: always refused) */
        n = nvr - k < VFS_NV ? nvr - k : VFS_NV;
        for (i = 0; i < n; i++) tmp[i] = values[k + i] != 0;
        if (vfs_set_bool(INST(c), vr + k, n, tmp)) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3GetString", "nValues < nValueReferences");
    return (fmi3Status)vfs_get_string(INST(c), vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    CHECK(c);
    if (nValues < nvr) NOPE(c, "fmi3SetString", "nValues < nValueReferences");
    return (fmi3Status)vfs_set_string(INST(c), vr, nvr, values);
}

/* ---- the types the FMU has no variable of ---------------------------------------------- */

#define NO_GET(Name, T)                                                                      \
    fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,      \
                             T values[], size_t nValues) {                                   \
        (void)values, (void)nValues;                                                         \
        CHECK(c);                                                                            \
        return (fmi3Status)vfs_no_such_type(INST(c), "fmi3Get" #Name, vr, nvr);              \
    }
#define NO_SET(Name, T)                                                                      \
    fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,      \
                             const T values[], size_t nValues) {                             \
        (void)values, (void)nValues;                                                         \
        CHECK(c);                                                                            \
        return (fmi3Status)vfs_no_such_type(INST(c), "fmi3Set" #Name, vr, nvr);              \
    }
NO_GET(Float32, fmi3Float32)
NO_GET(Int8, fmi3Int8)
NO_GET(UInt8, fmi3UInt8)
NO_GET(Int16, fmi3Int16)
NO_GET(UInt16, fmi3UInt16)
NO_GET(UInt32, fmi3UInt32)
NO_GET(Int64, fmi3Int64)
NO_GET(UInt64, fmi3UInt64)
NO_SET(Float32, fmi3Float32)
NO_SET(Int8, fmi3Int8)
NO_SET(UInt8, fmi3UInt8)
NO_SET(Int16, fmi3Int16)
NO_SET(UInt16, fmi3UInt16)
NO_SET(UInt32, fmi3UInt32)
NO_SET(Int64, fmi3Int64)
NO_SET(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    CHECK(c);
    return (fmi3Status)vfs_no_such_type(INST(c), "fmi3GetBinary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    CHECK(c);
    return (fmi3Status)vfs_no_such_type(INST(c), "fmi3SetBinary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)values;
    CHECK(c);
    return (fmi3Status)vfs_no_such_type(INST(c), "fmi3GetClock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    CHECK(c);
    return (fmi3Status)vfs_no_such_type(INST(c), "fmi3SetClock", vr, nvr);
}

/* ---- dependencies, states, derivatives --------------------------------------------------- */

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

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK(c);
    return (fmi3Status)vfs_get_state(INST(c), FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    CHECK(c);
    return (fmi3Status)vfs_set_state(INST(c), FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK(c);
    return (fmi3Status)vfs_free_state(INST(c), FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    CHECK(c);
    if (size == NULL) NOPE(c, "fmi3SerializedFMUStateSize", "NULL size");
    return (fmi3Status)vfs_state_size(INST(c), FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK(c);
    return (fmi3Status)vfs_serialize(INST(c), FMUState, (unsigned char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK(c);
    return (fmi3Status)vfs_deserialize(INST(c), (const unsigned char *)serializedState, size,
                                       FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    CHECK(c);
    NOPE(c, "fmi3GetDirectionalDerivative", "not provided (the outputs k_xx, k_xy, k_yy are "
         "the tangent)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    CHECK(c);
    NOPE(c, "fmi3GetAdjointDerivative", "not provided");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    CHECK(c);
    NOPE(c, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    CHECK(c);
    NOPE(c, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

/* ---- clocks, events, model exchange: not provided --------------------------------------- */

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier q[]) {
    (void)vr, (void)n, (void)intervals, (void)q;
    CHECK(c);
    NOPE(c, "fmi3GetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier q[]) {
    (void)vr, (void)n, (void)counters, (void)resolutions, (void)q;
    CHECK(c);
    NOPE(c, "fmi3GetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)n, (void)shifts;
    CHECK(c);
    NOPE(c, "fmi3GetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)n, (void)counters, (void)resolutions;
    CHECK(c);
    NOPE(c, "fmi3GetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)n, (void)intervals;
    CHECK(c);
    NOPE(c, "fmi3SetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)n, (void)counters, (void)resolutions;
    CHECK(c);
    NOPE(c, "fmi3SetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)n, (void)shifts;
    CHECK(c);
    NOPE(c, "fmi3SetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)n, (void)counters, (void)resolutions;
    CHECK(c);
    NOPE(c, "fmi3SetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    CHECK(c);
    NOPE(c, "fmi3EvaluateDiscreteStates", "event mode is not supported");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined, (void)nextEventTime;
    CHECK(c);
    NOPE(c, "fmi3UpdateDiscreteStates", "event mode is not supported");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    CHECK(c);
    NOPE(c, "fmi3EnterContinuousTimeMode", "no model exchange");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    CHECK(c);
    NOPE(c, "fmi3CompletedIntegratorStep", "no model exchange");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    CHECK(c);
    NOPE(c, "fmi3SetTime", "no model exchange");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    CHECK(c);
    NOPE(c, "fmi3SetContinuousStates", "no model exchange");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 d[], size_t nx) {
    (void)d, (void)nx;
    CHECK(c);
    NOPE(c, "fmi3GetContinuousStateDerivatives", "no model exchange");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 e[], size_t ne) {
    (void)e, (void)ne;
    CHECK(c);
    NOPE(c, "fmi3GetEventIndicators", "no model exchange");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    CHECK(c);
    NOPE(c, "fmi3GetContinuousStates", "no model exchange");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    (void)x, (void)nx;
    CHECK(c);
    NOPE(c, "fmi3GetNominalsOfContinuousStates", "no model exchange");
}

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

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    CHECK(c);
    NOPE(c, "fmi3EnterStepMode", "only with event mode (the FMU enters Step Mode at the end "
         "of initialization)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr, (void)n, (void)orders, (void)values, (void)nValues;
    CHECK(c);
    NOPE(c, "fmi3GetOutputDerivatives", "not provided (maxOutputDerivativeOrder=0)");
}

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

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    CHECK(c);
    NOPE(c, "fmi3ActivateModelPartition", "no scheduled execution");
}
