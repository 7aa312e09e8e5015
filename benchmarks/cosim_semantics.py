#!/usr/bin/env python
"""Co-simulation error of the FMUs' input semantics in four masters (issue 26, "Step semantics").

    .venv/bin/python benchmarks/cosim_semantics.py --fmus DIR --label after --json after.json
    .venv/bin/python benchmarks/cosim_semantics.py --table before.json after.json

For each master x communication step {1 ms, 5 ms} x structure {rigid mass, 3-story}, the same
ground motion (El Centro 1940 Array #9 180, ``data/ground_motions/``, the first ``--t-end`` s,
x only) runs through ShearBuilding.fmu + VFSBearing.fmu, and the isolator displacement ux and the
bearing force Fx are compared with the monolithic analysis (``bearing_model.analysis.run_analysis``,
Newmark + Newton at 1 ms, same bearing table2.5-group2 and structure):

- ``e_u``, ``e_F``: RMS error of ux / Fx over the record divided by the reference's peak |ux| / |Fx|
  (peak-normalised RMS), in %;
- ``p_u``: relative error of the peak |ux|, in %.

Masters: ``libcosim`` (libcosimpy, fixedStep: Jacobi), ``ecos`` (ecospy, an SSP of the two FMUs,
in a subprocess: it needs libtbb on LD_LIBRARY_PATH), ``master`` (the project's fmpy master
``fmu_src/master.py``, Gauss-Seidel with force extrapolation, its default, and ``iterated``),
and ``fmusim`` (the Modelica Reference-FMUs simulator; it runs one FMU from an input CSV, so the
structure is not in the loop: the bearing is driven with the monolithic analysis's own
displacement, velocity and load history sampled at 1 ms, and its force is compared with the
monolithic force: exactly where reading the inputs as u(t) or u(t + h) matters).

Builds: ``native`` (native/fmi2/VFSBearing.fmu; in fmusim also native/fmi3) and ``python`` (the
pythonfmu VFSBearing.fmu). The structure is always the pythonfmu ShearBuilding.fmu of the same
directory. ``--fmus DIR`` is a ``build.py --dest DIR --platforms linux64`` output: the "before"
table uses the FMUs of commit 335d8a4 (see docs/fmu.md, "Step semantics").
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "fmu"))

from fmu_testlib import STORY, G  # noqa: E402  (the scenario of the co-simulation tests)

RECORD = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"
DT_REF = 1e-3
FMUSIM = Path(os.environ.get("FMUSIM", "/work/tools/bin/fmusim"))
STRUCTURES = {0: "rigid mass", 3: "3-story"}


def ground_motion(t_end: float, out: Path) -> tuple[np.ndarray, np.ndarray]:
    """The record's first ``t_end`` s resampled (linear) at DT_REF; also written to ``out`` as
    the structure FMU's ``ground_motion_file`` (t,ag_x, the same piecewise-linear signal)."""
    data = np.genfromtxt(RECORD, delimiter=",", names=True)
    tr, ar = data["time_s"], data["acc_mps2"]
    t = np.arange(0.0, t_end + DT_REF / 2, DT_REF)
    ag = np.interp(t, tr, ar)
    np.savetxt(out, np.column_stack([t, ag]), delimiter=",", header="t,ag_x", comments="",
               fmt="%.10g")
    return t, ag


def monolithic(n_stories: int, ag: np.ndarray) -> dict[str, np.ndarray]:
    from fmu_testlib import monolithic_history

    from bearing_model.analysis.groundmotion import GroundMotion

    h = monolithic_history(n_stories, GroundMotion(DT_REF, ag))
    return {k: np.asarray(h[k], dtype=float) for k in ("t", "ux", "uy", "vx", "vy", "Fx", "N")}


def structure_params(n_stories: int, gm_file: Path) -> dict[str, Any]:
    return {"n_stories": n_stories, **STORY, "ground_motion_file": str(gm_file)}


