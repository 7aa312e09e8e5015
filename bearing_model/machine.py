"""The machine's CPU counters (Linux ``/proc/stat``): how much of it is idle now, and how much
time the hypervisor took from it (steal). The one reader of ``/proc/stat`` in the project: the
streaming log reader sizes its helper processes with it, and the real-time tests and the
platform benchmark report with it what the machine did over a run (idle, steal)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

PROC_STAT = "/proc/stat"


@dataclass(frozen=True)
class CpuTimes:
    """The machine's CPU time so far, summed over its cores [USER_HZ ticks, 10 ms on Linux]:
    ``idle`` (idle and I/O wait), ``steal`` (taken by the hypervisor for other guests) and
    ``total`` (everything but the guests' own time, which ``user`` already counts)."""

    idle: int
    steal: int
    total: int

    def __sub__(self, other: CpuTimes) -> CpuTimes:
        return CpuTimes(self.idle - other.idle, self.steal - other.steal,
                        self.total - other.total)

    def idle_share(self) -> float:
        """Idle time over all time (0-1; of an interval: ``later - earlier``)."""
        return self.idle / self.total if self.total > 0 else 1.0

    def steal_share(self) -> float:
        """Steal time over all time (0-1)."""
        return self.steal / self.total if self.total > 0 else 0.0


def cpu_times() -> CpuTimes:
    """The ``cpu`` line of ``/proc/stat`` now; OSError or ValueError where there is none."""
    with open(PROC_STAT) as fh:
        line = fh.readline().split()
    if not line or line[0] != "cpu":
        raise ValueError(f"{PROC_STAT}: no cpu line")
    v = [int(x) for x in line[1:9]] + [0] * max(0, 9 - len(line))
    return CpuTimes(idle=v[3] + v[4], steal=v[7], total=sum(v[:8]))


def idle_cores(cores: int, window_s: float = 0.1) -> float:
    """How many of ``cores`` are idle now: the idle share of the machine's CPU time over
    ``window_s`` [s] (:func:`cpu_times`), times ``cores``. Without ``/proc/stat``: ``cores``
    less the 1-minute load average, which lags (a command that ended a second ago still
    counts)."""
    try:
        t0 = cpu_times()
        time.sleep(window_s)
        d = cpu_times() - t0
    except (OSError, ValueError, IndexError):
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float(cores)
        return max(cores - load, 0.0)
    return cores * d.idle_share() if d.total > 0 else float(cores)


__all__ = ["CpuTimes", "cpu_times", "idle_cores"]
