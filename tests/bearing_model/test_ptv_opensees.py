"""The PTV law against openseespy's FPBearingPTV (Kumar et al. 2015), all rings equal, under
imposed harmonics of +-0.3 m (3 cycles): 25 and 50 MPa, 0.1 and 0.5 m/s peak velocity, each
factor alone and all together (issue 17's acceptance). Measured numbers: docs/element.md.

Expected differences: OpenSees' N = W (ours: Eq. 2.29, W cos + F u/R, ~1 % at u/R = 0.1), its
k_T coefficient 0.789 (Kumar's 0.79: 0.13 %), its explicit factors (the previous step's) and its
discrete heat sum (q dt/sqrt(t_j), which misses ~zeta(1/2) sqrt(dt) of the 2 sqrt(t) of the exact
convolution of a piecewise-constant flux that we evaluate).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bearing_model import BearingSpec, simulate

pytest.importorskip("openseespylinux")
from _ptv_opensees import fp_ptv_imposed  # noqa: E402

pytestmark = pytest.mark.integration

R, R0, A = 3.0, 0.1, 0.3
MU, RATE, D, K = 0.06, 100.0, 1.444e-5, 18.0
P_REF = 25e6
SWITCHES = {"p": (True, False, False), "T": (False, True, False), "v": (False, False, True),
            "all": (True, True, True)}


@pytest.mark.parametrize("factors", list(SWITCHES))
@pytest.mark.parametrize("v_peak", [0.1, 0.5])
@pytest.mark.parametrize("mpa", [25, 50])
def test_equal_rings_match_fp_bearing_ptv(mpa, v_peak, factors):
    sw = SWITCHES[factors]
    W = mpa * 1e6 * math.pi * R0**2
    dt = 0.002 if v_peak > 0.2 else 0.004
    T = 2 * math.pi * A / v_peak
    w = 2 * math.pi / T
    t = np.arange(0.0, 3 * T + dt / 2, dt)
    u, v, a = A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)
    law = {"law": "ptv", "mu_ref": MU, "p_ref": P_REF, "rate": RATE, "diffusivity": D,
           "conductivity": K, "pressure": sw[0], "temperature": sw[1], "velocity": sw[2]}
    spec = BearingSpec.from_dict({
        "radius_of_curvature": R, "pad_radius": R0, "activation_displacement": 1e-4,
        "rings": [{"outer_radius": ro, "friction": law} for ro in (0.2, 0.4, 0.8)],
    })
    ref = fp_ptv_imposed(MU, P_REF, RATE, D, K, sw, R, R0, spec.k_initial(W), W, dt, u, v, a)
    assert np.max(np.abs(ref["u"] - u)) < 1e-9  # the imposed slip (basicDeformation[1])
    out = simulate(spec, t, u, W=W, vx=v)
    cycles = np.array_split(np.arange(len(t)), 3)
    for c in cycles:
        pk_ref, pk = np.max(np.abs(ref["Fx"][c])), np.max(np.abs(out["Fx"][c]))
        assert abs(pk / pk_ref - 1.0) < 0.02, (pk, pk_ref)
    peak = np.max(np.abs(ref["Fx"]))
    assert np.sqrt(np.mean((out["Fx"] - ref["Fx"]) ** 2)) / peak < 0.03
    rise_ref = ref["temperature"].max() - 20.0
    rise = out["temperature"].max() - 20.0
    assert rise_ref > 20.0
    assert abs(rise / rise_ref - 1.0) < 0.05, (rise, rise_ref)
    if sw[1]:  # heating lowers the friction from cycle to cycle, as in OpenSees
        drop = [np.max(np.abs(ref["Fx"][c])) for c in cycles]
        ours = [np.max(np.abs(out["Fx"][c])) for c in cycles]
        assert ours[2] < ours[0] and drop[2] < drop[0]
