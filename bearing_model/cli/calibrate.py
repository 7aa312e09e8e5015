"""``vfs calibrate`` and ``vfs report``: fit the ring friction laws to a rig MCAP log; figures and
a one-page HTML summary.

::

    vfs calibrate LOG.mcap --bearing FILE_OR_PRESET --out calibrated.json [--report DIR]
                  [--shared | --per-ring] [--law LAW] [--no-compensation]
                  [--allow-truncated] [--smooth S] [--v-min V] [--weight N] [--fit-samples N]
    vfs report LOG.mcap [--calibration FILE] --out DIR [--bearing FILE_OR_PRESET]

The calibrated file is a bearing description (``BearingSpec.to_dict()``) with the fitted friction
and a ``calibration`` block holding the fit statistics; ``vfs simulate``, the FMU
(``bearing_file``) and ``vfs rig-sim`` / ``vfs replay`` read it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io import command_outputs, notice, wrote
from ..validate import LOAD, MAX_LOAD, SPEED_THRESHOLD, options, plausible_options
from ..validate import bearing as plausible_bearing
from .main import add_accept_unusual

#: position in ``vfs --help``; the optional packages it needs and the extra providing them
ORDER = 50
REQUIRES = ("scipy", "matplotlib", "mcap", "tqdm")
EXTRA = "calibration"


def _add_log_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-truncated", action="store_true",
                   help="use a log without summary/footer (recorder killed) up to its last "
                   "complete chunk")
    p.add_argument("--no-compensation", action="store_true",
                   help="do not remove platen inertia and rig friction (rig_effects metadata)")
    p.add_argument("--empty-run", metavar="EMPTY.mcap", default=None,
                   help="characterise the rig's friction and platen inertia from a log of an "
                   "empty run and remove those (instead of the log's rig_effects)")
    p.add_argument("--smooth", type=float, default=0.01, metavar="S",
                   help="Savitzky-Golay window [s] for the measured velocity and W (and the "
                   "displacement unless fused) before re-simulation (0: off; default 0.01)")
    p.add_argument("--kinematics", choices=("auto", "fused", "smoothed"), default="auto",
                   help="displacement for re-simulation: 'fused' = integral of the measured "
                   "velocity levelled on the measured displacement over 0.2 s (least noise), "
                   "'smoothed' = Savitzky-Golay smoothed displacement; 'auto' (default) fuses "
                   "when the velocity is the derivative of the displacement")
    p.add_argument("--v-min", type=float, default=2e-3, metavar="V",
                   help="speed [m/s] above which a sample counts as sliding (default 0.002)")
    p.add_argument("--weight", type=float, default=None, metavar="N",
                   help="nominal vertical load [N] for k_init (default: the log's bearing "
                   "weight_N, else the median measured W)")
    from ..calibration.cycles import MAX_FIT_SAMPLES

    p.add_argument("--fit-samples", type=int, default=MAX_FIT_SAMPLES, metavar="N",
                   help="a log of more samples is fitted on whole cycles, every sample of each, "
                   "chosen to represent every kind of cycle, spread over the test, about N "
                   f"samples in all (default {MAX_FIT_SAMPLES}; 0: every sample; "
                   "docs/calibration.md, 'Long logs')")
    add_accept_unusual(p)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="fit the ring friction laws (Mokha or Coulomb) to a rig MCAP log",
        description="Fit mu_max per ring and mu_ratio/alpha (shared or per ring) of the Mokha law"
        " (seed Eq. 2.37), or a Coulomb mu per ring, to the measured horizontal force of a rig"
        " log by re-simulating the element along the measured displacement, velocity and"
        " vertical load. Writes a bearing file with a 'calibration' block. SI units.",
    )
    p.add_argument("log", metavar="LOG.mcap", help="rig log (docs/rig-log-format.md)")
    p.add_argument("--bearing", metavar="FILE_OR_PRESET", default=None,
                   help="bearing geometry and starting friction (default: the log's bearing)")
    p.add_argument("--out", required=True, metavar="calibrated.json",
                   help="calibrated bearing file to write")
    p.add_argument("--report", metavar="DIR", default=None,
                   help="also write the figures and HTML summary to DIR")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--shared", dest="shared", action="store_true", default=True,
                   help="one mu_ratio and alpha for all rings (default)")
    g.add_argument("--per-ring", dest="shared", action="store_false",
                   help="mu_ratio and alpha per ring")
    from ..calibration.model import calibration_laws

    p.add_argument("--law", choices=calibration_laws(), default="mokha",
                   help="friction law to fit (the registry's fittable laws, "
                   "bearing_model.FRICTION_LAWS; default mokha; ptv: mu_ref per ring and the "
                   "shared rate of the pressure-temperature-velocity law, the heat conductivity "
                   "too when the log's temperature channel rises, docs/calibration.md)")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="N parametric bootstrap refits for intervals that include the sensors' "
                   "noise (40 is a good choice, ~0.1 s each; default 0: Jacobian intervals only)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    _add_log_options(p)
    p.set_defaults(func=_calibrate)

    r = subparsers.add_parser(
        "report",
        help="figures (loops, mu(v), residuals, per-cycle friction) and an HTML summary of a log",
        description="Write PNG figures and index.html for a rig log: measured against predicted"
        " loops, mu(v) with the data, residuals against time, per-cycle friction. With"
        " --calibration the calibrated bearing is used as is; otherwise the log is calibrated"
        " first (Mokha, shared).",
    )
    r.add_argument("log", metavar="LOG.mcap")
    r.add_argument("--calibration", metavar="FILE", default=None,
                   help="calibrated bearing file from 'vfs calibrate'")
    r.add_argument("--bearing", metavar="FILE_OR_PRESET", default=None,
                   help="bearing to start the fit from when --calibration is not given "
                   "(default: the log's bearing)")
    r.add_argument("--out", required=True, metavar="DIR", help="output directory")
    _add_log_options(r)
    r.set_defaults(func=_report)


def _report_files() -> tuple[str, ...]:
    """The files ``--report DIR`` (and ``vfs report --out DIR``) writes into DIR."""
    from ..calibration.report import FIGURES

    return ("index.html", "calibrated.json", *FIGURES)


def _check(args: argparse.Namespace) -> None:
    """The options shared by calibrate and report, before anything is read."""
    options(args, {"smooth": {"ge": 0, "le": 10}, "v_min": {"gt": 0, "le": 10},
                   "weight": {"gt": 0, "le": MAX_LOAD},
                   "fit_samples": {"integer": True, "ge": 0, "le": 10**9},
                   "bootstrap": {"integer": True, "ge": 0, "le": 10_000},
                   "seed": {"integer": True, "ge": 0, "lt": 2**63}})
    plausible_options(args, {"weight": LOAD, "v_min": SPEED_THRESHOLD})


def _inputs(args: argparse.Namespace) -> dict[str, Any]:
    return {"LOG": args.log, "--bearing": args.bearing, "--empty-run": args.empty_run,
            "--calibration": getattr(args, "calibration", None)}


def _load(args: argparse.Namespace) -> tuple[Any, Any]:
    """The log (and the empty run) read, with a line each naming the version that wrote it
    (held back until the command has succeeded), and the log's :class:`Record`."""
    from ..calibration import read_calibration_log
    from ..io.rig_log import EVENT_TOPIC, MEASUREMENT_TOPIC, SETPOINT_TOPIC

    def read_rig_log(path: str, allow_truncated: bool) -> Any:
        """The log streamed: the measurements, the setpoints (cycle numbers) and the events,
        and of the measurements' other fields the temperature (--law ptv); not the twin's
        predictions (docs/calibration.md, 'Long logs')."""
        return read_calibration_log(path, allow_truncated=allow_truncated,
                                    topics=(MEASUREMENT_TOPIC, SETPOINT_TOPIC, EVENT_TOPIC),
                                    fields=("temperature",))

    log = read_rig_log(args.log, allow_truncated=args.allow_truncated)
    log.check_sliding()
    notice(f"{args.log}: {log.written_by()}", args.quiet)
    if args.empty_run is not None:
        from ..calibration import estimate_rig_effects

        empty = read_rig_log(args.empty_run, allow_truncated=args.allow_truncated)
        empty.check_sliding()
        notice(f"{args.empty_run}: {empty.written_by()}", args.quiet)
        log.rig_effects, stats = estimate_rig_effects(empty)
        source: dict[str, Any] = {"empty_run": str(Path(args.empty_run).resolve()), **stats,
                                  "skipped_messages": empty.skipped}
        log.metadata["rig_effects_source"] = source
    rec = log.to_record(compensate=not args.no_compensation)
    if args.weight is not None:
        rec.weight = args.weight
    return log, rec


