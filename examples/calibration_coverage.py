"""Coverage of the calibration's 95 % intervals on synthetic specimens with known friction.

    .venv/bin/python examples/calibration_coverage.py [--specimens 16] [--bootstrap 40] [--jobs 2]

Random Mokha specimens (mu_max 0.02-0.12, mu_ratio 0.3-0.8, alpha 10-100 s/m; seeded), the
eucentre-harmonic protocol (3 cycles, +-0.3 m, 0.5 m/s) through the simulated rig with platen
inertia, rig friction and sensor noise (``bearing_model.calibration.synthetic_rig_log``),
fitted from a start of (0.07, 0.5, 20). Prints, per parameter, how often the true value lies
inside the Jacobian interval (``ci95``) and inside the parametric-bootstrap interval
(``bootstrap.ci95``, around the bias-corrected estimate), how often each interval contains the
estimate printed beside it (the raw fit for the Jacobian's, the bias-corrected one for the
bootstrap's), the median |bias| / bootstrap se (how far the raw fit is biased) and, for
comparison, how often the raw fit -+ t(0.975, N-1) bootstrap se holds the truth. Each
specimen's bootstrap has its own seed (1,000,000 + the specimen's), so that no replicate reuses
the noise of the test. ``--json FILE`` writes the per-specimen results too.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import t as student_t

from bearing_model import BearingSpec
from bearing_model.calibration import fit, harmonic_protocol, synthetic_rig_log
from bearing_model.calibration import read_calibration_log as read_rig_log

W0 = 785e3  # N: 25 MPa on the 0.1 m pad


def spec(mu_max: float, mu_ratio: float, alpha: float) -> BearingSpec:
    return BearingSpec.from_dict({
        "radius_of_curvature": 4.5, "pad_radius": 0.1, "activation_displacement": 1e-5,
        "rings": [{"outer_radius": 0.45, "friction": {
            "law": "mokha", "mu_max": mu_max, "mu_ratio": mu_ratio, "alpha": alpha}}]})


NAMES = ("mu_max[0]", "mu_ratio", "alpha")
BOOT_SEED = 1_000_000  # added to the specimen's seed for its bootstrap


def one(seed: int, n_boot: int) -> dict:
    """One specimen (seeded): its truth, the fit's intervals and the bootstrap's."""
    rng = np.random.default_rng(seed)
    truth = dict(zip(("mu_ratio", "alpha"), (rng.uniform(0.3, 0.8), rng.uniform(10.0, 100.0)),
                     strict=True))
    truth["mu_max[0]"] = rng.uniform(0.02, 0.12)
    start = spec(0.07, 0.5, 20.0)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"s{seed}.mcap"
        synthetic_rig_log(path, spec(truth["mu_max[0]"], truth["mu_ratio"], truth["alpha"]),
                          harmonic_protocol(0.3, 0.5, 3), weight=W0, seed=seed,
                          bearing_meta=start)
        # the bootstrap's own seed: with the rig's, a replicate would reuse the test's noise
        res = fit(read_rig_log(path).to_record(), start, bootstrap=n_boot,
                  bootstrap_seed=BOOT_SEED + seed)
    b = res.bootstrap or {}
    return {"seed": seed, "truth": truth, "params": dict(res.params),
            "ci95": {k: tuple(res.ci95[k]) for k in NAMES}, "se": dict(res.stderr),
            "b_ci95": {k: tuple(b["ci95"][k]) for k in NAMES},
            "b_est": {k: b["estimate"][k] for k in NAMES}, "b_se": dict(b["se"]),
            "b_bias": dict(b["bias"]), "elapsed_s": b.get("elapsed_s", 0.0)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--specimens", type=int, default=16)
    ap.add_argument("--bootstrap", type=int, default=40)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--json", type=Path, help="also write the per-specimen results there")
    a = ap.parse_args()
    t0 = time.perf_counter()
    seeds = [a.seed + i for i in range(a.specimens)]
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            rows = list(ex.map(one, seeds, [a.bootstrap] * len(seeds)))
    else:
        rows = [one(s, a.bootstrap) for s in seeds]
    for r in rows:
        print(f"specimen {r['seed']}: " + " ".join(
            f"{k} {r['params'][k]:.5g} (bias-corrected {r['b_est'][k]:.5g}, true "
            f"{r['truth'][k]:.5g})" for k in NAMES) + f" bootstrap {r['elapsed_s']:.1f} s")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    n = len(rows)
    print(f"\n{n} specimens, {a.bootstrap} bootstrap replicates each "
          f"({time.perf_counter() - t0:.0f} s, {a.jobs} jobs): true value inside the 95 % interval")
    for k in NAMES:
        hit_j = sum(r["ci95"][k][0] <= r["truth"][k] <= r["ci95"][k][1] for r in rows)
        hit_b = sum(r["b_ci95"][k][0] <= r["truth"][k] <= r["b_ci95"][k][1] for r in rows)
        own_j = sum(r["ci95"][k][0] <= r["params"][k] <= r["ci95"][k][1] for r in rows)
        own_b = sum(r["b_ci95"][k][0] <= r["b_est"][k] <= r["b_ci95"][k][1] for r in rows)
        raw_in_b = sum(r["b_ci95"][k][0] <= r["params"][k] <= r["b_ci95"][k][1] for r in rows)
        tq = float(student_t.ppf(0.975, a.bootstrap - 1))
        raw_b = sum(abs(r["params"][k] - r["truth"][k]) <= tq * r["b_se"][k] for r in rows)
        ratio = np.median([r["b_se"][k] / r["se"][k] for r in rows])
        bias = np.median([abs(r["b_bias"][k]) / r["b_se"][k] for r in rows])
        print(f"  {k:<10s} Jacobian {hit_j / n:.1%}   bootstrap {hit_b / n:.1%}   "
              f"(estimate inside its own interval: Jacobian {own_j}/{n}, bootstrap {own_b}/{n};"
              f" raw fit inside the bootstrap interval {raw_in_b}/{n}; bootstrap se / Jacobian "
              f"se, median {ratio:.1f}; |bias| / bootstrap se, median {bias:.2f}; the raw fit "
              f"-+ t se: {raw_b / n:.1%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
