"""
Navigation drift: rotation modulation, with and without systematic errors
=========================================================================

After the paper's group 3 stops calibrate the biases (``joint``) on the MuJoCo gimbal, the
IMU navigates for 30 minutes from the truth with the gimbal either held still or running the
``4-position`` modulation schedule (the outer axis indexing through 0°, 180°, 270° and 90°).
The navigation phase takes the kinematic path: the gimbal's rotations are exact, without
servo dynamics, which is what keeps a 30 min run to a few seconds. Two sensor error sets:
the scenario's own (biases and white noise) and the same with 100 ppm-class scale factors
and misalignments added. The figure shows the horizontal position error, averaged over two
seeded runs: modulation averages the calibration's residual biases out, but it does not
cancel scale factors and misalignments, which the turning itself excites. The bias
calibration says so too: with those errors present its verdict is "not to be trusted" (they
do not fit a model of constant biases); the systematic calibration is the remedy.
"""

# %%
# The runs
# --------
# The bias calibration's verdicts are collected rather than shown as warnings.
import warnings

import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm
from rrins_mj.studies.drift import drift_runs

sc = rm.Scenario.paper(3)
duration_s = 1800.0
curves = {}
for error_set in ("scenario", "scale-misalignment"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", rm.InconsistentEstimateWarning)
        out = drift_runs(
            sc,
            duration_s=duration_s,
            modulations=("none", "4-position"),
            calibrations=("joint",),
            runs=2,
            seed=7,
            error_set=error_set,
            every_s=10.0,
        )
    untrusted = sum(
        issubclass(w.category, rm.InconsistentEstimateWarning) for w in caught
    )
    print(
        f"{error_set}: bias calibration not to be trusted in {untrusted} of 2 runs"
    )
    t_s = out["t_s"]
    for modulation in ("none", "4-position"):
        pos = out[f"{modulation}/joint"]["pos_err_m"]  # (runs, M, 3), ENU, m
        horizontal = np.linalg.norm(pos[..., :2], axis=-1).mean(axis=0)
        curves[error_set, modulation] = horizontal
        print(
            f"{error_set:18s} {modulation:10s}: horizontal error after "
            f"{duration_s / 60:.0f} min {horizontal[-1]:8.1f} m (mean of 2 runs)"
        )

# %%
# Horizontal error over time
# --------------------------
labels = {
    "scenario": "biases and noise",
    "scale-misalignment": "+ scale factors, misalignments",
}
fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
for (error_set, modulation), y in curves.items():
    gimbal = "gimbal still" if modulation == "none" else modulation
    ax.semilogy(
        t_s / 60.0,
        np.maximum(y, 1e-3),
        ls="-" if modulation == "none" else "--",
        color="C0" if error_set == "scenario" else "C3",
        label=f"{labels[error_set]}, {gimbal}",
    )
ax.set_xlabel("navigation time (min)")
ax.set_ylabel("horizontal position error (m)")
ax.set_title(
    "Navigation after a joint bias calibration (group 3 stops, mean of 2 runs)"
)
ax.grid(which="both", alpha=0.3)
ax.legend(fontsize=8)
plt.show()
