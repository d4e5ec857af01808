"""
A gyro fails during a calibration: detection and reconfiguration
================================================================

``examples/fault-reconfigure.toml`` runs the paper's group 3 pair of stops and two further
stops on the MuJoCo gimbal while gyro 4 steps by 0.05 °/h (ten times its per-sample noise)
in the middle of the second dwell. The parity test of the four gyros raises the alarm; with
four sensors parity cannot say which one failed, so the chain isolates it with the Earth's
invariants, using the data before the estimated onset to calibrate and the later stops to
tell the candidates apart. The faulty sensor is excluded and the biases are estimated with
the three healthy ones. The figure shows the parity statistic against its threshold (top),
and the gyro bias errors with 1σ of an estimate that ignores the fault beside those of the
reconfigured one (bottom).
"""

# %%
# Simulate, detect, reconfigure
# -----------------------------
import warnings

import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm
from rrins_mj.core.units import DPH
from rrins_mj.estimation.fdi.reconfigure import (
    calibrate_and_align,
    reconfigure,
)
from rrins_mj.io import resources

sc = rm.load_scenario(resources.examples_dir() / "fault-reconfigure.toml")
log = rm.simulate(sc)  # MuJoCo slews, closed-form dwells, seeded
rec, healthy = reconfigure(log, earth=sc.earth)
print(
    f"excluded (1-based): {rec.excluded_sensors()}, isolated by {rec.isolated_by['gyro']}, "
    f"alarm at {rec.alarm_time_s['gyro']:.1f} s; "
    f"{'trusted' if rec.trusted else 'not to be trusted: ' + rec.reason}"
)
for note in rec.notes:
    print(" -", note)

# %%
# Estimates with and without the faulty gyro
# ------------------------------------------
# The naive estimate uses all four sensors; its verdict says whether it can be trusted.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", rm.InconsistentEstimateWarning)
    naive = rm.estimate_biases(
        log.stop_means(), earth=sc.earth, method="joint"
    )
fixed = calibrate_and_align(healthy, earth=sc.earth)["estimate"]
kept = list(rec.kept_sensors)
true_gyro = sc.errors.gyro_bias
n = log.n_sensors
print(
    f"all four sensors: {'trusted' if naive.trusted else 'not to be trusted'}; "
    f"healthy three: {'trusted' if fixed.trusted else 'not to be trusted'}"
)

# %%
# The figure
# ----------
g = rec.report.gyro
t_stat = log.t[g.index]
fig, (ax_p, ax_b) = plt.subplots(2, 1, figsize=(8, 6.5), layout="constrained")
ax_p.semilogy(t_stat, g.statistic, lw=0.8, label="gyro parity statistic")
ax_p.axhline(g.threshold, color="C3", ls="--", label="threshold")
ax_p.axvline(
    sc.errors.faults[0].start_s, color="0.3", ls=":", label="true onset"
)
ax_p.set_ylim(1e-3, None)
ax_p.set_xlabel("time (s)")
ax_p.set_ylabel("test statistic (dimensionless)")
ax_p.set_title("Parity test of the four gyros (window statistic)")
ax_p.legend(fontsize=8)
ax_p.grid(alpha=0.3)

sensors = np.arange(1, n + 1)
naive_err = (naive.gyro - true_gyro) / DPH
ax_b.errorbar(
    sensors - 0.1,
    naive_err,
    yerr=naive.stds[n:] / DPH,
    fmt="o",
    capsize=3,
    color="C3",
    label="all four sensors (fault ignored)",
)
fixed_err = (fixed.gyro - true_gyro[kept]) / DPH
ax_b.errorbar(
    np.asarray(kept) + 1 + 0.1,
    fixed_err,
    yerr=fixed.stds[len(kept) :] / DPH,
    fmt="s",
    capsize=3,
    color="C0",
    label="healthy three (reconfigured)",
)
ax_b.axhline(0.0, color="0.5", lw=0.8)
ax_b.set_yscale(
    "symlog", linthresh=2e-4
)  # linear within ±2e-4 °/h, where the 1σ are
ax_b.set_ylim(-1e-2, 0.1)
ax_b.set_xticks(sensors)
ax_b.set_xlabel("gyro (sensor number)")
ax_b.set_ylabel("estimate − truth (°/h)")
ax_b.set_title("Gyro bias errors with 1σ")
ax_b.legend(fontsize=8)
ax_b.grid(alpha=0.3)
fig.suptitle(
    "Fault detection and reconfiguration (MuJoCo gimbal, gyro 4 steps 0.05 °/h)"
)
plt.show()
