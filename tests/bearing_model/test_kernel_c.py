"""The pure-C element kernel (bearing_model/kernel) against the Python reference trial.

Property tests over random bearings (1-5 rings of Coulomb, Mokha and VelDependent friction,
flat and curved, load- and displacement-controlled vertical behaviour, uplift) and random
committed states and inputs: every Response field, the tangent included, and the new state agree
to 1e-12 (the installed extension, libm's hypot), and exactly for the kernel compiled alone with
``cc -std=c99 -DVFS_EXACT_HYPOT`` (Python's hypot); the errors are the reference's exceptions.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from bearing_model import fast, kernel, load_bearing, simulate
from bearing_model.element import Params, State, trial
from bearing_model.errors import BearingSpecError, InputError
from bearing_model.friction import Coulomb, Mokha, VelDependent, make_friction
from bearing_model.spec import BearingSpec, Ring

needs_lib = pytest.mark.needs_kernel
CC = shutil.which("cc") or shutil.which("gcc")

#: field groups of Response compared against a common scale, the largest of the group and a floor
#: (a component next to larger ones of its group is compared to the group's size; the uncovered
#: fraction 1 - A/A_pad, a difference, to the pad's 1)
GROUPS = (
    (("Fx", "Fy", "N", "W"), 0.0),
    (("mu",), 0.0),
    (("r",), 0.0),
    (("uncovered",), 1.0),
    (("kxx", "kxy", "kyx", "kyy", "kxz", "kyz"), 0.0),
    (("cxx", "cxy", "cyx", "cyy"), 0.0),
    (("kzx", "kzy", "kzz"), 0.0),
)
EXACT = ("sliding", "uplift", "iterations")


# --- strategies -----------------------------------------------------------------------------

law = st.one_of(
    st.builds(Coulomb, st.floats(0.0, 0.15)),
    st.builds(Mokha, st.floats(0.0, 0.15), st.floats(0.05, 1.0), st.floats(0.0, 120.0)),
    st.builds(VelDependent, st.floats(0.0, 0.12), st.floats(0.0, 0.15), st.floats(0.0, 120.0)),
)


@st.composite
def bearings(draw) -> Params:
    n = draw(st.integers(1, 5))
    gaps = draw(st.lists(st.floats(0.01, 0.3), min_size=n, max_size=n))
    radii = list(np.cumsum(gaps) + 0.02)
    rings = tuple(Ring(float(ro), draw(law)) for ro in radii)
    r0 = draw(st.floats(0.02, 0.25))
    flat = draw(st.integers(0, 3)) == 0
    R = math.inf if flat else draw(st.floats(radii[-1] + 0.2, 10.0))
    assume(r0 < R)  # the pad inside the sliding surface (BearingSpec refuses r0 >= R)
    vertical = draw(st.sampled_from(["load", "displacement"]))
    kc = draw(st.floats(1e8, 5e9))
    kt = draw(st.sampled_from([0.0, 1e7, 3e8]))
    spec = BearingSpec(
        R, r0, rings, activation_displacement=None, k_init=draw(st.floats(1e6, 5e9)),
        k_compression=kc, k_tension=kt, max_iter=draw(st.sampled_from([1, 2, 3, 25])),
        tol=draw(st.sampled_from([1e-10, 1e-6])),
    )
    p = Params(spec, spec.k_init, vertical)  # type: ignore[arg-type]
    p.n_dep = draw(st.booleans())  # also run the re-evaluation of phi in every Newton iteration
    return p


def _coord(scale: float):
    return st.one_of(st.just(0.0), st.floats(-scale, scale))


@st.composite
def cases(draw):
    p = draw(bearings())
    reach = p.radii[-1] + p.r0 if p.flat else p.R
    u = _coord(1.05 * reach)
    ux, uy = draw(u), draw(u)
    if draw(st.booleans()):  # anywhere
        upx, upy = draw(_coord(0.4 * reach)), draw(_coord(0.4 * reach))
    else:  # near the slider: sticking is reached too
        upx, upy = ux + draw(_coord(1e-4)), uy + draw(_coord(1e-4))
    state = State(upx, upy, draw(st.floats(0.0, 10.0)), draw(st.floats(0.0, 1e6)))
    vx, vy = draw(_coord(2.0)), draw(_coord(2.0))
    W = draw(st.one_of(st.floats(-2e5, 6e6), st.just(0.0)))
    uz = draw(st.one_of(st.floats(-0.004, 0.006), st.just(0.0)))
    bad = draw(st.sampled_from([None] * 12 + ["ux", "vy", "W", "uz", "uz_none"]))
    if bad == "ux":
        ux = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    elif bad == "vy":
        vy = math.nan
    elif bad == "W":
        W = draw(st.sampled_from([math.nan, math.inf]))
    elif bad == "uz":
        uz = math.nan
    return p, state, (ux, uy, vx, vy, W, None if bad == "uz_none" else uz)


# --- comparison -----------------------------------------------------------------------------


def _outcome(fn, *args):
    try:
        return fn(*args), None
    except Exception as exc:  # the error is compared, not swallowed
        return None, exc


def _assert_same(ref, got, rtol: float, u: tuple[float, float] = (0.0, 0.0)) -> None:
    """Same exception, or the same response and state to ``rtol`` of their scale. The state's
    scale is the displacement's (``u``: the trial and the committed plastic displacements; the
    plastic increment ends in a difference s - F_yield, whose error is an ulp of s / k_init in
    metres, and the new plastic displacement in a sum with the committed one) and the work's
    that times the force."""
    (r_ok, r_exc), (g_ok, g_exc) = ref, got
    if r_exc is not None or g_exc is not None:
        assert type(g_exc) is type(r_exc), (r_exc, g_exc)
        assert str(g_exc) == str(r_exc)
        for attr in ("field", "row", "iterations"):
            assert getattr(g_exc, attr, None) == getattr(r_exc, attr, None)
        if hasattr(r_exc, "residual"):
            assert g_exc.residual == pytest.approx(r_exc.residual, rel=1e-6, abs=1e-12)
        return
    (a, sa), (b, sb) = r_ok, g_ok
    for f in EXACT:
        assert getattr(a, f) == getattr(b, f), f
    for group, floor in GROUPS:
        scale = max(floor, *(abs(getattr(a, f)) for f in group))
        for f in group:
            x, y = getattr(a, f), getattr(b, f)
            if x == y or (math.isnan(x) and math.isnan(y)):
                continue
            assert abs(x - y) <= rtol * scale, (f, x, y)
    u_scale = max(abs(sa.upx), abs(sa.upy), *map(abs, u))
    for f, scale in (("upx", u_scale), ("upy", u_scale), ("slip", max(sa.slip, u_scale)),
                     ("work", max(sa.work, (abs(a.Fx) + abs(a.Fy)) * u_scale))):
        x, y = getattr(sa, f), getattr(sb, f)
        assert x == y or abs(x - y) <= rtol * scale, (f, x, y)


def _run_both(p, state, args, lib=None):
    k = fast.Kernel(p, lib)
    ref = _outcome(trial, p, state, *args)
    got = _outcome(k.trial, state, *args)
    return ref, got


# --- the installed extension ----------------------------------------------------------------

SETTINGS = settings(max_examples=600, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@needs_lib
@SETTINGS
@given(cases())
def test_c_trial_equals_python_trial(case):
    p, state, args = case
    ref, got = _run_both(p, state, args)
    _assert_same(ref, got, 1e-12, (*args[:2], state.upx, state.upy))


@needs_lib
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_c_trial_covers_every_branch(case):
    """The same comparison, restricted to valid input, so that the random cases reach sliding,
    sticking and uplift in both vertical modes rather than mostly errors."""
    p, state, args = case
    ref = _outcome(trial, p, state, *args)
    assume(ref[1] is None)
    _assert_same(ref, _outcome(fast.Kernel(p).trial, state, *args), 1e-12,
                 (*args[:2], state.upx, state.upy))


@needs_lib
def test_branches_reached():
    """The strategies do reach every regime (a guard on the property tests above)."""
    seen = set()
    rng = np.random.default_rng(3)
    spec = load_bearing("table2.5-group2").replace(k_compression=2e9, k_tension=1e8)
    for vertical in ("load", "displacement"):
        p = Params(spec, spec.k_initial(1e6), vertical)
        k = fast.Kernel(p)
        for _ in range(400):
            u = rng.uniform(-0.3, 0.3, 2)
            near = rng.random() < 0.5  # plastic displacement near u: sticking
            st_ = State(*(u + rng.uniform(-1e-5, 1e-5, 2) if near else rng.uniform(-0.1, 0.1, 2)),
                        0.0, 0.0)
            args = (*u, *rng.uniform(-1, 1, 2), rng.uniform(-2e5, 2e6), rng.uniform(-1e-3, 2e-3))
            (a, sa), (b, sb) = trial(p, st_, *args), k.trial(st_, *args)
            seen.add((vertical, a.sliding, a.uplift))
            _assert_same(((a, sa), None), ((b, sb), None), 1e-12, (*args[:2], st_.upx, st_.upy))
    assert seen >= {(v, s, u) for v in ("load", "displacement") for s, u in
                    ((True, False), (False, False), (False, True))}


@needs_lib
def test_tangent_is_the_derivative_of_the_c_return_map():
    """kxx..kyz of the C kernel against central differences of its own forces."""
    spec = load_bearing("table2.5-group2").replace(k_compression=2e9)
    p = Params(spec, spec.k_initial(1e6), "displacement")
    k = fast.Kernel(p)
    st0 = State(0.03, -0.01, 0.0, 0.0)
    x = np.array([0.16, 0.05, 0.3, -0.2, 0.0, 4e-4])  # ux uy vx vy W uz

    def F(x):
        r, _ = k.trial(st0, *x)
        return np.array([r.Fx, r.Fy, r.W])

    r, _ = k.trial(st0, *x)
    assert r.sliding
    h = 1e-7
    cols = {}
    for j in (0, 1, 2, 3, 5):
        e = np.zeros(6)
        e[j] = h
        cols[j] = (F(x + e) - F(x - e)) / (2 * h)
    num = {"kxx": cols[0][0], "kxy": cols[1][0], "kyx": cols[0][1], "kyy": cols[1][1],
           "cxx": cols[2][0], "cxy": cols[3][0], "cyx": cols[2][1], "cyy": cols[3][1],
           "kxz": cols[5][0], "kyz": cols[5][1]}
    vertical = {"kzx": cols[0][2], "kzy": cols[1][2], "kzz": cols[5][2]}
    scale = max(abs(r.kxx), abs(r.kyy))
    for f, v in num.items():
        assert abs(getattr(r, f) - v) <= 1e-5 * scale, (f, getattr(r, f), v)
    for f, v in vertical.items():
        assert abs(getattr(r, f) - v) <= 1e-6 * r.kzz, (f, getattr(r, f), v)


@needs_lib
def test_history_is_a_loop_over_trial():
    """run_history (the C loop) equals committing the C and the Python trial step by step."""
    spec = load_bearing("table2.5-group2")
    p = Params(spec, spec.k_initial(1e6))
    p.n_dep = True
    t = np.linspace(0.0, 3.0, 600)
    ux, uy = 0.25 * np.sin(2.1 * t), 0.1 * np.sin(3.3 * t)
    vx, vy = np.gradient(ux, t), np.gradient(uy, t)
    W = 1e6 * (0.6 + np.sin(4 * t))  # through uplift and re-contact
    st0 = State(0.001, 0.0, 0.5, 10.0)
    out, final, (code, _row, _val) = fast.run_history(p, ux, uy, vx, vy, W, st0)
    assert code == fast.OK
    k = fast.Kernel(p)
    sc, sp = st0, st0
    for i in range(len(t)):
        rc, sc = k.trial(sc, ux[i], uy[i], vx[i], vy[i], W[i])
        rp, sp = trial(p, sp, ux[i], uy[i], vx[i], vy[i], W[i])
        row = (rc.Fx, rc.Fy, rc.N, rc.W, rc.mu, rc.r, rc.uncovered, rc.sliding, rc.uplift,
               sc.slip, sc.work)
        assert tuple(out[i][:11]) == row
        assert math.isnan(out[i][11])  # the temperature column: no frictional heating
        _assert_same(((rp, sp), None), ((rc, sc), None), 1e-12, (ux[i], uy[i]))
    assert final == sc
    assert out[:, 8].any() and out[:, 7].any()


@needs_lib
def test_history_error_row_and_state():
    spec = load_bearing("table2.5-group2")
    p = Params(spec, spec.k_initial(1e6))
    ux = np.array([0.0, 0.1, 0.2, 9.0, 0.1])
    z = np.zeros(5)
    out, final, (code, row, val) = fast.run_history(p, ux, z, z, z, np.full(5, 1e6))
    assert (code, row, val) == (fast.ERR_GEOMETRY, 3, 9.0)
    _, st2, _ = fast.run_history(p, ux[:3], z[:3], z[:3], z[:3], np.full(3, 1e6))
    assert final == st2  # the state committed before the failing step


@needs_lib
def test_invalid_kernel_parameters_are_refused():
    spec = load_bearing("table2.5-group2")
    p = Params(spec, spec.k_initial(1e6))
    c = fast.compile_params(p)
    assert c is not None
    c.law[1].kind = 99
    where = ctypes.c_int()
    lib = fast.kernel_library()
    assert lib.vfs_check_params(ctypes.byref(c), ctypes.byref(where)) == fast.ERR_PARAMS
    assert where.value == 1
    o, s = fast.CResponse(), fast.CState()
    code = lib.vfs_trial(ctypes.byref(c), ctypes.byref(s), 0.1, 0.0, 0.1, 0.0, 1e6, 0.0, 1e-3,
                         ctypes.byref(o), ctypes.byref(s))
    assert code == fast.ERR_PARAMS and o.err_value == 1.0
    c.n_rings = fast.MAX_RINGS + 1
    code = lib.vfs_trial(ctypes.byref(c), ctypes.byref(s), 0.1, 0.0, 0.1, 0.0, 1e6, 0.0, 1e-3,
                         ctypes.byref(o), ctypes.byref(s))
    assert code == fast.ERR_PARAMS


# --- which laws the kernel runs -------------------------------------------------------------


class _PressureLaw:
    """A user law without kernel form (runs on the Python path)."""

    law = "pressure_test"
    depends_on_normal = True
    mu_high = 0.06

    def evaluate(self, speed, normal):
        return 0.05 + 1e-9 * normal, 0.0, 1e-9

    def to_dict(self):
        return {"law": self.law}


class _SlowerMokha(Mokha):
    """A subclass that changes evaluate but inherits Mokha's kernel_form."""

    def evaluate(self, speed, normal):
        mu, dv, dn = super().evaluate(speed, normal)
        return 0.5 * mu, 0.5 * dv, dn


