"""The simplified method over many designs at once (design.simplified_method_batch) against the
per-design simplified_method: the same D and T_eff, NaN exactly where the per-design call fails,
and the study runner's check through it (issue 31 item 3)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from bearing_model.design import (
    RULES,
    CoulombBearing,
    DisplacementSpectrum,
    asce7_spectrum,
    design_fps,
    simplified_method,
    simplified_method_batch,
)
from bearing_model.design.simplified import SCF_MODES
from bearing_model.errors import VFSError

ROOT = Path(__file__).resolve().parents[3]
#: what a failing per-design call raises (math errors of degenerate bearings included)
FAILURES = (VFSError, ArithmeticError, ValueError)
COMPARED = ("D", "D_converged", "T_eff", "SCF", "alpha")


def _single(b, spec, rule, mode, d0, tol=1e-6, max_iter=200):
    try:
        return simplified_method(b, spec, rule, mode, d_start=d0, tol=tol, max_iter=max_iter)
    except FAILURES as exc:
        return exc


def _assert_same(bs, spec, rule, mode, d_start, tol=1e-6, max_iter=200, rel=1e-9):
    """The batch against the per-design call, design by design; returns the failures' types."""
    out = simplified_method_batch(bs, spec, rule, mode, d_start=d_start, tol=tol,
                                  max_iter=max_iter)
    failed = []
    for j, b in enumerate(bs):
        s = _single(b, spec, rule, mode, None if d_start is None else d_start[j], tol, max_iter)
        if isinstance(s, BaseException):
            failed.append(type(s).__name__)
            # a math error of a degenerate bearing (mu = 0 and flat: k_eff = 0) is a NaN the
            # batch reports as a DesignError; the project's errors keep their type
            want = type(s).__name__ if isinstance(s, VFSError) else "DesignError"
            assert out["error"][j].startswith(want), (j, out["error"][j], s)
            assert all(math.isnan(out[k][j]) for k in COMPARED)
        else:
            assert out["error"][j] == "", (j, out["error"][j])
            for k in COMPARED:
                assert out[k][j] == pytest.approx(s[k], rel=rel, abs=0.0), (j, k)
            assert out["iterations"][j] == s["iterations"]
    return failed


# ------------------------------------------------------------------------ property test
def _spectrum(draw) -> DisplacementSpectrum:
    t_max = draw(st.floats(2.0, 10.0))
    if draw(st.booleans()):
        return asce7_spectrum(draw(st.floats(0.3, 2.5)), draw(st.floats(0.1, 1.5)),
                              draw(st.floats(2.0, 8.0)), t_max, 0.05)
    # a jagged record-like table (seeded), sometimes zero beyond some period
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    T = np.arange(0.05, t_max + 1e-9, 0.05)
    sd = draw(st.floats(0.02, 0.4)) * T * np.clip(1 + 0.5 * rng.standard_normal(T.size), 0, None)
    if draw(st.booleans()):
        sd[T > draw(st.floats(1.0, t_max))] = 0.0
    return DisplacementSpectrum(T, sd)


def _bearing(draw, spec: DisplacementSpectrum, rule: str) -> CoulombBearing:
    if draw(st.booleans()):  # an FPS of the study's kind, sometimes with room beyond Delta_d
        try:
            d0 = design_fps(draw(st.floats(0.5, spec.t_max)), draw(st.floats(1.2, 6.0)),
                            spectrum=spec, rule=rule)
            f = design_fps(d0.T_eff, d0.alpha, spectrum=spec, rule=rule,
                           outer_radius=d0.r_0 + draw(st.floats(1.0, 2.5)) * d0.Delta_d)
            return f.bearing()
        except VFSError:
            pass
    k = draw(st.integers(1, 3))  # any VFS: rings the pad overlaps, zero friction allowed
    r0 = draw(st.floats(0.01, 0.4))
    outer = np.cumsum([draw(st.floats(0.01, 0.5)) for _ in range(k)])
    mus = tuple(draw(st.floats(0.0, 0.25)) for _ in range(k))
    R = math.inf if draw(st.booleans()) else draw(st.floats(0.5, 30.0))
    return CoulombBearing(R, r0, tuple(float(r) for r in outer), mus)


@st.composite
def cases(draw):
    rule = draw(st.sampled_from(RULES))
    spec = _spectrum(draw)
    bs = [_bearing(draw, spec, rule) for _ in range(draw(st.integers(1, 6)))]
    d_start = None
    if draw(st.booleans()):  # trial displacements, some beyond the stroke
        d_start = [draw(st.floats(0.05, 1.3)) * max(b.stroke, 1e-3) for b in bs]
    return dict(bs=bs, spec=spec, rule=rule, mode=draw(st.sampled_from(SCF_MODES)),
                d_start=d_start, tol=10 ** draw(st.floats(-9, -3)),
                max_iter=draw(st.one_of(st.just(200), st.integers(1, 300))))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_batch_equals_the_per_design_method(case) -> None:
    failed = _assert_same(**case)
    for f in failed:
        event(f"failure: {f}")
    event(f"converged: {len(case['bs']) > len(failed)}")


