"""``vfs rig-sim`` (simulated bearing tester) and ``vfs replay`` (stream a protocol, live twin,
MCAP log). See docs/rig.md.

Bus settings: ``--interface``, ``--channel``, ``--bitrate`` (else ``VFS_CAN_*`` / python-can's
``CAN_*`` environment variables or its config file); ``--bus-arg KEY=VALUE`` passes further
python-can arguments (e.g. ``port=43113`` for udp_multicast). Without any interface the commands
say so in one line, naming the choices. ``vfs replay --simulated`` needs no bus: the simulated
rig and the bridge in one process (python-can's virtual bus).

The commands say on stderr what they wrote, ``wrote PATH (what)``; ``--quiet`` silences that
(and the progress line).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from bearing_model.cli.main import add_accept_unusual
from bearing_model.validate import LOAD, plausible_options

from ..checks import DEFAULT_MAX_LOSS
from ..errors import RigError

#: place of the rig commands in ``vfs --help`` (bearing_model.cli orders commands by ORDER)
ORDER = 40
#: what the rig commands need (``vfs`` names the extra when one is missing)
REQUIRES = ("can", "cantools", "mcap")
EXTRA = "rig"

if TYPE_CHECKING:
    import can


def bus_args(p: argparse.ArgumentParser) -> None:
    """The bus, rig and timing options of every rig command (`vfs rig-sim`, `replay`, `hybrid`)."""
    g = p.add_argument_group("CAN bus (python-can)")
    g.add_argument("--interface", help="python-can interface (socketcan, pcan, vector, virtual,"
                   " udp_multicast, ...); default from VFS_CAN_INTERFACE / python-can config")
    g.add_argument("--channel", help="channel (can0, PCAN_USBBUS1, 239.x.y.z, ...)")
    g.add_argument("--bitrate", type=int, help="bit rate [bit/s] (default 1000000 on real buses)")
    g.add_argument("--data-bitrate", type=int, help="CAN FD data-phase bit rate [bit/s]")
    g.add_argument("--fd", action="store_true", help="use the CAN FD variant (rig_fd.dbc)")
    g.add_argument("--bus-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="extra python-can argument (int/float/bool parsed), repeatable")
    g.add_argument("--rig", default="eucentre-sim", help="rig description file or preset"
                   " (eucentre-sim, ideal)")
    g.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] (default 1000)")
    g.add_argument("--realtime", action="store_true",
                   help="run the control thread with SCHED_FIFO priority (Linux, needs privilege)")
    g.add_argument("--cpu", type=_cpus, metavar="LIST",
                   help="pin the process to these CPUs, e.g. 0 or 2,3 (Linux); keeping the bridge "
                        "and the rig on different cores cuts deadline misses")


def _extra(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for it in items:
        if "=" not in it:
            raise RigError(f"--bus-arg: expected KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        val: Any = v
        for conv in (int, float):
            try:
                val = conv(v)
                break
            except ValueError:
                pass
        if v.lower() in ("true", "false"):
            val = v.lower() == "true"
        out[k] = val
    return out


_TRY_SIMULATED = "without hardware: vfs replay --simulated (the rig and the bridge in one process)"


def open_cli_bus(args: argparse.Namespace) -> can.BusABC:
    """The bus of the command line's options (one line naming the choices when none is set)."""
    from ..checks import check_bitrates
    from ..link.transport import bus_config, configured_interface, no_interface_message, open_bus
    from ..watch.terminal import guard_peer_logs

    guard_peer_logs()  # what the bus's peer sends reaches the terminal escaped, rate-limited
    check_bitrates(args.bitrate, args.data_bitrate)
    bitrate = args.bitrate or (1_000_000 if args.interface not in (None, "virtual",
                                                                  "udp_multicast") else None)
    extra = _extra(args.bus_arg)
    cfg = bus_config(args.interface, args.channel, bitrate, args.fd, args.data_bitrate, **extra)
    if configured_interface(cfg) is None:
        raise RigError(no_interface_message(_TRY_SIMULATED))
    return open_bus(args.interface, args.channel, bitrate, fd=args.fd,
                    data_bitrate=args.data_bitrate, **extra)


