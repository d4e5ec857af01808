"""
A swaying base: what the sway leaves in the bias estimates
==========================================================

``examples/sway.toml`` puts the paper's group 3 pair of stops (60 s dwells) on a base that
rolls about its x axis, about a centre 2 m below the gimbal. Here the sway's amplitude is
swept at two periods on the MuJoCo gimbal: the base is driven in the physics (six joints
with a heavy armature), the gimbal's servos hold their joints against it, and every dwell
is stepped. With a 5 s period each 60 s dwell holds 12 whole periods and the sway averages
out of the stop means; with 8 s it holds 7.5 periods and half a period is left in them. The
figure shows the accelerometer bias error (RMS over the four sensors) of three estimators
against the amplitude. ``joint`` and ``encoder`` work on the stop means; ``encoder``, which
knows the rotation between the stops, degrades far more slowly than ``joint``, but both see
that the base moves during the stops and call every result here not to be trusted. The
Kalman filter of :func:`rrins_mj.align_log`, which uses the whole log and the gimbal's
encoders, holds its error at the level of its own 1σ (tens of µg: on two stops the
accelerometer biases are weakly observable to it) and calls its results trusted.
"""

# %%
# The sweep
# ---------
# One seeded run per amplitude and period (the scenario's seed fixes the sensor noise). The
# same stop means go to two estimators: ``joint``, which estimates each stop's attitude, and
# ``encoder``, which takes the rotation between the stops from the gimbal's encoders. The
# whole log goes to the Kalman filter, which follows the motion sample by sample. Their
# verdicts are printed (the warnings that say why are silenced here).
import warnings

import matplotlib.pyplot as plt
import numpy as np

import rrins_mj as rm
from rrins_mj.core.units import UG
from rrins_mj.io import resources

base = rm.load_scenario(resources.examples_dir() / "sway.toml")
centre_m = base.base_motion.centre_m
amplitudes_deg = np.array([0.001, 0.01, 0.1])
periods_s = (5.0, 8.0)
methods = ("joint", "encoder", "kf")


def accel_bias(log, sc, method):
    """Accelerometer bias estimate (m/s^2) and whether it is to be trusted."""
    if method == "kf":
        res = rm.align_log(log, earth=sc.earth, method="kf")
        return res.kalman.accel_bias_mps2, res.verdict.trusted
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rm.InconsistentEstimateWarning)
        est = rm.estimate_biases(
            log.stop_means(), earth=sc.earth, method=method
        )
    return est.accel, est.trusted


rms_err_ug = {(p, m): [] for p in periods_s for m in methods}
trusted = {(p, m): [] for p in periods_s for m in methods}
for period in periods_s:
    for amp in amplitudes_deg:
        sway = rm.Sway("x", float(amp), period)
        sc = base.replace(base_motion=rm.MovingBase([sway], centre_m=centre_m))
        log = rm.simulate(sc)  # MuJoCo: base, servos and dwells stepped
        for method in methods:
            accel, ok = accel_bias(log, sc, method)
            err = accel - sc.errors.accel_bias
            rms_err_ug[period, method].append(np.sqrt(np.mean(err**2)) / UG)
            trusted[period, method].append(ok)
            print(
                f"sway {amp:g}° every {period:g} s, {method:7s}: "
                f"accelerometer RMS error {rms_err_ug[period, method][-1]:.3g} µg, "
                f"{'trusted' if ok else 'not to be trusted'}"
            )

# %%
# Error against the amplitude
# ---------------------------
# Filled markers: the estimator says its result can be trusted; open markers: it says not.
fig, ax = plt.subplots(figsize=(8, 5.8), layout="constrained")
styles = {"joint": ("-", "o"), "encoder": ("--", "s"), "kf": (":", "^")}
for period, color in zip(periods_s, ("C0", "C3"), strict=True):
    for method in methods:
        line, marker = styles[method]
        y = np.asarray(rms_err_ug[period, method])
        ok = np.asarray(trusted[period, method])
        label = f"{method}, period {period:g} s ({60 / period:g} periods per dwell)"
        ax.loglog(amplitudes_deg, y, line, color=color, label=label)
        ax.loglog(amplitudes_deg[ok], y[ok], marker, color=color)
        ax.loglog(
            amplitudes_deg[~ok], y[~ok], marker, color=color, mfc="white"
        )
ax.plot([], [], "o", color="0.3", label="filled: trusted")
ax.plot([], [], "o", color="0.3", mfc="white", label="open: not to be trusted")
ax.set_xlabel("sway amplitude about x (°)")
ax.set_ylabel("accelerometer bias error, RMS over the sensors (µg)")
ax.set_title(
    "Accelerometer biases on a swaying base (MuJoCo gimbal, group 3 stops)"
)
ax.grid(which="both", alpha=0.3)
fig.legend(loc="outside lower center", ncol=3, fontsize=8)
plt.show()
