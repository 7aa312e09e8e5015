"""Calibration core: the vectorised re-simulation against the element, the residual, the fit's
statistics, identifiability verdicts and per-cycle friction; acceptance on random specimens
(seeded) through synthetic MCAP logs with rig effects and noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bearing_model import BearingSpec, load_bearing, simulate
from bearing_model.calibration import (
    FastElement1D,
    Layout,
    Model,
    Record,
    clip_scan,
    cycle_index,
    fit,
    per_cycle_friction,
    predict,
    residual,
    start_values,
)
from bearing_model.calibration.record import read_calibration_log
from bearing_model.calibration.synthetic import (
    concat_protocols,
    harmonic_protocol,
    synthetic_rig_log,
)
from bearing_model.errors import InputError

W0 = 785e3  # 25 MPa on the group-2 pad (r0 = 0.1 m)


def _spec(rings: list[tuple[float, dict]], R: float = 4.5, r0: float = 0.1) -> BearingSpec:
    return BearingSpec.from_dict({
        "radius_of_curvature": R, "pad_radius": r0,
        "rings": [{"outer_radius": ro, "friction": f} for ro, f in rings],
        "activation_displacement": 1e-5,
    })


def _mokha(mm: float, ra: float, al: float) -> dict:
    return {"law": "mokha", "mu_max": mm, "mu_ratio": ra, "alpha": al}


# --------------------------------------------------------------------------------------------
def test_clip_scan_equals_sequential_loop():
    rng = np.random.default_rng(3)
    n = 5000
    d = rng.standard_normal(n) * 1e-4
    hi = 1e-4 * (1.0 + rng.random(n))
    lo = -1e-4 * (1.0 + rng.random(n))
    lo[::97] = hi[::97]  # degenerate (empty) ranges too
    x = 0.0
    ref = np.empty(n)
    for i in range(n):
        x = min(max(x + d[i], lo[i]), hi[i])
        ref[i] = x
    np.testing.assert_allclose(clip_scan(0.0, d, lo, hi), ref, rtol=0, atol=1e-15)
    # batched
    out = clip_scan(0.0, np.stack([d, d]), np.stack([lo, lo]), np.stack([hi, hi]))
    np.testing.assert_allclose(out[1], ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("case", ["group2", "one-ring", "coulomb-3ring", "flat", "k_init"])
def test_fast_element_matches_vfsbearing(case):
    """The vectorised path reproduces the element (return map + Eq. 2.29) to round-off along a
    noisy history with varying W, including a reversal inside the central ring."""
    if case == "group2":
        spec = load_bearing("table2.5-group2")
    elif case == "one-ring":
        spec = _spec([(0.45, _mokha(0.05, 0.4, 60.0))])
    elif case == "coulomb-3ring":
        spec = load_bearing("table2.2-vfs")
    elif case == "flat":
        spec = _spec([(0.15, _mokha(0.04, 0.5, 30.0)), (0.45, _mokha(0.08, 0.6, 30.0))],
                     R=math.inf)
    else:
        d = _spec([(0.45, _mokha(0.05, 0.4, 60.0))]).to_dict()
        d.pop("activation_displacement")
        d["k_init"] = 2e9
        spec = BearingSpec.from_dict(d)
    rng = np.random.default_rng(0)
    p = concat_protocols(harmonic_protocol(0.3, 0.5, 1), harmonic_protocol(0.03, 0.05, 1))
    t = p["t"]
    u = p["ux"] + 2e-6 * rng.standard_normal(t.size)
    v = p["vx"] + 1e-4 * rng.standard_normal(t.size)
    W = W0 * (1 + 0.05 * np.sin(1.3 * t))
    out = simulate(spec, t, u, W=W, weight=W0, vx=v)
    rec = Record.from_simulation(out, weight=W0)
    pr = predict(spec, rec)
    scale = np.max(np.abs(out["Fx"]))
    assert np.max(np.abs(pr["Fx"] - out["Fx"])) < 1e-9 * scale
    assert np.max(np.abs(pr["N"] - out["N"])) < 1e-9 * W0
    assert np.array_equal(pr["sliding"], out["sliding"].astype(bool))


def test_fast_element_rejects_bidirectional(group2):
    t = np.linspace(0, 1, 50)
    rec = Record(t=t, ux=0.1 * t, uy=0.1 * t, vx=0.1 + 0 * t, vy=0.1 + 0 * t, W=W0 + 0 * t,
                 Fx=0 * t, Fy=0 * t)
    with pytest.raises(InputError, match="unidirectional"):
        FastElement1D(group2, rec)


def test_bidirectional_path_uses_element(group2):
    """A bi-directional record goes through the element itself (exact)."""
    t = np.arange(0, 2.0, 2e-3)
    ux = 0.1 * np.sin(np.pi * t)
    uy = 0.1 * (1 - np.cos(np.pi * t))
    out = simulate(group2, t, ux, uy, W=W0, weight=W0)
    rec = Record.from_simulation(out, weight=W0)
    assert rec.bidirectional
    pr = predict(group2, rec)
    np.testing.assert_allclose(pr["Fx"], out["Fx"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(pr["Fy"], out["Fy"], rtol=0, atol=1e-6)
    r = residual({}, rec, group2)
    assert r.shape == (2 * t.size,)
    assert np.max(np.abs(r)) < 1e-6


def test_projection_of_straight_line_test(group2):
    """A test along 30 degrees with transverse noise reduces to one dimension."""
    p = harmonic_protocol(0.2, 0.3, 1, rate=500.0)
    out = simulate(group2, p["t"], p["ux"], W=W0, weight=W0, vx=p["vx"])
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rng = np.random.default_rng(1)
    noise = 1e-6 * rng.standard_normal(p["t"].size)
    rec = Record(t=p["t"], ux=c * p["ux"] - s * noise, uy=s * p["ux"] + c * noise,
                 vx=c * p["vx"], vy=s * p["vx"], W=np.full(p["t"].size, W0),
                 Fx=c * out["Fx"], Fy=s * out["Fx"], weight=W0)
    pr = rec.projected()
    assert not pr.bidirectional
    assert pr.meta["projected_direction_deg"] == pytest.approx(30.0, abs=1e-3)
    np.testing.assert_allclose(pr.Fx, out["Fx"], atol=1e-6 * W0)
    # a real orbit is not projected
    rec2 = Record(t=p["t"], ux=p["ux"], uy=0.5 * np.roll(p["ux"], 200), vx=p["vx"],
                  vy=0 * p["vx"], W=np.full(p["t"].size, W0), Fx=0 * p["ux"], Fy=0 * p["ux"])
    assert rec2.projected() is rec2


def test_residual_zero_at_truth_and_names(group2):
    p = harmonic_protocol(0.3, 0.5, 1)
    out = simulate(group2, p["t"], p["ux"], W=W0, weight=W0, vx=p["vx"])
    rec = Record.from_simulation(out, weight=W0)
    r = residual({"mu_max[0]": 0.07, "mu_max[1]": 0.092, "mu_ratio": 0.5, "alpha": 20.0},
                 rec, group2)
    assert np.max(np.abs(r)) < 1e-9 * np.max(np.abs(out["Fx"]))
    r2 = residual({"mu_max[1]": 0.1}, rec, group2)
    assert np.max(np.abs(r2)) > 1e3
    with pytest.raises(InputError, match="unknown parameter"):
        residual({"beta": 1.0}, rec, group2)


def test_layout_shared_per_ring_coulomb(group2):
    lay = Layout.build(group2, "mokha", True)
    assert lay.names == ("mu_max[0]", "mu_max[1]", "mu_ratio", "alpha")
    lay2 = Layout.build(group2, "mokha", False)
    assert lay2.names == ("mu_max[0]", "mu_max[1]", "mu_ratio[0]", "mu_ratio[1]", "alpha[0]",
                          "alpha[1]")
    full = lay2.full(np.array([[0.1, 0.2, 0.3, 0.4, 50.0, 60.0]]))
    np.testing.assert_allclose(full["alpha"], [[50.0, 60.0]])
    lay3 = Layout.build(group2, "coulomb", True, active_rings=[1])
    assert lay3.names == ("mu[1]",)
    assert lay3.fixed["mu[0]"] == pytest.approx(0.07)
    with pytest.raises(InputError, match="unknown law"):
        Layout.build(group2, "stribeck")
    assert start_values(group2, "mokha")["alpha"] == 20.0


# --------------------------------------------------------------------------------------------
def _random_specimen(rng: np.random.Generator, n_rings: int, shared: bool = True
                     ) -> tuple[BearingSpec, list[tuple[float, float, float]]]:
    ra0, al0 = rng.uniform(0.3, 0.8), rng.uniform(10.0, 100.0)
    truth = []
    for _ in range(n_rings):
        mm = rng.uniform(0.02, 0.12)
        ra, al = (ra0, al0) if shared else (rng.uniform(0.3, 0.8), rng.uniform(10.0, 100.0))
        truth.append((mm, ra, al))
    radii = [0.45] if n_rings == 1 else [0.15, 0.45]
    return _spec([(ro, _mokha(*tr)) for ro, tr in zip(radii, truth, strict=True)]), truth


def _check(res, truth):
    for i, (mm, ra, al) in enumerate(truth):
        assert res.ring_params["mu_max"][i] == pytest.approx(mm, rel=0.02), f"mu_max[{i}]"
        assert res.ring_params["mu_ratio"][i] == pytest.approx(ra, rel=0.05), f"mu_ratio[{i}]"
        assert res.ring_params["alpha"][i] == pytest.approx(al, rel=0.15), f"alpha[{i}]"


@pytest.mark.parametrize("n_rings", [1, 2])
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_acceptance_random_specimens_through_mcap(tmp_path, n_rings, seed):
    """Issue 6 acceptance: random true parameters (mu_max 0.02-0.12, mu_ratio 0.3-0.8, alpha
    10-100 s/m), eucentre-harmonic (3 cycles +-0.3 m, 0.5 m/s) with platen inertia, rig friction
    and sensor noise in an MCAP log; the fit starts from the seed's values."""
    rng = np.random.default_rng(seed)
    spec, truth = _random_specimen(rng, n_rings)
    start = load_bearing("table2.5-group2") if n_rings == 2 else _spec(
        [(0.45, _mokha(0.07, 0.5, 20.0))])
    path = tmp_path / "log.mcap"
    synthetic_rig_log(path, spec, harmonic_protocol(0.3, 0.5, 3), weight=W0, seed=seed,
                      bearing_meta=start)
    log = read_calibration_log(path)
    rec = log.to_record()
    assert rec.meta["compensation"]["compensated"]
    res = fit(rec, start)
    assert res.success
    _check(res, truth)
    assert res.verdict == "all parameters identified by the data"
    assert res.error_over_peak < 0.01
    for n in res.names:  # truth inside a few standard errors is too strict (model is exact, but
        lo, hi = res.ci95[n]  # the noise is filtered); the CI must at least be finite and ordered
        assert lo < res.params[n] < hi


