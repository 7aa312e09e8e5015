"""A test's cycles: the cycle number per sample (:func:`cycle_index`), the friction per cycle
(:func:`per_cycle_friction`) and, for a long test, the samples the fit re-simulates
(:func:`fit_selection`, issue 31).

What a long test keeps (docs/calibration.md, "Long logs"): a record of at most
:data:`MAX_FIT_SAMPLES` samples is fitted whole. A longer one is fitted on *whole cycles*,
every sample of each (the 1 kHz kinematics as prepared: fused and smoothed over the whole
record first, so that no filter sees a cut), chosen so that

- every kind of cycle in the test (amplitude and peak speed, in bins of 10 %) is represented
  by at least one cycle, and the kinds in proportion to their share of the test's cycle
  samples (the weight they would have in a fit of every sample);
- within a kind, the cycles kept are spread evenly over the test (its start, middle and end);
- the budget :data:`MAX_FIT_SAMPLES` is not exceeded, except to keep one cycle of each kind and
  at least :data:`MIN_CYCLES` cycles (or all there are).

Left out: ramps, rests and partial cycles (cycle number 0), and the cycles not chosen. Why
whole cycles: the friction's speed dependence is seen around the reversals, where the element
sticks and slips; a decimated sample would skip the turning point (at ``k_init`` of tens of
MN/m a skipped micrometre is tens of kN) and a cut cycle starts the element in a state the test
never had. Each cycle starts where the protocol's (or the zero crossing's) cycle starts: the
same phase, so the element's state at a cycle boundary is the same whether or not the cycles
in between were kept. Why not rests: at rest the stuck force is ``k_init`` times the sensor's
micrometre of noise (kilonewtons) and carries no friction; in the 10-minute benchmark log (2 s
rests between segments) they made a fit of every sample 10 % off in ``mu_ratio``. The
per-cycle friction and the drift use every cycle, at full rate.

Units: SI (m, m/s, N, s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..friction import FRICTION_LAWS, mu_array
from ..spec import BearingSpec
from .model import apparent_friction, ring_fractions, sliding_normal_force
from .record import Record

#: Samples above which the fit uses whole cycles (:func:`fit_selection`): 200 s at 1 kHz, about
#: thirteen 3-cycle EUCENTRE tests (at 100,000 the 10-minute benchmark logs' errors were those
#: of a 3-cycle log; at 200,000-250,000 about half: docs/calibration.md, "Long logs").
MAX_FIT_SAMPLES = 200_000
#: Cycles kept at least (when the test has as many).
MIN_CYCLES = 3
#: Width of a bin of amplitude and of peak speed that makes a kind of cycle [relative].
KIND_BIN = 0.10
#: Test time [s] prepared on either side of the samples kept (:func:`prepare_parts`).
MARGIN_S = 1.0
_CHUNK = 1 << 20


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


def cycle_samples(cyc: np.ndarray) -> list[tuple[int, slice | np.ndarray]]:
    """``(k, samples)`` for each cycle number ``k >= 1`` present in ``cyc``, in order of ``k``:
    the samples a ``slice`` when they are contiguous, else their indices (ascending)."""
    cyc = np.asarray(cyc)
    pos = np.flatnonzero(cyc > 0)
    if not pos.size:
        return []
    ks = cyc[pos]
    order = np.argsort(ks, kind="stable")
    idx, ks = pos[order], ks[order]
    cut = np.flatnonzero(np.diff(ks)) + 1
    out: list[tuple[int, slice | np.ndarray]] = []
    for a, b in zip([0, *cut.tolist()], [*cut.tolist(), ks.size], strict=True):
        i = idx[a:b]
        whole = int(i[-1]) - int(i[0]) + 1 == i.size
        out.append((int(ks[a]), slice(int(i[0]), int(i[-1]) + 1) if whole else i))
    return out


def _ring_peak(spec: BearingSpec, r: np.ndarray) -> np.ndarray:
    """``max`` over the samples of each ring's pad fraction (in chunks: no (rings, n) array)."""
    peak = np.zeros(spec.n_rings)
    for a in range(0, r.size, _CHUNK):
        peak = np.maximum(peak, ring_fractions(spec, r[a:a + _CHUNK]).max(axis=1))
    return peak


