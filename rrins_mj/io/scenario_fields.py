"""The keys of a scenario TOML file, one row each: the loader's key and range checks and the
documentation's scenario reference both read them from here.

:data:`FIELDS` holds one :class:`Field` per key of every fixed table (the top level,
``[earth]``, ``[errors]``, ``[[errors.faults]]``, ``[platform]``, ``[base_motion]`` and its
term tables, ``[gimbal]``, ``[[stops]]``); a table's allowed keys (:func:`allowed_keys`) are
its rows' keys and the names of its sub-tables, so a key is accepted exactly when it has a
row. The keys of each fault type come from the fault registry
(:data:`rrins_mj.sensors.faults.FAULT_TYPES`, each type's ``toml``): :func:`fault_type_fields`
gives them as rows of the same form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TypedDict

from rrins_mj.core import paper, units
from rrins_mj.core.earth import NORMAL_GRAVITY_HEIGHTS_M
from rrins_mj.core.geometry import LAYOUTS, SITE_RADIUS_M
from rrins_mj.sensors.faults import FAULT_KINDS, FAULT_TYPES, fault_class

__all__ = ["DWELL_MODES", "FIELDS", "INTEGRATOR_NAMES", "MAX_PITCH_DEG", "DwellMode", "Field",
           "Integrator", "Limits", "all_fields", "allowed_keys", "fault_type_fields", "field_of",
           "limits", "ranges", "table_order"]

#: Largest abs(pitch) a stop may command, deg (the gimbal locks at +-90 deg).
MAX_PITCH_DEG = 85.0


class DwellMode(StrEnum):
    """How a scenario's dwell samples are made."""

    CLOSED = "closed"     # closed-form stationary samples
    PHYSICS = "physics"   # MuJoCo stepped through the dwell


#: Every :class:`DwellMode` value, as the scenario file spells it.
DWELL_MODES: tuple[str, ...] = tuple(m.value for m in DwellMode)


class Integrator(StrEnum):
    """The MuJoCo integrators a scenario may ask for (``[platform] integrator``; the physics
    maps them to MuJoCo's in :data:`rrins_mj.sim.physics.model.INTEGRATORS`)."""

    IMPLICITFAST = "implicitfast"
    EULER = "euler"


#: Every :class:`Integrator` value, as the scenario file spells it.
INTEGRATOR_NAMES: tuple[str, ...] = tuple(m.value for m in Integrator)


class Limits(TypedDict):
    """A range as the keywords of :func:`rrins_mj.io.toml_fields.number`."""

    lo: float
    hi: float
    lo_open: bool


@dataclass(frozen=True)
class Field:
    """One key of a scenario TOML table.

    Parameters
    ----------
    table : str
        The TOML table as its header reads: ``""`` (the top level), ``"[earth]"``,
        ``"[[stops]]"``, ``"[[base_motion.sway]]"``, ...
    key : str
        The key, its unit in its name (``dwell_s``, ``gyro_bias_dph``).
    type : str
        What the value is, in words (``"number"``, ``"text"``, ``"(n, 3) numbers"``).
    meaning : str
        One line: what the key sets.
    unit : str
        Unit of the value (empty when it has none).
    default : str
        The value when the key is absent, in words; ``"required"`` when it must be given.
    lo, hi : float or None
        Allowed range, in the key's unit (``lo`` excluded when ``lo_open``); None: no range.
    lo_open : bool
        Whether ``lo`` itself is refused.
    choices : tuple of str
        The allowed values of a text key (empty: any text, or not text).
    note : str
        What the range means, in words (range errors quote it).
    allowed_text : str
        What is allowed, when the range and choices do not say it all.
    """

    table: str
    key: str
    type: str
    meaning: str
    unit: str = ""
    default: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    note: str = ""
    allowed_text: str = ""

    @property
    def path(self) -> str:
        """The table's dotted path: ``""``, ``"earth"``, ``"errors.faults"``, ``"stops"``."""
        return self.table.strip("[]")

    @property
    def allowed(self) -> str:
        """What the key allows, in words (choices, range and ``allowed_text``)."""
        parts = []
        if self.choices:
            parts.append(" | ".join(f'"{c}"' for c in self.choices))
        if self.range_text:
            parts.append(self.range_text)
        if self.allowed_text:
            parts.append(self.allowed_text)
        return "; ".join(parts)

    @property
    def range_text(self) -> str:
        """The range as an interval, ``"(0, 1e6]"`` (``"("``: the end excluded), or ``""``."""
        if self.lo is None or self.hi is None:
            return ""
        return f"{'(' if self.lo_open else '['}{_short(self.lo)}, {_short(self.hi)}]"

    def limits(self) -> Limits:
        """The range as keyword arguments of :func:`rrins_mj.io.toml_fields.number`."""
        return {"lo": -math.inf if self.lo is None else self.lo,
                "hi": math.inf if self.hi is None else self.hi, "lo_open": self.lo_open}


