"""``vfs fmu``: ``bake`` a bearing into a native FMU (no compiler: the prebuilt templates of an
installed wheel) and ``build`` the FMUs (what ``python build.py`` builds; the pythonfmu FMUs
need pythonfmu, the native ones a C compiler and fmpy's FMI headers).

Both run the functions of :mod:`fmu_src.builder` and :mod:`fmu_src.bake` that build.py runs.
User errors (a bearing that cannot be baked, a missing tool) are the project's errors
(:class:`~bearing_model.errors.VFSError`): one line, exit status 2 (``bearing_model.cli``).
Outputs are checked first (``--out`` never an input, a directory or a device) and written
atomically, as by every ``vfs`` command.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from typing import Any

#: position in ``vfs --help``
ORDER = 70


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fmu", help="bake a bearing into an FMU, build the FMUs",
        description="FMI co-simulation units of the bearing (docs/fmu.md). 'bake' writes a "
        "native FMU (FMI 2 or 3, C, no Python inside) with a bearing's parameters, from the "
        "prebuilt templates of the installed package: no compiler needed. 'build' builds the "
        "pythonfmu FMUs (needs pythonfmu: the 'fmu' extra) and the native ones (needs a C "
        "compiler), like build.py.")
    fsub = p.add_subparsers(dest="fmu_command", metavar="VERB")

    b = fsub.add_parser(
        "bake", help="bake a bearing file, calibration result or preset into a native FMU",
        description="Write a copy of the native VFSBearing FMU whose start values (R, r0, "
        "n_rings, ring[i].*, activation_displacement) and packed kernel parameters are the "
        "bearing's. The bearing is validated first; what the native FMU cannot represent "
        "(more than 5 rings, a law without a kernel form, a flat surface, k_init) is refused "
        "with one line naming it.")
    b.add_argument("--bearing", required=True, metavar="FILE|PRESET",
                   help="bearing file (.json/.toml), vfs calibrate's calibrated.json or a preset")
    b.add_argument("--out", required=True, help="the FMU to write (.fmu)")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version (default 2)")
    b.add_argument("--template", metavar="FMU",
                   help="native FMU to bake into (default: the installed package's prebuilt "
                   "one; without it one is built, which needs a C compiler)")
    b.set_defaults(func=run_bake)

    d = fsub.add_parser(
        "build", help="build the FMUs (build.py)",
        description="Build VFSBearing.fmu and ShearBuilding.fmu (pythonfmu), the libcosim "
        "system file and the native FMI 2 / FMI 3 VFSBearing FMUs into --dest, as build.py "
        "does (docs/fmu.md).")
    d.add_argument("--dest", default="dist", help="output directory (default ./dist)")
    d.add_argument("--trivial", action="store_true", help="also build TrivialBearing.fmu")
    d.add_argument("--only", choices=["VFSBearing", "ShearBuilding", "TrivialBearing", "native"],
                   help="build only this FMU (native: only the native FMI 2/3 FMUs)")
    d.add_argument("--no-native", action="store_true", help="skip the native FMI 2/3 FMUs")
    d.add_argument("--platforms", default="linux64,win64,darwin", metavar="P[,P...]",
                   help="platforms of the native FMUs: linux64, win64, darwin or all (each one "
                   "a compiler is found for)")
    d.add_argument("--no-cache", action="store_true",
                   help="neither read nor write the cache of cross-compiled binaries")
    d.set_defaults(func=run_build)
    p.set_defaults(func=lambda args: _help(p))


def _help(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2


def _fmu_kind(path: Path) -> str:
    """``FMI 2.0`` or ``FMI 3.0``: the template's version (bake refuses what is no FMU)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            md = z.read("modelDescription.xml")
    except (OSError, zipfile.BadZipFile, KeyError):
        return "FMI"
    return "FMI 3.0" if b'fmiVersion="3.0"' in md else "FMI 2.0"


def run_bake(args: argparse.Namespace) -> int:
    from bearing_model import load_bearing
    from bearing_model.io import command_outputs, wrote
    from fmu_src.bake import bake
    from fmu_src.builder import template_for

    template = Path(args.template) if args.template else None
    with command_outputs({"--bearing": args.bearing, "--template": template},
                         {"--out": args.out}):
        spec = load_bearing(args.bearing)
        if template is not None:
            kind = _fmu_kind(template)
            out = bake(spec, template, Path(args.out), args.bearing)
        else:
            with template_for(args.fmi) as found:
                kind = _fmu_kind(found)
                out = bake(spec, found, Path(args.out), args.bearing)
        wrote(out, f"native {kind} co-simulation FMU, bearing {args.bearing} baked", args.quiet)
    return 0


def run_build(args: argparse.Namespace) -> int:
    from bearing_model.errors import VFSError
    from bearing_model.io import check_paths, wrote
    from fmu_src import builder
    from fmu_src.native_fmu import targets_of

    try:
        targets_of(args.platforms)
    except ValueError as exc:
        raise VFSError(f"--platforms: {exc}") from None
    if args.only != "native" and importlib.util.find_spec("pythonfmu") is None:
        raise VFSError("the pythonfmu FMUs need pythonfmu, not installed: pip install "
                       "'vfs-twin[fmu]' (or --only native: the native FMUs only)")
    if args.only == "native" or not args.no_native:
        if importlib.util.find_spec("fmpy") is None:
            raise VFSError("the native FMUs need fmpy's FMI headers, fmpy is not installed: "
                           "pip install 'vfs-twin[fmu]' (or --no-native)")
    dest = Path(args.dest)
    check_paths({}, {}, {"--dest": (dest, None)})
    paths: list[Any]
    if args.only == "native":
        paths = [p for fmi in (2, 3) if (p := builder.build_native(
            dest, fmi, args.platforms, not args.no_cache)) is not None]
    elif args.only:
        paths = [builder.build_one(args.only, dest)]
    else:
        paths = builder.build_all(dest, args.trivial, native=not args.no_native,
                                  platforms=args.platforms, use_cache=not args.no_cache)
    for p in paths:
        wrote(p, "FMU" if str(p).endswith(".fmu") else "system file", args.quiet)
    return 0
