#!/usr/bin/env python
"""Build the FMUs: ``python build.py [--dest DIR] [--trivial] [--no-native] [--platforms P,..]``
and bake a bearing: ``python build.py --bearing FILE|PRESET --out OUT.fmu [--fmi 2|3]``.

The code is :mod:`fmu_src.builder` (in the package, so that an installed wheel has it too: ``vfs
fmu build`` and ``vfs fmu bake`` run the same functions); ``python build.py --help`` lists the
options. The names below are re-exported for the tools and tests that import ``build``.
"""

from __future__ import annotations

import sys

from fmu_src.builder import (
    ALL_PLATFORMS,
    BASE_UNITS,
    FMUS,
    HELPER,
    INT_BOUNDS,
    ROOT,
    SRC,
    bake_bearing,
    build_all,
    build_native,
    build_one,
    compile_shim,
    fix_model_description,
    helper_name,
    main,
    main_with_signals,
    render_helper,
    runtime_files,
    stage_slave,
)

__all__ = ["ALL_PLATFORMS", "BASE_UNITS", "FMUS", "HELPER", "INT_BOUNDS", "ROOT", "SRC",
           "bake_bearing", "build_all", "build_native", "build_one", "compile_shim",
           "fix_model_description", "helper_name", "main", "main_with_signals", "render_helper",
           "runtime_files", "stage_slave"]

if __name__ == "__main__":
    sys.exit(main_with_signals())
