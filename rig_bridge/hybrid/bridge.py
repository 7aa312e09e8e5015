"""Hybrid testing (docs/hybrid.md): the building numerical, one bearing physical on the rig, the
twin in the loop. SI units (m, s, kg, N, J); forces are the bearing's resisting force; W is
positive in compression.

At every rig tick ``j`` the rig samples its sensors (measurement ``j``) and plays setpoint
``j + 1``. The bridge (:func:`hybrid_bridge`: a :class:`~rig_bridge.playback.bridge.Bridge` whose
source, :class:`HybridSource`, computes the setpoints live instead of reading a protocol)
answers each measurement at once:

1. the measured force less the rig's known effects (platen inertia from the measured velocity,
   rig friction: the ``rig_effects`` of docs/rig-log-format.md) is the tested bearing's force
   ``r_j``; with ``compensation="model"`` the twin moves it from the measured displacement to the
   integrator's target, ``r_j + F_twin(target) - F_twin(measured)``;
2. the structure (:class:`~rig_bridge.hybrid.structures.Stepper`: the stick's
   :class:`~rig_bridge.hybrid.scheme.ExplicitNewmark`, an FMU or an OpenSees model; step ``h =
   1 / (rate L)`` of record time at time scale ``L``) completes step ``j`` with ``r_j`` and
   predicts the displacement of step ``j + 1``;
3. the command of tick ``j + 1 + look_ahead`` is sent at once (``look_ahead`` >= 1 sample: the
   rig takes setpoint ``k`` at tick ``k - 1``): ``compensation="none"`` sends the latest target
   (the rig follows ``look_ahead`` ticks late); ``"polynomial"`` and ``"model"`` extrapolate the
   targets with a cubic over the look-ahead plus the actuator lag ``lead_s``;
4. the divergence monitor: a running mean (``divergence_window_s``) of |measured - twin| beyond
   ``divergence_N`` ends the test with the bridge's controlled stop (event ``divergence``),
   judged on the measurements of the stream (a measurement flagged underrun or hold is the
   rig's own motion: the mean goes on, the stop waits for the stream's next measurement; a rig
   that stopped on its own ends the test ``underrun``).

A missing measurement (frame loss) is bridged by the last force (or, with the model, the twin
at the target plus the last measured offset). Trips, the watchdog and the rig's own underrun stop
are the bridge's. Before the test the monolithic reference of the same structure, bearing and
record at the test's step (the stick: :func:`bearing_model.analysis.run_analysis`; an FMU: the
iterated co-simulation of ``vfs cosim``; OpenSees: ``vfs cosim --opensees``) is the reference
of the summary, and the rehearsal's commands are checked against the rig limits.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import can
import numpy as np

from bearing_model.analysis.groundmotion import GroundMotion, load_ground_motion
from bearing_model.analysis.structure import Structure
from bearing_model.io.rig_codes import EndReason
from bearing_model.io.rig_log import (
    HYBRID_TOPIC,
    HYBRID_TOPICS,
    MEASUREMENT_TOPIC,
    PREDICTION_TOPIC,
)
from bearing_model.io.rig_records import HybridState, Prediction
from bearing_model.spec import BearingSpec

from ..checks import (
    check_bridge_options,
    check_friction_drift,
    check_hybrid_options,
    check_hybrid_record,
)
from ..clock import Clock, clock_of
from ..errors import RigError
from ..link.codec import ST_HOLD, ST_UNDERRUN
from ..playback.bridge import Bridge, BridgeOptions, Progress, run_on_bus
from ..playback.run import RunState
from ..playback.source import SetpointSource, StreamControl
from ..rig import RigDescription, RigSource, load_rig
from ..safety import Motion
from ..schedules import Protocol
from ..sinks import MeasurementSink
from ..twin import AccelerationWindow, BearingSource, bearing_spec, element
from .scheme import (
    ENERGY_TERMS,
    extrapolate,
    extrapolation_weights,
)
from .structures import HybridStructure, check_rehearsal, load_hybrid_structure

COMPENSATIONS = ("none", "polynomial", "model")
#: the status bit as a plain int: ``int & IntFlag`` goes through the enum's ``__rand__`` (about
#: 1 us, per measurement at 2 kHz)
_UNDERRUN = int(ST_UNDERRUN)
#: a measurement of the rig's own motion (extrapolating, stopping or holding without the
#: stream): the divergence monitor keeps its mean and judges it at the next measurement of the
#: stream, so that a rig that stopped on its own ends the test as ``underrun``, its cause
_RIGS_OWN = int(ST_UNDERRUN) | int(ST_HOLD)


@dataclass
class HybridOptions:
    """The test's settings (SI). ``divergence_N`` None: half of ``mu_high W`` of the model."""

    rate: float = 1000.0
    time_scale: float = 1.0
    compensation: str = "model"
    look_ahead_s: float | None = None  # default: one sample
    lead_s: float = 0.0  # extra extrapolation for the actuator's lag [s of rig time]
    actuator_inverse: bool = False  # also invert the rig's actuator model in the command
    order: int = 3  # degree of the command extrapolation
    divergence_N: float | None = None
    divergence_window_s: float = 0.05
    accel_window_s: float = 0.004
    estimator_s: float = 0.02  # the twin's platen estimate: filter of the measured residual
    duration_s: float | None = None  # of the record (default: all of it)
    scale: float = 1.0  # ground-motion scale factor


