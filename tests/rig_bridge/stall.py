"""Freeze a process with SIGSTOP/SIGCONT, as a PC stall: the fault injector of the rig timing
tests (tests/rig_bridge/test_rig_timing.py) and of benchmarks/bench_rig.py.

    python tests/rig_bridge/stall.py PID --every 1.0 --stop 0.03 [--first 1.0] [--count N]
        [--wait-file RUN.mcap --min-bytes 300000] [--kill] [--out stalls.json]

Every ``--every`` seconds (the first after ``--first``, counted from when ``--wait-file`` has
grown to ``--min-bytes``: a log that far into the run) the process is stopped for ``--stop``
seconds, ``--count`` times (default: until it exits); ``--kill``: SIGKILL it instead, once. The
measured stop durations go to ``--out`` as JSON (``{"stops_s": [...]}``). Exits when the process
has exited (or is a zombie).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import time


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pid", type=int)
    ap.add_argument("--every", type=float, default=1.0)
    ap.add_argument("--stop", type=float, default=0.03)
    ap.add_argument("--first", type=float, default=None)
    ap.add_argument("--count", type=int, default=0)
    ap.add_argument("--wait-file")
    ap.add_argument("--min-bytes", type=int, default=1)
    ap.add_argument("--kill", action="store_true")
    ap.add_argument("--out")
    a = ap.parse_args()
    stops: list[float] = []
    while a.wait_file and alive(a.pid):
        try:
            if os.path.getsize(a.wait_file) >= a.min_bytes:
                break
        except OSError:
            pass
        time.sleep(0.02)
    t_next = time.monotonic() + (a.every if a.first is None else a.first)
    try:
        while alive(a.pid) and (a.count == 0 or len(stops) < a.count):
            now = time.monotonic()
            if now < t_next:
                time.sleep(min(0.05, t_next - now))
                continue
            t0 = time.monotonic()
            if a.kill:
                os.kill(a.pid, signal.SIGKILL)
                break
            os.kill(a.pid, signal.SIGSTOP)
            time.sleep(a.stop)
            os.kill(a.pid, signal.SIGCONT)
            stops.append(time.monotonic() - t0)
            t_next = t0 + a.every
    except ProcessLookupError:
        pass
    finally:
        if alive(a.pid):
            try:
                os.kill(a.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        if a.out:
            with open(a.out, "w") as fh:
                json.dump({"stops_s": stops}, fh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
