"""StopScheduleEnv: spaces, information bookkeeping against the CRLB, statistics of the
estimate against its bound, determinism, episode ends, Gymnasium conformance, vector envs."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rrins_mj as rm
from rrins_mj.envs import STOP_SCHEDULE_ID, register_envs
from rrins_mj.envs.stop_schedule import (
    COARSE_PLATFORM,
    FAST_PLATFORM,
    BiasInformation,
    StopScheduleEnv,
    _dcm_from_joints,
    _scalar_slew_time,
    cube_orientations_deg,
    default_catalogue_deg,
)
from rrins_mj.exceptions import ConfigurationError
from rrins_mj.frames import attitude_to_dcm, gimbal_angles, skew
from rrins_mj.scenario import PAPER_ALIGN_POSITIONS, PAPER_GROUPS
from rrins_mj.units import DPH

EARTH = rm.Earth.paper()
H = rm.tetrahedron().H
G3 = [(*att, 60.0) for att in PAPER_GROUPS[3]]


def _run(env, seed, stops, options=None):
    """Reset with a seed and play (roll, pitch, heading, dwell) stops; returns the trace."""
    obs, info = env.reset(seed=seed, options=options)
    trace = [(obs, info)]
    for stop in stops:
        out = env.step(env.encode_action(*stop))
        trace.append(out)
        if out[2] or out[3]:
            break
    return trace


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        nan_ok = a.dtype.kind == "f" and b.dtype.kind == "f"
        return np.array_equal(a, b, equal_nan=nan_ok)
    return a == b


# ------------------------------------------------------------------------------- geometry
def test_fast_dcm_and_catalogue():
    rng = np.random.default_rng(0)
    for roll, pitch, heading in rng.uniform(-3, 3, size=(20, 3)):
        q = gimbal_angles(roll, pitch, heading)
        np.testing.assert_allclose(_dcm_from_joints(*q), attitude_to_dcm(roll, pitch, heading),
                                   atol=1e-14)
    cube = cube_orientations_deg()
    assert cube.shape == (24, 3)
    exact = np.round(attitude_to_dcm(*np.radians(cube).T))
    C = attitude_to_dcm(*np.radians(cube).T)
    axis_aligned = np.all(np.abs(C - exact) < 1e-9, axis=(1, 2))
    assert axis_aligned.sum() == 16          # the 8 with body y vertical are moved to +-80 deg
    assert np.all(np.abs(cube[~axis_aligned, 1]) == 80.0)
    cat = default_catalogue_deg()
    assert cat.shape == (29, 3) and np.all(np.abs(cat[:, 1]) <= 80.0)
    D = attitude_to_dcm(*np.radians(cat).T)
    dist = np.abs(D[:, None] - D[None]).max(axis=(2, 3)) + np.eye(len(D))
    assert dist.min() > 1e-3                 # de-duplicated
    for p in list(PAPER_ALIGN_POSITIONS) + [a for g in PAPER_GROUPS.values() for a in g]:
        Cp = attitude_to_dcm(*np.radians(p))
        assert np.any(np.abs(D - Cp).max(axis=(1, 2)) < 1e-9), p


def test_action_encode_decode_round_trip():
    env = StopScheduleEnv(slew_mode="model")
    for stop in [(30, 75, 90, 60), (20, -65, 80, 5), (-170, 0, 350, 120), (180, 10, 180, 33)]:
        a = env.encode_action(*stop)
        assert env.action_space.contains(a)
        roll, pitch, heading, dwell = env.decode_action(a)
        np.testing.assert_allclose(attitude_to_dcm(roll, pitch, heading),
                                   attitude_to_dcm(*np.radians(stop[:3])), atol=1e-6)
        assert dwell == pytest.approx(stop[3], abs=1e-4)
    envd = StopScheduleEnv(slew_mode="model", action_type="discrete")
    assert envd.action_space.n == 29 * 3
    for k, att in enumerate(envd.catalogue_deg):
        for j, d in enumerate(envd.dwell_choices_s):
            i = envd.encode_action(*att, d)
            assert i == k * 3 + j
            assert np.allclose(np.degrees(envd.decode_action(i)[:3]) % 360, att % 360)
    with pytest.raises(ConfigurationError, match="catalogue"):
        envd.encode_action(1.0, 2.0, 3.0, 15.0)
    with pytest.raises(ConfigurationError, match="pitch"):
        env.encode_action(0, 85, 0, 60)


def test_scalar_slew_time_equals_model_predict():
    from rrins_mj.slewtime import SlewTimeModel

    rng = np.random.default_rng(1)
    for model in (SlewTimeModel.default(),
                  SlewTimeModel(rate=(0.5, 0.7, 0.9), accel=(1, 2, 3), settle_s=2.0,
                                coupling=0.3, profile="trapezoid")):
        fast = _scalar_slew_time(model)
        qa = rng.uniform(-3.2, 3.2, size=(200, 3))
        qb = rng.uniform(-3.2, 3.2, size=(200, 3))
        qb[:10] = qa[:10] + rng.normal(0, 1e-4, size=(10, 3))   # tiny moves: the settle ramp
        want = model.predict(qa, qb)
        got = [fast(tuple(a), tuple(b)) for a, b in zip(qa, qb, strict=True)]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------------- information
def _full_bias_cov(C, w, t, prior, delta_info, att_info, encoder):
    """Bias covariance from the full stacked Fisher matrix of paper.md §6.4 (no Schur trick).

    Unknowns [u (2n), phi_c (3, encoder only), delta_1..delta_K (3 each)], with m_k depending
    on u through diag(t) and on the stop's attitude error phi_k = phi_c + delta_k (encoder) or
    phi_k = delta_k (joint); priors: u ~ N(0, prior^-1), phi_c ~ att_info, delta ~ delta_info.
    """
    K, m = len(C), 2 * H.shape[0]
    nc = 3 if encoder else 0
    p = m + nc + 3 * K
    J = np.zeros((p, p))
    J[:m, :m] = np.diag(prior)
    J[m:m + nc, m:m + nc] = att_info * np.eye(nc)
    for k in range(K):
        G = np.zeros((m, p))
        G[:, :m] = np.diag(t)
        C_nb = C[k].T
        A = -np.concatenate((H @ C_nb @ skew(EARTH.f_n), H @ C_nb @ skew(EARTH.omega_ie_n)))
        if encoder:
            G[:, m:m + 3] = A
        G[:, m + nc + 3 * k:m + nc + 3 * k + 3] = A
        J += G.T @ (w[k][:, None] * G)
        sl = slice(m + nc + 3 * k, m + nc + 3 * k + 3)
        J[sl, sl] += delta_info * np.eye(3)
    return np.linalg.inv(J)[:m, :m]


@pytest.mark.parametrize("encoder_std", [None, 2e-6])
def test_incremental_information_equals_full_fisher(encoder_std):
    rng = np.random.default_rng(2)
    t = np.r_[np.full(4, 5e-6 * 9.8), np.full(4, 1e-4 * DPH)]
    prior = np.r_[np.full(4, 1e-3 * 9.8), np.full(4, 1.0 * DPH)]
    K = 4
    C = attitude_to_dcm(*rng.uniform(-1.2, 1.2, size=(3, K)))
    w = np.c_[rng.uniform(0.5, 2, (K, 4)) * 6000 / (5e-5) ** 2,
              rng.uniform(0.5, 2, (K, 4)) * 6000 / (2.4e-8) ** 2]
    info = BiasInformation(H, EARTH, t, prior, encoder_std)
    for k in range(K):
        info.add_stop(C[k], w[k])
    delta_info = 1.0 if encoder_std is None else encoder_std ** -2
    want = _full_bias_cov(C, w, t, (t / prior) ** 2, delta_info, 1.0, encoder_std is not None)
    got = info.covariance()
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())


@pytest.mark.parametrize("schedule, encoder", [
    (PAPER_GROUPS[1], None), (PAPER_GROUPS[3], None),
    (((0, 0, 0), (0, 0, 120), (0, 0, 240)), None),      # every pair singular, triple is not
    (PAPER_GROUPS[3], 1.0),
])
def test_information_equals_package_crlb(schedule, encoder):
    """The env's bound equals rrins_mj.bias_crlb (the prior changes it by < 0.1 %)."""
    from rrins_mj.estimation.observability import EncoderModel, bias_crlb, paper_noise

    C = attitude_to_dcm(*np.radians(np.array(schedule, float)).T)
    sf, sw = paper_noise(EARTH)
    t = np.r_[np.full(4, 5e-6 * 9.8), np.full(4, 1e-4 * DPH)]
    prior = np.r_[np.full(4, 1e-3 * 9.8), np.full(4, 1.0 * DPH)]
    enc = None if encoder is None else encoder * math.pi / 648000
    info = BiasInformation(H, EARTH, t, prior, enc)
    w = np.r_[np.full(4, sf ** -2), np.full(4, sw ** -2)]
    for Ck in C:
        info.add_stop(Ck, w)
    got = np.sqrt(np.diag(info.covariance())) * t
    encm = None if enc is None else EncoderModel(sigma=enc, per_axis=False)
    want = np.sqrt(np.diag(bias_crlb(C, earth=EARTH, axes=H, noise=(sf, sw), encoder=encm)))
    np.testing.assert_allclose(got, want, rtol=1e-3)


