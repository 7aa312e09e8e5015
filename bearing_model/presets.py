"""The seed's bearings as named presets (SI units; inches converted at 0.0254 m/in).

- ``table2.2-vfs``: Table 2.2 "true behaviour" three-ring VFS (Coulomb).
- ``table2.3-fps``: Table 2.3 FPS baseline (beta = 1), one ring of radius r_s.
- ``table2.4-beta_m1.0`` ... ``table2.4-beta_0.5``: Table 2.4 VFS sets (beta = -1, -0.5, 0, 0.5).
- ``table2.5-group1-proto1``, ``table2.5-group1-proto2``, ``table2.5-group2``: Table 2.5 tested
  prototypes with the Mokha law fitted in Sec. 2.4 (mu_ratio 0.5, alpha 20 s/m).
- ``table4.3-device1`` ... ``device3``: Table 4.3 three-ring models of the Type #1 CSS devices
  (extra stroke); R = 3.0 m from Table 4.1 (the seed gives no R in Table 4.3).
- ``table2.5-group2-ptv``: the Table 2.5 group 2 prototype with friction that depends on pressure,
  temperature and velocity (issue 17; Kumar et al. 2015): mu_ref = the Mokha fit's mu_max,
  rate = its alpha (20 s/m: with the pressure and temperature factors off the law is that Mokha
  law), p_ref 25 MPa (the EUCENTRE-style test), stainless-steel surface (diffusivity
  1.444e-5 m^2/s, conductivity 18 W/(m K), Kumar's values), 20 degC at the start.
"""

from __future__ import annotations

from typing import Any

from .units import INCH

IN = INCH  #: metres per inch (the name the preset tables use)
ACT = 1e-5  #: activation displacement 0.01 mm (Sec. 3.3, after Constantinou et al. 1999)


def _coulomb(mu: float) -> dict[str, Any]:
    return {"law": "coulomb", "mu": mu}


def _mokha(mu_max: float) -> dict[str, Any]:
    return {"law": "mokha", "mu_max": mu_max, "mu_ratio": 0.5, "alpha": 20.0}


#: stainless steel of the sliding surface (Kumar et al. 2015) [m^2/s], [W/(m K)]
STEEL_DIFFUSIVITY, STEEL_CONDUCTIVITY = 1.444e-5, 18.0


def _ptv(mu_ref: float, p_ref: float = 25e6, rate: float = 20.0) -> dict[str, Any]:
    return {"law": "ptv", "mu_ref": mu_ref, "p_ref": p_ref, "rate": rate,
            "diffusivity": STEEL_DIFFUSIVITY, "conductivity": STEEL_CONDUCTIVITY,
            "temperature0": 20.0}


def _bearing(
    name: str, desc: str, R: float, r0: float, radii: list[float], frictions: list
) -> dict:
    return {
        "name": name,
        "description": desc,
        "radius_of_curvature": R,
        "pad_radius": r0,
        "rings": [
            {"outer_radius": r, "friction": f} for r, f in zip(radii, frictions, strict=True)
        ],
        "activation_displacement": ACT,
    }


PRESETS: dict[str, dict[str, Any]] = {}

PRESETS["table2.2-vfs"] = _bearing(
    "table2.2-vfs",
    "Seed Table 2.2, true-behaviour VFS (Coulomb); its multi-linear equivalent (Sec. 2.3.1) "
    "has mu 5 %, R_eq 4.16 m",
    8.33,
    0.08,
    [0.08, 0.24, 0.40],
    [_coulomb(0.05), _coulomb(0.07), _coulomb(0.09)],
)
PRESETS["table2.3-fps"] = _bearing(
    "table2.3-fps",
    "Seed Table 2.3, FPS baseline (beta 1): mu 5 %, R 120 in, r0 6 in, r_s 20 in (Coulomb)",
    120 * IN,
    6 * IN,
    [20 * IN],
    [_coulomb(0.05)],
)
for beta, label, mus, R_in in (
    (-1.0, "m1.0", (0.05, 0.12, 0.18), 100000.0),
    (-0.5, "m0.5", (0.05, 0.11, 0.14), 480.0),
    (0.0, "0.0", (0.05, 0.09, 0.11), 240.0),
    (0.5, "0.5", (0.05, 0.07, 0.08), 160.0),
):
    key = f"table2.4-beta_{label}"
    PRESETS[key] = _bearing(
        key,
        f"Seed Table 2.4, VFS with beta = {beta} (Coulomb), r0 6 in, rings 6/12/20 in, R {R_in} in",
        R_in * IN,
        6 * IN,
        [6 * IN, 12 * IN, 20 * IN],
        [_coulomb(m) for m in mus],
    )
for key, r0, r1 in (
    ("table2.5-group1-proto1", 0.125, 0.15),
    ("table2.5-group1-proto2", 0.125, 0.225),
    ("table2.5-group2", 0.100, 0.150),
):
    PRESETS[key] = _bearing(
        key,
        "Seed Table 2.5 tested prototype; Mokha law of Sec. 2.4 (mu_ratio 0.5, alpha 20 s/m)",
        4.5,
        r0,
        [r1, 0.45],
        [_mokha(0.070), _mokha(0.092)],
    )
for dev, mu1, mu2 in ((1, 0.05, 0.12), (2, 0.03, 0.12), (3, 0.01, 0.07)):
    key = f"table4.3-device{dev}"
    PRESETS[key] = _bearing(
        key,
        f"Seed Table 4.3, Type #1 device {dev} extra-stroke model (Coulomb); R 3.0 m (Table 4.1)",
        3.0,
        0.13,
        [0.38, 0.45, 1.0],
        [_coulomb(mu1), _coulomb(mu2), _coulomb(0.001)],
    )
PRESETS["table2.5-group2-ptv"] = _bearing(
    "table2.5-group2-ptv",
    "Seed Table 2.5 group 2 with PTV friction (Kumar 2015): mu_ref 0.070/0.092, rate 20 s/m, "
    "p_ref 25 MPa, stainless-steel surface",
    4.5,
    0.100,
    [0.150, 0.45],
    [_ptv(0.070), _ptv(0.092)],
)
