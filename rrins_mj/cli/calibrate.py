"""``rrins-mj calibrate``: scale factors, misalignments and biases from a gimbal calibration
log, with their 1-sigma and a verdict."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, NamedTuple

import numpy as np

from rrins_mj.cli.common import (
    SubParsers,
    add_earth_options,
    add_log_options,
    earth_for_log,
    json_text,
    log_from_args,
    print_wrapped,
)
from rrins_mj.cli.formatting import HelpFormatter
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import ARCSEC
from rrins_mj.estimation.calib import Calibration, calibrate
from rrins_mj.estimation.calib.frame import axis_report
from rrins_mj.estimation.calib.kf import FRAME_KF, KalmanCalibration, calibrate_kf
from rrins_mj.estimation.calib.log_data import (
    calib_data_from_log,
    lever_arm_caution,
    log_encoder_sigma,
)
from rrins_mj.estimation.calib.report import (
    FORWARD_MODEL,
    FRAME,
    MODELS,
    kalman_model_options,
    model_options,
    sensor_entries,
    simulator_terms,
    time_offset_entry,
    truth_z_scores,
)
from rrins_mj.io.calibration_file import write_calibration
from rrins_mj.io.files import output_file, write_text_atomic
from rrins_mj.io.log import ImuLog
from rrins_mj.sensors.errors import SensorErrors

#: The calibration methods: the encoder-aided fit, the Kalman filter for logs without angles.
METHODS = ("encoder", "kf")


def register(sub: SubParsers) -> None:
    """Add the command to an argparse sub-parser set."""
    c = sub.add_parser(
        "calibrate", formatter_class=HelpFormatter,
        help="calibrate scale factors, misalignments and biases from a gimbal log",
        description="The systematic calibration of a log that turns the IMU through a "
                    "multi-position schedule on the gimbal (e.g. `rrins-mj simulate "
                    "examples/systematic-calibration.toml`; a log of a moving base is "
                    "calibrated as if the base stood still, for the verdict to judge): per "
                    "sensor and kind the scale factor (ppm), two misalignment angles (arcsec) "
                    "and the bias (µg, °/h), from the stop means and the gyro increments "
                    "through the slews against the encoder angles (docs/method.md §11: `rrins-mj "
                    "docs method 11`), each "
                    "with its 1-sigma (the Cramér-Rao bound); or, with --method kf, for a log "
                    "without turntable angles, by a Kalman filter on the navigation errors "
                    "through the holds and turns (its 1-sigma the filter's covariance); the "
                    "frame-free angles between the sensing axes; and a verdict: the "
                    "chi-square of the residuals (of the filter's innovations) on both sides "
                    "of its range.\n\n"
                    f"Forward model, as `simulate` applies it: {FORWARD_MODEL}, with axis the "
                    "unit sensing axis in the body frame (the gimbal's inner frame).\n\n"
                    "Exit status: 0 the calibration is consistent, 1 it is not to be trusted "
                    "(the verdict says why), 2 a user error (bad log or option, a schedule "
                    "that cannot determine the parameters).")
    c.add_argument("log", help="log.npz of `rrins-mj simulate`, or a recorded .csv/.h5 log (with "
                               "--layout and --kind); --method encoder needs its stop, label "
                               "and encoder columns, --method kf only the readings")
    c.add_argument("--model", choices=tuple(MODELS), default="scale-misalignment",
                   help="what to estimate: " + "; ".join(f"{k}: {v}" for k, v in MODELS.items()))
    c.add_argument("--method", choices=METHODS, default="encoder",
                   help="encoder: the gimbal's encoder angles give every stop's attitude and "
                        "every slew's rotation (at the Cramér-Rao bound; needs the encoder "
                        "and stop columns). kf: for a log whose rotation sequence is unknown "
                        "(a lab's multi-position table, another toolbox's log, no turntable "
                        "angles): a Kalman filter navigates through the holds and turns it "
                        "finds in the data, with zero-velocity and zero-rotation observations "
                        "in the holds and the parity residuals of a redundant layout, iterated "
                        "until the parameters settle; the body frame is then the "
                        "accelerometers' (docs/method.md §11.8)")
    c.add_argument("--encoder-sigma-arcsec", type=float, default=None, metavar="ARCSEC",
                   help="1-sigma of each stop's encoder attitude error per axis, arcsec (a "
                        "bound: better encoders pass the verdict); default: from the gimbal "
                        "encoder noise and quantisation a simulated log states, 0 (exact "
                        "encoders) for a log that states none")
    c.add_argument("--stops-only", action="store_true",
                   help="fit the stop means alone, without the slews' gyro increments (for a "
                        "log whose slews have dropouts; the gyro scale factors and "
                        "misalignments are then seen only through the Earth rate)")
    c.add_argument("--json", metavar="FILE", default=None,
                   help="write the calibration per kind and sensor (scale_ppm, "
                        "misalignment_arcsec, bias_ug or bias_dph, axis_b; accelerometers also "
                        "quadratic_ug_per_g2 and lever_arm_mm; each with its _std), "
                        "time_offset_ms, frame, method, trusted and time_s as JSON (the full "
                        "model's terms null where --model does not fit them)")
    c.add_argument("--out", metavar="FILE", default=None,
                   help="write the calibration as TOML (edge units), to be applied later")
    add_earth_options(c)
    add_log_options(c)
    c.set_defaults(func=run)


def _table(kind: str, rows: list[dict], bias_key: str, bias_unit: str) -> None:
    """Print one kind's sensors: estimate ± 1-sigma of each parameter."""
    title = "gyros" if kind == "gyro" else "accelerometers"
    quad = "quadratic_ug_per_g2" in rows[0]
    print(f"{title} (estimate ± 1-sigma)")
    head = (f"  {'sensor':<7}{'scale, ppm':>20}  {'misalignment a, c, arcsec':>34}  "
            f"{'bias, ' + bias_unit:>20}")
    print(head + (f"  {'quadratic, µg/g²':>18}" if quad else ""))
    for r in rows:
        (a, c), (sa, sc) = r["misalignment_arcsec"], r["misalignment_arcsec_std"]
        line = (f"  {r['sensor']:<7}{_pm(r['scale_ppm'], r['scale_ppm_std'], 3):>20}  "
                f"{_pm(a, sa, 3) + ', ' + _pm(c, sc, 3):>34}  "
                f"{_pm(r[bias_key], r[bias_key + '_std'], 4 if kind == 'gyro' else 2):>20}")
        if quad:
            line += f"  {_pm(r['quadratic_ug_per_g2'], r['quadratic_ug_per_g2_std'], 2):>18}"
        print(line)
    if "lever_arm_mm" in rows[0]:
        print("  lever arm from the gyros' centre, body x, y, z, mm (estimate ± 1-sigma)")
        for r in rows:
            print(f"  {r['sensor']:<7}" + ", ".join(
                _pm(v, s, 3) for v, s in zip(r["lever_arm_mm"], r["lever_arm_mm_std"],
                                             strict=True)))


