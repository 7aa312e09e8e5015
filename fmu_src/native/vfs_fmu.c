/* The native FMU's core (see vfs_fmu.h). The element is the kernel vfs_trial; everything here
 * mirrors fmu_src/vfs_bearing_fmu.py (parameters, validation order and messages, the
 * sub-stepping path, the nominal load at initialization), so that the native FMUs and the
 * pythonfmu FMU are one model. */
#include "vfs_fmu.h"

#include <ctype.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vfs_element.h"
#include "vfs_fmu_vars.h" /* generated: VFS_VARS, VFS_VR_*, VFS_TOKEN, VFS_LAYOUT_HASH */

#ifndef VFS_FMU_EMPTY
#define VFS_FMU_EMPTY 0 /* 1: doStep computes nothing (the benchmark's floor FMU) */
#endif

/* Magic numbers, kept away from the first 16 bytes (the allocator's free-list links there). */
#define INST_MAGIC 0x56465342u  /* "VFSB" live instance */
#define STATE_MAGIC 0x56465353u /* "VFSS" live state object */
#define DEAD_MAGIC 0xDEADBEEFu
#define BLOB_MAGIC "VFSSTATE"
#define BLOB_VERSION 1u
#define PARAM_FILE "vfs_parameters.txt"
#define NIN 5
/* a store the compiler may not drop as dead before free() */
#define KILL(p) (*(volatile uint32_t *)&(p)->magic = DEAD_MAGIC)

struct vfs_inst {
    uint64_t reserved_[2];
    uint32_t magic;
    int fmi_version;
    int mode;
    int logging;
    vfs_log_fn log;
    void *ctx;
    char name[128];
    char resources[2048];       /* resources directory (path), "" when unknown */
    /* variable values by value reference (only the slot of the variable's type is used) */
    double real[VFS_NV];
    int integer[VFS_NV];
    int boolean[VFS_NV];
    char *string[VFS_NV];
    /* start values (the generated table, then the FMU's baked vfs_parameters.txt) */
    double start_real[VFS_NV];
    int start_int[VFS_NV];
    char *start_string[VFS_NV];
    /* the model */
    int built;       /* kernel parameters compiled from the current parameters */
    int dirty;       /* a parameter changed since */
    double weight;   /* nominal vertical load [N] (W at the end of initialization) */
    double prev[NIN];/* the inputs the element last reached */
    double time;     /* current communication point [s] */
    vfs_params kp;
    vfs_state st;    /* committed element state (plastic displacement, slip, work, law) */
};

typedef struct {
    uint64_t reserved_[2];
    uint32_t magic;
    uint32_t size;
    unsigned char blob[1];
} state_obj;

/* ---- messages -------------------------------------------------------------------------- */

/* A number as Python's repr would show it, near enough: nan, inf, -inf or the shortest %g
 * that reads back to the same double. */
static const char *num(char *buf, double v) {
    int p;
    if (isnan(v)) return "nan";
    if (isinf(v)) return v > 0 ? "inf" : "-inf";
    for (p = 15; p <= 17; p++) {
        snprintf(buf, 40, "%.*g", p, v);
        if (strtod(buf, NULL) == v) break;
    }
    return buf;
}

static void emit(vfs_inst *inst, int status, const char *msg) {
    if (inst->log == NULL) return;
    if (status < VFS_ERROR && !inst->logging) return;
    inst->log(inst->ctx, status, status >= VFS_ERROR ? "logStatusError" : "logAll", msg);
}

static int verror(vfs_inst *inst, const char *fn, const char *fmt, va_list ap) {
    char msg[1536];
    int k = 0;
    if (fn != NULL) k = snprintf(msg, sizeof msg, "%s: ", fn);
    if (k < 0 || k >= (int)sizeof msg) k = 0;
    vsnprintf(msg + k, sizeof msg - (size_t)k, fmt, ap);
    emit(inst, VFS_ERROR, msg);
    return VFS_ERROR;
}

int vfs_error(vfs_inst *inst, const char *fn, const char *fmt, ...) {
    va_list ap;
    int r;
    va_start(ap, fmt);
    r = verror(inst, fn, fmt, ap);
    va_end(ap);
    return r;
}

static int fail(vfs_inst *inst, const char *fmt, ...) {
    va_list ap;
    int r;
    va_start(ap, fmt);
    r = verror(inst, NULL, fmt, ap);
    va_end(ap);
    return r;
}

static const char *mode_name(int mode) {
    switch (mode) {
    case VFS_MODE_INSTANTIATED: return "Instantiated";
    case VFS_MODE_INIT: return "InitializationMode";
    case VFS_MODE_STEP: return "StepMode (slave initialized)";
    case VFS_MODE_TERMINATED: return "Terminated";
    default: return "unknown";
    }
}

int vfs_allowed(vfs_inst *inst, const char *fn, int mask) {
    if (inst->mode & mask) return VFS_OK;
    return vfs_error(inst, fn, "not allowed in state %s", mode_name(inst->mode));
}

int vfs_mode(const vfs_inst *inst) { return inst->mode; }
double vfs_time(const vfs_inst *inst) { return inst->time; }

/* ---- strings, URIs, the parameter file ------------------------------------------------- */

static char *dup(const char *s) {
    size_t n = strlen(s ? s : "") + 1;
    char *d = (char *)malloc(n);
    if (d) memcpy(d, s ? s : "", n);
    return d;
}

