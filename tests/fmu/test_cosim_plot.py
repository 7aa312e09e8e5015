"""``vfs cosim --plot`` (issue 30 item 1) on every input the command takes: VFS bearings under a
structure in an SSP system (VFSBuilding.ssp, a bare .ssd) draw the figure of ``vfs analyze
--plot``; a system without a bearing draws every output against time by component and unit;
``--opensees`` draws the analysis figure too. The figures are checked by their line data (the
CSV's columns, in the figure's units), not only by the file. The refusals (a suffix that is no
figure format, an input, an output named twice) come before anything runs."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_ssp import cosim, needs_ref, read, ref_fmu, write_ssd

from fmu_src.cosim_plot import isolator_history, signals
from fmu_src.system import Connection, SystemResult

ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"
COUPLED = [("building", v, "bearing", v) for v in ("ux", "uy", "vx", "vy", "W")] + [
    ("bearing", v, "building", v) for v in ("Fx", "Fy")]


@pytest.fixture
def figures(monkeypatch: pytest.MonkeyPatch) -> list:
    """The matplotlib figures --plot writes, kept for their line data."""
    from bearing_model.io import plots

    drawn: list = []
    write = plots._write

    def keep(fig, path):
        drawn.append(fig)
        write(fig, path)

    monkeypatch.setattr(plots, "_write", keep)
    return drawn


def panels(fig) -> dict:
    return {ax.get_title(): ax for ax in fig.axes}


def line(ax, i: int = 0) -> np.ndarray:
    return np.asarray(ax.get_lines()[i].get_xydata())


def same(a, b) -> None:
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.integration
def test_vfsbuilding_draws_the_analysis_figure(fmus, tmp_path, capsys, figures):
    """VFSBuilding.ssp (bi-directional pulse): the isolator orbit and loops, displacement and
    base shear against time, each line the CSV's columns in mm and kN, units on every axis."""
    fig_path = tmp_path / "r.png"
    rc, _, err = cosim(capsys, fmus / "VFSBuilding.ssp", "--stop-time", "1", "--step", "1e-3",
                       "--out", tmp_path / "r.csv", "--plot", fig_path)
    assert rc == 0, err
    assert f"wrote {fig_path} (figure: isolator orbit or loop, displacement and base shear " \
           "against time)" in err
    assert fig_path.read_bytes().startswith(PNG)
    r = read(tmp_path / "r.csv")
    (fig,) = figures
    p = panels(fig)
    assert set(p) == {"Isolator orbit", "Isolator loops (one bearing)",
                      "Isolator displacement", "Base shear (all bearings)"}
    assert fig._suptitle.get_text() == "VFSBuilding: building on bearing (co-simulation, " \
                                       "gauss-seidel)"
    ux, uy, fx, fy = (r[c] for c in ("building.ux", "building.uy", "bearing.Fx", "bearing.Fy"))
    assert np.max(np.abs(ux)) > 0.01 and np.max(np.abs(fy)) > 1e4
    same(line(p["Isolator orbit"]), np.column_stack([ux * 1e3, uy * 1e3]))
    same(line(p["Isolator loops (one bearing)"], 1), np.column_stack([uy * 1e3, fy / 1e3]))
    same(line(p["Isolator displacement"]), np.column_stack([r["time"], ux * 1e3]))
    same(line(p["Base shear (all bearings)"]), np.column_stack([r["time"], fx / 1e3]))
    for ax in fig.axes:
        assert "[" in ax.get_xlabel() and "[" in ax.get_ylabel(), ax.get_title()


