/* The VFS bearing element in plain C99: the single compiled copy of bearing_model.element.trial.
 *
 * No Python, no allocation, no global state: every function is pure and re-entrant, so one
 * copy serves the Python extension (bearing_model._fastcore, loaded with ctypes by
 * bearing_model/fast.py), a native FMU and a compiled time-history driver. Build with any C99
 * compiler, e.g. `cc -std=c99 -O2 -c vfs_element.c` (link with -lm). Do not let the compiler
 * contract a*b+c into fused multiply-adds (gcc: -ffp-contract=off, the default in -std=c99; no
 * -ffast-math): the kernel then reproduces the Python reference to ~1e-15 relative, and to the
 * last bit on the same C library when compiled with -DVFS_EXACT_HYPOT (exp, atan2 and sqrt come
 * from libm; that hypot is computed here as Python's math.hypot computes it).
 *
 * Conventions (SI): displacements u [m] and velocities v [m/s] of the slider relative to the
 * sliding surface; forces [N] are the bearing's resisting force; the vertical load W [N] is
 * positive in compression; N [N] is the force normal to the sliding surface (Eq. 2.29).
 *
 * ABI: the structs below are mirrored field by field by ctypes.Structure classes in
 * bearing_model/fast.py; vfs_abi() reports their sizes and the limits so that the binding refuses
 * a library built from another version of this header. Change VFS_ABI_VERSION with any layout
 * change. */
#ifndef VFS_ELEMENT_H
#define VFS_ELEMENT_H

