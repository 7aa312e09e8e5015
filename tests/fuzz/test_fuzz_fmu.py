"""FMU misuse suite (issue 18): each case in its own subprocess (a host), against the
pythonfmu FMU and the native FMI 2 FMU through fmpy. Every misuse must be refused with
fmi2Error or fmi2Discard, never fmi2Fatal (libcosim aborts the host on Fatal), and the host
process must survive; after a recoverable error the instance goes on.

Cases: calls in the wrong FMI state, bad step sizes and times, too many sub-steps, unknown
value references and wrong types, outputs set, NaN/inf inputs, bad parameters and bearing
files, serialized states that are random bytes, corrupted or truncated, freed states used
again, double frees."""

from __future__ import annotations

import subprocess
import sys

import pytest
from fuzzlib import HELD, ROOT, TRIED, fuzz
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(ROOT / "tests" / "fmu"))

PRELUDE = r"""
import ctypes, math, os, sys
sys.path[:0] = [{tests!r}, {root!r}]
from native_testlib import Unit
from fmpy.fmi1 import FMICallException
u = Unit({path!r})
W = 1e6
def status(f):
    try:
        f()
        return 0
    except FMICallException as e:
        return e.status
def init(values=None):
    u.init({{"W": W, **(values or {{}})}})
def go():  # one good step after the FMU's time
    t = u.fmu_time
    u.step(t, 1e-3)
    u.fmu_time = t + 1e-3
u.fmu_time = 0.0
"""

#: case -> (code run before, the misuse (an expression: a callable), code run after that must
#: work: the instance goes on)
CASES = {
    "doStep before initialization": ("", "lambda: u.step(0.0, 1e-3)", "init(); go()"),
    "getReal before initialization": ("", "lambda: u.get_real(['Fx'])", "init(); go()"),
    "exitInitializationMode twice": ("init()", "u.fmu.exitInitializationMode", "go()"),
    "enterInitializationMode twice": ("init()", "u.fmu.enterInitializationMode", "go()"),
    "h = 0": ("init()", "lambda: u.step(0.0, 0.0)", "go()"),
    "h < 0": ("init()", "lambda: u.step(0.0, -1e-3)", "go()"),
    "h = nan": ("init()", "lambda: u.step(0.0, math.nan)", "go()"),
    "h = inf": ("init()", "lambda: u.step(0.0, math.inf)", "go()"),
    "time backwards": ("init(); go(); go()", "lambda: u.step(0.0, 1e-3)", "go()"),
    "h = 1e4 s (too many sub-steps)": ("init()", "lambda: u.step(0.0, 1e4)", "go()"),
    "max_internal_step = 1e-12": ("init({'max_internal_step': 1e-12})",
                                  "lambda: u.step(0.0, 1e-3)",
                                  "u.set({'max_internal_step': 1e-3}); go()"),
    "unknown value reference (getReal)": ("init()", "lambda: u.fmu.getReal([99999])", "go()"),
    "unknown value reference (setReal)": ("init()", "lambda: u.fmu.setReal([99999], [1.0])",
                                          "go()"),
    "setString on a Real": ("init()", "lambda: u.fmu.setString([u.vr['R']], ['x'])", "go()"),
    "setInteger on a Real": ("init()", "lambda: u.fmu.setInteger([u.vr['R']], [1])", "go()"),
    "getBoolean on a Real": ("init()", "lambda: u.fmu.getBoolean([u.vr['Fx']])", "go()"),
    "setReal on an Integer": ("init()", "lambda: u.fmu.setReal([u.vr['n_rings']], [2.0])",
                              "go()"),
    "set an output": ("init()", "lambda: u.set_real(['Fx'], [1.0])", "go()"),
    "NaN input": ("init(); u.set_real(['ux'], [math.nan])", "go",
                  "u.set_real(['ux'], [0.0]); go()"),
    "inf vertical load": ("init(); u.set_real(['W'], [math.inf])", "go",
                          "u.set_real(['W'], [W]); go()"),
    "W = 0 at initialization": ("u.fmu.enterInitializationMode(); u.set({'W': 0.0})",
                                "u.fmu.exitInitializationMode",
                                "u.set({'W': W}); u.fmu.exitInitializationMode(); go()"),
    "R = nan": ("u.fmu.enterInitializationMode(); u.set({'R': math.nan})",
                "u.fmu.exitInitializationMode",
                "u.set({'R': 4.5}); u.fmu.exitInitializationMode(); go()"),
    "n_rings = 6": ("u.fmu.enterInitializationMode(); u.set({'n_rings': 6})",
                    "u.fmu.exitInitializationMode",
                    "u.set({'n_rings': 2}); u.fmu.exitInitializationMode(); go()"),
    "rings not increasing": ("u.fmu.enterInitializationMode(); "
                             "u.set({'ring[2].outer_radius': 0.1})",
                             "u.fmu.exitInitializationMode",
                             "u.set({'ring[2].outer_radius': 0.45}); "
                             "u.fmu.exitInitializationMode(); go()"),
    "bad tunable change mid-run": ("init(); go(); u.set({'r0': -1.0})", "go",
                                   "u.set({'r0': 0.1}); go()"),
    "deserialize a truncated state": ("init(); go(); st = u.get_state(); "
                                      "b = u.serialize(st)",
                                      "lambda: u.deserialize(b[:len(b) // 2])", "go()"),
    "deserialize a corrupted state": ("init(); go(); st = u.get_state(); "
                                      "b = bytearray(u.serialize(st)); b[-3] ^= 0x55",
                                      "lambda: u.deserialize(bytes(b))", "go()"),
    "set a freed state (stale pointer)": ("init(); go(); st = u.get_state(); "
                                          "stale = ctypes.c_void_p(st.value); u.free_state(st)",
                                          "lambda: u.set_state(stale)", "go()"),
    "free a state twice (stale pointer)": ("init(); go(); st = u.get_state(); "
                                           "stale = ctypes.c_void_p(st.value); u.free_state(st)",
                                           "lambda: u.free_state(stale)", "go()"),
    "doStep after terminate": ("init(); go(); u.fmu.terminate()", "go", ""),
    "setReal after terminate": ("init(); u.fmu.terminate()",
                                "lambda: u.set_real(['R'], [4.0])", ""),
}

