"""The compiled kernel in the tests: skipped without it, or failed when ``VFS_REQUIRE_KERNEL=1``
(CI), with the reason the product gives (:func:`bearing_model.fast.unavailable_reason`).

Mark a test ``@pytest.mark.needs_kernel`` (the element kernel, ``bearing_model._fastcore``) or
``@pytest.mark.needs_kernel(driver=True)`` (the compiled analysis driver as well): the hooks in
tests/conftest.py skip or fail it before it runs. Inside a test that also runs without the
kernel, :func:`kernel_available` fails when the kernel is required instead of returning False.
"""

from __future__ import annotations

import os

import pytest

ENV = "VFS_REQUIRE_KERNEL"


def required() -> bool:
    """Whether the compiled kernel is required (``VFS_REQUIRE_KERNEL`` set, not "0")."""
    return os.environ.get(ENV, "") not in ("", "0")


def missing(driver: bool = False) -> str | None:
    """Why the compiled kernel (with ``driver``: and the compiled analysis driver) is not
    available, or None when it is."""
    from bearing_model import fast

    why = fast.unavailable_reason()
    if why is not None:
        return why
    if driver:
        from bearing_model.analysis import compiled as cdrv

        if not cdrv.available():
            return ("bearing_model._fastcore has no compiled analysis driver of this version "
                    "(kernel/vfs_analysis.c; reinstall: pip install -e .)")
    return None


def message(why: str) -> str:
    return f"the compiled kernel is required ({ENV}=1) but missing: {why}"


def kernel_available(driver: bool = False) -> bool:
    """True with the compiled kernel; without it False, or a test failure when it is
    required."""
    why = missing(driver)
    if why is not None and required():
        pytest.fail(message(why), pytrace=False)
    return why is None
