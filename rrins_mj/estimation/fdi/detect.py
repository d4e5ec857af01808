"""Detection of a step fault by the parity test: :func:`detect_faults` and its reports.

The tests ("glr", "chi2"), their thresholds and detection probabilities are in
:mod:`rrins_mj.estimation.fdi.parity`; for n >= 5 the GLR direction test also isolates the
sensor. For n = 4 isolate with :mod:`rrins_mj.estimation.fdi.isolate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.tables import html_table
from rrins_mj.core.units import DPH, UG
from rrins_mj.estimation.fdi.parity import (
    _KINDS,
    _ambiguity,
    _bias_pair,
    _check_method,
    _check_pfa,
    _get_layout,
    _require_redundant,
    _sigma_vec,
    parity_directions,
    parity_threshold,
)
from rrins_mj.estimation.nav.strapdown import body_increments
from rrins_mj.io.log import DWELL

__all__ = ["DEFAULT_BASELINE_S", "DEFAULT_FALSE_ALARM", "DEFAULT_WINDOW_S", "FaultReport",
           "KindReport", "detect_faults"]


@dataclass(frozen=True, eq=False)
class KindReport:
    """Parity test of one kind of sensor (accelerometers or gyros).

    Attributes
    ----------
    kind : str
        ``"accel"`` or ``"gyro"``.
    detected : bool
        The statistic exceeded the threshold at least once.
    first_alarm_index : int or None
        Sample index (0-based, end of the window) of the first alarm.
    first_alarm_time : float or None
        Its time, s.
    statistic : ndarray, shape (M,)
        Test statistic at each evaluated window end (NaN where the window was not fully
        valid).
    index : ndarray, shape (M,)
        Sample index of each window end.
    threshold : float
    isolated : int or None
        Isolated sensor (0-based) by the GLT direction test, or None (not detected, or the
        layout cannot isolate by parity: d = 1 or parallel columns of V).
    isolable : bool
        The layout can isolate a single fault by parity.
    size : float or None
        Estimated fault size of the isolated sensor, SI (at the window of largest statistic
        within one window length after the first alarm).
    size_by_sensor : ndarray, shape (n,) or None
        Size estimate under each single-sensor hypothesis at that window (for the
        tetrahedron all equal: parity sizes the fault without isolating it).
    scores : ndarray, shape (n,) or None
        ``T_j`` of each sensor hypothesis at that window.
    peak_index : int or None
        The window end used for isolation and size.
    dropouts : int
        Samples with a non-finite output of this kind (NaN, inf): they are not tested, nor
        is any window that contains one; the rest is.
    dropout_by_sensor : ndarray of int, shape (n,) or None
        Non-finite samples of each sensor. A sensor that delivers no data is a fault in
        itself and needs no test to isolate: its column says which it is.
    dropout_first_time : tuple of (float or None)
        Time (end of the sample, s) of each sensor's first non-finite sample, None for none.
    """
    kind: str
    detected: bool
    first_alarm_index: int | None
    first_alarm_time: float | None
    statistic: np.ndarray = field(repr=False)
    index: np.ndarray = field(repr=False)
    threshold: float = 0.0
    isolated: int | None = None
    isolable: bool = False
    size: float | None = None
    size_by_sensor: np.ndarray | None = field(default=None, repr=False)
    scores: np.ndarray | None = field(default=None, repr=False)
    peak_index: int | None = None
    dropouts: int = 0
    dropout_by_sensor: np.ndarray | None = field(default=None, repr=False)
    dropout_first_time: tuple = ()

    @property
    def dropout_sensors(self) -> tuple:
        """Sensors (0-based) with at least one non-finite sample: faulty by dropout."""
        if self.dropout_by_sensor is None:
            return ()
        return tuple(int(j) for j in np.flatnonzero(self.dropout_by_sensor))

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ConfigurationError(f"KindReport.kind={self.kind!r}; allowed: {_KINDS}")

    def to_dict(self, include_series: bool = False) -> dict:
        out = {
            "kind": self.kind, "detected": bool(self.detected),
            "first_alarm_index": self.first_alarm_index,
            "first_alarm_time_s": self.first_alarm_time, "threshold": float(self.threshold),
            "isolated_sensor": self.isolated,
            "isolated_sensor_report": None if self.isolated is None else self.isolated + 1,
            "isolable": bool(self.isolable),
            "size_si": self.size, "peak_index": self.peak_index,
            "max_statistic": (float(np.nanmax(self.statistic))
                              if np.any(np.isfinite(self.statistic)) else None),
            "dropouts": int(self.dropouts),
            "dropout_sensors": [j + 1 for j in self.dropout_sensors],
            "dropout_first_time_s": [self.dropout_first_time[j] for j in self.dropout_sensors],
        }
        if self.size_by_sensor is not None:
            out["size_by_sensor_si"] = self.size_by_sensor.tolist()
            out["scores"] = None if self.scores is None else self.scores.tolist()
        if include_series:
            out["statistic"] = [float(x) if np.isfinite(x) else None
                                for x in self.statistic.tolist()]
            out["index"] = self.index.tolist()
        return out


@dataclass(frozen=True, eq=False)
class FaultReport:
    """Result of :func:`detect_faults` for both kinds.

    Attributes
    ----------
    accel, gyro : KindReport
    method : str
        ``"glr"`` or ``"chi2"``.
    false_alarm : float
        Design false-alarm probability per test (per evaluated window).
    window : int
        Window length, samples.
    rate_hz : float
    layout_name : str
    """
    accel: KindReport
    gyro: KindReport
    method: str
    false_alarm: float
    window: int
    rate_hz: float
    layout_name: str = ""

    def __post_init__(self):
        _check_method(self.method)

    @property
    def detected(self) -> dict:
        """{"accel": bool, "gyro": bool}."""
        return {"accel": self.accel.detected, "gyro": self.gyro.detected}

    @property
    def any_detected(self) -> bool:
        return bool(self.accel.detected or self.gyro.detected)

    @property
    def isolated(self) -> dict:
        """{"accel": sensor or None, "gyro": sensor or None} (0-based)."""
        return {"accel": self.accel.isolated, "gyro": self.gyro.isolated}

    @property
    def first_alarm_time(self) -> dict:
        return {"accel": self.accel.first_alarm_time, "gyro": self.gyro.first_alarm_time}

    @property
    def threshold(self) -> float:
        return self.accel.threshold

    def to_dict(self, include_series: bool = False) -> dict:
        return {"method": self.method, "false_alarm": self.false_alarm,
                "window_samples": int(self.window), "window_s": self.window / self.rate_hz,
                "rate_hz": self.rate_hz, "layout": self.layout_name,
                "accel": self.accel.to_dict(include_series),
                "gyro": self.gyro.to_dict(include_series)}

    def _repr_html_(self) -> str:
        rows = []
        found = []
        for r, unit, scale in ((self.accel, "µg", UG), (self.gyro, "°/h", DPH)):
            who = ("–" if not r.detected else "not isolable" if r.isolated is None
                   else str(r.isolated + 1))
            peak = (f"{np.nanmax(r.statistic):.4g}" if np.any(np.isfinite(r.statistic))
                    else "–")
            size = "–" if r.size is None else f"{r.size / scale:+.4g} {unit}"
            alarm = "–" if r.first_alarm_time is None else f"{r.first_alarm_time:.3f}"
            dropped = ", ".join(str(j + 1) for j in r.dropout_sensors) or "none"
            rows.append((r.kind, "yes" if r.detected else "no", alarm, who, size,
                         f"{peak} / {r.threshold:.4g}", dropped))
            if r.detected:
                found.append(r.kind + ("" if r.isolated is None else f" sensor {r.isolated + 1}"))
        verdict = ("fault detected: " + ", ".join(found)) if found else "no fault detected"
        return html_table(
            ("kind", "detected", "first alarm, s", "sensor", "size", "peak / threshold",
             "no data"), rows,
            caption=(f"Fault detection ({self.method}, false alarm {self.false_alarm:g} per "
                     f"{self.window / self.rate_hz:g} s window): {verdict}"))


def _detect_one(m, kind, layout, sigma, bias, N, rate_hz, method, h, valid, n_base, stride,
                t0):
    Ns, n = m.shape
    U = parity_directions(layout, sigma)                       # (d, n) = L^-1 V
    d = U.shape[0]
    # channel-major (d, Ns): the reductions below run along contiguous rows
    z = np.einsum("dj,kj->dk", U, m) - (U @ bias)[:, None]     # whitened parity
    ok = None if valid is None else valid.copy()
    kappa = 1.0 / N
    if n_base:
        good = np.flatnonzero(ok) if ok is not None else np.arange(Ns)
        base = good[:n_base]
        if base.size < n_base:
            raise ConfigurationError(f"baseline_s asks for {n_base} valid samples; the data "
                                     f"have {base.size}")
        z -= z[:, base].mean(axis=1, keepdims=True)
        if ok is None:
            ok = np.ones(Ns, bool)
        ok[:base[-1] + 1] = False                             # test only after the baseline
        kappa += 1.0 / n_base
    if ok is not None:
        z[:, ~ok] = 0.0
    ends = np.arange(N - 1, Ns, stride)
    if N == 1:
        zbar = z[:, ends]
    else:
        Z = np.zeros((d, Ns + 1))
        np.cumsum(z, axis=1, out=Z[:, 1:])
        zbar = (Z[:, ends + 1] - Z[:, ends + 1 - N]) * (1.0 / N)   # (d, M)
    c2 = np.sum(U * U, axis=0)                                 # |u_j|^2, (n,)
    if method == "chi2" or d == 1:   # d = 1: every T_j equals |y|^2
        T = np.einsum("dm,dm->m", zbar, zbar) / kappa
    else:
        proj = U.T @ zbar                                      # (n, M)
        T = np.max(proj * proj * (1.0 / c2)[:, None], axis=0) / kappa
    if ok is not None:
        C = np.concatenate([[0], np.cumsum(ok)])
        T[(C[ends + 1] - C[ends + 1 - N]) != N] = np.nan
    amb = _ambiguity(U)
    isolable = bool(d >= 2 and not np.any(amb & ~np.eye(n, dtype=bool)))
    with np.errstate(invalid="ignore"):
        alarms = np.flatnonzero(T > h)
    if alarms.size == 0:
        return KindReport(kind, False, None, None, T, ends, h, None, isolable)
    a = int(alarms[0])
    span = max(1, N // stride)
    seg = T[a:a + span]
    pk = a + int(np.nanargmax(seg))
    proj_pk = U.T @ zbar[:, pk]                                # (n,)
    scores = proj_pk**2 / c2 / kappa
    sizes = proj_pk / c2
    j = int(np.argmax(scores))
    iso = None
    if isolable or (d >= 2 and np.count_nonzero(amb[j]) == 1):
        iso = j
    return KindReport(kind, True, int(ends[a]), float(t0 + (ends[a] + 1) / rate_hz), T, ends,
                      h, iso, isolable, None if iso is None else float(sizes[iso]), sizes,
                      scores, int(ends[pk]))


#: Defaults of :func:`detect_faults` (and of ``rrins-mj detect``).
DEFAULT_WINDOW_S = 1.0
#: Default false-alarm probability per test window.
DEFAULT_FALSE_ALARM = 1e-6
#: Default length of the fault-free baseline at the start of the log, s.
DEFAULT_BASELINE_S = 10.0


def detect_faults(accel, gyro=None, *, layout=None, noise=None, rate_hz=None,
                  window_s=DEFAULT_WINDOW_S, false_alarm=DEFAULT_FALSE_ALARM, bias=None,
                  method="glr", baseline_s=None, mask=None, stride=1,
                  t0=0.0, sites_b=None) -> FaultReport:
    """Detect (and for n >= 5 isolate) a step fault in one sensor of each kind by parity.

    The defaults are those of ``rrins-mj detect``: on a log of a healthy IMU they give no
    alarm (1 s windows, false-alarm probability 1e-6 per window, the parity offset of the
    uncompensated biases removed with the first 10 s of dwell data, slews masked out).

    Parameters
    ----------
    accel : ndarray, shape (N, n), or ImuLog
        Accelerometer outputs, m/s^2 (or a log: then ``gyro`` is None, the layout comes from
        its axes, the rate from the log and ``mask`` defaults to its dwell samples).
    gyro : ndarray, shape (N, n)
        Gyro outputs, rad/s.
    layout : SensorLayout, name, (n, 3) array or None (tetrahedron)
    noise : (sigma_f, sigma_w), optional
        Per-sample white-noise std (m/s^2, rad/s), each a scalar or (n,). Required for
        arrays; for a log the default is :meth:`rrins_mj.io.log.ImuLog.white_noise` (the
        simulated noise in its metadata, else measured on its dwells).
    rate_hz : float
        Sample rate (required for arrays).
    window_s : float or None
        Moving-window length, s (default 1 s; None: one sample, a per-sample test).
    false_alarm : float
        Design false-alarm probability per test (per evaluated window; consecutive moving
        windows are correlated).
    bias : BiasEstimate or (accel (n,), gyro (n,)), optional
        Biases to subtract before the parity test. The parity part ``V b`` of uncompensated
        biases is a constant offset that the test would flag; give the calibration or
        ``baseline_s``.
    method : {"glr", "chi2"}
        See the module docstring; isolation needs "glr"'s direction test (with "chi2" the
        scores are still reported from the same window).
    baseline_s : float, optional
        Subtract the mean whitened parity over the first ``baseline_s`` seconds of valid data
        (assumed fault-free; its variance enters the threshold scaling); the windows tested
        start after it. Default: 10 s when no ``bias`` is given (without a bias the parity
        offset of the biases themselves would be flagged), none when it is; 0 = none.
    mask : ndarray of bool, shape (N,), optional
        Samples that may be used (e.g. stationary dwells); windows with a masked sample are
        not tested (statistic NaN).
    stride : int
        Evaluate every ``stride``-th window end (1: every sample).
    t0 : float
        Time of the start of the first sample, s (alarm times are sample-end times).
    sites_b : ndarray, shape (n, 3), optional
        Accelerometer sites from the IMU's reference point, body frame, m. When given, each
        accelerometer is first compensated for its lever arm (``alpha x r_i + omega x
        (omega x r_i)``, from the gyros' fused rate:
        :func:`~rrins_mj.estimation.nav.strapdown.body_increments`), which the parity does not
        cancel: different sites read different specific forces when the IMU turns or
        sways. For a log: default its sites when it is on a moving base, else none (on a
        still base the dwells have no lever-arm term).

    Returns
    -------
    FaultReport
    """
    pfa = _check_pfa(false_alarm)
    _check_method(method)
    if hasattr(accel, "accel") and hasattr(accel, "gyro") and hasattr(accel, "label"):
        log = accel
        if gyro is not None:
            raise ConfigurationError("detect_faults: give an ImuLog or (accel, gyro) arrays")
        accel, gyro = log.accel, log.gyro
        if layout is None and log.axes is not None:
            layout = log.axes
        if rate_hz is None:
            rate_hz = log.rate_hz
        if mask is None:
            mask = np.asarray(log.label) == DWELL
        t0 = float(log.t[0] - 1.0 / rate_hz)
        if noise is None:
            noise, _ = log.white_noise()
        if sites_b is None and getattr(log, "moving_base", False) \
                and log.meta.get("sites_m") is not None:
            sites_b = log.meta["sites_m"]
    if noise is None:
        raise ConfigurationError("detect_faults: noise=(sigma_f, sigma_w) is required with "
                                 "arrays: the per-sample white-noise std, m/s^2 and rad/s")
    if baseline_s is None:
        baseline_s = DEFAULT_BASELINE_S if bias is None else 0.0
    if gyro is None:
        raise ConfigurationError("detect_faults: gyro (N, n) rad/s is missing")
    layout = _get_layout(layout)
    _require_redundant(layout, "detect_faults")
    n = layout.n
    accel = np.asarray(accel, dtype=float)
    gyro = np.asarray(gyro, dtype=float)
    if accel.ndim != 2 or accel.shape != gyro.shape or accel.shape[1] != n:
        raise ConfigurationError(f"accel {accel.shape} and gyro {gyro.shape} must both be "
                                 f"(N, {n}) for layout {layout.name!r}")
    if rate_hz is None or not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigurationError(f"rate_hz={rate_hz!r} must be a positive sample rate, Hz")
    rate_hz = float(rate_hz)
    if not (isinstance(noise, (tuple, list)) and len(noise) == 2):
        raise ConfigurationError("noise must be (sigma_f, sigma_w): per-sample white-noise "
                                 "std, m/s^2 and rad/s, each a scalar or (n,)")
    sf = _sigma_vec(noise[0], n, "noise sigma_f")
    sw = _sigma_vec(noise[1], n, "noise sigma_w")
    N = 1 if window_s is None else int(round(float(window_s) * rate_hz))
    if N < 1 or N > accel.shape[0]:
        raise ConfigurationError(f"window_s={window_s!r} gives {N} samples; it must give "
                                 f"between 1 and the {accel.shape[0]} samples of the data")
    if not (isinstance(stride, (int, np.integer)) and stride >= 1):
        raise ConfigurationError(f"stride={stride!r} must be an integer >= 1")
    valid = None
    if mask is not None:
        valid = np.asarray(mask, dtype=bool)
        if valid.shape != (accel.shape[0],):
            raise ConfigurationError(f"mask shape {valid.shape} must be ({accel.shape[0]},)")
    if not (np.isfinite(baseline_s) and baseline_s >= 0):
        raise ConfigurationError(f"baseline_s={baseline_s!r} must be a duration >= 0 s")
    n_base = int(round(float(baseline_s) * rate_hz))
    if baseline_s > 0 and n_base < 1:
        raise ConfigurationError(f"baseline_s={baseline_s!r} must cover at least one sample")
    if sites_b is not None:
        accel = _lever_compensated(accel, gyro, layout, sites_b, rate_hz)
    a, g = _bias_pair(bias, n)
    reps = []
    for kind, m, s, b in (("accel", accel, sf, a), ("gyro", gyro, sw, g)):
        h = parity_threshold(pfa, layout, s, method)
        bad = ~np.isfinite(m)
        finite = ~np.any(bad, axis=1)
        drop = int(finite.size - np.count_nonzero(finite))
        v = valid
        if drop:   # dropouts: not tested (nor any window holding one); the rest is
            v = finite if valid is None else (valid & finite)
            m = np.where(finite[:, None], m, 0.0)
        rep = _detect_one(m, kind, layout, s, b, N, rate_hz, method, h, v, n_base,
                          int(stride), float(t0))
        if drop:
            per = np.count_nonzero(bad, axis=0)
            first = tuple(float(t0 + (np.argmax(bad[:, j]) + 1) / rate_hz) if per[j] else None
                          for j in range(n))
            rep = replace(rep, dropouts=drop, dropout_by_sensor=per, dropout_first_time=first)
        reps.append(rep)
    return FaultReport(reps[0], reps[1], method, pfa, N, rate_hz, layout.name)


def _lever_compensated(accel, gyro, layout, sites_b, rate_hz):
    """Accelerometer rates with each site's lever-arm term removed (non-finite rows stay
    non-finite: they are not tested)."""
    bad = ~(np.all(np.isfinite(accel), axis=1) & np.all(np.isfinite(gyro), axis=1))
    dt = 1.0 / rate_hz
    t = (np.arange(accel.shape[0]) + 1) * dt
    a0 = np.where(bad[:, None], 0.0, accel)
    w0 = np.where(bad[:, None], 0.0, gyro)
    bi = body_increments(t, w0 * dt, a0 * dt, axes=layout, sites_b=sites_b)
    out = bi.accel_comp / dt
    return np.where(bad[:, None], accel, out)
