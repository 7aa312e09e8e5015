"""The rig protocol's codes, in one place for the rig-log format and the CAN codec.

The integer codes are the value tables (``VAL_``) of ``rig_bridge/rig.dbc`` and
``rig_bridge/rig_fd.dbc`` (a test checks both directions, names and numbers); the string codes
are what the rig log stores (``/rig/setpoint`` ``mode``, ``/bridge/event`` ``level``, the
summary's ``end_reason``). ``rig_bridge.codec`` imports them; :mod:`bearing_model.io.rig_log`
generates the schemas' ``enum`` lists from them.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag, StrEnum


class Command(IntEnum):
    """``CMD.command``: the bridge's commands to the rig (``END``: the stream ends with seq
    ``arg`` mod 65536; ``RUN``: ``arg`` is the rate [Hz])."""

    NONE = 0
    RUN = 1
    HOLD = 2
    STOP = 3
    ESTOP = 4
    RESET = 5
    END = 6


class Status(IntFlag):
    """``MEAS_FORCE.status`` / ``MEAS_FD.status`` bits (and the measurement's ``status`` in the
    log); ``UNDERRUN``: this tick had no setpoint."""

    HOLD = 1
    ESTOP = 2
    LIMIT = 4
    SATURATED = 8
    UNDERRUN = 16


class RigState(IntFlag):
    """``HB_RIG.state`` bits: running, holding, e-stop, stopped by an underrun."""

    RUNNING = 1
    HOLD = 2
    ESTOP = 4
    UNDERRUN_STOP = 8


class BridgeState(IntEnum):
    """``HB_BRIDGE.state``: the bridge's :class:`Mode` as a number (``IDLE`` before the run and
    in e-stop)."""

    IDLE = 0
    RUN = 1
    RAMP_TO_HOLD = 2
    HOLD = 3


class Mode(StrEnum):
    """The bridge's mode of a setpoint (``/rig/setpoint`` ``mode``)."""

    RUN = "run"
    RAMP_TO_HOLD = "ramp_to_hold"
    HOLD = "hold"
    ESTOP = "estop"


class Level(StrEnum):
    """The level of a bridge event (``/bridge/event`` ``level``)."""

    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class EndReason(StrEnum):
    """Why a run ended (the summary's ``end_reason``): ``completed`` is success; the safety
    verdicts (``trip_force``, ``trip_displacement``, ``stall``, ``watchdog``, hybrid
    ``divergence``) and the bridge's own reasons otherwise."""

    COMPLETED = "completed"
    STOP_REQUESTED = "stop_requested"
    ESTOP = "estop"
    UNDERRUN = "underrun"
    ERROR = "error"
    MEASUREMENT_LOSS = "measurement_loss"
    NO_RIG = "no_rig"
    TRIP_FORCE = "trip_force"
    TRIP_DISPLACEMENT = "trip_displacement"
    STALL = "stall"
    WATCHDOG = "watchdog"
    DIVERGENCE = "divergence"
    DIVERGED = "diverged"


#: The DBC value tables: (message, signal) -> the enum its ``VAL_`` line lists (both DBCs;
#: ``MEAS_FORCE`` is classic only, ``MEAS_FD`` CAN FD only).
VALUE_TABLES: dict[tuple[str, str], type[IntEnum] | type[IntFlag]] = {
    ("CMD", "command"): Command,
    ("MEAS_FORCE", "status"): Status,
    ("MEAS_FD", "status"): Status,
    ("HB_RIG", "state"): RigState,
    ("HB_BRIDGE", "state"): BridgeState,
}

__all__ = ["BridgeState", "Command", "EndReason", "Level", "Mode", "RigState", "Status",
           "VALUE_TABLES"]
