/* The native FMU's core (see vfs_fmu.h): messages, instances, stepping and variable access;
 * the parameters are vfs_fmu_params.c, the FMU states vfs_fmu_state.c (vfs_fmu_internal.h).
 * The element is the kernel vfs_trial; everything here and in vfs_fmu_params.c mirrors fmu_src/vfs_bearing_fmu.py (parameters, validation order and messages, the
 * sub-stepping path, the nominal load at initialization), so that the native FMUs and the
 * pythonfmu FMU are one model. */
#include "vfs_fmu_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef VFS_FMU_EMPTY
#define VFS_FMU_EMPTY 0 /* 1: doStep computes nothing (the benchmark's floor FMU) */
#endif

/* ---- messages -------------------------------------------------------------------------- */

/* A number as Python's repr would show it, near enough: nan, inf, -inf or the shortest %g
 * that reads back to the same double. */
const char *vfs_fmu_num(char *buf, double v) {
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

/* ---- instances ------------------------------------------------------------------------- */

vfs_inst *vfs_lookup(const void *handle) {
    vfs_inst *inst = (vfs_inst *)vfs_reg_get(handle, VFS_KIND_INST);
    return inst != NULL && inst->magic == INST_MAGIC ? inst : NULL;
}

static void destroy(vfs_inst *inst) {
    int i;
    void *ctx;
    vfs_fmu_free_states(inst);
    for (i = 0; i < VFS_NV; i++) {
        free(inst->string[i]);
        free(inst->start_string[i]);
    }
    ctx = inst->ctx;
    KILL(inst);
    free(inst);
    free(ctx); /* the glue's host block: the instance's since vfs_new */
}

void vfs_release(const void *handle) {
    vfs_inst *inst = (vfs_inst *)vfs_reg_take(handle, VFS_KIND_INST);
    if (inst != NULL) destroy(inst);
}

int vfs_check_arrays(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n,
                     const void *values) {
    if (n > VFS_MAX_NVR)
        return vfs_error(inst, fn, "nValueReferences = %lu: more than the %lu value references "
                         "a call may pass (%d variables, repeated references allowed)",
                         (unsigned long)n, (unsigned long)VFS_MAX_NVR, VFS_NV + 1);
    if (n > 0 && vr == NULL)
        return vfs_error(inst, fn, "NULL valueReferences (vr) with nValueReferences = %lu",
                         (unsigned long)n);
    if (n > 0 && values == NULL)
        return vfs_error(inst, fn, "NULL values with nValueReferences = %lu", (unsigned long)n);
    return VFS_OK;
}

static void apply_starts(vfs_inst *inst) {
    int i;
    for (i = 0; i < VFS_NV; i++) {
        inst->real[i] = inst->start_real[i];
        inst->integer[i] = inst->start_int[i];
        inst->boolean[i] = 0;
        if (VFS_VARS[i].type == VFS_T_STRING) {
            free(inst->string[i]);
            inst->string[i] = vfs_fmu_dup(inst->start_string[i]);
        }
    }
    inst->mode = VFS_MODE_INSTANTIATED;
    inst->built = 0;
    inst->dirty = 1;
    inst->weight = inst->real[VFS_VR_W];
    memset(inst->prev, 0, sizeof inst->prev);
    memset(inst->has_der, 0, sizeof inst->has_der);
    memset(&inst->st, 0, sizeof inst->st);
    memset(&inst->kp, 0, sizeof inst->kp);
    inst->time = 0.0;
}

void *vfs_new(int fmi_version, const char *name, const char *token, const char *resources,
              int resources_is_uri, vfs_log_fn log, void *ctx, int logging_on,
              const char *refused) {
    char path[2200], want[128];
    int i, r, missing = 0;
    void *handle;
    vfs_inst *inst = refused ? NULL : (vfs_inst *)calloc(1, sizeof *inst);
    if (inst == NULL) {
        if (log != NULL) log(ctx, VFS_ERROR, "logStatusError", refused ? refused : "out of memory");
        free(ctx);
        return NULL;
    }
    inst->magic = INST_MAGIC;
    inst->fmi_version = fmi_version;
    inst->log = log;
    inst->ctx = ctx;
    inst->logging = logging_on;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "");
    for (i = 0; i < VFS_NV; i++) {
        inst->start_real[i] = VFS_VARS[i].start;
        inst->start_int[i] = (int)VFS_VARS[i].start;
        if (VFS_VARS[i].type == VFS_T_STRING)
            inst->start_string[i] = vfs_fmu_dup(VFS_VARS[i].string);
    }
    snprintf(want, sizeof want, "%s", VFS_TOKEN);
    if (resources != NULL && resources[0]) {
        if (vfs_fmu_resources_dir(resources, resources_is_uri, inst->resources,
                                  sizeof inst->resources) != 0) {
            missing = 1;
        } else {
            snprintf(path, sizeof path, "%s/%s", inst->resources, PARAM_FILE);
            r = vfs_fmu_read_starts(inst, path, want);
            if (r <= 0) { /* a baked bearing's packed kernel parameters (fmu_src/packed.py) */
                snprintf(path, sizeof path, "%s/%s", inst->resources, VFS_PACKED_FILE);
                r = vfs_fmu_read_packed(inst, path);
            }
            if (r > 0) {
                destroy(inst);
                return NULL;
            }
        }
    }
    if (missing && !(token != NULL && strcmp(token, VFS_TOKEN) == 0)) {
        /* a baked FMU's parameters are in its resources: never run without them */
        vfs_fmu_fail(inst, "instantiate: the FMU's resources folder '%s' (resource location "
                     "'%s') does not exist or is not a directory", inst->resources, resources);
        destroy(inst);
        return NULL;
    }
    if (token != NULL && token[0] && strcmp(token, want) != 0) {
        vfs_fmu_fail(inst, "instantiate: token/GUID '%s' does not match this FMU's '%s' (a "
                     "modelDescription.xml of another build)", token, want);
        destroy(inst);
        return NULL;
    }
    if (missing) inst->resources[0] = 0; /* the plain build: runs on its table's starts */
    apply_starts(inst);
    handle = vfs_reg_add(inst, VFS_KIND_INST, NULL);
    if (handle == NULL) {
        vfs_fmu_fail(inst, "instantiate: out of memory");
        destroy(inst);
    }
    return handle;
}

