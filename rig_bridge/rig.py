"""Description of a bearing tester: limits, its own effects on the measured force, actuator,
controller.

A rig description is a JSON/TOML file or a preset name (``eucentre-sim``, ``ideal``). The bridge
checks protocols against ``limits`` and sizes its setpoint stream by ``controller``; the simulator
applies ``effects``, ``actuator`` and ``controller``; the log stores them (metadata
``rig_limits``, ``rig_effects`` and ``rig_stream``, see docs/rig-log-format.md).
:class:`RigEffects` (its formula and its field names, which are the file and metadata keys) is
the rig-log format's own, from :mod:`bearing_model.io.rig_log`. The keys of a file are
:data:`RIG_KEYS` (the JSON Schema: :mod:`rig_bridge.formats`, docs/formats.md). SI units
throughout.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, TypeAlias

from bearing_model.io import load_json_or_toml
from bearing_model.io.rig_log import EUCENTRE_SIM_EFFECTS, RigEffects
from bearing_model.io.rig_log import RIG_FRICTION_FORMULA as RIG_FRICTION_FORMULA  # re-export
from bearing_model.validate import Key, closest, number, unknown_keys, with_format

from .errors import RigError


def _rig_error(field: str, message: str) -> RigError:
    """Error factory of the rig description checks: ``rig.limits.F_max_N: must be >= 0``."""
    return RigError(f"{field}: {message}")


@dataclass(frozen=True)
class RigLimits:
    """Rig limits [m, m/s, m/s^2, N] and safety settings (trips, watchdog [s])."""

    ux_max_m: float = 0.48
    uy_max_m: float = 0.48
    v_max_m_s: float = 2.2
    a_max_m_s2: float = 10.0
    F_max_N: float = 2.0e6
    W_max_N: float = 5.0e7
    trip_force_N: float = 2.0e6
    trip_displacement_m: float = 0.49
    watchdog_s: float = 0.25


@dataclass(frozen=True)
class Actuator:
    """Horizontal actuator tracking: 2nd-order servo (bandwidth [Hz], damping ratio), and the
    vertical load servo's time constant [s]."""

    bandwidth_Hz: float = 15.0
    damping: float = 0.8
    vertical_tau_s: float = 0.05


@dataclass(frozen=True)
class Controller:
    """The rig controller's setpoint stream (docs/rig.md, "Rig clock and setpoint stream").

    ``buffer_samples``: setpoints its receive buffer holds beyond the one being played;
    ``extrapolate_s`` [s]: on a buffer underrun the command goes on at constant
    velocity this long, then the rig decelerates to hold on its own at ``stop_decel_m_s2``
    [m/s^2] (0 = half the rig's ``a_max_m_s2``) and stays there until RESET;
    ``status_interval_s`` [s]: period of its ``RIG_STATUS`` report (tick, buffer level, underruns).
    """

    buffer_samples: float = 1024.0
    extrapolate_s: float = 0.02
    stop_decel_m_s2: float = 0.0
    status_interval_s: float = 0.005

    @property
    def capacity(self) -> int:
        """Setpoints the buffer holds (the stream's ``seq`` is unwrapped against the highest one
        received, so the bus's modulo limits only the run of consecutive lost setpoints)."""
        return max(2, int(self.buffer_samples))

    def stop_decel(self, limits: RigLimits) -> float:
        """Deceleration [m/s^2] of the rig's own stop."""
        return self.stop_decel_m_s2 or 0.5 * limits.a_max_m_s2

    def status_every(self, rate: float) -> int:
        """Ticks between two status reports at control ``rate`` [Hz]."""
        return max(1, int(round(self.status_interval_s * rate)))


