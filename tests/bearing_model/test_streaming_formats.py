"""Streaming, continued (issue 31): ``vfs analyze --structure`` (the stick model on the compiled
driver, chunk by chunk), PEER ``.AT2`` records read in chunks, and Parquet tables in and out of
``vfs simulate`` and ``vfs analyze``. Every streamed result equals the whole-array one bit for
bit with chunks forced small (1, 7 rows: chunk boundaries crossed, sub-divided steps included),
and every input rule holds for Parquet: the CSV readers' columns and aliases, finite values
(the error names the row and column), increasing time, the outputs rule, one line naming the
extra when pyarrow is missing."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from streaming_util import stream_in_chunks

import bearing_model.cli.analyze as cli_analyze
import bearing_model.cli.simulate as cli_simulate
from bearing_model import load_bearing, simulate
from bearing_model.analysis import groundmotion as gmod
from bearing_model.analysis import run_analysis
from bearing_model.analysis.groundmotion import G, GroundMotion, at2_chunks, read_at2
from bearing_model.analysis.groundmotion import write_csv as write_gm
from bearing_model.analysis.run import AnalysisStream
from bearing_model.analysis.structure import load_structure
from bearing_model.cli.main import main
from bearing_model.errors import InputError
from bearing_model.io import iter_text_blocks, write_csv
from bearing_model.io.tables import iter_columns, write_table

ROOT = Path(__file__).resolve().parents[2]
STRUCTURE = ROOT / "examples/structure_5story.json"
TIMING = ("wall_time_s", "cpu_time_s", "solve_time_s")
needs_driver = pytest.mark.needs_kernel(driver=True)


def _vfs(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _record(n: int = 3000, components: str = "x", dt: float = 0.01, seed: int = 5):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    env = np.minimum(1.0, t / 3.0) * np.exp(-np.maximum(t - 15.0, 0.0) / 5.0)

    def comp(scale: float) -> np.ndarray:
        return scale * env * np.convolve(rng.normal(size=n), np.ones(8) / 8, "same")

    return GroundMotion(dt=dt, ag_x=comp(6.0), ag_y=comp(4.0) if "y" in components else None,
                        ag_z=comp(2.0) if "z" in components else None, name="synthetic")


def _ptv():
    law = {"law": "ptv", "mu_ref": 0.06, "p_ref": 25e6, "rate": 100.0, "diffusivity": 1.444e-5,
           "conductivity": 18.0}
    from bearing_model import BearingSpec

    return BearingSpec.from_dict({
        "radius_of_curvature": 3.0, "pad_radius": 0.1, "activation_displacement": 1e-4,
        "rings": [{"outer_radius": ro, "friction": law} for ro in (0.2, 0.4, 0.8)]})


def _no_timing(stats):
    return {k: v for k, v in stats.items() if k not in TIMING}


# ---- the stick model in chunks: run_analysis bit for bit --------------------------------------
@needs_driver
@pytest.mark.parametrize("case", ["x", "xyz", "subdivided", "ptv"])
@pytest.mark.parametrize("chunk", [1, 7, 1000])
def test_stick_stream_in_chunks_equals_run_analysis(case, chunk):
    structure = load_structure(STRUCTURE)
    spec = _ptv() if case == "ptv" else load_bearing("table2.5-group2")
    n = 800 if chunk == 1 and case != "subdivided" else 3000
    gm = _record(n, "xyz" if case in ("xyz", "subdivided") else "x",
                 dt=0.05 if case == "subdivided" else 0.01)
    tol = 1e-12 if case == "subdivided" else 1e-8
    ref = run_analysis(spec, gm, None, structure, tol=tol)
    assert ref.stats["driver"] == "compiled"
    if case == "subdivided":
        assert ref.stats["subdivided_steps"] > 0
    s = AnalysisStream(spec, None, dt=gm.dt, n=gm.n, name=gm.name,
                       bidirectional=gm.ag_y is not None, has_z=gm.ag_z is not None,
                       structure=structure, tol=tol)

    h = stream_in_chunks(s, gm, chunk)
    edp, energy, stats, meta = s.result()
    assert list(h) == list(ref.history)
    assert "u_floor5_x" in h and "a_floor0_y" in h
    if case == "ptv":
        assert np.ptp(h["temperature"]) > 0.1
    for k in h:
        assert np.array_equal(h[k], ref.history[k]), k
    assert (edp, energy, meta) == (ref.edp, ref.energy, ref.meta)
    assert len(edp["peak_interstory_drift"]) == 5
    assert list(stats) == list(ref.stats)
    assert _no_timing(stats) == _no_timing(ref.stats)


def test_stream_weight_must_match_the_structure():
    with pytest.raises(InputError, match="differs from the structure's weight"):
        AnalysisStream(load_bearing("table2.5-group2"), 1e5, dt=0.01, n=10,
                       structure=load_structure(STRUCTURE))


# ---- vfs analyze: streamed against the whole record ------------------------------------------
def _analyze(tmp_path, capsys, monkeypatch, args, chunk, stream, out_suffix=".csv"):
    monkeypatch.setattr(cli_analyze, "CHUNK_ROWS", chunk)
    if not stream:
        monkeypatch.setattr(cli_analyze, "_streams", lambda *a: False)
    tag = f"{chunk}-{stream}"
    out, summ = tmp_path / f"a-{tag}{out_suffix}", tmp_path / f"a-{tag}.json"
    rc, so, se = _vfs(["analyze", "--bearing", "table2.5-group2", *args, "--out", out,
                       "--summary", summ, "--no-progress"], capsys)
    monkeypatch.undo()
    return rc, so, se, out, summ


def _same_run(tmp_path, capsys, monkeypatch, args, out_suffix=".csv", chunks=(7, 1000)):
    """The streamed command at each chunk size against the whole-record one: the same output
    bytes, summary (but timing), stdout and stderr; the whole run's output path."""
    rc, so, se, out, summ = _analyze(tmp_path, capsys, monkeypatch, args, 10**6, False,
                                     out_suffix)
    assert rc == 0, se
    want_out, want = out.read_bytes(), json.loads(summ.read_text())
    for chunk in chunks:
        rc2, so2, se2, out2, summ2 = _analyze(tmp_path, capsys, monkeypatch, args, chunk, True,
                                              out_suffix)
        assert rc2 == 0, se2
        if out_suffix == ".csv":
            assert out2.read_bytes() == want_out
        else:
            assert _parquet(out2) == _parquet(out)
        assert so2 == so
        assert se2.replace(out2.name, "X").replace(summ2.name, "Y") == \
            se.replace(out.name, "X").replace(summ.name, "Y")
        got = json.loads(summ2.read_text())
        for d in (got, want):
            d["stats"] = _no_timing(d["stats"])
        assert got == want
    return out


