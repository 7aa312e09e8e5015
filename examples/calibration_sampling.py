"""The spread of the fit over independent simulated-rig tests of one specimen against the
parametric bootstrap's, the check behind docs/calibration.md's "Parametric bootstrap".

    .venv/bin/python examples/calibration_sampling.py [--specimen 1000] [--tests 100]
        [--bootstrap 60] [--bootstrapped 5]

The specimen is drawn as in ``examples/calibration_coverage.py`` (its ``--seed`` + index). The
simulated rig (``synthetic_rig_log``: platen inertia, rig friction, sensor noise) runs ``--tests``
times with new noise seeds; each test is compensated as a rig log is (``rig_force``) and fitted.
Prints per parameter the spread (sd) and mean error of those fits, and, over the first
``--bootstrapped`` tests, the mean bootstrap se and bias: the bootstrap is right where its se
matches the sd and its bias the mean error (within their sampling errors, sd/sqrt(2 tests) and
sd/sqrt(tests)).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from calibration_coverage import NAMES, W0, spec

from bearing_model.calibration import Record, fit, harmonic_protocol, synthetic_rig_log
from bearing_model.calibration.rig_effects import compensation_effects, rig_force
from bearing_model.io.rig_log import EUCENTRE_SIM_EFFECTS

PROTOCOL = harmonic_protocol(0.3, 0.5, 3)
START = spec(0.07, 0.5, 20.0)


def truth(seed: int) -> dict[str, float]:
    """The specimen of ``calibration_coverage.one(seed)``."""
    rng = np.random.default_rng(seed)
    out = dict(zip(("mu_ratio", "alpha"), (rng.uniform(0.3, 0.8), rng.uniform(10.0, 100.0)),
                   strict=True))
    out["mu_max[0]"] = rng.uniform(0.02, 0.12)
    return out


def rig_test(true: dict[str, float], seed: int) -> Record:
    """One test on the simulated rig with noise seed ``seed``, compensated as a rig log is."""
    m = synthetic_rig_log(None, spec(true["mu_max[0]"], true["mu_ratio"], true["alpha"]),
                          PROTOCOL, weight=W0, seed=seed)
    eff = EUCENTRE_SIM_EFFECTS
    rx, ry = rig_force(eff, m["t"], m["vx"], m["vy"], m["W"])
    return Record(t=m["t"], ux=m["ux"], uy=m["uy"], vx=m["vx"], vy=m["vy"], W=m["W"],
                  Fx=m["Fx"] - rx, Fy=m["Fy"] - ry, weight=W0, cycle=PROTOCOL["cycle"],
                  meta={"compensation": {"compensated": True,
                                         "effects": compensation_effects(eff)}})


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--specimen", type=int, default=1000)
    ap.add_argument("--tests", type=int, default=100)
    ap.add_argument("--bootstrap", type=int, default=60)
    ap.add_argument("--bootstrapped", type=int, default=5)
    a = ap.parse_args()
    t0 = time.perf_counter()
    true = truth(a.specimen)
    fits, se, bias = [], [], []
    for k in range(a.tests):
        nb = a.bootstrap if k < a.bootstrapped else 0
        res = fit(rig_test(true, 10_000 * a.specimen + k), START, per_cycle=False,
                  bootstrap=nb, bootstrap_seed=1_000_000 + k)
        fits.append([res.params[n] for n in NAMES])
        if res.bootstrap:
            se.append([res.bootstrap["se"][n] for n in NAMES])
            bias.append([res.bootstrap["bias"][n] for n in NAMES])
    f = np.asarray(fits)
    sd = f.std(axis=0, ddof=1)
    print(f"specimen {a.specimen}: {a.tests} tests, {a.bootstrap} refits in each of the first "
          f"{a.bootstrapped} ({time.perf_counter() - t0:.0f} s)")
    for j, n in enumerate(NAMES):
        err = (f[:, j].mean() - true[n]) / sd[j]
        line = f"  {n:<10s} true {true[n]:.6g}: fits' sd {sd[j]:.3g}, mean error {err:+.2f} sd"
        if se:
            bse = float(np.mean([s[j] for s in se]))
            bb = float(np.mean([b[j] for b in bias])) / sd[j]
            line += f"; bootstrap se {bse:.3g} (sd / se {sd[j] / bse:.2f}), bias {bb:+.2f} sd"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
