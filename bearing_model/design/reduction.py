"""Damping (displacement) reduction factors eta = Sd(zeta) / Sd(5 %), zeta in percent.

Three rules, as compared in Sec. 6.2 / Fig. 6.1 of the seed:

* ``ec8-1994``: eta = sqrt(7 / (2 + zeta))   (Eurocode 8, 1994; recommended for DDBD by
  Priestley et al. 2007; the seed's Eq. 5.2)
* ``ec8-2004``: eta = sqrt(10 / (5 + zeta))  (EN 1998-1:2004 Eq. 3.6; the code's own lower limit
  eta >= 0.55 is *not* applied, as in the seed's study)
* ``asce7-16``: eta = 1 / B_M with B_M from ASCE 7-16 Table 17.7-1 (zeta <= 2: 0.8, 5: 1.0,
  10: 1.2, 20: 1.5, 30: 1.7, 40: 1.9, >= 50: 2.0), linearly interpolated between the tabulated
  values and constant outside them (the table's "<= 2" and ">= 50" rows).

All three give eta = 1 at zeta = 5 %.
"""

from __future__ import annotations

import math

import numpy as np

from ..validate import plain
from ._core import DesignError

#: ASCE 7-16 Table 17.7-1: effective damping [%] -> B_M.
ASCE7_16_TABLE = ((2.0, 0.8), (5.0, 1.0), (10.0, 1.2), (20.0, 1.5), (30.0, 1.7), (40.0, 1.9),
                  (50.0, 2.0))

RULES = ("ec8-1994", "ec8-2004", "asce7-16")
_ALIASES = {
    "ec8-1994": "ec8-1994", "ec8_1994": "ec8-1994", "ec81994": "ec8-1994", "ec8-94": "ec8-1994",
    "ec8-2004": "ec8-2004", "ec8_2004": "ec8-2004", "ec82004": "ec8-2004", "ec8-04": "ec8-2004",
    "asce7-16": "asce7-16", "asce7_16": "asce7-16", "asce716": "asce7-16", "asce": "asce7-16",
}


def normalise_rule(rule: str) -> str:
    """Canonical rule name, or :class:`DesignError` (field ``rule``) listing the known ones."""
    key = str(rule).strip().lower().replace(" ", "")
    if key not in _ALIASES:
        raise DesignError("rule", f"unknown reduction rule {rule!r} (known: {', '.join(RULES)})")
    return _ALIASES[key]


def asce7_16_bm(zeta_pct: float) -> float:
    """B_M of ASCE 7-16 Table 17.7-1 for effective damping ``zeta_pct`` [%]."""
    z, b = zip(*ASCE7_16_TABLE, strict=True)
    return float(np.interp(zeta_pct, z, b))


def reduction_factor(zeta_pct: float, rule: str = "ec8-1994") -> float:
    """Displacement reduction factor eta (<= 1 above 5 %) for damping ``zeta_pct`` in percent."""
    rule = normalise_rule(rule)
    z = float(zeta_pct)
    if not (math.isfinite(z) and z >= 0):
        raise DesignError("damping", f"must be >= 0 %, got {plain(zeta_pct)}")
    if rule == "ec8-1994":
        return math.sqrt(7.0 / (2.0 + z))
    if rule == "ec8-2004":
        return math.sqrt(10.0 / (5.0 + z))
    return 1.0 / asce7_16_bm(z)


def reduction_factors(zeta_pct: np.ndarray, rule: str = "ec8-1994") -> np.ndarray:
    """:func:`reduction_factor` over an array of damping ratios [%], elementwise the same
    floating-point operations; NaN where it would raise (not finite or < 0)."""
    rule = normalise_rule(rule)
    z = np.asarray(zeta_pct, dtype=float)
    ok = np.isfinite(z) & (z >= 0)
    zz = np.where(ok, z, 0.0)
    if rule == "ec8-1994":
        eta = np.sqrt(7.0 / (2.0 + zz))
    elif rule == "ec8-2004":
        eta = np.sqrt(10.0 / (5.0 + zz))
    else:
        zs, bs = zip(*ASCE7_16_TABLE, strict=True)
        eta = 1.0 / np.interp(zz, zs, bs)
    return np.where(ok, eta, np.nan)