def _say_skipped(args: argparse.Namespace, log: Any) -> None:
    """A warning line on stderr for the messages the reader skipped in the log and the empty
    run (not matching their topic's schema), once the command has succeeded (an error stays the
    one line); the calibration block and the report keep the counts."""
    from ..io.rig_log import skipped_text

    empty = log.metadata.get("rig_effects_source", {}).get("skipped_messages")
    for path, skipped in ((args.log, log.skipped), (args.empty_run, empty)):
        if skipped:
            print(f"warning: {path}: {skipped_text(skipped)}", file=sys.stderr)


def _fuse(args: argparse.Namespace) -> bool | None:
    return {"auto": None, "fused": True, "smoothed": False}[args.kinematics]


def _start_spec(args: argparse.Namespace, log: Any) -> Any:
    from ..spec import BearingSpec, load_bearing

    if args.bearing is not None:
        spec = load_bearing(args.bearing)
        plausible_bearing(spec, f"--bearing {args.bearing}", accept=args.accept_unusual)
        return spec
    if log.bearing is None:
        raise InputError(f"{args.log}: the log has no 'bearing' metadata; give --bearing "
                         "FILE_OR_PRESET", field="--bearing")
    d = {k: v for k, v in log.bearing.items() if k != "calibration"}
    return BearingSpec.from_dict(d)


