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
 * Misuse that would crash the host through pythonfmu is refused with fmi2Error (issue 18, as the
 * native FMUs): instances and FMU states carry a magic number, cleared before they are freed,
 * so a double fmi2FreeInstance is ignored and a freed (or foreign) state is refused instead of
 * being used; a serialized state is checked (magic, version, length, FNV-1a checksum: the
 * check written first by fmu_src/_vfs_slave.py) before pythonfmu sees it.
 *
 * Build: gcc -shared -fPIC -O2 -o <modelIdentifier>.so fmi2_status_shim.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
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

#define INSTANCE_MAGIC 0x56465353484d4931ULL /* "VFSSHMI1" */
#define STATE_MAGIC 0x56465353484d5331ULL    /* "VFSSHMS1" */

typedef struct {
    unsigned long long magic;
    char name[256];               /* instance name, for the shim's own messages */
    fmi2Component real;
    fmi2CallbackFunctions host;   /* the host's callbacks */
    fmi2CallbackFunctions mine;   /* given to pythonfmu: our logger, env = this wrapper */
    int errors;                   /* error messages logged during the current call */
    int host_logging;             /* the host's loggingOn / fmi2SetDebugLogging wish */
} Wrapper;

static void* g_lib = NULL;

/* an FMU state handed to the host: pythonfmu's state behind a magic number */
typedef struct {
    unsigned long long magic;
    fmi2FMUstate real;
} ShimState;

static void shim_error(Wrapper* w, const char* fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (w && w->host.logger)
        w->host.logger(w->host.componentEnvironment, w->name, fmi2Error, "logStatusError", "%s", buf);
}

static Wrapper* live(fmi2Component c)
{
    Wrapper* w = (Wrapper*)c;
    return (w && w->magic == INSTANCE_MAGIC) ? w : NULL;
}

static ShimState* live_state(Wrapper* w, fmi2FMUstate s, const char* fn)
{
    ShimState* st = (ShimState*)s;
    if (!st) { shim_error(w, "%s: NULL FMU state", fn); return NULL; }
    if (st->magic != STATE_MAGIC) {
        shim_error(w, "%s: not a live FMU state of this FMU (freed, or never made by it)", fn);
        return NULL;
    }
    return st;
}

/* The address of the host's state variable (fmi2FMUstate*, taken by getFMUstate,
 * deSerializeFMUstate and freeFMUstate), checked before it is dereferenced: NULL, or one of our
 * states itself where its address belongs (fmusim 0.0.39's freeFMUstate does that: *s would
 * then be the magic number, an invalid address), is refused. Reading the 8 bytes at s is what
 * *s reads anyway; no valid pointer equals STATE_MAGIC (not a canonical address). */
static int bad_state_ptr(Wrapper* w, fmi2FMUstate* s, const char* fn)
{
    if (!s) { shim_error(w, "%s: NULL state pointer", fn); return 1; }
    if (((uintptr_t)s % sizeof(void*)) != 0) {
        shim_error(w, "%s: state pointer not aligned for a pointer: nothing done", fn);
        return 1;
    }
    if (*(const unsigned long long*)s == STATE_MAGIC) {
        shim_error(w, "%s: got an FMU state where the address of the host's state variable "
                   "belongs: nothing done", fn);
        return 1;
    }
    return 0;
}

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
        if (!live(c) || !f_) return fmi2Error;                               \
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
    w->magic = INSTANCE_MAGIC;
    snprintf(w->name, sizeof w->name, "%s", name ? name : "");
    if (fns) w->host = *fns;
    w->mine = w->host;
    w->mine.logger = shim_logger;
    w->mine.componentEnvironment = w;
    w->host_logging = loggingOn;
    w->real = f(name, type, guid, resources, &w->mine, visible, 1);
    if (!w->real) { w->magic = 0; free(w); return NULL; }
    return w;
}

EXPORT void fmi2FreeInstance(fmi2Component c);
EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Wrapper* w = live(c);
    if (!w) return; /* NULL, or freed already: a double free is ignored */
    w->magic = 0;
    __typeof__(&fmi2FreeInstance) f = REAL(fmi2FreeInstance);
    if (f) f(w->real);
    free(w);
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
/* ---- FMU states: pythonfmu's state object behind a ShimState with a magic number ---- */
#define REALFN(fname, var) static __typeof__(&fname) var = NULL; if (!var) var = REAL(fname)

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s);

