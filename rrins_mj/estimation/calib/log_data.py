"""What the calibration estimator takes, read from an IMU log: stops, slews, encoders.

:func:`calib_data_from_log` turns an :class:`~rrins_mj.io.log.ImuLog` (simulated ``.npz``, or a
recorded CSV/HDF5 log with its stop labels and encoder columns) into a
:class:`~rrins_mj.estimation.calib.data.CalibData` (docs/method.md §11.2):

* per stop the dwell means of the 2n outputs, the noise of each mean (the white-noise figure
  ``std / sqrt(N)``, or the block-means one where the samples are correlated:
  :attr:`~rrins_mj.io.stopmeans.StopMeans.accel_mean_noise`) and the encoder attitude ``E_k``
  (``Rz(q0) Rx(q1) Ry(q2)`` of the dwell's mean joint angles);
* per slew between two consecutive dwells (from the end of the last sample of one dwell to
  the end of the last sample before the next dwell) the sum of each gyro's angle increments,
  and from the encoder record of the same samples the body-frame rotation ``r_j`` (the sum of
  the sample-to-sample rotation vectors: for a turn about a fixed axis, one joint at a time,
  exactly the rotation vector from stop to stop; otherwise the integrated body rate of the
  motion, which is what the gyros integrate), the Earth-rate weight
  ``W_j = integral R_j(t)^T dt`` with ``R_j(t) = E_k^T E(t)`` (trapezoid over the samples) and
  the duration. The increments' noise is the gyros' per-sample white noise times
  ``sqrt(samples)`` (:meth:`~rrins_mj.io.log.ImuLog.white_noise`).

The encoders must be read in the frame the model assumes: the body frame is the gimbal's
inner frame and ``C_bn = C_base E`` (docs/method.md §11.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.estimation.bias.model import encoder_dcm
from rrins_mj.estimation.calib.data import CalibData
from rrins_mj.estimation.calib.model import rotation_vector
from rrins_mj.io.log import DWELL, ImuLog

__all__ = ["SlewRecord", "calib_data_from_log", "encoder_slew", "slew_records"]

#: Fewest samples a slew needs between two dwells to count as a measured slew.
MIN_SLEW_SAMPLES = 2


@dataclass(frozen=True, eq=False)
class SlewRecord:
    """One measured slew of a log (:func:`slew_records`), SI.

    Attributes
    ----------
    start : int
        The stop it leaves (0-based); it ends at stop ``start + 1``.
    first, last : int
        The log samples it sums (``first`` to ``last`` inclusive).
    dtheta : ndarray, shape (n,)
        Each gyro's summed angle increments, rad.
    rotvec : ndarray, shape (3,)
        The encoders' integrated body-frame rotation, body frame of the start, rad.
    weight : ndarray, shape (3, 3)
        ``W = integral R(t)^T dt``, s.
    duration : float
        s.
    """

    start: int
    first: int
    last: int
    dtheta: np.ndarray
    rotvec: np.ndarray
    weight: np.ndarray
    duration: float

    @property
    def n_samples(self) -> int:
        """Samples summed."""
        return self.last - self.first + 1


def _dwell_bounds(log: ImuLog) -> dict[int, tuple[int, int]]:
    """First and last sample of each stop's dwell (one dwell per stop, checked)."""
    out: dict[int, tuple[int, int]] = {}
    for seg in log.segments():
        if seg["label"] != DWELL:
            continue
        if seg["stop"] in out:
            raise ConfigurationError(f"stop {seg['stop'] + 1} has two separate dwells")
        out[seg["stop"]] = (seg["start"], seg["end"] - 1)
    return out