@pytest.mark.integration
def test_two_bearings_in_an_ssd(fmus, tmp_path, capsys, figures):
    """A bare .ssd, uni-directional (a pulse along x only), two bearing FMUs (native FMI 3 and
    FMI 2) under one building (it takes one Fx and one Fy: b1 gives Fx, b2 Fy): the loop of the
    first bearing, the base shear of the forces that act on the building (b2's Fx does not),
    the mobilised friction in place of the ground motion (inside the FMU), SVG."""
    d = tmp_path / "sys"
    d.mkdir()
    conns = [("building", v, b, v) for b in ("b1", "b2") for v in ("ux", "uy", "vx", "vy")] + [
        ("building", "W", "b1", "W"), ("b1", "Fx", "building", "Fx"),
        ("b2", "Fy", "building", "Fy")]
    rel = os.path.relpath
    ssd = write_ssd(d / "s.ssd", {"building": rel(fmus / "ShearBuilding.fmu", d),
                                  "b1": rel(fmus / "native/fmi3/VFSBearing.fmu", d),
                                  "b2": rel(fmus / "native/fmi2/VFSBearing.fmu", d)}, conns)
    rc, _, err = cosim(capsys, ssd, "--stop-time", "1", "--step", "1e-3", "--set",
                       "building.pulse_amplitude_x=2", "--set", "b2.W=1e6",
                       "--out", tmp_path / "r.csv", "--plot", tmp_path / "r.svg")
    assert rc == 0, err
    assert (tmp_path / "r.svg").read_text().lstrip().startswith("<?xml")
    r = read(tmp_path / "r.csv")
    assert np.max(np.abs(r["b1.Fx"])) > 1e5 and np.max(np.abs(r["b2.Fx"])) > 1e4
    p = panels(figures[0])
    assert "Isolator loop (one bearing)" in p and "Mobilised friction (one bearing)" in p
    same(line(p["Isolator loop (one bearing)"]),
         np.column_stack([r["building.ux"] * 1e3, r["b1.Fx"] / 1e3]))
    same(line(p["Mobilised friction (one bearing)"]), np.column_stack([r["time"], r["b1.mu"]]))
    same(line(p["Base shear (all bearings)"])[:, 1], r["b1.Fx"] / 1e3)
    # b2 slides along x too (above), but its Fx acts on nothing
    assert len(p["Base shear (all bearings)"].get_lines()) == 1  # uni-directional
    assert "b1 and 1 more" in figures[0]._suptitle.get_text()


@pytest.mark.integration
def test_a_system_without_a_bearing_draws_every_output(fmus, tmp_path, capsys, figures):
    """ShearBuilding.fmu alone: a panel per unit of its outputs, every output a line equal to
    its CSV column, the unit (the modelDescription's) on the y axis."""
    ssd = write_ssd(tmp_path / "s.ssd", {"building": str(fmus / "ShearBuilding.fmu")})
    rc, _, err = cosim(capsys, ssd, "--stop-time", "2", "--set",
                       "building.pulse_amplitude_x=2", "--out", tmp_path / "r.csv", "--plot",
                       tmp_path / "r.png")
    assert rc == 0, err
    assert "(figure: 9 outputs of 1 component against time)" in err
    r = read(tmp_path / "r.csv")
    p = panels(figures[0])
    assert list(p) == ["building: outputs in m", "building: outputs in m/s",
                       "building: outputs in m/s2", "building: outputs in N"]
    drawn = 0
    for title, ax in p.items():
        unit = title.rsplit(" ", 1)[1]
        assert ax.get_ylabel() == f"value [{unit}]" and ax.get_xlabel() == "time [s]"
        names = [text.get_text() for text in ax.get_legend().get_texts()]
        for i, name in enumerate(names):
            same(line(ax, i), np.column_stack([r["time"], r[f"building.{name}"]]))
            drawn += 1
    assert drawn == len(r.dtype.names) - 1
    assert np.max(np.abs(r["building.ux"])) > 1e-3


