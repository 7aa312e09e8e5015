"""Compiled element (C via ctypes): single trials, histories and many bearings at once.

:func:`bearing_model.element.trial` is the reference implementation. Its one compiled copy is the
pure-C kernel ``bearing_model/kernel/vfs_element.c`` (see :mod:`bearing_model.kernel`), built by
``pip install`` into the optional extension ``bearing_model._fastcore`` (setup.py); without a C
compiler, or with ``VFS_NO_FASTCORE=1``, everything runs on the reference path.

The kernel covers every feature of :func:`~bearing_model.element.trial` (consistent tangent,
normal-force coupling, load- or displacement-controlled vertical behaviour, uplift, the
N-dependent iteration) for friction laws that tell the kernel their form
(``law.kernel_form()``: Coulomb, Mokha, VelDependent). Friction laws registered by users without
one, and the multi-linear override (``Params.yield_fn``), run on the reference path. Results
agree with the reference to ~1e-15 relative (tests: 1e-12), to the last bit when the kernel is
compiled with ``-DVFS_EXACT_HYPOT``.

ABI: ctypes structures mirroring the C structs field by field (:class:`CParams`,
:class:`CState`, :class:`CResponse`); the library reports its struct sizes and limits
(``vfs_abi``) and is not used when they differ from these mirrors (a stale build: reinstall).

- :func:`trial_c` / :class:`Kernel`: one trial, ``(Response, State)`` as the reference, raising
  the same exceptions with the same messages;
- :func:`run_history`: a whole history in one call (columns :data:`FAST_COLUMNS`), used by
  :func:`bearing_model.simulate` when :func:`applicable`;
- :func:`simulate_many`: many independent bearings on all cores (ctypes releases the GIL).
"""

from __future__ import annotations

import ctypes
import importlib.util
import math
import os
import struct
import warnings
from typing import Any

import numpy as np

from .element import Params, Response, State
from .errors import (
    BearingSpecError,
    ConvergenceError,
    GeometryError,
    InputError,
    KernelUnavailable,
)
from .friction import HEAT_STATE, KERNEL_EXP, KERNEL_PTV

#: limits of the C structs (vfs_element.h: VFS_MAX_RINGS, VFS_LAW_PARAM_MAX, VFS_LAW_STATE_MAX)
MAX_RINGS, LAW_PARAM_MAX, LAW_STATE_MAX = 64, 12, 16
ABI_VERSION = 4
#: exponentials of the heat kernel (VFS_HEAT_MODES)
HEAT_MODES = HEAT_STATE - 1

#: error codes returned by the kernel (VFS_OK, VFS_ERR_*)
OK, ERR_GEOMETRY, ERR_CONVERGENCE, ERR_STIFFNESS = 0, 1, 2, 3
ERR_INPUT_U, ERR_INPUT_W, ERR_INPUT_UZ, ERR_PARAMS = 4, 5, 6, 7

VERTICAL_LOAD, VERTICAL_DISPLACEMENT = 0, 1

_d = ctypes.c_double
_i = ctypes.c_int


class CLaw(ctypes.Structure):
    """``vfs_law``: one ring's friction law."""

    _fields_ = [("kind", _i), ("pad_", _i), ("p", _d * LAW_PARAM_MAX)]


class CParams(ctypes.Structure):
    """``vfs_params``: the compiled parameters of one bearing (SI units)."""

    _fields_ = [
        ("R", _d),
        ("r0", _d),
        ("ke", _d),
        ("kc", _d),
        ("kt", _d),
        ("tol", _d),
        ("flat", _i),
        ("n_rings", _i),
        ("vertical", _i),
        ("max_iter", _i),
        ("n_dep", _i),
        ("pad_", _i),
        ("radii", _d * MAX_RINGS),
        ("law", CLaw * MAX_RINGS),
    ]


class CState(ctypes.Structure):
    """``vfs_state``: committed history (plastic displacement [m], slip path [m], work [J], law
    state)."""

    _fields_ = [
        ("upx", _d),
        ("upy", _d),
        ("slip", _d),
        ("work", _d),
        ("law", _d * LAW_STATE_MAX),
    ]


#: float fields of :class:`~bearing_model.element.Response` after ``uplift`` (C order)
_TANGENT = ("kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy", "kzx", "kzy", "kzz", "kxz",
            "kyz")


