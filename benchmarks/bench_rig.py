"""Rig bridge benchmark: closed-loop rate across processes, MCAP logger throughput, bus load.

    .venv/bin/python benchmarks/bench_rig.py [--quick] [--out docs/benchmarks-rig.md]

- timer baseline: a bare Python 1 kHz loop (perf_counter deadline, short sleep + spin), no CAN:
  the platform's own late-tick rate;
- closed loop: ``vfs rig-sim`` and ``vfs replay`` as two processes over python-can's udp_multicast
  inside a private network namespace (``unshare -n``; never multicast in the default namespace),
  at 1, 2 and 5 kHz (classic framing at 1 kHz; CAN FD framing at all rates since classic CAN at
  1 Mbit/s cannot carry 2 kHz), default scheduling and ``--realtime`` (SCHED_FIFO): deadline-miss
  rate, round-trip latency p50/p99, bridge CPU use (process time / wall time, writer thread
  included), sequence gaps, prediction error;
- MCAP logger: messages per second through :class:`rig_bridge.log.McapLogger` (writer thread,
  JSON encoding, 32 KiB chunks) and the producer's cost per ``log()`` call;
- CAN bus load (computed) for the classic and FD variants.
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


def closed_loop(rate: float, fd: bool, realtime: bool, protocol: str, tmp: Path) -> dict:
    """One rig-sim + replay pair in a fresh network namespace; the replay's summary dict."""
    vfs = f"{sys.executable} -m bearing_model.cli"
    tag = f"{int(rate)}{'fd' if fd else 'c'}{'rt' if realtime else ''}{abs(hash(protocol)) % 997}"
    summ = tmp / f"summary-{tag}.json"
    log = tmp / f"log-{tag}.mcap"
    flags = (" --fd" if fd else "") + (" --realtime" if realtime else "")
    bus = f"--interface udp_multicast --channel 239.74.9.1 --rate {rate:g}{flags}"
    script = tmp / f"bench-{tag}.sh"
    script.write_text(f"""set -u
ip link set lo up
ip route add 224.0.0.0/4 dev lo
cd {ROOT}
{vfs} rig-sim --specimen table2.5-group1-proto1 {bus} --idle-timeout 5 2> {tmp}/sim-{tag}.err &
SIM=$!
{vfs} replay --protocol {protocol} --bearing table2.5-group1-proto1 {bus} --log {log} \\
    --summary-json {summ} --quiet --watchdog 2 > /dev/null
wait $SIM
""")
    r = subprocess.run(["unshare", "-n", "sh", str(script)], capture_output=True, text=True,
                       timeout=600)
    if not summ.exists():
        return {"rate_Hz": rate, "fd": fd, "realtime": realtime, "error": r.stderr[-300:]}
    s = json.loads(summ.read_text())
    s.update(fd=fd, realtime=realtime)
    return s


