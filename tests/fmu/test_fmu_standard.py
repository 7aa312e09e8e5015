"""The FMUs as the FMI standard reads them (issue 26 item 4): documentation/ in every FMU
(index.html from the variable table, licenses/, externalDependencies.txt for pythonfmu), fmpy's
validation of every FMU, serialized states resuming in a freshly instantiated instance (fmpy and
the project's C host), fmi2Terminate refused in initialization mode, one spelling of the start
values in the pythonfmu and native builds."""

from __future__ import annotations

import html
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmu_testlib import ROOT
from native_testlib import OUT, Unit, W, orbit, unzip

pytestmark = pytest.mark.integration

#: every FMU of a session build: path below the build directory -> native?
ALL = {"VFSBearing.fmu": False, "ShearBuilding.fmu": False, "TrivialBearing.fmu": False,
       "native/fmi2/VFSBearing.fmu": True, "native/fmi3/VFSBearing.fmu": True}
BEARINGS = {"pythonfmu": "VFSBearing.fmu", "native-fmi2": "native/fmi2/VFSBearing.fmu",
            "native-fmi3": "native/fmi3/VFSBearing.fmu"}


def _zip(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


def _variables(md: bytes) -> dict[str, dict[str, str | None]]:
    """name -> causality, unit, start of each variable of a modelDescription (FMI 2 or 3)."""
    root = ET.fromstring(md)
    out: dict[str, dict[str, str | None]] = {}
    mv = root.find("ModelVariables")
    assert mv is not None
    for el in mv:
        typed = next(iter(el)) if el.tag == "ScalarVariable" else el
        start = typed.get("start")
        if start is None and (s := typed.find("Start")) is not None:
            start = s.get("value")
        out[el.get("name", "")] = {"causality": el.get("causality"), "unit": typed.get("unit"),
                                   "start": start}
    return out


@pytest.mark.parametrize("path", list(ALL))
def test_documentation_in_every_fmu(fmus, path):
    """documentation/index.html and licenses/ in every FMU; index.html lists every variable of
    the modelDescription with its unit and start, the units, the declared input timing and how
    to run it; a pythonfmu FMU has externalDependencies.txt and pythonfmu's license."""
    files = _zip(fmus / path)
    native = ALL[path]
    assert files["documentation/licenses/LICENSE.txt"] == (ROOT / "LICENSE").read_bytes()
    components = files["documentation/licenses/components.txt"].decode()
    page = html.unescape(files["documentation/index.html"].decode())
    for name, v in _variables(files["modelDescription.xml"]).items():
        cells = re.search(rf"<tr><td>{re.escape(name)}</td><td>\d+</td><td>{v['causality']}</td>"
                          r"<td>\w+</td><td>\w+</td><td>([^<]*)</td><td>([^<]*)</td>", page)
        assert cells is not None, name
        assert cells.group(1) == (v["unit"] or "") and cells.group(2) == (v["start"] or ""), name
    assert "resisting force" in page and "positive in compression" in page
    assert 'dependencies=""' in page
    # the input timing (docs/fmu.md, "Step semantics"): values at t, held or extrapolated
    assert "are their values at t, the start of the step" in page
    interp = {"TrivialBearing.fmu": "false", "native/fmi3/VFSBearing.fmu": None}.get(path, "true")
    assert (f"canInterpolateInputs = {interp}" in page if interp
            else "FMI 3.0 co-simulation has no input derivatives" in page)
    if path != "TrivialBearing.fmu":
        assert "vx is the time derivative of ux" in page
    states = "false" if path == "TrivialBearing.fmu" else "true"
    assert f"canSerializeFMUstate = {states}" in page
    assert "How to run it" in page and "doStep(t, h)" in page
    if native:
        assert "documentation/externalDependencies.txt" not in files
        assert "no Python" in page and "FMI 2.0 / FMI 3.0 headers" in components
        return
    deps = files["documentation/externalDependencies.txt"].decode()
    import importlib.metadata as md

    vi = sys.version_info
    assert f"CPython {vi.major}.{vi.minor} (=={vi.major}.{vi.minor}.*), x86_64" in deps
    assert f"libpython{vi.major}.{vi.minor}" in deps
    assert files["documentation/licenses/pythonfmu-LICENSE.txt"].startswith(b"MIT License") or \
        b"Permission is hereby granted" in files["documentation/licenses/pythonfmu-LICENSE.txt"]
    assert f"pythonfmu {md.version('pythonfmu')}" in components
    if path != "TrivialBearing.fmu":  # the bearing and the structure need numpy
        assert f"numpy >=2.4 (built and tested with {md.version('numpy')})" in deps
        assert "numpy" in components
    if path == "ShearBuilding.fmu":  # the exact discretization's expm
        assert f"  - scipy >=1.17 (built and tested with {md.version('scipy')})" in deps


def test_index_html_variables_are_the_slave_table(fmus):
    """The variables of the native FMUs' index.html are those of the one table
    (fmu_src.native_fmu.bearing_table, the pythonfmu slave's own), in its order, in every
    build."""
    from fmu_src.native_fmu import bearing_table

    table = bearing_table()
    for path in ("VFSBearing.fmu", "native/fmi2/VFSBearing.fmu"):
        names = [v.name for v in table]
        page = html.unescape(_zip(fmus / path)["documentation/index.html"].decode())
        assert re.findall(r"<tr><td>([^<]+)</td><td>\d+</td>", page) == names


@pytest.mark.parametrize("path", list(ALL))
def test_fmpy_validate_every_fmu(fmus, path):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus / path)) == []


