"""Architecture checks of the product's code (bearing_model, rig_bridge, fmu_src, build.py).

Run as a script for a report (``python tests/architecture.py``); tests/test_architecture.py
asserts the same. Checks:

- no import cycle between modules, lazy (function-level) imports included;
- no module over ``MAX_LINES`` lines, the C sources (``*.c``, ``*.h``) of the same packages
  included;
- the rig-log topic names are spelled (as string literals) in exactly one module;
- no module imports a private name (``_name``) of another module: neither
  ``from X import _name`` nor ``X._name`` (a package's ``__init__`` may re-export a private name
  of its own submodules, and a module may import a private *module* of its own package);
- no class overrides a private method (``_name``) of a base class of another module
  (strategies, not overrides: a variation is a documented public hook or a strategy object);
- the rig_bridge wing's layering (``WING``) and every rig_bridge module named in
  docs/architecture.md.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bearing_model", "rig_bridge", "fmu_src")
MAX_LINES = 800
#: the C sources' suffixes (the element kernel, the compiled driver, the native FMUs, hosts)
C_SUFFIXES = (".c", ".h")
TOPICS = ("/rig/setpoint", "/rig/measurement", "/twin/prediction", "/bridge/event")
#: the rig_bridge wing: sub-package -> the sub-packages it may import besides the core (the
#: top-level modules: errors, clock, rig, schedules, ...; they import no sub-package). ``api``
#: and the package ``__init__`` may import every sub-package but ``cli``; ``cli`` imports anything.
WING = {
    "link": set(),
    "playback": {"link"},
    "sim": {"link"},
    "hybrid": {"link", "playback", "sim"},
    "watch": set(),
    "cli": {"link", "playback", "sim", "hybrid", "watch"},
}
#: rig_bridge's top: may import every sub-package of WING except cli
WING_TOP = ("rig_bridge", "rig_bridge.api")
ARCH_DOC = ROOT / "docs" / "architecture.md"


def modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    out["build"] = ROOT / "build.py"
    return out


def c_sources() -> dict[str, Path]:
    """The product's C sources and headers, by path relative to the repository."""
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*")):
            if p.suffix in C_SUFFIXES and p.is_file():
                out[p.relative_to(ROOT).as_posix()] = p
    return out


