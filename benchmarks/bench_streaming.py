"""Peak memory and wall time of ``vfs simulate`` (and ``vfs analyze``) on long histories, before
and after streaming (issue 31); not a test.

Generates ``t,ux`` histories of the given row counts (2 cycles of +-0.2 m a 10 s period, 1 kHz;
``%.10g`` as a lab's CSV) and, with ``--analyze-steps``, a ground motion ``t,ag_x`` of that many
steps (El Centro's first 20 s of the sample repeated; 1 kHz), then runs each command in its own
process and reads its peak RSS from ``os.wait4`` (the child's own ``ru_maxrss``) and its wall
time. "after" is this checkout; "before" is ``--before REF`` (default ``main``) extracted with
``git archive`` and its kernel built in place, run from the same interpreter. The inputs and
outputs go to ``--dir`` (default a temporary directory; several GB for 20 M rows) and are
removed. Prints a Markdown table; the load (``uptime``) before and after.

Usage::

    .venv/bin/python benchmarks/bench_streaming.py --rows 5e6,20e6 --analyze-steps 2e6
    .venv/bin/python benchmarks/bench_streaming.py --rows 1e5 --before none   # quick look
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: rows above which the code before streaming refuses a history (validate.MAX_SAMPLES)
BEFORE_MAX_ROWS = 10_000_000


def write_table(path: Path, header: str, n: int, make, fmt: str = "%.10g") -> int:
    """Write ``n`` rows of ``make(i0, i1) -> (columns...)`` in blocks; the file's size [B]."""
    with open(path, "w") as fh:
        fh.write(header + "\n")
        block = 500_000
        for i in range(0, n, block):
            cols = make(i, min(n, i + block))
            data = np.column_stack(cols)
            row = ",".join([fmt] * len(cols)) + "\n"
            fh.write((row * len(data)) % tuple(data.ravel()))
    return path.stat().st_size


def history(i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(i0, i1) * 1e-3
    return t, 0.2 * np.sin(2 * np.pi * t / 10.0)


def ground_motion(base: np.ndarray):
    def make(i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
        i = np.arange(i0, i1)
        ag = np.interp((i % 20_000) * 1e-3, np.arange(len(base)) * 0.01, base)
        return i * 1e-3, ag
    return make


def measure(argv: list[str], env: dict[str, str], cwd: Path) -> tuple[int, float, float, str]:
    """Run ``argv``; (status, peak RSS [MB], wall [s], the last stderr line)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    assert p.stderr is not None
    err = p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    last = (err.strip().splitlines() or [""])[-1]
    return p.returncode, ru.ru_maxrss / 1024.0, wall, last


def before_tree(ref: str, where: Path) -> Path:
    """``bearing_model`` of ``ref`` (git archive) with its own compiled kernel and driver
    (``setup.py build_ext --inplace``: their ABI may differ from this checkout's)."""
    tree = where / f"before-{ref.replace('/', '_')}"
    tree.mkdir()
    archive = subprocess.run(["git", "archive", ref, "bearing_model", "setup.py",
                              "pyproject.toml", "README.md"], cwd=ROOT, check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=tree,
                   check=True, capture_output=True)
    return tree


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="5e6,20e6", help="history rows, comma-separated")
    ap.add_argument("--analyze-steps", type=float, default=2e6,
                    help="ground-motion steps (0: none)")
    ap.add_argument("--before", default="main", help="git ref of 'before' ('none': skip)")
    ap.add_argument("--dir", default=None, help="where the inputs and outputs go")
    args = ap.parse_args()
    work = Path(args.dir or tempfile.mkdtemp(prefix="vfs-bench-stream-"))
    work.mkdir(parents=True, exist_ok=True)
    load0 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    trees = {"after": ROOT}
    if args.before != "none":
        trees = {"before": before_tree(args.before, work), **trees}
    py = sys.executable
    rows_out = []
    try:
        jobs = []
        for n in (int(float(r)) for r in args.rows.split(",") if float(r) > 0):
            h = work / f"history-{n}.csv"
            size = write_table(h, "t,ux", n, history)
            jobs.append(("simulate", n, h, size, [
                "simulate", "--bearing", "table2.5-group2", "--history", str(h),
                "--vertical-load", "7.85e5", "--out"]))
        if args.analyze_steps:
            n = int(args.analyze_steps)
            base = np.loadtxt(ROOT / "examples/data/ground-motion.csv", delimiter=",",
                              skiprows=1)[:, 1]
            g = work / f"gm-{n}.csv"
            size = write_table(g, "t,ag_x", n, ground_motion(base))
            jobs.append(("analyze", n, g, size, [
                "analyze", "--bearing", "table2.5-group2", "--weight", "7.85e5",
                "--ground-motion", str(g), "--no-progress", "--out"]))
        for cmd, n, path, size, argv in jobs:
            for label, tree in trees.items():
                if label == "before" and cmd == "simulate" and n > BEFORE_MAX_ROWS:
                    rows_out.append((cmd, n, size, label, None, None, "refused: more than "
                                     f"{BEFORE_MAX_ROWS} rows (validate.MAX_SAMPLES)"))
                    continue
                out = work / f"out-{cmd}-{n}-{label}.csv"
                env = dict(os.environ, PYTHONPATH=str(tree))
                rc, rss, wall, last = measure([py, "-m", "bearing_model.cli", *argv, str(out)],
                                              env, work)
                rows_out.append((cmd, n, size, label, rss, wall,
                                 f"exit {rc}" + (f": {last}" if rc else "")))
                print(rows_out[-1], file=sys.stderr, flush=True)
                out.unlink(missing_ok=True)
            path.unlink()
    finally:
        if args.dir is None:
            shutil.rmtree(work, ignore_errors=True)
    load1 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"load before: {load0}\nload after:  {load1}\n")
    print("| command | rows | input [MB] | code | peak RSS [MB] | limit [MB] | wall [s] | "
          "us/row | result |")
    print("|---|---:|---:|---|---:|---:|---:|---:|---|")
    for cmd, n, size, label, rss, wall, res in rows_out:
        limit = max(2 * size / 2**20, 300.0)
        cells = ("-", "-", "-") if rss is None else (
            f"{rss:.0f}", f"{wall:.1f}", f"{1e6 * wall / max(n, 1):.2f}")
        print(f"| {cmd} | {n:,} | {size / 2**20:.0f} | {label} | {cells[0]} | {limit:.0f} | "
              f"{cells[1]} | {cells[2]} | {res} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
