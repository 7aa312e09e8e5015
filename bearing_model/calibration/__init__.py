"""Calibration of the ring friction laws from a measured bearing test (pure numerical core).

The fit re-simulates the element (:func:`bearing_model.element.trial`) along the measured
displacement, velocity and vertical load and adjusts the friction parameters so that the predicted
horizontal force matches the measured one (rig effects already removed), with bounded
least squares (``scipy.optimize.least_squares``, trust-region reflective).

The path of a rig log: :func:`bearing_model.io.rig_log.read_rig_log` (the format) ->
:meth:`Record.from_log` (rig effects removed, :mod:`.rig_effects`) -> :func:`fit` ->
:class:`FitResult` (its ``spec`` is the calibrated bearing) -> :mod:`.report` (figures, HTML).

Modules: :mod:`.record` (:class:`Record`, its smoothing, fusion and projection;
:class:`CalibrationLog`), :mod:`.smoothing` (Savitzky-Golay helpers), :mod:`.rig_effects`
(compensation, empty-run characterisation), :mod:`.model` (:class:`Layout`,
:class:`FastElement1D`, :class:`Model`, :func:`residual`), :mod:`.fit` (:func:`fit`,
:class:`FitResult`, bootstrap, identifiability, per-cycle friction), :mod:`.synthetic`
(protocols and synthetic rig logs), :mod:`.report` (``vfs report``).

Units: SI (m, m/s, N, s); ``alpha`` in s/m.
"""

from .fit import (
    FitResult,
    bootstrap_replicate,
    calibrated_spec,
    cycle_index,
    fit,
    parametric_bootstrap,
    per_cycle_friction,
)
from .model import (
    BOUNDS,
    LAWS,
    TYPICAL,
    FastElement1D,
    Layout,
    Model,
    clip_scan,
    element_run,
    predict,
    residual,
    spec_with,
    start_values,
)
from .record import CalibrationLog, Record, read_calibration_log
from .rig_effects import W_SPREAD_FOR_CW, bearing_force, estimate_rig_effects
from .synthetic import concat_protocols, harmonic_protocol, synthetic_rig_log

__all__ = [
    "BOUNDS", "LAWS", "TYPICAL", "CalibrationLog", "FastElement1D", "FitResult", "Layout",
    "Model", "Record", "W_SPREAD_FOR_CW", "bearing_force", "bootstrap_replicate",
    "calibrated_spec", "clip_scan", "concat_protocols", "cycle_index", "element_run",
    "estimate_rig_effects", "fit",
    "harmonic_protocol", "parametric_bootstrap", "per_cycle_friction", "predict",
    "read_calibration_log", "residual", "spec_with", "start_values", "synthetic_rig_log",
]
