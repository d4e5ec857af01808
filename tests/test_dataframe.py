"""Tabular results: the pandas DataFrames (optional extra) and the notebook's HTML tables."""

import builtins
import dataclasses

import numpy as np
import pytest

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_to_dcm
from rrins_mj.core.tables import html_table
from rrins_mj.core.units import DPH, UG
from rrins_mj.estimation.bias import BiasEstimate
from rrins_mj.estimation.calib import CalibOptions, CalibParams, calibrate
from rrins_mj.estimation.nav.navigation import navigate
from rrins_mj.io.imu_files import write_imu_csv
from rrins_mj.io.log import ImuLog
from rrins_mj.io.resources import examples_dir
from rrins_mj.io.scenario import load_scenario
from rrins_mj.motion.calib_schedule import get_calib_schedule
from rrins_mj.sim.calibration import CalibNoise, schedule_data
from rrins_mj.studies.campaign_result import CampaignResult

EARTH = Earth.wgs84(45.0)


def _log(N=30, n=4, seed=3):
    rng = np.random.default_rng(seed)
    dt = 0.01
    gyro, accel = rng.normal(0, 1e-3, (N, n)), rng.normal(0, 9.8, (N, n))
    stop = np.repeat([0, 1], N // 2).astype(np.int16)
    label = np.tile(np.repeat(np.array([0, 1, 2], np.int8), N // 6), 2)
    return ImuLog(t=dt * np.arange(1, N + 1), gyro=gyro, accel=accel, dtheta=gyro * dt,
                  dvel=accel * dt, encoder=rng.uniform(-3, 3, (N, 3)),
                  C_bn=np.broadcast_to(np.eye(3), (N, 3, 3)).copy(), label=label,
                  stop_index=stop, slew_time_s=np.array([1.0, 2.0]),
                  settle_time_s=np.array([0.5, 0.5]), meta={"imu_rate_hz": 1 / dt})


def _bias():
    rng = np.random.default_rng(5)
    A = rng.normal(size=(8, 8))
    return BiasEstimate(accel=rng.normal(0, 100, 4) * UG, gyro=rng.normal(0, 0.01, 4) * DPH,
                        covariance=A @ A.T * 1e-12, method="joint")


@pytest.fixture(scope="module")
def calib():
    data = schedule_data(get_calib_schedule("19-position"), truth=CalibParams.zeros(4), earth=EARTH,
                         layout="tetrahedron",
                         start=attitude_to_dcm(0.0, 0.0, 0.2), noise=CalibNoise(),
                         rng=np.random.default_rng(7))
    return calibrate(data, CalibOptions())


def test_html_table_escapes_its_cells():
    out = html_table(("a<b",), [("x&y",)], caption="c>d")
    assert "a&lt;b" in out and "x&amp;y" in out and "<caption>c&gt;d</caption>" in out
    assert out.count("<tr>") == 2


def test_bias_html_shows_the_values_and_the_verdict():
    est = _bias()
    out = est._repr_html_()
    sd = est.stds
    for i in range(4):
        assert f"{est.accel[i] / UG:.3f}" in out and f"{est.gyro[i] / DPH:.5f}" in out
        assert f"{sd[4 + i] / DPH:.3g}" in out
    assert out.count("<tr>") == 5 and est.verdict() in out
    bare = BiasEstimate(accel=est.accel, gyro=est.gyro)._repr_html_()
    assert "nan" not in bare and bare.count("<td>–</td>") == 8


def test_calibration_html_shows_every_parameter(calib):
    out = calib._repr_html_()
    u = calib.layout.edge_units()
    assert out.count("<tr>") == 1 + calib.layout.size
    for name, v, unit in zip(calib.layout.names(), calib.x / u, calib.unit_labels(),
                             strict=True):
        assert name in out and f"{v:.4f}" in out and unit in out
    assert ("consistent" if bool(calib.ok) else "NOT TO BE TRUSTED") in out


def test_a_missing_pandas_is_one_line_saying_how_to_install_it(monkeypatch, calib):
    real = builtins.__import__

    def no_pandas(name, *args, **kw):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError(name)
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    for obj in (_log(), _bias(), calib):
        with pytest.raises(ConfigurationError) as err:
            obj.to_dataframe()
        msg = str(err.value)
        assert "\n" not in msg and "pip install 'rrins-mj[pandas]'" in msg


# ------------------------------------------------------------------ with pandas
def test_log_frame_is_the_csv_frame(tmp_path):
    pd = pytest.importorskip("pandas")
    log = _log()
    for kind, (g, a) in (("increments", (log.dtheta, log.dvel)),
                         ("rates", (log.gyro, log.accel))):
        df = log.to_dataframe(kind)
        assert df.shape == (30, 1 + 8 + 2 + 3)
        assert list(df.columns[:3]) == ["t_s", "gyro_1", "gyro_2"]
        np.testing.assert_array_equal(df[[f"gyro_{i}" for i in range(1, 5)]].to_numpy(), g)
        np.testing.assert_array_equal(df[[f"accel_{i}" for i in range(1, 5)]].to_numpy(), a)
        np.testing.assert_array_equal(df["stop"], log.stop_index + 1)
        np.testing.assert_array_equal(df["label"], log.label)
        np.testing.assert_array_equal(
            df[["encoder_outer", "encoder_middle", "encoder_inner"]].to_numpy(), log.encoder)
        assert df.attrs["kind"] == kind and df.attrs["units"]["gyro_1"] == g_unit(kind)
        csv = pd.read_csv(write_imu_csv(log, tmp_path / f"{kind}.csv", kind=kind), comment="#")
        assert list(csv.columns) == list(df.columns)
        np.testing.assert_array_equal(csv.to_numpy(float), df.to_numpy(float))
    with pytest.raises(ConfigurationError, match="increments or rates"):
        log.to_dataframe("volts")


def g_unit(kind):
    return "rad" if kind == "increments" else "rad/s"


def test_bias_frame_has_one_row_per_sensor():
    pytest.importorskip("pandas")
    est = _bias()
    df = est.to_dataframe()
    assert df.shape == (4, 9) and list(df["sensor"]) == [1, 2, 3, 4]
    np.testing.assert_allclose(df["accel_ug"], est.accel / UG, rtol=1e-15)
    np.testing.assert_array_equal(df["gyro_radps"], est.gyro)
    np.testing.assert_array_equal(df[["std_accel_mps2", "std_gyro_radps"]].to_numpy().T.ravel(),
                                  est.stds)
    assert df.attrs["method"] == "joint" and df.attrs["trusted"] is est.trusted
    no_cov = BiasEstimate(accel=est.accel, gyro=est.gyro).to_dataframe()
    assert no_cov["std_gyro_dph"].isna().all() and not no_cov["gyro_dph"].isna().any()


def test_calibration_frame_has_one_row_per_parameter(calib):
    pytest.importorskip("pandas")
    df = calib.to_dataframe()
    u = calib.layout.edge_units()
    assert df.shape == (calib.layout.size, 4)
    assert list(df.columns) == ["name", "value", "std", "unit"]
    assert list(df["name"]) == calib.layout.names()
    np.testing.assert_allclose(df["value"], calib.x / u, rtol=1e-15)
    np.testing.assert_allclose(df["std"], calib.std / u, rtol=1e-15)
    d = calib.to_dict()["parameters"]
    np.testing.assert_allclose(df["value"], [p["value"] for p in d], rtol=1e-15)
    assert df.attrs["ok"] == bool(calib.ok) and df.attrs["dof"] == calib.dof
    two = dataclasses.replace(calib, x=np.stack([calib.x, calib.x]))
    with pytest.raises(ConfigurationError, match="one data set"):
        two.to_dataframe()


def test_campaign_frame_has_one_row_per_run():
    pytest.importorskip("pandas")
    recs = [{"run": i, "values": {"joint.accel_err_ug.1": 1.5 * i}, "elapsed_s": 0.1 * i,
             "cpu_s": 0.2} for i in range(3)]
    res = CampaignResult(scenario=load_scenario(examples_dir() / "six-stop.toml"), runs=3,
                         records=recs, values={"joint.accel_err_ug.1": np.array([0.0, 1.5, 3.0]),
                                               "joint.unobservable": np.zeros(3)}, summary={})
    df = res.to_dataframe()
    assert df.shape == (3, 5)
    assert list(df.columns) == ["run", "elapsed_s", "cpu_s", "joint.accel_err_ug.1",
                                "joint.unobservable"]
    np.testing.assert_array_equal(df["joint.accel_err_ug.1"], [0.0, 1.5, 3.0])
    np.testing.assert_array_equal(df["run"], [0, 1, 2])


def test_navigation_frame_has_the_errors_in_enu():
    pytest.importorskip("pandas")
    rate, T = 10.0, 60.0
    N = int(rate * T)
    C0 = attitude_to_dcm(0.1, -0.2, 1.0)
    dth = np.broadcast_to(C0.T @ EARTH.omega_ie_n / rate + 1e-7, (N, 3))
    dv = np.broadcast_to(C0.T @ EARTH.f_n / rate, (N, 3))
    sol = navigate(np.arange(1, N + 1) / rate, dth, dv, earth=EARTH, dcm_bn0=C0)
    truth = (EARTH.latitude, 0.0, 0.0)
    df = sol.to_dataframe(position_true=truth, vel_n_true=(0.0, 0.0, 0.0))
    assert len(df) == sol.t.size and df.attrs["frame"] == "ENU"
    np.testing.assert_array_equal(df["t_s"], sol.t)
    np.testing.assert_array_equal(df[["pos_err_n_E_m", "pos_err_n_N_m", "pos_err_n_U_m"]],
                                  sol.position_error_n(*truth))
    np.testing.assert_array_equal(df[["vel_err_n_E_mps", "vel_err_n_N_mps", "vel_err_n_U_mps"]],
                                  sol.vel_n)
    np.testing.assert_array_equal(df["vel_n_N_mps"], sol.vel_n[:, 1])
    assert "pos_err_n_E_m" not in sol.to_dataframe().columns


# ------------------------------------------------------------------ notebook HTML of results
def _cells(out):
    """The text of every cell of an HTML table (header and body)."""
    import re
    return re.findall(r"<t[dh]>(.*?)</t[dh]>", out)


def test_alignment_html_shows_each_stop_and_its_predicted_error():
    from rrins_mj.core.units import ARCSEC
    from rrins_mj.estimation.align.alignment import Alignment
    att = np.radians([[1.0, -2.0, 30.0], [5.0, 10.0, 200.0]])
    dcm = np.stack([attitude_to_dcm(*a) for a in att])
    P = np.stack([np.diag([4.0, 9.0, 400.0]) * ARCSEC**2] * 2)
    al = Alignment(dcm=dcm, roll=att[:, 0], pitch=att[:, 1], heading=att[:, 2], dcm_raw=dcm,
                   predicted_error=P, sensors=(0, 1, 3))
    out, cells = al._repr_html_(), _cells(al._repr_html_())
    assert out.count("<tr>") == 3 and "sensors 1, 2, 4" in out and "1σ predicted" in out
    for k in range(2):
        assert {f"{np.degrees(att[k, 0]):.4f}", f"{np.degrees(att[k, 2]):.4f}"} <= set(cells)
    assert {"2", "3", "20"} <= set(cells)
    bare = Alignment(dcm=dcm[0], roll=att[0, 0], pitch=att[0, 1], heading=att[0, 2],
                     dcm_raw=dcm[0])._repr_html_()
    assert "not stated" in bare and bare.count("<td>–</td>") == 4    # no stop, no 1σ


def test_moving_alignment_html_shows_the_attitude_and_the_verdict():
    from rrins_mj.estimation.align.result import AlignmentVerdict, MovingAlignment
    C = attitude_to_dcm(*np.radians([2.0, -3.0, 45.0]))
    res = MovingAlignment(method="kf", time_s=120.0, dcm=C, covariance=np.eye(3) * 1e-8,
                          history_t=np.zeros(1), history_dcm=C[None], history_std=np.zeros((1, 3)),
                          verdict=AlignmentVerdict(trusted=False), covariance_note="a <note>")
    out = res._repr_html_()
    d = res.to_dict()
    assert "NOT TO BE TRUSTED" in out and "t = 120 s" in out and "a &lt;note&gt;" in out
    for key in ("roll_deg", "pitch_deg", "heading_deg"):
        assert f"{d[key]:.4f}" in _cells(out)
    assert f"{np.degrees(1e-4):.3g}" in _cells(out)
    ok = dataclasses.replace(res, verdict=AlignmentVerdict(trusted=True))._repr_html_()
    assert ": trusted" in ok and "NOT" not in ok


def test_navigation_html_shows_the_end_state_and_that_it_has_no_covariance():
    rate, N = 10.0, 100
    C0 = attitude_to_dcm(0.1, -0.2, 1.0)
    dth = np.broadcast_to(C0.T @ EARTH.omega_ie_n / rate + 1e-6, (N, 3))
    dv = np.broadcast_to(C0.T @ EARTH.f_n / rate, (N, 3))
    sol = navigate(np.arange(1, N + 1) / rate, dth, dv, earth=EARTH, dcm_bn0=C0)
    out = sol._repr_html_()
    moved = sol.position_error_n(sol.latitude[0], sol.longitude[0], sol.height_m[0])[-1]
    assert ", ".join(f"{v:.4g}" for v in moved) in out
    assert ", ".join(f"{v:.4g}" for v in sol.vel_n[-1]) in out
    assert f"{np.degrees(sol.latitude[-1]):.7f}" in out and "no covariance" in out
    assert f"{sol.t.size - 1} blocks" in out


def test_campaign_html_shows_the_bias_errors_and_their_spread():
    s = {"mean": 0.5, "std": 2.0, "rms": 2.06, "crlb": 2.1, "rms_over_crlb": 0.981}
    res = CampaignResult(scenario=load_scenario(examples_dir() / "six-stop.toml"), runs=50,
                         records=[{"run": i, "values": {}} for i in range(50)], values={},
                         summary={"joint.accel_err_ug.1": s, "joint.gyro_err_dph.1":
                                  {**s, "crlb": None, "rms_over_crlb": None},
                                  "joint.unobservable": {"mean": 0.04}})
    out = res._repr_html_()
    cells = _cells(out)
    assert ["joint", "accel1", "+0.5000", "2.0000", "2.0600", "2.1000", "0.981"] == cells[7:14]
    assert cells[14:21] == ["joint", "gyro1", "+5.000e-01", "2.000e+00", "2.060e+00", "–", "–"]
    assert "4.0 % of the runs" in out and "50 runs" in out and "±10 %" in out
    text = res.table()              # the text summary reads the same rows
    assert "accel1" in text and "+0.5000" in text and "0.981" in text


def test_fault_report_html_shows_each_kind_and_the_verdict():
    from rrins_mj.estimation.fdi.detect import FaultReport, KindReport
    stat = np.array([0.1, 50.0, 3.0])
    acc = KindReport(kind="accel", detected=True, first_alarm_index=1, first_alarm_time=0.02,
                     statistic=stat, index=np.arange(3), threshold=24.5, isolated=2,
                     isolable=True, size=5e-5 * 9.80665, dropout_by_sensor=np.zeros(6, int))
    gyr = KindReport(kind="gyro", detected=False, first_alarm_index=None, first_alarm_time=None,
                     statistic=stat / 100, index=np.arange(3), threshold=24.5,
                     dropout_by_sensor=np.array([0, 0, 0, 0, 7, 0]))
    rep = FaultReport(accel=acc, gyro=gyr, method="glr", false_alarm=1e-6, window=100,
                      rate_hz=100.0, layout_name="dodecahedron")
    out = rep._repr_html_()
    cells = _cells(out)
    assert "fault detected: accel sensor 3" in out and "1 s window" in out
    assert cells[7:14] == ["accel", "yes", "0.020", "3", f"{5e-5 * 9.80665 / UG:+.4g} µg",
                           "50 / 24.5", "none"]
    assert cells[14:] == ["gyro", "no", "–", "–", "–", "0.5 / 24.5", "5"]
    quiet = dataclasses.replace(rep, accel=dataclasses.replace(acc, detected=False))
    assert "no fault detected" in quiet._repr_html_()


def test_log_html_summarises_sensors_rate_duration_and_stops():
    log = _log()
    out = log._repr_html_()
    cells = _cells(out)
    assert "4 gyros and 4 accelerometers (axes not stated)" in cells
    assert {"100 Hz", "30", "0.3 s", "2", "still", "none"} <= set(cells)
    dwell = np.bincount(log.stop_index[log.label == 2], minlength=2) / 100.0
    stops = cells[cells.index("dwell, s") + 1:]
    assert stops == ["1", "1.000", "0.500", f"{dwell[0]:.3f}", "2", "2.000", "0.500",
                     f"{dwell[1]:.3f}"]
    gap = dataclasses.replace(log, gyro=np.where(np.arange(4) == 2, np.nan, log.gyro))
    assert "gyro 3" in gap._repr_html_()
