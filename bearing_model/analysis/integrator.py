"""The time integrator shared by the analysis loops: Newmark constants, the sub-stepping driver,
the convergence rules and the energy bookkeeping.

Newmark constant average acceleration (gamma = 1/2, beta = 1/4) in displacements relative to the
ground. A loop (:mod:`.rigid`, :mod:`.stick`) describes its model by three functions and
:func:`march` steps it through the record:

- ``attempt(state, load1, h, c) -> (ok, state1, iterations, residual)``: Newton on one
  (sub)step of length ``h`` [s] with the Newmark constants ``c = newmark(h)``, from the converged
  ``state`` to the ground load ``load1`` at its end; the element holds the trial, ``state1`` is
  the last iterate (the converged one when ``ok``).
- ``work(state0, state1, load0, load1, energies) -> energies``: the energy increments of an
  accepted (sub)step added to the running totals (a tuple of floats, J).
- ``record(i, state, energies)``: store the converged step ``i``.

A step whose Newton iteration fails is retried as 2, 4, ... 2^max_subdivisions sub-steps (the
load interpolated linearly by ``interp``); when even the finest fails, ``on_failure`` decides:
``"raise"`` (:class:`~bearing_model.errors.ConvergenceError`) or ``"accept"`` (the last iterate of
the full step is taken and counted in ``stats["unconverged_steps"]``).

Energy balance (discrete, exact for average acceleration up to the Newton residual)::

    E_input = E_kinetic + E_damping + E_bearing + E_strain     (+ residual)
    E_input = -sum du . M r (ag_n + ag_n+1)/2      (relative input energy)
    E_bearing = N sum du . (F_n + F_n+1)/2 = recoverable (gravity + pre-sliding spring)
                                             + dissipated (friction)

Units: SI (m, s, kg, N, J). Forces on the bearing are its resisting force.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import ConvergenceError

__all__ = [
    "BETA",
    "GAMMA",
    "element_ops",
    "energy_columns",
    "fail",
    "interp_loads",
    "interp_steps",
    "march",
    "newmark",
    "per_step_energy",
    "stored_energy_fn",
    "stored_energy_history",
    "takes_dt",
]

BETA = 0.25
GAMMA = 0.5

#: Newmark constants ``(c0, c1, c2)`` of a step size (:func:`newmark`)
Constants = tuple[float, float, float]
#: ``attempt(state, load1, h, c) -> (ok, state1, iterations, residual)``
Attempt = Callable[[Any, Any, float, Constants], tuple[bool, Any, int, float]]
#: ``work(state0, state1, load0, load1, energies) -> energies``
Work = Callable[[Any, Any, Any, Any, tuple[float, ...]], tuple[float, ...]]
#: ``commit()``, ``save() -> saved``, ``restore(saved)`` of the element's history
StateOps = tuple[Callable[[], None], Callable[[], Any], Callable[[Any], None]]


def newmark(h: float) -> Constants:
    """``(c0, c1, c2) = (1/(beta h^2), gamma/(beta h), 1/(beta h))`` for a step ``h`` [s]:
    ``a1 = c0 (u1 - u0) - c2 v0 - a0``, ``v1 = v0 + h (a0 + a1)/2``, ``dv1/du1 = c1``."""
    return 1.0 / (BETA * h * h), GAMMA / (BETA * h), 1.0 / (BETA * h)


def interp_steps(a0: float, a1: float, k: int) -> list[float]:
    """``k + 1`` values from ``a0`` to ``a1`` (linear), the loads of ``k`` sub-steps."""
    return [a0 + (a1 - a0) * j / k for j in range(k + 1)]


def interp_loads(f0: tuple, f1: tuple, k: int) -> list[tuple]:
    """``k + 1`` loads from ``f0`` to ``f1``, each component by :func:`interp_steps` (a component
    that is None, such as "the nominal load", stays None)."""
    cols = [
        interp_steps(a0, a1, k) if a0 is not None and a1 is not None else [None] * (k + 1)
        for a0, a1 in zip(f0, f1, strict=True)
    ]
    return list(zip(*cols, strict=True))


def fail(on_failure: str, t: float, it: int, res: float, stats: dict[str, Any]) -> None:
    """Newton failed at the finest sub-step at time ``t`` [s]: raise or count."""
    if on_failure == "raise":
        raise ConvergenceError(f"Newton at t = {t:.6g} s (after subdivision)", it, res)
    stats["unconverged_steps"] += 1


def takes_dt(el: Any) -> bool:
    """Whether ``el.set_trial`` takes the time step ``dt`` [s] since the last commit (a
    :class:`bearing_model.VFSBearing`: friction laws with a history integrate over it); the
    loops pass each (sub)step's size. Other elements (multi-linear, user elements) do not."""
    from ..bearing import VFSBearing

    return isinstance(el, VFSBearing)


def element_ops(el: Any) -> StateOps:
    """``commit``, ``save`` and ``restore`` on the element itself (trial/commit/revert)."""

    def save() -> Any:
        el.revert_to_last_commit()
        return el.get_state()

    def restore(saved: Any) -> None:
        el.set_state(saved)
        el.revert_to_last_commit()

    return el.commit, save, restore


