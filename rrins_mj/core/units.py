"""Unit conversions used at the edges (TOML, CLI, reports). Inside the package all is SI.

The "g" of the units µg and 1e-4 g (accelerometer biases, noise, the TOML fields ``*_ug``,
every printed table and recorded ``*_ug`` value) is **standard gravity**, 9.80665 m/s^2
(:data:`G_UNIT_MPS2`; the CGPM's g_n): a fixed quantity, so one bias prints the same at every
site. It is not the site's gravity (:mod:`rrins_mj.core.earth`), which is what the
accelerometers feel at rest (9.80154 m/s^2 on the WGS-84 example, 9.8 in the paper). One µg
is :data:`UG`. The paper states its biases in its own g = 9.8 m/s^2
(:data:`rrins_mj.core.paper.GRAVITY_MPS2`); the reproduction of its tables (``rrins-mj
reproduce``, ``report.md``) prints them in that unit, and says so, so that they compare with
the published numbers digit for digit. A scenario file may quote its ``*_ug`` fields in
another g with ``errors.g_unit_mps2`` (the paper's examples do: 9.8).

White noise: a density ``N`` (angle random walk ARW in rad/sqrt(s), velocity random walk VRW
in m/s/sqrt(s)) and the per-sample standard deviation ``sigma`` of samples averaged over
``dt = 1 / rate_hz`` are related by ``N = sigma * sqrt(dt)`` (:func:`density_from_noise`,
:func:`noise_from_density`). Datasheets give ARW in deg/sqrt(h): 1 deg/sqrt(h) =
(pi / 180) / 60 rad/sqrt(s) (:func:`arw_to_deg_per_rt_h`, :func:`arw_from_deg_per_rt_h`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError

__all__ = [
    "DPH", "ARCSEC", "ARCMIN", "DEG", "G0", "G_UNIT_MPS2", "UG", "PPM", "SQRT_HOUR",
    "UNIT_LABELS", "unit_label", "positive_rate_hz", "noise_from_density",
    "density_from_noise", "arw_to_deg_per_rt_h", "arw_from_deg_per_rt_h",
    "vrw_to_m_s_per_rt_h", "vrw_from_m_s_per_rt_h",
]

#: One degree per hour, rad/s.
DPH = math.pi / 180.0 / 3600.0
#: One arc second, rad.
ARCSEC = math.pi / 180.0 / 3600.0
#: One arc minute, rad.
ARCMIN = math.pi / 180.0 / 60.0
#: One degree, rad.
DEG = math.pi / 180.0
#: Standard gravity, m/s^2 (for "g" units when the Earth model is not meant).
G0 = 9.80665
#: What "g" means in µg and 1e-4 g everywhere they are printed or read: standard gravity.
G_UNIT_MPS2 = G0
#: One µg (micro-g of standard gravity), m/s^2.
UG = 1e-6 * G_UNIT_MPS2
#: One part per million.
PPM = 1e-6
#: sqrt(hour), sqrt(s).
SQRT_HOUR = 60.0

#: The one printed spelling of each unit in tables, messages and reports, by the unit's name
#: in JSON keys and records (``accel_bias_ug``, ``"unit": "ug"``): µg, °/h, arcsec, ppm.
UNIT_LABELS = {"ug": "µg", "dph": "°/h", "deg/h": "°/h", "deg": "°", "arcsec": "arcsec",
               "ppm": "ppm", "mps2": "m/s²", "s": "s"}


def unit_label(name: str) -> str:
    """How the unit ``name`` (``"ug"``, ``"dph"``, ...) is printed (:data:`UNIT_LABELS`);
    other names as given."""
    return UNIT_LABELS.get(name, name)

#: One deg/sqrt(h) (angle random walk), rad/sqrt(s).
_RAD_RT_S_PER_DEG_RT_H = math.pi / 180.0 / 60.0


def positive_rate_hz(rate_hz: float) -> float:
    """A sample rate checked to be a finite positive number of Hz, as a float.

    Raises
    ------
    ConfigurationError
        Naming the value given.
    """
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigurationError(f"rate_hz must be a finite positive number of Hz, got {rate_hz!r}")
    return rate


def noise_from_density(density: ArrayLike, rate_hz: float) -> np.ndarray:
    """Per-sample white-noise standard deviation from a noise density.

    Parameters
    ----------
    density : float or array_like
        Noise density: ARW in rad/sqrt(s) or VRW in m/s/sqrt(s).
    rate_hz : float
        Output rate, Hz (samples averaged over ``dt = 1 / rate_hz``).

    Returns
    -------
    sigma : ndarray, the shape of ``density``
        ``density / sqrt(dt) = density * sqrt(rate_hz)``, rad/s or m/s^2.
    """
    return np.asarray(density, dtype=float) * math.sqrt(positive_rate_hz(rate_hz))


def density_from_noise(sigma: ArrayLike, rate_hz: float) -> np.ndarray:
    """Noise density from the per-sample white-noise standard deviation.

    Parameters
    ----------
    sigma : float or array_like
        Per-sample standard deviation at the output rate, rad/s or m/s^2.
    rate_hz : float
        Output rate, Hz.

    Returns
    -------
    density : ndarray, the shape of ``sigma``
        ``sigma * sqrt(dt)``: ARW in rad/sqrt(s) or VRW in m/s/sqrt(s).
    """
    return np.asarray(sigma, dtype=float) / math.sqrt(positive_rate_hz(rate_hz))


def arw_to_deg_per_rt_h(arw_rad_per_rt_s: ArrayLike) -> np.ndarray:
    """Angle random walk from rad/sqrt(s) to deg/sqrt(h) (multiply by 180/pi * 60)."""
    return np.asarray(arw_rad_per_rt_s, dtype=float) / _RAD_RT_S_PER_DEG_RT_H


def arw_from_deg_per_rt_h(arw_deg_per_rt_h: ArrayLike) -> np.ndarray:
    """Angle random walk from deg/sqrt(h) to rad/sqrt(s) (multiply by pi/180 / 60)."""
    return np.asarray(arw_deg_per_rt_h, dtype=float) * _RAD_RT_S_PER_DEG_RT_H


def vrw_to_m_s_per_rt_h(vrw_m_s_per_rt_s: ArrayLike) -> np.ndarray:
    """Velocity random walk from m/s/sqrt(s) to m/s/sqrt(h) (multiply by 60)."""
    return np.asarray(vrw_m_s_per_rt_s, dtype=float) * 60.0


def vrw_from_m_s_per_rt_h(vrw_m_s_per_rt_h: ArrayLike) -> np.ndarray:
    """Velocity random walk from m/s/sqrt(h) to m/s/sqrt(s) (divide by 60)."""
    return np.asarray(vrw_m_s_per_rt_h, dtype=float) / 60.0
