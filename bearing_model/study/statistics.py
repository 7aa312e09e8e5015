"""The statistic check of the Chapter 6 gap (issue 20): which dispersion Table 6.1 reports.

The seed calls its Table 6.1 and Fig. 6.5 statistic "coefficient of variation" without defining
it. This module computes the candidate definitions on a study table and tests each against what
the seed's own text states, so that a definition can be ruled out by the seed alone:

* dispersion kinds (:data:`KINDS`): ``cov`` = sample std / mean (ddof 1) of the ratio,
  ``sd_ln`` = sample std of ln(ratio), ``sd_log10`` = sample std of log10(ratio);
* aggregations (:data:`AGGREGATIONS`): ``pooled`` over the eight periods of the case,
  ``mean_per_period`` = mean of the eight per-period values (what Fig. 6.5 plots), and the
  same two over all alphas of the rule (``alpha_pooled``, ``alpha_mean_per_cell``);
* units of one sample: one component (``component``) or the geometric mean of the two
  components of a pair (``pair``; Sec. 5.3 combines paired M9 responses that way).

:func:`seed_text_bounds` turns the per-period ranges the text quotes (Sec. 6.3.3: crustal
medians 0.82-1.04 and per-period COVs 0.09-0.23; M9 0.51-1.16 and 0.14-0.31; SE-Short and SE-Long
medians 1.1-1.4 and 1.0-1.2) into the interval that a pooled or averaged statistic can take, with
every printed number read to its rounding (+-0.005). A Table 6.1 value outside that interval
rules the definition out whatever the records were. :func:`nl_el_decomposition` splits the ratio
into (record damping reduction / code damping reduction) x (NLTHA / equivalent-linear response).

Ratios are dimensionless; periods in s.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

KINDS = ("cov", "sd_ln", "sd_log10")
AGGREGATIONS = ("pooled", "mean_per_period", "alpha_pooled", "alpha_mean_per_cell")
#: rounding of the seed's printed numbers (two decimals)
ROUNDING = 0.005


def dispersion(x: Sequence[float] | np.ndarray, kind: str) -> float:
    """One dispersion of the positive sample ``x`` (NaN below two samples)."""
    a = np.asarray(x, dtype=float)
    if a.size < 2 or not np.all(a > 0):
        return math.nan
    if kind == "cov":
        return float(np.std(a, ddof=1) / np.mean(a))
    if kind == "sd_ln":
        return float(np.std(np.log(a), ddof=1))
    if kind == "sd_log10":
        return float(np.std(np.log10(a), ddof=1))
    raise ValueError(f"unknown dispersion kind {kind!r} ({', '.join(KINDS)})")


def pair_geomean(df: Any, column: str) -> Any:
    """Per (pair, rule, alpha, period): the geometric mean of ``column`` over the two
    components of a record pair (record names ending in the component letter ``a``/``b``);
    pairs with one component left out are dropped. Returns a DataFrame with ``column`` and
    ``record`` = the pair's name."""
    d = df.assign(_pair=df.record.str[:-1], _ln=np.log(df[column].astype(float)))
    g = d.groupby(["record_set", "_pair", "rule", "alpha", "period"], sort=False)
    out = g.agg(_ln=("_ln", "mean"), _n=("_ln", "size")).reset_index()
    out = out[out._n == 2]
    return out.assign(**{column: np.exp(out._ln)}).drop(columns=["_ln", "_n"]).rename(
        columns={"_pair": "record"})


def aggregate(d: Any, column: str, kind: str, aggregation: str) -> float:
    """``kind`` of ``column`` over the rows ``d`` aggregated as ``aggregation``: ``pooled`` and
    ``alpha_pooled`` over all rows; ``mean_per_period`` the mean over periods, and
    ``alpha_mean_per_cell`` the mean over (alpha, period) cells, of the per-cell values."""
    if aggregation in ("pooled", "alpha_pooled"):
        return dispersion(d[column].values, kind)
    keys = ["period"] if aggregation == "mean_per_period" else ["alpha", "period"]
    vals = [dispersion(g[column].values, kind) for _, g in d.groupby(keys)]
    a = np.asarray(vals, dtype=float)
    return float(np.mean(a[np.isfinite(a)])) if np.isfinite(a).any() else math.nan