static int hexval(int c) {
    if (c >= '0' && c <= '9') return c - '0';
    c = tolower(c);
    return c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

/* file:///a/b%20c, file:/a/b, file://localhost/a -> /a/b c (Windows: file:///C:/x -> C:/x). */
static void uri_to_path(const char *uri, char *out, size_t size) {
    const char *s = uri;
    size_t k = 0;
    if (strncmp(s, "file:", 5) == 0) {
        s += 5;
        if (strncmp(s, "//", 2) == 0) {
            s += 2;
            if (*s != '/') s = strchr(s, '/') ? strchr(s, '/') : s + strlen(s); /* host */
        }
#ifdef _WIN32
        if (s[0] == '/' && isalpha((unsigned char)s[1]) && s[2] == ':') s++;
#endif
    }
    while (*s && k + 1 < size) {
        int h1, h2;
        if (s[0] == '%' && (h1 = hexval(s[1])) >= 0 && (h2 = hexval(s[2])) >= 0) {
            out[k++] = (char)(h1 * 16 + h2);
            s += 3;
        } else {
            out[k++] = *s++;
        }
    }
    out[k] = 0;
    while (k > 1 && (out[k - 1] == '/' || out[k - 1] == '\\')) out[--k] = 0;
}

static int find_var(const char *name) {
    int i;
    for (i = 0; i < VFS_NV; i++)
        if (strcmp(VFS_VARS[i].name, name) == 0) return i;
    return -1;
}

/* A decimal number in the C locale whatever the host's locale (strtod reads the locale's radix
 * character). Returns 0 on success. */
static int parse_number(const char *s, double *v) {
    char buf[128], *end;
    const char *radix = localeconv()->decimal_point;
    size_t i, n = strlen(s);
    if (n == 0 || n >= sizeof buf) return -1;
    for (i = 0; i <= n; i++) buf[i] = (s[i] == '.' && radix && radix[0]) ? radix[0] : s[i];
    *v = strtod(buf, &end);
    while (*end == ' ' || *end == '\t') end++;
    return *end == 0 ? 0 : -1;
}

/* Parameter file: lines `name = value` (FMU parameter names; '#' comments). For each line the
 * callback gets the variable index and the text of the value; it returns 0 or an error code.
 * Returns 0, VFS_ERROR after logging (where: what to name in messages), or -2 when the file
 * cannot be opened. */
typedef int (*param_cb)(vfs_inst *inst, int var, const char *value, const char *where,
                        const char *path, int line, void *data);

static int read_param_file(vfs_inst *inst, const char *path, const char *where, param_cb cb,
                           void *data) {
    char line[1024];
    int no = 0, r = 0;
    FILE *f = fopen(path, "r");
    if (f == NULL) return -2;
    while (r == 0 && fgets(line, sizeof line, f) != NULL) {
        char *p = line, *eq, *name, *val, *e;
        int var;
        no++;
        if (no == 1 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB &&
            (unsigned char)p[2] == 0xBF)
            p += 3; /* UTF-8 BOM */
        if ((e = strchr(p, '#')) != NULL) *e = 0;
        for (e = p + strlen(p); e > p && isspace((unsigned char)e[-1]); e--) *(e - 1) = 0;
        while (isspace((unsigned char)*p)) p++;
        if (*p == 0) continue;
        if (p[0] == '{' || p[0] == '[') {
            r = fail(inst, "%s: %s is not a parameter file of the native FMU (lines 'name = "
                     "value'); a .json/.toml bearing file or a preset is baked into the FMU by "
                     "`python build.py --bearing FILE --out OUT.fmu`", where, path);
            break;
        }
        eq = strchr(p, '=');
        if (eq == NULL) {
            r = fail(inst, "%s: %s line %d: expected 'name = value'", where, path, no);
            break;
        }
        *eq = 0;
        name = p;
        for (e = eq; e > name && isspace((unsigned char)e[-1]); e--) *(e - 1) = 0;
        val = eq + 1;
        while (isspace((unsigned char)*val)) val++;
        if (strcmp(name, "token") == 0) {
            var = -1;
        } else if ((var = find_var(name)) < 0 || VFS_VARS[var].causality != VFS_C_PARAMETER) {
            r = fail(inst, "%s: %s line %d: '%s' is not a parameter of the FMU", where, path, no,
                     name);
            break;
        }
        r = cb(inst, var, val, where, path, no, data);
    }
    fclose(f);
    return r;
}

static int set_value(vfs_inst *inst, int var, const char *val, const char *where,
                     const char *path, int no, double *real, int *integer, char **string) {
    double v;
    switch (VFS_VARS[var].type) {
    case VFS_T_STRING: {
        char *d = dup(val);
        if (d == NULL) return fail(inst, "%s: out of memory", where);
        free(string[var]);
        string[var] = d;
        return 0;
    }
    case VFS_T_INTEGER:
        if (parse_number(val, &v) || v != floor(v) || fabs(v) > 1e9)
            return fail(inst, "%s: %s line %d: %s must be an integer, got '%s'", where, path, no,
                        VFS_VARS[var].name, val);
        integer[var] = (int)v;
        return 0;
    case VFS_T_REAL:
        if (parse_number(val, &v))
            return fail(inst, "%s: %s line %d: %s must be a number, got '%s'", where, path, no,
                        VFS_VARS[var].name, val);
        real[var] = v;
        return 0;
    default:
        return fail(inst, "%s: %s line %d: %s cannot be set in a parameter file", where, path,
                    no, VFS_VARS[var].name);
    }
}

/* the FMU's baked start values (resources/vfs_parameters.txt, written by build.py --bearing) */
static int start_cb(vfs_inst *inst, int var, const char *value, const char *where,
                    const char *path, int line, void *data) {
    if (var < 0) { /* token: the baked FMU's own GUID / instantiation token */
        strncpy((char *)data, value, 127);
        return 0;
    }
    return set_value(inst, var, value, where, path, line, inst->start_real, inst->start_int,
                     inst->start_string);
}

/* ---- instances ------------------------------------------------------------------------- */

int vfs_live(const void *p) {
    return p != NULL && ((const vfs_inst *)p)->magic == INST_MAGIC;
}

static void apply_starts(vfs_inst *inst) {
    int i;
    for (i = 0; i < VFS_NV; i++) {
        inst->real[i] = inst->start_real[i];
        inst->integer[i] = inst->start_int[i];
        inst->boolean[i] = 0;
        if (VFS_VARS[i].type == VFS_T_STRING) {
            free(inst->string[i]);
            inst->string[i] = dup(inst->start_string[i]);
        }
    }
    inst->mode = VFS_MODE_INSTANTIATED;
    inst->built = 0;
    inst->dirty = 1;
    inst->weight = inst->real[VFS_VR_W];
    memset(inst->prev, 0, sizeof inst->prev);
    memset(&inst->st, 0, sizeof inst->st);
    memset(&inst->kp, 0, sizeof inst->kp);
    inst->time = 0.0;
}

vfs_inst *vfs_new(int fmi_version, const char *name, const char *token, const char *resources,
                  int resources_is_uri, vfs_log_fn log, void *ctx, int logging_on) {
    char path[2200], want[128];
    int i, r;
    vfs_inst *inst = (vfs_inst *)calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->magic = INST_MAGIC;
    inst->fmi_version = fmi_version;
    inst->log = log;
    inst->ctx = ctx;
    inst->logging = logging_on;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "");
    if (resources != NULL && resources[0]) {
        if (resources_is_uri)
            uri_to_path(resources, inst->resources, sizeof inst->resources);
        else
            uri_to_path(resources, inst->resources, sizeof inst->resources);
    }
    for (i = 0; i < VFS_NV; i++) {
        inst->start_real[i] = VFS_VARS[i].start;
        inst->start_int[i] = (int)VFS_VARS[i].start;
        if (VFS_VARS[i].type == VFS_T_STRING) inst->start_string[i] = dup(VFS_VARS[i].string);
    }
    snprintf(want, sizeof want, "%s", VFS_TOKEN);
    if (inst->resources[0]) {
        snprintf(path, sizeof path, "%s/%s", inst->resources, PARAM_FILE);
        r = read_param_file(inst, path, "FMU resources", start_cb, want);
        if (r > 0) {
            vfs_free(inst);
            return NULL;
        }
    }
    if (token != NULL && token[0] && strcmp(token, want) != 0) {
        fail(inst, "instantiate: token/GUID '%s' does not match this FMU's '%s' (a "
             "modelDescription.xml of another build)", token, want);
        vfs_free(inst);
        return NULL;
    }
    apply_starts(inst);
    return inst;
}

