/* A hostile FMI host for the native VFSBearing FMU (tests/fmu/test_native_abi.py): random
 * sequences of FMI 2 (-DFUZZ_FMI=2, linked with fmi2.c) or FMI 3 (-DFUZZ_FMI=3, fmi3.c) calls
 * with a fixed seed, compiled with the FMU's sources under ASan and UBSan.
 *
 *   abi_fuzz CALLS SEED RESOURCES_DIR BEARING_FILE...
 *
 * Calls: instantiate (good, wrong and missing tokens and resource locations), setup, enter/exit
 * initialization, doStep (good steps, NaN, inf, 1e308, negative), get/set of every type with
 * random value-reference arrays (NULL pointers, huge nvr, repeated and unknown references,
 * NaN/inf/huge values), get/set/free/serialize/deserialize of FMU states (double frees, stale and
 * forged handles, mutated and forged blobs), reset, terminate, free instance (twice), calls on
 * freed or forged instances. The cases that must be refused are checked to return Error; a
 * setFMUState that fails must leave the instance unchanged (its own state serialized before and
 * after is the same). Prints the counts and exits 1 on any violation. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if FUZZ_FMI == 2
#include "fmi2Functions.h"
#else
#include "fmi3Functions.h"
#endif
#include "vfs_fmu.h"
#include "vfs_fmu_vars.h"

#define NI 4
#define NS 24
#define NDEAD 64
#define CAP VFS_MAX_NVR
#define ERR 3

static uint64_t rng_;
static long calls_, status_[6], must_, violations_, logs_, steps_ok_, inst_ok_;
static const char *resources_;
static char uri_[4200], enc_[4200], missing_[4200];
static const char **files_;
static int nfiles_;

static uint64_t rnd(void) {
    rng_ ^= rng_ << 13;
    rng_ ^= rng_ >> 7;
    rng_ ^= rng_ << 17;
    return rng_;
}
static size_t below(size_t n) { return n ? (size_t)(rnd() % n) : 0; }
static int chance(int pct) { return (int)below(100) < pct; }

static double weird(void) {
    static const double v[] = {0.0, -0.0, 1.0, -1.0, 1e308, -1e308, 1e-310, 4.5, 1e6, 0.3, 1e9};
    switch (below(4)) {
    case 0: return NAN;
    case 1: return chance(50) ? INFINITY : -INFINITY;
    case 2: return v[below(sizeof v / sizeof v[0])];
    default: return ((double)below(2000001) - 1e6) * 1e-6;
    }
}

static void rec(const char *what, int st, int must_error) {
    calls_++;
    if (st < 0 || st > 4) {
        violations_++;
        fprintf(stderr, "VIOLATION %s: status %d is no FMI status\n", what, st);
        return;
    }
    status_[st]++;
    if (must_error) must_++;
    if ((must_error && st != ERR) || st == 4) {
        violations_++;
        fprintf(stderr, "VIOLATION %s: status %d, %s expected\n", what, st,
                must_error ? "Error" : "not Fatal");
    }
}

static void violation(const char *what) {
    violations_++;
    fprintf(stderr, "VIOLATION %s\n", what);
}

/* ---- the FMI version's calls ----------------------------------------------------------- */
#if FUZZ_FMI == 2
typedef fmi2Component H;
#define TOKEN_OK VFS_TOKEN
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st,
                   fmi2String cat, fmi2String msg, ...) {
    char buf[4096];
    va_list ap;
    (void)env, (void)name, (void)st, (void)cat;
    va_start(ap, msg);
    vsnprintf(buf, sizeof buf, msg, ap);
    va_end(ap);
    logs_++;
}
static fmi2CallbackFunctions cb_ = {logger, calloc, free, NULL, NULL};
static fmi2CallbackFunctions cb_nolog_ = {NULL, calloc, free, NULL, NULL};
static H inst_new(const char *loc, const char *token) {
    return fmi2Instantiate("fuzz", fmi2CoSimulation, token, loc,
                           chance(10) ? (chance(50) ? NULL : &cb_nolog_) : &cb_, 0, chance(50));
}
static void inst_free(H c) { fmi2FreeInstance(c); }
static int enter_init(H c, double t0) {
    rec("fmi2SetupExperiment", fmi2SetupExperiment(c, 0, 0.0, t0, 0, 0.0), 0);
    return fmi2EnterInitializationMode(c);
}
static int exit_init(H c) { return fmi2ExitInitializationMode(c); }
static int terminate(H c) { return fmi2Terminate(c); }
static int reset(H c) { return fmi2Reset(c); }
static int do_step(H c, double t, double h) { return fmi2DoStep(c, t, h, 0); }
static double now(H c) {
    double t = 0.0;
    return fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) == fmi2OK ? t : 0.0;
}
static int get_real(H c, const unsigned *vr, size_t n, double *v, size_t nv) {
    (void)nv;
    return fmi2GetReal(c, vr, n, v);
}
static int set_real(H c, const unsigned *vr, size_t n, const double *v, size_t nv) {
    (void)nv;
    return fmi2SetReal(c, vr, n, v);
}
static int get_int(H c, const unsigned *vr, size_t n, int *v, size_t nv) {
    (void)nv;
    return fmi2GetInteger(c, vr, n, v);
}
static int set_int(H c, const unsigned *vr, size_t n, const int *v, size_t nv) {
    (void)nv;
    return fmi2SetInteger(c, vr, n, v);
}
typedef fmi2Boolean B;
static int get_bool(H c, const unsigned *vr, size_t n, B *v, size_t nv) {
    (void)nv;
    return fmi2GetBoolean(c, vr, n, v);
}
static int set_bool(H c, const unsigned *vr, size_t n, const B *v, size_t nv) {
    (void)nv;
    return fmi2SetBoolean(c, vr, n, v);
}
static int get_str(H c, const unsigned *vr, size_t n, const char **v, size_t nv) {
    (void)nv;
    return fmi2GetString(c, vr, n, v);
}
static int set_str(H c, const unsigned *vr, size_t n, const char *const *v, size_t nv) {
    (void)nv;
    return fmi2SetString(c, vr, n, v);
}
static int get_state(H c, void **s) { return fmi2GetFMUstate(c, s); }
static int set_state(H c, void *s) { return fmi2SetFMUstate(c, s); }
static int free_state(H c, void **s) { return fmi2FreeFMUstate(c, s); }
static int state_size(H c, void *s, size_t *n) { return fmi2SerializedFMUstateSize(c, s, n); }
static int serialize(H c, void *s, unsigned char *b, size_t n) {
    return fmi2SerializeFMUstate(c, s, (fmi2Byte *)b, n);
}
static int deserialize(H c, const unsigned char *b, size_t n, void **s) {
    return fmi2DeSerializeFMUstate(c, (const fmi2Byte *)b, n, s);
}
static void odd_calls(H c, int dead) {
    fmi2Status st;
    fmi2Real r;
    rec("fmi2GetRealStatus(NULL)", fmi2GetRealStatus(c, fmi2LastSuccessfulTime, NULL), 1);
    rec("fmi2GetStatus", fmi2GetStatus(c, fmi2DoStepStatus, &st), 1);
    rec("fmi2GetRealStatus", fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &r), dead);
    rec("fmi2SerializedFMUstateSize(NULL size)", fmi2SerializedFMUstateSize(c, NULL, NULL), 1);
    rec("fmi2SetDebugLogging", fmi2SetDebugLogging(c, chance(50), 0, NULL), dead);
    rec("fmi2CancelStep", fmi2CancelStep(c), 1);
}
#else
typedef fmi3Instance H;
#define TOKEN_OK VFS_TOKEN
static void logger(fmi3InstanceEnvironment env, fmi3Status st, fmi3String cat, fmi3String msg) {
    (void)env, (void)st, (void)cat;
    if (msg != NULL) logs_ += strlen(msg) > 0;
}
static H inst_new(const char *loc, const char *token) {
    return fmi3InstantiateCoSimulation("fuzz", token, loc, 0, chance(50), 0, 0, NULL, 0, NULL,
                                       chance(10) ? NULL : logger, NULL);
}
static void inst_free(H c) { fmi3FreeInstance(c); }
static int enter_init(H c, double t0) { return fmi3EnterInitializationMode(c, 0, 0.0, t0, 0, 0.0); }
static int exit_init(H c) { return fmi3ExitInitializationMode(c); }
static int terminate(H c) { return fmi3Terminate(c); }
static int reset(H c) { return fmi3Reset(c); }
static int do_step(H c, double t, double h) {
    fmi3Boolean a, b, e;
    fmi3Float64 last;
    if (chance(20)) return fmi3DoStep(c, t, h, 0, NULL, NULL, NULL, NULL);
    return fmi3DoStep(c, t, h, 0, &a, &b, &e, &last);
}
static double now(H c) {
    fmi3ValueReference vr = VFS_NV;
    double t = 0.0;
    return fmi3GetFloat64(c, &vr, 1, &t, 1) == fmi3OK ? t : 0.0;
}
static int get_real(H c, const unsigned *vr, size_t n, double *v, size_t nv) {
    return fmi3GetFloat64(c, vr, n, v, nv);
}
static int set_real(H c, const unsigned *vr, size_t n, const double *v, size_t nv) {
    return fmi3SetFloat64(c, vr, n, v, nv);
}
static int get_int(H c, const unsigned *vr, size_t n, int *v, size_t nv) {
    return fmi3GetInt32(c, vr, n, (fmi3Int32 *)v, nv);
}
static int set_int(H c, const unsigned *vr, size_t n, const int *v, size_t nv) {
    return fmi3SetInt32(c, vr, n, (const fmi3Int32 *)v, nv);
}
typedef fmi3Boolean B;
static int get_bool(H c, const unsigned *vr, size_t n, B *v, size_t nv) {
    return fmi3GetBoolean(c, vr, n, v, nv);
}
static int set_bool(H c, const unsigned *vr, size_t n, const B *v, size_t nv) {
    return fmi3SetBoolean(c, vr, n, v, nv);
}
static int get_str(H c, const unsigned *vr, size_t n, const char **v, size_t nv) {
    return fmi3GetString(c, vr, n, v, nv);
}
static int set_str(H c, const unsigned *vr, size_t n, const char *const *v, size_t nv) {
    return fmi3SetString(c, vr, n, v, nv);
}
static int get_state(H c, void **s) { return fmi3GetFMUState(c, s); }
static int set_state(H c, void *s) { return fmi3SetFMUState(c, s); }
static int free_state(H c, void **s) { return fmi3FreeFMUState(c, s); }
static int state_size(H c, void *s, size_t *n) { return fmi3SerializedFMUStateSize(c, s, n); }
static int serialize(H c, void *s, unsigned char *b, size_t n) {
    return fmi3SerializeFMUState(c, s, b, n);
}
static int deserialize(H c, const unsigned char *b, size_t n, void **s) {
    return fmi3DeserializeFMUState(c, b, n, s);
}
static void odd_calls(H c, int dead) {
    size_t n = 0;
    fmi3ValueReference vr = (fmi3ValueReference)below(VFS_NV + 1);
    fmi3Int8 i8[4];
    rec("fmi3GetNumberOfVariableDependencies(NULL)",
        fmi3GetNumberOfVariableDependencies(c, vr, NULL), 1);
    rec("fmi3GetNumberOfVariableDependencies",
        fmi3GetNumberOfVariableDependencies(c, vr, &n), dead);
    rec("fmi3GetVariableDependencies(NULL, 0)",
        fmi3GetVariableDependencies(c, vr, NULL, NULL, NULL, NULL, 0), dead);
    rec("fmi3GetVariableDependencies(NULL, 3)",
        fmi3GetVariableDependencies(c, vr, NULL, NULL, NULL, NULL, 3), 1);
    rec("fmi3GetInt8(NULL vr)", fmi3GetInt8(c, NULL, 3, i8, 3), 1);
    rec("fmi3GetInt8(huge)", fmi3GetInt8(c, &vr, (size_t)-1, i8, 4), 1);
    rec("fmi3GetNumberOfEventIndicators(NULL)", fmi3GetNumberOfEventIndicators(c, NULL), 1);
    rec("fmi3SerializedFMUStateSize(NULL size)", fmi3SerializedFMUStateSize(c, NULL, NULL), 1);
    rec("fmi3SetDebugLogging", fmi3SetDebugLogging(c, chance(50), 0, NULL), dead);
}
#endif