def errors(t: np.ndarray, ux: np.ndarray | None, fx: np.ndarray,
           ref: dict[str, np.ndarray]) -> dict[str, float]:
    """e_u, p_u, e_F [%] on the points t > 0 that lie inside the reference."""
    keep = (t > 0) & (t <= ref["t"][-1] + 1e-9)
    t, fx = t[keep], fx[keep]
    rf = np.interp(t, ref["t"], ref["Fx"])
    peak_f = float(np.max(np.abs(ref["Fx"])))
    out = {"e_F": 100 * math.sqrt(float(np.mean((fx - rf) ** 2))) / peak_f}
    if ux is not None:
        ux = ux[keep]
        ru = np.interp(t, ref["t"], ref["ux"])
        pk = float(np.max(np.abs(ref["ux"])))
        out["e_u"] = 100 * math.sqrt(float(np.mean((ux - ru) ** 2))) / pk
        out["p_u"] = 100 * abs(float(np.max(np.abs(ux))) - pk) / pk
    return out


# ------------------------------------------------------------------ masters
def run_libcosim(bearing: Path, structure: Path, t_end: float, h: float,
                 sp: dict[str, Any]) -> dict[str, np.ndarray]:
    from fmu_src.osp import run_libcosim as run

    r = run(bearing, structure, t_end, h, structure_params=sp)
    return {"t": r["t"], "ux": r["ux"], "Fx": r["Fx"]}


def run_master(bearing: Path, structure: Path, t_end: float, h: float, sp: dict[str, Any],
               scheme: str) -> dict[str, np.ndarray]:
    from fmu_src.master import cosimulate

    r = cosimulate(str(bearing), str(structure), t_end, h, scheme=scheme.split(",")[0],
                   structure_params=sp, bearing_slopes=scheme == "jacobi, ux' = vx")
    return {"t": r["t"], "ux": r["ux"], "Fx": r["Fx"]}


def run_ecos(bearing: Path, structure: Path, t_end: float, h: float, sp: dict[str, Any],
             tmp: Path) -> dict[str, np.ndarray]:
    env = dict(os.environ)
    lib = Path(sys.prefix) / "lib"  # the tbb wheel's libtbb.so.12
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        p for p in (str(lib), env.get("LD_LIBRARY_PATH")) if p)
    runner = ROOT / "tests" / "fmu" / "ecos_runner.py"
    r = subprocess.run([sys.executable, str(runner), "ssp", str(bearing), str(structure),
                        repr(t_end), repr(h), json.dumps({"building": sp}),
                        str(tmp / "system.ssp")],
                       capture_output=True, text=True, env=env, timeout=3600, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"ecos failed ({r.returncode}): {r.stderr[-2000:]}")
    d = json.loads(r.stdout.strip().splitlines()[-1])
    return {k: np.asarray(d[k], dtype=float) for k in ("t", "ux", "Fx")}


def run_fmusim(bearing: Path, t_end: float, h: float, ref: dict[str, np.ndarray],
               tmp: Path, fmi: int) -> dict[str, np.ndarray]:
    """The bearing alone in fmusim, its inputs from the monolithic history (CSV at DT_REF)."""
    inp = tmp / "input.csv"
    cols = [ref["t"], ref["ux"], np.zeros_like(ref["t"]), ref["vx"], np.zeros_like(ref["t"]),
            ref["N"] * 0 + ref["W"]]
    np.savetxt(inp, np.column_stack(cols), delimiter=",", header="time,ux,uy,vx,vy,W",
               comments="", fmt="%.17g")
    out = tmp / "out.csv"
    env = dict(os.environ)
    if fmi == 0:  # the pythonfmu FMU: its Python needs the packages of this interpreter
        import sysconfig

        env["PYTHONPATH"] = sysconfig.get_paths()["purelib"]
    cmd = [str(FMUSIM), "--interface-type", "cs", "--stop-time", repr(t_end),
           "--output-interval", repr(h), "--start-value", "W", repr(float(ref["W"])),
           "--input-file", str(inp), "--output-variable", "Fx", "--output-file", str(out),
           str(bearing)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"fmusim failed ({r.returncode}): {(r.stderr or r.stdout)[-2000:]}")
    d = np.genfromtxt(out, delimiter=",", names=True)
    return {"t": np.asarray(d["time"], dtype=float), "ux": None, "Fx": np.asarray(d["Fx"])}