def _short(x: float) -> str:
    """``x`` in few characters: ``1e6``, ``3.6e4``, ``1e-5``, ``0.01``, ``-720``."""
    return f"{x:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


_N = "per sensor"
_N3 = "(n, 3) per axis"
_REQ = "required"
_PRESET = "the preset's"

#: Every key of the fixed tables of a scenario, table by table, in the order of the reference.
FIELDS: tuple[Field, ...] = (
    # ---------------------------------------------------------------- the top level
    Field("", "name", "text", "label for reports and plots", default="the file's name"),
    Field("", "seed", "integer", "seed of every random draw of the run (numpy SeedSequence "
          "entropy)", default="0", allowed_text=">= 0"),
    Field("", "imu_rate_hz", "number", "IMU output rate; its period must be a whole multiple "
          "of [platform] timestep_s", unit="Hz", default="100", lo=0.0, hi=1e5, lo_open=True),
    Field("", "dwell", "text", "dwell samples in closed form, or MuJoCo stepped through each "
          "dwell (always stepped on a moving base)", default='"closed"', choices=DWELL_MODES),
    Field("", "layout", "text", "named sensor layout (the sensing axes)",
          default='"tetrahedron"', choices=tuple(sorted(LAYOUTS))),
    Field("", "axes", "(n, 3) numbers", "explicit sensing axes, one row per sensor, instead "
          "of layout", default="the layout's", allowed_text="not with layout"),
    Field("", "start", "3 numbers", "initial attitude [roll, pitch, heading] (a stop's "
          "ranges)", unit="deg", default="the first stop's"),
    # ---------------------------------------------------------------- [[stops]]
    Field("[[stops]]", "roll_deg", "number", "commanded roll of the IMU", unit="deg",
          default=_REQ, lo=-720.0, hi=720.0),
    Field("[[stops]]", "pitch_deg", "number", "commanded pitch (the gimbal locks at ±90°)",
          unit="deg", default=_REQ, lo=-MAX_PITCH_DEG, hi=MAX_PITCH_DEG),
    Field("[[stops]]", "heading_deg", "number", "commanded heading", unit="deg",
          default=_REQ, lo=-720.0, hi=720.0),
    Field("[[stops]]", "dwell_s", "number", "time collecting data once the gimbal has "
          "settled", unit="s", default="60", lo=0.0, hi=1e6, lo_open=True),
    Field("[[stops]]", "label", "text", "name of the stop in reports", default='""'),
    # ---------------------------------------------------------------- [earth]
    Field("[earth]", "model", "text", "paper: the paper's g and Earth rate; wgs84: normal "
          "gravity and the WGS-84 rate; custom: as given", default='"paper"',
          choices=("paper", "wgs84", "custom")),
    Field("[earth]", "latitude_deg", "number", "site latitude (every model)", unit="deg",
          default=f"{paper.LATITUDE_DEG:g}", lo=-90.0, hi=90.0),
    Field("[earth]", "height_m", "number", "height of the site (wgs84 only)", unit="m",
          default="0", lo=NORMAL_GRAVITY_HEIGHTS_M[0], hi=NORMAL_GRAVITY_HEIGHTS_M[1]),
    Field("[earth]", "gravity_mps2", "number", "gravity at the site (custom only)",
          unit="m/s²", default=f"{paper.GRAVITY_MPS2:g}", lo=0.0, hi=100.0, lo_open=True),
    Field("[earth]", "rate_dph", "number", "Earth rate (custom only)", unit="°/h",
          default=f"{paper.EARTH_RATE_DPH:g}", lo=0.0, hi=1e3, lo_open=True),
    # ---------------------------------------------------------------- [errors]
    Field("[errors]", "preset", "text", "the errors the other keys override: the paper's "
          "biases and white noise (4 sensors), or none", default='"paper"',
          choices=("paper", "ideal")),
    Field("[errors]", "g_unit_mps2", "number", 'what "1 g" is in the µg keys',
          unit="m/s²", default=f"{units.G_UNIT_MPS2:g}", lo=0.0, hi=100.0, lo_open=True),
    Field("[errors]", "accel_bias_ug", _N, "constant accelerometer bias", unit="µg",
          default=_PRESET, lo=-1e6, hi=1e6, note="at most 1 g"),
    Field("[errors]", "gyro_bias_dph", _N, "constant gyro bias", unit="°/h",
          default=_PRESET, lo=-3.6e4, hi=3.6e4, note="at most 10 deg/s"),
    Field("[errors]", "accel_noise_ug", _N, "white noise, per-sample std at imu_rate_hz",
          unit="µg", default=_PRESET, lo=0.0, hi=1e5, note="at most 0.1 g per sample"),
    Field("[errors]", "gyro_noise_dph", _N, "white noise, per-sample std at imu_rate_hz",
          unit="°/h", default=_PRESET, lo=0.0, hi=3.6e5, note="at most 100 deg/s per sample"),
    Field("[errors]", "accel_bias_instability_ug", _N, "Gauss-Markov bias, steady-state std",
          unit="µg", default=_PRESET, lo=0.0, hi=1e6, note="at most 1 g"),
    Field("[errors]", "accel_bias_tau_s", _N, "Gauss-Markov correlation time", unit="s",
          default=_PRESET, lo=1e-6, hi=1e9, note="s"),
    Field("[errors]", "gyro_bias_instability_dph", _N, "Gauss-Markov bias, steady-state std",
          unit="°/h", default=_PRESET, lo=0.0, hi=3.6e4, note="at most 10 deg/s"),
    Field("[errors]", "gyro_bias_tau_s", _N, "Gauss-Markov correlation time", unit="s",
          default=_PRESET, lo=1e-6, hi=1e9, note="s"),
    Field("[errors]", "accel_rrw_ug_per_sqrt_s", _N, "acceleration random walk",
          unit="µg/√s", default=_PRESET, lo=0.0, hi=1e5, note="µg/√s"),
    Field("[errors]", "gyro_rrw_dph_per_sqrt_h", _N, "rate random walk", unit="°/h/√h",
          default=_PRESET, lo=0.0, hi=1e5, note="°/h/√h"),
    Field("[errors]", "accel_scale_ppm", _N, "scale-factor error", unit="ppm",
          default=_PRESET, lo=-1e5, hi=1e5, note="at most 10 %"),
    Field("[errors]", "gyro_scale_ppm", _N, "scale-factor error", unit="ppm",
          default=_PRESET, lo=-1e5, hi=1e5, note="at most 10 %"),
    Field("[errors]", "accel_misalignment_arcsec", _N3, "small rotation of each sensing axis "
          "off its nominal direction", unit="arcsec", default=_PRESET, lo=-3.6e4, hi=3.6e4,
          note="at most 10 deg"),
    Field("[errors]", "gyro_misalignment_arcsec", _N3, "small rotation of each sensing axis "
          "off its nominal direction", unit="arcsec", default=_PRESET, lo=-3.6e4, hi=3.6e4,
          note="at most 10 deg"),
    Field("[errors]", "accel_quantum_mps", _N, "LSB of the velocity increment (0: off)",
          unit="m/s", default=_PRESET, lo=0.0, hi=1.0, note="m/s"),
    Field("[errors]", "gyro_quantum_arcsec", _N, "LSB of the angle increment (0: off)",
          unit="arcsec", default=_PRESET, lo=0.0, hi=3600.0, note="at most 1 deg"),
    Field("[errors]", "accel_quadratic_ug_per_g2", _N, "quadratic error, per g² of the "
          "sensed specific force", unit="µg/g²", default="0", lo=-1e4, hi=1e4, note="µg/g²"),
    Field("[errors]", "gyro_g_sensitivity_dph_per_g", _N3, "gyro g-sensitivity, body-frame "
          "row per sensor", unit="°/h/g", default="0", lo=-3.6e4, hi=3.6e4,
          note="at most 10 deg/s per g"),
    Field("[errors]", "accel_time_offset_ms", "number (the whole IMU)", "lag of the "
          "accelerometer outputs behind the gyros'", unit="ms", default="0", lo=-1e3,
          hi=1e3, note="at most 1 s either way"),
    # ---------------------------------------------------------------- [[errors.faults]]
    Field("[[errors.faults]]", "kind", "text", "which sensor of the pair fails",
          default=_REQ, choices=tuple(FAULT_KINDS)),
    Field("[[errors.faults]]", "sensor", "integer", "the failing sensor, 1-based as in the "
          "reports", default=_REQ, allowed_text="1 .. number of sensors"),
    Field("[[errors.faults]]", "type", "text", "the fault type; its own keys are listed "
          "below", default='"step"', allowed_text="a registered fault type"),
    Field("[[errors.faults]]", "start_s", "number", "onset, since the start of the run "
          "(slews included)", unit="s", default=_REQ, lo=0.0, hi=1e7),
    Field("[[errors.faults]]", "duration_s", "number", "how long the fault lasts", unit="s",
          default="to the end of the run", lo=0.0, hi=1e7, lo_open=True),
    # ---------------------------------------------------------------- [platform]
    Field("[platform]", "timestep_s", "number", "MuJoCo timestep", unit="s", default="0.001",
          lo=1e-5, hi=0.01),
    Field("[platform]", "max_slew_s", "number", "a slew not settled by then raises "
          "SettlingError", unit="s", default="60", lo=0.0, hi=3600.0, lo_open=True),
    Field("[platform]", "integrator", "text", "MuJoCo's integrator (euler: the "
          "accelerometers read the motion during slews too)",
          default="implicitfast; euler on a moving base", choices=INTEGRATOR_NAMES),
    # ---------------------------------------------------------------- [base_motion]
    Field("[base_motion]", "centre_m", "3 numbers", "rotation centre in the base frame, "
          "from the gimbal's base origin", unit="m", default="[0, 0, 0]",
          lo=-1e3, hi=1e3),
    Field("[[base_motion.sway]]", "axis", "text", "base-frame axis the sway turns about "
          "(E, N, U while still)", default=_REQ, choices=("x", "y", "z")),
    Field("[[base_motion.sway]]", "amplitude_deg", "number", "peak angle of "
          "amplitude·sin(2πt/period + phase)", unit="deg", default=_REQ, lo=-30.0, hi=30.0),
    Field("[[base_motion.sway]]", "period_s", "number", "period (at least 10 timesteps)",
          unit="s", default=_REQ, lo=0.0, hi=1e6, lo_open=True),
    Field("[[base_motion.sway]]", "phase_deg", "number", "phase at t = 0", unit="deg",
          default="0", lo=-3600.0, hi=3600.0),
    Field("[[base_motion.linear]]", "axis", "text", "base-frame axis the rotation centre "
          "moves along", default=_REQ, choices=("x", "y", "z")),
    Field("[[base_motion.linear]]", "amplitude_m", "number", "peak displacement (heave, "
          "surge, sway)", unit="m", default=_REQ, lo=-100.0, hi=100.0),
    Field("[[base_motion.linear]]", "period_s", "number", "period (at least 10 timesteps)",
          unit="s", default=_REQ, lo=0.0, hi=1e6, lo_open=True),
    Field("[[base_motion.linear]]", "phase_deg", "number", "phase at t = 0", unit="deg",
          default="0", lo=-3600.0, hi=3600.0),
    Field("[[base_motion.vibration]]", "axis", "text", "base-frame axis of the vibration",
          default=_REQ, choices=("x", "y", "z")),
    Field("[[base_motion.vibration]]", "kind", "text", "acceleration along (m/s²) or about "
          "(rad/s²) the axis", default='"linear"', choices=("linear", "angular")),
    Field("[[base_motion.vibration]]", "rms", "number", "RMS acceleration over the band "
          "(flat PSD)", unit="m/s² or rad/s²", default="rms or psd", lo=0.0, hi=1e4),
    Field("[[base_motion.vibration]]", "band_hz", "2 numbers", "the band [low, high] (also "
          "the range of a psd table)", unit="Hz", default="[5, 50]",
          allowed_text="0 < low < high <= 10000"),
    Field("[[base_motion.vibration]]", "psd", "rows of [f_hz, value]", "acceleration PSD "
          "instead of rms, interpolated log-log", unit="(m/s²)²/Hz or (rad/s²)²/Hz",
          default="rms or psd", allowed_text=">= 2 rows, frequencies increasing, values > 0"),
    Field("[[base_motion.vibration]]", "components", "integer", "number of sinusoids, drawn "
          "per run from its seed", default="64", allowed_text="8 .. 4096"),
    Field("[[base_motion.shock]]", "axis", "text", "base-frame axis of the shock",
          default=_REQ, choices=("x", "y", "z")),
    Field("[[base_motion.shock]]", "kind", "text", "acceleration along (m/s²) or about "
          "(rad/s²) the axis", default='"linear"', choices=("linear", "angular")),
    Field("[[base_motion.shock]]", "peak", "number", "peak of the half-sine acceleration "
          "pulse", unit="m/s² or rad/s²", default="10", lo=-1e5, hi=1e5),
    Field("[[base_motion.shock]]", "duration_s", "number", "length of the pulse", unit="s",
          default="0.011", lo=0.0, hi=1e3, lo_open=True),
    Field("[[base_motion.shock]]", "time_s", "number", "onset, since the start of the run",
          unit="s", default="0", lo=0.0, hi=1e7),
    Field("[[base_motion.shock]]", "recovery_s", "number", "length of the opposite "
          "half-sine that brings the base to rest", unit="s", default="20 × duration_s",
          lo=0.0, hi=1e4, lo_open=True),
    # ---------------------------------------------------------------- [gimbal]
    Field("[gimbal]", "middle_tilt_arcsec", "2 numbers", "tilt of the middle axis about the "
          "outer gimbal's y and z", unit="arcsec", default="[0, 0]", lo=-3600.0, hi=3600.0),
    Field("[gimbal]", "inner_tilt_arcsec", "2 numbers", "tilt of the inner axis about the "
          "middle gimbal's x and z", unit="arcsec", default="[0, 0]", lo=-3600.0, hi=3600.0),
    Field("[gimbal]", "encoder_offset_arcsec", "3 numbers", "constant offset of the outer, "
          "middle, inner encoder readings", unit="arcsec", default="[0, 0, 0]", lo=-3600.0,
          hi=3600.0),
    Field("[gimbal]", "encoder_noise_arcsec", "3 numbers", "white noise of the encoder "
          "readings, std per sample", unit="arcsec", default="[0, 0, 0]", lo=0.0, hi=3600.0),
    Field("[gimbal]", "encoder_quantum_arcsec", "3 numbers", "resolution of the encoder "
          "readings (0: exact)", unit="arcsec", default="[0, 0, 0]", lo=0.0, hi=3600.0),
    Field("[gimbal]", "imbalance_kgm", "3 numbers", "first moment of mass of the IMU that "
          "gravity compensation leaves, body frame", unit="kg m", default="[0, 0, 0]",
          lo=-0.01, hi=0.01),
    Field("[gimbal]", "torque_limit_nm", "3 numbers", "peak torque of the outer, middle, "
          "inner servos", unit="N m", default="[20, 12, 6]", lo=1e-3, hi=1e4),
    Field("[gimbal]", "site_radius_m", "number", "distance of each sensor site from the IMU "
          "centre along its axis", unit="m", default=f"{SITE_RADIUS_M:g}", lo=0.0, hi=0.5),
    Field("[gimbal]", "accel_sites_mm", "(n, 3) numbers", "each accelerometer's position in "
          "the IMU body frame (the size effect)", unit="mm", default="site_radius_m along "
          "each axis", lo=-500.0, hi=500.0),
)