KINDS = ["pythonfmu", "native-fmi2"]


def _fmu(kind):
    from native_testlib import fmu

    return fmu(kind)


def _host(kind: str, before: str, misuse: str, after: str, tail: str = "") -> tuple[int, str]:
    code = PRELUDE.format(tests=str(ROOT / "tests" / "fmu"), root=str(ROOT),
                          path=str(_fmu(kind)))
    code += f"{before}\nprint('STATUS', status({misuse}))\n{after}\n{tail}\nprint('GOES ON')\n"
    code += ("free = u.fmu.fmi2FreeInstance\nfree(u.fmu.component)\nfree(u.fmu.component)\n"
             "print('SURVIVED')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=180)
    return r.returncode, r.stdout + r.stderr


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("case", list(CASES))
def test_misuse_is_refused_never_fatal_and_the_host_survives(kind, case):
    TRIED[f"FMU misuse: {kind}"] += 1
    before, misuse, after = CASES[case]
    rc, out = _host(kind, before, misuse, after)
    assert rc == 0 and "SURVIVED" in out and "GOES ON" in out, out
    got = int(out.split("STATUS", 1)[1].split()[0])
    assert got in (2, 3), f"{case}: status {got} (2 Discard / 3 Error expected, 4 is Fatal)"
    HELD[f"FMU misuse: {kind}"] += 1


@pytest.mark.parametrize("kind", KINDS)
def test_deserialize_random_bytes(kind):
    """Random blobs (hypothesis) as serialized states, all in one host per example."""
    @fuzz
    @given(st.lists(st.binary(min_size=0, max_size=600), min_size=1, max_size=8))
    def one(blobs):
        TRIED[f"FMU random states: {kind}"] += 1
        tail = "".join(f"print('STATUS', status(lambda: u.deserialize({b!r})))\n"
                       for b in blobs)
        rc, out = _host(kind, "init()", "lambda: u.deserialize(b'')", "go()", tail)
        assert rc == 0 and "SURVIVED" in out, out
        got = [int(x.split()[0]) for x in out.split("STATUS")[1:]]
        assert len(got) == len(blobs) + 1 and set(got) <= {3}, got
        HELD[f"FMU random states: {kind}"] += 1

    one()


def test_bad_bearing_file_is_an_error_naming_it(tmp_path):
    """bearing_file that is binary, deeply nested JSON, a directory or missing: Error with a
    message naming bearing_file (pythonfmu FMU: it reads bearing files)."""
    (tmp_path / "bin.json").write_bytes(bytes(range(256)))
    (tmp_path / "deep.json").write_bytes(b"[" * 100_000 + b"]" * 100_000)
    (tmp_path / "dir.json").mkdir()
    for name in ("bin.json", "deep.json", "dir.json", "missing.json"):
        TRIED["FMU misuse: pythonfmu"] += 1
        path = str(tmp_path / name)
        rc, out = _host("pythonfmu", f"u.fmu.enterInitializationMode(); "
                        f"u.set({{'bearing_file': {path!r}}})", "u.fmu.exitInitializationMode",
                        "u.set({'bearing_file': ''}); u.fmu.exitInitializationMode(); go()",
                        "print('LOG', u.log)")
        assert rc == 0 and "SURVIVED" in out, out
        assert int(out.split("STATUS", 1)[1].split()[0]) == 3, out
        assert "bearing_file" in out.split("LOG", 1)[1], out
        HELD["FMU misuse: pythonfmu"] += 1


@pytest.mark.parametrize(("values", "name"), [
    ({"R": 1e308}, "parameter R"), ({"ring[1].mu_max": 1e300}, "parameter ring[1].mu_max"),
    ({"r0": 5.0}, "parameter r0"), ({"activation_displacement": 1.0},
                                    "parameter activation_displacement"),
    ({"W": 2e10}, "input W")])
@pytest.mark.parametrize("kind", KINDS)
def test_fmu_parameters_follow_the_bearing_file_rules(kind, values, name):
    """Values the bearing file refuses are refused as FMU parameters, naming the parameter, by
    the pythonfmu and the native FMU alike (the bounds come from bearing_model.spec/validate)."""
    TRIED[f"FMU misuse: {kind}"] += 1
    rc, out = _host(kind, f"u.fmu.enterInitializationMode(); u.set({values!r})",
                    "u.fmu.exitInitializationMode", "", "print('LOG', u.log)")
    assert rc == 0 and "SURVIVED" in out, out
    assert int(out.split("STATUS", 1)[1].split()[0]) == 3, out
    assert name in out.split("LOG", 1)[1], out
    HELD[f"FMU misuse: {kind}"] += 1
