"""The parametric bootstrap's replicates (issue 29 item 4): they carry the kinematic error a
test's fit carries, the preparation of the sensors' noise, and no second filtering of the
prepared kinematics; the noise levels it measures are the sensors'. Coverage itself is measured
by examples/calibration_coverage.py (docs/calibration.md), too slow for a unit test."""

from __future__ import annotations

import numpy as np
import pytest

from bearing_model import BearingSpec
from bearing_model.calibration import (
    bootstrap_replicate,
    fit,
    harmonic_protocol,
    read_calibration_log,
    synthetic_rig_log,
)
from bearing_model.calibration.rig_effects import effects_from_compensation
from bearing_model.calibration.smoothing import smooth, white_noise_level

W0 = 785e3  # N: 25 MPa on the 0.1 m pad


def _spec(mu_max: float, mu_ratio: float, alpha: float) -> BearingSpec:
    return BearingSpec.from_dict({
        "radius_of_curvature": 4.5, "pad_radius": 0.1, "activation_displacement": 1e-5,
        "rings": [{"outer_radius": 0.45, "friction": {
            "law": "mokha", "mu_max": mu_max, "mu_ratio": mu_ratio, "alpha": alpha}}]})


START = _spec(0.07, 0.5, 20.0)
TRUTH = _spec(0.05, 0.47, 64.0)


@pytest.fixture(scope="module")
def rig_test(tmp_path_factory):
    """A simulated rig test of TRUTH (seeded): the record, its protocol and the fit."""
    path = tmp_path_factory.mktemp("boot") / "t.mcap"
    proto = harmonic_protocol(0.3, 0.5, 3)
    synthetic_rig_log(path, TRUTH, proto, weight=W0, seed=60061, bearing_meta=START)
    rec = read_calibration_log(path).to_record()
    return rec, proto, fit(rec, START, per_cycle=False)


def test_white_noise_level_undoes_the_smoothers_share():
    """The residual of a least-squares smoother keeps 1 - h of white noise's variance (h the
    centre weight: 0.207 over 11 samples, 0.108 over 21); the level divides that back out."""
    t = np.arange(20_000) / 1000.0
    x = 0.3 * np.sin(1.67 * t) + 1e-4 * np.random.default_rng(5).standard_normal(t.size)
    for window, raw_share in ((0.01, 0.89), (0.02, 0.945)):
        raw = float(np.std(x - smooth(t, x, window)))
        assert raw == pytest.approx(raw_share * 1e-4, rel=0.02)
        assert white_noise_level(t, x, window) == pytest.approx(1e-4, rel=0.02)


def test_bootstrap_measures_the_sensors_noise_levels(rig_test):
    rec, _, res = rig_test
    b = fit(rec, START, per_cycle=False, bootstrap=2, bootstrap_seed=1).bootstrap
    assert b is not None
    # the simulated rig's: 1 um, 0.1 mm/s, 1 kN (the residual of a smoother alone: 5-11 % less)
    assert b["noise"]["u_m"] == pytest.approx(1e-6, rel=0.05)
    assert b["noise"]["v_m_s"] == pytest.approx(1e-4, rel=0.03)
    assert b["noise"]["W_N"] == pytest.approx(1e3, rel=0.03)
    assert b["noise"]["F_N"] == 200.0 and b["noise"]["rig_compensation_redone"]


def test_a_noise_free_replicate_is_the_prepared_test_and_refits_to_the_fit(rig_test):
    """Without noise a replicate is the prepared record with the calibrated bearing's force,
    and its refit returns the fit: the replicates' spread and mean are the noise's alone. Before
    issue 29 a replicate was prepared a second time, which alone moved this refit by more than
    a Jacobian standard error of mu_ratio (the shift the bias correction then added)."""
    rec, _, res = rig_test
    P = rec.prepared(0.01, True, True)
    force = (res.prediction["Fx"], np.zeros(P.n))
    eff = effects_from_compensation(rec.meta["compensation"])
    quiet = {"u_m": 0.0, "v_m_s": 0.0, "W_N": 0.0, "F_N": 0.0}
    rep = bootstrap_replicate(P, force, quiet, np.random.default_rng(0), smooth_s=0.01,
                              fused=True, effects=eff)
    for k in ("ux", "vx", "W"):
        np.testing.assert_array_equal(getattr(rep, k), getattr(P, k))
    np.testing.assert_array_equal(rep.Fx, res.prediction["Fx"])
    again = fit(rep, res.spec, per_cycle=False, smooth_s=0.0, fuse=False, project=False)
    for n in res.names:
        assert again.params[n] == pytest.approx(res.params[n], rel=1e-9)
    twice = fit(rep, res.spec, per_cycle=False)  # the old way: the prepared kinematics prepared
    assert abs(twice.params["mu_ratio"] - res.params["mu_ratio"]) > res.stderr["mu_ratio"]


def test_replicates_carry_the_kinematic_error_of_a_test(rig_test):
    """A replicate's kinematics differ from the prepared ones as the prepared ones differ from
    the truth on the simulated rig: the same noise through the same preparation (fused
    displacement: the integral of the velocity noise, pinned by the displacement sensor over
    0.2 s; velocity smoothed over 10 ms), with zero mean over replicates."""
    rec, proto, res = rig_test
    P = rec.prepared(0.01, True, True)
    test_u = float(np.std(P.ux - proto["ux"]))
    test_v = float(np.std(P.vx - proto["vx"]))
    sig = {"u_m": 1e-6, "v_m_s": 1e-4, "W_N": 1e3, "F_N": 200.0}
    rng = np.random.default_rng(7)
    reps = [bootstrap_replicate(P, (res.prediction["Fx"], np.zeros(P.n)), sig, rng,
                                smooth_s=0.01, fused=True) for _ in range(8)]
    du = np.array([r.ux - P.ux for r in reps])
    dv = np.array([r.vx - P.vx for r in reps])
    assert float(np.std(du)) == pytest.approx(test_u, rel=0.15)
    assert float(np.std(dv)) == pytest.approx(test_v, rel=0.1)
    assert float(np.std(du.mean(axis=0))) < 0.5 * test_u  # ~ 1/sqrt(8): no common part
    assert float(np.std(dv.mean(axis=0))) < 0.5 * test_v
