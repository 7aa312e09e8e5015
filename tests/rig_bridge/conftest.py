"""Fixtures of the rig-bridge tests."""

from __future__ import annotations

from typing import Any

import pytest
import realtime_check
from browser import chromium


@pytest.fixture(scope="module")
def chrome() -> str:
    """The path of a headless Chromium (Debian's ``chromium``); the test is skipped, naming
    why, where none can be had."""
    exe, why = chromium()
    if exe is None:
        pytest.skip(f"no headless browser: {why}")
    return exe


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """The real-time attempts' waits and reruns (realtime_check.NOTES), those of passing tests
    too: a tier that passed on a rerun says so (the tier runs in one process; an xdist worker's
    notes stay in its own)."""
    if realtime_check.NOTES:
        terminalreporter.section("real-time attempts")
        for line in realtime_check.NOTES:
            terminalreporter.write_line(line)
