"""The whole loop on a fresh machine (``make demo``):

1. the element: the seed's EUCENTRE harmonic test on the Table 2.5 group 2 prototype (CSV + PNG);
2. build the FMUs (``build.py --platforms linux64``: dist/VFSBearing.fmu, dist/ShearBuilding.fmu
   and the native FMUs for Linux; ``make fmu`` cross-compiles the Windows and macOS binaries);
3. start the simulated bearing tester and replay ``eucentre-harmonic`` against it over CAN
   (python-can's virtual bus in this process by default; ``--interface/--channel`` run
   ``vfs rig-sim`` as a separate process on that bus instead), logging MCAP;
4. calibrate the Mokha law from the log (``vfs calibrate``, with bootstrap intervals) and write
   the report (``vfs report``);
5. co-simulate an isolated 3-story building under El Centro 1940 with the calibrated bearing FMU
   (fmpy master, iterated coupling) and compare with the monolithic time-history analysis.

Prints where each artefact is. SI units.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "examples"))

#: the simulated specimen differs from the nominal prototype (what the lab would discover)
SPECIMEN = {
    "name": "demo-specimen",
    "description": "Table 2.5 group 2 geometry with the friction a lab might measure",
    "radius_of_curvature": 4.5,
    "pad_radius": 0.10,
    "rings": [
        {
            "outer_radius": 0.15,
            "friction": {"law": "mokha", "mu_max": 0.064, "mu_ratio": 0.45, "alpha": 30.0},
        },
        {
            "outer_radius": 0.45,
            "friction": {"law": "mokha", "mu_max": 0.088, "mu_ratio": 0.45, "alpha": 30.0},
        },
    ],
    "activation_displacement": 1e-5,
}


def step(title: str) -> float:
    print(f"\n== {title}", flush=True)
    return time.perf_counter()


def done(t0: float, *lines: str) -> None:
    for ln in lines:
        print(f"   {ln}")
    print(f"   ({time.perf_counter() - t0:.1f} s)", flush=True)


def vfs(*args: str) -> None:
    from bearing_model.cli import main

    rc = main(list(args))
    if rc:
        raise SystemExit(f"vfs {' '.join(args)} failed with status {rc}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "out" / "demo"))
    ap.add_argument("--interface", help="python-can interface for a separate rig-sim process")
    ap.add_argument("--channel", help="python-can channel for a separate rig-sim process")
    ap.add_argument(
        "--weight",
        type=float,
        default=7.854e5,
        help="vertical load on the specimen [N] (25 MPa on the pad)",
    )
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    artefacts: dict[str, Path] = {}

    # 1 -------------------------------------------------------------------------------------
    t0 = step("1. element: EUCENTRE harmonic test (3 cycles, +-0.3 m, 0.5 m/s) on table2.5-group2")
    import eucentre_loop

    r = eucentre_loop.run(out, args.weight)
    artefacts["loop CSV"] = r["csv"]
    artefacts["loop PNG"] = r["png"]
    done(
        t0,
        f"peak force {r['peak_force_N'] / 1e3:.1f} kN, dissipated {r['dissipated_J'] / 1e3:.1f} kJ",
    )

    # 2 -------------------------------------------------------------------------------------
    t0 = step("2. build the FMUs (build.py --platforms linux64)")
    dist = ROOT / "dist"
    # build.py lists what it built on stdout (the demo says it below) and its progress on stderr;
    # the demo runs on this machine only: no cross-compiling (make fmu does that)
    subprocess.run(
        [sys.executable, str(ROOT / "build.py"), "--dest", str(dist), "--platforms", "linux64"],
        check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
    )
    built = {"bearing FMU": dist / "VFSBearing.fmu", "structure FMU": dist / "ShearBuilding.fmu",
             "native FMU, FMI 2": dist / "native" / "fmi2" / "VFSBearing.fmu",
             "native FMU, FMI 3": dist / "native" / "fmi3" / "VFSBearing.fmu",
             "OSP system": dist / "OspSystemStructure.xml", "SSP system": dist / "VFSBuilding.ssp"}
    built = {k: v for k, v in built.items() if v.exists()}
    artefacts.update(built)
    done(t0, *(str(v) for v in built.values()))

    # 3 -------------------------------------------------------------------------------------
    t0 = step("3. simulated rig + bridge: replay eucentre-harmonic over CAN at 1 kHz, log MCAP")
    specimen_file = out / "specimen.json"
    specimen_file.write_text(json.dumps(SPECIMEN, indent=2))
    log = out / "eucentre-harmonic.mcap"
    if log.exists():
        log.unlink()
    if args.interface:
        sim = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "bearing_model.cli",
                "rig-sim",
                "--specimen",
                str(specimen_file),
                "--interface",
                args.interface,
                "--channel",
                args.channel or "0",
            ],
            cwd=ROOT,
        )
        try:
            time.sleep(1.0)
            vfs(
                "replay",
                "--protocol",
                "eucentre-harmonic",
                "--bearing",
                "table2.5-group2",
                "--interface",
                args.interface,
                "--channel",
                args.channel or "0",
                "--log",
                str(log),
                "--summary-json",
                str(out / "replay-summary.json"),
                "--quiet",
            )
        finally:
            sim.terminate()
            sim.wait(10)
        summary = json.loads((out / "replay-summary.json").read_text())
    else:
        from rig_bridge import run_simulated

        summary = run_simulated(
            "eucentre-harmonic", bearing="table2.5-group2", specimen=specimen_file, log=log
        )
    artefacts["rig log (MCAP)"] = log
    lines = [str(log)]
    if summary:
        lines.append(
            f"setpoints {summary.get('n_setpoints')}, sequence gaps {summary.get('seq_gaps')}, "
            f"underruns {summary.get('underruns')}, "
            f"nominal model vs measurement RMS/peak {100 * summary.get('rms_over_peak', 0.0):.1f} %"
        )
        lines.append(str(summary.get("deadline_note", "")))
    done(t0, *lines)

    # 4 -------------------------------------------------------------------------------------
    t0 = step("4. calibrate the Mokha law from the log, and the report")
    calibrated = out / "calibrated.json"
    report = out / "report"
    vfs(
        "calibrate",
        str(log),
        "--bearing",
        "table2.5-group2",
        "--out",
        str(calibrated),
        "--report",
        str(report),
        "--bootstrap",
        "40",
        "--quiet",  # the demo lists its artefacts itself
    )
    cal = json.loads(calibrated.read_text())
    artefacts["calibrated bearing"] = calibrated
    artefacts["report"] = report / "index.html"
    got = [ring["friction"] for ring in cal["rings"]]
    true = [ring["friction"] for ring in SPECIMEN["rings"]]
    lines = []
    for i, (g, tr) in enumerate(zip(got, true, strict=True), start=1):
        lines.append(
            f"ring {i}: mu_max {g['mu_max']:.4f} (true {tr['mu_max']}), mu_ratio "
            f"{g.get('mu_ratio', 1.0):.3f} (true {tr['mu_ratio']}), "
            f"alpha {g.get('alpha', 0.0):.1f} s/m (true {tr['alpha']})"
        )
    boot = cal["calibration"]["bootstrap"]["ci95"]
    lines.append("bootstrap 95 % intervals: " + ", ".join(
        f"{k} {lo:.4g}..{hi:.4g}" for k, (lo, hi) in boot.items()))
    done(t0, *lines, f"{calibrated}", f"{report}")

    # 5 -------------------------------------------------------------------------------------
    t0 = step(
        "5. co-simulate an isolated 3-story building under El Centro 1940 with the calibrated FMU"
    )
    from bearing_model import load_bearing
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import load_ground_motion, write_csv
    from bearing_model.analysis.structure import uniform_structure
    from fmu_src.master import cosimulate

    gm = load_ground_motion(ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv")
    gm_csv = out / "elcentro1940.csv"
    write_csv(gm_csv, gm)
    t_end = min(float(gm.t[-1]), 20.0)
    sp = {
        "m_base": 1.0e5,
        "n_stories": 3,
        "story_mass": 1.0e5,
        "story_stiffness": 1.25e8,
        "damping_ratio": 0.02,
        "damping_period": 4.0,
        "ground_motion_file": str(gm_csv),
    }
    res = cosimulate(
        str(dist / "VFSBearing.fmu"),
        str(dist / "ShearBuilding.fmu"),
        t_end,
        1e-3,
        scheme="iterated",
        bearing_params={"bearing_file": str(calibrated)},
        structure_params=sp,
    )
    cosim_csv = out / "cosim_elcentro.csv"
    from bearing_model.io import write_csv as write_table

    write_table(cosim_csv, {k: res[k] for k in ("t", "ux", "uy", "Fx", "Fy", "N", "mu")})
    artefacts["co-simulation CSV"] = cosim_csv
    structure = uniform_structure(
        3,
        sp["story_mass"],
        sp["story_stiffness"],
        base_mass=sp["m_base"],
        damping={"type": "stiffness", "ratio": sp["damping_ratio"], "period": sp["damping_period"]},
    )
    # the structure FMU interpolates the record linearly on the 1 ms communication grid: run the
    # monolithic analysis on the same grid
    t_fine = np.arange(0.0, t_end + 0.5e-3, 1e-3)
    gm_run = type(gm)(1e-3, np.interp(t_fine, gm.t, gm.ag_x))
    mono = run_analysis(load_bearing(calibrated), gm_run, structure=structure)
    peak_c = float(np.max(np.hypot(res["ux"], res["uy"])))
    peak_m = float(mono.edp["peak_displacement"])
    done(
        t0,
        f"peak isolator displacement: co-simulation {peak_c * 1e3:.1f} mm, monolithic "
        f"{peak_m * 1e3:.1f} mm ({100 * abs(peak_c - peak_m) / peak_m:.2f} % apart)",
        f"{cosim_csv}",
    )

    print("\nArtefacts:")
    for k, v in artefacts.items():
        print(f"  {k:20s} {v}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.exit(main())
