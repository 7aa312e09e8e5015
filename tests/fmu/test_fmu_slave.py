"""The shared slave helper (fmu_src/_vfs_slave.py) and what build.py ships: a helper module of
each FMU's own under a per-FMU name, the run-time part of bearing_model only, the constants of
bearing_model.units. Several FMUs in one process run in subprocesses (pythonfmu's modules stay
in sys.modules for the life of a process)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmu_testlib import IN, ROOT, Slave, drive

import build
from bearing_model import load_bearing, save_bearing, simulate
from bearing_model.units import G
from fmu_src import builder

pytestmark = pytest.mark.integration

W = 1.0e6
MODELS = ("VFSBearing", "ShearBuilding", "TrivialBearing")


def _site_packages() -> str:
    return sysconfig.get_paths()["purelib"]


def _run_child(code: str, *args: str, isolated: bool = False, cwd: Path) -> Any:
    """Run ``code`` in a fresh interpreter (``-S`` + site-packages without its .pth files when
    ``isolated``: the editable bearing_model of this checkout is then not importable); the
    child prints one JSON document."""
    flags = ["-S"] if isolated else []
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    r = subprocess.run([sys.executable, *flags, "-c", code, _site_packages(), *args],
                       capture_output=True, text=True, timeout=300, cwd=cwd, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


# Common head of the child scripts: the fmu_src package (the folder of sys.argv[2],
# fmu_src/master.py) loaded by path, its master and system modules imported from it (the
# repository root must not be on sys.path: an isolated child has no bearing_model but the FMU's)
_CHILD_HEAD = r"""
import importlib, importlib.util, json, os, sys
site = sys.argv[1]
if site not in sys.path:
    sys.path.append(site)
pkg_dir = os.path.dirname(sys.argv[2])
spec = importlib.util.spec_from_file_location("fmu_src", os.path.join(pkg_dir, "__init__.py"),
                                              submodule_search_locations=[pkg_dir])
pkg = importlib.util.module_from_spec(spec)
sys.modules["fmu_src"] = pkg
spec.loader.exec_module(pkg)
master = importlib.import_module("fmu_src.master")
system = importlib.import_module("fmu_src.system")


def init(path, name, params):
    log = []
    u = system.Unit(path, name, log)
    u.fmu.setupExperiment(startTime=0.0)
    u.fmu.enterInitializationMode()
    u.set_params(params)
    try:
        u.exit_init()
        ok = True
    except Exception:
        ok = False
    return u, ok, log
"""

_CHILD_ISOLATED = _CHILD_HEAD + r"""
try:
    import bearing_model  # noqa: F401
    raise SystemExit("the checkout's bearing_model is importable: nothing would be tested")
except ImportError:
    pass
