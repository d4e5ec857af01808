"""The ``rrins-mj`` command line.

Every sub-command has ``--help``. A user error (bad scenario file, unreadable log, bad
option) prints one line ``rrins-mj: error: ...`` naming what is wrong and exits with status 2;
never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__
from .exceptions import ConfigurationError, RrinsError

G_UG = 1e-6  # micro-g, times the g unit


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Keeps the descriptions' line breaks and shows every option's default."""


def _fail(message: str, status: int = 2):
    print(f"rrins-mj: error: {message}", file=sys.stderr)
    raise SystemExit(status)


# ---------------------------------------------------------------------- simulate
def cmd_simulate(args) -> int:
    from .scenario import load_scenario
    from .simulate import simulate

    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario = scenario.replace(seed=args.seed)
    if args.dwell is not None:
        scenario = scenario.replace(dwell_mode=args.dwell)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = simulate(scenario, progress=not args.quiet)
    log_path = log.save(out / "log.npz")
    summary = log.summary()
    summary["scenario"] = scenario.to_dict()
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    scenario.save_toml(out / "scenario.toml")
    g = scenario.earth.gravity
    print(f"{scenario.name}: {summary['samples']} samples at {summary['rate_hz']:g} Hz, "
          f"{summary['duration_s']:.2f} s, {log.n_sensors} gyros + {log.n_sensors} accels")
    print(f"{'stop':>4} {'roll':>8} {'pitch':>8} {'heading':>8} {'slew s':>7} {'settle s':>8} "
          f"{'dwell s':>8}  mean accel (g)")
    for s in summary["stops"]:
        acc = " ".join(f"{a / g:+.6f}" for a in s["accel_mean_mps2"])
        print(f"{s['stop']:>4} {s['roll_deg']:8.3f} {s['pitch_deg']:8.3f} "
              f"{s['heading_deg']:8.3f} {s['slew_time_s']:7.3f} {s['settle_time_s']:8.3f} "
              f"{s['dwell_s']:8.2f}  {acc}")
    print(f"wrote {log_path}, {out / 'summary.json'}, {out / 'scenario.toml'}")
    return 0


# ---------------------------------------------------------------------- render
def cmd_render(args) -> int:
    from ._gl import prefer_egl_if_headless

    prefer_egl_if_headless()  # before the first mujoco import
    from .render import render_schedule
    from .scenario import load_scenario
    from .simulate import make_platform

    scenario = load_scenario(args.scenario)
    platform = make_platform(scenario)
    try:
        path = render_schedule([s.attitude for s in scenario.stops], args.out,
                               platform=platform, width=args.width, height=args.height,
                               fps=args.fps, stride=args.stride, dwell_s=args.hold,
                               stop_dwells_s=[s.dwell_s for s in scenario.stops],
                               dwell_mode=scenario.dwell_mode, progress=not args.quiet)
    finally:
        platform.close()
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def _stride(text: str) -> int | None:
    """``--stride``: a positive integer or "auto" (None)."""
    if text == "auto":
        return None
    try:
        k = int(text)
    except ValueError:
        k = 0
    if k < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive integer or 'auto'")
    return k


# ---------------------------------------------------------------------- estimate
def _estimate_table(est, *, truth_accel=None, truth_gyro=None, g_unit=9.8):
    """Rows (sensor, kind, truth, estimate, error, error %, 1 sigma) in ug and deg/h."""
    import numpy as np

    from .units import DPH

    rows = []
    std = None if est.covariance is None else np.sqrt(np.diag(est.covariance))
    n = len(est.accel)
    for kind, values, truth, scale, unit in (
            ("accel", est.accel, truth_accel, G_UG * g_unit, "ug"),
            ("gyro", est.gyro, truth_gyro, DPH, "deg/h")):
        for i in range(n):
            t = None if truth is None else float(truth[i])
            e = float(values[i])
            s = None if std is None else float(std[i if kind == "accel" else n + i])
            rows.append({
                "sensor": f"{kind}{i + 1}", "unit": unit,
                "truth": None if t is None else t / scale, "estimate": e / scale,
                "error": None if t is None else (e - t) / scale,
                "error_pct": None if t is None or t == 0 else 100.0 * (e - t) / t,
                "sigma": None if s is None else s / scale,
            })
    return rows


