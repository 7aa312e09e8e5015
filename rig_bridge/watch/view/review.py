"""The review of a finished run (``vfs view run.mcap``): the log read into what the page plots,
in SI units (the page converts for display): loops per cycle, the twin's error per cycle, time
series, the mobilised friction against velocity (:func:`mobilised_friction`), events. The log is
not changed.

Level of detail: the browser never holds the log, only a few thousand points per plot. The time
series are the log's envelope (:func:`envelope`: in each of :data:`BUCKETS` spans of time, the
samples where a plotted signal is lowest and highest, so that no peak is lost), of the whole test
or of a window of it (:func:`window_data`, the page's zoom: at full resolution once the window
holds fewer than :data:`MAX_POINTS` samples). A log over :data:`PREVIEW_BYTES` is served first as
a preview (:meth:`~bearing_model.io.rig_log.RigLog.sample`: a few hundred chunks spread over the
test, read in a second or two) while :class:`Review` reads the whole of it in a thread."""

from __future__ import annotations

import json
import math
import os
import threading
import time as _time
from typing import Any

import numpy as np

from bearing_model.errors import InputError
from bearing_model.io.rig_log import RigLog

#: at most this many points per plotted series (time series, friction) and per cycle loop
MAX_POINTS = 4000
MAX_LOOP_POINTS = 1500
#: at most this many of the log's events listed (the first ones; the rest counted in the meta)
MAX_EVENTS = 2000
#: at most this many cycles' loops (the first ones; the rest counted in the meta)
MAX_CYCLES = 500
#: the envelope's spans of time (each gives at most two samples per plotted signal)
BUCKETS = 500
#: the signals of the time plots, which the envelope keeps the extremes of
ENVELOPE = ("ux", "Fx", "Fx_twin", "W")
#: a log larger than this [bytes] is previewed first (its whole read takes more than a few s)
PREVIEW_BYTES = 64 * 1024 * 1024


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


