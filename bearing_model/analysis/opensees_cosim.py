"""A user's openseespy structure on VFS bearings: the structure in OpenSees, each bearing the full
VFS element (:class:`~bearing_model.bearing.VFSBearing`), coupled so that every time step is the
monolithic solution to a stated force tolerance (``vfs cosim --opensees``).

The model file (``MODEL.py``) builds the model with openseespy when it is run and analyses
nothing. It sets ``isolators = [(ground_node, structure_node, W), ...]``: in 2-D the bearing acts
on dof 1 and ``W`` [N] is its constant vertical load (the structure node's other dofs are the
user's, e.g. fixed); in 3-D on dofs 1 and 2, and ``W`` follows the vertical force of dof 3 (a
stiff vertical spring added here; the third item is then the nominal load for the bearing's
initial stiffness and may be omitted). ``bearings = {index: "file.json", ...}`` (0-based list
indices) gives some isolators their own bearing file (relative to the model file), the others
take the one passed in. Masses, gravity loads and damping are the user's; load patterns present
when the file ends are applied first in a static analysis (10 load steps, then held constant).
The ground motion is a UniformExcitation along x (and y in 3-D) at the fixed nodes.

Coupling (``scheme="iterated"``, the default). Between each isolator's ground and structure
node a ``zeroLength`` element with an ``Elastic`` material of stiffness ``k`` (an OpenSees
``parameter``, updated in place) and a nodal load ``P`` on the structure node (a parameter of
one Plain pattern) stand for the bearing: the structure feels ``-(k u - P)``. Per time step:

1. OpenSees takes the step (Newmark average acceleration, its own Newton) with each isolator at
   ``k = kxx + c1 cxx`` (the bearing's tangent, velocity term through Newmark's
   ``c1 = gamma / (beta dt)``) and ``P = k u* - F(u*)``, the bearing linearised at the last
   iterate ``u*``;
2. each bearing's trial response ``F(u, v)`` at the step's displacement and velocity is compared
   with ``k u - P``; when every residual is within ``tol`` x its vertical load the step is
   accepted (the bearings commit);
3. else the nodes go back to the step's start (displacements, velocities, accelerations and
   time, then ``domainChange`` so that the integrator reads them) and 1. runs again at the new
   linearisation: Newton's method on the bearing forces, with OpenSees solving the structure
   exactly in every iteration.

The accepted step satisfies the structure's equations to OpenSees' test tolerance and the
bearing's to ``tol x W`` [N]: the monolithic solution of the coupled system. In 2-D, where
Newton cycles at a stick-slip reversal, the iterates bracket the solution and the next one is
the bracket's regula falsi point (:class:`_Safeguard`). In 3-D a second spring along the
diagonal (1, 1, 0) carries ``kxy`` (the symmetric part of the tangent); after
:data:`NEWTON_3D` iterations of a step the springs become stiff (the larger of k_init and the
largest tangent, both directions), an iteration that always contracts, more slowly.

``scheme="lagged"`` stops after step 1 (no iteration: the explicit, linearised coupling), kept to
measure what the iteration buys. Limitation: a rejected iteration is committed in OpenSees'
elements before the nodes are put back, so the structure's elements must not keep a history of
their own (linear or nonlinear-elastic elements, as a shear building or an elastic frame); a
hysteretic structure would see the rejected iterations in its history.

Units: SI (m, s, N). Forces ``Fx``, ``Fy`` are the bearing's resisting force, ``N`` the vertical
load (compression positive).
"""

from __future__ import annotations

import contextlib
import math
import os
import runpy
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from ..bearing import VFSBearing
from ..errors import ConvergenceError, InputError
from ..spec import BearingSpec
from .groundmotion import GroundMotion
from .opensees import opensees

__all__ = ["GAMMA", "TAG", "CosimResult", "Isolator", "analysis_objects", "cosim_opensees",
           "excitation", "gravity_stage", "initial_acceleration", "load_model", "load_parameters",
           "model_ndm", "opensees_log", "opensees_said", "resampled", "single_fp_reference"]

#: Newmark average acceleration (the integrator of every analysis here and of ``vfs analyze``)
GAMMA, BETA = 0.5, 0.25
#: tags of what is added to the user's model (large, so as not to meet the user's own)
TAG = 1_900_000_000
#: 3-D: Newton iterations in a step before the stiff spring takes over
NEWTON_3D = 6
#: load steps of the static analysis of the user's load patterns (gravity)
GRAVITY_STEPS = 10


