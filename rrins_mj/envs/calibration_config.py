"""The settings of the calibration-schedule environment, checked once, in one frozen object.

:class:`CalibrationConfig` holds every argument of
:class:`~rrins_mj.envs.calibration.CalibrationEnv` with its default (those of
``rrins_mj/Calibration-v0``) and refuses a bad one with a message naming it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.core.units import ARCSEC
from rrins_mj.estimation.calib.model import ParamLayout
from rrins_mj.estimation.calib.observability import TYPICAL
from rrins_mj.motion.calib_schedule import MIDDLE_LIMIT_DEG
from rrins_mj.sim.calibration import CalibNoise

__all__ = ["JUDGED", "TURN_NAMES", "CalibrationConfig", "CalibSlewMode", "DEFAULT_TARGETS"]

#: How a rotation is made: the slew-time model (exact joint turn) or the MuJoCo gimbal.
CalibSlewMode = Literal["model", "physics"]
SLEW_MODES: tuple[CalibSlewMode, ...] = get_args(CalibSlewMode)
#: The parameter groups with a target, in the parameter vector's order (the base attitude is a
#: nuisance parameter: estimated, never judged).
JUDGED = ("accel scale", "accel misalignment", "accel bias", "gyro scale",
          "gyro misalignment", "gyro bias")
#: Default target of each group: the largest bound of any of its parameters over the group's
#: typical size (:data:`~rrins_mj.estimation.calib.observability.TYPICAL`). The gimbal-19
#: table played through ``rrins_mj/Calibration-v0`` in full (559 s with the slew-time model's
#: turns and settling) ends at 0.0095, 0.016, 0.0067, 0.0078, 0.014 and 0.57 of them; the
#: targets are about 1.3 times those, so that the table reaches them before its end (after 16
#: of its 19 positions, 478 s) and within the 600 s budget.
DEFAULT_TARGETS: tuple[tuple[str, float], ...] = (
    ("accel scale", 0.0125), ("accel misalignment", 0.021), ("accel bias", 0.009),
    ("gyro scale", 0.010), ("gyro misalignment", 0.019), ("gyro bias", 0.75))
#: The turns an action chooses from: (joint, angle deg) of a relative turn of the outer or
#: inner joint, or (1, position deg) of the middle joint's absolute position; None: no turn.
TURNS: tuple[tuple[int, float] | None, ...] = (
    None, (2, 90.0), (2, -90.0), (0, 90.0), (0, -90.0), (1, -80.0), (1, 0.0), (1, 80.0))
#: The name of each entry of :data:`TURNS`, as the action's label.
TURN_NAMES = ("hold only", "inner +90", "inner -90", "outer +90", "outer -90",
              "middle to -80", "middle to 0", "middle to +80")


@dataclass(frozen=True, eq=False)
class CalibrationConfig:
    """Every setting of the calibration-schedule environment (units in the names).

    Parameters
    ----------
    slew_mode : {"model", "physics"}, default "model"
        Rotations timed by the slew-time model, or performed by the MuJoCo gimbal (the bound
        then from the encoder-measured path).
    layout : SensorLayout or str, default tetrahedron
    earth : Earth, default WGS-84 at 45 deg (as ``rrins-mj optimize --calibration``)
    noise : CalibNoise, default 100 µg and 5.8e-6 rad/s per sample at 100 Hz, encoders 1″
        (the optimiser's defaults)
    time_budget_s : float, default 600
    max_steps : int, default 40
    holds_s : tuple of float, default (5, 10, 20, 40, 70)
        The hold after each rotation an action chooses from, s.
    slow_rates_dps : tuple of float, default (20,)
        Mean rates a rotation may be slowed to, deg/s (action rate 0: the gimbal's own time).
    targets : tuple of (group, float), default :data:`DEFAULT_TARGETS`
    prior_factor : float, default 100
        The weak Gaussian prior on every parameter, in typical sizes (base attitude: 0.1 rad),
        so that the bound of an unobservable schedule is finite.
    start_deg : (outer, middle, inner) or None, default None
        The first position's joint angles; None: drawn per episode (outer uniform in
        [0, 360), middle 0, inner one of 0, 90, 180, 270 deg).
    criterion : {"mean", "worst"}, default "mean"
        How the parameters' progress combines: their mean (a log-volume measure: each
        parameter's determination counts as it comes), or the worst (the stop-schedule
        environment's; zero until every parameter is determined). PPO learned with both
        (scripts/calibration_agents.py settings, 80k steps, one run each: 19 of 20 seeds at
        437 s mean with "mean", 20 of 20 at 395 s with "worst")
    success_bonus : float >= 1, default 1
    terminal_weight : float, default 1
    timestep_s, max_slew_s : float, default 0.001, 60 (physics)
    platform_kwargs : dict or None, more ``Platform`` arguments (physics)
    """

    slew_mode: CalibSlewMode = "model"
    layout: SensorLayout | str = "tetrahedron"
    earth: Earth = field(default_factory=lambda: Earth.wgs84(45.0))
    noise: CalibNoise = field(default_factory=lambda: CalibNoise(encoder_sigma=ARCSEC))
    time_budget_s: float = 600.0
    max_steps: int = 40
    holds_s: tuple[float, ...] = (5.0, 10.0, 20.0, 40.0, 70.0)
    slow_rates_dps: tuple[float, ...] = (20.0,)
    targets: tuple[tuple[str, float], ...] = DEFAULT_TARGETS
    prior_factor: float = 100.0
    start_deg: tuple[float, float, float] | None = None
    criterion: str = "mean"
    success_bonus: float = 1.0
    terminal_weight: float = 1.0
    timestep_s: float = 0.001
    max_slew_s: float = 60.0
    platform_kwargs: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.slew_mode not in SLEW_MODES:
            raise ConfigurationError(f"CalibrationEnv(slew_mode={self.slew_mode!r}) is not one "
                                     f"of {SLEW_MODES}")
        object.__setattr__(self, "layout", get_layout(self.layout))
        if not isinstance(self.earth, Earth) or not isinstance(self.noise, CalibNoise):
            raise ConfigurationError("CalibrationEnv: earth must be an rrins_mj.Earth and noise "
                                     "a CalibNoise")
        for name in ("time_budget_s", "prior_factor", "timestep_s", "max_slew_s"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ConfigurationError(f"CalibrationEnv({name}={getattr(self, name)!r}) must "
                                         "be a finite number > 0")
            object.__setattr__(self, name, v)
        if isinstance(self.max_steps, bool) or int(self.max_steps) != self.max_steps \
                or self.max_steps < 1:
            raise ConfigurationError(f"CalibrationEnv(max_steps={self.max_steps!r}) must be an "
                                     "integer >= 1")
        holds = tuple(float(h) for h in self.holds_s)
        if not holds or any(not (math.isfinite(h) and h * self.noise.rate_hz >= 2) for h in holds):
            raise ConfigurationError(f"CalibrationEnv(holds_s={self.holds_s!r}): give holds of "
                                     "at least 2 samples each")
        object.__setattr__(self, "holds_s", holds)
        if any(not (math.isfinite(r) and r > 0) for r in self.slow_rates_dps):
            raise ConfigurationError(f"CalibrationEnv(slow_rates_dps={self.slow_rates_dps!r}) "
                                     "must be rates > 0 deg/s")
        targets = dict(self.targets)
        if set(targets) != set(JUDGED) or any(not (math.isfinite(v) and 0 < v < self.prior_factor
                                                   / 1.01) for v in targets.values()):
            raise ConfigurationError(f"CalibrationEnv(targets={self.targets!r}): give every "
                                     f"group of {JUDGED} a target > 0 below the prior "
                                     f"({self.prior_factor:g} typical sizes)")
        if self.start_deg is not None:
            q = np.asarray(self.start_deg, dtype=float)
            if q.shape != (3,) or not np.all(np.isfinite(q)) or abs(q[1]) > 80.0:
                raise ConfigurationError(f"CalibrationEnv(start_deg={self.start_deg!r}): give "
                                         "(outer, middle, inner) deg with |middle| <= 80")
            object.__setattr__(self, "start_deg", tuple(float(v) for v in q))
        if self.criterion not in ("mean", "worst"):
            raise ConfigurationError(f"CalibrationEnv(criterion={self.criterion!r}) is not one "
                                     "of ('mean', 'worst')")
        if not (math.isfinite(self.success_bonus) and self.success_bonus >= 1.0):
            raise ConfigurationError(f"CalibrationEnv(success_bonus={self.success_bonus!r}) must "
                                     "be a finite number >= 1 (the budget reward's guarantee)")
        if not math.isfinite(self.terminal_weight):
            raise ConfigurationError("CalibrationEnv(terminal_weight=...) must be finite")
        object.__setattr__(self, "platform_kwargs", dict(self.platform_kwargs or {}))
        assert MIDDLE_LIMIT_DEG >= 80.0   # the middle positions stay inside the joint's range

    def replace(self, **changes: Any) -> CalibrationConfig:
        """A copy with some settings changed (checked again)."""
        return dataclasses.replace(self, **changes)

    @property
    def sensors(self) -> SensorLayout:
        """The sensor layout (resolved)."""
        lay = self.layout
        assert isinstance(lay, SensorLayout)   # __post_init__ resolved it
        return lay

    @property
    def params(self) -> ParamLayout:
        """The parameters whose bound is computed: scale, misalignment and bias of every
        sensor, and the base attitude."""
        return ParamLayout(self.sensors.n, quadratic=False, base=True)

    @property
    def judged(self) -> np.ndarray:
        """Indices of the judged parameters in the parameter vector, (m,)."""
        sl = self.params.slices
        return np.concatenate([np.arange(sl[g].start, sl[g].stop) for g in JUDGED])

    @property
    def target_std(self) -> np.ndarray:
        """Target bound of each judged parameter, SI, (m,)."""
        t, sl = dict(self.targets), self.params.slices
        return np.concatenate([np.full(sl[g].stop - sl[g].start, t[g] * TYPICAL[g])
                               for g in JUDGED])

    @property
    def prior_std(self) -> np.ndarray:
        """Prior std of every parameter, SI, (P,)."""
        out = np.full(self.params.size, 0.1)
        for g, s in self.params.slices.items():
            if g in TYPICAL:
                out[s] = self.prior_factor * TYPICAL[g]
        return out

    @property
    def group_of_judged(self) -> list[str]:
        """The group name of each judged parameter, (m,)."""
        sl = self.params.slices
        return [g for g in JUDGED for _ in range(sl[g].stop - sl[g].start)]

