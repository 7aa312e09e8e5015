"""realtime_check.py, the guard of the ``realtime`` tests: a run the machine did not keep in real
time is diagnosed from its own counters (before any physical assertion), rerun once, then the
test fails with the diagnosis; never a skip, never a wrong-number failure."""

from __future__ import annotations

import pytest
from realtime_check import (
    NotRealTime,
    assert_kept_real_time,
    realtime_attempts,
    timing_problems,
)

KEPT = {"underruns": 0, "clock_ratio": 1.0004, "late_max_s": 0.003, "deadline_miss_rate": 0.001,
        "sim": {"late_max_s": 0.002, "paused_s": 0.0}}
#: the numbers of a run on the loaded machine (test_hybrid_process.py, peak +21.8 %)
OVERLOADED = {"underruns": 2241, "clock_ratio": 1.031, "late_max_s": 0.35,
              "deadline_miss_rate": 0.12, "hybrid_n_steps": 20001}


def test_a_run_in_real_time_has_no_problem():
    assert timing_problems(KEPT, max_late_s=0.05, max_miss_rate=0.01, max_rig_late_s=0.05,
                           max_rig_paused_s=0.02) == []
    assert_kept_real_time(KEPT)
    assert timing_problems(None) == []  # no summary: the test's own assertion says why


def test_the_counters_give_the_diagnosis():
    p = timing_problems(OVERLOADED, max_underruns=400, max_late_s=0.1, max_miss_rate=0.05)
    assert p == ["2241 underruns (at most 400)",
                 "clock ratio 1.031 (rig time span / receive time span, within 1 % of 1)",
                 "the bridge woke up 350.0 ms late (at most 100.0 ms)",
                 "deadline misses 12.0 % of the wake-ups (at most 5 %)"]
    with pytest.raises(NotRealTime, match=r"^machine could not keep real time: 2241 underruns"):
        assert_kept_real_time(OVERLOADED, max_underruns=400)
    # the rig-sim CLI's counters are text; a clock ratio of the test's own overrides the summary's
    rig = {"late_max_s": "0.2", "paused_s": "None"}
    assert timing_problems({"underruns": 0}, rig, max_rig_late_s=0.1, clock_ratio=0.95) == [
        "clock ratio 0.950 (rig time span / receive time span, within 1 % of 1)",
        "the rig's ticks ran up to 200.0 ms late (at most 100.0 ms)"]
    assert timing_problems({"underruns": 3}, max_underruns=None, extra=["mine"]) == ["mine"]


def test_rerun_once_then_pass():
    runs = iter([OVERLOADED, KEPT])
    calls = []

    def run(i):
        calls.append(i)
        return next(runs)

    assert realtime_attempts(run, assert_kept_real_time, "x") is KEPT
    assert calls == [0, 1]


def test_twice_not_in_real_time_fails_with_the_diagnosis_never_skips():
    with pytest.raises(pytest.fail.Exception) as exc:
        realtime_attempts(lambda i: OVERLOADED, assert_kept_real_time, "specimen x0.75")
    assert str(exc.value) == ("specimen x0.75: machine could not keep real time: 2241 underruns"
                              " (at most 0), clock ratio 1.031 (rig time span / receive time"
                              " span, within 1 % of 1) [2 attempts]")


def test_a_physical_failure_is_not_retried():
    calls = []

    def check(s):
        calls.append(s)
        assert s["underruns"] == 0, "a physical assertion"

    with pytest.raises(AssertionError, match="a physical assertion"):
        realtime_attempts(lambda i: {"underruns": 1}, check, "x")
    assert len(calls) == 1
