"""The native FMUs (dist/native/fmi2 and fmi3): modelDescription, binaries, equality with
bearing_model.simulate and the pythonfmu FMU, rollback, errors, baking a bearing (fmpy host)."""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmu_testlib import ROOT
from native_testlib import IN, KINDS, OUT, Unit, W, drive, fmu, orbit, record

from bearing_model import BearingSpec, load_bearing, save_bearing, simulate

pytestmark = pytest.mark.integration

NATIVE = ["native-fmi2", "native-fmi3"]
ALL = ["pythonfmu", *NATIVE]


@pytest.fixture(scope="session")
def fmus(fmus):
    """The session's FMUs (tests/fmu/conftest.py); these tests need the native ones."""
    if not (fmus / "native/fmi2/VFSBearing.fmu").exists():
        pytest.skip("native FMUs not built (no C compiler)")
    return fmus


def _md(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


# ------------------------------------------------------------------ build and binaries
@pytest.mark.parametrize("kind", NATIVE)
def test_fmpy_validate_reports_no_problems(fmus, kind):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu(kind))) == []
    record(kind, "fmpy validate", kind[-1], "-", "no problems")


@pytest.mark.parametrize("kind", NATIVE)
def test_same_variables_as_pythonfmu(fmus, kind):
    """One table: names, value references, causality, variability, types, units, starts and
    descriptions of the native FMUs are those of the pythonfmu FMU (the per-ring kernel-form
    parameters ring[i].law, ring[i].p[j] included)."""
    from fmpy import read_model_description

    ref = {v.name: v for v in read_model_description(str(fmu("pythonfmu"))).modelVariables}
    got = {v.name: v for v in read_model_description(str(fmu(kind))).modelVariables}
    assert {"ring[1].law", "ring[5].p[7]"} <= set(ref)
    if kind == "native-fmi3":
        t = got.pop("time")
        assert t.causality == "independent" and t.valueReference == len(ref)
    assert set(got) == set(ref)
    fmi3_type = {"Real": "Float64", "Integer": "Int32"}
    for name, r in ref.items():
        g = got[name]
        assert g.valueReference == r.valueReference, name
        assert (g.causality, g.variability, g.unit, g.description) == (
            r.causality, r.variability, r.unit, r.description), name
        assert g.type == (fmi3_type.get(r.type, r.type) if kind == "native-fmi3" else r.type)
        if r.start is not None:
            assert g.start is not None, name
            if r.type == "String":
                assert g.start == r.start
            else:
                assert float(g.start) == float(r.start), name
    root = _md(fmu(kind))
    assert root.find("CoSimulation").get("modelIdentifier") == "VFSBearing"


def _binaries(kind: str, root: Path | None = None) -> dict[str, bytes]:
    """The binaries of the FMU ``kind`` of the session build, or of the build in ``root``."""
    with zipfile.ZipFile(root / KINDS[kind] if root else fmu(kind)) as z:
        return {n: z.read(n) for n in z.namelist() if n.startswith("binaries/") and n[-1] != "/"}


@pytest.mark.parametrize("kind", NATIVE)
def test_no_python_in_shared_objects(fmus, kind, tmp_path):
    """No shipped ELF needs libpython or has an undefined Py* symbol (readelf)."""
    import shutil

    if shutil.which("readelf") is None:
        pytest.skip("no readelf")
    elfs = {n: b for n, b in _binaries(kind).items() if n.endswith(".so")}
    assert elfs
    for name, data in elfs.items():
        p = tmp_path / Path(name).name
        p.write_bytes(data)
        dyn = subprocess.run(["readelf", "-d", str(p)], capture_output=True, text=True).stdout
        needed = [ln for ln in dyn.splitlines() if "NEEDED" in ln]
        assert needed and not any("python" in ln.lower() for ln in needed), needed
        syms = subprocess.run(["readelf", "--dyn-syms", "-W", str(p)], capture_output=True,
                              text=True).stdout
        undef = [f[7].split("@")[0] for ln in syms.splitlines()
                 if len(f := ln.split()) >= 8 and f[6] == "UND"]
        assert undef and not [s for s in undef if s.startswith(("Py", "_Py"))], undef
        assert set(undef) <= _LIBC, set(undef) - _LIBC


