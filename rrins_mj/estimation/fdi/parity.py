"""Fault detection and isolation (FDI) for a redundant IMU: parity tests and Earth invariants.

Arrays in, arrays out: no MuJoCo here, so the same functions run on a real RRINS log.

Parity (docs/method.md §6.3)
----------------------------
For a layout with axis matrix ``H`` (n, 3) and parity matrix ``V`` (d = n - 3, n) with
orthonormal rows and ``V H = 0``, the parity residual of one kind of sensor (accelerometers
or gyros) is ``p_k = V (m_k - b_hat)``. The motion ``H x`` cancels, so at any attitude and
during any rigid motion ``p_k = V (b - b_hat) + V e_k`` (``e_k`` the noise). A step fault of
size ``mu`` in sensor j adds ``mu V[:, j]``.

Whitening. With per-sample noise std ``sigma`` (n,), ``S = V diag(sigma^2) V^T`` (d, d),
``S = L L^T`` (Cholesky), ``z_k = L^-1 p_k`` ~ N(0, I_d) fault-free, and a fault in j shifts
it by ``mu u_j`` with ``u_j = L^-1 V e_j``. Over a window of N samples (moving window by
cumulative sums) ``y = sqrt(N) mean(z)`` ~ N(sqrt(N) mu u_j, I_d) (a fault present in all
N samples).

Tests (``method``):

``"chi2"``
    ``T = |y|^2`` ~ chi-square(d) fault-free; threshold ``h = chi2.isf(P_fa, d)``; with a
    fault, non-central chi-square(d, delta), ``delta = N mu^2 |u_j|^2``.
``"glr"`` (default; the generalised likelihood ratio, GLT, for a step of unknown size in one
    unknown sensor)
    ``T_j = (u_j . y)^2 / |u_j|^2`` (the maximum over mu of the log-likelihood ratio, times
    2), ``T = max_j T_j``; the isolated sensor is ``argmax_j T_j`` and the size estimate is
    ``mu_hat_j = (u_j . mean(z)) / |u_j|^2``. Fault-free each ``T_j`` is chi-square(1), the
    maximum is not: the threshold solves ``P(max_j (uhat_j . y)^2 > h) = P_fa`` exactly,
    ``P = E_s[chi2_d.sf(h / max_j (uhat_j . s)^2)]`` over directions s uniform on the unit
    sphere (y = r s, r^2 ~ chi-square(d)), by quadrature on the circle (d = 2) or a Fibonacci
    lattice (d = 3); it lies between the single-channel and the Bonferroni values
    ``chi2_1.isf(P_fa)`` and ``chi2_1.isf(P_fa / n)``. With a fault in j, ``T_j`` is
    non-central chi-square(1, delta) and ``P_D >= ncx2.sf(h, 1, delta)`` (equality for d = 1).

Detectability: ``|u_j|^2 = |V e_j|^2 / sigma^2 = (1 - h_j^T (H^T H)^-1 h_j) / sigma^2`` for
equal noise: the rest of the fault is absorbed into the navigation solution. Tetrahedron:
``|V e_j|^2 = 1/4`` for every j; dodecahedron: ``1/2``.

Isolation by parity needs d >= 2 and no two columns of ``V`` parallel (n >= 5, e.g. the
dodecahedron, whose columns meet at 63.4 deg). The tetrahedron has d = 1 and
``V = 1/2 [1, 1, 1, 1]``: every column has the same magnitude 1/2 (and here the same sign),
so ``T_j`` is the same number for every j and a fault of size mu in any sensor gives the
same residual ``mu / 2``: parity detects (and sizes, ``mu_hat = 2 p``) but cannot isolate.
(Proof: ``V^T V = I - H (H^T H)^-1 H^T = I - (3/4) H H^T``, whose entries are ``1 - 3/4 = 1/4``
on the diagonal and ``-(3/4)(-1/3) = 1/4`` off it; so ``V = +-1/2 [1, 1, 1, 1]``.)

The detector built on these (:func:`~rrins_mj.estimation.fdi.detect.detect_faults`), the
isolation by the Earth invariants (:mod:`~rrins_mj.estimation.fdi.isolate`, any n, needed for
n = 4) and the exclusion of a faulty sensor (:mod:`~rrins_mj.estimation.fdi.exclude`) are in
the other modules of :mod:`rrins_mj.estimation.fdi`.
"""

