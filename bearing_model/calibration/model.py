"""The calibration's forward model: the fitted parameter vector (:class:`Layout`), the
element re-simulated along a record (:class:`FastElement1D`, exact and vectorised for
unidirectional records; the element itself otherwise), :class:`Model` (parameter batch ->
predicted force) and :func:`residual` (model minus measured force, separate from the fitter).

Speed: for unidirectional records (``uy = 0``), the element's return map is evaluated exactly and
vectorised by :class:`FastElement1D`: with ``e = u - u^p`` the update of Eq. 2.10-2.17 is
``e_n = clip(e_{n-1} + du_n, e_lo,n, e_hi,n)``, where the bounds follow from F_yield and the
closed-form normal force of Eq. 2.29 on either sliding branch. Maps ``x -> clip(x + d, lo, hi)``
are closed under composition, so the whole history is a parallel prefix scan (``log2 n`` numpy
passes), batched over parameter sets for the finite-difference Jacobian. It agrees with
``VFSBearing`` to round-off (see tests). Bi-directional records use the element itself
(:func:`element_run`: the compiled kernel's history loop, else the reference ``trial``).

Units: SI (m, m/s, N, s); ``alpha`` in s/m; W positive in compression.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..element import Params, State, trial
from ..errors import InputError
from ..friction import FRICTION_LAWS, has_mu_of
from ..geometry import ring_overlaps_array
from ..io.rig_log import Samples
from ..spec import BearingSpec
from .record import Record


def fittable_laws() -> tuple[str, ...]:
    """The laws :class:`Layout` fits (element path): those of ``FRICTION_LAWS`` that declare
    fitted ``parameters`` and a vectorised ``mu_of``, do not keep a thermal state (the ``ptv``
    law has its own fit, :mod:`.ptv`) and do not depend on the normal force."""
    out = []
    for name, cls in FRICTION_LAWS.items():
        params = getattr(cls, "parameters", ())
        if (any(p.fit for p in params) and not getattr(cls, "thermal", False)
                and not getattr(cls, "depends_on_normal", False)
                and has_mu_of(cls)):
            out.append(name)
    return tuple(out)


def calibration_laws() -> tuple[str, ...]:
    """Every law ``vfs calibrate --law`` fits: :func:`fittable_laws` and the laws of the
    :class:`~bearing_model.friction.PTV` family (fitted by :func:`.ptv.fit_ptv`)."""
    from ..friction import PTV

    ptv = tuple(n for n, c in FRICTION_LAWS.items() if isinstance(c, type) and issubclass(c, PTV))
    return (*fittable_laws(), *ptv)


def law_class(law: str) -> Any:
    """The class of a fittable law, :class:`InputError` naming ``law`` otherwise."""
    known = fittable_laws()
    if law not in known:
        raise InputError(f"unknown law {law!r} (known: {', '.join(known)})", field="law")
    return FRICTION_LAWS[law]


def _fit_table(attr: str) -> dict[str, Any]:
    return {p.name: getattr(p, attr) for law in ("mokha", "coulomb")
            for p in FRICTION_LAWS[law].parameters if p.fit}


#: fittable laws of the registry at import (:func:`fittable_laws` reads it anew)
LAWS = fittable_laws()
#: Bounds of the fitted parameters of the mokha and coulomb laws (the laws' ``parameters``).
BOUNDS = _fit_table("bounds")
#: Typical magnitudes (x_scale of the optimiser, finite-difference steps).
TYPICAL = _fit_table("typical")


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Layout:
    """The fitted parameter vector: names like ``mu_max[0]``, ``mu_ratio`` (shared) or
    ``mu_ratio[1]``, ``alpha``, ``mu[0]`` (coulomb); which ring each belongs to; fixed values of
    the parameters that are not fitted."""

    law: str
    n_rings: int
    shared: bool
    names: tuple[str, ...]
    fixed: Mapping[str, float]

    @classmethod
    def build(cls, spec: BearingSpec, law: str = "mokha", shared: bool = True,
              active_rings: Sequence[int] | None = None) -> Layout:
        lc = law_class(law)
        nr = spec.n_rings
        active = list(range(nr)) if active_rings is None else sorted(active_rings)
        start = start_values(spec, law)
        names: list[str] = []
        for p in lc.parameters:
            if p.fit == "ring" or (p.fit == "shared" and not shared):
                names += [f"{p.name}[{i}]" for i in active]
        for p in lc.parameters:
            if p.fit == "shared" and shared and active:
                names.append(p.name)
        fixed = {k: v for k, v in start.items() if k not in names}
        return cls(law, nr, shared, tuple(names), fixed)

    @property
    def law_class(self) -> Any:
        return FRICTION_LAWS[self.law]

    def full(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Per-ring arrays ``(P, n_rings)`` of each of the law's parameters for a batch ``x``
        ``(P, k)``."""
        x = np.atleast_2d(x)
        P = x.shape[0]
        val = {n: x[:, j] for j, n in enumerate(self.names)}

        def get(key: str) -> np.ndarray:
            if key in val:
                return val[key]
            return np.full(P, self.fixed[key])

        nr = self.n_rings
        out = {}
        for p in self.law_class.parameters:
            if p.fit == "shared" and self.shared:
                out[p.name] = np.repeat(get(p.name)[:, None], nr, axis=1)
            else:
                out[p.name] = np.stack([get(f"{p.name}[{i}]") for i in range(nr)], axis=1)
        return out

    def _param(self, name: str) -> Any:
        base = param_base(name)
        return next(p for p in self.law_class.parameters if p.name == base)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self._param(n).bounds[0] for n in self.names])
        hi = np.array([self._param(n).bounds[1] for n in self.names])
        return lo, hi

    def typical(self) -> np.ndarray:
        return np.array([self._param(n).typical for n in self.names])


