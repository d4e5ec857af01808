"""Stationary initial alignment of a redundant IMU (docs/method.md §3) and its error theory (§6.1).

Three things live here:

* :func:`align`: the paper's analytic coarse alignment (eqs. 25-27) for one stop (or K stops
  at once) from the bias-compensated means, with the body vectors taken from all sensors by
  least squares (``H^+``, the default) or from a subset such as a 3-sensor combination
  (``H_c^-1``).
* :func:`predicted_alignment_error` / :func:`alignment_sensitivity`: the first-order error of
  that alignment caused by residual biases (§6.1), and the covariance of the error that
  :func:`align` reports from a bias covariance and the noise of the stop's means.
* :func:`~.fine.fine_align` (in :mod:`.fine`): a multi-stop generalised least-squares
  alignment that uses every stop of a schedule and the encoder-known rotations between them;
  :func:`~.compensation.compensation_improvement` (in :mod:`.compensation`): what bias
  compensation buys the alignment per position.

Orthonormalisation
------------------
Eq. 25 gives a matrix ``C_raw`` whose rows are only approximately orthonormal. How it is made
orthonormal changes the error, not only its size:

``"triad"`` (default)
    Gravity first: Up = normalised ``f_b``, East = normalised ``g_b x omega_b`` (exactly
    perpendicular to ``f_b`` already), North = Up x East. The level error comes from the
    accelerometers alone and the first-order error is exactly §6.1's
    ``phi_E = -grad_N / g``, ``phi_N = grad_E / g``,
    ``phi_U = -eps_E / (omega_ie cos L) + grad_E tan L / g``.
``"svd"``
    The nearest rotation to ``C_raw`` (:func:`rrins_mj.core.frames.orthonormalize`, polar
    decomposition). It averages the row errors: ``phi_N`` and ``phi_U`` are as above but
    ``phi_E = (-grad_N / g - grad_U tan L / g + eps_U / (omega_ie cos L)) / 2``, so half the
    much larger gyro error leaks into the level (3x worse tilt, RMS over the Tab. 4
    positions, with the paper's uncompensated biases). Kept as an option because it is what
    "orthonormalise" usually means.

Conventions: ``C_bn`` maps body to ENU; errors are ``phi = (phi_E, phi_N, phi_U)`` with
``C_est = (I - [phi x]) C_true`` (:func:`rrins_mj.core.frames.attitude_error`); a residual bias is
the bias left in the compensated means (measured minus true). No MuJoCo here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import (
    attitude_error,
    dcm_to_attitude,
    orthonormalize,
)
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.core.tables import html_table
from rrins_mj.core.units import ARCSEC

__all__ = [
    "ORTHONORMALIZATIONS", "TAB4_POSITIONS_DEG", "Alignment", "align",
    "alignment_sensitivity", "predicted_alignment_error",
]

#: Ways to make eq. 25's matrix orthonormal (see the module docstring).
ORTHONORMALIZATIONS = ("triad", "svd")

#: :data:`rrins_mj.core.paper.TAB4_POSITIONS_DEG` as a read-only (8, 3) array, degrees.
TAB4_POSITIONS_DEG = np.array(paper.TAB4_POSITIONS_DEG)
TAB4_POSITIONS_DEG.setflags(write=False)


# ---------------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class Alignment:
    """Result of an alignment, for one stop (shapes as listed) or K stops (leading dim K).

    Attributes
    ----------
    dcm : ndarray, shape (..., 3, 3)
        Orthonormal ``C_bn`` estimate.
    roll, pitch, heading : ndarray, shape (...)
        rad (:func:`rrins_mj.core.frames.dcm_to_attitude`; heading in [0, 2 pi)).
    dcm_raw : ndarray, shape (..., 3, 3)
        Eq. 25's matrix before orthonormalisation (for :func:`fine_align` the stop-averaged
        one of the base, mapped to each stop).
    predicted_error : ndarray, shape (..., 3, 3) or None
        Covariance of ``phi`` (E, N, U), rad^2, from the residual-bias covariance and the
        noise of the means when given (None when neither is known).
    sensors : tuple of int
        The sensors whose means were used.
    f_b, omega_b : ndarray, shape (..., 3)
        Compensated body specific force (m/s^2) and angular rate (rad/s) the alignment used.
    method : str
        ``"analytic"`` or ``"fine"``.
    orthonormalization : str
        ``"triad"`` or ``"svd"``.
    dcm_base : ndarray, shape (3, 3) or None
        :func:`fine_align` only: the estimated base (encoder zero) attitude ``C_base``, with
        ``dcm[k] = dcm_base @ Rz(q0) Rx(q1) Ry(q2)``.
    """

    dcm: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    dcm_raw: np.ndarray
    predicted_error: np.ndarray | None = None
    sensors: tuple = ()
    f_b: np.ndarray | None = field(default=None, repr=False)
    omega_b: np.ndarray | None = field(default=None, repr=False)
    method: str = "analytic"
    orthonormalization: str = "triad"
    dcm_base: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        dcm = np.asarray(self.dcm, dtype=float)
        if dcm.ndim < 2 or dcm.shape[-2:] != (3, 3):
            raise ConfigurationError(f"Alignment.dcm must have shape (..., 3, 3), got {dcm.shape}")
        lead = dcm.shape[:-2]
        for name in ("roll", "pitch", "heading"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != lead:
                raise ConfigurationError(f"Alignment.{name} must have shape {lead}, got {v.shape}")
            object.__setattr__(self, name, v)
        if self.predicted_error is not None:
            P = np.asarray(self.predicted_error, dtype=float)
            if P.shape != lead + (3, 3):
                raise ConfigurationError(
                    f"Alignment.predicted_error must have shape {lead + (3, 3)}, got {P.shape}")
            object.__setattr__(self, "predicted_error", P)
        if self.method not in ("analytic", "fine"):
            raise ConfigurationError(
                f"Alignment.method={self.method!r}; allowed: 'analytic', 'fine'")
        if self.orthonormalization not in ORTHONORMALIZATIONS:
            raise ConfigurationError(f"Alignment.orthonormalization={self.orthonormalization!r}; "
                                     f"allowed: {ORTHONORMALIZATIONS}")
        object.__setattr__(self, "dcm", dcm)
        object.__setattr__(self, "dcm_raw", np.asarray(self.dcm_raw, dtype=float))
        object.__setattr__(self, "sensors", tuple(int(s) for s in self.sensors))

    @property
    def predicted_std(self) -> np.ndarray | None:
        """1-sigma predicted error of (phi_E, phi_N, phi_U), shape (..., 3), rad (or None)."""
        if self.predicted_error is None:
            return None
        return np.sqrt(np.clip(np.diagonal(self.predicted_error, axis1=-2, axis2=-1), 0, None))

    @property
    def n_stops(self) -> int | None:
        """K for a multi-stop result, None for a single stop."""
        return self.dcm.shape[0] if self.dcm.ndim == 3 else None

    def error(self, dcm_true) -> np.ndarray:
        """Small-angle error phi (E, N, U) against the true ``C_bn``, shape (..., 3), rad."""
        return attitude_error(self.dcm, dcm_true)

    def to_dict(self) -> dict:
        """Plain numbers for JSON reports (degrees and arcsec at this edge, unit in the name)."""
        std = self.predicted_std
        return {
            "method": self.method,
            "orthonormalization": self.orthonormalization,
            "sensors": [s + 1 for s in self.sensors],  # 1-based in reports
            "roll_deg": np.degrees(self.roll).tolist(),
            "pitch_deg": np.degrees(self.pitch).tolist(),
            "heading_deg": np.degrees(self.heading).tolist(),
            "dcm_bn": self.dcm.tolist(),
            "predicted_std_arcsec": None if std is None else (std / ARCSEC).tolist(),
            "dcm_base": None if self.dcm_base is None else self.dcm_base.tolist(),
        }

    def _repr_html_(self) -> str:
        r, p, h = (np.atleast_1d(np.degrees(a)) for a in (self.roll, self.pitch, self.heading))
        std = self.predicted_std
        sd = None if std is None else np.atleast_2d(std) / ARCSEC
        rows = [(k + 1 if self.n_stops else "–", f"{r[k]:.4f}", f"{p[k]:.4f}", f"{h[k]:.4f}",
                 *(("–",) * 3 if sd is None else (f"{v:.3g}" for v in sd[k])))
                for k in range(r.size)]
        trust = ("1σ predicted from the residual-bias covariance and the noise of the means"
                 if sd is not None else "no predicted error: its accuracy is not stated")
        used = ", ".join(str(s + 1) for s in self.sensors) or "all"
        return html_table(("stop", "roll, °", "pitch, °", "heading, °", "1σ φE, ″", "1σ φN, ″",
                           "1σ φU, ″"), rows,
                          caption=f"Alignment ({self.method}, sensors {used}): {trust}")


# ---------------------------------------------------------------------------------- helpers
_DEFAULT_LAYOUT: list = []
_P_CACHE: dict = {}


def _layout(axes) -> SensorLayout:
    if axes is None:  # SensorLayout is immutable: build the default once
        if not _DEFAULT_LAYOUT:
            _DEFAULT_LAYOUT.append(get_layout(None))
        return _DEFAULT_LAYOUT[0]
    return get_layout(axes)


def _cross(a, b):
    """Cross product along the last axis (faster than np.cross for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _selection_matrix(layout: SensorLayout, sensors) -> tuple[np.ndarray, tuple]:
    """Reconstruction matrix P (3, n) with zero columns for unused sensors, and the sensors."""
    key = (layout, None if sensors is None else _hashable(sensors))
    hit = _P_CACHE.get(key) if key[1] is not False else None
    if hit is not None:
        return hit
    out = _selection_matrix_uncached(layout, sensors)
    if key[1] is not False:
        if len(_P_CACHE) > 256:
            _P_CACHE.clear()
        out[0].setflags(write=False)
        _P_CACHE[key] = out
    return out


def _hashable(sensors):
    try:
        t = tuple(sensors)
        hash(t)
        return t if all(type(s) is int for s in t) else False
    except TypeError:
        return False


def _selection_matrix_uncached(layout, sensors):
    n = layout.n
    if sensors is None:
        return np.array(layout.pinv), tuple(range(n))
    if isinstance(sensors, (str, bytes)) or not hasattr(sensors, "__len__"):
        raise ConfigurationError(
            f"sensors={sensors!r} must be None (all {n} sensors, least squares) or a sequence "
            f"of at least 3 distinct sensor indices in 0..{n - 1}, e.g. (0, 1, 2)")
    try:
        idx = [int(s) for s in sensors]
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"sensors={sensors!r} must contain integer sensor indices in 0..{n - 1}") from None
    if any(i != s for i, s in zip(idx, sensors, strict=True)):
        raise ConfigurationError(f"sensors={sensors!r} must contain integers")
    if len(idx) < 3:
        raise ConfigurationError(
            f"sensors={tuple(sensors)!r} has {len(idx)} sensor(s); the alignment needs at least 3 "
            f"(a combination such as (0, 1, 2), or None for all {n})")
    if len(set(idx)) != len(idx):
        raise ConfigurationError(f"sensors={tuple(sensors)!r} repeats a sensor; give distinct "
                                 "indices")
    bad = [i for i in idx if not 0 <= i < n]
    if bad:
        raise ConfigurationError(
            f"sensors={tuple(sensors)!r}: index {bad[0]} is outside 0..{n - 1} for a layout of "
            f"{n} sensors (sensors are 0-based in code, 1-based in reports)")
    Hs = layout.H[idx]
    if np.linalg.matrix_rank(Hs, tol=1e-9) < 3 or np.linalg.cond(Hs) > 1e6:
        raise ConfigurationError(
            f"sensors={tuple(sensors)!r}: their axes do not span 3-D space; valid 3-sensor "
            f"combinations of this layout: {layout.combinations}")
    P = np.zeros((3, n))
    P[:, idx] = np.linalg.pinv(Hs)
    return P, tuple(idx)


