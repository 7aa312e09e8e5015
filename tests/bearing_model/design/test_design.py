"""Design tools (issue 7): Tables 3.3, 3.4 and 5.1 of the seed, reduction factors, constraints,
the simplified method with the SCF, and the ``vfs design`` CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bearing_model.design import (
    INCH,
    CoulombBearing,
    DesignError,
    DisplacementSpectrum,
    alpha1_eq35,
    alpha2_fps,
    asce7_16_bm,
    asce7_spectrum,
    backbone,
    design_avfs,
    design_fps,
    loop_properties,
    reduction_factor,
    scf,
    shape_factor,
    simplified_method,
    zeta_eq33,
)
from bearing_model.errors import VFSError
from bearing_model.spec import BearingSpec

# ------------------------------------------------------------------ Tables 3.3 and 3.4 (inches)
# Delta_2 is not printed: r_1 - r_0 = Delta_1 and gamma = 2 give 31 in and 23.2 in.
TABLE_33 = dict(T=3.0, zeta=10.0, alpha2=13.12, gamma=2.0, D2=31.0, R=147.0, r0=23.25, r1=38.75,
                mu1=0.03, mu2=0.37, fps_alpha2=6.37, fps_R=105.0, fps_mu=0.06)
TABLE_34 = dict(T=3.0, zeta=25.0, alpha2=3.59, gamma=2.0, D2=23.2, R=331.0, r0=17.4, r1=29.0,
                mu1=0.09, mu2=0.43, fps_alpha2=2.55, fps_R=145.0, fps_mu=0.10)


def _avfs(tab: dict) -> object:
    return design_avfs(tab["T"], tab["zeta"], tab["alpha2"], tab["gamma"], tab["D2"] * INCH,
                       pad_radius=tab["r0"] * INCH)


@pytest.mark.parametrize("tab", [TABLE_33, TABLE_34], ids=["table3.3", "table3.4"])
def test_avfs_tables_geometry(tab: dict) -> None:
    d = _avfs(tab)
    # R within 1 % of the printed value (147 vs 146.6 in; 331 vs 332.3 in: see docs/design.md)
    assert d.R / INCH == pytest.approx(tab["R"], rel=0.01)
    assert d.r_0 / INCH == pytest.approx(tab["r0"], abs=0.005)
    assert d.r_1 / INCH == pytest.approx(tab["r1"], abs=0.01)
    assert d.r_0 >= d.r_0_lower_bound
    # the pad radius of both tables is 0.75 Delta_2, the tool's default
    d_default = design_avfs(tab["T"], tab["zeta"], tab["alpha2"], tab["gamma"], tab["D2"] * INCH)
    assert d_default.r_0 / INCH == pytest.approx(tab["r0"], abs=0.01)
    # the FPS row: alpha_2 from Eq. 3.6, then the FPS design at the same T_n and Delta_2
    a_fps = alpha2_fps(tab["zeta"] / 100)
    assert round(a_fps, 2) == pytest.approx(tab["fps_alpha2"], abs=0.005)
    f = design_fps(tab["T"], a_fps, tab["D2"] * INCH)
    assert f.R / INCH == pytest.approx(tab["fps_R"], rel=0.01)
    assert round(f.mu, 2) == pytest.approx(tab["fps_mu"], abs=1e-9)


def test_avfs_table33_friction_and_R_typo() -> None:
    d = _avfs(TABLE_33)
    assert round(d.mu_1, 2) == pytest.approx(0.03)
    assert d.mu_2 == pytest.approx(0.37, abs=0.01)
    assert d.R / INCH == pytest.approx(147.0, abs=0.5)
    # the printed Eq. 3.4, R = mu_1 Delta_1/(alpha_1 - 1), is not even a length of that order
    printed = d.mu_1 * d.Delta_1 / (d.alpha_1 - 1) / INCH
    assert printed < 1.0


def test_avfs_table34_mu1_disagreement() -> None:
    d = _avfs(TABLE_34)
    assert d.mu_2 == pytest.approx(0.43, abs=0.01)
    # the equations give mu_1 = 0.073; Table 3.4 prints 0.09 (disagreement, documented)
    assert d.mu_1 == pytest.approx(0.0734, abs=5e-4)
    assert abs(d.mu_1 - TABLE_34["mu1"]) > 0.01
    # ... and the printed R = 331 in follows from 0.073, not from 0.09 (which would give 271 in)
    r_with_009 = d.Delta_1 / (0.09 * (d.alpha_1 - 1)) / INCH
    assert r_with_009 == pytest.approx(271.0, abs=1.0)


def test_eq33_eq35_consistent_and_fps_limit() -> None:
    for a2, g, z in [(13.12, 2.0, 0.10), (3.59, 2.0, 0.25), (8.0, 1.5, 0.12)]:
        a1 = alpha1_eq35(a2, g, z)
        assert zeta_eq33(a1, a2, g) == pytest.approx(z, rel=1e-12)
    # at alpha_2 = 2/(pi zeta) the loop is the FPS line: alpha_1 = 1 + (alpha_2 - 1)/gamma
    z = 0.1
    a2 = alpha2_fps(z)
    assert alpha1_eq35(a2, 2.0, z) == pytest.approx(1 + (a2 - 1) / 2.0, rel=1e-12)


def test_avfs_design_consistency() -> None:
    d = _avfs(TABLE_33)
    # T_n from Eq. 3.2 and the piecewise-linear forces
    assert 2 * math.pi * math.sqrt(d.Delta_2 / (d.V2_over_W * 9.80665)) == pytest.approx(3.0)
    assert d.V1_over_W == pytest.approx(d.mu_1 + d.Delta_1 / d.R, rel=1e-12)
    # the fitted closed-form backbone stays within 5 % of V_2 of the piecewise-linear model
    assert d.fit_max_over_V2 < 0.05
    # closed-form damping and period within 10 % / 3 % of the design targets
    assert d.zeta_closed_form_pct == pytest.approx(10.0, rel=0.10)
    assert d.T_closed_form == pytest.approx(3.0, rel=0.03)
    # the least-squares mu_2 is the minimiser: perturbing it raises the L2 error
    r = np.linspace(0, d.Delta_2, 2001)
    from bearing_model.design.avfs import piecewise_linear

    v = piecewise_linear(r, d.mu_1, d.V1_over_W, d.V2_over_W, d.Delta_1, d.Delta_2)

    def err(mu2: float) -> float:
        b = CoulombBearing(d.R, d.r_0, (d.r_1, d.r_2), (d.mu_1, mu2))
        return float(np.sum((backbone(b, r) - v) ** 2))

    assert err(d.mu_2) < err(d.mu_2 + 0.01)
    assert err(d.mu_2) < err(d.mu_2 - 0.01)


def test_avfs_bearing_file_loads_and_matches_element_backbone() -> None:
    d = _avfs(TABLE_33)
    bd = d.to_bearing_dict("table3.3-avfs")
    spec = BearingSpec.from_dict(json.loads(json.dumps(bd)))
    assert spec.rings[1].friction.mu_high == pytest.approx(d.mu_2)
    assert spec.meta["design"]["mu_2"] == pytest.approx(d.mu_2)
    for key in ("mu_1", "mu_2", "R", "r_0", "r_1", "r_2", "alpha_1", "zeta_pct", "Delta_1"):
        assert key in bd["design"]
    # design backbone (N = W) vs the element's closed form (N of Eq. 2.29): equal to first order
    from bearing_model.multilinear import backbone_force

    u = np.array([0.01, 0.05, 0.1])
    f_el = backbone_force(spec, u, 1.0)
    f_design = backbone(d.bearing(), u)
    assert np.allclose(f_el, f_design, rtol=0.01)


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(alpha2=5.0), "alpha2"),  # below 2/(pi zeta) = 6.37
        (dict(alpha2=40.0, gamma=1.3), "R"),  # alpha_1 < 1
        (dict(alpha2=13.12, gamma=1.3), "mu_2"),  # mu_2 > 50 %
        (dict(alpha2=100.0, gamma=2.0), "mu_1"),  # mu_1 < 1 %
        (dict(gamma=1.0), "gamma"),
        (dict(pad_radius=0.05), "pad_radius"),
        (dict(damping=0.1), "damping"),
        (dict(period=-3.0), "period"),
    ],
)
def test_avfs_constraints_name_the_quantity(kw: dict, field: str) -> None:
    args = dict(period=3.0, damping=10.0, alpha2=13.12, gamma=2.0,
                design_displacement=31 * INCH)
    pad = kw.pop("pad_radius", None)
    args.update(kw)
    with pytest.raises(DesignError) as ei:
        design_avfs(args["period"], args["damping"], args["alpha2"], args["gamma"],
                    args["design_displacement"], pad_radius=pad)
    assert ei.value.field == field
    assert str(ei.value).startswith(field)
    assert isinstance(ei.value, VFSError)


# ----------------------------------------------------------------------------- Table 5.1
T51 = [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
TABLE_51 = {
    "MCE": [(0.84, 9.0, 0.15), (1.49, 6.7, 0.20), (2.33, 5.4, 0.25), (3.35, 4.5, 0.30),
            (4.57, 3.8, 0.35), (5.96, 3.4, 0.40), (7.55, 3.0, 0.45), (9.32, 2.7, 0.50)],
    "UHS": [(0.84, 8.3, 0.14), (1.49, 5.3, 0.16), (2.33, 4.4, 0.20), (3.35, 3.4, 0.23),
            (4.57, 2.9, 0.27), (5.96, 2.4, 0.29), (7.55, 2.2, 0.33), (9.32, 2.0, 0.35)],
    "UHS CB14": [(0.84, 12.9, 0.22), (1.49, 8.3, 0.25), (2.33, 6.8, 0.32), (3.35, 5.4, 0.36),
                 (4.57, 4.6, 0.42), (5.96, 3.7, 0.45), (7.55, 3.4, 0.51), (9.32, 3.0, 0.56)],
    "UHS M9 BAF": [(0.84, 11.7, 0.20), (1.49, 8.4, 0.25), (2.33, 7.5, 0.35), (3.35, 6.6, 0.45),
                   (4.57, 6.0, 0.55), (5.96, 5.4, 0.64), (7.55, 4.8, 0.72), (9.32, 4.2, 0.78)],
}
#: entries where the printed mu and Delta_d disagree beyond rounding (docs/design.md)
TABLE_51_KNOWN_BAD = {("UHS", 5.0)}


def test_table51_R_every_period() -> None:
    for rows in TABLE_51.values():
        for T, (R, _, D) in zip(T51, rows, strict=True):
            # the table used g = 9.81: all R within the printed rounding
            assert design_fps(T, 3.0, D, gravity=9.81).R == pytest.approx(R, abs=0.005 + 1e-9)
            # with standard gravity, 3.5 s gives 4.564 (printed 4.57): within 0.2 %
            assert design_fps(T, 3.0, D).R == pytest.approx(R, rel=0.002)


def test_table51_mu_every_period_within_rounding() -> None:
    bad = set()
    for col, rows in TABLE_51.items():
        for T, (_, mu, D) in zip(T51, rows, strict=True):
            # Delta_d is printed to 0.01 m, mu to 0.1 %: the intervals must overlap
            lo = 100 * design_fps(T, 3.0, D - 0.005, gravity=9.81).mu
            hi = 100 * design_fps(T, 3.0, D + 0.005, gravity=9.81).mu
            if not (lo <= mu + 0.05 and hi >= mu - 0.05):
                bad.add((col, T))
    assert bad == TABLE_51_KNOWN_BAD


def test_fps_from_spectrum_and_zeta() -> None:
    spec = asce7_spectrum(1.5, 0.9)
    f = design_fps(3.0, 3.0, spectrum=spec, rule="ec8-1994")
    assert f.zeta_pct == pytest.approx(200 / (3 * math.pi))  # 21.2 %, Eq. 6.1 (not Eq. 5.1)
    assert f.Delta_d == pytest.approx(math.sqrt(7 / (2 + f.zeta_pct)) * spec.sd(3.0))
    lp = loop_properties(f.bearing(), f.Delta_d)
    assert lp["T_eff"] == pytest.approx(3.0, rel=1e-6)
    assert 100 * lp["zeta_eff"] == pytest.approx(f.zeta_pct, rel=1e-3)
    assert lp["alpha"] == pytest.approx(3.0, rel=1e-6)
    with pytest.raises(DesignError, match="alpha"):
        design_fps(3.0, 1.0, 0.3)
    with pytest.raises(DesignError, match="design_displacement"):
        design_fps(3.0, 3.0)


# --------------------------------------------------------------------- reduction factors
def test_reduction_factors() -> None:
    for rule in ("ec8-1994", "ec8-2004", "asce7-16"):
        assert reduction_factor(5.0, rule) == pytest.approx(1.0)
    assert reduction_factor(25.0, "ec8-1994") == pytest.approx(math.sqrt(7 / 27))
    assert reduction_factor(25.0, "ec8-2004") == pytest.approx(math.sqrt(10 / 30))
    assert asce7_16_bm(2.0) == 0.8 and asce7_16_bm(1.0) == 0.8
    assert asce7_16_bm(10.0) == 1.2 and asce7_16_bm(20.0) == 1.5
    assert asce7_16_bm(25.0) == pytest.approx(1.6)  # interpolated
    assert asce7_16_bm(40.0) == 1.9 and asce7_16_bm(60.0) == 2.0
    assert reduction_factor(25.0, "asce7-16") == pytest.approx(1 / 1.6)
    # ordering of Fig. 6.1: EC8-1994 reduces most, ASCE 7-16 least
    for z in (10.0, 20.0, 30.0):
        assert (reduction_factor(z, "ec8-1994") < reduction_factor(z, "ec8-2004")
                < reduction_factor(z, "asce7-16"))
    with pytest.raises(DesignError, match="rule"):
        reduction_factor(10.0, "nzs")
    # Tables 3.3/3.4 imply Delta_2(25 %)/Delta_2(10 %) = 23.2/31 = 0.748, the ASCE B_M ratio
    assert asce7_16_bm(10) / asce7_16_bm(25) == pytest.approx(23.2 / 31, abs=0.005)


# ------------------------------------------------------------------ SS_d, SCF, simplified
def test_shape_factor_linear_and_scale_free() -> None:
    T = np.linspace(0, 6, 61)
    lin = DisplacementSpectrum(T, 0.1 * T)
    assert shape_factor(lin, 3.0) == pytest.approx(1.0)
    bulge = DisplacementSpectrum(T, 0.3 * np.sin(np.pi * T / 12))  # concave: above its chord
    assert shape_factor(bulge, 3.0) > 1.0
    assert shape_factor(bulge.scaled(7.0), 3.0) == pytest.approx(shape_factor(bulge, 3.0))
    convex = DisplacementSpectrum(T, 0.02 * T**2)
    assert shape_factor(convex, 3.0) == pytest.approx(2 / 3, rel=1e-3)


def test_scf_rules() -> None:
    # EC8-1994 form: unity for a linear spectrum (SS_d = 1), increasing with SS_d
    assert scf(1.0, 3.0, "ec8-1994") == pytest.approx(1.0)
    for rule in ("ec8-1994", "ec8-2004", "asce7-16"):
        assert scf(1.2, 3.0, rule) > scf(0.8, 3.0, rule)
    # Eq. 6.8 and 6.9 as printed
    a, s = 3.0, 0.9
    e68 = math.exp(-(0.33 * a - 2.44) * s + 0.30 * a - 2.02)
    e69 = math.exp(-(0.41 * a - 2.82) * s + 0.32 * a - 2.07)
    assert scf(s, a, "ec8-2004") == pytest.approx(e68)
    assert scf(s, a, "asce7-16") == pytest.approx(e69)


@pytest.mark.parametrize("rule", ["ec8-1994", "ec8-2004", "asce7-16"])
def test_simplified_method_converges_to_ddbd_for_fps(rule: str) -> None:
    spec = asce7_spectrum(1.5, 0.9)
    f0 = design_fps(3.0, 3.0, spectrum=spec, rule=rule)
    # a stroke of 2 Delta_d leaves room for the SCF-corrected displacement
    f = design_fps(3.0, 3.0, spectrum=spec, rule=rule, outer_radius=f0.r_0 + 2 * f0.Delta_d)
    bd = f.to_bearing_dict()
    res = simplified_method(bd, spec, rule=rule, scf_mode="off")
    assert res["D"] == pytest.approx(f.Delta_d, rel=1e-5)
    assert res["T_eff"] == pytest.approx(3.0, rel=1e-5)
    assert res["alpha"] == pytest.approx(3.0, rel=1e-4)
    post = simplified_method(bd, spec, rule=rule, scf_mode="post")
    assert post["D"] == pytest.approx(post["D_converged"] * post["SCF"])
    assert 0.9 < post["SS_d"] < 1.1  # the code spectrum is nearly linear up to T_n
    it = simplified_method(bd, spec, rule=rule, scf_mode="iterate")
    assert it["D"] == pytest.approx(it["D_code"] * it["SCF"], rel=1e-5)


def test_simplified_method_on_avfs_and_record() -> None:
    d = _avfs(TABLE_33)
    spec = asce7_spectrum(1.5, 0.9)
    res = simplified_method(d.to_bearing_dict(), spec, rule="asce7-16")
    lp = loop_properties(d.bearing(), res["D_converged"])
    assert res["D_converged"] == pytest.approx(
        reduction_factor(100 * lp["zeta_eff"], "asce7-16") * spec.sd(lp["T_eff"]), rel=1e-5)
    from bearing_model.analysis.groundmotion import synthetic

    gm = synthetic(duration=20.0, dt=0.01, pga=4.0, seed=3)
    rec = DisplacementSpectrum.from_record(gm.dt, gm.ag_x)
    f = design_fps(2.5, 3.0, spectrum=rec, outer_radius=1.0)
    out = simplified_method(f.to_bearing_dict(), rec, scf_mode="post")
    assert out["iterations"] >= 1 and out["D"] > 0 and out["SS_d"] > 0


# --------------------------------------------------------------------------------- CLI
def _vfs(*argv: str) -> int:
    from bearing_model.cli import main

    return main(list(argv))


def test_cli_avfs_writes_loadable_bearing(tmp_path) -> None:
    out = tmp_path / "avfs.json"
    rc = _vfs("design", "avfs", "--period", "3", "--damping", "10", "--alpha2", "13.12",
              "--gamma", "2", "--design-displacement", str(31 * INCH), "--weight", "1e6",
              "--out", str(out))
    assert rc == 0
    data = json.loads(out.read_text())
    spec = BearingSpec.from_dict(data)
    assert spec.radius_of_curvature / INCH == pytest.approx(146.6, abs=0.1)
    assert data["design"]["mu_2"] == pytest.approx(0.371, abs=0.001)
    assert data["design"]["V2_N"] == pytest.approx(0.3522e6, rel=1e-3)


def test_cli_fps_and_simplified(tmp_path) -> None:
    f = tmp_path / "fps.json"
    assert _vfs("design", "fps", "--period", "3", "--alpha", "3", "--design-displacement",
                "0.3", "--out", str(f)) == 0
    assert json.loads(f.read_text())["design"]["R"] == pytest.approx(3.353, abs=1e-3)
    f2 = tmp_path / "fps2.json"
    assert _vfs("design", "fps", "--period", "3", "--alpha", "3", "--sds", "1.5", "--sd1", "0.9",
                "--rule", "asce7-16", "--out", str(f2)) == 0
    s = tmp_path / "s.json"
    assert _vfs("design", "simplified", "--bearing", str(f2), "--sds", "1.5", "--sd1", "0.9",
                "--rule", "asce7-16", "--scf", "post", "--out", str(s)) == 0
    sim = json.loads(s.read_text())["design"]["simplified"]
    assert sim["D_converged"] == pytest.approx(
        json.loads(f2.read_text())["design"]["Delta_d"], rel=1e-5)
    BearingSpec.from_dict(json.loads(s.read_text()))
    s2 = tmp_path / "s2.json"
    assert _vfs("design", "simplified", "--period", "2.5", "--alpha", "3", "--sds", "1.5",
                "--sd1", "0.9", "--scf", "iterate", "--out", str(s2)) == 0


@pytest.mark.parametrize(
    "argv, option",
    [
        (["avfs", "--period", "3", "--damping", "10", "--alpha2", "5", "--gamma", "2",
          "--design-displacement", "0.78"], "--alpha2"),
        (["avfs", "--period", "3", "--damping", "10", "--alpha2", "13", "--gamma", "2",
          "--design-displacement", "0.78", "--pad-radius", "0.1"], "--pad-radius"),
        (["avfs", "--period", "nan", "--damping", "10", "--alpha2", "13", "--gamma", "2",
          "--design-displacement", "0.78"], "--period"),
        (["fps", "--period", "3", "--alpha", "3"], "--design-displacement"),
        (["fps", "--period", "3", "--alpha", "0.5", "--design-displacement", "0.3"], "--alpha"),
        (["fps", "--period", "3", "--alpha", "3", "--sds", "1.5"], "--sd1"),
        (["simplified", "--period", "3", "--sds", "1.5", "--sd1", "0.9"], "--alpha"),
    ],
)
def test_cli_bad_input_names_option_and_writes_nothing(tmp_path, capsys, argv, option) -> None:
    out = tmp_path / "x.json"
    rc = _vfs("design", *argv, "--out", str(out))
    assert rc == 2
    err = capsys.readouterr().err
    assert option in err and err.count("\n") == 1
    assert not out.exists()


def test_cli_avfs_from_code_spectrum(tmp_path) -> None:
    out = tmp_path / "avfs_spec.json"
    assert _vfs("design", "avfs", "--period", "3", "--damping", "25", "--alpha2", "3.59",
                "--gamma", "2", "--sds", "1.5", "--sd1", "0.9", "--out", str(out)) == 0
    des = json.loads(out.read_text())["design"]
    sd5 = asce7_spectrum(1.5, 0.9).sd(3.0)
    assert des["rule"] == "asce7-16" and des["eta"] == pytest.approx(1 / 1.6)
    assert des["Delta_2"] == pytest.approx(sd5 / 1.6)
    bad = tmp_path / "bad.json"
    assert _vfs("design", "avfs", "--period", "3", "--damping", "25", "--alpha2", "3.59",
                "--gamma", "2", "--design-displacement", "0.4", "--sds", "1.5", "--sd1", "0.9",
                "--out", str(bad)) == 2
    assert not bad.exists()


def test_avfs_mu2_with_element_backbone() -> None:
    # fitting against the element's backbone (N of Eq. 2.29) lowers mu_2: 0.325 (Table 3.3,
    # printed 0.37 = the N = W fit) and 0.426 (Table 3.4, printed 0.43)
    d3 = design_avfs(3, 10, 13.12, 2, 31 * INCH, pad_radius=23.25 * INCH, normal_force="eq2.29")
    d4 = design_avfs(3, 25, 3.59, 2, 23.2 * INCH, pad_radius=17.4 * INCH, normal_force="eq2.29")
    assert d3.mu_2 == pytest.approx(0.325, abs=0.005)
    assert d4.mu_2 == pytest.approx(0.426, abs=0.005)
    assert d3.fit_max_over_V2 < 0.05 and d4.fit_max_over_V2 < 0.05
    with pytest.raises(DesignError, match="normal_force"):
        design_avfs(3, 10, 13.12, 2, 0.78, normal_force="other")


def test_designed_avfs_runs_in_the_element() -> None:
    """The designed bearing file drives the element: one cycle to +-Delta_2 reaches V_2 within
    5 % (the element's N of Eq. 2.29 adds ~4 %) and a loop damping near zeta_eff."""
    from bearing_model import simulate

    d = design_avfs(3.0, 25.0, 3.59, 2.0, 0.42)
    spec = BearingSpec.from_dict(d.to_bearing_dict())
    t = np.linspace(0.0, 4.0, 2001)
    ux = d.Delta_2 * np.sin(2 * np.pi * t / 4.0)
    out = simulate(spec, t, ux, W=1.0e6)
    i = int(np.argmax(ux))
    assert out["Fx"][i] / 1.0e6 == pytest.approx(d.V2_over_W, rel=0.05)
    e_d = float(np.sum(0.5 * (out["Fx"][1:] + out["Fx"][:-1]) * np.diff(ux))) / 1.0e6
    zeta = e_d / (2 * math.pi * d.V2_over_W * d.Delta_2)
    assert 100 * zeta == pytest.approx(25.0, rel=0.1)
