"""The analysis package layout (issue 14): one owner for the constants, the
shared sub-stepping driver, and the one rigid-mass loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bearing_model import units
from bearing_model.analysis import integrator, run_analysis
from bearing_model.errors import ConvergenceError, InputError

W = 80e3


def test_analysis_package_reexports_the_former_module_names():
    import bearing_model.analysis as a
    from bearing_model.analysis import groundmotion, opensees, run, structure
    from bearing_model.multilinear import MultilinearBearing

    assert a.run_analysis is run.run_analysis and a.rigid_mass is run.rigid_mass
    assert a.AnalysisResult is run.AnalysisResult and a.make_element is run.make_element
    assert a.MultilinearBearing is MultilinearBearing
    assert a.opensees_rigid_mass is opensees.opensees_rigid_mass
    assert a.GroundMotion is groundmotion.GroundMotion and a.Structure is structure.Structure
    assert (a.BETA, a.GAMMA) == (0.25, 0.5)


def test_constants_have_one_owner():
    import bearing_model.analysis.groundmotion as gm
    import bearing_model.analysis.structure as st
    import bearing_model.design as design
    import bearing_model.presets as presets

    assert gm.G is units.G and st.G is units.G and design.G is units.G
    assert design.INCH is units.INCH and presets.IN is units.INCH


# ------------------------------------------------------------------------- the driver
def _linear_sdof(k: float, m: float, fail_step: int | None, finest_ok: float):
    """attempt/work/record of a linear SDOF (exact Newmark solve); the step ``fail_step`` fails
    unless its (sub)step is at most ``finest_ok`` [s]."""
    calls = {"commit": 0, "save": 0, "restore": 0}
    out: dict[int, tuple] = {}

    def attempt(s, f1, h, c):
        c0, c1, c2 = c
        u0, v0, a0 = s
        # m (c0 (u1 - u0) - c2 v0 - a0 + ag1) + k u1 = 0
        u1 = (m * (c0 * u0 + c2 * v0 + a0 - f1)) / (m * c0 + k)
        a1 = c0 * (u1 - u0) - c2 * v0 - a0
        v1 = v0 + 0.5 * h * (a0 + a1)
        ok = not (fail_step is not None and abs(f1 - fail_step) < 0.5 and h > finest_ok)
        return ok, (u1, v1, a1), 1, 0.0 if ok else 1.0

    def work(s0, s1, f0, f1, e):
        du = s1[0] - s0[0]
        return (e[0] - m * 0.5 * (f0 + f1) * du, e[1] + 0.5 * k * (s0[0] + s1[0]) * du)

    def record(i, s, e):
        out[i] = (s, e)

    def commit():
        calls["commit"] += 1

    def save():
        calls["save"] += 1
        return "saved"

    def restore(saved):
        assert saved == "saved"
        calls["restore"] += 1

    return attempt, work, record, (commit, save, restore), calls, out


def _interp(f0, f1, k):
    return integrator.interp_steps(f0, f1, k)


def test_march_subdivides_a_failing_step_and_keeps_the_energy_balance():
    m, k, dt, n = 2.0, 50.0, 0.1, 12
    loads = [float(i) for i in range(n)]  # ag = i m/s^2; step 5 ends at ag = 5
    att, work, rec, ops, calls, out = _linear_sdof(k, m, 5, dt / 4)
    stats = integrator.march(n, dt, loads, _interp, (0.0, 0.0, -loads[0]), (0.0, 0.0), att,
                             work, rec, ops, 6, "raise", None)
    assert stats["subdivided_steps"] == 1
    assert stats["max_subdivision_level"] == 2  # 2 sub-steps fail, 4 pass
    assert calls["save"] == 1 and calls["restore"] == 1  # level 1 undone once
    assert stats["unconverged_steps"] == 0
    # one iteration per attempt: n - 1 full steps, 2 sub-steps at level 1 (the second fails),
    # 4 at level 2
    assert stats["newton_iterations"] == (n - 1) + 2 + 4
    assert sorted(out) == list(range(n))
    # the energy bookkeeping is exact for a linear system: input = kinetic + strain
    (u, v, _), (e_in, e_s) = out[n - 1]
    assert e_s == pytest.approx(0.5 * k * u * u, rel=1e-12)
    assert e_in == pytest.approx(0.5 * m * v * v + e_s, rel=1e-12)


def test_march_failure_raises_or_is_counted():
    m, k, dt, n = 2.0, 50.0, 0.1, 8
    loads = [float(i) for i in range(n)]
    att, work, rec, ops, _, _ = _linear_sdof(k, m, 3, 0.0)  # step 3 never converges
    with pytest.raises(ConvergenceError, match=r"t = 0\.3 s"):
        integrator.march(n, dt, loads, _interp, (0.0, 0.0, 0.0), (0.0, 0.0), att, work, rec,
                         ops, 2, "raise", None)
    stats = integrator.march(n, dt, loads, _interp, (0.0, 0.0, 0.0), (0.0, 0.0), att, work, rec,
                             ops, 2, "accept", None)
    assert stats["unconverged_steps"] == 1 and stats["subdivided_steps"] == 1


def test_newmark_constants_and_load_interpolation():
    c0, c1, c2 = integrator.newmark(0.01)
    assert (c0, c1, c2) == (1.0 / (0.25 * 0.01 * 0.01), 0.5 / (0.25 * 0.01), 1.0 / (0.25 * 0.01))
    fs = integrator.interp_loads((0.0, 1.0, None), (1.0, 3.0, None), 4)
    assert [f[0] for f in fs] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert [f[1] for f in fs] == [1.0, 1.5, 2.0, 2.5, 3.0]
    assert all(f[2] is None for f in fs)


# ------------------------------------------------------------------------ one rigid loop
def test_rigid_loop_xy_with_zero_y_input_matches_the_x_loop():
    from bearing_model.analysis.groundmotion import GroundMotion, synthetic

    g = synthetic(10.0, 0.01, 0.4 * units.G, seed=5)
    x = run_analysis("table2.2-vfs", g, W)
    xy = run_analysis("table2.2-vfs", GroundMotion(g.dt, g.ag_x, np.zeros(g.n)), W,
                      bidirectional=True)
    assert xy.meta["bidirectional"] and not x.meta["bidirectional"]
    # two Newton solves (bracketed scalar, backtracking 2x2) to the same 1e-8 W tolerance
    assert np.allclose(xy.history["ux"], x.history["ux"], rtol=1e-4, atol=1e-7)
    assert np.allclose(xy.history["Fx"], x.history["Fx"], rtol=1e-4, atol=1e-4 * W)
    assert np.max(np.abs(xy.history["uy"])) < 1e-12
    assert xy.energy["E_input"] == pytest.approx(x.energy["E_input"], rel=1e-4)


def test_rigid_loop_vertical_dof_at_rest_stays_in_static_equilibrium():
    from bearing_model import BearingSpec, load_bearing
    from bearing_model.analysis.groundmotion import GroundMotion

    d = load_bearing("table2.3-fps").to_dict()
    m = W / units.G
    d["vertical"] = {"k_compression": m * (2 * math.pi / 0.03) ** 2, "k_tension": 0.0}
    spec = BearingSpec.from_dict(d)
    n = 200
    rest = GroundMotion(0.01, np.zeros(n), np.zeros(n), ag_z=np.zeros(n))
    res = run_analysis(spec, rest, W, vertical="dynamic")
    w0 = W / d["vertical"]["k_compression"]
    assert np.allclose(res.history["uz"], w0, rtol=1e-9)
    assert np.allclose(res.history["W"], W, rtol=1e-9)
    assert np.max(np.abs(res.history["ux"])) == 0.0
    assert res.stats["subdivided_steps"] == 0


def test_run_analysis_option_errors_name_the_field():
    from bearing_model.analysis.groundmotion import synthetic

    g = synthetic(1.0, 0.01, 1.0)
    with pytest.raises(InputError) as ei:
        run_analysis("table2.3-fps", g, W, vertical="sometimes")
    assert ei.value.field == "vertical"
    with pytest.raises(InputError) as ei:
        run_analysis("table2.3-fps", g, W, on_failure="ignore")
    assert ei.value.field == "on_failure"


# ---------------------------------------------------------------------------------- study
_STUDY = {
    "name": "layout",
    "periods": [2.0],
    "alphas": [3.0],
    "rules": ["ec8-1994"],
    "record_sets": [{"name": "Synthetic", "source": "synthetic", "count": 1, "seed": 3,
                     "duration": 2.0, "dt": 0.01, "pga": 3.0}],
    "spectrum_periods": {"start": 0.05, "stop": 4.0, "step": 0.05},
}


def test_study_records_are_ground_motion_records():
    from bearing_model.study import build_records, normalise_study
    from bearing_model.study.runner import GroundMotionRecord

    (rec,) = build_records(normalise_study(_STUDY), ".")
    assert isinstance(rec, GroundMotionRecord)
    assert rec.n_steps == 200 and rec.dt == 0.01


def test_study_report_has_its_own_name():
    from bearing_model.study import report

    assert report.write_report is report.write_study_report


@pytest.mark.parametrize(
    "patch, field, message",
    [
        ({"structure": {"weight": -1.0}}, "structure.weight", "must be > 0, got -1.0"),
        ({"structure": {"weight": "heavy"}}, "structure.weight", "must be a number, got 'heavy'"),
        ({"analysis": {"tol": math.inf}}, "analysis.tol", "must be finite"),
        ({"periods": [2.0, 0.0]}, "periods", "must be > 0, got 0.0"),
    ],
)
def test_study_positive_numbers_are_checked_by_validate(patch, field, message):
    from bearing_model.study import normalise_study

    with pytest.raises(InputError) as ei:
        normalise_study({**_STUDY, **patch})
    assert ei.value.field == field
    assert message in str(ei.value)
