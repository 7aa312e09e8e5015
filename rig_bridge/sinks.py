"""Where a run's records go: the :class:`MeasurementSink` interface and :class:`Sinks`, the
run's sinks as one on one log clock.

The bridge (:mod:`rig_bridge.playback.bridge`) hands every record it makes (setpoints,
measurements, the twin's predictions, events, a hybrid test's steps: the log's topics,
:mod:`bearing_model.io.rig_log`) to its sinks, in the order it makes them, through
:meth:`MeasurementSink.log`; metadata through :meth:`MeasurementSink.add_metadata`; the summary
at the end through :meth:`MeasurementSink.finish`. The sinks of a run: the MCAP log
(:class:`rig_bridge.log.McapLogger`), the live stream (:class:`rig_bridge.watch.live.LiveSink`)
and the live twin (:class:`rig_bridge.twin.TwinSink`, which answers each measurement with a
prediction to the others). ``log`` is on the control loop's hot path (a few calls per tick at
1-2 kHz): a sink only queues or computes, never blocks on I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from .clock import LogClock


class MeasurementSink(Protocol):
    """A receiver of a run's records (module docstring)."""

    def log(self, topic: str, msg: dict[str, Any], log_time_ns: int | None = None,
            publish_time_ns: int | None = None) -> None:
        """``msg`` on ``topic``, stamped ``log_time_ns`` (the log clock, ns; None: now) and
        ``publish_time_ns`` (the rig's sample time of its tick; None: the log time). ``msg`` is
        shared by every sink: a sink never changes it."""

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        """A metadata record ``name`` of the run (the log's)."""

    def finish(self, summary: dict[str, Any] | None = None) -> None:
        """The run has ended with ``summary``: flush, close (called once, in a ``finally``)."""


class Sinks:
    """The sinks of one run as one :class:`MeasurementSink`, in order, on the log clock
    ``times`` (:class:`~rig_bridge.clock.LogClock`): a record's log time is read once for all
    of them. False when it has no sink."""

    __slots__ = ("_sinks", "times")

    def __init__(self, sinks: Sequence[MeasurementSink], times: LogClock) -> None:
        self._sinks = tuple(sinks)
        self.times = times

    def __bool__(self) -> bool:
        return bool(self._sinks)

    def __len__(self) -> int:
        return len(self._sinks)

    def log(self, topic: str, msg: dict[str, Any], log_time_ns: int | None = None,
            publish_time_ns: int | None = None) -> None:
        t = self.times.now_ns() if log_time_ns is None else log_time_ns
        for s in self._sinks:
            s.log(topic, msg, t, publish_time_ns)

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        for s in self._sinks:
            s.add_metadata(name, data)

    def finish(self, summary: dict[str, Any] | None = None) -> None:
        """Every sink's :meth:`MeasurementSink.finish`, each even if another raised (the first
        error is raised after)."""
        err: BaseException | None = None
        for s in self._sinks:
            try:
                s.finish(summary)
            except BaseException as exc:  # noqa: BLE001 - the others still finish
                err = err or exc
        if err is not None:
            raise err


__all__ = ["MeasurementSink", "Sinks"]