_LIBC = {"strtod", "calloc", "malloc", "free", "memcpy", "memset", "memcmp", "strcmp", "strlen",
         "strchr", "strncmp", "strncpy", "snprintf", "vsnprintf", "fopen", "fclose", "fgets",
         "localeconv", "exp", "expm1", "atan2", "sqrt", "hypot", "frexp", "ldexp", "ceil", "floor",
         "__ctype_b_loc", "__ctype_tolower_loc", "__stack_chk_fail", "__cxa_finalize",
         "_ITM_deregisterTMCloneTable", "_ITM_registerTMCloneTable", "__gmon_start__",
         "__isoc99_sscanf", "fabs", "__memcpy_chk", "__snprintf_chk", "__vsnprintf_chk",
         "__strncpy_chk", "__fprintf_chk", "tolower",
         # parameter files: opened O_NONBLOCK and fstat-checked (regular, bounded) before reading
         "open", "fstat", "fdopen", "close", "stat", "feof", "__errno_location"}


@pytest.mark.parametrize("kind", NATIVE)
def test_win64_dll_exports_fmi_and_imports_no_python(win64_fmus, kind):
    pefile = pytest.importorskip("pefile")
    plat = "win64" if kind == "native-fmi2" else "x86_64-windows"
    data = _binaries(kind, win64_fmus).get(f"binaries/{plat}/VFSBearing.dll")
    if data is None:
        pytest.skip("no win64 cross compiler (x86_64-w64-mingw32-gcc or ziglang)")
    pe = pefile.PE(data=data)
    exports = {e.name.decode() for e in pe.DIRECTORY_ENTRY_EXPORT.symbols if e.name}
    prefix = "fmi2" if kind == "native-fmi2" else "fmi3"
    want = {"DoStep", "Instantiate" if prefix == "fmi2" else "InstantiateCoSimulation",
            "FreeInstance", "GetFMUstate" if prefix == "fmi2" else "GetFMUState",
            "SerializeFMUstate" if prefix == "fmi2" else "SerializeFMUState", "Reset",
            "Terminate", "GetVersion", "SetDebugLogging"}
    assert {prefix + w for w in want} <= exports
    assert {e for e in exports if not e.startswith(prefix)} == set()
    dlls = [i.dll.decode().lower() for i in pe.DIRECTORY_ENTRY_IMPORT]
    assert not [d for d in dlls if "python" in d], dlls
    record(kind, "pefile (exports, imports)", kind[-1], "win64",
           f"{prefix} API exported; imports {', '.join(sorted(dlls))}")


def test_cross_cache_reuses_binaries_by_the_hash_of_their_inputs(tmp_path, monkeypatch):
    """build.py's cache of cross-compiled binaries (fmu_src.native_fmu.cached_binary, driven
    here with the host compiler): a second build copies the stored binary, a changed header
    (the generated variable table) or a changed flag makes another key and compiles afresh."""
    from fmu_src import native_fmu as nf

    cc = nf.compiler("x86_64-linux")
    if cc is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert nf.cache_dir() == tmp_path / "cache" / "vfs-twin" / "cross"
    table = nf.bearing_table()
    gen = tmp_path / "gen"
    gen.mkdir()
    (gen / "vfs_fmu_vars.h").write_text(nf.c_header(table, nf.token(table, 2)))
    key = nf.cross_key(2, "x86_64-linux", gen, cc)
    assert len(key) == 64 and key == nf.cross_key(2, "x86_64-linux", gen, cc)
    assert nf.cross_key(2, "x86_64-linux", gen, cc, empty=True) != key
    assert nf.cross_key(3, "x86_64-linux", gen, cc) != key
    out, cached = nf.cached_binary(2, "x86_64-linux", tmp_path / "a.so", gen, cc)
    assert not cached and (nf.cache_dir() / key / "VFSBearing.so").read_bytes() == out.read_bytes()
    compiled = []
    monkeypatch.setattr(nf, "compile_binary", lambda *a, **k: compiled.append(a))
    out2, cached = nf.cached_binary(2, "x86_64-linux", tmp_path / "b.so", gen, cc)
    assert cached and not compiled and out2.read_bytes() == out.read_bytes()
    (gen / "vfs_fmu_vars.h").write_text(nf.c_header(table, nf.token(table, 3)))
    assert nf.cross_key(2, "x86_64-linux", gen, cc) != key
    assert not nf.cached_binary(2, "x86_64-linux", tmp_path / "c.so", gen, cc)[1]
    assert len(compiled) == 1


