"""Bearing description files, presets, and the ``vfs simulate`` command line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_model import BearingSpecError, list_presets, load_bearing
from bearing_model.cli import main
from bearing_model.presets import IN

GROUP2 = {
    "radius_of_curvature": 4.5,
    "pad_radius": 0.10,
    "rings": [
        {
            "outer_radius": 0.15,
            "friction": {"law": "mokha", "mu_max": 0.070, "mu_ratio": 0.5, "alpha": 20.0},
        },
        {
            "outer_radius": 0.45,
            "friction": {"law": "mokha", "mu_max": 0.092, "mu_ratio": 0.5, "alpha": 20.0},
        },
    ],
    "activation_displacement": 1e-5,
}


def test_the_exact_issue_form_loads_and_equals_the_preset(tmp_path):
    f = tmp_path / "b.json"
    f.write_text(json.dumps(GROUP2))
    spec = load_bearing(f)
    assert spec == load_bearing("table2.5-group2")
    assert spec.k_initial(1e6) == pytest.approx(0.07 * 1e6 / 1e-5)
    again = load_bearing(spec.to_dict())
    assert again == spec


def test_toml_and_coulomb(tmp_path):
    f = tmp_path / "b.toml"
    f.write_text(
        "radius_of_curvature = 3.0\npad_radius = 0.1\nk_init = 5e8\n"
        '[[rings]]\nouter_radius = 0.5\nfriction = { law = "coulomb", mu = 0.05 }\n'
        "[vertical]\nk_compression = 2e9\nk_tension = 1e6\n"
    )
    spec = load_bearing(f)
    assert spec.k_init == 5e8 and spec.k_compression == 2e9
    assert spec.rings[0].friction.evaluate(1.0, 1.0)[0] == 0.05


def test_presets_convert_inches():
    fps = load_bearing("table2.3-fps")
    assert math.isclose(fps.radius_of_curvature, 120 * IN)
    assert math.isclose(fps.pad_radius, 6 * IN)
    b0 = load_bearing("table2.4-beta_0.0")
    assert [r.outer_radius for r in b0.rings] == pytest.approx([6 * IN, 12 * IN, 20 * IN])
    assert len(list_presets()) == 13


def _bad(mutate):
    d = json.loads(json.dumps(GROUP2))
    mutate(d)
    return d


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.update(colour="red"), "colour"),
        (lambda d: d.pop("pad_radius"), "pad_radius"),
        (lambda d: d["rings"][1].update(outer_radius=0.1), "rings[1].outer_radius"),
        (lambda d: d["rings"][0]["friction"].update(mu_max=-0.01), "rings[0].friction.mu_max"),
        (lambda d: d["rings"][1]["friction"].update(mu_ratio=1.5), "rings[1].friction.mu_ratio"),
        (lambda d: d["rings"][1]["friction"].update(mu_ratio=0.0), "rings[1].friction.mu_ratio"),
        (lambda d: d["rings"][0]["friction"].update(alpha=-3.0), "rings[0].friction.alpha"),
        (lambda d: d["rings"][0]["friction"].pop("alpha"), "rings[0].friction.alpha"),
        (lambda d: d["rings"][0].update(width=1), "rings[0].width"),
        (lambda d: d.update(rings=[]), "rings"),
        (lambda d: d.update(radius_of_curvature=-1), "radius_of_curvature"),
        (lambda d: d.update(k_init=1e8), "activation_displacement"),
        (lambda d: d.update(iteration={"max_iter": 0}), "iteration.max_iter"),
    ],
)
def test_bad_descriptions_name_the_field(mutate, field):
    with pytest.raises(BearingSpecError) as exc:
        load_bearing(_bad(mutate))
    assert exc.value.field == field


# --- CLI ------------------------------------------------------------------------------------
def _history(path: Path, rows: list[str], header: str = "t,ux") -> Path:
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def _sine_history(path: Path, n: int = 400, with_uy: bool = True, with_w: bool = False) -> Path:
    t = np.linspace(0, 2.0, n)
    ux = 0.2 * np.sin(np.pi * t)
    cols = [t, ux]
    header = "t,ux"
    if with_uy:
        cols.append(0.1 * np.sin(2 * np.pi * t))
        header += ",uy"
    if with_w:
        cols.append(np.full(n, 8e5))
        header += ",W"
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="")
    return path


def test_simulate_writes_one_row_per_input_row(tmp_path):
    h = _sine_history(tmp_path / "h.csv")
    out = tmp_path / "o.csv"
    assert (
        main(
            [
                "simulate",
                "--bearing",
                "table2.5-group2",
                "--history",
                str(h),
                "--out",
                str(out),
                "--vertical-load",
                "1e6",
            ]
        )
        == 0
    )
    data = np.genfromtxt(out, delimiter=",", names=True)
    for c in ("t", "ux", "uy", "Fx", "Fy", "N", "mu"):
        assert c in data.dtype.names
    assert len(data) == 400
    assert data["Fx"].max() > 0.07e6 and np.all(data["N"] > 0)


def test_simulate_takes_w_from_the_history(tmp_path):
    h = _sine_history(tmp_path / "h.csv", with_w=True)
    out = tmp_path / "o.csv"
    assert (
        main(["simulate", "--bearing", "table2.5-group2", "--history", str(h), "--out", str(out)])
        == 0
    )
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert np.allclose(data["W"], 8e5)


def _run_cli(tmp_path, bearing, rows, header="t,ux", extra=("--vertical-load", "1e6")):
    h = _history(tmp_path / "h.csv", rows, header)
    out = tmp_path / "o.csv"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "bearing_model.cli",
            "simulate",
            "--bearing",
            bearing,
            "--history",
            str(h),
            "--out",
            str(out),
            *extra,
        ],
        capture_output=True,
        text=True,
    )
    return proc, out


def _bearing_file(tmp_path, mutate) -> str:
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(_bad(mutate)))
    return str(f)


GOOD_ROWS = ["0,0", "0.1,0.01", "0.2,0.02"]


@pytest.mark.parametrize(
    "case, expect",
    [
        ("unknown_key", "colour"),
        ("missing_key", "pad_radius"),
        ("radii", "rings[1].outer_radius"),
        ("negative_friction", "rings[0].friction.mu_max"),
        ("mu_ratio", "rings[0].friction.mu_ratio"),
        ("alpha", "rings[0].friction.alpha"),
        ("beyond_R", "row 3"),
        ("time", "row 3"),
        ("nan", "row 2"),
        ("missing_column", "ux"),
        ("no_load", "W"),
        ("preset", "neither a file nor a preset"),
    ],
)
def test_bad_input_one_line_nonzero_exit_no_output(tmp_path, case, expect):
    bearing = "table2.5-group2"
    rows, header, extra = GOOD_ROWS, "t,ux", ("--vertical-load", "1e6")
    if case == "unknown_key":
        bearing = _bearing_file(tmp_path, lambda d: d.update(colour="red"))
    elif case == "missing_key":
        bearing = _bearing_file(tmp_path, lambda d: d.pop("pad_radius"))
    elif case == "radii":
        bearing = _bearing_file(tmp_path, lambda d: d["rings"][1].update(outer_radius=0.15))
    elif case == "negative_friction":
        bearing = _bearing_file(tmp_path, lambda d: d["rings"][0]["friction"].update(mu_max=-0.07))
    elif case == "mu_ratio":
        bearing = _bearing_file(tmp_path, lambda d: d["rings"][0]["friction"].update(mu_ratio=2))
    elif case == "alpha":
        bearing = _bearing_file(tmp_path, lambda d: d["rings"][0]["friction"].update(alpha=-1))
    elif case == "beyond_R":
        rows = ["0,0", "0.1,1.0", "0.2,4.6"]
    elif case == "time":
        rows = ["0,0", "0.1,0.01", "0.1,0.02"]
    elif case == "nan":
        rows = ["0,0", "0.1,nan", "0.2,0.02"]
    elif case == "missing_column":
        header, rows = "t,x", GOOD_ROWS
    elif case == "no_load":
        extra = ()
    elif case == "preset":
        bearing = "no-such-bearing"
    proc, out = _run_cli(tmp_path, bearing, rows, header, extra)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert expect in lines[0]
    assert not out.exists()
    assert list(tmp_path.glob(".o.csv*")) == []


def test_console_script_lists_presets():
    proc = subprocess.run(
        [sys.executable, "-m", "bearing_model.cli", "presets"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "table2.5-group2" in proc.stdout
