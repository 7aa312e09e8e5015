"""Friction laws of the sliding interface, one per ring, in a registry (like python-can's
``BACKENDS``) so that further laws plug in.

Each law returns the friction coefficient and its derivatives with respect to the sliding speed
[m/s] and the normal force [N], for the consistent tangent (as OpenSees' ``FrictionModel``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .errors import BearingSpecError
from .units import ABSOLUTE_ZERO_C
from .validate import NO_DEFAULT, Key, key_number, unknown_keys

#: Friction-law kinds of the compiled kernel (``VFS_LAW_*`` in bearing_model/kernel/vfs_element.h;
#: bearing_model.fast checks that the library agrees). A law's ``kernel_form()`` names one.
KERNEL_EXP = 1  #: ``mu = p0 - p1 exp(-p2 v)``, parameters ``(mu_fast, drop, rate [s/m])``
#: :class:`PTV`: ``(mu_ref, p_ref [Pa], rate [s/m], switches, diffusivity [m^2/s],
#: conductivity [W/(m K)], temperature0 [degC])``, switches = 1 pressure + 2 temperature +
#: 4 velocity; the law state is the surface temperature and its heat history (:data:`HEAT_STATE`)
KERNEL_PTV = 2
#: Every kernel kind, ``NAME: (code, what it computes)``: vfs_laws.h defines ``VFS_LAW_<NAME>``
#: from it (bearing_model.kernel.gen_laws). A new kernel form is its law here, one entry, and its
#: ``case`` in bearing_model/kernel/vfs_element.c.
KERNEL_KINDS: dict[str, tuple[int, str]] = {
    "EXP": (KERNEL_EXP, "mu = p[0] - p[1] exp(-p[2] v)"),
    "PTV": (KERNEL_PTV, "friction.PTV: p = friction.PTV.kernel_form()"),
}


@runtime_checkable
class FrictionLaw(Protocol):
    """Contract of a friction law."""

    law: ClassVar[str]
    #: True when mu depends on the normal force (the element then re-evaluates it per iteration).
    depends_on_normal: ClassVar[bool]

    def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
        """Return ``(mu, dmu/dspeed [s/m], dmu/dN [1/N])`` at sliding speed ``speed`` [m/s] >= 0
        and normal force ``normal`` [N]."""
        ...

    @property
    def mu_high(self) -> float:
        """Friction coefficient at high sliding speed (used for the pre-sliding stiffness)."""
        ...

    def to_dict(self) -> dict[str, Any]: ...


# Optional member of a law (not part of the protocol, so that user laws need not have it):
#   kernel_form() -> tuple[int, tuple[float, ...]] | None
# the law's form for the compiled kernel, ``(kind, parameters)`` with a kind of the KERNEL_*
# constants; a law without it (or returning None) runs on the Python reference path. It must
# describe the law's own ``evaluate``: bearing_model.fast ignores a kernel_form inherited by a
# subclass that overrides ``evaluate``.


def has_mu_of(cls: Any) -> bool:
    """Whether the law class ``cls`` has its own vectorised ``mu_of(p, speed)``."""
    fn = getattr(cls, "mu_of", None)
    return fn is not None and getattr(fn, "__func__", fn) is not LawBase.__dict__["mu_of"].__func__


def _kernel_form(law: Any) -> tuple[int, tuple[float, ...]] | None:
    fn = getattr(law, "kernel_form", None)
    return None if fn is None else fn()  # type: ignore[no-any-return]


def mu_array(law: Any, speed: Any, normal: Any = 0.0) -> np.ndarray:
    """Friction coefficient of ``law`` at each sliding speed [m/s] (and normal force [N]):
    the law's own vectorised ``mu_array`` when it has one, else ``evaluate`` point by point
    (laws registered by users need only ``evaluate``)."""
    fn = getattr(law, "mu_array", None)
    if fn is not None:
        return np.asarray(fn(speed, normal), dtype=float)
    return _pointwise(law, speed, normal)


def _pointwise(law: Any, speed: Any, normal: Any) -> np.ndarray:
    sp = np.asarray(speed, dtype=float)
    nn = np.broadcast_to(np.asarray(normal, dtype=float), sp.shape)
    out = [law.evaluate(float(v), float(n))[0] for v, n in zip(sp.ravel(), nn.ravel(), strict=True)]
    return np.asarray(out, dtype=float).reshape(sp.shape)


@dataclass(frozen=True)
class LawParameter:
    """One number of a friction law, as the law class declares it in ``parameters`` (the one
    place that says what calibration fits, the docs' tables and the CLI list).

    ``unit`` the SI unit ("-" dimensionless); ``fit`` how the calibration fits it: "ring" (one
    per ring), "shared" (shared by the rings, or per ring with ``shared=False``) or None (kept
    from the start bearing); ``bounds`` the fit's bounds ``(low, high)`` and ``typical`` its
    scale (the optimiser's ``x_scale``); ``start`` the value a fit starts from when the start
    bearing's law has no counterpart (None: the law's high-speed friction, ``mu_high``)."""

    name: str
    unit: str
    doc: str
    fit: str | None = None
    bounds: tuple[float, float] | None = None
    typical: float | None = None
    start: float | None = None


class OpenSeesForm(NamedTuple):
    """A law's counterpart in OpenSees: ``command`` "frictionModel" (``args`` = the model's name
    and numbers, e.g. ``("VelDependent", mu_slow, mu_fast, rate)``) or an element that has the
    law built in (``command`` "FPBearingPTV", ``args`` its friction numbers in its order)."""

    command: str
    args: tuple[Any, ...]


class LawBase:
    law: ClassVar[str] = ""
    depends_on_normal: ClassVar[bool] = False
    #: the law's numbers (see :class:`LawParameter`); empty for a law that declares none
    parameters: ClassVar[tuple[LawParameter, ...]] = ()
    #: the parameter whose value is ``mu_high`` (named by the element's friction check)
    mu_key: ClassVar[str] = "mu"

    def values(self) -> dict[str, float]:
        """The law's numbers by name (the fields of ``parameters``)."""
        return {p.name: float(getattr(self, p.name)) for p in self.parameters}

    @classmethod
    def mu_of(cls, p: Mapping[str, Any], speed: Any) -> np.ndarray:
        """mu at sliding speeds ``speed`` [m/s] for parameter values ``p`` (numbers or arrays
        that broadcast against ``speed``): the law's vectorised formula, for figures and fits."""
        raise NotImplementedError(f"law {cls.law!r} has no vectorised mu_of")

    def mu_array(self, speed: Any, normal: Any = 0.0) -> np.ndarray:
        if not has_mu_of(type(self)):
            return _pointwise(self, speed, normal)
        return np.broadcast_to(type(self).mu_of(self.values(), np.asarray(speed, dtype=float)),
                               np.shape(speed)).astype(float)

    def opensees(self) -> OpenSeesForm | None:
        """The law's OpenSees counterpart, None when OpenSees has none."""
        return None

    @classmethod
    def from_exp(cls, p: tuple[float, ...]) -> LawBase | None:
        """The law whose kernel form is ``(KERNEL_EXP, p)``, None when this law cannot take
        that form (a law class without an exponential form)."""
        return None

    @classmethod
    def start_from(cls, law: Any) -> dict[str, float]:
        """Start values of this law's parameters for a ring whose law is ``law``: its own
        values when it is of this class; else through the common exponential kernel form when
        ``law`` has a speed dependence (``p[1] != 0``) and this class takes it; else each
        parameter's ``start`` (``mu_high`` for the friction level ``mu_key``)."""
        if isinstance(law, cls):
            return law.values()
        form = _kernel_form(law)
        if form is not None and form[0] == KERNEL_EXP and form[1][1] != 0.0:
            other = cls.from_exp(form[1])
            if other is not None:
                return other.values()
        mu = float(law.mu_high)
        return {p.name: mu if p.start is None else p.start for p in cls.parameters}

    def to_dict(self) -> dict[str, Any]:
        return {"law": self.law, **asdict(self)}  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "friction") -> LawBase:
        names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        for key in d:
            if key != "law" and key not in names:
                raise BearingSpecError(f"{where}.{key}", f"unknown key for law '{cls.law}'")
        return cls(  # type: ignore[call-arg]
            **{n: key_number(d, n, where, error=BearingSpecError) for n in names}
        )


