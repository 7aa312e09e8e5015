"""Benchmark of ``vfs cosim --opensees`` (issue 28, OpenSees structures); not a test.

The 3-story shear frame of ``examples/opensees/frame_3story.py`` on 4 isolators under the whole
El Centro 1940 record (40 s), in one process, repetitions interleaved (best of ``--repeat``):

1. VFS bearings (``examples/data/bearing.json``, Mokha, two rings) at the record's 0.01 s: the
   iterated coupling and the lagged (explicit) one against ``vfs analyze`` of the equivalent
   stick model (``examples/structure_3story_hybrid.json``): peaks, largest history difference,
   coupling iterations per step, wall time per step.
2. Single-ring Coulomb bearings (``table2.3-fps``) against OpenSees' own ``singleFPBearing`` as
   the isolators of the same model, monolithic (one ``analyze(1, dt)`` per step from Python,
   reading the same histories): peaks, wall time per step and the ratio, at 0.005 s and at the
   record's 0.01 s (where OpenSees' Newton fails at some stick-slip reversals of this frame and
   falls back to other algorithms; the count is printed).

Usage: ``.venv/bin/python benchmarks/bench_opensees_cosim.py [--repeat 3] [--seconds 40]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bearing_model import load_bearing  # noqa: E402
from bearing_model.analysis import run_analysis  # noqa: E402
from bearing_model.analysis.groundmotion import read_csv  # noqa: E402
from bearing_model.analysis.opensees_cosim import (  # noqa: E402
    cosim_opensees,
    resampled,
    single_fp_reference,
)
from bearing_model.analysis.structure import load_structure  # noqa: E402

FRAME = ROOT / "examples" / "opensees" / "frame_3story.py"
STICK = ROOT / "examples" / "structure_3story_hybrid.json"
BEARING = ROOT / "examples" / "data" / "bearing.json"
ELC = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"


def peaks(res) -> tuple[float, float]:
    return res.peak_displacement(), res.peak_base_shear()


def timed(fn, repeat: int):
    """(best wall time [s], last result) of ``repeat`` calls."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=40.0)
    a = ap.parse_args()
    gm = read_csv(ELC).truncated(a.seconds)
    print(f"El Centro 1940, {gm.duration:.2f} s; load average {os.getloadavg()[0]:.2f}")

    # 1. VFS bearings against the stick model
    spec = load_bearing(str(BEARING))
    n = gm.n - 1
    t_it, it = timed(lambda: cosim_opensees(FRAME, spec, gm), a.repeat)
    t_lag, lag = timed(lambda: cosim_opensees(FRAME, spec, gm, scheme="lagged"), a.repeat)
    t_st, st = timed(lambda: run_analysis(spec, gm, None, load_structure(STICK)), a.repeat)
    d0, v0 = st.edp["peak_displacement"], st.edp["peak_base_shear"]
    print("\n1. VFS bearings (Table 2.5, Mokha), dt 0.01 s, against vfs analyze of the stick model")
    print("| run | peak displacement [m] | vs stick | peak base shear [N] | vs stick | "
          "max |ux - ux_stick| [m] | iterations/step (max) | wall/step [ms] |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r, t in (("cosim iterated (tol 1e-8 W)", it, t_it), ("cosim lagged", lag, t_lag)):
        d, v = peaks(r)
        err = float(np.max(np.abs(r.history["ux_1"] - st.history["ux"])))
        print(f"| {name} | {d:.6f} | {d / d0 - 1:+.2e} | {v:.1f} | {v / v0 - 1:+.2e} | "
              f"{err:.2e} | {r.stats['iterations_mean']:.2f} ({r.stats['iterations_max']}) | "
              f"{1e3 * t / n:.3f} |")
    print(f"| vfs analyze (stick, compiled) | {d0:.6f} | | {v0:.1f} | | | | {1e3 * t_st / n:.3f} |")

    # 2. Coulomb bearings against singleFPBearing
    fps = load_bearing("table2.3-fps")
    fr = fps.rings[0].friction.to_dict()
    print("\n2. Coulomb single ring (Table 2.3 FPS) against singleFPBearing in the same model")
    print("| dt [s] | run | peak displacement [m] | peak base shear [N] | wall/step [ms] | "
          "cosim / monolithic | note |")
    print("|---|---|---|---|---|---|---|")
    for sub in (2, 1):
        g = resampled(gm, sub)
        m = g.n - 1
        t_c, c = timed(lambda g=g: cosim_opensees(FRAME, fps, g), a.repeat)
        t_o, o = timed(lambda g=g: single_fp_reference(FRAME, fr, fps.radius_of_curvature, g),
                       a.repeat)
        dc, vc = peaks(c)
        do, vo = peaks(o)
        print(f"| {g.dt:g} | cosim iterated | {dc:.6f} ({dc / do - 1:+.2e}) | {vc:.1f} "
              f"({vc / vo - 1:+.2e}) | {1e3 * t_c / m:.3f} | {t_c / t_o:.2f} | "
              f"{c.stats['iterations_mean']:.2f} iterations/step (max "
              f"{c.stats['iterations_max']}) |")
        print(f"| {g.dt:g} | OpenSees singleFPBearing | {do:.6f} | {vo:.1f} | "
              f"{1e3 * t_o / m:.3f} | 1 | Newton failed at {o.stats['fallback_steps']} steps "
              f"(fallback algorithms) |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
