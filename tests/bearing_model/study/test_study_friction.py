"""The study's ``friction`` field (issue 20 item 4): the element engine's rings with a law of the
friction registry whose parameters may follow the design mu (``{"design_mu": factor}``).

Validation names the key (and the closest law or key); a Mokha study equals ``run_analysis`` on
the Python reference to 1e-9; Mokha with ``mu_ratio = 1`` (or a very fast transition) is the
Coulomb study; any law of the registry works, without the study code naming it."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from kernel_required import kernel_available

from bearing_model.analysis import compiled as cdrv
from bearing_model.errors import InputError
from bearing_model.friction import Mokha, register_law
from bearing_model.study import build_records, design_grid, normalise_study, plan_chunks
from bearing_model.study.definition import ring_friction, study_hash, with_friction
from bearing_model.study.runner import record_spectrum, run_chunk

ROOT = Path(__file__).resolve().parents[3]

MOKHA = {"law": "mokha", "mu_max": {"design_mu": 1.0}, "mu_ratio": 0.5, "alpha": 20.0}

STUDY = {
    "name": "friction",
    "periods": [1.5, 3.0, 4.5],
    "alphas": [2.0, 3.0],
    "rules": ["ec8-1994", "asce7-16"],
    "record_sets": [{"name": "Synthetic", "source": "synthetic", "count": 2, "seed": 11,
                     "duration": 10.0, "dt": 0.01, "pga": 4.0}],
    "structure": {"model": "rigid-mass", "weight": 1.0e6, "n_bearings": 2},
    "engine": "element",
    "friction": MOKHA,
    "chunk_size": 4,
    "verify_simplified": False,
    "spectrum_periods": {"start": 0.05, "stop": 5.0, "step": 0.05},
}


def _error(friction, **over) -> str:
    with pytest.raises(InputError) as ei:
        normalise_study({**STUDY, **over, "friction": friction})
    msg = str(ei.value)
    assert "\n" not in msg
    return msg


# ------------------------------------------------------------------------------ validation
def test_friction_is_normalised_and_only_where_given():
    st = normalise_study(STUDY)
    assert st["friction"] == MOKHA
    assert json.loads(json.dumps(st)) == st  # JSON-able (the manifest)
    assert normalise_study(st) == st  # idempotent (a manifest's study is read again)
    plain = {k: v for k, v in STUDY.items() if k != "friction"}
    st0 = normalise_study(plain)
    assert "friction" not in st0  # studies without it keep their identity (hash)
    assert study_hash(st0) != study_hash(st)
    integer = normalise_study({**STUDY, "friction": {**MOKHA, "mu_max": {"design_mu": 1}}})
    assert integer["friction"]["mu_max"] == {"design_mu": 1.0}


def test_bad_law_name_names_the_key_and_the_closest_law():
    msg = _error({**MOKHA, "law": "mokah"})
    assert "'friction.law'" in msg and "did you mean 'mokha'" in msg and "coulomb" in msg
    assert "'friction.law'" in _error({k: v for k, v in MOKHA.items() if k != "law"})


@pytest.mark.parametrize("friction, field, text", [
    ({**MOKHA, "mu_ratio": 1.5}, "friction.mu_ratio", "must be in (0, 1]"),
    ({**MOKHA, "alpha": -1.0}, "friction.alpha", "must be >= 0"),
    ({**MOKHA, "alpha": "fast"}, "friction.alpha", "must be a number"),
    ({k: v for k, v in MOKHA.items() if k != "alpha"}, "friction.alpha", "missing"),
    ({**MOKHA, "mu_rato": 0.5}, "friction.mu_rato", "did you mean 'mu_ratio'"),
    ({**MOKHA, "mu_max": {"design_mu": -1.0}}, "friction.mu_max.design_mu", "must be > 0"),
    ({**MOKHA, "mu_max": {"design_mu": True}}, "friction.mu_max.design_mu", "must be a number"),
    ({**MOKHA, "mu_max": {"design_m": 1.0}}, "friction.mu_max.design_m",
     "did you mean 'design_mu'"),
    ({**MOKHA, "mu_max": 0.06}, "friction", "no parameter follows the design"),
    ("mokha", "friction", "must be a table/object"),
])
def test_bad_parameters_are_named(friction, field, text):
    msg = _error(friction)
    assert f"'{field}'" in msg and text in msg, msg


def test_friction_needs_the_element_engine_and_unknown_study_keys_are_named():
    assert "element engine only" in _error(MOKHA, engine="batch")
    with pytest.raises(InputError, match=r"'fricton'.*did you mean 'friction'"):
        normalise_study({**{k: v for k, v in STUDY.items() if k != "friction"},
                         "fricton": MOKHA})


def test_cli_prints_one_line_for_a_bad_friction_law(tmp_path, capsys):
    from bearing_model.cli import main

    f = tmp_path / "bad.json"
    f.write_text(json.dumps({**STUDY, "friction": {**MOKHA, "law": "mokah"}}))
    out = tmp_path / "out.parquet"
    assert main(["study", "run", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "friction.law" in err and "mokha" in err
    assert not out.exists()


def test_report_names_the_friction(tmp_path):
    import pandas as pd

    from bearing_model.study.report import _model_line

    df = pd.DataFrame({"engine": ["element", "element"]})
    assert _model_line(tmp_path, df) == "Engine: element; friction: Coulomb at the design's mu.\n"
    st = normalise_study({**STUDY, "friction": {**MOKHA, "mu_max": {"design_mu": 1.05}}})
    (tmp_path / "_study.json").write_text(json.dumps({"study": st}))
    assert "friction: mokha (mu_max = 1.05 x design mu, mu_ratio = 0.5, alpha = 20.0)" in \
        _model_line(tmp_path, df)
    st = normalise_study({**STUDY, "friction": {**PTV, "p_ref": {"design_pressure": 1.0}}})
    (tmp_path / "_study.json").write_text(json.dumps({"study": st}))
    assert "friction: ptv (mu_ref = 1 x design mu, p_ref = 1 x design static pad pressure, " \
        "rate = 20.0" in _model_line(tmp_path, df)


def test_with_friction_resolves_each_ring_at_its_design_mu():
    bd = {"rings": [{"outer_radius": 0.1, "friction": {"law": "coulomb", "mu": 0.04}},
                    {"outer_radius": 0.2, "friction": {"law": "coulomb", "mu": 0.08}}],
          "pad_radius": 0.05}
    tpl = normalise_study({**STUDY, "friction": {**MOKHA, "mu_max": {"design_mu": 1.5}}})
    out = with_friction(bd, tpl["friction"])
    assert [r["friction"]["mu_max"] for r in out["rings"]] == [1.5 * 0.04, 1.5 * 0.08]
    assert out["rings"][1]["friction"]["alpha"] == 20.0
    assert bd["rings"][0]["friction"]["law"] == "coulomb"  # the input is not changed
    assert with_friction(bd, None) is bd
    assert ring_friction(tpl["friction"], 0.05)["law"] == "mokha"


# ----------------------------------------------------------------------- the element engine
def _table(study: dict, records: int | None = None) -> tuple[dict, dict[str, list], list]:
    st = normalise_study(study)
    recs = build_records(st, ROOT)[:records]
    cols: dict[str, list] = {}
    for rec in recs:
        spec = record_spectrum(rec, st["spectrum_periods"])
        for c in plan_chunks(st, [rec]):
            for k, v in run_chunk(st, rec, spec, c).items():
                cols.setdefault(k, []).extend(v)
    return st, cols, recs


EDPS = ("peak_displacement", "residual_displacement", "peak_base_shear_over_weight")


@pytest.mark.needs_kernel(driver=True)
def test_mokha_study_equals_run_analysis_on_the_reference():
    from bearing_model import BearingSpec
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import GroundMotion
    from bearing_model.design import design_fps

    st, cols, recs = _table(STUDY, records=1)
    (rec,) = recs
    spec = record_spectrum(rec, st["spectrum_periods"])
    grid = design_grid(st)
    W, nb = st["structure"]["weight"], st["structure"]["n_bearings"]
    gm = GroundMotion(dt=rec.dt, ag_x=rec.ag)
    assert len(cols["design_index"]) == len(grid)
    for k, i in enumerate(cols["design_index"]):
        rule, alpha, T = grid[i]
        d = design_fps(T, alpha, spectrum=spec, rule=rule, weight=W / nb)
        bd = d.to_bearing_dict("ref")
        bd["rings"][0]["friction"] = {"law": "mokha", "mu_max": d.mu, "mu_ratio": 0.5,
                                      "alpha": 20.0}
        ref = run_analysis(BearingSpec.from_dict(bd), gm, W, n_bearings=nb, vertical=False,
                           bidirectional=False, on_failure="accept", compiled=False)
        assert cols["error"][k] == ""
        assert cols["mu"][k] == d.mu  # the design's (Coulomb) mu is what the table keeps
        for col in EDPS:
            assert math.isclose(cols[col][k], ref.edp[col], rel_tol=1e-9, abs_tol=1e-12), col
        assert cols["newton_iterations"][k] == ref.stats["newton_iterations"]
        assert cols["ratio"][k] == cols["peak_displacement"][k] / d.Delta_d


def test_without_the_compiled_driver_the_chunk_runs_on_the_reference(monkeypatch):
    """No compiled extension (as with ``VFS_NO_FASTCORE=1``): every design of the chunk goes
    through ``run_analysis`` on the Python reference, with the same EDPs."""
    small = {**STUDY, "periods": [3.0], "alphas": [2.0, 3.0], "rules": ["ec8-1994"]}
    ref = _table(small, records=1)[1] if kernel_available(driver=True) else None
    monkeypatch.setattr(cdrv, "_library", lambda lib=None: None)
    assert not cdrv.available()
    _, cols, _ = _table(small, records=1)
    assert cols["error"] == ["", ""] and all(p > 0 for p in cols["peak_displacement"])
    if ref is not None:  # the compiled rows equal the reference's (issue 16: to 1e-9)
        for col in EDPS:
            np.testing.assert_allclose(cols[col], ref[col], rtol=1e-9, atol=1e-12)


def _coulomb_study() -> dict:
    return {k: v for k, v in STUDY.items() if k != "friction"}


def test_mokha_with_ratio_one_is_the_coulomb_study():
    _, coul, _ = _table(_coulomb_study())
    _, mok, _ = _table({**STUDY, "friction": {**MOKHA, "mu_ratio": 1.0}})
    for col in EDPS:
        np.testing.assert_allclose(mok[col], coul[col], rtol=1e-12, atol=0.0)


def test_mokha_with_a_fast_transition_approaches_the_coulomb_study():
    """alpha -> large: mu(v) = mu_max from the smallest sliding speeds on; the peaks converge
    to the Coulomb ones, and at the Table 2.5 rate (20 s/m) they differ visibly."""
    _, coul, _ = _table(_coulomb_study())
    c = np.asarray(coul["peak_displacement"])
    dev = {}
    for rate in (20.0, 1e3, 1e5):
        _, mok, _ = _table({**STUDY, "friction": {**MOKHA, "alpha": rate}})
        dev[rate] = float(np.max(np.abs(np.asarray(mok["peak_displacement"]) / c - 1.0)))
    assert dev[1e5] < 1e-3
    assert dev[1e5] < dev[1e3] < dev[20.0]
    assert dev[20.0] > 1e-2


def test_any_law_of_the_registry_works():
    """The study code names no law: the same curve as another law (OpenSees' VelDependent)
    gives the same table, and a law registered by a user (no kernel form: the Python reference
    path) runs too."""
    _, mok, _ = _table(STUDY, records=1)
    vd = {"law": "vel_dependent", "mu_fast": {"design_mu": 1.0}, "mu_slow": {"design_mu": 0.5},
          "trans_rate": 20.0}
    _, vel, _ = _table({**STUDY, "friction": vd}, records=1)
    for col in EDPS:
        np.testing.assert_allclose(vel[col], mok[col], rtol=1e-9, atol=1e-12)

    @dataclasses.dataclass(frozen=True)
    class Slower(Mokha):  # evaluate overridden: no kernel form, the Python reference runs
        law = "test-slower"

        def evaluate(self, speed: float, normal: float) -> tuple[float, float, float]:
            return super().evaluate(speed, normal)

    remove = register_law("test-slower", Slower)
    try:
        small = {**STUDY, "periods": [3.0], "alphas": [3.0], "rules": ["ec8-1994"],
                 "friction": {**MOKHA, "law": "test-slower"}}
        _, user, _ = _table(small, records=1)
        _, ref, _ = _table({**small, "friction": MOKHA}, records=1)
        assert user["error"] == [""]
        for col in EDPS:
            np.testing.assert_allclose(user[col], ref[col], rtol=1e-9, atol=1e-12)
        with pytest.raises(InputError, match="'friction.mu_rato'.*did you mean 'mu_ratio'"):
            normalise_study({**small, "friction": {**small["friction"], "mu_rato": 0.5}})
    finally:
        remove()


def test_every_study_file_loads():
    from bearing_model.study import load_study

    files = sorted((ROOT / "studies").glob("*.json"))
    assert len(files) >= 9
    for f in files:
        st, _ = load_study(f)
        assert st["name"] == f.stem
    mok, _ = load_study(ROOT / "studies" / "chapter6-element-mokha.json")
    plain, _ = load_study(ROOT / "studies" / "chapter6-element.json")
    assert mok["friction"] == MOKHA
    assert {k: v for k, v in mok.items() if k not in ("name", "description", "friction")} == \
        {k: v for k, v in plain.items() if k not in ("name", "description")}
    for name in ("ptv", "ptv-nopressure", "ptv-check"):
        ptv, _ = load_study(ROOT / "studies" / f"chapter6-element-{name}.json")
        assert ptv["friction"]["law"] == "ptv"
        assert {k: v for k, v in ptv.items() if k not in ("name", "description", "friction")} \
            == {k: v for k, v in plain.items() if k not in ("name", "description")}


@pytest.mark.integration
def test_mokha_study_run_and_the_comparison_example(tmp_path, capsys):
    """`run_study` keeps the friction in the manifest; examples/chapter6_velocity_friction.py
    pairs the tables, and its factor-1 re-run of the primary case reproduces the study's
    ratios."""
    import importlib.util

    import pandas as pd

    from bearing_model.study import read_table, run_study

    small = {**STUDY, "rules": ["ec8-1994"], "alphas": [3.0], "primary": {"rule": "ec8-1994",
                                                                           "alpha": 3.0}}
    coul = {k: v for k, v in small.items() if k != "friction"}
    a = run_study(coul, tmp_path / "coulomb.parquet", workers=1, progress=False, base_dir=ROOT)
    b = run_study(small, tmp_path / "mokha.parquet", workers=1, progress=False, base_dir=ROOT)
    assert a["errors"] == b["errors"] == 0
    man = json.loads((tmp_path / "mokha.parquet" / "_study.json").read_text())
    assert man["study"]["friction"] == MOKHA
    sf = tmp_path / "mokha.json"
    sf.write_text(json.dumps(small))
    ex = ROOT / "examples" / "chapter6_velocity_friction.py"
    spec = importlib.util.spec_from_file_location("chapter6_velocity_friction", ex)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "vf"
    assert mod.main([str(tmp_path / "coulomb.parquet"), str(tmp_path / "mokha.parquet"),
                     "--study", str(sf), "--set", "Synthetic", "--factors", "1.0", "2.0",
                     "--bootstrap", "20", "--out", str(out)]) == 0
    rows = pd.read_csv(out / "table6_1_by_model.csv")
    assert list(rows.model) == ["friction (element, coulomb)", "friction (element, mokha)"]
    assert rows.peak_ratio_median[0] == 1.0
    sweep = pd.read_csv(out / "factor_sweep.csv")
    tm = read_table(tmp_path / "mokha.parquet")
    tc = read_table(tmp_path / "coulomb.parquet")
    assert sweep.analyses.tolist() == [len(tm)] * 3
    assert math.isclose(sweep["median"][0], float(np.median(tc.ratio)), rel_tol=1e-5)
    assert math.isclose(sweep["median"][1], float(np.median(tm.ratio)), rel_tol=1e-5)
    assert math.isclose(sweep["median"][1], rows["median"][1], rel_tol=1e-5)
    assert sweep["median"][2] < sweep["median"][1]  # twice the friction: smaller peaks
    assert 0.5 < sweep.mu_eff_over_design_median[1] < 1.0
    assert (out / "velocity_friction.png").stat().st_size > 0
    assert "mu_eff / mu" in capsys.readouterr().out
    from bearing_model.study.report import write_study_report

    write_study_report(tmp_path / "mokha.parquet", tmp_path / "rep")
    md = (tmp_path / "rep" / "report.md").read_text()
    assert ("Engine: element; friction: mokha (mu_max = 1 x design mu, mu_ratio = 0.5, "
            "alpha = 20.0)") in md


# ------------------------------------------------------------------- PTV (issue 20 item 4)
PTV = {"law": "ptv", "mu_ref": {"design_mu": 1.0}, "p_ref": 25e6, "rate": 20.0,
       "diffusivity": 1.444e-5, "conductivity": 18.0, "temperature0": 20.0}


@pytest.mark.needs_kernel(driver=True)
def test_ptv_without_pressure_and_temperature_is_the_mokha_study():
    """The first check of the PTV runs: with k_p = k_T = 1 the law is Mokha's curve with
    mu_ratio 0.5 and alpha = rate, so the study's table is the Mokha study's."""
    _, mok, _ = _table(STUDY)
    _, ptv, _ = _table({**STUDY, "friction": {**PTV, "pressure": False,
                                              "temperature": False}})
    assert ptv["error"] == mok["error"] and all(e == "" for e in ptv["error"])
    for col in (*EDPS, "ratio", "ratio_scf", "mu", "design_displacement"):
        np.testing.assert_allclose(ptv[col], mok[col], rtol=1e-12, atol=0.0, err_msg=col)
    # the ptv law depends on N (re-evaluated in the normal-force iteration): a few more Newton
    # iterations, the same converged steps
    it_p, it_m = np.asarray(ptv["newton_iterations"]), np.asarray(mok["newton_iterations"])
    assert np.all(it_p >= it_m) and np.all(it_p - it_m <= 0.01 * it_m)


def test_design_pressure_follows_the_static_pad_pressure():
    st = normalise_study({**STUDY, "friction": {**PTV, "p_ref": {"design_pressure": 1.0}}})
    assert st["friction"]["p_ref"] == {"design_pressure": 1.0}
    assert normalise_study(st) == st
    bd = {"rings": [{"outer_radius": 0.3, "friction": {"law": "coulomb", "mu": 0.04}}],
          "pad_radius": 0.1}
    out = with_friction(bd, st["friction"], 5e5)
    fr = out["rings"][0]["friction"]
    assert fr["p_ref"] == pytest.approx(5e5 / (math.pi * 0.01), rel=1e-15)
    assert fr["mu_ref"] == 0.04
    with pytest.raises(InputError, match="'friction'.*load is needed"):
        with_friction(bd, st["friction"])
    msg = _error({**PTV, "p_ref": {"design_pressure": -1.0}})
    assert "'friction.p_ref.design_pressure'" in msg and "must be > 0" in msg
    msg = _error({**PTV, "p_ref": {"design_pressure": 1.0, "x": 2}})
    assert "'friction.p_ref.x'" in msg
    # the friction coefficient must still follow the design mu
    msg = _error({**PTV, "mu_ref": 0.05, "p_ref": {"design_pressure": 1.0}})
    assert "no parameter follows the design" in msg


@pytest.mark.needs_kernel(driver=True)
def test_ptv_at_the_design_pressure_starts_at_the_design_mu():
    """p_ref = the design's static pad pressure: k_p = 1 at rest and moves only with N of Eq.
    2.29 (N above W at large u / R), so without heating the peaks stay near the Mokha
    study's, while a 25 MPa reference at the design module's pads (other pressures) moves
    them more; the heating lowers the friction and so raises the peaks on average."""
    _, mok, _ = _table(STUDY, records=1)
    c = np.asarray(mok["peak_displacement"])
    runs = {}
    for name, fr in {"design_p": {**PTV, "p_ref": {"design_pressure": 1.0},
                                  "temperature": False},
                     "fixed_p": {**PTV, "temperature": False},
                     "heating": {**PTV, "pressure": False}}.items():
        _, t, _ = _table({**STUDY, "friction": fr}, records=1)
        assert all(e == "" for e in t["error"])
        runs[name] = np.asarray(t["peak_displacement"]) / c - 1.0
    assert np.max(np.abs(runs["design_p"])) < 0.02
    assert np.max(np.abs(runs["fixed_p"])) > np.max(np.abs(runs["design_p"]))
    assert np.median(runs["heating"]) > 0.0


@pytest.mark.integration
def test_ptv_comparison_example_reports_the_pad_pressure_and_the_temperature(tmp_path):
    """examples/chapter6_velocity_friction.py with a heating study: its re-run of the primary
    case gives each analysis's static pad pressure and peak surface temperature (above 20
    degC, hotter on smaller pads), and the per-period table with the rank correlations."""
    import importlib.util

    import pandas as pd

    from bearing_model.study import run_study

    small = {**STUDY, "rules": ["ec8-1994"], "alphas": [3.0], "periods": [1.5, 3.0, 4.5],
             "primary": {"rule": "ec8-1994", "alpha": 3.0},
             "friction": {**PTV, "p_ref": {"design_pressure": 1.0}}}
    coul = {k: v for k, v in small.items() if k != "friction"}
    run_study(coul, tmp_path / "coulomb.parquet", workers=1, progress=False, base_dir=ROOT)
    run_study(small, tmp_path / "ptv.parquet", workers=1, progress=False, base_dir=ROOT)
    sf = tmp_path / "ptv.json"
    sf.write_text(json.dumps(small))
    ex = ROOT / "examples" / "chapter6_velocity_friction.py"
    spec = importlib.util.spec_from_file_location("chapter6_velocity_friction", ex)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "vf"
    assert mod.main([str(tmp_path / "coulomb.parquet"), str(tmp_path / "ptv.parquet"),
                     "--study", str(sf), "--set", "Synthetic", "--bootstrap", "20",
                     "--out", str(out)]) == 0
    eff = pd.read_csv(out / "effective_mu.csv")
    heat = eff[eff.factor.notna()]
    assert eff[eff.factor.isna()].peak_temperature.isna().all()  # Coulomb: no heating
    assert (heat.peak_temperature > 20.0).all()
    W_b = STUDY["structure"]["weight"] / STUDY["structure"]["n_bearings"]
    assert (heat.pad_pressure > 0).all() and heat.pad_pressure.max() < W_b / (math.pi * 1e-4)
    per = pd.read_csv(out / "by_period_temperature.csv")
    assert list(per.period.dropna()) == [1.5, 3.0, 4.5]
    assert per.spearman_temperature_pressure.dropna().iloc[0] > 0.0
    summ = pd.read_csv(out / "factor_sweep.csv")
    assert summ.peak_temperature_median.dropna().iloc[0] == pytest.approx(
        float(np.median(heat.peak_temperature)))
