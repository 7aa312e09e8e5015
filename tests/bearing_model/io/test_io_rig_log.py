"""The rig-log format of bearing_model.io.rig_log round trip: one writer core behind both writers
(rig_bridge's McapLogger thread and write_rig_log), read back by both readers (read_log,
read_rig_log), the schemas in the files equal to the one definition; RigEffects as the one owner
of the effect names, defaults and formula."""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from bearing_model.errors import InputError
from bearing_model.io import rig_log as F

N = 400
RATE = 500.0


def _columns() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """A plausible sliding test: measurement and setpoint columns (SI)."""
    t = np.arange(N) / RATE
    w = 2 * math.pi * 0.5
    ux = 0.1 * np.sin(w * t)
    vx = 0.1 * w * np.cos(w * t)
    W = np.full(N, 7.85e5)
    Fx = 0.06 * W * np.tanh(vx / 0.002) + W * ux / 4.5
    z = np.zeros(N)
    meas = {"seq": np.arange(N), "t": t, "ux": ux, "uy": z, "vx": vx, "vy": z, "W": W, "Fx": Fx,
            "Fy": z, "temperature": np.full(N, 21.5), "status": np.zeros(N, dtype=int)}
    sp = {"seq": np.arange(N), "t": t, "ux": ux, "uy": z, "W": W,
          "mode": np.array(["run"] * N), "cycle": (t * 0.5).astype(int) + 1}
    return meas, sp


def _rows(cols: dict[str, np.ndarray]) -> list[dict]:
    lists = {k: v.tolist() for k, v in cols.items()}
    return [{k: v[i] for k, v in lists.items()} for i in range(N)]


METADATA = {
    "bearing": {"name": "g2", "weight_N": 7.85e5, "json": json.dumps({"name": "g2"})},
    "rig_effects": F.EUCENTRE_SIM_EFFECTS.to_metadata(),
}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """The same run written by the logger thread and by write_rig_log."""
    from rig_bridge.log import McapLogger

    d = tmp_path_factory.mktemp("fmt")
    meas, sp = _columns()
    t0 = 1_700_000_000_000_000_000
    thread = d / "thread.mcap"
    lg = McapLogger(thread, metadata=METADATA, attachments=[("a.txt", "text/plain", b"hi")])
    for s, m in zip(_rows(sp), _rows(meas), strict=True):
        ts = t0 + round(s["t"] * 1e9)
        lg.log(F.SETPOINT_TOPIC, s, ts)
        lg.log(F.MEASUREMENT_TOPIC, m, ts + 500_000)
        lg.log(F.PREDICTION_TOPIC, {"seq": m["seq"], "Fx": m["Fx"], "Fy": 0.0, "N": m["W"],
                                    "mu": math.nan}, ts + 600_000)
    lg.log(F.EVENT_TOPIC, {"seq": N - 1, "kind": "stop", "level": "info", "message": "done"})
    lg.finish({"n_measurements": N, "rms_over_peak": 0.01})
    assert lg.error is None and lg.n_written == 3 * N + 1
    arrays = d / "arrays.mcap"
    F.write_rig_log(arrays, meas, setpoint=sp, metadata=METADATA, start_time_ns=t0)
    return {"thread": thread, "arrays": arrays, "meas": meas, "sp": sp}


def _file_schemas(path: Path) -> dict[str, tuple[str, str, dict]]:
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    out = {}
    for ch in summary.channels.values():
        sch = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "json"
        out[ch.topic] = (sch.name, sch.encoding, json.loads(sch.data))
    return out


@pytest.mark.parametrize("which", ["thread", "arrays"])
def test_schemas_in_the_file_are_the_one_definition(logs, which):
    got = _file_schemas(logs[which])
    want = F.TOPICS if which == "thread" else (F.SETPOINT_TOPIC, F.MEASUREMENT_TOPIC)
    assert set(got) == set(want)
    for topic in want:
        name, enc, schema = got[topic]
        assert (name, enc) == (F.SCHEMAS[topic][0], "jsonschema")
        assert schema == F.SCHEMAS[topic][1]
    assert F.SCHEMAS[F.MEASUREMENT_TOPIC][1]["required"] == list(F.MEASUREMENT_FIELDS)