def test_start_values_spelled_alike_in_both_builds(fmus):
    """One spelling of every start value in the pythonfmu and the native builds (the shortest
    round-trip repr: mu_max is 0.07, not pythonfmu's %.16g 0.07000000000000001)."""
    from fmu_src import native_fmu as nf

    files = {k: _zip(fmus / p)["modelDescription.xml"] for k, p in BEARINGS.items()}
    py = _variables(files["pythonfmu"])
    assert py["ring[1].mu_max"]["start"] == "0.07"
    for kind in ("native-fmi2", "native-fmi3"):
        nat = _variables(files[kind])
        assert {n: v["start"] for n, v in py.items()} == \
            {n: v["start"] for n, v in nat.items() if n != "time"}, kind
        assert {v.name for v in nf.bearing_table()} == set(py)
    for v in py.values():  # every Real start round-trips to the table's value
        s = v["start"]
        if s not in (None, "", "true", "false") and "." in s:
            assert repr(float(s)) == s
    shear = _variables(_zip(fmus / "ShearBuilding.fmu")["modelDescription.xml"])
    assert shear["pulse_phase_y"]["start"] == repr(np.pi / 2)  # %.16g does not round-trip it


# ------------------------------------------------------------------ FMU states
N_BEFORE, N_AFTER, H = 700, 300, 1e-3


def _inputs(k: int) -> list[float]:
    t, ux, uy, vx, vy = orbit(k, H)
    return [float(ux[k]), float(uy[k]), float(vx[k]), float(vy[k]), W]