def per_cycle_friction(record: Record, spec: BearingSpec, *, law: str = "mokha",
                       v_min: float = 2e-3,
                       prepare: Callable[[list[slice]], Record] | None = None,
                       window: int = MAX_FIT_SAMPLES
                       ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Friction per cycle: the scale of each ring's friction level (``mu_max`` per ring, with the
    fitted velocity dependence kept) from linear least squares on the cycle's sliding samples,
    and the energy-equivalent friction ``mu_eff = EDC / (4 N D)`` (EDC the dissipated energy
    [J], D the half peak-to-peak displacement [m]). Returns the list and a drift summary (first
    cycle against the mean of the later ones). Every cycle, every sample, a cycle at a time.

    ``prepare`` (a long test): ``record`` is as measured, and ``prepare(parts)`` gives the
    prepared record of the samples of ``parts`` (:func:`prepare_parts`): the cycles are those
    of the whole record, prepared about ``window`` samples at a time."""
    cyc = cycle_index(record)
    key = FRICTION_LAWS[law].mu_key
    peak_a = _ring_peak(spec, np.hypot(record.ux, record.uy))
    cycles = cycle_samples(cyc)
    out: list[dict[str, Any]] = []
    if prepare is None:
        out = _entries(record, spec, cycles, peak_a, key, v_min)
        return out, _drift(out, spec, key)
    group: list[tuple[int, slice | np.ndarray]] = []

    def run(group: list[tuple[int, slice | np.ndarray]]) -> None:
        lo = min(_bounds(sel)[0] for _, sel in group)
        hi = max(_bounds(sel)[1] for _, sel in group)
        part = prepare([slice(lo, hi)])
        part.cycle = cyc[lo:hi]  # the whole record's numbers
        shifted = [(k, _shift(sel, lo)) for k, sel in group]
        out.extend(_entries(part, spec, shifted, peak_a, key, v_min))

    for k, sel in cycles:
        if group and _bounds(sel)[1] - min(_bounds(g)[0] for _, g in group) > window:
            run(group)
            group = []
        group.append((k, sel))
    if group:
        run(group)
    return out, _drift(out, spec, key)


def _bounds(sel: slice | np.ndarray) -> tuple[int, int]:
    return (sel.start, sel.stop) if isinstance(sel, slice) else (int(sel[0]), int(sel[-1]) + 1)


def _shift(sel: slice | np.ndarray, by: int) -> slice | np.ndarray:
    return slice(sel.start - by, sel.stop - by) if isinstance(sel, slice) else sel - by


def _entries(record: Record, spec: BearingSpec, cycles: list[tuple[int, slice | np.ndarray]],
             peak_a: np.ndarray, key: str, v_min: float) -> list[dict[str, Any]]:
    """:func:`per_cycle_friction`'s entry of each cycle ``(k, samples)`` of ``record``."""
    out: list[dict[str, Any]] = []
    for k, sel in cycles:
        t = record.t[sel]
        if t.size < 10:
            continue
        ux, uy, vx, vy = record.ux[sel], record.uy[sel], record.vx[sel], record.vy[sel]
        speed = np.hypot(vx, vy)
        r = np.hypot(ux, uy)
        a = ring_fractions(spec, r)
        shape = np.zeros_like(a)
        for i, ring in enumerate(spec.rings):
            hi = ring.friction.mu_high
            shape[i] = a[i] * (mu_array(ring.friction, speed) / hi if hi > 0 else 1.0)
        N = sliding_normal_force(spec, record.W[sel], r)
        fx, fy = record.Fx[sel], record.Fy[sel]
        part = Record(t=t, ux=ux, uy=uy, vx=vx, vy=vy, W=record.W[sel], Fx=fx, Fy=fy)
        y = apparent_friction(part, spec, N)
        m = speed > v_min
        rings = [i for i in range(spec.n_rings) if np.mean(shape[i][m] > 0.05 * peak_a[i])
                 > 0.02] if m.any() else []
        entry: dict[str, Any] = {"cycle": k, "t_start": float(t[0]), "t_end": float(t[-1])}
        mus: list[float | None] = [None] * spec.n_rings
        if rings and m.sum() > 2 * len(rings):
            X = shape[rings][:, m].T
            sol, *_ = np.linalg.lstsq(X, y[m], rcond=None)
            for i, s in zip(rings, sol, strict=True):
                mus[i] = float(s)
        entry[key] = mus
        edc = float(np.sum(0.5 * (fx[1:] + fx[:-1]) * np.diff(ux)
                           + 0.5 * (fy[1:] + fy[:-1]) * np.diff(uy)))
        D = 0.5 * max(float(np.ptp(ux)), float(np.ptp(uy)))
        Nm = float(np.mean(N))
        entry["edc_J"] = edc
        entry["amplitude_m"] = D
        entry["mu_eff"] = edc / (4.0 * Nm * D) if D > 0 and Nm > 0 else None
        out.append(entry)
    return out


