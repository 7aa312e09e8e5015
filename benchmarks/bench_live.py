"""Live-view benchmark (issue 15): what ``vfs replay --live`` costs the run, with 0, 1 and 3
viewers, side by side in one run.

    .venv/bin/python benchmarks/bench_live.py [--reps 2] [--quick] [--md FILE] [--json FILE]

- the stream across processes: ``vfs rig-sim --realtime`` and ``vfs replay`` as two processes
  over python-can's udp_multicast in a private network namespace (``unshare -n``),
  eucentre-harmonic at 1 kHz, a 0.5 s look-ahead (``--look-ahead``); the configurations
  interleaved (their order rotated each repetition), ``--reps`` times: no ``--live``;
  ``--live`` with 0 viewers; with 1; with 3 (test viewers speaking the Foxglove protocol,
  tests/rig_bridge/fox_client.py, each its own process). Per run: the stream margin, deadline
  misses, underruns, sequence gaps, the replay process's CPU (process time / wall time: the
  live server's threads included), its worst wake-up lateness, what each viewer received;
- the live server's own CPU (its publisher thread and the SDK's server threads, from /proc)
  during an in-process run with 0, 1 and 3 viewers;
- the control loop's side: the cost of one ``log()`` call, the MCAP logger alone and through
  the run's sinks with the live one (which only enqueues).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CLIENT = ROOT / "tests" / "rig_bridge" / "fox_client.py"
CONFIGS = (("off", False, 0), ("live, 0 viewers", True, 0), ("live, 1 viewer", True, 1),
           ("live, 3 viewers", True, 3))


def stream_run(name: str, live: bool, viewers: int, protocol: str, tmp: Path, rep: int,
               look_ahead: float) -> dict:
    vfs = f"{sys.executable} -m bearing_model.cli"
    tag = f"{name.replace(' ', '').replace(',', '-')}-{rep}"
    summ = tmp / f"summary-{tag}.json"
    bus = "--interface udp_multicast --channel 239.74.9.2 --rate 1000"
    view = "".join(f"{sys.executable} {CLIENT} ws://127.0.0.1:8765 --seconds 120 "
                   f"--out {tmp}/viewer-{tag}-{i}.json &\nV{i}=$!\n" for i in range(viewers))
    wait_view = "".join(f"wait $V{i}\n" for i in range(viewers))
    script = tmp / f"bench-{tag}.sh"
    script.write_text(f"""set -u
ip link set lo up
ip route add 224.0.0.0/4 dev lo
cd {ROOT}
{vfs} rig-sim --specimen table2.5-group1-proto1 {bus} --idle-timeout 2 --realtime \\
    2> {tmp}/sim-{tag}.err &
SIM=$!
{view}
{vfs} replay --protocol {protocol} --bearing table2.5-group1-proto1 {bus} \\
    --log {tmp}/log-{tag}.mcap --summary-json {summ} --quiet --watchdog 2 \\
    --look-ahead {look_ahead:g} \\
    {'--live --live-linger 0.5' if live else ''} > /dev/null 2> {tmp}/replay-{tag}.err
