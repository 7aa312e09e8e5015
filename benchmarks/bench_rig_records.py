"""The rig log's write path with typed records (issue 27): 100k ``/rig/measurement`` records,
before (a dict literal, as the bridge built them, and the writer's former encoder,
``json.JSONEncoder(...).encode``) and after (``Measurement(...).to_message()`` and the writer's
``compact_json``), serialized (to JSON text) and written (``RigLogWriter.write`` into memory).
Also the records alone against the dict literals, with one encoder (what the records cost).

``python benchmarks/bench_rig_records.py [N] [repeats]``; the runs interleave and the minimum
counts (a shared machine)."""

from __future__ import annotations

import io
import json
import sys
import timeit
from collections.abc import Callable
from typing import Any

from bearing_model.io.rig_log import MEASUREMENT_TOPIC, RigLogWriter, compact_json
from bearing_model.io.rig_records import Measurement

Make = Callable[[int], dict[str, Any]]
Dumps = Callable[[Any], str]
OLD_DUMPS: Dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
NEW_DUMPS: Dumps = compact_json()


def before(S: int) -> dict[str, Any]:
    return {"seq": S, "t": S * 1e-3, "t_rig": S * 1e-3, "ux": 0.1, "uy": 0.0, "vx": 0.2,
            "vy": 0.0, "W": 7.8e5, "Fx": 1.5e4, "Fy": 3.0, "temperature": 21.5, "status": 0,
            "rtt": 1.2e-3, "underruns": 0}


def after(S: int) -> dict[str, Any]:
    return Measurement(seq=S, t=S * 1e-3, t_rig=S * 1e-3, ux=0.1, uy=0.0, vx=0.2, vy=0.0,
                       W=7.8e5, Fx=1.5e4, Fy=3.0, temperature=21.5, status=0, rtt=1.2e-3,
                       underruns=0).to_message()


def serialize(make: Make, dumps: Dumps, n: int) -> None:
    for S in range(n):
        dumps(make(S))


def write(make: Make, dumps: Dumps, n: int) -> None:
    w = RigLogWriter(io.BytesIO(), library="bench")
    w._dumps = dumps  # the encoder under test
    w.start(topics=[MEASUREMENT_TOPIC], time_ns=0)
    for S in range(n):
        w.write(MEASUREMENT_TOPIC, make(S), S)


def main(n: int = 100_000, repeats: int = 10) -> None:
    assert json.loads(OLD_DUMPS(before(3))) == json.loads(NEW_DUMPS(after(3)))
    cases = (("serialize", serialize, OLD_DUMPS, NEW_DUMPS), ("write", write, OLD_DUMPS, NEW_DUMPS),
             ("records only, serialize", serialize, NEW_DUMPS, NEW_DUMPS))
    for name, fn, old, new in cases:
        tb, ta = [], []
        for _ in range(repeats):
            tb.append(timeit.timeit(lambda fn=fn, old=old: fn(before, old, n), number=1))
            ta.append(timeit.timeit(lambda fn=fn, new=new: fn(after, new, n), number=1))
        b, a = min(tb), min(ta)
        print(f"{name} {n} records: before {b * 1e3:.0f} ms ({b / n * 1e6:.2f} us each), "
              f"after {a * 1e3:.0f} ms ({a / n * 1e6:.2f} us each): {100 * (a / b - 1):+.1f} %")


if __name__ == "__main__":
    main(*(int(x) for x in sys.argv[1:3]))