def _pm(value: float, std: float, digits: int) -> str:
    if std == 0:
        return f"{value:+.{digits}f} (held)"
    return f"{value:+.{digits}f} ± {std:.2g}"


def _truth(meta: dict, result: Calibration, H: np.ndarray) -> dict[str, float]:
    """The estimates' errors in bounds against a simulated log's errors ({} for a recorded
    log, or metadata that does not hold the simulator's errors)."""
    stated = meta.get("errors")
    if not isinstance(stated, dict) or "accel_bias" not in stated:   # a recorded log's noise
        return {}
    try:
        errors = SensorErrors.from_dict(stated)
    except (TypeError, ValueError, ConfigurationError):
        return {}
    if errors.n_sensors != H.shape[0]:
        return {}
    sites = meta.get("sites_m")
    try:
        sites_m = None if sites is None else np.asarray(sites, float).reshape(H.shape[0], 3)
    except (TypeError, ValueError):
        return {}
    return truth_z_scores(result, errors, H, sites_m)


def _encoder_sigma(args: argparse.Namespace, log: ImuLog) -> tuple[float, str]:
    """The encoder bound (rad) and its source: the option, the log's statement, or 0."""
    if args.encoder_sigma_arcsec is not None:
        return args.encoder_sigma_arcsec * ARCSEC, "--encoder-sigma-arcsec"
    stated = log_encoder_sigma(log)
    if stated is None:
        return 0.0, "assumed exact: the log states no encoder errors (give " \
                    "--encoder-sigma-arcsec)"
    return stated


