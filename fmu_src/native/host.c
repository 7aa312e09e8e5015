/* The project's own FMI 2.0 co-simulation host for the native VFSBearing FMU (C99, POSIX or
 * Windows). It needs no Python and no environment: tests run it under `env -i` and, built for
 * win64, under wine. Value references come from the generated vfs_fmu_vars.h.
 *
 *   host DIR orbit N H          N steps of h = H s along a bi-directional orbit (W = 1 MN);
 *                               prints "Fx Fy" per step (%.17g)
 *   host DIR bench N            steps/s of the same loop (set 5 inputs, doStep, get 9 reals +
 *                               1 boolean), default 2-ring Mokha bearing
 *   host DIR threads NI NT N    NI instances stepped by NT threads at once, each along its own
 *                               orbit; compared with the same instances stepped one by one
 *   host DIR mem NI             resident memory per initialized instance (Linux)
 *   host DIR errors             bad parameter, NaN input and misuse cases: "case status" lines
 *   host DIR resume N M H       instance A steps N times along the orbit, its state is
 *                               serialized and restored into a freshly instantiated B (no
 *                               setup, no initialization); then A and B step M more times:
 *                               "row k FxA FyA FxB FyB" per step, then "resume ... differing D"
 *                               (D: steps whose 9 outputs are not bitwise equal)
 *   host DIR history FILE HMAX  a displacement history: FILE has lines "t ux uy vx vy W"; W of
 *                               the first row is the nominal load, max_internal_step = HMAX;
 *                               before doStep(t[k-1], t[k] - t[k-1]) the inputs of row k are
 *                               set; prints "Fx Fy temperature" per step (%.17g)
 *
 * DIR is the unzipped FMU. Build: cc -O2 -I GEN -I FMI host.c -o host -ldl -lm -lpthread
 * (GEN holds vfs_fmu_vars.h, FMI the FMI 2.0 headers: fmpy/c-code); for win64:
 * x86_64-w64-mingw32-gcc -O2 -I GEN -I FMI host.c -o host.exe */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h" /* the standard's types (fmpy's copy of the FMI 2.0 headers) */
#include "vfs_fmu_vars.h"

