#!/usr/bin/env python
"""FMU benchmark: step cost of VFSBearing.fmu vs a trivial pythonfmu FMU, libcosim throughput,
and co-simulation accuracy versus the monolithic analysis.

    .venv/bin/python benchmarks/bench_fmu.py [--steps 20000] [--accuracy] [--md OUT.md]

- fmpy step API (per step: fmi2SetReal of the 5 inputs, fmi2DoStep, fmi2GetReal of the 9 real
  outputs + fmi2GetBoolean of ``sliding``), VFSBearing and TrivialBearing (same inputs/outputs,
  linear spring) in the same run, best of 3 repetitions; the target is VFSBearing's step cost at
  most 2x the trivial FMU's.
- libcosim (libcosimpy): steps/s of the bearing alone and of the bearing + 3-story building
  system at 1 ms.
- ``--accuracy``: peak isolator displacement error and relative RMS history error against
  bearing_model.analysis.run_analysis for 1, 2, 5, 10 ms communication steps (libcosim, and the
  fmpy master's jacobi / gauss-seidel / iterated schemes), rigid mass and 3-story building.

The FMUs are built into a temporary directory first
(``build.py --trivial --platforms linux64``).
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

IN = ("ux", "uy", "vx", "vy", "W")
OUT = ("Fx", "Fy", "N", "mu", "r", "uncovered", "k_xx", "k_xy", "k_yy")


def fmpy_steps_per_s(paths: list[Path], n: int, reps: int = 5) -> list[float]:
    """Best-of-``reps`` steps/s of each FMU, the FMUs measured alternately (fair under load)."""
    best = [0.0] * len(paths)
    for rep in range(reps):
        for i, path in enumerate(paths):
            best[i] = max(best[i], _fmpy_once(path, n, rep))
    return best


def _fmpy_once(path: Path, n: int, rep: int) -> float:
    """Steps per CPU second (time.process_time: robust to other processes on the machine)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(str(path))
    h = 1e-3
    t = h * np.arange(1, n + 1)
    ux = 0.2 * np.sin(2 * np.pi * t / 2.0)
    uy = 0.1 * np.cos(2 * np.pi * t / 2.0)
    vx, vy = np.gradient(ux, t), np.gradient(uy, t)
    rows = np.column_stack([ux, uy, vx, vy, np.full(n, 1e6)]).tolist()
    ins = [vr[k] for k in IN]
    outs = [vr[k] for k in OUT]
    slid = [vr["sliding"]]
    s = FMU2Slave(guid=md.guid, unzipDirectory=d,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"b{rep}")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["W"]], [1e6])
    s.exitInitializationMode()
    setReal, doStep, getReal, getBoolean = s.setReal, s.doStep, s.getReal, s.getBoolean
    t0 = time.process_time()
    tk = 0.0
    for row in rows:
        setReal(ins, row)
        doStep(tk, h)
        getReal(outs)
        getBoolean(slid)
        tk += h
    el = time.process_time() - t0
    s.terminate()
    s.freeInstance()
    return n / el


def libcosim_steps_per_s(fmus: Path, n: int) -> dict[str, tuple[float, float]]:
    """Steps per wall second and per CPU second (all threads of the process)."""
    from fmu_testlib import structure_params
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    from fmu_src.osp import quiet, run_libcosim

    quiet()
    out = {}
    for name in ("VFSBearing", "TrivialBearing"):
        ex = CosimExecution.from_step_size(1_000_000)
        sl = CosimLocalSlave(str(fmus / f"{name}.fmu"), "b")
        ex.add_local_slave(sl)
        ex.real_initial_value(0, 4, 1e6)  # W
        t0, c0 = time.perf_counter(), time.process_time()
        ex.simulate_until(n * 1_000_000)
        out[f"{name} alone"] = (n / (time.perf_counter() - t0), n / (time.process_time() - c0))
        del ex, sl
    t0, c0 = time.perf_counter(), time.process_time()
    run_libcosim(fmus / "VFSBearing.fmu", fmus / "ShearBuilding.fmu", n * 1e-3, 1e-3,
                 structure_params=structure_params(3))
    out["VFSBearing + ShearBuilding (3 stories)"] = (
        n / (time.perf_counter() - t0), n / (time.process_time() - c0)
    )
    return out