def _parquet(path) -> dict[str, list[float]]:
    pq = pytest.importorskip("pyarrow.parquet")
    return pq.read_table(path).to_pydict()


@needs_driver
@pytest.mark.parametrize("extra", [(), ("--tail", "7.5", "--scale", "1.5")])
def test_vfs_analyze_structure_streamed_equals_the_whole_record(tmp_path, capsys, monkeypatch,
                                                                 extra):
    g = tmp_path / "gm.csv"
    write_gm(g, _record(3000, "xyz"))
    out = _same_run(tmp_path, capsys, monkeypatch,
                    ["--structure", STRUCTURE, "--ground-motion", g, *extra])
    header = out.read_text().splitlines()[0].split(",")
    assert header[:13] == list(cli_analyze.BASE_COLUMNS)
    assert header[13:17] == ["u_floor0_x", "u_floor0_y", "a_floor0_x", "a_floor0_y"]
    assert header[-1] == "a_floor5_y"


@needs_driver
def test_vfs_analyze_structure_failure_in_a_late_chunk(tmp_path, capsys, monkeypatch):
    """The slider leaves the surface in a late chunk: the streamed command says the whole
    run's one line (the element's own error, re-run from the state where it failed), writes
    nothing."""
    g = tmp_path / "gm.csv"
    write_gm(g, _record(3000, "xy", dt=0.02))
    args = ["--structure", STRUCTURE, "--ground-motion", g, "--scale", "6", "--accept-unusual"]
    rc, _, se_whole, _, _ = _analyze(tmp_path, capsys, monkeypatch, args, 10**6, False)
    assert rc == 2 and "slider outside the sliding surface" in se_whole, se_whole
    rc, _, se, out, summ = _analyze(tmp_path, capsys, monkeypatch, args, 7, True)
    assert rc == 2 and se == se_whole
    assert not out.exists() and not summ.exists()