def table_order(fields: tuple[Field, ...] | None = None) -> tuple[str, ...]:
    """The tables of ``fields`` (default :data:`FIELDS`), in the order of their first row."""
    return tuple(dict.fromkeys(f.table for f in (FIELDS if fields is None else fields)))


#: A key and its range: (key, lo, hi, lo_open).
_Range = tuple[str, float, float, bool]


class _Index:
    """The rows of one version of :data:`FIELDS` by (path, key), and each table's keys."""

    def __init__(self, fields: tuple[Field, ...]) -> None:
        self.fields = fields
        self.rows = {(f.path, f.key): f for f in fields}
        self.keys: dict[str, frozenset[str]] = {}
        self.limits: dict[tuple[str, str], Limits] = {}
        self.ranges: dict[tuple[str, tuple[str, ...]], tuple[_Range, ...]] = {}


_index = _Index(FIELDS)


def _current() -> _Index:
    """The index of :data:`FIELDS` as it is now (rebuilt if the module's table was replaced)."""
    global _index
    if _index.fields is not FIELDS:
        _index = _Index(FIELDS)
    return _index


def allowed_keys(path: str) -> frozenset[str]:
    """The keys a table allows: its rows' keys and the names of its sub-tables.

    Parameters
    ----------
    path : str
        The table's dotted path: ``""`` (the top level), ``"earth"``, ``"errors.faults"``.
    """
    index = _current()
    if path not in index.keys:
        keys = {f.key for f in index.fields if f.path == path}
        prefix = f"{path}." if path else ""
        for f in index.fields:
            if f.path.startswith(prefix) and f.path != path:
                keys.add(f.path[len(prefix):].split(".")[0])
        index.keys[path] = frozenset(keys)
    return index.keys[path]


