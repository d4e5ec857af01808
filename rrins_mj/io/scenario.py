"""Scenarios: the Earth, the sensor errors, the stop schedule and the seed, from Python or TOML.

TOML schema (units at the edge, in the key names; every field optional except ``stops``; every
key, its type, unit, default and range: :data:`rrins_mj.io.scenario_fields.FIELDS`, which the
checks below read)::

    name = "paper-group-3"          # label for reports
    seed = 0                        # campaign / run seed (numpy SeedSequence entropy)
    imu_rate_hz = 100.0             # IMU output rate, Hz
    dwell = "closed"                # "closed" (closed-form stationary samples) | "physics"
    layout = "tetrahedron"          # "tetrahedron" | "cone" | "dodecahedron"
    # axes = [[0,0,-1], ...]        # or explicit (n, 3) sensing axes instead of layout
    start = [0.0, 0.0, 0.0]         # initial attitude [roll, pitch, heading], deg (default: stop 1)

    [earth]
    model = "paper"                 # "paper" | "wgs84" | "custom"
    latitude_deg = 40.0             # wgs84 / custom (paper: 40)
    height_m = 0.0                  # wgs84
    gravity_mps2 = 9.8              # custom
    rate_dph = 15.041               # custom, deg/h

    [errors]
    preset = "paper"                # "paper" | "ideal": the base the fields below override
    g_unit_mps2 = 9.8               # "1 g" of the ug fields (default 9.80665, standard gravity)
    accel_bias_ug = [100, 200, 300, 400]     # constant bias, micro-g
    gyro_bias_dph = [0.01, 0.02, 0.03, 0.04] # constant bias, deg/h
    accel_noise_ug = 5.0            # white noise, per-sample std at imu_rate_hz, micro-g
    gyro_noise_dph = 0.005          # white noise, per-sample std, deg/h
    accel_bias_instability_ug = 0.0 # Gauss-Markov steady-state std, micro-g
    accel_bias_tau_s = 100.0        # Gauss-Markov correlation time, s
    gyro_bias_instability_dph = 0.0
    gyro_bias_tau_s = 100.0
    accel_rrw_ug_per_sqrt_s = 0.0   # acceleration random walk, micro-g / sqrt(s)
    gyro_rrw_dph_per_sqrt_h = 0.0   # rate random walk, deg/h / sqrt(h)
    accel_scale_ppm = 0.0           # scale-factor error, ppm
    gyro_scale_ppm = 0.0
    accel_misalignment_arcsec = [[0,0,0], ...]   # (n, 3) small rotation of each axis, arcsec
    gyro_misalignment_arcsec = [[0,0,0], ...]
    accel_quantum_mps = 0.0         # LSB of the velocity increment, m/s (0 = off)
    gyro_quantum_arcsec = 0.0       # LSB of the angle increment, arcsec (0 = off)
    accel_quadratic_ug_per_g2 = 0.0 # quadratic (g-squared) error, micro-g per g^2
    gyro_g_sensitivity_dph_per_g = [[0,0,0], ...]  # (n, 3) body-frame g-sensitivity, deg/h/g
    accel_time_offset_ms = 0.0      # lag of the accelerometer outputs behind the gyros', ms

    [[errors.faults]]               # optional, one table per sensor fault (default: none)
    kind = "gyro"                   # "accel" | "gyro"
    sensor = 3                      # 1-based, as in the reports (code: SensorFault.sensor 0-based)
    type = "step"                   # "step" | "ramp" | "intermittent" | "scale" | "noise"
                                    # | "stuck" | "hardover" | "dropout" (default "step"), or
                                    # a registered type (rrins_mj.sensors.faults: its keys)
    start_s = 150.0                 # onset, s since the start of the run (slews included)
    duration_s = 30.0               # optional: how long it lasts, s (default: to the end)
    size_dph = 0.05                 # gyro step, deg/h    (accel step: size_ug, micro-g)
    # rate_dph_per_s = 1e-3         # gyro ramp, deg/h/s  (accel ramp: rate_ug_per_s, ug/s)
    #                               # a stuck sensor takes no size: it holds its last reading,
    # value_dph = 0.5               # or this value (gyro, deg/h; accel: value_ug, micro-g)
    # size_ppm = 500.0              # scale: the scale-factor jump, ppm (both kinds)
    # factor = 10.0                 # noise: the white-noise std multiplier (>= 1)
    #                               # dropout: no size; the samples are NaN
    # full_scale_dph = 1800.0       # hardover: the saturated output (accel: full_scale_ug)
    # size_dph = 0.05               # intermittent: the step's size (accel: size_ug), with
    # period_s = 2.0                #   its on/off period, s, and
    # duty = 0.5                    #   the on fraction of each period, (0, 1]

    [platform]
    timestep_s = 0.001              # MuJoCo timestep, s (the IMU period must be a multiple)
    max_slew_s = 60.0               # give up (SettlingError) if a slew has not settled by then
    integrator = "implicitfast"     # or "euler": the accelerometers read the motion during
                                    # slews too (default "euler" on a moving base)

    [[stops]]                       # one table per stop, in order
    roll_deg = 0.0
    pitch_deg = 0.0
    heading_deg = 0.0
    dwell_s = 60.0
    label = "position 1"            # optional

Scalars given for per-sensor fields apply to every sensor.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rrins_mj.core import paper, units
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, ScenarioError
from rrins_mj.core.frames import attitude_to_dcm
from rrins_mj.core.geometry import LAYOUTS, SensorLayout, get_layout, tetrahedron
from rrins_mj.core.textfmt import plain
from rrins_mj.io import toml_writer
from rrins_mj.io.files import write_text_atomic
from rrins_mj.io.scenario_errors import errors_from_toml, errors_to_toml
from rrins_mj.io.scenario_fields import (
    DWELL_MODES,
    INTEGRATOR_NAMES,
    DwellMode,
    allowed_keys,
    limits,
    ranges,
)
from rrins_mj.io.scenario_fields import MAX_PITCH_DEG as MAX_PITCH_DEG
from rrins_mj.io.scenario_fields import Integrator as Integrator
from rrins_mj.io.toml_fields import check_keys, number
from rrins_mj.io.toml_writer import edge_float
from rrins_mj.motion.base_motion import TERM_TYPES, BaseMotion, MovingBase, check_resolved
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.gimbal_config import GimbalConfig

__all__ = ["Stop", "Scenario", "canonical_dict", "scenario_from_dict", "as_scenario",
           "load_scenario"]

#: The numbers of a stop, checked against their ranges in the field table.
_STOP_NUMBERS = ("roll_deg", "pitch_deg", "heading_deg", "dwell_s")


@dataclass(frozen=True)
class Stop:
    """One stop of the gimbal.

    Parameters
    ----------
    roll_deg, pitch_deg, heading_deg : float
        Commanded IMU attitude, deg (docs/method.md §5 convention); abs(pitch) <= 85 deg.
    dwell_s : float
        Time spent collecting data once the gimbal has settled, s (> 0).
    label : str
        Optional name for reports.
    """
    roll_deg: float
    pitch_deg: float
    heading_deg: float
    dwell_s: float = 60.0
    label: str = ""

    def __post_init__(self):
        for f, lo, hi, lo_open in ranges("stops", _STOP_NUMBERS):
            object.__setattr__(self, f, number(getattr(self, f), f"Stop.{f}", lo=lo, hi=hi,
                                               lo_open=lo_open))

    @property
    def attitude_deg(self) -> tuple[float, float, float]:
        """(roll, pitch, heading), deg."""
        return (self.roll_deg, self.pitch_deg, self.heading_deg)

    @property
    def attitude(self) -> tuple[float, float, float]:
        """(roll, pitch, heading), rad."""
        return (math.radians(self.roll_deg), math.radians(self.pitch_deg),
                math.radians(self.heading_deg))

    @property
    def dcm(self) -> np.ndarray:
        """Commanded C_bn, shape (3, 3)."""
        return attitude_to_dcm(*self.attitude)

    def to_dict(self) -> dict[str, Any]:
        """The ``[[stops]]`` table (deg, s)."""
        d: dict[str, Any] = {"roll_deg": self.roll_deg, "pitch_deg": self.pitch_deg,
             "heading_deg": self.heading_deg, "dwell_s": self.dwell_s}
        if self.label:
            d["label"] = self.label
        return d


def _default_errors() -> SensorErrors:
    return SensorErrors.paper()


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one simulation run needs.

    Parameters
    ----------
    earth : Earth
        Site model (gravity, Earth rate, latitude); feeds MuJoCo's gravity and the gyros.
    errors : SensorErrors
        Sensor error parameters (SI).
    stops : sequence of Stop
        The schedule, at least one stop.
    imu_rate_hz : float
        IMU output rate, Hz (default 100 Hz: the paper does not state one).
    seed : int
        Seed of every random draw of the run.
    layout : SensorLayout
        Sensor axes (default tetrahedron).
    dwell_mode : {"closed", "physics"}
        Closed-form stationary dwell samples, or MuJoCo stepped through the dwell.
    start : tuple of 3 float or None
        Initial attitude [roll, pitch, heading], deg; None = the first stop's.
    timestep_s : float
        MuJoCo timestep, s.
    max_slew_s : float
        Time after which a slew that has not settled raises SettlingError, s.
    integrator : {"implicitfast", "euler"} or None
        MuJoCo's integrator (:data:`rrins_mj.sim.physics.model.INTEGRATORS`); None:
        ``implicitfast`` on
        a still base, ``euler`` on a moving one.
    name : str
        Label.
    base_motion : BaseMotion or None
        What the gimbal's base does (:mod:`rrins_mj.motion.base_motion`); None: it stands still.
        The platform of the run gets it (:func:`rrins_mj.sim.simulate.make_platform`).
    gimbal : GimbalConfig or None
        The gimbal's imperfections (:mod:`rrins_mj.sensors.gimbal_config`); None: the nominal one.
    """
    earth: Earth = field(default_factory=Earth.paper)
    errors: SensorErrors = field(default_factory=_default_errors)
    stops: tuple = ()
    imu_rate_hz: float = 100.0
    seed: int = 0
    layout: SensorLayout = field(default_factory=tetrahedron)
    dwell_mode: DwellMode | str = DwellMode.CLOSED
    start: tuple | None = None
    timestep_s: float = 0.001
    max_slew_s: float = 60.0
    name: str = "scenario"
    integrator: str | None = None
    base_motion: BaseMotion | None = None
    gimbal: GimbalConfig | None = None

    def __post_init__(self):
        stops = tuple(self.stops)
        if not stops:
            raise ScenarioError("stops", "the schedule needs at least one stop")
        for i, s in enumerate(stops):
            if not isinstance(s, Stop):
                raise ScenarioError(f"stops[{i}]", f"must be a Stop, got {type(s).__name__}")
        object.__setattr__(self, "stops", stops)
        if not isinstance(self.earth, Earth):
            raise ScenarioError("earth", "must be an rrins_mj.Earth")
        rate = number(self.imu_rate_hz, "imu_rate_hz", **limits("", "imu_rate_hz"))
        object.__setattr__(self, "imu_rate_hz", rate)
        ts = number(self.timestep_s, "timestep_s", **limits("platform", "timestep_s"))
        ratio = 1.0 / (rate * ts)
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ScenarioError("imu_rate_hz", f"the IMU period 1/{rate:g} s must be a whole "
                                f"multiple of the MuJoCo timestep {ts:g} s")
        object.__setattr__(self, "timestep_s", ts)
        if self.integrator is not None and self.integrator not in INTEGRATOR_NAMES:
            raise ScenarioError("platform.integrator", f"{self.integrator!r} is not one of "
                                f"{list(INTEGRATOR_NAMES)}")
        object.__setattr__(self, "max_slew_s", number(self.max_slew_s, "max_slew_s",
                                                      **limits("platform", "max_slew_s")))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ScenarioError("seed", f"must be a non-negative integer, got {plain(self.seed)}")
        if self.dwell_mode not in DWELL_MODES:
            raise ScenarioError("dwell", f"{self.dwell_mode!r} is not one of {DWELL_MODES}")
        object.__setattr__(self, "dwell_mode", DwellMode(self.dwell_mode))
        layout = get_layout(self.layout)
        object.__setattr__(self, "layout", layout)
        if not isinstance(self.errors, SensorErrors):
            raise ScenarioError("errors", f"must be an rrins_mj.SensorErrors (e.g. "
                                f"SensorErrors.paper(), SensorErrors.ideal({layout.n})), got "
                                f"{type(self.errors).__name__} {self.errors!r}")
        n_err = self.errors.n_sensors
        if n_err != layout.n:
            raise ScenarioError("errors", f"has {n_err} sensors but the layout has {layout.n}; "
                                "give per-sensor arrays of the layout's length")
        if self.base_motion is not None and not isinstance(self.base_motion, BaseMotion):
            raise ScenarioError("base_motion", f"must be an rrins_mj.BaseMotion or None, got "
                                f"{type(self.base_motion).__name__}")
        if self.base_motion is not None:
            try:
                check_resolved(self.base_motion, ts)
            except ConfigurationError as exc:
                raise ScenarioError("base_motion", str(exc).removeprefix("base_motion ")) \
                    from None
        if self.gimbal is not None and not isinstance(self.gimbal, GimbalConfig):
            raise ScenarioError("gimbal", f"must be an rrins_mj.GimbalConfig or None, got "
                                f"{type(self.gimbal).__name__}")
        if self.gimbal is not None:
            try:
                self.gimbal.sites_m(layout)
            except ConfigurationError as exc:
                raise ScenarioError("gimbal.accel_sites_mm",
                                    str(exc).removeprefix("gimbal.accel_sites_mm ")) from None
        if self.start is not None:
            if len(self.start) != 3:
                raise ScenarioError("start", "must be [roll_deg, pitch_deg, heading_deg]")
            Stop(*self.start, dwell_s=1.0)  # validates the ranges
            object.__setattr__(self, "start", tuple(float(x) for x in self.start))

    # ------------------------------------------------------------------ presets
    @classmethod
    def paper(cls, group: int = 3, *, dwell_s: float = 60.0, **kw) -> Scenario:
        """The paper's simulation (docs/method.md §4) for Tab. 2 group 1, 2 or 3."""
        if group not in paper.TAB2_GROUPS_DEG:
            raise ScenarioError("group", f"{group!r} is not one of {sorted(paper.TAB2_GROUPS_DEG)}")
        stops = tuple(Stop(*att, dwell_s=dwell_s, label=f"group {group} position {i + 1}")
                      for i, att in enumerate(paper.TAB2_GROUPS_DEG[group]))
        kw.setdefault("name", f"paper-group-{group}")
        return cls(earth=kw.pop("earth", Earth.paper()), stops=stops, **kw)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def start_attitude(self) -> tuple[float, float, float]:
        """Initial (roll, pitch, heading), rad."""
        r, p, h = self.start_attitude_deg
        return (math.radians(r), math.radians(p), math.radians(h))

    @property
    def start_attitude_deg(self) -> tuple[float, float, float]:
        """Initial (roll, pitch, heading), deg."""
        if self.start is None:
            return self.stops[0].attitude_deg
        return tuple(self.start)

    @property
    def total_dwell_s(self) -> float:
        return float(sum(s.dwell_s for s in self.stops))

    @property
    def moving_base(self) -> bool:
        """True when the base moves: every dwell is then stepped in MuJoCo."""
        return self.base_motion is not None and not self.base_motion.still

    @property
    def effective_dwell_mode(self) -> DwellMode:
        """``dwell_mode``, except "physics" on a moving base (no closed form there)."""
        return DwellMode.PHYSICS if self.moving_base else DwellMode(self.dwell_mode)

    # ------------------------------------------------------------------ (de)serialise
    def to_dict(self, *, compact: bool = False) -> dict:
        """The TOML-schema dictionary (edge units) that :func:`scenario_from_dict` reads back.

        Parameters
        ----------
        compact : bool
            False (default): every field, for machine records (log metadata, campaign
            manifests). True: what a person would write, as in ``examples/``: the error
            preset that needs the fewest overrides and only the fields that differ from it,
            platform settings only when not the defaults (:meth:`to_toml` writes this).
            Both read back to the same scenario; converted values are rounded to 15
            significant digits (:func:`rrins_mj.io.toml_writer.edge_float`).
        """
        g_unit = units.G_UNIT_MPS2
        d: dict[str, Any] = {"name": self.name, "seed": int(self.seed),
                             "imu_rate_hz": edge_float(self.imu_rate_hz),
                             "dwell": DwellMode(self.dwell_mode).value}
        if self.layout.name in LAYOUTS and get_layout(self.layout.name) == self.layout:
            d["layout"] = self.layout.name
        else:
            d["axes"] = [[edge_float(x) for x in row] for row in self.layout.H.tolist()]
        if self.start is not None:
            d["start"] = [edge_float(x) for x in self.start]
        e = self.earth
        if e.name == "paper" and e == Earth.paper():
            d["earth"] = {"model": "paper"}
        elif compact and e.name == "wgs84" and e.height_m is not None and \
                Earth.wgs84(e.latitude_deg, e.height_m) == e:
            d["earth"] = {"model": "wgs84", "latitude_deg": edge_float(e.latitude_deg),
                          "height_m": edge_float(e.height_m)}
        else:
            d["earth"] = {"model": "custom", "latitude_deg": edge_float(e.latitude_deg),
                          "gravity_mps2": edge_float(e.gravity),
                          "rate_dph": edge_float(e.rate / units.DPH)}
        d["errors"] = errors_to_toml(self.errors, g_unit, compact=compact)
        platform: dict[str, Any] = {"timestep_s": self.timestep_s,
                                    "max_slew_s": self.max_slew_s}
        if self.integrator is not None:
            platform["integrator"] = self.integrator
        if not compact or platform != _PLATFORM_DEFAULTS:
            d["platform"] = platform
        if self.base_motion is not None and self.moving_base:
            d["base_motion"] = self.base_motion.to_dict()
        if self.gimbal is not None and not self.gimbal.nominal:
            d["gimbal"] = self.gimbal.to_dict()
        d["stops"] = [s.to_dict() for s in self.stops]
        return d

    def to_toml(self) -> str:
        """TOML text of :meth:`to_dict` (compact), readable like the files in ``examples/``."""
        return toml_writer.dumps(
            self.to_dict(compact=True),
            header="rrins-mj scenario (schema: `python3 -m pydoc rrins_mj.io.scenario`)")

    def save_toml(self, path) -> Path:
        """Write :meth:`to_toml` to ``path`` (atomically: a temporary file, then renamed)."""
        path = Path(path)
        write_text_atomic(path, self.to_toml())
        return path