/* ---- the pools --------------------------------------------------------------------------- */
static H inst_[NI];
static void *dead_[NDEAD]; /* freed instance and state handles, never valid again */
static int ndead_;
typedef struct {
    void *h;
    int owner; /* instance slot */
} state_slot;
static state_slot st_[NS];
static unsigned char blob_[1 << 16];
static size_t blob_n_;

static void bury(void *h) {
    if (h != NULL) dead_[ndead_++ % NDEAD] = h;
}
static void *dead_handle(void) {
    static char forged[64];
    if (ndead_ > 0 && chance(80)) return dead_[below(ndead_ < NDEAD ? ndead_ : NDEAD)];
    return chance(50) ? (void *)forged : (void *)(uintptr_t)(rnd() | 1u);
}

static void free_inst_slot(int i) {
    int k;
    inst_free(inst_[i]);
    bury(inst_[i]);
    inst_[i] = NULL;
    for (k = 0; k < NS; k++)
        if (st_[k].h != NULL && st_[k].owner == i) { /* freed with their instance */
            bury(st_[k].h);
            st_[k].h = NULL;
        }
}

static void op_instantiate(void) {
    int i = (int)below(NI), bad;
    const char *loc, *tok = TOKEN_OK;
    if (inst_[i] != NULL) free_inst_slot(i);
    switch (below(8)) {
    case 0: loc = NULL; break;
    case 1: loc = missing_; break;
    case 2: loc = enc_; break; /* percent-encoded: decoded by the FMU */
    default: loc = FUZZ_FMI == 2 ? uri_ : resources_;
    }
    if (chance(10)) tok = chance(50) ? "{not-this-build}" : NULL;
    /* a wrong token is refused; a missing resources folder unless the token is this build's */
    bad = (tok != NULL && strcmp(tok, TOKEN_OK) != 0) || (loc == missing_ && tok == NULL);
    inst_[i] = inst_new(loc, tok);
    calls_++;
    if (inst_[i] != NULL) inst_ok_++;
    if (bad && inst_[i] != NULL) violation("instantiate with a wrong token or missing resources");
    if (!bad && inst_[i] == NULL) violation("instantiate failed");
}

