"""The Monte Carlo of the stop means, the bound rule and the assembly of ``results.json``.

:func:`rrins_mj.studies.reproduce.reproduce` runs the MuJoCo schedules and the noise draws;
this module turns its raw SI numbers into the plain-number results (units in the keys: ``_ug``
µg with 1 g = the scenario's gravity, ``_dph`` °/h, ``_arcsec`` arcsec): the estimates beside
the truth, the Cramér-Rao bound and the paper's Tab. 3, the Monte Carlo that decides whether a
method sits at the bound (:func:`bound_tolerance`) and the alignment factors.
"""

from __future__ import annotations

import datetime as _dt
import math
import platform as _pyplatform
import sys
import warnings

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.frames import dcm_to_attitude
from rrins_mj.core.units import ARCSEC, DPH
from rrins_mj.estimation import align, bias_crlb, pair_observability, registry
from rrins_mj.estimation.bias import estimate_biases_batch, stationary_means
from rrins_mj.io.resources import package_version
from rrins_mj.io.scenario import Scenario
from rrins_mj.studies.metrics import mean_noise, true_biases

__all__ = [
    "LEVEL_LIMIT_DEG", "UG", "BOUND_SIGMAS", "BOUND_ALLOWANCE", "DEFAULT_MC_DRAWS",
    "MC_STREAM", "NOISE_INTERPRETATION", "bound_tolerance", "BOUND_RULE", "report_g_unit",
    "assemble_results",
]

#: Positions of Tab. 4 (1-based) that are level (``|roll|``, ``|pitch| <= 5`` deg).
LEVEL_LIMIT_DEG = 5.0

#: One micro-g in units of the g unit (accelerometer biases are reported in µg).
UG = 1e-6
#: "Sits at the bound": ``|RMS / CRLB - 1| <= BOUND_SIGMAS / sqrt(2 N) + BOUND_ALLOWANCE`` for
#: every bias, N the Monte Carlo draws (1 / sqrt(2 N) is the relative std of an RMS of N
#: Gaussian errors; the allowance covers the estimators' non-linearity).
BOUND_SIGMAS = 3.0
#: The allowance of the rule above for the estimators' non-linearity.
BOUND_ALLOWANCE = 0.05
#: Default number of Monte Carlo draws of the stop means per group. 5000 resolve a 10 %
#: excess over the bound (the tolerance is then 0.080); 500 would not (0.145).
DEFAULT_MC_DRAWS = 5000
#: First word of the Monte Carlo's seed, ``SeedSequence([MC_STREAM, seed, group])``: keeps
#: its stream apart from the noise draws of the runs (``SeedSequence(seed).spawn``).
MC_STREAM = 0x4D43

#: How the report reads the paper's noise figures (it states no IMU rate).
NOISE_INTERPRETATION = (
    "The paper states white noise sigma_a = 5e-6 g (5 µg) and sigma_g = 5e-3 °/h but no IMU "
    "rate. We read both as the per-sample standard deviation at the IMU output rate and "
    "assume 100 Hz (our assumption, not the paper's); a 60 s stop then averages N = 6000 "
    "samples and its mean has a standard error sigma / sqrt(N) = 0.0645 µg and 6.45e-5 °/h "
    "per sensor."
)


def bound_tolerance(draws: int) -> float:
    """Largest ``|RMS / CRLB - 1|`` of a method that "sits at the bound" after ``draws`` draws.

    ``BOUND_SIGMAS / sqrt(2 draws) + BOUND_ALLOWANCE`` (3 Monte Carlo standard deviations of
    the ratio plus 5 %); dimensionless.
    """
    return BOUND_SIGMAS / math.sqrt(2.0 * int(draws)) + BOUND_ALLOWANCE


#: The rule of :func:`bound_tolerance` in words (printed with every verdict).
BOUND_RULE = (f"a method sits at the bound when every RMS error / CRLB ratio (8 biases per "
              f"group) is within 1 ± ({BOUND_SIGMAS:g} / sqrt(2 N) + {BOUND_ALLOWANCE:g}), N "
              f"the Monte Carlo draws; 1 / sqrt(2 N) is the relative std of an RMS over N draws")


