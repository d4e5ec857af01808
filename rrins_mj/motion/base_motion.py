"""What the base under the gimbal does: the prescribed motion, and the platform's seam for it.

The base frame ``m`` is fixed to the gimbal's base; when the base is still it is the local
ENU frame ``n``. A moving base is described by terms, each about or along one axis of the base
frame (x, y, z), summed per axis:

- :class:`Sway`: angular, ``a(t) = amplitude sin(2 pi t / period + phase)`` (a moored ship:
  degrees at 5-30 s);
- :class:`Oscillation`: linear, the same law in metres (heave along z, surge and sway along
  y and x);
- :class:`Vibration`: band-limited random acceleration, linear (m/s^2) or angular (rad/s^2),
  from an RMS and a band or from a PSD table, as a sum of sinusoids whose phases (and
  frequencies within their bins) are drawn from the run's generator;
- :class:`Shock`: a half-sine acceleration pulse of a given peak and duration at a given time,
  linear or angular; the velocity it leaves is taken out by an opposite half-sine of the same
  area over ``recovery_s``, so the base comes to rest displaced.

t is the simulated time since the start of the run, s. The angles ``(a_x, a_y, a_z)`` give the
base's attitude ``C_nm = Rz(a_z) Ry(a_y) Rx(a_x)`` (z outermost), so one term about one axis
turns the base about that axis by exactly its angle; the rotation is about the *rotation
centre*, a point fixed in the base frame (``MovingBase.centre_m``, m from the gimbal's base
origin; a ship's centre of rotation may be metres below the gimbal). The linear terms move the
rotation centre along the n axes. Every quantity is analytic (:meth:`MovingBase.kinematics`),
and :func:`point_readings` gives the ideal gyro and accelerometer readings of any point of a
rigid body carried by the base, with the lever-arm terms.

Each term type is registered under its TOML name (:func:`register_term`: the
``[[base_motion.<name>]]`` tables of a scenario, :data:`TERM_TYPES`): a new kind of term is one
frozen dataclass with an
``axis``, a ``kind`` (``"linear"`` or ``"angular"``) and ``values(t) -> (x, v, a)`` (and
``realise(rng)`` when it is random), decorated with ``@register_term("name")``. Nothing else
changes: the MuJoCo drive (:mod:`rrins_mj.sim.physics.base_drive`) and the kinematic
simulator read only the per-axis sums (:meth:`MovingBase.axis_values`).

The platform (:class:`~rrins_mj.sim.physics.platform.Platform`) asks a :class:`BaseMotion`
whether it is :attr:`~BaseMotion.still`: only then does a dwell have the closed form
(``Platform.dwell(mode="closed")``); on a moving base the MuJoCo model gets six driven base
joints whose servos follow :meth:`MovingBase.setpoints` (:mod:`rrins_mj.sim.physics.base_drive`),
and a dwell is stepped.

A scenario carries its base motion (``Scenario.base_motion``) and
:func:`rrins_mj.sim.simulate.make_platform` passes it on, so the simulate, campaign and reproduce
paths do not change when a motion is added. :class:`BaseMotion` itself is the still base,
which changes nothing: the same model, the same numbers, the same speed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import rot_x, rot_y, rot_z
from rrins_mj.core.registry import Registry
from rrins_mj.core.textfmt import plain

__all__ = ["AXES", "TERM_TYPES", "BaseKinematics", "BaseMotion", "BaseTerm", "MovingBase",
           "Oscillation", "Shock", "Sway", "Vibration", "angular_kinematics", "point_readings",
           "register_term", "unregister_term"]

#: The base-frame axes a term acts about or along.
AXES = ("x", "y", "z")
_AXIS = {a: i for i, a in enumerate(AXES)}
#: Sinusoids per vibration term (default).
VIBRATION_COMPONENTS = 64

Arrays3 = tuple[np.ndarray, np.ndarray, np.ndarray]


class BaseTerm(Protocol):
    """What a base-motion term provides (a frozen dataclass registered by :func:`register_term`).

    ``axis`` is one of :data:`AXES`, ``kind`` ``"linear"`` (m) or ``"angular"`` (rad), and
    ``values(t)`` the displacement, velocity and acceleration at times ``t`` (each shaped
    like ``t``). A random term also has ``realise(rng) -> term`` (its draws from the run's
    generator, in term order), and a term with a time scale ``shortest_period_s`` (s: the
    shortest period of its motion), which :func:`check_resolved` compares with the timestep.
    """

    axis: str
    kind: str

    def values(self, t: Any) -> Arrays3:
        """Displacement, velocity and acceleration at times ``t`` (s)."""
        ...


#: Fewest simulation timesteps per period of the fastest base motion: below it a stepped
#: simulation does not resolve the motion (the drive's accelerations alias, and MuJoCo's
#: integration diverges).
STEPS_PER_PERIOD_MIN = 10


def shortest_period_s(motion: object) -> float:
    """The shortest period of a base motion's terms, s (inf for a still base or terms
    without a time scale)."""
    periods = [float(getattr(t, "shortest_period_s", math.inf))
               for t in getattr(motion, "terms", ())]
    return min(periods, default=math.inf)


def check_resolved(motion: object, timestep_s: float) -> None:
    """Refuse a base motion faster than a simulation with timestep ``timestep_s`` resolves.

    Raises
    ------
    ConfigurationError
        When the shortest period is below :data:`STEPS_PER_PERIOD_MIN` timesteps: names the
        term, its period and the shortest period allowed.
    """
    least = STEPS_PER_PERIOD_MIN * float(timestep_s)
    for i, term in enumerate(getattr(motion, "terms", ())):
        period = float(getattr(term, "shortest_period_s", math.inf))
        if period < least:
            name = next((n for n, c in TERM_TYPES.items() if type(term) is c),
                        type(term).__name__)
            raise ConfigurationError(
                f"base_motion {name} (term {i + 1}): its shortest period {period:.3g} s is "
                f"shorter than {STEPS_PER_PERIOD_MIN} timesteps of {float(timestep_s):g} s; "
                f"the simulation cannot resolve it: give periods of at least {least:g} s (a "
                f"band up to {1.0 / least:g} Hz), or a shorter platform.timestep_s")


#: The term types by their TOML name (``[[base_motion.<name>]]``), in registration order
#: (the order of :meth:`MovingBase.to_dict`'s tables).
TERM_TYPES: Registry[type] = Registry("base-motion term", type, reserved=("centre_m",))
_T = TypeVar("_T", bound=type)


def register_term(name: str) -> Callable[[_T], _T]:
    """Class decorator: register a base-motion term type under its TOML table name.

    Parameters
    ----------
    name : str
        The key of the term's array of tables in a scenario's ``[base_motion]``.

    Raises
    ------
    ConfigurationError
        If the name is taken by another class, or is ``centre_m``.
    """
    def deco(cls: _T) -> _T:
        for attr in ("values", "kind"):
            if not hasattr(cls, attr) and attr not in getattr(cls, "__dataclass_fields__", {}):
                raise ConfigurationError(f"base-motion term {cls.__name__} has no {attr!r}")
        TERM_TYPES.add(name, cls)
        return cls
    return deco


def unregister_term(name: str) -> None:
    """Remove a term type registered by :func:`register_term` (no error if absent)."""
    TERM_TYPES.remove(name)


def _term_names() -> str:
    return ", ".join(f"{cls.__name__} ({name!r})" for name, cls in TERM_TYPES.items())


class BaseMotion:
    """A base at rest (the default). Subclasses describe how the base moves.

    A subclass that moves sets :attr:`still` to False and gives the six base joints'
    :meth:`MovingBase.setpoints`; its description must round-trip through :meth:`to_dict` so that a
    scenario (and a log's metadata) can carry it.
    """

    #: True when the base does not move: a dwell is then an exact equilibrium.
    still: bool = True

    def realise(self, rng: np.random.Generator) -> BaseMotion:
        """This motion with its random parts drawn from ``rng`` (a still base: itself)."""
        return self

    def to_dict(self) -> dict:
        """JSON-ready description (empty for a still base)."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other.to_dict() == self.to_dict()

    def __hash__(self) -> int:
        return hash((type(self).__name__, repr(self.to_dict())))


# ------------------------------------------------------------------------------ terms
def _axis(value, what):
    if value not in _AXIS:
        raise ConfigurationError(f"{what}.axis = {value!r} is not allowed: use one of "
                                 f"{list(AXES)} (base-frame axes; x east, y north, z up when "
                                 "the base is still)")
    return value


def _num(value, what, *, lo=-math.inf, hi=math.inf, lo_open=False):
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.integer,
                                                            np.floating))
    v = float(value) if ok else float("nan")
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise ConfigurationError(f"{what} = {plain(value)} is not allowed: give a number in {rng}")
    return v


