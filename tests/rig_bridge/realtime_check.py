"""Real-time tests that cannot lie (marker ``realtime``; ``make test-realtime``).

A real-time test runs the stream on the wall clock, so its physical numbers mean something only
if the machine kept real time during the run. Every ``realtime`` test therefore reads its run's
own timing counters first (:func:`timing_problems`: the bridge summary's ``underruns``,
``clock_ratio`` = rig time span / receive time span, ``late_max_s``, ``deadline_miss_rate``;
the simulated rig's ``late_max_s``, ``paused_s``), against the test's own bounds, BEFORE any
physical assertion. :func:`realtime_attempts` runs it on a quiet machine: it first waits, up
to :data:`QUIET_WAIT_S`, for the machine to be idle and its timers on time
(:func:`wait_for_quiet`), so that what a previous tier or test left running settles. It runs
it again, a minute later (:data:`RERUN_PAUSE_S`: a shared host's bad streak passes), when the
machine did not keep real time; a third such run fails the test with that diagnosis and what
the machine did over the run (:mod:`bearing_model.machine`)::

    machine could not keep real time: 2241 underruns (at most 400), clock ratio 1.031 (rig time
    span / receive time span, within 1 % of 1); the machine over the run: 41 % idle, 12.0 %
    stolen by the hypervisor [3 attempts]

never with a wrong physical number and never by skipping. A run the machine kept in time goes
on to the test's physical assertions, which fail at once.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import pytest

from bearing_model.machine import CpuTimes, cpu_times
from rig_bridge.realtime import set_realtime

T = TypeVar("T")

#: attempts of a real-time run: the first, and two reruns when the machine did not keep time
ATTEMPTS = 3
#: before each attempt, wait at most this long [s] for the machine to be quiet
QUIET_WAIT_S = 60.0
#: before a rerun, wait this long [s] first: this shared VM has streaks of a minute and more in
#: which every run misses real time (10-14 % of a hybrid's steps underran, the rig's own ticks
#: up to 11 ms late) while an idle machine's probe (:func:`late_wake_ups`) stays on time
RERUN_PAUSE_S = 60.0
#: quiet: this share of the machine's CPU time idle over one second (a core's busy loop left
#: running takes half of this 2-core machine; a test's own idle browser about a tenth)
QUIET_IDLE = 0.6
#: quiet: at most this share of the probe's wake-ups later than one period (idle here: 0-0.3 %)
QUIET_LATE = 0.01
#: the probe's period [s]: the hybrid's step in real time
PROBE_PERIOD_S = 1e-3
#: the clock ratio (rig time span / receive time span) of a run in real time: within 1 % of 1
CLOCK_TOLERANCE = 0.01


#: what the attempts of this process saw (waits, reruns), one line each: the real-time tier
#: prints them after its summary (conftest.py), a passing test's included
NOTES: list[str] = []


def _note(line: str) -> None:
    NOTES.append(line)
    print("\n" + line)


class NotRealTime(AssertionError):
    """The machine could not keep real time during the run: the diagnosis, not the physics."""


def _num(d: Mapping[str, Any] | None, key: str) -> float | None:
    """``d[key]`` as a float (the CLI's rig-sim counters are text), None when absent."""
    if d is None or d.get(key) in (None, "None", ""):
        return None
    try:
        return float(d[key])
    except (TypeError, ValueError):
        return None


def timing_problems(summary: Mapping[str, Any] | None, sim: Mapping[str, Any] | None = None,
                    *, max_underruns: int | None = 0, clock_tolerance: float | None =
                    CLOCK_TOLERANCE, max_late_s: float | None = None,
                    max_miss_rate: float | None = None, max_rig_late_s: float | None = None,
                    max_rig_paused_s: float | None = None, clock_ratio: float | None = None,
                    extra: list[str] | None = None) -> list[str]:
    """What in the run's own counters says the machine did not keep real time (empty: it did).

    ``summary``: the bridge's (``vfs replay``/``vfs hybrid`` ``--summary-json``, or
    ``run_simulated``'s, whose ``sim`` is used when ``sim`` is not given); ``sim``: the
    simulated rig's counters. Bounds (None: not checked): ``max_underruns`` ticks without a
    setpoint, ``clock_tolerance`` of the clock ratio (``clock_ratio`` overrides the summary's,
    e.g. one computed from the log), ``max_late_s`` of a bridge wake-up, ``max_miss_rate`` of
    deadline misses, ``max_rig_late_s`` of a rig tick, ``max_rig_paused_s`` of the in-process
    rig's clock paused for process stalls. ``extra``: the test's own findings."""
    out = list(extra or [])
    if summary is None:
        return out
    if sim is None and isinstance(summary.get("sim"), Mapping):
        sim = summary["sim"]
    u = _num(summary, "underruns")
    if max_underruns is not None and u is not None and u > max_underruns:
        out.append(f"{u:.0f} underruns (at most {max_underruns})")
    ratio = clock_ratio if clock_ratio is not None else _num(summary, "clock_ratio")
    if clock_tolerance is not None and ratio is not None and not (
            math.isfinite(ratio) and abs(ratio - 1.0) <= clock_tolerance):
        out.append(f"clock ratio {ratio:.3f} (rig time span / receive time span, within"
                   f" {100 * clock_tolerance:g} % of 1)")
    late = _num(summary, "late_max_s")
    if max_late_s is not None and late is not None and late > max_late_s:
        out.append(f"the bridge woke up {1e3 * late:.1f} ms late (at most"
                   f" {1e3 * max_late_s:.1f} ms)")
    rate = _num(summary, "deadline_miss_rate")
    if max_miss_rate is not None and rate is not None and rate > max_miss_rate:
        out.append(f"deadline misses {100 * rate:.1f} % of the wake-ups (at most"
                   f" {100 * max_miss_rate:g} %)")
    rig_late = _num(sim, "late_max_s")
    if max_rig_late_s is not None and rig_late is not None and rig_late > max_rig_late_s:
        out.append(f"the rig's ticks ran up to {1e3 * rig_late:.1f} ms late (at most"
                   f" {1e3 * max_rig_late_s:.1f} ms)")
    paused = _num(sim, "paused_s")
    if max_rig_paused_s is not None and paused is not None and paused > max_rig_paused_s:
        out.append(f"the process stalled {1e3 * paused:.0f} ms in all (the in-process rig's"
                   f" clock paused; at most {1e3 * max_rig_paused_s:.0f} ms)")
    return out


def diagnosis(problems: list[str]) -> str:
    return "machine could not keep real time: " + ", ".join(problems)


def assert_kept_real_time(summary: Mapping[str, Any] | None,
                          sim: Mapping[str, Any] | None = None, **bounds: Any) -> None:
    """:class:`NotRealTime` with the diagnosis when :func:`timing_problems` finds any."""
    problems = timing_problems(summary, sim, **bounds)
    if problems:
        raise NotRealTime(diagnosis(problems))


def _times() -> CpuTimes | None:
    try:
        return cpu_times()
    except (OSError, ValueError):
        return None


def late_wake_ups(duration_s: float = 1.0, period_s: float = PROBE_PERIOD_S) -> float:
    """The machine's timer latency now: the share of a SCHED_FIFO thread's wake-ups every
    ``period_s`` [s] over ``duration_s`` [s] that came more than one period late (SCHED_OTHER
    where the priority is refused). What the hybrid's actuator counts as underruns, without the
    program: a machine that misses these misses real time whatever runs on it."""
    out: list[float] = []

    def loop() -> None:
        set_realtime()
        n = max(int(duration_s / period_s), 1)
        late = 0
        due = time.monotonic()
        for _ in range(n):
            due += period_s
            ahead = due - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
            late += time.monotonic() - due > period_s
        out.append(late / n)

    th = threading.Thread(target=loop, name="late-wake-ups")
    th.start()
    th.join()
    return out[0]


def wait_for_quiet(max_wait_s: float = QUIET_WAIT_S, idle: float = QUIET_IDLE,
                   max_late: float = QUIET_LATE, window_s: float = 1.0) -> float:
    """Wait until the machine is quiet over a window of ``window_s`` [s]: ``idle`` of its CPU
    time idle and at most ``max_late`` of the probe's wake-ups late (:func:`late_wake_ups`),
    at most ``max_wait_s`` [s] (then go on: the run's own counters judge it); returns the time
    waited [s]. Without ``/proc/stat`` the probe alone decides."""
    start = time.monotonic()
    while True:
        t0 = _times()
        late = late_wake_ups(window_s)
        t1 = _times()
        elapsed = time.monotonic() - start
        busy = t0 is not None and t1 is not None and (t1 - t0).idle_share() < idle
        if not busy and late <= max_late:
            return max(elapsed - window_s, 0.0)  # the time before the quiet window
        if elapsed >= max_wait_s:
            return elapsed


def machine_over(d: CpuTimes | None) -> str:
    """What the machine did over an interval, for a diagnosis ("" without counters)."""
    if d is None or d.total <= 0:
        return ""
    return (f"the machine over the run: {100 * d.idle_share():.0f} % idle,"
            f" {100 * d.steal_share():.1f} % stolen by the hypervisor")


def realtime_attempts(run: Callable[[int], T], check: Callable[[T], object], what: str,
                      attempts: int = ATTEMPTS, quiet: Callable[[], float] = wait_for_quiet,
                      pause: Callable[[float], object] = time.sleep) -> T:
    """``run(attempt)`` (attempt 0, 1, ...: for distinct paths) once ``quiet()`` returns
    (:func:`wait_for_quiet`; a rerun first ``pause``-s :data:`RERUN_PAUSE_S`), then
    ``check(result)`` (:func:`assert_kept_real_time`, raising :class:`NotRealTime`): the result
    of the first run the machine kept in real time; after ``attempts`` runs that it did not, the
    test fails with the last diagnosis and what the machine did over that run (never a skip)."""
    why = ""
    for i in range(attempts):
        if i:
            pause(RERUN_PAUSE_S)
        waited = quiet()
        if waited >= 1.0:
            _note(f"{what}: attempt {i + 1}: waited {waited:.0f} s for a quiet machine")
        t0 = _times()
        res = run(i)
        t1 = _times()
        try:
            check(res)
        except NotRealTime as exc:
            seen = machine_over(t1 - t0 if t0 is not None and t1 is not None else None)
            why = str(exc) + (f"; {seen}" if seen else "")
            _note(f"{what}: attempt {i + 1}: {why}" + (": rerun" if i + 1 < attempts else ""))
            continue
        return res
    pytest.fail(f"{what}: {why} [{attempts} attempts]", pytrace=False)
