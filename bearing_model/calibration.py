"""Calibration of the ring friction laws from a measured bearing test (pure numerical core).

The fit re-simulates the element (:func:`bearing_model.element.trial`) along the measured
displacement, velocity and vertical load and adjusts the friction parameters so that the predicted
horizontal force matches the measured one (rig effects already removed), with bounded
least squares (``scipy.optimize.least_squares``, trust-region reflective).

Parameters (``mokha`` law, seed Eq. 2.37 ``mu(v) = mu_max [1 - (1 - mu_ratio) exp(-alpha v)]``):
``mu_max[i]`` per ring; ``mu_ratio`` and ``alpha`` [s/m] shared by all rings (``shared=True``) or
per ring (``mu_ratio[i]``, ``alpha[i]``). ``coulomb`` law: ``mu[i]`` per ring. Rings the pad never
reaches are held at their starting values.

Speed: for unidirectional records (``uy = 0``), the element's return map is evaluated exactly and
vectorised by :class:`FastElement1D`: with ``e = u - u^p`` the update of Eq. 2.10-2.17 is
``e_n = clip(e_{n-1} + du_n, e_lo,n, e_hi,n)``, where the bounds follow from F_yield and the
closed-form normal force of Eq. 2.29 on either sliding branch. Maps ``x -> clip(x + d, lo, hi)``
are closed under composition, so the whole history is a parallel prefix scan (``log2 n`` numpy
passes), batched over parameter sets for the finite-difference Jacobian. It agrees with
``VFSBearing`` to round-off (see tests). Bi-directional records use the element itself
(:func:`bearing_model.element.trial`), which is exact and slower.

Functions: :func:`residual` (model minus measured force for a parameter set, separate from the
fitter), :func:`fit` (returns a :class:`FitResult` in the style of lmfit's ``MinimizerResult``),
:func:`per_cycle_friction`, :func:`calibrated_spec`.

Units: SI (m, m/s, N, s); ``alpha`` in s/m.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError
from .geometry import ring_overlaps_array
from .spec import BearingSpec

LAWS = ("mokha", "coulomb")
#: Bounds of the fitted parameters.
BOUNDS = {"mu_max": (1e-4, 0.6), "mu_ratio": (0.02, 1.0), "alpha": (0.5, 2000.0),
          "mu": (0.0, 0.6)}
#: Typical magnitudes (x_scale of the optimiser, finite-difference steps).
TYPICAL = {"mu_max": 0.05, "mu_ratio": 0.5, "alpha": 30.0, "mu": 0.05}


# --------------------------------------------------------------------------------------------
@dataclass
class Record:
    """A bearing test as arrays of equal length ``n`` (SI): time ``t`` [s], slider displacement
    ``ux, uy`` [m] and velocity ``vx, vy`` [m/s], vertical load ``W`` [N], and the bearing's
    horizontal force ``Fx, Fy`` [N] (rig effects removed). ``weight`` [N] is the nominal vertical
    load (k_init); ``cycle`` the protocol cycle number per sample (0 outside cycles), if known."""

    t: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    W: np.ndarray
    Fx: np.ndarray
    Fy: np.ndarray
    weight: float | None = None
    cycle: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        for name in ("t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy"):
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

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def bidirectional(self) -> bool:
        return bool(np.any(self.uy != 0.0) or np.any(self.vy != 0.0))

    @property
    def nominal_weight(self) -> float:
        return float(self.weight) if self.weight else float(np.median(self.W))

    def speed(self) -> np.ndarray:
        return np.hypot(self.vx, self.vy)

    def smoothed(self, window_s: float) -> Record:
        """A copy whose kinematics and vertical load (not the forces) are smoothed with a
        Savitzky-Golay filter (cubic, ``window_s`` [s]); sensor noise in ``u`` would otherwise make
        the re-simulated element stick and slip spuriously near reversals."""
        if window_s <= 0:
            return self
        from .mcap_log import _smooth

        sm = {k: _smooth(self.t, getattr(self, k), window_s) for k in ("ux", "uy", "vx", "vy", "W")}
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
        from .mcap_log import _smooth

        out = {k: _smooth(self.t, getattr(self, k), smooth_s) if smooth_s > 0 else
               getattr(self, k).copy() for k in ("ux", "uy", "vx", "vy", "W")}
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
                out[u_name][a:b] = U + _smooth(tt, u[a:b] - U, window_s)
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
        if law not in LAWS:
            raise InputError(f"unknown law {law!r} (known: {', '.join(LAWS)})", field="law")
        nr = spec.n_rings
        active = list(range(nr)) if active_rings is None else sorted(active_rings)
        start = start_values(spec, law)
        names: list[str] = []
        if law == "coulomb":
            names += [f"mu[{i}]" for i in active]
        else:
            names += [f"mu_max[{i}]" for i in active]
            if shared:
                names += ["mu_ratio", "alpha"]
            else:
                names += [f"mu_ratio[{i}]" for i in active] + [f"alpha[{i}]" for i in active]
        if shared and law == "mokha" and not active:
            names = []
        fixed = {k: v for k, v in start.items() if k not in names}
        return cls(law, nr, shared, tuple(names), fixed)

    def full(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Per-ring parameter arrays of shape ``(P, n_rings)`` for a batch ``x`` ``(P, k)``."""
        x = np.atleast_2d(x)
        P = x.shape[0]
        val = {n: x[:, j] for j, n in enumerate(self.names)}

        def get(key: str) -> np.ndarray:
            if key in val:
                return val[key]
            return np.full(P, self.fixed[key])

        nr = self.n_rings
        if self.law == "coulomb":
            mu = np.stack([get(f"mu[{i}]") for i in range(nr)], axis=1)
            return {"mu_max": mu, "mu_ratio": np.ones((P, nr)), "alpha": np.zeros((P, nr))}
        mm = np.stack([get(f"mu_max[{i}]") for i in range(nr)], axis=1)
        if self.shared:
            ra = np.repeat(get("mu_ratio")[:, None], nr, axis=1)
            al = np.repeat(get("alpha")[:, None], nr, axis=1)
        else:
            ra = np.stack([get(f"mu_ratio[{i}]") for i in range(nr)], axis=1)
            al = np.stack([get(f"alpha[{i}]") for i in range(nr)], axis=1)
        return {"mu_max": mm, "mu_ratio": ra, "alpha": al}

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([BOUNDS[_base(n)][0] for n in self.names])
        hi = np.array([BOUNDS[_base(n)][1] for n in self.names])
        return lo, hi

    def typical(self) -> np.ndarray:
        return np.array([TYPICAL[_base(n)] for n in self.names])


