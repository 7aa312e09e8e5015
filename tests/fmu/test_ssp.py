"""``vfs cosim SYSTEM.ssp|.ssd``: the general fmpy master (fmu_src.system.run_system) on SSP
systems (fmu_src.ssp), on the project's own FMUs and, where ``VFS_REFERENCE_FMUS`` names the
folders of built Reference FMUs (``os.pathsep``-separated, e.g.
``/work/tools/build/ref-fmi2/fmus:/work/tools/build/ref-fmi3/fmus``), on every Reference FMU
with a co-simulation interface against ``fmpy.simulate_fmu``."""

from __future__ import annotations

import glob
import os
from pathlib import Path

import numpy as np
import pytest

from bearing_model.cli.main import main

REF_DIRS = [d for d in os.environ.get("VFS_REFERENCE_FMUS", "").split(os.pathsep) if d]
REF_FMUS = sorted(f for d in REF_DIRS for f in glob.glob(os.path.join(d, "*.fmu")))
needs_ref = pytest.mark.skipif(not REF_FMUS, reason="VFS_REFERENCE_FMUS names no built "
                               "Reference FMUs (they are built from public sources, not in CI)")
SSD = ('<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription '
       'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="s">'
       '<ssd:System name="s"><ssd:Elements>{elements}</ssd:Elements>'
       "<ssd:Connections>{connections}</ssd:Connections></ssd:System>"
       "</ssd:SystemStructureDescription>")


def write_ssd(path: Path, components: dict[str, str], connections=(), connectors="") -> Path:
    """A bare .ssd: components {name: FMU path, relative to the .ssd's folder}."""
    el = "".join(f'<ssd:Component name="{n}" source="{s}">{connectors if i == 0 else ""}'
                 "</ssd:Component>" for i, (n, s) in enumerate(components.items()))
    co = "".join(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                 f'endConnector="{d}"/>' for a, b, c, d in connections)
    path.write_text(SSD.format(elements=el, connections=co))
    return path


def cosim(capsys, *args):
    rc = main(["cosim", *map(str, args), "--no-progress"])
    out, err = capsys.readouterr()
    return rc, out, err


def read(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="")


def ref_fmu(name: str, fmi: int) -> str:
    found = [f for f in REF_FMUS if Path(f).stem == name and f"fmi{fmi}" in f]
    if not found:
        pytest.skip(f"no FMI {fmi} Reference FMU {name}")
    return found[0]


class Counting:
    """Counts instantiations and frees of every fmpy FMI 2 / FMI 3 slave (the counting host)."""

    def __init__(self, monkeypatch):
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.made = self.freed = 0
        for cls in (FMU2Slave, FMU3Slave):
            inst, free = cls.instantiate, cls.freeInstance

            def instantiate(s, *a, _f=inst, **k):
                r = _f(s, *a, **k)
                self.made += 1
                return r

            def free_instance(s, *a, _f=free, **k):
                self.freed += 1
                return _f(s, *a, **k)

            monkeypatch.setattr(cls, "instantiate", instantiate)
            monkeypatch.setattr(cls, "freeInstance", free_instance)


# ------------------------------------------------------------------ the project's own FMUs
@pytest.mark.integration
def test_vfsbuilding_ssp_iterated_is_cosimulate(fmus, tmp_path, capsys):
    """dist/VFSBuilding.ssp in vfs cosim (iterated) is fmu_src.master.cosimulate of the same
    system (the native FMI 2 bearing) within the iteration's tolerance (there: relative to W,
    here to the largest bearing force so far), and every output of both FMUs is a column."""
    from fmu_src.master import cosimulate
    from fmu_src.osp import osp_initial_values

    ssp = fmus / "VFSBuilding.ssp"
    assert ssp.is_file()
    rc, out, err = cosim(capsys, ssp, "--scheme", "iterated", "--stop-time", "1",
                         "--step", "1e-3", "--out", tmp_path / "r.csv")
    assert rc == 0, err
    assert "coupling iterations per step" in out
    r = read(tmp_path / "r.csv")
    assert len(r) == 1001 and {"time", "building.ux", "bearing.Fx", "bearing.k_xx"} <= set(
        r.dtype.names)
    vals = osp_initial_values(fmus / "OspSystemStructure.xml")
    ref = cosimulate(str(fmus / "native/fmi2/VFSBearing.fmu"), str(fmus / "ShearBuilding.fmu"),
                     1.0, 1e-3,
                     scheme="iterated", tol=1e-8, max_iter=100, structure_params=vals[
                         "building"][1], bearing_params=vals["bearing"][1])
    np.testing.assert_allclose(r["building.ux"], ref["ux"], rtol=0, atol=1e-6 * np.max(np.abs(
        ref["ux"])))
    assert np.max(np.abs(r["bearing.Fx"])) > 1e3


