"""Time-history analysis: integrator, energy balance, stick models, subdivision, multi-linear."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bearing_model import load_bearing
from bearing_model.analysis import MultilinearBearing, make_element, run_analysis
from bearing_model.analysis.groundmotion import G, GroundMotion, read_csv, synthetic
from bearing_model.analysis.spectra import sdof_history
from bearing_model.analysis.structure import Structure, load_structure, uniform_structure
from bearing_model.errors import ConvergenceError, InputError

DATA = Path(__file__).resolve().parents[3] / "data" / "ground_motions"
W = 80e3  # Table 2.3: 18 kips per bearing


class LinearSpring:
    """Linear elastic 'bearing' (+ optional viscous dashpot) with the element interface."""

    def __init__(self, k: float, c: float = 0.0, weight: float = W) -> None:
        self.k, self.c, self.weight = k, c, weight

    def set_trial(self, ux, uy=0.0, vx=0.0, vy=0.0, W=None):
        class R:
            pass

        o = R()
        o.Fx, o.Fy = self.k * ux + self.c * vx, self.k * uy + self.c * vy
        o.kxx = o.kyy = self.k
        o.kxy = o.kyx = 0.0
        o.cxx = o.cyy = self.c
        o.cxy = o.cyx = 0.0
        o.N = o.W = self.weight if W is None else W
        o.mu = 0.0
        o.uplift = False
        return o

    def commit(self):
        pass

    def revert_to_last_commit(self):
        pass

    def get_state(self):
        return {}

    def set_state(self, s):
        pass

    def stored_energy(self, o, ux, uy):
        return 0.5 * self.k * (ux * ux + uy * uy)


@pytest.fixture(scope="module")
def elcentro():
    return read_csv(DATA / "elcentro1940_array9_180.csv")


def test_linear_sdof_converges_to_exact_solution():
    # Newmark average acceleration is second order: error ~ (w dt)^2 / 12 in the period
    gm = synthetic(10.0, 0.002, 2.0, seed=4)
    m = W / G
    T = 1.0
    k = m * (2 * math.pi / T) ** 2
    c = 2 * 0.05 * m * 2 * math.pi / T
    res = run_analysis(None, gm, W, element=LinearSpring(k, c))
    u_ex, _ = sdof_history(gm.dt, gm.ag_x, T, 0.05)
    err = np.max(np.abs(res.history["ux"] - u_ex)) / np.max(np.abs(u_ex))
    assert err < 2e-3
    assert res.energy["residual_over_input"] < 1e-9
    assert res.history["E_bearing_dissipated"][-1] == pytest.approx(
        res.history["E_bearing"][-1] - 0.5 * k * res.history["ux"][-1] ** 2
    )


@pytest.mark.parametrize("bearing", ["table2.3-fps", "table2.2-vfs", "table2.4-beta_m1.0"])
def test_rigid_mass_energy_balance_and_edps(elcentro, bearing):
    res = run_analysis(bearing, elcentro, W)
    e = res.energy
    assert e["residual_over_input"] < 0.01 and e["balance_ok"]
    # friction dissipates most of the input, the rest is kinetic + recoverable at the end
    assert e["E_bearing_dissipated"] > 0.5 * e["E_input"]
    h = res.history
    assert res.edp["peak_displacement"] == pytest.approx(np.max(np.abs(h["ux"])))
    assert res.edp["residual_displacement"] == pytest.approx(abs(h["ux"][-1]))
    assert 0 <= res.edp["residual_over_peak"] <= 1
    assert res.edp["peak_base_shear"] == pytest.approx(np.max(np.abs(h["Fx"])))
    # equilibrium of the rigid mass: m (a + ag) + F = 0 at every output step
    m = W / G
    assert np.max(np.abs(m * (h["ax"] + h["ag_x"]) + h["Fx"])) < 1e-6 * W
    assert res.edp["peak_floor_acceleration"][0] == pytest.approx(
        np.max(np.abs(h["Fx"])) / m, rel=1e-6
    )
    assert res.stats["unconverged_steps"] == 0


def test_bidirectional_with_zero_y_equals_unidirectional(elcentro):
    a = run_analysis("table2.2-vfs", elcentro, W)
    gm2 = GroundMotion(elcentro.dt, elcentro.ag_x, np.zeros(elcentro.n))
    b = run_analysis("table2.2-vfs", gm2, W)
    assert b.meta["bidirectional"]
    assert np.max(np.abs(a.history["ux"] - b.history["ux"])) < 1e-7
    assert np.max(np.abs(b.history["uy"])) < 1e-12


def test_bidirectional_energy_and_orbit():
    gm = synthetic(15.0, 0.01, 0.4 * G, seed=11, bidirectional=True)
    res = run_analysis("table2.2-vfs", gm, W)
    assert res.energy["residual_over_input"] < 0.01
    r = np.hypot(res.history["ux"], res.history["uy"])
    assert res.edp["peak_displacement"] == pytest.approx(np.max(r))
    assert res.edp["peak_displacement_y"] > 0
    # rotated input, rotated response (isotropic bearing)
    th = 0.7
    c, s = math.cos(th), math.sin(th)
    gr = GroundMotion(gm.dt, c * gm.ag_x - s * gm.ag_y, s * gm.ag_x + c * gm.ag_y)
    rr = run_analysis("table2.2-vfs", gr, W)
    assert rr.edp["peak_displacement"] == pytest.approx(res.edp["peak_displacement"], rel=1e-5)


def test_stick_model_with_stiff_stories_approaches_rigid_mass(elcentro):
    st = uniform_structure(3, W / G / 4, 1e12, n_bearings=2)
    res = run_analysis("table2.3-fps", elcentro, None, st)
    rigid = run_analysis("table2.3-fps", elcentro, W, n_bearings=2)
    assert res.meta["weight_per_bearing"] == pytest.approx(W / 2)
    assert res.edp["peak_displacement"] == pytest.approx(rigid.edp["peak_displacement"], rel=1e-3)
    assert res.edp["peak_base_shear"] == pytest.approx(rigid.edp["peak_base_shear"], rel=1e-3)
    assert len(res.edp["peak_floor_acceleration"]) == 4
    assert len(res.edp["peak_interstory_drift"]) == 3
    assert max(res.edp["peak_interstory_drift"]) < 1e-6
    assert res.energy["residual_over_input"] < 0.01


def test_stick_model_drifts_accelerations_and_energy(elcentro):
    m = W / G / 4
    st = Structure(
        floor_masses=(m, m, m),
        story_stiffness=(4e7, 3e7, 2e7),
        base_mass=m,
        n_bearings=1,
        story_heights=(3.66, 3.66, 3.66),
        damping={"type": "stiffness", "ratio": 0.01},
    )
    res = run_analysis("table2.2-vfs", elcentro, W, st)
    h = res.history
    d1 = np.max(np.abs(h["u_floor1_x"] - h["u_floor0_x"]))
    assert res.edp["peak_interstory_drift"][0] == pytest.approx(d1)
    assert res.edp["peak_interstory_drift_ratio"][0] == pytest.approx(d1 / 3.66)
    # story shear of the first story equals k1 x drift; base shear = sum of inertia forces
    inertia = sum(
        mi * h[f"a_floor{i}_x"] for i, mi in enumerate([m, m, m, m])
    )  # absolute accelerations
    damping = h["E_damping"][-1]
    assert damping > 0
    assert np.max(np.abs(inertia + h["Vx"])) < 0.05 * np.max(np.abs(h["Vx"])) + 1e-6 * W
    assert res.edp["peak_floor_acceleration"][0] == pytest.approx(np.max(np.abs(h["a_floor0_x"])))
    assert res.energy["residual_over_input"] < 0.01
    assert res.energy["E_strain"] >= 0


def test_rayleigh_damping_ratios_at_the_chosen_modes():
    st = Structure(
        floor_masses=(1e4, 1e4, 1e4),
        story_stiffness=(3e7, 3e7, 3e7),
        base_mass=1e4,
        damping={"type": "rayleigh", "ratio": 0.02, "modes": [1, 3]},
    )
    from scipy.linalg import eigh

    C = st.damping_matrix()[1:, 1:]
    K = st.stiffness_matrix()[1:, 1:]
    M = st.mass_matrix()[1:, 1:]
    w2, phi = eigh(K, M)
    zeta = [(phi[:, i] @ C @ phi[:, i]) / (2 * math.sqrt(w2[i])) for i in range(3)]
    assert zeta[0] == pytest.approx(0.02)
    assert zeta[2] == pytest.approx(0.02)
    assert zeta[1] < 0.02
    # the isolation slab gets only the stiffness term (no mass-proportional damping of the
    # isolation mode): C[0, 0] = a1 k1 with a1 = 2 z / (w1 + w3)
    w = np.sqrt(w2)
    assert st.damping_matrix()[0, 0] == pytest.approx(2 * 0.02 / (w[0] + w[2]) * 3e7)


def test_structure_file_roundtrip_and_errors(tmp_path):
    st = uniform_structure(
        2,
        1e4,
        2e7,
        n_bearings=4,
        height=3.0,
        damping={"type": "rayleigh", "ratio": 0.01, "modes": [1, 2]},
    )
    p = tmp_path / "s.json"
    import json

    p.write_text(json.dumps(st.to_dict()))
    back = load_structure(p)
    assert back == st
    with pytest.raises(InputError, match="floors\\[0\\].mass"):
        load_structure({"base_mass": 1.0, "floors": [{"stiffness": 1.0}]})
    with pytest.raises(InputError, match="damping.type"):
        load_structure({"base_mass": 1.0, "floors": [], "damping": {"type": "x"}})
    with pytest.raises(InputError, match="unknown key"):
        load_structure({"base_mass": 1.0, "floors": [], "extra": 1})
    with pytest.raises(InputError, match="weight"):
        run_analysis("table2.3-fps", synthetic(2.0, 0.01, 1.0), 2 * st.total_weight, st)


def test_step_subdivision_is_reported_and_harmless(elcentro):
    ref = run_analysis("table2.2-vfs", elcentro, W)
    sub = run_analysis("table2.2-vfs", elcentro, W, max_iter=2)
    assert sub.stats["subdivided_steps"] > ref.stats["subdivided_steps"]
    assert sub.stats["max_subdivision_level"] >= 1
    assert sub.edp["peak_displacement"] == pytest.approx(ref.edp["peak_displacement"], rel=0.01)
    assert sub.energy["residual_over_input"] < 0.01
    with pytest.raises(ConvergenceError):
        run_analysis("table2.2-vfs", elcentro, W, max_iter=1, max_subdivisions=1)
    acc = run_analysis(
        "table2.2-vfs", elcentro, W, max_iter=1, max_subdivisions=1, on_failure="accept"
    )
    assert acc.stats["unconverged_steps"] > 0


def test_vertical_ground_motion_changes_normal_force_and_uplift():
    gm = synthetic(10.0, 0.01, 0.3 * G, seed=2)
    z = np.zeros(gm.n)
    z[300:320] = -1.5 * G  # a downward pulse larger than g: uplift
    gmz = GroundMotion(gm.dt, gm.ag_x, ag_z=z)
    res = run_analysis("table2.3-fps", gmz, W)
    assert res.meta["vertical"]
    assert res.edp["uplift"]
    assert np.all(res.history["N"][305:318] == 0.0)
    assert np.all(res.history["Fx"][305:318] == 0.0)
    res0 = run_analysis("table2.3-fps", gmz, W, vertical=False)
    assert not res0.edp["uplift"]
    assert res.energy["residual_over_input"] < 0.01


def test_progress_callback_and_bad_weight():
    calls = []
    gm = synthetic(5.0, 0.01, 2.0)
    run_analysis("table2.3-fps", gm, W, progress=lambda i, n: calls.append((i, n)))
    assert calls[-1] == (gm.n - 1, gm.n - 1)
    with pytest.raises(InputError, match="weight"):
        run_analysis("table2.3-fps", gm, -1.0)


def _fd_tangent(el, ux, uy, h=1e-7):
    el.revert_to_last_commit()
    o = el.set_trial(ux, uy)
    kx = (el.set_trial(ux + h, uy).Fx - el.set_trial(ux - h, uy).Fx) / (2 * h)
    kxy = (el.set_trial(ux, uy + h).Fx - el.set_trial(ux, uy - h).Fx) / (2 * h)
    kyx = (el.set_trial(ux + h, uy).Fy - el.set_trial(ux - h, uy).Fy) / (2 * h)
    kyy = (el.set_trial(ux, uy + h).Fy - el.set_trial(ux, uy - h).Fy) / (2 * h)
    return o, np.array([[kx, kxy], [kyx, kyy]])


def test_multilinear_element_backbone_and_tangent():
    mu, R, beta = 0.05, 4.16, 0.0
    el = MultilinearBearing(mu, R, beta, W)
    # loading branch mu W + (W/R) u, unloading branch -mu W + beta (W/R) u (Eq. 2.33-2.34)
    for u in np.linspace(0, 0.2, 41)[1:]:
        o = el.set_trial(u)
        el.commit()
    assert o.Fx == pytest.approx(mu * W + W / R * 0.2, rel=1e-3)
    for u in np.linspace(0.2, 0.1, 41)[1:]:
        o = el.set_trial(u)
        el.commit()
    assert o.Fx == pytest.approx(-mu * W + beta * W / R * 0.1, rel=1e-3)
    el.commit()
    # consistent tangent in a sliding, bi-directional state
    el2 = MultilinearBearing(mu, R, 0.5, W)
    for s in np.linspace(0, 1, 30):
        el2.set_trial(0.1 * s, 0.05 * s * s)
        el2.commit()
    o, kfd = _fd_tangent(el2, 0.1 + 1e-3, 0.05 + 2e-3)
    assert o.sliding
    k = np.array([[o.kxx, o.kxy], [o.kyx, o.kyy]])
    assert np.allclose(k, kfd, rtol=1e-4, atol=1e-3 * W)


def test_multilinear_models_close_to_true_vfs_on_one_record(elcentro):
    gm = elcentro.scaled(2.0)
    true = run_analysis("table2.2-vfs", gm, W)
    ml = run_analysis({"model": "multilinear", "mu": 0.05, "R": 4.16, "beta": 0.0}, gm, W)
    mlc = run_analysis(
        {"model": "multilinear-constant-n", "mu": 0.05, "R": 4.16, "beta": 0.0}, gm, W
    )
    for r in (ml, mlc):
        assert r.edp["peak_displacement"] == pytest.approx(true.edp["peak_displacement"], rel=0.1)
        assert r.edp["peak_base_shear"] == pytest.approx(true.edp["peak_base_shear"], rel=0.1)
        assert r.energy["residual_over_input"] < 0.01


def test_make_element_accepts_spec_and_callable():
    spec = load_bearing("table2.3-fps")
    el = make_element(spec, W)
    assert el.k_init == pytest.approx(0.05 * W / 1e-5)
    assert isinstance(
        make_element(lambda w: MultilinearBearing(0.05, 3, 1, w), W), MultilinearBearing
    )


def test_dynamic_vertical_rigid_mass():
    from bearing_model import BearingSpec

    spec = load_bearing("table2.3-fps")
    m = W / G
    d = spec.to_dict()
    d["vertical"] = {"k_compression": m * (2 * math.pi / 0.03) ** 2, "k_tension": 0.0}
    spec = BearingSpec.from_dict(d)
    g = synthetic(8.0, 0.005, 0.35 * G, seed=3, bidirectional=True)
    gz = GroundMotion(g.dt, g.ag_x, g.ag_y, ag_z=0.3 * G * np.sin(2 * np.pi * g.t / 0.4))
    dyn = run_analysis(spec, gz, W, vertical="dynamic")
    qs = run_analysis(spec, gz, W, vertical=True)
    assert dyn.meta["vertical"] == "dynamic"
    assert dyn.energy["residual_over_input"] < 0.01
    # a slow (0.4 s) vertical input on a stiff (0.03 s) spring: close to quasi-static
    assert dyn.edp["peak_displacement"] == pytest.approx(qs.edp["peak_displacement"], rel=0.03)
    w = dyn.history["W"]
    assert w[0] == pytest.approx(W)
    assert np.max(w) == pytest.approx(W * 1.3, rel=0.05)
    with pytest.raises(InputError):
        run_analysis(spec, gz, None, uniform_structure(1, m / 2, 1e7), vertical="dynamic")


@pytest.mark.parametrize("bi", [False, True])
def test_rigid_fast_paths_match_generic_numpy_path(bi):
    gm = synthetic(12.0, 0.01, 0.4 * G, seed=21, bidirectional=bi)
    a = run_analysis("table2.2-vfs", gm, W, n_bearings=2)
    b = run_analysis("table2.2-vfs", gm, W, n_bearings=2, fast=False)
    # same equations, same tolerance (1e-8 W on the force residual); the converged iterates
    # differ within it and stick-slip lets that drift slightly along the record
    for k, atol in (
        ("ux", 1e-7),
        ("uy", 1e-7),
        ("Fx", 1e-4 * W),
        ("Fy", 1e-4 * W),
        ("E_input", 1e-3),
        ("E_bearing_recoverable", 1e-3),
    ):
        assert np.allclose(a.history[k], b.history[k], rtol=1e-4, atol=atol), k
    assert a.stats["subdivided_steps"] == b.stats["subdivided_steps"]
    ml = {"model": "multilinear-constant-n", "mu": 0.05, "R": 4.16, "beta": 0.0}
    c = run_analysis(ml, gm, W)
    d = run_analysis(ml, gm, W, fast=False)
    assert np.allclose(c.history["ux"], d.history["ux"], rtol=1e-6, atol=1e-10)
