"""The C-ABI regression cases of the native FMUs (tests/fmu/test_native_abi.py), run in a
process of their own (a crash or a hang is then a failed test, not a dead session):

    python abi_cases.py FMU_DIR FMI WORK_DIR

FMU_DIR is an extracted native FMU, WORK_DIR a scratch directory. The binary is driven through
ctypes, so that NULL pointers, huge counts and freed handles reach it exactly as a C host passes
them. Prints one JSON object: case name -> what the case observed.
"""

from __future__ import annotations

import ctypes as C
import json
import os
import shutil
import struct
import sys
from pathlib import Path
from typing import Any
from urllib.parse import quote

from fmpy import read_model_description

ERROR = 3
LOG: list[str] = []

F2LOG = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
F3LOG = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)


def _log2(_env: Any, _name: bytes, _status: int, _cat: bytes, msg: bytes) -> None:
    LOG.append((msg or b"").decode(errors="replace").replace("%%", "%"))


def _log3(_env: Any, _status: int, _cat: bytes, msg: bytes) -> None:
    LOG.append((msg or b"").decode(errors="replace"))


class Cb2(C.Structure):
    _fields_ = [("logger", F2LOG), ("allocateMemory", C.c_void_p), ("freeMemory", C.c_void_p),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]


LOG2, LOG3 = F2LOG(_log2), F3LOG(_log3)
CB2 = Cb2(LOG2, None, None, None, None)


class Fmu:
    """One native FMU binary (FMI 2 or 3) and its variables."""

    def __init__(self, d: Path, fmi: int) -> None:
        self.d, self.fmi = d, fmi
        self.md = read_model_description(str(d))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        plat = "linux64" if fmi == 2 else "x86_64-linux"
        self.lib = C.CDLL(str(d / "binaries" / plat / "VFSBearing.so"))
        self.p = "fmi2" if fmi == 2 else "fmi3"

    def f(self, name: str) -> Any:
        fn = getattr(self.lib, self.p + name)
        fn.restype = C.c_int
        return fn

    def new(self, res: str | None = None, token: str | None = None) -> int | None:
        tok = (token if token is not None else self.md.guid).encode()
        if self.fmi == 2:
            fn = self.lib.fmi2Instantiate
            fn.restype = C.c_void_p
            loc = res if res is not None else (self.d / "resources").as_uri()
            return fn(b"abi", 1, tok, loc.encode(), C.byref(CB2), 0, 0)
        fn = self.lib.fmi3InstantiateCoSimulation
        fn.restype = C.c_void_p
        loc = res if res is not None else str(self.d / "resources") + "/"
        return fn(b"abi", tok, loc.encode(), 0, 0, 0, 0, None, C.c_size_t(0), None, LOG3, None)

    def free(self, c: int | None) -> None:
        fn = getattr(self.lib, self.p + "FreeInstance")
        fn.restype = None
        fn(C.c_void_p(c))

    def init(self, c: int, bearing_file: str | None = None) -> int:
        C_ = C.c_void_p(c)
        if bearing_file is not None:
            self.set_string(c, "bearing_file", bearing_file)
        if self.fmi == 2:
            self.f("SetupExperiment")(C_, 0, C.c_double(0), C.c_double(0), 0, C.c_double(0))
            self.f("EnterInitializationMode")(C_)
        else:
            self.f("EnterInitializationMode")(C_, 0, C.c_double(0), C.c_double(0), 0,
                                              C.c_double(0))
        self.set_real(c, ["W"], [1e6])
        return int(self.f("ExitInitializationMode")(C_))

    def _rv(self, names: list[str]) -> Any:
        return (C.c_uint * len(names))(*[self.vr[n] for n in names])

    def set_real(self, c: int, names: list[str], values: list[float]) -> int:
        v = (C.c_double * len(values))(*values)
        name = "SetReal" if self.fmi == 2 else "SetFloat64"
        extra = () if self.fmi == 2 else (C.c_size_t(len(values)),)
        return int(self.f(name)(C.c_void_p(c), self._rv(names), C.c_size_t(len(names)), v, *extra))

    def get_real(self, c: int, names: list[str]) -> list[float]:
        v = (C.c_double * len(names))()
        name = "GetReal" if self.fmi == 2 else "GetFloat64"
        extra = () if self.fmi == 2 else (C.c_size_t(len(names)),)
        st = self.f(name)(C.c_void_p(c), self._rv(names), C.c_size_t(len(names)), v, *extra)
        assert st == 0, (name, st, LOG[-3:])
        return list(v)

    def set_string(self, c: int, name: str, value: str) -> int:
        v = (C.c_char_p * 1)(value.encode())
        extra = () if self.fmi == 2 else (C.c_size_t(1),)
        return int(self.f("SetString")(C.c_void_p(c), self._rv([name]), C.c_size_t(1), v, *extra))

    def step(self, c: int, t: float, h: float) -> int:
        if self.fmi == 2:
            return int(self.f("DoStep")(C.c_void_p(c), C.c_double(t), C.c_double(h), 0))
        return int(self.f("DoStep")(C.c_void_p(c), C.c_double(t), C.c_double(h), 0, None, None,
                                    None, None))

    def time(self, c: int) -> float:
        if self.fmi == 3:
            v = C.c_double()
            vr = C.c_uint(self.vr["time"])
            assert self.f("GetFloat64")(C.c_void_p(c), C.byref(vr), C.c_size_t(1), C.byref(v),
                                        C.c_size_t(1)) == 0
            return v.value
        v = C.c_double()
        assert self.f("GetRealStatus")(C.c_void_p(c), 2, C.byref(v)) == 0  # LastSuccessfulTime
        return v.value

    def state(self, op: str, c: int, *args: Any) -> int:
        names = {"get": "GetFMUstate", "set": "SetFMUstate", "free": "FreeFMUstate",
                 "size": "SerializedFMUstateSize", "ser": "SerializeFMUstate",
                 "de": "DeSerializeFMUstate"}
        n = names[op] if self.fmi == 2 else names[op].replace("state", "State").replace(
            "DeSer", "Deser")
        return int(self.f(n)(C.c_void_p(c), *args))

    def blob(self, c: int, s: C.c_void_p) -> bytes:
        n = C.c_size_t()
        assert self.state("size", c, s, C.byref(n)) == 0
        buf = (C.c_char * n.value)()
        assert self.state("ser", c, s, buf, n) == 0
        return bytes(buf)