@dataclass(frozen=True)
class Coulomb(LawBase):
    """Constant friction coefficient ``mu`` [-]."""

    mu: float
    law: ClassVar[str] = "coulomb"
    parameters: ClassVar[tuple[LawParameter, ...]] = (
        LawParameter("mu", "-", "friction coefficient", "ring", (0.0, 0.6), 0.05),
    )

    def __post_init__(self) -> None:
        if self.mu < 0:
            raise BearingSpecError("mu", f"must be >= 0, got {self.mu}")

    def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
        return self.mu, 0.0, 0.0

    @classmethod
    def mu_of(cls, p: Mapping[str, Any], speed: Any) -> np.ndarray:
        mu, _ = np.broadcast_arrays(np.asarray(p["mu"], dtype=float), np.asarray(speed))
        return mu.astype(float)

    def kernel_form(self) -> tuple[int, tuple[float, ...]]:
        return KERNEL_EXP, (self.mu, 0.0, 0.0)

    @classmethod
    def from_exp(cls, p: tuple[float, ...]) -> Coulomb:
        return cls(p[0])

    def opensees(self) -> OpenSeesForm:
        return OpenSeesForm("frictionModel", ("Coulomb", self.mu))

    @property
    def mu_high(self) -> float:
        return self.mu


@dataclass(frozen=True)
class Mokha(LawBase):
    """Mokha et al. (1988), seed Eq. 2.37: ``mu(v) = mu_max [1 - (1 - mu_ratio) exp(-alpha v)]``.

    ``mu_max`` [-] is the friction at high speed, ``mu_ratio`` in (0, 1] the ratio of slow to fast
    friction (the seed's mu-tilde_v; 1 is Coulomb), ``alpha`` [s/m] >= 0 the transition rate.
    """

    mu_max: float
    mu_ratio: float
    alpha: float
    law: ClassVar[str] = "mokha"
    parameters: ClassVar[tuple[LawParameter, ...]] = (
        LawParameter("mu_max", "-", "friction at high speed", "ring", (1e-4, 0.6), 0.05),
        LawParameter("mu_ratio", "-", "slow over fast friction, in (0, 1] (1: Coulomb)",
                     "shared", (0.02, 1.0), 0.5, 1.0),
        LawParameter("alpha", "s/m", "transition rate, >= 0", "shared", (0.5, 2000.0), 30.0,
                     20.0),
    )
    mu_key: ClassVar[str] = "mu_max"

    def __post_init__(self) -> None:
        if self.mu_max < 0:
            raise BearingSpecError("mu_max", f"must be >= 0, got {self.mu_max}")
        if not 0.0 < self.mu_ratio <= 1.0:
            raise BearingSpecError("mu_ratio", f"must be in (0, 1], got {self.mu_ratio}")
        if self.alpha < 0:
            raise BearingSpecError("alpha", f"must be >= 0 s/m, got {self.alpha}")

    def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
        e = math.exp(-self.alpha * speed)
        drop = self.mu_max * (1.0 - self.mu_ratio)
        return self.mu_max - drop * e, drop * self.alpha * e, 0.0

    @classmethod
    def mu_of(cls, p: Mapping[str, Any], speed: Any) -> np.ndarray:
        return p["mu_max"] * (1.0 - (1.0 - p["mu_ratio"]) * np.exp(-p["alpha"] * np.asarray(speed)))

    def kernel_form(self) -> tuple[int, tuple[float, ...]]:
        # the same drop as evaluate computes, so that both round alike
        return KERNEL_EXP, (self.mu_max, self.mu_max * (1.0 - self.mu_ratio), self.alpha)

    @classmethod
    def from_exp(cls, p: tuple[float, ...]) -> Mokha:
        """The Mokha law of the kernel form ``(mu_fast, drop, rate)``: ``mu_ratio = 1 -
        drop/mu_fast`` (1 for ``mu_fast`` 0); :class:`BearingSpecError` when it has none
        (``drop`` < 0 or >= ``mu_fast``)."""
        mu_fast, drop, rate = p[0], p[1], p[2]
        if mu_fast <= 0 and drop != 0:
            raise BearingSpecError("mu_ratio", f"no ratio for a drop {drop} from mu_fast 0")
        return cls(mu_fast, 1.0 - drop / mu_fast if mu_fast > 0 else 1.0, rate)

    def opensees(self) -> OpenSeesForm:
        return OpenSeesForm("frictionModel",
                            ("VelDependent", self.mu_max * self.mu_ratio, self.mu_max, self.alpha))

    @property
    def mu_high(self) -> float:
        return self.mu_max


