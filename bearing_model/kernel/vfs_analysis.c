/* Time-history analysis in plain C99 (see vfs_analysis.h): a line-by-line port of the reference
 * loops bearing_model.analysis.rigid (x, x-y, x-y-w), .stick (condensed Newton) and
 * .integrator.march (sub-stepping, energy bookkeeping). Every expression keeps the operand order
 * of the Python reference so that both round alike: with the element compiled with
 * -DVFS_EXACT_HYPOT the rigid x and x-y loops reproduce the reference to the last bit. The
 * element is only called (vfs_trial), never copied. */
#include "vfs_analysis.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define BETA 0.25
#define GAMMA 0.5

/* Newmark constants of a step h [s] (integrator.newmark). */
typedef struct {
    double c0, c1, c2;
} nm_t;

static nm_t newmark(double h) {
    nm_t k;
    k.c0 = 1.0 / (BETA * h * h);
    k.c1 = GAMMA / (BETA * h);
    k.c2 = 1.0 / (BETA * h);
    return k;
}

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

/* ---- the element -------------------------------------------------------------------------- */

static int evaluate(ctx_t *c, double ux, double uy, double vx, double vy, double W, double uz,
                    double dt, vfs_response *o) {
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

static double load_w(const ctx_t *c, const load_t *f) { return c->use_w ? f->W : c->j->weight; }

static double pymax(double a, double b) { return b > a ? b : a; } /* Python's max(a, b) */

/* ---- loads -------------------------------------------------------------------------------- */

static void load_at(const ctx_t *c, long i, load_t *f) {
    const vfs_job *j = c->j;
    f->gx = j->agx[i];
    f->gy = j->agy ? j->agy[i] : 0.0;
    f->W = j->W ? j->W[i] : 0.0;
    f->e[0] = -f->gx;
    f->e[1] = -f->gy;
    f->e[2] = j->gravity + (j->agz ? j->agz[i] : 0.0);
}

/* integrator.interp_steps: a0 + (a1 - a0) * j / k */
static void interp_loads(const load_t *f0, const load_t *f1, long k, long j, load_t *out) {
    double dj = (double)j, dk = (double)k;
    out->gx = f0->gx + (f1->gx - f0->gx) * dj / dk;
    out->gy = f0->gy + (f1->gy - f0->gy) * dj / dk;
    out->W = f0->W + (f1->W - f0->W) * dj / dk;
}

/* rigid._interp_xyz: e0 + (e1 - e0) * (j / k) */
static void interp_xyz(const load_t *f0, const load_t *f1, long k, long j, load_t *out) {
    double t = (double)j / (double)k;
    int d;
    for (d = 0; d < 3; d++) out->e[d] = f0->e[d] + (f1->e[d] - f0->e[d]) * t;
}

/* ---- rigid mass: the Newton solves (rigid._newton_x, _newton_xy, _newton_xyz) ---------------- */

static void set_q(state_t *s, double x, double y, double vx, double vy, double ax, double ay) {
    s->q[0] = x;
    s->q[1] = y;
    s->q[2] = vx;
    s->q[3] = vy;
    s->q[4] = ax;
    s->q[5] = ay;
}

static int attempt_x(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                     int level, state_t *out, int *iters, double *resid, int *ok) {
    const double m = c->m, nb = c->nb, tolF = c->tolF;
    const double u0 = s->q[0], v0 = s->q[2], a0 = s->q[4];
    const vfs_response *o0 = &s->o;
    const double ag1 = f1->gx, W1 = load_w(c, f1);
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2, mc0 = m * c0;
    const int max_iter = c->j->max_iter;
    double a1, v1, R, J, u1, un, lo = -INFINITY, hi = INFINITY, r_lo = 0.0, r_hi = 0.0;
    int it, code;
    (void)level;
    /* linearised start from the committed state (u1 = u0 + du) */
    a1 = -c2 * v0 - a0;
    v1 = v0 + 0.5 * h * (a0 + a1);
    R = m * (a1 + ag1) + nb * (o0->Fx + o0->cxx * (v1 - v0));
    J = mc0 + nb * (o0->kxx + o0->cxx * c1);
    u1 = u0 - R / J;
    for (it = 0; it < max_iter; it++) {
        a1 = c0 * (u1 - u0) - c2 * v0 - a0;
        v1 = v0 + 0.5 * h * (a0 + a1);
        if ((code = evaluate(c, u1, 0.0, v1, 0.0, W1, NAN, h, &out->o))) return code;
        R = m * (a1 + ag1) + nb * out->o.Fx;
        if (-tolF <= R && R <= tolF) {
            set_q(out, u1, 0.0, v1, 0.0, a1, 0.0);
            *ok = 1;
            *iters = it + 1;
            *resid = R;
            return VFS_OK;
        }
        if (R > 0.0) {
            hi = u1;
            r_hi = R;
        } else {
            lo = u1;
            r_lo = R;
        }
        J = mc0 + nb * (out->o.kxx + out->o.cxx * c1);
        un = u1 - R / J;
        if (J > 0.0 && !(lo < un && un < hi) && lo > -INFINITY && hi < INFINITY)
            un = (lo * r_hi - hi * r_lo) / (r_hi - r_lo);
        u1 = un;
    }
    a1 = c0 * (u1 - u0) - c2 * v0 - a0;
    v1 = v0 + 0.5 * h * (a0 + a1);
    if ((code = evaluate(c, u1, 0.0, v1, 0.0, W1, NAN, h, &out->o))) return code;
    set_q(out, u1, 0.0, v1, 0.0, a1, 0.0);
    *ok = 0;
    *iters = max_iter;
    *resid = R;
    return VFS_OK;
}

static int attempt_xy(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                      int level, state_t *out, int *iters, double *resid, int *ok) {
    const double m = c->m, nb = c->nb, tolF = c->tolF;
    const double x0 = s->q[0], y0 = s->q[1], vx0 = s->q[2], vy0 = s->q[3], ax0 = s->q[4],
                 ay0 = s->q[5];
    const vfs_response *o0 = &s->o;
    const double gx1 = f1->gx, gy1 = f1->gy, W1 = load_w(c, f1);
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2, mc0 = m * c0;
    const int max_iter = c->j->max_iter;
    double ax1, ay1, dvx, dvy, rx, ry, j11, j12, j21, j22, det, x1, y1, vx1, vy1;
    double res = INFINITY, res_prev = INFINITY, xp = 0.0, yp = 0.0, dx = 0.0, dy = 0.0, lam = 1.0;
    int it, code;
    (void)level;
    /* linearised start from the committed response */
    ax1 = -c2 * vx0 - ax0;
    ay1 = -c2 * vy0 - ay0;
    dvx = 0.5 * h * (ax0 + ax1);
    dvy = 0.5 * h * (ay0 + ay1);
    rx = m * (ax1 + gx1) + nb * (o0->Fx + o0->cxx * dvx + o0->cxy * dvy);
    ry = m * (ay1 + gy1) + nb * (o0->Fy + o0->cyx * dvx + o0->cyy * dvy);
    j11 = mc0 + nb * (o0->kxx + c1 * o0->cxx);
    j12 = nb * (o0->kxy + c1 * o0->cxy);
    j21 = nb * (o0->kyx + c1 * o0->cyx);
    j22 = mc0 + nb * (o0->kyy + c1 * o0->cyy);
    det = j11 * j22 - j12 * j21;
    x1 = x0 - (j22 * rx - j12 * ry) / det;
    y1 = y0 - (j11 * ry - j21 * rx) / det;
    /* backtracking on |R| (stick-slip reversals within a step) */
    for (it = 0; it < max_iter; it++) {
        const vfs_response *o = &out->o;
        ax1 = c0 * (x1 - x0) - c2 * vx0 - ax0;
        ay1 = c0 * (y1 - y0) - c2 * vy0 - ay0;
        vx1 = vx0 + 0.5 * h * (ax0 + ax1);
        vy1 = vy0 + 0.5 * h * (ay0 + ay1);
        if ((code = evaluate(c, x1, y1, vx1, vy1, W1, NAN, h, &out->o))) return code;
        rx = m * (ax1 + gx1) + nb * o->Fx;
        ry = m * (ay1 + gy1) + nb * o->Fy;
        res = pymax(fabs(rx), fabs(ry));
        if (res <= tolF) {
            set_q(out, x1, y1, vx1, vy1, ax1, ay1);
            *ok = 1;
            *iters = it + 1;
            *resid = res;
            return VFS_OK;
        }
        if (res >= res_prev && lam > 0.05) {
            lam *= 0.5;
            x1 = xp + lam * dx;
            y1 = yp + lam * dy;
            continue;
        }
        res_prev = res;
        lam = 1.0;
        j11 = mc0 + nb * (o->kxx + c1 * o->cxx);
        j12 = nb * (o->kxy + c1 * o->cxy);
        j21 = nb * (o->kyx + c1 * o->cyx);
        j22 = mc0 + nb * (o->kyy + c1 * o->cyy);
        det = j11 * j22 - j12 * j21;
        dx = -(j22 * rx - j12 * ry) / det;
        dy = -(j11 * ry - j21 * rx) / det;
        xp = x1;
        yp = y1;
        x1 += dx;
        y1 += dy;
    }
    ax1 = c0 * (x1 - x0) - c2 * vx0 - ax0;
    ay1 = c0 * (y1 - y0) - c2 * vy0 - ay0;
    vx1 = vx0 + 0.5 * h * (ax0 + ax1);
    vy1 = vy0 + 0.5 * h * (ay0 + ay1);
    if ((code = evaluate(c, x1, y1, vx1, vy1, W1, NAN, h, &out->o))) return code;
    set_q(out, x1, y1, vx1, vy1, ax1, ay1);
    *ok = 0;
    *iters = max_iter;
    *resid = res;
    return VFS_OK;
}

/* Solve the 3x3 system A x = b in place (Gaussian elimination with partial pivoting, as
 * LAPACK's dgesv); b becomes x. */
static void solve3(double A[3][3], double b[3]) {
    int col, row, p, kk;
    for (col = 0; col < 3; col++) {
        p = col;
        for (row = col + 1; row < 3; row++)
            if (fabs(A[row][col]) > fabs(A[p][col])) p = row;
        if (p != col) {
            double t;
            for (kk = 0; kk < 3; kk++) {
                t = A[col][kk];
                A[col][kk] = A[p][kk];
                A[p][kk] = t;
            }
            t = b[col];
            b[col] = b[p];
            b[p] = t;
        }
        for (row = col + 1; row < 3; row++) {
            double f = A[row][col] / A[col][col];
            for (kk = col; kk < 3; kk++) A[row][kk] -= f * A[col][kk];
            b[row] -= f * b[col];
        }
    }
    for (row = 2; row >= 0; row--) {
        double sum = b[row];
        for (kk = row + 1; kk < 3; kk++) sum -= A[row][kk] * b[kk];
        b[row] = sum / A[row][row];
    }
}

static int attempt_xyz(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                       int level, state_t *out, int *iters, double *resid, int *ok) {
    const double m = c->m, nb = c->nb, tolF = c->tolF, Wn = c->j->weight;
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2;
    const int max_iter = c->j->max_iter;
    double q0[3], v0[3], a0[3], q1[3], v1[3], a1[3], R[3], A[3][3], Rn = INFINITY;
    int it, d, code;
    const vfs_response *o = &out->o;
    (void)level;
    q0[0] = s->q[0];
    q0[1] = s->q[1];
    q0[2] = s->q[6];
    v0[0] = s->q[2];
    v0[1] = s->q[3];
    v0[2] = s->q[7];
    a0[0] = s->q[4];
    a0[1] = s->q[5];
    a0[2] = s->q[8];
    for (d = 0; d < 3; d++) q1[d] = q0[d] + h * v0[d] + 0.5 * h * h * a0[d];
    for (it = 0; it < max_iter; it++) {
        for (d = 0; d < 3; d++) {
            a1[d] = c0 * (q1[d] - q0[d]) - c2 * v0[d] - a0[d];
            v1[d] = v0[d] + 0.5 * h * (a0[d] + a1[d]);
        }
        if ((code = evaluate(c, q1[0], q1[1], v1[0], v1[1], Wn, q1[2], h, &out->o))) return code;
        R[0] = m * (a1[0] - f1->e[0]) + nb * o->Fx;
        R[1] = m * (a1[1] - f1->e[1]) + nb * o->Fy;
        R[2] = m * (a1[2] - f1->e[2]) + nb * o->W;
        Rn = fabs(R[0]);
        for (d = 1; d < 3; d++) /* np.max: NaN propagates */
            if (isnan(R[d]) || fabs(R[d]) > Rn) Rn = fabs(R[d]);
        if (Rn <= tolF) {
            set_q(out, q1[0], q1[1], v1[0], v1[1], a1[0], a1[1]);
            out->q[6] = q1[2];
            out->q[7] = v1[2];
            out->q[8] = a1[2];
            *ok = 1;
            *iters = it + 1;
            *resid = Rn;
            return VFS_OK;
        }
        A[0][0] = nb * (o->kxx + c1 * o->cxx);
        A[0][1] = nb * (o->kxy + c1 * o->cxy);
        A[0][2] = nb * o->kxz;
        A[1][0] = nb * (o->kyx + c1 * o->cyx);
        A[1][1] = nb * (o->kyy + c1 * o->cyy);
        A[1][2] = nb * o->kyz;
        A[2][0] = nb * o->kzx;
        A[2][1] = nb * o->kzy;
        A[2][2] = nb * o->kzz;
        for (d = 0; d < 3; d++) A[d][d] += m * c0;
        solve3(A, R);
        for (d = 0; d < 3; d++) q1[d] = q1[d] - R[d];
    }
    for (d = 0; d < 3; d++) {
        a1[d] = c0 * (q1[d] - q0[d]) - c2 * v0[d] - a0[d];
        v1[d] = v0[d] + 0.5 * h * (a0[d] + a1[d]);
    }
    if ((code = evaluate(c, q1[0], q1[1], v1[0], v1[1], Wn, q1[2], h, &out->o))) return code;
    set_q(out, q1[0], q1[1], v1[0], v1[1], a1[0], a1[1]);
    out->q[6] = q1[2];
    out->q[7] = v1[2];
    out->q[8] = a1[2];
    *ok = 0;
    *iters = max_iter;
    *resid = Rn;
    return VFS_OK;
}

/* ---- rigid mass: energy increments (rigid._work_x, _work_xy, _work_xyz) ------------------- */
/* e[0] = E_input (relative input energy), e[1] = E_bearing (work of the bearings). */

static void work_x(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                   const load_t *f1, double *e) {
    double du = s1->q[0] - s0->q[0];
    e[0] = e[0] - c->m * 0.5 * (f0->gx + f1->gx) * du;
    e[1] = e[1] + c->nb * 0.5 * (s0->o.Fx + s1->o.Fx) * du;
}

static void work_xy(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                    const load_t *f1, double *e) {
    double dx = s1->q[0] - s0->q[0], dy = s1->q[1] - s0->q[1];
    const vfs_response *o0 = &s0->o, *o1 = &s1->o;
    e[0] = e[0] - c->m * (0.5 * (f0->gx + f1->gx) * dx + 0.5 * (f0->gy + f1->gy) * dy);
    e[1] = e[1] + c->nb * 0.5 * ((o0->Fx + o1->Fx) * dx + (o0->Fy + o1->Fy) * dy);
}

static void work_xyz(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                     const load_t *f1, double *e) {
    const double g = c->j->gravity, nb = c->nb, m = c->m;
    const vfs_response *o0 = &s0->o, *o1 = &s1->o;
    double dq[3], ein, eb;
    dq[0] = s1->q[0] - s0->q[0];
    dq[1] = s1->q[1] - s0->q[1];
    dq[2] = s1->q[6] - s0->q[6];
    ein = dq[0] * (0.5 * (f0->e[0] + f1->e[0]) - 0.0) + dq[1] * (0.5 * (f0->e[1] + f1->e[1]) - 0.0) +
          dq[2] * (0.5 * (f0->e[2] + f1->e[2]) - g);
    eb = dq[0] * (0.5 * (nb * o0->Fx + nb * o1->Fx)) + dq[1] * (0.5 * (nb * o0->Fy + nb * o1->Fy)) +
         dq[2] * (0.5 * (nb * o0->W + nb * o1->W));
    e[0] = e[0] + m * ein;
    e[1] = e[1] + (eb - m * g * dq[2]);
}

/* ---- stick model: condensed Newton (stick.stick_loop's attempt and work) ------------------- */

/* Invert the n x n matrix A (destroyed) into B: Gauss-Jordan with partial pivoting. Returns 0,
 * or -1 when A is singular. */
static int invert(int n, double *A, double *B) {
    int col, r, l, p;
    for (r = 0; r < n; r++)
        for (l = 0; l < n; l++) B[(long)r * n + l] = r == l ? 1.0 : 0.0;
    for (col = 0; col < n; col++) {
        double piv, *ac, *bc;
        p = col;
        for (r = col + 1; r < n; r++)
            if (fabs(A[(long)r * n + col]) > fabs(A[(long)p * n + col])) p = r;
        if (!(A[(long)p * n + col] != 0.0)) return -1;
        if (p != col)
            for (l = 0; l < n; l++) {
                double t = A[(long)col * n + l];
                A[(long)col * n + l] = A[(long)p * n + l];
                A[(long)p * n + l] = t;
                t = B[(long)col * n + l];
                B[(long)col * n + l] = B[(long)p * n + l];
                B[(long)p * n + l] = t;
            }
        ac = A + (long)col * n;
        bc = B + (long)col * n;
        piv = ac[col];
        for (l = 0; l < n; l++) {
            ac[l] /= piv;
            bc[l] /= piv;
        }
        for (r = 0; r < n; r++) {
            double f, *ar, *br;
            if (r == col) continue;
            ar = A + (long)r * n;
            br = B + (long)r * n;
            f = ar[col];
            if (f == 0.0) continue;
            for (l = col; l < n; l++) ar[l] -= f * ac[l];
            for (l = 0; l < n; l++) br[l] -= f * bc[l];
        }
    }
    return 0;
}

/* (c0 M + c1 C + K)^-1 of a sub-division level: the job's, or computed here once (stick.py's
 * cache of np.linalg.inv per step size). NULL when out of memory or singular (*code says). */
static const double *level_inverse(ctx_t *c, int level, const nm_t *k, int *code) {
    const vfs_job *j = c->j;
    const int nd = c->nd;
    long i, l;
    double *A, *B;
    if (j->Kinv) return j->Kinv + (long)level * nd * nd;
    if (c->kinv[level]) return c->kinv[level];
    A = (double *)malloc((size_t)2 * nd * nd * sizeof(double));
    if (A == NULL) {
        *code = VFS_AN_ERR_MEMORY;
        return NULL;
    }
    B = A + (long)nd * nd;
    for (i = 0; i < nd; i++)
        for (l = 0; l < nd; l++)
            A[i * nd + l] = k->c1 * j->C[i * nd + l] + j->K[i * nd + l];
    for (i = 0; i < nd; i++) A[i * nd + i] += k->c0 * j->mdiag[i];
    if (invert(nd, A, B)) {
        free(A);
        *code = VFS_AN_ERR_SINGULAR;
        return NULL;
    }
    memmove(A, B, (size_t)nd * nd * sizeof(double)); /* keep the inverse, free the rest later */
    c->kinv[level] = A;
    return A;
}

static int attempt_stick(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                         int level, state_t *out, int *iters, double *resid, int *ok) {
    const int nd = c->nd, iy = c->iy, bi = c->bi, max_iter = c->j->max_iter;
    const double nb = c->nb, tolF = c->tolF, W1 = load_w(c, f1);
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2;
    const double *z0 = s->q, *v0 = s->q + nd, *a0 = s->q + 2 * nd;
    double *z1 = out->q, *v1 = out->q + nd, *a1 = out->q + 2 * nd;
    int inv_code = VFS_AN_OK;
    const double *Kinv = level_inverse(c, level, k, &inv_code), *K = c->j->K, *C = c->j->C;
    const double *md = c->j->mdiag;
    const double sx = Kinv ? Kinv[0] : 0.0, sy = Kinv && bi ? Kinv[(long)iy * nd + iy] : 1.0;
    double *as_ = c->as_, *vs = c->vs, *rl = c->rl, *zf = c->zf;
    const vfs_response *o0 = &s->o, *o = &out->o;
    double zfx, z0x, vsx, v0x, zfy, z0y, vsy, v0y, fx0, fy0, kxx, kxy = 0.0, kyx = 0.0, kyy = 0.0;
    double j11, j12, j21, j22, r1, r2, det, ux, uy, vx, vy, gx, gy, un, jx;
    double lo = -INFINITY, hi = INFINITY, g_lo = 0.0, g_hi = 0.0;
    double res_prev = INFINITY, lam = 1.0, xp = 0.0, yp = 0.0, dxs = 0.0, dys = 0.0, res_now;
    int i, l, it, code;
    if (Kinv == NULL) return -inv_code; /* negative: a driver code, not the element's */
    for (i = 0; i < nd; i++) {
        as_[i] = -c2 * v0[i] - a0[i]; /* a(z0) */
        vs[i] = v0[i] + 0.5 * h * (a0[i] + as_[i]); /* v(z0) */
    }
    for (i = 0; i < nd; i++) {
        double cv = 0.0, kz = 0.0;
        for (l = 0; l < nd; l++) {
            cv += C[(long)i * nd + l] * vs[l];
            kz += K[(long)i * nd + l] * z0[l];
        }
        rl[i] = md[i] * as_[i] + cv + kz + c->Mrx[i] * f1->gx + c->Mry[i] * f1->gy;
    }
    for (i = 0; i < nd; i++) {
        double kr = 0.0;
        for (l = 0; l < nd; l++) kr += Kinv[(long)i * nd + l] * rl[l];
        zf[i] = z0[i] - kr; /* the solution without bearing forces */
    }
    zfx = zf[0];
    z0x = z0[0];
    vsx = vs[0];
    v0x = v0[0];
    if (bi) {
        zfy = zf[iy];
        z0y = z0[iy];
        vsy = vs[iy];
        v0y = v0[iy];
    } else {
        zfy = z0y = vsy = v0y = 0.0;
    }
    /* linearised start from the committed response */
    fx0 = nb * (o0->Fx + o0->cxx * (vsx - v0x) + o0->cxy * (vsy - v0y));
    fy0 = bi ? nb * (o0->Fy + o0->cyx * (vsx - v0x) + o0->cyy * (vsy - v0y)) : 0.0;
    kxx = nb * (o0->kxx + c1 * o0->cxx);
    if (bi) {
        kxy = nb * (o0->kxy + c1 * o0->cxy);
        kyx = nb * (o0->kyx + c1 * o0->cyx);
        kyy = nb * (o0->kyy + c1 * o0->cyy);
        j11 = 1.0 + sx * kxx;
        j12 = sx * kxy;
        j21 = sy * kyx;
        j22 = 1.0 + sy * kyy;
        r1 = zfx - z0x - sx * fx0;
        r2 = zfy - z0y - sy * fy0;
        det = j11 * j22 - j12 * j21;
        ux = z0x + (j22 * r1 - j12 * r2) / det;
        uy = z0y + (j11 * r2 - j21 * r1) / det;
    } else {
        ux = z0x + (zfx - z0x - sx * fx0) / (1.0 + sx * kxx);
        uy = 0.0;
    }
    gx = gy = INFINITY;
    out->o = *o0;
    for (it = 0; it < max_iter + 1; it++) {
        vx = vsx + c1 * (ux - z0x);
        vy = bi ? vsy + c1 * (uy - z0y) : 0.0;
        if ((code = evaluate(c, ux, uy, vx, vy, W1, NAN, h, &out->o))) return code;
        gx = ux - zfx + sx * nb * o->Fx;
        gy = bi ? (uy - zfy + sy * nb * o->Fy) : 0.0;
        if (fabs(gx) <= tolF * sx && fabs(gy) <= tolF * sy) break;
        if (it == max_iter) break;
        if (bi) {
            /* backtracking on the force residual (as in the rigid-mass loop) */
            res_now = pymax(fabs(gx) / sx, fabs(gy) / sy);
            if (res_now >= res_prev && lam > 0.05) {
                lam *= 0.5;
                ux = xp + lam * dxs;
                uy = yp + lam * dys;
                continue;
            }
            res_prev = res_now;
            lam = 1.0;
        }
        kxx = nb * (o->kxx + c1 * o->cxx);
        if (bi) {
            kxy = nb * (o->kxy + c1 * o->cxy);
            kyx = nb * (o->kyx + c1 * o->cyx);
            kyy = nb * (o->kyy + c1 * o->cyy);
            j11 = 1.0 + sx * kxx;
            j12 = sx * kxy;
            j21 = sy * kyx;
            j22 = 1.0 + sy * kyy;
            det = j11 * j22 - j12 * j21;
            dxs = -(j22 * gx - j12 * gy) / det;
            dys = -(j11 * gy - j21 * gx) / det;
            xp = ux;
            yp = uy;
            ux += dxs;
            uy += dys;
        } else {
            /* g(ux) is increasing: bracket-safeguarded Newton (regula falsi fallback) */
            if (gx > 0.0) {
                hi = ux;
                g_hi = gx;
            } else {
                lo = ux;
                g_lo = gx;
            }
            jx = 1.0 + sx * kxx;
            un = ux - gx / jx;
            if (jx > 0.0 && !(lo < un && un < hi) && lo > -INFINITY && hi < INFINITY)
                un = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
            ux = un;
        }
    }
    *ok = fabs(gx) <= tolF * sx && fabs(gy) <= tolF * sy;
    {
        const double fbx = nb * o->Fx, fby = nb * o->Fy;
        for (i = 0; i < nd; i++) {
            z1[i] = zf[i] - Kinv[(long)i * nd] * fbx;
            if (bi) z1[i] -= Kinv[(long)i * nd + iy] * fby;
        }
        /* the bearing dofs are where the element was evaluated (see stick.py) */
        z1[0] = ux;
        if (bi) z1[iy] = uy;
        for (i = 0; i < nd; i++) {
            a1[i] = c0 * (z1[i] - z0[i]) + as_[i];
            v1[i] = v0[i] + 0.5 * h * (a0[i] + a1[i]);
        }
    }
    *resid = pymax(fabs(gx) / sx, fabs(gy) / sy);
    *iters = (it < max_iter + 1 ? it : max_iter) + 1;
    return VFS_OK;
}

/* e[0] = E_input, e[1] = E_bearing, e[2] = E_damping */
static void work_stick(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                       const load_t *f1, double *e) {
    const int nd = c->nd, iy = c->iy;
    const double nb = c->nb, *C = c->j->C;
    const double *z0 = s0->q, *v0 = s0->q + nd, *z1 = s1->q, *v1 = s1->q + nd;
    const double mx = 0.5 * (f0->gx + f1->gx), my = 0.5 * (f0->gy + f1->gy);
    double e_in = 0.0, e_d = 0.0, e_b;
    int i, l;
    for (i = 0; i < nd; i++) c->tmp[i] = v0[i] + v1[i];
    for (i = 0; i < nd; i++) {
        double dz = z1[i] - z0[i], cv = 0.0;
        for (l = 0; l < nd; l++) cv += C[(long)i * nd + l] * c->tmp[l];
        e_in += dz * (c->Mrx[i] * mx + c->Mry[i] * my);
        e_d += dz * cv;
    }
    e_in = -e_in;
    e_d = 0.5 * e_d;
    e_b = 0.5 * nb * (z1[0] - z0[0]) * (s0->o.Fx + s1->o.Fx);
    if (c->bi) e_b += 0.5 * nb * (z1[iy] - z0[iy]) * (s0->o.Fy + s1->o.Fy);
    e[0] = e[0] + e_in;
    e[2] = e[2] + e_d;
    e[1] = e[1] + e_b;
}

/* ---- records and EDPs --------------------------------------------------------------------- */

static void record(ctx_t *c, long i, const state_t *s, const double *e) {
    vfs_histories *h = c->h;
    vfs_result *r = c->r;
    const vfs_response *o = &s->o;
    const int stick = c->j->model == VFS_MODEL_STICK, bi = c->bi, nd = c->nd;
    double x, y, vx, vy, ax, ay, Fy, ek, es = 0.0, rad, V, res;
    int l, k;
    if (stick) {
        x = s->q[0];
        y = bi ? s->q[c->iy] : 0.0;
        vx = s->q[nd];
        vy = bi ? s->q[nd + c->iy] : 0.0;
        ax = s->q[2 * nd];
        ay = bi ? s->q[2 * nd + c->iy] : 0.0;
    } else {
        x = s->q[0];
        y = bi ? s->q[1] : 0.0;
        vx = s->q[2];
        vy = bi ? s->q[3] : 0.0;
        ax = s->q[4];
        ay = bi ? s->q[5] : 0.0;
    }
    Fy = bi ? o->Fy : 0.0;
    if (h) {
        if (h->ux) h->ux[i] = x;
        if (h->uy) h->uy[i] = y;
        if (h->vx) h->vx[i] = vx;
        if (h->vy) h->vy[i] = vy;
        if (h->ax) h->ax[i] = ax;
        if (h->ay) h->ay[i] = ay;
        if (h->Fx) h->Fx[i] = o->Fx;
        if (h->Fy) h->Fy[i] = Fy;
        if (h->N) h->N[i] = o->N;
        if (h->mu) h->mu[i] = o->mu;
        if (h->E_input) h->E_input[i] = e[0];
        if (h->E_bearing) h->E_bearing[i] = e[1];
        if (h->E_damping) h->E_damping[i] = e[2];
        if (c->j->model == VFS_MODEL_RIGID_XYZ) {
            if (h->uz) h->uz[i] = s->q[6];
            if (h->vz) h->vz[i] = s->q[7];
            if (h->W) h->W[i] = o->W;
        }
        if (stick) {
            if (h->Z) memcpy(h->Z + i * nd, s->q, (size_t)nd * sizeof(double));
            if (h->V) memcpy(h->V + i * nd, s->q + nd, (size_t)nd * sizeof(double));
            if (h->A) memcpy(h->A + i * nd, s->q + 2 * nd, (size_t)nd * sizeof(double));
        }
    }
    /* EDPs (run._edps) and the energy balance (integrator.energy_columns) */
    rad = hypot(x, y);
    if (i == 0 || rad > r->peak_displacement) {
        r->peak_displacement = rad;
        r->peak_index = i;
    }
    if (i == 0 || fabs(x) > r->peak_x) r->peak_x = fabs(x);
    if (i == 0 || fabs(y) > r->peak_y) r->peak_y = fabs(y);
    r->residual_x = x;
    r->residual_y = y;
    V = hypot(c->nb * o->Fx, c->nb * Fy);
    if (i == 0 || V > r->peak_base_shear) r->peak_base_shear = V;
    if (i == 0 || o->N < r->min_normal_force) r->min_normal_force = o->N;
    if (o->N <= 0.0) r->uplift = 1;
    if (!stick) {
        const double gx = c->j->agx[i], gy = bi && c->j->agy ? c->j->agy[i] : 0.0;
        const double pa = hypot(ax + gx, ay + gy);
        if (i == 0 || pa > r->peak_acceleration) r->peak_acceleration = pa;
    }
    if (stick) {
        const double *K = c->j->K, *md = c->j->mdiag, *z = s->q, *v = s->q + nd;
        ek = 0.0;
        for (l = 0; l < nd; l++) {
            double kz = 0.0;
            ek += v[l] * md[l] * v[l];
            for (k = 0; k < nd; k++) kz += K[(long)l * nd + k] * z[k];
            es += z[l] * kz;
        }
        ek = 0.5 * ek;
        es = 0.5 * es;
    } else if (c->j->model == VFS_MODEL_RIGID_XYZ) {
        ek = 0.5 * c->m * (vx * vx + vy * vy + s->q[7] * s->q[7]);
    } else if (bi) {
        ek = 0.5 * c->m * (vx * vx + vy * vy);
    } else {
        ek = 0.5 * c->m * vx * vx;
    }
    res = e[0] - ek - e[2] - es - e[1];
    if (i == 0 || fabs(e[0]) > r->max_abs_input) r->max_abs_input = fabs(e[0]);
    if (i == 0 || fabs(res) > r->max_abs_residual) r->max_abs_residual = fabs(res);
    r->E_input = e[0];
    r->E_bearing = e[1];
    r->E_damping = e[2];
    r->E_kinetic = ek;
    r->E_strain = es;
}

/* ---- the sub-stepping driver (integrator.march) -------------------------------------------- */

static void state_copy(const ctx_t *c, state_t *dst, const state_t *src) {
    dst->o = src->o;
    memcpy(dst->q, src->q, (size_t)c->nq * sizeof(double));
}

static void swap(state_t **a, state_t **b) {
    state_t *t = *a;
    *a = *b;
    *b = t;
}

static int march(ctx_t *c, state_t *st, state_t *nw, state_t *ss, attempt_fn attempt,
                 work_fn work, interp_fn interp) {
    const vfs_job *j = c->j;
    vfs_result *r = c->r;
    const long n = j->n;
    const double dt = j->dt;
    const nm_t k = newmark(dt);
    double e[3] = {0.0, 0.0, 0.0}, ee[3], res = 0.0;
    long i, iters = 0;
    int it = 0, ok = 0, code, level = 0, done;
    load_t f0, f1, fa, fb;
    record(c, 0, st, e);
    for (i = 0; i + 1 < n; i++) {
        load_at(c, i, &f0);
        load_at(c, i + 1, &f1);
        level = 0;
        if ((code = attempt(c, st, &f1, dt, &k, 0, nw, &it, &res, &ok))) goto element_error;
        iters += it;
        if (ok) {
            c->committed = c->pending;
            work(c, st, nw, &f0, &f1, e);
            swap(&st, &nw);
        } else {
            const vfs_state saved = c->committed;
            r->subdivided_steps++;
            done = 0;
            for (level = 1; level <= j->max_sub; level++) {
                const long kk = 1L << level;
                const double h = dt / (double)kk;
                const nm_t ch = newmark(h);
                long jj;
                state_copy(c, ss, st);
                memcpy(ee, e, sizeof e);
                fa = f0;
                interp(&f0, &f1, kk, 0, &fa);
                for (jj = 0; jj < kk; jj++) {
                    fb = f0;
                    interp(&f0, &f1, kk, jj + 1, &fb);
                    if ((code = attempt(c, ss, &fb, h, &ch, level, nw, &it, &res, &ok)))
                        goto element_error;
                    iters += it;
                    if (!ok) break;
                    c->committed = c->pending;
                    work(c, ss, nw, &fa, &fb, ee);
                    swap(&ss, &nw);
                    fa = fb;
                }
                if (ok) {
                    state_copy(c, st, ss);
                    memcpy(e, ee, sizeof e);
                    if (level > r->max_level) r->max_level = level;
                    done = 1;
                    break;
                }
                c->committed = saved;
            }
            if (!done) {
                if (j->on_failure == 0) {
                    r->code = VFS_AN_ERR_CONVERGENCE;
                    r->err_step = i + 1;
                    r->err_t = (double)(i + 1) * dt;
                    r->err_iterations = it;
                    r->err_residual = res;
                    r->newton_iterations = iters;
                    r->state = c->committed;
                    return r->code;
                }
                r->unconverged_steps++;
                /* accept the last iterate of a full step */
                level = 0;
                if ((code = attempt(c, st, &f1, dt, &k, 0, nw, &it, &res, &ok)))
                    goto element_error;
                iters += it;
                c->committed = c->pending;
                work(c, st, nw, &f0, &f1, e);
                swap(&st, &nw);
            }
        }
        record(c, i + 1, st, e);
    }
    r->newton_iterations = iters;
    r->state = c->committed;
    return VFS_AN_OK;
element_error:
    r->code = code < 0 ? -code : VFS_AN_ERR_ELEMENT;
    r->err_step = code < 0 ? level : i + 1;
    r->err_t = (double)(i + 1) * dt;
    r->newton_iterations = iters;
    r->state = c->committed;
    return r->code;
}

/* ---- entry points ------------------------------------------------------------------------- */

static int bad_input(vfs_result *r, long which) {
    r->code = VFS_AN_ERR_INPUT;
    r->err_step = which;
    return r->code;
}

int vfs_analysis(const vfs_job *j, vfs_histories *h, vfs_result *r) {
    ctx_t c;
    state_t s[3];
    double qbuf[3][9], *mem = NULL;
    int where, code, i, nd = 0;
    attempt_fn attempt;
    work_fn work;
    interp_fn interp = interp_loads;
    memset(r, 0, sizeof *r);
    r->state = j->state0;
    if (j->params == NULL || vfs_check_params(j->params, &where) != VFS_OK) return bad_input(r, 1);
    if (j->n < 1 || !(j->dt > 0.0) || j->nb < 1 || j->max_iter < 1 || j->max_sub < 0 ||
        j->max_sub > 30 || j->agx == NULL)
        return bad_input(r, 2);
    if ((j->model == VFS_MODEL_RIGID_XYZ) != (j->params->vertical == VFS_VERTICAL_DISPLACEMENT))
        return bad_input(r, 3);
    memset(&c, 0, sizeof c);
    c.j = j;
    c.h = h;
    c.r = r;
    c.committed = j->state0;
    c.pending = j->state0;
    c.m = j->mass;
    c.nb = (double)j->nb;
    c.tolF = j->tol_force;
    c.use_w = j->W != NULL;
    c.nq = 9;
    switch (j->model) {
    case VFS_MODEL_RIGID_X:
        attempt = attempt_x;
        work = work_x;
        c.bi = 0;
        break;
    case VFS_MODEL_RIGID_XY:
        attempt = attempt_xy;
        work = work_xy;
        c.bi = 1;
        break;
    case VFS_MODEL_RIGID_XYZ:
        if (!(j->params->kc > 0.0)) return bad_input(r, 4);
        attempt = attempt_xyz;
        work = work_xyz;
        interp = interp_xyz;
        c.bi = 1;
        break;
    case VFS_MODEL_STICK:
        nd = j->nd;
        if (nd < 1 || j->L < 1 || (j->bi ? 2 * j->L : j->L) != nd || j->mdiag == NULL ||
            j->K == NULL || j->C == NULL)
            return bad_input(r, 5);
        attempt = attempt_stick;
        work = work_stick;
        c.bi = j->bi != 0;
        c.nd = nd;
        c.iy = c.bi ? j->L : 0;
        c.nq = 3 * nd;
        mem = (double *)malloc((size_t)(3 * 3 * nd + 7 * nd) * sizeof(double));
        if (mem == NULL) {
            r->code = VFS_AN_ERR_MEMORY;
            return r->code;
        }
        c.Mrx = mem + 9 * nd;
        c.Mry = c.Mrx + nd;
        c.as_ = c.Mry + nd;
        c.vs = c.as_ + nd;
        c.rl = c.vs + nd;
        c.zf = c.rl + nd;
        c.tmp = c.zf + nd;
        for (i = 0; i < nd; i++) {
            c.Mrx[i] = j->mdiag[i] * (i < j->L ? 1.0 : 0.0);
            c.Mry[i] = j->mdiag[i] * (c.bi && i >= j->L ? 1.0 : 0.0);
        }
        break;
    default:
        return bad_input(r, 6);
    }
    for (i = 0; i < 3; i++) {
        s[i].q = mem ? mem + (long)i * 3 * nd : qbuf[i];
        memset(s[i].q, 0, (size_t)c.nq * sizeof(double));
        memset(&s[i].o, 0, sizeof s[i].o);
    }
    /* the initial state: at rest, committed */
    {
        const double agx0 = j->agx[0], agy0 = j->agy ? j->agy[0] : 0.0;
        const double W0 = c.use_w ? j->W[0] : j->weight;
        if (j->model == VFS_MODEL_RIGID_XYZ) {
            const double w0 = c.m * j->gravity / c.nb / j->params->kc;
            code = evaluate(&c, 0.0, 0.0, 0.0, 0.0, j->weight, w0, 0.0, &s[0].o);
            s[0].q[6] = w0;
            s[0].q[7] = 0.0;
            s[0].q[8] = j->agz ? j->agz[0] : 0.0;
        } else {
            code = evaluate(&c, 0.0, 0.0, 0.0, 0.0, W0, NAN, 0.0, &s[0].o);
        }
        if (code != VFS_OK) {
            free(mem);
            r->code = VFS_AN_ERR_ELEMENT;
            r->err_step = 0;
            return r->code;
        }
        c.committed = c.pending;
        if (j->model == VFS_MODEL_STICK) {
            for (i = 0; i < nd; i++)
                s[0].q[2 * nd + i] = -((i < j->L ? 1.0 : 0.0) * agx0 +
                                       (c.bi && i >= j->L ? 1.0 : 0.0) * agy0);
        } else {
            s[0].q[4] = -agx0;
            s[0].q[5] = -agy0;
        }
    }
    code = march(&c, &s[0], &s[1], &s[2], attempt, work, interp);
    for (i = 0; i <= j->max_sub; i++) free(c.kinv[i]);
    free(mem);
    return code;
}

long vfs_analysis_batch(long n_jobs, const vfs_job *jobs, vfs_result *results) {
    long k, bad = 0;
    for (k = 0; k < n_jobs; k++)
        if (vfs_analysis(&jobs[k], NULL, &results[k]) != VFS_AN_OK) bad++;
    return bad;
}

long vfs_analysis_abi(int what) {
    switch (what) {
    case 0: return VFS_ANALYSIS_ABI_VERSION;
    case 1: return (long)sizeof(vfs_job);
    case 2: return (long)sizeof(vfs_histories);
    case 3: return (long)sizeof(vfs_result);
    case 4: return VFS_ABI_VERSION;
    default: return -1;
    }
}
