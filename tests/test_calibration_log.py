"""Calibration data from a log: the stop means and the slews' gyro increments of a kinematic
and of a MuJoCo log agree with the calibration model at the encoders' attitudes; the gimbal
schedule stays within the gimbal's joints and sees every parameter."""

import dataclasses

import numpy as np
import pytest

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import ARCSEC
from rrins_mj.estimation.calib import CalibOptions, CalibParams, calibrate
from rrins_mj.estimation.calib.log_data import calib_data_from_log, slew_records
from rrins_mj.estimation.calib.model import ParamLayout, calib_readings, rotation_vector
from rrins_mj.io.resources import examples_dir
from rrins_mj.io.scenario import Stop, load_scenario
from rrins_mj.motion.calib_schedule import (
    GIMBAL_CALIB_SCHEDULES,
    GimbalCalibSchedule,
    JointStep,
    get_calib_schedule,
)
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sim.calibration import CalibNoise, schedule_data, schedule_log

EXAMPLE = examples_dir() / "systematic-calibration.toml"
SCHEDULE = get_calib_schedule("gimbal-19")


def _quiet(errors: SensorErrors) -> SensorErrors:
    """The example's constant errors without noise."""
    return SensorErrors(accel_bias=errors.accel_bias, gyro_bias=errors.gyro_bias,
                        accel_scale=errors.accel_scale, gyro_scale=errors.gyro_scale,
                        accel_misalignment=errors.accel_misalignment,
                        gyro_misalignment=errors.gyro_misalignment)


def _residuals(log, earth, errors):
    """Largest |reading - model| of the accelerometer means, gyro means, slew increments."""
    d = calib_data_from_log(log, earth, noise=(1e-4, 1e-6))
    truth = CalibParams.from_sensor_errors(errors, d.layout.H)
    lay = ParamLayout(d.layout.n, base=False)
    r = d.readings() - calib_readings(truth.vector(lay), np.eye(3), d.geometry(), lay)
    K, n = d.f.shape
    stops = r[:K * 2 * n].reshape(K, 2 * n)
    return d, np.abs(stops[:, :n]).max(), np.abs(stops[:, n:]).max(), np.abs(r[K * 2 * n:]).max()


def test_kinematic_log_matches_the_model():
    sc = load_scenario(EXAMPLE)
    quiet = _quiet(sc.errors)
    log = schedule_log(SCHEDULE, errors=quiet, earth=sc.earth, rng=np.random.default_rng(0))
    d, ra, rg, rs = _residuals(log, sc.earth, quiet)
    assert d.slew_start.tolist() == list(range(18))
    assert ra < 1e-10 and rg < 1e-15          # m/s², rad/s
    assert rs < 1e-8                         # rad (the midpoint rule of the generator)
    # a fixed-axis turn: the integrated body rotation is the encoders' stop-to-stop rotation
    E = d.encoder_dcm
    np.testing.assert_allclose(d.slew_rotvec, rotation_vector(np.swapaxes(E[:-1], -1, -2)
                                                              @ E[1:]), atol=1e-12)
    np.testing.assert_allclose(d.slew_duration, SCHEDULE.slew_durations(), atol=0.011)


def test_mujoco_log_matches_the_model():
    """Through the MuJoCo gimbal the slews' increments agree with the model to 2e-9 rad
    (the increments' noise is 6.5e-9 rad at the paper's group-1 gyro noise; with the Earth
    rate read at each step's start instead of its midpoint the increments were 5e-8 rad off,
    ``(h / 2) (I - R_end^T) C_nb omega_ie``, and the chi-square rejected the model). The joints the
    servos hold move a little during a turn, so the turns are not quite about a fixed axis:
    the encoders' stop-to-stop rotation vector is off by up to 4e-5 rad, the integrated path
    is not."""
    from rrins_mj.sim.simulate import simulate

    sc = load_scenario(EXAMPLE)
    quiet = _quiet(sc.errors)
    short = sc.replace(errors=quiet, stops=tuple(Stop(*s.attitude_deg, dwell_s=2.0)
                                                 for s in sc.stops[:11]))
    log = simulate(short)
    d, ra, rg, rs = _residuals(log, sc.earth, quiet)
    assert d.slew_start.tolist() == list(range(10))
    assert ra < 1e-12 and rg < 1e-15
    assert rs < 2e-9
    recs = slew_records(log, d.encoder_dcm)
    assert all(r.first > 0 and log.label[r.first - 1] == 2 and log.label[r.last + 1] == 2
               for r in recs)


def test_noisy_kinematic_log_calibrates_within_the_bound():
    sc = load_scenario(EXAMPLE)
    log = schedule_log(SCHEDULE, errors=sc.errors, earth=sc.earth, rng=np.random.default_rng(3))
    d = calib_data_from_log(log, sc.earth)
    res = calibrate(d)
    truth = CalibParams.from_sensor_errors(sc.errors, d.layout.H).vector(res.layout)
    z = (res.x[:res.layout.sensor_size] - truth) / res.std[:res.layout.sensor_size]
    assert bool(res.ok) and np.abs(z).max() < 5


