"""``rrins_mj/StopSchedule-v1``: learn the stop sequence that calibrates an RRINS fastest.

See :class:`StopScheduleEnv` (its docstring lists every registered id and the version history).
This module holds the task only (actions, dwell, reward, observation, episode end); the bias
information it accumulates stop by stop is
:class:`rrins_mj.estimation.information.BiasInformation`, so a step costs a few small dense
operations whatever the number of stops.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, RrinsError, SettlingError
from rrins_mj.core.frames import attitude_to_dcm, joints_to_dcm
from rrins_mj.core.geometry import SensorLayout
from rrins_mj.envs.config import (  # noqa: F401  (re-exported: the catalogue and the limits)
    ACTION_TYPES,
    CRITERIA,
    PITCH_LIMIT_DEG,
    REWARD_MODES,
    SLEW_MODES,
    ActionType,
    Criterion,
    RenderMode,
    RewardMode,
    SlewMode,
    SlewTimePredictor,
    StopScheduleConfig,
    cube_orientations_deg,
    default_catalogue_deg,
)
from rrins_mj.envs.reward import budget_reward_terms, progress_of, rms
from rrins_mj.estimation import estimate_biases
from rrins_mj.estimation.information import BiasInformation
from rrins_mj.io.stopmeans import StopMeans
from rrins_mj.motion.slewtime import SlewTimeModel
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.model import SensorErrorModel
from rrins_mj.sim.physics.gl import prefer_egl_if_headless
from rrins_mj.sim.physics.servo import ServoSettings

__all__ = [
    "FAST_PLATFORM", "COARSE_PLATFORM", "StopScheduleEnv",
]

if TYPE_CHECKING:  # the platform imports MuJoCo: only for physics slews and rendering
    from rrins_mj.sim.physics.platform import Platform

_TWO_PI = 2.0 * math.pi
_STOP_KEYS = ("mean", "std", "count", "dcm_true", "encoder", "duration", "command")
#: A collected stop: (mean (2n,), sample std (2n,), samples, true C_bn, encoder angles (3,),
#: C_bn from the encoder angles).
_Stop = tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray, np.ndarray]
#: ``platform_kwargs`` that trade physics fidelity for speed (~6x fewer CPU seconds per
#: step): a 5 ms MuJoCo step (slew + settle within ~0.3 s of a 1 ms step with the same
#: tolerances) and settling detected at 1 urad / 1 urad/s / 1e-6 m/s^2 instead of the
#: Platform's 10 nrad, which shortens every stop by ~2.6 s of simulated settling.
FAST_PLATFORM: dict[str, Any] = {
    "timestep": 0.005,
    "servo": ServoSettings(settle_tol_rad=1e-6, settle_rate_tol=1e-6, settle_accel_tol=1e-6)}
#: As :data:`FAST_PLATFORM` with a 10 ms MuJoCo step (one step per IMU sample): ~10x fewer CPU
#: seconds per env step than the default; slew + settle times unbiased on average but up to
#: ~0.6 s (~15 %) off the 1 ms simulation for single moves. For training, not for the numbers.
COARSE_PLATFORM: dict[str, Any] = {**FAST_PLATFORM, "timestep": 0.01}


# ---------------------------------------------------------------------------- helpers
@functools.lru_cache(maxsize=1)
def _default_slew_model() -> SlewTimeModel:
    return SlewTimeModel.default()


# ---------------------------------------------------------------------------- the environment
class StopScheduleEnv(gym.Env):
    """Choose the gimbal's next stop to calibrate an RRINS's biases fast and well.

    Description
    -----------
    A redundant rotating INS (n gyros and n accelerometers, tetrahedral by default, docs/method.md
    §1) sits on a three-axis MuJoCo gimbal. Before a mission its 2n zero biases must be
    estimated from the means of the sensor outputs at a few stationary stops; each stop costs
    the slew to reach it (servo dynamics and settling: far stops cost more) plus its dwell.
    At every step the agent picks the next stop's attitude and dwell. The environment slews
    there, collects the dwell's samples through the sensor error model, reduces them to the
    stop's means, and updates the Cramér-Rao information on the biases (docs/method.md §6.4:
    each stop's attitude is unknown; optional encoder aid). Two stops can be optimal (§6.2),
    but more, shorter or better-ordered stops may do better for the same time.

    ``slew_mode="physics"`` drives the MuJoCo :class:`~rrins_mj.sim.physics.platform.Platform`
    (``slew_to`` then ``dwell``) and a :class:`~rrins_mj.sensors.model.SensorErrorModel` carried
    over the episode (all its error terms apply). ``slew_mode="model"`` replaces the slew
    simulation by the measured slew-time model (``rrins_mj.motion.slewtime.SlewTimeModel``), reaches
    the commanded attitude exactly, and draws each stop's means directly from their exact
    distribution for constant bias plus white noise, ``mean ~ N(H_true C_nb v_n (1 + s) + b,
    sigma^2 / N)``, and the sample variance from ``sigma^2 chi2(N-1) / (N-1)``; bias
    instability, random walks and quantisation are not modelled in that mode (the scale
    factor and misalignment of ``base_errors`` are). It is several hundred times faster and
    meant for training; the two modes give the same bounds to ~2 % (tests/test_env.py).

    Action Space
    ------------
    ``action_type="continuous"``: ``Box(-1, 1, (4,), float32)``, ``a = (a_roll, a_pitch,
    a_heading, a_dwell)`` mapped to roll = 180 deg * a_roll, pitch = ``pitch_limit_deg`` *
    a_pitch (default +-80 deg), heading = 180 deg * a_heading (mod 360), dwell =
    ``dwell_min_s + (a_dwell + 1) / 2 * (dwell_max_s - dwell_min_s)``. Out-of-range actions are
    clipped. :meth:`encode_action` gives the action of a stop in degrees and seconds.

    ``action_type="discrete"``: ``Discrete(K * len(dwell_choices_s))``, action
    ``i = k * len(dwell_choices_s) + j`` = attitude ``catalogue_deg[k]`` with dwell
    ``dwell_choices_s[j]``. The default catalogue (:func:`default_catalogue_deg`, K = 29) is the
    24 axis-aligned cube orientations (the 8 with body y vertical moved to pitch +-80 deg,
    out of gimbal lock) plus the paper's Tab. 2 / Tab. 4 positions not already among them.

    Observation Space
    -----------------
    Flat ``Box(float32)`` of size ``8 + 2n`` (16 for the tetrahedron), only what a real system
    knows (no hidden truth):
    ======  ============================================================================
    index   meaning
    ======  ============================================================================
    0       elapsed time / ``time_budget_s``, clipped to [0, 1]
    1-3     sin of the encoder joint angles (outer, middle, inner)
    4-6     cos of the encoder joint angles
    7       number of stops / ``max_stops``
    8-      ``log10(std_i / target_i)`` per bias (n accelerometers, then n gyros), clipped to
            [-3, log10(prior_i / target_i)]: the Cramér-Rao bound of the information so far,
            evaluated at the *encoder-measured* attitudes with the noise of each stop's mean
            from its *sample* std, plus a weak Gaussian prior (``prior_accel_std_ug``,
            ``prior_gyro_std_dph``, default 1000 ug and 1 deg/h) so that an under-determined
            schedule (one stop, or a singular pair) has finite, prior-limited stds.
    ======  ============================================================================

    Rewards
    -------
    Per bias, the progress ``p_i = ln(u0_i / u_i) / ln(u0_i)`` clipped to [0, 1], with
    ``u_i = std_i / target_i`` and ``u0_i`` its prior value: 0 at the prior, 1 at the target.
    The schedule's progress is ``P = min_i p_i`` (``criterion="worst"``: the largest
    normalised std, default) or ``mean_i p_i`` (``criterion="mean"``, a log-volume measure).
    A step's information gain is ``dP = P_t - P_{t-1}`` (>= 0) and costs ``dt`` = slew +
    settle + dwell seconds. With ``T = time_budget_s``, ``E_t`` the elapsed time after step t
    and ``tau_t = min(E_t, T) / T`` the fraction of the budget used (``E_0 = tau_0 = 0``):
    - ``reward_mode="budget"`` (default, v1): ``reward_info = dP - (tau_t - tau_{t-1})``, and
      when the episode ends ``reward_terminal = success_bonus`` (``B``, default 1) if the
      target is reached, else ``min(0, terminal_weight * (-log10 rms_i u_i))`` (the shortfall
      from the target, never a gain). The return of an episode of N steps is therefore
      ``P_N - tau_N + B`` if it reaches the target and ``P_N - tau_N + min(0, ...)`` if not;
    - ``reward_mode="penalty"``: ``reward_info = dP - dt / T``, and at the end
      ``reward_terminal = terminal_weight * (-log10 rms_i u_i)`` whatever the outcome;
    - ``reward_mode="rate"`` (v0): ``reward_info = dP * reward_time_scale_s / dt``, the
      progress per ``reward_time_scale_s`` (default 60 s) of time spent, and the same terminal
      term as ``"penalty"``.

    **The budget reward ranks every episode that reaches the target above every episode that
    does not** (any policies, seeds, stop counts and ways of ending), provided ``B >= 1``
    (enforced). Proof, for the return ``G = sum_t reward_t``:

    1. The per-step terms telescope: ``G = (P_N - P_0) - (tau_N - tau_0) + reward_terminal``
       with ``P_0 = 0`` and ``tau_0 = 0`` set by :meth:`reset`.
    2. ``0 <= tau_N <= 1`` because ``0 <= min(E_N, T) <= T``, however the episode ends. The
       elapsed time may pass the budget (a slew longer than the time left, a failed settling
       charged ``max_slew_s``), but only ``T`` is charged; a last dwell cut by the budget to
       the whole samples left ends at ``E_N <= T``.
    3. Reaching (``terminated``) means ``u_i <= 1`` for every bias, so every unclipped
       ``p_i = 1 - ln(u_i) / ln(u0_i) >= 1`` and ``P_N = 1`` (exactly, for both criteria);
       the terminal term is ``B``: ``G_reach = 1 - tau_N + B >= B >= 1``.
    4. Not reaching (truncated: budget spent, ``max_stops`` stops, or a failed settling)
       means some ``u_j > 1``, so ``p_j < 1`` and ``P_N < 1`` (the minimum, or the mean with
       one term below 1), while ``tau_N >= 0`` and ``reward_terminal <= 0``:
       ``G_non <= P_N - tau_N < 1``.

    Hence ``G_reach - G_non >= (B - 1) + (1 - P_N) + tau_N > 0``. In floating point
    ``P_N`` may round to 1 when ``u_j`` exceeds 1 by an ulp; the margin is then ``tau_N``,
    at least ``min(1, 2 / (imu_rate_hz * T))`` (6.7e-5 by default, far above the rounding of
    a sum of at most ``max_stops`` terms): the stds leave the prior only through a stop of at
    least 2 IMU samples, and without one ``u = u0 > 1.01`` and ``P_N = 0``. Among reaching
    episodes the faster scores higher; among the others, more progress in less time.
    ``tests/test_env.py`` checks the ranking on constructed progress and time sequences through
    :meth:`reward_terms` (the function :meth:`step` uses) and on real episodes.

    The other two modes have no such guarantee. With ``"penalty"`` an episode that gets
    close fast (``P = 0.99`` in a quarter of the budget, ending on ``max_stops`` with
    ``rms u = 0.9``) returns ``0.99 - 0.25 + 0.05 = 0.79`` and beats one that reaches the
    target late (``1 - 0.9 + 0.05 = 0.15`` with ``rms u = 0.9``). With ``"rate"`` a sum of
    per-step rates is not the episode's rate: many short stops collect more reward than
    fewer long ones for the same progress, and PPO learns to make them and never reach the
    target (v0: return 6.06, 0 % reached).

    Every term is in ``info`` (``reward_info``, ``reward_terminal``); :meth:`reward_terms`
    computes them.

    Starting State
    --------------
    Per episode, through ``self.np_random``: each sensor's bias uniform in
    ``accel_bias_ug`` / ``gyro_bias_dph``, each sensor's white noise (per-sample std) uniform
    in ``accel_noise_ug`` / ``gyro_noise_dph``, the initial attitude uniform in
    ``init_roll_deg``, ``init_pitch_deg``, ``init_heading_deg`` (or
    ``reset(options={"initial_attitude_deg": [roll, pitch, heading]})``, e.g. to start a paper
    schedule on its first stop; the draws are made anyway, so the rest of the episode is the
    same); the gimbal rests there and no stop has been made. The sensor noise stream is seeded
    from ``self.np_random`` too, so ``reset(seed=s)`` reproduces an episode exactly.

    Episode End
    -----------
    ``terminated`` when every bias' normalised std has reached its target (``u_i <= 1``);
    ``truncated`` when the elapsed time reaches ``time_budget_s`` (the last dwell is cut to the
    whole IMU samples left after its slew; the budget counts as spent when less than 2 samples
    remain) or ``max_stops`` stops have been made, or (physics) when a slew
    fails to settle (``info["settling_failed"]``). At the end, ``info`` also holds the true
    biases and, when ``final_estimate`` names an estimator and the schedule is observable, the
    estimate and its true normalised error (evaluation only: never in the observation).

    Info
    ----
    Every step: ``slew_time_s``, ``settle_time_s`` (physics; 0 in model mode, where the model's
    time includes settling), ``dwell_s``, ``step_time_s``, ``elapsed_s``, ``n_stops``,
    ``stop_collected``, ``command_deg``, ``encoder_rad``, ``norm_std`` (u, 2n), ``crlb_std``
    (SI), ``progress``, ``info_gain``, ``reward_info``, ``reward_terminal``. At the end also
    ``final_norm_rms_std``, ``target_reached``, ``settling_failed``, ``schedule_deg``
    ((max_stops, 3) commanded stops, NaN-padded: every info array has a fixed shape),
    ``accel_bias_true``, ``gyro_bias_true``, ``accel_noise_true``, ``gyro_noise_true``,
    ``estimate_accel``, ``estimate_gyro``, ``estimate_norm_error`` ((b_est - b_true) / target),
    ``estimate_norm_rms_error`` and ``estimate_error`` (None, or why there is no estimate).
    :meth:`stop_means` returns the episode's :class:`~rrins_mj.io.stopmeans.StopMeans`.

    Arguments
    ---------
    ``StopScheduleEnv(config)`` with a :class:`~rrins_mj.envs.config.StopScheduleConfig`, or
    its fields as keywords (``StopScheduleEnv(max_stops=8)``, as ``gym.make`` passes them), or
    both (the keywords then change the config). The config's docstring lists every setting
    with its unit and default; ``env.config`` is the one in use.

    Registered ids
    --------------
    The constructor's defaults are ``rrins_mj/StopSchedule-v1``'s configuration; keyword
    arguments of ``gym.make`` override any of them. ``max_episode_steps=None`` for all (an
    episode ends on its own budget and stop limit).

    ===============================  =========  ===========  =========  ========================
    id                               slew_mode  reward_mode  max_stops  constant (rrins_mj.envs)
    ===============================  =========  ===========  =========  ========================
    rrins_mj/StopSchedule-v1         model      budget       16         STOP_SCHEDULE_ID
    rrins_mj/StopSchedulePhysics-v1  physics    budget       16         STOP_SCHEDULE_PHYSICS_ID
    rrins_mj/StopSchedule-v0         physics    rate         8          STOP_SCHEDULE_V0_ID
    ===============================  =========  ===========  =========  ========================

    ``gym.make("rrins_mj/StopSchedule")`` (no version) gives the latest, v1;
    ``gym.make("rrins_mj/StopSchedule-v0")`` still builds v0 exactly as it was, with
    Gymnasium's warning that it is out of date. Everything else (continuous actions, 300 s
    budget, targets, priors, draws, 100 Hz) is the same in all three.

    Version History
    ---------------
    - v1: the configuration PPO trains well on. The new ``reward_mode="budget"`` (every
      episode that reaches the target returns more than every one that does not; see
      Rewards), slews by the slew-time model (``slew_mode="model"``, several hundred times
      faster; the MuJoCo task is ``rrins_mj/StopSchedulePhysics-v1``) and 16 stops. These are
      the constructor's defaults.
    - v0: initial version: MuJoCo physics slews, ``reward_mode="rate"``, 8 stops (then the
      constructor's defaults; registered with them as explicit arguments). PPO farms its
      reward with many short stops that never reach the target.
    """
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, config: StopScheduleConfig | None = None, **settings: Any) -> None:
        super().__init__()
        if config is not None and not isinstance(config, StopScheduleConfig):
            raise ConfigurationError(f"StopScheduleEnv(config=...) must be a "
                                     f"StopScheduleConfig, got {type(config).__name__}")
        try:
            cfg = (StopScheduleConfig(**settings) if config is None
                   else dataclasses.replace(config, **settings))
        except TypeError as exc:   # an unknown keyword
            known = sorted(f.name for f in dataclasses.fields(StopScheduleConfig))
            raise ConfigurationError(f"StopScheduleEnv: {exc}; the settings are {known}") from None
        self.config = cfg
        # the settings the task reads, as attributes
        self.action_type: ActionType = cfg.action_type
        self.slew_mode: SlewMode = cfg.slew_mode
        self.render_mode: RenderMode | None = cfg.render_mode
        self.reward_mode: RewardMode = cfg.reward_mode
        self.criterion: Criterion = cfg.criterion
        self.dwell_mode: str = cfg.dwell_mode
        self.earth: Earth = cfg.resolved_earth
        self.layout: SensorLayout = cfg.resolved_layout
        self.imu_rate_hz: float = cfg.imu_rate_hz
        self.time_budget_s: float = cfg.time_budget_s
        self.max_stops: int = cfg.max_stops
        self.dwell_min_s: float = cfg.dwell_min_s
        self.dwell_max_s: float = cfg.dwell_max_s
        self.dwell_choices_s: tuple[float, ...] = cfg.dwell_choices_s
        self.pitch_limit_deg: float = cfg.pitch_limit_deg
        self.catalogue_deg: np.ndarray = cfg.resolved_catalogue_deg
        self.base_errors: SensorErrors | None = cfg.base_errors
        self.reward_time_scale_s: float = cfg.reward_time_scale_s
        self.terminal_weight: float = cfg.terminal_weight
        self.success_bonus: float = cfg.success_bonus
        self.final_estimate: str | None = cfg.final_estimate
        self.timestep_s: float = cfg.timestep_s
        self.max_slew_s: float = cfg.max_slew_s
        self.platform_kwargs: dict[str, Any] = cfg.platform_kwargs or {}
        self.render_width: int = cfg.render_width
        self.render_height: int = cfg.render_height
        self.H = self.layout.H
        n = self.layout.n
        cat = self.catalogue_deg
        action_type, render_mode, slew_mode = cfg.action_type, cfg.render_mode, cfg.slew_mode
        slew_time_model = cfg.slew_time_model
        self.target_std = cfg.target_std
        self.prior_std = cfg.prior_std
        self.encoder_std = cfg.encoder_std
        self._ranges = cfg.draw_ranges

        r = self._ranges
        self._draw_lo = np.concatenate([np.full(n, x[0]) for x in r.per_sensor]
                                       + [[a[0] for a in r.attitude]])
        self._draw_hi = np.concatenate([np.full(n, x[1]) for x in r.per_sensor]
                                       + [[a[1] for a in r.attitude]])
        self._draw_span = self._draw_hi - self._draw_lo
        self._min_stop_s = 2.0 / self.imu_rate_hz
        self._model_constants()
        self._info = BiasInformation(self.H, self.earth, self.target_std, self.prior_std,
                                     self.encoder_std)
        self._log10_u0 = np.log10(self.prior_std / self.target_std)
        self._ln_u0 = np.log(self.prior_std / self.target_std)
        self._u0 = self.prior_std / self.target_std
        self._neg_inv_log10_u0 = -1.0 / self._log10_u0
        self._n_biases = 2 * n
        self._fw_n = np.column_stack((self.earth.f_n, self.earth.omega_ie_n))

        # spaces
        self._n_discrete = len(cat) * len(self.dwell_choices_s)   # discrete actions
        self.action_space: spaces.Box | spaces.Discrete
        if action_type == "continuous":
            self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(self._n_discrete)
        low = np.concatenate(([0.0], -np.ones(6), [0.0], np.full(2 * n, -3.0)))
        high = np.concatenate(([1.0], np.ones(6), [1.0], self._log10_u0))
        self._obs_low = low.astype(np.float32)
        self._obs_high = high.astype(np.float32)
        self.observation_space: spaces.Box = spaces.Box(self._obs_low, self._obs_high,
                                                        dtype=np.float32)
        self._obs_buf = np.zeros(self._obs_low.shape, dtype=np.float32)

        if render_mode == "rgb_array":

            prefer_egl_if_headless()  # before the first mujoco import
        self._platform: Platform | None = None          # physics mode only
        self._render_platform: Platform | None = None   # model mode: built on the first render()
        self._slew_model: SlewTimePredictor | None = slew_time_model
        if slew_mode == "physics":
            self._platform = self._make_platform()
        elif self._slew_model is None:
            try:
                self._slew_model = _default_slew_model()
            except ImportError as exc:
                raise ConfigurationError(
                    "StopScheduleEnv(slew_mode='model') needs "
                    "rrins_mj.motion.slewtime.SlewTimeModel; "
                    "pass slew_time_model=<object with predict(q_from, q_to)> or use "
                    "slew_mode='physics'") from exc
        # the fast one-pair form, when the model offers one (SlewTimeModel does)
        fast = getattr(self._slew_model, "scalar_predictor", None)
        self._slew_fast: Callable[[tuple[float, ...], tuple[float, ...]], float] | None = (
            fast() if fast is not None else None)
        self._episode_ready = False

    # ------------------------------------------------------------------ construction helpers
    def _make_platform(self) -> Platform:
        from rrins_mj.sim.physics.platform import Platform

        kw: dict[str, Any] = dict(earth=self.earth, layout=self.layout,
                                  imu_rate_hz=self.imu_rate_hz, timestep=self.timestep_s,
                                  max_slew_s=self.max_slew_s)
        kw.update(self.platform_kwargs)
        return Platform(**kw)

    def _model_constants(self) -> None:
        """Sensor axes and gains of the model-mode draw (from ``base_errors``; fixed)."""
        n = self.layout.n
        e = self.base_errors
        if e is None:
            H_acc = H_gyr = self.H
        else:
            H_acc, H_gyr = (np.asarray(x, dtype=float) for x in e.true_axes(self.H))
            sa = 1.0 + np.broadcast_to(np.asarray(e.accel_scale, dtype=float), (n,))
            sg = 1.0 + np.broadcast_to(np.asarray(e.gyro_scale, dtype=float), (n,))
            H_acc = sa[:, None] * H_acc
            H_gyr = sg[:, None] * H_gyr
        self._m_H2 = np.concatenate((H_acc, H_gyr))            # (2n, 3)
        # (2n, 2) product raveled: accelerometer i reads column 0, gyro i column 1
        self._pick = np.concatenate((2 * np.arange(n), 2 * np.arange(n, 2 * n) + 1))

    def _sensor_errors(self) -> SensorErrors:
        """This episode's SensorErrors: ``base_errors`` with the drawn biases and noise."""
        n = self.layout.n
        base = self.base_errors if self.base_errors is not None else SensorErrors.ideal(n)
        b, s = self._bias, self._sigma
        return dataclasses.replace(base, accel_bias=b[:n], gyro_bias=b[n:], accel_noise=s[:n],
                                   gyro_noise=s[n:])

    # ------------------------------------------------------------------ action mapping
    def decode_action(self, action: ArrayLike) -> tuple[float, float, float, float]:
        """The stop an action asks for: (roll, pitch, heading) in rad and dwell in s."""
        if self.action_type == "continuous":
            try:
                arr = np.asarray(action, dtype=float)
            except (TypeError, ValueError):
                arr = np.zeros(0)
            if arr.shape != (4,):   # the Box's shape: a (2, 2) or (1, 4) is another action
                shape = f"of shape {arr.shape} " if arr.size else ""
                raise ConfigurationError(f"action {shape}must be 4 numbers in [-1, 1] (roll, "
                                         "pitch, heading, dwell), shape (4,)")
            raw = arr.tolist()
            if not all(math.isfinite(x) for x in raw):
                raise ConfigurationError(f"action {raw} holds NaN or inf; give 4 finite "
                                         "numbers in [-1, 1] (roll, pitch, heading, dwell)")
            a = [min(1.0, max(-1.0, x)) for x in raw]
            roll = math.pi * a[0]
            pitch = math.radians(self.pitch_limit_deg) * a[1]
            heading = (math.pi * a[2]) % _TWO_PI
            dwell = self.dwell_min_s + 0.5 * (a[3] + 1.0) * (self.dwell_max_s - self.dwell_min_s)
            return float(roll), float(pitch), float(heading), float(dwell)
        try:
            a0 = np.asarray(action).reshape(())
            if not np.isfinite(a0) or a0 != np.round(a0):
                raise ValueError
            i = int(a0)
        except (TypeError, ValueError):
            raise ConfigurationError(f"action {action!r} must be an integer in "
                                     f"Discrete({self._n_discrete})") from None
        if not 0 <= i < self._n_discrete:
            raise ConfigurationError(f"action {i} is outside Discrete({self._n_discrete})")
        k, j = divmod(i, len(self.dwell_choices_s))
        roll, pitch, heading = np.radians(self.catalogue_deg[k])
        return float(roll), float(pitch), float(heading), self.dwell_choices_s[j]

    def encode_action(self, roll_deg: float, pitch_deg: float, heading_deg: float,
                      dwell_s: float) -> np.ndarray | int:
        """The action that asks for a stop (the inverse of :meth:`decode_action`).

        Continuous: the Box action (float32, shape (4,)); roll is wrapped to [-180, 180],
        heading to [-180, 180) and dwell must lie in [dwell_min_s, dwell_max_s]. Discrete: the
        index of the catalogue attitude with the same DCM and of the nearest dwell choice.
        """
        if self.action_type == "continuous":
            if not self.dwell_min_s <= dwell_s <= self.dwell_max_s:
                raise ConfigurationError(f"dwell_s={dwell_s!r} is outside [{self.dwell_min_s:g},"
                                         f" {self.dwell_max_s:g}]")
            if abs(pitch_deg) > self.pitch_limit_deg:
                raise ConfigurationError(f"pitch_deg={pitch_deg!r} exceeds the pitch limit "
                                         f"{self.pitch_limit_deg:g}")
            r = (roll_deg + 180.0) % 360.0 - 180.0
            r = 180.0 if r == -180.0 and roll_deg > 0 else r
            h = (heading_deg + 180.0) % 360.0 - 180.0
            span = self.dwell_max_s - self.dwell_min_s
            d = 2.0 * (dwell_s - self.dwell_min_s) / span - 1.0 if span > 0 else 0.0
            return np.array([r / 180.0, pitch_deg / self.pitch_limit_deg, h / 180.0, d],
                            dtype=np.float32)

        C = attitude_to_dcm(*np.radians([roll_deg, pitch_deg, heading_deg]))
        cat = attitude_to_dcm(*np.radians(self.catalogue_deg).T)
        hits = np.flatnonzero(np.all(np.abs(cat - C) < 1e-6, axis=(1, 2)))
        if len(hits) == 0:
            raise ConfigurationError(f"attitude [{roll_deg}, {pitch_deg}, {heading_deg}] deg is "
                                     "not in the discrete catalogue (env.catalogue_deg)")
        j = int(np.argmin(np.abs(np.array(self.dwell_choices_s) - dwell_s)))
        return int(hits[0]) * len(self.dwell_choices_s) + j

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        n = self.layout.n
        # one draw for every per-sensor quantity: [accel bias, gyro bias, accel noise, gyro
        # noise] (n each), then the attitude; the noise stream follows on the same generator
        x = self._draw_lo + self._draw_span * rng.random(self._draw_lo.shape[0])
        if self._platform is None:  # model mode: the stop means' unit normals, drawn at once
            self._z = rng.standard_normal((self.max_stops, self._n_biases))
        self._bias = x[:2 * n]
        self._sigma = x[2 * n:4 * n]
        roll, pitch, heading = x[4 * n:].tolist()
        if options and options.get("initial_attitude_deg") is not None:
            att = np.asarray(options["initial_attitude_deg"], dtype=float)
            if att.shape != (3,) or not np.all(np.isfinite(att)) \
                    or abs(att[1]) > self.pitch_limit_deg:
                raise ConfigurationError(
                    f"reset options initial_attitude_deg={options['initial_attitude_deg']!r}: "
                    f"give [roll, pitch, heading] deg with |pitch| <= {self.pitch_limit_deg:g}")
            roll, pitch, heading = np.radians(att).tolist()
        heading %= _TWO_PI
        self._init_attitude = (roll, pitch, heading)
        if self._platform is not None:

            self._platform.reset(*np.degrees((roll, pitch, heading)))
            self._error_model = SensorErrorModel(self._sensor_errors(), self.H,
                                                 self.imu_rate_hz, rng)
            self._encoder = np.asarray(self._platform.encoder(), dtype=float).copy()
        else:
            self._enc_t = ((-heading + math.pi) % _TWO_PI - math.pi, pitch, roll)
            self._encoder = np.array(self._enc_t)
        self._info.reset()
        self._elapsed = 0.0
        self._stops: dict[str, list[Any]] = {k: [] for k in _STOP_KEYS}
        self._norm_std = self._u0
        self._log10_u = self._log10_u0
        self._progress = 0.0
        self._episode_ready = True
        info = {"elapsed_s": 0.0, "n_stops": 0, "norm_std": self._u0.copy(), "progress": 0.0,
                "initial_attitude_deg": np.degrees(self._init_attitude)}
        return self._observation(), info

    def step(self, action: ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._episode_ready:
            raise gym.error.ResetNeeded("call reset() before step()")
        roll, pitch, heading, dwell = self.decode_action(action)
        q_to = ((-heading + math.pi) % _TWO_PI - math.pi, pitch, roll)
        remaining = self.time_budget_s - self._elapsed
        settling_failed = False
        platform = self._platform
        if platform is None:
            if self._slew_fast is not None:
                slew_s = float(self._slew_fast(self._enc_t, q_to))
            else:
                model = self._slew_model
                assert model is not None   # model mode always has one (__init__)
                slew_s = float(model.predict(np.asarray(self._encoder), q_to))
            settle_s = 0.0
            n_samp = self._dwell_samples(dwell, remaining - slew_s)
            dwell_s = n_samp / self.imu_rate_hz
            self._enc_t = q_to
            self._encoder = np.array(q_to)
            stop = self._model_stop(q_to, n_samp) if n_samp >= 2 else None
        else:
            try:
                stop, slew_s, settle_s, dwell_s = self._physics_stop(
                    platform, roll, pitch, heading, dwell, remaining)
            except SettlingError as exc:
                warnings.warn(f"StopScheduleEnv: slew did not settle ({exc}); episode truncated",
                              RuntimeWarning, stacklevel=2)
                settling_failed = True
                stop, slew_s, settle_s, dwell_s = None, self.max_slew_s, 0.0, 0.0
            self._encoder = np.asarray(platform.encoder(), dtype=float).copy()
        dt = slew_s + settle_s + dwell_s
        elapsed_before = self._elapsed
        self._elapsed += dt

        if stop is not None:
            mean, std, count, dcm_true, enc, C_enc = stop
            inv_var = count / (std * std) if self._platform is None else \
                count / np.maximum(std * std, 1e-300)
            self._info.add_stop(C_enc, inv_var, mean)
            self._norm_std = self._info.normalised_std()
            self._log10_u = np.log10(self._norm_std)
            st = self._stops
            st["mean"].append(mean)
            st["std"].append(std)
            st["count"].append(count)
            st["dcm_true"].append(dcm_true)
            st["encoder"].append(enc)
            st["duration"].append(dwell_s)
            st["command"].append((roll, pitch, heading))
        progress = self._progress_of(self._log10_u)
        gain = progress - self._progress
        self._progress = progress
        n_stops = len(self._stops["count"])
        terminated = bool(self._norm_std.max() <= 1.0)
        # the budget is spent when not even 2 IMU samples fit any more
        truncated = (not terminated) and (self._elapsed > self.time_budget_s - self._min_stop_s
                                          or n_stops >= self.max_stops or settling_failed)
        reward_info, reward_terminal = self.reward_terms(
            gain, dt, elapsed_before, self._elapsed, terminated or truncated, terminated,
            self._norm_std)
        info = {"slew_time_s": slew_s, "settle_time_s": settle_s, "dwell_s": dwell_s,
                "step_time_s": dt, "elapsed_s": self._elapsed, "n_stops": n_stops,
                "stop_collected": stop is not None,
                "command_deg": np.degrees((roll, pitch, heading)),
                "encoder_rad": self._encoder, "norm_std": self._norm_std,   # fresh arrays per step
                "crlb_std": self._norm_std * self.target_std, "progress": progress,
                "info_gain": gain, "reward_info": reward_info}
        if terminated or truncated:
            u = self._norm_std
            rms = math.sqrt(float(u @ u) / u.shape[0])
            info["final_norm_rms_std"] = rms
            info["target_reached"] = terminated
            info["settling_failed"] = settling_failed
            info.update(self._evaluation())
            self._episode_ready = False
        info["reward_terminal"] = reward_terminal
        reward = float(reward_info + reward_terminal)
        return self._observation(), reward, terminated, bool(truncated), info

    def _dwell_samples(self, dwell_s: float, time_left_s: float) -> int:
        """Whole IMU samples of a dwell: the nearest to ``dwell_s``, at most ``time_left_s``."""
        want = int(round(dwell_s * self.imu_rate_hz))
        cap = int(math.floor(max(time_left_s, 0.0) * self.imu_rate_hz + 1e-6))
        return min(want, cap)

    def reward_terms(self, gain: float, dt: float, elapsed_before_s: float, elapsed_s: float,
                     done: bool, reached: bool, norm_std: ArrayLike) -> tuple[float, float]:
        """``(reward_info, reward_terminal)`` of one step: :meth:`step`'s only reward formula.

        Parameters
        ----------
        gain : float
            ``dP``, the step's change of progress.
        dt : float
            The step's slew + settle + dwell time, s.
        elapsed_before_s, elapsed_s : float
            Episode time before and after the step, s (``elapsed_s = elapsed_before_s + dt``).
        done : bool
            The episode ends with this step (terminated or truncated).
        reached : bool
            Every bias reached its target (``terminated``); implies ``done``.
        norm_std : ndarray, shape (2n,)
            ``u`` after the step (used only when ``done``).

        See the class docstring (Rewards) for the definitions and the budget mode's guarantee.
        """
        if self.reward_mode == "budget":  # the time fraction min(elapsed, T) / T: sum in [0, 1]
            return budget_reward_terms(gain, elapsed_before_s, elapsed_s, self.time_budget_s,
                                       done, reached, norm_std, self.success_bonus,
                                       self.terminal_weight)
        if self.reward_mode == "rate":
            reward_info = gain * self.reward_time_scale_s / max(dt, 1e-3)
        else:
            reward_info = gain - dt / self.time_budget_s
        if not done:
            return reward_info, 0.0
        return reward_info, self.terminal_weight * -math.log10(rms(norm_std))

    def _progress_of(self, log10_u: np.ndarray) -> float:
        """Progress ``P`` of the normalised stds whose log10 is ``log10_u``."""
        return progress_of(log10_u, self._neg_inv_log10_u0, self.criterion)

    def _model_stop(self, q: tuple[float, float, float], n_samp: int) -> _Stop:
        """Stop means drawn from their exact Gaussian distribution (white noise, constant bias)."""
        C_bn = joints_to_dcm(q[0], q[1], q[2])
        # ideal readings [H_acc C_nb f_n; H_gyr C_nb omega_n]: one (2n, 3) @ (3, 2) product
        ideal = self._m_H2.dot(C_bn.T.dot(self._fw_n)).ravel()[self._pick]
        k = len(self._stops["count"])
        z = self._z[k]
        chi = self.np_random.chisquare(n_samp - 1, size=self._n_biases)
        sig = self._sigma
        mean = ideal + self._bias + sig * z * (1.0 / math.sqrt(n_samp))
        std = sig * np.sqrt(chi * (1.0 / (n_samp - 1)))
        return (mean, std, n_samp, C_bn, self._encoder, C_bn)

    def _physics_stop(self, platform: Platform, roll: float, pitch: float, heading: float,
                      dwell: float, remaining: float) -> tuple[_Stop | None, float, float, float]:
        """Slew the MuJoCo gimbal, then dwell; samples through the sensor error model."""
        seg = platform.slew_to(*np.degrees((roll, pitch, heading)))
        slew_s = float(seg.slew_time_s)
        settle_s = float(seg.settle_time_s)
        if len(seg.t):  # keep the error model's state (noise stream, drifts) continuous
            self._error_model.apply(seg.f_b, seg.omega_b, n_samples=len(seg.t))
        n_samp = self._dwell_samples(dwell, remaining - slew_s - settle_s)
        dwell_s = n_samp / self.imu_rate_hz
        if n_samp < 2:
            return None, slew_s, settle_s, dwell_s
        seg = platform.dwell(dwell_s, mode=self.dwell_mode)
        if seg.stationary:  # identical samples: the error model takes one, repeated N times
            out = self._error_model.apply(seg.f_b[:1], seg.omega_b[:1], n_samples=len(seg.t))
        else:
            out = self._error_model.apply(seg.f_b, seg.omega_b, n_samples=len(seg.t))
        accel = np.asarray(out.accel)
        gyro = np.asarray(out.gyro)
        cnt = accel.shape[0]
        enc = np.asarray(seg.encoder, dtype=float).mean(axis=0)
        dcm_true = np.asarray(seg.C_bn[-1], dtype=float)
        both = np.concatenate((accel, gyro), axis=1)
        C_enc = joints_to_dcm(enc[0], enc[1], enc[2])
        return ((both.mean(axis=0), both.std(axis=0, ddof=1), cnt, dcm_true, enc, C_enc),
                slew_s, settle_s, dwell_s)

    def stop_means(self) -> StopMeans:
        """The episode's stops so far as a :class:`~rrins_mj.io.stopmeans.StopMeans`.

        ``meta`` holds the true biases and noise (simulation truth) for evaluation.
        """
        s = self._stops
        n = self.layout.n
        K = len(s["count"])
        if K == 0:
            e = np.zeros((0, n))
            return StopMeans(e, e, np.zeros(0, int), axes=self.H, meta=self._truth())
        mean, std = np.array(s["mean"]), np.array(s["std"])
        return StopMeans(mean[:, :n], mean[:, n:], np.array(s["count"]), std[:, :n],
                         std[:, n:], np.array(s["dcm_true"]), np.array(s["encoder"]),
                         np.array(s["duration"], dtype=float), self.H, meta=self._truth())

    def _truth(self) -> dict[str, np.ndarray]:
        n = self.layout.n
        return {"accel_bias_true": self._bias[:n].copy(), "gyro_bias_true": self._bias[n:].copy(),
                "accel_noise_true": self._sigma[:n].copy(),
                "gyro_noise_true": self._sigma[n:].copy()}

    def _evaluation(self) -> dict[str, Any]:
        """End-of-episode truth and, when observable, a real estimate and its true error."""
        out: dict[str, Any] = dict(self._truth())
        # fixed shape (max_stops, 3), NaN after the last stop: vector envs stack infos
        sched = np.full((self.max_stops, 3), np.nan)
        if self._stops["command"]:
            cmd = np.degrees(np.array(self._stops["command"]))
            sched[:len(cmd)] = cmd
        out["schedule_deg"] = sched
        out["estimate_error"] = None
        if self.final_estimate is None:
            return out
        # observable only if the data, not the prior, bound every bias
        if len(self._stops["count"]) < 2 or (self._norm_std > 1e-2 * self._u0).any():
            out["estimate_error"] = "schedule not observable (bound still prior-limited)"
            return out
        n = self.layout.n
        if self.final_estimate == "linear":
            b_est = self._info.estimate() * self.target_std
        else:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    est = estimate_biases(self.stop_means(), earth=self.earth, axes=self.H,
                                          method=self.final_estimate)
            except (RrinsError, ImportError, np.linalg.LinAlgError) as exc:
                out["estimate_error"] = f"{type(exc).__name__}: {exc}"
                return out
            b_est = np.concatenate((np.asarray(est.accel, float), np.asarray(est.gyro, float)))
        err = (b_est - self._bias) / self.target_std
        out["estimate_accel"] = b_est[:n]
        out["estimate_gyro"] = b_est[n:]
        out["estimate_norm_error"] = err
        out["estimate_norm_rms_error"] = math.sqrt(float(err @ err) / err.shape[0])
        return out

    def _observation(self) -> np.ndarray:
        q0, q1, q2 = self._encoder.tolist()
        obs = self._obs_buf
        sin, cos = math.sin, math.cos
        obs[:8] = (min(1.0, self._elapsed / self.time_budget_s), sin(q0), sin(q1), sin(q2),
                   cos(q0), cos(q1), cos(q2), len(self._stops["count"]) / self.max_stops)
        obs[8:] = self._log10_u
        # only the log-stds can leave the box (below -3; above is impossible: prior)
        return np.maximum(obs, self._obs_low)

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        p = self._platform
        if p is None:  # model mode: a platform only to pose and draw the gimbal
            if self._render_platform is None:
                self._render_platform = self._make_platform()
            p = self._render_platform
            q = self._encoder
            p.reset(*np.degrees((float(q[2]), float(q[1]), float(-q[0]))))
        return np.array(p.render(camera="gimbal_view", width=self.render_width,
                                 height=self.render_height))

    def close(self) -> None:
        for p in (self._platform, self._render_platform):
            if p is not None:
                p.close()
        super().close()