void vfs_set_logging(vfs_inst *inst, int on) { inst->logging = on; }

int vfs_reset(vfs_inst *inst) {
    apply_starts(inst);
    return VFS_OK;
}

int vfs_set_start_time(vfs_inst *inst, const char *fn, double t) {
    if (vfs_allowed(inst, fn, VFS_MODE_INSTANTIATED)) return VFS_ERROR;
    if (!isfinite(t)) {
        char b[40];
        return vfs_error(inst, fn, "start time %s is not finite", vfs_fmu_num(b, t));
    }
    inst->time = t;
    return VFS_OK;
}

int vfs_enter_init_at(vfs_inst *inst, const char *fn, double t) {
    return vfs_set_start_time(inst, fn, t) ? VFS_ERROR : vfs_enter_init(inst);
}

/* ---- stepping ---------------------------------------------------------------------------- */

static int kernel_error(vfs_inst *inst, int code, const vfs_response *o) {
    char b1[40], b2[40];
    switch (code) {
    case VFS_ERR_GEOMETRY:
        return vfs_fmu_fail(inst, "element: |u| = %.6g m >= R = %.6g m: slider outside the sliding "
                            "surface", o->err_value, inst->kp.R);
    case VFS_ERR_STIFFNESS:
        return vfs_fmu_fail(inst, "element: k_init: pre-sliding stiffness %.6g N/m must exceed N/R "
                            "= %.6g N/m", inst->kp.ke, o->err_value);
    case VFS_ERR_CONVERGENCE:
        return vfs_fmu_fail(inst, "element: normal force (Eq. 2.29) did not converge in %d "
                            "iterations (residual %s)", o->iterations,
                            vfs_fmu_num(b1, o->err_value));
    case VFS_ERR_INPUT_U:
    case VFS_ERR_INPUT_W:
        return vfs_fmu_fail(inst, "element: non-finite trial input");
    default:
        return vfs_fmu_fail(inst, "element: invalid kernel parameters (code %d, value %s)%s", code,
                            vfs_fmu_num(b2, o->err_value), "");
    }
}

static const unsigned IN_VRS[NIN] = {VFS_VR_ux, VFS_VR_uy, VFS_VR_vx, VFS_VR_vy, VFS_VR_W};

/* The sliding surface's temperature [degC] of the `temperature` output: temperature0 plus the
 * rise in the law state for a bearing with a VFS_LAW_PTV ring (bearing_model.element
 * State.temperature), else 20 (no frictional heating: the pythonfmu slave's value). */
