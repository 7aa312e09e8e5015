"""Validation of the rig commands' settings (issue 18): the options of the bridge
(:class:`~rig_bridge.playback.bridge.BridgeOptions`, ``vfs replay``) and of the simulated rig
(:class:`~rig_bridge.sim.simulator.SimOptions`, ``vfs rig-sim``), checked before a bus is opened
or a log created. Every number must be finite and in range; an error is a :class:`RigError` naming
the option as typed on the command line and as the Python field, e.g.
``--watchdog (watchdog_s): must be > 0, got nan``.

Safety settings can never be disabled by a value. The watchdog, the force and displacement
trips, the controlled stop's deceleration and the vertical load are refused when NaN, infinite,
zero or negative, and beyond the bounds below: a trip at most the rig description's own trip
(``rig.limits.trip_force_N``, ``trip_displacement_m``; an option can tighten a trip, never
loosen it), a watchdog at most :data:`MAX_WATCHDOG_S`, a stop deceleration at most the rig's
``a_max_m_s2``. There is no option that switches one of them off. The loss threshold
``max_loss`` (``--max-loss``) is in [0, 1): a completed run that lost a larger fraction of its
measurements ends with ``end_reason`` ``measurement_loss`` (exit status 1).
SI units throughout.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bearing_model.units import ABSOLUTE_ZERO_C
from bearing_model.validate import MAX_LOAD, number, plain

from .errors import RigError

#: control rates accepted [Hz]
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 20_000.0
#: longest watchdog time accepted [s] (a longer one would not protect a test)
MAX_WATCHDOG_S = 10.0
#: longest wait for the rig's heartbeat [s]
MAX_WAIT_FOR_RIG_S = 3600.0
#: longest time-like setting of a run (hold, drain, stall, idle timeout...) [s]
MAX_TIME_S = 3600.0
#: largest MCAP chunk [bytes]
MAX_CHUNK_SIZE = 256 << 20
#: default loss threshold: the largest fraction of the measurements a completed run may lose
DEFAULT_MAX_LOSS = 0.25
#: most servo steps per control period of the simulated rig
MAX_SERVO_SUBSTEPS = 1000

#: the command-line spelling of the options (Python field -> option)
BRIDGE_FLAGS = {
    "rate": "--rate", "look_ahead_s": "--look-ahead", "watchdog_s": "--watchdog",
    "trip_force_N": "--trip-force", "trip_displacement_m": "--trip-displacement",
    "spin_s": "--spin", "wait_for_rig_s": "--wait-for-rig", "chunk_size": "--chunk-size",
    "max_late_s": "--max-late", "max_loss": "--max-loss",
}
SIM_FLAGS = {
    "rate": "--rate", "weight": "--weight", "friction_drift": "--friction-drift",
    "frame_loss": "--frame-loss", "silence": "--silence", "malformed_every": "--malformed-every",
    "idle_timeout": "--idle-timeout", "seed": "--seed", "servo_substeps": "--servo-substeps",
}


def _error(field: str, message: str) -> RigError:
    return RigError(f"{field}: {message}")


def _name(flags: dict[str, str], key: str) -> str:
    flag = flags.get(key)
    return f"{flag} ({key})" if flag else key


def _check(obj: Any, flags: dict[str, str], key: str, *, optional: bool = False,
           **kw: Any) -> None:
    v = getattr(obj, key, None)
    if v is None and optional:
        return
    number(v, _name(flags, key), error=_error, **kw)


def check_rate(rate: Any, name: str = "--rate (rate)") -> float:
    """A control rate [Hz] in [:data:`MIN_RATE_HZ`, :data:`MAX_RATE_HZ`]."""
    return number(rate, name, error=_error, ge=MIN_RATE_HZ, le=MAX_RATE_HZ)


def check_load(W: Any, name: str = "--W") -> float:
    """A vertical load [N] (compression positive): > 0, at most ``MAX_LOAD``."""
    return number(W, name, error=_error, gt=0, le=MAX_LOAD)


#: CAN bit rates accepted [bit/s] (classic CAN up to 1 Mbit/s, a CAN FD data phase up to 20)
MAX_BITRATE = 20_000_000


def check_bitrates(bitrate: Any, data_bitrate: Any) -> None:
    """``--bitrate`` / ``--data-bitrate`` [bit/s]: whole numbers 1 to :data:`MAX_BITRATE`."""
    for flag, v in (("--bitrate", bitrate), ("--data-bitrate", data_bitrate)):
        if v is not None:
            number(v, flag, error=_error, integer=True, ge=1, le=MAX_BITRATE)


def check_log_path(path: Any, overwrite: bool = False, name: str = "--log") -> None:
    """A rig log path: never a directory, device or pipe; an existing file only with
    ``overwrite`` (``--overwrite``). Checked before the bus is opened; the log itself is
    created (exclusively, unless ``overwrite``) only once the rig has answered."""
    if path is None or path == "":
        return
    from bearing_model.errors import InputError
    from bearing_model.io import files

    try:
        files.output_target(path)
    except InputError as exc:
        raise RigError(f"{name}: {exc}") from None
    if os.path.lexists(path) and not overwrite:
        raise RigError(f"{name}: {path} exists; refusing to replace it (--overwrite replaces an "
                       "earlier rig log; an input is never replaced)")


def replay_paths(args: Any, protocol: Any) -> None:
    """The outputs of ``vfs replay`` (``--log``, ``--summary-json``): neither one of its inputs
    (the protocol and the record files it names, the bearing, the rig, the specimen; same path
    or same inode) nor each other, nor a directory or device."""
    from bearing_model.io import check_paths

    inputs: dict[str, Any] = {"--protocol": args.protocol, "--bearing": args.bearing,
                              "--rig": args.rig, "--specimen": getattr(args, "specimen", None)}
    root = Path(args.protocol).parent
    for i, seg in enumerate(protocol.description.get("segments") or ()):
        if isinstance(seg, Mapping) and seg.get("type") == "record" and seg.get("file"):
            f = Path(str(seg["file"]))
            inputs[f"--protocol segments[{i}].file"] = f if f.is_absolute() else root / f
    plot = getattr(args, "plot", None)
    if plot:
        from bearing_model.io.plots import plot_format

        plot_format(plot)
    check_paths(inputs, {"--log": args.log, "--summary-json": args.summary_json,
                         "--plot": plot})


def hybrid_paths(args: Any) -> None:
    """The outputs of ``vfs hybrid`` (``--log``, ``--summary-json``, ``--plot``, whose suffix
    names a figure format): neither one of its inputs
    (the structure, the ground motion, the bearing, the rig, the specimen; same path or same
    inode) nor each other, nor a directory, device or pipe; an existing log only with
    ``--overwrite`` where the command has it. Checked before anything is computed or sent."""
    from bearing_model.io import check_paths

    inputs = {"--structure": args.structure, "--ground-motion": args.ground_motion,
              "--bearing": args.bearing, "--rig": getattr(args, "rig", None),
              "--specimen": getattr(args, "specimen", None),
              "--bearing-fmu": getattr(args, "bearing_fmu", None)}
    plot = getattr(args, "plot", None)
    if plot:
        from bearing_model.io.plots import plot_format

        plot_format(plot)
    check_paths(inputs, {"--log": args.log, "--summary-json": args.summary_json,
                         "--plot": plot})
    check_log_path(args.log, getattr(args, "overwrite", False))


def check_look_ahead(look_ahead_s: Any, rate: float, capacity: int) -> int:
    """The look-ahead [s] as samples at ``rate`` [Hz]: 1 to ``capacity - 1`` (the rig's buffer
    holds ``capacity``, ``rig.controller.buffer_samples``)."""
    number(look_ahead_s, _name(BRIDGE_FLAGS, "look_ahead_s"), error=_error, ge=0, le=MAX_TIME_S)
    n = int(round(look_ahead_s * rate))
    if not 1 <= n < capacity:
        raise RigError(
            f"--look-ahead (look_ahead_s): {look_ahead_s:g} s is {n} samples at {rate:g} Hz; it"
            f" must be 1 to {capacity - 1} samples (the rig's buffer holds {capacity}: "
            "rig.controller.buffer_samples)")
    return n


def check_bridge_options(opt: Any, limits: Any, capacity: int | None = None) -> None:
    """Check a :class:`~rig_bridge.playback.bridge.BridgeOptions` against the rig's
    :class:`~rig_bridge.rig.RigLimits` (and the look-ahead against the rig's buffer of
    ``capacity`` samples when given); a :class:`RigError` names the first bad option."""
    f = BRIDGE_FLAGS
    for key in ("trip_force_N", "trip_displacement_m", "watchdog_s", "a_max_m_s2"):
        # the rig's own safety settings apply where no option is given (a RigLimits made in
        # Python is not checked by the rig file's reader)
        number(getattr(limits, key), f"rig.limits.{key}", error=_error, gt=0,
               le=MAX_WATCHDOG_S if key == "watchdog_s" else None)
    check_rate(opt.rate)
    if capacity is not None:
        check_look_ahead(opt.look_ahead_s, opt.rate, capacity)
    _check(opt, f, "look_ahead_s", gt=0, le=MAX_TIME_S)
    _check(opt, f, "watchdog_s", optional=True, gt=0, le=MAX_WATCHDOG_S)
    for key, rig_key in (("trip_force_N", "trip_force_N"),
                         ("trip_displacement_m", "trip_displacement_m"),
                         ("stop_decel", "a_max_m_s2")):
        _check(opt, f, key, optional=True, ge=0 if key == "stop_decel" else None,
               gt=None if key == "stop_decel" else 0)
        v, top = getattr(opt, key, None), getattr(limits, rig_key)
        if v is not None and v > top:
            raise _error(_name(f, key), f"must be <= {plain(top)}, the rig description's "
                         f"limits.{rig_key} (an option tightens it, never loosens it), got "
                         f"{plain(v)}")
    _check(opt, f, "max_late_s", optional=True, gt=0, le=MAX_TIME_S)
    _check(opt, f, "max_loss", ge=0, lt=1)
    _check(opt, f, "wait_for_rig_s", ge=0, le=MAX_WAIT_FOR_RIG_S)
    _check(opt, f, "spin_s", ge=0, le=0.1)
    _check(opt, f, "chunk_size", integer=True, ge=1, le=MAX_CHUNK_SIZE)
    _check(opt, f, "miss_tolerance", gt=0, le=1e3)
    _check(opt, f, "poll_interval_s", optional=True, gt=0, le=1.0)
    _check(opt, f, "twin_budget_s", optional=True, ge=0, le=1.0)
    for key in ("hold_time_s", "drain_s", "event_interval_s"):
        _check(opt, f, key, ge=0, le=MAX_TIME_S)
    _check(opt, f, "progress_interval_s", gt=0, le=MAX_TIME_S)
    _check(opt, f, "heartbeat_Hz", ge=0, le=MAX_RATE_HZ)
    _check(opt, f, "switch_interval_s", gt=0, le=1.0)
    _check(opt, f, "accel_window_s", gt=0, le=1.0)


#: the command-line spelling of the hybrid test's options (HybridOptions field -> option)
HYBRID_FLAGS = {
    "rate": "--rate", "time_scale": "--time-scale", "look_ahead_s": "--look-ahead",
    "lead_s": "--lead", "divergence_N": "--divergence", "estimator_s": "--estimator",
    "duration_s": "--duration", "scale": "--scale", "friction_drift": "--friction-drift",
}
#: largest time scale of a hybrid test (rig time / record time; 1 = real time) [-]
MAX_TIME_SCALE = 1000.0
#: longest extrapolation of a hybrid command beyond the look-ahead (``lead_s``) [s]
MAX_LEAD_S = 1.0
#: largest ground-motion scale factor of a hybrid test [-]
MAX_SCALE = 100.0
#: most integration steps of a hybrid test (record duration x rate x time scale): each step
#: keeps a few numbers of history (about 100 bytes), so this bounds the memory at about 2 GB
MAX_HYBRID_STEPS = 20_000_000
#: fewest samples of a hybrid test's record
MIN_RECORD_SAMPLES = 10


def check_hybrid_options(opt: Any, limits: Any) -> None:
    """Check a :class:`~rig_bridge.hybrid.bridge.HybridOptions` against the rig's
    :class:`~rig_bridge.rig.RigLimits` before anything is computed or sent; a :class:`RigError`
    names the first bad option. The divergence stop cannot be switched off by a value: the
    threshold ``divergence_N`` [N] is finite, > 0 and at most the rig's force trip
    (``limits.trip_force_N``; a larger one could never act before the trip)."""
    f = HYBRID_FLAGS
    check_rate(opt.rate)
    _check(opt, f, "time_scale", ge=1.0, le=MAX_TIME_SCALE)
    _check(opt, f, "look_ahead_s", optional=True, gt=0, le=MAX_TIME_S)
    _check(opt, f, "lead_s", ge=0, le=MAX_LEAD_S)
    _check(opt, f, "order", integer=True, ge=0, le=3)
    top = number(limits.trip_force_N, "rig.limits.trip_force_N", error=_error, gt=0)
    _check(opt, f, "divergence_N", optional=True, gt=0)
    if opt.divergence_N is not None and opt.divergence_N > top:
        raise _error(_name(f, "divergence_N"), f"must be <= {plain(top)}, the rig description's "
                     f"limits.trip_force_N (a larger threshold could never stop the test before "
                     f"the trip), got {plain(opt.divergence_N)}")
    _check(opt, f, "divergence_window_s", gt=0, le=MAX_TIME_S)
    _check(opt, f, "accel_window_s", gt=0, le=1.0)
    _check(opt, f, "estimator_s", ge=0, le=MAX_TIME_S)
    _check(opt, f, "duration_s", optional=True, gt=0, le=1e6)
    _check(opt, f, "scale", gt=0, le=MAX_SCALE)


def check_hybrid_record(n_samples: int, duration_s: float, opt: Any, record: str) -> None:
    """The hybrid test's record (``n_samples`` rows spanning ``duration_s`` [s]) at the test's
    step: at least :data:`MIN_RECORD_SAMPLES` rows, at most :data:`MAX_HYBRID_STEPS` steps of
    ``1 / (rate time_scale)``, checked before any array of the test is made."""
    if n_samples < MIN_RECORD_SAMPLES:
        raise RigError(f"--ground-motion: {record} has {n_samples} samples; a hybrid test needs "
                       f"at least {MIN_RECORD_SAMPLES}")
    steps = duration_s * opt.rate * opt.time_scale
    if not steps <= MAX_HYBRID_STEPS:
        raise RigError(f"--rate x --time-scale x the record's duration: {plain(duration_s)} s of"
                       f" {record} at {plain(opt.rate)} Hz x {plain(opt.time_scale)} is "
                       f"{steps:.3g} steps; at most {MAX_HYBRID_STEPS:.3g} (shorten it with "
                       "--duration, or lower --rate or --time-scale)")


def check_friction_drift(value: Any) -> float:
    """The simulated specimen's friction drift per cycle [-]: in [0, 1]."""
    return number(value, _name(SIM_FLAGS, "friction_drift"), error=_error, ge=0, le=1)