# ------------------------------------------------------------------ equality
def _sine(dt=1e-3, T=2.0, A=0.2, cycles=2):
    t = np.arange(0.0, cycles * T + dt / 2, dt)
    ux = A * np.sin(2 * np.pi * t / T)
    return t, ux, np.zeros_like(t), np.gradient(ux, t), np.zeros_like(t)


def _run(kind, t, ux, uy, vx, vy, params=None):
    u = Unit(fmu(kind), kind)
    try:
        u.init({"W": W, **(params or {})})
        return drive(u, t, ux, uy, vx, vy)
    finally:
        u.close()


@pytest.mark.parametrize("motion", ["sine", "orbit"])
def test_native_equals_simulate_and_pythonfmu(fmus, motion):
    if motion == "sine":
        t, ux, uy, vx, vy = _sine()
    else:
        t, ux, uy, vx, vy = orbit(4000)
    ref = simulate(load_bearing("table2.5-group2"), t, ux, uy, W=W, vx=vx, vy=vy)
    peak = float(np.max(np.hypot(ref["Fx"], ref["Fy"])))
    got = {k: _run(k, t, ux, uy, vx, vy) for k in ALL}
    for k in ALL:
        for c in ("Fx", "Fy"):
            assert np.max(np.abs(got[k][c] - ref[c])) <= 1e-9 * peak, (k, c)
    for c in OUT:  # FMI 3 equals FMI 2, to the bit
        assert np.array_equal(got["native-fmi2"][c], got["native-fmi3"][c]), c
    for c in ("Fx", "Fy", "N"):
        assert np.max(np.abs(got["native-fmi2"][c] - got["pythonfmu"][c])) <= 1e-9 * peak
    for k in NATIVE:
        record(k, "fmpy step API", k[-1], "linux64", f"equal to simulate ({motion})")
    record("pythonfmu", "fmpy step API", "2", "linux64", "equal to simulate")


def _random_bearing(rng, n):
    R = float(rng.uniform(2.0, 6.0))
    r0 = float(rng.uniform(0.05, 0.15))
    radii = np.sort(rng.uniform(0.1, 0.9, n)) + np.arange(n) * 1e-3
    rings = []
    p = {"R": R, "r0": r0, "n_rings": n, "activation_displacement": float(rng.uniform(5e-6, 5e-5))}
    for i, ro in enumerate(radii, start=1):
        mu = float(rng.uniform(0.03, 0.15))
        coulomb = bool(rng.integers(2))
        ratio = 1.0 if coulomb else float(rng.uniform(0.3, 0.9))
        alpha = 0.0 if coulomb else float(rng.uniform(5, 50))
        law = ({"law": "coulomb", "mu": mu} if coulomb else
               {"law": "mokha", "mu_max": mu, "mu_ratio": ratio, "alpha": alpha})
        rings.append({"outer_radius": float(ro), "friction": law})
        p.update({f"ring[{i}].outer_radius": float(ro), f"ring[{i}].mu_max": mu,
                  f"ring[{i}].mu_ratio": ratio, f"ring[{i}].alpha": alpha})
    spec = BearingSpec.from_dict({"radius_of_curvature": R, "pad_radius": r0, "rings": rings,
                                  "activation_displacement": p["activation_displacement"]})
    return spec, p