@dataclass(frozen=True)
class VelDependent(LawBase):
    """OpenSees' ``VelDependent``: ``mu = mu_fast - (mu_fast - mu_slow) exp(-trans_rate v)``.

    The same curve as :class:`Mokha` with ``mu_slow = mu_max mu_ratio``; kept for one-to-one
    cross-checks against OpenSees models.
    """

    mu_slow: float
    mu_fast: float
    trans_rate: float
    law: ClassVar[str] = "vel_dependent"
    parameters: ClassVar[tuple[LawParameter, ...]] = (
        LawParameter("mu_slow", "-", "friction at rest", "ring", (0.0, 0.6), 0.05),
        LawParameter("mu_fast", "-", "friction at high speed", "ring", (1e-4, 0.6), 0.05),
        LawParameter("trans_rate", "s/m", "transition rate, >= 0", "shared", (0.5, 2000.0),
                     30.0, 20.0),
    )
    mu_key: ClassVar[str] = "mu_fast"

    def __post_init__(self) -> None:
        if self.mu_slow < 0:
            raise BearingSpecError("mu_slow", f"must be >= 0, got {self.mu_slow}")
        if self.mu_fast < 0:
            raise BearingSpecError("mu_fast", f"must be >= 0, got {self.mu_fast}")
        if self.trans_rate < 0:
            raise BearingSpecError("trans_rate", f"must be >= 0 s/m, got {self.trans_rate}")

    def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
        e = math.exp(-self.trans_rate * speed)
        drop = self.mu_fast - self.mu_slow
        return self.mu_fast - drop * e, drop * self.trans_rate * e, 0.0

    @classmethod
    def mu_of(cls, p: Mapping[str, Any], speed: Any) -> np.ndarray:
        drop = p["mu_fast"] - p["mu_slow"]
        return p["mu_fast"] - drop * np.exp(-p["trans_rate"] * np.asarray(speed))

    def kernel_form(self) -> tuple[int, tuple[float, ...]]:
        return KERNEL_EXP, (self.mu_fast, self.mu_fast - self.mu_slow, self.trans_rate)

    @classmethod
    def from_exp(cls, p: tuple[float, ...]) -> VelDependent:
        return cls(p[0] - p[1], p[0], p[2])

    def opensees(self) -> OpenSeesForm:
        return OpenSeesForm("frictionModel",
                            ("VelDependent", self.mu_slow, self.mu_fast, self.trans_rate))

    @property
    def mu_high(self) -> float:
        return self.mu_fast


