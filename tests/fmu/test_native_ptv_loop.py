"""The twin loop of issue 26 item 2: a bearing file baked into a native FMU by ``build.py
--bearing`` (its packed kernel parameters, resources/vfs_kernel_params.txt) runs in fmpy (FMI 2
and FMI 3) and in the project's C host under ``env -i`` (FMI 2) and equals ``vfs simulate`` with
the same file to 1e-9 of the peak force, the surface temperature included: PTV through the CLIs
(a simulated-rig log, ``vfs calibrate --law ptv``, ``build.py --bearing``, ``vfs simulate``,
whose CSV's %.10g is then the only difference), then Coulomb, Mokha, vel_dependent and PTV with
1 to 5 rings (bit for bit), and the tunable ring[i].law / ring[i].p[j] of the unbaked FMU. The
packed file's version and checksum are checked at instantiation (an error with a message, never
a crash)."""

from __future__ import annotations

import csv
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fmu_testlib import ROOT
from native_testlib import Unit, unzip

from bearing_model import BearingSpec, load_bearing, simulate
from bearing_model.simulate import velocity_from_history
from fmu_src import packed
from fmu_src.bake import bake, fmu_parameters

W = 785398.0  # 25 MPa on a 0.1 m pad
TOL = 1e-9  # of the peak force
#: measured differences, printed at the end (-s) and in the report
MEASURED: list[str] = []


@pytest.fixture(scope="module")
def templates(fmus: Path) -> dict[int, Path]:
    t = {f: fmus / f"native/fmi{f}/VFSBearing.fmu" for f in (2, 3)}
    if not all(p.exists() for p in t.values()):
        pytest.skip("native FMUs not built (no C compiler)")
    return t


