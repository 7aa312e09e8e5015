"""Acceptance (issue 28, OpenSees structures): a user's openseespy model on VFS bearings in
``vfs cosim --opensees``, against ``vfs analyze`` of the equivalent stick model and against
OpenSees' own singleFPBearing in the same model; the 3-D path against the bidirectional rigid
mass; the command's user errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bearing_model import load_bearing
from bearing_model.analysis import run_analysis
from bearing_model.analysis.groundmotion import GroundMotion, read_csv
from bearing_model.analysis.structure import load_structure
from bearing_model.cli import main

pytest.importorskip("openseespy")

from bearing_model.analysis.opensees_cosim import (  # noqa: E402
    cosim_opensees,
    resampled,
    single_fp_reference,
)

ROOT = Path(__file__).resolve().parents[3]
FRAME = ROOT / "examples" / "opensees" / "frame_3story.py"
STICK = ROOT / "examples" / "structure_3story_hybrid.json"
BEARING = ROOT / "examples" / "data" / "bearing.json"
ELC = ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv"
W = 1.2258e6


def _elcentro(seconds: float = 8.0) -> GroundMotion:
    return read_csv(ELC).truncated(seconds)


def _peaks(res) -> tuple[float, float]:
    return res.peak_displacement(), res.peak_base_shear()


@pytest.mark.integration
def test_frame_on_vfs_bearings_is_the_stick_model():
    """The 3-story frame on 4 Table 2.5 VFS bearings (Mokha, two rings) against vfs analyze of
    examples/structure_3story_hybrid.json: within 1 % (measured: ~1e-7)."""
    gm = _elcentro()
    spec = load_bearing(str(BEARING))
    res = cosim_opensees(FRAME, spec, gm)
    ref = run_analysis(spec, gm, None, load_structure(STICK))
    d, v = _peaks(res)
    assert d == pytest.approx(ref.edp["peak_displacement"], rel=0.01)
    assert v == pytest.approx(ref.edp["peak_base_shear"], rel=0.01)
    # in fact the same solution, step by step
    assert np.max(np.abs(res.history["ux_1"] - ref.history["ux"])) < 1e-6 * d
    assert res.stats["residual_max"] <= 1e-8
    assert 1 <= res.stats["iterations_mean"] < 4
    # the four bearings of the symmetric frame move together
    for i in (2, 3, 4):
        assert np.allclose(res.history[f"ux_{i}"], res.history["ux_1"], rtol=0, atol=1e-9)


@pytest.mark.integration
def test_lagged_coupling_is_measurably_off():
    """The explicit (one linearised pass per step) coupling leaves bearing force residuals of
    the order of the friction force: the iterated scheme is what makes the result monolithic."""
    gm = _elcentro(5.0)
    spec = load_bearing(str(BEARING))
    lagged = cosim_opensees(FRAME, spec, gm, scheme="lagged")
    ref = run_analysis(spec, gm, None, load_structure(STICK))
    assert lagged.stats["iterations_max"] == 1
    assert lagged.stats["residual_max"] > 1e-2
    err = np.max(np.abs(lagged.history["ux_1"] - ref.history["ux"]))
    assert err > 1e-3 * ref.edp["peak_displacement"]


@pytest.mark.integration
def test_frame_on_coulomb_bearings_is_opensees_single_fp():
    """The same frame on single-ring Coulomb bearings (Table 2.3 FPS) against singleFPBearing
    as the isolators of the same model, at 0.005 s steps (at the record's 0.01 s OpenSees'
    Newton fails at stick-slip reversals of this frame and its fallbacks land elsewhere)."""
    gm = resampled(_elcentro(), 2)
    spec = load_bearing("table2.3-fps")
    res = cosim_opensees(FRAME, spec, gm)
    ref = single_fp_reference(FRAME, spec.rings[0].friction.to_dict(), spec.radius_of_curvature,
                              gm)
    d, v = _peaks(res)
    d_ref, v_ref = _peaks(ref)
    assert d == pytest.approx(d_ref, rel=0.01)
    assert v == pytest.approx(v_ref, rel=0.01)


RIGID_3D = """
import openseespy.opensees as ops
W = {W}
m = W / 9.80665
ops.model("basic", "-ndm", 3, "-ndf", 6)
ops.node(1, 0.0, 0.0, 0.0)
ops.fix(1, 1, 1, 1, 1, 1, 1)
ops.node(2, 0.0, 0.0, 0.0)
ops.fix(2, 0, 0, 0, 1, 1, 1)
ops.mass(2, m, m, m, 0.0, 0.0, 0.0)
ops.timeSeries("Linear", 1)
ops.pattern("Plain", 1, 1)
ops.load(2, 0.0, 0.0, -W, 0.0, 0.0, 0.0)
isolators = [(1, 2)]
"""


@pytest.mark.integration
def test_3d_rigid_mass_bidirectional(tmp_path):
    """3-D: dofs 1 and 2 coupled (the kxy spring along the diagonal), W from the model's
    gravity on the vertical dof; against vfs analyze's bidirectional rigid mass."""
    model = tmp_path / "rigid3d.py"
    model.write_text(RIGID_3D.format(W=W))
    elc = _elcentro(6.0)
    gm = GroundMotion(elc.dt, elc.ag_x, 0.7 * elc.ag_x[::-1].copy())
    spec = load_bearing("table2.3-fps")
    res = cosim_opensees(model, spec, gm)
    ref = run_analysis(spec, gm, W)
    assert res.ndm == 3 and {"uy_1", "Fy_1", "N_1"} <= set(res.history)
    assert res.peak_displacement() == pytest.approx(ref.edp["peak_displacement"], rel=1e-6)
    assert np.max(np.abs(res.history["uy_1"] - ref.history["uy"])) < 1e-7
    assert res.peak_base_shear() == pytest.approx(ref.edp["peak_base_shear"], rel=1e-6)
    assert np.max(np.abs(res.history["N_1"] / W - 1)) < 0.01