def _wrote(path: str, what: str, quiet: bool) -> None:
    """``wrote PATH (what)`` on stderr, the wording of every ``vfs`` command; nothing when
    ``quiet``."""
    if not quiet:
        print(f"wrote {path} ({what})", file=sys.stderr, flush=True)


def _cpus(s: str) -> set[int]:
    try:
        cpus = {int(x) for x in s.split(",") if x.strip()}
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected CPU numbers like 0 or 2,3, got {s!r}") from None
    if not cpus or min(cpus) < 0:
        raise argparse.ArgumentTypeError(f"expected CPU numbers like 0 or 2,3, got {s!r}")
    return cpus


def pin_cli_cpus(args: argparse.Namespace) -> None:
    """Apply ``--cpu`` (a RigError names the option when the CPUs are not available)."""
    if args.cpu is None:
        return
    from ..realtime import pin_cpus

    why = pin_cpus(args.cpu)
    if why:
        raise RigError(f"--cpu {sorted(args.cpu)}: cannot pin the process ({why})")


def _silence(s: str) -> tuple[float, float]:
    try:
        a, d = s.split(":")
        return float(a), float(d)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:DURATION in s, got {s!r}") from None


def _plausible_specimen(args: argparse.Namespace, option: str, source: Any) -> None:
    """A specimen bearing (``--specimen``; ``none``, an empty run, has none) against the
    plausible ranges of bearing_model.validate, unless ``--accept-unusual``."""
    from bearing_model import load_bearing
    from bearing_model.validate import bearing as plausible_bearing

    from ..sim.simulator import EMPTY

    if source is None or (isinstance(source, str) and source.lower() in EMPTY):
        return
    plausible_bearing(load_bearing(source), f"{option} {source}", accept=args.accept_unusual)


def _plausible_protocol(args: argparse.Namespace, proto: Any, spec: Any) -> str | None:
    """The model bearing, the specimen of a simulated rig, and the protocol's vertical load and
    displacements (bearing_model.validate.history: a load in kN, displacements in mm, the pad
    taken off the rings) against the plausible ranges; ``--accept-unusual`` runs them anyway
    (the pad wholly off the rings never, nor anything beyond the rig's limits). Returns the
    warning of a partly uncovered pad, else None."""
    from bearing_model.validate import bearing as plausible_bearing
    from bearing_model.validate import history

    accept = args.accept_unusual
    plausible_bearing(spec, f"--bearing {args.bearing}", accept=accept)
    if args.simulated:
        _plausible_specimen(args, "--specimen", args.specimen)
    uy = proto.uy if proto.uy.any() else None
    return history(proto.t, proto.ux, uy, proto.W, spec, f"--protocol {args.protocol}",
                   accept=accept)


def cmd_rig_sim(args: argparse.Namespace) -> int:
    from ..checks import check_sim_options
    from ..sim.simulator import RigSimulator, SimOptions

    opt = SimOptions(rate=args.rate, fd=args.fd, weight=args.weight,
                     friction_drift=args.friction_drift, frame_loss=args.frame_loss,
                     silence=list(args.silence), malformed_every=args.malformed_every,
                     idle_timeout=args.idle_timeout, exit_on_stop=not args.keep_running,
                     seed=args.seed, realtime=args.realtime, servo_substeps=args.servo_substeps)
    check_sim_options(opt)  # every option checked before the bus is opened (rig_bridge.checks)
    _plausible_specimen(args, "--specimen", args.specimen)
    plausible_options(args, {"weight": LOAD})
    pin_cli_cpus(args)
    bus = open_cli_bus(args)
    try:
        sim = RigSimulator(bus, args.specimen, args.rig, opt)
        if not args.quiet:
            print(f"vfs rig-sim: specimen {args.specimen}, rig {sim.rig.name}, waiting for RUN"
                  f" on {args.interface}:{args.channel}", file=sys.stderr, flush=True)
        signal.signal(signal.SIGTERM, lambda *_: sim._stop.set())
        try:
            stats = sim.run()
        except KeyboardInterrupt:
            stats = sim.stats
            stats["exit_reason"] = "interrupted"
    finally:
        bus.shutdown()
    if not args.quiet:
        print("vfs rig-sim: " + ", ".join(f"{k} {v}" for k, v in stats.items()),
              file=sys.stderr)
    return 0