def _print_rows(rows, title):
    def fmt(v, spec):
        return f"{v:{spec}}" if v is not None else "-"

    print(title)
    print(f"  {'sensor':<7} {'unit':<6} {'truth':>11} {'estimate':>11} {'error':>11} "
          f"{'error %':>8} {'1-sigma':>10}")
    for r in rows:
        print(f"  {r['sensor']:<7} {r['unit']:<6} {fmt(r['truth'], '11.5f')} "
              f"{fmt(r['estimate'], '11.5f')} {fmt(r['error'], '+11.5f')} "
              f"{fmt(r['error_pct'], '+8.3f')} {fmt(r['sigma'], '10.5f')}")


def cmd_estimate(args) -> int:
    import numpy as np

    from .estimation import METHODS, estimate_biases
    from .log import ImuLog

    log = ImuLog.load(args.log)
    sm = log.stop_means()
    earth = _log_earth(log)
    methods = list(METHODS) if args.method == "all" else [args.method]
    truth_a = truth_g = None
    if "accel_bias_true" in sm.meta:
        truth_a = np.asarray(sm.meta["accel_bias_true"]).mean(axis=0)
        truth_g = np.asarray(sm.meta["gyro_bias_true"]).mean(axis=0)
    g_unit = log.meta.get("scenario", {}).get("errors", {}).get("g_unit_mps2", earth.gravity)
    result = {"log": str(args.log), "earth": earth.to_dict(), "methods": {}}
    for m in methods:
        est = estimate_biases(sm, earth=earth, method=m)
        rows = _estimate_table(est, truth_accel=truth_a, truth_gyro=truth_g, g_unit=g_unit)
        _print_rows(rows, f"method {m}  (accel in ug, 1 g = {g_unit:g} m/s^2; gyro in deg/h)")
        result["methods"][m] = {"rows": rows, "estimate": est.to_dict()}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2, default=float))
        print(f"wrote {args.json}")
    return 0


# ---------------------------------------------------------------------- detect
def _log_noise(log, sm):
    """Per-sample white-noise std (sigma_f (n,), sigma_w (n,)) and where it came from."""
    import numpy as np

    err = log.meta.get("errors") or {}
    try:
        sf = np.broadcast_to(np.asarray(err["accel_noise"], float), (log.n_sensors,))
        sw = np.broadcast_to(np.asarray(err["gyro_noise"], float), (log.n_sensors,))
        if np.all(sf > 0) and np.all(sw > 0):
            return (sf, sw), "log metadata (simulated white noise)"
    except (KeyError, TypeError, ValueError):
        pass
    if sm.accel_std is None or sm.n_stops == 0:
        raise ConfigurationError(f"{_log_name(log)}: the log states no sensor noise and has "
                                 "no dwell data to measure it from")
    sf = np.median(sm.accel_std, axis=0)
    sw = np.median(sm.gyro_std, axis=0)
    if not (np.all(sf > 0) and np.all(sw > 0)):
        raise ConfigurationError("the log's dwell samples have zero spread (a noise-free "
                                 "simulation?): parity detection needs sensor noise")
    return (sf, sw), "measured (median dwell sample std)"


def _log_name(log) -> str:
    return str(log.meta.get("scenario", {}).get("name", "log"))


def _log_earth(log):
    from .earth import Earth

    earth_d = log.meta.get("earth")
    return Earth(earth_d["latitude_rad"], earth_d["gravity_mps2"], earth_d["rate_radps"],
                 name=earth_d.get("name", "log")) if earth_d else Earth.paper()


def _invariant_isolation(log, sm, earth, alarm_t, window_s, false_alarm):
    """Isolate by the Earth invariants with biases calibrated on the stops before the alarm.

    The stops whose dwell ends at least one window before the alarm calibrate the biases
    (joint method); the others are tested, with the calibration's standard deviations added
    in quadrature to the standard errors of their means. Returns (InvariantIsolation or None,
    note).
    """
    import numpy as np

    from .estimation import estimate_biases
    from .estimation.fdi import isolate_by_invariants

    dwell = np.asarray(log.label) == 2
    stops = np.unique(np.asarray(log.stop_index)[dwell])
    t_end = np.array([log.t[dwell & (log.stop_index == k)][-1] for k in stops])
    before = np.flatnonzero(t_end <= alarm_t - window_s)
    after = np.flatnonzero(t_end > alarm_t - window_s)
    if before.size < 2:
        return None, (f"invariant test not run: it needs >= 2 fault-free stops before the alarm "
                      f"for the bias calibration, the log has {before.size}")
    try:
        est = estimate_biases(sm.select(before), earth=earth, method="joint")
    except RrinsError as exc:
        return None, f"invariant test not run: calibration on the stops before the alarm: {exc}"
    test = sm.select(after)
    n = log.n_sensors
    noise = (test.accel_sem, test.gyro_sem)
    if est.covariance is not None:  # the calibration's own error, in quadrature (conservative)
        sd = np.sqrt(np.diag(est.covariance))
        noise = (np.hypot(noise[0], sd[:n]), np.hypot(noise[1], sd[n:]))
    iso = isolate_by_invariants(test, earth=earth, bias=est, noise=noise,
                                false_alarm=false_alarm)
    cands = ", ".join(str(c + 1) for c in iso.candidates) or "none"
    note = (f"invariants (calibrated on stops {', '.join(str(k + 1) for k in before)}; tested "
            f"on stops {', '.join(str(k + 1) for k in after)}): "
            f"{'inconsistent' if iso.detected else 'consistent'}, candidates {cands}")
    return iso, note


