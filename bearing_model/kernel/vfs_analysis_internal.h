/* Internal to the compiled time-history driver (vfs_analysis.h is its interface): the types and
 * helpers its translation units share.
 *
 *   vfs_analysis.c        the loads, records and EDPs, the sub-stepping driver (integrator.march)
 *                         and the entry points;
 *   vfs_analysis_rigid.c  the rigid mass: Newton solves and energy increments (rigid.py);
 *   vfs_analysis_stick.c  the stick model: condensed Newton and energy increments (stick.py).
 *
 * The model functions are reached through the attempt_fn / work_fn pointers the entry point
 * picks; they are hidden from the shared library's exports where the compiler can say so. */
#ifndef VFS_ANALYSIS_INTERNAL_H
#define VFS_ANALYSIS_INTERNAL_H

#include "vfs_analysis.h"

#include <math.h>
#include <string.h>

#if defined(__GNUC__) && !defined(_WIN32)
#define VFS_AN_INTERNAL __attribute__((visibility("hidden")))
#else
#define VFS_AN_INTERNAL
#endif

/* Newmark constants of a step h [s] (integrator.newmark; vfs_analysis.c: newmark). */
typedef struct {
    double c0, c1, c2;
} nm_t;

/* The ground load at the end of a (sub)step: accelerations [m/s^2], the bearing load [N] (used
 * when the job has W) and, for RIGID_XYZ, the load per unit mass (-ag_x, -ag_y, g + ag_z). */
typedef struct {
    double gx, gy, W;
    double e[3];
} load_t;

/* A converged (or last) iterate: the element response and the kinematics. Rigid: q = x y vx vy
 * ax ay w vw aw; stick: q = z[nd] v[nd] a[nd]. */
typedef struct {
    vfs_response o;
    double *q;
} state_t;

typedef struct ctx ctx_t;
typedef int (*attempt_fn)(ctx_t *c, const state_t *s, const load_t *f1, double h,
                          const nm_t *k, int level, state_t *out, int *it, double *res,
                          int *ok);
typedef void (*work_fn)(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                        const load_t *f1, double *e);
typedef void (*interp_fn)(const load_t *f0, const load_t *f1, long k, long j, load_t *out);

struct ctx {
    const vfs_job *j;
    vfs_histories *h;
    vfs_result *r;
    vfs_state committed, pending;
    double m, nb, tolF;
    int use_w, bi, nq;
    /* stick */
    int nd, iy;
    double *Mrx, *Mry, *as_, *vs, *rl, *zf, *tmp;
    double *kinv[31]; /* (c0 M + c1 C + K)^-1 of each sub-division level, when computed */
};

/* ---- the element (every model) -------------------------------------------------------------- */

static inline int vfs_an_evaluate(ctx_t *c, double ux, double uy, double vx, double vy,
                                  double W, double uz, double dt, vfs_response *o) {
    int code = vfs_trial(c->j->params, &c->committed, ux, uy, vx, vy, W, uz, dt, o, &c->pending);
    if (code != VFS_OK) {
        vfs_result *r = c->r;
        const double in[7] = {ux, uy, vx, vy, W, uz, dt}; /* the failing trial's inputs */
        r->element_code = code;
        memcpy(r->err_in, in, sizeof in);
        r->err_state = c->committed;
    }
    return code;
}

/* ---- the two-dof Newton of the bearing (rigid mass and stick model) ------------------------- */

/* The Newton step (dx, dy) = -J^-1 (rx, ry) on the bearing's two horizontal dofs, with
 * J = diag(a, a) + diag(sx, sy) nb (k + c1 c): k = dF/du and c = dF/dv the element's tangents of
 * response o, nb bearings, c1 = dv/du of the integrator; the rigid mass has a = m c0 and
 * sx = sy = 1, the stick model a = 1 and its condensed flexibilities sx, sy. */
