"""Hybrid testing (issue 21), the parts that need no second process: the building's explicit
integrator against ``run_analysis``, the command extrapolation, the stability limit, the
lockstep rehearsal (the simulated rig's physics tick by tick) with each compensation, the
divergence monitor, the limit check and ``vfs hybrid``'s user errors. The cross-process
acceptance is test_hybrid_process.py."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bearing_model import load_bearing
from bearing_model.analysis import run_analysis
from bearing_model.analysis.groundmotion import GroundMotion, load_ground_motion
from bearing_model.analysis.structure import load_structure
from bearing_model.cli.main import main
from bearing_model.io.rig_log import HYBRID_TOPIC, HYBRID_TOPICS, SCHEMAS, TOPICS
from rig_bridge.errors import RigError, RigLimitError
from rig_bridge.hybrid.bridge import HybridOptions, HybridSetup, prepare, rehearse, tracking_delay
from rig_bridge.hybrid.scheme import (
    Building,
    ExplicitNewmark,
    extrapolate,
    extrapolation_weights,
    stability_limit,
)
from rig_bridge.twin import element

ROOT = Path(__file__).resolve().parents[2]
STRUCTURE = ROOT / "examples" / "structure_3story_hybrid.json"
RECORD = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"
MODEL = "table2.5-group1-proto1"


def soft_specimen(tmp_path: Path, factor: float, R: float | None = None) -> Path:
    """The model bearing with its ring frictions times ``factor`` (and radius ``R``)."""
    d = load_bearing(MODEL).to_dict()
    for ring in d["rings"]:
        ring["friction"]["mu_max"] *= factor
    if R is not None:
        d["radius_of_curvature"] = R
    d["name"] = f"specimen x{factor}"
    p = tmp_path / f"specimen_{factor}.json"
    p.write_text(json.dumps(d))
    return p


@pytest.fixture(scope="module")
def setup5() -> HybridSetup:
    return prepare(STRUCTURE, RECORD, MODEL, HybridOptions(duration_s=5.0))


def test_explicit_newmark_matches_the_monolithic_analysis() -> None:
    """The integrator with the model as the bearing (no rig) reproduces ``run_analysis`` on the
    same record at the same step (Newmark average acceleration, Newton) to 0.1 %."""
    st = load_structure(STRUCTURE)
    spec = load_bearing(MODEL)
    b = Building.of(st, spec)
    gm = load_ground_motion(RECORD).truncated(8.0)
    h = 1e-3
    t = np.arange(int(round(gm.duration / h)) + 1) * h
    ag = np.interp(t, gm.t, gm.ag_x)
    ref = run_analysis(spec, GroundMotion(h, ag), None, st, vertical=False)
    el = element(spec, b.weight_per_bearing)
    sch = ExplicitNewmark(b, h, float(ag[0]))
    u = np.zeros(t.size)
    for n in range(1, t.size):
        d1, v1 = sch.predict(), sch.predicted_velocity()
        r = el.set_trial(float(d1[0]), 0.0, float(v1[0]), 0.0, b.weight_per_bearing)
        el.commit()
        sch.complete(float(ag[n]), r.Fx)
        u[n] = sch.d[0]
    pk = np.max(np.abs(ref.history["ux"]))
    assert np.sqrt(np.mean((u - ref.history["ux"]) ** 2)) / pk < 1e-3
    E = dict(zip(("E_input", "E_kinetic", "E_damping", "E_strain", "E_bearing", "E_residual"),
                 sch.energies(), strict=True))
    assert E["E_input"] == pytest.approx(ref.energy["E_input"], rel=5e-3)
    assert E["E_bearing"] == pytest.approx(ref.energy["E_bearing"], rel=5e-3)
    assert abs(E["E_residual"]) < 1e-3 * E["E_input"]


def test_extrapolation_is_exact_for_cubics() -> None:
    x = [(-3 + i) ** 3 - 2 * (-3 + i) + 1 for i in range(4)]  # x(s) at s = -3..0
    for s in (0.0, 1.0, 2.5):
        assert extrapolate(x, extrapolation_weights(3, s)) == pytest.approx(s**3 - 2 * s + 1)
    assert extrapolate([5.0], extrapolation_weights(3, 1.0)) == pytest.approx(5.0)


def test_stability_limit_of_the_explicit_scheme() -> None:
    """Free vibration with the bearings as their initial stiffness: bounded just below the
    limit, growing just above it."""
    st = load_structure(STRUCTURE)
    spec = load_bearing(MODEL)
    b = Building.of(st, spec)
    k0 = float(spec.k_initial(b.weight_per_bearing))
    wmax, hmax = stability_limit(b, k0)
    assert 2e-3 < hmax < 5e-3 and hmax == pytest.approx(2 / wmax)
    undamped = Building(b.M, b.K, 0 * b.C, b.n_bearings, b.weight_per_bearing, b.weight_total)
    peaks = []
    for h in (0.98 * hmax, 1.02 * hmax):
        sch = ExplicitNewmark(undamped, h)
        sch._next = np.full(b.levels, 1e-6)  # a small initial disturbance
        with np.errstate(all="ignore"):
            for _ in range(3000):
                sch.complete(0.0, k0 * float(sch.predict()[0]))
        peaks.append(float(np.max(np.abs(sch.d))))
    assert peaks[0] < 1e-4
    assert not peaks[1] < 1.0  # grown beyond 1 m (or overflowed)


def test_rehearsal_follows_the_analysis_and_compensation_helps(setup5: HybridSetup) -> None:
    """Lockstep against the simulated rig's physics (servo, rig effects, noise): the applied
    isolator displacement on the monolithic analysis within 5 % (peak) and RMS/peak < 5 % for
    every compensation; the twin's correction cuts the RMS error."""
    rms = {}
    for comp in ("none", "polynomial", "model"):
        s = prepare(STRUCTURE, RECORD, MODEL, HybridOptions(duration_s=5.0, compensation=comp))
        out = rehearse(s).summary()
        assert out["hybrid_steps"] == s.n_steps
        assert abs(out["peak_error"]) < 0.05, (comp, out)
        assert out["rms_over_peak_applied"] < 0.05, (comp, out)
        assert abs(out["energy_error"]) < 0.05
        rms[comp] = out["rms_over_peak_applied"]
    assert rms["model"] < 0.5 * rms["none"]
    assert setup5.rehearsal["rehearsal_rms_over_peak_applied"] == pytest.approx(rms["model"])


