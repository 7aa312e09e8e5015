"""Chapter 6 with velocity-dependent friction on the VFS element (issue 20 item 4, docs/study.md).

    python examples/chapter6_velocity_friction.py \
        out/chapter6-batch.parquet out/chapter6-element.parquet \
        out/chapter6-element-mokha.parquet --study studies/chapter6-element-mokha.json

TABLES: study tables (``vfs study run``) of the same grid and records under different models;
the first is the reference of the paired comparisons. Writes to ``--out``:

- ``table6_1_by_model.csv``: Table 6.1 (``--rule``, ``--alpha``) per model and record set:
  median and COV of the ratio without and with SCF, the mean of the per-period COVs, sd(log10),
  the SCF's relative change of the COV, and paired against the reference (the same record and
  design): the median, 5-95 % and largest distance from 1 of the peak ratio, the correlation
  of its distance from 1 with the reference's peak / R, and 90 % record-bootstrap intervals of
  the COV differences;
- ``by_period_by_model.csv``: median and COV per period;
- ``effective_mu.csv`` and ``factor_sweep.csv`` (with ``--study``: the velocity-law study, its
  records from ``--records-cache``): every analysis of the primary case on ``--set`` with
  Coulomb friction and with the study's law, its design-mu factors multiplied by each of
  ``--factors``: the ratios, the slip-weighted mean friction over the response,
  ``mu_eff = sum(mu |du|) / sum(|du|)``, over the design mu, the peak sliding speed, the static
  pad pressure and (a heating law, ``ptv``) the peak surface temperature; and per factor the
  median and COV, the median peak against the Coulomb analysis and the median and 95th
  percentile of the peak temperature; ``by_period_temperature.csv``: the same per period, with
  the median pad pressure and the rank correlations of the temperature and the peak change
  with the pad pressure;
- ``velocity_friction.png``: COV and median per period per model, and the paired peak ratio.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from bearing_model.errors import VFSError
from bearing_model.study.report import write_rows_csv
from bearing_model.study.runner import read_table
from bearing_model.study.statistics import bootstrap_interval, dispersion

MATCHED = "Crustal (FEMA P695 far-field, spectrum-matched)"
KEY = ["record_index", "design_index"]


def _label(path: Path) -> str:
    man = json.loads((path / "_study.json").read_text())["study"]
    fr = man.get("friction")
    law = fr["law"] if fr else "coulomb"
    return f"{man['name']} ({man['engine']}, {law})"


def _case(df: Any, rule: str, alpha: float) -> Any:
    ok = (df.rule == rule) & np.isclose(df.alpha, alpha) & (df.error.fillna("") == "")
    return df[ok]


def _cov_diff(col: str) -> Any:
    def stat(m: Any) -> float:
        return dispersion(m[f"{col}_b"].values, "cov") - dispersion(m[f"{col}_a"].values, "cov")
    return stat


def compare(tables: list[Path], rule: str, alpha: float, n_boot: int) -> tuple[list, list]:
    """(Table 6.1 rows, per-period rows) of every table, paired against the first."""
    dfs = [_case(read_table(t), rule, alpha) for t in tables]
    rows, per = [], []
    ref = dfs[0]
    for t, df in zip(tables, dfs, strict=True):
        for s, d in df.groupby("record_set", sort=False):
            cov, cov_s = dispersion(d.ratio.values, "cov"), dispersion(d.ratio_scf.values, "cov")
            ppc = [dispersion(g.ratio.values, "cov") for _, g in d.groupby("period")]
            row: dict[str, Any] = {
                "model": _label(t), "record_set": s, "analyses": len(d),
                "median": float(np.median(d.ratio)), "median_scf": float(np.median(d.ratio_scf)),
                "cov": cov, "cov_scf": cov_s, "scf_cov_change": cov_s / cov - 1.0,
                "cov_mean_per_period": float(np.mean(ppc)),
                "sd_log10": dispersion(d.ratio.values, "sd_log10"),
                "sd_log10_scf": dispersion(d.ratio_scf.values, "sd_log10"),
            }
            r0 = ref[ref.record_set == s]
            m = r0[[*KEY, "record", "ratio", "ratio_scf", "peak_displacement", "R"]].merge(
                d[[*KEY, "ratio", "ratio_scf", "peak_displacement"]], on=KEY,
                suffixes=("_a", "_b"))
            q = m.peak_displacement_b / m.peak_displacement_a
            u_r = m.peak_displacement_a / m.R  # the reference's peak over R
            dq = np.abs(q - 1.0)
            row.update(paired=len(m), peak_ratio_median=float(np.median(q)),
                       peak_ratio_p05=float(np.percentile(q, 5)),
                       peak_ratio_p95=float(np.percentile(q, 95)),
                       peak_ratio_max_dev=float(np.max(np.abs(q - 1.0))),
                       peak_over_R_median=float(np.median(u_r)),
                       peak_over_R_p95=float(np.percentile(u_r, 95)),
                       corr_peak_change_peak_over_R=(float(np.corrcoef(dq, u_r)[0, 1])
                                                     if np.std(dq) > 0 else math.nan))
            for col in ("ratio", "ratio_scf"):
                lo, hi = bootstrap_interval(m, _cov_diff(col), n=n_boot)
                row[f"cov{'_scf' if col == 'ratio_scf' else ''}_diff"] = _cov_diff(col)(m)
                row[f"cov{'_scf' if col == 'ratio_scf' else ''}_diff_lo"] = lo
                row[f"cov{'_scf' if col == 'ratio_scf' else ''}_diff_hi"] = hi
            rows.append(row)
            for T, g in d.groupby("period"):
                per.append({"model": _label(t), "record_set": s, "period": float(T),
                            "median": float(np.median(g.ratio)),
                            "cov": dispersion(g.ratio.values, "cov"),
                            "cov_scf": dispersion(g.ratio_scf.values, "cov")})
    return rows, per


def _scaled(template: dict[str, Any] | None, factor: float) -> dict[str, Any] | None:
    """The study's friction template with every ``{"design_mu": k}`` multiplied by ``factor``
    (None: the design's Coulomb friction); ``{"design_pressure": k}`` is kept."""
    if template is None:
        return None
    return {k: ({"design_mu": v["design_mu"] * factor}
                if isinstance(v, dict) and "design_mu" in v else v)
            for k, v in template.items()}


def effective_mu(study_file: str, cache: Path | None, record_set: str, rule: str,
                 alpha: float, factors: list[float]) -> list[dict[str, Any]]:
    """Every analysis of the primary case on ``record_set``, with Coulomb friction (``factor``
    NaN) and with the study's law with its design-mu factors multiplied by each of ``factors``
    (``run_analysis`` with histories, the compiled driver): the ratios and the slip-weighted
    mean friction over the response, ``mu_eff = sum(mu |du|) / sum(|du|)``, over the design mu."""
    from bearing_model import BearingSpec
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import GroundMotion
    from bearing_model.design import design_fps, scf, shape_factor
    from bearing_model.study.definition import load_study, static_pad_pressure, with_friction
    from bearing_model.study.runner import build_records, record_spectrum

    st, base = load_study(study_file)
    st = {**st, "record_sets": [r for r in st["record_sets"] if r["name"] == record_set]}
    W, nb = st["structure"]["weight"], st["structure"]["n_bearings"]
    cases = [(math.nan, None)] + [(f, _scaled(st.get("friction"), f)) for f in factors]
    out = []
    for rec in build_records(st, base, cache=cache):
        spec = record_spectrum(rec, st["spectrum_periods"])
        gm = GroundMotion(dt=rec.dt, ag_x=rec.ag)
        for T in st["periods"]:
            try:
                d = design_fps(T, alpha, spectrum=spec, rule=rule, weight=W / nb)
            except VFSError:  # the design errors of the table (R below the outer radius)
                continue
            c = scf(shape_factor(spec, T), alpha, rule)
            for f, tpl in cases:
                bd = with_friction(d.to_bearing_dict("mu-eff"), tpl, W / nb)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = run_analysis(BearingSpec.from_dict(bd), gm, W, n_bearings=nb,
                                       vertical=False, bidirectional=False,
                                       on_failure="accept", tol=st["analysis"]["tol"])
                h = res.history
                du = np.abs(np.diff(h["ux"]))
                mu_mid = 0.5 * (h["mu"][1:] + h["mu"][:-1])
                peak = float(res.edp["peak_displacement"])
                out.append({"record": rec.name, "period": T, "factor": f, "mu_design": d.mu,
                            "mu_eff_over_design": float(np.sum(mu_mid * du) / np.sum(du) / d.mu),
                            "peak_speed": float(np.max(np.abs(np.gradient(h["ux"], rec.dt)))),
                            "peak_displacement": peak, "ratio": peak / d.Delta_d,
                            "ratio_scf": peak / (d.Delta_d * c),
                            "pad_pressure": static_pad_pressure(bd, W / nb),
                            "peak_temperature": float(res.edp.get("peak_temperature",
                                                                  math.nan)),
                            "driver": res.stats.get("driver", "")})
    return out


def _temperatures(g: Any) -> dict[str, float]:
    """Median and 95th percentile of the peak surface temperature [degC] (``peak_temperature``
    of ``run_analysis``; NaN without a heating law)."""
    t = g.peak_temperature.dropna() if "peak_temperature" in g else []
    if len(t) == 0:
        return {"peak_temperature_median": math.nan, "peak_temperature_p95": math.nan}
    return {"peak_temperature_median": float(np.median(t)),
            "peak_temperature_p95": float(np.percentile(t, 95))}


def sweep_summary(eff: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per factor (NaN: Coulomb): median and COV of the ratios, the median peak against the
    Coulomb analysis of the same record and design, and the median mu_eff / design mu."""
    import pandas as pd

    df = pd.DataFrame(eff)
    coul = df[df.factor.isna()].set_index(["record", "period"]).peak_displacement
    rows = []
    for f, g in df.groupby(df.factor.fillna(0.0), sort=True):
        q = g.set_index(["record", "period"]).peak_displacement / coul
        rows.append({"factor": f if f > 0 else math.nan, "analyses": len(g),
                     "median": float(np.median(g.ratio)), "cov": dispersion(g.ratio, "cov"),
                     "median_scf": float(np.median(g.ratio_scf)),
                     "cov_scf": dispersion(g.ratio_scf, "cov"),
                     "peak_vs_coulomb_median": float(np.median(q)),
                     "mu_eff_over_design_median": float(np.median(g.mu_eff_over_design)),
                     "mu_eff_over_design_p05": float(np.percentile(g.mu_eff_over_design, 5)),
                     "mu_eff_over_design_p95": float(np.percentile(g.mu_eff_over_design, 95)),
                     "peak_speed_median": float(np.median(g.peak_speed)),
                     **_temperatures(g)})
    return rows


def by_period(eff: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per factor and period: the medians of the static pad pressure [Pa], the peak surface
    temperature [degC] (and its 95th percentile), the ratio and the peak against the Coulomb
    analysis; and per factor (period NaN) the rank correlations of the peak temperature and of
    that peak change with the pad pressure."""
    import pandas as pd

    df = pd.DataFrame(eff)
    coul = df[df.factor.isna()].set_index(["record", "period"]).peak_displacement
    df = df.join(coul.rename("peak_coulomb"), on=["record", "period"])
    df["peak_vs_coulomb"] = df.peak_displacement / df.peak_coulomb
    rows = []
    for f, g in df[df.factor.notna()].groupby("factor", sort=True):
        for T, h in g.groupby("period"):
            rows.append({"factor": f, "period": float(T), "analyses": len(h),
                         "pad_pressure_median": float(np.median(h.pad_pressure)),
                         **_temperatures(h), "median": float(np.median(h.ratio)),
                         "peak_vs_coulomb_median": float(np.median(h.peak_vs_coulomb)),
                         "spearman_temperature_pressure": math.nan,
                         "spearman_peak_change_pressure": math.nan})
        rank = g[["pad_pressure", "peak_temperature", "peak_vs_coulomb"]].corr("spearman")
        rows.append({"factor": f, "period": math.nan, "analyses": len(g),
                     "pad_pressure_median": float(np.median(g.pad_pressure)), **_temperatures(g),
                     "median": float(np.median(g.ratio)),
                     "peak_vs_coulomb_median": float(np.median(g.peak_vs_coulomb)),
                     "spearman_temperature_pressure":
                         float(rank.loc["peak_temperature", "pad_pressure"]),
                     "spearman_peak_change_pressure":
                         float(rank.loc["peak_vs_coulomb", "pad_pressure"])})
    return rows


def figure(per: list[dict[str, Any]], record_set: str, path: Path, title: str) -> None:
    from bearing_model.io.figures import pyplot

    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.8))
    models = list(dict.fromkeys(r["model"] for r in per))
    for k, model in enumerate(models):
        rr = [r for r in per if r["model"] == model and r["record_set"] == record_set]
        T = [r["period"] for r in rr]
        col = f"C{k}"
        axs[0].plot(T, [r["cov"] for r in rr], "o-", color=col, ms=4, label=model)
        axs[0].plot(T, [r["cov_scf"] for r in rr], "s--", color=col, ms=3, alpha=0.7)
        axs[1].plot(T, [r["median"] for r in rr], "o-", color=col, ms=4)
    axs[0].axhline(0.13, color="k", lw=0.8, ls=":", label="seed, Table 6.1 (crustal)")
    axs[1].axhline(0.93, color="k", lw=0.8, ls=":")
    axs[0].plot([], [], "k--", label="dashed: with SCF")
    axs[0].set(xlabel="T [s]", ylabel="COV of peak / Delta_d", title="COV per period")
    axs[1].set(xlabel="T [s]", ylabel="median of peak / Delta_d", title="median per period")
    fig.legend(*axs[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=8,
               frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.17, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tables", nargs="+", type=Path)
    ap.add_argument("--study", help="the velocity-law study file (for effective_mu.csv)")
    ap.add_argument("--records-cache", type=Path,
                    help="REQPY cache (default: the last table's _records)")
    ap.add_argument("--set", default=MATCHED)
    ap.add_argument("--rule", default="ec8-1994")
    ap.add_argument("--alpha", type=float, default=3.0)
    ap.add_argument("--bootstrap", type=int, default=1000)
    ap.add_argument("--factors", type=float, nargs="+", default=[1.0],
                    help="multipliers of the study's design-mu factors (effective_mu.csv)")
    ap.add_argument("--out", type=Path, default=Path("out/velocity-friction"))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    rows, per = compare(a.tables, a.rule, a.alpha, a.bootstrap)
    write_rows_csv(a.out / "table6_1_by_model.csv", rows)
    write_rows_csv(a.out / "by_period_by_model.csv", per)
    figure(per, a.set, a.out / "velocity_friction.png",
           f"{a.set}: {a.rule}, alpha = {a.alpha:g}")
    for r in rows:
        print(f"{r['model']:<48} {r['record_set'][:40]:<40} median {r['median']:.3f} / "
              f"{r['median_scf']:.3f}  COV {r['cov']:.3f} / {r['cov_scf']:.3f} "
              f"(SCF {100 * r['scf_cov_change']:+.0f} %)  peak vs ref {r['peak_ratio_median']:.4f}"
              f" [{r['peak_ratio_p05']:.3f}, {r['peak_ratio_p95']:.3f}] (max |q - 1| "
              f"{r['peak_ratio_max_dev']:.1e})  dCOV {r['cov_diff']:+.3f}"
              f" [{r['cov_diff_lo']:+.3f}, {r['cov_diff_hi']:+.3f}]")
    if a.study:
        cache = a.records_cache or a.tables[-1] / "_records"
        eff = effective_mu(a.study, cache if cache.is_dir() else None, a.set, a.rule, a.alpha,
                           a.factors)
        write_rows_csv(a.out / "effective_mu.csv", eff)
        summ = sweep_summary(eff)
        write_rows_csv(a.out / "factor_sweep.csv", summ)
        write_rows_csv(a.out / "by_period_temperature.csv", by_period(eff))
        print(f"drivers: {sorted({e['driver'] for e in eff})}")
        for r in summ:
            print(f"factor {r['factor']:<5.4g} ({r['analyses']}): median {r['median']:.3f} / "
                  f"{r['median_scf']:.3f}, COV {r['cov']:.3f} / {r['cov_scf']:.3f}, peak vs "
                  f"Coulomb {r['peak_vs_coulomb_median']:.4f}, mu_eff / mu "
                  f"{r['mu_eff_over_design_median']:.4f} ({r['mu_eff_over_design_p05']:.3f}-"
                  f"{r['mu_eff_over_design_p95']:.3f}), peak speed {r['peak_speed_median']:.2f}"
                  f" m/s, peak temperature {r['peak_temperature_median']:.1f} degC"
                  f" (95 %: {r['peak_temperature_p95']:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
