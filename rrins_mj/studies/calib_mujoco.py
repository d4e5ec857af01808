"""The systematic calibration through the MuJoCo gimbal: a Monte Carlo of whole runs.

Each run of a :class:`MujocoCalibCase` is its own simulation: from its own generator
(``SeedSequence(seed, spawn_key=(crc32(label), run))``) it draws the sensors' scale factors,
misalignments and biases (zero-mean normal, each group's std its typical size,
:data:`~rrins_mj.estimation.calib.observability.TYPICAL`: 100 ppm, 20″, 100 µg, 0.01 °/h), the
gimbal's imperfections at the case's level (:class:`GimbalLevel`), the phase of the base's
sway, and the white noise (100 µg and 1.2 °/h per sample at 100 Hz); the schedule's positions
are simulated through the MuJoCo gimbal (:func:`rrins_mj.sim.simulate.simulate`), the log read
as ``rrins-mj calibrate`` reads it (a moving base as if it stood still) and calibrated with
the ``scale-misalignment`` model and exact encoders assumed (the command's default). A run
records every sensor parameter's error against its truth and its Cramér-Rao 1-sigma in edge
units, the chi-square and the verdict.

:func:`summarise` reduces runs per parameter group (:data:`GROUPS`): the RMS error, the RMS
bound, the RMS of error over bound (1 at the bound; its sampling spread is about
``1 / sqrt(2 runs x sensors)``), the mean chi-square per degree of freedom and the trusted
share, and of the trusted runs the RMS of error over bound and the share whose errors
are more than twice their bound (what the verdict lets through). :func:`kinematic_summary`
gives the same figures for the same schedule through
:func:`rrins_mj.sim.calibration.schedule_data` (fixed-axis turns, exact encoders, no
MuJoCo). :func:`optimised_schedule` runs the schedule search over the turns the gimbal makes
with one joint, every position a stop it reaches. docs/method.md §11.7.
"""

from __future__ import annotations

import logging
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import RrinsError
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import DPH, UG
from rrins_mj.estimation.calib import CalibParams, Calibration, ParamLayout, calibrate
from rrins_mj.estimation.calib.log_data import calib_data_from_log
from rrins_mj.estimation.calib.observability import TYPICAL
from rrins_mj.estimation.calib.report import model_options
from rrins_mj.io.scenario import Scenario, Stop
from rrins_mj.motion.base_motion import MovingBase
from rrins_mj.motion.calib_schedule import GimbalCalibSchedule, TurnCalibSchedule
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.gimbal_config import GimbalConfig
from rrins_mj.sim.calibration import CalibNoise, schedule_data
from rrins_mj.sim.simulate import simulate
from rrins_mj.studies.calib_design import gimbal_design
from rrins_mj.studies.optimize_calibration import CalibSearch, optimize_calibration

__all__ = ["EARTH", "GROUPS", "MODEL", "GimbalLevel", "MujocoCalibCase", "case_scenario",
           "draw_errors", "kinematic_summary", "optimised_schedule", "run_case", "run_one",
           "schedule_stops", "summarise"]

logger = logging.getLogger(__name__)

#: The site of every run (that of examples/systematic-calibration.toml).
EARTH = Earth.wgs84(40.0)
#: The calibration model fitted.
MODEL = "scale-misalignment"
#: The parameter groups judged, in the order of the tables.
GROUPS = ("accel scale", "accel misalignment", "accel bias", "gyro scale",
          "gyro misalignment", "gyro bias")
#: White noise per sample at 100 Hz: 100 µg and 1.2 °/h (0.002 °/sqrt(h)).
NOISE = CalibNoise(accel_noise=100.0 * UG, gyro_noise=1.2 * DPH, rate_hz=100.0)

Schedule = GimbalCalibSchedule | TurnCalibSchedule


