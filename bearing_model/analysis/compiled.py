"""The compiled time-history driver: ``kernel/vfs_analysis.h`` / ``vfs_analysis*.c`` (ctypes).

The C driver is a line-by-line port of the reference loops (:mod:`.rigid`, :mod:`.stick`,
:func:`.integrator.march`) around the element kernel's ``vfs_trial`` (no second copy of the
element): Newmark average acceleration, Newton on the consistent tangent with the same start,
safeguards and convergence rule, sub-stepping counted, the energy bookkeeping, the EDPs. It is
built into the same extension as the element (``bearing_model._fastcore``, setup.py).

- :func:`applicable` says whether an element runs on it (a :class:`bearing_model.VFSBearing`
  whose friction laws have a kernel form, see :func:`bearing_model.fast.compile_params`);
- :func:`rigid` and :func:`stick`: the compiled twins of :func:`.rigid.rigid_loop` and
  :func:`.stick.stick_loop` (same arguments and results), used by
  :func:`bearing_model.analysis.run_analysis`;
- :func:`run_batch`: many rigid-mass analyses (records x designs) in one call, EDPs and
  statistics only, no Python per step; optionally split over threads (ctypes releases the GIL
  around each call, the driver is re-entrant).

Units: SI (m, s, kg, N, J). Forces are the bearing's resisting force; W compression positive.
"""

from __future__ import annotations

import ctypes
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import fast
from ..bearing import VFSBearing
from ..element import State
from ..errors import ConvergenceError, InputError
from ..fast import CParams, CResponse, CState
from ..units import G
from .integrator import fail

__all__ = ["BatchResult", "Carry", "RigidJob", "applicable", "available", "rigid", "run_batch",
           "stick"]

ABI_VERSION = 2
MODEL_RIGID_X, MODEL_RIGID_XY, MODEL_RIGID_XYZ, MODEL_STICK = 1, 2, 3, 4
OK, ERR_ELEMENT, ERR_CONVERGENCE, ERR_INPUT, ERR_MEMORY, ERR_SINGULAR = 0, 1, 2, 3, 4, 5
#: deepest sub-division the driver accepts (2^30 sub-steps)
MAX_SUB = 30

_d = ctypes.c_double
_i = ctypes.c_int
_l = ctypes.c_long
_PD = ctypes.POINTER(_d)


class CJob(ctypes.Structure):
    """``vfs_job``: one analysis (model, element, record, options; see vfs_analysis.h)."""

    _fields_ = [
        ("params", ctypes.POINTER(CParams)),
        ("state0", CState),
        *((k, _i) for k in ("model", "nb", "bi", "max_iter", "max_sub", "on_failure", "nd", "L")),
        ("n", _l),
        *((k, _d) for k in ("dt", "mass", "tol_force", "weight", "gravity")),
        *((k, _PD) for k in ("agx", "agy", "W", "agz", "mdiag", "K", "C", "Kinv")),
        ("q0", _PD),
        ("o0", CResponse),
        ("e0", _d * 3),
        ("step0", _l),
        ("q_end", _PD),
    ]


_HIST = ("ux", "uy", "vx", "vy", "ax", "ay", "Fx", "Fy", "N", "mu", "E_input", "E_bearing",
         "E_damping", "uz", "vz", "W", "Z", "V", "A")


class CHistories(ctypes.Structure):
    """``vfs_histories``: where the driver writes each history (NULL: not recorded)."""

    _fields_ = [(k, _PD) for k in _HIST]


class CResult(ctypes.Structure):
    """``vfs_result``: statistics, EDPs, energy totals and what failed."""

    _fields_ = [
        *((k, _i) for k in ("code", "element_code", "max_level", "err_iterations")),
        *((k, _l) for k in ("newton_iterations", "subdivided_steps", "unconverged_steps",
                            "err_step", "peak_index")),
        ("err_t", _d),
        ("err_residual", _d),
        ("err_in", _d * 7),
        ("err_state", CState),
        ("state", CState),
        *((k, _d) for k in ("peak_displacement", "peak_x", "peak_y", "residual_x", "residual_y",
                            "peak_base_shear", "min_normal_force", "peak_acceleration")),
        ("uplift", _i),
        ("pad_", _i),
        *((k, _d) for k in ("max_abs_input", "max_abs_residual", "E_input", "E_bearing",
                            "E_damping", "E_kinetic", "E_strain")),
        ("o_end", CResponse),
        ("e_end", _d * 3),
    ]


