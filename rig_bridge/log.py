"""MCAP logging of a rig run from a dedicated writer thread, and what a run's log holds besides
its messages (:func:`log_metadata`).

The format (topics, schemas, metadata, the writer core and the readers) is
:mod:`bearing_model.io.rig_log` (docs/rig-log-format.md); this module only feeds that writer from
the control loop. The loop puts ``(topic, log_time_ns, dict, publish_time_ns)`` on a queue
(a live viewer can be fed from the same calls); the writer thread
encodes JSON and writes chunks (a chunk flush can stall several ms, which must not hit the loop).
The file is opened unbuffered, so each completed chunk is in the file at once: after a kill
everything up to the last chunk is recoverable with :func:`read_log`.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import mcap.writer  # noqa: F401 - loaded with the bridge, not by the first run's writer thread

from bearing_model.io.rig_log import DEFAULT_CHUNK_SIZE, TOPICS, RigLogWriter
from bearing_model.spec import BearingSpec

from .clock import Clock, LogClock
from .errors import RigError
from .realtime import set_realtime
from .rig import RigDescription
from .safety import Safety
from .schedules import Protocol

_METADATA = "__metadata__"  # queue marker of a metadata record


class _FlushingFile:
    """Binary file whose every write reaches the OS at once (so a SIGKILL loses nothing that
    the writer has written; the mcap Writer would wrap a raw file in its own buffer)."""

    def __init__(self, path: Path, overwrite: bool = False) -> None:
        # a new file: an existing one (an earlier log, an input) is never truncated
        try:
            self._f = open(path, "wb" if overwrite else "xb")  # noqa: SIM115
        except FileExistsError:
            raise RigError(f"{path}: exists; a rig log never replaces a file (the CLI's "
                           "--overwrite replaces an earlier log)") from None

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


class McapLogger:
    """Queue-fed MCAP writer thread, a :class:`~rig_bridge.sinks.MeasurementSink`. ``log()`` is
    cheap and thread-safe; ``finish()`` writes the summary (call it in a ``finally``).
    ``realtime_priority`` > 0 gives the writer thread SCHED_FIFO (no priority inversion on the
    GIL with a real-time control thread). An existing ``path`` is refused (:class:`RigError`)
    unless ``overwrite``. ``clock``: the bridge's (:mod:`rig_bridge.clock`; default the real
    one): the log clock (:attr:`times`) counts its seconds from the Unix time at the start."""

    def __init__(self, path: str | Path, metadata: dict[str, dict[str, Any]] | None = None,
                 attachments: list[tuple[str, str, bytes]] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, realtime_priority: int = 0,
                 topics: tuple[str, ...] = TOPICS, overwrite: bool = False,
                 clock: Clock | None = None) -> None:
        self.path = Path(path)
        self.topics = topics
        self.chunk_size = chunk_size
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.times = LogClock(clock)  # the run's log clock (rig_bridge.sinks)
        self.n_written = 0
        self.error: BaseException | None = None
        self._finished = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = _FlushingFile(self.path, overwrite)
        self._meta = dict(metadata or {})
        self._attach = list(attachments or [])
        self._rt = realtime_priority
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    # -- producer side -------------------------------------------------------------------------
    def now_ns(self) -> int:
        """Log clock (:class:`~rig_bridge.clock.LogClock`): Unix epoch ns at start plus the
        bridge clock's delta (perf_counter's; the simulated clock's with a virtual clock)."""
        return self.times.now_ns()

    def perf_to_ns(self, perf_s: float) -> int:
        """The bridge clock's time ``perf_s`` [s] on the log clock [ns]."""
        return self.times.to_ns(perf_s)

    def log(self, topic: str, msg: dict[str, Any], log_time_ns: int | None = None,
            publish_time_ns: int | None = None) -> None:
        """Queue ``msg`` on ``topic``: ``log_time_ns`` (default now), ``publish_time_ns``
        (default the log time; the rig's sample time for its measurements)."""
        t = self.now_ns() if log_time_ns is None else log_time_ns
        self._q.put((topic, t, msg, t if publish_time_ns is None else publish_time_ns))

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        self._q.put((_METADATA, 0, (name, data), 0))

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
        if self._rt > 0:
            set_realtime(self._rt)  # best effort: without CAP_SYS_NICE the thread stays normal
        try:
            w = RigLogWriter(self._fh, library="vfs-twin rig_bridge", chunk_size=self.chunk_size)
            w.start(self._meta, self._attach, time_ns=self.now_ns(), topics=self.topics)
            while True:
                item = self._q.get()
                if item is None:
                    break
                topic, t_ns, msg, pub_ns = item
                if topic == _METADATA:
                    w.add_metadata(*msg)
                    continue
                w.write(topic, msg, t_ns, pub_ns)
                self.n_written += 1
            w.finish()
        except BaseException as exc:  # keep the loop alive; report at finish
            self.error = exc
        finally:
            self._fh.close()


def log_metadata(protocol: Protocol, spec: BearingSpec, rig: RigDescription,
                 opt: Any, safety: Safety, dbc_text: str,
                 bus_info: dict[str, str], specimen_meta: dict[str, Any] | None,
                 look_ahead: int = 0) -> tuple[dict[str, dict[str, Any]],
                                               list[tuple[str, str, bytes]]]:
    """Metadata records and attachments of a run's log (docs/rig-log-format.md) for the bridge
    options ``opt`` (:class:`~rig_bridge.playback.bridge.BridgeOptions`): the rig limits with the
    effective watchdog and trips of ``safety``, the stream of ``look_ahead`` samples."""
    p = protocol
    lim = asdict(rig.limits)
    lim.update(watchdog_s=safety.watchdog_s, trip_force_N=safety.trip_force_N,
               trip_displacement_m=safety.trip_displacement_m)
    eff = rig.effects.to_metadata()
    spec_json = json.dumps(spec.to_dict())
    proto_json = json.dumps(p.description, default=str)
    ctl = rig.controller
    meta: dict[str, dict[str, Any]] = {
        "vfs_rig_log": {"producer": "vfs-twin rig_bridge",
                        "control_rate_Hz": float(opt.rate),
                        "can_variant": "fd" if opt.fd else "classic",
                        "interface": bus_info.get("interface", ""),
                        "channel": bus_info.get("channel", ""),
                        "clock": bus_info.get("clock", "real"),
                        "start_time_ns": str(time.time_ns()),
                        "chunk_size": str(opt.chunk_size)},
        "rig_limits": lim,
        "rig_effects": eff,
        "rig_stream": {"look_ahead_s": look_ahead / opt.rate, "look_ahead_samples": look_ahead,
                       "buffer_samples": ctl.capacity,
                       "extrapolate_s": float(ctl.extrapolate_s),
                       "stop_decel_m_s2": float(ctl.stop_decel(rig.limits)),
                       "status_interval_s": float(ctl.status_interval_s)},
        "bearing": {"name": str(spec.meta.get("name", "")) if hasattr(spec, "meta") else "",
                    "json": spec_json, "weight_N": float(p.W[0])},
        "protocol": {"name": p.name, "json": proto_json, "rate_Hz": float(p.rate),
                     "n_steps": str(p.n_steps), "duration_s": float(p.duration)},
    }
    if specimen_meta:
        meta["specimen"] = specimen_meta
    att = [
        ("bearing.json", "application/json", spec_json.encode()),
        ("protocol.json", "application/json", proto_json.encode()),
        ("rig.json", "application/json", json.dumps(rig.to_dict()).encode()),
        ("rig.dbc", "text/plain", dbc_text.encode()),
    ]
    return meta, att

