"""``vfs calibrate --law ptv`` (issue 17) on synthetic heating specimens through the simulated
rig: the rig (platen inertia, rig friction, sensor noise, DBC quantisation, a lagged noisy
temperature sensor) on python-can's virtual bus, ``eucentre-harmonic`` replayed at 1 kHz on the
virtual clock (simulated time: the calibration's numbers, not the machine's timing) and logged
by the bridge. The ptv fit recovers mu_ref (2 %) and the rate (15 %); a Mokha fit of
the same log is biased by the heating (its numbers are printed: docs/calibration.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bearing_model import BearingSpec, load_bearing
from bearing_model.calibration import fit, harmonic_protocol
from bearing_model.calibration.ptv import fit_ptv, sensor_view
from bearing_model.calibration.record import Record, read_calibration_log
from bearing_model.cli import main
from bearing_model.simulate import simulate

W = 785398.0  # 25 MPa on the 0.1 m pad


def _specimen(seed: int) -> tuple[BearingSpec, list[float], float]:
    rng = np.random.default_rng(seed)
    d = load_bearing("table2.5-group2-ptv").to_dict()
    rate = float(rng.uniform(15.0, 60.0))
    mus = []
    for ring in d["rings"]:
        mu = float(rng.uniform(0.04, 0.11))
        ring["friction"].update(mu_ref=mu, rate=rate)
        mus.append(mu)
    d["name"] = f"ptv-random-{seed}"
    return BearingSpec.from_dict(d), mus, rate


def test_fit_ptv_recovers_the_truth_and_separates_heating():
    """Without the rig: the element's own history plus noise (fast; the thermal fit too)."""
    spec, mus, rate = _specimen(5)
    pr = harmonic_protocol(0.3, 0.5, 3)
    t = pr["t"]
    out = simulate(spec, t, pr["ux"], W=W, vx=pr["vx"])
    rng = np.random.default_rng(2)
    z = np.zeros(t.size)
    rec = Record(t=t, ux=pr["ux"], uy=z, vx=pr["vx"], vy=z, W=np.full(t.size, W),
                 Fx=out["Fx"] + 300.0 * rng.standard_normal(t.size), Fy=z, weight=W,
                 cycle=pr["cycle"])
    Tm = sensor_view(out["temperature"], t, 1.5) + 0.1 * rng.standard_normal(t.size)
    model = load_bearing("table2.5-group2")
    res = fit_ptv(rec, model, temperature=Tm)
    for i, mu in enumerate(mus):
        assert res.params[f"mu_ref[{i}]"] == pytest.approx(mu, rel=0.02)
    assert res.params["rate"] == pytest.approx(rate, rel=0.15)
    assert res.params["conductivity"] == pytest.approx(18.0, rel=0.05)
    assert res.params["tau"] == pytest.approx(1.5, rel=0.1)
    assert not res.flags
    last = res.cycles[-1]
    assert last["change"] < -0.03  # the friction falls as the surface heats ...
    assert abs(last["rest"]) < 0.005  # ... and the law explains it: heating, no rest
    # without the temperature channel the thermal properties stay the file's, flagged
    res2 = fit_ptv(rec, model)
    assert any("not identifiable" in f for f in res2.flags)
    assert res2.params["mu_ref[1]"] == pytest.approx(mus[1], rel=0.02)


rig_api = pytest.importorskip("rig_bridge.api")
rig_clock = pytest.importorskip("rig_bridge.clock")


@pytest.mark.integration
def test_calibrate_ptv_through_the_simulated_rig(tmp_path, capsys):
    """The log's bearing is the nominal ptv file (its p_ref and thermal properties; its friction
    is not the specimen's): mu_ref is recovered at that p_ref. From a Mokha file the reference
    pressure is the test's own (eucentre-harmonic: 1.227 MN, 39 MPa), mu_ref the friction there."""
    spec, mus, rate = _specimen(41)
    model = load_bearing("table2.5-group2")
    nominal = load_bearing("table2.5-group2-ptv")
    log_path = tmp_path / "run.mcap"
    summary = rig_api.run_simulated("eucentre-harmonic", log=log_path, bearing=nominal,
                                    specimen=spec, clock=rig_clock.VirtualClock())
    assert summary["end_reason"] == "completed"
    log = read_calibration_log(log_path)
    assert np.ptp(log.extra["temperature"]) > 20.0  # the specimen heated, the sensor saw it
    out = tmp_path / "cal.json"
    assert main(["calibrate", str(log_path), "--law", "ptv", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "heating" in printed
    d = json.loads(out.read_text())
    cal = BearingSpec.from_dict(d)
    for ring, mu in zip(cal.rings, mus, strict=True):
        f = ring.friction.to_dict()
        assert f["law"] == "ptv"
        assert f["mu_ref"] == pytest.approx(mu, rel=0.02)
        assert f["rate"] == pytest.approx(rate, rel=0.15)
    assert d["calibration"]["law"] == "ptv"
    # from the Mokha file: the friction at the test's pressure
    rec = log.to_record()
    ptv = fit_ptv(rec, model, temperature=log.extra["temperature"])
    p_test = log.weight / (np.pi * model.pad_radius**2)
    kp = 0.7 ** ((p_test - 25e6) / 50e6)
    assert ptv.fixed["p_ref"] == pytest.approx(p_test)
    for i, mu in enumerate(mus):
        assert ptv.params[f"mu_ref[{i}]"] == pytest.approx(mu * kp, rel=0.02)
    # the Mokha fit of the same log: biased by the heating (mu_max below the cold friction)
    mok = fit(rec, model)
    bias = [mok.params[f"mu_max[{i}]"] / (mu * kp) - 1.0 for i, mu in enumerate(mus)]
    print(f"Mokha-only fit bias on mu_max vs the true mu_ref: {[f'{b:+.1%}' for b in bias]}; "
          f"RMSE Mokha {mok.rmse:.0f} N vs ptv {ptv.rmse_N:.0f} N; ptv fit "
          f"{ptv.params}; cycles {ptv.cycles[-1]}")
    assert all(b < -0.05 for b in bias)
    assert mok.rmse > 2 * ptv.rmse_N


def test_drift_is_the_rest_not_heating():
    """A heating specimen whose friction also drifts (-3 % a cycle, transfer film): the per-cycle
    split gives the heating to the law and the drift to the rest."""
    from bearing_model.calibration import synthetic_rig_log

    spec, mus, rate = _specimen(7)
    pr = harmonic_protocol(0.3, 0.5, 3)
    meas = synthetic_rig_log(None, spec, pr, weight=W, friction_drift=-0.03, W_ripple=0.0)
    t = pr["t"]
    z = np.zeros(t.size)
    rng = np.random.default_rng(4)
    rec = Record(t=t, ux=pr["ux"], uy=z, vx=pr["vx"], vy=z, W=np.full(t.size, W),
                 Fx=meas["Fx_true"] + 300.0 * rng.standard_normal(t.size), Fy=z, weight=W,
                 cycle=pr["cycle"])
    res = fit_ptv(rec, load_bearing("table2.5-group2-ptv"))
    c3 = res.cycles[-1]
    assert c3["heating"] < -0.03  # the surface heats
    assert c3["rest"] == pytest.approx(0.97**2 - 1.0, abs=0.015)  # the drift, two cycles on
