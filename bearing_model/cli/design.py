"""``vfs design avfs|fps|simplified``: bearing design tools (issue 7), writing bearing files.

Every subcommand writes a bearing description (JSON, the bearing-file format) with a ``design``
block holding every computed quantity; ``vfs simulate --bearing FILE`` accepts it. SI units;
damping in percent.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..design import (
    DesignError,
    DisplacementSpectrum,
    asce7_spectrum,
    design_avfs,
    design_fps,
    simplified_method,
)
from ..design.reduction import RULES
from ..errors import VFSError
from ..io import atomic_write, command_outputs, wrote
from ..validate import (
    BEARING_RADIUS,
    DAMPING_PERCENT,
    DESIGN_DISPLACEMENT,
    LOAD,
    PERIOD,
    SPECTRAL_G,
    Plausible,
    ground_motion,
    number,
    plausible_options,
)
from ..validate import bearing as plausible_bearing
from .main import add_accept_unusual

#: position in ``vfs --help`` (``avfs`` needs scipy, extra ``analysis``; imported when run)
ORDER = 30

#: library field name -> CLI option, so errors name the option the user typed.
_OPTION = {
    "period": "--period",
    "damping": "--damping",
    "alpha2": "--alpha2",
    "alpha": "--alpha",
    "gamma": "--gamma",
    "design_displacement": "--design-displacement",
    "pad_radius": "--pad-radius",
    "outer_radius": "--outer-radius",
    "weight": "--weight",
    "activation_displacement": "--activation-displacement",
    "rule": "--rule",
    "scale": "--scale",
    "sds": "--sds",
    "sd1": "--sd1",
    "tl": "--tl",
    "scf": "--scf",
    "tol": "--tol",
    "max_iter": "--max-iter",
}


def _add_spectrum_options(p: argparse.ArgumentParser, required: bool,
                          default_rule: str = "ec8-1994") -> None:
    g = p.add_argument_group(
        "5 %-damped displacement spectrum" + ("" if required else " (instead of a displacement)")
    )
    g.add_argument("--record", metavar="FILE",
                   help="ground-motion record: CSV t,ag_x[,ag_y] (s, m/s^2) or PEER .AT2")
    g.add_argument("--component", default="ag_x", choices=("ag_x", "ag_y"),
                   help="record component (default ag_x)")
    g.add_argument("--scale", type=float, default=1.0, help="record scale factor (default 1)")
    g.add_argument("--sds", type=float, metavar="SS",
                   help="ASCE 7 short-period spectral acceleration [g] (S_DS, or S_MS for MCE_R)")
    g.add_argument("--sd1", type=float, metavar="S1",
                   help="ASCE 7 1-s spectral acceleration [g] (S_D1, or S_M1 for MCE_R)")
    g.add_argument("--tl", type=float, default=8.0, help="ASCE 7 long-period transition T_L [s]")
    g.add_argument("--spectrum-csv", metavar="FILE", help="tabulated spectrum: CSV T,Sd (s, m)")
    g.add_argument("--rule", default=default_rule, choices=RULES,
                   help=f"damping reduction rule (default {default_rule})")


def _common_out(p: argparse.ArgumentParser) -> None:
    p.add_argument("--weight", type=float, metavar="W",
                   help="vertical load per bearing [N] (adds forces in N to the design block)")
    p.add_argument("--name", help="bearing name stored in the file")
    p.add_argument("--out", required=True, metavar="FILE.json", help="output bearing file")
    p.add_argument("--print", dest="print_json", action="store_true",
                   help="print the design block (JSON) to stdout instead of the one-line summary")
    add_accept_unusual(p)


def register(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser(
        "design",
        help="design AVFS/FPS bearings; the code's simplified method with the SCF",
        description="Bearing design tools (seed Ch. 3, 5, 6). Each writes a bearing file with a "
        "'design' block. SI units; damping in percent.",
    )
    dsub = d.add_subparsers(dest="design_command", metavar="KIND")

    a = dsub.add_parser(
        "avfs", help="adaptive VFS by DDBD (Eq. 3.1-3.6)",
        description="Adaptive VFS (two friction zones) from T_n, zeta_eff, alpha_2, gamma and "
        "the design displacement Delta_2 (seed Sec. 3.3-3.4). mu_2 is calibrated by least "
        "squares against the piecewise-linear model.",
    )
    a.add_argument("--period", type=float, required=True, metavar="T", help="T_n [s]")
    a.add_argument("--damping", type=float, required=True, metavar="Z",
                   help="zeta_eff [%%], e.g. 10")
    a.add_argument("--alpha2", type=float, required=True, metavar="A",
                   help="alpha_2 = V_2/V_0 (>= 2/(pi zeta), Eq. 3.6)")
    a.add_argument("--gamma", type=float, required=True, metavar="G",
                   help="gamma = Delta_2/Delta_1 (> 1)")
    a.add_argument("--design-displacement", type=float, metavar="D",
                   help="Delta_2 [m] (or give a spectrum: Delta_2 = eta(zeta) Sd_5%%(T_n))")
    a.add_argument("--pad-radius", type=float, metavar="R0",
                   help="r_0 [m] (default 0.75 Delta_2, as in Tables 3.3/3.4; must be >= "
                   "(Delta_2 - Delta_1)/2)")
    a.add_argument("--outer-radius", type=float, metavar="R2",
                   help="r_2 [m] (default r_0 + Delta_2, Eq. 3.4)")
    a.add_argument("--activation-displacement", type=float, default=1e-5, metavar="D0",
                   help="Delta_0 [m] (default 1e-5)")
    a.add_argument("--no-limits", action="store_true",
                   help="do not enforce 1 %% <= mu_1, mu_2 <= 50 %% (R > 0 is always enforced)")
    a.add_argument("--normal-force", default="weight", choices=("weight", "eq2.29"),
                   help="backbone for the mu_2 fit: N = W (default, Sec. 2.2.1) or N of Eq. 2.29 "
                   "(the element's)")
    _add_spectrum_options(a, required=False, default_rule="asce7-16")
    _common_out(a)
    a.set_defaults(func=run_avfs)

    f = dsub.add_parser(
        "fps", help="friction pendulum by DDBD (Eq. 5.1-5.6)",
        description="FPS from T_eff, alpha and the design displacement, or from a 5 % "
        "displacement spectrum reduced for zeta = 2/(pi alpha) (seed Ch. 5).",
    )
    f.add_argument("--period", type=float, required=True, metavar="T", help="T_eff [s]")
    f.add_argument("--alpha", type=float, required=True, metavar="A",
                   help="alpha = V_max/(mu W) (> 1)")
    f.add_argument("--design-displacement", type=float, metavar="D",
                   help="Delta_d [m] (or give a spectrum)")
    f.add_argument("--pad-radius", type=float, metavar="R0", help="r_0 [m] (default 0.75 D)")
    f.add_argument("--outer-radius", type=float, metavar="R1",
                   help="ring outer radius [m] (default r_0 + D)")
    f.add_argument("--activation-displacement", type=float, default=1e-5, metavar="D0")
    _add_spectrum_options(f, required=False)
    _common_out(f)
    f.set_defaults(func=run_fps)

    s = dsub.add_parser(
        "simplified", help="code simplified method (Sec. 6.2 a-i) with the SCF",
        description="Iterate the effective-stiffness-and-damping method of Sec. 6.2 on a 5 % "
        "displacement spectrum for an existing bearing (--bearing) or for an FPS designed here "
        "from --period and --alpha; apply the displacement-spectrum shape correction factor "
        "(Eq. 6.7-6.9, by reduction rule).",
    )
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("--bearing", metavar="FILE", help="bearing file or preset to analyse")
    src.add_argument("--period", type=float, metavar="T",
                     help="design an FPS with this T_eff [s] (needs --alpha)")
    s.add_argument("--alpha", type=float, metavar="A", help="FPS alpha (with --period)")
    s.add_argument("--scf", default="post", choices=("off", "post", "iterate"),
                   help="shape correction: off, post (on the converged result, default) or "
                   "iterate (inside every iteration)")
    s.add_argument("--tol", type=float, default=1e-6, help="relative tolerance (default 1e-6)")
    s.add_argument("--max-iter", type=int, default=200)
    _add_spectrum_options(s, required=True)
    _common_out(s)
    s.set_defaults(func=run_simplified)

    d.set_defaults(func=lambda args: _no_kind(d))


def _no_kind(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _spectrum(args: argparse.Namespace, required: bool) -> DisplacementSpectrum | None:
    given = [name for name, v in (("--record", args.record), ("--spectrum-csv", args.spectrum_csv),
                                  ("--sds/--sd1", args.sds is not None or args.sd1 is not None))
             if v]
    if len(given) > 1:
        raise DesignError(given[1], f"give only one spectrum source (got {', '.join(given)})")
    if not given:
        if required:
            raise DesignError("--record", "give a spectrum: --record, --sds/--sd1 or "
                              "--spectrum-csv")
        return None
    if args.record:
        if not args.accept_unusual:
            from ..analysis.groundmotion import load_ground_motion

            gm = load_ground_motion(args.record)
            ground_motion(gm, f"--record {args.record}", scale=args.scale,
                          components=(args.component,), error=DesignError)
        return DisplacementSpectrum.from_record_file(args.record, args.scale, args.component)
    if args.spectrum_csv:
        return DisplacementSpectrum.from_csv(args.spectrum_csv)
    if args.sds is None or args.sd1 is None:
        raise DesignError("--sd1" if args.sd1 is None else "--sds",
                          "the ASCE 7 spectrum needs both --sds and --sd1")
    return asce7_spectrum(args.sds, args.sd1, args.tl)


def _finite(args: argparse.Namespace, names: tuple[str, ...]) -> None:
    """The options ``names`` that were given must be finite (named as the user typed them)."""
    for n in names:
        v = getattr(args, n, None)
        if v is not None:
            number(v, _OPTION.get(n, n), error=DesignError, what="finite")


#: the physical options of the design commands and their plausible ranges (issue 29)
_PLAUSIBLE: dict[str, Plausible] = {
    "period": PERIOD, "tl": PERIOD, "damping": DAMPING_PERCENT,
    "design_displacement": DESIGN_DISPLACEMENT, "pad_radius": BEARING_RADIUS,
    "outer_radius": BEARING_RADIUS, "weight": LOAD, "sds": SPECTRAL_G, "sd1": SPECTRAL_G,
}


def _plausible(args: argparse.Namespace, names: tuple[str, ...]) -> None:
    """The options ``names`` that were given must lie in their plausible ranges, unless
    ``--accept-unusual`` (after :func:`_finite`)."""
    plausible_options(args, {n: _PLAUSIBLE[n] for n in names if n in _PLAUSIBLE},
                      error=DesignError)


def _summary(bearing: dict[str, Any]) -> str:
    """One line on the designed bearing: R, the rings' radii and friction (plain numbers)."""
    R = bearing.get("radius_of_curvature")
    rings = ", ".join(
        f"ring {i} to r = {ring['outer_radius']:.4g} m: "
        + ", ".join(f"{k} {v:.4g}" for k, v in ring["friction"].items() if k != "law")
        for i, ring in enumerate(bearing["rings"], start=1))
    surface = "flat" if R is None else f"R = {R:.4g} m"
    design = bearing.get("design") or {}
    name = bearing.get("name") or design.get("method", "bearing")
    line = f"{name}: {surface}, pad r0 = {bearing['pad_radius']:.4g} m, {rings}"
    disp = design.get("Delta_d", design.get("Delta_2"))
    if isinstance(disp, float):
        line += f"; design displacement {disp:.4g} m"
    sm = design.get("simplified")
    if isinstance(sm, dict) and "D" in sm:
        line += (f"; simplified method ({sm.get('rule')}, SCF {sm.get('scf_mode')}): "
                 f"D = {sm['D']:.4g} m at T_eff = {sm['T_eff']:.4g} s, zeta_eff = "
                 f"{sm['zeta_eff_pct']:.3g} %, F/W = {sm['F_over_W']:.4g}"
                 + (" (exceeds the stroke)" if sm.get("exceeds_stroke") else ""))
    return line


