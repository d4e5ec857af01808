"""The systematic calibration's MuJoCo study: runnable optimised schedules (turns of 180 deg,
single-joint turns within the gimbal's range), seeded runs through MuJoCo and their summary,
and the swaying-base example, which `rrins-mj calibrate` must call untrusted."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rrins_mj.cli import main
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import rot_y
from rrins_mj.core.geometry import get_layout
from rrins_mj.estimation.calib import CalibParams, calibrate
from rrins_mj.estimation.calib.report import model_options
from rrins_mj.io.scenario import load_scenario
from rrins_mj.motion.calib_schedule import TurnCalibSchedule, axis_rotation, get_calib_schedule
from rrins_mj.sim.calibration import CalibNoise, schedule_data
from rrins_mj.sim.simulate import simulate
from rrins_mj.studies.calib_design import TURNS, CalibDesign, evaluate_turns, gimbal_design
from rrins_mj.studies.calib_mujoco import (
    EARTH,
    GimbalLevel,
    MujocoCalibCase,
    case_scenario,
    draw_errors,
    kinematic_summary,
    optimised_schedule,
    run_one,
    summarise,
)

ROOT = Path(__file__).resolve().parents[1]
MOVING = ROOT / "examples" / "systematic-calibration-moving.toml"
G19 = get_calib_schedule("gimbal-19")


@pytest.fixture(scope="module")
def optimised() -> TurnCalibSchedule:
    return optimised_schedule("tetrahedron", 480.0, seed=1, generations=4)


def test_optimised_schedule_is_single_joint_turns_the_gimbal_reaches(optimised):
    att = optimised.stop_attitudes_deg()
    assert np.all(np.abs(att[:, 1]) <= 85.0 + 1e-9)
    assert optimised.duration_s() < 480.0
    # each turn about body y, the vertical or the middle joint's axis Ry(q2)^T x
    E = optimised.stop_dcm()
    for k, a in enumerate(optimised.slew_axes()):
        middle = rot_y(np.radians(att[k, 0]))[0]          # roll is the inner joint
        assert min(np.linalg.norm(a - s * c) for c in (np.array([0.0, 1.0, 0.0]), E[k, 2],
                                                         middle) for s in (1, -1)) < 1e-9
    assert np.any(np.isclose(np.abs(optimised.slew_angles()), np.pi))


def test_middle_turns_beyond_the_joint_are_refused():
    design = CalibDesign(pitch_limit_deg=85.0, middle_turns_deg=(80.0, 160.0), turn_axes=(1, 3))
    assert CalibDesign().turns == TURNS and len(design.turns) == 8
    m80, m160 = design.turns.index((4, 80.0)), design.turns.index((4, 160.0))
    ev = evaluate_turns(design, np.array([[m80], [m160]]), 1e4)
    assert np.isfinite(ev.cost_s[0, 0]) and np.isinf(ev.cost_s[1, 0])
    with pytest.raises(ConfigurationError, match="turn_axes"):
        CalibDesign(turn_axes=(5,))
    g = gimbal_design()
    assert {a for a, _ in g.turns} == {1, 3, 4} and g.pitch_limit_deg == 85.0


def test_schedule_data_fits_180_degree_turns_at_the_bound(optimised):
    """Noisy encoders on half turns: the measured turn stays on the nominal side, the fit
    sits at its bound."""
    rng = np.random.default_rng(5)
    truth = CalibParams.from_sensor_errors(draw_errors(4, rng), get_layout("tetrahedron").H)
    data = schedule_data(optimised, truth=truth, earth=EARTH,
                         noise=CalibNoise(encoder_sigma=1e-6), runs=40, rng=rng)
    nominal = optimised.slew_angles()[:, None] * optimised.slew_axes()
    assert np.max(np.abs(data.slew_rotvec - nominal)) < 1e-4
    res = calibrate(data, model_options("scale-misalignment", encoder_sigma=1e-6))
    P = res.layout.sensor_size
    z = (res.x[:, :P] - truth.vector(res.layout)[:P]) / res.std[:, :P]
    assert 0.8 < np.sqrt(np.mean(z ** 2)) < 1.2 and np.mean(res.ok) > 0.9


def test_turn_schedule_refuses_turns_that_do_not_chain():
    E0 = np.eye(3)
    R = axis_rotation(np.array([0.0, 1.0, 0.0]), np.pi)
    ok = TurnCalibSchedule("t", np.stack([E0, R]), np.array([[0.0, 1.0, 0.0]]),
                           np.array([np.pi]), np.array([3.0]), np.array([10.0, 10.0]))
    assert ok.duration_s() == 23.0 and ok.n_positions == 2
    with pytest.raises(ConfigurationError, match="do not lead"):
        TurnCalibSchedule("t", np.stack([E0, E0]), np.array([[0.0, 1.0, 0.0]]),
                          np.array([np.pi]), np.array([3.0]), np.array([10.0, 10.0]))
    with pytest.raises(ConfigurationError, match="180"):
        TurnCalibSchedule("t", np.stack([E0, R]), np.array([[0.0, 1.0, 0.0]]),
                          np.array([4.0]), np.array([3.0]), np.array([10.0, 10.0]))


def test_a_run_is_seeded_and_the_gimbal_drawn_per_run():
    case = MujocoCalibCase("x", G19, gimbal=GimbalLevel(tilt_arcsec=10.0,
                                                         encoder_quantum_arcsec=2.0))
    a = case_scenario(case, np.random.default_rng(3))
    b = case_scenario(case, np.random.default_rng(3))
    c = case_scenario(case, np.random.default_rng(4))
    assert a.to_dict() == b.to_dict() and a.to_dict() != c.to_dict()
    assert a.gimbal is not None and a.gimbal.encoder_quantum_arcsec == (2.0, 2.0, 2.0)
    assert case_scenario(MujocoCalibCase("n", G19), np.random.default_rng(3)).gimbal is None


def test_mujoco_run_sits_at_its_bound_and_kinematic_counterpart():
    rec = run_one(MujocoCalibCase("nominal", G19), 2026, 0)
    z = np.array(rec["error"]) / np.array(rec["std"])
    assert rec["trusted"] and np.max(np.abs(z)) < 5 and 0.3 < np.sqrt(np.mean(z ** 2)) < 2
    s = summarise([rec, {"run": 1, "failed": "settling"}], "tetrahedron")
    assert s["runs"] == 1 and s["failed"] == 1 and s["trusted"] == 1.0
    assert set(s["groups"]) == {"accel scale", "accel misalignment", "accel bias",
                                "gyro scale", "gyro misalignment", "gyro bias"}
    k = kinematic_summary(G19, "triad", 50)
    assert all(0.7 < g["rms_over_bound"] < 1.3 for g in k["groups"].values())


def test_moving_example_is_called_untrusted(tmp_path, capsys):
    """A short part of the swaying-base example (3 s dwells): calibrate says not to be
    trusted (exit 1), as the study finds at 0.01 deg; the same part on a still base passes."""
    sc = load_scenario(MOVING)
    assert sc.moving_base and sc.name == "systematic-calibration-moving"
    short = sc.replace(stops=tuple(dataclasses.replace(s, dwell_s=3.0) for s in sc.stops))
    moving = simulate(short).save(tmp_path / "moving.npz")
    assert main(["calibrate", str(moving)]) == 1
    out = capsys.readouterr()
    assert "NOT TO BE TRUSTED" in out.out and "the base moved" in out.out
    still = simulate(short.replace(base_motion=None, dwell_mode="closed"))
    assert main(["calibrate", str(still.save(tmp_path / "still.npz"))]) == 0
    assert "NOT TO BE TRUSTED" not in capsys.readouterr().out


def test_optimize_gimbal_writes_a_scenario_the_gimbal_runs(tmp_path, capsys):
    out = tmp_path / "cal.toml"
    args = ["optimize", "--calibration", "systematic", "--budget", "300", "--generations", "0",
            "--seed", "2", "--out", str(out)]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2 and "--gimbal" in capsys.readouterr().err
    assert main(args + ["--gimbal"]) == 0
    sc = load_scenario(out)
    pitch = np.array([s.pitch_deg for s in sc.stops])
    assert len(sc.stops) >= 5 and np.all(np.abs(pitch) <= 85.0)
    assert 150.0 < sum(s.dwell_s for s in sc.stops) < 300.0