wait $SIM
{wait_view}
""")
    load0 = os.getloadavg()[0]
    subprocess.run(["unshare", "-n", "sh", str(script)], capture_output=True, text=True,
                   timeout=900)
    base = {"config": name, "viewers": viewers, "live": live, "loadavg": load0, "rep": rep}
    if not summ.exists():
        return base | {"error": (tmp / f"replay-{tag}.err").read_text()[-300:]}
    s = json.loads(summ.read_text()) | base
    rates = []
    for i in range(viewers):
        f = tmp / f"viewer-{tag}-{i}.json"
        v = json.loads(f.read_text()) if f.exists() else {}
        per = []
        for t in ("/rig/measurement", "/twin/prediction"):
            n = v.get("counts", {}).get(t, 0)
            span = v.get("last", {}).get(t, 0) - v.get("first", {}).get(t, 0)
            per.append((n - 1) / span if n > 1 and span > 0 else 0.0)
        rates.append(min(per))
    s["viewer_rates"] = rates
    return s


def log_call_cost(n: int = 20_000, reps: int = 7) -> dict:
    """Microseconds per ``log()`` call on the producer side (the control thread): the MCAP logger
    alone, and through the run's sinks with the live one (a decimated copy enqueued; 0
    viewers), interleaved ``reps`` times; the median and the best (the machine is shared)."""
    from bearing_model.io.rig_log import MEASUREMENT_TOPIC
    from rig_bridge.log import McapLogger
    from rig_bridge.schedules import load_protocol
    from rig_bridge.sinks import Sinks
    from rig_bridge.watch.live import LiveServer

    msg = {"seq": 0, "t": 0.0, "t_rig": 0.0, "ux": 0.1, "uy": 0.0, "vx": 0.2, "vy": 0.0,
           "W": 1.2e6, "Fx": 1e5, "Fy": 0.0, "temperature": 20.0, "status": 0, "rtt": 0.05,
           "underruns": 0}
    times: dict[str, list[float]] = {"mcap": [], "mcap + live": []}
    proto = load_protocol("smoke", 1000.0)
    with tempfile.TemporaryDirectory() as d, LiveServer(port=0) as server:
        for rep in range(reps):
            for name in times:
                lg = McapLogger(Path(d) / f"{rep}-{len(name)}.mcap")
                sink = (Sinks([lg, server.attach(proto)], lg.times) if name != "mcap"
                        else lg)
                t0 = time.perf_counter()
                for k in range(n):
                    sink.log(MEASUREMENT_TOPIC, dict(msg, seq=k), 1, 1)
                times[name].append(1e6 * (time.perf_counter() - t0) / n)
                sink.finish()
    return {k: {"median_us": statistics.median(v), "best_us": min(v)} for k, v in times.items()}


def _thread_cpu(tids: set[int]) -> float:
    """CPU seconds (user + system) of this process's threads ``tids`` (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for tid in tids:
        try:
            fields = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def live_server_cpu(viewers: int, protocol: str) -> dict:
    """The live server's own CPU during one in-process run (``run_simulated``, 1 kHz) with
    ``viewers`` viewer processes: the threads the server starts (its publisher, the SDK's
    runtime), in % of one core over the run's wall time, measured in a fresh process (so that
    those threads are the ones new since it started); the control thread's enqueueing is
    :func:`log_call_cost`."""
    r = subprocess.run([sys.executable, __file__, "--server-cpu", str(viewers), protocol],
                       capture_output=True, text=True, timeout=600)
    return json.loads(r.stdout.strip().splitlines()[-1])


def _live_server_cpu(viewers: int, protocol: str) -> dict:
    from rig_bridge import run_simulated
    from rig_bridge.watch.live import LiveServer

    before = set(os.listdir("/proc/self/task"))
    with LiveServer(port=0) as server:
        tids = {int(t) for t in set(os.listdir("/proc/self/task")) - before}
        procs = [subprocess.Popen([sys.executable, str(CLIENT), server.url, "--seconds", "120",
                                   "--out", os.devnull]) for _ in range(viewers)]
        time.sleep(1.0 + 0.3 * viewers)  # connected and subscribed
        c0 = _thread_cpu(tids)
        t0 = time.perf_counter()
        s = run_simulated(protocol, live=server)
        wall = time.perf_counter() - t0
        cpu = _thread_cpu(tids) - c0
        server.close()
        for p in procs:
            p.wait(30)
    return {"viewers": viewers, "live_cpu_s": cpu, "wall_s": wall,
            "live_cpu_fraction": cpu / wall, "run_cpu_fraction": s["cpu_fraction"],
            "threads": len(tids), "end_reason": s["end_reason"]}


def _med(xs: list[float]) -> float:
    xs = [x for x in xs if x == x]
    return statistics.median(xs) if xs else float("nan")


