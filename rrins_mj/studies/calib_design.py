"""The bound of a calibration schedule as one number to minimise, for thousands of schedules.

A schedule here is a start attitude and a sequence of turns, each a fixed-axis
minimum-jerk rotation (the calibration model's slew, docs/method.md §11.2) followed by a hold:

* about a body axis (``x``, ``y``, ``z`` of the inner frame) or about the gimbal's ``outer``
  axis (the base's vertical; its inner axis is body ``y``), by +90, -90 or 180 degrees
  (:data:`TURNS`); and, where the design lists them (``middle_turns_deg``), turns of the
  gimbal's middle joint (about ``Ry(q2)^T x``, q2 the inner joint's angle), which with a
  pitch limit reach the tilted positions the MuJoCo gimbal can hold (its middle joint stops
  at +-85 deg, so body y is never vertical);
* in the time the slew-time model (:class:`~rrins_mj.motion.slewtime.SlewTimeModel`, fitted on
  the MuJoCo gimbal) gives for the joint change between the two positions, or more slowly at a
  chosen mean rate; the settling that follows costs time and gives no data;
* the holds share what the slews leave of the time budget (:func:`split_holds`).

Its bound is the calibration core's: the Fisher information of every parameter
(:func:`rrins_mj.estimation.calib.observability.fisher_information`: the model's Jacobian,
the white noise of the stop means and increments, the encoders' attitude errors through the
Woodbury form) inverted. The criterion normalises each parameter group by its typical size
(:data:`rrins_mj.estimation.calib.observability.TYPICAL`: scale factors 100 ppm,
misalignments 20″, accelerometer biases 100 µg, gyro biases 0.01 °/h, quadratic terms
10 µg/g²; the base attitude is not judged), takes each group's RMS bound over that size, and
combines the groups (:data:`CRITERIA`):

* ``"geomean"`` (default): their geometric mean, so that halving any group's bound counts the
  same (the gyro biases, limited by the total hold time, would otherwise decide alone: on the
  19-position table they are at 0.5 of their typical size, every other group below 0.02);
* ``"max"``: the largest (the worst group);
* ``"mean"``: their mean.

Everything is vectorised over the candidates: their geometries stack on a leading axis and the
core's Jacobian and Woodbury products take it as a batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import dcm_to_attitude, gimbal_angles, rot_y
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.estimation.calib.model import CalibGeometry, ParamLayout
from rrins_mj.estimation.calib.observability import TYPICAL, fisher_information
from rrins_mj.estimation.information import sym_inverse
from rrins_mj.motion.calib_schedule import (
    MIDDLE_LIMIT_DEG,
    CalibSchedule,
    TurnCalibSchedule,
    axis_rotation,
    slew_earth_weight,
)
from rrins_mj.motion.slewtime import SlewTimeModel, joint_delta
from rrins_mj.sim.calibration import CalibNoise

__all__ = ["CRITERIA", "TURNS", "CalibDesign", "DesignEval", "capped", "criterion_value",
           "evaluate_table", "evaluate_turns", "gimbal_design", "group_bounds", "split_holds",
           "turn_label", "turn_schedule"]

#: How the groups' normalised bounds combine (module docstring).
CRITERIA = ("geomean", "max", "mean")
#: The turns a schedule is made of: (axis, angle deg); axis 0-2 body x, y, z, 3 the gimbal's
#: outer axis (the base's vertical).
TURNS: tuple[tuple[int, float], ...] = tuple((a, ang) for a in range(4)
                                             for ang in (90.0, -90.0, 180.0))
AXIS_NAMES = ("body x", "body y", "body z", "outer", "middle")
#: The axis code of a middle-joint turn (:attr:`CalibDesign.middle_turns_deg`).
MIDDLE_AXIS = 4
#: Candidates evaluated together (bounds the memory: ~0.3 MB each for 19 positions).
CHUNK = 128


@dataclass(frozen=True, eq=False)
class CalibDesign:
    """What every candidate schedule is judged on (SI inside).

    Attributes
    ----------
    layout : SensorLayout or str
        The nominal sensing axes (default the tetrahedron).
    earth : Earth
        Gravity and Earth rate at the site (default WGS-84 at 45 deg).
    noise : CalibNoise
        Per-sample white noise, output rate and the encoders' attitude error.
    base_dcm : ndarray, shape (3, 3)
        The base attitude ``C_base`` (estimated with the sensors; it linearises the bound).
    start : ndarray, shape (3, 3)
        The first position relative to the base, ``E_0``.
    slew : SlewTimeModel
        The gimbal's slew times (default the coefficients fitted on MuJoCo).
    quadratic : bool
        Estimate the accelerometers' quadratic terms too.
    criterion : str
        One of :data:`CRITERIA`.
    min_hold_s : float
        Shortest hold of any position, s.
    rates_dps : tuple of float
        Mean rates a turn may be slowed to, deg/s; the turn takes the slower of that and the
        gimbal's own time. Empty: as fast as the gimbal goes.
    pitch_limit_deg : float or None
        Refuse positions whose middle joint (pitch) exceeds this, deg (the MuJoCo gimbal's
        is 85 deg); None: every position (as the built-in tables, which use body y vertical).
    caps : tuple of (group, float)
        Largest RMS bound allowed per group, SI (e.g. a table's, so that no group ends up
        worse than it): a candidate above a cap has its criterion multiplied by
        ``1 + 100 * sum(excess)``, the excess relative to the cap (:func:`capped`).
    middle_turns_deg : tuple of float
        Turns of the gimbal's middle joint a schedule may use besides :data:`TURNS`, deg
        (e.g. ``(80, -80, 160, -160)``, with ``pitch_limit_deg`` so that the joint stays in
        its range); empty: none (the default search).
    turn_axes : tuple of int
        The axes of :data:`TURNS` a schedule may turn about (0-2 body x, y, z, 3 outer; default
        all). ``(1, 3)`` with middle turns: only turns the gimbal makes with a single joint
        (inner, outer, middle), each about a fixed axis in its joint path too.
    """

    layout: SensorLayout | str = "tetrahedron"
    earth: Earth = field(default_factory=lambda: Earth.wgs84(45.0))
    noise: CalibNoise = field(default_factory=CalibNoise)
    base_dcm: np.ndarray = field(default_factory=lambda: np.eye(3))
    start: np.ndarray = field(default_factory=lambda: np.eye(3))
    slew: SlewTimeModel = field(default_factory=SlewTimeModel.default)
    quadratic: bool = False
    criterion: str = "geomean"
    min_hold_s: float = 5.0
    rates_dps: tuple[float, ...] = ()
    pitch_limit_deg: float | None = None
    caps: tuple[tuple[str, float], ...] = ()
    middle_turns_deg: tuple[float, ...] = ()
    turn_axes: tuple[int, ...] = (0, 1, 2, 3)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layout", get_layout(self.layout))
        if self.criterion not in CRITERIA:
            raise ConfigurationError(f"criterion={self.criterion!r} is not one of {CRITERIA}")
        if not (np.isfinite(self.min_hold_s) and self.min_hold_s > 0):
            raise ConfigurationError(f"min_hold_s={self.min_hold_s!r} must be a time > 0 s")
        if any(not (np.isfinite(a) and 0 < abs(a) <= 180) for a in self.middle_turns_deg):
            raise ConfigurationError(f"middle_turns_deg={self.middle_turns_deg!r} must be "
                                     "angles with 0 < |angle| <= 180 deg")
        if not self.turn_axes or any(a not in (0, 1, 2, 3) for a in self.turn_axes):
            raise ConfigurationError(f"turn_axes={self.turn_axes!r}: give axes of 0 (body x), "
                                     "1 (y), 2 (z), 3 (outer)")
        if any(not (np.isfinite(r) and r > 0) for r in self.rates_dps):
            raise ConfigurationError(f"rates_dps={self.rates_dps!r} must be rates > 0 deg/s")
        known = set(TYPICAL)
        if any(g not in known or not (np.isfinite(c) and c > 0) for g, c in self.caps):
            raise ConfigurationError(f"caps={self.caps!r}: give (group, bound > 0) pairs of "
                                     f"the groups {sorted(known)}")
        for name in ("base_dcm", "start"):
            a = np.asarray(getattr(self, name), float)
            if a.shape != (3, 3):
                raise ConfigurationError(f"CalibDesign.{name} must be a (3, 3) rotation matrix")
            object.__setattr__(self, name, a)

    @property
    def sensors(self) -> SensorLayout:
        """The sensor layout (``layout`` resolved)."""
        return get_layout(self.layout)

    @property
    def params(self) -> ParamLayout:
        """The parameters estimated (the base attitude with them)."""
        return ParamLayout(self.sensors.n, quadratic=self.quadratic, base=True)

    @property
    def turns(self) -> tuple[tuple[int, float], ...]:
        """The turns a schedule is made of: :data:`TURNS` about ``turn_axes``, then the
        middle joint's."""
        return tuple(t for t in TURNS if t[0] in self.turn_axes) + tuple(
            (MIDDLE_AXIS, float(a)) for a in self.middle_turns_deg)

    @property
    def n_codes(self) -> int:
        """Number of step codes: turns times rate choices (the gimbal's own time first)."""
        return len(self.turns) * (1 + len(self.rates_dps))


