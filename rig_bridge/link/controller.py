"""The rig controller's side of the setpoint stream: the receive buffer and the command it plays.

Pure logic, no I/O and no clock of its own: :class:`rig_bridge.sim.simulator.RigSimulator` calls it
from its periodic loop (docs/rig.md, "Rig clock and setpoint stream"). SI units (m, m/s, m/s^2, N,
s).

The rig's clock: tick ``j`` at rig time ``t_j = j / rate`` since RUN. At tick ``j`` the
controller samples its sensors (measurement ``j``) and takes setpoint ``j + 1`` from the buffer as
the command for the period ``(t_j, t_{j+1}]``: the command passes through setpoint ``k`` at
``t_k``. Setpoint ``k`` therefore has to be there by ``t_{k-1}`` (its arrival time, the bus's
receive timestamp, is compared with that due time, so the verdict does not depend on when the
simulating process got round to it).

- A setpoint that is missing while a later one is there (a lost frame) is interpolated linearly
  between its neighbours (``interpolated``): not an underrun.
- **Underrun** (nothing for ``k`` or later): the command goes on at constant velocity (no step in
  velocity; the commanded acceleration falls to 0, never beyond the protocol's own) for up to
  ``extrapolate_s``. If setpoints arrive again within that time, the command blends back onto
  the stream with a cubic (Hermite) offset whose acceleration stays below ``blend_accel``. After
  ``extrapolate_s`` the rig decelerates on its own at ``stop_decel`` to rest and holds there,
  ignoring the stream until RESET (a killed or frozen PC never leaves the actuator moving).
  Every tick without its setpoint counts in ``underruns`` (until the rig is at rest).
- The end of the stream (``end_seq``, from the bridge's END command) is no underrun: the rig holds
  at the last setpoint (decelerating first if the stream ended in motion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: A buffered setpoint: ux, uy [m], W [N], arrival time [s, the caller's clock].
Item = tuple[float, float, float, float]


class SetpointBuffer:
    """The rig's receive buffer of setpoints, keyed by their unwrapped ``seq``.

    ``capacity``: setpoints it holds beyond the one being played; ``modulo``: the bus's ``seq``
    counts modulo this (256 classic, 65536 FD). A frame's ``seq`` is unwrapped against the
    highest one received (the stream is sent in order)."""

    __slots__ = ("capacity", "counts", "high", "items", "modulo")

    def __init__(self, capacity: int, modulo: int) -> None:
        self.capacity = capacity
        self.modulo = modulo
        self.items: dict[int, Item] = {}
        self.high = -1  # highest seq received (unwrapped); -1 = none since RESET
        self.counts = {"received": 0, "late": 0, "stale": 0, "duplicate": 0, "overflow": 0}

    def reset(self) -> None:
        self.items.clear()
        self.high = -1

    def unwrap(self, seq: int) -> int:
        """The full seq of a frame's ``seq`` (mod ``modulo``): the one nearest above the highest
        received (within half the modulo; else an old frame, below it)."""
        if self.high < 0:
            return seq % self.modulo
        nxt = self.high + 1
        S = nxt + ((seq - nxt) % self.modulo)
        return S - self.modulo if S - self.high > self.modulo // 2 else S

    def add(self, seq: int, ux: float, uy: float, W: float, arrival: float, taken: int) -> str:
        """Store a received setpoint (``seq`` as on the bus); ``taken``: the highest seq the rig
        already took. Returns ``"ok"`` or why it was dropped (``stale``, ``duplicate``,
        ``overflow``), each counted."""
        S = self.unwrap(seq)
        if S <= taken:
            why = "stale"
        elif S > taken + self.capacity + 1:
            why = "overflow"
        elif S in self.items:
            why = "duplicate"
        else:
            self.items[S] = (ux, uy, W, arrival)
            self.high = max(self.high, S)
            self.counts["received"] += 1
            return "ok"
        self.counts[why] += 1
        return why

    def take(self, k: int, due: float) -> Item | None:
        """Setpoint ``k`` if it arrived by ``due``, removed from the buffer (as is anything older);
        ``None`` if it is missing or came too late (counted ``late``)."""
        items = self.items
        item = items.pop(k, None)
        if len(items) and min(items) < k:
            for s in [s for s in items if s < k]:
                del items[s]
        if item is not None and item[3] > due:
            self.counts["late"] += 1
            return None
        return item

    def next_after(self, k: int, due: float) -> tuple[int, Item] | None:
        """The lowest buffered seq above ``k`` that arrived by ``due``."""
        best: tuple[int, Item] | None = None
        for s, item in self.items.items():
            if s > k and item[3] <= due and (best is None or s < best[0]):
                best = (s, item)
        return best

    def level(self, k: int) -> int:
        """Setpoints buffered beyond ``k`` (the one being played): ``high - k``, at least 0."""
        return max(0, self.high - k)


@dataclass(slots=True)
class Command:
    """The command of one control period: position ``x, y`` [m] reached at its end, velocity
    ``vx, vy`` [m/s] (the servo's feed-forward), vertical load ``W`` [N]; ``underrun``: the
    period had no setpoint."""

    x: float
    y: float
    vx: float
    vy: float
    W: float
    underrun: bool = False


class Player:
    """The command the rig plays from its :class:`SetpointBuffer`, tick by tick (``dt`` [s]),
    and its underrun policy (see the module docstring). ``state``: ``play``, ``extrapolate``,
    ``stopping`` (decelerating on its own), ``hold``; ``stop_reason``: why it stopped
    (``underrun``, ``command``, ``end``, ``estop``)."""

    def __init__(self, dt: float, extrapolate_s: float, stop_decel: float,
                 blend_accel: float) -> None:
        self.dt = dt
        self.extrapolate_s = extrapolate_s
        self.stop_decel = stop_decel
        self.blend_accel = blend_accel
        self.state = "play"
        self.stop_reason = ""
        self.x, self.y, self.vx, self.vy, self.W = 0.0, 0.0, 0.0, 0.0, 0.0
        self.k_ref = 0  # seq of the last reference (setpoint or interpolated) played
        self.ref = (0.0, 0.0, 0.0)
        self.end_seq: int | None = None
        self.underruns = 0  # ticks without a setpoint, until at rest
        self.underrun_events = 0  # underrun episodes
        self.interpolated = 0
        self.first_underrun_tick: int | None = None
        self.stop_tick: int | None = None  # tick at which the rig began to stop on its own
        self._under_since = 0
        self._blend: tuple[float, float, float, float, int, int] | None = None

    def start(self, x: float, y: float, W: float) -> None:
        """Tick 0 at rest at ``(x, y)`` [m] under ``W`` [N] (setpoint 0)."""
        self.x, self.y, self.W = x, y, W
        self.vx = self.vy = 0.0
        self.k_ref, self.ref = 0, (x, y, W)
        self.state = "play"

    def begin_stop(self, reason: str, tick: int) -> None:
        """Decelerate on its own to rest and hold (latched until a new :meth:`start`)."""
        if self.state in ("stopping", "hold"):
            return
        self.state = "stopping"
        self.stop_reason = reason
        self.stop_tick = tick

    def estop(self, tick: int) -> None:
        """E-stop: the actuator brakes at its maximum (the physics); the command is dropped."""
        self.state, self.stop_reason, self.stop_tick = "hold", "estop", tick
        self.vx = self.vy = 0.0

    @property
    def moving(self) -> bool:
        return self.vx != 0.0 or self.vy != 0.0

    def step(self, j: int, buffer: SetpointBuffer, due: float) -> Command:
        """The command for the period after tick ``j`` (setpoint ``j + 1``, due by ``due``)."""
        k = j + 1
        if self.state in ("stopping", "hold"):
            return self._stop()
        if self.end_seq is not None and k > self.end_seq:
            self.begin_stop("end", j)
            return self._stop()
        ref = self._reference(k, buffer, due)
        if ref is None:
            return self._underrun(j)
        if self.state == "extrapolate":
            nxt = buffer.items.get(k + 1)
            self._start_blend(k, ref, nxt if nxt is not None and nxt[3] <= due + self.dt
                              else None)
            self.state = "play"
        x, y = ref[0], ref[1]
        if self._blend is not None:
            ox, oy = self._blend_offset()
            x, y = x + ox, y + oy
        dt = self.dt
        self.vx, self.vy = (x - self.x) / dt, (y - self.y) / dt
        self.x, self.y, self.W = x, y, ref[2]
        self.k_ref, self.ref = k, ref
        return Command(x, y, self.vx, self.vy, self.W)

    # -- the parts of a step ----------------------------------------------------------------------
    def _reference(self, k: int, buffer: SetpointBuffer, due: float
                   ) -> tuple[float, float, float] | None:
        """Setpoint ``k``, or interpolated towards a later one when ``k`` was lost."""
        item = buffer.take(k, due)
        if item is not None:
            return item[0], item[1], item[2]
        later = buffer.next_after(k, due)
        if later is None:
            return None
        m, (ux, uy, W, _) = later
        f = (k - self.k_ref) / (m - self.k_ref)
        x0, y0, W0 = self.ref
        self.interpolated += 1
        return x0 + (ux - x0) * f, y0 + (uy - y0) * f, W0 + (W - W0) * f

    def _underrun(self, j: int) -> Command:
        if self.state == "play":
            self.state = "extrapolate"
            self._under_since = j
            self.underrun_events += 1
            if self.first_underrun_tick is None:
                self.first_underrun_tick = j
            self._blend = None
        if (j - self._under_since + 1) * self.dt > self.extrapolate_s + 1e-12:
            self.begin_stop("underrun", j)
            return self._stop()
        self.underruns += 1
        self.x += self.vx * self.dt
        self.y += self.vy * self.dt
        return Command(self.x, self.y, self.vx, self.vy, self.W, underrun=True)

    def _stop(self) -> Command:
        """Speed down by ``stop_decel * dt`` along the current direction; rest -> ``hold``."""
        underrun = self.stop_reason == "underrun" and self.state == "stopping"
        sp = math.hypot(self.vx, self.vy)
        if sp > 0.0:
            ns = max(0.0, sp - self.stop_decel * self.dt)
            f = ns / sp
            self.vx, self.vy = self.vx * f, self.vy * f
            self.x += self.vx * self.dt
            self.y += self.vy * self.dt
        if not self.moving:
            self.state = "hold"
        if underrun:
            self.underruns += 1
        return Command(self.x, self.y, self.vx, self.vy, self.W, underrun=underrun)

    def _start_blend(self, k: int, ref: tuple[float, float, float], nxt: Item | None) -> None:
        """Back from an extrapolation: the offset between the extrapolated command and the
        stream (position ``o``, velocity ``d``) fades out over ``T`` with a cubic Hermite curve,
        ``T`` long enough for a peak acceleration below ``blend_accel``. The stream's velocity
        is that towards the next setpoint ``nxt`` (else the mean since the last one played)."""
        dt = self.dt
        ox, oy = self.x + self.vx * dt - ref[0], self.y + self.vy * dt - ref[1]
        if nxt is not None:
            vrx, vry = (nxt[0] - ref[0]) / dt, (nxt[1] - ref[1]) / dt
        else:
            n = max(1, k - self.k_ref)
            vrx, vry = (ref[0] - self.ref[0]) / (n * dt), (ref[1] - self.ref[1]) / (n * dt)
        dx, dy = self.vx - vrx, self.vy - vry
        o, d, a = math.hypot(ox, oy), math.hypot(dx, dy), self.blend_accel
        # peak |o''| <= 6 |o| / T^2 + 4 |d| / T: each term below a / 2
        T = max(10 * dt, math.sqrt(12.0 * o / a), 8.0 * d / a)
        steps = int(math.ceil(T / dt))
        self._blend = (ox, oy, dx, dy, steps, 0)

    def _blend_offset(self) -> tuple[float, float]:
        assert self._blend is not None
        ox, oy, dx, dy, n, i = self._blend
        s = i / n
        T = n * self.dt
        h0 = 1.0 - 3.0 * s * s + 2.0 * s * s * s
        h1 = T * (s - 2.0 * s * s + s * s * s)
        self._blend = None if i + 1 > n else (ox, oy, dx, dy, n, i + 1)
        return ox * h0 + dx * h1, oy * h0 + dy * h1


__all__ = ["Command", "Player", "SetpointBuffer"]
