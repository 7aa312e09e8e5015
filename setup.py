"""Build the optional compiled kernel of the element (bearing_model/_fastcore.c).

Everything else is declared in pyproject.toml. If no C compiler is available the build still
succeeds (``optional=True``) and bearing_model runs on its pure-Python reference path.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "bearing_model._fastcore",
            ["bearing_model/_fastcore.c"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        )
    ]
)