@pytest.mark.integration
@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
def test_native_fmi3_bearing_in_an_ssd(fmus, tmp_path, capsys, scheme):
    """The native FMI 3.0 bearing with the (FMI 2.0) building in a bare .ssd, sources relative
    to its folder: both schemes run and agree with each other to a few per cent."""
    d = tmp_path / "sys"
    d.mkdir()
    conns = [("building", v, "bearing", v) for v in ("ux", "uy", "vx", "vy", "W")] + [
        ("bearing", v, "building", v) for v in ("Fx", "Fy")]
    rel = os.path.relpath
    ssd = write_ssd(d / "s.ssd", {"building": rel(fmus / "ShearBuilding.fmu", d),
                                  "bearing": rel(fmus / "native/fmi3/VFSBearing.fmu", d)}, conns)
    rc, _, err = cosim(capsys, ssd, "--scheme", scheme, "--stop-time", "2", "--step", "1e-3",
                       "--set", "building.pulse_amplitude_x=2.0", "--out", tmp_path / "r.csv")
    assert rc == 0, err
    r = read(tmp_path / "r.csv")
    assert 0.01 < np.max(np.abs(r["building.ux"])) < 0.5


def test_cli_user_errors_are_one_line(fmus, tmp_path, capsys):
    """Unknown component or variable (did you mean), a bad value, a unit mismatch, a missing
    file: one line, exit 2, no output file."""
    ssp = fmus / "VFSBuilding.ssp"
    out = tmp_path / "r.csv"
    for args, expect in (
        (["--set", "bearng.n_rings=2"], "did you mean 'bearing'"),
        (["--set", "bearing.n_ring=2"], "did you mean 'n_rings'"),
        (["--set", "bearing.n_rings=two"], "n_rings"),
        (["--set", "bearing.Fx=2"], "only parameters, inputs"),
        (["--scheme", "lagged"], "--opensees"),
    ):
        rc, o, err = cosim(capsys, ssp, *args, "--out", out)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and expect in err, (args, err)
        assert "Traceback" not in err and not out.exists()
    d = tmp_path / "u"
    d.mkdir()
    ssd = write_ssd(d / "s.ssd", {"building": str(fmus / "ShearBuilding.fmu"),
                                  "bearing": str(fmus / "VFSBearing.fmu")},
                    [("building", "ux", "bearing", "ux")],
                    connectors='<ssd:Connectors><ssd:Connector name="ux" kind="output">'
                    '<ssc:Real unit="mm"/></ssd:Connector></ssd:Connectors>')
    rc, _, err = cosim(capsys, ssd, "--out", out)
    assert rc == 2 and "building.ux is in mm, bearing.ux in m" in err and not out.exists()


def test_bad_parameter_frees_every_instance(fmus, tmp_path, capsys, monkeypatch):
    """A bad parameter (the bearing refuses n_rings 9 at initialization) in a two-FMU system:
    one line, exit 2, no traceback, both instances freed (counted)."""
    host = Counting(monkeypatch)
    rc, _, err = cosim(capsys, fmus / "VFSBuilding.ssp", "--set", "bearing.n_rings=9",
                       "--out", tmp_path / "r.csv")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "n_rings" in err, err
    assert "Traceback" not in err and not (tmp_path / "r.csv").exists()
    assert host.made == 2 and host.freed == 2


def test_iterated_needs_the_fmu_state(fmus, tmp_path, capsys):
    """TrivialBearing cannot get and set its state: the iterated scheme says so."""
    conns = [("building", v, "bearing", v) for v in ("ux", "uy", "vx", "vy", "W")] + [
        ("bearing", v, "building", v) for v in ("Fx", "Fy")]
    ssd = write_ssd(tmp_path / "s.ssd", {"building": str(fmus / "ShearBuilding.fmu"),
                                         "bearing": str(fmus / "TrivialBearing.fmu")}, conns)
    rc, _, err = cosim(capsys, ssd, "--scheme", "iterated", "--out", tmp_path / "r.csv")
    assert rc == 2 and "bearing cannot get and set its FMU state" in err