#ifdef _WIN32
#include <windows.h>
#define PLATFORM "win64"
#define EXT ".dll"
typedef HMODULE lib_t;
static lib_t lib_open(const char *p) { return LoadLibraryA(p); }
static void *lib_sym(lib_t l, const char *n) { return (void *)GetProcAddress(l, n); }
static double now(void) {
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (double)c.QuadPart / (double)f.QuadPart;
}
#else
#include <dlfcn.h>
#include <pthread.h>
#include <time.h>
#define PLATFORM "linux64"
#define EXT ".so"
typedef void *lib_t;
static lib_t lib_open(const char *p) { return dlopen(p, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(lib_t l, const char *n) { return dlsym(l, n); }
static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
#endif

#define PI 3.141592653589793
typedef fmi2Component comp;
typedef fmi2ValueReference vr_t;
typedef fmi2CallbackFunctions callbacks;

static comp (*Inst)(const char *, int, const char *, const char *, const callbacks *, int, int);
static int (*Setup)(comp, int, double, double, int, double);
static int (*EnterInit)(comp);
static int (*ExitInit)(comp);
static int (*Terminate)(comp);
static void (*FreeInst)(comp);
static int (*SetReal)(comp, const vr_t *, size_t, const double *);
static int (*GetReal)(comp, const vr_t *, size_t, double *);
static int (*SetInteger)(comp, const vr_t *, size_t, const int *);
static int (*GetBoolean)(comp, const vr_t *, size_t, int *);
static int (*SetString)(comp, const vr_t *, size_t, const char *const *);
static int (*DoStep)(comp, double, double, int);
static int (*GetState)(comp, void **);
static int (*SetState)(comp, void *);
static int (*FreeState)(comp, void **);
static int (*Deserialize)(comp, const char *, size_t, void **);
static int (*StateSize)(comp, void *, size_t *);
static int (*Serialize)(comp, void *, char *, size_t);

static char guid[256], uri[4200];
static int quiet = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String cat, fmi2String msg, ...) {
    va_list ap;
    (void)env, (void)cat;
    if (quiet) return;
    va_start(ap, msg);
    printf("log [%s] status %d: ", name ? name : "", (int)status);
    vprintf(msg, ap);
    printf("\n");
    va_end(ap);
    fflush(stdout);
}

static callbacks cb = {logger, calloc, free, NULL, NULL};

static const vr_t VR_IN[5] = {VFS_VR_ux, VFS_VR_uy, VFS_VR_vx, VFS_VR_vy, VFS_VR_W};
static const vr_t VR_OUT[9] = {VFS_VR_Fx, VFS_VR_Fy, VFS_VR_N, VFS_VR_mu, VFS_VR_r,
                            VFS_VR_uncovered, VFS_VR_k_xx, VFS_VR_k_xy, VFS_VR_k_yy};
static const vr_t SLIDING = VFS_VR_sliding;

#define LOAD(f, name)                                                                        \
    do {                                                                                     \
        *(void **)(&f) = lib_sym(lib, name);                                                 \
        if (!f) {                                                                            \
            printf("missing %s\n", name);                                                    \
            exit(2);                                                                         \
        }                                                                                    \
    } while (0)

static void load(const char *dir) {
    char path[4096], md[4096], *p;
    FILE *f;
    size_t n;
    lib_t lib;
    snprintf(path, sizeof path, "%s/binaries/%s/VFSBearing%s", dir, PLATFORM, EXT);
    lib = lib_open(path);
    if (!lib) {
        printf("cannot load %s\n", path);
        exit(2);
    }
    LOAD(Inst, "fmi2Instantiate");
    LOAD(Setup, "fmi2SetupExperiment");
    LOAD(EnterInit, "fmi2EnterInitializationMode");
    LOAD(ExitInit, "fmi2ExitInitializationMode");
    LOAD(Terminate, "fmi2Terminate");
    LOAD(FreeInst, "fmi2FreeInstance");
    LOAD(SetReal, "fmi2SetReal");
    LOAD(GetReal, "fmi2GetReal");
    LOAD(SetInteger, "fmi2SetInteger");
    LOAD(GetBoolean, "fmi2GetBoolean");
    LOAD(SetString, "fmi2SetString");
    LOAD(DoStep, "fmi2DoStep");
    LOAD(GetState, "fmi2GetFMUstate");
    LOAD(SetState, "fmi2SetFMUstate");
    LOAD(FreeState, "fmi2FreeFMUstate");
    LOAD(Deserialize, "fmi2DeSerializeFMUstate");
    LOAD(StateSize, "fmi2SerializedFMUstateSize");
    LOAD(Serialize, "fmi2SerializeFMUstate");
    /* the GUID from the modelDescription (a baked FMU has its own) */
    snprintf(md, sizeof md, "%s/modelDescription.xml", dir);
    f = fopen(md, "rb");
    if (f) {
        static char text[1 << 16];
        n = fread(text, 1, sizeof text - 1, f);
        text[n] = 0;
        fclose(f);
        if ((p = strstr(text, "guid=\"")) != NULL) {
            p += 6;
            for (n = 0; p[n] && p[n] != '"' && n + 1 < sizeof guid; n++) guid[n] = p[n];
            guid[n] = 0;
        }
    }
#ifdef _WIN32
    snprintf(uri, sizeof uri, "file:///%s/resources", dir);
    for (p = uri; *p; p++)
        if (*p == '\\') *p = '/';
#else
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
#endif
}

static comp make(const char *name) {
    comp c = Inst(name, 1, guid, uri, &cb, 0, 0);
    double w = 1.0e6;
    if (!c) {
        printf("instantiate failed\n");
        exit(1);
    }
    Setup(c, 0, 0.0, 0.0, 0, 0.0);
    EnterInit(c);
    SetReal(c, &VR_IN[4], 1, &w);
    if (ExitInit(c) != 0) {
        printf("exitInitializationMode failed\n");
        exit(1);
    }
    return c;
}

/* the orbit of docs/fmu.md's tests: spiral out over 2 s, then circle (amplitude a [m]) */
static void orbit(double t, double a, double *u) {
    double T = 2.0, env = t / T < 1.0 ? t / T : 1.0, w = 2 * PI / T;
    u[0] = a * env * sin(w * t);
    u[1] = a * env * (1 - cos(w * t)) / 2;
    u[2] = a * (env * w * cos(w * t) + (t < T ? sin(w * t) / T : 0.0));
    u[3] = a * (env * w * sin(w * t) / 2 + (t < T ? (1 - cos(w * t)) / (2 * T) : 0.0));
    u[4] = 1.0e6;
}

static int step(comp c, double t, double h, double a, double *out) {
    double u[5];
    int s, sl;
    orbit(t + h, a, u);
    if (SetReal(c, VR_IN, 5, u) > 1) return 3;
    if ((s = DoStep(c, t, h, 1)) > 1) return s;
    GetReal(c, VR_OUT, 9, out);
    GetBoolean(c, &SLIDING, 1, &sl);
    return 0;
}

/* ---- threads ----------------------------------------------------------------------------- */

typedef struct {
    comp *c;
    int ni, nt, k, n, err;
    double *res;
} job;

static void run_instances(job *j) {
    int i, s;
    double out[9];
    for (i = j->k; i < j->ni; i += j->nt) {
        int m;
        double acc = 0;
        for (m = 0; m < j->n; m++) {
            if ((s = step(j->c[i], m * 1e-3, 1e-3, 0.05 + 0.003 * i, out)) != 0) j->err = s;
            acc += out[0] * (m + 1) + out[1];
        }
        j->res[i] = acc;
    }
}

#ifdef _WIN32
static DWORD WINAPI thread_main(LPVOID p) {
    run_instances((job *)p);
    return 0;
}
#else
static void *thread_main(void *p) {
    run_instances((job *)p);
    return NULL;
}
#endif

static int threads(int ni, int nt, int n) {
    comp *a = (comp *)calloc((size_t)ni, sizeof(comp)), *b = (comp *)calloc((size_t)ni, sizeof(comp));
    double *ra = (double *)calloc((size_t)ni, sizeof(double));
    double *rb = (double *)calloc((size_t)ni, sizeof(double));
    job *jobs = (job *)calloc((size_t)nt, sizeof(job)), seq;
    int i, bad = 0;
    double t0, t1, t2;
    char name[32];
    for (i = 0; i < ni; i++) {
        snprintf(name, sizeof name, "a%d", i);
        a[i] = make(name);
        snprintf(name, sizeof name, "b%d", i);
        b[i] = make(name);
    }
    t0 = now();
    for (i = 0; i < nt; i++) {
        jobs[i].c = a, jobs[i].ni = ni, jobs[i].nt = nt, jobs[i].k = i, jobs[i].n = n;
        jobs[i].res = ra;
    }
#ifdef _WIN32
    {
        HANDLE *th = (HANDLE *)calloc((size_t)nt, sizeof(HANDLE));
        for (i = 0; i < nt; i++) th[i] = CreateThread(NULL, 0, thread_main, &jobs[i], 0, NULL);
        WaitForMultipleObjects((DWORD)nt, th, TRUE, INFINITE);
        free(th);
    }
#else
    {
        pthread_t *th = (pthread_t *)calloc((size_t)nt, sizeof(pthread_t));
        for (i = 0; i < nt; i++) pthread_create(&th[i], NULL, thread_main, &jobs[i]);
        for (i = 0; i < nt; i++) pthread_join(th[i], NULL);
        free(th);
    }
#endif
    t1 = now();
    seq.c = b, seq.ni = ni, seq.nt = 1, seq.k = 0, seq.n = n, seq.res = rb, seq.err = 0;
    run_instances(&seq);
    t2 = now();
    for (i = 0; i < ni; i++)
        if (ra[i] != rb[i]) bad++;
    for (i = 0; i < nt; i++)
        if (jobs[i].err) bad++;
    for (i = 1; i < ni; i++)
        if (ra[i] == ra[0]) bad++; /* each instance has its own orbit, so its own result */
    printf("threads instances %d threads %d steps %d differing %d parallel_steps_per_s %.0f "
           "sequential_steps_per_s %.0f\n", ni, nt, n, bad, (double)ni * n / (t1 - t0),
           (double)ni * n / (t2 - t1));
    for (i = 0; i < ni; i++) {
        FreeInst(a[i]);
        FreeInst(b[i]);
    }
    free(a), free(b), free(ra), free(rb), free(jobs);
    return bad ? 1 : 0;
}

/* ---- memory ------------------------------------------------------------------------------ */

static long rss_bytes(void) {
#ifdef _WIN32
    return -1;
#else
    long pages = 0, res = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &pages, &res) != 2) res = -1;
    fclose(f);
    return res * 4096L;
