"""The review of a finished run (``vfs view run.mcap``): the log read once
(:func:`bearing_model.io.rig_log.read_rig_log`) into what the page plots, in SI units (the page
converts for display): loops per cycle, the twin's error per cycle, time series, the mobilised
friction against velocity (:func:`mobilised_friction`), events. Plot series are thinned to a
few thousand points; the log is not changed."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from bearing_model.io.rig_log import RigLog, read_rig_log

#: at most this many points per plotted series (time series, friction) and per cycle loop
MAX_POINTS = 4000
MAX_LOOP_POINTS = 1500
#: at most this many of the log's events listed (the first ones; the rest counted in the meta)
MAX_EVENTS = 2000
#: at most this many cycles' loops (the first ones; the rest counted in the meta)
MAX_CYCLES = 500


def _thin(n: int, most: int) -> np.ndarray:
    """Indices of at most ``most`` evenly spread samples of ``n`` (first and last kept)."""
    if n <= most:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, most).round().astype(int))


def _list(a: np.ndarray, digits: int = 6) -> list[float | None]:
    """Floats for JSON (NaN/inf as None), rounded to ``digits`` significant digits."""
    out: list[float | None] = []
    for v in np.asarray(a, dtype=float).tolist():
        out.append(float(f"{v:.{digits}g}") if math.isfinite(v) else None)
    return out


def _rms_over_peak(meas: np.ndarray, pred: np.ndarray) -> float | None:
    ok = np.isfinite(pred)
    if not ok.any():
        return None
    peak = float(np.max(np.abs(meas)))
    if peak <= 0:
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        r = float(np.sqrt(np.mean((meas[ok] - pred[ok]) ** 2)) / peak)
    return r if math.isfinite(r) else None


def review_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What ``vfs view`` shows of the rig log at ``path``; a file that is not a rig log (not
    MCAP, no usable ``/rig/measurement``) is a one-line
    :class:`~bearing_model.errors.InputError`. A log whose recorder was killed is shown up to its
    last complete chunk (``meta.truncated``). Messages that do not match their topic's schema
    are skipped (:func:`~bearing_model.io.rig_log.read_messages`): counted in ``meta.skipped``
    ``{topic: {reason: n}}``, said in ``meta.skipped_text`` and in a warning event first."""
    log = read_rig_log(path, allow_truncated=True, check_units=False)
    return _from_log(log)


def mobilised_friction(log: RigLog) -> tuple[np.ndarray, np.ndarray, float | None]:
    """The friction the bearing mobilised along the motion, measured and the twin's: the
    measured ``sign(vx) (Fx - W ux / R) / W`` (the restoring force of the surface, radius ``R``
    [m] of the log's bearing, removed; a flat or unknown surface: none), and the twin's own
    ``mu`` (``/twin/prediction``; NaN where it has none). Returns both and ``R`` (None: flat or
    not in the log)."""
    n = log.n
    R = (log.bearing or {}).get("radius_of_curvature")
    R = float(R) if isinstance(R, (int, float)) and math.isfinite(R) and R > 0 else None
    restoring = log.W * log.ux / R if R is not None else np.zeros(n)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        mu_meas = np.where(log.W > 0, np.sign(log.vx) * (log.Fx - restoring) / log.W, np.nan)
    mu_twin = np.asarray(log.prediction.get("mu", np.full(n, np.nan)), dtype=float)
    return mu_meas, mu_twin, R


def _from_log(log: RigLog) -> dict[str, Any]:
    n = log.n
    pred = log.prediction
    nan = np.full(n, np.nan)
    f_twin = pred.get("Fx_total", pred.get("Fx", nan))
    f_bearing = pred.get("Fx", nan)
    cycle = log.cycle if log.cycle is not None else np.zeros(n)
    cycle = np.nan_to_num(cycle, nan=0.0).astype(int)
    mu_meas, mu_twin, R = mobilised_friction(log)
    i = _thin(n, MAX_POINTS)
    time = {"t": _list(log.t[i]), "ux": _list(log.ux[i]), "Fx": _list(log.Fx[i]),
            "Fx_twin": _list(f_twin[i]), "Fx_bearing": _list(f_bearing[i]), "W": _list(log.W[i]),
            "vx": _list(log.vx[i]), "mu": _list(mu_meas[i]), "mu_twin": _list(mu_twin[i]),
            "cycle": [int(c) for c in cycle[i]]}
    cycles = []
    order = np.argsort(cycle, kind="stable")  # the samples of each cycle, in time order
    numbers, first, count = np.unique(cycle[order], return_index=True, return_counts=True)
    shown = [(int(c), int(a), int(k)) for c, a, k in zip(numbers, first, count, strict=True)
             if c != 0]
    for c, a, k in shown[:MAX_CYCLES]:
        idx = order[a:a + k]
        j = idx[_thin(idx.size, MAX_LOOP_POINTS)]
        cycles.append({"cycle": int(c), "n": k,
                       "t0": float(log.t[idx[0]]), "t1": float(log.t[idx[-1]]),
                       "ux": _list(log.ux[j]), "Fx": _list(log.Fx[j]),
                       "Fx_twin": _list(f_twin[j]),
                       "peak_Fx": float(np.max(np.abs(log.Fx[idx]))),
                       "rms_over_peak": _rms_over_peak(log.Fx[idx], f_twin[idx])})
    with np.errstate(divide="ignore", over="ignore"):
        rate = 1.0 / log.dt if log.dt > 0 else float("nan")
    ok_rate = math.isfinite(rate) and rate > 0
    # checked events (the schema): seq an integer, kind, level and message strings
    events = [{"seq": e["seq"], "kind": e["kind"], "level": e["level"], "message": e["message"],
               "t": e["seq"] / rate if ok_rate else None} for e in log.events[:MAX_EVENTS]]
    skipped = log.skipped_text()
    if skipped:
        events.insert(0, {"seq": None, "kind": "skipped_messages", "level": "warning",
                          "message": skipped, "t": None})
    summary = log.metadata.get("summary", {})
    proto = log.metadata.get("protocol", {})
    meta = {"path": str(log.path), "n": n, "truncated": bool(log.truncated),
            "protocol": proto.get("name", ""), "n_cycles": len(cycles),
            "bearing": log.metadata.get("bearing", {}).get("name", ""),
            "rate_Hz": rate if ok_rate else None,
            "duration_s": float(log.t[-1] - log.t[0]) if n > 1 else 0.0,
            "time_field": log.time_field,
            "rms_over_peak": _rms_over_peak(log.Fx, f_twin),
            "end_reason": summary.get("end_reason", "unknown (no summary: recorder killed?)"
                                      if log.truncated else ""),
            "has_twin": bool(np.isfinite(f_twin).any()),
            "R_m": R,
            "skipped": log.skipped, "n_skipped": log.n_skipped, "skipped_text": skipped,
            "written_by": log.written_by(),
            "events_not_shown": max(len(log.events) - MAX_EVENTS, 0),
            "cycles_not_shown": max(len(shown) - MAX_CYCLES, 0)}
    return {"meta": meta, "time": time, "cycles": cycles, "events": events}


__all__ = ["MAX_CYCLES", "MAX_EVENTS", "MAX_LOOP_POINTS", "MAX_POINTS", "mobilised_friction",
           "review_data"]