def run_replay(t_end: float, h: float, ref: dict[str, np.ndarray]) -> dict[str, Any]:
    """The fmusim cell's bearing as a master that passes the slopes ux' = vx would drive it
    (fmusim passes none): bearing_model's element, stepped as the FMUs step (ceil(h / 1 ms)
    sub-steps on a straight path from the inputs reached to u(t) + h vx(t), vx held), from the
    monolithic history sampled at t = k h."""
    from bearing_model import VFSBearing, load_bearing

    w = float(ref["W"])
    el = VFSBearing(load_bearing("table2.5-group2"), weight=w)
    t = np.arange(0.0, t_end + h / 2, h)
    ux, vx = np.interp(t, ref["t"], ref["ux"]), np.interp(t, ref["t"], ref["vx"])
    el.set_trial(ux[0], 0.0, vx[0], 0.0, w, dt=0.0)
    el.commit()
    n = max(1, math.ceil(h / 1e-3 - 1e-9))
    u0, v0 = ux[0], vx[0]
    fx = [0.0]
    for k in range(len(t) - 1):
        target = ux[k] + h * vx[k]
        for j in range(1, n + 1):
            s = j / n
            r = el.set_trial(u0 + s * (target - u0), 0.0, v0 + s * (vx[k] - v0), 0.0, w,
                             dt=h / n)
            el.commit()
        u0, v0 = target, vx[k]
        fx.append(r.Fx)
    return {"t": t, "ux": None, "Fx": np.array(fx)}


