"""Multi-position calibration schedules: holds and 90-degree rotations about the body axes.

A :class:`CalibSchedule` is a table of steps: hold the IMU still for ``hold_s``, then turn it
by ``angle_deg`` about one of its own body axes (x, y or z of the gimbal's inner frame) in
``rotate_s`` with the gimbal's minimum-jerk profile (:func:`rrins_mj.core.frames.minimum_jerk`),
and a last hold. Position k's attitude relative to the base is

    E_0 = the start (gimbal angles),    E_{k+1} = E_k Rot(axis_k, angle_k),

so the rotation is about a fixed axis in the body frame and in the base frame alike, and what
a gyro integrates through it is ``angle * axis`` plus the Earth rate seen on the way
(:func:`slew_earth_weight`). The gimbal angles of every position (``Rz(q0) Rx(q1) Ry(q2)``,
:func:`rrins_mj.core.frames.gimbal_angles`) are :meth:`CalibSchedule.gimbal_angles`; a body
axis rotation is a single joint's turn only when that joint's axis is the body axis at that
position, so on the gimbal it is in general a coordinated move of several joints.

The built-in tables (:data:`CALIB_SCHEDULES`):

===============  =================================================================================
``19-position``  after Xie Bo et al. (2011): 18 rotations of 90 deg about the body axes at a mean
                 10 deg/s (9 s each), 20 s holds, the first hold 70 s. The order is the
                 project's reconstruction with that paper's shape: three turns about x, three
                 about y, three about z in the positive sense, then the same in the negative sense
                 (six about each body axis, every axis up and down at some position)
``12-position``  the first nine turns of the 19-position table, then one turn about x and one about
                 y in the negative sense (11 rotations, 12 positions): every parameter of the
                 calibration model stays observable, at a larger bound
===============  =================================================================================

Their body-y-vertical positions are at the gimbal lock of ``Rz Rx Ry``, beyond the MuJoCo
gimbal's middle joint (+-85 deg). A :class:`GimbalCalibSchedule` is a table the gimbal runs:
one joint turned at a time (a turn about a fixed body axis), every position within the joints'
ranges. The built-in one (:data:`GIMBAL_CALIB_SCHEDULES`):

===============  =================================================================================
``gimbal-19``    18 single-joint turns from level: the inner joint (body y) by 90 deg three times,
                 the outer joint (about the vertical: body x when rolled 270 deg, body z when
                 level), the middle joint by +80, -160 and +80 deg (body y up and down to 80 deg)
                 with inner and outer turns between, then back in the negative sense; 70 s first
                 hold, 20 s holds, slews at the gimbal's 60 deg/s limit. Every body axis is turned
                 about both ways, every triad axis sees +-g (y: +-0.985 g), every tetrahedron axis
                 at least 0.74 g each way; its bound is that of ``19-position``
===============  =================================================================================
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import (
    dcm_to_attitude,
    gimbal_angles,
    minimum_jerk,
    rot_x,
    rot_y,
    rot_z,
    skew,
)

__all__ = ["CALIB_SCHEDULES", "GIMBAL_CALIB_SCHEDULES", "CalibSchedule", "CalibStep",
           "GimbalCalibSchedule", "JointStep", "TurnCalibSchedule", "axis_rotation",
           "get_calib_schedule", "slew_earth_weight", "slew_halves"]

#: Gauss-Legendre nodes of the Earth-rate integral over one rotation (the integrand is smooth;
#: 32 nodes give it to rounding for turns up to 180 deg).
_NODES = 32


def _check_turn(what: str, angle_deg: float, hold_s: float, rotate_s: float) -> None:
    """Refuse a step's turn angle outside (0, 180) deg in size, or a hold or turn time <= 0."""
    if not (np.isfinite(angle_deg) and 0 < abs(angle_deg) < 180):
        raise ConfigurationError(f"{what}.angle_deg={angle_deg!r} must be a finite angle with "
                                 "0 < |angle| < 180 deg")
    if not (hold_s > 0 and rotate_s > 0):
        raise ConfigurationError(f"{what} hold_s={hold_s!r} and rotate_s={rotate_s!r} must be "
                                 "> 0 s")