def envelope(series: dict[str, np.ndarray], a: int, b: int, buckets: int = BUCKETS,
             most: int = MAX_POINTS) -> np.ndarray:
    """Indices (sorted) of the samples ``a:b`` to plot: all of them when they are at most
    ``most``, else in each of ``buckets`` equal spans the lowest and the highest sample of
    every signal of ``series`` (NaN ignored), the span's first sample too."""
    n = b - a
    if n <= most:
        return np.arange(a, b)
    size = -(-n // buckets)
    nb = -(-n // size)
    pad = nb * size - n
    keep = [np.arange(a, b, size), np.array([b - 1])]  # each span's first, and the last
    for y in series.values():
        v = np.asarray(y[a:b], dtype=float)
        if pad:
            v = np.concatenate((v, np.full(pad, np.nan)))
        v = v.reshape(nb, size)
        ok = np.isfinite(v)
        if not ok.any():
            continue
        lo = np.where(ok, v, np.inf).argmin(axis=1)
        hi = np.where(ok, v, -np.inf).argmax(axis=1)
        base = a + np.arange(nb) * size
        has = ok.any(axis=1)
        keep += [(base + lo)[has], (base + hi)[has]]
    idx = np.unique(np.concatenate(keep))
    return idx[idx < b]


def _twin_force(log: RigLog) -> np.ndarray:
    """The twin's horizontal force [N] (with the rig's effects when the log has them; NaN where
    there is no prediction)."""
    pred = log.prediction
    return pred.get("Fx_total", pred.get("Fx", np.full(log.n, np.nan)))


def _series(log: RigLog, a: int, b: int) -> dict[str, Any]:
    """The time plots' points of the samples ``a:b``: :func:`envelope` of :data:`ENVELOPE`."""
    sig = {"ux": log.ux, "Fx": log.Fx, "Fx_twin": _twin_force(log), "W": log.W}
    i = envelope(sig, a, b)
    out: dict[str, Any] = {"t": _list(log.t[i])}
    out.update({k: _list(sig[k][i]) for k in ENVELOPE})
    out["n"] = int(b - a)
    out["full"] = bool(b - a <= MAX_POINTS)
    return out


def window_data(log: RigLog, t0: float, t1: float) -> dict[str, Any]:
    """The time plots of the part of ``log`` between ``t0`` and ``t1`` [s] (the page's zoom):
    at full resolution when it holds at most :data:`MAX_POINTS` samples, else its envelope."""
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        raise InputError(f"a window needs t0 < t1, both finite: got {t0}, {t1}", field="t0")
    a, b = (int(x) for x in np.searchsorted(log.t, (t0, t1), side="left"))
    b = min(max(b + 1, a + 1), log.n)  # the sample at or just after t1 too
    a = max(a - 1, 0)
    return {"t0": t0, "t1": t1, "series": _series(log, a, b)}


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
    return _from_log(_read(path))


def _read(path: str | os.PathLike[str]) -> RigLog:
    """The log as the review needs it: the measurements' own fields (none of the extra ones a
    writer added), the setpoints' cycle numbers, the predictions, the events."""
    return RigLog.read(path, allow_truncated=True, check_units=False, fields=())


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


def _from_log(log: RigLog, preview: bool = False) -> dict[str, Any]:
    n = log.n
    f_twin = _twin_force(log)
    f_bearing = log.prediction.get("Fx", np.full(n, np.nan))
    cycle = log.cycle if log.cycle is not None else np.zeros(n)
    cycle = np.nan_to_num(cycle, nan=0.0).astype(int)
    mu_meas, mu_twin, R = mobilised_friction(log)
    i = _thin(n, MAX_POINTS)
    time = {"t": _list(log.t[i]), "ux": _list(log.ux[i]), "Fx": _list(log.Fx[i]),
            "Fx_twin": _list(f_twin[i]), "Fx_bearing": _list(f_bearing[i]), "W": _list(log.W[i]),
            "vx": _list(log.vx[i]), "mu": _list(mu_meas[i]), "mu_twin": _list(mu_twin[i]),
            "cycle": [int(c) for c in cycle[i]]}
    cycles: list[dict[str, Any]] = []
    order = np.argsort(cycle, kind="stable")  # the samples of each cycle, in time order
    numbers, first, count = np.unique(cycle[order], return_index=True, return_counts=True)
    shown = [(int(c), int(a), int(k)) for c, a, k in zip(numbers, first, count, strict=True)
             if c != 0]
    for c, a, k in ([] if preview else shown[:MAX_CYCLES]):  # a preview's cycles are cut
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
            "cycles_not_shown": max(len(shown) - MAX_CYCLES, 0),
            "complete": not preview}
    if preview:  # what the page says until the whole log is read
        meta["preview"] = (f"a preview: {n} samples of {len(shown)} cycles from chunks spread "
                           "over the test; reading the whole log ...")
        meta["truncated"] = False
        meta["n_cycles"] = 0
        meta["end_reason"] = summary.get("end_reason", "")
    series = _series(log, 0, n)
    return {"meta": meta, "time": time, "series": series, "cycles": cycles, "events": events}


class Review:
    """What ``vfs view LOG`` serves, read in a thread for a long log: :meth:`data` is the
    review (:func:`review_data`), or first a preview (``meta.complete`` False) for a log of
    more than ``preview_bytes`` with a chunk index; :meth:`window` the zoom of the whole log,
    None until it is read. The preview and a short log are read in the constructor, so that a
    bad file is an :class:`~bearing_model.errors.InputError` before anything is served; an
    error of the later whole read is in ``error`` and in the data's ``meta.error``.
    ``on_done(review)`` is called in the thread once the whole log is read (or failed)."""

    def __init__(self, path: str | os.PathLike[str], *, preview_bytes: int = PREVIEW_BYTES,
                 on_done: Any = None) -> None:
        self.path = path
        self.error: str | None = None
        self.read_s: float | None = None  # the whole read [s]
        self.preview_s: float | None = None  # the preview's [s]
        self._log: RigLog | None = None
        self._lock = threading.Lock()
        self._done = threading.Event()
        t0 = _time.perf_counter()
        size = os.path.getsize(path) if os.path.isfile(path) else 0  # else: the read says
        first = RigLog.sample(path) if size > preview_bytes else None
        if first is None:  # short, or no index (a killed recorder's): the whole now
            self._set(_read(path), t0)
            self._done.set()
            self.thread: threading.Thread | None = None
            return
        data = _from_log(first, preview=True)
        data["meta"]["preview_s"] = self.preview_s = _time.perf_counter() - t0
        self._data = json.dumps(data, allow_nan=False).encode()
        self.meta: dict[str, Any] = data["meta"]
        self.thread = threading.Thread(target=self._whole, args=(on_done,), name="vfs-review",
                                       daemon=True)
        self.thread.start()

    def _set(self, log: RigLog, t0: float) -> None:
        data = _from_log(log)
        data["meta"]["read_s"] = self.read_s = _time.perf_counter() - t0
        body = json.dumps(data, allow_nan=False).encode()
        with self._lock:
            self._log, self._data, self.meta = log, body, data["meta"]

    def _whole(self, on_done: Any) -> None:
        t0 = _time.perf_counter()
        try:
            self._set(_read(self.path), t0)
        except Exception as exc:  # noqa: BLE001 - shown on the page; the preview stays
            self.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            d = json.loads(self._data)
            d["meta"]["error"] = self.error
            with self._lock:
                self._data = json.dumps(d, allow_nan=False).encode()
        finally:
            self._done.set()
            if on_done is not None:
                on_done(self)

    @property
    def complete(self) -> bool:
        """The whole log is read (or its read failed)."""
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    def data(self) -> bytes:
        """The review as JSON (``/data.json``)."""
        with self._lock:
            return self._data

    def window(self, t0: float, t1: float) -> dict[str, Any] | None:
        """:func:`window_data` of the whole log; None while it is being read."""
        with self._lock:
            log = self._log
        return None if log is None else window_data(log, t0, t1)


__all__ = ["BUCKETS", "MAX_CYCLES", "MAX_EVENTS", "MAX_LOOP_POINTS", "MAX_POINTS",
           "PREVIEW_BYTES", "Review", "envelope", "mobilised_friction", "review_data",
           "window_data"]
