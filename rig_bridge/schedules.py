"""Displacement test protocols for a bearing tester, sampled at the control rate.

A protocol description is a JSON/TOML object (or a preset name, see :data:`PRESETS`)::

    {"name": "...", "description": "...",
     "W": 1.227e6,                                   # constant vertical load [N], or
     "vertical": {"schedule": [[t, W], ...]},        # piecewise-linear vertical load [s, N]
     "segments": [ {"type": "harmonic", ...}, {"type": "rest", "duration": 2.0}, ... ]}

Segment types (all displacements [m], velocities [m/s], frequencies [Hz], times [s]):

- ``harmonic``: ``amplitude``, ``peak_velocity`` or ``frequency``, ``cycles``, ``ramp_cycles``
  (cosine envelope ramp in and out, a multiple of 0.5, default 0.5), ``direction`` angle [deg]
  (0 = x).
- ``triangular``: constant-velocity cycles (Table 4.2): ``amplitude``, ``velocity``, ``cycles``,
  ``corner_time`` (velocity reversal time, default 5 % of a leg, max 0.2 s), ``direction``.
- ``orbit``: bi-directional, ``shape`` ``circle`` (spiral in/out over the ramps) or ``figure8``
  (x at f, y at 2f), ``amplitude``, ``amplitude_y`` (figure8, default amplitude/2),
  ``peak_velocity`` (maximum speed) or ``frequency``, ``cycles``, ``ramp_cycles``.
- ``record``: recorded history, ``file`` CSV with columns ``t,ux[,uy][,W]`` (e.g. the output of
  ``vfs analyze``), ``scale`` (default 1), ``lead_in`` [s] smooth move from 0 to the first sample
  and back at the end (default 1 s).
- ``rest``: hold at zero for ``duration``.
- ``asce7-16``: the ASCE 7-16 Sec. 17.8.2.2 prototype sequence (items 1-4): ``D_M``, ``T_M``
  (effective period; cycles run at f = 1/T_M), ``wind_displacement`` (item 1, 20 cycles; skipped
  when 0), ``item2`` ``"a"`` (3 cycles at 0.25, 0.5, 0.67, 1.0 D_M) or ``"b"`` (1 cycle at 1.0,
  0.67, 0.5, 0.25 D_M then 0.25, 0.5, 0.67, 1.0 D_M), item 3 (3 cycles at 1.0 D_M), item 4
  (``n_item4`` cycles at 0.75 D_M; default max(10, 30 S_M1 / (S_MS B_M)) when ``S_M1``, ``S_MS``,
  ``B_M`` are given, else 10), ``rest`` between items (default 2 s).
- ``en15129-css``: an EN 15129-style type-test sequence for curved surface sliders (not a verbatim
  reproduction of the standard): a quasi-static triangular cycle at +-``d_bd`` at
  ``slow_velocity`` (default 0.01 m/s; skipped when 0), then 3 harmonic cycles at 0.25, 0.5 and
  1.0 ``d_bd`` at ``frequency`` (default 0.5 Hz), then ``n_final`` (default 5) cycles at ``d_bd``.

The keys are :data:`PROTOCOL` and :data:`SEGMENTS` (the JSON Schema: :mod:`rig_bridge.formats`,
docs/formats.md, "Rig protocol").

:func:`check_limits` checks a sampled protocol against the rig limits before anything is sent and
raises :class:`~rig_bridge.errors.RigLimitError` naming the limit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

from bearing_model.io import load_json_or_toml
from bearing_model.spec import BearingSpec
from bearing_model.validate import (
    MAX_LOAD,
    MAX_SAMPLES,
    Key,
    count,
    key_number,
    number,
    samples,
    with_format,
)
from bearing_model.validate import unknown_keys as _unknown_keys

from .errors import RigError, RigLimitError
from .rig import RigEffects, RigLimits

#: Seed Sec. 2.4 prototype group 1: 25 MPa on a pad of radius 0.125 m.
EUCENTRE_W = 25e6 * math.pi * 0.125**2

PRESETS: dict[str, dict[str, Any]] = {
    "eucentre-harmonic": {
        "name": "eucentre-harmonic",
        "description": "Seed Sec. 2.4 group 1 prototype 1: 3 harmonic cycles +-0.3 m, 0.5 m/s peak"
        " velocity, W = 25 MPa x pi 0.125^2",
        "W": EUCENTRE_W,
        "segments": [{"type": "harmonic", "amplitude": 0.3, "peak_velocity": 0.5, "cycles": 3}],
    },
    "eucentre-harmonic-slow": {
        "name": "eucentre-harmonic-slow",
        "description": "Seed Sec. 2.4 group 1 prototype 2: 3 harmonic cycles +-0.3 m, 0.2 m/s peak"
        " velocity",
        "W": EUCENTRE_W,
        "segments": [{"type": "harmonic", "amplitude": 0.3, "peak_velocity": 0.2, "cycles": 3}],
    },
    "table4.2-triangular": {
        "name": "table4.2-triangular",
        "description": "Seed Table 4.2 devices 1-3 style: triangular constant-velocity cycle at"
        " 2.5 mm/s (amplitude 0.1 m here to keep the run short)",
        "W": EUCENTRE_W,
        "segments": [{"type": "triangular", "amplitude": 0.1, "velocity": 0.0025, "cycles": 1}],
    },
    "table4.2-sine": {
        "name": "table4.2-sine",
        "description": "Seed Table 4.2 devices 4-6 style: sine cycles at 15 mm/s peak velocity",
        "W": EUCENTRE_W,
        "segments": [{"type": "harmonic", "amplitude": 0.1, "peak_velocity": 0.015, "cycles": 1}],
    },
    "asce7-16": {
        "name": "asce7-16",
        "description": "ASCE 7-16 Sec. 17.8.2.2 prototype sequence, D_M = 0.3 m, T_M = 3 s",
        "W": EUCENTRE_W,
        "segments": [{"type": "asce7-16", "D_M": 0.3, "T_M": 3.0, "wind_displacement": 0.005}],
    },
    "en15129-css": {
        "name": "en15129-css",
        "description": "EN 15129-style curved-surface-slider sequence, d_bd = 0.3 m",
        "W": EUCENTRE_W,
        "segments": [{"type": "en15129-css", "d_bd": 0.3, "frequency": 0.3}],
    },
    "circle": {
        "name": "circle",
        "description": "Bi-directional circular orbit, radius 0.2 m, 0.3 m/s",
        "W": EUCENTRE_W,
        "segments": [{"type": "orbit", "shape": "circle", "amplitude": 0.2, "peak_velocity": 0.3,
                      "cycles": 2}],
    },
    "figure8": {
        "name": "figure8",
        "description": "Bi-directional figure-eight orbit, 0.2 m x 0.1 m, 0.3 m/s",
        "W": EUCENTRE_W,
        "segments": [{"type": "orbit", "shape": "figure8", "amplitude": 0.2, "peak_velocity": 0.3,
                      "cycles": 2}],
    },
    "smoke": {
        "name": "smoke",
        "description": "Short test: 1 harmonic cycle +-0.05 m at 1 Hz",
        "W": EUCENTRE_W,
        "segments": [{"type": "harmonic", "amplitude": 0.05, "frequency": 1.0, "cycles": 1}],
    },
}


@dataclass
class Protocol:
    """A protocol sampled at ``rate`` [Hz]: arrays ``t`` [s], ``ux``, ``uy`` [m], ``W`` [N] and
    ``cycle`` (1-based full-amplitude cycle number, 0 in ramps and rests)."""

    name: str
    description: dict[str, Any]
    rate: float
    t: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    W: np.ndarray
    cycle: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def n_steps(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    @property
    def n_cycles(self) -> int:
        return int(self.cycle.max()) if self.cycle.size else 0


# ---------------------------------------------------------------------------------------------
def _protocol_error(field: str, message: str) -> RigError:
    """Error factory of the protocol checks: ``protocol segments[0].amplitude: must be > 0``."""
    return RigError(f"protocol {field}: {message}")


#: ``_num(d, key, where, default=..., gt=..., ge=...)``: the number ``d[key]`` of a protocol
#: description (bearing_model.validate.key_number raising RigError naming ``where.key``).
_num = partial(key_number, error=_protocol_error, what="a finite number")


#: most cycles of one segment (a protocol is sampled before it runs: sizes are bounded)
MAX_CYCLES = 100_000
#: the anchor of the protocol's format in docs/formats.md (the reader's errors point there)
PROTOCOL_FORMAT = "rig-protocol"


def _seg(doc: str, unit: str, **kw: Any) -> Key:
    """A number of a segment."""
    return Key("number", doc, unit, **kw)


_CYCLES = Key("integer", "full-amplitude cycles", "-", required=True, ge=1, le=MAX_CYCLES)
_RAMP = _seg("cosine envelope ramp in and out, a multiple of 0.5", "-", default=0.5, ge=0,
             le=MAX_CYCLES)
_DIRECTION = _seg("direction of the motion (0: x)", "deg", default=0.0)
_AMPLITUDE = _seg("amplitude", "m", required=True, gt=0)
#: the keys of each segment type (beside ``type``; others are an error naming the closest known
#: key: a typo such as ``ramp_cycle`` never silently uses the default)
SEGMENTS: dict[str, dict[str, Key]] = {
    "harmonic": {
        "amplitude": _AMPLITUDE,
        "peak_velocity": _seg("peak velocity (or frequency)", "m/s", gt=0),
        "frequency": _seg("frequency (instead of peak_velocity)", "Hz", gt=0),
        "cycles": _CYCLES, "ramp_cycles": _RAMP, "direction": _DIRECTION,
    },
    "triangular": {
        "amplitude": _AMPLITUDE,
        "velocity": _seg("constant velocity of a leg", "m/s", required=True, gt=0),
        "cycles": _CYCLES,
        "corner_time": _seg("velocity reversal time (default 5 % of a leg, at most 0.2 s), at"
                            " most a leg", "s", gt=0),
        "direction": _DIRECTION,
    },
    "orbit": {
        "shape": Key("string", "circle: spiral out and in over the ramps; figure8: x at f, y at"
                     " 2f", enum=("circle", "figure8"), default="circle"),
        "amplitude": _AMPLITUDE,
        "amplitude_y": _seg("y amplitude of a figure8 (default amplitude / 2)", "m", gt=0),
        "peak_velocity": _seg("largest speed (or frequency)", "m/s", gt=0),
        "frequency": _seg("frequency (instead of peak_velocity)", "Hz", gt=0),
        "cycles": _CYCLES, "ramp_cycles": _RAMP,
    },
    "record": {
        "file": Key("string", "CSV history t,ux[,uy][,W] (e.g. vfs analyze output), relative to"
                    " the protocol file", required=True),
        "scale": _seg("factor on ux, uy", "-", default=1.0),
        "lead_in": _seg("smooth move from 0 to the first sample, and back at the end", "s",
                        default=1.0, ge=0),
    },
    "rest": {"duration": _seg("hold at zero", "s", required=True, gt=0)},
    "asce7-16": {
        "D_M": _seg("maximum displacement D_M", "m", required=True, gt=0),
        "T_M": _seg("effective period T_M (cycles at f = 1/T_M)", "s", required=True, gt=0),
        "wind_displacement": _seg("item 1: 20 cycles at it (0: skipped)", "m", default=0.0,
                                  ge=0),
        "item2": Key("string", "a: 3 cycles at 0.25, 0.5, 0.67, 1.0 D_M; b: 1 cycle at 1.0,"
                     " 0.67, 0.5, 0.25 D_M and back", enum=("a", "b"), default="a"),
        "n_item4": Key("integer", "item 4 cycles at 0.75 D_M (without S_M1, S_MS, B_M)", "-",
                       default=10, ge=1, le=MAX_CYCLES),
        "S_M1": _seg("S_M1: with S_MS and B_M, item 4 is max(10, 30 S_M1 / (S_MS B_M)) cycles",
                     "g", gt=0),
        "S_MS": _seg("S_MS", "g", gt=0),
        "B_M": _seg("damping coefficient B_M", "-", gt=0),
        "rest": _seg("rest between the items", "s", default=2.0, ge=0),
    },
    "en15129-css": {
        "d_bd": _seg("design displacement d_bd", "m", required=True, gt=0),
        "frequency": _seg("frequency of the harmonic cycles", "Hz", default=0.5, gt=0),
        "slow_velocity": _seg("velocity of the quasi-static cycle (0: skipped)", "m/s",
                              default=0.01, ge=0),
        "rest": _seg("rest between the parts", "s", default=2.0, ge=0),
        "n_final": Key("integer", "final cycles at d_bd", "-", default=5, ge=1, le=MAX_CYCLES),
    },
}
#: the keys of a protocol description (:func:`rig_bridge.formats.kinds` makes its JSON Schema)
PROTOCOL: dict[str, Key] = {
    "name": Key("string", "the protocol's name", default="protocol"),
    "description": Key("string", "free text"),
    "W": Key("number", "constant vertical load (without vertical)", "N", gt=0, le=MAX_LOAD),
    "vertical": Key("object", "piecewise-linear vertical load instead of W", keys={
        "schedule": Key("array", f"[t, W] pairs [s, N], t increasing, W from 0 to {MAX_LOAD:g}",
                        required=True, min_items=1, max_items=MAX_SAMPLES,
                        items=Key("array", min_items=2, max_items=2, items=Key("number"))),
    }),
    "segments": Key("array", "the segments, run one after the other", required=True,
                    min_items=1, items=Key("object", "a segment", tag="type", variants=SEGMENTS,
                                           keys={"type": Key("string", "the segment type",
                                                             required=True)})),
}
PROTOCOL_KEYS = tuple(PROTOCOL)
SEGMENT_KEYS: dict[str, tuple[str, ...]] = {t: tuple(keys) for t, keys in SEGMENTS.items()}


def _cycles(seg: Mapping[str, Any], where: str, key: str = "cycles", **kw: Any) -> int:
    """A whole number of cycles, 1 to :data:`MAX_CYCLES`."""
    v = _num(seg, key, where, **kw)
    return count(v, f"{where}.{key}", error=_protocol_error, ge=1, le=MAX_CYCLES)


def _size(duration: float, dt: float, where: str) -> None:
    """A segment of ``duration`` [s] at ``dt`` [s]: at most ``MAX_SAMPLES`` samples, refused
    before they are allocated."""
    samples(duration / dt + 1, f"{where} ({duration:g} s)", error=_protocol_error)


def _nyquist(f: float, dt: float, where: str) -> None:
    """A cycle frequency ``f`` [Hz] that the samples at ``dt`` [s] can represent."""
    if not f <= 0.5 / dt:
        raise RigError(f"protocol {where}: a frequency of {f:.4g} Hz is above half the sampling"
                       f" rate ({0.5 / dt:g} Hz)")
    if not f * MAX_SAMPLES * dt >= 1:  # a cycle longer than the longest protocol (also 0 Hz)
        raise RigError(f"protocol {where}: a frequency of {f:.4g} Hz is one cycle in "
                       f"{1 / f if f > 0 else math.inf:.4g} s, more than the {MAX_SAMPLES} "
                       f"samples accepted")


#: A sampled segment: ux, uy [m], cycle numbers, and the number of full cycles it holds.
_Piece: TypeAlias = tuple[np.ndarray, np.ndarray, np.ndarray, int]


def _envelope(tau: np.ndarray, T: float, t_ramp: float) -> np.ndarray:
    """Cosine ramp in over [0, t_ramp], 1, cosine ramp out over [T - t_ramp, T]."""
    e = np.ones_like(tau)
    if t_ramp > 0:
        a = tau < t_ramp
        e[a] = 0.5 * (1 - np.cos(np.pi * tau[a] / t_ramp))
        b = tau > T - t_ramp
        e[b] = 0.5 * (1 - np.cos(np.pi * (T - tau[b]) / t_ramp))
    return np.clip(e, 0.0, 1.0)


def _ramp_cycles(seg: Mapping[str, Any], where: str) -> float:
    rc = _num(seg, "ramp_cycles", where, default=0.5, ge=0, le=MAX_CYCLES)
    if abs(rc * 2 - round(rc * 2)) > 1e-9:
        raise RigError(f"protocol {where}.ramp_cycles: must be a multiple of 0.5, got {rc}")
    return rc


def _cycle_index(tau: np.ndarray, period: float, ramp: float, cycles: int, base: int) -> np.ndarray:
    c = np.floor((tau - ramp * period) / period).astype(int) + 1
    c[(tau < ramp * period) | (c > cycles)] = 0
    c[c > 0] += base
    return c


def _harmonic(seg: Mapping[str, Any], where: str, dt: float, base: int) -> _Piece:
    A = _num(seg, "amplitude", where, gt=0)
    if "frequency" in seg:
        f = _num(seg, "frequency", where, gt=0)
    else:
        f = _num(seg, "peak_velocity", where, gt=0) / (2 * math.pi * A)
    n = _cycles(seg, where)
    rc = _ramp_cycles(seg, where)
    _nyquist(f, dt, where)
    T = 1.0 / f
    total = (n + 2 * rc) * T
    _size(total, dt, where)
    tau = np.arange(0.0, total, dt)
    u = A * _envelope(tau, total, rc * T) * np.sin(2 * np.pi * f * tau)
    ang = math.radians(_num(seg, "direction", where, default=0.0))
    return u * math.cos(ang), u * math.sin(ang), _cycle_index(tau, T, rc, n, base), n


def _triangular(seg: Mapping[str, Any], where: str, dt: float, base: int) -> _Piece:
    A = _num(seg, "amplitude", where, gt=0)
    v = _num(seg, "velocity", where, gt=0)
    n = _cycles(seg, where)
    leg = A / v
    if not leg >= 2 * dt:
        raise RigError(f"protocol {where}.velocity: a leg of amplitude / velocity = {leg:.3g} s is"
                       f" shorter than two samples ({2 * dt:g} s at {1 / dt:g} Hz)")
    tc = _num(seg, "corner_time", where, default=min(0.05 * 2 * leg, 0.2), gt=0, le=leg)
    period = 4 * leg
    total = n * period
    _size(total, dt, where)
    tau = np.arange(0.0, total + dt / 2, dt)
    # ideal velocity square wave +v, -v, +v ..., corners at leg, 3 leg, 5 leg, ...; smoothed
    corners = [0.0] + [leg * (2 * k + 1) for k in range(2 * n)] + [total]
    vel = np.zeros_like(tau)
    sign = 1.0
    for k in range(len(corners) - 1):
        a, b = corners[k], corners[k + 1]
        m = (tau >= a) & (tau < b)
        vel[m] = sign * v
        sign = -sign
    kernel_n = max(1, int(round(tc / dt)))
    kern = np.ones(kernel_n) / kernel_n
    vel = np.convolve(vel, kern, mode="same")
    vel[0] = vel[-1] = 0.0
    u = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt)])
    peak = np.max(np.abs(u))
    if peak > 0:
        u *= A / peak
    u -= np.linspace(0.0, u[-1], u.size)  # end exactly at zero
    ang = math.radians(_num(seg, "direction", where, default=0.0))
    c = np.minimum((tau // period).astype(int) + 1, n) + base
    return u * math.cos(ang), u * math.sin(ang), c, n


def _orbit(seg: Mapping[str, Any], where: str, dt: float, base: int) -> _Piece:
    shape = seg.get("shape", "circle")
    A = _num(seg, "amplitude", where, gt=0)
    n = _cycles(seg, where)
    rc = _ramp_cycles(seg, where)
    if shape == "circle":
        B, speed_per_w = A, A
    elif shape == "figure8":
        B = _num(seg, "amplitude_y", where, default=A / 2, gt=0)
        speed_per_w = math.hypot(A, 2 * B)
    else:
        raise RigError(f"protocol {where}.shape: must be 'circle' or 'figure8', got {shape!r}")
    if "frequency" in seg:
        f = _num(seg, "frequency", where, gt=0)
    else:
        f = _num(seg, "peak_velocity", where, gt=0) / (2 * math.pi * speed_per_w)
    _nyquist(f, dt, where)
    T = 1.0 / f
    total = (n + 2 * rc) * T
    _size(total, dt, where)
    tau = np.arange(0.0, total, dt)
    e = _envelope(tau, total, rc * T)
    w = 2 * np.pi * f * tau
    if shape == "circle":
        ux, uy = A * e * np.sin(w), -B * e * np.cos(w)  # spiral out/in with the envelope
    else:
        ux, uy = A * e * np.sin(w), B * e * np.sin(2 * w)
    return ux, uy, _cycle_index(tau, T, rc, n, base), n


def _record(seg: Mapping[str, Any], where: str, dt: float, base: int, root: Path | None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray | None]:
    from bearing_model.io import check_time, read_csv_columns

    if "file" not in seg:
        raise RigError(f"protocol {where}.file: missing")
    if not isinstance(seg["file"], str) or not seg["file"]:
        raise RigError(f"protocol {where}.file: must be a file name, got {seg['file']!r}"[:200])
    p = Path(seg["file"])
    if root is not None and not p.is_absolute():
        p = root / p
    cols = read_csv_columns(p, ["t", "ux"], ["uy", "W"])
    check_time(cols["t"])
    s = _num(seg, "scale", where, default=1.0)
    lead = _num(seg, "lead_in", where, default=1.0, ge=0)
    t0 = cols["t"] - cols["t"][0]
    _size(float(t0[-1]) + 2 * lead, dt, where)
    tau = np.arange(0.0, t0[-1] + dt / 2, dt)
    ux = s * np.interp(tau, t0, cols["ux"])
    uy = s * np.interp(tau, t0, cols["uy"]) if "uy" in cols else np.zeros_like(tau)
    W = np.interp(tau, t0, cols["W"]) if "W" in cols else None
    parts_x, parts_y, parts_w = [], [], []
    if lead > 0:
        tl = np.arange(0.0, lead, dt)
        sm = 0.5 * (1 - np.cos(np.pi * tl / lead))
        parts_x.append(ux[0] * sm)
        parts_y.append(uy[0] * sm)
        if W is not None:
            parts_w.append(np.full(tl.size, W[0]))
    parts_x.append(ux)
    parts_y.append(uy)
    if W is not None:
        parts_w.append(W)
    if lead > 0:
        tl = np.arange(dt, lead + dt / 2, dt)
        sm = 0.5 * (1 + np.cos(np.pi * tl / lead))
        parts_x.append(ux[-1] * sm)
        parts_y.append(uy[-1] * sm)
        if W is not None:
            parts_w.append(np.full(tl.size, W[-1]))
    x = np.concatenate(parts_x)
    y = np.concatenate(parts_y)
    Wr = np.concatenate(parts_w) if W is not None else None
    return x, y, np.full(x.size, base + 1), 1, Wr


def _expand(seg: Mapping[str, Any], where: str) -> list[dict[str, Any]]:
    """Macro segments (asce7-16, en15129-css) to basic segments."""
    typ = seg.get("type")
    if typ == "asce7-16":
        D = _num(seg, "D_M", where, gt=0)
        T = _num(seg, "T_M", where, gt=0)
        f = 1.0 / T
        rest = _num(seg, "rest", where, default=2.0, ge=0)
        wind = _num(seg, "wind_displacement", where, default=0.0, ge=0)
        if all(k in seg for k in ("S_M1", "S_MS", "B_M")):
            n4f = 30 * _num(seg, "S_M1", where, gt=0) / (_num(seg, "S_MS", where, gt=0) *
                                                        _num(seg, "B_M", where, gt=0))
            if not n4f <= MAX_CYCLES:  # also inf
                raise RigError(f"protocol {where}: item 4 would need 30 S_M1 / (S_MS B_M) = "
                               f"{n4f:.4g} cycles, more than the {MAX_CYCLES} accepted")
            n4 = max(10, math.ceil(n4f))
        else:
            n4 = _cycles(seg, where, "n_item4", default=10)
        out: list[dict[str, Any]] = []

        def h(a: float, n: int) -> dict[str, Any]:
            return {"type": "harmonic", "amplitude": a, "frequency": f, "cycles": n,
                    "ramp_cycles": 0.5}

        if wind > 0:
            out += [{"type": "harmonic", "amplitude": wind, "frequency": f, "cycles": 20},
                    {"type": "rest", "duration": rest}]
        variant = seg.get("item2", "a")
        if variant == "a":
            for frac in (0.25, 0.5, 0.67, 1.0):
                out += [h(frac * D, 3), {"type": "rest", "duration": rest}]
        elif variant == "b":
            for frac in (1.0, 0.67, 0.5, 0.25, 0.25, 0.5, 0.67, 1.0):
                out.append(h(frac * D, 1))
            out.append({"type": "rest", "duration": rest})
        else:
            raise RigError(f"protocol {where}.item2: must be 'a' or 'b', got {variant!r}")
        out += [h(D, 3), {"type": "rest", "duration": rest}, h(0.75 * D, n4)]
        return out
    if typ == "en15129-css":
        d = _num(seg, "d_bd", where, gt=0)
        f = _num(seg, "frequency", where, default=0.5, gt=0)
        slow = _num(seg, "slow_velocity", where, default=0.01, ge=0)
        rest = _num(seg, "rest", where, default=2.0, ge=0)
        n_final = _cycles(seg, where, "n_final", default=5)
        out = []
        if slow > 0:
            out += [{"type": "triangular", "amplitude": d, "velocity": slow, "cycles": 1},
                    {"type": "rest", "duration": rest}]
        for frac in (0.25, 0.5, 1.0):
            out += [{"type": "harmonic", "amplitude": frac * d, "frequency": f, "cycles": 3},
                    {"type": "rest", "duration": rest}]
        out.append({"type": "harmonic", "amplitude": d, "frequency": f, "cycles": n_final})
        return out
    return [dict(seg)]


def build_protocol(desc: Mapping[str, Any], rate: float = 1000.0,
                   root: Path | None = None) -> Protocol:
    """Sample a protocol description at ``rate`` [Hz] (see the module doc for the format)."""
    if not isinstance(desc, Mapping):
        raise RigError("protocol: must be a JSON/TOML object")
    number(rate, "rate", error=_protocol_error, gt=0)
    _unknown_keys(desc, PROTOCOL_KEYS, error=_protocol_error)
    dt = 1.0 / rate
    segs = desc.get("segments")
    if not isinstance(segs, list) or not segs:
        raise RigError("protocol segments: must be a non-empty list")
    xs, ys, cs, ws = [], [], [], []
    base = 0
    for i, seg0 in enumerate(segs):
        if not isinstance(seg0, Mapping):
            raise RigError(f"protocol segments[{i}]: must be an object")
        if not isinstance(seg0.get("type"), str):
            raise RigError(f"protocol segments[{i}].type: must be one of "
                           f"{', '.join(SEGMENT_KEYS)}, got {seg0.get('type')!r}"[:200])
        if seg0.get("type") in SEGMENT_KEYS:
            _unknown_keys(seg0, ("type", *SEGMENT_KEYS[seg0["type"]]), f"segments[{i}]",
                          error=_protocol_error)
        for seg in _expand(seg0, f"segments[{i}]"):
            where = f"segments[{i}]"
            typ = seg.get("type")
            Wseg = None
            if typ == "harmonic":
                x, y, c, n = _harmonic(seg, where, dt, base)
            elif typ == "triangular":
                x, y, c, n = _triangular(seg, where, dt, base)
            elif typ == "orbit":
                x, y, c, n = _orbit(seg, where, dt, base)
            elif typ == "record":
                x, y, c, n, Wseg = _record(seg, where, dt, base, root)
            elif typ == "rest":
                dur = _num(seg, "duration", where, gt=0)
                _size(dur, dt, where)
                m = int(round(dur * rate))
                x, y, c, n = np.zeros(m), np.zeros(m), np.zeros(m, dtype=int), 0
            else:
                raise RigError(
                    f"protocol {where}.type: unknown type {typ!r} (harmonic, triangular, orbit,"
                    " record, rest, asce7-16, en15129-css)"
                )
            xs.append(x)
            ys.append(y)
            cs.append(c)
            ws.append(Wseg)
            base += n
            samples(sum(a.size for a in xs), "segments (all)", error=_protocol_error)
    ux = np.concatenate(xs)
    uy = np.concatenate(ys)
    cycle = np.concatenate(cs).astype(int)
    t = np.arange(ux.size) * dt
    # vertical load
    if "vertical" in desc:
        v = desc["vertical"]
        sched = v.get("schedule") if isinstance(v, Mapping) else None
        if not isinstance(sched, list) or not sched:
            raise RigError("protocol vertical.schedule: must be a list of [t, W] pairs")
        _unknown_keys(v, ("schedule",), "vertical", error=_protocol_error)
        if len(sched) > MAX_SAMPLES or any(not isinstance(q, (list, tuple)) or len(q) != 2
                                           for q in sched):
            raise RigError("protocol vertical.schedule: must be a list of [t, W] pairs")
        ts = np.array([number(q[0], f"vertical.schedule[{j}].t", error=_protocol_error)
                       for j, q in enumerate(sched)])
        Ws = np.array([number(q[1], f"vertical.schedule[{j}].W", error=_protocol_error, ge=0,
                              le=MAX_LOAD) for j, q in enumerate(sched)])
        if np.any(np.diff(ts) <= 0):
            raise RigError("protocol vertical.schedule: times must increase")
        W = np.interp(t, ts, Ws)
    else:
        W = np.full(t.size, _num(desc, "W", "", gt=0, le=MAX_LOAD))
    # per-segment W from recorded histories overrides
    k = 0
    for x, wseg in zip(xs, ws, strict=True):
        if wseg is not None:
            W[k:k + x.size] = wseg
        k += x.size
    return Protocol(name=str(desc.get("name", "protocol")), description=dict(desc), rate=rate,
                    t=t, ux=ux, uy=uy, W=W, cycle=cycle)


#: A protocol: a sampled :class:`Protocol`, a preset name, a .json/.toml/.csv file or a mapping.
ProtocolSource: TypeAlias = Protocol | str | Path | Mapping[str, Any]


def load_protocol(source: str | Path | Mapping[str, Any], rate: float = 1000.0) -> Protocol:
    """Protocol from a preset name, a .json/.toml file, a mapping, or a CSV history
    (``t,ux[,uy][,W]``, e.g. ``vfs analyze`` output; without a W column the vertical load is
    :data:`EUCENTRE_W`, override it with ``vfs replay --W`` or use a protocol file)."""
    if isinstance(source, Mapping):
        return build_protocol(source, rate)
    s = str(source)
    if s in PRESETS:
        return build_protocol(PRESETS[s], rate)
    p = Path(s)
    if not p.exists():
        raise RigError(f"protocol '{s}' is neither a file nor a preset ({', '.join(PRESETS)})")
    if p.suffix.lower() == ".csv":
        desc = {"name": p.stem, "W": EUCENTRE_W,
                "segments": [{"type": "record", "file": str(p.resolve())}]}
        return build_protocol(desc, rate)
    try:
        data = load_json_or_toml(p)
    except ValueError as exc:
        raise RigError(f"{p}: cannot parse protocol: {exc}") from None
    try:
        return build_protocol(data, rate, root=p.parent)
    except RigError as exc:
        raise with_format(exc, PROTOCOL_FORMAT) from None


def _mu_top(spec: BearingSpec) -> float:
    mu = 0.0
    for ring in spec.rings:
        try:
            mu = max(mu, float(ring.friction.mu_high))
        except AttributeError:  # pragma: no cover - law without mu_high
            mu = max(mu, 0.2)
    return mu


def check_limits(protocol: Protocol, limits: RigLimits, spec: BearingSpec | None = None,
                 effects: RigEffects | None = None) -> dict[str, float]:
    """Check a sampled protocol against rig limits; raise :class:`RigLimitError` naming the limit.

    Velocity and acceleration from finite differences of the samples (per axis). The horizontal
    force is estimated as ``mu_top W + W r / R`` (bearing ``spec``) plus platen inertia and rig
    friction (``effects``). Returns the peak values (dict, SI)."""
    t, dt = protocol.t, 1.0 / protocol.rate

    def where(i: int) -> str:
        return f"at t = {t[i]:.3f} s (step {i}) of protocol '{protocol.name}'"

    for name, a in (("ux", protocol.ux), ("uy", protocol.uy), ("W", protocol.W)):
        bad = ~np.isfinite(a)
        if bad.any():  # NaN would pass every comparison below, and encode as 0
            i = int(np.argmax(bad))
            raise RigError(f"protocol {name}: {float(a[i])} {where(i)}: not a finite number")
    moving = (np.hypot(protocol.ux, protocol.uy) > 0) | (np.abs(np.gradient(protocol.ux))
                                                          + np.abs(np.gradient(protocol.uy)) > 0
                                                          if protocol.ux.size > 1 else False)
    unloaded = moving & ~(protocol.W > 0)
    if unloaded.any():
        i = int(np.argmax(unloaded))
        raise RigError(f"protocol W: {float(protocol.W[i]):g} N {where(i)} while the bearing moves:"
                       " a vertical load > 0 is needed wherever motion is commanded")
    peaks: dict[str, float] = {}
    for axis, u, lim, key in (("ux", protocol.ux, limits.ux_max_m, "ux_max_m"),
                              ("uy", protocol.uy, limits.uy_max_m, "uy_max_m")):
        i = int(np.argmax(np.abs(u)))
        peaks[f"{axis}_max"] = float(abs(u[i]))
        if abs(u[i]) > lim:
            raise RigLimitError(key, f"|{axis}| = {abs(u[i]):.4g} m {where(i)} exceeds {lim:.4g} m")
    ax_all = []
    for axis, u in (("x", protocol.ux), ("y", protocol.uy)):
        v = np.gradient(u, dt) if u.size > 1 else np.zeros_like(u)
        a = np.diff(u, 2, prepend=0.0, append=0.0)[: u.size] / dt**2 if u.size > 1 else v
        # include the step from rest at the start and the end (commands start/end at rest)
        i = int(np.argmax(np.abs(v)))
        peaks[f"v{axis}_max"] = float(abs(v[i]))
        if abs(v[i]) > limits.v_max_m_s:
            raise RigLimitError("v_max_m_s", f"|v{axis}| = {abs(v[i]):.4g} m/s {where(i)} exceeds"
                                f" {limits.v_max_m_s:.4g} m/s")
        j = int(np.argmax(np.abs(a)))
        peaks[f"a{axis}_max"] = float(abs(a[j]))
        if abs(a[j]) > limits.a_max_m_s2:
            raise RigLimitError("a_max_m_s2", f"|a{axis}| = {abs(a[j]):.4g} m/s^2 {where(j)}"
                                f" exceeds {limits.a_max_m_s2:.4g} m/s^2")
        ax_all.append(a)
    i = int(np.argmax(protocol.W))
    peaks["W_max"] = float(protocol.W[i])
    if protocol.W[i] > limits.W_max_N:
        raise RigLimitError("W_max_N", f"W = {protocol.W[i]:.4g} N {where(i)} exceeds"
                            f" {limits.W_max_N:.4g} N")
    if np.any(protocol.W < 0):
        i = int(np.argmin(protocol.W))
        raise RigLimitError("W_max_N", f"W = {protocol.W[i]:.4g} N {where(i)} is tension")
    if spec is not None:
        R = float(spec.radius_of_curvature)
        r = np.hypot(protocol.ux, protocol.uy)
        F = _mu_top(spec) * protocol.W + (protocol.W * r / R if math.isfinite(R) else 0.0)
        if effects is not None:
            F = F + effects.platen_mass_kg * np.hypot(ax_all[0], ax_all[1])
            F = F + effects.rig_friction_N + effects.rig_friction_coeff * protocol.W
        i = int(np.argmax(F))
        peaks["F_est_max"] = float(F[i])
        if F[i] > limits.F_max_N:
            raise RigLimitError("F_max_N", f"estimated |F| = {F[i]:.4g} N {where(i)} exceeds"
                                f" {limits.F_max_N:.4g} N")
    return peaks
