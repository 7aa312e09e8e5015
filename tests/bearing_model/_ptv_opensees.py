"""openseespy's FPBearingPTV along imposed motion (the cross-check of the PTV law)."""

from __future__ import annotations

import numpy as np

from bearing_model.analysis.opensees import newmark_transient, opensees


def fp_ptv_imposed(mu_ref: float, p_ref: float, rate: float, diffusivity: float,
                   conductivity: float, switches: tuple[bool, bool, bool], R: float, r0: float,
                   k_init: float, W: float, dt: float, ux, vx, ax) -> dict[str, np.ndarray]:
    """Drive FPBearingPTV (ndm 3) along x with imposed displacement, velocity and acceleration
    (MultipleSupport) under the constant vertical load ``W`` [N]. Returns the shear basic force
    ``Fx`` [N] (basicForce[1]), the slip ``u`` (basicDeformation[1]) [m] and the surface
    ``temperature`` [degC] per step."""
    ops = opensees()
    ops.wipe()
    n = len(ux)
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    ops.node(1, 0.0, 0.0, 0.0)
    ops.node(2, 0.0, 0.0, 0.0)
    ops.fix(1, 1, 1, 1, 1, 1, 1)
    ops.fix(2, 0, 0, 0, 1, 1, 1)
    ops.uniaxialMaterial("Elastic", 1, 1e4 * W)
    ops.uniaxialMaterial("Elastic", 2, 1e10)
    kp, kt, kv = (int(s) for s in switches)
    ops.element("FPBearingPTV", 1, 1, 2, mu_ref, kp, p_ref, kt, diffusivity, conductivity, kv,
                rate, R, r0, k_init, 1, 2, 2, 2, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0, 0.0,
                25, 1e-6, 1)
    ops.timeSeries("Constant", 100)
    ops.pattern("Plain", 100, 100)
    ops.load(2, 0.0, 0.0, -W, 0.0, 0.0, 0.0)

    def series(tag: int, values) -> None:
        ops.timeSeries("Path", tag, "-dt", dt, "-values", *map(float, values), "-useLast")

    series(1, ux)
    series(2, vx)
    series(3, ax)
    ops.pattern("MultipleSupport", 1)
    ops.groundMotion(1, "Plain", "-disp", 1, "-vel", 2, "-accel", 3)
    ops.imposedMotion(2, 1, 1)
    newmark_transient(ops, "Transformation", 1e-12)
    fx = np.zeros(n)
    u = np.zeros(n)
    temp = np.full(n, 20.0)
    for i in range(1, n):
        if ops.analyze(1, dt) != 0:
            raise RuntimeError(f"OpenSees failed at step {i}")
        fx[i] = ops.basicForce(1)[1]
        u[i] = ops.basicDeformation(1)[1]
        temp[i] = ops.eleResponse(1, "temperature")[0]
    ops.wipe()
    return {"Fx": fx, "u": u, "temperature": temp}
