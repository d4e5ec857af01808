"""Measured fault detection: a seeded Monte Carlo of the parity test per fault type and size.

For each layout (tetrahedron, dodecahedron), fault type, size and window length, ``runs``
runs each draw one still IMU at a random attitude (uniform), its readings through the error
model (:class:`~rrins_mj.sensors.model.SensorErrorModel`, white noise of the paper: 5 ug and
0.005 deg/h per sample at 100 Hz, the paper's biases) with one
:class:`~rrins_mj.sensors.faults.SensorFault` in a random sensor, accelerometers in even runs
and gyros in odd ones, and run :func:`~rrins_mj.estimation.fdi.detect.detect_faults` on them (its
10 s baseline, then ``pre_s`` of healthy data, then the fault to the end).

No MuJoCo: the parity residual ``V m`` cancels every motion common to the sensors, so the
readings of a still IMU at the run's attitude, made directly by the error model, are all the
test sees (a slew, a sway or vibration change only what the sensors read, which the parity
removes). The attitude matters only to the types that act on the reading itself (scale
jump, stuck, hard-over).

Sizes are in units of the noise standard deviation of the test window,
``sigma_win = sigma / sqrt(N)`` (sigma the faulty sensor's per-sample std, N the window's
samples): a step or intermittent step of ``k sigma_win``; a ramp reaching ``k sigma_win``
one window after its onset; a scale-factor jump whose effect at the run's attitude is
``k sigma_win`` (attitudes where the sensor reads less than 10 % of ``|f|`` or ``|omega_ie|`` are
drawn again); a noise burst's size is its std multiplier; stuck (at the last reading),
hard-over (20 g, 400 deg/s) and dropout (NaN, 0.5 s) have one size.

Measured per cell: the probability of detection (an alarm of the faulty kind in a window
ending after the onset), the probability of correct isolation (the sensor named at the
first alarm: by parity for the dodecahedron, by the dropout for a dropout; the tetrahedron
cannot isolate by parity, docs/method.md §7.4), the mean and 95th percentile of the time
from the onset to the first alarm after it, with Wilson intervals (95 %) for the
probabilities. The false-alarm rate per tested window is measured on ``runs`` fault-free
runs of ``fa_span_s`` per layout (both kinds) against the design value, with a
Clopper-Pearson interval, on the non-overlapping windows (every N-th window end): moving
windows overlap, so their alarms come in clusters and are not independent trials. (The
windows of one run still share the baseline mean, a correlation of ``N / (N + N_base)``,
0.09 for 1 s against 10 s.)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import scipy.stats
from scipy.spatial.transform import Rotation

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import DPH, UG
from rrins_mj.estimation.fdi.detect import detect_faults
from rrins_mj.io.files import PathArg
from rrins_mj.io.plotting import save_figure, subplots
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.faults import NoDataFault, StudyCase, fault_class, study_fault_types
from rrins_mj.sensors.model import SensorErrorModel

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["STUDY_TYPES", "fdi_study", "plot_study", "study_figure", "wilson_interval",
           "clopper_pearson_interval"]

#: Fault types of the study, in table order: the registered types that say how the study
#: makes one (rrins_mj.sensors.faults; a live view of the registry).
STUDY_TYPES = study_fault_types()
_SIZE_UNITS = {"sigma": "window sigma", "factor": "std multiplier", None: ""}


def _sized() -> list[str]:
    """The study types sized in window sigmas."""
    return [t for t in STUDY_TYPES if fault_class(t).study_size == "sigma"]
_ACCEL_NOISE_UG = 5.0
_GYRO_NOISE_DPH = 0.005


def wilson_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (NaN, NaN for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    ci = scipy.stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level,
                                                             method="wilson")
    return float(ci.low), float(ci.high)


def clopper_pearson_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of a binomial proportion k/n."""
    if n == 0:
        return math.nan, math.nan
    ci = scipy.stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level,
                                                             method="exact")
    return float(ci.low), float(ci.high)