def test_a_log_without_what_the_calibration_needs_is_refused():
    sc = load_scenario(EXAMPLE)
    log = schedule_log(SCHEDULE, errors=sc.errors, earth=sc.earth, rng=np.random.default_rng(3))
    with pytest.raises(ConfigurationError, match="sensors"):
        calib_data_from_log(log, sc.earth, layout="dodecahedron")
    bad = type(log)(**{**{k: getattr(log, k) for k in ("t", "gyro", "accel", "dtheta", "dvel",
                                                      "C_bn", "label", "stop_index",
                                                      "slew_time_s", "settle_time_s")},
                       "encoder": np.full_like(log.encoder, np.nan), "meta": log.meta})
    with pytest.raises(ConfigurationError, match="encoder"):
        calib_data_from_log(bad, sc.earth)


@pytest.mark.parametrize("layout", ["tetrahedron", "triad", "dodecahedron"])
def test_gimbal_schedule_sees_every_parameter(layout):
    """Within the middle joint's range every sensor axis sees gravity both ways (at least
    0.74 g each way: the tetrahedron's axes 3 and 4 see +0.89 and -0.75 g, a triad's y axis
    sin 80° = 0.985 g), every body axis is turned about both ways, and the bound is that of
    the 19-position table (docs/method.md §11.5)."""
    H = get_layout(layout).H
    up = SCHEDULE.stop_dcm()[:, 2, :]                 # body-frame vertical at each stop
    proj = up @ H.T
    assert np.all(proj.max(axis=0) > 0.74) and np.all(proj.min(axis=0) < -0.74)
    if layout == "triad":
        assert proj.max(axis=0) == pytest.approx([1, np.sin(np.radians(80)), 1])
    turned = SCHEDULE.slew_axes() * np.sign(SCHEDULE.slew_angles())[:, None]
    for axis in np.eye(3):
        assert (turned @ axis).max() > 0.99 and (turned @ axis).min() < -0.99
    assert np.all(np.abs(SCHEDULE.joint_angles_deg()[:, 1]) <= 80)
    n = H.shape[0]
    data = schedule_data(SCHEDULE, truth=CalibParams.zeros(n), earth=load_scenario(EXAMPLE).earth,
                         layout=layout, noise=CalibNoise(encoder_sigma=1.0 * ARCSEC))
    res = calibrate(data, CalibOptions(encoder_sigma=1.0 * ARCSEC))
    u = res.layout.edge_units()
    rms = {g: float(np.sqrt(np.mean((res.std[s] / u[s]) ** 2)))
           for g, s in res.layout.slices.items()}
    assert rms["accel scale"] < 1.0 and rms["gyro scale"] < 0.8          # ppm
    assert rms["accel misalignment"] < 0.35 and rms["gyro misalignment"] < 0.3   # arcsec
    assert rms["accel bias"] < 0.7 and rms["gyro bias"] < 0.006          # µg, °/h


def test_gimbal_schedule_refuses_the_middle_joints_limit():
    with pytest.raises(ConfigurationError, match="middle joint"):
        GimbalCalibSchedule("bad", (0.0, 0.0, 0.0), (JointStep(1, 90.0),))
    assert "gimbal-19" in GIMBAL_CALIB_SCHEDULES


def test_example_stops_are_the_gimbal_schedule():
    sc = load_scenario(EXAMPLE)
    att = np.array([s.attitude_deg for s in sc.stops])
    np.testing.assert_allclose(att, SCHEDULE.stop_attitudes_deg(), atol=1e-9)
    np.testing.assert_allclose([s.dwell_s for s in sc.stops], SCHEDULE.holds())


@pytest.mark.slow
def test_mujoco_calibration_sits_at_its_bound():
    """40 error draws on one MuJoCo run of the example: the RMS error over the bound of every
    parameter group is 0.90 to 1.07 (seeded), every run trusted, the mean chi2 at its dof."""
    from rrins_mj.sim.simulate import apply_errors, simulate_ideal

    sc = load_scenario(EXAMPLE)
    ideal = simulate_ideal(sc)
    z, ok, chi = [], [], []
    for r in range(40):
        log = apply_errors(ideal, np.random.default_rng(1000 + r))
        d = calib_data_from_log(log, sc.earth)
        res = calibrate(d)
        truth = CalibParams.from_sensor_errors(sc.errors, d.layout.H).vector(res.layout)
        P = res.layout.sensor_size
        z.append((res.x[:P] - truth) / res.std[:P])
        ok.append(bool(res.ok))
        chi.append(float(res.chi2) / res.dof)
    Z = np.array(z)
    for group, sl in res.layout.slices.items():
        if group != "base attitude":
            assert 0.8 < np.sqrt(np.mean(Z[:, sl] ** 2)) < 1.2, group
    assert all(ok) and abs(np.mean(chi) - 1) < 0.05


