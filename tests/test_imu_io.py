"""Recorded logs: CSV (and HDF5) readers and writers, layouts, the commands that take a log."""

import json
import math
import warnings

import numpy as np
import pytest

import rrins_mj as rm
from rrins_mj.cli import main
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.units import DPH
from rrins_mj.estimation.align.moving import align_log
from rrins_mj.io.imu_files import load_log, read_imu_csv, read_layout_csv, write_imu_csv
from rrins_mj.io.log import DWELL, ImuLog
from rrins_mj.motion.base_motion import MovingBase, Oscillation, Sway

EARTH = rm.Earth.paper()


@pytest.fixture(scope="module")
def sway_log():
    motion = MovingBase([Sway("x", 4.0, 8.0), Sway("y", 2.0, 13.0), Oscillation("z", 0.1, 6.0)],
                        centre_m=(0, 0, -1))
    return rm.kinematic_log(motion, duration_s=120.0, earth=EARTH, attitude_deg=(1, 2, 30),
                            lever_m=(0.1, 0.2, 1.0), errors=rm.SensorErrors.paper(), rng=5)


@pytest.mark.parametrize("kind", ["increments", "rates"])
def test_csv_round_trip_gives_the_same_alignment(sway_log, tmp_path, kind):
    path = write_imu_csv(sway_log, tmp_path / "log.csv", kind=kind)
    back = read_imu_csv(path, layout="tetrahedron", kind=kind, sites_b=sway_log.meta["sites_m"])
    assert np.array_equal(back.t, sway_log.t)
    if kind == "increments":
        assert np.array_equal(back.dtheta, sway_log.dtheta)
        assert np.array_equal(back.dvel, sway_log.dvel)
    else:
        assert np.array_equal(back.gyro, sway_log.gyro)
    assert np.all(np.isnan(back.C_bn))                     # no truth in a recorded log
    assert np.array_equal(back.encoder, sway_log.encoder)
    noise = (np.full(4, 5e-6 * 9.8), np.full(4, 5e-3 * DPH))
    for method in ("static", "inertial", "kf"):
        with warnings.catch_warnings():   # static on a swaying base: untrusted, warned
            warnings.simplefilter("ignore", rm.InconsistentEstimateWarning)
            a = align_log(sway_log, earth=EARTH, method=method, noise=noise)
            b = align_log(back, earth=EARTH, method=method, noise=noise)
        # the same answer: bit for bit from increments, to rounding from rates (x dt)
        tol = 0.0 if kind == "increments" else 1e-9
        assert np.abs(a.dcm - b.dcm).max() <= tol, method
        assert a.time_s == b.time_s


def test_cli_align_reads_a_csv_and_writes_the_json_keys(sway_log, tmp_path, capsys):
    csv = write_imu_csv(sway_log, tmp_path / "log.csv")
    out = tmp_path / "a.json"
    plot = tmp_path / "a.png"
    rc = main(["align", str(csv), "--layout", "tetrahedron", "--kind", "increments",
               "--earth", "paper", "--site-radius", "0.05", "--json", str(out),
               "--plot", str(plot)])
    text = capsys.readouterr().out
    assert rc == 0, text
    d = json.loads(out.read_text())
    for key in ("roll_deg", "pitch_deg", "heading_deg", "std_deg", "time_s", "method"):
        assert key in d
    assert len(d["std_deg"]) == 3 and d["method"] == "kf"
    assert d["time_s"] == pytest.approx(120.0)
    assert "heading" in text and "± " in text and "t = 120" in text
    assert plot.stat().st_size > 10_000
    # the same log as .npz (with its truth) gives the same attitude to the noise estimate's
    # effect, and prints its error against the truth
    npz = sway_log.save(tmp_path / "log.npz")
    rc = main(["align", str(npz), "--json", str(tmp_path / "b.json")])
    assert rc == 0
    e = json.loads((tmp_path / "b.json").read_text())
    assert abs(e["heading_deg"] - d["heading_deg"]) < 0.01
    assert "truth" in e and "truth (simulated log" in capsys.readouterr().out


