"""Where the bridge's setpoints come from: the :class:`SetpointSource` strategy the bridge loop
(:class:`rig_bridge.playback.bridge.Bridge`) takes, and :class:`ProtocolSource`, a protocol's
samples (protocol playback). The hybrid test's integrator is the other one
(:class:`rig_bridge.hybrid.bridge.HybridSource`).

As python-can's ``BusABC``: the bridge's public loop calls one documented hook per variation;
a source overrides the hooks it needs and never the bridge's own methods. What a source may do
to the run in a hook is :class:`StreamControl` (the bridge's public side for its sources). SI
units: seconds, metres, newtons; ``seq`` / ``k`` are rig ticks.
"""

from __future__ import annotations

from typing import Any, Protocol

from bearing_model.io.rig_log import TOPICS

from ..safety import Motion
from ..schedules import Protocol as Schedule
from ..sinks import MeasurementSink
from .run import RunState


class StreamControl(Protocol):
    """What a :class:`SetpointSource` may do to its run (the bridge provides it)."""

    def send_upto(self, st: RunState, target: int) -> None:
        """Send (and log) the setpoints up to tick ``target`` now, ahead of the top-up."""

    def controlled_stop(self, st: RunState, reason: str, message: str,
                        data: dict[str, Any] | None = None) -> None:
        """End the run with the controlled stop (ramp to hold), ``end_reason`` ``reason``."""

    def rig_ns(self, st: RunState, seq: int) -> int:
        """The rig's time of tick ``seq`` on the log clock [ns]."""


class SetpointSource:
    """The bridge's setpoints: what it streams in mode ``run`` (the commanded motion), how far
    ahead it can stream, what it does with each measurement, what it adds to the log and to the
    summary. The defaults are protocol playback's; :class:`ProtocolSource` is it.

    ``protocol``: the run's protocol (name, rate, steps, the vertical load: progress, log
    metadata, the twin's nominal load); :attr:`limit_protocol` the one checked against the
    rig's limits before anything is sent. :attr:`log_topics`: the topics of the run's log."""

    #: the topics of the run's log (a hybrid test adds its own)
    log_topics: tuple[str, ...] = TOPICS

    def __init__(self, protocol: Schedule) -> None:
        self.protocol = protocol

    @property
    def limit_protocol(self) -> Schedule:
        """The motion checked against the rig's limits (default :attr:`protocol`)."""
        return self.protocol

    def new_run(self, look_ahead: int, stop_decel: float, dt: float, hold_ticks: int,
                kernel: bool) -> Motion:
        """A run starts (stream of ``look_ahead`` samples, period ``dt`` [s], the controlled
        stop's ``stop_decel`` [m/s^2] and ``hold_ticks``; ``kernel``: models on the compiled
        element): the source's state for it, and the commanded motion
        (:class:`~rig_bridge.safety.Motion`) the bridge streams."""
        return Motion(self.protocol, stop_decel, dt, hold_ticks)

    def metadata(self) -> dict[str, dict[str, Any]]:
        """Metadata records of the log, added as the stream starts (default none)."""
        return {}

    def available(self, target: int) -> int:
        """The last tick up to ``target`` whose setpoint the source has in mode ``run`` (the
        top-up streams no further; default ``target``: a protocol has them all)."""
        return target

    def measured(self, ctl: StreamControl, st: RunState, prev: int, meas: dict[str, Any],
                 t_rx: float) -> bool:
        """The measurement record ``meas`` of tick ``meas["seq"]`` (the latest before it:
        ``prev``), received at ``t_rx`` [s], after the bridge's own checks. True: the source
        has handled it (logged it, and its prediction, to ``st.sinks``); False (default): the
        bridge hands it to its sinks, the twin's among them, as the time budget allows."""
        return False

    def finish(self, st: RunState, sinks: MeasurementSink) -> dict[str, Any]:
        """The run has ended: the source's fields of the summary (default none); it may add
        metadata to ``sinks`` (before the bridge's summary)."""
        return {}


class ProtocolSource(SetpointSource):
    """Protocol playback: the protocol's samples, then the bridge's stop."""


__all__ = ["ProtocolSource", "SetpointSource", "StreamControl"]