@pytest.fixture(scope="module")
def host(templates: dict[int, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    from fmu_src.native_fmu import NativeBuildError, compile_host

    try:
        return compile_host(tmp_path_factory.mktemp("host") / "host")
    except NativeBuildError as exc:
        pytest.skip(str(exc))


def _history(dt: float = 1e-3, A: float = 0.3, v: float = 0.5, cycles: float = 1.5
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sine displacement history from rest at 0 and the velocity ``vfs simulate`` derives
    from its samples (the FMU's input vx)."""
    T = 2 * np.pi * A / v
    t = np.round(np.arange(0.0, cycles * T + dt / 2, dt), 12)
    ux = A * np.sin(2 * np.pi * t / T)
    return t, ux, velocity_from_history(t, ux)


def _law(law: str, k: int) -> dict[str, Any]:
    mu = 0.05 + 0.015 * k
    if law == "coulomb":
        return {"law": "coulomb", "mu": mu}
    if law == "mokha":
        return {"law": "mokha", "mu_max": mu, "mu_ratio": 0.5, "alpha": 20.0 + k}
    if law == "vel_dependent":  # ring 2 rises to its slow friction: no Mokha form
        return {"law": "vel_dependent", "mu_slow": mu * (1.3 if k == 1 else 0.6),
                "mu_fast": mu, "trans_rate": 25.0}
    return {"law": "ptv", "mu_ref": mu, "p_ref": 25e6, "rate": 20.0, "diffusivity": 1.444e-5,
            "conductivity": 18.0, "temperature0": 15.0}  # one surface


def _spec(law: str, n: int) -> BearingSpec:
    rings = [{"outer_radius": 0.15 + 0.1 * k, "friction": _law(law, k)} for k in range(n)]
    return BearingSpec.from_dict({"radius_of_curvature": 4.5, "pad_radius": 0.1,
                                  "rings": rings, "activation_displacement": 1e-5})


def _fmpy(fmu: Path, t: np.ndarray, ux: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """Before doStep(t[k-1], t[k] - t[k-1]) the inputs of row k; Fx and temperature at t[k]."""
    u = Unit(fmu)
    try:
        u.init({"W": W, "max_internal_step": 1.0})  # one kernel step per communication step
        setr = u.fmu.setReal if u.fmi == 2 else u.fmu.setFloat64
        getr = u.fmu.getReal if u.fmi == 2 else u.fmu.getFloat64
        ins = [u.vr[n] for n in ("ux", "uy", "vx", "vy", "W")]
        outs = [u.vr["Fx"], u.vr["temperature"]]
        res = np.zeros((len(t) - 1, 2))
        for k in range(1, len(t)):
            setr(ins, [ux[k], 0.0, vx[k], 0.0, W])
            u.fmu.doStep(t[k - 1], t[k] - t[k - 1])
            res[k - 1] = getr(outs)
        assert not u.log, u.log
        return res
    finally:
        u.close()


def _c_host(host: Path, fmu: Path, t: np.ndarray, ux: np.ndarray, vx: np.ndarray,
            tmp: Path) -> np.ndarray:
    d = unzip(fmu, tmp / f"{fmu.stem}_x")
    hist = tmp / f"{fmu.stem}_history.txt"
    hist.write_text("".join(f"{float(a)!r} {float(b)!r} 0.0 {float(c)!r} 0.0 {W!r}\n"
                            for a, b, c in zip(t, ux, vx, strict=True)))
    r = subprocess.run(["env", "-i", str(host), str(d), "history", str(hist), "1.0"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    got = np.array([[float(x) for x in ln.split()] for ln in r.stdout.splitlines()
                    if not ln.startswith("log")])
    return got[:, [0, 2]]


def _compare(what: str, got: np.ndarray, F: np.ndarray, T: np.ndarray | None) -> None:
    peak = float(np.max(np.abs(F)))
    dF = float(np.max(np.abs(got[:, 0] - F))) / peak
    dT = 0.0 if T is None else float(np.max(np.abs(got[:, 1] - T)))
    MEASURED.append(f"{what}: max|dF|/peak = {dF:.3g}, max|dT| = {dT:.3g} K")
    assert dF <= TOL, what
    if T is None:
        assert np.all(got[:, 1] == 20.0), what  # no heating: the slave's 20 degC
    else:
        assert dT <= TOL * max(1.0, float(np.max(np.abs(T)))), what


def test_ptv_bearing_through_build_py_and_vfs_simulate(templates: dict[int, Path], host: Path,
                                                       tmp_path: Path) -> None:
    """The acceptance loop with the command lines: a simulated-rig log of a heating specimen
    (rig_bridge's simulated rig on the virtual clock, as tests/bearing_model/calibration/
    test_calibration_ptv.py), ``vfs calibrate --law ptv`` on it, ``build.py --bearing
    calibrated.json`` for FMI 2 and 3, fmpy and the C host under env -i, against ``vfs
    simulate`` on the same file and history."""
    rig_api = pytest.importorskip("rig_bridge.api")
    rig_clock = pytest.importorskip("rig_bridge.clock")
    d = load_bearing("table2.5-group2-ptv").to_dict()
    for ring, mu in zip(d["rings"], (0.06, 0.085), strict=True):
        ring["friction"].update(mu_ref=mu, rate=35.0)
    summary = rig_api.run_simulated("eucentre-harmonic", log=tmp_path / "run.mcap",
                                    bearing=load_bearing("table2.5-group2-ptv"),
                                    specimen=BearingSpec.from_dict(d),
                                    clock=rig_clock.VirtualClock())
    assert summary["end_reason"] == "completed"
    c = subprocess.run([sys.executable, "-m", "bearing_model.cli", "calibrate",
                        str(tmp_path / "run.mcap"), "--law", "ptv", "--out",
                        str(tmp_path / "calibrated.json")], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path)
    assert c.returncode == 0, c.stderr
    spec = load_bearing(tmp_path / "calibrated.json")
    assert all(r.friction.law == "ptv" for r in spec.rings)
    t, ux, vx = _history(cycles=2.0)
    with open(tmp_path / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "ux"])
        w.writerows([repr(float(a)), repr(float(b))] for a, b in zip(t, ux, strict=True))
    r = subprocess.run([sys.executable, "-m", "bearing_model.cli", "simulate", "--bearing",
                        str(tmp_path / "calibrated.json"), "--history",
                        str(tmp_path / "history.csv"), "--out", str(tmp_path / "out.csv"),
                        "--vertical-load", repr(W)], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "out.csv") as fh:
        rows = list(csv.DictReader(fh))
    F = np.array([float(x["Fx"]) for x in rows])[1:]
    T = np.array([float(x["temperature"]) for x in rows])[1:]
    assert T.max() > 40.0  # it heats
    for fmi in (2, 3):
        out = tmp_path / f"ptv{fmi}.fmu"
        b = subprocess.run([sys.executable, str(ROOT / "build.py"), "--bearing",
                            str(tmp_path / "calibrated.json"), "--out", str(out), "--fmi",
                            str(fmi), "--template", str(templates[fmi])],
                           capture_output=True, text=True, timeout=300)
        assert b.returncode == 0, b.stderr
        with zipfile.ZipFile(out) as z:
            values = packed.read(z.read(packed.FILE).decode())
        assert values["ring[1].kind"] == "2" and values["tunable"] == "1"
        _compare(f"ptv 2 rings (CLI), fmpy FMI {fmi}", _fmpy(out, t, ux, vx), F, T)
        if fmi == 2:
            _compare("ptv 2 rings (CLI), C host env -i FMI 2",
                     _c_host(host, out, t, ux, vx, tmp_path), F, T)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("law", ["coulomb", "mokha", "vel_dependent", "ptv"])
def test_every_law_and_ring_count(templates: dict[int, Path], host: Path, tmp_path: Path,
                                  law: str, n: int) -> None:
    spec = _spec(law, n)
    t, ux, vx = _history()
    ref = simulate(spec, t, ux, W=W)  # what vfs simulate computes (velocity from the samples)
    F = ref["Fx"][1:]
    T = ref["temperature"][1:] if law == "ptv" else None
    assert T is None or T.max() > 25.0  # it heats (from 15 degC)
    for fmi in (2, 3):
        out = bake(spec, templates[fmi], tmp_path / f"{law}{n}_{fmi}.fmu", f"{law}{n}.json")
        _compare(f"{law} {n} rings, fmpy FMI {fmi}", _fmpy(out, t, ux, vx), F, T)
        if fmi == 2:
            _compare(f"{law} {n} rings, C host env -i FMI 2",
                     _c_host(host, out, t, ux, vx, tmp_path), F, T)


@pytest.mark.parametrize("law", ["coulomb", "mokha", "vel_dependent", "ptv"])
def test_the_tunable_parameters_carry_every_law(templates: dict[int, Path], fmus: Path,
                                                law: str) -> None:
    """The unbaked FMU with its tunable parameters set to the bearing's (ring[i].law and
    ring[i].p[j] for a law without a Mokha form, which fmu_parameters gives) equals simulate:
    the kernel form is the law's own, no conversion in C; k_init from the law's mu_high. The
    pythonfmu FMU has the same parameters (bearing_model.friction.law_from_kernel) and gives
    the same forces."""
    spec = _spec(law, 3)
    values = fmu_parameters(spec)
    assert law in ("coulomb", "mokha") or any(values[f"ring[{i}].law"] > 0 for i in (1, 2, 3))
    t, ux, vx = _history(cycles=1.0)
    ref = simulate(spec, t, ux, W=W)
    builds = ((2, templates[2]), (3, templates[3]), ("2 pythonfmu", fmus / "VFSBearing.fmu"))
    for fmi, path in builds:
        u = Unit(path)
        try:
            u.init({**values, "W": W, "max_internal_step": 1.0})
            setr = u.fmu.setReal if u.fmi == 2 else u.fmu.setFloat64
            getr = u.fmu.getReal if u.fmi == 2 else u.fmu.getFloat64
            ins = [u.vr[n] for n in ("ux", "uy", "vx", "vy", "W")]
            got = np.zeros((len(t) - 1, 2))
            for k in range(1, len(t)):
                setr(ins, [ux[k], 0.0, vx[k], 0.0, W])
                u.fmu.doStep(t[k - 1], t[k] - t[k - 1])
                got[k - 1] = getr([u.vr["Fx"], u.vr["temperature"]])
            assert not u.log, u.log
        finally:
            u.close()
        _compare(f"{law} 3 rings, tunable parameters (unbaked), fmpy FMI {fmi}", got,
                 ref["Fx"][1:], ref["temperature"][1:] if law == "ptv" else None)


def test_a_bad_tunable_law_is_an_error(templates: dict[int, Path], fmus: Path) -> None:
    want = {2: "parameter ring[2].p: invalid kernel parameters of law kind 2",
            3: "parameter ring[2].p: invalid kernel parameters of law kind 2",
            0: "parameter ring[2].p (law 2): p_ref: must be finite, > 0"}
    for fmi, path in ((2, templates[2]), (3, templates[3]), (0, fmus / "VFSBearing.fmu")):
        u = Unit(path)
        try:
            with pytest.raises(Exception):  # noqa: B017 - fmpy raises on fmi2Error
                u.init({"ring[2].law": 2, "ring[2].p[1]": 0.05, "W": W})  # conductivity 0
            assert any(want[fmi] in m for m in u.log), u.log
        finally:
            u.close()


def _with_packed(template: Path, tmp_path: Path, edit: Any) -> Path:
    src = bake(_spec("ptv", 2), template, tmp_path / "good.fmu", "ptv2.json")
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(bad, "w") as o:
        for name in z.namelist():
            data = z.read(name)
            o.writestr(name, edit(data.decode()).encode() if name == packed.FILE else data)
    return bad


@pytest.mark.parametrize("case", ["version", "checksum", "format", "invariant", "missing"])
def test_a_bad_packed_file_is_an_error_at_instantiate(templates: dict[int, Path],
                                                      tmp_path: Path, case: str) -> None:
    def resign(text: str) -> str:  # a valid checksum over an edited body
        head, _, body = text.partition("\ncrc32 = ")
        body = body.split("\n", 1)[1]
        return f"{head}\ncrc32 = {zlib.crc32(body.encode()):08x}\n{body}"

    edits = {
        "version": lambda s: s.replace("version = 1", "version = 99"),
        "checksum": lambda s: s.replace("ring[1].radius = 0.15", "ring[1].radius = 0.16"),
        "format": lambda s: s.replace("format = vfs-kernel-params", "format = other"),
        "invariant": lambda s: resign(s.replace("ring[1].p = 0.05 ", "ring[1].p = -0.05 ")),
        "missing": lambda s: resign(s.replace("tol = 1e-10\n", "")),
    }
    want = {"version": "version '99'", "checksum": "checksum mismatch", "format": "format",
            "invariant": "ring[1]: the kernel's invariants", "missing": "a field is missing"}
    for fmi in (2, 3):
        bad = _with_packed(templates[fmi], tmp_path, edits[case])
        with pytest.raises(Exception):  # noqa: B017 - fmpy's own exception for a NULL instance
            u = Unit(bad)
            u.close()
        # the message reaches the host's logger (FMI 2: through fmpy's callbacks)
        if fmi == 2:
            log: list[str] = []
            from fmpy import extract, read_model_description
            from fmpy.fmi2 import FMU2Slave

            from fmu_src.system import make_callbacks

            md = read_model_description(str(bad))
            d = extract(str(bad))
            s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="VFSBearing")
            with pytest.raises(Exception):  # noqa: B017
                s.instantiate(callbacks=make_callbacks(log))
            assert any(want[case] in m for m in log), log


def test_report() -> None:
    """The measured differences (run with -s to see them)."""
    print("\n" + "\n".join(MEASURED))
