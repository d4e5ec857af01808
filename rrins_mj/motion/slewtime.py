"""A fast model of how long the MuJoCo gimbal takes to move between two stops.

The schedule optimiser and the Gymnasium environment's ``slew_mode="model"`` need the time of a
slew (motion plus settling) thousands of times per second, far faster than stepping MuJoCo.
:class:`SlewTimeModel` predicts it in closed form from the joint-angle change, with
coefficients fitted to slews measured on :class:`~rrins_mj.sim.physics.platform.Platform`
(``scripts/fit_slewtime.py`` writes them to ``rrins_mj/data/slewtime.json``).

Model (per joint ``i`` = outer, middle, inner; ``d_i = |dq_i|`` in rad, the continuous outer
and inner joints taken the short way round, as the Platform does)::

    profile "minjerk" (the Platform's commanded profile, rate and acceleration limited):
    t_i    = max(d_i / rate_i, sqrt(d_i / accel_i))
    profile "trapezoid" (bang-coast-bang):
    t_i    = d_i/rate_i + rate_i/accel_i   if d_i >= rate_i^2/accel_i   else 2 sqrt(d_i/accel_i)

    t_move = max_i t_i + coupling * (sum_i t_i - max_i t_i)
    t      = t_move + settle_s * min(1, max_i d_i / settle_ramp_rad)

``rate_i`` (rad/s) and ``accel_i`` (rad/s^2) are effective per-joint constants (for the
min-jerk profile ``rate = max_rate / 1.875`` and ``accel = max_accel / 5.77`` plus servo lag),
``settle_s`` the settling time that follows any real motion (the Platform's tight settling
detection makes it ~4 s), ramped to zero below ``settle_ramp_rad`` so that no motion costs
nothing (the Platform itself spends its ``settle_hold_s``, 0.2 s, confirming a null slew);
``coupling`` in [0, 1] is what the other joints add to the slowest one (0 for synchronised
joints, as the Platform's single time-scaled profile). The model is monotone in every ``d_i``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import gimbal_angles

__all__ = [
    "JOINTS", "WRAP", "PROFILES", "joint_delta", "trapezoid_time", "SlewTimeModel",
]

#: The gimbal joints, outer to inner.
JOINTS = ("outer", "middle", "inner")
#: Which joints wrap (continuous rotation, slip rings): outer (heading) and inner (roll) take
#: the short way; the middle (pitch) joint is limited to +-85 deg.
WRAP = (True, False, True)
#: The slew profiles the model times: minimum jerk and trapezoidal.
PROFILES = ("minjerk", "trapezoid")
_DATA_FILE = "slewtime.json"


def _vec3(value, name):
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"SlewTimeModel.{name}={value!r}: give 3 positive finite "
                                 f"numbers (outer, middle, inner)")
    return tuple(float(x) for x in arr)


def joint_delta(q_from, q_to, wrap=WRAP) -> np.ndarray:
    """Joint-angle change, the wrapping joints taken the short way.

    Parameters
    ----------
    q_from, q_to : array_like, shape (..., 3)
        Joint angles (outer, middle, inner), rad.
    wrap : sequence of 3 bool
        Joints that rotate continuously.

    Returns
    -------
    dq : ndarray, shape (..., 3)
        ``q_to - q_from``, rad, wrapped to (-pi, pi] on the wrapping joints.
    """
    dq = np.asarray(q_to, dtype=float) - np.asarray(q_from, dtype=float)
    wrapped = np.mod(dq + np.pi, 2.0 * np.pi) - np.pi
    return np.where(np.asarray(wrap, dtype=bool), wrapped, dq)


def trapezoid_time(distance, rate, accel) -> np.ndarray:
    """Time of a rest-to-rest trapezoidal (or triangular) profile.

    Parameters
    ----------
    distance : ndarray, shape (...)
        Angle to travel, rad (>= 0).
    rate, accel : float or ndarray broadcastable to ``distance``
        Maximum rate, rad/s, and acceleration, rad/s^2.

    Returns
    -------
    t : ndarray, shape (...)
        s.
    """
    d = np.abs(np.asarray(distance, dtype=float))
    rate = np.asarray(rate, dtype=float)
    accel = np.asarray(accel, dtype=float)
    d_switch = rate * rate / accel
    return np.where(d >= d_switch, d / rate + rate / accel, 2.0 * np.sqrt(d / accel))


@dataclass(frozen=True)
class SlewTimeModel:
    """Slew time (motion + settling) of the gimbal as a function of the joint-angle change.

    Parameters
    ----------
    rate : tuple of 3 float
        Effective maximum joint rate (outer, middle, inner), rad/s.
    accel : tuple of 3 float
        Effective maximum joint acceleration, rad/s^2.
    settle_s : float
        Settling time after a real motion, s (>= 0).
    settle_ramp_rad : float
        Motions smaller than this (largest joint change, rad) get a proportionally smaller
        settling time, so that no motion costs nothing (> 0).
    coupling : float
        Weight of the non-slowest axes' times, in [0, 1] (0: synchronised axes).
    profile : {"minjerk", "trapezoid"}
        Per-joint time law (module docstring).
    meta : dict or None
        Provenance (fit residuals, sample count, "provisional" flag); not used to predict.
    """

    rate: tuple = (1.0, 1.0, 1.0)
    accel: tuple = (2.0, 2.0, 2.0)
    settle_s: float = 0.5
    settle_ramp_rad: float = 1e-3
    coupling: float = 0.0
    profile: str = "minjerk"
    meta: dict | None = None

    def __post_init__(self):
        object.__setattr__(self, "rate", _vec3(self.rate, "rate"))
        object.__setattr__(self, "accel", _vec3(self.accel, "accel"))
        for name, lo in (("settle_s", 0.0), ("settle_ramp_rad", 1e-12)):
            v = getattr(self, name)
            if isinstance(v, bool) or not np.isfinite(v) or v < lo:
                raise ConfigurationError(f"SlewTimeModel.{name}={v!r} must be a finite number "
                                         f">= {lo:g}")
            object.__setattr__(self, name, float(v))
        if not (0.0 <= float(self.coupling) <= 1.0):
            raise ConfigurationError(f"SlewTimeModel.coupling={self.coupling!r} must be in "
                                     "[0, 1]")
        object.__setattr__(self, "coupling", float(self.coupling))
        if self.profile not in PROFILES:
            raise ConfigurationError(f"SlewTimeModel.profile={self.profile!r} is not one of "
                                     f"{PROFILES}")

    # ------------------------------------------------------------------ predict
    def predict_delta(self, dq) -> np.ndarray:
        """Slew time for joint changes ``dq`` (already wrapped), shape (..., 3) rad -> (...) s."""
        d = np.abs(np.asarray(dq, dtype=float))
        ramp = np.minimum(1.0, d.max(axis=-1) / self.settle_ramp_rad)
        return self.motion_delta(dq) + self.settle_s * ramp

    def motion_delta(self, dq) -> np.ndarray:
        """The motion part of :meth:`predict_delta` (no settling), (..., 3) rad -> (...) s."""
        d = np.abs(np.asarray(dq, dtype=float))
        rate, accel = np.asarray(self.rate), np.asarray(self.accel)
        if self.profile == "minjerk":
            t_axis = np.maximum(d / rate, np.sqrt(d / accel))
        else:
            t_axis = trapezoid_time(d, rate, accel)
        t_max = t_axis.max(axis=-1)
        return t_max + self.coupling * (t_axis.sum(axis=-1) - t_max)

    def predict(self, q_from, q_to) -> np.ndarray:
        """Predicted slew time between joint configurations.

        Parameters
        ----------
        q_from, q_to : array_like, shape (..., 3)
            Joint angles (outer, middle, inner), rad; broadcast against each other. The outer
            joint takes the short way round (as :func:`rrins_mj.core.frames.gimbal_angles`).

        Returns
        -------
        t : ndarray, shape (...)
            Slew plus settling time, s; 0 for no motion.
        """
        return self.predict_delta(joint_delta(q_from, q_to))

    def scalar_predictor(self) -> Callable[..., float] | None:
        """:meth:`predict` for one pair of Python-float joint triples, written with :mod:`math`.

        For callers that predict one slew at a time (the environment's model-mode step), where
        NumPy's per-call overhead dominates. Returns ``predict(q_from, q_to) -> float`` (rad in,
        s out; same formula as :meth:`predict`), or None for a subclass, whose ``predict`` may
        differ.
        """
        if type(self) is not SlewTimeModel:
            return None
        rate, accel = self.rate, self.accel
        settle, ramp, coupling = self.settle_s, self.settle_ramp_rad, self.coupling
        minjerk = self.profile == "minjerk"
        pi, two_pi, sqrt = math.pi, 2.0 * math.pi, math.sqrt

        def predict(q_from, q_to):
            ts = []
            dmax = 0.0
            for i in range(3):
                d = q_to[i] - q_from[i]
                if WRAP[i]:
                    d = (d + pi) % two_pi - pi
                d = abs(d)
                dmax = max(dmax, d)
                r, a = rate[i], accel[i]
                if minjerk:
                    t = max(d / r, sqrt(d / a))
                elif d >= r * r / a:
                    t = d / r + r / a
                else:
                    t = 2.0 * sqrt(d / a)
                ts.append(t)
            t_max = max(ts)
            return t_max + coupling * (sum(ts) - t_max) + settle * min(1.0, dmax / ramp)

        return predict

    def predict_attitudes(self, att_from, att_to) -> np.ndarray:
        """Predicted slew time between attitudes.

        Parameters
        ----------
        att_from, att_to : array_like, shape (..., 3)
            (roll, pitch, heading), rad (docs/method.md §5); joints = (-heading, pitch, roll).

        Returns
        -------
        t : ndarray, shape (...)
            s.
        """
        a = np.asarray(att_from, dtype=float)
        b = np.asarray(att_to, dtype=float)
        qa = gimbal_angles(a[..., 0], a[..., 1], a[..., 2])
        qb = gimbal_angles(b[..., 0], b[..., 1], b[..., 2])
        return self.predict(qa, qb)

    def schedule_times(self, attitudes, start=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Slew times of a schedule visited in order from ``start``.

        Parameters
        ----------
        attitudes : array_like, shape (..., K, 3)
            Stops (roll, pitch, heading), rad.
        start : array_like, shape (..., 3)
            Initial attitude, rad.

        Returns
        -------
        t : ndarray, shape (..., K)
            Time of the slew into each stop, s.
        """
        att = np.asarray(attitudes, dtype=float)
        st = np.broadcast_to(np.asarray(start, dtype=float), att.shape[:-2] + (3,))
        prev = np.concatenate([st[..., None, :], att[..., :-1, :]], axis=-2)
        return self.predict_attitudes(prev, att)

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict:
        """Plain-number description (SI) for JSON."""
        d = asdict(self)
        d["rate"] = list(self.rate)
        d["accel"] = list(self.accel)
        d["joints"] = list(JOINTS)
        d["units"] = {"rate": "rad/s", "accel": "rad/s^2", "settle_s": "s",
                      "settle_ramp_rad": "rad"}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> SlewTimeModel:
        """Inverse of :meth:`to_dict` (unknown keys are ignored)."""
        keys = ("rate", "accel", "settle_s", "settle_ramp_rad", "coupling", "profile", "meta")
        return cls(**{k: d[k] for k in keys if k in d})

    def to_json(self) -> str:
        """The coefficients as JSON text (what :meth:`load` reads; write it with
        :func:`rrins_mj.io.files.write_text_atomic`)."""
        return json.dumps(self.to_dict(), indent=2) + "\n"

    @classmethod
    def load(cls, path) -> SlewTimeModel:
        """Read coefficients written from :meth:`to_json`."""
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigurationError(f"cannot read slew-time coefficients from {path}: {exc}; "
                                     "regenerate them with scripts/fit_slewtime.py") from None

    @classmethod
    def default(cls) -> SlewTimeModel:
        """The coefficients shipped in ``rrins_mj/data/slewtime.json`` (fitted on the Platform)."""
        return _default_model()

    @property
    def provisional(self) -> bool:
        """True when the coefficients were not fitted to MuJoCo measurements."""
        return bool((self.meta or {}).get("provisional", False))

    # ------------------------------------------------------------------ fit
    @staticmethod
    def measure(platform, n_samples: int = 60, *, rng: np.random.Generator,
                max_pitch_deg: float = 85.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measure random slews on a Platform.

        Parameters
        ----------
        platform : rrins_mj.sim.physics.platform.Platform
            Used from its current state; left at the last stop.
        n_samples : int
            Number of slews.
        rng : numpy.random.Generator
            Draws the targets: a mix of uniform attitudes and single- and two-joint moves of
            random size (so that every joint's profile is exercised on its own).
        max_pitch_deg : float
            Largest abs(pitch) drawn, deg.

        Returns
        -------
        q_from, q_to : ndarray, shape (n_samples, 3)
            Encoder joint angles before and after each slew, rad.
        t : ndarray, shape (n_samples,)
            Measured ``slew_time_s + settle_time_s``, s.
        """
        pmax = math.radians(max_pitch_deg)
        q_from, q_to, t = [], [], []
        enc = np.asarray(platform.encoder(), dtype=float)
        cur = np.array([enc[2], enc[1], -enc[0]])  # (roll, pitch, heading)
        for k in range(int(n_samples)):
            kind = k % 4
            tgt = cur.copy()
            if kind == 0:  # anywhere
                tgt = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-pmax, pmax),
                                rng.uniform(0, 2 * np.pi)])
            else:  # one joint (kinds 1..3 = outer/heading, middle/pitch, inner/roll)
                size = math.exp(rng.uniform(math.log(0.02), math.log(np.pi)))
                size *= rng.choice([-1.0, 1.0])
                j = kind - 1
                if j == 0:
                    tgt[2] = np.mod(cur[2] + size, 2 * np.pi)
                elif j == 1:
                    tgt[1] = np.clip(cur[1] + size, -pmax, pmax)
                    if abs(tgt[1] - cur[1]) < 0.01:
                        tgt[1] = cur[1] - size / 2
                        tgt[1] = np.clip(tgt[1], -pmax, pmax)
                else:
                    tgt[0] = np.mod(cur[0] + size + np.pi, 2 * np.pi) - np.pi
            q0 = np.asarray(platform.encoder(), dtype=float).copy()
            seg = platform.slew_to(*np.degrees(tgt))
            q1 = np.asarray(platform.encoder(), dtype=float).copy()
            q_from.append(q0)
            q_to.append(q1)
            t.append(float(seg.slew_time_s) + float(seg.settle_time_s))
            cur = tgt
        return np.array(q_from), np.array(q_to), np.array(t)

    @classmethod
    def fit_measurements(cls, q_from, q_to, t, *, meta: dict | None = None,
                         profile: str = "minjerk") -> SlewTimeModel:
        """Least-squares fit of the coefficients to measured slews.

        Parameters
        ----------
        q_from, q_to : ndarray, shape (N, 3)
            Joint angles, rad.
        t : ndarray, shape (N,)
            Measured slew + settle times, s.
        meta : dict, optional
            Extra provenance stored with the model.
        profile : {"minjerk", "trapezoid"}
            Per-joint time law to fit.

        Returns
        -------
        SlewTimeModel
            With ``meta`` holding the fit's RMS and max relative residuals.
        """
        from scipy.optimize import least_squares

        dq = joint_delta(q_from, q_to)
        t = np.asarray(t, dtype=float)
        moving = np.abs(dq).max(axis=-1) > 1e-3
        ramp = 1e-3

        def unpack(p):
            e = np.exp(p)
            return cls(rate=e[0:3], accel=e[3:6], settle_s=e[6], settle_ramp_rad=ramp,
                       coupling=1.0 / (1.0 + math.exp(-p[7])), profile=profile)

        def resid(p):
            m = unpack(p)
            # relative residuals (slews span 0.1 s .. 10 s), floored at 0.2 s
            return (m.predict_delta(dq[moving]) - t[moving]) / np.maximum(t[moving], 0.2)

        # the max over joints makes the cost piecewise smooth: a few starts, keep the best
        best = None
        t_min = float(t[moving].min())
        for scale in (0.25, 1.0, 4.0):
            for frac in (0.1, 0.5, 0.9):
                p0 = np.append(np.log([0.6 * scale] * 3 + [0.4 * scale] * 3
                                      + [frac * t_min]), -3.0)
                sol = least_squares(resid, p0, method="trf", diff_step=1e-3)
                if best is None or sol.cost < best.cost:
                    best = sol
        assert best is not None
        model = unpack(best.x)
        rel = model.predict_delta(dq[moving]) / t[moving] - 1.0
        info = {"provisional": False, "n_samples": int(moving.sum()),
                "rel_rms": float(np.sqrt(np.mean(rel**2))), "rel_max": float(np.abs(rel).max()),
                "abs_rms_s": float(np.sqrt(np.mean((model.predict_delta(dq[moving])
                                                    - t[moving]) ** 2))),
                "t_range_s": [float(t[moving].min()), float(t[moving].max())]}
        info.update(meta or {})
        return _replace_meta(model, info)

    @classmethod
    def fit(cls, platform, n_samples: int = 60, *, rng: np.random.Generator,
            meta: dict | None = None) -> SlewTimeModel:
        """Measure ``n_samples`` slews on ``platform`` and fit the model to them.

        Parameters
        ----------
        platform : rrins_mj.sim.physics.platform.Platform
        n_samples : int
        rng : numpy.random.Generator
        meta : dict, optional

        Returns
        -------
        SlewTimeModel
        """
        q0, q1, t = cls.measure(platform, n_samples, rng=rng)
        return cls.fit_measurements(q0, q1, t, meta=meta)


def _replace_meta(model: SlewTimeModel, meta: dict) -> SlewTimeModel:
    d = asdict(model)
    d["meta"] = meta
    return SlewTimeModel(**d)


_CACHE: dict = {}


def _default_model() -> SlewTimeModel:
    if "default" not in _CACHE:
        ref = resources.files("rrins_mj").joinpath("data", _DATA_FILE)
        try:
            d = json.loads(ref.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigurationError(f"the packaged slew-time coefficients {_DATA_FILE} are "
                                     f"missing or invalid ({exc}); run scripts/fit_slewtime.py"
                                     ) from None
        _CACHE["default"] = SlewTimeModel.from_dict(d)
    return _CACHE["default"]
