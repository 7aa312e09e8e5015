"""The ``vfs`` command table: entry points (``vfs.commands``), lazy loading, the fallbacks, and
commands whose optional dependencies are missing."""

from __future__ import annotations

import importlib
import importlib.metadata
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from bearing_model.cli import main as vfs

#: the module (``bearing_model.cli.main`` as an attribute is the function)
cli_main = importlib.import_module("bearing_model.cli.main")
GROUP, commands, own_commands = cli_main.GROUP, cli_main.commands, cli_main.own_commands

ROOT = Path(__file__).resolve().parents[2]
ALL = ("examples", "schema", "simulate", "presets", "analyze", "cosim", "design", "rig-sim",
       "replay", "view", "calibrate", "report", "study", "hybrid", "fmu")


def _table() -> dict[str, str]:
    with (ROOT / "pyproject.toml").open("rb") as fh:
        return dict(tomllib.load(fh)["project"]["entry-points"][GROUP])


def _run(*argv: str, code: str = "") -> subprocess.CompletedProcess[str]:
    prog = code + "\nimport sys\nfrom bearing_model.cli import main\nsys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", prog, *argv], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)


@pytest.fixture
def fresh_table():
    commands.cache_clear()
    own_commands.cache_clear()
    yield
    commands.cache_clear()
    own_commands.cache_clear()


@pytest.fixture
def no_metadata(monkeypatch, fresh_table):
    """As when running from a source tree that was never installed."""
    monkeypatch.setattr(cli_main, "_installed_commands", lambda: None)
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kw: [])


def test_the_installed_table_is_the_pyproject_table() -> None:
    assert set(_table()) == set(ALL)
    assert own_commands() == _table()
    assert {k: v for k, v in commands().items() if k in ALL} == _table()
    assert cli_main._installed_commands() == _table()  # read without importlib.metadata
    eps = importlib.metadata.distribution("vfs-twin").entry_points.select(group=GROUP)
    assert cli_main._installed_commands() == {ep.name: ep.value for ep in eps}


