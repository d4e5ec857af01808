"""How the platform's servos slew and when a stop counts as settled (no MuJoCo here).

:class:`ServoSettings` groups the trajectory limits and the settling tolerances of
:class:`~rrins_mj.sim.physics.platform.Platform` (``Platform(servo=ServoSettings(...))``); it
imports no MuJoCo, so presets such as the environment's can be built without loading it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError

__all__ = ["MOVING_SETTLE_RATE_TOL", "MOVING_SETTLE_TOL_RAD", "ServoSettings"]

#: Settling tolerances on a moving base, where the base's motion keeps the joint errors and
#: speeds from reaching the still base's: joint error (rad, ~20 arcsec) and joint speed
#: (rad/s). Under the vibrating bench of examples/ the servos alone hold the joints within
#: 2e-5 rad at up to 3e-4 rad/s; the brake then holds the settled angles (the encoders read
#: them).
MOVING_SETTLE_TOL_RAD = 1e-4
#: Joint-rate tolerance of settling on a moving base, rad/s.
MOVING_SETTLE_RATE_TOL = 2e-3


@dataclass(frozen=True)
class ServoSettings:
    """The servos' trajectory limits and the settling criteria of a stop.

    Attributes
    ----------
    settle_tol_rad : float
        Joint error (abs(q - q_target), each joint) below which a stop counts as settled, rad.
    settle_rate_tol : float
        Joint speeds and MuJoCo gyro readings below which a stop counts as settled, rad/s.
    settle_accel_tol : float
        Accelerometer deviation from the closed-form stationary reading (at the simulated
        attitude) below which a stop counts as settled, m/s^2.
    settle_hold_s : float
        The criteria must hold for this long (whole IMU samples), s (>= 0).
    slew_band_rad : float
        "In position" band: the slew time ends when every joint error (relative to the base)
        first falls below it or below the stop's settling tolerance (``settle_tol_rad``, on a
        moving base ``moving_settle_tol_rad``), whichever is wider, so that the slew never
        ends after the stop has settled.
    max_rate_rad_s, max_accel_rad_s2 : float
        Limits of the min-jerk joint trajectory (60 deg/s, 120 deg/s^2 by default).
    stop_lock : bool
        Latch the servo setpoints to the settled position and zero the sub-tolerance residual
        velocity once settling is detected (see :mod:`rrins_mj.sim.physics.platform`).
    moving_settle_tol_rad, moving_settle_rate_tol : float
        Settling tolerances on a moving base, rad and rad/s (joints on target and at rest
        relative to the base).

    Raises
    ------
    ConfigurationError
        If a tolerance or limit is not a positive number (``settle_hold_s``: negative).
    """

    settle_tol_rad: float = 1e-8
    settle_rate_tol: float = 1e-9
    settle_accel_tol: float = 1e-8
    settle_hold_s: float = 0.2
    slew_band_rad: float = 1e-5
    max_rate_rad_s: float = math.radians(60.0)
    max_accel_rad_s2: float = math.radians(120.0)
    stop_lock: bool = True
    moving_settle_tol_rad: float = MOVING_SETTLE_TOL_RAD
    moving_settle_rate_tol: float = MOVING_SETTLE_RATE_TOL

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "stop_lock":
                object.__setattr__(self, f.name, bool(value))
                continue
            if f.name == "settle_hold_s":
                if not (np.isfinite(value) and value >= 0):
                    raise ConfigurationError(f"Platform settle_hold_s={value!r} must be >= 0")
            elif not (np.isfinite(value) and value > 0):
                raise ConfigurationError(f"Platform {f.name}={value!r} must be a positive number")
            object.__setattr__(self, f.name, float(value))
