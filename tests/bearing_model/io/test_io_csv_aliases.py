"""CSV header aliases (one table, docs/input-files.md), atomic_write permissions, the "wrote"
notice and the log-axis ticks of the figure helpers."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from bearing_model.errors import InputError
from bearing_model.io import CSV_ALIASES, atomic_write, canonical_columns, read_csv_columns, wrote
from bearing_model.io.figures import log_tick_values

ROOT = Path(__file__).resolve().parents[3]


def test_the_docs_list_exactly_the_aliases_of_the_code() -> None:
    text = (ROOT / "docs" / "input-files.md").read_text()
    section = text[text.index("### Header names and aliases"):text.index("## Description files")]
    rows = dict(re.findall(r"^\| `([^`]+)` \| `([^`]+)` \|$", section, flags=re.M))
    assert rows == CSV_ALIASES


def test_canonical_columns_aliases_case_and_unknown_cells() -> None:
    names = ["t", "ux", "uy", "W"]
    assert canonical_columns([" Time_s ", "UX", "w", "extra"], names) == ["t", "ux", "W", "extra"]
    assert canonical_columns(["t", "time"], names) == ["t", "time"]  # a column is named once
    assert canonical_columns(["T", "Sd"], ["T", "Sd"]) == ["T", "Sd"]
    assert canonical_columns(["time", "sd"], ["T", "Sd"]) == ["t", "Sd"]  # time is t, not T


def test_history_reader_accepts_the_aliases(tmp_path) -> None:
    p = tmp_path / "h.csv"
    p.write_text("# comment\nTIME_S, UX ,w\n0,0,1e6\n0.1,0.01,1e6\n")
    cols = read_csv_columns(p, ["t", "ux"], ["uy", "W"])
    assert set(cols) == {"t", "ux", "W"}
    np.testing.assert_array_equal(cols["ux"], [0.0, 0.01])


def test_missing_column_names_the_header_as_written_and_the_docs(tmp_path) -> None:
    p = tmp_path / "h.csv"
    p.write_text("Time,x\n0,0\n1,1\n")
    with pytest.raises(InputError) as exc:
        read_csv_columns(p, ["t", "ux"])
    assert "header is Time,x" in str(exc.value) and "docs/input-files.md" in str(exc.value)
    assert exc.value.field == "ux"


@pytest.mark.parametrize("time_name", [k for k, v in CSV_ALIASES.items() if v == "t"] + ["T"])
@pytest.mark.parametrize("acc_name", [k for k, v in CSV_ALIASES.items() if v == "ag_x"]
                         + ["AG_X"])
def test_the_ground_motion_reader_accepts_the_same_aliases(tmp_path, time_name, acc_name) -> None:
    pytest.importorskip("scipy")
    from bearing_model.analysis.groundmotion import load_ground_motion

    p = tmp_path / "gm.csv"
    p.write_text(f"{time_name},{acc_name}\n0,0.1\n0.01,0.2\n0.02,0.3\n")
    gm = load_ground_motion(p)
    np.testing.assert_allclose(gm.ag_x, [0.1, 0.2, 0.3])
    assert gm.dt == pytest.approx(0.01)


def test_protocol_record_reads_a_history_with_aliases(tmp_path) -> None:
    pytest.importorskip("can")
    from rig_bridge.schedules import load_protocol

    t = np.arange(0, 2.0001, 0.01)
    p = tmp_path / "rec.csv"
    p.write_text("time_s,UX\n" + "".join(f"{a:.3f},{0.01 * np.sin(np.pi * a):.6f}\n" for a in t))
    proto = load_protocol(p, rate=100.0)
    assert proto.n_steps > len(t)  # lead-in and lead-out added around the record


def test_atomic_write_gives_the_permissions_of_open(tmp_path) -> None:
    old = os.umask(0o022)
    try:
        with atomic_write(tmp_path / "a.txt") as fh:
            fh.write("x")
        with open(tmp_path / "b.txt", "w") as fh:
            fh.write("x")
    finally:
        os.umask(old)
    mode = (tmp_path / "a.txt").stat().st_mode & 0o777
    assert mode == (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o644


def test_wrote_says_path_and_what_on_stderr_unless_quiet(capsys) -> None:
    wrote("out/x.csv", "histories")
    wrote("out/y.csv", "histories", quiet=True)
    out, err = capsys.readouterr()
    assert out == "" and err == "wrote out/x.csv (histories)\n"


@pytest.mark.parametrize(("lo", "hi", "expected"), [
    (0.3, 3.0, [0.5, 1.0, 2.0]),
    (0.7, 2.0, [0.7, 1.0, 1.5, 2.0]),
    (0.01, 100.0, [0.01, 0.1, 1.0, 10.0, 100.0]),
    (0.55, 1.9, [0.7, 1.0, 1.5]),
])
def test_log_ticks_have_at_least_three_labels(lo, hi, expected) -> None:
    assert log_tick_values(lo, hi) == expected


def test_log_ticks_on_a_narrow_range_use_the_finest_series() -> None:
    assert log_tick_values(0.9, 1.1) == [0.9, 1.0]
    with pytest.raises(ValueError):
        log_tick_values(0.0, 1.0)


def test_a_huge_header_is_refused_naming_the_file(tmp_path):
    """A history whose header has a million columns (issue 33: 65 s at 100 k columns when the
    lookup was quadratic): one line naming the file and the bound, exit 2, no output."""
    import subprocess
    import sys

    from bearing_model.validate import MAX_COLUMNS

    h = tmp_path / "wide.csv"
    h.write_text("t,ux," + ",".join(f"c{i}" for i in range(1_000_000)) + "\n0,0\n0.01,0.001\n")
    r = subprocess.run([sys.executable, "-m", "bearing_model.cli", "simulate", "--bearing",
                        "table2.5-group2", "--history", str(h), "--vertical-load", "1e6",
                        "--out", str(tmp_path / "o.csv")], capture_output=True, text=True,
                       timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "wide.csv" in lines[0]
    assert str(MAX_COLUMNS) in lines[0] and not (tmp_path / "o.csv").exists()
    # at the bound, every cell is read once: a later duplicate keeps its own text
    cells = ["t", *(f"c{i}" for i in range(MAX_COLUMNS - 2)), "time"]
    out = canonical_columns(cells, ["t", "ux"])
    assert out[0] == "t" and out[-1] == "time" and len(out) == MAX_COLUMNS