def _kind(value, what):
    if value not in ("linear", "angular"):
        raise ConfigurationError(f"{what}.kind = {value!r} is not allowed: use 'linear' or "
                                 "'angular'")
    return value


@register_term("sway")
@dataclass(frozen=True)
class Sway:
    """Angular sway about one base axis: ``amplitude sin(2 pi t / period + phase)``.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    amplitude_deg : float
        Peak angle, deg (abs(amplitude) <= 30).
    period_s : float
        Period, s (> 0).
    phase_deg : float
        Phase at t = 0, deg.
    """

    axis: str
    amplitude_deg: float
    period_s: float
    phase_deg: float = 0.0

    def __post_init__(self):
        _axis(self.axis, "sway")
        object.__setattr__(self, "amplitude_deg", _num(self.amplitude_deg,
                                                       "sway.amplitude_deg", lo=-30, hi=30))
        object.__setattr__(self, "period_s", _num(self.period_s, "sway.period_s", lo=0.0,
                                                  hi=1e6, lo_open=True))
        object.__setattr__(self, "phase_deg", _num(self.phase_deg, "sway.phase_deg",
                                                   lo=-3600, hi=3600))

    kind = "angular"

    @property
    def shortest_period_s(self) -> float:
        """The sway's period, s."""
        return self.period_s

    def values(self, t) -> Arrays3:
        """Angle (rad), rate (rad/s) and angular acceleration (rad/s^2) at times t."""
        w = 2.0 * math.pi / self.period_s
        A = math.radians(self.amplitude_deg)
        ph = w * np.asarray(t, float) + math.radians(self.phase_deg)
        s, c = np.sin(ph), np.cos(ph)
        return A * s, A * w * c, -A * w * w * s


