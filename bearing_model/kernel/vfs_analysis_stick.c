/* The stick model of the compiled driver (see vfs_analysis_internal.h): the shear building's
 * Newton condensed onto the bearing dofs and its energy increments, line by line as
 * bearing_model.analysis.stick (stick_loop's attempt and work). */
#include "vfs_analysis_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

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

int vfs_an_attempt_stick(ctx_t *c, const state_t *s, const load_t *f1, double h, const nm_t *k,
                         int level, state_t *out, int *iters, double *resid, int *ok) {
    const int nd = c->nd, iy = c->iy, bi = c->bi, max_iter = c->j->max_iter;
    const double nb = c->nb, tolF = c->tolF, W1 = vfs_an_load_w(c, f1);
    const double c0 = k->c0, c1 = k->c1, c2 = k->c2;
    const double *z0 = s->q, *v0 = s->q + nd, *a0 = s->q + 2 * nd;
    double *z1 = out->q, *v1 = out->q + nd, *a1 = out->q + 2 * nd;
    int inv_code = VFS_AN_OK;
    const double *Kinv = level_inverse(c, level, k, &inv_code), *K = c->j->K, *C = c->j->C;
    const double *md = c->j->mdiag;
    const double sx = Kinv ? Kinv[0] : 0.0, sy = Kinv && bi ? Kinv[(long)iy * nd + iy] : 1.0;
    double *as_ = c->as_, *vs = c->vs, *rl = c->rl, *zf = c->zf;
    const vfs_response *o0 = &s->o, *o = &out->o;
    double zfx, z0x, vsx, v0x, zfy, z0y, vsy, v0y, fx0, fy0, kxx;
    double r1, r2, ux, uy, vx, vy, gx, gy;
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
        r1 = zfx - z0x - sx * fx0;
        r2 = zfy - z0y - sy * fy0;
        vfs_an_newton2(o0, nb, c1, 1.0, sx, sy, -r1, -r2, &dxs, &dys);
        ux = z0x + dxs;
        uy = z0y + dys;
        dxs = dys = 0.0;
    } else {
        ux = z0x + (zfx - z0x - sx * fx0) / (1.0 + sx * kxx);
        uy = 0.0;
    }
    gx = gy = INFINITY;
    out->o = *o0;
    for (it = 0; it < max_iter + 1; it++) {
        vx = vsx + c1 * (ux - z0x);
        vy = bi ? vsy + c1 * (uy - z0y) : 0.0;
        if ((code = vfs_an_evaluate(c, ux, uy, vx, vy, W1, NAN, h, &out->o))) return code;
        gx = ux - zfx + sx * nb * o->Fx;
        gy = bi ? (uy - zfy + sy * nb * o->Fy) : 0.0;
        if (fabs(gx) <= tolF * sx && fabs(gy) <= tolF * sy) break;
        if (it == max_iter) break;
        if (bi) {
            /* backtracking on the force residual (as in the rigid-mass loop) */
            res_now = vfs_an_pymax(fabs(gx) / sx, fabs(gy) / sy);
            if (vfs_an_backtrack(res_now, &res_prev, &lam, xp, yp, dxs, dys, &ux, &uy)) continue;
        }
        kxx = nb * (o->kxx + c1 * o->cxx);
        if (bi) {
            vfs_an_newton2(o, nb, c1, 1.0, sx, sy, gx, gy, &dxs, &dys);
            xp = ux;
            yp = uy;
            ux += dxs;
            uy += dys;
        } else {
            /* g(ux) is increasing: bracket-safeguarded Newton (regula falsi fallback) */
            ux = vfs_an_safe_newton(ux, gx, 1.0 + sx * kxx, &lo, &g_lo, &hi, &g_hi);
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
    *resid = vfs_an_pymax(fabs(gx) / sx, fabs(gy) / sy);
    *iters = (it < max_iter + 1 ? it : max_iter) + 1;
    return VFS_OK;
}

/* e[0] = E_input, e[1] = E_bearing, e[2] = E_damping */
void vfs_an_work_stick(ctx_t *c, const state_t *s0, const state_t *s1, const load_t *f0,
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
