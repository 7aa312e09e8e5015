"""``vfs simulate``: run a bearing along a displacement history CSV and ``vfs presets``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io import command_outputs, read_csv_columns, write_csv, wrote
from ..io.plots import plot_format, plot_simulation
from ..simulate import TEMPERATURE, simulate
from ..spec import list_presets, load_bearing
from ..validate import LOAD, MAX_LOAD, closest, options, plausible_options
from ..validate import bearing as plausible_bearing
from ..validate import history as plausible_history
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
        description="Run the VFS element along a displacement history. History CSV: header and "
        "columns t,ux[,uy][,W] (s, m, N; W compression positive; header aliases: "
        "docs/input-files.md). Without a W column, --vertical-load is required. Output CSV: one "
        "row per input row with t,ux,uy,Fx,Fy,N,mu,... (forces in N, resisting force positive "
        "for positive displacement in steady sliding). The slider velocity comes from the "
        "history. Prints the peak force and the dissipated energy; says on stderr what it wrote.",
    )
    p.add_argument("--bearing", required=True, help="bearing file (.json/.toml) or preset name")
    p.add_argument("--history", required=True, help="history CSV with t,ux[,uy][,W]")
    p.add_argument("--out", required=True, help="output CSV")
    p.add_argument(
        "--vertical-load",
        type=float,
        default=None,
        metavar="N",
        help="constant vertical load [N], compression positive (required when the history has "
        "no W column; with one, only the nominal load that sets k_init)",
    )
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="also draw the hysteresis loop, mu(t) and N(t) into FILE (.png, .svg, "
                   ".pdf)")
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
        cols = read_csv_columns(args.history, ["t", "ux"], ["uy", "W"])
        warning = plausible_history(cols["t"], cols["ux"], cols.get("uy"), cols.get("W"),
                                    spec, f"--history {args.history}",
                                    accept=args.accept_unusual)
        W: float | np.ndarray
        if "W" in cols:
            W = cols["W"]
            weight = args.vertical_load
        elif args.vertical_load is not None:
            W = weight = float(args.vertical_load)
        else:
            raise InputError("no W column in the history: give --vertical-load", field="W")
        out = simulate(spec, cols["t"], cols["ux"], cols.get("uy"), W, weight=weight)
        if warning:
            print(f"vfs simulate: {warning}", file=sys.stderr)
        names = OUT_COLUMNS + ((TEMPERATURE,) if TEMPERATURE in out else ())
        write_csv(args.out, {c: out[c] for c in names})
        if args.plot:
            plot_simulation(out, args.plot,
                            f"{Path(args.bearing).name} along {Path(args.history).name}")
        wrote(args.out, f"response history, {len(out['t'])} rows: "
              f"{','.join(OUT_COLUMNS[:7])},...", args.quiet)
        if args.plot:
            wrote(args.plot, "figure: hysteresis loop, mu(t), N(t)", args.quiet)
    F = np.hypot(out["Fx"], out["Fy"])
    k = int(np.argmax(F))
    heat = (f", peak surface temperature {float(np.max(out[TEMPERATURE])):.4g} C"
            if TEMPERATURE in out else "")
    print(f"peak force {F[k] / 1e3:.4g} kN at t = {out['t'][k]:.4g} s, peak displacement "
          f"{float(np.max(np.hypot(out['ux'], out['uy']))):.4g} m, dissipated energy "
          f"{float(out['work'][-1]) / 1e3:.4g} kJ{heat}")
    return 0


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
