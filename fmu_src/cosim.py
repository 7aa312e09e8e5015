"""``vfs cosim``: co-simulation of VFS bearings with a structure model (a command of the tool
package fmu_src, which may use bearing_model; the core never imports the tools).

``vfs cosim SYSTEM.ssp|SYSTEM.ssd``: an SSP system of FMI 2.0 / 3.0 co-simulation FMUs
(:mod:`fmu_src.ssp`) run by the fmpy master :func:`fmu_src.system.run_system`.
``vfs cosim --opensees MODEL.py``: the user's openseespy model on VFS bearings
(:mod:`bearing_model.analysis.opensees_cosim`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from bearing_model.cli.main import add_accept_unusual
from bearing_model.errors import InputError, VFSError
from bearing_model.io import command_outputs, write_csv, wrote
from bearing_model.io.plots import PLOT_SUFFIXES, plot_format
from bearing_model.validate import bearing as plausible_bearing
from bearing_model.validate import closest, ground_motion, options
from bearing_model.validate import isolators as plausible_isolators

#: position in ``vfs --help``
ORDER = 25
#: the schemes of each kind of run (the first is the default)
SSP_SCHEMES = ("gauss-seidel", "jacobi", "iterated")
OPENSEES_SCHEMES = ("iterated", "lagged")
#: causalities whose value ``--set`` may give (before initialization)
SETTABLE = ("parameter", "input", "structuralParameter")
#: largest ground-motion scale factor [-] and analysis steps per record sample [-]
MAX_SCALE = 1000.0
MAX_SUBSTEPS = 100
_SILENCED = False


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "cosim",
        help="co-simulate FMUs of an SSP system, or VFS bearings with an OpenSees model",
        description="Co-simulation. SYSTEM.ssp or SYSTEM.ssd: the FMI 2.0 / 3.0 co-simulation "
        "FMUs of an SSP system (components, connections, parameter values; relative sources "
        "against the .ssd's folder), units checked on each connection, run from the start to "
        "--stop-time [s] with the communication step --step [s] (defaults: the SSD's or the "
        "FMUs' default experiment); --out gets a row per communication point: time and "
        "COMPONENT.VARIABLE of every output; --plot draws, for VFS bearings under a structure, "
        "the isolator orbit or loop, displacement and base shear against time, else every "
        "output against time, a panel per component and unit. --opensees MODEL.py: "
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
                   help="an SSP system: .ssp archive or .ssd file")
    p.add_argument("--stop-time", type=float, metavar="S", help="SYSTEM: stop time [s]")
    p.add_argument("--step", type=float, metavar="H", help="SYSTEM: communication step [s]")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="SYSTEM: a parameter or start value (repeatable; over the SSD's)")
    p.add_argument("--opensees", metavar="MODEL.py", help="openseespy model file")
    p.add_argument("--bearing", help="bearing file (.json/.toml) or preset name, for every "
                   "isolator the model file's `bearings` does not name")
    p.add_argument("--ground-motion", metavar="FILE", help="CSV or .AT2 record")
    p.add_argument("--out", metavar="FILE.csv", help="output histories")
    p.add_argument("--plot", metavar="FILE",
                   help=f"figure ({PLOT_SUFFIXES}): VFS bearings under a structure (SYSTEM or "
                   "--opensees): the isolator loop or orbit, displacement and base shear against "
                   "time; another SYSTEM: every output against time, by component and unit")
    p.add_argument("--scale", type=float, default=1.0, help="ground-motion scale factor")
    p.add_argument("--substeps", type=int, default=1, metavar="N",
                   help="analysis steps per record sample (record interpolated linearly)")
    p.add_argument("--scheme", choices=SSP_SCHEMES + OPENSEES_SCHEMES[1:],
                   help="SYSTEM: gauss-seidel (default), jacobi, or iterated (rollback with "
                   "the FMU state: each step to the coupled solution). --opensees: iterated: "
                   "each step to the monolithic solution (default); lagged: one linearised "
                   "pass per step (explicit coupling, for comparison)")
    p.add_argument("--tol", type=float, default=1e-8,
                   help="accepted residual per step: --opensees: bearing force / vertical "
                   "load; SYSTEM (iterated): torn input / its largest value so far")
    p.add_argument("--max-iter", type=int, default=100, help="coupling iterations per step")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_accept_unusual(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.opensees is None:
        if args.system is None:
            raise InputError("give an SSP system (SYSTEM.ssp or SYSTEM.ssd) or --opensees "
                             "MODEL.py", field="SYSTEM")
        return _system(args)
    if args.system is not None:
        raise InputError(f"give either SYSTEM ({args.system}) or --opensees", field="SYSTEM")
    for opt in ("stop_time", "step", "set"):
        if getattr(args, opt):
            raise InputError("only with SYSTEM", field="--" + opt.replace("_", "-"))
    _scheme(args, OPENSEES_SCHEMES, "--opensees", "SYSTEM", " or ")
    for opt in ("ground_motion", "out"):
        if getattr(args, opt) is None:
            raise InputError("required with --opensees", field="--" + opt.replace("_", "-"))
    options(args, {"scale": {"gt": 0, "le": MAX_SCALE}, "tol": {"gt": 0, "lt": 1},
                   "substeps": {"integer": True, "ge": 1, "le": MAX_SUBSTEPS},
                   "max_iter": {"integer": True, "ge": 1, "le": 10_000}})
    if args.plot:
        plot_format(args.plot)
    with command_outputs({"--opensees": args.opensees, "--bearing": args.bearing,
                          "--ground-motion": args.ground_motion},
                         {"--out": args.out, "--plot": args.plot}):
        return _opensees(args)


def _opensees(args: argparse.Namespace) -> int:
    from bearing_model.analysis.groundmotion import load_ground_motion
    from bearing_model.analysis.opensees_cosim import cosim_opensees, resampled

    _silence_opensees_exit()
    if args.bearing is not None:
        from bearing_model.spec import load_bearing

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
                             max_iter=args.max_iter, progress=bar,
                             check=lambda isos, weight: plausible_isolators(
                                 isos, weight, f"--opensees {args.opensees}",
                                 bearing_source=args.bearing, accept=args.accept_unusual))
    finally:
        if bar is not None:
            bar.close()
    write_csv(args.out, res.history)
    cols = list(res.history)
    wrote(args.out, f"histories, {gm.n} steps: {','.join(cols[:5])}"
          + (",..." if len(cols) > 5 else ""), args.quiet)
    if args.plot:
        from fmu_src.cosim_plot import plot_opensees

        what = plot_opensees(res, gm, args.plot, f"{Path(args.opensees).name} on "
                             f"{Path(args.bearing).name if args.bearing else 'its bearings'} "
                             f"under {Path(args.ground_motion).name}")
        wrote(args.plot, what, args.quiet)
    st = res.stats
    print(f"peak isolator displacement  {res.peak_displacement():.5g} m")
    print(f"peak base shear             {res.peak_base_shear():.6g} N "
          f"({res.n_isolators} isolator{'s' if res.n_isolators != 1 else ''})")
    print(f"coupling ({st['scheme']})         {st['iterations_mean']:.3g} iterations per step "
          f"(max {st['iterations_max']}), largest residual {st['residual_max']:.2e} x W")
    return 0


def _scheme(args: argparse.Namespace, schemes: tuple[str, ...], this: str, other: str,
            sep: str) -> None:
    """``--scheme``: the first of ``schemes`` (those of input ``this``) by default; one of input
    ``other``'s is an InputError naming both."""
    if args.scheme is None:
        args.scheme = schemes[0]
    elif args.scheme not in schemes:
        raise InputError(f"{args.scheme} is for {other}; {this} takes {sep.join(schemes)}",
                         field="--scheme")