@register_term("linear")
@dataclass(frozen=True)
class Oscillation:
    """Linear oscillation of the rotation centre along one axis (heave, surge, sway), m.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    amplitude_m : float
        Peak displacement, m (abs(amplitude) <= 100).
    period_s : float
        Period, s (> 0).
    phase_deg : float
        Phase at t = 0, deg.
    """

    axis: str
    amplitude_m: float
    period_s: float
    phase_deg: float = 0.0

    kind = "linear"

    def __post_init__(self):
        _axis(self.axis, "linear")
        object.__setattr__(self, "amplitude_m", _num(self.amplitude_m, "linear.amplitude_m",
                                                     lo=-100, hi=100))
        object.__setattr__(self, "period_s", _num(self.period_s, "linear.period_s", lo=0.0,
                                                  hi=1e6, lo_open=True))
        object.__setattr__(self, "phase_deg", _num(self.phase_deg, "linear.phase_deg",
                                                   lo=-3600, hi=3600))

    @property
    def shortest_period_s(self) -> float:
        """The oscillation's period, s."""
        return self.period_s

    def values(self, t) -> Arrays3:
        """Displacement (m), velocity (m/s), acceleration (m/s^2) at times t."""
        w = 2.0 * math.pi / self.period_s
        A = self.amplitude_m
        ph = w * np.asarray(t, float) + math.radians(self.phase_deg)
        s, c = np.sin(ph), np.cos(ph)
        return A * s, A * w * c, -A * w * w * s


