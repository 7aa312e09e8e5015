#!/usr/bin/env python
"""Native FMU benchmark (issue 12), side by side in one run:

    .venv/bin/python benchmarks/bench_fmu_native.py [--steps 20000] [--md OUT.md]

- fmpy step API (per step: set the 5 inputs, doStep, get the 9 real outputs + ``sliding``):
  native FMI 2 and FMI 3 VFSBearing, the trivial pythonfmu FMU with the same interface
  (TrivialBearing) and *empty* C FMUs (the native FMI 2 / FMI 3 builds whose doStep computes
  nothing: fmpy's own call overhead, the floor); measured alternately, best of 5, per CPU
  second;
- the project's C host loop (fmu_src/native/host.c, same calls, 2-ring Mokha bearing): steps/s;
- memory per instance: resident memory per initialized instance, native (C host, 1000
  instances) and native / pythonfmu in an fmpy process (50 instances each);
- libcosim: 64 instances of one FMU in one execution (its worker threads), 1 ms steps:
  communication steps/s and instance-steps/s, native against pythonfmu.

The FMUs are built into a temporary directory first
(``build.py --trivial --platforms linux64`` and the empty one).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

IN = ("ux", "uy", "vx", "vy", "W")
OUT = ("Fx", "Fy", "N", "mu", "r", "uncovered", "k_xx", "k_xy", "k_yy")


def _fmpy_once(path: Path, n: int, rep: int) -> float:
    """Steps per CPU second of one fmpy step-API loop (FMI 2 or 3)."""
    from fmpy import extract, read_model_description

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(str(path))
    h = 1e-3
    t = h * np.arange(1, n + 1)
    ux, uy = 0.2 * np.sin(2 * np.pi * t / 2.0), 0.1 * np.cos(2 * np.pi * t / 2.0)
    rows = np.column_stack([ux, uy, np.gradient(ux, t), np.gradient(uy, t),
                            np.full(n, 1e6)]).tolist()
    ins, outs, slid = [vr[k] for k in IN], [vr[k] for k in OUT], [vr["sliding"]]
    ident = md.coSimulation.modelIdentifier
    if md.fmiVersion.startswith("3"):
        from fmpy.fmi3 import FMU3Slave

        s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=ident,
                      instanceName=f"b{rep}")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.setFloat64([vr["W"]], [1e6])
        s.exitInitializationMode()
        setr, getr = s.setFloat64, s.getFloat64
    else:
        from fmpy.fmi2 import FMU2Slave

        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=ident,
                      instanceName=f"b{rep}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr["W"]], [1e6])
        s.exitInitializationMode()
        setr, getr = s.setReal, s.getReal
    doStep, getBoolean = s.doStep, s.getBoolean
    t0 = time.process_time()
    tk = 0.0
    for row in rows:
        setr(ins, row)
        doStep(tk, h)
        getr(outs)
        getBoolean(slid)
        tk += h
    el = time.process_time() - t0
    s.terminate()
    s.freeInstance()
    return n / el


def fmpy_steps_per_s(paths: dict[str, Path], n: int, reps: int = 5) -> dict[str, float]:
    best = dict.fromkeys(paths, 0.0)
    for rep in range(reps):
        for k, p in paths.items():
            best[k] = max(best[k], _fmpy_once(p, n, rep))
    return best


def _unzip(fmu: Path, d: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    return d


def c_host(fmu: Path, td: Path, steps: int) -> tuple[str, str]:
    from fmu_src.native_fmu import compile_host

    host = compile_host(td / "host")
    d = _unzip(fmu, td / "unz")
    best = ""
    rate = 0.0
    for _ in range(5):
        out = subprocess.run(["env", "-i", str(host), str(d), "bench", str(steps)],
                             capture_output=True, text=True, check=True).stdout
        r = float(out.split("steps_per_s")[1].split()[0])
        if r > rate:
            rate, best = r, out.strip()
    mem = subprocess.run(["env", "-i", str(host), str(d), "mem", "1000"], capture_output=True,
                         text=True, check=True).stdout.strip()
    return best, mem


MEM = r"""
import sys, os
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, n = sys.argv[1], int(sys.argv[2])
md = read_model_description(path); d = extract(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
def make(i):
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="VFSBearing",
                  instanceName=f"m{i}")
    s.instantiate(); s.setupExperiment(startTime=0.0); s.enterInitializationMode()
    s.setReal([vr["W"]], [1e6]); s.exitInitializationMode(); s.doStep(0.0, 1e-3)
    return s