#: Tab. 3 of the paper (µg, °/h) and its claims: one home in rrins_mj.core.paper.


def _crlb(C_bn, scenario, noise, encoder=False):
    """1-sigma CRLB (accel (n,) m/s^2, gyro (n,) rad/s), or None if unavailable."""
    n = scenario.layout.n
    try:
        kw = {}
        if encoder:
            kw["encoder"] = True
        J = bias_crlb(C_bn, earth=scenario.earth, axes=scenario.layout.H, noise=noise, **kw)
    except Exception as exc:  # noqa: BLE001 - reported, never fatal
        return None, f"{type(exc).__name__}: {exc}"
    s = np.sqrt(np.clip(np.diag(np.asarray(J, float)), 0.0, None))
    return (s[:n], s[n:2 * n]), None


def _observability(C_bn, earth):
    try:
        if len(C_bn) == 2:
            return float(pair_observability(C_bn[0], C_bn[1], earth))
    except Exception:  # noqa: BLE001
        return None
    return None


def report_g_unit(scenario: Scenario) -> float:
    """What "1 g" means in the reproduction's tables: the paper's g, 9.8 m/s^2
    (:data:`rrins_mj.core.paper.GRAVITY_MPS2`), the unit of its published numbers (the
    package's µg elsewhere is of standard gravity, :data:`rrins_mj.core.units.UG`)."""
    del scenario
    return paper.GRAVITY_MPS2


def _est_record(est, truth_a, truth_g, g_unit):
    """JSON record of one BiasEstimate in report units (µg, °/h)."""
    if isinstance(est, str):
        return {"error": est}
    ua, ug = UG * g_unit, DPH
    a = np.asarray(est.accel, float)
    g = np.asarray(est.gyro, float)
    rec = {
        "accel_ug": (a / ua).tolist(), "gyro_dph": (g / ug).tolist(),
        "accel_error_ug": ((a - truth_a) / ua).tolist(),
        "gyro_error_dph": ((g - truth_g) / ug).tolist(),
        "accel_error_pct": (100.0 * (a - truth_a) / truth_a).tolist(),
        "gyro_error_pct": (100.0 * (g - truth_g) / truth_g).tolist(),
    }
    cov = getattr(est, "covariance", None)
    if cov is not None:
        s = np.sqrt(np.clip(np.diag(np.asarray(cov, float)), 0.0, None))
        n = len(a)
        rec["accel_sigma_reported_ug"] = (s[:n] / ua).tolist()
        rec["gyro_sigma_reported_dph"] = (s[n:2 * n] / ug).tolist()
    return rec


def _factors(phi_none, phi_comp):
    """Improvement factors per position: ``|phi|`` total and per axis (E, N, U)."""
    tot = np.linalg.norm(phi_none, axis=-1) / np.maximum(np.linalg.norm(phi_comp, axis=-1),
                                                         1e-30)
    axis = np.abs(phi_none) / np.maximum(np.abs(phi_comp), 1e-30)
    return tot, axis