def _system(args: argparse.Namespace) -> int:
    from fmu_src.ssp import SspError, open_system
    from fmu_src.steps import default_step
    from fmu_src.system import CoSimError, run_system

    _scheme(args, SSP_SCHEMES, "SYSTEM", "--opensees", ", ")
    for opt in ("bearing", "ground_motion"):
        if getattr(args, opt) is not None:
            raise InputError("only with --opensees", field="--" + opt.replace("_", "-"))
    if args.out is None:
        raise InputError("required", field="--out")
    options(args, {"stop_time": {"gt": 0}, "step": {"gt": 0}, "tol": {"gt": 0, "lt": 1},
                   "max_iter": {"integer": True, "ge": 1, "le": 10_000}})
    if args.plot:
        plot_format(args.plot)
    with command_outputs({"SYSTEM": args.system}, {"--out": args.out, "--plot": args.plot}):
        try:
            with open_system(args.system) as system:
                comps, mds, start, stop, h = _configured(system, args, default_step)
                bar = _Progress() if not args.no_progress else None
                try:
                    res = run_system(comps, system.connections, start=start, stop=stop, h=h,
                                     scheme=args.scheme, tol=args.tol, max_iter=args.max_iter,
                                     declared_units=system.units, progress=bar)
                finally:
                    if bar is not None:
                        bar.close()
        except (CoSimError, SspError) as exc:
            raise VFSError(f"{args.system}: {exc}") from None
        write_csv(args.out, res.as_dict(), fmt="%.17g")
        wrote(args.out, f"{len(res.rows)} communication points: time and "
              f"{len(res.columns) - 1} outputs", args.quiet)
        if args.plot:
            from fmu_src.cosim_plot import plot_system

            wrote(args.plot, plot_system(res, system, mds, args.plot), args.quiet)
    n = len(res.rows) - 1
    print(f"system {system.name}: {len(comps)} component{'s' if len(comps) != 1 else ''}, "
          f"{len(system.connections)} connections, {n} steps of {h:.6g} s to "
          f"t = {float(res.rows[-1, 0]):.9g} s ({res.scheme})")
    if res.scheme == "iterated" and n:
        print(f"coupling iterations per step {float(res.iterations[1:].mean()):.3g} (max "
              f"{int(res.iterations.max())}), not converged {res.not_converged}")
    if res.terminated:
        print(f"ended early: {res.terminated} (the FMU asked to terminate the simulation)")
    return 0


