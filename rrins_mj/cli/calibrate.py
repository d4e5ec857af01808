"""``rrins-mj calibrate``: scale factors, misalignments and biases from a gimbal calibration
log, with their 1-sigma and a verdict."""

from __future__ import annotations

import argparse
import math
import sys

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
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.units import ARCSEC
from rrins_mj.estimation.calib import Calibration, calibrate
from rrins_mj.estimation.calib.frame import axis_report
from rrins_mj.estimation.calib.log_data import calib_data_from_log
from rrins_mj.estimation.calib.report import (
    FORWARD_MODEL,
    FRAME,
    MODELS,
    model_options,
    sensor_entries,
    truth_z_scores,
)
from rrins_mj.io.calibration_file import write_calibration
from rrins_mj.io.files import output_file, write_text_atomic
from rrins_mj.sensors.errors import SensorErrors

#: The calibration methods: the encoder-aided fit is the only one so far.
METHODS = ("encoder",)


def register(sub: SubParsers) -> None:
    """Add the command to an argparse sub-parser set."""
    c = sub.add_parser(
        "calibrate", formatter_class=HelpFormatter,
        help="calibrate scale factors, misalignments and biases from a gimbal log",
        description="The systematic calibration of a log that turns the IMU through a "
                    "multi-position schedule on the gimbal (e.g. `rrins-mj simulate "
                    "examples/systematic-calibration.toml`; a log of a moving base is "
                    "calibrated as if the base stood still, for the verdict to judge): per "
                    "sensor and kind the scale factor (ppm), two misalignment angles "
                    "(arcsec) and the bias (µg, °/h), from the stop means and the gyro "
                    "increments through the slews against the encoder angles (docs/method.md "
                    "§11), each with its 1-sigma (the Cramér-Rao bound); the frame-free "
                    "angles between the sensing axes; and a verdict: the chi-square of the "
                    "residuals on both sides of its range.\n\n"
                    f"Forward model, as `simulate` applies it: {FORWARD_MODEL}, with axis the "
                    "unit sensing axis in the body frame (the gimbal's inner frame).\n\n"
                    "Exit status: 0 the calibration is consistent, 1 it is not to be trusted "
                    "(the verdict says why), 2 a user error (bad log or option, a schedule "
                    "that cannot determine the parameters).")
    c.add_argument("log", help="log.npz of `rrins-mj simulate`, or a recorded .csv/.h5 log with "
                               "stop, label and encoder columns (with --layout and --kind)")
    c.add_argument("--model", choices=tuple(MODELS), default="scale-misalignment",
                   help="what to estimate: " + "; ".join(f"{k}: {v}" for k, v in MODELS.items()))
    c.add_argument("--method", choices=METHODS, default="encoder",
                   help="encoder: the gimbal's encoder angles give every stop's attitude and "
                        "every slew's rotation (the only method so far; a Kalman filter for "
                        "logs without turntable angles is not available yet)")
    c.add_argument("--encoder-sigma-arcsec", type=float, default=0.0, metavar="ARCSEC",
                   help="1-sigma of each stop's encoder attitude error per axis, arcsec (a "
                        "bound: better encoders pass the verdict; default 0, exact encoders)")
    c.add_argument("--json", metavar="FILE", default=None,
                   help="write the calibration per kind and sensor (scale_ppm, "
                        "misalignment_arcsec, bias_ug or bias_dph, axis_b, each with its _std), "
                        "frame, method, trusted and time_s as JSON")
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
    return truth_z_scores(result, errors, H)


def run(args: argparse.Namespace) -> int:
    sigma = args.encoder_sigma_arcsec
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ConfigurationError(f"--encoder-sigma-arcsec {sigma:g}: give the encoders' error, "
                                 "a number of arcsec >= 0")
    for opt in ("json", "out"):
        if getattr(args, opt) is not None:
            output_file(getattr(args, opt), option=f"--{opt}")
    log = log_from_args(args)
    earth = earth_for_log(args, log)
    data = calib_data_from_log(log, earth, moving_base=True)
    result = calibrate(data, model_options(args.model, encoder_sigma=sigma * ARCSEC))
    H = data.layout.H
    entries = sensor_entries(result, H)
    print_wrapped(f"calibration of {args.log}: {data.f.shape[-2]} stops, "
                  f"{data.slew_start.size} measured slews, {data.layout.n} sensors of each "
                  f"kind; model {args.model}, method {args.method}; body frame: {FRAME}")
    if log.moving_base:
        print_wrapped("the base moved during the log: calibrated as if it stood still (the "
                      "model's assumption); the verdict judges what the motion leaves in the "
                      "residuals")
    _table("gyro", entries["gyro"], "bias_dph", "°/h")
    _table("accel", entries["accel"], "bias_ug", "µg")
    print("frame-free (scale factors, biases, the angles between sensing axes):")
    for line in axis_report(result, H).splitlines():
        print_wrapped(line.strip(), "    " if line.startswith(" ") else "  ")
    trusted = bool(result.ok)
    verdict = (f"chi2 = {float(result.chi2):.4g} on {result.dof} dof, P(upper) = "
               f"{float(result.p_value):.3g}, P(lower) = {float(result.p_lower):.3g} (each "
               f"tail tested at {result.p_min / 2:g}), "
               f"{'converged' if bool(result.converged) else 'not converged'} in "
               f"{result.iterations} iterations: "
               + ("trusted" if trusted else "NOT TO BE TRUSTED: " + result.reason()))
    print_wrapped(f"verdict: {verdict}")
    z = _truth(log.meta, result, H)
    if z:
        worst = max(z, key=lambda k: abs(z[k]))
        print_wrapped(f"truth (simulated log): the {len(z)} estimates are within "
                      f"{abs(z[worst]):.2g} sigma of the injected errors (largest: {worst}, "
                      f"{z[worst]:+.2f} sigma)")
    fields = {"frame": FRAME, "forward_model": FORWARD_MODEL, "model": args.model,
              "method": args.method, "trusted": trusted, "time_s": float(log.t[-1]),
              "layout": str(log.meta.get("layout") or data.layout.name),
              "axes_nominal": H.tolist()}
    if args.json:
        out = {"log": str(args.log), **fields, "gyro": entries["gyro"],
               "accel": entries["accel"], "base_dcm": result.C_base.tolist(),
               "verdict": {"chi2": float(result.chi2), "dof": result.dof,
                           "p_value": float(result.p_value), "p_lower": float(result.p_lower),
                           "converged": bool(result.converged), "reason": result.reason()},
               "stops": int(data.f.shape[-2]), "slews": int(data.slew_start.size),
               "moving_base": bool(log.moving_base),
               "truth_z": z or None,
               "earth": earth.to_dict(), "units": {"scale": "ppm", "misalignment": "arcsec",
                                                   "accel bias": "µg", "gyro bias": "°/h",
                                                   "quadratic": "µg/g²"}}
        write_text_atomic(args.json, json_text(out))
        print(f"wrote {args.json}")
    if args.out:
        write_calibration(args.out, entries, fields)
        print(f"wrote {args.out}")
    if not trusted:
        print_wrapped(f"rrins-mj: the calibration is not to be trusted ({result.reason()}): "
                      "exit status 1", file=sys.stderr)
    return 0 if trusted else 1
