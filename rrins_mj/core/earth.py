"""The Earth model: latitude, gravity magnitude and Earth rate at the site.

The same :class:`Earth` feeds the simulator (MuJoCo ``opt.gravity`` and the analytic Earth
rate added to each gyro) and the estimators (the invariant equations need the true g and L).
Deliberately mismatching the two is a supported study (docs/method.md §6.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core import paper as _paper  # the classes have a paper() constructor
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.textfmt import plain
from rrins_mj.core.units import DPH

__all__ = [
    "WGS84_RATE", "WGS84_A", "WGS84_F", "WGS84_GAMMA_E", "WGS84_K", "WGS84_E2", "WGS84_M",
    "NORMAL_GRAVITY_HEIGHTS_M", "normal_gravity", "check_height", "radii", "C_en", "Earth",
]

#: WGS-84 Earth rotation rate, rad/s.
WGS84_RATE = 7.2921151467e-5
#: WGS-84 semi-major axis, m.
WGS84_A = 6378137.0
#: WGS-84 flattening.
WGS84_F = 1.0 / 298.257223563
#: WGS-84 normal gravity at the equator, m/s^2.
WGS84_GAMMA_E = 9.7803253359
#: Somigliana constant k = (b gamma_p) / (a gamma_e) - 1.
WGS84_K = 0.00193185265241
#: First eccentricity squared.
WGS84_E2 = 0.00669437999013
#: m = omega^2 a^2 b / GM.
WGS84_M = 0.00344978650684
#: Heights above the ellipsoid for which :func:`normal_gravity` is used, m: from the deepest
#: land and sea floor (-10 km) to the edge of space (100 km). The second-order height
#: correction is a Taylor series in h / a; at 100 km its truncation is ~1.5e-5 g and it grows
#: as (h / a)^3, so far outside this range the number is meaningless (at 1e9 m it gives
#: 7e5 m/s^2).
NORMAL_GRAVITY_HEIGHTS_M = (-1.0e4, 1.0e5)


def normal_gravity(latitude: float, height_m: float = 0.0) -> float:
    """WGS-84 normal gravity (Somigliana, second-order height correction), m/s^2.

    Parameters
    ----------
    latitude : float
        Geodetic latitude, rad.
    height_m : float
        Height above the ellipsoid, m. The formula holds within
        :data:`NORMAL_GRAVITY_HEIGHTS_M`; it is not checked here (a navigation's free vertical
        channel may stray beyond it), :meth:`Earth.wgs84` and the site options refuse heights
        outside it (:func:`check_height`).
    """
    s2 = math.sin(latitude) ** 2
    gamma = WGS84_GAMMA_E * (1.0 + WGS84_K * s2) / math.sqrt(1.0 - WGS84_E2 * s2)
    h = height_m
    return gamma * (1.0 - 2.0 / WGS84_A * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * s2) * h
                    + 3.0 * h * h / WGS84_A**2)


def check_height(height_m: float, what: str = "height_m") -> float:
    """``height_m`` as a float, refused outside :data:`NORMAL_GRAVITY_HEIGHTS_M` (m).

    Raises
    ------
    ConfigurationError
        Naming ``what``, the value and the range of the normal-gravity formula.
    """
    lo, hi = NORMAL_GRAVITY_HEIGHTS_M
    try:
        h = float(height_m)
    except (TypeError, ValueError):
        h = math.nan
    if not lo <= h <= hi:
        raise ConfigurationError(
            f"{what} = {h:g} m is outside [{lo:g}, {hi:g}] m, the heights for which the WGS-84 "
            "normal-gravity formula (second-order height correction) holds")
    return h


@overload
def radii(latitude: float) -> tuple[float, float]: ...


@overload
def radii(latitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def radii(latitude: float | np.ndarray) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
    """WGS-84 meridian and transverse (prime-vertical) radii of curvature ``(R_N, R_E)``, m
    (floats, or arrays of the shape of an array ``latitude``).

    ``R_N = a (1 - e^2) / (1 - e^2 sin^2 L)^1.5``, ``R_E = a / sqrt(1 - e^2 sin^2 L)``
    (``latitude`` L in rad).
    """
    if isinstance(latitude, np.ndarray):       # arrays element-wise; scalars at math speed
        w_a = 1.0 - WGS84_E2 * np.sin(latitude) ** 2
        r_e_a = WGS84_A / np.sqrt(w_a)
        return r_e_a * (1.0 - WGS84_E2) / w_a, r_e_a
    w = 1.0 - WGS84_E2 * math.sin(latitude) ** 2
    r_e = WGS84_A / math.sqrt(w)
    return r_e * (1.0 - WGS84_E2) / w, r_e


def C_en(latitude: ArrayLike, longitude: ArrayLike) -> np.ndarray:
    """``C_en``: Earth-fixed (ECEF) components to local East-North-Up, shape (..., 3, 3).

    Parameters
    ----------
    latitude, longitude : float or ndarray, shape (...)
        Geodetic latitude and longitude, rad.
    """
    la, lo = np.asarray(latitude, float), np.asarray(longitude, float)
    sL, cL, sl, cl = np.sin(la), np.cos(la), np.sin(lo), np.cos(lo)
    out = np.zeros(la.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1] = -sl, cl
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = -sL * cl, -sL * sl, cL
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = cL * cl, cL * sl, sL
    return out


@dataclass(frozen=True)
class Earth:
    """Local Earth model in the East-North-Up navigation frame.

    Parameters
    ----------
    latitude : float
        Geodetic latitude L, rad, in [-pi/2, pi/2].
    gravity : float
        Local gravity magnitude g, m/s^2 (> 0).
    rate : float
        Earth rotation rate omega_ie, rad/s (>= 0).
    name : str
        A label for reports ("paper", "wgs84", "custom").
    height_m : float or None
        Height above the WGS-84 ellipsoid the gravity was computed for, m (set by
        :meth:`wgs84`; None otherwise).

    Notes
    -----
    ``f_n = [0, 0, g]`` is the specific force a stationary IMU senses (up);
    ``omega_ie_n = [0, omega_ie cos L, omega_ie sin L]`` is the Earth rate in ENU.
    """

    latitude: float
    gravity: float
    rate: float
    name: str = "custom"
    height_m: float | None = None

    def __post_init__(self) -> None:
        for field, value in (("latitude", self.latitude), ("gravity", self.gravity),
                             ("rate", self.rate)):
            if not np.isfinite(value):
                raise ConfigurationError(f"Earth.{field}={plain(value)} must be a finite number")
        if abs(self.latitude) > math.pi / 2 + 1e-12:
            raise ConfigurationError(
                f"Earth.latitude={plain(self.latitude)} rad is outside [-pi/2, pi/2]; "
                "give latitude in radians (Earth.from_degrees takes degrees)")
        if self.gravity <= 0:
            raise ConfigurationError(f"Earth.gravity={plain(self.gravity)} m/s^2 must be > 0")
        if self.rate < 0:
            raise ConfigurationError(f"Earth.rate={plain(self.rate)} rad/s must be >= 0")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls) -> Earth:
        """The paper's simulation site: g, omega_ie and L of :mod:`rrins_mj.core.paper`
        (``GRAVITY_MPS2``, ``EARTH_RATE_DPH``, ``LATITUDE_DEG``)."""
        return cls(latitude=math.radians(_paper.LATITUDE_DEG), gravity=_paper.GRAVITY_MPS2,
                   rate=_paper.EARTH_RATE_DPH * DPH, name="paper")

    @classmethod
    def wgs84(cls, latitude_deg: float, height_m: float = 0.0) -> Earth:
        """WGS-84 normal gravity (Somigliana, with the second-order height correction).

        Parameters
        ----------
        latitude_deg : float
            Geodetic latitude, degrees.
        height_m : float
            Height above the ellipsoid, m, within :data:`NORMAL_GRAVITY_HEIGHTS_M`
            (-10 km to 100 km).

        Returns
        -------
        Earth
            With ``rate = 7.2921151467e-5`` rad/s.

        Raises
        ------
        ConfigurationError
            A latitude outside [-90, 90] deg or a height outside the formula's range.
        """
        if not -90.0 <= latitude_deg <= 90.0:
            raise ConfigurationError(
                f"latitude_deg = {latitude_deg} is outside [-90, 90] degrees")
        phi = math.radians(latitude_deg)
        h = check_height(height_m)
        return cls(latitude=phi, gravity=normal_gravity(phi, h), rate=WGS84_RATE, name="wgs84",
                   height_m=h)

    @classmethod
    def from_degrees(cls, latitude_deg: float, gravity: float = _paper.GRAVITY_MPS2,
                     rate_dph: float = _paper.EARTH_RATE_DPH, name: str = "custom") -> Earth:
        """Build from latitude in degrees and Earth rate in deg/h."""
        return cls(latitude=math.radians(latitude_deg), gravity=float(gravity),
                   rate=float(rate_dph) * DPH, name=name)

    # ------------------------------------------------------------------ vectors
    @property
    def latitude_deg(self) -> float:
        """Latitude, degrees."""
        return math.degrees(self.latitude)

    @property
    def f_n(self) -> np.ndarray:
        """Specific force of a stationary IMU in ENU, shape (3,), m/s^2."""
        return np.array([0.0, 0.0, self.gravity])

    @property
    def g_n(self) -> np.ndarray:
        """Gravity vector in ENU, shape (3,), m/s^2 (points down)."""
        return np.array([0.0, 0.0, -self.gravity])

    @property
    def omega_ie_n(self) -> np.ndarray:
        """Earth rate in ENU, shape (3,), rad/s."""
        return np.array([0.0, self.rate * math.cos(self.latitude),
                         self.rate * math.sin(self.latitude)])

    @property
    def dot_f_omega(self) -> float:
        """Invariant dot product f^n . omega_ie^n = g omega_ie sin L, m rad / s^3."""
        return self.gravity * self.rate * math.sin(self.latitude)

    def to_dict(self) -> dict:
        """Plain-number description (SI) for JSON reports; :meth:`from_dict` reads it back."""
        d = {"name": self.name, "latitude_rad": self.latitude, "latitude_deg": self.latitude_deg,
             "gravity_mps2": self.gravity, "rate_radps": self.rate,
             "rate_dph": self.rate / DPH}
        if self.height_m is not None:
            d["height_m"] = self.height_m
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Earth:
        """The Earth of :meth:`to_dict` (SI keys ``latitude_rad``, ``gravity_mps2``,
        ``rate_radps``; ``name`` and ``height_m`` optional).

        Raises
        ------
        ConfigurationError
            When a key is missing or a value is not a finite number in range.
        """
        if not isinstance(d, dict):
            raise ConfigurationError(f"an Earth description must be a dict, got "
                                     f"{type(d).__name__}")
        missing = [k for k in ("latitude_rad", "gravity_mps2", "rate_radps") if k not in d]
        if missing:
            raise ConfigurationError(f"the Earth description lacks {', '.join(missing)} "
                                     "(SI: rad, m/s^2, rad/s)")
        vals = {}
        for k in ("latitude_rad", "gravity_mps2", "rate_radps"):
            v = d[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigurationError(f"Earth {k} = {plain(v)} is not a number")
            vals[k] = float(v)
        h = d.get("height_m")
        if h is not None and (isinstance(h, bool) or not isinstance(h, (int, float))):
            raise ConfigurationError(f"Earth height_m = {plain(h)} is not a number")
        return cls(vals["latitude_rad"], vals["gravity_mps2"], vals["rate_radps"],
                   name=str(d.get("name", "custom")), height_m=None if h is None else float(h))
