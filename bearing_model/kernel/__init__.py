"""The element's pure-C kernel: ``vfs_element.h`` / ``vfs_element.c`` (C99, no Python), and the
compiled time-history driver around it: ``vfs_analysis.h`` / ``vfs_analysis*.c``.

The one compiled copy of :func:`bearing_model.element.trial`. The Python extension
``bearing_model._fastcore`` is built from every C source here, :data:`ALL_SOURCES` (setup.py;
bound with ctypes in :mod:`bearing_model.fast` and :mod:`bearing_model.analysis.compiled`); a
native FMU or a compiled driver compiles the element's files, e.g.
``cc -std=c99 -O2 -I DIR -c DIR/vfs_element.c``, with ``DIR`` = :data:`DIR`.

The lists below are derived from the directory (a glob), so a new translation unit is picked up
by every build that uses them: the extension, the native FMUs (fmu_src/native_fmu.py), the tests.
"""

from __future__ import annotations

from pathlib import Path

#: directory holding the kernel's C sources (installed with the package)
DIR = Path(__file__).resolve().parent
#: the kernel's header (structs, error codes, law kinds, function prototypes)
HEADER = DIR / "vfs_element.h"
#: the kernel's C sources, to be compiled together with a host (FMU glue, driver)
SOURCES = (DIR / "vfs_element.c",)
#: the compiled time-history driver's C sources (vfs_analysis.h; needs :data:`SOURCES`): the
#: entry points and the sub-stepping driver, the rigid-mass and the stick models
ANALYSIS_SOURCES = tuple(sorted(DIR.glob("vfs_analysis*.c")))
#: every C source of the kernel directory (the extension compiles them all, with _fastcore.c)
ALL_SOURCES = tuple(sorted(DIR.glob("*.c")))

__all__ = ["ALL_SOURCES", "ANALYSIS_SOURCES", "DIR", "HEADER", "SOURCES"]
