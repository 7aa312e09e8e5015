"""Drive the element along a displacement history (the engine of ``vfs simulate``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .differences import history_derivative
from .element import Params, State, trial
from .errors import InputError, VFSError
from .spec import BearingSpec
from .validate import MAX_LOAD, MAX_SAMPLES, number, plain

#: Output columns of :func:`simulate`, in order.
COLUMNS = (
    "t",
    "ux",
    "uy",
    "vx",
    "vy",
    "Fx",
    "Fy",
    "N",
    "W",
    "mu",
    "r",
    "uncovered",
    "sliding",
    "uplift",
    "slip",
    "work",
)
#: Extra column of :func:`simulate` for bearings with frictional heating (a PTV law).
TEMPERATURE = "temperature"  #: surface temperature [degC]


def velocity_from_history(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Slider velocity [m/s] from a displacement history: second-order central differences
    (one-sided at the ends), valid for non-uniform time steps
    (:func:`bearing_model.differences.history_derivative`, numpy.gradient's values)."""
    return history_derivative(t, u)


def _first(mask: np.ndarray) -> int | None:
    hit = np.flatnonzero(mask)
    return int(hit[0]) if hit.size else None


def row_errors(t: np.ndarray, ux: np.ndarray, uy: np.ndarray, W: np.ndarray,
               vx: np.ndarray | None = None, vy: np.ndarray | None = None, *, row0: int = 0,
               t_prev: float | None = None, R: float | None = None) -> dict[int, InputError]:
    """The first bad row of each check of a history's rows (rows ``row0 + 1 ...``, 1-based;
    ``t_prev``: the time of the row before, in a history read in chunks), keyed by the check's
    rank: :func:`simulate` raises the lowest, so a chunked run reports what a whole one does."""
    errs: dict[int, InputError] = {}
    for rank, (name, arr) in enumerate((("ux", ux), ("uy", uy), ("W", W))):
        i = _first(~np.isfinite(arr))
        if i is not None:
            errs[rank] = InputError(f"value is {plain(arr[i])}", row=row0 + i + 1, field=name)
    i = _first(np.abs(W) > MAX_LOAD)
    if i is not None:
        errs[3] = InputError(f"|W| = {plain(abs(W[i]))} N is more than {plain(MAX_LOAD)} N",
                             row=row0 + i + 1, field="W")
    i = _first(~np.isfinite(t))
    if i is not None:
        errs[4] = InputError("non-finite time", row=row0 + i + 1, field="t")
    tt = t if t_prev is None else np.concatenate(([t_prev], t))
    i = _first(~(np.diff(tt) > 0))
    if i is not None:
        k = row0 + i + (2 if t_prev is None else 1)
        errs[5] = InputError(f"time does not increase ({plain(tt[i])} then {plain(tt[i + 1])})",
                             row=k, field="t")
    for rank, name, v in ((6, "vx", vx), (7, "vy", vy)):
        if v is not None:
            i = _first(~np.isfinite(v))
            if i is not None:
                errs[rank] = InputError(f"value is {plain(v[i])}", row=row0 + i + 1, field=name)
    if R is not None:
        r = np.hypot(ux, uy)
        i = _first(r >= R)
        if i is not None:
            errs[8] = InputError(f"|u| = {r[i]:.6g} m >= R = {R:.6g} m", row=row0 + i + 1,
                                 field="ux")
    return errs


def raise_first(errs: dict[int, InputError]) -> None:
    """Raise the error of the lowest rank of :func:`row_errors` (nothing when there is none)."""
    if errs:
        raise errs[min(errs)]


