"""
The stop-schedule environment: a random and a heuristic policy
==============================================================

``rrins_mj/StopSchedule-v1`` is a Gymnasium environment: at each step the agent picks the
gimbal's next stop (roll, pitch, heading and dwell), the environment slews there (here the
slew-time model measured on the MuJoCo gimbal, not the physics, so an episode takes
milliseconds), collects the dwell and updates the Cramér-Rao bound of the eight biases. The
episode ends when every bias reaches its target 1σ or the time budget or the 16 stops run
out; the ``budget`` reward pays the progress towards the target minus the share of the
budget used, and a bonus on reaching it. No training library is needed to try it: this
example runs a seeded random policy and a fixed heuristic (three well-spread stops: level,
rolled 90° and turned 90° in heading, then pitched 80°, 30 s each) for eight episodes each
and plots the reward of every step. Both reach the target; the heuristic in three stops and
less time, hence the larger return.
"""

# %%
# Run the two policies
# --------------------
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

import rrins_mj  # noqa: F401  (registers the environments with Gymnasium)

env = gym.make("rrins_mj/StopSchedule-v1")
base = env.unwrapped
heuristic_stops = [
    (0.0, 0.0, 0.0),
    (90.0, 0.0, 90.0),
    (0.0, 80.0, 0.0),
]  # roll, pitch, heading


def run_episode(policy, seed):
    """Rewards of one episode, and whether it reached the target."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    rewards, done, step, info = [], False, 0, {}
    while not done:
        _, reward, terminated, truncated, info = env.step(policy(step))
        rewards.append(reward)
        done = terminated or truncated
        step += 1
    return np.array(rewards), bool(info.get("target_reached", False))


def random_policy(step):
    return env.action_space.sample()


def heuristic_policy(step):
    roll, pitch, heading = heuristic_stops[step % len(heuristic_stops)]
    return base.encode_action(roll, pitch, heading, 30.0)


episodes = {
    "random": [run_episode(random_policy, seed) for seed in range(8)],
    "heuristic": [run_episode(heuristic_policy, seed) for seed in range(8)],
}
for name, runs in episodes.items():
    returns = [r.sum() for r, _ in runs]
    reached = sum(ok for _, ok in runs)
    print(
        f"{name:9s}: mean return {np.mean(returns):.3f} over {len(runs)} episodes, "
        f"target reached in {reached}, mean length {np.mean([r.size for r, _ in runs]):.1f} "
        "steps"
    )

# %%
# Reward per step
# ---------------
# One line per episode; the last step of an episode carries the terminal reward.
fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
for name, color in (("random", "C1"), ("heuristic", "C0")):
    for i, (rewards, _) in enumerate(episodes[name]):
        ax.plot(
            np.arange(1, rewards.size + 1),
            rewards,
            "o-",
            color=color,
            alpha=0.6,
            label=f"{name} policy" if i == 0 else None,
        )
ax.xaxis.set_major_locator(MaxNLocator(integer=True))
ax.set_xlabel("step (stop number in the episode)")
ax.set_ylabel("reward per step (dimensionless)")
ax.set_title("rrins_mj/StopSchedule-v1: 8 seeded episodes per policy")
ax.grid(alpha=0.3)
ax.legend()
plt.show()
env.close()
