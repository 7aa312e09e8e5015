"""The bridge: streams a setpoint source's setpoints (:mod:`rig_bridge.playback.source`: a
protocol's, or a hybrid test's integrator's) ahead of the rig's clock over CAN, receives the
rig's measurements and hands every record to the run's sinks (:mod:`rig_bridge.sinks`: the
MCAP log, the live stream, the live twin of :mod:`rig_bridge.twin`). This module holds the
loop; the run's state is :mod:`rig_bridge.playback.run`, the stream bookkeeping
:mod:`rig_bridge.link.stream`, the safety checks and the commanded motion
:mod:`rig_bridge.safety`.

The rig's controller is the clock (docs/rig.md, "Rig clock and setpoint stream"): it plays
setpoint ``k`` at rig time ``k / rate`` from its receive buffer. The bridge pre-fills that buffer
with ``look_ahead`` samples before RUN and keeps it that full from the rig's reports (every
measurement, and ``RIG_STATUS`` with its tick, buffer level and underruns), so a PC stall shorter
than the look-ahead never reaches the actuator. The twin and the logger work from the
measurements, by seq, as they come: they may lag the stream, never hold it up (the loop tops the
stream up before it runs the twin, within a time budget per wake-up).

Loop: wake-ups every ``poll_interval_s`` (default one period, at least 1 ms) on deadlines of the
bridge's clock (:mod:`rig_bridge.clock`: ``time.perf_counter`` by default; a
:class:`~rig_bridge.clock.VirtualClock` for simulated time); in between the bus is polled
(``recv(timeout)``). A wake-up later than ``miss_tolerance`` intervals is a deadline miss: a
diagnostic of the PC's scheduling only.

Safety (all events logged on ``/bridge/event``):

- watchdog: no complete measurement for ``watchdog_s`` -> controlled stop: the commanded motion
  decelerates at ``stop_decel`` to rest ("ramp_to_hold"), holds for ``hold_time_s``, then STOP;
- trips: measured |F| > ``trip_force_N`` or |u| > ``trip_displacement_m`` -> controlled stop;
- E-stop (:meth:`Bridge.estop`): E-STOP command frame sent (the rig brakes at once), run ends;
- stall (optional ``max_late_s``): a wake-up later than that -> controlled stop;
- the rig stopped on its own after an underrun (its buffer ran dry): the run ends
  (``end_reason`` ``underrun``);
- CAN errors, malformed frames, sequence gaps, underruns and deadline misses are counted and
  never stop the loop.

Everything one run changes lives in a :class:`RunState` (made by :meth:`Bridge._new_run`, passed
to the loop's methods); the :class:`Bridge` itself holds the settings only.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from bearing_model.io.rig_codes import BridgeState, EndReason, Mode
from bearing_model.io.rig_log import (
    DEFAULT_CHUNK_SIZE,
    EVENT_TOPIC,
    MEASUREMENT_TOPIC,
    SETPOINT_TOPIC,
)
from bearing_model.io.rig_records import Event, Measurement, Setpoint
from bearing_model.spec import BearingSpec

from ..checks import DEFAULT_MAX_LOSS, check_bridge_options, check_log_path, check_look_ahead
from ..clock import Clock, LogClock, clock_of
from ..errors import RigSettingError, RigTimeoutError
from ..link import codec as C
from ..link.stream import Assembly, RigClock, StreamWindow
from ..log import McapLogger, log_metadata
from ..realtime import clear_realtime, set_realtime
from ..rig import RigDescription
from ..safety import Motion, Safety
from ..schedules import Protocol, check_limits
from ..sinks import MeasurementSink, Sinks
from ..twin import Twin, TwinSink
from .run import RunState, deadline_note, measurement_loss
from .source import ProtocolSource, SetpointSource

#: The measurement frames of one tick (classic CAN; CAN FD carries all in ``MEAS_FD``).
MEAS_PARTS_CLASSIC = frozenset({"MEAS_POS", "MEAS_VEL", "MEAS_FORCE"})
MEAS_PARTS_FD = frozenset({"MEAS_FD"})
#: the measurement's status bits as plain ints (``int & IntFlag`` runs the enum's ``__rand__``)
_ST_UNDERRUN, _ST_HOLD = int(C.ST_UNDERRUN), int(C.ST_HOLD)
#: Progress callback, called from the control thread with :meth:`RunState.status` dicts.
Progress = Callable[[dict[str, Any]], None]
_HB_STATE: dict[str, int] = {Mode.RUN: BridgeState.RUN, Mode.RAMP_TO_HOLD: BridgeState.RAMP_TO_HOLD,
                             Mode.HOLD: BridgeState.HOLD}
#: RUN and END are repeated this often [s] until the rig shows it got them (lossy buses).
_RESEND_S = 0.01


def default_poll_interval(rate: float, fd: bool) -> float:
    """The bridge's wake-up interval [s]: one period, at least 1 ms; on CAN FD a whole number of
    setpoint blocks (:data:`~rig_bridge.link.codec.SETPOINTS_PER_FRAME` periods) of at least
    1 ms."""
    dt = 1.0 / rate
    if not fd:
        return max(dt, 0.001)
    block = C.SETPOINTS_PER_FRAME * dt
    return block * math.ceil(0.001 / block - 1e-9)


@dataclass
class BridgeOptions:
    """Bridge settings (SI; ``None`` = take it from the rig description or the rate)."""

    rate: float = 1000.0
    fd: bool = False
    look_ahead_s: float = 0.05  # setpoints streamed ahead of the rig's clock [s]
    watchdog_s: float | None = None
    trip_force_N: float | None = None
    trip_displacement_m: float | None = None
    miss_tolerance: float = 0.5  # of a poll interval
    spin_s: float = 0.0  # busy-wait before each wake-up (the stream makes it unnecessary)
    poll_interval_s: float | None = None  # default: default_poll_interval()
    twin_budget_s: float | None = None  # twin work per wake-up; default: half the interval
    wait_for_rig_s: float = 10.0
    hold_time_s: float = 0.2
    stop_decel: float | None = None
    drain_s: float = 1.0
    heartbeat_Hz: float = 10.0
    progress_interval_s: float = 0.25
    chunk_size: int = DEFAULT_CHUNK_SIZE
    switch_interval_s: float = 0.0001
    event_interval_s: float = 0.1
    realtime: bool = False
    accel_window_s: float = 0.005
    max_late_s: float | None = None
    twin_kernel: bool = True  # the twin on the compiled element where it applies
    max_loss: float = DEFAULT_MAX_LOSS  # a completed run losing more measurements: not completed
    overwrite_log: bool = False  # replace an existing log (else it is refused before any sending)


class Bridge:
    """One run against the rig on ``bus`` with the model bearing ``spec``: the setpoints of
    ``source`` (a :class:`~rig_bridge.playback.source.SetpointSource`; a protocol is played
    back, :class:`~rig_bridge.playback.source.ProtocolSource`), the records to the run's sinks
    (:mod:`rig_bridge.sinks`: the log at ``log_path``, the ``live`` stream, the twin). Its
    public side for the source is :class:`~rig_bridge.playback.source.StreamControl`'s."""

    def __init__(self, bus: can.BusABC, source: SetpointSource | Protocol, spec: BearingSpec,
                 rig: RigDescription, options: BridgeOptions | None = None,
                 log_path: str | None = None, progress: Progress | None = None,
                 bus_info: dict[str, str] | None = None,
                 specimen_meta: dict[str, Any] | None = None, live: Any = None,
                 clock: Clock | None = None) -> None:
        self.bus = bus
        self.clock = clock_of(clock)  # rig_bridge.clock: the real one unless given
        self.live = live  # a rig_bridge.watch.live.LiveServer: the run also streamed live
        self.source = src = source if isinstance(source, SetpointSource) else ProtocolSource(
            source)
        self.protocol = protocol = src.protocol
        self.spec = spec
        self.rig = rig
        self.opt = o = options or BridgeOptions(rate=protocol.rate)
        check_bridge_options(o, rig.limits, rig.controller.capacity)  # before anything is sent
        check_log_path(log_path, o.overwrite_log)
        if abs(o.rate - protocol.rate) > 1e-9:
            raise RigSettingError("rate", f"the protocol is sampled at {protocol.rate:g} Hz, the"
                                  f" bridge runs at {o.rate:g} Hz (the rates must be the same)")
        self.dt = 1.0 / o.rate  # control period [s]
        self.log_path = log_path
        self.progress = progress
        self.bus_info = bus_info or {}
        self.specimen_meta = specimen_meta
        self.codec = C.get_codec(o.fd)
        self.window = self._window()
        self.poll_s = o.poll_interval_s or default_poll_interval(o.rate, o.fd)
        self.status_every = rig.controller.status_every(o.rate)
        self._estop = threading.Event()
        self._stop_req = threading.Event()
        self.safety = Safety.of(o, rig.limits)
        self.peaks = check_limits(src.limit_protocol, rig.limits, spec, rig.effects)  # first
        self.state: RunState | None = None  # the last run's state

    def _window(self) -> StreamWindow:
        cap = self.rig.controller.capacity
        return StreamWindow(check_look_ahead(self.opt.look_ahead_s, self.opt.rate, cap), cap)

    # -- external commands (thread-safe) -------------------------------------------------------
    def estop(self) -> None:
        """E-stop: send the E-STOP command, end the run."""
        self._estop.set()

    def request_stop(self) -> None:
        """Controlled stop (ramp to hold) at the next wake-up."""
        self._stop_req.set()

    @property
    def stop_requested(self) -> bool:
        """True once :meth:`request_stop` was called."""
        return self._stop_req.is_set()

    # -- run state, events, sending --------------------------------------------------------------
    def _new_run(self) -> RunState:
        """A fresh run state: the twin (its sink the only one), the frame assembly, the
        source's motion, counters; no log yet."""
        p, o = self.protocol, self.opt
        twin = Twin(self.spec, float(p.W[0]), self.rig.effects, self.dt, o.accel_window_s,
                    kernel=o.twin_kernel)
        asm = Assembly(MEAS_PARTS_FD if o.fd else MEAS_PARTS_CLASSIC, self.codec.seq_modulo)
        motion = self.source.new_run(self.window.look_ahead, self.safety.stop_decel, self.dt,
                                     int(round(o.hold_time_s * o.rate)), o.twin_kernel)
        none = Sinks([], LogClock(self.clock))
        return RunState(twin, asm, motion, none, Sinks([TwinSink(twin, none)], none.times))

    def _open_sinks(self, st: RunState) -> None:
        """The run's sinks once the rig has answered: the log (created here, never before),
        the live stream, then the twin (its predictions to the two)."""
        o, p = self.opt, self.protocol
        records: list[MeasurementSink] = []
        if self.log_path:
            meta, att = log_metadata(p, self.spec, self.rig, o, self.safety,
                                     self.codec.dbc_text, self.bus_info, self.specimen_meta,
                                     self.window.look_ahead)
            st.logger = McapLogger(self.log_path, meta, att, chunk_size=o.chunk_size,
                                   realtime_priority=10 if o.realtime else 0,
                                   topics=self.source.log_topics, overwrite=o.overwrite_log,
                                   clock=self.clock)
            records.append(st.logger)
        if self.live is not None:  # a decimated copy enqueued for viewers, the log unchanged
            records.append(self.live.attach(p))
        times = st.logger.times if st.logger is not None else st.sinks.times
        st.records = out = Sinks(records, times)
        st.sinks = Sinks([*records, TwinSink(st.twin, out)], times)

    def _event(self, st: RunState, kind: str, level: str, message: str,
               data: dict[str, Any] | None = None, limited: bool = False) -> None:
        if limited:
            now = self.clock.now()
            if now - st.last_event.get(kind, -1e9) < self.opt.event_interval_s:
                return
            st.last_event[kind] = now
        st.counts["events"] += 1
        if st.records:
            st.records.log(EVENT_TOPIC, Event(seq=st.k, kind=kind, level=level,  # type: ignore[arg-type]
                                              message=message, data=data or {}).to_message())

    def _can_error(self, st: RunState, message: str) -> None:
        st.counts["can_errors"] += 1
        self._event(st, "can_error", "warning", message, {"count": st.counts["can_errors"]},
                    limited=True)

    def _send(self, st: RunState, f: C.Frame) -> bool:
        try:
            self.bus.send(can.Message(arbitration_id=f.arbitration_id, data=f.data,
                                      is_extended_id=False, is_fd=f.is_fd,
                                      bitrate_switch=f.is_fd), timeout=0.001)
            return True
        except (can.CanError, OSError) as exc:
            self._can_error(st, f"send failed: {exc}")
            return False

    def _command(self, st: RunState, command: int, arg: int = 0) -> C.Frame:
        """A CMD frame; its ``seq`` counts the run's CMD frames (mod 256: 0 is the RESET that
        begins the stream), so that the rig, or a bus capture, sees every one and a lost one."""
        fr = self.codec.encode_command(st.cmd_seq, command, arg)
        st.cmd_seq += 1
        return fr

    def rig_ns(self, st: RunState, seq: int) -> int:
        """The rig's time of tick ``seq`` on the log clock (RUN sent + seq / rate)."""
        return st.run_ns + round(seq * self.dt * 1e9)

    # -- receiving: frames -> measurement -> log, trips; the twin later --------------------------
    def _handle(self, st: RunState, msg: can.Message, now: float) -> None:
        if msg.is_error_frame:
            self._can_error(st, "CAN error frame")
            return
        aid = msg.arbitration_id
        if aid in C.BRIDGE_IDS:
            return  # own frame echoed (udp_multicast)
        try:
            name, vals = self.codec.decode(aid, msg.data)
        except C.MalformedFrame as exc:
            st.counts["malformed_frames"] += 1
            self._event(st, "malformed_frame", "warning", str(exc),
                        {"id": aid, "reason": exc.reason, "count": st.counts["malformed_frames"]},
                        limited=True)
            return
        t_rx = self.clock.receive_time(msg, now)
        if name == "HB_RIG":
            state = int(vals["state"])
            if state != st.rig_state:
                st.rig_state = state
                self._event(st, "rig_status", "info", f"rig state {state}", {"state": state})
            if state & C.HB_UNDERRUN_STOP:
                self._rig_stopped(st, "heartbeat")
            return
        if name == "RIG_STATUS":
            st.counts["status_reports"] += 1
            if st.reports.add(vals) and st.reports.underruns > st.counts["underruns"]:
                self._underruns(st, st.reports.underruns, st.reports.tick)
            if st.clock is not None:
                st.clock.report(st.reports.tick, t_rx)
            return
        newest = st.last_sent
        if st.clock is not None:
            newest = max(newest, int(st.clock.tick(now)) + 2 * self.status_every + 4)
        done = st.assembly.add(name, vals, st.last_meas, newest)
        if done is not None:
            self._measurement(st, done[0], done[1], t_rx)

    def _measurement(self, st: RunState, S: int, m: dict[str, Any], t_rx: float) -> None:
        """Complete measurement of tick ``S`` received at ``t_rx``: gaps, RTT, trips, then the
        source's :meth:`~rig_bridge.playback.source.SetpointSource.measured`; unless it handled
        the record, the sinks (the log, the twin) get it from :attr:`RunState.pending`."""
        c = st.counts
        prev = st.last_meas
        if S <= st.last_meas:
            c["stale_measurements"] += 1
            return
        gap = S - st.last_meas - 1
        if gap > 0:
            c["seq_gaps"] += gap
            self._event(st, "seq_gap", "warning", f"{gap} measurement(s) missing before seq {S}",
                        {"missing": gap, "total_missing": c["seq_gaps"], "count": c["seq_gaps"]},
                        limited=True)
        sent = st.sent_time.get(S & 0xFFFF)
        rtt = t_rx - sent[1] if sent is not None and sent[0] == S else float("nan")
        if rtt == rtt:
            st.rtts.append(rtt)
        st.latencies.append(t_rx - (st.t_run + S * self.dt))
        status = int(m.get("status", 0))
        if status & _ST_UNDERRUN:
            st.flagged_underruns += 1
        und = max(st.flagged_underruns, st.reports.underruns)
        if und > c["underruns"]:
            self._underruns(st, und, S)
        ux, uy, vx, vy = float(m["ux"]), float(m["uy"]), float(m["vx"]), float(m["vy"])
        W, Fx, Fy = float(m["W"]), float(m["Fx"]), float(m["Fy"])
        meas = Measurement(seq=S, t=S * self.dt, t_rig=S * self.dt, ux=ux, uy=uy, vx=vx, vy=vy,
                           W=W, Fx=Fx, Fy=Fy, temperature=float(m.get("temperature", 0.0)),
                           status=status, rtt=rtt if rtt == rtt else -1.0,
                           underruns=c["underruns"]).to_message()
        if st.clock is not None:
            st.clock.report(S, t_rx)
        c["n_measurements"] += 1
        st.last_meas = S
        st.last_meas_time = t_rx
        st.last_m = meas
        st.last_rx = (S, t_rx)
        if st.first_rx is None:
            st.first_rx = (S, t_rx)
        if st.mode == "run" and (stop := self.safety.trip(ux, uy, Fx, Fy)):
            self.controlled_stop(st, *stop)
        if status & _ST_HOLD and st.mode == "run" and not st.stream_done:
            self._rig_stopped(st, "measurement")
        if not self.source.measured(self, st, prev, meas, t_rx):
            st.pending.append((meas, t_rx))

    def _underruns(self, st: RunState, count: int, seq: int) -> None:
        st.counts["underruns"] = count
        self._event(st, "underrun", "warning",
                    f"rig buffer underrun: {count} tick(s) without a setpoint so far (seq {seq})",
                    {"count": count, "seq": seq, "t_rig": seq * self.dt}, limited=True)

    def _rig_stopped(self, st: RunState, source: str) -> None:
        if st.rig_stopped:
            return
        st.rig_stopped = True
        self._event(st, "underrun_stop", "error",
                    "the rig stopped on its own (setpoint buffer ran dry): decelerated to hold",
                    {"underruns": st.counts["underruns"], "seen_in": source,
                     "last_seq_measured": st.last_meas})

    def _sink_work(self, st: RunState, budget_s: float) -> None:
        """The sinks on the pending measurements, in seq order, until ``budget_s`` is spent
        (none for a budget of 0): each measurement goes to the log (stamped with its receive
        and sample times) and the twin, which logs its prediction beside it, so a killed run's
        log holds both alike."""
        clock_now = self.clock.now
        t_end = clock_now() + budget_s
        sinks, c = st.sinks, st.counts
        to_ns = sinks.times.to_ns
        while st.pending and budget_s > 0:
            meas, t_rx = st.pending.popleft()
            try:
                sinks.log(MEASUREMENT_TOPIC, meas, to_ns(t_rx), self.rig_ns(st, meas["seq"]))
            except Exception as exc:  # model failure never stops the loop
                c["model_errors"] += 1
                self._event(st, "model_error", "error", f"model step failed: {exc}",
                            {"count": c["model_errors"]}, limited=True)
            now = clock_now()
            st.twin_lag_max = max(st.twin_lag_max, now - t_rx)
            if now > t_end:
                return

    def _poll_until(self, st: RunState, deadline: float, drain: bool = True) -> bool:
        """Handle received frames until ``deadline`` (clock s): blocking receive with a
        timeout, then spinning on non-blocking receives for the last ``spin_s``. When already
        late, drain what has arrived (up to 256 frames) without blocking, unless not ``drain``.
        False when frames may be left over (a backlog after a stall)."""
        clock = self.clock
        spin = self.opt.spin_s if clock.real_time else 0.0  # simulated time: nothing to spin on
        recv, bus, now = clock.recv, self.bus, clock.now
        drained = 0
        while True:
            rem = deadline - now()
            late = rem <= 0
            if late and not drain:
                return False
            try:
                msg = recv(bus, rem - spin if rem > spin else 0.0)
            except (can.CanError, OSError) as exc:
                self._can_error(st, f"receive failed: {exc}")
                if late:
                    return True
                clock.sleep_until(now() + 0.0002)
                continue
            if msg is None:
                if late:
                    return True
                continue
            self._handle(st, msg, now())
            if late:
                drained += 1
                if drained >= 256:
                    return False

    # -- safety ------------------------------------------------------------------------------
    def _check(self, st: RunState, late: float, now: float) -> bool:
        """Stall, E-stop, stop request, the rig's own stop, at a wake-up ``late`` [s] after its
        deadline; False when the run ends here."""
        safety = self.safety
        if st.mode == "run" and (stop := safety.stall(st.next_k, late)):
            self.controlled_stop(st, *stop)
        if self._estop.is_set() and st.mode != "estop":
            st.mode = Mode.ESTOP
            st.end_reason = EndReason.ESTOP
            self._send(st, self._command(st, C.CMD_ESTOP))
            self._event(st, "estop", "error", "E-stop: E-STOP sent, run ends", {})
            return False
        if st.mode == "run" and self._stop_req.is_set():
            self.controlled_stop(st, EndReason.STOP_REQUESTED, "stop requested")
        if st.rig_stopped:
            if st.end_reason == "completed":
                st.end_reason = EndReason.UNDERRUN
            return False
        return True

    def controlled_stop(self, st: RunState, reason: str, message: str,
                        data: dict[str, Any] | None = None) -> None:
        """Begin the controlled stop (ramp to hold) with ``end_reason`` ``reason``, once."""
        if st.mode != "run":
            return
        st.mode = Mode.RAMP_TO_HOLD
        st.end_reason = reason
        self._event(st, reason, "error" if reason != EndReason.STOP_REQUESTED else "info",
                    f"{message}: controlled stop, ramp to hold", data)

    # -- the stream ------------------------------------------------------------------------------
    def send_upto(self, st: RunState, target: int) -> None:
        """Send the setpoints ``next_k .. target`` (in blocks on CAN FD, :meth:`Codec.
        encode_setpoints`) and log them; END once the motion is over."""
        motion = st.motion
        recs: list[dict[str, Any]] = []
        while st.next_k <= target:
            k = st.next_k
            prev = motion.cmd  # advance() replaces the list, never edits it
            nxt = motion.advance(st.mode, k)
            if nxt is None:
                st.stream_done = True
                break
            if nxt[0] != st.mode:  # at rest after the controlled stop
                st.mode = nxt[0]
                self._event(st, "hold", "info", "holding", {"ux": prev[0], "uy": prev[1]})
            st.k, st.cycle = k, nxt[1]
            cmd = motion.cmd
            recs.append(Setpoint(seq=k, t=k * self.dt, ux=cmd[0], uy=cmd[1], W=cmd[2],
                                 mode=st.mode, cycle=st.cycle).to_message())  # type: ignore[arg-type]
            st.next_k = k + 1
        if recs:
            frames = self.codec.encode_setpoints(recs[0]["seq"],
                                                 [(r["ux"], r["uy"], r["W"]) for r in recs])
            for fr in frames:
                self._send(st, fr)
            # the log's setpoint is the one sent: the frame's values, as the rig decodes them
            for rec, (ux, uy, W) in zip(recs, self.codec.sent_setpoints(frames), strict=True):
                rec["ux"], rec["uy"], rec["W"] = ux, uy, W
            t_sent = self.clock.now()
            sinks = st.records
            recording = bool(sinks)
            for rec in recs:
                k = rec["seq"]
                st.sent_time[k & 0xFFFF] = (k, t_sent)
                if st.clock is None:
                    st.deferred.append((rec, t_sent))
                elif recording:
                    sinks.log(SETPOINT_TOPIC, rec, sinks.times.to_ns(t_sent), self.rig_ns(st, k))
            st.last_sent = recs[-1]["seq"]
            st.counts["n_setpoints"] += len(recs)
        if st.stream_done:
            st.t_end = self.clock.now()
            self._send_end(st)

    def _send_end(self, st: RunState) -> None:
        self._send(st, self._command(st, C.CMD_END, st.last_sent % 65536))
        st.next_resend = self.clock.now() + _RESEND_S

    def _top_up(self, st: RunState, now: float) -> None:
        """Send what the look-ahead asks for at the rig's current tick (in mode ``run`` no
        further than the source has, :meth:`~rig_bridge.playback.source.SetpointSource.
        available`)."""
        assert st.clock is not None
        consumed = max(st.last_meas, st.reports.tick) + 1
        run = st.mode == "run"
        target = self.window.target(st.clock.tick(now), consumed, capped=run)
        self.send_upto(st, self.source.available(target) if run else target)

    def _start_stream(self, st: RunState) -> None:
        """Pre-fill the rig's buffer (setpoints 0..look_ahead), RESET before and RUN after; the
        rig's clock starts at RUN. The source's metadata goes to the log first."""
        sinks = st.records
        if sinks:
            for name, data in self.source.metadata().items():
                sinks.add_metadata(name, data)
        self._send(st, self._command(st, C.CMD_RESET))
        self.send_upto(st, self.window.look_ahead)
        st.t_run = self.clock.now()  # before RUN leaves: the rig cannot start earlier
        self._send_run(st)
        st.clock = RigClock(self.opt.rate, st.t_run)
        st.last_meas_time = st.t_run
        if sinks:
            to_ns = sinks.times.to_ns
            st.run_ns = to_ns(st.t_run)
            sinks.add_metadata("rig_clock", {"run_time_ns": str(st.run_ns),
                                             "rate_Hz": float(self.opt.rate)})
            for rec, t_sent in st.deferred:
                sinks.log(SETPOINT_TOPIC, rec, to_ns(t_sent), self.rig_ns(st, rec["seq"]))
        st.deferred.clear()

    def _send_run(self, st: RunState) -> None:
        self._send(st, self._command(st, C.CMD_RUN, int(round(self.opt.rate))))
        st.next_resend = self.clock.now() + _RESEND_S

    def _resend(self, st: RunState, now: float) -> None:
        """RUN until the first measurement, END until the last one (lossy buses)."""
        if now < st.next_resend:
            return
        if st.last_meas < 0 and not st.stream_done:
            self._send_run(st)
        elif st.stream_done and st.last_meas < st.last_sent:
            self._send_end(st)

    def _finished(self, st: RunState, now: float) -> bool:
        """After END: the last measurement is in and the twin has caught up (or ``drain_s``
        plus the look-ahead has passed, or the rig has stopped)."""
        if st.last_meas >= st.last_sent and not st.pending:
            return True
        wait = self.window.look_ahead * self.dt + self.opt.drain_s
        return st.rig_stopped or now > st.t_end + wait

    # -- main loop ---------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Run the protocol; returns the summary (also written to the log). The log is finished in
        a ``finally``, so a normal stop or an exception leaves a complete file."""
        st = self.state = self._new_run()
        o, p = self.opt, self.protocol
        old_switch = sys.getswitchinterval()
        gc_was_enabled = gc.isenabled()
        wall0, cpu0 = time.perf_counter(), time.process_time()
        try:
            self._wait_for_rig(st)  # the log is created once the rig has answered, never before
            self._open_sinks(st)
            if st.records:
                self._event(st, "rig_status", "info", f"rig state {st.rig_state}",
                            {"state": st.rig_state})
            if o.realtime:
                why = set_realtime()
                self._event(st, "realtime", "info" if not why else "warning",
                            "SCHED_FIFO control thread" if not why else f"no SCHED_FIFO: {why}")
            if self.clock.real_time:  # simulated time has no pauses to avoid (0.1 s each)
                gc.collect()
                gc.freeze()
            gc.disable()  # no collector pauses in the loop (its objects are acyclic)
            if self.clock.real_time:  # the latency of the loop; simulated time has none
                sys.setswitchinterval(o.switch_interval_s)
            self._event(st, "limit_check", "info", "protocol within rig limits", self.peaks)
            self._event(st, "start", "info", f"replay '{p.name}' at {o.rate:g} Hz",
                        {"n_steps": p.n_steps, "duration_s": p.duration,
                         "look_ahead_s": self.window.look_ahead * self.dt})
            self._start_stream(st)
            self._loop(st)
        except BaseException:
            if st.end_reason == "completed":
                st.end_reason = EndReason.ERROR
            raise
        finally:
            try:
                stop = C.CMD_ESTOP if st.end_reason == "estop" else C.CMD_STOP
                for _ in range(2):
                    self._send(st, self._command(st, stop))
                now = self.clock.now
                t_end = now() + o.drain_s
                # collect the outstanding measurements (up to drain_s)
                while now() < t_end and st.last_meas < st.last_sent:
                    self._poll_until(st, min(t_end, now() + 0.01))
                self._sink_work(st, math.inf)
            finally:
                sys.setswitchinterval(old_switch)
                if o.realtime:
                    clear_realtime()
                if gc_was_enabled:
                    gc.enable()
                gc.unfreeze()
                summary = self._finish(st, time.perf_counter() - wall0,
                                       time.process_time() - cpu0)
        return summary

    def _finish(self, st: RunState, wall: float, cpu: float) -> dict[str, Any]:
        """The summary (with the source's fields, :meth:`~rig_bridge.playback.source.
        SetpointSource.finish`): logged as the final event and as the log's ``summary``
        metadata; the sinks finished. A completed run that lost more than ``max_loss`` of its
        measurements ends ``measurement_loss``."""
        extra = self.source.finish(st, st.records)
        tail = st.last_sent - st.last_meas  # sent, never answered: the end of the run too
        if tail > 0:
            st.counts["seq_gaps"] += tail
            self._event(st, "seq_gap", "warning", f"{tail} measurement(s) missing after seq "
                        f"{st.last_meas} (the end of the run)",
                        {"missing": tail, "total_missing": st.counts["seq_gaps"],
                         "count": st.counts["seq_gaps"], "at_end": True})
        lost = measurement_loss(st.counts)
        if st.end_reason == "completed" and lost > self.opt.max_loss:
            st.end_reason = EndReason.MEASUREMENT_LOSS
            self._event(st, "measurement_loss", "error", f"{100 * lost:.1f} % of the measurements"
                        f" lost (max_loss {100 * self.opt.max_loss:g} %)", {"loss": lost})
        summary = st.summary(wall, cpu, self.opt.rate, self.protocol, self.log_path or "",
                             self.window.look_ahead)
        summary["clock"] = self.clock.name
        # python-can's virtual bus is one process's: the simulated rig shares this one
        one_process = self.clock.real_time and self.bus_info.get("interface") == "virtual"
        summary["deadline_note"] = deadline_note(summary, one_process)
        done = st.end_reason == "completed"
        self._event(st, "stop" if done else "summary", "info" if done else "warning",
                    f"end: {st.end_reason}", summary)
        if st.records:
            st.records.finish({k: v for k, v in summary.items()
                             if isinstance(v, (int, float, str))})
        if st.logger:
            summary["log_messages"] = st.logger.n_written
            if st.logger.error:
                summary["log_error"] = repr(st.logger.error)
        summary.update(extra)
        return summary

    def _wait_for_rig(self, st: RunState) -> None:
        """Wait up to ``wait_for_rig_s`` for a rig heartbeat before sending anything."""
        wait = self.opt.wait_for_rig_s
        if wait <= 0:
            return
        now = self.clock.now
        t_end = now() + wait
        while st.rig_state < 0:
            if now() > t_end:
                st.end_reason = EndReason.NO_RIG
                raise RigTimeoutError(wait, f"no heartbeat from the rig within {wait:g} s"
                                      " (is vfs rig-sim / the rig controller on this bus?)")
            self._poll_until(st, now() + 0.01)

    def _loop(self, st: RunState) -> None:
        """Wake up every poll interval (handling what arrives meanwhile): account for lateness,
        run the safety checks, top up the stream, read the backlog of a stall, the watchdog, run
        the twin, heartbeat, progress."""
        o, step = self.opt, self.poll_s
        tol = o.miss_tolerance * step
        budget = o.twin_budget_s if o.twin_budget_s is not None else 0.5 * step
        hb_period = 1.0 / o.heartbeat_Hz if o.heartbeat_Hz > 0 else math.inf
        c = st.counts
        clock_now = self.clock.now
        t0 = st.t_run
        next_progress = t0
        prev_late = False
        i = 1
        while True:
            deadline = t0 + i * step
            self._poll_until(st, deadline, drain=False)
            now = clock_now()
            late = now - deadline
            c["wakeups"] += 1
            if late > tol:
                if not prev_late:
                    c["miss_bursts"] += 1  # a run of consecutive late wake-ups = one stall
                missed = int(late / step) + 1
                c["deadline_misses"] += missed
                c["wakeups"] += missed - 1
                st.late.append(late)
                self._event(st, "deadline_miss", "warning",
                            f"wake-up late by {late * 1e3:.2f} ms",
                            {"count": c["deadline_misses"], "late_s": late}, limited=True)
                i = int((now - t0) / step)  # the missed wake-ups are not made up
            prev_late = late > tol
            if not self._check(st, late, now):
                break
            if not st.stream_done:  # the stream first; the backlog of a stall after it
                self._top_up(st, now)
            if self._poll_until(st, now) and st.mode == "run" and (
                    stop := self.safety.watchdog(clock_now() - st.last_meas_time,
                                                 st.last_meas)):
                self.controlled_stop(st, *stop)  # (only once the backlog is read)
            self._resend(st, now)
            # the twin yields to the stream: none at a late wake-up (it catches up later)
            self._sink_work(st, math.inf if st.stream_done else 0.0 if prev_late else budget)
            if now >= st.next_hb:
                st.next_hb = now + hb_period
                self._send(st, self.codec.encode_heartbeat(
                    "bridge", st.hb_seq, _HB_STATE.get(st.mode, 0),
                    c["malformed_frames"] + c["can_errors"]))
                st.hb_seq += 1
            if self.progress and now >= next_progress:
                next_progress = now + o.progress_interval_s
                self.progress(st.status(self.protocol))
            if st.stream_done and self._finished(st, clock_now()):
                break
            i += 1



def run_on_bus(make: Callable[[can.BusABC], Bridge], bus: can.BusABC | None,
               interface: str | None = None, channel: str | None = None,
               bitrate: int | None = None, fd: bool = False) -> dict[str, Any]:
    """The summary of the bridge ``make`` builds on ``bus`` (None: one opened from
    ``interface`` / ``channel`` / ``bitrate``, shut down at the end), run by this thread as a
    member of the bridge's clock (:meth:`~rig_bridge.clock.Clock.join` before, ``leave``
    after)."""
    from ..link.transport import open_bus

    the_bus = open_bus(interface, channel, bitrate, fd=fd) if bus is None else bus
    try:
        br = make(the_bus)
        br.clock.join()
        try:
            return br.run()
        finally:
            br.clock.leave()
    finally:
        if bus is None:
            the_bus.shutdown()


__all__ = ["Assembly", "Bridge", "BridgeOptions", "Motion", "RunState", "Safety",
           "log_metadata", "measurement_loss", "run_on_bus"]