@dataclass(frozen=True)
class RigDescription:
    name: str = "eucentre-sim"
    description: str = ""
    limits: RigLimits = field(default_factory=RigLimits)
    effects: RigEffects = EUCENTRE_SIM_EFFECTS
    actuator: Actuator = field(default_factory=Actuator)
    controller: Controller = field(default_factory=Controller)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "limits": asdict(self.limits),
            "effects": asdict(self.effects),
            "actuator": asdict(self.actuator),
            "controller": asdict(self.controller),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RigDescription:
        if not isinstance(d, Mapping):
            raise RigError("rig description must be a JSON/TOML object")
        unknown_keys(d, RIG_KEYS, "rig", error=_rig_error)
        parts: dict[str, Any] = {}
        # a key left out keeps the default rig's value (the effects: eucentre-sim's)
        for key, (base, _) in _BLOCKS.items():
            sub = d.get(key, {})
            if not isinstance(sub, Mapping):
                raise RigError(f"rig.{key}: must be an object")
            names = {f.name for f in fields(base)}
            vals: dict[str, float] = {}
            for k, v in sub.items():
                if k not in names:
                    known = ", ".join(sorted(names))
                    raise RigError(f"rig.{key}.{k}: unknown key{closest(k, names)} (known: "
                                   f"{known})")
                vals[k] = number(v, f"rig.{key}.{k}", error=_rig_error, ge=0,
                                 what="a finite number")
            parts[key] = replace(base, **vals)
        for block, k in _POSITIVE:
            number(getattr(parts[block], k), f"rig.{block}.{k}", error=_rig_error, gt=0)
        number(parts["controller"].buffer_samples, "rig.controller.buffer_samples",
               error=_rig_error, ge=2, integer=True)
        return cls(name=str(d.get("name", "rig")), description=str(d.get("description", "")),
                   **parts)


#: the anchor of the rig description's format in docs/formats.md (the reader's errors point there)
RIG_FORMAT = "rig-description"
#: unit and meaning of each number of a rig description's blocks (the keys are the fields of
#: :class:`RigLimits`, :class:`~bearing_model.io.rig_log.RigEffects`, :class:`Actuator` and
#: :class:`Controller`)
_FIELD_DOCS: dict[str, tuple[str, str]] = {
    "ux_max_m": ("m", "largest |ux| of a protocol (the stroke)"),
    "uy_max_m": ("m", "largest |uy| of a protocol"),
    "v_max_m_s": ("m/s", "largest velocity per axis"),
    "a_max_m_s2": ("m/s^2", "largest acceleration per axis"),
    "F_max_N": ("N", "largest estimated horizontal force"),
    "W_max_N": ("N", "largest vertical load"),
    "trip_force_N": ("N", "a measured |F| above it stops the test"),
    "trip_displacement_m": ("m", "a measured max(|ux|, |uy|) above it stops the test"),
    "watchdog_s": ("s", "longest time without a complete measurement"),
    "platen_mass_kg": ("kg", "platen mass m_p: m_p a in the measured force"),
    "rig_friction_N": ("N", "rig friction F0"),
    "rig_friction_coeff": ("-", "rig friction per vertical load c_W"),
    "rig_friction_vref_m_s": ("m/s", "velocity v_ref of the rig friction's tanh"),
    "rig_viscous_Ns_per_m": ("N s/m", "viscous rig force c_v"),
    "noise_u_m": ("m", "sensor noise standard deviation of u"),
    "noise_v_m_s": ("m/s", "sensor noise standard deviation of v"),
    "noise_F_N": ("N", "sensor noise standard deviation of F"),
    "noise_W_N": ("N", "sensor noise standard deviation of W"),
    "bandwidth_Hz": ("Hz", "bandwidth of the horizontal servo (second order)"),
    "damping": ("-", "damping ratio of the horizontal servo"),
    "vertical_tau_s": ("s", "time constant of the vertical load servo"),
    "buffer_samples": ("-", "setpoints the receive buffer holds beyond the one played"),
    "extrapolate_s": ("s", "constant-velocity run-on after a buffer underrun"),
    "stop_decel_m_s2": ("m/s^2", "deceleration of the rig's own stop (0: half of a_max_m_s2)"),
    "status_interval_s": ("s", "period of the RIG_STATUS report"),
}
#: the numbers of a rig description that must be > 0 (a safety setting of 0 would trip at once,
#: never "off": checks.py), by block
_POSITIVE = (("limits", "trip_force_N"), ("limits", "trip_displacement_m"),
             ("limits", "watchdog_s"), ("limits", "a_max_m_s2"),
             ("controller", "status_interval_s"))
