"""``rrins_mj/Calibration-v0``: learn the turns and holds of a systematic calibration.

See :class:`CalibrationEnv`. The bound it observes is the calibration core's
(:func:`~rrins_mj.estimation.calib.observability.fisher_information` of every scale factor,
misalignment and bias, docs/method.md §11), of the path the gimbal has run so far; the reward
is the budget reward of :mod:`rrins_mj.envs.reward`, the stop-schedule environment's.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError, SettlingError
from rrins_mj.core.frames import rot_x, rot_y, rot_z
from rrins_mj.envs.calibration_config import TURN_NAMES, TURNS, CalibrationConfig
from rrins_mj.envs.reward import budget_reward_terms, progress_of, rms
from rrins_mj.estimation.bias.model import encoder_dcm
from rrins_mj.estimation.calib.log_data import encoder_slew
from rrins_mj.estimation.calib.model import CalibGeometry
from rrins_mj.estimation.calib.observability import fisher_information
from rrins_mj.estimation.information import inverse_diagonal
from rrins_mj.motion.calib_schedule import (
    GimbalCalibSchedule,
    JointStep,
    slew_earth_weight,
)
from rrins_mj.motion.slewtime import SlewTimeModel, joint_delta

if TYPE_CHECKING:  # the platform imports MuJoCo: only for physics slews
    from rrins_mj.sim.physics.platform import Platform

__all__ = ["CalibrationEnv", "path_fisher", "table_actions"]

#: Columns of ``info["schedule"]``: joint (0 outer, 1 middle, 2 inner; -1 no turn), turn
#: angle deg, turn time s (settling excluded), hold s.
SCHEDULE_COLUMNS = ("joint", "angle_deg", "turn_s", "hold_s")


def _dcm(q: np.ndarray) -> np.ndarray:
    """``Rz(q0) Rx(q1) Ry(q2)`` of joint angles (3,) rad."""
    return rot_z(q[0]) @ rot_x(q[1]) @ rot_y(q[2])


class CalibrationEnv(gym.Env):
    """Choose the gimbal's next rotation and hold to calibrate an RRINS's systematic errors.

    Description
    -----------
    A redundant rotating INS (n gyros and n accelerometers, tetrahedral by default) on the
    three-axis gimbal is calibrated by a sequence of holds and single-joint rotations
    (docs/method.md §11): scale factor, two misalignment angles and bias of every sensor, with
    the base attitude (8n + 3 parameters). At every step the agent chooses a rotation and the
    hold after it; the environment turns the gimbal, holds, and recomputes the Cramér-Rao bound
    of every parameter from the Fisher information of the whole path run so far: every hold's
    means and every rotation's gyro increments, at the stated white noise
    (``config.noise``), the encoders' attitude error, and a weak prior (``prior_factor``
    typical sizes) that keeps an unobservable schedule's bound finite. The bound depends on
    the path and the noise level only, not on the readings, so nothing is drawn but the start.

    ``slew_mode="model"``: each rotation is exactly the commanded joint turn, in the time of
    the slew-time model (:class:`~rrins_mj.motion.slewtime.SlewTimeModel`, fitted on the MuJoCo
    gimbal; its settling time is paid but gives no data) or slower at a chosen rate.
    ``slew_mode="physics"``: the MuJoCo gimbal performs each rotation
    (:meth:`~rrins_mj.sim.physics.platform.Platform.slew_to`: minimum-jerk servo setpoints,
    servo dynamics, settling); the bound is computed from the encoder-measured path: each
    position's attitude from the encoders after settling, each rotation's body-frame rotation
    vector and Earth-rate weight from the encoder samples
    (:func:`~rrins_mj.estimation.calib.log_data.encoder_slew`, what the calibration reads from a
    log) and its duration the measured slew plus settling. Holds are at rest (closed form:
    nothing to simulate).

    Action Space
    ------------
    ``MultiDiscrete([8, 1 + len(slow_rates_dps), len(holds_s)])``: ``(turn, rate, hold)``.
    Turns (:data:`~rrins_mj.envs.calibration_config.TURN_NAMES`): 0 no turn (hold more at the
    same position), 1-2 the inner joint (body y) by +-90 deg, 3-4 the outer joint (the base's
    vertical) by +-90 deg, 5-7 the middle joint to -80, 0 or +80 deg (a turn of 80 or 160 deg;
    none if it is there): every action keeps the middle joint inside its +-85 deg, as the
    gimbal-19 table does. Rate 0: the gimbal's own time; r > 0: the turn slowed to a mean
    ``slow_rates_dps[r - 1]`` deg/s. Hold: ``holds_s[h]`` s after the turn (cut to the budget
    left). :func:`table_actions` gives the actions that play a
    :class:`~rrins_mj.motion.calib_schedule.GimbalCalibSchedule`.

    Observation Space
    -----------------
    ``Box(float32, (8 + m,))``, m = 8n judged parameters (32 for the tetrahedron: the scale,
    two misalignment angles and bias of each of the n accelerometers and n gyros):

    ======  ============================================================================
    index   meaning
    ======  ============================================================================
    0       elapsed time / ``time_budget_s``, clipped to [0, 1]
    1       steps / ``max_steps``
    2-4     the body-frame up direction (gravity direction, reversed) from the encoders
    5-7     the body-frame north direction (with 2-4, the attitude: the Earth rate's
            direction and every turn's effect follow from it)
    8-      ``log10(std_i / target_i)`` of every judged parameter (accelerometers'
            scale, misalignment, bias, then the gyros'), clipped to [-3, log10(prior /
            target)]
    ======  ============================================================================

    The Markov state is the Fisher information itself ((8n + 3)^2 numbers); the observation is
    its bound and the attitude, as the stop-schedule environment's.

    Rewards
    -------
    The stop-schedule environment's budget reward (:mod:`rrins_mj.envs.reward`), over the
    judged parameters: with ``u_i = std_i / target_i`` and ``u0_i`` its prior value, progress
    ``P = mean_i clip(ln(u0_i / u_i) / ln(u0_i), 0, 1)`` (``criterion="mean"``, default: each
    parameter counts as it becomes determined; ``"worst"``: the minimum, zero until every
    parameter is, so that before a schedule is complete a step earns only its time cost),
    and per step ``dP - dtau`` with
    ``tau = min(E, T) / T`` the fraction of the budget used; the last step adds
    ``success_bonus`` (B >= 1) if every ``u_i <= 1``, else ``min(0, terminal_weight
    (-log10 rms u))``. The return is therefore ``1 - tau_N + B`` for an episode that reaches the
    target (``tau_N`` = time to target / budget) and ``P_N - tau_N + min(0, ...) < 1`` for one
    that does not, so **every episode that reaches the target returns more than every one that
    does not**, and among those that do the faster returns more. The proof is
    :class:`~rrins_mj.envs.stop_schedule.StopScheduleEnv`'s (Rewards), step by step: the terms
    telescope (``P_0 = tau_0 = 0``); ``0 <= tau_N <= 1`` however the episode ends; reaching
    sets ``P_N = 1`` exactly (every ``p_i = 1``); not reaching leaves some ``p_j < 1``, so
    ``P_N < 1`` for either criterion. Its floating-point margin
    here is at least ``min(holds_s) / T`` (every step that collects data costs a hold).
    Dense: every step is rewarded by its progress and charged its time.

    Episode End
    -----------
    ``terminated`` when every judged parameter's bound is at its target; ``truncated`` when
    less than 2 IMU samples of the budget are left, after ``max_steps`` steps, or (physics)
    when a slew does not settle (``info["settling_failed"]``).

    Starting State
    --------------
    The gimbal at rest at ``start_deg`` (outer, middle, inner), or, when it is None, outer
    uniform in [0, 360) deg, middle 0, inner one of 0, 90, 180, 270 deg (drawn through
    ``self.np_random``; ``reset(options={"start_deg": ...})`` overrides the draw, which is made
    anyway). No data yet: the bound is the prior.

    Info
    ----
    Every step: ``turn`` (its name), ``turn_s``, ``settle_s``, ``hold_s``, ``step_time_s``,
    ``elapsed_s``, ``n_positions``, ``norm_std`` (u, m), ``crlb_std`` (every parameter, SI,
    P), ``group_norm`` (each judged group's largest u), ``progress``, ``info_gain``,
    ``reward_info``, ``reward_terminal``, ``encoder_rad``. At the end also ``target_reached``,
    ``final_norm_rms_std``, ``settling_failed`` and ``schedule`` ((max_steps, 4), NaN-padded:
    :data:`SCHEDULE_COLUMNS`). :meth:`schedule` returns the path as a
    :class:`~rrins_mj.motion.calib_schedule.GimbalCalibSchedule`.

    Registered ids
    --------------
    ``rrins_mj/Calibration-v0`` (``slew_mode="model"``) and ``rrins_mj/CalibrationPhysics-v0``
    (``slew_mode="physics"``), both with the defaults of
    :class:`~rrins_mj.envs.calibration_config.CalibrationConfig` (600 s budget, 40 steps).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, config: CalibrationConfig | None = None, **kwargs: Any) -> None:
        cfg = CalibrationConfig() if config is None else config
        self.config = cfg.replace(**kwargs) if kwargs else cfg
        c = self.config
        self._nvec = [len(TURNS), 1 + len(c.slow_rates_dps), len(c.holds_s)]
        self.action_space = spaces.MultiDiscrete(self._nvec)
        self._judged = c.judged
        self._target = c.target_std
        self._prior_info = np.diag(1.0 / c.prior_std**2)
        u0 = c.prior_std[self._judged] / self._target
        self._log10_u0 = np.log10(u0)
        self._neg_inv_log10_u0 = -1.0 / self._log10_u0
        m = self._judged.size
        low = np.concatenate([[0.0, 0.0], -np.ones(6), np.full(m, -3.0)]).astype(np.float32)
        high = np.concatenate([[1.0, 1.0], np.ones(6), self._log10_u0]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high
        self._slew = SlewTimeModel.default()
        self._rates = np.radians(np.r_[np.inf, np.asarray(c.slow_rates_dps, float)])
        self._min_stop_s = 2.0 / c.noise.rate_hz
        self._platform: Platform | None = None
        self._ready = False

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        c = self.config
        drawn = (float(self.np_random.uniform(0.0, 360.0)), 0.0,
                 90.0 * float(self.np_random.integers(4)))
        start = drawn if c.start_deg is None else c.start_deg
        if options and options.get("start_deg") is not None:
            q = np.asarray(options["start_deg"], dtype=float)
            if q.shape != (3,) or not np.all(np.isfinite(q)) or abs(q[1]) > 80.0:
                raise ConfigurationError(f"reset options start_deg={options['start_deg']!r}: "
                                         "give (outer, middle, inner) deg with |middle| <= 80")
            start = (float(q[0]), float(q[1]), float(q[2]))
        self._q_cmd = np.radians(np.asarray(start, dtype=float))
        if c.slew_mode == "physics":
            p = self._get_platform()
            p.reset(math.degrees(self._q_cmd[2]), math.degrees(self._q_cmd[1]),
                    -math.degrees(self._q_cmd[0]))
            self._q_enc = np.asarray(p.encoder(), dtype=float).copy()
        else:
            self._q_enc = self._q_cmd.copy()
        self._E_now = _dcm(self._q_enc)
        # held positions: attitude, hold samples, commanded joints; measured slews between them
        self._pos_E: list[np.ndarray] = []
        self._pos_n: list[int] = []
        self._pos_q: list[np.ndarray] = []
        self._slews: list[tuple[int, np.ndarray, np.ndarray, float, float, float]] = []
        self._pending: tuple[np.ndarray, np.ndarray, float, float, float] | None = None
        self._rows: list[tuple[float, float, float, float]] = []
        self._elapsed = 0.0
        self._steps = 0
        self._std = self.config.prior_std.copy()
        self._u = self._std[self._judged] / self._target
        self._progress = 0.0
        self._ready = True
        return self._observation(), {"elapsed_s": 0.0, "n_positions": 0,
                                     "norm_std": self._u.copy(), "progress": 0.0,
                                     "start_deg": np.asarray(start, dtype=float)}

    def step(self, action: ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._ready:
            raise gym.error.ResetNeeded("call reset() before step()")
        c = self.config
        a = np.asarray(action).reshape(-1)
        if a.shape != (3,) or not self.action_space.contains(a.astype(np.int64)):
            raise ConfigurationError(f"CalibrationEnv action {action!r}: give (turn, rate, "
                                     f"hold) within {self._nvec}")
        turn_i, rate_i, hold_i = (int(v) for v in a)
        joint, angle = self._turn(turn_i)
        settling_failed = False
        turn_s = settle_s = 0.0
        if joint >= 0:
            try:
                turn_s, settle_s = self._rotate(joint, angle, rate_i)
            except SettlingError as exc:
                warnings.warn(f"CalibrationEnv: slew did not settle ({exc}); episode truncated",
                              RuntimeWarning, stacklevel=2)
                settling_failed, turn_s = True, c.max_slew_s
        remaining = c.time_budget_s - self._elapsed - turn_s - settle_s
        want = int(round(c.holds_s[hold_i] * c.noise.rate_hz))
        n_hold = 0 if settling_failed else min(want, int(math.floor(
            max(remaining, 0.0) * c.noise.rate_hz + 1e-6)))
        if n_hold >= 2:
            self._hold(n_hold)
        hold_s = n_hold / c.noise.rate_hz if n_hold >= 2 else 0.0
        self._rows.append((float(joint), math.degrees(angle), turn_s, hold_s))
        dt = turn_s + settle_s + hold_s
        before = self._elapsed
        self._elapsed += dt
        self._steps += 1
        progress = progress_of(np.log10(self._u), self._neg_inv_log10_u0, c.criterion)
        gain = progress - self._progress
        self._progress = progress
        terminated = bool(self._u.max() <= 1.0)
        truncated = (not terminated) and (self._elapsed > c.time_budget_s - self._min_stop_s
                                          or self._steps >= c.max_steps or settling_failed)
        done = terminated or truncated
        r_info, r_term = budget_reward_terms(gain, before, self._elapsed, c.time_budget_s,
                                             done, terminated, self._u, c.success_bonus,
                                             c.terminal_weight)
        info = {"turn": TURN_NAMES[turn_i] if joint >= 0 else "hold only",
                "turn_s": turn_s, "settle_s": settle_s,
                "hold_s": hold_s, "step_time_s": dt, "elapsed_s": self._elapsed,
                "n_positions": len(self._pos_n), "norm_std": self._u.copy(),
                "crlb_std": self._std.copy(), "group_norm": self.group_norm(),
                "progress": progress, "info_gain": gain, "reward_info": r_info,
                "reward_terminal": r_term, "encoder_rad": self._q_enc.copy()}
        if done:
            info["target_reached"] = terminated
            info["final_norm_rms_std"] = rms(self._u)
            info["settling_failed"] = settling_failed
            sched = np.full((c.max_steps, len(SCHEDULE_COLUMNS)), np.nan)
            sched[:len(self._rows)] = np.array(self._rows)
            info["schedule"] = sched
            self._ready = False
        return self._observation(), float(r_info + r_term), terminated, bool(truncated), info

    @property
    def n_positions(self) -> int:
        """Positions held so far in the episode."""
        return len(self._pos_n)

    @property
    def steps(self) -> int:
        """Steps taken so far in the episode."""
        return self._steps

    # ------------------------------------------------------------------ the path
    def _turn(self, turn_i: int) -> tuple[int, float]:
        """(joint, angle rad) of a turn action; joint -1: no turn."""
        spec = TURNS[turn_i]
        if spec is None:
            return -1, 0.0
        joint, value = spec
        if joint != 1:
            return joint, math.radians(value)
        angle = math.radians(value) - float(self._q_cmd[1])
        if abs(angle) < 1e-9:
            return -1, 0.0
        return 1, angle

    def _rotate(self, joint: int, angle: float, rate_i: int) -> tuple[float, float]:
        """Turn ``joint`` by ``angle`` rad; returns (turn s, settle s) and records the slew."""
        q_from = self._q_cmd.copy()
        q_to = q_from.copy()
        q_to[joint] += angle
        E_from = self._E_now
        if self.config.slew_mode == "physics":
            p = self._get_platform()
            seg = p.slew_to(math.degrees(q_to[2]), math.degrees(q_to[1]),
                            -math.degrees(q_to[0]))
            turn_s, settle_s = float(seg.slew_time_s), float(seg.settle_time_s)
            enc = np.asarray(seg.encoder, dtype=float)
            self._q_enc = np.asarray(p.encoder(), dtype=float).copy()
            E_to = _dcm(self._q_enc)
            E_path = np.concatenate([E_from[None], encoder_dcm(encoder=enc[:-1]), E_to[None]])
            rotvec, W = encoder_slew(E_path, np.full(len(enc), 1.0 / p.imu_rate_hz))
            duration, n_samp = turn_s + settle_s, float(len(enc))
        else:
            motion = float(self._slew.motion_delta(joint_delta(q_from, q_to)))
            turn_s = max(motion, abs(angle) / float(self._rates[rate_i]))
            settle_s = float(self._slew.settle_s)
            step = GimbalCalibSchedule("turn", tuple(np.degrees(q_from)),
                                       (JointStep(joint, math.degrees(angle), 1.0, turn_s),))
            axis = step.slew_axes()
            E_to = step.stop_dcm()[1]
            rotvec = angle * axis[0]
            W = slew_earth_weight(axis, np.array([angle]), np.array([turn_s]))[0]
            self._q_enc = q_to.copy()
            # the increments' noise of a turn of T s: T rate samples (calib_design's)
            duration, n_samp = turn_s, turn_s * self.config.noise.rate_hz
        self._q_cmd = q_to
        self._E_now = E_to
        # a measured slew needs a held position at both ends
        self._pending = (rotvec, W, duration, n_samp, math.degrees(angle)) \
            if self._pos_n and self._at_last_position(q_from) else None
        return turn_s, settle_s

    def _at_last_position(self, q: np.ndarray) -> bool:
        return bool(np.array_equal(self._pos_q[-1], q))

    def _hold(self, n: int) -> None:
        """Hold ``n`` samples at the current position and update the bound."""
        if self._pos_n and self._at_last_position(self._q_cmd):
            self._pos_n[-1] += n
        else:
            if self._pending is not None:
                self._slews.append((len(self._pos_n) - 1, *self._pending))
            self._pos_E.append(self._E_now.copy())
            self._pos_n.append(n)
            self._pos_q.append(self._q_cmd.copy())
        self._pending = None
        self._std = self.bound()
        self._u = self._std[self._judged] / self._target

    def bound(self) -> np.ndarray:
        """The bound's standard deviation of every parameter, SI, (P,): the Fisher information
        of the path so far (:func:`~rrins_mj.estimation.calib.observability.fisher_information`)
        plus the prior (positive definite), inverted (``information.inverse_diagonal``)."""
        c = self.config
        if not self._pos_n:
            return c.prior_std.copy()
        F = self.fisher() + self._prior_info
        return np.sqrt(inverse_diagonal(F))

    def fisher(self) -> np.ndarray:
        """The Fisher information of the path so far, without the prior, (P, P)."""
        sl = self._slews
        return path_fisher(self.config, np.array(self._pos_E), np.asarray(self._pos_n, float),
                           np.array([s[0] for s in sl], dtype=int),
                           np.array([s[1] for s in sl]).reshape(-1, 3),
                           np.array([s[2] for s in sl]).reshape(-1, 3, 3),
                           np.array([s[3] for s in sl], dtype=float),
                           np.array([s[4] for s in sl], dtype=float))

    def group_norm(self) -> dict[str, float]:
        """Each judged group's largest normalised bound ``max u_i`` (1: at its target)."""
        out: dict[str, float] = {}
        for g, u in zip(self.config.group_of_judged, self._u, strict=True):
            out[g] = max(out.get(g, 0.0), float(u))
        return out

    def schedule(self, name: str = "episode") -> GimbalCalibSchedule:
        """The held positions and the turns between them as a gimbal schedule (commanded
        joint angles; the turn times the bound used: the model's turn, settling excluded, or
        the measured slew and settling; holds as collected)."""
        if not self._pos_n:
            raise ConfigurationError("CalibrationEnv.schedule(): no position has been held yet")
        rate = self.config.noise.rate_hz
        q = np.degrees(np.array(self._pos_q))
        steps = []
        for (k, _, _, T, _, ang), dq in zip(self._slews, np.diff(q, axis=0), strict=True):
            steps.append(JointStep(int(np.argmax(np.abs(dq))), ang, self._pos_n[k] / rate, T))
        return GimbalCalibSchedule(name, (float(q[0, 0]), float(q[0, 1]), float(q[0, 2])),
                                   tuple(steps),
                                   self._pos_n[-1] / rate)

    def _observation(self) -> np.ndarray:
        c = self.config
        E = self._E_now
        obs = np.concatenate([[min(1.0, self._elapsed / c.time_budget_s),
                               self._steps / c.max_steps], E[2], E[1],
                              np.log10(self._u)]).astype(np.float32)
        return np.clip(obs, self._obs_low, self._obs_high)

    def _get_platform(self) -> Platform:
        if self._platform is None:
            from rrins_mj.sim.physics.platform import Platform

            c = self.config
            self._platform = Platform(earth=c.earth, layout=c.sensors,
                                      imu_rate_hz=c.noise.rate_hz, timestep=c.timestep_s,
                                      max_slew_s=c.max_slew_s, **(c.platform_kwargs or {}))
        return self._platform

    def close(self) -> None:
        if self._platform is not None:
            self._platform.close()
            self._platform = None
        super().close()


def path_fisher(config: CalibrationConfig, E: np.ndarray, hold_samples: np.ndarray,
                slew_start: np.ndarray, rotvec: np.ndarray, weight: np.ndarray,
                duration_s: np.ndarray, slew_samples: np.ndarray) -> np.ndarray:
    """The Fisher information of a calibration path (holds and measured turns), (P, P).

    Parameters
    ----------
    config : CalibrationConfig
        Layout, Earth, noise, parameters.
    E : ndarray, shape (K, 3, 3)
        Each held position's attitude relative to the base (level, facing north).
    hold_samples : ndarray, shape (K,)
        IMU samples of each hold.
    slew_start : ndarray of int, shape (J,)
        The position each measured turn leaves (it reaches the next).
    rotvec : ndarray, shape (J, 3)
        Each turn's body-frame rotation vector, rad.
    weight : ndarray, shape (J, 3, 3)
        Each turn's Earth-rate weight, s.
    duration_s : ndarray, shape (J,)
        Each turn's duration, s.
    slew_samples : ndarray, shape (J,)
        The samples its gyro increments sum (their noise: the per-sample white noise times
        sqrt(samples)).
    """
    nz, n = config.noise, config.sensors.n
    geo = CalibGeometry(config.sensors.H, np.asarray(config.earth.f_n, float),
                        np.asarray(config.earth.omega_ie_n, float), E, slew_start, rotvec,
                        weight, duration_s)
    N = np.asarray(hold_samples, dtype=float)
    stop_var = np.concatenate([np.outer(1.0 / N, np.full(n, nz.accel_noise**2)),
                               np.outer(1.0 / N, np.full(n, nz.gyro_noise**2))], axis=1)
    slew_var = np.outer(np.asarray(slew_samples, float) / nz.rate_hz**2,
                        np.full(n, nz.gyro_noise**2))
    var = np.concatenate([stop_var.reshape(-1), slew_var.reshape(-1)])
    return fisher_information(geo, np.eye(3), var, config.params, nz.encoder_sigma)


def table_actions(schedule: GimbalCalibSchedule, config: CalibrationConfig | None = None
                  ) -> tuple[tuple[float, float, float], list[np.ndarray]]:
    """The start and the actions that play a gimbal schedule through the environment.

    The first action holds the first position (no turn); then one per step: its joint's turn
    (the middle joint's to the position it reaches), the gimbal's own rate, the hold after it.

    Parameters
    ----------
    schedule : GimbalCalibSchedule
        Its turns must be the environment's (outer and inner +-90 deg, middle to -80, 0 or
        +80 deg) and its holds among ``config.holds_s``.
    config : CalibrationConfig, optional

    Returns
    -------
    start_deg : (outer, middle, inner)
        For ``reset(options={"start_deg": ...})``.
    actions : list of ndarray (3,)

    Raises
    ------
    ConfigurationError
        A turn or a hold the environment does not offer.
    """
    c = CalibrationConfig() if config is None else config
    holds = schedule.holds()
    q = schedule.joint_angles_deg()

    def hold_index(h: float) -> int:
        for i, v in enumerate(c.holds_s):
            if abs(v - h) < 1e-9:
                return i
        raise ConfigurationError(f"{schedule.name}: hold {h:g} s is not one of "
                                 f"holds_s={c.holds_s}")

    actions = [np.array([0, 0, hold_index(holds[0])])]
    for k, st in enumerate(schedule.steps):
        spec = (st.joint, float(st.angle_deg)) if st.joint != 1 else (1, float(q[k + 1, 1]))
        if spec not in TURNS:
            raise ConfigurationError(f"{schedule.name}: step {k + 1} ({spec}) is not one of "
                                     f"the environment's turns {TURN_NAMES}")
        actions.append(np.array([TURNS.index(spec), 0, hold_index(holds[k + 1])]))
    return tuple(float(v) for v in q[0]), actions  # type: ignore[return-value]
