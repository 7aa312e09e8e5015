"""Signals during every command that writes (issue 33): SIGINT or SIGTERM at moments spread
over a command's run leaves no temporary file and its existing outputs either all as they were
(status 130 / 143, or killed by the signal during start-up) or, when the signal came after the
commit, all new; never a mix, never a traceback from the command itself. Each command runs once
unsignalled to time it; then once per moment, the signals alternating."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fuzzlib import HELD, ROOT, TRIED, workdir

#: command -> (argv after `vfs` (or build.py), the outputs it writes, existing before it runs)
COMMANDS = {
    "simulate": (["simulate", "--bearing", "bearing.json", "--history", "history.csv",
                  "--vertical-load", "1e6", "--out", "o.csv"], ["o.csv"]),
    "analyze": (["analyze", "--bearing", "bearing.json", "--structure", "structure.json",
                 "--ground-motion", "gm.csv", "--tail", "30", "--out", "o.csv", "--summary",
                 "s.json", "--no-progress"], ["o.csv", "s.json"]),
    "design": (["design", "fps", "--period", "3", "--alpha", "2", "--record", "gm.csv",
                "--out", "d.json"], ["d.json"]),
    "calibrate": (["calibrate", "rig-log.mcap", "--bearing", "bearing.json", "--out",
                   "c.json"], ["c.json"]),
    "report": (["report", "rig-log.mcap", "--bearing", "bearing.json", "--out", "rep"],
               ["rep/index.html", "rep/loops.png"]),
    "hybrid": (["hybrid", "--structure", "structure.json", "--ground-motion", "gm.csv",
                "--bearing", "bearing.json", "--rehearse", "--summary-json", "h.json"],
               ["h.json"]),
    "build.py --bearing": (["--bearing", "bearing.json", "--out", "b.fmu", "--platforms",
                            "linux64"], ["b.fmu"]),
}
MOMENTS = (0.35, 0.6, 0.85)  # of the time between the start-up and the end of a run


def _argv(name: str, args: list[str]) -> list[str]:
    if name.startswith("build.py"):
        return [sys.executable, str(ROOT / "build.py"), *args]
    return [sys.executable, "-m", "bearing_model.cli", *args]


def _olds(w: Path, outs: list[str]) -> dict[str, bytes]:
    old = {}
    for o in outs:
        p = w / o
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(f"an earlier {o}\n".encode())
        old[o] = p.read_bytes()
    return old


def _temporaries(w: Path) -> list[str]:
    return sorted(str(p.relative_to(w)) for p in w.rglob("*") if ".tmp" in p.name)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_signal_at_any_moment_leaves_outputs_whole(name: str) -> None:
    args, outs = COMMANDS[name]
    argv = _argv(name, args)
    with workdir() as w:
        import shutil

        shutil.copy(ROOT / "examples" / "data" / "rig-log.mcap", w / "rig-log.mcap")
        if name.startswith("build.py"):  # the template once, outside the timed runs
            subprocess.run([*argv[:2], "--only", "native", "--platforms", "linux64",
                            "--dest", str(ROOT / "dist")], capture_output=True, timeout=600)
        old = _olds(w, outs)
        t0 = time.monotonic()
        r = subprocess.run(argv, cwd=w, capture_output=True, text=True, timeout=600)
        full = time.monotonic() - t0
        assert r.returncode == 0, r.stderr
        t0 = time.monotonic()
        subprocess.run([sys.executable, "-c", "import bearing_model.cli.main"], timeout=600)
        start = time.monotonic() - t0
        for k, frac in enumerate(MOMENTS):
            sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
            old = _olds(w, outs)
            TRIED[f"signals: {name}"] += 1
            p = subprocess.Popen(argv, cwd=w, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True)
            time.sleep(start + frac * max(full - start, 0.0))
            p.send_signal(sig)
            _, err = p.communicate(timeout=600)
            new = [(w / o).read_bytes() != old[o] for o in outs]
            assert _temporaries(w) == [], (name, frac, err)
            if p.returncode == 0:
                assert all(new), (name, frac, err)
            else:
                assert p.returncode in (128 + sig, -sig), (name, frac, p.returncode, err)
                assert not any(new) or all(new), (name, frac, new, err)
                if p.returncode > 0:  # the command's own handler ran: no traceback
                    assert "Traceback" not in err, err
            HELD[f"signals: {name}"] += 1