/* a value-reference array: *must is set when the call has to be refused for its arrays */
static unsigned *vrs_;
static size_t pick_vrs(int type, unsigned **vr, int *must) {
    size_t n, i;
    *vr = vrs_;
    switch (below(12)) {
    case 0: n = 0; break;
    case 1: n = CAP; break;
    case 2: *must = 1; return chance(50) ? (size_t)-1 : CAP + 1 + below(1000);
    case 3: *vr = NULL; *must = 1; return 1 + below(8);
    default: n = 1 + below(12);
    }
    for (i = 0; i < n; i++) {
        unsigned v;
        if (chance(90)) {
            do v = (unsigned)below(VFS_NV);
            while (VFS_VARS[v].type != type && chance(95));
        } else {
            v = chance(50) ? (unsigned)below(VFS_NV + 3) : 0xFFFFFFFFu;
        }
        vrs_[i] = v;
    }
    return n;
}

static void op_real(H c, int set) {
    unsigned *vr;
    int must = 0, st;
    size_t n = pick_vrs(VFS_T_REAL, &vr, &must), i, nv;
    double *v;
    if (set && n >= 5 && n <= CAP && chance(60)) n = 5;
    v = (double *)malloc(sizeof(double) * (n && n <= CAP ? n : 1));
    if (n && n <= CAP) {
        for (i = 0; i < n; i++) v[i] = weird();
        if (set && n == 5 && chance(90)) { /* sane inputs: the happy path */
            static const unsigned in[5] = {VFS_VR_ux, VFS_VR_uy, VFS_VR_vx, VFS_VR_vy, VFS_VR_W};
            vr = vrs_;
            memcpy(vrs_, in, sizeof in);
            for (i = 0; i < 4; i++) v[i] = ((double)below(2001) - 1000.0) * 1e-4;
            v[4] = 1e6;
            must = 0;
        }
    }
    nv = n;
    if (FUZZ_FMI == 3 && n > 0 && n < (size_t)-1 && chance(5)) {
        nv = n - 1;
        must = 1;
    }
    if (chance(4) && n) {
        must = 1;
        st = set ? set_real(c, vr, n, NULL, nv) : get_real(c, vr, n, NULL, nv);
    } else {
        st = set ? set_real(c, vr, n, v, nv) : get_real(c, vr, n, v, nv);
    }
    rec(set ? "setReal" : "getReal", st, must);
    free(v);
}

