"""Watch a run live: the rig log's channels streamed on the Foxglove WebSocket protocol
(``foxglove-sdk``, subprotocol ``foxglove.sdk.v1``), for Foxglove and for ``vfs view --live``.

:class:`LiveServer` serves the four topics of the rig log (the names, ``json`` encoding and
``jsonschema`` schemas of :data:`bearing_model.io.rig_log.SCHEMAS`, the one definition), the
bridge's events also as ``foxglove.Log`` on :data:`LOG_TOPIC` (Foxglove's log panel) and the
run's progress on :data:`STATUS_TOPIC`. A run's sink (:meth:`LiveServer.attach`, a
:class:`LiveSink` beside the MCAP log among the bridge's sinks, :mod:`rig_bridge.sinks`)
*enqueues* the records for the live stream, decimated to ``rate_Hz`` per topic by ``seq``
(setpoints, measurements and predictions of the same ticks; events never decimated). The log
is never decimated. A publisher thread encodes and sends; the server (Rust, its own threads) keeps a
bounded backlog per client and drops a slow client's oldest messages, so a viewer that
connects, disconnects or stalls never reaches the control loop or the log.

Binding: 127.0.0.1 (:data:`DEFAULT_HOST`) unless the user names another address. The stream
has no authentication and no encryption: on another address anyone on that network can watch
the run (docs/rig.md, "Watching a test").
"""

from __future__ import annotations

import ipaddress
import json
import math
import threading
import time
from collections import deque
from typing import Any

from bearing_model.io.rig_log import (
    EVENT_TOPIC,
    MEASUREMENT_TOPIC,
    PREDICTION_TOPIC,
    SCHEMAS,
    SETPOINT_TOPIC,
    TOPICS,
)

from ..errors import RigError
from ..schedules import Protocol
from .terminal import guard_peer_logs

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Live messages per second per decimated topic (the log keeps every tick).
DEFAULT_RATE_HZ = 100.0
#: The bridge's events as ``foxglove.Log`` (Foxglove's log panel).
LOG_TOPIC = "/bridge/log"
#: The run's progress, a few times a second.
STATUS_TOPIC = "/bridge/status"
STATUS_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema", "title": "vfs_rig.Status",
    "type": "object",
    "properties": {
        "seq": {"type": "integer", "description": "latest setpoint sent"},
        "seq_measured": {"type": "integer", "description": "latest measurement received"},
        "n_steps": {"type": "integer"}, "cycle": {"type": "integer"},
        "n_cycles": {"type": "integer"},
        "progress": {"type": "number", "description": "[1] seq_measured / n_steps"},
        "t": {"type": "number", "description": "[s] protocol time of seq_measured"},
        "duration_s": {"type": "number", "description": "[s] the protocol's duration"},
        "mode": {"type": "string"}, "protocol": {"type": "string"},
        "rate_Hz": {"type": "number", "description": "[Hz] control rate"},
        "live_rate_Hz": {"type": "number", "description": "[Hz] live messages/s/topic"},
        "state": {"type": "string", "enum": ["running", "ended"]},
        "end_reason": {"type": "string"},
    },
    "required": ["seq", "n_steps", "cycle", "n_cycles", "progress", "state"],
}
_DECIMATED = frozenset({SETPOINT_TOPIC, MEASUREMENT_TOPIC, PREDICTION_TOPIC})
_SERVED = frozenset(TOPICS)
_LEVELS = {"info": "Info", "warning": "Warning", "error": "Error"}
_STATUS_PERIOD_S = 0.25
#: the publisher's wake-up interval [s]: it sends what was queued meanwhile
_BATCH_S = 0.02
_END = object()


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _encode(msg: dict[str, Any]) -> bytes:
    """Compact JSON as the log writes it (non-finite floats as ``null``)."""
    try:
        return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
    except ValueError:
        return json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                           for k, v in msg.items()}, separators=(",", ":")).encode()