@pytest.mark.parametrize("kind", list(BEARINGS))
def test_serialized_state_resumes_in_a_fresh_instance(fmus, kind):
    """fmpy: A runs 700 steps, its state is serialized; B, freshly instantiated (no setup, no
    initialization), deserializes and sets it: B's getReal and doStep work and its next 300
    outputs equal A's continuation bitwise, the first row included."""
    t, ux, uy, vx, vy = orbit(N_BEFORE + N_AFTER, H)
    a = Unit(fmus / BEARINGS[kind], "a")
    b = None
    try:
        a.init({"W": W})
        setr = a.fmu.setReal if a.fmi == 2 else a.fmu.setFloat64
        for k in range(1, N_BEFORE + 1):
            setr(a.ins, [ux[k], uy[k], vx[k], vy[k], W])
            a.step(t[k - 1], H)
        assert a.sliding()
        st = a.get_state()
        data = a.serialize(st)
        a.free_state(st)
        at_state = a.get_real(OUT)
        b = Unit(fmus / BEARINGS[kind], "b", setup=False)
        st_b = b.deserialize(data)
        b.set_state(st_b)
        b.free_state(st_b)
        assert b.get_real(OUT) == at_state, b.log
        rows = {"a": [], "b": []}
        for k in range(N_BEFORE + 1, N_BEFORE + N_AFTER + 1):
            for name, u in (("a", a), ("b", b)):
                (u.fmu.setReal if u.fmi == 2 else u.fmu.setFloat64)(
                    u.ins, [ux[k], uy[k], vx[k], vy[k], W])
                u.step(t[k - 1], H)
                rows[name].append(u.get_real(OUT))
        ra, rb = np.array(rows["a"]), np.array(rows["b"])
        assert ra[0].tobytes() == rb[0].tobytes()
        assert ra.tobytes() == rb.tobytes()
        assert not b.log, b.log
    finally:
        a.close()
        if b is not None:
            b.close()


_RESUME = r"""
import sys
import numpy as np
sys.path[:0] = [{tests!r}, {root!r}]
from native_testlib import OUT, Unit, W, orbit
t, ux, uy, vx, vy = orbit({n}, {h!r})
b = Unit({path!r}, "b", setup=False)
st = b.deserialize(open({state!r}, "rb").read())
b.set_state(st)
b.free_state(st)
rows = [b.get_real(OUT)]
setr = b.fmu.setReal if b.fmi == 2 else b.fmu.setFloat64
for k in range({k0} + 1, {n} + 1):
    setr(b.ins, [ux[k], uy[k], vx[k], vy[k], W])
    b.step(t[k - 1], {h!r})
    rows.append(b.get_real(OUT))
assert not b.log, b.log
open({out!r}, "wb").write(np.array(rows).tobytes())
b.close()
"""


@pytest.mark.parametrize("kind", list(BEARINGS))
def test_serialized_state_resumes_in_another_process(fmus, kind, tmp_path):
    """What fmusim's --final-fmu-state-file / --initial-fmu-state-file do: the serialized state
    written to a file by one process, read by a new process into a freshly instantiated
    instance (no setup, no initialization): the row at the state and the next 300 equal A's
    bitwise."""
    t, ux, uy, vx, vy = orbit(N_BEFORE + N_AFTER, H)
    a = Unit(fmus / BEARINGS[kind], "a")
    try:
        a.init({"W": W})
        setr = a.fmu.setReal if a.fmi == 2 else a.fmu.setFloat64
        rows = []
        for k in range(1, N_BEFORE + N_AFTER + 1):
            setr(a.ins, [ux[k], uy[k], vx[k], vy[k], W])
            a.step(t[k - 1], H)
            if k == N_BEFORE:
                st = a.get_state()
                (tmp_path / "state.bin").write_bytes(a.serialize(st))
                a.free_state(st)
            if k >= N_BEFORE:
                rows.append(a.get_real(OUT))
    finally:
        a.close()
    code = _RESUME.format(tests=str(ROOT / "tests" / "fmu"), root=str(ROOT), n=N_BEFORE + N_AFTER,
                          h=H, k0=N_BEFORE, path=str(fmus / BEARINGS[kind]),
                          state=str(tmp_path / "state.bin"), out=str(tmp_path / "rows.bin"))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    got = np.frombuffer((tmp_path / "rows.bin").read_bytes()).reshape(-1, len(OUT))
    want = np.array(rows)
    assert got.shape == want.shape == (N_AFTER + 1, len(OUT))
    assert got[0].tobytes() == want[0].tobytes()  # the first row after resume
    assert got.tobytes() == want.tobytes()


