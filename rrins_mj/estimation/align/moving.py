"""One entry point for aligning a log, still or moving, and the registry of alignment methods.

:func:`align_log` takes an :class:`~rrins_mj.io.log.ImuLog` (simulated, or read from CSV/HDF5
with :mod:`rrins_mj.io.imu_files`) and returns a :class:`~.result.MovingAlignment` from the
method registered under its name (:data:`ALIGN_METHODS`, which ``rrins-mj align --method``
offers):

``"static"``
    The analytic alignment of docs/method.md §3 (:func:`~.alignment.align`) on the means of the
    whole log: right for a still IMU, wrong by the mean of the motion otherwise. Its attitude
    is the mean over the log and refers to the log's middle; its covariance is the noise of
    the means (and the biases when their 1-sigma is given).
``"inertial"``
    :func:`~.inertial.inertial_align` (coarse, any motion that returns to where it was).
``"kf"``
    :func:`~.kalman.kalman_align` started from the inertial-frame solution; with a gimbal
    schedule (encoder angles that change) it also uses the encoders.
``"stops"``
    The biases estimated on the log's gimbal stops (joint method), then the analytic
    alignment of the first stop compensated with them
    (:func:`~rrins_mj.estimation.fdi.reconfigure.calibrate_and_align`).

Adding a method: write ``fn(log, request: AlignRequest) -> MovingAlignment`` and call
:func:`register_align_method` with an :class:`AlignMethod` (name, one-line help, fn).

The accelerometer sites (lever arms) are taken from ``sites_b``, else from the log
(``meta["sites_m"]``), else every accelerometer is at the reference point.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, InconsistentEstimateWarning
from rrins_mj.core.frames import orthonormalize
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.registry import Registry
from rrins_mj.estimation.align.alignment import align
from rrins_mj.estimation.align.inertial import bias_limit_covariance, inertial_align
from rrins_mj.estimation.align.kalman import (
    ENCODER_STD,
    KalmanConfig,
    default_bias_std,
    kalman_align,
    turn_threshold,
)
from rrins_mj.estimation.align.result import AlignmentVerdict, MovingAlignment
from rrins_mj.estimation.bias.verdict import MOTION_RATIO, motion_ratio
from rrins_mj.estimation.fdi.reconfigure import calibrate_and_align
from rrins_mj.estimation.increments import Increments
from rrins_mj.estimation.nav.strapdown import attitude_std
from rrins_mj.io.log import ImuLog
from rrins_mj.sensors.gimbal_config import stated_encoder_errors

__all__ = ["ALIGN_METHODS", "AlignMethod", "AlignRequest", "StopsAlignment", "align_log",
           "align_method", "gimbal_schedule", "log_encoder_std", "log_noise", "mean_attitude",
           "register_align_method", "unregister_align_method"]

_HISTORY = 100


@dataclass(frozen=True)
class AlignRequest:
    """What :func:`align_log` passes every alignment method (SI).

    Attributes
    ----------
    earth : Earth
        The site.
    sites_b : ndarray, shape (n, 3), or None
        Accelerometer sites given by the caller, m (None: the log's, else none).
    bias_std : (sigma_a, sigma_g) or None
        1-sigma of the sensor biases as given (None: each method's default).
    noise : (sigma_f, sigma_w) or None
        Per-sample white noise (m/s^2, rad/s) as given.
    measurement, update_hz, disturbance
        Of the Kalman filter (:class:`~.kalman.KalmanConfig`).
    use_encoder : bool or None
        Use the gimbal encoders (None: when they change).
    gravity_std : float or None
        Kalman filter: prior 1-sigma of the site's gravity about the model's, m/s^2 (None:
        :data:`~.kalman.GRAVITY_STD`; 0: exact).
    """

    earth: Earth
    sites_b: np.ndarray | None = None
    bias_std: tuple[Any, Any] | None = None
    noise: tuple[Any, Any] | None = None
    measurement: str = "displacement"
    update_hz: float = 1.0
    disturbance: Any = None
    use_encoder: bool | None = None
    gravity_std: float | None = None

    @property
    def bias_std_or_default(self) -> tuple[Any, Any]:
        """``bias_std``, or the RMS of the paper's biases at the site's gravity."""
        return self.bias_std if self.bias_std is not None else default_bias_std(
            self.earth.gravity)


@dataclass(frozen=True)
class AlignMethod:
    """A registered alignment method.

    Parameters
    ----------
    name : str
        What users type (``align --method NAME``).
    help : str
        One line for ``--help``.
    align : callable
        ``align(log, request: AlignRequest) -> MovingAlignment``.
    label : str
        Its long name in the command's report (default: ``help``).
    refers_to : str
        The instant its attitude refers to, for the report.
    history : bool
        Its result has a time history to plot.
    """

    name: str
    help: str
    align: Callable[[ImuLog, AlignRequest], MovingAlignment]
    label: str = ""
    refers_to: str = "the last sample"
    history: bool = True


#: The alignment methods by name, in registration order (what ``align --method`` offers).
ALIGN_METHODS: Registry[AlignMethod] = Registry("alignment method", AlignMethod)


def register_align_method(method: AlignMethod, *, replace: bool = False) -> AlignMethod:
    """Add an alignment method under ``method.name``; returns it.

    Raises
    ------
    ConfigurationError
        Not an AlignMethod, a name that is not a word, or a name taken (``replace=True``
        overrides on purpose).
    """
    if not isinstance(method, AlignMethod):
        raise ConfigurationError(f"register_align_method() takes an AlignMethod, got "
                                 f"{type(method).__name__}")
    return ALIGN_METHODS.add(method.name, method, replace=replace)


def unregister_align_method(name: str) -> None:
    """Remove the alignment method ``name`` (no error when absent)."""
    ALIGN_METHODS.remove(name)


def align_method(name: str) -> AlignMethod:
    """The alignment method registered as ``name``.

    Raises
    ------
    ConfigurationError
        No such method (the message lists the registered ones).
    """
    return ALIGN_METHODS.lookup(name)


def log_noise(log: ImuLog) -> tuple[np.ndarray, np.ndarray] | None:
    """(sigma_f, sigma_w) per-sample white noise stated in a simulated log's metadata, or None."""
    err = log.meta.get("errors") or {}
    try:
        sf = np.broadcast_to(np.asarray(err["accel_noise"], float), (log.n_sensors,))
        sw = np.broadcast_to(np.asarray(err["gyro_noise"], float), (log.n_sensors,))
    except (KeyError, TypeError, ValueError):
        return None
    return (sf, sw) if np.all(sf > 0) and np.all(sw > 0) else None


def log_encoder_std(log: ImuLog) -> tuple[float, str]:
    """1-sigma of the log's encoder readings, rad, and where it came from.

    The largest of: the filter's default (:data:`~.kalman.ENCODER_STD`, 1 arcsec); the noise
    and quantisation the log states (a simulated log's ``[gimbal]`` table:
    ``sqrt(noise^2 + quantum^2 / 12)``); and the readings' robust scatter (1.4826 x the
    median absolute deviation of their second differences, over sqrt(6): white reading
    noise, which smooth motion barely reaches and slews and settling transients, a few
    samples of the log, do not move).

    Returns
    -------
    (float, str)
    """
    q = np.asarray(log.encoder, float)
    out, src = ENCODER_STD, "assumed 1 arcsec"
    errs = stated_encoder_errors(log.meta)
    stated = 0.0 if errs is None else float(np.max(np.sqrt(errs[0]**2 + errs[1]**2 / 12.0)))
    if math.isfinite(stated) and stated > out:
        out, src = stated, "the log's stated encoder noise and quantisation"
    if q.ndim == 2 and q.shape[0] > 2 and np.all(np.isfinite(q)):
        d = np.diff(q, 2, axis=0)
        mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
        robust = float(np.max(1.4826 * mad / math.sqrt(6.0)))
        if robust > out:
            out, src = robust, "the robust scatter of the log's encoder readings"
    return out, src


def gimbal_schedule(log: ImuLog) -> bool:
    """True when the log turns through gimbal stops: its encoder angles are finite and move
    by more than :func:`~.kalman.turn_threshold` of their 1-sigma (:func:`log_encoder_std`),
    20 encoder 1-sigmas; a braked stop whose settling or reading noise moves them less is
    one attitude held."""
    q = np.asarray(log.encoder, float)
    if q.size == 0 or not np.all(np.isfinite(q)):
        return False
    return float(np.ptp(q, axis=0).max()) > turn_threshold(log_encoder_std(log)[0])


def _moving_encoder(log: ImuLog) -> np.ndarray | None:
    return log.encoder if gimbal_schedule(log) else None


def _gimbal_unfit(res: MovingAlignment, what: str) -> MovingAlignment:
    """A method whose 1-sigma does not hold on a gimbal schedule: not trusted, and warned."""
    warnings.warn(InconsistentEstimateWarning(
        "the log turns through gimbal stops (its encoder angles change): the "
        f"{what} alignment's 1-sigma does not hold there (on "
        "examples/six-stop.toml the inertial-frame heading is off by 1.7 deg, 7 times "
        "its 1-sigma); use method='kf', which uses the encoders"), stacklevel=4)
    return replace(res, verdict=AlignmentVerdict.of_method(gimbal_schedule=True))


def _static(log: ImuLog, req: AlignRequest) -> MovingAlignment:
    earth, bias_std = req.earth, req.bias_std_or_default
    if _moving_encoder(log) is not None:
        raise ConfigurationError("the log turns through gimbal stops (its encoder angles "
                                 "move by more than 20 of their 1-sigma), and the static "
                                 "alignment assumes one attitude "
                                 "held through the log: use the kf method, which uses the "
                                 "encoders")
    t = log.t
    dt0 = t[1] - t[0]
    N = t.size
    csa = np.cumsum(log.dvel, axis=0)
    csg = np.cumsum(log.dtheta, axis=0)
    idx = np.unique(np.linspace(max(10, N // _HISTORY), N, min(_HISTORY, N)).astype(int)) - 1
    span = t[idx] - (t[0] - dt0)
    f = csa[idx] / span[:, None]
    w = csg[idx] / span[:, None]
    (sf, sw) = log_noise(log) or (np.std(log.accel, axis=0), np.std(log.gyro, axis=0))
    cnt = (idx + 1)[:, None]
    try:
        res = align(f, w, earth=earth, axes=log.axes,
                    noise=(sf / np.sqrt(cnt), sw / np.sqrt(cnt)))
    except ConfigurationError:      # a short prefix refused: the history is the whole log only
        idx, f, w, cnt = idx[-1:], f[-1:], w[-1:], cnt[-1:]
        try:
            res = align(f, w, earth=earth, axes=log.axes,
                        noise=(sf / np.sqrt(cnt), sw / np.sqrt(cnt)))
        except ConfigurationError as exc:
            raise ConfigurationError(f"the static alignment refuses this log: {exc} (a moving "
                                     "base? use the inertial or kf method)") from None
    cov = res.predicted_error
    assert cov is not None
    note = "noise of the means (white noise assumed: a moving base is not in it)"
    if bias_std is not None:
        cov = cov + bias_limit_covariance(res.dcm, earth=earth, axes=log.axes, bias_std=bias_std)
        note += "; plus sensor biases of the given 1-sigma"
    mid = 0.5 * (t[idx] + t[0] - dt0)
    out = MovingAlignment("static", float(mid[-1]), res.dcm[-1], cov[-1], mid, res.dcm,
                          attitude_std(res.dcm, cov), covariance_note=note,
                          window_s=(float(t[0] - dt0), float(t[-1])))
    return _static_verdict(out, log, earth)


def _static_verdict(res: MovingAlignment, log: ImuLog, earth: Earth) -> MovingAlignment:
    """The static alignment's verdict: the base must stand still. A redundant layout tells
    motion from noise (:func:`~rrins_mj.estimation.bias.verdict.motion_ratio`: the gyros'
    body-rate spread against their parity spread). On a moving base the answer is at best the
    mean attitude over the log, and the motion's rates enter the gyro means that give the
    heading (a 3 deg sway puts it 180 deg off)."""
    ratio = motion_ratio(np.cov(log.gyro, rowvar=False)[None], get_layout(log.axes), earth)
    if ratio is None:
        return res
    r = float(ratio[0])
    moves = r > MOTION_RATIO
    if moves:
        warnings.warn(InconsistentEstimateWarning(
            f"the base moves during the log (the gyros' body-rate variance is {r:.3g} times "
            "their noise variance; still: about 1): the static alignment assumes a still IMU, "
            "and the motion enters the means it aligns from (its heading can be off by any "
            "angle); use method='inertial' or 'kf', which follow the motion"), stacklevel=4)
    return replace(res, verdict=AlignmentVerdict.of_method(gimbal_schedule=False,
                                                           base_moves=moves, motion_ratio=r))


def _inertial(log: ImuLog, req: AlignRequest) -> MovingAlignment:
    res = inertial_align(Increments.from_log(log, req.sites_b), earth=req.earth,
                         bias_std=req.bias_std_or_default)
    if _moving_encoder(log) is not None:
        return _gimbal_unfit(res, "inertial-frame")
    return res


def _kf(log: ImuLog, req: AlignRequest) -> MovingAlignment:
    use = req.use_encoder
    enc = _moving_encoder(log) if use in (None, True) else None
    if use and enc is None:
        raise ConfigurationError("use_encoder: the log has no finite encoder angles that "
                                 "change (no gimbal schedule)")
    noise = req.noise if req.noise is not None else log_noise(log)
    cfg = KalmanConfig(measurement=req.measurement, update_hz=req.update_hz,
                       disturbance=req.disturbance, noise=noise, bias_std=req.bias_std,
                       gravity_std=req.gravity_std,
                       encoder_std=log_encoder_std(log)[0] if enc is not None else ENCODER_STD)
    return kalman_align(Increments.from_log(log, req.sites_b), earth=req.earth, config=cfg,
                        encoder=enc)


@dataclass(frozen=True, eq=False)
class StopsAlignment:
    """The result of the ``stops`` method: the bias estimate from every stop, the analytic
    alignment of the first stop compensated with it, and the stop means."""

    estimate: Any
    alignment: Any
    stop_means: Any


def _stops(log: ImuLog, req: AlignRequest) -> MovingAlignment:
    out = calibrate_and_align(log, earth=req.earth)
    est, al = out["estimate"], out["alignment"]
    dcm = np.asarray(al.dcm, float).reshape(3, 3)
    cov = (np.zeros((3, 3)) if al.predicted_error is None
           else np.asarray(al.predicted_error, float).reshape(3, 3))
    first = log.stop_index == 0
    t0 = float(np.mean(log.t[first])) if np.any(first) else float(log.t[0])
    return MovingAlignment("stops", t0, dcm, cov, np.array([t0]), dcm[None],
                           attitude_std(dcm, cov)[None],
                           covariance_note="the bias bound and the noise of the stop means",
                           verdict=AlignmentVerdict(trusted=bool(est.trusted)),
                           stops=StopsAlignment(est, al, out["stop_means"]))


for _m in (
    AlignMethod("static", "the analytic alignment of the whole log's means (a still IMU only)",
                _static, label="static analytic alignment of the log's means",
                refers_to="the middle of the log (a still IMU is assumed)"),
    AlignMethod("inertial", "the inertial-frame coarse alignment (tracks the base's motion "
                "with the gyros, fits the apparent gravity's turn with the Earth)", _inertial,
                label="inertial-frame coarse alignment"),
    AlignMethod("kf", "a Kalman filter on attitude, velocity, displacement and every sensor's "
                "bias, started from the inertial one", _kf, label="Kalman filter"),
    AlignMethod("stops", "the biases estimated on the log's gimbal stops (joint method), then "
                "the analytic alignment of the first stop compensated with them, with the "
                "1-sigma from their bound and the noise", _stops,
                label="biases from every stop (joint), then the analytic alignment of stop 1",
                refers_to="stop 1", history=False),
):
    register_align_method(_m)


def align_log(log: ImuLog, *, earth: Earth, method: str = "kf",
              sites_b: np.ndarray | None = None, bias_std: tuple[Any, Any] | None = None,
              noise: tuple[Any, Any] | None = None, measurement: str = "displacement",
              update_hz: float = 1.0, disturbance: Any = None,
              use_encoder: bool | None = None,
              gravity_std: float | None = None) -> MovingAlignment:
    """Align a log with one of :data:`ALIGN_METHODS` (module docstring).

    Parameters
    ----------
    log : ImuLog
    earth : Earth
        The site (required: a recorded log does not carry it).
    method : str
        A registered method's name (``"static"``, ``"inertial"``, ``"kf"``, ``"stops"``, ...).
    sites_b : ndarray, shape (n, 3), optional
        Accelerometer sites, m (default: the log's, else none).
    bias_std : (sigma_a, sigma_g), optional
        1-sigma of the sensor biases, m/s^2 and rad/s. "kf": its prior (default: the RMS of the
        paper's biases); "static", "inertial": added to the covariance (default: the same, so
        that the three report comparable 1-sigma).
    noise : (sigma_f, sigma_w), optional
        Per-sample white noise (m/s^2, rad/s): default the simulated log's, else measured.
    measurement, update_hz, disturbance
        Of the Kalman filter (:class:`~.kalman.KalmanConfig`).
    use_encoder : bool or None
        "kf": use the gimbal encoders (None: when the log's encoder angles are finite and
        change, a gimbal schedule).
    gravity_std : float, optional
        "kf": prior 1-sigma of the site's gravity magnitude about the Earth model's, m/s^2
        (default :data:`~.kalman.GRAVITY_STD`, 30 µg; 0: gravity taken as exact).

    Returns
    -------
    MovingAlignment
        With its verdict (``verdict.trusted``).
    """
    m = align_method(method)
    req = AlignRequest(earth=earth, sites_b=None if sites_b is None else np.asarray(sites_b,
                                                                                    float),
                       bias_std=bias_std, noise=noise, measurement=measurement,
                       update_hz=update_hz, disturbance=disturbance, use_encoder=use_encoder,
                       gravity_std=gravity_std)
    return m.align(log, req)


def mean_attitude(C_bn: np.ndarray) -> np.ndarray:
    """The orthonormalised mean of attitudes (M, 3, 3): what a static alignment assumes."""
    return orthonormalize(np.mean(np.asarray(C_bn, float), axis=0))
