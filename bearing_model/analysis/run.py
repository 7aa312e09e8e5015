"""Nonlinear time-history analysis of base-isolated structures on VFS bearings: the entry point.

Models
------
- A rigid mass ``W/g`` on the isolation layer (one bearing, or ``n_bearings`` identical ones),
  uni-directional (x) or bi-directional (x, y), optionally with its vertical dof
  (:mod:`.rigid`).
- A shear-type stick model (:class:`~bearing_model.analysis.structure.Structure`): an isolation
  slab and ``n`` floors on ``N`` identical bearings (:mod:`.stick`).

Ground acceleration in x and y; an optional vertical component changes the bearing load
quasi-statically, ``W(t) = W (1 + ag_z / g)`` (the element's vertical behaviour: normal force,
uplift when W <= 0), or drives the vertical dof of the rigid mass (``vertical="dynamic"``);
without it W is constant.

Integration
-----------
Newmark constant average acceleration (gamma = 1/2, beta = 1/4) in displacements relative to the
ground, Newton iterations on the consistent Jacobian
``M/(beta h^2) + (C + N C_b) gamma/(beta h) + K + N K_b`` with the element's tangent
``K_b = [[kxx, kxy], [kyx, kyy]]`` and velocity tangent ``C_b = [[cxx, ...]]``. A step whose
Newton iteration fails is retried as 2, 4, ... 2^max_subdivisions sub-steps (ground motion
interpolated linearly); the count is in the result (:mod:`.integrator`, which also keeps the
energy balance). The rigid-mass loop uses plain floats (the per-step cost is the element's).

Drivers
-------
A :class:`bearing_model.VFSBearing` whose friction laws have a kernel form runs on the compiled
driver (:mod:`.compiled`: ``kernel/vfs_analysis*.c`` around the element's ``vfs_trial``, ~1 us a
step), every other element on the Python loops (:mod:`.rigid`, :mod:`.stick`), which are the
reference implementation: both give the same results (tests: 1e-9 of the peak, the same
sub-division counts). ``compiled=False`` forces the reference; ``stats["driver"]`` says which ran.

Units: SI (m, s, kg, N). Forces on the bearing are its resisting force.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..multilinear import MultilinearBearing
from ..units import G
from .groundmotion import GroundMotion
from .integrator import stored_energy_fn
from .rigid import rigid_loop
from .stick import stick_loop
from .structure import Structure

__all__ = [
    "AnalysisResult",
    "MultilinearBearing",
    "run_analysis",
    "rigid_mass",
    "make_element",
]


# --------------------------------------------------------------------------- elements
def make_element(bearing: Any, weight: float) -> Any:
    """An element for one bearing carrying ``weight`` [N].

    ``bearing`` is a :class:`~bearing_model.spec.BearingSpec`, a preset name or bearing-file path
    (element :class:`bearing_model.VFSBearing`), a dict ``{"model": "multilinear", "mu", "R",
    "beta"[, "activation_displacement" | "k_init"]}`` (Eq. 2.33-2.36 on the element's return map,
    :func:`bearing_model.multilinear.multilinear_params`, Coulomb friction, N from Eq. 2.29 with
    the pendulum radius 2R/(1+beta)), the same with ``"model": "multilinear-constant-n"``
    (:class:`~bearing_model.multilinear.MultilinearBearing`, N = W), or a callable
    ``weight -> element``.
    """
    if isinstance(bearing, Mapping) and bearing.get("model") == "multilinear":
        # the lead's multi-linear parameters on the element's return map (N from Eq. 2.29)
        from .. import BearingSpec, Coulomb, Ring, VFSBearing
        from ..multilinear import multilinear_params

        act = float(bearing.get("activation_displacement", 1e-5))
        mu = float(bearing["mu"])
        k0 = float(bearing["k_init"]) if bearing.get("k_init") else mu * weight / act
        fr = Coulomb(mu)
        dummy = BearingSpec(
            radius_of_curvature=math.inf,
            pad_radius=1.0,
            rings=(Ring(2.0, fr),),
            activation_displacement=None,
            k_init=k0,
        )
        el = VFSBearing(dummy, weight=weight)
        el.params = multilinear_params(fr, float(bearing["R"]), float(bearing["beta"]), k0)
        el.spec = el.params.spec
        return el
    if isinstance(bearing, Mapping) and bearing.get("model") == "multilinear-constant-n":
        return MultilinearBearing(
            bearing["mu"],
            bearing["R"],
            bearing["beta"],
            weight,
            bearing.get("activation_displacement", 1e-5),
            bearing.get("k_init"),
        )
    if callable(bearing) and not isinstance(bearing, type):
        return bearing(weight)
    from .. import VFSBearing, load_bearing  # the element core (lead)

    spec = bearing if hasattr(bearing, "rings") else load_bearing(bearing)
    return VFSBearing(spec, weight=weight)


# ---------------------------------------------------------------------------- result
@dataclass
class AnalysisResult:
    """Histories (``history``: numpy arrays on the ground-motion time grid), EDPs, energy, stats.

    ``history`` keys: t; ux, uy (isolator displacement relative to the ground) [m]; vx, vy [m/s];
    Fx, Fy (force of one bearing) [N]; Vx, Vy (base shear, all bearings) [N]; N [N]; mu;
    ag_x, ag_y [m/s^2]; for stick models also ``u_floor{i}_x/_y`` (relative to ground) and
    ``a_floor{i}_x/_y`` (absolute) for levels i = 0 (isolation slab) .. n; energies E_*.
    """

    history: dict[str, np.ndarray]
    edp: dict[str, Any]
    energy: dict[str, float]
    stats: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)

    def columns(self, keys: list[str] | None = None) -> dict[str, np.ndarray]:
        """The CSV columns (default: every history, ``t`` first)."""
        ks = keys or list(self.history)
        return {k: self.history[k] for k in ks}

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable summary: EDPs, energy balance, solver statistics, metadata."""
        return {"edp": self.edp, "energy": self.energy, "stats": self.stats, "meta": self.meta}


