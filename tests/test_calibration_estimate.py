"""The encoder-aided calibration: exact on noise-free data, at the Cramér-Rao bound on noisy
data, a chi-square verdict of the stated size, the undetermined parameters named."""

import json

import numpy as np
import pytest

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import UnobservableScheduleError, UnobservableScheduleWarning
from rrins_mj.core.frames import attitude_error, attitude_to_dcm
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import ARCSEC, DPH, G0, PPM, UG
from rrins_mj.estimation.bias.model import rotvec_to_dcm
from rrins_mj.estimation.calib import CalibOptions, CalibParams, calibrate, misalignment_basis
from rrins_mj.estimation.calib.frame import axis_report, frame_free
from rrins_mj.estimation.calib.model import true_axes
from rrins_mj.motion.calib_schedule import CalibSchedule, CalibStep, get_calib_schedule
from rrins_mj.sim.calibration import CalibNoise, schedule_data

EARTH = Earth.wgs84(45.0)
BASE = attitude_to_dcm(np.radians(0.3), np.radians(-0.2), np.radians(30.0))
START = attitude_to_dcm(0.0, 0.0, np.radians(10.0))
NOISE = CalibNoise(encoder_sigma=1.0 * ARCSEC)          # 100 µg, ARW 0.002 °/√h, 1″ encoders


def _truth(n, rng, quadratic=0.0):
    """Scale factors ~100 ppm, misalignments ~20″, biases ~100 µg and ~0.01 °/h."""
    return CalibParams(rng.normal(0, 100, n) * PPM, rng.normal(0, 20, (n, 2)) * ARCSEC,
                       rng.normal(0, 100, n) * UG, rng.normal(0, 100, n) * PPM,
                       rng.normal(0, 20, (n, 2)) * ARCSEC, rng.normal(0, 0.01, n) * DPH,
                       rng.normal(0, quadratic, n) * UG / G0**2)


@pytest.mark.parametrize(("layout", "quadratic"), [("tetrahedron", False), ("triad", False),
                                                   ("dodecahedron", False),
                                                   ("tetrahedron", True)])
def test_noise_free_data_give_the_injected_parameters(layout, quadratic):
    n = get_layout(layout).n
    truth = _truth(n, np.random.default_rng(11), quadratic=20.0 if quadratic else 0.0)
    data = schedule_data(get_calib_schedule("19-position"), truth=truth, earth=EARTH,
                         layout=layout, start=START, base_dcm=BASE)
    res = calibrate(data, CalibOptions(quadratic=quadratic))
    assert bool(res.converged) and res.iterations <= 6
    want = truth.vector(res.layout)
    got = res.x[:res.layout.sensor_size]
    assert np.max(np.abs(got - want) / np.abs(want)) < 1e-9
    assert np.max(np.abs(attitude_error(res.C_base, BASE))) < 1e-12   # rad
    # noise-free data lie far inside the stated noise: the lower tail says so
    assert not bool(res.ok) and "overstated" in res.reason()


def test_a_known_base_is_not_estimated():
    truth = _truth(4, np.random.default_rng(12))
    data = schedule_data(get_calib_schedule("12-position"), truth=truth, earth=EARTH,
                         base_dcm=BASE)
    res = calibrate(data, CalibOptions(base_dcm=BASE))
    assert "base attitude" not in res.layout.slices
    want = truth.vector(res.layout)
    assert np.max(np.abs(res.x - want) / np.abs(want)) < 1e-9
    assert np.array_equal(res.C_base, BASE)


# 200 runs: the RMS of N independent unit-normal errors has a relative spread of
# 1 / sqrt(2 N) = 5 % for N = 200 (one parameter), so [0.9, 1.1] is 2 sigma for a single
# parameter and wider still for a group, whose n to 2n parameters pool their runs (the
# groups' correlations make the pooling less than n-fold). The draws are seeded: the numbers
# are fixed, and the tolerance says how far an honest estimator can sit from 1.
RUNS = 200


