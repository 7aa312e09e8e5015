"""Never destroy data (issue 18): an output that is an input (same path however spelled, a
symlink, a hard link) or another output, or that is not a regular file (a pipe, a directory,
below a file), is refused before anything is computed; a command that fails leaves no output
at all (analyze with a summary that cannot be written leaves no CSV, an existing result keeps
its content); temporary files go on SIGTERM; the umask is honoured; an unwritable output is
reported under the user's path; a closed stdout ends quietly."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fuzzlib import ROOT, check, listing, run, workdir

HYBRID = ["hybrid"]
#: (command argv with IN and OUT placeholders, input slot files, output option)
ATTACKS = {
    "simulate --out=history": (["simulate", "--bearing", "bearing.json", "--history", "IN",
                                "--vertical-load", "1e6", "--out", "OUT"], "history.csv"),
    "simulate --out=bearing": (["simulate", "--bearing", "IN", "--history", "history.csv",
                                "--vertical-load", "1e6", "--out", "OUT"], "bearing.json"),
    "analyze --out=ground motion": (["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                                     "--ground-motion", "IN", "--out", "OUT"], "gm.csv"),
    "analyze --summary=ground motion": (["analyze", "--bearing", "bearing.json", "--weight",
                                         "1e6", "--ground-motion", "IN", "--out", "o.csv",
                                         "--summary", "OUT"], "gm.csv"),
    "analyze --summary=--out": (["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                                 "--ground-motion", "gm.csv", "--out", "IN", "--summary",
                                 "OUT"], "o.csv"),
    "analyze --out=structure": (["analyze", "--bearing", "bearing.json", "--structure", "IN",
                                 "--ground-motion", "gm.csv", "--out", "OUT"],
                                "structure.json"),
    "design --out=bearing": (["design", "simplified", "--bearing", "IN", "--sds", "1",
                              "--sd1", "0.6", "--out", "OUT"], "bearing.json"),
    "design --out=record": (["design", "fps", "--period", "3", "--alpha", "2", "--record", "IN",
                             "--out", "OUT"], "gm.csv"),
    "design --out=spectrum": (["design", "simplified", "--bearing", "bearing.json",
                               "--spectrum-csv", "IN", "--out", "OUT"], "spectrum.csv"),
    "calibrate --out=log": (["calibrate", "IN", "--out", "OUT"], "rig-log.mcap"),
    "calibrate --out=bearing": (["calibrate", "rig-log.mcap", "--bearing", "IN", "--out",
                                 "OUT"], "bearing.json"),
    "study run --summary=study": (["study", "run", "IN", "--summary", "OUT", "--no-progress"],
                                  "small.json"),
    # issue 28: vfs cosim --opensees against its model file, record and other output
    "cosim --out=model": (["cosim", "--opensees", "IN", "--bearing", "bearing.json",
                           "--ground-motion", "gm.csv", "--out", "OUT"], "model.py"),
    "cosim --out=ground motion": (["cosim", "--opensees", "model.py", "--bearing",
                                   "bearing.json", "--ground-motion", "IN", "--out", "OUT"],
                                  "gm.csv"),
    "cosim --plot=--out": (["cosim", "--opensees", "model.py", "--bearing", "bearing.json",
                            "--ground-motion", "gm.csv", "--out", "IN", "--plot", "OUT"],
                           "o.csv"),
    # issue 33: vfs hybrid's --summary-json and --log against its inputs and each other
    "hybrid --summary-json=structure": (HYBRID + ["--structure", "IN", "--ground-motion",
                                                  "gm.csv", "--bearing", "bearing.json",
                                                  "--rehearse", "--summary-json", "OUT"],
                                        "structure.json"),
    "hybrid --summary-json=bearing": (HYBRID + ["--structure", "structure.json",
                                                "--ground-motion", "gm.csv", "--bearing", "IN",
                                                "--rehearse", "--summary-json", "OUT"],
                                      "bearing.json"),
    "hybrid --summary-json=ground motion": (HYBRID + ["--structure", "structure.json",
                                                      "--ground-motion", "IN", "--bearing",
                                                      "bearing.json", "--rehearse",
                                                      "--summary-json", "OUT"], "gm.csv"),
    "hybrid --log=ground motion": (HYBRID + ["--structure", "structure.json",
                                             "--ground-motion", "IN", "--bearing",
                                             "bearing.json", "--log", "OUT"], "gm.csv"),
    "hybrid --summary-json=--log": (HYBRID + ["--structure", "structure.json",
                                              "--ground-motion", "gm.csv", "--bearing",
                                              "bearing.json", "--log", "IN", "--summary-json",
                                              "OUT"], "o.csv"),
}


def _setup(w: Path) -> None:
    import shutil

    shutil.copy(ROOT / "examples" / "data" / "rig-log.mcap", w / "rig-log.mcap")
    shutil.copy(ROOT / "studies" / "small.json", w / "small.json")
    shutil.copy(ROOT / "examples" / "opensees" / "frame_3story.py", w / "model.py")
    (w / "o.csv").write_text("an earlier result\n")


def _spell(w: Path, name: str, how: str) -> str:
    """Another name of the file ``name`` in ``w``: the same path spelled otherwise, a symlink
    or a hard link to it."""
    if how == "same":
        return name
    if how == "dot":
        return f"./{name}"
    if how == "absolute":
        return str(w / name)
    if how == "dotdot":
        (w / "sub").mkdir(exist_ok=True)
        return f"sub/../{name}"
    if how == "symlink":
        os.symlink(name, w / f"link-{name}")
        return f"link-{name}"
    if how == "hardlink":
        os.link(w / name, w / f"hard-{name}")
        return f"hard-{name}"
    raise ValueError(how)


SPELLINGS = ["same", "dot", "absolute", "dotdot", "symlink", "hardlink"]


@pytest.mark.parametrize("how", SPELLINGS)
@pytest.mark.parametrize("attack", sorted(ATTACKS))
def test_output_that_is_an_input_is_refused(attack, how):
    """Every command, every input that an output names, every spelling of it."""
    argv, name = ATTACKS[attack]
    with workdir() as w:
        _setup(w)
        other = _spell(w, name, how)
        argv = [name if a == "IN" else other if a == "OUT" else a for a in argv]
        files = [w / f for f in ("bearing.json", "history.csv", "gm.csv", "structure.json",
                                 "spectrum.csv", "rig-log.mcap", "small.json", "o.csv",
                                 "model.py")]
        check("outputs: input or output named twice", argv, w, files, [w / "o.csv"])


@pytest.mark.parametrize("what", ["pipe", "directory", "below a file", "dangling dir",
                                  "symlink loop", "dangling link"])
def test_output_that_is_not_a_regular_file_is_never_replaced(what):
    with workdir() as w:
        if what == "symlink loop":  # issue 33: written through before
            os.symlink("target2", w / "target")
            os.symlink("target", w / "target2")
            out = "target"
        elif what == "dangling link":
            os.symlink("nowhere.csv", w / "target")
            out = "target"
        elif what == "pipe":
            os.mkfifo(w / "target")
            out = "target"
        elif what == "directory":
            (w / "target").mkdir()
            (w / "target" / "keep").write_text("x")
            out = "target"
        elif what == "below a file":
            (w / "target").write_text("x")
            out = "target/o.csv"
        else:
            os.symlink("target", w / "link")
            os.mkfifo(w / "target")
            out = "link"
        for argv in (["simulate", "--bearing", "bearing.json", "--history", "history.csv",
                      "--vertical-load", "1e6", "--out", out],
                     ["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                      "--ground-motion", "gm.csv", "--out", "o.csv", "--summary", out],
                     ["design", "fps", "--period", "3", "--alpha", "2",
                      "--design-displacement", "0.3", "--out", out]):
            kind_before = os.lstat(w / "target").st_mode
            check("outputs: not a regular file", argv, w, [w / "history.csv", w / "gm.csv"],
                  [w / "o.csv"])
            assert os.lstat(w / "target").st_mode == kind_before


def test_report_directory_would_overwrite_an_input():
    with workdir() as w:
        _setup(w)
        (w / "rep").mkdir()
        (w / "rep" / "calibrated.json").write_bytes((w / "bearing.json").read_bytes())
        ins = [w / "rig-log.mcap", w / "rep" / "calibrated.json"]
        check("outputs: report directory", ["report", "rig-log.mcap", "--calibration",
                                            "rep/calibrated.json", "--out", "rep"], w, ins)
        check("outputs: report directory", ["calibrate", "rig-log.mcap", "--bearing",
                                            "rep/calibrated.json", "--out", "c.json",
                                            "--report", "rep"], w, ins, [w / "c.json"])
        check("outputs: report directory", ["calibrate", "rig-log.mcap", "--out",
                                            "rep2/calibrated.json", "--report", "rep2"], w,
              ins, [w / "rep2"])
        check("outputs: report directory", ["report", "rig-log.mcap", "--out",
                                            "rig-log.mcap"], w, ins)


def test_failed_command_leaves_no_output_and_keeps_old_results(monkeypatch):
    """analyze whose --summary cannot be renamed into place: the CSV is not written either,
    the earlier CSV keeps its content, no temporary file remains, the error names the user's
    path (not the temporary one)."""
    import bearing_model.io.files as files

    real = os.replace

    def failing(src, dst, *a, **k):
        if str(dst).endswith("s.json"):
            raise PermissionError(13, "Permission denied", src)
        return real(src, dst, *a, **k)

    monkeypatch.setattr(files.os, "replace", failing)
    with workdir() as w:
        _setup(w)
        before = listing(w)
        rc, _out, err = run(["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                             "--ground-motion", "gm.csv", "--out", "o.csv", "--summary",
                             "new/s.json"], cwd=w)
        assert rc == 2 and len(err.strip().splitlines()) == 1, err
        assert "new/s.json" in err and ".tmp" not in err, err
        assert (w / "o.csv").read_text() == "an earlier result\n"
        assert listing(w) == before  # no temporary file, no directory 'new'


def test_outputs_honour_the_umask():
    with workdir() as w:
        old = os.umask(0o027)
        try:
            rc, _, err = run(["analyze", "--bearing", "bearing.json", "--weight", "1e6",
                              "--ground-motion", "gm.csv", "--out", "a.csv", "--summary",
                              "s.json"], cwd=w)
        finally:
            os.umask(old)
        assert rc == 0, err
        for f in ("a.csv", "s.json"):
            assert stat.S_IMODE((w / f).stat().st_mode) == 0o640


SIGTERM_SNIPPET = r"""
import os, signal, sys, time
from bearing_model.io import all_or_nothing, atomic_write
d = sys.argv[1]
mode = sys.argv[2]
if mode == "single":
    with atomic_write(os.path.join(d, "big.csv")) as fh:
        fh.write("x" * 10_000_000)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(10)
