/*
 * FMI 2.0 co-simulation forwarding shim for pythonfmu FMUs (linux64).
 *
 * pythonfmu 0.7 turns every Python exception into fmi2Fatal and then frees the Python instance,
 * so a bad parameter or a NaN input would kill the instance (and some hosts, e.g. libcosim,
 * abort the process on fmi2Fatal). The slaves of this project therefore never raise: they log
 * the problem with status fmi2Error and return normally. This shim sits in front of pythonfmu's
 * export library (renamed to pythonfmu-export.so beside it): it forwards every FMI call and
 * returns fmi2Error when the instance logged an error during that call, so the host gets a real
 * fmi2Error with a message, and the instance stays alive (fmi2SetFMUstate recovers it).
 *
 * It also makes libpython's symbols global before loading pythonfmu: if the host process has no
 * Python, it dlopen()s $VFS_FMU_LIBPYTHON (default libpython3.so.1.0 names, see below) with
 * RTLD_GLOBAL, which spares non-Python hosts the LD_PRELOAD in most setups.
 *
 * pythonfmu passes log messages on only with debug logging on: the shim always enables it
 * underneath and forwards to the host errors always, other messages only if it asked for them.
 *
 * Build: gcc -shared -fPIC -O2 -o <modelIdentifier>.so fmi2_status_shim.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmi2Component real;
    fmi2CallbackFunctions host;   /* the host's callbacks */
    fmi2CallbackFunctions mine;   /* given to pythonfmu: our logger, env = this wrapper */
    int errors;                   /* error messages logged during the current call */
    int host_logging;             /* the host's loggingOn / fmi2SetDebugLogging wish */
} Wrapper;

static void* g_lib = NULL;

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Wrapper* w = (Wrapper*)env;
    char buf[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "", ap);
    va_end(ap);
    if (status >= fmi2Error) w->errors++;
    /* pythonfmu only logs with debug logging on, so it is always on underneath; the host sees
       errors always and other messages only when it asked for logging */
    if (status < fmi2Error && !w->host_logging) return;
    if (w->host.logger) w->host.logger(w->host.componentEnvironment, name, status, category, "%s", buf);
}

static void ensure_python(void)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) return;
    const char* names[] = {getenv("VFS_FMU_LIBPYTHON"), "libpython3.11.so.1.0", "libpython3.11.so",
                           "libpython3.12.so.1.0", "libpython3.10.so.1.0", "libpython3.13.so.1.0",
                           NULL};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        if (names[i] && *names[i] && dlopen(names[i], RTLD_NOW | RTLD_GLOBAL)) return;
    }
}

/* pythonfmu 0.7 resets its static interpreter handle from a library destructor that runs after
 * the handle's own static destructor (double free at process exit in non-Python hosts). Resetting
 * it earlier, from an atexit handler registered after pythonfmu is loaded (so it runs first),
 * makes both later steps no-ops. Also runs when the shim is unloaded (dlclose): the next
 * instantiation recreates the handle. */
static void shim_atexit(void)
{
    if (!g_lib) return;
    void (*fin)(void) = (void (*)(void))dlsym(g_lib, "finalizePythonInterpreter");
    if (fin) fin();
}

static void* lib(void)
{
    if (g_lib) return g_lib;
    ensure_python();
    Dl_info info;
    if (!dladdr((void*)&lib, &info) || !info.dli_fname) return NULL;
    char path[4096];
    strncpy(path, info.dli_fname, sizeof path - 64);
    path[sizeof path - 64] = 0;
    char* slash = strrchr(path, '/');
    if (slash) slash[1] = 0; else path[0] = 0;
    strcat(path, "pythonfmu-export.so");
    g_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!g_lib) fprintf(stderr, "fmi2_status_shim: cannot load %s: %s\n", path, dlerror());
    else atexit(shim_atexit);
    return g_lib;
}

#define REAL(fname) ((__typeof__(&fname))dlsym(lib(), #fname))
#define W(c) ((Wrapper*)(c))
/* forward a call on instance c; map "logged an error" to fmi2Error */
#define FWD(fname, c, ...)                                                   \
    do {                                                                     \
        static __typeof__(&fname) f_ = NULL;                                 \
        if (!f_) f_ = REAL(fname);                                           \
        if (!c || !f_) return fmi2Error;                                     \
        W(c)->errors = 0;                                                    \
        fmi2Status s_ = f_(W(c)->real, ##__VA_ARGS__);                       \
        if (W(c)->errors && s_ < fmi2Error) s_ = fmi2Error;                  \
        return s_;                                                           \
    } while (0)

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions* fns,
                                     fmi2Boolean visible, fmi2Boolean loggingOn);
EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions* fns,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    __typeof__(&fmi2Instantiate) f = REAL(fmi2Instantiate);
    if (!f) return NULL;
    Wrapper* w = (Wrapper*)calloc(1, sizeof(Wrapper));
    if (!w) return NULL;
    if (fns) w->host = *fns;
    w->mine = w->host;
    w->mine.logger = shim_logger;
    w->mine.componentEnvironment = w;
    w->host_logging = loggingOn;
    w->real = f(name, type, guid, resources, &w->mine, visible, 1);
    if (!w->real) { free(w); return NULL; }
    return w;
}

EXPORT void fmi2FreeInstance(fmi2Component c);
EXPORT void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    __typeof__(&fmi2FreeInstance) f = REAL(fmi2FreeInstance);
    if (f) f(W(c)->real);
    free(c);
}

#define DECL(ret, fname, ...) EXPORT ret fname(__VA_ARGS__); EXPORT ret fname(__VA_ARGS__)

DECL(fmi2Status, fmi2SetDebugLogging, fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    (void)n;
    (void)cats;
    if (c) W(c)->host_logging = on;
    FWD(fmi2SetDebugLogging, c, 1, 0, NULL);
}
DECL(fmi2Status, fmi2SetupExperiment, fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
     fmi2Boolean stopDef, fmi2Real t1)
{ FWD(fmi2SetupExperiment, c, tolDef, tol, t0, stopDef, t1); }
DECL(fmi2Status, fmi2EnterInitializationMode, fmi2Component c) { FWD(fmi2EnterInitializationMode, c); }
DECL(fmi2Status, fmi2ExitInitializationMode, fmi2Component c) { FWD(fmi2ExitInitializationMode, c); }
DECL(fmi2Status, fmi2Terminate, fmi2Component c) { FWD(fmi2Terminate, c); }
DECL(fmi2Status, fmi2Reset, fmi2Component c) { FWD(fmi2Reset, c); }
DECL(fmi2Status, fmi2GetReal, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{ FWD(fmi2GetReal, c, vr, n, v); }
DECL(fmi2Status, fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{ FWD(fmi2GetInteger, c, vr, n, v); }
DECL(fmi2Status, fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{ FWD(fmi2GetBoolean, c, vr, n, v); }
DECL(fmi2Status, fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{ FWD(fmi2GetString, c, vr, n, v); }
DECL(fmi2Status, fmi2SetReal, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{ FWD(fmi2SetReal, c, vr, n, v); }
DECL(fmi2Status, fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Integer v[])
{ FWD(fmi2SetInteger, c, vr, n, v); }
DECL(fmi2Status, fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Boolean v[])
{ FWD(fmi2SetBoolean, c, vr, n, v); }
DECL(fmi2Status, fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2String v[])
{ FWD(fmi2SetString, c, vr, n, v); }
DECL(fmi2Status, fmi2GetFMUstate, fmi2Component c, fmi2FMUstate* s) { FWD(fmi2GetFMUstate, c, s); }
DECL(fmi2Status, fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s) { FWD(fmi2SetFMUstate, c, s); }
DECL(fmi2Status, fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate* s) { FWD(fmi2FreeFMUstate, c, s); }
DECL(fmi2Status, fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t* n)
{ FWD(fmi2SerializedFMUstateSize, c, s, n); }
DECL(fmi2Status, fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ FWD(fmi2SerializeFMUstate, c, s, b, n); }
DECL(fmi2Status, fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s)
{ FWD(fmi2DeSerializeFMUstate, c, b, n, s); }
DECL(fmi2Status, fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu,
     const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ FWD(fmi2GetDirectionalDerivative, c, u, nu, z, nz, dv, dz); }
DECL(fmi2Status, fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Integer order[], const fmi2Real v[])
{ FWD(fmi2SetRealInputDerivatives, c, vr, n, order, v); }
DECL(fmi2Status, fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Integer order[], fmi2Real v[])
{ FWD(fmi2GetRealOutputDerivatives, c, vr, n, order, v); }
DECL(fmi2Status, fmi2DoStep, fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{ FWD(fmi2DoStep, c, t, h, noPrior); }
DECL(fmi2Status, fmi2CancelStep, fmi2Component c) { FWD(fmi2CancelStep, c); }
DECL(fmi2Status, fmi2GetStatus, fmi2Component c, const fmi2StatusKind k, fmi2Status* v)
{ FWD(fmi2GetStatus, c, k, v); }
DECL(fmi2Status, fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind k, fmi2Real* v)
{ FWD(fmi2GetRealStatus, c, k, v); }
DECL(fmi2Status, fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind k, fmi2Integer* v)
{ FWD(fmi2GetIntegerStatus, c, k, v); }
DECL(fmi2Status, fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v)
{ FWD(fmi2GetBooleanStatus, c, k, v); }
DECL(fmi2Status, fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind k, fmi2String* v)
{ FWD(fmi2GetStringStatus, c, k, v); }
