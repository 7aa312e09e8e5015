"""``vfs view`` (issue 15): the dashboard in a real browser (headless Chromium over the DevTools
protocol: the plots received points, the page logged no error, a screenshot saved), live during
a simulated replay and on a finished run's log; bad input, one line each. Everything on
127.0.0.1. The browser tests are marker ``realtime`` (``make test-realtime``): the live one
watches a replay in real time (its counters checked first, realtime_check.py); the review one
reads a log made on the virtual clock."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from browser import DOM_STATE, Browser
from realtime_check import assert_kept_real_time, realtime_attempts

from bearing_model import about
from bearing_model.io.rig_log import FORMAT_VERSION, read_log, write_rig_log
from rig_bridge import run_simulated
from rig_bridge.clock import VirtualClock
from rig_bridge.watch.view import ViewServer, review_data, static_file

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
VFS = [sys.executable, "-m", "bearing_model.cli"]
#: screenshots also kept here when set (docs/gallery is made this way)
SHOTS = os.environ.get("VFS_VIEW_SCREENSHOTS")


def _start(args: list[str], err: Path) -> subprocess.Popen:
    return subprocess.Popen([*VFS, *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=err.open("w"), text=True)


def _wait_line(err: Path, pattern: str, proc: subprocess.Popen, timeout: float = 60) -> str:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = re.search(pattern, err.read_text())
        if m:
            return m.group(1)
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"no {pattern!r} from {proc.args}: {err.read_text()}")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _shot(b: Browser, path: Path, name: str) -> None:
    assert b.screenshot(path) > 20_000  # a page with plots, not a blank one
    if SHOTS:
        shutil.copy(path, Path(SHOTS) / name)


def test_page_is_package_data():
    """The page's files come with the package; nothing is fetched from outside."""
    for name in ("index.html", "plot.js", "dashboard.js", "style.css"):
        text = static_file(name).decode()
        assert not re.search(r"(src|href)=[\"']?(https?:)?//", text), name
        assert "cdn" not in text.lower(), name


@pytest.mark.realtime
def test_live_dashboard_in_browser(chrome, tmp_path):
    """During a simulated eucentre-harmonic replay with --live, vfs view --live in Chromium: the
    plots receive points, progress and events show, no page error; when the run ends the page
    says the stream closed (one line) and the run completed with its whole log. What the page
    showed is asserted once the run's own counters say it kept real time (realtime_check.py)."""
    def once(i: int) -> dict:
        d = tmp_path / f"run{i}"
        d.mkdir()
        seen: dict = {"dir": d, "log": d / "live.mcap", "rerr": d / "replay.err", "rc": None}
        verr = d / "view.err"
        rep = _start(["replay", "--simulated", "--protocol", "eucentre-harmonic", "--bearing",
                      "table2.5-group1-proto1", "--log", str(seen["log"]), "--live",
                      "--live-port", "0", "--live-linger", "2", "--summary-json",
                      str(d / "summary.json")], seen["rerr"])
        view = None
        try:
            url = _wait_line(seen["rerr"], r"live: (ws://\S+)", rep)
            view = _start(["view", "--live", url, "--port", "0"], verr)
            page = _wait_line(verr, r"vfs view: (http://\S+)", view)
            with Browser(chrome) as b:
                b.open(page)
                seen["first"] = b.wait_for(
                    f"(() => {{ const s = {DOM_STATE}; return s.points.every("
                    "p => p[1] > 100) && s.events > 0 ? s : null; })()", timeout=60)
                seen["live"] = b.evaluate(DOM_STATE)
                # the screenshot in the second cycle (more of the loop to see)
                seen["cycle2"] = b.wait_for(
                    "/cycle [23]\\/3/.test(document.getElementById('progress-text')"
                    ".textContent)", timeout=30)
                _shot(b, d / "live.png", "view_live.png")
                seen["rc"] = rep.wait(60)
                seen["end"] = b.wait_for(
                    "document.getElementById('status').textContent.includes("
                    "'stream closed') ? document.getElementById('status')"
                    ".textContent : null", timeout=20)
                seen["after"] = b.evaluate(DOM_STATE)
                seen["exceptions"] = list(b.exceptions)
        finally:
            _stop(rep)
            if view is not None:
                _stop(view)
        p = d / "summary.json"
        seen["summary"] = json.loads(p.read_text()) if p.exists() else None
        return seen

    seen = realtime_attempts(once, lambda x: assert_kept_real_time(x["summary"]),
                             "live dashboard")
    st = seen["first"]
    assert st, seen["live"]
    st = seen["live"]
    print("\nlive page:", st)
    assert st["errors"] == 0, st["error_text"]
    assert "connected" in st["status"]
    assert re.search(r"cycle \d/3", st["progress"]), st["progress"]
    assert len(st["points"]) == 5
    assert seen["cycle2"]
    end = seen["end"]
    assert end and "the run ended" in end, end
    assert "ended: completed" in seen["after"]["progress"]
    assert seen["after"]["errors"] == 0
    assert not seen["exceptions"], seen["exceptions"]
    assert seen["rc"] == 0, seen["rerr"].read_text()
    s = seen["summary"]
    out = read_log(seen["log"])  # every measurement received is in the log (decimated stream)
    assert out["complete"] and len(out["messages"]["/rig/measurement"]) == s["n_measurements"]
    assert s["n_setpoints"] == 15080 and s["end_reason"] == "completed"


