"""Unit slips (issue 29): every physical option and column of the ``bearing_model`` commands
(``vfs cosim`` included) and of the rig commands (``vfs replay`` with its protocol, ``vfs
rig-sim``, ``vfs hybrid`` with its structure, record and bearing), its valid value off by the
factor of a unit slip (x1e-3, x1e3, g for m/s^2, mm or cm for m, a fraction for a percent, MPa
for Pa, K for degC). Each case must end as either

- refused with the hint: exit status 2, one line naming the field (option or column), the
  value and the likely unit, and ``--accept-unusual`` (a history that takes the pad wholly off
  the outermost ring, the bearing failed, names row and time instead: that is never accepted),
  no output, inputs unchanged;
- and, given ``--accept-unusual``, run (status 0) or be refused by a hard limit of the field
  under the contract of issue 18 (one line, exit 2, no output).

A study with ``--accept-unusual`` runs (one chunk) only under ``VFS_FUZZ=slow`` (it starts a
dask cluster). The slips are enumerated, not drawn: each (field, slip) is one case, counted by
fuzzlib under ``unit slips: COMMAND`` (refused with the hint) and ``unit slips accepted: ran``
or ``...: hard limit`` (given ``--accept-unusual``).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fuzzlib import HELD, ROOT, SLOW, TRIED, _csv, check, workdir

from bearing_model.validate import ACCEPT

G = 9.80665

#: slip name -> factor the slipped value is the valid one times
SLIP = {"x1e-3": 1e-3, "x1e3": 1e3, "in g": 1 / G, "in cm/s^2": 100.0, "in mm": 1e3,
        "in cm": 1e2, "in g (x9.81)": G, "fraction": 1e-2, "in MPa": 1e-6, "in K": 273.15}

LOAD_SLIPS = ("x1e-3", "x1e3")
ACC_SLIPS = ("x1e-3", "x1e3", "in g", "in cm/s^2")
DISP_SLIPS = ("x1e-3", "in mm", "in cm")
PERIOD_SLIPS = ("x1e-3", "x1e3")

SIM = ["simulate", "--bearing", "bearing.json", "--out", "o.csv"]
ANA = ["analyze", "--bearing", "bearing.json", "--out", "o.csv", "--summary", "s.json"]
FPS = ["design", "fps", "--period", "3", "--alpha", "2", "--design-displacement", "0.3",
       "--out", "d.json"]
AVFS = ["design", "avfs", "--period", "3", "--damping", "25", "--alpha2", "3.59", "--gamma",
        "2", "--design-displacement", "0.42", "--out", "d.json"]
SIMPL = ["design", "simplified", "--period", "3", "--alpha", "2", "--sds", "1", "--sd1", "0.6",
         "--out", "d.json"]
CAL = ["calibrate", "rig-log.mcap", "--out", "c.json"]

#: (command, base argv, outputs, option, valid value, slips)
OPTIONS = [
    ("simulate", [*SIM, "--history", "history.csv"], ["o.csv"], "--vertical-load", 7.85e5,
     LOAD_SLIPS),
    ("analyze", [*ANA, "--ground-motion", "gm.csv"], ["o.csv", "s.json"], "--weight", 7.85e5,
     LOAD_SLIPS),
    ("design fps", FPS, ["d.json"], "--weight", 7.85e5, LOAD_SLIPS),
    ("design fps", FPS, ["d.json"], "--period", 3.0, PERIOD_SLIPS),
    ("design fps", FPS, ["d.json"], "--design-displacement", 0.3, DISP_SLIPS),
    ("design fps", FPS, ["d.json"], "--pad-radius", 0.2, DISP_SLIPS),
    ("design fps", FPS, ["d.json"], "--outer-radius", 0.45, DISP_SLIPS),
    ("design avfs", AVFS, ["d.json"], "--period", 3.0, PERIOD_SLIPS),
    ("design avfs", AVFS, ["d.json"], "--damping", 25.0, ("fraction",)),
    ("design avfs", AVFS, ["d.json"], "--design-displacement", 0.42, DISP_SLIPS),
    ("design avfs", AVFS, ["d.json"], "--weight", 7.85e5, LOAD_SLIPS),
    ("design simplified", SIMPL, ["d.json"], "--sds", 1.0, ("x1e-3", "in g (x9.81)")),
    ("design simplified", SIMPL, ["d.json"], "--sd1", 0.6, ("x1e-3", "in g (x9.81)")),
    ("design simplified", SIMPL, ["d.json"], "--tl", 8.0, PERIOD_SLIPS),
    ("design simplified", SIMPL, ["d.json"], "--weight", 7.85e5, LOAD_SLIPS),
    ("calibrate", CAL, ["c.json"], "--weight", 7.85e5, LOAD_SLIPS),
    ("calibrate", CAL, ["c.json"], "--v-min", 2e-3, ("x1e-3", "x1e3")),
]

REPLAY = ["replay", "--protocol", "smoke", "--bearing", "table2.5-group1-proto1", "--check-only"]
RIGSIM = ["rig-sim", "--specimen", "table2.5-group1-proto1", "--interface", "virtual",
          "--channel", "fuzz", "--idle-timeout", "0.2", "--quiet"]
HYB = ["hybrid", "--rehearse", "--duration", "1", "--summary-json", "hs.json"]
HYB_S = [*HYB, "--ground-motion", "gm.csv", "--bearing", "table2.5-group1-proto1"]
OPTIONS += [
    ("replay", REPLAY, [], "--W", 7.85e5, LOAD_SLIPS),
    ("rig-sim", RIGSIM, [], "--weight", 7.85e5, LOAD_SLIPS),
]

COSIM = ["cosim", "--opensees", "model.py", "--out", "o.csv", "--no-progress"]
STUDY = ["study", "run", "st.json", "--out", "t.parquet", "--no-progress", "--max-chunks", "1",
         "--workers", "1"]

#: (command, base argv, outputs, input file, column, slips); the file is written by _files
COLUMNS = [
    ("simulate", [*SIM, "--history", "h.csv"], ["o.csv"], "h.csv", "ux", DISP_SLIPS),
    ("simulate", [*SIM, "--history", "h.csv"], ["o.csv"], "h.csv", "uy", DISP_SLIPS),
    ("simulate", [*SIM, "--history", "h.csv"], ["o.csv"], "h.csv", "W", LOAD_SLIPS),
    ("simulate", [*SIM, "--history", "h.csv"], ["o.csv"], "h.csv", "t", ("x1e-3",)),
    ("analyze", [*ANA, "--weight", "7.85e5", "--ground-motion", "g.csv"], ["o.csv", "s.json"],
     "g.csv", "ag_x", ACC_SLIPS),
    ("analyze", [*ANA, "--weight", "7.85e5", "--ground-motion", "g.csv"], ["o.csv", "s.json"],
     "g.csv", "ag_y", ACC_SLIPS),
    ("analyze", [*ANA, "--weight", "7.85e5", "--ground-motion", "g.csv"], ["o.csv", "s.json"],
     "g.csv", "ag_z", ACC_SLIPS),
    ("analyze", [*ANA, "--weight", "7.85e5", "--ground-motion", "g.AT2"], ["o.csv", "s.json"],
     "g.AT2", "ag_x", ("x1e-3", "x1e3", "in cm/s^2")),
    ("analyze", [*ANA, "--structure", "structure.json", "--ground-motion", "gm.csv"],
     ["o.csv", "s.json"], "structure.json", "mass", ("x1e-3", "x1e3")),
    ("design simplified", ["design", "simplified", "--period", "3", "--alpha", "2", "--record",
                           "g.csv", "--out", "d.json"], ["d.json"], "g.csv", "ag_x", ACC_SLIPS),
    ("cosim", COSIM + ["--bearing", "bearing.json", "--ground-motion", "g.csv"], ["o.csv"],
     "g.csv", "ag_x", ACC_SLIPS),
    ("cosim", COSIM + ["--bearing", "bearing.json", "--ground-motion", "g.csv"], ["o.csv"],
     "g.csv", "ag_y", ACC_SLIPS),
    ("cosim", COSIM + ["--bearing", "bearing.json", "--ground-motion", "gm.csv"], ["o.csv"],
     "model.py", "W", LOAD_SLIPS),
    # x1e3 only: run anyway, a thousandth of the load ends by the divergence stop (exit 1, a
    # run, not a hard limit); its refusal is test_hybrid_structures.py's
    ("hybrid", [*HYB, "--structure", "model.py", "--bearing", "table2.5-group1-proto1",
                "--ground-motion", "gm.csv"], ["hs.json"], "model.py", "W", ("x1e3",)),
    *[(command, base, outs, "b.json", key, slips) for command, base, outs in (
        ("simulate", [*SIM[:2], "b.json", *SIM[3:], "--history", "history.csv",
                      "--vertical-load", "7.85e5"], ["o.csv"]),
        ("analyze", [*ANA[:2], "b.json", *ANA[3:], "--weight", "7.85e5", "--ground-motion",
                     "gm.csv"], ["o.csv", "s.json"]),
        ("design simplified", ["design", "simplified", "--bearing", "b.json", "--sds", "1",
                               "--sd1", "0.6", "--out", "d.json"], ["d.json"]),
        ("cosim", [*COSIM, "--bearing", "b.json", "--ground-motion", "gm.csv"], ["o.csv"]))
      for key, slips in (("lengths", DISP_SLIPS), ("p_ref", ("in MPa",)),
                         ("temperature0", ("in K",)))],
    *[(command, base, outs, "structure.json", key, slips)
      for command, base, outs in (
          ("analyze", [*ANA, "--structure", "structure.json", "--ground-motion", "gm.csv"],
           ["o.csv", "s.json"]),
          ("hybrid", [*HYB_S, "--structure", "structure.json"], ["hs.json"]))
      for key, slips in (("stiffness", ("x1e-3", "x1e3")), ("height", ("in mm", "in cm")),
                         *((("mass", ("x1e-3", "x1e3")),) if command == "hybrid" else ()))],
    ("hybrid", [*HYB, "--structure", "structure.json", "--bearing", "table2.5-group1-proto1",
                "--ground-motion", "g.csv"], ["hs.json"], "g.csv", "ag_x", ACC_SLIPS),
    *[(command, base, [], "p.csv", key, slips) for command, base in (
        ("replay", ["replay", "--protocol", "p.csv", "--bearing", "table2.5-group1-proto1",
                    "--check-only"]),)
      for key, slips in (("ux", DISP_SLIPS), ("W", LOAD_SLIPS))],
    *[(command, base, outs, "b.json", key, slips) for command, base, outs in (
        ("replay", ["replay", "--protocol", "smoke", "--bearing", "b.json", "--check-only"], []),
        ("hybrid", [*HYB, "--structure", "structure.json", "--ground-motion", "gm.csv",
                    "--bearing", "b.json"], ["hs.json"]))
      for key, slips in (("lengths", DISP_SLIPS), ("p_ref", ("in MPa",)))],
    *[("study run", STUDY, ["t.parquet"], "st.json", key, slips) for key, slips in
      (("structure.weight", LOAD_SLIPS), ("record_sets[0].pga", ACC_SLIPS),
       ("periods", ("x1e-3",)))],  # x1e3: beyond the spectra, refused by the study itself
]


def _files(w: Path, name: str, column: str, factor: float) -> None:
    """The input ``name`` in ``w`` with ``column`` times ``factor``."""
    if name == "p.csv":  # a replay protocol: t, ux, W at the control rate
        t = np.arange(0, 2.0, 0.001)
        cols = {"t": t, "ux": 0.05 * np.sin(math.pi * t), "W": np.full(t.size, 7.85e5)}
        cols[column] = cols[column] * factor
        (w / name).write_text(_csv(",".join(cols), *cols.values()))
    elif name == "h.csv":
        t = np.arange(0, 1.0, 0.005)
        cols = {"t": t, "ux": 0.05 * np.sin(2 * math.pi * t), "uy": 0.03 * np.cos(2 * math.pi * t),
                "W": np.full(t.size, 7.85e5)}
        cols[column] = cols[column] * factor
        (w / name).write_text(_csv(",".join(cols), *cols.values()))
    elif name == "g.csv":
        t = np.arange(0, 2.0, 0.01)
        env = np.exp(-t)
        cols = {"t": t, "ag_x": 2.0 * np.sin(2 * math.pi * t) * env,
                "ag_y": 1.5 * np.cos(2 * math.pi * t) * env, "ag_z": 1.0 * np.sin(5 * t) * env}
        cols[column] = cols[column] * factor
        (w / name).write_text(_csv(",".join(cols), *cols.values()))
    elif name == "g.AT2":
        lines = (w / "gm.AT2").read_text().splitlines()
        vals = [f"{float(v) * factor:.7E}" for ln in lines[4:] for v in ln.split()]
        (w / name).write_text("\n".join(lines[:4] + ["  ".join(vals[i:i + 5])
                                                      for i in range(0, len(vals), 5)]) + "\n")
    elif name == "b.json":  # a PTV bearing: lengths, the reference pressure, the temperature
        from bearing_model.presets import PRESETS

        d = json.loads(json.dumps(PRESETS["table2.5-group2-ptv"]))
        for ring in d["rings"]:
            if column == "lengths":
                ring["outer_radius"] *= factor
            elif column == "temperature0":
                ring["friction"]["temperature0"] += factor  # "in K": 273.15 added
            else:
                ring["friction"][column] *= factor
        if column == "lengths":
            d["radius_of_curvature"] *= factor
            d["pad_radius"] *= factor
        (w / name).write_text(json.dumps(d))
    elif name == "st.json":
        d = json.loads((ROOT / "studies" / "small.json").read_text())
        if column == "structure.weight":
            d["structure"]["weight"] = 7.85e5 * factor
        elif column == "periods":
            d["periods"] = [T * factor for T in d["periods"]]
        else:
            d["record_sets"][0]["pga"] *= factor
        (w / name).write_text(json.dumps(d))
    elif name == "model.py":  # the isolators' vertical load W of the OpenSees model
        text = (w / name).read_text()
        line = "W = 4 * MASS * G / 4"
        assert line in text
        (w / name).write_text(text.replace(line, f"W = ({line[4:]}) * {factor!r}"))
    elif name == "structure.json":
        d = json.loads((w / name).read_text())
        for f in d["floors"]:
            f.setdefault("height", 3.0)
            if column == "mass":
                f["mass"] *= factor
            else:
                f[column] *= factor
        if column == "mass":
            d["base_mass"] *= factor
        (w / name).write_text(json.dumps(d))
    else:  # pragma: no cover
        raise AssertionError(name)


def _value(v: float) -> str:
    return f"{v:.6g}"


def _cases() -> list[tuple[str, str, list[str], list[str], tuple[str, ...], str, str]]:
    """(id, command, argv, outputs, expected texts, file, column) of every case."""
    out = []
    for command, base, outs, option, valid, slips in OPTIONS:
        for s in slips:
            v = valid * SLIP[s]
            argv = [a for i, a in enumerate(base)
                    if a != option and (i == 0 or base[i - 1] != option)]
            out.append((f"{command} {option} {s}", command, [*argv, f"{option}={v!r}"], outs,
                        (option, _value(v), ACCEPT, "?"), "", ""))
    for command, base, outs, name, column, slips in COLUMNS:
        for s in slips:
            field = ("--structure" if column == "mass" else f"floors[0].{column}"
                     if name == "structure.json" else column)
            expect: tuple[str, ...] = (field, ACCEPT, "?")
            if name == "st.json":
                expect = (column, ACCEPT, "?")
            elif name == "b.json":
                expect = ("pad_radius" if column == "lengths" else column, "--bearing b.json",
                          ACCEPT, "?")
            elif name == "structure.json":
                expect = (field, "--structure structure.json", ACCEPT, "?")
            elif name == "model.py":
                option = "--structure" if command == "hybrid" else "--opensees"
                expect = ("isolators[0]", f"{option} model.py", ACCEPT, "?")
            elif column in ("ux", "uy") and s != "x1e-3":
                expect = ("'ux", "row ", "t = ", "has failed", "?")  # never accepted
            elif column == "t":
                expect = ("'t,ux", ACCEPT, "?", "row ", "t = ")
            elif column != "mass":
                expect = (*expect, "row ", "t = ")
            out.append((f"{command} {name}:{column} {s}", command, base, outs, expect, name,
                        f"{column}:{s}"))
    return out


CASES = _cases()


@pytest.mark.parametrize(("command", "argv", "outs", "expect", "name", "col"),
                         [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_unit_slip_refused_with_hint_or_accepted(command, argv, outs, expect, name, col):
    with workdir() as w:
        shutil.copy(ROOT / "examples" / "data" / "rig-log.mcap", w / "rig-log.mcap")
        shutil.copy(ROOT / "examples" / "opensees" / "frame_3story.py", w / "model.py")
        inputs = [w / a for a in argv if (w / a).is_file()]
        if name:
            column, slip = col.split(":")
            _files(w, name, column, SLIP[slip])
            inputs.append(w / name)
        check(f"unit slips: {command}", argv, w, inputs, [w / o for o in outs], expect=expect)
        if command == "study run" and not SLOW:
            return  # a study with --accept-unusual starts a dask cluster: VFS_FUZZ=slow runs it
        kind = "unit slips accepted"
        rc = check(kind, [*argv, ACCEPT], w, inputs, [w / o for o in outs], may_succeed=True)
        # counted as run, or refused by a hard limit of the field (the bearing failed, ...)
        for c in (TRIED, HELD):
            c[kind] -= 1
            if not c[kind]:
                del c[kind]
            c[kind + (": ran" if rc == 0 else ": hard limit")] += 1
        if rc == 0:
            assert all((w / o).exists() for o in outs), argv
