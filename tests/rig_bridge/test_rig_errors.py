"""The error types (issue 27 item 6), as python-can has them: every project error a
:class:`VFSError`, and also the built-in type a caller would catch (``TimeoutError``,
``OSError``, ``ValueError``); no bare ``ValueError`` out of rig_bridge."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import can
import pytest

from bearing_model import load_bearing
from bearing_model.errors import InputError, KernelUnavailable, VFSError
from rig_bridge.errors import BusError, RigError, RigSettingError, RigTimeoutError
from rig_bridge.playback.bridge import Bridge, BridgeOptions
from rig_bridge.rig import load_rig
from rig_bridge.schedules import build_protocol

ROOT = Path(__file__).resolve().parents[2]
SPEC = load_bearing("table2.5-group1-proto1")


def test_the_error_types_are_also_the_builtin_a_caller_catches():
    assert issubclass(RigTimeoutError, RigError) and issubclass(RigTimeoutError, TimeoutError)
    assert issubclass(BusError, RigError) and issubclass(BusError, OSError)
    assert issubclass(RigSettingError, RigError) and issubclass(RigSettingError, ValueError)
    assert issubclass(KernelUnavailable, VFSError) and not issubclass(KernelUnavailable,
                                                                       InputError)
    from bearing_model.io.rig_log_read import MessageError
    from fmu_src.bake import BakeError

    assert issubclass(BakeError, VFSError) and issubclass(BakeError, ValueError)
    assert issubclass(MessageError, VFSError) and issubclass(MessageError, ValueError)
    from fmu_src.native_fmu import NativeBuildError

    assert issubclass(NativeBuildError, VFSError) and issubclass(NativeBuildError, RuntimeError)
    e = RigTimeoutError(0.5, "no heartbeat")
    assert e.timeout == 0.5 and str(e) == "no heartbeat"
    assert str(BusError("cannot open CAN bus")) == "cannot open CAN bus"


def _exception_classes(mod_name: str) -> list[type]:
    mod = importlib.import_module(mod_name)
    return [v for v in vars(mod).values()
            if isinstance(v, type) and issubclass(v, BaseException) and v.__module__ == mod_name]


def test_every_rig_bridge_error_is_a_vfs_error():
    names = []
    for p in sorted((ROOT / "rig_bridge").rglob("*.py")):
        rel = p.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        names.append(".".join(parts))
    classes = [c for n in names for c in _exception_classes(n)]
    assert {c.__name__ for c in classes} >= {"RigError", "BusError", "RigTimeoutError"}
    assert [c for c in classes if not issubclass(c, VFSError)] == []


def test_no_bare_value_error_raised_in_rig_bridge():
    raised = []
    for p in sorted((ROOT / "rig_bridge").rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                f = node.exc.func
                if isinstance(f, ast.Name) and f.id == "ValueError":
                    raised.append(f"{p.relative_to(ROOT)}:{node.lineno}")
    assert raised == []


def test_no_heartbeat_is_a_timeout_error():
    p = build_protocol({"W": 1.227e6, "segments": [{"type": "rest", "duration": 0.01}]}, 1000.0)
    bus = can.Bus(interface="virtual", channel="vfs-twin-test-errors-no-rig")
    try:
        br = Bridge(bus, p, SPEC, load_rig(None), BridgeOptions(wait_for_rig_s=0.05))
        with pytest.raises(TimeoutError, match="no heartbeat") as exc:
            br.run()
        assert isinstance(exc.value, RigTimeoutError) and exc.value.timeout == 0.05
    finally:
        bus.shutdown()


def test_a_protocol_at_another_rate_names_the_field():
    p = build_protocol({"W": 1.227e6, "segments": [{"type": "rest", "duration": 0.01}]}, 500.0)
    bus = can.Bus(interface="virtual", channel="vfs-twin-test-errors-rate")
    try:
        with pytest.raises(RigSettingError, match=r"^rate: .*500 Hz.*1000 Hz") as exc:
            Bridge(bus, p, SPEC, load_rig(None), BridgeOptions(rate=1000.0))
        assert exc.value.field == "rate"
    finally:
        bus.shutdown()


def test_bus_load_and_stream_window_name_the_setting():
    from rig_bridge.link.codec import bus_load
    from rig_bridge.link.stream import StreamWindow

    with pytest.raises(RigSettingError, match="^stuffing: "):
        bus_load(stuffing="some")
    with pytest.raises(RigSettingError, match="^look_ahead: "):
        StreamWindow(0, 1024)


def test_bus_error_is_caught_as_os_error(monkeypatch):
    from rig_bridge.link.transport import in_default_netns, open_bus

    if not in_default_netns():
        pytest.skip("not running in the default network namespace")
    monkeypatch.delenv("VFS_ALLOW_MULTICAST", raising=False)
    with pytest.raises(OSError, match="private network namespace"):
        open_bus("udp_multicast", "239.74.0.9")


def test_kernel_not_built_is_its_own_type(monkeypatch):
    from bearing_model import fast
    from bearing_model.element import Params

    monkeypatch.setattr(fast, "kernel_library", lambda: None)
    with pytest.raises(KernelUnavailable, match="compiled kernel is not built"):
        fast.Kernel(Params(SPEC, SPEC.k_initial(1e6)))


def test_kernel_not_built_is_one_line_exit_2_in_the_cli(monkeypatch, capsys, tmp_path):
    from bearing_model import fast
    from bearing_model.cli import main

    monkeypatch.chdir(tmp_path)
    # the twin asks for the kernel (it looked built and applicable) and finds none
    monkeypatch.setattr(fast, "info", lambda: {"compiled": True})
    monkeypatch.setattr(fast, "applicable", lambda params: True)
    monkeypatch.setattr(fast, "kernel_library", lambda: None)
    argv = ["replay", "--protocol", "smoke", "--bearing", "table2.5-group1-proto1",
            "--simulated", "--clock", "virtual", "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "compiled kernel is not built" in err
    assert "Traceback" not in err


def test_bake_error_is_a_vfs_error():
    from fmu_src.bake import BakeError, fmu_parameters

    with pytest.raises(VFSError, match="radius_of_curvature") as exc:
        fmu_parameters(SPEC.replace(radius_of_curvature=float("inf")))
    assert isinstance(exc.value, BakeError)