def canonical_dict(obj: object) -> object:
    """Comparable form of a scenario dictionary: floats at 15 significant digits.

    Two scenario dictionaries describe the same scenario when their canonical forms are
    equal, whichever version of the package wrote them (earlier versions wrote unit
    conversions with their last-bit noise, e.g. ``100.00000000000001``).
    """
    if isinstance(obj, dict):
        return {str(k): canonical_dict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [canonical_dict(v) for v in obj]
    if isinstance(obj, float):
        return edge_float(obj)
    return obj


#: Platform settings of a Scenario when not given.
_PLATFORM_DEFAULTS = {"timestep_s": 0.001, "max_slew_s": 60.0}


#: The keys of ``[earth]`` each model uses (besides ``model``), and what it does without the
#: others: a key the model would ignore is refused (a "paper" site with another gravity is
#: not the paper's site; "custom" states any site).
_EARTH_MODEL_KEYS = {
    "paper": (("latitude_deg",), f"the paper's g = {paper.GRAVITY_MPS2:g} m/s² and Earth rate "
              f"{paper.EARTH_RATE_DPH:g} °/h"),
    "wgs84": (("latitude_deg", "height_m"), "normal gravity from latitude_deg and height_m "
              "and the WGS-84 Earth rate"),
    "custom": (("latitude_deg", "gravity_mps2", "rate_dph"), "gravity_mps2 as given (no "
               "height correction)"),
}


def _stop_from(s: object, where: str) -> Stop:
    """One ``[[stops]]`` table as a :class:`Stop` (ScenarioError naming ``where.key``)."""
    check_keys(s, allowed_keys("stops"), where)
    assert isinstance(s, dict)   # check_keys refuses anything else
    for req in ("roll_deg", "pitch_deg", "heading_deg"):
        if req not in s:
            raise ScenarioError(f"{where}.{req}", "is required (deg)")
    label = s.get("label", "")
    if not isinstance(label, str):
        raise ScenarioError(f"{where}.label", f"must be text, got {type(label).__name__}")
    try:
        return Stop(s["roll_deg"], s["pitch_deg"], s["heading_deg"], s.get("dwell_s", 60.0),
                    label)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}.{exc.field.split('.')[-1]}",
                            str(exc).split(": ", 1)[1]) from None


