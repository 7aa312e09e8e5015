"""Long logs (issue 31): the generator writes what a bridge run writes; the fit of a long record
keeps what docs/calibration.md says it keeps (whole cycles of every kind, spread over the test,
within the budget; nothing of the ramps and rests) and prepares them as a preparation of the
whole record would; the per-cycle friction covers every cycle; vfs calibrate and vfs report say
what they kept; a long log's fit recovers the specimen as a 3-cycle log's does."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bearing_model.calibration import fit, read_calibration_log
from bearing_model.calibration.cycles import (
    MIN_CYCLES,
    cycle_index,
    cycle_samples,
    fit_selection,
    per_cycle_friction,
    prepare_parts,
)
from bearing_model.calibration.long_log import SPECIMEN, THREE_CYCLES, write_long_log
from bearing_model.calibration.smoothing import MAX_GAP_S, smooth
from bearing_model.cli import main
from bearing_model.io import rig_log as F
from bearing_model.spec import load_bearing

ROOT = Path(__file__).resolve().parents[3]
#: two kinds of cycle: 2 at +-0.1 m and 0.25 m/s, 1 at +-0.05 m and 0.1 m/s, 1 s rests
BLOCK = (("harmonic", 0.1, 0.25, 2), ("rest", 1.0), ("harmonic", 0.05, 0.1, 1), ("rest", 1.0))
#: 60 s of BLOCK: 4 blocks of 15.824 s, 3 cycles each
CYCLES = 12
TRUTH = {"mu_max[0]": 0.064, "mu_max[1]": 0.088, "mu_ratio": 0.45, "alpha": 30.0}


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("long")
    out = {"long": d / "long.mcap", "three": d / "three.mcap", "fast": d / "fast.mcap"}
    made = write_long_log(out["long"], 60.0, block=BLOCK, seed=1)
    assert made["cycles"] == CYCLES and made["n"] == 4 * 15_824  # 7.54 s, 1 s, 6.284 s, 1 s
    write_long_log(out["three"], 1.0, block=THREE_CYCLES, seed=2)
    write_long_log(out["fast"], 60.0, block=(*THREE_CYCLES, ("rest", 2.0)), seed=3)
    return out


@pytest.fixture(scope="module")
def record(logs):
    return read_calibration_log(logs["long"]).to_record()


def test_the_generator_writes_what_a_bridge_writes(logs):
    bridge = F.read_log(ROOT / "examples" / "data" / "rig-log.mcap")  # vfs replay --simulated
    ours = F.read_log(logs["long"])
    assert ours["complete"] and ours["error"] is None
    assert set(ours["messages"]) == set(bridge["messages"]) == set(F.TOPICS)
    assert set(bridge["metadata"]) <= set(ours["metadata"])
    for topic in F.TOPICS[:3]:  # the same fields in every message of a topic
        assert {frozenset(m) for m in ours["messages"][topic]} == \
            {frozenset(m) for m in bridge["messages"][topic]}, topic
    s = F.scan(logs["long"], (Exception,))
    for ch in s.channels.values():
        assert json.loads(s.schemas[ch.schema_id].data) == F.SCHEMAS[ch.topic][1]
    log = F.read_rig_log(logs["long"])
    assert log.n_skipped == 0 and log.time_field == "t_rig" and log.rig_effects is not None
    assert np.allclose(log.ux * 1e6, np.round(log.ux * 1e6), atol=1e-6)  # the DBC's 1 um
    assert np.allclose(log.Fx * 2, np.round(log.Fx * 2), atol=1e-6)  # and 0.5 N
    assert [r["friction"] for r in log.specimen["rings"]] == [r["friction"]
                                                             for r in SPECIMEN["rings"]]
    assert int(np.nanmax(log.cycle)) == CYCLES  # the protocol's cycle numbers, from setpoints
    assert int(ours["metadata"]["summary"]["n_measurements"]) == log.n


def test_a_killed_generator_log_is_a_killed_bridge_log(tmp_path):
    p = tmp_path / "killed.mcap"
    write_long_log(p, 20.0, block=BLOCK, finish=False)
    assert not F.read_log(p)["complete"]
    log = F.read_rig_log(p, allow_truncated=True)
    assert log.truncated and log.n > 10_000 and "summary" not in log.metadata


def test_a_record_within_the_budget_is_fitted_whole(record):
    sel = fit_selection(record, record.n)
    assert sel.index is None and sel.info["rule"] == "every sample"
    assert sel.take(record) is record and "every sample" in sel.text()
    assert fit_selection(record, 0).index is None  # 0: no limit


@pytest.mark.parametrize("budget", [8_000, 20_000, 45_000])
def test_a_long_record_keeps_whole_cycles_of_every_kind_spread_within_the_budget(record, budget):
    sel = fit_selection(record, budget)
    info, cyc = sel.info, cycle_index(record)
    kept = set(np.unique(cyc[sel.index]).tolist())
    assert 0 not in kept  # nothing of the ramps, rests and partial cycles
    for k, samples in cycle_samples(cyc):  # a kept cycle is kept whole
        idx = np.arange(record.n)[samples]
        assert np.isin(idx, sel.index).all() == (k in kept) and (
            k in kept or not np.isin(idx, sel.index).any()), k
    assert info["cycles"] == sorted(kept) and info["cycles_kept"] == len(kept)
    assert info["n_samples"] == sel.index.size <= max(budget, _smallest(record, cyc, MIN_CYCLES))
    kinds = info["by_kind"]
    assert len(kinds) == 2 and all(k["kept"] >= 1 for k in kinds)  # both kinds represented
    assert sum(k["cycles"] for k in kinds) == info["cycles_total"] == CYCLES
    # spread: the kept cycles of the larger kind reach into the first and the last third
    big = [k for k, _ in cycle_samples(cyc) if k % 3 != 0]
    mine = [k for k in sorted(kept) if k in big]
    if len(mine) >= 2:
        assert mine[0] <= big[len(big) // 3] and mine[-1] >= big[2 * len(big) // 3]
    # in proportion to the kinds' shares, within one cycle of each kind
    for k in kinds:
        length = _length(record, cyc, k)
        assert abs(k["kept"] * length - k["share"] * info["n_samples"]) <= 1.5 * length + 1


def _length(record, cyc, kind) -> float:
    """The mean length of the cycles of ``kind`` (by its amplitude)."""
    lens = [int(np.arange(record.n)[s].size) for k, s in cycle_samples(cyc)
            if abs(0.5 * np.ptp(record.ux[s]) - kind["amplitude_m"]) < 0.01]
    return float(np.mean(lens))


def _smallest(record, cyc, n) -> int:
    lens = sorted(int(np.arange(record.n)[s].size) for _, s in cycle_samples(cyc))
    return int(sum(lens[-n:]))


def test_the_kept_cycles_are_prepared_as_the_whole_record_would_be(record):
    sel = fit_selection(record, 20_000)
    parts = prepare_parts(record, sel.parts, 0.01)
    whole = record.prepared(0.01).take(sel.index)
    assert parts.meta["kinematics"] == whole.meta["kinematics"] == "fused (window 0.2 s)"
    for k, scale in (("ux", 0.1), ("vx", 0.25), ("W", 1.2e6), ("Fx", 1e5)):
        assert np.max(np.abs(getattr(parts, k) - getattr(whole, k))) < 1e-9 * scale, k
    assert np.array_equal(parts.t, whole.t)


def test_the_per_cycle_friction_of_a_long_record_covers_every_cycle(record):
    spec = load_bearing(SPECIMEN)
    whole, drift = per_cycle_friction(record.prepared(0.01), spec)
    windows, drift_w = per_cycle_friction(
        record, spec, window=9_000,
        prepare=lambda parts: prepare_parts(record, parts, 0.01, True, True))
    assert [c["cycle"] for c in windows] == [c["cycle"] for c in whole] == list(
        range(1, CYCLES + 1))
    for a, b in zip(windows, whole, strict=True):
        assert a["mu_eff"] == pytest.approx(b["mu_eff"], rel=1e-9)
        assert [m is None for m in a["mu_max"]] == [m is None for m in b["mu_max"]]
        assert [m for m in a["mu_max"] if m is not None] == pytest.approx(
            [m for m in b["mu_max"] if m is not None], rel=1e-9)
    assert drift_w["text"] == drift["text"]


def test_smoothing_does_not_bridge_a_long_gap():
    t = np.concatenate([np.arange(0, 2, 1e-3), np.arange(10, 12, 1e-3)])
    x = np.sin(3 * t) + 0.01 * np.random.default_rng(0).standard_normal(t.size)
    n = t.size // 2
    split = np.concatenate([smooth(t[:n], x[:n], 0.05), smooth(t[n:], x[n:], 0.05)])
    assert np.array_equal(smooth(t, x, 0.05), split) and 10 - 2 > MAX_GAP_S


def _errors(params: dict[str, float]) -> dict[str, float]:
    return {k: abs(params[k] / v - 1) for k, v in TRUTH.items()}


def test_a_long_log_recovers_the_specimen_as_a_three_cycle_log_does(logs):
    """The same specimen: 3 EUCENTRE cycles, and 60 s of them with rests, fitted on whole
    cycles (budget 20,000 samples). Limits as the accuracy tests' (2 %, 5 %, 15 %); the long
    log no further from the truth than twice the 3-cycle log's error or 0.1 %."""
    start = load_bearing("table2.5-group2")
    three = fit(read_calibration_log(logs["three"]).to_record(), start)
    long = fit(read_calibration_log(logs["fast"]).to_record(), start, max_samples=20_000)
    assert long.selection["rule"] == "whole cycles" and long.selection["cycles_kept"] >= 3
    assert len(long.per_cycle) == long.selection["cycles_total"] == 12
    e3, el = _errors(three.params), _errors(long.params)
    for k, lim in (("mu_max[0]", 0.02), ("mu_max[1]", 0.02), ("mu_ratio", 0.05),
                   ("alpha", 0.15)):
        assert e3[k] < lim and el[k] < lim, (k, e3[k], el[k])
        assert el[k] <= max(2 * e3[k], 1e-3), (k, e3[k], el[k])


