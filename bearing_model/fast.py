"""Compiled fast path of the element (C via ctypes) for histories and many bearings at once.

:func:`bearing_model.element.trial` is the reference implementation; this module mirrors its
arithmetic for the built-in friction laws (Coulomb, Mokha, VelDependent, all of the form
``mu = mu_fast - drop exp(-rate v)``) with load-controlled vertical behaviour, and is used by
:func:`bearing_model.simulate` when it applies (tests check that both paths agree to 1e-9).
Friction laws registered by users, the multi-linear override and displacement-controlled vertical
behaviour run on the reference path.

The kernel is ``bearing_model/_fastcore.c``, built by ``pip install`` as an optional extension
(setup.py); without a C compiler, or with ``VFS_NO_FASTCORE=1``, everything runs on the
reference path. Results agree with the reference to a few ulp.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
from typing import Any

import numpy as np

from .element import Params, State
from .friction import Coulomb, Mokha, VelDependent

_LIB: Any = None
_LIB_TRIED = False


def _lib() -> Any:
    """The compiled kernel (ctypes), or None when the extension was not built."""
    global _LIB, _LIB_TRIED
    if _LIB_TRIED:
        return _LIB
    _LIB_TRIED = True
    if os.environ.get("VFS_NO_FASTCORE"):
        return None
    try:
        spec = importlib.util.find_spec("bearing_model._fastcore")
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.origin:
        return None
    lib = ctypes.CDLL(spec.origin)
    d = ctypes.c_double
    pd = ctypes.POINTER(ctypes.c_double)
    lib.vfs_history.restype = ctypes.c_int
    lib.vfs_history.argtypes = [
        d,
        ctypes.c_int,
        d,
        ctypes.c_int,
        pd,
        pd,
        pd,
        pd,
        d,
        ctypes.c_int,
        d,
        ctypes.c_long,
        pd,
        pd,
        pd,
        pd,
        pd,
        pd,
        pd,
        pd,
        ctypes.POINTER(ctypes.c_long),
        pd,
    ]
    _LIB = lib
    return lib


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


#: error codes returned by the kernels
OK, ERR_GEOMETRY, ERR_CONVERGENCE, ERR_STIFFNESS = 0, 1, 2, 3


def law_arrays(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(mu_fast, drop, rate)`` per ring, or None if a law is not one of the built-in forms."""
    mf, dr, ra = [], [], []
    for law in params.laws:
        if type(law) is Coulomb:
            mf.append(law.mu)
            dr.append(0.0)
            ra.append(0.0)
        elif type(law) is Mokha:
            mf.append(law.mu_max)
            dr.append(law.mu_max * (1.0 - law.mu_ratio))
            ra.append(law.alpha)
        elif type(law) is VelDependent:
            mf.append(law.mu_fast)
            dr.append(law.mu_fast - law.mu_slow)
            ra.append(law.trans_rate)
        else:
            return None
    return np.array(mf), np.array(dr), np.array(ra)


def applicable(params: Params) -> bool:
    """True when the compiled path reproduces :func:`trial` for these parameters."""
    return (
        _lib() is not None
        and params.yield_fn is None
        and not params.n_dep
        and not params.vertical_disp
        and law_arrays(params) is not None
    )


FAST_COLUMNS = ("Fx", "Fy", "N", "W", "mu", "r", "uncovered", "sliding", "uplift", "slip", "work")


def run_history(
    params: Params,
    ux: np.ndarray,
    uy: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    W: np.ndarray,
    state: State | None = None,
) -> tuple[np.ndarray, State, tuple[int, int, float]]:
    """Compiled history run. Returns the (n, 11) output array (columns :data:`FAST_COLUMNS`), the
    final state and ``(code, row, value)`` (code :data:`OK` or an error code at 0-based row)."""
    mf, dr, ra = law_arrays(params)  # type: ignore[misc]
    st = state or State()
    st0 = np.array([st.upx, st.upy, st.slip, st.work])
    st1 = np.zeros(4)
    n = len(ux)
    out = np.zeros((n, 11))
    cols = [np.ascontiguousarray(a, dtype=float) for a in (ux, uy, vx, vy, W)]
    radii = np.ascontiguousarray(params.radii, dtype=float)
    row = ctypes.c_long(-1)
    val = ctypes.c_double(0.0)
    code = _lib().vfs_history(
        params.R,
        int(params.flat),
        params.r0,
        len(radii),
        _ptr(radii),
        _ptr(mf),
        _ptr(dr),
        _ptr(ra),
        params.ke,
        params.max_iter,
        params.tol,
        n,
        *(_ptr(c) for c in cols),
        _ptr(st0),
        _ptr(out),
        _ptr(st1),
        ctypes.byref(row),
        ctypes.byref(val),
    )
    return out, State(*map(float, st1)), (int(code), int(row.value), float(val.value))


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
    return {"compiled": _lib() is not None, "threads": os.cpu_count()}