def _write(args: argparse.Namespace, bearing: dict[str, Any]) -> int:
    from ..spec import BearingSpec

    BearingSpec.from_dict(bearing)  # the file must load in vfs simulate / the FMU / the rig
    with atomic_write(args.out) as fh:
        json.dump(bearing, fh, indent=2, default=float)
        fh.write("\n")
    wrote(args.out, "bearing file with a 'design' block; --print shows the block", args.quiet)
    if args.print_json:
        json.dump(bearing["design"], sys.stdout, indent=2, default=float)
        sys.stdout.write("\n")
    else:
        print(_summary(bearing))
    return 0


def _rename(exc: DesignError) -> DesignError:
    opt = _OPTION.get(exc.field or "")
    if opt is None:
        return exc
    msg = str(exc).split(": ", 1)[1] if ": " in str(exc) else str(exc)
    return DesignError(opt, msg)


def _guard(fn):  # type: ignore[no-untyped-def]
    def wrapper(args: argparse.Namespace) -> int:
        inputs = {"--bearing": getattr(args, "bearing", None), "--record": args.record,
                  "--spectrum-csv": args.spectrum_csv}
        try:
            with command_outputs(inputs, {"--out": args.out}):
                return int(fn(args))
        except DesignError as exc:
            raise _rename(exc) from None

    wrapper.__doc__ = fn.__doc__
    return wrapper