def simulate(
    spec: BearingSpec,
    t: np.ndarray,
    ux: np.ndarray,
    uy: np.ndarray | None = None,
    W: float | np.ndarray = 0.0,
    *,
    weight: float | None = None,
    vx: np.ndarray | None = None,
    vy: np.ndarray | None = None,
    k_init: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    fast: bool | None = None,
) -> dict[str, np.ndarray]:
    """Run the element along the history ``t`` [s], ``ux``/``uy`` [m] with vertical load ``W`` [N]
    (scalar or per row, compression positive). ``weight`` is the nominal load for k_init
    (default: W if scalar, else the median of W). Velocities default to
    :func:`velocity_from_history`. Returns the columns of :data:`COLUMNS` as arrays, and
    :data:`TEMPERATURE` [degC] (the sliding surface's) when a friction law heats (``ptv``); the
    time steps of ``t`` drive the heating.

    ``fast``: None uses the compiled path (:mod:`bearing_model.fast`) when it applies, False
    forces the reference path (:func:`bearing_model.element.trial` step by step), True requires
    the compiled path. A history too long to hold runs chunk by chunk through
    :class:`HistoryRun` (the same results, bit for bit).

    Errors name the offending row (1-based data row) or column.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise InputError(f"must be one-dimensional, got shape {t.shape}", field="t")
    n = len(t)
    if n > MAX_SAMPLES:
        raise InputError(f"{n} samples, more than the {MAX_SAMPLES} accepted", field="t")
    if weight is not None:
        weight = number(weight, "weight", gt=0, le=MAX_LOAD)
    if k_init is not None:
        k_init = number(k_init, "k_init", gt=0)
    if np.ndim(W) == 0:
        number(W, "W", le=MAX_LOAD, ge=-MAX_LOAD)
    ux = np.asarray(ux, dtype=float)
    uy = np.zeros(n) if uy is None else np.asarray(uy, dtype=float)
    Wa = np.full(n, float(W)) if np.ndim(W) == 0 else np.asarray(W, dtype=float)
    for name, arr in (("ux", ux), ("uy", uy), ("W", Wa)):
        if arr.shape != (n,):
            raise InputError(f"length {arr.shape} differs from t ({n})", field=name)
    raise_first(row_errors(t, ux, uy, Wa))
    if weight is None:
        weight = float(W) if np.ndim(W) == 0 else float(np.median(Wa))
    vx = velocity_from_history(t, ux) if vx is None else np.asarray(vx, dtype=float)
    vy = velocity_from_history(t, uy) if vy is None else np.asarray(vy, dtype=float)
    for name, arr in (("vx", vx), ("vy", vy)):
        if arr.shape != (n,):
            raise InputError(f"length {arr.shape} differs from t ({n})", field=name)
    raise_first(row_errors(t, ux, uy, Wa, vx, vy))
    run = HistoryRun(spec, weight, k_init=k_init, fast=fast)
    return run.advance(t, ux, uy, Wa, vx, vy, progress=progress)


class HistoryRun:
    """The element driven along one history, chunk after chunk (the thin stateful shell of
    :func:`simulate`): :meth:`advance` runs the next rows from the state the previous ones left
    (plastic displacement, slip, work, a heating law's surface state) and returns their columns
    of :data:`COLUMNS`. Rows are numbered across chunks in errors. ``weight`` [N]: the nominal
    load that sets k_init (unless ``k_init``); ``fast`` as for :func:`simulate`."""

    def __init__(self, spec: BearingSpec, weight: float, *, k_init: float | None = None,
                 fast: bool | None = None) -> None:
        ke = k_init if k_init is not None else spec.k_initial(weight)
        self.params = p = Params(spec, ke)
        from . import fast as _fast

        self._fast = _fast
        self.use_fast = _fast.applicable(p) if fast is None else fast
        if self.use_fast and not _fast.applicable(p):
            raise InputError("the compiled path does not apply to this bearing", field="fast")
        self.R = spec.radius_of_curvature
        self.state = State()
        self.rows = 0  #: rows run so far
        self.t_last: float | None = None  #: time of the last row run [s]

    def advance(self, t: np.ndarray, ux: np.ndarray, uy: np.ndarray, W: np.ndarray,
                vx: np.ndarray, vy: np.ndarray,
                progress: Callable[[int, int], None] | None = None) -> dict[str, np.ndarray]:
        """Run the rows ``t`` [s], ``ux``, ``uy`` [m], ``W`` [N], ``vx``, ``vy`` [m/s] (equal
        lengths) after those already run; their output columns. :class:`InputError` naming the
        row (counted from the history's first) for a bad value, time that does not increase
        (also across chunks), |u| >= R, or the element's failure."""
        t, ux, uy, W, vx, vy = (np.asarray(a, dtype=float) for a in (t, ux, uy, W, vx, vy))
        p, n, row0 = self.params, len(t), self.rows
        raise_first(row_errors(t, ux, uy, W, vx, vy, row0=row0, t_prev=self.t_last, R=self.R))
        out = {c: np.zeros(n) for c in COLUMNS}
        if p.heat is not None:
            out[TEMPERATURE] = np.zeros(n)
        steps = np.diff(t, prepend=t[:1] if self.t_last is None else self.t_last)
        for name, arr in (("t", t), ("ux", ux), ("uy", uy), ("vx", vx), ("vy", vy)):
            out[name][:] = arr
        if n and self.use_fast:
            self._run_fast(out, ux, uy, vx, vy, W, steps)
            if progress is not None:
                progress(n, n)
        elif n:
            self._run_reference(out, ux, uy, vx, vy, W, steps, progress)
        self.rows += n
        if n:
            self.t_last = float(t[-1])
        return out

    def _run_fast(self, out: dict[str, np.ndarray], ux: np.ndarray, uy: np.ndarray,
                  vx: np.ndarray, vy: np.ndarray, W: np.ndarray, steps: np.ndarray) -> None:
        _fast, p = self._fast, self.params
        arr, final, (code, row, val) = _fast.run_history(p, ux, uy, vx, vy, W, self.state,
                                                         steps)
        if code != _fast.OK:
            # re-run the failing step on the reference path for the exact error
            st_ref = self.state
            for i in range(row + 1):
                try:
                    _, st_ref = trial(p, st_ref, ux[i], uy[i], vx[i], vy[i], W[i], None,
                                      steps[i])
                except VFSError as exc:
                    raise InputError(str(exc), row=self.rows + i + 1) from exc
            raise InputError(f"compiled path failed (code {code}, value {val})",
                             row=self.rows + row + 1)
        for j, name in enumerate(_fast.FAST_COLUMNS):
            if name in out:
                out[name][:] = arr[:, j]
        self.state = final

    def _run_reference(self, out: dict[str, np.ndarray], ux: np.ndarray, uy: np.ndarray,
                       vx: np.ndarray, vy: np.ndarray, W: np.ndarray, steps: np.ndarray,
                       progress: Callable[[int, int], None] | None) -> None:
        p, st, n = self.params, self.state, len(ux)
        Fx, Fy, N_, Wo, mu, rr, unc, sl, up, slip, work = (
            out[k]
            for k in ("Fx", "Fy", "N", "W", "mu", "r", "uncovered", "sliding", "uplift", "slip",
                      "work")
        )
        uxl, uyl, vxl, vyl, Wl = ux.tolist(), uy.tolist(), vx.tolist(), vy.tolist(), W.tolist()
        hl = steps.tolist()
        temp = out.get(TEMPERATURE)
        step = max(1, n // 100)
        for i in range(n):
            try:
                res, st = trial(p, st, uxl[i], uyl[i], vxl[i], vyl[i], Wl[i], None, hl[i])
            except VFSError as exc:
                raise InputError(str(exc), row=self.rows + i + 1) from exc
            Fx[i] = res.Fx
            Fy[i] = res.Fy
            N_[i] = res.N
            Wo[i] = res.W
            mu[i] = res.mu
            rr[i] = res.r
            unc[i] = res.uncovered
            sl[i] = res.sliding
            up[i] = res.uplift
            slip[i] = st.slip
            work[i] = st.work
            if temp is not None:
                temp[i] = st.temperature(p)
            if progress is not None and i % step == 0:
                progress(i, n)
        self.state = st


def sine_history(
    amplitude: float, period: float, cycles: float, dt: float, phase: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A sine displacement history ``amplitude sin(2 pi t / period + phase)`` [m], time step dt."""
    t = np.arange(0.0, cycles * period + 0.5 * dt, dt)
    return t, amplitude * np.sin(2.0 * math.pi * t / period + phase)


def harmonic_test(
    amplitude: float = 0.3, peak_velocity: float = 0.5, cycles: int = 3, dt: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """The seed's EUCENTRE harmonic test (Sec. 2.4): ``cycles`` sine cycles of ``amplitude`` [m]
    with peak velocity [m/s] (period 2 pi A / v_peak)."""
    period = 2.0 * math.pi * amplitude / peak_velocity
    return sine_history(amplitude, period, cycles, dt)
