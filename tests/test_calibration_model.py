"""The calibration model: its convention is the simulator's, its Jacobian is exact, and the
schedules are what they say."""

import numpy as np
import pytest

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_to_dcm
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import ARCSEC, DPH, PPM, UG
from rrins_mj.estimation.bias.model import encoder_dcm, rotvec_to_dcm
from rrins_mj.estimation.calib import CalibParams, ParamLayout, misalignment_basis
from rrins_mj.estimation.calib.model import (
    calib_jacobian,
    calib_readings,
    rotation_vector,
    true_axes,
)
from rrins_mj.estimation.calib.noise import readings_covariance, weighted_gram
from rrins_mj.motion.calib_schedule import (
    CALIB_SCHEDULES,
    axis_rotation,
    get_calib_schedule,
    slew_earth_weight,
)
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.model import SensorErrorModel
from rrins_mj.sim.calibration import schedule_data

EARTH = Earth.wgs84(45.0)
BASE = attitude_to_dcm(np.radians(0.3), np.radians(-0.2), np.radians(30.0))


def _errors(n, rng):
    return SensorErrors(accel_scale=rng.normal(0, 100, n) * PPM,
                        gyro_scale=rng.normal(0, 100, n) * PPM,
                        accel_bias=rng.normal(0, 100, n) * UG,
                        gyro_bias=rng.normal(0, 0.01, n) * DPH,
                        accel_misalignment=rng.normal(0, 20, (n, 3)) * ARCSEC,
                        gyro_misalignment=rng.normal(0, 20, (n, 3)) * ARCSEC)


@pytest.mark.parametrize("name", ["tetrahedron", "triad", "dodecahedron"])
def test_basis_is_orthonormal_and_right_handed(name):
    H = get_layout(name).H
    B = misalignment_basis(H)
    frame = np.concatenate([H[:, None, :], B], axis=1)          # rows h, u, w
    assert np.allclose(frame @ np.swapaxes(frame, -1, -2), np.eye(3), atol=1e-14)
    assert np.allclose(np.linalg.det(frame), 1.0)


@pytest.mark.parametrize("name", ["tetrahedron", "triad"])
def test_the_simulators_errors_map_both_ways(name):
    H = get_layout(name).H
    err = _errors(H.shape[0], np.random.default_rng(3))
    p = CalibParams.from_sensor_errors(err, H)
    Ha, Hg = err.true_axes(H)
    assert np.allclose(true_axes(H, p.accel_misalignment), Ha, atol=1e-15)
    assert np.allclose(true_axes(H, p.gyro_misalignment), Hg, atol=1e-15)
    back = p.sensor_errors(H)   # the component along the axis is dropped: same true axes
    assert np.allclose(back.true_axes(H)[1], Hg, atol=1e-15)
    assert np.allclose(np.sum(back.gyro_misalignment * H, axis=1), 0.0, atol=1e-18)


@pytest.mark.parametrize("name", ["tetrahedron", "triad"])
def test_the_stop_means_are_the_simulators_readings(name):
    lay = get_layout(name)
    err = _errors(lay.n, np.random.default_rng(4))
    truth = CalibParams.from_sensor_errors(err, lay.H)
    sch = get_calib_schedule("12-position")
    data = schedule_data(sch, truth=truth, earth=EARTH, layout=lay, base_dcm=BASE)
    model = SensorErrorModel(err, lay.H, 100.0, rng=0)
    C_nb = np.swapaxes(BASE @ sch.stop_dcm(), -1, -2)
    for k in range(sch.n_positions):
        f_b = np.broadcast_to(C_nb[k] @ EARTH.f_n, (lay.n, 3))
        w_b = np.broadcast_to(C_nb[k] @ EARTH.omega_ie_n, (lay.n, 3))
        out = model.apply(f_b, w_b, n_samples=1)
        assert np.allclose(out.accel[0], data.f[k], rtol=0, atol=1e-13)
        assert np.allclose(out.gyro[0], data.w[k], rtol=0, atol=1e-18)