def test_rehearsal_with_another_specimen(setup5: HybridSetup, tmp_path: Path) -> None:
    """A specimen with 25 % less friction: the result follows the specimen (its own monolithic
    analysis), the twin's error grows; a much softer one trips the divergence monitor."""
    spec_path = soft_specimen(tmp_path, 0.75)
    core = rehearse(setup5, None, spec_path)
    out = core.summary()
    assert not core.diverged()
    own = run_analysis(load_bearing(spec_path), GroundMotion(setup5.h, setup5.ag),
                       None, setup5.structure, vertical=False).history["ux"]
    u = core.u_meas
    err_own = np.sqrt(np.mean((u - own) ** 2)) / np.max(np.abs(own))
    assert err_own < 0.05 < out["rms_over_peak_applied"]
    assert out["twin_rms_over_peak"] > 1.5 * setup5.rehearsal["rehearsal_twin_rms_over_peak"]
    soft = rehearse(setup5, None, soft_specimen(tmp_path, 0.1, R=2.0))
    assert soft.diverged() and soft.n < setup5.n_steps - 1


def test_limits_are_checked_on_the_rehearsal(tmp_path: Path) -> None:
    rig = {"name": "small", "limits": {"ux_max_m": 0.01}}
    with pytest.raises(RigLimitError, match="ux_max_m"):
        from rig_bridge.hybrid.bridge import hybrid_bridge
        from rig_bridge.hybrid.bridge import hybrid_options as ho
        from rig_bridge.rig import load_rig

        s = prepare(STRUCTURE, RECORD, MODEL, HybridOptions(duration_s=5.0), rig)
        hybrid_bridge(None, s, load_rig(rig), ho(s, load_rig(rig)))  # type: ignore[arg-type]