def test_linear_estimate_is_unbiased_and_matches_its_bound():
    """Model-mode episodes: the normalised estimate errors are N(0, 1) by the env's own bound."""
    env = StopScheduleEnv(slew_mode="model", init_pitch_deg=(0, 0))
    z = []
    for seed in range(250):
        *_, (obs, r, term, trunc, info) = _run(env, seed, G3 + [(30, 75, 90, 60)])
        assert term or trunc
        z.append(info["estimate_norm_error"] / info["norm_std"])
    z = np.array(z)                      # (250, 8)
    assert np.all(np.abs(z.mean(axis=0)) < 4 / math.sqrt(len(z)))
    var = (z ** 2).mean(axis=0)          # each ~ chi2(250)/250: sd 0.09
    assert np.all((var > 0.65) & (var < 1.4)), var
    assert 0.85 < var.mean() < 1.15


# ------------------------------------------------------------------------------- episodes
def test_rewards_terms_and_episode_ends():
    env = StopScheduleEnv(slew_mode="model", max_stops=3, target_accel_std_ug=0.01)
    trace = _run(env, 0, G3 + [(30, 75, 90, 60), (0, 0, 0, 60)])
    assert len(trace) == 4 and trace[-1][3] and not trace[-1][2]          # max_stops: truncated
    for _obs, r, _term, _trunc, info in trace[1:]:
        assert r == pytest.approx(info["reward_info"] + info["reward_terminal"])
        assert info["reward_info"] == pytest.approx(info["info_gain"] * 60.0
                                                    / info["step_time_s"])
        assert info["step_time_s"] == pytest.approx(info["slew_time_s"] + info["dwell_s"])
        assert info["info_gain"] >= 0
    last = trace[-1][4]
    assert last["reward_terminal"] == pytest.approx(-math.log10(last["final_norm_rms_std"]))
    assert trace[1][4]["reward_terminal"] == 0.0
    # the second stop of Group 3 makes the biases observable: the big gain is there
    gains = [tr[4]["info_gain"] for tr in trace[1:]]
    assert gains[1] > 0.3 and gains[0] < 0.1 and gains[1] > gains[2]
    # time budget: the last dwell is cut to what is left, truncated
    env = StopScheduleEnv(slew_mode="model", time_budget_s=100.0, reward_mode="penalty")
    trace = _run(env, 0, G3)
    obs, r, term, trunc, info = trace[-1]
    assert trunc and not term and info["elapsed_s"] == pytest.approx(100.0, abs=0.011)
    assert 20.0 < info["dwell_s"] < 60.0 and obs[0] == pytest.approx(1.0, abs=1e-4)
    assert info["reward_info"] == pytest.approx(info["info_gain"] - info["step_time_s"] / 100)
    # target reached: terminated, with a non-negative terminal reward
    env = StopScheduleEnv(slew_mode="model", target_accel_std_ug=20, target_gyro_std_dph=1e-3)
    trace = _run(env, 0, G3 + [(30, 75, 90, 60)])
    obs, r, term, trunc, info = trace[-1]
    assert len(trace) == 3 and term and not trunc and info["target_reached"]
    assert np.all(info["norm_std"] <= 1) and info["reward_terminal"] >= 0
    with pytest.raises(gym.error.ResetNeeded):
        env.step(env.encode_action(0, 0, 0, 60))


