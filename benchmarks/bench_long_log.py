"""Benchmark of long rig logs (issue 31): ``vfs calibrate`` and ``vfs report`` of a 1-hour
1 kHz log (acceptance: calibrate in at most 60 s and 1 GB, report in at most 60 s, on the
2-core machine; the specimen recovered no worse than from a 3-cycle log).

The logs are made by ``bearing_model.calibration.long_log.write_long_log`` (the format's
writer, what a bridge run writes: EUCENTRE-style blocks of 3 cycles +-0.3 m at 0.5 m/s, a 2 s
rest, 3 at 0.2 m/s, a 2 s rest, of the Mokha specimen mu_max 0.064 / 0.088, mu_ratio 0.45,
alpha 30 s/m, with the eucentre-sim rig's effects and noise) and cached under ``--out``. Each
command runs as its own process; its wall time, CPU time (its helpers' included) and peak
memory (the process tree's summed RSS, sampled every 0.1 s, and the largest single RSS) are
measured; a run is stopped past ``--limit-s`` or ``--limit-gb``. "before" is another
installation's ``vfs`` (``--before``, e.g. main's ``/work/main/.venv/bin/vfs``, read only);
with ``--before-unlimited`` also that code with its 2 GiB file limit lifted (what it would
need). Prints a markdown table and writes ``bench.json`` beside the logs.

    .venv/bin/python benchmarks/bench_long_log.py [--durations 600,3600] [--before PATH]
        [--before-unlimited] [--out out/longlog] [--limit-s 600] [--limit-gb 4]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
VFS = ROOT / ".venv" / "bin" / "vfs"
TRUTH = {"mu_max[0]": 0.064, "mu_max[1]": 0.088, "mu_ratio": 0.45, "alpha": 30.0}
#: main's code with the whole-log readers' 2 GiB limit lifted (before: what it would need)
UNLIMITED = ("import sys, bearing_model.io.rig_log_read as R; R.MAX_LOG_BYTES = 1 << 40; "
             "from bearing_model.cli.main import main; sys.exit(main(sys.argv[1:]))")


def measure(cmd: list[str], limit_s: float, limit_bytes: float,
            env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run ``cmd``; wall and CPU time, peak memory; stopped past the limits."""
    import psutil

    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, **(env or {})}, cwd=os.path.dirname(cmd[0]))
    proc = psutil.Process(p.pid)
    peak_tree, why = 0, None
    while True:
        pid, status, ru = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        try:
            tree = [proc, *proc.children(recursive=True)]
            peak_tree = max(peak_tree, sum(q.memory_info().rss for q in tree))
        except psutil.Error:
            pass
        if why is None and peak_tree > limit_bytes:
            why = f"stopped: over {limit_bytes / 2**30:g} GB"
        if why is None and time.perf_counter() - t0 > limit_s:
            why = f"stopped: over {limit_s:g} s"
        if why is not None and p.poll() is None:
            for q in proc.children(recursive=True):
                q.kill()
            p.kill()
        time.sleep(0.1)
    out, err = p.communicate()
    return {"cmd": " ".join(map(str, cmd)), "wall_s": round(time.perf_counter() - t0, 1),
            "cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
            "peak_tree_MB": round(peak_tree / 2**20), "max_rss_MB": round(ru.ru_maxrss / 1024),
            "rc": os.waitstatus_to_exitcode(status), "stopped": why,
            "stdout": out[-3000:], "stderr": err.strip().splitlines()[-3:]}


def make(path: Path, duration: float, **kw: Any) -> dict[str, Any]:
    from bearing_model.calibration.long_log import write_long_log

    if path.exists():
        return {"cached": str(path), "bytes": path.stat().st_size}
    path.parent.mkdir(parents=True, exist_ok=True)
    c0 = time.process_time()
    info = write_long_log(path.with_suffix(".part"), duration, **kw)
    path.with_suffix(".part").rename(path)
    return {**info, "cpu_s": round(time.process_time() - c0, 1)}


