"""Outputs and signals (issue 33, item 3): SIGINT or SIGTERM at any moment of a command that
writes leaves no temporary file and every existing output byte for byte (or, once the commit has
completed, every output new), with exit status 130 or 143, never 0. The commit of
:func:`~bearing_model.io.all_or_nothing` holds the signals back while it renames and undoes the
renames when one arrived."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bearing_model.io import all_or_nothing, atomic_write
from bearing_model.io import files as files_mod
from bearing_model.io.files import Terminated, cleanup_on_signals

ROOT = Path(__file__).resolve().parents[3]
RECORD = ROOT / "data" / "ground_motions" / "maule2010_papudo_L_bp0.1-25Hz.csv"
#: a 3-story building on the bearings: 40 k steps and a 10 MB table (about 1 s of work)
STRUCTURE = ROOT / "examples" / "structure_3story_hybrid.json"


def _two_outputs(d: Path) -> dict[Path, bytes]:
    old = {d / "out.csv": b"old table\n", d / "sum.json": b'{"old": true}\n'}
    for p, b in old.items():
        p.write_bytes(b)
    return old


def _contents(d: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in sorted(d.iterdir())}


def _write_both(d: Path) -> None:
    with all_or_nothing():
        with atomic_write(d / "out.csv") as fh:
            fh.write("new table\n")
        with atomic_write(d / "sum.json") as fh:
            fh.write('{"new": true}\n')


@pytest.mark.parametrize("signum, exc", [(signal.SIGINT, KeyboardInterrupt),
                                         (signal.SIGTERM, Terminated)])
def test_a_signal_during_the_renames_undoes_them(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 signum: int, exc: type) -> None:
    """The signal arrives (from the OS) just after the first rename: held back, the renames are
    undone, then it is delivered."""
    old = _two_outputs(tmp_path)
    real = os.replace
    calls = []

    def replace_then_signal(a: str, b: str) -> None:
        real(a, b)
        calls.append(b)
        if len(calls) == 1:
            os.kill(os.getpid(), signum)

    monkeypatch.setattr(files_mod.os, "replace", replace_then_signal)
    with pytest.raises(exc), cleanup_on_signals():
        _write_both(tmp_path)
    assert len(calls) >= 2  # both were renamed before the undo
    assert _contents(tmp_path) == old


def test_an_interrupt_raised_inside_the_renames_undoes_them(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A KeyboardInterrupt already due when the commit began (raised by Python inside it)."""
    old = _two_outputs(tmp_path)
    real = os.replace
    calls = []

    def replace_then_raise(a: str, b: str) -> None:
        real(a, b)
        calls.append(b)
        if len(calls) == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(files_mod.os, "replace", replace_then_raise)
    with pytest.raises(KeyboardInterrupt):
        _write_both(tmp_path)
    assert _contents(tmp_path) == old


def test_without_a_signal_both_are_new(tmp_path: Path) -> None:
    _two_outputs(tmp_path)
    _write_both(tmp_path)
    assert _contents(tmp_path) == {tmp_path / "out.csv": b"new table\n",
                                   tmp_path / "sum.json": b'{"new": true}\n'}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_vfs_analyze_killed_at_any_moment(tmp_path: Path, signum: int) -> None:
    """`vfs analyze` over existing outputs, signalled at moments spread over its run: status
    128 + signal and the outputs as they were, or (the run was over) status 0 and both new;
    never a temporary file."""
    from bearing_model.analysis.structure import load_structure

    old = _two_outputs(tmp_path)
    weight = load_structure(STRUCTURE).total_weight
    cmd = [sys.executable, "-m", "bearing_model.cli", "analyze", "--bearing", "table2.5-group2",
           "--weight", repr(weight), "--structure", str(STRUCTURE), "--tail", "60",
           "--ground-motion", str(RECORD), "--out", "out.csv", "--summary", "sum.json",
           "--quiet", "--no-progress"]
    # the shorter of two runs: the first may compile bytecode (a fresh clone) or meet a load
    # spike of the other test workers, and delays spread over it would fall after the run
    runs = []
    for _ in range(2):
        t0 = time.monotonic()
        subprocess.run(cmd, cwd=tmp_path, check=True, capture_output=True, timeout=300)
        runs.append(time.monotonic() - t0)
    full = min(runs)
    t0 = time.monotonic()
    subprocess.run([*cmd[:3], "--help"], check=True, capture_output=True, timeout=300)
    start = time.monotonic() - t0  # the interpreter and the imports
    _two_outputs(tmp_path)
    outcomes = []
    for k in range(8):
        # from the end of the start-up through computing and writing
        delay = start + (full - start) * k / 8
        p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
        time.sleep(delay)
        p.send_signal(signum)
        _, err = p.communicate(timeout=300)
        names = sorted(f.name for f in tmp_path.iterdir())
        assert names == ["out.csv", "sum.json"], (delay, names, err)
        assert "Traceback" not in err, err
        new = [tmp_path.joinpath(n).read_bytes() != old[tmp_path / n] for n in names]
        if p.returncode == 0:
            assert all(new)
        else:
            # the signal ends the command: its status, and the outputs all as they were or
            # (it came after the commit) all new, never some of each
            assert p.returncode in (128 + signum, -signum), (p.returncode, err)
            assert not any(new) or all(new), (delay, err)
        outcomes.append((p.returncode, all(new)))
        _two_outputs(tmp_path)
    # the signals did land during runs, and before the commit
    assert (128 + signum, False) in outcomes, outcomes


def test_a_signal_during_start_up_touches_nothing(tmp_path: Path) -> None:
    """Before the command runs (the interpreter importing numpy...), the signal ends the
    process as Python's default does: no output is touched."""
    old = _two_outputs(tmp_path)
    p = subprocess.Popen([sys.executable, "-m", "bearing_model.cli", "analyze", "--bearing",
                          "table2.5-group2", "--weight", "7.85e5", "--ground-motion",
                          str(RECORD), "--out", "out.csv", "--summary", "sum.json"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=300)
    assert p.returncode != 0
    assert _contents(tmp_path) == old