def _drift(out: list[dict[str, Any]], spec: BearingSpec, key: str) -> dict[str, Any]:
    """The first cycle against the mean of the later ones, per ring and for ``mu_eff``."""
    if len(out) < 2:
        return {}
    first, later = out[0], out[1:]
    dr: dict[str, Any] = {}
    texts = []
    for i in range(spec.n_rings):
        vals = [c[key][i] for c in later if c[key][i] is not None]
        if first[key][i] is not None and vals:
            mean_l = float(np.mean(vals))
            rel = (first[key][i] - mean_l) / mean_l if mean_l else math.nan
            dr[f"{key}[{i}]"] = {"first": first[key][i], "later_mean": mean_l,
                                 "first_minus_later_rel": rel}
            texts.append(f"ring {i + 1} {key} first {first[key][i]:.4f} vs later {mean_l:.4f} "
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
    big = [abs(v["first_minus_later_rel"]) for v in dr.values()
           if isinstance(v, dict) and math.isfinite(v["first_minus_later_rel"])]
    drift["significant"] = bool(big and max(big) > 0.03)
    return drift


# --------------------------------------------------------------------------------------------
@dataclass
class Selection:
    """The samples the fit uses: ``index`` (ascending; None: every sample) and what was kept,
    as the calibration block's ``selection`` (``info``) and one sentence (:meth:`text`)."""

    index: np.ndarray | None
    info: dict[str, Any] = field(default_factory=dict)
    #: the kept cycles' samples (ascending slices; empty for every sample)
    parts: list[slice] = field(default_factory=list)

    def take(self, record: Record) -> Record:
        """``record`` at the selected samples (itself for every sample)."""
        return record if self.index is None else record.take(self.index)

    def prepared(self, record: Record, smooth_s: float, project: bool = True,
                 fuse: bool | None = None) -> Record:
        """``record`` as the fit sees it at the selected samples: :meth:`Record.prepared` of
        the whole of it, or of each kept cycle with the test around it (:func:`prepare_parts`)."""
        if self.index is None:
            return record.prepared(smooth_s, project, fuse)
        return prepare_parts(record, self.parts, smooth_s, project, fuse)

    def every_cycle_friction(self, record: Record, prepared: Record, spec: BearingSpec, *,
                             law: str, v_min: float, smooth_s: float, project: bool = True,
                             fuse: bool | None = None
                             ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        """:func:`per_cycle_friction` of every cycle of ``record``: of ``prepared`` (this
        selection's :meth:`prepared`) when it is the whole record, else of a window of the
        budget at a time, prepared as the kept cycles were (``fuse`` None: as ``prepared``'s
        kinematics say they were)."""
        if self.index is None:
            return per_cycle_friction(prepared, spec, law=law, v_min=v_min)
        if fuse is None:
            fuse = str(prepared.meta.get("kinematics", "")).startswith("fused")
        return per_cycle_friction(
            record, spec, law=law, v_min=v_min, window=self.info["max_samples"],
            prepare=lambda parts: prepare_parts(record, parts, smooth_s, project, fuse))

    def text(self) -> str:
        i = self.info
        if self.index is None:
            limit = (f"a record of more than {i['max_samples']:,} is fitted on whole cycles"
                     if i["max_samples"] > 0 else "no limit asked for")
            return f"{i['rule']}: {i['n_samples']:,} samples ({limit})"
        return (f"every sample of {i['cycles_kept']} of {i['cycles_total']} cycles "
                f"({i['kinds']} kind(s) by amplitude and peak speed, each in proportion to its "
                f"share, spread over the test): {i['n_samples']:,} of {i['n_total']:,} samples "
                f"(budget {i['max_samples']:,}); ramps, rests, partial cycles and the other "
                f"cycles left out")


def _kind(amplitude: float, speed: float) -> tuple[int, int]:
    step = math.log1p(KIND_BIN)
    return (round(math.log(max(amplitude, 1e-9)) / step),
            round(math.log(max(speed, 1e-9)) / step))


def _spread(n: int, k: int) -> list[int]:
    """``k`` of ``n`` positions spread evenly (the middle of each of ``k`` equal parts)."""
    return sorted({min(n - 1, int((j + 0.5) * n / k)) for j in range(k)})


def fit_selection(record: Record, max_samples: int = MAX_FIT_SAMPLES) -> Selection:
    """The samples of ``record`` the fit re-simulates (the module's docstring says which):
    every sample when there are at most ``max_samples`` (or ``max_samples`` is 0)."""
    n = record.n
    base = {"max_samples": int(max_samples), "n_total": n}
    if max_samples <= 0 or n <= max_samples:
        return Selection(None, {**base, "rule": "every sample", "n_samples": n})
    cycles = [(k, s) for k, s in cycle_samples(cycle_index(record)) if isinstance(s, slice)
              and s.stop - s.start >= 10]
    if not cycles:  # no whole cycle: the record as it is
        return Selection(None, {**base, "rule": "every sample (no whole cycle found)",
                                "n_samples": n})
    speed = record.speed()
    kinds: dict[tuple[int, int], list[int]] = {}
    lengths, amps, peaks = [], [], []
    for j, (_, s) in enumerate(cycles):
        amps.append(0.5 * max(float(np.ptp(record.ux[s])), float(np.ptp(record.uy[s]))))
        peaks.append(float(np.max(speed[s])))
        kinds.setdefault(_kind(amps[-1], peaks[-1]), []).append(j)
        lengths.append(s.stop - s.start)
    total = float(sum(lengths))
    share = {c: sum(lengths[j] for j in js) / total for c, js in kinds.items()}
    mean_len = {c: sum(lengths[j] for j in js) / len(js) for c, js in kinds.items()}
    count = {c: 1 for c in kinds}  # one of each kind, then by the largest shortfall

    def chosen() -> list[int]:
        return sorted(js[p] for c, js in kinds.items() for p in _spread(len(js), count[c]))

    def shortfall(c: tuple[int, int]) -> float:
        return share[c] * max_samples - count[c] * mean_len[c]

    blocked: set[tuple[int, int]] = set()
    while True:
        room = [c for c in kinds if count[c] < len(kinds[c]) and c not in blocked]
        if not room:
            break
        c = max(room, key=shortfall)
        count[c] += 1
        keep = chosen()
        if sum(lengths[j] for j in keep) > max_samples and len(keep) > MIN_CYCLES:
            count[c] -= 1
            blocked.add(c)
    keep = chosen()
    parts = [cycles[j][1] for j in keep]
    index = np.concatenate([np.arange(p.start, p.stop) for p in parts])
    info = {**base, "rule": "whole cycles", "n_samples": int(index.size),
            "cycles_total": len(cycles), "cycles_kept": len(keep),
            "cycles": [cycles[j][0] for j in keep], "kinds": len(kinds),
            "kind_bin": KIND_BIN, "min_cycles": MIN_CYCLES,
            "by_kind": [{"amplitude_m": round(float(np.mean([amps[j] for j in js])), 6),
                         "peak_speed_m_s": round(float(np.mean([peaks[j] for j in js])), 6),
                         "cycles": len(js), "kept": count[c], "share": round(share[c], 4)}
                        for c, js in sorted(kinds.items())]}
    return Selection(index, info, parts)


def prepare_parts(record: Record, parts: list[slice], smooth_s: float, project: bool = True,
                  fuse: bool | None = None, margin_s: float = MARGIN_S) -> Record:
    """:meth:`Record.prepared` of the samples of ``parts`` (ascending slices of ``record``),
    each prepared with ``margin_s`` [s] of the record on either side and then cut to itself:
    the filters (10 ms to 0.2 s windows) see what they would see in the whole record, so the
    kinematics are those of a preparation of the whole record (to rounding; the direction of a
    straight-line test and the check that the velocity is the displacement's derivative are
    the kept samples' own)."""
    t = record.t
    pads: list[list[int]] = []
    for p in parts:
        a = int(np.searchsorted(t, t[p.start] - margin_s, "left"))
        b = int(np.searchsorted(t, t[p.stop - 1] + margin_s, "right"))
        if pads and a <= pads[-1][1]:
            pads[-1][1] = max(pads[-1][1], b)
        else:
            pads.append([a, b])
    idx = np.concatenate([np.arange(a, b) for a, b in pads])
    prep = record.take(idx).prepared(smooth_s, project, fuse)
    core = np.concatenate([np.arange(p.start, p.stop) for p in parts])
    return prep.take(np.searchsorted(idx, core))


__all__ = ["KIND_BIN", "MARGIN_S", "MAX_FIT_SAMPLES", "MIN_CYCLES", "Selection", "cycle_index",
           "cycle_samples", "fit_selection", "per_cycle_friction", "prepare_parts"]
