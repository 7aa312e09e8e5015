"""Build the optional compiled kernel of the element.

``bearing_model._fastcore`` is one shared library made of every C source of
bearing_model/kernel/ (a glob: the list bearing_model.kernel.ALL_SOURCES is the same glob): the
pure-C element kernel (vfs_element.c, no Python.h: the same sources a native FMU compiles), the
compiled time-history driver around it (vfs_analysis*.c, plain C too), and a tiny
extension-module stub (bearing_model/_fastcore.c). Everything else is declared in
pyproject.toml. If no C compiler is available the build still succeeds (``optional=True``) and
bearing_model runs on its pure-Python reference path.
"""

import shutil
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
KERNEL = "bearing_model/kernel"


def kernel_files(pattern: str) -> list[str]:
    """The kernel directory's files matching ``pattern``, relative to setup.py (setuptools wants
    relative paths), sorted (a reproducible link order)."""
    return sorted(p.relative_to(HERE).as_posix() for p in (HERE / KERNEL).glob(pattern))


#: the README's sample inputs (examples/data/, the sdist has them: MANIFEST.in), shipped in
#: the wheel as bearing_model/sample_data/ for `vfs examples DIR`
SAMPLES = ("bearing.json", "history.csv", "ground-motion.csv", "protocol.json", "specimen.json",
           "rig-log.mcap")


class BuildPy(build_py):
    """build_py that adds the sample inputs to the built package (not in an editable install:
    there `vfs examples` reads examples/data/ of the checkout)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        dest = Path(self.build_lib) / "bearing_model" / "sample_data"
        dest.mkdir(parents=True, exist_ok=True)
        for name in SAMPLES:
            shutil.copyfile(HERE / "examples" / "data" / name, dest / name)


KERNEL_SOURCES = kernel_files("*.c")
KERNEL_HEADERS = kernel_files("*.h")

setup(
    cmdclass={"build_py": BuildPy},
    ext_modules=[
        Extension(
            "bearing_model._fastcore",
            ["bearing_model/_fastcore.c", *KERNEL_SOURCES],
            depends=KERNEL_HEADERS,
            include_dirs=["bearing_model"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        )
    ],
    # the kernel's C sources travel with the package (a native FMU is compiled from them)
    package_data={"bearing_model.kernel": ["*.c", "*.h"]},
)