def _edps(
    h: dict[str, np.ndarray], W_total: float, n_floors: int, heights: tuple[float, ...] | None
) -> dict[str, Any]:
    r = np.hypot(h["ux"], h["uy"])
    ipk = int(np.argmax(r))
    peak = float(r[ipk])
    resid = float(r[-1])
    V = np.hypot(h["Vx"], h["Vy"])
    e: dict[str, Any] = {
        "peak_displacement": peak,
        "peak_displacement_time": float(h["t"][ipk]),
        "peak_displacement_x": float(np.max(np.abs(h["ux"]))),
        "peak_displacement_y": float(np.max(np.abs(h["uy"]))),
        "residual_displacement": resid,
        "residual_displacement_x": float(h["ux"][-1]),
        "residual_displacement_y": float(h["uy"][-1]),
        "residual_over_peak": resid / peak if peak > 0 else 0.0,
        "peak_base_shear": float(np.max(V)),
        "peak_base_shear_over_weight": float(np.max(V)) / W_total,
        "min_normal_force": float(np.min(h["N"])),
        "uplift": bool(np.any(h["N"] <= 0.0)),
    }
    if "temperature" in h:  # frictional heating (ptv): the sliding surface's peak [degC]
        e["peak_temperature"] = float(np.max(h["temperature"]))
    if n_floors > 0:
        pfa, pisd, pisd_ratio = [], [], []
        for i in range(n_floors + 1):
            pfa.append(float(np.max(np.hypot(h[f"a_floor{i}_x"], h[f"a_floor{i}_y"]))))
        for i in range(1, n_floors + 1):
            dx = h[f"u_floor{i}_x"] - h[f"u_floor{i - 1}_x"]
            dy = h[f"u_floor{i}_y"] - h[f"u_floor{i - 1}_y"]
            d = float(np.max(np.hypot(dx, dy)))
            pisd.append(d)
            if heights is not None:
                pisd_ratio.append(d / heights[i - 1])
        e["peak_floor_acceleration"] = pfa  # levels 0 (isolation slab) .. n, absolute, m/s^2
        e["peak_interstory_drift"] = pisd  # stories 1..n, m
        if heights is not None:
            e["peak_interstory_drift_ratio"] = pisd_ratio
    else:
        ax = h["ax"] + h["ag_x"]
        ay = h["ay"] + h["ag_y"]
        e["peak_floor_acceleration"] = [float(np.max(np.hypot(ax, ay)))]
        e["peak_interstory_drift"] = []
    return e


def _temperature(el: Any, dt: float, hist: dict[str, np.ndarray]) -> None:
    """The surface temperature history [degC] of a heating bearing (a ``ptv`` law), replayed
    along the recorded history (:func:`bearing_model.element.replay_temperature`)."""
    from ..element import Params, replay_temperature

    p = getattr(el, "params", None)
    if not isinstance(p, Params) or p.heat is None:
        return
    hist["temperature"] = replay_temperature(p, dt, hist["ux"], hist["uy"], hist["vx"],
                                             hist["vy"], hist["N"])


# ------------------------------------------------------------------------------ driver
def _check_options(gm: Any, weight: Any, tol: Any, max_iter: Any, max_subdivisions: Any) -> None:
    """Options of :func:`run_analysis` (bearing_model.validate), before anything is allocated."""
    from ..validate import MAX_LOAD, count, number

    if not isinstance(gm, GroundMotion):
        raise InputError(f"must be a GroundMotion, got {type(gm).__name__}",
                         field="ground_motion")
    if weight is not None:
        number(weight, "weight", gt=0, le=MAX_LOAD)
    number(tol, "tol", gt=0, lt=1)
    count(max_iter, "max_iter", ge=1, le=10_000)
    count(max_subdivisions, "max_subdivisions", ge=0, le=20)


