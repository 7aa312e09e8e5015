"""The model check of the Chapter 6 gap (issue 20): the same designs through several NLTHA models.

For every record of a study (normally the 44 spectrum-matched crustal components at alpha = 3,
``studies/chapter6-model-check.json``) and every design of its grid, the peak displacement of the
rigid mass on the FPS is computed by each :class:`ModelVariant`:

* ``batch``: the study's vectorised Coulomb FPS (:func:`.batch.fps_batch`), at the design's
  activation displacement (1e-5 m, the seed's Sec. 3.4.4 value: k_init = mu W / 1e-5 m) or
  another;
* ``multilinear`` and ``element``: the study runner's engines (:func:`.runner.run_chunk`: the
  analysis module's Newton on the multilinear FPS, and on the full VFS element);
* ``opensees``: OpenSees' ``singleFPBearing`` (the seed's element), Coulomb friction, with
  ``k_init = mu W / d_act`` for two activation displacements, without or with Rayleigh damping.

Rayleigh damping here is classical Rayleigh, zeta at two frequencies: the design's
``2 pi / T_n`` and the pre-sliding frequency ``sqrt(k_init / m) = sqrt(mu g / d_act)``;
``alpha_M`` on the mass, ``beta_K`` on the element's current tangent (``-doRayleigh``; without
that flag singleFPBearing adds no stiffness-proportional damping). Everything per record is one
task; the driver runs the records in worker processes and keeps one Parquet part per record
(resumable). SI units: m, s, N; the weight W is the study's (the response per unit weight does
not depend on it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..units import G
from .definition import design_grid


@dataclass(frozen=True)
class ModelVariant:
    """One NLTHA model: ``engine`` (batch, multilinear, element, opensees), activation
    displacement ``d_act`` [m] (k_init = mu W / d_act) and Rayleigh damping ratio (fraction;
    0 = none, opensees only)."""

    name: str
    engine: str
    d_act: float = 1e-5
    rayleigh_zeta: float = 0.0


#: The variants of the model check; the first is the reference of the relative differences.
VARIANTS: tuple[ModelVariant, ...] = (
    ModelVariant("batch", "batch", 1e-5),
    ModelVariant("batch_dact1mm", "batch", 1e-3),
    ModelVariant("multilinear", "multilinear", 1e-5),
    ModelVariant("element", "element", 1e-5),
    ModelVariant("opensees", "opensees", 1e-5),
    ModelVariant("opensees_dact1mm", "opensees", 1e-3),
    ModelVariant("opensees_rayleigh2", "opensees", 1e-5, 0.02),
    ModelVariant("opensees_dact1mm_rayleigh2", "opensees", 1e-3, 0.02),
)


def rayleigh_coefficients(zeta: float, w1: float, w2: float) -> tuple[float, float]:
    """(alpha_M [1/s], beta_K [s]) giving the damping ratio ``zeta`` at ``w1`` and ``w2``
    [rad/s]."""
    return 2.0 * zeta * w1 * w2 / (w1 + w2), 2.0 * zeta / (w1 + w2)


def opensees_fps(dt: float, ag: np.ndarray, mu: float, R: float, weight: float, d_act: float,
                 rayleigh_zeta: float = 0.0, period: float | None = None,
                 iter_tol: float = 1e-6) -> dict[str, float]:
    """Rigid mass ``weight/g`` on OpenSees' 2-D ``singleFPBearing`` (Coulomb ``mu``, radius
    ``R`` [m], ``k_init = mu weight / d_act``) under the ground acceleration ``ag`` [m/s^2] at
    ``dt`` [s]: the model of :func:`bearing_model.analysis.opensees.opensees_rigid_mass`
    (stiff axial spring under the constant load ``weight``, UniformExcitation, Newmark average
    acceleration at ``dt``, Newton to a displacement increment of 1e-10 m, a failed step
    retried as 10 KrylovNewton sub-steps), with optional Rayleigh damping ``rayleigh_zeta`` at
    ``2 pi / period`` and the pre-sliding frequency. A step that still fails is retried once
    more as 100 Newton sub-steps to 1e-8 m (``relaxed_steps``); after that
    :class:`~bearing_model.errors.ConvergenceError`. Returns ``peak`` and ``residual`` [m]
    (relative to the ground), ``retried_steps``, ``relaxed_steps`` and ``wall_s``."""
    from ..analysis.opensees import friction_material, newmark_transient, opensees
    from ..errors import ConvergenceError

    ops = opensees()
    ops.wipe()
    ops.logFile("/dev/null", "-noEcho")
    m = weight / G
    k_init = mu * weight / d_act
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    ops.node(1, 0.0, 0.0)
    ops.node(2, 0.0, 0.0)
    ops.fix(1, 1, 1, 1)
    ops.fix(2, 0, 0, 1)
    ops.mass(2, m, 0.0, 0.0)
    ops.uniaxialMaterial("Elastic", 1, 1e4 * weight)
    ops.uniaxialMaterial("Elastic", 2, 1e10)
    friction_material(ops, 1, {"law": "coulomb", "mu": mu})
    extra: list[Any] = ["-doRayleigh"] if rayleigh_zeta > 0 else []
    ops.element("singleFPBearing", 1, 1, 2, 1, float(R), float(k_init), "-P", 1, "-Mz", 2,
                "-orient", 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, *extra, "-iter", 25, iter_tol)
    if rayleigh_zeta > 0:
        if period is None:
            raise ValueError("Rayleigh damping needs the design period")
        a_m, b_k = rayleigh_coefficients(rayleigh_zeta, 2.0 * math.pi / period,
                                         math.sqrt(k_init / m))
        ops.rayleigh(a_m, b_k, 0.0, 0.0)
    ops.timeSeries("Constant", 100)
    ops.pattern("Plain", 100, 100)
    ops.load(2, 0.0, -weight, 0.0)
    ops.timeSeries("Path", 1, "-dt", dt, "-values", *map(float, ag), "-useLast")
    ops.pattern("UniformExcitation", 1, 1, "-accel", 1)
    newmark_transient(ops, "Plain", 1e-10)
    t0 = time.perf_counter()
    peak = 0.0
    u = 0.0
    retried = relaxed = 0
    for i in range(1, len(ag)):
        if ops.analyze(1, dt) != 0:
            retried += 1
            ops.algorithm("KrylovNewton")
            ok = ops.analyze(10, dt / 10)
            ops.algorithm("Newton")
            if ok != 0:
                relaxed += 1
                t_end = i * dt
                ops.test("NormDispIncr", 1e-8, 50)
                while ok != 0 or ops.getTime() < t_end - 1e-9 * dt:
                    ok = ops.analyze(1, dt / 100)
                    if ok != 0:
                        ops.wipe()
                        raise ConvergenceError(f"OpenSees at t = {t_end:.4g} s", 50,
                                               float("nan"))
                ops.test("NormDispIncr", 1e-10, 50)
        u = ops.nodeDisp(2, 1)
        peak = max(peak, abs(u))
    ops.wipe()
    return {"peak": peak, "residual": abs(u), "retried_steps": float(retried),
            "relaxed_steps": float(relaxed), "wall_s": time.perf_counter() - t0}


def _runner_peaks(study: dict[str, Any], rec: Any, spectrum: Any, engine: str) -> np.ndarray:
    from .runner import Chunk, run_chunk

    st = {**study, "engine": engine, "verify_simplified": False}
    n = len(design_grid(st))
    cols = run_chunk(st, rec, spectrum, Chunk("model-check", rec.index, 0, n))
    return np.array([math.nan if v is None else float(v) for v in cols["peak_displacement"]])


def check_record(study: dict[str, Any], rec: Any,
                 variants: Sequence[ModelVariant] = VARIANTS) -> dict[str, list]:
    """Every design of ``study``'s grid on record ``rec`` through every variant: the design
    columns of the study table (from the ``batch`` engine's run) and ``peak_<variant>`` [m],
    ``wall_<variant>`` [s per analysis], ``note_<variant>`` (an OpenSees analysis that did not
    converge, NaN peak, or needed relaxed steps). Designs with an error keep NaN peaks."""
    from .batch import fps_batch
    from .runner import Chunk, record_spectrum, run_chunk

    spectrum = record_spectrum(rec, study["spectrum_periods"])
    st = {**study, "engine": "batch", "verify_simplified": False}
    n = len(design_grid(st))
    base = run_chunk(st, rec, spectrum, Chunk("model-check", rec.index, 0, n))
    keep = ("record_set", "record", "record_index", "dt", "n_steps", "rule", "alpha", "period",
            "zeta_pct", "design_displacement", "mu", "R", "SS_d", "SCF", "error")
    out: dict[str, list] = {k: list(base[k]) for k in keep}
    ok = np.array([not e for e in base["error"]])
    mu = np.array([math.nan if v is None else float(v) for v in base["mu"]])
    R = np.array([math.nan if v is None else float(v) for v in base["R"]])
    W = study["structure"]["weight"] / study["structure"]["n_bearings"]
    for v in variants:
        peaks = np.full(n, math.nan)
        notes = [""] * n
        t0 = time.perf_counter()
        if v.engine == "batch":
            if ok.any():
                r = fps_batch(rec.dt, rec.ag, mu[ok], R[ok], v.d_act)
                peaks[ok] = r["peak_displacement"]
        elif v.engine in ("multilinear", "element"):
            if v.d_act != 1e-5:
                raise ValueError(f"{v.name}: the runner's engines use the design's d_act 1e-5 m")
            peaks = _runner_peaks(study, rec, spectrum, v.engine)
        elif v.engine == "opensees":
            from ..errors import ConvergenceError

            for k in np.flatnonzero(ok):
                try:
                    res = opensees_fps(rec.dt, rec.ag, float(mu[k]), float(R[k]), W, v.d_act,
                                       v.rayleigh_zeta, float(out["period"][k]))
                except ConvergenceError as exc:
                    notes[k] = str(exc)
                    continue
                peaks[k] = res["peak"]
                if res["relaxed_steps"]:
                    notes[k] = f"{int(res['relaxed_steps'])} steps to 1e-8 m"
        else:
            raise ValueError(f"unknown engine {v.engine!r}")
        out[f"peak_{v.name}"] = list(peaks)
        out[f"note_{v.name}"] = notes
        out[f"wall_{v.name}"] = [(time.perf_counter() - t0) / max(int(ok.sum()), 1)] * n
    return out


def run_model_check(study_file: str | Path, out: str | Path, *, workers: int = 2,
                    records_cache: str | Path | None = None,
                    variants: Sequence[ModelVariant] = VARIANTS) -> Any:
    """Run :func:`check_record` for every record of ``study_file`` in ``workers`` processes;
    one part per record in ``out/parts`` (a restart skips the finished records); returns the
    whole table (pandas). ``records_cache``: a directory of spectrum-matched records (e.g. a
    study table's ``_records``), default ``out/_records``."""
    import json
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd

    from ..io import atomic_write
    from .definition import load_study
    from .runner import build_records

    st, base = load_study(study_file)
    outp = Path(out)
    cache = Path(records_cache) if records_cache is not None else outp / "_records"
    recs = build_records(st, base, cache=cache, workers=workers)
    parts = outp / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    man = {"study": st, "variants": [asdict(v) for v in variants]}
    with atomic_write(outp / "_model_check.json") as fh:
        json.dump(man, fh, indent=1)
    todo = [r for r in recs if not (parts / f"{r.index:04d}.parquet").exists()]
    if todo:
        with ProcessPoolExecutor(max_workers=max(1, workers)) as ex:
            futs = {ex.submit(check_record, st, r, tuple(variants)): r for r in todo}
            from concurrent.futures import as_completed

            for f in as_completed(futs):
                r = futs[f]
                if f.exception() is not None:  # reported; a rerun tries the record again
                    print(f"{r.name}: {type(f.exception()).__name__}: {f.exception()}")
                    continue
                df = pd.DataFrame(f.result())
                with atomic_write(parts / f"{r.index:04d}.parquet", "wb") as fh:
                    df.to_parquet(fh, index=False)
    frames = [pd.read_parquet(parts / f"{r.index:04d}.parquet") for r in recs
              if (parts / f"{r.index:04d}.parquet").exists()]
    return pd.concat(frames, ignore_index=True)


def summarise(df: Any, variants: Sequence[str], reference: str = "batch") -> list[dict[str, Any]]:
    """Per variant and rule: n, median and dispersion of ratio = peak / Delta_d without and
    with SCF (COV pooled over periods and alphas of the table, mean of the per-period COVs,
    sd(ln)) and the relative difference of the peaks to ``reference`` (median, 95th
    percentile and max of |peak / peak_ref - 1|)."""
    from .statistics import dispersion

    rows = []
    d0 = df[df.error.fillna("") == ""]
    for rule, d in d0.groupby("rule", sort=False):
        for v in variants:
            p = d[f"peak_{v}"].values.astype(float)
            good = np.isfinite(p)
            r = p[good] / d.design_displacement.values[good]
            rs = r / d.SCF.values[good]
            dd = d[good]
            per = [dispersion(g, "cov") for _, g in _by_key(r, dd.period.values)]
            rel = np.abs(p[good] / d[f"peak_{reference}"].values[good] - 1.0)
            notes = d[f"note_{v}"].fillna("") if f"note_{v}" in d else None
            rows.append({
                "rule": rule, "variant": v, "analyses": int(good.sum()),
                "failed": int((~good).sum()),
                "relaxed": int(notes.str.contains("steps to").sum()) if notes is not None else 0,
                "median": float(np.median(r)), "cov": dispersion(r, "cov"),
                "cov_mean_per_period": _nanmean(per),
                "sd_ln": dispersion(r, "sd_ln"), "sd_log10": dispersion(r, "sd_log10"),
                "median_scf": float(np.median(rs)), "cov_scf": dispersion(rs, "cov"),
                "rel_diff_median": float(np.median(rel)),
                "rel_diff_p95": float(np.percentile(rel, 95)), "rel_diff_max": float(np.max(rel)),
                "wall_s_per_analysis": float(d[f"wall_{v}"].mean()),
            })
    return rows


def _nanmean(x: Sequence[float]) -> float:
    a = np.asarray(x, dtype=float)
    return float(np.mean(a[np.isfinite(a)])) if np.isfinite(a).any() else math.nan


def _by_key(values: np.ndarray, keys: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """(key, values[keys == key]) for every distinct key, in ascending order."""
    return [(float(k), values[keys == k]) for k in np.unique(keys)]


def by_period(df: Any, variants: Sequence[str], rule: str = "ec8-1994") -> list[dict[str, Any]]:
    """COV of the ratio per period and variant for one rule (the Fig. 6.5 curve per model)."""
    from .statistics import dispersion

    d = df[(df.error.fillna("") == "") & (df.rule == rule)]
    rows = []
    for T, g in d.groupby("period"):
        row: dict[str, Any] = {"rule": rule, "period": float(T)}
        for v in variants:
            r = g[f"peak_{v}"].values / g.design_displacement.values
            row[f"cov_{v}"] = dispersion(r[np.isfinite(r)], "cov")
            row[f"median_{v}"] = float(np.nanmedian(r))
        rows.append(row)
    return rows


def fig_cov_by_period(rows: list[dict[str, Any]], variants: Sequence[str], path: Path,
                      seed_range: tuple[float, float] = (0.09, 0.23)) -> None:
    """COV of the ratio against period for every variant (one line each)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import save_figure

    fig, ax = plt.subplots(figsize=(6.8, 4.2))
    T = [r["period"] for r in rows]
    for k, v in enumerate(variants):
        ax.plot(T, [r[f"cov_{v}"] for r in rows], marker="os^vDx*+"[k % 8], color=f"C{k}",
                label=v, lw=1.2)
    ax.axhspan(*seed_range, color="0.85", zorder=0, label="seed per-period range (Fig. 6.5a)")
    ax.axhline(0.13, color="k", ls="--", lw=0.8, label="seed Table 6.1 (0.13)")
    ax.set_xlabel("design period T_n [s]")
    ax.set_ylabel("COV of delta_analysis / delta_design")
    ax.set_title(f"Model check: {rows[0]['rule'] if rows else ''}, alpha = 3, crustal "
                 "spectrum-matched", fontsize=10)
    ax.set_ylim(0.0, None)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower center")
    save_figure(fig, path)