def param_base(name: str) -> str:
    """``mu_max`` of ``mu_max[1]``."""
    return name.split("[", 1)[0]


def param_ring(name: str) -> int | None:
    """The ring of ``mu_max[1]`` (1); None for a shared parameter."""
    return int(name.split("[", 1)[1].rstrip("]")) if "[" in name else None


def param_label(name: str) -> str:
    """A parameter name as printed, with the ring counted from 1 (1 = centre): ``mu_max[0]`` ->
    ``mu_max[0] (ring 1)``. The names themselves (the keys of the calibration block) keep the
    0-based index of the bearing file's ``rings`` list."""
    ring = param_ring(name)
    return name if ring is None else f"{name} (ring {ring + 1})"


def start_values(spec: BearingSpec, law: str) -> dict[str, float]:
    """Parameter values of ``spec`` in the naming of :class:`Layout`: each ring's law as the
    fitted law (:meth:`bearing_model.friction.Mokha.start_from`: a Coulomb ring is a Mokha ring
    with ``mu_ratio`` 1, a Mokha ring as Coulomb uses ``mu_max``), per ring (``mu_max[0]``)
    and, for the shared parameters, the mean over the rings (``mu_ratio``)."""
    lc = law_class(law)
    per = [lc.start_from(ring.friction) for ring in spec.rings]
    out: dict[str, float] = {}
    for p in lc.parameters:
        for i, v in enumerate(per):
            out[f"{p.name}[{i}]"] = v[p.name]
        if p.fit == "shared":
            out[p.name] = float(np.mean([v[p.name] for v in per]))
    return out