def test_kernel_forms_of_the_laws():
    assert Coulomb(0.05).kernel_form() == (1, (0.05, 0.0, 0.0))
    m = Mokha(0.1, 0.4, 30.0)
    assert fast.kernel_form(m) == (1, (0.1, 0.1 * (1.0 - 0.4), 30.0))
    assert fast.kernel_form(VelDependent(0.03, 0.09, 20.0)) == (1, (0.09, 0.09 - 0.03, 20.0))
    assert fast.kernel_form(_PressureLaw()) is None
    assert fast.kernel_form(_SlowerMokha(0.1, 0.4, 30.0)) is None
    for lw in (Coulomb(0.05), m, VelDependent(0.03, 0.09, 20.0)):
        _kind, (mf, drop, rate) = lw.kernel_form()
        for v in (0.0, 0.013, 0.4):
            assert lw.evaluate(v, 1e6)[0] == (mf - drop * math.exp(-rate * v) if drop else mf)


@pytest.mark.parametrize("law_obj", [_PressureLaw(), _SlowerMokha(0.1, 0.4, 30.0)])
def test_laws_without_kernel_form_run_on_the_reference_path(group2, law_obj):
    rings = (group2.rings[0], Ring(group2.rings[1].outer_radius, law_obj))
    spec = group2.replace(rings=rings)
    p = Params(spec, spec.k_initial(1e6))
    assert fast.compile_params(p) is None and not fast.applicable(p)
    assert fast.law_arrays(p) is None
    t = np.linspace(0, 2, 300)
    u = 0.3 * np.sin(3 * t)
    a = simulate(spec, t, u, W=1e6)  # the default picks the reference path
    b = simulate(spec, t, u, W=1e6, fast=False)
    assert np.array_equal(a["Fx"], b["Fx"])
    with pytest.raises(InputError, match="compiled kernel"):
        fast.Kernel(p)


