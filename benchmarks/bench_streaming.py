"""Peak memory and wall time of ``vfs simulate`` and ``vfs analyze`` on long histories, before
and after streaming (issue 31), and whether the outputs are the same; not a test.

Generates ``t,ux`` histories of the given row counts (2 cycles of +-0.2 m a 10 s period, 1 kHz;
``%.10g`` as a lab's CSV) and, with ``--analyze-steps``, a ground motion ``t,ag_x`` of that many
steps (El Centro's first 20 s of the sample repeated; 1 kHz) analysed on a rigid mass and
(``--stick``) on the 5-story stick model of examples/structure_5story.json. With ``--parquet``
each input is also converted to Parquet (the values the CSV reader parses, so both inputs hold
the same doubles) and the command runs Parquet in, Parquet out. Each command runs in its own
process; its peak RSS is read from ``os.wait4`` (the child's own ``ru_maxrss``), with its wall
time. "after" is this checkout; "before" is ``--before REF`` (default ``main``) extracted with
``git archive`` and its kernel built in place, run from the same interpreter. Same output:
"before" and "after" CSV byte for byte (sha256), a Parquet output against the CSV output of
the same checkout (every value formatted as the CSV's ``%.10g``, row by row). The inputs and
outputs go to ``--dir`` (default a temporary directory; several GB for 20 M rows) and are
removed. Prints a Markdown table; the load (``uptime``) before and after.

Usage::

    .venv/bin/python benchmarks/bench_streaming.py --rows 5e6,20e6 --analyze-steps 2e6 \
        --stick --parquet
    .venv/bin/python benchmarks/bench_streaming.py --rows 1e5 --analyze-steps 1e5 --stick \
        --parquet --before none   # quick look
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def write_table(path: Path, header: str, n: int, make, fmt: str = "%.10g") -> int:
    """Write ``n`` rows of ``make(i0, i1) -> (columns...)`` in blocks; the file's size [B]."""
    with open(path, "w") as fh:
        fh.write(header + "\n")
        block = 100_000  # this process stays small (see helper)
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


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def helper(*argv: str) -> str:
    """This script's ``--helper`` mode in its own process (the benchmark's process stays small:
    a command started from it inherits its peak RSS as a floor of ``ru_maxrss``); its stdout."""
    return subprocess.run([sys.executable, __file__, "--helper", *argv], check=True,
                          capture_output=True, text=True, env=dict(os.environ,
                                                                   PYTHONPATH=str(ROOT))
                          ).stdout.strip()


def to_parquet(csv: Path, out: Path) -> int:
    """``csv`` as Parquet, through the project's CSV reader (the doubles the CSV commands see);
    the file's size [B]."""
    from bearing_model.io import iter_csv_columns
    from bearing_model.io.tables import table_writer

    names = open(csv).readline().strip().split(",")
    with table_writer(out, names) as w:
        for cols in iter_csv_columns(csv, names):
            w.write(cols)
    return out.stat().st_size


def parquet_equals_csv(pq_path: Path, csv: Path) -> bool:
    """Whether every row of the Parquet table, formatted as the commands format CSV
    (``%.10g``), is the CSV's line, in order (read in chunks)."""
    import io as _io

    import pyarrow.parquet as pq

    from bearing_model.io import write_csv_rows

    pf = pq.ParquetFile(pq_path)
    with open(csv) as fh:
        if fh.readline().strip().split(",") != pf.schema_arrow.names:
            return False
        for batch in pf.iter_batches(batch_size=65536):
            buf = _io.StringIO()
            write_csv_rows(buf, {n: batch.column(n).to_numpy() for n in batch.schema.names})
            text = buf.getvalue()
            if fh.read(len(text)) != text:
                return False
        return fh.read(1) == ""