def _progress_line(st: dict[str, Any]) -> None:
    frac = st["seq"] / max(1, st["n_steps"])
    print(f"\r{100 * frac:5.1f} % cycle {st['cycle']}/{st['n_cycles']} {st['mode']:<12}"
          f" ux {st['ux']:+.4f} m  Fx meas {st['Fx'] / 1e3:+9.2f} kN"
          f" pred {st['Fx_pred'] / 1e3:+9.2f} kN  margin {st['margin_ms']:4.0f} ms"
          f" underruns {st['underruns']} gaps {st['seq_gaps']}  ", end="", file=sys.stderr,
          flush=True)


def cmd_replay(args: argparse.Namespace) -> int:
    from bearing_model import load_bearing

    from ..api import IN_PROCESS_LOOK_AHEAD_S
    from ..checks import check_bridge_options, check_load, check_log_path, check_rate, replay_paths
    from ..playback.bridge import BridgeOptions
    from ..rig import load_rig
    from ..schedules import check_limits, load_protocol

    check_rate(args.rate)  # the options first: a protocol is sampled at --rate
    if args.W is not None:
        check_load(args.W)
    proto = load_protocol(args.protocol, args.rate)
    if args.W is not None:
        proto.W[:] = args.W
    spec = load_bearing(args.bearing)
    plausible_options(args, {"W": LOAD})
    warning = _plausible_protocol(args, proto, spec)
    rig = load_rig(args.rig)
    check_limits(proto, rig.limits, spec, rig.effects)  # before the bus is even opened
    watchdog = args.watchdog if args.watchdog is not None or not args.simulated else 1.0
    opt = BridgeOptions(rate=args.rate, fd=args.fd, watchdog_s=watchdog,
                        trip_force_N=args.trip_force, trip_displacement_m=args.trip_displacement,
                        chunk_size=args.chunk_size, wait_for_rig_s=args.wait_for_rig,
                        realtime=args.realtime, max_late_s=args.max_late, spin_s=args.spin,
                        look_ahead_s=args.look_ahead if args.look_ahead is not None else
                        (IN_PROCESS_LOOK_AHEAD_S if args.simulated else 0.05),
                        max_loss=args.max_loss, overwrite_log=args.overwrite)
    check_bridge_options(opt, rig.limits, rig.controller.capacity)  # safety: never disabled
    replay_paths(args, proto)  # the log and the summary: never an input, an earlier log
    check_log_path(args.log, args.overwrite)
    if args.clock != "real" and not args.simulated:
        raise RigError(f"--clock {args.clock}: only with --simulated (a rig in another process"
                       " keeps real time)")
    if args.simulated:
        from ..checks import check_sim_options
        from ..sim.simulator import SimOptions

        check_sim_options(SimOptions(rate=args.rate, friction_drift=args.friction_drift))
    if warning:
        print(f"vfs replay: {warning}", file=sys.stderr)
    if args.check_only:
        print(f"vfs replay: protocol '{proto.name}' ({proto.n_steps} steps, {proto.duration:.2f}"
              " s) is within the rig limits")
        return 0
    pin_cli_cpus(args)
    progress = None if args.quiet else _progress_line
    live = _live_server(args)
    try:
        return _replay(args, proto, spec, rig, opt, progress, live)
    finally:
        if live is not None:
            live.close(linger_s=args.live_linger)


def _live_server(args: argparse.Namespace) -> Any:
    """``--live``: the run's Foxglove WebSocket server (started before anything is sent, so a
    port in use ends the command before the run); None without ``--live``."""
    if not args.live:
        return None
    from ..watch.live import LiveServer, is_loopback

    live = LiveServer(args.live_host, args.live_port, args.live_rate)
    if not args.quiet:
        print(f"live: {live.url} (Foxglove: Open connection, layout docs/foxglove/rig-test.json;"
              f" browser: vfs view --live {live.url})", file=sys.stderr, flush=True)
    if not is_loopback(args.live_host):
        print(f"warning: the live stream on {args.live_host} has no authentication: anyone who"
              " can reach that address can watch the run", file=sys.stderr, flush=True)
    return live


