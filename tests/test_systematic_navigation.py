"""The systematic calibration before navigation: scale factors and misalignments estimated on
a calibration schedule and corrected in the navigation readings."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from rrins_mj.io.calibration_file import correct_readings
from rrins_mj.io.scenario import load_scenario
from rrins_mj.sim.simulate import apply_errors, simulate_ideal
from rrins_mj.studies.calibrations import CALIBRATIONS
from rrins_mj.studies.drift import scale_misalignment_errors
from rrins_mj.studies.systematic import schedule_scenario, systematic_correction

SC = load_scenario("examples/paper-group-1.toml")


def test_schedule_scenario_is_the_gimbal_table():
    s = schedule_scenario(SC)
    assert len(s.stops) == 19 and s.stops[0].dwell_s == 70.0 and s.stops[1].dwell_s == 20.0
    assert s.layout is SC.layout and s.earth is SC.earth


def test_correction_recovers_the_scale_factors_and_inverts_them():
    """The paper's two stops cannot calibrate: the gimbal-19 table runs with the run's errors
    and generator; its estimate is the injected scale factors within 0.1 ppm, and a corrected
    reading of the true axes is the nominal reading."""
    errors = scale_misalignment_errors(SC.errors)
    log = apply_errors(simulate_ideal(SC), np.random.default_rng(0), errors=errors)
    with warnings.catch_warnings():       # the paper's 5 µg noise: the verdict trusts it
        warnings.filterwarnings("error", message="the systematic calibration is not to be")
        cal = systematic_correction(log, SC, errors=errors, rng=np.random.default_rng(1))
    np.testing.assert_allclose(cal.gyro_scale, errors.gyro_scale, atol=0.1e-6)
    np.testing.assert_allclose(cal.accel_scale, errors.accel_scale, atol=0.2e-6)
    np.testing.assert_allclose(cal.gyro_bias, errors.gyro_bias, atol=0.01 * np.pi / 180 / 3600)
    v = np.array([[0.3, -0.2, 9.8]])
    y = (1 + cal.accel_scale) * (v @ cal.accel_axes.T) + cal.accel_bias
    np.testing.assert_allclose(correct_readings(y, cal, "accel"), v @ SC.layout.H.T,
                               atol=1e-12)


def test_navigate_systematic_one_hour_four_position(tmp_path, capsys):
    """1 h of 4-position modulation with 100 ppm scale factors and 20 arcsec misalignments:
    the systematic calibration leaves a few metres (the bias-only error set's figure), the
    joint bias calibration hundreds."""
    from rrins_mj.cli import main

    res = {}
    for cal in ("systematic", "joint"):
        out = tmp_path / f"{cal}.json"
        rc = main(["navigate", "examples/paper-group-1.toml", "--duration-s", "3600",
                   "--modulation", "4-position", "--calibration", cal, "--errors",
                   "scale-misalignment", "--seed", "0", "--every-s", "600", "--json", str(out)])
        assert rc == 0
        pe = np.asarray(json.loads(out.read_text())["pos_err_m"])[0, -1]
        res[cal] = float(np.hypot(pe[0], pe[1]))
    assert res["systematic"] < 10.0, res
    assert res["joint"] > 100.0, res


def test_systematic_is_a_registered_choice(capsys):
    from rrins_mj.cli import main

    assert CALIBRATIONS["systematic"].correction is not None
    with pytest.raises(SystemExit):
        main(["navigate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "systematic: scale factors, misalignments and biases" in text


def test_a_calibration_schedule_calibrates_on_its_own_stops():
    """The example's gimbal-19 stops determine every parameter: the table is not simulated
    again, and the estimate is the injected scale factors."""
    sc = load_scenario("examples/systematic-calibration.toml")
    log = apply_errors(simulate_ideal(sc), np.random.default_rng(3))
    shared: dict = {}
    cal = systematic_correction(log, sc, errors=sc.errors, rng=np.random.default_rng(4),
                                shared=shared)
    assert shared == {}
    np.testing.assert_allclose(cal.gyro_scale, sc.errors.gyro_scale, atol=4e-6)
    np.testing.assert_allclose(cal.accel_scale, sc.errors.accel_scale, atol=4e-6)


def test_the_seed_fixes_the_systematic_run():
    from rrins_mj.studies.drift import drift_runs

    def once(seed: int) -> np.ndarray:
        with warnings.catch_warnings():
            warnings.filterwarnings("error", message="the systematic calibration is not to be")
            r = drift_runs(SC, duration_s=20.0, modulations=("4-position",),
                           calibrations=("systematic",), seed=seed,
                           error_set="scale-misalignment", every_s=5.0)
        return np.asarray(r["4-position/systematic"]["pos_err_m"])

    a, b, c = once(5), once(5), once(6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