@pytest.mark.parametrize("criterion", ["worst", "mean"])
def test_progress_definition(criterion):
    env = StopScheduleEnv(slew_mode="model", criterion=criterion)
    u0 = env.prior_std / env.target_std
    for _obs, _r, _te, _tr, info in _run(env, 1, G3 + [(30, 75, 90, 30)])[1:]:
        p = np.clip(1 - np.log(info["norm_std"]) / np.log(u0), 0, 1)
        want = p.min() if criterion == "worst" else p.mean()
        assert info["progress"] == pytest.approx(want, abs=1e-12)
        np.testing.assert_allclose(info["crlb_std"], info["norm_std"] * env.target_std)


def test_observation_holds_no_truth():
    """Different true biases, same seed: identical observations and rewards."""
    kw = dict(slew_mode="model", accel_noise_ug=(5, 5), gyro_noise_dph=(5e-3, 5e-3),
              max_stops=2)
    a = StopScheduleEnv(accel_bias_ug=(100, 100), gyro_bias_dph=(0.01, 0.01), **kw)
    b = StopScheduleEnv(accel_bias_ug=(-300, -300), gyro_bias_dph=(0.04, 0.04), **kw)
    ta, tb = _run(a, 5, G3), _run(b, 5, G3)
    for x, y in zip(ta[1:], tb[1:], strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1] == y[1]
    assert not np.allclose(ta[-1][4]["accel_bias_true"], tb[-1][4]["accel_bias_true"])
    # ... and the estimates follow the truth, not the observation
    for tr in (ta, tb):
        info = tr[-1][4]
        assert np.all(np.abs(info["estimate_norm_error"]) < 5 * info["norm_std"])


