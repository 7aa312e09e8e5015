"""Geometry of a VFS sliding surface: pad/ring overlap areas (Eq. 2.2-2.3) and their radial
derivatives (Eq. 2.23-2.24).

The sliding pad is a circle of radius ``r0`` [m] whose centre is at radial distance ``r`` [m] from
the centre of the sliding surface; ring ``i`` is the annulus between the outer radii ``r_{i-1}``
and ``r_i`` (ring 1 is the central disc). Corrections to the printed equations: in Eq. 2.3 the
second arccos has ``2 r r_0`` in the denominator (printed ``2 x r_0``); in Eq. 2.24 the first case
holds for ``r <= |r_i - r_0|`` (printed ``r_i - r_0``, wrong when the pad is larger than the disc).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def circle_intersection(r: float, ri: float, r0: float) -> tuple[float, float]:
    """Area [m^2] of the intersection of circles of radii ``ri`` and ``r0`` whose centres are
    ``r`` apart, and its derivative with respect to ``r`` [m] (Eq. 2.3, 2.24)."""
    if r <= abs(ri - r0):
        m = ri if ri < r0 else r0
        return math.pi * m * m, 0.0
    if r >= ri + r0:
        return 0.0, 0.0
    k = (-r + ri + r0) * (r + ri - r0) * (r - ri + r0) * (r + ri + r0)
    sk = math.sqrt(k) if k > 0.0 else 0.0
    c1 = (r * r + ri * ri - r0 * r0) / (2.0 * r * ri)
    c2 = (r * r + r0 * r0 - ri * ri) / (2.0 * r * r0)
    c1 = 1.0 if c1 > 1.0 else (-1.0 if c1 < -1.0 else c1)
    c2 = 1.0 if c2 > 1.0 else (-1.0 if c2 < -1.0 else c2)
    area = ri * ri * math.acos(c1) + r0 * r0 * math.acos(c2) - 0.5 * sk
    return area, -sk / r


def ring_overlaps(
    r: float, outer_radii: Sequence[float], r0: float
) -> tuple[list[float], list[float], float]:
    """Overlap areas ``A_i`` of the pad with each ring, their derivatives ``dA_i/dr``, and the
    uncovered fraction of the pad (the part beyond the outermost ring, which carries no friction).
    """
    areas: list[float] = []
    slopes: list[float] = []
    prev_a = 0.0
    prev_d = 0.0
    for ri in outer_radii:
        a, d = circle_intersection(r, ri, r0)
        areas.append(a - prev_a)
        slopes.append(d - prev_d)
        prev_a, prev_d = a, d
    pad = math.pi * r0 * r0
    uncovered = 1.0 - prev_a / pad
    return areas, slopes, (uncovered if uncovered > 0.0 else 0.0)


def ring_overlaps_array(
    r: np.ndarray, outer_radii: Sequence[float], r0: float
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`ring_overlaps`: arrays of shape ``(n_rings, len(r))`` for areas and
    slopes."""
    r = np.asarray(r, dtype=float)
    cum_a = []
    cum_d = []
    for ri in outer_radii:
        a = np.empty_like(r)
        d = np.zeros_like(r)
        inside = r <= abs(ri - r0)
        outside = r >= ri + r0
        mid = ~(inside | outside)
        a[inside] = math.pi * min(ri, r0) ** 2
        a[outside] = 0.0
        rm = r[mid]
        k = (-rm + ri + r0) * (rm + ri - r0) * (rm - ri + r0) * (rm + ri + r0)
        sk = np.sqrt(np.clip(k, 0.0, None))
        c1 = np.clip((rm * rm + ri * ri - r0 * r0) / (2.0 * rm * ri), -1.0, 1.0)
        c2 = np.clip((rm * rm + r0 * r0 - ri * ri) / (2.0 * rm * r0), -1.0, 1.0)
        a[mid] = ri * ri * np.arccos(c1) + r0 * r0 * np.arccos(c2) - 0.5 * sk
        d[mid] = -sk / rm
        cum_a.append(a)
        cum_d.append(d)
    ca = np.array(cum_a)
    cd = np.array(cum_d)
    areas = np.diff(ca, axis=0, prepend=0.0)
    slopes = np.diff(cd, axis=0, prepend=0.0)
    return areas, slopes


def yield_force(
    r: float, normal: float, outer_radii: Sequence[float], r0: float, mus: Sequence[float]
) -> float:
    """F_yield [N] of Eq. 2.1 for the friction coefficients ``mus`` of each ring."""
    areas, _, _ = ring_overlaps(r, outer_radii, r0)
    pad = math.pi * r0 * r0
    return normal / pad * sum(a * m for a, m in zip(areas, mus, strict=True))


def k_vfs(
    r: float, normal: float, outer_radii: Sequence[float], r0: float, mus: Sequence[float]
) -> float:
    """K_VFS = dF_yield/dr [N/m] of Eq. 2.22 at constant friction coefficients."""
    _, slopes, _ = ring_overlaps(r, outer_radii, r0)
    pad = math.pi * r0 * r0
    return normal / pad * sum(s * m for s, m in zip(slopes, mus, strict=True))
