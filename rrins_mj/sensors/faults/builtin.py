"""The fault types of the package: one class each, registered in the order of the fdi
study's table (:mod:`rrins_mj.sensors.faults.base` says what a fault type class holds).

A new fault type is one more class here (or in any module imported with the package): a
frozen dataclass deriving from an effect base, decorated with :func:`register_fault`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, cast

import numpy as np

from rrins_mj.core import units
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.sensors.faults.base import (
    FaultKind,
    GainFault,
    HeldFault,
    NoDataFault,
    NoiseGainFault,
    OffsetFault,
    SensorFault,
    StudyCase,
    StudySize,
    TomlKey,
    param,
    register_fault,
)

__all__ = ["DropoutFault", "HardoverFault", "IntermittentFault", "NoiseFault", "RampFault",
           "ScaleFault", "StepFault", "StuckFault"]

_A, _G = (FaultKind.ACCEL,), (FaultKind.GYRO,)

_UG_1G, _DPH_10 = 1e6, 3.6e4          # step and ramp limits: 1 g, 10 deg/s


def _size_keys(accel: str, gyro: str) -> tuple[TomlKey, ...]:
    return (TomlKey(accel, "size", "ug", -_UG_1G, _UG_1G, _A),
            TomlKey(gyro, "size", units.DPH, -_DPH_10, _DPH_10, _G))


@register_fault
@dataclass(frozen=True)
class StepFault(OffsetFault):
    """``"step"``: adds ``size`` (m/s^2 or rad/s) from the onset."""

    name: ClassVar[str] = "step"
    summary: ClassVar[str] = "adds size from the onset"
    toml: ClassVar[tuple[TomlKey, ...]] = _size_keys("size_ug", "size_dph")
    study_size: ClassVar[StudySize | None] = "sigma"

    def offsets(self, k: np.ndarray, dt: float) -> np.ndarray:
        """``size`` where active, 0 elsewhere, shape of ``k``."""
        return np.where(self.active(k, dt), self.size, 0.0)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """A step of the cell's size."""
        return cls(case.kind, case.sensor, cls.name, case.start_s, case.size_si)


@register_fault
@dataclass(frozen=True)
class RampFault(OffsetFault):
    """``"ramp"``: adds ``size * (k - k0 + 1/2) dt`` (``size`` in m/s^2/s or rad/s/s; the
    interval average of a ramp that starts at ``k0 dt``)."""

    name: ClassVar[str] = "ramp"
    summary: ClassVar[str] = "adds size * (t - onset), size per s"
    toml: ClassVar[tuple[TomlKey, ...]] = _size_keys("rate_ug_per_s", "rate_dph_per_s")
    study_size: ClassVar[StudySize | None] = "sigma"

    def offsets(self, k: np.ndarray, dt: float) -> np.ndarray:
        """The interval averages of the ramp where active, 0 elsewhere, shape of ``k``."""
        k = np.asarray(k)
        k0, _ = self.sample_range(dt)
        return np.where(self.active(k, dt), self.size * dt * (k - k0 + 0.5), 0.0)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """A ramp reaching the cell's size one window after its onset."""
        return cls(case.kind, case.sensor, cls.name, case.start_s, case.size_si / case.window_s)


@register_fault
@dataclass(frozen=True)
class IntermittentFault(OffsetFault):
    """``"intermittent"``: a step of ``size`` (m/s^2 or rad/s) on for the first
    ``round(duty * P)`` samples of every period of ``P = round(period_s / dt)`` samples from
    ``k0`` on, off for the rest."""

    name: ClassVar[str] = "intermittent"
    summary: ClassVar[str] = "a step of size, on for duty of every period_s"
    toml: ClassVar[tuple[TomlKey, ...]] = _size_keys("size_ug", "size_dph") + (
        TomlKey("period_s", "period_s", 1.0, 0.0, 1e7, lo_open=True),
        TomlKey("duty", "duty", 1.0, 0.0, 1.0, lo_open=True))
    study_size: ClassVar[StudySize | None] = "sigma"

    period_s: float | None = field(default=None, metadata=param(
        "the on/off period, a finite number > 0 s", lambda v: v > 0.0))
    duty: float | None = field(default=None, metadata=param(
        "the on fraction of each period, 0 < duty <= 1", lambda v: 0.0 < v <= 1.0))

    def active(self, k: np.ndarray, dt: float) -> np.ndarray:
        """Where the step is on: in the fault's span and the "on" part of each period."""
        k = np.asarray(k)
        on = super().active(k, dt)
        k0, _ = self.sample_range(dt)
        P = max(1, int(round(cast(float, self.period_s) / dt)))
        D = min(P, max(1, int(round(cast(float, self.duty) * P))))
        on &= ((k - k0) % P) < D
        return on

    def offsets(self, k: np.ndarray, dt: float) -> np.ndarray:
        """``size`` where on, 0 elsewhere, shape of ``k``."""
        return np.where(self.active(k, dt), self.size, 0.0)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """A step of the cell's size, on half of every 2 s."""
        return cls(case.kind, case.sensor, cls.name, case.start_s, case.size_si, period_s=2.0,
                   duty=0.5)