@pytest.mark.parametrize("slew_mode", ["model", "physics"])
def test_reset_with_seed_reproduces_the_episode(slew_mode):
    env = StopScheduleEnv(slew_mode=slew_mode)
    stops = G3 if slew_mode == "physics" else G3 + [(30, 75, 90, 30), (160, 20, 80, 30)]
    one, two = _run(env, 7, stops), _run(env, 7, stops)
    assert _same(one, two)
    other = _run(env, 8, stops)
    assert not np.array_equal(one[-1][0], other[-1][0])


def test_physics_mode_agrees_with_model_mode():
    """Same seed and stops: slew times within the slew-time model's accuracy, same bound."""
    stops = G3 + [(30, 75, 90, 30)]
    penv = StopScheduleEnv(slew_mode="physics", init_pitch_deg=(0, 0))
    phys = _run(penv, 3, stops)
    model = _run(StopScheduleEnv(slew_mode="model", init_pitch_deg=(0, 0)), 3, stops)
    np.testing.assert_array_equal(phys[0][0], model[0][0])     # same start
    for p, m in zip(phys[1:], model[1:], strict=True):
        tp = p[4]["slew_time_s"] + p[4]["settle_time_s"]
        assert tp == pytest.approx(m[4]["slew_time_s"], rel=0.3, abs=1.0)
        assert p[4]["dwell_s"] == m[4]["dwell_s"]
        # the bounds differ only through the sample stds (~1 % each) and the settled attitude
        np.testing.assert_allclose(p[4]["norm_std"], m[4]["norm_std"], rtol=0.05)
    info = phys[-1][4]
    assert info["estimate_norm_error"] is not None
    assert np.all(np.abs(info["estimate_norm_error"]) < 5 * info["norm_std"])
    # the episode's StopMeans: the gimbal settled on the commanded attitudes, encoders agree
    sm = penv.stop_means()
    assert sm.n_stops == 3 and np.all(sm.count == [6000, 6000, 3000])
    for k, stop in enumerate(stops):
        cmd = attitude_to_dcm(*np.radians(stop[:3]))
        assert np.abs(rm.attitude_error(sm.dcm_true[k], cmd)).max() < 1e-6
        assert np.abs(rm.attitude_error(sm.dcm_encoder[k], sm.dcm_true[k])).max() < 1e-8
    np.testing.assert_array_equal(sm.meta["accel_bias_true"], info["accel_bias_true"])


