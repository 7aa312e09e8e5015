"""The FMUs' input timing (issue 26, "Step semantics"; docs/fmu.md): the inputs set before
doStep(t, h) are the values at t; across the step they are held, or extrapolated linearly with
the first derivatives of fmi2SetRealInputDerivatives (FMI 2, order 1, for that step only). Both
bearing builds (pythonfmu, native FMI 2 and FMI 3) and the structure FMU."""

from __future__ import annotations

import math
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from hypothesis import given, settings
from hypothesis import strategies as st
from native_testlib import OUT, Unit, W, drive

pytestmark = pytest.mark.integration

H = 1e-3
BEARINGS = {"pythonfmu": "VFSBearing.fmu", "native-fmi2": "native/fmi2/VFSBearing.fmu",
            "native-fmi3": "native/fmi3/VFSBearing.fmu"}
FMI2_BEARINGS = ("pythonfmu", "native-fmi2")


def _element_forces(targets: list[tuple[float, float]]) -> list[float]:
    """Fx of bearing_model's element stepped (one sub-step of H each) to ``targets`` (ux, vx)."""
    from bearing_model import VFSBearing, load_bearing

    el = VFSBearing(load_bearing("table2.5-group2"), weight=W)
    el.set_trial(0.0, 0.0, 0.0, 0.0, W, dt=0.0)
    el.commit()
    out = []
    for ux, vx in targets:
        out.append(el.set_trial(ux, 0.0, vx, 0.0, W, dt=H).Fx)
        el.commit()
    return out


def _derivs(u: Unit, names: list[str], values: list[float], orders: list[int] | None = None):
    u.fmu.setRealInputDerivatives(u.refs(names), orders or [1] * len(names), values)


@pytest.fixture(params=list(BEARINGS))
def bearing(request, fmus):
    u = Unit(fmus / BEARINGS[request.param], request.param)
    u.init({"W": W})
    yield request.param, u
    u.close()


def test_inputs_are_the_values_at_t_held_or_extrapolated_with_their_derivatives(bearing):
    """After doStep(t, h) the outputs are the response at u(t) (held), or at u(t) + h u'(t) with
    the derivative set for that step; the next step without one holds again."""
    kind, u = bearing
    fx = []
    u.set_real(("ux", "vx"), [1e-3, 0.05])
    u.step(0.0, H)
    fx.append(u.get_real(["Fx"])[0])
    targets = [(1e-3, 0.05)]
    if kind in FMI2_BEARINGS:
        u.set_real(("ux", "vx"), [2e-3, 0.05])
        _derivs(u, ["ux", "vx"], [0.3, -10.0])
        u.step(H, H)
        fx.append(u.get_real(["Fx"])[0])
        targets.append((2e-3 + H * 0.3, 0.05 - H * 10.0))
    u.set_real(("ux", "vx"), [2e-3, 0.0])  # no derivative: held (the last ones were consumed)
    u.step(len(fx) * H, H)
    fx.append(u.get_real(["Fx"])[0])
    targets.append((2e-3, 0.0))
    ref = _element_forces(targets)
    assert np.allclose(fx, ref, rtol=0, atol=1e-9 * max(abs(f) for f in ref))
    assert abs(fx[-1] - fx[-2]) > 1e-3 * abs(fx[-1])  # the derivative step went elsewhere


@pytest.mark.parametrize("kind", FMI2_BEARINGS)
def test_values_at_t_with_derivatives_reach_the_samples(fmus, kind):
    """A master that sets u(t_k) and the slope to u(t_k+1) (what fmu_src/master.py does) gets
    the response at the samples: the same as setting the samples themselves as held inputs,
    with sub-steps (h = 2 max_internal_step)."""
    h = 2e-3
    t = np.arange(0.0, 0.6 + h / 2, h)
    ux, vx = 0.1 * np.sin(8 * t), 0.8 * np.cos(8 * t)
    uy, vy = 0.05 * (1 - np.cos(8 * t)), 0.4 * np.sin(8 * t)
    a = Unit(fmus / BEARINGS[kind], "held")
    b = Unit(fmus / BEARINGS[kind], "derivatives")
    try:
        for x in (a, b):
            x.init({"W": W})
        held = drive(a, t, ux, uy, vx, vy)
        got = np.zeros((len(t), len(OUT)))
        got[0] = b.get_real(OUT)
        for k in range(1, len(t)):
            now = [ux[k - 1], uy[k - 1], vx[k - 1], vy[k - 1]]
            end = [ux[k], uy[k], vx[k], vy[k]]
            b.set_real(("ux", "uy", "vx", "vy", "W"), [*now, W])
            slopes = [(e - n) / h for n, e in zip(now, end, strict=True)]
            _derivs(b, ["ux", "uy", "vx", "vy"], slopes)
            b.step(t[k - 1], h)
            got[k] = b.get_real(OUT)
        for i, name in enumerate(OUT):
            peak = max(float(np.max(np.abs(held[name]))), 1e-30)
            assert np.max(np.abs(got[:, i] - held[name])) <= 1e-9 * peak, name
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("kind", FMI2_BEARINGS)
def test_set_input_derivatives_refuses_other_orders_and_variables(fmus, kind):
    """Order 1 of ux, uy, vx, vy, W only; an error names the order or the variable and sets
    nothing (the step after it holds)."""
    u = Unit(fmus / BEARINGS[kind], kind)
    try:
        u.init({"W": W})
        _refusals(u)
    finally:
        u.close()


