"""No value switches a hybrid test's safety stop off (issue 33, item 2): every setting of
``vfs hybrid`` is checked in rig_bridge.checks before anything is computed or a bus opened
(finite, positive, within bounds, naming the option), and a NaN in the divergence monitor stops
the test instead of disabling it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_hybrid import MODEL, RECORD, STRUCTURE, soft_specimen

from bearing_model.cli.main import main
from rig_bridge.checks import MAX_HYBRID_STEPS, check_hybrid_options
from rig_bridge.errors import RigError
from rig_bridge.hybrid.bridge import HybridOptions, prepare, rehearse
from rig_bridge.rig import load_rig

BASE = ["hybrid", "--structure", str(STRUCTURE), "--ground-motion", str(RECORD),
        "--bearing", MODEL, "--duration", "2"]

#: (option, value, the words the one line must hold)
BAD = [
    ("--divergence", "nan", "--divergence"), ("--divergence", "inf", "--divergence"),
    ("--divergence", "1e300", "trip_force_N"), ("--divergence", "0", "--divergence"),
    ("--divergence", "-5", "--divergence"), ("--friction-drift", "nan", "--friction-drift"),
    ("--friction-drift", "2", "--friction-drift"), ("--lead", "nan", "--lead"),
    ("--lead", "-1", "--lead"), ("--lead", "inf", "--lead"), ("--scale", "1e200", "--scale"),
    ("--scale", "0", "--scale"), ("--rate", "0", "--rate"), ("--rate", "nan", "--rate"),
    ("--rate", "1e12", "--rate"), ("--time-scale", "nan", "--time-scale"),
    ("--time-scale", "1e9", "--time-scale"), ("--look-ahead", "nan", "--look-ahead"),
    ("--look-ahead", "-1", "--look-ahead"), ("--estimator", "nan", "--estimator"),
    ("--duration", "nan", "--duration"), ("--watchdog", "nan", "--watchdog"),
    ("--watchdog", "0", "--watchdog"), ("--watchdog", "1e9", "--watchdog"),
    ("--trip-force", "nan", "--trip-force"), ("--trip-force", "1e300", "--trip-force"),
]


@pytest.mark.parametrize("mode", ["--rehearse", "run"])
@pytest.mark.parametrize("option, value, words", BAD)
def test_a_bad_setting_is_one_line_exit_2_and_nothing_written(
        tmp_path: Path, capsys: pytest.CaptureFixture, option: str, value: str, words: str,
        mode: str) -> None:
    """In a rehearsal and in a real run (which would open a bus next: none is named, so getting
    past the checks would be a different error), the setting is refused naming the option."""
    summ = tmp_path / "s.json"
    extra = ["--rehearse"] if mode == "--rehearse" else ["--log", str(tmp_path / "t.mcap")]
    rc = main([*BASE, *extra, option, value, "--summary-json", str(summ)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0], err
    assert not summ.exists() and not (tmp_path / "t.mcap").exists()


def test_the_checks_name_every_field_in_the_library() -> None:
    limits = load_rig(None).limits
    check_hybrid_options(HybridOptions(), limits)  # the defaults pass
    for field, value in [("divergence_N", math.nan), ("divergence_N", math.inf),
                         ("divergence_window_s", math.nan), ("divergence_window_s", 0.0),
                         ("accel_window_s", math.nan), ("order", 7), ("order", 1.5),
                         ("lead_s", math.nan), ("time_scale", 0.5)]:
        with pytest.raises(RigError, match=field):
            check_hybrid_options(HybridOptions(**{field: value}), limits)


def test_a_record_too_long_or_too_short_is_named_before_allocation(tmp_path: Path) -> None:
    with pytest.raises(RigError, match="--rate x --time-scale"):
        prepare(STRUCTURE, RECORD, MODEL, HybridOptions(rate=20_000.0, time_scale=1000.0))
    assert 20_000.0 * 1000.0 * 2.0 > MAX_HYBRID_STEPS
    short = tmp_path / "two.csv"
    short.write_text("t,ag_x\n0,0\n0.01,0.1\n")
    with pytest.raises(RigError, match="at least"):
        prepare(STRUCTURE, short, MODEL)


def test_a_nan_in_the_divergence_monitor_stops_the_test(tmp_path: Path) -> None:
    """The default test diverges and stops with a very soft specimen; the running mean of a
    test whose measured force goes NaN counts as diverged (fail-safe), where ``nan > bound``
    would have switched the stop off for good."""
    setup = prepare(STRUCTURE, RECORD, MODEL, HybridOptions(duration_s=2.0))
    core = rehearse(setup)
    assert not core.diverged()
    core.divergence = math.nan
    assert core.diverged()
    soft = rehearse(setup, None, soft_specimen(tmp_path, 0.1, R=2.0))
    assert soft.diverged() and soft.n < setup.n_steps - 1
    assert np.isfinite(soft.divergence)


def _inputs(tmp_path: Path) -> dict[str, Path]:
    import shutil

    from bearing_model import load_bearing

    d = {"structure": tmp_path / "structure.json", "record": tmp_path / "record.csv",
         "bearing": tmp_path / "bearing.json"}
    shutil.copy(STRUCTURE, d["structure"])
    shutil.copy(RECORD, d["record"])
    d["bearing"].write_text(__import__("json").dumps(load_bearing(MODEL).to_dict()))
    return d


@pytest.mark.parametrize("target", ["structure", "bearing", "record-link", "log", "dir",
                                    "loop", "dangling"])
def test_an_output_over_an_input_or_the_log_is_refused_before_the_test(
        tmp_path: Path, capsys: pytest.CaptureFixture, target: str) -> None:
    """``--summary-json`` equal to an input (by path or inode) or to ``--log``, a directory, a
    symlink loop or a dangling link: one line naming the option, exit 2, every file as it was."""
    import os

    ins = _inputs(tmp_path)
    log = tmp_path / "t.mcap"
    out: Path = {"structure": ins["structure"], "bearing": ins["bearing"], "log": log,
                 "dir": tmp_path, "record-link": tmp_path / "link.csv",
                 "loop": tmp_path / "loop", "dangling": tmp_path / "dangling"}[target]
    if target == "record-link":
        os.link(ins["record"], out)
    if target == "loop":
        os.symlink(tmp_path / "loop2", out)
        os.symlink(out, tmp_path / "loop2")
    if target == "dangling":
        os.symlink(tmp_path / "nothing", out)
    before = {p: p.read_bytes() for p in ins.values()}
    args = ["hybrid", "--structure", str(ins["structure"]), "--ground-motion",
            str(ins["record"]), "--bearing", str(ins["bearing"]), "--duration", "2",
            "--log", str(log), "--summary-json", str(out)]
    rc = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--summary-json" in err[0], err
    assert {p: p.read_bytes() for p in ins.values()} == before
    assert not log.exists()


def test_divergence_is_judged_on_the_stream_and_waits_through_the_rigs_own_motion() -> None:
    """A measurement flagged underrun or hold is the rig's own motion (extrapolation, its stop):
    a diverged mean stops the test at the stream's next measurement instead, so that a rig
    that stopped on its own ends the test ``underrun`` (the CI's 600 ms freeze ended it
    ``divergence``); the stop is deferred, never switched off."""
    from types import SimpleNamespace

    from rig_bridge.hybrid.bridge import HybridSource
    from rig_bridge.link.codec import ST_HOLD, ST_UNDERRUN

    stops: list = []
    ctl = SimpleNamespace(controlled_stop=lambda st, *a: stops.append(a[0]),
                          rig_ns=lambda st, S: 0, send_upto=lambda st, k: None)
    errors = SimpleNamespace(measured=lambda *a: None, compare=lambda *a: None)
    st = SimpleNamespace(records=None, mode="run", twin=SimpleNamespace(errors=errors),
                         stream_done=False, clock=None)
    core = SimpleNamespace(cmd=np.zeros(100), ready=0, divergence=1e9,
                           prediction={"Fx": 0.0, "Fx_total": 0.0},
                           step=lambda j, m: {"seq": j}, observe=lambda *a, **k: (0.0, 0.0),
                           diverged=lambda: True)
    src = HybridSource.__new__(HybridSource)
    src.core = core  # type: ignore[assignment]
    src.setup = SimpleNamespace(divergence_N=1.0)  # type: ignore[assignment]
    for seq, status in enumerate([int(ST_UNDERRUN), int(ST_HOLD), int(ST_UNDERRUN | ST_HOLD)]):
        meas = {"seq": seq + 1, "status": status, "Fx": 0.0, "Fy": 0.0}
        assert src.measured(ctl, st, seq, meas, 0.0)  # type: ignore[arg-type]
    assert stops == []
    assert src.measured(ctl, st, 3, {"seq": 4, "status": 0, "Fx": 0.0, "Fy": 0.0},
                        0.0)  # type: ignore[arg-type]
    assert stops == ["divergence"]