def _case(df: Any, rule: str, alpha: float, aggregation: str) -> Any:
    d = df[df.rule == rule]
    return d if aggregation.startswith("alpha") else d[np.isclose(d.alpha, alpha)]


def candidate_values(df: Any, record_set: str, rule: str, alpha: float,
                     unit: str = "component") -> dict[str, float]:
    """Every candidate statistic of one record set: ``<kind>[_scf]_<aggregation>`` plus the
    medians ``median[_scf]_<case>`` (case ``alpha`` or ``all_alphas``)."""
    d0 = df[df.record_set == record_set]
    out: dict[str, float] = {}
    for col, tag in (("ratio", ""), ("ratio_scf", "_scf")):
        base = pair_geomean(d0, col) if unit == "pair" else d0
        for agg in AGGREGATIONS:
            d = _case(base, rule, alpha, agg)
            for kind in KINDS:
                out[f"{kind}{tag}_{agg}"] = aggregate(d, col, kind, agg)
        for case, agg in (("alpha", "pooled"), ("all_alphas", "alpha_pooled")):
            x = _case(base, rule, alpha, agg)[col].values
            out[f"median{tag}_{case}"] = float(np.median(x)) if x.size else math.nan
    return out


def table_6_1_statistics(d: Any, alpha_pooled: Any) -> dict[str, float]:
    """The extra Table 6.1 columns of one record set: ``d`` the rows of the primary case (one
    rule and alpha), ``alpha_pooled`` the rows of the same rule at every alpha. Names
    ``<kind>[_scf]`` (pooled over periods), ``<kind>[_scf]_mean_per_period`` and
    ``<kind>[_scf]_alpha_pooled``, kinds ``sd_ln`` and ``sd_log10`` and (alpha-pooled
    only) ``cov``, plus ``median[_scf]_alpha_pooled``."""
    out: dict[str, float] = {}
    for col, tag in (("ratio", ""), ("ratio_scf", "_scf")):
        for kind in ("sd_ln", "sd_log10"):
            out[f"{kind}{tag}"] = aggregate(d, col, kind, "pooled")
            out[f"{kind}{tag}_mean_per_period"] = aggregate(d, col, kind, "mean_per_period")
        out[f"median{tag}_alpha_pooled"] = float(np.median(alpha_pooled[col]))
        for kind in KINDS:
            out[f"{kind}{tag}_alpha_pooled"] = aggregate(alpha_pooled, col, kind, "pooled")
    return out


