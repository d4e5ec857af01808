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
from rrins_mj.core.frames import rot_x, rot_y, skew
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.core.units import ARCSEC
from rrins_mj.estimation.bias.model import encoder_dcm
from rrins_mj.estimation.calib.accel_slew import AccelSegments
from rrins_mj.estimation.calib.data import CalibData
from rrins_mj.estimation.calib.model import rotation_vector
from rrins_mj.io.log import DWELL, ImuLog
from rrins_mj.sensors.gimbal_config import stated_encoder_errors

__all__ = ["SlewRecord", "calib_data_from_log", "encoder_slew", "lever_arm_caution",
           "log_encoder_sigma", "slew_records"]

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
    dvel : ndarray, shape (2, n)
        Each accelerometer's summed velocity increments over the two halves of the slew (cut
        at the sample end where the encoders' rate peaks), m/s.
    halves : dict of ndarray
        The halves' matrices, as :func:`~rrins_mj.motion.calib_schedule.slew_halves` gives
        them for one slew (``weight``, ``force_lag``, ``lever``, ``lever_lag``,
        ``force_weight``, ``duration``; leading dimension 2), from the encoder samples.
    half_samples : tuple of int
        Samples summed in each half.
    """

    start: int
    first: int
    last: int
    dtheta: np.ndarray
    rotvec: np.ndarray
    weight: np.ndarray
    duration: float
    dvel: np.ndarray
    halves: dict[str, np.ndarray]
    half_samples: tuple[int, int]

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


def _refuse_dropout(log: ImuLog, k: int, a: int, b: int) -> None:
    """Refuse the slew from stop k to k + 1 (samples a + 1 .. b - 1 between the dwells' last
    and first samples a and b) when samples are missing (a gap in the time stamps) or have
    no gyro or encoder data: its increments would not be the whole turn."""
    gap = np.round(np.diff(log.t[a:b + 1]) * log.rate_hz) - 1.0
    missing = int(np.sum(np.maximum(gap, 0.0)))
    bad = int(np.count_nonzero(~np.all(np.isfinite(log.dtheta[a + 1:b]), axis=1)
                               | ~np.all(np.isfinite(log.dvel[a + 1:b]), axis=1)
                               | ~np.all(np.isfinite(log.encoder[a + 1:b]), axis=1)))
    if missing or bad:
        what = ", ".join(p for p in (f"{missing} missing samples" if missing else "",
                                     f"{bad} samples without sensor or encoder data" if bad
                                     else "") if p)
        raise ConfigurationError(
            f"the slew from stop {k + 1} to {k + 2} (t = {log.t[a]:.3f} to {log.t[b]:.3f} s) "
            f"has a dropout ({what}): its increments are not the whole turn; calibrate "
            "from the stops alone (--stops-only) or record the slew again")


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
    return _step_rotvecs(E).sum(axis=0), _earth_weight(np.swapaxes(E[0], -1, -2) @ E, dt)


def _step_rotvecs(E: np.ndarray) -> np.ndarray:
    """The rotation vector of every step between consecutive attitudes ``E`` (N + 1, 3, 3),
    each in the body frame of its start, (N, 3)."""
    return rotation_vector(np.swapaxes(E[:-1], -1, -2) @ E[1:])


def _earth_weight(R: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """``W = integral R(t)^T dt`` by the trapezoid rule over the attitudes ``R`` (N + 1, 3, 3)
    relative to the start and the steps' lengths ``dt`` (N,), s."""
    Rt = np.swapaxes(R, -1, -2)
    return np.einsum("t,tij->ij", dt, 0.5 * (Rt[:-1] + Rt[1:]))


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

    Raises
    ------
    ConfigurationError
        A slew with a dropout: missing samples (a gap in the time stamps) or samples
        without gyro or encoder data; the message names the slew.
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
        _refuse_dropout(log, k, a, b)
        # attitude at the end of samples a .. last, relative to stop k (its ends: the stops)
        E = np.concatenate([stop_dcm[k][None], E_all[first:last], stop_dcm[k + 1][None]])
        R = np.swapaxes(stop_dcm[k], -1, -2) @ E
        dt = np.diff(log.t[a:last + 1])
        rv = _step_rotvecs(E)                    # as encoder_slew, its pieces shared with halves
        rotvec, weight = rv.sum(axis=0), _earth_weight(R, dt)
        dtheta = np.sum(log.dtheta[first:last + 1], axis=0)
        m, halves = _halves(R, rv, dt, log.t[a:last + 1] - log.t[a])
        dvel = np.stack([np.sum(log.dvel[first:a + m + 1], axis=0),
                         np.sum(log.dvel[a + m + 1:last + 1], axis=0)])
        out.append(SlewRecord(k, first, last, dtheta, rotvec, weight,
                              float(log.t[last] - log.t[a]), dvel, halves,
                              (m, last - a - m)))
    return out