def march(
    n: int,
    dt: float,
    loads: Sequence[Any],
    interp: Callable[[Any, Any, int], Sequence[Any]],
    state: Any,
    energies: tuple[float, ...],
    attempt: Attempt,
    work: Work,
    record: Callable[[int, Any, tuple[float, ...]], None],
    ops: StateOps,
    max_sub: int,
    on_failure: str,
    cb: Callable[[int, int], None] | None,
) -> dict[str, Any]:
    """Step ``n - 1`` times from ``state`` (step 0, recorded here) through ``loads[1:]``; returns
    the solver statistics (Newton iterations, subdivided steps, deepest level, unconverged)."""
    commit, save, restore = ops
    stats: dict[str, Any] = {
        "newton_iterations": 0,
        "subdivided_steps": 0,
        "max_subdivision_level": 0,
        "unconverged_steps": 0,
    }
    iters = 0
    c = newmark(dt)
    record(0, state, energies)
    for i in range(n - 1):
        f0 = loads[i]
        f1 = loads[i + 1]
        ok, new, it, res = attempt(state, f1, dt, c)
        iters += it
        if ok:
            commit()
            energies = work(state, new, f0, f1, energies)
            state = new
        else:
            saved = save()
            stats["subdivided_steps"] += 1
            done = False
            for level in range(1, max_sub + 1):
                k = 1 << level
                h = dt / k
                ch = newmark(h)
                fs = interp(f0, f1, k)
                s, e = state, energies
                for j in range(k):
                    ok, new, it, res = attempt(s, fs[j + 1], h, ch)
                    iters += it
                    if not ok:
                        break
                    commit()
                    e = work(s, new, fs[j], fs[j + 1], e)
                    s = new
                if ok:
                    state, energies = s, e
                    stats["max_subdivision_level"] = max(stats["max_subdivision_level"], level)
                    done = True
                    break
                restore(saved)
            if not done:
                fail(on_failure, (i + 1) * dt, it, res, stats)
                # accept the last iterate of a full step
                ok, new, it, res = attempt(state, f1, dt, c)
                iters += it
                commit()
                energies = work(state, new, f0, f1, energies)
                state = new
        record(i + 1, state, energies)
        if cb is not None and (i & 255) == 0:
            cb(i + 1, n - 1)
    if cb is not None:
        cb(n - 1, n - 1)
    stats["newton_iterations"] = iters
    stats["mean_iterations_per_step"] = iters / max(n - 1, 1)
    return stats


# --------------------------------------------------------------------- energy bookkeeping
def per_step_energy(el: Any) -> bool:
    """Whether the bearing's recoverable energy is evaluated step by step (the element's own
    ``stored_energy``, or an element without a spec) rather than from the histories at the end
    (:func:`stored_energy_history`, a :class:`bearing_model.VFSBearing`)."""
    return hasattr(el, "stored_energy") or not hasattr(el, "spec")


def stored_energy_fn(el: Any, weight: float) -> Callable[[Any, float, float], float]:
    """Recoverable energy [J] of one bearing at a converged response ``o`` and displacement
    ``(ux, uy)`` [m]: the element's ``stored_energy``, else gravity plus pre-sliding spring."""
    if hasattr(el, "stored_energy"):
        return el.stored_energy  # type: ignore[no-any-return]
    spec = getattr(el, "spec", None)
    R = float(getattr(spec, "radius_of_curvature", math.inf)) if spec is not None else math.inf
    try:
        k0 = float(spec.k_initial(weight)) if spec is not None else math.inf
    except Exception:  # pragma: no cover - defensive
        k0 = math.inf

    def energy(o: Any, ux: float, uy: float) -> float:
        if getattr(o, "uplift", False):
            return 0.0
        N = float(o.N)
        r2 = ux * ux + uy * uy
        if math.isfinite(R):
            grav = float(o.W) * r2 / (R + math.sqrt(max(R * R - r2, 0.0)))
            kr = N / R
        else:
            grav = 0.0
            kr = 0.0
        fx = o.Fx - kr * ux
        fy = o.Fy - kr * uy
        spring = (fx * fx + fy * fy) / (2.0 * k0) if math.isfinite(k0) else 0.0
        return grav + spring

    return energy


def stored_energy_history(
    el: Any,
    ux: np.ndarray,
    uy: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    nn: np.ndarray,
    ww: np.ndarray,
) -> np.ndarray:
    """Recoverable energy [J] of one VFS bearing along a history (gravity + pre-sliding spring):
    displacements ``ux, uy`` [m], forces ``fx, fy`` [N], normal force ``nn`` and load ``ww`` [N]."""
    spec = getattr(el, "spec", None)
    R = float(getattr(spec, "radius_of_curvature", math.inf)) if spec is not None else math.inf
    k0 = float(getattr(el, "k_init", math.inf))
    r2 = ux * ux + uy * uy
    if math.isfinite(R):
        grav = ww * r2 / (R + np.sqrt(np.maximum(R * R - r2, 0.0)))
        qx = fx - nn / R * ux
        qy = fy - nn / R * uy
    else:
        grav = np.zeros_like(ux)
        qx, qy = fx, fy
    spring = (qx * qx + qy * qy) / (2.0 * k0) if math.isfinite(k0) else 0.0 * grav
    out = grav + spring
    out[nn <= 0.0] = 0.0
    return out  # type: ignore[no-any-return]


def energy_columns(
    e_input: np.ndarray,
    e_kinetic: np.ndarray,
    e_damping: np.ndarray,
    e_strain: np.ndarray,
    e_bearing: np.ndarray,
    e_recoverable: np.ndarray,
) -> dict[str, np.ndarray]:
    """The ``E_*`` histories [J] of an analysis, the dissipated part and the balance residual."""
    return {
        "E_input": e_input,
        "E_kinetic": e_kinetic,
        "E_damping": e_damping,
        "E_strain": e_strain,
        "E_bearing": e_bearing,
        "E_bearing_recoverable": e_recoverable,
        "E_bearing_dissipated": e_bearing - e_recoverable,
        "E_residual": e_input - e_kinetic - e_damping - e_strain - e_bearing,
    }