def check_sim_options(opt: Any) -> None:
    """Check a :class:`~rig_bridge.sim.simulator.SimOptions`; a :class:`RigError` names the first
    bad option."""
    f = SIM_FLAGS
    check_rate(opt.rate)
    _check(opt, f, "weight", optional=True, gt=0, le=MAX_LOAD)
    check_friction_drift(opt.friction_drift)
    _check(opt, f, "frame_loss", ge=0, lt=1)
    _check(opt, f, "malformed_every", integer=True, ge=0)
    _check(opt, f, "idle_timeout", gt=0, le=MAX_TIME_S)
    _check(opt, f, "heartbeat_Hz", ge=0, le=MAX_RATE_HZ)
    _check(opt, f, "temperature0", gt=ABSOLUTE_ZERO_C, le=1000.0)
    _check(opt, f, "seed", integer=True, ge=0)
    _check(opt, f, "servo_substeps", integer=True, ge=1, le=MAX_SERVO_SUBSTEPS)
    _check(opt, f, "pause_on_stall_s", optional=True, gt=0, le=MAX_TIME_S)
    name = _name(f, "silence")
    for i, w in enumerate(opt.silence or ()):
        if not isinstance(w, (tuple, list)) or len(w) != 2:
            raise _error(f"{name}[{i + 1}]", f"must be (start, duration) in s, got {w!r}")
        number(w[0], f"{name}[{i + 1}].start", error=_error, ge=0, le=1e6)
        number(w[1], f"{name}[{i + 1}].duration", error=_error, gt=0, le=1e6)


__all__ = ["BRIDGE_FLAGS", "DEFAULT_MAX_LOSS", "HYBRID_FLAGS", "MAX_WATCHDOG_S", "SIM_FLAGS",
           "check_bitrates", "check_bridge_options", "check_friction_drift",
           "check_hybrid_options", "check_hybrid_record", "check_load", "check_log_path",
           "check_look_ahead", "check_rate", "check_sim_options", "hybrid_paths", "replay_paths"]