# ---- pressure, temperature and velocity (Kumar, Whittaker and Constantinou 2015) -------------

#: Pressure scale of the pressure factor [Pa] (``k_p = 0.7^((p - p_ref)/50 MPa)``).
PTV_PRESSURE_SCALE = 50e6
#: base of the pressure and temperature factors (0.7): its logarithm, ``log(0.7)``
PTV_LN07 = -0.35667494393873245
_LN07 = PTV_LN07
#: temperature factor ``k_T = 0.79 (0.7^(T/50 degC) + 0.4)``: gain, scale [degC], offset
PTV_TEMPERATURE_GAIN = 0.79
PTV_TEMPERATURE_SCALE = 50.0
PTV_TEMPERATURE_OFFSET = 0.4
#: velocity factor ``k_v = 1 - 0.5 exp(-rate |v|)``: the drop at rest
PTV_VELOCITY_DROP = 0.5
#: bits of the kernel form's ``switches`` number: the factor is on when its bit is set
PTV_SWITCHES = {"pressure": 1, "temperature": 2, "velocity": 4}

#: The heat kernel ``tau^-1/2`` [s^-1/2] of the semi-infinite solid as a sum of exponentials:
#: ``tau^-1/2 ~ HEAT_DIRECT delta(tau) + sum_m w_m exp(-s_m tau)`` with the rates
#: ``HEAT_RATES`` = 1e-6 6^m [1/s] (so that each step's decay factor is the previous one to the
#: 6th power: one ``exp`` per step) and non-negative weights fitted to the constant-flux response
#: ``2 sqrt(t)`` over t in [1e-4 s, 1e4 s] (max relative error 0.18 %). bearing_model/kernel/
#: vfs_element.c holds the same numbers (tests compare the two paths to the last bit).
HEAT_RATES = (1e-06, 6e-06, 3.6e-05, 0.000216, 0.0012959999999999998, 0.007776,
              0.046655999999999996, 0.27993599999999996, 1.679616, 10.077696, 60.466176,
              362.797056, 2176.7823359999998, 13060.694016)
#: ``w_m / s_m`` [s^1/2] of the fit (the weights divided by the rates).
HEAT_GAINS = (460.8271106132982, 0.0, 304.34370928988693, 62.76904549444236,
              28.17117010361571, 11.471689524226942, 4.677534687130901, 1.9112068690609476,
              0.7798650483484486, 0.31848315255420456, 0.1299770926495867, 0.0530954929727009,
              0.0216243087086923, 0.009082967303029875)
#: weight of the direct (faster than 1e-4 s) part [s^1/2]
HEAT_DIRECT = 0.0058951062059185285
#: Entries of the friction-law state of a bearing with a :class:`PTV` ring: ``law[0]`` the
#: surface temperature rise over ``temperature0`` [K], ``law[1:]`` the heat-history modes [K].
HEAT_STATE = 1 + len(HEAT_RATES)


