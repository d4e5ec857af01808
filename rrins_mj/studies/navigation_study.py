"""The navigation drift study: every calibration x every modulation x two error sets.

Horizontal position error (mean and 95th percentile over seeded runs) at 1 h and at the end,
for the calibrations of :data:`rrins_mj.studies.calibrations.CALIBRATIONS` and the modulations of
:data:`rrins_mj.motion.modulation.SCHEDULES`, with the scenario's sensor errors and with
scale factors and misalignments added (:data:`ERROR_SETS`); plus the Schuler picture of an
accelerometer bias started from the true attitude against an alignment from the same sensors
(:func:`schuler_study`).

:func:`navigation_study` runs it and returns a :class:`NavigationStudy`;
:func:`write_navigation_study` writes ``drift.json`` (every figure, the run counts),
``table.md`` (the results table) and ``drift.png`` / ``schuler.png``. The command line is
``scripts/study_navigation.py``.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.textfmt import duration
from rrins_mj.io.plotting import save_figure, subplots
from rrins_mj.io.scenario import Scenario
from rrins_mj.motion.modulation import schedule_names
from rrins_mj.studies.calibrations import CALIBRATIONS
from rrins_mj.studies.drift import default_every_s, drift_runs, summarise

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ERROR_SETS", "NavigationStudy", "drift_figure", "make_drift_figure",
           "navigation_study", "runs_figure", "schuler_study", "time_unit",
           "write_navigation_study"]

#: The sensor error sets of the study (of :data:`rrins_mj.studies.drift.ERROR_SETS`).
ERROR_SETS = ("scenario", "scale-misalignment")


@dataclass(frozen=True, eq=False)
class NavigationStudy:
    """The drift study's numbers.

    Attributes
    ----------
    scenario : Scenario
        The calibration scenario.
    duration_s : float
        Navigation time after the last stop, s.
    runs, seed : int
        Seeded runs per (error set, modulation); the root seed.
    modulations : tuple of str
        The modulation schedules run.
    nav_rate_hz : float or None
        IMU rate of the navigation phase (None: the scenario's).
    marks_s : list of float
        The times the table reports, s (1 h, capped at the duration, and the end).
    t_s : ndarray, shape (M,)
        Time of the error samples, s.
    summary : dict
        ``"<error set>/<modulation>/<calibration>"`` -> :func:`~rrins_mj.studies.drift.summarise`
        (a record per mark: ``t_s``, the mean and 95th percentile of the horizontal error, m).
    series : dict
        The same keys -> mean horizontal error over the runs, m, shape (M,).
    wall_s : float
        Wall time of the runs, s.
    calibrations : tuple of str
        The calibrations run (names of :data:`~rrins_mj.studies.calibrations.CALIBRATIONS`).
    error_sets : tuple of str
        The error sets run (of :data:`ERROR_SETS`).
    """

    scenario: Scenario
    duration_s: float
    runs: int
    seed: int
    modulations: tuple[str, ...]
    nav_rate_hz: float | None
    marks_s: list[float]
    t_s: np.ndarray
    summary: dict
    series: dict
    wall_s: float
    calibrations: tuple[str, ...] = ()
    error_sets: tuple[str, ...] = ERROR_SETS

    def __post_init__(self) -> None:
        if not self.calibrations:
            object.__setattr__(self, "calibrations", tuple(CALIBRATIONS))

    def _options(self) -> str:
        """The script options that select this study's calibrations and error sets."""
        out = ""
        if self.calibrations != tuple(CALIBRATIONS):
            out += " --calibrations " + " ".join(self.calibrations)
        if self.error_sets != ERROR_SETS:
            out += " --error-sets " + " ".join(self.error_sets)
        return out

    def table_md(self) -> str:
        """The results table (Markdown): mean / 95th percentile per modulation and calibration."""
        lines = [f"Horizontal position error, m: mean / 95th percentile over {self.runs} seeded "
                 f"runs (seed {self.seed}), scenario {self.scenario.name}, init truth, "
                 f"kinematic navigation path; measured by `scripts/study_navigation.py "
                 f"--duration-s {self.duration_s:g} --runs {self.runs}"
                 + (f" --nav-rate-hz {self.nav_rate_hz:g}" if self.nav_rate_hz else "")
                 + self._options() + f"` in {self.wall_s:.0f} s.", ""]
        cols = [duration(m) for m in self.marks_s]
        for es in self.error_sets:
            lines.append(f"errors: {es}")
            lines.append("")
            lines.append("| modulation | calibration | " + " | ".join(cols) + " |")
            lines.append("|---|---|" + "---|" * len(cols))
            for m in self.modulations:
                for c in self.calibrations:
                    s = self.summary[f"{es}/{m}/{c}"]
                    cells = [f"{v['mean_m']:.3g} / {v['p95_m']:.3g}" for v in s]
                    lines.append(f"| {m} | {c} | " + " | ".join(cells) + " |")
            lines.append("")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The content of ``drift.json`` (without the Schuler part)."""
        return {"scenario": self.scenario.name, "runs": self.runs, "seed": self.seed,
                "nav_rate_hz": self.nav_rate_hz or self.scenario.imu_rate_hz,
                "duration_s": self.duration_s, "wall_s": self.wall_s,
                "calibrations": list(self.calibrations), "error_sets": list(self.error_sets),
                "summary": self.summary}


def navigation_study(scenario: Scenario, *, duration_s: float = 3600.0, runs: int = 3,
                     seed: int = 0, modulations: Sequence[str] | None = None,
                     nav_rate_hz: float | None = None,
                     progress: bool = True, calibrations: Sequence[str] | None = None,
                     error_sets: Sequence[str] | None = None) -> NavigationStudy:
    """Run :func:`~rrins_mj.studies.drift.drift_runs` for every error set of :data:`ERROR_SETS`.

    Parameters
    ----------
    scenario : Scenario
        The calibration stops and sensor errors.
    duration_s : float
        Navigation time after the last stop, s.
    runs : int
        Seeded runs per (error set, modulation).
    seed : int
        Root seed of every run.
    modulations : sequence of str
        Names of :data:`rrins_mj.motion.modulation.SCHEDULES`; None: every schedule.
    nav_rate_hz : float or None
        IMU rate of the navigation phase, Hz (noise densities kept); None: the scenario's.
    progress : bool
        Progress bars (stderr).
    calibrations : sequence of str
        Names of :data:`~rrins_mj.studies.calibrations.CALIBRATIONS`; None: every one.
    error_sets : sequence of str
        Of :data:`ERROR_SETS`; None: both.
    """
    modulations = tuple(schedule_names() if modulations is None else modulations)
    cals = tuple(CALIBRATIONS) if calibrations is None else tuple(calibrations)
    sets = ERROR_SETS if error_sets is None else tuple(error_sets)
    for es in sets:
        if es not in ERROR_SETS:
            raise ConfigurationError(f"error set {es!r}; the study runs {', '.join(ERROR_SETS)}")
    marks = sorted({min(3600.0, duration_s), duration_s})
    table: dict = {}
    series: dict = {}
    t = np.zeros(0)
    t0 = time.perf_counter()
    for es in sets:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = drift_runs(scenario, duration_s=duration_s, modulations=modulations,
                             calibrations=cals, init="truth", runs=runs,
                             seed=seed, error_set=es, every_s=default_every_s(duration_s),
                             progress=progress,
                             nav_rate_hz=nav_rate_hz)
        t = res["t_s"]
        for k, d in res.items():
            if k == "t_s":
                continue
            table[f"{es}/{k}"] = summarise(d["pos_err_m"], t, marks)
            series[f"{es}/{k}"] = np.hypot(d["pos_err_m"][..., 0],
                                           d["pos_err_m"][..., 1]).mean(axis=0)
    return NavigationStudy(scenario=scenario, duration_s=duration_s, runs=runs, seed=seed,
                           modulations=tuple(modulations), nav_rate_hz=nav_rate_hz,
                           marks_s=marks, t_s=t, summary=table, series=series,
                           wall_s=time.perf_counter() - t0, calibrations=cals,
                           error_sets=sets)


def time_unit(duration_s: float) -> tuple[float, str]:
    """The unit of a time axis for a run of ``duration_s``: (seconds per unit, name).

    Seconds up to 2 min, minutes up to 3 h, hours beyond.
    """
    if duration_s <= 120.0:
        return 1.0, "s"
    if duration_s <= 3 * 3600.0:
        return 60.0, "min"
    return 3600.0, "h"


def runs_figure(t_s: np.ndarray, pos_err_m: np.ndarray, *, title: str = "") -> Figure:
    """Horizontal position error of every run against time, with their mean and RMS.

    Parameters
    ----------
    t_s : ndarray, shape (M,)
        Time since the last stop, s.
    pos_err_m : ndarray, shape (runs, M, 3)
        Position error, ENU, m.
    title : str
        The axes' title.

    Returns
    -------
    matplotlib.figure.Figure
        The runs as thin translucent lines (one legend entry), their mean (solid) and RMS
        (dashed) over the runs where there are several; time in s, min or h
        (:func:`time_unit`).
    """
    t = np.asarray(t_s, float)
    h = np.hypot(pos_err_m[..., 0], pos_err_m[..., 1])
    n = h.shape[0]
    scale, unit = time_unit(float(t[-1]))
    fig, ax = subplots(1, 1, figsize=(8, 4.5), layout="constrained")
    alpha = float(np.clip(2.0 / np.sqrt(n), 0.15, 0.8))
    for r in range(n):
        ax.plot(t / scale, h[r], lw=0.8, color="C0", alpha=alpha,
                label=(f"runs ({n})" if n > 1 else "run") if r == 0 else None)
    if n > 1:
        ax.plot(t / scale, h.mean(axis=0), lw=2.0, color="k", label="mean over the runs")
        ax.plot(t / scale, np.sqrt(np.mean(h**2, axis=0)), lw=1.5, ls="--", color="C3",
                label="RMS over the runs")
    ax.set_xlim(0, t[-1] / scale)
    ax.set_ylim(bottom=0)
    ax.set_xlabel(f"time since the last stop ({unit})")
    ax.set_ylabel("horizontal position error (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    return fig


def make_drift_figure(study: NavigationStudy) -> Figure:
    """The figure of ``drift.png``: mean horizontal error against time, calibrations none,
    joint and systematic (those the study ran), an axes per error set.

    Colour tells the modulation, the line style the calibration (a legend for each, outside
    the axes); the time axis is in minutes or hours (:func:`time_unit`); the log axis
    starts at the first sample after the start (the error is 0 there).
    """
    from matplotlib.lines import Line2D

    sets = study.error_sets
    fig, axs = subplots(1, len(sets), figsize=(6 * len(sets), 4.8), layout="constrained",
                        sharey=True)
    axes = np.atleast_1d(axs)
    t = study.t_s
    scale, unit = time_unit(float(t[-1]))
    later = t > 0
    styles = tuple((c, ls) for c, ls in (("none", ":"), ("joint", "-"), ("systematic", "--"))
                   if c in study.calibrations)
    for ax, es in zip(axes, sets, strict=True):
        for i, m in enumerate(study.modulations):
            for c, ls in styles:
                ax.semilogy(t[later] / scale, study.series[f"{es}/{m}/{c}"][later], ls,
                            color=f"C{i}", lw=1.2)
        ax.set_title(f"errors: {es} " + ("(one run)" if study.runs == 1 else
                                          f"(mean of {study.runs} runs)"))
        ax.set_xlabel(f"time since the last stop ({unit})")
        ax.set_xlim(0, t[-1] / scale)
        ax.grid(alpha=0.3, which="major")
    axes[0].set_ylabel("horizontal position error (m)")
    mods = [Line2D([], [], color=f"C{i}", lw=2) for i in range(len(study.modulations))]
    cals = [Line2D([], [], color="0.3", ls=ls, lw=1.5) for _, ls in styles]
    fig.legend(mods, list(study.modulations), title="modulation", loc="outside right upper",
               fontsize=8, title_fontsize=8)
    fig.legend(cals, [f"calibration {c}" for c, _ in styles], loc="outside right lower",
               fontsize=8)
    return fig


def drift_figure(study: NavigationStudy, path: str | Path) -> Path:
    """Write :func:`make_drift_figure` to ``path`` (PNG); returns the path."""
    return save_figure(make_drift_figure(study), Path(path))


def schuler_study(scenario: Scenario, path: str | Path, seed: int) -> dict:
    """Accelerometer biases only, no calibration, no modulation, 3 h: the true attitude
    against a static alignment from the same sensors; ``schuler.png`` written to ``path``.

    Returns
    -------
    dict
        ``{init: {"max_horizontal_m": float}}`` for the inits "truth" and "static", m.
    """
    res = {}
    fig, ax = subplots(1, 1, figsize=(8, 4.5), layout="constrained")
    for i, init in enumerate(("truth", "static")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = drift_runs(scenario, duration_s=3 * 3600.0, modulations=("none",),
                           calibrations=("none",), init=init, runs=1, seed=seed, every_s=30,
                           error_set="accel-only")
        pe = r["none/none"]["pos_err_m"][0]
        t = r["t_s"]
        ax.plot(t / 60, pe[:, 1], color=f"C{i}", label=f"north, init {init}")
        ax.plot(t / 60, pe[:, 0], "--", color=f"C{i}", label=f"east, init {init}")
        res[init] = {"max_horizontal_m": float(np.hypot(pe[:, 0], pe[:, 1]).max())}
    ax.set_xlabel("time since the last stop, min (Schuler period 84.4 min)")
    ax.set_ylabel("position error, m")
    ax.set_title("accelerometer biases: true initial attitude vs alignment from the same IMU")
    ax.legend()
    ax.grid(alpha=0.3)
    save_figure(fig, Path(path))
    return res


def write_navigation_study(study: NavigationStudy, out: str | Path, *,
                           schuler: bool = True) -> str:
    """Write ``table.md``, ``drift.png``, (``schuler.png``) and ``drift.json`` into ``out``.

    ``schuler`` also runs :func:`schuler_study` (its numbers go into ``drift.json``).
    Returns the table (Markdown), what the command prints.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    text = study.table_md()
    (out / "table.md").write_text(text)
    drift_figure(study, out / "drift.png")
    result = study.to_dict()
    if schuler:
        result["schuler"] = schuler_study(study.scenario, out / "schuler.png", study.seed)
    (out / "drift.json").write_text(json.dumps(result, indent=2))
    return text