@dataclass
class HybridSetup:
    """Everything fixed before the test: the structure (:class:`~rig_bridge.hybrid.structures.
    HybridStructure`), the model bearing, the record at the test's step ``h`` [s], the
    monolithic reference (``reference``, a :class:`~rig_bridge.hybrid.structures.Reference`),
    the rehearsal's results and the protocol of its commands at the rig's ticks (the limit
    check)."""

    model: HybridStructure
    spec: BearingSpec
    options: HybridOptions
    h: float
    ag: np.ndarray
    reference: Any
    protocol: Protocol | None
    record: str
    omega_max: float
    h_max: float
    divergence_N: float
    rehearsal: dict[str, Any] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return int(self.ag.size)

    @property
    def structure(self) -> Structure | None:
        """The stick model's structure (None for an FMU or OpenSees structure)."""
        return getattr(self.model, "structure", None)


def prepare(structure: HybridStructure | Structure | str | Path | Mapping[str, Any],
            ground_motion: GroundMotion | str | Path, bearing: BearingSource,
            options: HybridOptions | None = None, rig: RigSource = None,
            structure_params: Mapping[str, Any] | None = None,
            bearing_fmu: str | Path | None = None) -> HybridSetup:
    """The :class:`HybridSetup` of a test: the structure (the stick JSON, an FMU or SSP, an
    OpenSees model file: :func:`~rig_bridge.hybrid.structures.load_hybrid_structure`;
    ``structure_params`` an FMU's parameters, ``bearing_fmu`` the native bearing FMU of its
    reference), the record resampled (linearly) at ``h = 1 /
    (rate time_scale)``, the monolithic reference on it, the stability check, the rehearsal on
    ``rig`` with the model as the specimen (:func:`rehearse`) and the protocol for the limit
    check: the rehearsal's commands, then the rig's stop at the end of the stream (the
    controlled stop's deceleration, half of the rig's a_max)."""
    o = options or HybridOptions()
    if o.compensation not in COMPENSATIONS:
        raise RigError(f"compensation: {o.compensation!r} is none of {', '.join(COMPENSATIONS)}")
    rigd = load_rig(rig)
    check_hybrid_options(o, rigd.limits)  # every setting, before anything is computed or sent
    spec = bearing_spec(bearing)
    gm = ground_motion if isinstance(ground_motion, GroundMotion) else load_ground_motion(
        ground_motion)
    if o.scale != 1.0:
        gm = gm.scaled(o.scale)
    if o.duration_s is not None:
        gm = gm.truncated(o.duration_s)
    check_hybrid_record(int(np.size(gm.ag_x)), float(gm.duration), o, gm.name or "the record")
    model = load_hybrid_structure(structure, spec, structure_params, bearing_fmu)
    h = 1.0 / (o.rate * o.time_scale)
    t = np.arange(int(math.floor(gm.duration / h + 1e-9)) + 1) * h
    ag = np.interp(t, gm.t, gm.ag_x)
    W = model.weight_per_bearing
    wmax, hmax = model.stability(spec, h)
    if h >= hmax:
        raise RigError(f"the explicit scheme is unstable at h = {h * 1e3:.3g} ms: the limit with"
                       f" the bearings' initial stiffness is {hmax * 1e3:.3g} ms (raise the rate"
                       " or the time scale)")
    ref = model.reference(spec, GroundMotion(h, ag, name=gm.name))
    mu = max(float(getattr(r.friction, "mu_high", 0.1)) for r in spec.rings)
    div = o.divergence_N if o.divergence_N is not None else 0.5 * mu * W
    name = f"hybrid {model.name or 'building'} / {gm.name or 'record'}"
    setup = HybridSetup(model, spec, o, h, ag, ref, None, gm.name, wmax, hmax, div)
    core = rehearse(setup, rigd)  # the model as the specimen
    summ = core.summary()
    if model.kind != "stick":  # no stability limit of its own: the rehearsal is the check
        check_rehearsal(summ["peak_target_m"], summ["reference_peak_m"], model.kind)
    setup.rehearsal = {f"rehearsal_{k}": v for k, v in summ.items() if k in _REHEARSAL_KEYS}
    ux = _with_stop(core.cmd, o.rate, 0.5 * rigd.limits.a_max_m_s2)
    n = ux.size
    setup.protocol = Protocol(
        name=name, description={"type": "hybrid", "structure": model.describe(), "record": gm.name,
                                "time_scale": o.time_scale, "compensation": o.compensation,
                                "scale": o.scale},
        rate=o.rate, t=np.arange(n) / o.rate, ux=ux, uy=np.zeros(n), W=np.full(n, W),
        cycle=np.zeros(n, dtype=int),
        notes=["the commands of the rehearsal (the model as the specimen), then the rig's stop"])
    return setup


