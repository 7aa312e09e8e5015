"""The rig commands as a new user meets them (issue 19): without a CAN interface one line naming
the choices; ``vfs replay --simulated`` (rig and bridge in one process, no hardware) writing a
log and saying so (on the virtual clock, ``--clock virtual``: the command's logic, not its timing);
``--quiet``."""

from __future__ import annotations

import json

import pytest

from bearing_model.cli import main
from rig_bridge import read_log


@pytest.fixture
def no_can_config(monkeypatch, tmp_path):
    for k in ("VFS_CAN_INTERFACE", "VFS_CAN_CHANNEL", "CAN_INTERFACE", "CAN_CHANNEL",
              "CAN_CONFIG"):
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))  # no ~/.canrc
    monkeypatch.chdir(tmp_path)  # no ./can.ini


@pytest.mark.parametrize("argv", [
    ["replay", "--protocol", "smoke", "--bearing", "table2.5-group1-proto1", "--log", "x.mcap"],
    ["rig-sim", "--specimen", "table2.5-group1-proto1"]])
def test_without_interface_one_line_naming_the_choices(argv, no_can_config, capsys, tmp_path):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    for word in ("--interface", "socketcan", "virtual", "udp_multicast", "VFS_CAN_INTERFACE",
                 "vfs replay --simulated", "private network namespace"):
        assert word in err
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.integration
def test_replay_simulated_writes_a_log_and_says_so(no_can_config, capsys, tmp_path):
    argv = ["replay", "--protocol", "smoke", "--bearing", "table2.5-group1-proto1",
            "--simulated", "--clock", "virtual", "--log", "run.mcap", "--summary-json", "s.json"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "end_reason: completed" in out and "underruns: 0" in out
    assert "wrote run.mcap (rig log, MCAP: 2000 measurements, 2000 setpoints)" in err
    assert "wrote s.json (run summary, JSON)" in err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["look_ahead_s"] == pytest.approx(0.2)  # in one process: the deeper default
    log = read_log(tmp_path / "run.mcap")
    assert log["complete"] and log["metadata"]["vfs_rig_log"]["interface"] == "virtual"
    assert log["metadata"]["vfs_rig_log"]["clock"] == s["clock"] == "virtual"
    assert log["metadata"]["specimen"]["name"] == "table2.5-group1-proto1"
    assert main([*argv[:-4], "--log", "q.mcap", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "end_reason: completed" in out
    assert (tmp_path / "q.mcap").exists()


def test_virtual_clock_needs_simulated_one_line(no_can_config, capsys, tmp_path):
    argv = ["replay", "--protocol", "smoke", "--bearing", "table2.5-group1-proto1",
            "--interface", "virtual", "--clock", "virtual", "--log", "x.mcap"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--clock virtual" in err and "--simulated" in err
    assert not (tmp_path / "x.mcap").exists()


def test_bad_look_ahead_is_one_line(no_can_config, capsys):
    argv = ["replay", "--protocol", "smoke", "--bearing", "table2.5-group1-proto1",
            "--simulated", "--look-ahead", "0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "look-ahead" in err and "1 to 1023 samples" in err
