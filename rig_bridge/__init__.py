"""Rig bridge: replay bearing test protocols on a (real or simulated) bearing tester over CAN,
with the bearing model running in lockstep as a live twin and everything logged to MCAP.

See docs/rig.md and docs/rig-log-format.md.
"""

from __future__ import annotations

from bearing_model.io.rig_log import log_arrays, read_log

from .api import replay, run_simulated
from .errors import BusError, RigError, RigLimitError, RigSettingError, RigTimeoutError
from .link.codec import Codec, MalformedFrame, bus_load, decode, encode_measurement, encode_setpoint
from .log import McapLogger
from .playback.bridge import Bridge, BridgeOptions
from .playback.source import ProtocolSource, SetpointSource
from .rig import RigDescription, load_rig
from .schedules import PRESETS, Protocol, build_protocol, check_limits, load_protocol
from .sim.simulator import RigSimulator, SimOptions
from .sinks import MeasurementSink

__all__ = [
    "PRESETS", "Bridge", "BridgeOptions", "BusError", "Codec", "McapLogger", "MalformedFrame",
    "MeasurementSink", "Protocol", "ProtocolSource", "RigDescription", "RigError",
    "RigLimitError", "RigSimulator", "RigSettingError", "RigTimeoutError", "SetpointSource",
    "SimOptions",
    "build_protocol", "bus_load", "check_limits", "decode", "encode_measurement",
    "encode_setpoint", "load_protocol", "load_rig", "log_arrays", "read_log", "replay",
    "run_simulated",
]
