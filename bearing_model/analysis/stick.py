"""Stick models on the isolation layer, and the generic (numpy) path of the rigid mass.

A shear-type stick model (:class:`~bearing_model.analysis.structure.Structure`): an isolation
slab and ``n`` floors with story stiffnesses and Rayleigh or stiffness-proportional damping
(Sec. 3.4.4), on ``nb`` identical bearings (one element evaluated, its force times nb: rigid
diaphragm). Without a structure the same code runs the rigid mass (one level), the reference the
plain-float loops of :mod:`.rigid` are checked against (``run_analysis(..., fast=False)``).

Dofs: levels 0 (isolation slab) .. nf in x, then in y (bi-directional), displacements relative
to the ground [m]. The superstructure is linear, so each Newton iteration is condensed onto the
bearing dofs (base x, base y): for a trial base displacement ``zb`` the other dofs follow from
the linear solve ``z = z_free - G fb(zb)`` with ``G = J_lin^-1 E`` precomputed per step size,
and Newton runs on ``g(zb) = zb - zb_free + S fb(zb)`` (``S = E^T J_lin^-1 E``, diagonal) with
plain floats; the residual of the full system at the bearing dofs is ``S^-1 g``.

Units: SI. Forces are the bearing's resisting force.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..multilinear import MultilinearBearing, multilinear_k2
from ..units import G
from .integrator import (
    Constants,
    element_ops,
    energy_columns,
    interp_loads,
    march,
    per_step_energy,
    stored_energy_history,
    takes_dt,
)
from .structure import Structure

__all__ = ["matrices", "post_elastic_stiffness", "stick_histories", "stick_loop"]


def post_elastic_stiffness(bearing: Any, el: Any, weight: float) -> float | None:
    """Post-elastic (restoring) stiffness [N/m] of one bearing carrying ``weight`` [N], for the
    damping of the superstructure; None when the bearing has none (flat surface)."""
    if isinstance(el, MultilinearBearing):
        return multilinear_k2(el.radius, el.beta, weight)
    spec = getattr(el, "spec", None) or (bearing if hasattr(bearing, "rings") else None)
    R = getattr(spec, "radius_of_curvature", None)
    if R is not None and math.isfinite(R):
        return weight / float(R)
    return None


def matrices(
    st: Structure | None, k_iso: float | None, W_total: float, bi: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Mass, stiffness and damping matrices of the dofs (x levels, then y levels) and the number
    of levels; ``k_iso`` [N/m]: post-elastic stiffness of the isolation layer (damping)."""
    if st is None:
        Mx = np.array([[W_total / G]])
        Kx = Ky = np.zeros((1, 1))
        Cx = Cy = np.zeros((1, 1))
    else:
        Mx = st.mass_matrix()
        Kx = st.stiffness_matrix("x")
        Ky = st.stiffness_matrix("y")
        Cx = st.damping_matrix(k_iso, "x")
        Cy = st.damping_matrix(k_iso, "y")
    L = Mx.shape[0]
    nd = 2 * L if bi else L
    M = np.zeros((nd, nd))
    K = np.zeros((nd, nd))
    C = np.zeros((nd, nd))
    M[:L, :L] = Mx
    K[:L, :L] = Kx
    C[:L, :L] = Cx
    if bi:
        M[L:, L:] = Mx
        K[L:, L:] = Ky
        C[L:, L:] = Cy
    return M, K, C, L


