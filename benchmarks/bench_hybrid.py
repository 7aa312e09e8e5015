"""Hybrid-test benchmark (issue 21): loop rate, command-to-measurement delay and the energy error
of ``vfs hybrid`` against the monolithic analysis, two processes over udp_multicast in a private
network namespace (``unshare -n``, as the tests), ``vfs rig-sim --realtime`` and ``vfs hybrid``
(SCHED_FIFO by default), the 3-story example building under the first ``--duration`` s of El
Centro 1940:

- 1 kHz classic CAN, compensation model and none, with the MCAP log;
- 2 kHz CAN FD, compensation model, without and with the MCAP log.

    python benchmarks/bench_hybrid.py [--duration 20] [--runs 1] [--only 2kHz]
        [--out docs/benchmarks-hybrid.md]

Loop rate = measurements answered per second of rig time over the receive span (the rig's clock
against the PC's), ``rtt`` = setpoint sent -> its measurement received (the command-to-
measurement delay of the one-sample stream), ``latency`` = the rig's sample -> the PC; CPU =
the ``vfs hybrid`` process's CPU time over its wall time (the log's writer process not
counted), and its CPU seconds per 1000 log records (robust to the machine's load).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STRUCTURE = ROOT / "examples" / "structure_3story_hybrid.json"
RECORD = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"
CASES = (("1 kHz classic, model, MCAP log", 1000.0, False, "model", True),
         ("1 kHz classic, none, MCAP log", 1000.0, False, "none", True),
         ("2 kHz CAN FD, model, no log", 2000.0, True, "model", False),
         ("2 kHz CAN FD, model, MCAP log", 2000.0, True, "model", True))


def run_case(tmp: Path, tag: str, rate: float, fd: bool, comp: str, log: bool,
             duration: float) -> dict:
    d = tmp / tag
    d.mkdir()
    bus = "--interface udp_multicast --channel 239.74.5.9" + (" --fd" if fd else "")
    rig = d / "rig.json"  # as the tests: the controller rides out 100 ms without a setpoint
    rig.write_text(json.dumps({"name": "eucentre-sim, hybrid",
                               "controller": {"extrapolate_s": 0.1}}))
    bus += f" --rig {rig}"
    vfs = f"{sys.executable} -m bearing_model.cli"
    logarg = f"--log {d}/run.mcap" if log else ""
    script = d / "run.sh"
    script.write_text(textwrap.dedent(f"""\
        ip link set lo up
        ip route add 224.0.0.0/4 dev lo
        cd {ROOT}
        {vfs} rig-sim --specimen table2.5-group1-proto1 {bus} --rate {rate:g} --idle-timeout 60 \\
            --realtime 2> {d}/sim.err &
        {vfs} hybrid --structure {STRUCTURE} --ground-motion {RECORD} \\
            --bearing table2.5-group1-proto1 --duration {duration:g} {bus} --rate {rate:g} \\
            --compensation {comp} --summary-json {d}/s.json --quiet {logarg} > {d}/out.txt \
            2> {d}/err.txt
        wait
        """))
    subprocess.run(["unshare", "-n", "sh", str(script)], timeout=600, check=False)
    s = json.loads((d / "s.json").read_text())
    s["loop_rate_Hz"] = (s["rig_time_span_s"] * rate / s["receive_span_s"]
                         if s.get("receive_span_s") else float("nan"))
    return s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--only", default="", help="the cases whose name contains this")
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks-hybrid.md"))
    a = ap.parse_args()
    if shutil.which("unshare") is None:
        print("needs unshare (a private network namespace)", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        for i in range(a.runs):
            for j, (name, rate, fd, comp, log) in enumerate(CASES):
                if a.only not in name:
                    continue
                s = run_case(tmp, f"r{i}c{j}", rate, fd, comp, log, a.duration)
                rows.append((name, s))
                print(f"{name}: {s['end_reason']} loop {s['loop_rate_Hz']:.1f} Hz rtt"
                      f" {1e3 * s['rtt_p50_s']:.2f}/{1e3 * s['rtt_p99_s']:.2f} ms energy error"
                      f" {100 * s['energy_error']:+.2f} % CPU {s['cpu_fraction']:.2f} underruns"
                      f" {s['underruns']} seq gaps {s['seq_gaps']}", file=sys.stderr)
    load = os.getloadavg()
    lines = [
        "# Hybrid-test benchmark (benchmarks/bench_hybrid.py)", "",
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average"
        f" {load[0]:.1f}/{load[1]:.1f}, {a.duration:g} s of El Centro 1940 on the 3-story example"
        " building (examples/structure_3story_hybrid.json), table2.5-group1-proto1 as model and"
        " specimen, `vfs rig-sim --realtime` and `vfs hybrid` (SCHED_FIFO) in a private network"
        " namespace over udp_multicast, the rig eucentre-sim with the controller's extrapolate_s"
        " at 0.1 s (as the tests). Command:", "",
        "```sh", f"python benchmarks/bench_hybrid.py --duration {a.duration:g}  # needs: root",
        "```",
        "",
        "| case | end | steps | loop rate Hz | rtt p50/p99 ms | latency p99 ms | underruns |"
        " deadline misses | peak error % | RMS/peak % | energy error % | tracking energy % |"
        " twin error % | CPU | CPU s / 1000 log records |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in rows:
        lines.append(
            f"| {name} | {s['end_reason']} | {s['hybrid_steps']} | {s['loop_rate_Hz']:.1f} |"
            f" {1e3 * s['rtt_p50_s']:.2f}/{1e3 * s['rtt_p99_s']:.2f} |"
            f" {1e3 * s['latency_p99_s']:.2f} | {s['underruns']} | {s['deadline_misses']} |"
            f" {100 * s['peak_error']:+.2f} | {100 * s['rms_over_peak_applied']:.2f} |"
            f" {100 * s['energy_error']:+.2f} | {100 * s['tracking_energy_error']:+.2f} |"
            f" {100 * s['twin_rms_over_peak']:.1f} | {s['cpu_fraction']:.2f} |"
            + (f" {1e3 * s['cpu_s'] / s['log_messages']:.3f} |" if s.get("log_messages")
               else " - |"))
    lines += ["", "Energy error = (E_bearing of the test - E_bearing of the monolithic analysis)"
              " / E_input of the analysis at the end of the record; tracking energy = the work"
              " of the measured force on the displacement tracking error (n_b x), over the same"
              " E_input (docs/hybrid.md).", ""]
    Path(a.out).write_text("\n".join(lines))
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
