"""Bad input files for every reader of every ``bearing_model`` command (issue 18): binary
garbage, mutations of valid files (truncated, flipped, inserted tokens, BOM, dropped lines),
deeply nested JSON, unknown keys (typos), numbers that are no valid value, huge sizes. A file
that is certainly bad must give the contract (exit 2, one line naming the file or key, no
output, inputs unchanged); a mutant may also be valid (then the command succeeds)."""

from __future__ import annotations

import json

import pytest
import strategies as S
from fuzzlib import ROOT, check, fuzz, workdir
from hypothesis import given
from hypothesis import strategies as st

BEARING = json.loads((ROOT / "examples" / "data" / "bearing.json").read_text())
STRUCTURE = {"n_bearings": 4, "base_mass": 20000.0,
             "floors": [{"mass": 20000.0, "stiffness": 4.0e7, "height": 3.0},
                        {"mass": 20000.0, "stiffness": 3.0e7}],
             "damping": {"type": "stiffness", "ratio": 0.01}}

#: slot -> (command argv with the file FILE, the base file the slot holds, other inputs,
#: outputs)
SLOTS = {
    "history": (["simulate", "--bearing", "bearing.json", "--history", "FILE",
                 "--vertical-load", "1e6", "--out", "o.csv"], "history.csv", ["bearing.json"],
                ["o.csv"]),
    "bearing (simulate)": (["simulate", "--bearing", "FILE", "--history", "history.csv",
                            "--vertical-load", "1e6", "--out", "o.csv"], "bearing.json",
                           ["history.csv"], ["o.csv"]),
    "bearing toml": (["simulate", "--bearing", "FILE.toml", "--history", "history.csv",
                      "--vertical-load", "1e6", "--out", "o.csv"], "bearing.toml",
                     ["history.csv"], ["o.csv"]),
    "ground motion csv": (["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                           "--ground-motion", "FILE", "--out", "o.csv", "--summary", "s.json"],
                          "gm.csv", ["bearing.json"], ["o.csv", "s.json"]),
    "ground motion AT2": (["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                           "--ground-motion", "FILE.AT2", "--out", "o.csv"], "gm.AT2",
                          ["bearing.json"], ["o.csv"]),
    "structure": (["analyze", "--bearing", "bearing.json", "--structure", "FILE",
                   "--ground-motion", "gm.csv", "--out", "o.csv"], "structure.json",
                  ["bearing.json", "gm.csv"], ["o.csv"]),
    "spectrum csv": (["design", "simplified", "--bearing", "bearing.json", "--spectrum-csv",
                      "FILE", "--out", "d.json"], "spectrum.csv", ["bearing.json"], ["d.json"]),
    "record (design)": (["design", "fps", "--period", "3", "--alpha", "2", "--record", "FILE",
                         "--out", "d.json"], "gm.csv", [], ["d.json"]),
    "bearing (design)": (["design", "simplified", "--bearing", "FILE", "--sds", "1", "--sd1",
                          "0.6", "--out", "d.json"], "bearing.json", [], ["d.json"]),
}


def _run_slot(kind: str, slot: str, data: bytes, *, may_succeed: bool,
              expect: str | None = None) -> None:
    argv, base, others, outs = SLOTS[slot]
    with workdir() as w:
        name = "fuzzed" + (".toml" if "FILE.toml" in argv else ".AT2" if "FILE.AT2" in argv
                           else ".json" if base.endswith(".json") else ".csv")
        f = w / name
        f.write_bytes(data)
        argv = [name if a.startswith("FILE") else a for a in argv]
        check(kind, argv, w, [f, *(w / o for o in others)], [w / o for o in outs],
              may_succeed=may_succeed, expect=expect)


def _base(slot: str) -> bytes:
    with workdir() as w:
        return (w / SLOTS[slot][1]).read_bytes()


@pytest.mark.parametrize("slot", list(SLOTS))
def test_binary_garbage(slot):
    @fuzz
    @given(S.binary)
    def one(data):
        _run_slot(f"binary files: {slot}", slot, data, may_succeed=False, expect="fuzzed")

    one()


@pytest.mark.parametrize("slot", list(SLOTS))
def test_mutated_file(slot):
    @fuzz
    @given(S.mutate(_base(slot)))
    def one(data):
        _run_slot(f"mutated files: {slot}", slot, data, may_succeed=True)

    one()


@pytest.mark.parametrize("slot", ["bearing (simulate)", "structure"])
def test_deeply_nested_json(slot):
    @fuzz
    @given(st.integers(65, 200_000))
    def one(depth):
        _run_slot("nested JSON", slot, S.deep_json(depth), may_succeed=False, expect="nested")

    one()


def _paths(d, prefix=()):
    """Every path of ``d`` to a number (keys and list indices)."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _paths(v, (*prefix, i))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        yield prefix


_keys = S.key_paths


def _bad_number_ok(path: tuple, value: object) -> bool:
    """Whether ``value`` may be valid at ``path`` (skipped: only certain errors are fuzzed)."""
    if isinstance(value, bool) or value is None or isinstance(value, (str, list, dict)):
        return False
    v = float(value)  # type: ignore[arg-type]
    if v != v or v in (float("inf"), -float("inf")):
        return path[-1] == "radius_of_curvature" and v == float("inf")  # inf: flat, valid
    if path[-1] in ("alpha",) and 0 <= v <= 1e6:
        return True
    if path[-1] == "stiffness" and 0 < v <= 1e15:
        return True
    return False


@pytest.mark.parametrize(("slot", "base"), [("bearing (simulate)", BEARING),
                                            ("structure", STRUCTURE)])
def test_bad_number_in_description_file(slot, base):
    """Every numeric field set to a value that is no valid number: NaN, inf, a string, a
    bool, null, a list, negative, zero where > 0 is needed, 1e300."""
    paths = [p for p in _paths(base) if p[-1] not in ("n_bearings",)]

    @fuzz
    @given(st.sampled_from(paths), S.bad_json_number)
    def one(path, value):
        if _bad_number_ok(path, value):
            return
        data = S.json_with(base, path, value)
        # a few values are valid for a few fields (0 base mass, 1e9 mass...): the oracle is
        # the contract either way; a field named when it fails
        _run_slot("bad numbers", slot, data, may_succeed=True)

    one()


@pytest.mark.parametrize(("slot", "base"), [("bearing (simulate)", BEARING),
                                            ("structure", STRUCTURE)])
def test_unknown_key_is_named_with_the_closest(slot, base):
    keys = [k for k in _keys(base) if isinstance(k[-1], str) and len(k[-1]) > 3
            and k[-1] not in ("name", "description", "law")]

    @fuzz
    @given(st.sampled_from(keys), st.data())
    def one(path, data):
        key = path[-1]
        new = data.draw(S.typo(key))
        d = json.loads(json.dumps(base))
        o = d
        for k in path[:-1]:
            o = o[k]
        if new in o:
            return
        o[new] = o.pop(key)
        _run_slot("unknown keys", slot, json.dumps(d).encode(), may_succeed=False,
                  expect=new)

    one()


def test_rig_log_garbage_and_mutants():
    log = (ROOT / "examples" / "data" / "rig-log.mcap").read_bytes()

    @fuzz
    @given(st.one_of(S.binary, S.mutate(log)), st.booleans())
    def one(data, truncated_ok):
        with workdir() as w:
            f = w / "fuzzed.mcap"
            f.write_bytes(data)
            argv = ["calibrate", "fuzzed.mcap", "--out", "c.json"]
            if truncated_ok:
                argv.append("--allow-truncated")
            check("rig logs (calibrate)", argv, w, [f], [w / "c.json"], may_succeed=True)

    one()


def test_vfs_view_of_garbage_and_mutated_logs():
    """Issue 33: ``vfs view`` of a mutated log (bytes flipped, cut, repeated anywhere: in the
    records, the JSON messages, the metadata) shows what it can read, counting the messages it
    skips, or refuses the file in one line; never a traceback."""
    log = (ROOT / "examples" / "data" / "rig-log.mcap").read_bytes()

    @fuzz
    @given(st.one_of(S.binary, S.mutate(log)))
    def one(data):
        with workdir() as w:
            f = w / "fuzzed.mcap"
            f.write_bytes(data)
            check("rig logs (view)", ["view", "fuzzed.mcap", "--port", "0", "--serve-for", "0"],
                  w, [f], may_succeed=True)

    one()


def test_study_report_on_garbage():
    @fuzz
    @given(S.binary, st.sampled_from(["t.parquet", "t.csv", "t"]))
    def one(data, name):
        with workdir() as w:
            (w / name).write_bytes(data)
            check("study tables", ["study", "report", name, "--out", "rep"], w, [w / name],
                  [w / "rep"], expect=name)

    one()


# ------------------------------------------------------------------------- huge inputs
def test_huge_inputs_refused_before_allocation(monkeypatch):
    """Sizes are bounded before memory is allocated: NPTS = 1e12 in an AT2 header, a table
    longer than the row limit, a file larger than the byte limit (limits lowered here)."""
    import bearing_model.analysis.groundmotion as gmod
    import bearing_model.io as bio

    with workdir() as w:
        text = (w / "gm.AT2").read_text().replace("NPTS=  200", "NPTS=  1000000000000")
        (w / "big.AT2").write_text(text)
        check("huge inputs", ["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                              "--ground-motion", "big.AT2", "--out", "o.csv"], w,
              [w / "big.AT2"], [w / "o.csv"], expect="NPTS")
        monkeypatch.setattr(bio, "MAX_SAMPLES", 100)
        monkeypatch.setattr(gmod, "MAX_SAMPLES", 100)
        # vfs design reads its record whole (vfs analyze streams it: the test below)
        whole = ["design", "fps", "--period", "3", "--alpha", "2", "--record", "gm.csv",
                 "--out", "d.json"]
        check("huge inputs", whole, w, [w / "gm.csv"], [w / "d.json"], expect="rows")
        monkeypatch.setattr(bio, "MAX_TEXT_BYTES", 1000)
        check("huge inputs", whole, w, [w / "gm.csv"], [w / "d.json"], expect="larger than")


def test_simulate_and_analyze_stream_past_the_whole_array_limits(monkeypatch):
    """``vfs simulate`` and ``vfs analyze`` (a rigid mass or a stick model, a CSV or AT2
    record) read, compute and write in chunks (bounded memory, issue 31): the row and byte
    limits of the whole-array readers do not apply to them."""
    from fuzzlib import run

    import bearing_model.analysis.groundmotion as gmod
    import bearing_model.io as bio

    with workdir() as w:
        for mod in (bio, gmod):
            monkeypatch.setattr(mod, "MAX_SAMPLES", 100)
        monkeypatch.setattr(bio, "MAX_TEXT_BYTES", 1000)
        rc, _, err = run(["simulate", "--bearing", "bearing.json", "--history", "history.csv",
                          "--vertical-load", "1e6", "--out", "o.csv"], w)
        assert rc == 0, err
        assert "200 rows" in err
        for i, extra in enumerate((["--weight", "1e6"], ["--structure", "structure.json"])):
            for gm in ("gm.csv", "gm.AT2"):
                rc, _, err = run(["analyze", "--bearing", "bearing.json", *extra,
                                  "--ground-motion", gm, "--out", f"o-{i}-{gm}.csv"], w)
                assert rc == 0, err
                assert "200 steps" in err


def test_bom_is_tolerated_everywhere():
    """A UTF-8 BOM (Windows Notepad) in every text input: the command runs."""
    from fuzzlib import run

    with workdir() as w:
        for f in ("bearing.json", "history.csv", "gm.csv", "structure.json", "spectrum.csv",
                  "gm.AT2", "bearing.toml"):
            (w / f).write_bytes(b"\xef\xbb\xbf" + (w / f).read_bytes())
        for argv in (
            ["simulate", "--bearing", "bearing.json", "--history", "history.csv",
             "--vertical-load", "1e6", "--out", "o1.csv"],
            ["simulate", "--bearing", "bearing.toml", "--history", "history.csv",
             "--vertical-load", "1e6", "--out", "o2.csv"],
            ["analyze", "--bearing", "bearing.json", "--structure", "structure.json",
             "--ground-motion", "gm.csv", "--out", "o3.csv"],
            ["analyze", "--bearing", "bearing.json", "--weight", "1e6", "--ground-motion",
             "gm.AT2", "--out", "o4.csv"],
            ["design", "simplified", "--bearing", "bearing.json", "--spectrum-csv",
             "spectrum.csv", "--out", "d.json"],
        ):
            rc, _, err = run(argv, cwd=w)
            assert rc == 0, (argv, err)


def test_description_reader_nesting_duplicates_bom():
    """The one JSON/TOML reader (bearing_model.io.load_json_or_toml; protocol, rig and study
    files use it too, their own fuzzing is part B of issue 18)."""
    from bearing_model.errors import InputError
    from bearing_model.io import load_json_or_toml

    with workdir() as w:
        (w / "x.json").write_bytes(S.deep_json(100_000))
        with pytest.raises(InputError, match="nested"):
            load_json_or_toml(w / "x.json")
        (w / "y.json").write_bytes(b"\xef\xbb\xbf{\"a\": 1}")
        assert load_json_or_toml(w / "y.json") == {"a": 1}
        (w / "z.json").write_bytes(b'{"a": 1, "a": 2}')
        with pytest.raises(ValueError, match="duplicate key 'a'"):
            load_json_or_toml(w / "z.json")