def _refusals(u: Unit) -> None:
    bad = [
        (["ux"], [2], [1.0], "order 2"),
        (["ux"], [0], [1.0], "order 0"),
        (["Fx"], [1], [1.0], "Fx (value reference"),
        (["R"], [1], [1.0], "R (value reference"),
        (["ux"], [1], [math.nan], "not a finite number"),
        (["ux", "Fx"], [1, 1], [5.0, 1.0], "not a continuous Real input"),
    ]
    for names, orders, values, msg in bad:
        u.log.clear()
        with pytest.raises(FMICallException) as ei:
            _derivs(u, names, values, orders)
        assert ei.value.status == 3, names
        assert any(msg in m for m in u.log), (msg, u.log)
    with pytest.raises(FMICallException):
        u.fmu.setRealInputDerivatives([99999], [1], [1.0])
    assert any("unknown value reference" in m for m in u.log)
    # nothing was set: the step holds ux (a derivative of 5 m/s would have moved it 5 mm)
    u.set_real(("ux", "vx"), [1e-3, 0.05])
    u.step(0.0, H)
    assert u.get_real(["Fx"])[0] == pytest.approx(_element_forces([(1e-3, 0.05)])[0], rel=1e-9)
    u.fmu.terminate()
    u.log.clear()
    with pytest.raises(FMICallException):
        _derivs(u, ["ux"], [1.0])
    assert any("not allowed" in m for m in u.log)


def test_model_descriptions_declare_the_timing(fmus):
    """canInterpolateInputs (FMI 2) and the velocities' ``derivative`` attribute."""
    import zipfile

    def md(path):
        with zipfile.ZipFile(fmus / path) as z:
            return ET.fromstring(z.read("modelDescription.xml"))

    for path, interp in (("VFSBearing.fmu", "true"), ("native/fmi2/VFSBearing.fmu", "true"),
                         ("ShearBuilding.fmu", "true"), ("TrivialBearing.fmu", "false"),
                         ("native/fmi3/VFSBearing.fmu", None)):
        root = md(path)
        cs = root.find("CoSimulation")
        assert cs is not None and cs.get("canInterpolateInputs") == interp, path
        if path == "TrivialBearing.fmu":
            continue
        els = list(root.find("ModelVariables"))
        names = [e.get("name") for e in els]
        for v, of in (("vx", "ux"), ("vy", "uy")):
            el = els[names.index(v)]
            typed = next(iter(el)) if el.tag == "ScalarVariable" else el
            d = typed.get("derivative")
            want = (str(names.index(of) + 1) if el.tag == "ScalarVariable"
                    else els[names.index(of)].get("valueReference"))
            assert d == want, (path, v)


def test_structure_holds_or_extrapolates_its_force(fmus):
    """ShearBuilding (rigid mass, no ground motion): the force set before doStep(0, h) acts from
    t = 0, held or growing with its derivative; the exact response of m u'' = -F(t)."""
    from fmu_testlib import Slave

    m, f0, df, h = 1.0e5, 2.0e4, -3.0e6, 4e-3
    res = {}
    for case in ("held", "derivative"):
        s = Slave(fmus / "ShearBuilding.fmu", case)
        try:
            s.init({"m_base": m}, {"n_stories": 0})
            s.fmu.setReal(s.refs(("Fx",)), [f0])
            if case == "derivative":
                s.fmu.setRealInputDerivatives(s.refs(("Fx",)), [1], [df])
            s.fmu.doStep(0.0, h)
            res[case] = s.fmu.getReal(s.refs(("ux", "vx")))
            s.fmu.doStep(h, h)  # the derivative was for one step: held at f0 now
            res[case + "2"] = s.fmu.getReal(s.refs(("ux", "vx")))
            with pytest.raises(FMICallException):
                s.fmu.setRealInputDerivatives(s.refs(("ux",)), [1], [1.0])
            assert any("ux (value reference" in x for x in s.log)
        finally:
            s.close()
    assert res["held"] == pytest.approx([-f0 * h**2 / 2 / m, -f0 * h / m], rel=1e-9)
    assert res["derivative"] == pytest.approx(
        [-(f0 * h**2 / 2 + df * h**3 / 6) / m, -(f0 * h + df * h**2 / 2) / m], rel=1e-9)
    u1, v1 = res["derivative"]
    assert res["derivative2"] == pytest.approx(
        [u1 + v1 * h - f0 * h**2 / 2 / m, v1 - f0 * h / m], rel=1e-9)


@settings(max_examples=300, deadline=None)
@given(a=st.floats(-1.0, 1.0), step=st.floats(-1e-2, 1e-2),
       h=st.sampled_from([1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2]))
def test_the_master_slope_lands_on_the_end_value(a, step, h):
    """fmu_src.system.slope_to: the slope whose extrapolation a + h d (as both builds compute
    the input at the step's end) is the end value b to the bit, within a few ulps of the
    quotient (b - a) / h; where no such slope is near, the quotient itself."""
    from fmu_src.system import slope_to

    b = a + step
    d = slope_to(a, b, h)
    q = (b - a) / h
    assert abs(d - q) <= 8 * math.ulp(q)
    assert a + h * d == b or d == q
