"""The long fuzz run (marker ``slow``): the whole fuzz suite again with ten times the examples,
random rather than derandomized (``VFS_FUZZ=slow``), in a subprocess. It runs only when the
marker is selected, so the CI run stays bounded:

    .venv/bin/python -m pytest -q -m slow tests/fuzz  # slow
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.mark.slow
def test_long_fuzz_run(request):
    markexpr = request.config.option.markexpr or ""
    if "slow" not in markexpr or "not slow" in markexpr:
        pytest.skip("the long fuzz run: select it with -m slow (about ten minutes)")
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow",
         str(HERE)], env={**os.environ, "VFS_FUZZ": "slow"}, cwd=HERE.parents[1],
        capture_output=True, text=True, timeout=3 * 3600)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    m = re.search(r"fuzz \(issue 18\): (\d+) of (\d+) cases held", r.stdout)
    assert m, r.stdout[-4000:]
    held, tried = int(m.group(1)), int(m.group(2))
    assert held == tried and tried > 2000, m.group(0)
    print(m.group(0))
