"""``vfs fmu bake`` / ``vfs fmu build`` in the checkout (fmu_src/cli.py; the installed wheel:
tests/test_wheel.py): the same bake as build.py --bearing, the version in the modelDescription,
one-line errors with exit status 2 and nothing written, the packaged templates' staleness rule."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest
from fmu_testlib import ROOT  # noqa: F401  (puts the checkout on sys.path)

from bearing_model import __version__
from bearing_model.cli import main as vfs
from fmu_src import builder
from fmu_src.bake import PARAM_FILE

pytestmark = pytest.mark.integration


def _md(path: Path) -> str:
    with zipfile.ZipFile(path) as z:
        return z.read("modelDescription.xml").decode()


@pytest.mark.parametrize("fmi", [2, 3])
def test_bake_into_a_template_equals_build_py(fmus: Path, tmp_path: Path, fmi: int,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    template = fmus / "native" / f"fmi{fmi}" / "VFSBearing.fmu"
    out = tmp_path / "b.fmu"
    assert vfs(["fmu", "bake", "--bearing", "table2.5-group2", "--fmi", str(fmi), "--out",
                str(out), "--template", str(template)]) == 0
    assert capsys.readouterr().err == (f"wrote {out} (native FMI {fmi}.0 co-simulation FMU, "
                                       "bearing table2.5-group2 baked)\n")
    ref = builder.bake_bearing("table2.5-group2", tmp_path / "ref.fmu", fmi, template, tmp_path)
    with zipfile.ZipFile(out) as a, zipfile.ZipFile(ref) as b:
        assert sorted(a.namelist()) == sorted(b.namelist())
        assert a.read(PARAM_FILE) == b.read(PARAM_FILE)
    md = _md(out)
    assert f'generationTool="vfs-twin {__version__} fmu_src/bake.py (template: vfs-twin ' in md
    assert f'version="{__version__}"' in md


def test_bake_errors_are_one_line_and_write_nothing(fmus: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    template = fmus / "native" / "fmi2" / "VFSBearing.fmu"
    flat = tmp_path / "flat.json"
    flat.write_text('{"radius_of_curvature": null, "pad_radius": 0.1, "rings": [{"outer_radius":'
                    ' 0.2, "friction": {"law": "coulomb", "mu": 0.05}}],'
                    ' "activation_displacement": 1e-5}')
    out = tmp_path / "x.fmu"
    for args, says in ((["--bearing", str(flat)], "a flat sliding surface"),
                       (["--bearing", "nosuch"], "'nosuch' is neither a file nor a preset"),
                       (["--bearing", "table2.2-vfs", "--template", str(flat)],
                        "not a native VFS FMU")):
        argv = ["fmu", "bake", *args, "--out", str(out)]
        if "--template" not in args:
            argv += ["--template", str(template)]
        assert vfs(argv) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("vfs fmu: error: ") and err.count("\n") == 1 and says in err, err
        assert not out.exists()
    before = flat.read_bytes()
    assert vfs(["fmu", "bake", "--bearing", str(flat), "--out", str(flat), "--template",
                str(template)]) == 2
    assert "refusing to overwrite an input" in capsys.readouterr().err
    assert flat.read_bytes() == before


@pytest.mark.skipif(bool(os.environ.get("VFS_TEST_INSTALLED")),
                    reason="staleness against the sources: a checkout's fmu_src only")
def test_a_stale_template_in_a_checkout_is_not_used(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """make wheel's fmu_src/templates/ in a checkout: used while newer than every source it is
    built from, not once a source changed (then vfs fmu bake builds a fresh one)."""
    monkeypatch.setattr(builder, "TEMPLATES", tmp_path)
    assert builder.packaged_template(2) is None
    t = tmp_path / "fmi2" / "VFSBearing.fmu"
    t.parent.mkdir()
    t.write_bytes(b"")
    assert builder.packaged_template(2) == t
    os.utime(t, (0, 0))  # older than the sources
    assert builder.packaged_template(2) is None
