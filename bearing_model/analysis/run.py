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
    "AnalysisStream",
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


class _Peaks:
    """What :func:`_edps` needs of the histories, gathered chunk by chunk (:meth:`update`):
    running maxima and minima, the first row of the peak displacement, the last row."""

    def __init__(self, n_floors: int) -> None:
        self.n_floors = n_floors
        self.peak, self.t_peak = -math.inf, math.nan
        self.px = self.py = self.V = self.T = -math.inf
        self.N = math.inf
        self.last = (math.nan, math.nan, math.nan)  # r, ux, uy of the last row
        self.uplift = False
        self.pfa = [-math.inf] * (n_floors + 1)
        self.pisd = [-math.inf] * n_floors
        self.heats = False

    def update(self, h: Mapping[str, np.ndarray]) -> None:
        if not len(h["ux"]):
            return
        r = np.hypot(h["ux"], h["uy"])
        ipk = int(np.argmax(r))
        if r[ipk] > self.peak:
            self.peak, self.t_peak = float(r[ipk]), float(h["t"][ipk])
        self.last = (float(r[-1]), float(h["ux"][-1]), float(h["uy"][-1]))
        self.px = max(self.px, float(np.max(np.abs(h["ux"]))))
        self.py = max(self.py, float(np.max(np.abs(h["uy"]))))
        self.V = max(self.V, float(np.max(np.hypot(h["Vx"], h["Vy"]))))
        self.N = min(self.N, float(np.min(h["N"])))
        self.uplift = self.uplift or bool(np.any(h["N"] <= 0.0))
        if "temperature" in h:
            self.heats = True
            self.T = max(self.T, float(np.max(h["temperature"])))
        if self.n_floors > 0:
            for i in range(self.n_floors + 1):
                self.pfa[i] = max(self.pfa[i], float(np.max(np.hypot(h[f"a_floor{i}_x"],
                                                                     h[f"a_floor{i}_y"]))))
            for i in range(1, self.n_floors + 1):
                dx = h[f"u_floor{i}_x"] - h[f"u_floor{i - 1}_x"]
                dy = h[f"u_floor{i}_y"] - h[f"u_floor{i - 1}_y"]
                self.pisd[i - 1] = max(self.pisd[i - 1], float(np.max(np.hypot(dx, dy))))
        else:
            ax = h["ax"] + h["ag_x"]
            ay = h["ay"] + h["ag_y"]
            self.pfa[0] = max(self.pfa[0], float(np.max(np.hypot(ax, ay))))

    def edps(self, W_total: float, heights: tuple[float, ...] | None) -> dict[str, Any]:
        peak, (resid, rx, ry) = self.peak, self.last
        e: dict[str, Any] = {
            "peak_displacement": peak,
            "peak_displacement_time": self.t_peak,
            "peak_displacement_x": self.px,
            "peak_displacement_y": self.py,
            "residual_displacement": resid,
            "residual_displacement_x": rx,
            "residual_displacement_y": ry,
            "residual_over_peak": resid / peak if peak > 0 else 0.0,
            "peak_base_shear": self.V,
            "peak_base_shear_over_weight": self.V / W_total,
            "min_normal_force": self.N,
            "uplift": self.uplift,
        }
        if self.heats:  # frictional heating (ptv): the sliding surface's peak [degC]
            e["peak_temperature"] = self.T
        if self.n_floors > 0:
            e["peak_floor_acceleration"] = list(self.pfa)  # levels 0 .. n, absolute, m/s^2
            e["peak_interstory_drift"] = list(self.pisd)  # stories 1..n, m
            if heights is not None:
                e["peak_interstory_drift_ratio"] = [d / hh for d, hh in
                                                    zip(self.pisd, heights, strict=False)]
        else:
            e["peak_floor_acceleration"] = [self.pfa[0]]
            e["peak_interstory_drift"] = []
        return e


def _edps(
    h: dict[str, np.ndarray], W_total: float, n_floors: int, heights: tuple[float, ...] | None
) -> dict[str, Any]:
    g = _Peaks(n_floors)
    g.update(h)
    return g.edps(W_total, heights)


