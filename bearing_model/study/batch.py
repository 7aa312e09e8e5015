"""The study's batched engines: ``batch`` (:func:`fps_batch`, vectorised numpy) and ``element``
(:func:`element_batch`, the compiled time-history driver).

Vectorised NLTHA of many FPS designs on one record (the ``batch`` engine).

The model is exactly that of :func:`bearing_model.analysis.run_analysis` on
:class:`bearing_model.analysis.MultilinearBearing` with ``beta = 1`` (Coulomb FPS, N = W, the
seed's singleFPBearing): a rigid mass m = W/g on a hysteretic spring (initial stiffness
k_init = mu W / d_act, strength mu W) in parallel with the pendulum stiffness W/R, integrated with
Newmark's average acceleration at the record's dt. Instead of Newton iterations, every step is
solved exactly: the step equation ``(m c0 + W/R) u + q(u) = P`` has a strictly increasing
piecewise-linear left side, so either the elastic trial (|q| <= mu W) or the sliding branch
(q = +-mu W) is its unique root. All designs of a chunk advance together as numpy arrays, so the
cost per step is a few array operations whatever the number of designs.

Agreement with run_analysis: peak displacement to the Newton tolerance (tests: 1e-6 relative).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..units import G

BETA = 0.25
GAMMA = 0.5


def fps_batch(
    dt: float,
    ag: np.ndarray,
    mu: np.ndarray,
    R: np.ndarray,
    activation_displacement: float | np.ndarray = 1e-5,
    substeps: int = 1,
) -> dict[str, np.ndarray]:
    """Rigid mass on an FPS (Coulomb ``mu``, radius ``R`` [m]) for each design, under ``ag``
    [m/s^2] sampled at ``dt`` [s]. Quantities per unit weight (the response does not depend on W).

    Returns arrays over the designs: ``peak_displacement`` [m] (max |u|, u relative to the
    ground), ``residual_displacement`` [m] (|u| at the end), ``peak_base_shear_over_weight``,
    ``sliding_steps``, and ``wall_time_s`` (scalar, whole batch). ``substeps`` > 1 integrates at
    ``dt / substeps`` with ``ag`` interpolated linearly (the pre-sliding oscillation, period
    2 pi sqrt(d_act / (mu g)) ~ 0.02 s, is not resolved at usual record steps).
    """
    t0 = time.perf_counter()
    agl = np.asarray(ag, dtype=float)
    k = int(substeps)
    if k > 1:
        tc = np.arange(agl.size, dtype=float)
        agl = np.interp(np.arange((agl.size - 1) * k + 1) / k, tc, agl)
        dt = dt / k
    mu = np.asarray(mu, dtype=float)
    R = np.asarray(R, dtype=float)
    m = 1.0 / G  # W = 1
    k2 = 1.0 / R
    kinit = mu / np.asarray(activation_displacement, dtype=float)
    kh = kinit - k2
    fy = mu
    c0 = 1.0 / (BETA * dt * dt)
    c2 = 1.0 / (BETA * dt)
    ke = m * c0 + k2 + kh  # elastic step stiffness
    kp = m * c0 + k2  # sliding step stiffness
    n = mu.size
    u = np.zeros(n)
    v = np.zeros(n)
    a = np.full(n, -float(agl[0]))
    up = np.zeros(n)  # plastic displacement of the hysteretic spring
    umax = np.zeros(n)
    fmax = np.zeros(n)
    nslide = np.zeros(n, dtype=np.int64)
    inv_ke = 1.0 / ke
    inv_kp = 1.0 / kp
    fy_kh = fy / kh
    hdt = 0.5 * dt
    for i in range(1, agl.size):
        P = m * (c0 * u + c2 * v + a - agl[i])
        u1 = (P + kh * up) * inv_ke
        q = kh * (u1 - up)
        slide = np.abs(q) > fy
        if slide.any():
            s = np.sign(q)
            u1 = np.where(slide, (P - s * fy) * inv_kp, u1)
            q = np.where(slide, s * fy, q)
            up = np.where(slide, u1 - s * fy_kh, up)
            nslide += slide
        a1 = c0 * (u1 - u) - c2 * v - a
        v = v + hdt * (a + a1)
        a = a1
        u = u1
        np.maximum(umax, np.abs(u), out=umax)
        np.maximum(fmax, np.abs(q + k2 * u), out=fmax)
    return {
        "peak_displacement": umax,
        "residual_displacement": np.abs(u),
        "peak_base_shear_over_weight": fmax,
        "sliding_steps": nslide,
        "wall_time_s": np.asarray(time.perf_counter() - t0),
    }


def element_batch(
    dt: float,
    ag: np.ndarray,
    weight: float,
    n_bearings: int,
    analysis: dict,
    designs: list[tuple[dict, Any, float, Any]],
) -> None:
    """The study's ``element`` engine: the rigid mass on the full VFS element of each design,
    all designs of a chunk in one call of the compiled driver
    (:func:`bearing_model.analysis.compiled.run_batch`: no Python per step, the GIL released),
    as :func:`bearing_model.analysis.run_analysis` with ``vertical=False, on_failure="accept"``
    runs it (tests: the same EDPs to 1e-9). ``designs``: ``(row, design, SCF, bearing spec)``;
    fills each row's EDP, solver and timing columns, or its ``error`` (NaN EDPs). A bearing the
    compiled driver does not run goes through ``run_analysis`` (the Python reference)."""
    import warnings

    from ..analysis import compiled as cdrv
    from ..analysis import make_element, run_analysis
    from ..analysis.groundmotion import GroundMotion
    from ..errors import VFSError

    tol = analysis["tol"]
    max_sub = analysis["max_subdivisions"]
    W_b = weight / n_bearings
    jobs, where = [], []
    for k, (row, _d, _c, spec) in enumerate(designs):
        t0 = time.perf_counter()
        try:
            el = make_element(spec, W_b)
            if cdrv.applicable(el, max_sub=max_sub):
                jobs.append(cdrv.RigidJob(el, weight, dt, ag, None, n_bearings, tol, 25,
                                          max_sub, "accept"))
                where.append(k)
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = run_analysis(spec, GroundMotion(dt=dt, ag_x=ag), weight,
                                   n_bearings=n_bearings, vertical=False, bidirectional=False,
                                   on_failure="accept", tol=tol, max_subdivisions=max_sub)
            _fill(row, _d, _c, res.edp, res.energy, res.stats, time.perf_counter() - t0)
        except VFSError as exc:
            row["error"] = f"{type(exc).__name__}: {exc}"
    if not jobs:  # none runs compiled (no extension, or laws without a kernel form)
        return
    for k, r in zip(where, cdrv.run_batch(jobs), strict=True):
        row, d, c, _spec = designs[k]
        if r.error is not None:
            if not isinstance(r.error, VFSError):
                raise r.error
            row["error"] = f"{type(r.error).__name__}: {r.error}"
            continue
        _fill(row, d, c, r.edp, r.energy, r.stats, float(r.stats["wall_time_s"]))


def _fill(row: dict, d: Any, c: float, edp: dict, energy: dict, stats: dict,
          wall: float) -> None:
    peak = float(edp["peak_displacement"])
    row.update(
        peak_displacement=peak,
        residual_displacement=float(edp["residual_displacement"]),
        peak_base_shear_over_weight=float(edp["peak_base_shear_over_weight"]),
        newton_iterations=int(stats["newton_iterations"]),
        subdivided_steps=int(stats["subdivided_steps"]),
        unconverged_steps=int(stats["unconverged_steps"]),
        energy_residual_over_input=float(energy["residual_over_input"]),
        ratio=peak / d.Delta_d, ratio_scf=peak / (d.Delta_d * c), analysis_wall_s=wall,
    )