static void free_real_state(Wrapper* w, fmi2FMUstate real)
{
    REALFN(fmi2FreeFMUstate, f);
    if (f && real) f(w->real, &real);
}

DECL(fmi2Status, fmi2GetFMUstate, fmi2Component c, fmi2FMUstate* s)
{
    Wrapper* w = live(c);
    REALFN(fmi2GetFMUstate, f);
    if (!w || !f) return fmi2Error;
    if (bad_state_ptr(w, s, "getFMUstate")) return fmi2Error;
    ShimState* st = NULL;
    if (*s) {
        st = live_state(w, *s, "getFMUstate");
        if (!st) return fmi2Error;
    }
    fmi2FMUstate real = NULL;
    w->errors = 0;
    fmi2Status r = f(w->real, &real);
    if (w->errors && r < fmi2Error) r = fmi2Error;
    if (r >= fmi2Error || !real) return r >= fmi2Error ? r : fmi2Error;
    if (st) {
        free_real_state(w, st->real); /* the state is overwritten with the current one */
    } else {
        st = (ShimState*)calloc(1, sizeof(ShimState));
        if (!st) { free_real_state(w, real); shim_error(w, "getFMUstate: out of memory"); return fmi2Error; }
        st->magic = STATE_MAGIC;
    }
    st->real = real;
    *s = st;
    return r;
}

