"""The compiled path (bearing_model.fast) against the reference trial function."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bearing_model import BearingSpec, InputError, list_presets, load_bearing, simulate
from bearing_model.element import Params
from bearing_model.fast import applicable, simulate_many
from bearing_model.simulate import harmonic_test

COLS = ("Fx", "Fy", "N", "W", "mu", "r", "uncovered", "sliding", "uplift", "slip", "work")


def _compare(spec, t, ux, uy, W):
    a = simulate(spec, t, ux, uy, W=W, fast=True)
    b = simulate(spec, t, ux, uy, W=W, fast=False)
    for c in COLS:
        scale = max(np.abs(b[c]).max(), 1e-12)
        assert np.abs(a[c] - b[c]).max() / scale < 1e-9, c


@pytest.mark.parametrize("name", list_presets())
def test_fast_equals_reference_on_presets(name):
    spec = load_bearing(name)
    t, u = harmonic_test(0.25, 0.5, 2, 2e-3)
    _compare(spec, t, u, 0.4 * u, 1e6)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.floats(0.05, 0.6), min_size=1, max_size=4, unique=True).map(sorted),
    st.floats(0.03, 0.2),
    st.floats(1.5, 8.0),
    st.integers(0, 2**16),
)
def test_fast_equals_reference_random(radii, r0, R, seed):
    rng = np.random.default_rng(seed)
    rings = [
        {
            "outer_radius": ro,
            "friction": {
                "law": "mokha",
                "mu_max": float(rng.uniform(0.02, 0.12)),
                "mu_ratio": float(rng.uniform(0.3, 1.0)),
                "alpha": float(rng.uniform(0, 100)),
            },
        }
        for ro in radii
    ]
    spec = BearingSpec.from_dict({"radius_of_curvature": R, "pad_radius": r0, "rings": rings})
    t = np.linspace(0, 4, 1500)
    ux = 0.5 * radii[-1] * np.sin(2 * t) * np.sin(0.7 * t)
    uy = 0.3 * radii[-1] * np.cos(3 * t) * np.sin(0.5 * t)
    W = 1e6 * (1 + 0.6 * np.sin(5 * t))  # includes no uplift; see the next test
    _compare(spec, t, ux, uy, W)


def test_fast_uplift_and_errors(group2):
    t = np.linspace(0, 2, 500)
    ux = 0.2 * np.sin(3 * t)
    W = 1e6 * np.sin(4 * t) + 2e5  # goes into tension: uplift
    _compare(group2, t, ux, None, W)
    out = simulate(group2, t, ux, W=W)
    assert out["uplift"].any() and np.all(out["Fx"][out["uplift"] > 0] == 0.0)
    bad = ux.copy()
    bad[300] = 5.0
    with pytest.raises(InputError, match="row 301"):
        simulate(group2, t, bad, W=1e6, fast=True)


def test_fast_not_applicable_to_displacement_controlled(group2):
    spec = group2.replace(k_compression=1e9)
    assert not applicable(Params(spec, 1e9, vertical="displacement"))
    assert applicable(Params(spec, 1e9))


def test_many_bearings_at_once_match_single_runs():
    specs = [load_bearing(n) for n in ("table2.5-group2", "table2.4-beta_0.0", "table2.3-fps")]
    params = [Params(s, s.k_initial(1e6)) for s in specs]
    t, u = harmonic_test(0.2, 0.5, 1, 2e-3)
    n = len(t)
    ux = np.tile(u, (3, 1))
    uy = np.zeros_like(ux)
    vx = np.tile(np.gradient(u, t, edge_order=2), (3, 1))
    W = np.full_like(ux, 1e6)
    forces, codes = simulate_many(params, ux, uy, vx, np.zeros_like(ux), W)
    assert forces.shape == (3, n, 2) and np.all(codes[:, 0] == 0)
    for b, s in enumerate(specs):
        ref = simulate(s, t, u, W=1e6, vx=vx[b], fast=False)
        assert np.abs(forces[b, :, 0] - ref["Fx"]).max() / np.abs(ref["Fx"]).max() < 1e-9


# ---- the one stateful shell: VFSBearing(engine=...) and advance (issue 26 item 3) ---------------

def _path(seed: int, n: int) -> list[tuple[float, float, float, float, float]]:
    rng = np.random.default_rng(seed)
    u = np.cumsum(rng.normal(0, 0.01, (n, 2)), axis=0)
    v = rng.normal(0, 0.3, (n, 2))
    W = 1e6 * (1 + 0.3 * rng.uniform(-1, 1, n))
    return [(float(a), float(b), float(c), float(d), float(w))
            for (a, b), (c, d), w in zip(u, v, W, strict=True)]


@pytest.mark.needs_kernel
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["table2.5-group2", "table2.5-group2-ptv"]), st.integers(0, 2**16),
       st.lists(st.integers(1, 7), min_size=8, max_size=8), st.floats(1e-4, 2e-2))
def test_advance_kernel_equals_reference(name, seed, subs, h):
    """advance (sub-steps, inputs linear between the steps, each committed) on the kernel
    (vfs_advance) equals the reference path to ~1e-12, for n = 1 (one trial at u1 itself) and
    n > 1, with a heating law too; and it equals set_trial/commit on the sub-step grid."""
    from bearing_model import VFSBearing
    from bearing_model.element import advance

    spec = load_bearing(name)
    k = VFSBearing(spec, weight=1e6, engine="kernel")
    p = VFSBearing(spec, weight=1e6, engine="python")
    assert (k.engine, p.engine) == ("kernel", "python")
    path = _path(seed, len(subs) + 1)
    for u0, u1, n in zip(path, path[1:], subs, strict=False):
        a, b = k.advance(u0, u1, h, n), p.advance(u0, u1, h, n)
        for f in ("Fx", "Fy", "N", "mu", "kxx", "kyy"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-11, abs=1e-6), f
        for x, y in zip(k.committed.law, p.committed.law, strict=True):
            assert x == pytest.approx(y, rel=1e-11, abs=1e-12)
    # the pure function, step by step on the grid
    st0 = p.committed
    u0, u1 = path[0], path[1]
    r, st1 = advance(p.params, st0, u0, u1, h, 3)
    el = VFSBearing.from_params(p.params, 1e6)
    el.set_state({"committed": st0.to_dict()})
    for j in (1, 2, 3):
        s = j / 3
        q = [a0 + s * (b0 - a0) for a0, b0 in zip(u0, u1, strict=True)]
        last = el.set_trial(*q, dt=h / 3)
        el.commit()
    assert last == r and el.committed == st1


@pytest.mark.parametrize("engine", ["python",
                                    pytest.param("kernel", marks=pytest.mark.needs_kernel)])
def test_advance_error_leaves_the_state(engine):
    """A sub-step that fails (the slider beyond R) raises the reference's error and leaves the
    committed state as it was: no partial step."""
    from bearing_model import GeometryError, VFSBearing

    el = VFSBearing(load_bearing("table2.5-group2"), weight=1e6, engine=engine)
    el.advance((0, 0, 0, 0, 1e6), (0.1, 0, 0.2, 0, 1e6), 0.01, 4)
    before = el.get_state()
    with pytest.raises(GeometryError, match="outside the sliding surface"):
        el.advance((0.1, 0, 0.2, 0, 1e6), (9.0, 0, 0.2, 0, 1e6), 0.01, 4)
    assert el.get_state() == before


def test_engine_names_are_checked():
    from bearing_model import VFSBearing

    with pytest.raises(InputError, match="engine must be one of auto, kernel, python"):
        VFSBearing(load_bearing("table2.5-group2"), weight=1e6, engine="fast")
    el = VFSBearing(load_bearing("table2.5-group2"), weight=1e6, engine="auto")
    assert el.engine == ("kernel" if applicable(el.params) else "python")