#: What the encoder method's verdict cannot see (measured in docs/method.md §11.9).
IDEAL_GIMBAL = ("the gimbal's joint axes and encoder zeros exact (the model takes the encoder "
                "angles as the IMU's attitude): 0.5 arcsec of axis tilt or encoder offset puts "
                "the gyro misalignments at 3-5 times their 1-sigma while the chi-square still "
                "passes in 40-87 % of runs (docs/method.md §11.9: `rrins-mj docs method 11.9`)")


def _with_unfitted(rows: list[dict]) -> list[dict]:
    """The accelerometer rows with the full model's terms as null where the model did not
    fit them, so that every JSON file has the same fields."""
    keys = ("quadratic_ug_per_g2", "quadratic_ug_per_g2_std", "lever_arm_mm",
            "lever_arm_mm_std")
    return [{**row, **{k: None for k in keys if k not in row}} for row in rows]


def _passes(result: Calibration) -> str:
    if isinstance(result, KalmanCalibration):
        weak = f", weak: {', '.join(result.weak)}" if result.weak else ""
        return (f"filter passes (last change {result.last_change:.2g} sigma{weak}; "
                f"{result.holds} holds found)")
    return "iterations"


class _Fit(NamedTuple):
    """One calibration as the command reports it."""

    result: Calibration
    H: np.ndarray           # the nominal axes it was fitted with
    used: str               # what it used, for the first line
    frame: str              # the body frame, stated
    in_frame: str           # the same, short, for the frame-free report
    counts: dict[str, Any]  # the JSON fields that say what it used
    encoder: dict[str, Any]  # the encoder method's bound, its source, what its verdict assumes


def _calibrate(args: argparse.Namespace, log: ImuLog, earth: Earth) -> _Fit:
    """The calibration by the chosen method."""
    if args.method == "kf":
        if log.moving_base:
            raise ConfigurationError("the log is of a moving base: the calibration needs the "
                                     "table on a base at rest")
        if log.axes is None:
            raise ConfigurationError("the log states no sensor axes: give --layout")
        H = np.asarray(log.axes, float)
        sites = log.meta.get("sites_m")
        kres = calibrate_kf(log.t, log.dtheta, log.dvel, H, earth=earth,
                            sites_b=None if sites is None else np.asarray(sites, float),
                            options=kalman_model_options(args.model))
        counts = {"holds": kres.holds, "hold_s": kres.hold_s, "start_s": kres.start_s,
                  "kf": {"last_change_sigma": kres.last_change, "weak": list(kres.weak),
                         "unseen": list(kres.unseen)}}
        return _Fit(kres, H, f"{kres.holds} holds found in {float(log.t[-1] - log.t[0]):.0f} s",
                    FRAME_KF, "the accelerometer frame", counts, {})
    if not np.any(np.isfinite(log.encoder)):
        raise ConfigurationError(f"{args.log} has no encoder angles: --method encoder needs "
                                 "them; use --method kf for a log without turntable angles")
    sigma, source = _encoder_sigma(args, log)
    data = calib_data_from_log(log, earth, slews=not args.stops_only, moving_base=True)
    res = calibrate(data, model_options(args.model, encoder_sigma=sigma))
    stops, slews = int(data.f.shape[-2]), int(data.slew_start.size)
    return _Fit(res, data.layout.H, f"{stops} stops, {slews} measured slews", FRAME,
                "the inner frame", {"stops": stops, "slews": slews},
                {"encoder_sigma_arcsec": sigma / ARCSEC, "encoder_sigma_source": source,
                 "assumes": IDEAL_GIMBAL})


