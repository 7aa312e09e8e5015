"""The layout's rules (docs/architecture.md), checked on the source (tests/architecture.py)."""

from __future__ import annotations

import architecture as arch


def test_no_import_cycle_lazy_imports_included():
    graph = arch.imports(arch.modules())
    assert arch.cycles(graph) == []


def test_the_checker_sees_a_lazy_cycle():
    graph = {"a": {"b"}, "b": {"a"}, "c": set()}
    assert arch.cycles(graph) == [["a", "b"]]


def test_no_module_over_the_size_limit():
    assert arch.long_modules(arch.modules()) == []


def test_no_c_source_over_the_size_limit():
    srcs = arch.c_sources()
    # the checker sees the C: the kernel, the compiled driver and the native FMU's core
    assert {"bearing_model/kernel/vfs_element.c", "bearing_model/kernel/vfs_analysis.h",
            "fmu_src/native/vfs_fmu.c", "fmu_src/native/fmi3.c"} <= set(srcs)
    assert arch.long_modules(srcs) == []


def test_the_checker_sees_a_long_c_source(tmp_path):
    p = tmp_path / "big.c"
    p.write_text("int x;\n" * (arch.MAX_LINES + 1))
    assert arch.long_modules({"big.c": p}) == [("big.c", arch.MAX_LINES + 1)]


def test_rig_log_topics_spelled_in_one_module():
    owners = arch.topic_owners(arch.modules())
    assert owners == {t: ["bearing_model.io.rig_log"] for t in arch.TOPICS}


def test_layers_core_imports_no_tool_package():
    """The core element (errors, units, validate, spec, presets, friction, geometry, element,
    fast, simulate, multilinear) imports none of analysis, calibration, design, study, cli, and
    bearing_model imports nothing of rig_bridge or fmu_src."""
    graph = arch.imports(arch.modules())
    core = {f"bearing_model.{m}" for m in ("errors", "units", "validate", "spec", "presets",
                                           "friction", "geometry", "element", "fast",
                                           "simulate", "multilinear")}
    tools = ("bearing_model.analysis", "bearing_model.calibration", "bearing_model.design",
             "bearing_model.study", "bearing_model.cli")
    for m in core:
        assert not [d for d in graph[m] if d.startswith(tools)], m
    for m, deps in graph.items():
        if m.startswith("bearing_model"):
            assert not [d for d in deps if d.startswith(("rig_bridge", "fmu_src"))], m


def test_no_module_uses_a_private_name_of_another():
    assert arch.private_imports(arch.modules()) == []


def test_the_checker_sees_a_private_import(tmp_path):
    pkg = tmp_path / "p"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .a import _ok\n")  # a package re-export: allowed
    (pkg / "a.py").write_text("_ok = 1\n_x = 2\n")
    (pkg / "_impl.py").write_text("")
    (pkg / "b.py").write_text("from .a import _x\nfrom . import a, _impl\nprint(a._x, _impl)\n")
    (pkg / "c.py").write_text("import p.a as pa\nprint(pa._ok, pa.__name__)\n")
    mods = {"p": pkg / "__init__.py", "p.a": pkg / "a.py", "p._impl": pkg / "_impl.py",
            "p.b": pkg / "b.py", "p.c": pkg / "c.py"}
    assert arch.private_imports(mods) == [("p.b", 1, "p.a._x"), ("p.b", 3, "p.a._x"),
                                          ("p.c", 2, "p.a._ok")]


def test_no_class_overrides_a_private_method_of_another_modules_class():
    """Strategies, not overrides (issue 27 item 2): the bridge's variations are its setpoint
    source's hooks, never a subclass's private methods."""
    assert arch.private_overrides(arch.modules()) == []


def test_the_checker_sees_a_private_override(tmp_path):
    (tmp_path / "a.py").write_text("class A:\n    def _hook(self): ...\n    def run(self): ...\n")
    (tmp_path / "b.py").write_text("from a import A\n\n\nclass B(A):\n    def _hook(self): ...\n"
                                   "    def run(self): ...\n    def _own(self): ...\n")
    mods = {"a": tmp_path / "a.py", "b": tmp_path / "b.py"}
    assert arch.private_overrides(mods) == [("b", 5, "a.A._hook")]


def test_rig_bridge_wing_layering():
    """link imports only the core; playback and sim import link; hybrid imports playback, link
    and sim; watch only the core; the core no room; only cli imports cli (docs/architecture.md,
    "The rig bridge wing")."""
    assert arch.wing_violations(arch.imports(arch.modules())) == []


def test_the_checker_sees_a_wing_violation():
    graph = {"rig_bridge.link.codec": {"rig_bridge.playback.bridge", "rig_bridge.errors"},
             "rig_bridge.watch.live": {"rig_bridge.cli.rig"},
             "rig_bridge.clock": {"rig_bridge.link.transport"},
             "rig_bridge.hybrid.bridge": {"rig_bridge.sim.simulator", "rig_bridge.link.codec"},
             "rig_bridge.cli.rig": {"rig_bridge.api", "rig_bridge.hybrid.bridge"}}
    assert arch.wing_violations(graph) == [
        ("rig_bridge.clock", "rig_bridge.link.transport"),
        ("rig_bridge.link.codec", "rig_bridge.playback.bridge"),
        ("rig_bridge.watch.live", "rig_bridge.cli.rig")]


def test_every_rig_bridge_module_is_named_in_the_architecture_doc():
    mods = arch.modules()
    assert arch.undocumented(mods, arch.ARCH_DOC.read_text()) == []
    # the check sees a missing name
    doc = arch.ARCH_DOC.read_text().replace("`rig_bridge/link/codec.py`", "codec")
    assert arch.undocumented(mods, doc) == ["rig_bridge.link.codec"]
