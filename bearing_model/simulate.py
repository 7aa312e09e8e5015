"""Drive the element along a displacement history (the engine of ``vfs simulate``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .element import Params, State, trial
from .errors import InputError, VFSError
from .spec import BearingSpec
from .validate import MAX_LOAD, MAX_SAMPLES, number, plain

#: Output columns of :func:`simulate`, in order.
COLUMNS = (
    "t",
    "ux",
    "uy",
    "vx",
    "vy",
    "Fx",
    "Fy",
    "N",
    "W",
    "mu",
    "r",
    "uncovered",
    "sliding",
    "uplift",
    "slip",
    "work",
)
#: Extra column of :func:`simulate` for bearings with frictional heating (a PTV law).
TEMPERATURE = "temperature"  #: surface temperature [degC]


def velocity_from_history(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Slider velocity [m/s] from a displacement history: second-order central differences
    (one-sided at the ends), valid for non-uniform time steps."""
    if len(t) < 2:
        return np.zeros_like(u)
    return np.gradient(u, t, edge_order=2 if len(t) > 2 else 1)


def simulate(
    spec: BearingSpec,
    t: np.ndarray,
    ux: np.ndarray,
    uy: np.ndarray | None = None,
    W: float | np.ndarray = 0.0,
    *,
    weight: float | None = None,
    vx: np.ndarray | None = None,
    vy: np.ndarray | None = None,
    k_init: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    fast: bool | None = None,
) -> dict[str, np.ndarray]:
    """Run the element along the history ``t`` [s], ``ux``/``uy`` [m] with vertical load ``W`` [N]
    (scalar or per row, compression positive). ``weight`` is the nominal load for k_init
    (default: W if scalar, else the median of W). Velocities default to
    :func:`velocity_from_history`. Returns the columns of :data:`COLUMNS` as arrays, and
    :data:`TEMPERATURE` [degC] (the sliding surface's) when a friction law heats (``ptv``); the
    time steps of ``t`` drive the heating.

    ``fast``: None uses the compiled path (:mod:`bearing_model.fast`) when it applies, False
    forces the reference path (:func:`bearing_model.element.trial` step by step), True requires
    the compiled path.

    Errors name the offending row (1-based data row) or column.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise InputError(f"must be one-dimensional, got shape {t.shape}", field="t")
    n = len(t)
    if n > MAX_SAMPLES:
        raise InputError(f"{n} samples, more than the {MAX_SAMPLES} accepted", field="t")
    if weight is not None:
        weight = number(weight, "weight", gt=0, le=MAX_LOAD)
    if k_init is not None:
        k_init = number(k_init, "k_init", gt=0)
    if np.ndim(W) == 0:
        number(W, "W", le=MAX_LOAD, ge=-MAX_LOAD)
    ux = np.asarray(ux, dtype=float)
    uy = np.zeros(n) if uy is None else np.asarray(uy, dtype=float)
    Wa = np.full(n, float(W)) if np.ndim(W) == 0 else np.asarray(W, dtype=float)
    for name, arr in (("ux", ux), ("uy", uy), ("W", Wa)):
        if arr.shape != (n,):
            raise InputError(f"length {arr.shape} differs from t ({n})", field=name)
        bad = np.nonzero(~np.isfinite(arr))[0]
        if bad.size:
            raise InputError(f"value is {plain(arr[bad[0]])}", row=int(bad[0]) + 1, field=name)
    big = np.nonzero(np.abs(Wa) > MAX_LOAD)[0]
    if big.size:
        raise InputError(f"|W| = {plain(abs(Wa[big[0]]))} N is more than {plain(MAX_LOAD)} N",
                         row=int(big[0]) + 1, field="W")
    if n and not np.all(np.isfinite(t)):
        raise InputError(
            "non-finite time", row=int(np.nonzero(~np.isfinite(t))[0][0]) + 1, field="t"
        )
    d = np.diff(t)
    if np.any(~(d > 0)):
        i = int(np.nonzero(~(d > 0))[0][0])
        raise InputError(
            f"time does not increase ({plain(t[i])} then {plain(t[i + 1])})", row=i + 2,
            field="t"
        )
    if weight is None:
        weight = float(W) if np.ndim(W) == 0 else float(np.median(Wa))
    vx = velocity_from_history(t, ux) if vx is None else np.asarray(vx, dtype=float)
    vy = velocity_from_history(t, uy) if vy is None else np.asarray(vy, dtype=float)
    for name, arr in (("vx", vx), ("vy", vy)):
        if arr.shape != (n,):
            raise InputError(f"length {arr.shape} differs from t ({n})", field=name)
        bad = np.nonzero(~np.isfinite(arr))[0]
        if bad.size:
            raise InputError(f"value is {plain(arr[bad[0]])}", row=int(bad[0]) + 1, field=name)
    ke = k_init if k_init is not None else spec.k_initial(weight)
    p = Params(spec, ke)
    R = spec.radius_of_curvature
    r_all = np.hypot(ux, uy)
    far = np.nonzero(r_all >= R)[0]
    if far.size:
        i = int(far[0])
        raise InputError(f"|u| = {r_all[i]:.6g} m >= R = {R:.6g} m", row=i + 1, field="ux")
    out = {c: np.zeros(n) for c in COLUMNS}
    if p.heat is not None:
        out[TEMPERATURE] = np.zeros(n)
    steps = np.concatenate(([0.0], d)) if n else np.zeros(0)  # time since the previous row
    out["t"][:] = t
    out["ux"][:] = ux
    out["uy"][:] = uy
    out["vx"][:] = vx
    out["vy"][:] = vy
    from . import fast as _fast

    use_fast = _fast.applicable(p) if fast is None else fast
    if use_fast:
        if not _fast.applicable(p):
            raise InputError("the compiled path does not apply to this bearing", field="fast")
        arr, _, (code, row, val) = _fast.run_history(p, ux, uy, vx, vy, Wa, None, steps)
        if code != _fast.OK:
            # re-run the failing step on the reference path for the exact error
            st_ref = State()
            for i in range(row + 1):
                try:
                    _, st_ref = trial(p, st_ref, ux[i], uy[i], vx[i], vy[i], Wa[i], None,
                                      steps[i])
                except VFSError as exc:
                    raise InputError(str(exc), row=i + 1) from exc
            raise InputError(f"compiled path failed (code {code}, value {val})", row=row + 1)
        for j, name in enumerate(_fast.FAST_COLUMNS):
            if name in out:
                out[name][:] = arr[:, j]
        if progress is not None:
            progress(n, n)
        return out
    st = State()
    Fx, Fy, N_, Wo, mu, rr, unc, sl, up, slip, work = (
        out[k]
        for k in ("Fx", "Fy", "N", "W", "mu", "r", "uncovered", "sliding", "uplift", "slip", "work")
    )
    uxl, uyl, vxl, vyl, Wl = ux.tolist(), uy.tolist(), vx.tolist(), vy.tolist(), Wa.tolist()
    hl = steps.tolist()
    temp = out.get(TEMPERATURE)
    step = max(1, n // 100)
    for i in range(n):
        try:
            res, st = trial(p, st, uxl[i], uyl[i], vxl[i], vyl[i], Wl[i], None, hl[i])
        except VFSError as exc:
            raise InputError(str(exc), row=i + 1) from exc
        Fx[i] = res.Fx
        Fy[i] = res.Fy
        N_[i] = res.N
        Wo[i] = res.W
        mu[i] = res.mu
        rr[i] = res.r
        unc[i] = res.uncovered
        sl[i] = res.sliding
        up[i] = res.uplift
        slip[i] = st.slip
        work[i] = st.work
        if temp is not None:
            temp[i] = st.temperature(p)
        if progress is not None and i % step == 0:
            progress(i, n)
    return out


def sine_history(
    amplitude: float, period: float, cycles: float, dt: float, phase: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A sine displacement history ``amplitude sin(2 pi t / period + phase)`` [m], time step dt."""
    t = np.arange(0.0, cycles * period + 0.5 * dt, dt)
    return t, amplitude * np.sin(2.0 * math.pi * t / period + phase)


def harmonic_test(
    amplitude: float = 0.3, peak_velocity: float = 0.5, cycles: int = 3, dt: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """The seed's EUCENTRE harmonic test (Sec. 2.4): ``cycles`` sine cycles of ``amplitude`` [m]
    with peak velocity [m/s] (period 2 pi A / v_peak)."""
    period = 2.0 * math.pi * amplitude / peak_velocity
    return sine_history(amplitude, period, cycles, dt)