@dataclass(frozen=True)
class GimbalLevel:
    """The size of the gimbal's imperfections in one condition, arcsec.

    Attributes
    ----------
    tilt_arcsec : float
        Std of each of the four axis-tilt angles (middle and inner axis, two each), drawn
        per run.
    encoder_offset_arcsec : float
        Std of each joint's constant encoder offset, drawn per run.
    encoder_noise_arcsec : float
        Every encoder's white noise per sample (fixed).
    encoder_quantum_arcsec : float
        Every encoder's resolution (fixed; 0 not quantised).
    """

    tilt_arcsec: float = 0.0
    encoder_offset_arcsec: float = 0.0
    encoder_noise_arcsec: float = 0.0
    encoder_quantum_arcsec: float = 0.0

    def draw(self, rng: np.random.Generator) -> GimbalConfig | None:
        """One run's gimbal (None: the nominal one, nothing drawn)."""
        if self == GimbalLevel():
            return None
        tilt = rng.standard_normal(4) * self.tilt_arcsec
        offset = rng.standard_normal(3) * self.encoder_offset_arcsec
        return GimbalConfig(middle_tilt_arcsec=tuple(tilt[:2]), inner_tilt_arcsec=tuple(tilt[2:]),
                            encoder_offset_arcsec=tuple(offset),
                            encoder_noise_arcsec=(self.encoder_noise_arcsec,) * 3,
                            encoder_quantum_arcsec=(self.encoder_quantum_arcsec,) * 3)


@dataclass(frozen=True, eq=False)
class MujocoCalibCase:
    """One condition of the Monte Carlo.

    Attributes
    ----------
    label : str
        Its name (it also keys the runs' seeds).
    schedule : GimbalCalibSchedule or TurnCalibSchedule
        The positions and holds (each position a stop of the scenario).
    layout : str
        Sensor layout.
    gimbal : GimbalLevel
    sway_deg : float
        Amplitude of the base's sway about its x axis, deg (0: a still base), about a centre
        2 m below the gimbal, with a phase drawn per run.
    sway_period_s : float
    """

    label: str
    schedule: Schedule
    layout: str = "tetrahedron"
    gimbal: GimbalLevel = field(default_factory=GimbalLevel)
    sway_deg: float = 0.0
    sway_period_s: float = 8.0


def draw_errors(n: int, rng: np.random.Generator, noise: CalibNoise = NOISE) -> SensorErrors:
    """One run's sensor errors: the calibrated terms at their typical sizes and white noise.

    Parameters
    ----------
    n : int
        Sensors of each kind.
    rng : numpy.random.Generator
    noise : CalibNoise

    Returns
    -------
    SensorErrors
    """
    t = TYPICAL
    return SensorErrors(
        accel_scale=rng.standard_normal(n) * t["accel scale"],
        gyro_scale=rng.standard_normal(n) * t["gyro scale"],
        accel_misalignment=rng.standard_normal((n, 3)) * t["accel misalignment"],
        gyro_misalignment=rng.standard_normal((n, 3)) * t["gyro misalignment"],
        accel_bias=rng.standard_normal(n) * t["accel bias"],
        gyro_bias=rng.standard_normal(n) * t["gyro bias"],
        accel_noise=np.full(n, noise.accel_noise), gyro_noise=np.full(n, noise.gyro_noise))


def schedule_stops(schedule: Schedule) -> tuple[Stop, ...]:
    """A schedule's positions as a scenario's stops, each dwelling its hold.

    Raises
    ------
    ConfigurationError
        A position beyond the gimbal's pitch limit.
    """
    att = schedule.stop_attitudes_deg()
    return tuple(Stop(float(r), float(p), float(h), float(d))
                 for (r, p, h), d in zip(att, schedule.holds(), strict=True))