@dataclass
class Isolator:
    """One bearing of the model: ground node, structure node, nominal vertical load [N] (None:
    from the gravity analysis, 3-D only) and the bearing description."""

    ground: int
    node: int
    W: float | None
    spec: BearingSpec
    source: str = ""


@dataclass
class CosimResult:
    """Histories (``t`` and per isolator ``ux_i``, ``Fx_i``, in 3-D also ``uy_i``, ``Fy_i``,
    ``N_i``), the model's dimension and the solver statistics (iterations per step,
    wall time)."""

    history: dict[str, np.ndarray]
    ndm: int
    stats: dict[str, Any]

    @property
    def n_isolators(self) -> int:
        return sum(1 for k in self.history if k.startswith("ux_"))

    def peak_displacement(self) -> float:
        """Largest isolator displacement (resultant in 3-D) [m]."""
        h = self.history
        return max(float(np.max(np.hypot(h[f"ux_{i}"], h.get(f"uy_{i}", 0.0 * h[f"ux_{i}"]))))
                   for i in range(1, self.n_isolators + 1))

    def base_shear(self, direction: str = "x") -> np.ndarray:
        """Base shear history along ``direction`` (x or y), the sum of the bearings' forces
        [N]."""
        return np.sum([self.history[f"F{direction}_{i}"]
                       for i in range(1, self.n_isolators + 1)], axis=0)

    def peak_base_shear(self) -> float:
        """Largest base shear (resultant in 3-D) [N]."""
        v = np.abs(self.base_shear("x"))
        if self.ndm == 3:
            v = np.hypot(v, self.base_shear("y"))
        return float(np.max(v))


def resampled(gm: GroundMotion, substeps: int) -> GroundMotion:
    """The record at ``substeps`` analysis steps per sample (linear interpolation)."""
    if substeps == 1:
        return gm
    dt = gm.dt / substeps
    t = np.arange((gm.n - 1) * substeps + 1) * dt
    comp = {c: None if getattr(gm, c) is None else np.interp(t, gm.t, getattr(gm, c))
            for c in ("ag_x", "ag_y", "ag_z")}
    return GroundMotion(dt, comp["ag_x"], comp["ag_y"], comp["ag_z"],  # type: ignore[arg-type]
                        name=gm.name)


_LOG: list[str] = []  # the log file OpenSees writes to while a run here is under way


@contextlib.contextmanager
def opensees_log(ops: ModuleType) -> Iterator[None]:
    """OpenSees' messages into a temporary log file (not on stderr) for the block; an error
    here quotes its last line (:func:`opensees_said`). Echo to stderr is back on afterwards."""
    fd, path = tempfile.mkstemp(prefix="vfs-opensees-", suffix=".log")
    os.close(fd)
    ops.logFile(path, "-noEcho")
    _LOG.append(path)
    try:
        yield
    finally:
        _LOG.remove(path)
        ops.logFile(os.devnull)
        with contextlib.suppress(OSError):
            os.unlink(path)


def opensees_said() -> str:
    """The last line OpenSees logged in the current :func:`opensees_log` block, or ""."""
    if not _LOG:
        return ""
    try:
        lines = [ln.strip() for ln in Path(_LOG[-1]).read_text(errors="replace").splitlines()]
    except OSError:
        return ""
    lines = [ln for ln in lines if ln]
    return lines[-1][:300] if lines else ""


def _user_error(path: Path, exc: BaseException) -> InputError:
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    said = opensees_said()
    if said and type(exc).__name__ == "OpenSeesError":
        msg = said
    return InputError(f"{path}: the model file failed: {type(exc).__name__}: {msg}")


