"""PNG figures of a finished campaign (:func:`write_plots`): bias-error histograms with the
CRLB, RMS error against the CRLB, alignment RMS per stop.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rrins_mj.core.frames import ENU_AXES
from rrins_mj.io.plotting import decade_label, save_figure, subplots
from rrins_mj.studies.campaign_result import CampaignResult

__all__ = [
    "write_plots",
]


def _figure_legend(fig, ax):
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 8), fontsize=8,
                   frameon=False)


#: (error key, bound key, title, plot unit, factor from the stored unit to the plot unit)
_PLOT_KINDS = (("accel_err_ug", "accel_std_ug", "accelerometer", "µg", 1.0),
               ("gyro_err_dph", "gyro_std_dph", "gyro", "10⁻³ °/h", 1e3))


def write_plots(result: CampaignResult, out: Path) -> list[Path]:
    """PNG figures of a campaign: bias-error histograms with the CRLB, RMS vs CRLB,
    alignment RMS. Returns the paths written."""
    out = Path(out)
    paths = []
    if result.methods():
        paths += [_plot_error_histograms(result, out), _plot_error_summary(result, out)]
    summ = result.summary
    stops = sorted({int(k.split(".")[2][4:]) for k in summ
                    if k.startswith("align.") and k.count(".") == 3})
    if stops:
        paths.append(_plot_alignment(result, out, stops))
    return paths


def _plot_error_histograms(result: CampaignResult, out: Path) -> Path:
    """Histograms of the bias errors per sensor, every method overlaid, the CRLB marked."""
    methods = result.methods()
    n = result.scenario.layout.n
    vals, summ = result.values, result.summary
    colors = {m: f"C{i}" for i, m in enumerate(methods)}
    n_runs = len(result.records)
    fig, axes = subplots(2, n, figsize=(3.2 * n, 6.4), squeeze=False)
    for row, (kind, skind, title, unit, fac) in enumerate(_PLOT_KINDS):
        for i in range(n):
            ax = axes[row, i]
            data = [None if vals.get(f"{m}.{kind}.{i + 1}") is None
                    else fac * vals[f"{m}.{kind}.{i + 1}"] for m in methods]
            finite = [d[np.isfinite(d)] for d in data if d is not None]
            allv = np.concatenate(finite) if finite else np.zeros(0)
            note = ""
            if allv.size:
                lo, hi = np.percentile(allv, [0.5, 99.5])
                crlb = fac * summ.get(f"crlb.{skind}.{i + 1}", {}).get("mean", 0.0)
                span = max(hi - lo, 4 * crlb, 1e-30)
                bins = np.linspace(min(lo, -2 * crlb) - 0.05 * span,
                                   max(hi, 2 * crlb) + 0.05 * span, 31)
                for m, d in zip(methods, data, strict=True):
                    if d is None:
                        continue
                    d = d[np.isfinite(d)]
                    ax.hist(np.clip(d, bins[0], bins[-1]), bins=bins, histtype="step",
                            lw=1.4, color=colors[m], label=m)
                for bname, style, blabel in (
                        ("crlb", "--", "±1σ CRLB"),
                        ("crlb_encoder", ":", "±1σ CRLB, encoders 1″"),
                        ("crlb_encoder_exact", "-.", "±1σ CRLB, exact encoders")):
                    c = summ.get(f"{bname}.{skind}.{i + 1}", {}).get("mean")
                    if c is not None and np.isfinite(c):
                        c = fac * c
                        for sgn in (-1, 1):
                            ax.axvline(sgn * c, color="k", ls=style, lw=1,
                                       label=blabel if sgn > 0 else None)
                if crlb > 0 and bins[-1] - bins[0] > 50 * crlb:
                    # the bound's lines merge at 0 at this scale: say its size
                    note = f"\n1σ CRLB {crlb:.3g} {unit}: the lines at 0"
            ax.set_title(f"{title} {i + 1}{note}", fontsize=10 if note else None)
            ax.set_xlabel(f"bias error ({unit})")
            ax.set_ylabel("runs")
            ax.grid(alpha=0.3)
    _figure_legend(fig, axes[0, 0])
    fig.suptitle(f"{result.scenario.name}: bias estimation errors, {n_runs} runs")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    p = out / "bias_error_hist.png"
    save_figure(fig, p, dpi=110)
    return p


def _show_band(ax, crlb) -> None:
    """A symlog y axis, linear within the smallest CRLB, where the errors would make the
    CRLB bands too thin to see (data beyond 20 times the largest bound); decade labels."""
    c = np.asarray(crlb, float)
    c = c[np.isfinite(c) & (c > 0)]
    lo, hi = ax.get_ylim()
    if c.size and max(abs(lo), abs(hi)) > 20 * c.max():
        from matplotlib.ticker import FuncFormatter, NullLocator, SymmetricalLogLocator

        lin = float(c.min())
        ax.set_yscale("symlog", linthresh=lin, linscale=0.6)
        ax.set_ylim(-2.0 * max(-lo, lin), 2.0 * max(hi, lin))
        ax.yaxis.set_major_locator(SymmetricalLogLocator(linthresh=lin, base=10))
        ax.yaxis.set_minor_locator(NullLocator())
        ax.yaxis.set_major_formatter(FuncFormatter(
            lambda v, _p: "0" if v == 0 else decade_label(v) if abs(v) >= lin else ""))
        ax.set_ylabel(ax.get_ylabel() + f"\nsymlog, linear within ±{lin:.2g}")


def _plot_error_summary(result: CampaignResult, out: Path) -> Path:
    """Mean ± std of the bias error per sensor and method over the CRLB band."""
    methods = result.methods()
    n = result.scenario.layout.n
    summ = result.summary
    colors = {m: f"C{i}" for i, m in enumerate(methods)}
    n_runs = len(result.records)
    fig, axes = subplots(1, 2, figsize=(11, 4.2), squeeze=False)
    x = np.arange(1, n + 1)
    width = 0.8 / max(len(methods), 1)
    for col, (kind, skind, title, unit, fac) in enumerate(_PLOT_KINDS):
        ax = axes[0, col]
        crlb = fac * np.array([summ.get(f"crlb.{skind}.{i}", {}).get("mean", np.nan)
                               for i in x])
        ax.bar(x, 2 * crlb, bottom=-crlb, width=0.9, color="0.85", label="±1σ CRLB")
        for j, m in enumerate(methods):
            mean = fac * np.array([summ.get(f"{m}.{kind}.{i}", {}).get("mean", np.nan)
                                   for i in x])
            std = fac * np.array([summ.get(f"{m}.{kind}.{i}", {}).get("std", np.nan)
                                  for i in x])
            ax.errorbar(x - 0.4 + width * (j + 0.5), mean, yerr=std, fmt="o", ms=4,
                        capsize=3, color=colors[m], label=f"{m} (mean ± std)")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(x, [str(i) for i in x])
        ax.set_xlabel(f"{title} (sensor number)")
        ax.set_ylabel(f"bias error ({unit})")
        _show_band(ax, crlb)
        ax.set_title(f"{title} bias error over {n_runs} runs")
        ax.grid(alpha=0.3, axis="y")
    _figure_legend(fig, axes[0, 0])
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    p = out / "bias_error_summary.png"
    save_figure(fig, p, dpi=110)
    return p


def _plot_alignment(result: CampaignResult, out: Path, stops) -> Path:
    """Alignment error RMS per stop, with and without compensation."""
    methods = result.methods()
    summ = result.summary
    colors = {m: f"C{i}" for i, m in enumerate(methods)}
    n_runs = len(result.records)
    comps = ["none"] + methods
    fig, axes = subplots(1, 3, figsize=(13, 4.2), squeeze=False)
    width = 0.8 / len(comps)
    for j, a in enumerate(ENU_AXES):
        ax = axes[0, j]
        for ci, c in enumerate(comps):
            rms = np.array([summ.get(f"align.{c}.stop{k}.{a}_arcsec", {}).get("rms",
                                                                              np.nan)
                            for k in stops])
            ax.bar(np.array(stops) - 0.4 + width * (ci + 0.5), rms, width=width,
                   color="0.5" if c == "none" else colors.get(c),
                   label="uncompensated" if c == "none" else f"compensated: {c}")
        ax.set_yscale("log")
        ax.set_xticks(stops, [str(k) for k in stops])
        ax.set_xlabel("stop")
        ax.set_ylabel(f"RMS φ_{a} (arcsec)")
        ax.set_title(f"alignment error φ_{a}")
        ax.grid(alpha=0.3, axis="y", which="both")
    _figure_legend(fig, axes[0, 0])
    fig.suptitle(f"{result.scenario.name}: alignment error RMS over {n_runs} runs")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    p = out / "alignment_rms.png"
    save_figure(fig, p, dpi=110)
    return p
