"""Alignment on a moving base: analytic logs, strapdown, inertial-frame and Kalman alignment."""

import math
import warnings

import numpy as np
import pytest

import rrins_mj as rm
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_error
from rrins_mj.core.units import DPH
from rrins_mj.estimation.align.alignment import align, predicted_alignment_error
from rrins_mj.estimation.align.moving import align_log, mean_attitude
from rrins_mj.estimation.increments import Increments
from rrins_mj.estimation.nav import strapdown as sd
from rrins_mj.motion.base_motion import MovingBase, Oscillation, Sway, Vibration

ARCSEC = math.pi / 180 / 3600
EARTH = rm.Earth.paper()


def _sway(amp=5.0):
    """A moored-ship motion: sway of several degrees about three axes, heave, vibration."""
    return MovingBase([Sway("x", amp, 7.0), Sway("y", 0.6 * amp, 11.0, 40.0),
                       Sway("z", 0.2 * amp, 13.0), Oscillation("z", 0.2, 9.0),
                       Vibration("x", rms=0.05, band_hz=(5.0, 40.0))], centre_m=(0, 0, -1))


def _log(motion, seed=1, errors=None, duration_s=300.0, **kw):
    kw.setdefault("attitude_deg", (1.0, 2.0, 30.0))
    kw.setdefault("lever_m", (0.1, 0.2, 1.0))
    return rm.kinematic_log(motion, duration_s=duration_s, earth=EARTH,
                            errors=rm.SensorErrors.paper() if errors is None else errors,
                            rng=seed, **kw)


def _limit(log, C_true):
    e = rm.SensorErrors.from_dict(log.meta["errors"])
    return predicted_alignment_error(C_true, e.accel_bias, e.gyro_bias, earth=EARTH,
                                     axes=log.axes)


@pytest.fixture(scope="module")
def sway_log():
    return _log(_sway(5.0), seed=1)


def test_kinematic_log_is_reproducible_and_exact():
    a = _log(_sway(3.0), seed=7, duration_s=20.0)
    b = _log(_sway(3.0), seed=7, duration_s=20.0)
    c = _log(_sway(3.0), seed=8, duration_s=20.0)
    assert a.equals(b)
    assert not np.array_equal(a.gyro, c.gyro)
    # ideal sensors: the strapdown attitude reproduces the truth to 1e-9 rad
    ideal = _log(_sway(5.0), errors=rm.SensorErrors.ideal(4), duration_s=100.0)
    bi = sd.body_increments(ideal.t, ideal.dtheta, ideal.dvel, axes=ideal.axes,
                            sites_b=np.array(ideal.meta["sites_m"]))
    Cb = sd.integrate_attitude(bi.dtheta_b)
    R = sd.earth_turn(EARTH, ideal.t)                  # C_n^i0 since t = 0
    C0 = R[0] @ ideal.C_bn[0] @ Cb[1].T                # C_bn at t = 0 from the first sample
    C = np.swapaxes(R, 1, 2) @ C0 @ Cb[1:]
    assert np.abs(attitude_error(C, ideal.C_bn)).max() < 1e-9


def test_prefix_product_equals_sequential_product():
    rng = np.random.default_rng(3)
    d = rng.normal(0, 0.02, (37, 3))
    C = sd.integrate_attitude(d)
    ref = np.eye(3)
    prev = np.zeros(3)
    for k in range(37):
        ref = ref @ sd.rotvec_to_dcm(d[k] + np.cross(prev, d[k]) / 12.0)
        prev = d[k]
        assert np.allclose(C[k + 1], ref, atol=1e-13)


def test_inertial_alignment_on_an_ideal_moving_base():
    log = _log(_sway(5.0), errors=rm.SensorErrors.ideal(4))
    res = align_log(log, earth=EARTH, method="inertial")
    err = res.error(log.C_bn[-1]) / ARCSEC
    # only the base's motion and no sensor error: tilt < 1", heading < 30"
    assert np.all(np.abs(err[:2]) < 1.0) and abs(err[2]) < 30.0, err
    # its predicted error (the disturbance part) says so to within a factor of 3
    assert abs(err[2]) < 3 * math.sqrt(res.covariance[2, 2] + 1e-30) / ARCSEC + 5.0