def bootstrap_interval(df: Any, stat: Callable[[Any], float], n: int = 1000, seed: int = 0,
                       level: float = 0.90) -> tuple[float, float]:
    """Percentile interval of ``stat(rows)`` when the records (all their rows together) are
    resampled with replacement ``n`` times: the sampling uncertainty of a set of that size."""
    rng = np.random.default_rng(seed)
    names, inv = np.unique(df.record.values, return_inverse=True)
    rows = [np.flatnonzero(inv == k) for k in range(names.size)]
    vals = []
    for _ in range(n):
        pick = rng.integers(0, len(rows), size=len(rows))
        vals.append(stat(df.iloc[np.concatenate([rows[k] for k in pick])]))
    lo, hi = np.nanpercentile(vals, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


# ------------------------------------------------------------- what the seed's text allows
@dataclass(frozen=True)
class SeedColumn:
    """What the seed's text says about one Table 6.1 column (EC8-1994, alpha = 3, w/o SCF):
    the printed table values, the range of the eight per-period medians (Fig. 6.3) and of the
    per-period dispersions (Fig. 6.5) where the text quotes them (None where it does not)."""

    name: str
    median: float
    value: float
    median_range: tuple[float, float]
    per_period_range: tuple[float, float] | None
    where: str
    #: lower bounds on the medians of further periods (besides the extremes)
    median_floors: tuple[float, ...] = ()


#: Sec. 6.3.3 (per-period ranges) and Table 6.1 (values), seed Chapter 6.
SEED_TEXT: tuple[SeedColumn, ...] = (
    SeedColumn("Crustal", 0.93, 0.13, (0.82, 1.04), (0.09, 0.23),
               "Sec. 6.3.3: medians 0.82-1.04 (Fig. 6.3a), COV 0.09-0.23 (Fig. 6.5a)"),
    SeedColumn("M9", 0.81, 0.24, (0.51, 1.16), (0.14, 0.31),
               "Sec. 6.3.3: medians 0.51 (1.5 s) to 1.16 (5 s), COV 0.14-0.31 (Fig. 6.5b); "
               "Sec. 6.5: unconservative (median > 1) at 4.5 s and above", (1.0,)),
    SeedColumn("SE-Short", 1.26, 0.23, (1.1, 1.4), None,
               "Sec. 6.3.3: medians 1.1-1.4; per-period COV not quoted"),
    SeedColumn("SE-Long", 1.13, 0.23, (1.0, 1.2), None,
               "Sec. 6.3.3: medians 1.0-1.2; per-period COV not quoted"),
)


def _pooled(kind: str, med: np.ndarray, disp: np.ndarray) -> float:
    """Dispersion of the union of equally large period groups with medians ``med`` and
    within-group dispersions ``disp`` (the same ``kind``), each group lognormal (median =
    exp(mean ln), COV^2 = exp(s^2) - 1); large groups (ddof 0)."""
    if kind == "cov":
        s2 = np.log1p(disp**2)
        mean = med * np.exp(0.5 * s2)
        m = float(np.mean(mean))
        var = float(np.mean((disp * mean) ** 2) + np.mean((mean - m) ** 2))
        return math.sqrt(var) / m
    scale = 1.0 if kind == "sd_ln" else math.log(10.0)
    lm = np.log(med) / scale
    return math.sqrt(float(np.mean(disp**2) + np.var(lm)))


def _sigma_ln(kind: str, disp: np.ndarray) -> np.ndarray:
    """Within-group sd of ln(ratio) of lognormal groups with dispersion ``disp`` of ``kind``."""
    if kind == "cov":
        return np.sqrt(np.log1p(disp**2))
    return disp * (1.0 if kind == "sd_ln" else math.log(10.0))


def _pooled_median(med: np.ndarray, sig: np.ndarray) -> float:
    """Median of the equal-weight mixture of lognormal groups (medians ``med``, sd(ln) ``sig``)."""
    from scipy.optimize import brentq
    from scipy.special import ndtr

    lm = np.log(med)
    s = np.maximum(sig, 1e-9)
    return math.exp(brentq(lambda x: float(np.mean(ndtr((x - lm) / s))) - 0.5,
                           float(lm.min()) - 1e-9, float(lm.max()) + 1e-9))


def _extreme(kind: str, med_rng: tuple[float, float], disp_rng: tuple[float, float] | None,
             n: int, sign: float, floors: tuple[float, ...] = (),
             pooled_median: tuple[float, float] | None = None) -> float:
    """min (sign +1) or max (sign -1) of :func:`_pooled` over n groups whose medians span
    exactly ``med_rng`` (groups 2, 3, ... at least ``floors``), whose dispersions span exactly
    ``disp_rng`` (0 everywhere if None: the lower bound without quoted dispersions) and whose
    union has its median in ``pooled_median`` (if given). NaN if no configuration fits."""
    from scipy.optimize import minimize

    a, b = med_rng
    free_m = list(range(2, n))
    m_bounds = [(max(a, floors[k - 2]) if k - 2 < len(floors) else a, b) for k in free_m]
    if disp_rng is None:
        places: list[tuple[int, int] | None] = [None]
    else:  # the dispersion extremes at any two groups (groups >= 4 are alike)
        places = list(itertools.permutations(range(min(n, 4 + len(floors))), 2))
    rng = np.random.default_rng(1)
    best = math.inf
    c_lo, c_hi = disp_rng if disp_rng is not None else (0.0, 0.0)
    lo_pm, hi_pm = pooled_median if pooled_median is not None else (0.0, math.inf)
    for place in places:
        free_c = [k for k in range(n) if place is not None and k not in place]
        bounds = m_bounds + [(c_lo, c_hi)] * len(free_c)

        def unpack(x: np.ndarray, place: tuple[int, int] | None = place,
                   free_c: list[int] = free_c) -> tuple[np.ndarray, np.ndarray]:
            med = np.concatenate(([a, b], x[: len(free_m)]))
            c = np.zeros(n)
            if place is not None:
                c[place[0]], c[place[1]] = c_lo, c_hi
                c[free_c] = x[len(free_m):]
            return med, c

        def f(x: np.ndarray, unpack: Callable[..., tuple[np.ndarray, np.ndarray]] = unpack
              ) -> float:
            return sign * _pooled(kind, *unpack(x))

        cons: list[dict[str, Any]] = []
        if pooled_median is not None:
            def pm(x: np.ndarray, unpack: Callable[..., tuple[np.ndarray, np.ndarray]] = unpack
                   ) -> float:
                med, c = unpack(x)
                return _pooled_median(med, _sigma_ln(kind, c))

            cons = [{"type": "ineq", "fun": lambda x, pm=pm: pm(x) - lo_pm},
                    {"type": "ineq", "fun": lambda x, pm=pm: hi_pm - pm(x)}]
        starts = [np.array([(lo + hi) / 2 for lo, hi in bounds]),
                  np.array([lo if k % 2 else hi for k, (lo, hi) in enumerate(bounds)]),
                  np.array([hi if k % 2 else lo for k, (lo, hi) in enumerate(bounds)])]
        starts += [np.array([rng.uniform(lo, hi) for lo, hi in bounds]) for _ in range(2)]
        for x0 in starts:
            r = minimize(f, x0, bounds=bounds, method="SLSQP", constraints=cons,
                         options={"maxiter": 300, "ftol": 1e-10})
            x = np.clip(r.x, [lo for lo, _ in bounds], [hi for _, hi in bounds])
            if cons and min(c["fun"](x) for c in cons) < -1e-6:
                continue  # not a configuration with the table's median
            best = min(best, float(f(x)))
    return sign * best if math.isfinite(best) else math.nan


def seed_text_bounds(kind: str, aggregation: str, column: SeedColumn, n_periods: int = 8,
                     rounding: float = ROUNDING) -> tuple[float, float]:
    """Interval [lo, hi] that the Table 6.1 value of ``column`` can take under the definition
    (``kind``, ``aggregation``) given the per-period ranges quoted in the text, each printed
    number widened by ``rounding`` in the permissive direction. Fig. 6.5 plots the same
    ``kind`` per period. The alpha-pooled aggregations are read with Sec. 6.3.3's "similar
    trends were observed for all the other alpha values": every alpha spans the same ranges,
    so they have the bounds of their single-alpha forms. Without per-period dispersions (SE
    sets) only the between-period spread of the medians bounds a pooled value from below.
    The groups are lognormal and equally large, and their union has the table's median.
    (lo, hi) is NaN if no configuration fits the text at all."""
    r = rounding
    pr = column.per_period_range
    if aggregation in ("mean_per_period", "alpha_mean_per_cell"):
        if pr is None:
            return 0.0, math.inf
        lo = ((n_periods - 1) * (pr[0] - r) + (pr[1] - r)) / n_periods
        hi = ((pr[0] + r) + (n_periods - 1) * (pr[1] + r)) / n_periods
        return max(lo, 0.0), hi
    if aggregation not in ("pooled", "alpha_pooled"):
        raise ValueError(f"unknown aggregation {aggregation!r} ({', '.join(AGGREGATIONS)})")
    a, b = column.median_range
    floors = tuple(f - r for f in column.median_floors)
    lo_c = (max(pr[0] - r, 0.0), pr[1] - r) if pr is not None else None
    if pr is None:  # dispersions unknown: the medians' spread alone (no median constraint)
        return _extreme(kind, (a + r, b - r), None, n_periods, +1.0, floors), math.inf
    pm = (column.median - r, column.median + r)
    lo = _extreme(kind, (a + r, b - r), lo_c, n_periods, +1.0, floors, pm)
    hi = _extreme(kind, (a - r, b + r), (pr[0] + r, pr[1] + r), n_periods, -1.0, floors, pm)
    return lo, hi


def seed_feasibility(rounding: float = ROUNDING) -> list[dict[str, Any]]:
    """For every (kind, aggregation) and every seed column: the interval the text allows and
    whether the printed Table 6.1 value lies in it (to its rounding)."""
    rows = []
    for kind in KINDS:
        done: dict[tuple[str, str], tuple[float, float]] = {}
        for agg in AGGREGATIONS:
            base = agg.replace("alpha_pooled", "pooled").replace("alpha_mean_per_cell",
                                                                 "mean_per_period")
            for col in SEED_TEXT:
                if (base, col.name) not in done:
                    done[(base, col.name)] = seed_text_bounds(kind, base, col,
                                                              rounding=rounding)
                lo, hi = done[(base, col.name)]
                ok = lo <= col.value + rounding and hi >= col.value - rounding
                rows.append({"kind": kind, "aggregation": agg, "seed_column": col.name,
                             "table_value": col.value, "allowed_lo": lo, "allowed_hi": hi,
                             "feasible": bool(ok), "text": col.where})
    return rows


def definition_fit(df: Any, feasibility: list[dict[str, Any]], record_set: str, rule: str,
                   alpha: float, seed: dict[str, float], n_boot: int = 500,
                   level: float = 0.90, n_seed: int = 60) -> list[dict[str, Any]]:
    """One row per candidate definition (unit x kind x aggregation): allowed by the seed's text
    for all four columns (:func:`seed_feasibility`), its value on ``record_set`` without and
    with SCF with a record-bootstrap ``level`` interval, the seed's ``seed["cov"]`` and
    ``seed["cov_scf"]``, the SCF's relative reduction, and ``fits`` = allowed by the text and
    both seed values within the combined sampling half-width of ours and the seed's (its
    ``n_seed`` records given our relative half-width, scaled by sqrt(our records / n_seed))."""
    d0 = df[df.record_set == record_set]
    n_ours = d0.record.nunique()

    def close(v: float, lo: float, hi: float, ref: float) -> bool:
        hw = 0.5 * (hi - lo)
        hw_seed = ref * hw / v * math.sqrt(n_ours / n_seed)
        return abs(v - ref) <= math.hypot(hw, hw_seed)

    text_ok: dict[tuple[str, str], bool] = {}
    for r in feasibility:
        key = (r["kind"], r["aggregation"])
        text_ok[key] = text_ok.get(key, True) and bool(r["feasible"])
    rows = []
    for unit in ("component", "pair"):
        bases = {col: (pair_geomean(d0, col) if unit == "pair" else d0)
                 for col in ("ratio", "ratio_scf")}
        for agg in AGGREGATIONS:
            for kind in KINDS:
                vals: dict[str, float] = {}
                for col, tag in (("ratio", ""), ("ratio_scf", "_scf")):
                    d = _case(bases[col], rule, alpha, agg)

                    def stat(x: Any, col: str = col, kind: str = kind, agg: str = agg) -> float:
                        return aggregate(x, col, kind, agg)

                    vals[f"value{tag}"] = stat(d)
                    lo, hi = bootstrap_interval(d, stat, n=n_boot, level=level)
                    vals[f"lo{tag}"], vals[f"hi{tag}"] = lo, hi
                ok = text_ok[(kind, agg)]
                fits = (ok and close(vals["value"], vals["lo"], vals["hi"], seed["cov"])
                        and close(vals["value_scf"], vals["lo_scf"], vals["hi_scf"],
                                  seed["cov_scf"]))
                rows.append({
                    "unit": unit, "kind": kind, "aggregation": agg,
                    "text_allows_all_four": ok, **vals,
                    "seed": seed["cov"], "seed_scf": seed["cov_scf"],
                    "scf_reduction": 1.0 - vals["value_scf"] / vals["value"],
                    "seed_scf_reduction": 1.0 - seed["cov_scf"] / seed["cov"],
                    "fits": bool(fits)})
    return rows


def fig_definition_fit(rows: list[dict[str, Any]], path: Any, title: str) -> None:
    """Every candidate's value w/o and w/ SCF with its bootstrap interval against the seed's
    (dashed); candidates the seed's text rules out are drawn hollow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import save_figure

    fig, ax = plt.subplots(figsize=(7.6, 0.28 * len(rows) + 1.4))
    y = np.arange(len(rows))[::-1]
    for k, (tag, c, off) in enumerate((("", "C0", 0.15), ("_scf", "C1", -0.15))):
        for yi, r in zip(y, rows, strict=True):
            v, lo, hi = r[f"value{tag}"], r[f"lo{tag}"], r[f"hi{tag}"]
            face = c if r["text_allows_all_four"] else "white"
            ax.plot([lo, hi], [yi + off] * 2, "-", color=c, lw=1.2)
            ax.plot([v], [yi + off], "o", mec=c, mfc=face, ms=5,
                    label=("w/o SCF" if k == 0 else "w/ SCF") if yi == y[0] else None)
    ax.axvline(rows[0]["seed"], color="C0", ls="--", lw=0.9, label="seed 0.13")
    ax.axvline(rows[0]["seed_scf"], color="C1", ls="--", lw=0.9, label="seed w/ SCF 0.10")
    ax.set_yticks(y)
    ax.set_yticklabels([f"{r['unit']}: {r['kind']} {r['aggregation']}" for r in rows],
                       fontsize=7)
    ax.set_xlabel("dispersion of delta_analysis / delta_design (90 % record bootstrap)")
    ax.set_title(title + "\nhollow: ruled out by the seed's text", fontsize=9)
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=7, loc="lower right")
    save_figure(fig, path)


# ----------------------------------------------------------------- NL / EL decomposition
def record_sd_zeta(study_file: Any, alphas: Sequence[float], periods: Sequence[float],
                   cache: Any = None) -> dict[tuple[str, str, float, float], float]:
    """Sd(T, zeta = 2/(pi alpha)) [m] of every record of a study (matched and scaled as the
    study builds them; ``cache`` = the table's ``_records``), keyed (record set, record, alpha,
    period): the equivalent-linear SDOF response of the design at (T, zeta)."""
    from ..analysis.spectra import response_spectrum
    from ..design import fps_damping_pct
    from .definition import load_study
    from .runner import build_records

    st, base = load_study(study_file)
    T = np.asarray(periods, dtype=float)
    out: dict[tuple[str, str, float, float], float] = {}
    for rec in build_records(st, base, cache=cache):
        for a in alphas:
            sd = response_spectrum(rec.dt, rec.ag, T, fps_damping_pct(float(a)) / 100.0)["Sd"]
            for t, v in zip(T, sd, strict=True):
                out[(rec.record_set, rec.name, float(a), float(t))] = float(v)
    return out


def nl_el_decomposition(df: Any, sd_zeta: dict[tuple[str, str, float, float], float]) -> Any:
    """Split ``ratio = peak / (eta_code Sd5)`` of every row into
    ``eta_factor = Sd(T, zeta) / (eta_code Sd5(T))`` (the record's own damping reduction over
    the rule's) and ``nl_el = peak / Sd(T, zeta)`` (NLTHA over the equivalent-linear SDOF at
    the design's T and zeta = 2/(pi alpha)); ``sd_zeta`` from :func:`record_sd_zeta`.
    Returns ``df`` with the columns ``Sd_zeta``, ``eta_factor``, ``nl_el``."""
    sdz = np.array([sd_zeta[(s, r, float(a), float(t))] for s, r, a, t in
                    zip(df.record_set, df.record, df.alpha, df.period, strict=True)])
    return df.assign(Sd_zeta=sdz, eta_factor=sdz / df.design_displacement.values,
                     nl_el=df.peak_displacement.values / sdz)


def decomposition_summary(d: Any) -> dict[str, float]:
    """Median, COV and sd(ln) of the two factors and of the ratio; their correlation in ln
    and the share of var(ln ratio) each explains (the shares and 2 cov add up to 1)."""
    la, lb, lr = (np.log(d[c].values.astype(float)) for c in ("eta_factor", "nl_el", "ratio"))
    vr = float(np.var(lr, ddof=1))
    out: dict[str, float] = {"n": float(len(d))}
    for name, col in (("eta_factor", "eta_factor"), ("nl_el", "nl_el"), ("ratio", "ratio")):
        out[f"median_{name}"] = float(np.median(d[col]))
        out[f"cov_{name}"] = dispersion(d[col].values, "cov")
        out[f"sd_ln_{name}"] = dispersion(d[col].values, "sd_ln")
    out["corr_ln"] = float(np.corrcoef(la, lb)[0, 1])
    out["share_eta_factor"] = float(np.var(la, ddof=1)) / vr
    out["share_nl_el"] = float(np.var(lb, ddof=1)) / vr
    out["share_2cov"] = 2.0 * float(np.cov(la, lb, ddof=1)[0, 1]) / vr
    return out