@pytest.mark.parametrize("layout", ["tetrahedron", "triad"])
def test_monte_carlo_errors_are_at_the_cramer_rao_bound(layout):
    n = get_layout(layout).n
    rng = np.random.default_rng(2026)
    truth = _truth(n, rng)
    data = schedule_data(get_calib_schedule("19-position"), truth=truth, earth=EARTH,
                         layout=layout, noise=NOISE, start=START, base_dcm=BASE, runs=RUNS,
                         rng=rng)
    res = calibrate(data, CalibOptions(encoder_sigma=NOISE.encoder_sigma))
    assert res.x.shape == (RUNS, res.layout.size) and np.all(res.converged)
    lay = res.layout
    err = np.concatenate([res.x[:, :lay.sensor_size] - truth.vector(lay),
                          attitude_error(res.C_base, BASE)], axis=1)
    for group, sl in lay.slices.items():
        ratio = np.sqrt(np.mean((err[:, sl] / res.std[:, sl]) ** 2))
        assert 0.9 <= ratio <= 1.1, (group, ratio)
    # and the chi-square sits at its degrees of freedom (spread sqrt(2 dof / RUNS))
    assert abs(np.mean(res.chi2) - res.dof) < 4 * np.sqrt(2 * res.dof / RUNS)


@pytest.mark.parametrize(("true_arcsec", "stated_arcsec"), [(0.0, 0.0), (1.0, 1.0), (0.0, 1.0)])
def test_the_verdicts_false_alarm_rate_is_its_size(true_arcsec, stated_arcsec):
    # 1000 triad runs at a test size of 0.1 (0.05 in each tail): each tail's count is
    # binomial, 50 +- 6.9; the bounds below are 4 sigma. The upper tail is tested against
    # encoder errors of the stated size (the worst case), the lower one against exact
    # encoders (the stated size is a bound): each is exact at its end and conservative at
    # the other
    rng = np.random.default_rng(7)
    truth = _truth(3, rng)
    data = schedule_data(get_calib_schedule("12-position"), truth=truth, earth=EARTH,
                         layout="triad", noise=CalibNoise(encoder_sigma=true_arcsec * ARCSEC),
                         runs=1000, rng=rng)
    res = calibrate(data, CalibOptions(encoder_sigma=stated_arcsec * ARCSEC, p_min=0.1))
    tol = 4 * np.sqrt(0.05 * 0.95 / 1000)
    upper, lower = np.mean(res.p_value < 0.05), np.mean(res.p_lower < 0.05)
    exact_upper = true_arcsec == stated_arcsec
    exact_lower = true_arcsec == 0.0
    assert (abs(upper - 0.05) if exact_upper else upper - 0.05) < tol, upper
    assert (abs(lower - 0.05) if exact_lower else lower - 0.05) < tol, lower
    assert np.array_equal(~res.ok, (res.p_value < 0.05) | (res.p_lower < 0.05))


def test_an_error_the_model_lacks_fails_the_verdict():
    # a 50 µg/g² quadratic term, not estimated, is 50 µg at 1 g: far above the noise
    rng = np.random.default_rng(8)
    truth = _truth(4, rng, quadratic=50.0)
    data = schedule_data(get_calib_schedule("19-position"), truth=truth, earth=EARTH,
                         noise=NOISE, runs=5, rng=rng)
    opts = CalibOptions(encoder_sigma=NOISE.encoder_sigma)
    assert not np.any(calibrate(data, opts).ok)
    fitted = calibrate(data, CalibOptions(encoder_sigma=NOISE.encoder_sigma, quadratic=True))
    assert np.all(fitted.ok)


