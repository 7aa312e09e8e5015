"""``vfs report``: PNG figures of a calibration (matplotlib, Agg backend) and a one-page HTML
summary.

Figures: measured against predicted force-displacement loops (``loops.png``), the apparent
friction coefficient against sliding speed with the fitted mu(v) of each ring (``mu_v.png``),
residuals against time (``residuals.png``), per-cycle friction (``per_cycle.png``). The page
``index.html`` lists the parameters with standard errors, confidence intervals and the
identifiability verdict, the goodness of fit, the rig compensation and the log's metadata.
"""

from __future__ import annotations

import html
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..friction import FRICTION_LAWS, mu_array
from ..io import atomic_write
from ..io.figures import WIDTH, label_axes, legend_below, pyplot, save_figure
from ..io.rig_log import skipped_text
from ..spec import BearingSpec
from .cycles import MAX_FIT_SAMPLES, fit_selection
from .fit import FitResult
from .model import apparent_friction, param_label, predict, ring_fractions
from .record import Record

#: the figures of a report: file name -> what it shows (the CLI's "wrote" lines, index.html)
FIGURES = {
    "loops.png": "figure: measured and predicted force-displacement loops",
    "mu_v.png": "figure: friction coefficient against sliding speed, data and fitted laws",
    "residuals.png": "figure: force residuals against time",
    "per_cycle.png": "figure: friction per cycle",
}


def _ring(i: int) -> str:
    """Ring ``i`` (0-based, as the fit's parameter names) as the reader counts it (1 = centre)."""
    return f"ring {i + 1}"


