"""Plausibility at every physical input (issue 29 item 1): the issue's wrong-unit cases are
refused with the hint, --accept-unusual runs them, and a history is checked against the rings:
the pad wholly off the outermost ring is an error naming row and time, partly off is computed
with one warning line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bearing_model.cli import main as vfs
from bearing_model.errors import InputError
from bearing_model.validate import LOAD, PGA, ground_motion, plausible

ROOT = Path(__file__).resolve().parents[2]
BEARING = str(ROOT / "examples" / "data" / "bearing.json")  # R 4.5 m, r0 0.1 m, r_n 0.45 m
GM = ROOT / "examples" / "data" / "ground-motion.csv"  # peak 3.07 m/s^2
HISTORY = str(ROOT / "examples" / "data" / "history.csv")


def _err(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def _history(path: Path, peak: float) -> str:
    t = np.arange(0.0, 4.0, 0.01)
    u = peak * np.sin(2 * math.pi * t / 4)
    path.write_text("t,ux\n" + "".join(f"{a!r},{b!r}\n" for a, b in
                                       zip(t.tolist(), u.tolist(), strict=True)))
    return str(path)


def _gm(path: Path, factor: float) -> str:
    d = np.loadtxt(GM, delimiter=",", skiprows=1)
    np.savetxt(path, np.c_[d[:, 0], d[:, 1] * factor], delimiter=",", header="t,ag_x",
               comments="")
    return str(path)


def test_weight_in_kn_is_refused_with_the_hint(tmp_path, capsys):
    out = tmp_path / "o.csv"
    argv = ["analyze", "--bearing", BEARING, "--weight", "785", "--ground-motion", str(GM),
            "--out", str(out), "--no-progress"]
    assert vfs(argv) == 2
    line = _err(capsys)
    assert "'--weight': 785 N" in line and "in kN? multiply by 1000" in line
    assert "--accept-unusual" in line and not out.exists()
    assert vfs([*argv, "--accept-unusual"]) == 0 and out.exists()


def test_weight_is_checked_per_bearing(tmp_path, capsys):
    argv = ["analyze", "--bearing", BEARING, "--weight", "2e6", "--n-bearings", "4000",
            "--ground-motion", str(GM), "--out", str(tmp_path / "o.csv")]
    assert vfs(argv) == 2
    assert "per bearing (2e+06 N / 4000 bearings)" in _err(capsys)


@pytest.mark.parametrize(("factor", "hint"), [(1 / 9.80665, "in g? multiply by 9.81"),
                                              (100.0, "in cm/s^2 (gal)? divide by 100")])
def test_ground_motion_in_g_or_gal_is_refused_naming_row_and_time(tmp_path, capsys, factor,
                                                                  hint):
    out = tmp_path / "o.csv"
    gm = _gm(tmp_path / "gm.csv", factor)
    assert vfs(["analyze", "--bearing", BEARING, "--weight", "7.85e5", "--ground-motion", gm,
                "--out", str(out)]) == 2
    line = _err(capsys)
    assert "'ag_x': peak |ag_x| = " in line and "at row 216 (t = 2.15 s)" in line
    assert hint in line and not out.exists()


def test_scale_applies_before_the_check(tmp_path, capsys):
    """A record in g with --scale 9.81 is a record in m/s^2."""
    gm = _gm(tmp_path / "gm.csv", 1 / 9.80665)
    assert vfs(["analyze", "--bearing", BEARING, "--weight", "7.85e5", "--ground-motion", gm,
                "--scale", "9.80665", "--out", str(tmp_path / "o.csv"), "-q"]) == 0


def test_history_in_cm_past_the_ring_is_a_failed_bearing(tmp_path, capsys):
    out = tmp_path / "o.csv"
    h = _history(tmp_path / "h.csv", 2.0)  # the case: 200 cm read as 2 m
    for extra in ([], ["--accept-unusual"]):
        assert vfs(["simulate", "--bearing", BEARING, "--history", h, "--vertical-load",
                    "7.85e5", "--out", str(out), *extra]) == 2
        line = _err(capsys)
        assert "|u| = 2 m at row 101 (t = 1 s)" in line
        assert "wholly off the outermost ring" in line and "the bearing has failed" in line
        assert "in cm or mm? divide by 100 or 1000" in line and not out.exists()


def test_history_past_r_names_row_time_and_unit(tmp_path, capsys):
    h = _history(tmp_path / "h.csv", 200.0)
    assert vfs(["simulate", "--bearing", BEARING, "--history", h, "--vertical-load", "7.85e5",
                "--out", str(tmp_path / "o.csv")]) == 2
    line = _err(capsys)
    assert "row 101 (t = 1 s)" in line and "in mm? divide by 1000" in line


def test_partly_uncovered_pad_is_computed_with_one_warning(tmp_path, capsys):
    out = tmp_path / "o.csv"
    h = _history(tmp_path / "h.csv", 0.5)  # between r_n - r0 = 0.35 m and r_n + r0 = 0.55 m
    assert vfs(["simulate", "--bearing", BEARING, "--history", h, "--vertical-load", "7.85e5",
                "--out", str(out), "-q"]) == 0
    line = _err(capsys)
    assert line.startswith("vfs simulate: warning: the pad is partly off the outermost ring")
    assert "from row " in line and "t = 1 s" in line and "'uncovered'" in line
    d = np.genfromtxt(out, delimiter=",", names=True)
    assert d["uncovered"].max() > 0


def test_vertical_load_and_w_column(tmp_path, capsys):
    assert vfs(["simulate", "--bearing", BEARING, "--history", HISTORY, "--vertical-load", "785",
                "--out", str(tmp_path / "o.csv")]) == 2
    assert "in kN? multiply by 1000" in _err(capsys)
    t = np.arange(0.0, 1.0, 0.01)
    (tmp_path / "w.csv").write_text("t,ux,W\n" + "".join(
        f"{a!r},{0.05 * math.sin(a)!r},785\n" for a in t.tolist()))
    assert vfs(["simulate", "--bearing", BEARING, "--history", str(tmp_path / "w.csv"),
                "--out", str(tmp_path / "o.csv")]) == 2
    line = _err(capsys)
    assert "'W': peak |W| = 785 N at row 1 (t = 0 s)" in line and "in kN?" in line


def test_validation_layer_functions():
    assert plausible(7.85e5, "w", LOAD) == 7.85e5
    assert plausible(0.0, "w", LOAD) == 0.0  # the field's own bounds refuse it
    assert plausible(5.0, "w", LOAD, accept=True) == 5.0
    with pytest.raises(InputError, match=r"'w': 2e\+09 N is above the plausible range of the "
                       r"load of a real bearing \(1000 to 1e\+08 N\): in mN"):
        plausible(2e9, "w", LOAD)
    with pytest.raises(InputError, match="in g"):
        plausible(0.3, "pga", PGA)

    class GM:
        t = np.arange(3) * 0.01
        ag_x = np.array([0.0, 0.1, -0.2])
        ag_y = np.zeros(3)  # an absent component: not checked
        ag_z = None

    with pytest.raises(InputError, match=r"at row 3 \(t = 0.02 s\) of rec"):
        ground_motion(GM, "rec")
    ground_motion(GM, "rec", accept=True)


def test_analysis_that_leaves_the_rings_warns_in_one_line(tmp_path, capsys):
    """An analysis is a result, not an input: a response that takes the pad off the outermost
    ring is computed and said in one line with the time (wholly off: the bearing has failed)."""
    out = tmp_path / "o.csv"
    argv = ["analyze", "--bearing", BEARING, "--weight", "7.85e5", "--ground-motion", str(GM),
            "--out", str(out), "-q"]
    assert vfs([*argv, "--scale", "7"]) == 0
    line = _err(capsys)
    assert line.startswith("vfs analyze: warning: the pad is wholly off the outermost ring")
    assert "the bearing has failed) from t = " in line
    assert vfs([*argv, "--scale", "4"]) == 0
    assert "partly off the outermost ring (|u| > r_n - r0 = 0.35 m) from t = " in _err(capsys)
    assert vfs(argv) == 0 and capsys.readouterr().err == ""
