"""
The paper's three groups: bias estimates against the truth
==========================================================

Each of the paper's three two-position groups (Tab. 2, shipped as
``examples/paper-group-1.toml`` .. ``paper-group-3.toml``) is simulated on the MuJoCo gimbal:
the servos slew the IMU between the two positions and the dwells are the closed-form
stationary samples of the settled stops. The ``joint`` estimator then gives every gyro and
accelerometer bias with its 1σ (the Cramér-Rao bound at the estimate). The figure shows
each estimate's error against the simulated truth with its 1σ bar: the errors stay within a
few σ, and the bars show how much the choice of the two positions matters.
"""

# %%
# Simulate and estimate
# ---------------------
# The scenarios carry their seed, so each run draws the same sensor noise.
import warnings

import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm
from rrins_mj.core.units import DPH, UG
from rrins_mj.io import resources

results = {}
for group in (1, 2, 3):
    sc = rm.load_scenario(
        resources.examples_dir() / f"paper-group-{group}.toml"
    )
    log = rm.simulate(sc)  # MuJoCo slews, closed-form dwells
    sm = log.stop_means()  # per-stop means, their spread, the true attitude
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = rm.estimate_biases(sm, earth=sc.earth, method="joint")
    n = sm.n_sensors
    err = np.r_[
        est.accel - sc.errors.accel_bias, est.gyro - sc.errors.gyro_bias
    ]
    results[group] = (err, est.stds, est.trusted)
    z = np.abs(err / est.stds)
    print(
        f"group {group}: largest |error| / 1σ = {z.max():.2f}; "
        f"verdict: {'trusted' if est.trusted else 'not to be trusted'}"
    )
    for w in caught:
        print(f"  warning: {w.message}")

# %%
# Errors with their 1σ
# --------------------
# Accelerometer errors in µg, gyro errors in °/h, one marker per group and sensor.
fig, (ax_a, ax_g) = plt.subplots(1, 2, figsize=(9, 4), layout="constrained")
sensors = np.arange(1, n + 1)
for i, (group, (err, std, _)) in enumerate(results.items()):
    x = sensors + (i - 1) * 0.2
    ax_a.errorbar(
        x,
        err[:n] / UG,
        yerr=std[:n] / UG,
        fmt="o",
        capsize=3,
        label=f"group {group}",
    )
    ax_g.errorbar(
        x,
        err[n:] / DPH,
        yerr=std[n:] / DPH,
        fmt="o",
        capsize=3,
        label=f"group {group}",
    )
for ax, unit, kind in ((ax_a, "µg", "accelerometer"), (ax_g, "°/h", "gyro")):
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xticks(sensors)
    ax.set_xlabel(f"{kind} (sensor number)")
    ax.set_ylabel(f"estimate − truth ({unit})")
    ax.grid(alpha=0.3)
ax_a.legend()
fig.suptitle(
    "Joint bias estimates of the paper's three groups: error and 1σ (MuJoCo gimbal)"
)
plt.show()