def _errors(n, earth):
    ug = UG
    rng = np.random.default_rng(12345)         # fixed biases; removed by the baseline anyway
    return SensorErrors(accel_bias=rng.uniform(100, 400, n) * ug,
                        gyro_bias=rng.uniform(0.01, 0.04, n) * DPH,
                        accel_noise=_ACCEL_NOISE_UG * ug, gyro_noise=_GYRO_NOISE_DPH * DPH)


def _cells(types, sizes_sigma, noise_factors, windows_s):
    for ftype in types:
        if fault_class(ftype).study_size == "sigma":
            sizes = sizes_sigma
        elif fault_class(ftype).study_size == "factor":
            sizes = noise_factors
        else:
            sizes = (math.nan,)
        for k in sizes:
            for w in windows_s:
                yield ftype, k, w


#: Default span of a fault in the study, s (the longest window it can test).
FAULT_S = 15.0
#: Default sample rate of the study, Hz (its shortest window is one sample).
RATE_HZ = 100.0


def _once(values, what: str) -> None:
    """Refuse a value given twice (a cell would be run twice)."""
    seen = [v for i, v in enumerate(values) if v in values[:i]]
    if seen:
        raise ConfigurationError(f"{what} {seen[0]:g} is given twice; give each {what} once"
                                 if isinstance(seen[0], float) else
                                 f"{what} {seen[0]!r} is given twice; give each {what} once")


def _check_cells(types, windows_s, false_alarm, rate_hz, fault_s) -> None:
    """Refuse unknown or repeated types, repeated windows or windows outside one sample to
    the fault's span, and a bad false-alarm probability or rate (ConfigurationError)."""
    bad = [t for t in types if t not in STUDY_TYPES]
    if bad:
        raise ConfigurationError(f"types {bad} unknown; allowed: {', '.join(STUDY_TYPES)}")
    _once(types, "type")
    if not (0 < false_alarm < 1):
        raise ConfigurationError(f"false_alarm = {false_alarm} must be in (0, 1)")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigurationError(f"rate_hz = {rate_hz} must be a positive sample rate, Hz")
    for w in windows_s:
        if not (math.isfinite(w) and 0 < w <= fault_s) or round(w * rate_hz) < 1:
            raise ConfigurationError(f"window {w:g} s must hold at least one sample and fit "
                                     f"the fault: give [{1.0 / rate_hz:g}, {fault_s:g}] s "
                                     f"({rate_hz:g} Hz)")
    _once([float(w) for w in windows_s], "window")


