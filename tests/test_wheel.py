"""The wheel outside the checkout (issue 32, docs/install.md).

The sdist and wheel are built once per session: ``make wheel``'s (``VFS_WHEEL_DIST=dist``, as
``make test-wheel`` runs this file: the auditwheel-repaired wheel, win64 binaries in the
templates), else here from a copy of the checkout's sources (the templates for linux64, then
``python -m build --no-isolation`` with the lock's build tools; shared by pytest-xdist's
workers through a lock file). Then, in new venvs in temporary directories, with no checkout on
``sys.path``, no PYTHONPATH and the working directory outside the checkout:

- the wheel: ``vfs --version`` (the compiled kernel loaded), ``vfs simulate`` on a preset,
  ``vfs fmu bake`` (FMI 2 and 3, no compiler used) whose FMUs run in fmpy and in the C host
  under ``env -i`` and equal the installed ``vfs simulate``'s CSV, user errors (one line, exit
  2, no file written);
- the sdist with ``CC=false`` (no C compiler): installs, and ``import bearing_model`` warns once
  that the pure-Python reference path runs.
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bearing_model import __version__
from bearing_model.simulate import velocity_from_history

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
#: what the sdist is made of
SOURCES = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "LICENSE", "build.py",
           "bearing_model", "rig_bridge", "fmu_src", "examples")
MAX_WHEEL_BYTES = 5 * 1024 * 1024
W = 1.0e6


def pinned(name: str) -> str:
    """``name==version`` as requirements.lock pins it."""
    m = re.search(rf"^({re.escape(name)}==[^\s\\]+)", (ROOT / "requirements.lock").read_text(),
                  flags=re.M)
    assert m, name
    return m.group(1)


def _run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kw)  # type: ignore[call-overload]


def _build_dists(work: Path) -> Path:
    """sdist and wheel of a copy of the checkout's sources (no __pycache__, no compiled
    kernel, no templates of an earlier make wheel), with freshly built linux64 templates."""
    src = work / "src"
    skip = shutil.ignore_patterns("__pycache__", "*.so", "templates", "*.egg-info", "sample_data")
    for name in SOURCES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=skip)
        else:
            src.mkdir(parents=True, exist_ok=True)
            shutil.copy2(p, src / name)
    r = _run([PY, str(src / "build.py"), "--only", "native", "--dest", str(work / "tpl"),
              "--platforms", "linux64"], cwd=src)
    assert r.returncode == 0, r.stderr[-3000:]
    for fmi in (2, 3):
        shutil.copytree(work / "tpl" / "native" / f"fmi{fmi}",
                        src / "fmu_src" / "templates" / f"fmi{fmi}")
    r = _run([PY, "-P", "-m", "build", "--no-isolation", "--outdir", str(work / "dist"),
              str(src)], cwd=work)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return work / "dist"


@pytest.fixture(scope="session")
def dists(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("VFS_WHEEL_DIST")
    if given:
        d = Path(given).resolve()
        if not list(d.glob("vfs_twin-*.whl")):
            pytest.fail(f"VFS_WHEEL_DIST={given}: no vfs_twin wheel there (make wheel)")
        return d
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # shared by the workers
    work = base / "vfs_wheel_build"
    work.mkdir(exist_ok=True)
    with (work.parent / "vfs_wheel_build.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (work / "done").exists():
            shutil.rmtree(work / "src", ignore_errors=True)
            _build_dists(work)
            (work / "done").write_text("")
    return work / "dist"


def _one(d: Path, pattern: str) -> Path:
    found = sorted(d.glob(pattern))
    assert len(found) == 1, (pattern, found)
    return found[0]


class Venv:
    """A new venv (no pip of its own: the test environment's pip installs into it with
    ``--python``) and a clean environment for its commands, run in ``work``."""

    def __init__(self, d: Path, work: Path) -> None:
        r = _run([PY, "-m", "venv", "--without-pip", str(d)])
        assert r.returncode == 0, r.stderr
        self.python = d / "bin" / "python"
        self.bin = d / "bin"
        self.work = work
        work.mkdir(parents=True, exist_ok=True)
        self.env = {"PATH": f"{self.bin}:/usr/bin:/bin", "HOME": os.environ.get("HOME", "/"),
                    "LC_ALL": "C.UTF-8"}

    def pip(self, *args: str, env: dict[str, str] | None = None) -> None:
        r = _run([PY, "-m", "pip", "--python", str(self.python), "install", "-q",
                  "--disable-pip-version-check", "--no-cache-dir", *args],
                 env={**os.environ, **(env or {})})
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]

    def run(self, *args: str, env: dict[str, str] | None = None
            ) -> subprocess.CompletedProcess[str]:
        return _run(list(args), cwd=self.work, env={**self.env, **(env or {})})

    def vfs(self, *args: str, env: dict[str, str] | None = None
            ) -> subprocess.CompletedProcess[str]:
        return self.run(str(self.bin / "vfs"), *args, env=env)


def test_the_wheel_holds_the_packages_the_kernel_and_the_templates_only(dists: Path) -> None:
    whl = _one(dists, "vfs_twin-*.whl")
    assert whl.stat().st_size < MAX_WHEEL_BYTES
    with zipfile.ZipFile(whl) as z:
        names = z.namelist()
        for fmi in (2, 3):
            with zipfile.ZipFile(z.open(f"fmu_src/templates/fmi{fmi}/VFSBearing.fmu")) as t:
                assert any(n.startswith("binaries/") and n.endswith(".so") for n in t.namelist())
    tops = {n.split("/", 1)[0] for n in names}
    assert tops == {"bearing_model", "rig_bridge", "fmu_src", f"vfs_twin-{__version__}.dist-info"}
    bad = [n for n in names if re.search(r"(^|/)(tests?|out|__pycache__)/|(^|/)test_[^/]*$|"
                                         r"\.pyc$|conftest", n)]
    assert bad == []
    for want in ("bearing_model/kernel/vfs_element.c", "fmu_src/builder.py", "fmu_src/cli.py",
                 "fmu_src/native/fmi3.c", "fmu_src/OspSystemStructure.xml",
                 "rig_bridge/link/rig.dbc", "rig_bridge/watch/view/static/index.html",
                 "bearing_model/sample_data/bearing.json",
                 "bearing_model/sample_data/rig-log.mcap",
                 "bearing_model/schemas/structure.schema.json"):
        assert want in names
    assert any(re.fullmatch(r"bearing_model/_fastcore\.cpython-[^/]+\.so", n) for n in names)


def _fmpy(fmu: Path, t: np.ndarray, ux: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """Fx at t[1:] of a native FMU (FMI 2 or 3) in fmpy: before doStep(t[k-1], h) the inputs of
    row k, one kernel step per communication step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(str(fmu))
    ident = md.coSimulation.modelIdentifier
    three = md.fmiVersion.startswith("3")
    s: FMU2Slave | FMU3Slave
    if three:
        s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=ident, instanceName="w")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        setr, getr = s.setFloat64, s.getFloat64
    else:
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=ident, instanceName="w")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        setr, getr = s.setReal, s.getReal
    try:
        setr([vr["W"], vr["max_internal_step"]], [W, 1.0])
        s.exitInitializationMode()
        ins = [vr[n] for n in ("ux", "uy", "vx", "vy", "W")]
        out = np.zeros(len(t) - 1)
        for k in range(1, len(t)):
            setr(ins, [ux[k], 0.0, vx[k], 0.0, W])
            s.doStep(t[k - 1], t[k] - t[k - 1])
            out[k - 1] = getr([vr["Fx"]])[0]
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
    return out


