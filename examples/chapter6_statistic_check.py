"""Statistic check of the Chapter 6 gap (issue 20, docs/study.md): which definition of Table 6.1's
"COV" the seed's text allows, what each gives on our records, and the NL/EL decomposition.

    python examples/chapter6_statistic_check.py out/chapter6-batch.parquet \
        --study studies/chapter6-batch.json --out out/statistic-check

TABLE is a Chapter 6 study table (all alphas; `vfs study run studies/chapter6-batch.json`).
Writes to OUT: seed_text_feasibility.csv (per definition and seed column: the interval the
text's per-period ranges allow, and whether the printed value is in it), definition_fit.csv
(per definition: allowed for all four columns?, value w/o and w/ SCF on the crustal
spectrum-matched set with a 90 % record bootstrap interval, the seed's, fits?),
candidates.csv (every definition on every record set), nl_el.csv (ratio = eta_record/eta_code x
NLTHA/equivalent-linear, per set and rule, alpha = 3) and fig_statistic_check.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bearing_model.study.definition import SEED_TABLE_6_1
from bearing_model.study.report import write_rows_csv
from bearing_model.study.runner import read_table
from bearing_model.study.statistics import (
    candidate_values,
    decomposition_summary,
    definition_fit,
    fig_definition_fit,
    nl_el_decomposition,
    record_sd_zeta,
    seed_feasibility,
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table")
    ap.add_argument("--study", required=True, help="the table's study file (for Sd(T, zeta))")
    ap.add_argument("--out", default="out/statistic-check")
    ap.add_argument("--set", default="Crustal (FEMA P695 far-field, spectrum-matched)")
    ap.add_argument("--rule", default="ec8-1994")
    ap.add_argument("--alpha", type=float, default=3.0)
    ap.add_argument("--bootstrap", type=int, default=400)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    df = read_table(a.table)
    df = df[(df.error.fillna("") == "") & np.isfinite(df.ratio.astype(float))]

    feas = seed_feasibility()
    write_rows_csv(out / "seed_text_feasibility.csv", feas)

    cand = []
    for s in dict.fromkeys(df.record_set):
        for unit in ("component", "pair"):
            cand.append({"record_set": s, "unit": unit,
                         **candidate_values(df, s, a.rule, a.alpha, unit)})
    write_rows_csv(out / "candidates.csv", cand)

    fit = definition_fit(df, feas, a.set, a.rule, a.alpha, SEED_TABLE_6_1["Crustal"],
                         n_boot=a.bootstrap)
    write_rows_csv(out / "definition_fit.csv", fit)
    fig_definition_fit(fit, out / "fig_statistic_check.png",
                       f"{a.set}, {a.rule}, alpha = {a.alpha:g}")

    cache = Path(a.table) / "_records" if Path(a.table).is_dir() else None
    d3 = df[np.isclose(df.alpha, a.alpha)]
    sdz = record_sd_zeta(a.study, [a.alpha], sorted(d3.period.unique()), cache)
    dec = nl_el_decomposition(d3, sdz)
    nl = []
    for (s, rule), g in dec.groupby(["record_set", "rule"], sort=False):
        nl.append({"record_set": s, "rule": rule, "alpha": a.alpha,
                   **decomposition_summary(g)})
    write_rows_csv(out / "nl_el.csv", nl)

    print("definitions the seed's text allows for all four columns, and their value on "
          f"{a.set} (seed 0.13 / 0.10):")
    for r in fit:
        print(f"  {r['unit']:9} {r['kind']:8} {r['aggregation']:19} "
              f"text {'ok ' if r['text_allows_all_four'] else 'NO '} "
              f"{r['value']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]  w/ SCF {r['value_scf']:.3f} "
              f"[{r['lo_scf']:.3f}, {r['hi_scf']:.3f}]  fits: {r['fits']}")
    print("NL/EL decomposition (COV of eta_record/eta_code, of NLTHA/EL, of the ratio):")
    for r in nl:
        print(f"  {r['record_set'][:48]:48} {r['rule']:9} {r['cov_eta_factor']:.3f} "
              f"{r['cov_nl_el']:.3f} {r['cov_ratio']:.3f}  corr_ln {r['corr_ln']:+.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