void vfs_free(vfs_inst *inst) {
    int i;
    for (i = 0; i < VFS_NV; i++) {
        free(inst->string[i]);
        free(inst->start_string[i]);
    }
    KILL(inst);
    free(inst);
}

void vfs_set_logging(vfs_inst *inst, int on) { inst->logging = on; }

void *vfs_context(vfs_inst *inst) { return inst->ctx; }

int vfs_reset(vfs_inst *inst) {
    apply_starts(inst);
    return VFS_OK;
}

int vfs_set_start_time(vfs_inst *inst, double t) {
    if (!isfinite(t)) {
        char b[40];
        return vfs_error(inst, "setup", "start time %s is not finite", num(b, t));
    }
    inst->time = t;
    return VFS_OK;
}

/* ---- the model: parameters -> kernel ---------------------------------------------------- */

typedef struct {
    double real[VFS_NV];
    int integer[VFS_NV];
    char *string[VFS_NV];
} param_set;

static int bearing_cb(vfs_inst *inst, int var, const char *value, const char *where,
                      const char *path, int line, void *data) {
    param_set *ps = (param_set *)data;
    if (var < 0 || !VFS_VARS[var].shape)
        return fail(inst, "%s: %s line %d: '%s' is not a bearing parameter (R, r0, n_rings, "
                    "ring[i].*, activation_displacement)", where, path, line,
                    var < 0 ? "token" : VFS_VARS[var].name);
    return set_value(inst, var, value, where, path, line, ps->real, ps->integer, ps->string);
}

/* Check the parameters in ps as the pythonfmu slave does (its order, naming the parameter;
 * `pre` prefixes every message) and compile them into inst->kp. */
