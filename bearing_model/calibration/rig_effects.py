"""The rig's own share of a measured force, for the calibration: its removal from a rig log
(:func:`bearing_force`, with :class:`~bearing_model.io.rig_log.RigEffects` from the log or from
an empty run) and its characterisation from an empty run (:func:`estimate_rig_effects`).

``F_bearing = F_measured - m_p a - F_rig`` with
``F_rig = (F0 + c_W W) tanh(|v| / v_ref) v/|v| + c_v v`` (docs/rig-log-format.md). The platen
acceleration is the Savitzky-Golay derivative of the measured velocity (50 ms by default), and
the velocity in ``F_rig`` is smoothed over 20 ms (noise in ``a = dv/dt`` would otherwise be
~ ``m_p sigma_v / dt``). Units: SI (m/s, m/s^2, N, kg, s); W positive in compression.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.rig_log import RigEffects, RigLog
from .smoothing import smooth, smooth_derivative

#: Relative spread of W (5th to 95th percentile over the median) an empty run needs for the
#: load-proportional rig friction c_W to be told apart from the constant part F0.
W_SPREAD_FOR_CW = 0.05
#: Window [s] over which the velocity in F_rig is smoothed (at most; never more than the
#: acceleration's window).
VELOCITY_WINDOW_S = 0.02


def platen_acceleration(t: np.ndarray, vx: np.ndarray, vy: np.ndarray, window_s: float = 0.05
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Platen acceleration [m/s^2] from the measured velocity [m/s] at times ``t`` [s]
    (Savitzky-Golay derivative over ``window_s``, robust to velocity-sensor noise and to missing
    samples)."""
    return smooth_derivative(t, vx, window_s), smooth_derivative(t, vy, window_s)