def test_setup_errors(tmp_path: Path) -> None:
    with pytest.raises(RigError, match="compensation"):
        prepare(STRUCTURE, RECORD, MODEL, HybridOptions(compensation="magic"))
    with pytest.raises(RigError, match="time_scale"):
        prepare(STRUCTURE, RECORD, MODEL, HybridOptions(time_scale=0.5))
    d = json.loads(STRUCTURE.read_text())
    d["base_mass"] = 0.0
    p = tmp_path / "b.json"
    p.write_text(json.dumps(d))
    with pytest.raises(RigError, match="base_mass"):
        prepare(p, RECORD, MODEL)
    with pytest.raises(RigError, match="unstable"):
        prepare(STRUCTURE, RECORD, MODEL, HybridOptions(rate=200.0, duration_s=1.0))


def test_tracking_delay() -> None:
    t = np.arange(2000) * 1e-3
    cmd = np.sin(2 * np.pi * t)
    meas = np.sin(2 * np.pi * (t - 0.0034))
    assert tracking_delay(cmd, meas, 1e-3) == pytest.approx(0.0034, abs=2e-4)


def test_the_hybrid_topic_is_the_formats_and_optional() -> None:
    assert HYBRID_TOPIC in SCHEMAS and HYBRID_TOPIC not in TOPICS
    assert HYBRID_TOPICS == (*TOPICS, HYBRID_TOPIC)


