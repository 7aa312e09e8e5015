"""The rig commands and the study files (issue 18, part B): bad option values of ``vfs replay``
and ``vfs rig-sim`` (safety settings among them), bad and mutated protocol and rig description
files, rig-log paths that would destroy data, a replay that no rig answers, bad study files.
The contract of tests/fuzz/fuzzlib.py: exit 2, one line naming the option / file / key, no
output (no log), inputs unchanged. ``vfs replay --check-only`` runs every check a replay makes
before it opens a bus; the checks of ``vfs rig-sim`` also come before its bus is opened."""

from __future__ import annotations

import json
import math
import os
import uuid

import pytest
import strategies as S
from fuzzlib import check, fuzz, workdir
from hypothesis import given
from hypothesis import strategies as st

from bearing_model.errors import InputError
from bearing_model.validate import MAX_LOAD
from rig_bridge.rig import RIG_PRESETS, load_rig

PROTOCOL = {"name": "fuzz", "W": 785398.2, "segments": [
    {"type": "harmonic", "amplitude": 0.05, "frequency": 1.0, "cycles": 1},
    {"type": "rest", "duration": 0.2},
    {"type": "triangular", "amplitude": 0.02, "velocity": 0.01, "cycles": 1}]}
RIG = load_rig(RIG_PRESETS["eucentre-sim"]).to_dict()
BEARING = "table2.5-group1-proto1"
REPLAY = ["replay", "--protocol", "protocol.json", "--bearing", BEARING, "--simulated",
          "--check-only"]
RIG_SIM = ["rig-sim", "--specimen", BEARING, "--interface", "virtual", "--channel",
           "vfs-fuzz-never-opened", "--quiet"]
#: a hybrid test's rehearsal (issue 33: every safety setting checked before anything runs)
HYBRID = ["hybrid", "--structure", "structure.json", "--ground-motion", "gm.csv", "--bearing",
          BEARING, "--rehearse", "--duration", "1"]


def _files(w):
    (w / "protocol.json").write_text(json.dumps(PROTOCOL))
    (w / "rig.json").write_text(json.dumps(RIG))


#: (command argv, option, values it must refuse, naming the option)
CASES = [
    (REPLAY, "--watchdog", S.bad_positive(10.0)),
    (REPLAY, "--trip-force", S.bad_positive(2.0e6)),
    (REPLAY, "--trip-displacement", S.bad_positive(0.49)),
    (REPLAY, "--W", st.one_of(S.nonfinite, S.garbage, S.below(0.0), S.above(MAX_LOAD))),
    (REPLAY, "--rate", S.bad_range(1.0, 20_000.0, lo_ok=True, hi_ok=True)),
    (REPLAY, "--look-ahead", S.bad_positive(3600.0)),
    (REPLAY, "--max-late", S.bad_positive(3600.0)),
    (REPLAY, "--spin", S.bad_nonneg(0.1)),
    (REPLAY, "--wait-for-rig", S.bad_nonneg(3600.0)),
    (REPLAY, "--chunk-size", S.bad_count(1, 256 << 20)),
    (REPLAY, "--max-loss", S.bad_range(0.0, 1.0, lo_ok=True)),
    (REPLAY, "--friction-drift", S.bad_range(0.0, 1.0, lo_ok=True, hi_ok=True)),
    (RIG_SIM, "--bitrate", S.bad_count(1, 20_000_000)),
    (RIG_SIM, "--rate", S.bad_range(1.0, 20_000.0, lo_ok=True, hi_ok=True)),
    (RIG_SIM, "--weight", S.bad_positive(MAX_LOAD)),
    (RIG_SIM, "--frame-loss", S.bad_range(0.0, 1.0, lo_ok=True)),
    (RIG_SIM, "--friction-drift", S.bad_range(0.0, 1.0, lo_ok=True, hi_ok=True)),
    (RIG_SIM, "--idle-timeout", S.bad_positive(3600.0)),
    (RIG_SIM, "--servo-substeps", S.bad_count(1, 1000)),
    (RIG_SIM, "--malformed-every", S.bad_count(0)),
    (RIG_SIM, "--seed", S.bad_count(0)),
    (HYBRID, "--divergence", S.bad_positive(2.0e6)),
    (HYBRID, "--lead", S.bad_nonneg(1.0)),
    (HYBRID, "--scale", S.bad_positive(100.0)),
    (HYBRID, "--rate", S.bad_range(1.0, 20_000.0, lo_ok=True, hi_ok=True)),
    (HYBRID, "--time-scale", S.bad_range(1.0, 1000.0, lo_ok=True, hi_ok=True)),
    (HYBRID, "--look-ahead", S.bad_positive(3600.0)),
    (HYBRID, "--estimator", S.bad_nonneg(3600.0)),
    (HYBRID, "--friction-drift", S.bad_range(0.0, 1.0, lo_ok=True, hi_ok=True)),
    (HYBRID, "--watchdog", S.bad_positive(10.0)),
    (HYBRID, "--trip-force", S.bad_positive(2.0e6)),
    (HYBRID, "--duration", S.bad_positive(1e6)),
    (RIG_SIM, "--silence", st.one_of(
        st.tuples(S.nonfinite | S.below(0.0, inclusive=False), st.just("1")).map(":".join),
        st.tuples(st.just("1"), S.nonfinite | S.below(0.0)).map(":".join),
        S.garbage)),
]