def load_model(path: str | Path, bearing: BearingSpec | str | None = None,
               ops: ModuleType | None = None) -> tuple[ModuleType, list[Isolator]]:
    """Run the model file ``path`` (after ``ops.wipe()``) and return openseespy and its
    isolators, each with its bearing (``bearings`` of the file, else ``bearing``: a spec, a
    bearing file or a preset name). :class:`InputError` names what is wrong in the file."""
    from ..spec import load_bearing

    p = Path(path)
    if not p.is_file():
        raise InputError(f"model file not found: {p}", field="--opensees")
    ops = ops or opensees()
    ops.wipe()
    try:
        ns = runpy.run_path(str(p), run_name="__vfs_model__")
    except SystemExit as exc:
        raise InputError(f"{p}: the model file called exit ({exc.code})") from None
    except Exception as exc:  # the user's script: one line naming it
        raise _user_error(p, exc) from None
    isolators = ns.get("isolators")
    if not isinstance(isolators, (list, tuple)) or not isolators:
        raise InputError(f"{p}: must set isolators = [(ground_node, structure_node, W), ...]",
                         field="isolators")
    files = ns.get("bearings", {}) or {}
    if not isinstance(files, Mapping):
        raise InputError(f"{p}: bearings must be a dict {{index: 'file.json'}}", field="bearings")
    for k in files:
        if not (isinstance(k, int) and 0 <= k < len(isolators)):
            raise InputError(f"{p}: bearings key {k!r} is not an isolator index "
                             f"0..{len(isolators) - 1}", field="bearings")
    default = (bearing if isinstance(bearing, BearingSpec)
               else load_bearing(bearing) if bearing is not None else None)
    ndm = model_ndm(ops)
    nodes = set(ops.getNodeTags())
    out: list[Isolator] = []
    for i, item in enumerate(isolators):
        where = f"{p}: isolators[{i}]"
        if not isinstance(item, (list, tuple)) or len(item) not in (2, 3):
            raise InputError(f"{where} must be (ground_node, structure_node, W)")
        g, s = item[0], item[1]
        W = item[2] if len(item) == 3 else None
        for tag in (g, s):
            if isinstance(tag, bool) or not isinstance(tag, int) or tag not in nodes:
                raise InputError(f"{where}: {tag!r} is not a node of the model")
        if g == s:
            raise InputError(f"{where}: ground and structure node are the same node")
        if W is not None and (isinstance(W, bool) or not isinstance(W, (int, float))
                              or not (0 < W < math.inf)):
            raise InputError(f"{where}: W must be a vertical load > 0 N, got {W!r}")
        if W is None and ndm == 2:
            raise InputError(f"{where}: a 2-D model needs W, the bearing's vertical load [N]")
        fixed = ops.getFixedDOFs(g) if g in ops.getFixedNodes() else []
        if any(d not in fixed for d in ((1,) if ndm == 2 else (1, 2, 3))):
            raise InputError(f"{where}: the ground node {g} must be fixed (dof 1"
                             f"{'' if ndm == 2 else ', 2 and 3'})")
        held = ops.getFixedDOFs(s) if s in ops.getFixedNodes() else []
        if any(d in held for d in ((1,) if ndm == 2 else (1, 2))):
            raise InputError(f"{where}: the structure node {s} is fixed along dof "
                             f"{'1' if ndm == 2 else '1 or 2'}, where the bearing acts")
        if i in files:
            src = str(files[i])
            q = Path(src)
            spec = load_bearing(str(p.parent / q) if not q.is_absolute()
                                and (p.parent / q).exists() else src)
        elif default is not None:
            spec, src = default, str(bearing if not isinstance(bearing, BearingSpec) else "")
        else:
            raise InputError(f"{where}: no bearing (give --bearing or bearings = {{{i}: ...}})",
                             field="--bearing")
        out.append(Isolator(g, s, None if W is None else float(W), spec, src))
    if len({iso.node for iso in out}) != len(out):
        raise InputError(f"{p}: two isolators share a structure node")
    return ops, out


def model_ndm(ops: ModuleType) -> int:
    tags = ops.getNodeTags()
    if not tags:
        raise InputError("the model has no nodes")
    return len(ops.nodeCoord(tags[0]))


class _Nodes:
    """The committed response of every node: saved at the start of a step, put back for the
    next iteration (``domainChange`` makes the integrator read it)."""

    def __init__(self, ops: ModuleType) -> None:
        self.ops = ops
        fixed = set(ops.getFixedNodes())
        # the free dofs of each node (a fixed dof stays zero)
        self.tags: list[int] = []
        self.dofs: list[list[int]] = []
        for t in ops.getNodeTags():
            held = set(ops.getFixedDOFs(t)) if t in fixed else set()
            free = [j for j in range(len(ops.nodeDisp(t))) if j + 1 not in held]
            if free:
                self.tags.append(t)
                self.dofs.append(free)
        self.saved: list[tuple[list[float], list[float], list[float]]] = []
        self.time = 0.0

    def save(self) -> None:
        o = self.ops
        self.time = o.getTime()
        self.saved = [(o.nodeDisp(t), o.nodeVel(t), o.nodeAccel(t)) for t in self.tags]

    def restore(self) -> None:
        o = self.ops
        for t, free, (d, v, a) in zip(self.tags, self.dofs, self.saved, strict=True):
            for j in free:
                o.setNodeDisp(t, j + 1, d[j], "-commit")
                o.setNodeVel(t, j + 1, v[j], "-commit")
                o.setNodeAccel(t, j + 1, a[j], "-commit")
        o.setTime(self.time)
        o.domainChange()


