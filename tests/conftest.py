"""Shared fixtures. openseespy's bundled liblapack cannot find libblas on these machines: preload
its libraries before any test imports it."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import kernel_required
import pytest

import bearing_model
from bearing_model.analysis.opensees import preload

preload()

if os.environ.get("VFS_TEST_INSTALLED"):  # make test-installed: the suite on the installed wheel
    _here = Path(__file__).resolve().parents[1]
    if Path(bearing_model.__file__).resolve().parent == _here / "bearing_model":
        raise SystemExit(f"VFS_TEST_INSTALLED: bearing_model is the checkout's "
                         f"({bearing_model.__file__}), not the installed wheel's")

_KERNEL_MISSING = pytest.StashKey[str]()


def pytest_addoption(parser):
    parser.addoption(
        "--virtual-clock-pace", type=float, default=0.0, metavar="PACE",
        help="every rig_bridge VirtualClock the tests make runs at this pace (real seconds per"
        " simulated second; 1: in lockstep with the wall clock, the real-time run of the same"
        " replay; default 0: as fast as the computation allows). For timing the simulated"
        " clock against real time (docs/benchmarks.md); the tests assert the same either way.")


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "needs_kernel(driver=False): needs the compiled kernel (with driver: the "
        "compiled analysis driver too); skipped without it, failed when VFS_REQUIRE_KERNEL=1")
    pace = config.getoption("--virtual-clock-pace")
    if pace:
        _pace_virtual_clocks(pace)


def _pace_virtual_clocks(pace: float) -> None:
    """VirtualClock's default ``pace`` for this session (--virtual-clock-pace)."""
    from rig_bridge import clock

    init = clock.VirtualClock.__init__

    def paced(self: Any, *args: Any, **kw: Any) -> None:
        kw.setdefault("pace", pace)
        init(self, *args, **kw)

    clock.VirtualClock.__init__ = paced  # type: ignore[method-assign]


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """``needs_kernel`` without the kernel: skipped, or (VFS_REQUIRE_KERNEL=1) failed."""
    mark = item.get_closest_marker("needs_kernel")
    if mark is None:
        return
    why = kernel_required.missing(**mark.kwargs)
    if why is None:
        return
    if kernel_required.required():
        item.stash[_KERNEL_MISSING] = why  # failed in the call phase: FAILED, not ERROR
    else:
        pytest.skip(f"compiled kernel not built: {why}")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_call(item):
    why = item.stash.get(_KERNEL_MISSING, None)
    if why is not None:
        pytest.fail(kernel_required.message(why), pytrace=False)


#: the fuzz suite's cases tried and held (tests/fuzz/fuzzlib.py), summed over pytest-xdist's
#: workers: each worker hands its counts over at its end, the controller prints the sum
_FUZZ_COUNTS: dict[str, Counter[str]] = {"tried": Counter(), "held": Counter()}


def pytest_sessionfinish(session: Any) -> None:
    out = getattr(session.config, "workeroutput", None)
    fuzzlib = sys.modules.get("fuzzlib")
    if out is not None and fuzzlib is not None:
        out["fuzz_counts"] = {"tried": dict(fuzzlib.TRIED), "held": dict(fuzzlib.HELD)}


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: Any, error: Any) -> None:
    counts = getattr(node, "workeroutput", {}).get("fuzz_counts")
    for key in ("tried", "held"):
        _FUZZ_COUNTS[key].update((counts or {}).get(key, {}))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if hasattr(terminalreporter.config, "workeroutput"):
        return
    fuzzlib = sys.modules.get("fuzzlib")
    if fuzzlib is None and _FUZZ_COUNTS["tried"]:
        sys.path.insert(0, str(Path(__file__).resolve().parent / "fuzz"))
        import fuzzlib
    if fuzzlib is not None:
        tried = _FUZZ_COUNTS["tried"] + fuzzlib.TRIED
        if tried:
            terminalreporter.write_line(fuzzlib.summary(tried, _FUZZ_COUNTS["held"]
                                                        + fuzzlib.HELD))


@pytest.fixture
def group2():
    from bearing_model import load_bearing

    return load_bearing("table2.5-group2")


JS = Path(__file__).resolve().parent / "js"


@pytest.fixture(scope="session")
def node_js() -> Path:
    """tests/js with its npm packages (tests/js/package.json, pinned by its lock: @mcap/core,
    @foxglove/ws-protocol, ws) installed once per session; skipped, naming why, where node or
    npm is missing or the registry cannot be reached."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node/npm not available")
    with open(JS / ".npm-install.lock", "w") as lock:  # one install for every xdist worker
        fcntl.flock(lock, fcntl.LOCK_EX)
        _npm_install()
    return JS


@pytest.fixture(scope="session")
def node_reader(node_js):
    """``read(mode, path) -> dict``: a rig log read by @mcap/core (Foxglove's TypeScript
    reader, npm-installed into tests/js once per session; skipped when that fails)."""

    def read(mode: str, path: Path) -> dict:
        r = subprocess.run(["node", str(JS / "read_mcap.js"), mode, str(path)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    return read


def _npm_install() -> None:
    deps = json.loads((JS / "package.json").read_text())["dependencies"]
    if not all((JS / "node_modules" / name / "package.json").exists() for name in deps):
        try:  # `npm ci`: exactly the lock's versions
            r = subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--silent"],
                               cwd=JS, capture_output=True, text=True, timeout=300)
        except subprocess.TimeoutExpired:
            pytest.skip("npm ci timed out")
        if r.returncode != 0:
            pytest.skip(f"npm ci ({', '.join(deps)}) failed: {r.stderr.strip()[:200]}")