def test_vfs_calibrate_and_report_say_what_they_kept(logs, tmp_path, capsys):
    out, rep = tmp_path / "c.json", tmp_path / "rep"
    assert main(["calibrate", str(logs["long"]), "--fit-samples", "20000", "--out",
                 str(out)]) == 0
    text = capsys.readouterr().out
    assert "samples fitted: every sample of" in text and f"of {CYCLES} cycles" in text
    cal = json.loads(out.read_text())["calibration"]
    assert cal["selection"]["rule"] == "whole cycles" and cal["selection"]["max_samples"] == 20000
    assert len(cal["per_cycle"]) == CYCLES
    assert main(["report", str(logs["long"]), "--calibration", str(out), "--fit-samples",
                 "20000", "--out", str(rep)]) == 0
    page = (rep / "index.html").read_text()
    assert "Samples predicted and drawn:</b> every sample of" in page
    assert main(["calibrate", str(logs["long"]), "--fit-samples", "0", "--out",
                 str(out)]) == 0
    assert "samples fitted: every sample: " in capsys.readouterr().out
    assert json.loads(out.read_text())["calibration"]["selection"]["rule"] == "every sample"


def test_a_bad_fit_samples_is_one_line(logs, tmp_path, capsys):
    rc = main(["calibrate", str(logs["long"]), "--fit-samples", "-5", "--out",
               str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--fit-samples" in err, err