@dataclass(frozen=True, eq=False)
class DesignEval:
    """Candidate schedules evaluated (leading dimension: one entry per candidate).

    Attributes
    ----------
    value : ndarray, shape (P,)
        The criterion (inf: a parameter undetermined, or the slews exceed the budget).
    std : ndarray, shape (P, n_params)
        The bound's standard deviation of every parameter, SI.
    holds : ndarray, shape (P, K)
        Hold of each position, s.
    slew_s : ndarray, shape (P, J)
        Duration of each measured turn, s.
    cost_s : ndarray, shape (P, J)
        Time each turn costs: the turn and the settling after it, s.
    stop_dcm : ndarray, shape (P, K, 3, 3)
        Each position relative to the base.
    """

    value: np.ndarray
    std: np.ndarray
    holds: np.ndarray
    slew_s: np.ndarray
    cost_s: np.ndarray
    stop_dcm: np.ndarray

    @property
    def total_s(self) -> np.ndarray:
        """Holds plus turns plus settling, s, shape (P,)."""
        return self.holds.sum(axis=-1) + self.cost_s.sum(axis=-1)


def turn_label(code: int, design: CalibDesign) -> tuple[str, float, float | None]:
    """(axis name, angle deg, rate deg/s or None for the gimbal's own) of a step code."""
    turn, rate = divmod(int(code), 1 + len(design.rates_dps))
    axis, angle = design.turns[turn]
    return AXIS_NAMES[axis], angle, (None if rate == 0 else design.rates_dps[rate - 1])


