"""VFSBearing.fmu: build, modelDescription validity, equality with bearing_model.simulate, state
get/set/serialize, error handling (fmpy as the master)."""

from __future__ import annotations

import json
import math
import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmu_testlib import IN, OUT, Slave, drive

from bearing_model import load_bearing, save_bearing, simulate

pytestmark = pytest.mark.integration

W = 1.0e6


@pytest.fixture(scope="session")
def shim(fmus):
    """Error statuses need the linux64 status shim (build.py compiles it with cc)."""
    with zipfile.ZipFile(fmus / "VFSBearing.fmu") as z:
        if "binaries/linux64/pythonfmu-export.so" not in z.namelist():
            pytest.skip("FMU built without the status shim (no C compiler)")


@pytest.fixture
def bearing(fmus):
    s = Slave(fmus / "VFSBearing.fmu", "bearing")
    yield s
    s.close()


def _sine(dt=1e-3, T=2.0, A=0.2, cycles=2):
    t = np.arange(0.0, cycles * T + dt / 2, dt)
    ux = A * np.sin(2 * np.pi * t / T)
    return t, ux, np.zeros_like(t)


def _orbit(dt=1e-3, T=2.0, A=0.25, cycles=2):
    t = np.arange(0.0, cycles * T + dt / 2, dt)
    env = np.minimum(1.0, t / T)  # spiral out, then circle: bi-directional sliding
    return t, A * env * np.sin(2 * np.pi * t / T), A * env * (1 - np.cos(2 * np.pi * t / T)) / 2


@pytest.mark.parametrize("model", ["VFSBearing", "ShearBuilding", "TrivialBearing"])
def test_model_description_valid(fmus, model):
    from fmpy.validation import validate_fmu

    path = fmus / f"{model}.fmu"
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        names = z.namelist()
    cs = root.find("CoSimulation")
    assert cs.get("modelIdentifier") == model
    # TrivialBearing (a plain pythonfmu slave) has no FMU states of the checked format
    states = "false" if model == "TrivialBearing" else "true"
    assert cs.get("canGetAndSetFMUstate") == states
    assert cs.get("canSerializeFMUstate") == states
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    assert root.get("variableNamingConvention") == "structured"
    ms = root.find("ModelStructure")
    assert ms.find("Outputs") is not None and ms.find("InitialUnknowns") is not None
    assert root.find("UnitDefinitions") is not None
    for sv in root.iter("ScalarVariable"):
        assert sv.get("description")
        real = sv.find("Real")
        # the kernel parameters ring[i].p[j] have the unit of ring[i].law's parameter j (Pa,
        # s/m, m2/s, ...: in the description), no one unit
        kernel_p = re.fullmatch(r"ring\[\d+\]\.p\[\d+\]", sv.get("name"))
        if (real is not None and sv.get("causality") in ("input", "output", "parameter")
                and not kernel_p):
            assert real.get("unit"), sv.get("name")
    assert f"binaries/linux64/{model}.so" in names
    if model == "VFSBearing":
        assert "resources/bearing_model/element.py" in names


def test_variables_and_defaults(fmus):
    from fmpy import read_model_description

    md = read_model_description(str(fmus / "VFSBearing.fmu"))
    v = {x.name: x for x in md.modelVariables}
    for n in IN:
        assert v[n].causality == "input"
    for n in (*OUT, "sliding"):
        assert v[n].causality == "output"
    expect = {"R": 4.5, "r0": 0.10, "n_rings": 2, "ring[1].outer_radius": 0.15,
              "ring[1].mu_max": 0.070, "ring[2].outer_radius": 0.45, "ring[2].mu_max": 0.092,
              "ring[1].mu_ratio": 0.5, "ring[2].alpha": 20.0, "activation_displacement": 1e-5}
    for k, val in expect.items():
        assert v[k].causality == "parameter" and v[k].variability == "tunable"
        assert float(v[k].start) == pytest.approx(val)
    for i in range(1, 6):
        for f in ("outer_radius", "mu_max", "mu_ratio", "alpha"):
            assert f"ring[{i}].{f}" in v
    assert v["bearing_file"].type == "String"
    assert v["max_internal_step"].unit == "s"
    assert v["Fx"].unit == "N" and v["k_xx"].unit == "N/m" and v["ux"].unit == "m"


