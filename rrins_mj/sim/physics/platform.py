"""The physics-only platform: the MuJoCo gimbal, its servos, and ideal (error-free) IMU samples.

The model (:mod:`rrins_mj.sim.physics.model`) has one sensor site per row of ``layout.H``.
:class:`Platform` drives the gimbal between stops with its position servos and returns
:class:`Segment` s of ideal IMU samples; sensor errors are applied elsewhere (``errors.py``).

Physics notes
-------------
* The servos follow a min-jerk joint trajectory (position and velocity setpoints of MuJoCo's
  ``pid`` actuator, rate and acceleration limited); a slew is stepped with
  :func:`mujoco.rollout.rollout` (in C, no Python per step) and the sensor data are
  post-processed in numpy.
* Settling is *detected* on the simulated state and sensors (see :meth:`Platform.slew_to`).
* Stop lock: a P+D servo at rest on a double-precision joint angle ends in a dead-lock at the
  last bit of ``qpos`` (``qvel * dt`` below half an ulp of ``qpos``), which leaves a spurious
  angular rate of ~1e-13 rad/s that never decays. Once settling is detected the platform
  therefore locks the stop, as a gimbal controller with a stop brake does: the position
  setpoint is latched to the encoder reading and the residual velocity (below
  ``settle_rate_tol``) is zeroed. The stop is then an exact equilibrium: a physics dwell reads
  exactly the closed-form values. ``servo=ServoSettings(stop_lock=False)`` keeps the floor, for
  study.
* MuJoCo's gyro is relative to the world (= local ENU); the Earth rate is added analytically,
  ``omega_b = R_bs gyro_s + C_nb omega_ie_n`` (Coriolis and centripetal Earth terms < 1 ug are
  neglected). The accelerometer reads the specific force in the site frame, rotated to b
  (:mod:`rrins_mj.sim.physics.readout`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as _mj_rollout

from rrins_mj.core import frames
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, SettlingError
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.io.log import DWELL, SETTLE, SLEW
from rrins_mj.motion.base_motion import BaseMotion, MovingBase
from rrins_mj.sensors.gimbal_config import GimbalConfig
from rrins_mj.sim.physics.base_drive import BaseDrive
from rrins_mj.sim.physics.chain import chain_dcm, minimum_jerk_path, rotate_nb
from rrins_mj.sim.physics.gl import offscreen_renderer
from rrins_mj.sim.physics.model import (
    JOINT_NAMES,
    STATE_SPEC,
    Integrator,
    build_model,
    index_model,
)
from rrins_mj.sim.physics.readout import readout
from rrins_mj.sim.physics.servo import ServoSettings

__all__ = ["Platform", "Segment"]

_CONTINUOUS = np.array([True, False, True])  # outer and inner are continuous (slip rings)


# ---------------------------------------------------------------------------------- segment
@dataclass(frozen=True, eq=False)
class Segment:
    """Ideal (error-free) IMU samples at the IMU rate over one slew or dwell.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample end times since the platform start, s.
    f_b : ndarray, shape (N, n, 3)
        Mean specific force at site i over each sample interval, IMU body frame b, m/s^2.
    omega_b : ndarray, shape (N, n, 3)
        Mean inertial angular rate at site i (MuJoCo gyro + Earth rate), body frame, rad/s.
    encoder : ndarray, shape (N, 3)
        Joint angles (outer, middle, inner) at each sample end, rad.
    C_bn : ndarray, shape (N, 3, 3)
        True IMU attitude at each sample end (from the simulated joint state).
    label : ndarray, shape (N,), int8
        :data:`SLEW`, :data:`SETTLE` or :data:`DWELL`.
    stationary : bool
        True when every sample is identical (closed-form dwell); the arrays may then be
        read-only ``np.broadcast_to`` views: treat all arrays as read-only.
    slew_time_s, settle_time_s : float
        For a slew segment: time from the command until the joints (relative to the base)
        first entered the slew band, and the rest until settling was detected, s (0 for a
        dwell); both >= 0, and they add up to the segment's length, ``N / imu_rate_hz``.
    base : dict or None
        On a moving base, its true state at each sample end: ``C_nm`` (N, 3, 3) base frame
        to n, ``omega_n`` (N, 3) rad/s, ``position_n`` and ``velocity_n`` (N, 3) m, m/s of
        the rotation centre; None on a still base.
    """

    t: np.ndarray
    f_b: np.ndarray
    omega_b: np.ndarray
    encoder: np.ndarray
    C_bn: np.ndarray
    label: np.ndarray
    stationary: bool = False
    slew_time_s: float = 0.0
    settle_time_s: float = 0.0
    base: dict | None = None

    def __post_init__(self):
        N = np.shape(self.t)[0]
        shapes = {"f_b": (N, None, 3), "omega_b": (N, None, 3), "encoder": (N, 3),
                  "C_bn": (N, 3, 3), "label": (N,)}
        n = np.shape(self.f_b)[1] if np.ndim(self.f_b) == 3 else -1
        for name, want in shapes.items():
            got = np.shape(getattr(self, name))
            want = tuple(n if w is None else w for w in want)
            if got != want:
                raise ConfigurationError(f"Segment.{name} has shape {got}, expected {want}")

    @property
    def n(self) -> int:
        """Number of sensors of each kind."""
        return self.f_b.shape[1]

    def __len__(self) -> int:
        return self.t.shape[0]

    @property
    def duration(self) -> float:
        """Length of the segment, s (N / imu rate)."""
        if len(self) == 0:
            return 0.0
        dt = self.t[1] - self.t[0] if len(self) > 1 else float("nan")
        return float(len(self) * dt)

    def readings(self, layout) -> tuple[np.ndarray, np.ndarray]:
        """Single-axis ideal readings ``H_i . f_b_i`` and ``H_i . omega_b_i``.

        Parameters
        ----------
        layout : SensorLayout or array_like (n, 3)

        Returns
        -------
        accel : ndarray, shape (N, n), m/s^2
        gyro : ndarray, shape (N, n), rad/s
        """
        H = layout.H if isinstance(layout, SensorLayout) else np.asarray(layout, float)
        return (np.einsum("tij,ij->ti", self.f_b, H), np.einsum("tij,ij->ti", self.omega_b, H))


def _join_base(parts):
    """Concatenate per-chunk base states (dicts of arrays)."""
    if not parts:
        return None
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


# ---------------------------------------------------------------------------------- platform
class Platform:
    """The MuJoCo gimbal carrying the redundant IMU, with ideal sensor outputs.

    Parameters
    ----------
    earth : Earth or None
        Earth model (gravity -> ``opt.gravity``; Earth rate added to the gyros).
        None = :meth:`Earth.paper`.
    layout : SensorLayout, str, array_like (n, 3) or None
        Sensor layout; None = tetrahedron.
    imu_rate_hz : float
        IMU output rate, Hz; ``1 / imu_rate_hz`` must be an integer multiple of ``timestep``.
    timestep : float
        MuJoCo timestep, s.
    max_slew_s : float
        :class:`~rrins_mj.core.exceptions.SettlingError` if a slew has not settled by then, s.
    render : bool
        Create an offscreen renderer on first use of :meth:`render`.
    base_motion : BaseMotion or None
        What the base does (:mod:`rrins_mj.motion.base_motion`); None: at rest. On a moving base
        settling is judged on the joints alone (their errors below
        ``servo.moving_settle_tol_rad`` and speeds relative to the base below
        ``servo.moving_settle_rate_tol`` for ``servo.settle_hold_s``), a settled stop is held
        by brakes (joint equality constraints), and every dwell is stepped.
    gimbal : GimbalConfig or None
        The gimbal's imperfections (:mod:`rrins_mj.sensors.gimbal_config`); None: nominal. Tilted
        axes change the true attitude for given joint angles; the encoder errors are applied
        to the log, not here (the segments hold the true joint angles).
    integrator : Integrator, {"implicitfast", "euler"} or None
        MuJoCo's integrator (:data:`rrins_mj.sim.physics.model.INTEGRATORS`); None:
        ``implicitfast`` on a still base, ``euler`` on a moving one. Use ``euler`` when the
        accelerometers must read the motion during slews (navigating through them).
    servo : ServoSettings or None
        The trajectory limits and settling tolerances
        (:class:`~rrins_mj.sim.physics.servo.ServoSettings`: ``settle_tol_rad``,
        ``settle_rate_tol``, ``settle_accel_tol``, ``settle_hold_s``, ``slew_band_rad``,
        ``max_rate_rad_s``, ``max_accel_rad_s2``, ``stop_lock``, ``moving_settle_tol_rad``,
        ``moving_settle_rate_tol``); None: the defaults.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    layout : SensorLayout
    earth : Earth
    imu_rate_hz : float
    last_slew_time_s, last_settle_time_s : float
        Of the last :meth:`slew_to`.
    """

    def __init__(self, *, earth: Earth | None = None, layout=None, imu_rate_hz: float = 100.0,
                 timestep: float = 0.001, max_slew_s: float = 60.0, render: bool = False,
                 base_motion: BaseMotion | None = None, gimbal: GimbalConfig | None = None,
                 integrator: Integrator | str | None = None,
                 servo: ServoSettings | None = None) -> None:
        self.earth = Earth.paper() if earth is None else earth
        if not isinstance(self.earth, Earth):
            raise ConfigurationError(f"earth must be an rrins_mj.Earth, got {type(earth)!r}")
        self.layout = get_layout(layout)
        if base_motion is not None and not isinstance(base_motion, BaseMotion):
            raise ConfigurationError(f"base_motion must be an rrins_mj.BaseMotion or None, got "
                                     f"{type(base_motion).__name__}")
        self.base_motion = BaseMotion() if base_motion is None else base_motion
        if gimbal is not None and not isinstance(gimbal, GimbalConfig):
            raise ConfigurationError(f"gimbal must be an rrins_mj.GimbalConfig or None, got "
                                     f"{type(gimbal).__name__}")
        self.gimbal = GimbalConfig() if gimbal is None else gimbal
        if servo is not None and not isinstance(servo, ServoSettings):
            raise ConfigurationError(f"servo must be an rrins_mj.ServoSettings or None, got "
                                     f"{type(servo).__name__}")
        self.servo = ServoSettings() if servo is None else servo
        self._axes = self.gimbal.joint_axes() if self.gimbal.misaligned else None
        for name, value in (("imu_rate_hz", imu_rate_hz), ("timestep", timestep),
                            ("max_slew_s", max_slew_s)):
            if not (np.isfinite(value) and value > 0):
                raise ConfigurationError(f"Platform {name}={value!r} must be a positive number")
        ratio = 1.0 / (imu_rate_hz * timestep)
        self.substeps = int(round(ratio))
        if self.substeps < 1 or abs(ratio - self.substeps) > 1e-9 * ratio:
            raise ConfigurationError(
                f"the IMU period 1/imu_rate_hz = {1.0 / imu_rate_hz!r} s must be an integer "
                f"multiple of timestep = {timestep!r} s (got {ratio:.6g} substeps)")
        self.imu_rate_hz = float(imu_rate_hz)
        self.timestep = float(timestep)
        self.max_slew_s = float(max_slew_s)
        self._render_enabled = bool(render)
        self._renderer = None

        self.model: Any = build_model(self.layout, self.earth, timestep=self.timestep,
                                 base_motion=self.base_motion, gimbal=self.gimbal,
                                 integrator=integrator)
        self.data = mujoco.MjData(self.model)
        self._drive = (BaseDrive(self.model, self.base_motion)
                       if isinstance(self.base_motion, MovingBase) and not self.base_motion.still
                       else None)
        self._moving = not self.base_motion.still
        self._ix = index_model(self.model, self.layout.n, moving=self._moving)
        self._state0 = np.empty(self._ix.nstate)
        self._base_q_start = np.zeros(6)      # base joints at the start of the next rollout
        self._last_base: dict[str, np.ndarray] = {}
        self._roller = _mj_rollout.Rollout(nthread=0)
        self.last_slew_time_s = 0.0
        self.last_settle_time_s = 0.0
        self.reset()
        if self._render_enabled:
            self._renderer = offscreen_renderer(self.model, 640, 480)

    # ------------------------------------------------------------------ model bookkeeping
    # ------------------------------------------------------------------ public state
    @property
    def time(self) -> float:
        """Simulated time since the platform start (last :meth:`reset`), s."""
        return self._nsample / self.imu_rate_hz

    @property
    def n(self) -> int:
        """Number of sensors of each kind."""
        return self.layout.n

    def encoder(self) -> np.ndarray:
        """Joint angles (outer, middle, inner), shape (3,), rad."""
        return self.data.qpos[self._ix.qadr].copy()

    def C_bn(self) -> np.ndarray:
        """True IMU attitude ``C_bn`` from MuJoCo's body orientation, shape (3, 3)."""
        return self.data.xmat[self._ix.imu_body].reshape(3, 3).copy()

    def imu_position_at_rest(self) -> np.ndarray:
        """Origin of the IMU body in the world frame at the model's reference pose, m, (3,).

        The joints at zero and the base at its rest position (a fresh ``MjData``, not the
        current state): where the gimbal's axes meet, whatever its angles.
        """
        d = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, d)
        return d.xpos[self._ix.imu_body].copy()

    def target(self) -> np.ndarray:
        """Current servo position setpoints (outer, middle, inner), shape (3,), rad."""
        return self.data.ctrl[self._ix.ctrl_pos].copy()

    def ideal_stationary(self, C_bn) -> tuple[np.ndarray, np.ndarray]:
        """Closed-form readings of a stationary IMU.

        Parameters
        ----------
        C_bn : ndarray, shape (3, 3)

        Returns
        -------
        f_b : ndarray, shape (n, 3)
            ``C_nb f_n`` at every site, m/s^2.
        omega_b : ndarray, shape (n, 3)
            ``C_nb omega_ie_n`` at every site, rad/s.
        """
        C_nb = np.asarray(C_bn, float).T
        f = C_nb @ self.earth.f_n
        w = C_nb @ self.earth.omega_ie_n
        n = self.layout.n
        return np.tile(f, (n, 1)), np.tile(w, (n, 1))

    # ------------------------------------------------------------------ commands
    def _joint_target(self, roll_deg, pitch_deg, heading_deg) -> np.ndarray:
        vals = np.array([roll_deg, pitch_deg, heading_deg], dtype=float)
        if vals.shape != (3,) or not np.all(np.isfinite(vals)):
            raise ConfigurationError(
                f"attitude (roll_deg, pitch_deg, heading_deg) = "
                f"{(roll_deg, pitch_deg, heading_deg)!r} must be three finite angles in degrees")
        roll, pitch, heading = np.radians(vals)
        q = frames.gimbal_angles(roll, pitch, heading)
        for j in np.nonzero(self._ix.limited)[0]:
            if not self._ix.jnt_lo[j] <= q[j] <= self._ix.jnt_hi[j]:
                extra = (" (pitch +-90 deg is gimbal lock: roll and heading are then not "
                         "separable)" if j == 1 else "")
                raise ConfigurationError(
                    f"{('heading', 'pitch', 'roll')[j]} = {vals[[2, 1, 0][j]]:.6g} "
                    f"deg needs joint {JOINT_NAMES[j]!r} at {math.degrees(q[j]):.6g} deg, outside "
                    f"its range [{math.degrees(self._ix.jnt_lo[j]):.6g}, "
                    f"{math.degrees(self._ix.jnt_hi[j]):.6g}] deg{extra}; choose an attitude "
                    "inside the range")
        return q

    def reset(self, roll_deg: float = 0.0, pitch_deg: float = 0.0,
              heading_deg: float = 0.0) -> None:
        """Put the gimbal at rest at an attitude, servo setpoints on it, time = 0.

        Parameters
        ----------
        roll_deg, pitch_deg, heading_deg : float
            IMU attitude, deg (docs/method.md §5): roll about body y, pitch about body x,
            heading clockwise from north; abs(pitch) within the middle joint's +-85 deg.
        """
        q = self._joint_target(roll_deg, pitch_deg, heading_deg)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._ix.qadr] = q
        if self._drive is not None:
            self._release_brakes()
            bq, bv, _ = self._drive.motion.setpoints(np.zeros(1))
            d.qpos[self._ix.base_qadr] = bq[0]
            d.qvel[self._ix.base_dadr] = bv[0]
        self._lock(q)
        self._nsample = 0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self.last_slew_time_s = 0.0
        self.last_settle_time_s = 0.0

    def _lock(self, q_hold):
        """Make the current pose an exact equilibrium: setpoint = q_hold, qvel = 0, integral
        state holding the static joint torque (zero with gravcomp)."""
        m, d = self.model, self.data
        d.ctrl[self._ix.ctrl_pos] = q_hold
        d.ctrl[self._ix.ctrl_vel] = 0.0
        d.qvel[self._ix.dadr] = 0.0
        if self._moving:   # the base keeps moving: brake the joints on the settled angles
            self._engage_brakes(q_hold)
        else:
            d.qacc_warmstart[:] = 0.0
        if m.na:
            d.act[:] = 0.0
            mujoco.mj_forward(m, d)
            tau = d.qfrc_bias[self._ix.dadr] - d.qfrc_passive[self._ix.dadr]
            for k, a in enumerate(self._ix.act_ids):
                ki = m.actuator_gainprm[a, 0]
                if m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_PID and ki != 0:
                    d.act[self._ix.actadr[k] + m.actuator_actnum[a] - 1] = tau[k] / ki
        mujoco.mj_forward(m, d)

    def _engage_brakes(self, q_hold):
        """Hold the gimbal joints at ``q_hold`` (a braked joint does not slip: its bearing
        friction is off while the brake holds; with both, MuJoCo's two soft constraints
        chatter at ~1e-5 rad/s)."""
        m, d = self.model, self.data
        for k, e in enumerate(self._ix.brakes):
            m.eq_data[e, 0] = q_hold[k]          # polynomial: q_joint = q_hold
            m.eq_data[e, 1:5] = 0.0
        m.eq_active0[self._ix.brakes] = 1           # rollouts start from the model's flags
        d.eq_active[self._ix.brakes] = 1
        m.dof_frictionloss[self._ix.dadr] = 0.0

    def _release_brakes(self):
        self.model.eq_active0[self._ix.brakes] = 0
        self.data.eq_active[self._ix.brakes] = 0
        self.model.dof_frictionloss[self._ix.dadr] = self._ix.frictionloss

    # ------------------------------------------------------------------ stepping
    def _get_state(self) -> np.ndarray:
        mujoco.mj_getState(self.model, self.data, self._state0, STATE_SPEC)
        return self._state0.copy()

    def _rollout(self, state0: np.ndarray, ctrl: np.ndarray, nstep: int):
        """Step nstep timesteps from state0 with ctrl (nstep, nu) or (1, nu) in C.

        The base motion fills its actuators' setpoints first (nothing for a still base).
        """
        if self._drive is not None:
            t = state0[0] + self.timestep * np.arange(nstep)   # the state starts with time
            ctrl = self._drive.controls(ctrl, t)
        state, sensordata = self._roller.rollout(
            self.model, self.data, state0[None], ctrl[None], nstep=nstep)
        return state[0], sensordata[0]

    def _set_state(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    def _process(self, q_start: np.ndarray, state: np.ndarray,
                 sensordata: np.ndarray) -> tuple[np.ndarray, ...]:
        """IMU samples of a rollout (:func:`~rrins_mj.sim.physics.readout.readout`): f_b,
        omega_b (N, n, 3), encoder (N, 3), C_bn (N, 3, 3), the joint angles the sensors saw
        (T, 3); on a moving base it records the base's state and carries its joints on."""
        r = readout(self._ix, state, sensordata, q_start=q_start,
                    base_q_start=self._base_q_start if self._moving else None,
                    substeps=self.substeps, timestep=self.timestep, axes=self._axes,
                    omega_ie_n=self.earth.omega_ie_n)
        if r.base is not None and r.base_q_end is not None:
            self._base_q_start = r.base_q_end
            self._last_base = r.base
        return r.f_b, r.omega_b, r.encoder, r.C_bn, r.q_seen

    def _times(self, N: int) -> np.ndarray:
        return (self._nsample + np.arange(1, N + 1)) / self.imu_rate_hz

    # ------------------------------------------------------------------ slew
    def slew_to(self, roll_deg: float, pitch_deg: float, heading_deg: float) -> Segment:
        """Slew the gimbal to an attitude under servo dynamics and wait until it has settled.

        The outer (heading) and inner (roll) joints are continuous and take the short way;
        the middle (pitch) joint is limited to +-85 deg, so pitch +-90 deg (gimbal lock)
        raises :class:`ConfigurationError`.

        Settling is detected per IMU sample: every joint error < ``settle_tol_rad``, every
        joint speed and MuJoCo gyro reading < ``settle_rate_tol``, and every accelerometer
        within ``settle_accel_tol`` of its closed-form stationary value at the simulated
        attitude, throughout the last ``settle_hold_s``.

        Parameters
        ----------
        roll_deg, pitch_deg, heading_deg : float
            Target attitude, deg (docs/method.md §5), like every attitude at the package's
            edges (``Stop``, scenario files, the environment's actions).

        Returns
        -------
        Segment
            Labels SLEW until every joint error first falls within the slew band
            (``slew_band_rad``, widened to the settling tolerance where that is wider), then
            SETTLE; ``slew_time_s`` and ``settle_time_s`` are set (also on the platform as
            ``last_slew_time_s``, ``last_settle_time_s``): both >= 0, adding up to the
            segment's length. The joint errors and rates are the joints', relative to the base
            (on a moving base, the base's own motion is not the gimbal's slew).

        Raises
        ------
        SettlingError
            If the gimbal has not settled within ``max_slew_s``.
        """
        q_goal = self._joint_target(roll_deg, pitch_deg, heading_deg)
        if self._moving:
            self._release_brakes()
            self._base_q_start = self.data.qpos[self._ix.base_qadr].copy()
        q_now = self.encoder()
        dq = q_goal - q_now
        dq = np.where(_CONTINUOUS, np.mod(dq + np.pi, 2 * np.pi) - np.pi, dq)
        q_goal = q_now + dq
        P, Vel, _ = minimum_jerk_path(q_now, q_goal, max_rate_rad_s=self.servo.max_rate_rad_s,
                                      max_accel_rad_s2=self.servo.max_accel_rad_s2,
                                      substeps=self.substeps, timestep=self.timestep)

        k = self.substeps
        hold = max(1, int(math.ceil(self.servo.settle_hold_s * self.imu_rate_hz - 1e-9)))
        chunk = max(hold, int(round(self.imu_rate_hz)))  # samples per extra chunk (~1 s)
        max_samples = int(math.ceil(self.max_slew_s * self.imu_rate_hz))
        nu = self.model.nu
        hold_ctrl = self.data.ctrl.copy()
        hold_ctrl[self._ix.ctrl_pos] = q_goal
        hold_ctrl[self._ix.ctrl_vel] = 0.0

        parts: list[tuple[np.ndarray, ...]] = []
        base_parts: list[dict[str, np.ndarray]] = []
        state0 = self._get_state()
        q_start = q_now
        first = True
        done_samples = 0
        ok_run = 0
        band_sample = None
        settled_at = None
        while settled_at is None:
            if done_samples >= max_samples:
                err = np.abs(self.encoder() - q_goal).max() if not parts else np.abs(
                    parts[-1][2][-1] - q_goal).max()
                tol, names = ((self.servo.moving_settle_tol_rad,
                               "moving_settle_tol_rad / moving_settle_rate_tol")
                              if self._moving else
                              (self.servo.settle_tol_rad, "settle_tol_rad / settle_rate_tol"))
                raise SettlingError(
                    f"the gimbal did not settle within max_slew_s = {self.max_slew_s} s "
                    f"(joint error {err:.3g} rad, tolerance {tol:.3g} rad); raise "
                    f"max_slew_s or loosen {names}")
            if first and len(P):
                nsamp = min(len(P) // k + chunk, max_samples)
                ctrl = self._trajectory_controls(P, Vel, hold_ctrl, nsamp * k)
            else:
                nsamp = min(chunk, max_samples - done_samples)
                ctrl = hold_ctrl[None, :]
            first = False
            state, sd = self._rollout(state0, ctrl.reshape(-1, nu), nsamp * k)
            f_b, omega_b, enc, C_bn, q_seen = self._process(q_start, state, sd)
            sample_ok, in_band = self._settle_flags(state, sd, q_seen, q_goal, nsamp)
            if band_sample is None and in_band.any():
                i_step = int(np.argmax(in_band.ravel()))
                band_sample = done_samples + i_step / k + 1.0 / k  # fractional samples
            # length of the run of OK samples ending at each sample, carried across chunks
            idx = np.arange(nsamp)
            last_bad = np.maximum.accumulate(np.where(sample_ok, -1, idx))
            run = np.where(last_bad >= 0, idx - last_bad, idx + 1 + ok_run)
            hits = np.flatnonzero(run >= hold)
            if hits.size:
                settled_at = int(hits[0]) + 1
            ok_run = int(run[-1]) if nsamp else ok_run
            keep = nsamp if settled_at is None else settled_at
            parts.append((f_b[:keep], omega_b[:keep], enc[:keep], C_bn[:keep]))
            if self._moving:
                base_parts.append({k_: v[:keep] for k_, v in self._last_base.items()})
            state0 = state[keep * k - 1].copy()
            q_start = state0[self._ix.st_q]
            done_samples += keep

        self._set_state(state0)
        self._hold_stop(hold_ctrl)
        f_b, omega_b, enc, C_bn = (np.concatenate(x) for x in zip(*parts, strict=True))
        N = f_b.shape[0]
        period = 1.0 / self.imu_rate_hz
        slew_time = (band_sample if band_sample is not None else N) * period
        label = np.full(N, SETTLE, dtype=np.int8)
        label[: int(math.ceil((band_sample or N) - 1e-9))] = SLEW
        seg = Segment(t=self._times(N), f_b=f_b, omega_b=omega_b, encoder=enc, C_bn=C_bn,
                      label=label, stationary=False, slew_time_s=float(slew_time),
                      settle_time_s=float(N * period - slew_time),
                      base=_join_base(base_parts) if self._moving else None)
        self._advance(N)
        self.last_slew_time_s = seg.slew_time_s
        self.last_settle_time_s = seg.settle_time_s
        return seg

    def follow(self, q_steps, qdot_steps) -> Segment:
        """Drive the servos along a joint path, one setpoint per MuJoCo timestep, no settling.

        What a rotation-modulation schedule does (:mod:`rrins_mj.motion.modulation`): the position
        and velocity setpoints follow the path, the servo dynamics make the joints lag it, the
        IMU reads the simulated motion (:meth:`_process`) and the encoders the simulated
        joint angles. Consecutive calls continue one path; the servos keep the last setpoint.

        Parameters
        ----------
        q_steps, qdot_steps : ndarray, shape (T, 3)
            Joint setpoints (outer, middle, inner), rad and rad/s, at the ends of the next T
            timesteps; T a whole number of IMU samples (``T % substeps == 0``). The middle
            joint must stay within its limits.

        Returns
        -------
        Segment
            All labels :data:`SLEW`.
        """
        P = np.asarray(q_steps, float)
        V = np.asarray(qdot_steps, float)
        k = self.substeps
        if P.ndim != 2 or P.shape[1] != 3 or P.shape != V.shape or len(P) % k or not len(P):
            raise ConfigurationError(f"q_steps {P.shape} and qdot_steps {V.shape} must be "
                                     f"(T, 3) with T a positive multiple of {k} timesteps")
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(V))):
            raise ConfigurationError("the joint path holds NaN or inf")
        if self._moving:
            self._release_brakes()
            self._base_q_start = self.data.qpos[self._ix.base_qadr].copy()
        nstep = len(P)
        ctrl = self._trajectory_controls(P, V, self.data.ctrl.copy(), nstep)
        state0 = self._get_state()
        q_start = self.encoder()
        state, sd = self._rollout(state0, ctrl, nstep)
        f_b, omega_b, enc, C_bn, _ = self._process(q_start, state, sd)
        base = self._last_base if self._moving else None
        self._set_state(state[-1].copy())
        self.data.ctrl[:] = ctrl[-1]
        N = nstep // k
        seg = Segment(t=self._times(N), f_b=f_b, omega_b=omega_b, encoder=enc, C_bn=C_bn,
                      label=np.full(N, SLEW, dtype=np.int8), stationary=False, base=base)
        self._advance(N)
        return seg

    def _trajectory_controls(self, P, Vel, hold_ctrl, nstep):
        """Servo inputs for ``nstep`` steps: the trajectory ``P``, ``Vel`` (per step), then
        ``hold_ctrl``; shape (nstep, nu)."""
        ctrl = np.tile(hold_ctrl, (nstep, 1))
        npre = min(len(P), nstep)
        ctrl[:npre, self._ix.ctrl_pos] = P[:npre]
        ctrl[:npre, self._ix.ctrl_vel] = Vel[:npre]
        return ctrl

    def _settle_flags(self, state, sd, q_seen, q_goal, nsamp):
        """Per IMU sample: settled (every step within every tolerance) and, per step, inside
        the "in position" band; shapes (nsamp,) and (nsamp, substeps)."""
        k = self.substeps
        sv = self.servo
        qv = state[:, self._ix.st_v]      # joint angles and rates: relative to the base
        err = np.abs(state[:, self._ix.st_q] - q_goal).max(axis=1)
        # the band is never tighter than the settling tolerance, so a settled stop is always
        # in the band and the slew never ends after the settling
        band = (err < max(sv.slew_band_rad, self._settle_tol_rad())).reshape(nsamp, k)
        if self._moving:   # settled = joints on target and at rest relative to the base
            step_ok = ((err < sv.moving_settle_tol_rad)
                       & (np.abs(qv).max(axis=1) < sv.moving_settle_rate_tol))
            return step_ok.reshape(nsamp, k).all(axis=1), band
        gyro = np.abs(sd[:, self._ix.gyro_idx]).max(axis=(1, 2))
        f_n_b = rotate_nb(q_seen, self.earth.f_n, self._axes)
        f_s_ref = np.einsum("nji,tj->tni", self._ix.R_bs, f_n_b)
        acc_dev = np.abs(sd[:, self._ix.accel_idx] - f_s_ref).max(axis=(1, 2))
        step_ok = ((err < sv.settle_tol_rad) & (np.abs(qv).max(axis=1) < sv.settle_rate_tol)
                   & (gyro < sv.settle_rate_tol) & (acc_dev < sv.settle_accel_tol))
        return step_ok.reshape(nsamp, k).all(axis=1), band

    def _settle_tol_rad(self) -> float:
        """The joint-error tolerance of a settled stop on this base, rad."""
        return self.servo.moving_settle_tol_rad if self._moving else self.servo.settle_tol_rad

    def _hold_stop(self, hold_ctrl):
        """After settling: lock the stop (``stop_lock``) or keep the servos on the goal."""
        if self.servo.stop_lock:
            q_end = self.encoder()
            # re-wrap the continuous joints into (-pi, pi] (same geometry), then lock
            wrapped = np.where(_CONTINUOUS, np.mod(q_end + np.pi, 2 * np.pi) - np.pi, q_end)
            self.data.qpos[self._ix.qadr] = wrapped
            self._lock(wrapped)
        else:
            self.data.ctrl[:] = hold_ctrl

    def _advance(self, nsamples: int) -> None:
        self._nsample += int(nsamples)
        self.data.time = self.time

    # ------------------------------------------------------------------ dwell
    def _nsamples(self, duration_s: float) -> int:
        if not (np.isfinite(duration_s) and duration_s > 0):
            raise ConfigurationError(f"dwell duration_s={duration_s!r} must be a positive number")
        N = int(round(duration_s * self.imu_rate_hz))
        if N < 1:
            raise ConfigurationError(
                f"dwell duration_s={duration_s!r} is shorter than one IMU sample "
                f"({1.0 / self.imu_rate_hz} s)")
        return N

    def dwell(self, duration_s: float, mode: str = "closed") -> Segment:
        """Hold the current stop for ``duration_s`` (rounded to whole IMU samples).

        Parameters
        ----------
        duration_s : float
            Dwell length, s.
        mode : {"closed", "physics"}
            "closed": closed-form stationary samples from the simulated attitude (read-only
            broadcast views, no stepping; time advances, the MuJoCo state stays at rest) when
            the base is still; on a moving base there is no closed form and the dwell is
            stepped. "physics": step MuJoCo through the dwell (in C, in chunks) and average
            the sensors.

        Returns
        -------
        Segment
            All labels :data:`DWELL`.
        """
        N = self._nsamples(duration_s)
        n = self.layout.n
        t = self._times(N)
        if mode not in ("closed", "physics"):
            raise ConfigurationError(f"dwell mode={mode!r}; choose 'closed' or 'physics'")
        if mode == "closed" and self.base_motion.still:
            q = self.encoder()
            C_bn = chain_dcm(q, self._axes)
            f1, w1 = self.ideal_stationary(C_bn)
            seg = Segment(t=t, f_b=np.broadcast_to(f1, (N, n, 3)),
                          omega_b=np.broadcast_to(w1, (N, n, 3)),
                          encoder=np.broadcast_to(q, (N, 3)),
                          C_bn=np.broadcast_to(C_bn, (N, 3, 3)),
                          label=np.broadcast_to(np.int8(DWELL), (N,)), stationary=True)
            self._advance(N)
            return seg
        k = self.substeps
        f_b = np.empty((N, n, 3))
        omega_b = np.empty((N, n, 3))
        enc = np.empty((N, 3))
        C_bn = np.empty((N, 3, 3))
        ctrl = self.data.ctrl.copy()[None, :]
        ctrl[0, self._ix.ctrl_vel] = 0.0
        state0 = self._get_state()
        q_start = self.encoder()
        base_parts = []
        if self._moving:
            self._base_q_start = self.data.qpos[self._ix.base_qadr].copy()
        chunk = max(1, int(10.0 * self.imu_rate_hz))  # ~10 s per rollout call
        for i0 in range(0, N, chunk):
            nsamp = min(chunk, N - i0)
            state, sd = self._rollout(state0, ctrl, nsamp * k)
            sl = slice(i0, i0 + nsamp)
            f_b[sl], omega_b[sl], enc[sl], C_bn[sl], _ = self._process(q_start, state, sd)
            if self._moving:
                base_parts.append(self._last_base)
            state0 = state[-1].copy()
            q_start = state0[self._ix.st_q]
        self._set_state(state0)
        seg = Segment(t=t, f_b=f_b, omega_b=omega_b, encoder=enc, C_bn=C_bn,
                      label=np.full(N, DWELL, dtype=np.int8), stationary=False,
                      base=_join_base(base_parts) if self._moving else None)
        self._advance(N)
        return seg

    # ------------------------------------------------------------------ render
    def render(self, camera: str = "gimbal_view", width: int = 640,
               height: int = 480) -> np.ndarray:
        """RGB image of the current state, shape (height, width, 3), uint8."""
        if self._renderer is None or self._renderer.width != width or \
                self._renderer.height != height:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = offscreen_renderer(self.model, width, height)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        """Release the rollout pool and the renderer."""
        roller = getattr(self, "_roller", None)
        if roller is not None:
            roller.close()
            self._roller = None
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
            self._renderer = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass
