"""The structure of a hybrid test (docs/hybrid.md, "The structure"): one interface, the
:class:`Stepper`, that :class:`~rig_bridge.hybrid.bridge.HybridCore` drives once per rig tick,
and its three kinds, chosen by ``vfs hybrid --structure``'s file:

- the stick JSON of ``vfs analyze`` (:class:`StickStructure`): the shear building on
  ``n_bearings`` bearings of a rigid slab, explicit Newmark (:mod:`.scheme`);
- an FMU or an SSP system (:class:`FmuStructure`): the structure FMU stepped through the
  co-simulation master's :class:`fmu_src.master.Driven`, the force measured on the rig into
  the input its bearing feeds, the record into its input ``ag_x``;
- an openseespy model file (:class:`OpenSeesStructure`): the model of ``vfs cosim --opensees``
  (:func:`bearing_model.analysis.opensees_cosim.load_model`), one explicit Newmark step per
  tick (:class:`~bearing_model.analysis.opensees_cosim.ExplicitModel`), the bearings' forces
  as loads at the isolator nodes: the tested one (isolator 0) measured on the rig, the others
  twins (:func:`rig_bridge.twin.element`) at their nodes' displacements.

Every kind is explicit in the force: the measured force of tick ``j`` (at the displacement
commanded for ``j``) completes step ``j`` and gives the displacement of step ``j + 1``, the
next target, before the rig is asked for the force there. SI units (m, s, N, J).

The monolithic reference of the summary: the stick's ``run_analysis``; for an FMU the
co-simulation of the same system with the model bearing as the VFS bearing FMU
(:func:`fmu_src.master.run_system`, the iterated scheme, as ``vfs cosim --scheme iterated``);
for OpenSees :func:`~bearing_model.analysis.opensees_cosim.cosim_opensees` (``vfs cosim
--opensees``).
"""

from __future__ import annotations

import atexit
import math
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from bearing_model.analysis.groundmotion import GroundMotion
from bearing_model.analysis.structure import Structure, load_structure
from bearing_model.spec import BearingSpec

from ..errors import RigError
from ..twin import element
from .scheme import ENERGY_TERMS, Building, ExplicitNewmark, stability_limit

#: the energy terms an external structure cannot give (only the bearing's work is known)
_NAN_ENERGIES = (math.nan,) * len(ENERGY_TERMS)


class Stepper(Protocol):
    """The structure as the hybrid core steps it (one step ``h`` of record time per tick)."""

    def target(self) -> float:
        """The tested bearing's displacement [m] at the next step (explicit: known before
        the rig is asked for the force there)."""

    def target_velocity(self) -> float:
        """Its velocity [m/s of record time] there (the twin's, predicted)."""

    def advance(self, j: int, r: float) -> None:
        """Complete step ``j`` (>= 1) with the tested bearing's force ``r`` [N] measured at
        :meth:`target`; afterwards :meth:`target` is that of step ``j + 1``."""

    def levels(self) -> list[float]:
        """Displacements [m] logged per step (``/hybrid/state`` ``u_floors``)."""

    def energies(self) -> tuple[float, ...]:
        """:data:`~rig_bridge.hybrid.scheme.ENERGY_TERMS` [J]; NaN where not available."""

    def close(self) -> None:
        """Free what the stepper holds (an FMU instance, the OpenSees domain)."""


@dataclass
class Reference:
    """The monolithic reference: ``history`` with ``ux`` [m] of the tested bearing per step
    (and for the stick ``E_input``, ``E_bearing`` [J]), and what it is."""

    history: Mapping[str, Any]
    what: str


class HybridStructure:
    """A structure kind: its bearings (``n_bearings``, the rig's load ``weight_per_bearing``
    [N]), its :class:`Stepper` per run, its reference, its stability check."""

    kind = ""
    name = ""
    n_bearings = 1
    weight_per_bearing = 0.0
    integrator = ""

    def stepper(self, spec: BearingSpec, h: float, ag: np.ndarray, kernel: bool = True
                ) -> Stepper:
        raise NotImplementedError

    def reference(self, spec: BearingSpec, gm: GroundMotion) -> Reference:
        raise NotImplementedError

    def stability(self, spec: BearingSpec, h: float) -> tuple[float, float]:
        """``(omega_max [rad/s], h_max [s])`` of the explicit scheme; (NaN, inf) where no
        limit is computed (the rehearsal is the check: :func:`check_rehearsal`)."""
        return math.nan, math.inf

    def describe(self) -> dict[str, Any]:
        """For the log's ``hybrid`` metadata and the protocol's description."""
        return {"kind": self.kind, "name": self.name}


