"""Read a rig MCAP log (``docs/rig-log-format.md``, format version 1) into numpy arrays.

:func:`read_rig_log` reads ``/rig/measurement`` (required), ``/rig/setpoint``, ``/twin/prediction``
and ``/bridge/event`` (optional) and the metadata records (``vfs_rig_log``, ``rig_limits``,
``rig_effects``, ``bearing``, ``protocol``, ``specimen``, ``summary``) in one linear pass, so a log
whose recorder was killed (no summary/footer) is still readable up to its last complete chunk.

Every problem a user can cause is an :class:`~bearing_model.errors.InputError` with a one-line
message naming the file and the topic or field: missing topic, missing field, truncated file,
inconsistent units, too little sliding.

:func:`write_rig_log` writes the same format (used for synthetic logs in tests and to convert
other rigs' data).

Units: SI throughout (m, m/s, m/s^2, N, kg, s).
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

FORMAT_VERSION = "1"
MEASUREMENT_TOPIC = "/rig/measurement"
SETPOINT_TOPIC = "/rig/setpoint"
PREDICTION_TOPIC = "/twin/prediction"
EVENT_TOPIC = "/bridge/event"
#: Fields of ``/rig/measurement`` the calibration needs.
MEASUREMENT_FIELDS = ("seq", "t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy")
_SI_UNITS = {"ux": "m", "uy": "m", "vx": "m/s", "vy": "m/s", "W": "N", "Fx": "N", "Fy": "N",
             "t": "s"}


@dataclass(frozen=True)
class RigEffects:
    """The rig's own contributions to the measured horizontal force (``rig_effects`` metadata).

    ``F_rig = (F0 + c_W W) tanh(|v| / v_ref) v/|v| + c_v v`` and ``F_measured = F_bearing + m_p a +
    F_rig``. ``platen_mass`` m_p [kg], ``friction_N`` F0 [N], ``friction_coeff`` c_W [-],
    ``friction_vref`` v_ref [m/s], ``viscous`` c_v [N s/m]; sensor noise standard deviations
    ``noise_u`` [m], ``noise_v`` [m/s], ``noise_F`` [N], ``noise_W`` [N] (0 when not given).
    """

    platen_mass: float = 0.0
    friction_N: float = 0.0
    friction_coeff: float = 0.0
    friction_vref: float = 1e-3
    viscous: float = 0.0
    noise_u: float = 0.0
    noise_v: float = 0.0
    noise_F: float = 0.0
    noise_W: float = 0.0

    _KEYS = {
        "platen_mass": "platen_mass_kg",
        "friction_N": "rig_friction_N",
        "friction_coeff": "rig_friction_coeff",
        "friction_vref": "rig_friction_vref_m_s",
        "viscous": "rig_viscous_Ns_per_m",
        "noise_u": "noise_u_m",
        "noise_v": "noise_v_m_s",
        "noise_F": "noise_F_N",
        "noise_W": "noise_W_N",
    }

    @classmethod
    def from_metadata(cls, md: Mapping[str, str], where: str = "rig_effects") -> RigEffects:
        kw: dict[str, float] = {}
        for attr, key in cls._KEYS.items():  # type: ignore[attr-defined]
            if key in md:
                try:
                    val = float(md[key])
                except ValueError:
                    raise InputError(f"not a number: {md[key]!r}", field=f"{where}.{key}") from None
                if not math.isfinite(val) or val < 0:
                    raise InputError(f"must be finite and >= 0, got {val}", field=f"{where}.{key}")
                kw[attr] = val
        if kw.get("friction_vref", 1.0) <= 0:
            raise InputError("must be > 0", field=f"{where}.rig_friction_vref_m_s")
        return cls(**kw)

    def to_metadata(self) -> dict[str, str]:
        md = {key: repr(float(getattr(self, attr))) for attr, key in self._KEYS.items()}  # type: ignore[attr-defined]
        md["formula"] = ("F_rig = (F0 + c_W * W) * tanh(|v| / v_ref) * v / |v| + c_v * v; "
                         "F_measured = F_bearing + m_p * a + F_rig")
        return md

    @property
    def any(self) -> bool:
        return bool(self.platen_mass or self.friction_N or self.friction_coeff or self.viscous)

    def force(
        self, vx: np.ndarray, vy: np.ndarray, ax: np.ndarray, ay: np.ndarray, W: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rig contribution ``m_p a + F_rig`` [N] to the measured horizontal force."""
        speed = np.hypot(vx, vy)
        with np.errstate(invalid="ignore", divide="ignore"):
            fr = (self.friction_N + self.friction_coeff * W) * np.tanh(speed / self.friction_vref)
            ux_dir = np.where(speed > 0, vx / speed, 0.0)
            uy_dir = np.where(speed > 0, vy / speed, 0.0)
        fx = self.platen_mass * ax + fr * ux_dir + self.viscous * vx
        fy = self.platen_mass * ay + fr * uy_dir + self.viscous * vy
        return fx, fy


