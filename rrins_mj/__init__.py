"""rrins-mj: a redundant rotating INS on a MuJoCo gimbal.

Simulate a tetrahedral (or other redundant) IMU on a three-axis gimbal, corrupt its sensors
the way real ones are corrupted, estimate the zero biases from a few stops and align.

Conventions (stated once, used everywhere)
------------------------------------------
Units
    SI inside: m/s^2, rad/s, rad, s. Degrees, deg/h and 1e-4 g appear only at the edges
    (CLI, TOML, reports) and carry the unit in the name (``heading_deg``, ``bias_dph``).
Frames
    ``n``: navigation frame East-North-Up (ENU); the MuJoCo world frame *is* the local ENU
    frame (x east, y north, z up). ``b``: IMU body frame, x right, y forward, z up. ``s_i``:
    sensor i's site frame, whose z axis is the sensing axis ``h_i``. Names carry the frame:
    ``f_b`` specific force in b, ``omega_ie_n`` Earth rate in n, ``C_bn`` maps b to n
    (``v_n = C_bn @ v_b``), ``C_nb = C_bn.T``.
Attitude
    ``C_bn = Rz(-heading) Rx(pitch) Ry(roll)`` (docs/method.md §5): heading clockwise from north,
    pitch about body x, roll about body y. The gimbal's joints (outer about world z, middle
    about x, inner about y) are (-heading, pitch, roll). Attitude errors are small-angle
    vectors ``phi = (phi_E, phi_N, phi_U)`` with ``C_est = (I - [phi x]) C_true``.
Sensors
    ``n`` gyros and ``n`` accelerometers share the axes ``H`` (n, 3); a stationary reading
    is ``m = H C_nb v_n + bias + noise``. Sensors are numbered 0..n-1 in code and 1..n in
    reports (as in the paper). Per-sample white noise is the standard deviation at the IMU
    output rate; its density is ``sigma * sqrt(dt)`` (ARW in rad/sqrt(s), VRW in m/s/sqrt(s)).
Quaternions
    MuJoCo's are scalar-first (w, x, y, z); SciPy's ``Rotation`` is scalar-last unless
    ``scalar_first=True``: every crossing says which.
Randomness
    Every draw goes through a seeded ``numpy.random.Generator``; the same seed gives
    bit-identical results.

Importing the package is light: the MuJoCo-dependent parts load on first use, and the
estimators never import MuJoCo.
"""

from __future__ import annotations

import importlib

from . import resources as _resources
from .earth import Earth
from .exceptions import (
    ConfigurationError,
    InconsistentEstimateWarning,
    ModelError,
    RrinsError,
    ScenarioError,
    SettlingError,
    UnobservableScheduleError,
    UnobservableScheduleWarning,
)
from .frames import attitude_error, attitude_to_dcm, dcm_to_attitude
from .geometry import SensorLayout, cone, dodecahedron, get_layout, tetrahedron, triad

__version__ = _resources.package_version()

# eager: the function shares its name with its module, which a lazy import would shadow
from .kinematic_log import kinematic_log  # noqa: E402
from .simulate import simulate  # noqa: E402

# name -> module that defines it; loaded on first attribute access (PEP 562)
_LAZY = {
    "SensorErrors": "sensor_errors",
    "SensorErrorModel": "sensor_errors",
    "SensorFault": "sensor_errors",
    "BaseMotion": "base_motion",
    "MovingBase": "base_motion",
    "Sway": "base_motion",
    "Oscillation": "base_motion",
    "Vibration": "base_motion",
    "Shock": "base_motion",
    "Stop": "scenario",
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "ImuLog": "log",
    "simulate_stop_means": "simulate",
    "StopMeans": "stopmeans",
    "Platform": "gimbal",
    "estimate_biases": "estimation",
    "BiasEstimate": "estimation",
    "bias_crlb": "estimation",
    "pair_observability": "estimation",
    "check_observability": "estimation",
    "align": "estimation",
    "Alignment": "estimation",
    "fine_align": "estimation",
    "predicted_alignment_error": "estimation",
    "detect_faults": "estimation",
    "FaultReport": "estimation",
    "isolate_by_invariants": "estimation",
    "InvariantIsolation": "estimation",
    "exclude_sensor": "estimation",
    "align_log": "estimation",
    "inertial_align": "estimation",
    "kalman_align": "estimation",
    "MovingAlignment": "estimation",
    "read_imu_csv": "imu_io",
    "write_imu_csv": "imu_io",
    "read_imu_hdf5": "imu_io",
    "write_imu_hdf5": "imu_io",
    "read_layout_csv": "imu_io",
    "load_log": "imu_io",
    "parity_residuals": "estimation",
    "StopScheduleEnv": "envs",
    "optimize_schedule": "studies.optimize",
    "SlewTimeModel": "slewtime",
    "run_campaign": "studies.campaign",
    "run_regression": "studies.regress",
}

__all__ = [
    "ConfigurationError", "Earth", "InconsistentEstimateWarning", "ModelError", "RrinsError",
    "ScenarioError",
    "SensorLayout", "SettlingError", "UnobservableScheduleError",
    "UnobservableScheduleWarning", "attitude_error", "attitude_to_dcm", "cone",
    "dcm_to_attitude", "dodecahedron", "get_layout", "kinematic_log", "simulate", "tetrahedron",
    "triad", *_LAZY,
]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rrins_mj' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


# Gymnasium registration on import (idempotent; imports gymnasium, not MuJoCo)
from .envs import register_envs  # noqa: E402

register_envs()