def _means(f, w, n_expected=None, name_f="f", name_w="w"):
    f = np.asarray(f, dtype=float)
    w = np.asarray(w, dtype=float)
    if f.ndim not in (1, 2):
        raise ConfigurationError(
            f"{name_f} must have shape (n,) for one stop or (K, n) for K stops, got {f.shape}")
    if f.shape != w.shape:
        raise ConfigurationError(
            f"{name_f} {f.shape} and {name_w} {w.shape} must have the same shape ((n,) or (K, n))")
    if n_expected is not None and f.shape[-1] != n_expected:
        raise ConfigurationError(
            f"{name_f} has {f.shape[-1]} sensors per stop but the layout has {n_expected}; "
            "pass axes= for the layout the means came from")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
        raise ConfigurationError(f"{name_f} and {name_w} must be finite (found NaN or inf)")
    return f, w


def _bias_parts(bias, n):
    """(accel (n,), gyro (n,), covariance (2n, 2n) or None) from a BiasEstimate-like or tuple."""
    if bias is None:
        return np.zeros(n), np.zeros(n), None
    if hasattr(bias, "accel") and hasattr(bias, "gyro"):
        a, g, cov = bias.accel, bias.gyro, getattr(bias, "covariance", None)
    elif isinstance(bias, (tuple, list)) and len(bias) in (2, 3):
        a, g = bias[0], bias[1]
        cov = bias[2] if len(bias) == 3 else None
    else:
        raise ConfigurationError(
            f"bias must be None, a BiasEstimate (with .accel, .gyro, .covariance) or a tuple "
            f"(accel_bias (n,) m/s^2, gyro_bias (n,) rad/s[, covariance (2n, 2n)]); got "
            f"{type(bias).__name__}")
    a = np.asarray(a, dtype=float)
    g = np.asarray(g, dtype=float)
    if a.shape != (n,) or g.shape != (n,):
        raise ConfigurationError(
            f"bias accel {a.shape} and gyro {g.shape} must both have shape ({n},), one per sensor")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(g))):
        raise ConfigurationError("bias accel and gyro must be finite (found NaN or inf); "
                                 "was the bias estimate that produced them unobservable?")
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (2 * n, 2 * n):
            raise ConfigurationError(
                f"bias covariance must have shape ({2 * n}, {2 * n}) ordered [accel biases; gyro "
                f"biases], got {cov.shape}")
        if not np.all(np.isfinite(cov)):
            raise ConfigurationError("bias covariance must be finite")
    return a, g, cov