static double surface_temperature(const vfs_params *kp, const vfs_state *st) {
    int k;
    for (k = 0; k < kp->n_rings; k++)
        if (kp->law[k].kind == VFS_LAW_PTV) return kp->law[k].p[6] + st->law[0];
    return 20.0;
}

/* The inputs at t + h (docs/fmu.md, "Step semantics"; fmu_src/vfs_bearing_fmu.py _target): the
 * inputs set (the values at t), held, or extrapolated linearly over h with the derivatives set
 * for this step (fmi2SetRealInputDerivatives). A step (h > 0) consumes the derivatives. */
static int step_target(vfs_inst *inst, double h, double tg[NIN]) {
    int k;
    char b[40];
    for (k = 0; k < NIN; k++) tg[k] = inst->real[IN_VRS[k]];
    for (k = 0; k < NIN; k++)
        if (!isfinite(tg[k]))
            return vfs_fmu_fail(inst, "input %s is %s: not a finite number",
                                VFS_VARS[IN_VRS[k]].name, vfs_fmu_num(b, tg[k]));
    for (k = 0; k < NIN; k++)
        if (inst->has_der[k]) tg[k] += h * inst->der[k];
    if (h > 0) memset(inst->has_der, 0, sizeof inst->has_der);
    return VFS_OK;
}

/* Travel from the inputs reached last to the step's target (step_target) in ceil(h /
 * max_internal_step) equal sub-steps (the kernel's vfs_advance, as the pythonfmu FMU's
 * VFSBearing.advance), committing the element state only when all succeed (an error changes
 * nothing). */
static int advance(vfs_inst *inst, double h) {
    double tg[NIN], hmax, q;
    vfs_state s;
    vfs_response r;
    long n = 1, sub = 0;
    int code = 0;
    char b[40], b2[40];
    if (inst->dirty || !inst->built) {
        if (vfs_fmu_rebuild(inst)) return VFS_ERROR;
    }
    if (step_target(inst, h, tg)) return VFS_ERROR;
    hmax = inst->real[VFS_VR_max_internal_step];
    if (!(h >= 0.0 && h <= hmax)) {
        if (!(h >= 0 && isfinite(h)))
            return vfs_fmu_fail(inst, "communication step size %s is not >= 0", vfs_fmu_num(b, h));
        q = ceil(h / hmax - 1e-9);
        if (q > VFS_MAX_SUBSTEPS)
            return vfs_fmu_fail(inst, "parameter max_internal_step: a step of h = %s s needs %.0f "
                                "sub-steps of at most %s s, more than the %d allowed per doStep",
                                vfs_fmu_num(b, h), q, vfs_fmu_num(b2, hmax), VFS_MAX_SUBSTEPS);
        n = (long)q;
    }
    s = inst->st;
#if VFS_FMU_EMPTY
    (void)sub;
    (void)code;
    memset(&r, 0, sizeof r);
#else
    code = vfs_advance(&inst->kp, &s, inst->prev, tg, h, n, &r, &sub);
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
            return vfs_fmu_fail(inst, "input %s is %s: not a finite number",
                                VFS_VARS[IN_VRS[k]].name, vfs_fmu_num(b, inst->real[IN_VRS[k]]));
    if (!(w > 0))
        return vfs_fmu_fail(inst, "input W: the nominal vertical load at initialization must be > "
                            "0 N, got %s", vfs_fmu_num(b, w));
    if (w > VFS_MAX_LOAD)
        return vfs_fmu_fail(inst, "input W: the nominal vertical load must be <= %.17g N, got %s",
                            (double)VFS_MAX_LOAD, vfs_fmu_num(b, w));
    inst->weight = w;
    inst->built = 0;
    memset(&inst->st, 0, sizeof inst->st);
    if (inst->packed) memcpy(inst->st.law, inst->pk_law0, sizeof inst->st.law);
    if (vfs_fmu_rebuild(inst)) return VFS_ERROR;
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
                         vfs_fmu_num(b1, h));
    tol = 1e-9 * (fabs(inst->time) > 1.0 ? fabs(inst->time) : 1.0);
    if (!isfinite(t) || t < inst->time - tol)
        return vfs_error(inst, "doStep", "communication point t = %s is before the FMU's time "
                         "%s (time going backwards: restore an FMU state to go back)",
                         vfs_fmu_num(b1, t), vfs_fmu_num(b2, inst->time));
    if (!isfinite(t + h))
        return vfs_error(inst, "doStep", "communication point t + h = %s + %s is not finite",
                         vfs_fmu_num(b1, t), vfs_fmu_num(b2, h));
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