def group_bounds(std: np.ndarray, layout: ParamLayout) -> dict[str, np.ndarray]:
    """Each judged group's RMS bound over its typical size (:data:`TYPICAL`), shape (...).

    Parameters
    ----------
    std : ndarray, shape (..., P)
        Standard deviations of the bound, SI.
    layout : ParamLayout
    """
    return {g: np.sqrt(np.mean(std[..., sl] ** 2, axis=-1)) / TYPICAL[g]
            for g, sl in layout.slices.items() if g in TYPICAL}


def criterion_value(std: np.ndarray, layout: ParamLayout, criterion: str) -> np.ndarray:
    """The criterion (module docstring) of bounds ``std`` (..., P), SI -> (...)."""
    r = np.stack(list(group_bounds(std, layout).values()), axis=-1)
    if criterion == "max":
        return np.max(r, axis=-1)
    if criterion == "mean":
        return np.mean(r, axis=-1)
    if criterion == "geomean":
        with np.errstate(divide="ignore"):
            return np.exp(np.mean(np.log(r), axis=-1))
    raise ConfigurationError(f"criterion={criterion!r} is not one of {CRITERIA}")


def capped(value: np.ndarray, std: np.ndarray, design: CalibDesign) -> np.ndarray:
    """``value`` (P,) penalised where a group's RMS bound exceeds its cap (``design.caps``)."""
    if not design.caps:
        return value
    groups = group_bounds(std, design.params)
    excess = np.zeros_like(value)
    for g, cap in design.caps:
        excess += np.clip(groups[g] * TYPICAL[g] / cap - 1.0, 0.0, None)
    return value * (1.0 + 100.0 * excess)