@needs_ref
@pytest.mark.parametrize("fmi", [2, 3])
def test_a_reference_fmu_draws_its_outputs_with_their_units(fmi, tmp_path, capsys, figures):
    """The Reference FMU BouncingBall alone: its height in m and its velocity in m/s, each in
    its panel, equal to the CSV."""
    ssd = write_ssd(tmp_path / "s.ssd", {"ball": ref_fmu("BouncingBall", fmi)})
    rc, _, err = cosim(capsys, ssd, "--out", tmp_path / "r.csv", "--plot", tmp_path / "r.png")
    assert rc == 0, err
    r = read(tmp_path / "r.csv")
    p = panels(figures[0])
    assert {"ball: outputs in m", "ball: outputs in m/s"} <= set(p)
    same(line(p["ball: outputs in m"]), np.column_stack([r["time"], r["ball.h"]]))
    same(line(p["ball: outputs in m/s"]), np.column_stack([r["time"], r["ball.v"]]))
    assert np.ptp(r["ball.h"]) > 0.5


def test_signals_take_the_ssd_unit_over_the_fmu_and_split_arrays():
    """The SSD connector's unit wins over the modelDescription's; an FMI 3 array's elements take
    the array's unit; integers and Booleans are steps; components by the longest name."""
    var = SimpleNamespace
    mds = {"a": var(modelVariables=[var(name="x", unit="m", declaredType=None, type="Float64"),
                                    var(name="y", unit=None, declaredType=var(unit="s"),
                                        type="Float64"),
                                    var(name="n", unit=None, declaredType=None, type="Int32")]),
           "a.b": var(modelVariables=[var(name="z", unit="m", declaredType=None, type="Real")])}
    cols = ["time", "a.x", "a.y[1]", "a.y[2]", "a.n", "a.b.z"]
    res = SystemResult(cols, np.arange(12.0).reshape(2, 6), np.zeros(2), 0, None, "jacobi")
    got = signals(res, ["a", "a.b"], mds, {("a", "x"): "mm"})
    assert [(s.name, s.unit, s.steps) for s in got["a"]] == [
        ("x", "mm", False), ("y[1]", "s", False), ("y[2]", "s", False), ("n", None, True)]
    assert [(s.name, s.unit) for s in got["a.b"]] == [("z", "m")]
    np.testing.assert_array_equal(got["a.b"][0].values, [5.0, 11.0])


def test_a_bearing_without_a_structure_is_no_analysis():
    """The analysis figure needs a structure: a bearing whose ux no component feeds, or whose
    forces feed nothing, gives None (every output is drawn instead)."""
    var = SimpleNamespace
    bearing = var(modelVariables=[var(name=n, causality="input", type="Real") for n in
                                  ("ux", "uy", "vx", "vy", "W")] + [
        var(name=n, causality="output", type="Real") for n in ("Fx", "Fy", "N", "mu")])
    building = var(modelVariables=[var(name="ux", causality="output", type="Real")])
    mds = {"building": building, "bearing": bearing}
    cols = ["time", "building.ux", "bearing.Fx", "bearing.Fy", "bearing.N", "bearing.mu"]
    res = SystemResult(cols, np.ones((3, 6)), np.zeros(3), 0, None, "jacobi")
    ux = Connection("building", "ux", "bearing", "ux")
    fx = Connection("bearing", "Fx", "building", "Fx")
    assert isolator_history(res, [ux, fx], mds) is not None
    assert isolator_history(res, [ux], mds) is None
    assert isolator_history(res, [fx], mds) is None
    assert isolator_history(res, [ux, fx], {"building": building}) is None


