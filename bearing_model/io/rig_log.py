"""The rig-log format (``docs/rig-log-format.md``, format version 1): one MCAP file per rig run.

Everything the format consists of is defined here, for its writers and its readers alike:

- :data:`FORMAT_VERSION`, the four topics (:data:`SETPOINT_TOPIC`, :data:`MEASUREMENT_TOPIC`,
  :data:`PREDICTION_TOPIC`, :data:`EVENT_TOPIC`; a hybrid test adds :data:`HYBRID_TOPIC`) and
  their JSON schemas (:data:`SCHEMAS`);
- :class:`RigEffects`: the rig's own contributions to the measured force (metadata
  ``rig_effects``, and the ``effects`` of a ``rig_bridge`` rig description), with the formula;
- :class:`RigLogWriter`: the one writer core (mcap's lifecycle: start with the metadata,
  attachments, schemas and channels; one call per message; finish), used by
  ``rig_bridge.log.McapLogger`` (the run's writer process) and by :func:`write_rig_log`
  (whole arrays at once: synthetic logs, other rigs' data converted);
- the readers, all one linear pass, so a log whose recorder was killed (no summary/footer) is
  readable up to its last complete chunk: :func:`read_log` (raw messages as dicts, no schema
  check: tests), :func:`read_messages` (every message checked against its topic's schema, as
  typed records; the others skipped and counted by reason), :func:`log_arrays` (those as numpy
  arrays, for plots) and :func:`read_rig_log` -> :class:`RigLog` (checked numpy arrays for the
  calibration and ``vfs view``, with the skipped messages in ``RigLog.skipped``: every problem
  of the log as a whole is a one-line :class:`~bearing_model.errors.InputError` naming the file
  and the topic, field or row: missing topic, no usable measurement, truncated file, a file
  over ``MAX_LOG_BYTES``, inconsistent units, too little sliding). The topic-free parts (the
  pass over the file, the bounded JSON decode, the schema check and its rules per field type)
  are :mod:`bearing_model.io.rig_log_read`, re-exported here.

``mcap`` is imported only when a file is written or read. Units: SI throughout (m, m/s, m/s^2,
N, kg, s; temperature degC); the vertical load W is positive in compression; horizontal forces
are the bearing's resisting force.
"""

from __future__ import annotations

import json
import math
import os
import re
import struct
import time
from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Self

import numpy as np

from ..errors import InputError
from ..validate import number
from .rig_log_read import (
    MAX_DEPTH,
    MAX_INTEGER,
    MAX_LOG_BYTES,
    MAX_MAGNITUDE,
    MAX_MESSAGE_BYTES,
    MessageError,
    Scan,
    check_message,
    check_messages,
    fnum,
    json_meta,
    load_json,
    on_seq,
    scan,
    schema_units,
    skipped_text,
)

FORMAT_VERSION = "1"
#: Chunk size [bytes] of the writers (about 30-60 ms of data at 1 kHz).
DEFAULT_CHUNK_SIZE = 32 * 1024

SETPOINT_TOPIC = "/rig/setpoint"
MEASUREMENT_TOPIC = "/rig/measurement"
PREDICTION_TOPIC = "/twin/prediction"
EVENT_TOPIC = "/bridge/event"
TOPICS = (SETPOINT_TOPIC, MEASUREMENT_TOPIC, PREDICTION_TOPIC, EVENT_TOPIC)
#: A hybrid test's integrator state per step (docs/hybrid.md); its logs hold HYBRID_TOPICS.
HYBRID_TOPIC = "/hybrid/state"
HYBRID_TOPICS = (*TOPICS, HYBRID_TOPIC)


@dataclass
class Samples:
    """Equal-length sample arrays of a bearing test (SI): time ``t`` [s], slider displacement
    ``ux, uy`` [m] and velocity ``vx, vy`` [m/s], vertical load ``W`` [N] (compression
    positive), horizontal force ``Fx, Fy`` [N] (measured, or the bearing's own: the subclass
    says which); the nominal vertical load ``weight`` [N] and the protocol ``cycle`` number per
    sample when known. The one field list of :class:`RigLog` and
    ``bearing_model.calibration.Record``."""

    t: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    W: np.ndarray
    Fx: np.ndarray
    Fy: np.ndarray
    weight: float | None = None
    cycle: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.t.size)

    def speed(self) -> np.ndarray:
        """Sliding speed ``|v|`` [m/s]."""
        return np.hypot(self.vx, self.vy)


#: The per-sample arrays of :class:`Samples`, in order.
SAMPLE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Samples)
                                       if f.name not in ("weight", "cycle"))
#: Fields of ``/rig/measurement`` the calibration needs (the schema's required ones).
MEASUREMENT_FIELDS: tuple[str, ...] = ("seq", *SAMPLE_FIELDS)


