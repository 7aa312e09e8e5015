"""Validation of the rig commands' settings (issue 18): the options of the bridge
(:class:`~rig_bridge.bridge.BridgeOptions`, ``vfs replay``) and of the simulated rig
(:class:`~rig_bridge.sim.SimOptions`, ``vfs rig-sim``), checked before a bus is opened or a
log created. Every number must be finite and in range; an error is a :class:`RigError` naming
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

from typing import Any

from bearing_model.units import ABSOLUTE_ZERO_C
from bearing_model.validate import MAX_LOAD, number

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


def check_bridge_options(opt: Any, limits: Any) -> None:
    """Check a :class:`~rig_bridge.bridge.BridgeOptions` against the rig's
    :class:`~rig_bridge.rig.RigLimits`; a :class:`RigError` names the first bad option."""
    f = BRIDGE_FLAGS
    check_rate(opt.rate)
    _check(opt, f, "look_ahead_s", gt=0, le=MAX_TIME_S)
    _check(opt, f, "watchdog_s", optional=True, gt=0, le=MAX_WATCHDOG_S)
    _check(opt, f, "trip_force_N", optional=True, gt=0, le=limits.trip_force_N)
    _check(opt, f, "trip_displacement_m", optional=True, gt=0, le=limits.trip_displacement_m)
    _check(opt, f, "stop_decel", optional=True, ge=0, le=limits.a_max_m_s2)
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


def check_sim_options(opt: Any) -> None:
    """Check a :class:`~rig_bridge.sim.SimOptions`; a :class:`RigError` names the first bad
    option."""
    f = SIM_FLAGS
    check_rate(opt.rate)
    _check(opt, f, "weight", optional=True, gt=0, le=MAX_LOAD)
    _check(opt, f, "friction_drift", ge=0, le=1)
    _check(opt, f, "frame_loss", ge=0, lt=1)
    _check(opt, f, "malformed_every", integer=True, ge=0)
    _check(opt, f, "idle_timeout", gt=0, le=MAX_TIME_S)
    _check(opt, f, "heartbeat_Hz", gt=0, le=MAX_RATE_HZ)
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


__all__ = ["BRIDGE_FLAGS", "DEFAULT_MAX_LOSS", "MAX_WATCHDOG_S", "SIM_FLAGS", "check_bridge_options",
           "check_load", "check_rate", "check_sim_options"]