static void op_int(H c, int set) {
    unsigned *vr;
    int must = 0, st;
    size_t n = pick_vrs(VFS_T_INTEGER, &vr, &must), i;
    int *v = (int *)malloc(sizeof(int) * (n && n <= CAP ? n : 1));
    if (n && n <= CAP)
        for (i = 0; i < n; i++) v[i] = chance(50) ? (int)below(7) - 1 : (int)(rnd() & 0x7fffffff);
    if (chance(4) && n) {
        must = 1;
        st = set ? set_int(c, vr, n, NULL, n) : get_int(c, vr, n, NULL, n);
    } else {
        st = set ? set_int(c, vr, n, v, n) : get_int(c, vr, n, v, n);
    }
    rec(set ? "setInteger" : "getInteger", st, must);
    free(v);
}

static void op_bool(H c, int set) {
    unsigned *vr;
    int must = 0, st;
    size_t n = pick_vrs(VFS_T_BOOLEAN, &vr, &must), i;
    B *v = (B *)malloc(sizeof(B) * (n && n <= CAP ? n : 1));
    if (n && n <= CAP)
        for (i = 0; i < n; i++) v[i] = (B)chance(50);
    if (set && n > 0) must = 1; /* the only Boolean is an output */
    if (chance(4) && n) {
        must = 1;
        st = set ? set_bool(c, vr, n, NULL, n) : get_bool(c, vr, n, NULL, n);
    } else {
        st = set ? set_bool(c, vr, n, v, n) : get_bool(c, vr, n, v, n);
    }
    rec(set ? "setBoolean" : "getBoolean", st, must);
    free(v);
}