def analysis_objects(ops: ModuleType, os_tol: float, integrator: tuple[Any, ...],
                     kind: str) -> None:
    """The analysis objects of every stage: OpenSees' Newton to ``os_tol`` on a banded system,
    with ``integrator`` and the analysis ``kind``."""
    ops.wipeAnalysis()
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", os_tol, 50)
    ops.algorithm("Newton")
    ops.integrator(*integrator)
    ops.analysis(kind)


def _transient(ops: ModuleType, os_tol: float) -> None:
    analysis_objects(ops, os_tol, ("Newmark", GAMMA, BETA), "Transient")


def gravity_stage(ops: ModuleType, os_tol: float) -> None:
    """The user's load patterns as a static analysis in ``GRAVITY_STEPS`` steps, then held."""
    analysis_objects(ops, os_tol, ("LoadControl", 1.0 / GRAVITY_STEPS), "Static")
    if ops.analyze(GRAVITY_STEPS) != 0:
        raise ConvergenceError("the static analysis of the model's load patterns", 50,
                               float("nan"))
    ops.loadConst("-time", 0.0)


def cosim_opensees(
    model: str | Path,
    bearing: BearingSpec | str | None,
    ground_motion: GroundMotion,
    *,
    scheme: str = "iterated",
    tol: float = 1e-8,
    max_iter: int = 100,
    os_tol: float = 1e-12,
    engine: str = "auto",
    progress: Callable[[int, int], None] | None = None,
    check: Callable[[Sequence[Isolator], float], None] | None = None,
) -> CosimResult:
    """Co-simulate the openseespy model file ``model`` on VFS bearings under ``ground_motion``
    (see the module docstring). ``tol``: bearing force residual / vertical load accepted per step
    [-]; ``max_iter``: iterations per step before :class:`ConvergenceError`; ``os_tol``:
    OpenSees' own ``NormDispIncr`` test [m]; ``engine``: that of
    :class:`~bearing_model.bearing.VFSBearing`. ``progress(i, n)`` is called every step;
    ``check(isolators, weight)`` once the model is built, before anything is analysed (the
    command line's plausibility of the loads and bearings; ``weight``: :func:`model_weight`)."""
    if scheme not in ("iterated", "lagged"):
        raise InputError(f"scheme must be iterated or lagged, got {scheme!r}", field="scheme")
    ops = opensees()
    with opensees_log(ops):
        ops, isos = load_model(model, bearing, ops)
        if check is not None:
            check(isos, model_weight(ops))
        return _run(ops, isos, ground_motion, scheme, tol, max_iter, os_tol, engine, progress)