def run_analysis(
    bearing: Any,
    ground_motion: GroundMotion,
    weight: float | None = None,
    structure: Structure | None = None,
    *,
    n_bearings: int = 1,
    bidirectional: bool | None = None,
    vertical: bool | str = True,
    tol: float = 1e-8,
    max_iter: int = 25,
    max_subdivisions: int = 6,
    on_failure: str = "raise",
    progress: bool | Callable[[int, int], None] = False,
    element: Any = None,
    fast: bool = True,
    compiled: bool | None = None,
) -> AnalysisResult:
    """Time-history analysis of a rigid mass or a stick model on the isolation layer.

    ``bearing``: see :func:`make_element` (or pass a ready ``element`` for one bearing).
    ``weight`` [N]: total weight on the isolation layer (rigid mass ``weight/g``); with a
    ``structure`` it defaults to the structure's weight and must agree with it to 0.5 %.
    ``n_bearings`` identical bearings for the rigid mass (a structure brings its own).
    ``bidirectional``: default is whether the record has ``ag_y``. ``vertical``: True uses
    ``ag_z`` (if present) quasi-statically, ``W(t) = W (1 + ag_z/g)``; False ignores it;
    ``"dynamic"`` (rigid mass only) adds the vertical dof of the mass on the element's vertical
    spring (``vertical.k_compression`` / ``k_tension`` of the bearing, Eq. 2.30-2.32, with the
    coupling of the curved surface), starting from static equilibrium.
    ``tol``: Newton tolerance on the force residual, relative to the weight.
    ``on_failure``: ``"raise"`` (ConvergenceError) or ``"accept"`` (count, go on) when Newton
    fails even at the finest sub-step. ``progress``: True for a tqdm bar on stderr, or a
    callback ``(done, total)`` (the compiled driver reports once, at the end). ``fast``:
    plain-float loops for the rigid mass (default); False runs it through the generic numpy path
    of the stick models (Python reference, implies ``compiled=False``). ``compiled``: None (the
    compiled driver where it applies), True (require it: InputError where it does not apply),
    False (the Python loops, the reference implementation).
    """
    _check_options(ground_motion, weight, tol, max_iter, max_subdivisions)
    gm = ground_motion
    if structure is not None:
        W_total = structure.total_weight
        if weight is not None and abs(weight - W_total) > 5e-3 * W_total:
            raise InputError(
                f"--weight {weight:.6g} N differs from the structure's weight {W_total:.6g} N "
                "(g x total mass)",
                field="weight",
            )
        nb = structure.n_bearings
    else:
        if weight is None or not (weight > 0 and math.isfinite(weight)):
            raise InputError(f"weight must be > 0 N, got {weight!r}", field="weight")
        W_total = float(weight)
        if not (isinstance(n_bearings, int) and n_bearings >= 1):
            raise InputError("n_bearings must be an integer >= 1", field="n_bearings")
        nb = n_bearings
    if on_failure not in ("raise", "accept"):
        raise InputError("on_failure must be 'raise' or 'accept'", field="on_failure")
    W_b = W_total / nb
    dynamic_z = vertical == "dynamic"
    if vertical not in (True, False, "dynamic"):
        raise InputError("vertical must be True, False or 'dynamic'", field="vertical")
    if dynamic_z:
        if structure is not None:
            raise InputError(
                "dynamic vertical response is implemented for the rigid mass only", field="vertical"
            )
        if element is None:
            from .. import VFSBearing, load_bearing

            spec = bearing if hasattr(bearing, "rings") else load_bearing(bearing)
            element = VFSBearing(spec, weight=W_b, vertical="displacement")
    el = element if element is not None else make_element(bearing, W_b)
    use_c = _use_compiled(compiled, fast, el, dynamic_z, max_iter, max_subdivisions)
    bi = gm.bidirectional if bidirectional is None else bool(bidirectional)
    n = gm.n
    agx = gm.ag_x
    agy = gm.ag_y if (bi and gm.ag_y is not None) else np.zeros(n)
    if vertical and gm.ag_z is not None:
        Wh = W_b * (1.0 + gm.ag_z / G)
        use_w = True
    else:
        Wh = np.full(n, W_b)
        use_w = False

    cb: Callable[[int, int], None] | None = None
    bar = None
    if progress is True:
        try:
            from tqdm import tqdm

            bar = tqdm(total=n - 1, unit="step", mininterval=0.5, leave=False)
            cb = lambda i, tot: bar.update(i - bar.n)  # noqa: E731
        except ImportError:  # pragma: no cover
            cb = None
    elif callable(progress):
        cb = progress

    t0 = time.perf_counter()
    c0_cpu = time.process_time()
    try:
        m = W_total / G
        tolF = tol * W_total
        stored = stored_energy_fn(el, W_b)
        if use_c:
            from . import compiled as cdrv

            if structure is None and fast:
                h, stats = cdrv.rigid(
                    el, m, nb, agx, agy if (bi or dynamic_z) else None, gm.dt, tolF, max_iter,
                    max_subdivisions, on_failure, Wh, use_w,
                    agz=(gm.ag_z if gm.ag_z is not None else np.zeros(n)) if dynamic_z else None,
                )  # fmt: skip
                use_w = use_w or dynamic_z
            else:
                h, stats = cdrv.stick(
                    el, bearing, W_total, W_b, nb, structure, bi, agx, agy, Wh, use_w, gm.dt,
                    tolF, max_iter, max_subdivisions, on_failure,
                )  # fmt: skip
            if cb is not None:
                cb(n - 1, n - 1)
        elif dynamic_z:
            agz = gm.ag_z if gm.ag_z is not None else np.zeros(n)
            h, stats = rigid_loop(
                el, m, nb, agx, agy, gm.dt, tolF, max_iter, max_subdivisions, on_failure, cb,
                stored, Wh, use_w, agz=agz,
            )  # fmt: skip
            use_w = True
        elif structure is None and fast:
            h, stats = rigid_loop(
                el, m, nb, agx, agy if bi else None, gm.dt, tolF, max_iter, max_subdivisions,
                on_failure, cb, stored, Wh, use_w,
            )  # fmt: skip
        else:
            h, stats = stick_loop(
                el, bearing, W_total, W_b, nb, structure, bi, agx, agy, Wh, use_w, gm.dt, tolF,
                max_iter, max_subdivisions, on_failure, cb, stored,
            )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    stats["driver"] = "compiled" if use_c else "python"
    stats["wall_time_s"] = time.perf_counter() - t0
    stats["cpu_time_s"] = time.process_time() - c0_cpu
    h["t"] = gm.t + float(gm.meta.get("t0", 0.0))  # the record's own time axis
    h["ag_x"] = agx
    h["ag_y"] = agy
    order = [
        "t",
        "ux",
        "uy",
        "vx",
        "vy",
        "ax",
        "ay",
        "Fx",
        "Fy",
        "Vx",
        "Vy",
        "N",
        "mu",
        "ag_x",
        "ag_y",
    ]
    hist = {k: h[k] for k in order}
    hist.update({k: v for k, v in h.items() if k not in hist})
    _temperature(el, gm.dt, hist)
    nf = 0 if structure is None else structure.n_floors
    edp = _edps(hist, W_total, nf, None if structure is None else structure.story_heights)
    E = {k: float(hist[k][-1]) for k in hist if k.startswith("E_")}
    Ein_max = float(np.max(np.abs(hist["E_input"])))
    res = hist["E_residual"]
    E["residual_over_input"] = float(np.max(np.abs(res)) / Ein_max) if Ein_max > 0 else 0.0
    E["balance_ok"] = bool(E["residual_over_input"] < 0.01)
    meta = {
        "record": gm.name,
        "dt": gm.dt,
        "n_steps": n - 1,
        "duration": gm.duration,
        "weight_total": W_total,
        "weight_per_bearing": W_b,
        "n_bearings": nb,
        "bidirectional": bi,
        "vertical": "dynamic" if dynamic_z else use_w,
        "model": "rigid mass" if structure is None else f"stick, {nf} floors",
        "integrator": "Newmark average acceleration (gamma 1/2, beta 1/4), Newton",
    }
    return AnalysisResult(hist, edp, E, stats, meta)


def _use_compiled(compiled: bool | None, fast: bool, el: Any, dynamic: bool, max_iter: int,
                  max_sub: int) -> bool:
    """Whether :func:`run_analysis` runs on the compiled driver (see its ``compiled``)."""
    if compiled is False or not fast:
        if compiled:
            raise InputError("compiled=True needs fast=True", field="compiled")
        return False
    from . import compiled as cdrv

    ok = cdrv.applicable(el, dynamic=dynamic, max_iter=max_iter, max_sub=max_sub)
    if compiled and not ok:
        why = ("it is not built" if not cdrv.available() else
               "it runs VFSBearing elements whose friction laws have a kernel form")
        raise InputError(f"the compiled driver does not apply: {why}", field="compiled")
    return ok


def rigid_mass(
    bearing: Any, ground_motion: GroundMotion, weight: float, **kw: Any
) -> AnalysisResult:
    """Shorthand for :func:`run_analysis` without a structure."""
    return run_analysis(bearing, ground_motion, weight, None, **kw)
