"""Doc-test: every shell command in README.md, docs/**/*.md and examples/**/*.md runs as printed.

The convention (also in README.md, "Contributing"):

- Commands are the lines of fenced code blocks tagged ``sh``, ``bash`` or ``shell``. Blocks with
  another tag or none (``text``, ``python``, ``json``, ...) are not run: put usage synopses
  (``[--option]``, ``FILE``) and sample output in ``text`` blocks.
- A command (one logical line: continued by a trailing backslash or an open quote) that ends
  with ``# needs: WHAT`` is never run (WHAT says what it needs: ``hardware``, ``network``,
  ``root``, ...); one that ends with ``# slow`` runs only when ``VFS_DOCTEST_SLOW=1`` is set
  (full studies, benchmarks, ``make demo``, ``make test``).
- ``<!-- doctest: needs WHAT -->`` or ``<!-- doctest: slow -->`` on the line before a block
  marks every command of the block.
- The blocks of one file run in document order, each as one bash script (``set -eo pipefail``)
  in one scratch copy of the repository per file (the files git knows, with the shipped
  samples of examples/data/; ``.venv`` links to the environment running the tests, whose
  ``bin`` comes first on PATH, so ``vfs``, ``python`` and ``.venv/bin/...`` all resolve). A
  block may use what an earlier block of the same page wrote, as a reader following the page
  would.
- Each block must finish within 240 s (``# slow`` ones: 1800 s).

Run: ``.venv/bin/python -m pytest -q tests/test_docs_commands.py`` (about a minute);
``VFS_DOCTEST_SLOW=1`` adds the slow commands (tens of minutes). Inside a doc-test run
(``make test`` as a slow command) this module skips itself.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the pages whose commands are run
PAGES = ("README.md", "docs/**/*.md", "examples/**/*.md")
SHELLS = {"sh", "bash", "shell"}
SLOW = os.environ.get("VFS_DOCTEST_SLOW", "") not in ("", "0")
#: set for the commands run here, so that a ``make test`` among them skips this module
GUARD = "VFS_DOCTEST_RUNNING"
TIMEOUT_S = 240
SLOW_TIMEOUT_S = 1800
#: never copied into the scratch tree (build products, caches, the environment itself)
EXCLUDE = {".git", ".venv", "out", "dist", "build", "node_modules", "__pycache__",
           ".pytest_cache", ".hypothesis", ".ruff_cache", ".mypy_cache"}

_FENCE = re.compile(r"^\s*(```+|~~~+)\s*([\w+-]*)")
_LINE_MARK = re.compile(r"#\s*(?:needs:\s*(?P<needs>[^#]*?)|(?P<slow>slow))\s*$")
_BLOCK_MARK = re.compile(r"<!--\s*doctest:\s*(?:needs:?\s*(?P<needs>.*?)|(?P<slow>slow)\b.*?)"
                         r"\s*-->")

if os.environ.get(GUARD):
    pytest.skip("inside a doc-test run", allow_module_level=True)
if os.environ.get("VFS_TEST_INSTALLED"):  # make test-installed
    pytest.skip("the pages' commands run in a scratch copy of the checkout, on its sources (its"
                " own python -m pytest, build.py, make), not on the installed wheel",
                allow_module_level=True)


@dataclass
class Command:
    text: str  # the logical line as printed (continuation lines included)
    line: int  # 1-based line of its first physical line in the page
    needs: str | None = None  # why it is never run
    slow: bool = False


@dataclass
class Block:
    page: str  # path relative to the repository root
    line: int  # 1-based line of the opening fence
    commands: list[Command] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def _complete(text: str) -> bool:
    """Whether ``text`` is a whole shell command (no trailing backslash, quotes closed)."""
    if text.rstrip().endswith("\\"):
        return False
    try:
        shlex.split(text, comments=True)
    except ValueError:  # "No closing quotation"
        return False
    return True


def split_commands(lines: list[str], first_line: int) -> list[Command]:
    """The logical commands of a block's ``lines`` (starting at page line ``first_line``), with
    their line markers. Blank lines and comment-only lines belong to no command."""
    out: list[Command] = []
    buf: list[str] = []
    start = first_line
    for k, raw in enumerate(lines):
        if not buf and (not raw.strip() or raw.lstrip().startswith("#")):
            continue
        if not buf:
            start = first_line + k
        buf.append(raw)
        text = "\n".join(buf)
        if _complete(text):
            m = _LINE_MARK.search(buf[-1])
            cmd = Command(text, start)
            if m and m.group("needs") is not None:
                cmd.needs = m.group("needs").strip() or "unspecified"
            elif m and m.group("slow"):
                cmd.slow = True
            out.append(cmd)
            buf = []
    if buf:
        out.append(Command("\n".join(buf), start))  # left open: bash reports the error
    return out


def parse_page(text: str, page: str) -> list[Block]:
    """The shell blocks of a Markdown page, block markers applied to their commands."""
    blocks: list[Block] = []
    lines = text.splitlines()
    i = 0
    prev = ""
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            if lines[i].strip():
                prev = lines[i]
            i += 1
            continue
        fence, lang = m.group(1), m.group(2).lower()
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            j += 1
        if lang in SHELLS:
            block = Block(page, i + 1, split_commands(lines[i + 1:j], i + 2))
            mark = _BLOCK_MARK.search(prev)
            for c in block.commands:
                if mark and mark.group("needs") is not None and c.needs is None:
                    c.needs = mark.group("needs").strip() or "unspecified"
                elif mark and mark.group("slow"):
                    c.slow = True
            blocks.append(block)
        prev = ""
        i = j + 1
    return blocks


def pages() -> list[Path]:
    found: dict[Path, None] = {}
    for pattern in PAGES:
        for p in sorted(ROOT.glob(pattern)):
            if not (set(p.relative_to(ROOT).parts) & EXCLUDE):
                found[p] = None
    return list(found)


def collect() -> list[Block]:
    blocks: list[Block] = []
    for p in pages():
        blocks += parse_page(p.read_text(), p.relative_to(ROOT).as_posix())
    return blocks


BLOCKS = collect()


def _files() -> list[Path]:
    """The repository's files for the scratch copy: what git tracks plus untracked files it does
    not ignore; without git, the tree less :data:`EXCLUDE`."""
    try:
        r = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, timeout=60, check=True)
        names = [n for n in r.stdout.decode().split("\0") if n]
    except (OSError, subprocess.SubprocessError):
        names = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*")
                 if p.is_file() and not (set(p.relative_to(ROOT).parts) & EXCLUDE)]
    return [Path(n) for n in names if not (set(Path(n).parts) & EXCLUDE)]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory):
    """``scratch(page) -> (Path, ran)``: one copy of the repository per page (made on first use),
    with the set of the page's block lines already run in it."""
    files = _files()
    made: dict[str, tuple[Path, set[int]]] = {}

    def get(page: str) -> tuple[Path, set[int]]:
        if page not in made:
            dest = tmp_path_factory.mktemp("docs-" + re.sub(r"\W+", "-", page))
            for rel in files:
                src = ROOT / rel
                if src.is_file():
                    (dest / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(src, dest / rel)  # mtimes kept: make sees an installed tree
            (dest / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
            made[page] = (dest, set())
        return made[page]

    return get


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["MPLBACKEND"] = "Agg"
    env[GUARD] = "1"
    return env


def _script(block: Block) -> tuple[str, list[str], bool]:
    """The bash script of ``block``: its commands, skipped ones as comments; the reasons of the
    skipped ones; whether a kept one is slow."""
    lines = ["set -eo pipefail",
             "trap 'echo \"doc-test: command failed: $BASH_COMMAND\" >&2' ERR"]
    skipped: list[str] = []
    slow = False
    for c in block.commands:
        first = c.text.splitlines()[0].rstrip(" \\")
        if c.needs is not None:
            skipped.append(f"line {c.line}: needs {c.needs}")
            lines.append(f"# doc-test skipped, needs {c.needs}: {first}")
        elif c.slow and not SLOW:
            skipped.append(f"line {c.line}: slow (VFS_DOCTEST_SLOW=1 runs it)")
            lines.append(f"# doc-test skipped, slow: {first}")
        else:
            slow = slow or c.slow
            lines.append(c.text)
    return "\n".join(lines) + "\n", skipped, slow


def _uses_make(block: Block) -> bool:
    return any(re.match(r"\s*make\b", c.text) for c in block.commands if c.needs is None)


def _run(block: Block, cwd: Path) -> tuple[bool, str]:
    """Run ``block``'s script in ``cwd``: whether it was run (False: every command skipped, or it
    needs a ``make`` that would reinstall), and why not. Fails the test when the script fails."""
    script, skipped, slow = _script(block)
    if len(block.commands) == len(skipped):
        return False, "; ".join(skipped) or "no commands"
    if _uses_make(block):
        stamp = subprocess.run(["make", "-q", ".venv/.installed"], cwd=cwd, capture_output=True)
        if stamp.returncode != 0:
            return False, ("the .venv install stamp is older than the sources (make would"
                           " reinstall from the scratch copy): run make once in the checkout")
    timeout = SLOW_TIMEOUT_S if slow else TIMEOUT_S
    proc = subprocess.Popen(["bash", "-c", script], cwd=cwd, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{block.id}: did not finish within {timeout} s\n{err[-2000:]}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, (
        f"{block.id}: exit status {proc.returncode}\n--- script\n{script}--- stdout (tail)\n"
        f"{out[-1500:]}\n--- stderr (tail)\n{err[-2500:]}")
    return True, ""


#: a page's blocks share one xdist worker (make test runs ``--dist loadgroup``), in page order
@pytest.mark.parametrize("block", [pytest.param(b, id=b.id, marks=pytest.mark.xdist_group(b.page))
                                   for b in BLOCKS])
def test_shell_block_runs_as_printed(block: Block, scratch) -> None:
    cwd, ran = scratch(block.page)
    # a block may use what the earlier blocks of its page wrote: those not run in this scratch
    # copy yet (a -k selection, or another worker's share) run first, in page order
    for earlier in BLOCKS:
        if earlier.page == block.page and earlier.line < block.line and earlier.line not in ran:
            _run(earlier, cwd)
            ran.add(earlier.line)
    done, why = _run(block, cwd)
    ran.add(block.line)
    if not done:
        pytest.skip(why)


# ------------------------------------------------------------------- the parser itself
def test_markers_continuations_and_quotes() -> None:
    page = "\n".join([
        "<!-- doctest: slow -->",
        "```sh",
        "vfs study run studies/chapter6.json",
        "```",
        "text",
        "```bash",
        "# a comment line",
        "vfs simulate --bearing b.json \\",
        "    --out f.csv",
        "vfs rig-sim --interface socketcan --channel can0 &   # needs: hardware",
        'python -c "',
        "print('# not a marker')",
        '"',
        "make demo  # about 2 min # slow",
        "```",
        "```text",
        "vfs simulate [--vertical-load N]",
        "```",
        "<!-- doctest: needs network -->",
        "```sh",
        "pip install .   # the element",
        "```",
    ])
    b1, b2, b3 = parse_page(page, "x.md")
    assert [c.slow for c in b1.commands] == [True] and b1.line == 2
    cmds = b2.commands
    assert [c.line for c in cmds] == [8, 10, 11, 14]
    assert cmds[0].text.endswith("--out f.csv") and cmds[0].needs is None and not cmds[0].slow
    assert cmds[1].needs == "hardware"
    assert cmds[2].needs is None and not cmds[2].slow and cmds[2].text.count("\n") == 2
    assert cmds[3].slow and cmds[3].needs is None
    assert b3.commands[0].needs == "network"


def test_every_page_has_parseable_blocks() -> None:
    """Every shell block splits into complete commands (an unclosed quote or a dangling
    backslash would swallow the rest of the block)."""
    for b in BLOCKS:
        for c in b.commands:
            assert _complete(c.text), f"{b.id}: line {c.line} does not end: {c.text[:80]!r}"


def test_skipped_commands_leave_a_valid_script() -> None:
    page = "\n".join([
        "```sh",
        "echo kept",
        "vfs study run x.json --scheduler tcp://127.0.0.1:8786 # needs: a scheduler (above) 'q",
        "vfs study run big.json \\",
        "    --out out/big.parquet  # ~6 min (Newton) # slow",
        "```",
    ])
    (block,) = parse_page(page, "x.md")
    script, skipped, slow = _script(block)
    assert (len(skipped), slow) == ((1, True) if SLOW else (2, False))
    assert subprocess.run(["bash", "-n", "-c", script]).returncode == 0
    if not SLOW:
        r = subprocess.run(["bash", "-c", script], capture_output=True, text=True)
        assert r.returncode == 0 and r.stdout == "kept\n"