def _base(name: str) -> str:
    return name.split("[", 1)[0]


def _ring(name: str) -> int | None:
    return int(name.split("[", 1)[1].rstrip("]")) if "[" in name else None


def start_values(spec: BearingSpec, law: str) -> dict[str, float]:
    """Parameter values of ``spec`` in the naming of :class:`Layout` (a Coulomb ring is a Mokha
    ring with ``mu_ratio`` 1; a Mokha ring as Coulomb uses ``mu_max``)."""
    out: dict[str, float] = {}
    ratios, alphas = [], []
    for i, ring in enumerate(spec.rings):
        d = ring.friction.to_dict()
        lawi = d.get("law")
        if lawi == "mokha":
            mm, ra, al = d["mu_max"], d["mu_ratio"], d["alpha"]
        elif lawi == "vel_dependent":
            mm, ra, al = d["mu_fast"], (d["mu_slow"] / d["mu_fast"] if d["mu_fast"] > 0 else 1.0), \
                d["trans_rate"]
        else:
            mm, ra, al = ring.friction.mu_high, 1.0, 20.0
        out[f"mu[{i}]"] = mm
        out[f"mu_max[{i}]"] = mm
        out[f"mu_ratio[{i}]"] = ra
        out[f"alpha[{i}]"] = al
        ratios.append(ra)
        alphas.append(al)
    out["mu_ratio"] = float(np.mean(ratios))
    out["alpha"] = float(np.mean(alphas))
    if law == "coulomb":
        return {k: v for k, v in out.items() if k.startswith("mu[")}
    return {k: v for k, v in out.items() if not k.startswith("mu[")}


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
        areas, _ = ring_overlaps_array(r, spec.outer_radii, spec.pad_radius)
        self.a = areas / (math.pi * spec.pad_radius**2)  # (n_rings, n)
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

    def k_init(self, mu_max0: np.ndarray) -> np.ndarray:
        sp = self.spec
        if sp.k_init is not None:
            return np.full(mu_max0.shape, float(sp.k_init))
        assert sp.activation_displacement is not None
        return mu_max0 * self.weight / sp.activation_displacement

    def phi(self, par: Mapping[str, np.ndarray]) -> np.ndarray:
        """``sum_i A_i mu_i(v) / A`` of shape ``(P, n)``."""
        mm, ra, al = par["mu_max"], par["mu_ratio"], par["alpha"]
        out = np.zeros((mm.shape[0], self.u.size))
        v = self.speed
        for i in range(self.a.shape[0]):
            ai = self.a[i]
            if not np.any(ai):
                continue
            mu = mm[:, i : i + 1] * (1.0 - (1.0 - ra[:, i : i + 1]) * np.exp(-al[:, i : i + 1] * v))
            out += ai * mu
        return out

    def run(self, par: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Force ``Fx`` [N], normal force ``N`` [N], ``phi`` and the sliding flag, each
        ``(P, n)``."""
        phi = self.phi(par)
        ke = self.k_init(par["mu_max"][:, 0])[:, None]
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


def _element_run(spec: BearingSpec, record: Record, par: Mapping[str, np.ndarray], k: int
                 ) -> dict[str, np.ndarray]:
    """Parameter set ``k`` of ``par`` through the element itself (exact, sequential)."""
    from .element import Params, State, trial

    sp = spec_with(spec, {key: par[key][k] for key in par}, "mokha")
    p = Params(sp, sp.k_initial(record.nominal_weight))
    st = State()
    n = record.n
    Fx, Fy, N, sl = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    ux, uy, vx, vy, W = (getattr(record, a).tolist() for a in ("ux", "uy", "vx", "vy", "W"))
    for i in range(n):
        res, st = trial(p, st, ux[i], uy[i], vx[i], vy[i], W[i])
        Fx[i], Fy[i], N[i], sl[i] = res.Fx, res.Fy, res.N, res.sliding
    return {"Fx": Fx, "Fy": Fy, "N": N, "sliding": sl}


def spec_with(spec: BearingSpec, per_ring: Mapping[str, Any], law: str,
              meta: Mapping[str, Any] | None = None) -> BearingSpec:
    """``spec`` with its ring friction laws replaced: ``per_ring`` maps ``mu_max``, ``mu_ratio``,
    ``alpha`` to per-ring sequences (``law="coulomb"``: ``mu_max`` is used as ``mu``)."""
    d = spec.to_dict()
    for i, ring in enumerate(d["rings"]):
        mm = float(per_ring["mu_max"][i])
        if law == "coulomb":
            ring["friction"] = {"law": "coulomb", "mu": mm}
        else:
            ring["friction"] = {"law": "mokha", "mu_max": mm,
                                "mu_ratio": float(min(1.0, per_ring["mu_ratio"][i])),
                                "alpha": float(per_ring["alpha"][i])}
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
        self.nfev += par["mu_max"].shape[0]
        if self.fast is not None:
            out = self.fast.run(par)
            out["Fy"] = np.zeros_like(out["Fx"])
            return out
        runs = [_element_run(self.spec, self.record, par, k) for k in range(par["mu_max"].shape[0])]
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
    law = "coulomb" if all(r.friction.to_dict().get("law") == "coulomb" for r in spec.rings) \
        else "mokha"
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


# --------------------------------------------------------------------------------------------
@dataclass
class FitResult:
    """Outcome of :func:`fit` (after lmfit's ``MinimizerResult``).

    ``params``/``stderr``/``ci95`` map parameter names to value, standard error (from the
    Jacobian, ``s^2 (J^T J)^-1``) and 95 % confidence interval; ``correlation`` and
    ``covariance`` are matrices in the order of ``names``. ``cost`` = 0.5 sum r^2 [N^2], ``rmse``
    [N], ``error_over_peak`` = rmse / max|F_measured|. ``identifiability`` maps each parameter to
    a verdict dict (``verdict`` one of "identified", "weak", "not identified", and ``reason``);
    ``verdict`` is the plain overall sentence. ``per_cycle`` lists per-cycle friction estimates.
    ``spec`` is the calibrated :class:`BearingSpec`.
    """

    law: str
    shared: bool
    names: list[str]
    params: dict[str, float]
    stderr: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    covariance: np.ndarray
    cost: float
    rmse: float
    error_over_peak: float
    nfev: int
    njev: int
    success: bool
    message: str
    identifiability: dict[str, dict[str, Any]]
    verdict: str
    per_cycle: list[dict[str, Any]]
    drift: dict[str, Any]
    spec: BearingSpec
    ring_params: dict[str, list[float]]
    n_samples: int
    dof: int
    elapsed_s: float
    velocity_stats: dict[str, float]
    start: dict[str, float]
    fixed: dict[str, float]
    residual_autocorr: float
    at_bound: list[str]
    prediction: dict[str, np.ndarray] = field(repr=False, default_factory=dict)
    bootstrap: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON ``calibration`` block of the calibrated bearing file."""

        def f(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return _finite({
            "law": self.law,
            "mode": "shared" if self.shared else "per-ring",
            "params": {k: f(v) for k, v in self.params.items()},
            "stderr": {k: f(v) for k, v in self.stderr.items()},
            "ci95": {k: [f(a), f(b)] for k, (a, b) in self.ci95.items()},
            "correlation": {"names": self.names,
                            "matrix": [[f(v) for v in row] for row in self.correlation]},
            "fixed": self.fixed,
            "start": self.start,
            "at_bound": self.at_bound,
            "cost_N2": f(self.cost),
            "rmse_N": f(self.rmse),
            "error_over_peak": f(self.error_over_peak),
            "residual_autocorr_lag1": f(self.residual_autocorr),
            "n_samples": self.n_samples,
            "dof": self.dof,
            "nfev": self.nfev,
            "njev": self.njev,
            "success": self.success,
            "message": self.message,
            "identifiability": self.identifiability,
            "verdict": self.verdict,
            "velocity": self.velocity_stats,
            "per_cycle": self.per_cycle,
            "drift": self.drift,
            "bootstrap": self.bootstrap,
            "elapsed_s": round(self.elapsed_s, 3),
        })

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"law {self.law} ({'shared' if self.shared else 'per-ring'}), "
                 f"{'converged' if self.success else 'NOT converged'}: {self.message}"]
        for n in self.names:
            lo, hi = self.ci95[n]
            idv = self.identifiability.get(n, {}).get("verdict", "")
            lines.append(f"  {n:<14s} = {self.params[n]:.6g} +- {self.stderr[n]:.3g} "
                         f"(95% CI {lo:.5g} .. {hi:.5g}) [{idv}]")
            if self.bootstrap and n in self.bootstrap["ci95"]:
                blo, bhi = self.bootstrap["ci95"][n]
                lines.append(f"  {'':<14s}   bootstrap +- {self.bootstrap['se'][n]:.3g} "
                             f"(95% CI {blo:.5g} .. {bhi:.5g})")
        lines.append(f"  RMSE {self.rmse:.4g} N, error over peak {self.error_over_peak:.3%}, "
                     f"nfev {self.nfev}, {self.elapsed_s:.2f} s")
        if self.bootstrap:
            b = self.bootstrap
            lines.append(f"  bootstrap: {b['n']} parametric replicates ({b['failed']} failed), "
                         f"bias-corrected 95% intervals, {b['elapsed_s']:.2f} s")
        lines.append(f"  verdict: {self.verdict}")
        if self.drift.get("text"):
            lines.append(f"  per-cycle: {self.drift['text']}")
        return "\n".join(lines)


def _finite(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats become None, numpy scalars plain Python numbers."""
    if isinstance(obj, Mapping):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


# --------------------------------------------------------------------------------------------
def _sliding_mask(record: Record, v_min: float) -> np.ndarray:
    return record.speed() > v_min


def _initial_guess(spec: BearingSpec, record: Record, layout: Layout, v_min: float
                   ) -> dict[str, float]:
    """Variable-projection start: in steady sliding F - N u/R = sign(v) N sum_i a_i mu_i(v), linear
    in (mu_max_i, mu_max_i (1 - mu_ratio_i)) for given alpha; scan alpha on a log grid."""
    start = start_values(spec, layout.law)
    m = _sliding_mask(record, v_min)
    if m.sum() < 20:
        return start
    R = spec.radius_of_curvature
    u = record.ux[m]
    uy = record.uy[m]
    r = np.hypot(u, uy)
    v = record.speed()[m]
    W = record.W[m]
    if math.isfinite(R):
        c = np.sqrt(R * R - r * r) / R
        N = W * c / (1.0 - (r / R) ** 2)
        frx = record.Fx[m] - N * u / R
        fry = record.Fy[m] - N * uy / R
    else:
        N = W
        frx, fry = record.Fx[m], record.Fy[m]
    # friction force along the sliding direction
    y = (frx * record.vx[m] + fry * record.vy[m]) / v / N
    a, _ = ring_overlaps_array(r, spec.outer_radii, spec.pad_radius)
    a = a / (math.pi * spec.pad_radius**2)
    rings = [i for i in range(spec.n_rings) if np.max(a[i]) > 1e-3]
    out = dict(start)
    if layout.law == "coulomb":
        X = a[rings].T
        sol, *_ = np.linalg.lstsq(X, y, rcond=None)
        for i, s in zip(rings, sol, strict=True):
            out[f"mu[{i}]"] = float(np.clip(s, 1e-4, 0.5))
        return out
    best = None
    for alpha in np.geomspace(2.0, 500.0, 30):
        E = np.exp(-alpha * v)
        X = np.concatenate([a[rings].T, -(a[rings] * E).T], axis=1)
        sol, *_ = np.linalg.lstsq(X, y, rcond=None)
        err = float(np.sum((X @ sol - y) ** 2))
        if best is None or err < best[0]:
            best = (err, alpha, sol)
    assert best is not None
    _, alpha, sol = best
    k = len(rings)
    ratios = []
    for j, i in enumerate(rings):
        mm = float(np.clip(sol[j], 1e-3, 0.5))
        ra = float(np.clip(1.0 - sol[k + j] / mm, 0.05, 1.0))
        out[f"mu_max[{i}]"] = mm
        out[f"mu_ratio[{i}]"] = ra
        out[f"alpha[{i}]"] = float(alpha)
        ratios.append(ra)
    out["mu_ratio"] = float(np.median(ratios))
    out["alpha"] = float(alpha)
    return out


def _active_rings(spec: BearingSpec, record: Record, min_fraction: float = 0.02) -> list[int]:
    """Rings whose overlap with the pad is at least 5 % of the pad area in at least
    ``min_fraction`` of the samples."""
    r = np.hypot(record.ux, record.uy)
    a, _ = ring_overlaps_array(r, spec.outer_radii, spec.pad_radius)
    a = a / (math.pi * spec.pad_radius**2)
    return [i for i in range(spec.n_rings) if np.mean(a[i] > 0.05) >= min_fraction]


def fit(
    record: Record,
    spec: BearingSpec,
    *,
    law: str = "mokha",
    shared: bool = True,
    v_min: float = 2e-3,
    smooth_s: float = 0.01,
    project: bool = True,
    fuse: bool | None = None,
    max_nfev: int = 60,
    per_cycle: bool = True,
    ftol: float = 1e-10,
    xtol: float = 1e-8,
    bootstrap: int = 0,
    bootstrap_seed: int = 0,
) -> FitResult:
    """Fit the ring friction laws of ``spec`` (geometry kept) to ``record``.

    ``law`` "mokha" or "coulomb"; ``shared`` (Mokha) shares mu_ratio and alpha between rings;
    ``v_min`` [m/s] separates sliding from near-rest samples for the start values and the
    identifiability statistics; ``smooth_s`` [s] smooths the kinematics first
    (:meth:`Record.smoothed`); ``fuse`` (None: when the measured velocity is the derivative of
    the displacement) builds the displacement from both sensors (:meth:`Record.fused`), which
    removes the bias that displacement noise causes near reversals; ``project`` reduces a
    straight-line test with transverse noise to one dimension (:meth:`Record.projected`);
    ``max_nfev`` bounds the optimiser's iterations. ``bootstrap`` > 0 adds that many parametric
    bootstrap refits (:func:`parametric_bootstrap`, seeded by ``bootstrap_seed``) as
    ``FitResult.bootstrap``: intervals that include the effect of the kinematic sensors' noise,
    which the Jacobian's ``stderr`` does not see.
    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    t0 = time.perf_counter()
    rec = record.prepared(smooth_s, project, fuse)
    active = _active_rings(spec, rec)
    if not active:
        raise InputError("the pad never covers any ring by 5 % of its area: nothing to fit")
    layout = Layout.build(spec, law, shared, active)
    model = Model(spec, rec, layout)
    guess = _initial_guess(spec, rec, layout, v_min)
    lo, hi = layout.bounds()
    x0 = np.clip(np.array([guess[n] for n in layout.names]), lo + 1e-9, hi - 1e-9)
    typ = layout.typical()
    Fm = np.concatenate([rec.Fx, rec.Fy]) if rec.bidirectional else rec.Fx
    scale = max(float(np.max(np.abs(Fm))), 1e-9)
    cache: dict[bytes, np.ndarray] = {}

    def fun(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = model.residual_batch(x[None, :])[0] / scale
        return cache[key]

    def jac(x: np.ndarray) -> np.ndarray:
        f0 = fun(x)
        h = 1e-6 * np.maximum(np.abs(x), typ)
        # step inwards at an upper bound
        sgn = np.where(x + h > hi, -1.0, 1.0)
        X = x[None, :] + np.diag(sgn * h)
        F = model.residual_batch(X) / scale
        return ((F - f0[None, :]) / (sgn * h)[:, None]).T

    sol = least_squares(fun, x0, jac=jac, bounds=(lo, hi), x_scale=typ, method="trf",
                        ftol=ftol, xtol=xtol, gtol=1e-10, max_nfev=max_nfev)
    x = sol.x
    r_N = fun(x) * scale
    J = jac(x) * scale  # N per parameter unit
    m, k = J.shape
    dof = max(m - k, 1)
    s2 = float(r_N @ r_N) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.nan)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    tq = float(student_t.ppf(0.975, dof))
    names = list(layout.names)
    params = {n: float(v) for n, v in zip(names, x, strict=True)}
    stderr = {n: float(v) for n, v in zip(names, se, strict=True)}
    ci = {n: (float(v - tq * s), float(v + tq * s)) for n, v, s in zip(names, x, se, strict=True)}
    at_bound = [n for n, v, a, b in zip(names, x, lo, hi, strict=True)
                if abs(v - a) <= 1e-6 * max(abs(a), 1e-6) or abs(v - b) <= 1e-6 * max(abs(b), 1e-6)]
    rmse = float(np.sqrt(np.mean(r_N**2)))
    full = layout.full(x[None, :])
    ring_params = {k2: [float(v) for v in full[k2][0]] for k2 in full}
    pred = model.predict(x[None, :])
    prediction = {k2: v[0] for k2, v in pred.items()}
    ac = float(np.corrcoef(r_N[:-1], r_N[1:])[0, 1]) if r_N.size > 3 and np.std(r_N) > 0 else 0.0
    speed = rec.speed()
    slide = speed > v_min
    vstats = {
        "kinematics": rec.meta.get("kinematics", "as measured"),
        "v_min_m_s": v_min,
        "sliding_fraction": float(np.mean(slide)),
        "v_peak_m_s": float(np.max(speed)),
        "v_median_sliding_m_s": float(np.median(speed[slide])) if slide.any() else 0.0,
        "v_p05_sliding_m_s": float(np.percentile(speed[slide], 5)) if slide.any() else 0.0,
    }
    ident = _identifiability(names, params, stderr, corr, rec, spec, layout, v_min)
    verdict = _overall_verdict(ident)
    calibrated = spec_with(spec, ring_params, law)
    cycles: list[dict[str, Any]] = []
    drift: dict[str, Any] = {}
    if per_cycle:
        cycles, drift = per_cycle_friction(rec, calibrated, law=law, v_min=v_min)
    res = FitResult(
        law=law, shared=shared, names=names, params=params, stderr=stderr, ci95=ci,
        correlation=corr, covariance=cov, cost=0.5 * float(r_N @ r_N), rmse=rmse,
        error_over_peak=rmse / scale, nfev=int(sol.nfev), njev=int(sol.njev or 0),
        success=bool(sol.success), message=str(sol.message), identifiability=ident,
        verdict=verdict, per_cycle=cycles, drift=drift, spec=calibrated, ring_params=ring_params,
        n_samples=m, dof=dof, elapsed_s=0.0, velocity_stats=vstats,
        start={n: float(v) for n, v in zip(names, x0, strict=True)},
        fixed={k2: float(v) for k2, v in layout.fixed.items()}, residual_autocorr=ac,
        at_bound=at_bound, prediction=prediction,
    )
    res.elapsed_s = time.perf_counter() - t0
    if bootstrap > 0:
        opts = {"law": law, "shared": shared, "v_min": v_min, "smooth_s": smooth_s,
                "project": project, "fuse": fuse, "max_nfev": max_nfev, "ftol": ftol,
                "xtol": xtol}
        res.bootstrap = parametric_bootstrap(record, res, rec, bootstrap, bootstrap_seed, opts)
    res.spec = spec_with(spec, ring_params, law, meta={"calibration": res.to_dict()})
    return res


def parametric_bootstrap(record: Record, res: FitResult, prepared: Record, n: int, seed: int,
                         opts: dict[str, Any]) -> dict[str, Any]:
    """Parametric bootstrap of a fit: ``n`` synthetic tests of the *calibrated* bearing along
    the prepared (smoothed or fused) kinematics, with white Gaussian noise of the levels seen in
    ``record`` added to displacement, velocity, W and force, each refitted with the same options.

    Noise levels: displacement and W from the record minus its prepared version, velocity from
    the record minus its Savitzky-Golay smoothing over 20 ms, force = the rig's ``noise_F`` if
    the record was compensated with known rig effects, else the fit's RMSE. A compensated
    record's rig compensation is redone on each replicate's noisy kinematics (velocity smoothed
    over 20 ms, acceleration over 50 ms, as ``RigLog.bearing_force``). Returns
    ``n``, ``seed``, ``failed``, per parameter ``se`` (std of the refits), ``bias`` (mean refit -
    estimate) and ``ci95`` (bias-corrected: ``theta - bias -+ t(0.975, n-1) se``, which removes
    the errors-in-variables bias the refits reproduce), ``noise`` and ``elapsed_s``. Coverage
    measured on synthetic specimens: ``examples/calibration_coverage.py``, docs/calibration.md."""
    from .mcap_log import _smooth

    t0 = time.perf_counter()
    base = record.projected() if opts.get("project", True) else record
    axes = ("x", "y") if prepared.bidirectional else ("x",)  # a projected test has only x
    du = [getattr(base, f"u{a}") - getattr(prepared, f"u{a}") for a in axes]
    dv = [getattr(base, f"v{a}") - _smooth(base.t, getattr(base, f"v{a}"), 0.02) for a in axes]
    sig = {"u_m": float(np.std(np.concatenate(du))), "v_m_s": float(np.std(np.concatenate(dv))),
           "W_N": float(np.std(base.W - prepared.W)), "F_N": float(res.rmse)}
    Fx = np.asarray(res.prediction["Fx"], dtype=float)
    Fy = np.asarray(res.prediction.get("Fy", np.zeros_like(Fx)), dtype=float)
    bi = prepared.bidirectional
    rng = np.random.default_rng(seed)
    m = prepared.n
    t = prepared.t
    est: list[list[float]] = []
    failed = 0
    # the rig compensation, if the record had one, is redone on each replicate's noisy
    # kinematics: its errors near reversals (the sign of the rig friction) are part of the noise
    comp = (record.meta.get("compensation") or {})
    eff = None
    if comp.get("compensated") and comp.get("effects"):
        from .mcap_log import RigEffects, _smooth_derivative

        eff = RigEffects(**comp["effects"])
        sig["F_N"] = float(eff.noise_F) if eff.noise_F > 0 else sig["F_N"]

        def rig(vx: np.ndarray, vy: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return eff.force(_smooth(t, vx, 0.02), _smooth(t, vy, 0.02),
                             _smooth_derivative(t, vx, 0.05), _smooth_derivative(t, vy, 0.05), W)

        rig_true = eff.force(prepared.vx, prepared.vy, _smooth_derivative(t, prepared.vx, 0.05),
                             _smooth_derivative(t, prepared.vy, 0.05), prepared.W)
    sig["rig_compensation_redone"] = eff is not None

    def noisy(x: np.ndarray, s: float, on: bool = True) -> np.ndarray:
        return x + s * rng.standard_normal(m) if on else np.zeros(m)

    for _ in range(int(n)):
        vx, vy = noisy(prepared.vx, sig["v_m_s"]), noisy(prepared.vy, sig["v_m_s"], bi)
        W = noisy(prepared.W, sig["W_N"])
        fx, fy = noisy(Fx, sig["F_N"]), noisy(Fy, sig["F_N"], bi)
        if eff is not None:
            rx, ry = rig(vx, vy, W)
            fx = fx + rig_true[0] - rx
            fy = fy + (rig_true[1] - ry if bi else 0.0)
        rep = Record(t=t, ux=noisy(prepared.ux, sig["u_m"]), uy=noisy(prepared.uy, sig["u_m"], bi),
                     vx=vx, vy=vy, W=W, Fx=fx, Fy=fy, weight=prepared.weight,
                     cycle=prepared.cycle)
        try:
            b = fit(rep, res.spec, per_cycle=False, **opts)
        except (InputError, np.linalg.LinAlgError):
            failed += 1
            continue
        if not b.success:
            failed += 1
            continue
        est.append([b.params[k] for k in res.names])
    out: dict[str, Any] = {"n": int(n), "seed": int(seed), "failed": failed, "noise": sig,
                           "se": {}, "bias": {}, "ci95": {}}
    if len(est) >= 2:
        from scipy.stats import t as student_t

        e = np.asarray(est)
        tq = float(student_t.ppf(0.975, len(est) - 1))
        for j, k in enumerate(res.names):
            th = res.params[k]
            se = float(np.std(e[:, j], ddof=1))
            bias = float(np.mean(e[:, j]) - th)
            out["se"][k] = se
            out["bias"][k] = bias
            out["ci95"][k] = (th - bias - tq * se, th - bias + tq * se)
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def _identifiability(names: list[str], params: dict[str, float], stderr: dict[str, float],
                     corr: np.ndarray, rec: Record, spec: BearingSpec, layout: Layout,
                     v_min: float) -> dict[str, dict[str, Any]]:
    """Plain verdict per parameter from the data coverage (ring exposure, sliding velocities
    around 1/alpha, low-speed data for mu_ratio) and the relative standard error."""
    speed = rec.speed()
    slide = speed > v_min
    r = np.hypot(rec.ux, rec.uy)
    a, _ = ring_overlaps_array(r, spec.outer_radii, spec.pad_radius)
    a = a / (math.pi * spec.pad_radius**2)
    out: dict[str, dict[str, Any]] = {}
    for j, n in enumerate(names):
        base, ring = _base(n), _ring(n)
        val, se = params[n], stderr[n]
        rel = se / abs(val) if val else math.inf
        rings = [ring] if ring is not None else list(range(spec.n_rings))
        w = np.max(a[rings], axis=0) if rings else np.ones_like(r)
        info: dict[str, Any] = {"rel_stderr": float(rel) if math.isfinite(rel) else None}
        verdict, reasons = "identified", []
        thr_good, thr_weak = (0.05, 0.2) if base in ("mu_max", "mu", "mu_ratio") else (0.15, 0.5)
        exposure = float(np.mean((w > 0.05) & slide))
        info["ring_exposure"] = exposure
        if exposure < 0.02:
            verdict = "not identified"
            reasons.append(f"the pad slides on ring(s) {','.join(map(str, rings))} in only "
                           f"{exposure:.1%} of the samples")
        if base in ("alpha", "mu_ratio"):
            alpha = params.get(f"alpha[{ring}]" if ring is not None else "alpha",
                               layout.fixed.get("alpha", 20.0))
            ratio = params.get(f"mu_ratio[{ring}]" if ring is not None else "mu_ratio",
                               layout.fixed.get("mu_ratio", 0.5))
            sel = slide & (w > 0.05)
            near = float(np.mean((speed[sel] * alpha > 0.25) & (speed[sel] * alpha < 4.0))) \
                if sel.any() else 0.0
            slow = float(np.mean(speed[sel] * alpha < 1.0)) if sel.any() else 0.0
            info["fraction_near_1_over_alpha"] = near
            info["fraction_below_1_over_alpha"] = slow
            info["one_over_alpha_m_s"] = 1.0 / alpha if alpha > 0 else None
            if base == "alpha" and near < 0.03:
                verdict = "not identified"
                reasons.append(f"only {near:.1%} of the sliding samples have speeds near "
                               f"1/alpha = {1e3 / alpha:.3g} mm/s (0.25/alpha..4/alpha)")
            if base == "alpha" and ratio > 0.95:
                verdict = "not identified"
                reasons.append(f"mu_ratio = {ratio:.3f} ~ 1: friction hardly depends on speed")
            if base == "mu_ratio" and slow < 0.01:
                verdict = "not identified"
                reasons.append(f"only {slow:.1%} of the sliding samples are slower than 1/alpha")
        if verdict == "identified":
            if not math.isfinite(rel) or rel > thr_weak:
                verdict = "not identified"
                reasons.append(f"relative standard error {rel:.1%} > {thr_weak:.0%}")
            elif rel > thr_good:
                verdict = "weak"
                reasons.append(f"relative standard error {rel:.1%} > {thr_good:.0%}")
        strong = [names[k] for k in range(len(names))
                  if k != j and np.isfinite(corr[j, k]) and abs(corr[j, k]) > 0.98]
        if strong:
            info["strongly_correlated_with"] = strong
            if verdict == "identified":
                verdict = "weak"
            reasons.append(f"|correlation| > 0.98 with {', '.join(strong)}")
        info["verdict"] = verdict
        info["reason"] = "; ".join(reasons) if reasons else "well determined by the data"
        out[n] = info
    return out


def _overall_verdict(ident: Mapping[str, Mapping[str, Any]]) -> str:
    bad = [n for n, v in ident.items() if v["verdict"] == "not identified"]
    weak = [n for n, v in ident.items() if v["verdict"] == "weak"]
    if not bad and not weak:
        return "all parameters identified by the data"
    parts = []
    if bad:
        parts.append("not identified: " + "; ".join(f"{n} ({ident[n]['reason']})" for n in bad))
    if weak:
        parts.append("weakly identified: " + ", ".join(weak))
    hint = ""
    if any(_base(n) in ("alpha", "mu_ratio") for n in bad + weak):
        hint = (" -- use a protocol whose sliding speeds span 1/alpha (e.g. slower cycles or "
                "triangular cycles at several speeds), or fix alpha/mu_ratio (--law coulomb)")
    return "; ".join(parts) + hint


# --------------------------------------------------------------------------------------------
def cycle_index(record: Record, threshold: float = 0.05) -> np.ndarray:
    """Cycle number per sample (1, 2, ...; 0 outside full cycles): the record's ``cycle`` when
    known, else cycles between upward zero crossings of the main displacement component (with
    hysteresis ``threshold`` x peak)."""
    if record.cycle is not None and np.nanmax(record.cycle) >= 1:
        return np.nan_to_num(record.cycle, nan=0.0).astype(int)
    u = record.ux if np.ptp(record.ux) >= np.ptp(record.uy) else record.uy
    thr = threshold * float(np.max(np.abs(u)))
    state = 0
    ups: list[int] = []
    last_zero = 0
    for i in range(1, u.size):
        if (u[i - 1] <= 0.0 < u[i]) or (u[i - 1] >= 0.0 > u[i]):
            last_zero = i
        if u[i] > thr:
            if state == -1:
                ups.append(last_zero)
            state = 1
        elif u[i] < -thr:
            state = -1
    cyc = np.zeros(u.size, dtype=int)
    bounds = [0] + ups + [u.size]
    k = 0
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        seg = u[a:b]
        if seg.size and seg.max() > thr and seg.min() < -thr:
            k += 1
            cyc[a:b] = k
    return cyc


def per_cycle_friction(record: Record, spec: BearingSpec, *, law: str = "mokha",
                       v_min: float = 2e-3) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Friction per cycle: the scale of each ring's friction level (``mu_max`` per ring, with the
    fitted velocity dependence kept) from linear least squares on the cycle's sliding samples,
    and the energy-equivalent friction ``mu_eff = EDC / (4 N D)`` (EDC the dissipated energy
    [J], D the half peak-to-peak displacement [m]). Returns the list and a drift summary (first
    cycle against the mean of the later ones)."""
    cyc = cycle_index(record)
    R = spec.radius_of_curvature
    speed = record.speed()
    r = np.hypot(record.ux, record.uy)
    a, _ = ring_overlaps_array(r, spec.outer_radii, spec.pad_radius)
    a = a / (math.pi * spec.pad_radius**2)
    shape = np.zeros_like(a)
    for i, ring in enumerate(spec.rings):
        mu = _mu_vec(ring.friction, speed)
        hi = ring.friction.mu_high
        shape[i] = a[i] * (mu / hi if hi > 0 else 1.0)
    if math.isfinite(R):
        c = np.sqrt(R * R - r * r) / R
        N = record.W * c / (1.0 - (r / R) ** 2)
        frx = record.Fx - N * record.ux / R
        fry = record.Fy - N * record.uy / R
    else:
        N = record.W
        frx, fry = record.Fx, record.Fy
    with np.errstate(invalid="ignore", divide="ignore"):
        y = (frx * record.vx + fry * record.vy) / np.where(speed > 0, speed, 1.0) / N
    out: list[dict[str, Any]] = []
    for k in range(1, int(cyc.max()) + 1 if cyc.size else 1):
        sel = cyc == k
        if sel.sum() < 10:
            continue
        m = sel & (speed > v_min)
        rings = [i for i in range(spec.n_rings) if np.mean(shape[i][m] > 0.05 * np.max(a[i]))
                 > 0.02] if m.any() else []
        entry: dict[str, Any] = {"cycle": k, "t_start": float(record.t[sel][0]),
                                 "t_end": float(record.t[sel][-1])}
        mus: list[float | None] = [None] * spec.n_rings
        if rings and m.sum() > 2 * len(rings):
            X = shape[rings][:, m].T
            sol, *_ = np.linalg.lstsq(X, y[m], rcond=None)
            for i, s in zip(rings, sol, strict=True):
                mus[i] = float(s)
        entry["mu_max" if law == "mokha" else "mu"] = mus
        du = np.diff(record.ux[sel])
        dv = np.diff(record.uy[sel])
        fx = 0.5 * (record.Fx[sel][1:] + record.Fx[sel][:-1])
        fy = 0.5 * (record.Fy[sel][1:] + record.Fy[sel][:-1])
        edc = float(np.sum(fx * du + fy * dv))
        D = 0.5 * max(float(np.ptp(record.ux[sel])), float(np.ptp(record.uy[sel])))
        Nm = float(np.mean(N[sel]))
        entry["edc_J"] = edc
        entry["amplitude_m"] = D
        entry["mu_eff"] = edc / (4.0 * Nm * D) if D > 0 and Nm > 0 else None
        out.append(entry)
    drift: dict[str, Any] = {}
    if len(out) >= 2:
        key = "mu_max" if law == "mokha" else "mu"
        first = out[0]
        later = out[1:]
        dr: dict[str, Any] = {}
        texts = []
        for i in range(spec.n_rings):
            vals = [c[key][i] for c in later if c[key][i] is not None]
            if first[key][i] is not None and vals:
                mean_l = float(np.mean(vals))
                rel = (first[key][i] - mean_l) / mean_l if mean_l else math.nan
                dr[f"{key}[{i}]"] = {"first": first[key][i], "later_mean": mean_l,
                                     "first_minus_later_rel": rel}
                texts.append(f"ring {i} {key} first {first[key][i]:.4f} vs later {mean_l:.4f} "
                             f"({rel:+.1%})")
        effs = [c["mu_eff"] for c in later if c["mu_eff"] is not None]
        if first["mu_eff"] is not None and effs:
            mean_e = float(np.mean(effs))
            dr["mu_eff"] = {"first": first["mu_eff"], "later_mean": mean_e,
                            "first_minus_later_rel": (first["mu_eff"] - mean_e) / mean_e}
            texts.append(f"mu_eff first {first['mu_eff']:.4f} vs later {mean_e:.4f} "
                         f"({(first['mu_eff'] - mean_e) / mean_e:+.1%})")
        drift = dr
        drift["text"] = "; ".join(texts)
        big = [abs(v["first_minus_later_rel"]) for k2, v in dr.items()
               if isinstance(v, dict) and math.isfinite(v["first_minus_later_rel"])]
        drift["significant"] = bool(big and max(big) > 0.03)
    return out, drift


def _mu_vec(friction: Any, speed: np.ndarray) -> np.ndarray:
    """Friction coefficient of a law at each speed [m/s] (vectorised for the known laws)."""
    d = friction.to_dict()
    law = d.get("law")
    if law == "mokha":
        return d["mu_max"] * (1.0 - (1.0 - d["mu_ratio"]) * np.exp(-d["alpha"] * speed))
    if law == "vel_dependent":
        return d["mu_fast"] - (d["mu_fast"] - d["mu_slow"]) * np.exp(-d["trans_rate"] * speed)
    if law == "coulomb":
        return np.full(speed.shape, float(d["mu"]))
    return np.array([friction.evaluate(float(s), 0.0)[0] for s in speed])


def calibrated_spec(result: FitResult) -> BearingSpec:
    """The calibrated bearing (fitted friction, the ``calibration`` block attached)."""
    return result.spec
