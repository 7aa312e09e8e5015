"""The bridge: streams a protocol's setpoints over CAN at the control rate, receives the rig's
measurements, runs the bearing model on them in lockstep and logs everything to MCAP.

Loop timing: ``time.perf_counter`` deadlines ``t0 + k / rate``; while waiting for a deadline the
bus is polled (``recv(timeout)``, a short sleep) and for the last ``spin_s`` it spins on
``recv(0)``. A tick whose setpoint leaves more than ``miss_tolerance / rate`` after its deadline is
a deadline miss (counted; late ticks are not skipped, so the sequence stays continuous).

Safety (all events logged on ``/bridge/event``):

- watchdog: no complete measurement for ``watchdog_s`` -> controlled stop: the commanded motion
  decelerates at ``stop_decel`` to rest ("ramp_to_hold"), holds for ``hold_time_s``, then STOP;
- trips: measured |F| > ``trip_force_N`` or |u| > ``trip_displacement_m`` -> controlled stop;
- E-stop (:meth:`Bridge.estop`): setpoint frozen, E-STOP command frame sent, run ends;
- stall (optional ``max_late_s``): a tick later than that -> controlled stop instead of sending
  the late setpoints back-to-back (recommended on a real rig);
- CAN errors, malformed frames, sequence gaps and deadline misses are counted and never stop
  the loop.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import can
import numpy as np

from . import codec as C
from .log import EVENT_TOPIC, MEASUREMENT_TOPIC, PREDICTION_TOPIC, SETPOINT_TOPIC, McapLogger
from .protocols import Protocol, check_limits
from .rig import RIG_FRICTION_FORMULA, RigDescription

MEAS_PARTS_CLASSIC = frozenset({"MEAS_POS", "MEAS_VEL", "MEAS_FORCE"})


@dataclass
class BridgeOptions:
    """Bridge settings (SI; ``None`` = take it from the rig limits)."""

    rate: float = 1000.0
    fd: bool = False
    watchdog_s: float | None = None
    trip_force_N: float | None = None
    trip_displacement_m: float | None = None
    miss_tolerance: float = 0.5
    spin_s: float = 0.0006  # busy-wait before each tick: absorbs the OS wake-up latency
    wait_for_rig_s: float = 10.0
    hold_time_s: float = 0.2
    stop_decel: float | None = None
    drain_s: float = 1.0
    start_delay_s: float = 0.05
    heartbeat_Hz: float = 10.0
    progress_interval_s: float = 0.25
    chunk_size: int = 32 * 1024
    switch_interval_s: float = 0.0001
    event_interval_s: float = 0.1
    realtime: bool = False
    accel_window_s: float = 0.005
    max_late_s: float | None = None


def set_realtime(priority: int = 20) -> str:
    """Give the calling thread SCHED_FIFO ``priority`` (Linux, needs CAP_SYS_NICE); returns ""
    on success or the reason it failed. Only the calling (control) thread is affected."""
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return ""
    except (AttributeError, OSError) as exc:
        return str(exc)


def clear_realtime() -> None:
    import os

    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass


class Bridge:
    """One replay of ``protocol`` against the rig on ``bus`` with the model bearing ``spec``."""

    def __init__(self, bus: can.BusABC, protocol: Protocol, spec: Any, rig: RigDescription,
                 options: BridgeOptions | None = None, log_path: str | None = None,
                 progress: Callable[[dict[str, Any]], None] | None = None,
                 bus_info: dict[str, str] | None = None,
                 specimen_meta: dict[str, Any] | None = None) -> None:
        self.bus = bus
        self.protocol = protocol
        self.spec = spec
        self.rig = rig
        self.opt = options or BridgeOptions(rate=protocol.rate)
        if abs(self.opt.rate - protocol.rate) > 1e-9:
            raise ValueError("protocol must be sampled at the bridge rate")
        self.log_path = log_path
        self.progress = progress
        self.bus_info = bus_info or {}
        self.specimen_meta = specimen_meta
        self.codec = C.get_codec(self.opt.fd)
        self._estop = threading.Event()
        self._stop_req = threading.Event()
        lim = rig.limits
        o = self.opt
        self.watchdog_s = o.watchdog_s if o.watchdog_s is not None else lim.watchdog_s
        self.trip_F = o.trip_force_N if o.trip_force_N is not None else lim.trip_force_N
        self.trip_u = (self.opt.trip_displacement_m if self.opt.trip_displacement_m is not None
                       else lim.trip_displacement_m)
        self.stop_decel = self.opt.stop_decel or 0.5 * lim.a_max_m_s2
        self.peaks = check_limits(protocol, lim, spec, rig.effects)  # before anything is sent
        self.logger: McapLogger | None = None
        # counters
        self.c: dict[str, Any] = {k: 0 for k in (
            "n_setpoints", "n_measurements", "seq_gaps", "deadline_misses", "malformed_frames",
            "can_errors", "model_errors", "stale_measurements", "events", "miss_bursts")}
        self._last_event: dict[str, float] = {}
        self.rtts: list[float] = []
        self.late: list[float] = []

    # -- external commands (thread-safe) -------------------------------------------------------
    def estop(self) -> None:
        """E-stop: freeze the setpoint, send the E-STOP command, end the run."""
        self._estop.set()

    def request_stop(self) -> None:
        """Controlled stop (ramp to hold) at the next tick."""
        self._stop_req.set()

    # -- helpers ------------------------------------------------------------------------------
    def _event(self, kind: str, level: str, message: str, data: dict[str, Any] | None = None,
               limited: bool = False) -> None:
        now = time.perf_counter()
        if limited:
            last = self._last_event.get(kind, -1e9)
            if now - last < self.opt.event_interval_s:
                return
            self._last_event[kind] = now
        self.c["events"] += 1
        if self.logger:
            self.logger.log(EVENT_TOPIC, {"seq": self._k, "kind": kind, "level": level,
                                          "message": message, "data": data or {}})

    def _send(self, f: C.Frame) -> bool:
        try:
            self.bus.send(can.Message(arbitration_id=f.arbitration_id, data=f.data,
                                      is_extended_id=False, is_fd=f.is_fd,
                                      bitrate_switch=f.is_fd), timeout=0.001)
            return True
        except (can.CanError, OSError) as exc:
            self.c["can_errors"] += 1
            self._event("can_error", "warning", f"send failed: {exc}",
                        {"count": self.c["can_errors"]}, limited=True)
            return False

    def _metadata(self) -> tuple[dict[str, dict[str, Any]], list[tuple[str, str, bytes]]]:
        p = self.protocol
        lim = asdict(self.rig.limits)
        lim.update(watchdog_s=self.watchdog_s, trip_force_N=self.trip_F,
                   trip_displacement_m=self.trip_u)
        eff = asdict(self.rig.effects)
        eff["formula"] = RIG_FRICTION_FORMULA
        spec_json = json.dumps(self.spec.to_dict())
        proto_json = json.dumps(p.description, default=str)
        meta: dict[str, dict[str, Any]] = {
            "vfs_rig_log": {"format_version": "1", "producer": "vfs-twin rig_bridge",
                            "control_rate_Hz": float(self.opt.rate),
                            "can_variant": "fd" if self.opt.fd else "classic",
                            "interface": self.bus_info.get("interface", ""),
                            "channel": self.bus_info.get("channel", ""),
                            "start_time_ns": str(time.time_ns()),
                            "chunk_size": str(self.opt.chunk_size)},
            "rig_limits": lim,
            "rig_effects": eff,
            "bearing": {"name": str(self.spec.meta.get("name", "")) if hasattr(self.spec, "meta")
                        else "", "json": spec_json, "weight_N": float(p.W[0])},
            "protocol": {"name": p.name, "json": proto_json, "rate_Hz": float(p.rate),
                         "n_steps": str(p.n_steps), "duration_s": float(p.duration)},
        }
        if self.specimen_meta:
            meta["specimen"] = self.specimen_meta
        att = [
            ("bearing.json", "application/json", spec_json.encode()),
            ("protocol.json", "application/json", proto_json.encode()),
            ("rig.json", "application/json", json.dumps(self.rig.to_dict()).encode()),
            ("rig.dbc", "text/plain", self.codec.dbc_text.encode()),
        ]
        return meta, att

    # -- measurement handling -------------------------------------------------------------------
    def _handle(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame:
            self.c["can_errors"] += 1
            self._event("can_error", "warning", "CAN error frame", {"count": self.c["can_errors"]},
                        limited=True)
            return
        aid = msg.arbitration_id
        if aid in C.BRIDGE_IDS:
            return  # own frame echoed (udp_multicast)
        try:
            name, vals = self.codec.decode(aid, msg.data)
        except C.MalformedFrame as exc:
            self.c["malformed_frames"] += 1
            self._event("malformed_frame", "warning", str(exc),
                        {"id": aid, "reason": exc.reason, "count": self.c["malformed_frames"]},
                        limited=True)
            return
        if name == "HB_RIG":
            st = int(vals["state"])
            if st != self._rig_state:
                self._rig_state = st
                self._event("rig_status", "info", f"rig state {st}", {"state": st})
            return
        if name not in self._meas_names:
            return
        mod = self.codec.seq_modulo
        # unwrap: the rig answers in order, so the next expected seq is last measured + 1
        nxt = self._last_meas + 1
        S = nxt + ((int(vals["seq"]) - nxt) % mod)
        while S > self._last_sent and S - mod >= 0:
            S -= mod
        parts = self._pending.setdefault(S, {})
        parts[name] = vals
        if len(parts) < len(self._meas_names):
            return
        del self._pending[S]
        for old in [s for s in self._pending if s < S]:
            del self._pending[old]
        self._measurement(S, parts, now)

    def _measurement(self, S: int, parts: dict[str, dict[str, Any]], now: float) -> None:
        if S <= self._last_meas:
            self.c["stale_measurements"] += 1
            return
        gap = S - self._last_meas - 1
        if gap > 0:
            self.c["seq_gaps"] += gap
            self._event("seq_gap", "warning", f"{gap} measurement(s) missing before seq {S}",
                        {"missing": gap, "total_missing": self.c["seq_gaps"],
                         "count": self.c["seq_gaps"]}, limited=True)
        m: dict[str, Any] = {}
        for p in parts.values():
            m.update(p)
        dt = 1.0 / self.opt.rate
        sent = self._sent_time.get(S % 4096)
        rtt = now - sent[1] if sent is not None and sent[0] == S else float("nan")
        if rtt == rtt:
            self.rtts.append(rtt)
        ux, uy, vx, vy, W = (float(m[k]) for k in ("ux", "uy", "vx", "vy", "W"))
        Fx, Fy = float(m["Fx"]), float(m["Fy"])
        meas = {"seq": S, "t": S * dt, "ux": ux, "uy": uy, "vx": vx, "vy": vy, "W": W,
                "Fx": Fx, "Fy": Fy, "temperature": float(m.get("temperature", 0.0)),
                "status": int(m.get("status", 0)), "rtt": rtt if rtt == rtt else -1.0}
        log_ns = self.logger.perf_to_ns(now) if self.logger else 0
        if self.logger:
            self.logger.log(MEASUREMENT_TOPIC, meas, log_ns)
        self.c["n_measurements"] += 1
        # model in lockstep
        # acceleration for the rig-inertia term: backward difference of the measured velocity
        # over ~accel_window_s (a one-tick difference amplifies velocity noise by 1/dt)
        hist = self._vhist
        hist.append((S, vx, vy))
        while len(hist) > 1 and (S - hist[0][0]) * dt > self.opt.accel_window_s:
            hist.popleft()
        if len(hist) > 1:
            h = (S - hist[0][0]) * dt
            ax, ay = (vx - hist[0][1]) / h, (vy - hist[0][2]) / h
        else:
            ax = ay = 0.0
        try:
            r = self.el.set_trial(ux, uy, vx, vy, W)
            self.el.commit()
        except Exception as exc:  # model failure never stops the loop
            self.c["model_errors"] += 1
            self._event("model_error", "error", f"model step failed: {exc}",
                        {"count": self.c["model_errors"]}, limited=True)
            r = None
        if r is not None:
            frx, fry = self.rig.effects.force(vx, vy, ax, ay, W)
            ftx, fty = r.Fx + frx, r.Fy + fry
            pred = {"seq": S, "Fx": float(r.Fx), "Fy": float(r.Fy), "N": float(r.N),
                    "mu": float(r.mu), "r": float(r.r), "Fx_total": ftx, "Fy_total": fty}
            if self.logger:
                self.logger.log(PREDICTION_TOPIC, pred, log_ns)
            self._err2 += (ftx - Fx) ** 2 + (fty - Fy) ** 2
            self._err2_bearing += (r.Fx - Fx) ** 2 + (r.Fy - Fy) ** 2
            self._n_err += 1
            self._last_pred = ftx
        self._peak_F = max(self._peak_F, math.hypot(Fx, Fy))
        self._last_meas = S
        self._last_meas_time = now
        self._last_m = meas
        # trips
        if self._mode == "run":
            if math.hypot(Fx, Fy) > self.trip_F:
                self._begin_stop("trip_force", f"|F| = {math.hypot(Fx, Fy):.4g} N exceeds trip"
                                 f" {self.trip_F:.4g} N", {"F": math.hypot(Fx, Fy)})
            elif max(abs(ux), abs(uy)) > self.trip_u:
                self._begin_stop("trip_displacement", f"|u| = {max(abs(ux), abs(uy)):.4g} m"
                                 f" exceeds trip {self.trip_u:.4g} m", {"ux": ux, "uy": uy})

    def _begin_stop(self, reason: str, message: str, data: dict[str, Any] | None = None) -> None:
        if self._mode != "run":
            return
        self._mode = "ramp_to_hold"
        self.end_reason = reason
        self._event(reason, "error" if reason != "stop_requested" else "info",
                    f"{message}: controlled stop, ramp to hold", data)

    def _poll_until(self, deadline: float) -> None:
        """Handle received frames until ``deadline`` (perf_counter s): blocking receive with a
        timeout, then spinning on non-blocking receives for the last ``spin_s``. When already
        late, drain what has arrived (up to 256 frames) without blocking."""
        spin = self.opt.spin_s
        recv = self.bus.recv
        drained = 0
        while True:
            rem = deadline - time.perf_counter()
            late = rem <= 0
            try:
                msg = recv(timeout=rem - spin if rem > spin else 0.0)
            except (can.CanError, OSError) as exc:
                self.c["can_errors"] += 1
                self._event("can_error", "warning", f"receive failed: {exc}",
                            {"count": self.c["can_errors"]}, limited=True)
                if late:
                    return
                time.sleep(0.0002)
                continue
            if msg is None:
                if late:
                    return
                continue
            self._handle(msg, time.perf_counter())
            if late:
                drained += 1
                if drained >= 256:
                    return

    # -- main loop ---------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Run the protocol; returns the summary (also written to the log). The log is finished in
        a ``finally``, so a normal stop or an exception leaves a complete file."""
        from bearing_model import VFSBearing

        p = self.protocol
        dt = 1.0 / self.opt.rate
        self.el = VFSBearing(self.spec, weight=float(p.W[0]))
        self._meas_names = frozenset({"MEAS_FD"}) if self.opt.fd else MEAS_PARTS_CLASSIC
        self._pending: dict[int, dict[str, Any]] = {}
        self._sent_time: dict[int, tuple[int, float]] = {}
        self._last_sent = -1
        self._last_meas = -1
        self._vhist: deque[tuple[int, float, float]] = deque()
        self._err2 = self._err2_bearing = 0.0
        self._n_err = 0
        self._peak_F = 0.0
        self._last_pred = 0.0
        self._last_m: dict[str, Any] = {}
        self._rig_state = -1
        self._mode = "run"
        self._k = 0
        self.end_reason = "completed"
        old_switch = sys.getswitchinterval()
        gc_was_enabled = gc.isenabled()
        if self.log_path:
            meta, att = self._metadata()
            self.logger = McapLogger(self.log_path, meta, att, chunk_size=self.opt.chunk_size,
                                     realtime_priority=10 if self.opt.realtime else 0)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        try:
            if self.opt.realtime:
                why = set_realtime()
                self._event("realtime", "info" if not why else "warning",
                            "SCHED_FIFO control thread" if not why else f"no SCHED_FIFO: {why}")
            self._wait_for_rig()
            gc.collect()
            gc.freeze()
            gc.disable()  # no collector pauses in the loop (its objects are acyclic)
            sys.setswitchinterval(self.opt.switch_interval_s)
            self._event("limit_check", "info", "protocol within rig limits", self.peaks)
            self._event("start", "info", f"replay '{p.name}' at {self.opt.rate:g} Hz",
                        {"n_steps": p.n_steps, "duration_s": p.duration})
            self._send(self.codec.encode_command(0, C.CMD_RESET))
            self._send(self.codec.encode_command(1, C.CMD_RUN, int(round(self.opt.rate))))
            self._loop(dt)
        except BaseException:
            if self.end_reason == "completed":
                self.end_reason = "error"
            raise
        finally:
            try:
                for i in range(2):
                    self._send(self.codec.encode_command(2 + i, C.CMD_ESTOP
                                                         if self.end_reason == "estop"
                                                         else C.CMD_STOP))
                t_end = time.perf_counter() + self.opt.drain_s
                # collect the outstanding measurements (up to drain_s)
                while time.perf_counter() < t_end and self._last_meas < self._last_sent:
                    self._poll_until(min(t_end, time.perf_counter() + 0.01))
            finally:
                sys.setswitchinterval(old_switch)
                if self.opt.realtime:
                    clear_realtime()
                if gc_was_enabled:
                    gc.enable()
                gc.unfreeze()
                wall = time.perf_counter() - wall0
                cpu = time.process_time() - cpu0
                summary = self._summary(wall, cpu)
                self._event("stop" if self.end_reason == "completed" else "summary",
                            "info" if self.end_reason == "completed" else "warning",
                            f"end: {self.end_reason}", summary)
                if self.logger:
                    self.logger.finish({k: v for k, v in summary.items()
                                        if isinstance(v, (int, float, str))})
                    summary["log_messages"] = self.logger.n_written
                    if self.logger.error:
                        summary["log_error"] = repr(self.logger.error)
        return summary

    def _wait_for_rig(self) -> None:
        """Wait up to ``wait_for_rig_s`` for a rig heartbeat before sending anything."""
        if self.opt.wait_for_rig_s <= 0:
            return
        t_end = time.perf_counter() + self.opt.wait_for_rig_s
        while self._rig_state < 0:
            if time.perf_counter() > t_end:
                from .errors import RigError

                self.end_reason = "no_rig"
                raise RigError(f"no heartbeat from the rig within {self.opt.wait_for_rig_s:g} s"
                               " (is vfs rig-sim / the rig controller on this bus?)")
            self._poll_until(time.perf_counter() + 0.01)

    def _loop(self, dt: float) -> None:
        p = self.protocol
        n = p.n_steps
        tol = self.opt.miss_tolerance * dt
        t0 = time.perf_counter() + self.opt.start_delay_s
        self._last_meas_time = t0
        hb_every = max(1, int(round(self.opt.rate / self.opt.heartbeat_Hz)))
        hold_ticks = int(round(self.opt.hold_time_s * self.opt.rate))
        hold_until = -1
        cmd = [0.0, 0.0, float(p.W[0])]
        vel = [0.0, 0.0]
        next_progress = t0
        prev_late = False
        k = 0
        while True:
            self._k = k
            deadline = t0 + k * dt
            self._poll_until(deadline)
            now = time.perf_counter()
            late = now - deadline
            if late > tol:
                if not prev_late:
                    self.c["miss_bursts"] += 1  # a run of consecutive late ticks = one stall
                self.c["deadline_misses"] += 1
                self.late.append(late)
                self._event("deadline_miss", "warning", f"tick {k} late by {late * 1e3:.2f} ms",
                            {"count": self.c["deadline_misses"], "late_s": late}, limited=True)
            prev_late = late > tol
            # safety checks
            if (self.opt.max_late_s is not None and late > self.opt.max_late_s
                    and self._mode == "run"):
                self._begin_stop("stall", f"bridge stalled: tick {k} late by {late * 1e3:.0f} ms"
                                 f" (max_late {self.opt.max_late_s * 1e3:.0f} ms)",
                                 {"late_s": late})
            if self._estop.is_set() and self._mode != "estop":
                self._mode = "estop"
                self.end_reason = "estop"
                self._send(self.codec.encode_command(k, C.CMD_ESTOP))
                self._event("estop", "error", "E-stop: setpoint frozen, E-STOP sent", {})
                break
            if self._mode == "run":
                if self._stop_req.is_set():
                    self._begin_stop("stop_requested", "stop requested")
                elif now - self._last_meas_time > self.watchdog_s:
                    self._begin_stop("watchdog", f"no measurement for"
                                     f" {(now - self._last_meas_time) * 1e3:.0f} ms"
                                     f" (watchdog {self.watchdog_s * 1e3:.0f} ms)",
                                     {"last_seq": self._last_meas})
            # next setpoint
            if self._mode == "run":
                if k >= n:
                    break
                new = [float(p.ux[k]), float(p.uy[k]), float(p.W[k])]
                cyc = int(p.cycle[k])
            elif self._mode == "ramp_to_hold":
                sp = math.hypot(*vel)
                ns = max(0.0, sp - self.stop_decel * dt)
                f = ns / sp if sp > 0 else 0.0
                vel = [vel[0] * f, vel[1] * f]
                new = [cmd[0] + vel[0] * dt, cmd[1] + vel[1] * dt, cmd[2]]
                cyc = 0
                if ns == 0.0:
                    self._mode = "hold"
                    hold_until = k + hold_ticks
                    self._event("hold", "info", "holding", {"ux": cmd[0], "uy": cmd[1]})
            else:  # hold
                if k >= hold_until:
                    break
                new = list(cmd)
                cyc = 0
            if self._mode == "run":
                vel = [(new[0] - cmd[0]) / dt, (new[1] - cmd[1]) / dt]
            cmd = new
            for fr in self.codec.encode_setpoint(k, cmd[0], cmd[1], cmd[2]):
                self._send(fr)
            t_sent = time.perf_counter()
            self._sent_time[k % 4096] = (k, t_sent)
            self._last_sent = k
            self.c["n_setpoints"] += 1
            if self.logger:
                self.logger.log(SETPOINT_TOPIC, {"seq": k, "t": k * dt, "ux": cmd[0], "uy": cmd[1],
                                                 "W": cmd[2], "mode": self._mode, "cycle": cyc},
                                self.logger.perf_to_ns(t_sent))
            if k % hb_every == 0:
                self._send(self.codec.encode_heartbeat("bridge", k // hb_every,
                                                       {"run": 1, "ramp_to_hold": 2,
                                                        "hold": 3}.get(self._mode, 0),
                                                       self.c["malformed_frames"]
                                                       + self.c["can_errors"]))
            if self.progress and t_sent >= next_progress:
                next_progress = t_sent + self.opt.progress_interval_s
                self.progress(self._status(k, cyc))
            k += 1

    def _status(self, k: int, cyc: int) -> dict[str, Any]:
        m = self._last_m
        return {"seq": k, "n_steps": self.protocol.n_steps, "cycle": cyc,
                "n_cycles": self.protocol.n_cycles, "mode": self._mode,
                "ux": m.get("ux", 0.0), "Fx": m.get("Fx", 0.0), "Fx_pred": self._last_pred,
                "deadline_misses": self.c["deadline_misses"], "seq_gaps": self.c["seq_gaps"]}

    def _summary(self, wall: float, cpu: float) -> dict[str, Any]:
        s = dict(self.c)
        n = max(1, s["n_setpoints"])
        s["deadline_miss_rate"] = s["deadline_misses"] / n
        s["end_reason"] = self.end_reason
        s["rate_Hz"] = float(self.opt.rate)
        s["protocol"] = self.protocol.name
        s["n_steps"] = self.protocol.n_steps
        peak = self._peak_F if self._peak_F > 0 else float("nan")
        s["peak_force_N"] = self._peak_F
        s["rms_over_peak"] = (math.sqrt(self._err2 / self._n_err) / peak) if self._n_err else -1.0
        s["rms_over_peak_bearing_only"] = (math.sqrt(self._err2_bearing / self._n_err) / peak
                                           if self._n_err else -1.0)
        rt = np.array(self.rtts) if self.rtts else np.array([float("nan")])
        s["rtt_p50_s"] = float(np.percentile(rt, 50))
        s["rtt_p99_s"] = float(np.percentile(rt, 99))
        s["late_max_s"] = float(max(self.late)) if self.late else 0.0
        s["wall_s"] = wall
        s["cpu_s"] = cpu
        s["cpu_fraction"] = cpu / wall if wall > 0 else 0.0
        s["last_seq_measured"] = self._last_meas
        s["log"] = self.log_path or ""
        return s
