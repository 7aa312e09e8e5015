"""Cross-check against OpenSees' singleFPBearing (openseespy from PyPI) with all rings equal.

Differences are expected at O((u/R)^2): OpenSees uses N = W + F u/R (no cos term, Eq. 2.29 has
W sqrt(R^2 - r^2)/R) and a single R in both directions (Eq. 2.11 uses R_x = sqrt(R^2 - u_y^2),
R_y = sqrt(R^2 - u_x^2)). The measured differences are recorded in docs/element.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bearing_model import BearingSpec, simulate

pytest.importorskip("openseespylinux")
from bearing_model.analysis.opensees import single_fp_imposed  # noqa: E402

pytestmark = pytest.mark.integration

W = 1.0e6
R = 3.0
DT = 0.002


def _fp(friction: dict, equal_rings: int = 3) -> BearingSpec:
    # an FPS-equivalent VFS: several rings, all with the same friction law
    radii = [0.2, 0.4, 0.8][:equal_rings]
    return BearingSpec.from_dict(
        {
            "radius_of_curvature": R,
            "pad_radius": 0.1,
            "rings": [{"outer_radius": ro, "friction": friction} for ro in radii],
            "activation_displacement": 1e-4,
        }
    )


def _sine(amplitude: float, period: float, cycles: float):
    t = np.arange(0.0, cycles * period + DT / 2, DT)
    w = 2 * math.pi / period
    return (
        t,
        amplitude * np.sin(w * t),
        amplitude * w * np.cos(w * t),
        -amplitude * w * w * np.sin(w * t),
    )


@pytest.mark.parametrize(
    "friction",
    [
        {"law": "coulomb", "mu": 0.06},
        {"law": "vel_dependent", "mu_slow": 0.04, "mu_fast": 0.09, "trans_rate": 25.0},
        {"law": "mokha", "mu_max": 0.08, "mu_ratio": 0.5, "alpha": 20.0},
    ],
    ids=["coulomb", "vel_dependent", "mokha"],
)
def test_unidirectional_sine_matches_single_fp_bearing(friction):
    spec = _fp(friction)
    t, u, v, a = _sine(0.25, 2.0, 2)
    ref = single_fp_imposed(friction, R, spec.k_initial(W), W, DT, u, v, a)
    out = simulate(spec, t, u, W=W, vx=v)
    peak = np.abs(ref["Fx"]).max()
    err = np.abs(out["Fx"] - ref["Fx"]).max() / peak
    assert err < 0.01, err
    # OpenSees' N = W + F u/R; ours (Eq. 2.29) differs by the cos term W (1 - sqrt(R^2-u^2)/R)
    n_opensees = W + ref["Fx"] * u / R
    cos_term = W * (1 - np.sqrt(R**2 - u**2) / R)
    assert np.abs(out["N"] - (n_opensees - cos_term)).max() / W < 1e-3
    assert cos_term.max() / W < 0.004


def test_bidirectional_circular_orbit_matches_single_fp_bearing():
    friction = {"law": "vel_dependent", "mu_slow": 0.04, "mu_fast": 0.08, "trans_rate": 20.0}
    spec = _fp(friction)
    period, A = 2.0, 0.15
    t = np.arange(0.0, 2 * period + DT / 2, DT)
    w = 2 * math.pi / period
    # circle of radius A through the origin, traversed twice
    ux, vx, ax = A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)
    uy, vy, ay = A * (1 - np.cos(w * t)), A * w * np.sin(w * t), A * w * w * np.cos(w * t)
    ref = single_fp_imposed(friction, R, spec.k_initial(W), W, DT, ux, vx, ax, uy, vy, ay)
    out = simulate(spec, t, ux, uy, W=W, vx=vx, vy=vy)
    peak = np.hypot(ref["Fx"], ref["Fy"]).max()
    assert np.abs(out["Fx"] - ref["Fx"]).max() / peak < 0.01
    assert np.abs(out["Fy"] - ref["Fy"]).max() / peak < 0.01