def _replay(args: argparse.Namespace, proto: Any, spec: Any, rig: Any, opt: Any,
            progress: Any, live: Any) -> int:

    from ..playback.bridge import Bridge

    def hook(br: Bridge) -> None:
        def on_sigint(*_: Any) -> None:
            if br.stop_requested:
                br.estop()
            else:
                br.request_stop()

        signal.signal(signal.SIGINT, on_sigint)
        signal.signal(signal.SIGTERM, lambda *_: br.request_stop())

    if args.simulated:
        from ..api import run_simulated
        from ..clock import VirtualClock

        summary = run_simulated(proto, spec, args.specimen or None, rig=rig, log=args.log,
                                rate=args.rate, fd=args.fd,
                                sim_options={"friction_drift": args.friction_drift},
                                bridge_options=opt, progress=progress, setup=hook, live=live,
                                clock=VirtualClock() if args.clock == "virtual" else None)
    else:
        bus = open_cli_bus(args)
        try:
            br = Bridge(bus, proto, spec, rig, opt, args.log, progress,
                        {"interface": args.interface or "", "channel": args.channel or ""},
                        live=live)
            hook(br)
            summary = br.run()
        finally:
            bus.shutdown()
    if not args.quiet:
        print(file=sys.stderr)
    keys = ("end_reason", "n_setpoints", "n_measurements", "seq_gaps", "underruns",
            "stream_margin_ms", "look_ahead_s", "deadline_misses", "deadline_miss_rate",
            "malformed_frames", "can_errors", "rms_over_peak", "rtt_p50_s", "rtt_p99_s",
            "latency_p50_s", "latency_p99_s", "cpu_fraction", "log_messages", "deadline_note")
    return report_run(args, summary, keys, f"{summary['n_setpoints']} setpoints", "run summary")


