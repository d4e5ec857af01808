"""The ``rrins-mj`` command line.

Every sub-command has ``--help``. A user error (bad scenario file, unreadable log, bad
option) prints one line ``rrins-mj: error: ...`` naming what is wrong and exits with status 2;
never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import textwrap
import warnings
from pathlib import Path

from .exceptions import (
    ConfigurationError,
    InconsistentEstimateWarning,
    RrinsError,
    SettlingError,
)
from .fileio import output_dir, output_file, write_text_atomic
from .helpformat import ArgumentParser, HelpFormatter
from .resources import package_version
from .units import DPH

G_UG = 1e-6  # micro-g, times the g unit




def _fail(message: str, status: int = 2):
    print(f"rrins-mj: error: {message}", file=sys.stderr)
    raise SystemExit(status)


# ---------------------------------------------------------------------- simulate
def cmd_simulate(args) -> int:
    from .scenario import load_scenario
    from .simulate import simulate, simulate_stop_means

    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario = scenario.replace(seed=args.seed)
    if args.dwell is not None:
        scenario = scenario.replace(dwell_mode=args.dwell)
    out = output_dir(args.out)
    if args.means_only:
        sm = simulate_stop_means(scenario, progress=not args.quiet)
        d = sm.to_dict()
        d["meta"].update({"earth": scenario.earth.to_dict(), "scenario": scenario.to_dict(),
                          "g_unit_mps2": scenario.earth.gravity})
        path = write_text_atomic(out / "stop_means.json", json.dumps(d, indent=1))
        scenario.save_toml(out / "scenario.toml")
        print(f"{scenario.name}: {int(sm.count.sum())} dwell samples at "
              f"{scenario.imu_rate_hz:g} Hz reduced to the means of {sm.n_stops} stops "
              "(streamed: no log kept)")
        _print_stops(sm.meta["slew_time_s"], sm.meta["settle_time_s"], sm.duration,
                     sm.count, sm.dcm_true)
        print(f"wrote {path}, {out / 'scenario.toml'}; estimate with "
              f"`rrins-mj estimate {path}`")
        return 0
    log = simulate(scenario, progress=not args.quiet)
    log_path = log.save(out / "log.npz")
    summary = log.summary()
    summary["scenario"] = scenario.to_dict()
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False))
    scenario.save_toml(out / "scenario.toml")
    sm = log.stop_means()
    print(f"{scenario.name}: {summary['samples']} samples at {summary['rate_hz']:g} Hz, "
          f"{summary['duration_s']:.2f} s, {log.n_sensors} gyros + {log.n_sensors} accels")
    _print_stops(log.slew_time_s, log.settle_time_s, sm.duration, sm.count, sm.dcm_true)
    print(f"wrote {log_path}, {out / 'summary.json'}, {out / 'scenario.toml'}")
    return 0


def _print_stops(slew_s, settle_s, dwell_s, count, dcm_true) -> None:
    """The per-stop table of ``simulate``: attitude reached, slew, settle, dwell, samples."""
    import numpy as np

    from .frames import dcm_to_attitude

    r, p, h = (np.round(np.degrees(x), 3) + 0.0 for x in dcm_to_attitude(dcm_true))
    h = np.where(h >= 360.0, h - 360.0, h)
    print(f"  {'stop':>4} {'roll °':>9} {'pitch °':>9} {'heading °':>9} {'slew s':>7} "
          f"{'settle s':>8} {'dwell s':>9} {'samples':>9}")
    for k in range(len(count)):
        print(f"  {k + 1:>4} {r[k]:9.3f} {p[k]:9.3f} {h[k]:9.3f} {slew_s[k]:7.3f} "
              f"{settle_s[k]:8.3f} {dwell_s[k]:9.2f} {int(count[k]):>9}")


# ---------------------------------------------------------------------- render
def cmd_render(args) -> int:
    from ._gl import prefer_egl_if_headless

    prefer_egl_if_headless()  # before the first mujoco import
    from .render import render_schedule
    from .scenario import load_scenario
    from .simulate import make_platform

    output_file(args.out, option="--out")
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


#: How the JSON unit names print in tables.
UNIT_LABELS = {"ug": "µg", "deg/h": "°/h"}


def _print_rows(rows, title):
    from .textfmt import sig

    print(title)
    print(f"  {'sensor':<7} {'unit':<6} {'truth':>11} {'estimate':>11} {'error':>10} "
          f"{'error %':>9} {'1-sigma':>9}")
    for r in rows:
        print(f"  {r['sensor']:<7} {UNIT_LABELS.get(r['unit'], r['unit']):<6} "
              f"{sig(r['truth'], 6):>11} "
              f"{sig(r['estimate'], 6):>11} {sig(r['error'], 3, signed=True):>10} "
              f"{sig(r['error_pct'], 3, signed=True):>9} {sig(r['sigma'], 3):>9}")


def cmd_estimate(args) -> int:
    import numpy as np

    from .estimation import METHODS, estimate_biases

    if args.json is not None:
        output_file(args.json, option="--json")
    sm, earth, g_unit = _stop_means_of(args)
    methods = list(METHODS) if args.method == "all" else [args.method]
    truth_a = truth_g = None
    if "accel_bias_true" in sm.meta:
        truth_a = np.asarray(sm.meta["accel_bias_true"]).mean(axis=0)
        truth_g = np.asarray(sm.meta["gyro_bias_true"]).mean(axis=0)
    result = {"log": str(args.log), "earth": earth.to_dict(), "methods": {},
              "dropped_samples_per_stop": np.asarray(sm.meta["dropped_samples"]).tolist()}
    if np.any(sm.meta["dropped_samples"]):
        print(f"note: {int(np.sum(sm.meta['dropped_samples']))} non-finite dwell samples "
              "(dropouts) were left out of the stop means, per stop: "
              + ", ".join(str(int(d)) for d in sm.meta["dropped_samples"]))
    untrusted = []
    for m in methods:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                est = estimate_biases(sm, earth=earth, method=m,
                                      gyro_bias_bound=None if args.gyro_bias_bound is None
                                      else args.gyro_bias_bound * DPH)
            except RrinsError as exc:
                if len(methods) == 1:
                    raise
                print(f"method {m}: no estimate")
                _print_wrapped(f"refused: {_one_line(exc)}", "  ")
                result["methods"][m] = {"error": _one_line(exc)}
                untrusted.append(m)
                continue
        rows = _estimate_table(est, truth_accel=truth_a, truth_gyro=truth_g, g_unit=g_unit)
        _print_rows(rows, f"method {m}  (accelerometers in µg, 1 g = {g_unit:g} m/s²; "
                          "gyros in °/h)")
        _print_wrapped(f"noise of the stop means: {est.noise_source}", "  ")
        for w in caught:
            if not issubclass(w.category, InconsistentEstimateWarning):
                _print_wrapped(f"warning: {_one_line(w.message)}", "  ")
        _print_wrapped(f"verdict: {est.consistency.summary()}", "  ")
        if not est.trusted:
            untrusted.append(m)
        result["methods"][m] = {"rows": rows, "estimate": est.to_dict()}
    result["untrusted_methods"] = untrusted
    if args.json:
        write_text_atomic(args.json, _json_text(result))
        print(f"wrote {args.json}")
    if untrusted:
        print(f"rrins-mj: the estimate of {', '.join(untrusted)} is not to be trusted (see the "
              "verdict above): exit status 1", file=sys.stderr)
        return 1
    return 0


def _stop_means_of(args):
    """(StopMeans, Earth, what 1 g means) of the log or stop-means file ``args.log``."""
    from .log import ImuLog
    from .stopmeans import StopMeans

    path = Path(args.log)
    if path.suffix == ".json":
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigurationError(f"{path}: no such file") from None
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ConfigurationError(f"{path} is not a readable JSON stop-means file "
                                     f"({_one_line(exc)})") from None
        try:
            sm = StopMeans.from_dict(d)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{path}: {exc}") from None
        earth = earth_from_args(args)
        if earth is None and sm.meta.get("earth") is not None:
            from .earth import Earth

            earth = Earth.from_dict(sm.meta["earth"])
        if earth is None:
            raise ConfigurationError(f"{path} states no Earth model; give the site with --lat "
                                     "DEG [--height M] (WGS-84) or --earth paper")
        return sm, earth, float(sm.meta.get("g_unit_mps2", earth.gravity))
    log = ImuLog.load(path)
    sm = log.stop_means()
    earth = earth_for_log(args, log)
    g_unit = log.meta.get("scenario", {}).get("errors", {}).get("g_unit_mps2", earth.gravity)
    return sm, earth, g_unit


def _print_wrapped(text: str, indent: str = "", width: int = 98) -> None:
    print(textwrap.fill(" ".join(str(text).split()), width, initial_indent=indent,
                        subsequent_indent=indent + "  "))


def _json_text(obj) -> str:
    """JSON of a result: numpy values as numbers, non-finite numbers as null."""
    import math

    import numpy as np

    def clean(x):
        if isinstance(x, dict):
            return {str(k): clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, np.ndarray):
            return clean(x.tolist())
        if isinstance(x, (np.floating, float)):
            return float(x) if math.isfinite(x) else None
        if isinstance(x, np.integer):
            return int(x)
        if isinstance(x, np.bool_):
            return bool(x)
        return x

    return json.dumps(clean(obj), indent=2, allow_nan=False)


# ---------------------------------------------------------------------- detect
def _log_name(log) -> str:
    return str(log.meta.get("scenario", {}).get("name", "log"))


def add_earth_options(parser) -> None:
    """``--earth``, ``--lat``, ``--height``: the site, for logs that do not carry one (or to
    override the log's, a deliberate mismatch study)."""
    g = parser.add_argument_group(
        "site (Earth model)", "The invariant equations need the true gravity and latitude of "
        "the site. A simulated log carries its Earth model; a recorded one needs these.")
    g.add_argument("--earth", choices=("paper", "wgs84"), default=None,
                   help="named Earth: 'paper' (g = 9.8 m/s², L = 40°, 15.041 °/h) or "
                        "'wgs84' (normal gravity at --lat, --height)")
    g.add_argument("--lat", type=float, default=None, metavar="DEG",
                   help="geodetic latitude, deg (WGS-84 gravity unless --earth paper)")
    g.add_argument("--height", type=float, default=None, metavar="M",
                   help="height above the WGS-84 ellipsoid, m (with --lat; default 0)")


def earth_from_args(args):
    """The Earth the options ask for, or None when none is given."""
    from .earth import Earth

    name, lat, h = getattr(args, "earth", None), getattr(args, "lat", None), \
        getattr(args, "height", None)
    if name is None and lat is None:
        if h is not None:
            raise ConfigurationError("--height needs --lat (the latitude of the site, deg)")
        return None
    if name == "paper":
        if h is not None:
            raise ConfigurationError("--height applies to WGS-84 gravity, not to --earth paper")
        base = Earth.paper()
        if lat is None:
            return base
        if not -90.0 <= lat <= 90.0:
            raise ConfigurationError(f"--lat {lat:g} is outside [-90, 90] degrees")
        return Earth(math.radians(lat), base.gravity, base.rate, name="paper-modified")
    if lat is None:
        raise ConfigurationError("--earth wgs84 needs --lat DEG (and optionally --height M)")
    if not (-90.0 <= lat <= 90.0):
        raise ConfigurationError(f"--lat {lat:g} is outside [-90, 90] degrees")
    if h is not None and not (-1e4 <= h <= 1e5):
        raise ConfigurationError(f"--height {h:g} m is outside [-10000, 100000] m")
    return Earth.wgs84(lat, 0.0 if h is None else h)


def earth_for_log(args, log):
    """The site of a log: the options if given, else the log's own Earth model, else an
    error that says what to give (never a silent default)."""
    earth = earth_from_args(args)
    if earth is not None:
        return earth
    earth = log.earth
    if earth is None:
        raise ConfigurationError(
            f"{args.log} states no Earth model (site gravity and latitude); give the site "
            "with --lat DEG [--height M] (WGS-84) or --earth paper")
    return earth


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

    if args.json is not None:
        output_file(args.json, option="--json")
    if not (math.isfinite(args.window_s) and args.window_s > 0):
        raise ConfigurationError(f"--window-s {args.window_s!r} must be a positive number of s")
    if not (math.isfinite(args.baseline_s) and args.baseline_s >= 0):
        raise ConfigurationError(f"--baseline-s {args.baseline_s!r} must be a number of s >= 0")
    if not (0 < args.false_alarm < 1):
        raise ConfigurationError(f"--false-alarm {args.false_alarm!r} must be a probability "
                                 "in (0, 1)")
    log = ImuLog.load(args.log)
    sm = log.stop_means()
    earth = earth_for_log(args, log)
    noise, noise_src = log.white_noise()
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
                     "threshold": float(kr.threshold), "note": note,
                     "dropouts": int(kr.dropouts)})
    from .textfmt import sig

    print(f"{args.log}: {rep.layout_name or 'custom'} layout, {rep.method} parity test,\n"
          f"  window {rep.window / rep.rate_hz:g} s, P_fa {rep.false_alarm:g} per window, "
          f"noise {noise_src}")
    print(f"  {'kind':<6} {'detected':<8} {'alarm s':>9} {'sensor':>6} {'by':<10} "
          f"{'size':>11} {'unit':<6} {'threshold':>9}")
    for r in rows:
        t = "-" if r["first_alarm_time_s"] is None else f"{r['first_alarm_time_s']:9.2f}"
        sz = sig(r["size"], 3, signed=True)
        sensor = "-" if r["isolated_sensor"] is None else str(r["isolated_sensor"])
        print(f"  {r['kind']:<6} {'yes' if r['detected'] else 'no':<8} {t:>9} {sensor:>6} "
              f"{r['isolated_by'] or '-':<10} {sz:>11} {UNIT_LABELS.get(r['unit'], r['unit']):<6} "
              f"{r['threshold']:9.3f}")
        if r["note"]:
            print(textwrap.fill(f"{r['kind']}: {r['note']}", 98, initial_indent="    ",
                                subsequent_indent="      "))
        if r["dropouts"]:
            print(f"    {r['kind']}: {r['dropouts']} non-finite samples (dropouts, NaN or inf) "
                  "were not tested, nor any window holding one; the rest was")
    if args.json:
        result = {"log": str(args.log), "noise_source": noise_src,
                  "noise_si": [np.asarray(x).tolist() for x in noise], "rows": rows,
                  "report": rep.to_dict(), "invariants": inv}
        write_text_atomic(args.json, _json_text(result))
        print(f"wrote {args.json}")
    return 0