@needs_lib
def test_law_arrays_and_applicable(group2):
    p = Params(group2, group2.k_initial(1e6))
    mf, dr, ra = fast.law_arrays(p)
    assert list(mf) == [0.070, 0.092] and list(ra) == [20.0, 20.0]
    assert fast.applicable(p) and fast.compile_params(p).n_rings == 2


def test_friction_fields_are_validated_with_the_field_name():
    with pytest.raises(BearingSpecError, match=r"rings\[0\].friction.alpha: missing"):
        make_friction({"law": "mokha", "mu_max": 0.1, "mu_ratio": 0.5}, "rings[0].friction")
    with pytest.raises(BearingSpecError, match="friction.mu: must be a number, got 'x'"):
        make_friction({"law": "coulomb", "mu": "x"})
    with pytest.raises(BearingSpecError, match="friction.mu: must be a number, got True"):
        make_friction({"law": "coulomb", "mu": True})
    with pytest.raises(BearingSpecError, match="friction.mu_fast: must be finite, got inf"):
        make_friction({"law": "vel_dependent", "mu_slow": 0.1, "mu_fast": math.inf,
                       "trans_rate": 1.0})


# --- the kernel compiled alone (plain C99, no Python) ---------------------------------------


@pytest.fixture(scope="module")
def standalone(tmp_path_factory):
    """The kernel sources alone, compiled as an FMU would compile them, with Python's hypot."""
    if CC is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("kernel")
    so = d / "libvfs.so"
    cmd = [CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-fPIC", "-shared",
           "-DVFS_EXACT_HYPOT", "-I", str(kernel.DIR), *map(str, kernel.SOURCES), "-o", str(so),
           "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return so


def test_kernel_source_lists_cover_the_directory():
    """Every C file of the kernel is the element's or the driver's (the extension globs them all,
    setup.py; the driver and FMU builds use the two lists)."""
    assert kernel.ALL_SOURCES == tuple(sorted((*kernel.SOURCES, *kernel.ANALYSIS_SOURCES)))
    assert kernel.DIR / "vfs_analysis.c" in kernel.ANALYSIS_SOURCES


def test_standalone_kernel_has_no_python(standalone):
    assert "Python.h" not in kernel.HEADER.read_text()
    assert all("Python.h" not in s.read_text() for s in kernel.SOURCES)
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    undefined = subprocess.run([nm, "-D", "--undefined-only", str(standalone)], check=True,
                               capture_output=True, text=True).stdout
    assert "Py" not in undefined


def test_exact_hypot_is_pythons(standalone):
    lib = fast.load_library(standalone)
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, 20000) * 10.0 ** rng.uniform(-300, 300, 20000)
    y = np.where(rng.random(20000) < 0.3, x * rng.uniform(0.5, 2, 20000),
                 rng.uniform(-1, 1, 20000) * 10.0 ** rng.uniform(-300, 300, 20000))
    specials = [0.0, -0.0, 5e-324, 2.2e-308, 1.7e308, math.inf, -math.inf, math.nan, 3.0, 4.0]
    pairs = [*zip(x.tolist(), y.tolist(), strict=True),
             *((a, b) for a in specials for b in specials)]
    for a, b in pairs:
        want, got = math.hypot(a, b), lib.vfs_hypot(a, b)
        assert want == got or (math.isnan(want) and math.isnan(got)), (a, b)


