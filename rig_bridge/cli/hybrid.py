"""``vfs hybrid``: a hybrid test (docs/hybrid.md), the building numerical and one bearing on the
rig over CAN, the twin in the loop; ``--rehearse`` runs it against the simulated rig's physics
in this process instead (no bus). SI units. Exit status 0 when the record was run to its end, 1
after a safety stop (divergence, trip, watchdog, the rig's own underrun stop, E-stop), 2 for a
user error (nothing sent)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from bearing_model.cli.main import add_accept_unusual
from bearing_model.io.plots import PLOT_SUFFIXES
from bearing_model.io.rig_codes import EndReason

from .rig import bus_args, open_cli_bus, pin_cli_cpus, report_run

#: place in ``vfs --help`` (after the rig commands)
ORDER = 41
REQUIRES = ("can", "cantools", "mcap")
EXTRA = "rig"

#: the --structure suffixes of the structures of vfs cosim (not the stick JSON)
EXTERNAL = (".fmu", ".ssp", ".ssd", ".py")

#: The summary lines printed on stdout (all of it goes to ``--summary-json``).
SUMMARY_KEYS = (
    "end_reason", "structure", "reference", "compensation", "time_scale", "hybrid_steps",
    "hybrid_n_steps",
    "reference_peak_m", "peak_applied_m", "peak_error", "rms_over_peak_applied",
    "rms_over_peak_target", "energy_error", "tracking_energy_error", "balance_residual",
    "twin_rms_over_peak", "divergence_max_N", "divergence_N", "tracking_delay_ms",
    "rtt_p50_s", "rtt_p99_s", "latency_p99_s", "underruns", "seq_gaps", "stream_margin_ms",
    "deadline_misses", "h_s", "h_max_s", "cpu_fraction", "deadline_note",
)


def _progress(st: dict[str, Any]) -> None:
    frac = st["seq"] / max(1, st["n_steps"])
    print(f"\r{100 * frac:5.1f} % {st['mode']:<12} ux {st['ux']:+.4f} m  Fx meas"
          f" {st['Fx'] / 1e3:+9.2f} kN  underruns {st['underruns']} gaps {st['seq_gaps']}  ",
          end="", file=sys.stderr, flush=True)


def plausible_inputs(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    """The structure, the ground motion and the model bearing of a hybrid test, each read once
    and checked against the plausible ranges of bearing_model.validate (unit slips: masses in
    t, stiffnesses in kN/m, an OpenSees model's isolator loads in kN, a record in g or gal, a
    bearing in mm), as the specimen of a rehearsal; ``--accept-unusual`` runs them anyway. The
    rig's own limits stay in force."""
    from bearing_model import load_bearing, validate
    from bearing_model.analysis.groundmotion import load_ground_motion
    from bearing_model.analysis.structure import load_structure

    from ..hybrid.structures import OpenSeesStructure

    accept = args.accept_unusual
    spec = load_bearing(args.bearing)
    validate.bearing(spec, f"--bearing {args.bearing}", accept=accept)
    structure: Any = args.structure
    suffix = Path(args.structure).suffix.lower()
    if suffix == ".py":  # an OpenSees model: its isolators' loads, as vfs cosim --opensees's
        structure = OpenSeesStructure(args.structure, spec)
        validate.isolators(structure.isolators, structure.model_weight,
                           f"--structure {args.structure}", bearing_source=args.bearing,
                           accept=accept)
    elif suffix not in EXTERNAL:  # the stick JSON (an FMU or SSP is its own tool's)
        structure = load_structure(args.structure)
        validate.structure(structure, f"--structure {args.structure}", accept=accept)
    if args.specimen:
        validate.bearing(load_bearing(args.specimen), f"--specimen {args.specimen}",
                         accept=accept)
    gm = load_ground_motion(args.ground_motion)
    checked = gm.scaled(args.scale) if args.scale != 1.0 else gm
    validate.ground_motion(checked, f"--ground-motion {args.ground_motion}", accept=accept,
                           scale=args.scale, components=("ag_x",))
    return structure, gm, spec


