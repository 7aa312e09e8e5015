"""Benchmark of the time-history analysis (issues 3 and 16); not a test.

1. Per analysis, rigid mass: this project against openseespy ``singleFPBearing`` on the same SDOF
   and records, in one process, repetitions interleaved (median and best): the whole
   ``run_analysis`` call (compiled driver), its C call alone, the Python reference
   (``compiled=False``), OpenSees stepped from Python (``analyze(1)`` loop) and in one
   ``analyze(n)`` call with recorders; the 2- and 3-ring VFS beside the single-ring FPS.
2. Accuracy of the pair (the cross-checks of docs/benchmarks-analysis.md).
3. Batches of synthetic records: one ``run_analysis`` after the other, and in one
   ``analysis.compiled.run_batch`` call on 1 and 2 threads.
4. Scaling with record length (rigid mass) and with the number of stories (stick models).
5. ``vfs analyze`` as a whole process on a 30 s record against an openseespy script doing the
   same (benchmarks/opensees_analyze.py), and where the time goes (benchmarks/analyze_phases.py).

Usage: ``.venv/bin/python benchmarks/bench_analysis.py [--repeat 7] [--batch 100] [--quick]
[--json FILE]``. The machine's 1-minute load average is printed with each section.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

W = 80e3
MED = statistics.median


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def timed(fn):  # noqa: ANN001, ANN201
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def ms(x: float) -> str:
    return f"{x * 1e3:.2f}"


def section1(rep: int, res: dict) -> None:
    from bearing_model import load_bearing
    from bearing_model.analysis import opensees_rigid_mass, run_analysis
    from bearing_model.analysis.groundmotion import G, GroundMotion, read_csv, synthetic

    fps = load_bearing("table2.3-fps")
    fr = fps.rings[0].friction.to_dict()
    t = np.arange(0.0, 12.0 + 1e-9, 0.005)
    el = read_csv(ROOT / "data/ground_motions/elcentro1940_array9_180.csv")
    recs = {
        "synthetic 30 s, dt 0.005, 0.4 g": synthetic(30.0, 0.005, 0.4 * G, seed=1),
        "El Centro 1940 180, dt 0.01": el,
        "El Centro x 2": el.scaled(2.0),
        "sine 0.2 g, T 1.5 s, dt 0.005": GroundMotion(0.005, 0.2 * G * np.sin(2 * np.pi * t / 1.5)),
    }
    bearings = {"FPS (1 ring)": "table2.3-fps", "VFS 2 rings (Table 2.5)": "table2.5-group1-proto1",
                "VFS 3 rings (Table 2.2)": "table2.2-vfs"}
    print(f"\n## 1. per analysis, rigid mass, W = {W:g} N ({load()}, {rep} interleaved repeats)")
    print("| record | steps | case | whole call med [ms] | best [ms] | C call [ms] | "
          "us/step | / OpenSees loop (med) |")
    print("|---|---|---|---|---|---|---|---|")
    out = {}
    for name, gm in recs.items():
        run_analysis(fps, gm, W)  # warm-up (first call: library, declarations)
        T: dict[str, list[float]] = {}
        for _ in range(rep):
            for bn, b in bearings.items():
                r, w, _c = timed(lambda b=b, gm=gm: run_analysis(b, gm, W))
                T.setdefault(bn, []).append(w)
                T.setdefault(bn + " C", []).append(r.stats["solve_time_s"])
            o, w, _c = timed(lambda gm=gm: opensees_rigid_mass(fr, fps.radius_of_curvature,
                                                         fps.k_initial(W), W, gm))
            T.setdefault("ops step whole", []).append(w)
            T.setdefault("ops step loop", []).append(float(o["wall_time_s"]))
            o1, w, _c = timed(lambda gm=gm: opensees_rigid_mass(fr, fps.radius_of_curvature,
                                                          fps.k_initial(W), W, gm,
                                                          one_call=True))
            T.setdefault("ops one whole", []).append(w)
            T.setdefault("ops one loop", []).append(float(o1["wall_time_s"]))
        ref, w, _c = timed(lambda gm=gm: run_analysis(fps, gm, W, compiled=False))
        T["python reference"] = [w]
        n = gm.n - 1
        ops_loop = min(MED(T["ops step loop"]), MED(T["ops one loop"]))
        for bn in bearings:
            print(f"| {name} | {n} | this project, {bn} | {ms(MED(T[bn]))} | {ms(min(T[bn]))} | "
                  f"{ms(MED(T[bn + ' C']))} | {MED(T[bn]) / n * 1e6:.2f} | "
                  f"**{MED(T[bn]) / ops_loop:.3f}** |")
        print(f"| {name} | {n} | this project, FPS, Python reference | {ms(w)} | | | "
              f"{w / n * 1e6:.1f} | {w / ops_loop:.2f} |")
        for k, lab in (("ops step", "analyze(1) loop"), ("ops one", "one analyze(n)")):
            print(f"| {name} | {n} | OpenSees singleFPBearing, {lab}: whole / loop | "
                  f"{ms(MED(T[k + ' whole']))} / {ms(MED(T[k + ' loop']))} | "
                  f"{ms(min(T[k + ' loop']))} (loop) | | "
                  f"{MED(T[k + ' loop']) / n * 1e6:.1f} | |")
        out[name] = {k: {"median_s": MED(v), "best_s": min(v)} for k, v in T.items()}
        out[name]["steps"] = n
        pk, pko = np.max(np.abs(r.history["ux"])), np.max(np.abs(o["ux"]))
        out[name]["peak_ours_opensees"] = [float(pk), float(pko)]
    res["per_analysis"] = out


def section2(res: dict) -> None:
    from bearing_model import load_bearing
    from bearing_model.analysis import opensees_rigid_mass, run_analysis
    from bearing_model.analysis.groundmotion import G, GroundMotion, read_csv, synthetic

    fps = load_bearing("table2.3-fps")
    fr = fps.rings[0].friction.to_dict()
    t = np.arange(0.0, 12.0 + 1e-9, 0.005)
    el = read_csv(ROOT / "data/ground_motions/elcentro1940_array9_180.csv")
    recs = {
        "sine 0.2 g, T 1.5 s, dt 0.005": GroundMotion(0.005, 0.2 * G * np.sin(2 * np.pi * t / 1.5)),
        "sine 0.1 g, T 2.5 s, dt 0.005": GroundMotion(0.005, 0.1 * G * np.sin(2 * np.pi * t / 2.5)),
        "El Centro 1940 180, dt 0.01": el,
        "El Centro x 2": el.scaled(2.0),
        "synthetic 30 s, dt 0.005, 0.4 g": synthetic(30.0, 0.005, 0.4 * G, seed=1),
    }
    print("\n## 2. accuracy against OpenSees (compiled driver; Python reference peak beside)")
    print("| record | peak ours [m] | peak reference [m] | peak OpenSees [m] | diff | RMS/peak | "
          "energy residual |")
    print("|---|---|---|---|---|---|---|")
    out = {}
    for name, g in recs.items():
        a = run_analysis(fps, g, W)
        p = run_analysis(fps, g, W, compiled=False)
        b = opensees_rigid_mass(fr, fps.radius_of_curvature, fps.k_initial(W), W, g)
        pk, pko = np.max(np.abs(a.history["ux"])), np.max(np.abs(b["ux"]))
        rms = np.sqrt(np.mean((a.history["ux"] - b["ux"]) ** 2)) / pko
        print(f"| {name} | {pk:.5f} | {np.max(np.abs(p.history['ux'])):.5f} | {pko:.5f} | "
              f"{(pk / pko - 1) * 100:+.2f} % | {rms * 100:.2f} % | "
              f"{a.energy['residual_over_input']:.1e} |")
        out[name] = {"peak": float(pk), "peak_opensees": float(pko), "rms_over_peak": float(rms)}
    res["accuracy"] = out


def section3(nb: int, res: dict) -> None:
    from bearing_model.analysis import compiled as cdrv
    from bearing_model.analysis import make_element, run_analysis
    from bearing_model.analysis.groundmotion import G, synthetic

    recs = [synthetic(20.0, 0.01, 0.35 * G, seed=s) for s in range(nb)]
    print(f"\n## 3. batch: {nb} synthetic records (20 s, dt 0.01, 0.35 g), Table 2.2 VFS, rigid "
          f"mass, one process ({load()})")
    _, wall, cpu = timed(lambda: [run_analysis("table2.2-vfs", g, W) for g in recs])
    print(f"run_analysis one by one: {wall:.3f} s wall, {nb / wall:.0f} records/s, "
          f"{nb * 2000 / wall / 1e6:.2f} M steps/s")
    _, wp, _ = timed(lambda: [run_analysis("table2.2-vfs", g, W, compiled=False)
                              for g in recs[: max(nb // 10, 2)]])
    print(f"Python reference one by one: {max(nb // 10, 2) / wp:.1f} records/s")
    jobs = [cdrv.RigidJob(make_element("table2.2-vfs", W), W, g.dt, g.ag_x) for g in recs]
    rb = {}
    for th in (1, 2):
        _, w, c = timed(lambda th=th: cdrv.run_batch(jobs, threads=th))
        rb[th] = (w, c)
        print(f"run_batch, {th} thread(s): {w:.3f} s wall ({c:.3f} s CPU), {nb / w:.0f} records/s")
    print(f"threads speed-up 2/1: {rb[1][0] / rb[2][0]:.2f}")
    recs2 = [synthetic(20.0, 0.01, 0.35 * G, seed=s, bidirectional=True) for s in range(nb)]
    _, w2, _ = timed(lambda: [run_analysis("table2.2-vfs", g, W) for g in recs2])
    print(f"bi-directional, run_analysis one by one: {nb / w2:.0f} records/s")
    res["batch"] = {"records": nb, "one_by_one_s": wall,
                    "reference_records_per_s": max(nb // 10, 2) / wp,
                    "run_batch_s": {str(k): v[0] for k, v in rb.items()}, "bidirectional_s": w2}


def section4(rep: int, quick: bool, res: dict) -> None:
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import G, synthetic
    from bearing_model.analysis.structure import uniform_structure

    print(f"\n## 4a. scaling with record length (rigid mass, Table 2.2 VFS, dt 0.005; {load()})")
    print("| duration [s] | steps | whole call [ms] | C call [ms] | us/step (whole) |")
    print("|---|---|---|---|---|")
    for dur in (10, 30) if quick else (10, 30, 60, 120):
        g = synthetic(float(dur), 0.005, 0.35 * G, seed=2)
        runs = [timed(lambda g=g: run_analysis("table2.2-vfs", g, W)) for _ in range(rep)]
        best = min(w for _, w, _ in runs)
        cbest = min(r.stats["solve_time_s"] for r, _, _ in runs)
        print(f"| {dur} | {g.n - 1} | {ms(best)} | {ms(cbest)} | {best / (g.n - 1) * 1e6:.2f} |")
    print("\n## 4b. stories (stick model on 4 bearings, 20 s, dt 0.01): compiled / reference")
    print("| stories | dofs (x) | x [ms] | x+y [ms] | x reference [ms] | us/step (x) |")
    print("|---|---|---|---|---|---|")
    g1 = synthetic(20.0, 0.01, 0.35 * G, seed=3)
    g2 = synthetic(20.0, 0.01, 0.35 * G, seed=3, bidirectional=True)
    for ns in (1, 3, 9) if quick else (1, 3, 9, 20, 50):
        st = uniform_structure(ns, 4 * W / G / (ns + 1), 2e8 / ns, n_bearings=4,
                               damping={"type": "stiffness", "ratio": 0.01, "period": 3.0})
        tx = min(timed(lambda st=st: run_analysis("table2.2-vfs", g1, None, st,
                                                   bidirectional=False))[1] for _ in range(rep))
        txy = min(timed(lambda st=st: run_analysis("table2.2-vfs", g2, None, st))[1]
                  for _ in range(rep))
        tp = timed(lambda st=st: run_analysis("table2.2-vfs", g1, None, st, bidirectional=False,
                                              compiled=False))[1]
        print(f"| {ns} | {ns + 1} | {ms(tx)} | {ms(txy)} | {ms(tp)} | "
              f"{tx / (g1.n - 1) * 1e6:.2f} |")


def section5(rep: int, res: dict) -> None:
    from bearing_model.analysis.groundmotion import G, synthetic, write_csv

    py = sys.executable
    vfs = str(Path(py).with_name("vfs"))
    print(f"\n## 5. `vfs analyze` as a whole process, 30 s record (6000 steps), FPS ({load()})")
    with tempfile.TemporaryDirectory(prefix="bench-analyze-") as tmp:
        rec = Path(tmp) / "rec.csv"
        write_csv(rec, synthetic(30.0, 0.005, 0.4 * G, seed=1, name="synthetic"))
        cmds = {
            "python -c pass (interpreter)": [py, "-c", "pass"],
            "vfs analyze": [vfs, "analyze", "--bearing", "table2.3-fps", "--ground-motion",
                            str(rec), "--weight", str(W), "--out", str(Path(tmp) / "a.csv"),
                            "--no-progress"],
            "openseespy script": [py, str(ROOT / "benchmarks/opensees_analyze.py"), str(rec),
                                  str(Path(tmp) / "o.csv"), str(W)],
        }
        walls: dict[str, list[float]] = {k: [] for k in cmds}
        for _ in range(rep):
            for k, c in cmds.items():
                t0 = time.perf_counter()
                subprocess.run(c, check=True, capture_output=True)
                walls[k].append(time.perf_counter() - t0)
        phases = {}
        for who in ("vfs", "opensees"):
            runs = []
            for _ in range(rep):
                if who == "vfs":
                    c = [py, str(ROOT / "benchmarks/analyze_phases.py"), str(rec),
                         str(Path(tmp) / "p.csv"), str(W)]
                else:
                    c = [*cmds["openseespy script"], "--phases"]
                p = subprocess.run(c, check=True, capture_output=True, text=True)
                runs.append(json.loads(p.stdout.strip().splitlines()[-1]))
            phases[who] = {k: MED([r[k] for r in runs]) for k in runs[0]}
    bare = MED(walls["python -c pass (interpreter)"])
    print("| process | wall median [ms] | best [ms] |")
    print("|---|---|---|")
    for k, v in walls.items():
        print(f"| {k} | {ms(MED(v))} | {ms(min(v))} |")
    r = MED(walls["vfs analyze"]) / MED(walls["openseespy script"])
    print(f"RATIO vfs analyze / openseespy script (median wall): **{r:.3f}**")
    print("\nwhere the time goes (median of in-process timers; start-up = interpreter + imports)")
    print("| phase [ms] | vfs analyze | openseespy script |")
    print("|---|---|---|")
    for k in ("imports", "read", "solve", "write"):
        print(f"| {k} | {ms(phases['vfs'][k])} | {ms(phases['opensees'][k])} |")
    print(f"| interpreter start (python -c pass) | {ms(bare)} | {ms(bare)} |")
    res["process"] = {"walls": {k: MED(v) for k, v in walls.items()}, "phases": phases,
                      "ratio": r}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and sizes")
    ap.add_argument("--json", help="also write the numbers as JSON")
    args = ap.parse_args()
    rep = 3 if args.quick else args.repeat
    from bearing_model.analysis.opensees import preload

    preload()
    print(f"# bench_analysis  python {platform.python_version()}  numpy {np.__version__}  "
          f"{platform.machine()}  {time.strftime('%Y-%m-%d %H:%M:%S')}  {load()}")
    res: dict = {"load_start": os.getloadavg()[0]}
    section1(rep, res)
    section2(res)
    section3(20 if args.quick else args.batch, res)
    section4(rep, args.quick, res)
    section5(rep, res)
    res["load_end"] = os.getloadavg()[0]
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
