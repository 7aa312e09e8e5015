"""Compiled fast path of the element (numba) for histories and for many bearings at once.

:func:`bearing_model.element.trial` is the reference implementation; this module mirrors its
arithmetic for the built-in friction laws (Coulomb, Mokha, VelDependent, all of the form
``mu = mu_fast - drop exp(-rate v)``) with load-controlled vertical behaviour, and is used by
:func:`bearing_model.simulate` when it applies (tests check that both paths agree to 1e-9).
Friction laws registered by users, the multi-linear override and displacement-controlled vertical
behaviour run on the reference path.

Results are identical in value to the reference up to floating-point rounding of libm versus
LLVM intrinsics (a few ulp).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .element import Params, State
from .friction import Coulomb, Mokha, VelDependent

try:  # numba is a dependency; keep the package importable without it (reference path)
    from numba import njit, prange
except ImportError:  # pragma: no cover
    njit = None
    prange = range

#: error codes returned by the kernels
OK, ERR_GEOMETRY, ERR_CONVERGENCE, ERR_STIFFNESS = 0, 1, 2, 3


def law_arrays(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(mu_fast, drop, rate) per ring, or None if a law is not one of the built-in forms."""
    mf, dr, ra = [], [], []
    for law in params.laws:
        if type(law) is Coulomb:
            mf.append(law.mu)
            dr.append(0.0)
            ra.append(0.0)
        elif type(law) is Mokha:
            mf.append(law.mu_max)
            dr.append(law.mu_max * (1.0 - law.mu_ratio))
            ra.append(law.alpha)
        elif type(law) is VelDependent:
            mf.append(law.mu_fast)
            dr.append(law.mu_fast - law.mu_slow)
            ra.append(law.trans_rate)
        else:
            return None
    return np.array(mf), np.array(dr), np.array(ra)


def applicable(params: Params) -> bool:
    """True when the compiled path reproduces :func:`trial` for these parameters."""
    return (
        njit is not None
        and params.yield_fn is None
        and not params.n_dep
        and not params.vertical_disp
        and law_arrays(params) is not None
    )


