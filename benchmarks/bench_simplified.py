"""The study's simplified-method check: the per-design loop against the batch, side by side.

    .venv/bin/python benchmarks/bench_simplified.py [--records 2] [--repeat 3] [--json OUT]

The designs of the Chapter 6 grid as ``studies/chapter6-element.json`` runs them (T = 1.5-5 s x
alpha = 2-4 x three reduction rules = 120 FPS designs a record, each designed on its record's 5 %
spectrum) on FEMA P695 far-field records 1..N, both components, scaled to the study's target
(seeded synthetic records if the optional package is missing). The check as the study runner
runs it (``scf_mode`` off, from 0.8 Delta_d): ``simplified_method`` design by design (the anchor,
the runner before issue 31 item 3) against ``simplified_method_batch`` over each chunk of 40
designs (one rule), interleaved, best of ``--repeat`` runs each. Prints ms per design (wall and
CPU), the ratio per-design / batch, whether the two agree (D and T_eff bit for bit, NaN in the
same places), and, for scale, the element engine's analyses of the same chunks without the
check (``run_chunk``, ``verify_simplified`` off). The machine's cores may be shared: the 1-minute
load average before and after is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bearing_model.design import (  # noqa: E402
    design_fps,
    simplified_method,
    simplified_method_batch,
)
from bearing_model.errors import VFSError  # noqa: E402
from bearing_model.study import build_records, normalise_study, plan_chunks  # noqa: E402
from bearing_model.study.definition import design_grid  # noqa: E402
from bearing_model.study.runner import record_spectrum, run_chunk  # noqa: E402
from benchmarks.bench_study import record_set  # noqa: E402


def study(n_records: int) -> dict[str, Any]:
    rs = record_set(n_records)
    return normalise_study({
        "name": "bench-simplified", "record_sets": [rs], "engine": "element",
        "periods": {"start": 1.5, "stop": 5.0, "step": 0.5},
        "alphas": {"start": 2.0, "stop": 4.0, "step": 0.5},
        "rules": ["ec8-1994", "ec8-2004", "asce7-16"], "chunk_size": 40,
        "spectrum_periods": {"start": 0.02, "stop": 8.0, "step": 0.02},
        "verify_simplified": False})


def chunks(st: dict[str, Any]) -> list[tuple[Any, str, list[Any]]]:
    """(spectrum, rule, designs) of every chunk (the grid's chunks hold one rule each)."""
    grid = design_grid(st)
    out = []
    for rec in build_records(st, ROOT):
        spec = record_spectrum(rec, st["spectrum_periods"])
        for c in plan_chunks(st, [rec]):
            rules = {grid[i][0] for i in range(c.start, c.stop)}
            assert len(rules) == 1
            ds = []
            for i in range(c.start, c.stop):
                rule, alpha, T = grid[i]
                try:
                    ds.append(design_fps(T, alpha, spectrum=spec, rule=rule,
                                         weight=st["structure"]["weight"]))
                except VFSError:
                    pass  # a design error: no check in the study either
            out.append((spec, rules.pop(), ds))
    return out


def per_design(work: list[tuple[Any, str, list[Any]]]) -> tuple[float, float, list[Any]]:
    """(wall s, CPU s, [(D, T_eff) or None per design]) of the per-design loop."""
    res: list[Any] = []
    t, c = time.perf_counter(), time.process_time()
    for spec, rule, ds in work:
        for d in ds:
            try:
                s = simplified_method(d.bearing(), spec, rule, "off", d_start=0.8 * d.Delta_d)
                res.append((s["D"], s["T_eff"]))
            except VFSError:
                res.append(None)
    return time.perf_counter() - t, time.process_time() - c, res


def batch(work: list[tuple[Any, str, list[Any]]]) -> tuple[float, float, list[Any]]:
    res: list[Any] = []
    t, c = time.perf_counter(), time.process_time()
    for spec, rule, ds in work:
        s = simplified_method_batch([d.bearing() for d in ds], spectrum=spec, rule=rule,
                                    scf_mode="off", d_start=[0.8 * d.Delta_d for d in ds])
        res += [None if e else (s["D"][k], s["T_eff"][k]) for k, e in enumerate(s["error"])]
    return time.perf_counter() - t, time.process_time() - c, res


def analyses(st: dict[str, Any]) -> tuple[float, float, int]:
    """(wall s, CPU s, designs) of the element engine's chunks without the check."""
    recs = build_records(st, ROOT)
    specs = {r.index: record_spectrum(r, st["spectrum_periods"]) for r in recs}
    t, c, n = time.perf_counter(), time.process_time(), 0
    for ch in plan_chunks(st, recs):
        n += len(run_chunk(st, recs[ch.record_index], specs[ch.record_index], ch)["error"])
    return time.perf_counter() - t, time.process_time() - c, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--records", type=int, default=2, help="FEMA P695 pairs (2 components each)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    st = study(a.records)
    work = chunks(st)
    n = sum(len(ds) for _, _, ds in work)
    runs: dict[str, list[tuple[float, float]]] = {"per_design": [], "batch": []}
    ref = got = None
    for _ in range(a.repeat):  # interleaved: the load of a shared machine moves
        w, c, ref = per_design(work)
        runs["per_design"].append((w, c))
        w, c, got = batch(work)
        runs["batch"].append((w, c))
    assert ref is not None and got is not None
    same_nan = [r is None for r in ref] == [g is None for g in got]
    pairs = [(r, g) for r, g in zip(ref, got, strict=True) if r is not None and g is not None]
    bitwise = same_nan and all(r == g for r, g in pairs)
    rel = max((abs(g[k] - r[k]) / abs(r[k]) for r, g in pairs for k in (0, 1)), default=0.0)
    aw, ac, na = analyses(st)
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in runs.items()}
    out = {
        "designs": n, "chunks": len(work), "check_failures": sum(r is None for r in ref),
        "records": sorted({s.source.get("name", "") for s, _, _ in work}),
        "per_design_ms": {"wall": 1e3 * best["per_design"][0] / n,
                          "cpu": 1e3 * best["per_design"][1] / n},
        "batch_ms": {"wall": 1e3 * best["batch"][0] / n, "cpu": 1e3 * best["batch"][1] / n},
        "ratio_wall": best["per_design"][0] / best["batch"][0],
        "ratio_cpu": best["per_design"][1] / best["batch"][1],
        "same_nan": same_nan, "bit_identical": bitwise, "max_rel_diff": rel,
        "analysis_ms": {"wall": 1e3 * aw / na, "cpu": 1e3 * ac / na},
        "load_avg_1min": [load0, os.getloadavg()[0]],
    }
    print(f"{n} designs in {len(work)} chunks ({out['check_failures']} checks fail: NaN), "
          f"best of {a.repeat}, load {load0:.2f} -> {out['load_avg_1min'][1]:.2f}")
    for k in ("per_design", "batch"):
        ms = out[f"{k}_ms"]
        print(f"  {k:>10}: {ms['wall']:.3f} ms a design wall, {ms['cpu']:.3f} ms CPU")
    print(f"  ratio per-design / batch: {out['ratio_wall']:.1f}x wall, "
          f"{out['ratio_cpu']:.1f}x CPU")
    print(f"  same NaN: {same_nan}; D, T_eff bit-identical: {bitwise} (max rel diff {rel:.1e})")
    print(f"  for scale, the element analysis of a design (no check): "
          f"{out['analysis_ms']['wall']:.3f} ms wall, {out['analysis_ms']['cpu']:.3f} ms CPU")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