def field_of(path: str, key: str) -> Field:
    """The row of key ``key`` of the table at ``path`` (KeyError if it has none)."""
    try:
        return _current().rows[(path, key)]
    except KeyError:
        raise KeyError(f"{path}.{key}" if path else key) from None


def limits(path: str, key: str) -> Limits:
    """``field_of(path, key).limits()``: the range keywords of :func:`toml_fields.number`."""
    index = _current()
    if (path, key) not in index.limits:
        index.limits[(path, key)] = field_of(path, key).limits()
    return index.limits[(path, key)]


#: The unit of a fault key, from the end of its name (the first match).
_FAULT_UNITS = (("_ug_per_s", "µg/s"), ("_dph_per_s", "°/h/s"), ("_ug", "µg"), ("_dph", "°/h"),
                ("_ppm", "ppm"), ("_s", "s"))


def ranges(path: str, keys: tuple[str, ...]) -> tuple[_Range, ...]:
    """``(key, lo, hi, lo_open)`` of each of ``keys`` of the table at ``path``: the ranges of
    several keys at once, for checks that run often (every :class:`~rrins_mj.io.scenario.Stop`
    made)."""
    index = _current()
    if (path, keys) not in index.ranges:
        index.ranges[(path, keys)] = tuple(
            (k, lim["lo"], lim["hi"], lim["lo_open"]) for k in keys
            for lim in (field_of(path, k).limits(),))
    return index.ranges[(path, keys)]


def fault_type_fields() -> tuple[Field, ...]:
    """The keys of each registered fault type, as ``[[errors.faults]]`` rows.

    Read from the fault registry (:data:`rrins_mj.sensors.faults.FAULT_TYPES`), which the
    loader checks a fault table's type keys against; a row's meaning starts with the fault
    type and the sensor kinds that take the key.
    """
    out = []
    for name in FAULT_TYPES:
        cls = fault_class(name)
        for k in cls.toml:
            kinds = "/".join(str(kind) for kind in k.kinds)
            unit = next((u for sfx, u in _FAULT_UNITS if k.key.endswith(sfx)), "")
            out.append(Field("[[errors.faults]]", k.key, "number",
                             f"{name} ({kinds}): {cls.summary}", unit=unit,
                             default=_REQ if k.required else "none", lo=k.lo, hi=k.hi,
                             lo_open=k.lo_open))
    return tuple(out)


def all_fields() -> tuple[Field, ...]:
    """:data:`FIELDS` and the registered fault types' keys (:func:`fault_type_fields`)."""
    return FIELDS + fault_type_fields()
