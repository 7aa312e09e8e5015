"""The native FMUs' C ABI against a hostile host: a random-call fuzzer (tests/fmu/c/abi_fuzz.c)
compiled with the FMU's sources under AddressSanitizer and UndefinedBehaviorSanitizer, and one
regression test per misuse found by driving the FMUs from C (NULL arrays, huge counts, double
frees of instances and states, bearing files that are no regular files, doStep to infinity,
forged and stale FMU states, resource URIs) through ctypes in a process of their own
(tests/fmu/abi_cases.py)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmu_testlib import build_fmus
from native_testlib import fmu, record, unzip

pytestmark = pytest.mark.integration

HERE = Path(__file__).resolve().parent
FUZZ = HERE / "c" / "abi_fuzz.c"
ERROR = 3
SAN = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer",
       "-g", "-O1"]
SAN_ENV = {"ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1:abort_on_error=0",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1", "PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="session")
def fmus():
    d = build_fmus()
    if not (d / "native/fmi2/VFSBearing.fmu").exists():
        pytest.skip("native FMUs not built (no C compiler)")
    return d


def _good_bearing(path: Path) -> Path:
    """A bearing_file with the table's own shape parameters (a valid bearing)."""
    from fmu_src.native_fmu import bearing_table

    path.write_text("".join(f"{v.name} = {v.start}\n" for v in bearing_table()
                            if v.shape and v.causality == "parameter"))
    return path