#: the blocks of a rig description: their default (a key left out keeps it) and meaning
_BLOCKS: dict[str, tuple[Any, str]] = {
    "limits": (RigLimits(), "limits checked before a protocol is sent, and the safety trips"),
    "effects": (EUCENTRE_SIM_EFFECTS, "the rig's own effects on the measured force and its"
                " sensor noise (docs/rig-log-format.md, rig_effects; default eucentre-sim's)"),
    "actuator": (Actuator(), "tracking of the actuators (the simulated rig)"),
    "controller": (Controller(), "the rig controller's setpoint stream"),
}


def _number_key(name: str, default: float) -> Key:
    unit, doc = _FIELD_DOCS[name]
    if name == "buffer_samples":
        return Key("integer", doc, unit, default=default, ge=2)
    positive = name in (k for _, k in _POSITIVE)
    return Key("number", doc, unit, default=default, gt=0 if positive else None,
               ge=None if positive else 0)


#: the keys of a rig description (:mod:`bearing_model.io.schemas` makes its JSON Schema from
#: them: :func:`rig_bridge.formats.kinds`)
RIG_KEYS: dict[str, Key] = {
    "name": Key("string", "the rig's name", default="rig"),
    "description": Key("string", "free text", default=""),
    **{block: Key("object", doc, keys={f.name: _number_key(f.name, getattr(base, f.name))
                                       for f in fields(base)})
       for block, (base, doc) in _BLOCKS.items()},
}


RIG_PRESETS: dict[str, dict[str, Any]] = {
    "eucentre-sim": {
        "name": "eucentre-sim",
        "description": "EUCENTRE-like full-scale bearing tester (+-0.48 m, 2 MN horizontal, 50 MN"
        " vertical); effect magnitudes are plausible assumptions, not the lab's data",
    },
    "ideal": {
        "name": "ideal",
        "description": "Ideal rig: no friction, no platen mass, no noise, fast actuator",
        "effects": {k: 0.0 for k in asdict(RigEffects())} | {"rig_friction_vref_m_s": 0.002},
        "actuator": {"bandwidth_Hz": 60.0, "damping": 0.9, "vertical_tau_s": 0.01},
    },
}


#: A rig description: a :class:`RigDescription`, a preset name, a .json/.toml file, its mapping,
#: or ``None`` for the default ``eucentre-sim``.
RigSource: TypeAlias = RigDescription | str | Path | Mapping[str, Any] | None


def load_rig(source: RigSource) -> RigDescription:
    """Rig description from a preset name, a .json/.toml path, a mapping or ``None`` (default
    ``eucentre-sim``)."""
    if source is None:
        source = "eucentre-sim"
    if isinstance(source, RigDescription):
        return source
    if isinstance(source, Mapping):
        return RigDescription.from_dict(source)
    s = str(source)
    if s in RIG_PRESETS:
        return RigDescription.from_dict(RIG_PRESETS[s])
    p = Path(s)
    if not p.exists():
        raise RigError(f"rig '{s}' is neither a file nor a preset ({', '.join(RIG_PRESETS)})")
    try:
        data = load_json_or_toml(p)
    except ValueError as exc:
        raise RigError(f"{p}: cannot parse: {exc}") from None
    try:
        return RigDescription.from_dict(data)
    except RigError as exc:
        raise with_format(exc, RIG_FORMAT) from None