@pytest.mark.parametrize("which", ["thread", "arrays"])
def test_raw_reader_gives_back_what_was_written(logs, which):
    out = F.read_log(logs[which])
    assert out["complete"] and out["error"] is None
    assert out["messages"][F.MEASUREMENT_TOPIC] == _rows(logs["meas"])
    assert out["messages"][F.SETPOINT_TOPIC] == _rows(logs["sp"])
    times = out["log_times"][F.MEASUREMENT_TOPIC]
    assert times[1] - times[0] == round(1e9 / RATE)
    md = out["metadata"]
    assert md["vfs_rig_log"]["format_version"] == F.FORMAT_VERSION
    assert md["bearing"]["weight_N"] == "785000.0"  # floats in repr
    assert md["rig_effects"] == F.EUCENTRE_SIM_EFFECTS.to_metadata()
    if which == "thread":
        assert out["attachments"] == {"a.txt": b"hi"}
        assert md["summary"] == {"n_measurements": str(N),
                                 "rms_over_peak": "0.01"}
        pred = out["messages"][F.PREDICTION_TOPIC]
        assert len(pred) == N and pred[0]["mu"] is None  # NaN logged as null
        assert out["messages"][F.EVENT_TOPIC][0]["kind"] == "stop"
        arr = F.log_arrays(logs[which])
        assert np.all(np.isnan(arr["mu_pred"])) and arr["complete"]
        np.testing.assert_array_equal(arr["Fx_pred"], logs["meas"]["Fx"])
        np.testing.assert_array_equal(arr["cycle"], logs["sp"]["cycle"])


@pytest.mark.parametrize("which", ["thread", "arrays"])
def test_array_reader_gives_back_what_was_written(logs, which):
    log = F.read_rig_log(logs[which])
    assert not log.truncated and log.n == N
    np.testing.assert_array_equal(log.seq, np.arange(N))
    for k in F.SAMPLE_FIELDS:
        np.testing.assert_array_equal(getattr(log, k), logs["meas"][k])
    np.testing.assert_array_equal(log.cycle, logs["sp"]["cycle"])
    np.testing.assert_array_equal(log.extra["temperature"], logs["meas"]["temperature"])
    assert log.rig_effects == F.EUCENTRE_SIM_EFFECTS
    assert log.weight == 7.85e5 and log.bearing == {"name": "g2"}
    if which == "thread":
        np.testing.assert_array_equal(log.prediction["Fx"], logs["meas"]["Fx"])
        assert np.all(np.isnan(log.prediction["mu"]))
        assert [e["kind"] for e in log.events] == ["stop"]


def test_both_writers_write_the_same_messages(logs):
    a, b = F.read_log(logs["thread"]), F.read_log(logs["arrays"])
    for topic in (F.SETPOINT_TOPIC, F.MEASUREMENT_TOPIC):
        assert a["messages"][topic] == b["messages"][topic]
        assert a["log_times"][topic] == b["log_times"][topic]


def test_non_finite_values_are_null_and_rejected_by_the_array_reader(tmp_path):
    meas, _ = _columns()
    meas["W"] = meas["W"].copy()
    meas["W"][5] = math.inf
    p = tmp_path / "inf.mcap"
    F.write_rig_log(p, meas)
    assert F.read_log(p)["messages"][F.MEASUREMENT_TOPIC][5]["W"] is None
    with pytest.raises(InputError, match="row 5") as e:
        F.read_rig_log(p)
    assert e.value.field == "W"


def test_a_log_without_footer_reads_up_to_its_last_chunk(tmp_path):
    meas, sp = _columns()
    p = tmp_path / "killed.mcap"
    F.write_rig_log(p, meas, setpoint=sp, finish=False, chunk_size=4096)
    raw = F.read_log(p)
    assert not raw["complete"]
    n = len(raw["messages"][F.MEASUREMENT_TOPIC])
    assert 0 < n < N
    log = F.read_rig_log(p, allow_truncated=True)
    assert log.truncated and log.n == n


