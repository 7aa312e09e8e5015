"""Description of a bearing tester: limits, its own effects on the measured force, actuator,
controller.

A rig description is a JSON/TOML file or a preset name (``eucentre-sim``, ``ideal``). The bridge
checks protocols against ``limits`` and sizes its setpoint stream by ``controller``; the simulator
applies ``effects``, ``actuator`` and ``controller``; the log stores them (metadata
``rig_limits``, ``rig_effects`` and ``rig_stream``, see docs/rig-log-format.md).
:class:`RigEffects` (its formula and its field names, which are the file and metadata keys) is
the rig-log format's own, from :mod:`bearing_model.io.rig_log`.
SI units throughout.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, TypeAlias

from bearing_model.io import load_json_or_toml
from bearing_model.io.rig_log import EUCENTRE_SIM_EFFECTS, RigEffects
from bearing_model.io.rig_log import RIG_FRICTION_FORMULA as RIG_FRICTION_FORMULA  # re-export
from bearing_model.validate import closest, number, unknown_keys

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
        unknown_keys(d, ("name", "description", "limits", "effects", "actuator", "controller"),
                     "rig", error=_rig_error)
        parts: dict[str, Any] = {}
        # a key left out keeps the default rig's value (the effects: eucentre-sim's)
        defaults: tuple[tuple[str, Any], ...] = (
            ("limits", RigLimits()), ("effects", EUCENTRE_SIM_EFFECTS), ("actuator", Actuator()),
            ("controller", Controller()))
        for key, base in defaults:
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
        lim = parts["limits"]  # safety settings: 0 would trip at once, never "off" (checks.py)
        for k in ("trip_force_N", "trip_displacement_m", "watchdog_s", "a_max_m_s2"):
            number(getattr(lim, k), f"rig.limits.{k}", error=_rig_error, gt=0)
        ctl = parts["controller"]
        number(ctl.buffer_samples, "rig.controller.buffer_samples", error=_rig_error, ge=2,
               integer=True)
        number(ctl.status_interval_s, "rig.controller.status_interval_s", error=_rig_error, gt=0)
        return cls(name=str(d.get("name", "rig")), description=str(d.get("description", "")),
                   **parts)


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
    return RigDescription.from_dict(data)
