"""``rrins-mj align``: the attitude of a log, still or on a moving base, with its 1-sigma."""

from __future__ import annotations

import math
import sys
import warnings
from typing import TYPE_CHECKING

import numpy as np

from rrins_mj.cli.common import (
    add_calibration_option,
    add_earth_options,
    add_log_options,
    calibrated_log,
    earth_for_log,
    json_text,
    log_from_args,
    no_data_refusal,
    print_cells,
    print_wrapped,
)
from rrins_mj.cli.estimate import print_reconfiguration
from rrins_mj.cli.formatting import HelpFormatter
from rrins_mj.core.exceptions import ConfigurationError, InconsistentEstimateWarning
from rrins_mj.core.frames import attitude_error, dcm_to_attitude
from rrins_mj.core.units import ARCSEC, DPH, UG
from rrins_mj.estimation.align.kalman import MEASUREMENTS, default_bias_std
from rrins_mj.estimation.align.moving import (
    ALIGN_METHODS,
    align_log,
    align_method,
    mean_attitude,
)
from rrins_mj.estimation.align.result import MovingAlignment
from rrins_mj.estimation.fdi.reconfigure import reconfigure
from rrins_mj.io.files import output_file, write_text_atomic
from rrins_mj.io.plotting import figure_file, save_figure, subplots
from rrins_mj.studies.metrics import estimate_rows

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def register(sub) -> None:
    """Add the command to an argparse sub-parser set."""
    a = sub.add_parser(
        "align", formatter_class=HelpFormatter,
        help="align a log (still or on a moving base): roll, pitch, heading with 1-sigma",
        description="The attitude of the IMU from a log, with its 1-sigma and the time it "
                    "refers to.\n\n"
                    + "; ".join(f"{m.name}: {m.help}" for m in ALIGN_METHODS.values())
                    + ". The Kalman filter compensates each accelerometer's lever arm and "
                    "uses the gimbal encoders when the log turns through stops.\n\n"
                    "The site is required: a recorded log that does not state it needs "
                    "--lat/--height or --earth. The 1-sigma includes sensor biases of "
                    "the 1-sigma given by --accel-bias-ug/--gyro-bias-dph (default: the "
                    "RMS of the paper's biases); heading cannot be better than the east "
                    "gyro bias over omega_ie cos L, nor tilt than the horizontal "
                    "accelerometer bias over g.\n\n"
                    "The Kalman filter's mean normalised innovation² is checked on both sides "
                    "of its range: above it the data do not fit the model; below it the "
                    "answer stands and its 1σ is pessimistic, by a factor the report "
                    "states.\n\n"
                    "Exit status: 0 done (also with a pessimistic 1σ); 1 the Kalman filter's "
                    "innovations are above their range, or the gravity it estimates "
                    "contradicts the site's model (the answer is printed but is not to be "
                    "trusted); 2 a user error.")
    a.add_argument("log", help="log.npz of `rrins-mj simulate`, or a recorded .csv/.h5 log "
                               "(with --layout and --kind)")
    a.add_argument("--method", choices=tuple(ALIGN_METHODS), default=None,
                   help="alignment method (default kf; with --fdi, stops): one of those "
                        "described above")
    a.add_argument("--fdi", action="store_true",
                   help="first detect a faulty sensor (parity), isolate it (parity, or the "
                        "Earth invariants with further stops of the log) and exclude it, then "
                        "align with the healthy ones; reports excluded_sensors and the alarm "
                        "time, exit 1 when a detected fault cannot be isolated")
    a.add_argument("--measurement", choices=MEASUREMENTS, default="displacement",
                   help="kf: zero displacement (the IMU stays where it was, within the base's "
                        "motion) or zero velocity")
    a.add_argument("--update-hz", type=float, default=1.0, metavar="HZ",
                   help="kf: rate of the filter's updates")
    a.add_argument("--accel-bias-ug", type=float, default=None, metavar="UG",
                   help="1-sigma of each accelerometer bias, µg (the filter's prior and the "
                        "bias part of every method's 1-sigma; default 274 µg)")
    a.add_argument("--gyro-bias-dph", type=float, default=None, metavar="DPH",
                   help="1-sigma of each gyro bias, °/h (default 0.0274 °/h)")
    a.add_argument("--gravity-std-ug", type=float, default=None, metavar="UG",
                   help="kf: 1σ of the site's gravity about the Earth model's normal gravity, "
                        "µg of standard gravity (default 30: the spread between normal-"
                        "gravity formulas and real gravity's anomaly; 0: exact, e.g. for a "
                        "simulated log)")
    a.add_argument("--json", metavar="FILE", default=None,
                   help="write roll_deg, pitch_deg, heading_deg, std_deg, time_s, method and "
                        "the details as JSON")
    a.add_argument("--plot", metavar="FILE", default=None,
                   help="draw the attitude and its 1σ over time, and the error against the "
                        "truth when the log has it (PNG)")
    add_calibration_option(a)
    add_earth_options(a)
    add_log_options(a)
    a.set_defaults(func=run)