def heat_step(law: tuple[float, ...], q: float, dt: float, scale: float) -> tuple[float, ...]:
    """The law state ``dt`` [s] after ``law`` when the surface receives the heat flux ``q``
    [W/m^2] over the step: Kumar's semi-infinite solid, ``dT(t) = scale int_0^t q(t - tau)
    tau^-1/2 dtau`` with ``scale = sqrt(diffusivity/pi)/conductivity``, for a flux constant
    over each step, evaluated recursively (cost independent of the history's length). ``dt``
    <= 0: no time passes, the state is returned unchanged."""
    if not dt > 0.0:
        return law
    a = -math.expm1(-HEAT_RATES[0] * dt)  # 1 - d, accurate for tiny s dt
    d = math.exp(-HEAT_RATES[0] * dt)
    sq = scale * q
    total = scale * HEAT_DIRECT * q
    modes = []
    for m in range(len(HEAT_RATES)):
        g = d * law[1 + m] + HEAT_GAINS[m] * sq * a
        modes.append(g)
        total += g
        d2 = d * d
        d3 = d2 * d
        a = a * ((1.0 + d + d2) * (1.0 + d3))  # 1 - d^6 without cancellation
        d = d3 * d3
    return (total, *modes)


def heating_closed_form(q: float, t: Any, diffusivity: float, conductivity: float) -> Any:
    """Kumar et al. (2015): temperature rise [K] of a semi-infinite solid's surface after ``t``
    [s] of a constant heat flux ``q`` [W/m^2]: ``2 q sqrt(diffusivity t / pi) / conductivity``."""
    return 2.0 * q * np.sqrt(diffusivity * np.asarray(t, dtype=float) / math.pi) / conductivity


#: The accepted range of each number of :class:`PTV`: ``(">" or ">=", low, high)``, SI. Typo
#: guards beyond any sliding bearing: a reference pressure up to 500 MPa (above the strength of
#: every sliding material; a study's design may size its pads to 200 MPa) keeps the pressure
#: factor at zero pressure (uplift) at most 0.7^-10 = 35; the thermal properties span polymers
#: to copper (diffusivity 1e-7 to 1.1e-4 m^2/s, conductivity 0.2 to 400 W/(m K)) with margin.
PTV_BOUNDS = {
    "mu_ref": ("ge", 0.0, 2.0),
    "p_ref": ("gt", 0.0, 500e6),
    "rate": ("ge", 0.0, 1e4),
    "diffusivity": ("gt", 0.0, 1e-2),
    "conductivity": ("gt", 0.0, 1e4),
    "temperature0": ("ge", ABSOLUTE_ZERO_C, 1000.0),
}


def _ptv_factors(p: Mapping[str, Any], speed: Any, pressure: Any, temperature: Any
                 ) -> tuple[Any, Any, Any]:
    """Kumar's factors ``(k_p, k_T, k_v)`` of the :class:`PTV` values ``p`` (switches
    ``pressure``/``temperature``/``velocity``, default on; 1 when off) at sliding speed [m/s],
    contact pressure [Pa] and surface temperature [degC], numbers or arrays. (The element's
    :meth:`PTV.evaluate_ptv` computes the same in the kernel's order of operations.)"""
    kp = np.exp(_LN07 * ((pressure - p["p_ref"]) / PTV_PRESSURE_SCALE)) \
        if p.get("pressure", True) else 1.0
    kt = PTV_TEMPERATURE_GAIN * (np.exp(_LN07 * (temperature / PTV_TEMPERATURE_SCALE))
                                 + PTV_TEMPERATURE_OFFSET) if p.get("temperature", True) else 1.0
    kv = 1.0 - PTV_VELOCITY_DROP * np.exp(-p["rate"] * speed) if p.get("velocity", True) else 1.0
    return kp, kt, kv


