"""The stationary measurement model of the bias estimators, and its ideal readings.

A still IMU at stop k reads ``m_k = [H C_nb_k f_n; H C_nb_k omega_ie_n] + b + e_k``
(docs/method.md §2): this module holds that model (:func:`measurement_model`), its closed-form
stop means (:func:`stationary_means`, the paper's biases and Tab. 2 stops), the TRIAD coarse
attitude of raw means (:func:`coarse_dcm`), the invariant + parity equations of a stop
(:func:`invariant_system`, §6.3) and the small solvers the estimators share.
"""

from __future__ import annotations

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_to_dcm, rot_x, rot_y, rot_z, skew
from rrins_mj.core.geometry import SensorLayout
from rrins_mj.core.units import DPH
from rrins_mj.estimation.information import _layout, noise_std

__all__ = [
    "DEFAULT_MAX_ITER", "coarse_dcm", "encoder_dcm", "invariant_system", "jacobi_solve",
    "measurement_model", "paper_biases", "paper_group_dcm", "rotvec_to_dcm", "stationary_means",
]

#: Iteration cap of the iterative estimators (unless the caller sets one) and of the joint
#: maximum-likelihood solves that check other estimates.
DEFAULT_MAX_ITER = 30


def paper_biases(earth: Earth) -> tuple[np.ndarray, np.ndarray]:
    """The paper's simulated biases (docs/method.md §4).

    Returns
    -------
    accel_bias : ndarray, shape (4,)
        [1, 2, 3, 4] x 1e-4 g in m/s^2 (g = ``earth.gravity``).
    gyro_bias : ndarray, shape (4,)
        [0.01, 0.02, 0.03, 0.04] deg/h in rad/s.
    """
    return (np.array(paper.ACCEL_BIAS_1E4G) * 1e-4 * earth.gravity,
            np.array(paper.GYRO_BIAS_DPH) * DPH)


def paper_group_dcm(group: int) -> np.ndarray:
    """``C_bn`` of the two stops of a paper Tab. 2 group (1, 2 or 3), shape (2, 3, 3)."""
    try:
        deg = np.array(paper.TAB2_GROUPS_DEG[int(group)])
    except (KeyError, ValueError, TypeError):
        raise ConfigurationError(f"group={group!r}: the paper has groups 1, 2 and 3") from None
    return attitude_to_dcm(*np.radians(deg).T)