static int compile(vfs_inst *inst, const param_set *ps, const char *pre) {
    const double *p = ps->real;
    char b1[40], b2[40];
    int n = ps->integer[VFS_VR_n_rings], i, where;
    vfs_params *kp = &inst->kp;
    if (!(n >= 1 && n <= VFS_FMU_RINGS))
        return fail(inst, "%sparameter n_rings: must be an integer 1..%d, got %d", pre,
                    VFS_FMU_RINGS, n);
    for (i = 0; i < VFS_NV; i++)
        if (VFS_VARS[i].causality == VFS_C_PARAMETER && VFS_VARS[i].type == VFS_T_REAL &&
            !isfinite(p[i]))
            return fail(inst, "%sparameter %s: must be finite, got %s", pre, VFS_VARS[i].name,
                        num(b1, p[i]));
    for (i = 0; i < n; i++) {
        double mu = p[VFS_VR_RING_MU_MAX[i]], ratio = p[VFS_VR_RING_MU_RATIO[i]];
        double alpha = p[VFS_VR_RING_ALPHA[i]];
        if (!(mu >= 0 && mu <= VFS_MAX_MU))
            return fail(inst, "%sparameter ring[%d].mu_max: must be in [0, %s], got %s", pre,
                        i + 1, num(b2, VFS_MAX_MU), num(b1, mu));
        if (!(ratio > 0.0 && ratio <= 1.0))
            return fail(inst, "%sparameter ring[%d].mu_ratio: must be in (0, 1], got %s", pre,
                        i + 1, num(b1, ratio));
        if (alpha < 0)
            return fail(inst, "%sparameter ring[%d].alpha: must be >= 0 s/m, got %s", pre, i + 1,
                        num(b1, alpha));
    }
    if (!(p[VFS_VR_R] > 0 && p[VFS_VR_R] <= VFS_MAX_RADIUS_OF_CURVATURE))
        return fail(inst, "%sparameter R: must be in (0, %s] m, got %s", pre,
                    num(b2, VFS_MAX_RADIUS_OF_CURVATURE), num(b1, p[VFS_VR_R]));
    if (!(p[VFS_VR_r0] > 0))
        return fail(inst, "%sparameter r0: must be > 0 m, got %s", pre, num(b1, p[VFS_VR_r0]));
    if (!(p[VFS_VR_r0] < p[VFS_VR_R]))
        return fail(inst, "%sparameter r0: the pad must be smaller than the sliding surface: "
                    "must be < R = %s m, got %s", pre, num(b2, p[VFS_VR_R]),
                    num(b1, p[VFS_VR_r0]));
    for (i = 0; i < n; i++) {
        double ro = p[VFS_VR_RING_OUTER_RADIUS[i]];
        double prev = i ? p[VFS_VR_RING_OUTER_RADIUS[i - 1]] : 0.0;
        if (!(ro > prev)) {
            if (i == 0)
                return fail(inst, "%sparameter ring[1].outer_radius: must be > 0 m, got %s", pre,
                            num(b1, ro));
            return fail(inst, "%sparameter ring[%d].outer_radius: must be > ring[%d]."
                        "outer_radius, got %s", pre, i + 1, i, num(b1, ro));
        }
    }
    if (p[VFS_VR_RING_OUTER_RADIUS[n - 1]] >= p[VFS_VR_R])
        return fail(inst, "%sparameter ring[%d].outer_radius: must be < radius_of_curvature R "
                    "(%s m), got %s", pre, n, num(b1, p[VFS_VR_R]),
                    num(b2, p[VFS_VR_RING_OUTER_RADIUS[n - 1]]));
    if (!(p[VFS_VR_activation_displacement] > 0))
        return fail(inst, "%sparameter activation_displacement: must be > 0 m, got %s", pre,
                    num(b1, p[VFS_VR_activation_displacement]));
    if (p[VFS_VR_activation_displacement] > p[VFS_VR_RING_OUTER_RADIUS[n - 1]])
        return fail(inst, "%sparameter activation_displacement: must be <= the outer radius of "
                    "the last ring (%s m), got %s", pre,
                    num(b2, p[VFS_VR_RING_OUTER_RADIUS[n - 1]]),
                    num(b1, p[VFS_VR_activation_displacement]));
    if (!(p[VFS_VR_RING_MU_MAX[0]] > 0))
        return fail(inst, "%sparameter ring[1].mu_max: first ring has zero friction: the "
                    "pre-sliding stiffness k_init = mu_1 W / d would be 0", pre);
    memset(kp, 0, sizeof *kp);
    kp->R = p[VFS_VR_R];
    kp->r0 = p[VFS_VR_r0];
    /* bearing_model.spec.BearingSpec.k_initial: mu_1 W / d */
    kp->ke = p[VFS_VR_RING_MU_MAX[0]] * inst->weight / p[VFS_VR_activation_displacement];
    kp->tol = 1e-10; /* BearingSpec defaults (iteration.tol, iteration.max_iter) */
    kp->max_iter = 25;
    kp->flat = 0;
    kp->n_rings = n;
    kp->vertical = VFS_VERTICAL_LOAD;
    kp->n_dep = 0;
    for (i = 0; i < n; i++) {
        double mu = p[VFS_VR_RING_MU_MAX[i]];
        kp->radii[i] = p[VFS_VR_RING_OUTER_RADIUS[i]];
        kp->law[i].kind = VFS_LAW_EXP; /* Mokha's kernel form (bearing_model.friction) */
        kp->law[i].p[0] = mu;
        kp->law[i].p[1] = mu * (1.0 - p[VFS_VR_RING_MU_RATIO[i]]);
        kp->law[i].p[2] = p[VFS_VR_RING_ALPHA[i]];
    }
    if (vfs_check_params(kp, &where) != 0)
        return fail(inst, "%sparameter ring[%d]: invalid kernel parameters", pre, where + 1);
    return VFS_OK;
}

/* (Re)build the kernel parameters from the FMU parameters (or the bearing_file), keeping the
 * committed element state (fmu_src/vfs_bearing_fmu.py: _rebuild). */
static int rebuild(vfs_inst *inst) {
    char b[40], pre[1200], path[2400];
    const char *f = inst->string[VFS_VR_bearing_file];
    param_set *ps;
    int r, i;
    double hmax = inst->real[VFS_VR_max_internal_step];
    if (!(hmax > 0))
        return fail(inst, "parameter max_internal_step: must be > 0 s, got %s", num(b, hmax));
    ps = (param_set *)calloc(1, sizeof *ps);
    if (ps == NULL) return fail(inst, "out of memory");
    memcpy(ps->real, inst->real, sizeof ps->real);
    memcpy(ps->integer, inst->integer, sizeof ps->integer);
    pre[0] = 0;
    while (f != NULL && isspace((unsigned char)*f)) f++;
    if (f != NULL && *f) {
        snprintf(pre, sizeof pre, "parameter bearing_file ('%s'): ", f);
        snprintf(path, sizeof path, "%s", f);
        r = read_param_file(inst, path, pre, bearing_cb, ps);
        if (r == -2 && inst->resources[0] && f[0] != '/' && f[0] != '\\' &&
            !(f[0] && f[1] == ':')) {
            snprintf(path, sizeof path, "%s/%s", inst->resources, f);
            r = read_param_file(inst, path, pre, bearing_cb, ps);
        }
        if (r == -2)
            r = fail(inst, "%scannot open the file (relative paths: the working directory, "
                     "then the FMU's resources)", pre);
        for (i = 0; i < VFS_NV; i++) free(ps->string[i]);
        if (r) {
            free(ps);
            return VFS_ERROR;
        }
    }
    r = compile(inst, ps, pre);
    free(ps);
    if (r) return r;
    inst->built = 1;
    inst->dirty = 0;
    return VFS_OK;
}

/* ---- stepping ---------------------------------------------------------------------------- */

