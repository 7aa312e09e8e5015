"""The rig log's write path with typed records (issue 27): 100k ``/rig/measurement`` records,
before (a dict literal, as the bridge built them) and after (``Measurement(...).to_message()``),
serialized (the writer's JSON encoder) and written (``RigLogWriter.write`` into memory).

``python benchmarks/bench_rig_records.py [N] [repeats]``; the runs interleave and the minimum
counts (a shared machine)."""

from __future__ import annotations

import io
import json
import sys
import timeit
from collections.abc import Callable
from typing import Any

from bearing_model.io.rig_log import MEASUREMENT_TOPIC, RigLogWriter
from bearing_model.io.rig_records import Measurement

_dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def before(S: int) -> dict[str, Any]:
    return {"seq": S, "t": S * 1e-3, "t_rig": S * 1e-3, "ux": 0.1, "uy": 0.0, "vx": 0.2,
            "vy": 0.0, "W": 7.8e5, "Fx": 1.5e4, "Fy": 3.0, "temperature": 21.5, "status": 0,
            "rtt": 1.2e-3, "underruns": 0}


def after(S: int) -> dict[str, Any]:
    return Measurement(seq=S, t=S * 1e-3, t_rig=S * 1e-3, ux=0.1, uy=0.0, vx=0.2, vy=0.0,
                       W=7.8e5, Fx=1.5e4, Fy=3.0, temperature=21.5, status=0, rtt=1.2e-3,
                       underruns=0).to_message()


def serialize(make: Callable[[int], dict[str, Any]], n: int) -> None:
    for S in range(n):
        _dumps(make(S))


def write(make: Callable[[int], dict[str, Any]], n: int) -> None:
    w = RigLogWriter(io.BytesIO(), library="bench")
    w.start(topics=[MEASUREMENT_TOPIC], time_ns=0)
    for S in range(n):
        w.write(MEASUREMENT_TOPIC, make(S), S)


def main(n: int = 100_000, repeats: int = 10) -> None:
    assert before(3) == after(3)
    for name, fn in (("serialize", serialize), ("write", write)):
        tb, ta = [], []
        for _ in range(repeats):
            tb.append(timeit.timeit(lambda fn=fn: fn(before, n), number=1))
            ta.append(timeit.timeit(lambda fn=fn: fn(after, n), number=1))
        b, a = min(tb), min(ta)
        print(f"{name} {n} records: before {b * 1e3:.0f} ms ({b / n * 1e6:.2f} us each), "
              f"after {a * 1e3:.0f} ms ({a / n * 1e6:.2f} us each): {100 * (a / b - 1):+.1f} %")


if __name__ == "__main__":
    main(*(int(x) for x in sys.argv[1:3]))
