"""The bridge's side of the setpoint stream: what it knows of the rig's clock and buffer.

Pure logic, no I/O (docs/rig.md, "Rig clock and setpoint stream"). Times are the PC's
``perf_counter`` seconds; the rig's clock counts ticks ``j`` at ``t_rig = j / rate`` since RUN.

- :class:`RigClock`: the rig's current tick, ``(now - offset) * rate``. The rig's clock starts
  when RUN arrives, so the time RUN was sent is an offset that never underestimates the tick;
  each report (measurement ``j`` or ``RIG_STATUS`` received at ``t``) says the rig started no
  later than ``t - j / rate``, and the smallest of all these is the offset (a rig clock running
  fast is followed; one running slow, or a rig whose frames leave late, only deepens its
  buffer, within its capacity).
- :class:`StreamWindow`: the look-ahead. The bridge keeps setpoints up to
  ``tick + 1 + look_ahead`` sent (the rig plays setpoint ``tick + 1`` in its current period),
  and, while the run is on, never more than the rig's buffer holds beyond what it reported
  consumed. A look-ahead of 1 sample is allowed (hybrid testing: the command for ``j + 2`` then
  has one period after measurement ``j``).
- :class:`RigReports`: the ``RIG_STATUS`` reports unwrapped (24-bit tick, 16-bit underrun
  count) and the stream margin, the lowest buffer level the rig saw while the stream was open.
- :class:`Assembly`: the CAN frames of one tick -> one measurement.
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import RigSettingError
from . import codec as C

#: The rounding tolerance of a tick [ticks] (:meth:`StreamWindow.target`): 1 ns at 1 kHz.
TICK_EPS = 1e-6


class RigClock:
    """The rig's tick as the PC sees it (see the module docstring): ``t_run`` [s] is when RUN
    was sent."""

    __slots__ = ("_dt", "offset", "rate")

    def __init__(self, rate: float, t_run: float) -> None:
        self.rate = rate
        self._dt = 1.0 / rate
        self.offset = t_run  # perf_counter time of the rig's tick 0, at the latest

    def report(self, tick: int, t: float) -> None:
        """Tick ``tick`` of the rig was received at ``t``."""
        off = t - tick * self._dt
        if off < self.offset:
            self.offset = off

    def tick(self, now: float) -> float:
        """The rig's tick at ``now`` (fractional; may be negative before RUN)."""
        return (now - self.offset) * self.rate


class StreamWindow:
    """The setpoints to have sent: ``look_ahead`` samples beyond the one the rig plays, and
    at most ``capacity`` beyond the last one it reported taking while the run is on."""

    __slots__ = ("capacity", "look_ahead")

    def __init__(self, look_ahead: int, capacity: int) -> None:
        if not 1 <= look_ahead < capacity:
            raise RigSettingError("look_ahead", f"{look_ahead} must be in [1, {capacity - 1}]")
        self.look_ahead = look_ahead
        self.capacity = capacity

    def target(self, tick: float, consumed: int, capped: bool = True) -> int:
        """Highest seq to have sent at the rig's ``tick`` (from :class:`RigClock`), the rig
        having reported taking setpoints up to ``consumed``; ``capped`` False: the buffer cap
        does not apply (a controlled stop streams on the bridge's clock)."""
        # a tick computed at its due time exactly can come out a rounding error below the
        # integer (a wake-up on the rig's tick, as on the virtual clock): that tick has come
        want = math.floor(tick + TICK_EPS) + 1 + self.look_ahead
        return min(want, consumed + self.capacity) if capped else want


class RigReports:
    """The rig's ``RIG_STATUS`` reports of one run, unwrapped: ``tick`` (last reported),
    ``level``, ``underruns`` (cumulative), ``margin_samples`` (lowest level while the stream was
    open, ``None`` before any report), ``n`` reports."""

    __slots__ = ("level", "margin_samples", "n", "tick", "underruns")

    def __init__(self) -> None:
        self.tick = -1
        self.level = 0
        self.underruns = 0
        self.margin_samples: int | None = None
        self.n = 0

    def add(self, vals: dict[str, Any]) -> int:
        """One decoded ``RIG_STATUS``; returns the newly reported underruns (>= 0)."""
        mod = C.STATUS_SEQ_MODULO
        seq = int(vals["seq"])
        tick = seq
        if self.tick >= 0:
            tick = self.tick + ((seq - self.tick) % mod)
            if tick - self.tick > mod // 2:
                tick -= mod
        self.tick = max(self.tick, tick)
        self.level = int(vals["level"])
        low = int(vals["level_min"])
        if low < C.LEVEL_COMPLETE:
            self.margin_samples = low if self.margin_samples is None else min(
                self.margin_samples, low)
        u = self.underruns + ((int(vals["underruns"]) - self.underruns) % 65536)
        new = u - self.underruns
        self.underruns = u
        self.n += 1
        return new


class Assembly:
    """Frame assembly: the measurement frames ``names`` of one tick, each carrying the tick
    number modulo ``modulo``, become one measurement dict of the unwrapped tick number."""

    __slots__ = ("_pending", "modulo", "names")

    def __init__(self, names: frozenset[str], modulo: int) -> None:
        self.names = names
        self.modulo = modulo
        self._pending: dict[int, dict[str, dict[str, Any]]] = {}

    def add(self, name: str, vals: dict[str, Any], last_meas: int, newest: int
            ) -> tuple[int, dict[str, Any]] | None:
        """Add decoded frame ``name``; ``(seq, merged signals)`` once its tick is complete, else
        ``None`` (also for frames that are not measurement parts). The rig answers in order, so
        the next expected seq is ``last_meas + 1``, and no answer is newer than ``newest`` (the
        rig's tick as far as the bridge can tell). Incomplete older ticks are dropped when a
        newer one completes."""
        if name not in self.names:
            return None
        mod = self.modulo
        nxt = last_meas + 1
        S = nxt + ((int(vals["seq"]) - nxt) % mod)
        while S > newest and S - mod >= 0:
            S -= mod
        pending = self._pending
        parts = pending.setdefault(S, {})
        parts[name] = vals
        if len(parts) < len(self.names):
            return None
        del pending[S]
        for old in [s for s in pending if s < S]:
            del pending[old]
        m: dict[str, Any] = {}
        for p in parts.values():
            m.update(p)
        return S, m


__all__ = ["Assembly", "RigClock", "RigReports", "StreamWindow"]