static int kernel_error(vfs_inst *inst, int code, const vfs_response *o) {
    char b1[40], b2[40];
    switch (code) {
    case VFS_ERR_GEOMETRY:
        return fail(inst, "element: |u| = %.6g m >= R = %.6g m: slider outside the sliding "
                    "surface", o->err_value, inst->kp.R);
    case VFS_ERR_STIFFNESS:
        return fail(inst, "element: k_init: pre-sliding stiffness %.6g N/m must exceed N/R = "
                    "%.6g N/m", inst->kp.ke, o->err_value);
    case VFS_ERR_CONVERGENCE:
        return fail(inst, "element: normal force (Eq. 2.29) did not converge in %d iterations "
                    "(residual %s)", o->iterations, num(b1, o->err_value));
    case VFS_ERR_INPUT_U:
    case VFS_ERR_INPUT_W:
        return fail(inst, "element: non-finite trial input");
    default:
        return fail(inst, "element: invalid kernel parameters (code %d, value %s)%s", code,
                    num(b2, o->err_value), "");
    }
}

static const unsigned IN_VRS[NIN] = {VFS_VR_ux, VFS_VR_uy, VFS_VR_vx, VFS_VR_vy, VFS_VR_W};

/* Travel from the inputs reached last to the current ones in ceil(h / max_internal_step) equal
 * sub-steps, committing the element state only when all succeed (an error changes nothing). */
/* The sliding surface's temperature [degC] of the `temperature` output: temperature0 plus the
 * rise in the law state for a bearing with a VFS_LAW_PTV ring (bearing_model.element
 * State.temperature), else 20 (no frictional heating: the pythonfmu slave's value). */
static double surface_temperature(const vfs_params *kp, const vfs_state *st) {
    int k;
    for (k = 0; k < kp->n_rings; k++)
        if (kp->law[k].kind == VFS_LAW_PTV) return kp->law[k].p[6] + st->law[0];
    return 20.0;
}

static int advance(vfs_inst *inst, double h) {
    double tg[NIN], d[NIN], hmax, q;
    vfs_state s;
    vfs_response r;
    long n = 1, j;
    int k, code = 0;
    char b[40], b2[40];
    if (inst->dirty || !inst->built) {
        if (rebuild(inst)) return VFS_ERROR;
    }
    for (k = 0; k < NIN; k++) tg[k] = inst->real[IN_VRS[k]];
    for (k = 0; k < NIN; k++)
        if (!isfinite(tg[k]))
            return fail(inst, "input %s is %s: not a finite number", VFS_VARS[IN_VRS[k]].name,
                        num(b, tg[k]));
    hmax = inst->real[VFS_VR_max_internal_step];
    if (!(h >= 0.0 && h <= hmax)) {
        if (!(h >= 0 && isfinite(h)))
            return fail(inst, "communication step size %s is not >= 0", num(b, h));
        q = ceil(h / hmax - 1e-9);
        if (q > VFS_MAX_SUBSTEPS)
            return fail(inst, "parameter max_internal_step: a step of h = %s s needs %.0f "
                        "sub-steps of at most %s s, more than the %d allowed per doStep",
                        num(b, h), q, num(b2, hmax), VFS_MAX_SUBSTEPS);
        n = (long)q;
    }
    s = inst->st;
#if VFS_FMU_EMPTY
    (void)d;
    (void)j;
    memset(&r, 0, sizeof r);
#else
    if (n <= 1) {
        code = vfs_trial(&inst->kp, &s, tg[0], tg[1], tg[2], tg[3], tg[4], NAN, h, &r, &s);
    } else {
        const double *u0 = inst->prev;
        for (k = 0; k < NIN; k++) d[k] = tg[k] - u0[k];
        for (j = 1; j <= n && code == 0; j++) {
            double sj = (double)j / (double)n;
            code = vfs_trial(&inst->kp, &s, u0[0] + sj * d[0], u0[1] + sj * d[1],
                             u0[2] + sj * d[2], u0[3] + sj * d[3], u0[4] + sj * d[4], NAN,
                             h / (double)n, &r, &s);
        }
    }
    if (code != 0) return kernel_error(inst, code, &r);
#endif
    inst->st = s;
    memcpy(inst->prev, tg, sizeof tg);
    inst->real[VFS_VR_Fx] = r.Fx;
    inst->real[VFS_VR_Fy] = r.Fy;
    inst->real[VFS_VR_N] = r.N;
    inst->real[VFS_VR_mu] = r.mu;
    inst->real[VFS_VR_r] = r.r;
    inst->real[VFS_VR_uncovered] = r.uncovered;
    inst->boolean[VFS_VR_sliding] = r.sliding != 0;
    inst->real[VFS_VR_k_xx] = r.kxx;
    inst->real[VFS_VR_k_xy] = r.kxy;
    inst->real[VFS_VR_k_yy] = r.kyy;
    inst->real[VFS_VR_temperature] = surface_temperature(&inst->kp, &inst->st);
    return VFS_OK;
}

int vfs_enter_init(vfs_inst *inst) {
    if (vfs_allowed(inst, "enterInitializationMode", VFS_MODE_INSTANTIATED)) return VFS_ERROR;
    inst->mode = VFS_MODE_INIT;
    return VFS_OK;
}

int vfs_exit_init(vfs_inst *inst) {
    char b[40];
    int k;
    double w = inst->real[VFS_VR_W];
    if (vfs_allowed(inst, "exitInitializationMode", VFS_MODE_INIT)) return VFS_ERROR;
    for (k = 0; k < NIN; k++)
        if (!isfinite(inst->real[IN_VRS[k]]))
            return fail(inst, "input %s is %s: not a finite number", VFS_VARS[IN_VRS[k]].name,
                        num(b, inst->real[IN_VRS[k]]));
    if (!(w > 0))
        return fail(inst, "input W: the nominal vertical load at initialization must be > 0 N, "
                    "got %s", num(b, w));
    if (w > VFS_MAX_LOAD)
        return fail(inst, "input W: the nominal vertical load must be <= %.17g N, got %s",
                    (double)VFS_MAX_LOAD, num(b, w));
    inst->weight = w;
    inst->built = 0;
    memset(&inst->st, 0, sizeof inst->st);
    if (rebuild(inst)) return VFS_ERROR;
    memset(inst->prev, 0, sizeof inst->prev);
    inst->prev[4] = w;
    if (advance(inst, 0.0)) return VFS_ERROR;
    inst->mode = VFS_MODE_STEP;
    return VFS_OK;
}

