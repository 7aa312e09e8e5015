"""A law defined only in tests/bearing_model/_test_law.py, registered with
``bearing_model.register_law``, reaches simulate (the compiled kernel), ``vfs simulate``,
calibration (``fit`` and ``vfs calibrate --law``), the OpenSees mapping, the native FMU's bake
and the pythonfmu slave, with no edit elsewhere."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_model import BearingSpec, register_law, simulate
from bearing_model.calibration import Record, fit
from bearing_model.calibration.model import calibration_laws, fittable_laws

sys.path.insert(0, str(Path(__file__).parent))
from _test_law import NAME, ExpDrop  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def law():
    remove = register_law(NAME, ExpDrop)
    yield
    remove()


def _spec(laws: list[dict]) -> BearingSpec:
    return BearingSpec.from_dict({
        "radius_of_curvature": 4.5, "pad_radius": 0.1, "activation_displacement": 1e-5,
        "rings": [{"outer_radius": r, "friction": f}
                  for r, f in zip((0.15, 0.45), laws, strict=True)]})


PLUGIN = [{"law": NAME, "mu_fast": 0.06, "drop": 0.03, "rate": 30.0},
          {"law": NAME, "mu_fast": 0.1, "drop": 0.06, "rate": 30.0}]
# the same curves as Mokha laws (kernel forms equal to the last bit)
MOKHA = [{"law": "mokha", "mu_max": 0.06, "mu_ratio": 0.5, "alpha": 30.0},
         {"law": "mokha", "mu_max": 0.1, "mu_ratio": 0.4, "alpha": 30.0}]


def _motion():
    t = np.linspace(0.0, 6.0, 3001)
    return t, 0.3 * np.sin(np.pi * t), 0.1 * np.sin(2 * np.pi * t / 3)


def test_registered_law_is_listed_where_laws_are_chosen():
    assert NAME in fittable_laws() and NAME in calibration_laws()
    from bearing_model.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--help"])
    assert exc.value.code == 0


def test_simulate_runs_the_law_on_the_kernel_as_its_mokha_twin():
    from bearing_model import fast
    from bearing_model.element import Params

    a, b = _spec(PLUGIN), _spec(MOKHA)
    assert [fast.kernel_form(r.friction) for r in a.rings] == \
        [fast.kernel_form(r.friction) for r in b.rings]
    if fast.unavailable_reason() is None:
        assert fast.applicable(Params(a, a.k_initial(1e6)))
    t, ux, uy = _motion()
    ra, rb = simulate(a, t, ux, uy, W=1e6), simulate(b, t, ux, uy, W=1e6)
    for key in ("Fx", "Fy", "N"):
        assert np.array_equal(ra[key], rb[key]), key


def test_vfs_simulate_reads_a_bearing_file_with_the_law(tmp_path):
    from bearing_model.cli import main

    bearing = tmp_path / "b.json"
    bearing.write_text(json.dumps(_spec(PLUGIN).to_dict()))
    t, ux, _ = _motion()
    hist = tmp_path / "h.csv"
    lines = (f"{float(a)!r},{float(b)!r}" for a, b in zip(t, ux, strict=True))
    hist.write_text("t,ux\n" + "\n".join(lines))
    out = tmp_path / "f.csv"
    assert main(["simulate", "--bearing", str(bearing), "--history", str(hist),
                 "--vertical-load", "1e6", "--out", str(out), "--quiet"]) == 0
    rows = out.read_text().splitlines()
    ref = simulate(_spec(PLUGIN), t, ux, W=1e6, vx=np.gradient(ux, t))
    assert len(rows) == t.size + 1
    head = rows[0].split(",")
    fx = np.array([float(r.split(",")[head.index("Fx")]) for r in rows[1:]])
    assert np.max(np.abs(fx - ref["Fx"])) <= 1e-6 * np.max(np.abs(ref["Fx"]))


def test_fit_recovers_the_laws_parameters_on_a_synthetic_record():
    truth = _spec(PLUGIN)
    t, ux, _ = _motion()
    vx = np.gradient(ux, t)
    F = simulate(truth, t, ux, W=1e6, vx=vx)["Fx"]
    z = np.zeros_like(t)
    rec = Record(t=t, ux=ux, uy=z, vx=vx, vy=z, Fx=np.asarray(F), Fy=z, W=np.full(t.size, 1e6))
    start = _spec([{"law": "coulomb", "mu": 0.07}] * 2)
    res = fit(rec, start, law=NAME, smooth_s=0.0, per_cycle=True)
    assert res.names == ["mu_fast[0]", "mu_fast[1]", "drop[0]", "drop[1]", "rate"]
    for i, ring in enumerate(PLUGIN):
        assert res.params[f"mu_fast[{i}]"] == pytest.approx(ring["mu_fast"], rel=1e-6)
    # the centre ring is crossed at high speed only: its drop is not seen (the Mokha fit of
    # this record finds any mu_ratio there alike); the outer ring's is
    assert res.params["drop[1]"] == pytest.approx(PLUGIN[1]["drop"], rel=1e-6)
    assert res.params["rate"] == pytest.approx(30.0, rel=1e-6)
    assert res.rmse <= 1e-3 * float(np.max(np.abs(F)))
    assert [r.friction.law for r in res.spec.rings] == [NAME, NAME]
    assert "mu_fast" in res.per_cycle[0]


def test_opensees_mapping_reads_the_law_object():
    from bearing_model.analysis.opensees import friction_material

    calls = []

    class Ops:
        def frictionModel(self, *args):  # noqa: N802 - OpenSees' name
            calls.append(args)

    friction_material(Ops(), 1, PLUGIN[0])  # type: ignore[arg-type]
    assert calls == [("VelDependent", 1, 0.03, 0.06, 30.0)]


def test_native_fmu_bake_takes_the_law_through_its_kernel_form():
    sys.path.insert(0, str(ROOT))
    from fmu_src.bake import fmu_parameters

    got = fmu_parameters(_spec(PLUGIN))
    ref = fmu_parameters(_spec(MOKHA))
    assert got.keys() == ref.keys()
    for k in ref:
        assert got[k] == pytest.approx(ref[k], rel=1e-15, abs=1e-18), k


def test_pythonfmu_slave_builds_its_bearing_with_the_law(tmp_path):
    """The pythonfmu slave, in this process (where the law is registered), loads a bearing
    file with the law and steps it like simulate."""
    pytest.importorskip("pythonfmu")
    sys.path.insert(0, str(ROOT / "fmu_src"))
    from vfs_bearing_fmu import VFSBearing

    bearing = tmp_path / "b.json"
    bearing.write_text(json.dumps(_spec(PLUGIN).to_dict()))
    s = VFSBearing(instance_name="plugin", resources=str(tmp_path))
    vr = {v.name: r for r, v in s.vars.items()}
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    s.set_string([vr["bearing_file"]], [str(bearing)])
    s.set_real([vr["W"]], [1e6])
    s.exit_initialization_mode()
    t, ux, _ = _motion()
    vx = np.gradient(ux, t)
    fx = []
    for i in range(1, 400):
        s.set_real([vr["ux"], vr["vx"], vr["W"]], [ux[i], vx[i], 1e6])
        s.do_step(t[i - 1], t[i] - t[i - 1])
        fx.append(s.get_real([vr["Fx"]])[0])
    ref = simulate(_spec(PLUGIN), t[:400], ux[:400], W=1e6, vx=vx[:400])["Fx"][1:]
    assert np.max(np.abs(np.array(fx) - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_opensees_runs_the_law_as_its_mokha_twin():
    pytest.importorskip("openseespy")
    from bearing_model.analysis.opensees import single_fp_imposed

    dt = 0.01
    t = np.arange(0.0, 2.0, dt)
    w = np.pi
    ux, vx, ax = 0.1 * np.sin(w * t), 0.1 * w * np.cos(w * t), -0.1 * w * w * np.sin(w * t)
    a = single_fp_imposed(PLUGIN[0], 4.5, 1e10, 1e6, dt, ux, vx, ax)
    b = single_fp_imposed(MOKHA[0], 4.5, 1e10, 1e6, dt, ux, vx, ax)
    assert np.array_equal(a["Fx"], b["Fx"]) and np.max(np.abs(a["Fx"])) > 0