else:
    with all_or_nothing():
        with atomic_write(os.path.join(d, "a.csv")) as fh:
            fh.write("a" * 1000)
        with atomic_write(os.path.join(d, "sub", "b.csv")) as fh:
            fh.write("b" * 10_000_000)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(10)
print("not reached")
"""


@pytest.mark.parametrize("mode", ["single", "all-or-nothing"])
def test_sigterm_during_a_write_leaves_nothing(tmp_path, mode):
    r = subprocess.run([sys.executable, "-c", SIGTERM_SNIPPET, str(tmp_path), mode],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 128 + signal.SIGTERM, r.stderr
    assert "not reached" not in r.stdout and "Traceback" not in r.stderr
    assert list(tmp_path.rglob("*")) == []


def test_sigterm_during_vfs_simulate_leaves_nothing(tmp_path):
    """A real command killed while it writes (the temporary file seen): status 143, no
    temporary file, no output."""
    import numpy as np

    n = 400_000
    t = np.arange(n) * 1e-3
    ux = 0.1 * np.sin(t)
    (tmp_path / "h.csv").write_text("t,ux\n" + "\n".join(f"{a:.6f},{b:.6f}" for a, b in
                                                         zip(t, ux, strict=True)) + "\n")
    p = subprocess.Popen([sys.executable, "-m", "bearing_model.cli", "simulate", "--bearing",
                          "table2.5-group2", "--history", "h.csv", "--vertical-load", "1e6",
                          "--out", "o.csv"], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    seen = False
    deadline = time.monotonic() + 120
    while p.poll() is None and time.monotonic() < deadline:
        if list(tmp_path.glob(".o.csv.*")):
            seen = True
            p.send_signal(signal.SIGTERM)
            break
        time.sleep(0.005)
    _out, err = p.communicate(timeout=60)
    if not seen:
        pytest.skip("the command finished before its temporary file was seen (fast machine)")
    assert p.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err
    assert sorted(f.name for f in tmp_path.iterdir()) == ["h.csv"]


def test_broken_pipe_ends_quietly():
    p = subprocess.Popen([sys.executable, "-m", "bearing_model.cli", "presets", "--show",
                          "table2.5-group2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None
    p.stdout.close()  # the reader is gone before the command writes (as `| head` that ended)
    _, err = p.communicate(timeout=120)
    assert err.decode() == "" and p.returncode == 141, err
