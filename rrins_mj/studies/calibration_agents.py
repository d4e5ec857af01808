"""Calibration-schedule policies on ``rrins_mj/Calibration-v0``: PPO, the optimiser, gimbal-19,
random.

Each policy is played on the same episode seeds (:func:`play`; the seed draws the start
position), and its time to target read from the environment. The optimiser's schedule
(:func:`~rrins_mj.studies.optimize_calibration.optimize_calibration` for the environment's
budget, the design of ``rrins-mj optimize --calibration systematic`` with the environment's
Earth, noise and encoders: :func:`optimiser_design`) is not made of the environment's
single-joint turns and may hold body y vertical: its time to target is that of its own path's
bound (:func:`optimiser_prefix`: the environment's bound of its first k
positions, at the end of each hold).

Each chosen schedule (up to where it reaches the target) is then run on the MuJoCo gimbal
(:func:`mujoco_errors`): the example ``systematic-calibration`` scenario's injected errors and
noise (its Earth replaced by the environment's), ``simulate_ideal`` once and R noise draws,
each calibrated by the encoder method (:func:`~rrins_mj.estimation.calib.calibrate` on
:func:`~rrins_mj.estimation.calib.log_data.calib_data_from_log`); per group the RMS error over
the parameters and runs against the RMS of the estimator's own bound.

stable-baselines3 and torch (the ``[rl]`` extra) are imported only by :func:`train_ppo`. The
command line is ``scripts/calibration_agents.py``.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrins_mj.core.exceptions import RrinsError
from rrins_mj.core.frames import dcm_to_attitude
from rrins_mj.envs.calibration import CalibrationEnv, path_fisher, table_actions
from rrins_mj.envs.calibration_config import JUDGED, CalibrationConfig
from rrins_mj.estimation.calib import CalibParams, calibrate
from rrins_mj.estimation.calib.log_data import calib_data_from_log
from rrins_mj.estimation.information import sym_inverse
from rrins_mj.io.resources import examples_dir
from rrins_mj.io.scenario import Stop, load_scenario
from rrins_mj.motion.calib_schedule import get_calib_schedule, slew_earth_weight
from rrins_mj.sim.simulate import apply_errors, simulate_ideal
from rrins_mj.studies.calib_design import CalibDesign, _turn_paths, gimbal_design
from rrins_mj.studies.optimize_calibration import (
    GROUP_UNITS,
    CalibScheduleResult,
    CalibSearch,
    optimize_calibration,
)

__all__ = ["Episode", "mujoco_errors", "optimiser_design", "optimiser_prefix", "play",
           "random_policy", "table_policy", "train_ppo"]

#: A policy: (observation, environment) -> action.
Policy = Callable[[np.ndarray, CalibrationEnv], np.ndarray]


@dataclass(frozen=True, eq=False)
class Episode:
    """One played episode (or schedule path).

    Attributes
    ----------
    reached : bool
    time_s : float
        Time to target, s (the episode's elapsed time when it reached; nan otherwise).
    elapsed_s : float
        Time spent when the episode ended, s.
    episode_return : float
        (nan for a path not played through the environment)
    group_norm : dict
        Each judged group's largest bound over its target at the end.
    attitudes_deg : ndarray, shape (K, 3)
        The held positions as (roll, pitch, heading), deg.
    holds_s : ndarray, shape (K,)
    """

    reached: bool
    time_s: float
    elapsed_s: float
    episode_return: float
    group_norm: dict[str, float]
    attitudes_deg: np.ndarray
    holds_s: np.ndarray


def play(env: CalibrationEnv, policy: Policy, seed: int,
         options: dict[str, Any] | None = None) -> Episode:
    """Play one episode of ``policy`` on ``env`` from ``reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed, options=options)
    env.action_space.seed(seed)
    G = 0.0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, env))
        G += r
        if term or trunc:
            break
    if env.n_positions:
        sched = env.schedule()
        att, holds = sched.stop_attitudes_deg(), sched.holds()
    else:
        att, holds = np.zeros((0, 3)), np.zeros(0)
    reached = bool(info["target_reached"])
    return Episode(reached, info["elapsed_s"] if reached else float("nan"), info["elapsed_s"],
                   G, info["group_norm"], att, holds)


def random_policy(obs: np.ndarray, env: CalibrationEnv) -> np.ndarray:
    """Uniform random actions from the environment's (seeded) action space."""
    del obs
    return np.asarray(env.action_space.sample())


def table_policy(name: str = "gimbal-19") -> tuple[Policy, dict[str, Any]]:
    """A gimbal table's actions (then holds) and the reset options that start it."""
    start, actions = table_actions(get_calib_schedule(name))  # type: ignore[arg-type]
    state = {"k": 0}

    def policy(obs: np.ndarray, env: CalibrationEnv) -> np.ndarray:
        del obs
        if env.steps == 0:
            state["k"] = 0
        k = state["k"]
        state["k"] += 1
        return actions[k] if k < len(actions) else np.array([0, 0, 2])

    return policy, {"start_deg": start}


def train_ppo(timesteps: int, seed: int, config: CalibrationConfig | None = None,
              **ppo_kwargs: Any) -> tuple[Any, float]:
    """PPO (stable-baselines3, MLP policy, CPU, one thread) on the environment.

    Returns
    -------
    model : stable_baselines3.PPO
    cpu_s : float
        Process CPU seconds of the training.
    """
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = CalibrationEnv(config)
    kw = {"n_steps": 512, "batch_size": 128, "ent_coef": 0.003, "gamma": 0.99,
          "learning_rate": 1e-3, **ppo_kwargs}
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kw)
    c0 = time.process_time()
    model.learn(total_timesteps=int(timesteps))
    return model, time.process_time() - c0