def cells(fmus: Path, t_end: float, steps: list[float], masters: list[str],
          builds: list[str], bearing_fmus: Path | None = None) -> list[dict[str, Any]]:
    tmp = Path(tempfile.mkdtemp(prefix="vfs_cosim_semantics_"))
    rows: list[dict[str, Any]] = []
    try:
        gm_file = tmp / "elcentro.csv"
        _, ag = ground_motion(t_end, gm_file)
        structure = fmus / "ShearBuilding.fmu"
        bd = bearing_fmus or fmus
        bearing = {"native": bd / "native" / "fmi2" / "VFSBearing.fmu",
                   "native-fmi3": bd / "native" / "fmi3" / "VFSBearing.fmu",
                   "python": bd / "VFSBearing.fmu"}
        for n in STRUCTURES:
            ref = monolithic(n, ag)
            ref["W"] = np.array(G * (STORY["m_base"] + n * STORY["story_mass"]))
            sp = structure_params(n, gm_file)
            for h in steps:
                for master in masters:
                    runs: list[tuple[str, str, Any]] = []
                    for b in builds:
                        if master == "libcosim":
                            runs.append(("libcosim", b, partial(
                                run_libcosim, bearing[b], structure, t_end, h, sp)))
                        elif master == "ecos":
                            runs.append(("ecos", b, partial(
                                run_ecos, bearing[b], structure, t_end, h, sp, tmp)))
                        elif master == "master":
                            for scheme in ("gauss-seidel", "iterated", "jacobi, held",
                                           "jacobi, ux' = vx"):
                                runs.append((f"master {scheme}", b, partial(
                                    run_master, bearing[b], structure, t_end, h, sp, scheme)))
                        elif master == "replay" and b == "native":
                            runs.append(("element replay, ux' = vx", "bearing_model", partial(
                                run_replay, t_end, h, ref)))
                        elif master == "fmusim":
                            kinds = [("native", 2), ("native-fmi3", 3)] if b == "native" else [
                                (b, 0)]
                            for k, fmi in kinds:
                                runs.append(("fmusim", k, partial(
                                    run_fmusim, bearing[k], t_end, h, ref, tmp, fmi)))
                    for name, b, fn in runs:
                        t0 = time.perf_counter()
                        row: dict[str, Any] = {"master": name, "build": b,
                                               "structure": STRUCTURES[n], "h": h}
                        try:
                            r = fn()
                            row.update(errors(r["t"], r["ux"], r["Fx"], ref))
                        except Exception as exc:  # noqa: BLE001 - a cell that fails is reported
                            row["error"] = f"{type(exc).__name__}: {exc}"[:300]
                        row["wall_s"] = round(time.perf_counter() - t0, 1)
                        rows.append(row)
                        print(json.dumps(row), file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rows


def fmt(row: dict[str, Any] | None) -> str:
    if row is None:
        return "-"
    if "error" in row:
        return "fails"
    if "e_u" in row:
        return f"{row['e_u']:.3g} / {row['p_u']:.3g} / {row['e_F']:.3g}"
    return f"F {row['e_F']:.3g}"


def table(before: list[dict[str, Any]], after: list[dict[str, Any]]) -> str:
    """Markdown: one row per master and build, one column per structure and step, each cell
    ``e_u / p_u / e_F`` (fmusim, replay: ``F e_F``) before -> after."""
    def key(r: dict[str, Any]) -> tuple[str, str, str, float]:
        return (r["master"], r["build"], r["structure"], r["h"])

    b = {key(r): r for r in before}
    a = {key(r): r for r in after}
    order: list[tuple[str, str]] = []
    for r in after + before:
        mk = (r["master"], r["build"])
        if mk not in order:
            order.append(mk)
    cols = [(s, h) for s in STRUCTURES.values() for h in sorted({r["h"] for r in after})]
    head = "| master | build | " + " | ".join(f"{s}, {h * 1e3:g} ms" for s, h in cols) + " |"
    lines = [head, "|---|---|" + "---:|" * len(cols)]
    for m, bd in order:
        cells_ = []
        for s, h in cols:
            cells_.append(f"{fmt(b.get((m, bd, s, h)))} → {fmt(a.get((m, bd, s, h)))}")
        lines.append(f"| {m} | {bd} | " + " | ".join(cells_) + " |")
    return "\n".join(lines)


def sensitivity(fmus: Path, t_end: float, h: float, k_max: int) -> None:
    """The rounding floor of a cell: the rigid-mass Gauss-Seidel run of ``master.py`` with the
    ground motion scaled by 1 + k 2^-52 (k = -k_max..k_max, a change in the last bit of the
    excitation), and the spread of e_u, p_u, e_F over those runs."""
    tmp = Path(tempfile.mkdtemp(prefix="vfs_cosim_sensitivity_"))
    try:
        gm_file = tmp / "elcentro.csv"
        _, ag = ground_motion(t_end, gm_file)
        ref = monolithic(0, ag)
        runs = []
        for k in range(-k_max, k_max + 1):
            sp = {**structure_params(0, gm_file), "ground_motion_scale": 1.0 + k * 2.0**-52}
            r = run_master(fmus / "native" / "fmi2" / "VFSBearing.fmu", fmus / "ShearBuilding.fmu",
                           t_end, h, sp, "gauss-seidel")
            runs.append(errors(r["t"], r["ux"], r["Fx"], ref))
            print(f"k = {k:+d}: {fmt(runs[-1])}  (e_F {runs[-1]['e_F']:.7g})")
        for key in ("e_u", "p_u", "e_F"):
            v = [e[key] for e in runs]
            print(f"{key}: {min(v):.7g} .. {max(v):.7g} (spread {max(v) - min(v):.2g})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmus", type=Path, help="directory of a build.py --dest DIR build")
    ap.add_argument("--bearing-fmus", type=Path,
                    help="take the bearing FMUs from this build instead (default: --fmus)")
    ap.add_argument("--label", default="", help="name of this run in the JSON")
    ap.add_argument("--json", type=Path, help="write the cells to this file")
    ap.add_argument("--t-end", type=float, default=12.0)
    ap.add_argument("--steps", default="0.001,0.005")
    ap.add_argument("--masters", default="libcosim,ecos,master,fmusim,replay")
    ap.add_argument("--builds", default="native,python")
    ap.add_argument("--table", nargs=2, type=Path, metavar=("BEFORE.json", "AFTER.json"),
                    help="print the before/after table of two runs")
    ap.add_argument("--sensitivity", type=int, metavar="K",
                    help="instead: the rigid-mass Gauss-Seidel cell at each --steps with the "
                         "excitation scaled by 1 + k 2^-52, k = -K..K (the cell's rounding floor)")
    args = ap.parse_args(argv)
    if args.table:
        bj, aj = (json.loads(p.read_text()) for p in args.table)
        print(table(bj["cells"], aj["cells"]))
        return 0
    if args.fmus is None:
        ap.error("--fmus DIR (or --table)")
    if args.sensitivity is not None:
        for h in (float(x) for x in args.steps.split(",")):
            print(f"h = {h * 1e3:g} ms")
            sensitivity(args.fmus.resolve(), args.t_end, h, args.sensitivity)
        return 0
    rows = cells(args.fmus.resolve(), args.t_end, [float(s) for s in args.steps.split(",")],
                 args.masters.split(","), args.builds.split(","),
                 args.bearing_fmus.resolve() if args.bearing_fmus else None)
    if args.json:
        args.json.write_text(json.dumps({"label": args.label, "t_end": args.t_end,
                                         "cells": rows}, indent=1))
    for r in rows:
        print(f"{r['master']:24s} {r['build']:13s} {r['structure']:11s} {r['h'] * 1e3:3g} ms  "
              f"{fmt(r)}  {r.get('error', '')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