@dataclass(frozen=True)
class CalibStep:
    """One row of a calibration schedule: hold ``hold_s``, then turn by ``angle_deg`` about
    body axis ``axis`` (0 = x, 1 = y, 2 = z) in ``rotate_s``."""

    axis: int
    angle_deg: float
    hold_s: float = 20.0
    rotate_s: float = 9.0

    def __post_init__(self) -> None:
        if self.axis not in (0, 1, 2):
            raise ConfigurationError(f"CalibStep.axis={self.axis!r} must be 0, 1 or 2 (body x, "
                                     "y, z)")
        _check_turn("CalibStep", self.angle_deg, self.hold_s, self.rotate_s)


class _StepTable:
    """What a table of steps (each with ``hold_s``, ``angle_deg``, ``rotate_s``) and a final
    hold derives alike, whether its turns are about body axes or gimbal joints."""

    steps: tuple[CalibStep, ...] | tuple[JointStep, ...]
    final_hold_s: float

    @property
    def n_positions(self) -> int:
        """Number of positions (stops) K."""
        return len(self.steps) + 1

    def holds(self) -> np.ndarray:
        """Hold time of each position, s, shape (K,)."""
        return np.array([s.hold_s for s in self.steps] + [self.final_hold_s])

    def slew_angles(self) -> np.ndarray:
        """Rotation angle of each slew, rad, shape (J,)."""
        return np.radians([s.angle_deg for s in self.steps])

    def slew_durations(self) -> np.ndarray:
        """Duration of each slew, s, shape (J,)."""
        return np.array([s.rotate_s for s in self.steps])

    def duration_s(self) -> float:
        """Total time: holds and rotations, s."""
        return float(self.holds().sum() + self.slew_durations().sum())


@dataclass(frozen=True)
class CalibSchedule(_StepTable):
    """A calibration schedule: its steps and the hold at the last position.

    Attributes
    ----------
    name : str
    steps : tuple of CalibStep
        One per rotation (J = K - 1 of them for K positions).
    final_hold_s : float
        Hold at the last position, s.
    """

    name: str
    steps: tuple[CalibStep, ...]
    final_hold_s: float = 20.0

    def slew_axes(self) -> np.ndarray:
        """Unit rotation axis of each slew in the body frame, shape (J, 3)."""
        return np.eye(3)[[s.axis for s in self.steps]].reshape(-1, 3)

    def stop_dcm(self, start: ArrayLike | None = None) -> np.ndarray:
        """The attitude of every position relative to the base, ``E_k``, shape (K, 3, 3).

        Parameters
        ----------
        start : array_like, shape (3, 3), optional
            ``E_0`` (default the identity: body x east, y north, z up on a level base that
            faces north).
        """
        E = np.eye(3) if start is None else np.asarray(start, dtype=float)
        if E.shape != (3, 3):
            raise ConfigurationError(f"start must be a (3, 3) rotation matrix, got {E.shape}")
        R = axis_rotation(self.slew_axes(), self.slew_angles())
        out = [E]
        for k in range(len(self.steps)):
            out.append(out[-1] @ R[k])
        return np.stack(out)

    def gimbal_angles(self, start: ArrayLike | None = None) -> np.ndarray:
        """Gimbal angles (outer, middle, inner) of every position, rad, shape (K, 3)."""
        return gimbal_angles(*dcm_to_attitude(self.stop_dcm(start)))