# -- the stick model ------------------------------------------------------------------------


class StickStepper:
    """:class:`~rig_bridge.hybrid.scheme.ExplicitNewmark` as a :class:`Stepper`: the tested
    bearing's force counts ``n_bearings`` times (the rigid slab)."""

    def __init__(self, building: Building, h: float, ag: np.ndarray) -> None:
        self.sch = ExplicitNewmark(building, h, float(ag[0]))
        self.ag = ag

    def target(self) -> float:
        return self.sch.predict()[0]

    def target_velocity(self) -> float:
        return self.sch.predicted_velocity()[0]

    def advance(self, j: int, r: float) -> None:
        self.sch.complete(float(self.ag[j]), r)

    def levels(self) -> list[float]:
        return self.sch.d

    def energies(self) -> tuple[float, ...]:
        return self.sch.energies()

    def close(self) -> None:
        pass


class StickStructure(HybridStructure):
    """The stick JSON of ``vfs analyze`` on ``n_bearings`` identical bearings."""

    kind = "stick"
    integrator = "explicit Newmark (beta 0, gamma 1/2)"

    def __init__(self, structure: Structure, spec: BearingSpec) -> None:
        self.structure = structure
        self.building = Building.of(structure, spec)
        self.name = structure.name
        self.n_bearings = self.building.n_bearings
        self.weight_per_bearing = self.building.weight_per_bearing

    def stepper(self, spec: BearingSpec, h: float, ag: np.ndarray, kernel: bool = True
                ) -> Stepper:
        return StickStepper(self.building, h, ag)

    def reference(self, spec: BearingSpec, gm: GroundMotion) -> Reference:
        from bearing_model.analysis import run_analysis

        ref = run_analysis(spec, gm, None, self.structure, vertical=False, bidirectional=False)
        return Reference(ref.history, "vfs analyze --structure (run_analysis)")

    def stability(self, spec: BearingSpec, h: float) -> tuple[float, float]:
        return stability_limit(self.building, float(spec.k_initial(self.weight_per_bearing)))

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "structure": self.structure.to_dict()}


# -- an FMU or an SSP system ----------------------------------------------------------------

#: the structure's connectors by their bearing-side names (the VFSBuilding.ssp convention,
#: docs/couple-your-structure.md): the bearing's inputs ux, vx, W from the structure, its
#: output Fx to it
_FROM_STRUCTURE = ("ux", "vx", "W")
_TO_STRUCTURE = "Fx"
#: the structure's input taking the record [m/s^2]
AG_INPUT = "ag_x"


class ExternalStepper:
    """What an external structure's stepper (FMU, OpenSees) shares: the tested bearing's work
    ``E_bearing`` [J] (trapezoidal, counted ``count`` times), the only energy term it gives."""

    u = r = E_bearing = 0.0

    def work(self, u1: float, r1: float, count: float = 1.0) -> None:
        """The step to displacement ``u1`` [m] with the force ``r1`` [N] there."""
        self.E_bearing += count * (u1 - self.u) * 0.5 * (self.r + r1)
        self.u, self.r = u1, r1

    def energies(self) -> tuple[float, ...]:
        out = list(_NAN_ENERGIES)
        out[ENERGY_TERMS.index("E_bearing")] = self.E_bearing
        return tuple(out)


class FmuStepper(ExternalStepper):
    """The structure FMU stepped once per tick (:class:`fmu_src.master.Driven`): over step
    ``[t_j, t_j+1]`` its force input is the force of tick ``j`` (held: the force known at the
    step's start, as explicit Newmark's), its ``ag_x`` the record, linear across the step. The
    outputs at ``t_j+1`` are the next target. Energies: only the bearing's work."""

    def __init__(self, model: FmuStructure, h: float, ag: np.ndarray) -> None:
        from fmu_src.master import Driven

        self.h, self.ag, self.nb = h, ag, float(model.n_bearings)
        ins = [model.force_input] + ([AG_INPUT] if model.has_ag else [])
        self._ag = model.has_ag
        self.fmu = Driven(model.component, ins, [model.outputs["ux"], model.outputs["vx"]],
                          [0.0, float(ag[0])][:len(ins)])
        self._step(0, 0.0)

    def _step(self, j: int, r: float) -> None:
        f = self.nb * r
        now, end = [f], [f]
        if self._ag:
            k = min(j + 1, self.ag.size - 1)
            now.append(float(self.ag[j]))
            end.append(float(self.ag[k]))
        self._next = self.fmu.step(j * self.h, self.h, now, end)

    def target(self) -> float:
        return float(self._next[0])

    def target_velocity(self) -> float:
        return float(self._next[1])

    def advance(self, j: int, r: float) -> None:
        self.work(float(self._next[0]), r, self.nb)
        self._step(j, r)

    def levels(self) -> list[float]:
        return [self.u]

    def close(self) -> None:
        self.fmu.close()


