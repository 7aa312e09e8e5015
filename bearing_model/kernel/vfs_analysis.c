/* Time-history analysis in plain C99 (see vfs_analysis.h): a line-by-line port of the reference
 * loops bearing_model.analysis.rigid (x, x-y, x-y-w), .stick (condensed Newton) and
 * .integrator.march (sub-stepping, energy bookkeeping). Every expression keeps the operand order
 * of the Python reference so that both round alike: with the element compiled with
 * -DVFS_EXACT_HYPOT the rigid x and x-y loops reproduce the reference to the last bit. The
 * element is only called (vfs_trial), never copied. This file holds the loads, the records and
 * EDPs, the sub-stepping driver and the entry points; the models' Newton attempts and energy
 * increments are vfs_analysis_rigid.c and vfs_analysis_stick.c (vfs_analysis_internal.h). */
#include "vfs_analysis_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define BETA 0.25
#define GAMMA 0.5

/* Newmark constants of a step h [s] (integrator.newmark). */
static nm_t newmark(double h) {
    nm_t k;
    k.c0 = 1.0 / (BETA * h * h);
    k.c1 = GAMMA / (BETA * h);
    k.c2 = 1.0 / (BETA * h);
    return k;
}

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
    const long s0 = j->step0;
    long i, iters = 0;
    int it = 0, ok = 0, code, level = 0, done;
    load_t f0, f1, fa, fb;
    if (j->q0) memcpy(e, j->e0, sizeof e);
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
                    r->err_step = s0 + i + 1;
                    r->err_t = (double)(s0 + i + 1) * dt;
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
    r->o_end = st->o;
    memcpy(r->e_end, e, sizeof e);
    if (j->q_end) memcpy(j->q_end, st->q, (size_t)c->nq * sizeof(double));
    return VFS_AN_OK;
element_error:
    r->code = code < 0 ? -code : VFS_AN_ERR_ELEMENT;
    r->err_step = code < 0 ? level : s0 + i + 1;
    r->err_t = (double)(s0 + i + 1) * dt;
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
        attempt = vfs_an_attempt_x;
        work = vfs_an_work_x;
        c.bi = 0;
        break;
    case VFS_MODEL_RIGID_XY:
        attempt = vfs_an_attempt_xy;
        work = vfs_an_work_xy;
        c.bi = 1;
        break;
    case VFS_MODEL_RIGID_XYZ:
        if (!(j->params->kc > 0.0)) return bad_input(r, 4);
        attempt = vfs_an_attempt_xyz;
        work = vfs_an_work_xyz;
        interp = interp_xyz;
        c.bi = 1;
        break;
    case VFS_MODEL_STICK:
        nd = j->nd;
        if (nd < 1 || j->L < 1 || (j->bi ? 2 * j->L : j->L) != nd || j->mdiag == NULL ||
            j->K == NULL || j->C == NULL)
            return bad_input(r, 5);
        attempt = vfs_an_attempt_stick;
        work = vfs_an_work_stick;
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
    if (j->q0) { /* resumed: the state where the previous chunk ended */
        memcpy(s[0].q, j->q0, (size_t)c.nq * sizeof(double));
        s[0].o = j->o0;
    } else { /* the initial state: at rest, committed */
        const double agx0 = j->agx[0], agy0 = j->agy ? j->agy[0] : 0.0;
        const double W0 = c.use_w ? j->W[0] : j->weight;
        if (j->model == VFS_MODEL_RIGID_XYZ) {
            const double w0 = c.m * j->gravity / c.nb / j->params->kc;
            code = vfs_an_evaluate(&c, 0.0, 0.0, 0.0, 0.0, j->weight, w0, 0.0, &s[0].o);
            s[0].q[6] = w0;
            s[0].q[7] = 0.0;
            s[0].q[8] = j->agz ? j->agz[0] : 0.0;
        } else {
            code = vfs_an_evaluate(&c, 0.0, 0.0, 0.0, 0.0, W0, NAN, 0.0, &s[0].o);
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
    static const long facts[] = {VFS_ANALYSIS_ABI_VERSION, (long)sizeof(vfs_job),
                                 (long)sizeof(vfs_histories), (long)sizeof(vfs_result),
                                 VFS_ABI_VERSION};
    return what >= 0 && what < (int)(sizeof facts / sizeof facts[0]) ? facts[what] : -1;
}