def _noise_var(noise, shape, n):
    """Per-sensor variances (accel, gyro) of the means, each broadcast to ``shape``."""
    if noise is None:
        return None
    if not (isinstance(noise, (tuple, list)) and len(noise) == 2):
        raise ConfigurationError(
            "noise must be a pair (sigma_f, sigma_w): standard deviations of one stop's means, "
            f"m/s^2 and rad/s, each a scalar, (n,) or (K, n) array; got {noise!r}")
    out = []
    for name, s in zip(("sigma_f", "sigma_w"), noise, strict=True):
        s = np.asarray(s, dtype=float)
        try:
            s = np.broadcast_to(s, shape)
        except ValueError:
            raise ConfigurationError(
                f"noise {name} shape {s.shape} does not broadcast to the means' shape {shape}"
            ) from None
        if np.any(s < 0) or not np.all(np.isfinite(s)):
            raise ConfigurationError(f"noise {name} must be finite and >= 0")
        out.append(s**2)
    return out


def _check_earth(earth):
    if not isinstance(earth, Earth):
        raise ConfigurationError(f"earth must be an rrins_mj.Earth, got {type(earth).__name__}")
    c = math.cos(earth.latitude)
    if earth.rate <= 0 or c < 1e-6:
        raise ConfigurationError(
            f"gyrocompassing needs a horizontal Earth rate: omega_ie cos L = {earth.rate * c:.3g} "
            "rad/s (at a pole or with Earth.rate = 0 the heading is unobservable)")


