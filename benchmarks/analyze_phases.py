"""What ``vfs analyze --bearing table2.3-fps --ground-motion REC --weight W --out OUT`` does, with a
timer around each phase (imports, reading, solving, writing); prints them as JSON [s] on the
last line. Used by bench_analysis.py (section 5); not a test.

Usage: ``.venv/bin/python benchmarks/analyze_phases.py REC.csv OUT.csv W``
"""

from __future__ import annotations

import time

t0 = time.perf_counter()
import json  # noqa: E402
import sys  # noqa: E402

from bearing_model.cli import analyze as cli  # noqa: E402
from bearing_model.cli import main as _main  # noqa: E402, F401 - what `vfs` imports first


def main() -> int:
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import load_ground_motion
    from bearing_model.analysis.structure import load_structure  # noqa: F401 - as the command
    from bearing_model.io import write_csv
    from bearing_model.spec import load_bearing

    t1 = time.perf_counter()
    rec, out, weight = sys.argv[1], sys.argv[2], float(sys.argv[3])
    spec = load_bearing("table2.3-fps")
    gm = load_ground_motion(rec)
    t2 = time.perf_counter()
    res = run_analysis(spec, gm, weight, None, progress=False)
    t3 = time.perf_counter()
    write_csv(out, res.columns(list(cli.BASE_COLUMNS)))
    print(cli.format_edps(res.edp, res.energy))
    t4 = time.perf_counter()
    print(json.dumps({"imports": t1 - t0, "read": t2 - t1, "solve": t3 - t2, "write": t4 - t3,
                      "solver_loop": res.stats["wall_time_s"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
