"""Study report: Fig. 6.3/6.5/6.8/6.12/6.13-style PNGs and Table 6.1 (CSV + Markdown).

Statistics of the analysis-to-design ratio ``ratio = peak NLTHA displacement / design
displacement`` and ``ratio_scf = peak / (design displacement x SCF)``:

* median (50th percentile) and COV = sample standard deviation / mean (ddof = 1), pooled over
  all periods of the case (Table 6.1), and per period (Fig. 6.5, 6.13);
* Table 6.1 uses the study's ``primary`` case (EC8-1994, alpha = 3 in the seed); the rule table
  pools all alphas and periods of each rule (Sec. 6.5's 1.0 / 0.85 / 0.78 crustal medians);
* the SS_d regression fits ln(ratio) = p1 SS_d + p2 by ordinary least squares per alpha (Eq. 6.3;
  the seed's p1 = 0.27 alpha - 2, p2 = -p1, Eq. 6.4-6.5).

Analyses with an ``error`` or a non-finite ratio are left out and counted.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..io.figures import save_figure
from .definition import SEED_CRUSTAL_MEDIAN_BY_RULE, SEED_TABLE_6_1
from .runner import read_table


def _cov(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    if x.size < 2 or not np.mean(x) > 0:
        return math.nan
    return float(np.std(x, ddof=1) / np.mean(x))


def _med(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else math.nan


def _fmt(v: Any, nd: int = 3) -> str:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.{nd}f}"
    return str(v)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    from ..io import atomic_write

    with atomic_write(path) as fh:
        if not rows:
            fh.write("")
            return
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def write_rows_csv(path: str | Path, rows: list[dict[str, Any]]) -> None:
    """Rows (dicts with the same keys) as CSV, floats to 6 significant digits, written
    atomically; the format of every table of the report (used by the examples' checks)."""
    _write_csv(Path(path), rows)


def _md_table(rows: list[dict[str, Any]], nd: int = 3) -> str:
    if not rows:
        return "(no rows)\n"
    keys = list(rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        out.append("| " + " | ".join(_fmt(r[k], nd) for k in keys) + " |")
    return "\n".join(out) + "\n"


def _sets(df: Any) -> list[str]:
    return list(dict.fromkeys(df.sort_values("record_index")["record_set"]))


def table_6_1(df: Any, rule: str, alpha: float) -> list[dict[str, Any]]:
    """Median and COV with and without SCF per record set (primary case), with the seed's, and
    the other candidate readings of the seed's statistic (issue 20, :mod:`.statistics`):
    sd(ln) and sd(log10), pooled and as the mean of the per-period values, and the medians and
    dispersions pooled over every alpha of ``rule`` (``*_alpha_pooled``)."""
    from .statistics import table_6_1_statistics

    rows = []
    for s in _sets(df):
        d_rule = df[(df.record_set == s) & (df.rule == rule)]
        d = d_rule[np.isclose(d_rule.alpha, alpha)]
        if d.empty:
            continue
        per_p = [(_cov(g.ratio.values), _cov(g.ratio_scf.values)) for _, g in d.groupby("period")]
        comp = d.compare_to.iloc[0] or ""
        seed = SEED_TABLE_6_1.get(comp, {})
        alt = d.ratio.values / scf_alt(d.SS_d.values, alpha) if rule == "ec8-1994" else np.array([])
        rows.append({
            "record_set": s, "records": int(d.record.nunique()), "analyses": len(d),
            "median": _med(d.ratio.values), "median_scf": _med(d.ratio_scf.values),
            "cov": _cov(d.ratio.values), "cov_scf": _cov(d.ratio_scf.values),
            "cov_mean_per_period": float(np.nanmean([c[0] for c in per_p])),
            "cov_scf_mean_per_period": float(np.nanmean([c[1] for c in per_p])),
            "seed_column": comp, "seed_median": seed.get("median", math.nan),
            "seed_median_scf": seed.get("median_scf", math.nan),
            "seed_cov": seed.get("cov", math.nan), "seed_cov_scf": seed.get("cov_scf", math.nan),
            "median_scf_alt": _med(alt) if len(alt) else math.nan,
            "cov_scf_alt": _cov(alt) if len(alt) else math.nan,
            **table_6_1_statistics(d, d_rule),
        })
    return rows


def scf_alt(ss_d: np.ndarray, alpha: float) -> np.ndarray:
    """Diagnostic only: the EC8-1994 SCF read with SS_d = A_2/A_1 (the inverse of the design
    module's A_1/A_2) and Eq. 6.3-6.5 as printed: SCF = exp((0.27 alpha - 2)(1/SS_d - 1))."""
    return np.exp((0.27 * alpha - 2.0) * (1.0 / np.asarray(ss_d, dtype=float) - 1.0))


def scf_rect(ss_d: np.ndarray, alpha: np.ndarray, rule: str) -> np.ndarray:
    """Diagnostic only: the design module's SCF with SS_d read as A_1 / (T_n Sd(T_n)), the area
    under the spectrum over the rectangle (0.5 for a linear spectrum; exactly half the design
    module's A_1 / A_2 since Sd(0) = 0). Eq. 6.8 and 6.9 are consistent with this reading."""
    from ..design import scf

    return np.array([scf(0.5 * float(s), float(a), rule)
                     for s, a in zip(np.asarray(ss_d), np.asarray(alpha), strict=True)])


def by_rule(df: Any) -> list[dict[str, Any]]:
    rows = []
    for s in _sets(df):
        for rule, d in df[df.record_set == s].groupby("rule", sort=False):
            comp = d.compare_to.iloc[0] or ""
            rect = d.ratio.values / scf_rect(d.SS_d.values, d.alpha.values, rule)
            rows.append({
                "record_set": s, "rule": rule, "analyses": len(d),
                "median": _med(d.ratio.values), "cov": _cov(d.ratio.values),
                "median_scf": _med(d.ratio_scf.values), "cov_scf": _cov(d.ratio_scf.values),
                "seed_median": SEED_CRUSTAL_MEDIAN_BY_RULE.get(rule, math.nan)
                if comp == "Crustal" else math.nan,
                "median_scf_rect": _med(rect), "cov_scf_rect": _cov(rect),
            })
    return rows


def by_period(df: Any) -> list[dict[str, Any]]:
    rows = []
    for (s, rule, a, T), d in df.groupby(["record_set", "rule", "alpha", "period"], sort=False):
        r = d.ratio.values
        rows.append({
            "record_set": s, "rule": rule, "alpha": float(a), "period": float(T), "n": len(d),
            "median": _med(r), "q25": float(np.percentile(r, 25)),
            "q75": float(np.percentile(r, 75)), "min": float(np.min(r)), "max": float(np.max(r)),
            "cov": _cov(r), "median_scf": _med(d.ratio_scf.values),
            "cov_scf": _cov(d.ratio_scf.values),
        })
    return rows


def ssd_regression(df: Any, rule: str) -> list[dict[str, Any]]:
    """OLS fit of ln(ratio) = p1 SS_d + p2 per alpha (all sets pooled, Eq. 6.3 / Fig. 6.8)."""
    rows = []
    for a, d in df[df.rule == rule].groupby("alpha"):
        x = d.SS_d.values.astype(float)
        y = np.log(d.ratio.values.astype(float))
        if x.size < 3 or np.ptp(x) == 0:
            continue
        p1, p2 = np.polyfit(x, y, 1)
        yhat = p1 * x + p2
        ss_res = float(np.sum((y - yhat) ** 2))
        ss_tot = float(np.sum((y - y.mean()) ** 2))
        fitted = d.ratio.values / np.exp(yhat)  # ratio with the refitted SCF
        rows.append({
            "rule": rule, "alpha": float(a), "n": int(x.size), "p1": float(p1), "p2": float(p2),
            "R2": 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan,
            "seed_p1": 0.27 * a - 2.0 if rule == "ec8-1994" else math.nan,
            "seed_p2": -0.27 * a + 2.0 if rule == "ec8-1994" else math.nan,
            "cov": _cov(d.ratio.values), "cov_seed_scf": _cov(d.ratio_scf.values),
            "cov_refitted_scf": _cov(fitted),
        })
    return rows


# ------------------------------------------------------------------------------- figures
# Figures follow bearing_model.io.figures: report width, every panel titled, legends outside the
# data, labelled log ticks.
def _plt() -> Any:
    from ..io.figures import pyplot

    return pyplot()


def _grid(n: int) -> tuple[int, int]:
    c = min(n, 2)
    return math.ceil(n / c), c


#: the ratio's axis label (both figures of box plots and the COV plots use it)
_RATIO = "$\\delta_{analysis} / \\delta_{design}$ [-]"


def fig_boxplots(df: Any, rule: str, alpha: float, path: Path, with_scf: bool) -> None:
    from ..io.figures import WIDTH, log_ticks

    plt = _plt()
    sets = _sets(df)
    nr, nc = _grid(len(sets))
    fig, axs = plt.subplots(nr, nc, figsize=(WIDTH, (3.4 if nc == 1 else 3.0) * nr),
                            squeeze=False, layout="constrained")
    handles = []
    for ax, s in zip(axs.flat, sets, strict=False):
        d = df[(df.record_set == s) & (df.rule == rule) & np.isclose(df.alpha, alpha)]
        periods = sorted(d.period.unique())
        data = [d[d.period == T].ratio.values for T in periods]
        w = 0.18 if with_scf else 0.3
        off = -0.1 if with_scf else 0.0
        b1 = ax.boxplot(data, positions=np.array(periods) + off, widths=w, whis=(0, 100),
                        patch_artist=True, manage_ticks=False)
        for p in b1["boxes"]:
            p.set_facecolor("#9ecae1")
        handles = [(b1["boxes"][0], "without SCF")]
        if with_scf:
            data2 = [d[d.period == T].ratio_scf.values for T in periods]
            b2 = ax.boxplot(data2, positions=np.array(periods) + 0.1, widths=w, whis=(0, 100),
                            patch_artist=True, manage_ticks=False)
            for p in b2["boxes"]:
                p.set_facecolor("#fdae6b")
            handles.append((b2["boxes"][0], "with the SCF (design module, docs/design.md)"))
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        log_ticks(ax, "y")
        ax.grid(alpha=0.3, axis="y", which="major")
        ax.set_xticks(periods)
        ax.set_xticklabels([f"{T:g}" for T in periods])
        ax.set_xlabel("design period $T_n$ [s]", fontsize=8)
        ax.set_ylabel(_RATIO, fontsize=8)
        ax.tick_params(labelsize=8)
        ax.set_title(f"{s}: {d.record.nunique()} records", fontsize=9)
    for ax in list(axs.flat)[len(sets):]:
        ax.set_visible(False)
    tag = "with and without SCF (Fig. 6.12)" if with_scf else "(Fig. 6.3)"
    fig.suptitle(f"Analysis-to-design displacement ratio, {rule}, alpha = {alpha:g} {tag}\n"
                 "boxes: quartiles and median; whiskers: range", fontsize=10)
    handles.append((plt.Line2D([], [], color="k", lw=0.8, ls="--"), "ratio 1: design = analysis"))
    fig.legend([h for h, _ in handles], [t for _, t in handles], loc="outside lower center",
               ncol=len(handles), fontsize=8, frameon=False)
    save_figure(fig, path)


def fig_cov(df: Any, rule: str, alpha: float, path: Path, with_scf: bool) -> None:
    from ..io.figures import WIDTH, legend_below

    plt = _plt()
    fig, ax = plt.subplots(figsize=(WIDTH, 4.2))
    for k, s in enumerate(_sets(df)):
        d = df[(df.record_set == s) & (df.rule == rule) & np.isclose(df.alpha, alpha)]
        g = d.groupby("period")
        T = np.array(sorted(d.period.unique()))
        c = [_cov(g.get_group(t).ratio.values) for t in T]
        ax.plot(T, c, "o-", color=f"C{k}", label=f"{s}, without SCF" if with_scf else s)
        if with_scf:
            c2 = [_cov(g.get_group(t).ratio_scf.values) for t in T]
            ax.plot(T, c2, "s--", color=f"C{k}", label=f"{s}, with SCF")
    periods = sorted(df.period.unique())
    ax.set_xticks(periods)
    ax.set_xticklabels([f"{T:g}" for T in periods])
    ax.set_xlabel("design period $T_n$ [s]")
    ax.set_ylabel("COV of the ratio [-]")
    tag = "Fig. 6.13" if with_scf else "Fig. 6.5"
    ax.set_title(f"COV of {_RATIO.removesuffix(' [-]')} against period, {rule}, alpha = "
                 f"{alpha:g} ({tag})", fontsize=10)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    legend_below(ax, ncol=2 if with_scf else 3, fontsize=7)
    save_figure(fig, path)


def fig_ssd(df: Any, rule: str, alpha: float, path: Path) -> None:
    from ..io.figures import WIDTH, legend_below

    plt = _plt()
    fig, ax = plt.subplots(figsize=(WIDTH, 4.2))
    d0 = df[(df.rule == rule) & np.isclose(df.alpha, alpha)]
    for k, s in enumerate(_sets(df)):
        d = d0[d0.record_set == s]
        ax.plot(d.SS_d, np.log(d.ratio), ".", color=f"C{k}", ms=4, label=s)
    x = np.linspace(d0.SS_d.min(), d0.SS_d.max(), 50)
    if len(d0) >= 3:
        p1, p2 = np.polyfit(d0.SS_d.values, np.log(d0.ratio.values), 1)
        ax.plot(x, p1 * x + p2, "k-", label=f"least squares: {p1:.2f} SS_d "
                f"{'-' if p2 < 0 else '+'} {abs(p2):.2f}")
    if rule == "ec8-1994":
        q = 0.27 * alpha - 2.0
        ax.plot(x, q * x - q, "r--", label=f"seed Eq. 6.3-6.5: {q:.2f} (SS_d - 1)")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("spectral shape $SS_d$ [-] ($T_1$ = 0, $T_2$ = $T_n$)")
    ax.set_ylabel("ln(ratio) [-]")
    ax.set_title(f"Log analysis-to-design ratio against the spectral shape, {rule}, alpha = "
                 f"{alpha:g} (Fig. 6.8)", fontsize=9)
    ax.grid(alpha=0.3)
    legend_below(ax, ncol=2, fontsize=7, markerscale=2)
    save_figure(fig, path)


def correlation(df: Any, rule: str, alpha: float) -> dict[str, float]:
    """Pearson correlation of analysis and design displacement without / with SCF, all sets and
    periods pooled (Fig. 6.11: 0.58 -> 0.75 in the seed)."""
    d = df[(df.rule == rule) & np.isclose(df.alpha, alpha)]
    if len(d) < 3:
        return {"corr": math.nan, "corr_scf": math.nan, "n": len(d)}
    return {"n": len(d),
            "corr": float(np.corrcoef(d.design_displacement, d.peak_displacement)[0, 1]),
            "corr_scf": float(np.corrcoef(d.design_displacement_scf, d.peak_displacement)[0, 1])}


def fig_scatter(df: Any, rule: str, alpha: float, path: Path) -> None:
    from ..io.figures import WIDTH, log_ticks

    plt = _plt()
    d0 = df[(df.rule == rule) & np.isclose(df.alpha, alpha)]
    c = correlation(df, rule, alpha)
    fig, axs = plt.subplots(1, 2, figsize=(WIDTH, 4.2), sharey=True, layout="constrained")
    lo = float(np.nanmin([d0.design_displacement.min(), d0.design_displacement_scf.min(),
                          d0.peak_displacement.min()])) / 1.1
    hi = float(np.nanmax([d0.design_displacement.max(), d0.design_displacement_scf.max(),
                          d0.peak_displacement.max()])) * 1.1
    for ax, col, lab, r in ((axs[0], "design_displacement", "without SCF", c["corr"]),
                            (axs[1], "design_displacement_scf", "with SCF", c["corr_scf"])):
        for k, s in enumerate(_sets(df)):
            d = d0[d0.record_set == s]
            ax.loglog(d[col], d.peak_displacement, ".", ms=4, color=f"C{k}", label=s)
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="analysis = design")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        log_ticks(ax, "x")
        log_ticks(ax, "y")
        ax.set_xlabel(f"design displacement, {lab} [m]")
        ax.set_title(f"{lab}: correlation {r:.2f}", fontsize=9)
        ax.grid(alpha=0.3, which="major")
        ax.set_aspect("equal")
    axs[0].set_ylabel("peak NLTHA displacement [m]")
    h, lab_ = axs[0].get_legend_handles_labels()
    fig.legend(h, lab_, loc="outside lower center", ncol=min(4, len(h)), fontsize=7,
               frameon=False, markerscale=2)
    fig.suptitle(f"Peak analysis against design displacement, {rule}, alpha = {alpha:g}\n"
                 "(Fig. 6.11; seed: correlation 0.58 -> 0.75)", fontsize=10)
    save_figure(fig, path)


def damping_reduction(study_file: str | Path, dampings: tuple[float, ...] = (10, 20, 30, 50),
                      periods: np.ndarray | None = None,
                      cache: Path | None = None) -> list[dict[str, Any]]:
    """Mean record damping reduction factor eta = Sd(zeta) / Sd(5 %) per record set and period
    (Fig. 6.6), from the study's records, with the code rules' eta. ``cache``: the table's
    ``_records`` directory of spectrum-matched records, if any."""
    from ..analysis.spectra import response_spectrum
    from ..design import reduction_factor
    from .definition import load_study
    from .runner import build_records

    st, base = load_study(study_file)
    T = np.round(np.arange(0.5, 6.01, 0.25), 3) if periods is None else np.asarray(periods)
    recs = build_records(st, base, cache=cache)
    rows = []
    for s in dict.fromkeys(r.record_set for r in recs):
        rr = [r for r in recs if r.record_set == s]
        sd5 = np.array([response_spectrum(r.dt, r.ag, T, 0.05)["Sd"] for r in rr])
        for z in dampings:
            sdz = np.array([response_spectrum(r.dt, r.ag, T, z / 100.0)["Sd"] for r in rr])
            eta = np.mean(sdz / sd5, axis=0)
            for k, t in enumerate(T):
                rows.append({"record_set": s, "damping_pct": float(z), "period": float(t),
                             "records": len(rr), "eta_mean": float(eta[k]),
                             **{f"eta_{rule}": reduction_factor(z, rule)
                                for rule in ("ec8-1994", "ec8-2004", "asce7-16")}})
    return rows


def fig_eta(rows: list[dict[str, Any]], path: Path) -> None:
    from ..io.figures import WIDTH

    plt = _plt()
    sets = list(dict.fromkeys(r["record_set"] for r in rows))
    nr, nc = _grid(len(sets))
    fig, axs = plt.subplots(nr, nc, figsize=(WIDTH, (3.4 if nc == 1 else 3.0) * nr),
                            squeeze=False, sharey=True, layout="constrained")
    for ax, s in zip(axs.flat, sets, strict=False):
        for k, z in enumerate(dict.fromkeys(r["damping_pct"] for r in rows)):
            rz = [r for r in rows if r["record_set"] == s and r["damping_pct"] == z]
            ax.plot([r["period"] for r in rz], [r["eta_mean"] for r in rz], "-", color=f"C{k}",
                    label=f"{z:g} %: mean of the records")
            ax.axhline(rz[0]["eta_ec8-1994"], color=f"C{k}", ls="--", lw=0.8,
                       label=f"{z:g} %: EC8-1994 rule")
        ax.set_xlabel("period T [s]", fontsize=8)
        ax.set_ylabel("$\\eta$ = Sd($\\zeta$) / Sd(5 %) [-]", fontsize=8)
        ax.tick_params(labelsize=8)
        ax.set_title(f"{s}: {rz[0]['records']} records" if rz else s, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in list(axs.flat)[len(sets):]:
        ax.set_visible(False)
    h, lab = axs.flat[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="outside lower center", ncol=4, fontsize=6.5, frameon=False)
    fig.suptitle("Displacement reduction factor of the records against the code rule, by "
                 "damping ratio\n(Fig. 6.6)", fontsize=10)
    save_figure(fig, path)


# -------------------------------------------------------------------------------- report
def _model_line(table: str | Path, df: Any) -> str:
    """The engine(s) of the table and, from the dataset's manifest, the element engine's
    friction (the study's ``friction`` template, or the design's Coulomb mu)."""
    import json

    engines = ", ".join(dict.fromkeys(str(e) for e in df.engine))
    fr = None
    man = Path(table) / "_study.json"
    if man.is_file():
        fr = json.loads(man.read_text()).get("study", {}).get("friction")
    if fr is None:
        return f"Engine: {engines}; friction: Coulomb at the design's mu.\n"
    def value(k: str, v: Any) -> str:
        if isinstance(v, dict) and "design_pressure" in v:
            return f"{k} = {v['design_pressure']:g} x design static pad pressure"
        if isinstance(v, dict):
            return f"{k} = {v['design_mu']:g} x design mu"
        return f"{k} = {v}"

    law = ", ".join(value(k, v) for k, v in fr.items() if k != "law")
    return f"Engine: {engines}; friction: {fr['law']} ({law}).\n"


def write_study_report(table: str | Path, out: str | Path,
                       study_file: str | Path | None = None) -> list[Path]:
    """Write the figures and tables of the study ``table`` into ``out``; returns the files
    written. With ``study_file`` the records are reloaded for Fig. 6.6 (``eta_by_period.csv``)."""
    df_all = read_table(table)
    bad = (df_all.error.fillna("") != "") | ~np.isfinite(df_all.ratio.astype(float))
    df = df_all[~bad].copy()
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    if df.empty:
        from ..errors import InputError

        raise InputError(f"{table}: no successful analyses to report")
    prim_rule = "ec8-1994" if "ec8-1994" in set(df.rule) else str(df.rule.iloc[0])
    alphas = sorted(df.alpha.unique())
    prim_alpha = 3.0 if any(np.isclose(alphas, 3.0)) else float(alphas[len(alphas) // 2])
    t61 = table_6_1(df, prim_rule, prim_alpha)
    rules = by_rule(df)
    periods = by_period(df)
    for name, rows in (("table6_1", t61), ("by_rule", rules), ("by_period", periods)):
        p = outp / f"{name}.csv"
        _write_csv(p, rows)
        files.append(p)
    regs = []
    for rule in dict.fromkeys(df.rule):
        regs += ssd_regression(df, rule)
    p = outp / "ssd_regression.csv"
    _write_csv(p, regs)
    files.append(p)
    for rule in dict.fromkeys(df.rule):
        tag = f"{rule}_alpha{prim_alpha:g}"
        for fn, name, scf_ in ((fig_boxplots, "fig6_3_boxplot", False),
                               (fig_cov, "fig6_5_cov", False),
                               (fig_boxplots, "fig6_12_boxplot_scf", True),
                               (fig_cov, "fig6_13_cov_scf", True)):
            p = outp / f"{name}_{tag}.png"
            fn(df, rule, prim_alpha, p, scf_)
            files.append(p)
        p = outp / f"fig6_8_ssd_{tag}.png"
        fig_ssd(df, rule, prim_alpha, p)
        files.append(p)
        p = outp / f"fig6_11_scatter_{tag}.png"
        fig_scatter(df, rule, prim_alpha, p)
        files.append(p)
    corr = [{"rule": r, "alpha": prim_alpha, **correlation(df, r, prim_alpha)}
            for r in dict.fromkeys(df.rule)]
    eta_md = []
    if study_file is not None:
        eta = damping_reduction(study_file, cache=Path(table) / "_records"
                                if Path(table).is_dir() else None)
        p = outp / "eta_by_period.csv"
        _write_csv(p, eta)
        files.append(p)
        p = outp / "fig6_6_eta.png"
        fig_eta(eta, p)
        files.append(p)
        for s in dict.fromkeys(r["record_set"] for r in eta):
            for z in dict.fromkeys(r["damping_pct"] for r in eta):
                rz = [r for r in eta if r["record_set"] == s and r["damping_pct"] == z
                      and 1.5 <= r["period"] <= 5.0]
                eta_md.append({"record_set": s, "damping_pct": z,
                               "eta_mean_1.5-5s": float(np.mean([r["eta_mean"] for r in rz])),
                               "eta_ec8-1994": rz[0]["eta_ec8-1994"],
                               "eta_ec8-2004": rz[0]["eta_ec8-2004"],
                               "eta_asce7-16": rz[0]["eta_asce7-16"]})
    t61_md = [{k: r[k] for k in ("record_set", "records", "analyses", "median", "seed_median",
                                  "median_scf", "seed_median_scf", "cov", "seed_cov", "cov_scf",
                                  "seed_cov_scf", "cov_mean_per_period",
                                  "cov_scf_mean_per_period", "median_scf_alt", "cov_scf_alt")}
              for r in t61]
    md = [
        f"# Study report: {df.study.iloc[0]}\n",
        f"{len(df_all)} analyses in the table, {int(bad.sum())} left out (error or non-finite "
        f"ratio). Ratio = peak NLTHA displacement / design displacement; COV = std (ddof 1) / "
        f"mean, pooled over periods unless 'per period'.\n",
        _model_line(table, df),
        f"## Table 6.1 ({prim_rule}, alpha = {prim_alpha:g})\n",
        _md_table(t61_md),
        "\n_scf_: the design module's SCF (docs/design.md); _scf_alt_ (EC8-1994 only, a "
        "diagnostic): Eq. 6.3-6.5 as printed with SS_d read as A_2/A_1; in the by-rule table, "
        "_scf_rect_ (a diagnostic): the design module's SCF with SS_d read as A_1 / (T_n "
        "Sd(T_n)) (0.5 for a linear spectrum).\n",
        "\n## Correlation of analysis and design displacement (Fig. 6.11, all sets and periods;"
        " seed 0.58 w/o SCF, 0.75 w/ SCF)\n",
        _md_table(corr),
        *(["\n## Record damping reduction factors (Fig. 6.6), mean over T = 1.5-5 s\n",
           _md_table(eta_md)] if eta_md else []),
        "\n## By reduction rule (all alphas and periods)\n",
        _md_table(rules),
        "\n## SS_d regression ln(ratio) = p1 SS_d + p2 (all sets pooled)\n",
        _md_table(regs),
        "\n## Figures\n",
        "\n".join(f"- {f.name}" for f in files if f.suffix == ".png"),
        "\n\nPer-period statistics: by_period.csv.\n",
    ]
    from ..io import atomic_write

    p = outp / "report.md"
    with atomic_write(p) as fh:
        fh.write("\n".join(md))
    files.append(p)
    return files


#: The former name (``vfs study report`` imports it); new code calls :func:`write_study_report`.
write_report = write_study_report