def fdi_study(*, runs: int = 200, seed: int = 0, layouts=("tetrahedron", "dodecahedron"),
              types=None, sizes_sigma=(2.0, 4.0, 6.0, 8.0), noise_factors=(2.0, 4.0),
              windows_s=(0.5, 1.0, 2.0), false_alarm: float = 1e-3, rate_hz: float = RATE_HZ,
              baseline_s: float = 10.0, pre_s: float = 2.0, fault_s: float = FAULT_S,
              fa_span_s: float = 300.0, progress=None) -> dict:
    """Monte Carlo of detection and isolation per fault type and size (module docstring).

    Parameters
    ----------
    runs : int
        Runs per cell (layout, type, size, window), >= 1.
    seed : int
        Run r of cell c draws from ``SeedSequence(seed, spawn_key=(c, r))``: bit-identical
        for a seed, and a cell's runs do not depend on the other cells.
    layouts : sequence of str
    types : sequence of str, optional
        From :data:`STUDY_TYPES` (default all of them).
    sizes_sigma : sequence of float
        Sizes of step, ramp, intermittent and scale faults, in window sigmas.
    noise_factors : sequence of float
        Std multipliers of the noise bursts (>= 1).
    windows_s : sequence of float
        Window lengths, s.
    false_alarm : float
        Design false-alarm probability per window.
    rate_hz, baseline_s, pre_s, fault_s : float
        Sample rate; the detector's baseline; healthy data after it; the fault's span, s.
    fa_span_s : float
        Length of each of the ``runs`` fault-free runs per layout that measure the
        false-alarm rate, s (after the baseline).
    progress : callable, optional
        Called with the number of cells once and then once per finished cell
        (``progress(total)`` then ``progress()``), e.g. a tqdm update.

    Returns
    -------
    dict
        ``rows``: one dict per cell (layout, kind "accel+gyro", type, size, size_unit,
        window_s, runs, p_detect with its interval, p_isolate with its interval (None where
        the layout cannot isolate), ttd_mean_s, ttd_p95_s); ``false_alarm``: per layout and
        window, the measured per-window rate, its interval, the windows tested and the
        design value; ``settings``.
    """
    if not (isinstance(runs, (int, np.integer)) and 1 <= runs <= 1_000_000):
        raise ConfigurationError(f"runs={runs!r} must be an integer in 1..1000000")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ConfigurationError(f"seed={seed!r} must be an integer >= 0")
    types = tuple(STUDY_TYPES) if types is None else tuple(types)
    _check_cells(types, windows_s, false_alarm, rate_hz, fault_s)
    earth = Earth.paper()
    cells = list(_cells(types, sizes_sigma, noise_factors, windows_s))
    total = (len(cells) + 1) * len(layouts)
    if progress is not None:
        progress(total)
    dt = 1.0 / rate_hz
    t_on = baseline_s + pre_s
    n_samp = int(round((t_on + fault_s) * rate_hz))
    rows, fa = [], {}
    for lay_name in layouts:
        layout = get_layout(lay_name)
        n = layout.n
        errors = _errors(n, earth)
        sig = {"accel": float(errors.accel_noise[0]), "gyro": float(errors.gyro_noise[0])}
        for c, (ftype, size_k, w) in enumerate(cells):
            N = int(round(w * rate_hz))
            fcls = fault_class(ftype)
            no_data = issubclass(fcls, NoDataFault)
            det, iso = 0, 0
            ttd: list[float] = []
            for r in range(runs):
                rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(c, r)))
                kind = ("accel", "gyro")[r % 2]
                j = int(rng.integers(n))
                mu = size_k * sig[kind] / math.sqrt(N) if fcls.study_size == "sigma" else 0.0
                while True:   # a type may want another attitude (a scale jump: a reading)
                    C_bn = Rotation.random(random_state=rng).as_matrix()   # uniform
                    v_n = earth.f_n if kind == "accel" else earth.omega_ie_n
                    reading = float(layout.H[j] @ (C_bn.T @ v_n))
                    flt = fcls.study(StudyCase(kind, j, t_on, size_k, mu, N * dt, reading,
                                               float(np.linalg.norm(v_n)), earth.gravity))
                    if flt is not None:
                        break
                model = SensorErrorModel(errors.with_(faults=(flt,)), layout.H, rate_hz, rng)
                f_b = np.tile(C_bn.T @ earth.f_n, (n, 1))
                w_b = np.tile(C_bn.T @ earth.omega_ie_n, (n, 1))
                out = model.apply(f_b, w_b, n_samples=n_samp)
                rep = detect_faults(out.accel, out.gyro, layout=layout,
                                    noise=(errors.accel_noise, errors.gyro_noise),
                                    rate_hz=rate_hz, window_s=w, false_alarm=false_alarm,
                                    baseline_s=baseline_s)
                kr = getattr(rep, kind)
                if no_data:
                    hit = j in kr.dropout_sensors
                    t_al: float | None = kr.dropout_first_time[j] if hit else None
                    iso += int(hit and kr.dropout_sensors == (j,))
                else:
                    t_end = (kr.index + 1) * dt
                    with np.errstate(invalid="ignore"):
                        after = np.flatnonzero((kr.statistic > kr.threshold)
                                               & (t_end > t_on + 0.5 * dt))
                    hit = after.size > 0
                    t_al = float(t_end[after[0]]) if hit else None
                    first_ok = kr.first_alarm_time is not None and kr.first_alarm_time > t_on
                    iso += int(hit and first_ok and kr.isolated == j)
                if hit:
                    det += 1
                    assert t_al is not None    # a hit has its alarm time
                    ttd.append(t_al - t_on)
            isolable = no_data or kr.isolable    # the layout's parity geometry
            p_ci = wilson_interval(det, runs)
            i_ci = wilson_interval(iso, runs)
            ttd_s = np.asarray(ttd)
            rows.append({
                "layout": layout.name, "type": ftype,
                "size": None if math.isnan(size_k) else float(size_k),
                "size_unit": _SIZE_UNITS[fcls.study_size],
                "window_s": float(w), "runs": int(runs),
                "p_detect": det / runs, "p_detect_ci": list(p_ci),
                "p_isolate": iso / runs if isolable else None,
                "p_isolate_ci": list(i_ci) if isolable else None,
                "ttd_mean_s": float(ttd_s.mean()) if ttd_s.size else None,
                "ttd_p95_s": float(np.percentile(ttd_s, 95)) if ttd_s.size else None,
            })
            if progress is not None:
                progress()
        fa[layout.name] = _false_alarms(layout, errors, earth, runs, seed, windows_s,
                                        false_alarm, rate_hz, baseline_s, fa_span_s)
        if progress is not None:
            progress()
    settings = {"runs": int(runs), "seed": int(seed), "layouts": list(layouts),
                "types": list(types), "sizes_sigma": list(map(float, sizes_sigma)),
                "noise_factors": list(map(float, noise_factors)),
                "windows_s": list(map(float, windows_s)), "false_alarm": float(false_alarm),
                "rate_hz": float(rate_hz), "baseline_s": float(baseline_s),
                "pre_s": float(pre_s), "fault_s": float(fault_s),
                "fa_span_s": float(fa_span_s),
                "accel_noise_ug": _ACCEL_NOISE_UG, "gyro_noise_dph": _GYRO_NOISE_DPH}
    return {"rows": rows, "false_alarm": fa, "settings": settings}