def test_stops_alone_hardly_see_gyro_scale_factors_and_misalignments():
    # at rest the gyros see only the Earth rate (15 °/h): the bound of a gyro scale factor
    # is the noise of a stop mean over the Earth rate, ~700 ppm here; through the 90° turns
    # it is ~0.5 ppm
    truth = _truth(4, np.random.default_rng(9))
    sch = get_calib_schedule("19-position")
    both = calibrate(schedule_data(sch, truth=truth, earth=EARTH, noise=NOISE),
                     CalibOptions(encoder_sigma=NOISE.encoder_sigma))
    with pytest.warns(UnobservableScheduleWarning, match="gyro scale only to") as caught:
        stops = calibrate(schedule_data(sch, truth=truth, earth=EARTH, noise=NOISE,
                                        slews=False),
                          CalibOptions(encoder_sigma=NOISE.encoder_sigma))
    assert "measure the gyro increments through the slews" in str(caught[0].message)
    for group, factor in (("gyro scale", 500), ("gyro misalignment", 300)):
        sl = both.layout.slices[group]
        assert np.all(stops.std[sl] > factor * both.std[sl]), group
    # information only adds: the slews also tie the stops' encoder errors together, which
    # helps the accelerometers a little
    assert np.all(stops.std >= both.std * (1 - 1e-9))


def test_a_short_schedule_names_what_it_cannot_see():
    truth = CalibParams.zeros(3)
    short = CalibSchedule("two turns about z", (CalibStep(2, 90.0), CalibStep(2, 90.0)))
    data = schedule_data(short, truth=truth, earth=EARTH, layout="triad")
    with pytest.raises(UnobservableScheduleError) as info:
        calibrate(data)
    msg = str(info.value)
    for name in ("accel 1 scale", "accel 3 bias", "gyro 1 misalignment c",
                 "base attitude U"):
        assert name in msg
    assert "gyro 3 scale" not in msg                     # the turns about z show it
    assert "90° about body" in info.value.suggestion and "would show all of them" in msg


def test_the_same_seed_gives_the_same_bits():
    def run():
        rng = np.random.default_rng(42)
        data = schedule_data(get_calib_schedule("12-position"), truth=_truth(4, rng),
                             earth=EARTH, noise=NOISE, runs=3, rng=rng)
        return calibrate(data, CalibOptions(encoder_sigma=NOISE.encoder_sigma))
    a, b = run(), run()
    assert np.array_equal(a.x, b.x) and np.array_equal(a.covariance, b.covariance)
    assert np.array_equal(a.chi2, b.chi2) and np.array_equal(a.C_base, b.C_base)


def test_frame_free_angles_between_the_axes():
    # the angles between the true axes, with their bound: every pair of the 8 axes but the
    # 4 that share a nominal axis, whose misalignment difference is given instead
    rng = np.random.default_rng(10)
    truth = _truth(4, rng)
    lay = get_layout("tetrahedron")
    data = schedule_data(get_calib_schedule("19-position"), truth=truth, earth=EARTH,
                         noise=NOISE, rng=rng)
    res = calibrate(data, CalibOptions(encoder_sigma=NOISE.encoder_sigma))
    angles = frame_free(res, lay.H)
    pairs = [a for a in angles if "(a, c)" not in a.label]
    assert len(pairs) == 8 * 7 // 2 - 4 and len(angles) == len(pairs) + 4
    assert all(np.all(a.std > 0) for a in angles)
    Ha = truth.sensor_errors(lay.H).true_axes(lay.H)[0]
    first = pairs[0]
    true_dev = np.arccos(Ha[0] @ Ha[1]) - np.arccos(lay.H[0] @ lay.H[1])
    assert first.label == "accel 1 - accel 2"
    assert abs(first.value - true_dev / ARCSEC) < 5 * first.std
    assert len(res.summary().splitlines()) == res.layout.size + 1
    d = json.loads(json.dumps(res.to_dict()))
    assert [p["name"] for p in d["parameters"]] == res.layout.names() and d["ok"]
    assert np.isclose(d["parameters"][0]["value"], res.x[0] / PPM)