def stationary_means(C_bn, earth: Earth, axes=None, accel_bias=0.0, gyro_bias=0.0, *,
                     noise=None, rng: np.random.Generator | None = None,
                     n_runs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form per-stop means ``m_k = H C_nb_k v_n + b (+ noise of the mean)``.

    Exact for a stationary IMU with white noise: the mean of N samples of white noise of
    std sigma is Gaussian with std sigma / sqrt(N), so ``noise`` is that std.

    Parameters
    ----------
    C_bn : ndarray, shape (K, 3, 3)
        True ``C_bn`` of each stop.
    earth : Earth
    axes : (n, 3) array, SensorLayout, layout name or None (tetrahedron)
    accel_bias, gyro_bias : float or ndarray, shape (n,)
        m/s^2 and rad/s.
    noise : (sigma_f, sigma_w), optional
        Std of one stop's mean (m/s^2, rad/s), scalars, (n,) or (K, n). None: noise-free.
    rng : numpy.random.Generator, optional
        Required when ``noise`` is given.
    n_runs : int, optional
        Draw this many independent realisations (leading dimension M) at once.

    Returns
    -------
    f : ndarray, shape ([M,] K, n)
        Accelerometer means, m/s^2.
    w : ndarray, shape ([M,] K, n)
        Gyro means, rad/s.
    """
    C = np.asarray(C_bn, dtype=float)
    layout = _layout(axes)
    H, n = layout.H, layout.n
    C_nb = np.swapaxes(C, -1, -2)
    f = (H @ (C_nb @ earth.f_n)[..., None])[..., 0] + np.broadcast_to(accel_bias, (n,))
    w = (H @ (C_nb @ earth.omega_ie_n)[..., None])[..., 0] + np.broadcast_to(gyro_bias, (n,))
    if n_runs is not None:
        f = np.broadcast_to(f, (int(n_runs),) + f.shape).copy()
        w = np.broadcast_to(w, (int(n_runs),) + w.shape).copy()
    if noise is not None:
        if rng is None:
            raise ConfigurationError("stationary_means: noise given but no rng; pass "
                                     "rng=numpy.random.default_rng(seed)")
        std = noise_std(noise, C.shape[-3], n, earth)
        f = f + rng.standard_normal(f.shape) * std[..., :n]
        w = w + rng.standard_normal(w.shape) * std[..., n:]
    return f, w


def coarse_dcm(f, w, earth: Earth, axes=None) -> np.ndarray:
    """TRIAD coarse alignment of each stop from raw means (gravity first), ``C_bn``.

    ``Up = f_b / |f_b|``, East = (f_b x omega_b) normalised with the sign of ``g_b x omega_b``
    (paper eq. 25's East row), North = Up x East; body vectors by least squares ``H^+``.

    Parameters
    ----------
    f, w : ndarray, shape (..., n)
        Accelerometer (m/s^2) and gyro (rad/s) means.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    P = _layout(axes).pinv
    f_b = np.asarray(f, float) @ P.T
    w_b = np.asarray(w, float) @ P.T
    up = f_b / np.linalg.norm(f_b, axis=-1, keepdims=True)
    east = np.cross(w_b, f_b)       # = g_b x w_b with g_b = -f_b
    east = east / np.linalg.norm(east, axis=-1, keepdims=True)
    north = np.cross(up, east)
    return np.stack([east, north, up], axis=-2)


def rotvec_to_dcm(v) -> np.ndarray:
    """exp([v x]) for v (..., 3), Rodrigues."""
    v = np.asarray(v, float)
    t = np.linalg.norm(v, axis=-1)[..., None, None]
    K = skew(v)
    small = t < 1e-8
    ts = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t**2 / 6.0, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t**2 / 24.0, (1.0 - np.cos(ts)) / ts**2)
    return np.eye(3) + a * K + b * (K @ K)


def measurement_model(C, earth: Earth, H: np.ndarray) -> np.ndarray:
    """Noise- and bias-free readings ``[H C_nb f_n, H C_nb omega_ie_n]`` of attitudes ``C``.

    ``C`` (..., 3, 3) is ``C_bn``, ``H`` (n, 3) the sensor axes; returns (..., 2n) [m/s^2 |
    rad/s].
    """
    C_nb = np.swapaxes(C, -1, -2)
    f = (H @ (C_nb @ earth.f_n)[..., None])[..., 0]
    w = (H @ (C_nb @ earth.omega_ie_n)[..., None])[..., 0]
    return np.concatenate([f, w], axis=-1)


def jacobi_solve(S: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``S^-1 g`` for symmetric ``S`` (..., p, p), ``g`` (..., p), with Jacobi (diagonal)
    scaling first: the bias unknowns differ by ~1e5 in scale (m/s^2 and rad/s)."""
    d = np.sqrt(np.abs(np.diagonal(S, axis1=-2, axis2=-1)))
    d = np.where(d > 0, d, 1.0)
    Ss = S / d[..., :, None] / d[..., None, :]
    return np.linalg.solve(Ss, (g / d)[..., None])[..., 0] / d


def invariant_system(b, f, w, var, layout: SensorLayout, earth: Earth, Z=None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The invariant + parity equations of every stop at biases ``b`` (docs/method.md §6.3).

    Returns z (..., K, 3 + 2(n-3)), the information ``sum_k D_k^T W_k D_k`` (..., 2n, 2n),
    the gradient ``sum_k D_k^T W_k z_k`` and ``chi2 = sum_k z_k^T W_k z_k`` (...), with
    ``W_k = (D_k R_k D_k^T)^-1``, ``D_k = dz_k/dm_k`` and ``R_k = diag(var_k)``.
    """
    n = layout.n
    P = layout.pinv                                             # (3, n)
    V = layout.V                                                # (n - 3, n)
    g2, w2, gw = earth.gravity**2, earth.rate**2, earth.dot_f_omega
    if Z is None:
        Z = np.zeros(f.shape[:-1] + (n,))
    fa = f - b[..., None, :n]
    we = w - b[..., None, n:]
    u = fa @ P.T
    v = we @ P.T
    z = np.concatenate([np.stack([np.sum(u * u, -1) - g2, np.sum(v * v, -1) - w2,
                                  np.sum(u * v, -1) - gw], -1), fa @ V.T, we @ V.T], -1)
    uP, vP = u @ P, v @ P                                       # (..., K, n)
    Vb = np.broadcast_to(V, uP.shape[:-1] + V.shape)
    Zv = np.broadcast_to(0.0, Vb.shape)
    D = np.concatenate([
        np.stack([np.concatenate([2 * uP, Z], -1), np.concatenate([Z, 2 * vP], -1),
                  np.concatenate([vP, uP], -1)], -2),
        np.concatenate([Vb, Zv], -1), np.concatenate([Zv, Vb], -1)], -2)  # (..,K,3+2nv,2n)
    Sz = (D * var[..., None, :]) @ np.swapaxes(D, -1, -2)
    Wz = np.linalg.inv(Sz)
    DtW = np.swapaxes(D, -1, -2) @ Wz
    info = (DtW @ D).sum(-3)
    grad = (DtW @ z[..., None])[..., 0].sum(-2)
    chi2 = np.sum(z * (Wz @ z[..., None])[..., 0], axis=(-2, -1))
    return z, info, grad, chi2


def encoder_dcm(encoder=None, dcm_encoder=None, K: int | None = None) -> np.ndarray:
    """``Rz(q0) Rx(q1) Ry(q2)`` of encoder angles (K, 3) rad, or ``dcm_encoder`` (K, 3, 3)
    checked; shape (K, 3, 3)."""
    if encoder is not None:
        q = np.asarray(encoder, dtype=float)
        if q.shape[-1:] != (3,) or (K is not None and q.shape[-2] != K):
            raise ConfigurationError(f"encoder angles must have shape ({K}, 3) (outer, middle, "
                                     f"inner per stop, rad), got {q.shape}")
        return rot_z(q[..., 0]) @ rot_x(q[..., 1]) @ rot_y(q[..., 2])
    E = np.asarray(dcm_encoder, dtype=float)
    if E.shape[-2:] != (3, 3) or (K is not None and E.shape[-3] != K):
        raise ConfigurationError(f"dcm_encoder must have shape ({K}, 3, 3), got {E.shape}")
    return E