@pytest.mark.realtime
def test_review_dashboard_in_browser(chrome, tmp_path):
    """vfs view run.mcap in Chromium: loops per cycle, one cycle against the twin, the twin's
    error per cycle, time series, friction, events; no page error."""
    log = tmp_path / "run.mcap"
    run_simulated("eucentre-harmonic", log=log, clock=VirtualClock(),
                  sim_options={"friction_drift": 0.2})  # later cycles differ from the first
    err = tmp_path / "view.err"
    view = _start(["view", str(log), "--port", "0"], err)
    try:
        page = _wait_line(err, r"vfs view: (http://\S+)", view)
        with Browser(chrome) as b:
            b.open(page)
            st = b.wait_for(f"(() => {{ const s = {DOM_STATE}; return s.points.length === 6 && "
                            "s.points.every(p => p[1] > 2) ? s : null; })()", timeout=30)
            assert st, b.evaluate(DOM_STATE)
            print("\nreview page:", st)
            assert st["errors"] == 0, st["error_text"]
            assert st["events"] >= 3
            assert "3 cycles" in st["progress"] and "twin RMS error" in st["progress"]
            pts = dict(st["points"])
            assert pts["Twin error per cycle"] == 6  # 3 cycles, line and points
            # another cycle picked: the plot of one cycle redraws
            b.evaluate("(() => { const s = document.getElementById('cycle-select');"
                       " s.value = '2'; s.onchange(); })()")
            title = b.wait_for("(() => { const t = document.querySelectorAll('canvas')[1]"
                               ".getAttribute('aria-label'); return t.startsWith('Cycle 3')"
                               " ? t : null; })()", timeout=10)
            assert title and "RMS error" in title, title
            _shot(b, tmp_path / "review.png", "view_review.png")
            assert b.evaluate(DOM_STATE)["errors"] == 0 and not b.exceptions, b.exceptions
    finally:
        _stop(view)


def test_review_data_per_cycle(tmp_path):
    log = tmp_path / "smoke.mcap"
    s = run_simulated("smoke", log=log, clock=VirtualClock())
    d = review_data(log)
    assert d["meta"]["n"] == s["n_measurements"] and not d["meta"]["truncated"]
    assert [c["cycle"] for c in d["cycles"]] == [1]
    assert 0 < d["cycles"][0]["rms_over_peak"] < 0.1
    assert d["meta"]["end_reason"] == "completed"
    assert d["meta"]["written_by"] == f"rig log written by vfs-twin {about.__version__}"
    assert len(d["time"]["t"]) <= 4000 and d["events"]
    json.dumps(d, allow_nan=False)


def test_review_of_a_killed_runs_log(tmp_path):
    """A log without its footer (the recorder killed): shown up to its last complete chunk."""
    full, cut = tmp_path / "full.mcap", tmp_path / "cut.mcap"
    s = run_simulated("smoke", log=full, clock=VirtualClock())
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    d = review_data(cut)
    assert d["meta"]["truncated"] and 0 < d["meta"]["n"] < s["n_measurements"]
    assert "recorder killed" in d["meta"]["end_reason"]