def test_kalman_reaches_the_accuracy_limit_on_sway_of_several_degrees(sway_log):
    """Kalman heading and tilt errors within 1.5x the accuracy limit (plus noise)."""
    log = sway_log
    res = align_log(log, earth=EARTH, method="kf")
    C_end = log.C_bn[-1]
    err = res.error(C_end)
    lim = _limit(log, C_end)
    tilt, tilt_lim = np.hypot(*err[:2]), np.hypot(*lim[:2])
    noise = 1.0 * ARCSEC       # the white-noise part of the limit over 300 s is below 0.1"
    with pytest.warns(rm.InconsistentEstimateWarning, match="the base moves"):
        static = align_log(log, earth=EARTH, method="static")    # for the message only
    s_err = static.error(mean_attitude(log.C_bn))
    msg = (f"kf tilt {tilt / ARCSEC:.1f}\" (limit {tilt_lim / ARCSEC:.1f}\"), heading "
           f"{err[2] / ARCSEC:.1f}\" (limit {lim[2] / ARCSEC:.1f}\"); static tilt "
           f"{np.hypot(*s_err[:2]) / ARCSEC:.1f}\", heading {s_err[2] / ARCSEC:.1f}\"")
    assert tilt <= 1.5 * tilt_lim + noise, msg
    assert abs(err[2]) <= 1.5 * abs(lim[2]) + noise, msg
    # the filter's 1-sigma covers its error (the biases' prior is the paper's RMS)
    assert np.all(np.abs(err) < 3 * res.phi_std), msg
    assert 0.5 < res.verdict.nis < 2.0
    # the vertical accelerometer (sensor 1 along -z) is observable: within 3 sigma of truth
    b = res.kalman.accel_bias_mps2[0]
    assert abs(b - rm.SensorErrors.paper().accel_bias[0]) < 3 * res.kalman.accel_bias_std_mps2[
        0]


def test_zero_velocity_updates_also_reach_the_limit(sway_log):
    res = align_log(sway_log, earth=EARTH, method="kf", measurement="velocity")
    err = res.error(sway_log.C_bn[-1])
    lim = _limit(sway_log, sway_log.C_bn[-1])
    assert np.hypot(*err[:2]) <= 1.5 * np.hypot(*lim[:2]) + ARCSEC
    assert abs(err[2]) <= 1.5 * abs(lim[2]) + ARCSEC


def test_static_method_matches_the_analytic_alignment_on_a_still_base():
    log = _log(None, duration_s=60.0)
    res = align_log(log, earth=EARTH, method="static")
    ref = align(log.accel.mean(axis=0), log.gyro.mean(axis=0), earth=EARTH, axes=log.axes)
    assert np.allclose(res.dcm, ref.dcm, atol=1e-14)
    assert res.time_s == pytest.approx(30.0)
    # still: the gyros' body-rate spread is their noise's, and the answer is trusted
    assert res.verdict.trusted and not res.verdict.base_moves
    assert 0.5 < res.verdict.motion_ratio < 2.0


def test_static_method_is_not_trusted_on_a_moving_base(sway_log):
    """On a swaying base the static answer is the mean attitude, thousands of arcsec off the
    attitude at the instant it names: the motion test makes it untrusted, with a warning."""
    with pytest.warns(rm.InconsistentEstimateWarning, match="the base moves during the log"):
        res = align_log(sway_log, earth=EARTH, method="static")
    k = int(np.argmin(np.abs(sway_log.t - res.time_s)))
    assert np.max(np.abs(res.error(sway_log.C_bn[k]))) > 100 * ARCSEC
    assert not res.verdict.trusted and res.verdict.base_moves
    assert res.verdict.motion_ratio > 1e3
    assert res.to_dict()["trusted"] is False