def axis_rotation(axis: ArrayLike, angle: ArrayLike) -> np.ndarray:
    """Rotation matrices about unit ``axis`` (..., 3) by ``angle`` (...) rad, (..., 3, 3)."""
    a = np.asarray(axis, dtype=float)
    t = np.asarray(angle, dtype=float)[..., None, None]
    K = np.zeros(a.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -a[..., 2], a[..., 1], -a[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = a[..., 2], -a[..., 1], a[..., 0]
    return np.eye(3) + np.sin(t) * K + (1.0 - np.cos(t)) * (K @ K)


@functools.lru_cache(maxsize=1)
def _profile_nodes() -> tuple[np.ndarray, np.ndarray]:
    """The minimum-jerk profile at the Gauss-Legendre nodes on [0, 1], and the weights."""
    x, wq = np.polynomial.legendre.leggauss(_NODES)
    p, _ = minimum_jerk(0.5 * (x + 1.0))
    p.flags.writeable = False
    wq.flags.writeable = False
    return p, wq


def slew_earth_weight(axis: ArrayLike, angle: ArrayLike, duration: ArrayLike) -> np.ndarray:
    """``W = integral_0^T Rot(axis, angle p(t / T))^T dt`` of minimum-jerk slews, s, (J, 3, 3).

    A gyro fixed in the body integrates, through a slew that starts at ``C_nb_k``, the body
    rate ``angle * axis`` plus the Earth rate ``W C_nb_k omega_ie_n`` (body frame of the
    slew's start). ``Rot(a, t)^T = I - sin(t) [a x] + (1 - cos(t)) [a x]^2``, so two scalar
    integrals per slew, by Gauss-Legendre quadrature (:data:`_NODES` nodes).

    Parameters
    ----------
    axis : array_like, shape (J, 3)
        Unit rotation axes in the body frame.
    angle : array_like, shape (J,)
        Rotation angles, rad.
    duration : array_like, shape (J,)
        Slew times, s.

    Returns
    -------
    ndarray, shape (J, 3, 3)
    """
    p, wq = _profile_nodes()
    ang = np.asarray(angle, float)[:, None] * p                 # (J, Q)
    # Rot(a, t)^T = I - sin t [a x] + (1 - cos t) [a x]^2: only two scalar integrals per slew
    s1 = 0.5 * np.sin(ang) @ wq
    s2 = 0.5 * (1.0 - np.cos(ang)) @ wq
    K = skew(np.asarray(axis, float))
    T = np.asarray(duration, float)[:, None, None]
    return T * (np.eye(3) - s1[:, None, None] * K + s2[:, None, None] * (K @ K))


def slew_halves(axis: ArrayLike, angle: ArrayLike, duration: ArrayLike) -> dict[str, np.ndarray]:
    """What an accelerometer integrates through each half of minimum-jerk slews, (J, 2, ...).

    Through a slew from stop k an accelerometer at ``r`` (body frame) reads the specific force
    of the centre ``R(t)^T f_k`` plus the centripetal ``[w x]^2 r`` and the tangential
    ``dw/dt x r``; over each half (split at the peak rate, ``t = T / 2``) these integrate to
    ``W f_k + L r`` with ``L = integral [w x]^2 dt +- [w_mid x]`` (the tangential part, +
    in the first half, - in the second), and an output lag ``tau`` takes
    ``tau (D f_k + O r)`` off, ``D = R_end^T - R_start^T`` and ``O = [w_end x]^2 - [w_start
    x]^2`` at the half's ends (docs/method.md §11).

    Parameters
    ----------
    axis, angle, duration : array_like, shapes (J, 3), (J,), (J,)
        As :func:`slew_earth_weight`.

    Returns
    -------
    dict of ndarray
        ``weight`` (J, 2, 3, 3) s, ``force_lag`` D (J, 2, 3, 3), ``lever`` L (J, 2, 3, 3)
        rad^2/s and rad/s, ``lever_lag`` O (J, 2, 3, 3) rad^2/s^2, ``force_weight`` (J, 2, 3,
        3, 3, 3) s (``M[a, b, c, d] = integral R[c, a] R[d, b] dt``, so that ``integral
        (R^T f)(R^T f)^T dt = M : f f^T``), ``duration`` (J, 2) s.
    """
    a = np.asarray(axis, float)
    ang = np.asarray(angle, float)
    T = np.asarray(duration, float)
    K = skew(a)
    KK = K @ K
    x, wq = np.polynomial.legendre.leggauss(_NODES)
    s = np.concatenate([0.25 * (x + 1.0), 0.5 + 0.25 * (x + 1.0)])     # both halves' nodes
    p, dp = minimum_jerk(s)
    R = axis_rotation(a[:, None, :], ang[:, None] * p).reshape(-1, 2, _NODES, 3, 3)
    w = 0.25 * wq * T[:, None]                                           # (J, Q) per half
    weight = np.einsum("jq,jhqba->jhab", w, R)
    force = np.einsum("jq,jhqca,jhqdb->jhabcd", w, R, R)
    rate2 = (ang[:, None, None] * dp.reshape(2, _NODES) / T[:, None, None]) ** 2  # (J, 2, Q)
    cent = np.einsum("jq,jhq->jh", w, rate2)[..., None, None] * KK[:, None]
    w_mid = ang * 1.875 / T                                              # p'(1/2) = 15/8
    tang = np.stack([w_mid, -w_mid], axis=1)[..., None, None] * K[:, None]
    R_mid = axis_rotation(a, 0.5 * ang)
    R_end = axis_rotation(a, ang)
    I = np.broadcast_to(np.eye(3), R_mid.shape)
    force_lag = np.stack([np.swapaxes(R_mid, -1, -2) - I,
                          np.swapaxes(R_end - R_mid, -1, -2)], axis=1)
    O_mid = (w_mid**2)[:, None, None] * KK
    lever_lag = np.stack([O_mid, -O_mid], axis=1)
    return {"weight": weight, "force_lag": force_lag, "lever": cent + tang,
            "lever_lag": lever_lag, "force_weight": force,
            "duration": np.stack([0.5 * T, 0.5 * T], axis=1)}


def _table(name: str, turns: str, *, first_hold_s: float = 70.0, hold_s: float = 20.0,
           rate_dps: float = 10.0) -> CalibSchedule:
    rot = 90.0 / rate_dps
    steps = []
    for i, t in enumerate(turns.split()):
        steps.append(CalibStep("xyz".index(t[0]), 90.0 if t[1] == "+" else -90.0,
                               first_hold_s if i == 0 else hold_s, rot))
    return CalibSchedule(name, tuple(steps), hold_s)


#: The built-in calibration schedules by name (module docstring).
CALIB_SCHEDULES: dict[str, CalibSchedule] = {
    "19-position": _table("19-position", "x+ x+ x+ y+ y+ y+ z+ z+ z+ x- x- x- y- y- y- z- z- z-"),
    "12-position": _table("12-position", "x+ x+ x+ y+ y+ y+ z+ z+ z+ x- y-"),
}


def get_calib_schedule(name: str) -> CalibSchedule | GimbalCalibSchedule:
    """The built-in schedule ``name`` (:data:`CALIB_SCHEDULES`, :data:`GIMBAL_CALIB_SCHEDULES`)."""
    known: dict[str, CalibSchedule | GimbalCalibSchedule] = {**CALIB_SCHEDULES,
                                                             **GIMBAL_CALIB_SCHEDULES}
    try:
        return known[name]
    except KeyError:
        raise ConfigurationError(f"unknown calibration schedule {name!r}; known: "
                                 f"{', '.join(known)}") from None


# ------------------------------------------------------------------ schedules of gimbal joints
#: The gimbal's joints by name: outer (about the base's vertical), middle, inner (body y).
JOINTS = ("outer", "middle", "inner")
#: The middle joint's range on the MuJoCo gimbal, deg.
MIDDLE_LIMIT_DEG = 85.0


@dataclass(frozen=True)
class JointStep:
    """One row of a gimbal calibration schedule: hold ``hold_s``, then turn joint ``joint``
    (0 outer, 1 middle, 2 inner) by ``angle_deg``, the other joints held, in ``rotate_s``."""

    joint: int
    angle_deg: float
    hold_s: float = 20.0
    rotate_s: float = 2.8

    def __post_init__(self) -> None:
        if self.joint not in (0, 1, 2):
            raise ConfigurationError(f"JointStep.joint={self.joint!r} must be 0, 1 or 2 (outer, "
                                     "middle, inner)")
        _check_turn("JointStep", self.angle_deg, self.hold_s, self.rotate_s)


@dataclass(frozen=True)
class GimbalCalibSchedule(_StepTable):
    """A calibration schedule the gimbal runs one joint at a time.

    Each slew turns a single joint, so it is a rotation about a fixed axis in the body frame
    (the joint's axis: for the inner joint body y, for the middle one ``Ry(q2)^T x``, for the
    outer one the base's vertical ``E^T z``), what the calibration model's slews are
    (docs/method.md §11.2, §11.5). It has the interface of :class:`CalibSchedule` that
    :func:`rrins_mj.sim.calibration.schedule_data` reads (``stop_dcm``, ``slew_axes``,
    ``slew_angles``, ``slew_durations``, ``holds``), and the gimbal's stops
    (:meth:`stop_attitudes_deg`) for a scenario.

    Attributes
    ----------
    name : str
    start_deg : tuple of float
        Joint angles (outer, middle, inner) of the first position, deg.
    steps : tuple of JointStep
    final_hold_s : float
    """

    name: str
    start_deg: tuple[float, float, float]
    steps: tuple[JointStep, ...]
    final_hold_s: float = 20.0

    def __post_init__(self) -> None:
        q = self.joint_angles_deg()
        if np.any(np.abs(q[:, 1]) > MIDDLE_LIMIT_DEG):
            k = int(np.argmax(np.abs(q[:, 1]) > MIDDLE_LIMIT_DEG))
            raise ConfigurationError(f"{self.name}: position {k + 1} puts the middle joint at "
                                     f"{q[k, 1]:g} deg, outside its +-{MIDDLE_LIMIT_DEG:g} deg")

    def joint_angles_deg(self) -> np.ndarray:
        """Joint angles (outer, middle, inner) of every position, deg, shape (K, 3)."""
        out = [np.asarray(self.start_deg, dtype=float)]
        for st in self.steps:
            q = out[-1].copy()
            q[st.joint] += st.angle_deg
            out.append(q)
        return np.stack(out)

    def stop_attitudes_deg(self) -> np.ndarray:
        """Each position as the scenario's (roll, pitch, heading), deg, shape (K, 3)
        (roll = inner, pitch = middle, heading = -outer, docs/method.md §5), roll and heading
        wrapped to [0, 360)."""
        q = self.joint_angles_deg()
        return np.stack([np.mod(q[:, 2], 360.0), q[:, 1], np.mod(-q[:, 0], 360.0)], axis=1)

    def stop_dcm(self, start: ArrayLike | None = None) -> np.ndarray:
        """``E_k = Rz(q0) Rx(q1) Ry(q2)`` of every position, shape (K, 3, 3) (``start`` must
        be None: the start is the table's)."""
        if start is not None:
            raise ConfigurationError(f"{self.name}: a gimbal schedule starts at its own joint "
                                     "angles (start_deg)")
        q = np.radians(self.joint_angles_deg())
        return rot_z(q[:, 0]) @ rot_x(q[:, 1]) @ rot_y(q[:, 2])

    def slew_axes(self) -> np.ndarray:
        """Unit rotation axis of each slew in the body frame of its start, shape (J, 3)."""
        q = np.radians(self.joint_angles_deg())
        out = []
        for k, st in enumerate(self.steps):
            Rx, Ry = rot_x(q[k, 1]), rot_y(q[k, 2])
            joint_axis = (Ry.T @ Rx.T @ np.array([0.0, 0.0, 1.0]), Ry.T @ np.array([1.0, 0, 0]),
                          np.array([0.0, 1.0, 0.0]))[st.joint]
            out.append(joint_axis)
        return np.array(out).reshape(-1, 3)


def _joint_table(name: str, start: tuple[float, float, float], turns: str, *,
                 first_hold_s: float = 70.0, hold_s: float = 20.0) -> GimbalCalibSchedule:
    steps = []
    for i, t in enumerate(turns.split()):
        joint = "OMI".index(t[0])
        angle = float(t[1:])
        # the MuJoCo gimbal's minimum-jerk slew at its 60 deg/s rate limit
        steps.append(JointStep(joint, angle, first_hold_s if i == 0 else hold_s,
                               1.875 * abs(angle) / 60.0))
    return GimbalCalibSchedule(name, start, tuple(steps), hold_s)


#: Calibration schedules of single-joint turns that the MuJoCo gimbal reaches (module
#: docstring of :class:`GimbalCalibSchedule`; docs/method.md §11.5).
GIMBAL_CALIB_SCHEDULES: dict[str, GimbalCalibSchedule] = {
    "gimbal-19": _joint_table(
        "gimbal-19", (0.0, 0.0, 0.0),
        "I+90 I+90 I+90 O+90 I+90 O+90 M+80 I+90 O+90 M-160 I-90 O-90 M+80 O-90 I-90 O-90 "
        "I-90 I-90"),
}


# ------------------------------------------------------------------ schedules of given turns
@dataclass(frozen=True, eq=False)
class TurnCalibSchedule:
    """A calibration schedule given by its positions and turns: what the schedule search
    returns (:meth:`rrins_mj.studies.optimize_calibration.CalibScheduleResult.schedule`).

    Each turn is a fixed-axis rotation ``E_{k+1} = E_k Rot(axis_k, angle_k)`` of up to
    180 deg in size (about a body axis or the base's vertical). It has the interface of
    :class:`CalibSchedule` that :func:`rrins_mj.sim.calibration.schedule_data` reads, and the
    positions as the scenario's stops (:meth:`stop_attitudes_deg`) for the MuJoCo gimbal, which
    moves between them by its own joint paths.

    Attributes
    ----------
    name : str
    E : ndarray, shape (K, 3, 3)
        Every position relative to the base.
    axes : ndarray, shape (K - 1, 3)
        Unit rotation axis of each turn in the body frame of its start.
    angles_rad : ndarray, shape (K - 1,)
        Rotation angles, rad (``0 < |angle| <= pi``).
    durations_s : ndarray, shape (K - 1,)
        Duration of each turn, s (> 0).
    holds_s : ndarray, shape (K,)
        Hold of each position, s (> 0).
    """

    name: str
    E: np.ndarray
    axes: np.ndarray
    angles_rad: np.ndarray
    durations_s: np.ndarray
    holds_s: np.ndarray

    def __post_init__(self) -> None:
        E, axes = np.asarray(self.E, float), np.asarray(self.axes, float)
        ang, T = np.asarray(self.angles_rad, float), np.asarray(self.durations_s, float)
        holds = np.asarray(self.holds_s, float)
        K = E.shape[0] if E.ndim == 3 else 0
        if E.shape != (K, 3, 3) or K < 2 or axes.shape != (K - 1, 3) or \
                ang.shape != (K - 1,) or T.shape != (K - 1,) or holds.shape != (K,):
            raise ConfigurationError(f"{self.name}: give K >= 2 positions (K, 3, 3), K - 1 "
                                     "axes (3,), angles and durations, and K holds")
        if not (np.all(np.isfinite(ang)) and np.all(np.abs(ang) > 0)
                and np.all(np.abs(ang) <= np.pi + 1e-12)):
            raise ConfigurationError(f"{self.name}: every turn angle must satisfy "
                                     "0 < |angle| <= 180 deg")
        if not (np.all(T > 0) and np.all(holds > 0)):
            raise ConfigurationError(f"{self.name}: turn durations and holds must be > 0 s")
        if not np.allclose(E[:-1] @ axis_rotation(axes, ang), E[1:], atol=1e-9):
            raise ConfigurationError(f"{self.name}: the turns do not lead from each position "
                                     "to the next")
        for name, a in (("E", E), ("axes", axes), ("angles_rad", ang), ("durations_s", T),
                        ("holds_s", holds)):
            object.__setattr__(self, name, a)

    @property
    def n_positions(self) -> int:
        """Number of positions (stops) K."""
        return int(self.E.shape[0])

    def holds(self) -> np.ndarray:
        """Hold time of each position, s, shape (K,)."""
        return self.holds_s.copy()

    def stop_dcm(self, start: ArrayLike | None = None) -> np.ndarray:
        """``E_k`` of every position, shape (K, 3, 3) (``start`` must be None: the table's)."""
        if start is not None:
            raise ConfigurationError(f"{self.name}: the schedule starts at its own first "
                                     "position")
        return self.E.copy()

    def slew_axes(self) -> np.ndarray:
        """Unit rotation axis of each slew in the body frame of its start, shape (J, 3)."""
        return self.axes.copy()

    def slew_angles(self) -> np.ndarray:
        """Rotation angle of each slew, rad, shape (J,)."""
        return self.angles_rad.copy()

    def slew_durations(self) -> np.ndarray:
        """Duration of each slew, s, shape (J,)."""
        return self.durations_s.copy()

    def duration_s(self) -> float:
        """Total time: holds and rotations, s."""
        return float(self.holds_s.sum() + self.durations_s.sum())

    def stop_attitudes_deg(self, pitch_limit_deg: float | None = MIDDLE_LIMIT_DEG
                           ) -> np.ndarray:
        """Each position as the scenario's (roll, pitch, heading), deg, shape (K, 3).

        Raises
        ------
        ConfigurationError
            A position whose pitch (the middle joint) is beyond ``pitch_limit_deg``.
        """
        roll, pitch, heading = (np.degrees(a) for a in dcm_to_attitude(self.E))
        if pitch_limit_deg is not None and np.any(np.abs(pitch) > pitch_limit_deg + 1e-9):
            k = int(np.argmax(np.abs(pitch) > pitch_limit_deg + 1e-9))
            raise ConfigurationError(f"{self.name}: position {k + 1} has pitch {pitch[k]:.6g} "
                                     f"deg, beyond the gimbal's +-{pitch_limit_deg:g} deg")
        return np.stack([np.mod(roll, 360.0), pitch, np.mod(heading, 360.0)], axis=1)
