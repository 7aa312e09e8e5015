"""The clocks the bridge and the simulated rig keep time by (docs/rig.md, "Clocks").

Every time the bridge (:mod:`rig_bridge.playback.bridge`) and the simulated rig
(:mod:`rig_bridge.sim.simulator`) read, every wait and every receive with a timeout go through
one :class:`Clock`:

- :class:`RealClock` (the default everywhere): ``time.perf_counter``, real sleeps and the bus's
  own blocking receive, the receive time from the frame's timestamp
  (:func:`receive_time`). Nothing changes with it.
- :class:`VirtualClock`: simulated time for the bridge and the simulated rig in one process on
  python-can's ``virtual`` bus (``run_simulated(..., clock=VirtualClock())``, ``vfs replay
  --simulated --clock virtual``). The simulated rig runs inline (:meth:`VirtualClock.attach`):
  the thread that moves the time runs the rig's loop at its due times, so a replay is one
  thread. Time advances only when every thread that keeps time by the clock (its *members*,
  :meth:`VirtualClock.join`) waits and nobody has a frame to read: then at once to the earliest
  deadline. A run takes as long as its computation, not the protocol's duration, and comes out
  the same on a loaded machine as on an idle one (no deadline misses, no underruns the stream
  did not cause, frames arrive when they are sent). It checks logic (events, logs, summaries,
  safety, the twin's numbers), never timing: the real-time behaviour is what the real clock's
  tests measure (``pytest -m realtime``).

A clock is ``now()`` [s], ``sleep_until(t)``, ``recv(bus, timeout)``, ``receive_time(msg,
now)``, ``call_later(delay, fn)`` and ``join()``/``leave()`` for the threads that keep time by
it; ``real_time`` says whether it is wall time, ``name`` is ``real`` or ``virtual`` (the run
summary's ``clock``, the log's ``vfs_rig_log.clock``).
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any, Protocol

import can

from .errors import RigSettingError


def receive_time(msg: can.Message, now: float) -> float:
    """When ``msg`` arrived, on the perf_counter clock: perf_counter now less the frame's age,
    the Unix time now less python-can's ``Message.timestamp`` (the kernel's receive time for
    socketcan and udp_multicast; the send time on the in-process virtual bus). The two clocks are
    read side by side (again if a thread switch came between them), so a slewed system clock or
    a late caller does not shift the result. An implausible age (an interface whose timestamps
    count from another epoch) gives ``now`` (perf_counter when the frame was read)."""
    for _ in range(3):
        p0 = time.perf_counter()
        wall = time.time()
        p1 = time.perf_counter()
        if p1 - p0 < 5e-5:
            break
    age = wall - msg.timestamp
    return p1 - age if -1e-3 < age < 1.0 else now


class Timer(Protocol):
    """What :meth:`Clock.call_later` returns."""

    def cancel(self) -> None: ...


class Inline(Protocol):
    """A loop a :class:`VirtualClock` runs itself, in the thread that moves the time (the
    simulated rig, :class:`rig_bridge.sim.simulator.RigSimulator`): no thread of its own, no thread
    switches."""

    bus: can.BusABC  # the bus it reads: a frame waiting there makes it due at once

    def poll(self, now: float) -> bool:
        """Its work at ``now``; False when it has ended."""
        ...

    def wake_at(self) -> float:
        """When :meth:`poll` is next due."""
        ...

    def ended(self) -> None:
        """Detached (it ended, or :meth:`VirtualClock.detach`)."""
        ...


class Clock(Protocol):
    """The time of the bridge and the simulated rig (module docstring)."""

    #: wall time (True) or simulated time (False)
    real_time: bool
    #: "real" or "virtual" (the summary's ``clock``)
    name: str

    def now(self) -> float:
        """The time [s] (``perf_counter`` seconds for the real clock)."""
        ...

    def sleep_until(self, t: float) -> None:
        """Return at ``t`` (at once if it has passed)."""
        ...

    def recv(self, bus: can.BusABC, timeout: float | None) -> can.Message | None:
        """The next frame of ``bus``, waiting up to ``timeout`` [s] (None: no limit)."""
        ...

    def receive_time(self, msg: can.Message, now: float) -> float:
        """When ``msg`` (read at ``now``) arrived, on this clock."""
        ...

    def call_later(self, delay: float, fn: Callable[[], Any]) -> Timer:
        """Call ``fn`` (from another thread) ``delay`` [s] from now."""
        ...

    def join(self) -> None:
        """The calling code starts a thread (or is one) that keeps time by this clock."""
        ...

    def leave(self) -> None:
        """A thread :meth:`join` counted has finished."""
        ...


class RealClock:
    """Wall time (``time.perf_counter``): the product's clock."""

    real_time = True
    name = "real"

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, t: float) -> None:
        d = t - time.perf_counter()
        if d > 0:
            time.sleep(d)

    def recv(self, bus: can.BusABC, timeout: float | None) -> can.Message | None:
        return bus.recv(timeout=timeout)

    def receive_time(self, msg: can.Message, now: float) -> float:
        return receive_time(msg, now)

    def call_later(self, delay: float, fn: Callable[[], Any]) -> Timer:
        t = threading.Timer(delay, fn)
        t.daemon = True
        t.start()
        return t

    def join(self) -> None:
        pass

    def leave(self) -> None:
        pass


