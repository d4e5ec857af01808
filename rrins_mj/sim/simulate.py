"""Run a :class:`~rrins_mj.io.scenario.Scenario` on the MuJoCo
:class:`~rrins_mj.sim.physics.platform.Platform`.

For each stop: slew under the servos until settling is detected (physics), then dwell
(closed-form stationary samples, or MuJoCo stepped through the dwell); the ideal per-site
readings go through one :class:`~rrins_mj.sensors.model.SensorErrorModel` whose state (noise
stream,
Gauss-Markov, random walk, quantisation residual) carries over the whole run.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError, ModelError
from rrins_mj.core.frames import orthonormalize
from rrins_mj.core.geometry import centre_weights
from rrins_mj.core.progress import progress_bar
from rrins_mj.io.log import DWELL, ImuLog
from rrins_mj.io.resources import package_version
from rrins_mj.io.scenario import Scenario, Stop, as_scenario
from rrins_mj.io.stopmeans import StopMeans
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.gimbal_config import GimbalConfig
from rrins_mj.sensors.model import SensorErrorModel

__all__ = [
    "make_platform", "dwell_mode_of", "samples_upper_bound", "memory_estimate_bytes",
    "available_memory_bytes", "check_memory", "scenario_rng", "simulate_ideal", "run_stop",
    "IdealRun", "apply_errors", "gyro_centre_weights", "force_at_centre", "simulate",
    "realise_motion", "STREAM_CHUNK", "simulate_stop_means",
]

if TYPE_CHECKING:  # the platform imports MuJoCo: only when a run needs it
    from rrins_mj.sim.physics.platform import Platform, Segment


def make_platform(scenario: Scenario, **overrides: Any) -> Platform:
    """The :class:`~rrins_mj.sim.physics.platform.Platform` a scenario asks for (reset to its
    start); ``overrides`` are more Platform arguments."""
    from rrins_mj.sim.physics.platform import Platform

    kw: dict[str, Any] = dict(earth=scenario.earth, layout=scenario.layout,
                              imu_rate_hz=scenario.imu_rate_hz, timestep=scenario.timestep_s,
                              max_slew_s=scenario.max_slew_s, base_motion=scenario.base_motion,
                              gimbal=scenario.gimbal, integrator=scenario.integrator)
    kw.update(overrides)
    platform = Platform(**kw)
    platform.reset(*scenario.start_attitude_deg)
    return platform


def dwell_mode_of(scenario: Scenario, dwell_mode: str | None = None) -> str:
    """How a run of ``scenario`` generates its dwells: ``"closed"`` or ``"physics"``.

    ``dwell_mode`` (when given) overrides ``scenario.dwell_mode``; a moving base always steps
    MuJoCo through its dwells (``"physics"``).
    """
    return "physics" if scenario.moving_base else (dwell_mode or scenario.dwell_mode)


def _scenario_errors(scenario: Scenario) -> SensorErrors:
    """The scenario's sensor errors (a :class:`SensorErrors`; the Scenario checks them)."""
    return cast(SensorErrors, scenario.errors)


def samples_upper_bound(scenario: Scenario) -> int:
    """Most IMU samples a run of ``scenario`` can produce: every dwell, and every slew taking
    its longest allowed time (``max_slew_s``)."""
    rate = scenario.imu_rate_hz
    dwell = sum(int(round(st.dwell_s * rate)) for st in scenario.stops)
    return int(dwell + len(scenario.stops) * int(np.ceil(scenario.max_slew_s * rate)))


def memory_estimate_bytes(scenario: Scenario, *, dwell_mode: str | None = None) -> int:
    """Peak memory of simulating ``scenario`` into an :class:`ImuLog`, bytes (an estimate).

    Per sample: the log's arrays (time, 4 n outputs, encoders, attitude, labels and, with
    time-varying errors, 2 n true biases), the same again while the segments are joined, the
    error model's 4 n working values and, for MuJoCo-stepped dwells, the segment's 6 n + 12.
    """
    n = scenario.layout.n
    per = 8 * (1 + 4 * n + 3 + 9 + 2 * n) + 3                 # the log, bytes per sample
    per = 2 * per + 8 * 4 * n                                  # joining + the error model
    if dwell_mode_of(scenario, dwell_mode) == "physics":
        per += 8 * (6 * n + 12)
    return int(samples_upper_bound(scenario) * per)