def test_structure_state_resumes_in_a_fresh_instance(fmus):
    """The same for the structure FMU (ShearBuilding), driven by its built-in pulse."""
    from fmu_testlib import Slave

    path = fmus / "ShearBuilding.fmu"
    params = {"pulse_amplitude_x": 1.5, "pulse_amplitude_y": 1.0}
    outs = ("ux", "uy", "vx", "vy", "ax", "ay", "roof_ux", "roof_uy")
    a = Slave(path, "a")
    try:
        a.init(reals=params)
        for k in range(200):
            a.fmu.doStep(k * H, H)
        data = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from fmu_src.system import make_callbacks

        md = read_model_description(str(path))
        log: list[str] = []
        b = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier="ShearBuilding", instanceName="b")
        b.instantiate(callbacks=make_callbacks(log))
        b.setFMUstate(b.deSerializeFMUstate(data))
        ra, rb = [], []
        for k in range(200, 300):
            a.fmu.doStep(k * H, H)
            b.doStep(k * H, H)
            ra.append(a.fmu.getReal(a.refs(outs)))
            rb.append(b.getReal(a.refs(outs)))
        assert np.array(ra).tobytes() == np.array(rb).tobytes() and not log, log
        b.terminate()
        b.freeInstance()
    finally:
        a.close()