def test_cli_static_alignment_of_a_swaying_log_is_not_trusted(sway_log, tmp_path, capsys):
    csv = write_imu_csv(sway_log, tmp_path / "log.csv")
    out = tmp_path / "s.json"
    rc = main(["align", str(csv), "--method", "static", "--earth", "paper", "--json", str(out)])
    text = capsys.readouterr()
    assert rc == 1, text.out
    assert "the base moves during the log" in text.out and "not to be trusted" in text.err
    d = json.loads(out.read_text())
    assert d["trusted"] is False and d["base_moves"] is True and d["motion_ratio"] > 1e3


def _write(tmp_path, text, name="x.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


HEAD = "t_s,gyro_1,gyro_2,gyro_3,accel_1,accel_2,accel_3\n"
ROW = "{t},1e-6,2e-6,3e-6,0.0,0.0,0.098\n"      # increments at 100 Hz: f = 9.8 m/s^2 up


def _rows(times):
    return "".join(ROW.format(t=t) for t in times)


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    (HEAD, "no samples"),
    ("0.01,1,2,3,4,5,6\n", "is data, not a header"),
    ("time,gyro_1,gyro_2,gyro_3,accel_1,accel_2,accel_3\n" + _rows([0.01, 0.02]), "t_s"),
    ("t_s,gyro_1,gyro_2,accel_1,accel_2\n0.01,0,0,0,0\n", "3 sensors"),
    ("t_s,gyro_1,gyro_3,gyro_2,accel_1,accel_2,accel_3\n" + _rows([0.01, 0.02]), "order"),
    (HEAD.strip() + ",temperature\n" + "0.01,0,0,0,0,0,0.098,20\n", "unknown"),
    (HEAD + _rows([0.01, 0.02]) + "0.03,1e-6,2e-6,0.0,0.0,0.098\n", "line 4 has 6 columns"),
    (HEAD + _rows([0.01]) + "0.02,abc,2e-6,3e-6,0,0,0.098\n", "'abc' is not a number"),
    (HEAD + _rows([0.01, 0.03, 0.02]), "does not increase"),
    (HEAD + _rows([0.01, 0.02]) + "0.03,nan,2e-6,3e-6,0,0,0.098\n", "line 4: gyro_1"),
    (HEAD + _rows([0.01, 0.02, 0.03, 0.2]), "gap"),
])
def test_bad_csv_files_give_one_clear_error(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigurationError, match=match) as ei:
        read_imu_csv(p, layout="triad", kind="increments")
    assert "\n" not in str(ei.value) and str(p) in str(ei.value)


def test_wrong_kind_is_detected(tmp_path):
    p = _write(tmp_path, HEAD + _rows(np.arange(1, 50) * 0.01))
    with pytest.raises(ConfigurationError, match="is --kind right"):
        read_imu_csv(p, layout="triad", kind="rates")
    log = read_imu_csv(p, layout="triad", kind="increments")
    assert log.rate_hz == pytest.approx(100.0)
    assert np.allclose(log.accel[:, 2], 9.8)
    with pytest.raises(ConfigurationError, match="kind"):
        read_imu_csv(p, layout="triad", kind="counts")
    with pytest.raises(ConfigurationError, match="no such file"):
        read_imu_csv(tmp_path / "missing.csv", layout="triad", kind="rates")


def test_layout_csv_with_sites_and_errors(tmp_path):
    p = _write(tmp_path, "x,y,z,sx,sy,sz\n1,0,0,0.05,0,0\n0,1,0,0,0.05,0\n0,0,2,0,0,0.05\n",
               "imu.csv")
    lay, sites = read_layout_csv(p)
    assert np.allclose(lay.H, np.eye(3)) and np.allclose(sites, 0.05 * np.eye(3))
    assert lay.name == "imu"
    for bad, match in (("1,0\n0,1\n", "3 columns"), ("1,0,0\n2,0,0\n0,0,3\n", "span"),
                       ("a,b,c\n", "no rows")):
        with pytest.raises(ConfigurationError, match=match):
            read_layout_csv(_write(tmp_path, bad, "bad.csv"))
    with pytest.raises(ConfigurationError, match="unknown layout"):
        load_log(_write(tmp_path, HEAD, "l.csv"), layout="octahedron", kind="rates")


def _recorder_csv(log, path):
    """A CSV as a recorder gives it: the columns without the metadata block."""
    csv = write_imu_csv(log, path)
    csv.write_text("".join(ln for ln in csv.read_text().splitlines(True)
                           if not ln.startswith("#")))
    return csv


