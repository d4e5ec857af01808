"""The Kalman-filter calibration (calib.kf) on kinematic 19-position logs without encoders:
estimates within 4 sigma of the injected errors and trusted (triad, tetrahedron); a model
that lacks the scale factors present is not trusted; the holds found in the data are holds;
bit-identical reruns; the CLI's JSON; the encoder method's refusal of such a log."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rrins_mj.cli import main
from rrins_mj.core.earth import Earth
from rrins_mj.core.frames import attitude_to_dcm
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import ARCSEC, DPH, PPM, UG
from rrins_mj.estimation.calib.kf import calibrate_kf, in_accel_frame
from rrins_mj.estimation.calib.kf_model import detect_holds, frame_constraints
from rrins_mj.estimation.calib.model import CalibParams
from rrins_mj.estimation.calib.report import kalman_model_options, sensor_calibration
from rrins_mj.io.calibration_file import read_calibration
from rrins_mj.io.imu_files import write_imu_csv
from rrins_mj.io.log import DWELL
from rrins_mj.motion.calib_schedule import get_calib_schedule
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sim.calibration import schedule_log

EARTH = Earth.wgs84(45.0)
BASE = attitude_to_dcm(np.radians(0.4), np.radians(-0.3), np.radians(40.0))


def _errors(n: int, rng: np.random.Generator, scale: bool = True) -> SensorErrors:
    k = 1.0 if scale else 0.0
    return SensorErrors(accel_bias=rng.normal(0, 100, n) * UG,
                        gyro_bias=rng.normal(0, 0.01, n) * DPH,
                        accel_scale=k * rng.normal(0, 100, n) * PPM,
                        gyro_scale=k * rng.normal(0, 100, n) * PPM,
                        accel_misalignment=k * rng.normal(0, 20, (n, 3)) * ARCSEC,
                        gyro_misalignment=k * rng.normal(0, 20, (n, 3)) * ARCSEC,
                        accel_noise=np.full(n, 100 * UG), gyro_noise=np.full(n, 5.8e-6))


def _log(layout: str, seed: int, scale: bool = True, schedule: str = "19-position"):
    rng = np.random.default_rng(seed)
    errors = _errors(get_layout(layout).n, rng, scale)
    return schedule_log(get_calib_schedule(schedule), errors=errors, earth=EARTH,
                        layout=layout, base_dcm=BASE, rng=rng), errors


@pytest.fixture(scope="module")
def tetra():
    log, errors = _log("tetrahedron", 11)
    H = np.asarray(log.axes)
    return log, errors, calibrate_kf(log.t, log.dtheta, log.dvel, H, earth=EARTH)


@pytest.mark.parametrize("layout", ["triad", "tetrahedron"])
def test_estimates_within_4_sigma_of_truth_and_trusted(layout, tetra):
    if layout == "tetrahedron":
        log, errors, res = tetra
    else:
        log, errors = _log(layout, 5)
        res = calibrate_kf(log.t, log.dtheta, log.dvel, np.asarray(log.axes), earth=EARTH)
    H = np.asarray(log.axes)
    truth = in_accel_frame(CalibParams.from_sensor_errors(errors, H), H).vector(res.layout)
    sd = res.std
    free = sd > 0
    z = (res.x[free] - truth[free]) / sd[free]
    assert bool(res.ok), res.reason()
    assert np.max(np.abs(z)) < 4.0
    assert 0.5 < np.sqrt(np.mean(z**2)) < 1.6          # the filter's sigma is the spread
    assert res.iterations >= 2 and res.last_change < 0.02
    assert res.holds == 19 and not res.unseen
    # the frame convention holds exactly
    m = res.x[res.layout.slices["accel misalignment"]]
    assert np.allclose(frame_constraints(H) @ m, 0.0, atol=1e-12)


def test_the_wrong_model_is_not_trusted():
    log, _ = _log("triad", 6, scale=True)
    res = calibrate_kf(log.t, log.dtheta, log.dvel, np.asarray(log.axes), earth=EARTH,
                       options=kalman_model_options("bias"))
    assert not bool(res.ok)
    assert res.p_value < 1e-6 and "far larger" in res.reason()


def test_holds_found_are_holds(tetra):
    log = tetra[0]
    w = log.gyro @ np.linalg.pinv(np.asarray(log.axes)).T
    still = detect_holds(log.t, w, EARTH, window_s=0.2, margin_s=0.5, min_hold_s=5.0,
                         allowance=3 * DPH)
    assert np.all(log.label[still] == DWELL)               # no turn taken for a hold
    assert np.mean(still[log.label == DWELL]) > 0.9         # and most of the holds found


def test_same_seed_bit_identical(tetra):
    log, _, res = tetra
    log2, _ = _log("tetrahedron", 11)
    assert np.array_equal(log.dtheta, log2.dtheta)
    res2 = calibrate_kf(log2.t, log2.dtheta, log2.dvel, np.asarray(log2.axes), earth=EARTH)
    assert np.array_equal(res.x, res2.x) and np.array_equal(res.covariance, res2.covariance)
    cal = sensor_calibration(res, np.asarray(log.axes))
    assert cal.gyro_axes.shape == (4, 3)


def test_cli_kf_json_and_encoder_refusal(tetra, tmp_path, capsys):
    log = tetra[0]
    path = log.save(tmp_path / "log.npz")
    js, toml = tmp_path / "cal.json", tmp_path / "cal.toml"
    assert main(["calibrate", str(path), "--method", "kf", "--json", str(js),
                 "--out", str(toml)]) == 0
    out = capsys.readouterr().out
    assert "trusted" in out and "accelerometer frame" in out
    doc = json.loads(js.read_text())
    assert doc["method"] == "kf" and doc["trusted"] is True and doc["holds"] == 19
    assert {"chi2", "dof", "p_value", "p_lower", "converged", "reason"} <= set(doc["verdict"])
    assert set(doc["kf"]) == {"last_change_sigma", "weak", "unseen"}
    assert len(doc["gyro"]) == 4 and "scale_ppm_std" in doc["accel"][0]
    assert max(abs(v) for v in doc["truth_z"].values()) < 4.0
    assert read_calibration(toml).meta["method"] == "kf"
    # a recorded CSV log (no stop, label or encoder columns needed) gives the same estimate
    bare = dataclasses.replace(log, label=np.full_like(log.label, DWELL),
                               stop_index=np.zeros_like(log.stop_index),
                               slew_time_s=np.zeros(1), settle_time_s=np.zeros(1))
    csv = write_imu_csv(bare, tmp_path / "log.csv")
    js2 = tmp_path / "cal2.json"
    assert main(["calibrate", str(csv), "--method", "kf", "--json", str(js2)]) == 0
    doc2 = json.loads(js2.read_text())
    assert np.allclose([r["scale_ppm"] for r in doc2["gyro"]],
                       [r["scale_ppm"] for r in doc["gyro"]], atol=1e-6)
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--method kf" in err[0]


def test_mujoco_example_without_encoders(tmp_path):
    """The MuJoCo gimbal's log (its settling after each slew, the accelerometers' lever arms)
    calibrated without its encoders: trusted, every parameter within 4 sigma."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "systematic-calibration.toml"
    assert main(["simulate", str(example), "--out", str(tmp_path), "--quiet"]) == 0
    from rrins_mj.io.log import ImuLog

    log = ImuLog.load(tmp_path / "log.npz")
    H = np.asarray(log.axes)
    res = calibrate_kf(log.t, log.dtheta, log.dvel, H, earth=Earth.from_dict(log.meta["earth"]),
                       sites_b=np.asarray(log.meta["sites_m"]))
    truth = in_accel_frame(CalibParams.from_sensor_errors(
        SensorErrors.from_dict(log.meta["errors"]), H), H).vector(res.layout)
    free = res.std > 0
    assert bool(res.ok), res.reason()
    assert np.max(np.abs((res.x - truth)[free] / res.std[free])) < 4.0


def test_too_few_turns_leave_parameters_unseen():
    """Two turns about x cannot show every scale factor: named unseen, not trusted."""
    from rrins_mj.motion.calib_schedule import CalibSchedule, CalibStep

    sch = CalibSchedule("two-turns", (CalibStep(0, 90.0, 30.0, 9.0), CalibStep(0, 90.0, 20.0,
                                                                              9.0)), 20.0)
    rng = np.random.default_rng(8)
    log = schedule_log(sch, errors=_errors(3, rng), earth=EARTH, layout="triad",
                       base_dcm=BASE, rng=rng)
    res = calibrate_kf(log.t, log.dtheta, log.dvel, np.asarray(log.axes), earth=EARTH)
    assert res.unseen and not bool(res.ok)
    assert "do not show" in res.reason() and "gyro 2 scale" in res.unseen
