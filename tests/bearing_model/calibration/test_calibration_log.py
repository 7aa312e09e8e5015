"""Rig MCAP logs (docs/rig-log-format.md): round trip, rig compensation, and one-line errors for
every bad log named in issue 6 (missing topics, truncated file, inconsistent units, too little
sliding) and a few more."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bearing_model import load_bearing
from bearing_model.calibration.record import read_calibration_log
from bearing_model.calibration.synthetic import harmonic_protocol, synthetic_rig_log
from bearing_model.errors import InputError
from bearing_model.io.rig_log import (
    FORMAT_VERSION,
    MEASUREMENT_TOPIC,
    SETPOINT_TOPIC,
    RigEffects,
    write_rig_log,
)

W0 = 785e3


@pytest.fixture(scope="module")
def meas():
    spec = load_bearing("table2.5-group2")
    return synthetic_rig_log(None, spec, harmonic_protocol(0.3, 0.5, 1, rate=500.0), seed=1)


def _write(path, meas, **kw):
    m = {k: v for k, v in meas.items() if k != "Fx_true"}
    for k in kw.pop("drop", ()):
        m.pop(k)
    for k, f in kw.pop("scale", {}).items():
        m[k] = m[k] * f
    md = kw.pop("metadata", {"bearing": {"name": "g2", "weight_N": repr(W0), "json": json.dumps(
        load_bearing("table2.5-group2").to_dict())},
        "rig_effects": RigEffects(platen_mass_kg=5000.0, rig_friction_N=1500.0).to_metadata()})
    write_rig_log(path, m, metadata=md, **kw)
    return path


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_round_trip(tmp_path, meas):
    p = _write(tmp_path / "ok.mcap", meas, setpoint={"seq": meas["seq"], "t": meas["t"],
                                                     "ux": meas["ux"], "uy": meas["uy"],
                                                     "W": meas["W"], "cycle": meas["seq"] // 100})
    log = read_calibration_log(p)
    assert not log.truncated
    assert log.n == meas["t"].size
    for k in ("t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy"):
        np.testing.assert_array_equal(getattr(log, k), meas[k])
    np.testing.assert_array_equal(log.extra["temperature"], meas["temperature"])
    np.testing.assert_array_equal(log.cycle, meas["seq"] // 100)
    assert log.weight == W0
    assert log.bearing["pad_radius"] == 0.1
    assert log.rig_effects == RigEffects(platen_mass_kg=5000.0, rig_friction_N=1500.0)
    assert log.metadata["vfs_rig_log"]["format_version"] == FORMAT_VERSION
    assert log.dt == pytest.approx(2e-3)


def test_reader_follows_the_python_mcap_reader(tmp_path, meas):
    """The file is a standard MCAP: the stock reader sees the same topics and messages."""
    from mcap.reader import make_reader

    p = _write(tmp_path / "ok.mcap", meas)
    with open(p, "rb") as fh:
        r = make_reader(fh)
        summary = r.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        n = sum(1 for _ in r.iter_messages(topics=[MEASUREMENT_TOPIC]))
    assert MEASUREMENT_TOPIC in topics
    assert n == meas["t"].size


def test_unordered_and_duplicate_seq(tmp_path, meas):
    m = {k: v for k, v in meas.items() if k != "Fx_true"}
    order = np.r_[np.arange(10, m["t"].size), np.arange(10), [5]]
    m = {k: v[order] for k, v in m.items()}
    write_rig_log(tmp_path / "u.mcap", m)
    log = read_calibration_log(tmp_path / "u.mcap")
    np.testing.assert_array_equal(log.seq, np.arange(meas["t"].size))


def test_compensation_removes_inertia_and_rig_friction(tmp_path):
    spec = load_bearing("table2.5-group2")
    eff = RigEffects(platen_mass_kg=8000.0, rig_friction_N=3000.0, rig_friction_coeff=0.002,
                     rig_friction_vref_m_s=0.002, rig_viscous_Ns_per_m=5000.0, noise_F_N=100.0,
                     noise_u_m=1e-6, noise_v_m_s=1e-4, noise_W_N=500.0)
    m = synthetic_rig_log(tmp_path / "c.mcap", spec, harmonic_protocol(0.3, 0.5, 1), effects=eff)
    log = read_calibration_log(tmp_path / "c.mcap")
    assert log.rig_effects == RigEffects(**{k: getattr(eff, k) for k in vars(eff)})
    fb, _, info = log.bearing_force()
    raw_err = np.sqrt(np.mean((log.Fx - m["Fx_true"]) ** 2))
    err = np.sqrt(np.mean((fb - m["Fx_true"]) ** 2))
    assert raw_err > 5e3
    assert err < 250.0
    assert info["compensated"] and info["effects"]["platen_mass_kg"] == 8000.0
    fx, _, info2 = log.bearing_force(compensate=False)
    np.testing.assert_array_equal(fx, log.Fx)
    assert info2 == {"compensated": False, "reason": "disabled"}


def test_no_rig_effects_means_no_compensation(tmp_path, meas):
    p = _write(tmp_path / "n.mcap", meas, metadata={})
    log = read_calibration_log(p)
    assert log.rig_effects is None and log.bearing is None
    rec = log.to_record()
    assert rec.meta["compensation"]["reason"] == "log has no rig_effects"


# --------------------------------------------------------------------------------------------
def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found") as e:
        read_calibration_log(tmp_path / "nope.mcap")
    _one_line(e)


def test_not_an_mcap_file(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_text("t,ux\n0,0\n")
    with pytest.raises(InputError, match="not a readable MCAP") as e:
        read_calibration_log(p)
    _one_line(e)


def test_missing_measurement_topic(tmp_path, meas):
    p = _write(tmp_path / "m.mcap", meas, topics=[SETPOINT_TOPIC],
               setpoint={"seq": meas["seq"], "t": meas["t"], "ux": meas["ux"], "uy": meas["uy"],
                         "W": meas["W"]})
    with pytest.raises(InputError, match="missing topic '/rig/measurement'") as e:
        read_calibration_log(p)
    assert "/rig/setpoint" in _one_line(e)


def test_missing_field(tmp_path, meas):
    p = _write(tmp_path / "f.mcap", meas, drop=["Fx"])
    with pytest.raises(InputError, match="lack field 'Fx'") as e:
        read_calibration_log(p)
    assert e.value.field == "Fx"
    _one_line(e)


@pytest.mark.parametrize("how", ["no-footer", "cut"])
def test_truncated_file(tmp_path, meas, how):
    p = tmp_path / "t.mcap"
    if how == "no-footer":
        _write(p, meas, finish=False, chunk_size=4096)
    else:
        _write(p, meas, chunk_size=4096)
        data = p.read_bytes()
        p.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(InputError, match="truncated MCAP") as e:
        read_calibration_log(p)
    msg = _one_line(e)
    assert "--allow-truncated" in msg
    log = read_calibration_log(p, allow_truncated=True)
    assert log.truncated
    assert 0 < log.n < meas["t"].size
    np.testing.assert_array_equal(log.seq, np.arange(log.n))  # a prefix, nothing invented


def test_truncated_to_nothing(tmp_path, meas):
    p = _write(tmp_path / "t.mcap", meas)
    p.write_bytes(p.read_bytes()[:40])
    with pytest.raises(InputError) as e:
        read_calibration_log(p, allow_truncated=True)
    _one_line(e)


@pytest.mark.parametrize(
    "scale, field, text",
    [({"ux": 1000.0, "uy": 1000.0}, "ux", "mm"),
     ({"vx": 1000.0, "vy": 1000.0}, "vx", "time derivative"),
     ({"vx": 1e-3, "vy": 1e-3}, "vx", "time derivative"),
     ({"Fx": 1e-3, "Fy": 1e-3}, "Fx", "kN"),
     ({"W": 1e-3}, "Fx", "same unit"),
     ({"W": -1.0}, "W", "compression")],
)
def test_inconsistent_units(tmp_path, meas, scale, field, text):
    p = _write(tmp_path / "u.mcap", meas, scale=scale)
    with pytest.raises(InputError, match="inconsistent units") as e:
        read_calibration_log(p)
    assert e.value.field == field
    assert text in _one_line(e)


def test_declared_units_must_be_si(tmp_path, meas):
    """A writer that declares its units in the schema (as rig_bridge does) is checked."""
    from mcap.writer import Writer

    p = tmp_path / "d.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        sch = {"type": "object", "properties": {"ux": {"type": "number", "unit": "mm"}}}
        sid = w.register_schema("vfs_rig.Measurement", "jsonschema", json.dumps(sch).encode())
        ch = w.register_channel(MEASUREMENT_TOPIC, "json", sid)
        for i in range(20):
            msg = {k: float(meas[k][i]) for k in ("t", "ux", "uy", "vx", "vy", "W", "Fx", "Fy")}
            msg["seq"] = i
            w.add_message(ch, i * 1000, json.dumps(msg).encode(), i * 1000)
        w.finish()
    with pytest.raises(InputError, match="declares 'ux' in 'mm'") as e:
        read_calibration_log(p)
    _one_line(e)


def test_non_finite_value(tmp_path, meas):
    m = dict(meas)
    m["Fx"] = m["Fx"].copy()
    m["Fx"][7] = np.nan
    p = _write(tmp_path / "nan.mcap", m)
    with pytest.raises(InputError, match="row 7") as e:
        read_calibration_log(p)
    _one_line(e)


def test_unsupported_format_version(tmp_path, meas):
    p = _write(tmp_path / "v.mcap", meas, metadata={"vfs_rig_log": {"format_version": "2"}})
    with pytest.raises(InputError, match="format_version") as e:
        read_calibration_log(p)
    _one_line(e)


def test_too_little_sliding(tmp_path):
    spec = load_bearing("table2.5-group2")
    p = tmp_path / "s.mcap"
    synthetic_rig_log(p, spec, harmonic_protocol(0.001, 0.0005, 1, rate=200.0))
    log = read_calibration_log(p)
    with pytest.raises(InputError, match="too little sliding") as e:
        log.check_sliding()
    _one_line(e)


def test_bad_rig_effects_value(tmp_path, meas):
    p = _write(tmp_path / "e.mcap", meas, metadata={"rig_effects": {"platen_mass_kg": "heavy"}})
    with pytest.raises(InputError, match="rig_effects.platen_mass_kg") as e:
        read_calibration_log(p)
    _one_line(e)


def _rig_and_dummy():
    """A rig's effects (6000 kg, 2000 N + 0.0015 W, 3 mm/s, 3000 Ns/m, sensor noise) and a
    frictionless flat dummy bearing for empty runs."""
    from bearing_model import BearingSpec

    eff = RigEffects(platen_mass_kg=6000.0, rig_friction_N=2000.0, rig_friction_coeff=0.0015,
                     rig_friction_vref_m_s=0.003, rig_viscous_Ns_per_m=3000.0, noise_u_m=1e-6,
                     noise_v_m_s=1e-4, noise_F_N=200.0, noise_W_N=1000.0)
    dummy = BearingSpec.from_dict({"radius_of_curvature": None, "pad_radius": 0.1,
                                   "rings": [{"outer_radius": 0.45, "friction": {
                                       "law": "coulomb", "mu": 0.0}}], "k_init": 1e9})
    return eff, dummy


@pytest.mark.parametrize("ripple", [0.01, 0.3])
def test_empty_run_separates_load_proportional_friction_only_if_w_varies(tmp_path, ripple):
    """F0 and c_W are told apart when W varies (ripple +-30 %); at a nearly constant load the
    whole rig friction goes to F0 (flagged), exact at that load (the non-negative fit)."""
    from bearing_model.calibration.rig_effects import W_SPREAD_FOR_CW, estimate_rig_effects

    eff, dummy = _rig_and_dummy()
    p = tmp_path / "empty.mcap"
    synthetic_rig_log(p, dummy, harmonic_protocol(0.2, 0.4, 2), effects=eff, seed=5,
                      write_effects=False, W_ripple=ripple)
    est, stats = estimate_rig_effects(read_calibration_log(p))
    assert est.platen_mass_kg == pytest.approx(6000.0, rel=0.02)
    assert est.rig_viscous_Ns_per_m == pytest.approx(3000.0, rel=0.05)
    if ripple > W_SPREAD_FOR_CW:
        assert stats["friction_coeff_identified"] == 1.0
        assert est.rig_friction_N == pytest.approx(2000.0, rel=0.03)
        assert est.rig_friction_coeff == pytest.approx(0.0015, rel=0.03)
    else:
        assert stats["friction_coeff_identified"] == 0.0 and est.rig_friction_coeff == 0.0
        assert est.rig_friction_N == pytest.approx(2000.0 + 0.0015 * W0, rel=0.01)
    assert stats["friction_at_median_W_N"] == pytest.approx(2000.0 + 0.0015 * W0, rel=0.03)


def test_empty_run_characterises_the_rig(tmp_path):
    """A real rig's effects from an empty run (frictionless flat dummy): the estimate removes
    them from a specimen run as well as the simulator's own description does."""
    from bearing_model import BearingSpec
    from bearing_model.calibration import fit
    from bearing_model.calibration.rig_effects import estimate_rig_effects
    from bearing_model.cli import main

    eff, dummy = _rig_and_dummy()
    empty = tmp_path / "empty.mcap"
    prot = harmonic_protocol(0.2, 0.4, 2)
    synthetic_rig_log(empty, dummy, prot, effects=eff, seed=5, write_effects=False)
    est, stats = estimate_rig_effects(read_calibration_log(empty))
    assert est.platen_mass_kg == pytest.approx(6000.0, rel=0.05)
    assert est.rig_friction_N + est.rig_friction_coeff * W0 == pytest.approx(2000.0 + 0.0015 * W0,
                                                                     rel=0.05)
    assert est.rig_viscous_Ns_per_m == pytest.approx(3000.0, rel=0.2)
    assert stats["rmse_N"] < 300.0
    spec = BearingSpec.from_dict({**load_bearing("table2.5-group2").to_dict(), "rings": [
        {"outer_radius": 0.15, "friction": {"law": "mokha", "mu_max": 0.05, "mu_ratio": 0.5,
                                            "alpha": 30.0}},
        {"outer_radius": 0.45, "friction": {"law": "mokha", "mu_max": 0.08, "mu_ratio": 0.5,
                                            "alpha": 30.0}}]})
    run = tmp_path / "run.mcap"
    synthetic_rig_log(run, spec, harmonic_protocol(0.3, 0.5, 3), effects=eff, seed=6,
                      write_effects=False)
    assert read_calibration_log(run).rig_effects is None
    out = tmp_path / "c.json"
    assert main(["calibrate", str(run), "--bearing", "table2.5-group2", "--out", str(out),
                 "--empty-run", str(empty)]) == 0
    d = json.loads(out.read_text())
    assert d["calibration"]["source"]["compensation"]["compensated"]
    src = d["calibration"]["source"]["rig_effects_source"]
    assert src["empty_run"] == str(empty.resolve()) and src["friction_coeff_identified"] == 0.0
    f = [r["friction"] for r in d["rings"]]
    assert f[0]["mu_max"] == pytest.approx(0.05, rel=0.02)
    assert f[1]["mu_max"] == pytest.approx(0.08, rel=0.02)
    assert f[0]["mu_ratio"] == pytest.approx(0.5, rel=0.05)
    assert f[0]["alpha"] == pytest.approx(30.0, rel=0.15)
    # without any compensation the rig's friction biases mu_max
    raw = fit(read_calibration_log(run).to_record(), spec)
    assert abs(raw.ring_params["mu_max"][0] / 0.05 - 1) > 0.02


