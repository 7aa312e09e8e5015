"""Redraw docs/gallery/: every kind of figure the project makes, at the size a report uses, from
the shipped samples and small runs (about a minute), with docs/gallery/README.md as the index.

    .venv/bin/python examples/gallery.py [--out docs/gallery] [--only NAME.png ...]

The figures come from the code users run, not from copies of it: the EUCENTRE loop
(examples/eucentre_loop.py), the calibration report of examples/data/rig-log.mcap
(``vfs calibrate --report``), the study report of studies/small.json (``vfs study report``),
the Sec. 2.3 trends (examples/sec23_demo.py, two record pairs), and the ``--plot`` of each
command (``vfs cosim`` on the FMUs ``vfs fmu build`` builds: needs pythonfmu and a C compiler).
``--only`` redraws those figures alone (and the index).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "examples" / "data"

#: the study behind the study figures: two sets of seeded synthetic records (NOT a seed data
#: set; the Chapter 6 study is studies/chapter6.json, docs/study.md), six periods, EC8-1994
STUDY = {
    "name": "gallery",
    "description": "Gallery figures: 2 x 8 seeded synthetic records, 6 periods, alpha 3",
    "periods": [1.5, 2.0, 2.5, 3.0, 3.5, 4.0],
    "alphas": [3.0],
    "rules": ["ec8-1994"],
    "record_sets": [
        {"name": "Synthetic, 12 s", "source": "synthetic", "count": 8, "seed": 11,
         "duration": 12.0, "dt": 0.01, "pga": 3.0},
        {"name": "Synthetic, 30 s", "source": "synthetic", "count": 8, "seed": 5,
         "duration": 30.0, "dt": 0.01, "pga": 2.0},
    ],
    "structure": {"model": "rigid-mass", "weight": 1.0e6, "n_bearings": 1},
    "engine": "multilinear",
    "chunk_size": 6,
    "spectrum_periods": {"start": 0.05, "stop": 5.0, "step": 0.05},
    "primary": {"rule": "ec8-1994", "alpha": 3.0},
}

#: (file in the gallery, title, what it shows and what to look for, how it is made)
FIGURES: list[tuple[str, str, str, str]] = [
    ("eucentre_loop.png", "EUCENTRE harmonic test on the Table 2.5 group 2 prototype",
     "(a) the element's loop against the closed form of Eq. 2.4; (b) the friction mobilised "
     "against the sliding speed beside each ring's own Mokha law: the mobilised curve is the "
     "rings' laws mixed by the share of the pad on each ring, fast at the centre (ring 1) and "
     "slow at the ends (ring 2), so it is not monotonic; (c) along the stroke, the pad's share "
     "on each ring and the friction mobilised, fast and slow samples marked.",
     "`python examples/eucentre_loop.py` (step 1 of `make demo`)"),
    ("simulate_plot.png", "`vfs simulate --plot`: a heating bearing along a history",
     "The loop of the ptv bearing of Table 2.5 group 2 along the sample history (two cycles of "
     "0.2 m), the displacement, the mobilised friction and the normal force with the sliding "
     "surface's temperature: the friction falls as the surface heats.",
     "`vfs simulate --bearing table2.5-group2-ptv --history examples/data/history.csv "
     "--vertical-load 7.85e5 --out o.csv --plot simulate_plot.png`"),
    ("analyze_plot.png", "`vfs analyze --plot`: a 5-story building on VFS bearings",
     "The isolator loop and the ground motion, isolator displacement and base shear against "
     "time, the peak floor accelerations and inter-story drifts per level, and the energy "
     "balance (input = dissipated in the bearings + kinetic + strain + damping).",
     "`vfs analyze --bearing examples/data/bearing.json --structure "
     "examples/structure_5story.json --ground-motion examples/data/ground-motion.csv --out "
     "a.csv --plot analyze_plot.png`"),
    ("hybrid_plot.png", "`vfs hybrid --plot`: a 3-story building, one bearing on the rig",
     "The rehearsal of a hybrid test against the simulated rig (El Centro 1940, the first 10 s): "
     "the bearing's loop on the rig with the twin along the measured path, the isolator "
     "displacement the structure wanted, the command and the measurement over the monolithic "
     "analysis, the forces (measured, used by the integrator, the twin's) and the tracking error "
     "the model compensation leaves.",
     "`vfs hybrid --rehearse --structure examples/structure_3story_hybrid.json --ground-motion "
     "data/ground_motions/elcentro1940_array9_180.csv --bearing table2.5-group1-proto1 "
     "--duration 10 --plot hybrid_plot.png`"),
    ("cosim_plot.png", "`vfs cosim --plot`: the building FMU on the bearing FMU (SSP)",
     "VFSBuilding.ssp (what `vfs fmu build` writes): the 3-story ShearBuilding FMU on the native "
     "FMI 2 VFS bearing FMU, coupled by the iterated scheme, under the building's built-in "
     "pulse in both directions (0.15 g, 1.5 s, 3 cycles): the figure of `vfs analyze --plot` "
     "from the co-simulation's outputs, the isolator orbit and loops, displacement and base "
     "shear against time (the floors and the energy are inside the FMU). A system without a VFS "
     "bearing draws every output against time instead, a panel per component and unit.",
     "`vfs fmu build --dest fmus` then `vfs cosim fmus/VFSBuilding.ssp --scheme iterated "
     "--step 1e-3 --out c.csv --plot cosim_plot.png`"),
    ("calibration_loops.png", "Calibration report: loops",
     "Measured bearing force (rig effects removed), the raw measurement and the calibrated "
     "model's prediction along the measured motion.",
     "`vfs calibrate examples/data/rig-log.mcap --out cal.json --report DIR` (or `vfs report`)"),
    ("calibration_mu_v.png", "Calibration report: friction against speed",
     "Apparent friction of the samples where the pad sits (> 90 %) on one ring, and of those "
     "on several rings, with each ring's fitted law.", "as above"),
    ("calibration_residuals.png", "Calibration report: residuals",
     "Predicted minus measured force against time, the displacement in grey (right axis): "
     "spikes at the reversals, noise elsewhere.", "as above"),
    ("calibration_per_cycle.png", "Calibration report: friction per cycle",
     "mu_max of each ring fitted to each cycle, and the whole bearing's mu_eff = EDC / (4 N D): "
     "a transfer film shows as a drift from the first to the later cycles.", "as above"),
    ("study_fig6_3_boxplot.png", "Study: analysis-to-design ratio by period (Fig. 6.3)",
     "Box plots (quartiles, median, range) of peak NLTHA over design displacement per design "
     "period, labelled log axis; 1 = the design displacement was right. Drawn here from two "
     "sets of 8 seeded synthetic records (STUDY in examples/gallery.py), not a seed data set.",
     "`vfs study run STUDY.json --out T.parquet` then `vfs study report T.parquet "
     "--study STUDY.json`"),
    ("study_fig6_12_boxplot_scf.png", "Study: the ratio with and without the SCF (Fig. 6.12)",
     "The same boxes without and with the spectral-shape correction factor.", "as above"),
    ("study_fig6_5_cov.png", "Study: COV against period (Fig. 6.5)",
     "Coefficient of variation of the ratio per design period and record set.", "as above"),
    ("study_fig6_13_cov_scf.png", "Study: COV with and without the SCF (Fig. 6.13)",
     "As Fig. 6.5, with the SCF-corrected ratio dashed.", "as above"),
    ("study_fig6_8_ssd.png", "Study: log ratio against the spectral shape (Fig. 6.8)",
     "ln(ratio) against SS_d with the least-squares line and the seed's Eq. 6.3-6.5.",
     "as above"),
    ("study_fig6_11_scatter.png", "Study: analysis against design displacement (Fig. 6.11)",
     "Peak NLTHA against design displacement without and with the SCF, equal log axes, the "
     "line of equality; the titles give the correlation.", "as above"),
    ("study_fig6_6_eta.png", "Study: damping reduction factors of the records (Fig. 6.6)",
     "Mean Sd(zeta)/Sd(5 %) of the records per period against the EC8-1994 rule (dashed).",
     "as above, with `--study`"),
    ("sec23_fig2_12_trends.png", "Sec. 2.3: VFS sets against the FPS baseline (Fig. 2.12)",
     "Means over the records of the peak base shear, peak displacement and residual "
     "displacement against beta, for the rigid mass (one and two components) and the 5-story "
     "building. Drawn here from 2 record pairs; the demonstration uses 7.",
     "`python examples/sec23_demo.py --pairs 2 --ml-records 1`"),
]


def _quiet_vfs(*args: str) -> None:
    from bearing_model.cli import main

    with contextlib.redirect_stdout(io.StringIO()):
        rc = main([*args, "--quiet"])
    if rc:
        raise SystemExit(f"vfs {' '.join(args)} failed with status {rc}")


def make(out: Path, only: set[str] | None = None) -> list[Path]:
    """Draw the figures (``only``: those of these names) into ``out``, and the index."""
    sys.path.insert(0, str(ROOT / "examples"))
    out.mkdir(parents=True, exist_ok=True)

    def want(*names: str) -> bool:
        return only is None or bool(only & set(names))

    with tempfile.TemporaryDirectory(prefix="vfs-gallery-") as tmp_name:
        tmp = Path(tmp_name)
        copies: dict[str, Path] = {}

        if want("eucentre_loop.png"):
            import eucentre_loop

            copies["eucentre_loop.png"] = eucentre_loop.run(tmp / "loop")["png"]
        _commands(tmp, copies, want)
        _reports(tmp, copies, want)

        written = []
        for name, _title, _what, _how in FIGURES:
            if want(name):
                shutil.copyfile(copies[name], out / name)
                written.append(out / name)
    index = out / "README.md"
    index.write_text(_index())
    return [*written, index]


def _commands(tmp: Path, copies: dict[str, Path], want: Any) -> None:
    """The --plot figures of vfs simulate, analyze, hybrid and cosim."""
    if want("simulate_plot.png"):
        _quiet_vfs("simulate", "--bearing", "table2.5-group2-ptv", "--history",
                   str(DATA / "history.csv"), "--vertical-load", "7.85e5", "--out",
                   str(tmp / "sim.csv"), "--plot", str(tmp / "simulate_plot.png"))
        copies["simulate_plot.png"] = tmp / "simulate_plot.png"
    if want("analyze_plot.png"):
        _quiet_vfs("analyze", "--bearing", str(DATA / "bearing.json"), "--structure",
                   str(ROOT / "examples" / "structure_5story.json"), "--ground-motion",
                   str(DATA / "ground-motion.csv"), "--out", str(tmp / "an.csv"), "--plot",
                   str(tmp / "analyze_plot.png"), "--no-progress")
        copies["analyze_plot.png"] = tmp / "analyze_plot.png"
    if want("hybrid_plot.png"):
        _quiet_vfs("hybrid", "--rehearse", "--structure",
                   str(ROOT / "examples" / "structure_3story_hybrid.json"), "--ground-motion",
                   str(ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"),
                   "--bearing", "table2.5-group1-proto1", "--duration", "10", "--plot",
                   str(tmp / "hybrid_plot.png"))
        copies["hybrid_plot.png"] = tmp / "hybrid_plot.png"
    if want("cosim_plot.png"):
        _quiet_vfs("fmu", "build", "--dest", str(tmp / "fmus"), "--platforms", "linux64")
        _quiet_vfs("cosim", str(tmp / "fmus" / "VFSBuilding.ssp"), "--scheme", "iterated",
                   "--step", "1e-3", "--out", str(tmp / "cosim.csv"), "--plot",
                   str(tmp / "cosim_plot.png"), "--no-progress")
        copies["cosim_plot.png"] = tmp / "cosim_plot.png"


def _reports(tmp: Path, copies: dict[str, Path], want: Any) -> None:
    """The calibration and study reports and the Sec. 2.3 trends."""
    cal = [f"calibration_{n}.png" for n in ("loops", "mu_v", "residuals", "per_cycle")]
    if want(*cal):
        _quiet_vfs("calibrate", str(DATA / "rig-log.mcap"), "--bearing",
                   str(DATA / "bearing.json"), "--out", str(tmp / "cal.json"), "--report",
                   str(tmp / "cal"))
        for name in ("loops", "mu_v", "residuals", "per_cycle"):
            copies[f"calibration_{name}.png"] = tmp / "cal" / f"{name}.png"

    figs = ("fig6_3_boxplot", "fig6_12_boxplot_scf", "fig6_5_cov", "fig6_13_cov_scf",
            "fig6_8_ssd", "fig6_11_scatter")
    if want(*(f"study_{n}.png" for n in figs), "study_fig6_6_eta.png"):
        study = tmp / "gallery-study.json"
        study.write_text(json.dumps(STUDY, indent=1))
        _quiet_vfs("study", "run", str(study), "--out", str(tmp / "study.parquet"),
                   "--no-progress")
        _quiet_vfs("study", "report", str(tmp / "study.parquet"), "--out", str(tmp / "study"),
                   "--study", str(study))
        for name in figs:
            copies[f"study_{name}.png"] = tmp / "study" / f"{name}_ec8-1994_alpha3.png"
        copies["study_fig6_6_eta.png"] = tmp / "study" / "fig6_6_eta.png"

    if want("sec23_fig2_12_trends.png"):
        import sec23_demo

        with contextlib.redirect_stdout(io.StringIO()):
            sec23_demo.main(["--pairs", "2", "--ml-records", "1", "--out", str(tmp / "sec23")])
        copies["sec23_fig2_12_trends.png"] = tmp / "sec23" / "fig2_12_trends.png"


def _index() -> str:
    lines = [
        "# Figure gallery",
        "",
        "Every kind of figure the project draws, at report size (7.5 in wide, 110 dpi), from the",
        "shipped samples and small runs. Redrawn by `examples/gallery.py` (about a minute; the",
        "conventions are in `bearing_model/io/figures.py`: titles with what and units, legends",
        "outside the data, labelled log ticks):",
        "",
        "```sh",
        ".venv/bin/python examples/gallery.py --out out/gallery  # slow",
        "```",
        "",
        "`--only NAME.png ...` redraws those figures alone (and this index).",
        "",
    ]
    for name, title, what, how in FIGURES:
        lines += [f"## {title}", "", f"![{title}]({name})", "", what, "", f"Made by: {how}.", ""]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "gallery")
    ap.add_argument("--only", nargs="+", metavar="NAME", choices=[f[0] for f in FIGURES],
                    help="redraw only these figures (and the index)")
    args = ap.parse_args()
    os.environ.setdefault("MPLBACKEND", "Agg")
    t0 = time.perf_counter()
    written = make(args.out, set(args.only) if args.only else None)
    for f in written:
        print(f"wrote {f}", file=sys.stderr)
    print(f"gallery: {len(written) - 1} figures in {args.out} "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
