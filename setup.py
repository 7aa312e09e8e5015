"""Build the optional compiled kernel of the element.

``bearing_model._fastcore`` is one shared library made of the pure-C element kernel
(bearing_model/kernel/vfs_element.c, no Python.h: the same sources a native FMU compiles), the
compiled time-history driver around it (bearing_model/kernel/vfs_analysis.c, plain C too) and a
tiny extension-module stub (bearing_model/_fastcore.c). Everything else is declared in
pyproject.toml. If no C compiler is available the build still succeeds (``optional=True``) and
bearing_model runs on its pure-Python reference path.
"""

from setuptools import Extension, setup

KERNEL = "bearing_model/kernel"

setup(
    ext_modules=[
        Extension(
            "bearing_model._fastcore",
            ["bearing_model/_fastcore.c", f"{KERNEL}/vfs_element.c", f"{KERNEL}/vfs_analysis.c"],
            depends=[f"{KERNEL}/vfs_element.h", f"{KERNEL}/vfs_analysis.h"],
            include_dirs=["bearing_model"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        )
    ],
    # the kernel's C sources travel with the package (a native FMU is compiled from them)
    package_data={"bearing_model.kernel": ["*.c", "*.h"]},
)
