"""The fast path of REQPY's wavelet matching (bearing_model.analysis.wavelet_match, issue 31
item 2) against REQPY's own functions (reqpy-M) on one short real record: the spectrum, the CWT
detail functions and the whole match (equality, not timing: benchmarks/
bench_record_matching.py times both)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bearing_model.analysis import wavelet_match as wm
from bearing_model.analysis.groundmotion import G, design_spectrum_asce7, load_ground_motion

reqpy_M = pytest.importorskip("reqpy_M")

ROOT = Path(__file__).resolve().parents[3]
#: El Centro 1940, the first 15 s (1500 samples at 0.01 s), in g
_GM = load_ground_motion(ROOT / "data/ground_motions/elcentro1940_array9_180.csv")
DT = float(_GM.dt)
S = np.asarray(_GM.ag_x[:1500], float) / G
T_TARGET = np.geomspace(0.01, 10.0, 300)
TARGET = design_spectrum_asce7(T_TARGET, 1.68, 0.73, 6.0)


def _reqpy_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """REQPY's 300 periods and CWT scales of a record of ``n`` samples."""
    freqs = np.geomspace(1.0 / (2.0 * DT), min(4.0 / (n * DT), 0.1), wm.SCALES)
    return 1.0 / freqs, wm.WAVELET_OMEGA / (2.0 * np.pi * freqs)


def test_the_spectrum_is_reqpys_frequency_domain_spectrum():
    T, _ = _reqpy_grid(S.size)
    Tm = T[(T >= 0.05) & (T <= 7.0)]
    plan = wm._plan(DT, S.size, Tm, 0.05, float(T.max()))
    assert len(plan["groups"]) > 2  # shorter FFTs at the short periods are exercised
    ref = reqpy_M.compute_spectrum_fd(T, S, 0.05, DT)[0][(T >= 0.05) & (T <= 7.0)]
    fast = wm.fd_spectrum(DT, S, Tm, 0.05, longest=float(T.max()))
    # shorter padding at the short periods: a wrap-around below exp(-2 pi 0.05 50) = 1.5e-7
    assert np.max(np.abs(fast / ref - 1.0)) < 2e-7
    # all of REQPY's periods: at the Nyquist period (2 dt) the band limit's wrap-around decays
    # slowly (~1 / padding), 1e-4 there with the shorter padding
    rel = wm.fd_spectrum(DT, S, T) / reqpy_M.compute_spectrum_fd(T, S, 0.05, DT)[0] - 1.0
    assert np.max(np.abs(rel)) < 2e-4 and np.max(np.abs(rel[T > 4 * DT])) < 2e-7


def test_a_plan_too_big_to_keep_builds_the_transfer_functions_per_block(monkeypatch):
    T = np.geomspace(0.05, 7.0, 40)
    kept = wm.fd_spectrum(DT, S, T)
    monkeypatch.setattr(wm, "_PLAN_BYTES", 0)
    assert all(g[2] is None for g in wm._plan(DT, S.size, T, 0.05, None)["groups"])
    assert np.array_equal(wm.fd_spectrum(DT, S, T), kept)


def test_the_detail_functions_are_reqpys_cwt_details():
    _, scales = _reqpy_grid(S.size)
    t = np.arange(S.size) * DT
    C = reqpy_M._cwtzm(S, 1.0 / DT, scales, wm.WAVELET_OMEGA, wm.WAVELET_ZETA)
    D_ref, sr_ref = reqpy_M._getdetails(t, S, C, scales, wm.WAVELET_OMEGA, wm.WAVELET_ZETA)
    D = wm.cwt_details(S, DT, scales)
    assert np.max(np.abs(D - D_ref)) < 1e-12 * np.max(np.abs(D_ref))
    assert np.allclose(np.trapezoid(D, scales, axis=0), sr_ref, rtol=0, atol=1e-12)


def test_the_match_is_reqpys_match():
    kw = {"T1PSA": 0.05, "T2PSA": 7.0, "nit": 30, "baseline_method": "piecewise",
          "BL_target_disp": 0.0}
    ref = reqpy_M.generate_single_component_compatible_record(S, 1.0 / DT, T_TARGET, TARGET,
                                                             **kw)
    fast = wm.match_record(S, 1.0 / DT, T_TARGET, TARGET, 0.05, 7.0, nit=30)
    assert fast["dt"] == ref["dt"] and fast["sc"].shape == ref["sc"].shape
    assert abs(fast["scale_factor"] / ref["scale_factor"] - 1.0) < 1e-9
    assert abs(float(np.min(fast["rmse"])) - ref["rmsefin"]) < 1e-6
    peak = np.max(np.abs(ref["sc"]))
    assert np.max(np.abs(fast["sc_unc"] - ref["sc_unc"])) < 1e-6 * peak
    assert np.max(np.abs(fast["sc"] - ref["sc"])) < 1e-6 * peak
    # REQPY's own spectrum of the two matched records, over the matching range
    T = fast["periods"]
    sa = [reqpy_M.compute_spectrum_fd(T, x, 0.05, DT)[0] for x in (fast["sc"], ref["sc"])]
    assert np.max(np.abs(sa[0] / sa[1] - 1.0)) < 1e-6


def test_the_study_runner_matches_with_the_fast_path():
    from bearing_model.study.runner import match_spectrum

    mt = {"method": "reqpy", "SMS": 1.68, "SM1": 0.73, "TL": 6.0, "period_range": [0.1, 6.0],
          "iterations": 8}
    ag = S[:1000] * G
    dt_f, fast = match_spectrum(DT, ag, mt)
    dt_r, ref = match_spectrum(DT, ag, mt, reference=True)
    assert dt_f == dt_r and fast.shape == ref.shape
    assert np.max(np.abs(fast - ref)) < 1e-6 * np.max(np.abs(ref))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="periods"):
        wm.fd_spectrum(DT, S, np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="range"):
        wm.match_record(S, 1.0 / DT, T_TARGET, TARGET, 5.0, 2.0)
    with pytest.raises(ValueError, match="baseline"):
        wm.match_record(S[:400], 1.0 / DT, T_TARGET, TARGET, 0.1, 2.0, nit=1, baseline="x")