# ---------------------------------------------------------------------------- assembly
def assemble_results(scenarios, ideals, al_sc, main, clean, mc, methods, *, seed, runs,
                     dwell_s, imu_rate_hz, mc_draws=0) -> dict:
    """The content of ``results.json`` (without the claims) from the raw numbers of the runs.

    ``scenarios`` {group: Scenario}; ``ideals`` {group: IdealRun}; ``al_sc`` the alignment
    scenario or None; ``main`` and ``clean`` the tabulated and the noise-free run, ``mc``
    every run (``main`` first), as returned by the runs of
    :func:`rrins_mj.studies.reproduce.reproduce`. Units in the keys (µg, °/h, arcsec, s).
    """
    any_sc = next(iter(scenarios.values()))
    g_unit = report_g_unit(any_sc)
    ua = UG * g_unit
    mc_est = {}
    res = {
        "meta": {
            "package": "rrins-mj", "version": package_version(), "command": "rrins-mj reproduce",
            "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "python": sys.version.split()[0], "machine": _pyplatform.machine(),
            "runs": runs, "seed": seed, "dwell_s": dwell_s, "imu_rate_hz": imu_rate_hz,
            "noise_interpretation": NOISE_INTERPRETATION,
            "rate_assumption": f"{imu_rate_hz:g} Hz IMU output rate (our assumption; the "
                               "paper states none)",
            "methods": list(methods),
            "beyond_paper": [m for m in methods if registry.get(m).beyond_paper],
            "g_unit_mps2": g_unit,
            "seeding": "run k, group g: SeedSequence(seed).spawn(runs)[k].spawn(G+1)[g]; "
                       "alignment schedule: ...[G]; Monte Carlo of the stop means, group g: "
                       f"SeedSequence([{MC_STREAM:#x}, seed, g])",
            "mc_draws": int(mc_draws),
            "mc_rule": BOUND_RULE if mc_draws else None,
            "mc_tolerance": bound_tolerance(mc_draws) if mc_draws else None,
        },
        "units": {
            "accel_ug": f"µg of the paper's g (1 g = {g_unit:g} m/s^2)",
            "gyro_dph": "deg/h (°/h)", "pct": "percent of the true bias",
            "arcsec": "arc seconds",
            "ratio": "RMS error / 1-sigma CRLB (dimensionless)",
            "share": "fraction of the Monte Carlo draws (0 to 1)",
            "phi": "small-angle attitude error (E, N, U) with C_est = (I - [phi x]) C_true",
            "factor": "uncompensated / compensated error (dimensionless)",
            "time": "s", "angle_deg": "deg",
        },
        "paper": {"tab3": {str(g): {"accel_ug": list(v[0]), "gyro_dph": list(v[1])}
                           for g, v in paper.TAB3_ESTIMATES_UG.items()},
                  "claims": paper.CLAIMS},
        "groups": {},
    }
    for g, sc in scenarios.items():
        gm, gc = main["groups"][g], clean["groups"][g]
        sm = gm["sm"]
        ta, tg = gm["truth"]
        crlb, crlb_err = _crlb(sm.dcm_true, sc, gm["noise"])
        crlb_enc, crlb_enc_err = _crlb(sm.dcm_true, sc, gm["noise"], encoder=True)
        r, p, h = dcm_to_attitude(sm.dcm_true)
        ideal = ideals[g]
        rec = {
            "scenario": sc.to_dict(),
            "positions_deg": [[s.roll_deg, s.pitch_deg, s.heading_deg] for s in sc.stops],
            "achieved_attitude_deg": np.degrees(np.stack([r, p, h], axis=1)).tolist(),
            "slew_time_s": np.asarray(ideal.slew_time_s).tolist(),
            "settle_time_s": np.asarray(ideal.settle_time_s).tolist(),
            "samples_per_stop": sm.count.tolist(),
            "pair_observability_D_over_cos3L": _observability(sm.dcm_true, sc.earth),
            "truth": {"accel_ug": (ta / ua).tolist(), "gyro_dph": (tg / DPH).tolist()},
            "mean_noise": {"accel_ug": (gm["noise"][0][0] / ua).tolist(),
                           "gyro_dph": (gm["noise"][1][0] / DPH).tolist()},
            "crlb_1sigma": None if crlb is None else
            {"accel_ug": (crlb[0] / ua).tolist(), "gyro_dph": (crlb[1] / DPH).tolist()},
            "crlb_1sigma_encoder": None if crlb_enc is None else
            {"accel_ug": (crlb_enc[0] / ua).tolist(),
             "gyro_dph": (crlb_enc[1] / DPH).tolist()},
            "crlb_error": crlb_err, "crlb_encoder_error": crlb_enc_err,
            "methods": {m: _est_record(e, ta, tg, g_unit) for m, e in gm["est"].items()},
            "noise_free": {m: _est_record(e, gc["truth"][0], gc["truth"][1], g_unit)
                           for m, e in gc["est"].items()},
            "warnings": gm["notes"],
        }
        if runs > 1:
            rec["monte_carlo"] = _mc_stats(mc, g, methods, ta, tg, ua, crlb, crlb_enc)
        if mc_draws:
            rec["mc_stop_means"], mc_est[g] = _stop_mean_mc(g, gm, sc, methods, int(mc_draws),
                                                            seed, crlb, crlb_enc)
        res["groups"][str(g)] = rec

    if al_sc is not None and main["align"] is not None:
        res["alignment"] = _align_record(al_sc, main, clean, mc, methods, runs)
        if mc_draws:
            res["alignment"]["mc_stop_means"] = _alignment_mc(al_sc, main, mc_est,
                                                              int(mc_draws), seed)
    return res