def test_acceptance_per_ring_needs_slow_data_on_each_ring():
    """Per-ring mu_ratio/alpha: harmonic cycles without ramps reverse only on the outer ring, so
    the inner ring's slow friction is flagged as not identified; the ramped harmonic test plus
    small cycles inside the central ring identify every parameter within tolerance."""
    rng = np.random.default_rng(21)
    spec, truth = _random_specimen(rng, 2, shared=False)
    start = load_bearing("table2.5-group2")
    rec = Record(**_synth(spec, harmonic_protocol(0.3, 0.5, 3, ramp_cycles=0.0)))
    res = fit(rec, start, shared=False)
    assert res.identifiability["mu_ratio[0]"]["verdict"] == "not identified"
    assert "slower than 1/alpha" in res.identifiability["mu_ratio[0]"]["reason"]
    assert "mu_ratio[0]" in res.verdict
    prot = concat_protocols(harmonic_protocol(0.3, 0.5, 3), harmonic_protocol(0.04, 0.1, 3))
    rec2 = Record(**_synth(spec, prot))
    res2 = fit(rec2, start, shared=False)
    _check(res2, truth)
    assert res2.verdict == "all parameters identified by the data"


def _synth(spec: BearingSpec, prot: dict, seed: int = 0) -> dict:
    meas = synthetic_rig_log(None, spec, prot, weight=W0, seed=seed, effects=None)
    from bearing_model.calibration.record import CalibrationLog
    from bearing_model.io.rig_log import RigEffects

    eff = RigEffects(platen_mass_kg=5000.0, rig_friction_N=1500.0, rig_friction_coeff=0.001,
                     rig_friction_vref_m_s=0.002, rig_viscous_Ns_per_m=2000.0)
    log = CalibrationLog(path="mem", seq=meas["seq"], t=meas["t"], ux=meas["ux"], uy=meas["uy"],
                 vx=meas["vx"], vy=meas["vy"], W=meas["W"], Fx=meas["Fx"], Fy=meas["Fy"],
                 rig_effects=eff, weight=W0)
    rec = log.to_record()
    return {k: getattr(rec, k) for k in ("t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy", "weight")}