def case_scenario(case: MujocoCalibCase, rng: np.random.Generator, seed: int = 0) -> Scenario:
    """One run's scenario: its errors, gimbal and base drawn from ``rng`` in that order.

    Parameters
    ----------
    case : MujocoCalibCase
    rng : numpy.random.Generator
    seed : int
        The scenario's stated seed (the run's noise comes from ``rng``).

    Returns
    -------
    Scenario
    """
    lay = get_layout(case.layout)
    errors = draw_errors(lay.n, rng)
    gimbal = case.gimbal.draw(rng)
    base = None
    if case.sway_deg > 0:
        phase = float(rng.uniform(0.0, 360.0))
        base = MovingBase.from_dict({"centre_m": [0.0, 0.0, -2.0], "sway": [
            {"axis": "x", "amplitude_deg": case.sway_deg, "period_s": case.sway_period_s,
             "phase_deg": phase}]})
    return Scenario(earth=EARTH, errors=errors, stops=schedule_stops(case.schedule),
                    imu_rate_hz=NOISE.rate_hz, seed=seed, layout=lay, dwell_mode="closed",
                    name=case.label, base_motion=base, gimbal=gimbal)


def _record(res: Calibration, truth: np.ndarray) -> dict[str, Any]:
    """A run's errors and bounds in edge units (sensor parameters only), chi2, verdict."""
    lay = res.layout
    P = lay.sensor_size
    u = lay.edge_units()[:P]
    return {"error": ((res.x[..., :P] - truth) / u).tolist(),
            "std": (res.std[..., :P] / u).tolist(), "chi2": float(res.chi2), "dof": res.dof,
            "trusted": bool(res.ok), "converged": bool(res.converged)}


def _run_rng(label: str, seed: int, run: int) -> np.random.Generator:
    key = zlib.crc32(label.encode())
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(key, int(run))))


def run_one(case: MujocoCalibCase, seed: int, run: int) -> dict[str, Any]:
    """One run of a case (module docstring): simulate, read, calibrate, compare.

    Returns
    -------
    dict
        ``error`` and ``std`` (P,) in edge units (ppm, arcsec, µg, °/h), ``chi2``, ``dof``,
        ``trusted``, ``converged``, ``run``; or ``failed`` with the reason (a user error of
        the simulator or the calibration).
    """
    rng = _run_rng(case.label, seed, run)
    scenario = case_scenario(case, rng, seed)
    lay = scenario.layout
    truth = CalibParams.from_sensor_errors(scenario.errors, lay.H)
    try:
        log = simulate(scenario, rng=rng)
        data = calib_data_from_log(log, EARTH, moving_base=True)
        res = calibrate(data, model_options(MODEL))
    except RrinsError as exc:
        logger.warning("%s run %d failed: %s", case.label, run, exc)
        return {"run": run, "failed": str(exc)}
    return {"run": run, **_record(res, truth.vector(res.layout)[:res.layout.sensor_size])}


def _run_task(task: tuple[MujocoCalibCase, int, int]) -> dict[str, Any]:
    return run_one(*task)


def run_case(case: MujocoCalibCase, runs: int, *, seed: int = 2026,
             jobs: int = 1) -> list[dict[str, Any]]:
    """``runs`` runs of a case, on ``jobs`` processes (the records in run order; the same
    with any number of processes).

    Parameters
    ----------
    case : MujocoCalibCase
    runs : int
    seed : int
    jobs : int
        Worker processes (1: in this process).

    Returns
    -------
    list of dict
        :func:`run_one`'s records.
    """
    tasks = [(case, seed, r) for r in range(int(runs))]
    if jobs <= 1:
        return [_run_task(t) for t in tasks]
    with ProcessPoolExecutor(max_workers=int(jobs)) as pool:
        return list(pool.map(_run_task, tasks, chunksize=2))


def _group_slices(layout: str) -> dict[str, slice]:
    sl = ParamLayout(get_layout(layout).n, quadratic=False, base=True).slices
    return {g: sl[g] for g in GROUPS}


def summarise(records: list[dict[str, Any]], layout: str) -> dict[str, Any]:
    """Per group the RMS error and bound (edge units), RMS error over bound; the runs' mean
    chi-square per dof and trusted share (module docstring).

    Parameters
    ----------
    records : list of dict
        :func:`run_one`'s records (failed ones counted, not used).
    layout : str

    Returns
    -------
    dict
    """
    ok = [r for r in records if "failed" not in r]
    out: dict[str, Any] = {"runs": len(ok), "failed": len(records) - len(ok)}
    if not ok:
        return out
    err = np.array([r["error"] for r in ok])
    std = np.array([r["std"] for r in ok])
    chi2 = np.array([r["chi2"] for r in ok])
    dof = np.array([r["dof"] for r in ok])
    out.update(_groups(err, std, layout))
    out["chi2_per_dof"] = float(np.mean(chi2 / dof))
    trusted = np.array([r["trusted"] for r in ok])
    out["trusted"] = float(np.mean(trusted))
    out.update(_trusted_errors(err / std, trusted))
    return out


