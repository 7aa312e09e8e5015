"""End to end through the rig bridge: the simulated rig (specimen with random true friction,
platen inertia, rig friction, sensor noise, DBC quantisation) on python-can's virtual bus in
this process, ``eucentre-harmonic`` replayed at 1 kHz on the virtual clock (simulated time, as
fast as the computation allows: the calibration's numbers, not the machine's timing) and logged
to MCAP by the bridge, then ``vfs calibrate`` on that log."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bearing_model import BearingSpec, load_bearing
from bearing_model.calibration import fit
from bearing_model.calibration.record import read_calibration_log
from bearing_model.cli import main

# ``rig_bridge.api`` rather than ``rig_bridge``: an editable install made before the package had
# its __init__.py maps ``rig_bridge`` as a namespace package outside ``python -m pytest``
run_simulated = pytest.importorskip("rig_bridge.api").run_simulated
VirtualClock = pytest.importorskip("rig_bridge.clock").VirtualClock

pytestmark = pytest.mark.integration


def _run(log_path, **kw):
    """Replay eucentre-harmonic on the virtual clock (no machine can stop it early)."""
    summary = run_simulated("eucentre-harmonic", log=log_path, clock=VirtualClock(), **kw)
    assert summary["end_reason"] == "completed", summary["end_reason"]
    return summary


def _specimen(seed: int, n_rings: int) -> tuple[BearingSpec, BearingSpec, list[tuple]]:
    rng = np.random.default_rng(seed)
    ra, al = rng.uniform(0.3, 0.8), rng.uniform(10.0, 100.0)
    model = load_bearing("table2.5-group2")
    d = model.to_dict()
    if n_rings == 1:
        d["rings"] = d["rings"][1:]
        d["pad_radius"] = 0.1
    truth = []
    for ring in d["rings"]:
        mm = rng.uniform(0.02, 0.12)
        ring["friction"] = {"law": "mokha", "mu_max": mm, "mu_ratio": ra, "alpha": al}
        truth.append((mm, ra, al))
    d["name"] = f"random-{seed}"
    spec = BearingSpec.from_dict(d)
    if n_rings == 1:
        md = model.to_dict()
        md["rings"] = md["rings"][1:]
        model = BearingSpec.from_dict(md)
    return spec, model, truth


@pytest.mark.parametrize("n_rings, seed", [(2, 31), (1, 32)])
def test_calibrate_bridge_log(tmp_path, n_rings, seed):
    spec, model, truth = _specimen(seed, n_rings)
    log_path = tmp_path / "run.mcap"
    _run(log_path, bearing=model, specimen=spec)
    log = read_calibration_log(log_path)
    assert log.rig_effects is not None and log.rig_effects.any
    assert log.specimen is not None and log.specimen["rings"] == spec.to_dict()["rings"]
    out = tmp_path / "calibrated.json"
    assert main(["calibrate", str(log_path), "--out", str(out), "--report",
                 str(tmp_path / "rep")]) == 0
    d = json.loads(out.read_text())
    cal_spec = BearingSpec.from_dict(d)
    for ring, (mm, ra, al) in zip(cal_spec.rings, truth, strict=True):
        f = ring.friction.to_dict()
        assert f["mu_max"] == pytest.approx(mm, rel=0.02)
        assert f["mu_ratio"] == pytest.approx(ra, rel=0.05)
        assert f["alpha"] == pytest.approx(al, rel=0.15)
    assert d["calibration"]["source"]["compensation"]["compensated"]
    assert (tmp_path / "rep" / "index.html").exists()


def test_bridge_log_friction_drift_is_exposed_per_cycle(tmp_path):
    """The simulated rig's first-cycle versus later-cycle effect (ring frictions converging to
    their mean, seed Sec. 2.4) shows in the per-cycle estimates."""
    d = load_bearing("table2.5-group2").to_dict()
    d["rings"][0]["friction"] = {"law": "mokha", "mu_max": 0.05, "mu_ratio": 0.5, "alpha": 30.0}
    d["rings"][1]["friction"] = {"law": "mokha", "mu_max": 0.10, "mu_ratio": 0.5, "alpha": 30.0}
    spec = BearingSpec.from_dict(d)
    log_path = tmp_path / "drift.mcap"
    _run(log_path, bearing=spec, specimen=spec, sim_options={"friction_drift": 0.3})
    rec = read_calibration_log(log_path).to_record()
    res = fit(rec, spec)
    cyc = res.per_cycle
    assert len(cyc) >= 3
    gap = [c["mu_max"][1] - c["mu_max"][0] for c in cyc]
    assert gap[0] > gap[-1] * 1.2  # the variable-friction effect fades after the first cycle
    assert res.drift["significant"]
