"""Rig bridge benchmark: the setpoint stream across processes, MCAP logger throughput, bus load.

    .venv/bin/python benchmarks/bench_rig.py [--quick] [--out docs/benchmarks-rig.md]

- timer baseline: a bare Python 1 kHz loop (perf_counter deadline, short sleep + spin), no CAN:
  the platform's own late-wake-up rate;
- the stream, side by side in one run: ``vfs rig-sim --realtime`` (the simulated controller, a
  stand-in for a hard real-time one) and ``vfs replay`` (default scheduling, the default 50 ms
  look-ahead) as two processes over python-can's udp_multicast inside a private network
  namespace (``unshare -n``; never multicast in the default namespace), at 1 kHz on classic
  framing and 5 kHz on CAN FD framing, on the machine as it is ("quiet"), with one busy loop per
  core ("loaded"), and at 1 kHz with the replay frozen 30 ms once a second (SIGSTOP,
  tests/rig_bridge/stall.py). Per run: the stream margin (lowest buffer level the rig reported),
  underruns, the CPU of the bridge and of the rig (process time / wall time), the
  setpoint-to-measurement time (sent -> measurement of the same seq received: the look-ahead
  plus the servo period) and the measurement latency (the rig's sample time -> received by the
  PC), p50/p99, the bridge's worst wake-up lateness, the twin's lag and error;
- MCAP logger: messages per second through :class:`rig_bridge.log.McapLogger` (writer thread,
  JSON encoding, 32 KiB chunks) and the producer's cost per ``log()`` call;
- CAN bus load (computed) for the classic and FD variants, the rig's status frame included.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
STALL = ROOT / "tests" / "rig_bridge" / "stall.py"


def timer_baseline(rate: float = 1000.0, seconds: float = 3.0, spin: float = 0.0002) -> dict:
    dt = 1.0 / rate
    t0 = time.perf_counter() + 0.01
    late = []
    n = int(seconds * rate)
    for k in range(n):
        dl = t0 + k * dt
        while True:
            rem = dl - time.perf_counter()
            if rem <= 0:
                break
            if rem > spin:
                time.sleep(rem - spin)
        lt = time.perf_counter() - dl
        if lt > 0.5 * dt:
            late.append(lt)
    return {"rate_Hz": rate, "ticks": n, "late_rate": len(late) / n,
            "late_max_ms": 1e3 * max(late) if late else 0.0}


def _sim_stats(text: str) -> dict:
    lines = [ln for ln in text.splitlines() if ln.startswith("vfs rig-sim: setpoints")]
    if not lines:
        return {}
    out = {}
    for item in lines[-1].removeprefix("vfs rig-sim: ").split(", "):
        k, _, v = item.partition(" ")
        out[k] = v
    return out


def stream_run(rate: float, fd: bool, load: str, protocol: str, tmp: Path,
               realtime: bool = False, rep: int = 0) -> dict:
    """One rig-sim + replay pair in a fresh network namespace (``realtime``: the replay with
    SCHED_FIFO too); the replay's summary dict with ``rig`` (the rig-sim's counters)."""
    vfs = f"{sys.executable} -m bearing_model.cli"
    tag = f"{int(rate)}{'fd' if fd else 'c'}-{load}{'-rt' if realtime else ''}-{rep}"
    summ, log = tmp / f"summary-{tag}.json", tmp / f"log-{tag}.mcap"
    bus = f"--interface udp_multicast --channel 239.74.9.1 --rate {rate:g}{' --fd' if fd else ''}"
    hogs = (os.cpu_count() or 1) if load == "loaded" else 0
    hog_on = "".join(f"taskset -c {c} {sys.executable} -c 'while True: pass' &\nH{c}=$!\n"
                     for c in range(hogs))
    hog_off = "".join(f"kill $H{c}\n" for c in range(hogs))
    stall = (f"{sys.executable} {STALL} $REP --every 1 --stop 0.03 --out {tmp}/stalls-{tag}.json"
             if load == "stalls" else "")
    script = tmp / f"bench-{tag}.sh"
    script.write_text(f"""set -u
ip link set lo up
ip route add 224.0.0.0/4 dev lo
cd {ROOT}
{hog_on}{vfs} rig-sim --specimen table2.5-group1-proto1 {bus} --idle-timeout 2 --realtime \\
    2> {tmp}/sim-{tag}.err &
SIM=$!
{vfs} replay --protocol {protocol} --bearing table2.5-group1-proto1 {bus} --log {log} \\
    --summary-json {summ} --quiet --watchdog 2{' --realtime' if realtime else ''} \
    > /dev/null 2> {tmp}/replay-{tag}.err &