def _check_magnitudes(f_b, w_b, earth):
    fn = np.linalg.norm(f_b, axis=-1)
    wn = np.linalg.norm(w_b, axis=-1)
    rf = fn / earth.gravity
    rw = wn / earth.rate
    if np.any((rf < 0.5) | (rf > 2.0)):
        raise ConfigurationError(
            f"|f_b| / g = {np.atleast_1d(rf).tolist()[:4]} is far from 1: the accelerometer means "
            "must be specific force in m/s^2 of a stationary IMU (not in g, not 1e-4 g)")
    if np.any((rw < 0.1) | (rw > 10.0)):
        raise ConfigurationError(
            f"|omega_b| / omega_ie = {np.atleast_1d(rw).tolist()[:4]} is far from 1: the gyro "
            "means must be rad/s of a stationary IMU (not °/h or °/s), and the gyro biases "
            "must be small against the Earth rate (compensate them with bias=)")
    # f and omega must span a plane: the angle between them is 90 deg - L for a still IMU
    sin_fw = np.linalg.norm(np.cross(f_b, w_b), axis=-1) / np.maximum(fn * wn, 1e-300)
    if np.any(sin_fw < 0.1 * math.cos(earth.latitude)):
        raise ConfigurationError(
            f"the measured specific force and angular rate are (nearly) parallel (sine of "
            f"their angle {np.atleast_1d(sin_fw).min():.3g}, expected cos L = "
            f"{math.cos(earth.latitude):.3g}): no heading can be taken from them; are the "
            "gyro means in rad/s with their biases compensated, and is the site right?")