@pytest.mark.parametrize("seed", range(6))
def test_random_bearings_1_to_5_rings(fmus, seed):
    """Random bearings of 1-5 rings (Mokha and Coulomb rings) set through the parameters:
    forces equal simulate and the pythonfmu FMU to 1e-9 of the peak; FMI 3 equals FMI 2."""
    rng = np.random.default_rng(100 + seed)
    n = 1 + seed % 5
    spec, params = _random_bearing(rng, n)
    t, ux, uy, vx, vy = orbit(2500, a=0.9 * float(max(spec.outer_radii)))
    ref = simulate(spec, t, ux, uy, W=W, vx=vx, vy=vy)
    peak = float(np.max(np.hypot(ref["Fx"], ref["Fy"])))
    got = {k: _run(k, t, ux, uy, vx, vy, params) for k in ALL}
    for k in ALL:
        for c in ("Fx", "Fy"):
            assert np.max(np.abs(got[k][c] - ref[c])) <= 1e-9 * peak, (k, c, n)
    assert all(np.array_equal(got["native-fmi2"][c], got["native-fmi3"][c]) for c in OUT)


def test_simulate_fmu_both_versions(fmus):
    from fmpy import simulate_fmu

    t, ux, uy, vx, vy = orbit(3000)
    sig = np.zeros(len(t), dtype=[("time", float), *((n, float) for n in IN)])
    sig["time"], sig["ux"], sig["uy"], sig["vx"], sig["vy"], sig["W"] = t, ux, uy, vx, vy, W
    ref = simulate(load_bearing("table2.5-group2"), t, ux, uy, W=W, vx=vx, vy=vy)
    peak = float(np.max(np.hypot(ref["Fx"], ref["Fy"])))
    for k in NATIVE:
        res = simulate_fmu(str(fmu(k)), start_time=0.0, stop_time=float(t[-1]), step_size=1e-3,
                           output_interval=1e-3, input=sig, output=["Fx", "Fy"],
                           start_values={"W": W})
        assert len(res["time"]) == len(t)
        for c in ("Fx", "Fy"):  # outputs at t_k+1 answer the inputs at t_k (docs/fmu.md)
            assert np.max(np.abs(res[c][1:] - ref[c][:-1])) <= 1e-9 * peak, (k, c)
        record(k, "fmpy simulate_fmu", k[-1], "linux64", "equal to simulate")


def test_substeps_match_python_fmu(fmus):
    rng = np.random.default_rng(3)
    h = rng.uniform(0.5e-3, 1.5e-3, 1500)
    t = np.concatenate(([0.0], np.cumsum(h)))
    ux, uy = 0.2 * np.sin(np.pi * t), 0.1 * (1 - np.cos(np.pi * t))
    vx, vy = np.gradient(ux, t), np.gradient(uy, t)
    got = {k: _run(k, t, ux, uy, vx, vy, {"max_internal_step": 0.25e-3}) for k in ALL}
    peak = float(np.max(np.abs(got["pythonfmu"]["Fx"])))
    for k in NATIVE:
        assert np.max(np.abs(got[k]["Fx"] - got["pythonfmu"]["Fx"])) <= 1e-9 * peak


# ------------------------------------------------------------------ rollback
def _steps(u: Unit, rows, t0, h=1e-3):
    out = []
    for k, r in enumerate(rows):
        u.set_real(IN, list(r))
        u.step(t0 + k * h, h)
        out.append(u.get_real(OUT) + [float(u.sliding())])
    return np.array(out)


