"""Record check of the Chapter 6 gap (issue 20, docs/study.md): the seed's selection rule
(Sec. 6.3.1) on the public pool FEMA P695 far-field + near-field no-pulse, scaled only, and the
Table 6.1 COV against the selection size N.

    python examples/chapter6_record_check.py --out out/record-check

Rule: unscaled PGA >= 0.05 g, R_JB 5-100 km, each component scaled (0.2-5) to the least SRSS log
error over 1-6 s to the study's target (studies/chapter6-model-check.json, the approximate
Seattle Site C MCE_R spectrum), best first. Writes OUT/pool.csv (every candidate: screen,
scale factor, log error, rank), OUT/cov_against_n.csv, OUT/fig_record_check_cov_n.png and
OUT/pool_table.parquet (the analyses). ``--matched TABLE`` adds the spectrum-matched set's COV
from a study table (e.g. out/chapter6-batch.parquet) to the figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bearing_model.study.definition import load_study
from bearing_model.study.record_check import (
    analyse,
    candidate_pool,
    cov_against_n,
    fig_cov_against_n,
    rank,
    screen,
)
from bearing_model.study.report import write_rows_csv

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies" / "chapter6-model-check.json"))
    ap.add_argument("--out", default="out/record-check")
    ap.add_argument("--matched", default=None, help="a study table with the matched set")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    st, _ = load_study(a.study)
    target = st["record_sets"][0]["scale_to"]
    pool = candidate_pool()
    why = [screen(c) for c in pool]
    kept = [c for c, w in zip(pool, why, strict=True) if not w]
    ranking = rank(kept, target)
    by_name = {r["name"]: r for r in ranking}
    rows = []
    for c, w in zip(pool, why, strict=True):
        r = by_name.get(c.name, {})
        rows.append({"name": c.name, "set": c.record_set, "rsn": c.rsn, "event": c.event,
                     "station": c.station, "component": c.component, "rjb_km": c.rjb_km,
                     "pga_g": c.pga_g, "screened_out": w, "rank": r.get("rank", ""),
                     "scale_factor": r.get("scale_factor", float("nan")),
                     "clipped": r.get("clipped", ""),
                     "log_error": r.get("log_error", float("nan")),
                     "rms_log_error": r.get("rms_log_error", float("nan"))})
    write_rows_csv(out / "pool.csv", rows)
    table = analyse(st, kept, ranking)
    table.to_parquet(out / "pool_table.parquet", index=False)
    ns = sorted({*range(5, len(kept) + 1, 5), len(kept)})
    res = []
    for rule in st["rules"]:
        res += cov_against_n(table, rule, st["primary"]["alpha"], ns)
    write_rows_csv(out / "cov_against_n.csv", res)
    matched = None
    if a.matched:
        from bearing_model.study.runner import read_table
        from bearing_model.study.statistics import dispersion

        m = read_table(a.matched)
        m = m[m.record_set.str.contains("matched") & (m.rule == "ec8-1994")
              & np.isclose(m.alpha, 3.0) & np.isfinite(m.ratio)]
        matched = (dispersion(m.ratio.values, "cov"), dispersion(m.ratio_scf.values, "cov"))
    fig_cov_against_n([r for r in res if r["rule"] == "ec8-1994"],
                      out / "fig_record_check_cov_n.png", matched)
    print(f"pool {len(pool)} components, {len(kept)} pass the screen "
          f"({len(pool) - len(kept)} out: R_JB or PGA)")
    rms = np.array([r["rms_log_error"] for r in ranking])
    print(f"RMS log error over {target['period_range'][0]:g}-{target['period_range'][1]:g} s: "
          f"{rms.min():.2f}-{rms.max():.2f} (median {np.median(rms):.2f}); "
          f"{sum(r['clipped'] for r in ranking)} scale factors at a bound")
    print(f"{'rule':9} {'N':>3} {'maxerr':>6} {'median':>6} {'COV':>6} {'COVscf':>6} "
          f"{'COV/T':>6} {'rand5-95':>12}")
    for r in res:
        print(f"{r['rule']:9} {r['N']:3d} {r['max_log_error']:6.3f} {r['median']:6.3f} "
              f"{r['cov']:6.3f} {r['cov_scf']:6.3f} {r['cov_mean_per_period']:6.3f} "
              f"{r['random_cov_p5']:5.3f}-{r['random_cov_p95']:5.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
