"""Example structure FMU for co-simulation with VFSBearing: a base-isolated shear building.

A base mass ``m_base`` on the isolator and ``n_stories`` (0..10) uniform stories above it
(story mass ``story_mass`` [kg], story shear stiffness ``story_stiffness`` [N/m], stiffness-
proportional damping giving ``damping_ratio`` in the first fixed-base mode), moving in x and y
(uncoupled, identical). Degrees of freedom are displacements relative to the ground; the base
displacement/velocity is the isolator's deformation, output as ``ux, uy, vx, vy``; ``W`` is the
constant total weight g (m_base + n m). Equation per direction::

    M a + C v + K u = -M 1 ag(t) - e_b F(t)

with F the bearing's resisting force (inputs ``Fx``/``Fy``) acting on the base mass.

Ground acceleration ag [m/s^2] = built-in harmonic pulse (``pulse_amplitude_x/_y``,
``pulse_period``, ``pulse_cycles``, ``pulse_phase_y``) + a record from ``ground_motion_file``
(CSV with header ``t,ag_x[,ag_y]``, m/s^2, scaled by ``ground_motion_scale``) + the inputs
``ag_x``/``ag_y``.

Step semantics (FMI 2.0 sec. 4.1, as VFSBearing): the inputs set before ``fmi2DoStep(t, h)``
are the values at t, the start of the step; across the step they are held, or extrapolated
linearly with the derivatives set by fmi2SetRealInputDerivatives (order 1, for that step:
``canInterpolateInputs``). The built-in and recorded ground motion is evaluated at both ends of
the step. The linear system is integrated exactly for such piecewise-linear inputs (matrix
exponential with a first-order hold, cached per step size).

No I/O in ``__init__`` (the builder instantiates the class); the file is read at the end of
initialization.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from _vfs_slave import CSV_ALIASES, G, Slave, Var, units, xy
from pythonfmu import Integer, String

INPUTS = (
    *xy("F", "N", "bearing resisting force on the base mass, {x} (VFSBearing.F{x})"),
    *xy("ag_", "m/s2", "additional ground acceleration"),
)
OUTPUTS = (
    *xy("u", "m", "isolator displacement (base relative to ground)"),
    *xy("v", "m/s", "isolator velocity (base relative to ground)"),
    *xy("a", "m/s2", "absolute acceleration of the base mass"),
    *xy("roof_u", "m", "top-story displacement relative to the ground"),
    Var("W", "N", "vertical load on the isolator (total weight g (m_base + n_stories "
                  "story_mass)), compression positive; valid from instantiation",
        start=None),  # a property of the parameters
)
#: the parameters (fixed; held in the slave's ``_p``)
PARAMETERS = (
    Var("m_base", "kg", "base (isolation level) mass", start=1.0e5),
    Var("n_stories", "", "number of stories above the base (0 = rigid mass, max 10)", Integer,
        3),
    Var("story_mass", "kg", "mass of each story", start=1.0e5),
    Var("story_stiffness", "N/m", "shear stiffness of each story", start=1.25e8),
    Var("damping_ratio", "1", "damping ratio of the first fixed-base mode "
                              "(stiffness-proportional)", start=0.02),
    Var("damping_period", "s", "period whose circular frequency sets the stiffness-"
                               "proportional damping (0: first fixed-base mode)", start=0.0),
    Var("pulse_amplitude_x", "m/s2", "built-in harmonic ground acceleration amplitude, x",
        start=0.0),
    Var("pulse_amplitude_y", "m/s2", "built-in harmonic ground acceleration amplitude, y",
        start=0.0),
    Var("pulse_period", "s", "period of the built-in harmonic ground acceleration", start=1.0),
    Var("pulse_cycles", "1", "number of cycles of the built-in ground acceleration", start=3.0),
    Var("pulse_phase_y", "rad", "phase of the y ground acceleration relative to x",
        start=math.pi / 2),
    Var("ground_motion_file", "", "CSV ground-motion record t,ag_x[,ag_y] in m/s^2 "
                                  "(empty: none)", String, ""),
    Var("ground_motion_scale", "1", "scale factor of the ground-motion record", start=1.0),
)
UNITS = units(INPUTS, OUTPUTS, PARAMETERS)

_INPUTS = tuple(v.name for v in INPUTS)
#: outputs that are the time derivatives of others (build.py writes the ``derivative``
#: attribute): the isolator velocity of the displacement
DERIVATIVES = {"vx": "ux", "vy": "uy"}


def shear_building_matrices(
    m_base: float,
    n_stories: int,
    story_mass: float,
    story_stiffness: float,
    damping_ratio: float,
    damping_period: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass [kg], damping [N s/m] and stiffness [N/m] matrices; DOF 0 is the base mass.

    Damping is stiffness-proportional on the story springs, C = a1 K, a1 = 2 zeta / omega with
    omega = 2 pi / damping_period, or (damping_period = 0) the first fixed-base circular frequency
    of the superstructure. Same as bearing_model.analysis.structure's
    ``{"type": "stiffness", "ratio": zeta, "period": T}``.
    """
    n = 1 + n_stories
    M = np.diag([m_base] + [story_mass] * n_stories).astype(float)
    K = np.zeros((n, n))
    for s in range(1, n):
        k = story_stiffness
        K[s - 1, s - 1] += k
        K[s, s] += k
        K[s - 1, s] -= k
        K[s, s - 1] -= k
    C = np.zeros((n, n))
    if n_stories > 0 and damping_ratio > 0 and damping_period > 0:
        C = (2.0 * damping_ratio * damping_period / (2.0 * math.pi)) * K
    elif n_stories > 0 and damping_ratio > 0:
        Kf = K[1:, 1:]
        Mf = M[1:, 1:]
        w2 = np.linalg.eigvals(np.linalg.solve(Mf, Kf)).real
        w1 = math.sqrt(max(float(np.min(w2)), 1e-30))
        C = (2.0 * damping_ratio / w1) * K
    return M, C, K