def available_memory_bytes() -> int | None:
    """Memory the system can give this process now (``MemAvailable``), bytes; None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(scenario: Scenario, *, dwell_mode: str | None = None,
                 fraction: float = 0.8) -> None:
    """Refuse, before any work, a run that cannot fit in memory.

    Raises
    ------
    ConfigurationError
        With the estimate, what is available and what to change.
    """
    need = memory_estimate_bytes(scenario, dwell_mode=dwell_mode)
    have = available_memory_bytes()
    if have is not None and need > fraction * have:
        N = samples_upper_bound(scenario)
        raise ConfigurationError(
            f"scenario {scenario.name!r}: {N:.3g} IMU samples (dwells "
            f"{scenario.total_dwell_s:g} s at {scenario.imu_rate_hz:g} Hz) need about "
            f"{need / 2**30:.3g} GiB of memory, {have / 2**30:.3g} GiB are available: shorten "
            "the dwells or lower imu_rate_hz; the stop means alone need no log: "
            "`rrins-mj simulate --means-only` (rrins_mj.simulate_stop_means) streams them")


def scenario_rng(scenario: Scenario, run: int | None = None) -> np.random.Generator:
    """The generator of a run: ``SeedSequence(seed)`` or its ``run``-th spawned child."""
    ss = np.random.SeedSequence(int(scenario.seed))
    if run is not None:
        ss = ss.spawn(int(run) + 1)[int(run)]
    return np.random.default_rng(ss)


def simulate_ideal(scenario: Scenario, *, platform: Platform | None = None,
                   dwell_mode: str | None = None, progress: bool = False) -> IdealRun:
    """The error-free part of a run: the MuJoCo slews and the dwells, no sensor errors.

    On a quiet base the physics is deterministic, so a campaign computes this once and
    applies fresh sensor errors per run with :func:`apply_errors`.

    Returns
    -------
    IdealRun
        The segments in order (stop index, Segment), with slew and settle times per stop.
    """
    scenario = as_scenario(scenario)
    mode = dwell_mode_of(scenario, dwell_mode)
    check_memory(scenario, dwell_mode=mode)
    if platform is None:
        platform = make_platform(scenario)
    else:
        platform.reset(*scenario.start_attitude_deg)
    segments: list[tuple[int, Segment]] = []
    slew_t: list[float] = []
    settle_t: list[float] = []
    iterator: Iterable[int] = range(len(scenario.stops))
    iterator = progress_bar(iterator, desc=f"simulate {scenario.name}", unit="stop",
                            enabled=progress)
    for k in iterator:
        run_stop(platform, k, scenario.stops[k], mode, segments, slew_t, settle_t)
    return IdealRun(scenario=scenario, segments=tuple(segments), slew_time_s=np.array(slew_t),
                    settle_time_s=np.array(settle_t), dwell_mode=mode)


def run_stop(platform: Platform, k: int, stop: Stop, mode: str,
             segments: list[tuple[int, Segment]], slew_t: list[float],
             settle_t: list[float]) -> None:
    """Slew to stop ``k`` and dwell there (what :func:`simulate_ideal` does per stop).

    Parameters
    ----------
    platform : Platform
    k : int
        The stop's index (0-based).
    stop : Stop
    mode : {"closed", "physics"}
        The dwell mode.
    segments, slew_t, settle_t : list
        Appended to: ``(k, Segment)`` of the slew (when it has samples) and of the dwell; the
        slew and settle times, s.
    """
    seg = platform.slew_to(*stop.attitude_deg)
    slew_t.append(float(seg.slew_time_s))
    settle_t.append(float(seg.settle_time_s))
    if len(seg.t):
        segments.append((k, seg))
    seg = platform.dwell(stop.dwell_s, mode=mode)
    if not np.all(np.asarray(seg.label) == DWELL):
        raise ModelError("Platform.dwell returned samples not labelled as dwell")
    segments.append((k, seg))


@dataclass(frozen=True, eq=False)
class IdealRun:
    """Error-free segments of a scenario run (see :func:`simulate_ideal`)."""
    scenario: Scenario
    segments: tuple[tuple[int, Segment], ...]
    slew_time_s: np.ndarray
    settle_time_s: np.ndarray
    dwell_mode: str


def apply_errors(ideal: IdealRun, rng: np.random.Generator, *,
                 errors: SensorErrors | None = None) -> ImuLog:
    """Apply sensor errors (one fresh :class:`SensorErrorModel`) to an :class:`IdealRun`.

    Parameters
    ----------
    ideal : IdealRun
        From :func:`simulate_ideal`.
    rng : numpy.random.Generator
        Source of every draw of this run.
    errors : SensorErrors, optional
        Overrides ``ideal.scenario.errors`` (e.g. per-run drawn biases).
    """
    scenario = ideal.scenario
    errors = _scenario_errors(scenario) if errors is None else errors
    model = SensorErrorModel(errors, scenario.layout.H, scenario.imu_rate_hz, rng)
    gimbal = scenario.gimbal
    parts: dict[str, list[Any]] = {
        k: [] for k in ("t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "label",
                        "stop_index", "accel_bias_true", "gyro_bias_true", "base_dcm_nm",
                        "base_omega_n", "base_position_n", "base_velocity_n")}
    lead = _lead_samples(errors, scenario.imu_rate_hz)
    centre = gyro_centre_weights(errors, scenario)
    for j, (k, seg) in enumerate(ideal.segments):
        n_samples = len(seg.t)
        after = ideal.segments[j + 1][1].f_b[:lead] if lead and j + 1 < len(ideal.segments) \
            else None                      # an accelerometer lead reads the next samples
        out = model.apply(seg.f_b, seg.omega_b, n_samples=n_samples, f_after=after,
                          f_imu=force_at_centre(centre, seg.f_b))
        parts["t"].append(np.asarray(seg.t))
        parts["accel"].append(out.accel)
        parts["gyro"].append(out.gyro)
        parts["dvel"].append(out.dvel)
        parts["dtheta"].append(out.dtheta)
        enc = np.asarray(seg.encoder)
        if gimbal is not None and gimbal.encoder_errors:
            enc = gimbal.measured_encoder(enc, rng)
        parts["encoder"].append(enc)
        parts["C_bn"].append(np.asarray(seg.C_bn))
        parts["label"].append(np.asarray(seg.label, dtype=np.int8))
        parts["stop_index"].append(np.full(n_samples, k, dtype=np.int16))
        parts["accel_bias_true"].append(out.accel_bias_true)
        parts["gyro_bias_true"].append(out.gyro_bias_true)
        base = seg.base or {}
        for name in ("dcm_nm", "omega_n", "position_n", "velocity_n"):
            parts[f"base_{name}"].append(base.get(name))

    def cat(name: str) -> np.ndarray:
        return np.concatenate(parts[name])

    def cat_optional(name: str) -> np.ndarray | None:
        items = parts[name]
        if any(x is None for x in items):
            return None
        return np.concatenate(items)

    meta = {
        "package": "rrins-mj", "version": package_version(),
        "scenario": scenario.to_dict(), "imu_rate_hz": scenario.imu_rate_hz,
        "axes": scenario.layout.H.tolist(), "layout": scenario.layout.name,
        "sites_m": (scenario.gimbal or GimbalConfig()).sites_m(scenario.layout).tolist(),
        "earth": scenario.earth.to_dict(), "errors": errors.to_dict(),
        "dwell_mode": ideal.dwell_mode,
        "units": {"t": "s", "gyro": "rad/s", "accel": "m/s^2", "dtheta": "rad", "dvel": "m/s",
                  "encoder": "rad", "slew_time_s": "s", "settle_time_s": "s"},
    }
    return ImuLog(t=cat("t"), gyro=cat("gyro"), accel=cat("accel"), dtheta=cat("dtheta"),
                  dvel=cat("dvel"), encoder=cat("encoder"), C_bn=cat("C_bn"),
                  label=cat("label"), stop_index=cat("stop_index"),
                  slew_time_s=ideal.slew_time_s.copy(), settle_time_s=ideal.settle_time_s.copy(),
                  accel_bias_true=cat_optional("accel_bias_true"),
                  gyro_bias_true=cat_optional("gyro_bias_true"), meta=meta,
                  base_dcm_nm=cat_optional("base_dcm_nm"),
                  base_omega_n=cat_optional("base_omega_n"),
                  base_position_n=cat_optional("base_position_n"),
                  base_velocity_n=cat_optional("base_velocity_n"))


def gyro_centre_weights(errors: SensorErrors, scenario: Scenario) -> np.ndarray | None:
    """The weights of :func:`~rrins_mj.core.geometry.centre_weights` for the scenario's
    accelerometer sites when the gyros have a g-sensitivity (it reads the specific force at
    the IMU centre: :func:`force_at_centre`), else None."""
    if not np.any(errors.gyro_g_sensitivity):
        return None
    return centre_weights((scenario.gimbal or GimbalConfig()).sites_m(scenario.layout))


def force_at_centre(weights: np.ndarray | None, f_b: ArrayLike) -> np.ndarray | None:
    """The specific force at the IMU centre from the sites' ``f_b`` (K, n, 3), (K, 3) m/s^2,
    for :meth:`SensorErrorModel.apply`'s ``f_imu``; None when ``weights`` is None."""
    return None if weights is None else np.einsum("i,kij->kj", weights, np.asarray(f_b))