def fnv1a(data: bytes) -> int:
    h = 2166136261
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


def run(d: Path, fmi: int, work: Path) -> dict[str, Any]:
    u = Fmu(d, fmi)
    out: dict[str, Any] = {}
    c = u.new()
    assert c, LOG
    u.set_real(c, ["R"], [4.123456789])  # a value found in the state's bytes below
    assert u.init(c) == 0, LOG
    cv = C.c_void_p(c)
    vr3 = u._rv(["Fx", "Fy", "N"])
    buf = (C.c_double * 3)()
    x = () if fmi == 2 else (C.c_size_t(3),)
    # NULL arrays with nvr > 0, every type, get and set
    types = (("Real", "Float64"), ("Integer", "Int32"), ("Boolean", "Boolean"),
             ("String", "String"))
    for t2, t3 in types:
        t = t2 if fmi == 2 else t3
        for op in ("Get", "Set"):
            del LOG[:]
            nvr = u.f(op + t)(cv, None, C.c_size_t(3), buf, *x)
            out[f"null_vr_{op}{t}"] = [nvr, any("NULL valueReferences" in m for m in LOG)]
            del LOG[:]
            nul = u.f(op + t)(cv, vr3, C.c_size_t(3), None, *x)
            out[f"null_values_{op}{t}"] = [nul, any("NULL values" in m for m in LOG)]
    # huge nvr; repeated references allowed
    out["huge_nvr"] = [u.f("GetReal" if fmi == 2 else "GetFloat64")(
        cv, vr3, C.c_size_t(n), buf, *(() if fmi == 2 else (C.c_size_t(n),)))
        for n in (2**40, 2**64 - 1)]
    rep = (C.c_uint * 64)(*([u.vr["Fx"]] * 64))
    big = (C.c_double * 64)()
    out["repeated_refs"] = u.f("GetReal" if fmi == 2 else "GetFloat64")(
        cv, rep, C.c_size_t(64), big, *(() if fmi == 2 else (C.c_size_t(64),)))
    if fmi == 3:
        out["null_dependencies"] = u.f("GetNumberOfVariableDependencies")(
            cv, C.c_uint(u.vr["Fx"]), None)
    # doStep(1e308, 1e308): refused, the time unchanged, the next ordinary step works
    t0 = u.time(c)
    out["step_inf"] = [u.step(c, 1e308, 1e308), u.time(c) == t0, u.step(c, t0, 1e-3),
                       u.time(c)]
    # states: a second free is refused; stale handles never free the live states made after
    s = C.c_void_p()
    assert u.state("get", c, C.byref(s)) == 0
    stale = C.c_void_p(s.value)
    first = u.state("free", c, C.byref(s))
    out["double_free_state"] = [first, u.state("free", c, C.byref(stale)),
                                u.state("set", c, stale)]
    olds = [C.c_void_p() for _ in range(32)]
    for o in olds:
        assert u.state("get", c, C.byref(o)) == 0
    copies = [C.c_void_p(o.value) for o in olds]
    for o in olds:
        assert u.state("free", c, C.byref(o)) == 0
    news = [C.c_void_p() for _ in range(32)]
    for o in news:
        assert u.state("get", c, C.byref(o)) == 0
    again = [u.state("free", c, C.byref(o)) for o in copies]
    n = C.c_size_t()
    alive = [u.state("size", c, o, C.byref(n)) for o in news]
    out["stale_states_refused"] = [again.count(ERROR), alive.count(0)]
    for o in news:
        u.state("free", c, C.byref(o))
    # a forged state (valid checksum, time 123, R -1): refused, the instance unchanged
    u.step(c, u.time(c), 1e-3)
    s = C.c_void_p()
    assert u.state("get", c, C.byref(s)) == 0
    b = bytearray(u.blob(c, s))
    t_before, out_before = u.time(c), u.get_real(c, ["Fx", "R"])
    r_at = bytes(b).find(struct.pack("<d", 4.123456789))
    b[48:56] = struct.pack("<d", 123.0)  # the payload's time (after mode, built, dirty, pad)
    b[r_at:r_at + 8] = struct.pack("<d", -1.0)
    b[28:32] = struct.pack("<I", fnv1a(bytes(b[32:])))
    f = C.c_void_p()
    de = u.state("de", c, (C.c_char * len(b)).from_buffer(b), C.c_size_t(len(b)), C.byref(f))
    out["forged_state"] = [de, u.state("set", c, f), u.time(c) == t_before,
                           u.get_real(c, ["Fx", "R"]) == out_before, u.time(c)]
    u.state("free", c, C.byref(f))
    u.state("free", c, C.byref(s))
    # instance freed twice: the second free is ignored, calls on the handle are refused
    c2 = u.new()
    u.free(c2)
    u.free(c2)
    out["double_free_instance"] = [u.step(c2, 0.0, 1e-3), u.f("Reset")(C.c_void_p(c2))]
    out["null_instance"] = [u.f("Reset")(None), u.step(0, 0.0, 1e-3)]
    u.free(c)
    # bearing_file: a state whose bearing file is gone since; /dev/zero, a FIFO, a directory
    bf = work / "bearing.txt"
    shutil.copy(work / "good_bearing.txt", bf)
    c = u.new()
    assert u.init(c, str(bf)) == 0, LOG
    u.step(c, 0.0, 1e-3)
    s = C.c_void_p()
    assert u.state("get", c, C.byref(s)) == 0
    u.set_real(c, ["ux"], [0.01])
    u.step(c, 1e-3, 1e-3)
    bf.unlink()
    t_before, fx = u.time(c), u.get_real(c, ["Fx", "ux"])
    del LOG[:]
    out["bearing_file_gone"] = [u.state("set", c, s), u.time(c) == t_before,
                                u.get_real(c, ["Fx", "ux"]) == fx, " ".join(LOG)]
    u.state("free", c, C.byref(s))
    u.free(c)
    fifo = work / "fifo"
    if not fifo.exists():
        os.mkfifo(fifo)
    (work / "adir").mkdir(exist_ok=True)
    for key, path in (("dev_zero", "/dev/zero"), ("fifo", str(fifo)),
                      ("directory", str(work / "adir"))):
        c = u.new()
        del LOG[:]
        out[f"bearing_file_{key}"] = [u.init(c, path), " ".join(LOG)]
        u.free(c)
    # resource locations: %41 decoded; a missing resources folder named as such
    enc = work / "xA"
    if not enc.exists():
        shutil.copytree(d, enc)
    (enc / "resources" / "vfs_parameters.txt").write_text("max_internal_step = 0.000123\n")
    if fmi == 2:
        loc = "file://" + quote(str(enc / "resources")).replace("/xA/", "/x%41/")
    else:
        loc = str(enc / "resources").replace("/xA/", "/x%41/")
    del LOG[:]
    c = u.new(loc)
    out["percent_41"] = [False, " ".join(LOG)]
    if c:
        assert u.init(c) == 0, LOG
        out["percent_41"] = [True, u.get_real(c, ["max_internal_step"])[0]]
        u.free(c)
    # a token longer than the FMU's buffer in vfs_parameters.txt: refused, never read unbounded
    (enc / "resources" / "vfs_parameters.txt").write_text("token = {" + "7" * 300 + "}\n")
    del LOG[:]
    c = u.new(loc)
    out["long_token"] = [c is None, " ".join(LOG)]
    if c:
        u.free(c)
    del LOG[:]
    missing = work / "gone" / "resources"
    c = u.new(missing.as_uri() if fmi == 2 else str(missing), token="{another-build}")
    out["missing_resources"] = [c is None, " ".join(LOG)]
    return out


if __name__ == "__main__":
    print(json.dumps(run(Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3]))))