def test_commands_refuse_a_csv_without_layout_kind_or_site(sway_log, tmp_path, capsys):
    csv = _recorder_csv(sway_log, tmp_path / "log.csv")
    for argv, match in ((["align", str(csv), "--kind", "increments", "--earth", "paper"],
                         "needs its sensor layout"),
                        (["align", str(csv), "--layout", "tetrahedron", "--earth", "paper"],
                         "--kind"),
                        (["align", str(csv), "--layout", "tetrahedron", "--kind", "increments"],
                         "--lat")):
        with pytest.raises(SystemExit) as ei:
            main(argv)
        assert ei.value.code == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1, err


def _two_stop_log():
    """Two still stops at different attitudes, glued into one recorded-like log."""
    a = rm.kinematic_log(None, duration_s=30.0, earth=EARTH, attitude_deg=(0, 0, 0),
                         errors=rm.SensorErrors.paper(), rng=1)
    b = rm.kinematic_log(None, duration_s=30.0, earth=EARTH, attitude_deg=(90, 0, 90),
                         errors=rm.SensorErrors.paper(), rng=2)
    cat = {k: np.concatenate([getattr(a, k), getattr(b, k)])
           for k in ("gyro", "accel", "dtheta", "dvel", "encoder", "C_bn", "label")}
    N = a.n_samples
    return ImuLog(t=np.arange(1, 2 * N + 1) / 100.0, stop_index=np.r_[np.zeros(N), np.ones(N)]
                  .astype(np.int16), slew_time_s=np.zeros(2), settle_time_s=np.zeros(2),
                  meta={"axes": a.meta["axes"], "imu_rate_hz": 100.0}, **cat)


def test_estimate_and_detect_read_a_csv(tmp_path, capsys):
    log = _two_stop_log()
    csv = write_imu_csv(log, tmp_path / "two.csv")
    header = [ln for ln in csv.read_text().splitlines() if not ln.startswith("#")][0]
    assert "stop,label" in header
    back = read_imu_csv(csv, layout="tetrahedron", kind="increments")
    assert back.n_stops == 2 and np.all(back.label == DWELL)
    out = tmp_path / "e.json"
    rc = main(["estimate", str(csv), "--layout", "tetrahedron", "--kind", "increments",
               "--earth", "paper", "--json", str(out)])
    assert rc in (0, 1)
    d = json.loads(out.read_text())
    est = d["methods"]["joint"]["estimate"]
    err = np.array(est["accel_mps2"]) - rm.SensorErrors.paper().accel_bias
    assert np.all(np.abs(err) < 4 * np.array(est["std_accel_mps2"])), err
    rc = main(["detect", str(csv), "--layout", "tetrahedron", "--kind", "increments",
               "--earth", "paper"])
    assert rc == 0
    assert "accel" in capsys.readouterr().out


def test_hdf5_round_trip(sway_log, tmp_path):
    pytest.importorskip("h5py")
    from rrins_mj.io.imu_files import read_imu_hdf5, write_imu_hdf5

    p = write_imu_hdf5(sway_log, tmp_path / "log.h5")
    back = read_imu_hdf5(p, layout="tetrahedron", sites_b=sway_log.meta["sites_m"])
    assert np.array_equal(back.dtheta, sway_log.dtheta)
    a = align_log(sway_log, earth=EARTH, method="inertial")
    b = align_log(back, earth=EARTH, method="inertial")
    assert np.array_equal(a.dcm, b.dcm)
    assert load_log(p, layout="tetrahedron").n_samples == sway_log.n_samples


def test_hdf5_without_h5py_says_how_to_get_it(sway_log, tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_h5py(name, *a, **k):
        if name == "h5py":
            raise ImportError("no h5py")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_h5py)
    from rrins_mj.io.imu_files import write_imu_hdf5

    with pytest.raises(ConfigurationError, match=r"rrins-mj\[hdf5\]"):
        write_imu_hdf5(sway_log, tmp_path / "x.h5")
    assert math.isfinite(1.0)


# ------------------------------------------------------------------ the round trip keeps it all
def _kf(log):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return align_log(log, earth=log.earth or EARTH, method="kf")