def _kernel_py(
    R,
    flat,
    r0,
    radii,
    mu_fast,
    drop,
    rate,
    ke,
    max_iter,
    tol_rel,
    ux,
    uy,
    vx,
    vy,
    Wa,
    st0,
    out,
    st_out,
):  # pragma: no cover - compiled by numba
    """Run one bearing along a history. ``out`` columns: Fx Fy N W mu r uncovered sliding uplift
    slip work. Returns (error code, row, value)."""
    nr = radii.shape[0]
    pad = math.pi * r0 * r0
    inv_pad = 1.0 / pad
    upx, upy, slip, work = st0[0], st0[1], st0[2], st0[3]
    areas = np.zeros(nr)
    slopes = np.zeros(nr)
    for i in range(ux.shape[0]):
        x = ux[i]
        y = uy[i]
        W = Wa[i]
        r = math.hypot(x, y)
        if r >= R:
            st_out[0], st_out[1], st_out[2], st_out[3] = upx, upy, slip, work
            return ERR_GEOMETRY, i, r
        if flat:
            c = 1.0
            iRx = 0.0
            iRy = 0.0
        else:
            sq = math.sqrt(R * R - r * r)
            c = sq / R
            iRx = 1.0 / math.sqrt(R * R - y * y)
            iRy = 1.0 / math.sqrt(R * R - x * x)
        # ring overlaps (geometry.ring_overlaps)
        prev_a = 0.0
        prev_d = 0.0
        for k in range(nr):
            ri = radii[k]
            if r <= abs(ri - r0):
                m = ri if ri < r0 else r0
                a = math.pi * m * m
                d = 0.0
            elif r >= ri + r0:
                a = 0.0
                d = 0.0
            else:
                kk = (-r + ri + r0) * (r + ri - r0) * (r - ri + r0) * (r + ri + r0)
                sk = math.sqrt(kk) if kk > 0.0 else 0.0
                c1 = (r * r + ri * ri - r0 * r0) / (2.0 * r * ri)
                c2 = (r * r + r0 * r0 - ri * ri) / (2.0 * r * r0)
                c1 = 1.0 if c1 > 1.0 else (-1.0 if c1 < -1.0 else c1)
                c2 = 1.0 if c2 > 1.0 else (-1.0 if c2 < -1.0 else c2)
                a = ri * ri * math.acos(c1) + r0 * r0 * math.acos(c2) - 0.5 * sk
                d = -sk / r
            areas[k] = a - prev_a
            slopes[k] = d - prev_d
            prev_a = a
            prev_d = d
        unc = 1.0 - prev_a / pad
        if unc < 0.0:
            unc = 0.0
        out[i, 5] = r
        out[i, 6] = unc
        if W <= 0.0:
            upx = x
            upy = y
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            out[i, 3] = W
            out[i, 4] = 0.0
            out[i, 7] = 0.0
            out[i, 8] = 1.0
            out[i, 9] = slip
            out[i, 10] = work
            continue
        speed = math.hypot(vx[i], vy[i])
        ex = x - upx
        ey = y - upy
        hx = x * iRx
        hy = y * iRy
        N = W * c
        phi = 0.0
        for k in range(nr):
            if areas[k] == 0.0 and slopes[k] == 0.0:
                continue
            mu = mu_fast[k] - drop[k] * math.exp(-rate[k] * speed)
            phi += areas[k] * mu
        phi = phi * inv_pad
        tol = tol_rel * W
        it = 0
        uplift = False
        while True:
            it += 1
            k2x = N * iRx
            k2y = N * iRy
            kex = ke - k2x
            key = ke - k2y
            if kex <= 0.0 or key <= 0.0:
                st_out[0], st_out[1], st_out[2], st_out[3] = upx, upy, slip, work
                return ERR_STIFFNESS, i, k2x
            xix = kex * ex
            xiy = key * ey
            s = math.hypot(xix, xiy)
            fyld = N * phi
            plastic = s > fyld and s > 0.0
            if plastic:
                nx = xix / s
                ny = xiy / s
                fx = fyld * nx + k2x * x
                fy = fyld * ny + k2y * y
                t = (ny * (-ex * iRx) - nx * (-ey * iRy)) / s
                fnx = phi * nx + fyld * ny * t + hx
                fny = phi * ny - fyld * nx * t + hy
            else:
                fx = xix + k2x * x
                fy = xiy + k2y * y
                fnx = upx * iRx
                fny = upy * iRy
            res = N - (W * c + fx * hx + fy * hy)
            dres = 1.0 - (hx * fnx + hy * fny)
            if abs(res) <= tol:
                break
            if it >= max_iter:
                st_out[0], st_out[1], st_out[2], st_out[3] = upx, upy, slip, work
                return ERR_CONVERGENCE, i, abs(res) / W
            N -= res / dres
            if N <= 0.0:
                uplift = True
                break
        if uplift:
            upx = x
            upy = y
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            out[i, 3] = W
            out[i, 4] = 0.0
            out[i, 7] = 0.0
            out[i, 8] = 1.0
            out[i, 9] = slip
            out[i, 10] = work
            continue
        if plastic:
            s_over = s - fyld
            dupx = s_over / kex * nx
            dupy = s_over / key * ny
            upx = upx + dupx
            upy = upy + dupy
            work = work + fyld * (nx * dupx + ny * dupy)
            slip = slip + math.hypot(dupx, dupy)
            mu_mob = phi
        else:
            mu_mob = s / N
        out[i, 0] = fx
        out[i, 1] = fy
        out[i, 2] = N
        out[i, 3] = W
        out[i, 4] = mu_mob
        out[i, 7] = 1.0 if plastic else 0.0
        out[i, 8] = 0.0
        out[i, 9] = slip
        out[i, 10] = work
    st_out[0], st_out[1], st_out[2], st_out[3] = upx, upy, slip, work
    return OK, -1, 0.0