def _m_n_inverse(earth) -> np.ndarray:
    """Inverse of [g_n; omega_ie_n; g_n x omega_ie_n] in closed form (§3)."""
    g, W, L = earth.gravity, earth.rate, earth.latitude
    cl, tl = math.cos(L), math.tan(L)
    return np.array([[0.0, 0.0, 1.0 / (g * W * cl)],
                     [tl / g, 1.0 / (W * cl), 0.0],
                     [-1.0 / g, 0.0, 0.0]])


def _dcm_from_body(f_b, w_b, earth, orthonormalization):
    """Eq. 25 and its orthonormalisation, vectorised over leading dims."""
    g_b = -f_b
    M_b = np.stack([g_b, w_b, _cross(g_b, w_b)], axis=-2)
    raw = _m_n_inverse(earth) @ M_b
    if orthonormalization == "svd":
        dcm = orthonormalize(raw)
    else:
        up = raw[..., 2, :] / np.linalg.norm(raw[..., 2, :], axis=-1, keepdims=True)
        east = raw[..., 0, :] - np.sum(raw[..., 0, :] * up, axis=-1, keepdims=True) * up
        east = east / np.linalg.norm(east, axis=-1, keepdims=True)
        north = _cross(up, east)
        dcm = np.stack([east, north, up], axis=-2)  # orthonormal to rounding by construction
    return raw, dcm


def _check_orth(orthonormalization):
    if orthonormalization not in ORTHONORMALIZATIONS:
        raise ConfigurationError(f"orthonormalization={orthonormalization!r}; allowed: "
                                 f"{ORTHONORMALIZATIONS}")


def _phi_blocks(earth, orthonormalization):
    """(A_a, A_g), each (3, 3): phi = A_a grad_n + A_g eps_n (first order, §6.1)."""
    g, W = earth.gravity, earth.rate
    L = earth.latitude
    tl, cl = math.tan(L), math.cos(L)
    A_a = np.zeros((3, 3))
    A_g = np.zeros((3, 3))
    A_a[1, 0] = 1.0 / g                 # phi_N = grad_E / g
    A_a[2, 0] = tl / g                  # phi_U += grad_E tan L / g
    A_g[2, 0] = -1.0 / (W * cl)         # phi_U += -eps_E / (omega_ie cos L)
    if orthonormalization == "svd":
        A_a[0, 1] = -0.5 / g
        A_a[0, 2] = -0.5 * tl / g
        A_g[0, 2] = 0.5 / (W * cl)
    else:
        A_a[0, 1] = -1.0 / g            # phi_E = -grad_N / g
    return A_a, A_g