def _same_kf(a, b):
    """The same answer to rounding: the data are the same bits, but the filter's sums may
    round differently with where the arrays sit in memory (a copy moves the answer by
    ~1e-12 rad)."""
    assert np.abs(a.dcm - b.dcm).max() < 1e-9
    for x, y in ((a.std, b.std), (a.kalman.accel_bias_std_mps2, b.kalman.accel_bias_std_mps2),
                 (a.kalman.gyro_bias_std_radps, b.kalman.gyro_bias_std_radps)):
        assert np.allclose(x, y, rtol=1e-9, atol=0.0)
    assert a.kalman.noise_source == b.kalman.noise_source == "given"


def test_csv_and_hdf5_round_trips_give_the_npz_kf_answer_and_1_sigma(sway_log, tmp_path):
    """The file alone (no layout, kind, site or lever arms from the caller) gives the kf
    alignment of the log and its 1-sigma; without the metadata the lever arms and the stated
    noise are lost and the 1-sigma is another one."""
    npz = ImuLog.load(sway_log.save(tmp_path / "log.npz"))
    ref = _kf(npz)
    csv = write_imu_csv(sway_log, tmp_path / "log.csv")
    back = load_log(csv)
    assert back.meta["sites_m"] == npz.meta["sites_m"]
    assert back.meta["layout"] == "tetrahedron" and back.earth is not None
    assert back.earth.to_dict() == npz.earth.to_dict()
    assert back.rate_hz == npz.rate_hz
    _same_kf(ref, _kf(back))
    bare = _kf(read_imu_csv(_recorder_csv(sway_log, tmp_path / "bare.csv"),
                            layout="tetrahedron", kind="increments"))
    assert bare.kalman.noise_source != "given"          # the stated noise was lost
    assert np.abs(bare.kalman.accel_bias_std_mps2 / ref.kalman.accel_bias_std_mps2 - 1).max() \
        > 1e-6
    try:
        from rrins_mj.io.imu_files import write_imu_hdf5
        h5 = write_imu_hdf5(sway_log, tmp_path / "log.h5")
    except ConfigurationError:
        pytest.skip("h5py is not installed (the hdf5 extra)")
    back = load_log(h5)
    assert back.meta["sites_m"] == npz.meta["sites_m"]
    _same_kf(ref, _kf(back))


def test_a_round_trip_keeps_stops_labels_encoders_and_times(tmp_path):
    log = _two_stop_log()
    log = ImuLog(**{**{f: getattr(log, f) for f in ("t", "gyro", "accel", "dtheta", "dvel",
                                                      "C_bn", "label", "stop_index")},
                    "encoder": np.full((log.n_samples, 3), 0.25),
                    "slew_time_s": np.array([0.0, 3.5]), "settle_time_s": np.array([0.2, 4.0]),
                    "meta": dict(log.meta, earth=EARTH.to_dict(), layout="tetrahedron")})
    for path in (write_imu_csv(log, tmp_path / "s.csv", kind="rates"),):
        back = load_log(path)
        assert back.n_stops == 2 and np.array_equal(back.stop_index, log.stop_index)
        assert np.array_equal(back.slew_time_s, log.slew_time_s)
        assert np.array_equal(back.settle_time_s, log.settle_time_s)
        assert np.array_equal(back.encoder, log.encoder)
        assert back.meta["kind"] == "rates"
        assert np.array_equal(back.axes, log.axes)


def test_a_stated_layout_or_kind_must_agree_and_the_block_is_checked(sway_log, tmp_path):
    csv = write_imu_csv(sway_log, tmp_path / "log.csv")
    assert load_log(csv, layout="tetrahedron", kind="increments").n_samples == \
        sway_log.n_samples
    with pytest.raises(ConfigurationError, match="other sensor axes than the cone"):
        load_log(csv, layout="cone")
    with pytest.raises(ConfigurationError, match="says kind = 'increments', not 'rates'"):
        load_log(csv, kind="rates")
    text = csv.read_text()
    for old, new, match in (("# imu_rate_hz: 100.0", "# imu_rate_hz: 50", "rate must match"),
                            ("# imu_rate_hz: 100.0", "# imu_rate_hz: [", "line 6: the value"),
                            ("format 1", "format 7", "format than 1"),
                            ('# kind: "increments"', '# kind: "counts"', "states kind")):
        assert old in text
        bad = tmp_path / "bad.csv"
        bad.write_text(text.replace(old, new, 1))
        with pytest.raises(ConfigurationError, match=match) as ei:
            load_log(bad)
        assert "\n" not in str(ei.value)
