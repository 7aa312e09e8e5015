"""fmu_src: the VFS bearing as FMUs (pythonfmu FMI 2.0; native C FMI 2.0 and 3.0).

:mod:`fmu_src.builder` builds them (``python build.py``, ``vfs fmu build``), :mod:`fmu_src.bake`
bakes a bearing into a native FMU (``vfs fmu bake``: from the prebuilt templates of an installed
wheel, :mod:`fmu_src.templates`, no compiler), :mod:`fmu_src.master` and :mod:`fmu_src.osp` run
them. See docs/fmu.md.
"""