# ---------------------------------------------------------------------------------- theory
def alignment_sensitivity(C_bn, *, earth, axes=None, sensors=None,
                          orthonormalization="triad") -> np.ndarray:
    """Jacobian of the analytic alignment error with respect to the residual biases.

    Parameters
    ----------
    C_bn : ndarray, shape (..., 3, 3)
        ``C_bn`` at the stop (true or estimated: the difference is second order).
    earth : Earth
    axes : SensorLayout, str, ndarray (n, 3) or None
        Sensor layout (default the tetrahedron).
    sensors : sequence of int or None
        Sensors used (None: all, least squares).
    orthonormalization : {"triad", "svd"}

    Returns
    -------
    J : ndarray, shape (..., 3, 2n)
        ``phi = J @ [accel residual (n,) m/s^2; gyro residual (n,) rad/s]``, rad.
    """
    _check_orth(orthonormalization)
    layout = _layout(axes)
    P, _ = _selection_matrix(layout, sensors)
    C = np.asarray(C_bn, dtype=float)
    if C.ndim < 2 or C.shape[-2:] != (3, 3):
        raise ConfigurationError(f"C_bn must have shape (..., 3, 3), got {C.shape}")
    A_a, A_g = _phi_blocks(earth, orthonormalization)
    CP = C @ P  # (..., 3, n)
    return np.concatenate([A_a @ CP, A_g @ CP], axis=-1)


def predicted_alignment_error(C_bn, accel_bias_residual, gyro_bias_residual, *, earth,
                              axes=None, sensors=None, orthonormalization="triad") -> np.ndarray:
    """First-order alignment error caused by residual biases (docs/method.md §6.1).

    The residuals are mapped to body vectors by ``H^+`` (or the subset's pseudo-inverse,
    ``H_c^-1`` for a 3-sensor combination), into n by ``C_bn``, and then (``"triad"``)
    ``phi_E = -grad_N / g``, ``phi_N = grad_E / g``,
    ``phi_U = -eps_E / (omega_ie cos L) + grad_E tan L / g``. With all sensors of a layout
    whose parity vector is common-mode (the tetrahedron), a common-mode residual cancels
    (``H^+ 1 = 0``); a 3-sensor combination keeps it.

    Parameters
    ----------
    C_bn : ndarray, shape (..., 3, 3)
        ``C_bn`` at the stop.
    accel_bias_residual : ndarray, shape (..., n)
        Accelerometer bias left in the means, m/s^2.
    gyro_bias_residual : ndarray, shape (..., n)
        Gyro bias left in the means, rad/s.
    earth : Earth
    axes, sensors, orthonormalization
        As for :func:`align`.

    Returns
    -------
    phi : ndarray, shape (..., 3)
        (phi_E, phi_N, phi_U), rad.
    """
    J = alignment_sensitivity(C_bn, earth=earth, axes=axes, sensors=sensors,
                              orthonormalization=orthonormalization)
    n = J.shape[-1] // 2
    a = np.asarray(accel_bias_residual, dtype=float)
    g = np.asarray(gyro_bias_residual, dtype=float)
    if a.shape[-1:] != (n,) or g.shape[-1:] != (n,):
        raise ConfigurationError(
            f"residual biases must end in ({n},), got accel {a.shape} and gyro {g.shape}")
    x = np.concatenate(np.broadcast_arrays(a, g), axis=-1)
    return np.einsum("...ij,...j->...i", J, x)


# ---------------------------------------------------------------------------------- align
def _unpack_stopmeans(f, w, noise):
    if hasattr(f, "accel") and hasattr(f, "gyro") and hasattr(f, "count"):
        if w is not None:
            raise ConfigurationError("give either a StopMeans as f (and w=None) or arrays f, w")
        sm = f
        if noise is None and sm.accel_sem is not None and sm.gyro_sem is not None:
            noise = (sm.accel_sem, sm.gyro_sem)
        return sm.accel, sm.gyro, noise, sm
    if w is None:
        raise ConfigurationError("w (gyro means, rad/s) is required when f is an array")
    return f, w, noise, None


