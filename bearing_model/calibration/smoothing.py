"""Savitzky-Golay smoothing and differentiation of sampled signals that may have gaps (missing
``seq``): the filters run on a uniform grid (gaps interpolated) and are sampled back at the
original times. Used by the rig compensation, the record preparation and the bootstrap.
Gaps longer than :data:`MAX_GAP_S` (a long test's selection of cycles) are not bridged: each
run between them is filtered on its own. Units: ``t`` and windows in s; the derivative is per
second."""

from __future__ import annotations

import numpy as np

#: Longest gap [s] the filters interpolate across (frame loss: milliseconds); longer ones split
#: the record into runs filtered separately.
MAX_GAP_S = 1.0


def uniform_grid(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``x`` interpolated onto a uniform grid from ``t[0]`` at the median interval: grid, values,
    interval [s]."""
    dt = float(np.median(np.diff(t)))
    n = int(round((t[-1] - t[0]) / dt)) + 1
    tu = t[0] + dt * np.arange(n)
    return tu, np.interp(tu, t, x), dt


def _window(n: int, dt: float, window_s: float) -> int:
    """The odd number of samples :func:`smooth` uses for ``window_s`` on ``n`` samples at ``dt``
    (0: too short to smooth)."""
    win = int(round(window_s / dt)) | 1
    win = max(5, min(win, (n - 1) | 1 if n % 2 == 0 else n))
    if win > n:
        win = n if n % 2 else n - 1
    return win if win >= 5 else 0


def smooth(t: np.ndarray, x: np.ndarray, window_s: float, deriv: int = 0) -> np.ndarray:
    """Savitzky-Golay smoothing (``deriv`` 0) or derivative (``deriv`` 1) of ``x(t)`` over
    ``window_s`` [s] (cubic; quadratic for the shortest, 5-sample window), sampled back at ``t``.
    Too short a record or window: ``x`` itself (a copy), or ``np.gradient`` for the
    derivative."""
    from scipy.signal import savgol_filter

    if t.size > 1:
        cuts = np.flatnonzero(np.diff(t) > MAX_GAP_S) + 1
        if cuts.size:
            bounds = [0, *cuts.tolist(), t.size]
            return np.concatenate([smooth(t[a:b], x[a:b], window_s, deriv)
                                   for a, b in zip(bounds[:-1], bounds[1:], strict=True)])
    if t.size < 2:
        return np.zeros_like(x) if deriv else x.copy()
    if t.size < 5:
        return np.gradient(x, t) if deriv else x.copy()
    tu, xu, dt = uniform_grid(t, x)
    win = _window(xu.size, dt, window_s)
    if not win:
        return np.gradient(x, t) if deriv else x.copy()
    y = savgol_filter(xu, win, 3 if win > 5 else 2, deriv=deriv, delta=dt, mode="interp")
    return np.interp(t, tu, y)


def white_noise_level(t: np.ndarray, x: np.ndarray, window_s: float) -> float:
    """The standard deviation of white noise on a smooth signal ``x(t)``: the residual of
    :func:`smooth` over ``window_s`` [s] divided by ``sqrt(1 - h)``, ``h`` the filter's weight of
    the centre sample (the residual of a least-squares smoother keeps only ``1 - h`` of the
    noise's variance: 11 % less standard deviation over 11 samples, 5.5 % over 21)."""
    from scipy.signal import savgol_coeffs

    if t.size < 5:
        return float(np.std(x))
    dt = float(np.median(np.diff(t)))
    win = _window(int(round((t[-1] - t[0]) / dt)) + 1, dt, window_s)
    if not win:
        return float(np.std(x - np.mean(x)))
    h = float(savgol_coeffs(win, 3 if win > 5 else 2)[win // 2])
    return float(np.std(x - smooth(t, x, window_s))) / float(np.sqrt(1.0 - h))


def smooth_derivative(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """The time derivative of ``x`` by :func:`smooth` (per second)."""
    return smooth(t, x, window_s, deriv=1)


__all__ = ["MAX_GAP_S", "smooth", "smooth_derivative", "uniform_grid", "white_noise_level"]