def test_sine_matches_simulate(bearing):
    t, ux, uy = _sine()
    vx = np.gradient(ux, t)
    vy = np.zeros_like(t)
    bearing.init({"W": W})
    got = drive(bearing, t, ux, uy, vx, vy, W)
    ref = simulate(load_bearing("table2.5-group2"), t, ux, uy, W=W, vx=vx, vy=vy)
    peak = np.max(np.abs(ref["Fx"]))
    assert np.max(np.abs(got["Fx"] - ref["Fx"])) <= 1e-3 * peak
    assert np.max(np.abs(got["N"] - ref["N"])) <= 1e-3 * np.max(np.abs(ref["N"]))
    assert np.max(np.abs(got["mu"] - ref["mu"])) <= 1e-3 * np.max(np.abs(ref["mu"]))


def test_orbit_matches_simulate_variable_steps_and_substeps(bearing):
    """Bi-directional orbit on a non-uniform grid (variable communication steps), with
    internal sub-stepping: sub-steps of 0.25 ms on a path that is linear between the points."""
    rng = np.random.default_rng(1)
    h = rng.uniform(0.5e-3, 1.5e-3, 4000)
    t = np.concatenate(([0.0], np.cumsum(h)))
    _, _, _ = _orbit()
    T, A = 2.0, 0.25
    env = np.minimum(1.0, t / T)
    ux = A * env * np.sin(2 * np.pi * t / T)
    uy = A * env * (1 - np.cos(2 * np.pi * t / T)) / 2
    vx, vy = np.gradient(ux, t), np.gradient(uy, t)
    bearing.init({"W": W, "max_internal_step": 0.25e-3})
    got = drive(bearing, t, ux, uy, vx, vy, W)
    # reference: the same straight-line sub-steps fed to simulate
    n = np.maximum(1, np.ceil(np.diff(t) / 0.25e-3 - 1e-9)).astype(int)
    ts, xs, ys, vxs, vys, idx = [t[0]], [ux[0]], [uy[0]], [vx[0]], [vy[0]], [0]
    for k in range(1, len(t)):
        for j in range(1, n[k - 1] + 1):
            s = j / n[k - 1]
            ts.append(t[k - 1] + s * (t[k] - t[k - 1]))
            xs.append(ux[k - 1] + s * (ux[k] - ux[k - 1]))
            ys.append(uy[k - 1] + s * (uy[k] - uy[k - 1]))
            vxs.append(vx[k - 1] + s * (vx[k] - vx[k - 1]))
            vys.append(vy[k - 1] + s * (vy[k] - vy[k - 1]))
        idx.append(len(ts) - 1)
    ref = simulate(load_bearing("table2.5-group2"), np.array(ts), np.array(xs), np.array(ys),
                   W=W, vx=np.array(vxs), vy=np.array(vys))
    for c in ("Fx", "Fy"):
        r = ref[c][idx]
        peak = np.max(np.hypot(ref["Fx"], ref["Fy"]))
        assert np.max(np.abs(got[c] - r)) <= 1e-3 * peak, c
    # and against the plain (no sub-step) simulate of the coarse history: same physics
    coarse = simulate(load_bearing("table2.5-group2"), t, ux, uy, W=W, vx=vx, vy=vy)
    peak = np.max(np.hypot(coarse["Fx"], coarse["Fy"]))
    assert np.max(np.abs(got["Fx"] - coarse["Fx"])) <= 1e-2 * peak


def test_orbit_simulate_fmu(fmus):
    """fmpy.simulate_fmu with an input signal: outputs at t_k+1 answer the inputs at t_k."""
    from fmpy import simulate_fmu

    t, ux, uy = _orbit()
    vx, vy = np.gradient(ux, t), np.gradient(uy, t)
    sig = np.zeros(len(t), dtype=[("time", float), ("ux", float), ("uy", float), ("vx", float),
                                  ("vy", float), ("W", float)])
    sig["time"], sig["ux"], sig["uy"], sig["vx"], sig["vy"], sig["W"] = t, ux, uy, vx, vy, W
    res = simulate_fmu(str(fmus / "VFSBearing.fmu"), start_time=0.0, stop_time=float(t[-1]),
                       step_size=1e-3, output_interval=1e-3, input=sig,
                       output=["Fx", "Fy", "N"], start_values={"W": W})
    ref = simulate(load_bearing("table2.5-group2"), t, ux, uy, W=W, vx=vx, vy=vy)
    rt = res["time"]
    assert len(rt) == len(t)
    peak = np.max(np.hypot(ref["Fx"], ref["Fy"]))
    for c in ("Fx", "Fy"):
        assert np.max(np.abs(res[c][1:] - ref[c][:-1])) <= 1e-3 * peak, c