#ifdef __cplusplus
extern "C" {
#endif

#define VFS_ABI_VERSION 4

#define VFS_MAX_RINGS 64      /* rings per bearing */
#define VFS_LAW_PARAM_MAX 12  /* parameters of one ring's friction law */
#define VFS_LAW_STATE_MAX 16  /* per-bearing friction-law state (e.g. temperature, heat history) */

/* Return codes of vfs_trial / vfs_history. On an error `err_value` says what for the message. */
#define VFS_OK 0
#define VFS_ERR_GEOMETRY 1    /* |u| >= R; err_value = |u| [m] */
#define VFS_ERR_CONVERGENCE 2 /* Eq. 2.29 not converged in max_iter; err_value = |res|/W */
#define VFS_ERR_STIFFNESS 3   /* k_init <= N/R; err_value = N/R_x [N/m] */
#define VFS_ERR_INPUT_U 4     /* non-finite ux, uy, vx or vy; err_value = NaN */
#define VFS_ERR_INPUT_W 5     /* non-finite W (load-controlled); err_value = W */
#define VFS_ERR_INPUT_UZ 6    /* non-finite uz (displacement-controlled); err_value = uz */
#define VFS_ERR_PARAMS 7      /* invalid parameters; err_value = ring index, or -1 */

/* Friction law kinds (bearing_model.friction: each law's kernel_form() names one) and the
 * numbers the laws share with Python: generated into vfs_laws.h from bearing_model/friction.py.
 * VFS_LAW_EXP: mu = p[0] - p[1] exp(-p[2] v): Coulomb (p[1] = 0), Mokha, VelDependent.
 * VFS_LAW_PTV: mu = mu_ref k_p k_T k_v (Kumar et al. 2015, bearing_model.friction.PTV): p =
 * {mu_ref, p_ref [Pa], rate [s/m], switches (VFS_PTV_PRESSURE + VFS_PTV_TEMPERATURE +
 * VFS_PTV_VELOCITY), diffusivity [m^2/s], conductivity [W/(m K)], temperature0 [degC]}. Depends
 * on N (the contact pressure N/(pi r0^2)); a bearing with a ring of this kind keeps its surface
 * temperature in vfs_state.law: law[0] = rise over temperature0 [K], law[1..VFS_HEAT_MODES] the
 * heat-history modes [K]. */
#include "vfs_laws.h"

/* Vertical behaviour. */
#define VFS_VERTICAL_LOAD 0         /* W given */
#define VFS_VERTICAL_DISPLACEMENT 1 /* W = k uz_total (Eq. 2.30-2.32), k = kc or kt */

typedef struct {
    int kind;                     /* VFS_LAW_* */
    int pad_;                     /* explicit padding (keep 0) */
    double p[VFS_LAW_PARAM_MAX];  /* parameters, meaning by kind */
} vfs_law;

typedef struct {
    double R;                       /* radius of curvature [m] (ignored when flat) */
    double r0;                      /* pad radius [m] */
    double ke;                      /* pre-sliding stiffness k_init [N/m] */
    double kc;                      /* vertical compression stiffness [N/m] */
    double kt;                      /* vertical tension stiffness [N/m] */
    double tol;                     /* Newton tolerance on N, relative to W [-] */
    int flat;                       /* 1: flat sliding surface (R infinite) */
    int n_rings;                    /* 1..VFS_MAX_RINGS */
    int vertical;                   /* VFS_VERTICAL_* */
    int max_iter;                   /* Newton iterations on N */
    int n_dep;                      /* 1: re-evaluate friction in every Newton iteration (a law
                                       depends on N); laws of an N-dependent kind force it */
    int pad_;                       /* explicit padding (keep 0) */
    double radii[VFS_MAX_RINGS];    /* outer radius of each ring [m], increasing */
    vfs_law law[VFS_MAX_RINGS];     /* friction law of each ring */
} vfs_params;

/* Committed (or trial) history of one bearing: a plain value, safe to memcpy and serialise. */
typedef struct {
    double upx, upy;                /* plastic displacement [m] */
    double slip;                    /* cumulative slip path [m] */
    double work;                    /* dissipated friction work [J] */
    double law[VFS_LAW_STATE_MAX];  /* friction-law state (VFS_LAW_PTV: surface temperature
                                       and heat history; unused by VFS_LAW_EXP, kept as is) */
} vfs_state;

/* Trial response: the fields of bearing_model.element.Response, in the same order. */
typedef struct {
    double Fx, Fy;      /* horizontal resisting force [N] */
    double N;           /* force normal to the sliding surface [N], compression positive */
    double W;           /* vertical load [N], compression positive */
    double mu;          /* mobilised friction coefficient [-] */
    double r;           /* radial position of the pad [m] */
    double uncovered;   /* fraction of the pad beyond the outermost ring [-] */
    int sliding;        /* 1 in the plastic (sliding) regime */
    int uplift;         /* 1 when the bearing carries no compression */
    double kxx, kxy, kyx, kyy;  /* consistent tangent dF/du [N/m] */
    double cxx, cxy, cyx, cyy;  /* dF/dv [N s/m] */
    double kzx, kzy, kzz;       /* dW/du [N/m] (displacement-controlled vertical; else 0) */
    double kxz, kyz;            /* dF/duz [N/m] */
    int iterations;             /* Newton iterations on N */
    int pad_;
    double err_value;           /* on an error: the value for the message (see VFS_ERR_*) */
} vfs_response;

/* Trial response and trial state for displacement (ux, uy) [m], velocity (vx, vy) [m/s] and
 * vertical load W [N] (or vertical deformation uz [m], compression positive, when p->vertical is
 * VFS_VERTICAL_DISPLACEMENT; pass NaN for "not given"), `dt` [s] after the committed state
 * (the time step; history-dependent friction laws such as frictional heating use it, the
 * exponential family ignores it; 0 means no time has passed), from the committed state.
 * Returns VFS_OK or an error code; on an error only out->err_value and out->iterations are
 * written and *trial is left alone. `trial` may point to `committed` (the state is then advanced
 * in place). */
int vfs_trial(const vfs_params *p, const vfs_state *committed, double ux, double uy, double vx,
              double vy, double W, double uz, double dt, vfs_response *out, vfs_state *trial);

/* Inputs of vfs_advance, in order: ux, uy [m], vx, vy [m/s], W [N] (load-controlled). */
#define VFS_ADVANCE_INPUTS 5

/* Advance a bearing over one communication step of h [s] (both FMUs' doStep): from the inputs
 * u0 reached last to the inputs u1 in n equal sub-steps of h / n, the inputs linear in between
 * (sub-step j at u0 + (j / n) (u1 - u0)), each committed; n <= 1 is one trial at u1 itself with
 * dt = h. *state is the committed state on entry; on VFS_OK it is the state at u1 and *out the
 * response there. On an error *state is left as it was (no partial step), *out holds the failing
 * trial's err_value and *err_sub its 1-based sub-step. Load-controlled vertical (uz not given). */
int vfs_advance(const vfs_params *p, vfs_state *state, const double u0[VFS_ADVANCE_INPUTS],
                const double u1[VFS_ADVANCE_INPUTS], double h, long n, vfs_response *out,
                long *err_sub);

/* Columns of vfs_history's output (bearing_model.fast.FAST_COLUMNS). */
#define VFS_HISTORY_COLUMNS 12 /* Fx Fy N W mu r uncovered sliding uplift slip work
                                  temperature (surface [degC]; NaN without a VFS_LAW_PTV ring) */

/* Run n steps, committing each: out (VFS_HISTORY_COLUMNS x n, one column after the other:
 * column c of step i at out[c * n + i]) holds the response to ux[i], uy[i], vx[i], vy[i], W[i]
 * (and uz[i] if uz is not NULL), dt[i] [s] after the previous step (dt NULL: all 0). *state is
 * the initial committed state on entry and the last committed one on return. Returns VFS_OK or
 * the error code of the failing step, its 0-based row in *err_row and value in *err_val. */
int vfs_history(const vfs_params *p, long n, const double *ux, const double *uy,
                const double *vx, const double *vy, const double *W, const double *uz,
                const double *dt, vfs_state *state, double *out, long *err_row,
                double *err_val);

/* Check the kernel's invariants once: ring count 1..VFS_MAX_RINGS; r0, ke, tol > 0 and finite,
 * R > 0 (finite unless flat), kc, kt >= 0 and finite, flat and n_dep 0 or 1, max_iter >= 1, a
 * known vertical mode; per ring a known law kind with finite parameters and mu >= 0 at every
 * speed (VFS_LAW_EXP: p[0] >= 0, p[0] - p[1] >= 0, p[2] >= 0; VFS_LAW_PTV: mu_ref >= 0, rate
 * >= 0, switches an integer of VFS_PTV_* bits, diffusivity and conductivity > 0), radii > 0,
 * finite and increasing. VFS_OK or VFS_ERR_PARAMS with the offending ring in *where (-1: not
 * a ring). vfs_history calls it; call it before vfs_trial. */
int vfs_check_params(const vfs_params *p, int *where);

/* A law's friction coefficient at high speed in its reference state (bearing_model.friction's
 * mu_high, which sets k_init = mu_1 W / d): VFS_LAW_EXP p[0]; VFS_LAW_PTV at the reference
 * pressure and temperature0, speed -> inf. NaN for an unknown kind. */
double vfs_law_mu_high(const vfs_law *law);

/* sqrt(x^2 + y^2) with the result of Python's math.hypot (correctly rounded in nearly all cases;
 * identical across platforms, unlike libm's hypot). */
double vfs_hypot(double x, double y);

/* ABI facts for bindings: 0 VFS_ABI_VERSION, 1 sizeof(vfs_params), 2 sizeof(vfs_state),
 * 3 sizeof(vfs_response), 4 VFS_MAX_RINGS, 5 VFS_LAW_PARAM_MAX, 6 VFS_LAW_STATE_MAX,
 * 7 VFS_LAW_EXP, 8 VFS_LAW_PTV, 9 VFS_HEAT_MODES; else -1. */
long vfs_abi(int what);

#ifdef __cplusplus
}
#endif
#endif /* VFS_ELEMENT_H */