#: The rehearsal's results kept in a test's summary (prefixed ``rehearsal_``).
_REHEARSAL_KEYS = ("peak_applied_m", "peak_error", "rms_over_peak_applied", "energy_error",
                   "twin_rms_over_peak", "divergence_max_N")


def _with_stop(u: np.ndarray, rate: float, decel: float) -> np.ndarray:
    """``u`` [m] sampled at ``rate`` [Hz], then decelerated at ``decel`` [m/s^2] to rest."""
    dt = 1.0 / rate
    v = (u[-1] - u[-2]) / dt if u.size > 1 else 0.0
    n = int(math.ceil(abs(v) / (decel * dt)))
    if n == 0:
        return u
    k = np.arange(1, n + 1)
    sp = np.maximum(abs(v) - decel * dt * k, 0.0)
    return np.concatenate([u, u[-1] + math.copysign(1.0, v) * np.cumsum(sp) * dt])


class HybridCore:
    """The test's state from measurement to command (no I/O): the integrator, the twin, the
    commands per tick (``cmd``), and the histories of the summary."""

    def __init__(self, setup: HybridSetup, rig: RigDescription, look_ahead: int,
                 kernel: bool = True) -> None:
        o = setup.options
        self.s = setup
        self.effects = rig.effects
        act = rig.actuator
        self._wn = 2 * math.pi * act.bandwidth_Hz
        self._z = act.damping
        self._dt = 1.0 / o.rate
        self.desired = np.zeros(setup.n_steps)  # the position wanted at each tick [m]
        self.invert = o.actuator_inverse and o.compensation != "none"
        self.W = setup.model.weight_per_bearing
        self.nb = setup.model.n_bearings
        self.L = look_ahead
        self.mode = o.compensation
        self.scale = o.time_scale
        self.scheme = setup.model.stepper(setup.spec, setup.h, setup.ag, kernel)
        self.twin = element(setup.spec, self.W, kernel)  # along the measured path
        self.twin_target = element(setup.spec, self.W, kernel)  # along the targets
        self.acc = AccelerationWindow(1.0 / o.rate, o.accel_window_s)
        n = setup.n_steps
        self.cmd = np.zeros(n)
        self.target = np.zeros(n)
        self.u_meas = np.full(n, np.nan)
        self.f_meas = np.full(n, np.nan)
        self.f_used = np.zeros(n)
        self.f_pred = np.full(n, np.nan)
        self.lead = o.lead_s * o.rate
        self._w = {s: extrapolation_weights(o.order, s + self.lead) for s in range(look_ahead + 1)}
        self._alpha = min(1.0, 1.0 / (o.divergence_window_s * o.rate))
        self.divergence = 0.0
        self.divergence_max = 0.0
        self.offset = 0.0  # last measured - twin force [N]
        self.prediction: dict[str, Any] = {}  # the last /twin/prediction record
        # the platen estimate (:meth:`_estimate`): actuator model state, filtered residuals
        self._xm = self._vm = self._eu = self._ev = 0.0
        self._xm_tick = 0
        self._raw_until = -1  # on the raw measurement up to this tick (an underrun's blend)
        self._flagged = 0  # consecutive measurements flagged underrun
        self._est_alpha = min(1.0, 1.0 / (o.estimator_s * o.rate)) if o.estimator_s > 0 else 1.0
        self.E_error = 0.0
        self.n = 0  # steps completed
        self.target[1] = float(self.scheme.target()) if n > 1 else 0.0
        self.ready = 0
        for k in range(1, min(n, look_ahead + 2)):
            self._command(k, 1)

    def _command(self, k: int, m: int) -> None:
        """The command of tick ``k`` from the targets up to step ``m``."""
        if self.mode == "none":
            x = self.target[max(0, min(k - self.L, m))]
        else:
            lo = max(0, m - 3)
            x = extrapolate(self.target[lo:m + 1].tolist(), self._w[k - m])
        self.desired[k] = x
        if self.invert and k >= 2:
            x = self._servo_inverse(k)
        self.cmd[k] = x
        self.ready = k

    def _servo_inverse(self, k: int) -> float:
        """The command of tick ``k`` that brings the rig's actuator model (2nd-order servo with
        velocity feed-forward, the rig description's ``actuator``; semi-implicit Euler at the
        rig's period) onto the desired positions: exact for that model, stable (the command's
        own pole is ``1 / (1 + wn dt / (2 zeta))``)."""
        p, c, dt, wn, z = self.desired, self.cmd, self._dt, self._wn, self._z
        v1 = (p[k - 1] - p[k - 2]) / dt
        a = ((p[k] - p[k - 1]) / dt - v1) / dt
        return (a + wn * wn * p[k - 1] + 2 * z * wn * (c[k - 1] / dt + v1)) / (
            wn * wn + 2 * z * wn / dt)

    def observe(self, j: int, m: dict[str, Any], estimate: bool = True) -> tuple[float, float]:
        """The twin on measurement ``m`` of tick ``j`` (its measured kinematics): ``(measured
        bearing force, the twin's)`` [N], the divergence updated and the ``/twin/prediction``
        record in :attr:`prediction`. ``estimate`` False (the test has stopped: the commands
        are the bridge's stop, not :attr:`cmd`): on the raw measurement."""
        v, Wm = m["vx"], m["W"]
        ax, _ = self.acc.update(j, v, 0.0)
        frx = self.effects.force(v, 0.0, ax, 0.0, Wm)[0]
        fb = m["Fx"] - frx
        if int(m.get("status", 0)) & _UNDERRUN:  # the rig plays its own extrapolation
            self._flagged += 1  # and then blends back onto the stream
            self._raw_until = j + max(10, 5 * self._flagged)
        else:
            self._flagged = 0
        u_est, v_est = (self._estimate(j, m["ux"], v)
                        if estimate and j < self.cmd.size and j > self._raw_until
                        else self._reseed(j, m["ux"], v))
        pr = self.twin.set_trial(u_est, 0.0, v_est, 0.0, Wm)
        self.twin.commit()
        self.divergence += self._alpha * (abs(fb - pr.Fx) - self.divergence)
        self.divergence_max = max(self.divergence_max, self.divergence)
        self.prediction = Prediction(seq=j, Fx=float(pr.Fx), Fy=0.0, N=float(pr.N),
                                     mu=float(pr.mu), r=float(pr.r), Fx_total=pr.Fx + frx,
                                     Fy_total=0.0).to_message()
        return fb, float(pr.Fx)

    def _reseed(self, j: int, u: float, v: float) -> tuple[float, float]:
        """The raw measurement, and the estimate restarted from it (the rig did not play the
        commands: an underrun and the blend after it, or the test's stop)."""
        self._xm, self._vm, self._xm_tick = u, v, j
        self._eu = self._ev = 0.0
        return u, v

    def _estimate(self, j: int, u: float, v: float) -> tuple[float, float]:
        """The platen's displacement and velocity at tick ``j`` for the twin's measured path:
        the rig description's actuator model driven by the commands (:meth:`_servo_inverse`'s
        model), corrected by the measured ``u`` [m], ``v`` [m/s] through a first-order filter
        of ``estimator_s``: the model's dynamics with the measurement's level, without the
        sensor noise that the pre-sliding stiffness would turn into force (1 um: 8.6 kN). After
        a measurement flagged underrun the rig plays its own extrapolation and then blends back
        onto the stream: the raw measurement meanwhile and for five times as many ticks as were
        flagged (at least 10) after it (:meth:`_reseed`)."""
        if self._est_alpha >= 1.0:
            return u, v
        dt, wn, z = self._dt, self._wn, self._z
        xm, vm, k = self._xm, self._vm, self._xm_tick
        while k < j:  # the servo over the periods up to tick j (commands k + 1 .. j)
            c1, c0 = self.cmd[k + 1], self.cmd[k]
            a = wn * wn * (c1 - xm) + 2 * z * wn * ((c1 - c0) / dt - vm)
            vm += a * dt
            xm += vm * dt
            k += 1
        self._xm, self._vm, self._xm_tick = xm, vm, k
        al = self._est_alpha
        self._eu += al * (u - xm - self._eu)
        self._ev += al * (v - vm - self._ev)
        return xm + self._eu, vm + self._ev

    def step(self, j: int, m: dict[str, Any] | None) -> dict[str, Any]:
        """Complete step ``j`` with measurement ``m`` of tick ``j`` (None: it was lost), predict
        ``j + 1``, command tick ``j + 1 + look_ahead``; returns the ``/hybrid/state`` record.
        (Plain floats out of the history arrays: numpy scalars cost several times as much per
        operation, and the log's writer would convert each of them.)"""
        sch, W = self.scheme, self.W
        d = float(self.target[j])
        vt = sch.target_velocity() / self.scale  # rig velocity of the target
        fb = fp = math.nan
        if m is not None:
            u, Wm = m["ux"], m["W"]
            if self.mode == "model":
                ft = self.twin_target.set_trial(d, 0.0, vt, 0.0, Wm).Fx
                self.twin_target.commit()
            fb, fp = self.observe(j, m)
            r = fb + (ft - fp) if self.mode == "model" else fb
            self.offset = fb - fp
            if j > 0:
                f0 = float(self.f_meas[j - 1])
                if f0 == f0:
                    du = (u - float(self.u_meas[j - 1])) - (d - float(self.target[j - 1]))
                    self.E_error += self.nb * 0.5 * (fb + f0) * du
            self.u_meas[j], self.f_meas[j], self.f_pred[j] = u, fb, fp
        elif self.mode == "model":
            r = self.twin_target.set_trial(d, 0.0, vt, 0.0, W).Fx + self.offset
            self.twin_target.commit()
        else:
            r = float(self.f_used[j - 1])
        self.f_used[j] = r
        ag = float(self.s.ag[j])
        if j > 0:  # step 0 is the state at rest
            sch.advance(j, r)
        self.n = j
        n = self.target.size
        if j + 1 < n:
            self.target[j + 1] = sch.target()
        if j + 1 + self.L < n:
            self._command(j + 1 + self.L, j + 1)
        else:
            self.ready = n  # asking for tick n ends the stream
        E = sch.energies()
        return HybridState(seq=j, t=j * self.s.h, ag=ag, u_floors=list(sch.levels()),
                           ux_target=d,
                           ux_command=float(self.cmd[j]),
                           ux_measured=m["ux"] if m else math.nan, Fx_measured=fb, Fx_used=r,
                           Fx_predicted=fp, divergence=self.divergence, E_error=self.E_error,
                           **dict(zip(ENERGY_TERMS, E, strict=True))).to_message()

    def diverged(self) -> bool:
        """The divergence stop: the running mean of |measured - twin| [N] beyond the threshold,
        or not a number (a non-finite force measured or predicted): fail-safe, a NaN stops the
        test instead of disabling the comparison."""
        return not self.divergence <= self.s.divergence_N

    def history(self) -> dict[str, np.ndarray]:
        """The completed steps as arrays (``vfs hybrid --plot``,
        :func:`bearing_model.io.plots.plot_hybrid`): record time ``t`` [s], the displacement the
        structure wanted ``target``, the ``command``, ``u_measured`` [m] (NaN: lost), the
        forces ``F_measured``, ``F_used`` and ``F_twin`` [N], and ``u_reference`` [m], the
        monolithic analysis with the model bearing."""
        n = self.n + 1
        return {"t": np.arange(n) * self.s.h, "target": self.target[:n],
                "command": self.cmd[:n], "u_measured": self.u_meas[:n],
                "F_measured": self.f_meas[:n], "F_used": self.f_used[:n],
                "F_twin": self.f_pred[:n],
                "u_reference": np.asarray(self.s.reference.history["ux"])[:n]}

    def summary(self) -> dict[str, Any]:
        """Against the monolithic analysis: peaks, RMS/peak of the applied (measured) and the
        target isolator displacement, energies, the twin's error, the tracking delays."""
        s, n = self.s, self.n + 1
        ref = s.reference
        ru = np.asarray(ref.history["ux"])[:n]
        pk = float(np.max(np.abs(ru))) if n else math.nan
        um = self.u_meas[:n]
        ok = np.isfinite(um)
        out: dict[str, Any] = {
            "hybrid_steps": n, "hybrid_n_steps": s.n_steps, "time_scale": s.options.time_scale,
            "compensation": self.mode, "h_s": s.h, "h_max_s": s.h_max,
            "omega_max_rad_s": s.omega_max, "reference_peak_m": pk,
            "peak_applied_m": float(np.nanmax(np.abs(um))) if ok.any() else math.nan,
            "peak_target_m": float(np.max(np.abs(self.target[:n]))),
        }
        out["peak_error"] = out["peak_applied_m"] / pk - 1.0 if pk > 0 else math.nan
        out["rms_over_peak_applied"] = (float(np.sqrt(np.mean((um[ok] - ru[ok]) ** 2))) / pk
                                        if ok.any() and pk > 0 else math.nan)
        out["rms_over_peak_target"] = (float(np.sqrt(np.mean((self.target[:n] - ru) ** 2))) / pk
                                       if pk > 0 else math.nan)
        E = dict(zip(ENERGY_TERMS, self.scheme.energies(), strict=True))
        hist = ref.history
        Eref = float(np.asarray(hist["E_input"])[n - 1]) if "E_input" in hist else math.nan
        Ebref = float(np.asarray(hist["E_bearing"])[n - 1]) if "E_bearing" in hist else math.nan
        out.update({k: float(v) for k, v in E.items() if math.isfinite(v)})
        out["E_error"] = self.E_error
        out["structure"], out["reference"] = s.model.kind, ref.what
        if math.isfinite(Eref):  # an external structure gives the bearing's work only
            out["reference_E_input"], out["reference_E_bearing"] = Eref, Ebref
        if Eref > 0:
            out["energy_error"] = (E["E_bearing"] - Ebref) / Eref
            out["input_energy_error"] = (E["E_input"] - Eref) / Eref
            out["tracking_energy_error"] = self.E_error / Eref
            out["balance_residual"] = E["E_residual"] / Eref
        fm, fp = self.f_meas[:n], self.f_pred[:n]
        okf = np.isfinite(fm) & np.isfinite(fp)
        fpk = float(np.max(np.abs(fm[okf]))) if okf.any() else math.nan
        out["twin_rms_over_peak"] = (float(np.sqrt(np.mean((fm[okf] - fp[okf]) ** 2))) / fpk
                                     if okf.any() and fpk > 0 else math.nan)
        out["divergence_max_N"], out["divergence_N"] = self.divergence_max, s.divergence_N
        out["tracking_delay_ms"] = 1e3 * tracking_delay(self.cmd[:n], um, 1 / s.options.rate)
        out["target_delay_ms"] = 1e3 * tracking_delay(self.target[:n], um, 1 / s.options.rate)
        return out