_TEMP: list[str] = []


def _remove_temp() -> None:
    for p in _TEMP:
        shutil.rmtree(p, ignore_errors=True)


def _temp_dir() -> Path:
    d = tempfile.mkdtemp(prefix="vfs_hybrid_")
    if not _TEMP:
        atexit.register(_remove_temp)
    _TEMP.append(d)
    return Path(d)


def bearing_fmu(given: str | Path | None = None) -> Path:
    """The native VFS bearing FMU (FMI 2) the reference bakes the model bearing into:
    ``given``, else ``vfs fmu build``'s ``dist/native/fmi2/VFSBearing.fmu``, else the
    package's prebuilt one."""
    from fmu_src.builder import default_dest, packaged_template

    if given is not None:
        if not Path(given).is_file():
            raise RigError(f"--bearing-fmu: {given}: no such file")
        return Path(given)
    p = default_dest() / "native" / "fmi2" / "VFSBearing.fmu"
    found = p if p.is_file() else packaged_template(2)
    if found is None:
        raise RigError(f"--structure: the reference co-simulation needs the native VFS bearing "
                       f"FMU ({p}): run vfs fmu build, or give --bearing-fmu")
    return found


class FmuStructure(HybridStructure):
    """A structure FMU (``.fmu``), or an SSP system (``.ssp``/``.ssd``) of a structure FMU and
    the bearing under test (the component ``bearing``; its connections name the structure's
    connectors). One bearing per force input: ``n_bearings`` 1, the rig carries the structure's
    ``W``. Parameters: the SSP's, then ``params``."""

    kind = "fmu"
    integrator = "the structure FMU's own, force held over the step (explicit coupling)"

    def __init__(self, path: str | Path, params: Mapping[str, Any] | None = None,
                 bearing_component: str = "bearing", bearing_fmu: str | Path | None = None
                 ) -> None:
        try:
            import fmpy  # noqa: F401 - of the fmu extra
        except ImportError:
            raise RigError(f"--structure {path}: a structure FMU needs fmpy (pip install "
                           "'vfs-twin[fmu]')") from None
        from fmu_src.master import Driven
        from fmu_src.ssp import SspError, open_system
        from fmu_src.system import Component, CoSimError

        p = Path(path)
        self.path = p
        self.name = p.stem
        self.bearing_fmu = bearing_fmu
        outputs = {v: v for v in _FROM_STRUCTURE}
        force = _TO_STRUCTURE
        if p.suffix.lower() == ".fmu":
            comp = Component("structure", str(p), dict(params or {}))
            self.bearing_name = "bearing"
        else:
            d = _temp_dir()
            try:
                with open_system(p) as system:  # the FMU copied out: it outlives the block
                    comps = {c.name: c for c in system.components}
                    conns = system.connections
                    if bearing_component not in comps or len(comps) != 2:
                        raise RigError(
                            f"--structure {p}: a hybrid test takes a system of two components, "
                            f"the structure and the bearing under test named "
                            f"'{bearing_component}' (it has {', '.join(comps) or 'none'})")
                    (sname,) = [n for n in comps if n != bearing_component]
                    src = Path(comps[sname].source)
                    local = d / src.name
                    shutil.copy2(src, local)
            except SspError as exc:
                raise RigError(f"--structure {p}: {exc}") from None
            comp = Component(sname, str(local), {**comps[sname].params, **(params or {})})
            self.bearing_name = bearing_component
            for c in conns:
                if c.start == sname and c.end == bearing_component and c.end_var in outputs:
                    outputs[c.end_var] = c.start_var
                elif c.start == bearing_component and c.start_var == _TO_STRUCTURE:
                    force = c.end_var
        self.component, self.outputs, self.force_input = comp, outputs, force
        try:
            probe = Driven(comp, [force], [outputs["W"]], [0.0])
        except (CoSimError, KeyError, ValueError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            raise RigError(f"--structure {p}: {msg}") from None
        try:
            W = float(probe.values[0])
            self.has_ag = AG_INPUT in probe.unit.vars and \
                probe.unit.vars[AG_INPUT].causality == "input"
        finally:
            probe.close()
        if not self.has_ag:
            raise RigError(f"--structure {p}: the structure FMU has no input {AG_INPUT} [m/s2] "
                           "for the record")
        if not (W > 0 and math.isfinite(W)):
            raise RigError(f"--structure {p}: its output {outputs['W']} (the bearing's vertical "
                           f"load) is {W:g} N; it must be > 0")
        self.weight_per_bearing = W

    def stepper(self, spec: BearingSpec, h: float, ag: np.ndarray, kernel: bool = True
                ) -> Stepper:
        from fmu_src.system import CoSimError

        try:
            return FmuStepper(self, h, ag)
        except CoSimError as exc:
            raise RigError(f"--structure {self.path}: {exc}") from None

    def reference(self, spec: BearingSpec, gm: GroundMotion) -> Reference:
        """The co-simulation of the structure on the VFS bearing FMU with the model bearing
        baked in (``vfs fmu bake``), the iterated scheme, the record into ``ag_x``: ``vfs cosim
        --scheme iterated`` of the system (:func:`fmu_src.master.run_system`)."""
        from bearing_model.spec import save_bearing
        from fmu_src.bake import bake
        from fmu_src.system import Component, Connection, CoSimError, run_system

        d = _temp_dir()
        save_bearing(spec, d / "bearing.json")
        fmu = bake(spec, bearing_fmu(self.bearing_fmu), d / "VFSBearing.fmu",
                   str(d / "bearing.json"))
        s, b = self.component.name, self.bearing_name
        o = self.outputs
        comps = [self.component, Component(b, str(fmu), {})]
        conns = [Connection(s, o[v], b, v) for v in _FROM_STRUCTURE] + [
            Connection(b, _TO_STRUCTURE, s, self.force_input)]
        t, ag = gm.t, np.asarray(gm.ag_x, dtype=float)
        try:
            r = run_system(comps, conns, stop=float(t[-1]), h=gm.dt, scheme="iterated",
                           fixed_step=True, tol=1e-9, tol_scale=lambda v: v[f"{s}.{o['W']}"],
                           record=[f"{s}.{o['ux']}"],
                           signals={(s, AG_INPUT): lambda x: float(np.interp(x, t, ag))})
        except CoSimError as exc:
            raise RigError(f"--structure {self.path}: the reference co-simulation: {exc}"
                           ) from None
        return Reference({"ux": r.column(f"{s}.{o['ux']}")},
                         "vfs cosim --scheme iterated (the structure FMU on the VFS bearing FMU)")

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "fmu": str(self.path), "component": self.component.name,
                "params": {k: str(v) for k, v in self.component.params.items()}}