def _lead_samples(errors: SensorErrors, rate_hz: float) -> int:
    """Samples after a segment that a negative accelerometer time offset reads (0: none)."""
    tau = errors.accel_time_offset_s
    return int(np.ceil(-tau * rate_hz)) + 1 if tau < 0 else 0


def simulate(scenario: Scenario, *, rng: np.random.Generator | None = None,
             platform: Platform | None = None, dwell_mode: str | None = None,
             progress: bool = False) -> ImuLog:
    """Simulate a scenario through the MuJoCo gimbal and the sensor error model.

    Parameters
    ----------
    scenario : Scenario or path
        Earth, errors, stops, rate, seed (a path is read with
        :func:`rrins_mj.io.scenario.load_scenario`).
    rng : numpy.random.Generator, optional
        Overrides the scenario's seed (campaigns pass one spawned generator per run).
    platform : Platform, optional
        A platform to reuse (it is reset to the scenario's start); built when None.
    dwell_mode : {"closed", "physics"}, optional
        Overrides ``scenario.dwell_mode``.
    progress : bool
        Show a progress bar over the stops.

    Returns
    -------
    ImuLog
        Every sample of every slew, settle and dwell, with the truth and the labels.
    """
    scenario = as_scenario(scenario)
    rng = scenario_rng(scenario) if rng is None else rng
    scenario = realise_motion(scenario, rng)
    ideal = simulate_ideal(scenario, platform=platform, dwell_mode=dwell_mode,
                           progress=progress)
    return apply_errors(ideal, rng)