def _mc_stats(mc, g, methods, ta, tg, ua, crlb, crlb_enc=None):
    """Mean, std and RMS error per bias over the runs; RMS / CRLB (encoder method: against
    the encoder-aided bound)."""
    out = {"runs": len(mc)}
    for m in methods:
        A, G = [], []
        for r in mc:
            e = r["groups"][g]["est"][m]
            if isinstance(e, str):
                continue
            A.append(np.asarray(e.accel, float))
            G.append(np.asarray(e.gyro, float))
        if not A:
            out[m] = {"error": "failed in every run"}
            continue
        A, G = np.array(A), np.array(G)
        out[m] = {
            "runs_ok": len(A),
            "mean_accel_ug": (A.mean(0) / ua).tolist(),
            "mean_gyro_dph": (G.mean(0) / DPH).tolist(),
            "bias_accel_ug": ((A.mean(0) - ta) / ua).tolist(),
            "bias_gyro_dph": ((G.mean(0) - tg) / DPH).tolist(),
            "std_accel_ug": (A.std(0, ddof=1) / ua).tolist() if len(A) > 1 else None,
            "std_gyro_dph": (G.std(0, ddof=1) / DPH).tolist() if len(G) > 1 else None,
            "rms_error_accel_ug": (np.sqrt(((A - ta) ** 2).mean(0)) / ua).tolist(),
            "rms_error_gyro_dph": (np.sqrt(((G - tg) ** 2).mean(0)) / DPH).tolist(),
        }
        bound = crlb_enc if (m == "encoder" and crlb_enc is not None) else crlb
        if bound is not None:
            out[m]["crlb_used"] = "encoder" if bound is crlb_enc else "attitudes unknown"
            out[m]["rms_over_crlb_accel"] = (np.sqrt(((A - ta) ** 2).mean(0))
                                             / np.maximum(bound[0], 1e-300)).tolist()
            out[m]["rms_over_crlb_gyro"] = (np.sqrt(((G - tg) ** 2).mean(0))
                                            / np.maximum(bound[1], 1e-300)).tolist()
    return out


