"""Friction that depends on pressure, temperature and velocity (issue 17): the ``ptv`` law, the
surface temperature in the element's state, the heat solution, the kernel and the driver."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_model import BearingSpec, BearingSpecError, VFSBearing, fast, load_bearing, simulate
from bearing_model.element import COVER_FACTOR, Params, State, trial
from bearing_model.friction import (
    HEAT_STATE,
    PTV,
    heat_step,
    heating_closed_form,
    make_friction,
)

R, R0 = 3.0, 0.1
D, K = 1.444e-5, 18.0  # stainless steel (Kumar et al. 2015)
P25 = 25e6
W25 = P25 * math.pi * R0**2  # 25 MPa on the pad
needs_lib = pytest.mark.needs_kernel


def ptv(**kw) -> dict:
    d = {"law": "ptv", "mu_ref": 0.06, "p_ref": P25, "rate": 100.0, "diffusivity": D,
         "conductivity": K}
    d.update(kw)
    return d


def spec_of(*frictions, radii=(0.2, 0.4, 0.8), R_=R) -> BearingSpec:
    fr = list(frictions) * (len(radii) if len(frictions) == 1 else 1)
    return BearingSpec.from_dict({
        "radius_of_curvature": R_, "pad_radius": R0, "activation_displacement": 1e-4,
        "rings": [{"outer_radius": ro, "friction": f} for ro, f in zip(radii, fr, strict=True)],
    })


def harmonic(A=0.3, v=0.5, cycles=3, dt=0.002):
    T = 2 * math.pi * A / v
    t = np.arange(0.0, cycles * T + dt / 2, dt)
    w = 2 * math.pi / T
    return t, A * np.sin(w * t), A * w * np.cos(w * t)


# ---- the law: keys, factors, derivatives --------------------------------------------------
def test_keys_defaults_round_trip_and_registry():
    law = make_friction(ptv())
    assert isinstance(law, PTV)
    assert (law.temperature0, law.pressure, law.temperature, law.velocity) == (20.0, True, True,
                                                                              True)
    assert make_friction(law.to_dict()) == law
    off = make_friction(ptv(pressure=False, temperature=False, velocity=False, temperature0=-5))
    assert off.factors(0.0, 1e8, 500.0) == (1.0, 1.0, 1.0)
    assert off.temperature0 == -5.0


@pytest.mark.parametrize("v", [0.0, 0.01, 0.1, 0.5])
@pytest.mark.parametrize("p", [10e6, 25e6, 50e6])
@pytest.mark.parametrize("T", [-20.0, 20.0, 150.0])
def test_each_factor_is_its_formula(v, p, T):
    law = make_friction(ptv())
    kp, kt, kv = law.factors(v, p, T)
    assert kp == pytest.approx(0.7 ** ((p - 25e6) / 50e6), rel=1e-14)
    assert kt == pytest.approx(0.79 * (0.7 ** (T / 50) + 0.4), rel=1e-14)
    assert kv == pytest.approx(1 - 0.5 * math.exp(-100.0 * v), rel=1e-14)
    alone = {
        "pressure": make_friction(ptv(temperature=False, velocity=False)),
        "temperature": make_friction(ptv(pressure=False, velocity=False)),
        "velocity": make_friction(ptv(pressure=False, temperature=False)),
    }
    for name, f in (("pressure", kp), ("temperature", kt), ("velocity", kv)):
        assert alone[name].evaluate_ptv(v, p, T)[0] == pytest.approx(0.06 * f, rel=1e-14)
    assert law.evaluate_ptv(v, p, T)[0] == pytest.approx(0.06 * kp * kt * kv, rel=1e-14)


def test_derivatives_match_finite_differences():
    law = make_friction(ptv())
    for v, p, T in ((0.0, 25e6, 20.0), (0.02, 40e6, 80.0), (0.5, 10e6, 200.0)):
        mu, dv, dp = law.evaluate_ptv(v, p, T)
        h, hp = 1e-7, 1.0
        fd_v = (law.evaluate_ptv(v + h, p, T)[0] - law.evaluate_ptv(max(v - h, 0), p, T)[0]) / (
            v + h - max(v - h, 0))
        fd_p = (law.evaluate_ptv(v, p + hp, T)[0] - law.evaluate_ptv(v, p - hp, T)[0]) / (2 * hp)
        assert math.isclose(dv, fd_v, rel_tol=1e-5, abs_tol=1e-12)
        assert math.isclose(dp, fd_p, rel_tol=1e-5)


def test_the_element_uses_the_pads_pressure_and_the_committed_temperature():
    spec = spec_of(ptv())
    p = Params(spec, spec.k_initial(2 * W25))
    st = State(0.0, 0.0, 0.0, 0.0, (35.0,) + (0.0,) * (HEAT_STATE - 1))  # surface at 55 C
    res, _ = trial(p, st, 0.05, 0.0, 0.2, 0.0, 2 * W25, None, 0.0)
    assert res.sliding
    law = spec.rings[0].friction
    pressure = res.N / (math.pi * R0**2)
    assert res.mu == pytest.approx(law.evaluate_ptv(0.2, pressure, 55.0)[0], rel=1e-12)


# ---- bad input --------------------------------------------------------------------------
@pytest.mark.parametrize("key, value", [
    ("diffusivity", 0.0), ("diffusivity", -1e-5), ("conductivity", 0.0), ("conductivity", -3.0),
    ("p_ref", 0.0), ("p_ref", -1e6), ("temperature0", -273.16), ("temperature0", -400.0),
    ("mu_ref", -0.01), ("rate", -1.0), ("pressure", "yes"), ("diffusivity", math.nan),
])
def test_bad_values_name_the_key(key, value):
    with pytest.raises(BearingSpecError) as exc:
        make_friction(ptv(**{key: value}), "rings[1].friction")
    assert exc.value.field == f"rings[1].friction.{key}"


def test_absolute_zero_is_allowed_and_unknown_keys_are_refused():
    assert make_friction(ptv(temperature0=-273.15)).temperature0 == -273.15
    with pytest.raises(BearingSpecError, match=r"friction\.diffusivty: unknown key"):
        make_friction(ptv(diffusivty=1e-5))


def test_rings_must_share_the_thermal_properties():
    with pytest.raises(BearingSpecError) as exc:
        Params(spec_of(ptv(), ptv(conductivity=20.0), ptv()), 1e9)
    assert exc.value.field == "rings[1].friction.conductivity"


@pytest.mark.parametrize("key, value", [("diffusivity", 0), ("conductivity", -1),
                                        ("p_ref", 0), ("temperature0", -300)])
def test_bad_input_is_one_line_exit_2_no_output(tmp_path, key, value):
    b = tmp_path / "b.json"
    b.write_text(json.dumps(spec_of(ptv()).to_dict() | {
        "rings": [{"outer_radius": 0.5, "friction": ptv(**{key: value})}]}))
    h = tmp_path / "h.csv"
    h.write_text("t,ux\n0,0\n0.1,0.01\n")
    out = tmp_path / "o.csv"
    proc = subprocess.run([sys.executable, "-m", "bearing_model.cli", "simulate", "--bearing",
                           str(b), "--history", str(h), "--out", str(out), "--vertical-load",
                           "1e6"], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert f"rings[0].friction.{key}" in lines[0]
    assert not out.exists()


# ---- heating --------------------------------------------------------------------------------
def test_recursive_heat_solution_against_the_closed_form():
    """Constant flux: the sum of exponentials against 2 q sqrt(D t / pi)/k, 1 ms to 3 h, at
    several time steps (the recursion is exact for the fitted kernel: only the fit's 0.18 %)."""
    q = 2e6
    scale = math.sqrt(D / math.pi) / K
    for dt in (1e-4, 2e-3, 0.05):
        st = (0.0,) * HEAT_STATE
        t = 0.0
        worst = 0.0
        n = int(round(min(1e4, 2e4 * dt) / dt))
        for _ in range(n):
            st = heat_step(st, q, dt, scale)
            t += dt
            if t >= 1e-3:
                worst = max(worst, abs(st[0] / heating_closed_form(q, t, D, K) - 1.0))
        assert worst < 2e-3, (dt, worst)
    # one step of 3 h, and the state keeps its size whatever the history's length
    st = heat_step((0.0,) * HEAT_STATE, q, 1e4, scale)
    assert len(st) == HEAT_STATE
    assert st[0] == pytest.approx(heating_closed_form(q, 1e4, D, K), rel=2e-3)
    assert heat_step(st, q, 0.0, scale) is st  # no time, no heat


def test_heating_at_constant_velocity_is_kumars_closed_form():
    """The element slides at constant speed across the centre (temperature factor off, so the
    flux mu p v is constant): the surface temperature follows Kumar's closed form."""
    v, dt = 0.01, 0.005
    spec = spec_of(ptv(temperature=False, rate=1e3), R_=1e4)
    el = VFSBearing(spec, W25)
    x0 = -0.8 * COVER_FACTOR * R0
    t = np.arange(0.0, 2 * -x0 / v, dt)
    temps, q = [], []
    for i, ti in enumerate(t):
        res = el.set_trial(x0 + v * ti, 0.0, v, 0.0, W25, dt=dt if i else 0.0)
        el.commit()
        temps.append(el.committed.temperature(el.params))
        q.append(res.mu * res.N / (math.pi * R0**2) * v if res.sliding else 0.0)
    temps = np.array(temps)
    q = np.array(q)
    q[0] = 0.0  # the first row (no time) places the slider: no heat
    first = int(np.nonzero(q > 0)[0][0])  # after the pre-sliding (elastic) steps
    t_on = t[first] - dt  # heating starts over the step that ends at t[first]
    qc = float(np.median(q[q > 0]))
    assert np.ptp(q[q > 0]) / qc < 1e-3
    late = t > t_on + 1.0
    ref = 20.0 + heating_closed_form(qc, t[late] - t_on, D, K)
    err = np.max(np.abs(temps[late] - ref) / (ref - 20.0))
    assert err < 5e-3, err
    assert temps[-1] - 20.0 > 5.0  # it did heat


def test_only_the_covered_centre_heats_and_uplift_cools():
    spec = spec_of(ptv())
    p = Params(spec, spec.k_initial(W25))
    st = State()
    cover = COVER_FACTOR * R0
    # sliding outside the covered square: no heat
    _, st1 = trial(p, State(1.2 * cover - 0.01, 0.0), 1.2 * cover, 0.0, 0.5, 0.0, W25, None, 0.1)
    assert st1.law[0] == 0.0
    # sliding over the centre: heat; then lifted: the surface cools
    _, st2 = trial(p, State(-0.01, 0.0), 0.0, 0.0, 0.5, 0.0, W25, None, 0.1)
    assert st2.law[0] > 0.0
    _, st3 = trial(p, st2, 0.0, 0.0, 0.5, 0.0, -1.0, None, 1.0)
    assert 0.0 < st3.law[0] < st2.law[0]
    assert len(st.law) == 0 and len(st1.law) == len(st2.law) == len(st3.law) == HEAT_STATE


def test_equal_rings_equal_one_surface_and_the_shared_temperature_rule():
    """With all rings equal the element is the single-surface bearing (FPBearingPTV's case);
    with different rings the centre's ring heats the surface, every ring reads it."""
    t, u, v = harmonic(cycles=1)
    one = simulate(spec_of(ptv(), radii=(0.8,)), t, u, W=W25, vx=v)
    three = simulate(spec_of(ptv()), t, u, W=W25, vx=v)
    assert np.max(np.abs(one["Fx"] - three["Fx"])) / np.max(np.abs(one["Fx"])) < 1e-12
    assert np.max(np.abs(one["temperature"] - three["temperature"])) < 1e-9
    # a hotter centre ring (mu_ref 0.09) heats more; the outer rings do not change the heating
    hot = simulate(spec_of(ptv(mu_ref=0.09), ptv(), ptv(), radii=(0.12, 0.4, 0.8)), t, u, W=W25,
                   vx=v)
    assert hot["temperature"].max() > three["temperature"].max() + 10.0
    mixed = simulate(spec_of(ptv(mu_ref=0.09), ptv(mu_ref=0.03), ptv(mu_ref=0.03),
                             radii=(0.12, 0.4, 0.8)), t, u, W=W25, vx=v)
    i = np.argmax(hot["temperature"])
    assert mixed["temperature"][i] == pytest.approx(hot["temperature"][i], rel=0.02)


def test_ptv_preset_without_pressure_and_temperature_is_the_mokha_preset():
    d = load_bearing("table2.5-group2-ptv").to_dict()
    for r in d["rings"]:
        r["friction"].update(pressure=False, temperature=False)
    spec = BearingSpec.from_dict(d)
    mokha = load_bearing("table2.5-group2")
    t, u, v = harmonic(A=0.25, v=0.3, cycles=1, dt=0.005)
    a = simulate(spec, t, u, W=1e6, vx=v)
    b = simulate(mokha, t, u, W=1e6, vx=v)
    assert np.max(np.abs(a["Fx"] - b["Fx"])) / np.max(np.abs(b["Fx"])) < 1e-12
    assert "temperature" in a and "temperature" not in b


# ---- state: rollback, serialisation, kernel, driver -----------------------------------------
def test_rollback_and_serialisation_are_bit_identical():
    t, u, v = harmonic(cycles=1, dt=0.004)
    spec = load_bearing("table2.5-group2-ptv")
    a = VFSBearing(spec, 1e6)
    dt = 0.004
    for i in range(len(t) // 2):
        a.set_trial(u[i], 0.0, v[i], 0.0, dt=dt)
        a.commit()
    saved = json.loads(json.dumps(a.get_state()))
    b = VFSBearing(spec, 1e6)
    b.set_state(saved)
    assert b.committed == a.committed and b.committed.temperature(b.params) > 25.0
    i = len(t) // 2
    before = a.committed
    a.set_trial(u[i] + 0.01, 0.0, 3 * v[i], 0.0, dt=dt)
    a.revert_to_last_commit()
    assert a.committed == before
    for j in range(i, len(t)):
        ra = a.set_trial(u[j], 0.0, v[j], 0.0, dt=dt)
        rb = b.set_trial(u[j], 0.0, v[j], 0.0, dt=dt)
        a.commit()
        b.commit()
        assert ra == rb
    assert a.committed == b.committed
    a.revert_to_start()
    assert a.committed.law == (0.0,) * HEAT_STATE


@needs_lib
@pytest.mark.parametrize("two_d", [False, True])
def test_kernel_equals_the_reference_with_heating(two_d):
    spec = spec_of(ptv(), {"law": "mokha", "mu_max": 0.08, "mu_ratio": 0.5, "alpha": 20.0},
                   ptv(mu_ref=0.09), radii=(0.1, 0.4, 0.8))
    p = Params(spec, spec.k_initial(W25))
    k = fast.Kernel(p)
    t, u, v = harmonic(cycles=2, dt=0.004)
    uy = 0.5 * u[::-1] if two_d else 0 * u
    vy = -0.5 * v[::-1] if two_d else 0 * u
    W = W25 * (1.0 + 0.3 * np.sin(7 * t))
    sp, sc = State(), State()
    worst = 0.0
    for i in range(len(t)):
        h = 0.004 if i else 0.0
        rp, sp = trial(p, sp, u[i], uy[i], v[i], vy[i], W[i], None, h)
        rc, sc = k.trial(sc, u[i], uy[i], v[i], vy[i], W[i], None, h)
        if not two_d:
            assert rp == rc and sp == sc  # 1-D: every norm is exact, the kernel is bit-identical
        worst = max(worst, abs(rp.Fx - rc.Fx) / W25, abs(sp.law[0] - sc.law[0]) / 100.0)
    assert worst < 1e-12
    out, final, (code, _r, _v) = fast.run_history(p, u, uy, v, vy, W, None,
                                                  np.diff(t, prepend=0.0))
    assert code == fast.OK
    assert abs(final.temperature(p) - sc.temperature(p)) < 1e-9
    temp = out[:, fast.FAST_COLUMNS.index("temperature")]
    assert temp[-1] == final.temperature(p) and temp.max() > 40.0


@needs_lib
def test_simulate_reference_and_compiled_paths_write_the_same_temperature():
    t, u, v = harmonic(cycles=1, dt=0.004)
    spec = load_bearing("table2.5-group2-ptv")
    a = simulate(spec, t, u, W=1e6, vx=v, fast=False)
    b = simulate(spec, t, u, W=1e6, vx=v, fast=True)
    assert np.max(np.abs(a["temperature"] - b["temperature"])) < 1e-9
    assert np.max(np.abs(a["Fx"] - b["Fx"])) < 1e-9 * 1e6


def test_vfs_simulate_writes_the_temperature_column(tmp_path):
    h = tmp_path / "h.csv"
    t, u, _ = harmonic(A=0.2, v=0.4, cycles=1, dt=0.005)
    h.write_text("t,ux\n" + "".join(f"{a:.6f},{b:.9f}\n" for a, b in zip(t, u, strict=True)))
    out = tmp_path / "o.csv"
    proc = subprocess.run([sys.executable, "-m", "bearing_model.cli", "simulate", "--bearing",
                           "table2.5-group2-ptv", "--history", str(h), "--out", str(out),
                           "--vertical-load", "785398"], capture_output=True, text=True,
                          check=True)
    assert "peak surface temperature" in proc.stdout
    header = out.read_text().splitlines()[0].split(",")
    assert header[-1] == "temperature"
    col = np.loadtxt(out, delimiter=",", skiprows=1)[:, -1]
    assert col[0] == 20.0 and col.max() > 30.0


@pytest.mark.needs_kernel(driver=True)
def test_compiled_driver_runs_the_ptv_law_like_the_reference():
    from bearing_model.analysis import run_analysis
    from bearing_model.analysis.groundmotion import G, GroundMotion

    dt = 0.005
    tt = np.arange(0.0, 12.0, dt)
    gm = GroundMotion(dt, 0.35 * G * np.sin(2 * np.pi * tt / 1.5))
    spec = load_bearing("table2.5-group2-ptv")
    ref_el, got_el = VFSBearing(spec, 80e3), VFSBearing(spec, 80e3)
    ref = run_analysis(None, gm, 80e3, element=ref_el, compiled=False)
    got = run_analysis(None, gm, 80e3, element=got_el, compiled=True)
    assert got.stats["driver"] == "compiled"
    assert np.max(np.abs(ref.history["ux"] - got.history["ux"])) < 1e-9
    assert ref_el.committed.law == pytest.approx(got_el.committed.law, rel=1e-9, abs=1e-12)
    assert ref_el.committed.temperature(ref_el.params) > 25.0
    assert ref.edp["peak_temperature"] == pytest.approx(got.edp["peak_temperature"], rel=1e-9)
    # the EDP replays the heating along the recorded history: its end is the element's own
    final = ref_el.committed.temperature(ref_el.params)
    assert ref.history["temperature"][-1] - 20.0 == pytest.approx(final - 20.0, rel=0.02)
    assert ref.edp["peak_temperature"] >= ref.history["temperature"][-1]


@pytest.mark.parametrize("changes, words", [
    ({"p_ref": 1e300}, "friction.p_ref"), ({"p_ref": 1e9}, "friction.p_ref"),
    ({"mu_ref": 5.0}, "friction.mu_ref"), ({"diffusivity": 1e300}, "friction.diffusivity"),
    ({"conductivity": 1e300}, "friction.conductivity"), ({"rate": 1e300}, "friction.rate"),
    ({"mu_ref": 1.9, "temperature0": -200.0}, "friction.mu_ref"),
])
def test_ptv_numbers_out_of_range_name_the_ptv_key(tmp_path, changes, words):
    """Issue 33: a huge p_ref overflowed (or ran with mu up to 88.8), a huge diffusivity broke a
    fit, and an out-of-range mu_ref was reported as ``friction.mu`` (no such key)."""
    import json
    import subprocess
    import sys

    from bearing_model import load_bearing

    d = load_bearing("table2.5-group2-ptv").to_dict()
    d["rings"][0]["friction"].update(changes)
    b = tmp_path / "b.json"
    b.write_text(json.dumps(d))
    r = subprocess.run([sys.executable, "-m", "bearing_model.cli", "simulate", "--bearing",
                        str(b), "--history", "examples/data/history.csv", "--vertical-load",
                        "7.85e5", "--out", str(tmp_path / "o.csv")], capture_output=True,
                       text=True, cwd=Path(__file__).resolve().parents[2])
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and words in lines[0], r.stderr
    assert "friction.mu:" not in lines[0] and not (tmp_path / "o.csv").exists()
