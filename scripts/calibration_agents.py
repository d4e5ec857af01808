#!/usr/bin/env python3
"""Random, PPO, the optimiser and the gimbal-19 table on ``rrins_mj/Calibration-v0``: time to
target on the same seeds, then each schedule's errors through the MuJoCo gimbal.

    pip install -e ".[rl]"     # stable-baselines3 (torch CPU)
    python scripts/calibration_agents.py --episodes 20 --timesteps 80000 --runs 3 --budgets 450

The study is :mod:`rrins_mj.studies.calibration_agents`. Prints, per policy, how many of the
N episodes reach the target and their mean time to target (the environment's bound; exact
for its model); then, for one schedule of each policy (episode seed 0; the random policy's
first episode that reaches, else seed 0), the RMS error over R noise draws of every
parameter group when the schedule runs on the MuJoCo gimbal with the example
``systematic-calibration`` errors and is calibrated by the encoder method, beside the RMS of
the estimator's own bound (a Monte-Carlo figure over R runs: its relative uncertainty is
about 1 / sqrt(2 R m), m the group's parameters). Writes ``--json``.

The PPO defaults are the settings that learned (80k steps: 19 of 20 seeds reach, 445 CPU s
on a loaded 2-core machine). With stable-baselines3's defaults (2048-step rollouts, learning
rate 3e-4, entropy 0.01, no discount) 100k and 150k steps learned nothing: the most probable
action was "hold 5 s" on every seed (0 of 20 reached).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # one core: the machine is shared
os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from rrins_mj.core.exceptions import ConfigurationError  # noqa: E402
from rrins_mj.envs.calibration import CalibrationEnv  # noqa: E402
from rrins_mj.envs.calibration_config import JUDGED  # noqa: E402
from rrins_mj.studies import calibration_agents as ca  # noqa: E402
from rrins_mj.studies.optimize_calibration import GROUP_UNITS  # noqa: E402


def _summary(name, eps):
    t = [e.time_s for e in eps if e.reached]
    return {"policy": name, "episodes": len(eps), "reached": len(t),
            "mean_time_to_target_s": float(np.mean(t)) if t else None,
            "max_time_to_target_s": float(np.max(t)) if t else None,
            "mean_return": (float(np.mean([e.episode_return for e in eps]))
                            if all(math.isfinite(e.episode_return) for e in eps) else None),
            "worst_group_norm_median": float(np.median([max(e.group_norm.values())
                                                        for e in eps]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--episodes", type=int, default=20, help="episode seeds 0..N-1")
    ap.add_argument("--timesteps", type=int, default=80000, help="PPO training timesteps")
    ap.add_argument("--seed", type=int, default=0, help="PPO and optimiser seed")
    ap.add_argument("--runs", type=int, default=5, help="MuJoCo noise draws per schedule")
    ap.add_argument("--budgets", default="600,540,480,450,420",
                    help="optimiser budgets tried for the shortest one meeting the target, s")
    ap.add_argument("--ppo-lr", type=float, default=1e-3, help="PPO learning rate")
    ap.add_argument("--ppo-n-steps", type=int, default=512, help="PPO rollout length")
    ap.add_argument("--ppo-batch", type=int, default=128, help="PPO minibatch size")
    ap.add_argument("--ppo-ent", type=float, default=0.003, help="PPO entropy coefficient")
    ap.add_argument("--ppo-gamma", type=float, default=0.99, help="PPO discount")
    ap.add_argument("--json", type=Path, default=Path("calibration_agents.json"))
    args = ap.parse_args(argv)
    env = CalibrationEnv()
    c = env.config
    seeds = range(args.episodes)
    rows, chosen = [], {}

    eps = [ca.play(env, ca.random_policy, s) for s in seeds]
    rows.append(_summary("random", eps))
    chosen["random"] = next((e for e in eps if e.reached), eps[0])

    pol, opts = ca.table_policy("gimbal-19")
    eps = [ca.play(env, pol, s, opts) for s in seeds]
    rows.append(_summary("gimbal-19 (start 0,0,0)", eps))
    chosen["gimbal-19"] = eps[0]

    t0 = time.process_time()
    res = ca.optimise(c, args.seed)
    opt = ca.optimiser_prefix(c, res)
    rows.append({**_summary(f"optimiser ({c.time_budget_s:g} s budget)", [opt]),
                 "search_cpu_s": time.process_time() - t0})
    chosen["optimiser"] = opt
    shortest = None
    for b in sorted(float(x) for x in args.budgets.split(",")):
        try:
            r = ca.optimize_calibration(b, ca.optimiser_design(c), rng=np.random.default_rng(
                args.seed), search=ca.CalibSearch(progress=False))
        except ConfigurationError:
            continue
        u = ca.optimiser_prefix(c, r)
        if u.reached:
            shortest = {"budget_s": b, "time_to_target_s": u.time_s}
            break
    rows[-1]["shortest_budget_reaching"] = shortest

    try:
        model, cpu = ca.train_ppo(args.timesteps, args.seed, learning_rate=args.ppo_lr,
                                  n_steps=args.ppo_n_steps, batch_size=args.ppo_batch,
                                  ent_coef=args.ppo_ent, gamma=args.ppo_gamma)
    except ImportError:
        print("PPO skipped: stable-baselines3 is not installed (pip install -e '.[rl]')")
    else:
        eps = [ca.play(env, ca.ppo_policy(model), s) for s in seeds]
        rows.append({**_summary(f"PPO ({args.timesteps} steps)", eps), "train_cpu_s": cpu})
        chosen["PPO"] = eps[0]
        eps = [ca.play(env, ca.ppo_policy(model, deterministic=False), s) for s in seeds]
        rows.append(_summary("PPO, actions drawn from the policy", eps))
        chosen["PPO drawn"] = next((e for e in eps if e.reached), eps[0])

    print(f"time to target on rrins_mj/Calibration-v0, seeds 0..{args.episodes - 1} "
          f"(budget {c.time_budget_s:g} s; the environment's bound, exact for its model):")
    print(f"{'policy':<34}{'reached':>9}{'mean s':>9}{'max s':>9}{'return':>9}")
    for r in rows:
        m = r["mean_time_to_target_s"]
        mx = r["max_time_to_target_s"]
        print(f"{r['policy']:<34}{r['reached']:>4}/{r['episodes']:<4}"
              f"{'-' if m is None else f'{m:.0f}':>9}{'-' if mx is None else f'{mx:.0f}':>9}"
              f"{'-' if r['mean_return'] is None else format(r['mean_return'], '9.3f'):>9}")
        for k in ("train_cpu_s", "search_cpu_s"):
            if k in r:
                print(f"{'':<4}{k}: {r[k]:.0f} (CPU s, this machine)")
        if r.get("shortest_budget_reaching") is not None:
            s = r["shortest_budget_reaching"]
            print(f"{'':<4}shortest budget tried whose optimised schedule reaches: "
                  f"{s['budget_s']:g} s (at {s['time_to_target_s']:.0f} s)")
    print()
    print(f"MuJoCo gimbal, example errors, {args.runs} noise draws per schedule, encoder "
          "calibration: RMS error / RMS bound per group (Monte-Carlo over the draws)")
    print(f"{'schedule':<12}{'s':>5}" + "".join(f"{g[:5] + ' ' + g.split()[-1][:5]:>17}"
                                             for g in JUDGED))
    print(f"{'':<17}" + "".join(f"{GROUP_UNITS[g][1]:>17}" for g in JUDGED))
    mj = {}
    for name, ep in chosen.items():
        out = ca.mujoco_errors(c, ep, args.runs, 1000)
        mj[name] = out
        T = float(np.sum(ep.holds_s))
        if isinstance(out, str):
            print(f"{name:<12}{T:5.0f}  no estimate: {out}")
            continue
        print(f"{name:<12}{T:5.0f}" + "".join(f"{out[g][0]:>9.3g} /{out[g][1]:<6.3g}"
                                             for g in JUDGED))
    print("(s: the schedule's total hold time; the optimiser's body-y-vertical positions are "
          "run at pitch +-80 deg)")
    args.json.write_text(json.dumps({"rows": rows, "mujoco": mj, "runs": args.runs,
                                     "episodes": args.episodes}, indent=2,
                                    default=lambda o: None if o is None or (
                                        isinstance(o, float) and math.isnan(o)) else str(o)))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