@pytest.mark.parametrize("old", [False, True], ids=["current", "older"])
def test_view_says_which_version_wrote_the_log(tmp_path, old):
    """`vfs view LOG`: the line after the page's address names the version that wrote the log,
    or says that an older log (no producer_version) does not tell."""
    import numpy as np

    n = 300
    t = np.arange(n) / 100.0
    ux = 0.1 * np.sin(np.pi * t)
    z = np.zeros(n)
    meas = {"seq": np.arange(n), "t": t, "ux": ux, "uy": z, "vx": 0.1 * np.pi * np.cos(np.pi * t),
            "vy": z, "W": np.full(n, 7.85e5), "Fx": 0.05 * 7.85e5 * np.sign(ux), "Fy": z}
    log = tmp_path / "run.mcap"
    # an older log's vfs_rig_log record: as this one's, without producer_version
    md = {"vfs_rig_log": {"format_version": FORMAT_VERSION, "producer": "an older writer"}}
    write_rig_log(log, meas, metadata=md if old else None)
    r = subprocess.run([*VFS, "view", str(log), "--port", "0", "--serve-for", "0"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert re.fullmatch(rf"vfs view: http://\S+ \(review of {re.escape(str(log))}; Ctrl-C to"
                        r" stop\)", lines[0]), lines
    want = (f"vfs view: {log}: rig log written by an unknown version (no producer_version in "
            "its vfs_rig_log metadata)" if old else
            f"vfs view: {log}: rig log written by vfs-twin {about.__version__}")
    assert lines[1:] == [want]
    quiet = subprocess.run([*VFS, "view", str(log), "--port", "0", "--serve-for", "0", "--quiet"],
                           capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr


# -- bad input: one clear line each --------------------------------------------------------------
def _not_a_rig_log(path: Path) -> None:
    from mcap.writer import Writer

    with path.open("wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/camera/image", "json", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"{}")
        w.finish()


@pytest.mark.parametrize("case", ["other_mcap", "text", "missing", "no_measurement_field",
                                  "http_url", "nothing", "both"])
def test_view_bad_input_one_line(tmp_path, case):
    p = tmp_path / "in.mcap"
    if case == "other_mcap":
        _not_a_rig_log(p)
        args, want = [str(p)], "missing topic '/rig/measurement'"
    elif case == "text":
        p.write_text("seq,t,ux\n0,0,0\n")
        args, want = [str(p)], "not"
    elif case == "missing":
        args, want = [str(tmp_path / "nope.mcap")], "not found"
    elif case == "no_measurement_field":
        import numpy as np

        write_rig_log(p, {"seq": np.arange(3), "t": np.arange(3) * 1e-3})
        args, want = [str(p)], "lack field"
    elif case == "http_url":
        args, want = ["--live", "http://127.0.0.1:8765"], "WebSocket URL"
    elif case == "nothing":
        args, want = [], "one of them"
    else:
        _not_a_rig_log(p)
        args, want = [str(p), "--live", "ws://127.0.0.1:8765"], "one of them"
    before = p.read_bytes() if p.exists() else None
    r = subprocess.run([*VFS, "view", *args, "--port", "0", "--serve-for", "0"],
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert want in lines[0] and "Traceback" not in r.stderr and r.stdout == ""
    assert (p.read_bytes() if p.exists() else None) == before  # the input untouched


def test_view_port_in_use_one_line(tmp_path):
    with ViewServer({"mode": "live", "ws": "ws://127.0.0.1:1"}, port=0) as srv:
        r = subprocess.run([*VFS, "view", "--live", "ws://127.0.0.1:8765", "--port",
                            str(srv.port), "--serve-for", "0"], capture_output=True, text=True,
                           timeout=60, cwd=ROOT)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "cannot serve on" in lines[0] and "--port" in lines[0], r.stderr


def test_view_live_nothing_there_yet(tmp_path):
    """--live to a URL nobody serves: one line saying so; the page keeps retrying."""
    r = subprocess.run([*VFS, "view", "--live", "ws://127.0.0.1:9", "--port", "0",
                        "--serve-for", "0.2"], capture_output=True, text=True, timeout=60,
                       cwd=ROOT)
    assert r.returncode == 0
    assert "nothing serves ws://127.0.0.1:9 yet" in r.stderr


def test_review_plots_the_mobilised_friction(tmp_path):
    """vfs view's friction panel (issue 29 item 5): the measured friction along the motion with
    the surface's restoring force removed, sign(vx) (Fx - W ux / R) / W with the log's bearing
    R, and the twin's own mu. On a smoke run with a Coulomb specimen and no rig effects the
    measured one sits at the specimen's mu while sliding (Fx / W alone would not: it carries
    W ux / R), and the twin's equals its prediction's mu (the ideal rig: no rig effects)."""
    import numpy as np

    from bearing_model import load_bearing
    from bearing_model.io.rig_log import read_rig_log
    from rig_bridge.watch.view.review import mobilised_friction

    d = load_bearing("table2.5-group1-proto1").to_dict()
    for ring in d["rings"]:
        ring["friction"] = {"law": "coulomb", "mu": 0.06}
    spec = tmp_path / "coulomb.json"
    spec.write_text(json.dumps(d))
    log = tmp_path / "smoke.mcap"
    run_simulated("smoke", str(spec), rig="ideal", log=log, clock=VirtualClock())
    rl = read_rig_log(log, check_units=False)
    mu, mu_twin, R = mobilised_friction(rl)
    assert R == d["radius_of_curvature"]
    sliding = np.abs(rl.vx) > 0.01
    assert sliding.sum() > 100
    assert np.median(mu[sliding]) == pytest.approx(0.06, rel=0.05)
    apparent = np.sign(rl.vx) * rl.Fx / rl.W
    assert np.max(np.abs(apparent[sliding] - 0.06)) > 0.01  # the restoring force shows
    assert np.array_equal(mu_twin, rl.prediction["mu"], equal_nan=True)
    data = review_data(log)
    assert data["meta"]["R_m"] == R
    shown = np.array([np.nan if v is None else v for v in data["time"]["mu"]])
    assert shown.size == rl.n  # a smoke run is under MAX_POINTS: every sample
    assert np.allclose(shown, mu, rtol=1e-5, atol=1e-9, equal_nan=True)
