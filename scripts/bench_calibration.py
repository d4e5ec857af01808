"""The systematic calibration on the calibration schedules: its bound, its efficiency, its speed.

``bench_calibration(quick)`` returns, per layout and schedule (19-position, 12-position;
tetrahedron, triad, dodecahedron), with white noise of 100 µg and 0.002 °/√h per sample at
100 Hz and 1″ encoders (``sim.calibration.CalibNoise``):

- ``bound``: the RMS over each parameter group of the Cramér-Rao bound, in ppm, arcsec, µg
  and °/h (the base attitude in arcsec), with the slews' gyro increments and from the stops
  alone;
- ``rms_over_bound``: over a seeded Monte Carlo of the stop-mean, increment and encoder noise
  (200 runs, 50 with ``--quick``), the RMS error over the bound per group (1 at the bound;
  the sampling spread of one parameter's ratio is 1/sqrt(2 runs), 5 % for 200);
- ``chi2_per_dof`` (mean) and ``trusted`` (the share of runs the verdict trusts);
- the case ``tetrahedron/19-position full``: the full model (each accelerometer's quadratic
  term, 20 µg/g² class, and lever arm, 10 to 50 mm per axis, and a 1 ms time offset of the
  accelerometers, seen through their increments over each half slew), the same figures;
- ``seconds``: the wall time of the batched fit (all runs at once);
- ``speed`` (targets 4 s and 20 s): a 1000 s, 100 Hz triad log of the gimbal's ``gimbal-19``
  table with longer holds (kinematic, every sample), read from its ``.npz`` and calibrated
  (``calib_data_from_log`` + ``calibrate``, as ``rrins-mj calibrate`` does); and
  ``examples/systematic-calibration.toml`` (tetrahedron, 19 positions) simulated through the
  MuJoCo gimbal and calibrated from the log, end to end in one process.

- ``kf`` (the Kalman-filter calibration without encoders, ``--method kf``): per layout and
  body-axis schedule (tetrahedron, triad; 19-position, 12-position) a seeded Monte Carlo of
  kinematic logs (every sample, white noise of 100 µg and 5.8e-6 rad/s per sample at 100 Hz,
  one set of injected errors, fresh noise per run; 50 runs, 8 with ``--quick``): per
  parameter group the RMS error against the truth (misalignments in the accelerometer frame of
  the filter's convention), the RMS of the error over the filter's own 1-sigma (1 when the
  filter's covariance is right), and the RMS error over the encoder method's Cramér-Rao bound
  for the same schedule and noise (exact encoders; its misalignments are in the gimbal frame,
  so that ratio compares the groups' sizes, not one angle with the same angle); the share of
  runs trusted, the mean passes and the mean seconds per run; ``speed`` gains the same 1000 s
  triad log calibrated by the filter (``triad_1000s_kf_calibrate_s``, target 4 s).

Run: ``python3 scripts/bench_calibration.py [--quick] [--part encoder|kf|speed]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import UnobservableScheduleWarning
from rrins_mj.core.frames import attitude_error, attitude_to_dcm
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import ARCSEC, DPH, G0, PPM, UG
from rrins_mj.estimation.calib import CalibOptions, CalibParams, calibrate
from rrins_mj.motion.calib_schedule import get_calib_schedule
from rrins_mj.sim.calibration import CalibNoise, schedule_data, schedule_log

EARTH = Earth.wgs84(45.0)
BASE = attitude_to_dcm(np.radians(0.3), np.radians(-0.2), np.radians(30.0))
NOISE = CalibNoise(encoder_sigma=1.0 * ARCSEC)


def _truth(n: int, rng: np.random.Generator, full: bool = False) -> CalibParams:
    """Random sensor errors; ``full``: with quadratic terms, lever arms and a time offset."""
    base = (rng.normal(0, 100, n) * PPM, rng.normal(0, 20, (n, 2)) * ARCSEC,
            rng.normal(0, 100, n) * UG, rng.normal(0, 100, n) * PPM,
            rng.normal(0, 20, (n, 2)) * ARCSEC, rng.normal(0, 0.01, n) * DPH)
    if not full:
        return CalibParams(*base, np.zeros(n))
    arm = rng.uniform(10, 50, (n, 3)) * rng.choice([-1.0, 1.0], (n, 3)) * 1e-3
    return CalibParams(*base, rng.normal(0, 20, n) * UG / G0**2, arm, 1e-3)


def _case(layout: str, schedule: str, runs: int, seed: int, full: bool = False) -> dict:
    n = get_layout(layout).n
    rng = np.random.default_rng(seed)
    truth = _truth(n, rng, full)
    sch = get_calib_schedule(schedule)
    opts = CalibOptions(encoder_sigma=NOISE.encoder_sigma, quadratic=full, lever=full)
    out: dict = {"bound": {}}
    for label, slews in (("stops + slews", True), ("stops only", False)):
        one = schedule_data(sch, truth=truth, earth=EARTH, layout=layout, noise=NOISE,
                            base_dcm=BASE, slews=slews)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnobservableScheduleWarning)
            # without slews the lever arms and the time offset are not seen (refused)
            res = calibrate(one, opts if slews else dataclasses.replace(opts, lever=False))
        u = res.layout.edge_units()
        out["bound"][label] = {g: float(np.sqrt(np.mean((res.std[s] / u[s]) ** 2)))
                               for g, s in res.layout.slices.items()}
    data = schedule_data(sch, truth=truth, earth=EARTH, layout=layout, noise=NOISE,
                         base_dcm=BASE, runs=runs, rng=rng)
    t0 = time.perf_counter()
    res = calibrate(data, opts)
    out["seconds"] = time.perf_counter() - t0
    lay = res.layout
    err = np.concatenate([res.x[:, :lay.sensor_size] - truth.vector(lay),
                          attitude_error(res.C_base, BASE)], axis=1)
    out["rms_over_bound"] = {g: float(np.sqrt(np.mean((err[:, s] / res.std[:, s]) ** 2)))
                             for g, s in lay.slices.items()}
    out["chi2_per_dof"] = float(np.mean(res.chi2) / res.dof)
    out["trusted"] = float(np.mean(res.ok))
    return out


def _kf_case(layout: str, schedule: str, runs: int, seed: int) -> dict:
    """The ``kf`` figures of the module docstring for one layout and schedule."""
    from rrins_mj.estimation.calib.kf import calibrate_kf, in_accel_frame
    from rrins_mj.sensors.errors import SensorErrors

    H = get_layout(layout).H
    n = H.shape[0]
    rng = np.random.default_rng(seed)
    truth = _truth(n, rng)
    sch = get_calib_schedule(schedule)
    noise = CalibNoise(gyro_noise=5.8e-6)
    errors = truth.sensor_errors(H, accel_noise=np.full(n, noise.accel_noise),
                                 gyro_noise=np.full(n, noise.gyro_noise))
    assert isinstance(errors, SensorErrors)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnobservableScheduleWarning)
        crlb = calibrate(schedule_data(sch, truth=truth, earth=EARTH, layout=layout,
                                       noise=noise, base_dcm=BASE), CalibOptions())
    errs, zs, ok, passes, secs = [], [], [], [], []
    res = None
    for r in range(runs):
        log = schedule_log(sch, errors=errors, earth=EARTH, layout=layout, base_dcm=BASE,
                           rng=np.random.default_rng([seed, r]))
        t0 = time.perf_counter()
        res = calibrate_kf(log.t, log.dtheta, log.dvel, H, earth=EARTH)
        secs.append(time.perf_counter() - t0)
        ref = in_accel_frame(truth, H).vector(res.layout)
        e = res.x - ref
        errs.append(e)
        zs.append(np.where(res.std > 0, e / np.where(res.std > 0, res.std, 1.0), np.nan))
        ok.append(bool(res.ok))
        passes.append(res.iterations)
    assert res is not None
    E, Z = np.array(errs), np.array(zs)
    u = res.layout.edge_units()
    out: dict = {"runs": runs, "rms_error": {}, "rms_over_filter_sigma": {},
                 "rms_over_encoder_bound": {}, "filter_sigma": {}}
    for g, sl in res.layout.slices.items():
        free = res.std[sl] > 0
        e = E[:, sl][:, free] / u[sl][free]
        rms = float(np.sqrt(np.mean(e**2)))
        out["rms_error"][g] = rms
        out["filter_sigma"][g] = float(np.sqrt(np.mean((res.std[sl][free] / u[sl][free]) ** 2)))
        out["rms_over_filter_sigma"][g] = float(np.sqrt(np.nanmean(Z[:, sl][:, free] ** 2)))
        cs = crlb.layout.slices[g]
        out["rms_over_encoder_bound"][g] = rms / float(np.sqrt(np.mean(
            (crlb.std[cs] / u[sl]) ** 2)))
    out["trusted"] = float(np.mean(ok))
    out["mean_passes"] = float(np.mean(passes))
    out["seconds_per_run"] = float(np.mean(secs))
    return out


def bench_kf(quick: bool = False) -> dict:
    """The ``kf`` part of the module docstring, by ``"layout/schedule"``."""
    runs = 8 if quick else 50
    cases = [("tetrahedron", "19-position"), ("triad", "19-position"),
             ("tetrahedron", "12-position"), ("triad", "12-position")]
    return {f"{lay}/{sch}": _kf_case(lay, sch, runs, seed=2027) for lay, sch in cases}


def bench_speed() -> dict:
    """The end-to-end times of the module docstring's ``speed``, s."""
    import tempfile
    from pathlib import Path

    from rrins_mj.estimation.calib.kf import calibrate_kf
    from rrins_mj.estimation.calib.log_data import calib_data_from_log
    from rrins_mj.estimation.calib.report import model_options
    from rrins_mj.io.log import ImuLog
    from rrins_mj.io.resources import examples_dir
    from rrins_mj.io.scenario import load_scenario
    from rrins_mj.sensors.errors import SensorErrors
    from rrins_mj.sim.simulate import simulate

    base = get_calib_schedule("gimbal-19")
    rest = sum(st.rotate_s for st in base.steps)
    hold = (1000.0 - rest) / (len(base.steps) + 1)
    sch = dataclasses.replace(base, final_hold_s=hold, steps=tuple(
        dataclasses.replace(st, hold_s=hold) for st in base.steps))
    rng = np.random.default_rng(7)
    n = 3
    errors = SensorErrors(accel_bias=rng.normal(0, 100, n) * UG,
                          gyro_bias=rng.normal(0, 0.01, n) * DPH,
                          accel_scale=rng.normal(0, 100, n) * PPM,
                          gyro_scale=rng.normal(0, 100, n) * PPM,
                          accel_misalignment=rng.normal(0, 20, (n, 3)) * ARCSEC,
                          gyro_misalignment=rng.normal(0, 20, (n, 3)) * ARCSEC,
                          accel_noise=np.full(n, 100 * UG), gyro_noise=np.full(n, 0.002 * DPH))
    log = schedule_log(sch, errors=errors, earth=EARTH, layout="triad", rng=rng)
    out: dict = {"triad_log_s": float(log.t[-1] - log.t[0]), "triad_samples": int(log.t.size)}
    opts = model_options("scale-misalignment")
    with tempfile.TemporaryDirectory() as tmp:
        path = log.save(Path(tmp) / "log.npz")
        t0 = time.perf_counter()
        res = calibrate(calib_data_from_log(ImuLog.load(path), EARTH), opts)
        out["triad_1000s_calibrate_s"] = time.perf_counter() - t0
        out["triad_trusted"] = bool(np.all(res.ok))
        t0 = time.perf_counter()
        kl = ImuLog.load(path)
        kres = calibrate_kf(kl.t, kl.dtheta, kl.dvel, np.asarray(kl.axes), earth=EARTH)
        out["triad_1000s_kf_calibrate_s"] = time.perf_counter() - t0
        out["triad_kf_trusted"] = bool(kres.ok)
    sc = load_scenario(examples_dir() / "systematic-calibration.toml")
    t0 = time.perf_counter()
    mlog = simulate(sc)
    t1 = time.perf_counter()
    res = calibrate(calib_data_from_log(mlog, sc.earth), opts)
    t2 = time.perf_counter()
    out.update({"mujoco_19_position_simulate_s": t1 - t0, "mujoco_19_position_calibrate_s": t2 - t1,
                "mujoco_19_position_total_s": t2 - t0, "mujoco_trusted": bool(np.all(res.ok)),
                "targets_s": {"triad_1000s_calibrate_s": 4.0, "triad_1000s_kf_calibrate_s": 4.0,
                              "mujoco_19_position_total_s": 20.0}})
    return out