int vfs_do_step(vfs_inst *inst, double t, double h) {
    char b1[40], b2[40];
    double tol;
    if (vfs_allowed(inst, "doStep", VFS_MODE_STEP)) return VFS_ERROR;
    if (!(h > 0) || !isfinite(h))
        return vfs_error(inst, "doStep", "communication step size h = %s must be > 0 and finite",
                         num(b1, h));
    tol = 1e-9 * (fabs(inst->time) > 1.0 ? fabs(inst->time) : 1.0);
    if (!isfinite(t) || t < inst->time - tol)
        return vfs_error(inst, "doStep", "communication point t = %s is before the FMU's time "
                         "%s (time going backwards: restore an FMU state to go back)",
                         num(b1, t), num(b2, inst->time));
    if (advance(inst, h)) return VFS_ERROR;
    inst->time = t + h;
    return VFS_OK;
}

int vfs_terminate(vfs_inst *inst) {
    if (vfs_allowed(inst, "terminate", VFS_MODE_STEP)) return VFS_ERROR;
    inst->mode = VFS_MODE_TERMINATED;
    return VFS_OK;
}

/* ---- variables --------------------------------------------------------------------------- */

static const char *type_name(int t) {
    switch (t) {
    case VFS_T_REAL: return "Real (Float64)";
    case VFS_T_INTEGER: return "Integer (Int32)";
    case VFS_T_BOOLEAN: return "Boolean";
    default: return "String";
    }
}

static int check_vr(vfs_inst *inst, const char *fn, unsigned vr, int type) {
    if (vr >= VFS_NV)
        return vfs_error(inst, fn, "unknown value reference %u", vr);
    if (VFS_VARS[vr].type != type)
        return vfs_error(inst, fn, "variable %s (value reference %u) is a %s, not a %s",
                         VFS_VARS[vr].name, vr, type_name(VFS_VARS[vr].type), type_name(type));
    return VFS_OK;
}

static int check_get(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n, int type) {
    size_t i;
    if (vfs_allowed(inst, fn, VFS_MODE_GET)) return VFS_ERROR;
    if (n && vr == NULL) return vfs_error(inst, fn, "NULL value references");
    for (i = 0; i < n; i++)
        if (check_vr(inst, fn, vr[i], type)) return VFS_ERROR;
    return VFS_OK;
}

/* Outputs can never be set; in step mode only inputs and (tunable) parameters. */
static int check_set(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n, int type) {
    size_t i;
    if (vfs_allowed(inst, fn, VFS_MODE_INSTANTIATED | VFS_MODE_INIT | VFS_MODE_STEP))
        return VFS_ERROR;
    if (n && vr == NULL) return vfs_error(inst, fn, "NULL value references");
    for (i = 0; i < n; i++) {
        if (check_vr(inst, fn, vr[i], type)) return VFS_ERROR;
        if (VFS_VARS[vr[i]].causality == VFS_C_OUTPUT)
            return vfs_error(inst, fn, "variable %s is an output: it cannot be set",
                             VFS_VARS[vr[i]].name);
    }
    return VFS_OK;
}

int vfs_get_real(vfs_inst *inst, const unsigned *vr, size_t n, double *v) {
    size_t i;
    if (check_get(inst, "getReal", vr, n, VFS_T_REAL)) return VFS_ERROR;
    for (i = 0; i < n; i++) v[i] = inst->real[vr[i]];
    return VFS_OK;
}

int vfs_set_real(vfs_inst *inst, const unsigned *vr, size_t n, const double *v) {
    size_t i;
    if (check_set(inst, "setReal", vr, n, VFS_T_REAL)) return VFS_ERROR;
    for (i = 0; i < n; i++) {
        unsigned k = vr[i];
        if (VFS_VARS[k].causality == VFS_C_PARAMETER && !(inst->real[k] == v[i]))
            inst->dirty = 1;
        inst->real[k] = v[i];
    }
    return VFS_OK;
}

int vfs_get_int(vfs_inst *inst, const unsigned *vr, size_t n, int *v) {
    size_t i;
    if (check_get(inst, "getInteger", vr, n, VFS_T_INTEGER)) return VFS_ERROR;
    for (i = 0; i < n; i++) v[i] = inst->integer[vr[i]];
    return VFS_OK;
}

int vfs_set_int(vfs_inst *inst, const unsigned *vr, size_t n, const int *v) {
    size_t i;
    if (check_set(inst, "setInteger", vr, n, VFS_T_INTEGER)) return VFS_ERROR;
    for (i = 0; i < n; i++) {
        if (inst->integer[vr[i]] != v[i]) inst->dirty = 1;
        inst->integer[vr[i]] = v[i];
    }
    return VFS_OK;
}

int vfs_get_bool(vfs_inst *inst, const unsigned *vr, size_t n, int *v) {
    size_t i;
    if (check_get(inst, "getBoolean", vr, n, VFS_T_BOOLEAN)) return VFS_ERROR;
    for (i = 0; i < n; i++) v[i] = inst->boolean[vr[i]];
    return VFS_OK;
}

int vfs_set_bool(vfs_inst *inst, const unsigned *vr, size_t n, const int *v) {
    (void)v;
    /* the only Boolean is the output `sliding` */
    return check_set(inst, "setBoolean", vr, n, VFS_T_BOOLEAN);
}