static void op_string(H c, int set) {
    static char longs[5000];
    unsigned *vr;
    int must = 0, st;
    size_t n = pick_vrs(VFS_T_STRING, &vr, &must), i;
    const char **v = (const char **)malloc(sizeof(char *) * (n && n <= CAP ? n : 1));
    if (longs[0] == 0) memset(longs, 'x', sizeof longs - 1);
    if (n && n <= CAP)
        for (i = 0; i < n; i++) {
            size_t k = below((size_t)nfiles_ + 3);
            v[i] = k < (size_t)nfiles_ ? files_[k] : k == (size_t)nfiles_ ? "" :
                   k == (size_t)nfiles_ + 1 ? longs : NULL;
        }
    if (chance(4) && n) {
        must = 1;
        st = set ? set_str(c, vr, n, NULL, n) : get_str(c, vr, n, NULL, n);
    } else {
        st = set ? set_str(c, vr, n, v, n) : get_str(c, vr, n, v, n);
        if (!set && st == 0)
            for (i = 0; i < n; i++) /* the FMU's strings must be readable */
                if (v[i] == NULL || strlen(v[i]) > 100000) violation("getString: bad string");
    }
    rec(set ? "setString" : "getString", st, must);
    free(v);
}

static void op_step(H c) {
    double t = now(c), h = 1e-3;
    int must = 0, st;
    if (chance(30)) {
        if (chance(50)) t = weird();
        h = chance(50) ? weird() : h;
    }
    must = !(h > 0) || !isfinite(h) || !isfinite(t) || !isfinite(t + h);
    st = do_step(c, t, h);
    rec("doStep", st, must);
    if (st == 0) {
        steps_ok_++;
        if (!isfinite(now(c))) violation("doStep left a non-finite time");
    }
}

/* the ordinary sequence: initialize with sane inputs, step a few times */
static void op_happy(H c) {
    static const unsigned in[5] = {VFS_VR_ux, VFS_VR_uy, VFS_VR_vx, VFS_VR_vy, VFS_VR_W};
    double v[5] = {0.0, 0.0, 0.0, 0.0, 1e6};
    int j, st;
    if (chance(50)) {
        rec("enterInitializationMode", enter_init(c, 0.0), 0);
        rec("setReal", set_real(c, in, 5, v, 5), 0);
        rec("exitInitializationMode", exit_init(c), 0);
    }
    for (j = 0; j < 8; j++) {
        v[0] = 0.05 * sin(0.3 * j);
        v[1] = 0.02 * j;
        v[2] = 0.1;
        rec("setReal", set_real(c, in, 5, v, 5), 0);
        st = do_step(c, now(c), 1e-3);
        rec("doStep", st, 0);
        steps_ok_ += st == 0;
    }
}