def test_an_old_calibrated_file_s_compensation_block_reads(tmp_path):
    """A calibrated bearing file written before issue 27 named the removed effects by their
    short names, without ``version``: read through the migration, written back in the one
    spelling with ``version``."""
    from bearing_model.calibration.rig_effects import (
        compensation_effects,
        effects_from_compensation,
    )
    from bearing_model.io.rig_log import EUCENTRE_SIM_EFFECTS, RIG_EFFECTS_VERSION

    old = {"calibration": {"source": {"compensation": {
        "compensated": True, "rms_removed_N": 10.0, "peak_removed_N": 20.0,
        "effects": {"platen_mass": 5000.0, "friction_N": 1500.0, "friction_coeff": 0.001,
                    "friction_vref": 0.002, "viscous": 2000.0, "noise_u": 1e-6,
                    "noise_v": 1e-4, "noise_F": 200.0, "noise_W": 1000.0}}}}}
    p = tmp_path / "old-calibrated.json"
    p.write_text(json.dumps(old))
    comp = json.loads(p.read_text())["calibration"]["source"]["compensation"]
    eff = effects_from_compensation(comp)
    assert eff == EUCENTRE_SIM_EFFECTS
    new = compensation_effects(eff)
    assert new["version"] == RIG_EFFECTS_VERSION and "platen_mass" not in new
    assert new["platen_mass_kg"] == 5000.0
    assert effects_from_compensation({"compensated": True, "effects": new}) == eff
    bad = {"compensated": True, "effects": {"platen_mass": "heavy"}}
    with pytest.raises(InputError) as e:
        effects_from_compensation(bad)
    assert e.value.field == "compensation.effects.platen_mass_kg"