def tracking_delay(cmd: np.ndarray, meas: np.ndarray, dt: float, lags: range = range(-5, 21)
                   ) -> float:
    """The delay [s] that best aligns ``meas`` with ``cmd`` (least squares over the sample
    ``lags``, refined by a parabola; NaN samples ignored; negative: the measurement leads)."""
    ok = np.isfinite(meas)
    if ok.sum() < 100:
        return math.nan
    idx = np.arange(cmd.size)
    err = []
    for lag in lags:
        sel = ok & (idx >= lag) & (idx - lag < cmd.size)
        err.append(float(np.mean((meas[sel] - cmd[idx[sel] - lag]) ** 2)))
    i = int(np.argmin(err))
    frac = 0.0
    if 0 < i < len(err) - 1:
        den = err[i - 1] - 2 * err[i] + err[i + 1]
        frac = 0.5 * (err[i - 1] - err[i + 1]) / den if den > 0 else 0.0
    return (lags[i] + frac) * dt


class HybridMotion(Motion):
    """The commanded motion of a hybrid test: in mode ``run`` the command of the tick from
    :class:`HybridCore`; the bridge's controlled stop and hold as in replay."""

    __slots__ = ("core",)

    def __init__(self, core: HybridCore, protocol: Protocol, decel: float, dt: float,
                 hold_ticks: int) -> None:
        super().__init__(protocol, decel, dt, hold_ticks)
        self.core = core

    def advance(self, mode: str, k: int) -> tuple[str, int] | None:
        if mode != "run":
            return super().advance(mode, k)
        if k >= self.core.cmd.size:
            return None
        x = float(self.core.cmd[k])
        self.vel = [(x - self.cmd[0]) / self._dt, 0.0]
        self.cmd = [x, 0.0, self.cmd[2]]
        return mode, 0