fmu, bearing_json, inputs = sys.argv[3], sys.argv[4], json.loads(sys.argv[5])
out = {}
for key, params in (("defaults", {"W": 1e6}), ("file", {"W": 1e6, "bearing_file": bearing_json}),
                    ("preset", {"W": 1e6, "bearing_file": "table2.5-group2"})):
    u, ok, log = init(fmu, key, params)
    assert ok, log
    ins, fx = u.vr(["ux", "uy", "vx", "vy", "W"]), u.vr(["Fx"])
    forces = []
    for k, row in enumerate(inputs):
        u.fmu.setReal(ins, row)
        u.fmu.doStep(k * 2e-3, 2e-3)  # 2 sub-steps of max_internal_step = 1 ms
        forces.append(u.fmu.getReal(fx)[0])
        if k == len(inputs) // 2:
            state = u.fmu.serializeFMUstate(u.fmu.getFMUstate())
    u.fmu.setFMUstate(u.fmu.deSerializeFMUstate(state))  # a JSON round trip
    u.fmu.setReal(ins, inputs[len(inputs) // 2 + 1])
    u.fmu.doStep((len(inputs) // 2 + 1) * 2e-3, 2e-3)  # the restored state's time
    out[key] = forces
    out[key + "_replayed"] = u.fmu.getReal(fx)[0]
    u.close()
u, ok, log = init(fmu, "bad", {"W": 1e6, "n_rings": 9})
out["bad"] = [ok, log]
out["modules"] = sorted(m for m in sys.modules if m.split(".")[0] == "bearing_model")
out["bearing_model"] = sys.modules["bearing_model"].__file__
print(json.dumps(out))
"""


@pytest.mark.skipif(bool(os.environ.get("VFS_TEST_INSTALLED")),
                    reason="python -S hides the checkout's editable bearing_model only; an "
                    "installed wheel's stays importable")
def test_fmu_runs_on_the_bearing_model_it_ships(fmus, tmp_path):
    """In an interpreter without the checkout's bearing_model, VFSBearing.fmu runs on its own
    copy: defaults, a bearing file, a preset, sub-steps, state round trip, a bad parameter."""
    spec = load_bearing("table2.2-vfs")
    save_bearing(spec, tmp_path / "b.json")
    t = np.arange(0.0, 0.8 + 1e-9, 2e-3)
    ux = 0.15 * np.sin(2 * np.pi * t / 0.8)
    vx = np.gradient(ux, t)
    rows = [[float(a), 0.0, float(v), 0.0, W] for a, v in zip(ux[1:], vx[1:], strict=True)]
    out = _run_child(_CHILD_ISOLATED, str(ROOT / "fmu_src" / "master.py"),
                     str(fmus / "VFSBearing.fmu"), str(tmp_path / "b.json"), json.dumps(rows),
                     isolated=True, cwd=tmp_path)
    assert not out["bearing_model"].startswith(str(ROOT))
    assert "/resources/bearing_model/" in out["bearing_model"]
    # the reference: simulate on the sub-step grid (inputs linear across each 2 ms step)
    t1 = np.arange(0.0, 0.8 + 1e-9, 1e-3)
    u1, v1 = np.interp(t1, t, ux), np.interp(t1, t, vx)
    for key, bearing in (("defaults", load_bearing("table2.5-group2")), ("file", spec),
                         ("preset", load_bearing("table2.5-group2"))):
        ref = simulate(bearing, t1, u1, np.zeros_like(t1), W=W, vx=v1)["Fx"][2::2]
        got = np.array(out[key])
        assert np.max(np.abs(got - ref)) <= 1e-3 * np.max(np.abs(ref)), key
        assert out[key + "_replayed"] == out[key][len(rows) // 2 + 1], key
    ok, log = out["bad"]
    assert not ok and any("n_rings" in m for m in log), log
    assert "bearing_model.element" in out["modules"]


_CHILD_TWO = _CHILD_HEAD + r"""
first, second = json.loads(sys.argv[3]), json.loads(sys.argv[4])
out = {}
units = []
for model, stem, path, params in (first, second):  # both stay loaded in this process
    u, ok, log = init(path, model, params)
    helper = sys.modules[sys.modules[stem].Slave.__module__]  # the helper the slave runs on
    out[model] = {"ok": ok, "log": log, "helper": helper.__file__,
                  "marked": getattr(helper, "MARK", None)}
    units.append(u)
for u in units:
    u.close()
print(json.dumps(out))
"""

#: appended to a copy of the helper: a marker, and error messages prefixed with "[modified]"
_MODIFICATION = '''

MARK = "modified"
_plain_report = Slave._report


def _marked_report(self: Slave, where: str, exc: Exception) -> None:
    _plain_report(self, where, FMUError(f"[modified] {exc}"))


Slave._report = _marked_report  # type: ignore[method-assign]
'''


@pytest.fixture(scope="module")
def modified_structure(tmp_path_factory):
    """ShearBuilding.fmu built from a copy of the sources whose slave helper is modified."""
    repo = tmp_path_factory.mktemp("repo")
    for f in ("build.py", "LICENSE", "pyproject.toml"):  # the build reads the last two for
        shutil.copy2(ROOT / f, repo / f)                # documentation/ (fmu_src/fmu_docs.py)
    shutil.copytree(ROOT / "fmu_src", repo / "fmu_src",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (repo / "bearing_model").mkdir()
    for f in ("units.py", "about.py"):  # what the helper imports (G, the version)
        shutil.copy2(ROOT / "bearing_model" / f, repo / "bearing_model" / f)
    helper = repo / "fmu_src" / "_vfs_slave.py"
    helper.write_text(helper.read_text() + _MODIFICATION)
    dest = repo / "dist"
    subprocess.run([sys.executable, str(repo / "build.py"), "--dest", str(dest), "--only",
                    "ShearBuilding"], check=True, capture_output=True, text=True, cwd=repo)
    return dest / "ShearBuilding.fmu"


@pytest.mark.parametrize("structure_first", [True, False])
def test_each_fmu_keeps_its_own_helper(fmus, modified_structure, tmp_path, structure_first):
    """A structure FMU built with a modified helper and the bearing FMU in one process: each
    runs its own helper, in either load order (a shared module name would hand the second FMU
    the first one's copy)."""
    bearing = ["VFSBearing", "vfs_bearing_fmu", str(fmus / "VFSBearing.fmu"),
               {"W": W, "n_rings": 9}]
    structure = ["ShearBuilding", "shear_building_fmu", str(modified_structure),
                 {"n_stories": 11}]
    order = (structure, bearing) if structure_first else (bearing, structure)
    out = _run_child(_CHILD_TWO, str(ROOT / "fmu_src" / "master.py"),
                     *(json.dumps(x) for x in order), cwd=tmp_path)
    b, s = out["VFSBearing"], out["ShearBuilding"]
    assert not b["ok"] and not s["ok"]
    assert s["marked"] == "modified" and b["marked"] is None
    assert any(m.endswith("[modified] parameter n_stories: must be an integer 0..10, got 11")
               for m in s["log"]), s["log"]
    assert any("parameter n_rings" in m for m in b["log"]), b["log"]
    assert not any("[modified]" in m for m in b["log"]), b["log"]
    assert Path(b["helper"]).name == "_vfs_slave_VFSBearing.py"
    assert Path(s["helper"]).name == "_vfs_slave_ShearBuilding.py"
    assert Path(b["helper"]).parent != Path(s["helper"]).parent


def test_both_fmus_cosimulate_in_one_process(fmus, modified_structure, tmp_path):
    """The bearing and the (modified-helper) structure FMU loaded together work: a short
    co-simulation gives the same result as with the normal structure (each in a fresh
    process: two builds of one model do not share a process)."""
    code = _CHILD_HEAD + r"""
import numpy as np
r = master.cosimulate(sys.argv[3], sys.argv[4], 0.6, 1e-3, scheme="gauss-seidel",
                      structure_params={"n_stories": 0, "pulse_amplitude_x": 2.0})
print(json.dumps([float(np.max(np.abs(r["ux"]))), float(np.max(np.abs(r["Fx"])))]))
"""
    out = [_run_child(code, str(ROOT / "fmu_src" / "master.py"), str(fmus / "VFSBearing.fmu"),
                      str(structure), cwd=tmp_path)
           for structure in (fmus / "ShearBuilding.fmu", modified_structure)]
    assert out[0][0] > 1e-4 and out[0][1] > 1e3
    assert out[1] == out[0]


@pytest.mark.parametrize("model", MODELS)
def test_helper_shipped_under_the_fmu_name(fmus, model):
    name = build.helper_name(model)
    with zipfile.ZipFile(fmus / f"{model}.fmu") as z:
        names = z.namelist()
        slave = z.read(f"resources/{build.FMUS[model][0]}").decode()
        helper = z.read(f"resources/{name}.py").decode()
    assert f"from {name} import" in slave
    assert "from _vfs_slave import" not in slave and "resources/_vfs_slave.py" not in names
    # the constants of bearing_model.units, written in: no bearing_model import
    assert f"G = {G!r}" in helper
    assert not re.search(r"^\s*(from|import) bearing_model", helper, flags=re.M)
    if model != "VFSBearing":
        assert not any(n.startswith("resources/bearing_model/") for n in names)


def test_vfs_fmu_ships_only_the_runtime_part_of_bearing_model(fmus):
    with zipfile.ZipFile(fmus / "VFSBearing.fmu") as z:
        shipped = {n.removeprefix("resources/") for n in z.namelist()
                   if n.startswith("resources/bearing_model/")}
        assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist())
    assert "bearing_model/element.py" in shipped and "bearing_model/spec.py" in shipped
    for heavy in ("analysis", "calibration", "study", "design", "cli", "mcap_log", "report"):
        assert not any(n.startswith((f"bearing_model/{heavy}/", f"bearing_model/{heavy}.py"))
                       for n in shipped), heavy
    assert not any(n.endswith((".c", ".pyc")) for n in shipped)
    kernels = [p.name for p in (ROOT / "bearing_model").glob("_fastcore*")
               if p.suffix != ".c"]
    for k in kernels:  # the compiled kernel ships when it is built
        assert f"bearing_model/{k}" in shipped


def test_runtime_files_follow_the_import_closure(tmp_path, monkeypatch):
    """build.runtime_files on a made-up package: the modules the script reaches (lazy imports
    too), the data and compiled files of their package directories, nothing else."""
    pkg = tmp_path / "pkgx"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "data").mkdir()
    (pkg / "__init__.py").write_text("from . import a\n")
    (pkg / "a.py").write_text("def f():\n    from .b import g\n    return g\n")
    (pkg / "b.py").write_text("g = 1\n")
    (pkg / "unused.py").write_text("import pkgx.sub\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "blob.bin").write_text("x")
    (pkg / "data" / "table.json").write_text("{}")
    (pkg / "_kernel.cpython-311-x86_64-linux-gnu.so").write_bytes(b"\0")
    (pkg / "_kernel.c").write_text("")
    script = tmp_path / "src" / "slave.py"
    script.parent.mkdir()
    script.write_text("import pkgx\n")
    monkeypatch.setattr(builder, "ROOT", tmp_path)
    got = {p.relative_to(tmp_path).as_posix() for p in build.runtime_files(script, "pkgx")}
    assert got == {"pkgx/__init__.py", "pkgx/a.py", "pkgx/b.py", "pkgx/data/table.json",
                   "pkgx/_kernel.cpython-311-x86_64-linux-gnu.so"}


def test_structure_weight_uses_units_g(fmus):
    s = Slave(fmus / "ShearBuilding.fmu", "structure")
    try:
        s.init({"m_base": 2.0e5}, {"n_stories": 2})
        got = s.fmu.getReal([s.vr["W"]])[0]
    finally:
        s.close()
    assert got == G * (2.0e5 + 2 * 1.0e5)


def test_trivial_bearing_steps(fmus):
    """The benchmark baseline: a linear spring (k = 1e6 N/m, c = 1e3 N s/m) on the bearing's
    interface."""
    s = Slave(fmus / "TrivialBearing.fmu", "trivial")
    try:
        s.init({"W": W})
        t = np.arange(0.0, 0.1 + 1e-9, 1e-3)
        ux = 0.01 * np.sin(20 * t)
        got = drive(s, t, ux, np.zeros_like(t), 0.2 * np.cos(20 * t), np.zeros_like(t), W)
        assert s.refs(IN) == list(range(5))
    finally:
        s.close()
    np.testing.assert_allclose(got["Fx"][1:], 1e6 * ux[1:] + 1e3 * 0.2 * np.cos(20 * t[1:]))
    np.testing.assert_array_equal(got["N"][1:], W)