def _earth_from(d: dict) -> Earth:
    check_keys(d, allowed_keys("earth"), "earth")
    model = d.get("model", "paper")
    if not isinstance(model, str):
        raise ScenarioError("earth.model", f"{model!r} is not one of 'paper', 'wgs84', 'custom'")
    if model in _EARTH_MODEL_KEYS:
        uses, means = _EARTH_MODEL_KEYS[model]
        extra = sorted(set(d) - {"model", *uses})
        if extra:
            raise ScenarioError(
                f"earth.{extra[0]}", f"model = {model!r} takes {', '.join(uses)} only ({means}) "
                f"and would ignore {', '.join(extra)}; for a site of your own gravity and Earth "
                "rate use model = \"custom\" (latitude_deg, gravity_mps2, rate_dph), for WGS-84 "
                "normal gravity model = \"wgs84\" (latitude_deg, height_m)")
    if model == "paper":
        base = Earth.paper()
        if "latitude_deg" in d:
            lat = number(d["latitude_deg"], "earth.latitude_deg",
                         **limits("earth", "latitude_deg"))
            return Earth(math.radians(lat), base.gravity, base.rate, name="paper-modified")
        return base
    if model == "wgs84":
        lat = number(d.get("latitude_deg", 40.0), "earth.latitude_deg",
                     **limits("earth", "latitude_deg"))
        h = number(d.get("height_m", 0.0), "earth.height_m", **limits("earth", "height_m"))
        return Earth.wgs84(lat, h)
    if model == "custom":
        lat = number(d.get("latitude_deg", 40.0), "earth.latitude_deg",
                     **limits("earth", "latitude_deg"))
        g = number(d.get("gravity_mps2", paper.GRAVITY_MPS2), "earth.gravity_mps2",
                   **limits("earth", "gravity_mps2"))
        r = number(d.get("rate_dph", paper.EARTH_RATE_DPH), "earth.rate_dph",
                   **limits("earth", "rate_dph"))
        return Earth.from_degrees(lat, g, r)
    raise ScenarioError("earth.model", f"{model!r} is not one of 'paper', 'wgs84', 'custom'")