def test_a_slews_increments_are_the_simulators_integrated_rates():
    # one minimum-jerk turn sampled at 1 kHz through the simulator's gyro model
    lay = get_layout("tetrahedron")
    err = _errors(lay.n, np.random.default_rng(5))
    truth = CalibParams.from_sensor_errors(err, lay.H)
    sch = get_calib_schedule("19-position")
    data = schedule_data(sch, truth=truth, earth=EARTH, layout=lay, base_dcm=BASE)
    j, dt = 4, 1e-3
    axis, angle, T = sch.slew_axes()[j], sch.slew_angles()[j], sch.slew_durations()[j]
    E0 = sch.stop_dcm()[j]
    t = (np.arange(int(round(T / dt))) + 0.5) * dt               # midpoints
    s = t / T
    rate = angle / T * 30.0 * s**2 * (1 - s) ** 2                 # d/dt of the profile
    p = s**3 * (10 - 15 * s + 6 * s**2)
    C_nb = np.swapaxes(BASE @ E0 @ axis_rotation(np.broadcast_to(axis, (t.size, 3)),
                                                 angle * p), -1, -2)
    omega = rate[:, None] * axis + C_nb @ EARTH.omega_ie_n        # body rate at each sample
    model = SensorErrorModel(err, lay.H, 1.0 / dt, rng=0)
    out = model.apply(np.zeros((t.size, lay.n, 3)),
                      np.broadcast_to(omega[:, None, :], (t.size, lay.n, 3)))
    # the midpoint rule on the minimum-jerk rate is exact to ~1e-12 of the turn
    assert np.allclose(out.dtheta.sum(axis=0), data.slew_dtheta[j], rtol=0, atol=1e-11)


@pytest.mark.parametrize(("quadratic", "lever"), [(False, False), (True, False), (True, True)])
def test_the_jacobian_is_the_derivative(quadratic, lever):
    """Central differences of every column, the full model's accelerometer increments over
    the half slews (lever arms of 10 to 50 mm, a 1 ms time offset) included."""
    lay = get_layout("tetrahedron")
    rng = np.random.default_rng(6)
    truth = CalibParams.from_sensor_errors(_errors(lay.n, rng), lay.H,
                                           accel_quadratic=rng.normal(0, 20, lay.n) * UG / 96.0,
                                           sites_m=rng.uniform(10, 50, (lay.n, 3)) * 1e-3)
    truth = CalibParams(*(getattr(truth, f) for f in (
        "accel_scale", "accel_misalignment", "accel_bias", "gyro_scale", "gyro_misalignment",
        "gyro_bias", "accel_quadratic", "accel_lever_arm")), time_offset=1e-3)
    data = schedule_data(get_calib_schedule("12-position"), truth=truth, earth=EARTH,
                         layout=lay)
    geo = data.geometry(lever)
    assert geo.n_readings == 12 * 8 + 11 * 4 + (22 * 4 if lever else 0)
    pl = ParamLayout(lay.n, quadratic=quadratic, base=True, lever=lever)
    x = np.concatenate([truth.vector(pl), np.zeros(3)])
    J = calib_jacobian(x, BASE, geo, pl)
    num = np.empty_like(J)
    names = pl.names()
    for i in range(pl.size):
        h = 1e-9 if "quadratic" in names[i] else 1e-7
        if i >= pl.sensor_size:
            e = np.zeros(3)
            e[i - pl.sensor_size] = h
            zp = calib_readings(x, rotvec_to_dcm(-e) @ BASE, geo, pl)
            zm = calib_readings(x, rotvec_to_dcm(e) @ BASE, geo, pl)
        else:
            xp, xm = x.copy(), x.copy()
            xp[i] += h
            xm[i] -= h
            zp, zm = calib_readings(xp, BASE, geo, pl), calib_readings(xm, BASE, geo, pl)
        num[:, i] = (zp - zm) / (2 * h)
    # central differences: O(h^2) truncation, and rounding of readings of ~10 over 2h
    scale = np.max(np.abs(J), axis=0)
    assert np.all(np.max(np.abs(J - num), axis=0) <= 1e-6 * scale + 2e-8)


def test_rotation_vector_inverts_the_rotation():
    rng = np.random.default_rng(7)
    v = rng.normal(size=(50, 3))
    v *= (rng.uniform(0, 3.0, 50) / np.linalg.norm(v, axis=1))[:, None]
    assert np.allclose(rotation_vector(rotvec_to_dcm(v)), v, atol=1e-12)
    assert np.allclose(rotation_vector(np.eye(3)), 0.0)


def test_the_schedules():
    s19, s12 = CALIB_SCHEDULES["19-position"], CALIB_SCHEDULES["12-position"]
    assert (s19.n_positions, s12.n_positions) == (19, 12)
    assert s19.holds()[0] == 70.0 and np.all(s19.holds()[1:] == 20.0)
    assert np.allclose(np.abs(np.degrees(s19.slew_angles())), 90.0)
    assert np.allclose(s19.slew_durations(), 9.0)                # 90 deg at 10 deg/s
    assert np.bincount([s.axis for s in s19.steps]).tolist() == [6, 6, 6]
    E = s19.stop_dcm()
    up = np.round(E[:, 2, :]).astype(int)                       # body axis pointing up
    seen = {tuple(u) for u in up}
    assert len(seen) == 6                                       # every axis up and down
    assert s19.gimbal_angles().shape == (19, 3)
    # the Earth-rate weight of a slew: along the axis it is the duration
    W = slew_earth_weight(s19.slew_axes(), s19.slew_angles(), s19.slew_durations())
    a = s19.slew_axes()
    assert np.allclose(np.einsum("ji,jik,jk->j", a, W, a), 9.0)


