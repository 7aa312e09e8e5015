"""The element: closed form, consistent tangent, state handling, energy, vertical behaviour."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bearing_model import (
    BearingSpec,
    ConvergenceError,
    GeometryError,
    InputError,
    VFSBearing,
    list_presets,
    load_bearing,
    simulate,
)
from bearing_model.element import Params, State, trial
from bearing_model.multilinear import backbone_force

W = 1.0e6


def triangle(amplitude: float, speed: float, cycles: int, dt: float):
    """Constant-speed triangular displacement history starting at 0 (quasi-static protocol)."""
    period = 4 * amplitude / speed
    t = np.arange(0.0, cycles * period + dt / 2, dt)
    ph = (t / period) % 1.0
    u = amplitude * np.where(ph < 0.25, 4 * ph, np.where(ph < 0.75, 2 - 4 * ph, 4 * ph - 4))
    return t, u


def closed_form_error(spec: BearingSpec, amplitude: float, speed: float = 0.01) -> float:
    dt = amplitude / speed / 400
    t, u = triangle(amplitude, speed, 2, dt)
    out = simulate(spec, t, u, W=W)
    mask = out["sliding"].astype(bool)
    mask[0] = False
    direction = np.sign(np.diff(u, prepend=0.0))[mask]  # direction of the step's slip
    ref = backbone_force(spec, u[mask], W, direction, np.abs(out["vx"][mask]))
    return float(np.max(np.abs(out["Fx"][mask] - ref)) / np.max(np.abs(out["Fx"])))


# the closed form (Eq. 2.4) has friction of the speed only: presets whose friction heats or
# depends on the pressure (ptv) are checked against their Mokha twin in test_friction_ptv.py
@pytest.mark.parametrize(
    "name", [n for n in list_presets() if not any(
        getattr(r.friction, "thermal", False) for r in load_bearing(n).rings)]
)
def test_quasi_static_loops_match_closed_form_for_every_preset(name):
    spec = load_bearing(name)
    amp = min(0.9 * (spec.rings[-1].outer_radius + spec.pad_radius), 0.5 * spec.radius_of_curvature)
    assert closed_form_error(spec, amp) < 5e-3


ring_layouts = st.integers(1, 5).flatmap(
    lambda n: st.tuples(
        st.lists(st.floats(0.02, 0.6), min_size=n, max_size=n, unique=True).map(sorted),
        st.lists(st.floats(0.0, 0.2), min_size=n, max_size=n),
        st.floats(0.02, 0.3),
        st.floats(1.0, 10.0),
        st.floats(0.3, 1.0),
    )
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ring_layouts, st.booleans())
def test_quasi_static_loops_match_closed_form_for_random_layouts(layout, mokha):
    radii, mus, r0, R, reach = layout
    if min(np.diff([0.0, *radii])) < 1e-3:
        return
    mus[0] = max(mus[0], 0.01)
    rings = [
        {
            "outer_radius": ro,
            "friction": {"law": "mokha", "mu_max": m, "mu_ratio": 0.6, "alpha": 40.0}
            if mokha
            else {"law": "coulomb", "mu": m},
        }
        for ro, m in zip(radii, mus, strict=True)
    ]
    spec = BearingSpec.from_dict(
        {
            "radius_of_curvature": R,
            "pad_radius": r0,
            "rings": rings,
            "activation_displacement": 1e-5,
        }
    )
    amp = min(reach * (radii[-1] + r0), 0.4 * R)
    assert closed_form_error(spec, amp) < 5e-3


# --- consistent tangent -------------------------------------------------------------------
def _fd_check(p: Params, st_: State, u, v, Wv: float = W, uz=None):
    res, _ = trial(p, st_, *u, *v, Wv, uz)
    K = np.array([[res.kxx, res.kxy], [res.kyx, res.kyy]])
    C = np.array([[res.cxx, res.cxy], [res.cyx, res.cyy]])
    Kfd = np.zeros((2, 2))
    Cfd = np.zeros((2, 2))
    for j in range(2):
        for arr, out, h, is_u in ((u, Kfd, 1e-7, True), (v, Cfd, 1e-6, False)):
            dp = list(arr)
            dm = list(arr)
            dp[j] += h
            dm[j] -= h
            args_p = (dp, v) if is_u else (u, dp)
            args_m = (dm, v) if is_u else (u, dm)
            rp, _ = trial(p, st_, *args_p[0], *args_p[1], Wv, uz)
            rm, _ = trial(p, st_, *args_m[0], *args_m[1], Wv, uz)
            assert rp.sliding == rm.sliding == res.sliding, "finite difference crosses a regime"
            out[:, j] = ((rp.Fx - rm.Fx) / (2 * h), (rp.Fy - rm.Fy) / (2 * h))
    err_k = np.abs(K - Kfd).max() / np.abs(K).max()
    err_c = np.abs(C - Cfd).max() / max(np.abs(C).max(), 1e-30) if np.abs(C).max() > 0 else 0.0
    return res, err_k, err_c


@pytest.fixture
def tight(group2):
    spec = group2.replace(tol=1e-14)
    return Params(spec, spec.k_initial(W))


def test_tangent_elastic(tight):
    st_ = State(0.1, 0.05)
    res, ek, ec = _fd_check(tight, st_, (0.1 + 3e-7, 0.05 - 2e-7), (0.2, 0.1))
    assert not res.sliding
    assert ek < 1e-5 and ec == 0.0


@pytest.mark.parametrize(
    "u, up, v",
    [
        ((0.05, 0.02), (0.03, 0.0), (0.3, 0.1)),  # sliding on ring 1
        ((0.30, -0.1), (0.28, -0.09), (0.4, -0.2)),  # sliding on ring 2
        (
            (0.12, 0.09),
            (0.10, 0.07),
            (0.02, 0.5),
        ),  # crossing the ring boundary (r ~ r1 - r0 .. r1 + r0)
        ((0.2, 0.0), (0.1, 0.0), (0.5, 0.0)),  # unidirectional, in the transition
        ((0.2, 0.0), (0.1, 0.0), (0.0, 0.0)),  # at rest speed (no velocity term)
    ],
)
def test_tangent_sliding(tight, u, up, v):
    res, ek, ec = _fd_check(tight, State(*up), u, v)
    assert res.sliding
    assert ek < 1e-5
    assert ec < 1e-4


def test_tangent_with_normal_force_dependent_law():
    from bearing_model import register_law
    from bearing_model.friction import Coulomb

    class Pressure(Coulomb):
        law = "pressure_test"
        depends_on_normal = True

        def evaluate(self, speed, normal):
            return self.mu * (1.5 - 0.5e-6 * normal), 0.0, -0.5e-6 * self.mu

    undo = register_law("pressure_test", Pressure)
    try:
        spec = BearingSpec.from_dict(
            {
                "radius_of_curvature": 2.0,
                "pad_radius": 0.1,
                "rings": [
                    {"outer_radius": 0.2, "friction": {"law": "pressure_test", "mu": 0.06}},
                    {"outer_radius": 0.6, "friction": {"law": "pressure_test", "mu": 0.1}},
                ],
                "iteration": {"max_iter": 30, "tol": 1e-14},
            }
        )
        p = Params(spec, spec.k_initial(W))
        res, ek, _ = _fd_check(p, State(0.15, 0.1), (0.2, 0.12), (0.3, 0.2))
        assert res.sliding and ek < 1e-5
    finally:
        undo()


def test_tangent_vertical_displacement_control(group2):
    spec = group2.replace(k_compression=2e9, k_tension=2e6, tol=1e-14)
    p = Params(spec, spec.k_initial(W), vertical="displacement")
    uz = W / 2e9
    res, ek, _ = _fd_check(p, State(0.1, 0.0), (0.2, 0.05), (0.3, 0.1), 0.0, uz)
    assert res.sliding and ek < 1e-5
    h = 1e-9
    rp, _ = trial(p, State(0.1, 0.0), 0.2, 0.05, 0.3, 0.1, 0.0, uz + h)
    rm, _ = trial(p, State(0.1, 0.0), 0.2, 0.05, 0.3, 0.1, 0.0, uz - h)
    assert math.isclose(res.kxz, (rp.Fx - rm.Fx) / (2 * h), rel_tol=1e-5)
    assert math.isclose(res.kzz, 2e9)
    assert math.isclose(
        res.kzx,
        (
            trial(p, State(0.1, 0.0), 0.2 + h, 0.05, 0.3, 0.1, 0.0, uz)[0].W
            - trial(p, State(0.1, 0.0), 0.2 - h, 0.05, 0.3, 0.1, 0.0, uz)[0].W
        )
        / (2 * h),
        rel_tol=1e-5,
    )


# --- state (trial / commit / revert) -----------------------------------------------------
def test_trial_is_repeatable_and_commit_revert(group2):
    el = VFSBearing(group2, W)
    a = el.set_trial(0.01, 0.0, 0.1)
    b = el.set_trial(0.01, 0.0, 0.1)
    assert a == b
    el.commit()
    s1 = el.get_state()
    c = el.set_trial(0.02, 0.0, 0.1)
    el.revert_to_last_commit()
    assert el.get_state() == s1
    assert el.set_trial(0.02, 0.0, 0.1) == c
    el.revert_to_start()
    assert el.get_state()["committed"] == State().to_dict()


def test_state_is_plain_json_and_restores_bit_identically(group2):
    el = VFSBearing(group2, W)
    t, u = triangle(0.2, 0.3, 1, 0.005)
    for ui in u[:100]:
        el.set_trial(float(ui), 0.3 * float(ui), 0.3, 0.1)
        el.commit()
    saved = json.loads(json.dumps(el.get_state()))
    nxt = [el.set_trial(0.1, 0.05, 0.2, 0.0)]
    el2 = VFSBearing(group2, W)
    el2.set_state(saved)
    assert el2.set_trial(0.1, 0.05, 0.2, 0.0) == nxt[0]
    with pytest.raises(InputError):
        el2.set_state({"committed": {"upx": "x"}})


def test_unidirectional_form_shares_the_code_path(group2):
    from bearing_model import UniaxialVFS

    uni = UniaxialVFS(group2, W)
    bi = VFSBearing(group2, W)
    for u in np.linspace(0, 0.3, 50):
        a = uni.set_trial_strain(float(u), 0.4)
        b = bi.set_trial(float(u), 0.0, 0.4, 0.0)
        uni.commit_state()
        bi.commit()
        assert a == b and uni.stress == b.Fx and uni.tangent == b.kxx


# --- energy ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["table2.5-group2", "table2.4-beta_0.0", "table4.3-device1"])
def test_dissipated_work_equals_friction_work(name):
    spec = load_bearing(name)
    # realistic amplitudes (|u|/R <= 0.12): with larger u/R the pendulum part itself stops being
    # conservative because N (Eq. 2.29) differs between loading and unloading by ~2 mu W u/R
    amp = 0.8 * (spec.rings[-1].outer_radius + spec.pad_radius)
    amp = min(amp, 0.12 * spec.radius_of_curvature)
    t, u = triangle(amp, 0.2, 2, amp / 0.2 / 2000)
    out = simulate(spec, t, u, 0.3 * u, W=W)
    du = np.diff(u)
    dissipated = np.sum(0.5 * (out["Fx"][1:] + out["Fx"][:-1]) * du) + np.sum(
        0.5 * (out["Fy"][1:] + out["Fy"][:-1]) * 0.3 * du
    )
    friction = out["work"][-1]
    assert np.all(np.diff(out["work"]) >= 0.0)
    assert friction > 0
    assert abs(dissipated - friction) / friction < 0.01


# --- vertical behaviour, uplift, errors --------------------------------------------------
def test_uplift_gives_zero_friction_and_is_reported(group2):
    el = VFSBearing(group2, W)
    el.set_trial(0.05, 0.0, 0.3)
    el.commit()
    res = el.set_trial(0.06, 0.0, 0.3, 0.0, W=-1000.0)
    assert res.uplift and res.Fx == 0.0 and res.Fy == 0.0 and res.mu == 0.0
    el.commit()
    back = el.set_trial(0.06, 0.0, 0.0, 0.0, W=W)
    assert not back.uplift
    assert math.isclose(back.Fx, back.N * 0.06 / 4.5, rel_tol=1e-9)  # friction restarts from zero


def test_displacement_controlled_vertical_with_coupling(group2):
    spec = group2.replace(k_compression=2e9, k_tension=1e6)
    el = VFSBearing(spec, W, vertical="displacement")
    uz0 = W / 2e9
    centre = el.set_trial(0.0, 0.0, 0.0, 0.0, uz=uz0)
    assert math.isclose(centre.W, W)
    out = el.set_trial(0.3, 0.0, 0.0, 0.0, uz=uz0)
    coupling = 4.5 - math.sqrt(4.5**2 - 0.3**2)
    assert math.isclose(out.W, 2e9 * (uz0 + coupling))
    lifted = el.set_trial(0.0, 0.0, 0.0, 0.0, uz=-1e-3)
    assert lifted.uplift and math.isclose(lifted.W, -1e6 * 1e-3) and lifted.Fx == 0.0


def test_outside_the_surface_is_an_error(group2):
    el = VFSBearing(group2, W)
    with pytest.raises(GeometryError):
        el.set_trial(4.5, 0.0)
    with pytest.raises(GeometryError):
        el.set_trial(3.2, 3.2)


def test_non_convergence_raises_named_error(group2):
    spec = group2.replace(max_iter=1, tol=1e-16)
    el = VFSBearing(spec, W)
    with pytest.raises(ConvergenceError) as exc:
        el.set_trial(0.3, 0.1, 0.3, 0.0)
    assert exc.value.iterations == 1


def test_nan_input_is_an_input_error(group2):
    with pytest.raises(InputError):
        VFSBearing(group2, W).set_trial(float("nan"))


def test_normal_force_follows_eq_2_29(group2):
    el = VFSBearing(group2, W)
    for u in np.linspace(0, 0.3, 40):
        r = el.set_trial(float(u), 0.0, 0.5)
        el.commit()
    c = math.sqrt(4.5**2 - 0.3**2) / 4.5
    assert math.isclose(r.N, W * c + r.Fx * 0.3 / 4.5, rel_tol=1e-9)
    assert math.isclose(r.mu, 0.092 * (1 - 0.5 * math.exp(-20 * 0.5)), rel_tol=1e-9)
    assert r.uncovered == 0.0


def test_multilinear_model_runs_in_the_element():
    from bearing_model.friction import Coulomb
    from bearing_model.multilinear import multilinear_force, multilinear_params

    p = multilinear_params(Coulomb(0.05), R=4.16, beta=0.0, k_init=0.05 * W / 1e-5)
    el = VFSBearing.from_params(p, W)
    for u in np.linspace(0.0, 0.3, 301):
        r = el.set_trial(float(u), 0.0, 0.3)
        el.commit()
    # loading branch of Eq. 2.33 with K1 = N/R (N ~ W here up to the cos and F u/R terms)
    ref = multilinear_force(0.05, 4.16, 0.0, np.array([0.3]), W, True)[0]
    assert abs(r.Fx - ref) / ref < 0.02
