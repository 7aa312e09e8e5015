"""Shared pieces of the design tools: the error type, constants, and the closed-form backbone.

Units: SI (m, N, s). Forces are given per unit vertical load (``F/W``, dimensionless) unless a
weight is supplied. Following Sec. 2.2.1 of the seed, the design backbone makes no distinction
between the normal force N and the borne weight W (N = W); the element's backbone
(:func:`bearing_model.multilinear.backbone_force`) instead uses N of Eq. 2.29, which differs by
O(u/R)^2 + mu u/R.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import ring_overlaps_array
from ..units import G
from ..validate import MAX_LOAD, number, plain

#: Default activation displacement Delta_0 [m] (0.01 mm, Sec. 3.3 after Constantinou et al. 1999).
ACTIVATION_DISPLACEMENT = 1e-5


class DesignError(InputError):
    """Invalid design input or a design that violates a constraint; ``field`` names the
    offending quantity (an input parameter such as ``alpha2`` or a computed one such as ``mu_2``).
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message, field=field)
        self.args = (f"{field}: {message}",)

    def __str__(self) -> str:  # one clean line: "field: message"
        return str(self.args[0])


def trapz(y: np.ndarray, x: np.ndarray) -> float:
    """Trapezoidal integral (numpy 1.x/2.x neutral)."""
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


#: upper bounds of the design inputs checked by :func:`check_positive` (typo guards that keep
#: the closed forms finite, e.g. R = g T^2 / (4 pi^2 (1 - 1/alpha)); SI units, spectra in g)
LIMITS = {
    "period": 100.0, "gravity": 100.0, "alpha": 1000.0, "alpha2": 1000.0, "gamma": 1000.0,
    "design_displacement": 10.0, "activation_displacement": 1.0, "pad_radius": 100.0,
    "outer_radius": 100.0, "weight": MAX_LOAD, "scale": 1000.0, "sds": 20.0, "sd1": 20.0,
    "tl": 1000.0, "T_2": 1000.0,
}


def check_positive(name: str, value: float, *, finite: bool = True) -> float:
    """Return ``float(value)`` (> 0, and <= :data:`LIMITS` of ``name`` when it has one) or
    raise :class:`DesignError` naming ``name``."""
    return number(value, name, error=DesignError, gt=0, finite=finite, le=LIMITS.get(name))


def check_damping_pct(name: str, value: float) -> float:
    """Damping ratio in percent (the codes' convention): 1 <= zeta < 100."""
    z = check_positive(name, value)
    if z < 1.0:
        raise DesignError(
            name, f"is in percent (e.g. 10 for 10 %), got {plain(value)}; did you mean {100 * z:g}?"
        )
    if z >= 100.0:
        raise DesignError(name, f"must be < 100 %, got {plain(value)}")
    return z


@dataclass(frozen=True)
class CoulombBearing:
    """The part of a bearing the design backbone needs: R [m] (``inf`` for flat), pad radius
    r0 [m], ring outer radii [m] and one friction coefficient per ring."""

    radius_of_curvature: float
    pad_radius: float
    outer_radii: tuple[float, ...]
    mus: tuple[float, ...]

    @property
    def stroke(self) -> float:
        """Displacement [m] at which the pad starts to leave the outermost ring."""
        return self.outer_radii[-1] - self.pad_radius

    @classmethod
    def from_bearing(cls, bearing: Any) -> tuple[CoulombBearing, list[str]]:
        """Build from a bearing-file dict or a ``BearingSpec``; returns (bearing, notes).

        Rate-dependent friction laws are represented by their high-speed coefficient
        (``mu_high``), which is noted.
        """
        from ..spec import BearingSpec

        spec = bearing if isinstance(bearing, BearingSpec) else BearingSpec.from_dict(bearing)
        notes = []
        mus = []
        for i, ring in enumerate(spec.rings):
            law = ring.friction.law
            mus.append(float(ring.friction.mu_high))
            if law != "coulomb":
                notes.append(f"rings[{i}]: law '{law}' represented by its high-speed mu")
        return (
            cls(
                float(spec.radius_of_curvature),
                float(spec.pad_radius),
                tuple(float(r.outer_radius) for r in spec.rings),
                tuple(mus),
            ),
            notes,
        )


def friction_fraction(b: CoulombBearing, r: np.ndarray) -> np.ndarray:
    """F_yield / N of Eq. 2.1 at radial positions ``r`` [m] (area-weighted friction)."""
    areas, _ = ring_overlaps_array(np.asarray(r, dtype=float), b.outer_radii, b.pad_radius)
    pad = math.pi * b.pad_radius**2
    return np.asarray(np.tensordot(np.asarray(b.mus), areas, axes=1) / pad)


def backbone(b: CoulombBearing, r: np.ndarray | float) -> np.ndarray:
    """Closed-form backbone F/W of Eq. 2.1-2.4 with N = W (dimensionless)."""
    rr = np.atleast_1d(np.asarray(r, dtype=float))
    inv_r = 0.0 if math.isinf(b.radius_of_curvature) else 1.0 / b.radius_of_curvature
    return friction_fraction(b, rr) + rr * inv_r


def loop_properties(b: CoulombBearing, d: float, n: int = 2001) -> dict[str, float]:
    """Effective properties of the symmetric +-d hysteresis loop of a Coulomb VFS (N = W).

    Returns ``F_over_W`` (backbone at d), ``k_eff_over_W`` [1/m], ``T_eff`` [s], ``zeta_eff``
    (fraction; Jacobsen: E_D / (2 pi F d) with E_D = 4 int_0^d F_yield dr) and ``alpha``
    (= F(d) / F(0), the design-to-activation shear ratio).
    """
    if not d > 0:
        raise DesignError("displacement", f"must be > 0 m, got {d}")
    if d > b.stroke + 1e-12:
        raise DesignError(
            "displacement", f"{d:.4g} m exceeds the bearing stroke {b.stroke:.4g} m"
        )
    r = np.linspace(0.0, d, n)
    fy = friction_fraction(b, r)
    f_d = float(backbone(b, d)[0])
    ed = 4.0 * trapz(fy, r)
    f0 = float(fy[0])
    k = f_d / d
    return {
        "F_over_W": f_d,
        "k_eff_over_W": k,
        "T_eff": 2.0 * math.pi * math.sqrt(1.0 / (G * k)),
        "zeta_eff": ed / (2.0 * math.pi * f_d * d),
        "alpha": f_d / f0 if f0 > 0 else math.inf,
    }


def bearing_dict(
    radius_of_curvature: float,
    pad_radius: float,
    rings: Sequence[tuple[float, float]],
    activation_displacement: float,
    design: Mapping[str, Any],
    name: str | None = None,
) -> dict[str, Any]:
    """The bearing-file dict (issue 2 format) with Coulomb rings and a ``design`` block."""
    d: dict[str, Any] = {}
    if name:
        d["name"] = name
    d["radius_of_curvature"] = radius_of_curvature if math.isfinite(radius_of_curvature) else None
    d["pad_radius"] = pad_radius
    d["rings"] = [
        {"outer_radius": ro, "friction": {"law": "coulomb", "mu": mu}} for ro, mu in rings
    ]
    d["activation_displacement"] = activation_displacement
    d["design"] = dict(design)
    return d
