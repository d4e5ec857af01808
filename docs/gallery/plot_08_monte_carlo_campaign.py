"""
A Monte Carlo campaign: do the errors match the bound?
======================================================

:func:`rrins_mj.run_campaign` runs one scenario many times with fresh sensor noise: the
MuJoCo gimbal's slews are simulated once (on a still base they are deterministic) and each
run draws its own errors from ``SeedSequence(seed).spawn(runs)[i]``, so the results do not
depend on the number of workers. Here the paper's group 3 runs 40 times in this process.
For every bias the figure sets the RMS error over the runs of three estimators beside the
Cramér-Rao bound (the 1σ any unbiased estimator can reach with these stops and this noise):
``joint`` sits at the bound; the paper's own estimator, which solves each combination of
three sensors apart (linearised) and averages them, does not; ``encoder``, which takes the
rotation between the stops from the gimbal's encoders, knows more than the bound assumes
and goes below it.
"""

# %%
# The campaign
# ------------
import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm

sc = rm.Scenario.paper(3).replace(seed=2024)  # the campaign seed
runs = 40
result = rm.run_campaign(sc, runs, jobs=1, progress=False, plots=False)
print(
    f"{result.runs} runs in {result.wall_s:.1f} s (physics once: {result.ideal_s:.1f} s)"
)
v = result.values  # name -> (runs,) array, units in the names
n = 4

# %%
# RMS error against the bound, per bias
# -------------------------------------
methods = ("paper", "joint", "encoder")
fig, (ax_a, ax_g) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
for ax, kind, unit in ((ax_a, "accel", "ug"), (ax_g, "gyro", "dph")):
    x = np.arange(1, n + 1)
    for j, method in enumerate(methods):
        rms = [
            np.sqrt(np.mean(v[f"{method}.{kind}_err_{unit}.{i}"] ** 2))
            for i in x
        ]
        ax.bar(
            x + (j - 1) * 0.25, rms, width=0.25, label=f"{method}: RMS error"
        )
    crlb = [np.mean(v[f"crlb.{kind}_std_{unit}.{i}"]) for i in x]
    ax.plot(x, crlb, "k_", ms=30, mew=2, label="Cramér-Rao bound (1σ)")
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xlabel(
        f"{'accelerometer' if kind == 'accel' else 'gyro'} (sensor number)"
    )
    ax.set_ylabel(
        f"RMS error over {runs} runs ({'µg' if unit == 'ug' else '°/h'})"
    )
    ax.grid(axis="y", which="both", alpha=0.3)
ax_a.legend(fontsize=8)
fig.suptitle(
    f"Monte Carlo campaign, paper group 3 on the MuJoCo gimbal ({runs} seeded runs)"
)
plt.show()

# %%
# The joint estimator's error over its bound, pooled over the eight biases, should have an
# RMS of 1; with 40 runs the RMS is known to a few per cent.
ratios = np.concatenate(
    [
        v[f"joint.{k}_err_{u}.{i}"] / v[f"crlb.{k}_std_{u}.{i}"]
        for k, u in (("accel", "ug"), ("gyro", "dph"))
        for i in range(1, n + 1)
    ]
)
print(
    f"joint: RMS of error / bound = {np.sqrt(np.mean(ratios**2)):.3f} "
    f"({ratios.size} values)"
)