def cmd_detect(args) -> int:
    import numpy as np

    from .estimation.fdi import detect_faults
    from .log import ImuLog
    from .units import DPH

    log = ImuLog.load(args.log)
    sm = log.stop_means()
    earth = _log_earth(log)
    noise, noise_src = _log_noise(log, sm)
    rep = detect_faults(log, noise=noise, window_s=args.window_s,
                        false_alarm=args.false_alarm, baseline_s=args.baseline_s)
    g_unit = log.meta.get("scenario", {}).get("errors", {}).get("g_unit_mps2", earth.gravity)
    scale = {"accel": (G_UG * g_unit, "ug"), "gyro": (DPH, "deg/h")}
    rows, inv = [], {}
    for kind in ("accel", "gyro"):
        kr = getattr(rep, kind)
        sensor, how, size, note = kr.isolated, None, None, ""
        if kr.detected:
            if kr.size_by_sensor is not None:
                j = kr.isolated if kr.isolated is not None else int(np.argmax(kr.scores))
                size = float(kr.size_by_sensor[j]) / scale[kind][0]
            if sensor is not None:
                how = "parity"
            else:
                note = (f"detected, not isolable by parity with {log.n_sensors} sensors"
                        if not kr.isolable else "detected, parity ambiguous")
                iso, inv_note = _invariant_isolation(log, sm, earth, kr.first_alarm_time,
                                                     rep.window / rep.rate_hz,
                                                     args.false_alarm)
                note = f"{note}; {inv_note}"
                inv[kind] = None if iso is None else iso.to_dict()
                if iso is not None and iso.sensor is not None:
                    sensor, how = iso.sensor, "invariants"
        rows.append({"kind": kind, "detected": bool(kr.detected),
                     "first_alarm_time_s": kr.first_alarm_time,
                     "isolated_sensor": None if sensor is None else sensor + 1,
                     "isolated_by": how, "size": size, "unit": scale[kind][1],
                     "threshold": float(kr.threshold), "note": note})
    print(f"{args.log}: {rep.layout_name or 'custom'} layout, {rep.method} parity test, "
          f"window {rep.window / rep.rate_hz:g} s, P_fa {rep.false_alarm:g} per window, "
          f"noise {noise_src}")
    print(f"  {'kind':<6} {'detected':<8} {'alarm s':>9} {'sensor':>6} {'by':<10} "
          f"{'size':>11} {'unit':<6} {'threshold':>9}")
    for r in rows:
        t = "-" if r["first_alarm_time_s"] is None else f"{r['first_alarm_time_s']:9.2f}"
        sz = "-" if r["size"] is None else f"{r['size']:+11.5f}"
        sensor = "-" if r["isolated_sensor"] is None else str(r["isolated_sensor"])
        print(f"  {r['kind']:<6} {'yes' if r['detected'] else 'no':<8} {t:>9} {sensor:>6} "
              f"{r['isolated_by'] or '-':<10} {sz:>11} {r['unit']:<6} {r['threshold']:9.3f}")
        if r["note"]:
            print(f"    {r['kind']}: {r['note']}")
    if args.json:
        result = {"log": str(args.log), "noise_source": noise_src,
                  "noise_si": [np.asarray(x).tolist() for x in noise], "rows": rows,
                  "report": rep.to_dict(), "invariants": inv}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2, default=float))
        print(f"wrote {args.json}")
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rrins-mj", formatter_class=HelpFormatter,
        description="Redundant rotating INS on a MuJoCo gimbal: simulate the sensors through a "
                    "schedule of stops, estimate the zero biases, align.",
        epilog="Scenario files are TOML; their schema is in `python -m pydoc "
               "rrins_mj.scenario` and in the README.")
    p.add_argument("--version", action="version", version=f"rrins-mj {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    from .reproduce import register_reproduce

    register_reproduce(sub)

    s = sub.add_parser("simulate", formatter_class=HelpFormatter,
                       help="simulate a scenario through the MuJoCo gimbal; write the log",
                       description="Slew the MuJoCo gimbal through the scenario's stops, apply "
                                   "the sensor errors, write DIR/log.npz (arrays + JSON "
                                   "metadata), DIR/summary.json and DIR/scenario.toml.")
    s.add_argument("scenario", help="scenario TOML file")
    s.add_argument("--out", required=True, metavar="DIR", help="output directory")
    s.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    s.add_argument("--dwell", choices=["closed", "physics"], default=None,
                   help="override the dwell mode (closed-form samples or MuJoCo-stepped)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_simulate)

    r = sub.add_parser("render", formatter_class=HelpFormatter,
                       help="render the gimbal through the schedule (PNG sheet or GIF)",
                       description="Offscreen rendering of the MuJoCo gimbal slewed (physics) "
                                   "through the scenario's stops:\na PNG contact sheet of the "
                                   "settled stops, or an animated GIF of the slews (every\n"
                                   "--stride-th IMU sample, then each settled stop as a still "
                                   "for --hold s; the captions\ngive the simulated time).\n\n"
                                   "On a headless Linux machine with EGL, MUJOCO_GL=egl is "
                                   "used unless MUJOCO_GL is set.")
    r.add_argument("scenario", help="scenario TOML file")
    r.add_argument("--out", required=True, metavar="FILE", help="output .png or .gif")
    r.add_argument("--width", type=int, default=400, help="frame width, pixels")
    r.add_argument("--height", type=int, default=300, help="frame height, pixels")
    r.add_argument("--fps", type=float, default=20.0,
                   help="GIF playback frame rate, frames per second (at most 50)")
    r.add_argument("--stride", type=_stride, default="auto", metavar="K",
                   help="GIF: draw every K-th IMU sample of the slews; auto: imu_rate_hz / "
                        "fps, so the slews play in real time")
    r.add_argument("--hold", type=float, default=1.0, metavar="S",
                   help="GIF: playback time of the still of each settled stop, s (the settling "
                        "and the dwell are condensed into it)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_render)

    e = sub.add_parser("estimate", formatter_class=HelpFormatter,
                       help="estimate the sensor biases from a log",
                       description="Per-stop means of a log -> bias estimates with the chosen "
                                   "method; prints a table (truth when the log has it, estimate, "
                                   "error, error %, 1-sigma bound) and writes JSON.")
    e.add_argument("log", help="log.npz written by `rrins-mj simulate`")
    e.add_argument("--method", default="joint",
                   choices=["paper", "exact", "joint", "encoder", "all"],
                   help="estimator (paper.md §2 / exact / joint ML / encoder-aided)")
    e.add_argument("--json", metavar="FILE", default=None, help="write the results as JSON")
    e.set_defaults(func=cmd_estimate)

    d = sub.add_parser("detect", formatter_class=HelpFormatter,
                       help="detect (and isolate) a sensor fault in a log",
                       description="Parity test (GLR) on the log's dwell samples. Prints, per "
                                   "kind: detected, first alarm time,\nisolated sensor "
                                   "(1-based), estimated size (ug, deg/h), threshold.\n\n"
                                   "The parity offset of the uncompensated biases is removed "
                                   "with the first --baseline-s of\ndwell data (assumed "
                                   "fault-free). When parity cannot isolate (the tetrahedron: "
                                   "4 sensors,\none parity equation), the Earth invariants "
                                   "are tested on the stops from the alarm on, with\nbiases "
                                   "estimated (joint method) on the stops before it.")
    d.add_argument("log", help="log.npz written by `rrins-mj simulate`")
    d.add_argument("--false-alarm", type=float, default=1e-6, metavar="P",
                   help="design false-alarm probability per tested window")
    d.add_argument("--window-s", type=float, default=1.0, metavar="W",
                   help="moving-window length, s")
    d.add_argument("--baseline-s", type=float, default=10.0, metavar="B",
                   help="fault-free dwell data at the start used as the parity reference, s")
    d.add_argument("--json", metavar="FILE", default=None, help="write the results as JSON")
    d.set_defaults(func=cmd_detect)

    from .campaign import register_montecarlo
    from .optimize import register_optimize
    from .regress import register_regress

    register_montecarlo(sub)
    register_regress(sub)
    register_optimize(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ConfigurationError as exc:
        _fail(str(exc), 2)
    except RrinsError as exc:
        _fail(str(exc), 1)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
