"""``vfs cosim``: co-simulation of VFS bearings with a structure model.

``vfs cosim --opensees MODEL.py``: the user's openseespy model on VFS bearings
(:mod:`bearing_model.analysis.opensees_cosim`). A system file (``SYSTEM.ssp``/``.ssd``, the
positional argument) is the place of a general FMI master; until there is one, it is refused
with one line.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..errors import InputError
from ..io import command_outputs, write_csv, wrote
from ..validate import bearing as plausible_bearing
from ..validate import ground_motion, options
from .main import add_accept_unusual

#: position in ``vfs --help``
ORDER = 25
#: the line (and exit status 2) when no structure model is given
NO_SSP = "vfs cosim: an SSP system is not supported yet; use --opensees"
#: largest ground-motion scale factor [-] and analysis steps per record sample [-]
MAX_SCALE = 1000.0
MAX_SUBSTEPS = 100
_SILENCED = False


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cosim",
        help="co-simulate VFS bearings with a structure model (OpenSees)",
        description="Co-simulation of VFS bearings with a structure model. --opensees MODEL.py: "
        "an openseespy script that builds the model (masses, gravity, damping) and analyses "
        "nothing, and sets isolators = [(ground_node, structure_node, W), ...] (2-D: dof 1, W "
        "the constant vertical load [N]; 3-D: dofs 1 and 2, W follows dof 3 and may be "
        "omitted) and optionally bearings = {index: 'file.json'}. vfs applies the ground motion "
        "(CSV t,ag_x[,ag_y] in s and m/s^2, or a PEER .AT2 file) as uniform excitation at the "
        "fixed nodes and iterates every step to the monolithic solution (--tol). Output CSV: t "
        "and per isolator i (1-based) ux_i, Fx_i (3-D also uy_i, Fy_i, N_i): displacement "
        "relative to the ground [m], the bearing's force [N]. SI units.",
    )
    p.add_argument("system", nargs="?", metavar="SYSTEM",
                   help="an SSP system (.ssp/.ssd; not supported yet)")
    p.add_argument("--opensees", metavar="MODEL.py", help="openseespy model file")
    p.add_argument("--bearing", help="bearing file (.json/.toml) or preset name, for every "
                   "isolator the model file's `bearings` does not name")
    p.add_argument("--ground-motion", metavar="FILE", help="CSV or .AT2 record")
    p.add_argument("--out", metavar="FILE.csv", help="output histories")
    p.add_argument("--plot", metavar="FILE.png", help="figure: displacements and hysteresis")
    p.add_argument("--scale", type=float, default=1.0, help="ground-motion scale factor")
    p.add_argument("--substeps", type=int, default=1, metavar="N",
                   help="analysis steps per record sample (record interpolated linearly)")
    p.add_argument("--scheme", choices=("iterated", "lagged"), default="iterated",
                   help="iterated: each step to the monolithic solution (default); lagged: one "
                   "linearised pass per step (explicit coupling, for comparison)")
    p.add_argument("--tol", type=float, default=1e-8,
                   help="accepted bearing force residual / vertical load per step")
    p.add_argument("--max-iter", type=int, default=100, help="coupling iterations per step")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_accept_unusual(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.opensees is None:
        print(NO_SSP, file=sys.stderr)
        return 2
    if args.system is not None:
        raise InputError(f"give either SYSTEM ({args.system}) or --opensees", field="SYSTEM")
    for opt in ("ground_motion", "out"):
        if getattr(args, opt) is None:
            raise InputError("required with --opensees", field="--" + opt.replace("_", "-"))
    options(args, {"scale": {"gt": 0, "le": MAX_SCALE}, "tol": {"gt": 0, "lt": 1},
                   "substeps": {"integer": True, "ge": 1, "le": MAX_SUBSTEPS},
                   "max_iter": {"integer": True, "ge": 1, "le": 10_000}})
    with command_outputs({"--opensees": args.opensees, "--bearing": args.bearing,
                          "--ground-motion": args.ground_motion},
                         {"--out": args.out, "--plot": args.plot}):
        return _opensees(args)


def _opensees(args: argparse.Namespace) -> int:
    from ..analysis.groundmotion import load_ground_motion
    from ..analysis.opensees_cosim import cosim_opensees, resampled

    _silence_opensees_exit()
    if args.bearing is not None:
        from ..spec import load_bearing

        plausible_bearing(load_bearing(args.bearing), f"--bearing {args.bearing}",
                          accept=args.accept_unusual)
    gm = load_ground_motion(args.ground_motion)
    if args.scale != 1.0:
        gm = gm.scaled(args.scale)
    ground_motion(gm, f"--ground-motion {args.ground_motion}", accept=args.accept_unusual,
                  scale=args.scale, components=("ag_x", "ag_y"))
    gm = resampled(gm, args.substeps)
    bar = _Progress() if not args.no_progress and gm.n > 2000 else None
    try:
        res = cosim_opensees(args.opensees, args.bearing, gm, scheme=args.scheme, tol=args.tol,
                             max_iter=args.max_iter, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    write_csv(args.out, res.history)
    cols = list(res.history)
    wrote(args.out, f"histories, {gm.n} steps: {','.join(cols[:5])}"
          + (",..." if len(cols) > 5 else ""), args.quiet)
    if args.plot:
        _plot(res, args.plot)
        wrote(args.plot, "figure: isolator displacements and force-displacement loops",
              args.quiet)
    st = res.stats
    print(f"peak isolator displacement  {res.peak_displacement():.5g} m")
    print(f"peak base shear             {res.peak_base_shear():.6g} N "
          f"({res.n_isolators} isolator{'s' if res.n_isolators != 1 else ''})")
    print(f"coupling ({st['scheme']})         {st['iterations_mean']:.3g} iterations per step "
          f"(max {st['iterations_max']}), largest residual {st['residual_max']:.2e} x W")
    return 0


def _silence_opensees_exit() -> None:
    """OpenSees prints "Process 0 Terminating" on stderr when the library is unloaded, after
    the interpreter's own shutdown: send stderr to /dev/null at exit (atexit runs this before
    anything the library does then), so that stderr holds only what ``vfs`` says."""
    import atexit
    import os

    def quiet() -> None:
        try:
            sys.stderr.flush()
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
        except (OSError, ValueError):
            pass

    global _SILENCED
    if not _SILENCED:
        atexit.register(quiet)
        _SILENCED = True


class _Progress:
    """A tqdm bar on stderr, opened at the first step (after the model file ran)."""

    def __init__(self) -> None:
        self.bar: Any = None

    def __call__(self, i: int, n: int) -> None:
        if self.bar is None:
            try:
                from tqdm import tqdm
            except ModuleNotFoundError:
                return
            self.bar = tqdm(total=n, unit="step", file=sys.stderr, leave=False)
        self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _plot(res: Any, path: str) -> None:
    from ..io import save_figure
    from ..io.figures import pyplot

    plt = pyplot()
    h = res.history
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    for i in range(1, res.n_isolators + 1):
        a1.plot(h["t"], 1e3 * h[f"ux_{i}"], lw=0.8, label=f"isolator {i}")
        a2.plot(1e3 * h[f"ux_{i}"], 1e-3 * h[f"Fx_{i}"], lw=0.6)
    a1.set_xlabel("t [s]")
    a1.set_ylabel("ux [mm]")
    a2.set_xlabel("ux [mm]")
    a2.set_ylabel("Fx [kN]")
    if res.n_isolators <= 8:
        a1.legend(fontsize=7)
    save_figure(fig, path)