def report_run(args: argparse.Namespace, summary: dict[str, Any], keys: Sequence[str],
               log_what: str, summary_what: str) -> int:
    """A finished run's summary ``keys`` on stdout, the ``--summary-json`` file, the 'wrote'
    lines of it and of the log (``log_what`` after the measurement count); the exit status:
    0 when the run completed, else 1 (shared by replay and hybrid)."""
    from bearing_model.io import atomic_write

    for k in keys:
        v = summary.get(k)
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    if args.log:
        _wrote(args.log, f"rig log, MCAP: {summary['n_measurements']} measurements,"
               f" {log_what}", args.quiet)
    if args.summary_json:
        with atomic_write(args.summary_json) as fh:
            json.dump(summary, fh, indent=1, default=str)
        _wrote(args.summary_json, f"{summary_what}, JSON", args.quiet)
    return 0 if summary["end_reason"] == "completed" else 1


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("rig-sim", help="simulated bearing tester on a CAN bus",
                              description="Simulated bearing tester: answers setpoints with"
                              " measurements of a simulated specimen (SI units).")
    p.add_argument("--specimen", required=True, help="bearing file or preset (true properties);"
                   " 'none' = empty run (the rig's own effects only)")
    bus_args(p)
    p.add_argument("--weight", type=float, help="nominal vertical load [N] (default: first W"
                   " setpoint)")
    p.add_argument("--friction-drift", type=float, default=0.0,
                   help="fraction per cycle by which ring frictions approach their mean"
                   " (cycle = sliding path of 4 x peak displacement)")
    p.add_argument("--frame-loss", type=float, default=0.0, help="frame loss probability")
    p.add_argument("--silence", type=_silence, action="append", default=[],
                   metavar="START:DUR", help="bus silence window [s after the first setpoint]")
    p.add_argument("--malformed-every", type=int, default=0,
                   help="send two malformed frames every N setpoints (fault injection)")
    p.add_argument("--idle-timeout", type=float, default=10.0,
                   help="exit when the bus has been silent this long [s]")
    p.add_argument("--keep-running", action="store_true", help="do not exit on a STOP command")
    p.add_argument("--seed", type=int, default=1, help="noise/loss random seed")
    p.add_argument("--servo-substeps", type=int, default=1, metavar="N",
                   help="servo steps per control period (the physics' internal rate)")
    p.add_argument("--quiet", action="store_true", help="nothing on stderr")
    add_accept_unusual(p)
    p.set_defaults(func=cmd_rig_sim)

    q = subparsers.add_parser("replay", help="replay a test protocol on a rig with a live twin",
                              description="Stream a displacement protocol to a bearing tester"
                              " over CAN, run the bearing model on the measurements in lockstep"
                              " and log everything to MCAP (docs/rig-log-format.md).")
    q.add_argument("--protocol", required=True, help="protocol file (.json/.toml/.csv) or preset")
    q.add_argument("--bearing", required=True, help="model bearing file or preset")
    q.add_argument("--log", help="MCAP log file to write")
    bus_args(q)
    q.add_argument("--W", type=float, help="override the protocol's vertical load [N]")
    q.add_argument("--watchdog", type=float, help="watchdog time [s] (default from the rig)")
    q.add_argument("--max-late", type=float, help="controlled stop when a tick is this late [s]"
                   " (default: catch up; recommended on a real rig)")
    q.add_argument("--look-ahead", type=float, metavar="S",
                   help="stream setpoints this far [s] ahead of the rig's clock (default 0.05,"
                        " 0.2 with --simulated; a PC stall shorter than this never reaches the"
                        " actuator)")
    q.add_argument("--spin", type=float, default=0.0, metavar="S",
                   help="busy-wait this long [s] before each wake-up instead of sleeping (more"
                        " CPU; default 0: the look-ahead absorbs the OS wake-up latency)")
    q.add_argument("--trip-force", type=float, help="force trip [N] (default from the rig)")
    q.add_argument("--trip-displacement", type=float, help="displacement trip [m]")
    q.add_argument("--wait-for-rig", type=float, default=10.0,
                   help="wait this long for the rig's heartbeat before starting [s]")
    q.add_argument("--chunk-size", type=int, default=32 * 1024, help="MCAP chunk size [bytes]")
    q.add_argument("--check-only", action="store_true", help="only check against the limits")
    q.add_argument("--max-loss", type=float, default=DEFAULT_MAX_LOSS, metavar="FRACTION",
                   help="a run that loses a larger fraction of its measurements ends"
                        f" 'measurement_loss', exit 1 (default {DEFAULT_MAX_LOSS:g})")
    q.add_argument("--overwrite", action="store_true",
                   help="replace an existing --log (else refused; an input never is)")
    q.add_argument("--summary-json", help="also write the summary to this JSON file")
    add_accept_unusual(q)
    q.add_argument("--quiet", action="store_true",
                   help="no progress line, no 'wrote ...' lines on stderr")
    lv = q.add_argument_group("watch the run live (Foxglove WebSocket protocol; docs/rig.md)")
    lv.add_argument("--live", action="store_true",
                    help="serve the run's channels for Foxglove and vfs view --live")
    lv.add_argument("--live-host", default="127.0.0.1", metavar="H",
                    help="address to serve on (default 127.0.0.1; another address lets anyone"
                         " on that network watch, without authentication)")
    lv.add_argument("--live-port", type=int, default=8765, metavar="P",
                    help="port (default 8765; 0 = any free port)")
    lv.add_argument("--live-rate", type=float, default=100.0, metavar="HZ",
                    help="live messages per second per topic (default 100; the log keeps every"
                         " tick)")
    lv.add_argument("--live-linger", type=float, default=1.0, metavar="S",
                    help="keep serving this long after the run [s] (default 1)")
    sim = q.add_argument_group("one process, no hardware (--simulated)")
    sim.add_argument("--simulated", action="store_true",
                     help="run the simulated rig in this process (python-can's virtual bus) and"
                          " replay against it: no CAN interface needed")
    sim.add_argument("--specimen", help="true bearing of the simulated rig (default: the model"
                     " bearing; 'none' = empty run)")
    sim.add_argument("--friction-drift", type=float, default=0.0,
                     help="friction drift of the simulated specimen per cycle (as vfs rig-sim)")
    sim.add_argument("--clock", choices=("real", "virtual"), default="real",
                     help="real (default): the protocol in real time; virtual: in simulated"
                          " time, as fast as the computation allows and the same on any"
                          " machine (events, log, summary, the twin's numbers; not the timing)")
    q.set_defaults(func=cmd_replay)
