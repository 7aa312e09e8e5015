"""Simulated bearing tester (``vfs rig-sim``): a servo-controller with its own clock.

Like a real controller the rig runs a periodic loop at the control rate: tick ``j`` at rig time
``t_rig = j / rate`` since the RUN command. At each tick it samples its sensors and sends the
measurement frames of seq ``j``, takes setpoint ``j + 1`` from its receive buffer
(:mod:`rig_bridge.link.controller`: buffer, interpolation of lost frames, underrun policy) and moves
the actuator over the next period; every ``status_interval_s`` it reports its tick, buffer level
and underrun count (``RIG_STATUS``). A stalled PC therefore does not pause the simulated world:
the rig plays on from its buffer and, when that runs dry, extrapolates briefly, then decelerates
to hold on its own (``rig.controller``: ``extrapolate_s``, ``stop_decel_m_s2``).

Timing: the physics advances exactly ``1 / rate`` per tick (``servo_substeps`` internal steps);
whether a setpoint was there in time is judged from the bus's receive timestamp against the
tick's nominal time, so the rig behaves as a hard real-time controller would even when the OS
delays this process (its frames then leave late, in a burst: ``late_ticks`` counts that). In
the bridge's own process (``run_simulated``) a stall stops both, so there the rig's clock pauses
for stalls longer than ``pause_on_stall_s`` (``paused_s`` in the counters). The rig keeps time by a
:mod:`rig_bridge.clock` clock: the real one (``perf_counter``) unless given one (a
:class:`~rig_bridge.clock.VirtualClock` shared with the bridge: simulated time).

The specimen is a bearing description (its *true* properties) simulated with
``bearing_model.VFSBearing`` (on the compiled element where it applies). The rig adds (see
:class:`~rig_bridge.rig.RigDescription`):

- actuator tracking: per horizontal axis a 2nd-order servo with velocity feed-forward
  (``bandwidth_Hz``, ``damping``), saturated at 1.2 x the rig's velocity and acceleration limits;
  vertical load: first-order lag ``vertical_tau_s``;
- measured force = bearing force + platen inertia + rig friction (``rig_effects``), sensor noise
  (Gaussian, ``noise_*``) and DBC quantisation (the CAN encoding);
- optional cycle-to-cycle friction drift (seed Sec. 2.4: the variable friction is visible in the
  first cycle and fades in later ones): each ring's friction moves towards the rings' mean by the
  fraction ``friction_drift`` per cycle, ``mu_i = mean + (mu_i0 - mean) (1 - drift)^n``, with
  ``n`` = sliding path / (4 x peak displacement so far), applied in quarter-cycle steps;
- frictional heating of a specimen with a ``ptv`` friction law (issue 17): the element's own
  surface temperature (Kumar's heat solution, in the element's state); the rig's temperature
  channel carries a sensor's view of it (assumption: a thermocouple under the sliding surface,
  a first-order lag ``temperature_lag_s`` and Gaussian noise ``temperature_noise_K``, clipped to
  the DBC channel's range). Without a ``ptv`` law the channel keeps its former stand-in
  (``temperature0`` + dissipated work / 20 kJ/K). ``friction_drift`` stays a separate effect
  (transfer film, wear), applied on top of the heating;
- optional frame loss (probability per frame, both directions), bus silence windows (nothing
  received or sent), malformed frames (for the fault tests).

It runs until a STOP command (unless ``exit_on_stop`` is false; at rest first) or until no frame
arrived for ``idle_timeout``.
"""

from __future__ import annotations

import math
import random
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import can

from bearing_model.bearing import VFSBearing
from bearing_model.element import Response
from bearing_model.spec import BearingSpec

from ..checks import check_sim_options
from ..clock import Clock, clock_of
from ..link import codec as C
from ..link.controller import Command, Player, SetpointBuffer
from ..realtime import clear_realtime, set_realtime
from ..rig import RigDescription, RigSource, load_rig
from ..twin import BearingSource, bearing_spec, element

#: ``--specimen`` values for an empty run (no specimen: measured force = rig effects + noise).
EMPTY = ("none", "empty")
#: Platen speed [m/s] below which the rig counts as at rest.
REST_SPEED = 1e-3


