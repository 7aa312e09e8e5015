"""Response spectra: exact piecewise-linear recurrence (Nigam-Jennings), vectorised over periods."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from bearing_model.analysis.spectra import response_spectrum, sdof_history
from bearing_model.errors import InputError

DATA = Path(__file__).resolve().parents[3] / "data" / "ground_motions"


@pytest.fixture(scope="module")
def elcentro():
    d = np.loadtxt(DATA / "elcentro1940_array9_180.csv", delimiter=",", skiprows=1)
    return d[:, 0], d[:, 1]


@pytest.mark.parametrize("damping", [0.0, 0.05, 0.2])
def test_matches_exact_lti_solution(elcentro, damping):
    t, ag = elcentro
    periods = np.array([0.1, 0.5, 1.0, 2.5, 5.0])
    sp = response_spectrum(0.01, ag, periods, damping)
    for T, sd in zip(periods, sp["Sd"], strict=True):
        w = 2 * np.pi / T
        sys = signal.lti([-1.0], [1.0, 2 * damping * w, w * w])
        _, y, _ = signal.lsim(sys, ag, t)  # linear interpolation of the input: exact too
        assert sd == pytest.approx(np.max(np.abs(y)), rel=1e-9, abs=1e-12)
        u, _ = sdof_history(0.01, ag, T, damping)
        assert np.max(np.abs(u - y)) < 1e-9 * np.max(np.abs(y))


def test_pseudo_relations_and_zero_period(elcentro):
    _, ag = elcentro
    T = np.array([[0.0, 0.3], [1.0, 3.0]])
    sp = response_spectrum(0.01, ag, T)
    assert sp["Sa"].shape == (2, 2)
    assert sp["Sa"][0, 0] == pytest.approx(np.max(np.abs(ag)))
    assert sp["Sd"][0, 0] == 0.0
    w = 2 * np.pi / T[T > 0]
    assert np.allclose(sp["Sv"][T > 0], w * sp["Sd"][T > 0])
    assert np.allclose(sp["Sa"][T > 0], w * w * sp["Sd"][T > 0])
    # El Centro 1940 (PGA 0.31 g): 5 % Sa near 0.5 s is about 0.7 g
    assert 0.5 < sp["Sa"][0, 1] / 9.80665 < 1.2


def test_resonant_harmonic_undamped_grows_linearly():
    # u'' + w^2 u = -A sin(w t): u = A/(2 w^2) (sin wt - wt cos wt), envelope A t/(2 w)
    T = 1.0
    w = 2 * np.pi / T
    dt = 0.001
    t = np.arange(0, 10 + dt / 2, dt)
    ag = np.sin(w * t)
    sd = response_spectrum(dt, ag, np.array([T]), 0.0)["Sd"][0]
    exact = np.max(np.abs((np.sin(w * t) - w * t * np.cos(w * t)) / (2 * w * w)))
    assert sd == pytest.approx(exact, rel=1e-4)


def test_long_period_tends_to_peak_ground_displacement():
    dt = 0.01
    t = np.arange(0, 20, dt)
    ug = 0.1 * np.sin(2 * np.pi * t / 2.0) * np.exp(-((t - 10) ** 2) / 8)
    ag = np.gradient(np.gradient(ug, dt), dt)
    sd = response_spectrum(dt, ag, np.array([200.0]), 0.05)["Sd"][0]
    assert sd == pytest.approx(np.max(np.abs(ug)), rel=0.05)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"dt": 0.0},
        {"damping": 1.0},
        {"damping": -0.1},
        {"periods": np.array([-1.0])},
        {"periods": np.array([])},
        {"ag": np.array([0.0, np.nan, 1.0])},
        {"ag": np.array([1.0])},
    ],
)
def test_bad_input(kwargs):
    args = {"dt": 0.01, "ag": np.ones(10), "periods": np.array([1.0]), "damping": 0.05}
    args.update(kwargs)
    with pytest.raises(InputError):
        response_spectrum(**args)
