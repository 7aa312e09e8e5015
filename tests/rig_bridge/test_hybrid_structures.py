"""``vfs hybrid --structure`` with a structure FMU (or SSP) and an OpenSees model (issue 28 part
3, docs/hybrid.md "The structure"), in this process: the lockstep rehearsal and the bridge on the
virtual clock against the simulated rig, each against its ``vfs cosim`` reference (the iterated
co-simulation for an FMU, ``cosim_opensees`` for OpenSees) within 5 % peak and RMS; the reference
of an FMU is ``vfs cosim``'s own run of the same system; the OpenSees stability limit is the
stick's for the same building; the users' errors. The real-time runs are in
test_hybrid_process.py (marker ``realtime``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from test_hybrid import on_the_virtual_clock

from bearing_model import load_bearing
from bearing_model.cli.main import main
from rig_bridge.errors import RigError
from rig_bridge.hybrid.bridge import HybridOptions, HybridSetup, prepare, rehearse
from rig_bridge.hybrid.structures import FmuStructure, load_hybrid_structure

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "fmu"))
from fmu_testlib import build_fmus  # noqa: E402

RECORD = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"
FRAME = ROOT / "examples" / "opensees" / "frame_3story.py"
STICK = ROOT / "examples" / "structure_3story_hybrid.json"
MODEL = "table2.5-group1-proto1"
#: the ShearBuilding FMU as a 3-story building on one bearing of the model's 1.23 MN
BUILDING = {"m_base": 31250.0, "n_stories": 3, "story_mass": 31250.0,
            "story_stiffness": 5.0e7}

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fmus() -> Path:
    return build_fmus()


@pytest.fixture(scope="module")
def fmu_setup(fmus: Path) -> HybridSetup:
    return prepare(fmus / "ShearBuilding.fmu", RECORD, MODEL, HybridOptions(duration_s=5.0),
                   structure_params=BUILDING,
                   bearing_fmu=fmus / "native" / "fmi2" / "VFSBearing.fmu")


@pytest.fixture(scope="module")
def opensees_setup() -> HybridSetup:
    return prepare(FRAME, RECORD, MODEL, HybridOptions(duration_s=5.0))


def _within_5_percent(out: dict) -> None:
    assert abs(out["peak_error"]) < 0.05, out
    assert out["rms_over_peak_applied"] < 0.05, out


def test_fmu_rehearsal_against_its_cosim(fmu_setup: HybridSetup) -> None:
    s = fmu_setup
    assert s.model.kind == "fmu" and s.model.weight_per_bearing == pytest.approx(
        4 * 31250.0 * 9.80665)
    out = rehearse(s).summary()
    assert out["structure"] == "fmu" and out["reference"].startswith("vfs cosim")
    _within_5_percent(out)
    assert out["reference_peak_m"] > 0.02
    assert "energy_error" not in out and "E_input" not in out  # not available from an FMU
    assert out["E_bearing"] > 0


def test_fmu_reference_is_vfs_cosims_run(fmu_setup: HybridSetup, fmus: Path,
                                         tmp_path: Path) -> None:
    """The summary's reference is the run of ``vfs cosim --scheme iterated`` on an SSP of the
    same building and the baked bearing, the record through ShearBuilding's own
    ``ground_motion_file`` (not the ``ag_x`` input the hybrid test drives)."""
    from fmu_src.osp import CONNECTIONS
    from fmu_src.ssp import write_ssp
    from fmu_src.system import Component, Connection

    s = fmu_setup
    rec = tmp_path / "record.csv"
    t = np.arange(s.n_steps) * s.h
    np.savetxt(rec, np.column_stack([t, s.ag]), delimiter=",", header="t,ag_x", comments="",
               fmt="%.17g")
    baked = tmp_path / "bearing.fmu"
    assert main(["fmu", "bake", "--bearing", MODEL, "--template",
                 str(fmus / "native" / "fmi2" / "VFSBearing.fmu"), "--out", str(baked)]) == 0
    ssp = write_ssp(tmp_path / "building.ssp", [
        Component("building", str(fmus / "ShearBuilding.fmu"),
                  {**BUILDING, "ground_motion_file": str(rec)}),
        Component("bearing", str(baked), {})], [Connection(*c) for c in CONNECTIONS])
    out = tmp_path / "cosim.csv"
    assert main(["cosim", str(ssp), "--scheme", "iterated", "--step", "0.001", "--stop-time",
                 f"{t[-1]:.6f}", "--out", str(out), "--no-progress", "-q"]) == 0
    cols = out.read_text().splitlines()[0].split(",")
    ux = np.loadtxt(out, delimiter=",", skiprows=1)[:, cols.index("building.ux")]
    ref = np.asarray(s.reference.history["ux"])
    assert ux.size == ref.size
    assert np.max(np.abs(ux - ref)) < 1e-6 * np.max(np.abs(ref))


def test_fmu_on_the_virtual_clock(fmu_setup: HybridSetup) -> None:
    s = on_the_virtual_clock(fmu_setup)
    assert s["end_reason"] == "completed" and s["hybrid_steps"] == fmu_setup.n_steps
    assert s["underruns"] == 0 and s["seq_gaps"] == 0
    _within_5_percent(s)


def test_ssp_structure(fmus: Path) -> None:
    """VFSBuilding.ssp: the building's parameters from the SSP (--set over them), the bearing
    component replaced by the rig."""
    st = load_hybrid_structure(fmus / "VFSBuilding.ssp", load_bearing(MODEL),
                               {"m_base": 31250.0, "story_mass": 31250.0,
                                "story_stiffness": 5.0e7, "pulse_amplitude_x": 0.0,
                                "pulse_amplitude_y": 0.0},
                               bearing_fmu=fmus / "native" / "fmi2" / "VFSBearing.fmu")
    assert isinstance(st, FmuStructure) and st.component.name == "building"
    assert st.component.params["n_stories"] == 3  # the SSP's
    s = prepare(st, RECORD, MODEL, HybridOptions(duration_s=2.0))
    _within_5_percent(rehearse(s).summary())


def test_opensees_rehearsal_against_cosim_opensees(opensees_setup: HybridSetup) -> None:
    s = opensees_setup
    assert s.model.kind == "opensees" and s.model.n_bearings == 4
    out = rehearse(s).summary()
    assert out["reference"].startswith("vfs cosim --opensees")
    _within_5_percent(out)


def test_opensees_stability_limit_is_the_sticks(opensees_setup: HybridSetup) -> None:
    """The frame is the stick example: the same omega_max with the bearings at k_init."""
    stick = prepare(STICK, RECORD, MODEL, HybridOptions(duration_s=1.0))
    assert opensees_setup.omega_max == pytest.approx(stick.omega_max, rel=1e-3)
    assert opensees_setup.h_max == pytest.approx(stick.h_max, rel=1e-3)


def test_opensees_on_the_virtual_clock(opensees_setup: HybridSetup) -> None:
    s = on_the_virtual_clock(opensees_setup)
    assert s["end_reason"] == "completed" and s["underruns"] == 0
    _within_5_percent(s)


def test_opensees_3d_is_refused(tmp_path: Path) -> None:
    m = tmp_path / "slab3d.py"
    m.write_text("import openseespy.opensees as ops\nops.model('basic', '-ndm', 3, '-ndf', 6)\n"
                 "ops.node(1, 0., 0., 0.)\nops.fix(1, 1, 1, 1, 1, 1, 1)\n"
                 "ops.node(2, 0., 0., 0.)\nops.fix(2, 0, 0, 1, 1, 1, 1)\n"
                 "ops.mass(2, 1e4, 1e4, 0., 0., 0., 0.)\nisolators = [(1, 2, 1e5)]\n")
    with pytest.raises(RigError, match="uni-directional"):
        prepare(m, RECORD, MODEL, HybridOptions(duration_s=1.0))


@pytest.mark.parametrize("args, message", [
    (["--structure", "STICK", "--set", "n_stories=2"], "--set: only with a structure FMU"),
    (["--structure", "FMU", "--set", "nope=1"], "no variable 'nope'"),
    (["--structure", "FMU", "--set", "n_stories"], "use NAME=VALUE"),
    (["--structure", "FMU", "--bearing-fmu", "missing.fmu"], "missing.fmu"),
    (["--structure", "BEARING"], "no Real"),
    (["--structure", "nothing.fmu"], "no such file"),
])
def test_cli_errors(fmus: Path, args: list[str], message: str,
                    capsys: pytest.CaptureFixture[str]) -> None:
    """One line, exit 2, nothing run."""
    sub = {"STICK": str(STICK), "FMU": str(fmus / "ShearBuilding.fmu"),
           "BEARING": str(fmus / "VFSBearing.fmu")}
    argv = ["hybrid", *[sub.get(a, a) for a in args], "--ground-motion", str(RECORD),
            "--bearing", MODEL, "--duration", "1", "--rehearse"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err



@pytest.mark.parametrize("factor, hint", [(1e-3, "W in kN?"), (1e3, "in mN")])
def test_an_opensees_models_isolator_loads_are_checked_before_the_test(tmp_path, capsys,
                                                                       factor, hint):
    """vfs hybrid --structure MODEL.py checks the model's isolators as vfs cosim --opensees
    does (bearing_model.validate.isolators): each W against the load range (x1e3: above it)
    and their sum against the model's g x mass (x1e-3: 2 kN a bearing is a real load, but a
    thousandth of the weight), one line, exit 2, before anything runs."""
    text = FRAME.read_text()
    line = "W = 4 * MASS * G / 4"
    assert line in text
    model = tmp_path / "model.py"
    model.write_text(text.replace(line, f"W = ({line[4:]}) * {factor!r}"))
    summary = tmp_path / "s.json"
    rc = main(["hybrid", "--rehearse", "--duration", "1", "--structure", str(model),
               "--bearing", MODEL, "--ground-motion", str(RECORD), "--summary-json",
               str(summary)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "isolators[0]" in err[0] and f"--structure {model}" in err[0] and hint in err[0]
    assert not summary.exists()
