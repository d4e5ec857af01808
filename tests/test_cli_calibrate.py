"""`rrins-mj calibrate` end to end: the example scenario through MuJoCo, calibrated, every
parameter within 5 sigma of what the scenario injected, trusted; its JSON and TOML; a bad
input gives one line and exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rrins_mj.cli import main
from rrins_mj.core.units import ARCSEC, DPH, PPM, UG
from rrins_mj.estimation.calib import CalibParams
from rrins_mj.io.calibration_file import read_calibration
from rrins_mj.io.imu_files import write_imu_csv
from rrins_mj.io.log import ImuLog
from rrins_mj.sensors.errors import SensorErrors

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "systematic-calibration.toml"


@pytest.fixture(scope="module")
def cal_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal")
    assert main(["simulate", str(EXAMPLE), "--out", str(out), "--quiet"]) == 0
    return out / "log.npz"


def _truth(log: ImuLog) -> CalibParams:
    return CalibParams.from_sensor_errors(SensorErrors.from_dict(log.meta["errors"]),
                                          np.asarray(log.axes))


def _z_scores(doc: dict, truth: CalibParams) -> np.ndarray:
    """(estimate - truth) / 1-sigma of every parameter of the JSON."""
    z = []
    for kind, bias_key, unit in (("gyro", "bias_dph", DPH), ("accel", "bias_ug", UG)):
        t_scale = getattr(truth, f"{kind}_scale") / PPM
        t_mis = getattr(truth, f"{kind}_misalignment") / ARCSEC
        t_bias = getattr(truth, f"{kind}_bias") / unit
        for i, r in enumerate(doc[kind]):
            z.append((r["scale_ppm"] - t_scale[i]) / r["scale_ppm_std"])
            z.extend((np.array(r["misalignment_arcsec"]) - t_mis[i])
                     / np.array(r["misalignment_arcsec_std"]))
            z.append((r[bias_key] - t_bias[i]) / r[f"{bias_key}_std"])
    return np.array(z)


def test_mujoco_calibration_is_within_5_sigma_and_trusted(cal_log, tmp_path, capsys):
    js, toml = tmp_path / "cal.json", tmp_path / "cal.toml"
    assert main(["calibrate", str(cal_log), "--json", str(js), "--out", str(toml)]) == 0
    out = capsys.readouterr().out
    assert "trusted" in out and "NOT TO BE TRUSTED" not in out
    assert "assumes: the gimbal's joint axes and encoder zeros exact" in out
    doc = json.loads(js.read_text())
    assert "encoder zeros exact" in doc["assumes"]
    assert doc["trusted"] is True and doc["method"] == "encoder" and "inner frame" in doc["frame"]
    assert doc["time_s"] > 400 and len(doc["gyro"]) == 4 and doc["gyro"][0]["sensor"] == 1
    # every file has the same fields: the full model's terms null where not fitted
    assert doc["time_offset_ms"] is None and doc["time_offset_ms_std"] is None
    assert all(r["lever_arm_mm"] is None and r["quadratic_ug_per_g2"] is None
               for r in doc["accel"])
    log = ImuLog.load(cal_log)
    z = _z_scores(doc, _truth(log))
    assert z.size == 2 * 4 * 4 and np.abs(z).max() < 5, z
    np.testing.assert_allclose(sorted(np.abs(z)), sorted(np.abs(list(doc["truth_z"].values()))),
                               rtol=1e-9)
    assert "truth (simulated log): the 32 estimates are within" in out
    # the true axes: the nominal ones turned by the misalignment (a few arcsec)
    H = np.asarray(log.axes)
    for kind in ("gyro", "accel"):
        A = np.array([r["axis_b"] for r in doc[kind]])
        np.testing.assert_allclose(np.linalg.norm(A, axis=1), 1.0, atol=1e-12)
        assert np.degrees(np.arccos(np.clip(np.sum(A * H, axis=1), -1, 1))).max() * 3600 < 60
    cal = read_calibration(toml)
    np.testing.assert_allclose(cal.gyro_scale / PPM, [r["scale_ppm"] for r in doc["gyro"]])
    np.testing.assert_allclose(cal.accel_bias / UG, [r["bias_ug"] for r in doc["accel"]])
    np.testing.assert_allclose(cal.gyro_axes, [r["axis_b"] for r in doc["gyro"]])


def test_a_recorded_csv_log_gives_the_same_calibration(cal_log, tmp_path, capsys):
    csv = write_imu_csv(ImuLog.load(cal_log), tmp_path / "cal.csv")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["calibrate", str(cal_log), "--json", str(a)]) == 0
    assert main(["calibrate", str(csv), "--json", str(b)]) == 0
    capsys.readouterr()
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert db["truth_z"] is None                         # a recorded log states no truth
    for kind in ("gyro", "accel"):
        for ra, rb in zip(da[kind], db[kind], strict=True):
            assert rb["scale_ppm"] == pytest.approx(ra["scale_ppm"], abs=1e-3 * ra["scale_ppm_std"])


def test_the_full_model_fits_a_quadratic_and_the_bias_model_is_untrusted(cal_log, tmp_path,
                                                                         capsys):
    js = tmp_path / "full.json"
    assert main(["calibrate", str(cal_log), "--model", "full", "--json", str(js)]) == 0
    # simulated under implicitfast: the lever arms carry a caution
    assert "implicitfast integrator" in capsys.readouterr().out
    doc = json.loads(js.read_text())
    q = np.array([[r["quadratic_ug_per_g2"], r["quadratic_ug_per_g2_std"]] for r in doc["accel"]])
    assert np.all(np.abs(q[:, 0]) < 5 * q[:, 1])         # the simulator has no such term
    assert main(["calibrate", str(cal_log), "--model", "bias"]) == 1
    captured = capsys.readouterr()
    assert "NOT TO BE TRUSTED" in captured.out and "exit status 1" in captured.err


def test_bad_inputs_give_one_line_and_exit_2(cal_log, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(tmp_path / "missing.npz")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err
    # two stops of a level base cannot determine the parameters
    g1 = tmp_path / "g1"
    assert main(["simulate", str(ROOT / "examples" / "paper-group-1.toml"), "--out", str(g1),
                 "--quiet"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(g1 / "log.npz")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("rrins-mj: error:") and err.count("\n") == 1
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(cal_log), "--encoder-sigma-arcsec", "-1"])
    assert exc.value.code == 2


def test_a_calibration_file_corrects_the_log_for_estimate_and_align(cal_log, tmp_path,
                                                                    capsys):
    """The example's scale factors and misalignments leave the bias estimate and the
    alignment untrusted; corrected with its own calibration, both are trusted and the bias
    estimate is within 4 sigma of the residual truth."""
    toml = tmp_path / "cal.toml"
    assert main(["calibrate", str(cal_log), "--out", str(toml)]) == 0
    assert main(["estimate", str(cal_log)]) == 1
    js = tmp_path / "est.json"
    assert main(["estimate", str(cal_log), "--calibration-file", str(toml), "--json",
                 str(js)]) == 0
    rows = json.loads(js.read_text())["methods"]["joint"]["rows"]
    assert all(abs(r["error"]) < 4 * r["sigma"] for r in rows), rows
    assert main(["align", str(cal_log)]) == 1
    assert main(["align", str(cal_log), "--calibration-file", str(toml)]) == 0
    capsys.readouterr()


def test_applying_a_calibration_inverts_the_forward_model(cal_log, tmp_path, capsys):
    from rrins_mj.estimation.calib import calibrate
    from rrins_mj.estimation.calib.log_data import calib_data_from_log
    from rrins_mj.estimation.calib.report import model_options
    from rrins_mj.io.calibration_file import apply_calibration

    toml = tmp_path / "cal.toml"
    assert main(["calibrate", str(cal_log), "--model", "full", "--out", str(toml)]) == 0
    capsys.readouterr()
    cal = read_calibration(toml)
    log = apply_calibration(ImuLog.load(cal_log), cal)
    res = calibrate(calib_data_from_log(log, log.earth), model_options("full"))
    lay = res.layout
    z = np.abs(res.x / np.where(res.std > 0, res.std, 1.0))
    # nothing left to calibrate but the reported terms (which, left in the readings, go
    # through the inverse forward model too: below 1 % of a bound on the others)
    for group, sl in lay.slices.items():
        if group not in ("accel lever arm", "time offset", "base attitude"):
            assert z[sl].max() < 0.02, group
    # the lever arms and the time offset are reported, not applied: still there, the same
    np.testing.assert_allclose(res.x[lay.slices["accel lever arm"]] / 1e-3,
                               np.ravel(cal.meta["accel_sites_mm"]), atol=0.05)
    assert abs(res.x[lay.slices["time offset"]][0] / 1e-3
               - cal.meta["accel_time_offset_ms"]) < 0.01
    wrong = tmp_path / "triad.toml"
    wrong.write_text(toml.read_text().replace("[0.0, 0.0, -1.0]", "[0.0, 0.0, 1.0]"))
    with pytest.raises(SystemExit) as exc:
        main(["estimate", str(cal_log), "--calibration-file", str(wrong)])
    assert exc.value.code == 2 and "other sensing axes" in capsys.readouterr().err


def test_navigate_with_the_calibration_file(cal_log, tmp_path, capsys):
    """Rotation modulation turns the example's 100 ppm gyro scale factors into drift (40 km
    in an hour with dual-axis-8); its calibration takes them out (0.5 km)."""
    toml = tmp_path / "cal.toml"
    assert main(["calibrate", str(cal_log), "--out", str(toml)]) == 0
    err = {}
    for label, extra in (("raw", []), ("calibrated", ["--calibration-file", str(toml)])):
        js = tmp_path / f"{label}.json"
        assert main(["navigate", str(EXAMPLE), "--duration-s", "1200", "--modulation",
                     "dual-axis-8", "--calibration", "joint", "--json", str(js), *extra]) == 0
        doc = json.loads(js.read_text())
        err[label] = doc["summary"][-1]["mean_m"]
    capsys.readouterr()
    assert err["calibrated"] < 0.1 * err["raw"], err
    with pytest.raises(SystemExit) as exc:
        main(["navigate", str(ROOT / "examples" / "dodecahedron.toml"), "--duration-s", "60",
              "--calibration-file", str(toml)])
    assert exc.value.code == 2


def test_the_encoder_bound_comes_from_the_log_unless_given(cal_log, tmp_path, capsys):
    """The example states exact encoders (no [gimbal] table): the bound is 0 from the log;
    the option overrides it; a slew with a dropout is refused in one line, exit 2, and the
    stops alone still calibrate."""
    out = tmp_path / "c.json"
    main(["calibrate", str(cal_log), "--json", str(out)])
    text = capsys.readouterr().out
    assert "encoder bound: 0 arcsec per stop and axis (the log's scenario: exact encoders" \
        in " ".join(text.split())
    doc = json.loads(out.read_text())
    assert doc["encoder_sigma_arcsec"] == 0.0
    main(["calibrate", str(cal_log), "--encoder-sigma-arcsec", "0.5"])
    assert "encoder bound: 0.5 arcsec per stop and axis (--encoder-sigma-arcsec" in \
        " ".join(capsys.readouterr().out.split())
    log = ImuLog.load(cal_log)
    lab, stop = log.label, log.stop_index
    i = int(np.flatnonzero((lab != 2) & (stop == 5))[100])    # inside the slew to stop 6
    dtheta = log.dtheta.copy()
    dtheta[i] = np.nan
    keys = ("t", "gyro", "accel", "dvel", "encoder", "C_bn", "label", "stop_index",
            "slew_time_s", "settle_time_s", "meta")
    bad = ImuLog(dtheta=dtheta, **{k: getattr(log, k) for k in keys}).save(tmp_path / "d.npz")
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(bad)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "slew from stop 5 to 6" in err and "--stops-only" in err
    assert main(["calibrate", str(bad), "--stops-only"]) == 0
    assert "19 stops, 0 measured slews" in " ".join(capsys.readouterr().out.split())