DECL(fmi2Status, fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
{
    Wrapper* w = live(c);
    if (!w) return fmi2Error;
    ShimState* st = live_state(w, s, "setFMUstate");
    if (!st) return fmi2Error;
    FWD(fmi2SetFMUstate, c, st->real);
}

DECL(fmi2Status, fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate* s)
{
    Wrapper* w = live(c);
    if (!w) return fmi2Error;
    if (!s) return fmi2OK; /* nothing to free */
    if (bad_state_ptr(w, s, "freeFMUstate")) return fmi2Error;
    if (!*s) return fmi2OK;
    ShimState* st = live_state(w, *s, "freeFMUstate");
    if (!st) return fmi2Error;
    st->magic = 0;
    free_real_state(w, st->real);
    free(st);
    *s = NULL;
    return fmi2OK;
}

DECL(fmi2Status, fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t* n)
{
    Wrapper* w = live(c);
    if (!w) return fmi2Error;
    ShimState* st = live_state(w, s, "serializedFMUstateSize");
    if (!st) return fmi2Error;
    if (!n) { shim_error(w, "serializedFMUstateSize: NULL size pointer"); return fmi2Error; }
    FWD(fmi2SerializedFMUstateSize, c, st->real, n);
}

DECL(fmi2Status, fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    Wrapper* w = live(c);
    if (!w) return fmi2Error;
    ShimState* st = live_state(w, s, "serializeFMUstate");
    if (!st) return fmi2Error;
    if (!b && n) { shim_error(w, "serializeFMUstate: NULL buffer"); return fmi2Error; }
    FWD(fmi2SerializeFMUstate, c, st->real, b, n);
}

/* the check that _vfs_slave.py writes first in a serialized state (fixed width):
 * {"vfs_fmu_state": {"magic": "VFSPYST", "version": 1, "layout": "%08x", "length": "%016x",
 *  "fnv1a64": "%016x"} followed by the state; length and FNV-1a 64 of the bytes after it */
static const char CHECK_HEAD[] = "{\"vfs_fmu_state\": {\"magic\": \"VFSPYST\", \"version\": 1, \"layout\": \"";
#define CHECK_LEN (sizeof CHECK_HEAD - 1 + 8 + 14 + 16 + 15 + 16 + 2)

static int hex(const unsigned char* p, int n, unsigned long long* v)
{
    *v = 0;
    for (int i = 0; i < n; i++) {
        int c = p[i], d = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
        if (d < 0) return 0;
        *v = (*v << 4) | (unsigned)d;
    }
    return 1;
}

static const char* check_blob(const unsigned char* p, size_t n)
{
    size_t h = sizeof CHECK_HEAD - 1;
    unsigned long long layout, length, sum;
    if (n < CHECK_LEN || memcmp(p, CHECK_HEAD, h) != 0)
        return "not a serialized state of this FMU (bad magic or version)";
    if (!hex(p + h, 8, &layout) || memcmp(p + h + 8, "\", \"length\": \"", 14) != 0
        || !hex(p + h + 22, 16, &length) || memcmp(p + h + 38, "\", \"fnv1a64\": \"", 15) != 0
        || !hex(p + h + 53, 16, &sum) || memcmp(p + h + 69, "\"}", 2) != 0)
        return "not a serialized state of this FMU (bad check header)";
    if (length != n - CHECK_LEN) return "serialized state has the wrong length (truncated?)";
    unsigned long long f = 0xcbf29ce484222325ULL;
    for (size_t i = CHECK_LEN; i < n; i++) f = (f ^ p[i]) * 0x100000001b3ULL;
    if (f != sum) return "serialized state is corrupt (checksum)";
    (void)layout; /* the slave compares the layout with its own (Error at setFMUstate) */
    return NULL;
}

DECL(fmi2Status, fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s)
{
    Wrapper* w = live(c);
    REALFN(fmi2DeSerializeFMUstate, f);
    if (!w || !f) return fmi2Error;
    if (bad_state_ptr(w, s, "deSerializeFMUstate")) return fmi2Error;
    if (!b && n) { shim_error(w, "deSerializeFMUstate: NULL serialized state"); return fmi2Error; }
    const char* why = check_blob((const unsigned char*)b, n);
    if (why) { shim_error(w, "deSerializeFMUstate: %s", why); return fmi2Error; }
    fmi2FMUstate real = NULL;
    w->errors = 0;
    fmi2Status r = f(w->real, b, n, &real);
    if (w->errors && r < fmi2Error) r = fmi2Error;
    if (r >= fmi2Error || !real) return r >= fmi2Error ? r : fmi2Error;
    ShimState* st = (ShimState*)calloc(1, sizeof(ShimState));
    if (!st) { free_real_state(w, real); shim_error(w, "deSerializeFMUstate: out of memory"); return fmi2Error; }
    st->magic = STATE_MAGIC;
    st->real = real;
    *s = st;
    return r;
}
DECL(fmi2Status, fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu,
     const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ FWD(fmi2GetDirectionalDerivative, c, u, nu, z, nz, dv, dz); }
/* fmi2SetRealInputDerivatives: pythonfmu 0.7 has none (it answers "not supported"). The shim
 * passes first derivatives to the slave as one fmi2SetReal of the value references
 * VFS_DERIVATIVE_VR + vr (fmu_src/_vfs_slave.py DERIVATIVE_VR), which the slave takes apart and
 * checks (an input it extrapolates, a finite value); every other order is refused here. */
#define VFS_DERIVATIVE_VR 0x40000000u
DECL(fmi2Status, fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
     const fmi2Integer order[], const fmi2Real v[])
{
    Wrapper* w = live(c);
    if (!w) return fmi2Error;
    if (n == 0) return fmi2OK;
    if (!vr || !order || !v) {
        shim_error(w, "fmi2SetRealInputDerivatives: NULL vr, order or value with nvr = %lu",
                   (unsigned long)n);
        return fmi2Error;
    }
    if (n > 4096) {
        shim_error(w, "fmi2SetRealInputDerivatives: nvr = %lu: more than 4096 value references",
                   (unsigned long)n);
        return fmi2Error;
    }
    fmi2ValueReference* code = (fmi2ValueReference*)malloc(n * sizeof *code);
    if (!code) { shim_error(w, "fmi2SetRealInputDerivatives: out of memory"); return fmi2Error; }
    for (size_t i = 0; i < n; i++) {
        if (order[i] != 1) {
            shim_error(w, "fmi2SetRealInputDerivatives: order %d of value reference %u: only "
                       "first derivatives (order 1) are accepted: the FMU extrapolates its inputs "
                       "linearly across a step", (int)order[i], vr[i]);
            free(code);
            return fmi2Error;
        }
        if (vr[i] >= VFS_DERIVATIVE_VR) {
            shim_error(w, "fmi2SetRealInputDerivatives: unknown value reference %u", vr[i]);
            free(code);
            return fmi2Error;
        }
        code[i] = VFS_DERIVATIVE_VR + vr[i];
    }
    REALFN(fmi2SetReal, f);
    if (!f) { free(code); return fmi2Error; }
    w->errors = 0;
    fmi2Status s = f(w->real, code, n, v);
    free(code);
    if (w->errors && s < fmi2Error) s = fmi2Error;
    return s;
}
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