def _write_at2(path: Path, a_g: np.ndarray, dt: float, per: int = 5) -> None:
    lines = ["PEER NGA STRONG MOTION DATABASE RECORD", "SYNTHETIC 2026, TEST",
             "ACCELERATION TIME SERIES IN UNITS OF G", f"NPTS=  {a_g.size}, DT=   {dt:.4f} SEC"]
    lines += ["  ".join(f"{v:.7E}" for v in a_g[i:i + per]) for i in range(0, a_g.size, per)]
    path.write_text("\n".join(lines) + "\n")


@needs_driver
@pytest.mark.parametrize("structure", [False, True])
def test_vfs_analyze_at2_streamed_equals_the_whole_record(tmp_path, capsys, monkeypatch,
                                                          structure):
    p = tmp_path / "rec.AT2"
    _write_at2(p, _record(3000).ag_x / G, 0.01)
    args = ["--ground-motion", p, "--tail", "2"]
    args += ["--structure", STRUCTURE] if structure else ["--weight", "7.85e5"]
    _same_run(tmp_path, capsys, monkeypatch, args)


# ---- AT2 in chunks ---------------------------------------------------------------------------
def test_at2_chunks_across_text_blocks_equal_read_at2(tmp_path, monkeypatch):
    p = tmp_path / "rec.AT2"
    a = _record(2345).ag_x / G
    _write_at2(p, a, 0.01, per=8)
    whole = read_at2(p)
    assert whole.n == 2345 and np.allclose(whole.ag_x, a * G, rtol=1e-7)
    monkeypatch.setattr(gmod, "iter_text_blocks", lambda path: iter_text_blocks(path, 500))
    head, chunks = at2_chunks(p, 7)
    parts = list(chunks)
    assert {len(c) for c in parts[:-1]} == {7}
    assert (head.npts, head.dt, head.unit, head.line) == (2345, 0.01, G, 4)
    assert np.array_equal(np.concatenate(parts), whole.ag_x)
    assert np.array_equal(read_at2(p).ag_x, whole.ag_x)  # built on the chunks, small blocks


@pytest.mark.parametrize("kind", ["text", "nan", "short"])
def test_at2_errors_name_the_line(tmp_path, monkeypatch, kind):
    p = tmp_path / "bad.AT2"
    _write_at2(p, _record(6000).ag_x / G, 0.01)
    lines = p.read_text().splitlines()
    k = 1000  # the 1001st line of the file
    if kind == "text":
        lines[k] = lines[k].replace("E", "Q", 1)
    elif kind == "nan":
        lines[k] = "nan " + lines[k].split(None, 1)[1]
    else:
        lines = lines[:-2]
    p.write_text("\n".join(lines) + "\n")
    want = {"text": r"row 1001: .*not a number: '.*Q", "nan": r"row 1001: .*value is nan",
            "short": r"NPTS=6000 but only 5990 values found"}[kind]
    with pytest.raises(InputError, match=want):
        read_at2(p)
    monkeypatch.setattr(gmod, "iter_text_blocks", lambda path: iter_text_blocks(path, 300))
    with pytest.raises(InputError, match=want):
        list(at2_chunks(p, 7)[1])


@needs_driver
@pytest.mark.parametrize("kind", ["text", "short"])
def test_vfs_analyze_at2_error_in_a_late_line(tmp_path, capsys, monkeypatch, kind):
    """The streamed and the whole-record command say the same one line, write nothing."""
    p = tmp_path / "bad.AT2"
    _write_at2(p, _record(6000).ag_x / G, 0.01)
    lines = p.read_text().splitlines()
    if kind == "text":
        lines[1000] = lines[1000].replace("E", "Q", 1)
    else:
        lines = lines[:-2]
    p.write_text("\n".join(lines) + "\n")
    args = ["--ground-motion", p, "--structure", STRUCTURE]
    rc, _, se, out, summ = _analyze(tmp_path, capsys, monkeypatch, args, 7, True)
    assert rc == 2 and len(se.strip().splitlines()) == 1, se
    assert ("row 1001" if kind == "text" else "only 5990 values found") in se
    assert not out.exists() and not summ.exists()
    rc, _, se_whole, _, _ = _analyze(tmp_path, capsys, monkeypatch, args, 10**6, False)
    assert rc == 2 and se_whole == se


