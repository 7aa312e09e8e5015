"""OpenSees cross-checks: the element on ``singleFPBearing`` along imposed motion, and the rigid
mass of :func:`bearing_model.analysis.rigid_mass` on it (needs openseespy, a test dependency).

:func:`preload` imports openseespy on machines where its bundled liblapack cannot find libblas:
the wheel ships its shared libraries in ``site-packages/openseespylinux/lib``; preloading them
with RTLD_GLOBAL makes ``import openseespy.opensees`` work without touching LD_LIBRARY_PATH.
Used by the cross-check tests and benchmarks only. Units: SI (m, s, N).
"""

from __future__ import annotations

import ctypes
import importlib.util
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConvergenceError
from ..units import G

#: a history at constant dt: an array or a sequence of numbers
Series = np.ndarray | Sequence[float]

if TYPE_CHECKING:
    from .groundmotion import GroundMotion


def preload() -> None:
    spec = importlib.util.find_spec("openseespylinux")
    if spec is None or not spec.submodule_search_locations:
        return
    lib = Path(list(spec.submodule_search_locations)[0]) / "lib"
    if not lib.is_dir():
        return
    libs = sorted(lib.glob("*.so*"))
    # dependencies first: blas before lapack, the rest after
    order = sorted(libs, key=lambda p: 0 if "blas" in p.name else 1 if "lapack" in p.name else 2)
    for _ in range(2):  # second pass resolves libraries that needed a later one
        for so in order:
            try:
                ctypes.CDLL(str(so), mode=ctypes.RTLD_GLOBAL)
            except OSError:
                pass


def opensees() -> ModuleType:
    """Return ``openseespy.opensees`` after preloading its libraries."""
    preload()
    import openseespy.opensees as ops

    return ops


def newmark_transient(ops: ModuleType, constraints: str, tol: float) -> None:
    """Transient analysis with Newmark average acceleration and Newton iterations
    (``NormDispIncr`` test to ``tol`` [m], 50 iterations), the scheme the cross-checks use."""
    ops.constraints(constraints)
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", tol, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")


def friction_material(ops: ModuleType, tag: int, friction: Mapping[str, Any]) -> None:
    """OpenSees' ``frictionModel`` of the law ``friction`` (a bearing file's description), as
    the law object states it (:meth:`bearing_model.friction.Coulomb.opensees` etc.)."""
    from ..friction import make_friction

    law = make_friction(dict(friction))
    form = law.opensees() if hasattr(law, "opensees") else None
    if form is None or form.command != "frictionModel":
        raise ValueError(f"no OpenSees frictionModel for law {friction.get('law')!r}"
                         + (f" (its counterpart is the element {form.command})" if form else ""))
    ops.frictionModel(form.args[0], tag, *form.args[1:])