def test_help_lists_every_command_in_workflow_order() -> None:
    proc = subprocess.run([sys.executable, "-m", "bearing_model.cli", "--help"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    listed = [ln.split()[0] for ln in proc.stdout.splitlines()
              if ln.startswith("    ") and ln.split()[0] in ALL]
    assert sorted(listed) == sorted(ALL)
    core = [c for c in listed if c not in ("rig-sim", "replay", "view", "hybrid")]
    assert core == ["examples", "schema", "simulate", "presets", "analyze", "cosim", "design",
                    "calibrate", "report", "study", "fmu"]


@pytest.mark.parametrize("argv", [[c] for c in ALL] + [["design", k] for k in
                                                         ("avfs", "fps", "simplified")]
                         + [["study", "run"], ["study", "report"], ["fmu", "bake"],
                            ["fmu", "build"]])
def test_every_subcommand_help(argv, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        vfs([*argv, "--help"])
    assert exc.value.code == 0
    assert "usage: vfs " + " ".join(argv) in capsys.readouterr().out


def test_only_the_module_of_the_command_is_imported() -> None:
    code = ("import sys\nfrom bearing_model.cli import main\nmain(['presets'])\n"
            "print(sorted(m for m in sys.modules if m.startswith(('bearing_model.cli.', "
            "'rig_bridge'))))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    loaded = proc.stdout.splitlines()[-1]
    assert loaded == "['bearing_model.cli.main', 'bearing_model.cli.simulate']"


@pytest.mark.skipif(bool(os.environ.get("VFS_TEST_INSTALLED")),
                    reason="the source tree's table: bearing_model of a checkout only")
def test_without_metadata_the_source_tree_table_is_used(no_metadata, capsys) -> None:
    assert commands() == _table()
    assert list(commands()) == list(_table())
    assert vfs(["presets"]) == 0 and "table2.5-group2" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        vfs(["--help"])
    out = capsys.readouterr().out
    assert all(f"    {c} " in out or f"    {c}\n" in out for c in ALL), out


def test_an_own_command_starts_without_importlib_metadata() -> None:
    """Start-up: this distribution's table is read directly, not by scanning every
    distribution (importlib.metadata alone costs ~40 ms)."""
    code = ("import sys\nfrom bearing_model.cli import main\nmain(['presets'])\n"
            "print('importlib.metadata' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "False"


def test_without_metadata_and_pyproject_the_package_modules_are_commands(monkeypatch,
                                                                        no_metadata) -> None:
    monkeypatch.setattr(cli_main, "_source_tree_commands", lambda: {})
    table = commands()
    assert table == {n: f"bearing_model.cli.{n}" for n in
                     ("analyze", "calibrate", "design", "examples", "schema", "simulate",
                      "study")}


def _plugin(tmp_path, monkeypatch, body: str) -> None:
    (tmp_path / "vfs_plugin_demo.py").write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "vfs_plugin_demo", raising=False)
    ep = importlib.metadata.EntryPoint("hello", "vfs_plugin_demo", GROUP)
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **kw: [ep])


PLUGIN = '''
def register(sub):
    p = sub.add_parser("hello", help="a command from another distribution")
    p.add_argument("--what", default="world")
    p.set_defaults(func=run)

def run(args):
    if args.what == "missing-package":
        import vfs_no_such_package_xyz  # noqa: F401
    if args.what == "missing-module":
        import bearing_model.no_such_module_xyz  # noqa: F401
    print("hello", args.what)
    return 0
'''


def test_another_distribution_adds_a_command(tmp_path, monkeypatch, capsys, fresh_table) -> None:
    _plugin(tmp_path, monkeypatch, PLUGIN)
    assert dict(list(commands().items())[: len(ALL)]) == _table() and commands()["hello"]
    assert vfs(["hello", "--what", "VFS"]) == 0
    assert capsys.readouterr().out == "hello VFS\n"
    with pytest.raises(SystemExit):
        vfs(["--help"])
    assert "a command from another distribution" in capsys.readouterr().out


def test_a_missing_package_at_run_time_is_one_line(tmp_path, monkeypatch, capsys,
                                                   fresh_table) -> None:
    _plugin(tmp_path, monkeypatch, PLUGIN)
    assert vfs(["hello", "--what", "missing-package"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vfs_no_such_package_xyz" in err and "not installed" in err
    with pytest.raises(ModuleNotFoundError):  # a bug in an installed package is not hidden
        vfs(["hello", "--what", "missing-module"])


def test_a_command_module_that_cannot_import_is_skipped_quietly(tmp_path, monkeypatch, capsys,
                                                                fresh_table) -> None:
    _plugin(tmp_path, monkeypatch, "import vfs_no_such_package_xyz\n" + PLUGIN)
    with pytest.raises(SystemExit) as exc:
        vfs(["--help"])
    assert exc.value.code == 0
    out, err = capsys.readouterr()
    assert "hello" not in out and "simulate" in out and err == ""
    assert vfs(["hello"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vfs hello: error: needs vfs_no_such_package")


#: python-can and mcap uninstalled (``import`` fails as for an absent package)
BLOCK_MCAP = "import sys\nsys.modules.update(dict.fromkeys(('mcap', 'can')))\n"


def test_commands_needing_an_uninstalled_extra_are_left_out() -> None:
    proc = _run("--help", code=BLOCK_MCAP)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    listed = {ln.split()[0] for ln in proc.stdout.splitlines() if ln.startswith("    ")}
    assert {"simulate", "presets", "analyze", "design", "study"} <= listed
    assert listed.isdisjoint({"calibrate", "report", "rig-sim", "replay"})
    proc = _run("calibrate", "x.mcap", "--out", "y.json", code=BLOCK_MCAP)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr == ("vfs calibrate: error: needs mcap, not installed: "
                           "pip install 'vfs-twin[calibration]'\n")
    proc = _run("replay", "--help", code=BLOCK_MCAP)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "needs can" in proc.stderr


def test_the_cli_package_does_not_name_other_packages() -> None:
    for path in (ROOT / "bearing_model" / "cli").glob("*.py"):
        assert "rig_bridge" not in path.read_text(), path


@pytest.mark.parametrize(("argv", "want"), [
    (["--vertcal-load", "1"], "vfs simulate: error: unrecognized arguments: --vertcal-load 1; "
                              "did you mean --vertical-load?"),
    (["--vert", "1"], "vfs simulate: error: unrecognized arguments: --vert 1; did you mean "
                      "--vertical-load? (options are not abbreviated)"),
    (["--zzzz"], "vfs simulate: error: unrecognized arguments: --zzzz (--help: usage)"),
])
def test_an_unknown_option_names_the_subcommand_and_the_option_meant(argv, want, tmp_path,
                                                                      capsys) -> None:
    """No abbreviations (argparse's allow_abbrev off): ``--vert`` is refused, naming the
    option in full; a misspelling gets the closest option; the error is the subcommand's, one
    line, status 2, and nothing is written."""
    out = tmp_path / "o.csv"
    with pytest.raises(SystemExit) as exc:
        vfs(["simulate", "--bearing", "table2.5-group2", "--history",
                  str(tmp_path / "h.csv"), "--out", str(out), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(want) and err.count("\n") == 1, err
    assert not out.exists()


def test_a_mistyped_command_gets_the_command_meant(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        vfs(["simulat"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'simulat'" in err and "did you mean simulate?" in err


def test_presets_show_the_bearings_own_radius(capsys) -> None:
    """vfs presets lists each bearing's R (issue 29: Table 2.2's is 8.33 m, not the 4.16 m of its
    multi-linear equivalent)."""
    from bearing_model.presets import PRESETS

    assert vfs(["presets"]) == 0
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines()}
    assert "R 8.33 m " in lines["table2.2-vfs"]
    for name, p in PRESETS.items():
        R = p["radius_of_curvature"]
        assert (f"R {R:.4g} m" if R is not None else "flat") in lines[name], name