def _resolve(mod: str, is_pkg: bool, level: int, name: str | None) -> str:
    if level == 0:
        return name or ""
    base = mod.split(".")
    if not is_pkg:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the project modules it imports (anywhere in its body)."""
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node.level, node.module)
                subs = [f"{base}.{a.name}" for a in node.names]
                # ``from pkg import submodule`` depends on the submodule only
                targets = [s for s in subs if s in mods] or [base]
                if any(s not in mods for s in subs):
                    targets.append(base)
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                  and node.func.attr == "import_module" and node.args
                  and isinstance(node.args[0], ast.Constant)
                  and isinstance(node.args[0].value, str)):
                targets = [node.args[0].value]
            for t in targets:
                # the longest known module prefix of the target
                parts = t.split(".")
                for i in range(len(parts), 0, -1):
                    cand = ".".join(parts[:i])
                    if cand in mods:
                        if cand != mod:
                            deps.add(cand)
                        break
        graph[mod] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan). A package's
    ``__init__`` importing its own submodules is not a cycle by itself; an edge from a submodule
    back to its package ``__init__`` is."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]
    sys.setrecursionlimit(10000)

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return out


def long_modules(mods: dict[str, Path]) -> list[tuple[str, int]]:
    """The modules (Python modules or C sources: name -> path) over ``MAX_LINES`` lines."""
    return [(m, n) for m, p in mods.items() if (n := len(p.read_text().splitlines())) > MAX_LINES]


def topic_owners(mods: dict[str, Path]) -> dict[str, list[str]]:
    owners: dict[str, list[str]] = {t: [] for t in TOPICS}
    for mod, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                for t in TOPICS:
                    if node.value == t and mod not in owners[t]:
                        owners[t].append(mod)
    return owners


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _package_of(mod: str, mods: dict[str, Path]) -> str:
    """The package a module belongs to (a package is its own)."""
    return mod if mods[mod].name == "__init__.py" else mod.rpartition(".")[0]


def _allowed(mod: str, owner: str, name: str, mods: dict[str, Path]) -> bool:
    """May ``mod`` use ``owner``'s private ``name``? A private submodule to its own package's
    modules; a submodule's private name to its package's ``__init__`` (a re-export)."""
    if owner == mod:
        return True
    sub = f"{owner}.{name}"
    if sub in mods:
        return mod == owner or mod.startswith(owner + ".")
    return mods[mod].name == "__init__.py" and owner.startswith(mod + ".")


def private_imports(mods: dict[str, Path]) -> list[tuple[str, int, str]]:
    """``(module, line, "owner._name")`` for every use of another module's private name:
    ``from owner import _name`` or ``owner._name`` through an imported module."""
    out: list[tuple[str, int, str]] = []
    for mod, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        bound: dict[str, str] = {}  # local name -> the project module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname and a.name in mods:
                        bound[a.asname] = a.name
                    elif a.name.split(".")[0] in mods:
                        bound[a.name.split(".")[0]] = a.name.split(".")[0]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node.level, node.module)
                if base not in mods:
                    continue
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    if sub in mods:
                        bound[a.asname or a.name] = sub
                    if _private(a.name) and not _allowed(mod, base, a.name, mods):
                        out.append((mod, node.lineno, f"{base}.{a.name}"))
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and _private(node.attr)):
                continue
            chain: list[str] = []
            v: ast.expr = node.value
            while isinstance(v, ast.Attribute):
                chain.append(v.attr)
                v = v.value
            if not isinstance(v, ast.Name) or v.id not in bound:
                continue
            owner = ".".join([bound[v.id], *reversed(chain)])
            if owner in mods and not _allowed(mod, owner, node.attr, mods):
                out.append((mod, node.lineno, f"{owner}.{node.attr}"))
    return sorted(set(out))


def private_overrides(mods: dict[str, Path]) -> list[tuple[str, int, str]]:
    """``(module, line, "owner.Base._name")`` for every method ``_name`` of a class whose base
    ``Base`` (imported by name, ``from owner import Base``) is a class of another module that
    defines ``_name`` too."""
    methods: dict[tuple[str, str], set[str]] = {}  # (module, class) -> its private methods
    trees = {mod: ast.parse(path.read_text(), str(path)) for mod, path in mods.items()}
    for mod, tree in trees.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                methods[(mod, node.name)] = {
                    f.name for f in node.body
                    if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)) and _private(f.name)}
    out: list[tuple[str, int, str]] = []
    for mod, tree in trees.items():
        is_pkg = mods[mod].name == "__init__.py"
        origin: dict[str, tuple[str, str]] = {}  # local name -> (module, class)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node.level, node.module)
                for a in node.names:
                    if (base, a.name) in methods:
                        origin[a.asname or a.name] = (base, a.name)
        for node in ast.walk(tree):
            if not isinstance(node, ast.ClassDef):
                continue
            own = methods[(mod, node.name)]
            for b in node.bases:
                if isinstance(b, ast.Name) and b.id in origin:
                    owner, cls = origin[b.id]
                    for f in node.body:
                        if (isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                                and f.name in own and f.name in methods[(owner, cls)]):
                            out.append((mod, f.lineno, f"{owner}.{cls}.{f.name}"))
    return sorted(out)


def wing_part(mod: str) -> str:
    """The part of the rig_bridge wing a module is in: a WING sub-package, ``top`` or
    ``core``."""
    parts = mod.split(".")
    if mod in WING_TOP:
        return "top"
    return parts[1] if len(parts) > 2 or parts[1] in WING else "core"


def wing_violations(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """``(module, dependency)`` for every rig_bridge import the wing's layering forbids."""
    out = []
    for mod, deps in graph.items():
        if not mod.startswith("rig_bridge"):
            continue
        here = wing_part(mod)
        for d in deps:
            if not d.startswith("rig_bridge"):
                continue
            there = wing_part(d)
            if there == "top":
                ok = here in ("cli", "top")
            elif here == "core":
                ok = there == "core"
            elif here == "top":
                ok = there != "cli"
            else:
                ok = there in ("core", here) or there in WING[here]
            if not ok:
                out.append((mod, d))
    return sorted(out)


def doc_name(mod: str, path: Path) -> str:
    """How docs/architecture.md names a rig_bridge module: its path in backticks (a package as
    ``rig_bridge/link/``)."""
    rel = path.relative_to(ROOT).as_posix()
    return "`" + (rel[: -len("__init__.py")] if path.name == "__init__.py" else rel) + "`"


def undocumented(mods: dict[str, Path], doc: str) -> list[str]:
    """The rig_bridge modules docs/architecture.md does not name."""
    return [m for m, p in mods.items() if m.startswith("rig_bridge") and doc_name(m, p) not in doc]


def main() -> int:
    mods = modules()
    graph = imports(mods)
    if "-v" in sys.argv:
        for comp in cycles(graph):
            for m in comp:
                print(" ", m, "->", sorted(d for d in graph[m] if d in comp))
    bad = 0
    for comp in cycles(graph):
        bad += 1
        print("import cycle:", " <-> ".join(comp))
    for m, n in long_modules(mods):
        bad += 1
        print(f"module over {MAX_LINES} lines: {m} ({n})")
    for m, n in long_modules(c_sources()):
        bad += 1
        print(f"C source over {MAX_LINES} lines: {m} ({n})")
    for t, owners in topic_owners(mods).items():
        if len(owners) != 1:
            bad += 1
            print(f"topic {t} spelled in {len(owners)} modules: {', '.join(owners)}")
    for m, line, name in private_imports(mods):
        bad += 1
        print(f"private name of another module: {m}:{line} uses {name}")
    for m, line, name in private_overrides(mods):
        bad += 1
        print(f"private method of another module's class overridden: {m}:{line} ({name})")
    for m, d in wing_violations(graph):
        bad += 1
        print(f"rig_bridge layering: {m} ({wing_part(m)}) imports {d} ({wing_part(d)})")
    for m in undocumented(mods, ARCH_DOC.read_text()):
        bad += 1
        print(f"rig_bridge module not named in docs/architecture.md: {m}")
    print("ok" if not bad else f"{bad} problem(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
