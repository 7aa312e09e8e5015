"""The calibration's fitter and its statistics: :func:`fit` (bounded least squares on the
residual of :mod:`.model`, returning a :class:`FitResult` in the style of lmfit's
``MinimizerResult``), the parametric bootstrap, the identifiability verdicts and the per-cycle
friction (:func:`per_cycle_friction`, :func:`cycle_index`).

Parameters (``mokha`` law, seed Eq. 2.37 ``mu(v) = mu_max [1 - (1 - mu_ratio) exp(-alpha v)]``):
``mu_max[i]`` per ring; ``mu_ratio`` and ``alpha`` [s/m] shared by all rings (``shared=True``) or
per ring (``mu_ratio[i]``, ``alpha[i]``). ``coulomb`` law: ``mu[i]`` per ring. Rings the pad never
reaches are held at their starting values.

Units: SI (m, m/s, N, s); ``alpha`` in s/m.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import about
from ..errors import InputError
from ..friction import Mokha
from ..io.rig_log import RigEffects
from ..spec import BearingSpec
from .cycles import (
    MAX_FIT_SAMPLES,
    cycle_index,
    fit_selection,
    per_cycle_friction,
)
from .model import (
    Layout,
    Model,
    apparent_friction,
    fittable_laws,
    param_base,
    param_label,
    param_ring,
    ring_fractions,
    sliding_normal_force,
    spec_with,
    start_values,
)
from .record import Record
from .rig_effects import effects_from_compensation, rig_force
from .smoothing import white_noise_level


# --------------------------------------------------------------------------------------------
@dataclass
class FitResult:
    """Outcome of :func:`fit` (after lmfit's ``MinimizerResult``).

    ``params``/``stderr``/``ci95`` map parameter names to value, standard error (from the
    Jacobian, ``s^2 (J^T J)^-1``) and 95 % confidence interval; ``correlation`` and
    ``covariance`` are matrices in the order of ``names``. ``cost`` = 0.5 sum r^2 [N^2], ``rmse``
    [N], ``error_over_peak`` = rmse / max|F_measured|. ``identifiability`` maps each parameter to
    a verdict dict (``verdict`` one of "identified", "weak", "not identified", and ``reason``);
    ``verdict`` is the plain overall sentence. ``per_cycle`` lists per-cycle friction estimates.
    ``spec`` is the calibrated :class:`BearingSpec`.
    """

    law: str
    shared: bool
    names: list[str]
    params: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    covariance: np.ndarray
    cost: float
    rmse: float
    error_over_peak: float
    nfev: int
    njev: int
    success: bool
    message: str
    identifiability: dict[str, dict[str, Any]]
    verdict: str
    per_cycle: list[dict[str, Any]]
    drift: dict[str, Any]
    spec: BearingSpec
    ring_params: dict[str, list[float]]
    n_samples: int
    dof: int
    elapsed_s: float
    velocity_stats: dict[str, float]
    start: dict[str, float]
    fixed: dict[str, float]
    residual_autocorr: float
    at_bound: list[str]
    prediction: dict[str, np.ndarray] = field(repr=False, default_factory=dict)
    bootstrap: dict[str, Any] | None = None
    #: the samples fitted (:func:`.cycles.fit_selection`: ``info`` and ``text``)
    selection: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON ``calibration`` block of the calibrated bearing file."""

        def f(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return _finite({
            "written_by": about.generator(),
            "law": self.law,
            "mode": "shared" if self.shared else "per-ring",
            "params": {k: f(v) for k, v in self.params.items()},
            "stderr": {k: f(v) for k, v in self.stderr.items()},
            "ci95": {k: [f(a), f(b)] for k, (a, b) in self.ci95.items()},
            "correlation": {"names": self.names,
                            "matrix": [[f(v) for v in row] for row in self.correlation]},
            "fixed": self.fixed,
            "start": self.start,
            "at_bound": self.at_bound,
            "cost_N2": f(self.cost),
            "rmse_N": f(self.rmse),
            "error_over_peak": f(self.error_over_peak),
            "residual_autocorr_lag1": f(self.residual_autocorr),
            "n_samples": self.n_samples,
            "dof": self.dof,
            "nfev": self.nfev,
            "njev": self.njev,
            "success": self.success,
            "message": self.message,
            "identifiability": self.identifiability,
            "verdict": self.verdict,
            "velocity": self.velocity_stats,
            "per_cycle": self.per_cycle,
            "drift": self.drift,
            "bootstrap": self.bootstrap,
            "selection": self.selection,
            "elapsed_s": round(self.elapsed_s, 3),
        })

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"law {self.law} ({'shared' if self.shared else 'per-ring'}), "
                 f"{'converged' if self.success else 'NOT converged'}: {self.message}"]
        for n in self.names:
            lo, hi = self.ci95[n]
            idv = self.identifiability.get(n, {}).get("verdict", "")
            lines.append(f"  {param_label(n):<21s} = {self.params[n]:.6g} +- {self.stderr[n]:.3g} "
                         f"(95% CI {lo:.5g} .. {hi:.5g}) [{idv}]")
            if self.bootstrap and n in self.bootstrap["ci95"]:
                b = self.bootstrap
                blo, bhi = b["ci95"][n]
                est = b.get("estimate", {}).get(n, self.params[n] - b["bias"][n])
                lines.append(f"  {'bias-corrected':<21s} = {est:.6g} +- {b['se'][n]:.3g} "
                             f"(95% CI {blo:.5g} .. {bhi:.5g}, bootstrap)")
        lines.append(f"  RMSE {self.rmse:.4g} N, error over peak {self.error_over_peak:.3%}, "
                     f"nfev {self.nfev}, {self.elapsed_s:.2f} s")
        if self.selection.get("text"):
            lines.append(f"  samples fitted: {self.selection['text']}")
        if self.bootstrap:
            b = self.bootstrap
            lines.append(f"  bootstrap: {b['n']} parametric replicates ({b['failed']} failed), "
                         f"{b['elapsed_s']:.2f} s: the bias-corrected estimate (raw fit minus "
                         "the refits' mean bias) and its 95% interval; the raw fit is the one "
                         "above it")
        lines.append(f"  verdict: {self.verdict}")
        if self.drift.get("text"):
            lines.append(f"  per-cycle: {self.drift['text']}")
        return "\n".join(lines)


def _finite(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats become None, numpy scalars plain Python numbers."""
    if isinstance(obj, Mapping):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


# --------------------------------------------------------------------------------------------
def _sliding_mask(record: Record, v_min: float) -> np.ndarray:
    return record.speed() > v_min


def _initial_guess(spec: BearingSpec, record: Record, layout: Layout, v_min: float
                   ) -> dict[str, float]:
    """Variable-projection start: in steady sliding F - N u/R = sign(v) N sum_i a_i mu_i(v), linear
    in (mu_max_i, mu_max_i (1 - mu_ratio_i)) for given alpha; scan alpha on a log grid."""
    start = start_values(spec, layout.law)
    m = _sliding_mask(record, v_min)
    if m.sum() < 20:
        return start
    r = np.hypot(record.ux, record.uy)
    # friction force along the sliding direction over N
    y = apparent_friction(record, spec, sliding_normal_force(spec, record.W, r))[m]
    v = record.speed()[m]
    a = ring_fractions(spec, r[m])
    rings = [i for i in range(spec.n_rings) if np.max(a[i]) > 1e-3]
    out = dict(start)
    lc = layout.law_class
    fitted = [p for p in lc.parameters if p.fit]
    if len(fitted) == 1 and fitted[0].fit == "ring":  # a friction level only (coulomb)
        X = a[rings].T
        sol, *_ = np.linalg.lstsq(X, y, rcond=None)
        for i, s in zip(rings, sol, strict=True):
            out[f"{fitted[0].name}[{i}]"] = float(np.clip(s, 1e-4, 0.5))
        return out
    if lc.from_exp((1.0, 0.5, 1.0)) is None:  # no exponential form: the spec's values
        return out
    best = None
    for alpha in np.geomspace(2.0, 500.0, 30):
        E = np.exp(-alpha * v)
        X = np.concatenate([a[rings].T, -(a[rings] * E).T], axis=1)
        sol, *_ = np.linalg.lstsq(X, y, rcond=None)
        err = float(np.sum((X @ sol - y) ** 2))
        if best is None or err < best[0]:
            best = (err, alpha, sol)
    assert best is not None
    _, alpha, sol = best
    k = len(rings)
    per: dict[str, list[float]] = {}
    for j, i in enumerate(rings):
        mm = float(np.clip(sol[j], 1e-3, 0.5))
        ra = float(np.clip(1.0 - sol[k + j] / mm, 0.05, 1.0))
        # the Mokha start as the fitted law (the same numbers for a Mokha fit)
        vals = lc.start_from(Mokha(mm, ra, float(alpha)))
        for name, v in vals.items():
            out[f"{name}[{i}]"] = v
            per.setdefault(name, []).append(v)
    for p in lc.parameters:
        if p.fit == "shared":
            out[p.name] = float(np.median(per[p.name]))
    return out


def _active_rings(spec: BearingSpec, record: Record, min_fraction: float = 0.02) -> list[int]:
    """Rings whose overlap with the pad is at least 5 % of the pad area in at least
    ``min_fraction`` of the samples."""
    a = ring_fractions(spec, np.hypot(record.ux, record.uy))
    return [i for i in range(spec.n_rings) if np.mean(a[i] > 0.05) >= min_fraction]


def _check_fit_options(law: Any, v_min: Any, smooth_s: Any, max_nfev: Any, ftol: Any,
                       xtol: Any, bootstrap: Any, bootstrap_seed: Any) -> None:
    """The options of :func:`fit` (bearing_model.validate), before anything is computed."""
    from ..validate import closest, count, number

    known = fittable_laws()
    if law not in known:
        raise InputError(f"must be one of {', '.join(repr(k) for k in known)}, got {law!r}"
                         f"{closest(str(law), known)}", field="law")
    number(v_min, "v_min", gt=0, le=10)
    number(smooth_s, "smooth_s", ge=0, le=10)
    count(max_nfev, "max_nfev", ge=1, le=100_000)
    number(ftol, "ftol", gt=0, lt=1)
    number(xtol, "xtol", gt=0, lt=1)
    count(bootstrap, "bootstrap", ge=0, le=10_000)
    count(bootstrap_seed, "bootstrap_seed", ge=0, le=2**63 - 1)


def fit(
    record: Record,
    spec: BearingSpec,
    *,
    law: str = "mokha",
    shared: bool = True,
    v_min: float = 2e-3,
    smooth_s: float = 0.01,
    project: bool = True,
    fuse: bool | None = None,
    max_nfev: int = 60,
    per_cycle: bool = True,
    ftol: float = 1e-10,
    xtol: float = 1e-8,
    bootstrap: int = 0,
    bootstrap_seed: int = 0,
    progress: bool = False,
    max_samples: int = MAX_FIT_SAMPLES,
) -> FitResult:
    """Fit the ring friction laws of ``spec`` (geometry kept) to ``record``.

    ``law`` "mokha" or "coulomb"; ``shared`` (Mokha) shares mu_ratio and alpha between rings;
    ``v_min`` [m/s] separates sliding from near-rest samples for the start values and the
    identifiability statistics; ``smooth_s`` [s] smooths the kinematics first
    (:meth:`Record.smoothed`); ``fuse`` (None: when the measured velocity is the derivative of
    the displacement) builds the displacement from both sensors (:meth:`Record.fused`), which
    removes the bias that displacement noise causes near reversals; ``project`` reduces a
    straight-line test with transverse noise to one dimension (:meth:`Record.projected`);
    ``max_nfev`` bounds the optimiser's iterations. ``bootstrap`` > 0 adds that many parametric
    bootstrap refits (:func:`parametric_bootstrap`, seeded by ``bootstrap_seed``; ``progress``:
    a tqdm bar of them on stderr, where stderr is a terminal) as
    ``FitResult.bootstrap``: intervals that include the effect of the kinematic sensors' noise,
    which the Jacobian's ``stderr`` does not see. ``max_samples``: a prepared record longer than
    that is fitted on whole cycles (:func:`.cycles.fit_selection`; 0: every sample); the
    per-cycle friction uses every cycle; ``FitResult.selection`` says what was kept.
    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    _check_fit_options(law, v_min, smooth_s, max_nfev, ftol, xtol, bootstrap, bootstrap_seed)
    t0 = time.perf_counter()
    selection = fit_selection(record, max_samples)
    if fuse is None:  # resolved here, so that the bootstrap prepares its noise the same way
        kept = selection.take(record)  # what the bootstrap sees too
        fuse = (kept.projected() if project else kept).velocity_consistent()
        del kept
    rec = selection.prepared(record, smooth_s, project, fuse)
    active = _active_rings(spec, rec)
    if not active:
        raise InputError("the pad never covers any ring by 5 % of its area: nothing to fit")
    layout = Layout.build(spec, law, shared, active)
    model = Model(spec, rec, layout)
    guess = _initial_guess(spec, rec, layout, v_min)
    lo, hi = layout.bounds()
    x0 = np.clip(np.array([guess[n] for n in layout.names]), lo + 1e-9, hi - 1e-9)
    typ = layout.typical()
    Fm = np.concatenate([rec.Fx, rec.Fy]) if rec.bidirectional else rec.Fx
    scale = max(float(np.max(np.abs(Fm))), 1e-9)
    cache: dict[bytes, np.ndarray] = {}

    def fun(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = model.residual_batch(x[None, :])[0] / scale
        return cache[key]

    def jac(x: np.ndarray) -> np.ndarray:
        f0 = fun(x)
        h = 1e-6 * np.maximum(np.abs(x), typ)
        # step inwards at an upper bound
        sgn = np.where(x + h > hi, -1.0, 1.0)
        X = x[None, :] + np.diag(sgn * h)
        F = model.residual_batch(X) / scale
        return ((F - f0[None, :]) / (sgn * h)[:, None]).T

    sol = least_squares(fun, x0, jac=jac, bounds=(lo, hi), x_scale=typ, method="trf",
                        ftol=ftol, xtol=xtol, gtol=1e-10, max_nfev=max_nfev)
    x = sol.x
    r_N = fun(x) * scale
    J = jac(x) * scale  # N per parameter unit
    m, k = J.shape
    dof = max(m - k, 1)
    s2 = float(r_N @ r_N) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.nan)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    tq = float(student_t.ppf(0.975, dof))
    names = list(layout.names)
    params = {n: float(v) for n, v in zip(names, x, strict=True)}
    stderr = {n: float(v) for n, v in zip(names, se, strict=True)}
    ci = {n: (float(v - tq * s), float(v + tq * s)) for n, v, s in zip(names, x, se, strict=True)}
    at_bound = [n for n, v, a, b in zip(names, x, lo, hi, strict=True)
                if abs(v - a) <= 1e-6 * max(abs(a), 1e-6) or abs(v - b) <= 1e-6 * max(abs(b), 1e-6)]
    rmse = float(np.sqrt(np.mean(r_N**2)))
    full = layout.full(x[None, :])
    ring_params = {k2: [float(v) for v in full[k2][0]] for k2 in full}
    pred = model.predict(x[None, :])
    prediction = {k2: v[0] for k2, v in pred.items()}
    ac = float(np.corrcoef(r_N[:-1], r_N[1:])[0, 1]) if r_N.size > 3 and np.std(r_N) > 0 else 0.0
    speed = rec.speed()
    slide = speed > v_min
    vstats = {
        "kinematics": rec.meta.get("kinematics", "as measured"),
        "v_min_m_s": v_min,
        "sliding_fraction": float(np.mean(slide)),
        "v_peak_m_s": float(np.max(speed)),
        "v_median_sliding_m_s": float(np.median(speed[slide])) if slide.any() else 0.0,
        "v_p05_sliding_m_s": float(np.percentile(speed[slide], 5)) if slide.any() else 0.0,
    }
    ident = _identifiability(names, params, stderr, corr, rec, spec, layout, v_min)
    verdict = _overall_verdict(ident)
    calibrated = spec_with(spec, ring_params, law)
    cycles: list[dict[str, Any]] = []
    drift: dict[str, Any] = {}
    if per_cycle:  # every cycle, also those of a long test the fit left out
        cycles, drift = selection.every_cycle_friction(
            record, rec, calibrated, law=law, v_min=v_min, smooth_s=smooth_s, project=project,
            fuse=fuse)
    res = FitResult(
        law=law, shared=shared, names=names, params=params, stderr=stderr, ci95=ci,
        correlation=corr, covariance=cov, cost=0.5 * float(r_N @ r_N), rmse=rmse,
        error_over_peak=rmse / scale, nfev=int(sol.nfev), njev=int(sol.njev or 0),
        success=bool(sol.success), message=str(sol.message), identifiability=ident,
        verdict=verdict, per_cycle=cycles, drift=drift, spec=calibrated, ring_params=ring_params,
        n_samples=m, dof=dof, elapsed_s=0.0, velocity_stats=vstats,
        start={n: float(v) for n, v in zip(names, x0, strict=True)},
        fixed={k2: float(v) for k2, v in layout.fixed.items()}, residual_autocorr=ac,
        at_bound=at_bound, prediction=prediction,
        selection={**selection.info, "text": selection.text()},
    )
    res.elapsed_s = time.perf_counter() - t0
    if bootstrap > 0:
        opts = {"law": law, "shared": shared, "v_min": v_min, "smooth_s": smooth_s,
                "project": project, "fuse": fuse, "max_nfev": max_nfev, "ftol": ftol,
                "xtol": xtol}
        res.bootstrap = parametric_bootstrap(selection.take(record), res, rec, bootstrap,
                                             bootstrap_seed, opts, progress=progress)
    res.spec = spec_with(spec, ring_params, law, meta={"calibration": res.to_dict()})
    return res


def _noise_levels(record: Record, prepared: Record, fused: bool, project: bool
                  ) -> dict[str, float]:
    """White-noise levels of the displacement, velocity and W sensors in ``record``
    (:func:`~.smoothing.white_noise_level` over 20 ms and at least 11 samples, of
    ``u - integral(v)`` for fused kinematics, which removes the motion, else of ``u``), RMS over
    the axes the fit sees. (Over fewer samples the smoother's share, 1 / sqrt(1 - h), grows to
    1.39 at 5 and magnifies whatever in the residual is not white.)"""
    base = record.projected() if project else record
    axes = ("x", "y") if prepared.bidirectional else ("x",)  # a projected test has only x
    t = base.t
    w = max(0.02, 11 * float(np.median(np.diff(t)))) if t.size > 1 else 0.02
    lu, lv = [], []
    for a in axes:
        u, v = getattr(base, f"u{a}"), getattr(base, f"v{a}")
        if fused:
            u = u - np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
        lu.append(white_noise_level(t, u, w))
        lv.append(white_noise_level(t, v, w))
    return {"u_m": float(np.sqrt(np.mean(np.square(lu)))),
            "v_m_s": float(np.sqrt(np.mean(np.square(lv)))),
            "W_N": white_noise_level(t, base.W, w)}


def bootstrap_replicate(prepared: Record, force: tuple[np.ndarray, np.ndarray],
                        sig: Mapping[str, float], rng: np.random.Generator, *, smooth_s: float,
                        fused: bool, effects: RigEffects | None = None) -> Record:
    """One replicate of :func:`parametric_bootstrap`, as the fit sees it: kinematics
    ``P + prep(e)`` (``P`` = ``prepared``, ``e`` white noise of ``sig["u_m"]``, ``sig["v_m_s"]``,
    ``sig["W_N"]`` drawn from ``rng``, ``prep`` the record's preparation with ``smooth_s`` and
    ``fused``, applied to ``e`` alone) and force ``force`` + white noise of ``sig["F_N"]``,
    with, for ``effects``, the error of redoing the rig compensation on the raw readings
    ``P + e``. Noise-free (``sig`` all 0), it is ``prepared`` with the force ``force``."""
    m, t = prepared.n, prepared.t
    bi = prepared.bidirectional
    zero = np.zeros(m)

    def noise(s: float, on: bool = True) -> np.ndarray:
        return s * rng.standard_normal(m) if on and s > 0 else zero

    e = Record(t=t, ux=noise(sig["u_m"]), uy=noise(sig["u_m"], bi), vx=noise(sig["v_m_s"]),
               vy=noise(sig["v_m_s"], bi), W=noise(sig["W_N"]), Fx=zero, Fy=zero,
               weight=prepared.weight, cycle=prepared.cycle)
    fx, fy = force[0] + noise(sig["F_N"]), force[1] + noise(sig["F_N"], bi)
    P = prepared
    if effects is not None:  # both filtered as the compensation filters
        r0 = rig_force(effects, t, P.vx, P.vy, P.W)
        r1 = rig_force(effects, t, P.vx + e.vx, P.vy + e.vy, P.W + e.W)
        fx = fx + (r0[0] - r1[0])
        fy = fy + ((r0[1] - r1[1]) if bi else 0.0)
    pe = e.prepared(smooth_s, project=False, fuse=fused)
    return Record(t=t, ux=P.ux + pe.ux, uy=P.uy + pe.uy, vx=P.vx + pe.vx, vy=P.vy + pe.vy,
                  W=P.W + pe.W, Fx=fx, Fy=fy, weight=P.weight, cycle=P.cycle)


def parametric_bootstrap(record: Record, res: FitResult, prepared: Record, n: int, seed: int,
                         opts: dict[str, Any], *, progress: bool = False) -> dict[str, Any]:
    """Parametric bootstrap of a fit: ``n`` synthetic tests of the *calibrated* bearing, each made
    as the rig makes a test and seen as the fit sees one, and refitted with the same options.

    A replicate: the calibrated bearing's force along the prepared kinematics ``P`` (``prepared``,
    the kinematics the fit re-simulated along) plus white force noise; raw sensor readings
    ``P + e`` with white noise ``e`` of the levels measured in ``record`` on displacement,
    velocity and W; the rig compensation, if the record had one, redone on those readings (its
    error near reversals, the sign of the rig friction, and in the platen inertia are part of the
    noise); and, as the kinematics the refit re-simulates along, ``P + prep(e)``: the record's
    own preparation (fusion or smoothing, :meth:`Record.prepared`, which is linear) applied to
    the noise alone. The refit then sees the kinematic error a test's fit sees, and nothing
    else: preparing ``P + e`` again (before issue 29) filtered ``P`` a second time, a shift of
    every refit that depends on the test's own noise, which the bias correction then added to
    the estimate (docs/calibration.md, "Parametric bootstrap").

    Noise levels (``noise``): :func:`_noise_levels`; force = the rig's ``noise_F_N`` if the record
    was compensated with known rig effects, else the fit's RMSE. Returns ``n``, ``seed``,
    ``failed``, per parameter ``se`` (std of the refits), ``bias`` (mean refit - estimate),
    ``estimate`` (the bias-corrected estimate ``theta - bias``) and ``ci95`` (around it:
    ``theta - bias -+ t(0.975, n-1) se``; the raw fit ``theta`` may lie outside it), ``noise``
    and ``elapsed_s``. ``opts`` are the fit's options, ``fuse`` resolved to a bool. Coverage on
    synthetic specimens: ``examples/calibration_coverage.py``, docs/calibration.md.
    ``progress``: a tqdm bar of the refits on stderr (only where stderr is a terminal)."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    fused = bool(opts.get("fuse"))
    sig: dict[str, Any] = _noise_levels(record, prepared, fused, opts.get("project", True))
    sig["F_N"] = float(res.rmse)
    force = (np.asarray(res.prediction["Fx"], dtype=float),
             np.asarray(res.prediction.get("Fy", np.zeros(prepared.n)), dtype=float))
    rng = np.random.default_rng(seed)
    est: list[list[float]] = []
    failed = 0
    eff = effects_from_compensation(record.meta.get("compensation"))
    if eff is not None:
        sig["F_N"] = eff.noise_F_N if eff.noise_F_N > 0 else sig["F_N"]
    sig["rig_compensation_redone"] = eff is not None
    refit_opts = {**opts, "smooth_s": 0.0, "fuse": False, "project": False}  # prepared already
    for _ in tqdm(range(int(n)), desc="bootstrap refits", unit="fit", file=sys.stderr,
                  disable=None if progress else True, leave=False, mininterval=0.5):
        rep = bootstrap_replicate(prepared, force, sig, rng, smooth_s=opts.get("smooth_s", 0.0),
                                  fused=fused, effects=eff)
        try:
            b = fit(rep, res.spec, per_cycle=False, **refit_opts)
        except (InputError, np.linalg.LinAlgError):
            failed += 1
            continue
        if not b.success:
            failed += 1
            continue
        est.append([b.params[k] for k in res.names])
    out: dict[str, Any] = {"n": int(n), "seed": int(seed), "failed": failed, "noise": sig,
                           "se": {}, "bias": {}, "estimate": {}, "ci95": {}}
    if len(est) >= 2:
        from scipy.stats import t as student_t

        e = np.asarray(est)
        tq = float(student_t.ppf(0.975, len(est) - 1))
        for j, k in enumerate(res.names):
            th = res.params[k]
            se = float(np.std(e[:, j], ddof=1))
            bias = float(np.mean(e[:, j]) - th)
            out["se"][k] = se
            out["bias"][k] = bias
            out["estimate"][k] = th - bias  # the bias-corrected estimate, the interval's centre
            out["ci95"][k] = (th - bias - tq * se, th - bias + tq * se)
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def _identifiability(names: list[str], params: dict[str, float], stderr: dict[str, float],
                     corr: np.ndarray, rec: Record, spec: BearingSpec, layout: Layout,
                     v_min: float) -> dict[str, dict[str, Any]]:
    """Plain verdict per parameter from the data coverage (ring exposure, sliding velocities
    around 1/alpha, low-speed data for mu_ratio) and the relative standard error."""
    speed = rec.speed()
    slide = speed > v_min
    r = np.hypot(rec.ux, rec.uy)
    a = ring_fractions(spec, r)
    out: dict[str, dict[str, Any]] = {}
    for j, n in enumerate(names):
        base, ring = param_base(n), param_ring(n)
        val, se = params[n], stderr[n]
        rel = se / abs(val) if val else math.inf
        rings = [ring] if ring is not None else list(range(spec.n_rings))
        w = np.max(a[rings], axis=0) if rings else np.ones_like(r)
        info: dict[str, Any] = {"rel_stderr": float(rel) if math.isfinite(rel) else None}
        verdict, reasons = "identified", []
        thr_good, thr_weak = (0.05, 0.2) if base in ("mu_max", "mu", "mu_ratio") else (0.15, 0.5)
        exposure = float(np.mean((w > 0.05) & slide))
        info["ring_exposure"] = exposure
        if exposure < 0.02:
            verdict = "not identified"
            reasons.append(f"the pad slides on ring(s) {','.join(str(i + 1) for i in rings)} "
                           "in only "
                           f"{exposure:.1%} of the samples")
        if base in ("alpha", "mu_ratio"):
            alpha = params.get(f"alpha[{ring}]" if ring is not None else "alpha",
                               layout.fixed.get("alpha", 20.0))
            ratio = params.get(f"mu_ratio[{ring}]" if ring is not None else "mu_ratio",
                               layout.fixed.get("mu_ratio", 0.5))
            sel = slide & (w > 0.05)
            near = float(np.mean((speed[sel] * alpha > 0.25) & (speed[sel] * alpha < 4.0))) \
                if sel.any() else 0.0
            slow = float(np.mean(speed[sel] * alpha < 1.0)) if sel.any() else 0.0
            info["fraction_near_1_over_alpha"] = near
            info["fraction_below_1_over_alpha"] = slow
            info["one_over_alpha_m_s"] = 1.0 / alpha if alpha > 0 else None
            if base == "alpha" and near < 0.03:
                verdict = "not identified"
                reasons.append(f"only {near:.1%} of the sliding samples have speeds near "
                               f"1/alpha = {1e3 / alpha:.3g} mm/s (0.25/alpha..4/alpha)")
            if base == "alpha" and ratio > 0.95:
                verdict = "not identified"
                reasons.append(f"mu_ratio = {ratio:.3f} ~ 1: friction hardly depends on speed")
            if base == "mu_ratio" and slow < 0.01:
                verdict = "not identified"
                reasons.append(f"only {slow:.1%} of the sliding samples are slower than 1/alpha")
        if verdict == "identified":
            if not math.isfinite(rel) or rel > thr_weak:
                verdict = "not identified"
                reasons.append(f"relative standard error {rel:.1%} > {thr_weak:.0%}")
            elif rel > thr_good:
                verdict = "weak"
                reasons.append(f"relative standard error {rel:.1%} > {thr_good:.0%}")
        strong = [names[k] for k in range(len(names))
                  if k != j and np.isfinite(corr[j, k]) and abs(corr[j, k]) > 0.98]
        if strong:
            info["strongly_correlated_with"] = strong
            if verdict == "identified":
                verdict = "weak"
            reasons.append(f"|correlation| > 0.98 with {', '.join(map(param_label, strong))}")
        info["verdict"] = verdict
        info["reason"] = "; ".join(reasons) if reasons else "well determined by the data"
        out[n] = info
    return out


def _overall_verdict(ident: Mapping[str, Mapping[str, Any]]) -> str:
    bad = [n for n, v in ident.items() if v["verdict"] == "not identified"]
    weak = [n for n, v in ident.items() if v["verdict"] == "weak"]
    if not bad and not weak:
        return "all parameters identified by the data"
    parts = []
    if bad:
        parts.append("not identified: " + "; ".join(f"{param_label(n)} ({ident[n]['reason']})"
                                                     for n in bad))
    if weak:
        parts.append("weakly identified: " + ", ".join(map(param_label, weak)))
    hint = ""
    if any(param_base(n) in ("alpha", "mu_ratio") for n in bad + weak):
        hint = (" -- use a protocol whose sliding speeds span 1/alpha (e.g. slower cycles or "
                "triangular cycles at several speeds), or fix alpha/mu_ratio (--law coulomb)")
    return "; ".join(parts) + hint


def calibrated_spec(result: FitResult) -> BearingSpec:
    """The calibrated bearing (fitted friction, the ``calibration`` block attached)."""
    return result.spec


__all__ = ["FitResult", "bootstrap_replicate", "calibrated_spec", "cycle_index", "fit",
           "parametric_bootstrap", "per_cycle_friction"]
