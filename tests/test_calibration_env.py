"""The calibration-schedule environment: Gymnasium's checks for both ids, reproducibility, the
budget reward's guarantee on real episodes, and the gimbal-19 table played through it (it
reaches the target; its bound is fisher_information's of the same schedule)."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rrins_mj  # noqa: F401  (registers the ids)
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.envs import CALIBRATION_ID, CALIBRATION_PHYSICS_ID
from rrins_mj.envs.calibration import CalibrationEnv, table_actions
from rrins_mj.estimation.calib import CalibParams
from rrins_mj.estimation.calib.observability import fisher_information
from rrins_mj.estimation.information import inverse_diagonal, sym_inverse
from rrins_mj.motion.calib_schedule import get_calib_schedule
from rrins_mj.sim.calibration import schedule_data

GIMBAL_19 = get_calib_schedule("gimbal-19")


def _episode(env, seed, actions=None, options=None):
    """Observations, rewards, infos of one episode (seeded random actions unless given)."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed, options=options)
    out_obs, rewards, infos = [obs], [], []
    for k in range(10_000):
        a = env.action_space.sample() if actions is None else actions[k]
        obs, r, term, trunc, info = env.step(a)
        out_obs.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            return np.array(out_obs), np.array(rewards), infos
    raise AssertionError("episode did not end")


def test_check_env_model():
    check_env(gym.make(CALIBRATION_ID).unwrapped)


def test_check_env_physics_short():
    env = gym.make(CALIBRATION_PHYSICS_ID, max_steps=3, holds_s=(5.0,)).unwrapped
    check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id,steps", [(CALIBRATION_ID, None), (CALIBRATION_PHYSICS_ID, 3)])
def test_same_seed_same_trajectory(env_id, steps):
    kw = {} if steps is None else {"max_steps": steps, "holds_s": (5.0,)}
    runs = []
    for _ in range(2):
        env = gym.make(env_id, **kw)
        runs.append(_episode(env, 7))
        env.close()
    (o1, r1, i1), (o2, r2, i2) = runs
    assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes()
    assert i1[-1]["crlb_std"].tobytes() == i2[-1]["crlb_std"].tobytes()
    env = gym.make(env_id, **kw)
    o3, _, _ = _episode(env, 8)
    env.close()
    assert o3.tobytes() != o1.tobytes()


def _check_return(env, rewards, infos):
    """The return equals P_N - tau_N + terminal; reaching returns >= B, the others < 1."""
    c = env.unwrapped.config
    last = infos[-1]
    G = float(np.sum(rewards))
    tau = min(last["elapsed_s"], c.time_budget_s) / c.time_budget_s
    assert G == pytest.approx(last["progress"] - tau + last["reward_terminal"], abs=1e-9)
    if last["target_reached"]:
        assert last["progress"] == 1.0 and last["reward_terminal"] == c.success_bonus
        assert G >= c.success_bonus and G == pytest.approx(1 - tau + c.success_bonus)
    else:
        assert last["progress"] < 1.0 and last["reward_terminal"] <= 0.0 and G < 1.0
    # dense: each step is its progress gain minus its share of the budget
    for info in infos:
        share = info["step_time_s"] / c.time_budget_s
        assert info["reward_info"] <= info["info_gain"] + 1e-12
        assert info["reward_info"] >= info["info_gain"] - share - 1e-12
    return G


def test_budget_reward_guarantee_on_episodes():
    env = gym.make(CALIBRATION_ID)
    start, actions = table_actions(GIMBAL_19, env.unwrapped.config)
    _, r, infos = _episode(env, 0, actions, {"start_deg": start})
    reached = [_check_return(env, r, infos)]
    assert infos[-1]["target_reached"]
    missed = []
    for seed in range(6):
        _, r, infos = _episode(env, seed)
        (reached if infos[-1]["target_reached"] else missed).append(
            _check_return(env, r, infos))
    assert missed and min(reached) > max(missed)


