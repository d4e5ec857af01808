"""The gimbal's imperfections: what a real one has that the nominal model does not.

:class:`GimbalConfig` holds them (SI inside, arc seconds at the edges); the scenario's
``[gimbal]`` table reads into it, :class:`~rrins_mj.sim.physics.platform.Platform` builds its
MuJoCo model
from it, and :func:`rrins_mj.sim.simulate.apply_errors` applies its encoder errors. The default is
the nominal gimbal: orthogonal axes, exact encoders, a balanced IMU, the model's torque limits
and the sensor sites 5 cm from the IMU centre, so a scenario without ``[gimbal]`` runs exactly
as before.

Axis misalignment: the middle axis (nominally body x of the outer gimbal) is turned by
``middle_tilt_arcsec = (about y, about z)``, the inner axis (nominally y of the middle gimbal)
by ``inner_tilt_arcsec = (about x, about z)``; the true IMU attitude is then the product of
the three rotations about the true axes, while the encoders still read the joint angles.

Encoders: each reading is ``q + offset + noise`` (white, per sample, independent between
axes), then rounded to ``quantum`` (0: not quantised).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import SITE_RADIUS_M, SensorLayout, site_positions
from rrins_mj.core.textfmt import plain
from rrins_mj.core.units import ARCSEC

__all__ = ["SITE_RADIUS_M", "GimbalConfig", "stated_encoder_errors"]

#: Largest tilt, encoder offset, noise or quantum accepted, arcsec (one degree).
_MAX_ARCSEC = 3600.0
#: Largest accelerometer site coordinate accepted, mm (the site radius's limit, 0.5 m).
_MAX_SITE_MM = 500.0


def _vec(value: ArrayLike, n: int, what: str, *, lo: float = -math.inf,
         hi: float = math.inf) -> tuple[float, ...]:
    try:
        a = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    except (TypeError, ValueError):
        raise ConfigurationError(f"gimbal.{what} = {value!r}: give {n} numbers (or one for "
                                 "all)") from None
    if not np.all(np.isfinite(a)) or np.any(a < lo) or np.any(a > hi):
        raise ConfigurationError(f"gimbal.{what} = {value!r}: every value must be finite and "
                                 f"in [{lo:g}, {hi:g}]")
    return tuple(float(x) for x in a)


def _any_bool(x: object) -> bool:
    if isinstance(x, (list, tuple)):
        return any(_any_bool(v) for v in x)
    return isinstance(x, (bool, np.bool_))


def _sites(value: object) -> tuple[tuple[float, ...], ...]:
    """``accel_sites_mm`` checked: (n, 3) finite positions within 500 mm, as tuples."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 1 or _any_bool(value):
        raise ConfigurationError(f"gimbal.accel_sites_mm = {plain(value)}: give one [x, y, z] "
                                 "row per accelerometer, mm")
    if not np.all(np.isfinite(a)) or np.any(np.abs(a) > _MAX_SITE_MM):
        raise ConfigurationError(f"gimbal.accel_sites_mm = {plain(value)}: every coordinate "
                                 f"must be finite and in [-{_MAX_SITE_MM:g}, {_MAX_SITE_MM:g}] mm")
    return tuple(tuple(float(x) for x in row) for row in a)