def _c_host(fmu: Path, t: np.ndarray, ux: np.ndarray, vx: np.ndarray, tmp: Path
            ) -> np.ndarray | None:
    """Fx at t[1:] of the FMI 2 FMU in the project's C host under ``env -i``; None without a C
    compiler (the host is compiled here, not the FMU)."""
    from fmu_src.native_fmu import NativeBuildError, compile_host

    try:
        host = compile_host(tmp / "host")
    except NativeBuildError:
        return None
    d = tmp / "unzipped"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    hist = tmp / "history.txt"
    hist.write_text("".join(f"{float(a)!r} {float(b)!r} 0.0 {float(c)!r} 0.0 {W!r}\n"
                            for a, b, c in zip(t, ux, vx, strict=True)))
    r = _run(["env", "-i", str(host), str(d), "history", str(hist), "1.0"])
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    rows = [[float(x) for x in ln.split()] for ln in r.stdout.splitlines()
            if not ln.startswith("log")]
    return np.array(rows)[:, 0]


def test_a_clean_venv_runs_the_wheel_without_the_checkout(dists: Path, tmp_path: Path) -> None:
    v = Venv(tmp_path / "venv", tmp_path / "work")
    v.pip(str(_one(dists, "vfs_twin-*.whl")), pinned("numpy"))
    r = v.run(str(v.python), "-c", "import json, sys, importlib.util, bearing_model, fmu_src; "
              "print(json.dumps([sys.path, bearing_model.__file__, fmu_src.__file__, "
              "importlib.util.find_spec('rig_bridge').origin]))")  # rig_bridge: the rig extra
    assert r.returncode == 0, r.stderr
    path, *files = json.loads(r.stdout)
    assert not [p for p in path if p and Path(p).resolve().is_relative_to(ROOT)]
    assert all(Path(f).is_relative_to(tmp_path / "venv") for f in files)
    assert "Warning" not in r.stderr

    r = v.vfs("--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"vfs-twin {__version__} (Python ")
    assert "installed package" in r.stdout and "kernel ABI 4" in r.stdout
    assert "compiled kernel: loaded" in r.stdout

    # the README's first command, on the samples the package writes
    r = v.vfs("examples", "data")
    assert r.returncode == 0, r.stderr
    assert (v.work / "data" / "rig-log.mcap").read_bytes() == (
        ROOT / "examples" / "data" / "rig-log.mcap").read_bytes()
    r = v.vfs("simulate", "--bearing", "data/bearing.json", "--history", "data/history.csv",
              "--vertical-load", "7.85e5", "--out", "out/first/simulate.csv")
    assert r.returncode == 0 and r.stdout.startswith("peak force "), r.stderr

    t = np.round(np.arange(0.0, 2.0 + 5e-4, 1e-3), 12)
    ux = 0.2 * np.sin(np.pi * t)
    rows = "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, ux, strict=True))
    (v.work / "h.csv").write_text("t,ux\n" + rows)
    r = v.vfs("simulate", "--bearing", "table2.5-group2", "--history", "h.csv",
              "--vertical-load", repr(W), "--out", "r.csv")
    assert r.returncode == 0, r.stderr
    with (v.work / "r.csv").open() as fh:
        F = np.array([float(row["Fx"]) for row in csv.DictReader(fh)])[1:]

    fmus = {}
    for fmi in (2, 3):
        out = f"b{fmi}.fmu"
        r = v.vfs("fmu", "bake", "--bearing", "table2.5-group2", "--fmi", str(fmi),
                  "--out", out, env={"CC": "false", "PATH": str(v.bin)})  # no compiler
        assert r.returncode == 0, r.stderr
        assert r.stderr.strip() == (f"wrote {out} (native FMI {fmi}.0 co-simulation FMU, "
                                    "bearing table2.5-group2 baked)")
        fmus[fmi] = v.work / out
        with zipfile.ZipFile(fmus[fmi]) as z:
            md = z.read("modelDescription.xml").decode()
        assert f'generationTool="vfs-twin {__version__} fmu_src/bake.py' in md
        assert f'version="{__version__}"' in md

    vx = velocity_from_history(t, ux)
    peak = float(np.max(np.abs(F)))
    for fmi, fmu in fmus.items():  # the CSV's %.10g is the only difference
        assert float(np.max(np.abs(_fmpy(fmu, t, ux, vx) - F))) <= 1e-8 * peak, fmi
    host = _c_host(fmus[2], t, ux, vx, tmp_path)
    if host is not None:
        assert float(np.max(np.abs(host - F))) <= 1e-8 * peak

    # user errors: one line, exit 2, nothing written or replaced
    (v.work / "mine.json").write_text(v.vfs("presets", "--show", "table2.2-vfs").stdout)
    before = (v.work / "mine.json").read_bytes()
    for args, says in (
            (("--bearing", "nosuch", "--out", "x.fmu"), "'nosuch' is neither a file nor a preset"),
            (("--bearing", "mine.json", "--out", "mine.json"), "refusing to overwrite an input"),
            (("--bearing", "table2.2-vfs", "--out", "x.fmu", "--template", "h.csv"),
             "not a native VFS FMU"),
            (("--bearing", "table2.3-fps", "--out", "x.fmu", "--fmi", "4"), "invalid choice")):
        r = v.vfs("fmu", "bake", *args)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and says in r.stderr, (args, r.stderr)
        assert "Traceback" not in r.stderr
    assert not (v.work / "x.fmu").exists() and (v.work / "mine.json").read_bytes() == before
    r = v.vfs("fmu", "build", "--dest", "d")
    assert r.returncode == 2 and "need pythonfmu, not installed" in r.stderr
    assert not (v.work / "d").exists()


def test_the_sdist_without_a_compiler_installs_and_warns(dists: Path, tmp_path: Path) -> None:
    v = Venv(tmp_path / "venv", tmp_path / "work")
    v.pip(pinned("setuptools"), pinned("wheel"), pinned("numpy"))
    v.pip("--no-build-isolation", "--no-deps", str(_one(dists, "vfs_twin-*.tar.gz")),
          env={"CC": "false"})
    r = v.run(str(v.python), "-c", "import bearing_model, bearing_model.simulate; "
              "from bearing_model import fast; print(fast.kernel_library())")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "None"
    assert r.stderr.count("RuntimeWarning") == 1, r.stderr
    assert "the compiled kernel bearing_model._fastcore is not installed" in r.stderr
    assert "pure-Python reference path" in r.stderr
    r = v.run(str(v.python), "-c", "import bearing_model", env={"VFS_NO_FASTCORE": "1"})
    assert r.returncode == 0 and r.stderr == ""  # the reference path on purpose: no warning
    r = v.vfs("--version")
    assert r.returncode == 0 and "compiled kernel: NOT loaded" in r.stdout, r.stdout + r.stderr
    r = v.vfs("presets")
    assert r.returncode == 0 and "table2.5-group2" in r.stdout
