"""Outputs and signals (issue 33, item 3): SIGINT or SIGTERM at any moment of a command that
writes leaves no temporary file and every existing output byte for byte (or, once the commit has
completed, every output new), with exit status 130 or 143, never 0. The commit of
:func:`~bearing_model.io.all_or_nothing` holds the signals back while it renames and undoes the
renames when one arrived.

The tests that signal a ``vfs`` process place the signal by what the process has done, not by
the clock: the kernel's record of its signal handlers (``/proc/PID/status``, ``SigCgt``) says
when ``vfs`` has installed its SIGTERM handler (the command has begun: :func:`_wait_ready`) and
when it has restored it (the command is over); the process is stopped (SIGSTOP) while the test
looks at it and signals it, so what it saw is what the signal meets, on a loaded machine too.
Linux only (``/proc``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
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


@pytest.mark.parametrize("staged", [True, False], ids=["all-or-nothing", "alone"])
@pytest.mark.parametrize("signum, exc", [(signal.SIGINT, KeyboardInterrupt),
                                         (signal.SIGTERM, Terminated)])
def test_a_signal_as_the_temporary_file_is_created_leaves_none(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, signum: int, exc: type,
        staged: bool) -> None:
    """The signal arrives just after mkstemp's open, before the file is on the record of
    temporaries (a fresh clone's CI once left ``.o.csv.*.tmp`` of an interrupted ``vfs
    simulate``): held back until the file is known, then delivered, and the file removed."""
    old = _two_outputs(tmp_path)
    real = files_mod.tempfile.mkstemp
    made: list[str] = []

    def mkstemp_then_signal(*a: object, **k: object) -> tuple[int, str]:
        fd, name = real(*a, **k)  # type: ignore[call-overload]
        made.append(name)
        os.kill(os.getpid(), signum)
        time.sleep(0.01)  # a handler that raised would raise here
        return fd, name

    monkeypatch.setattr(files_mod.tempfile, "mkstemp", mkstemp_then_signal)
    with pytest.raises(exc), cleanup_on_signals():
        if staged:
            _write_both(tmp_path)
        else:
            with atomic_write(tmp_path / "out.csv") as fh:
                fh.write("new table\n")
    assert made and not os.path.exists(made[0])
    assert _contents(tmp_path) == old
    assert files_mod._LIVE == set()


def test_without_a_signal_both_are_new(tmp_path: Path) -> None:
    _two_outputs(tmp_path)
    _write_both(tmp_path)
    assert _contents(tmp_path) == {tmp_path / "out.csv": b"new table\n",
                                   tmp_path / "sum.json": b'{"new": true}\n'}


def test_a_swallowed_interrupt_still_stops_the_commit(tmp_path: Path) -> None:
    """SIGINT inside a command whose KeyboardInterrupt a library swallows (a bare ``except:``,
    a C extension's ``PyErr_Clear``): the commit does not happen, the outputs stay as they were,
    and the interrupt is raised again at the commit."""
    old = _two_outputs(tmp_path)
    with pytest.raises(KeyboardInterrupt), cleanup_on_signals():
        with all_or_nothing():
            with atomic_write(tmp_path / "out.csv") as fh:
                fh.write("new table\n")
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)  # the handler runs at the next bytecode
            except BaseException:  # noqa: BLE001 - what the library does
                pass
            with atomic_write(tmp_path / "sum.json") as fh:
                fh.write('{"new": true}\n')
    assert _contents(tmp_path) == old


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_vfs_ends_by_a_swallowed_signal(monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str], signum: int,
                                        status: int) -> None:
    """A command that went on after its signal's exception was swallowed: ``vfs`` still ends
    with 128 + the signal and says so on one line, never 0."""
    from bearing_model.cli import schema
    from bearing_model.cli.main import main

    def swallowing(_args: object) -> int:
        try:
            os.kill(os.getpid(), signum)
            time.sleep(0.01)
        except BaseException:  # noqa: BLE001 - what the library does
            pass
        return 0

    monkeypatch.setattr(schema, "run", swallowing)
    assert main(["schema"]) == status
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("interrupted" in err or "terminated" in err), err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_vfs_ends_by_a_signal_that_came_back_as_another_error(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], signum: int,
        status: int) -> None:
    """The signal's exception raised in a class's ``__set_name__`` (a dataclass field while a
    module is imported: what the installed tier's `vfs analyze` met) comes out of the class
    statement as a RuntimeError; ``vfs`` still ends with 128 + the signal, one line, no
    traceback."""
    from bearing_model.cli import schema
    from bearing_model.cli.main import main

    class Field:
        def __set_name__(self, owner: type, name: str) -> None:
            os.kill(os.getpid(), signum)
            time.sleep(0.01)  # the handler runs here, inside __set_name__

    def importing(_args: object) -> int:
        type("Made", (), {"field": Field()})  # RuntimeError: Error calling __set_name__ ...
        return 0

    monkeypatch.setattr(schema, "run", importing)
    assert main(["schema"]) == status
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert ("interrupted" if signum == signal.SIGINT else "terminated") in err, err


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")  # not printed
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_in_a_weakref_callback_still_ends_the_command(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], signum: int,
        status: int) -> None:
    """The signal's exception raised in a weakref callback (the import system's module-lock
    cleanup, as the installed tier's `vfs analyze` met it), where Python can only print and
    drop it: not printed, and ``vfs`` ends with 128 + the signal; the hook is restored."""
    import weakref

    from bearing_model.cli import schema
    from bearing_model.cli.main import main

    class Obj:
        pass

    def dropping(_args: object) -> int:
        def cb(_ref: object) -> None:
            os.kill(os.getpid(), signum)
            time.sleep(0.01)  # the handler runs here, inside the callback

        x = Obj()
        r = weakref.ref(x, cb)
        del x  # the callback runs now; its exception is "ignored"
        assert r() is None
        return 0

    hook = sys.unraisablehook
    monkeypatch.setattr(schema, "run", dropping)
    assert main(["schema"]) == status
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Exception ignored" not in err, err
    assert sys.unraisablehook is hook


PROC = Path("/proc/self/status").exists()
needs_proc = pytest.mark.skipif(not PROC, reason="needs /proc (Linux): the signal handlers of "
                                "a process and its state")


def _sigint_default() -> None:
    """In the child before its exec: SIGINT's default action, which the interpreter then turns
    into KeyboardInterrupt. A process started in the background by a non-interactive shell
    (``make test &``, a CI runner) inherits an ignored SIGINT, and Python leaves an ignored
    SIGINT ignored, as it should: the tests here are about a SIGINT that is delivered."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _caught(pid: int) -> set[int]:
    """The signals ``pid`` has a handler for (``SigCgt`` of ``/proc/PID/status``)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            mask = int(line.split()[1], 16)
            return {n for n in range(1, 65) if mask >> (n - 1) & 1}
    raise AssertionError(f"/proc/{pid}/status has no SigCgt line")


def _state(pid: int) -> str:
    """The one-letter state of ``pid`` (``/proc/PID/stat``: R, S, T stopped, Z exited...)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    return stat[stat.rindex(")") + 2]


#: how long a step of these tests may take at most before the test gives up [s]: a bound
#: against a hang, far beyond any load (nothing is asserted about durations)
PATIENCE = 300.0


def _poll(what: str, done: Callable[[], bool], p: subprocess.Popen) -> None:
    t_end = time.monotonic() + PATIENCE
    while not done():
        if time.monotonic() > t_end:
            p.kill()
            _, err = p.communicate()
            pytest.fail(f"{what}: not within {PATIENCE} s; stderr: {err}")
        time.sleep(0.001)


def _wait_ready(p: subprocess.Popen) -> None:
    """Until ``vfs`` has begun its command: its SIGTERM handler installed
    (:func:`~bearing_model.io.files.cleanup_on_signals` around every command), which is also
    inside the ``try`` that turns KeyboardInterrupt into status 130."""

    def ready() -> bool:
        if p.poll() is not None:
            _, err = p.communicate()
            pytest.fail(f"vfs ended (status {p.returncode}) before its command began: {err}")
        try:
            return signal.SIGTERM in _caught(p.pid)
        except FileNotFoundError:  # reaped between poll() and the read
            return False

    _poll("vfs beginning its command", ready, p)


def _kill(p: subprocess.Popen, signum: int) -> None:
    """``signum`` to ``p``, alive or exited: os.kill, not Popen.send_signal, which reaps an
    exited process first (its /proc entry and its status would be gone before the test looked
    at them; a process not reaped keeps its pid)."""
    os.kill(p.pid, signum)


def _stop(p: subprocess.Popen) -> str:
    """SIGSTOP ``p``; its state once the stop has taken effect (``T``), or ``Z`` when it had
    already exited."""
    _kill(p, signal.SIGSTOP)
    seen = []

    def stopped() -> bool:
        seen[:] = [_state(p.pid)]
        return seen[0] in "TtZX"

    _poll("SIGSTOP taking effect", stopped, p)
    return seen[0]


@needs_proc
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_vfs_analyze_killed_at_any_moment(tmp_path: Path, signum: int) -> None:
    """`vfs analyze` over existing outputs, signalled at moments spread over its command (from
    its start through computing and writing): stopped there, looked at, signalled. Outputs as
    they were when it is stopped before the commit has renamed them all; otherwise all new (the
    commit done) or all old again (the signal came before the commit's end and undid it); status
    128 + signal; never some of each, never a temporary file left, never a traceback. A moment
    after the command's end is not signalled: status 0 and both new."""
    from bearing_model.analysis.structure import load_structure

    old = _two_outputs(tmp_path)
    weight = load_structure(STRUCTURE).total_weight
    cmd = [sys.executable, "-m", "bearing_model.cli", "analyze", "--bearing", "table2.5-group2",
           "--weight", repr(weight), "--structure", str(STRUCTURE), "--tail", "60",
           "--ground-motion", str(RECORD), "--out", "out.csv", "--summary", "sum.json",
           "--quiet", "--no-progress"]

    def start() -> subprocess.Popen:
        return subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)

    # the length of the command, from its start to its end, to spread the moments over: the
    # shorter of two runs (the first may compile bytecode). Only where the signals land
    # depends on it, not what is asserted.
    runs = []
    for _ in range(2):
        p = start()
        _wait_ready(p)
        t0 = time.monotonic()
        _, err = p.communicate(timeout=PATIENCE)
        runs.append(time.monotonic() - t0)
        assert p.returncode == 0, err
    work = min(runs)
    # the status of a command the signal ended: 128 + signal (main's handlers), or for SIGINT
    # the process ended by SIGINT itself (what a shell reports as 130 too): CPython exits so,
    # after the interpreter's end, once a KeyboardInterrupt has left an exec() of a string (as
    # scipy's lazy imports do), even when main() caught it afterwards and returned 130
    ended = (128 + signum, -signum) if signum == signal.SIGINT else (128 + signum,)
    outcomes = []
    for k in range(8):
        _two_outputs(tmp_path)
        p = start()
        _wait_ready(p)
        if k:
            time.sleep(work * k / 8)
        over = _stop(p) in "ZX" or signal.SIGTERM not in _caught(p.pid)
        new_then = [tmp_path.joinpath(n).read_bytes() != old[tmp_path / n]
                    for n in ("out.csv", "sum.json")]
        if not over:
            _kill(p, signum)
        _kill(p, signal.SIGCONT)
        _, err = p.communicate(timeout=PATIENCE)
        names = sorted(f.name for f in tmp_path.iterdir())
        assert names == ["out.csv", "sum.json"], (k, names, err)
        assert "Traceback" not in err, err
        new = [tmp_path.joinpath(n).read_bytes() != old[tmp_path / n] for n in names]
        if over:  # the command had ended: not signalled
            assert p.returncode == 0 and all(new), (p.returncode, err)
            outcomes.append("over")
        elif not all(new_then):
            # before the commit had renamed both: held back or not, the signal undoes it all
            assert p.returncode in ended, (k, p.returncode, err)
            assert not any(new), (k, new_then, err)
            outcomes.append("before the commit")
        else:  # both renamed: kept, or undone by a signal that came before the commit's end
            assert p.returncode in ended, (k, p.returncode, err)
            assert all(new) or not any(new), (k, new, err)
            outcomes.append("after the renames")
    # the first moment is the command's start: before the commit
    assert outcomes[0] == "before the commit", outcomes


@needs_proc
def test_a_signal_during_start_up_touches_nothing(tmp_path: Path) -> None:
    """Before the command runs (the interpreter importing numpy...), SIGINT ends the process as
    Python's default does, and no output is touched. The process is stopped
    right after its start; a start-up so fast that the command had begun by then is tried
    again."""
    old = _two_outputs(tmp_path)
    cmd = [sys.executable, "-m", "bearing_model.cli", "analyze", "--bearing", "table2.5-group2",
           "--weight", "7.85e5", "--ground-motion", str(RECORD), "--out", "out.csv", "--summary",
           "sum.json"]
    for _ in range(20):
        p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, preexec_fn=_sigint_default)
        begun = _stop(p) in "ZX" or signal.SIGTERM in _caught(p.pid)
        if not begun:
            break
        p.kill()
        p.communicate(timeout=PATIENCE)
        _two_outputs(tmp_path)
    else:
        pytest.fail("vfs had always begun its command before it could be stopped (20 tries)")
    _kill(p, signal.SIGINT)
    _kill(p, signal.SIGCONT)
    _, err = p.communicate(timeout=PATIENCE)
    # ended by SIGINT (a KeyboardInterrupt no one caught), or status 1 when it came during the
    # interpreter's own initialisation ("Fatal Python error: init_import_site"); never 130: the
    # command had not begun
    assert p.returncode in (-signal.SIGINT, 1), (p.returncode, err)
    assert _contents(tmp_path) == old