def _halves(R: np.ndarray, rv: np.ndarray, dt: np.ndarray,
            t: np.ndarray) -> tuple[int, dict[str, np.ndarray]]:
    """One slew's two halves (:class:`~rrins_mj.estimation.calib.accel_slew.AccelSegments`
    terms) from its attitudes ``R`` (N + 1, 3, 3) relative to the start at the sample ends,
    the steps' rotation vectors ``rv`` (N, 3) and lengths ``dt`` (N,), and the ends' times
    ``t`` (N + 1,) from the start: the cut at the sample end m where the rate peaks, then per
    half the trapezoid sums (``W`` with its end correction ``- dt^2 / 12 (g'(b) - g'(a))``,
    ``g' = -[w x] R^T`` at the cut: the trapezoid's error there is ~1e-4 m/s at 1 g and
    1 rad/s), the centripetal sum of the steps' mean rates and the tangential ``+-[w_m x]``."""
    N = rv.shape[0]
    w = rv / dt[:, None]                                         # steps' mean body rates
    w_end = 0.5 * (w[:-1] + w[1:])                               # at the inner sample ends
    m = int(np.argmax(np.linalg.norm(w_end, axis=-1))) + 1 if N > 1 else 1
    Wm = skew(w_end[m - 1]) if N > 1 else np.zeros((3, 3))
    Rt = np.swapaxes(R, -1, -2)
    I = np.eye(3)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("weight", "force_lag", "lever",
                                                       "lever_lag", "force_weight",
                                                       "duration")}
    h2 = (0.5 * (dt[m - 1] + dt[min(m, N - 1)])) ** 2 / 12.0
    slope = -Wm @ Rt[m]                                          # d R^T / dt at the cut
    for sign, sl in ((1.0, slice(0, m)), (-1.0, slice(m, N))):
        d = dt[sl]
        Ra, Rb = Rt[sl.start:sl.stop], Rt[sl.start + 1:sl.stop + 1]
        out["weight"].append(np.einsum("t,tij->ij", d, 0.5 * (Ra + Rb)) - sign * h2 * slope)
        Ma = np.einsum("tca,tdb->tabcd", R[sl.start:sl.stop], R[sl.start:sl.stop])
        Mb = np.einsum("tca,tdb->tabcd", R[sl.start + 1:sl.stop + 1],
                       R[sl.start + 1:sl.stop + 1])
        out["force_weight"].append(np.einsum("t,tabcd->abcd", d, 0.5 * (Ma + Mb)))
        Ws = skew(w[sl])
        out["lever"].append(np.einsum("t,tij->ij", d, Ws @ Ws) + sign * Wm)
        out["lever_lag"].append(sign * (Wm @ Wm))
        out["force_lag"].append(Rt[sl.stop] - (I if sl.start == 0 else Rt[sl.start]))
        out["duration"].append(np.asarray(t[sl.stop] - t[sl.start]))
    return m, {k: np.stack(v) for k, v in out.items()}


