"""Fast path of REQPY's single-component wavelet matching (Montejo & Suarez 2013; PyPI
``reqpy-M``, :func:`reqpy_M.generate_single_component_compatible_record`), same algorithm.

REQPY decomposes the record with a continuous wavelet transform (CWT, Suarez-Montejo wavelet,
300 scales), then scales each detail function ``nit`` times by target / record 5 % PSA at its
period, the PSA being a frequency-domain response spectrum recomputed after each update; it
keeps the iteration of least RMS error and corrects the baseline. A profile of one Chapter 6
record (docs/benchmarks.md, "Record matching") puts ~53 % of its time in the 35 spectra (one
inverse FFT per period and spectrum, the transfer function rebuilt each time), ~35 % in the
iteration's bookkeeping (all 31 iterations of all 300 detail functions are stored: 0.3-1.3 GB
per record), the CWT ~12 %. Here, with REQPY's definitions (4-11x less CPU per record):

- the detail functions are scaled by a cumulative factor per scale and the record rebuilt as
  one matrix-vector product (the trapezoid rule over the scales), nothing stored per iteration;
- the spectra are computed only at the periods of the matching range (the only ones the
  iteration reads), with the transfer functions built once per record, the inverse FFTs in
  blocks; the FFT length is REQPY's (zero padding 10 x the longest period) except where the
  oscillator's free vibration wrapped around is below 1e-6 there too (padding >= 50 periods:
  ``exp(-2 pi zeta 50) = 1.5e-7``), where it is a shorter fast length with that padding (equal
  to REQPY's spectrum to 2e-7 above 4 dt; 1e-4 at the Nyquist period 2 dt, where the band
  limit's wrap-around decays only as 1 / padding);
- the CWT and the detail functions are the same FFT convolutions ("same" mode, the same
  sampled wavelets) done with one FFT of the record and blocks of scales.

The baseline correction and the target interpolation are REQPY's own public functions
(:func:`reqpy_M.piecewise_baseline_detrending` etc.). tests/bearing_model/study/
test_wavelet_match.py compares every piece and the whole match with REQPY on a short record.
Units: whatever the record and the target share (REQPY: g).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["fd_spectrum", "wavelet", "cwt_details", "match_record", "WAVELET_OMEGA",
           "WAVELET_ZETA", "SCALES", "K_PSI"]

#: the Suarez-Montejo wavelet's parameters REQPY uses: central frequency [rad/s] and decay
WAVELET_OMEGA = math.pi
WAVELET_ZETA = 0.05
#: number of CWT scales (REQPY's ``NS``)
SCALES = 300
#: admissibility constant of the wavelet with these parameters (REQPY's value)
K_PSI = 3.18242642
#: the FFT padding that makes the wrap-around negligible at a period [periods]
_PAD_PERIODS = 50.0
#: rows of an inverse-FFT block (bounds the temporaries to ~16 rows x the FFT length)
_BLOCK = 16
#: most bytes of the transfer functions kept across the iterations (more: built per block)
_PLAN_BYTES = 256 << 20


def _next_fast(n: int) -> int:
    import scipy.fft

    return int(scipy.fft.next_fast_len(n, real=True))


def fd_spectrum(dt: float, a: np.ndarray, periods: np.ndarray, damping: float = 0.05,
                longest: float | None = None, plan: dict[str, Any] | None = None) -> np.ndarray:
    """Pseudo-acceleration spectrum ``(2 pi / T)^2 max_t |u(t)|`` of ``a`` at ``periods`` (> 0),
    REQPY's frequency-domain definition: the record zero-padded by ``10 longest / dt`` samples
    to a power of 2 (``longest`` [s]: REQPY's longest period of the spectrum call, default
    ``max(periods)``), the exact SDOF transfer function ``-1 / (w_n^2 - w^2 + 2 i zeta w_n w)``
    at the FFT frequencies, the maximum over the record's samples.

    ``plan`` (from :func:`_plan`) reuses the transfer functions of the same record length,
    ``dt`` and periods across calls (the matching iterations)."""
    p = plan if plan is not None else _plan(dt, a.size, periods, damping, longest)
    import scipy.fft

    n = a.size
    sd = np.empty(p["periods"].size)
    spectra: dict[int, np.ndarray] = {}
    for idx, nfft, H in p["groups"]:
        A = spectra.get(nfft)
        if A is None:
            A = spectra[nfft] = scipy.fft.rfft(a, nfft)
        for b in range(0, idx.size, _BLOCK):
            h = H[b:b + _BLOCK] if H is not None else _transfer(dt, nfft, p["periods"][
                idx[b:b + _BLOCK]], p["damping"])
            y = scipy.fft.irfft(h * A, nfft, axis=1, overwrite_x=True)
            sd[idx[b:b + _BLOCK]] = np.max(np.abs(y[:, :n]), axis=1)
    w = 2.0 * np.pi / p["periods"]
    return w * w * sd


def _plan(dt: float, n: int, periods: np.ndarray, damping: float,
          longest: float | None) -> dict[str, Any]:
    """Transfer functions of :func:`fd_spectrum`, grouped by FFT length: ``{"periods",
    "damping", "groups": [(indices, nfft, H[len(indices), nfft // 2 + 1] or None), ...]}``
    (None: more than ``_PLAN_BYTES`` in all, built per block instead)."""
    T = np.asarray(periods, dtype=float).ravel()
    if T.size == 0 or not np.all(T > 0):
        raise ValueError("periods must be > 0")
    tmax = float(np.max(T)) if longest is None else float(longest)
    full = 1 << math.ceil(math.log2(n + int(10.0 * tmax / dt)))  # REQPY's FFT length
    # FFT lengths full * m / 32, m 5-smooth (fast lengths): a few groups of periods
    sizes = sorted({m * full // 32 for m in (4, 5, 6, 8, 9, 10, 12, 15, 16, 18, 20, 24, 25, 27,
                                             30)} | {full}) if full >= 32 else [full]
    lens = np.array([next(L for L in sizes if L >= min(full, n + math.ceil(_PAD_PERIODS * t / dt)))
                     for t in T])
    keep = 16 * float(np.sum(lens // 2 + 1)) <= _PLAN_BYTES
    groups = []
    for nfft in np.unique(lens):
        idx = np.flatnonzero(lens == nfft)
        groups.append((idx, int(nfft), _transfer(dt, int(nfft), T[idx], damping) if keep
                       else None))
    return {"periods": T, "damping": damping, "groups": groups}


def _transfer(dt: float, nfft: int, T: np.ndarray, damping: float) -> np.ndarray:
    """``-1 / (w_n^2 - w^2 + 2 i zeta w_n w)`` at the ``rfft`` frequencies, one row a period."""
    ww = 2.0 * np.pi * np.fft.rfftfreq(nfft, dt)
    wn = 2.0 * np.pi / T[:, None]
    den = wn * wn - ww * ww + 2j * damping * wn * ww
    den[np.abs(den) < 1e-15] = 1e-15
    return -1.0 / den


def wavelet(t: np.ndarray, omega: float = WAVELET_OMEGA,
            zeta: float = WAVELET_ZETA) -> np.ndarray:
    """The Suarez-Montejo mother wavelet ``exp(-zeta omega |t|) sin(omega t)``."""
    return np.exp(-abs(zeta) * omega * np.abs(t)) * np.sin(omega * t)


def cwt_details(s: np.ndarray, dt: float, scales: np.ndarray) -> np.ndarray:
    """Detail functions ``D[scale, time]`` of ``s`` (REQPY's CWT and reconstruction kernels):
    ``C_k = dt (s * psi((t - t_c) / a_k) / sqrt(a_k))`` and ``D_k = -dt / (K_psi a_k^2.5)
    (C_k * psi((t - t_c) / a_k))``, ``*`` the linear convolution cut to the record's samples
    centred ("same"), ``t_c`` the record's middle time; ``s`` has an even length."""
    import scipy.fft

    n = s.size
    t = np.arange(n) * dt
    tc = float(np.median(t))
    L = _next_fast(2 * n - 1)
    lo = (n - 1) // 2  # the "same" window of the full convolution
    S = scipy.fft.rfft(s, L)
    D = np.empty((scales.size, n))
    for b in range(0, scales.size, _BLOCK):
        a = scales[b:b + _BLOCK, None]
        W = scipy.fft.rfft(wavelet((t - tc) / a), L, axis=1)
        C = scipy.fft.irfft(S * W / np.sqrt(a), L, axis=1, overwrite_x=True)[:, lo:lo + n] * dt
        d = scipy.fft.irfft(scipy.fft.rfft(C, L, axis=1) * W, L, axis=1, overwrite_x=True)
        D[b:b + _BLOCK] = d[:, lo:lo + n] * (-dt / (K_PSI * a ** 2.5))
    return D


def _trapezoid_weights(x: np.ndarray) -> np.ndarray:
    dx = np.diff(x)
    w = np.zeros(x.size)
    w[:-1] += dx / 2.0
    w[1:] += dx / 2.0
    return w


def match_record(s: np.ndarray, fs: float, T_target: np.ndarray, target: np.ndarray,
                 T1: float, T2: float, nit: int = 30, damping: float = 0.05,
                 baseline: str = "piecewise", target_disp: float = 0.0) -> dict[str, Any]:
    """REQPY's ``generate_single_component_compatible_record(s, fs, T_target, target,
    T1PSA=T1, T2PSA=T2, zi=damping, nit=nit, baseline_method=baseline,
    BL_target_disp=target_disp)`` (defaults otherwise; baseline ``"piecewise"`` or ``"none"``),
    fast. Returns ``{"dt", "sc" (matched, baseline-corrected), "sc_unc", "scale_factor",
    "best_iteration", "rmse" [%] per iteration, "periods", "psa" (of ``sc_unc``, the matching
    periods), "target" (there)}``."""
    import reqpy_M

    s = np.asarray(s, dtype=float)
    dt = 1.0 / fs
    if s.size % 2:
        s = np.append(s, 0.0)
    n = s.size
    order = np.argsort(T_target)
    To, tg = np.asarray(T_target, float)[order], np.asarray(target, float)[order]
    ff1, ff2 = min(4.0 / (n * dt), 0.1), 1.0 / (2.0 * dt)
    # REQPY's range checks: clamp to the target's periods and the record's Nyquist period; a
    # range beyond the record's length lowers the lowest CWT frequency
    t1, t2 = (T1 if T1 > 1e-9 else To[0]), (T2 if T2 > 1e-9 else To[-1])
    t1, t2 = max(t1, To[0], 1.0 / ff2), min(t2, To[-1])
    if t2 > 1.0 / ff1:
        ff1 = 1.0 / t2
    if t1 >= t2:
        raise ValueError(f"invalid matching range [{t1}, {t2}] s")
    freqs = np.geomspace(ff2, ff1, SCALES)
    T = 1.0 / freqs
    scales = WAVELET_OMEGA / (2.0 * np.pi * freqs)
    loc = np.flatnonzero((T >= t1) & (T <= t2))
    if loc.size == 0:
        raise ValueError("no target spectrum points in the matching range")
    ds = reqpy_M.log_interp(T[loc], To, tg)
    Tm = T[loc]
    plan = _plan(dt, n, Tm, damping, float(np.max(T)))

    D = cwt_details(s, dt, scales)
    w = _trapezoid_weights(scales)
    sr = np.einsum("k,kn->n", w, D)  # no BLAS: the same sums whatever its threads
    sf = float(np.sum(ds) / np.sum(fd_spectrum(dt, s, Tm, damping, plan=plan)))
    factor = np.full(SCALES, sf)  # cumulative factor of each detail function
    rec = sf * sr
    psa = fd_spectrum(dt, rec, Tm, damping, plan=plan)
    best = (math.inf, 0, rec, psa)
    rmse = []
    for q in range(nit + 1):
        if q:
            factor[loc] *= ds / psa
            rec = np.einsum("k,kn->n", w * factor, D)
            psa = fd_spectrum(dt, rec, Tm, damping, plan=plan)
        e = float(np.linalg.norm(np.abs(psa - ds) / ds) / math.sqrt(loc.size) * 100.0)
        rmse.append(e)
        if e < best[0]:  # the first least error, as numpy's argmin
            best = (e, q, rec, psa)
    _, q_best, sc_unc, psa_best = best
    t = np.linspace(0.0, (n - 1) * dt, n)
    if baseline == "piecewise":
        sc = reqpy_M.piecewise_baseline_detrending(sc_unc.copy(), t, target_disp=target_disp)
    elif baseline == "none":
        sc = sc_unc.copy()
    else:
        raise ValueError(f"baseline must be 'piecewise' or 'none', got {baseline!r}")
    return {"dt": dt, "sc": np.asarray(sc, float), "sc_unc": sc_unc, "scale_factor": sf,
            "best_iteration": q_best, "rmse": np.array(rmse), "periods": Tm, "psa": psa_best,
            "target": ds}