def _false_alarms(layout, errors, earth, runs, seed, windows_s, false_alarm, rate_hz,
                  baseline_s, span_s) -> dict:
    """Per window length: alarms on non-overlapping windows of fault-free runs."""
    n = layout.n
    n_samp = int(round((baseline_s + span_s) * rate_hz))
    counts = {float(w): [0, 0] for w in windows_s}
    for r in range(runs):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**20, r)))
        C_bn = Rotation.random(random_state=rng).as_matrix()
        model = SensorErrorModel(errors, layout.H, rate_hz, rng)
        out = model.apply(np.tile(C_bn.T @ earth.f_n, (n, 1)),
                          np.tile(C_bn.T @ earth.omega_ie_n, (n, 1)), n_samples=n_samp)
        for w in windows_s:
            N = int(round(w * rate_hz))
            rep = detect_faults(out.accel, out.gyro, layout=layout,
                                noise=(errors.accel_noise, errors.gyro_noise), rate_hz=rate_hz,
                                window_s=w, false_alarm=false_alarm, baseline_s=baseline_s,
                                stride=N)
            for kr in (rep.accel, rep.gyro):
                # stride N from the first window end: the tested windows do not overlap
                T = kr.statistic[np.isfinite(kr.statistic)]
                counts[float(w)][0] += int(np.count_nonzero(T > kr.threshold))
                counts[float(w)][1] += int(T.size)
    rates = {}
    for w, (k, m) in counts.items():
        lo, hi = clopper_pearson_interval(k, m)
        rates[f"{w:g}"] = {"window_s": w, "windows": m, "alarms": k,
                         "rate": k / m if m else math.nan, "ci": [lo, hi],
                         "design": float(false_alarm)}
    return rates


_CSV_FIELDS = ("layout", "type", "size", "size_unit", "window_s", "runs", "p_detect",
               "p_detect_lo", "p_detect_hi", "p_isolate", "p_isolate_lo", "p_isolate_hi",
               "ttd_mean_s", "ttd_p95_s")


