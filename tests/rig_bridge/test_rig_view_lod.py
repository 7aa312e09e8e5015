"""``vfs view`` of long logs (issue 31): a preview from chunks spread over the test
(``RigLog.sample``) served at once while the whole log is read in a thread (``Review``), the
time plots as the log's envelope (no peak lost, a few thousand points whatever the length), and
the zoom (``/window.json``) at full resolution from the whole log. The page in a real browser:
the preview, then the whole, then a zoom (marker ``realtime``: ``make test-realtime``)."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from browser import DOM_STATE, Browser
from hypothesis import given, settings
from hypothesis import strategies as st

from bearing_model.errors import InputError
from bearing_model.io.rig_log import RigLog, read_rig_log
from rig_bridge import run_simulated
from rig_bridge.clock import VirtualClock
from rig_bridge.watch.view import Review, ViewServer
from rig_bridge.watch.view import review as review_mod
from rig_bridge.watch.view.review import MAX_POINTS, envelope, window_data

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log = tmp_path_factory.mktemp("lod") / "run.mcap"
    run_simulated("eucentre-harmonic", log=log, clock=VirtualClock(),
                  sim_options={"friction_drift": 0.2})
    return log


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 30_000), seed=st.integers(0, 2**32 - 1),
       buckets=st.integers(1, 600), nan_frac=st.floats(0, 1))
def test_envelope_keeps_every_buckets_extremes(n: int, seed: int, buckets: int,
                                               nan_frac: float) -> None:
    """The envelope holds, in each span of time, the lowest and highest sample of every
    signal; it is every sample when they are few; its size is bounded by the spans."""
    rng = np.random.default_rng(seed)
    sig = {k: rng.standard_normal(n).cumsum() for k in ("a", "b")}
    sig["b"][rng.random(n) < nan_frac] = np.nan
    most = 3 * buckets
    i = envelope(sig, 0, n, buckets=buckets, most=most)
    assert np.all(np.diff(i) > 0) and i[0] >= 0 and i[-1] < n
    if n <= most:
        assert np.array_equal(i, np.arange(n))
        return
    assert i.size <= buckets * (1 + 2 * len(sig)) + 1 and i[0] == 0 and i[-1] == n - 1
    size = -(-n // buckets)
    kept = set(i.tolist())
    for a in range(0, n, size):
        for y in sig.values():
            part = y[a:a + size]
            ok = np.isfinite(part)
            if ok.any():
                assert a + int(np.nanargmax(part)) in kept
                assert a + int(np.nanargmin(part)) in kept


def test_sample_is_a_subset_of_the_log(run_log: Path) -> None:
    """The preview's samples are the log's own (same seq, same values), spread over the whole
    test; metadata and events are the whole log's."""
    whole = read_rig_log(run_log, check_units=False)
    part = RigLog.sample(run_log, max_chunks=20)
    assert part is not None and part.truncated
    assert 0 < part.n < whole.n
    pos = np.searchsorted(whole.seq, part.seq)
    assert np.array_equal(whole.seq[pos], part.seq)
    for k in ("t", "ux", "Fx", "W", "vx"):
        assert np.array_equal(getattr(whole, k)[pos], getattr(part, k)), k
    # a prediction is the sample's when it was in a chunk looked at (the twin's may come later)
    got = np.isfinite(part.prediction["Fx_total"])
    assert got.mean() > 0.9
    assert np.array_equal(whole.prediction["Fx_total"][pos][got],
                          part.prediction["Fx_total"][got])
    assert part.t[0] - whole.t[0] < 0.1 * (whole.t[-1] - whole.t[0])
    assert whole.t[-1] - part.t[-1] < 0.1 * (whole.t[-1] - whole.t[0])
    assert part.metadata == whole.metadata
    assert [e["seq"] for e in part.events] == [e["seq"] for e in whole.events]
    every = RigLog.sample(run_log, max_chunks=10**6)
    assert every is not None and not every.truncated and every.n == whole.n