from __future__ import annotations

import math
from typing import Literal, get_args

import numpy as np
import scipy.optimize
import scipy.special
import scipy.stats

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import LAYOUTS, SensorLayout, get_layout

__all__ = [
    "FDI_METHODS", "FdiMethod", "detection_probability", "glr_false_alarm", "parity_covariance",
    "parity_directions", "parity_residuals", "parity_threshold",
]

#: A detection test of :func:`~rrins_mj.estimation.fdi.detect.detect_faults` (see the module
#: docstring).
FdiMethod = Literal["glr", "chi2"]
#: The detection tests, in the order of the command line's choices.
FDI_METHODS: tuple[FdiMethod, ...] = get_args(FdiMethod)

_KINDS = ("accel", "gyro")
_PARALLEL_TOL = 1e-9


# ------------------------------------------------------------------------------ helpers
_REFERENCE_LAYOUTS: list = []


def _get_layout(layout) -> SensorLayout:
    if isinstance(layout, SensorLayout) and layout.name != "custom":
        return layout
    out = get_layout(layout)
    if out.name == "custom":  # bare axes (a log's or StopMeans'): recover a known name
        if not _REFERENCE_LAYOUTS:
            _REFERENCE_LAYOUTS.extend(make() for make in LAYOUTS.values())
        for ref in _REFERENCE_LAYOUTS:
            if ref.H.shape == out.H.shape and np.allclose(ref.H, out.H, atol=1e-12):
                return ref
    return out


def _require_redundant(layout: SensorLayout, what: str) -> None:
    if layout.n < 4:
        raise ConfigurationError(
            f"{what}: layout {layout.name!r} has {layout.n} sensors; parity needs n >= 4 "
            "(with 3 sensors there is no redundancy to detect a fault)")


def _sigma_vec(sigma, n, name):
    s = np.asarray(sigma, dtype=float)
    try:
        s = np.broadcast_to(s, (n,)).astype(float)
    except ValueError:
        raise ConfigurationError(f"{name} shape {s.shape} must be a scalar or ({n},), one "
                                 "per-sample std per sensor") from None
    if not (np.all(np.isfinite(s)) and np.all(s > 0)):
        raise ConfigurationError(f"{name}={sigma!r} must be finite and > 0 (per-sample noise "
                                 "std, SI)")
    return s


def _bias_pair(bias, n):
    """(accel (n,), gyro (n,)) from None, a BiasEstimate-like object or a 2/3-tuple."""
    if bias is None:
        return np.zeros(n), np.zeros(n)
    if hasattr(bias, "accel") and hasattr(bias, "gyro"):
        a, g = bias.accel, bias.gyro
    elif isinstance(bias, (tuple, list)) and len(bias) in (2, 3):
        a, g = bias[0], bias[1]
    else:
        raise ConfigurationError(
            f"bias must be None, a BiasEstimate or a tuple (accel_bias (n,) m/s^2, gyro_bias "
            f"(n,) rad/s); got {type(bias).__name__}")
    a = np.broadcast_to(np.asarray(a, dtype=float), (n,)).copy()
    g = np.broadcast_to(np.asarray(g, dtype=float), (n,)).copy()
    return a, g


def _check_pfa(false_alarm):
    if not (isinstance(false_alarm, (int, float, np.floating)) and 0 < false_alarm < 1):
        raise ConfigurationError(f"false_alarm={false_alarm!r} must be a probability in (0, 1)")
    return float(false_alarm)


def _check_method(method):
    if method not in FDI_METHODS:
        raise ConfigurationError(f"unknown FDI method {method!r}; choose one of {FDI_METHODS}")


# ------------------------------------------------------------------------------ parity
def parity_residuals(m, layout=None, bias=None) -> np.ndarray:
    """Parity residuals ``p = V (m - b_hat)`` of one kind of sensor.

    Parameters
    ----------
    m : ndarray, shape (..., n)
        Sensor outputs (samples or means) of one kind, m/s^2 or rad/s.
    layout : SensorLayout, name, (n, 3) array or None (tetrahedron)
    bias : float or ndarray, shape (n,), optional
        Bias estimate to subtract (same unit as ``m``).

    Returns
    -------
    ndarray, shape (..., n - 3)
        Same unit as ``m``. Independent of the attitude and the motion.
    """
    layout = _get_layout(layout)
    m = np.asarray(m, dtype=float)
    if m.shape[-1] != layout.n:
        raise ConfigurationError(f"m has {m.shape[-1]} sensors but layout {layout.name!r} has "
                                 f"{layout.n}; pass the layout the data came from")
    if bias is not None:
        m = m - np.broadcast_to(np.asarray(bias, dtype=float), (layout.n,))
    return m @ layout.V.T