def _run(ops: ModuleType, isos: Sequence[Isolator], gm: GroundMotion, scheme: str, tol: float,
         max_iter: int, os_tol: float, engine: str,
         progress: Callable[[int, int], None] | None) -> CosimResult:
    ndm = model_ndm(ops)
    three = ndm == 3
    dirs = (1, 2) if three else (1,)
    nb = len(isos)
    user_patterns = list(ops.getPatterns())
    # nominal loads; 3-D without W: shared equally for the static stage, then each bearing's
    # vertical force at its end
    kv = [iso.spec.k_compression for iso in isos]
    W_est = [iso.W for iso in isos]
    if three and any(w is None for w in W_est):
        total = _gravity_weight(ops)
        W_est = [w if w is not None else total / nb for w in W_est]
    W_nom = [float(w) for w in W_est if w is not None]
    k0 = [iso.spec.k_initial(w) for iso, w in zip(isos, W_nom, strict=True)]
    # the springs, the corrective loads and their parameters
    mat = TAG
    ele = max([*ops.getEleTags(), 0]) + 1
    par = max([*ops.getParamTags(), 0]) + 1
    kpar: list[list[int]] = []
    eles: list[int] = []
    for i, iso in enumerate(isos):
        mats = []
        for _ in dirs:
            ops.uniaxialMaterial("Elastic", mat, k0[i])
            mats.append(mat)
            mat += 1
        dd = list(dirs)
        if three:
            ops.uniaxialMaterial("Elastic", mat, kv[i] or 1e4 * W_nom[i])
            mats.append(mat)
            mat += 1
            dd.append(3)
        ops.element("zeroLength", ele, iso.ground, iso.node, "-mat", *mats, "-dir", *dd)
        eles.append(ele)
        row = []
        for j in range(len(dirs)):
            ops.parameter(par, "element", ele, "material", j + 1, "E")
            row.append(par)
            par += 1
        ele += 1
        if three:  # the coupling term kxy: a spring along the diagonal (1, 1, 0)
            ops.uniaxialMaterial("Elastic", mat, 0.0)
            ops.element("zeroLength", ele, iso.ground, iso.node, "-mat", mat, "-dir", 1,
                        "-orient", 1.0, 1.0, 0.0, -1.0, 1.0, 0.0)
            mat += 1
            ops.parameter(par, "element", ele, "material", 1, "E")
            row.append(par)
            par += 1
            ele += 1
        kpar.append(row)
    pat = max([*user_patterns, 0]) + 1
    ppar = load_parameters(ops, isos, dirs, pat, par)
    if user_patterns:
        gravity_stage(ops, os_tol)
    if three:
        for i, iso in enumerate(isos):
            if iso.W is None:
                W_nom[i] = -float(ops.basicForce(eles[i])[2])
                if not W_nom[i] > 0:
                    raise InputError(f"isolator {i + 1} carries no vertical load after the "
                                     f"model's load patterns ({W_nom[i]:.6g} N)")
                k0[i] = iso.spec.k_initial(W_nom[i])
    els = [VFSBearing(iso.spec, W_nom[i], k_init=k0[i], engine=engine)
           for i, iso in enumerate(isos)]

    def rel(i: int) -> tuple[list[float], list[float], float]:
        """Displacement and velocity of isolator i (structure - ground) and its vertical load."""
        g, s = isos[i].ground, isos[i].node
        ds, dg = ops.nodeDisp(s), ops.nodeDisp(g)
        vs, vg = ops.nodeVel(s), ops.nodeVel(g)
        u = [ds[d - 1] - dg[d - 1] for d in dirs]
        v = [vs[d - 1] - vg[d - 1] for d in dirs]
        if three:
            W = -float(ops.basicForce(eles[i])[2])  # the vertical spring, compression > 0
        else:
            W = W_nom[i]
        return u, v, W

    # the bearings at the end of the static stage, committed; the linearisation to start from:
    # the spring matrix K (2-D: [kxx]; 3-D: [[kxx, kxy], [kxy, kyy]], kxy the symmetric part)
    # and the load P, so that the structure feels K u - P
    K = [np.diag([k0[i]] * len(dirs)) for i in range(nb)]
    P = [np.zeros(len(dirs)) for _ in isos]

    def linearise(i: int, r: Any, u: list[float], c1: float) -> None:
        if three:
            kxy = 0.5 * (r.kxy + c1 * r.cxy + r.kyx + c1 * r.cyx)
            m = np.array([[r.kxx + c1 * r.cxx, kxy], [kxy, r.kyy + c1 * r.cyy]])
            f = np.array([r.Fx, r.Fy])
        else:
            m = np.array([[r.kxx + c1 * r.cxx]])
            f = np.array([r.Fx])
        for j in range(len(dirs)):  # a floor on the diagonal (a falling branch)
            m[j, j] = max(m[j, j], 1e-6 * k0[i])
        K[i] = m
        P[i] = m @ np.asarray(u) - f

    def springs(i: int) -> list[float]:
        """The parameter values of isolator i's springs for the matrix K[i]."""
        m = K[i]
        if not three:
            return [float(m[0, 0])]
        return [float(m[0, 0] - m[0, 1]), float(m[1, 1] - m[0, 1]), float(2 * m[0, 1])]

    dt = gm.dt
    c1 = GAMMA / (BETA * dt)
    for i, el in enumerate(els):
        u, v, W = rel(i)
        r = el.set_trial(u[0], u[1] if three else 0.0, 0.0, 0.0, W)
        el.commit()
        linearise(i, r, u, c1)
    excitation(ops, gm, pat, three)
    _transient(ops, os_tol)
    initial_acceleration(ops, gm)
    nodes = _Nodes(ops)
    n = gm.n
    cols = ["ux", "Fx"] + (["uy", "Fy", "N"] if three else [])
    hist = {f"{c}_{i + 1}": np.zeros(n) for i in range(nb) for c in cols}
    hist = {"t": gm.t.copy(), **hist}
    iters = np.zeros(n, dtype=int)

    def record(step: int, i: int, u: list[float], r: Any) -> None:
        hist[f"ux_{i + 1}"][step] = u[0]
        hist[f"Fx_{i + 1}"][step] = r.Fx
        if three:
            hist[f"uy_{i + 1}"][step] = u[1]
            hist[f"Fy_{i + 1}"][step] = r.Fy
            hist[f"N_{i + 1}"][step] = r.N

    for i, el in enumerate(els):
        u, _, _ = rel(i)
        assert el.response is not None
        record(0, i, u, el.response)
    t0 = time.perf_counter()
    worst = 0.0
    for step in range(1, n):
        nodes.save()
        guards = [[_Safeguard() for _ in dirs] for _ in isos]
        for it in range(1, max_iter + 1):
            for i in range(nb):
                for tag, value in zip(kpar[i], springs(i), strict=True):
                    ops.updateParameter(tag, value)
                for j in range(len(dirs)):
                    ops.updateParameter(ppar[i][j], float(P[i][j]))
            if ops.analyze(1, dt) != 0:
                said = opensees_said()
                raise ConvergenceError(f"OpenSees' step at t = {step * dt:.4g} s"
                                       + (f" ({said})" if said else ""), 50, float("nan"))
            res = 0.0
            state = []
            for i, el in enumerate(els):
                u, v, W = rel(i)
                r = el.set_trial(u[0], u[1] if three else 0.0, v[0], v[1] if three else 0.0,
                                 W, None, dt)
                f = (r.Fx, r.Fy) if three else (r.Fx,)
                spring = K[i] @ np.asarray(u) - P[i]
                for j in range(len(dirs)):
                    guards[i][j].add(u[j], float(spring[j]), f[j] - float(spring[j]))
                    res = max(res, abs(f[j] - float(spring[j])) / max(W, W_nom[i]))
                state.append((u, r))
            if res <= tol or scheme == "lagged":
                break
            if it == max_iter:
                raise ConvergenceError(f"the bearing forces at t = {step * dt:.4g} s", it, res)
            for i, (u, r) in enumerate(state):
                linearise(i, r, u, c1)
                if three:
                    if it >= NEWTON_3D:  # the stiff spring: slower, but it always contracts
                        stiff = max(k0[i], float(np.max(np.linalg.eigvalsh(K[i]))))
                        K[i] = np.diag([stiff, stiff])
                        P[i] = K[i] @ np.asarray(u) - np.array([r.Fx, r.Fy])
                    continue
                target = guards[i][0].target(float(K[i][0, 0]), float(P[i][0]))
                if target is not None:  # aim at the safeguarded point instead
                    ut, ft = target
                    P[i][0] = K[i][0, 0] * ut - ft
            nodes.restore()
        worst = max(worst, res)
        iters[step] = it
        for i, el in enumerate(els):
            el.commit()
            u, r = state[i]
            record(step, i, u, r)
            linearise(i, r, u, c1)
        if progress is not None:
            progress(step, n - 1)
    wall = time.perf_counter() - t0
    ops.wipe()
    stats = {
        "scheme": scheme,
        "tol": tol,
        "steps": n - 1,
        "iterations_mean": float(np.mean(iters[1:])) if n > 1 else 0.0,
        "iterations_max": int(np.max(iters[1:])) if n > 1 else 0,
        "residual_max": worst,
        "wall_time_s": wall,
        "engine": els[0].engine,
    }
    return CosimResult(hist, ndm, stats)