def _log_with(log, **fields):
    """A copy of an ImuLog with some fields replaced."""
    keys = ("t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "label", "stop_index",
            "slew_time_s", "settle_time_s", "meta")
    return type(log)(**{**{k: getattr(log, k) for k in keys}, **fields})


def test_the_encoder_bound_is_the_logs_stated_encoder_errors():
    """No scenario (a recorded log): nothing stated; a scenario without encoder errors: 0; a
    1 arcsec quantum on every joint: q / sqrt(12) on the axes of the stop where the outer and
    inner axes are 10 deg apart (the middle joint at 80 deg), sqrt(1 + sin 80 deg) of it."""
    from rrins_mj.estimation.calib.log_data import log_encoder_sigma

    sc = load_scenario(EXAMPLE)
    log = schedule_log(SCHEDULE, errors=sc.errors, earth=sc.earth, rng=np.random.default_rng(3))
    assert log_encoder_sigma(log) is None
    exact = _log_with(log, meta={**log.meta, "scenario": {"name": "x"}})
    assert log_encoder_sigma(exact) == (0.0, "the log's scenario: exact encoders")
    quant = _log_with(log, meta={**log.meta, "scenario": {
        "gimbal": {"encoder_quantum_arcsec": [1.0, 1.0, 1.0]}}})
    sigma, source = log_encoder_sigma(quant)
    assert sigma == pytest.approx(ARCSEC / np.sqrt(12) * np.sqrt(1 + np.sin(np.radians(80))),
                                  rel=1e-9)
    assert "quantisation" in source
    # white noise averages over the dwell: 2 arcsec per sample over the 2000 of a 20 s hold
    noisy = _log_with(log, meta={**log.meta, "scenario": {
        "gimbal": {"encoder_noise_arcsec": [2.0, 0.0, 0.0]}}})
    assert log_encoder_sigma(noisy)[0] == pytest.approx(2.0 * ARCSEC / np.sqrt(2000), rel=1e-9)


def test_a_dropout_inside_a_slew_is_refused_naming_it():
    sc = load_scenario(EXAMPLE)
    log = schedule_log(SCHEDULE, errors=sc.errors, earth=sc.earth, rng=np.random.default_rng(3))
    rec = slew_records(log, calib_data_from_log(log, sc.earth, slews=False).encoder_dcm)[2]
    mid = (rec.first + rec.last) // 2
    dtheta = log.dtheta.copy()
    dtheta[mid, 1] = np.nan
    with pytest.raises(ConfigurationError, match=r"slew from stop 3 to 4 .*1 samples without "
                                                 r"sensor .*--stops-only"):
        calib_data_from_log(_log_with(log, dtheta=dtheta), sc.earth)
    keep = np.ones(log.t.size, bool)
    keep[mid:mid + 5] = False
    cut = _log_with(log, **{k: getattr(log, k)[keep] for k in (
        "t", "gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "label", "stop_index")})
    with pytest.raises(ConfigurationError, match=r"slew from stop 3 to 4 .*5 missing samples"):
        calib_data_from_log(cut, sc.earth)
    # the stops alone are still there to fit
    assert calib_data_from_log(cut, sc.earth, slews=False).slew_start.size == 0


def test_the_full_model_finds_the_mujoco_lever_arms_and_time_offset():
    """On the MuJoCo gimbal (semi-implicit Euler: under implicitfast the accelerometers read an
    acceleration that does not integrate to the motion, docs/method.md §11.3), sites 10 mm off
    the centre and across the sensing axes, a 1 ms accelerometer lag, the example's noise and
    2 s dwells: every estimate of the full model within 4 sigma of the truth, trusted."""
    from rrins_mj.estimation.calib.report import model_options, truth_z_scores
    from rrins_mj.sensors.gimbal_config import GimbalConfig
    from rrins_mj.sim.simulate import simulate

    sc = load_scenario(EXAMPLE)
    sites = ((10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 10.0), (-6.0, 6.0, 6.0))
    errors = dataclasses.replace(sc.errors, accel_time_offset_s=1e-3)
    short = sc.replace(errors=errors, integrator="euler",
                       gimbal=GimbalConfig(accel_sites_mm=sites),
                       stops=tuple(Stop(*s.attitude_deg, dwell_s=2.0) for s in sc.stops))
    log = simulate(short)
    d = calib_data_from_log(log, sc.earth)
    res = calibrate(d, model_options("full"))
    z = truth_z_scores(res, errors, d.layout.H, np.asarray(log.meta["sites_m"]))
    assert len(z) == 49 and max(abs(v) for v in z.values()) < 4.0, z
    assert bool(res.ok)