def main() -> int:
    if sys.argv[1:2] == ["--helper"]:  # to_parquet or parquet_equals_csv (see helper)
        what, a, b = sys.argv[2:5]
        if what == "to-parquet":
            print(to_parquet(Path(a), Path(b)))
        else:
            print(parquet_equals_csv(Path(a), Path(b)))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="5e6,20e6", help="history rows, comma-separated")
    ap.add_argument("--analyze-steps", type=float, default=2e6,
                    help="ground-motion steps (0: none)")
    ap.add_argument("--stick", action="store_true",
                    help="also analyse the 5-story stick model under the record")
    ap.add_argument("--parquet", action="store_true", help="also Parquet in and out (after)")
    ap.add_argument("--before", default="main", help="git ref of 'before' ('none': skip)")
    ap.add_argument("--before-max-rows", type=float, default=0,
                    help="run 'before' only on inputs of at most this many rows (0: all)")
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
        inputs = []  # (input CSV, its size, [(command, argv before --out)])
        for n in (int(float(r)) for r in args.rows.split(",") if float(r) > 0):
            h = work / f"history-{n}.csv"
            size = write_table(h, "t,ux", n, history)
            inputs.append((n, h, size, [("simulate", [
                "simulate", "--bearing", "table2.5-group2", "--history", "IN",
                "--vertical-load", "7.85e5"])]))
        if args.analyze_steps:
            n = int(args.analyze_steps)
            base = np.loadtxt(ROOT / "examples/data/ground-motion.csv", delimiter=",",
                              skiprows=1)[:, 1]
            g = work / f"gm-{n}.csv"
            size = write_table(g, "t,ag_x", n, ground_motion(base))
            cmds = [("analyze", ["analyze", "--bearing", "table2.5-group2", "--weight",
                                 "7.85e5", "--ground-motion", "IN", "--no-progress"])]
            if args.stick:
                cmds.append(("analyze --structure", [
                    "analyze", "--bearing", "table2.5-group2", "--structure",
                    str(ROOT / "examples/structure_5story.json"), "--ground-motion", "IN",
                    "--no-progress"]))
            inputs.append((n, g, size, cmds))
        for n, path, size, cmds in inputs:
            pq_in = None
            if args.parquet:
                pq_in = path.with_suffix(".parquet")
                pq_size = int(helper("to-parquet", str(path), str(pq_in)))
            for cmd, argv in cmds:
                sums: dict[str, str] = {}
                runs = [(label, tree, path, size, ".csv") for label, tree in trees.items()]
                if pq_in is not None:
                    runs.append(("after, Parquet", ROOT, pq_in, pq_size, ".parquet"))
                for label, tree, src, sz, suffix in runs:
                    if label == "before" and 0 < args.before_max_rows < n:
                        rows_out.append((cmd, n, sz, label, None, None, "not run "
                                         "(--before-max-rows)"))
                        continue
                    out = work / f"out-{cmd.replace(' ', '')}-{n}-{label.split(',')[0]}{suffix}"
                    env = dict(os.environ, PYTHONPATH=str(tree))
                    full = [py, "-m", "bearing_model.cli",
                            *(str(src) if a == "IN" else a for a in argv), "--out", str(out)]
                    rc, rss, wall, last = measure(full, env, work)
                    same = "-"
                    if rc == 0 and suffix == ".csv":
                        sums[label] = sha256(out)
                        if label == "after" and "before" in sums:
                            same = ("yes (sha256)" if sums["before"] == sums["after"]
                                    else "NO")
                    elif rc == 0:
                        csv_after = work / f"out-{cmd.replace(' ', '')}-{n}-after.csv"
                        same = ("yes (every value to %.10g)"
                                if helper("compare", str(out), str(csv_after)) == "True"
                                else "NO")
                    rows_out.append((cmd, n, sz, label, rss, wall,
                                     f"exit {rc}" + (f": {last}" if rc else "") + f"; same "
                                     f"as before/CSV: {same}"))
                    print(rows_out[-1], file=sys.stderr, flush=True)
                    if suffix == ".parquet" or label == "before":
                        out.unlink(missing_ok=True)
                (work / f"out-{cmd.replace(' ', '')}-{n}-after.csv").unlink(missing_ok=True)
            path.unlink()
            if pq_in is not None:
                pq_in.unlink()
    finally:
        if args.dir is None:
            shutil.rmtree(work, ignore_errors=True)
    load1 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"load before: {load0}\nload after:  {load1}\nthis script's own peak RSS (a floor "
          f"of every measurement): {own:.0f} MB\n")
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