def encoder_slew(E: np.ndarray, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation vector and Earth-rate weight of a slew from its encoder attitudes.

    Parameters
    ----------
    E : ndarray, shape (N + 1, 3, 3)
        The attitude at the start (the stop it leaves), at the end of every sample, and at the
        end (the stop it reaches).
    dt : ndarray, shape (N,)
        Each sample's interval, s.

    Returns
    -------
    rotvec : ndarray, shape (3,)
        What a body-fixed gyro integrates: the samples' rotation vectors, each in the body
        frame of its time (for a fixed-axis turn all along the one axis), rad.
    weight : ndarray, shape (3, 3)
        ``W = integral R(t)^T dt`` with ``R(t) = E_0^T E(t)`` (trapezoid), s.
    """
    rotvec = rotation_vector(np.swapaxes(E[:-1], -1, -2) @ E[1:]).sum(axis=0)
    Rt = np.swapaxes(np.swapaxes(E[0], -1, -2) @ E, -1, -2)
    weight = np.einsum("t,tij->ij", dt, 0.5 * (Rt[:-1] + Rt[1:]))
    return rotvec, weight


def slew_records(log: ImuLog, stop_dcm: np.ndarray) -> list[SlewRecord]:
    """The measured slews of a log: between every two consecutive stops' dwells.

    Parameters
    ----------
    log : ImuLog
        With encoder angles (rad) and stop labels.
    stop_dcm : ndarray, shape (K, 3, 3)
        Each stop's encoder attitude ``E_k`` (the slews' rotations are taken relative to it).

    Returns
    -------
    list of SlewRecord
        One per pair of consecutive stops with at least :data:`MIN_SLEW_SAMPLES` samples
        between their dwells.
    """
    bounds = _dwell_bounds(log)
    E_all = encoder_dcm(encoder=log.encoder)
    out = []
    for k in range(log.n_stops - 1):
        if k not in bounds or k + 1 not in bounds:
            continue
        a, b = bounds[k][1], bounds[k + 1][0]          # last dwell sample, next dwell's first
        first, last = a + 1, b - 1
        if last - first + 1 < MIN_SLEW_SAMPLES:
            continue
        # attitude at the end of samples a .. last, relative to stop k (its ends: the stops)
        E = np.concatenate([stop_dcm[k][None], E_all[first:last], stop_dcm[k + 1][None]])
        rotvec, weight = encoder_slew(E, np.diff(log.t[a:last + 1]))
        dtheta = np.sum(log.dtheta[first:last + 1], axis=0)
        if not np.all(np.isfinite(dtheta)):
            raise ConfigurationError(f"the slew from stop {k + 1} to {k + 2} has non-finite "
                                     "gyro increments (a dropout): the calibration needs them")
        out.append(SlewRecord(k, first, last, dtheta, rotvec, weight,
                              float(log.t[last] - log.t[a])))
    return out


def calib_data_from_log(log: ImuLog, earth: Earth,
                        layout: SensorLayout | str | np.ndarray | None = None, *,
                        slews: bool = True,
                        noise: tuple[np.ndarray, np.ndarray] | None = None) -> CalibData:
    """The calibration estimator's input from a log (module docstring).

    Parameters
    ----------
    log : ImuLog
        A still base; every stop with a dwell; encoder angles (rad) in every sample.
    earth : Earth
        The site.
    layout : SensorLayout, str or array_like, optional
        The nominal axes (default the log's ``axes``).
    slews : bool
        Measure the slews' gyro increments (without them the gyro scale factors and
        misalignments are seen only through the Earth rate).
    noise : (sigma_f (n,), sigma_w (n,)), optional
        Per-sample white-noise std, m/s^2 and rad/s, instead of the log's
        (:meth:`~rrins_mj.io.log.ImuLog.white_noise`): for the increments, and for the means
        of dwells without spread (a noise-free simulation).

    Returns
    -------
    CalibData

    Raises
    ------
    ConfigurationError
        A moving base, a log without encoders or axes, a sensor without data, no noise.
    """
    if log.moving_base:
        raise ConfigurationError("the log is of a moving base: the calibration needs the "
                                 "gimbal on a base at rest")
    if not np.all(np.isfinite(log.encoder)):
        raise ConfigurationError("the log has no (or non-finite) encoder angles: the "
                                 "calibration takes each stop's attitude from the gimbal's "
                                 "encoders (columns encoder_outer, encoder_middle, "
                                 "encoder_inner, rad)")
    if layout is None and log.axes is None:
        raise ConfigurationError("the log states no sensor axes: give the layout")
    lay = get_layout(log.axes if layout is None else layout)
    if lay.n != log.n_sensors:
        raise ConfigurationError(f"the layout has {lay.n} sensors, the log {log.n_sensors}")
    sm = log.stop_means()
    if sm.no_data_text():
        raise ConfigurationError(f"no data from {sm.no_data_text()}: every sensor needs a "
                                 "mean at every stop")
    if noise is None:
        (sf, sigma_w), _ = log.white_noise()
    else:
        sf, sigma_w = (np.broadcast_to(np.asarray(v, float), (lay.n,)) for v in noise)
    na, ng = sm.accel_mean_noise, sm.gyro_mean_noise
    assert na is not None and ng is not None and sm.encoder is not None
    std = np.concatenate([na, ng], axis=1)
    if not np.all(np.isfinite(std) & (std > 0)):
        # noise-free dwells: the stated (or measured) white noise over sqrt(N)
        stated = np.concatenate([np.outer(1 / np.sqrt(sm.count), sf),
                                 np.outer(1 / np.sqrt(sm.count), sigma_w)], axis=1)
        std = np.where(np.isfinite(std) & (std > 0), std, stated)
    E = encoder_dcm(encoder=sm.encoder)
    recs = slew_records(log, E) if slews else []
    n = lay.n
    return CalibData(
        lay, earth, sm.accel, sm.gyro, std, E,
        slew_start=np.array([r.start for r in recs], dtype=int),
        slew_dtheta=np.array([r.dtheta for r in recs]).reshape(-1, n),
        slew_rotvec=np.array([r.rotvec for r in recs]).reshape(-1, 3),
        slew_weight=np.array([r.weight for r in recs]).reshape(-1, 3, 3),
        slew_duration=np.array([r.duration for r in recs]),
        slew_std=np.outer(np.sqrt([r.n_samples for r in recs]) / log.rate_hz,
                          sigma_w).reshape(-1, n))
