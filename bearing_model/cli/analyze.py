"""``vfs analyze``: time-history analysis of a rigid mass or a stick model on VFS bearings."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..errors import GeometryError, InputError
from ..io import atomic_write, command_outputs, wrote
from ..io.plots import PLOT_SUFFIXES, plot_analysis, plot_format
from ..io.tables import write_table
from ..validate import (
    LOAD,
    MAX_LOAD,
    MAX_SAMPLES,
    HistoryPeaks,
    ground_motion,
    options,
    plausible,
    samples,
)
from ..validate import bearing as plausible_bearing
from ..validate import structure as plausible_structure
from .main import add_accept_unusual

#: position in ``vfs --help``; the optional packages it needs and the extra providing them
ORDER = 20
REQUIRES = ("scipy", "tqdm")
EXTRA = "analysis"

#: largest ground-motion scale factor [-] and number of bearings under the rigid mass [-]
MAX_SCALE = 1000.0
MAX_BEARINGS = 10_000

#: columns always written (isolator relative to the ground, force of one bearing)
BASE_COLUMNS = ("t", "ux", "uy", "vx", "vy", "Fx", "Fy", "Vx", "Vy", "N", "mu", "ag_x", "ag_y")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze",
        help="nonlinear time-history analysis on VFS bearings",
        description="Nonlinear time-history analysis (Newmark average acceleration, Newton) of a "
        "rigid mass W/g on the isolation layer, or of a shear-type stick model (--structure), "
        "under a ground motion CSV (or Parquet: a .parquet suffix) with columns "
        "t,ag_x[,ag_y][,ag_z] in s and m/s^2 (or a PEER .AT2 file, in g). Output CSV (or "
        ".parquet): t,ux,uy,vx,vy,Fx,Fy,Vx,Vy,N,mu,ag_x,ag_y (isolator displacement relative "
        "to the ground [m], force of one bearing [N], base shear of all bearings [N]) and, for "
        "stick models, floor displacements and absolute accelerations. On the compiled driver "
        "the record is read, analysed and written in chunks (bounded memory). EDPs are printed "
        "on stdout; --summary writes them with the energy balance as JSON; stderr says what "
        "was written where.",
    )
    p.add_argument("--bearing", required=True, help="bearing file (.json/.toml) or preset name")
    p.add_argument(
        "--weight",
        type=float,
        metavar="N",
        help="total weight [N] carried by the isolation layer (required without --structure; "
        "with it, must match g x the structure's mass)",
    )
    p.add_argument("--ground-motion", required=True, metavar="FILE",
                   help="CSV, .parquet or .AT2 record")
    p.add_argument("--structure", metavar="FILE", help="stick-model JSON (see structure.py)")
    p.add_argument("--out", required=True, metavar="FILE.csv",
                   help="output histories (CSV, or Parquet for a .parquet suffix)")
    p.add_argument("--summary", metavar="FILE.json", help="write EDPs, energy and stats as JSON")
    p.add_argument(
        "--n-bearings", type=int, default=1, help="identical bearings under the rigid mass"
    )
    p.add_argument("--scale", type=float, default=1.0, help="ground-motion scale factor")
    p.add_argument(
        "--tail", type=float, default=0.0, metavar="S", help="seconds of free vibration appended"
    )
    p.add_argument(
        "--unidirectional", action="store_true", help="ignore ag_y even if the record has it"
    )
    p.add_argument("--no-vertical", action="store_true", help="ignore ag_z (constant W)")
    p.add_argument(
        "--vertical-dynamic",
        action="store_true",
        help="rigid mass only: vertical dof on the bearing's vertical spring "
        "(needs vertical.k_compression in the bearing file); default: W(t) = W (1 + ag_z/g)",
    )
    p.add_argument("--tol", type=float, default=1e-8, help="Newton tolerance (force / weight)")
    p.add_argument(
        "--accept-unconverged",
        action="store_true",
        help="go on (and count them) when Newton fails at the finest sub-step",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="also draw the isolator loop/orbit, displacement and base shear against "
                   "time, floor accelerations and drifts, and the energy balance into FILE "
                   f"({PLOT_SUFFIXES})")
    add_accept_unusual(p)
    p.set_defaults(func=run)


#: the energy histories of ``--plot`` (the input and where it went)
ENERGY_PLOTTED = ("E_input", "E_bearing_dissipated", "E_bearing_recoverable", "E_kinetic",
                  "E_strain", "E_damping")


def format_edps(edp: dict[str, Any], energy: dict[str, Any]) -> str:
    lines = [
        f"peak isolator displacement  {edp['peak_displacement']:.5g} m "
        f"(t = {edp['peak_displacement_time']:.3f} s)",
        f"residual displacement       {edp['residual_displacement']:.5g} m "
        f"(residual/peak {edp['residual_over_peak']:.4f})",
        f"peak base shear             {edp['peak_base_shear']:.6g} N "
        f"(V/W {edp['peak_base_shear_over_weight']:.4f})",
    ]
    pfa = edp.get("peak_floor_acceleration", [])
    if len(pfa) == 1:  # the rigid mass
        lines.append(f"peak acceleration           {pfa[0]:.4g} m/s^2 (absolute, isolated mass)")
    elif pfa:  # levels 0 (the isolation slab) .. n, absolute
        lines.append("peak floor acceleration     " + ", ".join(
            f"{'base' if i == 0 else f'floor {i}'} {a:.4g}" for i, a in enumerate(pfa))
            + " m/s^2 (absolute)")
    pisd = edp.get("peak_interstory_drift", [])
    if pisd:
        lines.append("peak inter-story drift      " + ", ".join(
            f"story {i} {d:.4g}" for i, d in enumerate(pisd, start=1)) + " m")
    ratios = edp.get("peak_interstory_drift_ratio", [])
    if ratios:
        lines.append("peak inter-story drift ratio " + ", ".join(
            f"story {i} {100 * r:.3g} %" for i, r in enumerate(ratios, start=1))
            + " (drift / story height)")
    if "peak_temperature" in edp:  # a friction law that heats (ptv)
        lines.append(f"peak surface temperature    {edp['peak_temperature']:.4g} C")
    lines.append(
        f"energy: input {energy['E_input']:.6g} J, residual/input "
        f"{energy['residual_over_input']:.2e} ({'ok' if energy['balance_ok'] else 'NOT OK'})"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..analysis import run_analysis
    from ..analysis.groundmotion import load_ground_motion
    from ..analysis.structure import load_structure
    from ..spec import load_bearing

    options(args, {"weight": {"gt": 0, "le": MAX_LOAD}, "scale": {"gt": 0, "le": MAX_SCALE},
                   "tail": {"ge": 0}, "tol": {"gt": 0, "lt": 1},
                   "n_bearings": {"integer": True, "ge": 1, "le": MAX_BEARINGS}})
    if args.vertical_dynamic and args.no_vertical:
        raise InputError("use either --vertical-dynamic or --no-vertical", field="--no-vertical")
    if args.plot:
        plot_format(args.plot)
    with command_outputs({"--bearing": args.bearing, "--ground-motion": args.ground_motion,
                          "--structure": args.structure},
                         {"--out": args.out, "--summary": args.summary, "--plot": args.plot}):
        return _run(args, load_structure, load_bearing, load_ground_motion, run_analysis)


def _run(args: argparse.Namespace, load_structure: Any, load_bearing: Any,
         load_ground_motion: Any, run_analysis: Any) -> int:
    structure = load_structure(args.structure) if args.structure else None
    if structure is None and args.weight is None:
        raise InputError("required without --structure", field="--weight")
    if structure is not None and args.n_bearings != 1:
        raise InputError("the structure file sets n_bearings", field="--n-bearings")
    accept = args.accept_unusual
    if args.weight is not None:
        nb = args.n_bearings if structure is None else structure.n_bearings
        plausible(args.weight / nb, "--weight", LOAD, accept=accept, where=(
            f" per bearing ({args.weight:.6g} N / {nb} bearings)" if nb != 1 else ""))
    if structure is not None:
        plausible_structure(structure, f"--structure {args.structure}", accept=accept)
    spec = load_bearing(args.bearing)
    plausible_bearing(spec, f"--bearing {args.bearing}", accept=accept)
    if _streams(args, spec, structure):
        return _run_streamed(args, spec, structure)
    gm = load_ground_motion(args.ground_motion)
    if args.scale != 1.0:
        gm = gm.scaled(args.scale)
    used = ("ag_x",) + (() if args.unidirectional else ("ag_y",)) + (
        () if args.no_vertical else ("ag_z",))
    ground_motion(gm, f"--ground-motion {args.ground_motion}", accept=accept, scale=args.scale,
                  components=used)
    if args.tail > 0:
        samples(gm.n + args.tail / gm.dt, "--tail", limit=MAX_SAMPLES)
        gm = gm.padded(args.tail)
    show = not args.no_progress and gm.n > 10000
    try:
        res = run_analysis(
            spec,
            gm,
            args.weight,
            structure,
            n_bearings=args.n_bearings,
            bidirectional=False if args.unidirectional else None,
            vertical="dynamic" if args.vertical_dynamic else not args.no_vertical,
            tol=args.tol,
            on_failure="accept" if args.accept_unconverged else "raise",
            progress=show,
        )
    except GeometryError as exc:
        raise InputError(f"{exc} during the analysis: is --ground-motion in cm/s^2 (divide by "
                         "100), or --scale too large?", field="--ground-motion") from exc
    cols = list(BASE_COLUMNS)
    cols += [k for k in res.history if k.startswith(("u_floor", "a_floor"))]
    write_table(args.out, res.columns(cols))
    wrote(args.out, f"histories, {len(res.history['t'])} steps: {','.join(cols[:7])},...",
          args.quiet)
    _summary(args, res.summary(), res.meta["weight_total"])
    if args.plot:
        _plot(args, res.history, res.edp)
    print(format_edps(res.edp, res.energy))
    import numpy as np

    h = res.history
    peaks = HistoryPeaks(spec.rings[-1].outer_radius, spec.pad_radius)
    peaks.update_r(h["t"], np.hypot(h["ux"], h["uy"]))
    _warn(peaks, res.stats)
    return 0


def _summary(args: argparse.Namespace, summary: dict[str, Any], weight: float) -> None:
    """--summary: the EDPs, energy balance, solver statistics and the inputs as JSON."""
    summary["inputs"] = {
        "bearing": args.bearing,
        "ground_motion": args.ground_motion,
        "structure": args.structure,
        "weight": weight,
        "scale": args.scale,
        "tail": args.tail,
    }
    if args.summary:
        with atomic_write(args.summary) as fh:
            json.dump(summary, fh, indent=2)
            fh.write("\n")
        wrote(args.summary, "EDPs, energy balance, solver statistics and inputs", args.quiet)


def _plot(args: argparse.Namespace, history: Any, edp: Any, title: str = "") -> None:
    energy = tuple(n for n in ENERGY_PLOTTED if n in history)
    plot_analysis(history, edp, energy, args.plot,
                  f"{Path(args.bearing).name} under {Path(args.ground_motion).name}{title}")
    wrote(args.plot, "figure: isolator loop, histories, floors, energy balance", args.quiet)


def _warn(peaks: HistoryPeaks, st: dict[str, Any]) -> None:
    """The pad partly off the rings, and the sub-divided or unconverged steps, on stderr."""
    warning = peaks.uncovered("computed as the element models it (no friction on the "
                              "uncovered part)", row=False)
    if warning:
        print(f"vfs analyze: {warning}", file=sys.stderr)
    if st["subdivided_steps"] or st["unconverged_steps"]:
        print(
            f"steps subdivided: {st['subdivided_steps']} (max level {st['max_subdivision_level']})"
            f", unconverged: {st['unconverged_steps']}",
            file=sys.stderr,
        )


#: samples of a record read, analysed and written at a time (bounded memory)
CHUNK_ROWS = 65536
#: most samples drawn by --plot: a longer record is drawn every k-th sample (decimated)
PLOT_ROWS = 200_000


def _streams(args: argparse.Namespace, spec: Any, structure: Any) -> bool:
    """Whether the record is read, analysed and written in chunks (issue 31): a rigid mass or a
    stick model (not --vertical-dynamic) under a CSV, Parquet or AT2 record, on the compiled
    driver."""
    from ..analysis.run import AnalysisStream

    if structure is not None:
        weight = structure.total_weight / structure.n_bearings
    else:
        weight = args.weight / args.n_bearings
    return not args.vertical_dynamic and AnalysisStream.applies(
        spec, weight, structure, max_iter=25, max_subdivisions=6)


def _is_at2(args: argparse.Namespace) -> bool:
    return Path(args.ground_motion).suffix.lower() == ".at2"


def _record_chunks(args: argparse.Namespace, used: tuple[str, ...]) -> Any:
    """The record's chunks: ``(t, {component: values x --scale})`` of the components used
    (``t`` None for an AT2 record: its time is its header's DT from 0)."""
    from ..analysis.groundmotion import at2_chunks, csv_header
    from ..io.tables import iter_columns

    def scaled(a: Any) -> Any:
        return a * args.scale if args.scale != 1.0 else a

    if _is_at2(args):
        for a in at2_chunks(args.ground_motion, CHUNK_ROWS)[1]:
            yield None, {"ag_x": scaled(a)}
        return
    for cols in iter_columns(args.ground_motion, (), (), CHUNK_ROWS, header=csv_header,
                             width=40):
        yield cols["t"], {c: scaled(cols[c]) for c in used if c in cols}


def _scan_record(args: argparse.Namespace) -> tuple[int, float, float, set[str], dict[str, Any]]:
    """The first pass over the record, as the whole-array readers and validate.ground_motion
    check it (cells, time step, the components' peaks): ``(samples, dt [s], first time [s],
    the components present, their peaks after --scale)``."""
    import numpy as np

    from ..analysis.groundmotion import at2_chunks, csv_time_step
    from ..validate import Peak

    path = Path(args.ground_motion)
    n, t0, t1 = 0, 0.0, 0.0
    steps: list[np.ndarray] = []  # the time steps, for their median (8 bytes a sample)
    peaks: dict[str, Peak] = {}
    present: set[str] = set()
    for t, comps in _record_chunks(args, ("ag_x", "ag_y", "ag_z")):
        if t is not None:
            steps.append(np.diff(t if not n else np.concatenate(([t1], t))))
            if not n:
                t0 = float(t[0])
            t1 = float(t[-1])
        present |= set(comps)
        for c, a in comps.items():
            peaks.setdefault(c, Peak()).update(np.arange(n, n + len(a), dtype=float),
                                               np.abs(a), n)
        n += len(comps["ag_x"])
    if n < 2:
        raise InputError(f"{path}: needs at least 2 data rows")
    if _is_at2(args):
        dt = at2_chunks(path)[0].dt
    else:
        dt = csv_time_step(path, t0, t1, n, np.concatenate(steps))
    return n, dt, t0, present, peaks


def _run_streamed(args: argparse.Namespace, spec: Any, structure: Any) -> int:
    """``vfs analyze`` in bounded memory: a first pass over the record checks it as the
    whole-array reader does (cells, time step, the components' peaks), a second runs
    :class:`bearing_model.analysis.run.AnalysisStream` chunk by chunk into --out; the summary
    is the stream's, --plot draws every k-th sample of a long record."""
    import contextlib

    import numpy as np

    from ..analysis.run import AnalysisResult, AnalysisStream
    from ..io.tables import table_writer
    from ..validate import PGA, check_peak

    used = ("ag_x",) + (() if args.unidirectional else ("ag_y",)) + (
        () if args.no_vertical else ("ag_z",))
    n, dt, t0, present, peaks = _scan_record(args)
    if not args.accept_unusual:
        of = f" of --ground-motion {args.ground_motion}" + (
            f" (after --scale {args.scale:.6g})" if args.scale != 1.0 else "")
        for c in ("ag_x", "ag_y", "ag_z"):
            if c in used and c in peaks:
                pk = peaks[c]
                pk.t = pk.row * dt  # GroundMotion.t: from 0
                check_peak(pk, c, PGA, of=of)
    tail = 0
    if args.tail > 0:
        samples(n + args.tail / dt, "--tail", limit=MAX_SAMPLES)
        tail = max(int(round(args.tail / dt)), 0)
    total = n + tail
    bi = "ag_y" in present and not args.unidirectional
    stream = AnalysisStream(
        spec, args.weight, dt=dt, n=total, t0=t0, name=Path(args.ground_motion).stem,
        bidirectional=bi, has_z="ag_z" in present and not args.no_vertical,
        structure=structure, n_bearings=args.n_bearings, vertical=not args.no_vertical,
        tol=args.tol, on_failure="accept" if args.accept_unconverged else "raise",
        progress=not args.no_progress and total > 10000)
    cols = list(BASE_COLUMNS)
    stride = -(-total // PLOT_ROWS)
    plotted: dict[str, list[np.ndarray]] = {}
    ring = HistoryPeaks(spec.rings[-1].outer_radius, spec.pad_radius)

    def chunks() -> Any:
        for _, comps in _record_chunks(args, used):
            yield comps
        for i in range(0, tail, CHUNK_ROWS):
            z = np.zeros(min(CHUNK_ROWS, tail - i))
            yield {c: z for c in used if c in present}

    # pass 2: the analysis, chunk by chunk, into --out (opened at the first chunk: its columns)
    with contextlib.ExitStack() as stack:
        out = None
        for comps in chunks():
            row0 = stream.rows
            try:
                h = stream.advance(comps["ag_x"], comps.get("ag_y"), comps.get("ag_z"))
            except GeometryError as exc:
                raise InputError(f"{exc} during the analysis: is --ground-motion in cm/s^2 "
                                 "(divide by 100), or --scale too large?",
                                 field="--ground-motion") from exc
            if out is None:
                cols += [k for k in h if k.startswith(("u_floor", "a_floor"))]
                out = stack.enter_context(table_writer(args.out, cols))
            out.write(h)
            ring.update_r(h["t"], np.hypot(h["ux"], h["uy"]))
            if args.plot:
                keep = slice((-row0) % stride, None, stride)
                for c, v in h.items():
                    plotted.setdefault(c, []).append(v[keep])
    res = AnalysisResult({}, *stream.result())
    wrote(args.out, f"histories, {total} steps: {','.join(cols[:7])},...", args.quiet)
    _summary(args, res.summary(), res.meta["weight_total"])
    if args.plot:
        _plot(args, {c: np.concatenate(v) for c, v in plotted.items()}, res.edp,
              f" (every {stride}th sample)" if stride > 1 else "")
    print(format_edps(res.edp, res.energy))
    _warn(ring, res.stats)
    return 0