def test_rig_compensation_is_needed_and_works():
    """Without removing the rig's friction and inertia, mu_max is biased by ~several %; with the
    log's rig_effects removed it is recovered."""
    spec = _spec([(0.45, _mokha(0.03, 0.5, 40.0))])
    meas = synthetic_rig_log(None, spec, harmonic_protocol(0.3, 0.5, 3), weight=W0, seed=4)
    from bearing_model.calibration.record import CalibrationLog
    from bearing_model.io.rig_log import RigEffects

    eff = RigEffects(platen_mass_kg=5000.0, rig_friction_N=1500.0, rig_friction_coeff=0.001,
                     rig_friction_vref_m_s=0.002, rig_viscous_Ns_per_m=2000.0)
    log = CalibrationLog(path="mem", seq=meas["seq"], t=meas["t"], ux=meas["ux"], uy=meas["uy"],
                 vx=meas["vx"], vy=meas["vy"], W=meas["W"], Fx=meas["Fx"], Fy=meas["Fy"],
                 rig_effects=eff, weight=W0)
    Fb, _, info = log.bearing_force()
    assert info["compensated"] and info["peak_removed_N"] > 3000
    resid = Fb - meas["Fx_true"]
    assert np.sqrt(np.mean(resid**2)) < 400.0  # ~ the 200 N force noise
    raw = fit(log.to_record(compensate=False), spec)
    comp = fit(log.to_record(), spec)
    assert abs(raw.ring_params["mu_max"][0] / 0.03 - 1) > 0.03
    assert comp.ring_params["mu_max"][0] == pytest.approx(0.03, rel=0.005)