def _trusted_errors(z: np.ndarray, trusted: np.ndarray) -> dict[str, Any]:
    """How far the runs the verdict trusts are from their bound: the RMS of error over
    bound over every sensor parameter of those runs, and the share of them whose own RMS
    exceeds 2 (errors twice the bound that the verdict let through)."""
    if not np.any(trusted):
        return {"trusted_rms_over_bound": None, "trusted_beyond_2": None}
    per_run = np.sqrt(np.mean(z[trusted] ** 2, axis=1))
    return {"trusted_rms_over_bound": float(np.sqrt(np.mean(z[trusted] ** 2))),
            "trusted_beyond_2": float(np.mean(per_run > 2.0))}


def _groups(err: np.ndarray, std: np.ndarray, layout: str) -> dict[str, Any]:
    groups = {}
    for g, s in _group_slices(layout).items():
        e, d = err[:, s], std[:, s]
        groups[g] = {"rms_error": float(np.sqrt(np.mean(e ** 2))),
                     "rms_bound": float(np.sqrt(np.mean(d ** 2))),
                     "rms_over_bound": float(np.sqrt(np.mean((e / d) ** 2)))}
    return {"groups": groups}


def kinematic_summary(schedule: Schedule, layout: str, runs: int, *,
                      seed: int = 2026) -> dict[str, Any]:
    """The same figures through :func:`~rrins_mj.sim.calibration.schedule_data`: one truth
    drawn as a run's, ``runs`` noise draws fitted at once (exact encoders, a level base).

    Returns
    -------
    dict
        As :func:`summarise`.
    """
    rng = _run_rng(f"kinematic {schedule.name} {layout}", seed, 0)
    lay = get_layout(layout)
    truth = CalibParams.from_sensor_errors(draw_errors(lay.n, rng), lay.H)
    data = schedule_data(schedule, truth=truth, earth=EARTH, layout=lay, noise=NOISE,
                         runs=runs, rng=rng)
    res = calibrate(data, model_options(MODEL))
    P = res.layout.sensor_size
    u = res.layout.edge_units()[:P]
    err = (res.x[:, :P] - truth.vector(res.layout)[:P]) / u
    out: dict[str, Any] = {"runs": int(runs), "failed": 0}
    out.update(_groups(err, res.std[:, :P] / u, layout))
    out["chi2_per_dof"] = float(np.mean(res.chi2) / res.dof)
    out["trusted"] = float(np.mean(res.ok))
    out.update(_trusted_errors(err / (res.std[:, :P] / u), np.asarray(res.ok)))
    return out


def optimised_schedule(layout: str, budget_s: float, *, seed: int = 0,
                       generations: int | None = None) -> TurnCalibSchedule:
    """``rrins-mj optimize --calibration systematic``'s search for ``budget_s`` with every
    position within the gimbal's pitch limit, as a runnable table.

    The turns are those the gimbal makes with one joint
    (:func:`~rrins_mj.studies.calib_design.gimbal_design`).

    Parameters
    ----------
    layout : str
    budget_s : float
        s.
    seed : int
    generations : int, optional
        Search effort (default the search's).

    Returns
    -------
    TurnCalibSchedule
    """
    design = gimbal_design(layout=layout, earth=EARTH, noise=NOISE)
    search = CalibSearch(progress=False) if generations is None else \
        CalibSearch(generations=generations, progress=False)
    res = optimize_calibration(budget_s, design, rng=np.random.default_rng(seed), search=search)
    return res.schedule(f"optimised-{layout}-{budget_s:g}s")