@register_fault
@dataclass(frozen=True)
class ScaleFault(GainFault):
    """``"scale"``: a scale-factor jump: the sensed part ``(1 + s_i) h_true_i^T v`` becomes
    ``(1 + s_i + size) h_true_i^T v`` (``size`` dimensionless, 1e-6 = 1 ppm, > -1)."""

    name: ClassVar[str] = "scale"
    summary: ClassVar[str] = "a scale-factor jump of size"
    toml: ClassVar[tuple[TomlKey, ...]] = (TomlKey("size_ppm", "size", 1e-6, -1e5, 1e5),)
    study_size: ClassVar[StudySize | None] = "sigma"

    def _check(self) -> None:
        if not self.size > -1.0:
            raise ConfigurationError(f"SensorFault.size = {self.size!r} is not allowed for a "
                                     "scale fault: the scale-factor change must be > -1 "
                                     "(dimensionless, 1e-6 = 1 ppm)")

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault | None:
        """A jump whose effect at the run's attitude is the cell's size (None where the
        sensor reads less than 10 % of the full vector)."""
        if not abs(case.reading) >= 0.1 * case.full_reading:
            return None
        return cls(case.kind, case.sensor, cls.name, case.start_s, case.size_si / case.reading)


@register_fault
@dataclass(frozen=True)
class NoiseFault(NoiseGainFault):
    """``"noise"``: a noise burst: the white noise of those samples is multiplied by
    ``factor`` (its standard deviation becomes ``factor * sigma_i``); ``size`` is ignored."""

    name: ClassVar[str] = "noise"
    summary: ClassVar[str] = "a noise burst: the white noise times factor"
    toml: ClassVar[tuple[TomlKey, ...]] = (TomlKey("factor", "factor", 1.0, 1.0, 1e6),)
    study_size: ClassVar[StudySize | None] = "factor"

    factor: float | None = field(default=None, metadata=param(
        "the noise std multiplier, a number in [1, 1e6]", lambda v: 1.0 <= v <= 1e6))

    def noise_factor(self) -> float:
        """``factor``."""
        return cast(float, self.factor)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """A burst of the cell's std multiplier."""
        return cls(case.kind, case.sensor, cls.name, case.start_s, factor=float(case.size))


@register_fault
@dataclass(frozen=True)
class StuckFault(HeldFault):
    """``"stuck"``: the output holds ``value`` (m/s^2 or rad/s) or, when ``value`` is None,
    the (pre-quantisation) reading of the last sample before the fault; ``size`` is ignored."""

    name: ClassVar[str] = "stuck"
    summary: ClassVar[str] = "holds its last reading (or value)"
    toml: ClassVar[tuple[TomlKey, ...]] = (      # 100 g, 10000 deg/s
        TomlKey("value_ug", "value", "ug", -1e8, 1e8, _A, required=False),
        TomlKey("value_dph", "value", units.DPH, -3.6e7, 3.6e7, _G, required=False))
    study_one_size: ClassVar[bool] = True

    value: float | None = field(default=None, metadata=param(
        "a finite number (SI), or None (its last reading)", lambda v: True, required=False))

    def held_value(self) -> float | None:
        """``value``."""
        return self.value

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """Stuck at the last reading."""
        return cls(case.kind, case.sensor, cls.name, case.start_s)


@register_fault
@dataclass(frozen=True)
class HardoverFault(HeldFault):
    """``"hardover"``: the output is saturated: it holds ``full_scale`` (m/s^2 or rad/s; the
    sign chooses the rail), whatever the input."""

    name: ClassVar[str] = "hardover"
    summary: ClassVar[str] = "saturated at full_scale"
    toml: ClassVar[tuple[TomlKey, ...]] = (
        TomlKey("full_scale_ug", "full_scale", "ug", -1e8, 1e8, _A),
        TomlKey("full_scale_dph", "full_scale", units.DPH, -3.6e7, 3.6e7, _G))
    study_one_size: ClassVar[bool] = True

    full_scale: float | None = field(default=None, metadata=param(
        "the saturated output, a finite nonzero number (SI; the sign picks the rail)",
        lambda v: v != 0.0))

    def held_value(self) -> float | None:
        """``full_scale``."""
        return cast(float, self.full_scale)

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """Saturated at 20 g or 400 deg/s."""
        fs = 20.0 * case.gravity if case.kind == "accel" else math.radians(400.0)
        return cls(case.kind, case.sensor, cls.name, case.start_s, full_scale=fs)


@register_fault
@dataclass(frozen=True)
class DropoutFault(NoDataFault):
    """``"dropout"``: the sensor delivers no data: the output rate and increment of those
    samples are NaN (after quantisation, so the sensor reads normally again afterwards)."""

    name: ClassVar[str] = "dropout"
    summary: ClassVar[str] = "no data (NaN)"
    study_one_size: ClassVar[bool] = True

    @classmethod
    def study(cls, case: StudyCase) -> SensorFault:
        """Half a second of no data."""
        return cls(case.kind, case.sensor, cls.name, case.start_s, duration_s=0.5)
