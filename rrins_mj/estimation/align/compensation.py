"""What bias compensation buys the analytic alignment, per position (noise-free).

:func:`compensation_improvement` aligns closed-form stationary means at each position (by
default the paper's Tab. 4) once uncompensated and once compensated with an imperfect bias
estimate (by default Tab. 3 Group 1's) and compares both with the truth (docs/method.md §6.1).
"""

from __future__ import annotations

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_error, attitude_to_dcm
from rrins_mj.core.units import ARCSEC, DPH
from rrins_mj.estimation.align.alignment import (
    TAB4_POSITIONS_DEG,
    _layout,
    _selection_matrix,
    align,
)

__all__ = ["compensation_improvement"]


def _stationary_means(C_bn, earth, H, accel_bias, gyro_bias):
    """Closed-form stationary means m = H C_nb v_n + b, shapes (..., n)."""
    C_nb = np.swapaxes(np.asarray(C_bn, float), -1, -2)
    f = (H @ C_nb @ earth.f_n) + accel_bias
    w = (H @ C_nb @ earth.omega_ie_n) + gyro_bias
    return f, w


def compensation_improvement(positions_deg=None, *, earth=None, axes=None, sensors=None,
                             accel_bias=None, gyro_bias=None, accel_estimate=None,
                             gyro_estimate=None, residual_fraction=None,
                             orthonormalization="triad") -> dict:
    """Alignment error per position without and with bias compensation (noise-free).

    Runs :func:`align` on closed-form stationary means at each position, once uncompensated
    and once compensated with an imperfect estimate, and compares with the truth.

    Parameters
    ----------
    positions_deg : array_like, shape (P, 3) or None
        [roll, pitch, heading] in degrees (default: Tab. 4).
    earth : Earth or None
        Default :meth:`Earth.paper`.
    axes, sensors, orthonormalization
        As for :func:`align`.
    accel_bias, gyro_bias : ndarray, shape (n,) or None
        True biases, m/s^2 and rad/s (default: the paper's, [1, 2, 3, 4] 1e-4 g with g = 9.8
        and [0.01, 0.02, 0.03, 0.04] deg/h).
    accel_estimate, gyro_estimate : ndarray, shape (n,) or None
        Bias estimates used for compensation (default: Tab. 3 Group 1's estimates).
    residual_fraction : float or None
        If given, the estimate is ``(1 - residual_fraction) * bias`` instead.

    Returns
    -------
    dict
        ``positions_deg`` (P, 3); ``uncompensated_arcsec`` and ``compensated_arcsec``
        (P, 3) phi (E, N, U) in arcsec; ``uncompensated_norm_arcsec``,
        ``compensated_norm_arcsec``, ``ratio`` (P,) = ``|phi_unc| / |phi_comp|``;
        ``heading_ratio`` (P,) = ``|phi_U,unc| / |phi_U,comp|``; ``sensors``.
    """
    earth = Earth.paper() if earth is None else earth
    layout = _layout(axes)
    pos = TAB4_POSITIONS_DEG if positions_deg is None else np.asarray(positions_deg, float)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ConfigurationError(f"positions_deg must have shape (P, 3), got {pos.shape}")
    g0 = paper.GRAVITY_MPS2
    acc_unit, gyr_unit = 1e-4 * g0, DPH
    if accel_bias is None:
        accel_bias = np.array([1.0, 2.0, 3.0, 4.0]) * acc_unit
    if gyro_bias is None:
        gyro_bias = np.array([0.01, 0.02, 0.03, 0.04]) * gyr_unit
    accel_bias = np.asarray(accel_bias, float)
    gyro_bias = np.asarray(gyro_bias, float)
    if residual_fraction is not None:
        accel_estimate = (1.0 - residual_fraction) * accel_bias
        gyro_estimate = (1.0 - residual_fraction) * gyro_bias
    if accel_estimate is None:
        accel_estimate = np.array(paper.TAB3_ESTIMATES[1][0]) * acc_unit
    if gyro_estimate is None:
        gyro_estimate = np.array(paper.TAB3_ESTIMATES[1][1]) * gyr_unit
    r = np.radians(pos)
    C = attitude_to_dcm(r[:, 0], r[:, 1], r[:, 2])
    f, w = _stationary_means(C, earth, layout.H, accel_bias, gyro_bias)
    unc = attitude_error(align(f, w, earth=earth, axes=layout, sensors=sensors,
                               orthonormalization=orthonormalization).dcm, C)
    comp = attitude_error(align(f, w, earth=earth, axes=layout, sensors=sensors,
                                bias=(accel_estimate, gyro_estimate),
                                orthonormalization=orthonormalization).dcm, C)
    nu = np.linalg.norm(unc, axis=1)
    nc = np.linalg.norm(comp, axis=1)
    used = _selection_matrix(layout, sensors)[1]
    return {
        "positions_deg": pos.tolist(),
        "sensors": list(used),
        "uncompensated_arcsec": (unc / ARCSEC).tolist(),
        "compensated_arcsec": (comp / ARCSEC).tolist(),
        "uncompensated_norm_arcsec": (nu / ARCSEC).tolist(),
        "compensated_norm_arcsec": (nc / ARCSEC).tolist(),
        "ratio": (nu / np.maximum(nc, 1e-300)).tolist(),
        "heading_ratio": (np.abs(unc[:, 2]) / np.maximum(np.abs(comp[:, 2]), 1e-300)).tolist(),
    }