def test_the_documented_recovery_recipe_reads_what_read_log_reads(tmp_path, monkeypatch):
    """docs/rig-log-format.md's recipe for a killed log with mcap alone, run as printed (in a
    directory holding its ``killed.mcap``): the messages read_log finds, each topic's in the same
    order."""
    doc = (Path(__file__).resolve().parents[3] / "docs" / "rig-log-format.md").read_text()
    blocks = [b.split("```", 1)[0] for b in doc.split("```python\n")[1:]]
    recipe = next(b for b in blocks if "NonSeekingReader" in b)
    recipe = "\n".join(line[2:] if line.startswith("  ") else line
                       for line in recipe.splitlines())  # the list item's indent
    meas, sp = _columns()
    F.write_rig_log(tmp_path / "killed.mcap", meas, setpoint=sp, finish=False, chunk_size=4096)
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(recipe, "docs/rig-log-format.md", "exec"), ns)
    raw = F.read_log(tmp_path / "killed.mcap")
    assert not raw["complete"]
    got = [(t, json.loads(d)) for t, _, d in ns["messages"]]
    assert len(got) == sum(map(len, raw["messages"].values())) > 0
    for topic, msgs in raw["messages"].items():  # each topic's messages in the same order
        assert [m for t, m in got if t == topic] == msgs, topic


def test_writer_core_refuses_unknown_topics(tmp_path):
    with open(tmp_path / "x.mcap", "wb") as fh:
        w = F.RigLogWriter(fh, library="test")
        with pytest.raises(ValueError, match="unknown rig-log topic"):
            w.start(topics=["/rig/other"])
    with open(tmp_path / "y.mcap", "wb") as fh:
        w = F.RigLogWriter(fh, library="test")
        w.start(topics=[F.MEASUREMENT_TOPIC])
        with pytest.raises(ValueError, match="no channel"):
            w.write(F.EVENT_TOPIC, {"seq": 0}, 0)


def test_written_by_write_rig_log_is_readable_by_mcap_core(logs, node_reader):
    """@mcap/core (Foxglove's reader) reads what write_rig_log writes."""
    for mode in ("indexed", "stream"):
        ts = node_reader(mode, logs["arrays"])
        assert ts["topics"] == {F.SETPOINT_TOPIC: N, F.MEASUREMENT_TOPIC: N}, mode
        assert ts["lastSeq"][F.MEASUREMENT_TOPIC] == N - 1


# --------------------------------------------------------------------------------------------
def test_rig_effects_field_names_are_the_metadata_and_rig_file_keys():
    from rig_bridge.rig import RIG_FRICTION_FORMULA, RigDescription, load_rig

    names = [f.name for f in fields(F.RigEffects)]
    md = F.EUCENTRE_SIM_EFFECTS.to_metadata()
    assert list(md) == [*names, "formula", "version"] and md["formula"] == RIG_FRICTION_FORMULA
    assert md["version"] == str(F.RIG_EFFECTS_VERSION) == "2"
    assert F.RigEffects.from_metadata(md) == F.EUCENTRE_SIM_EFFECTS
    assert set(load_rig("eucentre-sim").to_dict()["effects"]) == set(names)
    assert set(F.V1_SHORT_NAMES.values()) == set(names)
    # the two meanings of a missing key: a log's means "no such effect", a rig file's eucentre-sim
    assert F.RigEffects.from_metadata({"platen_mass_kg": "10.0"}) == F.RigEffects(
        platen_mass_kg=10.0)
    assert not F.RigEffects().any
    rig = RigDescription.from_dict({"effects": {"platen_mass_kg": 10.0}})
    assert rig.effects == F.RigEffects(**{**vars(F.EUCENTRE_SIM_EFFECTS), "platen_mass_kg": 10.0})
    assert RigDescription().effects == load_rig(None).effects == F.EUCENTRE_SIM_EFFECTS


def test_rig_effects_have_one_spelling():
    e = F.EUCENTRE_SIM_EFFECTS
    for short in F.V1_SHORT_NAMES:
        with pytest.raises(AttributeError, match=short):
            getattr(e, short)
    block = e.to_block()
    assert block["version"] == F.RIG_EFFECTS_VERSION and not set(block) & set(F.V1_SHORT_NAMES)
    assert F.RigEffects.from_metadata(block) == e


