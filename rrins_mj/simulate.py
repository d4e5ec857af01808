"""Run a :class:`~rrins_mj.scenario.Scenario` on the MuJoCo :class:`~rrins_mj.platform.Platform`.

For each stop: slew under the servos until settling is detected (physics), then dwell
(closed-form stationary samples, or MuJoCo stepped through the dwell); the ideal per-site
readings go through one :class:`~rrins_mj.errors.SensorErrorModel` whose state (noise stream,
Gauss-Markov, random walk, quantisation residual) carries over the whole run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import ModelError
from .log import DWELL, ImuLog
from .resources import package_version
from .scenario import Scenario, as_scenario


def make_platform(scenario: Scenario, **overrides):
    """The :class:`~rrins_mj.platform.Platform` a scenario asks for (reset to its start)."""
    from .platform import Platform

    kw = dict(earth=scenario.earth, layout=scenario.layout, imu_rate_hz=scenario.imu_rate_hz,
              timestep=scenario.timestep_s, max_slew_s=scenario.max_slew_s)
    kw.update(overrides)
    platform = Platform(**kw)
    platform.reset(*scenario.start_attitude_deg)
    return platform


def scenario_rng(scenario: Scenario, run: int | None = None) -> np.random.Generator:
    """The generator of a run: ``SeedSequence(seed)`` or its ``run``-th spawned child."""
    ss = np.random.SeedSequence(int(scenario.seed))
    if run is not None:
        ss = ss.spawn(int(run) + 1)[int(run)]
    return np.random.default_rng(ss)


def simulate_ideal(scenario: Scenario, *, platform=None, dwell_mode: str | None = None,
                   progress: bool = False) -> IdealRun:
    """The error-free part of a run: the MuJoCo slews and the dwells, no sensor errors.

    On a quiet base the physics is deterministic, so a campaign computes this once and
    applies fresh sensor errors per run with :func:`apply_errors`.

    Returns
    -------
    IdealRun
        The segments in order (stop index, Segment), with slew and settle times per stop.
    """
    scenario = as_scenario(scenario)
    mode = dwell_mode or scenario.dwell_mode
    if platform is None:
        platform = make_platform(scenario)
    else:
        platform.reset(*scenario.start_attitude_deg)
    segments, slew_t, settle_t = [], [], []
    iterator = range(len(scenario.stops))
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, desc=f"simulate {scenario.name}", unit="stop")
    for k in iterator:
        stop = scenario.stops[k]
        seg = platform.slew_to(*stop.attitude_deg)
        slew_t.append(float(seg.slew_time_s))
        settle_t.append(float(seg.settle_time_s))
        if len(seg.t):
            segments.append((k, seg))
        seg = platform.dwell(stop.dwell_s, mode=mode)
        if not np.all(np.asarray(seg.label) == DWELL):
            raise ModelError("Platform.dwell returned samples not labelled as dwell")
        segments.append((k, seg))
    return IdealRun(scenario=scenario, segments=tuple(segments), slew_time_s=np.array(slew_t),
                    settle_time_s=np.array(settle_t), dwell_mode=mode)


@dataclass(frozen=True, eq=False)
class IdealRun:
    """Error-free segments of a scenario run (see :func:`simulate_ideal`)."""

    scenario: Scenario
    segments: tuple
    slew_time_s: np.ndarray
    settle_time_s: np.ndarray
    dwell_mode: str


def apply_errors(ideal: IdealRun, rng: np.random.Generator, *, errors=None) -> ImuLog:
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
    from .errors import SensorErrorModel

    scenario = ideal.scenario
    errors = scenario.errors if errors is None else errors
    model = SensorErrorModel(errors, scenario.layout.H, scenario.imu_rate_hz, rng)
    parts = {k: [] for k in ("t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn",
                             "label", "stop_index", "accel_bias_true", "gyro_bias_true")}
    for k, seg in ideal.segments:
        n_samples = len(seg.t)
        out = model.apply(seg.f_b, seg.omega_b, n_samples=n_samples)
        parts["t"].append(np.asarray(seg.t))
        parts["accel"].append(out.accel)
        parts["gyro"].append(out.gyro)
        parts["dvel"].append(out.dvel)
        parts["dtheta"].append(out.dtheta)
        parts["encoder"].append(np.asarray(seg.encoder))
        parts["C_bn"].append(np.asarray(seg.C_bn))
        parts["label"].append(np.asarray(seg.label, dtype=np.int8))
        parts["stop_index"].append(np.full(n_samples, k, dtype=np.int16))
        parts["accel_bias_true"].append(out.accel_bias_true)
        parts["gyro_bias_true"].append(out.gyro_bias_true)

    def cat(name):
        items = parts[name]
        if any(x is None for x in items):
            return None
        return np.concatenate(items)

    meta = {
        "package": "rrins-mj", "version": package_version(),
        "scenario": scenario.to_dict(), "imu_rate_hz": scenario.imu_rate_hz,
        "axes": scenario.layout.H.tolist(), "layout": scenario.layout.name,
        "earth": scenario.earth.to_dict(), "errors": errors.to_dict(),
        "dwell_mode": ideal.dwell_mode,
        "units": {"t": "s", "gyro": "rad/s", "accel": "m/s^2", "dtheta": "rad", "dvel": "m/s",
                  "encoder": "rad", "slew_time_s": "s", "settle_time_s": "s"},
    }
    return ImuLog(t=cat("t"), gyro=cat("gyro"), accel=cat("accel"), dtheta=cat("dtheta"),
                  dvel=cat("dvel"), encoder=cat("encoder"), C_bn=cat("C_bn"),
                  label=cat("label"), stop_index=cat("stop_index"),
                  slew_time_s=ideal.slew_time_s.copy(), settle_time_s=ideal.settle_time_s.copy(),
                  accel_bias_true=cat("accel_bias_true"), gyro_bias_true=cat("gyro_bias_true"),
                  meta=meta)


def simulate(scenario: Scenario, *, rng: np.random.Generator | None = None,
             platform=None, dwell_mode: str | None = None, progress: bool = False) -> ImuLog:
    """Simulate a scenario through the MuJoCo gimbal and the sensor error model.

    Parameters
    ----------
    scenario : Scenario or path
        Earth, errors, stops, rate, seed (a path is read with
        :func:`rrins_mj.scenario.load_scenario`).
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
    ideal = simulate_ideal(scenario, platform=platform, dwell_mode=dwell_mode,
                           progress=progress)
    return apply_errors(ideal, scenario_rng(scenario) if rng is None else rng)