def ppo_policy(model: Any, deterministic: bool = True) -> Policy:
    """The trained model's action: the most probable (``deterministic``), or drawn from the
    policy (seeded by the model's seed through torch)."""
    def policy(obs: np.ndarray, env: CalibrationEnv) -> np.ndarray:
        del env
        return np.asarray(model.predict(obs, deterministic=deterministic)[0])

    return policy


def optimiser_design(config: CalibrationConfig) -> CalibDesign:
    """The optimiser's design for the environment: its layout, Earth and noise (with the
    defaults, ``rrins-mj optimize --calibration systematic --gimbal``'s), searching the turns
    the gimbal makes with one joint (:func:`~rrins_mj.studies.calib_design.gimbal_design`:
    90 and 180 deg about body y and the outer axis, the middle joint within its range), so
    that its schedule runs on the gimbal as it was searched, as the environment's do."""
    return gimbal_design(layout=config.sensors, earth=config.earth, noise=config.noise)


def optimiser_prefix(config: CalibrationConfig, res: CalibScheduleResult) -> Episode:
    """The optimised schedule's path through the environment's bound, position by position:
    its time to target (at the end of the first hold after which every judged parameter is at
    its target) and the positions up to there (all of them if it never reaches)."""
    design = res.design
    E, rotvec, axes, angle, T, cost = _turn_paths(design, res.codes[None])
    E, rotvec, axes, angle, T, cost = E[0], rotvec[0], axes[0], angle[0], T[0], cost[0]
    W = slew_earth_weight(axes, angle, T)
    holds = res.evaluation.holds[0]
    rate = config.noise.rate_hz
    prior = np.diag(1.0 / config.prior_std**2)
    judged, target = config.judged, config.target_std
    end = np.cumsum(holds) + np.r_[0.0, np.cumsum(cost)]
    K = holds.size
    u = np.ones(judged.size)
    for k in range(1, K + 1):
        F = path_fisher(config, E[:k], holds[:k] * rate, np.arange(k - 1), rotvec[:k - 1],
                        W[:k - 1], T[:k - 1], T[:k - 1] * rate)
        u = np.sqrt(np.diagonal(sym_inverse(F + prior)))[judged] / target
        if u.max() <= 1.0:
            break
    reached = bool(u.max() <= 1.0)
    groups: dict[str, float] = {}
    for g, v in zip(config.group_of_judged, u, strict=True):
        groups[g] = max(groups.get(g, 0.0), float(v))
    roll, pitch, heading = dcm_to_attitude(E[:k])
    att = np.degrees(np.stack([roll, pitch, heading], axis=-1))
    return Episode(reached, float(end[k - 1]) if reached else float("nan"), float(end[k - 1]),
                   float("nan"), groups, att, holds[:k].copy())


def optimise(config: CalibrationConfig, seed: int = 0, generations: int = 40
             ) -> CalibScheduleResult:
    """The optimiser's schedule for the environment's budget (same seed, same schedule)."""
    return optimize_calibration(config.time_budget_s, optimiser_design(config),
                                rng=np.random.default_rng(seed),
                                search=CalibSearch(generations=generations, progress=False))


def mujoco_errors(config: CalibrationConfig, episode: Episode, runs: int, seed: int
                  ) -> dict[str, tuple[float, float]] | str:
    """RMS error and RMS bound per judged group (edge units) of a schedule run on MuJoCo.

    Parameters
    ----------
    config : CalibrationConfig
        Its Earth and layout.
    episode : Episode
        The positions and holds run (the gimbal starts at the first).
    runs : int
        Noise draws on the one error-free simulation.
    seed : int
        Of the first draw (run r: ``seed + r``).

    Returns
    -------
    dict or str
        Group -> (RMS error over its parameters and the runs, RMS of calibrate's bound), in
        :data:`~rrins_mj.studies.optimize_calibration.GROUP_UNITS`; or why there is none (the
        estimator refused the schedule).
    """
    base = load_scenario(examples_dir() / "systematic-calibration.toml")
    # pitch within the middle joint's range (a safeguard: every schedule compared here keeps
    # it, the optimiser's since it searches the gimbal's single-joint turns)
    stops = tuple(Stop(float(r), float(np.clip(p, -80.0, 80.0)), float(h) % 360.0,
                       dwell_s=float(d))
                  for (r, p, h), d in zip(episode.attitudes_deg, episode.holds_s, strict=True))
    if len(stops) < 2:
        return "fewer than 2 positions"
    sc = dataclasses.replace(base, stops=stops, start=None, earth=config.earth,
                             layout=config.sensors, dwell_mode="closed")
    ideal = simulate_ideal(sc)
    err: dict[str, list[np.ndarray]] = {g: [] for g in JUDGED}
    bnd: dict[str, list[np.ndarray]] = {g: [] for g in JUDGED}
    for r in range(runs):
        log = apply_errors(ideal, np.random.default_rng(seed + r))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                d = calib_data_from_log(log, sc.earth)
                res = calibrate(d)
        except RrinsError as exc:
            return f"{type(exc).__name__}: {str(exc)[:80]}"
        truth = CalibParams.from_sensor_errors(sc.errors, d.layout.H).vector(res.layout)
        P = truth.size
        for g in JUDGED:
            s = res.layout.slices[g]
            unit = GROUP_UNITS[g][0]
            err[g].append((res.x[:P][s] - truth[s]) / unit)
            bnd[g].append(res.std[s] / unit)
    return {g: (float(np.sqrt(np.mean(np.square(err[g])))),
                float(np.sqrt(np.mean(np.square(bnd[g]))))) for g in JUDGED}