def _kinematics(t: np.ndarray, vx: np.ndarray, vy: np.ndarray, window_s: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Smoothed velocity and the acceleration, as the compensation uses them."""
    ax, ay = platen_acceleration(t, vx, vy, window_s)
    w = min(window_s, VELOCITY_WINDOW_S)
    return smooth(t, vx, w), smooth(t, vy, w), ax, ay


def rig_force(effects: RigEffects, t: np.ndarray, vx: np.ndarray, vy: np.ndarray,
              W: np.ndarray, window_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """The rig's contribution ``m_p a + F_rig`` [N] to the force measured along the measured
    velocity ``vx, vy`` [m/s] and load ``W`` [N] (the kinematics filtered as the module says)."""
    svx, svy, ax, ay = _kinematics(t, vx, vy, window_s)
    return effects.force_array(svx, svy, ax, ay, W)


def compensation_effects(effects: RigEffects) -> dict[str, float | int]:
    """The effects as the ``compensation`` block of a calibrated bearing file stores them
    (:meth:`RigEffects.to_block`: the field names and ``version``)."""
    return effects.to_block()


def effects_from_compensation(comp: Mapping[str, Any] | None) -> RigEffects | None:
    """The effects a ``compensation`` block (of :func:`bearing_force`) removed, or None when it
    removed nothing. Any version of the block (an older file's short names:
    :func:`~bearing_model.io.rig_log.migrate_rig_effects`); :class:`InputError` naming the
    field for a bad value."""
    if not comp or not comp.get("compensated") or not comp.get("effects"):
        return None
    return RigEffects.from_metadata(comp["effects"], "compensation.effects")


def bearing_force(log: RigLog, compensate: bool = True, window_s: float = 0.05
                  ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """The bearing's horizontal force [N]: the measured force minus platen inertia and rig
    friction when the log's ``rig_effects`` say how (and ``compensate``), the acceleration
    taken over ``window_s`` [s]; plus a description of what was removed (``compensated``, and
    ``reason``, or ``rms_removed_N``, ``peak_removed_N`` and ``effects``)."""
    eff = log.rig_effects
    info: dict[str, Any] = {"compensated": False}
    if not compensate or eff is None or not eff.any:
        info["reason"] = ("disabled" if not compensate else
                          "log has no rig_effects" if eff is None else
                          "rig_effects are all zero")
        return log.Fx.copy(), log.Fy.copy(), info
    rx, ry = rig_force(eff, log.t, log.vx, log.vy, log.W, window_s)
    info.update(compensated=True, rms_removed_N=float(np.sqrt(np.mean(rx**2 + ry**2))),
                peak_removed_N=float(np.max(np.hypot(rx, ry))),
                effects=compensation_effects(eff))
    return log.Fx - rx, log.Fy - ry, info


def estimate_rig_effects(log: RigLog, window_s: float = 0.05,
                         vrefs: np.ndarray | None = None) -> tuple[RigEffects, dict[str, float]]:
    """Characterise the rig from an *empty run* (no specimen, or a frictionless dummy): the
    measured force is then ``m_p a + (F0 + c_W W) tanh(|v|/v_ref) v/|v| + c_v v``, linear in
    ``(m_p, F0, c_W, c_v) >= 0`` for a given ``v_ref``: a non-negative least-squares fit for each
    ``v_ref`` of a log grid (0.1-20 mm/s), the best kept. Returns the effects (force noise from
    the residual) and fit statistics (``rmse_N``, ``r2``, ``n``, ``W_spread``,
    ``friction_coeff_identified``, ``friction_at_median_W_N``).

    F0 and c_W are separable only if W varies: with a relative spread of W below
    :data:`W_SPREAD_FOR_CW` the whole rig friction is put into F0 (c_W = 0, flagged
    ``friction_coeff_identified = 0``), exact at the empty run's load and not extrapolable to
    another load; run the empty run at the specimen test's load, or vary W."""
    from scipy.optimize import nnls

    vx, vy, ax, ay = _kinematics(log.t, log.vx, log.vy, window_s)
    speed = np.hypot(vx, vy)
    with np.errstate(invalid="ignore", divide="ignore"):
        dx = np.where(speed > 0, vx / speed, 0.0)
        dy = np.where(speed > 0, vy / speed, 0.0)
    y = np.concatenate([log.Fx, log.Fy])
    if y.size == 0:
        raise InputError(f"{log.path}: empty run has no samples")
    w_med = float(np.median(log.W))
    w_spread = (float(np.percentile(log.W, 95) - np.percentile(log.W, 5)) / w_med
                if w_med > 0 else 0.0)
    use_cw = w_spread >= W_SPREAD_FOR_CW
    best: tuple[float, float, np.ndarray] | None = None
    for vref in (np.geomspace(1e-4, 2e-2, 23) if vrefs is None else vrefs):
        th = np.tanh(speed / vref)
        cols = [np.concatenate([ax, ay]), np.concatenate([th * dx, th * dy]),
                np.concatenate([th * dx * log.W, th * dy * log.W]), np.concatenate([vx, vy])]
        X = np.column_stack(cols if use_cw else [cols[0], cols[1], cols[3]])
        norm = np.linalg.norm(X, axis=0)
        norm[norm == 0] = 1.0
        sol_s, rnorm = nnls(X / norm, y)
        sol = sol_s / norm
        if not use_cw:
            sol = np.array([sol[0], sol[1], 0.0, sol[2]])
        err = float(rnorm) ** 2
        if best is None or err < best[0]:
            best = (err, float(vref), sol)
    assert best is not None
    err, vref, sol = best
    rmse = math.sqrt(err / y.size)
    ss = float(np.sum((y - y.mean()) ** 2)) or 1.0
    eff = RigEffects(platen_mass_kg=float(sol[0]), rig_friction_N=float(sol[1]),
                     rig_friction_coeff=float(sol[2]), rig_friction_vref_m_s=vref,
                     rig_viscous_Ns_per_m=float(sol[3]), noise_F_N=rmse)
    return eff, {"rmse_N": rmse, "r2": 1.0 - err / ss, "n": float(y.size),
                 "W_spread": w_spread, "friction_coeff_identified": float(use_cw),
                 "friction_at_median_W_N": float(sol[1] + sol[2] * w_med)}


__all__ = ["VELOCITY_WINDOW_S", "W_SPREAD_FOR_CW", "bearing_force", "compensation_effects",
           "effects_from_compensation", "estimate_rig_effects", "platen_acceleration",
           "rig_force"]
