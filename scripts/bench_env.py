#!/usr/bin/env python3
"""Steps per second of the stop-schedule environment (single process, one core).

The configuration is ``rrins_mj/StopSchedule-v1``'s (the constructor's defaults) with the
slew-time model, and the same with MuJoCo physics slews (``rrins_mj/StopSchedulePhysics-v1``).
Targets: >= 100 steps/s with physics slews, >= 5000 steps/s with the slew-time
model. Random actions from a seeded generator (sampled before the clock starts); episodes
reset automatically when they end (reset time included). ``steps_per_s`` is per second of
this process's CPU time (one core; robust on a shared machine), ``steps_per_wall_s`` per
wall-clock second.

``coarse_slew_error``: what ``COARSE_PLATFORM`` (10 ms MuJoCo step) costs in fidelity: slew +
settle time of R random moves (seeded; roll and heading over the circle, pitch within +-80
deg, visited in sequence) against the same moves at a 1 ms step with the same settling
tolerances (``FAST_PLATFORM`` at 1 ms) and against the default Platform; mean and largest
difference, s.

``calibration_model_steps_per_s``: ``rrins_mj/Calibration-v0`` (slew-time model), and
``calibration_physics``: ``rrins_mj/CalibrationPhysics-v0`` against the bound MuJoCo sets on
it, the simulated slew seconds per step at the cost of a bare ``mj_step`` loop through the same
kind of slews (:func:`calibration_physics`; target ratio >= 0.8). Usage::

    python3 scripts/bench_env.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _run(env, n_steps: int, seed: int = 0) -> dict:
    """Step ``env`` n_steps times with seeded random actions; returns steps/s and counts."""
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(n_steps)]  # the agent's cost: not timed
    env.reset(seed=seed)
    episodes = 0
    # warm-up step (first-call caches, lazy imports)
    env.step(actions[0])
    env.reset(seed=seed + 1)
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            episodes += 1
            env.reset()
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return {"steps": n_steps, "episodes": episodes, "wall_s": round(dt, 4),
            "cpu_s": round(dc, 4), "steps_per_wall_s": round(n_steps / dt, 1),
            "steps_per_s": round(n_steps / max(dc, 1e-9), 1)}


def coarse_slew_error(moves: int, seed: int = 0) -> dict:
    """Slew + settle time of COARSE_PLATFORM against 1 ms references, over random moves."""
    from rrins_mj.envs.stop_schedule import COARSE_PLATFORM, FAST_PLATFORM
    from rrins_mj.sim.physics.platform import Platform

    rng = np.random.default_rng(seed)
    att = np.column_stack([rng.uniform(-180, 180, moves), rng.uniform(-80, 80, moves),
                           rng.uniform(0, 360, moves)])
    times = {}
    for name, kw in (("coarse_10ms", COARSE_PLATFORM),
                     ("same_tolerances_1ms", {**FAST_PLATFORM, "timestep": 0.001}),
                     ("default_1ms", {})):
        p = Platform(**kw)
        t = []
        for a in att:
            seg = p.slew_to(*a)
            t.append(seg.slew_time_s + seg.settle_time_s)
        p.close()
        times[name] = np.array(t)
    out = {"moves": moves, "seed": seed}
    for ref in ("same_tolerances_1ms", "default_1ms"):
        d = times["coarse_10ms"] - times[ref]
        out[f"vs_{ref}"] = {"mean_s": float(d.mean()),
                            "mean_sigma_s": float(d.std(ddof=1) / np.sqrt(moves)),
                            "max_abs_s": float(np.abs(d).max()),
                            "max_abs_relative": float(np.max(np.abs(d) / times[ref]))}
    out["mean_move_s"] = {k: float(v.mean()) for k, v in times.items()}
    return out


#: Moves of the bare-loop reference: (start, goal) attitudes (roll, pitch, heading), deg: the
#: calibration environment's single-joint turns (inner and outer 90 deg, middle 80 and 160).
_CALIB_MOVES = (((0, 0, 0), (90, 0, 0)), ((90, 0, 0), (90, 0, 270)), ((0, 0, 0), (0, 80, 0)),
                ((0, 80, 90), (0, -80, 90)), ((180, -80, 0), (180, 0, 0)))


def bare_slew_rate(platform, moves=_CALIB_MOVES) -> float:
    """Simulated seconds per wall second of a bare Python ``mj_step`` loop that replays slews.

    For each move the platform slews (``slew_to``) from rest at the start, giving the move's
    slew + settle time T; the bare loop then steps a copy of the same starting state through
    the same servo controls (the minimum-jerk setpoints, then the hold) for T. A moving gimbal
    costs MuJoCo more per step than one at rest (its constraint solver works), so this, not
    a loop at rest, is the bound on a slew.
    """
    import mujoco

    from rrins_mj.sim.physics.platform import _CONTINUOUS, minimum_jerk_path

    m = platform.model
    sim = wall = 0.0
    for start, goal in moves:
        platform.reset(*start)
        d = mujoco.MjData(m)
        mujoco.mj_copyData(d, m, platform.data)
        q_now = platform.encoder()
        dq = platform._joint_target(*goal) - q_now
        q_goal = q_now + np.where(_CONTINUOUS, np.mod(dq + np.pi, 2 * np.pi) - np.pi, dq)
        hold = platform.data.ctrl.copy()
        hold[platform._ix.ctrl_pos] = q_goal
        hold[platform._ix.ctrl_vel] = 0.0
        seg = platform.slew_to(*goal)
        T = seg.slew_time_s + seg.settle_time_s
        P, Vel, _ = minimum_jerk_path(q_now, q_goal, max_rate_rad_s=platform.servo.max_rate_rad_s,
                                      max_accel_rad_s2=platform.servo.max_accel_rad_s2,
                                      substeps=platform.substeps, timestep=platform.timestep)
        nstep = int(round(T / platform.timestep))
        ctrl = platform._trajectory_controls(P, Vel, hold, nstep).reshape(-1, m.nu)
        t0 = time.perf_counter()
        for c in ctrl:
            d.ctrl[:] = c
            mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        sim += nstep * platform.timestep
    return sim / wall


def calibration_physics(n_steps: int, repeats: int = 3, seed: int = 0) -> dict:
    """``rrins_mj/CalibrationPhysics-v0`` against the bound MuJoCo sets on it.

    The bound: the simulated slew (and settling) seconds per step, each simulated second at
    the cost of a bare Python ``mj_step`` loop through the same kind of slews
    (:func:`bare_slew_rate`); ``bare_at_rest`` is a loop at rest (``bare_step_rate``: cheaper
    per step, not the bound of a slew), for reference. The ratio is the env's simulated slew
    seconds per wall second over the bare slew loop's (best of ``repeats`` each, alternating:
    robust on a shared machine); holds are closed-form and cost only the bound's update.
    Seeded random actions, episodes reset as they end (reset time included).
    """
    from benchutil import bare_step_rate

    from rrins_mj.envs.calibration import CalibrationEnv

    env = CalibrationEnv(slew_mode="physics")
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(n_steps)]
    env.reset(seed=seed)
    env.step(actions[0])                     # warm-up (lazy imports, first-call caches)
    ref = CalibrationEnv(slew_mode="physics")._get_platform()
    best_env = best_bare = best_rest = 0.0
    sim_per_step = 0.0
    for r in range(repeats):
        env.reset(seed=seed + 1 + r)
        sim = 0.0
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, info = env.step(a)
            sim += info["turn_s"] + info["settle_s"]
            if term or trunc:
                env.reset()
        wall = time.perf_counter() - t0
        best_env = max(best_env, sim / wall)
        sim_per_step = sim / n_steps
        best_bare = max(best_bare, bare_slew_rate(ref))
        best_rest = max(best_rest, bare_step_rate(ref.model, ref.data, 5.0))
    env.close()
    ref.close()
    ratio = best_env / best_bare
    return {"steps": n_steps, "repeats": repeats,
            "sim_slew_s_per_step": sim_per_step,
            "env_sim_s_per_wall_s": best_env, "bare_slew_sim_s_per_wall_s": best_bare,
            "bare_at_rest_sim_s_per_wall_s": best_rest,
            "bound_steps_per_s": best_bare / sim_per_step,
            "steps_per_s": best_env / sim_per_step,
            "ratio": ratio, "target_ratio": 0.8, "within_target": bool(ratio >= 0.8)}


def bench_env(quick: bool = False) -> dict:
    """Measure the environment's step rate.

    Returns
    -------
    dict
        ``model_steps_per_s`` (slew-time model, raw env), ``model_gym_make_steps_per_s``
        (through ``gym.make``'s wrappers), ``model_no_estimate_steps_per_s`` (without the
        end-of-episode estimate), ``physics_steps_per_s`` (MuJoCo slews, default fidelity:
        1 ms step, 10 nrad settling), ``physics_fast_steps_per_s`` (``FAST_PLATFORM``: 5 ms,
        1 urad), ``physics_coarse_steps_per_s`` (``COARSE_PLATFORM``: 10 ms, 1 urad), the
        targets, and details. ``physics_meets_target`` is judged on the default fidelity.
        ``coarse_slew_error``: :func:`coarse_slew_error` over 200 moves (20 quick).
    """
    import gymnasium as gym

    from rrins_mj.envs import STOP_SCHEDULE_ID, register_envs
    from rrins_mj.envs.stop_schedule import COARSE_PLATFORM, FAST_PLATFORM, StopScheduleEnv

    register_envs()
    n_model = 3000 if quick else 30000
    n_phys = 6 if quick else 40
    out = {"target_model_steps_per_s": 5000, "target_physics_steps_per_s": 100}
    details = {}

    for key, kw in (("model", {}), ("model_no_estimate", {"final_estimate": None}),
                    ("model_discrete", {"action_type": "discrete"})):
        env = StopScheduleEnv(slew_mode="model", **kw)
        details[key] = _run(env, n_model)
        out[f"{key}_steps_per_s"] = details[key]["steps_per_s"]
        env.close()
    env = gym.make(STOP_SCHEDULE_ID, slew_mode="model")
    details["model_gym_make"] = _run(env, n_model)
    out["model_gym_make_steps_per_s"] = details["model_gym_make"]["steps_per_s"]
    env.close()

    for key, kw in (("physics", {}), ("physics_fast", {"platform_kwargs": FAST_PLATFORM}),
                    ("physics_coarse", {"platform_kwargs": COARSE_PLATFORM})):
        env = StopScheduleEnv(slew_mode="physics", **kw)
        details[key] = _run(env, n_phys)
        out[f"{key}_steps_per_s"] = details[key]["steps_per_s"]
        env.close()
    out["coarse_slew_error"] = coarse_slew_error(20 if quick else 200)
    # the calibration-schedule environment: model steps/s, physics against MuJoCo's bound
    from rrins_mj.envs.calibration import CalibrationEnv

    env = CalibrationEnv()
    details["calibration_model"] = _run(env, 300 if quick else 3000)
    out["calibration_model_steps_per_s"] = details["calibration_model"]["steps_per_s"]
    out["calibration_physics"] = calibration_physics(10 if quick else 60)
    out["details"] = details
    out["quick"] = bool(quick)
    out["model_meets_target"] = bool(out["model_steps_per_s"] >= 5000)
    out["physics_meets_target"] = bool(out["physics_steps_per_s"] >= 100)
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps and moves: a smoke run")
    args = ap.parse_args()
    res = bench_env(args.quick)
    print(json.dumps(res, indent=2, default=lambda o: np.asarray(o).tolist()))
