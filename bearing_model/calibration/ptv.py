"""Calibration of friction that depends on pressure, temperature and velocity (``vfs calibrate
--law ptv``, issue 17): ``mu_ref`` per ring and the shared ``rate`` of the ``ptv`` law, the
surface's heat ``conductivity`` (with the sensor's lag) when the log's temperature channel makes
it identifiable, else kept from the bearing file and flagged.

The forward model is the element itself along the record (the compiled kernel's history loop
when built, else the reference ``trial``), so the heating follows the record's own time steps:
friction falls cycle after cycle as the surface heats, which a Mokha fit can only absorb as a
biased ``mu_max``. The per-cycle friction of the record is split into the change the fitted law
explains (heating: the temperature factor) and the rest (transfer film, wear, drift).

Only the combination ``sqrt(diffusivity)/conductivity`` of the thermal properties reaches the
surface temperature (Kumar's semi-infinite solid): the fit varies the conductivity and keeps the
diffusivity. The measured temperature is compared through a first-order sensor lag ``tau``
(fitted with it): the rig's thermocouple sits below the surface (docs/rig.md).

Units: SI (m, m/s, N, s, Pa, degC); ``rate`` in s/m.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..element import Params, State, trial
from ..errors import InputError
from ..friction import KERNEL_EXP, PTV
from ..spec import BearingSpec
from .record import Record

#: thermal properties of a start bearing without a ptv law: stainless steel (Kumar et al.)
DEFAULT_DIFFUSIVITY, DEFAULT_CONDUCTIVITY = 1.444e-5, 18.0
#: bounds of the fitted parameters: mu_ref, rate [s/m], conductivity [W/(m K)], tau [s]
#: (the law's own from friction.PTV.parameters; tau, the sensor's, here)
BOUNDS: dict[str, tuple[float, float]] = {
    **{p.name: p.bounds for p in PTV.parameters if p.bounds is not None}, "tau": (1e-3, 60.0)}
TYPICAL: dict[str, float] = {
    **{p.name: p.typical for p in PTV.parameters if p.typical is not None}, "tau": 1.0}
#: the measured temperature identifies the heating when it rises by more than this [K]
MIN_RISE_K = 3.0


def sensor_view(T: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """``T`` [degC] behind a first-order lag ``tau`` [s] (exact for a piecewise-linear input
    sampled at ``t``), from ``T[0]``."""
    out = np.empty_like(T)
    acc = float(T[0])
    out[0] = acc
    dt = np.diff(t)
    a = 1.0 - np.exp(-dt / tau)
    for i in range(1, T.size):  # a plain recursion: one pass per residual evaluation
        acc += (float(T[i]) - acc) * float(a[i - 1])
        out[i] = acc
    return out


def ptv_start(spec: BearingSpec, record: Record) -> BearingSpec:
    """The start bearing of a ptv fit: ``spec``'s geometry with a ``ptv`` law on every ring,
    taken from ``spec`` where it has one, else built from the ring's law: ``mu_ref`` its
    high-speed friction, ``rate`` the rate of its exponential kernel form (Mokha's ``alpha``;
    20 s/m else), ``p_ref`` the record's
    nominal pressure (so that ``mu_ref`` is the friction at the test's pressure), stainless
    steel's thermal properties."""
    from ..fast import kernel_form

    pressure = record.nominal_weight / (math.pi * spec.pad_radius**2)
    thermal = next((r.friction for r in spec.rings if isinstance(r.friction, PTV)), None)
    d = spec.to_dict()
    for ring, r in zip(d["rings"], spec.rings, strict=True):
        f = r.friction
        if isinstance(f, PTV):
            continue
        # the rate of an exponential law's kernel form (Mokha's alpha, VelDependent's
        # trans_rate, any registered law of that kind), 20 s/m else
        form = kernel_form(f)
        rate = form[1][2] if form is not None and form[0] == KERNEL_EXP else 0.0
        ring["friction"] = {
            "law": "ptv", "mu_ref": float(f.mu_high),
            "p_ref": thermal.p_ref if thermal is not None else pressure,
            "rate": float(rate or 20.0),
            "diffusivity": thermal.diffusivity if thermal is not None else DEFAULT_DIFFUSIVITY,
            "conductivity": thermal.conductivity if thermal is not None else DEFAULT_CONDUCTIVITY,
            "temperature0": thermal.temperature0 if thermal is not None else 20.0,
        }
    return BearingSpec.from_dict(d)


def _with(spec: BearingSpec, mu_ref: np.ndarray, rate: float, conductivity: float,
          temperature0: float) -> BearingSpec:
    d = spec.to_dict()
    for ring, mu in zip(d["rings"], mu_ref, strict=True):
        ring["friction"].update(mu_ref=float(mu), rate=float(rate),
                                conductivity=float(conductivity),
                                temperature0=float(temperature0))
    return BearingSpec.from_dict(d)


def run_element(spec: BearingSpec, rec: Record, k_init: float) -> tuple[np.ndarray, np.ndarray]:
    """The force ``Fx`` [N] and the surface temperature [degC] of ``spec`` along ``rec`` (its
    own time steps), on the compiled kernel when built."""
    from .. import fast

    p = Params(spec, k_init)
    dt = np.diff(rec.t, prepend=rec.t[0])
    if fast.applicable(p):
        out, _, (code, row, _v) = fast.run_history(p, rec.ux, rec.uy, rec.vx, rec.vy, rec.W,
                                                   None, dt)
        if code == fast.OK:
            return out[:, 0].copy(), out[:, fast.FAST_COLUMNS.index("temperature")].copy()
    st = State()
    F = np.empty(rec.n)
    T = np.empty(rec.n)
    for i in range(rec.n):
        res, st = trial(p, st, float(rec.ux[i]), float(rec.uy[i]), float(rec.vx[i]),
                        float(rec.vy[i]), float(rec.W[i]), None, float(dt[i]))
        F[i] = res.Fx
        T[i] = st.temperature(p)
    return F, T


@dataclass
class PTVFit:
    """The result of :func:`fit_ptv`: the calibrated bearing ``spec`` and what was fitted."""

    spec: BearingSpec
    params: dict[str, float]
    fixed: dict[str, float]
    flags: list[str]
    rmse_N: float
    temperature_rmse_K: float | None
    success: bool
    nfev: int
    seconds: float
    cycles: list[dict[str, float]] = field(default_factory=list)
    prediction: dict[str, np.ndarray] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"law": "ptv", "params": self.params, "fixed": self.fixed, "flags": self.flags,
                "rmse_N": self.rmse_N, "temperature_rmse_K": self.temperature_rmse_K,
                "success": self.success, "nfev": self.nfev, "seconds": self.seconds,
                "cycles": self.cycles}

    def summary(self) -> str:
        lines = ["ptv fit: " + ", ".join(f"{k} = {v:.5g}" for k, v in self.params.items()),
                 f"  force RMSE {self.rmse_N:.4g} N"
                 + (f", temperature RMSE {self.temperature_rmse_K:.3g} K"
                    if self.temperature_rmse_K is not None else "")]
        lines += [f"  flag: {f}" for f in self.flags]
        if self.cycles:
            c1 = self.cycles[0]
            for c in self.cycles[1:]:
                lines.append(
                    f"  cycle {int(c1['cycle'])} -> {int(c['cycle'])}: friction "
                    f"{100 * c['change']:+.2f} % measured = {100 * c['heating']:+.2f} % heating "
                    f"(the fitted law) {100 * c['rest']:+.2f} % rest (film, wear, drift)")
        return "\n".join(lines)