def test_c_host_resumes_a_serialized_state_in_a_fresh_instance(fmus, tmp_path):
    """The project's C host (fmu_src/native/host.c ``resume``, under ``env -i``): the native FMI
    2 FMU's serialized state, restored into a freshly instantiated instance, continues A's run
    bitwise, first row identical."""
    from fmu_src.native_fmu import NativeBuildError, compile_host

    try:
        host = compile_host(tmp_path / "host")
    except NativeBuildError as exc:
        pytest.skip(str(exc))
    d = unzip(fmus / BEARINGS["native-fmi2"], tmp_path / "n")
    r = subprocess.run(["env", "-i", str(host), str(d), "resume", str(N_BEFORE), str(N_AFTER),
                        repr(H)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    rows = [ln.split()[2:] for ln in r.stdout.splitlines() if ln.startswith("row ")]
    assert len(rows) == N_AFTER
    assert rows[0][:2] == rows[0][2:]  # %.17g: the first row bitwise
    assert all(row[:2] == row[2:] for row in rows)
    assert f"resume steps {N_BEFORE} {N_AFTER}" in r.stdout and "differing 0" in r.stdout


# The Reference-FMUs' fmusim 0.0.39 (docs/fmu.md, "Third-party checks") passes the FMU state
# itself, not the address of its variable, to fmi2FreeFMUstate / fmi3FreeFMUState after it
# saved or restored a state file: both FMUs crashed on it (the native one dereferenced its own
# handle, the shim its magic number). The state's address is checked before it is used.
_WRONG_POINTER = r"""
import ctypes, sys
sys.path[:0] = [{tests!r}, {root!r}]
from native_testlib import Unit, W
from fmpy.fmi1 import FMICallException
u = Unit({path!r})
def status(f, *args):
    try:
        f(u.fmu.component, *args)
        return 0
    except FMICallException as e:
        return e.status
u.init({{"W": W}})
u.step(0.0, 1e-3)
st = u.get_state()
data = u.serialize(st)
wrong = ctypes.cast(ctypes.c_void_p(st.value), ctypes.POINTER(ctypes.c_void_p))
v = "fmi2" if u.fmi == 2 else "fmi3"
S = "FMUstate" if u.fmi == 2 else "FMUState"
free, get = getattr(u.fmu, v + "Free" + S), getattr(u.fmu, v + "Get" + S)
des = getattr(u.fmu, v + ("DeSerializeFMUstate" if u.fmi == 2 else "DeserializeFMUState"))
buf = (ctypes.c_char if u.fmi == 2 else ctypes.c_ubyte) * len(data)
buf = buf.from_buffer_copy(data)
print("STATUS", status(free, wrong), status(get, wrong), status(des, buf, len(data), wrong))
u.set_state(st)  # the state survived and is still this FMU's
u.step(1e-3, 1e-3)
u.free_state(st)
print("LOG", u.log)
u.close()
print("SURVIVED")
"""


@pytest.mark.parametrize("kind", list(BEARINGS))
def test_a_state_where_its_address_belongs_is_refused(fmus, kind):
    """freeFMUState, getFMUState and deserializeFMUState given the FMU state itself where the
    address of the host's state variable belongs (what fmusim 0.0.39 does in freeFMUState):
    each is fmi2Error/fmi3Error with a logged message, nothing is freed or written, the host
    survives and the state and the instance go on (in a subprocess: a crash is a failure)."""
    code = _WRONG_POINTER.format(tests=str(ROOT / "tests" / "fmu"), root=str(ROOT),
                                 path=str(fmus / BEARINGS[kind]))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180)
    out = r.stdout + r.stderr
    assert r.returncode == 0 and "SURVIVED" in out, out
    assert out.split("STATUS", 1)[1].split()[:3] == ["3", "3", "3"], out
    log = out.split("LOG", 1)[1]
    for fn in ("freeFMU", "getFMU", "eserializeFMU"):
        assert re.search(fn + r"[sS]tate: got an FMU state .*where the address of the host's "
                         r"state variable belongs: nothing done", log, re.I), (fn, log)


# ------------------------------------------------------------------ fmi2Terminate
@pytest.mark.parametrize("path", ["VFSBearing.fmu", "ShearBuilding.fmu",
                                  "native/fmi2/VFSBearing.fmu"])
def test_terminate_in_initialization_mode_is_an_error(fmus, path):
    """fmi2Terminate in initialization mode: fmi2Error with a logged message, the instance
    survives (initialization ends and a step runs); in step mode it is OK."""
    from fmpy.fmi1 import FMICallException
    from fmu_testlib import Slave

    s = Slave(fmus / path)
    try:
        s.fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as exc:
            s.fmu.terminate()
        assert exc.value.status == 3  # fmi2Error, not fmi2Fatal
        assert any("terminate" in m and "initialization" in m.lower() for m in s.log), s.log
        if "W" in s.vr and path != "ShearBuilding.fmu":
            s.fmu.setReal([s.vr["W"]], [W])
        s.fmu.exitInitializationMode()
        s.fmu.doStep(0.0, H)
        s.fmu.terminate()
    finally:
        s.fmu.freeInstance()


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_baked_fmu_documents_its_own_start_values(fmus, tmp_path, fmi):
    """build.py --bearing rewrites the start values; the baked FMU's index.html shows those
    (R of the baked bearing), not the template's, and equals the page made from its own
    modelDescription."""
    from bearing_model import load_bearing
    from fmu_src.bake import bake
    from fmu_src.fmu_docs import index_html

    spec = load_bearing("table2.3-fps")
    out = bake(spec, fmus / f"native/fmi{fmi}/VFSBearing.fmu", tmp_path / "b.fmu", "table2.3-fps")
    files = _zip(out)
    page = files["documentation/index.html"].decode()
    assert page == index_html(files["modelDescription.xml"], native=True)
    start_R = _variables(files["modelDescription.xml"])["R"]["start"]
    template_R = _variables(_zip(fmus / f"native/fmi{fmi}/VFSBearing.fmu")
                            ["modelDescription.xml"])["R"]["start"]
    assert start_R is not None and float(start_R) == pytest.approx(spec.radius_of_curvature)
    assert start_R != template_R  # 3.048 m baked over the template's 4.5 m
    row = re.search(r"<tr><td>R</td>.*?</tr>", page)
    assert row is not None and f"<td>{start_R}</td>" in row.group(0)