def test_rig_effects_version_1_blocks_are_migrated():
    """A version-1 block (no ``version``): a calibrated file's short names, or a log's long
    ones, read as the fields; an unknown version or a field given twice names the key."""
    e = F.EUCENTRE_SIM_EFFECTS
    old = {short: getattr(e, name) for short, name in F.V1_SHORT_NAMES.items()}
    assert F.RigEffects.from_metadata(old) == e
    assert F.migrate_rig_effects({"platen_mass": 1.0, "formula": "x"}) == {
        "platen_mass_kg": 1.0, "formula": "x"}
    assert F.RigEffects.from_metadata({"platen_mass_kg": "3.0"}) == F.RigEffects(
        platen_mass_kg=3.0)  # a version-1 log's metadata
    with pytest.raises(InputError, match="unsupported rig-effects version") as err:
        F.RigEffects.from_metadata({"version": "3"})
    assert err.value.field == "rig_effects.version"
    with pytest.raises(InputError, match="both") as err:
        F.migrate_rig_effects({"platen_mass": 1.0, "platen_mass_kg": 2.0}, "x")
    assert err.value.field == "x.platen_mass_kg"
    with pytest.raises(InputError):  # version 2 has no short names
        F.RigEffects.from_metadata({"version": 2, "platen_mass": "x", "noise_F_N": "bad"})


@pytest.mark.parametrize("key, value, text", [
    ("rig_friction_N", "-1", ">= 0"), ("noise_F_N", "inf", "finite"),
    ("rig_friction_vref_m_s", "0", "> 0"), ("platen_mass_kg", "heavy", "not a number")])
def test_rig_effects_metadata_errors_name_the_key(key, value, text):
    with pytest.raises(InputError, match=text) as e:
        F.RigEffects.from_metadata({key: value})
    assert e.value.field == f"rig_effects.{key}"


def test_scalar_and_vectorised_rig_force_agree():
    rng = np.random.default_rng(3)
    v = rng.normal(0, 0.01, (2, 50))
    v[:, :3] = 0.0  # at rest
    a = rng.normal(0, 1.0, (2, 50))
    W = rng.normal(5e5, 4e5, 50)  # some tensile samples: no rig friction from those
    e = F.RigEffects(platen_mass_kg=4000.0, rig_friction_N=1000.0, rig_friction_coeff=0.002,
                     rig_friction_vref_m_s=0.003, rig_viscous_Ns_per_m=1500.0)
    fx, fy = e.force_array(v[0], v[1], a[0], a[1], W)
    for i in range(50):
        sx, sy = e.force(float(v[0, i]), float(v[1, i]), float(a[0, i]), float(a[1, i]),
                         float(W[i]))
        assert sx == pytest.approx(fx[i], rel=1e-12, abs=1e-9)
        assert sy == pytest.approx(fy[i], rel=1e-12, abs=1e-9)
    assert fx[0] == pytest.approx(4000.0 * a[0, 0])  # at rest: inertia only


def test_import_paths_give_the_one_definition():
    import rig_bridge
    import rig_bridge.rig as rrig

    assert rrig.RigEffects is F.RigEffects
    assert rig_bridge.read_log is F.read_log
    assert rig_bridge.log_arrays is F.log_arrays


# -- the rig's clock (issue 13): t_rig, underruns, publish_time ----------------------------------
def test_measurement_schema_has_the_rig_clock_fields_optional():
    props = F.SCHEMAS[F.MEASUREMENT_TOPIC][1]["properties"]
    assert props["t_rig"]["description"].startswith("[s] ")
    assert props["underruns"]["type"] == "integer"
    assert "t_rig" not in F.MEASUREMENT_FIELDS  # logs of other rigs need not have a clock
    # additive (1.x): older readers and older logs both still work
    assert F.FORMAT_VERSION.split(".")[0] == "1"