int vfs_get_string(vfs_inst *inst, const unsigned *vr, size_t n, const char **v) {
    size_t i;
    if (check_get(inst, "getString", vr, n, VFS_T_STRING)) return VFS_ERROR;
    for (i = 0; i < n; i++) v[i] = inst->string[vr[i]] ? inst->string[vr[i]] : "";
    return VFS_OK;
}

int vfs_set_string(vfs_inst *inst, const unsigned *vr, size_t n, const char *const *v) {
    size_t i;
    if (check_set(inst, "setString", vr, n, VFS_T_STRING)) return VFS_ERROR;
    if (n && v == NULL) return vfs_error(inst, "setString", "NULL values");
    for (i = 0; i < n; i++) {
        char *d = dup(v[i]);
        if (d == NULL) return vfs_error(inst, "setString", "out of memory");
        if (strcmp(d, inst->string[vr[i]] ? inst->string[vr[i]] : "") != 0) inst->dirty = 1;
        free(inst->string[vr[i]]);
        inst->string[vr[i]] = d;
    }
    return VFS_OK;
}

int vfs_no_such_type(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n) {
    if (n == 0) return VFS_OK;
    if (vr != NULL && vr[0] < VFS_NV)
        return vfs_error(inst, fn, "variable %s (value reference %u) is a %s", VFS_VARS[vr[0]].name,
                         vr[0], type_name(VFS_VARS[vr[0]].type));
    return vfs_error(inst, fn, "the FMU has no variable of this type (value reference %u)",
                     vr ? vr[0] : 0u);
}

/* ---- FMU state --------------------------------------------------------------------------- */

/* Blob: header (magic, version, layout hash of the variable table, sizes, FNV-1a checksum of
 * the payload), then the payload: mode, flags, time, weight, previous inputs, the whole
 * vfs_state (plastic state and friction-law state), every variable value, the strings. */
typedef struct {
    char magic[8];
    uint32_t version, layout, n_vars, kstate_size, payload_size, checksum;
} blob_head;

typedef struct {
    int32_t mode, built, dirty, pad_;
    double time, weight, prev[NIN];
    vfs_state st;
    double real[VFS_NV];
    int32_t integer[VFS_NV], boolean[VFS_NV];
} blob_body;

static uint32_t fnv1a(const unsigned char *p, size_t n) {
    uint32_t h = 2166136261u;
    size_t i;
    for (i = 0; i < n; i++) h = (h ^ p[i]) * 16777619u;
    return h;
}

static size_t strings_size(const vfs_inst *inst) {
    size_t n = 0;
    int i;
    for (i = 0; i < VFS_NV; i++)
        if (VFS_VARS[i].type == VFS_T_STRING) n += 4 + strlen(inst->string[i] ? inst->string[i] : "");
    return n;
}

static int live_state(vfs_inst *inst, const char *fn, const void *state) {
    const state_obj *s = (const state_obj *)state;
    if (s == NULL) return vfs_error(inst, fn, "NULL FMU state");
    if (s->magic != STATE_MAGIC)
        return vfs_error(inst, fn, "not a live FMU state of this FMU (freed, or never made by "
                         "getFMUState/deserializeFMUState)");
    return VFS_OK;
}

int vfs_get_state(vfs_inst *inst, void **state) {
    blob_head hd;
    blob_body *b;
    size_t ns = strings_size(inst), total = sizeof hd + sizeof *b + ns, off;
    state_obj *s;
    int i;
    if (state == NULL) return vfs_error(inst, "getFMUState", "NULL state pointer");
    s = (state_obj *)*state;
    if (s != NULL && s->magic == STATE_MAGIC && s->size >= total) {
        /* FMI: an existing state is overwritten */
    } else {
        if (s != NULL && s->magic != STATE_MAGIC)
            return vfs_error(inst, "getFMUState", "*FMUstate is neither NULL nor a live state");
        if (s != NULL) {
            KILL(s);
            free(s);
        }
        s = (state_obj *)calloc(1, offsetof(state_obj, blob) + total);
        if (s == NULL) return vfs_error(inst, "getFMUState", "out of memory");
        s->magic = STATE_MAGIC;
        *state = s;
    }
    b = (blob_body *)calloc(1, sizeof *b);
    if (b == NULL) return vfs_error(inst, "getFMUState", "out of memory");
    b->mode = inst->mode;
    b->built = inst->built;
    b->dirty = inst->dirty;
    b->time = inst->time;
    b->weight = inst->weight;
    memcpy(b->prev, inst->prev, sizeof b->prev);
    b->st = inst->st;
    memcpy(b->real, inst->real, sizeof b->real);
    for (i = 0; i < VFS_NV; i++) {
        b->integer[i] = inst->integer[i];
        b->boolean[i] = inst->boolean[i];
    }
    memset(&hd, 0, sizeof hd);
    memcpy(hd.magic, BLOB_MAGIC, 8);
    hd.version = BLOB_VERSION;
    hd.layout = VFS_LAYOUT_HASH;
    hd.n_vars = VFS_NV;
    hd.kstate_size = (uint32_t)sizeof(vfs_state);
    hd.payload_size = (uint32_t)(sizeof *b + ns);
    off = sizeof hd;
    memcpy(s->blob + off, b, sizeof *b);
    off += sizeof *b;
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            const char *str = inst->string[i] ? inst->string[i] : "";
            uint32_t len = (uint32_t)strlen(str);
            memcpy(s->blob + off, &len, 4);
            memcpy(s->blob + off + 4, str, len);
            off += 4 + len;
        }
    }
    hd.checksum = fnv1a(s->blob + sizeof hd, hd.payload_size);
    memcpy(s->blob, &hd, sizeof hd);
    s->size = (uint32_t)total;
    free(b);
    return VFS_OK;
}