def accuracy(fmus: Path) -> list[tuple]:
    from fmu_testlib import T_END, compare, monolithic, structure_params

    from fmu_src.master import cosimulate
    from fmu_src.osp import run_libcosim

    rows = []
    for ns in (0, 3):
        ref = monolithic(ns)
        for h in (1e-3, 2e-3, 5e-3, 1e-2):
            refh = ref if h == 1e-3 else monolithic(ns, dt=h)
            t0 = time.perf_counter()
            r = run_libcosim(fmus / "VFSBearing.fmu", fmus / "ShearBuilding.fmu", T_END, h,
                             structure_params=structure_params(ns))
            el = time.perf_counter() - t0
            rows.append((ns, h, "libcosim fixedStep", *compare(r["t"], r["ux"], r["uy"], ref),
                         compare(r["t"], r["ux"], r["uy"], refh)[1], 1.0, el))
            for scheme in ("jacobi", "gauss-seidel", "iterated"):
                t0 = time.perf_counter()
                r = cosimulate(str(fmus / "VFSBearing.fmu"), str(fmus / "ShearBuilding.fmu"),
                               T_END, h, scheme=scheme, structure_params=structure_params(ns))
                el = time.perf_counter() - t0
                rows.append((ns, h, f"master {scheme}", *compare(r["t"], r["ux"], r["uy"], ref),
                             compare(r["t"], r["ux"], r["uy"], refh)[1],
                             float(np.mean(r["iterations"][1:])), el))
            print(f"  accuracy: {ns} stories, h = {h * 1e3:g} ms done", file=sys.stderr)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--accuracy", action="store_true")
    ap.add_argument("--md", help="also write the results as Markdown to this file")
    args = ap.parse_args(argv)
    lines = []

    def p(s: str = "") -> None:
        print(s)
        lines.append(s)

    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as td:
        fmus = Path(td)
        subprocess.run([sys.executable, str(ROOT / "build.py"), "--dest", td, "--trivial",
                        "--platforms", "linux64"],
                       check=True, capture_output=True)
        p(f"Machine: {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}, {__import__('os').cpu_count()} cores; "
          f"steps per measurement: {args.steps}")
        p()
        p("## fmpy step API (set 5 inputs, doStep, get 9 reals + 1 boolean; best of 5, "
          "alternating, per CPU second)")
        p()
        vfs, triv = fmpy_steps_per_s(
            [fmus / "VFSBearing.fmu", fmus / "TrivialBearing.fmu"], args.steps
        )
        p("| FMU | steps/s | us/step |")
        p("|---|---:|---:|")
        p(f"| VFSBearing | {vfs:,.0f} | {1e6 / vfs:.1f} |")
        p(f"| TrivialBearing (linear spring) | {triv:,.0f} | {1e6 / triv:.1f} |")
        ratio = triv / vfs
        p()
        p(f"Step cost ratio VFSBearing / trivial: **{ratio:.2f}x** (target <= 2x: "
          f"{'met' if ratio <= 2 else 'NOT met'})")
        p()
        p("## libcosim (libcosimpy, fixedStep, 1 ms)")
        p()
        p("| system | steps/s (wall) | steps/s (CPU) |")
        p("|---|---:|---:|")
        for k, (w, c) in libcosim_steps_per_s(fmus, args.steps).items():
            p(f"| {k} | {w:,.0f} | {c:,.0f} |")
        if args.accuracy:
            p()
            p("## Co-simulation accuracy vs monolithic analysis (run_analysis, dt 1 ms)")
            p()
            p("Ground motion: bi-directional harmonic pulse 0.15 g, 1.5 s, 3 cycles (y 90 deg "
              "ahead), 8 s; bearing table2.5-group2; base mass 100 t (+ 3 x 100 t stories, "
              "1.25e8 N/m, 2 % stiffness-proportional at 4 s).")
            p()
            p("Errors against the monolithic analysis at dt = 1 ms; the last error column is "
              "the history error against the monolithic analysis at dt = h (the coupling "
              "error alone).")
            p()
            p("| structure | h [ms] | coupling | peak error [%] | history error [%] | "
              "history error vs mono(h) [%] | iterations/step | wall [s] |")
            p("|---|---:|---|---:|---:|---:|---:|---:|")
            for ns, h, name, pe, he, heh, it, el in accuracy(fmus):
                label = "rigid mass" if ns == 0 else f"{ns}-story"
                p(f"| {label} | {h * 1e3:g} | {name} | {100 * pe:.3f} | {100 * he:.3f} | "
                  f"{100 * heh:.3f} | {it:.2f} | {el:.2f} |")
    if args.md:
        Path(args.md).write_text("\n".join(lines) + "\n")
    return 0 if math.isfinite(vfs) else 1


if __name__ == "__main__":
    sys.exit(main())
