"""``build.py --bearing B --out O`` never destroys data (issue 33): --out equal to an input (by
path, through ``..``, a hard link or a symlink), a directory, device or pipe, a symlink loop is
refused before anything is built, in one line with exit 2 and every file as it was; the FMU is
written through a temporary file of its own (a user's ``O.tmp`` is never touched, nothing is
left behind on failure); a bearing path with a newline stays one comment line; a bad
--template is one line, not a traceback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmu_testlib import ROOT

from bearing_model import load_bearing, save_bearing
from fmu_src.bake import PARAM_FILE, read_parameter_file


@pytest.fixture
def template(fmus: Path, tmp_path: Path) -> Path:
    t = tmp_path / "template.fmu"
    shutil.copy(fmus / "native/fmi2/VFSBearing.fmu", t)
    return t


def _bake(source: Path | str, out: Path | str, template: Path, cwd: Path
          ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "build.py"), "--bearing", str(source),
                           "--out", str(out), "--template", str(template)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def _files(d: Path) -> dict[str, bytes | str]:
    out: dict[str, bytes | str] = {}
    for p in sorted(d.rglob("*")):
        rel = str(p.relative_to(d))
        if p.is_symlink():
            out[rel] = f"-> {os.readlink(p)}"
        elif p.is_file():
            out[rel] = p.read_bytes()
        else:
            out[rel] = "dir" if p.is_dir() else "other"
    return out


@pytest.mark.parametrize("case", ["same", "dotdot", "hardlink", "symlink", "template", "fifo",
                                  "dir", "device", "loop", "dangling"])
def test_an_unsafe_out_is_refused_and_nothing_changes(template: Path, tmp_path: Path,
                                                      case: str) -> None:
    w = tmp_path / "w"
    (w / "sub").mkdir(parents=True)
    save_bearing(load_bearing("table2.5-group2"), w / "b.json")
    out = {"same": "b.json", "dotdot": "sub/../b.json", "hardlink": "hard.json",
           "symlink": "sym.json", "template": str(template), "fifo": "fifo", "dir": "sub",
           "device": "/dev/null", "loop": "loop", "dangling": "dangling"}[case]
    if case == "hardlink":
        os.link(w / "b.json", w / "hard.json")
    if case == "symlink":
        os.symlink("b.json", w / "sym.json")
    if case == "fifo":
        os.mkfifo(w / "fifo")
    if case == "loop":
        os.symlink("loop2", w / "loop")
        os.symlink("loop", w / "loop2")
    if case == "dangling":
        os.symlink("nothing", w / "dangling")
    before, tpl = _files(w), template.read_bytes()
    r = _bake("b.json", out, template, w)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "--out" in lines[0], r.stderr
    assert _files(w) == before and template.read_bytes() == tpl


def test_the_fmu_is_written_through_a_temporary_file_of_its_own(template: Path,
                                                                 tmp_path: Path) -> None:
    save_bearing(load_bearing("table2.5-group2"), tmp_path / "b.json")
    (tmp_path / "my.fmu.tmp").write_text("the user's own file")
    r = _bake("b.json", "my.fmu", template, tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "my.fmu.tmp").read_text() == "the user's own file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.json", "my.fmu", "my.fmu.tmp",
                                                          "template.fmu"]
    with zipfile.ZipFile(tmp_path / "my.fmu") as z:
        assert z.testzip() is None and "modelDescription.xml" in z.namelist()


def test_a_failed_write_leaves_nothing(template: Path, tmp_path: Path) -> None:
    """/dev/full as the directory's disk is not available; a read-only directory is: the
    temporary file cannot be created, the error is one line naming --out."""
    save_bearing(load_bearing("table2.5-group2"), tmp_path / "b.json")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # root writes anyway: a file where a directory is needed
            r = _bake("b.json", "b.json/x.fmu", template, tmp_path)
        else:
            r = _bake("b.json", "ro/x.fmu", template, tmp_path)
    finally:
        ro.chmod(0o755)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["b.json", "ro", "template.fmu"]


def test_a_newline_in_the_bearing_path_stays_in_its_comment(template: Path,
                                                             tmp_path: Path) -> None:
    d = tmp_path / "a\nR = 99\nb"
    d.mkdir()
    save_bearing(load_bearing("table2.5-group2"), d / "b.json")
    r = _bake(d / "b.json", tmp_path / "x.fmu", template, tmp_path)
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(tmp_path / "x.fmu") as z:
        text = z.read(PARAM_FILE).decode()
    assert read_parameter_file(text)["R"] == repr(load_bearing("table2.5-group2")
                                                  .radius_of_curvature)
    assert not any(line.startswith("R = 99") for line in text.splitlines())


@pytest.mark.parametrize("bad", ["text", "empty-zip", "bad-xml"])
def test_a_bad_template_is_one_line(tmp_path: Path, bad: str) -> None:
    save_bearing(load_bearing("table2.5-group2"), tmp_path / "b.json")
    t = tmp_path / "t.fmu"
    if bad == "text":
        t.write_text("not a zip")
    else:
        with zipfile.ZipFile(t, "w") as z:
            if bad == "bad-xml":
                z.writestr("modelDescription.xml", "<fmiModelDescription <<")
            else:
                z.writestr("readme.txt", "no model description")
    r = _bake("b.json", "x.fmu", t, tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "--template" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x.fmu").exists()