def run(args: argparse.Namespace) -> int:
    sigma = args.encoder_sigma_arcsec
    if sigma is not None and not (math.isfinite(sigma) and sigma >= 0):
        raise ConfigurationError(f"--encoder-sigma-arcsec {sigma:g}: give the encoders' error, "
                                 "a number of arcsec >= 0")
    for opt in ("json", "out"):
        if getattr(args, opt) is not None:
            output_file(getattr(args, opt), option=f"--{opt}")
    log = log_from_args(args)
    earth = earth_for_log(args, log)
    fit = _calibrate(args, log, earth)
    result, H = fit.result, fit.H
    entries = sensor_entries(result, H)
    print_wrapped(f"calibration of {args.log}: {fit.used}, {H.shape[0]} sensors of each kind; "
                  f"model {args.model}, method {args.method}; body frame: {fit.frame}")
    if fit.encoder:
        print_wrapped(f"encoder bound: {fit.encoder['encoder_sigma_arcsec']:.3g} arcsec per "
                      f"stop and axis ({fit.encoder['encoder_sigma_source']}; the verdict takes "
                      "it as a bound)")
    if log.moving_base:
        print_wrapped("the base moved during the log: calibrated as if it stood still (the "
                      "model's assumption); the verdict judges what the motion leaves in the "
                      "residuals")
    _table("gyro", entries["gyro"], "bias_dph", "°/h")
    _table("accel", entries["accel"], "bias_ug", "µg")
    offset = time_offset_entry(result)
    if offset:
        print(f"accelerometer time offset (their lag behind the gyros): "
              f"{_pm(offset['time_offset_ms'], offset['time_offset_ms_std'], 4)} ms")
        caution = lever_arm_caution(log)
        if caution:
            print_wrapped(f"note: {caution}")
    print("frame-free (scale factors, biases, the angles between sensing axes):")
    for line in axis_report(result, H, fit.in_frame).splitlines():
        print_wrapped(line.strip(), "    " if line.startswith(" ") else "  ")
    trusted = bool(result.ok)
    verdict = (f"chi2 = {float(result.chi2):.4g} on {result.dof} dof, P(upper) = "
               f"{float(result.p_value):.3g}, P(lower) = {float(result.p_lower):.3g} (each "
               f"tail tested at {result.p_min / 2:g}), "
               f"{'converged' if bool(result.converged) else 'not converged'} in "
               f"{result.iterations} {_passes(result)}: "
               + ("trusted" if trusted else "NOT TO BE TRUSTED: " + result.reason()))
    print_wrapped(f"verdict: {verdict}")
    if fit.encoder:
        print_wrapped(f"assumes: {fit.encoder['assumes']}")
    z = _truth(log.meta, result, H)
    if z:
        worst = max(z, key=lambda k: abs(z[k]))
        print_wrapped(f"truth (simulated log): the {len(z)} estimates are within "
                      f"{abs(z[worst]):.2g} sigma of the injected errors (largest: {worst}, "
                      f"{z[worst]:+.2f} sigma)")
    fields = {"frame": fit.frame, "forward_model": FORWARD_MODEL, "model": args.model,
              "method": args.method, "trusted": trusted, "time_s": float(log.t[-1]),
              "layout": str(log.meta.get("layout") or get_layout(H).name),
              "axes_nominal": H.tolist(), **fit.encoder}
    if args.json:
        out = {"log": str(args.log), **fields, "gyro": entries["gyro"],
               "accel": _with_unfitted(entries["accel"]), "base_dcm": result.C_base.tolist(),
               "verdict": {"chi2": float(result.chi2), "dof": result.dof,
                           "p_value": float(result.p_value), "p_lower": float(result.p_lower),
                           "converged": bool(result.converged), "reason": result.reason()},
               "time_offset_ms": offset.get("time_offset_ms"),
               "time_offset_ms_std": offset.get("time_offset_ms_std"),
               **fit.counts,
               "moving_base": bool(log.moving_base),
               "truth_z": z or None,
               "earth": earth.to_dict(), "units": {"scale": "ppm", "misalignment": "arcsec",
                                                   "accel bias": "µg", "gyro bias": "°/h",
                                                   "quadratic": "µg/g²", "lever arm": "mm",
                                                   "time offset": "ms"}}
        write_text_atomic(args.json, json_text(out))
        print(f"wrote {args.json}")
    if args.out:
        write_calibration(args.out, entries, {**fields, **simulator_terms(entries, offset)})
        print(f"wrote {args.out}")
    if not trusted:
        print_wrapped(f"rrins-mj: the calibration is not to be trusted ({result.reason()}): "
                      "exit status 1", file=sys.stderr)
    return 0 if trusted else 1