def _run_steps(s, inputs, t0=0.0, h=1e-3):
    ins, outs = s.refs(IN), s.refs((*OUT, "sliding"))
    rows = []
    for k, u in enumerate(inputs):
        s.fmu.setReal(ins, list(u))
        s.fmu.doStep(t0 + k * h, h)
        rows.append(s.fmu.getReal(s.refs(OUT)) + [s.fmu.getBoolean([outs[-1]])[0]])
    return np.array(rows, dtype=float)


def _inputs(t0, n, h=1e-3):
    t = t0 + h * np.arange(1, n + 1)
    ux = 0.15 * np.sin(2 * np.pi * t / 1.5)
    uy = 0.05 * np.cos(2 * np.pi * t / 1.5)
    return np.column_stack([ux, uy, np.gradient(ux, t), np.gradient(uy, t), np.full(n, W)])


def test_rollback_get_set_and_serialize(fmus, bearing):
    bearing.init({"W": W})
    _run_steps(bearing, _inputs(0.0, 700))  # reach a sliding, plastic state
    t0 = 0.7
    st = bearing.fmu.getFMUstate()
    ser = bearing.fmu.serializeFMUstate(st)
    nxt = _inputs(t0, 400)
    a = _run_steps(bearing, nxt, t0)
    bearing.fmu.setFMUstate(st)
    b = _run_steps(bearing, nxt, t0)
    assert np.array_equal(a, b)
    # a different guess in between (iteration), then roll back again
    bearing.fmu.setFMUstate(st)
    _run_steps(bearing, nxt[::-1] * 0.5, t0)
    bearing.fmu.setFMUstate(st)
    c = _run_steps(bearing, nxt, t0)
    assert np.array_equal(a, c)
    bearing.fmu.freeFMUstate(st)
    # serialize -> deserialize, in the same and in a fresh instance
    st2 = bearing.fmu.deSerializeFMUstate(ser)
    bearing.fmu.setFMUstate(st2)
    d = _run_steps(bearing, nxt, t0)
    assert np.array_equal(a, d)
    other = Slave(fmus / "VFSBearing.fmu", "other")
    try:
        other.init({"W": W, "R": 2.0})  # different parameters: the state restores them
        st3 = other.fmu.deSerializeFMUstate(ser)
        other.fmu.setFMUstate(st3)
        e = _run_steps(other, nxt, t0)
        assert np.array_equal(a, e)
        assert other.fmu.getReal([other.vr["R"]])[0] == 4.5
    finally:
        other.close()
    assert json.loads(bytes(ser))["element"]["committed"]["slip"] > 0


@pytest.mark.parametrize(
    ("ints", "reals", "name"),
    [
        ({"n_rings": 7}, {}, "n_rings"),
        ({"n_rings": 0}, {}, "n_rings"),
        ({}, {"ring[2].outer_radius": 0.1}, "ring[2].outer_radius"),
        ({}, {"r0": -0.1}, "r0"),
        ({}, {"ring[1].mu_max": float("nan")}, "ring[1].mu_max"),
        ({}, {"activation_displacement": 0.0}, "activation_displacement"),
        ({}, {"max_internal_step": 0.0}, "max_internal_step"),
        ({}, {"R": 0.3}, "ring[2].outer_radius"),
        ({}, {"W": -5.0}, "W"),
    ],
)
def test_bad_parameter_is_fmi2error_naming_it(shim, bearing, ints, reals, name):
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException) as ei:
        bearing.init({"W": W, **reals}, ints)
    assert ei.value.status == 3  # fmi2Error, not fatal
    assert any(name in m for m in bearing.log), bearing.log


def test_bad_bearing_file(shim, bearing, tmp_path):
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException) as ei:
        bearing.init({"W": W}, strings={"bearing_file": str(tmp_path / "missing.json")})
    assert ei.value.status == 3
    assert any("bearing_file" in m for m in bearing.log)


def test_bearing_file_replaces_parameters(fmus, tmp_path):
    spec = load_bearing("table2.2-vfs")
    path = tmp_path / "b.json"
    save_bearing(spec, path)
    s = Slave(fmus / "VFSBearing.fmu")
    try:
        s.init({"W": W}, strings={"bearing_file": str(path)})
        t, ux, uy = _sine(A=0.3)
        vx = np.gradient(ux, t)
        got = drive(s, t, ux, uy, vx, np.zeros_like(t), W)
    finally:
        s.close()
    ref = simulate(spec, t, ux, uy, W=W, vx=vx)
    assert np.max(np.abs(got["Fx"] - ref["Fx"])) <= 1e-3 * np.max(np.abs(ref["Fx"]))