@dataclass
class RigLog:
    """A rig log as numpy arrays (one entry per received measurement, sorted by ``seq``).

    ``t`` [s] protocol time, ``ux, uy`` [m], ``vx, vy`` [m/s], ``W`` [N], ``Fx, Fy`` [N] the
    *measured* actuator forces (rig effects included). ``metadata`` maps record name to its
    string map; ``bearing``/``protocol``/``specimen`` are the parsed JSON descriptions (or None);
    ``rig_effects`` is None when the log does not say how to compensate.
    """

    path: str
    seq: np.ndarray
    t: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    W: np.ndarray
    Fx: np.ndarray
    Fy: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    cycle: np.ndarray | None = None
    prediction: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    rig_effects: RigEffects | None = None
    bearing: dict[str, Any] | None = None
    protocol: dict[str, Any] | None = None
    specimen: dict[str, Any] | None = None
    weight: float | None = None
    truncated: bool = False

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def dt(self) -> float:
        """Median sample interval [s]."""
        return float(np.median(np.diff(self.t))) if self.n > 1 else float("nan")

    def acceleration(self, window_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """Platen acceleration [m/s^2] from the measured velocity (Savitzky-Golay derivative over
        ``window_s``, robust to velocity-sensor noise and to missing samples)."""
        return _smooth_derivative(self.t, self.vx, window_s), _smooth_derivative(
            self.t, self.vy, window_s
        )

    def bearing_force(
        self, compensate: bool = True, window_s: float = 0.05
    ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """The bearing's horizontal force [N]: measured force minus platen inertia and rig
        friction when the log's ``rig_effects`` say how (and ``compensate``); plus a description
        of what was removed."""
        info: dict[str, Any] = {"compensated": False}
        if not compensate or self.rig_effects is None or not self.rig_effects.any:
            info["reason"] = ("disabled" if not compensate else
                              "log has no rig_effects" if self.rig_effects is None else
                              "rig_effects are all zero")
            return self.Fx.copy(), self.Fy.copy(), info
        ax, ay = self.acceleration(window_s)
        vx = _smooth(self.t, self.vx, min(window_s, 0.02))
        vy = _smooth(self.t, self.vy, min(window_s, 0.02))
        rx, ry = self.rig_effects.force(vx, vy, ax, ay, self.W)
        info.update(compensated=True, rms_removed_N=float(np.sqrt(np.mean(rx**2 + ry**2))),
                    peak_removed_N=float(np.max(np.hypot(rx, ry))),
                    effects={k: getattr(self.rig_effects, k) for k in RigEffects._KEYS})  # type: ignore[attr-defined]
        return self.Fx - rx, self.Fy - ry, info

    def to_record(self, compensate: bool = True, window_s: float = 0.05) -> Any:
        """A :class:`bearing_model.calibration.Record` with the bearing force (rig effects
        removed when ``compensate`` and the log says how); ``meta["compensation"]`` says what was
        removed."""
        from .calibration import Record

        Fx, Fy, info = self.bearing_force(compensate, window_s)
        return Record(t=self.t, ux=self.ux, uy=self.uy, vx=self.vx, vy=self.vy, W=self.W, Fx=Fx,
                      Fy=Fy, weight=self.weight, cycle=self.cycle,
                      meta={"compensation": info, "log": self.path,
                            "truncated": self.truncated})

    def check_sliding(self, min_travel: float = 0.01, min_samples: int = 200,
                      v_min: float = 1e-3) -> None:
        """Raise :class:`InputError` if the platen hardly slid (total travel below ``min_travel``
        [m] or fewer than ``min_samples`` samples faster than ``v_min`` [m/s])."""
        travel = float(np.sum(np.hypot(np.diff(self.ux), np.diff(self.uy)))) if self.n > 1 else 0.0
        moving = int(np.count_nonzero(np.hypot(self.vx, self.vy) > v_min))
        peak = float(np.max(np.hypot(self.ux, self.uy))) if self.n else 0.0
        if travel < min_travel or moving < min_samples or peak < 0.5 * min_travel:
            raise InputError(
                f"{self.path}: too little sliding to calibrate (peak |u| {peak * 1e3:.2f} mm, "
                f"travel {travel * 1e3:.1f} mm, {moving} samples faster than {v_min * 1e3:g} mm/s;"
                f" need travel >= {min_travel * 1e3:g} mm and >= {min_samples} moving samples)"
            )


#: Relative spread of W (5th to 95th percentile over the median) an empty run needs for the
#: load-proportional rig friction c_W to be told apart from the constant part F0.
W_SPREAD_FOR_CW = 0.05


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

    ax, ay = log.acceleration(window_s)
    vx = _smooth(log.t, log.vx, min(window_s, 0.02))
    vy = _smooth(log.t, log.vy, min(window_s, 0.02))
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
    eff = RigEffects(platen_mass=float(sol[0]), friction_N=float(sol[1]),
                     friction_coeff=float(sol[2]), friction_vref=vref, viscous=float(sol[3]),
                     noise_F=rmse)
    return eff, {"rmse_N": rmse, "r2": 1.0 - err / ss, "n": float(y.size),
                 "W_spread": w_spread, "friction_coeff_identified": float(use_cw),
                 "friction_at_median_W_N": float(sol[1] + sol[2] * w_med)}


# --------------------------------------------------------------------------------------------
def _uniform(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    dt = float(np.median(np.diff(t)))
    n = int(round((t[-1] - t[0]) / dt)) + 1
    tu = t[0] + dt * np.arange(n)
    return tu, np.interp(tu, t, x), dt


def _smooth(t: np.ndarray, x: np.ndarray, window_s: float, deriv: int = 0) -> np.ndarray:
    """Savitzky-Golay smoothing (``deriv`` 0) or derivative (``deriv`` 1) over ``window_s`` [s]
    on a uniform grid (gaps interpolated), sampled back at ``t``."""
    from scipy.signal import savgol_filter

    if t.size < 5:
        return np.gradient(x, t) if deriv else x.copy()
    tu, xu, dt = _uniform(t, x)
    win = int(round(window_s / dt)) | 1
    win = max(5, min(win, (xu.size - 1) | 1 if xu.size % 2 == 0 else xu.size))
    if win > xu.size:
        win = xu.size if xu.size % 2 else xu.size - 1
    if win < 5:
        return np.gradient(x, t) if deriv else x.copy()
    y = savgol_filter(xu, win, 3 if win > 5 else 2, deriv=deriv, delta=dt, mode="interp")
    return np.interp(t, tu, y)


def _smooth_derivative(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    return _smooth(t, x, window_s, deriv=1)


def _fnum(md: Mapping[str, str], key: str) -> float | None:
    try:
        v = float(md[key])
    except (KeyError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _json_meta(md: Mapping[str, str] | None, path: str, name: str) -> dict[str, Any] | None:
    if not md or "json" not in md:
        return None
    try:
        val = json.loads(md["json"])
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: metadata '{name}.json' is not valid JSON: {exc}") from None
    return val if isinstance(val, dict) else None


def _schema_units(schema_data: bytes) -> dict[str, str]:
    """Units declared in a JSON schema's properties (``unit`` or ``units`` keys), if any."""
    try:
        sch = json.loads(schema_data)
    except (json.JSONDecodeError, UnicodeDecodeError):
        return {}
    props = sch.get("properties", {}) if isinstance(sch, dict) else {}
    out = {}
    for k, p in props.items() if isinstance(props, dict) else ():
        if isinstance(p, dict):
            u = p.get("unit", p.get("units"))
            if isinstance(u, str):
                out[k] = u
    return out


def read_rig_log(
    path: str | os.PathLike[str],
    *,
    allow_truncated: bool = False,
    check_units: bool = True,
) -> RigLog:
    """Read a rig MCAP log. Raises :class:`InputError` (one line) for a missing file, a file that
    is not MCAP, a missing topic or field, a truncated file (unless ``allow_truncated``: then the
    messages up to the last complete chunk are used), and inconsistent units."""
    from mcap.exceptions import McapError
    from mcap.records import Channel as McapChannel
    from mcap.records import DataEnd, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    p = Path(path)
    if not p.is_file():
        raise InputError(f"log file not found: {p}")
    schemas: dict[int, Schema] = {}
    channels: dict[int, McapChannel] = {}
    raw: dict[str, list[bytes]] = {}
    metadata: dict[str, dict[str, str]] = {}
    complete = False
    error: str | None = None
    with open(p, "rb") as fh:
        try:
            for rec in StreamReader(fh, record_size_limit=1 << 31).records:
                if isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is not None:
                        raw.setdefault(ch.topic, []).append(rec.data)
                elif isinstance(rec, McapChannel):
                    channels[rec.id] = rec
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, (Footer,)):
                    complete = True
                elif isinstance(rec, DataEnd):
                    pass
        except (McapError, EOFError, ValueError, OSError, struct.error) as exc:
            if not channels and not metadata:
                raise InputError(f"{p}: not a readable MCAP file ({type(exc).__name__}: {exc})"
                                 .splitlines()[0]) from None
            error = f"{type(exc).__name__}"
    n_meas = len(raw.get(MEASUREMENT_TOPIC, ()))
    if not complete:
        if not channels and not metadata:
            raise InputError(f"{p}: not an MCAP file or empty")
        if not allow_truncated:
            raise InputError(
                f"{p}: truncated MCAP (no footer{', ' + error if error else ''}; recorder killed?)"
                f": {n_meas} measurements recoverable; pass --allow-truncated to use them"
            )
    topics = sorted({c.topic for c in channels.values()})
    if MEASUREMENT_TOPIC not in topics:
        raise InputError(
            f"{p}: missing topic '{MEASUREMENT_TOPIC}' (topics: {', '.join(topics) or 'none'})"
        )
    if n_meas == 0:
        raise InputError(f"{p}: topic '{MEASUREMENT_TOPIC}' has no messages")
    info = metadata.get("vfs_rig_log", {})
    ver = info.get("format_version")
    if ver is not None and ver.split(".")[0] != FORMAT_VERSION:
        raise InputError(f"{p}: unsupported rig-log format_version {ver!r} (this reader: "
                         f"{FORMAT_VERSION})", field="vfs_rig_log.format_version")

    # unit declarations in the measurement schema, if the writer added any
    if check_units:
        for ch in channels.values():
            if ch.topic == MEASUREMENT_TOPIC and ch.schema_id in schemas:
                for k, u in _schema_units(schemas[ch.schema_id].data).items():
                    want = _SI_UNITS.get(k)
                    if want and u.replace(" ", "") != want:
                        raise InputError(f"{p}: inconsistent units: {MEASUREMENT_TOPIC} declares "
                                         f"'{k}' in {u!r}, expected {want!r} (SI)", field=k)

    meas = _decode(raw[MEASUREMENT_TOPIC], p, MEASUREMENT_TOPIC)
    for k in MEASUREMENT_FIELDS:
        if k not in meas:
            raise InputError(f"{p}: {MEASUREMENT_TOPIC} messages lack field '{k}'", field=k)
    seq = np.asarray(meas["seq"], dtype=np.int64)
    order = np.argsort(seq, kind="stable")
    seq = seq[order]
    keep = np.concatenate(([True], np.diff(seq) > 0))  # drop duplicate seq
    order = order[keep]
    seq = seq[keep]
    arr = {k: np.asarray(meas[k], dtype=float)[order] for k in meas if k != "seq"
           and _numeric(meas[k])}
    for k in MEASUREMENT_FIELDS[1:]:
        bad = ~np.isfinite(arr[k])
        if bad.any():
            i = int(np.nonzero(bad)[0][0])
            raise InputError(f"{p}: {MEASUREMENT_TOPIC} value is {arr[k][i]}", row=int(seq[i]),
                             field=k)
    t = arr["t"]
    if t.size > 1 and not np.all(np.diff(t) > 0):
        i = int(np.nonzero(~(np.diff(t) > 0))[0][0])
        raise InputError(f"{p}: {MEASUREMENT_TOPIC} time does not increase with seq",
                         row=int(seq[i + 1]), field="t")
    log = RigLog(
        path=str(p), seq=seq, t=t,
        **{k: arr[k] for k in ("ux", "uy", "vx", "vy", "W", "Fx", "Fy")},
        extra={k: v for k, v in arr.items() if k not in MEASUREMENT_FIELDS},
        metadata=metadata, truncated=not complete,
    )
    # setpoint cycle numbers, by seq
    if raw.get(SETPOINT_TOPIC):
        sp = _decode(raw[SETPOINT_TOPIC], p, SETPOINT_TOPIC)
        if "seq" in sp and "cycle" in sp and _numeric(sp["cycle"]):
            sseq = np.asarray(sp["seq"], dtype=np.int64)
            cyc = np.asarray(sp["cycle"], dtype=float)
            o = np.argsort(sseq)
            idx = np.clip(np.searchsorted(sseq[o], seq), 0, sseq.size - 1)
            ok = sseq[o][idx] == seq
            log.cycle = np.where(ok, cyc[o][idx], np.nan)
    if raw.get(PREDICTION_TOPIC):
        pr = _decode(raw[PREDICTION_TOPIC], p, PREDICTION_TOPIC)
        if "seq" in pr:
            pseq = np.asarray(pr["seq"], dtype=np.int64)
            o = np.argsort(pseq)
            idx = np.clip(np.searchsorted(pseq[o], seq), 0, pseq.size - 1)
            ok = pseq[o][idx] == seq
            for k, v in pr.items():
                if k != "seq" and _numeric(v):
                    log.prediction[k] = np.where(ok, np.asarray(v, dtype=float)[o][idx], np.nan)
    if raw.get(EVENT_TOPIC):
        for b in raw[EVENT_TOPIC]:
            try:
                log.events.append(json.loads(b))
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
    if "rig_effects" in metadata:
        log.rig_effects = RigEffects.from_metadata(metadata["rig_effects"])
    log.bearing = _json_meta(metadata.get("bearing"), str(p), "bearing")
    log.protocol = _json_meta(metadata.get("protocol"), str(p), "protocol")
    log.specimen = _json_meta(metadata.get("specimen"), str(p), "specimen")
    log.weight = _fnum(metadata.get("bearing", {}), "weight_N")
    if check_units:
        check_log_units(log)
    return log


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values[:10]) \
        and bool(values)


def _decode(blobs: list[bytes], p: Path, topic: str) -> dict[str, list[Any]]:
    """Decode JSON messages into columns (fields present in the first message; a later message
    lacking one of them is an error naming the field and seq)."""
    cols: dict[str, list[Any]] = {}
    for i, b in enumerate(blobs):
        try:
            msg = json.loads(b)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise InputError(f"{p}: {topic} message {i} is not JSON (message encoding must be "
                             "'json')") from None
        if not isinstance(msg, dict):
            raise InputError(f"{p}: {topic} message {i} is not a JSON object")
        if i == 0:
            cols = {k: [] for k in msg}
        for k, col in cols.items():
            if k not in msg:
                raise InputError(f"{p}: {topic} message {i} lacks field '{k}'", field=k,
                                 row=msg.get("seq") if isinstance(msg.get("seq"), int) else None)
            col.append(msg[k])
    return cols


def check_log_units(log: RigLog) -> None:
    """Plausibility checks that catch a wrong unit (mm for m, kN for N, mm/s for m/s): raise
    :class:`InputError` naming the field."""
    p = log.path
    peak_u = float(np.max(np.hypot(log.ux, log.uy)))
    if peak_u > 5.0:
        raise InputError(f"{p}: inconsistent units: displacement up to {peak_u:g} (expected "
                         "metres; mm?)", field="ux")
    Wm = float(np.median(log.W))
    if not Wm > 0:
        raise InputError(f"{p}: inconsistent units or sign: median vertical load W = {Wm:g} N "
                         "(compression must be positive)", field="W")
    # velocity against the time derivative of displacement: regress du/dt on v (noise and
    # glitches in du/dt do not bias the slope); a unit mix-up is a factor of ~1000
    if log.n > 20:
        for u, v, name in ((log.ux, log.vx, "vx"), (log.uy, log.vy, "vy")):
            du = np.gradient(u, log.t)
            vv = float(np.dot(v, v))
            if float(np.ptp(u)) < 1e-3:
                continue  # hardly any motion along this axis (sensor noise only)
            k = float(np.dot(du, v)) / vv if vv > 0 else math.inf
            if not 0.2 < k < 5.0:
                raise InputError(
                    f"{p}: inconsistent units: the time derivative of the displacement is {k:.3g}"
                    f" x '{name}' (expected 1; m/s vs m?)", field=name)
    # horizontal force over vertical load: friction + restoring force stays well below W
    F = np.hypot(log.Fx, log.Fy)
    ratio = float(np.percentile(F, 95)) / Wm
    if ratio > 1.5:
        raise InputError(f"{p}: inconsistent units: 95th-percentile |F| / median W = {ratio:.3g} "
                         "(expected < 0.5; F and W in the same unit, N?)", field="Fx")
    if peak_u > 1e-3 and 0 < ratio < 1e-3:
        raise InputError(f"{p}: inconsistent units: 95th-percentile |F| / median W = {ratio:.2e}"
                         " (F in kN and W in N?)", field="Fx")


# --------------------------------------------------------------------------------------------
_MEAS_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "vfs_rig.Measurement",
    "type": "object",
    "properties": {
        "seq": {"type": "integer"},
        "t": {"type": "number", "description": "protocol time [s]"},
        **{k: {"type": "number", "description": f"[{u}]"} for k, u in
           (("ux", "m"), ("uy", "m"), ("vx", "m/s"), ("vy", "m/s"), ("W", "N"), ("Fx", "N"),
            ("Fy", "N"), ("temperature", "degC"), ("rtt", "s"))},
        "status": {"type": "integer"},
    },
    "required": list(MEASUREMENT_FIELDS),
}
_SP_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "vfs_rig.Setpoint",
    "type": "object",
    "properties": {"seq": {"type": "integer"}, "t": {"type": "number"},
                   "ux": {"type": "number"}, "uy": {"type": "number"}, "W": {"type": "number"},
                   "mode": {"type": "string"}, "cycle": {"type": "integer"}},
    "required": ["seq", "t", "ux", "uy", "W"],
}


def write_rig_log(
    path: str | os.PathLike[str],
    measurement: Mapping[str, np.ndarray],
    *,
    setpoint: Mapping[str, np.ndarray] | None = None,
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    topics: Iterable[str] | None = None,
    finish: bool = True,
    start_time_ns: int = 1_700_000_000_000_000_000,
    chunk_size: int = 32 * 1024,
) -> None:
    """Write a rig log in the format of ``docs/rig-log-format.md`` (JSON messages, jsonschema,
    uncompressed 32 KiB chunks). ``measurement`` holds equal-length arrays keyed by field name
    (``seq`` and ``t`` at least); ``setpoint`` likewise (``cycle`` optional). ``topics`` limits
    which topics are written (to make bad logs in tests); ``finish=False`` leaves the file
    without summary and footer, as after a kill."""
    from mcap.writer import CompressionType, Writer

    want = set(topics) if topics is not None else {MEASUREMENT_TOPIC, SETPOINT_TOPIC}
    fh = open(path, "wb")  # noqa: SIM115 - closed below
    try:
        w = Writer(fh, chunk_size=chunk_size, compression=CompressionType.NONE)
        w.start(profile="", library="vfs-twin bearing_model.mcap_log")
        md = {"vfs_rig_log": {"format_version": FORMAT_VERSION,
                              "producer": "bearing_model.mcap_log",
                              "start_time_ns": str(start_time_ns),
                              "chunk_size": str(chunk_size)}}
        md.update({k: dict(v) for k, v in (metadata or {}).items()})
        for name, data in md.items():
            w.add_metadata(name, {k: str(v) for k, v in data.items()})
        chans: dict[str, int] = {}
        for topic, schema, title in ((MEASUREMENT_TOPIC, _MEAS_SCHEMA, "vfs_rig.Measurement"),
                                     (SETPOINT_TOPIC, _SP_SCHEMA, "vfs_rig.Setpoint")):
            if topic in want:
                sid = w.register_schema(title, "jsonschema", json.dumps(schema).encode())
                chans[topic] = w.register_channel(topic, "json", sid)
        seq = np.asarray(measurement["seq"], dtype=np.int64)
        t = np.asarray(measurement["t"], dtype=float)
        cols = {k: np.asarray(v) for k, v in measurement.items()}
        sp_cols = {k: np.asarray(v) for k, v in (setpoint or {}).items()}
        n = seq.size
        for i in range(n):
            ts = start_time_ns + int(round(float(t[i]) * 1e9))
            if SETPOINT_TOPIC in chans and sp_cols:
                msg = {k: _py(v[i]) for k, v in sp_cols.items()}
                w.add_message(chans[SETPOINT_TOPIC], ts, json.dumps(msg).encode(), ts,
                              int(msg["seq"]) % (1 << 32))
            if MEASUREMENT_TOPIC in chans:
                msg = {k: _py(v[i]) for k, v in cols.items()}
                w.add_message(chans[MEASUREMENT_TOPIC], ts + 500_000, json.dumps(msg).encode(),
                              ts + 500_000, int(seq[i]) % (1 << 32))
        if finish:
            w.finish()
        # else: as after a kill, the chunk in progress, summary and footer are never written
    finally:
        fh.close()


def _py(v: Any) -> Any:
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v.item() if hasattr(v, "item") else v


# --------------------------------------------------------------------------------------------
def harmonic_protocol(
    amplitude: float = 0.3, peak_velocity: float = 0.5, cycles: int = 3, rate: float = 1000.0,
    ramp_cycles: float = 0.5,
) -> dict[str, np.ndarray]:
    """A harmonic displacement protocol shaped like ``rig_bridge``'s ``harmonic`` segment:
    ``u = A env(t) sin(2 pi f t)`` over ``cycles + 2 ramp_cycles`` periods with cosine ramps in
    and out. Returns ``t`` [s], ``ux`` [m], ``vx`` [m/s], ``ax`` [m/s^2] (exact derivatives) and
    ``cycle`` (1-based full-amplitude cycle number, 0 in the ramps)."""
    w = peak_velocity / amplitude
    T = 2 * math.pi / w
    tr = ramp_cycles * T
    total = (cycles + 2 * ramp_cycles) * T
    t = np.arange(0.0, total, 1.0 / rate)
    env = np.ones_like(t)
    d1 = np.zeros_like(t)
    d2 = np.zeros_like(t)
    if tr > 0:
        k = math.pi / tr
        m1 = t < tr
        env[m1] = 0.5 * (1 - np.cos(k * t[m1]))
        d1[m1] = 0.5 * k * np.sin(k * t[m1])
        d2[m1] = 0.5 * k * k * np.cos(k * t[m1])
        m2 = t > total - tr
        tt = total - t[m2]
        env[m2] = 0.5 * (1 - np.cos(k * tt))
        d1[m2] = -0.5 * k * np.sin(k * tt)
        d2[m2] = 0.5 * k * k * np.cos(k * tt)
    s, c = np.sin(w * t), np.cos(w * t)
    u = amplitude * env * s
    v = amplitude * (d1 * s + env * w * c)
    a = amplitude * (d2 * s + 2 * d1 * w * c - env * w * w * s)
    cyc = np.floor((t - tr) / T).astype(int) + 1
    cyc[(t < tr) | (cyc > cycles)] = 0
    return {"t": t, "ux": u, "vx": v, "ax": a, "cycle": cyc}


def concat_protocols(*parts: Mapping[str, np.ndarray], rest_s: float = 0.0
                     ) -> dict[str, np.ndarray]:
    """Protocols one after the other (same rate), cycle numbers continued."""
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "ux", "vx", "ax", "cycle")}
    t0 = 0.0
    c0 = 0
    for p in parts:
        dt = float(p["t"][1] - p["t"][0])
        out["t"].append(p["t"] + t0)
        out["ux"].append(p["ux"])
        out["vx"].append(p["vx"])
        out["ax"].append(p["ax"])
        out["cycle"].append(np.where(p["cycle"] > 0, p["cycle"] + c0, 0))
        t0 = float(out["t"][-1][-1]) + dt + rest_s
        c0 = max(c0, int(out["cycle"][-1].max()))
    return {k: np.concatenate(v) for k, v in out.items()}