@dataclass(frozen=True)
class PTV(LawBase):
    """Friction that depends on pressure, temperature and velocity (Kumar, Whittaker and
    Constantinou 2015; OpenSees' ``FPBearingPTV``)::

        mu = mu_ref k_p k_T k_v,   k_p = 0.7^((p - p_ref)/50 MPa),
        k_T = 0.79 (0.7^(T/50) + 0.4),   k_v = 1 - 0.5 exp(-rate |v|)

    with ``p`` = N / (pi r0^2) [Pa] the contact pressure of the pad, ``T`` [degC] the
    temperature of the sliding surface, ``v`` [m/s] the sliding speed. ``mu_ref`` [-] is the
    friction at ``p_ref`` [Pa], 20 degC and high speed; ``rate`` [s/m]. The surface heats by
    the flux ``mu p |v|`` through Kumar's semi-infinite solid (thermal ``diffusivity`` [m^2/s]
    and ``conductivity`` [W/(m K)] of the surface material) from ``temperature0`` [degC]; the
    element keeps the temperature in its state (see docs/element.md, "Frictional heating").
    ``pressure`` / ``temperature`` / ``velocity`` switch a factor off (it is then 1).
    """

    mu_ref: float
    p_ref: float
    rate: float
    diffusivity: float
    conductivity: float
    temperature0: float = 20.0
    pressure: bool = True
    temperature: bool = True
    velocity: bool = True
    law: ClassVar[str] = "ptv"
    parameters: ClassVar[tuple[LawParameter, ...]] = (
        LawParameter("mu_ref", "-", "friction at p_ref, 20 degC and high speed", "ring",
                     (1e-4, 0.6), 0.05),
        LawParameter("p_ref", "Pa", "reference contact pressure"),
        LawParameter("rate", "s/m", "velocity rate", "shared", (1.0, 2000.0), 30.0, 20.0),
        LawParameter("diffusivity", "m^2/s", "thermal diffusivity of the surface"),
        LawParameter("conductivity", "W/(m K)", "thermal conductivity of the surface", "shared",
                     (0.5, 500.0), 20.0),
        LawParameter("temperature0", "degC", "initial surface temperature"),
    )
    #: the key whose value sets mu_high (named by the element's friction check)
    mu_key: ClassVar[str] = "mu_ref"
    #: the pressure factor makes mu depend on N (re-evaluated in every Newton iteration)
    depends_on_normal: ClassVar[bool] = True
    #: the law keeps a surface temperature in the element's state
    thermal: ClassVar[bool] = True

    def __post_init__(self) -> None:
        for key, (op, low, high) in PTV_BOUNDS.items():
            v = float(getattr(self, key))
            ok = (v > low if op == "gt" else v >= low) and v <= high and math.isfinite(v)
            if not ok:
                unit = next(f" {p.unit}" for p in self.parameters if p.name == key)
                unit = "" if unit == " -" else unit
                sign = ">" if op == "gt" else ">="
                raise BearingSpecError(key, f"must be finite, {sign} {low:g} and <= {high:g}"
                                       f"{unit}, got {v:g}")
        for key in ("pressure", "temperature", "velocity"):
            if not isinstance(getattr(self, key), bool):
                raise BearingSpecError(key, f"must be true or false, got {getattr(self, key)!r}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "friction") -> PTV:
        names = [f.name for f in fields(cls)]
        unknown_keys({k: v for k, v in d.items() if k != "law"}, names, where,
                     error=BearingSpecError)
        num = {n: key_number(d, n, where, error=BearingSpecError)
               for n in ("mu_ref", "p_ref", "rate", "diffusivity", "conductivity")}
        t0 = key_number(d, "temperature0", where, default=20.0, error=BearingSpecError)
        flags: dict[str, bool] = {}
        for key in ("pressure", "temperature", "velocity"):
            v = d.get(key, True)
            if not isinstance(v, bool):
                raise BearingSpecError(f"{where}.{key}", f"must be true or false, got {v!r}")
            flags[key] = v
        try:
            return cls(num["mu_ref"], num["p_ref"], num["rate"], num["diffusivity"],
                       num["conductivity"], t0, flags["pressure"], flags["temperature"],
                       flags["velocity"])
        except BearingSpecError as exc:
            raise BearingSpecError(f"{where}.{exc.field}", str(exc).split(": ", 1)[1]) from None

    def factors(self, speed: float, pressure: float, temperature: float) -> tuple[float, ...]:
        """``(k_p, k_T, k_v)`` at sliding speed [m/s], contact pressure [Pa] and surface
        temperature [degC] (1 for a factor switched off)."""
        return tuple(float(k) for k in _ptv_factors(self._switched(), speed, pressure,
                                                    temperature))

    def _switched(self) -> dict[str, Any]:
        return {**self.values(), "pressure": self.pressure, "temperature": self.temperature,
                "velocity": self.velocity}

    def evaluate_ptv(self, speed: float, pressure: float, temperature: float
                     ) -> tuple[float, float, float]:
        """``(mu, dmu/dspeed [s/m], dmu/dpressure [1/Pa])`` at sliding speed [m/s] >= 0, contact
        pressure [Pa] and surface temperature [degC] (the element's call; the kernel computes
        the speed and temperature part once per trial and the pressure part per iteration, in
        this order of operations)."""
        kt = PTV_TEMPERATURE_GAIN * (math.exp(_LN07 * (temperature / PTV_TEMPERATURE_SCALE))
              + PTV_TEMPERATURE_OFFSET) if self.temperature else 1.0
        if self.velocity:
            e = math.exp(-self.rate * speed)
            kv, dkv = 1.0 - PTV_VELOCITY_DROP * e, PTV_VELOCITY_DROP * self.rate * e
        else:
            kv, dkv = 1.0, 0.0
        m = self.mu_ref * kt * kv
        m_v = self.mu_ref * kt * dkv
        if not self.pressure:
            return m, m_v, 0.0
        kp = math.exp(_LN07 * ((pressure - self.p_ref) / PTV_PRESSURE_SCALE))
        return m * kp, m_v * kp, m * (kp * (_LN07 / PTV_PRESSURE_SCALE))

    def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
        """The protocol's call, without a contact area: at the reference pressure and
        ``temperature0`` (the element calls :meth:`evaluate_ptv` with the pad's pressure and
        the surface temperature)."""
        mu, dv, _ = self.evaluate_ptv(speed, self.p_ref, self.temperature0)
        return mu, dv, 0.0

    @classmethod
    def mu_of(cls, p: Mapping[str, Any], speed: Any, pressure: Any = None,
              temperature: Any = None) -> np.ndarray:
        """mu at each speed [m/s] (and pressure [Pa], temperature [degC]; default ``p_ref``
        and ``temperature0``) for the values ``p`` (the switches ``pressure``,
        ``temperature``, ``velocity`` default on), vectorised."""
        v = np.abs(np.asarray(speed, dtype=float))
        pr = p["p_ref"] if pressure is None else np.asarray(pressure, dtype=float)
        t = p["temperature0"] if temperature is None else np.asarray(temperature, dtype=float)
        kp, kt, kv = _ptv_factors(p, v, pr, t)
        return np.broadcast_to(p["mu_ref"] * kt * kp * kv, v.shape).astype(float)

    def mu_array(self, speed: Any, normal: Any = 0.0, pressure: Any = None,
                 temperature: Any = None) -> np.ndarray:
        """mu at each speed [m/s] (and pressure [Pa], temperature [degC]; default the
        reference pressure and ``temperature0``), vectorised."""
        return self.mu_of(self._switched(), speed, pressure, temperature)

    def opensees(self) -> OpenSeesForm:
        """OpenSees' ``FPBearingPTV`` element has the law built in: ``(mu_ref, kp, p_ref, kT,
        diffusivity, conductivity, kv, rate)`` with the switches as 0/1."""
        return OpenSeesForm("FPBearingPTV", (self.mu_ref, int(self.pressure), self.p_ref,
                                             int(self.temperature), self.diffusivity,
                                             self.conductivity, int(self.velocity), self.rate))

    def kernel_form(self) -> tuple[int, tuple[float, ...]]:
        switches = sum(bit for key, bit in PTV_SWITCHES.items() if getattr(self, key))
        return KERNEL_PTV, (self.mu_ref, self.p_ref, self.rate, float(switches),
                            self.diffusivity, self.conductivity, self.temperature0)

    @classmethod
    def from_kernel(cls, p: tuple[float, ...]) -> PTV:
        """The law whose kernel form is ``(KERNEL_PTV, p)`` (the inverse of
        :meth:`kernel_form`, to the last bit); ``p[3]`` the switches, an integer of
        :data:`PTV_SWITCHES` bits."""
        sw = p[3]
        if not (math.isfinite(sw) and sw == int(sw) and 0 <= sw <= sum(PTV_SWITCHES.values())):
            raise BearingSpecError("switches", "must be an integer sum of 1 (pressure), "
                                   f"2 (temperature) and 4 (velocity), got {sw!r}")
        on = {key: bool(int(sw) & bit) for key, bit in PTV_SWITCHES.items()}
        return cls(p[0], p[1], p[2], p[4], p[5], p[6], **on)

    @property
    def heat_scale(self) -> float:
        """``sqrt(diffusivity/pi)/conductivity`` [K m^2 s^-1/2 / W] of the heat solution."""
        return math.sqrt(self.diffusivity / math.pi) / self.conductivity

    @property
    def mu_high(self) -> float:
        """Friction at high speed, the reference pressure and ``temperature0``."""
        return self.evaluate_ptv(math.inf, self.p_ref, self.temperature0)[0]


_LawBase = LawBase  # the former private name

#: Registry: law name -> class with ``from_dict``. Extend with :func:`register_law`.
FRICTION_LAWS: dict[str, Any] = {
    "coulomb": Coulomb,
    "mokha": Mokha,
    "vel_dependent": VelDependent,
    "ptv": PTV,
}


def law_from_kernel(kind: int, p: tuple[float, ...]) -> LawBase:
    """A law whose kernel form is ``(kind, p)``: the inverse of ``kernel_form`` (the FMUs'
    ``ring[i].law`` / ``ring[i].p[j]`` parameters). ``KERNEL_EXP``: :class:`Coulomb` when
    ``p[1] == 0``, else :class:`VelDependent` (its kernel form gives ``p`` back to the last
    bit but ``p[1]``, to 1 ulp of mu); ``KERNEL_PTV``: :class:`PTV`. The law validates its
    values (BearingSpecError naming its field); an unknown kind is a BearingSpecError of
    field ``law``."""
    q = tuple(float(x) for x in p)
    if kind == KERNEL_EXP and len(q) >= 3:
        return Coulomb.from_exp(q) if q[1] == 0.0 else VelDependent.from_exp(q)
    if kind == KERNEL_PTV and len(q) >= 7:
        return PTV.from_kernel(q)
    raise BearingSpecError("law", f"no friction law has the kernel form {kind!r} with "
                           f"{len(q)} parameters")


def laws_markdown(names: Any = None) -> str:
    """The Markdown table of the laws' parameters (docs/element.md's, checked by a test):
    one row per parameter of each law of ``names`` (default the registry) that declares them:
    its SI unit, meaning, and how calibration fits it (``ring``/``shared``, the fit's bounds)."""
    rows = ["| law | parameter | unit | meaning | fitted (bounds) |",
            "| --- | --- | --- | --- | --- |"]
    for name in FRICTION_LAWS if names is None else names:
        for p in getattr(FRICTION_LAWS[name], "parameters", ()):
            fit = f"{p.fit} [{p.bounds[0]:g}, {p.bounds[1]:g}]" if p.fit and p.bounds else "no"
            rows.append(f"| `{name}` | `{p.name}` | {p.unit} | {p.doc} | {fit} |")
    return "\n".join(rows) + "\n"


def law_keys(cls: Any) -> dict[str, Key] | None:
    """The keys of a friction block of law class ``cls`` beside ``law`` (for the bearing file's
    table, :func:`bearing_model.spec.bearing_keys`): its dataclass fields, with the unit and
    meaning of its ``parameters``, required unless the field has a default, and the bounds of
    :data:`PTV_BOUNDS` for the PTV law; None for a law that is no dataclass (it checks its own
    keys)."""
    import dataclasses

    if not dataclasses.is_dataclass(cls):
        return None
    params = {p.name: p for p in getattr(cls, "parameters", ())}
    bounds = PTV_BOUNDS if cls is PTV else {}
    out: dict[str, Key] = {}
    for f in dataclasses.fields(cls):
        has = f.default is not dataclasses.MISSING
        default = f.default if has else NO_DEFAULT
        if f.type in ("bool", bool):
            out[f.name] = Key("boolean", f"the {f.name} factor on (false: it is 1)",
                              default=default)
            continue
        p = params.get(f.name)
        op, low, high = bounds.get(f.name, ("", None, None))
        out[f.name] = Key("number", p.doc if p else "", p.unit if p else "", required=not has,
                          default=default, gt=low if op == "gt" else None,
                          ge=low if op == "ge" else None, le=high)
    return out


def friction_key(doc: str) -> Key:
    """The Key of a friction block ``{"law": NAME, ...}``: ``law`` selects the keys of
    :func:`law_keys`, one variant per law of the registry whose keys are known."""
    variants = {name: keys for name, cls in FRICTION_LAWS.items()
                if (keys := law_keys(cls)) is not None}
    return Key("object", doc, tag="law", variants=variants,
               keys={"law": Key("string", "the friction law (bearing_model.friction"
                                ".FRICTION_LAWS)", required=True)})


def register_law(name: str, cls: type) -> Callable[[], None]:
    """Register a friction law class (with ``from_dict``, ``evaluate``, ``mu_high``, ``to_dict``).
    Returns a function that removes it again."""
    FRICTION_LAWS[name] = cls
    return lambda: FRICTION_LAWS.pop(name, None)  # type: ignore[return-value]


def make_friction(d: Any, where: str = "friction") -> FrictionLaw:
    """Build a friction law from its description ``{"law": NAME, ...}``; errors name the field."""
    if not isinstance(d, Mapping):
        raise BearingSpecError(where, f"must be an object with a 'law' key, got {d!r}")
    law = d.get("law")
    if law not in FRICTION_LAWS:
        raise BearingSpecError(
            f"{where}.law", f"unknown friction law {law!r} (known: {', '.join(FRICTION_LAWS)})"
        )
    try:
        return FRICTION_LAWS[law].from_dict(d, where)  # type: ignore[attr-defined,no-any-return]
    except BearingSpecError as exc:
        if exc.field.startswith(where):
            raise
        raise BearingSpecError(f"{where}.{exc.field}", str(exc).split(": ", 1)[1]) from None