def test_cli_rehearse_and_user_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    base = ["hybrid", "--structure", str(STRUCTURE), "--ground-motion", str(RECORD),
            "--bearing", MODEL, "--duration", "2"]
    summ = tmp_path / "s.json"
    assert main([*base, "--rehearse", "--summary-json", str(summ)]) == 0
    out = capsys.readouterr()
    assert "end_reason: completed" in out.out and "rms_over_peak_applied" in out.out
    s = json.loads(summ.read_text())
    assert s["hybrid_steps"] == 2001 and math.isfinite(s["energy_error"])
    assert main([*base, "--rehearse", "--time-scale", "0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--time-scale" in err[0]
    assert main([*base, "--rehearse", "--log", str(tmp_path / "x.mcap")]) == 2
    assert not (tmp_path / "x.mcap").exists()
    assert main([*base, "--rehearse", "--specimen", str(soft_specimen(tmp_path, 0.1, 2.0))]) == 1
    assert "end_reason: diverged" in capsys.readouterr().out


def on_the_virtual_clock(setup: HybridSetup, specimen: str = MODEL) -> dict:
    """The summary of the hybrid test ``setup`` through the bridge against the simulated rig
    in this process on the virtual clock (the in-process channel of a virtual-clock run)."""
    import uuid

    from rig_bridge.clock import VirtualClock
    from rig_bridge.hybrid.bridge import run_hybrid
    from rig_bridge.link.transport import local_pair
    from rig_bridge.sim.simulator import RigSimulator, SimOptions

    clock = VirtualClock()
    chan = f"vfs-hybrid-{uuid.uuid4().hex[:8]}"
    bus_rig, bus_br = local_pair(chan)
    sim = RigSimulator(bus_rig, specimen, None, SimOptions(rate=setup.options.rate),
                       clock=clock)
    sim.start()
    try:
        return run_hybrid(None, None, None, setup=setup, bus=bus_br, clock=clock)
    finally:
        sim.stop()
        bus_br.shutdown()
        bus_rig.shutdown()


def test_hybrid_bridge_on_the_virtual_clock(setup5: HybridSetup) -> None:
    """The hybrid bridge itself (a one-sample stream, each command from the measurement before)
    against the simulated rig in this process on the virtual clock (rig_bridge.clock): every
    step in time, no underrun, and the test's result as the lockstep rehearsal's (within 5 %
    of the analysis); the real-time runs of it are test_hybrid_process.py."""
    s = on_the_virtual_clock(setup5)
    assert s["end_reason"] == "completed" and s["clock"] == "virtual"
    assert s["hybrid_steps"] == s["hybrid_n_steps"] == setup5.n_steps
    assert s["underruns"] == 0 and s["seq_gaps"] == 0 and s["deadline_misses"] == 0
    assert abs(s["peak_error"]) < 0.05 and s["rms_over_peak_applied"] < 0.05
    assert abs(s["energy_error"]) < 0.05
    assert s["rms_over_peak_applied"] == pytest.approx(
        setup5.rehearsal["rehearsal_rms_over_peak_applied"], abs=0.01)


def test_layout_topics_are_in_every_log(setup5: HybridSetup, tmp_path: Path) -> None:
    """The shipped Foxglove layout (docs/foxglove/rig-test.json) on saved logs: every topic it
    names has messages in a replay's log and in a hybrid test's log, and every message path a
    field in those messages (so none of its panels stays empty on a log)."""
    import uuid

    from bearing_model.io.rig_log import read_log
    from rig_bridge.api import run_simulated
    from rig_bridge.clock import VirtualClock
    from rig_bridge.hybrid.bridge import run_hybrid
    from rig_bridge.link.transport import local_pair
    from rig_bridge.sim.simulator import RigSimulator, SimOptions
    from rig_bridge.watch.layout import field_paths

    replay_log, hybrid_log = tmp_path / "replay.mcap", tmp_path / "hybrid.mcap"
    run_simulated("smoke", MODEL, log=replay_log, clock=VirtualClock())
    clock = VirtualClock()
    bus_rig, bus_br = local_pair(f"vfs-layout-{uuid.uuid4().hex[:8]}")
    sim = RigSimulator(bus_rig, MODEL, None, SimOptions(rate=setup5.options.rate), clock=clock)
    sim.start()
    try:
        s = run_hybrid(None, None, None, setup=setup5, bus=bus_br, clock=clock, log=hybrid_log)
    finally:
        sim.stop()
        bus_br.shutdown()
        bus_rig.shutdown()
    assert s["end_reason"] == "completed"
    layout = json.loads((ROOT / "docs" / "foxglove" / "rig-test.json").read_text())
    paths = set(field_paths(layout))
    for path in (replay_log, hybrid_log):
        msgs = read_log(path)["messages"]
        for p in sorted(paths):
            topic, _, field = p.partition(".")  # a whole-topic panel names the topic alone
            assert msgs.get(topic), f"{path.name}: no message on {topic} ({p})"
            if field:
                assert all(field in m for m in msgs[topic]), f"{path.name}: {p} missing"


def test_hybrid_plot_draws_the_test_and_refuses_a_bad_suffix_first(tmp_path: Path) -> None:
    """vfs hybrid --plot FILE: the figure of the run (a rehearsal here: same core, same
    figure), written with a 'wrote' line; an unknown suffix is one line, exit 2, nothing run."""
    args = ["hybrid", "--rehearse", "--structure", str(STRUCTURE), "--ground-motion",
            str(RECORD), "--bearing", MODEL, "--duration", "2"]
    png = tmp_path / "h.png"
    assert main([*args, "--plot", str(png)]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    bad = tmp_path / "h.txt"
    summary = tmp_path / "s.json"
    assert main([*args, "--plot", str(bad), "--summary-json", str(summary)]) == 2
    assert not bad.exists() and not summary.exists()
    assert main([*args, "--plot", str(STRUCTURE)]) == 2  # never over an input


def test_hybrid_history_is_the_cores_steps(setup5: HybridSetup) -> None:
    """HybridCore.history(): the arrays --plot draws, one entry per completed step, in record
    time, the measurement where it arrived and the monolithic analysis beside it."""
    core = rehearse(setup5)
    h = core.history()
    n = core.n + 1
    assert all(len(v) == n for v in h.values())
    assert h["t"][1] == pytest.approx(setup5.h) and h["t"][-1] == pytest.approx((n - 1) * setup5.h)
    assert np.isfinite(h["u_measured"][1:]).all()
    peak = float(np.max(np.abs(h["u_reference"])))
    assert float(np.max(np.abs(h["u_measured"][1:] - h["target"][1:]))) < 0.05 * peak
