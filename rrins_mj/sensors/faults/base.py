"""Sensor faults: the base class, the effect bases and the registry of fault types by name.

:class:`SensorFault` is a fault of one sensor from a given time since the start of the run
(counted with the error model's sample counter). ``SensorFault(kind, sensor, type, ...)``
builds the registered class of that ``type``; every consumer reads the registry: the error
model (:class:`~rrins_mj.sensors.model.SensorErrorModel`), :meth:`SensorFault.apply`, the
scenario TOML (:mod:`rrins_mj.io.scenario_errors`), :data:`FAULT_TYPES` and the fdi study.

A fault type is one class: a frozen dataclass deriving from one of the effect bases below
(how it acts on the reading, in the order the error model applies them within a sample),
with its name, a one-line summary, its own parameters (dataclass fields declared with
:func:`param`: what is allowed and whether required), its TOML keys in edge units
(:class:`TomlKey`), what it does to readings, and (optionally) how the fdi study makes one
(:meth:`SensorFault.study`), registered with :func:`register_fault`::

    @register_fault
    @dataclass(frozen=True)
    class SquareFault(OffsetFault):
        name: ClassVar[str] = "square"
        summary: ClassVar[str] = "a square wave of amplitude size"
        toml: ClassVar[tuple[TomlKey, ...]] = (TomlKey("size_ug", "size", "ug", -1e6, 1e6,
                                                       kinds=(FaultKind.ACCEL,)), ...)
        half_period_s: float | None = field(default=None, metadata=param(
            "the half period, a finite number > 0 s", lambda v: v > 0.0))

        def offsets(self, k, dt):
            ...

The effect bases (the error model's stages, in order within a sample): :class:`NoiseGainFault`
(multiplies the white noise), :class:`GainFault` (changes the scale factor of the sensed
part), :class:`OffsetFault` (adds an offset, part of the true bias), :class:`HeldFault`
(replaces the reading by a held value), then quantisation, then :class:`NoDataFault` (no
data: NaN). The package's own types are in :mod:`rrins_mj.sensors.faults.builtin`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, ClassVar, Literal, TypeVar, cast

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError

__all__ = [
    "FAULT_KINDS", "FAULT_TYPES", "FaultKind", "GainFault", "HeldFault", "NoDataFault",
    "NoiseGainFault", "OffsetFault", "SensorFault", "StudyCase", "StudySize", "TomlKey",
    "fault_class", "fault_types", "param", "register_fault", "study_fault_types",
    "unregister_fault",
]


class FaultKind(StrEnum):
    """The sensor kinds a fault can hit."""

    ACCEL = "accel"
    GYRO = "gyro"


#: Sensor kinds of :class:`SensorFault`.
FAULT_KINDS: tuple[str, ...] = tuple(k.value for k in FaultKind)
_BOTH = (FaultKind.ACCEL, FaultKind.GYRO)

#: How the fdi study sizes a fault type: in noise sigmas of the test window, as the white
#: noise's std multiplier, or not at all (None: one size).
StudySize = Literal["sigma", "factor"]


@dataclass(frozen=True)
class Param:
    """What a fault parameter allows: ``help`` says it, ``ok`` checks an SI value."""

    help: str
    ok: Callable[[float], bool]
    required: bool = True


def param(help: str, ok: Callable[[float], bool], *, required: bool = True) -> dict[str, Param]:
    """Field metadata of a fault parameter: ``field(default=None, metadata=param(...))``.

    Parameters
    ----------
    help : str
        What is allowed, in words (errors say "give <help>").
    ok : callable
        ``ok(value) -> bool`` on the finite SI value.
    required : bool
        Whether the fault type needs it (None is allowed otherwise).
    """
    return {"param": Param(help, ok, required)}


@dataclass(frozen=True)
class TomlKey:
    """A key of a ``[[errors.faults]]`` table in edge units, for some sensor kinds.

    Parameters
    ----------
    key : str
        The TOML key, its unit in its name (``size_dph``).
    attr : str
        The :class:`SensorFault` field it sets (``size`` or a parameter of the type).
    unit : float or "ug"
        SI per TOML unit; ``"ug"``: micro-g of the scenario's g unit.
    lo, hi : float
        Allowed range in TOML units (``lo`` excluded when ``lo_open``).
    kinds : tuple of FaultKind
        The sensor kinds whose faults take this key.
    required : bool
        Whether a fault of this type and kind needs the key.
    """

    key: str
    attr: str
    unit: float | Literal["ug"]
    lo: float
    hi: float
    kinds: tuple[FaultKind, ...] = _BOTH
    lo_open: bool = False
    required: bool = True

    def si_per_unit(self, g_unit: float) -> float:
        """SI per TOML unit, for a scenario whose "1 g" is ``g_unit`` m/s^2."""
        return 1e-6 * g_unit if self.unit == "ug" else self.unit


@dataclass(frozen=True)
class StudyCase:
    """One run of the fdi study (:mod:`rrins_mj.studies.fdi_study`) as a fault type sees it.

    Attributes
    ----------
    kind, sensor, start_s
        The faulty sensor (0-based) and the onset, s.
    size : float
        The cell's size: window sigmas (``study_size = "sigma"``), the noise std multiplier
        (``"factor"``), NaN for the types of one size.
    size_si : float
        A "sigma" type's size in SI: ``size`` times the window mean's noise std (m/s^2 or
        rad/s); 0 for the others.
    window_s : float
        The test window, s.
    reading : float
        The faulty sensor's ideal reading at the run's attitude, SI.
    full_reading : float
        ``|f|`` or ``|omega_ie|``: what a sensor along that vector would read, SI.
    gravity : float
        The site's gravity, m/s^2.
    """

    kind: str
    sensor: int
    start_s: float
    size: float
    size_si: float
    window_s: float
    reading: float
    full_reading: float
    gravity: float


# --------------------------------------------------------------------------------------------
# the registry

_REGISTRY: dict[str, type[SensorFault]] = {}
_F = TypeVar("_F", bound="type[SensorFault]")


class _Names(Sequence[str]):
    """A live tuple-like view of registered names (registration order)."""

    def __init__(self, select: Callable[[type[SensorFault]], bool]) -> None:
        self._select = select

    def _names(self) -> tuple[str, ...]:
        return tuple(n for n, c in _REGISTRY.items() if self._select(c))

    def __getitem__(self, i: Any) -> Any:
        return self._names()[i]

    def __len__(self) -> int:
        return len(self._names())

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __contains__(self, name: object) -> bool:
        return name in self._names()

    def __eq__(self, other: object) -> bool:
        return self._names() == (tuple(other) if isinstance(other, Sequence) else other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(self._names())

    __str__ = __repr__


#: The registered fault types by name, in registration order (a live view of the registry).
FAULT_TYPES: Sequence[str] = _Names(lambda c: True)
#: The fault types the fdi study can make (:meth:`SensorFault.study`), a live view.
_STUDY_TYPES: Sequence[str] = _Names(lambda c: c.study_size is not None or c.study_one_size)


def fault_types() -> tuple[str, ...]:
    """The registered fault type names, in registration order."""
    return tuple(_REGISTRY)


def study_fault_types() -> Sequence[str]:
    """The fault types the fdi study can make, in registration order (a live view)."""
    return _STUDY_TYPES


def fault_class(name: object) -> type[SensorFault]:
    """The registered class of fault type ``name``.

    Raises
    ------
    ConfigurationError
        For an unknown name, listing the registered ones.
    """
    cls = _REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ConfigurationError(f"SensorFault.type = {name!r} is not allowed: use one of "
                                 f"{fault_types()}")
    return cls


def register_fault(cls: _F) -> _F:
    """Class decorator: add a fault type to the registry under ``cls.name``.

    The class must be a frozen dataclass deriving from an effect base (:class:`OffsetFault`,
    :class:`GainFault`, :class:`NoiseGainFault`, :class:`HeldFault`, :class:`NoDataFault`),
    each field beyond :class:`SensorFault`'s declared with :func:`param` metadata, and its
    :class:`TomlKey` entries naming its fields.

    Raises
    ------
    ConfigurationError
        A name already taken by another class, or a class that breaks the rules above.
    """
    name = cls.name
    if not (isinstance(name, str) and name.isidentifier()):
        raise ConfigurationError(f"register_fault: {cls.__name__}.name = {name!r} must be an "
                                 "identifier")
    if _REGISTRY.get(name, cls) is not cls:
        raise ConfigurationError(f"register_fault: fault type {name!r} is already registered "
                                 f"({_REGISTRY[name].__name__})")
    own_params = vars(cls).get("__dataclass_params__")  # set by @dataclass on this class
    if not (own_params is not None and own_params.frozen and issubclass(cls, _EFFECTS)):
        raise ConfigurationError(f"register_fault: {cls.__name__} must be a frozen dataclass "
                                 f"deriving from one of {[b.__name__ for b in _EFFECTS]}")
    for f in dataclasses.fields(cls):
        if f.name not in _COMMON and "param" not in f.metadata:
            raise ConfigurationError(f"register_fault: {cls.__name__}.{f.name} needs "
                                     "field(default=None, metadata=param(...))")
    attrs = {f.name for f in dataclasses.fields(cls)}
    for k in cls.toml:
        if k.attr not in attrs:
            raise ConfigurationError(f"register_fault: {cls.__name__}.toml key {k.key!r} sets "
                                     f"{k.attr!r}, not a field of the class")
    _REGISTRY[name] = cls
    return cls


def unregister_fault(name: str) -> None:
    """Remove fault type ``name`` from the registry (e.g. a test's toy type)."""
    if _REGISTRY.pop(name, None) is None:
        raise ConfigurationError(f"unregister_fault: {name!r} is not registered")


class _FaultFactory(type):
    """``SensorFault(kind, sensor, type, ...)`` builds the registered class of ``type``.

    A parameter of another fault type is dropped when None (as release 0.2 records write
    ``value``) and refused otherwise, naming the types that take it.
    """

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        target = cast("type[SensorFault]", cls)
        if target is SensorFault:
            target = fault_class(args[2] if len(args) > 2 else kwargs.get("type", "step"))
        own = target.param_names()
        for key in [k for k in kwargs if k not in _COMMON and k not in own]:
            owners = [n for n, c in _REGISTRY.items() if key in c.param_names()]
            if not owners:
                continue                  # not a fault field: the constructor says so
            if kwargs[key] is None:
                del kwargs[key]
                continue
            raise ConfigurationError(f"SensorFault.{key} = {kwargs[key]!r} is not allowed: "
                                     f"only {_a(' or '.join(owners))} fault takes {key}")
        return type.__call__(target, *args, **kwargs)


def _a(word: str) -> str:
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def _is_number(v: object) -> bool:
    return (not isinstance(v, (bool, np.bool_))
            and isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(float(v)))


# --------------------------------------------------------------------------------------------
# the base class


@dataclass(frozen=True)
class SensorFault(metaclass=_FaultFactory):
    """A fault of one sensor, applied by the error model (SI units).

    The fault is active on the samples ``k`` (0-based, sample ``k`` averaging the interval
    ``[k dt, (k + 1) dt)`` since the start of the run) with ``k0 <= k < k1``, ``k0 =
    round(start_s / dt)`` and ``k1 = k0 + round(duration_s / dt)`` (no end for None). It acts
    on the reading ``y`` (:mod:`rrins_mj.sensors.errors`) as its type says (each class below
    documents its own):

    - ``"step"``: adds ``size`` (m/s^2 or rad/s);
    - ``"ramp"``: adds ``size * (k - k0 + 1/2) dt`` (``size`` in m/s^2/s or rad/s/s);
    - ``"intermittent"``: a step of ``size`` on for the first ``round(duty * P)`` samples of
      every period of ``P = round(period_s / dt)`` samples from ``k0`` on;
    - ``"scale"``: a scale-factor jump of ``size`` (dimensionless, 1e-6 = 1 ppm);
    - ``"noise"``: the white noise multiplied by ``factor``; ``size`` is ignored;
    - ``"stuck"``: the output holds ``value``, or (None) the last reading before the fault;
    - ``"hardover"``: the output holds ``full_scale`` (the sign chooses the rail);
    - ``"dropout"``: no data: the output rate and increment are NaN (after quantisation).

    Order within a sample: noise bursts, scale jumps, offsets, then held values, then
    quantisation, then dropouts. The simulator applies it as the samples are drawn;
    :meth:`apply` applies the same fault to readings that exist already. When the fault ends
    the sensor reads normally again.

    ``SensorFault(kind, sensor, type, ...)`` returns an instance of the registered class of
    ``type`` (:data:`FAULT_TYPES`, :func:`register_fault`), a subclass of this one.

    Parameters
    ----------
    kind : {"accel", "gyro"}
    sensor : int
        Sensor index, 0-based (reports and TOML count from 1).
    type : str
        A registered fault type (default "step").
    start_s : float
        Onset, s since the start of the run (>= 0).
    size : float
        Step size (m/s^2, rad/s; "step" and "intermittent"), ramp rate (m/s^2/s, rad/s/s) or
        scale-factor change (dimensionless, "scale"); ignored by the other types.
    duration_s : float or None
        How long the fault lasts, s (> 0); None = to the end of the run.
    **params
        The type's own parameters: ``value`` ("stuck", optional), ``factor`` ("noise"),
        ``full_scale`` ("hardover"), ``period_s`` and ``duty`` ("intermittent").

    Raises
    ------
    ConfigurationError
        Naming the field, the value and what is allowed.
    """

    kind: str
    sensor: int
    type: str = "step"
    start_s: float = 0.0
    size: float = 0.0
    duration_s: float | None = None

    #: The type's registry name (the ``type`` field of its faults).
    name: ClassVar[str] = ""
    #: One line on what the type does to a reading (CLI help).
    summary: ClassVar[str] = ""
    #: The type's keys in a ``[[errors.faults]]`` table, besides the common ones.
    toml: ClassVar[tuple[TomlKey, ...]] = ()
    #: How the fdi study sizes it; None with ``study_one_size`` False: not in the study.
    study_size: ClassVar[StudySize | None] = None
    study_one_size: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ConfigurationError(f"SensorFault.kind = {self.kind!r} is not allowed: use one "
                                     f"of {FAULT_KINDS}")
        object.__setattr__(self, "kind", FaultKind(self.kind).value)
        if isinstance(self.sensor, bool) or not isinstance(self.sensor, (int, np.integer)) \
                or self.sensor < 0:
            raise ConfigurationError(f"SensorFault.sensor = {self.sensor!r} is not allowed: "
                                     "give a 0-based sensor index (integer >= 0)")
        object.__setattr__(self, "sensor", int(self.sensor))
        if self.type != type(self).name or not self.name:
            raise ConfigurationError(f"SensorFault.type = {self.type!r} is not allowed: a "
                                     f"{type(self).__name__} is a {self.name!r} fault (build "
                                     "faults with SensorFault(kind, sensor, type, ...))")
        for name, lo in (("start_s", 0.0), ("size", -math.inf)):
            v = getattr(self, name)
            if not _is_number(v) or float(v) < lo:
                allowed = "a finite number >= 0 s" if lo == 0.0 else "a finite number (SI)"
                raise ConfigurationError(f"SensorFault.{name} = {v!r} is not allowed: {name} "
                                         f"takes {allowed}")
            object.__setattr__(self, name, float(v))
        d = self.duration_s
        if d is not None:
            if not _is_number(d) or float(d) <= 0:
                raise ConfigurationError(f"SensorFault.duration_s = {d!r} is not allowed: give "
                                         "a finite number > 0 s, or None (to the end)")
            object.__setattr__(self, "duration_s", float(d))
        for f in dataclasses.fields(self):
            spec = f.metadata.get("param")
            if spec is None:
                continue
            v = getattr(self, f.name)
            if v is None:
                if spec.required:
                    raise ConfigurationError(f"SensorFault.{f.name} is required for "
                                             f"{_a(self.type)} fault ({spec.help})")
                continue
            if not _is_number(v) or not spec.ok(float(v)):
                raise ConfigurationError(f"SensorFault.{f.name} = {v!r} is not allowed: give "
                                         f"{spec.help}")
            object.__setattr__(self, f.name, float(v))
        self._check()

    def _check(self) -> None:
        """The type's own checks beyond its parameters' (raise ConfigurationError)."""

    def __getattr__(self, name: str) -> float | None:
        # a parameter of another registered type reads None, as on every fault in 0.2
        if any(name in c.param_names() for c in _REGISTRY.values()):
            return None
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @classmethod
    def param_names(cls) -> frozenset[str]:
        """The type's own parameters (its fields beyond :class:`SensorFault`'s)."""
        return frozenset(f.name for f in dataclasses.fields(cls)) - _COMMON

    @classmethod
    def toml_keys(cls, kind: str) -> tuple[TomlKey, ...]:
        """The type's TOML keys for sensors of ``kind``."""
        return tuple(k for k in cls.toml if kind in k.kinds)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault | None:
        """The fault of one run of the fdi study; None: draw the run's attitude again.

        Types that are not in the study (``study_size`` None, ``study_one_size`` False)
        need not define it.
        """
        raise NotImplementedError(f"fault type {cls.name!r} is not in the fdi study")

    # ---- where and what ----------------------------------------------------------------------

    def sample_range(self, dt: float) -> tuple[int, int | None]:
        """First faulty sample ``k0`` and the end ``k1`` (exclusive; None = no end)."""
        k0 = int(round(self.start_s / dt))
        k1 = None if self.duration_s is None else k0 + int(round(self.duration_s / dt))
        return k0, k1

    def active(self, k: np.ndarray, dt: float) -> np.ndarray:
        """Where the fault acts: bool, shape of ``k`` (sample indices since the start)."""
        k = np.asarray(k)
        k0, k1 = self.sample_range(dt)
        return (k >= k0) if k1 is None else (k >= k0) & (k < k1)

    def offsets(self, k: np.ndarray, dt: float) -> np.ndarray:
        """What the fault adds at samples ``k`` (an :class:`OffsetFault`), zero elsewhere.

        Parameters
        ----------
        k : array_like of int, shape (N,)
            Sample indices since the start of the run.
        dt : float
            Sample interval, s.

        Returns
        -------
        ndarray, shape (N,)
            m/s^2 or rad/s; zero for the types that are not offsets.
        """
        return np.zeros(np.shape(k))

    def apply(self, readings: np.ndarray, dt: float, *, first_sample: int = 0,
              sigma: float | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
        """A copy of existing readings with this fault applied, as the simulator would.

        Parameters
        ----------
        readings : array_like, shape (N, n)
            Rates of this fault's kind (m/s^2 for "accel", rad/s for "gyro"), one row per
            sample.
        dt : float
            Sample interval, s (> 0).
        first_sample : int
            Index of the first row since the start of the run (default 0).
        sigma : float, optional
            "noise" only (required): the white-noise std of the sensor's readings, SI. The
            readings' own noise is not known here, so the burst adds independent noise of std
            ``sigma * sqrt(factor^2 - 1)``: the total std is ``factor * sigma``.
        rng : numpy.random.Generator, optional
            "noise" only (required): the source of that added noise.

        Returns
        -------
        ndarray, shape (N, n)
            The readings with the fault applied on column ``sensor`` (the input is not
            modified). A "scale" fault multiplies the whole reading by ``1 + size`` (its
            sensed part is not known here; the bias and noise are scaled too, a second-order
            difference from the simulator).
        """
        y = np.array(readings, dtype=float, copy=True)
        if y.ndim != 2:
            raise ConfigurationError(f"SensorFault.apply: readings must be (N, n) samples, got "
                                     f"shape {y.shape}")
        if not self.sensor < y.shape[1]:
            raise ConfigurationError(f"SensorFault.sensor = {self.sensor} is not allowed: the "
                                     f"readings have {y.shape[1]} sensors (0-based index)")
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"SensorFault.apply: dt={dt!r} must be a sample interval "
                                     "> 0 s")
        k = int(first_sample) + np.arange(y.shape[0])
        self._apply_column(y[:, self.sensor], k, float(dt), sigma, rng)
        return y

    def _apply_column(self, col: np.ndarray, k: np.ndarray, dt: float, sigma: float | None,
                      rng: np.random.Generator | None) -> None:
        """Apply the fault in place to one sensor's readings at samples ``k``."""
        raise NotImplementedError

    # ---- records -------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain (JSON-ready) fields, SI units, sensor 0-based.

        ``value`` is written for every type (None but for a stuck sensor that holds one), as
        the records of release 0.2 do; the other parameters only for their type.
        """
        d = dataclasses.asdict(self)
        out = {k: d[k] for k in _COMMON_ORDER}
        out["value"] = d.pop("value", None)
        out.update((k, v) for k, v in d.items() if k not in out)
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | SensorFault) -> SensorFault:
        """Inverse of :meth:`to_dict`."""
        if isinstance(d, SensorFault):
            return d
        if not isinstance(d, Mapping):
            raise ConfigurationError(f"SensorFault.from_dict expects a dict, got "
                                     f"{type(d).__name__}")
        known = set(_COMMON).union(*(c.param_names() for c in _REGISTRY.values()))
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigurationError(f"SensorFault.from_dict: unknown field(s) {unknown}; "
                                     f"allowed: {sorted(known)}")
        return SensorFault(**d)


_COMMON_ORDER = tuple(f.name for f in dataclasses.fields(SensorFault))
_COMMON = frozenset(_COMMON_ORDER)


# --------------------------------------------------------------------------------------------
# the effect bases: how a type acts on the reading (the error model's stages)


@dataclass(frozen=True)
class OffsetFault(SensorFault):
    """Adds :meth:`offsets` to the reading: part of the true bias."""

    def offsets(self, k: np.ndarray, dt: float) -> np.ndarray:
        """What the fault adds at samples ``k``, m/s^2 or rad/s; zero where inactive."""
        raise NotImplementedError

    def _apply_column(self, col: np.ndarray, k: np.ndarray, dt: float, sigma: float | None,
                      rng: np.random.Generator | None) -> None:
        col += self.offsets(k, dt)


@dataclass(frozen=True)
class GainFault(SensorFault):
    """Changes the scale factor of the sensed part ``(1 + s_i) h_true_i^T v`` by
    :meth:`scale_change` while active (bias and noise unscaled)."""

    def scale_change(self) -> float:
        """The scale-factor change, dimensionless."""
        return self.size

    def _apply_column(self, col: np.ndarray, k: np.ndarray, dt: float, sigma: float | None,
                      rng: np.random.Generator | None) -> None:
        col[self.active(k, dt)] *= 1.0 + self.scale_change()


@dataclass(frozen=True)
class NoiseGainFault(SensorFault):
    """Multiplies the white noise by :meth:`noise_factor` while active (the same draws, so
    a run stays bit-identical for a seed); the sensor must have white noise."""

    def noise_factor(self) -> float:
        """The white-noise std multiplier."""
        raise NotImplementedError

    def _apply_column(self, col: np.ndarray, k: np.ndarray, dt: float, sigma: float | None,
                      rng: np.random.Generator | None) -> None:
        if sigma is None or not (_is_number(sigma) and sigma >= 0) \
                or not isinstance(rng, np.random.Generator):
            raise ConfigurationError(
                f"SensorFault.apply: {_a(self.type)} fault needs sigma= (the readings' "
                "white-noise std, SI, >= 0) and rng= (a numpy.random.Generator)")
        on = self.active(k, dt)
        extra = float(sigma) * math.sqrt(self.noise_factor()**2 - 1.0)
        col[on] += extra * rng.standard_normal(int(np.count_nonzero(on)))


@dataclass(frozen=True)
class HeldFault(SensorFault):
    """Replaces the (pre-quantisation) reading by :meth:`held_value` while active, or, when
    that is None, by the reading of the last sample before the fault (sample 0's own when
    ``k0 = 0``)."""

    def held_value(self) -> float | None:
        """The value held, m/s^2 or rad/s; None: the last reading before the fault."""
        raise NotImplementedError

    def _apply_column(self, col: np.ndarray, k: np.ndarray, dt: float, sigma: float | None,
                      rng: np.random.Generator | None) -> None:
        idx = np.flatnonzero(self.active(k, dt))
        if idx.size:
            held = self.held_value()
            col[idx] = col[max(idx[0] - 1, 0)] if held is None else held


@dataclass(frozen=True)
class NoDataFault(SensorFault):
    """The sensor delivers no data while active: rate and increment are NaN (after
    quantisation, whose accumulator keeps running)."""

    def _apply_column(self, col: np.ndarray, k: np.ndarray, dt: float, sigma: float | None,
                      rng: np.random.Generator | None) -> None:
        col[self.active(k, dt)] = np.nan


_EFFECTS = (OffsetFault, GainFault, NoiseGainFault, HeldFault, NoDataFault)
