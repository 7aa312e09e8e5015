"""Private network namespaces for the cross-process rig tests: rig-sim and replay as two
processes over python-can's udp_multicast, inside a namespace the test creates (``unshare -n``;
lo up; 224.0.0.0/4 routed to lo). Multicast is never used in the default namespace."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bearing_model.io.rig_log import read_log

ROOT = Path(__file__).resolve().parents[2]
GROUP = "239.74.5.1"


def unshare_ok() -> str | None:
    """None when a private network namespace can be made, else why not."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare or ip not found"
    r = subprocess.run(["unshare", "-n", "sh", "-c", "ip link set lo up && "
                        "ip route add 224.0.0.0/4 dev lo"], capture_output=True, text=True)
    if r.returncode != 0:
        return f"cannot create a private network namespace: {r.stderr.strip()}"
    return None


SKIP = unshare_ok()
needs_netns = pytest.mark.skipif(SKIP is not None, reason=str(SKIP))


def run_in_netns(tmp_path: Path, body: str, timeout: float = 120,
                 group: str = GROUP) -> subprocess.CompletedProcess:
    """Run the shell ``body`` in a fresh network namespace, with ``$VFS`` (the CLI), ``$PY``
    (this Python) and ``$BUS`` (udp_multicast on ``group``) set, from the repository root."""
    vfs = f"{sys.executable} -m bearing_model.cli"
    script = tmp_path / "netns.sh"
    script.write_text(textwrap.dedent(f"""\
        set -u
        ip link set lo up
        ip route add 224.0.0.0/4 dev lo
        cd {ROOT}
        PY="{sys.executable}"
        VFS="{vfs}"
        BUS="--interface udp_multicast --channel {group}"
        """) + textwrap.dedent(body))
    return subprocess.run(["unshare", "-n", "sh", str(script)], capture_output=True, text=True,
                          timeout=timeout)


def sim_stats(text: str) -> dict[str, str]:
    """The counters of ``vfs rig-sim``'s last stderr line (``vfs rig-sim: key value, ...``)."""
    line = [ln for ln in text.splitlines() if ln.startswith("vfs rig-sim: setpoints")][-1]
    out = {}
    for item in line.removeprefix("vfs rig-sim: ").split(", "):
        k, _, v = item.partition(" ")
        out[k] = v
    return out


def finished_log(path: Path, timeout: float = 20.0) -> dict:
    """``read_log(path)`` once its writer process (which outlives a killed bridge) has finished
    it, or as it is after ``timeout`` [s]."""
    t_end = time.monotonic() + timeout
    while True:
        out = read_log(path)
        if out["complete"] or time.monotonic() > t_end:
            return out
        time.sleep(0.1)