def _rows(t0, n, h=1e-3):
    t = t0 + h * np.arange(1, n + 1)
    ux, uy = 0.15 * np.sin(2 * np.pi * t / 1.5), 0.05 * np.cos(2 * np.pi * t / 1.5)
    return np.column_stack([ux, uy, np.gradient(ux, t), np.gradient(uy, t), np.full(n, W)])


@pytest.mark.parametrize("kind", NATIVE)
def test_rollback_bit_identical(fmus, kind):
    u = Unit(fmu(kind), "a")
    other = Unit(fmu(kind), "b")
    try:
        u.init({"W": W})
        _steps(u, _rows(0.0, 700), 0.0)
        st = u.get_state()
        ser = u.serialize(st)
        nxt = _rows(0.7, 300)
        a = _steps(u, nxt, 0.7)
        u.set_state(st)
        assert np.array_equal(a, _steps(u, nxt, 0.7))
        u.set_state(st)
        _steps(u, nxt[::-1] * 0.5, 0.7)  # another guess, then back
        u.set_state(st)
        assert np.array_equal(a, _steps(u, nxt, 0.7))
        u.free_state(st)
        u.set_state(u.deserialize(ser))
        assert np.array_equal(a, _steps(u, nxt, 0.7))
        other.init({"W": 2 * W, "R": 2.0})  # other parameters: the state restores them
        other.set_state(other.deserialize(ser))
        assert np.array_equal(a, _steps(other, nxt, 0.7))
        assert other.get_real(["R"]) == [4.5]
    finally:
        u.close()
        other.close()
    record(kind, "fmpy step API", kind[-1], "linux64", "rollback bit-identical")


# ------------------------------------------------------------------ errors
BAD = [
    ({"n_rings": 7}, "n_rings"),
    ({"n_rings": 0}, "n_rings"),
    ({"ring[2].outer_radius": 0.1}, "ring[2].outer_radius"),
    ({"r0": -0.1}, "r0"),
    ({"ring[1].mu_max": float("nan")}, "ring[1].mu_max"),
    ({"ring[2].mu_ratio": 1.5}, "ring[2].mu_ratio"),
    ({"activation_displacement": 0.0}, "activation_displacement"),
    ({"max_internal_step": 0.0}, "max_internal_step"),
    ({"R": 0.3}, "ring[2].outer_radius"),
    ({"W": -5.0}, "W"),
    ({"ux": float("inf")}, "ux"),
]


@pytest.mark.parametrize("kind", ALL)
@pytest.mark.parametrize(("values", "name"), BAD, ids=[b[1] + str(i) for i, b in enumerate(BAD)])
def test_bad_parameter_is_error_naming_it_in_every_fmu(fmus, kind, values, name):
    from fmpy.fmi1 import FMICallException

    u = Unit(fmu(kind))
    try:
        with pytest.raises(FMICallException) as ei:
            u.init({"W": W, **values})
        assert ei.value.status == 3  # Error, not Fatal
        assert any(name in m for m in u.log), u.log
    finally:
        u.close()


@pytest.mark.parametrize("kind", NATIVE)
def test_nan_input_and_bad_tunable_then_continue(fmus, kind):
    from fmpy.fmi1 import FMICallException

    u = Unit(fmu(kind))
    try:
        u.init({"W": W})
        seq = _rows(0.0, 300)
        _steps(u, seq[:200], 0.0)
        st = u.get_state()
        ref = _steps(u, seq[200:], 0.2)
        u.set_state(st)
        bad = seq[200].copy()
        bad[3] = math.nan
        with pytest.raises(FMICallException) as ei:
            _steps(u, [bad], 0.2)
        assert ei.value.status == 3 and any("input vy is nan" in m for m in u.log), u.log
        assert np.array_equal(_steps(u, seq[200:], 0.2), ref)  # nothing changed
        u.set_state(st)
        u.set({"n_rings": 9})
        with pytest.raises(FMICallException):
            _steps(u, seq[200:201], 0.2)
        assert any("n_rings" in m for m in u.log)
        u.set({"n_rings": 2})
        assert np.array_equal(_steps(u, seq[200:], 0.2), ref)
    finally:
        u.close()
    record(kind, "fmpy step API", kind[-1], "linux64", "errors: fmi Error + message")