#: The clock of everything that is not given one.
REAL_CLOCK = RealClock()


class _VirtualTimer:
    __slots__ = ("cancelled",)

    def __init__(self) -> None:
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True


class VirtualClock:
    """Simulated time shared by the threads that :meth:`join` it (module docstring).

    Time moves only when every member waits (:meth:`sleep_until`, :meth:`recv` with a timeout)
    and no member has a frame waiting on the bus it reads: then the attached loops
    (:meth:`attach`) with a frame waiting run at once, else it jumps to the earliest deadline,
    timer (:meth:`call_later`) or attached loop's wake-up (in this order at a tie) and runs
    that. Between two jumps the members run in real time at
    a frozen ``now()``. A member must :meth:`leave` when it ends (else the others wait for it
    forever: :class:`RuntimeError` after ``stall_timeout_s`` of real time without progress).
    ``start``: the initial time (default: ``time.perf_counter()`` now, so that log times stay
    near the wall clock's). ``steps``: how often time moved. ``pace``: real seconds per
    simulated second; 0 (the default) runs as fast as the computation allows, 1 in lockstep with
    the wall clock (each move of the time waits until the wall clock has come as far since the
    clock was made: the same run in real time, the same events in the same order, the same
    log but for its wall times)."""

    real_time = False
    name = "virtual"

    def __init__(self, start: float | None = None, stall_timeout_s: float = 60.0,
                 pace: float = 0.0) -> None:
        self._t = time.perf_counter() if start is None else float(start)
        self.t0 = self._t
        if not (pace >= 0.0 and math.isfinite(pace)):
            raise RigSettingError("pace", f"must be finite and >= 0, got {pace!r}")
        self.pace = float(pace)
        self._wall0 = time.perf_counter()
        self._cv = threading.Condition()
        self._members = 0
        self._waiting: dict[int, tuple[float, can.BusABC | None]] = {}
        self._boxes: dict[int, deque[can.Message]] = {}
        self._timers: list[tuple[float, int, _VirtualTimer, Callable[[], Any]]] = []
        self._inline: list[Inline] = []
        self._spins = 0  # polls of attached loops without time moving (a loop that never waits)
        self._ids = itertools.count()
        self.stall_timeout_s = stall_timeout_s
        self.steps = 0

    # -- reading the time --------------------------------------------------------------------------
    def now(self) -> float:
        return self._t

    @property
    def elapsed(self) -> float:
        """Simulated seconds since the clock was made."""
        return self._t - self.t0

    # -- members ---------------------------------------------------------------------------------
    def join(self) -> None:
        with self._cv:
            self._members += 1

    def leave(self) -> None:
        with self._cv:
            self._members -= 1
            if self._members < 0:
                raise RuntimeError("VirtualClock.leave() without join()")
            self._cv.notify_all()

    def attach(self, loop: Inline) -> None:
        """Run ``loop`` inline from now on (first at its :meth:`~Inline.wake_at`)."""
        with self._cv:
            self._inline.append(loop)

    def detach(self, loop: Inline) -> None:
        """Stop running ``loop`` (if attached) and tell it (:meth:`~Inline.ended`)."""
        with self._cv:
            if loop in self._inline:
                self._inline.remove(loop)
                loop.ended()

    # -- waiting ---------------------------------------------------------------------------------
    def sleep_until(self, t: float) -> None:
        with self._cv:
            self._wait(t, None)

    def recv(self, bus: can.BusABC, timeout: float | None) -> can.Message | None:
        with self._cv:
            msg = self._take(bus)
            if msg is not None or (timeout is not None and timeout <= 0):
                return msg
            deadline = math.inf if timeout is None else self._t + timeout
            self._wait(deadline, bus)
            return self._take(bus)

    def receive_time(self, msg: can.Message, now: float) -> float:
        """Frames arrive when they are sent: time does not move while one waits to be read."""
        return now

    def call_later(self, delay: float, fn: Callable[[], Any]) -> Timer:
        tm = _VirtualTimer()
        with self._cv:
            heapq.heappush(self._timers, (self._t + delay, next(self._ids), tm, fn))
            self._cv.notify_all()
        return tm

    # -- inside the lock ---------------------------------------------------------------------------
    @staticmethod
    def _read(bus: can.BusABC) -> can.Message | None:
        """A frame of ``bus`` if one is there (an in-process bus whose frames wait in a deque,
        ``frames``: rig_bridge.link.transport.LocalBus, read directly; python-can's virtual
        bus: its queue looked at first, the cheap way to see nothing has come)."""
        frames = getattr(bus, "frames", None)
        if frames is not None:
            return frames.popleft() if frames else None
        q = getattr(bus, "queue", None)
        if q is not None and q.empty():
            return None
        return bus.recv(timeout=0.0)

    def _take(self, bus: can.BusABC) -> can.Message | None:
        box = self._boxes.get(id(bus))
        if box:
            return box.popleft()
        return self._read(bus)

    def _pending(self, bus: can.BusABC | None) -> bool:
        """A frame waits on ``bus`` (read ahead into its box, in order; an in-process bus's
        own deque is looked at instead)."""
        if bus is None:
            return False
        box = self._boxes.get(id(bus))
        if box:
            return True
        frames = getattr(bus, "frames", None)
        if frames is not None:
            return bool(frames)
        msg = self._read(bus)
        if msg is None:
            return False
        if box is None:
            box = self._boxes[id(bus)] = deque()
        box.append(msg)
        return True

    def _wait(self, deadline: float, bus: can.BusABC | None) -> None:
        token = next(self._ids)
        waiting = self._waiting
        real_limit: float | None = None  # read from the wall clock only before a real wait
        while self._t < deadline and not self._pending(bus):
            waiting[token] = (deadline, bus)
            try:
                n, members = len(waiting), self._members
                if n > members:
                    raise RuntimeError("a thread waits on a VirtualClock it has not joined"
                                       " (VirtualClock.join() before it starts)")
                if n == members:
                    if not self._runnable():
                        self._advance()
                        real_limit = None  # progress
                        continue
                    self._cv.notify_all()  # a member has a frame to read: let it run
                if real_limit is None:
                    real_limit = time.monotonic() + self.stall_timeout_s
                if not self._cv.wait(timeout=1.0) and time.monotonic() > real_limit:
                    raise RuntimeError(
                        f"VirtualClock: no progress for {self.stall_timeout_s:g} s of real time"
                        f" ({len(waiting)} of {self._members} members waiting)")
                real_limit = max(real_limit, time.monotonic() + self.stall_timeout_s)
            finally:
                del waiting[token]

    def _runnable(self) -> bool:
        """A waiting member can go on at the current time (its deadline has come or a frame
        waits for it): it has been woken and will leave its wait."""
        t, pending = self._t, self._pending
        return any(d <= t or pending(b) for d, b in self._waiting.values())

    def _advance(self) -> None:
        """Every member waits with nothing to read: an attached loop with a frame waiting runs
        now; else time moves to the earliest attached loop's wake-up, timer or deadline."""
        inline = self._inline
        for loop in inline:
            if self._pending(loop.bus):
                self._poll(loop)
                return
        waiting = self._waiting
        t_next = (next(iter(waiting.values()))[0] if len(waiting) == 1
                  else min(d for d, _ in waiting.values()))
        timers = self._timers
        while timers and timers[0][2].cancelled:
            heapq.heappop(timers)
        due = (None if not inline else inline[0] if len(inline) == 1
               else min(inline, key=lambda lp: lp.wake_at()))
        wake = math.inf if due is None else due.wake_at()
        if due is not None and wake <= t_next and (not timers or wake <= timers[0][0]):
            self._move(wake)
            self._poll(due)
        elif timers and timers[0][0] <= t_next:
            t_fire, _, tm, fn = heapq.heappop(timers)
            self._move(t_fire)
            fn()  # in the lock: a timer only sets flags (Bridge.estop)
        else:
            if math.isinf(t_next):
                raise RuntimeError("VirtualClock: every member waits without a deadline")
            self._move(t_next)
        self._cv.notify_all()

    def _move(self, t: float) -> None:
        if t > self._t:
            if self.pace:  # lockstep: not ahead of the wall clock
                d = self._wall0 + (t - self.t0) * self.pace - time.perf_counter()
                if d > 0:
                    time.sleep(d)
            self._t = t
            self.steps += 1
            self._spins = 0

    def _poll(self, loop: Inline) -> None:
        self._spins += 1
        if self._spins > 100_000:
            raise RuntimeError("VirtualClock: an attached loop runs on without time moving")
        if not loop.poll(self._t):
            self._inline.remove(loop)
            loop.ended()