def load_parameters(ops: ModuleType, isos: Sequence[Isolator], dirs: Sequence[int], pat: int,
                     par: int) -> list[list[int]]:
    """A Plain pattern ``pat`` of zero loads at the isolators' structure nodes, and the
    parameters (from tag ``par``) of each isolator's load along ``dirs``: the forces that
    stand for the bearings, updated in place."""
    ops.timeSeries("Constant", TAG)
    ops.pattern("Plain", pat, TAG)
    ndf = len(ops.nodeDisp(isos[0].node))
    for iso in isos:
        ops.load(iso.node, *([0.0] * ndf))
    ppar = []
    for iso in isos:
        row = []
        for d in dirs:
            ops.parameter(par, "loadPattern", pat, "loadAtNode", iso.node, d)
            row.append(par)
            par += 1
        ppar.append(row)
    return ppar


def excitation(ops: ModuleType, gm: GroundMotion, pat: int, three: bool) -> None:
    """The record as UniformExcitation patterns ``pat + 1`` (x) and, in 3-D, ``pat + 2``,
    ``pat + 3`` (y, z where the record has them; a 2-D model takes ag_x only)."""
    dt = gm.dt
    ops.timeSeries("Path", TAG + 1, "-dt", dt, "-values", *map(float, gm.ag_x), "-useLast")
    ops.pattern("UniformExcitation", pat + 1, 1, "-accel", TAG + 1)
    if three:
        for d, comp in ((2, gm.ag_y), (3, gm.ag_z)):
            if comp is not None:
                ops.timeSeries("Path", TAG + d, "-dt", dt, "-values", *map(float, comp),
                               "-useLast")
                ops.pattern("UniformExcitation", pat + d, d, "-accel", TAG + d)


