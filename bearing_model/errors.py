"""Exception types of the project.

Every error a user can cause derives from :class:`VFSError`; the CLI turns those into one line on
stderr and a non-zero exit. Validation errors name the offending field (``field``) or row
(``row``), in the style of python-can's ``Message(check=True)`` and lmfit.
"""

from __future__ import annotations


class VFSError(Exception):
    """Base class of every error the project raises on purpose."""


class BearingSpecError(VFSError, ValueError):
    """Invalid bearing description; ``field`` is the dotted path of the offending key."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class InputError(VFSError, ValueError):
    """Invalid input data (history, ground motion, CLI argument); names the field and/or row."""

    def __init__(self, message: str, *, field: str | None = None, row: int | None = None) -> None:
        self.field = field
        self.row = row
        where = []
        if row is not None:
            where.append(f"row {row}")
        if field is not None:
            where.append(f"column/field '{field}'")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)


class GeometryError(VFSError, ValueError):
    """The slider position is outside the sliding surface (``|u| >= R``)."""


class KernelUnavailable(VFSError, RuntimeError):
    """The compiled kernel was asked for but is not built (or ``VFS_NO_FASTCORE`` is set): the
    reason says why; the pure-Python reference path needs no kernel."""


class ConvergenceError(VFSError, RuntimeError):
    """An iteration did not converge within ``max_iter``; has ``iterations`` and ``residual``."""

    def __init__(self, what: str, iterations: int, residual: float) -> None:
        self.iterations = iterations
        self.residual = residual
        super().__init__(
            f"{what} did not converge in {iterations} iterations (residual {residual:.3e})"
        )