@pytest.mark.parametrize(("argv", "option", "values"), CASES,
                         ids=[f"{a[0]}{o}" for a, o, _ in CASES])
def test_bad_rig_option_value(argv, option, values):
    @fuzz
    @given(values)
    def one(value):
        with workdir() as w:
            _files(w)
            check(f"option values: {argv[0]}", [*argv, f"{option}={value}"], w,
                  [w / "protocol.json"], expect=option)

    one()


def test_the_base_hybrid_rehearsal_passes():
    """The valid base of the fuzzed hybrid runs (a failure above is the option's)."""
    with workdir() as w:
        from fuzzlib import run

        rc, out, err = run(HYBRID, cwd=w)
        assert rc == 0 and "end_reason: completed" in out, err


def test_the_base_replay_check_passes():
    """The valid base of the fuzzed replay passes its checks (a failure above is the option's)."""
    with workdir() as w:
        _files(w)
        from fuzzlib import run

        rc, out, err = run(REPLAY, cwd=w)
        assert rc == 0 and "within the rig limits" in out, err


# ------------------------------------------------------------------------ protocol / rig files
def _replay_file(kind: str, data: bytes, slot: str, *, may_succeed: bool,
                 expect: str | None = None) -> None:
    with workdir() as w:
        _files(w)
        f = w / f"fuzzed.{'csv' if slot == 'protocol csv' else 'json'}"
        f.write_bytes(data)
        argv = list(REPLAY)
        if slot == "rig":
            argv += ["--rig", f.name]
        else:
            argv[argv.index("protocol.json")] = f.name
        check(kind, argv, w, [f, w / "protocol.json"], may_succeed=may_succeed, expect=expect)


#: a recorded history as a protocol (``t,ux``, 0.01 s, the vfs analyze output format)
HISTORY_CSV = ("t,ux\n" + "".join(f"{0.01 * i:.2f},{0.02 * math.sin(math.pi * i / 200) ** 2:.6f}\n"
                                   for i in range(201))).encode()


@pytest.mark.parametrize("slot", ["protocol", "rig", "protocol csv"])
def test_mutated_protocol_and_rig_files(slot):
    base = (HISTORY_CSV if slot == "protocol csv" else
            json.dumps(PROTOCOL if slot == "protocol" else RIG, indent=1).encode())

    @fuzz
    @given(S.mutate(base))
    def one(data):
        _replay_file(f"mutated files: {slot}", data, slot, may_succeed=True)

    one()