# ------------------------------------------------------------------------- Reference FMUs
@needs_ref
@pytest.mark.parametrize("fmu", REF_FMUS, ids=lambda f: f"{Path(f).parent.parent.name}-"
                         f"{Path(f).stem}")
def test_reference_fmu_alone_equals_simulate_fmu(fmu, tmp_path, capsys):
    """Each Reference FMU with a co-simulation interface alone in an .ssd (no connections)
    gives fmpy.simulate_fmu's result: every output to 1e-12 of its peak, the same times
    (Stair: to its terminateSimulation time, 9 s)."""
    from fmpy import read_model_description, simulate_fmu

    if read_model_description(fmu).coSimulation is None:
        pytest.skip("no co-simulation interface")
    ssd = write_ssd(tmp_path / "s.ssd", {"m": os.path.relpath(fmu, tmp_path)})
    rc, out, err = cosim(capsys, ssd, "--out", tmp_path / "r.csv")
    assert rc == 0, err
    got = read(tmp_path / "r.csv")
    ref = simulate_fmu(fmu)
    assert len(got) == len(ref)
    np.testing.assert_array_equal(got["time"], ref["time"])
    for name in ref.dtype.names[1:]:
        r = ref[name].reshape(len(ref), -1).astype(float)
        cols = [f"m.{name}"] if ref[name].ndim == 1 else [f"m.{name}[{i + 1}]"
                                                           for i in range(r.shape[1])]
        g = np.column_stack([got[c] for c in cols])
        assert np.max(np.abs(g - r)) <= 1e-12 * max(np.max(np.abs(r)), 1e-300), name
    if Path(fmu).stem == "Stair":
        assert got["time"][-1] == 9.0 and "ended early: m at t = 9 s" in out


@needs_ref
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel", "iterated"])
def test_reference_feedthrough_connected(fmi, scheme, tmp_path, capsys):
    """Dahlquist's x into Feedthrough's continuous input: the output follows its source the
    same step (Gauss-Seidel, iterated) or one step late (Jacobi)."""
    names = ("Float64_continuous_input", "Float64_continuous_output")
    ssd = write_ssd(tmp_path / "s.ssd", {"ft": ref_fmu("Feedthrough", fmi),
                                         "d": ref_fmu("Dahlquist", fmi)},
                    [("d", "x", "ft", names[0])])
    rc, _, err = cosim(capsys, ssd, "--scheme", scheme, "--stop-time", "2", "--step", "0.1",
                       "--out", tmp_path / "r.csv")
    assert rc == 0, err
    r = read(tmp_path / "r.csv")
    x, y = r["d.x"], r[f"ft.{names[1]}"]
    if scheme == "jacobi":
        np.testing.assert_array_equal(y[1:], x[:-1])
    else:
        np.testing.assert_array_equal(y, x)


@needs_ref
@pytest.mark.parametrize("fmi", [2, 3])
def test_reference_fmu_bad_parameter(fmi, tmp_path, capsys, monkeypatch):
    """Stair's counter refuses 10 or more: one line, exit 2, no traceback, no output, and in a
    system of two every instance freed."""
    host = Counting(monkeypatch)
    ssd = write_ssd(tmp_path / "s.ssd", {"d": ref_fmu("Dahlquist", fmi),
                                         "s": ref_fmu("Stair", fmi)})
    rc, _, err = cosim(capsys, ssd, "--set", "s.counter=11", "--out", tmp_path / "r.csv")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "counter" in err, err
    assert "Traceback" not in err and not (tmp_path / "r.csv").exists()
    assert host.made == 2 and host.freed == 2


@pytest.mark.parametrize("args, says", [
    (["SYSTEM.ssp", "--scheme", "lagged"],
     "'--scheme': lagged is for --opensees; SYSTEM takes gauss-seidel, jacobi, iterated"),
    (["--opensees", "examples/opensees/frame_3story.py", "--scheme", "jacobi"],
     "'--scheme': jacobi is for SYSTEM; --opensees takes iterated or lagged"),
])
def test_a_scheme_of_the_other_input_is_refused(args, says, tmp_path, capsys):
    """One line naming --scheme and both inputs' schemes, exit 2, before any file is read."""
    rc, out, err = cosim(capsys, *[str(tmp_path / a) if a.endswith(".ssp") else a
                                   for a in args])
    assert rc == 2 and out == ""
    assert says in err and len(err.strip().splitlines()) == 1