# ---------------------------------------------------------------------- examples
def _example_summary(path: Path) -> str:
    """The first sentence of an example's leading comment block."""
    text = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        body = line.lstrip("#").strip()
        if not body:
            break
        text.append(body)
    summary = " ".join(text)
    end = re.search(r"(?<!Tab)(?<!Fig)(?<!e\.g)(?<!i\.e)\.\s", summary)
    return summary if end is None else summary[:end.start() + 1]


def cmd_examples(args) -> int:
    import shutil
    import textwrap

    from .resources import examples_dir

    src = examples_dir()
    files = sorted(src.glob("*.toml"))
    if not files:
        raise ConfigurationError(f"no example scenarios in {src}: reinstall rrins-mj")
    if args.copy is None:
        width = max(len(f.name) for f in files)
        print(f"example scenarios in {src}:")
        for f in files:
            lines = textwrap.wrap(_example_summary(f), 98 - width - 4) or [""]
            print(f"  {f.name:<{width}}  {lines[0]}")
            for extra in lines[1:]:
                print(f"  {'':<{width}}  {extra}")
        print("copy them with `rrins-mj examples --copy DIR`, then run one with\n"
              "`rrins-mj simulate DIR/paper-group-3.toml --out out`")
        return 0
    dest = Path(args.copy)
    if dest.exists() and not dest.is_dir():
        raise ConfigurationError(f"--copy {dest}: exists and is not a directory")
    clash = [f.name for f in files if (dest / f.name).exists()]
    if clash and not args.force:
        raise ConfigurationError(f"--copy {dest}: {', '.join(clash)} already there; "
                                 "pass --force to overwrite them or choose another directory")
    try:
        dest.mkdir(parents=True, exist_ok=True)
        for f in files:
            shutil.copyfile(f, dest / f.name)
    except OSError as exc:
        raise ConfigurationError(f"--copy {dest}: {exc.strerror or exc}") from None
    print(f"copied {len(files)} example scenarios to {dest}")
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="rrins-mj", formatter_class=HelpFormatter,
        description="Redundant rotating INS on a MuJoCo gimbal: simulate the sensors through a "
                    "schedule of stops, estimate the zero biases, align.",
        epilog="Scenario files are TOML; their schema is in `python -m pydoc "
               "rrins_mj.scenario` and in the README.")
    p.add_argument("--version", action="version", version=f"rrins-mj {package_version()}")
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
    s.add_argument("--means-only", action="store_true",
                   help="stream the dwells and keep only each stop's means (DIR/stop_means.json, "
                        "bounded memory for any dwell length) instead of the full log")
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
                                   "error, error %, 1-sigma bound), where the noise of the means "
                                   "came from, and a verdict per method (converged; chi-square "
                                   "of the residuals against its degrees of freedom), and writes "
                                   "JSON.\n\nExit status: 0 every estimate consistent, 1 an "
                                   "estimate is not to be trusted (its verdict says why), 2 a "
                                   "user error (bad log, bad option, unobservable schedule).")
    e.add_argument("log", help="log.npz written by `rrins-mj simulate`, or the stop_means.json "
                              "of `rrins-mj simulate --means-only`")
    e.add_argument("--method", default="joint",
                   choices=["paper", "exact", "joint", "encoder", "all"],
                   help="estimator (docs/method.md §2 / exact / joint ML / encoder-aided)")
    e.add_argument("--json", metavar="FILE", default=None, help="write the results as JSON")
    e.add_argument("--gyro-bias-bound", type=float, default=None, metavar="DPH",
                   help="largest gyro bias the sensors can have, deg/h (data sheet): with "
                        "biases near the Earth rate, solutions beyond it are not taken as "
                        "ambiguities")
    add_earth_options(e)
    e.set_defaults(func=cmd_estimate)

    from .estimation.fdi import DEFAULT_BASELINE_S, DEFAULT_FALSE_ALARM, DEFAULT_WINDOW_S

    d = sub.add_parser("detect", formatter_class=HelpFormatter,
                       help="detect (and isolate) a sensor fault in a log",
                       description="Parity test (GLR) on the log's dwell samples. Prints, per "
                                   "kind: detected, first alarm time,\nisolated sensor "
                                   "(1-based), estimated size (µg, °/h), threshold.\n\n"
                                   "The parity offset of the uncompensated biases is removed "
                                   "with the first --baseline-s of\ndwell data (assumed "
                                   "fault-free). When parity cannot isolate (the tetrahedron: "
                                   "4 sensors,\none parity equation), the Earth invariants "
                                   "are tested on the stops from the alarm on, with\nbiases "
                                   "estimated (joint method) on the stops before it.")
    d.add_argument("log", help="log.npz written by `rrins-mj simulate`")
    d.add_argument("--false-alarm", type=float, default=DEFAULT_FALSE_ALARM, metavar="P",
                   help="design false-alarm probability per tested window")
    d.add_argument("--window-s", type=float, default=DEFAULT_WINDOW_S, metavar="W",
                   help="moving-window length, s")
    d.add_argument("--baseline-s", type=float, default=DEFAULT_BASELINE_S, metavar="B",
                   help="fault-free dwell data at the start used as the parity reference, s")
    d.add_argument("--json", metavar="FILE", default=None, help="write the results as JSON")
    add_earth_options(d)
    d.set_defaults(func=cmd_detect)

    x = sub.add_parser("examples", formatter_class=HelpFormatter,
                       help="list the example scenarios shipped with the package, or copy them",
                       description="The example scenario files (TOML, every field commented) "
                                   "that come with the package: the paper's groups, a six-stop "
                                   "schedule, worse sensors, the dodecahedron, a sensor fault.")
    x.add_argument("--copy", metavar="DIR", default=None,
                   help="copy every example into DIR (created if needed)")
    x.add_argument("--force", action="store_true",
                   help="with --copy: overwrite files of the same name")
    x.set_defaults(func=cmd_examples)

    from .campaign import register_montecarlo
    from .optimize import register_optimize
    from .regress import register_regress

    register_montecarlo(sub)
    register_regress(sub)
    register_optimize(sub)
    return p


