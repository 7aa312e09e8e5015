"""The state of one bridge run (:class:`RunState`): everything a run changes, owned by the
control thread; its progress record and its summary. SI units; times are the bridge's clock's
seconds (``perf_counter`` by default)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearing_model.io.rig_codes import EndReason, Mode

from ..link.stream import Assembly, RigClock, RigReports
from ..log import McapLogger
from ..safety import Motion
from ..schedules import Protocol
from ..sinks import Sinks
from ..twin import Twin

COUNTERS = ("n_setpoints", "n_measurements", "seq_gaps", "deadline_misses", "malformed_frames",
             "can_errors", "model_errors", "stale_measurements", "events", "miss_bursts",
             "underruns", "status_reports", "wakeups")


def measurement_loss(counts: dict[str, int]) -> float:
    """The fraction of the setpoints sent whose measurement never arrived [-]."""
    n = counts["n_setpoints"]
    return max(0.0, 1.0 - counts["n_measurements"] / n) if n else 0.0


#: ``deadline_note`` of a replay on the virtual clock (simulated time)
NOTE_VIRTUAL = "simulated time (virtual clock): no deadlines, the timing figures do not apply"


def deadline_note(s: dict[str, Any], one_process: bool = False) -> str:
    """The run's deadline misses in one line, beside the bound that matters: the actuator's
    underruns (ticks the rig had no setpoint for and played its own extrapolation). ``s``: a
    summary (:meth:`RunState.summary` and its ``clock``); ``one_process``: against the
    simulated rig in this process (``--simulated``), whose clock pauses with the process."""
    if s.get("clock") == "virtual":
        return NOTE_VIRTUAL
    und = int(s.get("underruns", 0))
    actuator = ("0 underruns (the rig had a setpoint at every tick)" if und == 0 else
                f"{und} underrun{'s' if und != 1 else ''} (ticks the rig had no setpoint for "
                "and played its own extrapolation)")
    if one_process:
        ratio = float(s.get("clock_ratio", math.nan))
        slow = (f"; it ran {1 / ratio:.2f}x slower than real time (clock ratio {ratio:.3f}: "
                "the rig's clock paused with the process)" if 0 < ratio < 0.99 else "")
        return ("one process (--simulated): the rig shares this process and its clock pauses "
                "with it (lockstep), so the deadline figures are this PC's scheduling, not a "
                f"rig's; the simulated rig had {actuator}{slow}")
    margin = float(s.get("stream_margin_ms", math.nan))
    low = f", lowest stream margin {margin:.0f} ms" if margin == margin else ""
    return (f"deadline misses {100 * float(s.get('deadline_miss_rate', 0.0)):.2f} % of the "
            f"bridge's wake-ups ({s.get('deadline_misses', 0)}): harmless while the look-ahead"
            f" covers them; what reaches the specimen is {actuator}{low}")


@dataclass(slots=True)
class RunState:
    """Everything one run changes (SI; times are the bridge's clock's seconds, ``perf_counter``
    by default). Owned by the control
    thread; :meth:`Bridge.estop` / :meth:`Bridge.request_stop` only set events."""

    twin: Twin
    assembly: Assembly
    motion: Motion
    records: Sinks  # where the records go (rig_bridge.sinks): the log, the live stream
    sinks: Sinks  # where the measurements go: the records' sinks, then the twin
    logger: McapLogger | None = None
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTERS, 0))
    mode: str = Mode.RUN  # a Mode
    end_reason: str = EndReason.COMPLETED  # an EndReason
    k: int = 0  # the latest setpoint's seq (the seq of events)
    next_k: int = 0  # next setpoint to send
    cycle: int = 0  # protocol cycle of the latest setpoint
    last_sent: int = -1
    last_meas: int = -1
    last_meas_time: float = 0.0  # receive time of the latest measurement
    last_m: dict[str, Any] = field(default_factory=dict)  # last measurement record
    rig_state: int = -1  # from the rig's heartbeat; -1 = none seen
    sent_time: dict[int, tuple[int, float]] = field(default_factory=dict)  # k & 0xFFFF
    rtts: list[float] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)  # rig sample -> PC receive [s]
    late: list[float] = field(default_factory=list)
    last_event: dict[str, float] = field(default_factory=dict)  # rate limiting per kind
    # the stream
    clock: RigClock | None = None
    reports: RigReports = field(default_factory=RigReports)
    t_run: float = 0.0  # RUN sent (perf); the rig's tick 0 on the PC clock
    run_ns: int = 0  # the same on the log clock
    deferred: list[tuple[dict[str, Any], float]] = field(default_factory=list)  # before RUN
    stream_done: bool = False  # END sent
    t_end: float = 0.0  # END first sent
    next_resend: float = 0.0
    flagged_underruns: int = 0  # measurements flagged "underrun"
    rig_stopped: bool = False  # the rig stopped on its own
    pending: deque[tuple[Any, ...]] = field(default_factory=deque)  # for the twin
    twin_lag_max: float = 0.0
    first_rx: tuple[int, float] | None = None  # (seq, receive time) of the first measurement
    last_rx: tuple[int, float] | None = None
    next_hb: float = 0.0
    hb_seq: int = 0
    cmd_seq: int = 0  # CMD frames sent (their seq: mod 256)

    def status(self, protocol: Protocol) -> dict[str, Any]:
        """The progress record of the latest setpoint."""
        m = self.last_m
        return {"seq": self.k, "n_steps": protocol.n_steps, "cycle": self.cycle,
                "n_cycles": protocol.n_cycles, "mode": self.mode,
                "ux": m.get("ux", 0.0), "Fx": m.get("Fx", 0.0),
                "Fx_pred": self.twin.errors.last_pred,
                "deadline_misses": self.counts["deadline_misses"],
                "seq_gaps": self.counts["seq_gaps"], "underruns": self.counts["underruns"],
                "margin_ms": self.margin_ms()}

    def margin_ms(self) -> float:
        """The stream margin so far [ms]: the lowest buffer level the rig reported (NaN before
        its first report)."""
        low = self.reports.margin_samples
        rate = self.clock.rate if self.clock else float("nan")
        return float("nan") if low is None else 1e3 * low / rate

    def summary(self, wall: float, cpu: float, rate: float, protocol: Protocol, log: str,
                look_ahead: int) -> dict[str, Any]:
        """The run summary (counters, end reason, twin error, stream, latency, lateness, CPU)."""
        s: dict[str, Any] = dict(self.counts)
        s["deadline_miss_rate"] = s["deadline_misses"] / max(1, s["wakeups"])
        s["measurement_loss"] = measurement_loss(self.counts)
        s["end_reason"] = self.end_reason
        s["rate_Hz"] = float(rate)
        s["protocol"] = protocol.name
        s["n_steps"] = protocol.n_steps
        s.update(self.twin.errors.summary())
        s["look_ahead_s"] = look_ahead / rate
        s["look_ahead_samples"] = look_ahead
        s["stream_margin_ms"] = self.margin_ms()
        for name, values in (("rtt", self.rtts), ("latency", self.latencies)):
            a = np.array(values) if values else np.array([float("nan")])
            s[f"{name}_p50_s"] = float(np.percentile(a, 50))
            s[f"{name}_p99_s"] = float(np.percentile(a, 99))
        s["twin_lag_max_s"] = self.twin_lag_max
        if self.first_rx and self.last_rx and self.last_rx[0] > self.first_rx[0]:
            span_rig = (self.last_rx[0] - self.first_rx[0]) / rate
            span_rx = self.last_rx[1] - self.first_rx[1]
            s["rig_time_span_s"], s["receive_span_s"] = span_rig, span_rx
            s["clock_ratio"] = span_rig / span_rx if span_rx > 0 else float("nan")
        s["late_max_s"] = float(max(self.late)) if self.late else 0.0
        s["wall_s"] = wall
        s["cpu_s"] = cpu
        s["cpu_fraction"] = cpu / wall if wall > 0 else 0.0
        s["last_seq_measured"] = self.last_meas
        s["log"] = log
        return s


__all__ = ["COUNTERS", "NOTE_VIRTUAL", "RunState", "deadline_note",
           "measurement_loss"]