def single_fp_imposed(
    friction: dict,
    R: float,
    k_init: float,
    W: float,
    dt: float,
    ux: Series,
    vx: Series,
    ax: Series,
    uy: Series | None = None,
    vy: Series | None = None,
    ay: Series | None = None,
    k_vertical: float | None = None,
    recorder: str | None = None,
) -> dict[str, np.ndarray]:
    """Drive OpenSees' singleFPBearing along imposed slider motion (displacement, velocity and
    acceleration histories at constant ``dt``), under constant vertical load ``W`` [N].

    2-D when ``uy`` is None, else 3-D. Uses MultipleSupport excitation so that the friction law
    sees the imposed velocity, Newmark average acceleration and ``-iter 25 1e-6``.
    Returns a dict of numpy arrays: ``Fx`` (and ``Fy``) [N] shear basic forces, ``N`` [N]
    (compression positive, OpenSees' N = W + F u/R).

    ``recorder``: None steps from Python and reads the force every step; a file path instead
    runs ``analyze(n)`` in one call with an element recorder writing the basic forces there
    (OpenSees' fastest mode; used by the benchmarks).
    """

    ops = opensees()
    ops.wipe()
    three_d = uy is not None
    n = len(ux)
    kv = k_vertical if k_vertical is not None else 1e4 * W
    if three_d:
        ops.model("basic", "-ndm", 3, "-ndf", 6)
        ops.node(1, 0.0, 0.0, 0.0)
        ops.node(2, 0.0, 0.0, 0.0)
        ops.fix(1, 1, 1, 1, 1, 1, 1)
        ops.fix(2, 0, 0, 0, 1, 1, 1)
    else:
        ops.model("basic", "-ndm", 2, "-ndf", 3)
        ops.node(1, 0.0, 0.0)
        ops.node(2, 0.0, 0.0)
        ops.fix(1, 1, 1, 1)
        ops.fix(2, 0, 0, 1)
    ops.uniaxialMaterial("Elastic", 1, kv)
    ops.uniaxialMaterial("Elastic", 2, 1e10)
    friction_material(ops, 1, friction)
    if three_d:
        ops.element(
            "singleFPBearing",
            1,
            1,
            2,
            1,
            R,
            k_init,
            "-P",
            1,
            "-T",
            2,
            "-My",
            2,
            "-Mz",
            2,
            "-orient",
            0.0,
            0.0,
            1.0,
            1.0,
            0.0,
            0.0,
            "-iter",
            25,
            1e-6,
        )
    else:
        ops.element(
            "singleFPBearing",
            1,
            1,
            2,
            1,
            R,
            k_init,
            "-P",
            1,
            "-Mz",
            2,
            "-orient",
            0.0,
            1.0,
            0.0,
            -1.0,
            0.0,
            0.0,
            "-iter",
            25,
            1e-6,
        )
    ops.timeSeries("Constant", 100)
    ops.pattern("Plain", 100, 100)
    if three_d:
        ops.load(2, 0.0, 0.0, -W, 0.0, 0.0, 0.0)
    else:
        ops.load(2, 0.0, -W, 0.0)

    # imposed horizontal motion (MultipleSupport so the element sees the velocity)
    def series(tag: int, values: Series) -> None:
        ops.timeSeries("Path", tag, "-dt", dt, "-values", *map(float, values), "-useLast")

    series(1, ux)
    series(2, vx)
    series(3, ax)
    ops.pattern("MultipleSupport", 1)
    ops.groundMotion(1, "Plain", "-disp", 1, "-vel", 2, "-accel", 3)
    ops.imposedMotion(2, 1, 1)
    if uy is not None:
        if vy is None or ay is None:
            raise ValueError("a 3-D imposed motion needs uy, vy and ay")
        series(4, uy)
        series(5, vy)
        series(6, ay)
        ops.groundMotion(2, "Plain", "-disp", 4, "-vel", 5, "-accel", 6)
        ops.imposedMotion(2, 2, 2)
    newmark_transient(ops, "Transformation", 1e-12)
    fx = np.zeros(n)
    fy = np.zeros(n)
    nn = np.zeros(n)
    # sign of the shear basic force: local y is -X in 2-D (see -orient)
    sx = -1.0 if not three_d else 1.0
    if recorder is not None:
        ops.recorder("Element", "-file", recorder, "-ele", 1, "basicForce")
        if ops.analyze(n - 1, dt) != 0:
            raise RuntimeError("OpenSees analysis failed")
        ops.wipe()  # flushes the recorder
        q = np.loadtxt(recorder, ndmin=2)
        nn[1:] = -q[:, 0]
        fx[1:] = sx * q[:, 1]
        if three_d:
            fy[1:] = q[:, 2]
        nn[0] = W
        return {"Fx": fx, "N": nn, **({"Fy": fy} if three_d else {})}
    for i in range(1, n):
        if ops.analyze(1, dt) != 0:
            raise RuntimeError(f"OpenSees failed at step {i}")
        q = ops.eleResponse(1, "basicForce")
        nn[i] = -q[0]
        fx[i] = sx * q[1]
        if three_d:
            fy[i] = q[2]
    nn[0] = W
    ops.wipe()
    out = {"Fx": fx, "N": nn}
    if three_d:
        out["Fy"] = fy
    return out