@pytest.mark.parametrize("kind", NATIVE)
def test_substep_bound(fmus, kind):
    from fmpy.fmi1 import FMICallException

    u = Unit(fmu(kind))
    try:
        u.init({"W": W, "max_internal_step": 1e-12})
        with pytest.raises(FMICallException) as ei:
            u.step(0.0, 1e-3)
        assert ei.value.status == 3 and any("max_internal_step" in m and "100000" in m
                                            for m in u.log), u.log
    finally:
        u.close()


MISUSE = r"""
import sys, math
sys.path[:0] = [{tests!r}, {root!r}]
from native_testlib import Unit
from fmpy.fmi1 import FMICallException
u = Unit({path!r})
def case(name, f):
    try:
        f()
        print(name, 0)
    except FMICallException as e:
        print(name, e.status)
case("doStep_before_init", lambda: u.step(0.0, 1e-3))
u.init({{"W": 1e6}})
case("h_zero", lambda: u.step(0.0, 0.0))
case("h_negative", lambda: u.step(0.0, -1e-3))
case("ok_step", lambda: u.step(0.0, 1e-3))
case("time_backwards", lambda: u.step(-0.5, 1e-3))
case("huge_h", lambda: u.step(1e-3, 1e4))
case("unknown_vr", lambda: u.fmu.getReal([9999]) if u.fmi == 2 else u.fmu.getFloat64([9999]))
case("set_string_on_real", lambda: u.fmu.setString([u.vr["R"]], ["x"]))
case("set_output", lambda: u.set_real(["Fx"], [1.0]))
case("deserialize_junk", lambda: u.deserialize(bytes(range(256)) * 3))
st = u.get_state()
data = bytearray(u.serialize(st))
data[-1] ^= 0xFF
case("deserialize_corrupt", lambda: u.deserialize(bytes(data)))
case("deserialize_truncated", lambda: u.deserialize(bytes(data[:40])))
u.free_state(st)
case("set_freed_state", lambda: u.set_state(st))
case("enter_init_twice", lambda: u.fmu.enterInitializationMode())
case("still_usable", lambda: u.step(1e-3, 1e-3))
u.fmu.terminate()
case("step_after_terminate", lambda: u.step(2e-3, 1e-3))
free = u.fmu.fmi2FreeInstance if u.fmi == 2 else u.fmu.fmi3FreeInstance
free(u.fmu.component)
free(u.fmu.component)  # double free: refused by the instance's magic number
print("survived")
"""


@pytest.mark.parametrize("kind", NATIVE)
def test_misuse_in_subprocess_host_survives(fmus, kind):
    """Each misuse returns Error (3), never Fatal, and the host process survives all."""
    code = MISUSE.format(tests=str(ROOT / "tests" / "fmu"), root=str(ROOT), path=str(fmu(kind)))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "survived" in r.stdout, r.stdout + r.stderr
    got = dict(ln.split() for ln in r.stdout.splitlines() if ln.count(" ") == 1)
    assert got.pop("ok_step") == "0" and got.pop("still_usable") == "0"
    assert set(got.values()) == {"3"}, got
    assert len(got) == 14
    record(kind, "fmpy (misuse suite, subprocess)", kind[-1], "linux64",
           f"{len(got)} misuse cases -> Error, host survives")