def test_the_gimbal_angles_give_the_encoder_attitudes():
    # what an encoder-based caller passes: E_k = Rz(q0) Rx(q1) Ry(q2) of the joint angles,
    # also at the positions with body y vertical (the gimbal lock of that convention)
    for sch in CALIB_SCHEDULES.values():
        start = attitude_to_dcm(0.0, 0.0, np.radians(25.0))
        E = sch.stop_dcm(start)
        assert np.allclose(encoder_dcm(encoder=sch.gimbal_angles(start)), E, atol=1e-12)


def test_the_parameter_vector_and_its_units():
    pl = ParamLayout(3, quadratic=True, base=True)
    names = pl.names()
    assert pl.size == len(names) == 8 * 3 + 3 + 3
    assert names[:4] == ["accel 1 scale", "accel 2 scale", "accel 3 scale",
                         "accel 1 misalignment a"]
    assert names[-4:] == ["gyro 3 bias", "base attitude E", "base attitude N",
                          "base attitude U"]
    u = pl.edge_units()
    assert u[0] == PPM and u[3] == ARCSEC and u[pl.slices["accel bias"]][0] == UG
    assert u[pl.slices["gyro bias"]][0] == DPH
    p = CalibParams.zeros(3)
    x = np.arange(pl.sensor_size, dtype=float)
    back = CalibParams.from_vector(x, pl)
    assert np.array_equal(back.vector(pl), x)
    assert set(p.to_dict()) == {"accel_scale_ppm", "accel_misalignment_arcsec", "accel_bias_ug",
                                "accel_quadratic_ug_per_g2", "gyro_scale_ppm",
                                "gyro_misalignment_arcsec", "gyro_bias_dph",
                                "accel_lever_arm_mm", "time_offset_ms"}
    full = ParamLayout(3, quadratic=True, lever=True)
    names = full.names()
    assert full.size == 8 * 3 + 3 + 9 + 1 + 3
    assert names[full.slices["accel lever arm"].start] == "accel 1 lever arm x"
    assert names[full.slices["time offset"].start] == "accel time offset"
    u = full.edge_units()
    assert u[full.slices["accel lever arm"]][0] == 1e-3 == u[full.slices["time offset"]][0]
    x = np.arange(full.sensor_size, dtype=float)
    back = CalibParams.from_vector(x, full)
    assert back.time_offset == x[full.slices["time offset"]][0]
    assert np.array_equal(back.vector(full), x)
    with pytest.raises(ConfigurationError, match="gyro_misalignment must be finite with shape"):
        CalibParams(np.zeros(3), np.zeros((3, 2)), np.zeros(3), np.zeros(3), np.zeros(3),
                    np.zeros(3), np.zeros(3))
    q = CalibParams(*([np.zeros(3), np.zeros((3, 2))] + [np.zeros(3)] * 2 + [np.zeros((3, 2))]
                      + [np.zeros(3), np.full(3, 2e-6)])).sensor_errors(np.eye(3))
    assert np.array_equal(q.accel_quadratic, np.full(3, 2e-6))   # the simulator takes it


@pytest.mark.parametrize("accel", [False, True])
def test_the_woodbury_products_are_those_of_the_full_covariance(accel):
    lay = get_layout("tetrahedron")
    truth = CalibParams.from_sensor_errors(_errors(lay.n, np.random.default_rng(14)), lay.H)
    data = schedule_data(get_calib_schedule("12-position"), truth=truth, earth=EARTH,
                         layout=lay, base_dcm=BASE)
    geo, var = data.geometry(accel), data.variance(accel)
    B = np.random.default_rng(15).normal(size=(geo.n_readings, 5))
    S = readings_covariance(geo, BASE, var, ARCSEC)
    dense = B.T @ np.linalg.solve(S, B)
    assert np.allclose(weighted_gram(geo, BASE, var, ARCSEC, B), dense, rtol=1e-8, atol=0)
    assert np.allclose(weighted_gram(geo, BASE, var, 0.0, B), B.T @ (B / var[:, None]))