def parity_covariance(layout, sigma) -> np.ndarray:
    """Covariance ``V diag(sigma^2) V^T`` of the parity residual of one sample, shape (d, d).

    ``sigma``: per-sample noise std, scalar or (n,), SI. Equal sigma gives ``sigma^2 I``.
    """
    layout = _get_layout(layout)
    s = _sigma_vec(sigma, layout.n, "sigma")
    return (layout.V * s**2) @ layout.V.T


def parity_directions(layout, sigma=1.0) -> np.ndarray:
    """Whitened fault directions ``u_j = L^-1 V e_j``, shape (d, n), with ``L L^T = S``.

    A fault of size mu in sensor j shifts the whitened residual by ``mu u_j``; ``|u_j|`` is
    the sensor's detectability per unit fault and per sample (1/unit of sigma).
    """
    layout = _get_layout(layout)
    _require_redundant(layout, "parity_directions")
    Lc = np.linalg.cholesky(parity_covariance(layout, sigma))
    return np.linalg.inv(Lc) @ layout.V   # d x d: faster than a LAPACK triangular solve


def _ambiguity(U) -> np.ndarray:
    """(n, n) bool: columns of U parallel (the GLT cannot tell those sensors apart)."""
    Uh = U / np.linalg.norm(U, axis=0)
    c = np.abs(Uh.T @ Uh)
    return c > 1.0 - _PARALLEL_TOL


def _sphere_points(d):
    """Deterministic quadrature points on the unit sphere S^(d-1), shape (M, d)."""
    if d == 2:
        a = (np.arange(8192) + 0.5) * (2 * np.pi / 8192)
        return np.stack([np.cos(a), np.sin(a)], axis=1)
    if d == 3:
        M = 40000
        k = np.arange(M) + 0.5
        z = 1.0 - 2.0 * k / M
        phi = np.pi * (1.0 + 5**0.5) * k
        r = np.sqrt(1.0 - z * z)
        return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    x = np.random.default_rng(20261213).standard_normal((50000, d))  # fixed, local
    return x / np.linalg.norm(x, axis=1, keepdims=True)


_QUAD_CACHE: dict = {}


def _max_proj2(Uh):
    """max_j (uhat_j . s)^2 over the quadrature points s, shape (M,) (cached per Uh)."""
    key = (Uh.shape, np.round(Uh, 12).tobytes())
    hit = _QUAD_CACHE.get(key)
    if hit is None:
        s = _sphere_points(Uh.shape[0])
        hit = np.max((s @ Uh) ** 2, axis=1)
        if len(_QUAD_CACHE) > 64:
            _QUAD_CACHE.clear()
        _QUAD_CACHE[key] = hit
    return hit


def glr_false_alarm(threshold, layout=None, sigma=1.0) -> float:
    """False-alarm probability of the max-GLR test ``max_j T_j > threshold`` (fault-free).

    Exact for d = 1; for d >= 2 the sphere integral of the module docstring by quadrature
    (relative accuracy ~1e-3 or better at the thresholds of practical false-alarm rates).

    Parameters
    ----------
    threshold : float
    layout : SensorLayout, name, (n, 3) array or None
    sigma : float or ndarray, shape (n,)
        Per-sample noise std (only its ratios between sensors matter).
    """
    U = parity_directions(layout, sigma)
    if U.shape[0] == 1:
        return float(scipy.stats.chi2.sf(float(threshold), 1))
    return _glr_pfa(float(threshold), _max_proj2(U / np.linalg.norm(U, axis=0)), U.shape[0])


def _glr_pfa(h, c, d):
    return float(np.mean(scipy.special.chdtrc(d, h / c)))