# --------------------------------------------------------------------------------------------
def _num(unit: str, desc: str) -> dict[str, Any]:
    return {"type": "number", "unit": unit, "description": desc}


def _schema(title: str, properties: dict[str, Any], required: Iterable[str]) -> dict[str, Any]:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "type": "object", "properties": properties, "required": list(required)}


_SEQ = {"type": "integer", "description": "control tick number, 0-based, unwrapped"}
#: topic -> (schema name, JSON schema); schema encoding ``jsonschema``, message encoding ``json``.
SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    SETPOINT_TOPIC: ("vfs_rig.Setpoint", _schema("vfs_rig.Setpoint", {
        "seq": _SEQ, "t": _num("s", "protocol time"),
        "ux": _num("m", "commanded displacement x"),
        "uy": _num("m", "commanded displacement y"),
        "W": _num("N", "commanded vertical load, compression positive"),
        "mode": {"type": "string", "enum": ["run", "ramp_to_hold", "hold", "estop"]},
        "cycle": {"type": "integer", "description": "protocol cycle, 0 in ramps/rests"},
    }, ("seq", "t", "ux", "uy", "W", "mode", "cycle"))),
    MEASUREMENT_TOPIC: ("vfs_rig.Measurement", _schema("vfs_rig.Measurement", {
        "seq": _SEQ, "t": _num("s", "protocol time of the answered setpoint"),
        "ux": _num("m", "measured displacement x"), "uy": _num("m", "measured displacement y"),
        "vx": _num("m/s", "measured velocity x"), "vy": _num("m/s", "measured velocity y"),
        "W": _num("N", "measured vertical load, compression positive"),
        "Fx": _num("N", "measured horizontal force x (includes rig effects)"),
        "Fy": _num("N", "measured horizontal force y (includes rig effects)"),
        "temperature": _num("degC", "specimen temperature"),
        "status": {"type": "integer", "description": "rig status bits"},
        "rtt": _num("s", "setpoint-to-measurement round trip"),
        "t_rig": _num("s", "the rig's clock at the sample, since RUN (the sample time)"),
        "underruns": {"type": "integer",
                      "description": "cumulative ticks the rig had no setpoint for"},
    }, MEASUREMENT_FIELDS)),
    PREDICTION_TOPIC: ("vfs_rig.Prediction", _schema("vfs_rig.Prediction", {
        "seq": _SEQ,
        "Fx": _num("N", "predicted bearing force x"),
        "Fy": _num("N", "predicted bearing force y"),
        "N": _num("N", "predicted normal force"),
        "mu": {"type": "number", "unit": "1", "description": "mobilised friction coefficient"},
        "r": _num("m", "radial displacement"),
        "Fx_total": _num("N", "prediction plus rig effects x"),
        "Fy_total": _num("N", "prediction plus rig effects y"),
    }, ("seq", "Fx", "Fy", "N", "mu"))),
    EVENT_TOPIC: ("vfs_rig.Event", _schema("vfs_rig.Event", {
        "seq": {"type": "integer"}, "kind": {"type": "string"},
        "level": {"type": "string", "enum": ["info", "warning", "error"]},
        "message": {"type": "string"}, "data": {"type": "object"},
    }, ("seq", "kind", "level", "message"))),
    HYBRID_TOPIC: ("vfs_rig.HybridState", _schema("vfs_rig.HybridState", {
        "seq": _SEQ, "t": _num("s", "the record's time of this step (rig time / time scale)"),
        "ag": _num("m/s^2", "ground acceleration x"),
        "u_floors": {"type": "array", "items": {"type": "number"}, "unit": "m", "description":
                     "displacements relative to the ground, levels 0 (isolation slab) .. roof"},
        "ux_target": _num("m", "the integrator's isolator displacement of this step"),
        "ux_command": _num("m", "the setpoint the rig played at this tick"),
        "ux_measured": _num("m", "measured platen displacement"),
        "Fx_measured": _num("N", "measured force less the rig's known effects (one bearing)"),
        "Fx_used": _num("N", "the bearing force entering the integrator (after compensation)"),
        "Fx_predicted": _num("N", "the twin's force at the measured kinematics"),
        "divergence": _num("N", "running mean of |Fx_measured - Fx_predicted|"),
        **{k: _num("J", f"energy {k[2:]} (docs/hybrid.md)") for k in (
            "E_input", "E_kinetic", "E_damping", "E_strain", "E_bearing", "E_residual",
            "E_error")},
    }, ("seq", "t", "ag", "ux_target", "ux_command", "Fx_measured", "Fx_used"))),
}
#: SI unit of each measured sample field, as the measurement schema declares it.
_SI_UNITS = {k: SCHEMAS[MEASUREMENT_TOPIC][1]["properties"][k]["unit"] for k in SAMPLE_FIELDS}