class HybridSource(SetpointSource):
    """The hybrid test ``setup`` on the rig ``rig`` as the bridge's
    :class:`~rig_bridge.playback.source.SetpointSource`: the setpoints computed live from each
    measurement (module docstring) by a :class:`HybridCore` made per run, the seeds of the
    stream from its first targets, ``/hybrid/state`` logged per step, the test's fields in the
    summary. The core is the twin: the bridge's own does not run."""

    log_topics = HYBRID_TOPICS

    def __init__(self, setup: HybridSetup, rig: RigDescription) -> None:
        assert setup.protocol is not None
        super().__init__(setup.protocol)
        self.setup = setup
        self.rig = rig
        self.core: HybridCore | None = None  # the last run's

    @property
    def limit_protocol(self) -> Protocol:
        """The limit check takes a protocol that starts and ends at rest at 0; a test ends where
        the building is: checked as the protocol followed by its mirror image, which has the
        same peaks (the first occurrence is the one named) and returns to 0 at rest."""
        p = self.protocol
        n = p.n_steps
        return replace(p, t=np.arange(2 * n) / p.rate, ux=np.concatenate([p.ux, p.ux[::-1]]),
                       uy=np.zeros(2 * n), W=np.concatenate([p.W, p.W]),
                       cycle=np.zeros(2 * n, dtype=int))

    def new_run(self, look_ahead: int, stop_decel: float, dt: float, hold_ticks: int,
                kernel: bool) -> Motion:
        self.core = core = HybridCore(self.setup, self.rig, look_ahead, kernel)
        return HybridMotion(core, self.protocol, stop_decel, dt, hold_ticks)

    def metadata(self) -> dict[str, dict[str, Any]]:
        s = self.setup
        return {"hybrid": {
            "structure": json.dumps(s.model.describe()), "record": s.record,
            "n_bearings": s.model.n_bearings, "weight_per_bearing_N":
            s.model.weight_per_bearing, "h_s": s.h, "h_max_s": s.h_max,
            "time_scale": s.options.time_scale, "compensation": s.options.compensation,
            "integrator": s.model.integrator, "reference": s.reference.what,
            "divergence_N": s.divergence_N, "lead_s": s.options.lead_s,
            "scale": s.options.scale}}

    def available(self, target: int) -> int:
        assert self.core is not None
        return min(target, self.core.ready)

    def measured(self, ctl: StreamControl, st: RunState, prev: int, meas: dict[str, Any],
                 t_rx: float) -> bool:
        """At once: the step (or only the twin once the test has stopped), the log
        (measurement, the twin's prediction, the step) and the next command."""
        core = self.core
        assert core is not None
        S = meas["seq"]
        rec_sinks = st.records
        if rec_sinks:
            rec_sinks.log(MEASUREMENT_TOPIC, meas, rec_sinks.times.to_ns(t_rx), ctl.rig_ns(st, S))
        run = st.mode == "run" and S < core.cmd.size
        recs = []
        if run:
            recs = [core.step(j, meas if j == S else None) for j in range(prev + 1, S + 1)]
        else:
            core.observe(S, meas, estimate=False)
        pred = core.prediction
        errors = st.twin.errors
        errors.measured(meas["Fx"], meas["Fy"])
        errors.compare(meas["Fx"], meas["Fy"], pred["Fx"], 0.0, pred["Fx_total"], 0.0)
        if rec_sinks:
            now_ns = rec_sinks.times.now_ns()
            rec_sinks.log(PREDICTION_TOPIC, pred, now_ns, ctl.rig_ns(st, S))
            for rec in recs:
                rec_sinks.log(HYBRID_TOPIC, rec, now_ns, ctl.rig_ns(st, rec["seq"]))
        if not run:
            return True
        if core.diverged() and not int(meas.get("status", 0)) & _RIGS_OWN:
            ctl.controlled_stop(st, EndReason.DIVERGENCE, "measured force departs from the"
                                f" twin's by {core.divergence:.4g} N on average (threshold"
                                f" {self.setup.divergence_N:.4g} N)",
                                {"divergence_N": core.divergence, "seq": S})
            return True
        if not st.stream_done and st.clock is not None:
            ctl.send_upto(st, core.ready)
        return True

    def finish(self, st: RunState, sinks: MeasurementSink) -> dict[str, Any]:
        """The core's summary (:meth:`HybridCore.summary`) and the rehearsal's, also the log's
        ``hybrid_summary`` metadata."""
        if self.core is not None:
            self.core.scheme.close()
        extra = self.core.summary() if self.core is not None else {}
        extra.update(self.setup.rehearsal)
        if st.records:
            sinks.add_metadata("hybrid_summary", {k: v for k, v in extra.items()
                                                  if isinstance(v, (int, float, str))})
        return extra


