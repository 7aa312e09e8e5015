/* Time-history analysis in plain C99 around the element kernel (vfs_element.h): the compiled
 * copy of bearing_model.analysis (rigid.py, stick.py, integrator.py), which stays the reference.
 *
 * Newmark constant average acceleration (gamma 1/2, beta 1/4) in displacements relative to the
 * ground; Newton on the consistent tangent of vfs_trial (the element is called, never copied)
 * with the reference's convergence rules (force residual <= tol_force), start and safeguards
 * (bracket + regula falsi in 1-D, backtracking in 2-D); a step whose Newton iteration fails is
 * retried as 2, 4, ... 2^max_sub sub-steps (ground motion interpolated linearly), counted; when
 * even the finest fails, on_failure raises (VFS_AN_ERR_CONVERGENCE) or accepts the full step's
 * last iterate (counted). The element gets the (sub)step size as its dt and its full state
 * (vfs_state, law[] included) is committed, saved and restored as a plain value.
 *
 * Models (vfs_job.model):
 *   VFS_MODEL_RIGID_X / _XY: a rigid mass on nb identical bearings, load-controlled vertical
 *     (W per sample or the nominal load);
 *   VFS_MODEL_RIGID_XYZ: the same with the vertical dof of the mass on displacement-controlled
 *     bearings (3x3 Newton with the coupling terms), from static equilibrium;
 *   VFS_MODEL_STICK: a shear building (nd dofs: L levels in x, then L in y when bi) on nb
 *     bearings, Newton condensed onto the bearing dofs with the inverse step matrices given.
 *
 * No Python, no global state: re-entrant, so threads may run analyses in parallel (ctypes
 * releases the GIL around each call). The stick model allocates its work vectors and the inverse
 * step matrices it needs with malloc.
 * Units: SI (m, s, kg, N, J); forces are the bearing's resisting force, W compression positive.
 * ABI: mirrored by ctypes structures in bearing_model/analysis/compiled.py; change
 * VFS_ANALYSIS_ABI_VERSION with any layout change. */
#ifndef VFS_ANALYSIS_H
#define VFS_ANALYSIS_H

#include "vfs_element.h"

