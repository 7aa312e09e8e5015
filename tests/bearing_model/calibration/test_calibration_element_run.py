"""The calibration's forward model on bi-directional records (issue 16): the compiled kernel's
history loop gives the element's reference response."""

from __future__ import annotations

import numpy as np
import pytest

from bearing_model import fast, load_bearing
from bearing_model.calibration import Record, element_run
from bearing_model.element import Params, State, trial


@pytest.mark.needs_kernel
def test_element_run_compiled_equals_the_reference_trial(monkeypatch):
    spec = load_bearing("table2.2-vfs")
    assert fast.applicable(Params(spec, 1e9))  # element_run takes the compiled path
    t = np.arange(0.0, 8.0, 0.002)
    w = 2 * np.pi / 2.0
    ux, uy = 0.2 * np.sin(w * t), 0.12 * np.sin(2 * w * t)
    vx, vy = 0.2 * w * np.cos(w * t), 0.24 * w * np.cos(2 * w * t)
    W = 1e6 * (1 + 0.2 * np.sin(3 * w * t))
    z = np.zeros_like(t)
    rec = Record(t, ux, uy, vx, vy, W, z, z, 1e6)
    par = {"mu_max": np.array([[0.05, 0.07, 0.09]]), "mu_ratio": np.array([[0.5, 0.5, 0.5]]),
           "alpha": np.array([[20.0, 20.0, 20.0]])}
    got = element_run(spec, rec, par, 0)
    # the reference, sample by sample
    from bearing_model.calibration.model import spec_with

    sp = spec_with(spec, {k: v[0] for k, v in par.items()}, "mokha")
    p = Params(sp, sp.k_initial(1e6))
    st = State()
    ref = {k: np.zeros(t.size) for k in ("Fx", "Fy", "N")}
    sl = np.zeros(t.size, dtype=bool)
    for i in range(t.size):
        r, st = trial(p, st, ux[i], uy[i], vx[i], vy[i], W[i])
        ref["Fx"][i], ref["Fy"][i], ref["N"][i], sl[i] = r.Fx, r.Fy, r.N, r.sliding
    for k, a in ref.items():
        assert np.max(np.abs(got[k] - a)) <= 1e-9 * np.max(np.abs(a)), k
    assert np.array_equal(got["sliding"], sl) and sl.any()
    # without the kernel: the same through the reference path
    monkeypatch.setattr(fast, "applicable", lambda p: False)
    again = element_run(spec, rec, par, 0)
    for k in ("Fx", "Fy", "N"):
        assert np.max(np.abs(again[k] - ref[k])) == 0.0, k