def realise_motion(scenario: Scenario, rng: np.random.Generator) -> Scenario:
    """The scenario with its random base motion (vibration) drawn from ``rng``.

    A run draws its motion first, then its sensor errors, from the same generator; a
    scenario without random motion is returned unchanged and draws nothing.
    """
    base = scenario.base_motion
    if base is None or not getattr(base, "random", False):
        return scenario
    return scenario.replace(base_motion=base.realise(rng))


#: Samples per chunk of a streamed dwell (bounded memory: ~100 MB of working arrays).
STREAM_CHUNK = 200_000


def simulate_stop_means(scenario: Scenario, *, rng: np.random.Generator | None = None,
                        platform: Platform | None = None, dwell_mode: str | None = None,
                        chunk_samples: int = STREAM_CHUNK, progress: bool = False) -> StopMeans:
    """The stop means of a run, streamed: bounded memory whatever the dwell length.

    The same physics and the same sensor-error draws as :func:`simulate` (the error model's
    state runs through every slew and dwell), but each dwell is generated, corrupted and
    reduced ``chunk_samples`` at a time, so a day-long dwell at 1 kHz (8.64e7 samples) needs
    a few hundred MB instead of a log of tens of GB. Means and sample standard deviations
    are combined chunk by chunk (Chan's pairwise update), so they equal those of
    ``simulate(scenario).stop_means()`` to rounding, not bit for bit. A negative
    accelerometer time offset (the accelerometers lead) reads the samples after each call,
    which a stream does not have yet: here the last sample of each slew and chunk is held
    beyond it (on a settled stop its specific force no longer changes).

    Parameters
    ----------
    scenario : Scenario or path
    rng : numpy.random.Generator, optional
        Overrides the scenario's seed.
    platform : Platform, optional
        A platform to reuse (reset to the scenario's start).
    dwell_mode : {"closed", "physics"}, optional
        Overrides ``scenario.dwell_mode``.
    chunk_samples : int
        Samples per chunk.
    progress : bool
        Progress bar over the stops.

    Returns
    -------
    StopMeans
        As :meth:`rrins_mj.io.log.ImuLog.stop_means`: accel, gyro (K, n), their sample std,
        count, the true attitude and encoder angles of each stop, the dwell lengths, the axes,
        ``meta["accel_bias_true"]`` / ``["gyro_bias_true"]`` (K, n) and the slew and settle
        times ``meta["slew_time_s"]``, ``meta["settle_time_s"]`` (K,).
    """
    scenario = as_scenario(scenario)
    if not (isinstance(chunk_samples, (int, np.integer)) and chunk_samples >= 1):
        raise ConfigurationError(f"chunk_samples={chunk_samples!r} must be an integer >= 1")
    mode = dwell_mode_of(scenario, dwell_mode)
    rng = scenario_rng(scenario) if rng is None else rng
    scenario = realise_motion(scenario, rng)
    if platform is None:
        platform = make_platform(scenario)
    else:
        platform.reset(*scenario.start_attitude_deg)
    rate = scenario.imu_rate_hz
    errors = _scenario_errors(scenario)
    model = SensorErrorModel(errors, scenario.layout.H, rate, rng)
    centre = gyro_centre_weights(errors, scenario)
    gimbal = scenario.gimbal
    K, n = len(scenario.stops), scenario.layout.n
    out = {k: np.zeros((K, n)) for k in ("accel", "gyro", "accel_std", "gyro_std",
                                         "accel_bias_true", "gyro_bias_true")}
    count = np.zeros(K, dtype=np.int64)
    C = np.zeros((K, 3, 3))
    enc = np.zeros((K, 3))
    slew_t, settle_t = np.zeros(K), np.zeros(K)
    iterator: Iterable[int] = range(K)
    iterator = progress_bar(iterator, desc=f"stop means {scenario.name}", unit="stop",
                            enabled=progress)
    const_a, const_g = errors.accel_bias, errors.gyro_bias
    for k in iterator:
        stop = scenario.stops[k]
        seg = platform.slew_to(*stop.attitude_deg)
        slew_t[k], settle_t[k] = seg.slew_time_s, seg.settle_time_s
        if len(seg.t):     # the slew's samples advance the error model's state
            model.apply(seg.f_b, seg.omega_b, n_samples=len(seg.t),
                        f_imu=force_at_centre(centre, seg.f_b))
        N = int(round(stop.dwell_s * rate))
        acc = {"accel": _Moments(n), "gyro": _Moments(n), "accel_bias_true": _Moments(n),
               "gyro_bias_true": _Moments(n), "C": _Moments((3, 3)), "enc": _Moments(3)}
        done = 0
        while done < N:
            m = min(int(chunk_samples), N - done)
            d = platform.dwell(m / rate, mode=mode)
            f_d = d.f_b[:1] if d.stationary else d.f_b
            o = model.apply(f_d, d.omega_b[:1] if d.stationary else d.omega_b,
                            n_samples=len(d.t),
                            f_imu=force_at_centre(centre, f_d))
            acc["accel"].add(o.accel)
            acc["gyro"].add(o.gyro)
            acc["accel_bias_true"].add(np.broadcast_to(const_a, o.accel.shape)
                                       if o.accel_bias_true is None else o.accel_bias_true)
            acc["gyro_bias_true"].add(np.broadcast_to(const_g, o.gyro.shape)
                                      if o.gyro_bias_true is None else o.gyro_bias_true)
            one = len(d.t) if d.stationary else None     # a closed-form dwell: one row
            acc["C"].add(np.asarray(d.C_bn[:1] if d.stationary else d.C_bn), weight=one)
            e = np.asarray(d.encoder[:1] if d.stationary else d.encoder)
            if gimbal is not None and gimbal.encoder_errors:
                e, one = gimbal.measured_encoder(np.broadcast_to(e, (len(d.t), 3)), rng), None
            acc["enc"].add(e, weight=one)
            done += len(d.t)
        count[k] = done
        for name in ("accel", "gyro"):
            out[name][k], out[f"{name}_std"][k] = acc[name].mean, acc[name].std
        out["accel_bias_true"][k] = acc["accel_bias_true"].mean
        out["gyro_bias_true"][k] = acc["gyro_bias_true"].mean
        C[k], enc[k] = acc["C"].mean, acc["enc"].mean
    meta: dict[str, Any] = {"rate_hz": rate, "dropped_samples": np.zeros(K, dtype=np.int64),
            "accel_bias_true": out["accel_bias_true"], "gyro_bias_true": out["gyro_bias_true"],
            "slew_time_s": slew_t, "settle_time_s": settle_t, "streamed": True}
    return StopMeans(accel=out["accel"], gyro=out["gyro"], count=count,
                     accel_std=out["accel_std"], gyro_std=out["gyro_std"],
                     dcm_true=orthonormalize(C), encoder=enc, duration=count / rate,
                     axes=scenario.layout.H, meta=meta)