def cmd_hybrid(args: argparse.Namespace) -> int:
    from ..checks import check_friction_drift, check_hybrid_options, hybrid_paths
    from ..errors import RigError
    from ..hybrid.bridge import (
        HybridOptions,
        HybridSource,
        hybrid_bridge,
        hybrid_options,
        prepare,
        rehearse,
    )
    from ..rig import load_rig

    hybrid_paths(args)  # no output over an input or another output, before anything runs
    check_friction_drift(args.friction_drift)  # a rehearsal's; refused in any run
    if args.rehearse and args.log:
        raise RigError("--log: a rehearsal writes no rig log (use --summary-json)")
    opt = HybridOptions(rate=args.rate, time_scale=args.time_scale,
                        compensation=args.compensation, look_ahead_s=args.look_ahead,
                        lead_s=args.lead, divergence_N=args.divergence,
                        duration_s=args.duration, scale=args.scale,
                        actuator_inverse=args.actuator_inverse, estimator_s=args.estimator)
    rig = load_rig(args.rig)
    check_hybrid_options(opt, rig.limits)  # the settings first (--scale before the record's peak)
    params: dict[str, str] = {}
    for item in args.set:
        name, eq, value = item.partition("=")
        if not eq or not name:
            raise RigError(f"--set {item}: use NAME=VALUE (a parameter of the structure FMU)")
        params[name] = value
    structure, ground_motion, spec = plausible_inputs(args)
    setup = prepare(structure, ground_motion, spec, opt, rig, params, args.bearing_fmu)
    # the bridge's settings are checked in a rehearsal too (which has no bus to use them on)
    bo = hybrid_options(setup, rig, {"watchdog_s": args.watchdog,
                                     "trip_force_N": args.trip_force,
                                     "realtime": not args.no_realtime, "fd": args.fd,
                                     "wait_for_rig_s": args.wait_for_rig})
    core: Any = None
    if args.rehearse:
        core = rehearse(setup, rig, args.specimen, friction_drift=args.friction_drift)
        summary: dict[str, Any] = {"end_reason": EndReason.DIVERGED if core.diverged()
                                   else EndReason.COMPLETED,
                                   **core.summary()}
    else:
        pin_cli_cpus(args)
        bus = open_cli_bus(args)
        try:
            br = hybrid_bridge(bus, setup, rig, bo, args.log, None if args.quiet else _progress,
                               {"interface": args.interface or "", "channel": args.channel or ""})
            signal.signal(signal.SIGINT, lambda *_: br.estop() if br.stop_requested
                          else br.request_stop())
            signal.signal(signal.SIGTERM, lambda *_: br.request_stop())
            summary = br.run()
            if isinstance(br.source, HybridSource):
                core = br.source.core
        finally:
            bus.shutdown()
        if not args.quiet:
            print(file=sys.stderr)
    if args.plot and core is not None:
        from bearing_model.io import wrote
        from bearing_model.io.plots import plot_hybrid

        plot_hybrid(core.history(), args.plot, f"hybrid test: {setup.record}, "
                    f"{args.compensation} compensation{' (rehearsal)' if args.rehearse else ''}")
        wrote(args.plot, "figure: bearing loop, displacement, force, tracking error",
              args.quiet)
    return report_run(args, summary, [k for k in SUMMARY_KEYS if k in summary],
                      f"{summary.get('hybrid_steps', 0)} hybrid steps", "hybrid test summary")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "hybrid", help="hybrid test: the building numerical, the bearing on the rig",
        description="Hybrid test (docs/hybrid.md): the structure of --structure (the stick model"
        " of vfs analyze, a structure FMU or SSP system, an openseespy model file) on its"
        " bearings, one of them the specimen on the rig, the others twins; the structure steps"
        " explicitly at the rig's rate, real time by default, and sends each command from the"
        " last measurement. SI units.")
    p.add_argument("--structure", required=True, help="stick-model JSON (as vfs analyze), a"
                   " structure FMU (.fmu) or SSP system (.ssp, .ssd) as vfs cosim's, or an"
                   " openseespy model file (.py) as vfs cosim --opensees's")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter of the structure FMU (repeatable)")
    p.add_argument("--bearing-fmu", metavar="FMU", help="the native VFS bearing FMU the reference"
                   " co-simulation of a structure FMU bakes --bearing into (default"
                   " dist/native/fmi2/VFSBearing.fmu of vfs fmu build)")
    p.add_argument("--ground-motion", required=True, metavar="FILE", help="CSV or .AT2 record"
                   " (x component)")
    p.add_argument("--bearing", required=True, help="model bearing (file or preset): the twin")
    p.add_argument("--log", help="MCAP log to write (rig log plus /hybrid/state)")
    bus_args(p)
    p.add_argument("--time-scale", type=float, default=1.0, metavar="L",
                   help="rig time / record time (1 = real time; > 1 pseudo-dynamic)")
    p.add_argument("--compensation", choices=("none", "polynomial", "model"), default="model",
                   help="actuator delay compensation (default model: cubic extrapolation of the"
                        " command and the twin's force correction)")
    p.add_argument("--actuator-inverse", action="store_true",
                   help="also invert the rig description's actuator model in the command")
    p.add_argument("--estimator", type=float, default=0.02, metavar="S",
                   help="the twin's platen estimate: the rig's actuator model corrected by the"
                        " measurement through a filter of S [s] (0: the raw measurement)")
    p.add_argument("--look-ahead", type=float, metavar="S",
                   help="stream the commands this far ahead [s] (default one sample)")
    p.add_argument("--lead", type=float, default=0.0, metavar="S",
                   help="extrapolate the command this much further [s] (actuator lag)")
    p.add_argument("--divergence", type=float, metavar="N",
                   help="controlled stop when |measured - twin| averages more than this [N]"
                        " (default half of mu_high W)")
    p.add_argument("--duration", type=float, metavar="S", help="run only the first S s of the"
                   " record")
    p.add_argument("--scale", type=float, default=1.0, help="ground-motion scale factor")
    p.add_argument("--watchdog", type=float, help="watchdog [s] (default from the rig)")
    p.add_argument("--trip-force", type=float, help="force trip [N] (default from the rig)")
    p.add_argument("--wait-for-rig", type=float, default=10.0,
                   help="wait this long for the rig's heartbeat [s]")
    p.add_argument("--no-realtime", action="store_true",
                   help="no SCHED_FIFO for the control thread (default: requested, as a one-sample"
                        " stream needs each measurement answered within one period)")
    p.add_argument("--summary-json", help="also write the summary to this JSON file")
    p.add_argument("--plot", metavar="FILE", help="also draw the bearing's loop, the isolator "
                   "displacement (wanted, command, measured, the analysis), the forces and the "
                   f"tracking error into FILE ({PLOT_SUFFIXES})")
    p.add_argument("--quiet", action="store_true", help="no progress, no 'wrote' lines")
    add_accept_unusual(p)
    r = p.add_argument_group("rehearsal (no bus)")
    r.add_argument("--rehearse", action="store_true",
                   help="run the test against the simulated rig's physics in this process"
                        " (lockstep, faster than real time): what the real test should show")
    r.add_argument("--specimen", help="true bearing of the rehearsal (default: the model)")
    r.add_argument("--friction-drift", type=float, default=0.0,
                   help="friction drift of the rehearsal's specimen per cycle")
    p.set_defaults(func=cmd_hybrid)