def split_holds(design: CalibDesign, budget_s: float, cost_s: np.ndarray,
                weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Share what the turns leave of ``budget_s`` among the holds.

    Parameters
    ----------
    design : CalibDesign
    budget_s : float
        Total time, s.
    cost_s : ndarray, shape (P, J)
        Each turn's time with its settling, s.
    weights : ndarray, shape (P, J + 1), optional
        Relative share of each hold beyond ``min_hold_s`` (default equal).

    Returns
    -------
    holds : ndarray, shape (P, J + 1)
        s.
    free : ndarray, shape (P,)
        Time left beyond the turns and the shortest holds, s (< 0: infeasible).
    """
    P, J = cost_s.shape
    w = np.ones((P, J + 1)) if weights is None else np.clip(weights, 1e-6, None)
    free = budget_s - cost_s.sum(axis=-1) - (J + 1) * design.min_hold_s
    holds = design.min_hold_s + np.clip(free, 0.0, None)[:, None] * w / w.sum(-1, keepdims=True)
    return holds, free


def _turn_paths(design: CalibDesign, codes: np.ndarray) -> tuple[np.ndarray, ...]:
    """Positions, rotation vectors, durations and time costs of step codes (P, J)."""
    P, J = codes.shape
    nr = 1 + len(design.rates_dps)
    turn, rate_i = np.divmod(codes, nr)
    tab = np.array(design.turns)
    axis_i, angle = tab[turn, 0].astype(int), np.radians(tab[turn, 1])
    rates = np.radians(np.r_[np.inf, np.asarray(design.rates_dps, float)])
    E = np.empty((P, J + 1, 3, 3))
    E[:, 0] = design.start
    axes = np.empty((P, J, 3))
    up = np.eye(3)
    beyond = np.zeros(P, dtype=bool)
    middle_limit = np.radians(90.0 if design.pitch_limit_deg is None
                              else design.pitch_limit_deg) + 1e-9
    for j in range(J):
        body = up[np.minimum(axis_i[:, j], 2)]
        vertical = E[:, j, 2, :]                      # E_k^T e_z: the base's up in the body
        axes[:, j] = np.where((axis_i[:, j] == 3)[:, None], vertical, body)
        middle = axis_i[:, j] == MIDDLE_AXIS
        if np.any(middle):                            # Ry(q2)^T e_x, q2 the inner joint
            q_m = gimbal_angles(*dcm_to_attitude(E[middle, j]))
            axes[middle, j] = rot_y(q_m[..., 2])[..., 0, :]
            # the joint itself must reach q1 + angle (beyond 90 deg the attitude is the same
            # as another one's at a smaller pitch, which the gimbal reaches by other joints)
            beyond[middle] |= np.abs(q_m[..., 1] + angle[middle, j]) > middle_limit
        E[:, j + 1] = E[:, j] @ axis_rotation(axes[:, j], angle[:, j])
    q = gimbal_angles(*dcm_to_attitude(E))                          # (P, K, 3)
    motion = design.slew.motion_delta(joint_delta(q[:, :-1], q[:, 1:]))
    T = np.maximum(motion, np.abs(angle) / rates[rate_i])
    cost = T + design.slew.settle_s
    cost = np.where(beyond[:, None], np.inf, cost)
    if design.pitch_limit_deg is not None:
        high = np.any(np.abs(q[..., 1]) > np.radians(design.pitch_limit_deg) + 1e-9, axis=-1)
        cost = np.where(high[:, None], np.inf, cost)
    return E, angle[..., None] * axes, axes, angle, T, cost


#: The middle joint's turns of :func:`gimbal_design`, deg (those of ``gimbal-19``).
GIMBAL_MIDDLE_TURNS_DEG = (80.0, -80.0, 160.0, -160.0)


def gimbal_design(**kw: Any) -> CalibDesign:
    """A design whose schedules the MuJoCo gimbal runs as they are searched.

    Every turn is made by one joint: 90 and 180 deg about body y (the inner joint) and the
    outer axis, and :data:`GIMBAL_MIDDLE_TURNS_DEG` of the middle joint, every position
    within its +-85 deg. With body y never vertical, the 90 deg body turns alone leave the
    accelerometers' y components without gravity, and a body x or z turn is in general a
    move of several joints, whose rotation summed from the encoders' per-sample steps
    differs from what the gyros integrate by up to 4″ (a curved path's coning), beyond what
    the calibration's slew model allows.

    Parameters
    ----------
    **kw
        Further :class:`CalibDesign` fields (layout, earth, noise, criterion, ...).
    """
    return CalibDesign(pitch_limit_deg=MIDDLE_LIMIT_DEG, middle_turns_deg=GIMBAL_MIDDLE_TURNS_DEG,
                       turn_axes=(1, 3), **kw)


def turn_schedule(design: CalibDesign, codes: np.ndarray, holds_s: np.ndarray,
                  name: str = "optimised") -> TurnCalibSchedule:
    """One schedule of step codes as a runnable table: its positions, turns and holds.

    Parameters
    ----------
    design : CalibDesign
    codes : ndarray of int, shape (J,)
        Step codes (:func:`turn_label`).
    holds_s : ndarray, shape (J + 1,)
        Hold of each position, s.
    name : str

    Returns
    -------
    TurnCalibSchedule
        The turns in the slew-time model's time (the settling after them is not a turn).
    """
    E, _, axes, angle, T, _ = _turn_paths(design, np.asarray(codes, int)[None])
    return TurnCalibSchedule(name, E[0], axes[0], angle[0], T[0], np.asarray(holds_s, float))


def _bound(design: CalibDesign, E: np.ndarray, rotvec: np.ndarray, axes: np.ndarray,
           angle: np.ndarray, T: np.ndarray, holds: np.ndarray,
           exact: bool) -> np.ndarray:
    """The bound's standard deviations (P, n_params) of schedules given as arrays."""
    P, J = T.shape
    n, noise = design.sensors.n, design.noise
    W = slew_earth_weight(axes.reshape(-1, 3), angle.reshape(-1), np.maximum(T, 1e-9).reshape(-1))
    geo = CalibGeometry(design.sensors.H, np.asarray(design.earth.f_n, float),
                        np.asarray(design.earth.omega_ie_n, float), E, np.arange(J), rotvec,
                        W.reshape(P, J, 3, 3), T)
    N = holds * noise.rate_hz
    stop_var = np.concatenate([np.repeat(noise.accel_noise**2 / N[..., None], n, -1),
                               np.repeat(noise.gyro_noise**2 / N[..., None], n, -1)], axis=-1)
    slew_var = np.repeat(noise.gyro_noise**2 * T[..., None] / noise.rate_hz, n, -1)
    var = np.concatenate([stop_var.reshape(P, -1), slew_var.reshape(P, -1)], axis=-1)
    F = fisher_information(geo, design.base_dcm, var, design.params, noise.encoder_sigma)
    if exact:
        return np.sqrt(np.diagonal(sym_inverse(F), axis1=-2, axis2=-1))
    d = np.sqrt(np.diagonal(F, axis1=-2, axis2=-1))
    d = np.where(d > 0, d, 1.0)
    m = F.shape[-1]
    Fs = F / d[:, :, None] / d[:, None, :] + 1e-12 * np.eye(m)
    with np.errstate(invalid="ignore"):
        var_p = np.diagonal(np.linalg.inv(Fs), axis1=-2, axis2=-1) / d**2
    # a Jacobi-scaled variance above 1e9 is an undetermined direction (ridge-limited)
    return np.where(var_p * d**2 > 1e9, np.inf, np.sqrt(np.abs(var_p)))


def evaluate_turns(design: CalibDesign, codes: np.ndarray, budget_s: float,
                   weights: np.ndarray | None = None, exact: bool = False) -> DesignEval:
    """Criterion and bound of candidate schedules of step codes, for a time budget.

    Parameters
    ----------
    design : CalibDesign
    codes : ndarray of int, shape (P, J)
        Step codes (:func:`turn_label`), J >= 1 turns each.
    budget_s : float
        Total time of each schedule (turns, settling, holds), s.
    weights : ndarray, shape (P, J + 1), optional
        Relative shares of the holds (:func:`split_holds`).
    exact : bool
        Invert each Fisher information by eigendecomposition (the core's ``sym_inverse``, as
        ``calibrate``'s covariance) instead of the faster ridged inverse of the search (equal
        to 1e-8 relative on well-conditioned schedules, 1e-4 on the worst).

    Returns
    -------
    DesignEval
        ``value`` inf where a candidate does not fit the budget or leaves a parameter
        undetermined.
    """
    codes = np.atleast_2d(np.asarray(codes, dtype=int))
    if codes.shape[-1] < 1 or np.any(codes < 0) or np.any(codes >= design.n_codes):
        raise ConfigurationError(f"step codes must be 0..{design.n_codes - 1}, J >= 1 per row")
    E, rotvec, axes, angle, T, cost = _turn_paths(design, codes)
    holds, free = split_holds(design, budget_s, np.where(np.isfinite(cost), cost, 0.0),
                              weights)
    ok = (free >= 0) & np.all(np.isfinite(cost), axis=-1)
    std = np.empty((codes.shape[0], design.params.size))
    for a in range(0, codes.shape[0], CHUNK):
        s = slice(a, a + CHUNK)
        std[s] = _bound(design, E[s], rotvec[s], axes[s], angle[s], T[s], holds[s], exact)
    value = np.where(ok, capped(criterion_value(std, design.params, design.criterion), std,
                                design), np.inf)
    return DesignEval(np.where(np.isfinite(value), value, np.inf), std, holds, T, cost, E)


def evaluate_table(design: CalibDesign, schedule: CalibSchedule) -> DesignEval:
    """Criterion and bound of a fixed schedule (a built-in table) as it is written: its holds
    and rotation times, no settling (one candidate)."""
    E = schedule.stop_dcm(design.start)[None]
    axes = schedule.slew_axes()[None]
    angle = schedule.slew_angles()[None]
    T = schedule.slew_durations()[None]
    holds = schedule.holds()[None]
    std = _bound(design, E, angle[..., None] * axes, axes, angle, T, holds, exact=True)
    value = criterion_value(std, design.params, design.criterion)
    return DesignEval(np.where(np.isfinite(value), value, np.inf), std, holds, T, T, E)
