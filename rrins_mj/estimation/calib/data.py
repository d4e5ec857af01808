"""What the calibration estimator takes: stop means, encoder attitudes, slew increments.

:class:`CalibData` holds one data set or M of them (leading dimensions), checked, SI; its
:meth:`CalibData.geometry` is what the model (:mod:`rrins_mj.estimation.calib.model`) needs
besides the parameters, and :meth:`CalibData.readings` the reading vector it fits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.estimation.calib.model import AccelSegments, CalibGeometry

__all__ = ["CalibData"]

_NONE: Any = None  # slew fields not given: no slews (stored as empty arrays)


def _array(value: ArrayLike | None, name: str, tail: tuple[int, ...]) -> np.ndarray:
    a = np.array(value if value is not None else np.zeros(tail), dtype=float)
    if a.shape[a.ndim - len(tail):] != tail or a.ndim < len(tail):
        raise ConfigurationError(f"CalibData.{name} must have shape (..., "
                                 f"{', '.join(map(str, tail))}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigurationError(f"CalibData.{name} has a non-finite value")
    return a


@dataclass(frozen=True, eq=False)
class CalibData:
    """Stop means and slew increments of a calibration schedule, SI (one or M data sets).

    Parameters
    ----------
    layout : SensorLayout, str or array_like
        The nominal sensing axes (n of each kind).
    earth : Earth
        Gravity and Earth rate at the site (the scale factors are relative to them).
    f, w : array_like, shape (..., K, n)
        Accelerometer (m/s^2) and gyro (rad/s) means of each stop.
    std : array_like, shape (K, 2n)
        Standard deviation of each stop mean [accel | gyro] (white noise: per-sample std
        over sqrt(N_k)).
    encoder_dcm : array_like, shape (..., K, 3, 3)
        Each stop's attitude relative to the base from the gimbal encoders, ``E_k``
        (``C_bn_k = C_base E_k``): for joint angles q (K, 3),
        ``rrins_mj.estimation.bias.model.encoder_dcm(encoder=q)``.
    slew_start : array_like of int, shape (J,), optional
        The stop each measured slew starts from (it ends at the next stop); default none.
    slew_dtheta : array_like, shape (..., J, n)
        Gyro increments through each slew (the integrated outputs), rad.
    slew_rotvec : array_like, shape (..., J, 3)
        Each slew's rotation vector from the encoders, body frame of its start, rad.
    slew_weight : array_like, shape (..., J, 3, 3)
        Each slew's Earth-rate weight ``W_j = int R_j(t)^T dt``, s
        (:func:`rrins_mj.motion.calib_schedule.slew_earth_weight`).
    slew_duration : array_like, shape (J,)
        s.
    slew_std : array_like, shape (J, n)
        Standard deviation of each increment, rad (white noise: ARW sqrt(T_j)).
    accel_segments : AccelSegments, optional
        The half slews the accelerometer increments are read over (S of them; the full
        model's lever arms and time offset are seen through them). Default: not measured.
    slew_dvel : array_like, shape (..., S, n)
        Accelerometer increments through each half slew (the integrated outputs), m/s.
    slew_dvel_std : array_like, shape (S, n)
        Standard deviation of each accelerometer increment, m/s.
    """

    layout: SensorLayout
    earth: Earth
    f: np.ndarray
    w: np.ndarray
    std: np.ndarray
    encoder_dcm: np.ndarray
    slew_start: np.ndarray = _NONE
    slew_dtheta: np.ndarray = _NONE
    slew_rotvec: np.ndarray = _NONE
    slew_weight: np.ndarray = _NONE
    slew_duration: np.ndarray = _NONE
    slew_std: np.ndarray = _NONE
    accel_segments: AccelSegments | None = None
    slew_dvel: np.ndarray = _NONE
    slew_dvel_std: np.ndarray = _NONE

    def __post_init__(self) -> None:
        layout = get_layout(self.layout)
        n = layout.n
        f = _array(self.f, "f", (n,))
        K = f.shape[-2] if f.ndim >= 2 else 0
        if K < 1:
            raise ConfigurationError(f"CalibData.f must have shape (..., K, {n}), got {f.shape}")
        w = _array(self.w, "w", (K, n))
        std = _array(self.std, "std", (K, 2 * n))
        if std.ndim != 2 or np.any(std <= 0):
            raise ConfigurationError("CalibData.std must be (K, 2n) and > 0")
        E = _array(self.encoder_dcm, "encoder_dcm", (K, 3, 3))
        start = np.array([] if self.slew_start is None else self.slew_start, dtype=int)
        J = start.size
        if start.ndim != 1 or np.any(start < 0) or np.any(start > K - 2):
            raise ConfigurationError(f"CalibData.slew_start must be stop indices 0..{K - 2}, "
                                     f"one per slew, got {start.tolist()}")
        vals = {"f": f, "w": w, "std": std, "encoder_dcm": E, "slew_start": start,
                "slew_dtheta": _array(self.slew_dtheta, "slew_dtheta", (J, n)),
                "slew_rotvec": _array(self.slew_rotvec, "slew_rotvec", (J, 3)),
                "slew_weight": _array(self.slew_weight, "slew_weight", (J, 3, 3)),
                "slew_duration": _array(self.slew_duration, "slew_duration", (J,)),
                "slew_std": _array(self.slew_std if J else np.ones((0, n)), "slew_std", (J, n))}
        if J and (np.any(vals["slew_std"] <= 0) or np.any(vals["slew_duration"] <= 0)):
            raise ConfigurationError("CalibData.slew_std and slew_duration must be > 0")
        accel = (self.accel_segments, self.slew_dvel, self.slew_dvel_std)
        if any(a is not None for a in accel):
            seg = self.accel_segments
            if seg is None or self.slew_dvel is None or self.slew_dvel_std is None:
                raise ConfigurationError("CalibData: give accel_segments, slew_dvel and "
                                         "slew_dvel_std together")
            if seg.S and (np.any(seg.start < 0) or np.any(seg.start > K - 2)):
                raise ConfigurationError("CalibData.accel_segments.start must be stop indices "
                                         f"0..{K - 2}")
            vals.update(slew_dvel=_array(self.slew_dvel, "slew_dvel", (seg.S, n)),
                        slew_dvel_std=_array(self.slew_dvel_std, "slew_dvel_std", (seg.S, n)))
            if seg.S and np.any(vals["slew_dvel_std"] <= 0):
                raise ConfigurationError("CalibData.slew_dvel_std must be > 0")
        object.__setattr__(self, "layout", layout)
        for k, v in vals.items():
            object.__setattr__(self, k, v)

    @property
    def has_accel_slews(self) -> bool:
        """Whether the accelerometer increments through the slews were measured."""
        return self.accel_segments is not None

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The leading dimensions (M data sets), () for one."""
        return tuple(np.broadcast_shapes(self.f.shape[:-2], self.w.shape[:-2],
                                         self.encoder_dcm.shape[:-3],
                                         np.shape(self.slew_dtheta)[:-2],
                                         np.shape(self.slew_dvel)[:-2]
                                         if self.has_accel_slews else ()))

    def _accel(self, accel_slews: bool) -> bool:
        if accel_slews and not self.has_accel_slews:
            raise ConfigurationError("the lever arms and the time offset are seen through the "
                                     "accelerometer increments of the slews, and these data "
                                     "have none (slew_dvel)")
        return accel_slews

    def geometry(self, accel_slews: bool = False) -> CalibGeometry:
        """The model's inputs besides the parameters (:class:`CalibGeometry`), with the
        accelerometer increments' when ``accel_slews``."""
        use = self._accel(accel_slews)
        return CalibGeometry(self.layout.H, np.asarray(self.earth.f_n, float),
                             np.asarray(self.earth.omega_ie_n, float), self.encoder_dcm,
                             np.asarray(self.slew_start), np.asarray(self.slew_rotvec),
                             np.asarray(self.slew_weight), np.asarray(self.slew_duration),
                             self.accel_segments if use else None)

    def readings(self, accel_slews: bool = False) -> np.ndarray:
        """The reading vector: per stop [f_k, w_k], then the slews' gyro increments and
        (``accel_slews``) their accelerometer increments, (..., Nz)."""
        shape = self.batch_shape
        n, J = self.layout.n, len(self.slew_start)
        S = 0 if self.accel_segments is None else self.accel_segments.S
        stops = np.concatenate(np.broadcast_arrays(self.f, self.w), axis=-1)
        stops = np.broadcast_to(stops, shape + stops.shape[-2:]).reshape(shape + (-1,))
        parts = [stops, np.broadcast_to(np.asarray(self.slew_dtheta),
                                        shape + (J, n)).reshape(shape + (-1,))]
        if self._accel(accel_slews):
            parts.append(np.broadcast_to(np.asarray(self.slew_dvel),
                                         shape + (S, n)).reshape(shape + (-1,)))
        return np.concatenate(parts, axis=-1)

    def variance(self, accel_slews: bool = False) -> np.ndarray:
        """Variance of each reading (white noise), shape (Nz,)."""
        parts = [self.std.reshape(-1), np.asarray(self.slew_std).reshape(-1)]
        if self._accel(accel_slews):
            parts.append(np.asarray(self.slew_dvel_std).reshape(-1))
        return np.concatenate(parts) ** 2
