"""The codes' simplified (effective stiffness and damping) method, Sec. 6.2 steps a-i, with the
displacement-spectrum shape correction factor of Sec. 6.4 (Eq. 6.7-6.9).

For a bearing with Coulomb rings (any VFS: FPS, AVFS, ...), starting from a trial displacement D:

(b) the hysteresis loop at +-D from the closed-form backbone (Eq. 2.1-2.4, N = W);
(c) k_eff = F(D)/D and zeta_eff = E_D / (2 pi F(D) D), E_D = 4 int_0^D F_yield dr;
(d) eta(zeta_eff) from the reduction rule; (e) the 5 % displacement spectrum;
(f)-(h) T_eff = 2 pi sqrt(W/(g k_eff)) and the demand eta Sd_5%(T_eff);
(i) repeat until |D_new - D| <= tol D (fixed point, under-relaxed if it oscillates).

SCF modes: ``off``; ``post`` (default) — the converged demand times SCF(SS_d(T_eff), alpha(D));
``iterate`` — SCF applied inside every iteration, as suggested at the end of Sec. 6.4.4.
alpha(D) = F(D)/F(0+) is the design-to-activation base-shear ratio at the displacement.

:func:`simplified_method_batch` runs the same iteration for many bearings at once (numpy arrays
over the designs, a converged or failed design leaves the iteration): the study runner's check of
a chunk's designs. Its arithmetic is the per-design one operation for operation, so it gives the
same numbers (to the last bit on the machines tested), and NaN where the per-design call fails.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ConvergenceError, VFSError
from ..units import G
from ..validate import count, number
from ._core import CoulombBearing, DesignError, check_positive, loop_properties
from .reduction import normalise_rule, reduction_factor, reduction_factors
from .spectrum import DisplacementSpectrum, scf, shape_factor

SCF_MODES = ("off", "post", "iterate")


def _demand(b: CoulombBearing, d: float, spec: DisplacementSpectrum, rule: str, use_scf: bool
            ) -> tuple[float, dict[str, float]]:
    lp = loop_properties(b, d)
    if lp["T_eff"] > spec.t_max:
        raise DesignError(
            "spectrum", f"T_eff = {lp['T_eff']:.3g} s at D = {d:.4g} m is beyond the spectrum "
            f"({spec.t_max:.3g} s)"
        )
    eta = reduction_factor(100.0 * lp["zeta_eff"], rule)
    sd5 = spec.sd(lp["T_eff"])
    dem = eta * sd5
    info = dict(lp, eta=eta, Sd5=sd5, demand=dem)
    if use_scf:
        ss = shape_factor(spec, lp["T_eff"])
        c = scf(ss, lp["alpha"], rule)
        info.update(SS_d=ss, SCF=c)
        dem *= c
    return dem, info


def simplified_method(
    bearing: Any,
    spectrum: DisplacementSpectrum,
    rule: str = "ec8-1994",
    scf_mode: str = "post",
    d_start: float | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
) -> dict[str, Any]:
    """Converged displacement demand of ``bearing`` (bearing-file dict, BearingSpec or
    :class:`CoulombBearing`) for a 5 %-damped displacement ``spectrum``.

    Returns a JSON-able dict: ``D`` [m] (the final estimate: converged code displacement, times
    SCF for ``post``, the SCF-corrected fixed point for ``iterate``), ``D_converged`` (the fixed
    point), ``D_code`` (eta Sd_5%(T_eff) at the fixed point, no SCF), ``T_eff`` [s],
    ``zeta_eff_pct``, ``eta``, ``alpha``, ``SS_d``, ``SCF``, ``F_over_W``, ``iterations``,
    ``history`` (trial displacements). Raises :class:`ConvergenceError` or :class:`DesignError`.
    """
    rule = normalise_rule(rule)
    number(tol, "tol", error=DesignError, gt=0, lt=1)
    max_iter = count(max_iter, "max_iter", error=DesignError, ge=1, le=100_000)
    if scf_mode not in SCF_MODES:
        raise DesignError("scf", f"must be one of {', '.join(SCF_MODES)}, got {scf_mode!r}")
    b, d, notes = _start(bearing, spectrum, d_start)
    stroke = b.stroke
    iterate_scf = scf_mode == "iterate"
    omega = 1.0
    history = [d]
    prev_step = None
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (reported below)
        dem, info = _demand(b, d, spectrum, rule, iterate_scf)
        last_res = abs(dem - d) / max(d, 1e-12)  # before any clipping, for the error message
        if abs(dem - d) <= tol * max(d, 1e-12):
            history.append(dem)
            d = dem
            break
        if dem > stroke * (1 + 1e-9):
            if d >= stroke * (1 - 1e-9):
                raise DesignError(
                    "displacement",
                    f"demand {dem:.4g} m exceeds the bearing stroke {stroke:.4g} m (outer ring "
                    f"radius - pad radius); enlarge the bearing",
                )
            dem = stroke  # trial beyond the surface: try the stroke itself next
        step = dem - d
        if prev_step is not None and step * prev_step < 0 and abs(step) > 0.5 * abs(prev_step):
            omega = max(0.5 * omega, 0.05)  # oscillation: under-relax
        d_new = min(d + omega * step, stroke)
        history.append(d_new)
        prev_step = step
        d = max(d_new, 1e-6 * stroke)
    else:
        raise ConvergenceError("simplified method (Sec. 6.2 step i)", max_iter, last_res)
    _, info = _demand(b, d, spectrum, rule, True)
    ss, c = info["SS_d"], info["SCF"]
    d_final = d * c if scf_mode == "post" else d
    out: dict[str, Any] = {
        "method": "simplified (Sec. 6.2 a-i)",
        "rule": rule,
        "scf_mode": scf_mode,
        "D": d_final,
        "D_converged": d,
        "D_code": info["demand"],
        "T_eff": info["T_eff"],
        "zeta_eff_pct": 100.0 * info["zeta_eff"],
        "eta": info["eta"],
        "Sd5_at_T_eff": info["Sd5"],
        "alpha": info["alpha"],
        "SS_d": float(ss),
        "SCF": float(c),
        "F_over_W": info["F_over_W"],
        "k_eff_over_W": info["k_eff_over_W"],
        "iterations": it,
        "history": history,
        "tol": tol,
        "stroke": stroke,
        "exceeds_stroke": bool(d_final > stroke),
    }
    if not 2.0 <= out["alpha"] <= 4.0:
        notes.append(f"alpha = {out['alpha']:.3g} outside 2-4, the SCF calibration range")
    if out["zeta_eff_pct"] > 30.0:
        notes.append(f"zeta_eff = {out['zeta_eff_pct']:.3g} % > 30 %, beyond the seed's range")
    if notes:
        out["notes"] = notes
    return out


# --------------------------------------------------------------------------------- batch
#: points of the loop integral of :func:`loop_properties` (its ``n``)
_N_LOOP = 2001
#: designs per block of the (designs, rings, points) arrays (bounds the memory: ~4 MB a ring)
_BLOCK = 256
#: what a failed per-design call raises (all reported as NaN by the batch)
_FAILURES = (VFSError, ArithmeticError, ValueError)


class _Rings:
    """Per-design constants of :func:`ring_overlaps_array` for bearings with the same number of
    rings, computed by the same Python float expressions as the per-design path (arrays
    ``(designs, rings)`` and ``(designs,)``)."""

    def __init__(self, bs: list[CoulombBearing]) -> None:
        self.a_in = np.array([[math.pi * min(ri, b.pad_radius) ** 2 for ri in b.outer_radii]
                              for b in bs])
        self.gap = np.array([[abs(ri - b.pad_radius) for ri in b.outer_radii] for b in bs])
        self.e = np.array([[ri - b.pad_radius for ri in b.outer_radii] for b in bs])
        self.s = np.array([[ri + b.pad_radius for ri in b.outer_radii] for b in bs])
        self.ri2 = np.array([[ri * ri for ri in b.outer_radii] for b in bs])
        self.r02 = np.array([[b.pad_radius * b.pad_radius] * len(b.outer_radii) for b in bs])
        self.mus = np.array([b.mus for b in bs], dtype=float)
        self.pad = np.array([math.pi * b.pad_radius**2 for b in bs])
        self.inv_r = np.array([0.0 if math.isinf(b.radius_of_curvature)
                               else 1.0 / b.radius_of_curvature for b in bs])
        # one ring and the pad inside it all the way (an FPS within its stroke, d <= |r_1 - r_0|
        # < r_1 + r_0): F_yield / N is one constant a design, mu A / pad
        one = self.e.shape[1] == 1
        self.flat_to = np.where(one & (self.gap[:, 0] < self.s[:, 0]), self.gap[:, 0], -np.inf)
        self.flat_c = self.mus[:, 0] * self.a_in[:, 0] / self.pad

    def friction(self, rows: np.ndarray, r: np.ndarray) -> np.ndarray:
        """F_yield / N (Eq. 2.1) of designs ``rows`` at positions ``r`` [m] (one row each)."""
        m, n = r.shape
        k_rings = self.e.shape[1]
        a = np.empty((m, k_rings, n))
        for k in range(k_rings):
            inside = r <= self.gap[rows, k, None]
            outside = r >= self.s[rows, k, None]
            ak = np.where(inside & ~outside, self.a_in[rows, k, None], 0.0)
            mid = ~(inside | outside)
            if mid.any():
                jj = rows[np.nonzero(mid)[0]]
                rm = r[mid]
                e, s = self.e[jj, k], self.s[jj, k]
                q = ((rm + e) / (2.0 * rm)) * ((rm - e) / (2.0 * rm))
                h = np.sqrt(np.clip((s - rm) * (s + rm) * q, 0.0, None))
                dd = e * s / (2.0 * rm)
                ak[mid] = (self.ri2[jj, k] * np.arctan2(h, 0.5 * rm + dd)
                           + self.r02[jj, k] * np.arctan2(h, 0.5 * rm - dd) - rm * h)
            a[:, k] = ak
        areas = np.diff(a, axis=1, prepend=0.0)
        # one (rings,) @ (rings, points) product per design, as the per-design tensordot
        fy = np.matmul(self.mus[rows, None, :], areas)[:, 0, :]
        return np.asarray(fy / self.pad[rows, None])

    def loop(self, rows: np.ndarray, d: np.ndarray, work: tuple[np.ndarray, np.ndarray]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """F(d)/W, E_D/W [m] and F(0)/W of :func:`loop_properties` for designs ``rows`` at ``d``
        [m] (> 0); ``work``: buffers of at least ``(len(d), 2001)`` and ``(len(d), 2000)``
        floats, reused between iterations so that no large array is allocated (and, above
        glibc's mmap threshold, page-faulted afresh) each time."""
        m = d.size
        step = d / (_N_LOOP - 1)  # np.linspace(0.0, d, n), row by row
        r = np.multiply(np.arange(_N_LOOP, dtype=float)[None, :], step[:, None], out=work[0][:m])
        tiny = step == 0
        if tiny.any():
            r[tiny] = (np.arange(_N_LOOP, dtype=float) / (_N_LOOP - 1))[None, :] * d[tiny, None]
        r[:, -1] = d
        dr = np.subtract(r[:, 1:], r[:, :-1], out=work[1][:m])  # np.diff
        # constant F_yield / N = c (see flat_to): trapz(c, r) = sum(c diff(r)), bit for bit
        flat = d <= self.flat_to[rows]
        if flat.all():
            c = self.flat_c[rows]
            return c + d * self.inv_r[rows], 4.0 * np.sum(np.multiply(
                c[:, None], dr, out=dr), axis=1), c
        f_d, ed, f0 = np.empty_like(d), np.empty_like(d), np.empty_like(d)
        if flat.any():
            fr = rows[flat]
            c = self.flat_c[fr]
            f_d[flat] = c + d[flat] * self.inv_r[fr]
            ed[flat] = 4.0 * np.sum(c[:, None] * dr[flat], axis=1)
            f0[flat] = c
        gen = ~flat
        fy = self.friction(rows[gen], r[gen])
        f_d[gen] = fy[:, -1] + d[gen] * self.inv_r[rows[gen]]
        ed[gen] = 4.0 * np.sum(0.5 * (fy[:, 1:] + fy[:, :-1]) * dr[gen], axis=1)
        f0[gen] = fy[:, 0]
        return f_d, ed, f0


class _Batch:
    """The designs of one :func:`simplified_method_batch` call, grouped by number of rings."""

    def __init__(self, bs: list[CoulombBearing | None], spec: DisplacementSpectrum,
                 rule: str) -> None:
        self.spec, self.rule = spec, rule
        self.group = np.full(len(bs), -1)
        self.row = np.zeros(len(bs), dtype=int)
        self.rings: list[_Rings] = []
        sizes = sorted({len(b.outer_radii) for b in bs if b is not None})
        for g, size in enumerate(sizes):
            members = [(j, b) for j, b in enumerate(bs)
                       if b is not None and len(b.outer_radii) == size]
            self.group[[j for j, _ in members]] = g
            self.row[[j for j, _ in members]] = np.arange(len(members))
            self.rings.append(_Rings([b for _, b in members]))
        rows = min(max(len(bs), 1), _BLOCK)
        self.work = (np.empty((rows, _N_LOOP)), np.empty((rows, _N_LOOP - 1)))

    def demand(self, idx: np.ndarray, d: np.ndarray, stroke: np.ndarray, use_scf: bool
               ) -> tuple[dict[str, np.ndarray], dict[int, str]]:
        """``_demand`` of designs ``idx`` at ``d`` [m]: arrays ``F_over_W``, ``k_eff_over_W``,
        ``T_eff``, ``zeta_eff``, ``alpha``, ``eta``, ``Sd5``, ``demand`` (no SCF), ``dem`` (the
        demand, times the SCF when ``use_scf``; NaN where failed), ``SS_d`` and ``SCF`` (when
        ``use_scf``), and the failures {position in ``idx``: "Type: message"}."""
        err: dict[int, str] = {}
        bad_d = ~(d > 0) | (d > stroke + 1e-12)
        if len(self.rings) == 1 and idx.size <= _BLOCK and not bad_d.any():
            f_d, ed, f0 = self.rings[0].loop(self.row[idx], d, self.work)
        else:
            f_d, ed, f0 = np.full(idx.size, np.nan), np.full(idx.size, np.nan), np.ones(idx.size)
            for p in np.flatnonzero(bad_d):
                err[int(p)] = _msg(DesignError(
                    "displacement", f"{d[p]:.4g} m must be > 0 and within the bearing stroke "
                    f"{stroke[p]:.4g} m"))
            for g, rg in enumerate(self.rings):
                sel = np.flatnonzero((self.group[idx] == g) & ~bad_d)
                for lo in range(0, sel.size, _BLOCK):
                    blk = sel[lo:lo + _BLOCK]
                    f_d[blk], ed[blk], f0[blk] = rg.loop(self.row[idx[blk]], d[blk], self.work)
        k = f_d / d  # the caller silences the floating-point warnings (np.errstate)
        t = 2.0 * math.pi * np.sqrt(1.0 / (G * k))
        zeta = ed / (2.0 * math.pi * f_d * d)
        eta = reduction_factors(100.0 * zeta, self.rule)
        t_max = self.spec.t_max
        ok = ~bad_d & (t >= 0) & (t <= t_max) & np.isfinite(eta)
        sd5 = np.interp(np.where(ok, t, 0.0), self.spec.T, self.spec.Sd)
        demand = eta * sd5
        dem = np.where(ok, demand, np.nan)
        info = {"F_over_W": f_d, "k_eff_over_W": k, "T_eff": t, "zeta_eff": zeta,
                "eta": eta, "Sd5": sd5, "demand": demand, "dem": dem}
        for p in (np.flatnonzero(~ok & ~bad_d) if not ok.all() else ()):
            err[int(p)] = _msg(DesignError(
                "spectrum", f"T_eff = {t[p]:.3g} s, zeta_eff = {zeta[p]:.3g} at D = "
                f"{d[p]:.4g} m: beyond the spectrum ({t_max:.3g} s) or not a number"))
        if use_scf:
            alpha = info["alpha"] = np.where(f0 > 0, f_d / np.where(f0 > 0, f0, 1.0), math.inf)
            info["SS_d"], info["SCF"] = np.full(idx.size, np.nan), np.full(idx.size, np.nan)
            for p in np.flatnonzero(ok):
                try:
                    ss = shape_factor(self.spec, float(t[p]))
                    c = scf(ss, float(alpha[p]), self.rule)
                except _FAILURES as exc:
                    err[int(p)] = _msg(exc)
                    dem[p] = np.nan
                    continue
                info["SS_d"][p], info["SCF"][p] = ss, c
                dem[p] *= c
        return info, err


def _msg(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _start(bearing: Any, spectrum: DisplacementSpectrum, d_start: float | None
           ) -> tuple[CoulombBearing, float, list[str]]:
    """The per-design checks and start of the iteration: (bearing, trial D [m], notes)."""
    if d_start is not None:
        check_positive("d_start", d_start)
    notes: list[str] = []
    if isinstance(bearing, CoulombBearing):
        b = bearing
    else:
        b, notes = CoulombBearing.from_bearing(bearing)
    stroke = b.stroke
    if not stroke > 0:
        raise DesignError("bearing", "outermost ring radius must exceed the pad radius")
    if d_start is None:
        R = b.radius_of_curvature
        t_r = 2 * math.pi * math.sqrt(R / G) if math.isfinite(R) else spectrum.t_max
        d_start = min(spectrum.sd(min(t_r, spectrum.t_max)) * 0.7, 0.9 * stroke)
        d_start = max(d_start, 1e-4 * stroke)
    return b, float(d_start), notes


def simplified_method_batch(
    bearings: Sequence[Any],
    spectrum: DisplacementSpectrum,
    rule: str = "ec8-1994",
    scf_mode: str = "post",
    d_start: Sequence[float] | np.ndarray | None = None,
    tol: float = 1e-6,
    max_iter: int = 200,
) -> dict[str, Any]:
    """:func:`simplified_method` of every bearing of ``bearings`` at once (numpy over designs).

    ``d_start``: one trial displacement [m] per bearing, or None for each one's default. Returns
    arrays over the designs: ``D``, ``D_converged``, ``D_code`` [m], ``T_eff`` [s],
    ``zeta_eff_pct``, ``eta``, ``Sd5_at_T_eff`` [m], ``alpha``, ``SS_d``, ``SCF``, ``F_over_W``,
    ``k_eff_over_W`` [1/m], ``stroke`` [m] (NaN where the design fails), ``iterations``,
    ``exceeds_stroke``, and ``error`` (a list: "" or the failure, "Type: message"). A design fails
    where the per-design call raises; the whole call raises only for a bad ``rule``, ``tol``,
    ``max_iter`` or ``scf_mode`` (as the per-design call would for every design).
    """
    rule = normalise_rule(rule)
    number(tol, "tol", error=DesignError, gt=0, lt=1)
    max_iter = count(max_iter, "max_iter", error=DesignError, ge=1, le=100_000)
    if scf_mode not in SCF_MODES:
        raise DesignError("scf", f"must be one of {', '.join(SCF_MODES)}, got {scf_mode!r}")
    n = len(bearings)
    if d_start is not None and len(d_start) != n:
        raise DesignError("d_start", f"needs one value per bearing ({n}), got {len(d_start)}")
    err = [""] * n
    bs: list[CoulombBearing | None] = [None] * n
    d = np.full(n, np.nan)
    stroke = np.full(n, np.nan)
    for j, b in enumerate(bearings):
        try:
            cb, d[j], _ = _start(b, spectrum, None if d_start is None else d_start[j])
        except _FAILURES as exc:
            err[j] = _msg(exc)
            continue
        bs[j], stroke[j] = cb, cb.stroke
    with np.errstate(all="ignore"):  # NaN and inf mark the failures, checked explicitly
        return _solve(bs, d, stroke, err, spectrum, rule, scf_mode, tol, max_iter)


def _solve(bs: list[CoulombBearing | None], d: np.ndarray, stroke: np.ndarray, err: list[str],
           spectrum: DisplacementSpectrum, rule: str, scf_mode: str, tol: float, max_iter: int
           ) -> dict[str, Any]:
    """The fixed-point iteration of :func:`simplified_method_batch` from trial displacements
    ``d`` [m] (updated in place; ``err`` too), and its result."""
    n = d.size
    batch = _Batch(bs, spectrum, rule)
    status = np.where([b is None for b in bs], 2, 0)  # 0 iterating, 1 converged, 2 failed
    iterations = np.zeros(n, dtype=int)
    iterate_scf = scf_mode == "iterate"
    # the state of the designs still iterating, compacted whenever one leaves
    act = np.flatnonzero(status == 0)
    da, st = d[act], stroke[act]
    omega, prev, res = np.ones(act.size), np.zeros(act.size), np.zeros(act.size)
    for it in range(1, max_iter + 1):
        if act.size == 0:
            break
        info, e = batch.demand(act, da, st, iterate_scf)
        dem = info["dem"]  # NaN where failed
        for p, m in e.items():
            status[act[p]], err[act[p]] = 2, m
        dev = np.abs(dem - da)
        scale = np.maximum(da, 1e-12)
        res = dev / scale
        conv = dev <= tol * scale
        over = dem > st * (1 + 1e-9)
        stuck = over & (da >= st * (1 - 1e-9)) & ~conv
        step = np.where(over, st, dem) - da  # a trial beyond the surface: the stroke itself
        if it > 1:  # oscillation: under-relax
            osc = (step * prev < 0) & (np.abs(step) > 0.5 * np.abs(prev))
            omega = np.where(osc, np.maximum(0.5 * omega, 0.05), omega)
        d_new = np.maximum(np.minimum(da + omega * step, st), 1e-6 * st)
        if e or conv.any() or stuck.any():
            d[act[conv]] = dem[conv]
            status[act[conv]] = 1
            for j in act[stuck]:
                status[j] = 2
                err[j] = _msg(DesignError(
                    "displacement", f"demand exceeds the bearing stroke {stroke[j]:.4g} m "
                    f"(outer ring radius - pad radius); enlarge the bearing"))
            iterations[act] = it
            keep = status[act] == 0
            act, d_new, st, omega, step, res = (
                x[keep] for x in (act, d_new, st, omega, step, res))
        da, prev = d_new, step
    iterations[act] = max_iter
    for j, r in zip(act, res, strict=True):
        status[j] = 2
        err[j] = _msg(ConvergenceError("simplified method (Sec. 6.2 step i)", max_iter, float(r)))
    done = np.flatnonzero(status == 1)
    info, e = batch.demand(done, d[done], stroke[done], True)
    for p, m in e.items():
        status[done[p]], err[done[p]] = 2, m
    out: dict[str, Any] = {k: np.full(n, np.nan) for k in (
        "D", "D_converged", "D_code", "T_eff", "zeta_eff_pct", "eta", "Sd5_at_T_eff", "alpha",
        "SS_d", "SCF", "F_over_W", "k_eff_over_W")}
    d_conv = d[done]
    out["D"][done] = d_conv * info["SCF"] if scf_mode == "post" else d_conv
    out["D_converged"][done] = d_conv
    out["D_code"][done] = info["demand"]
    out["zeta_eff_pct"][done] = 100.0 * info["zeta_eff"]
    out["Sd5_at_T_eff"][done] = info["Sd5"]
    for k in ("T_eff", "eta", "alpha", "SS_d", "SCF", "F_over_W", "k_eff_over_W"):
        out[k][done] = info[k]
    failed = status != 1
    for v in list(out.values()):
        v[failed] = np.nan
    out["stroke"] = np.where(failed, np.nan, stroke)
    out["iterations"] = iterations
    with np.errstate(invalid="ignore"):
        out["exceeds_stroke"] = out["D"] > out["stroke"]
    out.update(error=err, method="simplified (Sec. 6.2 a-i)", rule=rule, scf_mode=scf_mode,
               tol=tol)
    return out