@SETTINGS
@given(cases())
def test_standalone_kernel_is_bit_identical_to_python(standalone, case):
    p, state, args = case
    ref, got = _run_both(p, state, args, _standalone_lib(standalone))
    _assert_same(ref, got, 0.0)


_LIBS: dict[str, object] = {}


def _standalone_lib(path):
    key = str(path)
    if key not in _LIBS:
        _LIBS[key] = fast.load_library(path)
    return _LIBS[key]


def test_a_library_of_another_kernel_version_is_refused():
    import ctypes.util

    libm = ctypes.util.find_library("m")
    if libm is None:
        pytest.skip("no libm to stand in for a stale build")
    with pytest.raises(RuntimeError, match="another version of the element kernel"):
        fast.load_library(libm)


@needs_lib
def test_law_state_and_time_step_pass_through():
    """The friction-law state rides along with the committed state (carried unchanged by the
    exponential laws) and the time step reaches the kernel, in trial, Kernel.trial and
    run_history alike; the plain-dict state keeps it (and omits it when empty)."""
    spec = load_bearing("table2.5-group2")
    p = Params(spec, spec.k_initial(1e6))
    st = State(0.01, 0.0, 0.1, 5.0, (21.5, 0.25))
    args = (0.05, 0.01, 0.2, 0.0, 1e6, None, 1e-3)
    (ra, sa), (rb, sb) = trial(p, st, *args), fast.Kernel(p).trial(st, *args)
    assert sa.law == sb.law == (21.5, 0.25)
    assert ra == rb or all(abs(x - y) <= 1e-9 * max(1.0, abs(x)) for x, y in zip(ra, rb,
                                                                                  strict=True))
    n = 50
    t = np.linspace(0.0, 0.049, n)
    out, final, (code, _row, _v) = fast.run_history(
        p, 0.05 * np.sin(20 * t), np.zeros(n), np.cos(20 * t), np.zeros(n), np.full(n, 1e6),
        state=st, dt=np.diff(t, prepend=0.0))
    assert code == fast.OK and final.law == (21.5, 0.25)
    assert State.from_dict(st.to_dict()) == st
    assert "law" not in State().to_dict() and State.from_dict(State().to_dict()) == State()
