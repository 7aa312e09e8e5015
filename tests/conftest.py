"""Shared fixtures. openseespy's bundled liblapack cannot find libblas on these machines: preload
its libraries before any test imports it."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import kernel_required
import pytest

from bearing_model._opensees import preload

preload()

_KERNEL_MISSING = pytest.StashKey[str]()


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "needs_kernel(driver=False): needs the compiled kernel (with driver: the "
        "compiled analysis driver too); skipped without it, failed when VFS_REQUIRE_KERNEL=1")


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


@pytest.fixture
def group2():
    from bearing_model import load_bearing

    return load_bearing("table2.5-group2")


JS = Path(__file__).resolve().parent / "js"


@pytest.fixture(scope="session")
def node_reader():
    """``read(mode, path) -> dict``: a rig log read by @mcap/core (Foxglove's TypeScript
    reader, npm-installed into tests/js once per session; skipped when that fails)."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node/npm not available")
    if not (JS / "node_modules" / "@mcap" / "core").exists():
        try:
            r = subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--silent"],
                               cwd=JS, capture_output=True, text=True, timeout=300)
        except subprocess.TimeoutExpired:
            pytest.skip("npm install timed out")
        if r.returncode != 0:
            pytest.skip(f"npm install @mcap/core failed: {r.stderr.strip()[:200]}")

    def read(mode: str, path: Path) -> dict:
        r = subprocess.run(["node", str(JS / "read_mcap.js"), mode, str(path)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    return read
