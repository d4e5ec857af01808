"""Rotation modulation schedules of the gimbal and the IMU readings they make (kinematically).

A schedule is a table of steps (joint, angle, rotate time, stop time) repeated for as long as
the navigation runs; each step holds the joints for its stop time, then turns its joint by its
angle, so an indexing schedule starts in a hold at the start attitude (the 4-position table
started with its first turn leaves 2.6 times the start's velocity step, which drives a
Schuler oscillation: :func:`velocity_step_bn`); the joints are the gimbal's
(:mod:`rrins_mj.core.frames`): ``outer`` turns about the vertical (z, ``q0 = -heading``),
``inner`` about the IMU's y axis (``q2 = roll``; continuous on the MuJoCo gimbal; the middle
joint is limited to +-85 deg and not used).
``C_bn = Rz(q0) Rx(q1) Ry(q2)`` for a vehicle at rest, level and facing north.

=========================  ==================================================================
``none``                   the IMU held at its start attitude
``single-axis``            continuous rotation about the vertical, 360 deg per 60 s (6 deg/s)
``single-axis-reversing``  the same, one turn forwards and one back (a gyro scale-factor
                           error's heading error then returns to zero every 120 s)
``4-position``             indexing about the vertical through the positions 0, 180, 270, 90
                           deg (relative to the start) twice: +180, +90, -180, -90 deg, then
                           -180, +90, +180, -90 deg (each half turn travelled the other way),
                           54 s stops, 6 s rotations, period 480 s
``dual-axis-8``            outer +180, inner +180, outer -180, inner -180, inner -180,
                           outer -180, inner +180, outer +180 (each a 54 s stop, 6 s rotation)
``dual-axis-16``           the 8-position sequence, then the same with the order of the
                           axes exchanged (inner first), which also reverses the sense in which
                           each pair of rotations is travelled
=========================  ==================================================================

Indexing rotations follow the gimbal's minimum-jerk profile ``s^3 (10 - 15 s + 6 s^2)``
(:meth:`rrins_mj.sim.physics.platform.Platform.slew_to` uses the same); a continuous step turns at a
constant rate (it has no hold). A constant body bias ``b`` acts in the navigation frame as
``C_bn(t) b``; its mean over one period, rotations included, is ``mean_dcm_bn · b``
(:func:`mean_dcm_bn`). Each schedule declares the navigation-frame axes on which that mean
vanishes for every ``b`` (``cancels_n``; ``tests/test_modulation.py`` checks each registered
schedule's claim): the stops cancel when opposite positions are held equally long, the
rotations when they come in pairs of the same angle and profile whose mid-points point in
opposite directions. ``single-axis`` and ``single-axis-reversing`` (whole turns at a constant
rate) and ``4-position`` cancel the east and north components (the vertical one stays; the
classic sequence +180, +90, -180, -90 alone would leave its two half turns' mean, 1.4 % of a
horizontal bias at 6 s of 60 s, which the second, reversed pass cancels); the dual-axis
sequences cancel all three. What no schedule cancels: scale factors and misalignments (the
rotation itself is mis-measured), and the first-order velocity step of the start (the
velocity error ``∫ C_bn ∇ dt`` has a non-zero mean over a period, :func:`velocity_step_bn`,
which drives a Schuler oscillation).

The schedules are a registry (:data:`SCHEDULES`, name -> builder and a line on what it
cancels), read by :func:`get_schedule`, ``rrins-mj navigate --modulation`` (its choices and
help) and the drift study: a new schedule is one builder function decorated with
``@register_schedule("name", cancels="...", cancels_n=(...))`` (here or in any module
imported before use).

:func:`rrins_mj.sim.modulated.modulation_increments` turns a schedule into the IMU's
increments on a base at rest (kinematically); the MuJoCo path
(:func:`rrins_mj.sim.physics.platform.Platform.follow`) has the servos and the lever arms.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import JOINT_NAMES, attitude_to_dcm, minimum_jerk
from rrins_mj.core.registry import Registry

__all__ = ["JOINT_NAMES", "NAV_AXES", "SCHEDULES", "ModulationSchedule", "ScheduleBuilder", "Step",
           "get_schedule", "joint_dcm", "mean_dcm_bn", "register_schedule", "schedule_help",
           "schedule_names", "unregister_schedule", "velocity_step_bn"]


@dataclass(frozen=True)
class Step:
    """One row of a schedule: hold ``stop_s``, then turn ``joint`` by ``angle_deg`` in
    ``rotate_s``."""

    joint: int
    angle_deg: float
    rotate_s: float
    stop_s: float

    def to_dict(self) -> dict:
        return {"joint": JOINT_NAMES[self.joint], "angle_deg": self.angle_deg,
                "rotate_s": self.rotate_s, "stop_s": self.stop_s}


@dataclass(frozen=True)
class ModulationSchedule:
    """A repeated table of :class:`Step` s.

    Attributes
    ----------
    name : str
    steps : tuple of Step
    continuous : bool
        The rotations turn at a constant rate (else the minimum-jerk profile).
    """

    name: str
    steps: tuple
    continuous: bool = False

    @property
    def period_s(self) -> float:
        """One pass of the table, s (inf for ``none``)."""
        p = sum(s.rotate_s + s.stop_s for s in self.steps)
        return p if p > 0 else math.inf

    def table(self) -> list[dict]:
        """The steps as dicts (JSON, reports)."""
        return [s.to_dict() for s in self.steps]

    def _phase(self, t):
        """Where the times ``t`` (M,) fall in the table: the whole periods before them, the
        step j each is in, the fraction u of that step's rotation (not clipped: < 0 in the
        step's hold, which comes first), the step rotation times (1 where there is no
        rotation) and the step arrays."""
        P = self.period_s
        starts = np.cumsum([0.0] + [s.rotate_s + s.stop_s for s in self.steps])
        cyc = np.floor(t / P)
        tm = t - cyc * P
        j = np.clip(np.searchsorted(starts, tm, side="right") - 1, 0, len(self.steps) - 1)
        rot = np.array([s.rotate_s for s in self.steps])
        ang = np.radians([s.angle_deg for s in self.steps])
        joint = np.array([s.joint for s in self.steps])
        hold = np.array([s.stop_s for s in self.steps])
        safe = np.where(rot[j] > 0, rot[j], 1.0)
        return cyc, j, (tm - starts[j] - hold[j]) / safe, safe, rot, ang, joint

    def joint_angles(self, t, q_start) -> np.ndarray:
        """Joint angles at times ``t`` since the start of the schedule.

        Parameters
        ----------
        t : ndarray, shape (M,)
            s, >= 0.
        q_start : (3,)
            Joint angles (outer, middle, inner) at t = 0, rad.

        Returns
        -------
        q : ndarray, shape (M, 3), rad
        """
        t = np.asarray(t, float)
        q = np.broadcast_to(np.asarray(q_start, float), t.shape + (3,)).copy()
        if not self.steps:
            return q
        cyc, j, u, _, _, ang, joint = self._phase(t)
        offset = np.zeros((len(self.steps) + 1, 3))
        for k, s in enumerate(self.steps):
            offset[k + 1] = offset[k]
            offset[k + 1, s.joint] += math.radians(s.angle_deg)
        q += cyc[:, None] * offset[-1] + offset[j]
        u = np.clip(u, 0.0, 1.0)
        prof = u if self.continuous else minimum_jerk(u)[0]
        q[np.arange(t.size), joint[j]] += prof * ang[j]
        return q

    def joint_rates(self, t) -> np.ndarray:
        """Joint rates at times ``t`` (M,), rad/s, shape (M, 3)."""
        t = np.asarray(t, float)
        out = np.zeros(t.shape + (3,))
        if not self.steps:
            return out
        _, j, u, safe, rot, ang, joint = self._phase(t)
        inside = (u >= 0) & (u <= 1) & (rot[j] > 0)
        du = 1.0 if self.continuous else minimum_jerk(u)[1]
        out[np.arange(t.size), joint[j]] = np.where(inside, du * ang[j] / safe, 0.0)
        return out

    def to_dict(self) -> dict:
        return {"name": self.name, "continuous": self.continuous,
                "period_s": self.period_s, "steps": self.table()}


@dataclass(frozen=True)
class ScheduleBuilder:
    """A registered schedule: its name, its builder and what it cancels.

    ``build(rotate_s=..., stop_s=..., rate_dps=...)`` returns the steps and whether they
    turn continuously: ``(steps, continuous)``. ``cancels`` is one line for ``--help``;
    ``cancels_n`` the navigation-frame axes (of :data:`NAV_AXES`) on which the period mean of
    ``C_bn`` (:func:`mean_dcm_bn`, rotations included) vanishes, i.e. the components of any
    constant body-frame bias the schedule averages away.
    """

    name: str
    build: Callable[..., tuple[tuple[Step, ...], bool]]
    cancels: str
    cancels_n: tuple[str, ...] = ()


#: The navigation-frame axes, in the order of the rows of ``C_bn`` (ENU).
NAV_AXES = ("east", "north", "up")

#: The modulation schedules by name, in registration order (:func:`register_schedule`).
SCHEDULES: Registry[ScheduleBuilder] = Registry(
    "modulation schedule", ScheduleBuilder, same=lambda a, b: a.build is b.build)
_F = Callable[..., tuple[tuple[Step, ...], bool]]


def register_schedule(name: str, *, cancels: str,
                      cancels_n: tuple[str, ...] = ()) -> Callable[[_F], _F]:
    """Decorator: register a schedule builder under ``name``.

    The builder takes the keywords ``rotate_s``, ``stop_s`` (indexing rotation and stop time,
    s) and ``rate_dps`` (continuous turn rate, deg/s), and returns ``(steps, continuous)``.

    Parameters
    ----------
    name : str
        The schedule's name (``--modulation`` choice).
    cancels : str
        One line: what the schedule averages away (shown in ``--help``).
    cancels_n : tuple of str
        The navigation-frame axes (``"east"``, ``"north"``, ``"up"``) whose component of any
        constant body-frame bias averages to zero over one period, rotations included (the
        rows of :func:`mean_dcm_bn` that vanish); () claims none. ``tests/test_modulation.py``
        checks the claim of every registered schedule.

    Raises
    ------
    ConfigurationError
        If ``name`` is taken by another builder, or ``cancels_n`` names another axis.
    """
    bad = [a for a in cancels_n if a not in NAV_AXES]
    if bad:
        raise ConfigurationError(f"schedule {name!r}: cancels_n {bad}; allowed: "
                                 f"{', '.join(NAV_AXES)}")

    def deco(fn: _F) -> _F:
        SCHEDULES.add(name, ScheduleBuilder(name, fn, cancels, tuple(cancels_n)))
        return fn
    return deco


def unregister_schedule(name: str) -> None:
    """Remove a schedule registered by :func:`register_schedule` (no error if absent)."""
    SCHEDULES.remove(name)


def schedule_names() -> tuple[str, ...]:
    """The registered schedules' names, in registration order."""
    return SCHEDULES.names()


