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
        r->element_code = code;
        r->err_in[0] = ux;
        r->err_in[1] = uy;
        r->err_in[2] = vx;
        r->err_in[3] = vy;
        r->err_in[4] = W;
        r->err_in[5] = uz;
        r->err_in[6] = dt;
        r->err_state = c->committed;
    }
    return code;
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