def test_final_estimate_with_the_package_estimator():
    env = StopScheduleEnv(slew_mode="model", final_estimate="joint", max_stops=2)
    lin = StopScheduleEnv(slew_mode="model", max_stops=2)
    for seed in range(3):
        info = _run(env, seed, G3)[-1][4]
        ref = _run(lin, seed, G3)[-1][4]
        assert info["estimate_error"] is None, info["estimate_error"]
        # the nonlinear joint ML and its linearisation agree far inside the bound
        assert np.all(np.abs(info["estimate_norm_error"] - ref["estimate_norm_error"])
                      < 0.2 * info["norm_std"] + 0.05)
    one = StopScheduleEnv(slew_mode="model", final_estimate="joint", max_stops=1)
    info = _run(one, 0, G3[:1])[-1][4]
    assert info["n_stops"] == 1 and "not observable" in info["estimate_error"]


# ------------------------------------------------------------------------------- gymnasium
@pytest.mark.parametrize("slew_mode, action_type", [
    ("model", "continuous"), ("model", "discrete"), ("physics", "continuous"),
    ("physics", "discrete")])
def test_check_env(slew_mode, action_type):
    env = StopScheduleEnv(slew_mode=slew_mode, action_type=action_type)
    with warnings.catch_warnings():
        warnings.simplefilter("error")       # check_env's warnings are failures here
        check_env(env, skip_render_check=True)


def test_registration_and_make():
    register_envs()
    register_envs()                          # idempotent
    assert STOP_SCHEDULE_ID in gym.registry
    env = gym.make(STOP_SCHEDULE_ID, slew_mode="model")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (16,) and env.unwrapped.slew_mode == "model"
    env2 = gym.make("rrins_mj:rrins_mj/StopSchedule-v0", slew_mode="model",
                    action_type="discrete")
    assert isinstance(env2.action_space, gym.spaces.Discrete)
    env.close()
    env2.close()


def test_sync_vector_env_with_ragged_episodes():
    """Episodes of different lengths end in different envs: the infos must stack."""
    register_envs()
    envs = gym.make_vec(STOP_SCHEDULE_ID, num_envs=3, vectorization_mode="sync",
                        slew_mode="model")
    envs.reset(seed=0)
    envs.action_space.seed(0)
    ends, shapes = 0, set()
    for _ in range(60):
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        ends += int(np.sum(term | trunc))
        assert obs.shape == (3, 16) and np.all(np.isfinite(rew))
        if "schedule_deg" in info:
            shapes.add(info["schedule_deg"].shape)
    assert ends > 10 and shapes == {(3, 8, 3)}
    envs.close()


def test_async_vector_env_spawn():
    register_envs()
    envs = gym.make_vec(STOP_SCHEDULE_ID, num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"}, slew_mode="physics",
                        max_stops=2)
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 16)
        envs.action_space.seed(0)
        for _ in range(2):
            obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
            assert obs.shape == (2, 16) and rew.shape == (2,) and np.all(np.isfinite(rew))
        assert np.all(trunc | term)          # max_stops = 2
    finally:
        envs.close()


def test_render_rgb_array():
    env = StopScheduleEnv(slew_mode="model", render_mode="rgb_array", render_width=160,
                          render_height=120)
    env.reset(seed=0)
    env.step(env.encode_action(90, 0, 90, 10))
    try:
        img = env.render()
    except Exception as exc:  # no OpenGL on this machine
        pytest.skip(f"no headless OpenGL: {exc}")
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and img.std() > 1
    # rendering poses a platform but the env stays in model mode
    info = env.step(env.encode_action(0, 0, 0, 10))[4]
    assert info["settle_time_s"] == 0.0 and env.slew_mode == "model"
    assert not np.array_equal(env.render(), img)
    env.close()
    register_envs()      # check_env's render checks need the env's spec (gym.make)
    made = gym.make(STOP_SCHEDULE_ID, slew_mode="model", render_mode="rgb_array",
                    render_width=64, render_height=48)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(made.unwrapped)
    made.close()


