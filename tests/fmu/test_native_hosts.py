"""The native FMUs in non-Python hosts: the project's C host under `env -i` (and 64 instances
stepped from several threads), libcosim (alone, and coupled to the structure through the OSP
system), ecos (ecospy: alone, and the bearing + structure system as an SSP), and the win64
build of the C host under wine (opt-in: VFS_TEST_WINE=1 or `make test-wine`)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmu_testlib import ROOT, STORY, T_END, G, compare, monolithic, structure_params
from native_testlib import KINDS, W, fmu, orbit, record, unzip

from bearing_model import load_bearing, simulate

pytestmark = pytest.mark.integration

NATIVE = ["native-fmi2", "native-fmi3"]
HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def fmus(fmus):
    """The session's FMUs (tests/fmu/conftest.py); these tests need the native ones."""
    if not (fmus / "native/fmi2/VFSBearing.fmu").exists():
        pytest.skip("native FMUs not built (no C compiler)")
    return fmus


@pytest.fixture(scope="session")
def host(fmus, tmp_path_factory):
    from fmu_src.native_fmu import NativeBuildError, compile_host

    try:
        return compile_host(tmp_path_factory.mktemp("host") / "host")
    except NativeBuildError as exc:
        pytest.skip(str(exc))


def _run_host(host, d, *args, env=None, timeout=300):
    return subprocess.run(["env", "-i", str(host), str(d), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def _orbit_ref(n):
    t, ux, uy, vx, vy = orbit(n)
    return simulate(load_bearing("table2.5-group2"), t, ux, uy, W=W, vx=vx, vy=vy)


def test_c_host_env_i(fmus, host, tmp_path):
    """No environment at all: the native FMU runs, its forces equal simulate (to the bit: the
    host computes the inputs with the same libm), errors come back as fmi2Error."""
    d = unzip(fmu("native-fmi2"), tmp_path / "n")
    r = _run_host(host, d, "orbit", 3000, 1e-3)
    assert r.returncode == 0, r.stdout + r.stderr
    got = np.array([[float(x) for x in ln.split()] for ln in r.stdout.splitlines()])
    ref = _orbit_ref(3000)
    peak = float(np.max(np.hypot(ref["Fx"], ref["Fy"])))
    assert np.max(np.abs(got[:, 0] - ref["Fx"][1:])) <= 1e-9 * peak
    assert np.max(np.abs(got[:, 1] - ref["Fy"][1:])) <= 1e-9 * peak
    e = _run_host(host, d, "errors")
    assert e.returncode == 0, e.stdout + e.stderr
    cases = dict(ln.split()[1::2] for ln in e.stdout.splitlines() if ln.startswith("case"))
    assert cases.pop("after_errors") == "0" and cases.pop("double_free") == "0"
    assert set(cases.values()) == {"3"} and len(cases) == 9, cases
    assert "parameter n_rings: must be an integer 1..5, got 9" in e.stdout
    assert "input ux is nan: not a finite number" in e.stdout
    record("native-fmi2", "C host (env -i)", "2", "linux64",
           "equal to simulate; 9 error/misuse cases -> fmi2Error, host survives")


def test_pythonfmu_fmu_in_c_host_env_i(fmus, tmp_path):
    """What issue 12 reports, for the table: the pythonfmu FMU in a C host without any
    environment (no libpython preloaded, no PYTHONPATH). It either runs, with the forces of
    simulate (a host Python that has the FMU's dependencies), or fails as docs/fmu.md says: the
    Python error reaches the host as fmi2Error with its message (exitInitializationMode), the
    step after it is refused with fmi2Error, and the host ends through its own error path."""
    import re

    from fmpy import read_model_description

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    h = tmp_path / "mh"
    from fmu_src.native_fmu import fmi_headers

    subprocess.run([cc, "-O2", f"-I{fmi_headers()}", "-o", str(h),
                    str(ROOT / "fmu_src/shim/minimal_host.c"), "-ldl", "-lm"], check=True)
    d = unzip(fmu("pythonfmu"), tmp_path / "p")
    vr = {v.name: v.valueReference for v in read_model_description(str(d)).modelVariables}
    args = [str(vr["ux"]), str(vr["Fx"]), str(vr["n_rings"])]
    r = subprocess.run(["env", "-i", str(h), str(d), "VFSBearing", *args],
                       capture_output=True, text=True, timeout=120)
    out = r.stdout + r.stderr
    ok = r.returncode == 0 and "Fx_max" in r.stdout
    record("pythonfmu", "C host (env -i)", "2", "linux64",
           "runs" if ok else f"fails (exit {r.returncode}): "
           + (r.stdout.strip().splitlines() or ["no output"])[-1][:80])
    if ok:  # the host's Python found numpy: then the forces are right
        fmax = float(r.stdout.split("Fx_max")[1].split()[0])
        t = np.arange(0, 2.0 + 5e-4, 1e-3)
        ref = simulate(load_bearing("table2.5-group2"), t, 0.2 * np.sin(np.pi * t), W=W,
                       vx=0.2 * np.pi * np.cos(np.pi * t))
        assert fmax == pytest.approx(np.max(np.abs(ref["Fx"][1:])), rel=1e-3), out
        return
    assert r.returncode == 1, out  # the host's error exit: no signal, no crash
    assert "exit_status 3" in r.stdout, out  # fmi2Error, not fmi2OK / fmi2Fatal
    assert re.search(r"status 3: exit_initialization_mode: \w+Error: \S", r.stdout), out
    assert r.stdout.strip().splitlines()[-1] == "doStep status 3", out


def test_64_instances_from_several_threads(fmus, host, tmp_path):
    d = unzip(fmu("native-fmi2"), tmp_path / "n")
    r = _run_host(host, d, "threads", 64, 4, 2000)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "differing 0" in r.stdout, r.stdout
    record("native-fmi2", "C host, 64 instances x 4 threads", "2", "linux64",
           "independent, equal to one-by-one stepping")


# ------------------------------------------------------------------ libcosim
def test_libcosim_native_alone_many_instances(fmus):
    """libcosim steps 64 native instances in its parallel worker threads (500 steps)."""
    code = f"""
import sys, math
sys.path[:0] = [{str(ROOT)!r}]
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from fmu_src.osp import quiet
quiet()
ex = CosimExecution.from_step_size(1_000_000)
path = {str(fmu('native-fmi2'))!r}
idx = [ex.add_local_slave(CosimLocalSlave(path, f"b{{i}}")) for i in range(64)]
for i in idx:
    ex.real_initial_value(i, 4, 1e6)
    ex.real_initial_value(i, 0, 0.01 * (1 + i % 8))
ex.simulate_until(500 * 1_000_000)
print("ok", len(idx))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "ok 64" in r.stdout, r.stdout + r.stderr
    record("native-fmi2", "libcosim (64 instances)", "2", "linux64", "runs")


@pytest.mark.parametrize("n_stories", [0, 3], ids=["rigid_mass", "3_story"])
def test_libcosim_coupled_same_accuracy_as_pythonfmu(fmus, n_stories, tmp_path):
    from fmu_src.osp import run_libcosim, run_osp_file

    ref = monolithic(n_stories)
    sp = structure_params(n_stories)
    errs = {}
    for kind in ("pythonfmu", "native-fmi2"):
        r = run_libcosim(fmu(kind), fmus / "ShearBuilding.fmu", T_END, 1e-3, structure_params=sp)
        errs[kind] = compare(r["t"], r["ux"], r["uy"], ref)
    assert errs["native-fmi2"][0] < 0.02 and errs["native-fmi2"][1] < 0.05
    assert abs(errs["native-fmi2"][0] - errs["pythonfmu"][0]) < 1e-6
    assert abs(errs["native-fmi2"][1] - errs["pythonfmu"][1]) < 1e-6
    # the OSP system file with the native bearing beside it
    d = tmp_path / "osp"
    d.mkdir()
    shutil.copy2(fmu("native-fmi2"), d / "VFSBearing.fmu")
    shutil.copy2(fmus / "ShearBuilding.fmu", d / "ShearBuilding.fmu")
    shutil.copy2(fmus / "OspSystemStructure.xml", d / "OspSystemStructure.xml")
    r = run_osp_file(d / "OspSystemStructure.xml", T_END, structure_params=sp)
    pe, he = compare(r["t"], r["ux"], r["uy"], ref)
    assert pe < 0.02 and he < 0.05
    record("native-fmi2", "libcosim (OSP system with ShearBuilding)", "2", "linux64",
           f"peak / history error {100 * errs['native-fmi2'][0]:.2f} / "
           f"{100 * errs['native-fmi2'][1]:.2f} % ({n_stories} stories; pythonfmu: the same)")


# ------------------------------------------------------------------ ecos
def _ecos(*args, timeout=600):
    if __import__("importlib").util.find_spec("ecospy") is None:
        pytest.skip("ecospy not installed")
    env = dict(os.environ)
    lib = Path(sys.prefix) / "lib"  # the tbb wheel's libtbb.so.12
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(lib), env.get("LD_LIBRARY_PATH"))
                                             if p)
    return subprocess.run([sys.executable, str(HERE / "ecos_runner.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.parametrize("kind", [*NATIVE, "pythonfmu"])
def test_ecos_alone(fmus, kind):
    r = _ecos("alone", fmu(kind), 2000)
    if r.returncode != 0 or not r.stdout.strip():
        record(kind, "ecos (ecospy, in a Python process)", kind[-1] if "native" in kind else "2",
               "linux64", f"fails (exit {r.returncode})")
        assert kind == "pythonfmu", r.stdout + r.stderr
        return
    res = json.loads(r.stdout.strip().splitlines()[-1])
    t = np.arange(0, 2.0 + 5e-4, 1e-3)
    ref = simulate(load_bearing("table2.5-group2"), t, 0.2 * np.sin(np.pi * t), W=W,
                   vx=0.2 * np.pi * np.cos(np.pi * t))
    peak = float(np.max(np.abs(ref["Fx"])))
    dev = float(np.max(np.abs(np.array(res["Fx"]) - ref["Fx"][1:]))) / peak
    live = res["N"] > 0
    record(kind, "ecos (ecospy, in a Python process)", kind[-1] if "native" in kind else "2",
           "linux64", f"runs, max abs(Fx - simulate) / peak = {dev:.1e}" if live
           else "runs with dead outputs (N = 0)")
    if kind != "pythonfmu":
        assert live and dev <= 1e-9


@pytest.mark.parametrize("n_stories", [0, 3], ids=["rigid_mass", "3_story"])
def test_ecos_ssp_system(fmus, n_stories, tmp_path):
    """The bearing + structure system as an SSP in ecos: the accuracy against the monolithic
    analysis of libcosim's explicit coupling (both are fixed-step Jacobi masters)."""
    sp = structure_params(n_stories)
    w = G * (STORY["m_base"] + n_stories * STORY["story_mass"])
    params = {"bearing": {"W": w}, "building": sp}
    r = _ecos("ssp", fmu("native-fmi2"), fmus / "ShearBuilding.fmu", T_END, 1e-3,
              json.dumps(params), tmp_path / "system.ssp")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    pe, he = compare(np.array(res["t"]), np.array(res["ux"]), np.array(res["uy"]),
                     monolithic(n_stories))
    assert pe < 0.02 and he < 0.05, (pe, he)
    record("native-fmi2", "ecos (SSP system with ShearBuilding)", "2", "linux64",
           f"peak / history error {100 * pe:.2f} / {100 * he:.2f} % ({n_stories} stories)")


# ------------------------------------------------------------------ Windows (wine)
@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("VFS_TEST_WINE"), reason="opt-in: VFS_TEST_WINE=1 "
                    "(make test-wine); needs wine64 and a win64 cross compiler")
def test_win64_under_wine(win64_fmus, tmp_path):
    from fmu_src.native_fmu import NativeBuildError, compile_host

    wine = shutil.which("wine64") or shutil.which("wine")
    if wine is None:
        pytest.skip("no wine")
    try:
        exe = compile_host(tmp_path / "host.exe", "x86_64-windows")
    except NativeBuildError as exc:
        pytest.skip(str(exc))
    d = unzip(win64_fmus / KINDS["native-fmi2"], tmp_path / "n")
    if not (d / "binaries/win64/VFSBearing.dll").exists():
        pytest.skip("FMU built without the win64 binary")
    env = {**os.environ, "WINEDEBUG": "-all"}
    wd = "Z:" + str(d).replace("/", "\\")
    r = subprocess.run([wine, str(exe), wd, "orbit", "3000", "0.001"], capture_output=True,
                       text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    lines = [ln for ln in r.stdout.splitlines() if ln and ln[0] in "-0123456789"]
    got = np.array([[float(x) for x in ln.split()] for ln in lines])
    ref = _orbit_ref(3000)
    peak = float(np.max(np.hypot(ref["Fx"], ref["Fy"])))
    assert got.shape == (3000, 2)
    assert np.max(np.abs(got[:, 0] - ref["Fx"][1:])) <= 1e-9 * peak
    e = subprocess.run([wine, str(exe), wd, "errors"], capture_output=True, text=True,
                       timeout=600, env=env)
    cases = dict(ln.split()[1::2] for ln in e.stdout.splitlines() if ln.startswith("case"))
    assert e.returncode == 0 and cases.pop("after_errors") == "0", e.stdout + e.stderr
    cases.pop("double_free")
    assert set(cases.values()) == {"3"}, cases
    record("native-fmi2", "C host (win64 build under wine)", "2", "win64",
           "equal to simulate; errors -> fmi2Error")
