"""
Aligning a recorded CSV log
===========================

A recorder gives a CSV file of gyro and accelerometer increments, not a simulation. This
example makes such a file: the analytic log of a tetrahedral IMU on a swaying, heaving base
(the kinematic platform: the exact motion, no gimbal and no servos, the paper's sensor
errors), written with :func:`rrins_mj.write_imu_csv` into a temporary directory. The file's
metadata block states the axes, the rate, the site and the noise, so
:func:`rrins_mj.read_imu_csv` needs nothing else to read it back, and
:func:`rrins_mj.align_log` aligns it. The figure shows the Kalman filter's roll, pitch and
heading errors over the log, against the truth of the simulation, with its ±1σ, and the
inertial-frame alignment's answer with its own. (The ``static`` method averages the whole
log: on a base swaying by degrees its answer is the mean attitude, not the attitude at any
instant, so it is left out.) The 1σ of both includes the sensor biases that no alignment of
a swaying IMU can tell from tilt and heading: the heading's accuracy limit is set by the
east gyro bias.
"""

# %%
# Write the log, read it back
# ---------------------------
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm
from rrins_mj.core.units import ARCSEC

earth = rm.Earth.paper()
motion = rm.MovingBase(
    [
        rm.Sway("x", 4.0, 8.0),
        rm.Sway("y", 2.0, 13.0),
        rm.Oscillation("z", 0.1, 6.0),
    ],
    centre_m=(0.0, 0.0, -1.0),
)
truth_log = rm.kinematic_log(
    motion,
    duration_s=120.0,
    earth=earth,
    attitude_deg=(1, 2, 30),
    lever_m=(0.1, 0.2, 1.0),
    errors=rm.SensorErrors.paper(),
    rng=5,
)

with tempfile.TemporaryDirectory() as tmp:
    path = rm.write_imu_csv(truth_log, Path(tmp) / "imu.csv")
    print(path.read_text().splitlines()[0])
    print(f"{path.stat().st_size / 1e6:.1f} MB")
    log = rm.read_imu_csv(path)  # layout, kind, rate and site from the file

# %%
# Align
# -----
# The recorded log has no truth; the simulation's is kept aside to judge the answers.
results = {
    m: rm.align_log(log, earth=earth, method=m) for m in ("inertial", "kf")
}


def attitude_errors(t_s, dcm_est):
    """(roll, pitch, heading) errors against the simulated truth at times t_s, rad."""
    k = np.clip(np.searchsorted(truth_log.t, t_s), 0, truth_log.t.size - 1)
    est = np.stack(rm.dcm_to_attitude(dcm_est), axis=-1)
    true = np.stack(rm.dcm_to_attitude(truth_log.C_bn[k]), axis=-1)
    return (est - true + np.pi) % (2 * np.pi) - np.pi


for name, res in results.items():
    err = attitude_errors(np.array([res.time_s]), res.dcm[None])[0] / ARCSEC
    print(
        f"{name:8s} at t = {res.time_s:6.1f} s: roll, pitch, heading error "
        f"{np.array2string(err, precision=1)} arcsec, 1σ "
        f"{np.array2string(res.std / ARCSEC, precision=1)} arcsec, "
        f"{'trusted' if res.verdict.trusted else 'not to be trusted'}"
    )

# %%
# Errors over the log with the stated 1σ
# --------------------------------------
kf = results["kf"]
err_kf = attitude_errors(kf.history_t, kf.history_dcm) / ARCSEC
std_kf = kf.history_std / ARCSEC
fig, axes = plt.subplots(
    3, 1, figsize=(8, 6.5), sharex=True, layout="constrained"
)
for i, (ax, name) in enumerate(
    zip(axes, ("roll", "pitch", "heading"), strict=True)
):
    ax.fill_between(
        kf.history_t,
        -std_kf[:, i],
        std_kf[:, i],
        color="C0",
        alpha=0.2,
        label="Kalman filter ±1σ",
    )
    ax.plot(kf.history_t, err_kf[:, i], color="C0", label="Kalman filter")
    r = results["inertial"]
    e = attitude_errors(np.array([r.time_s]), r.dcm[None])[0, i] / ARCSEC
    ax.errorbar(
        r.time_s,
        e,
        yerr=r.std[i] / ARCSEC,
        fmt="o",
        color="C1",
        capsize=3,
        label="inertial-frame (±1σ)",
    )
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_ylabel(f"{name} error (arcsec)")
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=8, ncol=3, loc="upper right")
axes[-1].set_xlabel("time in the log (s)")
fig.suptitle(
    "Alignment of a recorded CSV log on a swaying base (kinematic platform)"
)
plt.show()
