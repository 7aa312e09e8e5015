/* Compiled fast path of the VFS element: a line-by-line port of bearing_model.element.trial for
 * the built-in friction laws (mu = mu_fast - drop exp(-rate v)) and load-controlled vertical
 * behaviour. Loaded with ctypes by bearing_model/fast.py; the Python reference stays the
 * specification and the tests check both agree to 1e-9 (observed: a few ulp).
 *
 * out has 11 columns per row: Fx Fy N W mu r uncovered sliding uplift slip work.
 * Returns 0 (ok) or an error code, with *err_row and *err_val set. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define OK 0
#define ERR_GEOMETRY 1
#define ERR_CONVERGENCE 2
#define ERR_STIFFNESS 3

static void put(double *o, double fx, double fy, double n, double w, double mu, double sl,
                double up, double slip, double work) {
    o[0] = fx; o[1] = fy; o[2] = n; o[3] = w; o[4] = mu; o[7] = sl; o[8] = up; o[9] = slip;
    o[10] = work;
}

int vfs_history(double R, int flat, double r0, int nr, const double *radii, const double *mu_fast,
                const double *drop, const double *rate, double ke, int max_iter, double tol_rel,
                long n, const double *ux, const double *uy, const double *vx, const double *vy,
                const double *Wa, const double *st0, double *out, double *st_out, long *err_row,
                double *err_val) {
    const double pi = 3.141592653589793;
    const double pad = pi * r0 * r0;
    const double inv_pad = 1.0 / pad;
    double upx = st0[0], upy = st0[1], slip = st0[2], work = st0[3];
    double areas[64], slopes[64];
    int code = OK;
    if (nr > 64) return -1;
    for (long i = 0; i < n; i++) {
        double x = ux[i], y = uy[i], W = Wa[i];
        double *o = out + 11 * i;
        double r = hypot(x, y);
        double c, iRx, iRy;
        if (r >= R) { code = ERR_GEOMETRY; *err_row = i; *err_val = r; goto done; }
        if (flat) {
            c = 1.0; iRx = 0.0; iRy = 0.0;
        } else {
            double sq = sqrt(R * R - r * r);
            c = sq / R;
            iRx = 1.0 / sqrt(R * R - y * y);
            iRy = 1.0 / sqrt(R * R - x * x);
        }
        double prev_a = 0.0, prev_d = 0.0;
        for (int k = 0; k < nr; k++) {
            double ri = radii[k], a, d;
            if (r <= fabs(ri - r0)) {
                double m = ri < r0 ? ri : r0;
                a = pi * m * m; d = 0.0;
            } else if (r >= ri + r0) {
                a = 0.0; d = 0.0;
            } else {
                double kk = (-r + ri + r0) * (r + ri - r0) * (r - ri + r0) * (r + ri + r0);
                double sk = kk > 0.0 ? sqrt(kk) : 0.0;
                double c1 = (r * r + ri * ri - r0 * r0) / (2.0 * r * ri);
                double c2 = (r * r + r0 * r0 - ri * ri) / (2.0 * r * r0);
                c1 = c1 > 1.0 ? 1.0 : (c1 < -1.0 ? -1.0 : c1);
                c2 = c2 > 1.0 ? 1.0 : (c2 < -1.0 ? -1.0 : c2);
                a = ri * ri * acos(c1) + r0 * r0 * acos(c2) - 0.5 * sk;
                d = -sk / r;
            }
            areas[k] = a - prev_a; slopes[k] = d - prev_d;
            prev_a = a; prev_d = d;
        }
        double unc = 1.0 - prev_a / pad;
        if (unc < 0.0) unc = 0.0;
        o[5] = r; o[6] = unc;
        if (W <= 0.0) {
            upx = x; upy = y;
            put(o, 0.0, 0.0, 0.0, W, 0.0, 0.0, 1.0, slip, work);
            continue;
        }
        double speed = hypot(vx[i], vy[i]);
        double ex = x - upx, ey = y - upy, hx = x * iRx, hy = y * iRy;
        double N = W * c, phi = 0.0;
        for (int k = 0; k < nr; k++) {
            if (areas[k] == 0.0 && slopes[k] == 0.0) continue;
            double mu = mu_fast[k] - drop[k] * exp(-rate[k] * speed);
            phi += areas[k] * mu;
        }
        phi = phi * inv_pad;
        double tol = tol_rel * W;
        int it = 0, plastic = 0, uplift = 0;
        double fx = 0, fy = 0, s = 0, fyld = 0, nx = 0, ny = 0, kex = 0, key = 0;
        for (;;) {
            it++;
            double k2x = N * iRx, k2y = N * iRy, fnx, fny;
            kex = ke - k2x; key = ke - k2y;
            if (kex <= 0.0 || key <= 0.0) { code = ERR_STIFFNESS; *err_row = i; *err_val = k2x; goto done; }
            double xix = kex * ex, xiy = key * ey;
            s = hypot(xix, xiy);
            fyld = N * phi;
            plastic = s > fyld && s > 0.0;
            if (plastic) {
                nx = xix / s; ny = xiy / s;
                fx = fyld * nx + k2x * x;
                fy = fyld * ny + k2y * y;
                double t = (ny * (-ex * iRx) - nx * (-ey * iRy)) / s;
                fnx = phi * nx + fyld * ny * t + hx;
                fny = phi * ny - fyld * nx * t + hy;
            } else {
                fx = xix + k2x * x;
                fy = xiy + k2y * y;
                fnx = upx * iRx;
                fny = upy * iRy;
            }
            double res = N - (W * c + fx * hx + fy * hy);
            double dres = 1.0 - (hx * fnx + hy * fny);
            if (fabs(res) <= tol) break;
            if (it >= max_iter) { code = ERR_CONVERGENCE; *err_row = i; *err_val = fabs(res) / W; goto done; }
            N -= res / dres;
            if (N <= 0.0) { uplift = 1; break; }
        }
        if (uplift) {
            upx = x; upy = y;
            put(o, 0.0, 0.0, 0.0, W, 0.0, 0.0, 1.0, slip, work);
            continue;
        }
        double mu_mob;
        if (plastic) {
            double s_over = s - fyld;
            double dupx = s_over / kex * nx, dupy = s_over / key * ny;
            upx = upx + dupx; upy = upy + dupy;
            work = work + fyld * (nx * dupx + ny * dupy);
            slip = slip + hypot(dupx, dupy);
            mu_mob = phi;
        } else {
            mu_mob = s / N;
        }
        put(o, fx, fy, N, W, mu_mob, plastic ? 1.0 : 0.0, 0.0, slip, work);
    }
done:
    st_out[0] = upx; st_out[1] = upy; st_out[2] = slip; st_out[3] = work;
    return code;
}

/* A minimal module object so that the shared library is also an importable extension (its
 * location is found through importlib and it is loaded with ctypes). */
static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_fastcore",
                                    "Compiled VFS element kernel (use bearing_model.fast).", -1,
                                    NULL};
PyMODINIT_FUNC PyInit__fastcore(void) { return PyModule_Create(&moddef); }