def test_lever_arms_are_compensated():
    """Accelerometers 5 cm from the reference point on a fast sway: compensated, the fused
    increments are those of the reference point itself."""
    motion = MovingBase([Sway("x", 5.0, 2.0), Sway("y", 4.0, 3.0, 30.0), Sway("z", 3.0, 2.5)],
                        centre_m=(0, 0, -1))
    ideal = rm.SensorErrors.ideal(4)
    at_sites = _log(motion, errors=ideal, duration_s=30.0)
    at_ref = _log(motion, errors=ideal, duration_s=30.0, site_radius_m=0.0)
    sites = np.array(at_sites.meta["sites_m"])
    ref = sd.body_increments(Increments(at_ref.t, at_ref.dtheta, at_ref.dvel, at_ref.axes))
    comp = sd.body_increments(Increments.from_log(at_sites))
    np.testing.assert_array_equal(comp.sites_b, sites)
    raw = sd.body_increments(Increments(at_sites.t, at_sites.dtheta, at_sites.dvel,
                                        at_sites.axes))
    # the arrays in place of the Increments give the same fusion
    old = sd.body_increments(at_sites.t, at_sites.dtheta, at_sites.dvel, axes=at_sites.axes,
                             sites_b=sites)
    np.testing.assert_array_equal(old.dvel_b, comp.dvel_b)
    e_comp = np.abs(comp.dvel_b - ref.dvel_b).max()
    e_raw = np.abs(raw.dvel_b - ref.dvel_b).max()
    assert e_comp < 0.02 * e_raw, (e_comp, e_raw)
    # and the accelerometer parity is (nearly) zero again
    V = rm.tetrahedron().V
    assert np.abs(comp.accel_comp @ V.T).max() < 0.02 * np.abs(at_sites.dvel @ V.T).max()


def test_triad_layout_aligns_without_parity():
    lay = rm.triad()
    assert np.array_equal(lay.H, np.eye(3)) and lay.V.shape == (0, 3)
    err = rm.SensorErrors(accel_bias=np.full(3, 1e-4 * 9.8), gyro_bias=np.full(3, 0.01 * DPH),
                          accel_noise=5e-5, gyro_noise=2e-8)
    log = _log(_sway(3.0), errors=err, layout=lay, duration_s=200.0)
    res = align_log(log, earth=EARTH, method="kf")
    e = res.error(log.C_bn[-1])
    lim = _limit(log, log.C_bn[-1])
    assert np.hypot(*e[:2]) <= 1.5 * np.hypot(*lim[:2]) + ARCSEC
    assert abs(e[2]) <= 1.5 * abs(lim[2]) + 2 * ARCSEC
    assert len(res.kalman.measurements) == 3        # no parity rows with 3 sensors


def test_alignment_results_are_reproducible(sway_log):
    a = align_log(sway_log, earth=EARTH, method="kf")
    b = align_log(sway_log, earth=EARTH, method="kf")
    assert np.array_equal(a.dcm, b.dcm) and np.array_equal(a.covariance, b.covariance)


def test_bad_inputs_are_refused():
    log = _log(None, duration_s=5.0)
    with pytest.raises(ConfigurationError, match="at least 10 s"):
        align_log(log, earth=EARTH, method="kf")
    with pytest.raises(ConfigurationError, match="method"):
        align_log(log, earth=EARTH, method="magic")
    with pytest.raises(ConfigurationError, match="pole"):
        align_log(_log(None, duration_s=20.0), earth=rm.Earth.from_degrees(90.0),
                  method="inertial")


