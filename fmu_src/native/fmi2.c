/* FMI 2.0 co-simulation glue of the native VFSBearing FMU (the core is vfs_fmu.c).
 *
 * Every call on an instance first looks its handle up in the registry of live instances
 * (vfs_fmu_registry.c: a freed, stale or foreign handle is refused with fmi2Error and never
 * dereferenced); every pointer argument is checked before use; recoverable problems are
 * fmi2Error with a logged message, never fmi2Fatal. Messages are passed to the host's variadic logger with no
 * format directives left in them ('%' doubled).
 *
 * Only the functions with logic of their own are here: the plain ones (forwarded to the core,
 * or not provided) are generated from the standard's function types into vfs_fmi2_entry.c
 * (fmu_src/fmi_entry.py), which also checks that every function is defined once. */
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

static void host_log2(void *ctx, int status, const char *category, const char *message) {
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
    (void)visible;
    if (h == NULL) return NULL;
    if (functions != NULL) {
        h->logger = functions->logger;
        h->env = functions->componentEnvironment;
    }
    snprintf(h->name, sizeof h->name, "%s", instanceName ? instanceName : "");
    return vfs_new(2, instanceName, fmuGUID, fmuResourceLocation, 1, host_log2, h, loggingOn != 0,
                   fmuType == fmi2CoSimulation ? NULL
                   : "fmi2Instantiate: VFSBearing is a co-simulation FMU (no model exchange)");
}

/* freed twice, or not ours: ignored (FMI: no status), nothing touched */
void fmi2FreeInstance(fmi2Component c) { vfs_release(c); }

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(c);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = vfs_time(INST(c));
        return fmi2OK;
    }
    return (fmi2Status)vfs_error(INST(c), "fmi2GetRealStatus", "only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(c);
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False;
        return fmi2OK;
    }
    return (fmi2Status)vfs_error(INST(c), "fmi2GetBooleanStatus", "only fmi2Terminated");
}