def study_csv(result: dict) -> str:
    """The table of :func:`fdi_study` as CSV text (empty fields where not applicable)."""
    def cell(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return ""
        return f"{v:.6g}" if isinstance(v, float) else str(v)

    lines = [",".join(_CSV_FIELDS)]
    for r in result["rows"]:
        d = dict(r)
        d["p_detect_lo"], d["p_detect_hi"] = r["p_detect_ci"]
        d["p_isolate_lo"], d["p_isolate_hi"] = r["p_isolate_ci"] or (None, None)
        lines.append(",".join(cell(d[k]) for k in _CSV_FIELDS))
    lines.append("")
    lines.append("layout,window_s,false_alarm_design,false_alarm_measured,lo,hi,windows")
    for lay, per in result["false_alarm"].items():
        for f in per.values():
            lines.append(",".join(cell(x) for x in (lay, f["window_s"], f["design"], f["rate"],
                                                    f["ci"][0], f["ci"][1], f["windows"])))
    return "\n".join(lines) + "\n"


#: Plot names of the fault types (the registered name where none is given).
_TYPE_LABELS = {"hardover": "hard-over", "intermittent": "intermittent step",
                "scale": "scale jump", "noise": "noise burst"}


def _type_label(ftype: str) -> str:
    return _TYPE_LABELS.get(ftype, ftype)


def _p_with_ci(rows, key: str):
    """(p, [p - lo, hi - p]) of ``key`` ("p_detect" or "p_isolate") over ``rows``."""
    p = np.array([r[key] for r in rows], dtype=float)
    lo = np.array([r[f"{key}_ci"][0] for r in rows], dtype=float)
    hi = np.array([r[f"{key}_ci"][1] for r in rows], dtype=float)
    return p, np.vstack([p - lo, hi - p])


def study_figure(result: dict) -> Figure:
    """The figure of :func:`plot_study` (a :class:`matplotlib.figure.Figure`).

    One row per layout, at the middle window length of the study. Left: P(detect) (solid,
    filled markers) and P(isolate) (dashed, open markers) against the size of the types
    sized in window sigmas, with Wilson 95 % intervals; middle: the same two probabilities
    as bars for the other types (noise bursts per std multiplier, stuck, hard-over, dropout;
    the mean time to detect written above each detection bar); right: the mean time to
    detect of the sized types, s. Every probability panel has the y-range 0..1; the
    time panels share theirs. A layout that cannot isolate by parity says so in its panels.
    """
    layouts = list(result["false_alarm"])
    settings = result["settings"]
    windows = settings["windows_s"]
    w = windows[len(windows) // 2]
    types = [t for t in STUDY_TYPES if t in settings["types"]]
    sized = [t for t in types if fault_class(t).study_size == "sigma"]
    other = [t for t in types if t not in sized]
    panels = (["sized"] if sized else []) + (["other"] if other else []) + (
        ["time"] if sized else [])
    width = {"sized": 1.0, "other": 1.0, "time": 0.8}
    fig, axes = subplots(len(layouts), len(panels), figsize=(5.0 * len(panels),
                                                             3.9 * len(layouts) + 0.6),
                         squeeze=False, layout="constrained",
                         gridspec_kw={"width_ratios": [width[k] for k in panels]})
    colors = {t: f"C{i}" for i, t in enumerate(types)}
    runs = settings["runs"]

    def cell_rows(lay, ftype):
        return [r for r in result["rows"] if r["layout"] == lay and r["type"] == ftype
                and r["window_s"] == w]

    p_axes, t_axes = [], []
    for row, lay in enumerate(layouts):
        lay_rows = [r for r in result["rows"] if r["layout"] == lay and r["window_s"] == w]
        isolates = any(r["p_isolate"] is not None and r["type"] in sized for r in lay_rows)
        for col, kind in enumerate(panels):
            ax = axes[row, col]
            if kind == "sized":
                p_axes.append(ax)
                for i, ftype in enumerate(sized):
                    rows = cell_rows(lay, ftype)
                    if not rows:
                        continue
                    x = np.array([r["size"] for r in rows]) + 0.08 * (i - (len(sized) - 1) / 2)
                    p, err = _p_with_ci(rows, "p_detect")
                    ax.errorbar(x, p, yerr=err, ls="-", color=colors[ftype], marker="o",
                                ms=4, capsize=2, lw=1.3, label=f"{_type_label(ftype)}")
                    if rows[0]["p_isolate"] is not None:
                        p, err = _p_with_ci(rows, "p_isolate")
                        ax.errorbar(x, p, yerr=err, ls="--", color=colors[ftype], marker="o",
                                    mfc="white", ms=4, capsize=2, lw=1.0)
                ax.set_xlabel("fault size (window σ)")
                ax.set_ylabel("probability")
                ax.set_title(f"{lay}: sized faults, {w:g} s window", fontsize=10)
                if not isolates:
                    ax.text(0.02, 0.98, "no isolation by parity on this layout: detection "
                            "only", transform=ax.transAxes, ha="left", va="top", fontsize=8,
                            color="0.3")
            elif kind == "other":
                p_axes.append(ax)
                names, det, iso, ttd = [], [], [], []
                for ftype in other:
                    for r in cell_rows(lay, ftype):
                        names.append(_type_label(ftype) if r["size"] is None else
                                     f"{_type_label(ftype)}\n×{r['size']:g}")
                        det.append(r)
                        iso.append(r if r["p_isolate"] is not None else None)
                        ttd.append(r["ttd_mean_s"])
                x = np.arange(len(names), dtype=float)
                if det:
                    p, err = _p_with_ci(det, "p_detect")
                    ax.bar(x - 0.2, p, 0.4, yerr=err, capsize=2, color="C0",
                           label="P(detect)")
                    for xi, t in zip(x, ttd, strict=True):
                        ax.text(xi, 1.03, "–" if t is None else f"{t:.2g} s", ha="center",
                                va="bottom", fontsize=8)
                    keep = [k for k, r in enumerate(iso) if r is not None]
                    if keep:
                        p, err = _p_with_ci([iso[k] for k in keep], "p_isolate")
                        ax.bar(x[keep] + 0.2, p, 0.4, yerr=err, capsize=2, color="white",
                               edgecolor="C0", hatch="///", label="P(isolate)")
                    for k, r in enumerate(iso):
                        if r is None:
                            ax.text(x[k] + 0.2, 0.02, "no isolation", rotation=90,
                                    ha="center", va="bottom", fontsize=7, color="0.3")
                ax.set_xticks(x, names, fontsize=8)
                ax.set_ylabel("solid: P(detect); hatched: P(isolate)")
                ax.set_title(f"{lay}: other faults, {w:g} s window; mean time to detect "
                             "on top", fontsize=10)
            else:
                t_axes.append(ax)
                for ftype in sized:
                    rows = cell_rows(lay, ftype)
                    t = np.array([np.nan if r["ttd_mean_s"] is None else r["ttd_mean_s"]
                                  for r in rows])
                    ax.plot([r["size"] for r in rows], t, ls="-", color=colors[ftype],
                            marker="o", ms=4, label=_type_label(ftype))
                ax.set_yscale("log")
                ax.set_xlabel("fault size (window σ)")
                ax.set_ylabel("mean time to detect (s)")
                ax.set_title(f"{lay}: time from onset to alarm", fontsize=10)
            ax.grid(alpha=0.3, which="both")
    for ax in p_axes:
        ax.set_ylim(0.0, 1.19)
        ax.set_yticks(np.linspace(0.0, 1.0, 6))
    if t_axes:
        vals = [y for ax in t_axes for line in ax.get_lines() for y in line.get_ydata()
                if np.isfinite(y) and y > 0]
        if vals:
            lo, hi = min(vals), max(vals)
            for ax in t_axes:
                ax.set_ylim(lo / 1.5, hi * 1.5)
    if sized:
        from matplotlib.lines import Line2D

        ax = axes[0, 0]
        h, lab = ax.get_legend_handles_labels()
        h += [Line2D([], [], color="0.3", ls="-", marker="o", ms=4),
              Line2D([], [], color="0.3", ls="--", marker="o", mfc="white", ms=4)]
        lab += ["P(detect)", "P(isolate)"]
        ax.legend(h, lab, fontsize=8, loc="lower right", ncol=2, framealpha=0.9)
    fig.suptitle(f"Parity fault detection, measured: {runs} runs per point, design false "
                 f"alarm {settings['false_alarm']:g} per window, Wilson 95 % intervals")
    return fig


def plot_study(result: dict, path: PathArg) -> Path:
    """Write :func:`study_figure` of ``result`` to ``path`` (PNG); returns the path."""
    return save_figure(study_figure(result), path)