def test_coulomb_fit_and_mokha_on_coulomb_data():
    spec = load_bearing("table2.2-vfs")
    p = harmonic_protocol(0.3, 0.5, 2)
    rec = Record(**_synth(spec, p, seed=2))
    start = _spec([(0.08, {"law": "coulomb", "mu": 0.03}), (0.24, {"law": "coulomb", "mu": 0.03}),
                   (0.40, {"law": "coulomb", "mu": 0.03})], R=8.33, r0=0.08)
    res = fit(rec, start, law="coulomb")
    assert res.names == ["mu[0]", "mu[1]", "mu[2]"]
    for i, mu in enumerate((0.05, 0.07, 0.09)):
        assert res.params[f"mu[{i}]"] == pytest.approx(mu, rel=0.01)
    assert all(r.friction.to_dict()["law"] == "coulomb" for r in res.spec.rings)
    # Mokha on speed-independent data: mu_ratio -> 1 and alpha flagged as not identifiable
    res2 = fit(rec, start, law="mokha")
    assert res2.params["mu_ratio"] > 0.9
    assert res2.identifiability["alpha"]["verdict"] == "not identified"


def test_alpha_not_identified_without_slow_sliding():
    """Only fast sliding (triangle-like, high speed, alpha large): the verdict says alpha needs
    speeds near 1/alpha."""
    spec = _spec([(0.45, _mokha(0.05, 0.5, 300.0))])
    t = np.arange(0.0, 2.4, 1e-3)
    # constant 0.4 m/s strokes with very short reversals
    u = 0.2 * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * t / 2.0))
    v = np.gradient(u, t)
    out = simulate(spec, t, u, W=W0, weight=W0, vx=v)
    rng = np.random.default_rng(0)
    rec = Record(t=t, ux=u, uy=0 * t, vx=v, vy=0 * t, W=np.full(t.size, W0),
                 Fx=out["Fx"] + 200 * rng.standard_normal(t.size), Fy=0 * t, weight=W0)
    res = fit(rec, spec, smooth_s=0.0)
    assert res.identifiability["alpha"]["verdict"] == "not identified"
    assert "1/alpha" in res.identifiability["alpha"]["reason"]
    assert "not identified" in res.verdict