#ifdef __cplusplus
extern "C" {
#endif

#define VFS_ANALYSIS_ABI_VERSION 2

#define VFS_MODEL_RIGID_X 1
#define VFS_MODEL_RIGID_XY 2
#define VFS_MODEL_RIGID_XYZ 3
#define VFS_MODEL_STICK 4

/* Return codes (vfs_result.code). */
#define VFS_AN_OK 0
#define VFS_AN_ERR_ELEMENT 1     /* vfs_trial failed: element_code, err_in, err_state */
#define VFS_AN_ERR_CONVERGENCE 2 /* Newton failed at the finest sub-step (on_failure = 0) */
#define VFS_AN_ERR_INPUT 3       /* invalid job (err_step: which check; see vfs_analysis.c) */
#define VFS_AN_ERR_MEMORY 4      /* malloc failed (stick model) */
#define VFS_AN_ERR_SINGULAR 5    /* STICK: c0 M + c1 C + K singular at sub-division level err_step */

typedef struct {
    const vfs_params *params; /* one bearing (all nb are identical) */
    vfs_state state0;         /* its committed state at the start */
    int model;                /* VFS_MODEL_* */
    int nb;                   /* identical bearings */
    int bi;                   /* STICK: 1 with the y dofs (RIGID_XY/XYZ are bi-directional) */
    int max_iter;             /* Newton iterations per (sub)step */
    int max_sub;              /* sub-division levels (sub-steps of dt / 2^level) */
    int on_failure;           /* 0: stop with VFS_AN_ERR_CONVERGENCE, 1: accept and count */
    int nd;                   /* STICK: dofs */
    int L;                    /* STICK: levels per direction (dof of base y = L) */
    long n;                   /* samples (n - 1 steps) */
    double dt;                /* sample interval [s] */
    double mass;              /* rigid mass [kg] (RIGID_*) */
    double tol_force;         /* Newton tolerance on the force residual [N] */
    double weight;            /* nominal load of one bearing [N] (W NULL) */
    double gravity;           /* RIGID_XYZ: acceleration of gravity [m/s^2] (the caller's G) */
    const double *agx;        /* ground acceleration x [m/s^2], n */
    const double *agy;        /* ground acceleration y [m/s^2], n, or NULL (0) */
    const double *W;          /* load of one bearing [N], n, or NULL (the nominal load) */
    const double *agz;        /* RIGID_XYZ: vertical ground acceleration [m/s^2], or NULL */
    const double *mdiag;      /* STICK: dof masses [kg], nd */
    const double *K;          /* STICK: stiffness [N/m], nd x nd row-major */
    const double *C;          /* STICK: damping [N s/m], nd x nd */
    const double *Kinv;       /* STICK: (max_sub + 1) x nd x nd, (c0 M + c1 C + K)^-1 at dt/2^l,
                                 or NULL: each level inverted here when first needed */
    /* A record analysed in chunks (issue 31): the next chunk's first sample is the previous
     * chunk's last, and the run resumes from where that one ended (q_end, o_end, e_end of its
     * result, state0 = its state) instead of starting at rest; the results are those of one
     * run over the whole record, bit for bit. */
    const double *q0;         /* the kinematics at sample 0 (9 rigid, 3 nd stick), or NULL: at rest */
    vfs_response o0;          /* with q0: the element's response at sample 0 */
    double e0[3];             /* with q0: E_input, E_bearing, E_damping at sample 0 [J] */
    long step0;               /* steps of the record before sample 0 (err_step and err_t count them) */
    double *q_end;            /* where the kinematics of the last sample go (as q0), or NULL */
} vfs_job;

/* Histories of the n samples; a NULL pointer is not recorded. */
typedef struct {
    double *ux, *uy, *vx, *vy, *ax, *ay; /* base/mass relative to the ground [m, m/s, m/s^2] */
    double *Fx, *Fy, *N, *mu;            /* one bearing [N], [-] */
    double *E_input, *E_bearing, *E_damping; /* running totals [J] */
    double *uz, *vz, *W;                 /* RIGID_XYZ: compression [m], [m/s], load [N] */
    double *Z, *V, *A;                   /* STICK: n x nd dofs (row-major) */
} vfs_histories;

typedef struct {
    int code;                 /* VFS_AN_* */
    int element_code;         /* VFS_ERR_* of the failed trial (VFS_AN_ERR_ELEMENT) */
    int max_level;            /* deepest sub-division level used */
    int err_iterations;       /* Newton iterations of the failed step (CONVERGENCE) */
    long newton_iterations;   /* element evaluations in Newton, all (sub)steps */
    long subdivided_steps;
    long unconverged_steps;
    long err_step;            /* 1-based step that failed (0: the initial state) */
    long peak_index;          /* sample of the peak |u| (first) */
    double err_t;             /* time of the failed step's end [s] */
    double err_residual;      /* its last residual [N] */
    double err_in[7];         /* ux uy vx vy W uz dt of the failed trial */
    vfs_state err_state;      /* the committed state the failed trial started from */
    vfs_state state;          /* the last committed state */
    /* EDPs of the recorded samples (as bearing_model.analysis.run._edps) */
    double peak_displacement; /* max hypot(ux, uy) [m] */
    double peak_x, peak_y;    /* max |ux|, max |uy| [m] */
    double residual_x, residual_y; /* last sample [m] */
    double peak_base_shear;   /* max hypot(nb Fx, nb Fy) [N] */
    double min_normal_force;  /* [N] */
    double peak_acceleration; /* rigid mass: max hypot(ax + ag_x, ay + ag_y) [m/s^2] (absolute) */
    int uplift;               /* some N <= 0 */
    int pad_;
    double max_abs_input;     /* max |E_input| [J] */
    double max_abs_residual;  /* max |E_input - E_kinetic - E_damping - E_strain - E_bearing| */
    double E_input, E_bearing, E_damping, E_kinetic, E_strain; /* at the last sample [J] */
    vfs_response o_end;       /* the element's response at the last sample (resuming: o0) */
    double e_end[3];          /* E_input, E_bearing, E_damping at the last sample (e0) [J] */
} vfs_result;

/* One analysis; `h` may be NULL (EDPs and statistics only). Returns result->code. */
int vfs_analysis(const vfs_job *job, vfs_histories *h, vfs_result *result);

/* Many analyses, one after the other, EDPs and statistics only (no histories); each result
 * carries its own code. Returns the number of jobs that did not end with VFS_AN_OK. */
long vfs_analysis_batch(long n_jobs, const vfs_job *jobs, vfs_result *results);

/* ABI facts: 0 VFS_ANALYSIS_ABI_VERSION, 1 sizeof(vfs_job), 2 sizeof(vfs_histories),
 * 3 sizeof(vfs_result), 4 VFS_ABI_VERSION (the element's); else -1. */
long vfs_analysis_abi(int what);

#ifdef __cplusplus
}
#endif
#endif /* VFS_ANALYSIS_H */