@dataclass
class SimOptions:
    """Options of the simulated rig (times [s], probabilities [-])."""

    rate: float = 1000.0
    fd: bool = False
    weight: float | None = None
    friction_drift: float = 0.0
    frame_loss: float = 0.0
    silence: list[tuple[float, float]] = field(default_factory=list)
    malformed_every: int = 0
    idle_timeout: float = 10.0
    exit_on_stop: bool = True
    heartbeat_Hz: float = 10.0
    temperature0: float = 20.0
    #: the temperature sensor of a heating (ptv) specimen: first-order lag [s], noise [K]
    temperature_lag_s: float = 1.0
    temperature_noise_K: float = 0.1
    seed: int = 1
    realtime: bool = False
    servo_substeps: int = 1
    #: None: after a stall of this process the rig catches up (its clock is wall time, like a
    #: hard real-time controller's); a time [s]: a stall longer than that pauses the rig's clock
    #: (the rig in the bridge's process, ``run_simulated``: a stall there stalls both)
    pause_on_stall_s: float | None = None


class RigPhysics:
    """Specimen + actuator + rig effects; deterministic for a given random generator."""

    def __init__(self, spec: BearingSpec | None, rig: RigDescription, weight: float,
                 rng: random.Random, friction_drift: float = 0.0, temperature0: float = 20.0,
                 temperature_lag_s: float = 1.0, temperature_noise_K: float = 0.1) -> None:
        self.spec0 = spec
        self.rig = rig
        self.weight = weight
        self.rng = rng
        self.drift = friction_drift
        # spec None = empty run (no specimen, or a frictionless flat dummy): rig effects only;
        # a heating specimen runs on VFSBearing, whose set_trial takes the time step
        self.heats = spec is not None and any(getattr(r.friction, "thermal", False)
                                              for r in spec.rings)
        self.el = element(spec, weight, kernel=not self.heats) if spec is not None else None
        self.T_lag = temperature_lag_s
        self.T_noise = temperature_noise_K
        self.T_surface = self.T_sensor = (
            self.el.committed.temperature(self.el.params)
            if self.heats and self.el is not None else temperature0)
        self.x = [0.0, 0.0]
        self.v = [0.0, 0.0]
        self.a = [0.0, 0.0]
        self.W = weight
        self.resp: Response | None = None
        self.T0 = temperature0
        self.work = 0.0
        self.cycles_done = 0
        self.path = 0.0
        self.u_peak = 0.0
        self._quarters = 0
        self.estop = False
        self.saturated = False
        self._base_mu = self._ring_mus(spec) if spec is not None else []
        # the servo's constants (the rig description is frozen): bandwidth [rad/s], damping,
        # the saturation limits, the vertical lag [s]; the lag's factor per time step
        lim, act = rig.limits, rig.actuator
        self._servo = (2 * math.pi * act.bandwidth_Hz, act.damping, 1.2 * lim.v_max_m_s,
                       1.2 * lim.a_max_m_s2, max(act.vertical_tau_s, 1e-9))
        self._lag: dict[float, float] = {}

    @staticmethod
    def _ring_mus(spec: BearingSpec) -> list[tuple[str, float]]:
        out = []
        for ring in spec.rings:
            d = ring.friction.to_dict()
            key = next((k for k in ("mu_max", "mu_ref") if k in d), "mu")
            out.append((key, float(d.get(key, 0.0))))
        return out

    def _apply_drift(self, el: VFSBearing) -> VFSBearing:
        """The element with the drifted ring frictions, in the state of ``el``."""
        assert self.spec0 is not None
        mus = [m for _, m in self._base_mu]
        mean = sum(mus) / len(mus)
        f = (1.0 - self.drift) ** (self._quarters / 4.0)
        d = self.spec0.to_dict()
        for ring, (key, mu0) in zip(d["rings"], self._base_mu, strict=True):
            ring["friction"][key] = mean + (mu0 - mean) * f
        new = element(BearingSpec.from_dict(d), self.weight, kernel=not self.heats)
        new.set_state(el.get_state())
        return new

    def step(self, cmd: tuple[float, float], vff: tuple[float, float], W: float, dt: float
             ) -> None:
        """Advance by ``dt`` [s] towards the command position ``cmd`` [m] with the velocity
        feed-forward ``vff`` [m/s] and the vertical load command ``W`` [N]."""
        wn, z, vmax, amax, tau = self._servo
        self.saturated = False
        for i in range(2):
            if self.estop:
                # decelerate at the actuator's maximum and hold
                a = -math.copysign(min(amax, abs(self.v[i]) / dt), self.v[i])
            else:
                a = wn * wn * (cmd[i] - self.x[i]) + 2 * z * wn * (vff[i] - self.v[i])
            if abs(a) > amax:
                a = math.copysign(amax, a)
                self.saturated = True
            v = self.v[i] + a * dt
            if abs(v) > vmax:
                v = math.copysign(vmax, v)
                self.saturated = True
            self.a[i] = (v - self.v[i]) / dt
            self.v[i] = v
            self.x[i] += v * dt
        lag = self._lag.get(dt)
        if lag is None:
            lag = self._lag[dt] = 1.0 - math.exp(-dt / tau)
        self.W += (W - self.W) * lag
        vx, vy = self.v
        if self.el is None:
            return
        el = self.el
        if self.heats:
            self.resp = el.set_trial(self.x[0], self.x[1], vx, vy, self.W, dt=dt)
            el.commit()
            self.T_surface = el.committed.temperature(el.params)
            self.T_sensor += (self.T_surface - self.T_sensor) * (
                1.0 - math.exp(-dt / max(self.T_lag, 1e-9)))
        else:
            self.resp = el.set_trial(self.x[0], self.x[1], vx, vy, self.W)
            el.commit()
        self.work += abs(self.resp.Fx * vx + self.resp.Fy * vy) * dt
        # sliding path in units of the peak displacement -> quarter cycles -> friction drift
        self.path += math.hypot(vx, vy) * dt
        self.u_peak = max(self.u_peak, math.hypot(self.x[0], self.x[1]))
        if self.u_peak > 1e-3:
            q = int(self.path / self.u_peak)
            if q > self._quarters:
                self._quarters = q
                self.cycles_done = q // 4
                if self.drift > 0:
                    self.el = self._apply_drift(el)

    def measure(self, status: int = 0) -> dict[str, float]:
        """Measured values (true + rig effects + noise), SI; ``status`` bits besides e-stop and
        saturation."""
        e = self.rig.effects
        g = self.rng.gauss
        vx, vy = self.v
        fx_rig, fy_rig = e.force(vx, vy, self.a[0], self.a[1], self.W)
        Fx = (self.resp.Fx if self.resp else 0.0) + fx_rig
        Fy = (self.resp.Fy if self.resp else 0.0) + fy_rig
        status |= (C.ST_ESTOP if self.estop else 0) | (C.ST_SATURATED if self.saturated else 0)
        return {
            "ux": self.x[0] + g(0, e.noise_u_m), "uy": self.x[1] + g(0, e.noise_u_m),
            "vx": vx + g(0, e.noise_v_m_s), "vy": vy + g(0, e.noise_v_m_s),
            "W": self.W + g(0, e.noise_W_N),
            "Fx": Fx + g(0, e.noise_F_N), "Fy": Fy + g(0, e.noise_F_N),
            "temperature": self._temperature(), "status": status,
        }


    def _temperature(self) -> float:
        """The temperature channel [degC]: the sensor's view of a heating specimen's surface
        (lagged, noisy, within the DBC range -50..355 degC), else the former stand-in."""
        if not self.heats:
            return self.T0 + self.work / 2.0e4
        return min(355.0, max(-50.0, self.T_sensor + self.rng.gauss(0, self.T_noise)))