def schedule_help() -> str:
    """One clause per schedule, ``name (what it cancels)``, joined by semicolons (for --help)."""
    return "; ".join(f"{b.name} ({b.cancels})" for b in SCHEDULES.values())


def _steps(rows, rotate_s, stop_s):
    return tuple(Step(JOINT_NAMES.index(j), float(a), rotate_s, stop_s) for j, a in rows)


_EIGHT = (("outer", 180), ("inner", 180), ("outer", -180), ("inner", -180),
          ("inner", -180), ("outer", -180), ("inner", 180), ("outer", 180))
_SWAP = {"outer": "inner", "inner": "outer"}


_HORIZONTAL = ("east", "north")


@register_schedule("none", cancels="nothing: the IMU held at its start attitude")
def _none(**_: float) -> tuple[tuple[Step, ...], bool]:
    return (), False


@register_schedule("single-axis", cancels="east and north constant biases: whole turns about "
                   "the vertical at a constant rate", cancels_n=_HORIZONTAL)
def _single_axis(*, rate_dps: float, **_: float) -> tuple[tuple[Step, ...], bool]:
    return (Step(0, 360.0, 360.0 / rate_dps, 0.0),), True


@register_schedule("single-axis-reversing", cancels="east and north constant biases, and a "
                   "gyro scale factor's heading error every two turns", cancels_n=_HORIZONTAL)
