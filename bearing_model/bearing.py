"""The stateful VFS bearing: the one shell around the pure element (:mod:`bearing_model.element`)
that the twin, the simulated rig, analyses and the pythonfmu FMU run, on the reference
:func:`~bearing_model.element.trial` or on its compiled copy (:mod:`bearing_model.fast`).

SI units: displacements [m], velocities [m/s], forces [N] (the bearing's resisting force), the
vertical load W [N] positive in compression.
"""

from __future__ import annotations

from typing import Any

from . import fast
from .element import Inputs, Params, Response, State, advance, trial
from .errors import BearingSpecError, InputError
from .spec import BearingSpec

#: the engines of :class:`VFSBearing`
ENGINES = ("auto", "kernel", "python")


class VFSBearing:
    """Stateful VFS bearing (trial/commit/revert like an OpenSees element): the one stateful
    shell of the element, for the twin, the simulated rig, analyses and the pythonfmu FMU.

    ``weight`` [N] is the nominal vertical load: it sets k_init from the activation displacement
    and is the default ``W`` of :meth:`set_trial`. ``vertical="displacement"`` makes the vertical
    load follow the vertical deformation ``uz`` (Eq. 2.30-2.32, needs ``vertical.k_compression``).
    ``engine``: ``"python"`` the reference :func:`trial`; ``"kernel"`` its compiled copy
    (:class:`bearing_model.fast.Kernel`, the same equations to ~1e-15, a few times cheaper per
    step; :class:`~bearing_model.errors.KernelUnavailable` when it is not built, an
    :class:`~bearing_model.errors.InputError` when it does not apply to this bearing);
    ``"auto"`` the kernel when it is built and applies, else the reference (the twin, the
    simulated rig and the pythonfmu FMU run it). The default is the reference: a result then
    does not depend on whether the extension was built. :attr:`engine` says which one runs.
    """

    def __init__(
        self,
        spec: BearingSpec,
        weight: float | None = None,
        *,
        k_init: float | None = None,
        vertical: str = "load",
        engine: str = "python",
    ) -> None:
        if k_init is None:
            if weight is None and spec.k_init is None:
                raise BearingSpecError("weight", "a nominal weight is needed to derive k_init")
            k_init = spec.k_initial(weight if weight is not None else 0.0)
        self._setup(Params(spec, k_init, vertical), weight, engine)

    @classmethod
    def from_params(cls, params: Params, weight: float | None = None, *,
                    engine: str = "python") -> VFSBearing:
        """A bearing running already compiled parameters (e.g. the multi-linear model of
        :func:`bearing_model.multilinear.multilinear_params`)."""
        el = cls.__new__(cls)
        el._setup(params, weight, engine)
        return el

    def _setup(self, params: Params, weight: float | None, engine: str) -> None:
        if engine not in ENGINES:
            raise InputError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}",
                             field="engine")
        self.spec = params.spec
        self.weight = weight
        self.params = params
        self._start = State(law=params.law0)
        self._committed = self._start
        self._trial: State | None = None
        self.response: Response | None = None
        self._kernel: Any = None
        if engine != "python":
            if engine == "kernel" or fast.applicable(params):
                self._kernel = fast.Kernel(params)  # KernelUnavailable / InputError: say why
        self.engine = "python" if self._kernel is None else "kernel"

    @property
    def k_init(self) -> float:
        return self.params.ke

    def set_trial(
        self,
        ux: float,
        uy: float = 0.0,
        vx: float = 0.0,
        vy: float = 0.0,
        W: float | None = None,
        uz: float | None = None,
        dt: float = 0.0,
    ) -> Response:
        """Trial response at the given slider displacement [m], velocity [m/s] and vertical load
        [N] (default: the nominal weight), ``dt`` [s] after the last commit (a heating friction
        law such as ``ptv`` needs it; 0 = no time passes). Depends only on the committed
        state."""
        if W is None:
            W = self.weight if self.weight is not None else 0.0
        if self._kernel is not None:
            resp, self._trial = self._kernel.trial(self._committed, ux, uy, vx, vy, W, uz, dt)
        else:
            resp, self._trial = trial(self.params, self._committed, ux, uy, vx, vy, W, uz, dt)
        self.response = resp
        return resp

    def advance(self, u0: Inputs, u1: Inputs, h: float, n: int = 1) -> Response:
        """One communication step (:func:`advance`: from inputs ``u0`` to ``u1``, each
        ``(ux, uy, vx, vy, W)``, in ``n`` sub-steps over ``h`` [s]), committed; the response at
        ``u1``. An error raises and leaves the committed state as it was (no partial step)."""
        if self._kernel is not None:
            resp, st = self._kernel.advance(self._committed, u0, u1, h, n)
        else:
            resp, st = advance(self.params, self._committed, u0, u1, h, n)
        self._committed, self._trial, self.response = st, None, resp
        return resp

    def commit(self) -> None:
        """Accept the last trial as the new committed state."""
        if self._trial is not None:
            self._committed = self._trial
            self._trial = None

    def revert_to_last_commit(self) -> None:
        self._trial = None
        self.response = None

    def revert_to_start(self) -> None:
        self._committed = self._start
        self._trial = None
        self.response = None

    @property
    def committed(self) -> State:
        return self._committed

    def get_state(self) -> dict[str, Any]:
        """Committed state as a plain JSON-serialisable dict (k_init included)."""
        return {"committed": self._committed.to_dict(), "k_init": self.params.ke}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state`; discards any trial."""
        if not isinstance(state, dict) or "committed" not in state:
            raise InputError("element state must be a dict with key 'committed'", field="state")
        self._committed = State.from_dict(state["committed"])
        self._trial = None
        self.response = None


class UniaxialVFS:
    """Unidirectional form (one horizontal component), in the style of an OpenSees
    UniaxialMaterial; shares the code path of the bi-directional element with uy = 0."""

    def __init__(self, spec: BearingSpec, weight: float, **kw: Any) -> None:
        self._el = VFSBearing(spec, weight, **kw)

    def set_trial_strain(self, u: float, v: float = 0.0, W: float | None = None) -> Response:
        return self._el.set_trial(u, 0.0, v, 0.0, W)

    @property
    def stress(self) -> float:
        assert self._el.response is not None
        return self._el.response.Fx

    @property
    def tangent(self) -> float:
        assert self._el.response is not None
        return self._el.response.kxx

    def commit_state(self) -> None:
        self._el.commit()

    def revert_to_last_commit(self) -> None:
        self._el.revert_to_last_commit()

    def revert_to_start(self) -> None:
        self._el.revert_to_start()

    def get_state(self) -> dict[str, Any]:
        return self._el.get_state()

    def set_state(self, state: dict[str, Any]) -> None:
        self._el.set_state(state)
