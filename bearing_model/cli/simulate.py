"""``vfs simulate``: run a bearing along a displacement history CSV and ``vfs presets``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..differences import DerivativeStream
from ..errors import InputError
from ..io import command_outputs, wrote
from ..io.plots import PLOT_SUFFIXES, plot_format, plot_simulation
from ..io.tables import iter_columns, table_writer
from ..simulate import TEMPERATURE, HistoryRun, raise_first, row_errors
from ..spec import list_presets, load_bearing
from ..validate import (
    LOAD,
    MAX_LOAD,
    HistoryPeaks,
    Peak,
    check_history,
    closest,
    options,
    plausible_options,
)
from ..validate import bearing as plausible_bearing
from .main import add_accept_unusual

#: position in ``vfs --help``
ORDER = 10

OUT_COLUMNS = (
    "t",
    "ux",
    "uy",
    "Fx",
    "Fy",
    "N",
    "mu",
    "vx",
    "vy",
    "W",
    "r",
    "uncovered",
    "sliding",
    "uplift",
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a bearing along a displacement history",
        description="Run the VFS element along a displacement history. History CSV (or "
        "Parquet: a .parquet suffix, in and out): header and columns t,ux[,uy][,W] (s, m, N; W "
        "compression positive; header aliases: docs/input-files.md). Without a W column, "
        "--vertical-load is required. Output CSV: one row per input row with "
        "t,ux,uy,Fx,Fy,N,mu,... (forces in N, resisting force positive for positive "
        "displacement in steady sliding). The slider velocity comes from the history. Read, "
        "computed and written in chunks (bounded memory). Prints the peak force and the "
        "dissipated energy; says on stderr what it wrote.",
    )
    p.add_argument("--bearing", required=True, help="bearing file (.json/.toml) or preset name")
    p.add_argument("--history", required=True,
                   help="history CSV (or .parquet) with t,ux[,uy][,W]")
    p.add_argument("--out", required=True, help="output CSV (or .parquet)")
    p.add_argument(
        "--vertical-load",
        type=float,
        default=None,
        metavar="N",
        help="constant vertical load [N], compression positive (required when the history has "
        "no W column; with one, only the nominal load that sets k_init)",
    )
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="also draw the hysteresis loop, mu(t) and N(t) into FILE "
                   f"({PLOT_SUFFIXES})")
    add_accept_unusual(p)
    p.set_defaults(func=run)
    q = sub.add_parser("presets", help="list the bearing presets (the seed's tables): name, "
                       "the bearing's radius of curvature R, description")
    q.add_argument("--show", metavar="NAME", help="print one preset as a bearing file")
    q.set_defaults(func=run_presets)


def run(args: argparse.Namespace) -> int:
    options(args, {"vertical_load": {"gt": 0, "le": MAX_LOAD}})
    if args.plot:
        plot_format(args.plot)
    plausible_options(args, {"vertical_load": LOAD})
    with command_outputs({"--bearing": args.bearing, "--history": args.history},
                         {"--out": args.out, "--plot": args.plot}):
        spec = load_bearing(args.bearing)
        plausible_bearing(spec, f"--bearing {args.bearing}", accept=args.accept_unusual)
        scan = _scan(args, spec)
        if scan.has_w:
            weight = args.vertical_load
            if weight is None:  # the median of W: the one use of a whole column
                weight = float(np.median(np.concatenate(scan.w_kept)))
        elif args.vertical_load is not None:
            weight = float(args.vertical_load)
        else:
            raise InputError("no W column in the history: give --vertical-load", field="W")
        raise_first(scan.errors)
        summary = _stream(args, spec, scan, weight)
        if scan.warning:
            print(f"vfs simulate: {scan.warning}", file=sys.stderr)
        wrote(args.out, f"response history, {scan.rows} rows: "
              f"{','.join(OUT_COLUMNS[:7])},...", args.quiet)
        if args.plot:
            wrote(args.plot, "figure: hysteresis loop, mu(t), N(t)", args.quiet)
    heat = (f", peak surface temperature {summary.temperature:.4g} C"
            if summary.temperature is not None else "")
    print(f"peak force {summary.force.value / 1e3:.4g} kN at t = {summary.force.t:.4g} s, peak "
          f"displacement {scan.peaks.r.value:.4g} m, dissipated energy "
          f"{summary.work / 1e3:.4g} kJ{heat}")
    return 0


#: rows of a history read, computed and written at a time (bounded memory)
CHUNK_ROWS = 65536
#: most rows drawn by --plot: a longer history is drawn every k-th row (decimated)
PLOT_ROWS = 200_000


class _Speed:
    """The peak slider speed of the history as one kind of time step (uniform, the first
    step's, or not) makes it; ``stream`` None once the history is not of that kind."""

    def __init__(self, stream: DerivativeStream | None) -> None:
        self.stream, self.peak, self.rows = stream, Peak(), 0

    def feed(self, t: np.ndarray, ux: np.ndarray, uy: np.ndarray, last: bool = False) -> None:
        if self.stream is None:
            return
        with np.errstate(all="ignore"):  # a history that goes back in time is named anyway
            tt, (vx, vy) = self.stream.finish() if last else self.stream.push(t, (ux, uy))
            self.peak.update(tt, np.hypot(vx, vy), self.rows)
        self.rows += len(tt)


class _Scan:
    """The first pass over the history (:func:`_scan`): what the checks need of the whole
    history (peaks, first bad rows, whether the time step is uniform), in bounded memory (the
    W column is kept only for the median nominal load, with a W column and no
    --vertical-load)."""

    def __init__(self, spec: Any) -> None:
        self.peaks = HistoryPeaks(spec.rings[-1].outer_radius, spec.pad_radius)
        self.w_peak = Peak()
        self.rows = 0
        self.has_w = False
        self.w_kept: list[np.ndarray] = []
        self.errors: dict[int, InputError] = {}
        self.t_last: float | None = None
        self.step: float | None = None  # the first time step [s]
        self.uniform = True  # every step so far equals the first
        self.warning: str | None = None


def _scan(args: argparse.Namespace, spec: Any) -> _Scan:
    """Read the history once: the read errors, the plausibility of its columns (W's peak, the
    displacement against the rings, the slider speed), the first bad row of each of
    :func:`bearing_model.simulate.row_errors`' checks, and the row count."""
    sc = _Scan(spec)
    uniform, steps = _Speed(None), _Speed(DerivativeStream(2, None))
    first: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # a first chunk of one row
    for cols in iter_columns(args.history, ["t", "ux"], ["uy", "W"], CHUNK_ROWS):
        t, ux = cols["t"], cols["ux"]
        uy = cols.get("uy", np.zeros(len(t)))
        sc.has_w = "W" in cols
        W = cols["W"] if sc.has_w else np.zeros(len(t))
        for rank, exc in row_errors(t, ux, uy, W, row0=sc.rows, t_prev=sc.t_last,
                                    R=spec.radius_of_curvature).items():
            sc.errors.setdefault(rank, exc)
        if sc.has_w:
            sc.w_peak.update(t, np.abs(W), sc.rows)
            if args.vertical_load is None:
                sc.w_kept.append(W)
        sc.peaks.update(t, ux, uy)
        d = np.diff(t if sc.t_last is None else np.concatenate(([sc.t_last], t)))
        if sc.step is None and d.size:
            sc.step = float(d[0])
            uniform = _Speed(DerivativeStream(2, sc.step))
            if first is not None:
                uniform.feed(*first)
        elif sc.step is None:
            first = (t, ux, uy)
        sc.uniform = sc.uniform and bool(np.all(d == sc.step))
        if not sc.uniform:
            uniform.stream = None
        uniform.feed(t, ux, uy)
        steps.feed(t, ux, uy)
        sc.rows += len(t)
        sc.t_last = float(t[-1])
    empty = np.zeros(0)
    uniform.feed(empty, empty, empty, last=True)
    steps.feed(empty, empty, empty, last=True)
    sc.peaks.speed = (uniform if sc.uniform and sc.step is not None else steps).peak
    if 5 not in sc.errors:  # time increases: the columns against their plausible ranges
        sc.warning = check_history(sc.w_peak if sc.has_w else None, sc.peaks, spec,
                                   f"--history {args.history}", accept=args.accept_unusual)
    return sc


class _Summary:
    """The running peaks of the printed summary, and the rows --plot draws."""

    def __init__(self) -> None:
        self.force = Peak()
        self.work = 0.0
        self.temperature: float | None = None
        self.plotted: dict[str, list[np.ndarray]] = {}


def _stream(args: argparse.Namespace, spec: Any, scan: _Scan, weight: float) -> _Summary:
    """The second pass: the element along the history, chunk by chunk, into --out (and every
    k-th row into --plot); returns the summary's running peaks."""
    run = HistoryRun(spec, weight)
    heats = run.params.heat is not None
    names = OUT_COLUMNS + ((TEMPERATURE,) if heats else ())
    stride = -(-scan.rows // PLOT_ROWS)
    sm = _Summary()
    velocity = DerivativeStream(2, scan.step if scan.uniform else None)
    pending = [np.zeros(0)] * 4  # t, ux, uy, W of the rows awaiting their velocity

    def compute(vx: np.ndarray, vy: np.ndarray, table: Any) -> None:
        m = len(vx)
        t, ux, uy, W = (a[:m] for a in pending)
        pending[:] = [a[m:] for a in pending]
        row0 = run.rows
        out = run.advance(t, ux, uy, W, vx, vy)
        table.write(out)
        if not m:
            return
        sm.force.update(out["t"], np.hypot(out["Fx"], out["Fy"]), row0)
        sm.work = float(out["work"][-1])
        if heats:
            top = float(np.max(out[TEMPERATURE]))
            sm.temperature = top if sm.temperature is None else max(sm.temperature, top)
        if args.plot:
            keep = slice((-row0) % stride, None, stride)
            for c in ("t", "ux", "uy", "Fx", "Fy", "N", "mu", *names[len(OUT_COLUMNS):]):
                sm.plotted.setdefault(c, []).append(out[c][keep])

    W_all = weight if args.vertical_load is None else float(args.vertical_load)
    with table_writer(args.out, names) as table:
        for cols in iter_columns(args.history, ["t", "ux"], ["uy", "W"], CHUNK_ROWS):
            t, ux = cols["t"], cols["ux"]
            uy = cols.get("uy", np.zeros(len(t)))
            W = cols["W"] if "W" in cols else np.full(len(t), W_all)
            pending[:] = [np.concatenate((p, a)) for p, a in zip(pending, (t, ux, uy, W),
                                                                   strict=True)]
            _, (vx, vy) = velocity.push(t, (ux, uy))
            compute(vx, vy, table)
        _, (vx, vy) = velocity.finish()
        compute(vx, vy, table)
    if args.plot:
        plot_simulation({c: np.concatenate(v) for c, v in sm.plotted.items()}, args.plot,
                        f"{Path(args.bearing).name} along {Path(args.history).name}"
                        + (f" (every {stride}th row)" if stride > 1 else ""))
    return sm


def _surface(preset: dict[str, Any]) -> str:
    """The bearing's own radius of curvature, ``R 8.33 m`` (``flat`` for none)."""
    R = preset.get("radius_of_curvature")
    return "flat" if R is None else f"R {R:.4g} m"


def run_presets(args: argparse.Namespace) -> int:
    import json

    from ..presets import PRESETS

    if args.show:
        if args.show not in PRESETS:
            raise InputError(f"unknown preset '{args.show}'{closest(args.show, PRESETS)}",
                             field="--show")
        json.dump(PRESETS[args.show], sys.stdout, indent=2)
        print()
        return 0
    for name in list_presets():
        print(f"{name:26s} {_surface(PRESETS[name]):10s} {PRESETS[name]['description']}")
    return 0