def _turned(truth, H, R):
    """The same sensors with every true axis turned by R (another choice of body frame)."""
    def angles(ang):
        h = true_axes(H, ang) @ R.T                              # R h'_i
        axis = np.cross(H, h)
        p = axis / np.linalg.norm(axis, axis=1, keepdims=True) * np.arccos(
            np.clip(np.sum(H * h, axis=1), -1, 1))[:, None]       # Rot(p) h_i = R h'_i
        return np.einsum("nj,nlj->nl", p, misalignment_basis(H))
    return CalibParams(truth.accel_scale, angles(truth.accel_misalignment), truth.accel_bias,
                       truth.gyro_scale, angles(truth.gyro_misalignment), truth.gyro_bias,
                       truth.accel_quadratic)


def test_a_common_turn_of_all_axes_moves_only_the_absolute_misalignments():
    lay = get_layout("tetrahedron")
    truth = _truth(4, np.random.default_rng(13))
    R = rotvec_to_dcm(np.array([20.0, -30.0, 25.0]) * ARCSEC)
    sch = get_calib_schedule("19-position")
    res = [calibrate(schedule_data(sch, truth=t, earth=EARTH, base_dcm=BASE))
           for t in (truth, _turned(truth, lay.H, R))]
    a, b = (frame_free(r, lay.H) for r in res)
    for x, y in zip(a, b, strict=True):
        # pair angles exactly; the shared-axis differences to first order (30″ x 20″)
        tol = 0.01 if "(a, c)" in x.label else 1e-6
        assert np.allclose(x.value, y.value, rtol=0, atol=tol), x.label
    mis = res[0].layout.slices["accel misalignment"]
    assert np.max(np.abs(res[0].x[mis] - res[1].x[mis])) > 10 * ARCSEC
    text = axis_report(res[0], lay.H)
    assert len(text.splitlines()) == 2 * 2 * lay.n and "frame-free" in text


def _full_truth(n, rng):
    """The full model's truth: _truth with quadratic terms, lever arms of 10 to 50 mm per
    axis and a 1 ms time offset of the accelerometers."""
    t = _truth(n, rng, quadratic=20.0)
    arm = rng.uniform(10, 50, (n, 3)) * rng.choice([-1.0, 1.0], (n, 3)) * 1e-3
    return CalibParams(t.accel_scale, t.accel_misalignment, t.accel_bias, t.gyro_scale,
                       t.gyro_misalignment, t.gyro_bias, t.accel_quadratic, arm, 1e-3)


def test_the_full_model_sees_the_lever_arms_and_the_time_offset_at_the_bound():
    """40 runs of the 19-position table (accelerometer increments over each half slew): the
    lever arms and the time offset at their bound like every other group, the chi-square at
    its degrees of freedom."""
    rng = np.random.default_rng(44)
    truth = _full_truth(4, rng)
    data = schedule_data(get_calib_schedule("19-position"), truth=truth, earth=EARTH,
                         noise=NOISE, base_dcm=BASE, runs=40, rng=rng)
    res = calibrate(data, CalibOptions(quadratic=True, lever=True,
                                       encoder_sigma=NOISE.encoder_sigma))
    lay = res.layout
    err = res.x[:, :lay.sensor_size] - truth.vector(lay)
    for group, sl in lay.slices.items():
        if group != "base attitude":
            ratio = np.sqrt(np.mean((err[:, sl] / res.std[:, sl]) ** 2))
            assert 0.75 < ratio < 1.3, (group, ratio)
    assert np.sqrt(np.mean(res.std[0, lay.slices["accel lever arm"]] ** 2)) < 1e-3    # < 1 mm
    assert res.std[0, lay.slices["time offset"]][0] < 0.05e-3                         # < 50 µs
    assert abs(np.mean(res.chi2) / res.dof - 1) < 0.05 and np.mean(res.ok) > 0.9


def test_the_lever_arms_and_the_time_offset_need_the_slews():
    data = schedule_data(get_calib_schedule("19-position"), truth=CalibParams.zeros(4),
                         earth=EARTH, slews=False)
    with pytest.raises(UnobservableScheduleError) as info:
        calibrate(data, CalibOptions(quadratic=True, lever=True))
    msg = str(info.value)
    assert "accel 1 lever arm x" in msg and "accel time offset" in msg
    assert "accel 1 scale" not in msg and "slew_dvel" in msg