def test_t_rig_is_the_sample_time_of_the_readers(tmp_path):
    """A log with the rig's clock (here a time scale of 2: the rig runs at half the protocol's
    speed): the sample time is t_rig; a log without it keeps t."""
    meas, sp = _columns()
    clocked = dict(meas, t_rig=2.0 * meas["t"], underruns=np.zeros(N, dtype=int))
    clocked["vx"] = meas["vx"] / 2.0  # the velocity the rig measured on its own clock
    p = tmp_path / "clocked.mcap"
    F.write_rig_log(p, clocked, setpoint=sp, metadata=METADATA)
    log = F.read_rig_log(p)
    assert log.time_field == "t_rig"
    np.testing.assert_array_equal(log.t, clocked["t_rig"])
    np.testing.assert_array_equal(log.extra["t_protocol"], meas["t"])
    np.testing.assert_array_equal(log.extra["underruns"], 0)
    assert log.dt == pytest.approx(2.0 / RATE)
    arr = F.log_arrays(p)
    np.testing.assert_array_equal(arr["t_rig"], clocked["t_rig"])
    plain = tmp_path / "plain.mcap"
    F.write_rig_log(plain, meas, setpoint=sp, metadata=METADATA)
    old = F.read_rig_log(plain)
    assert old.time_field == "t" and "t_protocol" not in old.extra
    arr = F.log_arrays(plain)  # no t_rig in the log: t, and no underruns
    np.testing.assert_array_equal(arr["t_rig"], meas["t"])
    np.testing.assert_array_equal(arr["underruns"], 0)
    # the calibration's sample times are the rig's clock: its record and its acceleration
    from bearing_model.calibration import read_calibration_log

    rec = read_calibration_log(p).to_record(compensate=False)
    np.testing.assert_array_equal(rec.t, clocked["t_rig"])
    assert rec.velocity_consistent()  # du/dt on t_rig is the measured velocity


def test_t_rig_errors_name_the_field(tmp_path):
    meas, _ = _columns()
    t_rig = meas["t"].copy()
    t_rig[9] = t_rig[8]
    p = tmp_path / "bad_clock.mcap"
    F.write_rig_log(p, dict(meas, t_rig=t_rig))
    with pytest.raises(InputError, match="time does not increase") as e:
        F.read_rig_log(p)
    assert e.value.field == "t_rig" and "\n" not in str(e.value)
    t_rig[9] = math.nan
    F.write_rig_log(p, dict(meas, t_rig=t_rig))
    with pytest.raises(InputError, match="row 9") as e:
        F.read_rig_log(p)
    assert e.value.field == "t_rig"


def test_publish_time_is_the_rig_sample_time_log_time_the_receive_time(tmp_path):
    from rig_bridge.log import McapLogger

    meas, sp = _columns()
    t0 = 1_700_000_000_000_000_000
    p = tmp_path / "arrays.mcap"
    F.write_rig_log(p, dict(meas, t_rig=meas["t"]), setpoint=sp, start_time_ns=t0)
    raw = F.read_log(p)
    pub = np.array(raw["publish_times"][F.MEASUREMENT_TOPIC])
    logt = np.array(raw["log_times"][F.MEASUREMENT_TOPIC])
    np.testing.assert_array_equal(pub, t0 + np.round(meas["t"] * 1e9).astype(np.int64))
    np.testing.assert_array_equal(logt - pub, 500_000)
    assert raw["publish_times"][F.SETPOINT_TOPIC] == raw["log_times"][F.SETPOINT_TOPIC]
    q = tmp_path / "thread.mcap"
    lg = McapLogger(q)
    lg.log(F.MEASUREMENT_TOPIC, _rows(meas)[0], 2_000, 1_000)
    lg.log(F.EVENT_TOPIC, {"seq": 0, "kind": "k", "level": "info", "message": "m"}, 3_000)
    lg.finish()
    raw = F.read_log(q)
    assert raw["publish_times"][F.MEASUREMENT_TOPIC] == [1_000]
    assert raw["log_times"][F.MEASUREMENT_TOPIC] == [2_000]
    assert raw["publish_times"][F.EVENT_TOPIC] == raw["log_times"][F.EVENT_TOPIC] == [3_000]
