"""Acceptance: rigid mass on an FPS-equivalent bearing (equal rings) against OpenSees'
singleFPBearing (Newmark average acceleration, same dt): peak displacement within 2 %,
displacement-history RMS error over the peak below 3 %, on a sine and on El Centro 1940."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bearing_model import BearingSpec, load_bearing
from bearing_model.analysis import opensees_rigid_mass, run_analysis
from bearing_model.analysis.groundmotion import G, GroundMotion, read_csv

pytest.importorskip("openseespy")

DATA = Path(__file__).resolve().parents[3] / "data" / "ground_motions"
W = 80e3


def _equal_rings(spec: BearingSpec) -> BearingSpec:
    """The Table 2.3 FPS written as a three-ring VFS with identical rings."""
    d = spec.to_dict()
    f = d["rings"][0]["friction"]
    r0 = d["pad_radius"]
    rs = d["rings"][0]["outer_radius"]
    d["rings"] = [{"outer_radius": x, "friction": f} for x in (r0, 0.5 * (r0 + rs), rs)]
    return BearingSpec.from_dict(d)


def _records():
    t = np.arange(0.0, 12.0 + 1e-9, 0.005)
    elc = read_csv(DATA / "elcentro1940_array9_180.csv")
    return {
        "sine-0.2g-1.5s": GroundMotion(0.005, 0.2 * G * np.sin(2 * np.pi * t / 1.5)),
        "sine-0.1g-2.5s": GroundMotion(0.005, 0.1 * G * np.sin(2 * np.pi * t / 2.5)),
        "elcentro": elc,
        "elcentro-x2": elc.scaled(2.0),
    }


@pytest.mark.integration
@pytest.mark.parametrize("rec", list(_records()))
def test_rigid_mass_matches_opensees_single_fp(rec):
    base = load_bearing("table2.3-fps")
    spec = _equal_rings(base)
    gm = _records()[rec]
    ours = run_analysis(spec, gm, W)
    ref = opensees_rigid_mass(
        base.rings[0].friction.to_dict(), base.radius_of_curvature, base.k_initial(W), W, gm
    )
    u, uo = ours.history["ux"], ref["ux"]
    peak, peak_o = np.max(np.abs(u)), np.max(np.abs(uo))
    assert peak == pytest.approx(peak_o, rel=0.02)
    assert np.sqrt(np.mean((u - uo) ** 2)) / peak_o < 0.03
    assert ours.edp["peak_base_shear"] == pytest.approx(np.max(np.abs(ref["Fx"])), rel=0.02)
    assert ours.energy["residual_over_input"] < 0.01
    assert peak < spec.stroke  # the comparison is meaningful inside the sliding surface


@pytest.mark.integration
def test_velocity_dependent_friction_matches_opensees_veldependent():
    """Mokha law (mu_max 7 %, ratio 0.5, alpha 20 s/m) vs OpenSees VelDependent: exercises the
    velocity tangent cxx in the Newton Jacobian."""
    d = {
        "radius_of_curvature": 4.5,
        "pad_radius": 0.1,
        "rings": [
            {
                "outer_radius": 0.45,
                "friction": {"law": "mokha", "mu_max": 0.07, "mu_ratio": 0.5, "alpha": 20.0},
            }
        ],
        "activation_displacement": 1e-5,
    }
    spec = BearingSpec.from_dict(d)
    Wm = 1e6
    gm = _records()["elcentro"].scaled(1.5)
    ours = run_analysis(spec, gm, Wm)
    ref = opensees_rigid_mass(d["rings"][0]["friction"], 4.5, spec.k_initial(Wm), Wm, gm)
    peak_o = np.max(np.abs(ref["ux"]))
    assert np.max(np.abs(ours.history["ux"])) == pytest.approx(peak_o, rel=0.02)
    assert np.sqrt(np.mean((ours.history["ux"] - ref["ux"]) ** 2)) / peak_o < 0.03
    assert ours.energy["residual_over_input"] < 0.01