@pytest.mark.parametrize("slot", ["protocol", "rig", "protocol csv"])
def test_binary_and_nested_protocol_and_rig_files(slot):
    @fuzz
    @given(S.binary if slot == "protocol csv" else
           st.one_of(S.binary, st.integers(65, 100_000).map(S.deep_json)))
    def one(data):
        _replay_file(f"binary / nested files: {slot}", data, slot, may_succeed=False,
                     expect="fuzzed")

    one()


@pytest.mark.parametrize("slot", ["protocol", "rig"])
def test_unknown_key_is_named_with_the_closest(slot):
    base = PROTOCOL if slot == "protocol" else RIG
    paths = [p for p in S.key_paths(base) if p[-1] not in ("type",)]

    @fuzz
    @given(st.sampled_from(paths).flatmap(lambda p: st.tuples(st.just(p), S.typo(p[-1]))))
    def one(case):
        path, new = case
        d = S.renamed(base, path, new)
        if d is None:
            return
        _replay_file(f"unknown keys: {slot}", json.dumps(d).encode(), slot, may_succeed=False,
                     expect=f"{new}: unknown key")

    one()


#: (path in PROTOCOL, values that are no valid protocol number there)
PROTOCOL_NUMBERS = [
    (("W",), S.bad_json_number.filter(lambda v: not (isinstance(v, float) and 0 < v <= 5e7))),
    (("segments", 0, "amplitude"), S.bad_json_number.filter(
        lambda v: not (isinstance(v, float) and 0 < v <= 0.48))),
    (("segments", 0, "cycles"), st.one_of(S.bad_json_number, st.just(1e9), st.just(2.5))
     .filter(lambda v: not (isinstance(v, float) and v.is_integer() and 1 <= v <= 1e5))),
    (("segments", 1, "duration"), st.one_of(S.bad_json_number, st.just(1e10)).filter(
        lambda v: not (isinstance(v, float) and 0 < v <= 1e4))),
    (("segments", 2, "velocity"), S.bad_json_number.filter(
        lambda v: not (isinstance(v, float) and 0 < v <= 2.2))),
]


@pytest.mark.parametrize(("path", "values"), PROTOCOL_NUMBERS,
                         ids=[".".join(map(str, p)) for p, _ in PROTOCOL_NUMBERS])
def test_bad_number_in_protocol(path, values):
    @fuzz
    @given(values)
    def one(value):
        _replay_file("bad numbers: protocol", S.json_with(PROTOCOL, path, value), "protocol",
                     may_succeed=False)

    one()


#: the macro segments and the orbit, every number of which is fuzzed (a value may stay valid)
MACROS = {"name": "macros", "W": 785398.2, "segments": [
    {"type": "asce7-16", "D_M": 0.05, "T_M": 3.0, "wind_displacement": 0.005, "S_M1": 0.6,
     "S_MS": 1.0, "B_M": 1.5, "rest": 0.5},
    {"type": "en15129-css", "d_bd": 0.05, "frequency": 0.5, "slow_velocity": 0.01,
     "n_final": 2, "rest": 0.5},
    {"type": "orbit", "shape": "figure8", "amplitude": 0.05, "amplitude_y": 0.02,
     "peak_velocity": 0.1, "cycles": 1, "ramp_cycles": 0.5}]}


