"""Cost of the PTV law (issue 17) against Mokha in the compiled kernel, and the heat solution's
error against Kumar's closed form.

    .venv/bin/python benchmarks/bench_ptv.py [--steps 100000]

1. ``fast.run_history`` per step: the Table 2.5 group 2 prototype with its Mokha law and with
   the PTV law (``table2.5-group2-ptv``), unidirectional harmonic at 1 kHz, for histories of
   steps/10 and steps rows (the heat convolution is recursive: the cost per step must not grow
   with the history's length);
2. the recursive heat solution (14 exponentials + a direct term) for a constant flux against
   2 q sqrt(D t / pi)/k from 1 ms to 3 h: worst relative error per decade.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bearing_model import fast, load_bearing  # noqa: E402
from bearing_model.element import Params  # noqa: E402
from bearing_model.friction import HEAT_STATE, heat_step, heating_closed_form  # noqa: E402


def per_step(name: str, n: int, chunks: int, repeat: int = 5) -> tuple[float, float]:
    """Seconds per step of ``fast.run_history`` over the first and the last of ``chunks``
    consecutive chunks of ``n`` steps (the state carried from chunk to chunk, so that the last
    chunk runs after ``(chunks - 1) n`` steps of history), best of ``repeat`` passes."""
    spec = load_bearing(name)
    p = Params(spec, spec.k_initial(785e3))
    dt = 1e-3
    w = 2 * math.pi * 0.5 / 0.3  # +-0.3 m at 0.5 m/s
    t = np.arange(n) * dt
    ux, vx = 0.3 * np.sin(w * t), 0.3 * w * np.cos(w * t)  # whole periods per chunk: n dt w
    z, W, steps = np.zeros(n), np.full(n, 785e3), np.full(n, dt)
    first = last = math.inf
    for _ in range(repeat):
        st = None
        for c in range(chunks):
            t0 = time.perf_counter()
            _, st, (code, _r, _v) = fast.run_history(p, ux, z, vx, z, W, st, steps)
            el = time.perf_counter() - t0
            assert code == fast.OK
            if c == 0:
                first = min(first, el)
            elif c == chunks - 1:
                last = min(last, el)
    return first / n, last / n


def heat_errors() -> list[tuple[float, float, float]]:
    D, K, q = 1.444e-5, 18.0, 1e6
    scale = math.sqrt(D / math.pi) / K
    rows = []
    for lo in range(-3, 4):
        dt = 10.0**lo / 100
        st = (0.0,) * HEAT_STATE
        worst = 0.0
        tt = 0.0
        for _ in range(1000):
            st = heat_step(st, q, dt, scale)
            tt += dt
            if tt >= 10.0**lo:
                worst = max(worst, abs(st[0] / heating_closed_form(q, tt, D, K) - 1.0))
        rows.append((10.0**lo, 10.0 * 10.0**lo, worst))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    a = ap.parse_args()
    if fast.kernel_library() is None:
        sys.exit("the compiled kernel is not built")
    n, chunks = 10_000, max(2, a.steps // 10_000)
    print(f"kernel run_history, unidirectional, ns per step (best of 5), chunks of {n} steps, "
          f"first chunk / after {(chunks - 1) * n} steps of history:")
    res = {}
    for name in ("table2.5-group2", "table2.5-group2-ptv"):
        f, last = res[name] = per_step(name, n, chunks)
        print(f"  {name:22s} {f * 1e9:7.1f} / {last * 1e9:7.1f}  (ratio {last / f:.2f})")
    (mf, ml), (pf, pl) = res["table2.5-group2"], res["table2.5-group2-ptv"]
    print(f"  PTV / Mokha: {pf / mf:.2f} (first chunk), {pl / ml:.2f} (last)")
    print("heat solution vs 2 q sqrt(D t/pi)/k (constant flux, 100 steps a decade):")
    for t0, t1, e in heat_errors():
        print(f"  t in [{t0:g}, {t1:g}] s: max relative error {e * 100:.3f} %")


if __name__ == "__main__":
    main()
