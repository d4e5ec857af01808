"""The settings of the stop-schedule environment, checked once, in one frozen object.

:class:`StopScheduleConfig` holds every argument of
:class:`~rrins_mj.envs.stop_schedule.StopScheduleEnv` with its default (the defaults are
``rrins_mj/StopSchedule-v1``'s) and refuses a bad one with a message naming it. The
environment is built from one (``StopScheduleEnv(config)``) or from its keywords
(``StopScheduleEnv(max_stops=8)``, as ``gym.make`` passes them); ``env.config`` is the one it
uses. The SI quantities the task needs (targets, priors, draw ranges) are derived here, so the
environment module holds the task only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Literal, Protocol, get_args

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_to_dcm, dcm_to_attitude
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.core.paper import TAB2_GROUPS_DEG, TAB4_POSITIONS_DEG
from rrins_mj.core.units import ARCSEC, DPH, UG
from rrins_mj.io.scenario import DWELL_MODES
from rrins_mj.sensors.errors import SensorErrors

__all__ = ["ACTION_TYPES", "CRITERIA", "PITCH_LIMIT_DEG", "RENDER_MODES", "REWARD_MODES",
           "SLEW_MODES", "ActionType", "Criterion", "RenderMode", "RewardMode", "SlewMode",
           "DrawRanges", "SlewTimePredictor", "StopScheduleConfig", "cube_orientations_deg",
           "default_catalogue_deg"]

#: What an action is: a Box of 4 numbers in [-1, 1], or an index into the catalogue x dwells.
ActionType = Literal["continuous", "discrete"]
#: How a stop's slew is made: MuJoCo physics, or the slew-time model (exact attitude).
SlewMode = Literal["physics", "model"]
#: The reward (the environment's docstring, Rewards).
RewardMode = Literal["budget", "penalty", "rate"]
#: How the per-bias progress is combined: the worst bias, or the mean over the biases.
Criterion = Literal["worst", "mean"]
#: What ``render()`` returns: an RGB image.
RenderMode = Literal["rgb_array"]
#: Every value of :data:`ActionType`.
ACTION_TYPES: tuple[ActionType, ...] = get_args(ActionType)
#: Every value of :data:`SlewMode`.
SLEW_MODES: tuple[SlewMode, ...] = get_args(SlewMode)
#: Every value of :data:`RewardMode`.
REWARD_MODES: tuple[RewardMode, ...] = get_args(RewardMode)
#: Every value of :data:`Criterion`.
CRITERIA: tuple[Criterion, ...] = get_args(Criterion)
#: Every value of :data:`RenderMode`.
RENDER_MODES: tuple[RenderMode, ...] = get_args(RenderMode)
#: Largest ``|pitch|`` an action may command, deg (the gimbal's middle joint stops at 85 deg).
PITCH_LIMIT_DEG = 80.0


class SlewTimePredictor(Protocol):
    """What model-mode slews need: the slew time between two joint configurations.

    :class:`~rrins_mj.motion.slewtime.SlewTimeModel` is one; it also offers
    ``scalar_predictor()``, a faster form for one pair of float triples, which the environment
    uses when the object has it.
    """

    def predict(self, q_from: ArrayLike, q_to: ArrayLike) -> Any:
        """Slew (and settle) time from joint angles ``q_from`` to ``q_to`` (rad), s."""


@dataclass(frozen=True, eq=False)
class DrawRanges:
    """The (low, high) of each per-episode draw, SI (:attr:`StopScheduleConfig.draw_ranges`).

    Each field is an ndarray of shape (2,): the biases and white noise per sensor in m/s^2
    (accelerometers) and rad/s (gyros), the initial attitude angles in rad.
    """

    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    accel_noise: np.ndarray
    gyro_noise: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray

    @property
    def per_sensor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The ranges drawn once per sensor, in draw order: accel bias, gyro bias, accel
        noise, gyro noise."""
        return self.accel_bias, self.gyro_bias, self.accel_noise, self.gyro_noise

    @property
    def attitude(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The initial attitude's ranges, in draw order: roll, pitch, heading."""
        return self.roll, self.pitch, self.heading


def _range(name: str, value: Iterable[float], *, lo: float = -math.inf,
           hi: float = math.inf) -> tuple[float, float]:
    """Validate a (low, high) range argument."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigurationError(f"StopScheduleEnv({name}={value!r}): give a (low, high) pair "
                                 "of numbers") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a > b or a < lo or b > hi:
        raise ConfigurationError(f"StopScheduleEnv({name}={value!r}): need low <= high within "
                                 f"[{lo:g}, {hi:g}]")
    return a, b


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (math.isfinite(v) and v > 0):
        raise ConfigurationError(f"StopScheduleEnv({name}={value!r}) must be a finite number > 0")
    return v


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v):
        raise ConfigurationError(f"StopScheduleEnv({name}={value!r}) must be a finite number")
    return v


# ---------------------------------------------------------------------- action catalogue
def cube_orientations_deg(pitch_limit_deg: float = PITCH_LIMIT_DEG) -> np.ndarray:
    """The 24 axis-aligned orientations of the IMU (rotations of the cube) as gimbal attitudes.

    Parameters
    ----------
    pitch_limit_deg : float
        Largest reachable ``|pitch|``, deg. The 8 orientations with the body y axis vertical need
        pitch = +-90 deg (gimbal lock, out of the joint range); they are replaced by the same
        (roll, heading) at pitch = +-``pitch_limit_deg``.

    Returns
    -------
    ndarray, shape (24, 3)
        [roll, pitch, heading] in deg, rounded to 1e-9 deg; heading in [0, 360).
    """
    mats = []
    for perm in ((0, 1, 2), (1, 2, 0), (2, 0, 1), (0, 2, 1), (2, 1, 0), (1, 0, 2)):
        for signs in np.ndindex(2, 2, 2):
            M = np.zeros((3, 3))
            for r, (c, s) in enumerate(zip(perm, signs, strict=True)):
                M[r, c] = -1.0 if s else 1.0
            if np.linalg.det(M) > 0:
                mats.append(M)
    roll, pitch, heading = dcm_to_attitude(np.array(mats))
    att = np.degrees(np.stack([roll, pitch, heading], axis=-1))
    lock = np.abs(att[:, 1]) > 89.0
    att[lock, 1] = np.sign(att[lock, 1]) * pitch_limit_deg
    att = np.round(att, 9) + 0.0
    att[:, 2] = np.mod(att[:, 2], 360.0)
    att[:, 2] = np.where(np.isclose(att[:, 2], 360.0), 0.0, att[:, 2])
    att[:, 0] = np.where(np.isclose(att[:, 0], -180.0), 180.0, att[:, 0])
    return att


def default_catalogue_deg(pitch_limit_deg: float = PITCH_LIMIT_DEG) -> np.ndarray:
    """The discrete action catalogue: the 24 cube orientations, then the paper's positions.

    The paper's Tab. 2 / Tab. 4 positions (docs/method.md §4) are appended in Tab. 4 order, except
    those that equal a cube orientation ([0, 0, 0], [90, 0, 90], [0, 0, 90]); the Tab. 2 pairs
    are all among the Tab. 4 positions. Result: 29 attitudes.

    Returns
    -------
    ndarray, shape (K, 3)
        [roll, pitch, heading], deg.
    """
    cube = cube_orientations_deg(pitch_limit_deg)
    extra = [p for g in TAB2_GROUPS_DEG.values() for p in g] + list(TAB4_POSITIONS_DEG)
    out = list(cube)
    dcms = [attitude_to_dcm(*np.radians(a)) for a in out]
    for p in extra:
        C = attitude_to_dcm(*np.radians(p))
        if not any(np.allclose(C, D, atol=1e-9) for D in dcms):
            out.append(np.array(p, dtype=float))
            dcms.append(C)
    return np.array(out)



@dataclass(frozen=True, eq=False)
class StopScheduleConfig:
    """Every setting of the stop-schedule environment (units in the names; defaults = v1).

    Parameters
    ----------
    action_type : {"continuous", "discrete"}, default "continuous"
    slew_mode : {"model", "physics"}, default "model"
    render_mode : {None, "rgb_array"}
    earth : Earth, default Earth.paper()
    layout : SensorLayout or str, default tetrahedron
    imu_rate_hz : float, default 100
    time_budget_s : float, default 300
    max_stops : int, default 16
    dwell_min_s, dwell_max_s : float, default 5, 120 (continuous dwell range)
    dwell_choices_s : tuple of float, default (15, 30, 60) (discrete dwells)
    catalogue_deg : array (K, 3) or None, default
        :func:`default_catalogue_deg`
    pitch_limit_deg : float, default 80
    target_accel_std_ug, target_gyro_std_dph : float, default 5 ug, 1e-4 deg/h (the paper's
        Group 3 with 60 s dwells reaches about 1.1 and 0.9 of them)
    prior_accel_std_ug, prior_gyro_std_dph : float, default 1000 ug, 1 deg/h
    encoder_std_arcsec : float or None, default None (joint bound: attitude per stop unknown);
        a number: one common unknown attitude and an isotropic error of that std about each
        axis of every stop's encoder attitude (``EncoderModel(per_axis=False)``)
    accel_bias_ug, gyro_bias_dph : (low, high), default (-500, 500) ug, (-0.05, 0.05) deg/h
    accel_noise_ug, gyro_noise_dph : (low, high), default (4, 6) ug, (0.004, 0.006) deg/h
    init_roll_deg, init_pitch_deg, init_heading_deg : (low, high), default (-180, 180),
        (-60, 60), (0, 360)
    base_errors : SensorErrors or None, the error terms other than the drawn biases and
        white noise (default none); physics mode applies all of them, model mode only the
        scale factors and misalignments
    reward_mode : {"budget", "penalty", "rate"}, default "budget"
    criterion : {"worst", "mean"}, default "worst"
    reward_time_scale_s : float, default 60 ("rate")
    terminal_weight : float, default 1
    success_bonus : float >= 1, default 1 ("budget": the terminal reward for reaching the
        target)
    final_estimate : str or None, default "linear": the estimate reported at the end, "linear"
        (the joint ML estimate linearised at the encoder attitudes, ~free), a registered
        ``estimate_biases`` method (~10 ms each) or None
    slew_time_model : object with ``predict(q_from, q_to) -> s`` or None (model mode; None =
        ``SlewTimeModel.default()``)
    dwell_mode : {"closed", "physics"} (physics slews: how the dwell is generated)
    timestep_s, max_slew_s : float, MuJoCo timestep and settling give-up time (physics)
    platform_kwargs : dict or None, more :class:`~rrins_mj.sim.physics.platform.Platform`
    arguments, e.g.
        ``FAST_PLATFORM`` (5 ms step, looser settling: ~6x faster physics steps) or
        ``COARSE_PLATFORM`` (10 ms: ~10x)
    render_width, render_height : int, default 480, 360

    Raises
    ------
    ConfigurationError
        A setting out of its range, naming it and what is allowed.
    """

    action_type: ActionType = "continuous"
    slew_mode: SlewMode = "model"
    render_mode: RenderMode | None = None
    earth: Earth | None = None
    layout: SensorLayout | str | None = None
    imu_rate_hz: float = 100.0
    time_budget_s: float = 300.0
    max_stops: int = 16
    dwell_min_s: float = 5.0
    dwell_max_s: float = 120.0
    dwell_choices_s: tuple[float, ...] = (15.0, 30.0, 60.0)
    catalogue_deg: ArrayLike | None = None
    pitch_limit_deg: float = PITCH_LIMIT_DEG
    target_accel_std_ug: float = 5.0
    target_gyro_std_dph: float = 1e-4
    prior_accel_std_ug: float = 1000.0
    prior_gyro_std_dph: float = 1.0
    encoder_std_arcsec: float | None = None
    accel_bias_ug: tuple[float, float] = (-500.0, 500.0)
    gyro_bias_dph: tuple[float, float] = (-0.05, 0.05)
    accel_noise_ug: tuple[float, float] = (4.0, 6.0)
    gyro_noise_dph: tuple[float, float] = (0.004, 0.006)
    init_roll_deg: tuple[float, float] = (-180.0, 180.0)
    init_pitch_deg: tuple[float, float] = (-60.0, 60.0)
    init_heading_deg: tuple[float, float] = (0.0, 360.0)
    base_errors: SensorErrors | None = None
    reward_mode: RewardMode = "budget"
    criterion: Criterion = "worst"
    reward_time_scale_s: float = 60.0
    terminal_weight: float = 1.0
    success_bonus: float = 1.0
    final_estimate: str | None = "linear"
    slew_time_model: SlewTimePredictor | None = None
    dwell_mode: str = "closed"
    timestep_s: float = 0.001
    max_slew_s: float = 60.0
    platform_kwargs: dict[str, Any] | None = None
    render_width: int = 480
    render_height: int = 360

    def __post_init__(self) -> None:
        self._check_choices()
        earth = Earth.paper() if self.earth is None else self.earth
        if not isinstance(earth, Earth):
            raise ConfigurationError("StopScheduleEnv(earth=...) must be an rrins_mj.Earth")
        self._set("earth", earth)
        self._set("layout", get_layout("tetrahedron" if self.layout is None else self.layout))
        for name in ("imu_rate_hz", "time_budget_s", "reward_time_scale_s", "timestep_s",
                     "max_slew_s", "target_accel_std_ug", "target_gyro_std_dph",
                     "prior_accel_std_ug", "prior_gyro_std_dph"):
            self._set(name, _positive(name, getattr(self, name)))
        self._check_schedule()
        if self.encoder_std_arcsec is not None:
            self._set("encoder_std_arcsec", _positive("encoder_std_arcsec",
                                                      self.encoder_std_arcsec))
        if np.any(self.prior_std <= 1.01 * self.target_std):
            raise ConfigurationError("StopScheduleEnv: the prior stds must be larger than the "
                                     "target stds (the prior is what the schedule improves on)")
        self._check_draws()
        self._set("terminal_weight", _finite("terminal_weight", self.terminal_weight))
        bonus = _finite("success_bonus", self.success_bonus)
        if bonus < 1.0:
            # B >= 1 is what makes every reaching return beat every non-reaching one
            raise ConfigurationError(f"StopScheduleEnv(success_bonus={self.success_bonus!r}) "
                                     "must be a finite number >= 1 (the budget reward's "
                                     "guarantee)")
        self._set("success_bonus", bonus)
        self._set("platform_kwargs", dict(self.platform_kwargs or {}))
        self._set("render_width", int(self.render_width))
        self._set("render_height", int(self.render_height))

    # ------------------------------------------------------------------ checks
    def _set(self, name: str, value: object) -> None:
        object.__setattr__(self, name, value)

    def _check_choices(self) -> None:
        choices: tuple[tuple[str, tuple[str, ...]], ...] = (
            ("action_type", ACTION_TYPES), ("slew_mode", SLEW_MODES),
            ("reward_mode", REWARD_MODES), ("criterion", CRITERIA), ("dwell_mode", DWELL_MODES))
        for name, allowed in choices:
            if getattr(self, name) not in allowed:
                raise ConfigurationError(f"StopScheduleEnv({name}={getattr(self, name)!r}) is "
                                         f"not one of {allowed}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ConfigurationError(f"StopScheduleEnv(render_mode={self.render_mode!r}) is "
                                     f"not one of {list(RENDER_MODES)} or None")

    def _check_schedule(self) -> None:
        if isinstance(self.max_stops, bool) or int(self.max_stops) != self.max_stops \
                or self.max_stops < 1:
            raise ConfigurationError(f"StopScheduleEnv(max_stops={self.max_stops!r}) must be "
                                     "an integer >= 1")
        self._set("max_stops", int(self.max_stops))
        lo, hi = _range("(dwell_min_s, dwell_max_s)", (self.dwell_min_s, self.dwell_max_s),
                        lo=0.0)
        if lo * self.imu_rate_hz < 2:
            raise ConfigurationError(f"StopScheduleEnv(dwell_min_s={self.dwell_min_s!r}) must "
                                     "give at least 2 IMU samples")
        self._set("dwell_min_s", lo)
        self._set("dwell_max_s", hi)
        choices = tuple(_positive("dwell_choices_s", d) for d in self.dwell_choices_s)
        if not choices:
            raise ConfigurationError("StopScheduleEnv(dwell_choices_s=()) needs a dwell")
        self._set("dwell_choices_s", choices)
        limit = _positive("pitch_limit_deg", self.pitch_limit_deg)
        if not limit <= 85.0:
            raise ConfigurationError(f"StopScheduleEnv(pitch_limit_deg={self.pitch_limit_deg!r})"
                                     " must be in (0, 85] (gimbal lock at 90)")
        self._set("pitch_limit_deg", limit)
        cat = (default_catalogue_deg(limit) if self.catalogue_deg is None
               else np.asarray(self.catalogue_deg, dtype=float))
        if cat.ndim != 2 or cat.shape[1] != 3 or len(cat) == 0 \
                or not np.all(np.isfinite(cat)) or np.any(np.abs(cat[:, 1]) > limit + 1e-9):
            raise ConfigurationError("StopScheduleEnv(catalogue_deg=...) must be (K, 3) "
                                     f"[roll, pitch, heading] deg with |pitch| <= {limit:g}")
        self._set("catalogue_deg", cat)

    def _check_draws(self) -> None:
        for name in ("accel_bias_ug", "gyro_bias_dph"):
            self._set(name, _range(name, getattr(self, name)))
        for name in ("accel_noise_ug", "gyro_noise_dph"):
            rng = _range(name, getattr(self, name), lo=0.0)
            if rng[0] <= 0:
                raise ConfigurationError("StopScheduleEnv: noise ranges must be > 0 (the bound "
                                         "needs the noise of each stop mean)")
            self._set(name, rng)
        self._set("init_roll_deg", _range("init_roll_deg", self.init_roll_deg, lo=-360, hi=360))
        self._set("init_pitch_deg", _range("init_pitch_deg", self.init_pitch_deg,
                                           lo=-self.pitch_limit_deg, hi=self.pitch_limit_deg))
        self._set("init_heading_deg", _range("init_heading_deg", self.init_heading_deg,
                                             lo=-720, hi=720))

    # ------------------------------------------------------------------ derived, SI
    def replace(self, **changes: Any) -> StopScheduleConfig:
        """A copy with some settings changed (checked again)."""
        return dataclasses.replace(self, **changes)

    @property
    def resolved_layout(self) -> SensorLayout:
        """``layout`` as the SensorLayout it is once checked."""
        layout = self.layout
        assert isinstance(layout, SensorLayout)   # __post_init__ resolved it
        return layout

    @property
    def resolved_earth(self) -> Earth:
        """``earth`` as the Earth it is once checked (default: the paper's)."""
        earth = self.earth
        assert isinstance(earth, Earth)   # __post_init__ resolved it
        return earth

    @property
    def resolved_catalogue_deg(self) -> np.ndarray:
        """``catalogue_deg`` as the checked (K, 3) array, deg."""
        cat = self.catalogue_deg
        assert isinstance(cat, np.ndarray)   # __post_init__ resolved it
        return cat

    @property
    def n(self) -> int:
        """Sensors of each kind."""
        return self.resolved_layout.n

    @property
    def _ug(self) -> float:
        """One µg (of standard gravity, core.units.UG), m/s^2."""
        return UG

    @property
    def target_std(self) -> np.ndarray:
        """Target std of each bias, (2n,) [accel m/s^2; gyro rad/s]."""
        n, ug = self.n, self._ug
        return np.concatenate((np.full(n, self.target_accel_std_ug * ug),
                               np.full(n, self.target_gyro_std_dph * DPH)))

    @property
    def prior_std(self) -> np.ndarray:
        """Prior std of each bias, (2n,) [accel m/s^2; gyro rad/s]."""
        n, ug = self.n, self._ug
        return np.concatenate((np.full(n, self.prior_accel_std_ug * ug),
                               np.full(n, self.prior_gyro_std_dph * DPH)))

    @property
    def encoder_std(self) -> float | None:
        """Encoder attitude error std, rad (None: no encoder aid)."""
        return None if self.encoder_std_arcsec is None else self.encoder_std_arcsec * ARCSEC

    @property
    def draw_ranges(self) -> DrawRanges:
        """(low, high) of each episode draw, SI (m/s^2, rad/s, rad)."""
        ug = self._ug
        return DrawRanges(
            accel_bias=np.array(self.accel_bias_ug) * ug,
            gyro_bias=np.array(self.gyro_bias_dph) * DPH,
            accel_noise=np.array(self.accel_noise_ug) * ug,
            gyro_noise=np.array(self.gyro_noise_dph) * DPH,
            roll=np.radians(self.init_roll_deg),
            pitch=np.radians(self.init_pitch_deg),
            heading=np.radians(self.init_heading_deg),
        )