# ------------------------------------------------------------------ baking a bearing
def _bake(source, out, fmi=2, dest=None):
    return subprocess.run([sys.executable, str(ROOT / "build.py"), "--dest", str(dest),
                           "--bearing", str(source), "--out", str(out), "--fmi", str(fmi)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("fmi", [2, 3])
def test_bake_bearing_file_into_start_values(fmus, tmp_path, fmi):
    from fmpy import read_model_description

    spec = load_bearing("table2.2-vfs")
    path = tmp_path / "b.json"
    save_bearing(spec, path)
    out = tmp_path / "MyBearing.fmu"
    r = _bake(path, out, fmi, fmus)
    assert r.returncode == 0, r.stderr
    md = {v.name: v for v in read_model_description(str(out)).modelVariables}
    assert int(md["n_rings"].start) == spec.n_rings
    assert float(md["ring[1].outer_radius"].start) == spec.outer_radii[0]
    with zipfile.ZipFile(out) as z:
        assert "resources/vfs_parameters.txt" in z.namelist()
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(out)) == []
    t, ux, uy, vx, vy = _sine(A=0.3)
    u = Unit(out)
    try:
        u.init({"W": W})  # no parameter set: the baked start values are the bearing
        got = drive(u, t, ux, uy, vx, vy)
    finally:
        u.close()
    ref = simulate(spec, t, ux, uy, W=W, vx=vx, vy=vy)
    assert np.max(np.abs(got["Fx"] - ref["Fx"])) <= 1e-9 * np.max(np.abs(ref["Fx"]))


@pytest.mark.parametrize(
    ("bearing", "what"),
    [
        ({"rings": 6}, "rings"),
        ({"k_init": 1e8}, "k_init"),
        ({"flat": True}, "radius_of_curvature"),
        ({"iteration": {"max_iter": 40}}, "iteration"),
    ],
)
def test_bake_refuses_what_the_native_element_cannot_do(fmus, tmp_path, bearing, what):
    d = load_bearing("table2.5-group2").to_dict()
    if "rings" in bearing:
        d["rings"] = [{"outer_radius": 0.12 + 0.1 * i, "friction": {"law": "coulomb", "mu": 0.05}}
                      for i in range(bearing["rings"])]
    if "k_init" in bearing:
        d.pop("activation_displacement")
        d["k_init"] = bearing["k_init"]
    if "flat" in bearing:
        d["radius_of_curvature"] = None
    if "iteration" in bearing:
        d["iteration"] = bearing["iteration"]
    (tmp_path / "b.json").write_text(__import__("json").dumps(d))
    out = tmp_path / "x.fmu"
    r = _bake(tmp_path / "b.json", out, 2, fmus)
    assert r.returncode == 2 and what in r.stderr and len(r.stderr.splitlines()) == 1, r.stderr
    assert not out.exists()


def test_bake_preset_and_runtime_parameter_file(fmus, tmp_path):
    """A preset bakes; the baked parameter file also works as the native bearing_file, and a
    JSON bearing_file is refused by the native FMU with a message naming the way to bake."""
    from fmpy.fmi1 import FMICallException

    out = tmp_path / "p.fmu"
    assert _bake("table2.2-vfs", out, 2, fmus).returncode == 0
    with zipfile.ZipFile(out) as z:
        text = z.read("resources/vfs_parameters.txt").decode()
    pf = tmp_path / "bearing.txt"
    pf.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("token")))
    t, ux, uy, vx, vy = _sine(A=0.3)
    a = Unit(out)
    b = Unit(fmu("native-fmi2"))
    try:
        a.init({"W": W})
        b.init({"W": W, "bearing_file": str(pf)})
        assert np.array_equal(drive(a, t, ux, uy, vx, vy)["Fx"], drive(b, t, ux, uy, vx, vy)["Fx"])
    finally:
        a.close()
        b.close()
    c = Unit(fmu("native-fmi2"))
    try:
        js = tmp_path / "b.json"
        save_bearing(load_bearing("table2.2-vfs"), js)
        with pytest.raises(FMICallException):
            c.init({"W": W, "bearing_file": str(js)})
        assert any("bearing_file" in m and "build.py --bearing" in m for m in c.log), c.log
    finally:
        c.close()