class RigSimulator:
    """The simulated tester on a python-can bus. ``run()`` blocks; ``start()`` runs it in a
    thread; ``stop()`` ends it. Counters in :attr:`stats` (times ``*_s`` on the rig's clock;
    ``wall_s``, ``cpu_s`` real). ``clock``: what the rig keeps time by (:mod:`rig_bridge.clock`,
    default the real one)."""

    def __init__(self, bus: can.BusABC, specimen: BearingSource | None, rig: RigSource = None,
                 options: SimOptions | None = None, clock: Clock | None = None) -> None:
        self.bus = bus
        self.clock = clock_of(clock)
        self._joined = False  # start() counted the thread as a member of the clock
        self.spec: BearingSpec | None = None  # None: empty run, the rig's own effects only
        if specimen is not None and not (isinstance(specimen, str) and specimen.lower() in EMPTY):
            self.spec = bearing_spec(specimen)
        self.rig = load_rig(rig)
        self.opt = options or SimOptions()
        check_sim_options(self.opt)  # before the bus is used (rig_bridge.checks)
        self.codec = C.get_codec(self.opt.fd)
        self.rng = random.Random(self.opt.seed)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.physics: RigPhysics | None = None
        self.player: Player | None = None
        self.rate = self.opt.rate
        ctl = self.rig.controller
        self.buffer = SetpointBuffer(ctl.capacity, self.codec.seq_modulo)
        self.running = False
        self.tick = 0  # next tick to run
        self._t_run = 0.0  # perf_counter time of tick 0 (the RUN frame's arrival)
        self._t_first: float | None = None  # first setpoint (silence windows count from it)
        self._level_min = C.LEVEL_COMPLETE
        self._underrun_flag = False
        self._exit_at_rest = False
        self._cmd_prev = (0.0, 0.0)
        self._status_every = ctl.status_every(self.rate)  # ticks between RIG_STATUS (at RUN)
        # the loop's own state (_loop_start)
        self._last_rx = self._next_hb = 0.0
        self._hb_seq = 0
        self._wake = 0.0  # inline on a virtual clock: when poll() is next due
        self._wall0 = 0.0
        self.stats: dict[str, Any] = {
            "setpoints": 0, "measurements_sent": 0, "dropped_rx": 0, "dropped_tx": 0,
            "malformed_rx": 0, "malformed_tx": 0, "silenced": 0, "can_errors": 0,
            "seq_gaps": 0, "exit_reason": None, "cycles_done": 0, "estop": False,
            "ticks": 0, "t_rig_s": 0.0, "underruns": 0, "underrun_events": 0,
            "late_setpoints": 0, "interpolated": 0, "overflow": 0, "late_ticks": 0,
            "late_max_s": 0.0, "stop_reason": "", "first_underrun_s": None,
            "last_played_s": None, "stop_begin_s": None, "rest_s": None,
            "stop_decel_max_m_s2": 0.0, "final_speed_m_s": 0.0, "cpu_s": 0.0, "wall_s": 0.0,
            "cpu_fraction": 0.0, "paused_s": 0.0,
        }

    # -- control --------------------------------------------------------------------------------
    def start(self) -> RigSimulator:
        """Run the rig: in a thread of its own, or, on a clock that runs the rigs itself in
        simulated time (``VirtualClock.attach``), inline in the thread that moves the time."""
        attach = getattr(self.clock, "attach", None)
        if attach is not None:
            self._wall0 = time.perf_counter()
            self._loop_start(self.clock.now())
            self._wake = self.clock.now()
            attach(self)
            return self
        self.clock.join()  # before the thread runs: the clock waits for it from now on
        self._joined = True
        self._thread = threading.Thread(target=self.run, name="rig-sim", daemon=True)
        try:
            self._thread.start()
        except BaseException:
            self._joined = False
            self.clock.leave()
            raise
        return self

    def request_stop(self) -> None:
        """Ask the loop to end (at its next wake-up); :meth:`stop` also waits for it."""
        self._stop.set()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        detach = getattr(self.clock, "detach", None)
        if detach is not None:
            detach(self)
        if self._thread is not None:
            self._thread.join(timeout)

    def _silent(self, now: float) -> bool:
        t1 = self._t_first
        return t1 is not None and any(a <= now - t1 < a + d for a, d in self.opt.silence)

    def _send(self, f: C.Frame, now: float | None = None) -> None:
        opt = self.opt
        if opt.frame_loss and self.rng.random() < opt.frame_loss:
            self.stats["dropped_tx"] += 1
            return
        if opt.silence and self._silent(self.clock.now() if now is None else now):
            self.stats["silenced"] += 1
            return
        try:
            self.bus.send(can.Message(arbitration_id=f.arbitration_id, data=f.data,
                                      is_extended_id=False, is_fd=f.is_fd,
                                      bitrate_switch=f.is_fd))
        except (can.CanError, OSError):
            self.stats["can_errors"] += 1

    # -- loop -------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """The controller's loop in the calling thread until it ends; returns :attr:`stats`."""
        import gc

        if self.clock.real_time:  # simulated time has no pauses to avoid
            gc.collect()
        gc.disable()
        if self.opt.realtime:
            set_realtime()
        joined, self._joined = self._joined, False
        if not joined:
            self.clock.join()
        wall0, cpu0 = time.perf_counter(), time.thread_time()
        try:
            return self._run()
        finally:
            self.clock.leave()
            gc.enable()
            if self.opt.realtime:
                clear_realtime()
            st = self.stats
            st["wall_s"] = time.perf_counter() - wall0
            st["cpu_s"] = time.thread_time() - cpu0
            st["cpu_fraction"] = st["cpu_s"] / st["wall_s"] if st["wall_s"] > 0 else 0.0

    def _arrival(self, msg: can.Message, now: float) -> float:
        """The frame's arrival time on the rig's clock (the real one: the bus's receive
        timestamp on this process's perf_counter clock, :func:`rig_bridge.clock.receive_time`)."""
        return self.clock.receive_time(msg, now)

    def _run(self) -> dict[str, Any]:
        clock, bus = self.clock, self.bus
        clock_now, recv = clock.now, clock.recv
        self._loop_start(clock_now())
        while not self._stop.is_set():
            try:
                msg = recv(bus, self._wait_s(clock_now()))
                while msg is not None:
                    self._received(msg)
                    msg = recv(bus, 0.0)
            except (can.CanError, OSError):
                self.stats["can_errors"] += 1
                clock.sleep_until(clock_now() + 0.001)
            if not self._service(clock_now()):
                break
        self._loop_end()
        return self.stats

    def _loop_start(self, now: float) -> None:
        self._last_rx = now
        self._next_hb = 0.0
        self._hb_seq = 0

    def _wait_s(self, now: float) -> float:
        """How long the loop may wait for a frame at ``now``: until the next tick, at most
        50 ms."""
        wait = 0.05
        if self.running:
            wait = min(wait, max(0.0, self._due(self.tick) - now))
        return wait

    def _due(self, j: int) -> float:
        """When tick ``j`` is due (the rig's clock on this clock's time)."""
        return self._t_run + j * (1.0 / self.rate)

    def _received(self, msg: can.Message) -> None:
        now = self.clock.now
        if self._handle(msg, now()):
            self._last_rx = now()

    def _service(self, now: float) -> bool:
        """After the frames that have arrived: the ticks due at ``now``, the heartbeat, the idle
        timeout; False when the loop ends."""
        if self.running:
            pause = self.opt.pause_on_stall_s
            late = now - self._due(self.tick)
            if pause is not None and late > pause:  # this process stalled: so did the rig
                self._t_run += late
                self.stats["paused_s"] += late
            n = 0
            while self.running and now >= self._due(self.tick):
                self._tick(self.tick, now)
                self.tick += 1
                n += 1
                if n % 16 == 0:  # a long catch-up: keep reading the stream meanwhile
                    break
            if self._exit_at_rest and self._at_rest():
                self.stats["exit_reason"] = "stop"
                return False
        if self.opt.heartbeat_Hz > 0 and now >= self._next_hb:
            self._next_hb = now + 1.0 / self.opt.heartbeat_Hz
            errors = self.stats["malformed_rx"] + self.stats["can_errors"]
            self._send(self.codec.encode_heartbeat("rig", self._hb_seq, self._state(), errors),
                       now)
            self._hb_seq += 1
        if now - self._last_rx > self.opt.idle_timeout:
            self.stats["exit_reason"] = "idle"
            return False
        return True

    def _loop_end(self) -> None:
        if self.stats["exit_reason"] is None:
            self.stats["exit_reason"] = "stopped"
        self._final_stats()

    # -- inline on a virtual clock (rig_bridge.clock.VirtualClock.attach) ------------------------
    def poll(self, now: float) -> bool:
        """The loop's work at ``now`` when the clock runs the rig in the thread that moves time
        (no thread of its own): the frames that have arrived, then what is due; False when it
        ends."""
        if self._stop.is_set():
            return False
        t0 = time.perf_counter()
        recv, bus = self.clock.recv, self.bus
        try:
            msg = recv(bus, 0.0)
            while msg is not None:
                self._received(msg)
                msg = recv(bus, 0.0)
        except (can.CanError, OSError):
            self.stats["can_errors"] += 1
        go_on = self._service(now)
        # the next tick exactly (not now + a wait: no rounding can make it due before its time)
        self._wake = (min(now + 0.05, self._due(self.tick)) if self.running else now + 0.05
                      ) if go_on else math.inf
        self.stats["cpu_s"] += time.perf_counter() - t0
        return go_on

    def wake_at(self) -> float:
        """When :meth:`poll` is next due (the next tick, at most 50 ms on)."""
        return self._wake

    def ended(self) -> None:
        """The clock has detached the rig: its final counters."""
        self._loop_end()
        st = self.stats
        st["wall_s"] = time.perf_counter() - self._wall0
        st["cpu_fraction"] = st["cpu_s"] / st["wall_s"] if st["wall_s"] > 0 else 0.0

    # -- receiving --------------------------------------------------------------------------------
    def _handle(self, msg: can.Message, now: float) -> bool:
        """One received frame; False for the rig's own frames echoed back (udp_multicast)."""
        if msg.arbitration_id in C.RIG_IDS:
            return False
        st = self.stats
        if msg.is_error_frame:
            st["can_errors"] += 1
            return True
        if self.opt.frame_loss and self.rng.random() < self.opt.frame_loss:
            st["dropped_rx"] += 1
            return True
        if self.opt.silence and self._silent(now):
            st["silenced"] += 1
            return True
        try:
            name, vals = self.codec.decode(msg.arbitration_id, msg.data)
        except C.MalformedFrame:
            st["malformed_rx"] += 1
            return True
        if name in C.SETPOINT_NAMES:
            if self._t_first is None:
                self._t_first = now
            t = self._arrival(msg, now)
            for seq, ux, uy, W in self.codec.decode_setpoints(name, vals):
                st["setpoints"] += 1
                why = self.buffer.add(seq, ux, uy, W, t, self.tick if self.running else -1)
                if why == "stale":
                    st["late_setpoints"] += 1
        elif name == "CMD":
            self._command(int(vals["command"]), int(vals["arg"]), self._arrival(msg, now))
        return True

    def _command(self, cmd: int, arg: int, t: float) -> None:
        if cmd == C.CMD_RUN and not self.running:
            if arg > 0:
                self.rate = float(arg)
            self._start(t)
        elif cmd == C.CMD_RESET:
            self.running, self.physics, self.player = False, None, None
            self.buffer.reset()
            self._t_first = None
            self._exit_at_rest = False
        elif cmd == C.CMD_END and self.player is not None:
            high = self.buffer.high
            end = high + ((arg - high) % 65536) - (65536 if (arg - high) % 65536 > 32768 else 0)
            self.player.end_seq = end
        elif cmd in (C.CMD_HOLD, C.CMD_STOP):
            if self.player is not None:
                self.player.begin_stop("command", self.tick)
            if cmd == C.CMD_STOP:
                if not self.opt.exit_on_stop:
                    self._exit_at_rest = False
                elif self.running:
                    self._exit_at_rest = True
                else:
                    self.stats["exit_reason"] = "stop"
                    self._stop.set()
        elif cmd == C.CMD_ESTOP:
            self.stats["estop"] = True
            if self.physics is not None and self.player is not None:
                self.physics.estop = True
                self.player.estop(self.tick)

    def _start(self, t_run: float) -> None:
        """RUN: the rig's clock starts at the RUN frame's arrival, at rest, setpoint 0 (if it
        is there) giving the vertical load."""
        ctl = self.rig.controller
        dt = 1.0 / self.rate
        sp0 = self.buffer.take(0, math.inf)
        W = sp0[2] if sp0 is not None else (self.opt.weight or 0.0)
        self.physics = RigPhysics(self.spec, self.rig, self.opt.weight or W, self.rng,
                                  self.opt.friction_drift, self.opt.temperature0,
                                  self.opt.temperature_lag_s, self.opt.temperature_noise_K)
        self.physics.W = W
        self.player = Player(dt, ctl.extrapolate_s, ctl.stop_decel(self.rig.limits),
                             0.25 * self.rig.limits.a_max_m_s2)
        self.player.start(0.0, 0.0, W)
        self.running, self.tick, self._t_run = True, 0, t_run
        self._status_every = ctl.status_every(self.rate)
        self._level_min = C.LEVEL_COMPLETE
        self._underrun_flag = False
        self._cmd_prev = (0.0, 0.0)

    # -- one tick of the controller -------------------------------------------------------------
    def _tick(self, j: int, now: float) -> None:
        """Tick ``j``: measurement ``j``, setpoint ``j + 1`` for the next period, status."""
        ph, pl, st = self.physics, self.player, self.stats
        assert ph is not None and pl is not None
        dt = 1.0 / self.rate
        t_j = self._t_run + j * dt
        late = now - t_j
        if late > 0.5 * dt:
            st["late_ticks"] += 1
            st["late_max_s"] = max(st["late_max_s"], late)
        ended = pl.end_seq is not None and j > pl.end_seq
        if not ended:
            status = (C.ST_HOLD if pl.state == "hold" else 0) | (
                C.ST_UNDERRUN if self._underrun_flag else 0)
            for fr in self.codec.encode_measurement(j, ph.measure(status)):
                self._send(fr, now)
            st["measurements_sent"] += 1
            me = self.opt.malformed_every
            if me and j % me == me - 1:
                self._send_malformed(now)
        cmd = pl.step(j, self.buffer, t_j)
        self._underrun_flag = cmd.underrun
        if pl.state == "play":
            st["last_played_s"] = pl.k_ref * dt
        self._advance(ph, cmd, dt)
        if pl.state in ("stopping", "hold") and pl.stop_reason == "underrun":
            st["stop_decel_max_m_s2"] = max(st["stop_decel_max_m_s2"], math.hypot(*ph.a))
            if st["rest_s"] is None and pl.state == "hold" and self._at_rest():
                st["rest_s"] = (j + 1) * dt
        # the buffer level once setpoint j + 1 is taken; "complete" once the stream has ended
        done = pl.end_seq is not None and self.buffer.high >= pl.end_seq
        level = C.LEVEL_COMPLETE if done else self.buffer.level(j + 1)
        self._level_min = min(self._level_min, level)
        if j % self._status_every == 0 and not ended:
            self._send(self.codec.encode_status(j, level, self._level_min, pl.underruns), now)
            self._level_min = C.LEVEL_COMPLETE
        st["ticks"] = j + 1
        st["cycles_done"] = ph.cycles_done

    def _advance(self, ph: RigPhysics, cmd: Command, dt: float) -> None:
        """The actuator over one period, in ``servo_substeps`` steps along the command (linear
        from the previous period's command)."""
        n = max(1, int(self.opt.servo_substeps))
        x0, y0 = self._cmd_prev
        self._cmd_prev = (cmd.x, cmd.y)
        if n == 1:
            ph.step((cmd.x, cmd.y), (cmd.vx, cmd.vy), cmd.W, dt)
            return
        for i in range(1, n + 1):
            f = i / n
            ph.step((x0 + (cmd.x - x0) * f, y0 + (cmd.y - y0) * f), (cmd.vx, cmd.vy), cmd.W,
                    dt / n)

    def _send_malformed(self, now: float) -> None:
        self.stats["malformed_tx"] += 1
        bad = bytes([0xFF] * 3)
        self._send(C.Frame(C.MEAS_FORCE_ID if not self.opt.fd else C.MEAS_FD_ID, bad), now)
        self._send(C.Frame(0x555, bytes(8)), now)
        try:
            self.bus.send(can.Message(is_error_frame=True, arbitration_id=0,
                                      is_extended_id=False))
        except (can.CanError, OSError):
            self.stats["can_errors"] += 1

    def _at_rest(self) -> bool:
        ph, pl = self.physics, self.player
        if ph is None or pl is None:
            return True
        return pl.state == "hold" and math.hypot(*ph.v) < REST_SPEED

    def _final_stats(self) -> None:
        st, pl, ph = self.stats, self.player, self.physics
        dt = 1.0 / self.rate
        st["t_rig_s"] = st["ticks"] * dt
        b = self.buffer.counts
        st["late_setpoints"] += b["late"]
        st["overflow"] = b["overflow"]
        if pl is not None:
            st["underruns"] = pl.underruns
            st["underrun_events"] = pl.underrun_events
            st["interpolated"] = pl.interpolated
            st["stop_reason"] = pl.stop_reason
            if pl.first_underrun_tick is not None:
                st["first_underrun_s"] = pl.first_underrun_tick * dt
            if pl.stop_tick is not None:
                st["stop_begin_s"] = pl.stop_tick * dt
        if ph is not None:
            st["final_speed_m_s"] = math.hypot(*ph.v)

    def _state(self) -> int:
        pl = self.player
        if not self.running or pl is None:
            return 0
        state = C.HB_RUNNING
        if pl.state == "hold":
            state |= C.HB_HOLD
        if pl.stop_reason == "estop":
            state |= C.HB_ESTOP
        if pl.stop_reason == "underrun":
            state |= C.HB_UNDERRUN_STOP
        return state


__all__ = ["EMPTY", "REST_SPEED", "RigPhysics", "RigSimulator", "SimOptions"]