class _Energy:
    """The energy summary of :func:`run_analysis`, gathered chunk by chunk: the last row of
    every ``E_*`` history, the peaks of |E_input| and |E_residual|."""

    def __init__(self) -> None:
        self.last: dict[str, float] = {}
        self.input_max = self.residual_max = 0.0

    def update(self, h: Mapping[str, np.ndarray]) -> None:
        if not len(h["E_input"]):
            return
        self.last = {k: float(h[k][-1]) for k in h if k.startswith("E_")}
        self.input_max = max(self.input_max, float(np.max(np.abs(h["E_input"]))))
        self.residual_max = max(self.residual_max, float(np.max(np.abs(h["E_residual"]))))

    def summary(self) -> dict[str, Any]:
        E: dict[str, Any] = dict(self.last)
        Ein_max = self.input_max
        E["residual_over_input"] = (float(self.residual_max / Ein_max) if Ein_max > 0
                                    else 0.0)
        E["balance_ok"] = bool(E["residual_over_input"] < 0.01)
        return E


class _Replay:
    """The surface temperature of a heating bearing (a ``ptv`` law) replayed along the recorded
    histories, chunk after chunk (:func:`bearing_model.element.replay_temperature`)."""

    def __init__(self, p: Any) -> None:
        from ..element import State

        self.p, self.state, self.first = p, State(law=p.law0), True

    def rows(self, dt: float, h: Mapping[str, np.ndarray]) -> np.ndarray:
        from ..element import replay_temperature_rows

        out, self.state = replay_temperature_rows(self.p, dt, h["ux"], h["uy"], h["vx"],
                                                  h["vy"], h["N"], self.state, self.first)
        self.first = False
        return out  # type: ignore[no-any-return]


def _temperature(el: Any) -> _Replay | None:
    """The replay of a heating bearing's temperature, or None (no frictional heating)."""
    from ..element import Params

    p = getattr(el, "params", None)
    if not isinstance(p, Params) or p.heat is None:
        return None
    return _Replay(p)


# ------------------------------------------------------------------------------ driver
def _check_options(gm: Any, weight: Any, tol: Any, max_iter: Any, max_subdivisions: Any) -> None:
    """Options of :func:`run_analysis` (bearing_model.validate), before anything is allocated."""
    from ..validate import MAX_LOAD, count, number

    if gm is not None and not isinstance(gm, GroundMotion):
        raise InputError(f"must be a GroundMotion, got {type(gm).__name__}",
                         field="ground_motion")
    if weight is not None:
        number(weight, "weight", gt=0, le=MAX_LOAD)
    number(tol, "tol", gt=0, lt=1)
    count(max_iter, "max_iter", ge=1, le=10_000)
    count(max_subdivisions, "max_subdivisions", ge=0, le=20)


def _layer(weight: Any, structure: Structure | None, n_bearings: Any, on_failure: Any
           ) -> tuple[float, int]:
    """The total weight [N] on the isolation layer and its number of bearings (a structure's
    own: ``weight``, when given, must agree with its g x mass to 0.5 %); InputError naming the
    option that is wrong (``on_failure`` too)."""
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
    return W_total, nb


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
    W_total, nb = _layer(weight, structure, n_bearings, on_failure)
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

    cb, close = _progress(progress, n)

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
        close()
    stats["driver"] = "compiled" if use_c else "python"
    stats["wall_time_s"] = time.perf_counter() - t0
    stats["cpu_time_s"] = time.process_time() - c0_cpu
    hist = _histories(h, gm.t + float(gm.meta.get("t0", 0.0)), agx, agy)  # the record's time
    temp = _temperature(el)
    if temp is not None:
        hist["temperature"] = temp.rows(gm.dt, hist)
    nf = 0 if structure is None else structure.n_floors
    peaks, energy = _Peaks(nf), _Energy()
    peaks.update(hist)
    energy.update(hist)
    edp = peaks.edps(W_total, None if structure is None else structure.story_heights)
    meta = _meta(gm.name, gm.dt, n, W_total, W_b, nb, bi,
                 "dynamic" if dynamic_z else use_w, structure)
    return AnalysisResult(hist, edp, energy.summary(), stats, meta)


#: the order of the histories of :class:`AnalysisResult` (the others follow)
_ORDER = ("t", "ux", "uy", "vx", "vy", "ax", "ay", "Fx", "Fy", "Vx", "Vy", "N", "mu", "ag_x",
          "ag_y")