def errors(calibrated: Path) -> dict[str, float] | None:
    try:
        params = json.loads(calibrated.read_text())["calibration"]["params"]
    except (OSError, KeyError, ValueError):
        return None
    return {k: params[k] / v - 1 for k, v in TRUTH.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--durations", default="600,3600", help="log lengths [s], comma-separated")
    ap.add_argument("--out", default=str(ROOT / "out" / "longlog"))
    ap.add_argument("--before", default=None, help="another installation's vfs (before)")
    ap.add_argument("--before-unlimited", action="store_true",
                    help="also the --before code with its 2 GiB limit lifted")
    ap.add_argument("--workers", default=None,
                    help="VFS_READ_WORKERS for the runs after (default: the reader decides)")
    ap.add_argument("--limit-s", type=float, default=600.0)
    ap.add_argument("--limit-gb", type=float, default=4.0)
    ap.add_argument("--skip-after", action="store_true")
    ap.add_argument("--recovery", type=int, default=0, metavar="N",
                    help="also N seeds of the 3-cycle log and of the first duration's log, "
                    "calibrated by vfs calibrate in this process: the spread of the errors")
    a = ap.parse_args(argv)
    from bearing_model.calibration.long_log import THREE_CYCLES

    out = Path(a.out)
    lim = (a.limit_s, a.limit_gb * 2**30)
    env = {} if a.workers is None else {"VFS_READ_WORKERS": a.workers}
    results: dict[str, Any] = {"load_start": os.getloadavg(), "runs": [], "made": {}}
    logs = {"3 cycles": out / "three-cycles-seed0.mcap"}
    results["made"]["3 cycles"] = make(logs["3 cycles"], 1.0, block=THREE_CYCLES)
    for d in (float(x) for x in a.durations.split(",")):
        logs[f"{d:g} s"] = out / f"long-{d:g}s-seed0.mcap"
        results["made"][f"{d:g} s"] = make(logs[f"{d:g} s"], d)
    print(json.dumps(results["made"], indent=1), flush=True)
    sides: list[tuple[str, list[str], dict[str, str]]] = []
    if a.before:
        sides.append(("before", [a.before], {}))
        if a.before_unlimited:
            py = str(Path(a.before).with_name("python"))
            # -P: not this checkout's bearing_model from the working directory
            sides.append(("before, limit lifted", [py, "-P", "-c", UNLIMITED], {}))
    if not a.skip_after:
        sides.append(("after", [str(VFS)], env))
    for name, log in logs.items():
        for side, vfs, e in sides:
            if side.startswith("before") and name == "3 cycles" and side != "before":
                continue
            tag = f"{side}-{name}".replace(" ", "_").replace(",", "")
            cal = out / f"cal-{tag}.json"
            cal.unlink(missing_ok=True)
            for cmd in (["calibrate", str(log), "--out", str(cal)],
                        ["report", str(log), "--out", str(out / f"report-{tag}")]):
                r = measure([*vfs, *cmd], *lim, env=e)
                r.update(log=name, side=side, command=cmd[0], load=os.getloadavg()[0])
                if cmd[0] == "calibrate":
                    r["errors"] = errors(cal)
                results["runs"].append(r)
                print(json.dumps({k: v for k, v in r.items() if k != "stdout"}), flush=True)
    if a.recovery:
        first = float(a.durations.split(",")[0])
        results["recovery"] = {
            "3 cycles": recovery(out, a.recovery, 1.0, "three-cycles", block=THREE_CYCLES),
            f"{first:g} s": recovery(out, a.recovery, first, f"long-{first:g}s")}
    results["load_end"] = os.getloadavg()
    (out / "bench.json").write_text(json.dumps(results, indent=1))
    print("\n| log | code | command | wall [s] | CPU [s] | peak RSS, tree [MB] | "
          "max RSS [MB] | load | result |\n|---|---|---|---:|---:|---:|---:|---:|---|")
    for r in results["runs"]:
        res = r["stopped"] or ("ok" if r["rc"] == 0 else f"exit {r['rc']}: {r['stderr'][-1:]}")
        print(f"| {r['log']} | {r['side']} | {r['command']} | {r['wall_s']} | {r['cpu_s']} | "
              f"{r['peak_tree_MB']} | {r['max_rss_MB']} | {r['load']:.1f} | {res} |")
    print("\n| log | code | mu_max[0] | mu_max[1] | mu_ratio | alpha |\n"
          "|---|---|---:|---:|---:|---:|")
    for r in results["runs"]:
        if r.get("errors"):
            e = r["errors"]
            print(f"| {r['log']} | {r['side']} | " + " | ".join(
                f"{e[k]:+.3%}" for k in TRUTH) + " |")
    for name, errs in results.get("recovery", {}).items():
        e = {k: [r[k] for r in errs] for k in TRUTH}
        print(f"| {name}, {len(errs)} seeds: RMS | | " + " | ".join(
            f"{(sum(x * x for x in v) / len(v)) ** 0.5:.3%}" for v in e.values()) + " |")
        print(f"| {name}, {len(errs)} seeds: max \\|error\\| | | " + " | ".join(
            f"{max(abs(x) for x in v):.3%}" for v in e.values()) + " |")
    return 0


def recovery(out: Path, n: int, duration: float, stem: str, **kw: Any) -> list[dict[str, float]]:
    """The errors of ``vfs calibrate`` on ``n`` seeds of a log (cached)."""
    from bearing_model.cli import main as vfs

    errs = []
    for seed in range(n):
        log = out / f"{stem}-seed{seed}.mcap"
        make(log, duration, seed=seed, **kw)
        cal = out / f"cal-recovery-{stem}-seed{seed}.json"
        vfs(["calibrate", str(log), "--out", str(cal), "-q"])
        e = errors(cal)
        assert e is not None
        errs.append(e)
        print(json.dumps({"log": log.name, "errors": e}), flush=True)
    return errs


if __name__ == "__main__":
    sys.exit(main())
