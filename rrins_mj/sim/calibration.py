"""The stop means and slew increments of a calibration schedule, kinematically (no MuJoCo).

:func:`schedule_data` turns a :class:`~rrins_mj.motion.calib_schedule.CalibSchedule` and the
true sensor parameters (:class:`~rrins_mj.estimation.calib.model.CalibParams`; from the
simulator's errors with :meth:`CalibParams.from_sensor_errors`) into what the calibration
estimator takes (:class:`~rrins_mj.estimation.calib.data.CalibData`): the ideal means of
every hold and the gyro and accelerometer increments through every rotation (the truth's lever
arms and time offset included; the model's readings,
:func:`~rrins_mj.estimation.calib.model.calib_readings`, with the exact minimum-jerk Earth-rate
weights), and, given a generator, M noisy copies drawn at once: white noise of the means
(per-sample std over sqrt(hold x rate)) and of the increments (per-sample std x sqrt(T / rate)),
and an isotropic attitude error of each stop's encoder reading (``E_measured = Rot(eps) E``),
from which the slews' rotation vectors are then taken, as an encoder-based estimator would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import minimum_jerk, rot_x, rot_y, rot_z
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.core.units import UG
from rrins_mj.estimation.bias.model import rotvec_to_dcm
from rrins_mj.estimation.calib.data import CalibData
from rrins_mj.estimation.calib.model import (
    AccelSegments,
    CalibGeometry,
    CalibParams,
    ParamLayout,
    calib_readings,
    rotation_vector,
)
from rrins_mj.io.log import DWELL, SLEW, ImuLog
from rrins_mj.motion.calib_schedule import (
    CalibSchedule,
    GimbalCalibSchedule,
    TurnCalibSchedule,
    axis_rotation,
    slew_earth_weight,
    slew_halves,
)
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.model import SensorErrorModel

__all__ = ["CalibNoise", "schedule_data", "schedule_log"]


@dataclass(frozen=True)
class CalibNoise:
    """The noise of a calibration run (SI).

    Attributes
    ----------
    accel_noise : float
        Accelerometer white noise, per-sample std at ``rate_hz``, m/s^2 (> 0: it also sets
        the stated noise of noise-free data). Default 100 µg (10 µg/sqrt(Hz) at 100 Hz).
    gyro_noise : float
        Gyro white noise, per-sample std, rad/s (> 0). Default 5.8e-6 rad/s (an angle random
        walk of 0.002 °/sqrt(h) at 100 Hz).
    rate_hz : float
        Output rate, Hz.
    encoder_sigma : float
        Std of each stop's encoder attitude error per axis, rad.
    """

    accel_noise: float = 100.0 * UG
    gyro_noise: float = 5.8e-6
    rate_hz: float = 100.0
    encoder_sigma: float = 0.0

    def __post_init__(self) -> None:
        if not (self.accel_noise > 0 and self.gyro_noise > 0 and self.rate_hz > 0
                and self.encoder_sigma >= 0):
            raise ConfigurationError("CalibNoise: accel_noise, gyro_noise and rate_hz must be "
                                     "> 0 and encoder_sigma >= 0")


def schedule_data(schedule: CalibSchedule | GimbalCalibSchedule | TurnCalibSchedule, *,
                  truth: CalibParams, earth: Earth,
                  layout: SensorLayout | str | ArrayLike | None = None,
                  noise: CalibNoise | None = None, start: ArrayLike | None = None,
                  base_dcm: ArrayLike | None = None, slews: bool = True,
                  runs: int | None = None, rng: np.random.Generator | None = None) -> CalibData:
    """What the calibration estimator gets from ``schedule`` (module docstring).

    Parameters
    ----------
    schedule : CalibSchedule, GimbalCalibSchedule or TurnCalibSchedule
        Turns of up to 180 deg.
    truth : CalibParams
        The sensors' true parameters (n of each kind).
    earth : Earth
    layout : SensorLayout, str or array_like, optional
        Nominal axes (default the tetrahedron).
    noise : CalibNoise, optional
        Noise levels (default :class:`CalibNoise`).
    start : array_like, shape (3, 3), optional
        The first position relative to the base (default identity).
    base_dcm : array_like, shape (3, 3), optional
        The base attitude ``C_base`` (default identity: the base level, facing north).
    slews : bool
        Whether the slews' gyro increments are measured.
    runs : int, optional
        M noisy data sets (leading dimension M); with ``rng`` only.
    rng : numpy.random.Generator, optional
        The source of every draw; None: the noise-free readings (one data set).

    Returns
    -------
    CalibData
    """
    lay = get_layout(layout)
    noise = noise or CalibNoise()
    n = lay.n
    E = schedule.stop_dcm(start)
    K = E.shape[0]
    axes, angles, T = schedule.slew_axes(), schedule.slew_angles(), schedule.slew_durations()
    if not slews:
        axes, angles, T = axes[:0], angles[:0], T[:0]
    J = T.size
    seg = AccelSegments.of_halves(np.arange(J), slew_halves(axes, angles, T))
    geo = CalibGeometry(lay.H, np.asarray(earth.f_n, float), np.asarray(earth.omega_ie_n, float),
                        E, np.arange(J), angles[:, None] * axes,
                        slew_earth_weight(axes, angles, T), T, seg)
    C_base = np.eye(3) if base_dcm is None else np.asarray(base_dcm, float)
    truth_layout = ParamLayout(n, quadratic=True, base=False, lever=True)
    z = calib_readings(truth.vector(truth_layout), C_base, geo, truth_layout)
    N = schedule.holds() * noise.rate_hz
    std = np.concatenate([np.outer(1 / np.sqrt(N), np.full(n, noise.accel_noise)),
                          np.outer(1 / np.sqrt(N), np.full(n, noise.gyro_noise))], axis=1)
    slew_std = np.outer(np.sqrt(T / noise.rate_hz), np.full(n, noise.gyro_noise))
    dvel_std = np.outer(np.sqrt(seg.duration / noise.rate_hz), np.full(n, noise.accel_noise))
    E_meas, rotvec = E, geo.rotvec
    if rng is not None:
        M = 1 if runs is None else int(runs)
        var = np.concatenate([std.reshape(-1), slew_std.reshape(-1),
                              dvel_std.reshape(-1)]) ** 2
        z = z + rng.standard_normal((M, z.size)) * np.sqrt(var)
        eps = rng.standard_normal((M, K, 3)) * noise.encoder_sigma
        E_meas = rotvec_to_dcm(eps) @ E
        rotvec = _measured_turns(E_meas, geo.rotvec, J)
        if runs is None:
            z, E_meas, rotvec = z[0], E_meas[0], rotvec[0]
    stops = z[..., :K * 2 * n].reshape(z.shape[:-1] + (K, 2 * n))
    a0 = K * 2 * n + J * n
    return CalibData(lay, earth, stops[..., :n], stops[..., n:], std, E_meas,
                     slew_start=np.arange(J),
                     slew_dtheta=z[..., K * 2 * n:a0].reshape(z.shape[:-1] + (J, n)),
                     slew_rotvec=rotvec, slew_weight=geo.weight, slew_duration=T,
                     slew_std=slew_std, accel_segments=seg,
                     slew_dvel=z[..., a0:].reshape(z.shape[:-1] + (seg.S, n)),
                     slew_dvel_std=dvel_std)


def _joint_path(schedule: GimbalCalibSchedule, rate_hz: float) -> tuple[np.ndarray, ...]:
    """Joint angles at every sample end (N, 3) rad, labels (N,), stop indices (N,), and the
    relative rotation of each sample (N, 3, 3) in the body frame of its start."""
    q0 = np.radians(schedule.joint_angles_deg())
    q, lab, stop = [], [], []
    for k, hold in enumerate(schedule.holds()):
        if k:
            st = schedule.steps[k - 1]
            N = int(round(st.rotate_s * rate_hz))
            p, _ = minimum_jerk(np.arange(1, N + 1) / N)
            qk = np.repeat(q0[k - 1][None], N, axis=0)
            qk[:, st.joint] += np.radians(st.angle_deg) * p
            q.append(qk)
            lab.append(np.full(N, SLEW))
            stop.append(np.full(N, k))
        N = int(round(hold * rate_hz))
        q.append(np.repeat(q0[k][None], N, axis=0))
        lab.append(np.full(N, DWELL))
        stop.append(np.full(N, k))
    return np.concatenate(q), np.concatenate(lab), np.concatenate(stop)


def _body_path(schedule: CalibSchedule, rate_hz: float) -> tuple[np.ndarray, ...]:
    """Attitude relative to the base at every sample end (N, 3, 3), labels (N,), stop indices
    (N,) of a table of body-axis turns, and the attitude at the start (3, 3)."""
    E_stop = schedule.stop_dcm()
    axes, angles = schedule.slew_axes(), schedule.slew_angles()
    E, lab, stop = [], [], []
    for k, hold in enumerate(schedule.holds()):
        if k:
            N = int(round(schedule.steps[k - 1].rotate_s * rate_hz))
            p, _ = minimum_jerk(np.arange(1, N + 1) / N)
            E.append(E_stop[k - 1] @ axis_rotation(axes[k - 1], angles[k - 1] * p))
            lab.append(np.full(N, SLEW))
            stop.append(np.full(N, k))
        N = int(round(hold * rate_hz))
        E.append(np.repeat(E_stop[k][None], N, axis=0))
        lab.append(np.full(N, DWELL))
        stop.append(np.full(N, k))
    return np.concatenate(E), np.concatenate(lab), np.concatenate(stop), E_stop[0]


def schedule_log(schedule: GimbalCalibSchedule | CalibSchedule, *, errors: SensorErrors,
                 earth: Earth, layout: SensorLayout | str | ArrayLike | None = None,
                 rate_hz: float = 100.0, base_dcm: ArrayLike | None = None,
                 encoders: bool = True, rng: np.random.Generator) -> ImuLog:
    """A kinematic IMU log of a calibration schedule (no MuJoCo): every sample.

    A gimbal table's joints follow it exactly (holds, then one joint's minimum-jerk turn in
    ``rotate_s``); a table of body-axis turns (:class:`CalibSchedule`, e.g. ``19-position``: a
    lab's turntable) turns about the body axis with the same profile. Each sample's ideal
    specific force is ``C_nb f_n`` at its midpoint (the IMU at the rotation centre) and its
    body rate the mean over the interval of the turn's rate and the Earth rate (midpoint
    rule), corrupted by one :class:`~rrins_mj.sensors.model.SensorErrorModel`. The encoders
    read the exact joint angles of a gimbal table; a body-axis table's log (or one with
    ``encoders=False``) has none (NaN): a turntable whose angles are not recorded. The slews
    are labelled ``SLEW`` of the stop they reach, the holds ``DWELL``.

    Parameters
    ----------
    schedule : GimbalCalibSchedule or CalibSchedule
    errors : SensorErrors
    earth : Earth
    layout : SensorLayout, str or array_like, optional
        Default the tetrahedron.
    rate_hz : float
        Sample rate, Hz.
    base_dcm : array_like, shape (3, 3), optional
        ``C_base`` (default identity).
    encoders : bool
        Record the encoder angles (a gimbal table only).
    rng : numpy.random.Generator
        The source of every draw.

    Returns
    -------
    ImuLog
    """
    lay = get_layout(layout)
    if isinstance(schedule, GimbalCalibSchedule):
        Q, lab, stop = _joint_path(schedule, rate_hz)
        E = rot_z(Q[:, 0]) @ rot_x(Q[:, 1]) @ rot_y(Q[:, 2])
        E0 = rot_z(Q[0, 0]) @ rot_x(Q[0, 1]) @ rot_y(Q[0, 2])
        if not encoders:
            Q = np.full_like(Q, np.nan)
    else:
        E, lab, stop, E0 = _body_path(schedule, rate_hz)
        Q = np.full((len(E), 3), np.nan)
    C_base = np.eye(3) if base_dcm is None else np.asarray(base_dcm, float)
    Eprev = np.concatenate([E0[None], E[:-1]])
    rel = np.swapaxes(Eprev, -1, -2) @ E                       # each sample's turn, body frame
    rv = rotation_vector(rel)
    mid = Eprev @ axis_rotation(_unit(rv), 0.5 * np.linalg.norm(rv, axis=-1))
    C_mid = C_base @ mid
    dt = 1.0 / rate_hz
    f_b = np.einsum("tji,j->ti", C_mid, np.asarray(earth.f_n, float))
    w_b = rv / dt + np.einsum("tji,j->ti", C_mid, np.asarray(earth.omega_ie_n, float))
    n = lay.n
    model = SensorErrorModel(errors, lay.H, rate_hz, rng)
    out = model.apply(np.repeat(f_b[:, None], n, axis=1), np.repeat(w_b[:, None], n, axis=1))
    K = schedule.n_positions
    meta = {"imu_rate_hz": rate_hz, "axes": lay.H.tolist(), "layout": lay.name,
            "earth": earth.to_dict(), "errors": errors.to_dict(),
            "calibration_schedule": schedule.name}
    return ImuLog(t=np.arange(1, len(E) + 1) * dt, gyro=np.asarray(out.gyro),
                  accel=np.asarray(out.accel), dtheta=np.asarray(out.dtheta),
                  dvel=np.asarray(out.dvel), encoder=Q, C_bn=C_base @ E,
                  label=lab.astype(np.int8), stop_index=stop.astype(np.int16),
                  slew_time_s=np.array([0.0] + [s.rotate_s for s in schedule.steps]),
                  settle_time_s=np.zeros(K), meta=meta)


def _measured_turns(E_meas: np.ndarray, rotvec: np.ndarray, J: int) -> np.ndarray:
    """The rotation vectors (M, J, 3) of the turns between measured positions (M, K, 3, 3),
    nominally ``rotvec`` (J, 3): from the relative rotation where the turn is below 179 deg,
    else (where the rotation vector of a matrix is ill-defined) the nominal one plus that of
    the measured rotation relative to the nominal one."""
    rel = np.swapaxes(E_meas[:, :-1], -1, -2) @ E_meas[:, 1:]
    rel = rel[:, :J]
    angle = np.linalg.norm(rotvec, axis=-1)
    near = angle > np.radians(179.0)
    if not np.any(near):
        return rotation_vector(rel)
    R_nom = rotvec_to_dcm(rotvec)
    safe = np.where(near[:, None, None], np.swapaxes(R_nom, -1, -2) @ rel, rel)
    rv = rotation_vector(safe)
    return np.where(near[:, None], rotvec + rv, rv)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > 0, v / np.where(norm > 0, norm, 1.0), np.array([1.0, 0.0, 0.0]))