def _histories(h: dict[str, np.ndarray], t: np.ndarray, agx: np.ndarray, agy: np.ndarray
               ) -> dict[str, np.ndarray]:
    """A driver's histories with the time and the ground motion, in :data:`_ORDER`."""
    h["t"] = t
    h["ag_x"] = agx
    h["ag_y"] = agy
    hist = {k: h[k] for k in _ORDER}
    hist.update({k: v for k, v in h.items() if k not in hist})
    return hist


def _meta(record: str, dt: float, n: int, W_total: float, W_b: float, nb: int, bi: bool,
          vertical: Any, structure: Structure | None) -> dict[str, Any]:
    nf = 0 if structure is None else structure.n_floors
    return {
        "record": record,
        "dt": dt,
        "n_steps": n - 1,
        "duration": (n - 1) * dt,
        "weight_total": W_total,
        "weight_per_bearing": W_b,
        "n_bearings": nb,
        "bidirectional": bi,
        "vertical": vertical,
        "model": "rigid mass" if structure is None else f"stick, {nf} floors",
        "integrator": "Newmark average acceleration (gamma 1/2, beta 1/4), Newton",
    }


class AnalysisStream:
    """:func:`run_analysis` on the compiled driver with the record fed in chunks, for records
    too long to hold with their histories (``vfs analyze``, issue 31): a rigid mass or a stick
    model (``structure``). :meth:`advance` takes the next samples of the ground motion and
    returns their histories (the columns of :attr:`AnalysisResult.history`), :meth:`result`
    the EDPs, the energy balance, the statistics and the metadata of the whole record. The same
    numbers as :func:`run_analysis` over the whole record, bit for bit: the one driver resumes
    each chunk where the last ended (:class:`bearing_model.analysis.compiled.Carry`).

    ``dt`` [s], ``n`` (samples of the whole record), ``t0`` (its first time) [s], ``name``,
    ``bidirectional`` (the record has ag_y) and ``has_z`` (it has ag_z) describe the record;
    the other arguments are :func:`run_analysis`'s. :func:`applies` says when it runs."""

    def __init__(self, bearing: Any, weight: float | None, *, dt: float, n: int,
                 t0: float = 0.0, name: str = "", bidirectional: bool = False,
                 has_z: bool = False, structure: Structure | None = None, n_bearings: int = 1,
                 vertical: bool = True, tol: float = 1e-8, max_iter: int = 25,
                 max_subdivisions: int = 6, on_failure: str = "raise",
                 progress: bool | Callable[[int, int], None] = False) -> None:
        from ..validate import number
        from . import compiled as cdrv

        self.dt = number(dt, "dt", gt=0)
        _check_options(None, weight, tol, max_iter, max_subdivisions)
        self.W_total, self.nb = _layer(weight, structure, n_bearings, on_failure)
        self.W_b = self.W_total / self.nb
        self.bearing, self.structure = bearing, structure
        self.el = make_element(bearing, self.W_b)
        if not _use_compiled(None, True, self.el, False, max_iter, max_subdivisions):
            raise InputError("a record analysed in chunks runs on the compiled driver (a "
                             "VFSBearing whose friction laws have a kernel form)",
                             field="bearing")
        self._cdrv = cdrv
        self.n, self.t0, self.name, self.bi = n, float(t0), name, bool(bidirectional)
        self.use_w = bool(vertical) and has_z
        self.options = (tol * self.W_total, max_iter, max_subdivisions, on_failure)
        self.carry = cdrv.Carry()
        self.rows = 0
        self._last: tuple[np.ndarray, ...] | None = None  # agx, agy, Wh of the last sample
        self.peaks = _Peaks(0 if structure is None else structure.n_floors)
        self.energy = _Energy()
        self.temp = _temperature(self.el)
        self.stats: dict[str, Any] = {}
        self.wall = self.cpu = 0.0
        self._progress, self.close = _progress(progress, n)

    @staticmethod
    def applies(bearing: Any, weight: float | None, structure: Structure | None = None,
                vertical: Any = True, max_iter: int = 25, max_subdivisions: int = 6) -> bool:
        """Whether a record can be analysed in chunks: a rigid mass or a stick model (the
        vertical not dynamic) on a bearing the compiled driver runs; ``weight`` [N]: the load
        of one bearing."""
        if vertical == "dynamic" or weight is None:
            return False
        try:
            el = make_element(bearing, weight)
        except Exception:  # noqa: BLE001 - run_analysis names the problem
            return False
        return _use_compiled(None, True, el, False, max_iter, max_subdivisions)

    def _run(self, agx: np.ndarray, agy: np.ndarray, Wh: np.ndarray
             ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The driver over ``agx``, ``agy``, ``Wh`` (the first sample: the last one run)."""
        tolF, max_iter, max_sub, on_failure = self.options
        if self.structure is None:
            return self._cdrv.rigid(self.el, self.W_total / G, self.nb, agx,
                                    agy if self.bi else None, self.dt, tolF, max_iter, max_sub,
                                    on_failure, Wh, self.use_w, carry=self.carry)
        return self._cdrv.stick(self.el, self.bearing, self.W_total, self.W_b, self.nb,
                                self.structure, self.bi, agx, agy, Wh, self.use_w, self.dt,
                                tolF, max_iter, max_sub, on_failure, carry=self.carry)

    def advance(self, agx: np.ndarray, agy: np.ndarray | None = None,
                agz: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The histories of the next samples of the record (ag_x, ag_y, ag_z [m/s^2])."""
        t0, c0 = time.perf_counter(), time.process_time()
        agx = np.asarray(agx, dtype=float)
        m = len(agx)
        agy = np.asarray(agy, dtype=float) if (self.bi and agy is not None) else np.zeros(m)
        Wh = (self.W_b * (1.0 + np.asarray(agz, dtype=float) / G) if self.use_w else
              np.full(m, self.W_b))
        ax_, ay_, W_ = agx, agy, Wh
        if self._last is not None:  # the chunk starts at the last sample of the one before
            ax_, ay_, W_ = (np.concatenate((a[-1:], b)) for a, b in zip(self._last,
                                                                         (agx, agy, Wh),
                                                                         strict=True))
        h, st = self._run(ax_, ay_, W_)
        if self._last is not None:
            h = {k: v[1:] for k, v in h.items()}
        self._last = (agx, agy, Wh)
        for k, v in st.items():
            self.stats[k] = (max(self.stats.get(k, v), v) if k == "max_subdivision_level" else
                             self.stats.get(k, 0) + v)
        t = (np.arange(self.rows, self.rows + m) * self.dt) + self.t0
        hist = _histories(h, t, agx, agy)
        if self.temp is not None:
            hist["temperature"] = self.temp.rows(self.dt, hist)
        self.peaks.update(hist)
        self.energy.update(hist)
        self.rows += m
        self.wall += time.perf_counter() - t0
        self.cpu += time.process_time() - c0
        if self._progress is not None:
            self._progress(max(self.rows - 1, 0), self.n - 1)
        return hist

    def result(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], dict[str, Any]]:
        """``(edp, energy, stats, meta)`` of the samples given, as :class:`AnalysisResult`."""
        self.close()
        stats = dict(self.stats)
        stats["mean_iterations_per_step"] = stats.get("newton_iterations", 0) / max(
            self.rows - 1, 1)
        stats["driver"] = "compiled"
        stats["wall_time_s"] = self.wall
        stats["cpu_time_s"] = self.cpu
        st = self.structure
        meta = _meta(self.name, self.dt, self.rows, self.W_total, self.W_b, self.nb, self.bi,
                     self.use_w, st)
        edp = self.peaks.edps(self.W_total, None if st is None else st.story_heights)
        return edp, self.energy.summary(), stats, meta


def _progress(progress: bool | Callable[[int, int], None], n: int
              ) -> tuple[Callable[[int, int], None] | None, Callable[[], None]]:
    """The progress callback ``(done, total)`` (a tqdm bar on stderr for True) or None, and
    what closes it."""
    if callable(progress):
        return progress, lambda: None
    if progress is not True:
        return None, lambda: None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None, lambda: None
    bar = tqdm(total=n - 1, unit="step", mininterval=0.5, leave=False)
    return (lambda i, tot: bar.update(i - bar.n)), bar.close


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
