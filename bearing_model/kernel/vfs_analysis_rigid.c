/* The rigid-mass models of the compiled driver (see vfs_analysis_internal.h): the Newton solves
 * of one (sub)step and the energy increments, line by line as bearing_model.analysis.rigid
 * (_newton_x, _newton_xy, _newton_xyz, _work_x, _work_xy, _work_xyz). */
#include "vfs_analysis_internal.h"

#include <math.h>

/* ---- rigid mass: the Newton solves (rigid._newton_x, _newton_xy, _newton_xyz) ---------------- */

static void set_q(state_t *s, double x, double y, double vx, double vy, double ax, double ay) {
    const double q[6] = {x, y, vx, vy, ax, ay};
    memcpy(s->q, q, sizeof q);
}

int vfs_an_attempt_x(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                     int level, state_t *out, int *iters, double *resid, int *ok) {
    const double m = c->m, nb = c->nb, tolF = c->tolF;
    const double u0 = s->q[0], v0 = s->q[2], a0 = s->q[4];
    const vfs_response *o0 = &s->o;
    const double ag1 = f1->gx, W1 = vfs_an_load_w(c, f1);
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2, mc0 = m * c0;
    const int max_iter = c->j->max_iter;
    double a1, v1, R, J, u1, lo = -INFINITY, hi = INFINITY, r_lo = 0.0, r_hi = 0.0;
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
        if ((code = vfs_an_evaluate(c, u1, 0.0, v1, 0.0, W1, NAN, h, &out->o))) return code;
        R = m * (a1 + ag1) + nb * out->o.Fx;
        if (-tolF <= R && R <= tolF) {
            set_q(out, u1, 0.0, v1, 0.0, a1, 0.0);
            *ok = 1;
            *iters = it + 1;
            *resid = R;
            return VFS_OK;
        }
        J = mc0 + nb * (out->o.kxx + out->o.cxx * c1);
        u1 = vfs_an_safe_newton(u1, R, J, &lo, &r_lo, &hi, &r_hi);
    }
    a1 = c0 * (u1 - u0) - c2 * v0 - a0;
    v1 = v0 + 0.5 * h * (a0 + a1);
    if ((code = vfs_an_evaluate(c, u1, 0.0, v1, 0.0, W1, NAN, h, &out->o))) return code;
    set_q(out, u1, 0.0, v1, 0.0, a1, 0.0);
    *ok = 0;
    *iters = max_iter;
    *resid = R;
    return VFS_OK;
}

int vfs_an_attempt_xy(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                      int level, state_t *out, int *iters, double *resid, int *ok) {
    const double m = c->m, nb = c->nb, tolF = c->tolF;
    const double x0 = s->q[0], y0 = s->q[1], vx0 = s->q[2], vy0 = s->q[3], ax0 = s->q[4],
                 ay0 = s->q[5];
    const vfs_response *o0 = &s->o;
    const double gx1 = f1->gx, gy1 = f1->gy, W1 = vfs_an_load_w(c, f1);
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2, mc0 = m * c0;
    const int max_iter = c->j->max_iter;
    double ax1, ay1, dvx, dvy, rx, ry, x1, y1, vx1, vy1;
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
    vfs_an_newton2(o0, nb, c1, mc0, 1.0, 1.0, rx, ry, &dx, &dy);
    x1 = x0 + dx;
    y1 = y0 + dy;
    /* backtracking on |R| (stick-slip reversals within a step) */
    for (it = 0; it < max_iter; it++) {
        const vfs_response *o = &out->o;
        ax1 = c0 * (x1 - x0) - c2 * vx0 - ax0;
        ay1 = c0 * (y1 - y0) - c2 * vy0 - ay0;
        vx1 = vx0 + 0.5 * h * (ax0 + ax1);
        vy1 = vy0 + 0.5 * h * (ay0 + ay1);
        if ((code = vfs_an_evaluate(c, x1, y1, vx1, vy1, W1, NAN, h, &out->o))) return code;
        rx = m * (ax1 + gx1) + nb * o->Fx;
        ry = m * (ay1 + gy1) + nb * o->Fy;
        res = vfs_an_pymax(fabs(rx), fabs(ry));
        if (res <= tolF) {
            set_q(out, x1, y1, vx1, vy1, ax1, ay1);
            *ok = 1;
            *iters = it + 1;
            *resid = res;
            return VFS_OK;
        }
        if (vfs_an_backtrack(res, &res_prev, &lam, xp, yp, dx, dy, &x1, &y1)) continue;
        vfs_an_newton2(o, nb, c1, mc0, 1.0, 1.0, rx, ry, &dx, &dy);
        xp = x1;
        yp = y1;
        x1 += dx;
        y1 += dy;
    }
    ax1 = c0 * (x1 - x0) - c2 * vx0 - ax0;
    ay1 = c0 * (y1 - y0) - c2 * vy0 - ay0;
    vx1 = vx0 + 0.5 * h * (ax0 + ax1);
    vy1 = vy0 + 0.5 * h * (ay0 + ay1);
    if ((code = vfs_an_evaluate(c, x1, y1, vx1, vy1, W1, NAN, h, &out->o))) return code;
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

int vfs_an_attempt_xyz(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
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
        if ((code = vfs_an_evaluate(c, q1[0], q1[1], v1[0], v1[1], Wn, q1[2], h, &out->o)))
            return code;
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
    if ((code = vfs_an_evaluate(c, q1[0], q1[1], v1[0], v1[1], Wn, q1[2], h, &out->o))) return code;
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

void vfs_an_work_x(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                   const load_t *f1, double *e) {
    double du = s1->q[0] - s0->q[0];
    e[0] = e[0] - c->m * 0.5 * (f0->gx + f1->gx) * du;
    e[1] = e[1] + c->nb * 0.5 * (s0->o.Fx + s1->o.Fx) * du;
}

void vfs_an_work_xy(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
                    const load_t *f1, double *e) {
    double dx = s1->q[0] - s0->q[0], dy = s1->q[1] - s0->q[1];
    const vfs_response *o0 = &s0->o, *o1 = &s1->o;
    e[0] = e[0] - c->m * (0.5 * (f0->gx + f1->gx) * dx + 0.5 * (f0->gy + f1->gy) * dy);
    e[1] = e[1] + c->nb * 0.5 * ((o0->Fx + o1->Fx) * dx + (o0->Fy + o1->Fy) * dy);
}

void vfs_an_work_xyz(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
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