#endif
}

static int mem(int ni) {
    comp *c = (comp *)calloc((size_t)ni, sizeof(comp));
    long r0, r1;
    int i;
    double out[9];
    c[0] = make("warm");
    step(c[0], 0.0, 1e-3, 0.1, out);
    FreeInst(c[0]);
    r0 = rss_bytes();
    for (i = 0; i < ni; i++) {
        char name[32];
        snprintf(name, sizeof name, "m%d", i);
        c[i] = make(name);
        step(c[i], 0.0, 1e-3, 0.1, out);
    }
    r1 = rss_bytes();
    printf("mem instances %d rss_delta_bytes %ld bytes_per_instance %.0f\n", ni, r1 - r0,
           (double)(r1 - r0) / ni);
    for (i = 0; i < ni; i++) FreeInst(c[i]);
    free(c);
    return 0;
}

/* ---- misuse and errors ------------------------------------------------------------------- */

static int errors(void) {
    comp c;
    double nan_in[5] = {NAN, 0, 0, 0, 1e6}, out[9];
    int nine = 9, s;
    void *st = NULL, *st2 = NULL;
    char junk[64];
    c = Inst("bad", 1, guid, uri, &cb, 0, 0);
    Setup(c, 0, 0.0, 0.0, 0, 0.0);
    printf("case doStep_before_init status %d\n", DoStep(c, 0.0, 1e-3, 1));
    EnterInit(c);
    SetInteger(c, &(vr_t){VFS_VR_n_rings}, 1, &nine);
    printf("case bad_n_rings status %d\n", ExitInit(c));
    FreeInst(c);
    c = make("nan");
    step(c, 0.0, 1e-3, 0.1, out);
    SetReal(c, VR_IN, 5, nan_in);
    printf("case nan_input status %d\n", DoStep(c, 1e-3, 1e-3, 1));
    printf("case h_zero status %d\n", DoStep(c, 1e-3, 0.0, 1));
    printf("case time_backwards status %d\n", DoStep(c, -1.0, 1e-3, 1));
    s = GetState(c, &st);
    FreeState(c, &st2);
    memset(junk, 7, sizeof junk);
    printf("case deserialize_junk status %d\n", Deserialize(c, junk, sizeof junk, &st2));
    {
        void *keep = st;
        FreeState(c, &st);
        printf("case set_freed_state status %d\n", SetState(c, keep));
    }
    printf("case unknown_vr status %d\n", GetReal(c, &(vr_t){9999}, 1, out));
    printf("case set_string_on_real status %d\n",
           SetString(c, &(vr_t){VFS_VR_R}, 1, (const char *const[]){"x"}));
    printf("case after_errors status %d\n", step(c, 1e-3, 1e-3, 0.1, out) + s);
    FreeInst(c);
    FreeInst(c); /* double free: refused by the magic number */
    printf("case double_free status 0\n");
    return 0;
}