def _stop_mean_mc(group, gm, scenario, methods, draws, seed, crlb, crlb_enc):
    """Monte Carlo of the stop means of one group: RMS error / CRLB per method and bias.

    ``draws`` independent sets of per-stop means at the simulated stop attitudes, drawn from
    their exact distribution for constant biases and white noise (mean = the ideal stationary
    reading + the true bias, std = the per-sample sigma / sqrt(samples)), estimated with every
    method at once (the same draws for every method). The encoder method uses the simulated
    encoder angles (error-free) and is set against the encoder-aided bound, which assumes 1″
    encoder errors, so its ratios may be below 1. Accelerometers in µg, gyros in °/h.

    Returns the JSON record and ``{method: (accel (N, n) m/s^2, gyro (N, n) rad/s)}``, the
    estimates of every draw (for the alignment Monte Carlo).
    """
    sm = gm["sm"]
    ta, tg = gm["truth"]
    noise = gm["noise"]
    ua = UG * report_g_unit(scenario)
    earth, H = scenario.earth, scenario.layout.H
    rng = np.random.default_rng(np.random.SeedSequence([MC_STREAM, int(seed), int(group)]))
    f, w = stationary_means(sm.dcm_true, earth, H, ta, tg, noise=noise, rng=rng,
                            n_runs=draws)
    tol = bound_tolerance(draws)
    out = {"draws": draws, "seed": f"SeedSequence([{MC_STREAM:#x}, {int(seed)}, {int(group)}])",
           "tolerance": tol, "ratio_relative_std": 1.0 / math.sqrt(2.0 * draws),
           "methods": {}}
    estimates = {}
    for m in methods:
        kw = {}
        if m == "encoder":
            if sm.encoder is None:
                out["methods"][m] = {"error": "no encoder angles in the stop means"}
                continue
            kw["encoder"] = sm.encoder
        bound = crlb_enc if m == "encoder" else crlb
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                est = estimate_biases_batch(f, w, earth=earth, axes=H, method=m, noise=noise,
                                            **kw)
        except Exception as exc:  # noqa: BLE001 - reported, never fatal
            out["methods"][m] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        estimates[m] = (np.asarray(est["accel"], float), np.asarray(est["gyro"], float))
        ea = np.asarray(est["accel"], float) - ta          # (N, n) m/s^2
        eg = np.asarray(est["gyro"], float) - tg           # (N, n) rad/s
        rms_a = np.sqrt(np.mean(ea ** 2, axis=0))
        rms_g = np.sqrt(np.mean(eg ** 2, axis=0))
        pa = 100.0 * np.abs(ea) / np.abs(ta)
        pg = 100.0 * np.abs(eg) / np.abs(tg)
        rec = {
            "converged_share": float(np.mean(est["converged"])),
            "crlb_used": "encoder-known rotations" if m == "encoder" else "attitudes unknown",
            "mean_error_accel_ug": (ea.mean(0) / ua).tolist(),
            "mean_error_gyro_dph": (eg.mean(0) / DPH).tolist(),
            "rms_error_accel_ug": (rms_a / ua).tolist(),
            "rms_error_gyro_dph": (rms_g / DPH).tolist(),
            "share_accel_above_2pct": np.mean(pa > 2.0, axis=0).tolist(),
            "share_gyro_above_4pct": np.mean(pg > 4.0, axis=0).tolist(),
            "share_all_gyros_within_4pct": float(np.mean(np.all(pg <= 4.0, axis=1))),
            "share_all_accels_within_2pct": float(np.mean(np.all(pa <= 2.0, axis=1))),
        }
        if bound is not None:
            r = np.r_[rms_a / np.maximum(bound[0], 1e-300), rms_g / np.maximum(bound[1], 1e-300)]
            n = len(rms_a)
            dev = r - 1.0
            k = int(np.argmax(np.abs(dev)))
            rec.update({
                "rms_over_crlb_accel": r[:n].tolist(), "rms_over_crlb_gyro": r[n:].tolist(),
                "max_abs_deviation": float(abs(dev[k])),
                "worst_bias": (f"acc{k + 1}" if k < n else f"gyro{k - n + 1}"),
                "at_bound": bool(np.all(np.abs(dev) <= tol)),
                "relative_to_bound": ("at" if np.all(np.abs(dev) <= tol) else
                                      "above" if dev[k] > 0 else "below"),
            })
        out["methods"][m] = rec
    return out, estimates


def _small_attitude_error(dcm_est, dcm_true):
    """phi (E, N, U), rad, with ``C_est = (I - [phi x]) C_true``, for orthonormal DCMs whose
    difference is below 90 deg: the rotation vector of ``(C_est C_true^T)^T`` from its skew
    part (what :func:`rrins_mj.core.frames.attitude_error` gives, without its SVD
    re-orthonormalisation,
    which costs most of the alignment Monte Carlo)."""
    R = np.asarray(dcm_true, float) @ np.swapaxes(np.asarray(dcm_est, float), -1, -2)
    v = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]], axis=-1)            # sin(theta) * axis
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.where(s > 1e-300, np.arcsin(np.clip(s, 0.0, 1.0)) / np.maximum(s, 1e-300), 1.0)
    return v * scale


