"""Every command says on stderr what it wrote and where ("wrote PATH (what)"); ``--quiet``/``-q``
silences that; results stay on stdout."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from bearing_model.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "examples" / "data"
WROTE = re.compile(r"^wrote (\S+) \((.+)\)$")


def _wrote(err: str) -> dict[str, str]:
    """``{path: what}`` of the notices in ``err``; every line must be one."""
    out = {}
    for line in err.splitlines():
        m = WROTE.match(line)
        assert m, f"not a 'wrote' line: {line!r}"
        out[m.group(1)] = m.group(2)
    return out


def _leaves(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                nested = [a for a in sub._actions if isinstance(a, argparse._SubParsersAction)]
                if nested:
                    for n, leaf in _leaves(sub):
                        yield f"{name} {n}", leaf
                else:
                    yield name, sub


def test_every_runnable_command_takes_quiet() -> None:
    leaves = dict(_leaves(build_parser()))  # the commands whose extras are installed
    assert {"simulate", "presets", "design fps", "design avfs", "design simplified"} <= set(leaves)
    for name, parser in leaves.items():
        assert "--quiet" in parser._option_string_actions, name


def test_simulate(tmp_path, capsys) -> None:
    out = tmp_path / "f.csv"
    args = ["simulate", "--bearing", str(DATA / "bearing.json"), "--history",
            str(DATA / "history.csv"), "--vertical-load", "7.85e5", "--out", str(out)]
    assert main(args) == 0
    stdout, err = capsys.readouterr()
    assert _wrote(err) == {str(out): "response history, 1258 rows: t,ux,uy,Fx,Fy,N,mu,..."}
    assert stdout.startswith("peak force ") and "kN" in stdout and "kJ" in stdout
    assert main([*args, "-q"]) == 0
    stdout2, err2 = capsys.readouterr()
    assert err2 == "" and stdout2 == stdout


def test_simulate_without_w_column_or_load_is_one_line(tmp_path, capsys) -> None:
    assert main(["simulate", "--bearing", str(DATA / "bearing.json"), "--history",
                 str(DATA / "history.csv"), "--out", str(tmp_path / "f.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--vertical-load" in err
    assert not (tmp_path / "f.csv").exists()


def test_analyze_says_where_it_wrote(tmp_path, capsys) -> None:
    pytest.importorskip("scipy")
    th, edp = tmp_path / "th.csv", tmp_path / "edp.json"
    assert main(["analyze", "--bearing", str(DATA / "bearing.json"), "--weight", "7.85e5",
                 "--ground-motion", str(DATA / "ground-motion.csv"), "--out", str(th),
                 "--summary", str(edp)]) == 0
    stdout, err = capsys.readouterr()
    w = _wrote(err)
    assert list(w) == [str(th), str(edp)] and w[str(th)].startswith("histories, 2001 steps")
    assert "peak isolator displacement" in stdout
    assert json.loads(edp.read_text())["inputs"]["weight"] == 7.85e5


def test_design_without_print_says_what_it_wrote(tmp_path, capsys) -> None:
    out = tmp_path / "fps.json"
    args = ["design", "fps", "--period", "3", "--alpha", "3", "--design-displacement", "0.25",
            "--name", "my-fps", "--out", str(out)]
    assert main(args) == 0
    stdout, err = capsys.readouterr()
    assert _wrote(err) == {str(out): "bearing file with a 'design' block; --print shows the block"}
    assert stdout.startswith("my-fps: R = 3.353 m, pad r0 = 0.1875 m, ring 1 to r = 0.4375 m: ")
    assert "design displacement 0.25 m" in stdout
    assert main([*args, "--print", "--quiet"]) == 0
    stdout, err = capsys.readouterr()
    assert err == "" and json.loads(stdout)["method"] == "fps-ddbd"


def test_calibrate_and_report(tmp_path, capsys) -> None:
    pytest.importorskip("scipy")
    pytest.importorskip("matplotlib")
    pytest.importorskip("mcap")
    cal, rep = tmp_path / "cal.json", tmp_path / "rep"
    assert main(["calibrate", str(DATA / "rig-log.mcap"), "--out", str(cal), "--report",
                 str(rep)]) == 0
    stdout, err = capsys.readouterr()
    # first the line on the input: the shipped sample predates the log's version record
    read, *wrote = err.splitlines()
    assert read == (f"{DATA / 'rig-log.mcap'}: rig log written by an unknown version (no "
                    "producer_version in its vfs_rig_log metadata)")
    w = _wrote("\n".join(wrote))
    assert w[str(cal)] == "calibrated bearing file with a 'calibration' block"
    for name in ("index.html", "loops.png", "mu_v.png", "residuals.png", "per_cycle.png",
                 "calibrated.json"):
        assert str(rep / name) in w and (rep / name).is_file()
    assert "mu_max[0]" in stdout
    f = json.loads(cal.read_text())["rings"][1]["friction"]
    assert f["mu_max"] == pytest.approx(0.088, rel=0.01)  # the sample specimen's ring 2
    assert main(["report", str(DATA / "rig-log.mcap"), "--calibration", str(cal), "--out",
                 str(tmp_path / "rep2"), "-q"]) == 0
    stdout, err = capsys.readouterr()
    assert err == "" and stdout == ""