def discrete_foh(
    A: np.ndarray, B: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of x' = A x + B w for w linear across a step of size h:
    x1 = Phi x0 + G0 w0 + G1 w1."""
    from scipy.linalg import expm

    n, m = B.shape
    Z = np.zeros((n + 2 * m, n + 2 * m))
    Z[:n, :n] = A * h
    Z[:n, n:n + m] = B * h
    Z[n:n + m, n + m:] = np.eye(m)
    E = expm(Z)
    Phi = E[:n, :n]
    Gam1 = E[:n, n:n + m]  # integral of Phi(s) B
    Gam2 = E[:n, n + m:]  # integral weighted by (1 - s/h)... for the ramp part
    G1 = Gam2
    G0 = Gam1 - Gam2
    return Phi, G0, G1


class ShearBuilding(Slave):
    """Base-isolated n-story shear building (x and y), co-simulation partner of VFSBearing."""

    description = (
        "Base mass plus n-story shear building (x, y), relative to the ground; inputs bearing "
        "forces Fx, Fy and ground acceleration; outputs isolator displacement/velocity and "
        "weight W. Exact integration for piecewise-linear inputs. SI units."
    )
    inputs = INPUTS  # attributes Fx, Fy, ag_x, ag_y
    outputs = OUTPUTS  # attributes ux ... roof_uy, the property W
    parameters = PARAMETERS
    interpolated_inputs = _INPUTS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._sys: Any = None
        self._cache: dict[float, Any] = {}
        self._x: np.ndarray | None = None  # state [u_x(n), v_x(n)] and [u_y(n), v_y(n)]
        self._y: np.ndarray | None = None
        self._w_prev = (0.0, 0.0, 0.0, 0.0)  # Fx, Fy, agx_total, agy_total at the end of the
        # last step (the outputs ax, ay are computed from them)
        self._record: Any = None

    # -- model -----------------------------------------------------------------------------
    def _build(self) -> None:
        p = self._p
        n = p["n_stories"]
        if not (isinstance(n, int) and 0 <= n <= 10):
            self._fail(f"parameter n_stories: must be an integer 0..10, got {n!r}")
        for k in ("m_base", "story_mass", "story_stiffness", "pulse_period"):
            if not (p[k] > 0 and math.isfinite(p[k])):
                self._fail(f"parameter {k}: must be > 0, got {p[k]!r}")
        for k in ("damping_ratio", "pulse_cycles", "damping_period"):
            if not (p[k] >= 0 and math.isfinite(p[k])):
                self._fail(f"parameter {k}: must be >= 0, got {p[k]!r}")
        M, C, K = shear_building_matrices(
            p["m_base"], n, p["story_mass"], p["story_stiffness"], p["damping_ratio"],
            p["damping_period"],
        )
        nd = n + 1
        Minv = np.linalg.inv(M)
        A = np.zeros((2 * nd, 2 * nd))
        A[:nd, nd:] = np.eye(nd)
        A[nd:, :nd] = -Minv @ K
        A[nd:, nd:] = -Minv @ C
        B = np.zeros((2 * nd, 2))
        B[nd, 0] = -1.0 / p["m_base"]  # bearing force on the base mass
        B[nd:, 1] = -1.0  # ground acceleration
        self._sys = (A, B, nd, M, C, K)
        self._cache = {}
        self._record = None
        f = str(p["ground_motion_file"] or "").strip()
        if f:
            self._record = self._read_record(f)
        self._dirty = False

    def _read_record(self, path: str) -> Any:
        path = self._resource(path)
        try:
            data = np.genfromtxt(path, delimiter=",", names=True)
        except (OSError, ValueError) as exc:
            self._fail(f"parameter ground_motion_file ('{path}'): {exc}")
        # the header aliases of bearing_model.io (docs/input-files.md), case-insensitive
        data.dtype.names = tuple(CSV_ALIASES.get(n.lower(), n.lower())
                                 for n in data.dtype.names or ())
        names = data.dtype.names or ()
        if "t" not in names or "ag_x" not in names:
            self._fail(f"parameter ground_motion_file ('{path}'): needs columns t,ag_x[,ag_y]")
        t = np.atleast_1d(data["t"]).astype(float)
        ax = np.atleast_1d(data["ag_x"]).astype(float)
        ay = np.atleast_1d(data["ag_y"]).astype(float) if "ag_y" in names else np.zeros_like(t)
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(ax)) and np.all(np.isfinite(ay))):
            self._fail(f"parameter ground_motion_file ('{path}'): non-finite values")
        if t.size < 2 or not np.all(np.diff(t) > 0):
            self._fail(f"parameter ground_motion_file ('{path}'): time must increase")
        return t, ax, ay

    def ground_acceleration(self, t: float) -> tuple[float, float]:
        """Ground acceleration [m/s^2] from the pulse and the record at time t [s] (no inputs)."""
        p = self._p
        gx = gy = 0.0
        T = p["pulse_period"]
        if 0.0 <= t <= p["pulse_cycles"] * T:
            w = 2.0 * math.pi / T
            gx = p["pulse_amplitude_x"] * math.sin(w * t)
            gy = p["pulse_amplitude_y"] * math.sin(w * t + p["pulse_phase_y"])
        if self._record is not None:
            tr, ax, ay = self._record
            s = p["ground_motion_scale"]
            gx += s * float(np.interp(t, tr, ax, left=0.0, right=0.0))
            gy += s * float(np.interp(t, tr, ay, left=0.0, right=0.0))
        return gx, gy

    def _inputs(self, t: float) -> tuple[float, float, float, float]:
        self._finite(_INPUTS, (self.Fx, self.Fy, self.ag_x, self.ag_y))
        gx, gy = self.ground_acceleration(t)
        return self.Fx, self.Fy, self.ag_x + gx, self.ag_y + gy

    def _outputs(self, w: tuple[float, float, float, float]) -> None:
        A, B, nd, *_ = self._sys
        x, y = self._x, self._y
        assert x is not None and y is not None  # set at the end of initialization
        self.ux, self.vx = float(x[0]), float(x[nd])
        self.uy, self.vy = float(y[0]), float(y[nd])
        self.roof_ux, self.roof_uy = float(x[nd - 1]), float(y[nd - 1])
        # absolute base acceleration = relative acceleration + ground acceleration
        self.ax = float(A[nd] @ x + B[nd, 0] * w[0])
        self.ay = float(A[nd] @ y + B[nd, 0] * w[1])

    @property
    def W(self) -> float:
        """Vertical load on the isolator [N], compression positive: g (m_base + n story_mass)."""
        p = self._p
        return G * (p["m_base"] + p["n_stories"] * p["story_mass"])

    # -- FMI (entry points in Slave) --------------------------------------------------------
    def _exit_init(self) -> None:
        self._build()
        nd = self._sys[2]
        self._x = np.zeros(2 * nd)
        self._y = np.zeros(2 * nd)
        self._w_prev = self._inputs(0.0 if self._t0 is None else self._t0)
        self._outputs(self._w_prev)

    _t0: float | None = None

    def setup_experiment(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        self._t0 = start_time

    def _step(self, current_time: float, step_size: float) -> None:
        if self._dirty:
            self._build()
        if not (step_size > 0 and math.isfinite(step_size)):
            if step_size == 0:
                return
            self._fail(f"communication step size {step_size!r} is not > 0")
        # the inputs at t (as set) and at t + h (extrapolated with the derivatives set for
        # this step, else held); the ground motion of the parameters at both ends
        h = step_size
        w0 = self._inputs(current_time)
        d = self._take_derivatives(h)
        gx1, gy1 = self.ground_acceleration(current_time + h)
        w1 = (self.Fx + h * d.get("Fx", 0.0), self.Fy + h * d.get("Fy", 0.0),
              self.ag_x + h * d.get("ag_x", 0.0) + gx1, self.ag_y + h * d.get("ag_y", 0.0) + gy1)
        key = float(step_size)
        mats = self._cache.get(key)
        if mats is None:
            A, B = self._sys[0], self._sys[1]
            mats = discrete_foh(A, B, step_size)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = mats
        Phi, G0, G1 = mats
        self._x = Phi @ self._x + G0 @ np.array((w0[0], w0[2])) + G1 @ np.array((w1[0], w1[2]))
        self._y = Phi @ self._y + G0 @ np.array((w0[1], w0[3])) + G1 @ np.array((w1[1], w1[3]))
        self._w_prev = w1
        self._outputs(w1)

    # -- FMU state -------------------------------------------------------------------------
    def _save(self) -> dict[str, Any]:
        return {
            "params": dict(self._p),
            "inputs": [self.Fx, self.Fy, self.ag_x, self.ag_y],
            "x": None if self._x is None else self._x.tolist(),
            "y": None if self._y is None else self._y.tolist(),
            "w_prev": list(self._w_prev),
        }

    def _restore(self, state: dict[str, Any]) -> None:
        if state["params"] != self._p or self._sys is None:
            self._p.clear()
            self._p.update(state["params"])
            self._build()
        self.Fx, self.Fy, self.ag_x, self.ag_y = state["inputs"]
        self._x = None if state["x"] is None else np.array(state["x"], dtype=float)
        self._y = None if state["y"] is None else np.array(state["y"], dtype=float)
        self._w_prev = tuple(state["w_prev"])
        if self._x is not None:
            self._outputs(self._w_prev)