def synthetic_rig_log(
    path: str | os.PathLike[str] | None,
    specimen: Any,
    protocol: Mapping[str, np.ndarray],
    *,
    weight: float = 785e3,
    effects: RigEffects | None = None,
    seed: int = 0,
    bearing_meta: Any = None,
    friction_drift: float = 0.0,
    W_ripple: float = 0.01,
    finish: bool = True,
    write_effects: bool = True,
) -> dict[str, np.ndarray]:
    """Simulate a rig test of ``specimen`` (a :class:`~bearing_model.spec.BearingSpec`) along a
    unidirectional ``protocol`` (from :func:`harmonic_protocol`) and, if ``path``, write it as a
    rig log. The measured force includes platen inertia and rig friction per ``effects``
    (default: the ``eucentre-sim`` magnitudes of ``rig_bridge``) and Gaussian sensor noise
    (seeded). ``friction_drift`` scales all friction by ``(1 + drift)^(cycle - 1)``. Returns the
    measurement columns plus the true bearing force ``Fx_true``."""
    from .element import Params, State, trial

    eff = effects if effects is not None else RigEffects(
        platen_mass=5000.0, friction_N=1500.0, friction_coeff=0.001, friction_vref=0.002,
        viscous=2000.0, noise_u=1e-6, noise_v=1e-4, noise_F=200.0, noise_W=1000.0)
    rng = np.random.default_rng(seed)
    t = np.asarray(protocol["t"], dtype=float)
    u = np.asarray(protocol["ux"], dtype=float)
    v = np.asarray(protocol["vx"], dtype=float)
    a = np.asarray(protocol["ax"], dtype=float)
    cyc = np.asarray(protocol.get("cycle", np.zeros(t.size)), dtype=int)
    n = t.size
    W = weight * (1.0 + W_ripple * np.sin(2 * math.pi * 0.37 * t))
    specs = {}
    F = np.zeros(n)
    st = State()
    p = Params(specimen, specimen.k_initial(weight))
    k = 1
    for i in range(n):
        k = max(int(cyc[i]), k)
        if friction_drift and k not in specs:
            d = specimen.to_dict()
            for ring in d["rings"]:
                fr = ring["friction"]
                key = "mu_max" if "mu_max" in fr else "mu"
                fr[key] = fr[key] * (1.0 + friction_drift) ** (k - 1)
            from .spec import BearingSpec

            sp = BearingSpec.from_dict(d)
            specs[k] = Params(sp, p.ke)
        pk = specs[k] if friction_drift else p
        res, st = trial(pk, st, float(u[i]), 0.0, float(v[i]), 0.0, float(W[i]))
        F[i] = res.Fx
    zeros = np.zeros(n)
    rx, _ = eff.force(v, zeros, a, zeros, W)
    meas = {
        "seq": np.arange(n),
        "t": t,
        "ux": u + eff.noise_u * rng.standard_normal(n),
        "uy": eff.noise_u * rng.standard_normal(n),
        "vx": v + eff.noise_v * rng.standard_normal(n),
        "vy": eff.noise_v * rng.standard_normal(n),
        "W": W + eff.noise_W * rng.standard_normal(n),
        "Fx": F + rx + eff.noise_F * rng.standard_normal(n),
        "Fy": eff.noise_F * rng.standard_normal(n),
        "temperature": np.full(n, 20.0),
        "status": np.zeros(n, dtype=int),
    }
    if path is not None:
        md: dict[str, dict[str, str]] = {
            "bearing": {"name": "model", "weight_N": repr(float(weight)),
                        "json": json.dumps((bearing_meta or specimen).to_dict())},
            "specimen": {"name": "synthetic", "json": json.dumps(specimen.to_dict()),
                         "friction_drift": repr(float(friction_drift))},
            "protocol": {"name": "synthetic-harmonic", "rate_Hz": repr(1.0 / float(t[1] - t[0])),
                         "n_steps": str(n), "duration_s": repr(float(t[-1]))},
        }
        if write_effects:
            md["rig_effects"] = eff.to_metadata()
        sp = {"seq": np.arange(n), "t": t, "ux": u, "uy": zeros, "W": W,
              "mode": np.array(["run"] * n), "cycle": cyc}
        write_rig_log(path, meas, setpoint=sp, metadata=md, finish=finish)
    meas["Fx_true"] = F
    return meas