# ---- Parquet ---------------------------------------------------------------------------------
def _history(n: int = 2500, seed: int = 3):
    rng = np.random.default_rng(seed)
    t = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-3, 3e-3, n - 1))))
    ux = 0.25 * np.sin(2 * math.pi * t / 1.5)
    uy = 0.1 * np.sin(2 * math.pi * t / 2.0 + 0.3)
    W = 7.85e5 * (1.0 + 0.2 * np.sin(2 * math.pi * t / 0.7))
    return t, ux, uy, W


def _simulate(tmp_path, capsys, monkeypatch, history, out, chunk, extra=()):
    monkeypatch.setattr(cli_simulate, "CHUNK_ROWS", chunk)
    rc, so, se = _vfs(["simulate", "--bearing", "table2.5-group2", "--history", history,
                       "--out", out, *extra], capsys)
    monkeypatch.undo()
    return rc, so, se


def test_vfs_simulate_parquet_round_trip(tmp_path, capsys, monkeypatch):
    """A Parquet history (alias names) through vfs simulate into Parquet: the columns of
    simulate() bit for bit, at every chunk size; its CSV output is the CSV history's."""
    pytest.importorskip("pyarrow")
    t, ux, uy, W = _history()
    hp = tmp_path / "h.parquet"
    write_table(hp, {"Time_s": t, "UX": ux, " uy ": uy, "w": W, "note": np.zeros(t.size)})
    hc = tmp_path / "h.csv"
    write_csv(hc, {"t": t, "ux": ux, "uy": uy, "W": W}, fmt="%.17g")
    ref = simulate(load_bearing("table2.5-group2"), t, ux, uy, W)
    outs = set()
    for chunk in (7, 1000, 10**6):
        out = tmp_path / f"o-{chunk}.parquet"
        rc, so, se = _simulate(tmp_path, capsys, monkeypatch, hp, out, chunk)
        assert rc == 0, se
        assert f"wrote {out} (response history, 2500 rows" in se
        got = _parquet(out)
        assert list(got) == list(cli_simulate.OUT_COLUMNS)
        for c in got:
            assert np.array_equal(np.array(got[c]), ref[c]), (chunk, c)
        outs.add(so)
    assert len(outs) == 1
    rc, so_csv, _ = _simulate(tmp_path, capsys, monkeypatch, hc, tmp_path / "from-csv.csv", 7)
    rc2, so_pq, _ = _simulate(tmp_path, capsys, monkeypatch, hp, tmp_path / "from-pq.csv", 7)
    assert rc == rc2 == 0 and so_csv == so_pq
    assert (tmp_path / "from-csv.csv").read_bytes() == (tmp_path / "from-pq.csv").read_bytes()