def test_kf_nis_far_below_its_range_is_called_pessimistic(tmp_path, capsys):
    """A still 3-sensor log without a gimbal schedule: the filter's displacement noise (its
    1 mm floor) is far above the log's, so the mean NIS is ~100x below its range. That is
    reported as a pessimistic 1-sigma, with the factor, not as a fit; the answer is trusted
    (its errors are smaller than stated)."""
    from rrins_mj.cli import main

    err = rm.SensorErrors(accel_bias=np.full(3, 1e-4 * 9.8), gyro_bias=np.full(3, 0.01 * DPH),
                          accel_noise=5e-5, gyro_noise=2e-8)
    log = _log(None, seed=4, errors=err, layout=rm.triad(), duration_s=120.0)
    res = align_log(log, earth=EARTH, method="kf")
    v = res.verdict
    assert not v.gimbal_schedule and v.nis < 0.02
    assert v.nis_below_range and v.nis_fit == "below" and v.trusted
    assert v.nis_lower == pytest.approx(1 / 3) and v.nis_limit == pytest.approx(3.0)
    assert v.sigma_pessimism == pytest.approx(1 / math.sqrt(v.nis)) and v.sigma_pessimism > 5
    assert "pessimistic" in v.nis_text() and "the model fits" not in v.nis_text()
    d = res.to_dict()
    assert d["nis_fit"] == "below" and d["sigma_pessimism"] == pytest.approx(v.sigma_pessimism)
    # four sensors: the parity rows fit (NIS ~1) and lift the mean into its range, but the
    # displacement rows alone are as far below theirs, and say so
    tet = _log(None, seed=4, duration_s=120.0)
    vt = align_log(tet, earth=EARTH, method="kf").verdict
    assert vt.nis_lower < vt.nis < vt.nis_limit and vt.trusted
    groups = {g[0]: g for g in vt.nis_groups}
    assert set(groups) == {"displacement", "accel parity", "gyro parity"}
    assert groups["displacement"][1] < 0.02 and 0.5 < groups["accel parity"][1] < 2
    assert vt.nis_fit == "below" and vt.nis_groups_below == (groups["displacement"],)
    assert vt.sigma_pessimism == pytest.approx(1 / math.sqrt(groups["displacement"][1]))
    assert "rows below their own range (displacement" in vt.nis_text()
    # an answer with a NIS above its range is not trusted; within it, it fits
    from rrins_mj.estimation.align.result import AlignmentVerdict

    hi = AlignmentVerdict.of_filter(5.0, (0.9, 1.1), 500, gimbal_schedule=False)
    assert hi.nis_fit == "above" and not hi.trusted and hi.sigma_pessimism is None
    ok = AlignmentVerdict.of_filter(1.02, (0.9, 1.1), 500, gimbal_schedule=True)
    assert ok.nis_fit == "fits" and ok.trusted and "the model fits" in ok.nis_text()
    # the command prints the factor and exits 0
    path = tmp_path / "still.npz"
    log.save(path)
    assert main(["align", str(path), "--earth", "paper"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"pessimistic, too large by up to {v.sigma_pessimism:.3g}×" in out


def test_kf_vertical_accel_bias_1sigma_includes_the_gravity_model(tmp_path, capsys):
    """A still log made where gravity is 100 µg above the model's normal gravity: the up
    component of the fused accelerometer bias takes the whole difference. Taken as exact
    (``gravity_std=0``, as before), its 1-sigma is 0.05 µg and the error ~2000 sigma; with the
    default 30 µg gravity 1-sigma the error is within 4 sigma, and the verdict says the log
    does not tell the gravity from the bias."""
    g = EARTH.gravity
    site = rm.Earth(latitude=EARTH.latitude, gravity=g * (1 + 100e-6), rate=EARTH.rate)
    log = rm.kinematic_log(None, duration_s=120.0, earth=site, errors=rm.SensorErrors.paper(),
                           rng=4, attitude_deg=(1.0, 2.0, 30.0))
    up = (log.C_bn[-1] @ np.linalg.pinv(log.axes))[2]         # C_bn H^+, up row
    b_true = np.asarray(log.meta["errors"]["accel_bias"])

    def z_up(res):
        k = res.kalman
        P = k.bias_covariance_si[:4, :4]
        return float(up @ (k.accel_bias_mps2 - b_true)) / math.sqrt(float(up @ P @ up))

    exact = align_log(log, earth=EARTH, method="kf", gravity_std=0.0)
    assert abs(z_up(exact)) > 100
    res = align_log(log, earth=EARTH, method="kf")
    assert abs(z_up(res)) < 4
    k, v = res.kalman, res.verdict
    assert k.gravity_std_mps2 == pytest.approx(30e-6 * 9.80665)
    assert k.gravity_error_std_mps2 > 0.5 * k.gravity_std_mps2      # not told from the bias
    assert v.gravity_z is None and not v.gravity_off and v.trusted
    assert "does not tell it from the vertical accelerometer bias" in v.gravity_text()
    assert "gravity magnitude 1σ 30 µg" in res.covariance_note
    with pytest.raises(ConfigurationError, match="gravity_std"):
        align_log(log, earth=EARTH, method="kf", gravity_std=-1.0)
    from rrins_mj.cli import main

    path = tmp_path / "g.npz"
    log.save(path)

    def run(*argv):
        try:
            return main(["align", str(path), "--earth", "paper", *argv])
        except SystemExit as exc:
            return exc.code

    assert run("--gravity-std-ug", "-1") == 2
    assert "--gravity-std-ug" in capsys.readouterr().err
    assert run("--gravity-std-ug", "0") == 0
    assert "gravity taken as exact" in " ".join(capsys.readouterr().out.split())


def test_a_braked_stop_that_settles_by_a_microradian_is_not_a_gimbal_schedule():
    """A still log whose encoders settle by 1 µrad (a braked stop on a base that sways), or
    carry 3 arcsec of white reading noise, holds one attitude: the static method aligns it,
    the inertial one is not flagged, the Kalman filter does not take it for a schedule. The
    decision rests on the encoders' noise (20 of their 1-sigmas, at least 1 arcsec), not on a
    fixed 1 µrad; a schedule that turns by degrees is one."""
    from dataclasses import replace

    from rrins_mj.estimation.align.moving import gimbal_schedule, log_encoder_std

    base = _log(None, seed=3, duration_s=60.0, lever_m=(0.0, 0.0, 0.0))
    t = base.t
    settle = base.encoder + 1.2e-6 * np.exp(-t / 2.0)[:, None] * np.array([1.0, -0.5, 0.7])
    noisy = base.encoder + np.random.default_rng(1).standard_normal(base.encoder.shape) \
        * 3 * ARCSEC
    for enc in (settle, noisy):
        log = replace(base, encoder=enc)
        assert np.ptp(enc, axis=0).max() > 1e-6
        assert not gimbal_schedule(log)
        res = align_log(log, earth=EARTH, method="static")          # not refused
        assert res.verdict.trusted
        with warnings.catch_warnings():
            warnings.simplefilter("error", rm.InconsistentEstimateWarning)
            assert align_log(log, earth=EARTH, method="inertial").verdict.trusted
        kf = align_log(log, earth=EARTH, method="kf")
        assert not kf.verdict.gimbal_schedule and kf.kalman.moving_blocks is None
    sigma, src = log_encoder_std(replace(base, encoder=noisy))
    assert sigma == pytest.approx(3 * ARCSEC, rel=0.1) and "scatter" in src
    assert log_encoder_std(base) == (pytest.approx(ARCSEC), "assumed 1 arcsec")
    # the noise and quantisation a simulated log states ([gimbal] of its scenario)
    stated = {"gimbal": {"encoder_noise_arcsec": [0.0, 5.0, 0.0],
                         "encoder_quantum_arcsec": [0.0, 0.0, 24.0]}}
    quiet = replace(base, meta={**base.meta, "scenario": stated})
    sigma, src = log_encoder_std(quiet)
    assert sigma == pytest.approx(24 * ARCSEC / math.sqrt(12)) and "stated" in src
    # 100 arcsec peak to peak: a turn for a 1 arcsec encoder, not for one of 6.9 arcsec
    wobble = base.encoder + 50 * ARCSEC * np.sin(t / 3.0)[:, None] * [0, 1, 0]
    assert gimbal_schedule(replace(base, encoder=wobble))
    assert not gimbal_schedule(replace(quiet, encoder=wobble))
    # a turn of a degree in the middle of the log is a schedule, noise or not
    turn = base.encoder + np.where(t > 30.0, math.radians(1.0), 0.0)[:, None] * [1, 0, 0]
    assert gimbal_schedule(replace(base, encoder=turn))
    assert gimbal_schedule(replace(base, encoder=turn + noisy - base.encoder))