if njit is not None:
    _kernel = njit(cache=True, nogil=True)(_kernel_py)

    @njit(cache=True, parallel=True, nogil=True)
    def _batch_kernel(
        R,
        flat,
        r0,
        radii,
        n_rings,
        mu_fast,
        drop,
        rate,
        ke,
        max_iter,
        tol_rel,
        ux,
        uy,
        vx,
        vy,
        Wa,
        fx_out,
        codes,
    ):  # pragma: no cover
        nb = ux.shape[0]
        nt = ux.shape[1]
        for b in prange(nb):
            out = np.zeros((nt, 11))
            st0 = np.zeros(4)
            st1 = np.zeros(4)
            n = n_rings[b]
            code, row, val = _kernel(
                R[b],
                flat[b],
                r0[b],
                radii[b, :n],
                mu_fast[b, :n],
                drop[b, :n],
                rate[b, :n],
                ke[b],
                max_iter,
                tol_rel,
                ux[b],
                uy[b],
                vx[b],
                vy[b],
                Wa[b],
                st0,
                out,
                st1,
            )
            codes[b, 0] = code
            codes[b, 1] = row
            for i in range(nt):
                fx_out[b, i, 0] = out[i, 0]
                fx_out[b, i, 1] = out[i, 1]


FAST_COLUMNS = ("Fx", "Fy", "N", "W", "mu", "r", "uncovered", "sliding", "uplift", "slip", "work")


def run_history(
    params: Params,
    ux: np.ndarray,
    uy: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    W: np.ndarray,
    state: State | None = None,
) -> tuple[np.ndarray, State, tuple[int, int, float]]:
    """Compiled history run. Returns the (n, 11) output array (columns :data:`FAST_COLUMNS`), the
    final state and ``(code, row, value)`` (code :data:`OK` or an error code at 0-based row)."""
    mf, dr, ra = law_arrays(params)  # type: ignore[misc]
    st = state or State()
    st0 = np.array([st.upx, st.upy, st.slip, st.work])
    st1 = np.zeros(4)
    out = np.zeros((len(ux), 11))
    code, row, val = _kernel(
        params.R,
        params.flat,
        params.r0,
        np.asarray(params.radii, dtype=float),
        mf,
        dr,
        ra,
        params.ke,
        params.max_iter,
        params.tol,
        np.ascontiguousarray(ux, dtype=float),
        np.ascontiguousarray(uy, dtype=float),
        np.ascontiguousarray(vx, dtype=float),
        np.ascontiguousarray(vy, dtype=float),
        np.ascontiguousarray(W, dtype=float),
        st0,
        out,
        st1,
    )
    return out, State(*map(float, st1)), (int(code), int(row), float(val))


def simulate_many(
    params_list: list[Params],
    ux: np.ndarray,
    uy: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    W: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance many independent bearings along their histories at once (arrays of shape
    (n_bearings, n_steps)); runs in parallel threads. Returns forces (n_b, n_t, 2) [N] and
    per-bearing ``(code, row)``."""
    nb = len(params_list)
    laws = [law_arrays(p) for p in params_list]
    if any(x is None for x in laws) or not all(applicable(p) for p in params_list):
        raise ValueError("simulate_many needs built-in friction laws and load-controlled bearings")
    nmax = max(len(p.radii) for p in params_list)
    radii = np.zeros((nb, nmax))
    mf = np.zeros((nb, nmax))
    dr = np.zeros((nb, nmax))
    ra = np.zeros((nb, nmax))
    for b, (p, law) in enumerate(zip(params_list, laws, strict=True)):
        n = len(p.radii)
        radii[b, :n] = p.radii
        mf[b, :n], dr[b, :n], ra[b, :n] = law  # type: ignore[misc]
    R = np.array([p.R for p in params_list])
    flat = np.array([p.flat for p in params_list])
    r0 = np.array([p.r0 for p in params_list])
    ke = np.array([p.ke for p in params_list])
    n_rings = np.array([len(p.radii) for p in params_list], dtype=np.int64)
    fx = np.zeros((nb, ux.shape[1], 2))
    codes = np.zeros((nb, 2), dtype=np.int64)
    _batch_kernel(
        R,
        flat,
        r0,
        radii,
        n_rings,
        mf,
        dr,
        ra,
        ke,
        params_list[0].max_iter,
        params_list[0].tol,
        *(np.ascontiguousarray(a, dtype=float) for a in (ux, uy, vx, vy, W)),
        fx,
        codes,
    )
    return fx, codes


def info() -> dict[str, Any]:
    import numba

    return {"numba": numba.__version__, "threads": numba.get_num_threads()}