_DECLARED: dict[int, bool] = {}
_LOCK = threading.Lock()


def declare(lib: Any) -> bool:
    """Declare the driver's functions on a kernel library
    (:func:`bearing_model.fast.kernel_library` or :func:`bearing_model.fast.load_library`); False
    when it has no driver or another ABI."""
    key = id(lib)
    with _LOCK:
        if key in _DECLARED:
            return _DECLARED[key]
        ok = False
        try:
            abi = lib.vfs_analysis_abi
        except AttributeError:
            abi = None
        if abi is not None:
            abi.restype = _l
            abi.argtypes = [_i]
            want = [ABI_VERSION, ctypes.sizeof(CJob), ctypes.sizeof(CHistories),
                    ctypes.sizeof(CResult), fast.ABI_VERSION]
            ok = [abi(k) for k in range(5)] == want
        if ok:
            P = ctypes.POINTER
            lib.vfs_analysis.restype = _i
            lib.vfs_analysis.argtypes = [P(CJob), P(CHistories), P(CResult)]
            lib.vfs_analysis_batch.restype = _l
            lib.vfs_analysis_batch.argtypes = [_l, P(CJob), P(CResult)]
        _DECLARED[key] = ok
        return ok


def _library(lib: Any = None) -> Any:
    lib = lib if lib is not None else fast.kernel_library()
    return lib if lib is not None and declare(lib) else None


def available(lib: Any = None) -> bool:
    """Whether the compiled driver is built (and of this version)."""
    return _library(lib) is not None


def applicable(el: Any, *, dynamic: bool = False, max_iter: int = 25, max_sub: int = 6,
               lib: Any = None) -> bool:
    """Whether the compiled driver runs ``el``: a :class:`bearing_model.VFSBearing` (the class
    itself: a subclass may change ``set_trial``) whose laws have a kernel form, load-controlled
    vertical behaviour (or displacement-controlled with ``dynamic``: the vertical dof), and
    options within the driver's range (``1 <= max_iter``, ``0 <= max_sub <=`` :data:`MAX_SUB`)."""
    if type(el) is not VFSBearing or bool(el.params.vertical_disp) != bool(dynamic):
        return False
    if not (max_iter >= 1 and 0 <= max_sub <= MAX_SUB):
        return False
    return _library(lib) is not None and fast.compile_params(el.params) is not None


# ---------------------------------------------------------------------------- job set-up
def _c_state(st: State) -> CState:
    cs = CState(st.upx, st.upy, st.slip, st.work)
    cs.law[: len(st.law)] = st.law
    return cs


def _py_state(cs: CState, n_law: int) -> State:
    return State(cs.upx, cs.upy, cs.slip, cs.work, tuple(cs.law[:n_law]))


def _arr(a: Any) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def _ptr(a: np.ndarray | None) -> Any:
    return None if a is None else a.ctypes.data_as(_PD)


class _Job:
    """A :class:`CJob` with everything it points to kept alive."""

    __slots__ = ("c", "keep", "params", "n_law", "solve_s")

    def __init__(self, el: VFSBearing, model: int, nb: int, n: int, dt: float, tolF: float,
                 max_iter: int, max_sub: int, on_failure: str, weight: float,
                 arrays: dict[str, np.ndarray | None]) -> None:
        cp = fast.compile_params(el.params)
        if cp is None:
            raise InputError("the compiled driver does not apply to this bearing", field="fast")
        st0 = el.committed
        self.params = el.params
        self.n_law = len(st0.law)
        self.solve_s = 0.0
        self.keep = [cp, *(a for a in arrays.values() if a is not None)]
        c = CJob()
        c.params = ctypes.pointer(cp)
        c.state0 = _c_state(st0)
        c.model, c.nb, c.n, c.dt = model, nb, n, dt
        c.max_iter, c.max_sub = max_iter, max_sub
        c.on_failure = 0 if on_failure == "raise" else 1
        c.tol_force, c.weight, c.gravity = tolF, weight, G
        for k, a in arrays.items():
            setattr(c, k, _ptr(a))
        self.c = c