# ----------------------------------------------------------------------------------- the CLI
def _run(args, capsys):
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_without_a_model_is_one_line(capsys):
    rc, out, err = _run(["cosim"], capsys)
    assert rc == 2 and out == "" and len(err.splitlines()) == 1 and "--opensees" in err
    rc, _, err = _run(["cosim", "system.ssp", "--out", "r.csv"], capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "system.ssp" in err


@pytest.mark.integration
def test_cli_writes_the_columns(tmp_path, capsys):
    gm = tmp_path / "gm.csv"
    e = _elcentro(3.0)
    np.savetxt(gm, np.column_stack([e.t, e.ag_x]), delimiter=",", header="t,ag_x",
               comments="")
    out = tmp_path / "r.csv"
    rc, stdout, err = _run(["cosim", "--opensees", str(FRAME), "--bearing", str(BEARING),
                            "--ground-motion", str(gm), "--out", str(out), "--plot",
                            str(tmp_path / "r.png"), "--no-progress"], capsys)
    assert rc == 0, err
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t"] + [f"{c}_{i}" for i in range(1, 5) for c in ("ux", "Fx")]
    assert (tmp_path / "r.png").stat().st_size > 0
    assert "peak isolator displacement" in stdout and "iterations per step" in stdout
    assert all(line.startswith("wrote ") for line in err.splitlines())


BAD_MODELS = {
    "no isolators": ("import openseespy.opensees as ops\nops.model('basic', '-ndm', 2)\n"
                     "ops.node(1, 0.0, 0.0)\n", "must set isolators"),
    "raises": ("raise ValueError('bad column')\n", "ValueError: bad column"),
    "unknown node": ("import openseespy.opensees as ops\nops.model('basic', '-ndm', 2, '-ndf', 3)"
                     "\nops.node(1, 0.0, 0.0)\nops.fix(1, 1, 1, 1)\nisolators = [(1, 7, 1e5)]\n",
                     "7 is not a node"),
    "OpenSees refuses": ("import openseespy.opensees as ops\n"
                         "ops.model('basic', '-ndm', 2, '-ndf', 3)\nops.node(1, 0.0, 0.0)\n"
                         "ops.element('vfsBearing', 1, 1, 1)\n",
                         "OpenSeesError: WARNING element type vfsBearing is unknown"),
    "structure node fixed": ("import openseespy.opensees as ops\n"
                             "ops.model('basic', '-ndm', 2, '-ndf', 3)\nops.node(1, 0.0, 0.0)\n"
                             "ops.fix(1, 1, 1, 1)\nops.node(2, 0.0, 0.0)\nops.fix(2, 1, 1, 1)\n"
                             "isolators = [(1, 2, 1e5)]\n", "where the bearing acts"),
    "ground not fixed": ("import openseespy.opensees as ops\n"
                         "ops.model('basic', '-ndm', 2, '-ndf', 3)\nops.node(1, 0.0, 0.0)\n"
                         "ops.node(2, 0.0, 0.0)\nisolators = [(1, 2, 1e5)]\n",
                         "must be fixed"),
}


@pytest.mark.parametrize("case", list(BAD_MODELS))
def test_cli_model_errors_are_one_line(tmp_path, capsys, case):
    text, expect = BAD_MODELS[case]
    model = tmp_path / "model.py"
    model.write_text(text)
    out = tmp_path / "r.csv"
    out.write_text("keep\n")
    rc, _, err = _run(["cosim", "--opensees", str(model), "--bearing", str(BEARING),
                       "--ground-motion", str(ELC), "--out", str(out)], capsys)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("vfs cosim: error: ")
    assert expect in err
    assert out.read_text() == "keep\n"  # an existing output is not replaced


def test_cli_needs_ground_motion_and_out(capsys):
    rc, _, err = _run(["cosim", "--opensees", str(FRAME), "--bearing", str(BEARING)], capsys)
    assert rc == 2 and "--ground-motion" in err and len(err.splitlines()) == 1


def test_bearings_of_the_model_file(tmp_path):
    """``bearings = {index: file}`` (relative to the model file) serves those isolators; the
    others need --bearing."""
    from bearing_model.analysis.opensees_cosim import load_model

    (tmp_path / "b.json").write_text(json.dumps(load_bearing("table2.3-fps").to_dict()))
    text = FRAME.read_text() + "\nbearings = {0: 'b.json'}\n"
    model = tmp_path / "m.py"
    model.write_text(text)
    _, isos = load_model(model, str(BEARING))
    assert isos[0].spec.radius_of_curvature == pytest.approx(3.048)
    assert isos[1].spec.radius_of_curvature == pytest.approx(4.5)
    from bearing_model.errors import InputError

    with pytest.raises(InputError, match="no bearing"):
        load_model(model, None)


def test_cli_refuses_to_write_over_the_model(tmp_path, capsys):
    model = tmp_path / "m.py"
    model.write_text(FRAME.read_text())
    rc, _, err = _run(["cosim", "--opensees", str(model), "--bearing", str(BEARING),
                       "--ground-motion", str(ELC), "--out", str(model)], capsys)
    assert rc == 2 and "refusing to overwrite an input" in err
    assert model.read_text() == FRAME.read_text()


SLAB = """
import openseespy.opensees as ops
ops.model("basic", "-ndm", 2, "-ndf", 3)
ops.node(1, 0.0, 0.0)
ops.fix(1, 1, 1, 1)
ops.node(2, 0.0, 0.0)
ops.fix(2, 0, 1, 1)
ops.mass(2, 8.0e4 / 9.80665, 0.0, 0.0)
{extra}
isolators = [(1, 2, 8.0e4)]
"""


@pytest.mark.integration
def test_the_models_rayleigh_damping_leaves_the_bearing_alone(tmp_path):
    """A global ``rayleigh`` in the model file (here stiffness-proportional) acts on the
    elements that exist then: the stand-in springs, added afterwards, carry no damping; and
    ``--substeps`` refines the step."""
    gm = _elcentro(4.0)
    out = {}
    for name, extra in (("plain", ""), ("rayleigh", "ops.rayleigh(0.0, 0.01, 0.0, 0.0)")):
        model = tmp_path / f"{name}.py"
        model.write_text(SLAB.format(extra=extra))
        out[name] = cosim_opensees(model, "table2.3-fps", gm)
    assert np.array_equal(out["plain"].history["ux_1"], out["rayleigh"].history["ux_1"])
    fine = cosim_opensees(tmp_path / "plain.py", "table2.3-fps", resampled(gm, 4))
    assert np.allclose(np.diff(fine.history["t"]), gm.dt / 4)
    # (a different step: stick-slip histories differ by a few per cent)
    assert fine.peak_displacement() == pytest.approx(out["plain"].peak_displacement(), rel=0.1)