def opensees_rigid_mass(
    friction: Mapping[str, Any],
    R: float,
    k_init: float,
    weight: float,
    ground_motion: GroundMotion,
    *,
    iter_tol: float = 1e-6,
    one_call: bool = False,
) -> dict[str, np.ndarray]:
    """Reference: the same rigid mass on OpenSees' ``singleFPBearing`` (needs openseespy).

    2-D model, mass ``weight/g`` on the horizontal dof, massless vertical dof under the constant
    load ``weight`` (stiff axial spring), UniformExcitation with a Path series (``-useLast``),
    Newmark average acceleration at the record's ``dt``, Newton, ``-iter 25 iter_tol``.
    Returns ``t``, ``ux`` [m] (relative to the ground), ``Fx`` [N], ``N`` [N],
    ``wall_time_s`` and ``cpu_time_s`` (analysis loop only). OpenSees uses ``N = W + F u/R``.
    ``one_call``: the whole record in one ``analyze(n - 1, dt)`` with Node and Element recorders
    (OpenSees' fastest use; the timing includes the recorders' writing), instead of a Python loop
    of ``analyze(1, dt)`` with a sub-stepping fallback; ConvergenceError if it fails.
    """
    ops = opensees()
    gm = ground_motion
    dt = gm.dt
    m = weight / G
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    ops.node(1, 0.0, 0.0)
    ops.node(2, 0.0, 0.0)
    ops.fix(1, 1, 1, 1)
    ops.fix(2, 0, 0, 1)
    ops.mass(2, m, 0.0, 0.0)
    ops.uniaxialMaterial("Elastic", 1, 1e4 * weight)
    ops.uniaxialMaterial("Elastic", 2, 1e10)
    friction_material(ops, 1, friction)
    ops.element(
        "singleFPBearing", 1, 1, 2, 1, float(R), float(k_init), "-P", 1, "-Mz", 2,
        "-orient", 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, "-iter", 25, iter_tol,
    )  # fmt: skip
    ops.timeSeries("Constant", 100)
    ops.pattern("Plain", 100, 100)
    ops.load(2, 0.0, -weight, 0.0)
    ops.timeSeries("Path", 1, "-dt", dt, "-values", *map(float, gm.ag_x), "-useLast")
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    newmark_transient(ops, "Plain", 1e-10)  # 1e-12 m stalls at stick-slip reversals
    n = gm.n
    ux = np.zeros(n)
    fx = np.zeros(n)
    nn = np.zeros(n)
    nn[0] = weight
    if one_call:
        return _one_call(ops, gm, n, ux, fx, nn)
    t0 = time.perf_counter()
    c0 = time.process_time()
    for i in range(1, n):
        if ops.analyze(1, dt) != 0:
            ops.algorithm("KrylovNewton")
            ok = ops.analyze(10, dt / 10)
            ops.algorithm("Newton")
            if ok != 0:
                ops.wipe()
                raise ConvergenceError(f"OpenSees at t = {i * dt:.4g} s", 50, float("nan"))
        ux[i] = ops.nodeDisp(2, 1)
        q = ops.eleResponse(1, "basicForce")
        nn[i] = -q[0]
        fx[i] = -q[1]
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    ops.wipe()
    return {
        "t": gm.t,
        "ux": ux,
        "Fx": fx,
        "N": nn,
        "wall_time_s": np.asarray(wall),
        "cpu_time_s": np.asarray(cpu),
    }


def _one_call(ops: ModuleType, gm: GroundMotion, n: int, ux: np.ndarray, fx: np.ndarray,
              nn: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`opensees_rigid_mass`'s analysis as ``analyze(n - 1, dt)`` with recorders; where
    Newton fails the same fallback (KrylovNewton on 10 sub-steps), then ``analyze`` goes on."""
    import tempfile

    dt = gm.dt
    with tempfile.TemporaryDirectory(prefix="ops-") as tmp:
        fu, ff = str(Path(tmp) / "u.out"), str(Path(tmp) / "f.out")
        ops.recorder("Node", "-file", fu, "-precision", 17, "-time", "-node", 2, "-dof", 1,
                     "disp")
        ops.recorder("Element", "-file", ff, "-precision", 17, "-time", "-ele", 1, "basicForce")
        t0 = time.perf_counter()
        c0 = time.process_time()
        done = 0
        while done < n - 1:
            ok = ops.analyze(n - 1 - done, dt)
            done = int(round(ops.getTime() / dt))
            if ok != 0:
                ops.algorithm("KrylovNewton")
                ok = ops.analyze(10, dt / 10)
                ops.algorithm("Newton")
                if ok != 0:
                    ops.wipe()
                    raise ConvergenceError(f"OpenSees at t = {(done + 1) * dt:.4g} s", 50,
                                           float("nan"))
                done = int(round(ops.getTime() / dt))
        ops.wipe()  # flushes the recorders
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        u = np.loadtxt(fu, ndmin=2)
        q = np.loadtxt(ff, ndmin=2)
    # the rows at the samples (sub-steps of the fallback are recorded too: the last row wins)
    k = u[:, 0] / dt
    at = np.abs(k - np.round(k)) < 1e-6
    idx = np.round(k[at]).astype(int)
    ux[idx] = u[at, 1]
    nn[idx] = -q[at, 1]
    fx[idx] = -q[at, 2]
    return {"t": gm.t, "ux": ux, "Fx": fx, "N": nn, "wall_time_s": np.asarray(wall),
            "cpu_time_s": np.asarray(cpu)}