def test_nan_input_error_then_usable_after_restore(shim, bearing):
    from fmpy.fmi1 import FMICallException

    bearing.init({"W": W})
    seq = _inputs(0.0, 300)
    _run_steps(bearing, seq[:200])
    st = bearing.fmu.getFMUstate()
    ref = _run_steps(bearing, seq[200:], 0.2)
    bearing.fmu.setFMUstate(st)
    bad = seq[200].copy()
    bad[0] = math.nan
    with pytest.raises(FMICallException) as ei:
        _run_steps(bearing, [bad], 0.2)
    assert ei.value.status == 3
    assert any("ux" in m and "nan" in m for m in bearing.log)
    bearing.fmu.setFMUstate(st)
    again = _run_steps(bearing, seq[200:], 0.2)
    assert np.array_equal(ref, again)


def test_bad_tunable_change_mid_run_then_fixed(shim, bearing):
    from fmpy.fmi1 import FMICallException

    bearing.init({"W": W})
    seq = _inputs(0.0, 400)
    _run_steps(bearing, seq[:200])
    st = bearing.fmu.getFMUstate()
    ref = _run_steps(bearing, seq[200:], 0.2)
    bearing.fmu.setFMUstate(st)
    bearing.fmu.setInteger([bearing.vr["n_rings"]], [9])
    with pytest.raises(FMICallException) as ei:
        _run_steps(bearing, seq[200:201], 0.2)
    assert ei.value.status == 3 and any("n_rings" in m for m in bearing.log)
    bearing.fmu.setInteger([bearing.vr["n_rings"]], [2])
    assert np.array_equal(_run_steps(bearing, seq[200:], 0.2), ref)


def test_tunable_parameter_change_mid_run(bearing):
    """Changing mu_max between steps rebuilds the bearing and keeps its plastic state."""
    bearing.init({"W": W})
    _run_steps(bearing, _inputs(0.0, 300))
    f1 = bearing.fmu.getReal([bearing.vr["mu"]])[0]
    bearing.fmu.setReal([bearing.vr["ring[1].mu_max"], bearing.vr["ring[2].mu_max"]], [0.14, 0.18])
    _run_steps(bearing, _inputs(0.3, 5), 0.3)
    f2 = bearing.fmu.getReal([bearing.vr["mu"]])[0]
    assert f2 > 1.5 * f1


def test_non_python_host(shim, fmus, tmp_path):
    """A C host (fmu_src/shim/minimal_host.c) runs the FMU; libpython comes from the shim's
    dlopen (or LD_PRELOAD) and numpy/bearing_model deps from PYTHONPATH."""
    import os
    import shutil
    import subprocess
    import sys
    import sysconfig

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    from fmu_testlib import ROOT

    host = tmp_path / "host"
    from fmu_src.native_fmu import fmi_headers

    subprocess.run([cc, "-O2", f"-I{fmi_headers()}", "-o", str(host),
                    str(ROOT / "fmu_src/shim/minimal_host.c"), "-ldl", "-lm"], check=True)
    unz = tmp_path / "fmu"
    with zipfile.ZipFile(fmus / "VFSBearing.fmu") as z:
        z.extractall(unz)
    from fmpy import read_model_description

    vr = {v.name: v.valueReference for v in read_model_description(str(unz)).modelVariables}
    assert [vr[n] for n in IN] == list(range(vr["ux"], vr["ux"] + 5))
    libpy = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages"))
    if libpy.exists():
        env["LD_PRELOAD"] = str(libpy)
    args = [str(host), str(unz), "VFSBearing", str(vr["ux"]), str(vr["Fx"]), str(vr["n_rings"])]
    ok = subprocess.run(args, env=env, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    fmax = float(ok.stdout.split("Fx_max")[1].split()[0])
    t = np.arange(0, 2.0 + 5e-4, 1e-3)
    ux = 0.2 * np.sin(np.pi * t)
    ref = simulate(load_bearing("table2.5-group2"), t, ux, W=W, vx=0.2 * np.pi * np.cos(np.pi * t))
    assert fmax == pytest.approx(np.max(np.abs(ref["Fx"][1:])), rel=1e-3)
    bad = subprocess.run([*args, "bad"], env=env, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 0, bad.stdout + bad.stderr
    assert "exit_status 3" in bad.stdout and "n_rings" in bad.stdout
