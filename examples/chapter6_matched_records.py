"""The spectrum-matched crustal set of the Chapter 6 study (docs/study.md): how well the 44
REQPY-matched FEMA P695 far-field components follow the target, how matching changes their
duration, and the Table 6.1 statistics split by duration and the median SS_d.

    python examples/chapter6_matched_records.py out/chapter6-batch.parquet \
        --study studies/chapter6-batch.json

Writes OUT/matched_records.csv (per component: D5-95 before/after matching, RMS log error of
the 5 % Sa to the target over 1-6 s) and prints the summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bearing_model.study.definition import load_study
from bearing_model.study.record_check import matched_set_summary
from bearing_model.study.report import write_rows_csv
from bearing_model.study.runner import read_table
from bearing_model.study.statistics import dispersion

RAW = "Crustal (FEMA P695 far-field)"
MATCHED = "Crustal (FEMA P695 far-field, spectrum-matched)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table")
    ap.add_argument("--study", required=True)
    ap.add_argument("--out", default="out/matched-records")
    a = ap.parse_args(argv)
    st, base = load_study(a.study)
    cache = Path(a.table) / "_records"
    rows = matched_set_summary(st, base, cache if cache.is_dir() else None, RAW, MATCHED)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_rows_csv(out / "matched_records.csv", rows)
    d_raw = np.array([r["d595_raw_s"] for r in rows])
    d_m = np.array([r["d595_matched_s"] for r in rows])
    err = np.array([r["rms_log_error"] for r in rows])
    print(f"D5-95 median {np.median(d_raw):.1f} s -> {np.median(d_m):.1f} s matched "
          f"(ratio {np.min(d_m / d_raw):.2f}-{np.max(d_m / d_raw):.2f})")
    print(f"RMS log error over 1-6 s: median {np.median(err):.3f}, {np.sum(err < 0.1)} of "
          f"{err.size} below 0.1; worst: " + ", ".join(
              f"{r['record']} {r['rms_log_error']:.2f}"
              for r in sorted(rows, key=lambda r: -r["rms_log_error"])[:5]))
    df = read_table(a.table)
    d = df[(df.record_set == MATCHED) & (df.rule == "ec8-1994") & np.isclose(df.alpha, 3.0)
           & (df.error.fillna("") == "")]
    dur = {r["record"]: r["d595_matched_s"] for r in rows}
    long_ = d.record.map(dur) >= np.median(d_m)
    for name, g in (("longer half", d[long_]), ("shorter half", d[~long_])):
        print(f"{name} (D5-95 {'>=' if name[0] == 'l' else '<'} {np.median(d_m):.1f} s): "
              f"COV {dispersion(g.ratio.values, 'cov'):.3f}, median {np.median(g.ratio):.3f}")
    print(f"SS_d (EC8-1994, alpha 3): median {np.median(d.SS_d):.3f}, 5-95 % "
          f"{np.percentile(d.SS_d, 5):.3f}-{np.percentile(d.SS_d, 95):.3f}; SCF 5-95 % "
          f"{np.percentile(d.SCF, 5):.3f}-{np.percentile(d.SCF, 95):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
