"""realtime_check.py, the guard of the ``realtime`` tests: a run the machine did not keep in real
time is diagnosed from its own counters (before any physical assertion), each attempt begins on
a quiet machine, a run that missed real time is rerun twice, then the test fails with the
diagnosis and what the machine did over the run; never a skip, never a wrong-number failure."""

from __future__ import annotations

import pytest
import realtime_check as R
from realtime_check import (
    NotRealTime,
    assert_kept_real_time,
    machine_over,
    realtime_attempts,
    timing_problems,
    wait_for_quiet,
)

from bearing_model.machine import CpuTimes

KEPT = {"underruns": 0, "clock_ratio": 1.0004, "late_max_s": 0.003, "deadline_miss_rate": 0.001,
        "sim": {"late_max_s": 0.002, "paused_s": 0.0}}
#: the numbers of a run on the loaded machine (test_hybrid_process.py, peak +21.8 %)
OVERLOADED = {"underruns": 2241, "clock_ratio": 1.031, "late_max_s": 0.35,
              "deadline_miss_rate": 0.12, "hybrid_n_steps": 20001}


@pytest.fixture(autouse=True)
def _own_notes(monkeypatch):
    """These tests' made-up attempts stay out of the tier's summary."""
    monkeypatch.setattr(R, "NOTES", [])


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


def _no_wait() -> float:
    return 0.0


def test_rerun_a_minute_later_then_pass_each_attempt_on_a_quiet_machine(capsys):
    runs = iter([OVERLOADED, OVERLOADED, KEPT])
    calls = []
    waits = iter([0.0, 12.4, 0.0])

    def quiet():
        calls.append("quiet")
        return next(waits)

    def run(i):
        calls.append(i)
        return next(runs)

    def pause(s):
        calls.append(("pause", s))

    assert realtime_attempts(run, assert_kept_real_time, "x", quiet=quiet, pause=pause) is KEPT
    pause_s = R.RERUN_PAUSE_S
    assert calls == ["quiet", 0, ("pause", pause_s), "quiet", 1, ("pause", pause_s), "quiet", 2]
    out = capsys.readouterr().out
    assert "x: attempt 2: waited 12 s for a quiet machine" in out
    assert "x: attempt 1: machine could not keep real time: 2241 underruns" in out


def test_three_times_not_in_real_time_fails_with_the_diagnosis_never_skips(monkeypatch):
    # the machine's counters over each run: 41 % idle, 12 % steal
    ticks = iter([CpuTimes(0, 0, 0), CpuTimes(410, 120, 1000)] * 3)
    monkeypatch.setattr(R, "cpu_times", lambda: next(ticks))
    with pytest.raises(pytest.fail.Exception) as exc:
        realtime_attempts(lambda i: OVERLOADED, assert_kept_real_time, "specimen x0.75",
                          quiet=_no_wait, pause=lambda s: None)
    assert str(exc.value) == ("specimen x0.75: machine could not keep real time: 2241 underruns"
                              " (at most 0), clock ratio 1.031 (rig time span / receive time"
                              " span, within 1 % of 1); the machine over the run: 41 % idle,"
                              " 12.0 % stolen by the hypervisor [3 attempts]")


def test_machine_over_without_counters_says_nothing():
    assert machine_over(None) == "" and machine_over(CpuTimes(0, 0, 0)) == ""


def test_wait_for_quiet_waits_while_busy_or_late_and_gives_up_at_its_bound(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(R.time, "monotonic", lambda: clock[0])
    # per one-second window: the idle share and the probe's late wake-ups; busy, then late,
    # then quiet
    windows = iter([(50, 0.0), (95, 0.05), (95, 0.004)])
    now: list = []

    def probe(duration_s):
        now[:] = [next(windows)]
        clock[0] += duration_s
        return now[0][1]

    def times():  # before the probe: 0; after it: the window's idle share
        return CpuTimes(now[0][0], 0, 100) if now else CpuTimes(0, 0, 0)

    def at_start():
        now.clear()
        return CpuTimes(0, 0, 0)

    calls = iter([])

    def cpu():
        return next(calls)()

    monkeypatch.setattr(R, "late_wake_ups", probe)
    monkeypatch.setattr(R, "cpu_times", cpu)
    calls = iter([at_start, times] * 3)
    assert wait_for_quiet(window_s=1.0) == 2.0
    windows = iter([(10, 0.2)] * 10)
    calls = iter([at_start, times] * 10)
    clock[0] = 0.0
    assert wait_for_quiet(max_wait_s=5.0, window_s=1.0) == 5.0  # never quiet: its bound
    monkeypatch.setattr(R, "cpu_times", lambda: (_ for _ in ()).throw(OSError("no /proc")))
    windows = iter([(0, 0.2), (0, 0.0)])
    clock[0] = 0.0
    assert wait_for_quiet(window_s=1.0) == 1.0  # without /proc/stat: the probe alone


def test_late_wake_ups_of_the_machine_now():
    """The probe itself: a share between 0 and 1 (on an idle machine here 0-0.3 %)."""
    assert 0.0 <= R.late_wake_ups(0.05) <= 1.0


def test_waits_and_reruns_are_noted_for_the_tier_summary():
    runs = iter([OVERLOADED, KEPT])
    waits = iter([3.2, 0.0])
    realtime_attempts(lambda i: next(runs), assert_kept_real_time, "x",
                      quiet=lambda: next(waits), pause=lambda s: None)
    assert R.NOTES[0] == "x: attempt 1: waited 3 s for a quiet machine"
    assert R.NOTES[1].startswith("x: attempt 1: machine could not keep real time: 2241 underruns")
    assert R.NOTES[1].endswith(": rerun") and len(R.NOTES) == 2
