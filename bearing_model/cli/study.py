"""``vfs study run|report``: parametric studies on dask.distributed (the seed's Chapter 6 study)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ..errors import InputError
from ..io import check_paths, command_outputs, wrote
from ..validate import options
from .main import add_accept_unusual

#: position in ``vfs --help``; the optional packages it needs and the extra providing them
ORDER = 60
REQUIRES = ("dask", "distributed", "pyarrow", "pandas", "scipy", "matplotlib", "tqdm")
EXTRA = "study"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "study",
        help="parametric studies on dask (FPS designed per record, NLTHA, Table 6.1)",
        description="Run a study definition (JSON/TOML: periods, alphas, reduction rules, record "
        "sets, structure; see docs/study.md) on a local dask cluster or an existing one, "
        "writing one Parquet part-file per finished chunk (resumable), and report it.",
    )
    ss = p.add_subparsers(dest="study_command", metavar="SUBCOMMAND")
    r = ss.add_parser(
        "run",
        help="run or resume a study",
        description="Run (or resume: finished chunks are skipped) a study. Output: a Parquet "
        "dataset directory, one row per analysis (inputs, design, EDPs, ratios, timings).",
    )
    r.add_argument("file", metavar="FILE", help="study definition (.json or .toml)")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of an existing dask scheduler (default: a local cluster)")
    r.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the local cluster (default 2)")
    r.add_argument("--out", metavar="TABLE.parquet",
                   help="dataset directory (default out/<study name>.parquet)")
    r.add_argument("--max-chunks", type=int, metavar="K",
                   help="stop after K new chunks (a fractional run; resume later)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--summary", metavar="FILE.json", help="write the run summary as JSON")
    add_accept_unusual(r)
    r.set_defaults(func=run)
    q = ss.add_parser(
        "report",
        help="box plots, COV against period and Table 6.1 from a study table",
        description="Fig. 6.3/6.5/6.12/6.13-style PNGs, Table 6.1 (CSV + Markdown, with the "
        "seed's numbers), per-rule and per-period summaries, the SS_d regression (Eq. 6.3).",
    )
    q.add_argument("table", metavar="TABLE", help="study dataset directory (or .parquet file)")
    q.add_argument("--out", metavar="DIR", help="output directory (default TABLE-report)")
    q.add_argument("--study", metavar="FILE",
                   help="the study file: reload its records for Fig. 6.6 (record damping "
                   "reduction factors at 10/20/30/50 %%)")
    q.set_defaults(func=report)
    p.set_defaults(func=lambda a: (p.print_help(sys.stderr), 2)[1])


def _scheduler(address: str) -> None:
    """A dask scheduler address (``tcp://host:port``, ``host:port``, ...), or InputError."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address, strict=False)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise InputError(f"not a scheduler address ({exc}); e.g. tcp://127.0.0.1:8786",
                         field="--scheduler") from None


def _out_dir(args: argparse.Namespace) -> Path:
    """The dataset directory run_study writes (its default: out/<study name>.parquet)."""
    if args.out:
        return Path(args.out)
    from ..study.definition import load_study

    return Path("out") / f"{load_study(args.file)[0]['name']}.parquet"


def run(args: argparse.Namespace) -> int:
    import shutil

    from ..study import run_study

    options(args, {"workers": {"integer": True, "ge": 1, "le": 1024},
                   "max_chunks": {"integer": True, "ge": 1}})
    if args.scheduler is not None:
        _scheduler(args.scheduler)
    check_paths({"FILE": args.file}, {"--summary": args.summary},
                {"--out": (args.out, ())})
    from ..study.definition import load_study, plausible_study

    plausible_study(load_study(args.file)[0], accept=args.accept_unusual)
    out = _out_dir(args)
    fresh = not os.path.lexists(out)
    try:
        s = run_study(args.file, args.out, scheduler=args.scheduler, workers=args.workers,
                      progress=not args.no_progress, max_chunks=args.max_chunks)
    except BaseException:
        # a run that failed before any chunk finished leaves nothing behind: the directory
        # was made by this command and holds no results (a resumable run keeps its parts)
        if fresh and out.is_dir() and not any(out.glob("part-*.parquet")):
            shutil.rmtree(out, ignore_errors=True)
        raise
    line = (f"{s['study']}: {s['chunks_already_done'] + s['chunks_run']}/{s['chunks_total']} "
            f"chunks done ({s['chunks_run']} now, {s['analyses_run']} analyses")
    if s.get("analyses_per_s"):
        line += f", {s['analyses_per_s']:.2f} analyses/s on {s.get('workers')} workers"
    line += f", {s['wall_s']:.1f} s)"
    print(line)
    wrote(s["out"], "study table: Parquet dataset, one row per analysis", args.quiet)
    if s["errors"]:
        print(f"{s['errors']} analyses have an error (column 'error')", file=sys.stderr)
    if args.summary:
        from ..io import atomic_write

        with atomic_write(args.summary) as fh:
            json.dump(s, fh, indent=1)
        wrote(args.summary, "run summary", args.quiet)
    if s["failed_chunks"]:
        for f in s["failed_chunks"]:
            print(f"chunk {f['chunk']} failed: {f['error']}", file=sys.stderr)
        return 1
    return 0


def report(args: argparse.Namespace) -> int:
    from pyarrow.lib import ArrowException

    from ..study.report import write_study_report

    table = Path(args.table)
    if not table.exists():
        raise InputError(f"study table not found: {table}", field="TABLE")
    out = Path(args.out) if args.out else table.with_name(table.name.removesuffix(".parquet")
                                                          + "-report")
    with command_outputs({"TABLE": table, "--study": args.study}, {}, {"--out": (out, ())}):
        try:
            files = write_study_report(table, out, args.study)
        except ArrowException as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise InputError(f"{table}: not a readable study table (Parquet): {msg}",
                             field="TABLE") from None
        for f in files:
            wrote(f, _WHAT.get(f.suffix, "report file"), args.quiet)
    return 0


_WHAT = {".png": "figure", ".csv": "table", ".md": "report with Table 6.1"}