def _alignment_mc(al_sc, main, estimates, draws, seed) -> dict:
    """Monte Carlo of the Tab. 4 alignment: improvement factors over ``draws`` draws.

    Draw i: the stop means at the eight simulated Tab. 4 attitudes from their exact
    distribution (constant biases, white noise; its own stream
    ``SeedSequence([MC_STREAM, seed, 0])``), aligned without compensation and with the bias
    estimates of draw i of every group's stop-mean Monte Carlo (``estimates[g][m]``). Factors
    are ``|phi_unc| / |phi_comp|`` per position and the heading factor
    ``|phi_U,unc| / |phi_U,comp|`` (dimensionless).
    """
    al = main["align"]
    sm = al["sm"]
    earth, H, n = al_sc.earth, al_sc.layout.H, al_sc.layout.n
    ta, tg = true_biases(sm, al_sc.errors)
    noise = mean_noise(al_sc.errors, sm.count, al_sc.layout.n)
    rng = np.random.default_rng(np.random.SeedSequence([MC_STREAM, int(seed), 0]))
    f, w = stationary_means(sm.dcm_true, earth, H, ta, tg, noise=noise, rng=rng,
                            n_runs=draws)                        # (N, P, n)
    P = f.shape[1]
    C_true = np.broadcast_to(sm.dcm_true, (draws,) + sm.dcm_true.shape)
    pos = np.array([[s.roll_deg, s.pitch_deg, s.heading_deg] for s in al_sc.stops])
    level = (np.abs(pos[:, 0]) <= LEVEL_LIMIT_DEG) & (np.abs(pos[:, 1]) <= LEVEL_LIMIT_DEG)

    def phi(ff, ww):
        a = align(ff.reshape(-1, n), ww.reshape(-1, n), earth=earth, axes=H)
        return _small_attitude_error(a.dcm.reshape(draws, P, 3, 3), C_true)   # (N, P, 3) rad

    phi_none = phi(f, w)
    out = {"draws": draws, "seed": f"SeedSequence([{MC_STREAM:#x}, {int(seed)}, 0])",
           "sensors": "all sensors by least squares (H^+)", "groups": {}}
    for g, per in estimates.items():
        for m, (ea, eg) in per.items():
            try:
                phi_c = phi(f - ea[:, None, :], w - eg[:, None, :])
            except Exception as exc:  # noqa: BLE001 - reported, never fatal
                out["groups"].setdefault(str(g), {})[m] = {"error": f"{type(exc).__name__}: "
                                                                     f"{exc}"}
                continue
            tot = np.linalg.norm(phi_none, axis=-1) / np.maximum(
                np.linalg.norm(phi_c, axis=-1), 1e-30)                        # (N, P)
            head = np.abs(phi_none[..., 2]) / np.maximum(np.abs(phi_c[..., 2]), 1e-30)
            rms = np.sqrt(np.mean(np.sum(phi_none ** 2, -1), -1) /
                          np.maximum(np.mean(np.sum(phi_c ** 2, -1), -1), 1e-60))  # (N,)
            rec = {
                "median_factor_total": np.median(tot, 0).tolist(),
                "share_factor_total_above_10": np.mean(tot > 10, 0).tolist(),
                "share_all_positions_above_10": float(np.mean(np.all(tot > 10, axis=1))),
                "median_factor_rms": float(np.median(rms)),
                "share_factor_rms_above_10": float(np.mean(rms > 10)),
                "median_factor_heading": np.median(head, 0).tolist(),
            }
            if level.any():
                lev_med = np.median(head[:, level], axis=1)                    # (N,)
                rec["median_heading_level_median"] = float(np.median(lev_med))
                rec["share_heading_level_median_at_least_50"] = float(np.mean(lev_med >= 50))
            out["groups"].setdefault(str(g), {})[m] = rec
    return out