# --------------------------------------------------------------------------------------------
RIG_FRICTION_FORMULA = (
    "F_rig = (rig_friction_N + rig_friction_coeff*W) * tanh(|v|/rig_friction_vref_m_s) * v/|v|"
    " + rig_viscous_Ns_per_m * v; F_measured = F_bearing + platen_mass_kg * a + F_rig"
)
#: Short names of the fields in the calibration's former ``RigEffects`` (``platen_mass``, ...):
#: still readable as attributes, and the names of the removed effects in a calibrated bearing
#: file (``calibration.source.compensation.effects``, a format kept as it was).
SHORT_NAMES = {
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


@dataclass(frozen=True)
class RigEffects:
    """The rig's own contributions to the measured horizontal force, and its sensor noise: the
    ``rig_effects`` metadata of a log and the ``effects`` of a rig description, whose keys are
    these field names (:data:`RIG_FRICTION_FORMULA`)::

        F_rig = (F0 + c_W W) tanh(|v| / v_ref) v/|v| + c_v v
        F_measured = F_bearing + m_p a + F_rig

    ``platen_mass_kg`` m_p [kg], ``rig_friction_N`` F0 [N], ``rig_friction_coeff`` c_W [-],
    ``rig_friction_vref_m_s`` v_ref [m/s], ``rig_viscous_Ns_per_m`` c_v [N s/m]; sensor noise
    standard deviations ``noise_u_m`` [m], ``noise_v_m_s`` [m/s], ``noise_F_N`` [N],
    ``noise_W_N`` [N]. ``v`` is the platen velocity [m/s], ``a`` its acceleration [m/s^2], ``W``
    the vertical load [N], compression positive (a tensile W adds no rig friction).

    The defaults are *no rig at all* (every effect 0, ``v_ref`` 1 mm/s): what a key missing from
    a log's ``rig_effects`` means. A rig description's missing keys mean
    :data:`EUCENTRE_SIM_EFFECTS` instead (``rig_bridge.rig``).
    """

    platen_mass_kg: float = 0.0
    rig_friction_N: float = 0.0
    rig_friction_coeff: float = 0.0
    rig_friction_vref_m_s: float = 1e-3
    rig_viscous_Ns_per_m: float = 0.0
    noise_u_m: float = 0.0
    noise_v_m_s: float = 0.0
    noise_F_N: float = 0.0
    noise_W_N: float = 0.0

    def __getattr__(self, name: str) -> float:
        """The :data:`SHORT_NAMES` (``platen_mass``, ...) as read-only aliases for old code."""
        try:
            return float(object.__getattribute__(self, SHORT_NAMES[name]))
        except KeyError:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}"
                                 ) from None

    @classmethod
    def from_metadata(cls, md: Mapping[str, str], where: str = "rig_effects") -> RigEffects:
        """From a ``rig_effects`` metadata record (string values; missing keys: the defaults);
        :class:`InputError` naming ``where.key`` for a value that is not a finite number >= 0
        (``rig_friction_vref_m_s`` > 0)."""
        kw: dict[str, float] = {}
        for f in fields(cls):
            if f.name not in md:
                continue
            key = f"{where}.{f.name}"
            try:
                val = float(md[f.name])
            except (TypeError, ValueError):
                raise InputError(f"not a number: {md[f.name]!r}", field=key) from None
            positive = f.name == "rig_friction_vref_m_s"
            kw[f.name] = number(val, key, gt=0.0 if positive else None,
                                ge=None if positive else 0.0)
        return cls(**kw)

    def to_metadata(self) -> dict[str, str]:
        """The ``rig_effects`` metadata record: every field (floats in ``repr``) and ``formula``."""
        md = {f.name: repr(float(getattr(self, f.name))) for f in fields(self)}
        md["formula"] = RIG_FRICTION_FORMULA
        return md

    @property
    def any(self) -> bool:
        """True if the rig adds anything to the measured force (noise aside)."""
        return bool(self.platen_mass_kg or self.rig_friction_N or self.rig_friction_coeff
                    or self.rig_viscous_Ns_per_m)

    def force(self, vx: float, vy: float, ax: float, ay: float, W: float) -> tuple[float, float]:
        """Rig contribution ``m_p a + F_rig`` ``(Fx, Fy)`` [N] for one sample (plain floats, for
        the control loop and the simulated rig)."""
        fx = self.platen_mass_kg * ax + self.rig_viscous_Ns_per_m * vx
        fy = self.platen_mass_kg * ay + self.rig_viscous_Ns_per_m * vy
        speed = math.hypot(vx, vy)
        if speed > 0.0:
            f0 = (self.rig_friction_N + self.rig_friction_coeff * max(W, 0.0)) * math.tanh(
                speed / self.rig_friction_vref_m_s
            )
            fx += f0 * vx / speed
            fy += f0 * vy / speed
        return fx, fy

    def force_array(
        self, vx: np.ndarray, vy: np.ndarray, ax: np.ndarray, ay: np.ndarray, W: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`force` vectorised over arrays of samples."""
        speed = np.hypot(vx, vy)
        fr = (self.rig_friction_N + self.rig_friction_coeff * np.maximum(W, 0.0)) * np.tanh(
            speed / self.rig_friction_vref_m_s)
        with np.errstate(invalid="ignore", divide="ignore"):
            dx = np.where(speed > 0, vx / speed, 0.0)
            dy = np.where(speed > 0, vy / speed, 0.0)
        fx = self.platen_mass_kg * ax + fr * dx + self.rig_viscous_Ns_per_m * vx
        fy = self.platen_mass_kg * ay + fr * dy + self.rig_viscous_Ns_per_m * vy
        return fx, fy


#: The ``eucentre-sim`` rig's effects (plausible magnitudes, not a lab's data): the default of a
#: rig description and of the synthetic logs.
EUCENTRE_SIM_EFFECTS = RigEffects(
    platen_mass_kg=5000.0, rig_friction_N=1500.0, rig_friction_coeff=0.001,
    rig_friction_vref_m_s=0.002, rig_viscous_Ns_per_m=2000.0, noise_u_m=1e-6, noise_v_m_s=1e-4,
    noise_F_N=200.0, noise_W_N=1000.0)


# --------------------------------------------------------------------------------------------
def metadata_strings(data: Mapping[str, Any]) -> dict[str, str]:
    """A metadata record as the format stores it: strings as they are, floats in ``repr``,
    integers in decimal, anything else as JSON."""
    out: dict[str, str] = {}
    for k, v in data.items():
        if isinstance(v, np.generic):
            v = v.item()
        out[str(k)] = (v if isinstance(v, str) else repr(v) if isinstance(v, float)
                       else json.dumps(v))
    return out


class RigLogWriter:
    """The writer core of the format, in mcap's own lifecycle: :meth:`start` (header, metadata,
    attachments, then one ``jsonschema`` schema and one ``json`` channel per topic),
    :meth:`write` per message, :meth:`finish` (indexes, summary, footer; a file never finished
    is what a kill leaves). Uncompressed chunks of ``chunk_size`` bytes; times are integer
    nanoseconds since the Unix epoch. One thread writes (``McapLogger`` owns one in its writer
    thread)."""

    def __init__(self, stream: Any, *, library: str, chunk_size: int = DEFAULT_CHUNK_SIZE
                 ) -> None:
        from mcap.writer import CompressionType, Writer

        self._w = Writer(stream, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._library = library
        self._channels: dict[str, int] = {}
        self._dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode

    def start(self, metadata: Mapping[str, Mapping[str, Any]] | None = None,
              attachments: Iterable[tuple[str, str, bytes]] = (), *,
              topics: Iterable[str] = TOPICS, time_ns: int | None = None) -> None:
        """Header; the metadata records (``vfs_rig_log`` first, its ``format_version`` added
        when missing); the attachments ``(name, media type, data)`` stamped ``time_ns``
        (default now); a schema and a channel for each of ``topics``."""
        self._w.start(profile="", library=self._library)
        md = {name: dict(data) for name, data in (metadata or {}).items()}
        info = md.pop("vfs_rig_log", {})
        info.setdefault("format_version", FORMAT_VERSION)
        for name, data in {"vfs_rig_log": info, **md}.items():
            self.add_metadata(name, data)
        now = time.time_ns() if time_ns is None else int(time_ns)
        for name, media, blob in attachments:
            self._w.add_attachment(create_time=now, log_time=now, name=name, media_type=media,
                                   data=blob)
        want = set(topics)
        unknown = want - set(SCHEMAS)
        if unknown:
            raise ValueError(f"unknown rig-log topic(s): {', '.join(sorted(unknown))}")
        for topic, (title, schema) in SCHEMAS.items():
            if topic in want:
                sid = self._w.register_schema(title, "jsonschema", json.dumps(schema).encode())
                self._channels[topic] = self._w.register_channel(topic, "json", sid)

    def add_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """One metadata record (values stored by :func:`metadata_strings`)."""
        self._w.add_metadata(name, metadata_strings(data))

    def write(self, topic: str, msg: Mapping[str, Any], log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """One message on ``topic``: compact JSON (non-finite floats as ``null``),
        ``publish_time`` (default ``log_time``), ``sequence = seq mod 2^32``."""
        channel = self._channels.get(topic)
        if channel is None:
            raise ValueError(f"topic {topic!r} has no channel in this log")
        try:
            data = self._dumps(msg)
        except ValueError:  # NaN/inf: logged as null
            data = self._dumps({k: (None if isinstance(v, float) and not math.isfinite(v)
                                    else v) for k, v in msg.items()})
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._w.add_message(channel, log_time=log_time_ns, data=data.encode(),
                            publish_time=pub, sequence=int(msg.get("seq", 0)) % (1 << 32))

    def finish(self) -> None:
        self._w.finish()


def write_rig_log(
    path: str | os.PathLike[str],
    measurement: Mapping[str, np.ndarray],
    *,
    setpoint: Mapping[str, np.ndarray] | None = None,
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    topics: Iterable[str] | None = None,
    finish: bool = True,
    start_time_ns: int = 1_700_000_000_000_000_000,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> None:
    """Write a rig log from arrays through :class:`RigLogWriter`. ``measurement`` holds
    equal-length arrays keyed by field name (``seq`` and ``t`` [s] at least, ``t_rig`` [s]
    optional); ``setpoint`` likewise (``mode`` optional, written ``"run"``: these are the
    setpoints of a run; ``cycle`` optional, written 0, unknown, so that every setpoint written
    has its schema's required fields). Setpoint ``i`` is stamped
    ``start_time_ns + t_i``; its measurement is published at the same time (the rig's sample
    time) and logged 0.5 ms later (the receive time). ``topics`` limits the topics written
    (default measurement and setpoint; fewer to make bad logs in tests); ``finish=False`` leaves
    the file without summary and footer, as after a kill."""
    want = set(topics) if topics is not None else {MEASUREMENT_TOPIC, SETPOINT_TOPIC}
    md: dict[str, Mapping[str, str]] = {
        "vfs_rig_log": {"format_version": FORMAT_VERSION, "producer": "bearing_model.io.rig_log",
                        "start_time_ns": str(start_time_ns), "chunk_size": str(chunk_size)}}
    md.update(metadata or {})
    t = np.asarray(measurement["t"], dtype=float)
    stamps = (start_time_ns + np.round(t * 1e9).astype(np.int64)).tolist()
    meas = {k: np.asarray(v).tolist() for k, v in measurement.items()}
    sp = {k: np.asarray(v).tolist() for k, v in (setpoint or {}).items()}
    if sp:
        sp.setdefault("mode", ["run"] * len(stamps))
        sp.setdefault("cycle", [0] * len(stamps))
    with open(path, "wb") as fh:
        w = RigLogWriter(fh, library="vfs-twin bearing_model.io.rig_log", chunk_size=chunk_size)
        w.start(md, topics=want, time_ns=start_time_ns)
        for i, ts in enumerate(stamps):
            if sp and SETPOINT_TOPIC in want:
                w.write(SETPOINT_TOPIC, {k: v[i] for k, v in sp.items()}, ts)
            if MEASUREMENT_TOPIC in want:
                w.write(MEASUREMENT_TOPIC, {k: v[i] for k, v in meas.items()}, ts + 500_000, ts)
        if finish:
            w.finish()
        # else: as after a kill, the chunk in progress, summary and footer are never written


# --------------------------------------------------------------------------------------------
def read_messages(s: Scan) -> tuple[dict[str, list[dict[str, Any]]], dict[str, dict[str, int]]]:
    """Every message of the rig-log topics (:data:`SCHEMAS`) in the pass ``s``, checked against
    its topic's schema (:func:`~.rig_log_read.check_messages`): the typed records by topic
    (``null`` numbers NaN, integers int), and the count of the others ``{topic: {reason: n}}``
    (topics with none skipped left out). Messages of other topics are not read."""
    good: dict[str, list[dict[str, Any]]] = {}
    skipped: dict[str, dict[str, int]] = {}
    for topic, blobs in s.by_topic().items():
        if topic in SCHEMAS:
            good[topic], bad = check_messages(blobs, SCHEMAS[topic][1])
            if bad:
                skipped[topic] = dict(bad)
    return good, skipped


def read_log(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a rig log as it is, in one linear pass (works on killed, footer-less files).

    Returns ``{"messages": {topic: [dict, ...]}, "log_times": {topic: [ns, ...]},
    "publish_times": {topic: [ns, ...]}, "metadata": {name: {k: v}}, "attachments":
    {name: bytes}, "complete": bool, "error": str | None}``; stops at the first truncated or
    corrupt record, or message that is not bounded JSON (:func:`~.rig_log_read.load_json`);
    the messages are not checked against their schemas (:func:`read_messages` does)."""
    s = scan(path, (Exception,))
    err = None if s.error is None else f"{type(s.error).__name__}: {s.error}"
    msgs: dict[str, list[dict[str, Any]]] = defaultdict(list)
    times: dict[str, list[int]] = defaultdict(list)
    pubs: dict[str, list[int]] = defaultdict(list)
    for topic, t_ns, data, pub_ns in s.messages:
        try:
            msg = load_json(data)
        except MessageError as exc:  # a corrupt message ends the readable part
            err = f"{type(exc).__name__}: {exc}"
            break
        msgs[topic].append(msg)
        times[topic].append(t_ns)
        pubs[topic].append(pub_ns)
    return {"messages": dict(msgs), "log_times": dict(times), "publish_times": dict(pubs),
            "metadata": s.metadata, "attachments": s.attachments, "complete": s.complete,
            "error": err}


def log_arrays(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Measurements and predictions of a rig log as numpy arrays aligned on ``seq`` (for plots):
    ``seq, t, ux, uy, vx, vy, W, Fx, Fy`` (measured), ``t_rig`` (the rig's clock; ``t`` in a log
    without it), ``underruns`` (0 in a log without it), ``Fx_pred, Fy_pred, Fx_pred_total,
    Fy_pred_total, mu_pred`` (NaN where a prediction is missing), plus ``cycle`` from the
    setpoints (0 where unknown), ``complete`` and ``skipped`` (the messages that did not match
    their schema, by topic and reason: :func:`read_messages`)."""
    s = scan(path, (Exception,))
    msgs, skipped = read_messages(s)
    meas = msgs.get(MEASUREMENT_TOPIC, [])
    pred = {p["seq"]: p for p in msgs.get(PREDICTION_TOPIC, [])}
    cyc = {m["seq"]: m["cycle"] for m in msgs.get(SETPOINT_TOPIC, [])}
    arr: dict[str, Any] = {}
    for k in MEASUREMENT_FIELDS:
        arr[k] = np.array([m[k] for m in meas], dtype=float)
    arr["t_rig"] = np.array([m.get("t_rig", m["t"]) for m in meas], dtype=float)
    arr["underruns"] = np.array([m.get("underruns", 0) for m in meas], dtype=int)
    nan = float("nan")
    for k, src in (("Fx_pred", "Fx"), ("Fy_pred", "Fy"), ("Fx_pred_total", "Fx_total"),
                   ("Fy_pred_total", "Fy_total"), ("mu_pred", "mu")):
        arr[k] = np.array([pred.get(m["seq"], {}).get(src, nan) for m in meas], dtype=float)
    arr["cycle"] = np.array([cyc.get(m["seq"], 0) for m in meas], dtype=int)
    arr["seq"] = arr["seq"].astype(int)
    arr["complete"] = s.complete
    arr["skipped"] = skipped
    return arr


@dataclass(kw_only=True)
class RigLog(Samples):
    """A rig log as numpy arrays (one entry per received measurement, sorted by ``seq``).

    :class:`Samples` with ``Fx, Fy`` [N] the *measured* actuator forces (rig effects included).
    ``extra`` holds the other numeric measurement fields (``temperature``, ``status``, ...),
    ``prediction`` the twin's fields aligned on ``seq`` (NaN where missing), ``events`` the
    bridge's events; ``metadata`` maps record name to its string map;
    ``bearing``/``protocol``/``specimen`` are the parsed JSON descriptions (or None);
    ``rig_effects`` is None when the log does not say how to compensate; ``weight`` [N] is
    ``bearing.weight_N``; ``truncated`` that the file had no footer; ``skipped`` counts the
    messages that did not match their topic's schema, ``{topic: {reason: n}}``
    (:func:`read_messages`).

    ``t`` [s] is the sample time: the rig's clock ``t_rig`` when the log has it (every log
    ``rig_bridge`` writes), else the protocol time ``t`` (older logs, other rigs' data);
    ``time_field`` says which. The protocol time is in ``extra["t_protocol"]``.
    """

    path: str
    seq: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    prediction: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    rig_effects: RigEffects | None = None
    bearing: dict[str, Any] | None = None
    protocol: dict[str, Any] | None = None
    specimen: dict[str, Any] | None = None
    truncated: bool = False
    time_field: str = "t"
    skipped: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def n_skipped(self) -> int:
        """The number of messages skipped (:attr:`skipped`)."""
        return sum(sum(r.values()) for r in self.skipped.values())

    def skipped_text(self) -> str:
        """One line for :attr:`skipped` (``""`` for none)."""
        return skipped_text(self.skipped)

    @property
    def dt(self) -> float:
        """Median sample interval [s]."""
        return float(np.median(np.diff(self.t))) if self.n > 1 else float("nan")

    def check_sliding(self, min_travel: float = 0.01, min_samples: int = 200,
                      v_min: float = 1e-3) -> None:
        """Raise :class:`InputError` if the platen hardly slid (total travel below ``min_travel``
        [m] or fewer than ``min_samples`` samples faster than ``v_min`` [m/s])."""
        travel = float(np.sum(np.hypot(np.diff(self.ux), np.diff(self.uy)))) if self.n > 1 else 0.0
        moving = int(np.count_nonzero(self.speed() > v_min))
        peak = float(np.max(np.hypot(self.ux, self.uy))) if self.n else 0.0
        if travel < min_travel or moving < min_samples or peak < 0.5 * min_travel:
            raise InputError(
                f"{self.path}: too little sliding to calibrate (peak |u| {peak * 1e3:.2f} mm, "
                f"travel {travel * 1e3:.1f} mm, {moving} samples faster than {v_min * 1e3:g} mm/s;"
                f" need travel >= {min_travel * 1e3:g} mm and >= {min_samples} moving samples)"
            )

    @classmethod
    def read(cls, path: str | os.PathLike[str], *, allow_truncated: bool = False,
             check_units: bool = True) -> Self:
        """:func:`read_rig_log` into this class (subclasses get themselves)."""
        from mcap.exceptions import McapError

        p = Path(path)
        if not p.is_file():
            raise InputError(f"log file not found: {p}")
        s = scan(p, (McapError, EOFError, ValueError, OSError, struct.error))
        if s.error is not None and not s.channels and not s.metadata:
            raise InputError(f"{p}: not a readable MCAP file ({type(s.error).__name__}: "
                             f"{s.error})".splitlines()[0])
        msgs, skipped = read_messages(s)
        n_meas = len(msgs.get(MEASUREMENT_TOPIC, ()))
        if not s.complete:
            if not s.channels and not s.metadata:
                raise InputError(f"{p}: not an MCAP file or empty")
            if not allow_truncated:
                why = f", {type(s.error).__name__}" if s.error is not None else ""
                raise InputError(
                    f"{p}: truncated MCAP (no footer{why}; recorder killed?): {n_meas} "
                    "measurements recoverable; pass --allow-truncated to use them")
        topics = sorted({c.topic for c in s.channels.values()})
        if MEASUREMENT_TOPIC not in topics:
            raise InputError(
                f"{p}: missing topic '{MEASUREMENT_TOPIC}' (topics: {', '.join(topics) or 'none'})"
            )
        if n_meas == 0 and MEASUREMENT_TOPIC in skipped:
            bad = skipped[MEASUREMENT_TOPIC]
            named = re.search(r"'(\w+)'", max(bad, key=bad.__getitem__))  # the field, if any
            raise InputError(f"{p}: no usable '{MEASUREMENT_TOPIC}' message: "
                             + skipped_text({MEASUREMENT_TOPIC: bad}),
                             field=named.group(1) if named else None)
        if n_meas == 0:
            raise InputError(f"{p}: topic '{MEASUREMENT_TOPIC}' has no messages")
        ver = s.metadata.get("vfs_rig_log", {}).get("format_version")
        if ver is not None and ver.split(".")[0] != FORMAT_VERSION:
            raise InputError(f"{p}: unsupported rig-log format_version {ver!r} (this reader: "
                             f"{FORMAT_VERSION})", field="vfs_rig_log.format_version")
        if check_units:  # unit declarations in the measurement schema, if the writer added any
            for ch in s.channels.values():
                if ch.topic == MEASUREMENT_TOPIC and ch.schema_id in s.schemas:
                    for k, u in schema_units(s.schemas[ch.schema_id].data).items():
                        want = _SI_UNITS.get(k)
                        if want and u.replace(" ", "") != want:
                            raise InputError(f"{p}: inconsistent units: {MEASUREMENT_TOPIC} "
                                             f"declares '{k}' in {u!r}, expected {want!r} (SI)",
                                             field=k)
        log = cls._from_messages(p, msgs, s.metadata, truncated=not s.complete)
        log.skipped = skipped
        if check_units:
            check_log_units(log)
        return log

    @classmethod
    def _from_messages(cls, p: Path, msgs: Mapping[str, list[dict[str, Any]]],
                       metadata: dict[str, dict[str, str]], truncated: bool) -> Self:
        meas = _columns(msgs[MEASUREMENT_TOPIC], MEASUREMENT_TOPIC)
        seq = np.asarray(meas["seq"], dtype=np.int64)
        order = np.argsort(seq, kind="stable")
        seq = seq[order]
        keep = np.concatenate(([True], np.diff(seq) > 0))  # drop duplicate seq
        order = order[keep]
        seq = seq[keep]
        arr = {k: np.asarray(v, dtype=float)[order] for k, v in meas.items() if k != "seq"}
        time_field = "t"
        if "t_rig" in arr:  # the rig's clock is the sample time; keep the protocol time
            arr["t_protocol"] = arr["t"]
            arr["t"] = arr.pop("t_rig")
            time_field = "t_rig"
        for k in SAMPLE_FIELDS:  # required by the schema: in every checked message
            bad = ~np.isfinite(arr[k])
            if bad.any():
                i = int(np.nonzero(bad)[0][0])
                raise InputError(f"{p}: {MEASUREMENT_TOPIC} value is {arr[k][i]}",
                                 row=int(seq[i]), field=time_field if k == "t" else k)
        t = arr["t"]
        if t.size > 1 and not np.all(np.diff(t) > 0):
            i = int(np.nonzero(~(np.diff(t) > 0))[0][0])
            raise InputError(f"{p}: {MEASUREMENT_TOPIC} time does not increase with seq",
                             row=int(seq[i + 1]), field=time_field)
        log = cls(path=str(p), seq=seq, **{k: arr[k] for k in SAMPLE_FIELDS},  # type: ignore[arg-type]
                  extra={k: v for k, v in arr.items() if k not in MEASUREMENT_FIELDS},
                  metadata=metadata, truncated=truncated, time_field=time_field)
        if msgs.get(SETPOINT_TOPIC):  # setpoint cycle numbers, by seq
            sp = msgs[SETPOINT_TOPIC]
            log.cycle = on_seq([m["seq"] for m in sp], [m["cycle"] for m in sp], seq)
        if msgs.get(PREDICTION_TOPIC):
            pr = msgs[PREDICTION_TOPIC]
            pseq = [m["seq"] for m in pr]
            log.prediction = {k: on_seq(pseq, v, seq) for k, v in
                              _columns(pr, PREDICTION_TOPIC).items() if k != "seq"}
        log.events = list(msgs.get(EVENT_TOPIC, ()))
        if "rig_effects" in metadata:
            log.rig_effects = RigEffects.from_metadata(metadata["rig_effects"])
        log.bearing = json_meta(metadata.get("bearing"), str(p), "bearing")
        log.protocol = json_meta(metadata.get("protocol"), str(p), "protocol")
        log.specimen = json_meta(metadata.get("specimen"), str(p), "specimen")
        log.weight = fnum(metadata.get("bearing", {}), "weight_N")
        return log




def read_rig_log(
    path: str | os.PathLike[str],
    *,
    allow_truncated: bool = False,
    check_units: bool = True,
) -> RigLog:
    """Read a rig MCAP log into a :class:`RigLog`: ``/rig/measurement`` (required),
    ``/rig/setpoint`` (cycle numbers), ``/twin/prediction`` and ``/bridge/event`` (optional)
    and the metadata records (``vfs_rig_log``, ``rig_limits``, ``rig_effects``, ``bearing``,
    ``protocol``, ``specimen``, ``summary``). Every message is checked against its topic's
    schema (:func:`read_messages`); one that does not match is skipped and counted in
    ``RigLog.skipped``. Raises :class:`InputError` (one line) for a missing file, a file over
    ``MAX_LOG_BYTES`` or not MCAP, a missing topic, no usable measurement, a non-finite value
    in a measured sample field, time not increasing with ``seq``, a truncated file (unless
    ``allow_truncated``: then the messages up to the last complete chunk are used), an
    unsupported format version, and inconsistent units (:func:`check_log_units`, unless
    ``check_units`` is false)."""
    return RigLog.read(path, allow_truncated=allow_truncated, check_units=check_units)


def _columns(msgs: list[dict[str, Any]], topic: str) -> dict[str, list[Any]]:
    """The numeric columns of checked messages: the schema's number and integer fields in any
    of them (NaN where a message lacks one), and the other fields of the first message whose
    every value is a finite number or null (a field the schema does not know is unchecked)."""
    props = SCHEMAS[topic][1]["properties"]
    keys = [k for k, v in props.items() if v.get("type") in ("number", "integer")
            and any(k in m for m in msgs)]
    for k in msgs[0] if msgs else ():
        if k not in props and all(_finite(m.get(k)) for m in msgs):
            keys.append(k)
    return {k: [m.get(k, math.nan) for m in msgs] for k in keys}


def _finite(v: Any) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)
                         and abs(v) <= MAX_MAGNITUDE)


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


__all__ = [
    "DEFAULT_CHUNK_SIZE", "EUCENTRE_SIM_EFFECTS", "EVENT_TOPIC", "FORMAT_VERSION",
    "MEASUREMENT_FIELDS", "MEASUREMENT_TOPIC", "PREDICTION_TOPIC", "RIG_FRICTION_FORMULA",
    "HYBRID_TOPIC", "HYBRID_TOPICS", "MAX_DEPTH", "MAX_INTEGER", "MAX_LOG_BYTES",
    "MAX_MAGNITUDE", "MAX_MESSAGE_BYTES", "MessageError", "RigEffects", "RigLog", "RigLogWriter",
    "SAMPLE_FIELDS", "SCHEMAS", "SETPOINT_TOPIC", "SHORT_NAMES", "Samples", "TOPICS",
    "check_log_units", "check_message", "check_messages", "load_json", "log_arrays",
    "metadata_strings", "read_log", "read_messages", "read_rig_log", "skipped_text",
    "write_rig_log",
]