@register_term("vibration")
@dataclass(frozen=True)
class Vibration:
    """Band-limited random vibration along or about one axis, defined by its acceleration.

    The acceleration is a sum of ``components`` sinusoids, one per equal bin of the band, each
    at a frequency drawn uniformly within its bin with a uniformly drawn phase and the
    amplitude ``sqrt(2 S(f) df)`` of the PSD ``S`` at it; displacement and velocity are the
    matching integrals (no drift). Draws come from the run's generator (:meth:`realise`); an
    unrealised vibration has no values.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    kind : {"linear", "angular"}
        Acceleration in m/s^2 or rad/s^2.
    rms : float or None
        RMS acceleration over the band (flat PSD), m/s^2 or rad/s^2.
    band_hz : (low, high)
        Band, Hz (0 < low < high): also the range of a ``psd`` table.
    psd : sequence of (f_hz, value) or None
        Instead of ``rms``: the acceleration PSD, (m/s^2)^2/Hz or (rad/s^2)^2/Hz, at
        frequencies (interpolated log-log, within ``band_hz``).
    components : int
        Number of sinusoids (8..4096).
    """

    axis: str
    kind: str = "linear"
    rms: float | None = None
    band_hz: tuple = (5.0, 50.0)
    psd: tuple | None = None
    components: int = VIBRATION_COMPONENTS
    #: Drawn by :meth:`realise`: (M,) frequencies Hz, (M,) phases rad, (M,) amplitudes.
    draw: tuple | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        _axis(self.axis, "vibration")
        _kind(self.kind, "vibration")
        lo, hi = (tuple(self.band_hz) + (None, None))[:2] if self.band_hz is not None else \
            (None, None)
        lo = _num(lo, "vibration.band_hz[0]", lo=0.0, hi=1e4, lo_open=True)
        hi = _num(hi, "vibration.band_hz[1]", lo=lo, hi=1e4, lo_open=True)
        object.__setattr__(self, "band_hz", (lo, hi))
        if (self.rms is None) == (self.psd is None):
            raise ConfigurationError("vibration: give either rms (with band_hz) or a psd "
                                     "table, not both")
        if self.rms is not None:
            object.__setattr__(self, "rms", _num(self.rms, "vibration.rms", lo=0.0, hi=1e4))
        else:
            try:
                tab = np.array(self.psd, dtype=float)
            except (TypeError, ValueError):
                tab = np.zeros((0,))
            if tab.ndim != 2 or tab.shape[1] != 2 or len(tab) < 2 or \
                    not np.all(np.isfinite(tab)) or np.any(tab <= 0) or \
                    np.any(np.diff(tab[:, 0]) <= 0):
                raise ConfigurationError("vibration.psd must be a table of at least two "
                                         "[f_hz, value] rows, frequencies increasing, values > 0")
            object.__setattr__(self, "psd", tuple(map(tuple, tab.tolist())))
        if isinstance(self.components, bool) or not isinstance(self.components,
                                                               (int, np.integer)) \
                or not 8 <= self.components <= 4096:
            raise ConfigurationError(f"vibration.components = {plain(self.components)} is not "
                                     "allowed: give an integer in 8..4096")

    @property
    def shortest_period_s(self) -> float:
        """The period of the band's upper edge, s."""
        return 1.0 / self.band_hz[1]

    def _psd_at(self, f):
        if self.psd is None:
            lo, hi = self.band_hz
            return np.full_like(f, self.rms**2 / (hi - lo))
        tab = np.asarray(self.psd)
        return np.exp(np.interp(np.log(f), np.log(tab[:, 0]), np.log(tab[:, 1])))

    def realise(self, rng: np.random.Generator) -> Vibration:
        """A copy with its frequencies, phases and amplitudes drawn from ``rng``."""
        M = int(self.components)
        lo, hi = self.band_hz
        edges = np.linspace(lo, hi, M + 1)
        f = edges[:-1] + rng.uniform(0.0, 1.0, M) * np.diff(edges)
        phase = rng.uniform(0.0, 2.0 * math.pi, M)
        amp = np.sqrt(2.0 * self._psd_at(f) * np.diff(edges))
        return dataclasses.replace(self, draw=(f, phase, amp))

    def values(self, t) -> Arrays3:
        """Displacement, velocity and acceleration (m or rad) at times t; needs a draw."""
        if self.draw is None:
            raise ConfigurationError("a vibration has no values before it is drawn: call "
                                     "realise(rng) (simulate does so with the run's seed)")
        f, phase, amp = self.draw
        t = np.asarray(t, float)
        out_shape = t.shape
        t = t.reshape(-1)
        w = 2.0 * math.pi * f
        x = np.zeros(t.size)
        v = np.zeros(t.size)
        a = np.zeros(t.size)
        step = max(256, int(2**21 // max(f.size, 1)))      # bounded temporaries
        for i0 in range(0, t.size, step):
            s, c = _sin_cos(t[i0:i0 + step], w, phase)
            a[i0:i0 + step] = s @ amp
            v[i0:i0 + step] = -(c @ (amp / w))
            x[i0:i0 + step] = -(s @ (amp / w**2))
        return x.reshape(out_shape), v.reshape(out_shape), a.reshape(out_shape)


def _sin_cos(t, w, phase, block: int = 256):
    """``sin`` and ``cos`` of ``outer(t, w) + phase``, (T, M).

    Uniformly spaced times (the simulator's steps) take phasor products: ``exp(i w t)`` at
    every 256th time, times ``exp(i w k dt)`` for the offsets k within a block, each exact
    to rounding (no recurrence), at a few complex multiplications per value instead of two
    transcendental functions.
    """
    T = t.size
    if T > 2 * block:
        dt = t[1] - t[0]
        k = np.arange(T)
        if np.allclose(t, t[0] + k * dt, rtol=0, atol=1e-9 * max(1.0, abs(t[-1]))):
            starts = t[::block]
            z0 = np.exp(1j * (np.multiply.outer(starts, w) + phase))          # (nb, M)
            rot = np.exp(1j * np.multiply.outer(np.arange(block) * dt, w))   # (block, M)
            z = (z0[:, None, :] * rot[None, :, :]).reshape(-1, w.size)[:T]
            return z.imag, z.real
    ph = np.multiply.outer(t, w) + phase
    return np.sin(ph), np.cos(ph)


@register_term("shock")
@dataclass(frozen=True)
class Shock:
    """A half-sine acceleration pulse, then its velocity taken out; linear or angular.

    ``a(t) = peak sin(pi (t - time_s) / duration_s)`` for ``time_s <= t < time_s +
    duration_s``, then ``-peak (duration_s / recovery_s) sin(pi (t - t1) / recovery_s)`` for
    ``t1 <= t < t1 + recovery_s`` (``t1`` the end of the pulse): the same area, so the base
    is at rest again, displaced by ``peak duration_s (duration_s + recovery_s) / pi``.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    kind : {"linear", "angular"}
    peak : float
        Peak acceleration, m/s^2 (linear) or rad/s^2 (angular).
    duration_s : float
        Pulse length, s (> 0).
    time_s : float
        Onset, s since the start of the run (>= 0).
    recovery_s : float or None
        Length of the opposite half-sine, s; None: 20 times ``duration_s``.
    """

    axis: str
    kind: str = "linear"
    peak: float = 10.0
    duration_s: float = 0.011
    time_s: float = 0.0
    recovery_s: float | None = None

    def __post_init__(self):
        _axis(self.axis, "shock")
        _kind(self.kind, "shock")
        object.__setattr__(self, "peak", _num(self.peak, "shock.peak", lo=-1e5, hi=1e5))
        object.__setattr__(self, "duration_s", _num(self.duration_s, "shock.duration_s",
                                                    lo=0.0, hi=1e3, lo_open=True))
        object.__setattr__(self, "time_s", _num(self.time_s, "shock.time_s", lo=0.0, hi=1e7))
        if self.recovery_s is not None:
            object.__setattr__(self, "recovery_s", _num(self.recovery_s, "shock.recovery_s",
                                                        lo=0.0, hi=1e4, lo_open=True))

    @property
    def shortest_period_s(self) -> float:
        """The period of the pulse's half-sine, 2 ``duration_s`` (s)."""
        return 2.0 * self.duration_s

    @staticmethod
    def _half_sine(tau, A, D):
        """x, v, a of a half-sine acceleration A sin(pi tau / D) from tau = 0 (held after)."""
        w = math.pi / D
        inside = (tau >= 0) & (tau < D)
        tc = np.clip(tau, 0.0, D)
        a = np.where(inside, A * np.sin(w * tc), 0.0)
        v = A / w * (1.0 - np.cos(w * tc))
        x = A / w * (tc - np.sin(w * tc) / w) + np.where(tau > D, 2 * A / w * (tau - D), 0.0)
        return np.where(tau > 0, x, 0.0), np.where(tau > 0, v, 0.0), a

    def values(self, t) -> Arrays3:
        """Displacement, velocity and acceleration (m or rad) at times t."""
        t = np.asarray(t, float)
        D = self.duration_s
        R = 20.0 * D if self.recovery_s is None else self.recovery_s
        x1, v1, a1 = self._half_sine(t - self.time_s, self.peak, D)
        x2, v2, a2 = self._half_sine(t - self.time_s - D, -self.peak * D / R, R)
        return x1 + x2, v1 + v2, a1 + a2


# ------------------------------------------------------------------------------ kinematics
@dataclass(frozen=True, eq=False)
class BaseKinematics:
    """The prescribed motion of the base at times ``t`` (all arrays over the leading dim).

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    position_n, velocity_n, accel_n : ndarray, shape (N, 3)
        Displacement of the rotation centre from its rest position, and its derivatives, in
        n, m, m/s, m/s^2.
    angles : ndarray, shape (N, 3)
        ``(a_x, a_y, a_z)``, rad; ``rates``, ``ang_accel`` their derivatives.
    C_nm : ndarray, shape (N, 3, 3)
        Base frame to n, ``Rz(a_z) Ry(a_y) Rx(a_x)``.
    omega_n, alpha_n : ndarray, shape (N, 3)
        Angular rate and acceleration of the base relative to n, in n (rad/s, rad/s^2).
    """

    t: np.ndarray
    position_n: np.ndarray
    velocity_n: np.ndarray
    accel_n: np.ndarray
    angles: np.ndarray
    rates: np.ndarray
    ang_accel: np.ndarray
    C_nm: np.ndarray
    omega_n: np.ndarray
    alpha_n: np.ndarray


def _any(x: Any) -> Any:
    return x


def _tuples(v: Any) -> Any:
    """TOML arrays (lists, nested) as tuples, the terms' hashable field values."""
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


class MovingBase(BaseMotion):
    """A base that moves along a prescribed trajectory (module docstring).

    Parameters
    ----------
    terms : sequence of registered terms (:data:`TERM_TYPES`: Sway, Oscillation, Vibration,
        Shock, ...)
        Summed per axis.
    centre_m : (3,) float
        The rotation centre, m, in the base frame, from the gimbal's base origin (the floor
        under the outer axis; default ``[0, 0, 0]``). A ship's centre of rotation 5 m below
        the gimbal: ``[0, 0, -5]``.
    """

    def __init__(self, terms=(), centre_m=(0.0, 0.0, 0.0)):
        terms = tuple(terms)
        for i, term in enumerate(terms):
            if not isinstance(term, tuple(TERM_TYPES.values())):
                raise ConfigurationError(f"base_motion term {i} is a {type(term).__name__}; "
                                         f"give terms of the registered types: {_term_names()}")
        c = np.asarray(centre_m, dtype=float).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(np.abs(c) > 1e3):
            raise ConfigurationError(f"base_motion.centre_m = {plain(centre_m)}: give 3 finite "
                                     "numbers in metres (|x| <= 1000)")
        self.terms = terms
        self.centre_m = c
        self.still = not terms

    def setpoints(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration of the six base joints at times t, (N, 6).

        Joint order (:data:`rrins_mj.sim.physics.base_drive.BASE_JOINTS`): slides x, y, z (m),
        hinges z, y, x (rad).
        """
        lin, ang = self.axis_values(t)
        order = [2, 1, 0]                       # hinges about z, y, x
        q, v, a = (np.concatenate([lin[k], ang[k][:, order]], axis=1) for k in range(3))
        return q, v, a

    # ------------------------------------------------------------------ description
    def to_dict(self) -> dict:
        """The TOML-schema description (term tables by type; draws are not described)."""
        out: dict = {}
        if np.any(self.centre_m != 0):
            out["centre_m"] = self.centre_m.tolist()
        for name, cls in TERM_TYPES.items():
            rows = []
            for term in self.terms:
                if type(term) is cls:
                    d = {k: v for k, v in dataclasses.asdict(_any(term)).items()
                         if k != "draw" and v is not None}
                    for k, v in list(d.items()):
                        if isinstance(v, tuple):
                            d[k] = [list(x) if isinstance(x, tuple) else x for x in v]
                    rows.append(d)
            if rows:
                out[name] = rows
        return out

    @classmethod
    def from_dict(cls, d: dict) -> MovingBase:
        """Inverse of :meth:`to_dict` (raises ConfigurationError naming a bad field)."""
        if not isinstance(d, dict):
            raise ConfigurationError(f"base_motion must be a table, got {type(d).__name__}")
        unknown = sorted(set(d) - set(TERM_TYPES) - {"centre_m"})
        if unknown:
            raise ConfigurationError(f"base_motion: unknown key(s) {unknown}; allowed: "
                                     f"{sorted(TERM_TYPES)} (arrays of tables) and centre_m")
        terms = []
        for name, tcls in TERM_TYPES.items():
            rows = d.get(name, [])
            if isinstance(rows, dict):
                rows = [rows]
            if not isinstance(rows, list):
                raise ConfigurationError(f"base_motion.{name} must be an array of tables "
                                         f"([[base_motion.{name}]])")
            known = {f.name for f in dataclasses.fields(tcls) if f.name != "draw"}
            for i, row in enumerate(rows):
                if not isinstance(row, dict):
                    raise ConfigurationError(f"base_motion.{name}[{i}] must be a table")
                bad = sorted(set(row) - known)
                if bad:
                    raise ConfigurationError(f"base_motion.{name}[{i}]: unknown key(s) {bad}; "
                                             f"allowed: {sorted(known)}")
                kw = {k: _tuples(v) for k, v in row.items()}   # TOML arrays: tuples
                try:
                    terms.append(tcls(**kw))
                except TypeError as exc:
                    raise ConfigurationError(f"base_motion.{name}[{i}]: {exc}") from None
                except ConfigurationError as exc:
                    raise ConfigurationError(f"base_motion.{name}[{i}]: {exc}") from None
        return cls(terms, d.get("centre_m", (0.0, 0.0, 0.0)))

    def __repr__(self) -> str:
        return f"MovingBase({list(self.terms)!r}, centre_m={self.centre_m.tolist()})"

    # ------------------------------------------------------------------ draws
    @property
    def random(self) -> bool:
        """True when a term is random (has ``realise``, e.g. a vibration): each run draws its
        own."""
        return any(hasattr(t, "realise") for t in self.terms)

    def realise(self, rng: np.random.Generator) -> MovingBase:
        """A copy with every random term drawn from ``rng`` (in term order)."""
        if not self.random:
            return self
        terms = tuple(t.realise(rng) if hasattr(t, "realise") else t for t in self.terms)
        return MovingBase(terms, self.centre_m)

    # ------------------------------------------------------------------ kinematics
    def axis_values(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis sums: linear (x, v, a) and angular (angle, rate, acc), each (N, 3)."""
        t = np.atleast_1d(np.asarray(t, float))
        lin = np.zeros((3, t.size, 3))
        ang = np.zeros((3, t.size, 3))
        for term in self.terms:
            x, v, a = term.values(t)
            target = ang if term.kind == "angular" else lin
            i = _AXIS[term.axis]
            target[0, :, i] += x
            target[1, :, i] += v
            target[2, :, i] += a
        return lin, ang

    def kinematics(self, t) -> BaseKinematics:
        """The motion at times ``t`` (s), analytic (see :class:`BaseKinematics`)."""
        t = np.atleast_1d(np.asarray(t, float))
        lin, ang = self.axis_values(t)
        angle, rate, acc = ang
        C, omega, alpha = angular_kinematics(angle, rate, acc)
        return BaseKinematics(t, lin[0], lin[1], lin[2], angle, rate, acc, C, omega, alpha)


def angular_kinematics(angles, rates, ang_accel=None) -> Arrays3:
    """Attitude, angular rate and acceleration of the base from its three angles.

    Parameters
    ----------
    angles, rates : array_like, shape (N, 3)
        ``(a_x, a_y, a_z)`` (rad) and their rates (rad/s).
    ang_accel : array_like, shape (N, 3), optional
        Their second derivatives (rad/s^2); None: zero.

    Returns
    -------
    C_nm : ndarray, shape (N, 3, 3)
        ``Rz(a_z) Ry(a_y) Rx(a_x)``.
    omega_n, alpha_n : ndarray, shape (N, 3)
        ``omega = e_z a_z' + Rz e_y a_y' + Rz Ry e_x a_x'`` in n, and its derivative
        (``d(u_i)/dt = omega_outer x u_i``).
    """
    angle = np.asarray(angles, float).reshape(-1, 3)
    rate = np.asarray(rates, float).reshape(-1, 3)
    acc = np.zeros_like(rate) if ang_accel is None else np.asarray(ang_accel, float).reshape(-1, 3)
    Rx, Ry, Rz = rot_x(angle[:, 0]), rot_y(angle[:, 1]), rot_z(angle[:, 2])
    RzRy = Rz @ Ry
    C = RzRy @ Rx
    ez = np.broadcast_to([0.0, 0.0, 1.0], angle.shape)
    uy = Rz[:, :, 1]
    ux = RzRy[:, :, 0]
    w_z = ez * rate[:, 2:3]
    w_zy = w_z + uy * rate[:, 1:2]
    omega = w_zy + ux * rate[:, 0:1]
    alpha = (ez * acc[:, 2:3] + uy * acc[:, 1:2] + ux * acc[:, 0:1]
             + np.cross(w_z, uy) * rate[:, 1:2] + np.cross(w_zy, ux) * rate[:, 0:1])
    return C, omega, alpha


def point_readings(kin: BaseKinematics, r_m, C_mb, *, gravity: float,
                   omega_ie_n=None) -> tuple[np.ndarray, np.ndarray]:
    """Ideal gyro and accelerometer triads of points of a body carried rigidly by the base.

    Parameters
    ----------
    kin : BaseKinematics
        The base motion at N times.
    r_m : array_like, shape (P, 3)
        Positions of the points from the rotation centre, in the base frame, m.
    C_mb : array_like, shape (3, 3)
        Body frame to base frame (the gimbal's ``Rz(q0) Rx(q1) Ry(q2)`` when locked).
    gravity : float
        m/s^2 (n z is up).
    omega_ie_n : array_like, shape (3,), optional
        The Earth rate in n, added to the angular rate (rad/s).

    Returns
    -------
    omega_b : ndarray, shape (N, 3)
        Angular rate of the body, in body axes, rad/s (the same at every point).
    f_b : ndarray, shape (N, P, 3)
        Specific force ``a - g`` at each point, in body axes, m/s^2:
        ``a = a_centre + alpha x r + omega x (omega x r)``, ``r = C_nm r_m``.
    """
    r = np.asarray(r_m, float).reshape(-1, 3)
    C_mb = np.asarray(C_mb, float)
    C_nb = kin.C_nm @ C_mb                                     # (N, 3, 3)
    r_n = np.einsum("nij,pj->npi", kin.C_nm, r)                # (N, P, 3)
    w = kin.omega_n[:, None, :]
    a = (kin.accel_n[:, None, :] + np.cross(kin.alpha_n[:, None, :], r_n)
         + np.cross(w, np.cross(w, r_n)))
    a[..., 2] += gravity
    f_b = np.einsum("nji,npj->npi", C_nb, a)
    w_n = kin.omega_n if omega_ie_n is None else kin.omega_n + np.asarray(omega_ie_n, float)
    omega_b = np.einsum("nji,nj->ni", C_nb, w_n)
    return omega_b, f_b