def _bias_std(args, earth) -> tuple[tuple[float, float], str]:
    da, dg = default_bias_std(earth.gravity)
    sa = da if args.accel_bias_ug is None else args.accel_bias_ug * UG
    sg = dg if args.gyro_bias_dph is None else args.gyro_bias_dph * DPH
    for name, v in (("--accel-bias-ug", sa), ("--gyro-bias-dph", sg)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigurationError(f"{name} must be a positive number")
    src = "given" if args.accel_bias_ug is not None or args.gyro_bias_dph is not None \
        else "default: the RMS of the paper's biases"
    return (sa, sg), src


def _deg(x: float | np.floating | np.ndarray) -> float:
    return math.degrees(float(x))


def run(args) -> int:
    if args.json is not None:
        output_file(args.json, option="--json")
    if args.plot is not None:
        figure_file(args.plot, option="--plot")
    if not (math.isfinite(args.update_hz) and args.update_hz > 0):
        raise ConfigurationError(f"--update-hz {args.update_hz!r} must be a positive rate, Hz")
    gravity_std = None
    if args.gravity_std_ug is not None:
        if not (math.isfinite(args.gravity_std_ug) and 0 <= args.gravity_std_ug <= 1e4):
            raise ConfigurationError(f"--gravity-std-ug {args.gravity_std_ug!r}: give a 1σ in "
                                     "[0, 10000] µg (0: gravity exact)")
        gravity_std = args.gravity_std_ug * UG
    log = calibrated_log(args, log_from_args(args))
    earth = earth_for_log(args, log)
    bias_std, bias_src = _bias_std(args, earth)
    args.method = args.method or ("stops" if args.fdi else "kf")
    recon = None
    if args.fdi:
        recon, log = reconfigure(log, earth=earth)
        print_reconfiguration(recon)
    elif any(log.no_data_sensors().values()):
        raise ConfigurationError(no_data_refusal(args.log, log.stop_means()))
    method = align_method(args.method)
    if args.plot and not method.history:
        raise ConfigurationError(f"--plot draws a filter's history; --method {args.method} "
                                 "has none")
    with warnings.catch_warnings():   # the command prints its own verdict
        warnings.simplefilter("ignore", InconsistentEstimateWarning)
        res = align_log(log, earth=earth, method=args.method, bias_std=bias_std,
                        measurement=args.measurement, update_hz=args.update_hz,
                        gravity_std=gravity_std)
    if res.stops is not None:
        return _report_stops(args, log, earth, recon, res)
    span = log.t[-1] - log.t[0] + (log.t[1] - log.t[0])
    lay = log.meta.get("layout", "custom")
    print(f"{args.log}: {log.n_samples} samples over {span:.6g} s at {log.rate_hz:.6g} Hz, "
          f"{lay} layout ({log.n_sensors} sensors)")
    print(f"  site: latitude {earth.latitude_deg:.6g}°, g = {earth.gravity:.7g} m/s², "
          f"Earth rate {earth.rate / DPH:.6g} °/h ({earth.name})")
    print(f"method {args.method}: {method.label or method.help}")
    print(f"  attitude at t = {res.time_s:.6f} s ({method.refers_to})")
    r, p, h = res.attitude
    std = np.degrees(res.std)
    for name, v, s in (("roll", r, std[0]), ("pitch", p, std[1]), ("heading", h, std[2])):
        print(f"    {name:<8} {_deg(v):12.6f}°  ± {s:.3g}° (1σ)")
    print_wrapped(f"1σ: {res.covariance_note}; sensor-bias 1σ "
                  f"{bias_std[0] / UG:.4g} µg, {bias_std[1] / DPH:.4g} °/h "
                  f"({bias_src})", "  ")
    trusted = (recon is None or recon.trusted) and res.verdict.trusted
    if res.verdict.gimbal_schedule and not res.verdict.filter:
        print_wrapped(f"the log turns through gimbal stops (its encoder angles change): the "
                      f"{args.method} alignment's 1σ does not hold there; use --method kf, "
                      "which uses the encoders", "  ")
    if res.verdict.base_moves and not res.verdict.filter:
        print_wrapped(f"the base moves during the log (the gyros' body-rate variance is "
                      f"{res.verdict.motion_ratio:.3g} times their noise variance; still: "
                      "about 1): the static alignment assumes a still IMU, and the motion "
                      "enters the means it aligns from (its heading can be off by any angle); "
                      "use --method inertial or kf, which follow the motion", "  ")
    if res.verdict.filter:
        _print_filter(res, earth)
    truth = None
    if np.all(np.isfinite(log.C_bn)):
        if res.window_s is not None:          # an attitude over the whole log
            C_true = mean_attitude(log.C_bn)
            ref = "the mean true attitude over the log"
        else:
            C_true = log.C_bn[int(np.argmin(np.abs(log.t - res.time_s)))]
            ref = "the true attitude then"
        phi = attitude_error(res.dcm, C_true)
        rt, pt, ht = dcm_to_attitude(C_true)
        dh = (math.degrees(h - float(ht)) + 180.0) % 360.0 - 180.0
        truth = {"phi_arcsec": (phi / ARCSEC).tolist(), "reference": ref,
                 "roll_error_deg": _deg(r - float(rt)), "pitch_error_deg": _deg(p - float(pt)),
                 "heading_error_deg": dh}
        print_wrapped(f"truth (simulated log; against {ref}): error phi E, N, U = "
                      + ", ".join(f"{v:+.4g}" for v in phi / ARCSEC) + " arcsec; heading "
                      f"{dh:+.4g}°", "  ")
    if args.json:
        out = res.to_dict()
        out.update({"log": str(args.log), "earth": earth.to_dict(), "trusted": trusted,
                    "bias_std_si": list(bias_std), "bias_std_source": bias_src})
        if recon is not None:
            out.update(recon.result_fields())
        for k in ("bias_history_mps2_radps", "bias_std_history", "dcm_start"):
            out.pop(k, None)
        if truth is not None:
            out["truth"] = truth
        write_text_atomic(args.json, json_text(out))
        print(f"wrote {args.json}")
    if args.plot:
        _plot(res, log, args.plot)
        print(f"wrote {args.plot}")
    if not trusted:
        print("rrins-mj: the alignment is not to be trusted (see the lines above): exit "
              "status 1", file=sys.stderr)
        return 1
    return 0


def _print_filter(res: MovingAlignment, earth) -> None:
    """The filter's verdict (its innovations against their limit) and its bias estimates."""
    v, k = res.verdict, res.kalman
    if k is None:
        print_wrapped(f"filter: {v.nis_text()}", "  ")
        return
    print_wrapped(f"filter: {k.updates} updates at {k.update_hz:.4g} Hz; {v.nis_text()}", "  ")
    g_u = UG
    rows = (("accel µg ", k.accel_bias_mps2, k.accel_bias_std_mps2, g_u),
            ("gyro  °/h", k.gyro_bias_radps, k.gyro_bias_std_radps, DPH))
    print("  biases (estimate ± 1σ; a 1σ near the prior means the log does not show it):")
    for name, b, sd, unit in rows:
        b, sd = np.asarray(b) / unit, np.asarray(sd) / unit
        print_cells(f"    {name} ", [f"{x:+.4g}±{y:.2g}" for x, y in zip(b, sd, strict=True)])
    if v.gravity is not None:
        print_wrapped(v.gravity_text(), "  ")
    if k.unobservable:
        print_wrapped("not observable in this log (std > 90 % of the prior): "
                      + "; ".join(k.unobservable), "  ")


def _report_stops(args, log, earth, recon, res: MovingAlignment) -> int:
    """A result on the log's stops: the biases from every stop, then the first stop's
    alignment."""
    est, al, sm = res.stops.estimate, res.stops.alignment, res.stops.stop_means
    kept = recon.kept_sensors if recon is not None else tuple(range(log.n_sensors))
    r, p, h = dcm_to_attitude(al.dcm)
    sd = al.predicted_std
    print(f"{args.log}: {sm.n_stops} stops, {log.n_sensors} sensors "
          f"({', '.join(str(j + 1) for j in kept)})")
    method = align_method(res.method)
    print(f"method {res.method}: {method.label or method.help}")
    for name, v in (("roll", r), ("pitch", p), ("heading", h)):
        print(f"    {name:<8} {_deg(v):12.6f}°")
    print_wrapped(f"1σ of phi E, N, U: {', '.join(f'{x / ARCSEC:.4g}' for x in sd)} arcsec "
                  f"(from the {log.n_sensors}-sensor bias bound and the noise of the means)",
                  "  ")
    rows = estimate_rows(est, truth_accel=None, truth_gyro=None,
                         sensors=kept)
    for kind, unit in (("accel", "µg"), ("gyro", "°/h")):
        print_cells(f"    {kind:<5} {unit:<4} ", [
            f"{r_['sensor'][len(kind):]}: {r_['estimate']:+.5g}±{r_['sigma']:.2g}"
            for r_ in rows if r_["sensor"].startswith(kind)])
    print_wrapped(f"bias verdict: {est.consistency.summary()}", "  ")
    trusted = res.verdict.trusted and (recon is None or recon.trusted)
    truth = None
    if sm.dcm_true is not None and np.all(np.isfinite(sm.dcm_true)):
        phi = attitude_error(al.dcm, sm.dcm_true[0])
        truth = {"phi_arcsec": (phi / ARCSEC).tolist(),
                 "phi_over_sigma": (phi / sd).tolist()}
        print_wrapped("truth (simulated log): error phi E, N, U = "
                      + ", ".join(f"{v / ARCSEC:+.4g}" for v in phi) + " arcsec ("
                      + ", ".join(f"{v:+.2f}" for v in phi / sd) + " sigma)", "  ")
    if args.json:
        out = {"log": str(args.log), "method": res.method, "earth": earth.to_dict(),
               "roll_deg": _deg(r), "pitch_deg": _deg(p), "heading_deg": _deg(h),
               "phi_std_arcsec": (sd / ARCSEC).tolist(), "stop": 1,
               "sensors": [j + 1 for j in kept], "biases": rows,
               "bias_verdict": est.consistency.summary(), "trusted": trusted}
        if recon is not None:
            out.update(recon.result_fields())
        if truth is not None:
            out["truth"] = truth
        write_text_atomic(args.json, json_text(out))
        print(f"wrote {args.json}")
    if not trusted:
        print("rrins-mj: the alignment is not to be trusted (see above): exit status 1",
              file=sys.stderr)
        return 1
    return 0


def _wrap180(x_deg: float | np.ndarray) -> np.ndarray:
    return (np.asarray(x_deg, float) + 180.0) % 360.0 - 180.0


def _heading_track(h_rad: np.ndarray) -> np.ndarray:
    """A heading history in degrees, continuous (unwrapped) and shifted by whole turns so
    that its last value is in -180..180 when it points within 90° of north, else in
    0..360: no 360-450° values after a start just west of north."""
    h = np.degrees(np.unwrap(np.asarray(h_rad, float)))
    last = float(h[-1])
    target = float(_wrap180(last)) if abs(float(_wrap180(last))) <= 90.0 else last % 360.0
    return h + 360.0 * np.round((target - last) / 360.0)


def alignment_figure(method: str, history_t: np.ndarray, history_dcm: np.ndarray,
                     history_std: np.ndarray, truth_t: np.ndarray | None = None,
                     truth_C_bn: np.ndarray | None = None) -> Figure:
    """Roll, pitch, heading of a filter's history with ±1σ, the truth where known, and the
    error (against the truth) or the 1σ alone against time.

    Parameters
    ----------
    method : str
        The alignment method's name (labels).
    history_t : ndarray, shape (M,)
        Times of the history, s.
    history_dcm : ndarray, shape (M, 3, 3)
        Estimated body-to-navigation matrices.
    history_std : ndarray, shape (M, 3)
        1σ of roll, pitch, heading, rad.
    truth_t : ndarray, shape (N,), optional
        Times of the true attitude, s.
    truth_C_bn : ndarray, shape (N, 3, 3), optional
        The true body-to-navigation matrices (a simulated log).

    Returns
    -------
    matplotlib.figure.Figure
        Four panels sharing the time axis. The heading is unwrapped around the estimate
        (:func:`_heading_track`) and the truth drawn in the same turn. With the truth, the
        last panel is the error |estimate - truth| of roll, pitch and heading (heading error
        within ±180°) beside the filter's 1σ, log scale; without it, the 1σ alone.
    """
    fig, axes = subplots(4, 1, figsize=(8, 9.5), sharex=True, layout="constrained")
    tt = np.asarray(history_t, float)
    r, p, h_rad = dcm_to_attitude(history_dcm)
    est = [np.degrees(r), np.degrees(p), _heading_track(h_rad)]
    s = np.degrees(np.asarray(history_std, float))
    names = ("roll", "pitch", "heading")
    truth = truth_C_bn is not None and truth_t is not None and bool(
        np.all(np.isfinite(truth_C_bn)))
    if truth:
        assert truth_t is not None and truth_C_bn is not None
        t_true = np.asarray(truth_t, float)
        tr, tp, th = dcm_to_attitude(truth_C_bn)
        true = [np.degrees(tr), np.degrees(tp), np.degrees(np.unwrap(th))]
        # the truth's turn: the one nearest the estimate at the end of the history
        k_end = int(np.argmin(np.abs(t_true - tt[-1])))
        true[2] = true[2] + 360.0 * np.round((est[2][-1] - true[2][k_end]) / 360.0)
        idx = np.clip(np.searchsorted(t_true, tt), 0, len(t_true) - 1)
        err = [_wrap180(e - tv[idx]) for e, tv in zip(est, true, strict=True)]
    for k, ax in enumerate(axes[:3]):
        ax.plot(tt, est[k], color="C0", label=f"{method} estimate")
        ax.fill_between(tt, est[k] - s[:, k], est[k] + s[:, k], color="C0", alpha=0.25,
                        label="±1σ")
        if truth:
            ax.plot(t_true, true[k], color="k", lw=0.6, alpha=0.6, label="truth")
        ax.set_ylabel(f"{names[k]} (°)")
        ax.grid(alpha=0.3)
    last = axes[3]
    for k in range(3):
        if truth:
            last.semilogy(tt, np.maximum(np.abs(err[k]), 1e-12), color=f"C{k + 1}",
                          label=f"{names[k]}: |error|")
            last.semilogy(tt, s[:, k], color=f"C{k + 1}", ls="--", lw=1.0,
                          label=f"{names[k]}: 1σ")
        else:
            last.semilogy(tt, s[:, k], color=f"C{k + 1}", label=f"{names[k]}: 1σ")
    last.set_ylabel("error against the truth\nand 1σ (°)" if truth else "1σ (°)")
    last.grid(alpha=0.3, which="both")
    fig.legend(*last.get_legend_handles_labels(), loc="outside lower center", fontsize=8,
               ncol=3, frameon=False)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"{method} alignment: attitude, 1σ" + (" and error" if truth else "")
                      + " over time")
    return fig


def _plot(res: MovingAlignment, log, path) -> None:
    save_figure(alignment_figure(res.method, res.history_t, res.history_dcm, res.history_std,
                                 log.t, log.C_bn), path)
