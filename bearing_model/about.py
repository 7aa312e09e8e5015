"""What is installed: the version, how (a wheel or a source checkout) and whether the compiled
kernel runs (``vfs --version``; the warning of ``import bearing_model``).

The version has one place, :data:`__version__` here (``bearing_model.__version__``;
pyproject.toml reads it: ``[tool.setuptools.dynamic]``); :func:`generator` is the text written
into what the project produces (FMU modelDescriptions, log metadata, calibrated bearing
files).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import warnings
from pathlib import Path

#: the version of the distribution, its one place
__version__ = "0.1.0"
#: the distribution (pyproject.toml ``project.name``)
DISTRIBUTION = "vfs-twin"
#: how much slower the pure-Python reference path is per step (docs/benchmarks.md: ~60x)
SLOWDOWN = "about 60 times slower per step"

_WARNED = False


def version() -> str:
    """:data:`__version__`."""
    return __version__


def generator() -> str:
    """``vfs-twin X.Y.Z``: who wrote a file (FMU generationTool, log and bearing metadata)."""
    return f"{DISTRIBUTION} {version()}"


def package_dir() -> Path:
    """The directory of the ``bearing_model`` package in use."""
    return Path(__file__).resolve().parent


def source_checkout() -> Path | None:
    """The source checkout the package runs from (its pyproject.toml names this
    distribution: ``make``'s editable install, or the tree on ``sys.path``), or None for an
    installed wheel."""
    root = package_dir().parent
    try:
        text = (root / "pyproject.toml").read_text()
    except OSError:
        return None
    return root if f'name = "{DISTRIBUTION}"' in text else None


def kernel_built() -> bool:
    """Whether the compiled kernel ``bearing_model._fastcore`` is installed (found, not
    loaded)."""
    try:
        return importlib.util.find_spec("bearing_model._fastcore") is not None
    except (ImportError, ValueError):
        return False


def kernel_status() -> tuple[bool, str]:
    """Whether the compiled kernel is loaded, and a line that says which file or why not."""
    from . import fast

    why = fast.unavailable_reason()
    if why is None:
        spec = importlib.util.find_spec("bearing_model._fastcore")
        return True, f"compiled kernel: loaded ({spec.origin if spec else '?'})"
    return False, (f"compiled kernel: NOT loaded ({why}): the pure-Python reference path runs, "
                   f"{SLOWDOWN}")


def version_text() -> str:
    """The lines of ``vfs --version``: version, Python, where the package is installed, the
    kernel ABI and whether the compiled kernel is loaded."""
    from . import fast

    root = source_checkout()
    where = f"source checkout {root}" if root else f"installed package {package_dir().parent}"
    loaded, line = kernel_status()
    abi = f"kernel ABI {fast.ABI_VERSION}"
    if loaded:
        lib = fast.kernel_library()
        abi += f" (library reports {lib.vfs_abi(0)})"
    vi = sys.version_info
    return "\n".join([f"{generator()} (Python {vi.major}.{vi.minor}.{vi.micro}, {where})",
                      f"{abi}; {line}"])


def warn_if_reference_path() -> None:
    """Warn once (RuntimeWarning) when an installed package, not a source checkout, has no
    compiled kernel: a wheel or sdist built without a C compiler runs the reference path.
    ``VFS_NO_FASTCORE`` (the reference path on purpose) is not warned about."""
    global _WARNED
    if _WARNED or os.environ.get("VFS_NO_FASTCORE") or source_checkout() is not None:
        return
    if kernel_built():
        return
    _WARNED = True
    warnings.warn(
        f"{DISTRIBUTION} {version()}: the compiled kernel bearing_model._fastcore is not "
        f"installed (built without a C compiler): the pure-Python reference path runs, "
        f"{SLOWDOWN}. Install the manylinux wheel, or reinstall where a C compiler is found "
        "(cc); `vfs --version` says which path runs.", RuntimeWarning, stacklevel=2)


__all__ = ["DISTRIBUTION", "generator", "kernel_built", "kernel_status", "source_checkout",
           "version", "version_text", "warn_if_reference_path"]
