"""MCAP logging of a rig run from a writer process of its own, and what a run's log holds
besides its messages (:func:`log_metadata`).

The format (topics, schemas, metadata, the writer core and the readers) is
:mod:`bearing_model.io.rig_log` (docs/rig-log-format.md); this module only feeds that writer from
the control loop. :class:`McapLogger` starts :mod:`rig_bridge.log_writer` (a Python process
that imports only the format) and hands it each ``(topic, log_time_ns, dict,
publish_time_ns)`` as one pickled record through a pipe, in batches of 4 KiB (one
non-blocking write each): the JSON encoding, the chunks and their flushes (several ms) take the
writer's CPU, never the control loop's. The writer's file is unbuffered, so each completed
chunk is in the file at once: after a kill of the writer everything up to the last chunk is
recoverable with :func:`~bearing_model.io.rig_log.read_log`; a killed control process ends the
pipe and the writer finishes the file with everything handed over (all but the last batch,
at most 4 KiB or 20 ms of log time, and a backlog the pipe had no room for).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import select
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any

from bearing_model import about
from bearing_model.io import rig_log
from bearing_model.io.rig_log import DEFAULT_CHUNK_SIZE, TOPICS
from bearing_model.spec import BearingSpec

from . import log_writer
from .clock import Clock, LogClock
from .errors import RigError
from .log_writer import METADATA, START, encode, plain
from .rig import RigDescription
from .safety import Safety
from .schedules import Protocol

_LOG = logging.getLogger(__name__)
#: Bytes of records the control process keeps while the writer's pipe is full (about 25 s of
#: a 2 kHz run's log); beyond, records are dropped and counted.
DEFAULT_MAX_BACKLOG_BYTES = 64 << 20
_BACKLOG_CHUNK = 64 << 10
_PIPE_SIZE = 1 << 20  # the pipe's capacity if the system allows (Linux: pipe-max-size)
#: a batch of records goes to the pipe at this size [bytes] (one atomic pipe write, about 2 ms
#: of a 2 kHz run) or when it spans this much log time [ns]: one system call per batch
_BATCH_BYTES = 4096
_BATCH_NS = 20_000_000


class McapLogger:
    """The log of a run (a :class:`~rig_bridge.sinks.MeasurementSink`), written by its own process
    (:mod:`rig_bridge.log_writer`), so that the mcap writer takes no CPU time of the control
    process; one thread calls it (the control loop's). ``log()`` pickles one record into a
    batch; a full batch (4 KiB, or 20 ms of log time) goes to the writer's pipe in one non-
    blocking write. While the pipe is full the batches wait in this process (up to
    ``max_backlog_bytes``; beyond, they are dropped and counted: :attr:`n_dropped`): the control
    loop never waits for the writer. With a virtual ``clock`` (simulated time, no deadline to
    keep) the logger waits for the pipe instead: nothing is dropped. ``finish()`` hands over the
    ``summary`` and ends the pipe; the writer then writes the summary section and footer (call
    it in a ``finally``; a SIGKILL of this process ends the pipe too, and the writer finishes
    the file with what it got). A writer that dies (a SIGKILL) is noticed at the next write: the
    messages from then on are counted (:attr:`n_lost`), :attr:`error` says from when on the log
    is lost; the run goes on. An existing ``path`` is refused (:class:`RigError`) unless
    ``overwrite``. ``clock``: the bridge's (:mod:`rig_bridge.clock`; default the real one): the
    log clock counts its seconds from the Unix time at the start. ``realtime_priority`` is kept
    for the interface: the writer process runs at normal priority (it shares no GIL with a real-
    time control thread)."""

    def __init__(self, path: str | Path, metadata: dict[str, dict[str, Any]] | None = None,
                 attachments: list[tuple[str, str, bytes]] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, realtime_priority: int = 0,
                 topics: tuple[str, ...] = TOPICS, overwrite: bool = False,
                 clock: Clock | None = None,
                 max_backlog_bytes: int = DEFAULT_MAX_BACKLOG_BYTES) -> None:
        self.path = Path(path)
        # simulated time has no deadline to keep: wait for the pipe instead of dropping
        self._block = clock is not None and not clock.real_time
        self.topics = topics
        self.chunk_size = chunk_size
        self.max_backlog_bytes = max_backlog_bytes
        self.times = LogClock(clock)  # the run's log clock (rig_bridge.sinks)
        self._start_ns = self.times.now_ns()  # the log's start on its clock
        self.n_sent = 0  # messages handed to the writer
        self.n_dropped = 0  # messages dropped for a full pipe and backlog
        self.n_lost = 0  # messages after the writer died
        self.lost_at_ns: int | None = None  # log time of the first message the writer missed
        self._n_written: int | None = None
        self.writer_cpu_s: float | None = None  # the writer process's CPU time, once finished
        self.error: BaseException | None = None
        self._finished = False
        self._backlog: deque[bytearray] = deque()
        self._batch = bytearray()
        self._batch_n = 0  # messages in the batch
        self._batch_t = 0  # log time of its first [ns]
        self._backlog_bytes = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:  # a new file: an existing one (an earlier log, an input) is never truncated
            file_fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC
                              | (os.O_TRUNC if overwrite else os.O_EXCL), 0o666)
        except FileExistsError:
            raise RigError(f"{self.path}: exists; a rig log never replaces a file (the CLI's "
                           "--overwrite replaces an earlier log)") from None
        try:
            self._proc, self._fd, self._status_fd = _start_writer(file_fd)
        finally:
            os.close(file_fd)
        self._batch += encode((START, dict(metadata or {}), list(attachments or []),
                               self.now_ns(), tuple(topics), chunk_size))
        self.flush()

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
        """Hand ``msg`` on ``topic`` to the writer: ``log_time_ns`` (default now),
        ``publish_time_ns`` (default the log time; the rig's sample time for its
        measurements). The records gather in a batch of up to ``_BATCH_BYTES`` (or
        ``_BATCH_NS`` of log time), which goes to the pipe in one write."""
        if self._fd < 0:  # the writer is gone (or finished)
            self.n_lost += 1
            return
        t = self.now_ns() if log_time_ns is None else log_time_ns
        batch = self._batch
        if not batch:
            self._batch_t = t
        batch += encode((topic, t, plain(msg),
                         t if publish_time_ns is None else publish_time_ns))
        self._batch_n += 1
        if len(batch) >= _BATCH_BYTES or t - self._batch_t > _BATCH_NS:
            self.flush()

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        self._batch += encode((METADATA, name, data))
        self.flush()

    def flush(self) -> None:
        """Hand the batch to the pipe now (or to the backlog; never waits but with a virtual
        clock)."""
        if not self._batch:
            return
        n, self._batch_n = self._batch_n, 0
        data = bytes(self._batch)
        self._batch.clear()
        if self._send(data):
            self.n_sent += n
        elif self._fd < 0:
            self.n_lost += n
        else:
            self.n_dropped += n

    def backlog(self) -> int:
        """Bytes waiting in this process for room in the writer's pipe."""
        return self._backlog_bytes

    @property
    def n_written(self) -> int:
        """Messages the writer wrote (after :meth:`finish`; before, or if the writer died, the
        messages handed to it)."""
        return self.n_sent if self._n_written is None else self._n_written

    @property
    def writer_pid(self) -> int:
        """The writer process's id."""
        return self._proc.pid

    def _send(self, rec: bytes) -> bool:
        """Write ``rec`` to the pipe, or queue it behind the backlog; False if it was dropped
        (a full backlog) or the writer is gone."""
        if self._fd < 0:
            return False
        if self._backlog:
            if self._backlog_bytes + len(rec) > self.max_backlog_bytes and not self._block:
                self._flush()
                return False
            self._queue(rec)
            self._flush()
            return self._fd >= 0
        try:
            n = os.write(self._fd, rec)
        except BlockingIOError:
            n = 0
        except OSError as exc:  # BrokenPipeError: the writer died
            self._writer_died(exc)
            return False
        if n < len(rec):
            self._queue(rec[n:])
            if self._block:
                self._flush()
        return True

    def _queue(self, rec: bytes) -> None:
        if self._backlog and len(self._backlog[-1]) < _BACKLOG_CHUNK:
            self._backlog[-1] += rec
        else:
            self._backlog.append(bytearray(rec))
        self._backlog_bytes += len(rec)

    def _flush(self, deadline: float | None = None) -> None:
        """Write the backlog while the pipe takes it (until it is empty when blocking or given a
        ``deadline`` [perf_counter s])."""
        wait = self._block or deadline is not None
        while self._backlog and self._fd >= 0:
            head = self._backlog[0]
            try:
                n = os.write(self._fd, head)
            except BlockingIOError:
                left = None if deadline is None else deadline - time.perf_counter()
                if not wait or (left is not None and left <= 0):
                    return
                poll = select.poll()  # (select() refuses a descriptor over FD_SETSIZE)
                poll.register(self._fd, select.POLLOUT)
                poll.poll(None if left is None else max(1, int(left * 1e3)))
                continue
            except OSError as exc:
                self._writer_died(exc)
                return
            self._backlog_bytes -= n
            if n == len(head):
                self._backlog.popleft()
            else:
                del head[:n]

    def _writer_died(self, exc: BaseException) -> None:
        """The writer process is gone: no more writes, the backlog is lost."""
        os.close(self._fd)
        self._fd = -1
        self._backlog.clear()
        self._backlog_bytes = 0
        self.lost_at_ns = self.now_ns()
        code = self._proc.poll()
        how = (f"killed by {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exit status {code}" if code is not None else type(exc).__name__)
        self.error = RigError(
            f"{self.path}: the log writer process (pid {self._proc.pid}) died ({how}) "
            f"{(self.lost_at_ns - self._start_ns) / 1e9:.3f} s into the log: the log is lost from "
            "then on (readable up to its last complete chunk)")
        _LOG.warning("%s", self.error)

    def finish(self, summary: dict[str, Any] | None = None, timeout: float = 30.0) -> None:
        """Hand over the remaining messages and the optional ``summary`` metadata, end the pipe
        and wait up to ``timeout`` [s] for the writer to write the indexes and footer."""
        if self._finished:
            return
        self._finished = True
        deadline = time.perf_counter() + timeout
        if summary is not None:
            if self.n_dropped:
                summary = {**summary, "log_dropped": self.n_dropped}
            self.add_metadata("summary", summary)
        self.flush()
        self._flush(deadline)
        if self._fd >= 0:
            if self._backlog:
                self.error = self.error or RigError(
                    f"{self.path}: the log writer took no data for {timeout:g} s; "
                    f"{self._backlog_bytes} bytes not written")
            os.close(self._fd)
            self._fd = -1
        try:
            code = self._proc.wait(max(0.0, deadline - time.perf_counter()))
        except subprocess.TimeoutExpired:
            self.error = self.error or RigError(
                f"{self.path}: the log writer (pid {self._proc.pid}) still writing after "
                f"{timeout:g} s")
            return
        status = _read_status(self._status_fd)
        os.close(self._status_fd)
        if status is not None:
            self._n_written = int(status["n_written"])
            self.writer_cpu_s = float(status.get("cpu_s", 0.0))
            if status["error"] and self.error is None:
                self.error = RigError(f"{self.path}: log writer: {status['error']}")
        elif self.error is None:
            self.error = RigError(f"{self.path}: the log writer ended without a status "
                                  f"(exit status {code})")
        if self.n_dropped and self.error is None:
            self.error = RigError(f"{self.path}: {self.n_dropped} messages dropped (the log "
                                  "writer fell behind by more than its backlog)")


def _start_writer(file_fd: int) -> tuple[subprocess.Popen[bytes], int, int]:
    """Start :mod:`rig_bridge.log_writer` on ``file_fd``: ``(process, the pipe's non-blocking
    write end, the read end of its status pipe)``."""
    data_r, data_w = os.pipe()
    status_r, status_w = os.pipe()
    try:
        with contextlib.suppress(OSError, AttributeError):  # more room for a writer's stall
            fcntl.fcntl(data_w, fcntl.F_SETPIPE_SZ, _PIPE_SIZE)
        env = dict(os.environ)  # the writer imports this very bearing_model
        root = str(Path(rig_log.__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (root, env.get("PYTHONPATH"))))
        env.setdefault("OPENBLAS_NUM_THREADS", "1")  # numpy comes with the format, unused
        proc = subprocess.Popen(
            [sys.executable, "-P", str(Path(log_writer.__file__).resolve()), str(data_r),
             str(file_fd), str(status_w)],
            pass_fds=(data_r, status_w, file_fd), stdin=subprocess.DEVNULL, env=env)
    except BaseException:
        for fd in (data_r, data_w, status_r, status_w):
            os.close(fd)
        raise
    os.close(data_r)
    os.close(status_w)
    os.set_blocking(data_w, False)
    return proc, data_w, status_r


def _read_status(fd: int) -> dict[str, Any] | None:
    """The writer's status line, if it wrote one."""
    os.set_blocking(fd, False)
    try:
        data = os.read(fd, 1 << 16)
    except OSError:
        return None
    try:
        status = json.loads(data)
    except ValueError:
        return None
    return status if isinstance(status, dict) else None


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
                        "producer_version": about.version(),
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