@dataclass(frozen=True)
class GimbalConfig:
    """Imperfections of the gimbal and its IMU mounting (module docstring).

    Parameters
    ----------
    middle_tilt_arcsec : (2,) float
        Tilt of the middle axis about the outer gimbal's y and z, arcsec (each at most
        3600 in magnitude).
    inner_tilt_arcsec : (2,) float
        Tilt of the inner axis about the middle gimbal's x and z, arcsec.
    encoder_offset_arcsec, encoder_noise_arcsec, encoder_quantum_arcsec : (3,) float
        Per joint (outer, middle, inner): constant offset, white-noise std per sample, and
        resolution of the encoder readings, arcsec (noise and quantum >= 0).
    imbalance_kgm : (3,) float
        First moment of mass of the IMU that gravity compensation does not cancel, in the IMU
        body frame, kg m (e.g. 1 g at 1 mm along x: ``[1e-6, 0, 0]``); at most 0.01 in magnitude.
    torque_limit_nm : (3,) float or None
        Peak servo torque of the outer, middle and inner motors, N m; None: the model's
        (20, 12, 6).
    site_radius_m : float
        Distance of each sensor site from the IMU centre along its sensing axis, m (0: all
        sensors at the centre, no lever arms between them).
    accel_sites_mm : (n, 3) float or None
        Position of each accelerometer's proof mass in the IMU body frame, mm (one row of
        x, y, z per sensor, each at most 500 in magnitude): the size effect a calibration
        estimates. None:
        ``site_radius_m`` along each sensing axis. The gyros read the same rate anywhere on
        the IMU.
    """

    middle_tilt_arcsec: tuple[float, ...] = (0.0, 0.0)
    inner_tilt_arcsec: tuple[float, ...] = (0.0, 0.0)
    encoder_offset_arcsec: tuple[float, ...] = (0.0, 0.0, 0.0)
    encoder_noise_arcsec: tuple[float, ...] = (0.0, 0.0, 0.0)
    encoder_quantum_arcsec: tuple[float, ...] = (0.0, 0.0, 0.0)
    imbalance_kgm: tuple[float, ...] = (0.0, 0.0, 0.0)
    torque_limit_nm: tuple[float, ...] | None = None
    site_radius_m: float = SITE_RADIUS_M
    accel_sites_mm: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "middle_tilt_arcsec", _vec(self.middle_tilt_arcsec, 2, "middle_tilt_arcsec",
                                           lo=-_MAX_ARCSEC, hi=_MAX_ARCSEC))
        s(self, "inner_tilt_arcsec", _vec(self.inner_tilt_arcsec, 2, "inner_tilt_arcsec",
                                          lo=-_MAX_ARCSEC, hi=_MAX_ARCSEC))
        s(self, "encoder_offset_arcsec", _vec(self.encoder_offset_arcsec, 3,
                                              "encoder_offset_arcsec", lo=-_MAX_ARCSEC,
                                              hi=_MAX_ARCSEC))
        s(self, "encoder_noise_arcsec", _vec(self.encoder_noise_arcsec, 3,
                                             "encoder_noise_arcsec", lo=0, hi=_MAX_ARCSEC))
        s(self, "encoder_quantum_arcsec", _vec(self.encoder_quantum_arcsec, 3,
                                               "encoder_quantum_arcsec", lo=0, hi=_MAX_ARCSEC))
        s(self, "imbalance_kgm", _vec(self.imbalance_kgm, 3, "imbalance_kgm", lo=-0.01,
                                      hi=0.01))
        if self.torque_limit_nm is not None:
            s(self, "torque_limit_nm", _vec(self.torque_limit_nm, 3, "torque_limit_nm",
                                            lo=1e-3, hi=1e4))
        r = self.site_radius_m
        if isinstance(r, bool) or not isinstance(r, (int, float, np.floating)) or \
                not math.isfinite(r) or not 0 <= r <= 0.5:
            raise ConfigurationError(f"gimbal.site_radius_m = {r!r}: give a distance in "
                                     "[0, 0.5] m")
        s(self, "site_radius_m", float(r))
        if self.accel_sites_mm is not None:
            s(self, "accel_sites_mm", _sites(self.accel_sites_mm))

    # ------------------------------------------------------------------ views
    @property
    def nominal(self) -> bool:
        """True for the nominal gimbal (every field at its default)."""
        return self == GimbalConfig()

    @property
    def misaligned(self) -> bool:
        """True when a gimbal axis is tilted."""
        return any(self.middle_tilt_arcsec) or any(self.inner_tilt_arcsec)

    @property
    def encoder_errors(self) -> bool:
        """True when the encoders are not exact."""
        return any(self.encoder_offset_arcsec) or any(self.encoder_noise_arcsec) or \
            any(self.encoder_quantum_arcsec)

    def sites_m(self, layout: SensorLayout) -> np.ndarray:
        """The accelerometer sites of ``layout`` on this gimbal's IMU, body frame, m, (n, 3).

        ``accel_sites_mm`` when given, else ``site_radius_m`` along each sensing axis.

        Raises
        ------
        ConfigurationError
            ``accel_sites_mm`` has a row count other than the layout's sensors.
        """
        if self.accel_sites_mm is None:
            return site_positions(layout, self.site_radius_m)
        sites = np.array(self.accel_sites_mm, dtype=float) * 1e-3
        if sites.shape[0] != layout.n:
            raise ConfigurationError(
                f"gimbal.accel_sites_mm has {sites.shape[0]} rows but the layout has "
                f"{layout.n} accelerometers: give one [x, y, z] row (mm) per sensor")
        return sites

    def joint_axes(self) -> np.ndarray:
        """Unit axes of the outer, middle and inner joints in their parent frames, (3, 3)."""
        my, mz = (a * ARCSEC for a in self.middle_tilt_arcsec)
        ix, iz = (a * ARCSEC for a in self.inner_tilt_arcsec)
        middle = np.array([math.cos(my) * math.cos(mz), math.sin(mz), -math.sin(my)])
        inner = np.array([-math.sin(iz), math.cos(ix) * math.cos(iz), math.sin(ix)])
        return np.stack([np.array([0.0, 0.0, 1.0]), middle / np.linalg.norm(middle),
                         inner / np.linalg.norm(inner)])

    def measured_encoder(self, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Encoder readings of true joint angles ``q`` (N, 3), rad: offset, noise, quantum.

        Draws ``N x 3`` standard normals from ``rng`` when there is noise (none otherwise).
        """
        q = np.asarray(q, dtype=float)
        out = q + np.asarray(self.encoder_offset_arcsec) * ARCSEC
        noise = np.asarray(self.encoder_noise_arcsec) * ARCSEC
        if np.any(noise):
            out = out + rng.standard_normal(q.shape) * noise
        quantum = np.asarray(self.encoder_quantum_arcsec) * ARCSEC
        if np.any(quantum):
            qq = np.where(quantum > 0, quantum, 1.0)
            out = np.where(quantum > 0, np.round(out / qq) * qq, out)
        return out

    # ------------------------------------------------------------------ (de)serialise
    def to_dict(self) -> dict[str, Any]:
        """The ``[gimbal]`` table: only the fields that differ from the nominal gimbal."""
        nominal = GimbalConfig()
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v != getattr(nominal, f.name):
                out[f.name] = [list(x) if isinstance(x, tuple) else x for x in v] \
                    if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GimbalConfig:
        """Inverse of :meth:`to_dict` (raises ConfigurationError naming a bad key)."""
        if not isinstance(d, dict):
            raise ConfigurationError(f"gimbal must be a table, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ConfigurationError(f"gimbal: unknown key(s) {bad}; allowed: {sorted(known)}")
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                                  for k, v in d.items()}
        return cls(**fields)


def stated_encoder_errors(meta: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """The encoder noise and quantum a simulated log states, per joint, rad, or None.

    A log that ``rrins-mj simulate`` wrote carries its scenario (``meta["scenario"]``): its
    ``[gimbal]`` table's ``encoder_noise_arcsec`` and ``encoder_quantum_arcsec`` (outer,
    middle, inner), zero when the table or the key is absent (exact encoders). A log without
    a scenario (a recorded one) states nothing: None.

    Returns
    -------
    (noise (3,), quantum (3,)) or None
        White-noise std per sample and resolution of each joint's readings, rad.
    """
    scenario = meta.get("scenario") if isinstance(meta, dict) else None
    if not isinstance(scenario, dict):
        return None
    gim = scenario.get("gimbal") or {}
    try:
        noise = np.broadcast_to(np.asarray(gim.get("encoder_noise_arcsec", 0.0), float), (3,))
        quantum = np.broadcast_to(np.asarray(gim.get("encoder_quantum_arcsec", 0.0), float),
                                  (3,))
    except (AttributeError, TypeError, ValueError):
        return None
    if not (np.all(np.isfinite(noise)) and np.all(np.isfinite(quantum))):
        return None
    return noise * ARCSEC, quantum * ARCSEC