@_guard
def run_avfs(args: argparse.Namespace) -> int:
    names = ("period", "damping", "alpha2", "gamma", "design_displacement", "pad_radius",
                   "outer_radius", "weight", "activation_displacement", "scale", "sds", "sd1",
                   "tl")
    _finite(args, names)
    _plausible(args, names)
    spec = _spectrum(args, required=False)
    if (spec is None) == (args.design_displacement is None):
        raise DesignError("--design-displacement", "give either a displacement or a spectrum "
                          "(--record, --sds/--sd1, --spectrum-csv)")
    from_spec = None
    d2 = args.design_displacement
    if spec is not None:
        from ..design.avfs import design_displacement_from_spectrum

        from_spec = design_displacement_from_spectrum(spec, args.period, args.damping, args.rule)
        d2 = from_spec["Delta_2"]
    des = design_avfs(
        args.period, args.damping, args.alpha2, args.gamma, d2,
        pad_radius=args.pad_radius, outer_radius=args.outer_radius, weight=args.weight,
        activation_displacement=args.activation_displacement, check_limits=not args.no_limits,
        normal_force=args.normal_force,
    )
    bearing = des.to_bearing_dict(args.name)
    if from_spec is not None:
        assert spec is not None
        bearing["design"].update(eta=from_spec["eta"], Sd5=from_spec["Sd5"],
                                 rule=from_spec["rule"], spectrum=spec.source)
    return _write(args, bearing)