def _configured(system: Any, args: argparse.Namespace, default_step: Any
                ) -> tuple[list[Any], dict[str, Any], float, float, float]:
    """The components with the --set values in, their modelDescriptions by name, and (start,
    stop, step) [s]."""
    from fmpy import read_model_description

    from fmu_src.system import coerce

    by_name = {c.name: c for c in system.components}
    mds = {}
    for c in system.components:
        try:
            mds[c.name] = read_model_description(c.source)
        except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exceptions
            raise InputError(f"component {c.name}: cannot read its FMU {c.source}: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
                             field="SYSTEM") from None
    extra: dict[str, dict[str, Any]] = {n: {} for n in by_name}
    for item in args.set:
        key, eq, text = item.partition("=")
        comp, dot, var = key.partition(".")
        where = f"--set {item}"
        if not eq or not dot or not var:
            raise InputError(f"{where}: use COMPONENT.VARIABLE=VALUE")
        if comp not in by_name:
            raise InputError(f"{where}: no component '{comp}'{closest(comp, by_name)}")
        variables = {v.name: v for v in mds[comp].modelVariables}
        if var not in variables:
            raise InputError(f"{where}: {comp} has no variable '{var}'"
                             f"{closest(var, variables)}")
        v = variables[var]
        start_value = v.causality in ("output", "local") and v.initial == "exact"
        if (v.causality not in SETTABLE and not start_value) or v.variability == "constant":
            raise InputError(f"{where}: {comp}.{var} is {v.causality} ({v.variability}): only "
                             "parameters, inputs and exact start values can be set")
        try:
            extra[comp][var] = coerce(v, text)
        except ValueError as exc:
            raise InputError(f"{where}: {exc}") from None
    comps = [c._replace(params={**c.params, **extra[c.name]}) for c in system.components]
    one = next(iter(mds.values())) if len(mds) == 1 else None

    def experiment(attr: str) -> float | None:
        vals = [getattr(m.defaultExperiment, attr) for m in mds.values()
                if m.defaultExperiment is not None
                and getattr(m.defaultExperiment, attr) is not None]
        if not vals:
            return None
        return float(vals[0]) if one is not None else max(float(x) for x in vals)

    start = system.start if system.start is not None else (
        (experiment("startTime") or 0.0) if one is not None else 0.0)
    stop = args.stop_time if args.stop_time is not None else (
        system.stop if system.stop is not None else experiment("stopTime"))
    if stop is None:
        stop = start + 1.0
    if not stop > start:
        raise InputError(f"{stop:g} s is not after the start time {start:g} s",
                         field="--stop-time")
    # alone: the step of fmpy.simulate_fmu; coupled: the smallest declared step
    h = args.step if args.step is not None else min(
        default_step(m, start, stop, thin=one is not None) for m in mds.values())
    if h > stop - start:
        raise InputError(f"{h:g} s is longer than the run ({stop - start:g} s)", field="--step")
    return comps, mds, start, stop, h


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