class CResponse(ctypes.Structure):
    """``vfs_response``: the fields of :class:`~bearing_model.element.Response` and the value
    for an error message."""

    _fields_ = [
        *((n, _d) for n in ("Fx", "Fy", "N", "W", "mu", "r", "uncovered")),
        ("sliding", _i),
        ("uplift", _i),
        *((n, _d) for n in _TANGENT),
        ("iterations", _i),
        ("pad_", _i),
        ("err_value", _d),
    ]


_LIB: Any = None
_LIB_TRIED = False
#: why :func:`kernel_library` returned None (see :func:`unavailable_reason`)
_WHY: str | None = None
_PD = ctypes.POINTER(_d)


def _abi_ok(lib: Any) -> bool:
    try:
        lib.vfs_abi.restype = ctypes.c_long
        lib.vfs_abi.argtypes = [_i]
        got = [lib.vfs_abi(k) for k in range(10)]
    except AttributeError:
        return False
    want = [ABI_VERSION, ctypes.sizeof(CParams), ctypes.sizeof(CState),
            ctypes.sizeof(CResponse), MAX_RINGS, LAW_PARAM_MAX, LAW_STATE_MAX, KERNEL_EXP,
            KERNEL_PTV, HEAT_MODES]
    return got == want and _RESP_LAYOUT.size == ctypes.sizeof(CResponse)


def load_library(path: str | os.PathLike[str]) -> Any:
    """Load a build of the kernel (``_fastcore`` or a shared library compiled from
    :data:`bearing_model.kernel.SOURCES` alone) and declare its functions; RuntimeError if it
    was built from another version of the kernel's header."""
    lib = ctypes.CDLL(os.fspath(path))
    if not _abi_ok(lib):
        raise RuntimeError(
            f"{path} was built from another version of the element kernel "
            "(reinstall: pip install -e .)"
        )
    P = ctypes.POINTER
    lib.vfs_trial.restype = _i
    lib.vfs_trial.argtypes = [P(CParams), P(CState), _d, _d, _d, _d, _d, _d, _d,
                              P(CResponse), P(CState)]
    lib.vfs_history.restype = _i
    lib.vfs_history.argtypes = [P(CParams), ctypes.c_long, _PD, _PD, _PD, _PD, _PD, _PD, _PD,
                                P(CState), _PD, P(ctypes.c_long), _PD]
    lib.vfs_advance.restype = _i
    lib.vfs_advance.argtypes = [P(CParams), P(CState), P(_Inputs), P(_Inputs), _d,
                                ctypes.c_long, P(CResponse), P(ctypes.c_long)]
    lib.vfs_check_params.restype = _i
    lib.vfs_check_params.argtypes = [P(CParams), P(_i)]
    lib.vfs_hypot.restype = _d
    lib.vfs_hypot.argtypes = [_d, _d]
    return lib


def kernel_library() -> Any:
    """The compiled kernel of the installed extension (ctypes), or None when it was not built
    (or ``VFS_NO_FASTCORE`` is set, or the build is stale: then with a RuntimeWarning)."""
    global _LIB, _LIB_TRIED, _WHY
    if _LIB_TRIED:
        return _LIB
    _LIB_TRIED = True
    if os.environ.get("VFS_NO_FASTCORE"):
        _WHY = "VFS_NO_FASTCORE is set"
        return None
    try:
        spec = importlib.util.find_spec("bearing_model._fastcore")
    except (ImportError, ValueError) as exc:
        _WHY = f"bearing_model._fastcore cannot be found: {exc}"
        spec = None
    if spec is None or not spec.origin:
        _WHY = _WHY or ("bearing_model._fastcore is not installed (the optional C build "
                        "failed or was skipped: pip install -e . with a C compiler)")
        return None
    try:
        _LIB = load_library(spec.origin)
    except RuntimeError as exc:
        _WHY = str(exc)
        warnings.warn(f"{exc}; running on the reference path", RuntimeWarning, stacklevel=2)
    return _LIB


def unavailable_reason() -> str | None:
    """Why the compiled kernel is not used (``VFS_NO_FASTCORE``, ``_fastcore`` not built, a
    stale build), or None when it is loaded."""
    kernel_library()
    return None if _LIB is not None else _WHY


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(_PD)


def _owner(cls: type, name: str) -> type | None:
    return next((c for c in cls.__mro__ if name in c.__dict__), None)


