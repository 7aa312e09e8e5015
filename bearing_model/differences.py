"""Second-order finite differences of a sampled history, whole or streamed in chunks.

:func:`derivative` is ``numpy.gradient(u, t, edge_order=...)`` written out, operation for
operation, with the one choice numpy makes from the whole array made explicit: the uniform
formulas when every time step is the same (``spacing`` a number), else the non-uniform ones.
That lets a window of a long history give, bit for bit, the values the whole array gives
(:class:`DerivativeStream`: ``vfs simulate`` streams a history through it). Pure functions and one
small stateful shell; SI units of the caller (u in m, t in s: m/s).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def spacing(t: np.ndarray) -> float | np.ndarray:
    """The time steps of ``t`` as numpy.gradient takes them: one number when all are equal,
    else the array of steps."""
    d = np.diff(np.asarray(t, dtype=float))
    return float(d[0]) if d.size and bool(np.all(d == d[0])) else d


def derivative(u: np.ndarray, dx: float | np.ndarray, edge_order: int = 2, *,
               start: bool = True, end: bool = True) -> np.ndarray:
    """du/dt of samples ``u`` with steps ``dx`` (a number: uniform; else ``len(u) - 1`` steps):
    central differences inside, one-sided of ``edge_order`` (1 or 2) at the ends. ``start`` /
    ``end`` False: that end of ``u`` is inside a longer history, and its value (left 0) is not
    meaningful. Equal to ``numpy.gradient(u, t, edge_order=edge_order)`` for ``dx =
    spacing(t)``; at least ``edge_order + 1`` samples."""
    f = np.asarray(u, dtype=float)
    out = np.zeros_like(f)
    uniform = np.ndim(dx) == 0
    if uniform:
        h = float(dx)  # type: ignore[arg-type]
        out[1:-1] = (f[2:] - f[:-2]) / (2.0 * h)
    else:
        d = np.asarray(dx, dtype=float)
        dx1, dx2 = d[0:-1], d[1:]
        a = -(dx2) / (dx1 * (dx1 + dx2))
        b = (dx2 - dx1) / (dx1 * dx2)
        c = dx1 / (dx2 * (dx1 + dx2))
        out[1:-1] = a * f[:-2] + b * f[1:-1] + c * f[2:]
    if edge_order == 1:
        if start:
            out[0] = (f[1] - f[0]) / (dx if uniform else d[0])
        if end:
            out[-1] = (f[-1] - f[-2]) / (dx if uniform else d[-1])
        return out
    if start:
        if uniform:
            a0, b0, c0 = -1.5 / h, 2.0 / h, -0.5 / h
        else:
            d1, d2 = d[0], d[1]
            a0 = -(2.0 * d1 + d2) / (d1 * (d1 + d2))
            b0 = (d1 + d2) / (d1 * d2)
            c0 = -d1 / (d2 * (d1 + d2))
        out[0] = a0 * f[0] + b0 * f[1] + c0 * f[2]
    if end:
        if uniform:
            a1, b1, c1 = 0.5 / h, -2.0 / h, 1.5 / h
        else:
            d1, d2 = d[-2], d[-1]
            a1 = (d2) / (d1 * (d1 + d2))
            b1 = -(d2 + d1) / (d1 * d2)
            c1 = (2.0 * d2 + d1) / (d2 * (d1 + d2))
        out[-1] = a1 * f[-3] + b1 * f[-2] + c1 * f[-1]
    return out


def history_derivative(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """du/dt along a whole history: second order everywhere (first order at the ends of a
    two-sample history, zero for one sample); ``numpy.gradient(u, t, edge_order=2)``."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.zeros_like(np.asarray(u, dtype=float))
    return derivative(u, spacing(t), 2 if len(t) > 2 else 1)


class DerivativeStream:
    """:func:`history_derivative` of several columns along a history that arrives in chunks of
    any length: :meth:`push` a chunk, get the derivatives of the rows that are complete (a row
    needs its successor; the first needs three rows), :meth:`finish` for the rest. ``step``: the
    whole history's time step when all are equal (known beforehand, e.g. from a first pass),
    else None (the non-uniform formulas, as numpy uses them for such a history). Holds at most
    three rows between calls."""

    def __init__(self, n_columns: int, step: float | None) -> None:
        self.step = step
        self._t = np.zeros(0)
        self._u = np.zeros((n_columns, 0))
        self._ctx = 0  # rows of context (already emitted) at the start of the buffer
        self._start = True  # the buffer starts at the history's first row

    def _emit(self, stop: int, end: bool) -> tuple[np.ndarray, list[np.ndarray]]:
        t, u, n = self._t, self._u, len(self._t)
        if n < 2:
            out = [np.zeros(n - self._ctx) for _ in u]
        else:
            dx = self.step if self.step is not None else np.diff(t)
            order = 2 if (n > 2 or not (self._start and end)) else 1
            out = [derivative(c, dx, order, start=self._start, end=end)[self._ctx:stop]
                   for c in u]
        return t[self._ctx:stop], out

    def _none(self) -> tuple[np.ndarray, list[np.ndarray]]:
        return np.zeros(0), [np.zeros(0) for _ in self._u]

    def push(self, t: np.ndarray, columns: Sequence[np.ndarray]
             ) -> tuple[np.ndarray, list[np.ndarray]]:
        """Add a chunk (times and one array per column); the times of the rows now complete
        and their derivatives, one array per column, in order (possibly none)."""
        self._t = np.concatenate((self._t, np.asarray(t, dtype=float)))
        self._u = np.concatenate((self._u, np.asarray(columns, dtype=float).reshape(
            len(self._u), -1)), axis=1)
        n = len(self._t)
        if (self._start and n < 3) or n - 1 <= self._ctx:
            return self._none()
        out = self._emit(n - 1, end=False)
        keep = min(n, 3)
        self._t, self._u = self._t[-keep:], self._u[:, -keep:]
        self._ctx, self._start = keep - 1, False
        return out

    def finish(self) -> tuple[np.ndarray, list[np.ndarray]]:
        """The times and derivatives of the rows still held, the history's last included."""
        n = len(self._t)
        out = self._emit(n, end=True) if n > self._ctx else self._none()
        self._t, self._u, self._ctx = self._t[:0], self._u[:, :0], 0
        return out


__all__ = ["DerivativeStream", "derivative", "history_derivative", "spacing"]
