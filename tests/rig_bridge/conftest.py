"""Fixtures of the rig-bridge tests."""

from __future__ import annotations

import pytest
from browser import chromium


@pytest.fixture(scope="module")
def chrome() -> str:
    """The path of a headless Chromium (Debian's ``chromium``); the test is skipped, naming
    why, where none can be had."""
    exe, why = chromium()
    if exe is None:
        pytest.skip(f"no headless browser: {why}")
    return exe
