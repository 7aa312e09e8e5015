"""Benchmark of ``vfs view`` on a long rig log (issue 31: the page's first plots within 5 s of
the command, on the 2-core machine; the browser never holds the whole log).

Headless Chromium (Debian's ``chromium``, driven as the tests drive it:
``tests/rig_bridge/browser.py``) is started first; then, the clock started, ``vfs view LOG
--port 0``: the time until it prints the page's address, until the page's time plot holds
points (the first plots), and until the page says the whole log is loaded; the largest RSS of
the ``vfs view`` process (sampled every 0.1 s) and the size of what the page fetched
(``/data.json``). ``--before PATH``: the same with another installation's ``vfs`` (e.g. a
checkout before the preview: it reads the whole log before it serves), in the same run.

    .venv/bin/python benchmarks/bench_view_long_log.py LOG [--before PATH] [--timeout 300]

Logs: ``benchmarks/bench_long_log.py`` writes (and caches) the 1-hour log.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "rig_bridge"))
from browser import DOM_STATE, Browser, chromium  # noqa: E402 - the tests' browser driver

VFS = ROOT / ".venv" / "bin" / "vfs"

FIRST = ("(() => { const s = " + DOM_STATE + "; const p = s.points.find(p => "
         "p[0].startsWith('Force and')); return p && p[1] > 0 ? s : null; })()")
WHOLE = "(() => { const s = " + DOM_STATE + "; return s.status === 'log loaded' ? s : null; })()"


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def measure(vfs: str, log: str, chrome: str, timeout: float) -> dict[str, Any]:
    out: dict[str, Any] = {"vfs": vfs}
    with Browser(chrome) as b, tempfile.TemporaryDirectory() as d:
        err = Path(d) / "view.err"
        t0 = time.monotonic()
        p = subprocess.Popen([vfs, "view", log, "--port", "0"], stdout=subprocess.DEVNULL,
                             stderr=err.open("w"))
        peak = 0.0
        try:
            url = None
            while url is None and time.monotonic() - t0 < timeout and p.poll() is None:
                peak = max(peak, _rss_mb(p.pid))
                m = re.search(r"vfs view: (http://\S+)", err.read_text())
                url = m.group(1) if m else None
                time.sleep(0.05)
            if url is None:
                out["error"] = f"no address (exit {p.poll()}): {err.read_text()[-300:]}"
                return out
            out["address_s"] = time.monotonic() - t0
            b.open(url)
            for key, expr in (("first_plots_s", FIRST), ("whole_s", WHOLE)):
                st = None
                while st is None and time.monotonic() - t0 < timeout:
                    peak = max(peak, _rss_mb(p.pid))
                    try:
                        st = b.evaluate(expr)
                    except RuntimeError:  # the page not there yet
                        st = None
                    if st is None:
                        time.sleep(0.05)
                if st is None:
                    out["error"] = f"{key}: not within {timeout} s"
                    break
                out[key] = time.monotonic() - t0
                out[key.replace("_s", "_state")] = {"status": st["status"],
                                                    "progress": st["progress"],
                                                    "errors": st["errors"]}
            with urllib.request.urlopen(url + "data.json", timeout=60) as r:
                out["data_json_MB"] = len(r.read()) / 1e6
            peak = max(peak, _rss_mb(p.pid))
            out["peak_rss_MB"] = peak
            out["page_errors"] = b.evaluate(DOM_STATE)["errors"]
        finally:
            p.terminate()
            p.wait(30)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--before", help="another installation's vfs, measured in the same run")
    ap.add_argument("--timeout", type=float, default=300.0)
    a = ap.parse_args()
    exe, why = chromium()
    if exe is None:
        print(f"no headless browser: {why}", file=sys.stderr)
        return 1
    size = os.path.getsize(a.log)
    rows = [("after", str(VFS))] + ([("before", a.before)] if a.before else [])
    res = {}
    for name, vfs in rows:
        load = os.getloadavg()[0]
        r = measure(vfs, a.log, exe, a.timeout)
        r["load"] = load
        res[name] = r
        print(json.dumps({name: r}), flush=True)
    print(f"\n{a.log}: {size / 1e9:.2f} GB\n")
    print("| code | address [s] | first plots [s] | whole log [s] | peak RSS [MB] | "
          "data.json [MB] | load |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    def f(r: dict[str, Any], k: str) -> str:
        return f"{r[k]:.1f}" if k in r else "-"

    for name, r in res.items():
        print(f"| {name} | {f(r, 'address_s')} | {f(r, 'first_plots_s')} | {f(r, 'whole_s')} | "
              f"{r.get('peak_rss_MB', 0):.0f} | {f(r, 'data_json_MB')} | {r['load']:.1f} |")
    if "before" in res and "first_plots_s" in res["before"] and "first_plots_s" in res["after"]:
        print(f"\nfirst plots: before / after = "
              f"{res['before']['first_plots_s'] / res['after']['first_plots_s']:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
