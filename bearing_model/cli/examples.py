"""``vfs examples DIR``: write the README's sample inputs (examples/data/ of the checkout; in an
installed wheel the copy in ``bearing_model/sample_data/``) into ``DIR``, so that "Your first own
result" runs outside a checkout too."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import VFSError
from ..io import command_outputs, wrote
from ..io.files import atomic_write

#: position in ``vfs --help``
ORDER = 5

#: the sample inputs, in the README's order (examples/data/make_samples.py makes them)
SAMPLES = {
    "bearing.json": "bearing file: the seed's Table 2.5 group 2 prototype",
    "history.csv": "displacement history t,ux for vfs simulate",
    "ground-motion.csv": "El Centro 1940, first 20 s, t,ag_x for vfs analyze / design",
    "protocol.json": "rig protocol for vfs replay",
    "specimen.json": "the simulated rig's true bearing",
    "rig-log.mcap": "a small rig log for vfs calibrate / report",
}


def sample_dir() -> Path:
    """Where the samples are: the installed package's ``sample_data/``, else the checkout's
    examples/data/."""
    here = Path(__file__).resolve().parents[1]
    for d in (here / "sample_data", here.parent / "examples" / "data"):
        if all((d / n).is_file() for n in SAMPLES):
            return d
    raise VFSError("the sample inputs are not installed (neither bearing_model/sample_data/ "
                   "nor a checkout's examples/data/)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "examples", help="write the sample inputs (bearing, history, record, rig log) to DIR",
        description="Write the sample inputs of the README's 'Your first own result' into DIR "
        f"({', '.join(SAMPLES)}): a bearing file, a displacement history, a ground motion, a rig "
        "protocol and specimen, and a small rig log.")
    p.add_argument("dir", metavar="DIR", help="directory to write them into (created)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src = sample_dir()
    dest = Path(args.dir)
    with command_outputs({}, {f"DIR/{n}": dest / n for n in SAMPLES}):
        for name, what in SAMPLES.items():
            with atomic_write(dest / name, "wb") as fh:
                fh.write((src / name).read_bytes())
            wrote(dest / name, what, args.quiet)
    return 0