def _compile_fuzz(fmi: int, out: Path, extra: list[str]) -> Path:
    from fmu_src import native_fmu as nf

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or not sys.platform.startswith("linux"):
        pytest.skip("no C compiler")
    table = nf.bearing_table()
    gen = out.parent / f"gen{fmi}"
    gen.mkdir(exist_ok=True)
    (gen / "vfs_fmu_vars.h").write_text(nf.c_header(table, nf.token(table, fmi)))
    cmd = [cc, "-std=c99", "-D_POSIX_C_SOURCE=200809L", *nf.CFLAGS[1:], *extra,
           f"-DFUZZ_FMI={fmi}", "-DVFS_FMU_TABLE", f"-I{gen}", f"-I{nf.NATIVE}",
           f"-I{nf.KERNEL}", f"-I{nf.fmi_headers()}", "-o", str(out), str(FUZZ),
           *map(str, nf.glue_sources(fmi, gen)), *map(str, nf.CORE_SOURCES), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0 and "sanitize" in r.stderr:
        pytest.skip(f"no sanitizer runtime: {r.stderr[-300:]}")
    assert r.returncode == 0, r.stderr
    return out


def _fuzz_args(tmp: Path) -> list[str]:
    res = tmp / "resources"
    res.mkdir()
    _good_bearing(res / "bearing.txt")
    (res / "vfs_parameters.txt").write_text("# start values\nmax_internal_step = 0.001\n")
    fifo = tmp / "fifo"
    import os

    os.mkfifo(fifo)
    (tmp / "adir").mkdir()
    return [str(res), "bearing.txt", str(res / "bearing.txt"), "/dev/zero", str(fifo),
            str(tmp / "adir"), str(tmp / "no-such-file"), "  "]


@pytest.mark.parametrize("fmi", [2, 3])
def test_abi_fuzz_under_asan_ubsan(fmi, tmp_path):
    """20,000 random calls (fixed seed) of one FMI version: no sanitizer report, exit 0, every
    case that must be refused returned Error, a failed setFMUState changed nothing."""
    exe = _compile_fuzz(fmi, tmp_path / f"fuzz{fmi}", SAN)
    r = subprocess.run([str(exe), "20000", "1", *_fuzz_args(tmp_path)], capture_output=True,
                       text=True, timeout=600, env=SAN_ENV)
    assert "ERROR: AddressSanitizer" not in r.stderr, r.stderr[-4000:]
    assert "runtime error:" not in r.stderr, r.stderr[-4000:]
    assert "VIOLATION" not in r.stderr, r.stderr[-4000:]
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    counts = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", r.stdout)}
    assert counts["calls"] >= 10_000 and counts["violations"] == 0, r.stdout
    assert counts["fatal"] == 0 and counts["must_error"] > 1000, r.stdout
    assert counts["ok"] > 1000 and counts["steps_ok"] > 200, r.stdout  # the happy path ran too
    print(r.stdout)
    record(f"native-fmi{fmi}", "C fuzz host (ASan+UBSan)", str(fmi), "linux64",
           f"{counts['calls']} random calls, {counts['must_error']} misuses -> Error, "
           "no sanitizer report")


@pytest.mark.parametrize("fmi", [2, 3])
def test_abi_fuzz_with_a_baked_ptv_bearing(fmi, tmp_path):
    """The same fuzzer on resources that hold a baked ptv bearing's packed kernel parameters
    (resources/vfs_kernel_params.txt): the packed path (instantiate, rebuild, heat state in
    the FMU states) under ASan+UBSan, no report."""
    from bearing_model import load_bearing
    from fmu_src import packed

    exe = _compile_fuzz(fmi, tmp_path / f"fuzz{fmi}", SAN)
    args = _fuzz_args(tmp_path)
    spec = load_bearing("table2.5-group2-ptv")
    (Path(args[0]) / Path(packed.FILE).name).write_text(packed.text(spec, True))
    r = subprocess.run([str(exe), "8000", "3", *args], capture_output=True, text=True,
                       timeout=600, env=SAN_ENV)
    assert "ERROR: AddressSanitizer" not in r.stderr, r.stderr[-4000:]
    assert "runtime error:" not in r.stderr, r.stderr[-4000:]
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    counts = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", r.stdout)}
    assert counts["violations"] == 0 and counts["fatal"] == 0, r.stdout
    assert counts["steps_ok"] > 50, r.stdout


@pytest.mark.parametrize("fmi", [2, 3])
def test_damaged_packed_files_are_errors_under_asan(fmi, tmp_path):
    """Truncated, bit-flipped and re-signed packed files (the checksum made to match, so that
    the parser sees the damage): instantiation fails with a message or succeeds, never a
    sanitizer report (the fuzzer instantiates with each)."""
    import random
    import zlib

    from bearing_model import load_bearing
    from fmu_src import packed

    exe = _compile_fuzz(fmi, tmp_path / f"fuzz{fmi}", SAN)
    good = packed.text(load_bearing("table2.5-group2-ptv"), True)
    head, _, rest = good.partition("\ncrc32 = ")
    body = rest.split("\n", 1)[1]
    rng = random.Random(7)
    for k in range(12):
        b = bytearray(body.encode())
        for _ in range(rng.randint(1, 6)):
            i = rng.randrange(len(b))
            b[i] = rng.choice(b" =\n0123456789.e-+[]xinfa#\x00\xff")
        if k % 3 == 0:
            b = b[: rng.randrange(len(b))]
        text = f"{head}\ncrc32 = {zlib.crc32(bytes(b)):08x}\n".encode() + bytes(b)
        d = tmp_path / f"case{k}"
        d.mkdir()
        args = _fuzz_args(d)
        (Path(args[0]) / Path(packed.FILE).name).write_bytes(text)
        r = subprocess.run([str(exe), "300", str(k), *args], capture_output=True, text=True,
                           timeout=600, env=SAN_ENV)
        assert "ERROR: AddressSanitizer" not in r.stderr, r.stderr[-4000:]
        assert "runtime error:" not in r.stderr, r.stderr[-4000:]
        assert "fatal=0" in r.stdout, r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_abi_fuzz_under_valgrind(fmi, tmp_path):
    """A shorter fuzz run under valgrind memcheck (no sanitizers): no invalid or uninitialised
    read, no leak."""
    if shutil.which("valgrind") is None:
        pytest.skip("no valgrind")
    exe = _compile_fuzz(fmi, tmp_path / f"fuzz{fmi}", ["-g", "-O1"])
    r = subprocess.run(["valgrind", "--error-exitcode=9", "--leak-check=full",
                        "--errors-for-leak-kinds=definite,indirect", "-q", str(exe), "3000", "2",
                        *_fuzz_args(tmp_path)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr[-4000:]
    assert "Invalid read" not in r.stderr and "uninitialised" not in r.stderr, r.stderr[-4000:]


# ------------------------------------------------------------------ regression cases
_CASES: dict[int, dict] = {}


def _cases(fmi: int, tmp_path_factory) -> dict:
    if fmi not in _CASES:
        work = tmp_path_factory.mktemp(f"abi{fmi}")
        d = unzip(fmu(f"native-fmi{fmi}"), work / "fmu")
        _good_bearing(work / "good_bearing.txt")
        r = subprocess.run([sys.executable, str(HERE / "abi_cases.py"), str(d), str(fmi),
                            str(work)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        _CASES[fmi] = json.loads(r.stdout.splitlines()[-1])
    return _CASES[fmi]


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def cases(request, fmus, tmp_path_factory):
    return request.param, _cases(request.param, tmp_path_factory)


def test_null_arrays_are_errors_naming_them(cases):
    fmi, got = cases
    names = [k for k in got if k.startswith(("null_vr_", "null_values_"))]
    assert len(names) == 16
    for k in names:
        assert got[k] == [ERROR, True], (k, got[k])


def test_huge_nvr_refused_repeated_refs_allowed(cases):
    fmi, got = cases
    assert got["huge_nvr"] == [ERROR, ERROR]
    assert got["repeated_refs"] == 0
    if fmi == 3:
        assert got["null_dependencies"] == ERROR


def test_double_free_of_instance_and_null_instance(cases):
    _, got = cases
    assert got["double_free_instance"] == [ERROR, ERROR]
    assert got["null_instance"] == [ERROR, ERROR]


def test_double_free_of_state_never_frees_a_live_one(cases):
    _, got = cases
    assert got["double_free_state"] == [0, ERROR, ERROR]
    # 32 stale handles freed again: all refused, the 32 live states made since all intact
    assert got["stale_states_refused"] == [32, 32]


@pytest.mark.parametrize("key", ["dev_zero", "fifo", "directory"])
def test_bearing_file_not_a_regular_file_is_error_naming_it(cases, key):
    _, got = cases
    status, log = got[f"bearing_file_{key}"]
    assert status == ERROR
    assert "not a regular file" in log, log
    assert ("/dev/zero" if key == "dev_zero" else key if key == "fifo" else "adir") in log


def test_do_step_to_infinity_refused_time_unchanged(cases):
    _, got = cases
    status, unchanged, next_step, t = got["step_inf"]
    assert status == ERROR and unchanged and next_step == 0 and t < 1.0


def test_forged_state_changes_nothing(cases):
    _, got = cases
    de, st, time_same, outputs_same, t = got["forged_state"]
    assert de == 0  # a consistent blob (checksum redone) ...
    assert st == ERROR and time_same and outputs_same and t < 1.0  # ... refused as a whole


def test_state_whose_bearing_file_is_gone_changes_nothing(cases):
    _, got = cases
    st, time_same, outputs_same, log = got["bearing_file_gone"]
    assert st == ERROR and time_same and outputs_same
    assert "bearing_file" in log and "unchanged" in log, log


def test_percent_41_in_resource_location_decoded(cases):
    _, got = cases
    assert got["percent_41"] == [True, 0.000123]


def test_long_token_in_parameter_file_refused(cases):
    _, got = cases
    refused, log = got["long_token"]
    assert refused and "token is longer than 127" in log, log


def test_missing_resources_folder_named_not_a_guid_mismatch(cases):
    _, got = cases
    gone, log = got["missing_resources"]
    assert gone
    assert "resources folder" in log and "does not exist" in log, log
    assert "does not match" not in log, log