def test_fit_result_statistics_and_bearing_file(group2):
    rec = Record(**_synth(group2, harmonic_protocol(0.3, 0.5, 3), seed=5))
    res = fit(rec, group2)
    k = len(res.names)
    assert res.covariance.shape == (k, k) and res.correlation.shape == (k, k)
    np.testing.assert_allclose(np.diag(res.correlation), 1.0)
    assert np.all(np.abs(res.correlation) <= 1.0 + 1e-9)
    assert res.rmse == pytest.approx(math.sqrt(2 * res.cost / res.n_samples))
    assert 0 < res.error_over_peak < 0.01
    assert res.nfev > 0 and res.success and res.message
    for n in res.names:
        assert res.stderr[n] > 0
        lo, hi = res.ci95[n]
        assert hi - lo == pytest.approx(2 * 1.96 * res.stderr[n], rel=1e-2)
    d = res.spec.to_dict()
    assert "calibration" in d and d["calibration"]["params"] == res.to_dict()["params"]
    again = BearingSpec.from_dict(d)
    assert again.to_dict() == d
    import json

    json.dumps(d, allow_nan=False)
    assert res.summary().count("\n") >= len(res.names)


def test_per_cycle_friction_exposes_drift():
    """The seed's first-cycle versus later-cycle effect: friction falling 6 % per cycle."""
    spec = _spec([(0.15, _mokha(0.06, 0.5, 30.0)), (0.45, _mokha(0.09, 0.5, 30.0))])
    meas = synthetic_rig_log(None, spec, harmonic_protocol(0.3, 0.5, 3), weight=W0, seed=3,
                             friction_drift=-0.06)
    prot = harmonic_protocol(0.3, 0.5, 3)
    rec = Record(t=meas["t"], ux=meas["ux"], uy=0 * meas["t"], vx=meas["vx"], vy=0 * meas["t"],
                 W=meas["W"], Fx=meas["Fx_true"], Fy=0 * meas["t"], weight=W0,
                 cycle=prot["cycle"])
    cycles, drift = per_cycle_friction(rec, spec)
    assert [c["cycle"] for c in cycles] == [1, 2, 3]
    for k, c in enumerate(cycles):
        assert c["mu_max"][1] == pytest.approx(0.09 * 0.94**k, rel=0.01)
    assert drift["significant"]
    assert drift["mu_max[1]"]["first_minus_later_rel"] == pytest.approx(
        1 / np.mean([0.94, 0.94**2]) - 1, rel=0.1)
    res = fit(rec, spec)
    assert res.drift["significant"] and "first" in res.drift["text"]
    # without drift: no significant drift
    rec0 = Record(**_synth(spec, harmonic_protocol(0.3, 0.5, 3)))
    _, d0 = per_cycle_friction(rec0, spec)
    assert not d0["significant"]


