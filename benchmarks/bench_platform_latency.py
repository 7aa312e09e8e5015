"""The machine's own real-time floor (issue 27): how late a SCHED_FIFO thread in C wakes up for a
0.5 ms period (the 2 kHz hybrid's tick), measured with ``cyclictest`` (Debian ``rt-tests``), one
thread per core, memory locked, priority 80, beside the hypervisor's steal time over the run.

    python benchmarks/bench_platform_latency.py [--duration 20] [--interval-us 500]

A wake-up later than one period is a tick that no program on this machine could have served in
time: the hybrid's underruns cannot fall below what this prints (docs/benchmarks.md, "The 2 kHz
CAN FD hybrid loop"). Needs root (SCHED_FIFO, mlockall).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from bearing_model.machine import cpu_times


def steal_ticks() -> int:
    """The machine's steal time so far [USER_HZ ticks] (/proc/stat, all cores)."""
    return cpu_times().steal


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=int, default=20, help="seconds [20]")
    ap.add_argument("--interval-us", type=int, default=500, help="the period [us] (500: 2 kHz)")
    a = ap.parse_args()
    exe = shutil.which("cyclictest")
    if exe is None:
        print("cyclictest not found: apt-get install rt-tests", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        hist = Path(tmp) / "hist"
        s0 = steal_ticks()
        r = subprocess.run([exe, "-m", "-p", "80", "-t", "-a", "-i", str(a.interval_us), "-D",
                            str(a.duration), "-q", "-h", "20000", f"--histfile={hist}"],
                           capture_output=True, text=True, check=False)
        steal = steal_ticks() - s0
        if r.returncode != 0 or not hist.exists():
            print(f"cyclictest failed ({r.returncode}): {r.stderr.strip()}", file=sys.stderr)
            return 2
        rows = [[int(x) for x in line.split()] for line in hist.read_text().splitlines()
                if line and not line.startswith("#")]
    n_cpu = len(rows[0]) - 1
    period = a.interval_us
    print(f"cyclictest, {n_cpu} threads (one per core), period {period} us, {a.duration} s;"
          f" steal time over the run {10 * steal} ms")
    for c in range(n_cpu):
        total = sum(r[c + 1] for r in rows)
        late = {lim: sum(r[c + 1] for r in rows if r[0] >= lim)
                for lim in (period, 2 * period, 5000)}
        worst = max((r[0] for r in rows if r[c + 1]), default=0)
        print(f"  core {c}: {total} wake-ups, later than {period} us: {late[period]},"
              f" than {2 * period} us: {late[2 * period]}, than 5 ms: {late[5000]};"
              f" worst {worst} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