def calib_data_from_log(log: ImuLog, earth: Earth,
                        layout: SensorLayout | str | np.ndarray | None = None, *,
                        slews: bool = True,
                        noise: tuple[np.ndarray, np.ndarray] | None = None,
                        moving_base: bool = False) -> CalibData:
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
    moving_base : bool
        Accept a log of a moving base and read it as if the base stood still (the model's
        assumption: the base's motion is left in the residuals, for the verdict to judge).

    Returns
    -------
    CalibData

    Raises
    ------
    ConfigurationError
        A moving base (unless ``moving_base``), a log without encoders (at the dwells) or
        axes, a sensor without data, no noise, a dropout inside a measured slew
        (:func:`slew_records`).
    """
    if log.moving_base and not moving_base:
        raise ConfigurationError("the log is of a moving base: the calibration needs the "
                                 "gimbal on a base at rest")
    if not np.all(np.isfinite(log.encoder[log.label == DWELL])):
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
                          sigma_w).reshape(-1, n),
        accel_segments=_segments(recs),
        slew_dvel=np.array([r.dvel for r in recs]).reshape(-1, n),
        slew_dvel_std=np.outer(np.sqrt([h for r in recs for h in r.half_samples])
                               / log.rate_hz, sf).reshape(-1, n))


def _segments(recs: list[SlewRecord]) -> AccelSegments:
    """The half slews of the records, in order (two per slew)."""
    if not recs:
        z = np.zeros((0, 3, 3))
        return AccelSegments(np.zeros(0, int), z, z, z, z, np.zeros((0, 3, 3, 3, 3)),
                             np.zeros(0))
    keys = ("weight", "force_lag", "lever", "lever_lag", "force_weight", "duration")
    return AccelSegments.of_halves(np.array([r.start for r in recs]),
                                   {k: np.stack([r.halves[k] for r in recs]) for k in keys})


def lever_arm_caution(log: ImuLog) -> str | None:
    """Why the lever arms fitted to this log may be off, or None.

    A log the MuJoCo gimbal simulated under the ``implicitfast`` integrator (the still base's
    default, :data:`rrins_mj.sim.physics.model.INTEGRATORS`) has accelerometer readings whose
    tangential part through a slew is ~11 % off the simulated motion, so the off-axis lever
    arms come out ~10 % long (docs/method.md §11.3); ``[platform] integrator = "euler"`` keeps
    them consistent. None for recorded logs, moving bases (``euler`` already) and ``euler``.
    """
    scenario = log.meta.get("scenario")
    if not isinstance(scenario, dict) or log.moving_base:
        return None
    platform = scenario.get("platform")
    integrator = platform.get("integrator") if isinstance(platform, dict) else None
    if integrator not in (None, "implicitfast"):
        return None
    return ("the log was simulated under MuJoCo's implicitfast integrator, whose "
            "accelerometers read the slews' tangential acceleration ~11 % off: off-axis lever "
            "arms may come out ~10 % long; simulate with [platform] integrator = \"euler\" "
            "for the full model")


def log_encoder_sigma(log: ImuLog) -> tuple[float, str] | None:
    """The bound on each stop's encoder attitude error the log states, rad, and its source.

    From a simulated log's gimbal encoder errors
    (:func:`~rrins_mj.sensors.gimbal_config.stated_encoder_errors`): per stop k and joint j
    the error of the dwell's mean reading, ``s_kj^2 = noise_j^2 / N_k + quantum_j^2 / 12``
    (white noise averaged over the N_k samples; the rounding of a still joint does not
    average), turned about the joints' axes ``a_kj`` (body frame), the attitude error's
    covariance ``sum_j s_kj^2 a_kj a_kj^T``; the bound is the root of its largest eigenvalue
    over the stops (the calibration takes an isotropic error per stop,
    :attr:`~rrins_mj.estimation.calib.estimate.CalibOptions.encoder_sigma`). A constant
    encoder offset is not a random error and is not in it.

    Returns
    -------
    (float, str) or None
        The bound (0 for exact encoders) and a phrase saying where it came from; None when
        the log states no encoder errors (a recorded log).
    """
    errs = stated_encoder_errors(log.meta)
    if errs is None:
        return None
    noise, quantum = errs
    if not (np.any(noise) or np.any(quantum)):
        return 0.0, "the log's scenario: exact encoders"
    sm = log.stop_means()
    assert sm.encoder is not None
    q = np.asarray(sm.encoder, float)
    Rx, Ry = rot_x(q[:, 1]), rot_y(q[:, 2])
    z, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    A = np.stack([np.einsum("kji,klj,l->ki", Ry, Rx, z), np.einsum("kji,j->ki", Ry, x),
                  np.broadcast_to([0.0, 1.0, 0.0], (q.shape[0], 3))], axis=1)   # (K, 3, 3)
    s2 = noise**2 / np.asarray(sm.count, float)[:, None] + quantum**2 / 12.0      # (K, 3)
    cov = np.einsum("kj,kji,kjl->kil", s2, A, A)
    sigma = float(np.sqrt(np.max(np.linalg.eigvalsh(cov)[:, -1])))
    return sigma, ("the log's gimbal encoder noise and quantisation (per joint "
                   f"{np.max(noise) / ARCSEC:g} and {np.max(quantum) / ARCSEC:g} arcsec)")