def _align_record(al_sc, main, clean, mc, methods, runs):
    al, alc = main["align"], clean["align"]
    pos = np.array([[s.roll_deg, s.pitch_deg, s.heading_deg] for s in al_sc.stops])
    level = (np.abs(pos[:, 0]) <= LEVEL_LIMIT_DEG) & (np.abs(pos[:, 1]) <= LEVEL_LIMIT_DEG)
    rec = {
        "scenario": al_sc.to_dict(),
        "positions_deg": pos.tolist(),
        "level_positions": (np.flatnonzero(level) + 1).tolist(),
        "level_definition": f"|roll| <= {LEVEL_LIMIT_DEG:g} deg and |pitch| <= "
                            f"{LEVEL_LIMIT_DEG:g} deg",
        "sensors": "all sensors by least squares (H^+), docs/method.md §3 default",
        "uncompensated": _phi_record(al["none"]["all"]),
        "uncompensated_noise_free": _phi_record(alc["none"]["all"]),
        "compensated": {},
        "compensated_noise_free": {},
        "summary": {},
        "sensor_sets": {k: (None if v is None else [i + 1 for i in v])
                        for k, v in al["sets"].items()},
        "by_sensors": {},
        "by_sensors_noise_free": {},
    }
    for (g, m, skey), phi in al["comp"].items():
        if skey == "all" and m != "tab3":
            rec["compensated"].setdefault(str(g), {})[m] = \
                _comp_record(al["none"]["all"], phi, level)
            rec["summary"].setdefault(str(g), {})[m] = _summary(al["none"]["all"], phi, level)
        rec["by_sensors"].setdefault(skey, {}).setdefault(str(g), {})[m] = \
            _summary(al["none"][skey], phi, level)
    for (g, m, skey), phi in alc["comp"].items():
        if skey == "all" and m != "tab3":
            rec["compensated_noise_free"].setdefault(str(g), {})[m] = \
                _comp_record(alc["none"]["all"], phi, level)
        rec["by_sensors_noise_free"].setdefault(skey, {}).setdefault(str(g), {})[m] = \
            _summary(alc["none"][skey], phi, level)
    if "tab3" in {k[1] for k in al["comp"]}:
        rec["tab3_compensated"] = {
            str(g): _comp_record(al["none"]["all"], al["comp"][(g, "tab3", "all")], level)
            for (g, m, skey) in al["comp"] if m == "tab3" and skey == "all"}
    if runs > 1:
        mcs = {}
        keys = [k for k in al["comp"] if k[2] == "all" and k[1] != "tab3"]
        for key in keys:
            tot, head = [], []
            for r in mc:
                a = r["align"]
                if key in a["comp"]:
                    f_t, f_a = _factors(a["none"]["all"], a["comp"][key])
                    tot.append(f_t)
                    head.append(f_a[:, 2])
            if tot:
                tot, head = np.array(tot), np.array(head)
                mcs.setdefault(str(key[0]), {})[key[1]] = {
                    "runs": len(tot),
                    "median_factor_total": np.median(tot, 0).tolist(),
                    "min_factor_total": tot.min(0).tolist(),
                    "fraction_above_10": (tot > 10).mean(0).tolist(),
                    "median_factor_heading": np.median(head, 0).tolist(),
                    "min_factor_heading": head.min(0).tolist(),
                }
        rec["monte_carlo"] = mcs
    return rec


def _phi_record(phi):
    return {"phi_arcsec": (phi / ARCSEC).tolist(),
            "norm_arcsec": (np.linalg.norm(phi, axis=-1) / ARCSEC).tolist()}


def _comp_record(phi_none, phi, level):
    tot, axis = _factors(phi_none, phi)
    d = _phi_record(phi)
    d["factor_total"] = tot.tolist()
    d["factor_E"] = axis[:, 0].tolist()
    d["factor_N"] = axis[:, 1].tolist()
    d["factor_U"] = axis[:, 2].tolist()
    return d


def _summary(phi_none, phi, level):
    tot, axis = _factors(phi_none, phi)
    rms_none = math.sqrt(float(np.mean(np.sum(phi_none ** 2, axis=-1))))
    rms_comp = math.sqrt(float(np.mean(np.sum(phi ** 2, axis=-1))))
    d = {"rms_uncompensated_arcsec": rms_none / ARCSEC,
         "rms_compensated_arcsec": rms_comp / ARCSEC,
         "factor_rms": rms_none / max(rms_comp, 1e-30),
         "factor_total_min": float(tot.min()), "factor_total_median": float(np.median(tot)),
         "factor_heading_min": float(axis[:, 2].min())}
    if level.any():
        d["factor_heading_level_min"] = float(axis[level, 2].min())
        d["factor_heading_level_median"] = float(np.median(axis[level, 2]))
        hn = math.sqrt(float(np.mean(phi_none[level, 2] ** 2)))
        hc = math.sqrt(float(np.mean(phi[level, 2] ** 2)))
        d["factor_heading_level_rms"] = hn / max(hc, 1e-30)
    return d