def cycle_friction(rec: Record, F: np.ndarray, R: float, v_min: float) -> dict[int, float]:
    """Mean friction coefficient |F - W u/R| / W of each protocol cycle's sliding samples
    (``cycle`` > 0, speed > ``v_min``) for the force ``F`` [N] along ``rec``."""
    if rec.cycle is None:
        return {}
    cyc = np.asarray(rec.cycle)
    slide = rec.speed() > v_min
    pend = rec.W * rec.ux / R if math.isfinite(R) else 0.0
    mu = np.abs(F - pend) / rec.W
    out = {}
    for c in sorted(set(int(k) for k in cyc[cyc > 0])):
        m = (cyc == c) & slide
        if m.any():
            out[c] = float(np.mean(mu[m]))
    return out


def fit_ptv(record: Record, spec: BearingSpec, *, temperature: np.ndarray | None = None,
            v_min: float = 2e-3, smooth_s: float = 0.01, fuse: bool | None = None,
            fit_thermal: bool | None = None, max_nfev: int = 40) -> PTVFit:
    """Fit ``mu_ref`` per ring and the shared ``rate`` of a ``ptv`` law on ``spec``'s geometry
    (start: :func:`ptv_start`) to ``record`` (bearing force, rig effects removed).
    ``temperature`` [degC]: the log's measured temperature channel, per sample; with
    ``fit_thermal`` None the conductivity and the sensor lag are fitted when it rises by more
    than :data:`MIN_RISE_K`, else the thermal properties stay the file's (flagged)."""
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    rec = record.prepared(smooth_s, True, fuse)
    start = ptv_start(spec, rec)
    laws = [r.friction for r in start.rings if isinstance(r.friction, PTV)]
    assert len(laws) == start.n_rings
    first = laws[0]
    k_init = start.k_initial(rec.nominal_weight)
    flags: list[str] = []
    Tm = None
    if temperature is not None:
        Tm = np.asarray(temperature, dtype=float)
        if Tm.shape != (rec.n,) or not np.all(np.isfinite(Tm)):
            raise InputError("the temperature channel must be finite, one value per sample",
                             field="temperature")
    rise = float(np.ptp(Tm)) if Tm is not None else 0.0
    thermal = (Tm is not None and rise > MIN_RISE_K) if fit_thermal is None else fit_thermal
    if thermal and Tm is None:
        raise InputError("fitting the thermal properties needs a measured temperature",
                         field="temperature")
    if not thermal:
        why = "no temperature channel" if Tm is None else f"it rises only {rise:.3g} K"
        flags.append(f"thermal properties fixed from the bearing file (diffusivity "
                     f"{first.diffusivity:g} m^2/s, conductivity {first.conductivity:g} "
                     f"W/(m K)): not identifiable ({why})")
    T0 = float(np.median(Tm[: max(1, min(rec.n, 50))])) if Tm is not None else first.temperature0
    names = [f"mu_ref[{i}]" for i in range(len(laws))] + ["rate"]
    x0 = [f.mu_ref for f in laws] + [first.rate]
    if thermal:
        names += ["conductivity", "tau"]
        x0 += [first.conductivity, 1.0]
    base = [n.split("[")[0] for n in names]
    lo = np.array([BOUNDS[b][0] for b in base])
    hi = np.array([BOUNDS[b][1] for b in base])
    x0a = np.clip(np.array(x0, dtype=float), lo * (1 + 1e-9), hi * (1 - 1e-9))
    typ = np.array([TYPICAL[b] for b in base])
    nr = len(laws)
    slide = rec.speed() > v_min
    Fm = rec.Fx
    scale_F = max(float(np.max(np.abs(Fm))), 1e-9)
    # the temperature residual weighs as much as the force residual over a rise of 10 %
    scale_T = max(0.1 * rise, 0.5)
    w_T = math.sqrt(slide.sum() / max(rec.n, 1))

    def model(x: np.ndarray) -> tuple[BearingSpec, np.ndarray, np.ndarray]:
        cond = x[nr + 1] if thermal else first.conductivity
        s = _with(start, x[:nr], x[nr], cond, T0)
        F, T = run_element(s, rec, k_init)
        return s, F, T

    def fun(x: np.ndarray) -> np.ndarray:
        _, F, T = model(x)
        r = (F - Fm)[slide] / scale_F
        if thermal:
            assert Tm is not None
            r = np.concatenate([r, w_T * (sensor_view(T, rec.t, x[nr + 2]) - Tm) / scale_T])
        return r

    sol = least_squares(fun, x0a, bounds=(lo, hi), x_scale=typ, method="trf", diff_step=1e-5,
                        ftol=1e-10, xtol=1e-8, max_nfev=max_nfev)
    x = sol.x
    s_fit, F, T = model(x)
    params = {n: float(v) for n, v in zip(names, x, strict=True)}
    fixed = {"p_ref": first.p_ref, "diffusivity": first.diffusivity, "temperature0": T0}
    if not thermal:
        fixed["conductivity"] = first.conductivity
    for n, v, a, b in zip(names, x, lo, hi, strict=True):
        if min(abs(v - a), abs(b - v)) <= 1e-6 * max(abs(v), 1e-6):
            flags.append(f"{n} at its bound {a if abs(v - a) < abs(b - v) else b:g}")
    rmse = float(np.sqrt(np.mean((F - Fm)[slide] ** 2)))
    t_rmse = None
    if thermal and Tm is not None:
        t_rmse = float(np.sqrt(np.mean((sensor_view(T, rec.t, x[nr + 2]) - Tm) ** 2)))
    # per cycle: the measured friction, and what the fitted law explains (heating)
    cycles = []
    meas = cycle_friction(rec, Fm, start.radius_of_curvature, v_min)
    pred = cycle_friction(rec, F, start.radius_of_curvature, v_min)
    ks = [k for k in meas if k in pred]
    if ks:
        c1 = ks[0]
        for c in ks:
            change = meas[c] / meas[c1] - 1.0
            heating = pred[c] / pred[c1] - 1.0
            cycles.append({"cycle": float(c), "mu_measured": meas[c], "mu_model": pred[c],
                           "change": change, "heating": heating, "rest": change - heating})
    return PTVFit(s_fit, params, fixed, flags, rmse, t_rmse, bool(sol.success), int(sol.nfev),
                  time.perf_counter() - t0, cycles, {"Fx": F, "temperature": T})


__all__ = ["PTVFit", "cycle_friction", "fit_ptv", "ptv_start", "run_element", "sensor_view"]