def hybrid_bridge(bus: can.BusABC, setup: HybridSetup, rig: RigDescription,
                  options: BridgeOptions, log_path: str | None = None,
                  progress: Progress | None = None, bus_info: dict[str, str] | None = None,
                  specimen_meta: dict[str, Any] | None = None, clock: Clock | None = None
                  ) -> Bridge:
    """The :class:`~rig_bridge.playback.bridge.Bridge` of the hybrid test ``setup``: its
    source a :class:`HybridSource` (``bridge.source.core`` the last run's core)."""
    return Bridge(bus, HybridSource(setup, rig), setup.spec, rig, options, log_path, progress,
                  bus_info, specimen_meta, clock=clock)


def hybrid_options(setup: HybridSetup, rig: Any, bridge_options: BridgeOptions | Mapping[str, Any]
                   | None = None) -> BridgeOptions:
    """The bridge options of a hybrid test: the test's rate, a look-ahead of one sample unless
    given."""
    o = setup.options
    la = o.look_ahead_s if o.look_ahead_s is not None else 1.0 / o.rate
    if isinstance(bridge_options, BridgeOptions):
        bo = bridge_options
        if o.look_ahead_s is not None:
            bo.look_ahead_s = la
    else:
        kw: dict[str, Any] = {"look_ahead_s": la}
        bo = BridgeOptions(**(kw | dict(bridge_options or {})))
    bo.rate = o.rate
    rigd = load_rig(rig)
    check_bridge_options(bo, rigd.limits, rigd.controller.capacity)  # before a bus is opened
    return bo


