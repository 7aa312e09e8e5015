"""The study's ``element`` engine on the compiled driver (issue 16): a chunk's designs run in one
call of the batch API, with the EDPs of ``run_analysis`` on the Python reference; the table does
not depend on the number of workers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bearing_model.analysis import compiled as cdrv
from bearing_model.study import (
    NONDETERMINISTIC_COLUMNS,
    build_records,
    design_grid,
    normalise_study,
    plan_chunks,
    read_table,
    run_study,
)
from bearing_model.study.runner import record_spectrum, run_chunk

ROOT = Path(__file__).resolve().parents[3]

STUDY = {
    "name": "engines",
    "periods": [1.5, 2.5, 4.0],
    "alphas": [2.0, 3.5],
    "rules": ["ec8-1994", "asce7-16"],
    "record_sets": [{"name": "Synthetic", "source": "synthetic", "count": 3, "seed": 5,
                     "duration": 12.0, "dt": 0.01, "pga": 4.0}],
    "structure": {"model": "rigid-mass", "weight": 1.0e6, "n_bearings": 2},
    "engine": "element",
    "chunk_size": 5,
    "spectrum_periods": {"start": 0.05, "stop": 5.0, "step": 0.05},
}

pytestmark = pytest.mark.needs_kernel(driver=True)


def test_element_engine_rows_equal_run_analysis_on_the_reference(monkeypatch):
    from bearing_model import BearingSpec
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import GroundMotion
    from bearing_model.design import design_fps

    st = normalise_study(STUDY)
    rec = build_records(st, ROOT)[0]
    spec = record_spectrum(rec, st["spectrum_periods"])
    calls = []
    real = cdrv.run_batch
    monkeypatch.setattr(cdrv, "run_batch", lambda jobs, **kw: calls.append(len(jobs)) or
                        real(jobs, **kw))
    chunks = plan_chunks(st, [rec])
    cols = {}
    for c in chunks:
        for k, v in run_chunk(st, rec, spec, c).items():
            cols.setdefault(k, []).extend(v)
    assert calls == [c.stop - c.start for c in chunks]  # one compiled call per chunk
    grid = design_grid(st)
    W, nb = st["structure"]["weight"], st["structure"]["n_bearings"]
    gm = GroundMotion(dt=rec.dt, ag_x=rec.ag)
    checked = 0
    for k, i in enumerate(cols["design_index"]):
        rule, alpha, T = grid[i]
        assert cols["engine"][k] == "element"
        d = design_fps(T, alpha, spectrum=spec, rule=rule, weight=W / nb)
        bearing = BearingSpec.from_dict(d.to_bearing_dict("ref"))
        ref = run_analysis(bearing, gm, W, n_bearings=nb, vertical=False, bidirectional=False,
                           on_failure="accept", compiled=False)
        assert cols["error"][k] == ""
        for col, v in (("peak_displacement", ref.edp["peak_displacement"]),
                       ("residual_displacement", ref.edp["residual_displacement"]),
                       ("peak_base_shear_over_weight", ref.edp["peak_base_shear_over_weight"])):
            assert math.isclose(cols[col][k], v, rel_tol=1e-9, abs_tol=1e-12), col
        for col in ("newton_iterations", "subdivided_steps", "unconverged_steps"):
            assert cols[col][k] == ref.stats[col], col
        assert math.isclose(cols["energy_residual_over_input"][k],
                            ref.energy["residual_over_input"], rel_tol=1e-6, abs_tol=1e-12)
        assert cols["ratio"][k] == cols["peak_displacement"][k] / cols["design_displacement"][k]
        checked += 1
    assert checked == len(grid)


def test_element_engine_keeps_a_design_error_in_its_row():
    """A design outside the element's limits (the slider leaving the surface under a record far
    beyond the design) is an ``error`` row with NaN EDPs; the other rows of the chunk run."""
    st = normalise_study({**STUDY, "periods": [3.0], "alphas": [3.0], "rules": ["ec8-1994"],
                          "chunk_size": 1})
    rec = build_records(st, ROOT)[0]
    spec = record_spectrum(rec, st["spectrum_periods"])
    from bearing_model.study.runner import GroundMotionRecord

    strong = GroundMotionRecord(rec.index, rec.record_set, rec.compare_to, rec.name, rec.event,
                                rec.component, rec.scale_factor * 60, rec.dt, rec.ag * 60)
    (c,) = plan_chunks(st, [rec])
    cols = run_chunk(st, strong, spec, c)
    assert cols["error"][0].startswith("GeometryError: ")
    assert cols["peak_displacement"][0] is None
    ok = run_chunk(st, rec, spec, c)
    assert ok["error"] == [""] and ok["peak_displacement"][0] > 0


@pytest.mark.integration
def test_element_engine_table_does_not_depend_on_workers(tmp_path):
    from distributed import LocalCluster

    st = {**STUDY, "record_sets": [{**STUDY["record_sets"][0], "count": 2}]}
    a = run_study(st, tmp_path / "w1.parquet", workers=1, progress=False, base_dir=ROOT)
    # two threads in one worker process (the compiled calls release the GIL)
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=40) as cl:
        b = run_study(st, tmp_path / "t2.parquet", scheduler=cl.scheduler_address,
                      progress=False, base_dir=ROOT)
    assert a["errors"] == b["errors"] == 0 and a["analyses_run"] == b["analyses_run"] > 0
    da = read_table(tmp_path / "w1.parquet").drop(columns=list(NONDETERMINISTIC_COLUMNS))
    db = read_table(tmp_path / "t2.parquet").drop(columns=list(NONDETERMINISTIC_COLUMNS))
    assert da.equals(db)
    assert np.all(da["engine"] == "element")
