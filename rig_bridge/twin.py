"""The live twin of a rig run: the bearing model driven in lockstep by the *measured* kinematics.

Per complete measurement (SI: m, m/s, N; W positive in compression; forces are the bearing's
resisting force as the rig measures it):

1. the acceleration for the rig's platen-inertia term, a backward difference of the measured
   velocity over about ``accel_window_s`` (:class:`AccelerationWindow`; a one-tick difference
   would amplify the velocity noise by 1/dt);
2. ``VFSBearing.set_trial(ux, uy, vx, vy, W)`` with the measured values, then ``commit()``;
3. the prediction: the model's bearing force plus the rig's known effects
   (:meth:`rig_bridge.rig.RigEffects.force`: platen inertia + rig friction);
4. the error statistics against the measured force (:class:`TwinErrors`): ``rms_over_peak`` =
   RMS of |F_measured - F_predicted_total| over the peak measured |F|, and the same for the bare
   bearing prediction.

No I/O and no timing here: :class:`TwinSink` is the twin as one of a run's sinks
(:mod:`rig_bridge.sinks`): each measurement in, its prediction out to the other sinks; the
bridge counts the model errors.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeAlias

from bearing_model.bearing import VFSBearing
from bearing_model.io.rig_log import MEASUREMENT_TOPIC, PREDICTION_TOPIC
from bearing_model.io.rig_records import Prediction
from bearing_model.spec import BearingSpec, load_bearing

from .rig import RigEffects
from .sinks import MeasurementSink

#: A model bearing: a :class:`~bearing_model.spec.BearingSpec`, a preset name, a bearing file
#: (.json/.toml) or its mapping.
BearingSource: TypeAlias = BearingSpec | str | Path | Mapping[str, Any]


def bearing_spec(source: BearingSource) -> BearingSpec:
    """The :class:`BearingSpec` of ``source`` (returned as is when it is one)."""
    return source if isinstance(source, BearingSpec) else load_bearing(source)


def element(spec: BearingSpec, weight: float, kernel: bool = True) -> VFSBearing:
    """The stateful element of ``spec`` at nominal load ``weight`` [N]
    (:class:`~bearing_model.bearing.VFSBearing`): on the compiled kernel when ``kernel`` and it
    applies (``engine="auto"``), else the Python reference."""
    return VFSBearing(spec, weight=weight, engine="auto" if kernel else "python")


class AccelerationWindow:
    """Acceleration [m/s^2] from the measured velocities of the last ``window_s`` [s]: the
    backward difference between the newest sample and the oldest one still inside the window
    (ticks of ``dt`` [s], identified by their sequence number)."""

    __slots__ = ("_dt", "_hist", "_window")

    def __init__(self, dt: float, window_s: float) -> None:
        self._dt = dt
        self._window = window_s
        self._hist: deque[tuple[int, float, float]] = deque()

    def update(self, seq: int, vx: float, vy: float) -> tuple[float, float]:
        """Add the velocity measured at tick ``seq``; ``(ax, ay)`` (0 for the first sample)."""
        hist = self._hist
        dt = self._dt
        hist.append((seq, vx, vy))
        while len(hist) > 1 and (seq - hist[0][0]) * dt > self._window:
            hist.popleft()
        if len(hist) > 1:
            s0, vx0, vy0 = hist[0]
            h = (seq - s0) * dt
            return (vx - vx0) / h, (vy - vy0) / h
        return 0.0, 0.0


class TwinErrors:
    """Running error statistics of the twin against the measured horizontal force [N]."""

    __slots__ = ("err2", "err2_bearing", "last_pred", "n", "peak_F")

    def __init__(self) -> None:
        self.err2 = 0.0  # sum of |F_meas - F_pred_total|^2 [N^2]
        self.err2_bearing = 0.0  # sum of |F_meas - F_pred_bearing|^2 [N^2]
        self.n = 0  # predictions compared
        self.peak_F = 0.0  # peak measured |F| [N]
        self.last_pred = 0.0  # last predicted total Fx [N] (progress line)

    def measured(self, Fx: float, Fy: float) -> None:
        """Every measurement, predicted or not, counts towards the peak."""
        self.peak_F = max(self.peak_F, math.hypot(Fx, Fy))

    def compare(self, Fx: float, Fy: float, bx: float, by: float, tx: float, ty: float) -> None:
        """Measured ``(Fx, Fy)`` against the bearing-only ``(bx, by)`` and total ``(tx, ty)``."""
        self.err2 += (tx - Fx) ** 2 + (ty - Fy) ** 2
        self.err2_bearing += (bx - Fx) ** 2 + (by - Fy) ** 2
        self.n += 1
        self.last_pred = tx

    def summary(self) -> dict[str, float]:
        """``peak_force_N``, ``rms_over_peak``, ``rms_over_peak_bearing_only`` (-1 without a
        prediction; NaN when no force was measured)."""
        peak = self.peak_F if self.peak_F > 0 else float("nan")
        n = self.n
        return {
            "peak_force_N": self.peak_F,
            "rms_over_peak": math.sqrt(self.err2 / n) / peak if n else -1.0,
            "rms_over_peak_bearing_only": math.sqrt(self.err2_bearing / n) / peak if n else -1.0,
        }


class Twin:
    """The bearing model ``spec`` (nominal vertical load ``weight`` [N]) stepped in lockstep with
    the measurements of a rig with ``effects``, at ``dt`` [s] per tick; ``kernel``: on the
    compiled element where it applies (:func:`element`)."""

    def __init__(self, spec: BearingSpec, weight: float, effects: RigEffects, dt: float,
                 accel_window_s: float, kernel: bool = False) -> None:
        self.element = element(spec, weight, kernel)
        self.effects = effects
        self.accel = AccelerationWindow(dt, accel_window_s)
        self.errors = TwinErrors()
        self.dt = dt
        self._last_seq: int | None = None

    def step(self, seq: int, ux: float, uy: float, vx: float, vy: float, W: float, Fx: float,
             Fy: float) -> dict[str, Any]:
        """One measured sample (displacements [m], velocities [m/s], W [N], measured force [N])
        -> the prediction record of tick ``seq`` (the ``/twin/prediction`` message). Whatever the
        element raises propagates (the acceleration window and the peak are updated first)."""
        ax, ay = self.accel.update(seq, vx, vy)
        self.errors.measured(Fx, Fy)
        el = self.element
        # the time since the last sample (a heating law's dt): the ticks between the two seqs
        ticks = 1 if self._last_seq is None else max(seq - self._last_seq, 0)
        self._last_seq = seq
        r = el.set_trial(ux, uy, vx, vy, W, None, ticks * self.dt)
        el.commit()
        frx, fry = self.effects.force(vx, vy, ax, ay, W)
        ftx, fty = r.Fx + frx, r.Fy + fry
        self.errors.compare(Fx, Fy, r.Fx, r.Fy, ftx, fty)
        return Prediction(seq=seq, Fx=float(r.Fx), Fy=float(r.Fy), N=float(r.N), mu=float(r.mu),
                          r=float(r.r), Fx_total=ftx, Fy_total=fty).to_message()


class TwinSink:
    """``twin`` as a :class:`~rig_bridge.sinks.MeasurementSink`: each ``/rig/measurement``
    steps it (:meth:`Twin.step`) and its ``/twin/prediction`` goes to ``out`` (the run's other
    sinks) at once, stamped now and with the measurement's sample time; other records are
    ignored. What the model raises propagates (the bridge counts a model error)."""

    __slots__ = ("out", "twin")

    def __init__(self, twin: Twin, out: MeasurementSink) -> None:
        self.twin = twin
        self.out = out

    def log(self, topic: str, msg: dict[str, Any], log_time_ns: int | None = None,
            publish_time_ns: int | None = None) -> None:
        if topic != MEASUREMENT_TOPIC:
            return
        pred = self.twin.step(msg["seq"], msg["ux"], msg["uy"], msg["vx"], msg["vy"], msg["W"],
                              msg["Fx"], msg["Fy"])
        self.out.log(PREDICTION_TOPIC, pred, None, publish_time_ns)

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        """Nothing: the twin keeps no metadata."""

    def finish(self, summary: dict[str, Any] | None = None) -> None:
        """Nothing: the twin's errors are in the bridge's summary."""


__all__ = ["AccelerationWindow", "BearingSource", "Twin", "TwinErrors",
           "TwinSink", "bearing_spec", "element"]