# ------------------------------------------------------------------ deterministic cases
def test_each_failure_of_the_per_design_method_is_nan_in_the_batch() -> None:
    spec = asce7_spectrum(1.5, 0.9, t_max=6.0)
    fps = design_fps(3.0, 3.0, spectrum=spec).bearing()
    cases = [
        (fps, 1.5 * fps.stroke, "DesignError"),  # trial beyond the stroke
        (fps, -1.0, "DesignError"),  # not a displacement
        (CoulombBearing(fps.radius_of_curvature, 0.3, (0.2,), (0.05,)), None,
         "DesignError"),  # no stroke: the outer ring is inside the pad
        (CoulombBearing(math.inf, 0.05, (0.3,), (0.001,)), None,
         "DesignError"),  # T_eff beyond the spectrum
        (CoulombBearing(fps.radius_of_curvature, 0.02, (0.02, 0.03), (0.0, 0.05)), None,
         "DesignError"),  # demand beyond the stroke
        (CoulombBearing(fps.radius_of_curvature, 0.1, (0.2, 0.5), (0.0, 0.06)), None,
         "DesignError"),  # F(0+) = 0: alpha infinite, no SCF
        (fps, 0.8 * fps.stroke, ""),  # converges
    ]
    bs = [c[0] for c in cases]
    d0 = [c[1] for c in cases]
    failed = _assert_same(bs, spec, "ec8-1994", "off", d0)
    assert failed == [c[2] for c in cases if c[2]]
    # one iteration is not enough from 0.5 Delta_d: ConvergenceError in both
    assert _assert_same([fps], spec, "ec8-1994", "post", [0.5 * fps.stroke],
                        max_iter=1) == ["ConvergenceError"]
    assert simplified_method_batch([], spec)["D"].size == 0


@pytest.mark.parametrize("mode", SCF_MODES)
def test_chapter6_designs_bit_identical(mode: str) -> None:
    """The study's case (one-ring FPS designs on a record spectrum): the batch's arithmetic is
    the per-design one, bit for bit (no transcendental or BLAS call on that path)."""
    from bearing_model.analysis.groundmotion import load_ground_motion

    gm = load_ground_motion(ROOT / "data/ground_motions/elcentro1940_array9_180.csv")
    spec = DisplacementSpectrum.from_record(gm.dt, 2.0 * gm.ag_x,
                                            np.arange(0.02, 8.0001, 0.02))
    for rule in RULES:
        ds = [design_fps(T, a, spectrum=spec, rule=rule)
              for T in (1.5, 2.5, 3.5, 4.5) for a in (2.0, 3.0, 4.0)]
        bs = [d.bearing() for d in ds]
        d0 = [0.8 * d.Delta_d for d in ds]
        out = simplified_method_batch(bs, spec, rule, mode, d_start=d0)
        for j, (b, x) in enumerate(zip(bs, d0, strict=True)):
            s = _single(b, spec, rule, mode, x)
            if isinstance(s, BaseException):
                assert math.isnan(out["D"][j]) and out["error"][j]
                continue
            assert (out["D"][j], out["T_eff"][j], out["iterations"][j]) == (
                s["D"], s["T_eff"], s["iterations"])


def test_study_chunk_check_equals_the_per_design_method() -> None:
    """run_chunk's D_simplified / T_eff_simplified: the per-design method from 0.8 Delta_d with
    the SCF off, NaN where it fails (this record's spectrum, cut at 3.5 s, fails three)."""
    from bearing_model.study import build_records, normalise_study, plan_chunks
    from bearing_model.study.runner import record_spectrum, run_chunk

    st_ = normalise_study({
        "name": "check", "periods": [1.5, 2.5, 3.5], "alphas": [2.0, 3.0, 4.0],
        "rules": ["ec8-1994", "asce7-16"], "engine": "batch", "chunk_size": 18,
        "record_sets": [{"name": "S", "source": "synthetic", "count": 1, "seed": 5,
                         "duration": 10.0, "dt": 0.01, "pga": 4.0}],
        "spectrum_periods": {"start": 0.05, "stop": 3.5, "step": 0.05}})
    rec = build_records(st_, ROOT)[0]
    spec = record_spectrum(rec, st_["spectrum_periods"])
    cols = run_chunk(st_, rec, spec, plan_chunks(st_, [rec])[0])
    n_nan = 0
    for k, (rule, alpha, T) in enumerate(zip(cols["rule"], cols["alpha"], cols["period"],
                                             strict=True)):
        d = design_fps(T, alpha, spectrum=spec, rule=rule, weight=1e6)
        s = _single(d.bearing(), spec, rule, "off", 0.8 * d.Delta_d)
        if isinstance(s, BaseException):
            n_nan += 1
            assert cols["D_simplified"][k] is None and cols["T_eff_simplified"][k] is None
        else:
            assert (cols["D_simplified"][k], cols["T_eff_simplified"][k]) == (s["D"], s["T_eff"])
    assert n_nan == 3 and all(e == "" for e in cols["error"])
