"""The contract of issue 18 as one check, the base files the fuzzers mutate, and the count of
cases tried and held (printed at the end of the session by tests/fuzz/conftest.py).

The contract of a ``vfs`` command given bad input: exit status 2, exactly one line on stderr
(``vfs CMD: error: ...``), no traceback, no output file (and no temporary file or directory
left behind), every input byte-identical. For inputs that may or may not be valid (mutations
of a valid file) the oracle is weaker: either the command succeeds (status 0) or it keeps the
contract; never a traceback, never a changed input.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import math
import os
import tempfile
from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings

from bearing_model.cli import main

#: hypothesis examples per fuzz test: bounded for CI; VFS_FUZZ=slow: ten times, random
SLOW = os.environ.get("VFS_FUZZ") == "slow"
EXAMPLES = 120 if SLOW else 12
fuzz = settings(max_examples=EXAMPLES, deadline=None, derandomize=not SLOW, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

#: cases tried and held, per contract class (class -> count)
TRIED: Counter[str] = Counter()
HELD: Counter[str] = Counter()

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "examples" / "data"


def digest(path: Path) -> str | None:
    """SHA-256 of a file (None when absent; a directory: its sorted listing)."""
    if path.is_dir():
        return "dir:" + ",".join(sorted(os.listdir(path)))
    if not path.exists():
        return None
    return hashlib.sha256(path.read_bytes()).hexdigest()


def listing(d: Path) -> set[str]:
    """Every path below ``d`` (relative), hidden ones included."""
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def run(argv: Sequence[str], cwd: Path | None = None) -> tuple[int, str, str]:
    """``vfs argv`` in this process: (status, stdout, stderr). An exception that escapes
    ``main`` (what the user would see as a traceback) propagates: the test fails on it."""
    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(list(argv))
            except SystemExit as exc:  # argparse
                rc = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    return int(rc), out.getvalue(), err.getvalue()


def check(kind: str, argv: Sequence[str], work: Path, inputs: Iterable[Path] = (),
          outputs: Iterable[Path] = (), *, may_succeed: bool = False,
          expect: str | Sequence[str] | None = None) -> int:
    """Run ``vfs argv`` in ``work`` and assert the contract (see the module docstring);
    ``expect``: a text (or texts) the error line must contain. Counts the case under ``kind``.
    """
    TRIED[kind] += 1
    inputs = [Path(p) for p in inputs]
    outputs = [Path(p) for p in outputs]
    before = {p: digest(p) for p in inputs}
    out_before = {p: digest(p) for p in outputs}
    files_before = listing(work)
    rc, _out, err = run(argv, cwd=work)
    assert "Traceback" not in err, err
    for p in inputs:
        assert digest(p) == before[p], f"input {p} changed"
    if rc == 0 and may_succeed:
        HELD[kind] += 1
        return rc
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert len(lines) == 1, err
    assert ": error: " in lines[0], err
    for text in [expect] if isinstance(expect, str) else expect or ():
        assert text in lines[0], (text, err)
    for p in outputs:
        assert digest(p) == out_before[p], f"output {p} written by a failed command"
    left = listing(work) - files_before
    assert not left, f"left behind: {sorted(left)}"
    HELD[kind] += 1
    return rc


@contextlib.contextmanager
def workdir() -> Iterator[Path]:
    """A fresh directory with the base files (hypothesis examples cannot share tmp_path)."""
    with tempfile.TemporaryDirectory(prefix="vfs_fuzz_") as d:
        w = Path(d)
        base_files(w)
        yield w


def _csv(header: str, *cols: np.ndarray) -> str:
    rows = zip(*(c.tolist() for c in cols), strict=True)
    return header + "\n" + "".join(",".join(repr(v) for v in r) + "\n" for r in rows)


def base_files(w: Path) -> None:
    """Small valid inputs of every kind, written into ``w``."""
    t = np.arange(0, 1.0, 0.005)
    (w / "history.csv").write_text(_csv("t,ux", t, 0.05 * np.sin(2 * math.pi * t)))
    tg = np.arange(0, 2.0, 0.01)
    ag = 2.0 * np.sin(2 * math.pi * tg) * np.exp(-tg)
    (w / "gm.csv").write_text(_csv("t,ag_x", tg, ag))
    at2 = ["PEER NGA STRONG MOTION DATABASE RECORD", "fuzz base record", "ACCELERATION TIME "
           "SERIES IN UNITS OF G", f"NPTS=  {len(ag)}, DT=   .0100 SEC"]
    vals = [f"{a / 9.80665:.7E}" for a in ag]
    at2 += ["  ".join(vals[i:i + 5]) for i in range(0, len(vals), 5)]
    (w / "gm.AT2").write_text("\n".join(at2) + "\n")
    T = np.arange(0.1, 6.0, 0.1)
    (w / "spectrum.csv").write_text(_csv("T,Sd", T, 0.05 * T))
    (w / "bearing.json").write_bytes((DATA / "bearing.json").read_bytes())
    (w / "bearing.toml").write_text(
        'radius_of_curvature = 4.5\npad_radius = 0.1\nactivation_displacement = 1e-5\n'
        '[[rings]]\nouter_radius = 0.15\nfriction = {law = "coulomb", mu = 0.05}\n'
        '[[rings]]\nouter_radius = 0.45\nfriction = {law = "coulomb", mu = 0.07}\n')
    (w / "structure.json").write_text(
        '{"n_bearings": 4, "base_mass": 20000.0, "floors": [{"mass": 20000.0, "stiffness": '
        '4.0e7, "height": 3.0}, {"mass": 20000.0, "stiffness": 3.0e7}], "damping": {"type": '
        '"stiffness", "ratio": 0.01}}')


def summary(tried: Counter[str] = TRIED, held: Counter[str] = HELD) -> str:
    """One line per contract class, and the total (of this process's counts, or of the counts
    given: the session's sum over its pytest-xdist workers, tests/fuzz/conftest.py)."""
    rows = [f"  {k:<34s} {held[k]:>5d} / {tried[k]:<5d} held" for k in sorted(tried)]
    tot = f"fuzz (issue 18): {sum(held.values())} of {sum(tried.values())} cases held"
    return "\n".join([tot, *rows])