class _Moments:
    """Running mean and sample variance of rows, combined chunk by chunk (Chan et al.)."""
    def __init__(self, shape: int | tuple[int, ...]) -> None:
        dims = (shape,) if isinstance(shape, int) else tuple(shape)
        self.n = 0
        self.mean_ = np.zeros(dims)
        self.m2 = np.zeros(dims)

    def add(self, x: ArrayLike, weight: int | None = None) -> None:
        """Add the rows of ``x`` (or one row standing for ``weight`` identical samples)."""
        x = np.asarray(x, dtype=float)
        if weight is not None:          # one stationary row repeated `weight` times
            nb, mb, m2b = int(weight), x[0], np.zeros_like(x[0])
        else:
            nb = x.shape[0]
            mb = x.mean(axis=0)
            m2b = ((x - mb) ** 2).sum(axis=0)
        if nb == 0:
            return
        na = self.n
        delta = mb - self.mean_
        tot = na + nb
        self.mean_ = self.mean_ + delta * (nb / tot)
        self.m2 = self.m2 + m2b + delta**2 * (na * nb / tot)
        self.n = tot

    @property
    def mean(self) -> np.ndarray:
        """The mean of the rows so far."""
        return self.mean_

    @property
    def std(self) -> np.ndarray:
        """Their sample standard deviation (ddof 1; zeros below two rows)."""
        return np.sqrt(self.m2 / (self.n - 1)) if self.n > 1 else np.zeros_like(self.m2)