def stick_loop(
    el: Any,
    bearing: Any,
    W_total: float,
    W_b: float,
    nb: int,
    st: Structure | None,
    bi: bool,
    agx: np.ndarray,
    agy: np.ndarray,
    Wh: np.ndarray,
    use_w: bool,
    dt: float,
    tolF: float,
    max_iter: int,
    max_sub: int,
    on_failure: str,
    cb: Callable[[int, int], None] | None,
    stored: Callable[[Any, float, float], float],
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Rigid mass (``st`` None) or stick model ``st`` on ``nb`` bearings (``el``: one of them),
    bi-directional when ``bi``; ``W_total`` [N] on the isolation layer, ``W_b`` per bearing,
    ``Wh`` [N] the load of one bearing per step (passed to the element when ``use_w``); Newton to
    ``tolF`` [N]. Returns (histories, statistics); see :func:`bearing_model.analysis.run_analysis`.
    """
    k2 = post_elastic_stiffness(bearing, el, W_b)
    M, K, C, L = matrices(st, None if k2 is None else nb * k2, W_total, bi)
    nd = M.shape[0]
    mdiag = np.diag(M).copy()
    rx = np.zeros(nd)
    rx[:L] = 1.0
    ry = np.zeros(nd)
    if bi:
        ry[L:] = 1.0
    iy = L if bi else 0  # index of the base y dof
    Mrx = mdiag * rx
    Mry = mdiag * ry
    n = agx.size
    Z = np.zeros((n, nd))
    Vh = np.zeros((n, nd))
    Ah = np.zeros((n, nd))
    FX = np.zeros(n)
    FY = np.zeros(n)
    NN = np.zeros(n)
    MU = np.zeros(n)
    EIN = np.zeros(n)
    EB = np.zeros(n)
    ED = np.zeros(n)
    EREC = np.zeros(n)
    per_step = per_step_energy(el)
    set_trial = el.set_trial
    dt_kw = takes_dt(el)
    o0 = set_trial(0.0, 0.0, 0.0, 0.0, float(Wh[0]) if use_w else None)
    el.commit()
    state0 = (np.zeros(nd), np.zeros(nd), -(rx * agx[0] + ry * agy[0]), o0)
    cache: dict[float, tuple] = {}

    def condensed(h: float, c: Constants) -> tuple:
        """``J_lin^-1``, its bearing columns and diagonal entries for the step ``h`` [s]."""
        k = cache.get(h)
        if k is None:
            c0, c1, _ = c
            Kinv = np.linalg.inv(c0 * M + c1 * C + K)
            Gx = Kinv[:, 0].copy()
            Gy = Kinv[:, iy].copy() if bi else None
            k = (Kinv, Gx, Gy, float(Kinv[0, 0]), float(Kinv[iy, iy]) if bi else 1.0)
            cache[h] = k
        return k

    def attempt(s: tuple, f1: tuple, h: float, c: Constants) -> tuple[bool, tuple, int, float]:
        """One (sub)step; returns (ok, (z1, v1, a1, o), iterations, residual)."""
        z0, v0, a0, o0 = s
        agx1, agy1, W1 = f1
        c0, c1, c2 = c
        Kinv, Gx, Gy, sx, sy = condensed(h, c)
        as_ = -c2 * v0 - a0  # a(z0)
        vs = v0 + 0.5 * h * (a0 + as_)  # v(z0)
        rl = mdiag * as_ + C @ vs + K @ z0 + Mrx * agx1 + Mry * agy1
        zf = z0 - Kinv @ rl  # the solution without bearing forces
        zfx = float(zf[0])
        z0x = float(z0[0])
        vsx = float(vs[0])
        v0x = float(v0[0])
        if bi:
            zfy = float(zf[iy])
            z0y = float(z0[iy])
            vsy = float(vs[iy])
            v0y = float(v0[iy])
        else:
            zfy = z0y = vsy = v0y = 0.0
        # linearised start from the committed response o0
        fx0 = nb * (o0.Fx + o0.cxx * (vsx - v0x) + o0.cxy * (vsy - v0y))
        fy0 = nb * (o0.Fy + o0.cyx * (vsx - v0x) + o0.cyy * (vsy - v0y)) if bi else 0.0
        kxx = nb * (o0.kxx + c1 * o0.cxx)
        if bi:
            kxy = nb * (o0.kxy + c1 * o0.cxy)
            kyx = nb * (o0.kyx + c1 * o0.cyx)
            kyy = nb * (o0.kyy + c1 * o0.cyy)
            # (I + S Kb) d = zf - z0 - S f0
            j11, j12 = 1.0 + sx * kxx, sx * kxy
            j21, j22 = sy * kyx, 1.0 + sy * kyy
            r1 = zfx - z0x - sx * fx0
            r2 = zfy - z0y - sy * fy0
            det = j11 * j22 - j12 * j21
            ux = z0x + (j22 * r1 - j12 * r2) / det
            uy = z0y + (j11 * r2 - j21 * r1) / det
        else:
            ux = z0x + (zfx - z0x - sx * fx0) / (1.0 + sx * kxx)
            uy = 0.0
        gx = gy = math.inf
        lo, hi, g_lo, g_hi = -math.inf, math.inf, 0.0, 0.0
        res_prev, lam, xp, yp, dxs, dys = math.inf, 1.0, 0.0, 0.0, 0.0, 0.0
        o = o0
        for it in range(max_iter + 1):
            vx = vsx + c1 * (ux - z0x)
            vy = vsy + c1 * (uy - z0y) if bi else 0.0
            o = set_trial(ux, uy, vx, vy, W1, None, h) if dt_kw else set_trial(ux, uy, vx, vy, W1)
            gx = ux - zfx + sx * nb * o.Fx
            gy = (uy - zfy + sy * nb * o.Fy) if bi else 0.0
            if abs(gx) <= tolF * sx and abs(gy) <= tolF * sy:
                break
            if it == max_iter:
                break
            if bi:
                # backtracking on the force residual (as in the rigid-mass loop)
                res_now = max(abs(gx) / sx, abs(gy) / sy)
                if res_now >= res_prev and lam > 0.05:
                    lam *= 0.5
                    ux = xp + lam * dxs
                    uy = yp + lam * dys
                    continue
                res_prev = res_now
                lam = 1.0
            kxx = nb * (o.kxx + c1 * o.cxx)
            if bi:
                kxy = nb * (o.kxy + c1 * o.cxy)
                kyx = nb * (o.kyx + c1 * o.cyx)
                kyy = nb * (o.kyy + c1 * o.cyy)
                j11, j12 = 1.0 + sx * kxx, sx * kxy
                j21, j22 = sy * kyx, 1.0 + sy * kyy
                det = j11 * j22 - j12 * j21
                dxs = -(j22 * gx - j12 * gy) / det
                dys = -(j11 * gy - j21 * gx) / det
                xp, yp = ux, uy
                ux += dxs
                uy += dys
            else:
                # g(ux) is increasing: bracket-safeguarded Newton (regula falsi fallback)
                if gx > 0.0:
                    hi, g_hi = ux, gx
                else:
                    lo, g_lo = ux, gx
                jx = 1.0 + sx * kxx
                un = ux - gx / jx
                if jx > 0.0 and not (lo < un < hi) and lo > -math.inf and hi < math.inf:
                    un = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
                ux = un
        ok = abs(gx) <= tolF * sx and abs(gy) <= tolF * sy
        z1 = zf - Gx * (nb * o.Fx)
        if bi:
            z1 -= Gy * (nb * o.Fy)
        # the bearing dofs are where the element was evaluated (the residual stays a force
        # imbalance <= tolF): zf - G fb(ux) differs from ux by g, and the next step's linearised
        # start from o (at ux, not at z1) would feed g back amplified by -s k (> 1 in magnitude
        # for a stiff pre-sliding branch: roundoff then grew 1.6x a step up to the tolerance)
        z1[0] = ux
        if bi:
            z1[iy] = uy
        a1 = c0 * (z1 - z0) + as_
        v1 = v0 + 0.5 * h * (a0 + a1)
        res = max(abs(gx) / sx, abs(gy) / sy)
        return ok, (z1, v1, a1, o), it + 1, res

    def work(s0: tuple, s1: tuple, f0: tuple, f1: tuple, e: tuple[float, ...]
             ) -> tuple[float, ...]:
        """Energy increments (input, damping, bearing) of an accepted (sub)step [J]."""
        z0, v0, _, o0 = s0
        z1, v1, _, o1 = s1
        dz = z1 - z0
        e_in = -float(dz @ (Mrx * (0.5 * (f0[0] + f1[0])) + Mry * (0.5 * (f0[1] + f1[1]))))
        e_d = 0.5 * float(dz @ (C @ (v0 + v1)))
        e_b = 0.5 * nb * float(dz[0]) * (o0.Fx + o1.Fx)
        if bi:
            e_b += 0.5 * nb * float(dz[iy]) * (o0.Fy + o1.Fy)
        return e[0] + e_in, e[1] + e_d, e[2] + e_b

    def record(i: int, s: tuple, e: tuple[float, ...]) -> None:
        z, v, a, o = s
        Z[i] = z
        Vh[i] = v
        Ah[i] = a
        FX[i] = o.Fx
        FY[i] = o.Fy if bi else 0.0
        NN[i] = o.N
        MU[i] = o.mu
        EIN[i], ED[i], EB[i] = e
        if per_step:
            EREC[i] = nb * stored(o, float(z[0]), float(z[iy]) if bi else 0.0)

    Ws = Wh.tolist() if use_w else [None] * n
    loads = list(zip(agx.tolist(), agy.tolist(), Ws, strict=True))
    stats = march(n, dt, loads, interp_loads, state0, (0.0, 0.0, 0.0), attempt, work, record,
                  element_ops(el), max_sub, on_failure, cb)  # fmt: skip
    cols = {"Fx": FX, "Fy": FY, "N": NN, "mu": MU, "E_input": EIN, "E_damping": ED,
            "E_bearing": EB}
    h = stick_histories(el, nb, st, bi, L, mdiag, K, Z, Vh, Ah, cols, agx, agy, Wh,
                        EREC if per_step else None)
    return h, stats


def stick_histories(
    el: Any,
    nb: int,
    st: Structure | None,
    bi: bool,
    L: int,
    mdiag: np.ndarray,
    K: np.ndarray,
    Z: np.ndarray,
    Vh: np.ndarray,
    Ah: np.ndarray,
    cols: dict[str, np.ndarray],
    agx: np.ndarray,
    agy: np.ndarray,
    Wh: np.ndarray,
    erec: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """The histories of a stick model (or the generic rigid mass) from the recorded dofs ``Z``,
    ``Vh``, ``Ah`` (n x nd) and the bearing columns ``cols`` (Fx, Fy, N, mu, E_input, E_damping,
    E_bearing); ``erec``: the recoverable bearing energy when evaluated step by step, else from
    the histories. Shared by this loop and the compiled driver."""
    n = Z.shape[0]
    iy = L if bi else 0
    FX, FY, NN, MU = cols["Fx"], cols["Fy"], cols["N"], cols["mu"]
    zero = np.zeros(n)
    EK = 0.5 * np.einsum("ij,j,ij->i", Vh, mdiag, Vh)
    ES = 0.5 * np.einsum("ij,jk,ik->i", Z, K, Z)
    ux_h = Z[:, 0].copy()
    uy_h = Z[:, iy].copy() if bi else zero.copy()
    EREC = erec if erec is not None else nb * stored_energy_history(el, ux_h, uy_h, FX, FY, NN,
                                                                      Wh)
    h: dict[str, np.ndarray] = {
        "ux": ux_h,
        "uy": uy_h,
        "vx": Vh[:, 0].copy(),
        "vy": Vh[:, iy].copy() if bi else zero.copy(),
        "ax": Ah[:, 0].copy(),
        "ay": Ah[:, iy].copy() if bi else zero.copy(),
        "Fx": FX,
        "Fy": FY,
        "Vx": nb * FX,
        "Vy": nb * FY,
        "N": NN,
        "mu": MU,
    }
    if st is not None:
        for lev in range(L):
            h[f"u_floor{lev}_x"] = Z[:, lev].copy()
            h[f"u_floor{lev}_y"] = Z[:, L + lev].copy() if bi else zero.copy()
            h[f"a_floor{lev}_x"] = Ah[:, lev] + agx
            h[f"a_floor{lev}_y"] = (Ah[:, L + lev] + agy) if bi else zero.copy()
    h.update(energy_columns(cols["E_input"], EK, cols["E_damping"], ES, cols["E_bearing"], EREC))
    return h
