"""The numerical side of a hybrid test (docs/hybrid.md): the building's equation of motion, its
explicit integrator, the command extrapolation and the energy bookkeeping. Pure numerics, no I/O
and no clock; :mod:`rig_bridge.hybrid.bridge` drives it from the rig's measurements. SI units (m, s,
kg, N, J); forces on the bearing are its resisting force.

The building is the shear-type stick model of ``vfs analyze``
(:class:`bearing_model.analysis.structure.Structure`) on ``n_bearings`` identical bearings,
uni-directional (x): levels 0 (isolation slab) .. n, displacements relative to the ground::

    M a + C v + K d + e0 n_b r = -M 1 ag

with ``r`` the force of the one tested bearing (the rig's measurement less its known effects),
counted ``n_b`` times (``e0``: the slab's dof).

Integration: explicit Newmark (beta = 0, gamma = 1/2; the central-difference method in
Newmark's form, OpenFresco's ``NewmarkExplicit``). The displacement of step ``n + 1`` is an
explicit function of step ``n``, so it is known before the rig is asked for the force there,
which is what a test needs; the force enters only the acceleration. No iteration (a specimen
cannot be asked twice), and the scheme is second-order accurate. Conditionally stable: ``h
omega_max <= 2`` (undamped), ``omega_max`` of the building with the isolation layer at its
stiffest, the bearings' initial (pre-sliding) stiffness; :func:`stability_limit` computes it.
Unconditionally stable schemes (alpha-OS) need a linear predictor stiffness of the specimen;
for a friction bearing that stiffness is either the pre-sliding spring (far too stiff while
sliding) or W/R (far too soft while sticking), and the explicit scheme is stable at the rig
rate anyway (about 2.7 ms for the buildings in docs/hybrid.md against a 1 ms period).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bearing_model.analysis.stick import matrices, post_elastic_stiffness
from bearing_model.analysis.structure import Structure
from bearing_model.spec import BearingSpec
from bearing_model.units import G

from ..errors import RigError

#: The energy terms of :class:`ExplicitNewmark` (J), in the order of :meth:`ExplicitNewmark.
#: energies`.
ENERGY_TERMS = ("E_input", "E_kinetic", "E_damping", "E_strain", "E_bearing", "E_residual")


@dataclass(frozen=True)
class Building:
    """The stick model's matrices in x (levels 0..n; ``M``, ``K`` [N/m] without the bearings,
    ``C`` [N s/m] as ``vfs analyze`` builds it), the bearing count, the weight on one bearing
    [N] and the weight on the isolation layer [N]."""

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    n_bearings: int
    weight_per_bearing: float
    weight_total: float
    name: str = ""

    @classmethod
    def of(cls, structure: Structure, spec: BearingSpec) -> Building:
        """The building of ``structure`` on bearings ``spec`` (the damping of ``vfs analyze``:
        stiffness-proportional damping uses the layer's post-elastic stiffness W/R)."""
        if not structure.base_mass > 0:
            raise RigError("structure base_mass: a hybrid test needs an isolation slab with mass"
                           " > 0 kg (the explicit integrator inverts the mass matrix)")
        nb = structure.n_bearings
        W_total = structure.total_weight
        W_b = W_total / nb
        k2 = post_elastic_stiffness(spec, None, W_b)
        M, K, C, _ = matrices(structure, None if k2 is None else nb * k2, W_total, False)
        return cls(M, K, C, nb, W_b, W_total, structure.name)

    @property
    def levels(self) -> int:
        return int(self.M.shape[0])


def stability_limit(building: Building, k_bearing: float) -> tuple[float, float]:
    """``(omega_max [rad/s], h_max [s])`` of explicit Newmark for ``building`` with each bearing
    as a spring ``k_bearing`` [N/m] (its initial stiffness): ``h_max = 2 / omega_max``
    (undamped; damping lowers it slightly)."""
    K = building.K.copy()
    K[0, 0] += building.n_bearings * k_bearing
    m = np.diag(building.M)
    w2 = np.linalg.eigvalsh(K / np.sqrt(np.outer(m, m)))
    wmax = math.sqrt(max(float(w2.max()), 0.0))
    return wmax, (2.0 / wmax if wmax > 0 else math.inf)


Vector = list[float]
#: A matrix as its rows' nonzero entries, ``((j, A_ij), ...)`` per row (:func:`sparse_rows`).
Rows = tuple[tuple[tuple[int, float], ...], ...]


def sparse_rows(A: np.ndarray) -> Rows:
    """The nonzero entries of each row of ``A`` (an exact zero adds nothing to a row's sum: the
    stick model's M is diagonal, its K and C tridiagonal)."""
    return tuple(tuple((j, float(x)) for j, x in enumerate(row) if x != 0.0) for row in A)


def _mul(rows: Rows, x: Sequence[float]) -> Vector:
    """``A x`` of :func:`sparse_rows` ``rows`` on plain floats."""
    out = []
    for row in rows:
        s = 0.0
        for j, c in row:
            s += c * x[j]
        out.append(s)
    return out


def _dot(x: Sequence[float], y: Sequence[float]) -> float:
    s = 0.0
    for p, q in zip(x, y, strict=True):
        s += p * q
    return s


class ExplicitNewmark:
    """Explicit Newmark (beta 0, gamma 1/2) on a :class:`Building` with step ``h`` [s] (record
    time), from rest. ``d``, ``v``, ``a``: the state of the last completed step ``n`` (lists of
    floats, levels 0..n, replaced at each step, never modified); :meth:`predict` gives the
    displacement of step ``n + 1`` (all levels); :meth:`complete` takes that step's ground
    acceleration and bearing force and finishes it.

    Plain Python floats on the matrices' nonzero entries, not numpy: at a few levels numpy's
    per-call overhead is most of the cost, and this runs once per rig tick (2 kHz) in the
    control loop. The same operations as the matrix form (a sum's order differs from BLAS's
    only at rounding).

    Energy balance (trapezoidal increments, J): ``E_input = -sum dd . M 1 (ag0 + ag1)/2``,
    ``E_damping = sum dd . C (v0 + v1)/2``, ``E_bearing = n_b sum dd0 (r0 + r1)/2``,
    ``E_kinetic = v M v / 2``, ``E_strain = d K d / 2``; ``E_residual`` = input minus the rest."""

    def __init__(self, building: Building, h: float, ag0: float = 0.0) -> None:
        self.b = building
        self.h = h
        n = building.levels
        self._M, self._K, self._C = (sparse_rows(x) for x in (building.M, building.K,
                                                                building.C))
        self._solve = sparse_rows(np.linalg.inv(building.M + 0.5 * h * building.C))
        self._Mr = [float(x) for x in building.M @ np.ones(n)]
        self._nb = float(building.n_bearings)
        self.d: Vector = [0.0] * n
        self.v: Vector = [0.0] * n
        self.a: Vector = [-ag0] * n  # at rest, no bearing force
        self._Kd: Vector = [0.0] * n  # K d
        self.ag = ag0
        self.r = 0.0
        self.n = 0
        self.E_input = self.E_damping = self.E_bearing = 0.0
        self._hh = 0.5 * h
        self._h2 = 0.5 * h * h
        self._next: Vector = [x + h * y + self._h2 * z for x, y, z in zip(self.d, self.v,
                                                                         self.a, strict=True)]

    def predict(self) -> Vector:
        """Displacements [m] of step ``n + 1`` (explicit; no force needed)."""
        return self._next

    def predicted_velocity(self) -> Vector:
        """The velocity [m/s] of step ``n + 1`` extrapolated from step ``n`` (``v + h a``)."""
        h = self.h
        return [v + h * a for v, a in zip(self.v, self.a, strict=True)]

    def complete(self, ag1: float, r1: float) -> None:
        """Step ``n + 1`` with the ground acceleration ``ag1`` [m/s^2] and the force ``r1`` [N]
        of one bearing at the predicted displacement."""
        h, hh, C = self.h, self._hh, self._C
        d0, v0 = self.d, self.v
        d1 = self._next
        vp = [v + hh * a for v, a in zip(v0, self.a, strict=True)]
        self._Kd = Kd1 = _mul(self._K, d1)  # also the strain energy's
        rhs = [-m * ag1 - c - k for m, c, k in zip(self._Mr, _mul(C, vp), Kd1, strict=True)]
        rhs[0] -= self._nb * r1
        a1 = _mul(self._solve, rhs)
        v1 = [v + hh * a for v, a in zip(vp, a1, strict=True)]
        dd = [p - q for p, q in zip(d1, d0, strict=True)]
        self.E_input -= _dot(dd, self._Mr) * 0.5 * (self.ag + ag1)
        self.E_damping += _dot(dd, _mul(C, [0.5 * (p + q) for p, q in zip(v0, v1,
                                                                          strict=True)]))
        self.E_bearing += self._nb * dd[0] * 0.5 * (self.r + r1)
        self.d, self.v, self.a, self.ag, self.r = d1, v1, a1, ag1, r1
        self.n += 1
        h2 = self._h2
        self._next = [x + h * y + h2 * z for x, y, z in zip(d1, v1, a1, strict=True)]

    def energies(self) -> tuple[float, ...]:
        """The :data:`ENERGY_TERMS` [J] at step ``n``."""
        ek = 0.5 * _dot(self.v, _mul(self._M, self.v))
        es = 0.5 * _dot(self.d, self._Kd)
        res = self.E_input - ek - self.E_damping - es - self.E_bearing
        return self.E_input, ek, self.E_damping, es, self.E_bearing, res


def extrapolation_weights(order: int, s: float) -> tuple[float, ...]:
    """Weights of the Lagrange polynomial of degree ``order`` through samples at steps
    ``0, -1, ..., -order`` evaluated ``s`` steps ahead: ``x(s) ~ sum w_i x_{-i}`` (exact for
    polynomials of that degree; ``order`` 0 holds the last sample)."""
    nodes = [-i for i in range(order + 1)]
    out = []
    for i, xi in enumerate(nodes):
        w = 1.0
        for j, xj in enumerate(nodes):
            if j != i:
                w *= (s - xj) / (xi - xj)
        out.append(w)
    return tuple(out)


def extrapolate(history: Sequence[float] | np.ndarray, weights: Sequence[float]) -> float:
    """``sum w_i history[-1 - i]`` (newest last; missing older samples count as the oldest)."""
    n = len(history)
    return sum(w * history[max(n - 1 - i, 0)] for i, w in enumerate(weights))


def weight_per_bearing(structure: Structure) -> float:
    """The vertical load [N] the rig carries: one bearing's share of the building's weight."""
    return G * structure.total_mass / structure.n_bearings


__all__ = ["ENERGY_TERMS", "Building", "ExplicitNewmark", "extrapolate", "extrapolation_weights",
           "sparse_rows", "stability_limit", "weight_per_bearing"]
