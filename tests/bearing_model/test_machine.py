"""bearing_model.machine: the machine's CPU counters from /proc/stat (idle, steal), and the idle
cores now, with the load average where there is no /proc/stat."""

from __future__ import annotations

import builtins
import io

import pytest

from bearing_model import machine as M

LINE = "cpu  5688407 1161024 873651 2156031 25742 0 33508 19650 0 0\ncpu0 1 2 3 4 5 6 7 8 9 10\n"


def _proc(monkeypatch, text: str | None) -> None:
    real = builtins.open

    def fake(path, *a, **k):
        if str(path) == M.PROC_STAT:
            if text is None:
                raise FileNotFoundError(path)
            return io.StringIO(text)
        return real(path, *a, **k)

    monkeypatch.setattr(builtins, "open", fake)


def test_cpu_times_reads_idle_iowait_steal_and_the_total(monkeypatch):
    _proc(monkeypatch, LINE)
    t = M.cpu_times()
    assert t == M.CpuTimes(idle=2156031 + 25742, steal=19650,
                           total=5688407 + 1161024 + 873651 + 2156031 + 25742 + 33508 + 19650)
    d = M.CpuTimes(410, 120, 1000) - M.CpuTimes(10, 20, 0)
    assert d == M.CpuTimes(400, 100, 1000)
    assert d.idle_share() == 0.4 and d.steal_share() == 0.1
    assert M.CpuTimes(0, 0, 0).idle_share() == 1.0 and M.CpuTimes(0, 0, 0).steal_share() == 0.0


def test_an_old_kernel_without_steal_and_a_file_without_a_cpu_line(monkeypatch):
    _proc(monkeypatch, "cpu 1 2 3 4 5\n")  # before steal time was counted
    assert M.cpu_times() == M.CpuTimes(idle=9, steal=0, total=15)
    _proc(monkeypatch, "intr 1 2\n")
    with pytest.raises(ValueError, match="no cpu line"):
        M.cpu_times()


def test_idle_cores_now_and_without_proc_stat(monkeypatch):
    """The idle cores measured over a tenth of a second, within 0 and the cores; without
    /proc/stat, the cores less the load average."""
    assert 0.0 <= M.idle_cores(2) <= 2.0
    _proc(monkeypatch, None)
    monkeypatch.setattr(M.os, "getloadavg", lambda: (0.5, 0.0, 0.0))
    assert M.idle_cores(2) == 1.5
    monkeypatch.setattr(M.os, "getloadavg", lambda: (9.0, 0.0, 0.0))
    assert M.idle_cores(2) == 0.0