/* ---- a serialized state resumed in a new instance ----------------------------------------- */

static int resume(int n, int m, double h) {
    comp a = make("a"), b;
    void *st = NULL, *st2 = NULL;
    char *buf;
    size_t size = 0;
    int i, s, differ = 0;
    double oa[9], ob[9];
    for (i = 0; i < n; i++)
        if ((s = step(a, i * h, h, 0.25, oa)) != 0) {
            printf("step %d status %d\n", i, s);
            return 1;
        }
    if ((s = GetState(a, &st)) != 0 || (s = StateSize(a, st, &size)) != 0 || size == 0) {
        printf("getFMUstate/serializedFMUstateSize status %d\n", s);
        return 1;
    }
    buf = (char *)malloc(size);
    if (!buf || (s = Serialize(a, st, buf, size)) != 0) {
        printf("serializeFMUstate status %d\n", s);
        return 1;
    }
    FreeState(a, &st);
    b = Inst("b", 1, guid, uri, &cb, 0, 0);
    if (!b) {
        printf("instantiate failed\n");
        return 1;
    }
    if ((s = Deserialize(b, buf, size, &st2)) != 0 || (s = SetState(b, st2)) != 0) {
        printf("restore status %d\n", s);
        return 1;
    }
    FreeState(b, &st2);
    free(buf);
    for (i = n; i < n + m; i++) {
        if ((s = step(a, i * h, h, 0.25, oa)) != 0 || (s = step(b, i * h, h, 0.25, ob)) != 0) {
            printf("step %d status %d\n", i, s);
            return 1;
        }
        printf("row %d %.17g %.17g %.17g %.17g\n", i, oa[0], oa[1], ob[0], ob[1]);
        if (memcmp(oa, ob, sizeof oa) != 0) differ++;
    }
    printf("resume steps %d %d serialized_bytes %lu differing %d\n", n, m, (unsigned long)size,
           differ);
    Terminate(a), Terminate(b);
    FreeInst(a), FreeInst(b);
    return differ ? 1 : 0;
}