def logger_throughput(n: int = 100_000) -> dict:
    from rig_bridge.log import McapLogger

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.mcap"
        L = McapLogger(path)
        meas = {"seq": 0, "t": 0.0, "ux": 0.123456789, "uy": 0.0, "vx": 0.5, "vy": 0.0,
                "W": 1.227e6, "Fx": 123456.7, "Fy": 0.0, "temperature": 20.0, "status": 0,
                "rtt": 0.0003}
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter closed-loop runs")
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks-rig.md"))
    ap.add_argument("--no-realtime", action="store_true", help="skip the SCHED_FIFO runs")
    args = ap.parse_args()

    from rig_bridge.codec import bus_load

    cycles = 1
    proto = {"name": "bench-harmonic", "W": 1.227e6, "segments": [
        {"type": "harmonic", "amplitude": 0.3, "peak_velocity": 0.5, "cycles": cycles}]}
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
        if can_netns:
            configs = [(1000.0, False, "eucentre-harmonic"), (1000.0, False, str(pfile)),
                       (1000.0, True, str(pfile)), (2000.0, True, str(pfile)),
                       (5000.0, True, str(pfile))]
            if args.quick:
                configs = configs[1:]
            for rt in ([False] if args.no_realtime else [False, True]):
                for rate, fd, prot in configs:
                    s = closed_loop(rate, fd, rt, prot, tmp)
                    s["protocol_label"] = "eucentre-harmonic" if prot == "eucentre-harmonic" \
                        else "bench"
                    s["loadavg"] = os.getloadavg()[0]
                    print({k: s.get(k) for k in ("rate_Hz", "fd", "realtime",
                                                 "deadline_miss_rate", "rtt_p50_s", "rtt_p99_s",
                                                 "cpu_fraction", "seq_gaps", "rms_over_peak",
                                                 "loadavg", "error")}, file=sys.stderr)
                    results.append(s)
    lg = logger_throughput()
    print("logger", lg, file=sys.stderr)
    load1 = os.getloadavg()

    lines = [
        "# Rig bridge benchmark",
        "",
        f"Command: `.venv/bin/python benchmarks/bench_rig.py{' --quick' if args.quick else ''}`"
        f" ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.processor() or ''}"
        f" {os.cpu_count()} cores, Python {platform.python_version()}).",
        f"Load average (1/5/15 min) before: {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f},"
        f" after: {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f}. The machine is shared with other"
        " engineers' jobs; timing numbers depend strongly on that load.",
        "",
        "## Timer baseline (no CAN, no model)",
        "",
        f"Bare Python 1 kHz loop, perf_counter deadlines, sleep + 0.2 ms spin, 3 s: late ticks"
        f" (> 0.5 ms) {100 * base['late_rate']:.2f} %, worst {base['late_max_ms']:.1f} ms.",
        "",
        "## Closed loop across processes (udp_multicast in a private network namespace)",
        "",
        f"Protocol: harmonic {proto['segments'][0]}, model and specimen"
        " table2.5-group1-proto1, rig eucentre-sim, MCAP log on. Deadline miss: setpoint sent"
        " > 0.5 period after its deadline. RTT: setpoint sent -> last measurement frame of that"
        " seq received. CPU: bridge process time / wall time (control + writer threads).",
        "",
        "`eucentre-harmonic` rows are the acceptance run (3 cycles +-0.3 m at 0.5 m/s, 15080"
        " ticks); `bench` rows use the 1-cycle protocol above.",
        "",
        "| protocol | rate | framing | sched | ticks | deadline misses | stall bursts |"
        " worst late | RTT p50 | RTT p99 | bridge CPU | seq gaps | RMS/peak | load avg |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in results:
        if "error" in s:
            lines.append(f"| {s.get('protocol_label', '')} | {s['rate_Hz']:g} Hz |"
                         f" {'FD' if s['fd'] else 'classic'} |"
                         f" {'FIFO' if s['realtime'] else 'default'} | failed: "
                         f"{s['error'][:80]!r} | | | | | | | | | |")
            continue
        lines.append(
            f"| {s['protocol_label']} | {s['rate_Hz']:g} Hz | {'FD' if s['fd'] else 'classic'} |"
            f" {'FIFO' if s['realtime'] else 'default'} | {s['n_setpoints']} |"
            f" {100 * s['deadline_miss_rate']:.2f} % | {s.get('miss_bursts', '')} |"
            f" {1e3 * s['late_max_s']:.1f} ms | {1e3 * s['rtt_p50_s']:.2f} ms |"
            f" {1e3 * s['rtt_p99_s']:.2f} ms | {100 * s['cpu_fraction']:.0f} % |"
            f" {s['seq_gaps']} | {100 * s['rms_over_peak']:.2f} % | {s['loadavg']:.1f} |")
    if not results:
        lines.append("| (unshare -n not permitted: not measured) ||||||||||||||")
    lines += [
        "",
        "## MCAP logger",
        "",
        f"{lg['messages']} measurement messages through McapLogger (JSON, uncompressed 32 KiB"
        f" chunks): {lg['throughput_msg_s']:.0f} messages/s ({lg['MB_per_s']:.1f} MB/s,"
        f" {lg['bytes_per_msg']:.0f} bytes/message); producer cost"
        f" {lg['producer_us_per_msg']:.1f} us per log() call. A 1 kHz run logs about 3000"
        " messages/s.",
        "",
        "## CAN bus load (computed, rig_bridge.codec.bus_load)",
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
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
