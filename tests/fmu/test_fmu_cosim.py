"""Co-simulation of VFSBearing.fmu with ShearBuilding.fmu (rigid mass and 3-story building) in
libcosim (libcosimpy: OspSystemStructure.xml and an in-code system) and in the project's fmpy
master, against the monolithic analysis (bearing_model.analysis.run_analysis)."""

from __future__ import annotations

import pytest
from fmu_testlib import T_END, compare, monolithic, structure_params

pytestmark = pytest.mark.integration

H = 1e-3
PEAK_TOL = 0.02  # acceptance: peak isolator displacement within 2 %
HIST_TOL = 0.05  # acceptance: relative RMS history error below 5 %


@pytest.fixture(scope="module", params=[0, 3], ids=["rigid_mass", "3_story"])
def case(request):
    return request.param, monolithic(request.param)


@pytest.mark.parametrize("scheme", ["gauss-seidel", "iterated"])
def test_master_matches_monolithic(fmus, case, scheme):
    from fmu_src.master import cosimulate

    n_stories, ref = case
    res = cosimulate(str(fmus / "VFSBearing.fmu"), str(fmus / "ShearBuilding.fmu"), T_END, H,
                     scheme=scheme, structure_params=structure_params(n_stories))
    peak_err, hist_err = compare(res["t"], res["ux"], res["uy"], ref)
    assert peak_err < PEAK_TOL
    assert hist_err < HIST_TOL
    if scheme == "iterated":
        assert res["not_converged"] == 0
        assert res["iterations"][1:].max() > 1  # it did iterate (and roll back)
        assert hist_err < 1e-3


def test_libcosim_in_code_system(fmus, case):
    from fmu_src.osp import run_libcosim

    n_stories, ref = case
    res = run_libcosim(fmus / "VFSBearing.fmu", fmus / "ShearBuilding.fmu", T_END, H,
                       structure_params=structure_params(n_stories))
    assert len(res["t"]) >= int(T_END / H) - 1
    peak_err, hist_err = compare(res["t"], res["ux"], res["uy"], ref)
    assert peak_err < PEAK_TOL
    assert hist_err < HIST_TOL


def test_libcosim_osp_system_structure(fmus, case):
    """The shipped OspSystemStructure.xml (FMUs beside it), scenario set by initial values."""
    from fmu_src.osp import run_osp_file

    n_stories, ref = case
    res = run_osp_file(fmus / "OspSystemStructure.xml", T_END,
                       structure_params=structure_params(n_stories))
    peak_err, hist_err = compare(res["t"], res["ux"], res["uy"], ref)
    assert peak_err < PEAK_TOL
    assert hist_err < HIST_TOL


def test_iteration_with_rollback_beats_explicit_at_5ms(fmus):
    """At a 5 ms step the iterated (implicit) coupling is more accurate than Jacobi."""
    from fmu_src.master import cosimulate

    ref = monolithic(3)
    errs = {}
    for scheme in ("jacobi", "iterated"):
        res = cosimulate(str(fmus / "VFSBearing.fmu"), str(fmus / "ShearBuilding.fmu"), T_END,
                         5e-3, scheme=scheme, structure_params=structure_params(3))
        errs[scheme] = compare(res["t"], res["ux"], res["uy"], ref)
    assert errs["iterated"][0] < errs["jacobi"][0]
    assert errs["iterated"][1] < errs["jacobi"][1]


def test_master_reports_fmu_error(fmus):
    from fmu_src.master import CoSimError, cosimulate

    with pytest.raises(CoSimError, match="n_rings"):
        cosimulate(str(fmus / "VFSBearing.fmu"), str(fmus / "ShearBuilding.fmu"), 0.01, H,
                   bearing_params={"n_rings": 9}, structure_params=structure_params(0))


def test_libcosim_runner_reports_bad_parameter_instead_of_aborting(fmus):
    """libcosim aborts the process on fmi2Error; the runner's fmpy preflight raises instead."""
    from fmu_src.master import CoSimError
    from fmu_src.osp import run_libcosim, run_osp_file

    with pytest.raises(CoSimError, match=r"ring\[2\]\.outer_radius"):
        run_libcosim(fmus / "VFSBearing.fmu", fmus / "ShearBuilding.fmu", 0.01, H,
                     bearing_params={"ring[2].outer_radius": 0.12})
    with pytest.raises(CoSimError, match="n_stories"):
        run_osp_file(fmus / "OspSystemStructure.xml", 0.01, structure_params={"n_stories": 11})


def test_structure_fmu_rollback_and_errors(fmus):
    import numpy as np
    from fmpy.fmi1 import FMICallException
    from fmu_testlib import Slave

    s = Slave(fmus / "ShearBuilding.fmu", "building")
    try:
        s.init({"pulse_amplitude_x": 2.0, "pulse_amplitude_y": 1.0}, {"n_stories": 3})
        outs = s.refs(("ux", "uy", "vx", "vy", "W", "roof_ux"))

        def run(k0, n):
            rows = []
            for k in range(k0, k0 + n):
                s.fmu.setReal(s.refs(("Fx", "Fy")), [1e4 * np.sin(k / 50), 0.0])
                s.fmu.doStep(k * 1e-3, 1e-3)
                rows.append(s.fmu.getReal(outs))
            return np.array(rows)

        run(0, 300)
        st = s.fmu.getFMUstate()
        ser = s.fmu.serializeFMUstate(st)
        a = run(300, 200)
        s.fmu.setFMUstate(st)
        assert np.array_equal(a, run(300, 200))
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(ser))
        assert np.array_equal(a, run(300, 200))
        assert a[0, 4] == pytest.approx(9.80665 * 4e5)
        s.fmu.setFMUstate(st)
        s.fmu.setReal(s.refs(("Fx",)), [float("nan")])
        with pytest.raises(FMICallException) as ei:
            s.fmu.doStep(0.3, 1e-3)
        assert ei.value.status == 3 and any("Fx" in m for m in s.log)
        s.fmu.setFMUstate(st)
        assert np.array_equal(a, run(300, 200))
    finally:
        s.close()


def test_structure_fmu_reads_the_csv_header_aliases(fmus, tmp_path):
    """The structure FMU's ground_motion_file takes the header aliases of bearing_model.io
    (docs/input-files.md) like every other CSV reader: ``time_s,acc_mps2`` = ``t,ag_x``."""
    import numpy as np
    from fmu_testlib import Slave

    t = np.arange(0.0, 0.5, 1e-3)
    ag = 2.0 * np.sin(2 * np.pi * 2.0 * t)
    res = {}
    for header in ("t,ag_x", "time_s,acc_mps2", "Time,AG"):
        f = tmp_path / f"{header.replace(',', '_')}.csv"
        np.savetxt(f, np.column_stack([t, ag]), delimiter=",", header=header, comments="")
        s = Slave(fmus / "ShearBuilding.fmu", "building")
        try:
            s.init({}, {"n_stories": 0}, {"ground_motion_file": str(f)})
            outs = s.refs(("ux",))
            rows = []
            for k in range(400):
                s.fmu.doStep(k * 1e-3, 1e-3)
                rows.append(s.fmu.getReal(outs)[0])
            res[header] = np.array(rows)
        finally:
            s.close()
    assert np.max(np.abs(res["t,ag_x"])) > 0
    assert np.array_equal(res["t,ag_x"], res["time_s,acc_mps2"])
    assert np.array_equal(res["t,ag_x"], res["Time,AG"])