keep = [make(0)]
r0 = rss()
keep += [make(i) for i in range(1, n + 1)]
print((rss() - r0) / n)
"""


def fmpy_memory(path: Path, n: int = 50) -> float:
    r = subprocess.run([sys.executable, "-c", MEM, str(path), str(n)], capture_output=True,
                       text=True, timeout=600)
    return float(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else float("nan")


LIBCOSIM = r"""
import sys, time
sys.path.insert(0, sys.argv[3])
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from fmu_src.osp import quiet
quiet()
path, n = sys.argv[1], int(sys.argv[2])
ex = CosimExecution.from_step_size(1_000_000)
for i in range(64):
    idx = ex.add_local_slave(CosimLocalSlave(path, f"b{i}"))
    ex.real_initial_value(idx, 4, 1e6)
    ex.real_initial_value(idx, 0, 0.001 * (1 + i % 8))
t0, c0 = time.perf_counter(), time.process_time()
ex.simulate_until(n * 1_000_000)
print(n / (time.perf_counter() - t0), n / (time.process_time() - c0))
"""


def libcosim_64(path: Path, n: int) -> tuple[float, float]:
    r = subprocess.run([sys.executable, "-c", LIBCOSIM, str(path), str(n), str(ROOT)],
                       capture_output=True, text=True, timeout=1200)
    if r.returncode != 0:
        return float("nan"), float("nan")
    w, c = (float(x) for x in r.stdout.split())
    return w, c


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--md", help="also write the results as Markdown to this file")
    args = ap.parse_args(argv)
    lines: list[str] = []

    def p(s: str = "") -> None:
        print(s, flush=True)
        lines.append(s)

    from build import BASE_UNITS, FMUS, INT_BOUNDS
    from fmu_src.native_fmu import build_native

    with tempfile.TemporaryDirectory(prefix="bench_native_") as tds:
        td = Path(tds)
        subprocess.run([sys.executable, str(ROOT / "build.py"), "--dest", tds, "--trivial",
                        "--platforms", "linux64"],
                       check=True, capture_output=True)
        empty = {fmi: build_native(td / f"empty{fmi}" / "VFSBearing.fmu", fmi,
                                   base_units=BASE_UNITS, experiment=FMUS["VFSBearing"][2],
                                   int_bounds=INT_BOUNDS, targets=("x86_64-linux",),
                                   empty=True)[0] for fmi in (2, 3)}
        paths = {"native FMI 2": td / "native/fmi2/VFSBearing.fmu",
                 "native FMI 3": td / "native/fmi3/VFSBearing.fmu",
                 "TrivialBearing (pythonfmu, linear spring)": td / "TrivialBearing.fmu",
                 "empty C FMU, FMI 2 (floor)": empty[2],
                 "empty C FMU, FMI 3 (floor)": empty[3],
                 "VFSBearing (pythonfmu)": td / "VFSBearing.fmu"}
        p(f"Machine: {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f}; steps per measurement: {args.steps}")
        p()
        p("## fmpy step API (set 5 inputs, doStep, get 9 reals + 1 boolean; best of 5, "
          "alternating, per CPU second)")
        p()
        r = fmpy_steps_per_s(paths, args.steps)
        p("| FMU | steps/s | us/step |")
        p("|---|---:|---:|")
        for k, v in r.items():
            p(f"| {k} | {v:,.0f} | {1e6 / v:.2f} |")
        triv = r["TrivialBearing (pythonfmu, linear spring)"]
        for k in ("native FMI 2", "native FMI 3"):
            floor = r[f"empty C FMU, FMI {k[-1]} (floor)"]
            p()
            p(f"{k}: step cost / trivial pythonfmu FMU = **{triv / r[k]:.2f}x** (target <= "
              f"0.75x: {'met' if triv / r[k] <= 0.75 else 'NOT met'}); / empty C FMU (fmpy's "
              f"floor, same FMI version) = **{floor / r[k]:.2f}x**; empty / trivial = "
              f"{triv / floor:.2f}x")
        p()
        p("## C host loop (fmu_src/native/host.c under env -i, 1,000,000 steps, best of 5)")
        p()
        bench, mem = c_host(paths["native FMI 2"], td, 1_000_000)
        rate = float(bench.split("steps_per_s")[1].split()[0])
        p(f"`{bench}` (target >= 1 M steps/s: {'met' if rate >= 1e6 else 'NOT met'})")
        p()
        p("## Memory per instance (resident, initialized, one step done)")
        p()
        p(f"- C host, native FMI 2, 1000 instances: `{mem}`")
        for k in ("native FMI 2", "VFSBearing (pythonfmu)"):
            p(f"- fmpy process, {k}, 50 instances: {fmpy_memory(paths[k]) / 1024:,.0f} kB per "
              "instance")
        p()
        p("## libcosim: 64 instances of the bearing in one execution, 1 ms steps")
        p()
        p("| FMU | communication steps/s (wall) | instance-steps/s (wall) | steps/s per CPU s |")
        p("|---|---:|---:|---:|")
        for k, n in (("native FMI 2", 5000), ("VFSBearing (pythonfmu)", 500)):
            w, c = libcosim_64(paths[k], n)
            p(f"| {k} ({n} steps) | {w:,.0f} | {64 * w:,.0f} | {c:,.0f} |")
    if args.md:
        Path(args.md).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
