"""The compiled time-history driver (issue 16) against the Python reference loops.

``run_analysis`` runs a VFSBearing on the compiled driver (kernel/vfs_analysis*.c around the
element's vfs_trial) and everything else, or ``compiled=False``, on the Python loops (rigid.py,
stick.py), the reference: the two must give the same histories, EDPs and energies to 1e-9 of
the peak, with the same Newton iteration and sub-division counts, on sine, synthetic and real
records, 1-D and 2-D, quasi-static and dynamic vertical, and stick models. With the element
compiled as Python computes hypot (-DVFS_EXACT_HYPOT) the rigid loops are equal to the bit.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bearing_model import BearingSpec, VFSBearing, fast, kernel, load_bearing
from bearing_model.analysis import compiled as cdrv
from bearing_model.analysis import make_element, run_analysis
from bearing_model.analysis.groundmotion import (
    G,
    GroundMotion,
    fema_p695_available,
    load_fema_p695,
    load_ground_motion,
    read_csv,
    synthetic,
)
from bearing_model.analysis.integrator import stored_energy_fn
from bearing_model.analysis.rigid import rigid_loop
from bearing_model.analysis.structure import uniform_structure
from bearing_model.element import State
from bearing_model.errors import ConvergenceError, GeometryError, InputError

DATA = Path(__file__).resolve().parents[3] / "data" / "ground_motions"
W = 80e3
TOL = 1e-9

pytestmark = pytest.mark.needs_kernel(driver=True)


@pytest.fixture(scope="module")
def elcentro():
    return read_csv(DATA / "elcentro1940_array9_180.csv")


def _mokha() -> BearingSpec:
    """One ring, R 4.5 m, Mokha law (velocity tangent in the Jacobian)."""
    d = load_bearing("table2.3-fps").to_dict()
    d["radius_of_curvature"] = 4.5
    d["rings"] = [{"outer_radius": d["rings"][-1]["outer_radius"],
                   "friction": {"law": "mokha", "mu_max": 0.07, "mu_ratio": 0.5, "alpha": 20.0}}]
    return BearingSpec.from_dict(d)


def _vertical_spec() -> BearingSpec:
    d = load_bearing("table2.3-fps").to_dict()
    d["vertical"] = {"k_compression": W / G * (2 * math.pi / 0.03) ** 2, "k_tension": 0.0}
    return BearingSpec.from_dict(d)


def _scale(ref, k: str) -> float:
    h = ref.history
    if k.startswith("E_"):
        return float(np.max(np.abs(h["E_input"])))
    if k.startswith(("u", "v", "a")) or k in ("ux", "uy"):
        return float(np.max(np.abs(h[k]))) or ref.edp["peak_displacement"] or 1.0
    return float(np.max(np.abs(h[k]))) or 1.0


def assert_same(ref, got, tol: float = TOL) -> None:
    """Every history to ``tol`` of its own peak (energies: of the peak input), every EDP to
    ``tol`` relative, the same solver statistics."""
    assert ref.stats["driver"] == "python" and got.stats["driver"] == "compiled"
    assert set(ref.history) == set(got.history)
    for k, a in ref.history.items():
        err = float(np.max(np.abs(a - got.history[k]))) / _scale(ref, k)
        assert err <= tol, (k, err)
    for k, v in ref.edp.items():
        w = got.edp[k]
        if isinstance(v, list):
            assert np.allclose(v, w, rtol=tol, atol=0.0), k
        elif isinstance(v, bool):
            assert v == w, k
        elif k == "peak_displacement_time":
            assert abs(v - w) <= ref.meta["dt"], k  # the argmax of two equal peaks may move
        else:
            assert math.isclose(v, w, rel_tol=tol, abs_tol=tol * ref.edp["peak_displacement"]), k
    for k in ("newton_iterations", "subdivided_steps", "max_subdivision_level",
              "unconverged_steps"):
        assert ref.stats[k] == got.stats[k], k
    assert math.isclose(ref.energy["E_input"], got.energy["E_input"], rel_tol=tol)
    assert got.energy["residual_over_input"] < 0.01


def _both(bearing, gm, weight=W, structure=None, **kw):
    ref = run_analysis(bearing, gm, weight, structure, compiled=False, **kw)
    got = run_analysis(bearing, gm, weight, structure, **kw)
    return ref, got


def _sine(T: float, amp: float, dur: float = 12.0, dt: float = 0.005, bi: bool = False):
    t = np.arange(0.0, dur + 1e-9, dt)
    w = 2 * np.pi / T
    return GroundMotion(dt, amp * G * np.sin(w * t), amp * G * np.cos(w * t) if bi else None)


# ------------------------------------------------------------------------------ rigid mass
@pytest.mark.parametrize("bearing", ["table2.3-fps", "table2.2-vfs"])
@pytest.mark.parametrize(
    "record",
    ["sine", "sine-orbit", "synthetic", "synthetic-xy", "elcentro", "elcentro-x2", "maule-xy"],
)
def test_rigid_mass_compiled_equals_reference(bearing, record, elcentro):
    gms = {
        "sine": lambda: _sine(1.5, 0.2),
        "sine-orbit": lambda: _sine(2.5, 0.15, bi=True),
        "synthetic": lambda: synthetic(20.0, 0.01, 0.4 * G, seed=11),
        "synthetic-xy": lambda: synthetic(20.0, 0.01, 0.4 * G, seed=12, bidirectional=True),
        "elcentro": lambda: elcentro,
        "elcentro-x2": lambda: elcentro.scaled(2.0),
        "maule-xy": lambda: _maule(),
    }
    ref, got = _both(bearing, gms[record]())
    assert_same(ref, got)


def _maule() -> GroundMotion:
    a = load_ground_motion(DATA / "maule2010_papudo_L_bp0.1-25Hz.csv")
    b = load_ground_motion(DATA / "maule2010_papudo_T_bp0.1-25Hz.csv")
    n = min(a.n, b.n)
    return GroundMotion(a.dt, a.ag_x[:n], b.ag_x[:n], name="Maule 2010 Papudo L+T")


@pytest.mark.skipif(not fema_p695_available(), reason="fema-p695 not installed")
def test_fema_p695_records_compiled_equals_reference():
    for gm in load_fema_p695("farfield", normalized=True, records=[1, 5], bidirectional=True):
        gm = gm.scaled(2.0)
        assert_same(*_both("table2.2-vfs", gm))
        assert_same(*_both("table2.3-fps", GroundMotion(gm.dt, gm.ag_x)))


def test_velocity_dependent_law_and_many_bearings(elcentro):
    assert_same(*_both(_mokha(), elcentro.scaled(1.5), 1e6))
    assert_same(*_both("table2.2-vfs", synthetic(15.0, 0.01, 0.4 * G, seed=3,
                                                  bidirectional=True), 4 * W, n_bearings=4))


def test_subdivision_and_accepted_steps_are_counted_alike(elcentro):
    ref, got = _both("table2.2-vfs", elcentro, max_iter=2)
    assert ref.stats["subdivided_steps"] > 0
    assert_same(ref, got)
    ref, got = _both("table2.2-vfs", synthetic(20.0, 0.01, 0.4 * G, seed=3, bidirectional=True),
                     max_iter=2)
    assert ref.stats["subdivided_steps"] > 100 and ref.stats["max_subdivision_level"] >= 1
    assert_same(ref, got)
    ref, got = _both("table2.2-vfs", elcentro, max_iter=1, max_subdivisions=1,
                     on_failure="accept")
    assert ref.stats["unconverged_steps"] > 0
    assert_same(ref, got)


def test_vertical_input_quasi_static_with_uplift_and_dynamic():
    gm = synthetic(10.0, 0.01, 0.3 * G, seed=2)
    z = np.zeros(gm.n)
    z[300:320] = -1.5 * G
    ref, got = _both("table2.3-fps", GroundMotion(gm.dt, gm.ag_x, ag_z=z))
    assert ref.edp["uplift"]
    assert_same(ref, got)
    g = synthetic(8.0, 0.005, 0.35 * G, seed=3, bidirectional=True)
    gz = GroundMotion(g.dt, g.ag_x, g.ag_y, ag_z=0.3 * G * np.sin(2 * np.pi * g.t / 0.4))
    ref, got = _both(_vertical_spec(), gz, vertical="dynamic")
    assert ref.meta["vertical"] == got.meta["vertical"] == "dynamic"
    assert_same(ref, got)


# ----------------------------------------------------------------------------- stick models
@pytest.mark.parametrize("stories, bi, damping", [
    (1, False, {"type": "stiffness", "ratio": 0.01}),
    (3, True, {"type": "rayleigh", "ratio": 0.02, "modes": [1, 2]}),
    (5, True, {"type": "stiffness", "ratio": 0.01}),
])
def test_stick_models_compiled_equal_reference(stories, bi, damping, elcentro):
    m = 4 * W / G / (stories + 1)
    st = uniform_structure(stories, m, 2e8 / stories, n_bearings=4, damping=damping)
    gm = synthetic(20.0, 0.01, 0.35 * G, seed=3, bidirectional=bi)
    ref, got = _both("table2.2-vfs", gm, None, st, bidirectional=bi)
    assert any(k.startswith("a_floor") for k in got.history)
    assert_same(ref, got)
    ref, got = _both("table2.3-fps", elcentro.scaled(1.5), None, st, max_iter=2)
    assert_same(ref, got)


def test_stick_reference_is_stable_against_roundoff():
    """A perturbation of the record by 1e-15 stays at roundoff (before the bearing dofs were
    taken where the element was evaluated, it grew 1.6x a step up to 3e-7 of the peak)."""
    st = uniform_structure(1, 2 * W / G, 2e8, n_bearings=4,
                           damping={"type": "stiffness", "ratio": 0.01})
    g = synthetic(20.0, 0.01, 0.35 * G, seed=3)
    g2 = GroundMotion(g.dt, g.ag_x * (1 + 1e-15))
    for comp in (False, None):
        a = run_analysis("table2.2-vfs", g, None, st, compiled=comp)
        b = run_analysis("table2.2-vfs", g2, None, st, compiled=comp)
        peak = np.max(np.abs(a.history["Fx"]))
        assert np.max(np.abs(a.history["Fx"] - b.history["Fx"])) < 1e-10 * peak


# ------------------------------------------------------------------------------- errors
def test_errors_are_the_references(elcentro):
    for kw in ({"max_iter": 1, "max_subdivisions": 1}, {}):
        gm = elcentro if kw else elcentro.scaled(40.0)
        errs = []
        for comp in (False, None):
            with pytest.raises((ConvergenceError, GeometryError)) as ei:
                run_analysis("table2.2-vfs" if kw else "table2.3-fps", gm, W, compiled=comp,
                             **kw)
            errs.append((type(ei.value), str(ei.value)))
        assert errs[0] == errs[1]


def test_which_driver_runs(elcentro):
    ml = {"model": "multilinear-constant-n", "mu": 0.05, "R": 4.16, "beta": 0.0}
    assert run_analysis(ml, elcentro, W).stats["driver"] == "python"
    assert run_analysis({"model": "multilinear", "mu": 0.05, "R": 4.16, "beta": 0.0},
                        elcentro, W).stats["driver"] == "python"
    assert run_analysis("table2.3-fps", elcentro, W, fast=False).stats["driver"] == "python"
    with pytest.raises(InputError) as ei:
        run_analysis(ml, elcentro, W, compiled=True)
    assert ei.value.field == "compiled"
    with pytest.raises(InputError):
        run_analysis("table2.3-fps", elcentro, W, fast=False, compiled=True)
    # a subclass may change set_trial: the reference runs it
    spec = load_bearing("table2.3-fps")

    class Sub(VFSBearing):
        pass

    assert run_analysis(spec, elcentro, W, element=Sub(spec, weight=W)).stats["driver"] == \
        "python"


def test_progress_callback_reports_the_end():
    calls = []
    gm = synthetic(5.0, 0.01, 2.0)
    res = run_analysis("table2.3-fps", gm, W, progress=lambda i, n: calls.append((i, n)))
    assert res.stats["driver"] == "compiled" and calls[-1] == (gm.n - 1, gm.n - 1)


# --------------------------------------------------------------- state, law state and dt
def test_law_state_rides_through_and_the_element_ends_committed(elcentro):
    start = {"committed": {"upx": 0.0, "upy": 0.0, "slip": 0.0, "work": 0.0,
                           "law": [1.5, 2.5, 3.5]}}
    ends = []
    for comp in (False, None):
        el = make_element("table2.2-vfs", W)
        el.set_state(start)
        res = run_analysis("table2.2-vfs", elcentro, W, element=el, compiled=comp, max_iter=2)
        assert res.stats["subdivided_steps"] > 0  # commits and sub-step restores
        ends.append(el.committed)
    assert ends[0].law == ends[1].law == (1.5, 2.5, 3.5)
    assert ends[1].slip > 0 and math.isclose(ends[0].slip, ends[1].slip, rel_tol=1e-12)
    assert math.isclose(ends[0].work, ends[1].work, rel_tol=1e-12)


def test_the_substep_size_reaches_the_element(monkeypatch, elcentro):
    """The reference passes each (sub)step's size to the element's trial as dt (history laws
    such as frictional heating integrate over it); the compiled driver passes the same to
    vfs_trial (seen in the inputs of a failed trial it reports)."""
    import bearing_model.element as element

    seen = set()
    real = element.trial

    def spy(p, st, ux, uy=0.0, vx=0.0, vy=0.0, W=0.0, uz=None, dt=0.0):
        seen.add(dt)
        return real(p, st, ux, uy, vx, vy, W, uz, dt)

    monkeypatch.setattr(element, "trial", spy)
    res = run_analysis("table2.2-vfs", elcentro, W, compiled=False, max_iter=2)
    assert res.stats["max_subdivision_level"] >= 1
    assert {0.0, elcentro.dt, elcentro.dt / 2} <= seen
    assert all(d == 0.0 or math.log2(elcentro.dt / d).is_integer() for d in seen)
    # the compiled driver: a trial outside the surface, its inputs reported
    el = make_element("table2.3-fps", W)
    gm = elcentro.scaled(40.0)
    job = cdrv._Job(el, cdrv.MODEL_RIGID_X, 1, gm.n, gm.dt, 1e-8 * W, 25, 6, "raise", W,
                    {"agx": np.ascontiguousarray(gm.ag_x)})
    job.c.mass = W / G
    r = cdrv._run(job, {}, fast.kernel_library())
    assert r.code == cdrv.ERR_ELEMENT and r.element_code == fast.ERR_GEOMETRY
    assert r.err_in[6] == gm.dt


# ----------------------------------------------------------- bit-identical with exact hypot
@pytest.fixture(scope="module")
def exact_lib(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    so = tmp_path_factory.mktemp("driver") / "libvfs_driver.so"
    srcs = [str(p) for p in (*kernel.SOURCES, *kernel.ANALYSIS_SOURCES)]
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-fPIC",
                    "-shared", "-DVFS_EXACT_HYPOT", "-I", str(kernel.DIR), *srcs, "-o", str(so),
                    "-lm"], check=True, capture_output=True, text=True)
    lib = fast.load_library(so)
    assert cdrv.declare(lib)
    return lib


@pytest.mark.parametrize("bi", [False, True])
@pytest.mark.parametrize("max_iter", [25, 2])
def test_rigid_loops_bit_identical_with_pythons_hypot(exact_lib, bi, max_iter):
    g = synthetic(20.0, 0.01, 0.4 * G, seed=4, bidirectional=bi)
    agy = g.ag_y if bi else None
    Wh = np.full(g.n, W)
    out = []
    for run in ("python", "compiled"):
        el = make_element("table2.2-vfs", W)
        if run == "python":
            h, s = rigid_loop(el, W / G, 1, g.ag_x, agy, g.dt, 1e-8 * W, max_iter, 6, "raise",
                              None, stored_energy_fn(el, W), Wh, False)
        else:
            h, s = cdrv.rigid(el, W / G, 1, g.ag_x, agy, g.dt, 1e-8 * W, max_iter, 6, "raise",
                              Wh, False, lib=exact_lib)
        out.append((h, s, el.committed))
    (h1, s1, e1), (h2, s2, e2) = out
    assert s1["subdivided_steps"] == s2["subdivided_steps"]
    assert (max_iter == 2) == (s1["subdivided_steps"] > 0)
    for k in h1:
        assert np.array_equal(h1[k], h2[k]), k
    assert e1 == e2


# ------------------------------------------------------------------------------ batches
def _designs():
    out = []
    for R, mu in ((2.0, 0.04), (3.0, 0.06), (4.0, 0.08)):
        d = load_bearing("table2.3-fps").to_dict()
        d["radius_of_curvature"] = R
        d["rings"] = [{"outer_radius": 0.6, "friction": {"law": "coulomb", "mu": mu}}]
        out.append(BearingSpec.from_dict(d))
    return out


def test_batch_equals_run_analysis_and_threads_change_nothing(elcentro):
    recs = [elcentro, synthetic(15.0, 0.005, 0.5 * G, seed=8)]
    jobs, refs = [], []
    for g in recs:
        for spec in _designs():
            jobs.append(cdrv.RigidJob(make_element(spec, W / 2), W, g.dt, g.ag_x, n_bearings=2,
                                      on_failure="accept"))
            refs.append(run_analysis(spec, g, W, n_bearings=2, vertical=False,
                                     on_failure="accept", compiled=False))
    one = cdrv.run_batch(jobs)
    two = cdrv.run_batch(jobs, threads=2)
    for ref, a, b in zip(refs, one, two, strict=True):
        assert a.error is None and a.edp == b.edp and a.stats["newton_iterations"] == \
            b.stats["newton_iterations"]
        for k, v in ref.edp.items():
            if k == "peak_displacement_time":
                assert abs(v - a.edp[k]) <= ref.meta["dt"]
            elif isinstance(v, list):
                assert np.allclose(v, a.edp[k], rtol=TOL, atol=0.0), k
            else:
                assert math.isclose(v, a.edp[k], rel_tol=TOL, abs_tol=1e-12), k
        for k in ("newton_iterations", "subdivided_steps", "unconverged_steps"):
            assert ref.stats[k] == a.stats[k]
        assert math.isclose(ref.energy["residual_over_input"], a.energy["residual_over_input"],
                            rel_tol=1e-6, abs_tol=1e-12)
    assert all(j.element.committed == State() for j in jobs)  # the elements are not touched


def test_batch_keeps_each_jobs_error(elcentro):
    spec = _designs()[0]
    big = elcentro.scaled(40.0)
    jobs = [cdrv.RigidJob(make_element(spec, W), W, g.dt, g.ag_x) for g in (elcentro, big)]
    ok, bad = cdrv.run_batch(jobs)
    assert ok.error is None and ok.edp["peak_displacement"] > 0
    with pytest.raises(GeometryError) as ei:
        run_analysis(spec, big, W, compiled=False)
    assert type(bad.error) is GeometryError and str(bad.error) == str(ei.value)
    ml = make_element({"model": "multilinear-constant-n", "mu": 0.05, "R": 4.16, "beta": 0.0}, W)
    with pytest.raises(InputError):
        cdrv.run_batch([cdrv.RigidJob(ml, W, elcentro.dt, elcentro.ag_x)])


def test_record_csv_parsed_at_once_equals_row_by_row(tmp_path):
    """The ground-motion CSV reader parses a clean table at once (part of `vfs analyze`'s
    reading time) with the values of the cell-by-cell parse, which still names a bad cell."""
    from bearing_model.analysis import groundmotion as gmod
    from bearing_model.analysis.groundmotion import write_csv

    p = tmp_path / "r.csv"
    write_csv(p, synthetic(5.0, 0.005, 0.4 * G, seed=2, bidirectional=True))
    lines = gmod.data_lines(p)
    fast_ = gmod._parse_rows(lines[1:], 3, [0, 1, 2])
    slow = gmod._parse_row_by_row(p, lines[1:], ["t", "ag_x", "ag_y"], [0, 1, 2])
    assert fast_ is not None and np.array_equal(fast_, slow)
    text = p.read_text().splitlines()
    text[7] = text[7].replace(text[7].split(",")[1], "x1", 1)
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError) as ei:
        read_csv(p)
    # the 7th data row, the column, the cell
    assert ei.value.row == 7 and ei.value.field == "ag_x" and "'x1'" in str(ei.value)


def test_the_gil_is_released_during_a_compiled_batch():
    """Python code runs in another thread while the driver computes (ctypes releases the GIL
    around the call), so threads can run analyses in parallel: the main thread keeps counting
    during the C call at a good fraction of its own rate (measured 0.7-1.1; the same library
    loaded with ctypes.PyDLL, which holds the GIL, gives 0.05-0.07)."""
    import threading

    recs = [synthetic(20.0, 0.01, 0.35 * G, seed=s) for s in range(100)]
    built = [cdrv._batch_job(cdrv.RigidJob(make_element("table2.2-vfs", W), W, g.dt, g.ag_x))
             for g in recs]
    cjobs = (cdrv.CJob * len(built))(*(b.c for b in built))
    res = (cdrv.CResult * len(built))()
    lib = fast.kernel_library()
    cdrv.declare(lib)

    def count(ev: threading.Event) -> int:
        k = 0
        while not ev.is_set():
            k += 1
        return k

    import time

    ev = threading.Event()
    timer = threading.Timer(0.1, ev.set)
    t0 = time.perf_counter()
    timer.start()
    alone = count(ev) / (time.perf_counter() - t0)
    ev = threading.Event()

    def run() -> None:
        lib.vfs_analysis_batch(len(built), cjobs, res)
        ev.set()

    t = threading.Thread(target=run)
    t1 = time.perf_counter()
    t.start()
    during = count(ev)
    span = time.perf_counter() - t1
    t.join()
    assert all(r.code == cdrv.OK for r in res)
    assert during > 0.25 * alone * span, (during, alone, span)