/* Validate a blob; 0 or an error naming what is wrong. */
static int check_blob(vfs_inst *inst, const char *fn, const unsigned char *p, size_t size) {
    blob_head hd;
    size_t off, end;
    int i;
    if (p == NULL) return vfs_error(inst, fn, "NULL serialized state");
    if (size < sizeof hd) return vfs_error(inst, fn, "serialized state too short (%lu bytes)",
                                           (unsigned long)size);
    memcpy(&hd, p, sizeof hd);
    if (memcmp(hd.magic, BLOB_MAGIC, 8) != 0)
        return vfs_error(inst, fn, "not a serialized state of this FMU (bad magic)");
    if (hd.version != BLOB_VERSION)
        return vfs_error(inst, fn, "serialized state of version %u, this FMU reads %u",
                         hd.version, BLOB_VERSION);
    if (hd.layout != VFS_LAYOUT_HASH || hd.n_vars != VFS_NV ||
        hd.kstate_size != sizeof(vfs_state))
        return vfs_error(inst, fn, "serialized state of another FMU build (variable layout)");
    if ((size_t)hd.payload_size != size - sizeof hd || hd.payload_size < sizeof(blob_body))
        return vfs_error(inst, fn, "serialized state has %lu bytes, its header says %lu",
                         (unsigned long)size, (unsigned long)(sizeof hd + hd.payload_size));
    if (fnv1a(p + sizeof hd, hd.payload_size) != hd.checksum)
        return vfs_error(inst, fn, "serialized state is corrupt (checksum)");
    off = sizeof hd + sizeof(blob_body);
    end = size;
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            uint32_t len;
            if (off + 4 > end) return vfs_error(inst, fn, "serialized state is truncated");
            memcpy(&len, p + off, 4);
            if (len > end - off - 4) return vfs_error(inst, fn, "serialized state is truncated");
            off += 4 + len;
        }
    }
    {
        blob_body b;
        memcpy(&b, p + sizeof hd, sizeof b);
        if (b.mode != VFS_MODE_INSTANTIATED && b.mode != VFS_MODE_INIT &&
            b.mode != VFS_MODE_STEP && b.mode != VFS_MODE_TERMINATED)
            return vfs_error(inst, fn, "serialized state has an invalid FMI state");
    }
    return VFS_OK;
}

int vfs_set_state(vfs_inst *inst, const void *state) {
    const state_obj *s = (const state_obj *)state;
    blob_body b;
    size_t off;
    int i, r;
    char *strs[VFS_NV];
    if (live_state(inst, "setFMUState", state)) return VFS_ERROR;
    if (check_blob(inst, "setFMUState", s->blob, s->size)) return VFS_ERROR;
    memcpy(&b, s->blob + sizeof(blob_head), sizeof b);
    off = sizeof(blob_head) + sizeof b;
    memset(strs, 0, sizeof strs);
    for (i = 0; i < VFS_NV; i++) {
        if (VFS_VARS[i].type == VFS_T_STRING) {
            uint32_t len;
            memcpy(&len, s->blob + off, 4);
            strs[i] = (char *)malloc(len + 1);
            if (strs[i] == NULL) {
                int j;
                for (j = 0; j < i; j++) free(strs[j]);
                return vfs_error(inst, "setFMUState", "out of memory");
            }
            memcpy(strs[i], s->blob + off + 4, len);
            strs[i][len] = 0;
            off += 4 + len;
        }
    }
    inst->mode = b.mode;
    inst->time = b.time;
    inst->weight = b.weight;
    memcpy(inst->prev, b.prev, sizeof b.prev);
    inst->st = b.st;
    memcpy(inst->real, b.real, sizeof b.real);
    for (i = 0; i < VFS_NV; i++) {
        inst->integer[i] = b.integer[i];
        inst->boolean[i] = b.boolean[i];
        if (VFS_VARS[i].type == VFS_T_STRING) {
            free(inst->string[i]);
            inst->string[i] = strs[i];
        }
    }
    inst->built = 0;
    inst->dirty = 1;
    if (b.built && !b.dirty) { /* the kernel parameters of the saved model, compiled again */
        r = rebuild(inst);
        if (r) return vfs_error(inst, "setFMUState", "the state's parameters are invalid");
    }
    return VFS_OK;
}

int vfs_free_state(vfs_inst *inst, void **state) {
    state_obj *s;
    if (state == NULL || *state == NULL) return VFS_OK;
    if (live_state(inst, "freeFMUState", *state)) return VFS_ERROR;
    s = (state_obj *)*state;
    KILL(s);
    free(s);
    *state = NULL;
    return VFS_OK;
}

int vfs_state_size(vfs_inst *inst, const void *state, size_t *size) {
    if (live_state(inst, "serializedFMUStateSize", state)) return VFS_ERROR;
    *size = ((const state_obj *)state)->size;
    return VFS_OK;
}

int vfs_serialize(vfs_inst *inst, const void *state, unsigned char *out, size_t size) {
    const state_obj *s = (const state_obj *)state;
    if (live_state(inst, "serializeFMUState", state)) return VFS_ERROR;
    if (out == NULL || size < s->size)
        return vfs_error(inst, "serializeFMUState", "buffer of %lu bytes, the state needs %lu",
                         (unsigned long)size, (unsigned long)s->size);
    memcpy(out, s->blob, s->size);
    return VFS_OK;
}

int vfs_deserialize(vfs_inst *inst, const unsigned char *in, size_t size, void **state) {
    state_obj *s;
    if (state == NULL) return vfs_error(inst, "deserializeFMUState", "NULL state pointer");
    if (check_blob(inst, "deserializeFMUState", in, size)) return VFS_ERROR;
    s = (state_obj *)calloc(1, offsetof(state_obj, blob) + size);
    if (s == NULL) return vfs_error(inst, "deserializeFMUState", "out of memory");
    s->magic = STATE_MAGIC;
    s->size = (uint32_t)size;
    memcpy(s->blob, in, size);
    *state = s;
    return VFS_OK;
}