def _refuse_unlisted_terms(raw: dict) -> None:
    """Refuse a key of a ``[[base_motion.<term>]]`` table that has no row in the field table
    (:mod:`rrins_mj.io.scenario_fields`), worded as :meth:`MovingBase.from_dict` words the
    keys it does not know; ``raw`` has passed that check. A term type registered without
    rows there is left to its own check."""
    for name in TERM_TYPES:
        known = allowed_keys(f"base_motion.{name}")
        rows = raw.get(name, [])
        if not known:
            continue
        for i, row in enumerate([rows] if isinstance(rows, dict) else rows):
            bad = sorted(set(row) - known)
            if bad:
                raise ScenarioError("base_motion", f"base_motion.{name}[{i}]: unknown key(s) "
                                    f"{bad}; allowed: {sorted(known)}")


def scenario_from_dict(d: dict, *, name: str | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from a TOML-schema dictionary.

    Raises
    ------
    ScenarioError
        Naming the field (e.g. ``stops[1].pitch_deg``) and what is allowed.
    """
    check_keys(d, allowed_keys(""), "")
    if "layout" in d and "axes" in d:
        raise ScenarioError("axes", "give either layout or axes, not both")
    if "axes" in d:
        try:
            layout = SensorLayout(np.asarray(d["axes"], dtype=float), name="custom")
        except Exception as exc:
            raise ScenarioError("axes", f"{exc}; give an (n, 3) list of axes") from None
    else:
        lname = d.get("layout", "tetrahedron")
        if not isinstance(lname, str) or lname not in LAYOUTS:
            raise ScenarioError("layout", f"{lname!r} is not one of {sorted(LAYOUTS)}")
        layout = get_layout(lname)
    earth = _earth_from(d.get("earth", {}))
    errors = errors_from_toml(d.get("errors", {}), layout.n, earth)
    raw_stops = d.get("stops")
    if not raw_stops:
        raise ScenarioError("stops", "the schedule needs at least one [[stops]] table")
    if not isinstance(raw_stops, list):
        raise ScenarioError("stops", "must be an array of tables ([[stops]])")
    stops = []
    for i, s in enumerate(raw_stops):
        try:
            stops.append(_stop_from(s, f"stops[{i}]"))
        except ScenarioError as exc:   # the field path is 0-based; say the stop's number too
            raise ScenarioError(exc.field, f"{str(exc).split(': ', 1)[1]} (stop {i + 1} of "
                                "the schedule)") from None
    platform = d.get("platform", {})
    check_keys(platform, allowed_keys("platform"), "platform")
    kw: dict[str, Any] = {}
    if "timestep_s" in platform:
        kw["timestep_s"] = number(platform["timestep_s"], "platform.timestep_s",
                                  **limits("platform", "timestep_s"))
    if "integrator" in platform:
        if platform["integrator"] not in INTEGRATOR_NAMES:
            raise ScenarioError("platform.integrator", f"{platform['integrator']!r} is not one "
                                f"of {list(INTEGRATOR_NAMES)}")
        kw["integrator"] = platform["integrator"]
    if "max_slew_s" in platform:
        kw["max_slew_s"] = number(platform["max_slew_s"], "platform.max_slew_s",
                                  **limits("platform", "max_slew_s"))
    seed = d.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError("seed", f"must be a non-negative integer, got {plain(seed)}")
    dwell = d.get("dwell", "closed")
    if dwell not in DWELL_MODES:
        raise ScenarioError("dwell", f"{dwell!r} is not one of {list(DWELL_MODES)}")
    start = d.get("start")
    if start is not None:
        if not isinstance(start, list) or len(start) != 3:
            raise ScenarioError("start", "must be [roll_deg, pitch_deg, heading_deg]")
        try:
            Stop(start[0], start[1], start[2], dwell_s=1.0)
        except ScenarioError as exc:
            raise ScenarioError("start", str(exc).split(": ", 1)[1]) from None
    name_value = d.get("name", name or "scenario")
    if not isinstance(name_value, str):
        raise ScenarioError("name", f"must be text, got {type(name_value).__name__}")
    if "base_motion" in d:
        try:
            base = MovingBase.from_dict(d["base_motion"])
        except ConfigurationError as exc:
            raise ScenarioError("base_motion", str(exc)) from None
        _refuse_unlisted_terms(d["base_motion"])
        kw["base_motion"] = None if base.still else base
    if "gimbal" in d:
        try:
            kw["gimbal"] = GimbalConfig.from_dict(d["gimbal"])
        except ConfigurationError as exc:
            raise ScenarioError("gimbal", str(exc)) from None
        bad = sorted(set(d["gimbal"]) - allowed_keys("gimbal"))
        if bad:   # worded as GimbalConfig.from_dict words the keys it does not know
            raise ScenarioError("gimbal", f"gimbal: unknown key(s) {bad}; allowed: "
                                f"{sorted(allowed_keys('gimbal'))}")
    return Scenario(earth=earth, errors=errors, stops=tuple(stops),
                    imu_rate_hz=number(d.get("imu_rate_hz", 100.0), "imu_rate_hz",
                                       **limits("", "imu_rate_hz")),
                    seed=seed, layout=layout, dwell_mode=dwell,
                    start=None if start is None else tuple(start),
                    name=name_value, **kw)


def as_scenario(scenario) -> Scenario:
    """A :class:`Scenario`, or a path to a scenario TOML file read with :func:`load_scenario`.

    Raises
    ------
    ScenarioError
        For anything else (e.g. None), naming what was given and what is allowed.
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    raise ScenarioError("scenario", f"must be an rrins_mj.Scenario or the path of a scenario "
                        f"TOML file, got {type(scenario).__name__}")


def load_scenario(path) -> Scenario:
    """Read and validate a scenario TOML file (schema in this module's docstring).

    Raises
    ------
    ScenarioError
        For a missing file, invalid TOML, or an invalid field (named in the message).
    """
    path = Path(path)
    if path.exists() and not (path.is_file() or path.is_dir()):
        raise ScenarioError(str(path), "is not a regular file (a pipe or a device?); give a "
                            "scenario TOML file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(path), f"is not UTF-8 text (byte {exc.start}: "
                            f"{exc.object[exc.start:exc.start + 1]!r}); save the scenario as "
                            "UTF-8 TOML") from None
    except IsADirectoryError:
        raise ScenarioError(str(path), "is a directory, not a scenario file") from None
    except OSError as exc:
        raise ScenarioError(str(path), f"cannot read the scenario file ({exc.strerror})") \
            from None
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), f"is not valid TOML: {exc}") from None
    return scenario_from_dict(d, name=path.stem)