/* `host DIR history FILE HMAX` (see the top of this file) */
static int history(const char *file, double hmax) {
    FILE *f = fopen(file, "r");
    double row[6], prev_t = 0.0, out[3];
    const vr_t vr_hmax = VFS_VR_max_internal_step;
    const vr_t vr_out[3] = {VFS_VR_Fx, VFS_VR_Fy, VFS_VR_temperature};
    comp c = NULL;
    int k = 0, s;
    if (f == NULL) {
        printf("cannot open %s\n", file);
        return 2;
    }
    while (fscanf(f, "%lf %lf %lf %lf %lf %lf", &row[0], &row[1], &row[2], &row[3], &row[4],
                  &row[5]) == 6) {
        if (k == 0) {
            c = Inst("history", 1, guid, uri, &cb, 0, 0);
            if (!c) {
                printf("instantiate failed\n");
                fclose(f);
                return 1;
            }
            Setup(c, 0, row[0], 0.0, 0, 0.0);
            SetReal(c, &vr_hmax, 1, &hmax);
            EnterInit(c);
            SetReal(c, &VR_IN[4], 1, &row[5]);
            if (ExitInit(c) != 0) {
                printf("exitInitializationMode failed\n");
                fclose(f);
                return 1;
            }
        } else {
            s = SetReal(c, VR_IN, 5, row + 1);
            if (s <= 1) s = DoStep(c, prev_t, row[0] - prev_t, 1);
            if (s > 1) {
                printf("step %d status %d\n", k, s);
                fclose(f);
                return 1;
            }
            GetReal(c, vr_out, 3, out);
            printf("%.17g %.17g %.17g\n", out[0], out[1], out[2]);
        }
        prev_t = row[0];
        k++;
    }
    fclose(f);
    if (c) {
        Terminate(c);
        FreeInst(c);
    }
    return k > 0 ? 0 : 2;
}

int main(int argc, char **argv) {
    int i, n, s;
    double out[9], h, t0;
    comp c;
    if (argc < 3) {
        fprintf(stderr, "usage: host DIR orbit|bench|threads|mem|errors|resume|history ...\n");
        return 2;
    }
    load(argv[1]);
    if (strcmp(argv[2], "orbit") == 0 && argc >= 5) {
        n = atoi(argv[3]);
        h = atof(argv[4]);
        c = make("orbit");
        for (i = 0; i < n; i++) {
            if ((s = step(c, i * h, h, 0.25, out)) != 0) {
                printf("step %d status %d\n", i, s);
                return 1;
            }
            printf("%.17g %.17g\n", out[0], out[1]);
        }
        Terminate(c);
        FreeInst(c);
        return 0;
    }
    if (strcmp(argv[2], "bench") == 0 && argc >= 4) {
        n = atoi(argv[3]);
        c = make("bench");
        t0 = now();
        for (i = 0; i < n; i++)
            if (step(c, i * 1e-3, 1e-3, 0.2, out) != 0) return 1;
        h = now() - t0;
        printf("bench steps %d seconds %.6f steps_per_s %.0f us_per_step %.4f\n", n, h, n / h,
               1e6 * h / n);
        FreeInst(c);
        return 0;
    }
    if (strcmp(argv[2], "threads") == 0 && argc >= 6) {
        quiet = 1;
        return threads(atoi(argv[3]), atoi(argv[4]), atoi(argv[5]));
    }
    if (strcmp(argv[2], "mem") == 0 && argc >= 4) return mem(atoi(argv[3]));
    if (strcmp(argv[2], "errors") == 0) return errors();
    if (strcmp(argv[2], "resume") == 0 && argc >= 6)
        return resume(atoi(argv[3]), atoi(argv[4]), atof(argv[5]));
    if (strcmp(argv[2], "history") == 0 && argc >= 5) return history(argv[3], atof(argv[4]));
    fprintf(stderr, "unknown command %s\n", argv[2]);
    return 2;
}