def test_sample_of_a_killed_runs_log_and_of_no_mcap(tmp_path: Path, run_log: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = run_log.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert RigLog.sample(cut) is None  # no summary: the whole read only
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all" * 100)
    assert RigLog.sample(bad) is None
    with pytest.raises(InputError, match="not"):
        Review(bad, preview_bytes=0)  # the whole read, at once, says what it is


def test_window_is_the_log_at_full_resolution(run_log: Path) -> None:
    log = read_rig_log(run_log, check_units=False)
    w = window_data(log, 3.0, 3.5)
    s = w["series"]
    assert s["full"] and s["n"] == len(s["t"]) <= MAX_POINTS
    i = np.searchsorted(log.t, s["t"])
    assert np.allclose(log.Fx[i], s["Fx"], rtol=1e-5) and np.allclose(log.ux[i], s["ux"],
                                                                       rtol=1e-5, atol=1e-9)
    assert s["t"][0] <= 3.0 and s["t"][-1] >= 3.5  # the samples around the window too
    whole = window_data(log, float(log.t[0]) - 1, float(log.t[-1]) + 1)["series"]
    assert not whole["full"] and len(whole["t"]) <= MAX_POINTS + 50
    assert max(whole["Fx"]) == pytest.approx(float(log.Fx.max()), rel=1e-5)  # the peak kept
    assert min(whole["ux"]) == pytest.approx(float(log.ux.min()), rel=1e-5)
    with pytest.raises(InputError, match="t0 < t1"):
        window_data(log, 2.0, 1.0)


def _get(url: str) -> tuple[int, dict]:
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


@pytest.fixture()
def held(monkeypatch: pytest.MonkeyPatch) -> threading.Event:
    """The whole read of a Review waits for this event (the preview is what is served)."""
    go = threading.Event()
    real = review_mod._read

    def slow(path):  # type: ignore[no-untyped-def]
        assert go.wait(60)
        return real(path)

    monkeypatch.setattr(review_mod, "_read", slow)
    return go


def test_review_serves_the_preview_then_the_whole(run_log: Path, held: threading.Event) -> None:
    done = threading.Event()
    r = Review(run_log, preview_bytes=0, on_done=lambda _r: done.set())
    with ViewServer({"mode": "review"}, r, port=0) as srv:
        code, d = _get(srv.url + "data.json")
        assert code == 200 and d["meta"]["complete"] is False and d["cycles"] == []
        assert "preview" in d["meta"]["preview"] and d["meta"]["n"] > 0
        code, w = _get(srv.url + "window.json?t0=1&t1=2")
        assert code == 503 and "being read" in w["error"]
        held.set()
        assert done.wait(60) and r.complete and r.error is None
        code, d = _get(srv.url + "data.json")
        assert code == 200 and d["meta"]["complete"] is True and len(d["cycles"]) == 3
        code, w = _get(srv.url + "window.json?t0=1&t1=2")
        assert code == 200 and w["series"]["full"] and w["series"]["n"] > 900
        code, w = _get(srv.url + "window.json?t0=2&t1=1")
        assert code == 400
        code, w = _get(srv.url + "window.json?t0=x")
        assert code == 400


def test_review_of_a_short_log_is_whole_at_once(run_log: Path) -> None:
    r = Review(run_log)
    assert r.complete and r.thread is None
    assert json.loads(r.data())["meta"]["complete"] is True


def test_a_failed_whole_read_keeps_the_preview(run_log: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(path):  # type: ignore[no-untyped-def]
        raise InputError(f"{path}: broken on purpose")

    monkeypatch.setattr(review_mod, "_read", broken)
    r = Review(run_log, preview_bytes=0)
    assert r.wait(60) and r.error and "broken on purpose" in r.error
    d = json.loads(r.data())
    assert d["meta"]["complete"] is False and "broken on purpose" in d["meta"]["error"]
    assert r.window(0, 1) is None


@pytest.mark.realtime
def test_page_preview_whole_and_zoom(chrome: str, run_log: Path, held: threading.Event) -> None:
    """In Chromium: the preview's time plots, then the whole log's loops per cycle once it is
    read, then the zoom to one cycle (its samples at full resolution); no page error."""
    r = Review(run_log, preview_bytes=0)
    with ViewServer({"mode": "review"}, r, port=0) as srv, Browser(chrome) as b:
        b.open(srv.url)
        st = b.wait_for("(() => { const s = " + DOM_STATE + "; return s.status.startsWith("
                        "'preview') && s.points.some(p => p[0].startsWith('Force and') && "
                        "p[1] > 100) ? s : null; })()", timeout=30)
        assert st and st["errors"] == 0, json.dumps(b.evaluate(DOM_STATE))
        held.set()
        st = b.wait_for("(() => { const s = " + DOM_STATE + "; return s.status === "
                        "'log loaded' ? s : null; })()", timeout=60)
        assert st and "3 cycles" in st["progress"], b.evaluate(DOM_STATE)
        b.evaluate("(() => { const s = document.getElementById('cycle-select'); s.value = '1';"
                   " s.onchange(); document.getElementById('zoom-cycle').click(); })()")
        title = b.wait_for("(() => { const t = Array.from(document.querySelectorAll('canvas'))"
                           ".map(c => c.getAttribute('aria-label')).find(t => t.startsWith("
                           "'Force and') && t.includes(' s (')); return t || null; })()",
                           timeout=30)
        assert title and "samples" in title, title
        assert b.evaluate(DOM_STATE)["errors"] == 0 and not b.exceptions, b.exceptions