static inline void vfs_an_newton2(const vfs_response *o, double nb, double c1, double a,
                                  double sx, double sy, double rx, double ry, double *dx,
                                  double *dy) {
    const double kxx = nb * (o->kxx + c1 * o->cxx), kxy = nb * (o->kxy + c1 * o->cxy);
    const double kyx = nb * (o->kyx + c1 * o->cyx), kyy = nb * (o->kyy + c1 * o->cyy);
    const double j11 = a + sx * kxx, j12 = sx * kxy, j21 = sy * kyx, j22 = a + sy * kyy;
    const double det = j11 * j22 - j12 * j21;
    *dx = -(j22 * rx - j12 * ry) / det;
    *dy = -(j11 * ry - j21 * rx) / det;
}

/* Backtracking on the residual (stick-slip reversals within a step): when res did not fall
 * below *res_prev (and the step is not yet below 0.05 of Newton's), halve *lam, put the trial
 * point (*x, *y) at (xp, yp) + lam (dx, dy) and return 1; else accept: *res_prev = res,
 * *lam = 1, return 0. */
static inline int vfs_an_backtrack(double res, double *res_prev, double *lam, double xp,
                                   double yp, double dx, double dy, double *x, double *y) {
    if (res >= *res_prev && *lam > 0.05) {
        *lam *= 0.5;
        *x = xp + *lam * dx;
        *y = yp + *lam * dy;
        return 1;
    }
    *res_prev = res;
    *lam = 1.0;
    return 0;
}

/* One dof whose residual g(u) increases: the Newton step u - g / J, safeguarded by the bracket
 * [lo, hi] of the residuals' signs seen so far (updated here with g at u; g_lo, g_hi the residuals
 * there): a step that leaves a closed bracket is replaced by regula falsi. */
static inline double vfs_an_safe_newton(double u, double g, double J, double *lo, double *g_lo,
                                        double *hi, double *g_hi) {
    double un;
    if (g > 0.0) {
        *hi = u;
        *g_hi = g;
    } else {
        *lo = u;
        *g_lo = g;
    }
    un = u - g / J;
    if (J > 0.0 && !(*lo < un && un < *hi) && *lo > -INFINITY && *hi < INFINITY)
        un = (*lo * *g_hi - *hi * *g_lo) / (*g_hi - *g_lo);
    return un;
}

static inline double vfs_an_load_w(const ctx_t *c, const load_t *f) {
    return c->use_w ? f->W : c->j->weight;
}

/* Python's max(a, b) */
static inline double vfs_an_pymax(double a, double b) { return b > a ? b : a; }

/* ---- the models: one Newton attempt of a (sub)step, its energy increments ------------------ */

/* vfs_analysis_rigid.c */
VFS_AN_INTERNAL int vfs_an_attempt_x(ctx_t *c, const state_t *s, const load_t *f1, double h,
                                     const nm_t *k, int level, state_t *out, int *iters,
                                     double *resid, int *ok);
VFS_AN_INTERNAL int vfs_an_attempt_xy(ctx_t *c, const state_t *s, const load_t *f1, double h,
                                      const nm_t *k, int level, state_t *out, int *iters,
                                      double *resid, int *ok);
VFS_AN_INTERNAL int vfs_an_attempt_xyz(ctx_t *c, const state_t *s, const load_t *f1, double h,
                                       const nm_t *k, int level, state_t *out, int *iters,
                                       double *resid, int *ok);
VFS_AN_INTERNAL void vfs_an_work_x(ctx_t *c, const state_t *s0, const state_t *s1,
                                   const load_t *f0, const load_t *f1, double *e);
VFS_AN_INTERNAL void vfs_an_work_xy(ctx_t *c, const state_t *s0, const state_t *s1,
                                    const load_t *f0, const load_t *f1, double *e);
VFS_AN_INTERNAL void vfs_an_work_xyz(ctx_t *c, const state_t *s0, const state_t *s1,
                                     const load_t *f0, const load_t *f1, double *e);
/* vfs_analysis_stick.c */
VFS_AN_INTERNAL int vfs_an_attempt_stick(ctx_t *c, const state_t *s, const load_t *f1, double h,
                                         const nm_t *k, int level, state_t *out, int *iters,
                                         double *resid, int *ok);
VFS_AN_INTERNAL void vfs_an_work_stick(ctx_t *c, const state_t *s0, const state_t *s1,
                                       const load_t *f0, const load_t *f1, double *e);

#endif /* VFS_ANALYSIS_INTERNAL_H */
