"""Real-time tests that cannot lie (marker ``realtime``; ``make test-realtime``).

A real-time test runs the stream on the wall clock, so its physical numbers mean something only
if the machine kept real time during the run. Every ``realtime`` test therefore reads its run's
own timing counters first (:func:`timing_problems`: the bridge summary's ``underruns``,
``clock_ratio`` = rig time span / receive time span, ``late_max_s``, ``deadline_miss_rate``;
the simulated rig's ``late_max_s``, ``paused_s``), against the test's own bounds, BEFORE any
physical assertion. :func:`realtime_attempts` runs it, and once more when the machine did not
keep real time; a second such run fails the test with that diagnosis::

    machine could not keep real time: 2241 underruns (at most 400), clock ratio 1.031 (rig time
    span / receive time span, within 1 % of 1) [2 attempts]

never with a wrong physical number and never by skipping. A run the machine kept in time goes
on to the test's physical assertions, which fail at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import pytest

T = TypeVar("T")

#: attempts of a real-time run: the first, and one rerun when the machine did not keep time
ATTEMPTS = 2
#: the clock ratio (rig time span / receive time span) of a run in real time: within 1 % of 1
CLOCK_TOLERANCE = 0.01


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


def realtime_attempts(run: Callable[[int], T], check: Callable[[T], object], what: str,
                      attempts: int = ATTEMPTS) -> T:
    """``run(attempt)`` (attempt 0, 1, ...: for distinct paths), then ``check(result)``
    (:func:`assert_kept_real_time`, raising :class:`NotRealTime`): the result of the first run
    the machine kept in real time; after ``attempts`` runs that it did not, the test fails with
    the last diagnosis (never a skip)."""
    why = ""
    for i in range(attempts):
        res = run(i)
        try:
            check(res)
        except NotRealTime as exc:
            why = str(exc)
            print(f"\n{what}: attempt {i + 1}: {why}" + (": rerun" if i + 1 < attempts else ""))
            continue
        return res
    pytest.fail(f"{what}: {why} [{attempts} attempts]", pytrace=False)