def parity_threshold(false_alarm, layout=None, sigma=1.0, method="glr") -> float:
    """Threshold of the parity test for a false-alarm probability per test.

    ``"chi2"``: ``chi2.isf(P_fa, d)``. ``"glr"``: solves ``glr_false_alarm(h) = P_fa``
    between the single-channel and the Bonferroni bounds.
    """
    pfa = _check_pfa(false_alarm)
    _check_method(method)
    layout = _get_layout(layout)
    _require_redundant(layout, "parity_threshold")
    d = layout.n - 3
    if method == "glr" and d > 1:
        U = parity_directions(layout, sigma)
        key = (pfa, np.round(U / np.linalg.norm(U, axis=0), 12).tobytes(), U.shape)
        hit = _H_CACHE.get(key)
        if hit is None:
            hit = _glr_threshold(pfa, layout, sigma)
            if len(_H_CACHE) > 256:
                _H_CACHE.clear()
            _H_CACHE[key] = hit
        return hit
    if method == "chi2":
        return float(scipy.stats.chi2.isf(pfa, d))
    return float(scipy.stats.chi2.isf(pfa, 1))


_H_CACHE: dict = {}


def _glr_threshold(pfa, layout, sigma):
    lo = float(scipy.stats.chi2.isf(pfa, 1))
    hi = float(scipy.stats.chi2.isf(pfa / layout.n, 1))
    U = parity_directions(layout, sigma)
    c, d = _max_proj2(U / np.linalg.norm(U, axis=0)), U.shape[0]

    def fun(h):
        return math.log(_glr_pfa(h, c, d)) - math.log(pfa)

    if fun(hi) >= 0:  # quadrature at its accuracy limit: the (conservative) Bonferroni value
        return hi
    return float(scipy.optimize.brentq(fun, lo * 0.999, hi, xtol=1e-10, rtol=1e-10))


def detection_probability(size, sensor, *, layout=None, sigma, n_samples=1, n_faulty=None,
                          false_alarm=1e-6, method="glr", baseline_samples=None) -> float:
    """Theoretical probability that one window's test fires for a step fault.

    Parameters
    ----------
    size : float
        Fault size mu, SI (same unit as ``sigma``).
    sensor : int
        Faulty sensor (0-based).
    sigma : float or ndarray, shape (n,)
        Per-sample noise std.
    n_samples : int
        Window length N.
    n_faulty : int, optional
        Number of the window's samples that carry the fault (default all N): the window mean
        then shifts by ``(n_faulty / N) mu``, noncentrality ``n_faulty^2 mu^2 |u_j|^2 / N``.
    method : {"glr", "chi2"}
        "chi2": exact non-central chi-square(d). "glr": ``ncx2.sf(h, 1, delta)`` of the
        faulty sensor's own channel: exact for d = 1, a lower bound (tight at small P_fa)
        for d >= 2.
    baseline_samples : int, optional
        Length of a fault-free baseline whose mean parity was subtracted (adds its variance).
    """
    layout = _get_layout(layout)
    U = parity_directions(layout, sigma)
    d = U.shape[0]
    N = int(n_samples)
    nf = N if n_faulty is None else int(n_faulty)
    kappa = 1.0 / N + (0.0 if baseline_samples is None else 1.0 / int(baseline_samples))
    shift = (nf / N) * float(size) * np.linalg.norm(U[:, int(sensor)])
    delta = shift**2 / kappa
    h = parity_threshold(false_alarm, layout, sigma, method)
    dof = d if method == "chi2" else 1
    return float(scipy.stats.ncx2.sf(h, dof, delta)) if delta > 0 else \
        float(scipy.stats.chi2.sf(h, dof))


# ------------------------------------------------------------------------------ replaced names
#: Injection helpers of earlier releases: a fault is now described once, by
#: rrins_mj.SensorFault, which the simulator applies and ``SensorFault.apply`` applies to
#: existing readings.
_REPLACED = {"inject_step_fault": "step", "inject_ramp_fault": "ramp",
             "inject_stuck_fault": "stuck"}


def __getattr__(name: str) -> object:
    if name in _REPLACED:
        raise AttributeError(
            f"{name} was replaced by rrins_mj.SensorFault(kind, sensor, "
            f"{_REPLACED[name]!r}, start_s=..., size=...).apply(readings, dt): one fault model "
            "for the simulator and for existing readings (sensor 0-based, SI units)")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