def run_hybrid(structure: Any, ground_motion: Any, bearing: BearingSource, *,
               options: HybridOptions | None = None, rig: RigSource = None,
               log: str | Path | None = None, bus: can.BusABC | None = None,
               interface: str | None = None, channel: str | None = None,
               bridge_options: BridgeOptions | Mapping[str, Any] | None = None,
               progress: Progress | None = None, setup: HybridSetup | None = None,
               clock: Clock | None = None) -> dict[str, Any]:
    """A hybrid test on a rig over CAN (``bus``, else one opened from ``interface`` /
    ``channel`` and shut down at the end); returns the bridge summary plus the hybrid fields
    (:meth:`HybridCore.summary`). ``clock``: what the bridge keeps time by
    (:mod:`rig_bridge.clock`; the real one by default; a virtual one only with a simulated rig
    on the same clock in this process)."""
    s = setup or prepare(structure, ground_motion, bearing, options, rig)
    rigd = load_rig(rig)
    bo = hybrid_options(s, rigd, bridge_options)
    c = clock_of(clock)
    return run_on_bus(lambda b: hybrid_bridge(b, s, rigd, bo, str(log) if log else None, progress,
                                              {"interface": interface or "",
                                               "channel": channel or "", "clock": c.name},
                                              clock=c),
                      bus, interface, channel, fd=bo.fd)


