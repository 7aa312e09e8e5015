/* The VFS bearing element in plain C99 (see vfs_element.h): a line-by-line port of
 * bearing_model.element.trial (seed Chapter 2, Eq. 2.1-2.32), which stays the specification.
 * Every expression keeps the operand order of the Python reference so that both round alike. */
#include "vfs_element.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define VFS_PI 3.141592653589793 /* math.pi */

/* ---- hypot as Python's math.hypot (CPython vector_norm for two coordinates) ---------------- */

#if defined(__GNUC__) || defined(__clang__)
#define VFS_INLINE static inline __attribute__((always_inline))
#else
#define VFS_INLINE static inline
#endif

/* sqrt(a^2 + b^2) for 0 <= a, b < 1 scaled by a power of two so that max(a, b) >= 0.5: the
 * lossless squaring and summation of CPython's vector_norm, then its differential correction. */
VFS_INLINE double hypot_scaled(double a, double b) {
    const double T27 = 134217729.0; /* 2^27 + 1 (Veltkamp split) */
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0, oldcsum, t, hi, lo, h, x;
    double vec[2];
    int i;
    vec[0] = a;
    vec[1] = b;
    for (i = 0; i < 2; i++) {
        x = vec[i];
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = hi * hi;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
        x = 2.0 * hi * lo;
        oldcsum = csum;
        csum += x;
        frac2 += (oldcsum - csum) + x;
        frac3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    t = h * T27;
    hi = t - (t - h);
    lo = h - hi;
    x = -hi * hi;
    oldcsum = csum;
    csum += x;
    frac1 += (oldcsum - csum) + x;
    x = -2.0 * hi * lo;
    oldcsum = csum;
    csum += x;
    frac2 += (oldcsum - csum) + x;
    x = -lo * lo;
    oldcsum = csum;
    csum += x;
    frac3 += (oldcsum - csum) + x;
    x = csum - 1.0 + (frac1 + frac2 + frac3);
    return h + x / (2.0 * h);
}

static double hypot_general(double x, double y) {
    double max, scale;
    int max_e;
    x = fabs(x);
    y = fabs(y);
    if (isinf(x) || isinf(y)) return INFINITY;
    if (isnan(x) || isnan(y)) return NAN;
    max = x > y ? x : y;
    if (max == 0.0) return 0.0;
    frexp(max, &max_e);
    if (max_e < -1023) return DBL_MIN * hypot_general(x / DBL_MIN, y / DBL_MIN);
    scale = ldexp(1.0, -max_e);
    return hypot_scaled(x * scale, y * scale) / scale;
}

static double pow2i(int e) { /* 2^e for -1022 <= e <= 1023 */
    uint64_t b = (uint64_t)(e + 1023) << 52;
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}

/* The same, with frexp/ldexp done on the bits for normal, not huge arguments and the final
 * division by a power of two done as the (exact) multiplication by its inverse. */
VFS_INLINE double fast_hypot(double x, double y) {
    double max;
    uint64_t bits;
    int e;
    x = fabs(x);
    y = fabs(y);
    if (y == 0.0) return x; /* exact (NaN stays NaN) */
    if (x == 0.0) return y;
    max = x > y ? x : y;
    memcpy(&bits, &max, sizeof bits);
    e = (int)(bits >> 52);
    if (e == 0 || e > 2044 || x + y != x + y) return hypot_general(x, y);
    /* frexp(max) = m 2^(e - 1022), m in [0.5, 1) */
    return hypot_scaled(x * pow2i(1022 - e), y * pow2i(1022 - e)) * pow2i(e - 1022);
}

double vfs_hypot(double x, double y) { return fast_hypot(x, y); }

/* The element's hypot. The radial position r always uses Python's (above): the ring geometry is
 * ill-conditioned in r when the pad has nearly left the outermost ring, and an ulp of r there
 * would move phi by 1e-8 relative. The others (speed, |xi|, slip increment) are by default
 * sqrt(x^2 + y^2) inline (within an ulp of Python's math.hypot; no call, so no spilling of the
 * live registers), libm's hypot outside the range where the squares can neither overflow nor
 * lose precision to underflow. With -DVFS_EXACT_HYPOT they use Python's too, for results
 * bit-identical to the Python reference (tests/test_kernel_c.py). */
#ifdef VFS_EXACT_HYPOT
#define HYPOT fast_hypot
#else
VFS_INLINE double quick_hypot(double x, double y) {
    double ax = fabs(x), ay = fabs(y), m = ax > ay ? ax : ay;
    if (ay == 0.0) return ax; /* hypot(x, +-0) = |x| exactly (C99 F.9.4.3) */
    if (ax == 0.0) return ay;
    if (m < 1e150 && m > 1e-140) return sqrt(x * x + y * y);
    return hypot(x, y); /* also inf and NaN */
}
#define HYPOT quick_hypot
#endif

/* ---- friction laws: one case per kind ------------------------------------------------------ */

/* Does a law of this kind depend on the normal force (re-evaluated in each Newton iteration)? */
static int law_depends_on_normal(int kind) { return kind == VFS_LAW_PTV; /* the pressure */ }

static int law_known(int kind) { return kind == VFS_LAW_EXP || kind == VFS_LAW_PTV; }

/* The heat kernel tau^-1/2 as HEAT_DIRECT delta + sum w_m exp(-s_m tau) (friction.HEAT_RATES,
 * HEAT_GAINS = w_m/s_m, HEAT_DIRECT: the same numbers, from vfs_laws.h, the same operations). */
static const double HEAT_GAINS[VFS_HEAT_MODES] = VFS_HEAT_GAINS;

/* The part of a VFS_LAW_PTV law that is fixed within a trial (friction.PTV.evaluate_ptv):
 * m = mu_ref k_T k_v and m_v = mu_ref k_T dk_v/dv at sliding speed `speed` [m/s] and the
 * committed surface temperature `temp` [degC]. */
static void ptv_fixed(const vfs_law *law, double speed, double temp, double *m, double *m_v) {
    const double mu_ref = law->p[0], rate = law->p[2];
    const int sw = (int)law->p[3];
    double kt, kv, dkv;
    kt = (sw & VFS_PTV_TEMPERATURE)
             ? VFS_PTV_TEMPERATURE_GAIN * (exp(VFS_PTV_LN07 * (temp / VFS_PTV_TEMPERATURE_SCALE)) +
                                           VFS_PTV_TEMPERATURE_OFFSET)
             : 1.0;
    if (sw & VFS_PTV_VELOCITY) {
        double e = exp(-rate * speed);
        kv = 1.0 - VFS_PTV_VELOCITY_DROP * e;
        dkv = VFS_PTV_VELOCITY_DROP * rate * e;
    } else {
        kv = 1.0;
        dkv = 0.0;
    }
    *m = mu_ref * kt * kv;
    *m_v = mu_ref * kt * dkv;
}

/* mu [-], dmu/dv [s/m] and dmu/dN [1/N] of one ring's law at sliding speed `speed` [m/s] and
 * normal force `N` [N] (contact pressure N inv_pad [Pa]); a VFS_LAW_PTV law from its fixed part
 * `m`, `m_v` (ptv_fixed). Returns 0, or -1 for an unknown kind. */
VFS_INLINE int law_eval(const vfs_law *law, double speed, double N, double inv_pad,
                        const double *m, const double *m_v, double *mu, double *dmu_dv,
                        double *dmu_dn) {
    switch (law->kind) {
    case VFS_LAW_EXP: {
        const double mu_fast = law->p[0], drop = law->p[1], rate = law->p[2];
        if (drop == 0.0) { /* Coulomb: the same values as below, without exp */
            *mu = mu_fast;
            *dmu_dv = 0.0;
        } else {
            double e = exp(-rate * speed);
            *mu = mu_fast - drop * e;
            *dmu_dv = drop * rate * e;
        }
        *dmu_dn = 0.0;
        return 0;
    }
    case VFS_LAW_PTV: { /* friction.PTV.evaluate_ptv, the pressure part */
        if ((int)law->p[3] & VFS_PTV_PRESSURE) {
            double kp = exp(VFS_PTV_LN07 * ((N * inv_pad - law->p[1]) / VFS_PTV_PRESSURE_SCALE));
            *mu = *m * kp;
            *dmu_dv = *m_v * kp;
            *dmu_dn = *m * (kp * (VFS_PTV_LN07 / VFS_PTV_PRESSURE_SCALE)) * inv_pad;
        } else {
            *mu = *m;
            *dmu_dv = *m_v;
            *dmu_dn = 0.0;
        }
        return 0;
    }
    default:
        return -1;
    }
}

/* The ring whose law supplies the thermal properties (the first VFS_LAW_PTV ring), or -1: the
 * bearing then keeps no law state. */
static int heat_ring(const vfs_params *p) {
    int k;
    for (k = 0; k < p->n_rings; k++)
        if (p->law[k].kind == VFS_LAW_PTV) return k;
    return -1;
}

/* Kumar's semi-infinite solid, recursively (friction.heat_step): the law state dt [s] after
 * `from` under the heat flux q [W/m^2]; `to` may be `from`. */
static void heat_step(const double *from, double q, double dt, double scale, double *to) {
    double a, d, sq, total;
    int m;
    if (!(dt > 0.0)) {
        if (to != from) memcpy(to, from, (1 + VFS_HEAT_MODES) * sizeof *to);
        return;
    }
    a = -expm1(-VFS_HEAT_RATE0 * dt);
    d = exp(-VFS_HEAT_RATE0 * dt);
    sq = scale * q;
    total = scale * VFS_HEAT_DIRECT * q;
    for (m = 0; m < VFS_HEAT_MODES; m++) {
        double g = d * from[1 + m] + HEAT_GAINS[m] * sq * a, d2, d3;
        to[1 + m] = g;
        total += g;
        d2 = d * d;
        d3 = d2 * d;
        a = a * ((1.0 + d + d2) * (1.0 + d3));
        d = d3 * d3;
    }
    to[0] = total;
}

/* The friction-law state of the trial, once the response has converged, `dt` [s] after the
 * committed state. A bearing with a VFS_LAW_PTV ring (`hk` >= 0: its thermal properties) heats
 * the centre of the sliding surface while the pad covers it (r < r0 sqrt(pi)/2) and slides:
 * flux mu_c p |v|, mu_c the law of ring 0 at the committed temperature `temp`, p = N/(pi r0^2)
 * (element._heated). Other kinds carry the committed law state over. */
static void law_update(const vfs_params *p, const vfs_state *committed, int hk, int sliding,
                       double r, double speed, double N, double inv_pad, const double *m0,
                       const double *mv0, double dt, vfs_state *trial) {
    const vfs_law *hl;
    double q = 0.0, scale;
    if (hk < 0) {
        if (trial != committed) memcpy(trial->law, committed->law, sizeof trial->law);
        return;
    }
    hl = &p->law[hk];
    if (sliding && r < VFS_PTV_COVER * p->r0 && speed > 0.0) {
        double pressure = N * inv_pad, mu_c, dv, dn;
        if (law_eval(&p->law[0], speed, N, inv_pad, m0, mv0, &mu_c, &dv, &dn)) mu_c = 0.0;
        q = mu_c * pressure * speed;
    }
    scale = sqrt(hl->p[4] / VFS_PI) / hl->p[5];
    heat_step(committed->law, q, dt, scale, trial->law);
    if (trial != committed)
        memcpy(trial->law + 1 + VFS_HEAT_MODES, committed->law + 1 + VFS_HEAT_MODES,
               (VFS_LAW_STATE_MAX - 1 - VFS_HEAT_MODES) * sizeof trial->law[0]);
}

/* phi = sum A_i mu_i / A and its derivatives with respect to r, speed and N (element's
 * _friction_sums; phi_r and phi_v, which only the tangent needs, are 0 unless `tangent`).
 * Returns 0, or -1 for an unknown law kind. */
VFS_INLINE int friction_sums(const vfs_params *p, const double *areas, const double *slopes,
                             double speed, double N, const double *pm, const double *pv,
                             double inv_pad,
                             double *phi, double *phi_r, double *phi_v, double *phi_n,
                             const int tangent) {
    double f = 0.0, fr = 0.0, fv = 0.0, fn = 0.0, mu, dv, dn;
    int k;
    for (k = 0; k < p->n_rings; k++) {
        double a = areas[k], s = slopes[k];
        if (a == 0.0 && s == 0.0) continue;
        if (law_eval(&p->law[k], speed, N, inv_pad, pm + k, pv + k, &mu, &dv, &dn)) return -1;
        f += a * mu;
        if (tangent) {
            fr += s * mu;
            fv += a * dv;
        }
        fn += a * dn;
    }
    *phi = f * inv_pad;
    *phi_r = fr * inv_pad;
    *phi_v = fv * inv_pad;
    *phi_n = fn * inv_pad;
    return 0;
}

/* ---- geometry (bearing_model.geometry.ring_overlaps) --------------------------------------- */

VFS_INLINE double ring_overlaps(double r, const double *radii, int nr, double r0, double pad,
                                double *areas, double *slopes) {
    double prev_a = 0.0, prev_d = 0.0, unc;
    int k;
    for (k = 0; k < nr; k++) {
        double ri = radii[k], a, d;
        if (r <= fabs(ri - r0)) {
            double m = ri < r0 ? ri : r0;
            a = VFS_PI * m * m;
            d = 0.0;
        } else if (r >= ri + r0) {
            a = 0.0;
            d = 0.0;
        } else {
            /* the lens in well-conditioned form (geometry.circle_intersection): half chord h and
             * the signed distances d1, d2 of the chord from the two centres */
            double e = ri - r0, s = ri + r0;
            double q = ((r + e) / (2.0 * r)) * ((r - e) / (2.0 * r));
            double h2 = (s - r) * (s + r) * q;
            double h = h2 > 0.0 ? sqrt(h2) : 0.0;
            double dd = e * s / (2.0 * r);
            a = ri * ri * atan2(h, 0.5 * r + dd) + r0 * r0 * atan2(h, 0.5 * r - dd) - r * h;
            d = -2.0 * h;
        }
        areas[k] = a - prev_a;
        slopes[k] = d - prev_d;
        prev_a = a;
        prev_d = d;
    }
    unc = 1.0 - prev_a / pad;
    return unc > 0.0 ? unc : 0.0;
}

/* ---- the element --------------------------------------------------------------------------- */

/* (g / norm) (x, y): a derivative g with respect to norm = |(x, y)| carried to x and y
 * (d norm / dx = x / norm); 0 at norm 0. */
VFS_INLINE void along(double g, double norm, double x, double y, double *ox, double *oy) {
    if (norm > 0.0) {
        const double a = g / norm;
        *ox = a * x;
        *oy = a * y;
    } else {
        *ox = *oy = 0.0;
    }
}

static void uplift(vfs_response *o, double W, double r, double unc, double kzx, double kzy,
                   double kzz) {
    const vfs_response lifted = {.W = W, .r = r, .uncovered = unc, .uplift = 1, .kzx = kzx,
                                 .kzy = kzy, .kzz = kzz}; /* every other field 0 */
    *o = lifted;
}

static void uplift_state(const vfs_params *p, const vfs_state *st, int hk, double ux, double uy,
                         double dt, vfs_state *tr) {
    double slip = st->slip, work = st->work;
    law_update(p, st, hk, 0, 0.0, 0.0, 0.0, 0.0, NULL, NULL, dt, tr); /* no heat, time passes */
    tr->upx = ux;
    tr->upy = uy;
    tr->slip = slip;
    tr->work = work;
}

/* vfs_trial; with tangent = 0 (histories) the tangent fields kxx..kyz are not computed (not set).
 * Inlined into both callers so that the switch costs nothing. */
VFS_INLINE int trial(const vfs_params *p, const double pad, const double inv_pad,
                     const vfs_state *st, double ux, double uy, double vx, double vy, double W,
                     double uz, double dt, vfs_response *out, vfs_state *tr, const int tangent) {
    const double R = p->R, ke = p->ke, r0 = p->r0;
    int n_dep = p->n_dep;
    const double upx = st->upx, upy = st->upy;
    double areas[VFS_MAX_RINGS], slopes[VFS_MAX_RINGS];
    double r, c, dc_x, dc_y, iRx, iRy, sq, dW_x = 0.0, dW_y = 0.0, dW_z = 0.0, unc;
    double speed, ex, ey, hx, hy, N, phi, phi_r, phi_v, phi_n, tol;
    double k2x = 0.0, k2y = 0.0, kex = 0.0, key = 0.0, s = 0.0, fyld = 0.0, nx = 0.0, ny = 0.0;
    double fx = 0.0, fy = 0.0, fnx = 0.0, fny = 0.0, dres = 1.0;
    double new_upx, new_upy, dwork, dslip, mu_mob, temp = 0.0;
    double pm[VFS_MAX_RINGS], pv[VFS_MAX_RINGS]; /* fixed parts of VFS_LAW_PTV laws */
    int it = 0, plastic = 0, k, hk;

    out->iterations = 0;
    out->err_value = NAN;
    if (p->n_rings < 0 || p->n_rings > VFS_MAX_RINGS) {
        out->err_value = -1.0;
        return VFS_ERR_PARAMS;
    }
    for (k = 0; k < p->n_rings && !n_dep; k++) n_dep = law_depends_on_normal(p->law[k].kind);
    hk = n_dep ? heat_ring(p) : -1; /* a PTV ring makes n_dep */
    if (hk >= 0) temp = p->law[hk].p[6] + st->law[0];
    if (ux * 0.0 + uy * 0.0 + vx * 0.0 + vy * 0.0 != 0.0) return VFS_ERR_INPUT_U; /* inf, NaN */
    r = fast_hypot(ux, uy); /* as Python: the ring geometry can be ill-conditioned in r */
    if (r >= R) {
        out->err_value = r;
        return VFS_ERR_GEOMETRY;
    }
    if (p->flat) {
        c = 1.0;
        dc_x = dc_y = 0.0;
        iRx = iRy = 0.0;
        sq = INFINITY;
    } else {
        sq = sqrt(R * R - r * r);
        c = sq / R;
        dc_x = tangent ? -ux / (R * sq) : 0.0;
        dc_y = tangent ? -uy / (R * sq) : 0.0;
        iRx = 1.0 / sqrt(R * R - uy * uy);
        iRy = 1.0 / sqrt(R * R - ux * ux);
    }
    if (p->vertical == VFS_VERTICAL_DISPLACEMENT) {
        double dz, dzx, dzy, kv;
        if (!isfinite(uz)) {
            out->err_value = uz;
            return VFS_ERR_INPUT_UZ;
        }
        if (p->flat) {
            dz = uz;
            dzx = 0.0;
            dzy = 0.0;
        } else {
            dz = uz + (R - sq);
            dzx = ux / sq;
            dzy = uy / sq;
        }
        kv = dz >= 0.0 ? p->kc : p->kt;
        W = kv * dz;
        dW_x = kv * dzx;
        dW_y = kv * dzy;
        dW_z = kv;
    } else if (!isfinite(W)) {
        out->err_value = W;
        return VFS_ERR_INPUT_W;
    }

    unc = ring_overlaps(r, p->radii, p->n_rings, r0, pad, areas, slopes);
    if (W <= 0.0) {
        uplift(out, W, r, unc, dW_x, dW_y, dW_z);
        uplift_state(p, st, hk, ux, uy, dt, tr);
        return VFS_OK;
    }

    speed = HYPOT(vx, vy);
    if (hk >= 0)
        for (k = 0; k < p->n_rings; k++)
            if (p->law[k].kind == VFS_LAW_PTV) ptv_fixed(&p->law[k], speed, temp, pm + k, pv + k);
    ex = ux - upx;
    ey = uy - upy;
    hx = ux * iRx;
    hy = uy * iRy;
    N = W * c;
    if (friction_sums(p, areas, slopes, speed, N, pm, pv, inv_pad, &phi, &phi_r, &phi_v, &phi_n,
                      tangent))
        goto bad_law;
    tol = p->tol * W;
    for (;;) {
        double xix, xiy, res;
        it++;
        if (n_dep && it > 1) {
            if (friction_sums(p, areas, slopes, speed, N, pm, pv, inv_pad, &phi, &phi_r, &phi_v,
                              &phi_n, tangent))
                goto bad_law;
        }
        k2x = N * iRx;
        k2y = N * iRy;
        kex = ke - k2x;
        key = ke - k2y;
        if (kex <= 0.0 || key <= 0.0) {
            out->err_value = k2x;
            return VFS_ERR_STIFFNESS;
        }
        xix = kex * ex;
        xiy = key * ey;
        s = HYPOT(xix, xiy);
        fyld = N * phi;
        plastic = s > fyld && s > 0.0;
        if (plastic) {
            double t, dfyld_n;
            nx = xix / s;
            ny = xiy / s;
            fx = fyld * nx + k2x * ux;
            fy = fyld * ny + k2y * uy;
            t = (ny * (-ex * iRx) - nx * (-ey * iRy)) / s;
            dfyld_n = phi + N * phi_n;
            fnx = dfyld_n * nx + fyld * ny * t + hx;
            fny = dfyld_n * ny - fyld * nx * t + hy;
        } else {
            fx = xix + k2x * ux;
            fy = xiy + k2y * uy;
            fnx = upx * iRx;
            fny = upy * iRy;
        }
        res = N - (W * c + fx * hx + fy * hy);
        dres = 1.0 - (hx * fnx + hy * fny);
        if (fabs(res) <= tol) break;
        if (it >= p->max_iter) {
            out->iterations = it;
            out->err_value = fabs(res) / W;
            return VFS_ERR_CONVERGENCE;
        }
        N -= res / dres;
        if (N <= 0.0) {
            uplift(out, W, r, unc, dW_x, dW_y, dW_z);
            uplift_state(p, st, hk, ux, uy, dt, tr);
            return VFS_OK;
        }
    }

    if (plastic) {
        double s_over = s - fyld, dupx = s_over / kex * nx, dupy = s_over / key * ny;
        new_upx = upx + dupx;
        new_upy = upy + dupy;
        dwork = fyld * (nx * dupx + ny * dupy);
        dslip = HYPOT(dupx, dupy);
        mu_mob = phi;
    } else {
        new_upx = upx;
        new_upy = upy;
        dwork = dslip = 0.0;
        mu_mob = s / N;
    }
    if (tangent) {
        double ax = N * uy * iRx * iRx * iRx; /* d(N/Rx)/duy */
        double ay = N * ux * iRy * iRy * iRy; /* d(N/Ry)/dux */
        double kxx, kxy, kyx, kyy, cxx, cxy, cyx, cyy, gx, gy, dnx, dny, dnz, dnvx, dnvy;
        if (plastic) {
            /* dn/du = P J, P = (I - n n^T)/s, J = dxi/du */
            double j00 = kex, j01 = -ax * ex, j10 = -ay * ey, j11 = key;
            double t0 = (ny * j00 - nx * j10) / s, t1 = (ny * j01 - nx * j11) / s;
            double dfx, dfy, dvx, dvy;
            along(N * phi_r, r, ux, uy, &dfx, &dfy);
            kxx = dfx * nx + fyld * ny * t0 + k2x;
            kxy = dfy * nx + fyld * ny * t1 + ax * ux;
            kyx = dfx * ny - fyld * nx * t0 + ay * uy;
            kyy = dfy * ny - fyld * nx * t1 + k2y;
            along(N * phi_v, speed, vx, vy, &dvx, &dvy);
            cxx = nx * dvx;
            cxy = nx * dvy;
            cyx = ny * dvx;
            cyy = ny * dvy;
        } else {
            kxx = ke;
            kxy = ax * upx;
            kyx = ay * upy;
            kyy = ke;
            cxx = cxy = cyx = cyy = 0.0;
        }
        /* normal-force coupling: N = g(u, F(u, N)) -> dN/du = (g_u + h^T Phi_u)/(1 - h^T Phi_N) */
        gx = W * dc_x + fx * iRx + fy * uy * ux * iRy * iRy * iRy + c * dW_x;
        gy = W * dc_y + fx * ux * uy * iRx * iRx * iRx + fy * iRy + c * dW_y;
        dnx = (gx + hx * kxx + hy * kyx) / dres;
        dny = (gy + hx * kxy + hy * kyy) / dres;
        dnz = c * dW_z / dres;
        dnvx = (hx * cxx + hy * cyx) / dres;
        dnvy = (hx * cxy + hy * cyy) / dres;
        out->kxx = kxx + fnx * dnx;
        out->kxy = kxy + fnx * dny;
        out->kyx = kyx + fny * dnx;
        out->kyy = kyy + fny * dny;
        out->cxx = cxx + fnx * dnvx;
        out->cxy = cxy + fnx * dnvy;
        out->cyx = cyx + fny * dnvx;
        out->cyy = cyy + fny * dnvy;
        out->kxz = fnx * dnz;
        out->kyz = fny * dnz;
    }
    out->Fx = fx;
    out->Fy = fy;
    out->N = N;
    out->W = W;
    out->mu = mu_mob;
    out->r = r;
    out->uncovered = unc;
    out->sliding = plastic;
    out->uplift = 0;
    out->kzx = dW_x;
    out->kzy = dW_y;
    out->kzz = dW_z;
    out->iterations = it;
    out->pad_ = 0;
    out->err_value = 0.0;
    {
        double slip = st->slip + dslip, work = st->work + dwork;
        law_update(p, st, hk, plastic, r, speed, N, inv_pad, pm, pv, dt, tr);
        tr->upx = new_upx;
        tr->upy = new_upy;
        tr->slip = slip;
        tr->work = work;
    }
    return VFS_OK;

bad_law:
    for (k = 0; k < p->n_rings; k++)
        if (!law_known(p->law[k].kind)) break;
    out->err_value = (double)k;
    return VFS_ERR_PARAMS;
}

int vfs_trial(const vfs_params *p, const vfs_state *committed, double ux, double uy, double vx,
              double vy, double W, double uz, double dt, vfs_response *out,
              vfs_state *trial_state) {
    const double pad = VFS_PI * p->r0 * p->r0; /* Params.pad */
    return trial(p, pad, 1.0 / pad, committed, ux, uy, vx, vy, W, uz, dt, out, trial_state, 1);
}

int vfs_advance(const vfs_params *p, vfs_state *state, const double u0[VFS_ADVANCE_INPUTS],
                const double u1[VFS_ADVANCE_INPUTS], double h, long n, vfs_response *out,
                long *err_sub) {
    const double pad = VFS_PI * p->r0 * p->r0, inv_pad = 1.0 / pad;
    double d[VFS_ADVANCE_INPUTS];
    vfs_state s = *state;
    long j;
    int k, code;
    *err_sub = 0;
    if (n <= 1) { /* the inputs themselves: u0 + 1 (u1 - u0) may differ from u1 in the last bit */
        code = trial(p, pad, inv_pad, &s, u1[0], u1[1], u1[2], u1[3], u1[4], NAN, h, out, &s, 1);
        if (code != VFS_OK) {
            *err_sub = 1;
            return code;
        }
    } else {
        for (k = 0; k < VFS_ADVANCE_INPUTS; k++) d[k] = u1[k] - u0[k];
        for (j = 1; j <= n; j++) {
            double sj = (double)j / (double)n;
            code = trial(p, pad, inv_pad, &s, u0[0] + sj * d[0], u0[1] + sj * d[1],
                         u0[2] + sj * d[2], u0[3] + sj * d[3], u0[4] + sj * d[4], NAN,
                         h / (double)n, out, &s, j == n); /* the tangent of the last only */
            if (code != VFS_OK) {
                *err_sub = j;
                return code;
            }
        }
    }
    *state = s;
    return VFS_OK;
}

/* ---- parameters, histories, ABI ------------------------------------------------------------ */

double vfs_law_mu_high(const vfs_law *law) {
    double m, m_v;
    switch (law->kind) {
    case VFS_LAW_EXP: return law->p[0];
    case VFS_LAW_PTV: /* friction.PTV.evaluate_ptv(inf, p_ref, temperature0): k_p = 1 */
        ptv_fixed(law, INFINITY, law->p[6], &m, &m_v);
        return m; /* times k_p = exp(0) = 1 */
    default: return NAN;
    }
}

/* The invariants of one ring's law (finite parameters; mu >= 0 at every speed; a PTV law's
 * switches are bits of VFS_PTV_*, its thermal properties > 0). */
static int law_ok(const vfs_law *law) {
    int j;
    for (j = 0; j < VFS_LAW_PARAM_MAX; j++)
        if (!isfinite(law->p[j])) return 0;
    switch (law->kind) {
    case VFS_LAW_EXP: /* mu ranges from p[0] - p[1] (v = 0) to p[0] (v -> inf) */
        return law->p[0] >= 0.0 && law->p[0] - law->p[1] >= 0.0 && law->p[2] >= 0.0;
    case VFS_LAW_PTV: {
        const double sw = law->p[3];
        const double all = VFS_PTV_PRESSURE + VFS_PTV_TEMPERATURE + VFS_PTV_VELOCITY;
        return law->p[0] >= 0.0 && law->p[2] >= 0.0 && sw == floor(sw) && sw >= 0.0 &&
               sw <= all && law->p[4] > 0.0 && law->p[5] > 0.0;
    }
    default:
        return 0;
    }
}

int vfs_check_params(const vfs_params *p, int *where) {
    int k;
    *where = -1;
    if (p->n_rings < 1 || p->n_rings > VFS_MAX_RINGS || !(p->r0 > 0.0) || !isfinite(p->r0) ||
        !(p->ke > 0.0) || !isfinite(p->ke) || p->max_iter < 1 || !(p->R > 0.0) ||
        (p->flat != 0 && p->flat != 1) || (!p->flat && !isfinite(p->R)) ||
        (p->n_dep != 0 && p->n_dep != 1) || !(p->tol > 0.0) || !isfinite(p->tol) ||
        !(p->kc >= 0.0) || !isfinite(p->kc) || !(p->kt >= 0.0) || !isfinite(p->kt) ||
        (p->vertical != VFS_VERTICAL_LOAD && p->vertical != VFS_VERTICAL_DISPLACEMENT))
        return VFS_ERR_PARAMS;
    for (k = 0; k < p->n_rings; k++) {
        if (!law_known(p->law[k].kind) || !law_ok(&p->law[k]) || !(p->radii[k] > 0.0) ||
            !isfinite(p->radii[k]) || (k > 0 && !(p->radii[k] > p->radii[k - 1]))) {
            *where = k;
            return VFS_ERR_PARAMS;
        }
    }
    return VFS_OK;
}

int vfs_history(const vfs_params *p, long n, const double *ux, const double *uy,
                const double *vx, const double *vy, const double *W, const double *uz,
                const double *dt, vfs_state *state, double *out, long *err_row,
                double *err_val) {
    const double pad = VFS_PI * p->r0 * p->r0, inv_pad = 1.0 / pad;
    vfs_response resp;
    long i;
    int where, code = vfs_check_params(p, &where), hk = heat_ring(p);
    const double t0 = hk >= 0 ? p->law[hk].p[6] : NAN;
    *err_row = -1;
    *err_val = 0.0;
    if (code != VFS_OK) {
        *err_val = where;
        return code;
    }
    for (i = 0; i < n; i++) {
        code = trial(p, pad, inv_pad, state, ux[i], uy[i], vx[i], vy[i], W[i], uz ? uz[i] : NAN,
                     dt ? dt[i] : 0.0, &resp, state, 0);
        if (code != VFS_OK) {
            *err_row = i;
            *err_val = resp.err_value;
            return code;
        }
        out[0 * n + i] = resp.Fx;
        out[1 * n + i] = resp.Fy;
        out[2 * n + i] = resp.N;
        out[3 * n + i] = resp.W;
        out[4 * n + i] = resp.mu;
        out[5 * n + i] = resp.r;
        out[6 * n + i] = resp.uncovered;
        out[7 * n + i] = resp.sliding ? 1.0 : 0.0;
        out[8 * n + i] = resp.uplift ? 1.0 : 0.0;
        out[9 * n + i] = state->slip;
        out[10 * n + i] = state->work;
        out[11 * n + i] = hk >= 0 ? t0 + state->law[0] : NAN;
    }
    return VFS_OK;
}

long vfs_abi(int what) {
    static const long facts[] = {VFS_ABI_VERSION, (long)sizeof(vfs_params),
                                 (long)sizeof(vfs_state), (long)sizeof(vfs_response),
                                 VFS_MAX_RINGS, VFS_LAW_PARAM_MAX, VFS_LAW_STATE_MAX,
                                 VFS_LAW_EXP, VFS_LAW_PTV, VFS_HEAT_MODES};
    return what >= 0 && what < (int)(sizeof facts / sizeof facts[0]) ? facts[what] : -1;
}