def kernel_form(law: Any) -> tuple[int, tuple[float, ...]] | None:
    """``(kind, parameters)`` of a friction law for the kernel, or None when it has no compiled
    form: no ``kernel_form`` method, it returns None, or a subclass overrides ``evaluate``
    without restating its ``kernel_form``."""
    fn = getattr(law, "kernel_form", None)
    if fn is None or _owner(type(law), "kernel_form") is not _owner(type(law), "evaluate"):
        return None
    form = fn()
    if form is None:
        return None
    kind, pars = form
    if len(pars) > LAW_PARAM_MAX:
        return None
    return int(kind), tuple(float(v) for v in pars)


def compile_params(params: Params) -> CParams | None:
    """The kernel's parameters for ``params``, or None if the kernel cannot run them (a law
    without kernel form, the multi-linear override, more than :data:`MAX_RINGS` rings)."""
    if params.yield_fn is not None or not 0 < len(params.radii) <= MAX_RINGS:
        return None
    forms = [kernel_form(law) for law in params.laws]
    if any(f is None for f in forms) or len(forms) != len(params.radii):
        return None
    c = CParams()
    c.R = params.R
    c.r0 = params.r0
    c.ke = params.ke
    c.kc = params.kc
    c.kt = params.kt
    c.tol = params.tol
    c.flat = int(params.flat)
    c.n_rings = len(params.radii)
    c.vertical = VERTICAL_DISPLACEMENT if params.vertical_disp else VERTICAL_LOAD
    c.max_iter = params.max_iter
    c.n_dep = int(bool(params.n_dep))
    for k, (ro, form) in enumerate(zip(params.radii, forms, strict=True)):
        kind, pars = form  # type: ignore[misc]
        c.radii[k] = ro
        c.law[k].kind = kind
        for j, v in enumerate(pars):
            c.law[k].p[j] = v
    return c


