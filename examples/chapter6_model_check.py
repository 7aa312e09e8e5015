"""Model check of the Chapter 6 gap (issue 20, docs/study.md): the alpha = 3 grid of the 44
spectrum-matched crustal components through our three engines and OpenSees' singleFPBearing with
two initial stiffnesses (activation displacement 1e-5 m and 1e-3 m), without and with 2 %
Rayleigh damping; the COVs side by side.

    python examples/chapter6_model_check.py --out out/model-check \
        --records-cache out/chapter6-batch.parquet/_records

Writes OUT/model_check_summary.csv (per rule and model: median, COV pooled and per-period mean,
sd(ln), with SCF, peak differences to the batch engine), OUT/model_check_by_period.csv and
OUT/fig_model_check_cov.png; OUT/parts holds one table per record (a rerun resumes). Without a
records cache the 44 REQPY matchings run first (~3-6 min on 2 processes).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bearing_model.study.model_check import (
    VARIANTS,
    by_period,
    fig_cov_by_period,
    run_model_check,
    summarise,
)
from bearing_model.study.report import write_rows_csv

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies" / "chapter6-model-check.json"))
    ap.add_argument("--out", default="out/model-check")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--records-cache", default=None,
                    help="directory of spectrum-matched records (a study table's _records)")
    ap.add_argument("--skip", nargs="*", default=[], help="variants to leave out")
    a = ap.parse_args(argv)
    variants = [v for v in VARIANTS if v.name not in a.skip]
    out = Path(a.out)
    df = run_model_check(a.study, out, workers=a.workers, records_cache=a.records_cache,
                         variants=variants)
    names = [v.name for v in variants]
    rows = summarise(df, names, reference=names[0])
    write_rows_csv(out / "model_check_summary.csv", rows)
    per = by_period(df, names, "ec8-1994")
    write_rows_csv(out / "model_check_by_period.csv", per)
    fig_cov_by_period(per, names, out / "fig_model_check_cov.png")
    print(f"{'rule':9} {'variant':28} {'n':>5} {'median':>7} {'COV':>6} {'COV/T':>6} "
          f"{'sd_ln':>6} {'COVscf':>6} {'dpeak50':>8} {'dpeak95':>8}")
    for r in rows:
        print(f"{r['rule']:9} {r['variant']:28} {r['analyses']:5d} {r['median']:7.3f} "
              f"{r['cov']:6.3f} {r['cov_mean_per_period']:6.3f} {r['sd_ln']:6.3f} "
              f"{r['cov_scf']:6.3f} {r['rel_diff_median']:8.2e} {r['rel_diff_p95']:8.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