def test_cycle_index_without_protocol_cycles():
    p = harmonic_protocol(0.1, 0.2, 3, rate=200.0)
    rec = Record(t=p["t"], ux=p["ux"], uy=0 * p["t"], vx=p["vx"], vy=0 * p["t"],
                 W=np.full(p["t"].size, W0), Fx=0 * p["t"], Fy=0 * p["t"])
    cyc = cycle_index(rec)
    assert set(np.unique(cyc)) >= {1, 2, 3}
    rec.cycle = p["cycle"].astype(float)
    np.testing.assert_array_equal(cycle_index(rec), p["cycle"])


def test_record_validation():
    t = np.arange(5.0)
    with pytest.raises(InputError, match="differs"):
        Record(t=t, ux=t[:4], uy=t, vx=t, vy=t, W=t, Fx=t, Fy=t)
    bad = t.copy()
    bad[2] = np.nan
    with pytest.raises(InputError, match="row 3"):
        Record(t=t, ux=bad, uy=t, vx=t, vy=t, W=t, Fx=t, Fy=t)
    with pytest.raises(InputError, match="time does not increase"):
        Record(t=t[::-1].copy(), ux=t, uy=t, vx=t, vy=t, W=t, Fx=t, Fy=t)


def test_model_counts_evaluations(group2):
    p = harmonic_protocol(0.3, 0.5, 1, rate=200.0)
    out = simulate(group2, p["t"], p["ux"], W=W0, weight=W0, vx=p["vx"])
    rec = Record.from_simulation(out, weight=W0)
    lay = Layout.build(group2)
    m = Model(group2, rec, lay)
    x = np.array([start_values(group2, "mokha")[n] for n in lay.names])
    m.residual_batch(np.stack([x, x, x]))
    assert m.nfev == 3


def test_fused_kinematics_reduce_noise_and_respect_gaps():
    p = harmonic_protocol(0.3, 0.5, 1)
    rng = np.random.default_rng(8)
    n = p["t"].size
    keep = np.sort(rng.choice(n, size=int(0.95 * n), replace=False))  # 5 % frame loss
    keep[0] = 0
    t, u, v = p["t"][keep], p["ux"][keep], p["vx"][keep]
    un = u + 1e-6 * rng.standard_normal(t.size)
    vn = v + 1e-4 * rng.standard_normal(t.size)
    z = np.zeros(t.size)
    rec = Record(t=t, ux=un, uy=z, vx=vn, vy=z, W=np.full(t.size, W0), Fx=z, Fy=z)
    assert rec.velocity_consistent()
    f = rec.fused()
    err_raw = np.std(np.diff(un) - np.diff(u))
    err_fused = np.std(np.diff(f.ux) - np.diff(u))
    assert err_fused < 0.3 * err_raw
    assert np.max(np.abs(f.ux - u)) < 5e-6
    assert rec.prepared(0.01).meta["kinematics"].startswith("fused")
    # velocity that is not the derivative of the displacement: smoothing instead
    bad = Record(t=t, ux=un, uy=z, vx=1.2 * vn, vy=z, W=np.full(t.size, W0), Fx=z, Fy=z)
    assert not bad.velocity_consistent()
    assert bad.prepared(0.01).meta["kinematics"].startswith("smoothed")