def _error(job: _Job, r: CResult, lib: Any) -> Exception:
    """The exception the reference loop raises where the compiled run stopped."""
    if r.code == ERR_CONVERGENCE:
        try:
            fail("raise", float(r.err_t), int(r.err_iterations), float(r.err_residual), {})
        except ConvergenceError as exc:
            return exc
    if r.code == ERR_ELEMENT:
        # the kernel is pure: the failed trial again, from its committed state, raises the
        # element's own exception with its own message
        ux, uy, vx, vy, W, uz, h = list(r.err_in)
        k = fast.Kernel(job.params, lib)
        try:
            k.trial(_py_state(r.err_state, job.n_law), ux, uy, vx, vy, W,
                    None if math.isnan(uz) else uz, h)
        except Exception as exc:  # noqa: BLE001 - the element's exception is the answer
            return exc
        return RuntimeError(f"compiled driver: element error {r.element_code} not reproduced")
    if r.code == ERR_MEMORY:
        return MemoryError("compiled driver: out of memory")
    if r.code == ERR_SINGULAR:  # what np.linalg.inv raises on the reference path
        return np.linalg.LinAlgError(f"Singular matrix (step dt/2^{r.err_step})")
    return RuntimeError(f"compiled driver: invalid job (check {r.err_step})")


def _stats(r: CResult, n: int) -> dict[str, Any]:
    it = int(r.newton_iterations)
    return {
        "newton_iterations": it,
        "subdivided_steps": int(r.subdivided_steps),
        "max_subdivision_level": int(r.max_level),
        "unconverged_steps": int(r.unconverged_steps),
        "mean_iterations_per_step": it / max(n - 1, 1),
    }


def _run(job: _Job, cols: dict[str, np.ndarray], lib: Any) -> CResult:
    h = CHistories(**{k: _ptr(v) for k, v in cols.items()})
    r = CResult()
    t0 = time.perf_counter()
    lib.vfs_analysis(ctypes.byref(job.c), ctypes.byref(h), ctypes.byref(r))
    job.solve_s = time.perf_counter() - t0
    return r


def _finish(el: VFSBearing, job: _Job, r: CResult, lib: Any) -> None:
    if r.code != OK:
        raise _error(job, r, lib)
    el.set_state({"committed": _py_state(r.state, job.n_law).to_dict()})


# ------------------------------------------------------------------------------ rigid mass
class Carry:
    """Where a chunk of a record analysed in chunks ended (issue 31): the kinematics
    (``vfs_job.q0``: 9 values for the rigid mass, displacements, velocities and accelerations
    of the nd dofs for a stick model), the element's response and the energies at the chunk's
    last sample, and the steps run so far; :func:`rigid` and :func:`stick` read and update
    it (a stick model's matrices too: computed once, for the first chunk)."""

    __slots__ = ("e", "model", "o", "q", "steps")

    def __init__(self) -> None:
        self.q: np.ndarray | None = None  # None: start at rest
        self.o = CResponse()
        self.e = (0.0, 0.0, 0.0)
        self.steps = 0
        self.model: tuple[np.ndarray, np.ndarray, np.ndarray, int] | None = None  # M, K, C, L

    def start(self, job: _Job, nq: int = 9) -> None:
        q_end = np.zeros(nq)
        job.keep.append(q_end)
        job.c.q_end = _ptr(q_end)
        if self.q is not None:
            job.keep.append(self.q)
            job.c.q0 = _ptr(self.q)
            job.c.o0 = self.o
            job.c.e0 = (_d * 3)(*self.e)
            job.c.step0 = self.steps
        self.q = q_end

    def end(self, r: CResult, n: int) -> None:
        self.o = CResponse.from_buffer_copy(r.o_end)
        self.e = tuple(r.e_end)
        self.steps += n - 1