REP=$!
{stall}
wait $REP
{hog_off}wait $SIM
""")
    load0 = os.getloadavg()[0]
    r = subprocess.run(["unshare", "-n", "sh", str(script)], capture_output=True, text=True,
                       timeout=900)
    base = {"rate_Hz": rate, "fd": fd, "load": load, "loadavg": load0, "bridge_rt": realtime}
    if not summ.exists():
        err = (tmp / f"replay-{tag}.err").read_text() if (tmp / f"replay-{tag}.err").exists() \
            else r.stderr
        return base | {"error": err[-300:]}
    s = json.loads(summ.read_text())
    s.update(base)
    s["rig"] = _sim_stats((tmp / f"sim-{tag}.err").read_text())
    stalls = tmp / f"stalls-{tag}.json"
    s["stalls"] = json.loads(stalls.read_text())["stops_s"] if stalls.exists() else []
    return s


def logger_throughput(n: int = 100_000) -> dict:
    from rig_bridge.log import McapLogger

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.mcap"
        L = McapLogger(path)
        meas = {"seq": 0, "t": 0.0, "t_rig": 0.0, "ux": 0.123456789, "uy": 0.0, "vx": 0.5,
                "vy": 0.0, "W": 1.227e6, "Fx": 123456.7, "Fy": 0.0, "temperature": 20.0,
                "status": 0, "rtt": 0.0503, "underruns": 0}
        t0 = time.perf_counter()
        for i in range(n):
            m = dict(meas)
            m["seq"] = i
            L.log("/rig/measurement", m)
        t_put = time.perf_counter() - t0
        L.finish()
        t_all = time.perf_counter() - t0
        size = path.stat().st_size
    return {"messages": n, "producer_us_per_msg": 1e6 * t_put / n,
            "throughput_msg_s": n / t_all, "MB_per_s": size / t_all / 1e6,
            "bytes_per_msg": size / n}


def _ms(x: float) -> str:
    return f"{1e3 * x:.2f}" if x == x else "-"


def _row(s: dict) -> str:
    name = f"{s['rate_Hz'] / 1e3:g} kHz {'FD' if s['fd'] else 'classic'}"
    sched = "FIFO" if s["bridge_rt"] else "default"
    if "error" in s:
        return f"| {name} | {s['load']} | {sched} | failed: {s['error'][:80]!r} |" + " |" * 13
    rig = s.get("rig", {})
    stalls = s.get("stalls") or []
    load = s["load"] + (f" ({len(stalls)} x {1e3 * min(stalls):.0f} ms)" if stalls else "")
    return (f"| {name} | {load} | {sched} | {s['end_reason']} | {s['n_setpoints']} |"
            f" {s['stream_margin_ms']:.0f} ms | {s['underruns']} |"
            f" {1e3 * s['late_max_s']:.1f} ms | {100 * s['cpu_fraction']:.0f} % |"
            f" {100 * float(rig.get('cpu_fraction', 'nan')):.0f} % |"
            f" {_ms(s['rtt_p50_s'])} / {_ms(s['rtt_p99_s'])} ms |"
            f" {_ms(s['latency_p50_s'])} / {_ms(s['latency_p99_s'])} ms |"
            f" {1e3 * s['twin_lag_max_s']:.0f} ms | {s.get('clock_ratio', float('nan')):.4f} |"
            f" {100 * s['rms_over_peak']:.2f} % | {s['loadavg']:.1f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a shorter protocol (4 s)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks-rig.md"))
    ap.add_argument("--repeat", type=int, default=2, help="runs per configuration (default 2)")
    args = ap.parse_args()

    from rig_bridge.link.codec import bus_load

    proto = {"name": "bench-harmonic", "W": 1.227e6, "segments": [
        {"type": "harmonic", "amplitude": 0.3, "peak_velocity": 0.5, "cycles": 1}]}
    if args.quick:
        proto["segments"][0] = {"type": "harmonic", "amplitude": 0.1, "frequency": 0.5,
                                "cycles": 1}
    load0 = os.getloadavg()
    print(f"load average before: {load0}", file=sys.stderr)
    base = timer_baseline()
    print("timer baseline", base, file=sys.stderr)
    results = []
    can_netns = shutil.which("unshare") and subprocess.run(
        ["unshare", "-n", "true"], capture_output=True).returncode == 0
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        pfile = tmp / "proto.json"
        pfile.write_text(json.dumps(proto))
        configs = [(1000.0, False, "quiet", False), (1000.0, False, "loaded", False),
                   (1000.0, False, "stalls", False), (5000.0, True, "quiet", False),
                   (5000.0, True, "loaded", False), (5000.0, True, "quiet", True),
                   (5000.0, True, "loaded", True)]
        runs = [(c, r) for c in configs for r in range(args.repeat)] if can_netns else []
        for (rate, fd, load, rt), rep in runs:
            s = stream_run(rate, fd, load, str(pfile), tmp, rt, rep)
            print({k: s.get(k) for k in ("rate_Hz", "fd", "load", "end_reason",
                                         "stream_margin_ms", "underruns", "late_max_s",
                                         "cpu_fraction", "latency_p99_s", "loadavg", "error")},
                  file=sys.stderr)
            results.append(s)
    lg = logger_throughput()
    print("logger", lg, file=sys.stderr)
    load1 = os.getloadavg()

    seg = proto["segments"][0]
    lines = [
        "# Rig bridge benchmark",
        "",
        f"Command: `.venv/bin/python benchmarks/bench_rig.py{' --quick' if args.quick else ''}`"
        f" ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.processor() or ''}"
        f" {os.cpu_count()} cores, Python {platform.python_version()}).",
        f"Load average (1/5/15 min) before: {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f},"
        f" after: {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}. The machine is shared with other"
        " engineers' jobs; timing numbers depend strongly on that load (the last column: the"
        " 1-min load average when the run started).",
        "",
        "## Timer baseline (no CAN, no model)",
        "",
        f"Bare Python 1 kHz loop, perf_counter deadlines, sleep + 0.2 ms spin, 3 s: late wake-ups"
        f" (> 0.5 ms) {100 * base['late_rate']:.2f} %, worst {base['late_max_ms']:.1f} ms.",
        "",
        "## The setpoint stream across processes (udp_multicast in a private network namespace)",
        "",
        f"Protocol: harmonic {seg}, model and specimen table2.5-group1-proto1, rig eucentre-sim,"
        " MCAP log on, `vfs rig-sim --realtime` (SCHED_FIFO: the simulated controller stands for"
        " a hard real-time one), `vfs replay` with default scheduling and the default 50 ms"
        " look-ahead. Load: *quiet* = the machine as it is, *loaded* = one busy loop per core"
        " (normal priority), *stalls* = the replay frozen by SIGSTOP 30 ms once a second."
        " Sched: the replay's scheduling (FIFO = `--realtime`)."
        f" {args.repeat} runs per configuration, in the order listed.",
        "",
        "Margin: the lowest buffer level the rig reported (`stream_margin_ms`). Late: the"
        " bridge's worst wake-up lateness (its longest stall). CPU: process time / wall time"
        " (bridge: control + writer threads; rig: its loop). Setpoint -> measurement: sent ->"
        " the measurement of the same seq received (the look-ahead plus one period, by design)."
        " Latency: the rig's sample time -> received by the PC. Clock: span of `t_rig` / span of"
        " the receive times. Twin: RMS/peak of measured - predicted force.",
        "",
        "| stream | load | sched | end | setpoints | margin | underruns | late (max) |"
        " bridge CPU | rig CPU | setpoint -> measurement p50 / p99 | latency p50 / p99 |"
        " twin lag (max) | clock | twin | load avg |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [_row(s) for s in results]
    if not results:
        lines.append("| (unshare -n not permitted: not measured) |" + " |" * 15)
    lines += [
        "",
        "## MCAP logger",
        "",
        f"{lg['messages']} measurement messages through McapLogger (JSON, uncompressed 32 KiB"
        f" chunks): {lg['throughput_msg_s']:.0f} messages/s ({lg['MB_per_s']:.1f} MB/s,"
        f" {lg['bytes_per_msg']:.0f} bytes/message); producer cost"
        f" {lg['producer_us_per_msg']:.1f} us per log() call. A 1 kHz run logs about 3000"
        " messages/s, a 5 kHz run 15000.",
        "",
        "## CAN bus load (computed, rig_bridge.link.codec.bus_load)",
        "",
        "Per tick the setpoint and the measurement frames, plus the rig's RIG_STATUS every 5 ms"
        " and both 10 Hz heartbeats.",
        "",
        "| variant | rate | bus | no stuffing | worst-case stuffing |",
        "|---|---|---|---|---|",
    ]
    for fd, rate, br, dbr in ((False, 1000, 1e6, None), (True, 1000, 1e6, 5e6),
                              (True, 1000, 1e6, 2e6), (True, 2000, 1e6, 5e6),
                              (True, 5000, 1e6, 5e6), (False, 2000, 1e6, None)):
        kw = {"fd": fd, "bitrate": br}
        if dbr:
            kw["data_bitrate"] = dbr
        a = bus_load(rate, stuffing="none", **kw)["load"]
        b = bus_load(rate, stuffing="worst", **kw)["load"]
        bus = f"1 Mbit/s{f' / {dbr / 1e6:g} Mbit/s data' if dbr else ''}"
        lines.append(f"| {'FD' if fd else 'classic'} | {rate} Hz | {bus} | {100 * a:.1f} % |"
                     f" {100 * b:.1f} % |")
    lines.append("")
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out} (rig benchmark, Markdown)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