# -- an OpenSees model ----------------------------------------------------------------------


class OpenSeesStepper(ExternalStepper):
    """The OpenSees model stepped explicitly (:class:`~bearing_model.analysis.opensees_cosim.
    ExplicitModel`): at tick ``j`` the loads at the isolator nodes are the bearings' forces at
    their displacements of step ``j`` (the tested one measured, the others twins at their
    targets), one step ``j - 1 -> j`` completes step ``j``, and the predictor gives ``j + 1``.
    Energies: only the tested bearing's work is tracked (NaN otherwise)."""

    def __init__(self, model: OpenSeesStructure, spec: BearingSpec, h: float, ag: np.ndarray,
                 kernel: bool) -> None:
        from bearing_model.analysis.opensees_explicit import ExplicitModel

        self.m = ExplicitModel(model.path, spec, GroundMotion(h, ag))
        isos = self.m.isolators
        self.twins = [element(iso.spec, float(iso.W or 0.0), kernel) for iso in isos[1:]]
        self.W = [float(iso.W or 0.0) for iso in isos]
        self.nb = len(isos)
        self._pred = self.m.predict()

    def target(self) -> float:
        return self._pred[0][0]

    def target_velocity(self) -> float:
        return self._pred[1][0]

    def advance(self, j: int, r: float) -> None:
        u, v = self._pred
        forces = [r]
        for i, tw in enumerate(self.twins, start=1):
            forces.append(float(tw.set_trial(u[i], 0.0, v[i], 0.0, self.W[i]).Fx))
            tw.commit()
        self.m.step(forces)
        self.work(u[0], r)
        self._pred = self.m.predict()

    def levels(self) -> list[float]:
        return list(self._pred[0])

    def close(self) -> None:
        self.m.close()