def rigid(
    el: VFSBearing,
    m: float,
    nb: int,
    agx: np.ndarray,
    agy: np.ndarray | None,
    dt: float,
    tolF: float,
    max_iter: int,
    max_sub: int,
    on_failure: str,
    Wh: np.ndarray,
    use_w: bool,
    agz: np.ndarray | None = None,
    lib: Any = None,
    carry: Carry | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """:func:`.rigid.rigid_loop` on the compiled driver (same arguments without the progress
    callback and the per-step energy, which a VFS element does not use; same results).
    ``carry``: a record analysed in chunks (:class:`Carry`): the arrays' first sample is the
    previous chunk's last, the run resumes where that one ended, and ``carry`` is updated to
    where this one ends (the element's state is ``el``'s, as always)."""
    from .rigid import rigid_histories

    lib = _library(lib)
    vertical = agz is not None
    bi = agy is not None
    n = int(agx.size)
    model = MODEL_RIGID_XYZ if vertical else MODEL_RIGID_XY if bi else MODEL_RIGID_X
    weight = float(el.weight) if el.weight is not None else 0.0
    arrays = {"agx": _arr(agx), "agy": _arr(agy) if bi else None,
              "W": _arr(Wh) if use_w and not vertical else None,
              "agz": _arr(agz) if vertical else None}
    job = _Job(el, model, nb, n, dt, tolF, max_iter, max_sub, on_failure, weight, arrays)
    job.c.mass = m
    if carry is not None:
        carry.start(job)
    names = ["ux", "vx", "ax", "Fx", "N", "mu", "E_input", "E_bearing"]
    names += ["uy", "vy", "ay", "Fy"] if bi else []
    names += ["uz", "vz", "W"] if vertical else []
    cols = {k: np.zeros(n) for k in names}
    r = _run(job, cols, lib)
    _finish(el, job, r, lib)
    if carry is not None:
        carry.end(r, n)
    stats = _stats(r, n)
    stats["solve_time_s"] = job.solve_s  # the C call alone
    return rigid_histories(el, m, nb, cols, Wh, False, bi, vertical), stats


# --------------------------------------------------------------------------- stick model
def stick(el: VFSBearing, bearing: Any, W_total: float, W_b: float, nb: int, st: Any, bi: bool,
          agx: np.ndarray, agy: np.ndarray, Wh: np.ndarray, use_w: bool, dt: float, tolF: float,
          max_iter: int, max_sub: int, on_failure: str, lib: Any = None,
          carry: Carry | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """:func:`.stick.stick_loop` on the compiled driver (same arguments without the progress
    callback and the per-step energy; same results). ``carry``: a record analysed in chunks,
    as for :func:`rigid` (the step matrices are inverted again for each chunk: the same
    inverse, bit for bit)."""
    from .stick import matrices, post_elastic_stiffness, stick_histories

    lib = _library(lib)
    if carry is None or carry.model is None:
        k2 = post_elastic_stiffness(bearing, el, W_b)
        model = matrices(st, None if k2 is None else nb * k2, W_total, bi)
        if carry is not None:
            carry.model = model
    else:
        model = carry.model
    M, K, C, L = model
    nd = M.shape[0]
    mdiag = np.diag(M).copy()
    n = int(agx.size)
    # the driver inverts c0 M + c1 C + K for each step size it uses, when first needed
    arrays = {"agx": _arr(agx), "agy": _arr(agy) if bi else None,
              "W": _arr(Wh) if use_w else None, "mdiag": _arr(mdiag), "K": _arr(K),
              "C": _arr(C)}
    weight = float(el.weight) if el.weight is not None else 0.0
    job = _Job(el, MODEL_STICK, nb, n, dt, tolF, max_iter, max_sub, on_failure, weight, arrays)
    job.c.bi, job.c.nd, job.c.L = int(bi), nd, L
    if carry is not None:
        carry.start(job, 3 * nd)
    cols = {k: np.zeros(n) for k in ("Fx", "Fy", "N", "mu", "E_input", "E_bearing",
                                     "E_damping")}
    dofs = {k: np.zeros((n, nd)) for k in ("Z", "V", "A")}
    r = _run(job, {**cols, **dofs}, lib)
    _finish(el, job, r, lib)
    if carry is not None:
        carry.end(r, n)
    h = stick_histories(el, nb, st, bi, L, mdiag, K, dofs["Z"], dofs["V"], dofs["A"], cols,
                        agx, agy, Wh, None)
    stats = _stats(r, n)
    stats["solve_time_s"] = job.solve_s
    return h, stats


# ------------------------------------------------------------------------------- batches
@dataclass
class RigidJob:
    """One rigid-mass analysis of a batch: ``element`` (one of ``n_bearings`` identical
    bearings, its nominal load = weight / n_bearings), the total ``weight`` [N] (mass
    weight/g), the ground acceleration ``ag_x`` [, ``ag_y``] [m/s^2] at ``dt`` [s]; Newton to
    ``tol`` x weight, as :func:`bearing_model.analysis.run_analysis` with ``vertical=False``."""

    element: VFSBearing
    weight: float
    dt: float
    ag_x: np.ndarray
    ag_y: np.ndarray | None = None
    n_bearings: int = 1
    tol: float = 1e-8
    max_iter: int = 25
    max_subdivisions: int = 6
    on_failure: str = "raise"


@dataclass
class BatchResult:
    """EDPs (the keys of :func:`bearing_model.analysis.run_analysis`'s ``edp`` for a rigid
    mass, ``peak_displacement_time`` from t = 0), energy summary and solver statistics of one
    job, or the ``error`` it stopped with (then ``edp`` and ``energy`` are empty)."""

    edp: dict[str, Any] = field(default_factory=dict)
    energy: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    error: Exception | None = None


def _batch_job(j: RigidJob) -> _Job:
    el = j.element
    if not applicable(el, max_iter=j.max_iter, max_sub=j.max_subdivisions):
        raise InputError("the compiled driver does not apply to this element", field="element")
    if j.on_failure not in ("raise", "accept"):
        raise InputError("on_failure must be 'raise' or 'accept'", field="on_failure")
    agx = _arr(j.ag_x)
    agy = None if j.ag_y is None else _arr(j.ag_y)
    model = MODEL_RIGID_X if agy is None else MODEL_RIGID_XY
    W_b = j.weight / j.n_bearings
    weight = float(el.weight) if el.weight is not None else W_b
    job = _Job(el, model, j.n_bearings, int(agx.size), j.dt, j.tol * j.weight, j.max_iter,
               j.max_subdivisions, j.on_failure, weight, {"agx": agx, "agy": agy})
    job.c.mass = j.weight / G
    return job


def _batch_result(j: RigidJob, job: _Job, r: CResult, lib: Any) -> BatchResult:
    n = int(job.c.n)
    stats = _stats(r, n)
    if r.code != OK:
        return BatchResult(stats=stats, error=_error(job, r, lib))
    peak = float(r.peak_displacement)
    resid = math.hypot(r.residual_x, r.residual_y)
    edp = {
        "peak_displacement": peak,
        "peak_displacement_time": float(r.peak_index) * j.dt,
        "peak_displacement_x": float(r.peak_x),
        "peak_displacement_y": float(r.peak_y),
        "residual_displacement": resid,
        "residual_displacement_x": float(r.residual_x),
        "residual_displacement_y": float(r.residual_y),
        "residual_over_peak": resid / peak if peak > 0 else 0.0,
        "peak_base_shear": float(r.peak_base_shear),
        "peak_base_shear_over_weight": float(r.peak_base_shear) / j.weight,
        "min_normal_force": float(r.min_normal_force),
        "uplift": bool(r.uplift),
        "peak_floor_acceleration": [float(r.peak_acceleration)],
        "peak_interstory_drift": [],
    }
    ein = float(r.max_abs_input)
    ratio = float(r.max_abs_residual) / ein if ein > 0 else 0.0
    energy = {"E_input": float(r.E_input), "E_bearing": float(r.E_bearing),
              "E_kinetic": float(r.E_kinetic), "residual_over_input": ratio,
              "balance_ok": bool(ratio < 0.01)}
    return BatchResult(edp, energy, stats)


def run_batch(jobs: Sequence[RigidJob], *, threads: int = 1, lib: Any = None
              ) -> list[BatchResult]:
    """Run every job on the compiled driver, EDPs and statistics only (the histories are not
    kept); one C call per thread for its share of the jobs, no Python per step. ``threads`` > 1
    runs contiguous slices in parallel threads (the GIL is released during the calls). The
    elements' own states are not changed. Raises :class:`InputError` when a job's element does
    not run on the compiled driver (see :func:`applicable`); a job's analysis error is returned
    in its result."""
    lib = _library(lib)
    if lib is None:
        raise InputError("the compiled time-history driver is not built", field="fast")
    built = [_batch_job(j) for j in jobs]
    n = len(built)
    cjobs = (CJob * max(n, 1))(*(b.c for b in built))
    res = (CResult * max(n, 1))()
    t0 = time.perf_counter()
    k = max(1, min(int(threads), n))
    if k == 1:
        lib.vfs_analysis_batch(n, cjobs, res)
    else:
        size = ctypes.sizeof(CJob)
        rsize = ctypes.sizeof(CResult)
        bounds = [n * i // k for i in range(k + 1)]

        def part(a: int, b: int) -> None:
            pj = ctypes.cast(ctypes.addressof(cjobs) + a * size, ctypes.POINTER(CJob))
            pr = ctypes.cast(ctypes.addressof(res) + a * rsize, ctypes.POINTER(CResult))
            lib.vfs_analysis_batch(b - a, pj, pr)

        ts = [threading.Thread(target=part, args=(bounds[i], bounds[i + 1])) for i in range(k)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    wall = time.perf_counter() - t0
    out = [_batch_result(j, b, res[i], lib) for i, (j, b) in enumerate(zip(jobs, built,
                                                                           strict=True))]
    for o in out:
        o.stats["wall_time_s"] = wall / max(n, 1)
    return out