def _single_axis_reversing(*, rate_dps: float, **_: float) -> tuple[tuple[Step, ...], bool]:
    return (Step(0, 360.0, 360.0 / rate_dps, 0.0), Step(0, -360.0, 360.0 / rate_dps, 0.0)), True


@register_schedule("4-position", cancels="east and north constant biases, rotations included: "
                   "stops at 0, 180, 270, 90 deg about the vertical, each half turn travelled "
                   "both ways", cancels_n=_HORIZONTAL)
def _four_position(*, rotate_s: float, stop_s: float, **_: float) -> tuple[tuple[Step, ...], bool]:
    return _steps((("outer", 180), ("outer", 90), ("outer", -180), ("outer", -90),
                   ("outer", -180), ("outer", 90), ("outer", 180), ("outer", -90)), rotate_s,
                  stop_s), False


@register_schedule("dual-axis-8", cancels="constant biases on all three axes, rotations "
                   "included", cancels_n=NAV_AXES)
def _dual_axis_8(*, rotate_s: float, stop_s: float, **_: float) -> tuple[tuple[Step, ...], bool]:
    return _steps(_EIGHT, rotate_s, stop_s), False


@register_schedule("dual-axis-16", cancels="constant biases on all three axes, rotations "
                   "included, with each pair of rotations also travelled in reverse",
                   cancels_n=NAV_AXES)