def initial_acceleration(ops: ModuleType, gm: GroundMotion) -> None:
    """Start at rest in equilibrium with the record's first sample, as ``vfs analyze`` does:
    the relative acceleration of every free dof along the excitation is ``-ag(0)`` (OpenSees
    would start from zero, a jump that an undamped Newmark step keeps ringing)."""
    first = [(1, float(gm.ag_x[0]))]
    if model_ndm(ops) == 3:
        first += [(d, float(c[0])) for d, c in ((2, gm.ag_y), (3, gm.ag_z)) if c is not None]
    if all(a == 0.0 for _, a in first):
        return
    fixed = set(ops.getFixedNodes())
    for tag in ops.getNodeTags():
        dofs = set(ops.getFixedDOFs(tag)) if tag in fixed else set()
        for d, a in first:
            if d not in dofs:
                ops.setNodeAccel(tag, d, -a, "-commit")
    ops.domainChange()


class _Safeguard:
    """Newton's iterates of one bearing dof within a step, and the bracket they give.

    Seen from the bearing, the structure's step is ``u = u_free - S f`` (``f`` the force of the
    spring and load standing for the bearing, ``S > 0`` the structure's flexibility there;
    estimated from the last two iterates). The residual ``r = F(u) - f`` has the sign of
    ``g(u) = u - u_free + S F(u)``, increasing in ``u``: iterates with ``r > 0`` and ``r < 0``
    bracket the solution. Where Newton's next point leaves the bracket, or the residual did not
    halve (a stick-slip reversal, where Newton can cycle), the next point is the bracket's
    regula falsi (Illinois) point instead, reached through the estimated ``S``."""

    def __init__(self) -> None:
        self.pts: list[tuple[float, float, float]] = []  # (u, f, r)
        self.lo: list[float] | None = None  # [u, r] with r < 0
        self.hi: list[float] | None = None  # [u, r] with r > 0
        self.side = 0

    def add(self, u: float, f: float, r: float) -> None:
        self.pts.append((u, f, r))
        if r > 0:
            if self.side > 0 and self.lo is not None:
                self.lo[1] *= 0.5  # Illinois: the same end twice
            self.hi, self.side = [u, r], 1
        elif r < 0:
            if self.side < 0 and self.hi is not None:
                self.hi[1] *= 0.5
            self.lo, self.side = [u, r], -1

    def target(self, k: float, P: float) -> tuple[float, float] | None:
        """(u, f) to aim at when Newton's next point (spring ``k``, load ``P``) is not safe."""
        if len(self.pts) < 2 or self.lo is None or self.hi is None:
            return None
        (ua, fa, ra), (ub, fb, rb) = self.pts[-2], self.pts[-1]
        if fa == fb or ua == ub:
            return None
        S = -(ua - ub) / (fa - fb)
        if not S > 0:
            return None
        u_free = ub + S * fb
        u_newton = (u_free + S * P) / (1 + S * k)
        a, b = sorted((self.lo[0], self.hi[0]))
        if a < u_newton < b and abs(rb) <= 0.5 * abs(ra):
            return None
        (ul, rl), (uh, rh) = self.lo, self.hi
        ut = (ul * rh - uh * rl) / (rh - rl)
        return ut, (u_free - ut) / S


def model_weight(ops: ModuleType) -> float:
    """g times the model's total horizontal mass [N] (the nodes' mass along dof 1): the weight
    the isolators of a model whose masses are the whole building carry."""
    from ..units import G

    return G * sum(float(ops.nodeMass(n, 1)) for n in ops.getNodeTags())


def _gravity_weight(ops: ModuleType) -> float:
    """Total vertical load [N] of the user's load patterns (nodal loads along dof 3)."""
    total = 0.0
    tags = ops.getNodeLoadTags()
    data = ops.getNodeLoadData()
    ndf = len(data) // len(tags) if tags else 0
    for j in range(len(tags)):
        total -= data[j * ndf + 2]
    if not total > 0:
        raise InputError("a 3-D isolator without W needs the model's gravity loads (nodal loads "
                         "along -z in a load pattern)")
    return total


