"""Safety of a replay: the thresholds and checks that call for a controlled stop (:class:`Safety`)
and the commanded motion with its controlled stop (:class:`Motion`). Pure logic (SI units); the
bridge (:mod:`rig_bridge.playback.bridge`) acts on the verdicts.

The controlled stop is the bridge's: the commanded motion decelerates at ``stop_decel`` to rest
and holds, streamed like the protocol (it begins after the setpoints already streamed ahead).
The rig has its own stop for when the stream itself fails (:mod:`rig_bridge.link.controller`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bearing_model.io.rig_codes import EndReason

from .rig import RigLimits
from .schedules import Protocol

#: A controlled-stop verdict: ``(reason, message, event data)``.
Stop = tuple[str, str, dict[str, Any]]


@dataclass(frozen=True, slots=True)
class Safety:
    """Safety thresholds of a run (SI) and the checks that call for a controlled stop."""

    watchdog_s: float  # longest time without a complete measurement [s]
    trip_force_N: float  # measured |F| trip [N]
    trip_displacement_m: float  # measured max(|ux|, |uy|) trip [m]
    stop_decel: float  # deceleration of the controlled stop [m/s^2]
    max_late_s: float | None = None  # stall: a tick later than this [s]; None = catch up

    @classmethod
    def of(cls, opt: Any, limits: RigLimits) -> Safety:
        """The options (a :class:`~rig_bridge.playback.bridge.BridgeOptions`) where given, else the
        rig's limits (stop at half its a_max)."""
        return cls(
            opt.watchdog_s if opt.watchdog_s is not None else limits.watchdog_s,
            opt.trip_force_N if opt.trip_force_N is not None else limits.trip_force_N,
            (opt.trip_displacement_m if opt.trip_displacement_m is not None
             else limits.trip_displacement_m),
            opt.stop_decel or 0.5 * limits.a_max_m_s2, opt.max_late_s)

    def trip(self, ux: float, uy: float, Fx: float, Fy: float) -> Stop | None:
        """Force or displacement trip on a measurement ([m], [N])."""
        F = math.hypot(Fx, Fy)
        if F > self.trip_force_N:
            return (EndReason.TRIP_FORCE, f"|F| = {F:.4g} N exceeds trip {self.trip_force_N:.4g} N",
                    {"F": F})
        u = max(abs(ux), abs(uy))
        if u > self.trip_displacement_m:
            return (EndReason.TRIP_DISPLACEMENT,
                    f"|u| = {u:.4g} m exceeds trip {self.trip_displacement_m:.4g} m",
                    {"ux": ux, "uy": uy})
        return None

    def stall(self, k: int, late: float) -> Stop | None:
        """Tick ``k`` sent ``late`` [s] after its deadline: later than ``max_late_s``?"""
        if self.max_late_s is None or not late > self.max_late_s:
            return None
        return (EndReason.STALL, f"bridge stalled: tick {k} late by {late * 1e3:.0f} ms"
                f" (max_late {self.max_late_s * 1e3:.0f} ms)", {"late_s": late})

    def watchdog(self, silent_s: float, last_seq: int) -> Stop | None:
        """No complete measurement for ``silent_s`` [s] (the last was tick ``last_seq``)."""
        if not silent_s > self.watchdog_s:
            return None
        return (EndReason.WATCHDOG, f"no measurement for {silent_s * 1e3:.0f} ms"
                f" (watchdog {self.watchdog_s * 1e3:.0f} ms)", {"last_seq": last_seq})


class Motion:
    """The commanded motion ``cmd`` = (ux, uy [m], W [N]) tick by tick: the protocol's samples
    in mode ``run``; in ``ramp_to_hold`` the commanded velocity ``vel`` [m/s] decreases by
    ``decel * dt`` per tick along its direction, to rest (mode ``hold``); then it stands still
    for ``hold_ticks`` ticks."""

    __slots__ = ("_decel", "_dt", "_hold_ticks", "cmd", "hold_until", "protocol", "vel")

    def __init__(self, protocol: Protocol, decel: float, dt: float, hold_ticks: int) -> None:
        self.protocol = protocol
        self._decel = decel
        self._dt = dt
        self._hold_ticks = hold_ticks
        self.cmd = [0.0, 0.0, float(protocol.W[0])]
        self.vel = [0.0, 0.0]
        self.hold_until = -1

    def advance(self, mode: str, k: int) -> tuple[str, int] | None:
        """Move ``cmd`` to tick ``k`` in ``mode``; ``(mode, protocol cycle)`` (0 outside the
        protocol; ``ramp_to_hold`` turns ``hold`` at rest), or ``None`` when the run is over."""
        cmd, vel, dt = self.cmd, self.vel, self._dt
        if mode == "run":
            p = self.protocol
            if k >= p.n_steps:
                return None
            new = [float(p.ux[k]), float(p.uy[k]), float(p.W[k])]
            self.vel = [(new[0] - cmd[0]) / dt, (new[1] - cmd[1]) / dt]
            self.cmd = new
            return mode, int(p.cycle[k])
        if mode == "ramp_to_hold":
            sp = math.hypot(*vel)
            ns = max(0.0, sp - self._decel * dt)
            f = ns / sp if sp > 0 else 0.0
            self.vel = vel = [vel[0] * f, vel[1] * f]
            self.cmd = [cmd[0] + vel[0] * dt, cmd[1] + vel[1] * dt, cmd[2]]
            if ns == 0.0:
                self.hold_until = k + self._hold_ticks
                return "hold", 0
            return mode, 0
        if k >= self.hold_until:  # hold
            return None
        self.cmd = list(cmd)
        return mode, 0


__all__ = ["Motion", "Safety", "Stop"]