def _dual_axis_16(*, rotate_s: float, stop_s: float, **_: float) -> tuple[tuple[Step, ...], bool]:
    swapped = _steps(tuple((_SWAP[j], a) for j, a in _EIGHT), rotate_s, stop_s)
    return _steps(_EIGHT, rotate_s, stop_s) + swapped, False


def get_schedule(name: str, *, rotate_s: float = 6.0, stop_s: float = 54.0,
                 rate_dps: float = 6.0) -> ModulationSchedule:
    """The named schedule (module docstring table).

    Parameters
    ----------
    name : one of :data:`SCHEDULES`
    rotate_s, stop_s : float
        Rotation and stop time of each indexing step, s.
    rate_dps : float
        Turn rate of ``single-axis``, deg/s.
    """
    if name not in SCHEDULES:
        raise ConfigurationError(f"modulation = {name!r}; allowed: "
                                 f"{', '.join(schedule_names())}")
    for what, v in (("rotate_s", rotate_s), ("rate_dps", rate_dps)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigurationError(f"{what} = {v!r} must be a positive number")
    if not (math.isfinite(stop_s) and stop_s >= 0):
        raise ConfigurationError(f"stop_s = {stop_s!r} must be >= 0")
    steps, continuous = SCHEDULES[name].build(rotate_s=rotate_s, stop_s=stop_s,
                                              rate_dps=rate_dps)
    return ModulationSchedule(name, tuple(steps), continuous=continuous)


def joint_dcm(q) -> np.ndarray:
    """``C_bn = Rz(q0) Rx(q1) Ry(q2)`` of joint angles q (..., 3), rad, shape (..., 3, 3)
    (:func:`rrins_mj.core.frames.attitude_to_dcm` with ``(roll, pitch, heading) = (q2, q1,
    -q0)``)."""
    q = np.asarray(q, float)
    return attitude_to_dcm(q[..., 2], q[..., 1], -q[..., 0])


def mean_dcm_bn(schedule: ModulationSchedule, q_start=(0.0, 0.0, 0.0),
                samples: int = 20000) -> np.ndarray:
    """The time average of ``C_bn`` over one period of the schedule (midpoint rule).

    A constant body bias ``b`` acts in the navigation frame on average as ``mean_dcm_bn @ b``:
    the rows that vanish are the directions the schedule modulates away.
    """
    P = schedule.period_s
    if not math.isfinite(P):
        return joint_dcm(np.asarray(q_start, float)[None])[0]
    t = (np.arange(samples) + 0.5) * P / samples
    return joint_dcm(schedule.joint_angles(t, q_start)).mean(axis=0)


def velocity_step_bn(schedule: ModulationSchedule, q_start=(0.0, 0.0, 0.0),
                     samples: int = 20000) -> np.ndarray:
    """The start's velocity step a constant body bias leaves, s: the period mean of
    ``∫_0^t C_bn dt`` (midpoint rule).

    Under a schedule whose ``mean_dcm_bn`` cancels a bias, the velocity error of a constant
    body-frame accelerometer bias ``∇`` (m/s^2) is periodic about ``velocity_step_bn @ ∇``
    (m/s): to first order the schedule leaves that constant velocity error, which drives a
    Schuler oscillation (``∇/ω_r`` across the first part-turn under continuous rotation at
    ``ω_r``; ``∇ T/4`` per axis for ``4-position`` with stops of ``T``, which starts in a
    hold).

    Parameters
    ----------
    schedule : ModulationSchedule
        Its period must be finite.
    q_start : (3,)
        Joint angles at the start, rad.
    samples : int
        Midpoint samples over one period.

    Returns
    -------
    ndarray, shape (3, 3)
        s; the rows are the navigation frame's (ENU), the columns the body's.
    """
    P = schedule.period_s
    if not math.isfinite(P):
        raise ConfigurationError(f"schedule {schedule.name!r} has no period: a held bias's "
                                 "velocity error grows without bound")
    dt = P / samples
    t = (np.arange(samples) + 0.5) * dt
    C = joint_dcm(schedule.joint_angles(t, q_start))
    # the velocity at each midpoint: the whole samples before it and half of its own
    v = (np.cumsum(C, axis=0) - 0.5 * C) * dt
    return v.mean(axis=0)
