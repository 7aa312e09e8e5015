"""An openseespy model file of ``vfs cosim --opensees`` stepped explicitly, one step at a time,
the bearings' forces given by the caller (a hybrid test's structure: ``vfs hybrid --structure
MODEL.py``, :mod:`rig_bridge.hybrid.structures`), and the stability limit of that explicit
step. The model, its gravity stage, the record and the loads standing for the bearings are
:mod:`~bearing_model.analysis.opensees_cosim`'s. SI units (m, s, N)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ConvergenceError, InputError
from ..spec import BearingSpec
from .groundmotion import GroundMotion
from .opensees import opensees
from .opensees_cosim import (
    GAMMA,
    TAG,
    Isolator,
    analysis_objects,
    excitation,
    gravity_stage,
    initial_acceleration,
    load_model,
    load_parameters,
    model_ndm,
    model_weight,
    opensees_log,
    opensees_said,
)


def model_isolators(model: str | Path, bearing: BearingSpec | str | None
                    ) -> tuple[int, list[Isolator], float]:
    """The model file's dimension, isolators (:func:`load_model`) and own weight g x mass [N]
    (:func:`~bearing_model.analysis.opensees_cosim.model_weight`), the domain wiped
    afterwards."""
    ops = opensees()
    with opensees_log(ops):
        ops, isos = load_model(model, bearing, ops)
        ndm = model_ndm(ops)
        weight = model_weight(ops)
        ops.wipe()
    return ndm, isos, weight


def explicit_limit(model: str | Path, bearing: BearingSpec | str | None) -> float:
    """``omega_max`` [rad/s] of the 2-D model with each bearing as a spring of its initial
    (pre-sliding) stiffness at its ``W``: the largest generalized eigenvalue of the model's
    stiffness and mass matrices (OpenSees' ``GimmeMCK``); explicit Newmark is stable for ``h
    omega_max <= 2``. A massless free dof gives ``inf`` (no explicit step is stable)."""
    import scipy.linalg

    ops = opensees()
    with opensees_log(ops):
        ops, isos = load_model(model, bearing, ops)
        ele = max([*ops.getEleTags(), 0]) + 1
        for i, iso in enumerate(isos):
            ops.uniaxialMaterial("Elastic", TAG + i, float(iso.spec.k_initial(iso.W or 0.0)))
            ops.element("zeroLength", ele + i, iso.ground, iso.node, "-mat", TAG + i, "-dir", 1)
        mats = []
        for m, c, k in ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)):
            ops.wipeAnalysis()
            ops.constraints("Transformation")
            ops.numberer("Plain")
            ops.system("FullGeneral")
            ops.algorithm("Linear")
            ops.integrator("GimmeMCK", m, c, k)
            ops.analysis("Transient")
            ops.analyze(1, 0.0)
            n = ops.systemSize()
            mats.append(np.array(ops.printA("-ret")).reshape(n, n))
        ops.wipe()
    M, K = mats
    if np.any(np.diag(M) <= 0):
        return math.inf
    w2 = scipy.linalg.eigh(0.5 * (K + K.T), 0.5 * (M + M.T), eigvals_only=True)
    return math.sqrt(max(float(np.max(w2)), 0.0))


class ExplicitModel:
    """A 2-D model file stepped explicitly, one step at a time, the bearings' forces given
    (a hybrid test's structure: :mod:`rig_bridge.hybrid.structures`): the model of
    :func:`load_model`, each isolator's bearing a nodal load on its structure node (``-F``:
    the bearing's resisting force), the user's load patterns first (:func:`gravity_stage`), the
    record as in :func:`cosim_opensees`, OpenSees' ``NewmarkExplicit`` (gamma 1/2, the
    central-difference method in Newmark's form) with a Linear algorithm, from rest in
    equilibrium with ``ag(0)``. :meth:`predict` is the displacement of the next step (explicit
    in the state), :meth:`step` takes the forces there and completes it. :meth:`close` wipes
    the domain (one model at a time: openseespy has one domain)."""

    def __init__(self, model: str | Path, bearing: BearingSpec | str | None,
                 ground_motion: GroundMotion, os_tol: float = 1e-12) -> None:
        self._log = contextlib.ExitStack()
        ops = opensees()
        self._log.enter_context(opensees_log(ops))
        try:
            ops, self.isolators = load_model(model, bearing, ops)
            if model_ndm(ops) != 2:
                raise InputError(f"{model}: an explicit step takes a 2-D model")
            user_patterns = list(ops.getPatterns())
            pat = max([*user_patterns, 0]) + 1
            par = max([*ops.getParamTags(), 0]) + 1
            self.par = [row[0] for row in load_parameters(ops, self.isolators, (1,), pat, par)]
            if user_patterns:
                gravity_stage(ops, os_tol)
            excitation(ops, ground_motion, pat, False)
            analysis_objects(ops, os_tol, ("NewmarkExplicit", GAMMA), "Transient")
            ops.algorithm("Linear")
            initial_acceleration(ops, ground_motion)
        except BaseException:
            self.close()
            raise
        self.ops, self.h, self.n = ops, ground_motion.dt, 0
        self.nodes = [iso.node for iso in self.isolators]

    def predict(self) -> tuple[list[float], list[float]]:
        """Each isolator's displacement [m] and velocity [m/s] relative to the ground at the
        next step: ``u + h v + h^2 a / 2``, ``v + h a`` (the ground nodes are fixed)."""
        o, h = self.ops, self.h
        hh = 0.5 * h * h
        u, v = [], []
        for n in self.nodes:
            d, vel, a = o.nodeDisp(n, 1), o.nodeVel(n, 1), o.nodeAccel(n, 1)
            u.append(d + h * vel + hh * a)
            v.append(vel + h * a)
        return u, v

    def step(self, forces: Sequence[float]) -> None:
        """The next step with each isolator's bearing force [N] at :meth:`predict`."""
        o = self.ops
        for tag, f in zip(self.par, forces, strict=True):
            o.updateParameter(tag, -float(f))
        if o.analyze(1, self.h) != 0:
            said = opensees_said()
            raise ConvergenceError(f"OpenSees' explicit step at t = {(self.n + 1) * self.h:.4g} s"
                                   + (f" ({said})" if said else ""), 1, float("nan"))
        self.n += 1

    def close(self) -> None:
        with contextlib.suppress(Exception):
            opensees().wipe()
        self._log.close()


__all__ = ["ExplicitModel", "explicit_limit", "model_isolators"]
