"""An openseespy script doing what ``vfs analyze --bearing table2.3-fps`` does: read the record
CSV (``t,ag_x``), a rigid mass W/g on ``singleFPBearing`` (Coulomb mu 0.05, R 3.048 m, k_init
mu W / 1e-5 m; Newmark average acceleration, Newton, KrylovNewton sub-steps where it fails),
write the same 13 columns (``t,ux,uy,vx,vy,Fx,Fy,Vx,Vy,N,mu,ag_x,ag_y``; y zero), print the
peaks. Standalone on purpose (numpy and openseespy only). ``--phases``: print the times [s] of
imports, reading, solving, writing as JSON on the last line. Used by bench_analysis.py.

Usage: ``.venv/bin/python benchmarks/opensees_analyze.py REC.csv OUT.csv W [--phases]``
"""

from __future__ import annotations

import time

t0 = time.perf_counter()
import ctypes  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402


def _preload() -> None:
    """The wheel's bundled liblapack needs its libblas loaded first (RTLD_GLOBAL)."""
    spec = importlib.util.find_spec("openseespylinux")
    if spec is None or not spec.submodule_search_locations:
        return
    libs = sorted((Path(list(spec.submodule_search_locations)[0]) / "lib").glob("*.so*"),
                  key=lambda p: 0 if "blas" in p.name else 1 if "lapack" in p.name else 2)
    for _ in range(2):
        for so in libs:
            try:
                ctypes.CDLL(str(so), mode=ctypes.RTLD_GLOBAL)
            except OSError:
                pass


_preload()
import openseespy.opensees as ops  # noqa: E402

G = 9.80665


def main() -> int:
    t1 = time.perf_counter()
    rec, out, W = sys.argv[1], sys.argv[2], float(sys.argv[3])
    data = np.loadtxt(rec, delimiter=",", skiprows=1, ndmin=2)
    t, ag = data[:, 0], data[:, 1]
    dt = float(t[1] - t[0])
    n = t.size
    t2 = time.perf_counter()
    mu, R = 0.05, 3.048
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    ops.node(1, 0.0, 0.0)
    ops.node(2, 0.0, 0.0)
    ops.fix(1, 1, 1, 1)
    ops.fix(2, 0, 0, 1)
    ops.mass(2, W / G, 0.0, 0.0)
    ops.uniaxialMaterial("Elastic", 1, 1e4 * W)
    ops.uniaxialMaterial("Elastic", 2, 1e10)
    ops.frictionModel("Coulomb", 1, mu)
    ops.element("singleFPBearing", 1, 1, 2, 1, R, mu * W / 1e-5, "-P", 1, "-Mz", 2,
                "-orient", 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, "-iter", 25, 1e-6)
    ops.timeSeries("Constant", 100)
    ops.pattern("Plain", 100, 100)
    ops.load(2, 0.0, -W, 0.0)
    ops.timeSeries("Path", 1, "-dt", dt, "-values", *ag.tolist(), "-useLast")
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    ops.constraints("Plain")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", 1e-10, 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    ux, vx, fx, nn = np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, W)
    for i in range(1, n):
        if ops.analyze(1, dt) != 0:
            ops.algorithm("KrylovNewton")
            ok = ops.analyze(10, dt / 10)
            ops.algorithm("Newton")
            if ok != 0:
                print(f"OpenSees failed at t = {i * dt:.4g} s", file=sys.stderr)
                return 1
        ux[i] = ops.nodeDisp(2, 1)
        vx[i] = ops.nodeVel(2, 1)
        q = ops.eleResponse(1, "basicForce")
        nn[i] = -q[0]
        fx[i] = -q[1]
    ops.wipe()
    t3 = time.perf_counter()
    z = np.zeros(n)
    cols = np.column_stack([t, ux, z, vx, z, fx, z, fx, z, nn, np.abs(fx) / nn, ag, z])
    row = ",".join(["%.10g"] * cols.shape[1]) + "\n"
    with open(out, "w") as fh:
        fh.write("t,ux,uy,vx,vy,Fx,Fy,Vx,Vy,N,mu,ag_x,ag_y\n")
        for i in range(0, n, 20000):
            chunk = cols[i : i + 20000]
            fh.write((row * len(chunk)) % tuple(chunk.ravel()))
    print(f"peak isolator displacement {np.max(np.abs(ux)):.5g} m, peak base shear "
          f"{np.max(np.abs(fx)):.6g} N")
    t4 = time.perf_counter()
    if "--phases" in sys.argv:
        print(json.dumps({"imports": t1 - t0, "read": t2 - t1, "solve": t3 - t2,
                          "write": t4 - t3}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