def main(argv=None) -> int:
    """Run the command line; returns the exit status.

    0 success; 1 the run completed but its result is not to be trusted, or an internal
    error; 2 a user error (one line on stderr naming the problem and what is allowed);
    130 interrupted. Set ``RRINS_MJ_DEBUG=1`` to see the traceback of an internal error.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ConfigurationError, SettlingError) as exc:   # settling: the scenario's limits
        _fail(_one_line(exc), 2)
    except RrinsError as exc:
        _fail(_one_line(exc), 1)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except BrokenPipeError:          # `rrins-mj ... | head`: the reader went away
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except OSError:
            pass
        return 0
    except MemoryError:
        _fail("not enough memory for this run: shorten the dwells, lower the IMU rate or "
              "the number of runs", 2)
    except OSError as exc:           # the file system said no (permissions, full disk, ...)
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        _fail(f"{exc.strerror or exc}{where}", 2)
    except Exception as exc:         # noqa: BLE001 - a bug: say so in one line
        if os.environ.get("RRINS_MJ_DEBUG"):
            raise
        _fail(f"internal error ({type(exc).__name__}: {_one_line(exc)}); this is a bug in "
              "rrins-mj: rerun with RRINS_MJ_DEBUG=1 for the traceback and report it", 1)
    return 0


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
