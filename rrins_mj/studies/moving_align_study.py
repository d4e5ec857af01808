"""Alignment on a moving base: static, inertial-frame and Kalman against the accuracy limit.

Seeded Monte Carlo on analytic logs (``rrins_mj.sim.kinematic``: exact kinematics of the base,
lever arms from a rotation centre 1 m below the IMU and 5 cm to each accelerometer, 100 Hz,
tetrahedron). Each run draws (``SeedSequence(seed).spawn(runs)[i]``): the IMU's heading
(uniform) and roll and pitch (N(0, 2 deg)) on the base, the phases of the sway, the
vibration, and every sensor's bias (N(0, sigma) per sensor with sigma the RMS of the paper's
biases, 274 µg and 0.0274 deg/h: the Kalman filter's prior) plus the paper's white noise.

Cases: still; sway about x (amplitude A, period P) and about y (0.6 A, 1.4 P) for A in
0.01-5 deg and P in 5-30 s; vibration (linear 0.5 m/s^2 RMS on each axis and angular 0.5
rad/s^2 RMS about each, 5-40 Hz). Per run and method, the error phi (E, N, U) at the time the
method's attitude refers to (static: the mean true attitude over the log; inertial and kf: the
last sample), and the accuracy limit for that run's biases at that attitude (``phi_E =
-grad_N / g``, ``phi_N = grad_E / g``, ``phi_U = -eps_E / (omega_ie cos L) + grad_E tan L / g``,
docs/method.md §6.1) with the white noise of the log's means added in quadrature. Reported:
RMS over the runs of the tilt ``|(phi_E, phi_N)|`` and of ``phi_U``, the RMS limit, their
ratio, and the fraction of runs within 1.5x their limit; the static method's refusals.

Convergence (a subset of cases): the methods on the first T s of each log, T in
{30, 60, 90, 120, 180, 240, 300}; a run has converged at the shortest T from which on both
its tilt and heading errors stay within 1.5x its limit (+1 arcsec); the median over runs.

:func:`study` runs it (the dictionary ``--json`` writes), :func:`table` gives the results table;
the command line is ``scripts/study_moving_align.py [--runs 8] [--seed 2024] [--quick]
[--json out.json]``.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.units import ARCSEC
from rrins_mj.estimation.align.alignment import alignment_sensitivity, predicted_alignment_error
from rrins_mj.estimation.align.kalman import default_bias_std
from rrins_mj.estimation.align.moving import align_log, mean_attitude
from rrins_mj.io.log import ImuLog
from rrins_mj.motion.base_motion import MovingBase, Sway, Vibration
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sim.kinematic import kinematic_log

__all__ = ["METHODS", "PREFIXES_S", "study", "table"]

#: The alignment methods compared (:func:`rrins_mj.estimation.align.moving.align_log`).
METHODS = ("static", "inertial", "kf")
#: Lengths of the log prefixes of the convergence cases, s.
PREFIXES_S = (30.0, 60.0, 90.0, 120.0, 180.0, 240.0, 300.0)

_log = logging.getLogger(__name__)


def _cases(quick):
    cases = [("still", {"kind": "still"})]
    amps = (0.01, 1.0, 5.0) if quick else (0.01, 0.1, 1.0, 3.0, 5.0)
    periods = (10.0,) if quick else (5.0, 10.0, 30.0)
    for a in amps:
        for p in periods:
            cases.append((f"sway {a:g} deg, {p:g} s", {"kind": "sway", "amp": a, "period": p}))
    cases.append(("vibration", {"kind": "vibration"}))
    return cases


def _motion(spec, rng):
    if spec["kind"] == "still":
        return None
    if spec["kind"] == "sway":
        a, p = spec["amp"], spec["period"]
        ph = rng.uniform(0, 360, 2)
        return MovingBase([Sway("x", a, p, ph[0]), Sway("y", 0.6 * a, 1.4 * p, ph[1])],
                          centre_m=(0, 0, -1))
    terms = [Vibration(ax, kind=k, rms=0.5, band_hz=(5.0, 40.0))
             for ax in "xyz" for k in ("linear", "angular")]
    return MovingBase(terms, centre_m=(0, 0, -1))


def _run(spec, seed_seq, duration, prefixes):
    earth = Earth.paper()
    rng = np.random.default_rng(seed_seq)
    sa, sg = default_bias_std(earth.gravity)
    errors = SensorErrors.paper().with_(accel_bias=rng.normal(0, sa, 4),
                                            gyro_bias=rng.normal(0, sg, 4))
    att = (rng.normal(0, 2), rng.normal(0, 2), rng.uniform(0, 360))
    motion = _motion(spec, rng)
    log = kinematic_log(motion, duration_s=duration, earth=earth, attitude_deg=att,
                           lever_m=(0.0, 0.0, 1.0), errors=errors, rng=rng)
    out = {m: [] for m in METHODS}
    for T in prefixes:
        k = int(round(T * log.rate_hz))
        sub = log if k >= log.n_samples else ImuLog(
            **{f: getattr(log, f)[:k] for f in ("t", "gyro", "accel", "dtheta", "dvel",
                                                "encoder", "C_bn", "label", "stop_index")},
            slew_time_s=log.slew_time_s, settle_time_s=log.settle_time_s, meta=log.meta)
        noise_var = np.r_[errors.accel_noise**2, errors.gyro_noise**2] / k
        for m in METHODS:
            try:
                res = align_log(sub, earth=earth, method=m)
            except ConfigurationError:
                out[m].append(None)
                continue
            C_true = mean_attitude(sub.C_bn) if m == "static" else sub.C_bn[-1]
            err = res.error(C_true)
            lim = predicted_alignment_error(C_true, errors.accel_bias, errors.gyro_bias,
                                            earth=earth, axes=sub.axes)
            J = alignment_sensitivity(C_true, earth=earth, axes=sub.axes)
            lim_noise = np.sqrt(np.einsum("ij,j,ij->i", J, noise_var, J))
            out[m].append({"err": err, "lim": lim, "lim_noise": lim_noise,
                           "std": res.phi_std})
    return out


def _tilt(v):
    return float(np.hypot(v[0], v[1]))


def _within(r, factor=1.5):
    tl = math.hypot(_tilt(r["lim"]), _tilt(r["lim_noise"]))
    hl = math.hypot(r["lim"][2], r["lim_noise"][2])
    return (_tilt(r["err"]) <= factor * tl + ARCSEC) and (abs(r["err"][2]) <= factor * hl
                                                         + ARCSEC)


def study(runs: int = 8, seed: int = 2024, quick: bool = False, progress: bool = True) -> dict:
    """The seeded Monte Carlo of every case (module docstring); JSON-ready.

    Parameters
    ----------
    runs : int
        Runs per case.
    seed : int
        Root seed: case c, run i draws from ``SeedSequence(seed).spawn(cases)[c].spawn(runs)[i]``.
    quick : bool
        Fewer cases (a smoke run).
    progress : bool
        One log line (``logging``, INFO) per case.

    Returns
    -------
    dict
        ``runs``, ``seed``, ``duration_s``, ``rate_hz`` and ``cases``: per case and method the
        RMS tilt and heading errors and limits (arcsec), their ratios, the share of runs within
        1.5x the limit, the refusals and (convergence cases) the median convergence time, s.
    """
    cases = _cases(quick)
    duration = 300.0
    ss = np.random.SeedSequence(seed)
    conv_cases = {"still", "sway 1 deg, 10 s", "sway 5 deg, 10 s", "vibration"}
    res: dict[str, Any] = {"runs": runs, "seed": seed, "duration_s": duration, "rate_hz": 100.0,
           "cases": {}}
    case_seeds = ss.spawn(len(cases))
    for ci, (name, spec) in enumerate(cases):
        seeds = case_seeds[ci].spawn(runs)
        prefixes = PREFIXES_S if name in conv_cases else (duration,)
        t0 = time.perf_counter()
        rows = [_run(spec, seeds[i], duration, prefixes) for i in range(runs)]
        row: dict[str, Any] = {}
        for m in METHODS:
            final = [r[m][-1] for r in rows]
            ok = [f for f in final if f is not None]
            d: dict[str, Any] = {"refused": len(final) - len(ok)}
            if ok:
                et = np.array([_tilt(f["err"]) for f in ok])
                eh = np.array([f["err"][2] for f in ok])
                lt = np.array([math.hypot(_tilt(f["lim"]), _tilt(f["lim_noise"])) for f in ok])
                lh = np.array([math.hypot(f["lim"][2], f["lim_noise"][2]) for f in ok])
                st = np.array([_tilt(f["std"]) for f in ok])
                sh = np.array([f["std"][2] for f in ok])
                rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
                d.update({
                    "tilt_rms_arcsec": rms(et) / ARCSEC, "tilt_limit_rms_arcsec": rms(lt) / ARCSEC,
                    "heading_rms_arcsec": rms(eh) / ARCSEC,
                    "heading_limit_rms_arcsec": rms(lh) / ARCSEC,
                    "tilt_ratio": rms(et) / rms(lt), "heading_ratio": rms(eh) / rms(lh),
                    "within_1p5_limit": float(np.mean([_within(f) for f in ok])),
                    "predicted_heading_std_rms_arcsec": rms(sh) / ARCSEC,
                    "predicted_tilt_std_rms_arcsec": rms(st) / ARCSEC,
                })
            if len(prefixes) > 1:
                times: list[float | None] = []
                for r in rows:
                    flags = [x is not None and _within(x) for x in r[m]]
                    t_conv = None
                    for j in range(len(prefixes)):
                        if all(flags[j:]):
                            t_conv = prefixes[j]
                            break
                    times.append(t_conv)
                conv = [t for t in times if t is not None]
                d["converged_runs"] = len(conv)
                d["convergence_median_s"] = float(np.median(conv)) if conv else None
            row[m] = d
        row["wall_s"] = time.perf_counter() - t0
        res["cases"][name] = row
        if progress:
            _log.info("%s", f"[{ci + 1}/{len(cases)}] {name}: " + ", ".join(
                f"{m} heading {row[m].get('heading_ratio', float('nan')):.2f}x" for m in METHODS)
                + f" ({row['wall_s']:.1f} s)")
    return res


def table(res: dict) -> str:
    """The results table (Markdown) of a :func:`study` result."""
    lines = ["| base | method | tilt RMS, ″ | limit, ″ | heading RMS, ″ | limit, ″ | "
             "within 1.5× limit | converged (median) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, row in res["cases"].items():
        for m in METHODS:
            d = row[m]
            if "tilt_rms_arcsec" not in d:
                lines.append(f"| {name} | {m} | refused ({d['refused']} runs) | | | | | |")
                continue
            conv = ""
            if "convergence_median_s" in d:
                cm = d["convergence_median_s"]
                conv = (f"{cm:g} s ({d['converged_runs']}/{res['runs']})" if cm is not None
                        else f"not in 300 s (0/{res['runs']})")
            ref = f" ({d['refused']} refused)" if d["refused"] else ""
            lines.append(
                f"| {name} | {m}{ref} | {d['tilt_rms_arcsec']:.3g} | "
                f"{d['tilt_limit_rms_arcsec']:.3g} | {d['heading_rms_arcsec']:.4g} | "
                f"{d['heading_limit_rms_arcsec']:.4g} | {100 * d['within_1p5_limit']:.0f} % | "
                f"{conv} |")
    return "\n".join(lines)