def test_invalid_arguments_name_the_field():
    with pytest.raises(ConfigurationError, match="slew_mode"):
        StopScheduleEnv(slew_mode="fast")
    for kw, field in [({"action_type": "grid"}, "action_type"),
                      ({"time_budget_s": 0}, "time_budget_s"), ({"max_stops": 0}, "max_stops"),
                      ({"accel_bias_ug": (5, 1)}, "accel_bias_ug"),
                      ({"target_accel_std_ug": 2000.0}, "prior"),
                      ({"pitch_limit_deg": 90}, "pitch_limit_deg"),
                      ({"render_mode": "human"}, "render_mode")]:
        with pytest.raises(ConfigurationError, match=field):
            StopScheduleEnv(slew_mode="model", **kw)


def test_the_best_pair_earns_the_most():
    """Group 3 (|D|/cos^3 L = 1, paper.md §6.2) beats the paper's other pairs in the env."""
    env = StopScheduleEnv(slew_mode="model", max_stops=2)
    ret, worst = {}, {}
    for g, pair in PAPER_GROUPS.items():
        trace = _run(env, 0, [(*att, 60.0) for att in pair])
        ret[g] = sum(t[1] for t in trace[1:])
        worst[g] = trace[-1][4]["norm_std"].max()
    assert ret[3] > max(ret[1], ret[2]) and worst[3] < min(worst[1], worst[2])
    # the same two stops in one place teach nothing about the accelerometers: prior-limited
    trace = _run(env, 0, [(0, 0, 0, 60.0), (0, 0, 0, 60.0)])
    assert trace[-1][4]["progress"] < 0.05 and trace[-1][4]["reward_terminal"] < -1


@pytest.mark.parametrize("preset", [FAST_PLATFORM, COARSE_PLATFORM])
def test_faster_platform_presets_keep_the_bounds(preset):
    stops = G3 + [(30, 75, 90, 30)]
    fast = _run(StopScheduleEnv(slew_mode="physics", platform_kwargs=preset), 4, stops)
    model = _run(StopScheduleEnv(slew_mode="model"), 4, stops)
    assert len(fast) == len(model) == 4
    for f, m in zip(fast[1:], model[1:], strict=True):
        assert not f[4].get("settling_failed", False)
        np.testing.assert_allclose(f[4]["norm_std"], m[4]["norm_std"], rtol=0.05)
        assert f[4]["slew_time_s"] + f[4]["settle_time_s"] < m[4]["slew_time_s"] + 1.0


def test_reset_options_and_a_budget_spent_on_the_slew():
    env = StopScheduleEnv(slew_mode="model", time_budget_s=3.0)
    obs, info = env.reset(seed=0, options={"initial_attitude_deg": [0, 0, 0]})
    np.testing.assert_allclose(obs[1:7], [0, 0, 0, 1, 1, 1], atol=1e-7)
    obs, r, term, trunc, info = env.step(env.encode_action(90, 0, 90, 60))
    assert trunc and not info["stop_collected"] and info["dwell_s"] == 0
    assert info["n_stops"] == 0 and info["reward_terminal"] < -2
    with pytest.raises(ConfigurationError, match="initial_attitude_deg"):
        env.reset(options={"initial_attitude_deg": [0, 89, 0]})
    # the same seed with and without the override: same biases and noise
    a = StopScheduleEnv(slew_mode="model", max_stops=2)
    one = _run(a, 3, G3, options={"initial_attitude_deg": [0, 0, 0]})[-1][4]
    two = _run(a, 3, G3)[-1][4]
    np.testing.assert_array_equal(one["accel_bias_true"], two["accel_bias_true"])
    assert one["slew_time_s"] == two["slew_time_s"] and one["elapsed_s"] < two["elapsed_s"]
