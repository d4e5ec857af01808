"""
Systematic calibration on the gimbal: scale factors, misalignments and biases
=============================================================================

``examples/systematic-calibration.toml`` gives a tetrahedral IMU 100 ppm-class scale
factors, 20″-class misalignments and biases, and runs ``gimbal-19``: 19 positions of
one-joint turns that the MuJoCo gimbal makes, 8 minutes of simulated time. The calibration
fits every scale factor, two misalignment angles per sensor and every bias from the stop
means and the gyro increments through the slews, against the gimbal's encoder angles. The
figure compares the estimated scale factors with the injected truth (left) and shows every
parameter's error in units of its own 1σ (right): a calibration whose bound is honest has
those mostly within ±2.
"""

# %%
# Simulate and calibrate
# ----------------------
import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm
from rrins_mj.core.units import PPM
from rrins_mj.estimation.calib import calibrate
from rrins_mj.estimation.calib.log_data import calib_data_from_log
from rrins_mj.estimation.calib.model import CalibParams
from rrins_mj.estimation.calib.report import model_options
from rrins_mj.io import resources

sc = rm.load_scenario(resources.examples_dir() / "systematic-calibration.toml")
log = rm.simulate(sc)  # MuJoCo: slews, settling, closed-form dwells
result = calibrate(
    calib_data_from_log(log, sc.earth), model_options("scale-misalignment")
)
print(
    f"chi-square {float(result.chi2):.0f} on {result.dof} degrees of freedom: "
    f"{'trusted' if bool(result.ok) else 'not to be trusted: ' + result.reason()}"
)

# %%
# The truth in the same parameters
# --------------------------------
# The simulator's errors, expressed as the calibration model's parameter vector.
layout = result.layout
H = np.asarray(log.axes)
truth = CalibParams.from_sensor_errors(
    sc.errors, H, np.asarray(sc.errors.accel_quadratic), None
).vector(layout)
P = layout.sensor_size
names = layout.names()[:P]
z = (result.x[:P] - truth[:P]) / result.std[:P]
print(f"{P} parameters, largest |error| / 1σ = {np.abs(z).max():.2f}")

# %%
# Estimate against truth
# ----------------------
fig, (ax_s, ax_z) = plt.subplots(
    1,
    2,
    figsize=(10, 4.5),
    layout="constrained",
    gridspec_kw={"width_ratios": [1, 1.6]},
)
for kind, marker in (("accel", "o"), ("gyro", "s")):
    sl = layout.slices[f"{kind} scale"]
    ax_s.errorbar(
        truth[sl] / PPM,
        result.x[sl] / PPM,
        yerr=result.std[sl] / PPM,
        fmt=marker,
        capsize=3,
        label=f"{kind} scale factors",
    )
lim = 1.1 * np.max(np.abs(truth[:P][[("scale" in nm) for nm in names]])) / PPM
ax_s.plot(
    [-lim, lim], [-lim, lim], color="0.5", lw=0.8, label="estimate = truth"
)
ax_s.set_xlabel("true scale-factor error (ppm)")
ax_s.set_ylabel("estimated scale-factor error (ppm)")
ax_s.set_title("Scale factors (1σ bars)")
ax_s.legend(fontsize=8)
ax_s.grid(alpha=0.3)

ax_z.axhspan(-2, 2, color="C2", alpha=0.12, label="±2σ")
ax_z.plot(np.arange(P), z, "o", ms=4)
starts = [sl.start for g, sl in layout.slices.items() if g != "base attitude"]
ax_z.set_xticks(
    [
        sl.start + (sl.stop - sl.start - 1) / 2
        for g, sl in layout.slices.items()
        if g != "base attitude"
    ],
    [g for g in layout.slices if g != "base attitude"],
    rotation=35,
    ha="right",
    fontsize=8,
)
for s in starts[1:]:
    ax_z.axvline(s - 0.5, color="0.7", lw=0.6)
ax_z.set_ylabel("(estimate − truth) / 1σ (dimensionless)")
ax_z.set_title(
    f"Every parameter, in its own 1σ (χ² {float(result.chi2):.0f} on {result.dof})"
)
ax_z.legend(fontsize=8, loc="upper right")
ax_z.grid(axis="y", alpha=0.3)
fig.suptitle(
    "Systematic calibration of a tetrahedral IMU on the MuJoCo gimbal (gimbal-19)"
)
plt.show()
