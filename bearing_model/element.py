"""The Variable Friction bearing element (seed Chapter 2, Eq. 2.1-2.32).

Pure numerical core, thin stateful shell, after OpenSees' ``SingleFPSimple3d``:

- :func:`trial` computes the response from the *committed* state and the trial input only
  (callable any number of times);
- :func:`advance` is one communication step (sub-steps along a straight input path);
- :class:`bearing_model.bearing.VFSBearing` (the stateful shell) holds committed and trial
  state and offers ``set_trial``, ``commit``, ``advance``, ``revert_to_last_commit``,
  ``revert_to_start``; its state is a plain dict.

Conventions (SI): displacements u [m] and velocities v [m/s] of the slider relative to the sliding
surface; forces F [N] are the bearing's resisting force, positive for positive displacement in
steady sliding; the vertical load W [N] is positive in compression; N [N] is the force normal to
the sliding surface, from Eq. 2.29 with compression positive::

    N = W sqrt(R^2 - ux^2 - uy^2)/R + Fx ux/Rx + Fy uy/Ry,
    Rx = sqrt(R^2 - uy^2),  Ry = sqrt(R^2 - ux^2)

solved by Newton iteration (``max_iter``, ``tol`` relative to W). OpenSees' singleFPBearing uses
N = W + F u/R instead (no cos term); the difference is O((u/R)^2).

Return mapping (Eq. 2.10-2.17) with the hysteretic (friction) component
``xi = (K_e - N/R_x) (u - u^p)``: elastic when ``|xi| <= F_yield(r, N, v)``, else
``xi <- F_yield xi/|xi|`` and ``u^p`` updated by Eq. 2.15/2.17. The force is ``F = xi + N u/R``
in both regimes (the printed Eq. 2.13, F = K_e (u - u^p), would jump by N u^p/R at first yield;
OpenSees uses the continuous form, and so do we). The tangent is the consistent one: Eq. 2.19-2.28
plus the terms of R_x(u_y), R_y(u_x) and of the normal-force coupling (implicit differentiation of
Eq. 2.29), so that it equals the derivative of the converged return map.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from .errors import BearingSpecError, ConvergenceError, GeometryError, InputError
from .friction import HEAT_STATE, heat_step
from .geometry import ring_overlaps
from .spec import BearingSpec

_PI = math.pi

#: Override of the ring geometry ``(r, speed, N) -> (phi, dphi/dr, dphi/dv, dphi/dN, uncovered)``.
YieldFn = Callable[[float, float, float], tuple[float, float, float, float, float]]

#: The centre of the sliding surface is under the pad while |u| < r0 sqrt(pi)/2 (the square of
#: the pad's area, as OpenSees' FPBearingPTV).
COVER_FACTOR = 0.8862269254527579  # math.sqrt(math.pi) / 2


class Heat(NamedTuple):
    """Frictional heating of a bearing with thermal (:class:`~bearing_model.friction.PTV`)
    rings: one surface temperature per bearing, that of the centre of the sliding surface
    (docs/element.md, "Frictional heating")."""

    scale: float  #: sqrt(diffusivity/pi)/conductivity [K m^2 s^-1/2 / W]
    temperature0: float  #: initial surface temperature [degC]
    cover: float  #: the centre is heated while |u| < cover [m]
    thermal: tuple[bool, ...]  #: per ring: the law reads the surface temperature


def heat_model(laws: tuple[Any, ...], r0: float) -> Heat | None:
    """The bearing's heating model, or None without thermal laws. The thermal rings share one
    surface (one temperature): their diffusivity, conductivity and temperature0 must agree."""
    thermal = tuple(bool(getattr(law, "thermal", False)) for law in laws)
    if not any(thermal):
        return None
    first = laws[thermal.index(True)]
    for k, law in enumerate(laws):
        if not thermal[k]:
            continue
        for key in ("diffusivity", "conductivity", "temperature0"):
            if getattr(law, key) != getattr(first, key):
                raise BearingSpecError(
                    f"rings[{k}].friction.{key}",
                    f"must equal rings[{thermal.index(True)}]'s {getattr(first, key)} (the rings "
                    "share one surface temperature)",
                )
    return Heat(first.heat_scale, float(first.temperature0), COVER_FACTOR * r0, thermal)


class Response(NamedTuple):
    """Trial response of the element (SI units)."""

    Fx: float  #: horizontal resisting force x [N]
    Fy: float  #: horizontal resisting force y [N]
    N: float  #: force normal to the sliding surface [N], compression positive
    W: float  #: vertical load [N], compression positive
    mu: float  #: mobilised friction coefficient |friction force| / N [-]
    r: float  #: radial position of the pad [m]
    uncovered: float  #: fraction of the pad beyond the outermost ring [-]
    sliding: bool  #: True in the plastic (sliding) regime
    uplift: bool  #: True when the bearing carries no compression (W <= 0 or N <= 0)
    kxx: float  #: tangent dFx/dux [N/m]
    kxy: float  #: dFx/duy [N/m]
    kyx: float  #: dFy/dux [N/m]
    kyy: float  #: dFy/duy [N/m]
    cxx: float  #: dFx/dvx [N s/m] (velocity-dependent friction)
    cxy: float
    cyx: float
    cyy: float
    kzx: float  #: dW/dux [N/m] (displacement-controlled vertical behaviour; else 0)
    kzy: float
    kzz: float  #: dW/duz [N/m]
    kxz: float  #: dFx/duz [N/m]
    kyz: float
    iterations: int  #: Newton iterations on N


@dataclass(frozen=True)
class State:
    """Committed history of the element: plastic displacement [m], cumulative slip path [m],
    dissipated friction work [J] and the friction laws' own state ``law`` (empty for laws
    without history; e.g. surface temperature for frictional heating)."""

    upx: float = 0.0
    upy: float = 0.0
    slip: float = 0.0
    work: float = 0.0
    law: tuple[float, ...] = ()

    def temperature(self, p: Params) -> float:
        """Surface temperature [degC] of a bearing with parameters ``p`` (NaN without
        frictional heating)."""
        if p.heat is None:
            return math.nan
        return p.heat.temperature0 + (self.law[0] if self.law else 0.0)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"upx": self.upx, "upy": self.upy, "slip": self.slip,
                             "work": self.work}
        if self.law:
            d["law"] = list(self.law)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> State:
        try:
            return cls(float(d["upx"]), float(d["upy"]), float(d["slip"]), float(d["work"]),
                       tuple(float(x) for x in d.get("law", ())))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"invalid element state: {exc}", field="state") from None


class Params:
    """Parameters of :func:`trial`, compiled from a :class:`BearingSpec` (plain floats)."""

    __slots__ = (
        "R",
        "flat",
        "r0",
        "pad",
        "radii",
        "laws",
        "ke",
        "kc",
        "kt",
        "max_iter",
        "tol",
        "n_dep",
        "vertical_disp",
        "spec",
        "yield_fn",
        "heat",
        "law0",
    )

    def __init__(self, spec: BearingSpec, k_init: float, vertical: str = "load") -> None:
        self.spec = spec
        #: optional override ``(r, speed, N) -> (phi, dphi/dr, dphi/dv, dphi/dN, uncovered)`` of
        #: the ring geometry (used by the multi-linear model of Eq. 2.33-2.36)
        self.yield_fn: YieldFn | None = None
        self.R = spec.radius_of_curvature
        self.flat = not math.isfinite(self.R)
        self.r0 = spec.pad_radius
        self.pad = _PI * self.r0 * self.r0
        self.radii = spec.outer_radii
        self.laws = tuple(r.friction for r in spec.rings)
        self.ke = float(k_init)
        self.max_iter = spec.max_iter
        self.tol = spec.tol
        self.n_dep = any(getattr(law, "depends_on_normal", False) for law in self.laws)
        #: frictional heating (None without thermal laws) and the initial law state
        self.heat = heat_model(self.laws, self.r0)
        self.law0: tuple[float, ...] = (0.0,) * HEAT_STATE if self.heat is not None else ()
        if vertical not in ("load", "displacement"):
            raise BearingSpecError(
                "vertical", f"must be 'load' or 'displacement', got {vertical!r}"
            )
        self.vertical_disp = vertical == "displacement"
        self.kc = spec.k_compression or 0.0
        self.kt = spec.k_tension or 0.0
        if self.vertical_disp and not self.kc > 0:
            raise BearingSpecError(
                "vertical.k_compression", "required for displacement-controlled vertical behaviour"
            )


def _friction_sums(
    p: Params, areas: list[float], slopes: list[float], speed: float, normal: float,
    temp: float | None = None,
) -> tuple[float, float, float, float]:
    """phi = sum A_i mu_i / A and its derivatives with respect to r, speed and N (``temp``:
    the surface temperature [degC] for thermal laws)."""
    phi = phi_r = phi_v = phi_n = 0.0
    if temp is not None:
        return _thermal_sums(p, areas, slopes, speed, normal, temp)
    for a, s, law in zip(areas, slopes, p.laws, strict=False):
        if a == 0.0 and s == 0.0:
            continue
        mu, dmu_dv, dmu_dn = law.evaluate(speed, normal)
        phi += a * mu
        phi_r += s * mu
        phi_v += a * dmu_dv
        phi_n += a * dmu_dn
    inv = 1.0 / p.pad
    return phi * inv, phi_r * inv, phi_v * inv, phi_n * inv


def _thermal_sums(
    p: Params, areas: list[float], slopes: list[float], speed: float, normal: float, temp: float
) -> tuple[float, float, float, float]:
    """_friction_sums with thermal laws, called with the contact pressure N/(pi r0^2) [Pa]."""
    phi = phi_r = phi_v = phi_n = 0.0
    inv = 1.0 / p.pad
    assert p.heat is not None
    for a, s, law, th in zip(areas, slopes, p.laws, p.heat.thermal, strict=False):
        if a == 0.0 and s == 0.0:
            continue
        if th:
            mu, dmu_dv, dmu_dp = law.evaluate_ptv(speed, normal * inv, temp)  # type: ignore[attr-defined]
            dmu_dn = dmu_dp * inv
        else:
            mu, dmu_dv, dmu_dn = law.evaluate(speed, normal)
        phi += a * mu
        phi_r += s * mu
        phi_v += a * dmu_dv
        phi_n += a * dmu_dn
    return phi * inv, phi_r * inv, phi_v * inv, phi_n * inv


def _heated(p: Params, st: State, sliding: bool, r: float, speed: float, N: float, temp: float,
            dt: float) -> tuple[float, ...]:
    """The trial law state of a heating bearing: the centre of the sliding surface receives,
    while the pad covers it and slides, the flux ``mu_c p |v|`` [W/m^2] (mu_c: the law of the
    ring at the centre, ring 0; p = N/(pi r0^2)) for ``dt`` [s]."""
    heat = p.heat
    assert heat is not None
    law = st.law if len(st.law) == HEAT_STATE else p.law0
    q = 0.0
    if sliding and r < heat.cover and speed > 0.0:
        pressure = N * (1.0 / p.pad)
        centre = p.laws[0]
        if heat.thermal[0]:
            mu_c = centre.evaluate_ptv(speed, pressure, temp)[0]  # type: ignore[attr-defined]
        else:
            mu_c = centre.evaluate(speed, N)[0]
        q = mu_c * pressure * speed
    return heat_step(law, q, dt, heat.scale)


def replay_temperature(
    p: Params, dt: float, ux: Any, uy: Any, vx: Any, vy: Any, N: Any
) -> Any:
    """Surface temperature [degC] along a recorded history (rows ``dt`` [s] apart: slider
    displacement [m], velocity [m/s], normal force N [N]) by the heat model of :func:`trial`,
    taking every moving row with N > 0 as sliding (the analysis EDP ``peak_temperature``; the
    element's own state is exact, this replay ignores sub-steps and sticking). None without
    frictional heating."""

    if p.heat is None:
        return None
    return replay_temperature_rows(p, dt, ux, uy, vx, vy, N, State(law=p.law0), True)[0]


def replay_temperature_rows(
    p: Params, dt: float, ux: Any, uy: Any, vx: Any, vy: Any, N: Any, st: State, first: bool
) -> tuple[Any, State]:
    """:func:`replay_temperature` of the next rows of a history replayed in chunks, from the
    state ``st`` the rows before left (``State(law=p.law0)`` and ``first`` for the first rows):
    their temperatures [degC] and the state after them (a bearing with frictional heating)."""
    import numpy as np

    heat = p.heat
    assert heat is not None
    n = len(ux)
    out = np.empty(n)
    r = np.hypot(ux, uy).tolist()
    sp = np.hypot(vx, vy).tolist()
    nn = np.asarray(N, dtype=float).tolist()
    for i in range(n):
        temp = st.temperature(p)
        law = _heated(p, st, nn[i] > 0.0, r[i], sp[i], nn[i], temp,
                      dt if i or not first else 0.0)
        st = State(law=law)
        out[i] = heat.temperature0 + law[0]
    return out, st


def trial(
    p: Params,
    st: State,
    ux: float,
    uy: float = 0.0,
    vx: float = 0.0,
    vy: float = 0.0,
    W: float = 0.0,
    uz: float | None = None,
    dt: float = 0.0,
) -> tuple[Response, State]:
    """Trial response and trial state for displacement (ux, uy) [m], velocity (vx, vy) [m/s] and
    vertical load W [N] (or vertical deformation ``uz`` [m], compression positive, when ``p`` is
    displacement-controlled), ``dt`` [s] after the committed state ``st`` (the time step, for
    friction laws with a history such as frictional heating; the velocity laws ignore it).
    Pure function."""
    if not (math.isfinite(ux) and math.isfinite(uy) and math.isfinite(vx) and math.isfinite(vy)):
        raise InputError(f"non-finite trial input u=({ux}, {uy}) v=({vx}, {vy})", field="u")
    R = p.R
    r = math.hypot(ux, uy)
    if r >= R:
        raise GeometryError(f"|u| = {r:.6g} m >= R = {R:.6g} m: slider outside the sliding surface")
    if p.flat:
        c = 1.0
        dc_x = dc_y = 0.0
        iRx = iRy = 0.0
        sq = math.inf
    else:
        sq = math.sqrt(R * R - r * r)
        c = sq / R
        dc_x = -ux / (R * sq)
        dc_y = -uy / (R * sq)
        iRx = 1.0 / math.sqrt(R * R - uy * uy)
        iRy = 1.0 / math.sqrt(R * R - ux * ux)
    dW_x = dW_y = dW_z = 0.0
    if p.vertical_disp:
        if uz is None or not math.isfinite(uz):
            raise InputError(f"vertical deformation uz must be finite, got {uz}", field="uz")
        if p.flat:
            dz, dzx, dzy = uz, 0.0, 0.0
        else:
            dz, dzx, dzy = uz + (R - sq), ux / sq, uy / sq
        kv = p.kc if dz >= 0.0 else p.kt
        W = kv * dz
        dW_x, dW_y, dW_z = kv * dzx, kv * dzy, kv
    elif not math.isfinite(W):
        raise InputError(f"vertical load W must be finite, got {W}", field="W")

    upx, upy = st.upx, st.upy
    yfn = p.yield_fn
    if yfn is None:
        areas, slopes, uncovered = ring_overlaps(r, p.radii, p.r0)
    else:
        areas = slopes = []
        uncovered = 0.0
    temp = None if p.heat is None else st.temperature(p)
    if W <= 0.0:
        return _uplift(W, r, uncovered, dW_x, dW_y, dW_z), _lifted(p, st, ux, uy, dt)

    speed = math.hypot(vx, vy)
    ke = p.ke
    ex = ux - upx
    ey = uy - upy
    hx = ux * iRx
    hy = uy * iRy
    N = W * c
    if yfn is None:
        phi, phi_r, phi_v, phi_n = _friction_sums(p, areas, slopes, speed, N, temp)
    else:
        phi, phi_r, phi_v, phi_n, uncovered = yfn(r, speed, N)
    tol = p.tol * W
    it = 0
    while True:
        it += 1
        if p.n_dep and it > 1:
            if yfn is None:
                phi, phi_r, phi_v, phi_n = _friction_sums(p, areas, slopes, speed, N, temp)
            else:
                phi, phi_r, phi_v, phi_n, uncovered = yfn(r, speed, N)
        k2x = N * iRx
        k2y = N * iRy
        kex = ke - k2x
        key = ke - k2y
        if kex <= 0.0 or key <= 0.0:
            raise BearingSpecError(
                "k_init", f"pre-sliding stiffness {ke:.6g} N/m must exceed N/R = {k2x:.6g} N/m"
            )
        xix = kex * ex
        xiy = key * ey
        s = math.hypot(xix, xiy)
        fyld = N * phi
        plastic = s > fyld and s > 0.0
        if plastic:
            nx = xix / s
            ny = xiy / s
            fx = fyld * nx + k2x * ux
            fy = fyld * ny + k2y * uy
            t = (ny * (-ex * iRx) - nx * (-ey * iRy)) / s
            dfyld_n = phi + N * phi_n
            fnx = dfyld_n * nx + fyld * ny * t + hx
            fny = dfyld_n * ny - fyld * nx * t + hy
        else:
            fx = xix + k2x * ux
            fy = xiy + k2y * uy
            fnx = upx * iRx
            fny = upy * iRy
        res = N - (W * c + fx * hx + fy * hy)
        dres = 1.0 - (hx * fnx + hy * fny)
        if abs(res) <= tol:
            break
        if it >= p.max_iter:
            raise ConvergenceError("normal force (Eq. 2.29)", it, abs(res) / W)
        N -= res / dres
        if N <= 0.0:
            return _uplift(W, r, uncovered, dW_x, dW_y, dW_z), _lifted(p, st, ux, uy, dt)

    ax = N * uy * iRx * iRx * iRx  # d(N/Rx)/duy
    ay = N * ux * iRy * iRy * iRy  # d(N/Ry)/dux
    if plastic:
        # dn/du = P J, P = (I - n n^T)/s, J = dxi/du
        j00, j01, j10, j11 = kex, -ax * ex, -ay * ey, key
        t0 = (ny * j00 - nx * j10) / s
        t1 = (ny * j01 - nx * j11) / s
        if r > 0.0:
            dfr = N * phi_r / r
            dfx, dfy = dfr * ux, dfr * uy
        else:
            dfx = dfy = 0.0
        kxx = dfx * nx + fyld * ny * t0 + k2x
        kxy = dfy * nx + fyld * ny * t1 + ax * ux
        kyx = dfx * ny - fyld * nx * t0 + ay * uy
        kyy = dfy * ny - fyld * nx * t1 + k2y
        if speed > 0.0:
            dv = N * phi_v / speed
            dvx, dvy = dv * vx, dv * vy
        else:
            dvx = dvy = 0.0
        cxx, cxy, cyx, cyy = nx * dvx, nx * dvy, ny * dvx, ny * dvy
        s_over = s - fyld
        dupx = s_over / kex * nx
        dupy = s_over / key * ny
        new_upx, new_upy = upx + dupx, upy + dupy
        dwork = fyld * (nx * dupx + ny * dupy)
        dslip = math.hypot(dupx, dupy)
        mu_mob = phi
    else:
        kxx, kxy, kyx, kyy = ke, ax * upx, ay * upy, ke
        cxx = cxy = cyx = cyy = 0.0
        new_upx, new_upy = upx, upy
        dwork = dslip = 0.0
        mu_mob = s / N
    # normal-force coupling: N = g(u, F(u, N)) -> dN/du = (g_u + h^T Phi_u) / (1 - h^T Phi_N)
    gx = W * dc_x + fx * iRx + fy * uy * ux * iRy * iRy * iRy + c * dW_x
    gy = W * dc_y + fx * ux * uy * iRx * iRx * iRx + fy * iRy + c * dW_y
    dnx = (gx + hx * kxx + hy * kyx) / dres
    dny = (gy + hx * kxy + hy * kyy) / dres
    dnz = c * dW_z / dres
    dnvx = (hx * cxx + hy * cyx) / dres
    dnvy = (hx * cxy + hy * cyy) / dres
    resp = Response(
        fx,
        fy,
        N,
        W,
        mu_mob,
        r,
        uncovered,
        plastic,
        False,
        kxx + fnx * dnx,
        kxy + fnx * dny,
        kyx + fny * dnx,
        kyy + fny * dny,
        cxx + fnx * dnvx,
        cxy + fnx * dnvy,
        cyx + fny * dnvx,
        cyy + fny * dnvy,
        dW_x,
        dW_y,
        dW_z,
        fnx * dnz,
        fny * dnz,
        it,
    )
    law = st.law if temp is None else _heated(p, st, plastic, r, speed, N, temp, dt)
    return resp, State(new_upx, new_upy, st.slip + dslip, st.work + dwork, law)


#: the inputs of :func:`advance`: (ux, uy [m], vx, vy [m/s], W [N])
Inputs = tuple[float, float, float, float, float]


def advance(p: Params, st: State, u0: Inputs, u1: Inputs, h: float, n: int = 1
            ) -> tuple[Response, State]:
    """One communication step of ``h`` [s] (an FMU's doStep): from the inputs ``u0`` reached last
    to ``u1`` (each ``(ux, uy, vx, vy, W)``, load-controlled) in ``n`` equal sub-steps of
    ``h / n``, the inputs linear in between (sub-step j at ``u0 + (j / n) (u1 - u0)``), each
    committed; ``n <= 1`` is one trial at ``u1`` itself. The response at ``u1`` and the state
    there; raises as :func:`trial` (the state passed in is a value: unchanged). The kernel's
    ``vfs_advance`` is the compiled copy."""
    if n <= 1:
        return trial(p, st, u1[0], u1[1], u1[2], u1[3], u1[4], None, h)
    d = [b - a for a, b in zip(u0, u1, strict=True)]
    resp: Response | None = None
    for j in range(1, n + 1):
        s = j / n
        resp, st = trial(p, st, u0[0] + s * d[0], u0[1] + s * d[1], u0[2] + s * d[2],
                         u0[3] + s * d[3], u0[4] + s * d[4], None, h / n)
    assert resp is not None
    return resp, st


def _lifted(p: Params, st: State, ux: float, uy: float, dt: float) -> State:
    """State after an uplift step: the plastic displacement follows the slider (a heated
    surface cools for ``dt`` [s])."""
    law = st.law
    if p.heat is not None:
        law = heat_step(law if len(law) == HEAT_STATE else p.law0, 0.0, dt, p.heat.scale)
    return State(ux, uy, st.slip, st.work, law)


def _uplift(W: float, r: float, uncovered: float, kzx: float, kzy: float, kzz: float) -> Response:
    return Response(
        0.0,
        0.0,
        0.0,
        W,
        0.0,
        r,
        uncovered,
        False,
        True,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        kzx,
        kzy,
        kzz,
        0.0,
        0.0,
        0,
    )