def single_fp_reference(model: str | Path, friction: Mapping[str, Any], R: float,
                        ground_motion: GroundMotion, *, k_init: float | None = None,
                        iter_tol: float = 1e-6, os_tol: float = 1e-10) -> CosimResult:
    """The same 2-D model with OpenSees' own ``singleFPBearing`` as every isolator (the
    monolithic reference for a single-ring bearing of friction ``friction``, radius ``R`` [m]):
    the element between the ground node and a new node carrying the vertical load ``W`` on a
    free vertical dof, whose dof 1 follows the structure node (``equalDOF``). ``k_init``:
    default ``mu W / 1e-5 m`` (:data:`bearing_model.presets.ACT`). Newmark average
    acceleration, ``-iter 25 iter_tol``. Returns the histories of :func:`cosim_opensees`."""
    ops = opensees()
    with opensees_log(ops):
        return _single_fp(ops, model, friction, R, ground_motion, k_init, iter_tol, os_tol)


def _single_fp(ops: ModuleType, model: str | Path, friction: Mapping[str, Any], R: float,
               ground_motion: GroundMotion, k_init: float | None, iter_tol: float,
               os_tol: float) -> CosimResult:
    from .opensees import friction_material

    ops.wipe()
    p = Path(model)
    try:
        ns = runpy.run_path(str(p), run_name="__vfs_model__")
    except Exception as exc:
        raise _user_error(p, exc) from None
    isolators = ns["isolators"]
    if model_ndm(ops) != 2:
        raise InputError("the singleFPBearing reference is 2-D only")
    user_patterns = list(ops.getPatterns())
    node = max(ops.getNodeTags()) + 1
    ele = max([*ops.getEleTags(), 0]) + 1
    friction_material(ops, TAG, friction)
    mu = float(friction.get("mu", friction.get("mu_max", 0.05)))
    ops.uniaxialMaterial("Elastic", TAG + 2, 1e10)
    ops.timeSeries("Constant", TAG)
    pat = max([*user_patterns, 0]) + 1
    ops.pattern("Plain", pat, TAG)
    eles, tops = [], []
    for i, (g, s, W) in enumerate(isolators):
        x, y = ops.nodeCoord(s)
        ops.node(node, x, y)
        ops.fix(node, 0, 0, 1)
        ops.equalDOF(s, node, 1)
        ops.uniaxialMaterial("Elastic", TAG + 10 + i, 1e4 * W)
        k = k_init if k_init is not None else mu * W / 1e-5
        ops.element("singleFPBearing", ele, g, node, TAG, float(R), float(k), "-P", TAG + 10 + i,
                    "-Mz", TAG + 2, "-orient", 0.0, 1.0, 0.0, -1.0, 0.0, 0.0,
                    "-iter", 25, iter_tol)
        ops.load(node, 0.0, -float(W), 0.0)
        eles.append(ele)
        tops.append((g, s))
        ele += 1
        node += 1
    gravity_stage(ops, os_tol)
    dt = ground_motion.dt
    ops.timeSeries("Path", TAG + 1, "-dt", dt, "-values", *map(float, ground_motion.ag_x),
                   "-useLast")
    ops.pattern("UniformExcitation", pat + 1, 1, "-accel", TAG + 1)
    _transient(ops, os_tol)
    initial_acceleration(ops, ground_motion)
    n = ground_motion.n
    nb = len(eles)
    hist = {"t": ground_motion.t.copy()}
    for i in range(nb):
        hist[f"ux_{i + 1}"] = np.zeros(n)
        hist[f"Fx_{i + 1}"] = np.zeros(n)
    fallbacks = substeps = 0
    t0 = time.perf_counter()
    for step in range(1, n):
        if ops.analyze(1, dt) != 0:
            fallbacks += 1
            ok = -1
            for algo in (("KrylovNewton",), ("NewtonLineSearch",), ("ModifiedNewton", "-initial")):
                ops.algorithm(*algo)
                ok = ops.analyze(1, dt)
                if ok == 0:
                    break
            if ok != 0:
                ops.algorithm("KrylovNewton")
                ok = ops.analyze(10, dt / 10)
                substeps += 1
            ops.algorithm("Newton")
            if ok != 0:
                ops.wipe()
                raise ConvergenceError(f"OpenSees at t = {step * dt:.4g} s", 50, float("nan"))
        for i, (g, s) in enumerate(tops):
            hist[f"ux_{i + 1}"][step] = ops.nodeDisp(s, 1) - ops.nodeDisp(g, 1)
            hist[f"Fx_{i + 1}"][step] = -ops.basicForce(eles[i])[1]
    wall = time.perf_counter() - t0
    ops.wipe()
    return CosimResult(hist, 2, {"wall_time_s": wall, "steps": n - 1,
                                 "fallback_steps": fallbacks, "substepped_steps": substeps})