@_guard
def run_fps(args: argparse.Namespace) -> int:
    names = ("period", "alpha", "design_displacement", "pad_radius", "outer_radius",
                   "weight", "activation_displacement", "scale", "sds", "sd1", "tl")
    _finite(args, names)
    _plausible(args, names)
    spec = _spectrum(args, required=False)
    if spec is not None and args.design_displacement is not None:
        raise DesignError("--design-displacement", "give either a displacement or a spectrum")
    if spec is None and args.design_displacement is None:
        raise DesignError("--design-displacement", "give a displacement or a spectrum "
                          "(--record, --sds/--sd1, --spectrum-csv)")
    des = design_fps(
        args.period, args.alpha, args.design_displacement, spec, args.rule,
        pad_radius=args.pad_radius, outer_radius=args.outer_radius, weight=args.weight,
        activation_displacement=args.activation_displacement,
    )
    bearing = des.to_bearing_dict(args.name)
    if spec is not None:
        bearing["design"]["spectrum"] = spec.source
    return _write(args, bearing)


@_guard
def run_simplified(args: argparse.Namespace) -> int:
    names = ("period", "alpha", "weight", "scale", "sds", "sd1", "tl", "tol")
    _finite(args, names)
    _plausible(args, names)
    number(args.tol, "--tol", error=DesignError, gt=0, lt=1)
    number(args.max_iter, "--max-iter", error=DesignError, ge=1, le=100_000)
    spec = _spectrum(args, required=True)
    assert spec is not None
    bspec: Any  # the bearing to analyse: a BearingSpec or a bearing-file mapping
    if args.bearing:
        if args.alpha is not None:
            raise DesignError("--alpha", "only with --period (FPS design), not with --bearing")
        from ..spec import load_bearing

        bspec = load_bearing(args.bearing)
        plausible_bearing(bspec, f"--bearing {args.bearing}", accept=args.accept_unusual)
        bearing = bspec.to_dict()
        base_design = dict(bearing.get("design") or {})
    else:
        if args.alpha is None:
            raise DesignError("--alpha", "required with --period")
        fps = design_fps(args.period, args.alpha, spectrum=spec, rule=args.rule,
                         weight=args.weight)
        bearing = fps.to_bearing_dict(args.name)
        base_design = bearing["design"]
        bspec = bearing
    res = simplified_method(bspec, spec, rule=args.rule, scf_mode=args.scf, tol=args.tol,
                            max_iter=args.max_iter)
    if args.weight is not None:
        res["V_N"] = res["F_over_W"] * args.weight
    res["spectrum"] = spec.source
    design = dict(base_design)
    design["simplified"] = res
    bearing["design"] = design
    if args.name:
        bearing["name"] = args.name
    return _write(args, bearing)


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - convenience
    from .main import main as vfs_main

    return vfs_main(["design", *(argv or sys.argv[1:])])


__all__ = ["register", "run_avfs", "run_fps", "run_simplified", "VFSError"]
