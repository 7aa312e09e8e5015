"""Smoke test of the Sec. 2.3 demonstration (examples/sec23_demo.py) on a short synthetic pair."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from bearing_model.analysis.groundmotion import G, synthetic

EX = Path(__file__).resolve().parents[3] / "examples" / "sec23_demo.py"


@pytest.fixture(scope="module")
def demo():
    spec = importlib.util.spec_from_file_location("sec23_demo", EX)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_beta_study_runs_and_balances_energy(demo):
    g = synthetic(12.0, 0.01, 0.45 * G, seed=5, bidirectional=True)
    res = demo.beta_study([g], ["2D", "stick"])
    for system in ("2D", "stick"):
        rows = res[system]
        assert [r["beta"] for r in rows] == [1.0, 0.5, 0.0, -0.5, -1.0]
        for r in rows:
            assert r["max_energy_residual_over_input"] < 0.01
            assert 0 <= r["mean_residual_over_peak"] <= 1
        # the flat surface (beta = -1) recentres worst (Fig. 2.12)
        assert rows[-1]["mean_residual_over_peak"] >= rows[0]["mean_residual_over_peak"]


def test_multilinear_check_structure(demo):
    g = synthetic(10.0, 0.01, 0.4 * G, seed=6, bidirectional=True)
    ml = demo.multilinear_check([g])
    assert ml["n_runs"] == 2
    assert {"mean_abs_pct", "max_abs_pct"} <= set(ml["displacement_all"])