def test_parquet_reader_chunks_and_row_groups(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    import pyarrow as pa

    t = np.arange(100) * 0.01
    p = tmp_path / "g.parquet"
    pq.write_table(pa.table({"time": t, "ag": np.arange(100, dtype=np.int32)}), p,
                   row_group_size=9)
    parts = list(iter_columns(p, (), (), 7, header=gmod.csv_header))
    assert {len(c["t"]) for c in parts[:-1]} == {7}
    assert np.array_equal(np.concatenate([c["t"] for c in parts]), t)
    assert np.array_equal(np.concatenate([c["ag_x"] for c in parts]), np.arange(100.0))
    gm = gmod.load_ground_motion(p)
    assert gm.meta["format"] == "Parquet" and gm.n == 100 and gm.dt == pytest.approx(0.01)


@needs_driver
@pytest.mark.parametrize("structure", [False, True])
def test_vfs_analyze_parquet_in_and_out(tmp_path, capsys, monkeypatch, structure):
    """A Parquet record and output: streamed equals whole; the output's columns are
    run_analysis's histories bit for bit."""
    pytest.importorskip("pyarrow")
    gm = _record(3000, "xy")
    g = tmp_path / "gm.parquet"
    write_table(g, {"t": gm.t, "ag_x": gm.ag_x, "ag_y": gm.ag_y})
    args = ["--ground-motion", g]
    args += ["--structure", STRUCTURE] if structure else ["--weight", "7.85e5"]
    out = _same_run(tmp_path, capsys, monkeypatch, args, ".parquet")
    st = load_structure(STRUCTURE) if structure else None
    ref = run_analysis(load_bearing("table2.5-group2"), gm, None if structure else 7.85e5, st)
    got = _parquet(out)
    assert list(got)[:13] == list(cli_analyze.BASE_COLUMNS)
    for c in got:
        assert np.array_equal(np.array(got[c]), ref.history[c]), c


def _bad_parquet(tmp_path, kind, k=4321, n=6000):
    pq = pytest.importorskip("pyarrow.parquet")
    import pyarrow as pa

    t, ux, uy, W = _history(n)
    cols = {"t": pa.array(t), "ux": pa.array(ux), "W": pa.array(W)}
    if kind == "null":
        cols["ux"] = pa.array([None if i == k - 1 else v for i, v in enumerate(ux)],
                              type=pa.float64())
    elif kind == "nan":
        W = W.copy()
        W[k - 1] = np.nan
        cols["W"] = pa.array(W)
    elif kind == "time":
        t = t.copy()
        t[k - 1] = t[k - 4]
        cols["t"] = pa.array(t)
    elif kind == "text":
        cols["ux"] = pa.array([f"{v}" for v in ux])
    elif kind == "missing":
        del cols["ux"]
    p = tmp_path / f"bad-{kind}.parquet"
    pq.write_table(pa.table(cols), p, row_group_size=1000)
    return p


@pytest.mark.parametrize("kind, want", [
    ("null", r"row 4321, column/field 'ux': .*missing value \(null\)"),
    ("nan", r"row 4321, column/field 'W': .*value is nan"),
    ("time", r"row 4321, column/field 't': .*time does not increase"),
    ("text", r"column/field 'ux': .*the column holds string, not numbers"),
    ("missing", r"column/field 'ux': .*missing column \(header is t,W;"),
    ("not-parquet", r"not a Parquet file"),
])
@pytest.mark.parametrize("chunk", [7, 10**6])
def test_vfs_simulate_refuses_a_bad_parquet_history(tmp_path, capsys, monkeypatch, kind, want,
                                                    chunk):
    if kind == "not-parquet":
        h = tmp_path / "h.parquet"
        write_csv(h, {"t": np.arange(3.0), "ux": np.zeros(3)})
    else:
        h = _bad_parquet(tmp_path, kind)
    out = tmp_path / "o.parquet"
    rc, so, se = _simulate(tmp_path, capsys, monkeypatch, h, out, chunk)
    assert rc == 2
    assert len(se.strip().splitlines()) == 1, se
    import re

    assert re.search(want, se), se
    assert sorted(p.name for p in tmp_path.iterdir()) == [h.name]


def test_parquet_outputs_rule(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    t, ux, _, _ = _history(50)
    h = tmp_path / "h.parquet"
    write_table(h, {"t": t, "ux": ux})
    before = h.read_bytes()
    rc, _, se = _vfs(["simulate", "--bearing", "table2.5-group2", "--history", h,
                      "--vertical-load", "7.85e5", "--out", h], capsys)
    assert rc == 2 and "is the input --history: refusing to overwrite an input" in se
    assert h.read_bytes() == before
    g = tmp_path / "gm.parquet"
    gm = _record(500)
    write_table(g, {"t": gm.t, "ag_x": gm.ag_x})
    o = tmp_path / "o.parquet"
    rc, _, se = _vfs(["analyze", "--bearing", "table2.5-group2", "--weight", "7.85e5",
                      "--ground-motion", g, "--out", o, "--summary", o], capsys)
    assert rc == 2 and "is also the output --out" in se, se
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gm.parquet", "h.parquet"]


@pytest.mark.parametrize("where", ["--history", "--out"])
def test_missing_pyarrow_is_one_line_naming_the_extra(tmp_path, capsys, monkeypatch, where):
    t, ux, _, _ = _history(50)
    h, out = tmp_path / "h.csv", tmp_path / "o.csv"
    write_csv(h, {"t": t, "ux": ux})
    if where == "--history":
        h = tmp_path / "h.parquet"
        h.write_bytes(b"PAR1")
    else:
        out = tmp_path / "o.parquet"
    for mod in ("pyarrow", "pyarrow.parquet"):
        monkeypatch.setitem(sys.modules, mod, None)  # import pyarrow: ImportError
    rc, so, se = _vfs(["simulate", "--bearing", "table2.5-group2", "--history", h,
                       "--vertical-load", "7.85e5", "--out", out], capsys)
    assert rc == 2
    assert se.strip().splitlines() == [
        f"vfs simulate: error: {h if where == '--history' else out}: a Parquet table needs "
        "pyarrow, not installed: pip install 'vfs-twin[study]'"]
    assert not out.exists()
