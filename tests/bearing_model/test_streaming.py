"""Streaming ``vfs simulate`` (issue 31): a history read, computed and written in chunks gives
today's whole-array results bit for bit (chunk sizes 1, 7, 1000 against the unchunked run, a
Mokha and a heating PTV bearing whose law state carries across chunks), and the same messages,
exit status and no output on an error in any row."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from streaming_util import stream_in_chunks

import bearing_model.cli.simulate as cli_simulate
from bearing_model import BearingSpec, fast, load_bearing, simulate
from bearing_model.cli.main import main
from bearing_model.differences import DerivativeStream, derivative, history_derivative, spacing
from bearing_model.io import write_csv
from bearing_model.simulate import COLUMNS, TEMPERATURE, HistoryRun, velocity_from_history

CHUNKS = (1, 7, 1000)


def ptv_spec() -> BearingSpec:
    law = {"law": "ptv", "mu_ref": 0.06, "p_ref": 25e6, "rate": 100.0, "diffusivity": 1.444e-5,
           "conductivity": 18.0}
    return BearingSpec.from_dict({
        "radius_of_curvature": 3.0, "pad_radius": 0.1, "activation_displacement": 1e-4,
        "rings": [{"outer_radius": ro, "friction": law} for ro in (0.2, 0.4, 0.8)]})


def history(n: int = 2500, uniform: bool = False, seed: int = 3):
    """A bi-directional history with a varying load; non-uniform steps unless ``uniform``."""
    rng = np.random.default_rng(seed)
    if uniform:  # steps of exactly 2**-9 s: numpy.gradient's uniform formulas
        t = np.arange(n) * 2.0**-9
    else:
        t = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-3, 3e-3, n - 1))))
    ux = 0.25 * np.sin(2 * math.pi * t / 1.5)
    uy = 0.1 * np.sin(2 * math.pi * t / 2.0 + 0.3)
    W = 7.85e5 * (1.0 + 0.2 * np.sin(2 * math.pi * t / 0.7))
    return t, ux, uy, W


# ---- differences: numpy.gradient's values, whole and in windows ----------------------------
@pytest.mark.parametrize("n", [2, 3, 4, 5, 50])
@pytest.mark.parametrize("uniform", [True, False])
def test_derivative_is_numpy_gradient_bit_for_bit(n, uniform):
    t, ux, _, _ = history(n, uniform)
    want = np.gradient(ux, t, edge_order=2 if n > 2 else 1)
    assert np.array_equal(history_derivative(t, ux), want)
    assert np.array_equal(velocity_from_history(t, ux), want)
    assert np.ndim(spacing(t)) == (0 if uniform or n == 2 else 1)
    assert np.array_equal(derivative(ux, spacing(t), 2 if n > 2 else 1), want)


@pytest.mark.parametrize("chunk", [1, 2, 3, 7, 1000])
@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("n", [1, 2, 3, 4, 11, 2500])
def test_derivative_stream_equals_the_whole(chunk, uniform, n):
    t, ux, uy, _ = history(n, uniform)
    step = float(t[1] - t[0]) if uniform and n > 1 else None
    s = DerivativeStream(2, step)
    got_t, got = [], []
    for i in range(0, n, chunk):
        tt, v = s.push(t[i:i + chunk], (ux[i:i + chunk], uy[i:i + chunk]))
        got_t.append(tt)
        got.append(np.array(v))
    tt, v = s.finish()
    got_t.append(tt)
    got.append(np.array(v))
    assert np.array_equal(np.concatenate(got_t), t)
    v_all = np.concatenate(got, axis=1)
    assert np.array_equal(v_all[0], velocity_from_history(t, ux))
    assert np.array_equal(v_all[1], velocity_from_history(t, uy))


# ---- the element in chunks: the whole run, bit for bit --------------------------------------
def _chunked(spec, t, ux, uy, W, chunk, fast_=None):
    vx, vy = velocity_from_history(t, ux), velocity_from_history(t, uy)
    run = HistoryRun(spec, float(np.median(W)), fast=fast_)
    parts = [run.advance(t[i:i + chunk], ux[i:i + chunk], uy[i:i + chunk], W[i:i + chunk],
                         vx[i:i + chunk], vy[i:i + chunk]) for i in range(0, len(t), chunk)]
    return {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}


ENGINES = [False, pytest.param(True, marks=pytest.mark.needs_kernel)]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("bearing", ["mokha", "ptv"])
@pytest.mark.parametrize("chunk", CHUNKS)
def test_history_run_in_chunks_equals_simulate(engine, bearing, chunk):
    if engine and not fast.applicable(HistoryRun(load_bearing("table2.5-group2"), 7.85e5).params):
        pytest.skip("the compiled kernel is not built")
    spec = load_bearing("table2.5-group2") if bearing == "mokha" else ptv_spec()
    n = 400 if not engine else 2500
    t, ux, uy, W = history(n)
    whole = simulate(spec, t, ux, uy, W, fast=engine)
    parts = _chunked(spec, t, ux, uy, W, chunk, engine)
    assert list(parts) == list(whole)
    if bearing == "ptv":
        assert TEMPERATURE in whole and np.ptp(whole[TEMPERATURE]) > 0.1  # it heats
    for c in whole:
        assert np.array_equal(parts[c], whole[c]), c


def test_history_run_names_rows_across_chunks():
    spec = load_bearing("table2.5-group2")
    t, ux, uy, W = history(50)
    run = HistoryRun(spec, 7.85e5)
    v = np.zeros(10)
    run.advance(t[:10], ux[:10], uy[:10], W[:10], v, v)
    with pytest.raises(Exception, match=r"row 11\b.*time does not increase"):
        run.advance(t[:10], ux[:10], uy[:10], W[:10], v, v)


# ---- vfs simulate: the file, the summary and the errors -----------------------------------
def _write_history(path: Path, t, ux, uy=None, W=None, fmt="%.17g") -> None:
    cols = {"t": t, "ux": ux}
    if uy is not None:
        cols["uy"] = uy
    if W is not None:
        cols["W"] = W
    write_csv(path, cols, fmt=fmt)


def _vfs(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _simulate_cli(tmp_path, capsys, monkeypatch, chunk, args, name):
    monkeypatch.setattr(cli_simulate, "CHUNK_ROWS", chunk)
    out = tmp_path / f"{name}-{chunk}.csv"
    rc, so, se = _vfs(["simulate", *args, "--out", out], capsys)
    return rc, so, se, out


@pytest.mark.parametrize("case", ["mokha-W", "mokha-uniform", "ptv"])
def test_vfs_simulate_chunked_output_is_the_whole_arrays(tmp_path, capsys, monkeypatch, case):
    """The CSV and the summary of every chunk size are those of the whole-array run (written
    by :func:`bearing_model.simulate` and :func:`write_csv` as the command did before)."""
    n = 2500
    t, ux, uy, W = history(n, uniform=case == "mokha-uniform")
    h = tmp_path / "h.csv"
    if case == "ptv":
        bearing = tmp_path / "ptv.json"
        bearing.write_text(json.dumps(ptv_spec().to_dict()))
        _write_history(h, t, ux, uy)
        args = ["--bearing", bearing, "--history", h, "--vertical-load", 7.85e5]
        spec = ptv_spec()
    else:
        spec = load_bearing("table2.5-group2")
        if case == "mokha-W":
            _write_history(h, t, ux, uy, W)
            args = ["--bearing", "table2.5-group2", "--history", h]
        else:
            _write_history(h, t, ux)
            args = ["--bearing", "table2.5-group2", "--history", h, "--vertical-load", 7.85e5]
    from bearing_model.io import read_csv_columns

    cols = read_csv_columns(h, ["t", "ux"], ["uy", "W"])
    Wc = cols.get("W", 7.85e5)
    ref = simulate(spec, cols["t"], cols["ux"], cols.get("uy"), Wc,
                   weight=None if "W" in cols else 7.85e5)
    names = cli_simulate.OUT_COLUMNS + ((TEMPERATURE,) if TEMPERATURE in ref else ())
    write_csv(tmp_path / "ref.csv", {c: ref[c] for c in names})
    want = (tmp_path / "ref.csv").read_bytes()
    outs = set()
    for chunk in (*CHUNKS, 10**6):
        rc, so, se, out = _simulate_cli(tmp_path, capsys, monkeypatch, chunk, args, case)
        assert rc == 0, se
        assert out.read_bytes() == want, chunk
        outs.add(so)
    assert len(outs) == 1
    F = np.hypot(ref["Fx"], ref["Fy"])
    k = int(np.argmax(F))
    assert f"peak force {F[k] / 1e3:.4g} kN at t = {ref['t'][k]:.4g} s" in so
    assert f"dissipated energy {float(ref['work'][-1]) / 1e3:.4g} kJ" in so
    if case == "ptv":
        assert f"peak surface temperature {float(np.max(ref[TEMPERATURE])):.4g} C" in so
    assert set(COLUMNS) >= set(cli_simulate.OUT_COLUMNS)


def _bad_history(tmp_path, n, k, kind):
    t, ux, uy, W = history(n)
    p = tmp_path / f"bad-{kind}.csv"
    lines = ["t,ux,uy,W"] + [",".join(repr(float(x)) for x in row)
                             for row in zip(t, ux, uy, W, strict=True)]
    if kind == "text":
        lines[k] = lines[k].replace(",", ",x", 1)
    elif kind == "time":
        a, rest = lines[k].split(",", 1)
        lines[k] = f"{float(t[k - 3])!r},{rest}"
    elif kind == "off":  # wholly off the rings in one row: a failed bearing
        a, _, rest = lines[k].split(",", 2)
        lines[k] = f"{a},2.0,{rest}"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("kind", ["text", "time", "off"])
@pytest.mark.parametrize("chunk", [7, 1000, 10**6])
def test_vfs_simulate_error_in_a_late_row(tmp_path, capsys, monkeypatch, kind, chunk):
    """An error in row k of a long history: one line naming the row, status 2, no output;
    the same line for every chunk size."""
    n, k = 5000, 4321
    h = _bad_history(tmp_path, n, k, kind)
    out = tmp_path / "o.csv"
    plot = tmp_path / "o.png"
    monkeypatch.setattr(cli_simulate, "CHUNK_ROWS", chunk)
    rc, so, se = _vfs(["simulate", "--bearing", "table2.5-group2", "--history", h, "--out", out,
                       "--plot", plot], capsys)
    assert rc == 2
    assert len(se.strip().splitlines()) == 1, se
    assert f"row {k}" in se, se
    assert not out.exists() and not plot.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [h.name]
    if chunk == 7:
        monkeypatch.setattr(cli_simulate, "CHUNK_ROWS", 10**6)
        assert _vfs(["simulate", "--bearing", "table2.5-group2", "--history", h, "--out", out],
                    capsys)[2] == se


def test_vfs_simulate_plot_decimates_a_long_history(tmp_path, capsys, monkeypatch):
    """--plot draws every k-th row of a history longer than PLOT_ROWS (and says so)."""
    seen = {}

    def fake_plot(out, path, title=""):
        seen.update(out=out, title=title)
        Path(path).write_bytes(b"")

    monkeypatch.setattr(cli_simulate, "plot_simulation", fake_plot)
    monkeypatch.setattr(cli_simulate, "PLOT_ROWS", 100)
    monkeypatch.setattr(cli_simulate, "CHUNK_ROWS", 7)
    t, ux, _, _ = history(1001)
    h = tmp_path / "h.csv"
    _write_history(h, t, ux)
    rc, _, se = _vfs(["simulate", "--bearing", "table2.5-group2", "--history", h,
                      "--vertical-load", 7.85e5, "--out", tmp_path / "o.csv", "--plot",
                      tmp_path / "o.png"], capsys)
    assert rc == 0, se
    assert np.array_equal(seen["out"]["t"], np.loadtxt(h, delimiter=",", skiprows=1)[::11, 0])
    assert "every 11th row" in seen["title"]


# ---- vfs analyze: the record in chunks -----------------------------------------------------
def _record(n: int = 3000, components: str = "x", seed: int = 5):
    from bearing_model.analysis.groundmotion import GroundMotion

    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    env = np.minimum(1.0, t / 3.0) * np.exp(-np.maximum(t - 15.0, 0.0) / 5.0)

    def comp(scale: float) -> np.ndarray:
        return scale * env * np.convolve(rng.normal(size=n), np.ones(8) / 8, "same")

    return GroundMotion(dt=0.01, ag_x=comp(6.0), ag_y=comp(4.0) if "y" in components else None,
                        ag_z=comp(2.0) if "z" in components else None, name="synthetic")


needs_driver = pytest.mark.needs_kernel(driver=True)


@needs_driver
@pytest.mark.parametrize("components", ["x", "xyz"])
@pytest.mark.parametrize("bearing", ["mokha", "ptv"])
@pytest.mark.parametrize("chunk", CHUNKS)
def test_analysis_stream_in_chunks_equals_run_analysis(components, bearing, chunk):
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.run import AnalysisStream

    spec = load_bearing("table2.5-group2") if bearing == "mokha" else ptv_spec()
    W = 7.85e5 if bearing == "mokha" else 25e6 * math.pi * 0.1**2
    gm = _record(1200 if chunk == 1 else 3000, components)
    ref = run_analysis(spec, gm, W)
    assert ref.stats["driver"] == "compiled"
    s = AnalysisStream(spec, W, dt=gm.dt, n=gm.n, name=gm.name, bidirectional=gm.ag_y is not None,
                       has_z=gm.ag_z is not None)

    h = stream_in_chunks(s, gm, chunk)
    edp, energy, stats, meta = s.result()
    assert list(h) == list(ref.history)
    if bearing == "ptv":
        assert np.ptp(h["temperature"]) > 0.1
    for k in h:
        assert np.array_equal(h[k], ref.history[k]), k
    assert (edp, energy, meta) == (ref.edp, ref.energy, ref.meta)
    timing = ("wall_time_s", "cpu_time_s", "solve_time_s")
    assert list(stats) == list(ref.stats)
    assert {k: v for k, v in stats.items() if k not in timing} == {
        k: v for k, v in ref.stats.items() if k not in timing}


def _analyze(tmp_path, capsys, monkeypatch, gm_csv, chunk, stream=True, extra=()):
    import bearing_model.cli.analyze as cli_analyze

    monkeypatch.setattr(cli_analyze, "CHUNK_ROWS", chunk)
    if not stream:
        monkeypatch.setattr(cli_analyze, "_streams", lambda *a: False)
    tag = f"{chunk}-{stream}"
    out, summ = tmp_path / f"a-{tag}.csv", tmp_path / f"a-{tag}.json"
    rc, so, se = _vfs(["analyze", "--bearing", "table2.5-group2", "--weight", 7.85e5,
                       "--ground-motion", gm_csv, "--out", out, "--summary", summ,
                       "--no-progress", *extra], capsys)
    monkeypatch.undo()
    return rc, so, se, out, summ


@needs_driver
@pytest.mark.parametrize("extra", [(), ("--tail", "7.5", "--scale", "1.5")])
def test_vfs_analyze_streamed_equals_the_whole_record(tmp_path, capsys, monkeypatch, extra):
    from bearing_model.analysis.groundmotion import write_csv as write_gm

    gm = _record(3000, "xyz")
    g = tmp_path / "gm.csv"
    write_gm(g, gm)
    rc, so, se, out, summ = _analyze(tmp_path, capsys, monkeypatch, g, 10**6, False, extra)
    assert rc == 0, se
    want_csv, want = out.read_bytes(), json.loads(summ.read_text())
    timing = ("wall_time_s", "cpu_time_s", "solve_time_s")
    for chunk in (7, 1000):
        rc2, so2, se2, out2, summ2 = _analyze(tmp_path, capsys, monkeypatch, g, chunk, True,
                                              extra)
        assert rc2 == 0, se2
        assert out2.read_bytes() == want_csv
        assert so2 == so
        assert se2.replace(out2.name, "X").replace(summ2.name, "Y") == \
            se.replace(out.name, "X").replace(summ.name, "Y")
        got = json.loads(summ2.read_text())
        for d in (got, want):
            for k in timing:
                d["stats"].pop(k, None)
        assert got == want


def _bad_record(tmp_path, kind, k=4321, n=6000):
    from bearing_model.analysis.groundmotion import write_csv as write_gm

    g = tmp_path / f"gm-{kind}.csv"
    write_gm(g, _record(n, "x"))
    lines = g.read_text().splitlines()
    t, a = lines[k].split(",")
    lines[k] = f"{t},oops" if kind == "text" else f"{float(t) + 0.004!r},{a}"
    g.write_text("\n".join(lines) + "\n")
    return g


@needs_driver
@pytest.mark.parametrize("kind", ["text", "step"])
def test_vfs_analyze_streamed_error_in_a_late_row(tmp_path, capsys, monkeypatch, kind):
    g = _bad_record(tmp_path, kind)
    rc, so, se, out, summ = _analyze(tmp_path, capsys, monkeypatch, g, 1000)
    assert rc == 2
    assert len(se.strip().splitlines()) == 1 and "row 4321" in se, se
    assert not out.exists() and not summ.exists()
    rc, _, se_whole, _, _ = _analyze(tmp_path, capsys, monkeypatch, g, 1000, stream=False)
    assert rc == 2 and se_whole == se