# --------------------------------------------------------------------------------------------
def clip_scan(e0: float, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """All states of ``x_n = clip(x_{n-1} + d_n, lo_n, hi_n)`` from ``x_{-1} = e0`` (arrays
    ``(..., n)``, ``lo <= hi``), by a Hillis-Steele prefix scan of the clip-shift maps."""
    D = np.array(d, dtype=float, copy=True)
    A = np.array(lo, dtype=float, copy=True)
    B = np.array(hi, dtype=float, copy=True)
    n = D.shape[-1]
    k = 1
    while k < n:
        d2 = D[..., k:]
        a2 = A[..., k:]
        b2 = B[..., k:]
        nd = D[..., :-k] + d2
        na = np.minimum(np.maximum(A[..., :-k] + d2, a2), b2)
        nb = np.minimum(np.maximum(B[..., :-k] + d2, a2), b2)
        D[..., k:] = nd
        A[..., k:] = na
        B[..., k:] = nb
        k *= 2
    return np.minimum(np.maximum(e0 + D, A), B)


class FastElement1D:
    """The element along a unidirectional record (``uy = 0``), vectorised over samples and over a
    batch of friction-parameter sets; exact for the element's formulation (Eq. 2.10-2.17 with the
    force ``F = xi + N u/R`` and Eq. 2.29 for N), from the virgin state.

    ``activation_displacement`` specs get ``k_init = mu_max[0] W_nom / d`` per parameter set, as
    :meth:`BearingSpec.k_initial` does.
    """

    def __init__(self, spec: BearingSpec, record: Record) -> None:
        if record.bidirectional:
            raise InputError("FastElement1D needs a unidirectional record (uy = vy = 0)",
                             field="uy")
        self.spec = spec
        self.weight = record.nominal_weight
        u = record.ux
        self.u = u
        self.speed = np.abs(record.vx)
        self.W = record.W
        R = spec.radius_of_curvature
        r = np.abs(u)
        if np.any(r >= R):
            i = int(np.nonzero(r >= R)[0][0])
            raise InputError(f"|u| = {r[i]:.6g} m >= R = {R:.6g} m", row=i + 1, field="ux")
        self.a = ring_fractions(spec, r)  # (n_rings, n)
        if math.isfinite(R):
            self.c = np.sqrt(R * R - u * u) / R
            self.h = u / R
            self.iR = 1.0 / R
        else:
            self.c = np.ones_like(u)
            self.h = np.zeros_like(u)
            self.iR = 0.0
        self.d = np.diff(u, prepend=0.0)  # from the virgin state (u^p = 0)
        self.uplift = self.W <= 0.0

    def k_init(self, mu_high0: np.ndarray) -> np.ndarray:
        sp = self.spec
        if sp.k_init is not None:
            return np.full(mu_high0.shape, float(sp.k_init))
        assert sp.activation_displacement is not None
        return mu_high0 * self.weight / sp.activation_displacement

    def phi(self, par: Mapping[str, np.ndarray], law: str = "mokha") -> np.ndarray:
        """``sum_i A_i mu_i(v) / A`` of shape ``(P, n)`` for the per-ring parameter arrays
        ``par`` of the law ``law`` (its vectorised ``mu_of``)."""
        lc = FRICTION_LAWS[law]
        P = next(iter(par.values())).shape[0]
        out = np.zeros((P, self.u.size))
        v = self.speed
        for i in range(self.a.shape[0]):
            ai = self.a[i]
            if not np.any(ai):
                continue
            out += ai * lc.mu_of({k: a[:, i : i + 1] for k, a in par.items()}, v)
        return out

    def run(self, par: Mapping[str, np.ndarray], law: str = "mokha") -> dict[str, np.ndarray]:
        """Force ``Fx`` [N], normal force ``N`` [N], ``phi`` and the sliding flag, each
        ``(P, n)``."""
        phi = self.phi(par, law)
        ke = self.k_init(par[FRICTION_LAWS[law].mu_key][:, 0])[:, None]
        Wc = self.W * self.c
        h = self.h
        iR = self.iR
        n_hi = Wc / (1.0 - h * (h + phi))
        n_lo = Wc / (1.0 - h * (h - phi))
        e_hi = n_hi * phi / (ke - n_hi * iR)
        e_lo = -n_lo * phi / (ke - n_lo * iR)
        if self.uplift.any():
            e_hi = np.where(self.uplift, 0.0, e_hi)
            e_lo = np.where(self.uplift, 0.0, e_lo)
        e = clip_scan(0.0, np.broadcast_to(self.d, phi.shape), e_lo, e_hi)
        # elastic relation with Eq. 2.29 (holds on the yield surface too)
        N = (Wc + ke * e * h) / (1.0 + e * h * iR - h * h)
        F = (ke - N * iR) * e + N * h
        if self.uplift.any():
            F = np.where(self.uplift, 0.0, F)
            N = np.where(self.uplift, 0.0, N)
        sliding = (e >= e_hi) | (e <= e_lo)
        return {"Fx": F, "N": N, "phi": phi, "sliding": sliding & ~self.uplift}


def element_run(spec: BearingSpec, record: Record, par: Mapping[str, np.ndarray], k: int,
                law: str = "mokha") -> dict[str, np.ndarray]:
    """Parameter set ``k`` of ``par`` through the element itself (exact, sequential): the
    compiled kernel's history loop (:func:`bearing_model.fast.run_history`, ~1e-15 of the
    reference) where it applies, else the reference :func:`bearing_model.element.trial`; each
    sample ``dt = t_i - t_(i-1)`` [s] after the previous one (history-dependent laws)."""
    from .. import fast

    sp = spec_with(spec, {key: par[key][k] for key in par}, law)
    p = Params(sp, sp.k_initial(record.nominal_weight))
    dt = np.diff(record.t, prepend=record.t[0])
    if fast.applicable(p):
        out, _, (code, row, _v) = fast.run_history(p, record.ux, record.uy, record.vx,
                                                   record.vy, record.W, dt=dt)
        if code == fast.OK:
            cols = dict(zip(fast.FAST_COLUMNS, out.T, strict=True))
            return {"Fx": cols["Fx"].copy(), "Fy": cols["Fy"].copy(), "N": cols["N"].copy(),
                    "sliding": cols["sliding"] != 0.0}
        # an error: the reference raises it with its own message (below)
    st = State()
    n = record.n
    Fx, Fy, N, sl = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    ux, uy, vx, vy, W = (getattr(record, a).tolist() for a in ("ux", "uy", "vx", "vy", "W"))
    dts = dt.tolist()
    for i in range(n):
        res, st = trial(p, st, ux[i], uy[i], vx[i], vy[i], W[i], None, dts[i])
        Fx[i], Fy[i], N[i], sl[i] = res.Fx, res.Fy, res.N, res.sliding
    return {"Fx": Fx, "Fy": Fy, "N": N, "sliding": sl}


def spec_with(spec: BearingSpec, per_ring: Mapping[str, Any], law: str,
              meta: Mapping[str, Any] | None = None) -> BearingSpec:
    """``spec`` with its ring friction laws replaced by laws ``law`` whose parameters
    ``per_ring`` maps to per-ring sequences (e.g. ``mu_max``, ``mu_ratio``, ``alpha``)."""
    d = spec.to_dict()
    names = [p.name for p in law_class(law).parameters]
    for i, ring in enumerate(d["rings"]):
        ring["friction"] = {"law": law, **{n: float(per_ring[n][i]) for n in names}}
    if meta is not None:
        d.update(meta)
    return BearingSpec.from_dict(d)


# --------------------------------------------------------------------------------------------
class Model:
    """Forward model for one record: parameter batch -> predicted force(s)."""

    def __init__(self, spec: BearingSpec, record: Record, layout: Layout) -> None:
        self.spec = spec
        self.record = record
        self.layout = layout
        self.fast = None if record.bidirectional else FastElement1D(spec, record)
        self.nfev = 0

    def predict(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Predictions for a batch ``x`` ``(P, k)``: ``Fx`` (and ``Fy``) ``(P, n)``."""
        par = self.layout.full(x)
        P = next(iter(par.values())).shape[0]
        self.nfev += P
        if self.fast is not None:
            out = self.fast.run(par, self.layout.law)
            out["Fy"] = np.zeros_like(out["Fx"])
            return out
        runs = [element_run(self.spec, self.record, par, k, self.layout.law) for k in range(P)]
        return {key: np.stack([r[key] for r in runs]) for key in runs[0]}

    def residual_batch(self, x: np.ndarray) -> np.ndarray:
        """Model minus measured force [N], ``(P, n)`` or ``(P, 2n)`` for bi-directional records."""
        out = self.predict(x)
        rx = out["Fx"] - self.record.Fx
        if self.record.bidirectional:
            return np.concatenate([rx, out["Fy"] - self.record.Fy], axis=1)
        return rx


def predict(spec: BearingSpec, record: Record) -> dict[str, np.ndarray]:
    """Re-simulate ``spec`` along ``record``: ``Fx``, ``Fy``, ``N`` [N] and ``sliding`` arrays."""
    law = "coulomb" if all(r.friction.law == "coulomb" for r in spec.rings) else "mokha"
    layout = Layout.build(spec, law, shared=False)
    x = np.array([start_values(spec, law)[n] for n in layout.names])
    out = Model(spec, record, layout).predict(x[None, :])
    return {k: v[0] for k, v in out.items()}


def residual(params: Mapping[str, float] | np.ndarray, record: Record, spec: BearingSpec,
             law: str = "mokha", shared: bool = True) -> np.ndarray:
    """Predicted minus measured horizontal force [N] for ``params`` (a mapping of
    :class:`Layout` names, e.g. ``{"mu_max[0]": 0.07, "mu_ratio": 0.5, "alpha": 20}``; missing
    names take ``spec``'s values), by re-simulating the element along ``record``. Length ``n``,
    or ``2n`` (x then y) for a bi-directional record."""
    layout = Layout.build(spec, law, shared)
    if isinstance(params, Mapping):
        unknown = [k for k in params if k not in layout.names and k not in layout.fixed]
        if unknown:
            raise InputError(f"unknown parameter {unknown[0]!r} (known: {', '.join(layout.names)})",
                             field=unknown[0])
        start = start_values(spec, law)
        x = np.array([float(params.get(n, start[n])) for n in layout.names])
    else:
        x = np.asarray(params, dtype=float)
    return Model(spec, record, layout).residual_batch(x[None, :])[0]


def ring_fractions(spec: BearingSpec, r: np.ndarray) -> np.ndarray:
    """Overlap of the pad with each ring over the pad area [-], shape ``(n_rings, n)``, at
    radial slider displacements ``r`` [m] (Eq. 2.1-2.3)."""
    a, _ = ring_overlaps_array(r, spec.outer_radii, spec.pad_radius)
    return a / (math.pi * spec.pad_radius**2)


def sliding_normal_force(spec: BearingSpec, W: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Normal force [N] on the sliding surface in steady sliding at radius ``r`` [m] under the
    vertical load ``W`` [N] (Eq. 2.29 without the friction term; ``W`` on a flat surface)."""
    R = spec.radius_of_curvature
    if not math.isfinite(R):
        return np.asarray(W, dtype=float)
    return W * (np.sqrt(R * R - r * r) / R) / (1.0 - (r / R) ** 2)


def apparent_friction(record: Samples, spec: BearingSpec, N: np.ndarray) -> np.ndarray:
    """Friction force along the sliding direction over N [-]: ``(F - N u/R) . v/|v| / N``
    (0 where the slider is at rest)."""
    R = spec.radius_of_curvature
    speed = record.speed()
    if math.isfinite(R):
        fx = record.Fx - N * record.ux / R
        fy = record.Fy - N * record.uy / R
    else:
        fx, fy = record.Fx, record.Fy
    with np.errstate(invalid="ignore", divide="ignore"):
        return (fx * record.vx + fy * record.vy) / np.where(speed > 0, speed, 1.0) / N


__all__ = ["BOUNDS", "LAWS", "TYPICAL", "FastElement1D", "Layout", "Model", "apparent_friction",
           "calibration_laws", "clip_scan", "element_run", "fittable_laws", "law_class",
           "param_base", "param_ring", "predict", "residual", "ring_fractions",
           "sliding_normal_force", "spec_with", "start_values"]