class LiveServer:
    """A Foxglove WebSocket server for one or more runs, on ``host:port`` (port 0: any free
    one). ``rate_Hz``: live messages per second per decimated topic (>= 50 keeps the issue's
    floor; the control rate caps it). ``backlog``: messages buffered per client before its
    oldest are dropped. A port in use or an address that cannot be bound is a one-line
    :class:`RigError`."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 rate_Hz: float = DEFAULT_RATE_HZ, backlog: int = 4096,
                 name: str = "vfs replay") -> None:
        try:
            import foxglove
            from foxglove.channels import LogChannel
        except ImportError:
            raise RigError("--live needs foxglove-sdk, not installed: "
                           "pip install 'vfs-twin[rig]'") from None
        if not (math.isfinite(rate_Hz) and rate_Hz > 0):
            raise RigError(f"--live-rate: must be a positive number of messages/s, got {rate_Hz}")
        if not 0 <= port <= 65535:
            raise RigError(f"--live-port: must be 0 to 65535, got {port}")
        self.rate_Hz = float(rate_Hz)
        guard_peer_logs()  # what a viewer sends reaches the terminal escaped, rate-limited
        self._ctx = foxglove.Context()
        self._channels = {t: foxglove.Channel(t, schema=SCHEMAS[t][1], context=self._ctx)
                          for t in TOPICS}
        self._status_ch = foxglove.Channel(STATUS_TOPIC, schema=STATUS_SCHEMA, context=self._ctx)
        self._log_ch = LogChannel(LOG_TOPIC, context=self._ctx)
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port,
                                                 context=self._ctx, message_backlog_size=backlog)
        except (RuntimeError, OSError) as exc:
            why = str(exc).removeprefix("FoxgloveError: ").splitlines()[0]
            raise RigError(f"live view: cannot serve on {host}:{port}: {why} (another replay"
                           " --live running? choose --live-port)") from None
        self.host = host
        self.port = int(self._server.port)
        self.published = dict.fromkeys((*TOPICS, LOG_TOPIC, STATUS_TOPIC), 0)
        self._q: deque[Any] = deque()  # append/popleft are atomic: no lock, no wake-up
        self._run: dict[str, Any] = {}
        self._closed = False
        self._thread = threading.Thread(target=self._publish, name="live-publisher", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The stream's ``ws://`` URL (what Foxglove's "Open connection" and ``vfs view --live``
        take)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    # -- the control loop's side ------------------------------------------------------------------
    def attach(self, protocol: Protocol) -> LiveSink:
        """The sink of a run of ``protocol`` (:class:`LiveSink`, one of the bridge's sinks beside
        its log); decimation from the protocol's rate."""
        every = max(1, int(round(protocol.rate / self.rate_Hz)))
        self._q.append(("__run__", {"protocol": protocol.name, "n_steps": int(protocol.n_steps),
                                 "n_cycles": int(protocol.n_cycles),
                                 "duration_s": float(protocol.duration),
                                 "rate_Hz": float(protocol.rate),
                                 "live_rate_Hz": float(protocol.rate) / every}, 0))
        return LiveSink(self._q, every)

    # -- the publisher thread ---------------------------------------------------------------------
    def _publish(self) -> None:
        from foxglove.messages import Log, LogLevel, Timestamp

        run: dict[str, Any] = {}
        status: dict[str, Any] = {}
        next_status = 0.0
        q = self._q
        while True:
            # one wake-up per batch: the control thread never signals this thread, and hands
            # the GIL over only _BATCH_S apart
            time.sleep(_BATCH_S)
            end = False
            while q:
                item = q.popleft()
                if item is _END:
                    end = True
                    break
                topic, msg, t_ns = item
                if topic == "__run__":
                    run = msg
                    status = {"seq": 0, "seq_measured": -1, "cycle": 0, "mode": "run",
                              "state": "running", "t": 0.0, "progress": 0.0, **run}
                    next_status = 0.0
                elif topic == "__end__":
                    status.update(state="ended", end_reason=str(msg.get("end_reason", "")),
                                  progress=min(1.0, (status.get("seq_measured", -1) + 1)
                                               / max(1, status.get("n_steps", 1))))
                    next_status = 0.0
                else:
                    ch = self._channels[topic]
                    if ch.has_sinks():  # a viewer subscribed: encode and send
                        ch.log(_encode(msg), log_time=t_ns)
                    self.published[topic] += 1
                    if topic == SETPOINT_TOPIC:
                        status.update(seq=msg["seq"], cycle=msg["cycle"], mode=msg["mode"])
                    elif topic == MEASUREMENT_TOPIC and run:
                        status.update(seq_measured=msg["seq"], t=msg["t"],
                                      progress=(msg["seq"] + 1) / max(1, run["n_steps"]))
                    elif topic == EVENT_TOPIC and self._log_ch.has_sinks():
                        level = getattr(LogLevel, _LEVELS.get(msg.get("level", ""), "Unknown"))
                        self._log_ch.log(Log(timestamp=Timestamp(t_ns // 10**9, t_ns % 10**9),
                                             level=level, message=str(msg.get("message", "")),
                                             name=f"bridge.{msg.get('kind', '')}"),
                                         log_time=t_ns)
                        self.published[LOG_TOPIC] += 1
            now = time.monotonic()
            if status and (now >= next_status or end):
                next_status = now + _STATUS_PERIOD_S
                if self._status_ch.has_sinks():
                    self._status_ch.log(_encode(status))
                self.published[STATUS_TOPIC] += 1
            if end:
                break

    def close(self, linger_s: float = 0.0) -> None:
        """Send what is queued, wait ``linger_s`` [s] (viewers get the last status), stop."""
        if self._closed:
            return
        self._closed = True
        self._q.append(_END)
        self._thread.join(5.0)
        if linger_s > 0:
            time.sleep(linger_s)
        self._server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LiveSink:
    """A run's live stream as one of its sinks (:class:`rig_bridge.sinks.MeasurementSink`):
    :meth:`log` enqueues every ``every``-th tick of the decimated topics (by ``seq``) and every
    event for :class:`LiveServer`'s thread, which encodes and sends; nothing else happens on the
    control thread. The log beside it is its own sink, never decimated."""

    __slots__ = ("_every", "_q")

    def __init__(self, q: deque[Any], every: int) -> None:
        self._q = q
        self._every = every

    def log(self, topic: str, msg: dict[str, Any], log_time_ns: int | None = None,
            publish_time_ns: int | None = None) -> None:
        if topic in _DECIMATED:
            if msg["seq"] % self._every:
                return
        elif topic not in _SERVED:  # a hybrid test's own topic: the log's only
            return
        t = publish_time_ns if publish_time_ns is not None else (
            log_time_ns if log_time_ns is not None else time.time_ns())
        self._q.append((topic, msg, t))

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        """Nothing: metadata is the log's."""

    def finish(self, summary: dict[str, Any] | None = None) -> None:
        """The live status says the run ended."""
        self._q.append(("__end__", dict(summary or {}), 0))


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "DEFAULT_RATE_HZ", "LOG_TOPIC", "LiveServer",
           "LiveSink", "STATUS_SCHEMA", "STATUS_TOPIC", "is_loopback"]