/* by VFS_T_* */
static const char *const TYPE_NAMES[] = {"Real (Float64)", "Integer (Int32)", "Boolean", "String"};
#define type_name(t) TYPE_NAMES[(t) >= VFS_T_REAL && (t) <= VFS_T_STRING ? (t) : VFS_T_STRING]

static int check_vr(vfs_inst *inst, const char *fn, unsigned vr, int type) {
    if (vr >= VFS_NV)
        return vfs_error(inst, fn, "unknown value reference %u", vr);
    if (VFS_VARS[vr].type != type)
        return vfs_error(inst, fn, "variable %s (value reference %u) is a %s, not a %s",
                         VFS_VARS[vr].name, vr, type_name(VFS_VARS[vr].type), type_name(type));
    return VFS_OK;
}

static int check_get(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n, int type,
                     const void *v) {
    size_t i;
    if (vfs_check_arrays(inst, fn, vr, n, v)) return VFS_ERROR;
    if (vfs_allowed(inst, fn, VFS_MODE_GET)) return VFS_ERROR;
    for (i = 0; i < n; i++)
        if (check_vr(inst, fn, vr[i], type)) return VFS_ERROR;
    return VFS_OK;
}

/* Outputs can never be set; in step mode only inputs and (tunable) parameters. */
static int check_set(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n, int type,
                     const void *v) {
    size_t i;
    if (vfs_check_arrays(inst, fn, vr, n, v)) return VFS_ERROR;
    if (vfs_allowed(inst, fn, VFS_MODE_INSTANTIATED | VFS_MODE_INIT | VFS_MODE_STEP))
        return VFS_ERROR;
    for (i = 0; i < n; i++) {
        if (check_vr(inst, fn, vr[i], type)) return VFS_ERROR;
        if (VFS_VARS[vr[i]].causality == VFS_C_OUTPUT)
            return vfs_error(inst, fn, "variable %s is an output: it cannot be set",
                             VFS_VARS[vr[i]].name);
    }
    return VFS_OK;
}

/* Copy n variables of one type into v: the one getter of every type. `size`: a Boolean
 * element's bytes (sizeof(int), fmi2Boolean, or sizeof(bool), fmi3Boolean). */
static int get_values(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n, int type,
                      void *v, size_t size) {
    size_t i;
    if (check_get(inst, fn, vr, n, type, v)) return VFS_ERROR;
    for (i = 0; i < n; i++) {
        const unsigned k = vr[i];
        switch (type) {
        case VFS_T_REAL: ((double *)v)[i] = inst->real[k]; break;
        case VFS_T_INTEGER: ((int *)v)[i] = inst->integer[k]; break;
        case VFS_T_BOOLEAN:
            if (size == sizeof(bool)) ((bool *)v)[i] = inst->boolean[k] != 0;
            else ((int *)v)[i] = inst->boolean[k];
            break;
        default: ((const char **)v)[i] = inst->string[k] ? inst->string[k] : "";
        }
    }
    return VFS_OK;
}

/* Store n variables of one type from v, all checked first (a refused call sets nothing): the one
 * setter of every type. A changed parameter (any Integer, any String) marks the instance
 * dirty: the kernel's parameters are compiled again before the next step. Booleans are never
 * stored (the only one is the output `sliding`, refused by check_set). */
static int set_values(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n, int type,
                      const void *v) {
    size_t i;
    if (check_set(inst, fn, vr, n, type, v)) return VFS_ERROR;
    for (i = 0; i < n; i++) {
        const unsigned k = vr[i];
        if (type == VFS_T_REAL) {
            const double x = ((const double *)v)[i];
            if (VFS_VARS[k].causality == VFS_C_PARAMETER && !(inst->real[k] == x))
                inst->dirty = 1;
            inst->real[k] = x;
        } else if (type == VFS_T_INTEGER) {
            const int x = ((const int *)v)[i];
            if (inst->integer[k] != x) inst->dirty = 1;
            inst->integer[k] = x;
        } else if (type == VFS_T_STRING) {
            char *x = vfs_fmu_dup(((const char *const *)v)[i]);
            if (x == NULL) return vfs_error(inst, fn, "out of memory");
            if (strcmp(x, inst->string[k] ? inst->string[k] : "") != 0) inst->dirty = 1;
            free(inst->string[k]);
            inst->string[k] = x;
        }
    }
    return VFS_OK;
}

