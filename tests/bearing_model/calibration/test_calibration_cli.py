"""``vfs calibrate`` / ``vfs report`` through the real dispatcher: calibrated bearing file round
trip (usable by ``vfs simulate`` and load_bearing, hence the FMU and rig-sim), report files, and
one-line errors with exit status 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bearing_model import BearingSpec, load_bearing
from bearing_model.calibration.synthetic import harmonic_protocol, synthetic_rig_log
from bearing_model.cli import main

W0 = 785e3
TRUE = {"law": "mokha", "mu_max": 0.055, "mu_ratio": 0.45, "alpha": 40.0}
TRUE2 = {"law": "mokha", "mu_max": 0.085, "mu_ratio": 0.45, "alpha": 40.0}


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    d = load_bearing("table2.5-group2").to_dict()
    d["rings"][0]["friction"] = TRUE
    d["rings"][1]["friction"] = TRUE2
    p = tmp_path_factory.mktemp("cal") / "test.mcap"
    synthetic_rig_log(p, BearingSpec.from_dict(d), harmonic_protocol(0.3, 0.5, 3), weight=W0,
                      seed=7, bearing_meta=load_bearing("table2.5-group2"), friction_drift=0.0)
    return p


def test_calibrate_writes_bearing_file_and_report(tmp_path, log_path, capsys):
    out = tmp_path / "calibrated.json"
    rep = tmp_path / "rep"
    rc = main(["calibrate", str(log_path), "--bearing", "table2.5-group2", "--out", str(out),
               "--report", str(rep)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "mu_max[0]" in text and "verdict" in text
    d = json.loads(out.read_text())
    spec = BearingSpec.from_dict(d)
    assert spec.to_dict() == d  # round trip, calibration block included
    f0 = spec.rings[0].friction.to_dict()
    f1 = spec.rings[1].friction.to_dict()
    assert f0["mu_max"] == pytest.approx(0.055, rel=0.02)
    assert f1["mu_max"] == pytest.approx(0.085, rel=0.02)
    assert f0["mu_ratio"] == pytest.approx(0.45, rel=0.05)
    assert f0["alpha"] == pytest.approx(40.0, rel=0.15)
    cal = d["calibration"]
    for key in ("params", "stderr", "ci95", "correlation", "rmse_N", "error_over_peak", "nfev",
                "success", "identifiability", "verdict", "per_cycle", "source"):
        assert key in cal
    assert cal["source"]["compensation"]["compensated"] is True
    assert len(cal["per_cycle"]) == 3
    assert load_bearing(str(out)) == spec  # what the FMU's bearing_file and rig-sim use
    for f in ("loops.png", "mu_v.png", "residuals.png", "per_cycle.png", "index.html"):
        assert (rep / f).stat().st_size > 1000
    html = (rep / "index.html").read_text()
    assert "Identifiability" in html and "mu_max[0]" in html


def _without_version(src, dst):
    """``src`` rewritten as a log of a version that did not record itself (no
    ``producer_version`` in its ``vfs_rig_log`` metadata), message for message."""
    from bearing_model.io.rig_log import RigLogWriter, read_log

    raw = read_log(src)
    md = {name: dict(rec) for name, rec in raw["metadata"].items()}
    del md["vfs_rig_log"]["producer_version"]
    with open(dst, "wb") as fh:
        w = RigLogWriter(fh, library="an older writer")
        w.start(md, topics=raw["messages"])
        for topic, msgs in raw["messages"].items():
            for msg, t, pub in zip(msgs, raw["log_times"][topic], raw["publish_times"][topic],
                                   strict=True):
                w.write(topic, msg, t, pub)
        w.finish()


@pytest.mark.parametrize("old", [False, True], ids=["current", "older"])
def test_calibrate_says_which_version_wrote_the_log(tmp_path, log_path, capsys, old):
    """One line on stderr names the version that wrote the log (its metadata), or says that an
    older log does not tell; the calibration block keeps it (null for the older log)."""
    from bearing_model import about

    log = log_path
    if old:
        log = tmp_path / "older.mcap"
        _without_version(log_path, log)
    out = tmp_path / "c.json"
    assert main(["calibrate", str(log), "--out", str(out), "--law", "coulomb"]) == 0
    lines = capsys.readouterr().err.splitlines()
    want = (f"{log}: rig log written by an unknown version (no producer_version in its "
            "vfs_rig_log metadata)" if old else f"{log}: rig log written by vfs-twin "
            f"{about.__version__}")
    assert lines[0] == want, lines
    assert lines[1].startswith(f"wrote {out} ")  # before the outputs' lines, once they exist
    source = json.loads(out.read_text())["calibration"]["source"]
    assert source["log_written_by"] == (None if old else about.__version__)
    assert main(["calibrate", str(log), "--out", str(out), "--law", "coulomb", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_calibrated_file_runs_in_vfs_simulate(tmp_path, log_path):
    out = tmp_path / "c.json"
    assert main(["calibrate", str(log_path), "--out", str(out), "--law", "coulomb"]) == 0
    hist = tmp_path / "h.csv"
    t = np.linspace(0, 2, 201)
    np.savetxt(hist, np.c_[t, 0.1 * np.sin(np.pi * t), np.full(t.size, W0)], delimiter=",",
               header="t,ux,W", comments="")
    res = tmp_path / "r.csv"
    assert main(["simulate", "--bearing", str(out), "--history", str(hist), "--out",
                 str(res)]) == 0
    assert res.stat().st_size > 0


def test_per_ring_option(tmp_path, log_path):
    out = tmp_path / "p.json"
    assert main(["calibrate", str(log_path), "--out", str(out), "--per-ring"]) == 0
    cal = json.loads(out.read_text())["calibration"]
    assert cal["mode"] == "per-ring"
    assert "alpha[0]" in cal["params"] and "alpha[1]" in cal["params"]


def test_report_with_and_without_calibration(tmp_path, log_path):
    out = tmp_path / "c.json"
    assert main(["calibrate", str(log_path), "--out", str(out)]) == 0
    r1 = tmp_path / "r1"
    assert main(["report", str(log_path), "--calibration", str(out), "--out", str(r1)]) == 0
    r2 = tmp_path / "r2"
    assert main(["report", str(log_path), "--out", str(r2)]) == 0
    for r in (r1, r2):
        assert (r / "index.html").exists() and (r / "mu_v.png").exists()


@pytest.mark.parametrize(
    "args, text",
    [(["calibrate", "{missing}", "--out", "{out}"], "not found"),
     (["calibrate", "{log}", "--bearing", "no-such-preset", "--out", "{out}"], "neither"),
     (["calibrate", "{trunc}", "--out", "{out}"], "truncated"),
     (["calibrate", "{log}", "--out", "{out}", "--smooth", "-1"], "--smooth"),
     (["calibrate", "{log}", "--out", "{out}", "--bootstrap", "-3"], "--bootstrap"),
     (["report", "{notopic}", "--out", "{dir}"], "missing topic")],
)
def test_errors_are_one_line_exit_2(tmp_path, log_path, capsys, args, text):
    trunc = tmp_path / "trunc.mcap"
    data = log_path.read_bytes()
    trunc.write_bytes(data[: len(data) // 2])
    notopic = tmp_path / "notopic.mcap"
    from bearing_model.io.rig_log import SETPOINT_TOPIC, write_rig_log

    write_rig_log(notopic, {"seq": np.arange(3), "t": np.arange(3.0)}, topics=[SETPOINT_TOPIC],
                  setpoint={"seq": np.arange(3), "t": np.arange(3.0), "ux": np.zeros(3),
                            "uy": np.zeros(3), "W": np.ones(3)})
    sub = {"missing": str(tmp_path / "none.mcap"), "out": str(tmp_path / "o.json"),
           "log": str(log_path), "trunc": str(trunc), "notopic": str(notopic),
           "dir": str(tmp_path / "d")}
    rc = main([a.format(**sub) for a in args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and text in err
    assert not (tmp_path / "o.json").exists()  # no partial output


def test_calibrate_bootstrap_intervals_in_file_summary_and_report(tmp_path, log_path, capsys):
    out = tmp_path / "b.json"
    rep = tmp_path / "rep"
    assert main(["calibrate", str(log_path), "--out", str(out), "--bootstrap", "6", "--seed", "4",
                 "--report", str(rep)]) == 0
    text = capsys.readouterr().out
    assert "bootstrap: 6 parametric replicates" in text and "Jacobian only" not in text
    boot = json.loads(out.read_text())["calibration"]["bootstrap"]
    assert boot["n"] == 6 and boot["seed"] == 4 and boot["failed"] == 0
    assert boot["noise"]["rig_compensation_redone"] is True
    names = json.loads(out.read_text())["calibration"]["params"]
    assert set(boot["ci95"]) == set(names)
    assert "bootstrap 95 % CI" in (rep / "index.html").read_text()


def test_bootstrap_shows_progress_on_a_terminal_only(tmp_path, log_path):
    """--bootstrap N draws a tqdm bar of its refits on stderr when stderr is a terminal (a
    pseudo-terminal here) and nothing into a pipe or file."""
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import sys
    import termios

    cmd = [sys.executable, "-m", "bearing_model.cli", "calibrate", str(log_path), "--bootstrap",
           "3", "--out"]
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    try:
        r = subprocess.run([*cmd, str(tmp_path / "tty.json")], stdout=subprocess.DEVNULL,
                           stderr=slave, timeout=300, check=False)
        os.close(slave)
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: the other side is closed and drained
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(master)
    assert r.returncode == 0
    tty_err = b"".join(chunks).decode(errors="replace")
    assert "bootstrap refits" in tty_err and "0/3 [" in tty_err, tty_err[-500:]
    piped = subprocess.run([*cmd, str(tmp_path / "pipe.json")], capture_output=True, text=True,
                           timeout=300, check=False)
    assert piped.returncode == 0 and "bootstrap refits" not in piped.stderr, piped.stderr


def test_bootstrap_prints_the_bias_corrected_estimate_its_interval_contains(tmp_path, log_path,
                                                                            capsys):
    """The bootstrap interval is centred on the bias-corrected estimate (raw fit minus the
    refits' mean bias), so the summary, the bearing file and the report print that estimate
    beside it, labelled so, with the raw fit on its own line (issue 29 item 4)."""
    import re

    out = tmp_path / "b.json"
    assert main(["calibrate", str(log_path), "--out", str(out), "--bootstrap", "5", "--seed",
                 "2", "--report", str(tmp_path / "rep")]) == 0
    text = capsys.readouterr().out
    cal = json.loads(out.read_text())["calibration"]
    boot = cal["bootstrap"]
    for name, raw in cal["params"].items():
        est, (lo, hi) = boot["estimate"][name], boot["ci95"][name]
        assert est == pytest.approx(raw - boot["bias"][name], rel=1e-12)
        assert lo <= est <= hi
    printed = re.findall(r"bias-corrected\s+= (\S+) \+- \S+ \(95% CI (\S+) \.\. (\S+), "
                         r"bootstrap\)", text)
    assert len(printed) == len(cal["params"])
    assert all(float(lo) <= float(v) <= float(hi) for v, lo, hi in printed)
    assert "bias-corrected (bootstrap)" in (tmp_path / "rep" / "index.html").read_text()