def write_report(
    record: Record,
    spec: BearingSpec,
    out_dir: str | os.PathLike[str],
    *,
    log: Any = None,
    result: FitResult | None = None,
    smooth_s: float = 0.01,
    v_min: float = 2e-3,
    title: str | None = None,
    fuse: bool | None = None,
    max_samples: int = MAX_FIT_SAMPLES,
) -> Path:
    """Write the figures and ``index.html`` for ``record`` predicted with ``spec`` (the calibrated
    bearing; its ``calibration`` block, or ``result``, supplies the statistics). Returns the path
    of ``index.html``; the figures are :data:`FIGURES` beside it. A record longer than
    ``max_samples`` is predicted and drawn on the cycles the fit uses
    (:func:`.cycles.fit_selection`, the same rule); the per-cycle friction is every cycle's."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    selection = fit_selection(record, max_samples)
    rec = selection.prepared(record, smooth_s, fuse=fuse)
    full = record
    record = selection.take(record).projected()
    raw = None if log is None else (log.ux, log.Fx) if selection.index is None else (
        log.ux[selection.index], log.Fx[selection.index])
    pred = predict(spec, rec)
    law = "coulomb" if all(r.friction.law == "coulomb" for r in spec.rings) else "mokha"
    cal = dict(spec.meta.get("calibration") or {})
    if result is not None and not cal:
        cal = result.to_dict()
    cycles = cal.get("per_cycle")
    drift = cal.get("drift")
    if cycles is None:  # every cycle, also those of a long test left out of the drawing
        cycles, drift = selection.every_cycle_friction(full, rec, spec, law=law, v_min=v_min,
                                                       smooth_s=smooth_s, fuse=fuse)
    res_x = pred["Fx"] - rec.Fx
    peak = float(np.max(np.abs(rec.Fx))) or 1.0
    rmse = float(np.sqrt(np.mean(res_x**2 + (pred["Fy"] - rec.Fy) ** 2
                                 if rec.bidirectional else res_x**2)))
    files: dict[str, str] = {}

    # 1. loops
    fig, ax = plt.subplots(figsize=(WIDTH, 4.8))
    ax.plot(record.ux * 1e3, record.Fx / 1e3, color="0.55", lw=0.8,
            label="measured bearing force (rig effects removed)")
    ax.plot(rec.ux * 1e3, pred["Fx"] / 1e3, color="C3", lw=1.1, label="predicted (calibrated)")
    if raw is not None and not np.array_equal(raw[1], record.Fx):
        ax.plot(raw[0] * 1e3, raw[1] / 1e3, color="C0", lw=0.5, alpha=0.35,
                label="measured raw (with platen inertia and rig friction)")
    label_axes(ax, "displacement $u_x$ [mm]", "horizontal force $F_x$ [kN]",
            "Force-displacement loops: measured and predicted")
    legend_below(ax, ncol=2)
    files["loops"] = _save(fig, out, "loops.png")

    # 2. mu(v)
    speed = rec.speed()
    mu_app = apparent_friction(rec, spec, np.where(pred["N"] > 0, pred["N"], rec.W))
    r = np.hypot(rec.ux, rec.uy)
    a = ring_fractions(spec, r)
    dom = np.argmax(a, axis=0)
    m = (speed > v_min) & pred["sliding"].astype(bool)
    fig, ax = plt.subplots(figsize=(WIDTH, 5.0))
    vmax = max(float(np.max(speed)) * 1.05, 1e-3)
    vv = np.linspace(0.0, vmax, 400)
    for i, ring in enumerate(spec.rings):
        sel = m & (dom == i) & (a[i] > 0.9)
        if sel.any():
            step = max(1, int(sel.sum() // 4000))
            ax.plot(speed[sel][::step], mu_app[sel][::step], ".", ms=2, alpha=0.35,
                    color=f"C{i}", label=f"data, pad > 90 % on {_ring(i)}")
        ax.plot(vv, mu_array(ring.friction, vv), color=f"C{i}", lw=2,
                label=f"fitted, {_ring(i)}: " + _law_text(ring.friction.to_dict()))
    mixed = m & (np.max(a, axis=0) <= 0.9)
    if mixed.any():
        step = max(1, int(mixed.sum() // 3000))
        ax.plot(speed[mixed][::step], mu_app[mixed][::step], ".", ms=2, alpha=0.25, color="0.5",
                label="data, pad on several rings (area-weighted mix)")
    label_axes(ax, "sliding speed |v| [m/s]", "friction coefficient $\\mu$ [-]",
            "Friction against sliding speed: data and fitted laws"
            + (" (Mokha, seed Eq. 2.37)" if law == "mokha" else " (Coulomb)"))
    ax.set_xlim(0, vmax)
    lo = np.nanpercentile(mu_app[m], 1) if m.any() else 0.0
    hi = np.nanpercentile(mu_app[m], 99) if m.any() else 0.1
    ax.set_ylim(min(0.0, lo), max(hi * 1.15, 0.01))
    legend_below(ax, ncol=1, markerscale=4)
    files["mu_v"] = _save(fig, out, "mu_v.png")

    # 3. residuals
    fig, ax = plt.subplots(figsize=(WIDTH, 4.0))
    ax2 = ax.twinx()
    tg = _gapped(rec.t)  # the cycles of a selection are drawn apart
    ax2.plot(tg, _gapped(rec.t, rec.ux * 1e3), lw=0.8, color="0.65",
             label="displacement $u_x$ (right axis)")
    ax2.set_ylabel("displacement $u_x$ [mm]", color="0.4")
    ax.set_zorder(ax2.get_zorder() + 1)
    ax.patch.set_visible(False)  # the residuals are drawn over the displacement
    ax.plot(tg, _gapped(rec.t, res_x / 1e3), lw=0.5, color="C3",
            label="residual x: predicted - measured")
    if rec.bidirectional:
        ax.plot(tg, _gapped(rec.t, (pred["Fy"] - rec.Fy) / 1e3), lw=0.5, color="C2",
                label="residual y: predicted - measured")
    label_axes(ax, "time [s]", "force residual [kN]",
            f"Force residuals against time (RMSE {rmse / 1e3:.3g} kN = {rmse / peak:.2%} "
            "of the peak force)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, -0.18),
              ncol=len(h1) + len(h2), fontsize=8, frameon=False)
    files["residuals"] = _save(fig, out, "residuals.png")

    # 4. per-cycle friction
    fig, ax = plt.subplots(figsize=(WIDTH, 4.2))
    key = FRICTION_LAWS[law].mu_key
    if cycles:
        ks = [c["cycle"] for c in cycles]
        few = len(ks) <= 30  # else a long test's hundreds: small dots, no joining lines
        for i in range(spec.n_rings):
            vals = [c.get(key, [None] * spec.n_rings)[i] for c in cycles]
            if any(v is not None for v in vals):
                ax.plot(ks, [np.nan if v is None else v for v in vals], "o-" if few else ".",
                        ms=None if few else 3, color=f"C{i}",
                        label=f"{key}, {_ring(i)}: fitted to each cycle")
        effs = [np.nan if c.get("mu_eff") is None else c["mu_eff"] for c in cycles]
        ax.plot(ks, effs, "s--" if few else "s", ms=None if few else 2, color="k",
                label="mu_eff = EDC / (4 N D), whole bearing")
        if few:
            ax.set_xticks(ks)
    else:
        ax.text(0.5, 0.5, "no complete cycle found", ha="center", transform=ax.transAxes)
    label_axes(ax, "cycle", "friction coefficient [-]",
            "Friction per cycle (drift between the first and later cycles)")
    legend_below(ax, ncol=2)
    files["per_cycle"] = _save(fig, out, "per_cycle.png")

    page = _html(spec, cal, files, rmse, peak, cycles, drift, record, log, title,
                 selection.text())
    index = out / "index.html"
    with atomic_write(index) as fh:
        fh.write(page)
    with atomic_write(out / "calibrated.json") as fh:
        json.dump(spec.to_dict(), fh, indent=2, allow_nan=False)
        fh.write("\n")
    return index


def _gapped(t: np.ndarray, y: np.ndarray | None = None, gap_s: float = 1.0) -> np.ndarray:
    """``y`` (``t`` itself when None) with a NaN after each sample followed by a gap in ``t``
    longer than ``gap_s`` [s]: a line drawn through it breaks there."""
    v = t if y is None else y
    cut = np.flatnonzero(np.diff(t) > gap_s) + 1
    return np.insert(np.asarray(v, dtype=float), cut, np.nan) if cut.size else v


def _save(fig: Any, out: Path, name: str) -> str:
    """Write ``fig`` as ``out/name``; ``name`` (the page's link to it)."""
    save_figure(fig, out / name)
    return name


def _law_text(d: dict[str, Any]) -> str:
    if d.get("law") == "mokha":
        return f"mu_max {d['mu_max']:.4f}, ratio {d['mu_ratio']:.3f}, alpha {d['alpha']:.3g} s/m"
    if d.get("law") == "coulomb":
        return f"mu {d['mu']:.4f}"
    return json.dumps(d)


def _fmt(v: Any, spec: str = ".5g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return format(v, spec) if math.isfinite(v) else str(v)
    return html.escape(str(v))


def _html(spec: BearingSpec, cal: dict[str, Any], files: dict[str, str], rmse: float,
          peak: float, cycles: list[dict[str, Any]] | None, drift: dict[str, Any] | None,
          record: Record, log: Any, title: str | None, kept: str = "") -> str:
    e = html.escape
    name = spec.meta.get("name", "bearing")
    rows = []
    params = cal.get("params", {})
    for n, v in params.items():
        se = cal.get("stderr", {}).get(n)
        ci = cal.get("ci95", {}).get(n, [None, None])
        idv = cal.get("identifiability", {}).get(n, {})
        boot = cal.get("bootstrap") or {}
        bse = boot.get("se", {}).get(n)
        bci = boot.get("ci95", {}).get(n, [None, None])
        best = boot.get("estimate", {}).get(n)
        rows.append(f"<tr><td>{e(param_label(n))}</td><td>{_fmt(v)}</td><td>{_fmt(se, '.3g')}</td>"
                    f"<td>{_fmt(ci[0])} .. {_fmt(ci[1])}</td><td>{_fmt(best)}</td>"
                    f"<td>{_fmt(bse, '.3g')}</td><td>{_fmt(bci[0])} .. {_fmt(bci[1])}</td>"
                    f"<td>{e(idv.get('verdict', '-'))}</td>"
                    f"<td>{e(idv.get('reason', ''))}</td></tr>")
    ring_rows = "".join(
        f"<tr><td>{i + 1}</td><td>{_fmt(r.outer_radius)}</td>"
        f"<td>{e(_law_text(r.friction.to_dict()))}</td></tr>" for i, r in enumerate(spec.rings))
    cyc_rows = ""
    key = "mu_max" if any("mu_max" in c for c in (cycles or [])) else "mu"
    for c in cycles or []:
        mus = ", ".join(_fmt(v, ".4f") for v in c.get(key, []))
        cyc_rows += (f"<tr><td>{c['cycle']}</td><td>{_fmt(c.get('t_start'), '.2f')} .. "
                     f"{_fmt(c.get('t_end'), '.2f')}</td><td>{mus}</td>"
                     f"<td>{_fmt(c.get('mu_eff'), '.4f')}</td></tr>")
    comp = record.meta.get("compensation") or (cal.get("source") or {}).get("compensation") or {}
    if comp.get("compensated"):
        comp_txt = (f"rig effects removed (platen inertia and rig friction from the log's "
                    f"rig_effects): RMS {comp.get('rms_removed_N', 0) / 1e3:.3g} kN, peak "
                    f"{comp.get('peak_removed_N', 0) / 1e3:.3g} kN")
    else:
        comp_txt = f"no rig compensation ({e(str(comp.get('reason', 'not requested')))})"
    corr = cal.get("correlation", {})
    corr_html = ""
    if corr.get("names"):
        head = "".join(f"<th>{e(param_label(n))}</th>" for n in corr["names"])
        body = "".join(
            f"<tr><th>{e(param_label(n))}</th>"
            + "".join(f"<td>{_fmt(v, '+.3f')}</td>" for v in row) + "</tr>"
            for n, row in zip(corr["names"], corr["matrix"], strict=True))
        corr_html = f"<h2>Parameter correlations</h2><table><tr><th></th>{head}</tr>{body}</table>"
    meta_rows = ""
    if log is not None:
        for rec_name in ("vfs_rig_log", "protocol", "rig_effects", "summary"):
            md = log.metadata.get(rec_name)
            if md:
                items = ", ".join(f"{e(k)}={e(v)}" for k, v in md.items() if k != "json")
                meta_rows += f"<tr><td>{e(rec_name)}</td><td>{items}</td></tr>"
    imgs = "".join(f'<figure><img src="{e(f)}" alt="{e(k)}"><figcaption>'
                   f"{e(FIGURES.get(f, k).removeprefix('figure: '))}</figcaption></figure>"
                   for k, f in files.items())
    skipped = getattr(log, "skipped", None) or (cal.get("source") or {}).get("skipped_messages")
    skipped_html = (f'<p class="skipped"><b>Log messages not used:</b> '
                    f"{e(skipped_text(skipped))}</p>" if skipped else "")
    verdict = cal.get("verdict", "(no fit statistics: bearing used as given)")
    drift_txt = (drift or {}).get("text", "")
    t = title or f"Calibration report: {name}"
    n_log = log.n if log is not None else record.n
    span = (f"{log.t[-1] - log.t[0]:.2f} s" if log is not None and log.n
            else f"{record.t[-1] - record.t[0]:.2f} s")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(t)}</title>
<style>
body {{font-family: sans-serif; max-width: 1100px; margin: 1em auto; font-size: 14px}}
table {{border-collapse: collapse; margin: 0.5em 0}}
td, th {{border: 1px solid #ccc; padding: 2px 6px; text-align: left}}
figure {{display: inline-block; margin: 4px; width: 48%}} img {{width: 100%}}
.verdict {{background: #f4f4e8; padding: 6px; border-left: 4px solid #aa8}}
</style></head><body>
<h1>{e(t)}</h1>
<p>Log: {e(str(record.meta.get('log', (cal.get('source') or {}).get('log', '-'))))}
 &middot; {n_log} measurements, {span}
 &middot; law {e(str(cal.get('law', '-')))} ({e(str(cal.get('mode', '-')))})</p>
<p><b>Samples predicted and drawn:</b> {e(kept)} (the per-cycle friction: every cycle)</p>
{skipped_html}
<p class="verdict"><b>Identifiability:</b> {e(verdict)}</p>
<p><b>Fit:</b> RMSE {rmse / 1e3:.4g} kN, error over peak {rmse / peak:.3%}
 (fit statistics: {_fmt(cal.get('rmse_N'), '.4g')} N, nfev {_fmt(cal.get('nfev'))},
 {e(str(cal.get('message', '')))}) &middot; {e(comp_txt)}</p>
<p><b>Per-cycle friction:</b> {e(drift_txt or '-')}</p>
<h2>Fitted parameters</h2>
<table><tr><th>parameter</th><th>value (the fit)</th><th>std. error</th><th>95 % CI</th>
<th>bias-corrected (bootstrap)</th><th>bootstrap std. error</th>
<th>bootstrap 95 % CI (around the bias-corrected value)</th><th>verdict</th>
<th>reason</th></tr>{''.join(rows)}</table>
<h2>Calibrated rings</h2>
<table><tr><th>ring (1 = centre)</th><th>outer radius [m]</th><th>friction</th></tr>{ring_rows}
</table>
{corr_html}
<h2>Figures</h2>{imgs}
<h2>Per-cycle estimates</h2>
<table><tr><th>cycle</th><th>time [s]</th><th>{e(key)} per ring</th><th>mu_eff</th></tr>
{cyc_rows}</table>
<h2>Log metadata</h2><table>{meta_rows}</table>
</body></html>
"""