class LogClock:
    """A run's log clock [ns]: the Unix time at its start plus the seconds of ``clock`` (the
    bridge's; default the real one, ``perf_counter``) since then. The MCAP log's times and the
    live stream's (:mod:`rig_bridge.sinks`)."""

    __slots__ = ("_clock", "_pc0_ns", "_t0_ns")

    def __init__(self, clock: Clock | None = None) -> None:
        self._clock = None if clock is None or clock.real_time else clock
        self._t0_ns = time.time_ns()
        self._pc0_ns = (time.perf_counter_ns() if self._clock is None
                        else round(self._clock.now() * 1e9))

    def now_ns(self) -> int:
        """Now on the log clock [ns]."""
        if self._clock is not None:
            return self._t0_ns + round(self._clock.now() * 1e9) - self._pc0_ns
        return self._t0_ns + (time.perf_counter_ns() - self._pc0_ns)

    def to_ns(self, t: float) -> int:
        """The time ``t`` [s] of the bridge's clock on the log clock [ns]."""
        return self._t0_ns + int(t * 1e9) - self._pc0_ns


def clock_of(clock: Clock | None) -> Clock:
    """``clock``, or the real clock."""
    return REAL_CLOCK if clock is None else clock


__all__ = ["REAL_CLOCK", "Clock", "Inline", "LogClock", "RealClock", "Timer", "VirtualClock",
           "clock_of"]