int vfs_get_real(vfs_inst *inst, const unsigned *vr, size_t n, double *v) {
    return get_values(inst, "getReal", vr, n, VFS_T_REAL, v, sizeof *v);
}
int vfs_set_real(vfs_inst *inst, const unsigned *vr, size_t n, const double *v) {
    return set_values(inst, "setReal", vr, n, VFS_T_REAL, v);
}
int vfs_get_int(vfs_inst *inst, const unsigned *vr, size_t n, int *v) {
    return get_values(inst, "getInteger", vr, n, VFS_T_INTEGER, v, sizeof *v);
}
int vfs_set_int(vfs_inst *inst, const unsigned *vr, size_t n, const int *v) {
    return set_values(inst, "setInteger", vr, n, VFS_T_INTEGER, v);
}
int vfs_get_bool(vfs_inst *inst, const unsigned *vr, size_t n, void *v, size_t size) {
    return get_values(inst, "getBoolean", vr, n, VFS_T_BOOLEAN, v, size);
}
int vfs_set_bool(vfs_inst *inst, const unsigned *vr, size_t n, const void *v) {
    return set_values(inst, "setBoolean", vr, n, VFS_T_BOOLEAN, v);
}
int vfs_get_string(vfs_inst *inst, const unsigned *vr, size_t n, const char **v) {
    return get_values(inst, "getString", vr, n, VFS_T_STRING, v, sizeof *v);
}
int vfs_set_string(vfs_inst *inst, const unsigned *vr, size_t n, const char *const *v) {
    return set_values(inst, "setString", vr, n, VFS_T_STRING, v);
}

int vfs_set_input_derivatives(vfs_inst *inst, const unsigned *vr, size_t n, const int *order,
                              const double *v) {
    static const char fn[] = "fmi2SetRealInputDerivatives";
    size_t i;
    int k;
    char b[40];
    if (vfs_check_arrays(inst, fn, vr, n, v)) return VFS_ERROR;
    if (n > 0 && order == NULL)
        return vfs_error(inst, fn, "NULL order with nValueReferences = %lu", (unsigned long)n);
    if (vfs_allowed(inst, fn, VFS_MODE_INSTANTIATED | VFS_MODE_INIT | VFS_MODE_STEP))
        return VFS_ERROR;
    for (i = 0; i < n; i++) { /* all checked first: an error sets nothing */
        if (vr[i] >= VFS_NV) return vfs_error(inst, fn, "unknown value reference %u", vr[i]);
        for (k = 0; k < NIN && IN_VRS[k] != vr[i]; k++) {}
        if (k == NIN)
            return vfs_error(inst, fn, "variable %s (value reference %u) is not a continuous Real "
                             "input: derivatives can be set for ux, uy, vx, vy, W only",
                             VFS_VARS[vr[i]].name, vr[i]);
        if (order[i] != 1)
            return vfs_error(inst, fn, "order %d of value reference %u: only first derivatives "
                             "(order 1) are accepted: the FMU extrapolates its inputs linearly "
                             "across a step", order[i], vr[i]);
        if (!isfinite(v[i]))
            return vfs_error(inst, fn, "the derivative of %s is %s: not a finite number",
                             VFS_VARS[vr[i]].name, vfs_fmu_num(b, v[i]));
    }
    for (i = 0; i < n; i++) {
        for (k = 0; k < NIN && IN_VRS[k] != vr[i]; k++) {}
        inst->der[k] = v[i];
        inst->has_der[k] = 1;
    }
    return VFS_OK;
}

int vfs_no_such_type(vfs_inst *inst, const char *fn, const unsigned *vr, size_t n) {
    if (n == 0) return VFS_OK;
    if (n > VFS_MAX_NVR || vr == NULL) return vfs_check_arrays(inst, fn, vr, n, vr);
    if (vr != NULL && vr[0] < VFS_NV)
        return vfs_error(inst, fn, "variable %s (value reference %u) is a %s", VFS_VARS[vr[0]].name,
                         vr[0], type_name(VFS_VARS[vr[0]].type));
    return vfs_error(inst, fn, "the FMU has no variable of this type (value reference %u)",
                     vr ? vr[0] : 0u);
}
