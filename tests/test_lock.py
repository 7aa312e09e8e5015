"""The lock is in force: the environment `make` creates (.venv) holds exactly the distributions
that requirements.lock pins, at those versions, and the `>=` ranges of pyproject.toml admit them.
"""

from __future__ import annotations

import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
PROJECT = "vfs-twin"


def locked() -> dict[str, str]:
    """{canonical name: version} of every `name==version` line of the lock."""
    pins = {}
    for line in LOCK.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)", line)
        if m:
            pins[canonicalize_name(m.group(1))] = m.group(2)
    return pins


def installed() -> dict[str, str]:
    """{canonical name: version} of every distribution of this interpreter's environment, the
    project itself left out."""
    dists = {canonicalize_name(d.metadata["Name"]): d.version for d in metadata.distributions()}
    dists.pop(PROJECT, None)
    return dists


def test_the_lock_pins_every_line_with_hashes():
    pins = locked()
    assert len(pins) > 50
    blocks = re.split(r"\n(?=[A-Za-z0-9])", LOCK.read_text().split("\n", 2)[2])
    for block in blocks:
        if block.strip() and not block.startswith("#"):
            assert "--hash=sha256:" in block, block.splitlines()[0]
    for tool in ("pip", "setuptools", "wheel", "uv", "mypy", "ruff", "pytest"):
        assert tool in pins, tool


@pytest.mark.skipif(Path(sys.prefix).resolve() != (ROOT / ".venv").resolve(),
                    reason="runs in the project's .venv (make test); this is another environment")
def test_the_environment_is_the_lock():
    pins, have = locked(), installed()
    missing = {n: v for n, v in pins.items() if n not in have}
    extra = {n: v for n, v in have.items() if n not in pins}
    other = {n: (have[n], v) for n, v in pins.items() if n in have and have[n] != v}
    assert (missing, extra, other) == ({}, {}, {})


def test_the_ranges_admit_the_locked_versions():
    """Each requirement of pyproject.toml (dependencies, every extra, the build system) admits
    the version the lock pins, and its lower bound names that version's release series: the
    oldest version a plain `pip install .[...]` allows is the tested one (a bound far below the
    lock would promise versions nobody tests)."""
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    reqs = list(pyproject["project"]["dependencies"]) + list(pyproject["build-system"]["requires"])
    for extra in pyproject["project"]["optional-dependencies"].values():
        reqs += [r for r in extra if not r.startswith(PROJECT)]
    pins = locked()
    for text in reqs:
        req = Requirement(text)
        name = canonicalize_name(req.name)
        assert name in pins, f"{text}: not in the lock"
        assert req.specifier.contains(pins[name], prereleases=True), f"{text} vs {pins[name]}"
        lows = [s.version for s in req.specifier if s.operator == ">="]
        assert lows, f"{text}: no lower bound"
        low, pin = lows[0].split("."), pins[name].split(".")
        # the bound names the locked release series: same major (and minor where it gives one)
        assert low == pin[:len(low)], f"{text}: lower bound below the locked {pins[name]}"