/* the instance's own state as bytes (for the all-or-nothing check) */
static size_t snapshot(H c, unsigned char *out, size_t cap) {
    void *s = NULL;
    size_t n = 0;
    if (get_state(c, &s) != 0) return 0;
    if (state_size(c, s, &n) != 0 || n > cap || serialize(c, s, out, n) != 0) n = 0;
    free_state(c, &s);
    return n;
}

static uint32_t fnv1a(const unsigned char *p, size_t n) {
    uint32_t h = 2166136261u;
    size_t i;
    for (i = 0; i < n; i++) h = (h ^ p[i]) * 16777619u;
    return h;
}

static void op_state(H c, int i) {
    int k = (int)below(NS), st;
    switch (below(7)) {
    case 0: /* get: new or overwriting an own state */
        if (st_[k].h != NULL && st_[k].owner != i) break;
        st = get_state(c, &st_[k].h);
        rec("getFMUState", st, 0);
        if (st == 0) st_[k].owner = i;
        break;
    case 1: /* set a live (perhaps another instance's) state; an error changes nothing */
        if (st_[k].h != NULL) {
            static unsigned char before[1 << 16], after[1 << 16];
            size_t nb = snapshot(c, before, sizeof before), na;
            st = set_state(c, st_[k].h);
            rec("setFMUState", st, 0);
            if (st != 0 && nb) {
                na = snapshot(c, after, sizeof after);
                if (na != nb || memcmp(before, after, nb) != 0)
                    violation("setFMUState failed but changed the instance");
            }
        }
        break;
    case 2: { /* free a live state, or a dead/forged handle (refused) */
        void *h = st_[k].h != NULL && chance(70) ? st_[k].h : dead_handle();
        int live = h == st_[k].h;
        void *copy = h;
        st = free_state(c, &copy);
        rec("freeFMUState", st, !live);
        if (live && st == 0) {
            bury(h);
            st_[k].h = NULL;
        }
        break;
    }
    case 3: { /* a dead or forged handle where a state goes */
        void *h = dead_handle();
        size_t n;
        rec("setFMUState(dead)", set_state(c, h), 1);
        rec("serializedFMUStateSize(dead)", state_size(c, h, &n), 1);
        rec("serializeFMUState(dead)", serialize(c, h, blob_, sizeof blob_), 1);
        break;
    }
    case 4: /* serialize a live state */
        if (st_[k].h != NULL) {
            size_t n = 0;
            st = state_size(c, st_[k].h, &n);
            rec("serializedFMUStateSize", st, 0);
            if (st == 0 && n <= sizeof blob_) {
                rec("serializeFMUState(short)", serialize(c, st_[k].h, blob_, n ? n - 1 : 0), 1);
                st = serialize(c, st_[k].h, chance(5) ? NULL : blob_, n);
                rec("serializeFMUState", st, 0);
                blob_n_ = st == 0 ? n : 0;
            }
        }
        break;
    default: { /* deserialize the last blob: as is, mutated, truncated, extended, forged */
        static unsigned char b[(1 << 16) + 64];
        size_t n = blob_n_;
        int must = 0, how = (int)below(6);
        void *s = NULL;
        if (n == 0) {
            n = below(400);
            for (size_t j = 0; j < n; j++) b[j] = (unsigned char)rnd();
            must = 1;
        } else {
            memcpy(b, blob_, n);
            if (how == 1) { /* one byte flipped: header or checksum or payload */
                b[below(n)] ^= (unsigned char)(1 + below(255));
                must = 1;
            } else if (how == 2) {
                n = below(n);
                must = 1;
            } else if (how == 3) {
                memset(b + n, 0, 64);
                n += 1 + below(64);
                must = 1;
            } else if (how >= 4 && n > 32) { /* forged: a payload byte, the checksum redone */
                uint32_t h;
                b[32 + below(n - 32)] ^= (unsigned char)(1 + below(255));
                h = fnv1a(b + 32, n - 32);
                memcpy(b + 28, &h, 4);
            }
        }
        st = deserialize(c, chance(3) ? NULL : b, n, &s);
        rec("deserializeFMUState", st, must);
        if (st == 0) {
            if (st_[k].h == NULL) {
                st_[k].h = s;
                st_[k].owner = i;
            } else {
                rec("freeFMUState", free_state(c, &s), 0);
            }
        }
        break;
    }
    }
}