def test_gimbal_19_reaches_the_target_at_fisher_informations_bound():
    env = CalibrationEnv()
    c = env.config
    start, actions = table_actions(GIMBAL_19, c)
    _, _, infos = _episode(env, 0, actions, {"start_deg": start})
    last = infos[-1]
    assert last["target_reached"] and all(v <= 1.0 for v in last["group_norm"].values())
    assert last["elapsed_s"] < GIMBAL_19.duration_s() + 19 * 1.0 < c.time_budget_s
    # the same schedule (its positions, the turn times and holds played) through the
    # simulator's schedule data and the core's Fisher information
    sched = env.schedule()
    K = sched.n_positions          # the table reaches the target before its last position
    assert 10 < K <= GIMBAL_19.n_positions
    np.testing.assert_allclose(sched.joint_angles_deg(), GIMBAL_19.joint_angles_deg()[:K],
                               atol=1e-9)
    n = c.sensors.n
    data = schedule_data(sched, truth=CalibParams.zeros(n), earth=c.earth, layout=c.sensors,
                         noise=c.noise)
    F = fisher_information(data.geometry(), np.eye(3), data.variance(), c.params,
                           c.noise.encoder_sigma)
    with_prior = np.sqrt(np.diagonal(sym_inverse(F + np.diag(1 / c.prior_std**2))))
    np.testing.assert_allclose(last["crlb_std"], with_prior, rtol=1e-9)
    # the prior (100 typical sizes) moves no bound by more than 1e-3
    np.testing.assert_allclose(last["crlb_std"], np.sqrt(np.diagonal(sym_inverse(F))),
                               rtol=1e-3)


def test_middle_joint_stays_within_its_range():
    env = CalibrationEnv()
    for seed in range(3):
        _, _, infos = _episode(env, seed)
        mid = np.array([i["encoder_rad"][1] for i in infos])
        assert np.all(np.abs(mid) <= math.radians(80) + 1e-12)


def test_bad_settings_are_refused():
    with pytest.raises(ConfigurationError, match="targets"):
        CalibrationEnv(targets=(("accel scale", 0.1),))
    with pytest.raises(ConfigurationError, match="success_bonus"):
        CalibrationEnv(success_bonus=0.5)
    with pytest.raises(ConfigurationError, match="start_deg"):
        CalibrationEnv(start_deg=(0.0, 90.0, 0.0))
    env = CalibrationEnv()
    env.reset(seed=0)
    with pytest.raises(ConfigurationError, match="action"):
        env.step(np.array([99, 0, 0]))


def test_ppo_trains_a_few_steps():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    env = gym.make(CALIBRATION_ID)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_study_plays_the_table_and_random_actions_on_the_same_seeds():
    from rrins_mj.studies import calibration_agents as ca

    env = CalibrationEnv()
    policy, options = ca.table_policy("gimbal-19")
    a, b = (ca.play(env, policy, s, options) for s in (0, 1))
    assert a.reached and a.time_s == b.time_s and a.holds_s.size == env.n_positions
    r1, r2 = ca.play(env, ca.random_policy, 3), ca.play(env, ca.random_policy, 3)
    assert r1.elapsed_s == r2.elapsed_s and r1.episode_return == r2.episode_return


def test_the_bound_inverse_agrees_with_the_eigendecomposition():
    """``inverse_diagonal`` (Cholesky, the environment's per-step bound) against
    ``sym_inverse`` on a badly scaled positive definite matrix, and its fallback: inf for an
    unobservable direction."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(48, 120))
    scale = np.logspace(-6, 6, 48)
    S = (A @ A.T) * np.outer(scale, scale)
    np.testing.assert_allclose(inverse_diagonal(S), np.diagonal(sym_inverse(S)), rtol=1e-9)
    d = inverse_diagonal(np.diag([4.0, 0.0, 1.0]))
    assert d[0] == 0.25 and np.isinf(d[1]) and d[2] == 1.0
