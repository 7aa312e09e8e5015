/* The native FMU's parameters (see vfs_fmu_internal.h): strings, resource URIs, the parameter
 * files (the baked start values in resources/vfs_parameters.txt, a bearing_file) and the FMU
 * parameters checked in the pythonfmu slave's order and with its messages
 * (fmu_src/vfs_bearing_fmu.py) and compiled into the kernel's vfs_params. */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L /* open, fstat, fdopen under -std=c99 */
#endif
#include "vfs_fmu_internal.h"

#include <ctype.h>
#include <errno.h>
#include <sys/stat.h>
#include <sys/types.h>
#ifdef _WIN32
#include <io.h>
#else
#include <fcntl.h>
#include <unistd.h>
#endif
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- strings, URIs, the parameter file ------------------------------------------------- */

char *vfs_fmu_dup(const char *s) {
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
void vfs_fmu_uri_to_path(const char *uri, char *out, size_t size) {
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

/* 1 if path names an existing directory */
static int is_dir(const char *path) {
#ifdef _WIN32
    struct _stat st;
    return _stat(path, &st) == 0 && (st.st_mode & _S_IFMT) == _S_IFDIR;
#else
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
#endif
}

/* FMI 2: a file URI, percent-decoded. FMI 3: a path (the standard's resourcePath), used as given
 * when it names a directory, else percent-decoded (hosts that pass a URI or an encoded path);
 * a `file:` URI is decoded. Trailing separators dropped. 0 when the result is a directory. */
int vfs_fmu_resources_dir(const char *loc, int is_uri, char *out, size_t size) {
    if (!is_uri && strncmp(loc, "file:", 5) != 0) {
        size_t k;
        snprintf(out, size, "%s", loc);
        k = strlen(out);
        while (k > 1 && (out[k - 1] == '/' || out[k - 1] == '\\')) out[--k] = 0;
        if (is_dir(out)) return 0;
    }
    vfs_fmu_uri_to_path(loc, out, size);
    return is_dir(out) ? 0 : -1;
}

static int find_var(const char *name) {
    int i;
    for (i = 0; i < VFS_NV; i++)
        if (strcmp(VFS_VARS[i].name, name) == 0) return i;
    return -1;
}

/* A decimal number in the C locale whatever the host's locale (strtod reads the locale's radix
 * character). Returns 0 on success. */
int vfs_fmu_parse_number(const char *s, double *v) {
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

/* fopen(path, "r") of a regular file of at most VFS_MAX_PARAM_FILE bytes: NULL with *err = -2
 * when it cannot be opened (absent), VFS_ERROR after logging when it is a directory, a FIFO, a
 * device or too large (never a blocking open or an unbounded read). */
#define VFS_MAX_PARAM_FILE (16L * 1024 * 1024)

FILE *vfs_fmu_open_regular(vfs_inst *inst, const char *path, const char *where, int *err) {
    FILE *f;
    long size;
    int regular;
#ifdef _WIN32
    struct _stat st;
    if (_stat(path, &st) != 0) {
        *err = -2;
        return NULL;
    }
    regular = (st.st_mode & _S_IFMT) == _S_IFREG;
    size = regular ? (long)st.st_size : 0;
    f = regular ? fopen(path, "r") : NULL;
    if (regular && f == NULL) {
        *err = -2;
        return NULL;
    }
    if (f != NULL && _fstat(_fileno(f), &st) == 0) {
        regular = (st.st_mode & _S_IFMT) == _S_IFREG;
        size = (long)st.st_size;
    }
#else
    struct stat st;
    int fd = open(path, O_RDONLY | O_NONBLOCK);
    if (fd < 0) {
        *err = -2;
        if (errno == EISDIR) {
            *err = vfs_fmu_fail(inst, "%s: %s is a directory, not a parameter file", where, path);
        }
        return NULL;
    }
    if (fstat(fd, &st) != 0) {
        close(fd);
        *err = vfs_fmu_fail(inst, "%s: %s cannot be examined (fstat)", where, path);
        return NULL;
    }
    regular = S_ISREG(st.st_mode) != 0;
    size = regular ? (long)(st.st_size > VFS_MAX_PARAM_FILE ? VFS_MAX_PARAM_FILE + 1
                                                             : st.st_size)
                   : 0;
    f = regular ? fdopen(fd, "r") : NULL;
    if (f == NULL) close(fd);
#endif
    if (!regular) {
        if (f) fclose(f);
        *err = vfs_fmu_fail(inst, "%s: %s is not a regular file (a directory, FIFO or device): "
                            "not a parameter file", where, path);
        return NULL;
    }
    if (f == NULL) {
        *err = vfs_fmu_fail(inst, "%s: %s cannot be read", where, path);
        return NULL;
    }
    if (size > VFS_MAX_PARAM_FILE) {
        fclose(f);
        *err = vfs_fmu_fail(inst, "%s: %s is larger than %ld bytes: not a parameter file", where,
                            path, VFS_MAX_PARAM_FILE);
        return NULL;
    }
    return f;
}

static int read_param_file(vfs_inst *inst, const char *path, const char *where, param_cb cb,
                           void *data) {
    char line[1024];
    int no = 0, r = 0;
    long total = 0;
    FILE *f = vfs_fmu_open_regular(inst, path, where, &r);
    if (f == NULL) return r;
    while (r == 0 && fgets(line, sizeof line, f) != NULL) {
        char *p = line, *eq, *name, *val, *e;
        size_t len = strlen(line);
        int var;
        no++;
        total += (long)len;
        if (len + 1 == sizeof line && line[len - 1] != '\n' && !feof(f)) {
            r = vfs_fmu_fail(inst, "%s: %s line %d: longer than %d characters", where, path, no,
                             (int)sizeof line - 2);
            break;
        }
        if (total > VFS_MAX_PARAM_FILE) {
            r = vfs_fmu_fail(inst, "%s: %s: more than %ld bytes", where, path,
                             VFS_MAX_PARAM_FILE);
            break;
        }
        if (no == 1 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB &&
            (unsigned char)p[2] == 0xBF)
            p += 3; /* UTF-8 BOM */
        if ((e = strchr(p, '#')) != NULL) *e = 0;
        for (e = p + strlen(p); e > p && isspace((unsigned char)e[-1]); e--) *(e - 1) = 0;
        while (isspace((unsigned char)*p)) p++;
        if (*p == 0) continue;
        if (p[0] == '{' || p[0] == '[') {
            r = vfs_fmu_fail(inst, "%s: %s is not a parameter file of the native FMU (lines 'name "
                             "= value'); a .json/.toml bearing file or a preset is baked into the "
                             "FMU by `python build.py --bearing FILE --out OUT.fmu`", where, path);
            break;
        }
        eq = strchr(p, '=');
        if (eq == NULL) {
            r = vfs_fmu_fail(inst, "%s: %s line %d: expected 'name = value'", where, path, no);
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
            r = vfs_fmu_fail(inst, "%s: %s line %d: '%s' is not a parameter of the FMU", where,
                             path, no, name);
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
        char *d = vfs_fmu_dup(val);
        if (d == NULL) return vfs_fmu_fail(inst, "%s: out of memory", where);
        free(string[var]);
        string[var] = d;
        return 0;
    }
    case VFS_T_INTEGER:
        if (vfs_fmu_parse_number(val, &v) || v != floor(v) || fabs(v) > 1e9)
            return vfs_fmu_fail(inst, "%s: %s line %d: %s must be an integer, got '%s'", where,
                                path, no, VFS_VARS[var].name, val);
        integer[var] = (int)v;
        return 0;
    case VFS_T_REAL:
        if (vfs_fmu_parse_number(val, &v))
            return vfs_fmu_fail(inst, "%s: %s line %d: %s must be a number, got '%s'", where, path,
                                no, VFS_VARS[var].name, val);
        real[var] = v;
        return 0;
    default:
        return vfs_fmu_fail(inst, "%s: %s line %d: %s cannot be set in a parameter file", where,
                            path, no, VFS_VARS[var].name);
    }
}

/* the FMU's baked start values (resources/vfs_parameters.txt, written by build.py --bearing) */
static int start_cb(vfs_inst *inst, int var, const char *value, const char *where,
                    const char *path, int line, void *data) {
    if (var < 0) { /* token: the baked FMU's own GUID / instantiation token */
        if (strlen(value) >= 128)
            return vfs_fmu_fail(inst, "%s: %s line %d: the token is longer than 127 characters",
                                where, path, line);
        snprintf((char *)data, 128, "%s", value);
        return 0;
    }
    return set_value(inst, var, value, where, path, line, inst->start_real, inst->start_int,
                     inst->start_string);
}

int vfs_fmu_read_starts(vfs_inst *inst, const char *path, char *token) {
    return read_param_file(inst, path, "FMU resources", start_cb, token);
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
        return vfs_fmu_fail(inst, "%s: %s line %d: '%s' is not a bearing parameter (R, r0, "
                            "n_rings, ring[i].*, activation_displacement)", where, path, line,
                            var < 0 ? "token" : VFS_VARS[var].name);
    return set_value(inst, var, value, where, path, line, ps->real, ps->integer, ps->string);
}

/* Check the parameters in ps as the pythonfmu slave does (its order, naming the parameter;
 * `pre` prefixes every message) and compile them into inst->kp. */
static int compile(vfs_inst *inst, const param_set *ps, const char *pre) {
    const double *p = ps->real;
    char b1[40], b2[40];
    int n = ps->integer[VFS_VR_n_rings], i, where;
    double mu1;
    vfs_params *kp = &inst->kp;
    if (!(n >= 1 && n <= VFS_FMU_RINGS))
        return vfs_fmu_fail(inst, "%sparameter n_rings: must be an integer 1..%d, got %d", pre,
                            VFS_FMU_RINGS, n);
    for (i = 0; i < VFS_NV; i++)
        if (VFS_VARS[i].causality == VFS_C_PARAMETER && VFS_VARS[i].type == VFS_T_REAL &&
            !isfinite(p[i]))
            return vfs_fmu_fail(inst, "%sparameter %s: must be finite, got %s", pre,
                                VFS_VARS[i].name, vfs_fmu_num(b1, p[i]));
    for (i = 0; i < n; i++) {
        double mu = p[VFS_VR_RING_MU_MAX[i]], ratio = p[VFS_VR_RING_MU_RATIO[i]];
        double alpha = p[VFS_VR_RING_ALPHA[i]];
        int law = ps->integer[VFS_VR_RING_LAW[i]];
        if (law != 0 && law != VFS_LAW_EXP && law != VFS_LAW_PTV)
            return vfs_fmu_fail(inst, "%sparameter ring[%d].law: must be 0 (the Mokha parameters "
                                "ring[%d].mu_max/mu_ratio/alpha), %d (exponential) or %d (ptv), "
                                "got %d", pre, i + 1, i + 1, VFS_LAW_EXP, VFS_LAW_PTV, law);
        if (law != 0) continue; /* the kernel's invariants, below */
        if (!(mu >= 0 && mu <= VFS_MAX_MU))
            return vfs_fmu_fail(inst, "%sparameter ring[%d].mu_max: must be in [0, %s], got %s",
                                pre, i + 1, vfs_fmu_num(b2, VFS_MAX_MU), vfs_fmu_num(b1, mu));
        if (!(ratio > 0.0 && ratio <= 1.0))
            return vfs_fmu_fail(inst, "%sparameter ring[%d].mu_ratio: must be in (0, 1], got %s",
                                pre, i + 1, vfs_fmu_num(b1, ratio));
        if (alpha < 0)
            return vfs_fmu_fail(inst, "%sparameter ring[%d].alpha: must be >= 0 s/m, got %s", pre,
                                i + 1, vfs_fmu_num(b1, alpha));
    }
    if (!(p[VFS_VR_R] > 0 && p[VFS_VR_R] <= VFS_MAX_RADIUS_OF_CURVATURE))
        return vfs_fmu_fail(inst, "%sparameter R: must be in (0, %s] m, got %s", pre,
                            vfs_fmu_num(b2, VFS_MAX_RADIUS_OF_CURVATURE),
                            vfs_fmu_num(b1, p[VFS_VR_R]));
    if (!(p[VFS_VR_r0] > 0))
        return vfs_fmu_fail(inst, "%sparameter r0: must be > 0 m, got %s", pre,
                            vfs_fmu_num(b1, p[VFS_VR_r0]));
    if (!(p[VFS_VR_r0] < p[VFS_VR_R]))
        return vfs_fmu_fail(inst, "%sparameter r0: the pad must be smaller than the sliding "
                            "surface: must be < R = %s m, got %s", pre,
                            vfs_fmu_num(b2, p[VFS_VR_R]), vfs_fmu_num(b1, p[VFS_VR_r0]));
    for (i = 0; i < n; i++) {
        double ro = p[VFS_VR_RING_OUTER_RADIUS[i]];
        double prev = i ? p[VFS_VR_RING_OUTER_RADIUS[i - 1]] : 0.0;
        if (!(ro > prev)) {
            if (i == 0)
                return vfs_fmu_fail(inst, "%sparameter ring[1].outer_radius: must be > 0 m, got %s",
                                    pre, vfs_fmu_num(b1, ro));
            return vfs_fmu_fail(inst, "%sparameter ring[%d].outer_radius: must be > "
                                "ring[%d].outer_radius, got %s", pre, i + 1, i,
                                vfs_fmu_num(b1, ro));
        }
    }
    if (p[VFS_VR_RING_OUTER_RADIUS[n - 1]] >= p[VFS_VR_R])
        return vfs_fmu_fail(inst, "%sparameter ring[%d].outer_radius: must be < "
                            "radius_of_curvature R (%s m), got %s", pre, n,
                            vfs_fmu_num(b1, p[VFS_VR_R]),
                            vfs_fmu_num(b2, p[VFS_VR_RING_OUTER_RADIUS[n - 1]]));
    if (!(p[VFS_VR_activation_displacement] > 0))
        return vfs_fmu_fail(inst, "%sparameter activation_displacement: must be > 0 m, got %s", pre,
                            vfs_fmu_num(b1, p[VFS_VR_activation_displacement]));
    if (p[VFS_VR_activation_displacement] > p[VFS_VR_RING_OUTER_RADIUS[n - 1]])
        return vfs_fmu_fail(inst, "%sparameter activation_displacement: must be <= the outer "
                            "radius of the last ring (%s m), got %s", pre,
                            vfs_fmu_num(b2, p[VFS_VR_RING_OUTER_RADIUS[n - 1]]),
                            vfs_fmu_num(b1, p[VFS_VR_activation_displacement]));
    memset(kp, 0, sizeof *kp);
    for (i = 0; i < n; i++) {
        int law = ps->integer[VFS_VR_RING_LAW[i]], j;
        kp->radii[i] = p[VFS_VR_RING_OUTER_RADIUS[i]];
        if (law == 0) { /* Mokha's kernel form (bearing_model.friction.Mokha.kernel_form) */
            double mu = p[VFS_VR_RING_MU_MAX[i]];
            kp->law[i].kind = VFS_LAW_EXP;
            kp->law[i].p[0] = mu;
            kp->law[i].p[1] = mu * (1.0 - p[VFS_VR_RING_MU_RATIO[i]]);
            kp->law[i].p[2] = p[VFS_VR_RING_ALPHA[i]];
        } else { /* the kernel form itself */
            kp->law[i].kind = law;
            for (j = 0; j < VFS_FMU_LAW_P; j++) kp->law[i].p[j] = p[VFS_VR_RING_P[i][j]];
        }
    }
    /* bearing_model.spec.BearingSpec.k_initial: mu_1 W / d, mu_1 the first ring's mu_high */
    mu1 = ps->integer[VFS_VR_RING_LAW[0]] == 0 ? p[VFS_VR_RING_MU_MAX[0]]
                                               : vfs_law_mu_high(&kp->law[0]);
    if (!(mu1 > 0))
        return vfs_fmu_fail(inst, "%sparameter %s: first ring has zero friction: the "
                            "pre-sliding stiffness k_init = mu_1 W / d would be 0", pre,
                            ps->integer[VFS_VR_RING_LAW[0]] == 0 ? "ring[1].mu_max"
                                                                 : "ring[1].p[1]");
    kp->R = p[VFS_VR_R];
    kp->r0 = p[VFS_VR_r0];
    kp->ke = mu1 * inst->weight / p[VFS_VR_activation_displacement];
    kp->tol = 1e-10; /* BearingSpec defaults (iteration.tol, iteration.max_iter) */
    kp->max_iter = 25;
    kp->flat = 0;
    kp->n_rings = n;
    kp->vertical = VFS_VERTICAL_LOAD;
    for (i = 0, kp->n_dep = 0; i < n; i++) /* a law that depends on N (bearing_model.element) */
        if (kp->law[i].kind == VFS_LAW_PTV) kp->n_dep = 1;
    if (vfs_check_params(kp, &where) != 0) {
        if (where >= 0 && ps->integer[VFS_VR_RING_LAW[where]] != 0)
            return vfs_fmu_fail(inst, "%sparameter ring[%d].p: invalid kernel parameters of law "
                                "kind %d (the kernel's invariants: finite, mu >= 0 at every "
                                "speed, ptv switches 0..7 and thermal properties > 0)", pre,
                                where + 1, kp->law[where].kind);
        return vfs_fmu_fail(inst, "%sparameter ring[%d]: invalid kernel parameters", pre,
                            where + 1);
    }
    return VFS_OK;
}

/* The first parameter of the bearing's shape (R, r0, n_rings, ring[i].*,
 * activation_displacement) that differs from its start value, or -1. */
static int changed_shape(const vfs_inst *inst) {
    int i;
    for (i = 0; i < VFS_NV; i++) {
        if (!VFS_VARS[i].shape || VFS_VARS[i].causality != VFS_C_PARAMETER) continue;
        if (VFS_VARS[i].type == VFS_T_REAL && !(inst->real[i] == inst->start_real[i])) return i;
        if (VFS_VARS[i].type == VFS_T_INTEGER && inst->integer[i] != inst->start_int[i]) return i;
    }
    return -1;
}

/* The baked bearing's packed kernel parameters into inst->kp, ke from the nominal load
 * (bearing_model.spec.BearingSpec.k_initial: k_init, or mu_1 W / d, the same operations). */
static int use_packed(vfs_inst *inst) {
    int where;
    inst->kp = inst->pk;
    inst->kp.ke = inst->pk_k_init > 0 ? inst->pk_k_init
                                      : inst->pk_k_init_mu * inst->weight / inst->pk_k_init_d;
    if (vfs_check_params(&inst->kp, &where) != 0)
        return vfs_fmu_fail(inst, "the baked bearing's kernel parameters are invalid (ring %d) "
                            "with the nominal load W = %.17g N", where + 1, inst->weight);
    return VFS_OK;
}

/* A baked bearing whose shape parameters were changed: the FMU parameters describe Mokha rings
 * only; a ring of another kind cannot be rebuilt from them. */
static int packed_changed(vfs_inst *inst, int var) {
    if (inst->pk_tunable) return VFS_OK;
    return vfs_fmu_fail(inst, "parameter %s: the baked bearing has a friction law that the FMU "
                        "parameters ring[i].mu_max/mu_ratio/alpha (the Mokha form) cannot "
                        "describe: its packed kernel parameters (resources/%s) cannot be "
                        "changed through the FMU parameters; set %s back to its start value "
                        "or rebake", VFS_VARS[var].name, VFS_PACKED_FILE, VFS_VARS[var].name);
}

/* (Re)build the kernel parameters from the FMU parameters (or the bearing_file), keeping the
 * committed element state (fmu_src/vfs_bearing_fmu.py: _rebuild). A baked FMU whose shape
 * parameters are at their (baked) start values runs its packed kernel parameters. */
int vfs_fmu_rebuild(vfs_inst *inst) {
    char b[40], pre[1200], path[2400];
    const char *f = inst->string[VFS_VR_bearing_file];
    param_set *ps;
    int r, i;
    double hmax = inst->real[VFS_VR_max_internal_step];
    if (!(hmax > 0))
        return vfs_fmu_fail(inst, "parameter max_internal_step: must be > 0 s, got %s",
                            vfs_fmu_num(b, hmax));
    while (f != NULL && isspace((unsigned char)*f)) f++;
    if (inst->packed && (f == NULL || !*f)) {
        int var = changed_shape(inst);
        if (var < 0) {
            if (use_packed(inst)) return VFS_ERROR;
            inst->built = 1;
            inst->dirty = 0;
            return VFS_OK;
        }
        if (packed_changed(inst, var)) return VFS_ERROR;
    }
    ps = (param_set *)calloc(1, sizeof *ps);
    if (ps == NULL) return vfs_fmu_fail(inst, "out of memory");
    memcpy(ps->real, inst->real, sizeof ps->real);
    memcpy(ps->integer, inst->integer, sizeof ps->integer);
    pre[0] = 0;
    if (f != NULL && *f) {
        snprintf(pre, sizeof pre, "parameter bearing_file ('%s')", f);
        snprintf(path, sizeof path, "%s", f);
        r = read_param_file(inst, path, pre, bearing_cb, ps);
        if (r == -2 && inst->resources[0] && f[0] != '/' && f[0] != '\\' &&
            !(f[0] && f[1] == ':')) {
            snprintf(path, sizeof path, "%s/%s", inst->resources, f);
            r = read_param_file(inst, path, pre, bearing_cb, ps);
        }
        if (r == -2)
            r = vfs_fmu_fail(inst, "%s: cannot open the file (relative paths: the working directory, "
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
