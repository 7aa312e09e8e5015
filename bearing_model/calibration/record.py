"""The calibration's record type: a bearing test with the bearing's own force, and its
preparation for the fit (smoothing, velocity-displacement fusion, projection onto the line of a
straight test). A rig log becomes a record through :meth:`Record.from_log` (rig effects removed,
:mod:`.rig_effects`); :class:`CalibrationLog` is a rig log with those steps as methods.

Units: SI (m, m/s, N, s); W positive in compression.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.rig_log import SAMPLE_FIELDS, RigLog, Samples
from .rig_effects import bearing_force, platen_acceleration
from .smoothing import smooth

#: The fields the preparation smooths (not the forces).
_KINEMATICS = ("ux", "uy", "vx", "vy", "W")


@dataclass
class Record(Samples):
    """A bearing test (:class:`~bearing_model.io.rig_log.Samples`, arrays of equal length ``n``,
    SI) whose horizontal force ``Fx, Fy`` [N] is the bearing's own (rig effects removed):
    time ``t`` [s], slider displacement ``ux, uy`` [m] and velocity ``vx, vy`` [m/s], vertical
    load ``W`` [N, compression positive]. ``weight`` [N] is the nominal vertical load (k_init);
    ``cycle`` the protocol cycle number per sample (0 outside cycles), if known; ``meta`` says
    where the record came from and what was done to it."""

    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        for name in SAMPLE_FIELDS:
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (n,):
                raise InputError(f"length {a.shape} differs from t ({n})", field=name)
            bad = np.nonzero(~np.isfinite(a))[0]
            if bad.size:
                raise InputError(f"value is {a[bad[0]]}", row=int(bad[0]) + 1, field=name)
            setattr(self, name, a)
        if n > 1 and not np.all(np.diff(self.t) > 0):
            i = int(np.nonzero(~(np.diff(self.t) > 0))[0][0])
            raise InputError("time does not increase", row=i + 2, field="t")

    def take(self, index: np.ndarray) -> Record:
        """The record at the samples ``index`` (ascending indices): the test of those samples
        only (a long test's selection for the fit, :func:`.cycles.fit_selection`)."""
        return Record(t=self.t[index], ux=self.ux[index], uy=self.uy[index],
                      vx=self.vx[index], vy=self.vy[index], W=self.W[index],
                      Fx=self.Fx[index], Fy=self.Fy[index], weight=self.weight,
                      cycle=None if self.cycle is None else np.asarray(self.cycle)[index],
                      meta=dict(self.meta))

    @property
    def bidirectional(self) -> bool:
        return bool(np.any(self.uy != 0.0) or np.any(self.vy != 0.0))

    @property
    def nominal_weight(self) -> float:
        return float(self.weight) if self.weight else float(np.median(self.W))

    def smoothed(self, window_s: float) -> Record:
        """A copy whose kinematics and vertical load (not the forces) are smoothed with a
        Savitzky-Golay filter (cubic, ``window_s`` [s]); sensor noise in ``u`` would otherwise make
        the re-simulated element stick and slip spuriously near reversals."""
        if window_s <= 0:
            return self
        sm = {k: smooth(self.t, getattr(self, k), window_s) for k in _KINEMATICS}
        return Record(t=self.t, Fx=self.Fx, Fy=self.Fy, weight=self.weight, cycle=self.cycle,
                      meta=dict(self.meta), **sm)

    def fused(self, window_s: float = 0.2, smooth_s: float = 0.005, max_gap_s: float = 0.02
              ) -> Record:
        """A copy whose displacement fuses the measured velocity and displacement (a
        complementary filter): ``u_f = U + S(u - U)`` with ``U`` the running integral of the
        measured velocity and ``S`` a Savitzky-Golay smoother over ``window_s`` [s]. Increments
        then carry the velocity sensor's small noise (``sigma_v dt`` per sample) and the level the
        displacement sensor's, averaged over the window. Velocity and W are smoothed over
        ``smooth_s``. The velocity is integrated across short ``seq`` gaps (frame loss) but not
        across gaps longer than ``max_gap_s`` [s]; runs between those shorter than twice the
        window keep the plain smoothing. Use only when the measured
        velocity is the derivative of the measured displacement (checked by :meth:`prepared`)."""
        out = {k: smooth(self.t, getattr(self, k), smooth_s) if smooth_s > 0 else
               getattr(self, k).copy() for k in _KINEMATICS}
        dt = np.diff(self.t)
        med = float(np.median(dt)) if dt.size else 0.0
        cuts = np.nonzero(dt > max(1.5 * med, max_gap_s))[0] + 1
        bounds = [0, *cuts.tolist(), self.n]
        for u_name, v_name in (("ux", "vx"), ("uy", "vy")):
            u = getattr(self, u_name)
            v = getattr(self, v_name)
            if not np.any(u) and not np.any(v):
                continue
            for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                if (b - a) * med < 2 * window_s:
                    continue
                tt = self.t[a:b]
                U = np.concatenate(([0.0], np.cumsum(0.5 * (v[a + 1:b] + v[a:b - 1])
                                                     * np.diff(tt))))
                out[u_name][a:b] = U + smooth(tt, u[a:b] - U, window_s)
        return Record(t=self.t, Fx=self.Fx, Fy=self.Fy, weight=self.weight, cycle=self.cycle,
                      meta=dict(self.meta), **out)

    def velocity_consistent(self, tol: float = 0.02) -> bool:
        """True when the measured velocity is the time derivative of the measured displacement
        (regression slope of du/dt on v within ``tol`` of 1 on each moving axis)."""
        for u, v in ((self.ux, self.vx), (self.uy, self.vy)):
            if float(np.ptp(u)) < 1e-3:
                continue
            du = np.gradient(u, self.t)
            vv = float(np.dot(v, v))
            if vv <= 0 or abs(float(np.dot(du, v)) / vv - 1.0) > tol:
                return False
        return True

    def projected(self, tol: float = 0.01) -> Record:
        """For a test along one straight line (transverse displacement below ``tol`` x the
        stroke, as with sensor noise only), the record along that line: ``u = ux cos(th) +
        uy sin(th)`` etc., with ``uy = vy = Fy = 0`` (the bearing is axisymmetric). Otherwise the
        record itself."""
        if not self.bidirectional:
            return self
        U = np.vstack([self.ux, self.uy])
        w, vec = np.linalg.eigh(U @ U.T)
        cx, cy = vec[:, int(np.argmax(w))]
        major = np.abs(cx * self.ux + cy * self.uy)
        minor = np.abs(-cy * self.ux + cx * self.uy)
        if float(np.max(minor)) > tol * float(np.max(major)):
            return self
        if cx < 0:
            cx, cy = -cx, -cy
        z = np.zeros_like(self.ux)
        meta = dict(self.meta)
        meta["projected_direction_deg"] = float(np.degrees(np.arctan2(cy, cx)))
        return Record(t=self.t, ux=cx * self.ux + cy * self.uy, uy=z,
                      vx=cx * self.vx + cy * self.vy, vy=z, W=self.W,
                      Fx=cx * self.Fx + cy * self.Fy, Fy=z, weight=self.weight,
                      cycle=self.cycle, meta=meta)

    def prepared(self, smooth_s: float = 0.0, project: bool = True, fuse: bool | None = None,
                 fuse_window_s: float = 0.2) -> Record:
        """What the fit re-simulates: :meth:`projected` (if ``project``), then :meth:`fused`
        (``fuse`` True, or None = when :meth:`velocity_consistent`) with velocity/W smoothing
        ``smooth_s``, else :meth:`smoothed` over ``smooth_s``."""
        rec = self.projected() if project else self
        if fuse is None:
            fuse = rec.velocity_consistent()
        if fuse:
            out = rec.fused(fuse_window_s, smooth_s)
            out.meta["kinematics"] = f"fused (window {fuse_window_s:g} s)"
            return out
        out = rec.smoothed(smooth_s) if smooth_s > 0 else rec
        if smooth_s > 0:
            out.meta["kinematics"] = f"smoothed ({smooth_s:g} s)"
        return out

    @classmethod
    def from_simulation(cls, out: Mapping[str, np.ndarray], weight: float | None = None) -> Record:
        """A record from the output of :func:`bearing_model.simulate`."""
        return cls(t=out["t"], ux=out["ux"], uy=out["uy"], vx=out["vx"], vy=out["vy"],
                   W=out["W"], Fx=out["Fx"], Fy=out["Fy"], weight=weight)


    @classmethod
    def from_log(cls, log: RigLog, compensate: bool = True, window_s: float = 0.05) -> Record:
        """The bearing test in a rig log: its force with the rig effects removed when
        ``compensate`` and the log says how (:func:`~.rig_effects.bearing_force`, acceleration
        over ``window_s`` [s]); ``meta["compensation"]`` says what was removed."""
        Fx, Fy, info = bearing_force(log, compensate, window_s)
        return cls(t=log.t, ux=log.ux, uy=log.uy, vx=log.vx, vy=log.vy, W=log.W, Fx=Fx, Fy=Fy,
                   weight=log.weight, cycle=log.cycle,
                   meta={"compensation": info, "log": log.path, "truncated": log.truncated})


class CalibrationLog(RigLog):
    """A :class:`~bearing_model.io.rig_log.RigLog` with the calibration's steps as methods
    (what the removed ``bearing_model.mcap_log.RigLog`` was): the platen acceleration, the
    bearing force and the :class:`Record`. Read one with :func:`read_calibration_log`."""

    def acceleration(self, window_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """Platen acceleration [m/s^2] (:func:`~.rig_effects.platen_acceleration`)."""
        return platen_acceleration(self.t, self.vx, self.vy, window_s)

    def bearing_force(self, compensate: bool = True, window_s: float = 0.05
                      ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """The bearing's horizontal force [N] and what was removed
        (:func:`~.rig_effects.bearing_force`)."""
        return bearing_force(self, compensate, window_s)

    def to_record(self, compensate: bool = True, window_s: float = 0.05) -> Record:
        """:meth:`Record.from_log` of this log."""
        return Record.from_log(self, compensate, window_s)


def read_calibration_log(path: Any, *, allow_truncated: bool = False, check_units: bool = True,
                         topics: Any = None, fields: Any = None) -> CalibrationLog:
    """:func:`bearing_model.io.rig_log.read_rig_log` into a :class:`CalibrationLog`
    (``topics``, ``fields``: :meth:`~bearing_model.io.rig_log.RigLog.read`)."""
    return CalibrationLog.read(path, allow_truncated=allow_truncated, check_units=check_units,
                               topics=topics, fields=fields)


__all__ = ["CalibrationLog", "Record", "read_calibration_log"]
