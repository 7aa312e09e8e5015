"""``vfs analyze``: outputs, summary, stick models, one-line errors without output files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from bearing_model.analysis.groundmotion import G, synthetic, write_csv
from bearing_model.cli import main

DATA = Path(__file__).resolve().parents[3] / "data" / "ground_motions"
ELC = str(DATA / "elcentro1940_array9_180.csv")


def test_analyze_rigid_mass(tmp_path, capsys):
    out = tmp_path / "o.csv"
    summ = tmp_path / "s.json"
    rc = main(
        [
            "analyze",
            "--bearing",
            "table2.3-fps",
            "--weight",
            "80e3",
            "--ground-motion",
            ELC,
            "--out",
            str(out),
            "--summary",
            str(summ),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "peak isolator displacement" in text and "residual/peak" in text
    header = out.read_text().splitlines()[0].split(",")
    assert header[:5] == ["t", "ux", "uy", "Fx", "Fy"] or {"t", "ux", "uy", "Fx", "Fy"} <= set(
        header
    )
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape[0] == 4000
    s = json.loads(summ.read_text())
    assert s["edp"]["peak_displacement"] == pytest.approx(np.max(np.abs(data[:, 1])))
    assert s["energy"]["balance_ok"] is True


def test_analyze_stick_model_bidirectional(tmp_path, capsys):
    gm = synthetic(8.0, 0.01, 0.35 * G, seed=3, bidirectional=True)
    gpath = tmp_path / "g.csv"
    write_csv(gpath, gm)
    st = {
        "n_bearings": 4,
        "base_mass": 8000.0,
        "floors": [
            {"mass": 8000.0, "stiffness": 3e7, "height": 3.0},
            {"mass": 8000.0, "stiffness": 2e7, "height": 3.0},
        ],
        "damping": {"type": "rayleigh", "ratio": 0.01, "modes": [1, 2]},
    }
    spath = tmp_path / "st.json"
    spath.write_text(json.dumps(st))
    out = tmp_path / "o.csv"
    rc = main(
        [
            "analyze",
            "--bearing",
            "table2.2-vfs",
            "--structure",
            str(spath),
            "--ground-motion",
            str(gpath),
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    header = out.read_text().splitlines()[0].split(",")
    assert {"u_floor2_x", "a_floor2_y", "Vx"} <= set(header)
    printed = capsys.readouterr().out
    # every EDP labelled per level / story, with units; the drift ratios too (heights given)
    pfa = next(ln for ln in printed.splitlines() if ln.startswith("peak floor acceleration"))
    assert re.search(r"base [\d.e+-]+, floor 1 [\d.e+-]+, floor 2 [\d.e+-]+ m/s\^2", pfa), pfa
    drift = next(ln for ln in printed.splitlines() if ln.startswith("peak inter-story drift "))
    assert re.search(r"story 1 [\d.e+-]+, story 2 [\d.e+-]+ m$", drift), drift
    ratio = next(ln for ln in printed.splitlines()
                 if ln.startswith("peak inter-story drift ratio"))
    assert re.search(r"story 1 [\d.e+-]+ %, story 2 [\d.e+-]+ %", ratio), ratio


@pytest.mark.parametrize(
    "extra, msg",
    [
        (["--weight", "-5"], "--weight"),
        (["--weight", "nan"], "--weight"),
        ([], "--weight"),
        (["--weight", "8e4", "--scale", "0"], "--scale"),
    ],
)
def test_bad_arguments_one_line_no_output(tmp_path, capsys, extra, msg):
    out = tmp_path / "o.csv"
    rc = main(
        ["analyze", "--bearing", "table2.3-fps", "--ground-motion", ELC, "--out", str(out), *extra]
    )
    err = capsys.readouterr().err.strip()
    assert rc != 0
    assert len(err.splitlines()) == 1 and msg in err
    assert not out.exists()


@pytest.mark.parametrize(
    "content, msg",
    [
        ("t,ag_x\n0,0\n0.01,1\n0.02,abc\n", "row 3"),
        ("time,acc\n0,0\n", "missing column"),
        ("t,ag_x\n0,0\n0.01,1\n0.03,2\n0.04,2\n", "uniform"),
    ],
)
def test_bad_ground_motion_one_line_no_output(tmp_path, capsys, content, msg):
    g = tmp_path / "g.csv"
    g.write_text(content)
    out = tmp_path / "o.csv"
    rc = main(
        [
            "analyze",
            "--bearing",
            "table2.3-fps",
            "--weight",
            "8e4",
            "--ground-motion",
            str(g),
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and msg in err
    assert not out.exists()


def test_bad_structure_and_bearing(tmp_path, capsys):
    s = tmp_path / "s.json"
    s.write_text('{"base_mass": 1000, "floors": [{"mass": -1, "stiffness": 1e6}]}')
    out = tmp_path / "o.csv"
    rc = main(
        [
            "analyze",
            "--bearing",
            "table2.3-fps",
            "--structure",
            str(s),
            "--ground-motion",
            ELC,
            "--out",
            str(out),
        ]
    )
    assert rc == 2 and "floors[0].mass" in capsys.readouterr().err
    rc = main(
        [
            "analyze",
            "--bearing",
            "no-such-preset",
            "--weight",
            "1e5",
            "--ground-motion",
            ELC,
            "--out",
            str(out),
        ]
    )
    assert rc == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not out.exists()


def test_time_axis_kept_and_progress_bar(tmp_path, capsys):
    gm = synthetic(55.0, 0.005, 0.3 * G, seed=1)  # > 10000 steps: progress bar on stderr
    g = tmp_path / "g.csv"
    from bearing_model.io import write_csv as wcsv

    wcsv(g, {"t": gm.t + 5.0, "ag_x": gm.ag_x})
    out = tmp_path / "o.csv"
    rc = main(
        [
            "analyze",
            "--bearing",
            "table2.3-fps",
            "--weight",
            "8e4",
            "--ground-motion",
            str(g),
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    t = np.loadtxt(out, delimiter=",", skiprows=1, usecols=0)
    assert t[0] == pytest.approx(5.0) and t[-1] == pytest.approx(60.0)
    assert "step" in capsys.readouterr().err  # tqdm


def test_example_structure_file(tmp_path, capsys):
    ex = Path(__file__).resolve().parents[3] / "examples" / "structure_5story.json"
    out = tmp_path / "o.csv"
    rc = main(
        [
            "analyze",
            "--bearing",
            "table2.4-beta_0.0",
            "--structure",
            str(ex),
            "--ground-motion",
            ELC,
            "--out",
            str(out),
            "--weight",
            "320272",
        ]
    )
    assert rc == 0
    assert "u_floor5_x" in out.read_text().splitlines()[0]