def main() -> int:
    if sys.argv[1:2] == ["--server-cpu"]:  # one measurement of live_server_cpu, in this process
        print(json.dumps(_live_server_cpu(int(sys.argv[2]), sys.argv[3])))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="smoke protocol, one repetition")
    ap.add_argument("--look-ahead", type=float, default=0.5, metavar="S",
                    help="the replay's look-ahead [s] (default 0.5: this shared machine's own"
                         " stalls exceed the 50 ms default; the margin shows what a viewer"
                         " takes)")
    ap.add_argument("--md", help="write the tables (Markdown) here")
    ap.add_argument("--json", help="write every run's numbers here")
    a = ap.parse_args()
    protocol = "smoke" if a.quick else "eucentre-harmonic"
    reps = 1 if a.quick else a.reps
    if not (shutil.which("unshare") and subprocess.run(["unshare", "-n", "true"],
                                                       capture_output=True).returncode == 0):
        print("bench_live: unshare -n not permitted: the stream is not measured", file=sys.stderr)
        return 1
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench-live-") as d:
        for rep in range(reps):
            order = CONFIGS[rep % len(CONFIGS):] + CONFIGS[:rep % len(CONFIGS)]  # rotated
            for name, live, viewers in order:
                s = stream_run(name, live, viewers, protocol, Path(d), rep, a.look_ahead)
                runs.append(s)
                print(f"{name:16s} rep {rep}: " + (s["error"] if "error" in s else
                      f"margin {s['stream_margin_ms']:.1f} ms, misses {s['deadline_misses']}/"
                      f"{s['wakeups']}, underruns {s['underruns']}, gaps {s['seq_gaps']},"
                      f" CPU {100 * s['cpu_fraction']:.1f} %,"
                      f" late max {1e3 * s['late_max_s']:.0f} ms, viewers "
                      f"{[round(r) for r in s['viewer_rates']]} msg/s, load {s['loadavg']:.1f}"),
                      flush=True)
    cost = log_call_cost()
    server_cpu = [live_server_cpu(v, protocol) for _ in range(reps) for v in (0, 1, 3)]
    ok = [s for s in runs if "error" not in s]
    off_cpu = _med([s["cpu_fraction"] for s in ok if not s["live"]])
    lines = [f"Protocol {protocol} at 1 kHz, rig-sim and replay across processes (udp_multicast"
             f" in a private network namespace), look-ahead {1e3 * a.look_ahead:g} ms;"
             f" {reps} repetition(s) per"
             f" configuration, interleaved; medians. {platform.processor() or platform.machine()},"
             f" {os.cpu_count()} cores, load {min(s['loadavg'] for s in runs):.1f}-"
             f"{max(s['loadavg'] for s in runs):.1f} (shared machine).", "",
             "| configuration | stream margin [ms] (min) | deadline misses [%] | underruns |"
             " seq gaps | replay CPU [% of a core] | added CPU [% of a core] |"
             " viewer msg/s per topic (min) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, _, _n in CONFIGS:
        rs = [s for s in ok if s["config"] == name]
        if not rs:
            lines.append(f"| {name} | (failed) | | | | | | |")
            continue
        cpu = _med([s["cpu_fraction"] for s in rs])
        vr = [r for s in rs for r in s["viewer_rates"]]
        added = "" if name == "off" else f"{100 * (cpu - off_cpu):+.1f}"
        lines.append(
            f"| {name} | {_med([s['stream_margin_ms'] for s in rs]):.1f}"
            f" ({min(s['stream_margin_ms'] for s in rs):.1f}) |"
            f" {100 * _med([s['deadline_miss_rate'] for s in rs]):.2f} |"
            f" {sum(s['underruns'] for s in rs)} | {sum(s['seq_gaps'] for s in rs)} |"
            f" {100 * cpu:.1f} | {added} | {f'{min(vr):.0f}' if vr else '-'} |")
    lines += ["", "The live server's own threads (publisher and server) during an in-process"
              f" {protocol} run at 1 kHz, {reps} run(s) each:", "",
              "| viewers | live server CPU [% of a core], median (max) |", "|---|---|"]
    for v in (0, 1, 3):
        fr = [100 * c["live_cpu_fraction"] for c in server_cpu if c["viewers"] == v]
        lines.append(f"| {v} | {statistics.median(fr):.2f} ({max(fr):.2f}) |")
    lines += ["", "| log() on the control thread | us per call, median | best |",
              "|---|---|---|"]
    lines += [f"| {k} | {v['median_us']:.2f} | {v['best_us']:.2f} |" for k, v in cost.items()]
    text = "\n".join(lines)
    print("\n" + text)
    if a.md:
        Path(a.md).write_text(text + "\n")
    if a.json:
        Path(a.json).write_text(json.dumps({"runs": runs, "log_call_us": cost,
                                            "live_server_cpu": server_cpu}, indent=1,
                                           default=str))
    return 0 if len(ok) == len(runs) else 1


if __name__ == "__main__":
    sys.exit(main())