@pytest.mark.integration
def test_opensees_draws_the_analysis_figure(tmp_path, capsys, figures):
    """--opensees (the 3-story frame on four bearings, 3 s of El Centro): isolator 1's loop,
    the ground motion, the base shear the sum of the four bearings."""
    pytest.importorskip("openseespy")
    from bearing_model.analysis.groundmotion import read_csv

    gm = read_csv(ROOT / "data" / "ground_motions" / "elcentro1940_array9_180.csv").truncated(3.0)
    np.savetxt(tmp_path / "gm.csv", np.column_stack([gm.t, gm.ag_x]), delimiter=",",
               header="t,ag_x", comments="")
    rc, _, err = cosim(capsys, "--opensees", ROOT / "examples" / "opensees" / "frame_3story.py",
                       "--bearing", ROOT / "examples" / "data" / "bearing.json",
                       "--ground-motion", tmp_path / "gm.csv", "--out", tmp_path / "r.csv",
                       "--plot", tmp_path / "r.png")
    assert rc == 0, err
    assert "(figure: isolator 1's loop, displacement and base shear (4 isolators) against " \
           "time)" in err
    r = read(tmp_path / "r.csv")  # %.10g: the figure's lines to 1e-9
    assert np.max(np.abs(r["Fx_1"])) > 1e3
    p = panels(figures[0])
    close = {"rtol": 1e-9, "atol": 1e-9}
    np.testing.assert_allclose(line(p["Isolator loop (one bearing)"]),
                               np.column_stack([r["ux_1"] * 1e3, r["Fx_1"] / 1e3]), **close)
    np.testing.assert_allclose(line(p["Ground motion"]), np.column_stack([r["t"], gm.ag_x]),
                               **close)
    np.testing.assert_allclose(line(p["Base shear (all bearings)"])[:, 1],
                               sum(r[f"Fx_{i}"] for i in range(1, 5)) / 1e3, **close)


# --------------------------------------------------------------------------- refusals
def test_a_bad_suffix_is_refused_before_anything_runs(tmp_path, capsys, monkeypatch):
    """.jpg, .gif or none: one line naming --plot and the formats, exit 2, before the system
    is opened (SYSTEM) or the model read (--opensees), nothing written."""
    import fmu_src.ssp

    def never(*_a, **_k):
        raise AssertionError("the system was opened")

    monkeypatch.setattr(fmu_src.ssp, "open_system", never)
    out = tmp_path / "r.csv"
    for fig in ("f.jpg", "f.gif", "f"):
        for args in (["system.ssp"], ["--opensees", "nowhere.py", "--bearing", "b.json",
                                      "--ground-motion", "gm.csv"]):
            rc, o, err = cosim(capsys, *args, "--out", out, "--plot", tmp_path / fig)
            assert rc == 2 and o == "" and err.count("\n") == 1, (args, err)
            assert "--plot" in err and ".png, .svg, .pdf" in err, err
            assert not out.exists() and not (tmp_path / fig).exists()


def test_the_plot_may_be_neither_an_input_nor_another_output(fmus, tmp_path, capsys,
                                                                monkeypatch):
    """--plot onto the system file (an .ssd named like a figure) or onto --out (any spelling):
    refused before the system runs, the input unchanged, nothing written."""
    import fmu_src.system

    def never(*_a, **_k):
        raise AssertionError("the system ran")

    monkeypatch.setattr(fmu_src.system, "run_system", never)
    ssd = write_ssd(tmp_path / "s.svg", {"building": str(fmus / "ShearBuilding.fmu"),
                                         "bearing": str(fmus / "VFSBearing.fmu")}, COUPLED)
    before = ssd.read_bytes()
    rc, _, err = cosim(capsys, ssd, "--out", tmp_path / "r.csv", "--plot", ssd)
    assert rc == 2 and "refusing to overwrite an input" in err and err.count("\n") == 1
    assert ssd.read_bytes() == before and not (tmp_path / "r.csv").exists()
    shutil.copy(ssd, tmp_path / "s.ssd")
    monkeypatch.chdir(tmp_path)
    for spelled in ("r.png", "./r.png", str(tmp_path / "r.png")):
        rc, _, err = cosim(capsys, "s.ssd", "--out", "r.png", "--plot", spelled)
        assert rc == 2 and "is also the output --out" in err and "--plot" in err, err
        assert not (tmp_path / "r.png").exists()
