"""The reproduction's figures (PNG), drawn from its results and the logs of the tabulated run.

The figures are matplotlib Figure objects (no pyplot, the user's backend untouched).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.units import DPH
from rrins_mj.io.plotting import decade_label, save_figure, subplots
from rrins_mj.studies.reproduce_format import (
    AXES,
    AXIS_TITLES,
    method_color,
    method_label,
    result_methods,
)

__all__ = [
    "write_figures", "timeline_figure", "make_timeline_figure", "bias_figure",
    "alignment_figure", "improvement_figure",
]

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def write_figures(results: dict, out_dir, *, logs=None, align_log=None) -> list[str]:
    """Write the PNG figures; returns their paths.

    ``fig1_timeline_*.png``: joint angles and the 8 sensor outputs against time with the
    slew / settle / dwell phases shaded (one per group, one for the Tab. 4 schedule);
    ``fig2_bias_errors.png``: bias estimate minus truth with 1σ CRLB error bars, per method
    and group, beside the paper's Tab. 3; ``fig3_alignment.png``: ``|φ_E|``, ``|φ_N|``, ``|φ_U|``
    per position without and with each method's compensation (log scale).
    """
    out_dir = Path(out_dir)
    paths = []
    g_unit = results["meta"]["g_unit_mps2"]
    for g, log in (logs or {}).items():
        p = out_dir / f"fig1_timeline_group{g}.png"
        timeline_figure(log, p, title=f"Group {g}: two-stop schedule on the MuJoCo gimbal",
                        g_unit=g_unit)
        paths.append(str(p))
    if align_log is not None:
        p = out_dir / "fig1_timeline_tab4.png"
        timeline_figure(align_log, p, title="Tab. 4 alignment schedule (8 positions)",
                        g_unit=g_unit)
        paths.append(str(p))
    p = out_dir / "fig2_bias_errors.png"
    bias_figure(results, p)
    paths.append(str(p))
    if "alignment" in results:
        p = out_dir / "fig3_alignment.png"
        alignment_figure(results, p)
        paths.append(str(p))
        p = out_dir / "fig4_improvement.png"
        improvement_figure(results, p)
        paths.append(str(p))
    return paths


def _plain_log_axis(axis):
    """Decade labels (:func:`decade_label`) on a log or symlog axis and no minor ticks."""
    from matplotlib.ticker import FuncFormatter, NullLocator

    axis.set_major_formatter(FuncFormatter(decade_label))
    axis.set_minor_locator(NullLocator())


def _shade(ax, segments):
    colors = {0: ("tab:orange", "slew"), 1: ("gold", "settle"), 2: ("tab:green", "dwell")}
    for s in segments:
        c, _ = colors[s["label"]]
        ax.axvspan(s["t0"], s["t1"], color=c, alpha=0.12 if s["label"] == 2 else 0.3, lw=0)


def timeline_figure(log, path: Path, *, title: str = "",
                    g_unit: float = paper.GRAVITY_MPS2) -> Path:
    """Write :func:`make_timeline_figure` to ``path`` (PNG); returns the path."""
    save_figure(make_timeline_figure(log, title=title, g_unit=g_unit), path, dpi=110)
    return path


def make_timeline_figure(log, *, title: str = "",
                         g_unit: float = paper.GRAVITY_MPS2) -> Figure:
    """Joint angles (deg), gyro outputs (deg/h, symlog, decade labels 10ⁿ) and accelerometer
    outputs (g) against time, the slew / settle / dwell phases shaded."""
    from matplotlib.patches import Patch


    segs = log.segments()
    # every slew/settle sample, every 40th dwell sample: the dwell outputs are flat at this
    # scale (noise 5 µg, 5e-3 °/h) and 50k-point lines only cost time
    lab = np.asarray(log.label)
    keep = (lab != 2) | (np.arange(len(lab)) % 40 == 0)
    keep[-1] = True
    t = np.asarray(log.t)[keep]
    fig, axs = subplots(3, 1, figsize=(11, 8.5), sharex=True,
                            gridspec_kw={"height_ratios": [1, 1.2, 1.2]})
    enc = np.degrees(np.asarray(log.encoder)[keep])
    names = ("outer (−heading)", "middle (pitch)", "inner (roll)")
    for j in range(3):
        axs[0].plot(t, enc[:, j], lw=1.4, ls=("-", "--", "-.")[j], label=names[j])
    axs[0].set_ylabel("joint angle (deg)")
    gyro = np.asarray(log.gyro)[keep] / DPH
    acc = np.asarray(log.accel)[keep] / g_unit
    n = gyro.shape[1]
    styles = ("-", "--", "-.", ":")  # overlapping outputs (e.g. Group 3's acc3 = acc4) stay
    for i in range(n):                # visible
        ls = styles[i % len(styles)]
        axs[1].plot(t, gyro[:, i], lw=1.0, ls=ls, label=f"gyro {i + 1}")
        axs[2].plot(t, acc[:, i], lw=1.0, ls=ls, label=f"accel {i + 1}")
    axs[1].set_yscale("symlog", linthresh=20.0, linscale=1.5)
    _plain_log_axis(axs[1].yaxis)
    axs[1].set_ylabel("gyro output (°/h)\nsymlog, linear within ±20")
    axs[2].set_ylabel(f"accel output (g, g = {g_unit:g} m/s²)")
    axs[2].set_xlabel("time since start of the run (s)")
    for ax in axs:
        _shade(ax, segs)
        ax.grid(alpha=0.3)
    h, lab = axs[0].get_legend_handles_labels()
    phases = [Patch(color="tab:orange", alpha=0.3, label="slew"),
              Patch(color="gold", alpha=0.3, label="settle"),
              Patch(color="tab:green", alpha=0.12, label="dwell (data used)")]
    axs[0].legend(h + phases, lab + [p.get_label() for p in phases], loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axs[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axs[2].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    for s in segs:
        if s["label"] == 2:
            axs[0].text(0.5 * (s["t0"] + s["t1"]), 1.02, f"stop {s['stop'] + 1}",
                        transform=axs[0].get_xaxis_transform(), ha="center", fontsize=8)
    fig.suptitle(title + f" — {log.rate_hz:g} Hz", y=0.995)
    fig.subplots_adjust(left=0.11, right=0.80, top=0.93, bottom=0.07, hspace=0.12)
    return fig


def bias_figure(results: dict, path: Path) -> Path:
    """Estimate − truth per sensor, method and group with 1σ CRLB bars; paper's Tab. 3 too."""
    groups = list(results["groups"])
    ms = result_methods(results)
    fig, axs = subplots(2, len(groups), figsize=(4.2 * len(groups) + 1.5, 7.5),
                            squeeze=False)
    tab3 = results["paper"]["tab3"]
    width = 0.8 / (len(ms) + 1)
    for c, g in enumerate(groups):
        gr = results["groups"][g]
        for r, (kind, ka, unit) in enumerate((("accel", "accel_ug", "µg"),
                                              ("gyro", "gyro_dph", "°/h"))):
            ax = axs[r, c]
            truth = np.asarray(gr["truth"][ka])
            x = np.arange(1, len(truth) + 1)
            if g in tab3:
                ax.plot(x - 0.4 + width / 2, np.asarray(tab3[g][ka]) - truth, "kX", ms=8,
                        label="paper's published Tab. 3")
            nf = gr["noise_free"].get("paper", {})
            if "accel_error_ug" in nf:
                e_nf = np.asarray(nf["accel_error_ug" if kind == "accel"
                                     else "gyro_error_dph"])
                ax.plot(x - 0.4 + width * 1.5, e_nf, "D", mfc="none", mec="tab:red", ms=9,
                        mew=1.5, label="paper method, noise off")
            for k, m in enumerate(ms):
                rec = gr["methods"].get(m, {})
                if "accel_error_ug" not in rec:
                    continue
                err = np.asarray(rec["accel_error_ug" if kind == "accel"
                                     else "gyro_error_dph"])
                crlb = gr.get("crlb_1sigma_encoder" if m == "encoder" else "crlb_1sigma")
                yerr = None if not crlb else np.asarray(crlb[ka])
                ax.errorbar(x - 0.4 + width * (k + 1.5), err, yerr=yerr, fmt="o", ms=5,
                            capsize=3, color=method_color(m), label=method_label(m))
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xticks(x)
            ax.set_xticklabels([f"{'acc' if kind == 'accel' else 'gyro'}{i}" for i in x])
            ax.set_ylabel(f"estimate − truth ({unit})")
            ax.set_title(f"Group {g}: {'accelerometers' if kind == 'accel' else 'gyros'}",
                         fontsize=10)
            ax.grid(alpha=0.3)
    axs[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle("Bias estimation error per method and group (one noise draw; error bars: "
                 "1σ CRLB, encoder-aided: CRLB with encoders; 0 = truth)")
    w_in = fig.get_figwidth()     # fixed margins in inches: a tight layout costs a draw
    fig.subplots_adjust(left=0.95 / w_in, right=1 - 2.3 / w_in, top=0.90, bottom=0.07,
                        wspace=0.32, hspace=0.3)
    save_figure(fig, path, dpi=110)
    return path


def alignment_figure(results: dict, path: Path) -> Path:
    """``|φ_E|``, ``|φ_N|``, ``|φ_U|`` per position, uncompensated and per method; rows = groups."""
    al = results["alignment"]
    groups = list(al["compensated"])
    unc = np.abs(np.asarray(al["uncompensated"]["phi_arcsec"]))
    P = unc.shape[0]
    x = np.arange(1, P + 1)
    fig, axs = subplots(len(groups), 3, figsize=(15, 3.2 * len(groups) + 1.0),
                            squeeze=False, sharex=True, sharey="col")
    for r, g in enumerate(groups):
        comp = al["compensated"][g]
        ms = list(comp)
        width = 0.8 / (len(ms) + 1)
        for c in range(3):
            ax = axs[r, c]
            ax.bar(x - 0.4 + width / 2, unc[:, c], width, color=method_color("none"),
                   label="no compensation")
            for k, m in enumerate(ms):
                v = np.abs(np.asarray(comp[m]["phi_arcsec"]))[:, c]
                ax.bar(x - 0.4 + width * (k + 1.5), np.maximum(v, 1e-4), width,
                       color=method_color(m), label=method_label(m))
            ax.set_yscale("log")
            _plain_log_axis(ax.yaxis)
            ax.set_ylabel(f"|φ_{AXES[c]}| (arcsec)")
            ax.set_title(f"{AXIS_TITLES[c]} — compensation from Group {g}", fontsize=10)
            ax.grid(alpha=0.35, axis="y", which="major")
            ax.set_xticks(x)
            lev = set(al["level_positions"])
            ax.set_xticklabels([f"{i}{'*' if i in lev else ''}" for i in x])
    for ax in axs[-1]:
        ax.set_xlabel("Tab. 4 position (* = level)")
    axs[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle("Alignment error at the Tab. 4 positions without and with bias compensation "
                 "(all 4 sensors fused; one noise draw)")
    fig.subplots_adjust(left=0.06, right=0.875, top=0.93, bottom=0.06, wspace=0.22, hspace=0.3)
    save_figure(fig, path, dpi=100)
    return path


def improvement_figure(results: dict, path: Path) -> Path:
    """Improvement factor ``|phi_unc| / |phi_comp|`` per position, method and group (log), with
    the paper's 10x and the 100x lines; the paper's own Tab. 3 estimates as black ticks."""
    al = results["alignment"]
    groups = list(al["compensated"])
    fig, axs = subplots(1, len(groups), figsize=(5.0 * len(groups) + 1.5, 4.2),
                            squeeze=False, sharey=True)
    lev = set(al["level_positions"])
    for c, g in enumerate(groups):
        ax = axs[0, c]
        comp = al["compensated"][g]
        ms = list(comp)
        P = len(al["positions_deg"])
        x = np.arange(1, P + 1)
        width = 0.8 / len(ms)
        for k, m in enumerate(ms):
            ax.bar(x - 0.4 + width * (k + 0.5), comp[m]["factor_total"], width,
                   color=method_color(m), label=method_label(m))
        t3 = al.get("tab3_compensated", {}).get(g)
        if t3:
            ax.plot(x, t3["factor_total"], "k_", ms=22, mew=2.5,
                    label="paper's published Tab. 3 values")
        ax.axhline(10, color="k", ls="--", lw=1)
        ax.axhline(100, color="0.5", ls=":", lw=1)
        ax.set_yscale("log")
        _plain_log_axis(ax.yaxis)
        ax.set_xticks(x)
        ax.set_xticklabels([f"{i}{'*' if i in lev else ''}" for i in x])
        ax.set_xlabel("Tab. 4 position (* = level)")
        ax.set_title(f"compensation from Group {g}'s estimates", fontsize=10)
        ax.grid(alpha=0.3, axis="y", which="major")
    axs[0, 0].set_ylabel("improvement |φ_unc| / |φ_comp| (×)")
    axs[0, -1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.suptitle("Alignment improvement factor per Tab. 4 position (dashed: the paper's 10×; "
                 "dotted: 100×; all 4 sensors, one noise draw)")
    w_in = fig.get_figwidth()
    fig.subplots_adjust(left=0.9 / w_in, right=1 - 2.6 / w_in, top=0.83, bottom=0.14,
                        wspace=0.06)
    save_figure(fig, path, dpi=100)
    return path