def _numbers(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _numbers(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _numbers(v, (*prefix, i))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        yield prefix


def test_any_number_of_a_macro_segment():
    paths = list(_numbers(MACROS))

    @fuzz
    @given(st.sampled_from(paths), st.one_of(S.bad_json_number, st.sampled_from(
        [5e-324, 1e-300, 1e12, 0.5, 3.0, -0.0])))
    def one(path, value):
        _replay_file("bad numbers: protocol macros", S.json_with(MACROS, path, value),
                     "protocol", may_succeed=True)

    one()


def test_nan_in_a_vertical_schedule_is_refused():
    desc = {k: v for k, v in PROTOCOL.items() if k != "W"}
    for sched in ([[0, 1e6], [1, float("nan")]], [[0, 0.0], [100, 0.0]], [[0, "1e6"]],
                  [[0, 1e6, 3]], [[float("inf"), 1e6]]):
        data = json.dumps({**desc, "vertical": {"schedule": sched}}).encode()
        _replay_file("bad numbers: protocol", data, "protocol", may_succeed=False,
                     expect="protocol")


# ------------------------------------------------------------------------------ rig log paths
ATTACKS = ["protocol", "bearing", "rig", "summary", "existing log", "symlink to the bearing",
           "hard link to the protocol", "a directory", "/dev/null"]


@pytest.mark.parametrize("overwrite", [False, True], ids=["plain", "--overwrite"])
@pytest.mark.parametrize("attack", ATTACKS)
def test_rig_log_never_replaces_a_file(attack, overwrite):
    with workdir() as w:
        _files(w)
        (w / "old.mcap").write_bytes(b"an earlier log: 9.6 MB of test data")
        (w / "logdir").mkdir()
        os.symlink("bearing.json", w / "bearing-link.json")
        os.link(w / "protocol.json", w / "protocol-link.json")
        log = {"protocol": "protocol.json", "bearing": "bearing.json", "rig": "rig.json",
               "summary": "s.json", "existing log": "old.mcap",
               "symlink to the bearing": "bearing-link.json",
               "hard link to the protocol": "protocol-link.json", "a directory": "logdir",
               "/dev/null": os.devnull}[attack]
        argv = ["replay", "--protocol", "protocol.json", "--bearing", "bearing.json", "--rig",
                "rig.json", "--simulated", "--quiet", "--log", log,
                *(["--summary-json", "s.json"] if attack == "summary" else [])]
        if overwrite:
            argv.append("--overwrite")
        if attack == "existing log" and overwrite:
            return  # the one case --overwrite is for
        inputs = [w / p for p in ("protocol.json", "bearing.json", "rig.json", "old.mcap",
                                  "protocol-link.json")]
        check("rig log paths", argv, w, inputs, [w / "s.json"], expect="--log")
        assert (w / "old.mcap").read_bytes().startswith(b"an earlier log")


def test_no_rig_answering_creates_no_log():
    """A replay that no rig answers ends with one line and leaves no log at all (the log is
    created once the rig has answered), and never touches an earlier one."""
    with workdir() as w:
        _files(w)
        chan = f"vfs-fuzz-no-rig-{uuid.uuid4().hex[:8]}"
        argv = ["replay", "--protocol", "protocol.json", "--bearing", BEARING, "--interface",
                "virtual", "--channel", chan, "--wait-for-rig", "0.2", "--quiet", "--log",
                "new.mcap"]
        check("rig log paths", argv, w, [w / "protocol.json"], [w / "new.mcap"],
              expect="no heartbeat")
        assert not (w / "new.mcap").exists()


# ------------------------------------------------------------------------------ study files
def _study_base(w):
    from fuzzlib import ROOT

    return json.loads((ROOT / "studies" / "small.json").read_text())


def _study(kind: str, data: bytes, expect: str | None = None) -> None:
    with workdir() as w:
        f = w / "fuzzed.json"
        f.write_bytes(data)
        check(kind, ["study", "run", f.name, "--out", "t.parquet", "--no-progress"], w, [f],
              [w / "t.parquet"], expect=expect)


def test_unknown_key_in_a_study_file():
    with workdir() as w:
        base = _study_base(w)
    paths = [p for p in S.key_paths(base) if not isinstance(p[-1], int)]

    @fuzz
    @given(st.sampled_from(paths).flatmap(lambda p: st.tuples(st.just(p), S.typo(p[-1]))))
    def one(case):
        path, new = case
        d = S.renamed(base, path, new)
        if d is None:
            return
        _study("unknown keys: study", json.dumps(d).encode(), expect=f"{new}")

    one()


STUDY_NUMBERS = [
    (("alphas", 0), st.one_of(S.bad_json_number, st.just("3")).filter(
        lambda v: not (isinstance(v, float) and v > 1))),
    (("periods",), st.sampled_from([{"start": 1, "stop": 1e9, "step": 1e-3}, [float("nan")],
                                    ["2"], {"start": 1, "stop": 2}, [], 3.0])),
    (("chunk_size",), st.sampled_from(["40", 0, -1, 2.5, 1e12, float("nan"), None, True])
     .filter(lambda v: v is not None)),
    (("structure", "weight"), S.bad_json_number.filter(
        lambda v: v is not None and not (isinstance(v, float) and 0 < v <= MAX_LOAD))),
]


@pytest.mark.parametrize(("path", "values"), STUDY_NUMBERS,
                         ids=[".".join(map(str, p)) for p, _ in STUDY_NUMBERS])
def test_bad_number_in_a_study_file(path, values):
    with workdir() as w:
        base = _study_base(w)

    @fuzz
    @given(values)
    def one(value):
        _study("bad numbers: study", S.json_with(base, path, value), expect=path[0])

    one()


def test_huge_synthetic_record_set_is_refused_before_it_is_made():
    with workdir() as w:
        base = _study_base(w)
    for rs, expect in (({"source": "synthetic", "count": 1e9}, "count"),
                       ({"source": "synthetic", "duration": 1e12}, "duration"),
                       ({"source": "synthetic", "count": "4"}, "count"),
                       ({"source": "files", "files": ["x.csv"] * 20_000}, "files")):
        _study("sizes: study", json.dumps({**base, "record_sets": [rs]}).encode(), expect=expect)


def test_mutated_study_file_is_read_or_refused_with_an_input_error():
    """The study reader on mutated files (not run: a valid mutant would start a study)."""
    from fuzzlib import HELD, TRIED

    from bearing_model.study.definition import load_study

    with workdir() as w:
        base = json.dumps(_study_base(w), indent=1).encode()

    @fuzz
    @given(S.mutate(base))
    def one(data):
        TRIED["mutated files: study (reader)"] += 1
        with workdir() as w:
            f = w / "s.json"
            f.write_bytes(data)
            try:
                load_study(f)
            except InputError as exc:
                assert len(str(exc).splitlines()) == 1, str(exc)
            assert f.read_bytes() == data
        HELD["mutated files: study (reader)"] += 1

    one()


#: values of the wrong type or range for any key of a study file
ODD_VALUES = st.sampled_from([[], {}, [1], {"a": 1}, None, True, "x", "3", 1e308, float("nan"),
                              -1, 0, [3.0, 1.0], {"start": 1}])


def test_any_value_of_any_study_key_is_read_or_refused():
    """The study reader given a value of another type or range at any key (the record set's
    optional parts included): the study, or an InputError of one line, nothing else."""
    from fuzzlib import HELD, TRIED

    from bearing_model.study.definition import normalise_study

    with workdir() as w:
        base = _study_base(w)
    base["record_sets"][0] |= {"compare_to": "Crustal",
                               "match_to": {"SMS": 1.0, "SM1": 0.6, "period_range": [0.1, 8]},
                               "scale_to": {"SMS": 1.0, "SM1": 0.6}}
    base["analysis"] = {"tol": 1e-8, "max_subdivisions": 6, "substeps": 1}
    paths = list(S.key_paths(base))

    @fuzz
    @given(st.sampled_from(paths), ODD_VALUES)
    def one(path, value):
        TRIED["odd values: study (reader)"] += 1
        d = json.loads(S.json_with(base, path, value))
        try:
            normalise_study(d)
        except InputError as exc:
            assert len(str(exc).splitlines()) == 1, str(exc)
        HELD["odd values: study (reader)"] += 1

    one()


@pytest.mark.parametrize("base", [PROTOCOL, MACROS, RIG], ids=["protocol", "macros", "rig"])
def test_any_value_of_any_protocol_or_rig_key(base):
    """A value of another type or range at any key of a protocol or rig file: the contract (or
    a valid file)."""
    paths = list(S.key_paths(base))
    slot = "rig" if base is RIG else "protocol"

    @fuzz
    @given(st.sampled_from(paths), st.one_of(ODD_VALUES, st.sampled_from([5e-324, 1e-300])))
    def one(path, value):
        _replay_file(f"odd values: {slot}", S.json_with(base, path, value), slot,
                     may_succeed=True)

    one()
