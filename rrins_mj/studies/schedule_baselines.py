"""Stop-scheduling policies on the Gymnasium environment: PPO against the baselines.

A PPO policy trained on ``rrins_mj/StopSchedule-v1`` (:func:`train`) is compared with the
paper's groups, random schedules, a constant policy and the CRLB schedule optimiser, each
played on the same episode seeds (:func:`evaluate`).

Environment: ``rrins_mj/StopSchedule-v1`` as registered: the slew-time model fitted on the
MuJoCo gimbal (~2500 steps/s), the ``"budget"`` reward (progress minus the fraction of the
300 s budget used, +1 on reaching the target, the shortfall from the target otherwise: every
episode that reaches the target returns >= 1, every other one < 1), 16 stops, continuous
actions, the episode's biases and noise drawn per seed; here the gimbal starts level at
heading 0 (:func:`env_kwargs`, so that every baseline, the optimiser's schedules included,
starts from the same attitude). An episode ends when every bias's Cramér-Rao std is below its
target (terminated) or the time budget or the stop limit is spent (truncated).

Baselines (:func:`baseline_policies`):

* ``paper group g``: the group's two positions, 60 s each, repeated until the episode ends;
* ``constant (never reaches)``: the same action every step (level, heading 0, 60 s): the
  biases never become observable, so it shows the return of a policy that never reaches;
* ``random``: uniform random actions (seeded);
* ``optimiser (K stops)``: :func:`rrins_mj.studies.optimize.optimize_schedule` with the env's
  criterion (largest std / target: ``criterion="max-std"``, ``reference`` = the env's
  targets) at the mean sensor noise, for the shortest total time whose bound is below a
  margin of the targets (bisection on the budget), repeated until the episode ends
  (:func:`optimiser_policy`).

The figure (:func:`comparison_figure`) and the table (:func:`comparison_table`) show every
policy's return, time and target rate. stable-baselines3 and torch (the ``[rl]`` extra) are
imported only by the functions that train (:func:`train`, :func:`tqdm_callback`), so the
module imports without that extra. The command line is ``scripts/train_schedule.py``.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from rrins_mj.core.paper import TAB2_GROUPS_DEG
from rrins_mj.core.progress import progress_bar
from rrins_mj.envs import register_envs
from rrins_mj.io.files import write_text_atomic
from rrins_mj.io.plotting import save_figure, subplots
from rrins_mj.studies.optimize import ScheduleResult, ScheduleSearch, optimize_schedule

__all__ = [
    "ProgressKind", "ENV_ID", "CONSTANT_STOP", "env_kwargs", "make_env", "env_config", "Policy",
    "CyclePolicy", "RandomPolicy", "SB3Policy", "run_episode",
    "evaluate", "eval_seeds", "optimiser_policy", "baseline_policies", "progress_callback",
    "tqdm_callback", "train", "comparison_title", "reach_line", "comparison_figure",
    "comparison_table", "write_results",
]

_log = logging.getLogger(__name__)

#: A (possibly wrapped) StopSchedule environment, as ``gymnasium.make`` returns it.
GymEnv = Any
#: A trained stable-baselines3 model (``PPO``).
Sb3Model = Any
#: Which training progress bar: stable-baselines3's if it can, tqdm's, or none.
ProgressKind = Literal["auto", "tqdm", "none"]

#: The environment trained on and evaluated (``rrins_mj.envs.STOP_SCHEDULE_ID``).
ENV_ID = "rrins_mj/StopSchedule-v1"
#: The never-reaching baseline's one stop: the start attitude, 60 s, every step.
CONSTANT_STOP = (0.0, 0.0, 0.0, 60.0)


def env_kwargs(budget_s: float | None = None, max_stops: int | None = None,
               reward_mode: str | None = None) -> dict[str, Any]:
    """Keyword arguments for ``gym.make`` used for training and for every evaluation.

    The registered id's configuration (v1: slew-time model, ``"budget"`` reward, 16 stops,
    300 s) except the start attitude, fixed level at heading 0, and any argument given here.
    (v0's ``"rate"`` reward is farmed by PPO with many short stops that never reach the target:
    return 6.06, 0 % reached; v1's ``"budget"`` reward makes reaching always pay most.)

    Parameters
    ----------
    budget_s : float, optional
        Episode time budget, s.
    max_stops : int, optional
        Episode stop limit.
    reward_mode : {"budget", "penalty", "rate"}, optional
        The environment's reward.

    Returns
    -------
    dict
        ``action_type``, the start attitude ranges (deg) and the overrides given.
    """
    kw: dict[str, Any] = dict(action_type="continuous", init_roll_deg=(0.0, 0.0),
                              init_pitch_deg=(0.0, 0.0), init_heading_deg=(0.0, 0.0))
    for key, value in (("time_budget_s", budget_s), ("max_stops", max_stops),
                       ("reward_mode", reward_mode)):
        if value is not None:
            kw[key] = value
    return kw


def make_env(env_id: str = ENV_ID, **kw: Any) -> GymEnv:
    """``gymnasium.make(env_id, **kw)`` after registering the package's environments.

    v0's "out of date" warning is silenced: choosing v0 is deliberate.
    """
    import gymnasium as gym

    register_envs()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id, **kw)


def env_config(env: GymEnv) -> dict[str, Any]:
    """The configuration that decides the task, read back from the environment."""
    base = env.unwrapped
    return {"env_id": env.spec.id, "slew_mode": base.slew_mode, "reward_mode": base.reward_mode,
            "max_stops": base.max_stops, "time_budget_s": base.time_budget_s,
            "action_type": base.action_type, "success_bonus": base.success_bonus,
            "terminal_weight": base.terminal_weight, "criterion": base.criterion}


# ------------------------------------------------------------------------------ policies
class Policy(Protocol):
    """What :func:`run_episode` plays: a name, a per-episode reset and one action per step."""

    name: str

    def reset(self, env: GymEnv, seed: int) -> None:
        """Start an episode of ``env`` drawn with ``seed``."""

    def act(self, env: GymEnv, obs: NDArray[Any]) -> Any:
        """The action for observation ``obs``."""


class CyclePolicy:
    """Play a fixed list of stops (roll, pitch, heading deg; dwell s), cyclically.

    Dwells are clipped to the environment's range and pitch to its limit.
    """

    def __init__(self, name: str, stops: Sequence[Sequence[float]]) -> None:
        self.name = name
        self.stops = [tuple(float(x) for x in s) for s in stops]
        self.k = 0

    def reset(self, env: GymEnv, seed: int) -> None:
        """Start again from the first stop."""
        self.k = 0

    def act(self, env: GymEnv, obs: NDArray[Any]) -> Any:
        """The next stop, encoded as the environment's action."""
        base = env.unwrapped
        r, p, h, d = self.stops[self.k % len(self.stops)]
        self.k += 1
        d = min(max(d, base.dwell_min_s), base.dwell_max_s)
        p = max(-base.pitch_limit_deg, min(base.pitch_limit_deg, p))
        return base.encode_action(r, p, h, d)


class RandomPolicy:
    """Uniform random continuous actions in [-1, 1]^4, from a Generator seeded per episode."""

    name = "random"

    def __init__(self) -> None:
        self.rng = np.random.default_rng(7919)

    def reset(self, env: GymEnv, seed: int) -> None:
        """Seed the draws with ``seed + 7919``."""
        self.rng = np.random.default_rng(seed + 7919)

    def act(self, env: GymEnv, obs: NDArray[Any]) -> NDArray[np.float32]:
        """Four uniform draws in [-1, 1]."""
        return self.rng.uniform(-1.0, 1.0, 4).astype(np.float32)


class SB3Policy:
    """A trained stable-baselines3 model, played deterministically."""

    def __init__(self, name: str, model: Sb3Model) -> None:
        self.name = name
        self.model = model

    def reset(self, env: GymEnv, seed: int) -> None:
        """Nothing to reset: the policy is stateless."""

    def act(self, env: GymEnv, obs: NDArray[Any]) -> Any:
        """The model's deterministic action for ``obs``."""
        action, _ = self.model.predict(obs, deterministic=True)
        return action


# ------------------------------------------------------------------------------ evaluation
def run_episode(env: GymEnv, policy: Policy, seed: int) -> dict[str, Any]:
    """Play one episode of ``env`` drawn with ``seed``.

    Returns
    -------
    dict
        ``return``, ``elapsed_s`` (s), ``target_reached``, ``n_stops``,
        ``final_max_norm_std`` (largest std / target at the end),
        ``estimate_norm_rms_error`` (None if the env gives none) and ``schedule_deg`` (the
        stops played: attitudes deg, dwells s, rounded to 0.01).
    """
    obs, info = env.reset(seed=int(seed))
    policy.reset(env, int(seed))
    ret, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(policy.act(env, obs))
        ret += float(r)
        done = term or trunc
    err = info.get("estimate_norm_rms_error")
    return {"return": ret, "elapsed_s": float(info["elapsed_s"]),
            "target_reached": bool(info["target_reached"]), "n_stops": int(info["n_stops"]),
            "final_max_norm_std": float(np.max(info["norm_std"])),
            "estimate_norm_rms_error": None if err is None else float(err),
            "schedule_deg": np.asarray(info["schedule_deg"]).round(2).tolist()}


def evaluate(env: GymEnv, policy: Policy, seeds: Sequence[int]) -> dict[str, Any]:
    """One episode of ``policy`` per seed, and their means.

    Returns
    -------
    dict
        ``policy`` (its name), ``episodes``, ``return_mean``, ``return_std``,
        ``success_rate`` (share that reached the target), ``time_to_target_s`` (mean over the
        reaching episodes, NaN if none), ``elapsed_mean_s``, ``stops_mean``,
        ``final_max_norm_std``, ``estimate_norm_rms_error``, ``first_schedule_deg`` and
        ``per_episode`` (every :func:`run_episode` row).
    """
    rows = [run_episode(env, policy, s) for s in seeds]

    def mean(key: str) -> float:
        vals = [r[key] for r in rows if r[key] is not None]
        return float(np.mean(vals)) if vals else float("nan")

    reached = [r["elapsed_s"] for r in rows if r["target_reached"]]
    return {"policy": policy.name, "episodes": len(rows), "return_mean": mean("return"),
            "return_std": float(np.std([r["return"] for r in rows])),
            "success_rate": float(np.mean([r["target_reached"] for r in rows])),
            "time_to_target_s": float(np.mean(reached)) if reached else float("nan"),
            "elapsed_mean_s": mean("elapsed_s"), "stops_mean": mean("n_stops"),
            "final_max_norm_std": mean("final_max_norm_std"),
            "estimate_norm_rms_error": mean("estimate_norm_rms_error"),
            "first_schedule_deg": rows[0]["schedule_deg"], "per_episode": rows}


def eval_seeds(seed: int, episodes: int) -> list[int]:
    """The evaluation episodes' seeds for training seed ``seed``: ``10000 + 1000 seed + i``."""
    return [10_000 + seed * 1000 + i for i in range(episodes)]


# ------------------------------------------------------------------------------ optimiser
def optimiser_policy(env: GymEnv, n_stops: int, *, margin: float,
                     seed: int) -> tuple[CyclePolicy, ScheduleResult]:
    """Shortest-time optimised schedule whose bound is below ``margin`` of the env targets.

    Parameters
    ----------
    env : StopSchedule environment
        Its layout, targets, mean noise, IMU rate, dwell range, pitch limit and time budget.
    n_stops : int
        Stops of the schedule.
    margin : float
        Largest std / target the schedule's bound may reach at the mean noise.
    seed : int
        Seed of the optimiser's differential evolution.

    Returns
    -------
    policy : CyclePolicy
        ``"optimiser (K stops)"``, the schedule repeated.
    result : ScheduleResult
        The schedule found (bisection on its total time, 7 steps; the whole budget if no
        shorter one is below ``margin``).
    """
    base = env.unwrapped
    n = base.layout.n
    ts = np.asarray(base.target_std, float)
    # the env's per-episode noise ranges (SI): their mean
    ranges = base.config.draw_ranges
    rng_f, rng_w = ranges.accel_noise, ranges.gyro_noise
    kw: dict[str, Any] = dict(
        earth=base.earth, noise=(float(np.mean(rng_f)), float(np.mean(rng_w))),
        imu_rate_hz=base.imu_rate_hz, axes=base.layout, criterion="max-std",
        reference=(ts[:n], ts[n:]), start=(0.0, 0.0, 0.0), min_dwell_s=base.dwell_min_s,
        seed=seed, search=ScheduleSearch(pitch_limit_deg=base.pitch_limit_deg, maxiter=80,
                                         popsize=10, grid_deg=10.0))
    lo_t, hi_t = n_stops * (base.dwell_min_s + 1.0), base.time_budget_s
    best = None
    for _ in range(7):  # bisection on the total time
        mid = 0.5 * (lo_t + hi_t)
        try:
            r = optimize_schedule(n_stops, time_budget_s=mid, **kw)
        except Exception:  # budget below the slews: too short
            lo_t = mid
            continue
        if r.value <= margin:
            best, hi_t = r, mid
        else:
            lo_t = mid
    if best is None:
        best = optimize_schedule(n_stops, time_budget_s=base.time_budget_s, **kw)
    stops = [(s.roll_deg, s.pitch_deg, s.heading_deg, s.dwell_s) for s in best.stops]
    return CyclePolicy(f"optimiser ({n_stops} stops)", stops), best


def baseline_policies(env: GymEnv, *, opt_stops: Sequence[int] = (2, 3), margin: float = 0.8,
                      seed: int = 0) -> tuple[list[Policy], dict[str, dict[str, Any]]]:
    """Every baseline, in the table's order: the paper's groups, constant, random, optimiser.

    Parameters
    ----------
    env : StopSchedule environment
        The optimiser's problem (:func:`optimiser_policy`).
    opt_stops : sequence of int
        Stop counts of the optimiser baselines (one each).
    margin : float
        Optimiser: bound / target to reach at the mean noise.
    seed : int
        Seed of the optimiser's search.

    Returns
    -------
    policies : list of Policy
    optimiser : dict
        Per optimiser policy name: ``schedule`` (:meth:`ScheduleResult.to_dict`) and
        ``search_wall_s`` (s).
    """
    policies: list[Policy] = [
        CyclePolicy(f"paper group {g}", [(*p, 60.0) for p in TAB2_GROUPS_DEG[g]])
        for g in sorted(TAB2_GROUPS_DEG)]
    policies.append(CyclePolicy("constant (never reaches)", [CONSTANT_STOP]))
    policies.append(RandomPolicy())
    opt_info: dict[str, dict[str, Any]] = {}
    for k in opt_stops:
        t0 = time.perf_counter()
        pol, res = optimiser_policy(env, k, margin=margin, seed=seed)
        policies.append(pol)
        opt_info[pol.name] = {"schedule": res.to_dict(),
                              "search_wall_s": time.perf_counter() - t0}
        _log.info("%s: %.1f s of search", pol.name, opt_info[pol.name]["search_wall_s"])
    return policies, opt_info


# ------------------------------------------------------------------------------ training
def progress_callback(kind: ProgressKind = "auto") -> tuple[bool, Any]:
    """``(progress_bar, callback)`` for ``PPO.learn``.

    ``"auto"``: stable-baselines3's bar (``progress_bar=True``) when ``rich`` is installed (it
    needs tqdm and rich), else :func:`tqdm_callback`; ``"tqdm"``: always the latter; ``"none"``.
    """
    if kind == "none":
        return False, None
    if kind == "auto" and all(importlib.util.find_spec(m) is not None for m in ("rich", "tqdm")):
        return True, None
    return False, tqdm_callback()


def tqdm_callback() -> Any:
    """A stable-baselines3 callback drawing a progress bar on a terminal
    (:func:`rrins_mj.core.progress.progress_bar`; none in a log).

    The postfix holds the mean return and the share of episodes that reached the target over
    the last 100 training episodes (the Monitor's ``ep_info_buffer``).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class TqdmCallback(BaseCallback):
        def _on_training_start(self) -> None:
            total = self.locals["total_timesteps"] - self.model.num_timesteps
            self.bar = progress_bar(total=total, unit="step", desc="PPO", dynamic_ncols=True,
                                    mininterval=0.5)
            self._shown = 0

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            buf = self.model.ep_info_buffer
            if buf and len(buf) and self.num_timesteps - self._shown >= 2048:
                self._shown = self.num_timesteps
                ret = float(np.mean([e["r"] for e in buf]))
                reached = [e["target_reached"] for e in buf if "target_reached" in e]
                post = {"ret": f"{ret:.3f}"}
                if reached:
                    post["reached"] = f"{100 * np.mean(reached):.0f}%"
                self.bar.set_postfix(post, refresh=False)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return TqdmCallback()


def train(timesteps: int, seed: int, kw: dict[str, Any], n_envs: int = 4,
          env_id: str = ENV_ID,
          progress: ProgressKind = "auto") -> tuple[Sb3Model, float, list[tuple[int, float]]]:
    """Train PPO (MLP 64x64, CPU, one torch thread) on ``n_envs`` copies of the environment.

    Parameters
    ----------
    timesteps : int
        Training steps (all environments together).
    seed : int
        Seed of the vectorised environments and of PPO.
    kw : dict
        ``gym.make`` keywords (:func:`env_kwargs`).
    n_envs : int
    env_id : str
    progress : {"auto", "tqdm", "none"}
        The progress bar (:func:`progress_callback`).

    Returns
    -------
    model : stable_baselines3.PPO
    wall_s : float
        Training time, s.
    curve : list of (int, float)
        Per training episode, per environment: the cumulative step count in that environment
        at its end and its return.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(lambda: make_env(env_id, **kw), n_envs=n_envs, seed=seed,
                        monitor_kwargs={"info_keywords": ("target_reached",)})
    n_steps = int(max(16, min(256, timesteps // n_envs)))
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=min(64, n_steps * n_envs),
                learning_rate=3e-4, gamma=0.99, ent_coef=0.0, seed=seed, verbose=0,
                device="cpu", policy_kwargs={"net_arch": [64, 64]})
    progress_bar, callback = progress_callback(progress)
    t0 = time.perf_counter()
    model.learn(total_timesteps=int(timesteps), callback=callback, progress_bar=progress_bar)
    wall = time.perf_counter() - t0
    curve: list[tuple[int, float]] = []
    for e in cast(Any, venv).envs:  # DummyVecEnv: its Monitor wrappers hold the returns
        curve += list(zip(np.cumsum(e.get_episode_lengths()).tolist(),
                          e.get_episode_rewards(), strict=True))
    venv.close()
    return model, wall, curve


# ------------------------------------------------------------------------------ results
def comparison_title(config: dict[str, Any]) -> str:
    """The figure's title: the id, its slew mode and its reward (:func:`env_config`)."""
    return (f"{config['env_id']} ({config['slew_mode']} slews, {config['reward_mode']} "
            "reward)")


def reach_line(config: dict[str, Any]) -> float | None:
    """The return every reaching episode attains (the budget reward's bonus), else None."""
    return config["success_bonus"] if config["reward_mode"] == "budget" else None


def comparison_figure(results: Sequence[dict[str, Any]], curve: Sequence[tuple[int, float]],
                      path: str | Path, title: str = "StopSchedule-v1",
                      reach_line: float | None = None) -> Path:
    """Returns, times and target rates of every policy, and the training curve, to ``path``.

    Parameters
    ----------
    results : sequence of dict
        :func:`evaluate` rows, in the figure's order (top down).
    curve : sequence of (int, float)
        :func:`train`'s training curve (empty: no curve).
    path : str or Path
        The PNG written.
    title : str
    reach_line : float, optional
        Draw the return every reaching episode attains (the budget reward's
        ``success_bonus``), which no non-reaching episode does.

    Returns
    -------
    Path
        ``path``.
    """
    names = [r["policy"] for r in results]
    fig, ax = subplots(1, 3, figsize=(15, 4.5))
    y = np.arange(len(names))
    ax[0].barh(y, [r["return_mean"] for r in results], xerr=[r["return_std"] for r in results],
               color="tab:blue")
    ax[0].set_yticks(y, names)
    if reach_line is not None:
        ax[0].axvline(reach_line, color="k", ls="--", lw=1,
                      label=f"every reaching episode returns ≥ {reach_line:g}")
        ax[0].legend(loc="lower left", fontsize=8)
    ax[0].set_xlabel("mean episode return")
    ax[0].invert_yaxis()
    ax[1].barh(y, [r["elapsed_mean_s"] for r in results], color="tab:orange")
    for i, r in enumerate(results):
        ax[1].text(r["elapsed_mean_s"], i, f" {100 * r['success_rate']:.0f} %", va="center")
    ax[1].set_yticks(y, [])
    ax[1].set_xlabel("mean episode time, s (label: target reached)")
    ax[1].invert_yaxis()
    if curve:
        ordered = sorted(curve)
        ret = np.array([c[1] for c in ordered])
        k = max(1, len(ret) // 50)
        smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
        ax[2].plot(np.arange(len(smooth)) / 1000.0, smooth)
    ax[2].set_xlabel("training episode (thousands)")
    ax[2].set_ylabel("return (moving mean)")
    ax[2].set_title("PPO training")
    fig.suptitle(f"{title}: PPO vs baselines on the same seeds")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def comparison_table(results: Sequence[dict[str, Any]]) -> str:
    """One line per :func:`evaluate` row: return (mean ± std), target rate, times, stops, the
    final largest std / target and the estimate's normalised RMS error."""
    lines = [f"{'policy':<24} {'return':>14} {'success':>8} {'t_target s':>10} {'time s':>8} "
             f"{'stops':>6} {'max u':>7} {'est err':>8}"]
    for r in results:
        lines.append(f"{r['policy']:<24} {r['return_mean']:7.3f} ±{r['return_std']:5.2f} "
                     f"{100 * r['success_rate']:7.0f}% {r['time_to_target_s']:10.1f} "
                     f"{r['elapsed_mean_s']:8.1f} {r['stops_mean']:6.2f} "
                     f"{r['final_max_norm_std']:7.3f} {r['estimate_norm_rms_error']:8.3f}")
    return "\n".join(lines)


def write_results(path: str | Path, record: dict[str, Any]) -> Path:
    """``record`` as indented JSON (NumPy values as numbers and lists, NaN/inf as null).

    Returns
    -------
    Path
        ``path``, written atomically.
    """
    return write_text_atomic(path, json.dumps(record, indent=1, default=_json))


def _json(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)
