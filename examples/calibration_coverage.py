"""Coverage of the calibration's 95 % intervals on synthetic specimens with known friction.

    .venv/bin/python examples/calibration_coverage.py [--specimens 16] [--bootstrap 40]

Random Mokha specimens (mu_max 0.02-0.12, mu_ratio 0.3-0.8, alpha 10-100 s/m; seeded), the
eucentre-harmonic protocol (3 cycles, +-0.3 m, 0.5 m/s) through the simulated rig with platen
inertia, rig friction and sensor noise (``bearing_model.calibration.synthetic_rig_log``),
fitted from a start of (0.07, 0.5, 20). Prints, per parameter, how often the true value lies
inside the Jacobian interval (``ci95``) and inside the parametric-bootstrap interval
(``bootstrap.ci95``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from bearing_model import BearingSpec
from bearing_model.calibration import fit, harmonic_protocol, synthetic_rig_log
from bearing_model.calibration import read_calibration_log as read_rig_log

W0 = 785e3  # N: 25 MPa on the 0.1 m pad


def spec(mu_max: float, mu_ratio: float, alpha: float) -> BearingSpec:
    return BearingSpec.from_dict({
        "radius_of_curvature": 4.5, "pad_radius": 0.1, "activation_displacement": 1e-5,
        "rings": [{"outer_radius": 0.45, "friction": {
            "law": "mokha", "mu_max": mu_max, "mu_ratio": mu_ratio, "alpha": alpha}}]})


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--specimens", type=int, default=16)
    ap.add_argument("--bootstrap", type=int, default=40)
    ap.add_argument("--seed", type=int, default=100)
    a = ap.parse_args()
    names = ("mu_max[0]", "mu_ratio", "alpha")
    hit_j = {k: 0 for k in names}
    hit_b = {k: 0 for k in names}
    ratio = {k: [] for k in names}
    start = spec(0.07, 0.5, 20.0)
    with tempfile.TemporaryDirectory() as d:
        for i in range(a.specimens):
            seed = a.seed + i
            rng = np.random.default_rng(seed)
            truth = dict(zip(("mu_ratio", "alpha"), (rng.uniform(0.3, 0.8),
                                                     rng.uniform(10.0, 100.0)), strict=True))
            truth["mu_max[0]"] = rng.uniform(0.02, 0.12)
            path = Path(d) / f"s{seed}.mcap"
            synthetic_rig_log(path, spec(truth["mu_max[0]"], truth["mu_ratio"], truth["alpha"]),
                              harmonic_protocol(0.3, 0.5, 3), weight=W0, seed=seed,
                              bearing_meta=start)
            res = fit(read_rig_log(path).to_record(), start, bootstrap=a.bootstrap,
                      bootstrap_seed=seed)
            row = [f"specimen {seed}:"]
            for k in names:
                lo, hi = res.ci95[k]
                blo, bhi = res.bootstrap["ci95"][k]
                hit_j[k] += lo <= truth[k] <= hi
                hit_b[k] += blo <= truth[k] <= bhi
                ratio[k].append(res.bootstrap["se"][k] / res.stderr[k])
                row.append(f"{k} {res.params[k]:.5g} (true {truth[k]:.5g})")
            print(" ".join(row), f"bootstrap {res.bootstrap['elapsed_s']:.1f} s", flush=True)
    n = a.specimens
    print(f"\n{n} specimens, {a.bootstrap} bootstrap replicates each: true value inside the 95 % "
          "interval")
    for k in names:
        print(f"  {k:<10s} Jacobian {hit_j[k] / n:.0%}   bootstrap {hit_b[k] / n:.0%}   "
              f"(bootstrap se / Jacobian se, median {np.median(ratio[k]):.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