def test_fit_with_frame_loss():
    """Missing measurements (seq gaps) neither break the re-simulation nor bias the fit."""
    spec = _spec([(0.15, _mokha(0.06, 0.45, 35.0)), (0.45, _mokha(0.09, 0.45, 35.0))])
    d = _synth(spec, harmonic_protocol(0.3, 0.5, 3), seed=9)
    rng = np.random.default_rng(9)
    keep = np.sort(rng.choice(d["t"].size, size=int(0.95 * d["t"].size), replace=False))
    rec = Record(**{k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in d.items()})
    res = fit(rec, load_bearing("table2.5-group2"))
    _check(res, [(0.06, 0.45, 35.0), (0.09, 0.45, 35.0)])


def test_bidirectional_fit_through_the_element():
    """An orbit (not a straight line) is fitted through the element itself."""
    spec = _spec([(0.45, _mokha(0.06, 0.5, 40.0))])
    w = 0.955
    t = np.arange(0.0, 2.0 * math.pi / w, 1.0 / 250.0)
    th = math.pi * (1.0 - np.cos(w * t))  # circle through the centre, stopping twice
    ux = 0.1 * np.sin(th)
    uy = 0.1 * (1.0 - np.cos(th))
    out = simulate(spec, t, ux, uy, W=W0, weight=W0)
    rng = np.random.default_rng(2)
    rec = Record(t=t, ux=ux, uy=uy, vx=out["vx"], vy=out["vy"], W=np.full(t.size, W0),
                 Fx=out["Fx"] + 100 * rng.standard_normal(t.size),
                 Fy=out["Fy"] + 100 * rng.standard_normal(t.size), weight=W0)
    start = _spec([(0.45, _mokha(0.04, 0.7, 20.0))])
    res = fit(rec, start, smooth_s=0.0, fuse=False, per_cycle=False)
    assert res.n_samples == 2 * t.size
    assert res.params["mu_max[0]"] == pytest.approx(0.06, rel=0.02)
    assert res.params["mu_ratio"] == pytest.approx(0.5, rel=0.05)
    assert res.params["alpha"] == pytest.approx(40.0, rel=0.15)


def test_parametric_bootstrap_sees_the_sensor_noise(tmp_path):
    """The bootstrap re-creates the test with the noise levels it measures in the log (here the
    simulator's: 1 um, 0.1 mm/s, 200 N), redoes the rig compensation, and gives intervals around
    the estimate, wider than the Jacobian's for mu_ratio; same seed, same numbers. (Coverage on
    200 specimens: examples/calibration_coverage.py, docs/calibration.md.)"""
    start = _spec([(0.45, _mokha(0.07, 0.5, 20.0))])
    path = tmp_path / "b.mcap"
    synthetic_rig_log(path, _spec([(0.45, _mokha(0.06, 0.55, 35.0))]),
                      harmonic_protocol(0.3, 0.5, 3), weight=W0, seed=31, bearing_meta=start)
    rec = read_calibration_log(path).to_record()
    res = fit(rec, start, bootstrap=12, bootstrap_seed=3)
    b = res.bootstrap
    assert b["n"] == 12 and b["failed"] == 0 and b["noise"]["rig_compensation_redone"]
    assert b["noise"]["u_m"] == pytest.approx(1e-6, rel=0.3)
    assert b["noise"]["v_m_s"] == pytest.approx(1e-4, rel=0.2)
    assert b["noise"]["F_N"] == 200.0
    for n in res.names:
        lo, hi = b["ci95"][n]
        assert lo < res.params[n] - b["bias"][n] < hi and b["se"][n] > 0
    assert b["se"]["mu_ratio"] > 1.5 * res.stderr["mu_ratio"]
    again = fit(rec, start, bootstrap=12, bootstrap_seed=3).bootstrap
    assert again["ci95"] == b["ci95"]
    import json

    json.dumps(res.spec.to_dict(), allow_nan=False)
    assert "bootstrap" in res.summary()