static void op_dead_instance(void) {
    H c = (H)dead_handle();
    double v[4];
    unsigned vr[4] = {0, 1, 2, 3};
    void *s = NULL;
    rec("doStep(dead)", do_step(c, 0.0, 1e-3), 1);
    rec("getReal(dead)", get_real(c, vr, 4, v, 4), 1);
    rec("getFMUState(dead)", get_state(c, &s), 1);
    rec("terminate(dead)", terminate(c), 1);
    rec("reset(dead)", reset(c), 1);
    if (chance(30)) odd_calls(c, 1);
    inst_free(c); /* a second free: ignored, nothing touched */
    calls_++;
}

int main(int argc, char **argv) {
    long n, k;
    int i;
    if (argc < 5) {
        fprintf(stderr, "usage: abi_fuzz CALLS SEED RESOURCES_DIR BEARING_FILE...\n");
        return 2;
    }
    n = atol(argv[1]);
    rng_ = (uint64_t)strtoull(argv[2], NULL, 10) * 2654435761u + 88172645463325252ull;
    resources_ = argv[3];
    files_ = (const char **)(argv + 4);
    nfiles_ = argc - 4;
    snprintf(uri_, sizeof uri_, "file://%s", resources_);
    snprintf(missing_, sizeof missing_, "%s/no-such-folder", resources_);
    { /* the resources path with its last character percent-encoded */
        size_t L = strlen(resources_);
        snprintf(enc_, sizeof enc_, "%s%.*s%%%02X", FUZZ_FMI == 2 ? "file://" : "", (int)L - 1,
                 resources_, (unsigned char)resources_[L - 1]);
    }
    vrs_ = (unsigned *)malloc(sizeof(unsigned) * CAP);
    while (calls_ < n) {
        i = (int)below(NI);
        if (inst_[i] == NULL || chance(1)) {
            op_instantiate();
            continue;
        }
        k = (long)below(21);
        switch (k) {
        case 0:
            rec("enterInitializationMode", enter_init(inst_[i], chance(90) ? 0.0 : weird()), 0);
            break;
        case 1: case 2: rec("exitInitializationMode", exit_init(inst_[i]), 0); break;
        case 3: case 4: case 5: op_step(inst_[i]); break;
        case 6: op_real(inst_[i], 0); break;
        case 7: case 8: op_real(inst_[i], 1); break;
        case 9: op_int(inst_[i], (int)below(2)); break;
        case 10: op_bool(inst_[i], (int)below(2)); break;
        case 11: op_string(inst_[i], (int)below(2)); break;
        case 12: case 13: case 14: op_state(inst_[i], i); break;
        case 15: rec("reset", reset(inst_[i]), 0); break;
        case 16: rec("terminate", terminate(inst_[i]), 0); break;
        case 17: op_dead_instance(); break;
        case 18: odd_calls(inst_[i], 0); break;
        case 19: op_happy(inst_[i]); break;
        default:
            if (chance(20)) {
                H c = inst_[i];
                free_inst_slot(i);
                calls_++;
                inst_free(c); /* freed twice */
                calls_++;
            } else {
                rec("doStep", do_step(inst_[i], now(inst_[i]), 1e-3), 0);
            }
        }
    }
    for (i = 0; i < NI; i++)
        if (inst_[i] != NULL) free_inst_slot(i);
    free(vrs_);
    printf("fmi%d calls=%ld ok=%ld warning=%ld discard=%ld error=%ld fatal=%ld must_error=%ld "
           "instances=%ld steps_ok=%ld logs=%ld violations=%ld\n", FUZZ_FMI, calls_, status_[0],
           status_[1], status_[2], status_[3], status_[4], must_, inst_ok_, steps_ok_, logs_,
           violations_);
    return violations_ ? 1 : 0;
}