def align(f, w=None, *, earth, axes=None, bias=None, sensors=None, noise=None,
          orthonormalization="triad") -> Alignment:
    """Analytic coarse alignment from stationary means (docs/method.md §3, eqs. 25-27).

    Parameters
    ----------
    f : ndarray, shape (n,) or (K, n), or StopMeans
        Accelerometer means, m/s^2 (K stops are aligned independently, vectorised). A
        :class:`rrins_mj.io.stopmeans.StopMeans` may be given instead of ``f, w``; its standard
        errors then serve as ``noise``.
    w : ndarray, shape like ``f``
        Gyro means, rad/s.
    earth : Earth
        Site gravity, latitude and Earth rate (the same model the data came from).
    axes : SensorLayout, str, ndarray (n, 3) or None
        Sensor layout (default: the tetrahedron).
    bias : BiasEstimate-like, tuple or None
        Biases to subtract: any object with ``.accel`` (n,) m/s^2, ``.gyro`` (n,) rad/s and
        optionally ``.covariance`` (2n, 2n) ordered [accel; gyro]; or a tuple
        ``(accel, gyro[, covariance])``; None for no compensation.
    sensors : sequence of int or None
        None: body vectors from all n sensors by least squares (``H^+``). Otherwise the
        sensors to use (at least 3 spanning 3-D), e.g. the combination ``(0, 1, 2)``
        (``H_c^-1``).
    noise : (sigma_f, sigma_w) or None
        Standard deviations of the means (m/s^2, rad/s), each scalar, (n,) or (K, n); adds the
        noise term to ``predicted_error``.
    orthonormalization : {"triad", "svd"}
        See the module docstring; "triad" (gravity first) reproduces §6.1 exactly.

    Returns
    -------
    Alignment
        With leading dim K when ``f`` is (K, n).

    Notes
    -----
    ``predicted_error`` is ``J (Sigma_b + R) J^T`` with ``J`` from
    :func:`alignment_sensitivity` at the estimated attitude, ``Sigma_b`` the bias covariance
    and ``R`` the noise of the means. It treats the two as independent, which is not exact
    when the aligned stop was also used to estimate the biases.

    Raises
    ------
    ConfigurationError
        Bad shapes, an invalid ``sensors`` subset, means not in SI or not stationary, or a
        site (pole, zero Earth rate) where heading is unobservable.
    """
    _check_orth(orthonormalization)
    _check_earth(earth)
    f, w, noise, _ = _unpack_stopmeans(f, w, noise)
    layout = _layout(axes)
    n = layout.n
    f, w = _means(f, w, n)
    P, used = _selection_matrix(layout, sensors)
    a, g, cov = _bias_parts(bias, n)
    nvar = _noise_var(noise, f.shape, n)

    f_b = (f - a) @ P.T
    w_b = (w - g) @ P.T
    _check_magnitudes(f_b, w_b, earth)
    raw, dcm = _dcm_from_body(f_b, w_b, earth, orthonormalization)
    roll, pitch, heading = dcm_to_attitude(dcm)

    pred = None
    if cov is not None or nvar is not None:
        J = alignment_sensitivity(dcm, earth=earth, axes=layout, sensors=sensors,
                                  orthonormalization=orthonormalization)
        S = np.zeros(f.shape[:-1] + (2 * n, 2 * n))
        if cov is not None:
            S = S + 0.5 * (cov + cov.T)
        if nvar is not None:
            d = np.concatenate(nvar, axis=-1)
            S = S + d[..., :, None] * np.eye(2 * n)
        pred = J @ S @ np.swapaxes(J, -1, -2)
        pred = 0.5 * (pred + np.swapaxes(pred, -1, -2))

    return Alignment(dcm=dcm, roll=roll, pitch=pitch, heading=heading, dcm_raw=raw,
                     predicted_error=pred, sensors=used, f_b=f_b, omega_b=w_b,
                     method="analytic", orthonormalization=orthonormalization)