class OpenSeesStructure(HybridStructure):
    """An openseespy model file of ``vfs cosim --opensees`` (2-D): isolator 0 is the bearing
    under test, the others twins; the rig carries isolator 0's ``W``."""

    kind = "opensees"
    integrator = "OpenSees NewmarkExplicit (gamma 1/2), the bearing forces as nodal loads"

    def __init__(self, path: str | Path, spec: BearingSpec) -> None:
        from bearing_model.analysis.opensees_explicit import model_isolators
        from bearing_model.errors import VFSError

        self.path = Path(path)
        self.name = self.path.stem
        try:
            ndm, isos, weight = model_isolators(self.path, spec)
        except VFSError as exc:
            raise RigError(f"--structure {self.path}: {exc}") from None
        if ndm != 2:
            raise RigError(f"--structure {self.path}: a hybrid test is uni-directional (x): a "
                           f"2-D model (-ndm 2), not {ndm}-D")
        self.n_bearings = len(isos)
        self.weight_per_bearing = float(isos[0].W or 0.0)
        self.isolators = isos
        self.model_weight = weight  # g x the model's mass [N]

    def stepper(self, spec: BearingSpec, h: float, ag: np.ndarray, kernel: bool = True
                ) -> Stepper:
        return OpenSeesStepper(self, spec, h, ag, kernel)

    def reference(self, spec: BearingSpec, gm: GroundMotion) -> Reference:
        from bearing_model.analysis.opensees_cosim import cosim_opensees

        res = cosim_opensees(self.path, spec, gm)
        return Reference({"ux": res.history["ux_1"]},
                         "vfs cosim --opensees (cosim_opensees, iterated)")

    def stability(self, spec: BearingSpec, h: float) -> tuple[float, float]:
        from bearing_model.analysis.opensees_explicit import explicit_limit

        wmax = explicit_limit(self.path, spec)
        return wmax, (2.0 / wmax if wmax > 0 else math.inf)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "model": str(self.path), "n_isolators": self.n_bearings}


def load_hybrid_structure(source: Any, spec: BearingSpec,
                          params: Mapping[str, Any] | None = None,
                          bearing_fmu: str | Path | None = None) -> HybridStructure:
    """The structure of ``--structure``: a :class:`HybridStructure` as is; a
    :class:`~bearing_model.analysis.structure.Structure` or a mapping (the stick); a path by
    its suffix: ``.fmu``, ``.ssp``, ``.ssd`` (:class:`FmuStructure`), ``.py`` (an OpenSees
    model), else the stick JSON. ``params``: the structure FMU's parameters, ``bearing_fmu``
    the native VFS bearing FMU of its reference (:func:`bearing_fmu`; FMU only)."""
    if isinstance(source, HybridStructure):
        return source
    suffix = Path(str(source)).suffix.lower() if isinstance(source, (str, Path)) else ""
    if (params or bearing_fmu) and suffix not in (".fmu", ".ssp", ".ssd"):
        raise RigError(f"{'--set' if params else '--bearing-fmu'}: only with a structure FMU or "
                       "SSP (--structure X.fmu)")
    if suffix in (".fmu", ".ssp", ".ssd"):
        if not Path(str(source)).is_file():
            raise RigError(f"--structure: {source}: no such file")
        return FmuStructure(source, params, bearing_fmu=bearing_fmu)
    if suffix == ".py":
        return OpenSeesStructure(source, spec)
    st = source if isinstance(source, Structure) else load_structure(source)
    return StickStructure(st, spec)


def check_rehearsal(peak: float, reference_peak: float, kind: str) -> None:
    """The stability check of an external structure's explicit coupling: the rehearsal with
    the model as the specimen must stay within twice the reference's peak (a diverging
    coupling grows without bound); RigError otherwise (nothing is sent)."""
    if not (math.isfinite(peak) and peak <= 2.0 * reference_peak + 1e-6):
        raise RigError(f"the explicit coupling with the {kind} structure is unstable at this "
                       f"step: the rehearsal's peak {peak:.4g} m against the reference's "
                       f"{reference_peak:.4g} m (raise the rate or the time scale)")


__all__ = ["AG_INPUT", "ExternalStepper", "FmuStepper", "FmuStructure", "HybridStructure",
           "OpenSeesStepper", "OpenSeesStructure", "Reference", "StickStepper", "StickStructure",
           "Stepper", "bearing_fmu", "check_rehearsal", "load_hybrid_structure"]