def bench_calibration(quick: bool = False, parts: tuple[str, ...] = ("encoder", "kf", "speed")
                      ) -> dict:
    """The figures of the module docstring, by ``"layout/schedule"``, ``kf`` and ``speed``."""
    runs = 50 if quick else 200
    cases = [("tetrahedron", "19-position"), ("triad", "19-position"),
             ("tetrahedron", "12-position")]
    if not quick:
        cases += [("dodecahedron", "19-position"), ("triad", "12-position")]
    out: dict = {}
    if "encoder" in parts:
        out.update({f"{lay}/{sch}": _case(lay, sch, runs, seed=2026) for lay, sch in cases})
        out["tetrahedron/19-position full"] = _case("tetrahedron", "19-position", runs,
                                                    seed=2026, full=True)
    if "kf" in parts:
        out["kf"] = bench_kf(quick)
    if "speed" in parts:
        out["speed"] = bench_speed()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs and cases")
    ap.add_argument("--part", choices=("encoder", "kf", "speed"), action="append",
                    help="only these parts (repeatable; default all)")
    args = ap.parse_args()
    parts = tuple(args.part) if args.part else ("encoder", "kf", "speed")
    print(json.dumps(bench_calibration(args.quick, parts), indent=1))


if __name__ == "__main__":
    main()
