"""The rigid-mass loop: a mass ``m = W/g`` on ``nb`` identical bearings, in x, in x and y, or with
the vertical dof of the mass on displacement-controlled bearings (dynamic vertical response).

One loop for the three (:func:`rigid_loop`, stepped by :func:`.integrator.march`); the number of
dofs only chooses the Newton solve of a step:

- x (:func:`_newton_x`): ``m (a1 + ag1) + nb Fx(u1, v1) = 0``, scalar Newton safeguarded by a
  bracket of the root (the residual increases with u1) with a regula-falsi fallback;
- x, y (:func:`_newton_xy`): the 2x2 Newton with the element's tangent, backtracking on |R|;
- x, y, w (:func:`_newton_xyz`): the 3x3 Newton with the coupling terms kxz, kyz, kzx, kzy, kzz.

The horizontal solves start from the committed response linearised with its tangent (as OpenSees
does), so a step in a smooth regime costs one element evaluation plus the convergence check; they
use plain floats (the per-step cost is the element's). A :class:`bearing_model.VFSBearing` is
driven through its pure ``trial`` function with the committed state held here (:class:`_Direct`).

State of a step: ``(ux, uy, vx, vy, ax, ay, o)`` (displacement relative to the ground [m],
velocity [m/s], acceleration [m/s^2], the converged element response ``o``), followed by
``(w, vw, aw)`` with the vertical dof (``w`` [m]: compression of the bearing, the mass moving down
relative to the ground). Energies: ``(E_input, E_bearing)`` [J].

Units: SI. Forces are the bearing's resisting force; W is positive in compression.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..units import G
from .integrator import (
    Attempt,
    Constants,
    StateOps,
    element_ops,
    energy_columns,
    interp_loads,
    march,
    per_step_energy,
    stored_energy_history,
    takes_dt,
)

__all__ = ["rigid_histories", "rigid_loop"]

Load = tuple[float, float, float | None]  # (ag_x, ag_y [m/s^2], W [N] or None: nominal)
#: ``evaluate(ux, uy, vx, vy, W, h)``: the trial ``h`` [s] (the (sub)step) after the commit
Evaluate = Callable[[float, float, float, float, float | None, float], Any]


# ------------------------------------------------------------------------ the element
class _Direct:
    """Fast path for :class:`bearing_model.VFSBearing`: call the pure ``trial`` function and hold
    the committed state here (synchronised back into the element at the end)."""

    __slots__ = ("el", "trial", "params", "committed", "pending", "W")

    def __init__(self, el: Any) -> None:
        from ..element import trial

        self.el = el
        self.trial = trial
        self.params = el.params
        self.committed = el.committed
        self.pending: Any = None
        self.W = float(el.weight) if el.weight is not None else 0.0

    def finish(self) -> None:
        self.el.set_state({"committed": self.committed.to_dict()})


def _direct_for(el: Any) -> _Direct | None:
    try:
        from ..bearing import VFSBearing
    except ImportError:  # pragma: no cover
        return None
    if type(el) is VFSBearing and not el.params.vertical_disp:
        return _Direct(el)
    return None


def _fast_ops(f: _Direct) -> StateOps:
    """``commit``, ``save`` and ``restore`` on the state held by the fast path."""

    def commit() -> None:
        f.committed = f.pending

    def save() -> Any:
        return f.committed

    def restore(s0: Any) -> None:
        f.committed = s0

    return commit, save, restore


def _evaluator(el: Any, fast: _Direct | None) -> Evaluate:
    """``evaluate(ux, uy, vx, vy, W, h) -> response`` (trial ``h`` [s] after the commit; ``W``
    None: the nominal load). The step reaches a VFS element (a friction law with a history,
    such as frictional heating, integrates over it); other elements do not take it."""
    if fast is None:
        trial = el.set_trial
        if takes_dt(el):
            return lambda x, y, vx, vy, W1, h: trial(x, y, vx, vy, W1, None, h)
        return lambda x, y, vx, vy, W1, h: trial(x, y, vx, vy, W1)
    f = fast
    trial_fn = f.trial
    params = f.params
    Wn = f.W

    def evaluate(x: float, y: float, vx: float, vy: float, W1: float | None, h: float) -> Any:
        o, f.pending = trial_fn(params, f.committed, x, y, vx, vy, Wn if W1 is None else W1,
                                None, h)
        return o

    return evaluate


# ------------------------------------------------------------------------- Newton solves
def _newton_x(evaluate: Evaluate, m: float, nb: int, tolF: float, max_iter: int) -> Attempt:
    """One (sub)step in x; ``tolF`` [N] on the force residual."""

    def attempt(s: tuple, f1: Load, h: float, c: Constants) -> tuple[bool, tuple, int, float]:
        u0, _, v0, _, a0, _, o0 = s
        ag1, _, W1 = f1
        c0, c1, c2 = c
        mc0 = m * c0
        # linearised start from the committed state (u1 = u0 + du)
        a1 = -c2 * v0 - a0
        v1 = v0 + 0.5 * h * (a0 + a1)
        R = m * (a1 + ag1) + nb * (o0.Fx + o0.cxx * (v1 - v0))
        J = mc0 + nb * (o0.kxx + o0.cxx * c1)
        u1 = u0 - R / J
        # safeguard: R(u) is increasing (J > 0), so keep a bracket [lo, hi] of the root and fall
        # back to regula falsi when a Newton step leaves it (stick-slip reversals within a step,
        # where the tangent of a sliding iterate does not see the steep sticking segment)
        lo = -math.inf
        hi = math.inf
        r_lo = r_hi = 0.0
        for it in range(max_iter):
            a1 = c0 * (u1 - u0) - c2 * v0 - a0
            v1 = v0 + 0.5 * h * (a0 + a1)
            o = evaluate(u1, 0.0, v1, 0.0, W1, h)
            R = m * (a1 + ag1) + nb * o.Fx
            if -tolF <= R <= tolF:
                return True, (u1, 0.0, v1, 0.0, a1, 0.0, o), it + 1, R
            if R > 0.0:
                hi, r_hi = u1, R
            else:
                lo, r_lo = u1, R
            J = mc0 + nb * (o.kxx + o.cxx * c1)
            un = u1 - R / J
            if J > 0.0 and not (lo < un < hi) and lo > -math.inf and hi < math.inf:
                un = (lo * r_hi - hi * r_lo) / (r_hi - r_lo)
            u1 = un
        a1 = c0 * (u1 - u0) - c2 * v0 - a0
        v1 = v0 + 0.5 * h * (a0 + a1)
        o = evaluate(u1, 0.0, v1, 0.0, W1, h)
        return False, (u1, 0.0, v1, 0.0, a1, 0.0, o), max_iter, R

    return attempt


def _newton_xy(evaluate: Evaluate, m: float, nb: int, tolF: float, max_iter: int) -> Attempt:
    """One (sub)step in x and y (2x2 Newton with the element's tangent)."""

    def attempt(s: tuple, f1: Load, h: float, c: Constants) -> tuple[bool, tuple, int, float]:
        x0, y0, vx0, vy0, ax0, ay0, o0 = s
        gx1, gy1, W1 = f1
        c0, c1, c2 = c
        mc0 = m * c0
        # linearised start from the committed response
        ax1 = -c2 * vx0 - ax0
        ay1 = -c2 * vy0 - ay0
        dvx = 0.5 * h * (ax0 + ax1)
        dvy = 0.5 * h * (ay0 + ay1)
        rx = m * (ax1 + gx1) + nb * (o0.Fx + o0.cxx * dvx + o0.cxy * dvy)
        ry = m * (ay1 + gy1) + nb * (o0.Fy + o0.cyx * dvx + o0.cyy * dvy)
        j11 = mc0 + nb * (o0.kxx + c1 * o0.cxx)
        j12 = nb * (o0.kxy + c1 * o0.cxy)
        j21 = nb * (o0.kyx + c1 * o0.cyx)
        j22 = mc0 + nb * (o0.kyy + c1 * o0.cyy)
        det = j11 * j22 - j12 * j21
        x1 = x0 - (j22 * rx - j12 * ry) / det
        y1 = y0 - (j11 * ry - j21 * rx) / det
        res = math.inf
        # backtracking on |R| (stick-slip reversals within a step: the tangent of a sliding
        # iterate does not see the steep sticking segment and full Newton steps can cycle)
        res_prev = math.inf
        xp = yp = dx = dy = 0.0
        lam = 1.0
        for it in range(max_iter):
            ax1 = c0 * (x1 - x0) - c2 * vx0 - ax0
            ay1 = c0 * (y1 - y0) - c2 * vy0 - ay0
            vx1 = vx0 + 0.5 * h * (ax0 + ax1)
            vy1 = vy0 + 0.5 * h * (ay0 + ay1)
            o = evaluate(x1, y1, vx1, vy1, W1, h)
            rx = m * (ax1 + gx1) + nb * o.Fx
            ry = m * (ay1 + gy1) + nb * o.Fy
            res = max(abs(rx), abs(ry))
            if res <= tolF:
                return True, (x1, y1, vx1, vy1, ax1, ay1, o), it + 1, res
            if res >= res_prev and lam > 0.05:
                lam *= 0.5
                x1 = xp + lam * dx
                y1 = yp + lam * dy
                continue
            res_prev = res
            lam = 1.0
            j11 = mc0 + nb * (o.kxx + c1 * o.cxx)
            j12 = nb * (o.kxy + c1 * o.cxy)
            j21 = nb * (o.kyx + c1 * o.cyx)
            j22 = mc0 + nb * (o.kyy + c1 * o.cyy)
            det = j11 * j22 - j12 * j21
            dx = -(j22 * rx - j12 * ry) / det
            dy = -(j11 * ry - j21 * rx) / det
            xp, yp = x1, y1
            x1 += dx
            y1 += dy
        ax1 = c0 * (x1 - x0) - c2 * vx0 - ax0
        ay1 = c0 * (y1 - y0) - c2 * vy0 - ay0
        vx1 = vx0 + 0.5 * h * (ax0 + ax1)
        vy1 = vy0 + 0.5 * h * (ay0 + ay1)
        o = evaluate(x1, y1, vx1, vy1, W1, h)
        return False, (x1, y1, vx1, vy1, ax1, ay1, o), max_iter, res

    return attempt


def _newton_xyz(el: Any, m: float, nb: int, tolF: float, max_iter: int) -> Attempt:
    """One (sub)step in x, y and w: ``m q'' + nb (Fx, Fy, W) = m e`` with the load per unit mass
    ``e = (-ag_x, -ag_y, g + ag_z)``; Newton on the full 3x3 Jacobian, the element's coupling
    terms kxz, kyz, kzx, kzy, kzz included."""

    dt_kw = takes_dt(el)

    def trial(q1: np.ndarray, v1: np.ndarray, h: float) -> Any:
        x, y, w = float(q1[0]), float(q1[1]), float(q1[2])
        if dt_kw:
            return el.set_trial(x, y, float(v1[0]), float(v1[1]), None, uz=w, dt=h)
        return el.set_trial(x, y, float(v1[0]), float(v1[1]), None, uz=w)

    def attempt(s: tuple, e1: np.ndarray, h: float, c: Constants
                ) -> tuple[bool, tuple, int, float]:
        x, y, vx, vy, ax, ay, _, w, vw, aw = s
        q0 = np.array([x, y, w])
        v0 = np.array([vx, vy, vw])
        a0 = np.array([ax, ay, aw])
        c0, c1, c2 = c
        q1 = q0 + h * v0 + 0.5 * h * h * a0
        Rn = math.inf
        for it in range(max_iter):
            a1 = c0 * (q1 - q0) - c2 * v0 - a0
            v1 = v0 + 0.5 * h * (a0 + a1)
            r = trial(q1, v1, h)
            f1 = nb * np.array([r.Fx, r.Fy, r.W])
            R = m * (a1 - e1) + f1
            Rn = float(np.max(np.abs(R)))
            if Rn <= tolF:
                return True, _state_xyz(q1, v1, a1, r), it + 1, Rn
            J = nb * np.array([
                [r.kxx + c1 * r.cxx, r.kxy + c1 * r.cxy, r.kxz],
                [r.kyx + c1 * r.cyx, r.kyy + c1 * r.cyy, r.kyz],
                [r.kzx, r.kzy, r.kzz],
            ])  # fmt: skip
            J[0, 0] += m * c0
            J[1, 1] += m * c0
            J[2, 2] += m * c0
            q1 = q1 - np.linalg.solve(J, R)
        a1 = c0 * (q1 - q0) - c2 * v0 - a0
        v1 = v0 + 0.5 * h * (a0 + a1)
        return False, _state_xyz(q1, v1, a1, trial(q1, v1, h)), max_iter, Rn

    return attempt


def _state_xyz(q: np.ndarray, v: np.ndarray, a: np.ndarray, o: Any) -> tuple:
    x, y, w = q.tolist()
    vx, vy, vw = v.tolist()
    ax, ay, aw = a.tolist()
    return x, y, vx, vy, ax, ay, o, w, vw, aw


# ------------------------------------------------------------------------------ energy
# ``work(s0, s1, load0, load1, (E_input, E_bearing))``: the totals [J] after an accepted (sub)step
# (relative input energy -du . m (ag0 + ag1)/2, bearing work nb du . (F0 + F1)/2)
def _work_x(m: float, nb: int) -> Callable[..., tuple[float, ...]]:
    def work(s0: tuple, s1: tuple, f0: Load, f1: Load, e: tuple[float, ...]) -> tuple[float, ...]:
        du = s1[0] - s0[0]
        return (e[0] - m * 0.5 * (f0[0] + f1[0]) * du,
                e[1] + nb * 0.5 * (s0[6].Fx + s1[6].Fx) * du)  # fmt: skip

    return work


def _work_xy(m: float, nb: int) -> Callable[..., tuple[float, ...]]:
    def work(s0: tuple, s1: tuple, f0: Load, f1: Load, e: tuple[float, ...]) -> tuple[float, ...]:
        dx = s1[0] - s0[0]
        dy = s1[1] - s0[1]
        o0, o1 = s0[6], s1[6]
        return (e[0] - m * (0.5 * (f0[0] + f1[0]) * dx + 0.5 * (f0[1] + f1[1]) * dy),
                e[1] + nb * 0.5 * ((o0.Fx + o1.Fx) * dx + (o0.Fy + o1.Fy) * dy))  # fmt: skip

    return work


def _work_xyz(m: float, nb: int) -> Callable[..., tuple[float, ...]]:
    gravity = np.array([0.0, 0.0, G])

    def work(s0: tuple, s1: tuple, e0: np.ndarray, e1: np.ndarray, e: tuple[float, ...]
             ) -> tuple[float, ...]:
        dq = np.array([s1[0] - s0[0], s1[1] - s0[1], s1[7] - s0[7]])
        o0, o1 = s0[6], s1[6]
        f0 = nb * np.array([o0.Fx, o0.Fy, o0.W])
        f1 = nb * np.array([o1.Fx, o1.Fy, o1.W])
        # input: horizontal relative input plus the work of the vertical ground motion; the
        # bearing's energy without the potential energy of gravity
        return (e[0] + m * float(dq @ (0.5 * (e0 + e1) - gravity)),
                e[1] + (float(dq @ (0.5 * (f0 + f1))) - m * G * float(dq[2])))  # fmt: skip

    return work


def _interp_xyz(e0: np.ndarray, e1: np.ndarray, k: int) -> list[np.ndarray]:
    """``k + 1`` loads per unit mass ``(-ag_x, -ag_y, g + ag_z)`` from ``e0`` to ``e1``."""
    return [e0 + (e1 - e0) * (j / k) for j in range(k + 1)]


# -------------------------------------------------------------------------------- loop
def rigid_loop(
    el: Any,
    m: float,
    nb: int,
    agx: np.ndarray,
    agy: np.ndarray | None,
    dt: float,
    tolF: float,
    max_iter: int,
    max_sub: int,
    on_failure: str,
    cb: Callable[[int, int], None] | None,
    stored: Callable[[Any, float, float], float],
    Wh: np.ndarray,
    use_w: bool,
    agz: np.ndarray | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Rigid mass ``m`` [kg] on ``nb`` bearings (``el``: one of them) under the ground
    acceleration ``agx`` [, ``agy``] [m/s^2] sampled at ``dt`` [s]; Newton to ``tolF`` [N].

    Horizontal: ``Wh`` [N] is the load of one bearing per step, passed to the element when
    ``use_w`` (quasi-static vertical input; else the element's nominal load). ``agz`` given: the
    vertical dof of the mass on the element's vertical spring (``el`` displacement-controlled),
    starting from static equilibrium. ``stored(o, ux, uy)``: recoverable energy [J] of one
    bearing. Returns (histories, statistics).
    """
    n = agx.size
    vertical = agz is not None
    bi = agy is not None
    gx = agx.tolist()
    gy = agy.tolist() if agy is not None else [0.0] * n
    fast = None if vertical else _direct_for(el)
    per_step = per_step_energy(el)
    if vertical:
        assert agz is not None and agy is not None
        kc = float(el.params.kc)
        w0 = m * G / nb / kc  # static compression [m] under the weight
        o = el.set_trial(0.0, 0.0, 0.0, 0.0, None, uz=w0)
        el.commit()
        state: tuple = (0.0, 0.0, 0.0, 0.0, -gx[0], -gy[0], o, w0, 0.0, float(agz[0]))
        loads: Any = list(np.stack([-agx, -agy, G + agz], axis=1))
        interp: Any = _interp_xyz
        attempt = _newton_xyz(el, m, nb, tolF, max_iter)
        work = _work_xyz(m, nb)
    else:
        Ws: list[Any] = Wh.tolist() if use_w else [None] * n
        evaluate = _evaluator(el, fast)
        o = evaluate(0.0, 0.0, 0.0, 0.0, Ws[0], 0.0)
        if fast is not None:
            fast.committed = fast.pending
        else:
            el.commit()
        state = (0.0, 0.0, 0.0, 0.0, -gx[0], -gy[0], o)
        loads = list(zip(gx, gy, Ws, strict=True))
        interp = interp_loads
        newton = _newton_xy if bi else _newton_x
        attempt = newton(evaluate, m, nb, tolF, max_iter)
        work = _work_xy(m, nb) if bi else _work_x(m, nb)
    ops = _fast_ops(fast) if fast is not None else element_ops(el)

    # the recorded histories (the others are zero)
    names = ["ux", "vx", "ax", "Fx", "N", "mu", "E_input", "E_bearing"]
    names += ["uy", "vy", "ay", "Fy"] if bi else []
    names += ["uz", "vz", "W"] if vertical else []
    names += ["E_rec"] if per_step else []
    cols = {k: [0.0] * n for k in names}
    UX, VX, AX, FX, NN, MU, EIN, EB = (cols[k] for k in names[:8])
    UY, VY, AY, FY, UZ, VZ, WW, EREC = (cols.get(k, []) for k in (
        "uy", "vy", "ay", "Fy", "uz", "vz", "W", "E_rec"))  # fmt: skip

    def record(i: int, s: tuple, e: tuple[float, ...]) -> None:
        x, y, vx, vy, ax, ay, o = s[:7]
        UX[i] = x
        VX[i] = vx
        AX[i] = ax
        FX[i] = o.Fx
        NN[i] = o.N
        MU[i] = o.mu
        EIN[i], EB[i] = e
        if bi:
            UY[i] = y
            VY[i] = vy
            AY[i] = ay
            FY[i] = o.Fy
        if vertical:
            UZ[i] = s[7]
            VZ[i] = s[8]
            WW[i] = o.W
        if per_step:
            EREC[i] = nb * stored(o, x, y)

    stats = march(n, dt, loads, interp, state, (0.0, 0.0), attempt, work, record, ops,
                  max_sub, on_failure, cb)  # fmt: skip
    if fast is not None:
        fast.finish()
    return rigid_histories(el, m, nb, cols, Wh, per_step, bi, vertical), stats


def rigid_histories(
    el: Any,
    m: float,
    nb: int,
    cols: dict[str, Any],
    Wh: np.ndarray,
    per_step: bool,
    bi: bool,
    vertical: bool,
) -> dict[str, np.ndarray]:
    """The histories of the rigid mass from the recorded columns (lists or arrays; a missing
    one is zero), energies included; shared by this loop and the compiled driver."""
    n = len(cols["ux"])
    a = {k: np.asarray(cols[k]) if k in cols else np.zeros(n) for k in (
        "ux", "uy", "vx", "vy", "ax", "ay", "Fx", "Fy", "N", "mu", "E_input", "E_bearing",
        "E_rec", "uz", "vz", "W")}  # fmt: skip
    ux, uy, vx, vy, Fx, Fy, N = (a[k] for k in ("ux", "uy", "vx", "vy", "Fx", "Fy", "N"))
    extra: dict[str, np.ndarray] = {}
    if vertical:
        v = np.stack([vx, vy, a["vz"]], axis=1)
        ek = 0.5 * m * np.einsum("ij,ij->i", v, v)
        erec = _vertical_recoverable(el.params, m, nb, a)
        extra = {"uz": a["uz"], "W": a["W"]}
    else:
        ek = 0.5 * m * (vx * vx + vy * vy) if bi else 0.5 * m * vx * vx
        erec = a["E_rec"] if per_step else nb * stored_energy_history(el, ux, uy, Fx, Fy, N, Wh)
    z = np.zeros(ux.size)
    h = {
        "ux": ux, "uy": uy, "vx": vx, "vy": vy, "ax": a["ax"], "ay": a["ay"],
        "Fx": Fx, "Fy": Fy, "Vx": nb * Fx, "Vy": nb * Fy, "N": N, "mu": a["mu"], **extra,
    }  # fmt: skip
    h.update(energy_columns(a["E_input"], ek, z, z.copy(), a["E_bearing"], erec))
    return h


def _vertical_recoverable(p: Any, m: float, nb: int, a: dict[str, np.ndarray]) -> np.ndarray:
    """Recoverable energy [J] of the bearings with the vertical dof: vertical spring (relative to
    the static state) minus the work of gravity, plus the pre-sliding spring."""
    kc = float(p.kc)
    W0 = m * G / nb
    w0 = W0 / kc
    Wv = a["W"]
    kv = np.where(Wv >= 0, kc, float(p.kt))
    with np.errstate(divide="ignore", invalid="ignore"):
        se = np.where(kv > 0, Wv * Wv / (2 * np.where(kv > 0, kv, 1.0)), 0.0)
    erec = nb * (se - W0 * W0 / (2 * kc)) - m * G * (a["uz"] - w0)
    if math.isfinite(p.R):
        qx = a["Fx"] - a["N"] / p.R * a["ux"]
        qy = a["Fy"] - a["N"] / p.R * a["uy"]
    else:
        qx, qy = a["Fx"], a["Fy"]
    return erec + nb * (qx * qx + qy * qy) / (2 * p.ke)  # type: ignore[no-any-return]
