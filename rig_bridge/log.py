"""MCAP logging of a rig run from a dedicated writer thread (format: docs/rig-log-format.md).

The control loop only puts ``(topic, log_time_ns, dict)`` on a queue; the writer thread encodes
JSON and writes chunks (a chunk flush can stall several ms, which must not hit the loop). The file
is opened unbuffered, so each completed chunk is in the file at once: after a kill everything up
to the last chunk is recoverable with :func:`read_log`.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

FORMAT_VERSION = "1"
DEFAULT_CHUNK_SIZE = 32 * 1024

SETPOINT_TOPIC = "/rig/setpoint"
MEASUREMENT_TOPIC = "/rig/measurement"
PREDICTION_TOPIC = "/twin/prediction"
EVENT_TOPIC = "/bridge/event"


def _num(unit: str, desc: str) -> dict[str, Any]:
    return {"type": "number", "unit": unit, "description": desc}


_SEQ = {"type": "integer", "description": "control tick number, 0-based, unwrapped"}
SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    SETPOINT_TOPIC: ("vfs_rig.Setpoint", {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "vfs_rig.Setpoint", "type": "object",
        "properties": {
            "seq": _SEQ, "t": _num("s", "protocol time"),
            "ux": _num("m", "commanded displacement x"),
            "uy": _num("m", "commanded displacement y"),
            "W": _num("N", "commanded vertical load, compression positive"),
            "mode": {"type": "string", "enum": ["run", "ramp_to_hold", "hold", "estop"]},
            "cycle": {"type": "integer", "description": "protocol cycle, 0 in ramps/rests"},
        },
        "required": ["seq", "t", "ux", "uy", "W", "mode", "cycle"],
    }),
    MEASUREMENT_TOPIC: ("vfs_rig.Measurement", {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "vfs_rig.Measurement", "type": "object",
        "properties": {
            "seq": _SEQ, "t": _num("s", "protocol time of the answered setpoint"),
            "ux": _num("m", "measured displacement x"), "uy": _num("m", "measured displacement y"),
            "vx": _num("m/s", "measured velocity x"), "vy": _num("m/s", "measured velocity y"),
            "W": _num("N", "measured vertical load, compression positive"),
            "Fx": _num("N", "measured horizontal force x (includes rig effects)"),
            "Fy": _num("N", "measured horizontal force y (includes rig effects)"),
            "temperature": _num("degC", "specimen temperature"),
            "status": {"type": "integer", "description": "rig status bits"},
            "rtt": _num("s", "setpoint-to-measurement round trip"),
        },
        "required": ["seq", "t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy"],
    }),
    PREDICTION_TOPIC: ("vfs_rig.Prediction", {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "vfs_rig.Prediction", "type": "object",
        "properties": {
            "seq": _SEQ,
            "Fx": _num("N", "predicted bearing force x"),
            "Fy": _num("N", "predicted bearing force y"),
            "N": _num("N", "predicted normal force"),
            "mu": {"type": "number", "unit": "1", "description": "mobilised friction coefficient"},
            "r": _num("m", "radial displacement"),
            "Fx_total": _num("N", "prediction plus rig effects x"),
            "Fy_total": _num("N", "prediction plus rig effects y"),
        },
        "required": ["seq", "Fx", "Fy", "N", "mu"],
    }),
    EVENT_TOPIC: ("vfs_rig.Event", {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "vfs_rig.Event", "type": "object",
        "properties": {
            "seq": {"type": "integer"}, "kind": {"type": "string"},
            "level": {"type": "string", "enum": ["info", "warning", "error"]},
            "message": {"type": "string"}, "data": {"type": "object"},
        },
        "required": ["seq", "kind", "level", "message"],
    }),
}


class _FlushingFile:
    """Binary file whose every write reaches the OS at once (so a SIGKILL loses nothing that
    the writer has written; the mcap Writer would wrap a raw file in its own buffer)."""

    def __init__(self, path: Path) -> None:
        self._f = open(path, "wb")  # noqa: SIM115

    def write(self, data: bytes) -> int:
        n = self._f.write(data)
        self._f.flush()
        return n

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def _strmap(d: dict[str, Any]) -> dict[str, str]:
    return {str(k): (v if isinstance(v, str) else repr(v) if isinstance(v, float)
                     else json.dumps(v)) for k, v in d.items()}


class McapLogger:
    """Queue-fed MCAP writer thread. ``log()`` is cheap and thread-safe; ``finish()`` writes the
    summary (call it in a ``finally``)."""

    def __init__(self, path: str | Path, metadata: dict[str, dict[str, Any]] | None = None,
                 attachments: list[tuple[str, str, bytes]] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, realtime_priority: int = 0) -> None:
        self.path = Path(path)
        self.chunk_size = chunk_size
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._t0_ns = time.time_ns()
        self._pc0_ns = time.perf_counter_ns()
        self.n_written = 0
        self.error: BaseException | None = None
        self._finished = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = _FlushingFile(self.path)
        self._meta = dict(metadata or {})
        self._attach = list(attachments or [])
        self._rt = realtime_priority
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    # -- producer side -------------------------------------------------------------------------
    def now_ns(self) -> int:
        """Log clock: Unix epoch ns at start plus the monotonic perf_counter delta."""
        return self._t0_ns + (time.perf_counter_ns() - self._pc0_ns)

    def perf_to_ns(self, perf_s: float) -> int:
        return self._t0_ns + int(perf_s * 1e9) - self._pc0_ns

    def log(self, topic: str, msg: dict[str, Any], log_time_ns: int | None = None) -> None:
        self._q.put((topic, self.now_ns() if log_time_ns is None else log_time_ns, msg))

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        self._q.put(("__metadata__", 0, (name, data)))

    def backlog(self) -> int:
        return self._q.qsize()

    def finish(self, summary: dict[str, Any] | None = None, timeout: float = 30.0) -> None:
        """Write remaining messages, the optional ``summary`` metadata, indexes and footer."""
        if self._finished:
            return
        self._finished = True
        if summary is not None:
            self.add_metadata("summary", summary)
        self._q.put(None)
        self._thread.join(timeout)

    # -- writer thread -------------------------------------------------------------------------
    def _run(self) -> None:
        w = None
        if self._rt > 0:  # avoid priority inversion on the GIL with a real-time control thread
            import os

            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self._rt))
            except (AttributeError, OSError):
                pass
        try:
            w = Writer(self._fh, chunk_size=self.chunk_size, compression=CompressionType.NONE)
            w.start(profile="", library="vfs-twin rig_bridge")
            for name, data in self._meta.items():
                w.add_metadata(name, _strmap(data))
            for name, media, data in self._attach:
                now = self.now_ns()
                w.add_attachment(create_time=now, log_time=now, name=name, media_type=media,
                                 data=data)
            channels: dict[str, int] = {}
            for topic, (sname, schema) in SCHEMAS.items():
                sid = w.register_schema(sname, "jsonschema", json.dumps(schema).encode())
                channels[topic] = w.register_channel(topic, "json", sid)
            dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
            while True:
                item = self._q.get()
                if item is None:
                    break
                topic, t_ns, msg = item
                if topic == "__metadata__":
                    w.add_metadata(msg[0], _strmap(msg[1]))
                    continue
                try:
                    data = dumps(msg).encode()
                except ValueError:  # NaN/inf: log as null
                    data = json.dumps({k: (v if not isinstance(v, float) or v == v and abs(v)
                                           != float("inf") else None) for k, v in msg.items()},
                                      separators=(",", ":")).encode()
                w.add_message(channels[topic], log_time=t_ns, data=data, publish_time=t_ns,
                              sequence=int(msg.get("seq", 0)) % (1 << 32))
                self.n_written += 1
            w.finish()
        except BaseException as exc:  # keep the loop alive; report at finish
            self.error = exc
        finally:
            self._fh.close()


def read_log(path: str | Path) -> dict[str, Any]:
    """Read a rig log in one linear pass (works on killed, footer-less files).

    Returns ``{"messages": {topic: [dict, ...]}, "log_times": {topic: [ns, ...]},
    "metadata": {name: {k: v}}, "attachments": {name: bytes}, "complete": bool,
    "error": str | None}``; stops at the first truncated or corrupt record."""
    from mcap.records import Attachment, Channel, Footer, Message, Metadata
    from mcap.stream_reader import StreamReader

    msgs: dict[str, list[dict[str, Any]]] = defaultdict(list)
    times: dict[str, list[int]] = defaultdict(list)
    meta: dict[str, dict[str, str]] = {}
    att: dict[str, bytes] = {}
    chans: dict[int, str] = {}
    complete = False
    err = None
    with open(path, "rb") as fh:
        try:
            for rec in StreamReader(fh, validate_crcs=True).records:
                if isinstance(rec, Channel):
                    chans[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    topic = chans.get(rec.channel_id, f"#{rec.channel_id}")
                    msgs[topic].append(json.loads(rec.data))
                    times[topic].append(rec.log_time)
                elif isinstance(rec, Metadata):
                    meta[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    att[rec.name] = bytes(rec.data)
                elif isinstance(rec, Footer):
                    complete = True
        except Exception as exc:  # truncated tail after a kill
            err = f"{type(exc).__name__}: {exc}"
    return {"messages": dict(msgs), "log_times": dict(times), "metadata": meta,
            "attachments": att, "complete": complete, "error": err}


def log_arrays(path: str | Path) -> dict[str, Any]:
    """Measurements and predictions of a rig log as numpy arrays aligned on ``seq`` (for plots):
    ``seq, t, ux, uy, vx, vy, W, Fx, Fy`` (measured) and ``Fx_pred, Fy_pred, Fx_pred_total,
    Fy_pred_total, mu_pred`` (NaN where a prediction is missing), plus ``cycle`` from the
    setpoints (0 where unknown)."""
    import numpy as np

    out = read_log(path)
    meas = out["messages"].get(MEASUREMENT_TOPIC, [])
    pred = {p["seq"]: p for p in out["messages"].get(PREDICTION_TOPIC, [])}
    cyc = {s["seq"]: s.get("cycle", 0) for s in out["messages"].get(SETPOINT_TOPIC, [])}
    arr: dict[str, Any] = {}
    for k in ("seq", "t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy"):
        arr[k] = np.array([m[k] for m in meas], dtype=float)
    nan = float("nan")
    for k, src in (("Fx_pred", "Fx"), ("Fy_pred", "Fy"), ("Fx_pred_total", "Fx_total"),
                   ("Fy_pred_total", "Fy_total"), ("mu_pred", "mu")):
        arr[k] = np.array([pred.get(m["seq"], {}).get(src, nan) for m in meas], dtype=float)
    arr["cycle"] = np.array([cyc.get(m["seq"], 0) for m in meas], dtype=int)
    arr["seq"] = arr["seq"].astype(int)
    arr["complete"] = out["complete"]
    return arr