def rehearse(setup: HybridSetup, rig: RigSource = None, specimen: BearingSource | None = None,
             *, friction_drift: float = 0.0, seed: int = 1) -> HybridCore:
    """The test against the simulated rig's physics (:class:`rig_bridge.sim.simulator.RigPhysics`:
    actuator, rig effects, noise, the specimen, by default the model) in this process, tick by
    tick in lockstep with the integrator (faster than real time, no bus, deterministic): the
    commands and the result the real test should show with the stream on time. Returns the
    core (:meth:`HybridCore.summary`, its ``cmd``)."""
    import random

    from ..sim.simulator import RigPhysics

    check_friction_drift(friction_drift)
    rigd = load_rig(rig)
    bo = hybrid_options(setup, rigd, None)
    look = max(1, int(round(bo.look_ahead_s * setup.options.rate)))
    core = HybridCore(setup, rigd, look)
    W = setup.model.weight_per_bearing
    true = bearing_spec(specimen) if specimen is not None else setup.spec
    ph = RigPhysics(true, rigd, W, random.Random(seed), friction_drift)
    dt = 1.0 / setup.options.rate
    prev = 0.0
    n = setup.n_steps
    try:
        for j in range(n):
            core.step(j, ph.measure())
            if core.diverged():
                break
            if j + 1 < n:
                c = float(core.cmd[j + 1])
                ph.step((c, 0.0), ((c - prev) / dt, 0.0), W, dt)
                prev = c
    finally:
        core.scheme.close()
    return core


__all__ = ["COMPENSATIONS", "HybridCore", "HybridMotion", "HybridOptions", "HybridSetup",
           "HybridSource", "hybrid_bridge", "hybrid_options", "prepare", "rehearse", "run_hybrid",
           "tracking_delay"]