def _calibration_block(res: Any, args: argparse.Namespace, log: Any, rec: Any) -> dict[str, Any]:
    block = res.to_dict()
    block["source"] = {"log": str(Path(args.log).resolve()), "truncated": log.truncated,
                       "n_measurements": log.n,
                       "protocol": (log.metadata.get("protocol") or {}).get("name"),
                       "compensation": rec.meta.get("compensation"),
                       "smooth_s": args.smooth, "kinematics": args.kinematics,
                       "weight_N": rec.nominal_weight,
                       "skipped_messages": log.skipped,
                       # the vfs-twin version that wrote the log (None: an older log)
                       "log_written_by": (log.metadata.get("vfs_rig_log") or {}).get(
                           "producer_version")}
    if "rig_effects_source" in log.metadata:
        block["source"]["rig_effects_source"] = log.metadata["rig_effects_source"]
    return block


def _calibrate(args: argparse.Namespace) -> int:
    _check(args)
    with command_outputs(_inputs(args), {"--out": args.out},
                         {"--report": (args.report, _report_files())}):
        return _calibrate_run(args)


def _calibrate_run(args: argparse.Namespace) -> int:
    from .. import calibration as cal
    from ..io import atomic_write
    from ..spec import BearingSpec

    log, rec = _load(args)
    start = _start_spec(args, log)
    res: Any
    from ..friction import FRICTION_LAWS, PTV

    ptv = issubclass(FRICTION_LAWS[args.law], PTV)
    if ptv:
        from ..calibration.ptv import fit_ptv

        if args.bootstrap:
            raise InputError("--bootstrap is not available with --law ptv", field="--bootstrap")
        res = fit_ptv(rec, start, temperature=log.extra.get("temperature"), v_min=args.v_min,
                      smooth_s=args.smooth, fuse=_fuse(args))
    else:
        res = cal.fit(rec, start, law=args.law, shared=args.shared, v_min=args.v_min,
                      smooth_s=args.smooth, fuse=_fuse(args), bootstrap=args.bootstrap,
                      bootstrap_seed=args.seed, progress=True, max_samples=args.fit_samples)
    block = _calibration_block(res, args, log, rec)
    d = res.spec.to_dict()
    d["calibration"] = block
    base = str(start.meta.get("name", "bearing"))
    d["name"] = base if base.endswith("-calibrated") else f"{base}-calibrated"
    d["description"] = (f"{base} calibrated ({args.law}, "
                        f"{'shared' if args.shared else 'per-ring'}) from {Path(args.log).name}")
    BearingSpec.from_dict(d)  # the file must load back
    with atomic_write(args.out) as fh:
        json.dump(d, fh, indent=2, allow_nan=False)
        fh.write("\n")
    print(res.summary())
    if not args.bootstrap and not ptv:
        print("  (intervals from the Jacobian only, too narrow for mu_ratio and alpha; "
              "--bootstrap 40 includes the sensors' noise: docs/calibration.md)")
    wrote(args.out, "calibrated bearing file with a 'calibration' block", args.quiet)
    if args.report:
        from ..calibration.report import write_report

        index = write_report(rec, res.spec.replace(meta={**res.spec.meta, "calibration": block}),
                             args.report, log=log, result=res, smooth_s=args.smooth,
                             fuse=_fuse(args), max_samples=args.fit_samples)
        _wrote_report(index, args.quiet)
    if not res.success:
        print("warning: the optimiser did not converge", file=sys.stderr)
    _say_skipped(args, log)
    return 0


def _report(args: argparse.Namespace) -> int:
    _check(args)
    with command_outputs(_inputs(args), {}, {"--out": (args.out, _report_files())}):
        return _report_run(args)


def _report_run(args: argparse.Namespace) -> int:
    from .. import calibration as cal
    from ..calibration.report import write_report
    from ..spec import load_bearing

    log, rec = _load(args)
    result = None
    if args.calibration is not None:
        spec = load_bearing(args.calibration)
    else:
        start = _start_spec(args, log)
        result = cal.fit(rec, start, v_min=args.v_min, smooth_s=args.smooth, fuse=_fuse(args),
                         max_samples=args.fit_samples)
        block = _calibration_block(result, args, log, rec)
        spec = result.spec.replace(meta={**result.spec.meta, "calibration": block})
    index = write_report(rec, spec, args.out, log=log, result=result, smooth_s=args.smooth,
                         fuse=_fuse(args), max_samples=args.fit_samples)
    _wrote_report(index, args.quiet)
    _say_skipped(args, log)
    return 0


def _wrote_report(index: Path, quiet: bool) -> None:
    from ..calibration.report import FIGURES

    wrote(index, "calibration report page", quiet)
    for name, what in FIGURES.items():
        wrote(index.parent / name, what, quiet)
    wrote(index.parent / "calibrated.json", "the bearing the report shows", quiet)