def law_arrays(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(mu_fast, drop, rate)`` per ring when every law has the kernel's exponential form
    ``mu = mu_fast - drop exp(-rate v)``, else None."""
    forms = [kernel_form(law) for law in params.laws]
    if any(f is None or f[0] != KERNEL_EXP for f in forms):
        return None
    mf, dr, ra = zip(*(f[1][:3] for f in forms), strict=True)  # type: ignore[index]
    return np.array(mf), np.array(dr), np.array(ra)


def applicable(params: Params) -> bool:
    """True when :func:`run_history` reproduces :func:`trial` for these parameters (compiled
    library present, laws with a kernel form, load-controlled vertical behaviour)."""
    return (kernel_library() is not None and not params.vertical_disp
            and compile_params(params) is not None)


def _c_state(st: State) -> CState:
    cs = CState(st.upx, st.upy, st.slip, st.work)
    cs.law[: len(st.law)] = st.law
    return cs


def _py_state(cs: CState, n_law: int) -> State:
    """The Python state of a C state whose friction-law state has ``n_law`` entries."""
    return State(cs.upx, cs.upy, cs.slip, cs.work, tuple(cs.law[:n_law]))


#: the layout of CResponse (native alignment, as the C compiler lays the struct out)
_RESP_LAYOUT = struct.Struct("@7d2i13d2id")
#: the inputs of vfs_advance: ux, uy, vx, vy, W (VFS_ADVANCE_INPUTS)
_Inputs = ctypes.c_double * 5
_STATE_HEAD = struct.Struct("@4d")  # upx upy slip work at the start of CState


class Kernel:
    """One bearing's parameters compiled once, for repeated :meth:`trial` calls. Holds its own
    call buffers: use one Kernel per thread."""

    __slots__ = ("params", "c", "_lib", "_fn", "_st", "_resp", "_new", "_ptrs", "_views")

    def __init__(self, params: Params, lib: Any = None) -> None:
        """``lib``: a library from :func:`load_library` (default: the installed extension)."""
        lib = lib if lib is not None else kernel_library()
        if lib is None:
            raise KernelUnavailable("the compiled kernel is not built")
        c = compile_params(params)
        if c is None:
            raise InputError("the compiled kernel does not apply to this bearing", field="fast")
        where = _i(-1)
        if lib.vfs_check_params(ctypes.byref(c), ctypes.byref(where)) != OK:
            raise BearingSpecError("rings", f"invalid kernel parameters (ring {where.value})")
        self.params = params
        self.c = c
        self._lib = lib
        self._st, self._resp, self._new = CState(), CResponse(), CState()
        self._ptrs = tuple(ctypes.addressof(b) for b in (c, self._st, self._resp, self._new))
        self._views = (memoryview(self._resp).cast("B"), memoryview(self._new).cast("B"))
        # the same function with plain addresses for the pointers (the cheapest ctypes call)
        fn = ctypes.CFUNCTYPE(_i, *([ctypes.c_void_p] * 2), *([_d] * 7), *([ctypes.c_void_p] * 2))
        self._fn = fn(ctypes.cast(lib.vfs_trial, ctypes.c_void_p).value or 0)

    def trial(
        self,
        st: State,
        ux: float,
        uy: float = 0.0,
        vx: float = 0.0,
        vy: float = 0.0,
        W: float = 0.0,
        uz: float | None = None,
        dt: float = 0.0,
    ) -> tuple[Response, State]:
        """:func:`bearing_model.element.trial` in C: same arguments, results and errors."""
        cs = self._st
        cs.upx, cs.upy, cs.slip, cs.work = st.upx, st.upy, st.slip, st.work
        n_law = len(st.law)
        law0 = self.params.law0
        if law0 and n_law != len(law0):  # a heating bearing from State(): the initial state
            st = State(st.upx, st.upy, st.slip, st.work, law0)
            n_law = len(law0)
        if n_law:
            cs.law[:n_law] = st.law
        pc, ps, po, pn = self._ptrs
        code = self._fn(pc, ps, ux, uy, vx, vy, W, math.nan if uz is None else uz, dt, po, pn)
        if code != OK:
            raise _error(self.params, code, self._resp, ux, uy, vx, vy, W, uz)
        v = _RESP_LAYOUT.unpack(self._views[0])
        resp = Response._make((*v[:7], v[7] != 0, v[8] != 0, *v[9:23]))
        if n_law:
            return resp, _py_state(self._new, n_law)
        return resp, State(*_STATE_HEAD.unpack_from(self._views[1]))

    def advance(self, st: State, u0: tuple[float, ...], u1: tuple[float, ...], h: float,
                n: int = 1) -> tuple[Response, State]:
        """:func:`bearing_model.element.advance` in C (``vfs_advance``): same arguments, results
        and errors (the failing sub-step's inputs in the message)."""
        cs = self._st
        cs.upx, cs.upy, cs.slip, cs.work = st.upx, st.upy, st.slip, st.work
        n_law = len(st.law)
        law0 = self.params.law0
        if law0 and n_law != len(law0):
            n_law = len(law0)
            cs.law[:n_law] = law0
        elif n_law:
            cs.law[:n_law] = st.law
        a, b = _Inputs(*u0), _Inputs(*u1)
        sub = ctypes.c_long(0)
        code = self._lib.vfs_advance(ctypes.byref(self.c), ctypes.byref(cs), a, b, h, n,
                                     ctypes.byref(self._resp), ctypes.byref(sub))
        if code != OK:
            j = sub.value
            x = u1 if n <= 1 else [p + (j / n) * (q - p) for p, q in zip(u0, u1, strict=True)]
            raise _error(self.params, code, self._resp, x[0], x[1], x[2], x[3], x[4], None)
        v = _RESP_LAYOUT.unpack(self._views[0])
        resp = Response._make((*v[:7], v[7] != 0, v[8] != 0, *v[9:23]))
        return resp, _py_state(cs, n_law)


def _error(
    p: Params, code: int, o: CResponse, ux: Any, uy: Any, vx: Any, vy: Any, W: Any, uz: Any
) -> Exception:
    """The exception :func:`bearing_model.element.trial` raises for a kernel error code."""
    v = o.err_value
    if code == ERR_INPUT_U:
        return InputError(f"non-finite trial input u=({ux}, {uy}) v=({vx}, {vy})", field="u")
    if code == ERR_GEOMETRY:
        return GeometryError(
            f"|u| = {v:.6g} m >= R = {p.R:.6g} m: slider outside the sliding surface"
        )
    if code == ERR_INPUT_UZ:
        return InputError(f"vertical deformation uz must be finite, got {uz}", field="uz")
    if code == ERR_INPUT_W:
        return InputError(f"vertical load W must be finite, got {W}", field="W")
    if code == ERR_STIFFNESS:
        return BearingSpecError(
            "k_init", f"pre-sliding stiffness {p.ke:.6g} N/m must exceed N/R = {v:.6g} N/m"
        )
    if code == ERR_CONVERGENCE:
        return ConvergenceError("normal force (Eq. 2.29)", o.iterations, v)
    return BearingSpecError("rings", f"invalid kernel parameters (code {code}, value {v})")


def trial_c(
    params: Params | Kernel,
    st: State,
    ux: float,
    uy: float = 0.0,
    vx: float = 0.0,
    vy: float = 0.0,
    W: float = 0.0,
    uz: float | None = None,
    dt: float = 0.0,
) -> tuple[Response, State]:
    """:func:`bearing_model.element.trial` computed by the C kernel: the trial response and
    state for displacement (ux, uy) [m], velocity (vx, vy) [m/s] and vertical load W [N]
    (compression positive; or vertical deformation ``uz`` [m] when displacement-controlled),
    ``dt`` [s] after the committed state. Raises the reference's exceptions. Pass a
    :class:`Kernel` to compile the parameters once."""
    k = params if isinstance(params, Kernel) else Kernel(params)
    return k.trial(st, ux, uy, vx, vy, W, uz, dt)


FAST_COLUMNS = ("Fx", "Fy", "N", "W", "mu", "r", "uncovered", "sliding", "uplift", "slip", "work",
                "temperature")


def run_history(
    params: Params,
    ux: np.ndarray,
    uy: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    W: np.ndarray,
    state: State | None = None,
    dt: np.ndarray | None = None,
) -> tuple[np.ndarray, State, tuple[int, int, float]]:
    """Compiled history run (every step committed); ``dt[i]`` [s] is the time from step i-1 to
    step i (None: 0, fine for laws without time dependence). Returns the (n, 12) output array
    (columns :data:`FAST_COLUMNS`; a column-major view, each column contiguous), the final
    state and ``(code, row, value)`` (code :data:`OK` or an error code at 0-based row)."""
    c = compile_params(params)
    if c is None:
        raise InputError("the compiled kernel does not apply to this bearing", field="fast")
    st0 = state or State()
    if params.law0 and len(st0.law) != len(params.law0):
        st0 = State(st0.upx, st0.upy, st0.slip, st0.work, params.law0)
    st = _c_state(st0)
    n = len(ux)
    out = np.zeros((len(FAST_COLUMNS), n))
    cols = [np.ascontiguousarray(a, dtype=float) for a in (ux, uy, vx, vy, W)]
    row = ctypes.c_long(-1)
    val = ctypes.c_double(0.0)
    code = kernel_library().vfs_history(
        ctypes.byref(c),
        n,
        *(_ptr(a) for a in cols),
        None,
        None if dt is None else _ptr(np.ascontiguousarray(dt, dtype=float)),
        ctypes.byref(st),
        _ptr(out),
        ctypes.byref(row),
        ctypes.byref(val),
    )
    final = _py_state(st, len(st0.law))
    return out.T, final, (int(code), int(row.value), float(val.value))


def simulate_many(
    params_list: list[Params],
    ux: np.ndarray,
    uy: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    W: np.ndarray,
    workers: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Advance many independent bearings along their histories at once (arrays of shape
    (n_bearings, n_steps)); runs in parallel threads. Returns forces (n_b, n_t, 2) [N] and
    per-bearing ``(code, row)``. ``workers`` threads (default: all cores)."""
    if not all(applicable(p) for p in params_list):
        raise ValueError("simulate_many needs built-in friction laws and load-controlled bearings")
    if any(p.heat is not None for p in params_list):  # it has no time steps to heat with
        raise ValueError("simulate_many does not run friction laws that heat (ptv): use "
                         "run_history with dt")
    from concurrent.futures import ThreadPoolExecutor

    nb = len(params_list)
    fx = np.zeros((nb, ux.shape[1], 2))
    codes = np.zeros((nb, 2), dtype=np.int64)

    def one(b: int) -> None:  # ctypes releases the GIL: the threads run in parallel
        out, _, (code, row, _v) = run_history(params_list[b], ux[b], uy[b], vx[b], vy[b], W[b])
        fx[b] = out[:, :2]
        codes[b] = (code, row)

    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        list(pool.map(one, range(nb)))
    return fx, codes


def info() -> dict[str, Any]:
    return {"compiled": kernel_library() is not None, "threads": os.cpu_count()}
