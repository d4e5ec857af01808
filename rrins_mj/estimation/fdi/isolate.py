"""Isolation of a faulty sensor by the Earth invariants (any n, needed for n = 4).

A 3-sensor combination c (paper's IDG combination, both kinds) reconstructs the body vectors
``f_c = H_c^-1 (f - a)_c`` and ``w_c = H_c^-1 (w - eps)_c``. At rest, whatever the attitude::

    r1 = |f_c|^2 - g^2 = 0,   r2 = |w_c|^2 - omega_ie^2 = 0,   r3 = f_c . w_c - g omega_ie sin L = 0

when c does not contain a faulty sensor. A fault mu in sensor j of c moves the body vector by
``mu d_j^c``, ``d_j^c = H_c^-1 e_j`` (perpendicular to the other two axes of c), so to first
order ``r1 = 2 mu f_b . d``, ``r3 = mu w_b . d`` (accelerometer fault), ``r2 = 2 mu w_b . d``,
``r3 = mu f_b . d`` (gyro fault). Per combination ``T_c = sum_k r_k^T Cov(r_k)^-1 r_k``
(linearised noise covariance of the stop means) ~ chi-square(3K) over K stops; a combination
is *consistent* when ``T_c <= chi2.isf(P_fa / n_comb, 3K)``. The candidates are the sensors j
for which every combination without j is consistent; a unique candidate (after a detection,
i.e. some combination inconsistent) is the isolated sensor.

For the tetrahedron the combination without k gives ``d_j = (3/4)(h_j - h_k)`` (the least-
squares body vector ``(3/4) H^T m`` moved so that sensor k's residual vanishes), so the fault
in j is invisible in that combination when ``f_b . (h_j - h_k) = 0`` (and ``w_b . (h_j - h_k)
= 0`` for the dot product): sensors j and k read the same specific force. Then two
combinations stay consistent and j and k cannot be told apart at that stop. That is the blind
spot: a fault whose effect ``mu d`` is orthogonal to f (the magnitude test; exactly blind also
for the dot product when ``d`` points east, orthogonal to f and omega_ie, and in practice blind
for an accelerometer fault whenever ``d`` is orthogonal to f, because the dot product carries
about ``g sigma_w / (omega_ie sigma_f)`` = 60 times less signal-to-noise with the paper's
noise). Examples (tested; sensors 1-based here): level, the tetrahedron's sensors 2, 3, 4
read g/3, so an accelerometer fault in sensor 2 is invisible to norm(f) in the combinations
without 3 and without 4 (candidates 2, 3, 4); the paper's Group 3 second stop [90, 0, 90]
puts ``h_3 - h_4`` along east, so a gyro fault in sensor 3 or 4 cannot be told from the
other there. (To second order a fault shows anyway, ``r1 = mu^2 |d|^2``, but only above
``~ sqrt(2 g sigma_f)`` with sigma_f of a stop mean: a few 1e-4 g with the paper's noise.)
The blind spot cannot hold at every attitude (it needs f, and omega_ie, orthogonal to a
fixed body vector): a second stop at another attitude (the rotating gimbal) makes
``(h_j - h_k)`` non-orthogonal to f there and isolates the sensor, since the K-stop
statistic sums the stops; :func:`invariant_sensitivity` says which stops see which
(combination, sensor). The invariant test needs the biases compensated (a calibration
made before the fault): an uncompensated bias looks like a fault.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, RrinsError
from rrins_mj.estimation.bias.estimate import estimate_biases
from rrins_mj.estimation.fdi.parity import _KINDS, _bias_pair, _check_pfa, _get_layout
from rrins_mj.io.log import DWELL
from rrins_mj.io.stopmeans import StopMeans

__all__ = ["InvariantIsolation", "best_isolating_stop", "invariant_sensitivity",
           "isolate_after_alarm", "isolate_by_invariants"]


@dataclass(frozen=True, eq=False)
class InvariantIsolation:
    """Result of :func:`isolate_by_invariants`.

    Attributes
    ----------
    combinations : tuple of tuple of int
        The 3-sensor combinations tested (the layout's).
    statistic : ndarray, shape (n_comb,)
        ``T_c``, chi-square(dof) when c holds no faulty sensor.
    statistic_by_residual : ndarray, shape (n_comb, 3)
        Each residual's own normalised square summed over stops (norm(f), norm(w), f.w):
        which kind is faulty shows in the first two columns.
    dof : int
    threshold : float
    consistent : ndarray of bool, shape (n_comb,)
    detected : bool
        Some combination is inconsistent.
    candidates : tuple of int
        Sensors j whose every combination without j is consistent.
    sensor : int or None
        The isolated sensor (unique candidate after a detection), 0-based.
    """
    combinations: tuple
    statistic: np.ndarray
    statistic_by_residual: np.ndarray = field(repr=False)
    dof: int = 0
    threshold: float = 0.0
    consistent: np.ndarray = field(default_factory=lambda: np.zeros(0, bool), repr=False)
    detected: bool = False
    candidates: tuple = ()
    sensor: int | None = None

    def to_dict(self) -> dict:
        return {"combinations": [list(c) for c in self.combinations],
                "statistic": self.statistic.tolist(),
                "statistic_by_residual": self.statistic_by_residual.tolist(),
                "dof": int(self.dof), "threshold": float(self.threshold),
                "consistent": self.consistent.tolist(), "detected": bool(self.detected),
                "candidates": list(self.candidates), "sensor": self.sensor,
                "sensor_report": None if self.sensor is None else self.sensor + 1}


def _combo_inverses(layout):
    combos = layout.combinations
    A = np.zeros((len(combos), 3, layout.n))  # H_c^-1 embedded in n columns
    for k, c in enumerate(combos):
        A[k][:, list(c)] = np.linalg.inv(layout.H[list(c)])
    return combos, A


def _invariant_residuals(f, w, layout, earth, sf, sw):
    """Residuals (K, C, 3) and their covariance (K, C, 3, 3); f, w (K, n); sf, sw (K, n)."""
    combos, A = _combo_inverses(layout)
    fb = np.einsum("cin,kn->kci", A, f)                        # (K, C, 3)
    wb = np.einsum("cin,kn->kci", A, w)
    g, om = earth.gravity, earth.rate
    r = np.stack([np.sum(fb * fb, -1) - g * g, np.sum(wb * wb, -1) - om * om,
                  np.sum(fb * wb, -1) - g * om * math.sin(earth.latitude)], axis=-1)
    # Jacobians wrt f (n) and w (n): rows r1, r2, r3
    Jf1 = 2 * np.einsum("kci,cin->kcn", fb, A)
    Jf3 = np.einsum("kci,cin->kcn", wb, A)
    Jw2 = 2 * np.einsum("kci,cin->kcn", wb, A)
    Jw3 = np.einsum("kci,cin->kcn", fb, A)
    z = np.zeros_like(Jf1)
    Jf = np.stack([Jf1, z, Jf3], axis=-2)                      # (K, C, 3, n)
    Jw = np.stack([z, Jw2, Jw3], axis=-2)
    vf = (sf**2)[:, None, None, :]
    vw = (sw**2)[:, None, None, :]
    cov = (Jf * vf) @ np.swapaxes(Jf, -1, -2) + (Jw * vw) @ np.swapaxes(Jw, -1, -2)
    return combos, r, cov, Jf, Jw


def _noise_means(noise, K, n, name="noise"):
    if not (isinstance(noise, (tuple, list)) and len(noise) == 2):
        raise ConfigurationError(f"{name} must be (sigma_f, sigma_w): std of one stop's means "
                                 "(m/s^2, rad/s), each a scalar, (n,) or (K, n)")
    out = []
    for nm, s in zip(("sigma_f", "sigma_w"), noise, strict=True):
        s = np.asarray(s, dtype=float)
        try:
            s = np.broadcast_to(s, (K, n)).astype(float)
        except ValueError:
            raise ConfigurationError(f"{name} {nm} shape {s.shape} does not broadcast to "
                                     f"({K}, {n})") from None
        if not (np.all(np.isfinite(s)) and np.all(s > 0)):
            raise ConfigurationError(f"{name} {nm} must be finite and > 0")
        out.append(s)
    return out


def isolate_by_invariants(f_means, w_means=None, *, earth: Earth, layout=None, bias=None,
                          noise=None, false_alarm=1e-6,
                          residuals=("f", "w", "fw")) -> InvariantIsolation:
    """Isolate a faulty sensor (IDG) from stop means with the Earth invariants.

    Parameters
    ----------
    f_means : ndarray, shape (K, n) or (n,), or StopMeans
        Accelerometer means per stop, m/s^2 (a StopMeans supplies both kinds, its standard
        errors as ``noise`` and its axes as ``layout``).
    w_means : ndarray, shape like ``f_means``
        Gyro means per stop, rad/s.
    earth : Earth
        The site's g, L, omega_ie.
    layout : SensorLayout, name, (n, 3) array or None (tetrahedron)
    bias : BiasEstimate or (accel (n,), gyro (n,)), optional
        The calibrated biases (from before the fault) to subtract.
    noise : (sigma_f, sigma_w)
        Std of one stop's mean (m/s^2, rad/s), scalar, (n,) or (K, n). Required for arrays.
    false_alarm : float
        Probability that a fault-free data set is declared faulty (split over the
        combinations, Bonferroni).
    residuals : tuple of {"f", "w", "fw"}
        Which invariants to use: norm(f) = g, norm(w) = omega_ie, f.w = g omega_ie sin L.

    Returns
    -------
    InvariantIsolation
    """
    pfa = _check_pfa(false_alarm)
    if not isinstance(earth, Earth):
        raise ConfigurationError("earth must be an rrins_mj.Earth (e.g. Earth.paper())")
    if hasattr(f_means, "accel") and hasattr(f_means, "count"):
        sm = f_means
        if w_means is not None:
            raise ConfigurationError("give a StopMeans or (f_means, w_means), not both")
        f_means, w_means = sm.accel, sm.gyro
        if layout is None and sm.axes is not None:
            layout = sm.axes
        if noise is None and sm.accel_sem is not None:
            noise = (sm.accel_sem, sm.gyro_sem)
    if w_means is None:
        raise ConfigurationError("isolate_by_invariants: w_means (K, n) rad/s is missing")
    if noise is None:
        raise ConfigurationError("isolate_by_invariants: noise=(sigma_f, sigma_w), the std of "
                                 "the stop means, is required for arrays")
    layout = _get_layout(layout)
    n = layout.n
    f = np.atleast_2d(np.asarray(f_means, dtype=float))
    w = np.atleast_2d(np.asarray(w_means, dtype=float))
    if f.shape != w.shape or f.shape[1] != n:
        raise ConfigurationError(f"f_means {f.shape} and w_means {w.shape} must be (K, {n})")
    sel = {"f": 0, "w": 1, "fw": 2}
    try:
        idx = sorted({sel[r] for r in residuals})
    except (KeyError, TypeError):
        raise ConfigurationError(f"residuals={residuals!r}: choose from 'f', 'w', 'fw'") \
            from None
    if not idx:
        raise ConfigurationError("residuals must name at least one invariant")
    K = f.shape[0]
    sf, sw = _noise_means(noise, K, n)
    a, g = _bias_pair(bias, n)
    combos, r, cov, _, _ = _invariant_residuals(f - a, w - g, layout, earth, sf, sw)
    r = r[..., idx]
    cov = cov[..., idx, :][..., idx]
    sd = np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1))         # (K, C, m)
    rn = r / sd
    corr = cov / (sd[..., :, None] * sd[..., None, :])
    T = np.sum(rn * np.linalg.solve(corr, rn[..., None])[..., 0], axis=-1).sum(axis=0)
    comp = np.full((len(combos), 3), np.nan)
    comp[:, idx] = np.sum(rn * rn, axis=0)
    dof = len(idx) * K
    h = float(scipy.stats.chi2.isf(pfa / len(combos), dof))
    consistent = T <= h
    detected = bool(not np.all(consistent))
    cands = []
    for j in range(n):
        without = [k for k, c in enumerate(combos) if j not in c]
        if without and all(consistent[k] for k in without):
            cands.append(j)
    sensor = cands[0] if detected and len(cands) == 1 else None
    return InvariantIsolation(combos, T, comp, dof, h, consistent, detected, tuple(cands),
                              sensor)


def invariant_sensitivity(C_bn, *, earth: Earth, layout=None, noise,
                          residuals=("f", "w", "fw")) -> dict:
    """Noncentrality per unit fault of each (combination, sensor) invariant test.

    A fault mu in sensor j adds ``mu^2 s[k, c, j]^2`` to ``T_c`` at stop k (first order);
    ``s = 0`` is the blind spot (j's effect in c orthogonal to f, and to omega for the dot
    product). Use it to choose a second stop that isolates.

    Parameters
    ----------
    C_bn : ndarray, shape (K, 3, 3) or (3, 3)
    noise : (sigma_f, sigma_w)
        Std of one stop's means.

    Returns
    -------
    dict
        ``accel``, ``gyro``: ndarray, shape (K, n_comb, n), 1/(m/s^2) and 1/(rad/s); zero
        where the sensor is not in the combination. ``combinations``.
    """
    layout = _get_layout(layout)
    C = np.asarray(C_bn, dtype=float).reshape(-1, 3, 3)
    C_nb = np.swapaxes(C, -1, -2)
    f = (layout.H @ (C_nb @ earth.f_n)[..., None])[..., 0]
    w = (layout.H @ (C_nb @ earth.omega_ie_n)[..., None])[..., 0]
    K, n = f.shape
    sf, sw = _noise_means(noise, K, n)
    idx = sorted({{"f": 0, "w": 1, "fw": 2}[r] for r in residuals})
    combos, _, cov, Jf, Jw = _invariant_residuals(f, w, layout, earth, sf, sw)
    cov = cov[..., idx, :][..., idx]
    out = {"combinations": combos}
    for kind, J in (("accel", Jf), ("gyro", Jw)):
        J = J[..., idx, :]                                     # (K, C, m, n)
        X = np.linalg.solve(cov, J)
        out[kind] = np.sqrt(np.maximum(np.einsum("kcmn,kcmn->kcn", J, X), 0.0))
    return out


def best_isolating_stop(C_bn, candidates, *, earth: Earth, layout=None, noise,
                        kind="accel", residuals=("f", "w", "fw")) -> tuple[int, np.ndarray]:
    """Which of several possible stops best separates the candidate sensors.

    After an ambiguous isolation (``InvariantIsolation.candidates`` with more than one
    sensor) the gimbal can turn to another attitude. For a fault in candidate j, stop k
    separates j from the others when every combination that contains j and leaves out
    another candidate sees it; the figure of merit is the smallest such sensitivity over
    the candidates (per unit fault, from :func:`invariant_sensitivity`).

    Parameters
    ----------
    C_bn : ndarray, shape (K, 3, 3)
        Attitudes the gimbal could go to.
    candidates : sequence of int
        The ambiguous sensors (0-based).
    kind : {"accel", "gyro"}
        The kind of the fault (parity tells which kind alarmed).

    Returns
    -------
    best : int
        Index of the best attitude.
    merit : ndarray, shape (K,)
        The figure of merit of every attitude (1/(m/s^2) or 1/(rad/s)); 0 = still blind.
    """
    if kind not in _KINDS:
        raise ConfigurationError(f"kind={kind!r}; allowed: {_KINDS}")
    layout = _get_layout(layout)
    cand = [int(c) for c in candidates]
    if len(cand) < 2:
        raise ConfigurationError(f"candidates={candidates!r}: give at least 2 sensors to "
                                 "separate")
    sens = invariant_sensitivity(C_bn, earth=earth, layout=layout, noise=noise,
                                 residuals=residuals)
    S = sens[kind]                                             # (K, C, n)
    combos = sens["combinations"]
    merit = np.full(S.shape[0], np.inf)
    for j in cand:
        for i in cand:
            if i == j:
                continue
            rows = [c for c, cb in enumerate(combos) if j in cb and i not in cb]
            if rows:
                merit = np.minimum(merit, np.max(S[:, rows, j], axis=1))
    merit = np.where(np.isfinite(merit), merit, 0.0)
    return int(np.argmax(merit)), merit


def isolate_after_alarm(log, sm: StopMeans, earth: Earth, alarm_t: float, window_s: float,
                        false_alarm: float) -> tuple[InvariantIsolation | None, str]:
    """Isolate a fault by the Earth invariants with biases calibrated before the alarm.

    .. deprecated:: 0.3
        The commands isolate with
        :func:`rrins_mj.estimation.fdi.reconfigure.isolate_faults` (which also isolates a
        fault with a single stop before it, by leaving each sensor out); this function
        warns and goes in 0.4.

    The stops whose dwell ends at least one window before the alarm calibrate the biases
    (joint method); the others are tested, with the calibration's standard deviations added
    in quadrature to the standard errors of their means.

    Parameters
    ----------
    log : ImuLog-like
        ``t`` (N,) s, ``label`` (N,), ``stop_index`` (N,), ``n_sensors``.
    sm : StopMeans
        The log's stop means.
    earth : Earth
    alarm_t : float
        Time of the parity alarm, s.
    window_s : float
        The detector's window, s.
    false_alarm : float
        False-alarm probability of the invariant test.

    Returns
    -------
    isolation : InvariantIsolation or None
        None when fewer than two fault-free stops precede the alarm, or their calibration
        failed.
    note : str
        What was calibrated and tested, and the outcome, in words.
    """
    warnings.warn("isolate_after_alarm is deprecated and goes in 0.4: use "
                  "rrins_mj.estimation.fdi.reconfigure.isolate_faults, the isolation of "
                  "detect, estimate --fdi and align --fdi", DeprecationWarning, stacklevel=2)
    dwell = np.asarray(log.label) == DWELL
    stops = np.unique(np.asarray(log.stop_index)[dwell])
    t_end = np.array([log.t[dwell & (log.stop_index == k)][-1] for k in stops])
    before = np.flatnonzero(t_end <= alarm_t - window_s)
    after = np.flatnonzero(t_end > alarm_t - window_s)
    if before.size < 2:
        return None, (f"invariant test not run: it needs >= 2 fault-free stops before the alarm "
                      f"for the bias calibration, the log has {before.size}")
    try:
        est = estimate_biases(sm.select(before), earth=earth, method="joint")
    except RrinsError as exc:
        return None, f"invariant test not run: calibration on the stops before the alarm: {exc}"
    test = sm.select(after)
    n = log.n_sensors
    sf, sw = test.accel_sem, test.gyro_sem
    if est.covariance is not None and sf is not None and sw is not None:
        # the calibration's own error, in quadrature (conservative)
        sd = np.sqrt(np.diag(est.covariance))
        sf, sw = np.hypot(sf, sd[:n]), np.hypot(sw, sd[n:])
    noise = (sf, sw)
    iso = isolate_by_invariants(test, earth=earth, bias=est, noise=noise,
                                false_alarm=false_alarm)
    cands = ", ".join(str(c + 1) for c in iso.candidates) or "none"
    note = (f"invariants (calibrated on stops {', '.join(str(k + 1) for k in before)}; tested "
            f"on stops {', '.join(str(k + 1) for k in after)}): "
            f"{'inconsistent' if iso.detected else 'consistent'}, candidates {cands}")
    return iso, note
