"""The ``[errors]`` table of a scenario: :class:`SensorErrors` and their faults in edge units.

The keys of ``[errors]``, their units and ranges, are rows of the scenario's field table
(:data:`rrins_mj.io.scenario_fields.FIELDS`); a ``[[errors.faults]]``
table takes ``kind``, ``sensor`` (1-based), ``type``, ``start_s`` and ``duration_s``, and the
keys of its fault type (:attr:`~rrins_mj.sensors.faults.SensorFault.toml`, edge units in the
key names) for its kind, read from the fault registry (:mod:`rrins_mj.sensors.faults`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from rrins_mj.core import units
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError, ScenarioError
from rrins_mj.io.scenario_fields import allowed_keys, field_of, limits
from rrins_mj.io.toml_fields import check_keys, has_bool, number
from rrins_mj.io.toml_writer import edge_float
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sensors.faults import (
    FAULT_KINDS,
    FAULT_TYPES,
    SensorFault,
    TomlKey,
    fault_class,
)

__all__ = ["ERROR_KEYS", "errors_from_toml", "errors_to_toml", "fault_to_toml",
           "faults_from_toml"]

#: TOML key -> (:class:`~rrins_mj.sensors.errors.SensorErrors` field, factor); the factor is SI
#: per edge unit, or the name of one that depends on what "1 g" is (``_G_FACTORS``).
ERROR_KEYS: dict[str, tuple[str, float | str]] = {
    "accel_bias_ug": ("accel_bias", "ug"),
    "gyro_bias_dph": ("gyro_bias", units.DPH),
    "accel_noise_ug": ("accel_noise", "ug"),
    "gyro_noise_dph": ("gyro_noise", units.DPH),
    "accel_bias_instability_ug": ("accel_bias_instability", "ug"),
    "accel_bias_tau_s": ("accel_bias_tau_s", 1.0),
    "gyro_bias_instability_dph": ("gyro_bias_instability", units.DPH),
    "gyro_bias_tau_s": ("gyro_bias_tau_s", 1.0),
    "accel_rrw_ug_per_sqrt_s": ("accel_rrw", "ug"),
    "gyro_rrw_dph_per_sqrt_h": ("gyro_rrw", units.DPH / units.SQRT_HOUR),
    "accel_scale_ppm": ("accel_scale", units.PPM),
    "gyro_scale_ppm": ("gyro_scale", units.PPM),
    "accel_misalignment_arcsec": ("accel_misalignment", units.ARCSEC),
    "gyro_misalignment_arcsec": ("gyro_misalignment", units.ARCSEC),
    "accel_quantum_mps": ("accel_quantum", 1.0),
    "gyro_quantum_arcsec": ("gyro_quantum", units.ARCSEC),
    "accel_quadratic_ug_per_g2": ("accel_quadratic", "ug_per_g2"),
    "gyro_g_sensitivity_dph_per_g": ("gyro_g_sensitivity", "dph_per_g"),
    "accel_time_offset_ms": ("accel_time_offset_s", 1e-3),
}
#: SI per edge unit of the factors named in ERROR_KEYS, for a "1 g" of ``g`` m/s^2.
_G_FACTORS = {
    "ug": lambda g: 1e-6 * g,                   # micro-g -> m/s^2
    "ug_per_g2": lambda g: 1e-6 / g,            # micro-g per g^2 -> s^2/m
    "dph_per_g": lambda g: units.DPH / g,       # deg/h per g -> (rad/s)/(m/s^2)
}
#: Fields with one value per sensor axis (n, 3), and fields with one value for the IMU.
_PER_AXIS_FIELDS = ("accel_misalignment", "gyro_misalignment", "gyro_g_sensitivity")
_SCALAR_FIELDS = ("accel_time_offset_s",)
#: Keys written, even in a full table, only when their field is not zero: the records of a
#: scenario without these terms (log metadata, manifests, goldens) stay what they were.
_ONLY_NONZERO = ("accel_quadratic_ug_per_g2", "gyro_g_sensitivity_dph_per_g",
                 "accel_time_offset_ms")


def _si_per_unit(factor: float | str, g_unit: float) -> float:
    """SI per edge unit of an ERROR_KEYS factor when "1 g" is ``g_unit`` m/s^2."""
    return _G_FACTORS[factor](g_unit) if isinstance(factor, str) else factor


def _shape(fname: str, n: int) -> tuple[int, ...]:
    """The shape a TOML value of field ``fname`` broadcasts to for ``n`` sensors."""
    return (n, 3) if fname in _PER_AXIS_FIELDS else () if fname in _SCALAR_FIELDS else (n,)


def _all_fault_keys() -> dict[str, list[tuple[str, TomlKey]]]:
    """Every registered fault TOML key: key -> [(fault type, TomlKey)]."""
    out: dict[str, list[tuple[str, TomlKey]]] = {}
    for name in FAULT_TYPES:
        for k in fault_class(name).toml:
            out.setdefault(k.key, []).append((name, k))
    return out


def fault_to_toml(flt: SensorFault, g_unit: float) -> dict[str, Any]:
    """A fault's ``[[errors.faults]]`` table (edge units, sensor 1-based)."""
    out: dict[str, Any] = {"kind": flt.kind, "sensor": flt.sensor + 1, "type": flt.type,
                           "start_s": flt.start_s}
    if flt.duration_s is not None:
        out["duration_s"] = flt.duration_s
    for k in type(flt).toml_keys(flt.kind):
        v = getattr(flt, k.attr)
        if v is not None:
            out[k.key] = v / k.si_per_unit(g_unit)
    return out


def _a(word: str) -> str:
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def _misplaced(key: str, kind: str, ftype: str, own: tuple[TomlKey, ...],
               every: dict[str, list[tuple[str, TomlKey]]]) -> str:
    """Why ``key`` does not apply to a ``kind`` ``ftype`` fault, and what to use instead."""
    attr = every[key][0][1].attr
    alt = [k.key for k in own if k.attr == attr]
    text = f"does not apply to {_a(kind)} {ftype} fault"
    if attr != "size":
        owners = [n for n, _ in every[key]]
        other_kind = all(kind not in k.kinds for _, k in every[key])
        text += (f" (only {_a(' or '.join(dict.fromkeys(owners)))} sensor"
                 f"{' of the other kind' if other_kind else ''} takes it)")
    if alt:
        return f"{text}; use {alt[0]}"
    return f"{text}; a {ftype} fault takes no size" if attr == "size" else text


def _fault_from(t: object, where: str, n: int, g_unit: float,
                every: dict[str, list[tuple[str, TomlKey]]]) -> SensorFault:
    check_keys(t, allowed_keys("errors.faults") | set(every), where)
    assert isinstance(t, dict)  # check_keys says so
    for req in ("kind", "sensor", "start_s"):
        if req not in t:
            raise ScenarioError(f"{where}.{req}", "is required")
    kind, ftype = t["kind"], t.get("type", "step")
    if kind not in FAULT_KINDS:
        raise ScenarioError(f"{where}.kind", f"{kind!r} is not one of {list(FAULT_KINDS)}")
    if ftype not in FAULT_TYPES:
        raise ScenarioError(f"{where}.type", f"{ftype!r} is not one of {list(FAULT_TYPES)}")
    sensor = t["sensor"]
    if isinstance(sensor, bool) or not isinstance(sensor, int) or not 1 <= sensor <= n:
        raise ScenarioError(f"{where}.sensor", f"{sensor!r} is not allowed: give the sensor "
                            f"number 1..{n} (1-based, as in the reports)")
    d: dict[str, Any] = {"kind": kind, "sensor": sensor - 1, "type": ftype,
                         "start_s": number(t["start_s"], f"{where}.start_s",
                                           **limits("errors.faults", "start_s"))}
    if "duration_s" in t:
        d["duration_s"] = number(t["duration_s"], f"{where}.duration_s",
                                 **limits("errors.faults", "duration_s"))
    cls = fault_class(ftype)
    own = cls.toml_keys(kind)
    for key in t:
        if key in every and key not in {k.key for k in own}:
            raise ScenarioError(f"{where}.{key}", _misplaced(key, kind, ftype, own, every))
    specs = {f.name: f.metadata["param"] for f in dataclasses.fields(cls) if "param" in f.metadata}
    for k in own:
        if k.key not in t:
            if k.required:
                spec = specs.get(k.attr)
                raise ScenarioError(f"{where}.{k.key}", f"is required for {_a(kind)} {ftype} "
                                    f"fault{f' ({spec.help})' if spec else ''}")
            continue
        value = number(t[k.key], f"{where}.{k.key}", lo=k.lo, hi=k.hi, lo_open=k.lo_open)
        d[k.attr] = value * k.si_per_unit(g_unit)
        if k.attr in specs and not specs[k.attr].ok(d[k.attr]):
            raise ScenarioError(f"{where}.{k.key}", f"{value!r} is not allowed: give "
                                f"{specs[k.attr].help}")
    try:
        return SensorFault.from_dict(d)
    except ConfigurationError as exc:
        raise ScenarioError(where, str(exc)) from None


def faults_from_toml(raw: object, n: int, g_unit: float) -> tuple[SensorFault, ...]:
    """The faults of an ``[[errors.faults]]`` array for ``n`` sensors (``g_unit``: "1 g").

    Raises
    ------
    ScenarioError
        Naming the field (``errors.faults[i].<key>``) and what is allowed.
    """
    if not isinstance(raw, list):
        raise ScenarioError("errors.faults", "must be an array of tables ([[errors.faults]])")
    every = _all_fault_keys()
    out = []
    for i, t in enumerate(raw):
        where = f"errors.faults[{i}]"
        if not isinstance(t, dict):
            raise ScenarioError(where, "must be a table ([[errors.faults]])")
        out.append(_fault_from(t, where, n, g_unit, every))
    return tuple(out)


def errors_from_toml(d: dict, n: int, earth: Earth) -> SensorErrors:
    """The :class:`SensorErrors` of an ``[errors]`` table (edge units) for ``n`` sensors.

    The ``*_ug`` fields are µg of ``g_unit_mps2`` (default standard gravity,
    :data:`rrins_mj.core.units.G_UNIT_MPS2`: the same quantity at every site, whatever
    ``earth``); the "paper" preset is the paper's errors in its own g (9.8 m/s^2).

    Raises
    ------
    ScenarioError
        Naming the field (``errors.<key>``, ``errors.faults[i].<key>``) and what is allowed.
    """
    check_keys(d, allowed_keys("errors"), "errors")
    preset = d.get("preset", "paper")
    if preset == "paper":
        base = SensorErrors.paper()          # the paper's biases: 1e-4 g of its g = 9.8
        if n != 4:
            raise ScenarioError("errors.preset", f"'paper' is defined for 4 sensors; the layout "
                                f"has {n}: use preset = \"ideal\" and give the fields")
    elif preset == "ideal":
        base = SensorErrors.ideal(n=n)
    else:
        raise ScenarioError("errors.preset", f"{preset!r} is not one of 'paper', 'ideal'")
    g_unit = number(d.get("g_unit_mps2", units.G_UNIT_MPS2), "errors.g_unit_mps2",
                    **limits("errors", "g_unit_mps2"))
    changes: dict[str, Any] = {}
    for key, (fname, factor) in ERROR_KEYS.items():
        if key not in d:
            continue
        scale = _si_per_unit(factor, g_unit)
        want = _shape(fname, n)
        if has_bool(d[key]):
            raise ScenarioError(f"errors.{key}", f"must be numbers, got {d[key]!r}")
        try:
            arr = np.asarray(d[key], dtype=float)
            if not want and arr.ndim:
                raise ValueError(key)
            arr = np.broadcast_to(arr, want).copy()
        except (ValueError, TypeError):
            if not want:
                raise ScenarioError(f"errors.{key}", f"must be one number (for the whole IMU), "
                                    f"got {d[key]!r}") from None
            raise ScenarioError(f"errors.{key}", f"must be a number or an array of shape "
                                f"{list(want)} (one per sensor), got {d[key]!r}") from None
        if not np.all(np.isfinite(arr)):
            raise ScenarioError(f"errors.{key}", "must be finite")
        # the field's physically meaningful range: anything beyond is a typo or a unit
        # mistake, refused before it reaches the simulation as inf or NaN
        row = field_of("errors", key)
        lim = row.limits()
        lo, hi, what = lim["lo"], lim["hi"], row.note
        if np.any(arr < lo) or np.any(arr > hi):
            worst = arr.flat[int(np.argmax(np.maximum(arr - hi, lo - arr)))]
            raise ScenarioError(f"errors.{key}", f"{worst:g} is outside the allowed range "
                                f"[{lo:g}, {hi:g}] ({what})")
        changes[fname] = float(arr) * scale if not want else arr * scale
    if "faults" in d:
        changes["faults"] = faults_from_toml(d["faults"], n, g_unit)
    try:
        return dataclasses.replace(base, **changes)
    except ScenarioError:
        raise
    except Exception as exc:  # the SensorErrors validation names its field
        raise ScenarioError("errors", str(exc)) from None


def errors_to_toml(errors: SensorErrors, g_unit: float, *, compact: bool) -> dict[str, Any]:
    """The ``[errors]`` table (edge units): every field, or (compact) the fewest overrides of
    a preset; ``g_unit`` is what "1 g" means (m/s^2). The quadratic, g-sensitivity and time
    offset keys appear only when their terms are not zero (both forms)."""
    def edge(fname: str, factor: float | str, value: np.ndarray) -> object:
        arr = np.asarray(value, dtype=float) / _si_per_unit(factor, g_unit)
        if arr.ndim == 0:
            return edge_float(float(arr))
        out = [[edge_float(x) for x in row] for row in arr.tolist()] if arr.ndim == 2 else \
            [edge_float(x) for x in arr.tolist()]
        if compact and arr.ndim >= 1 and arr.size and np.all(arr == arr.flat[0]):
            return edge_float(arr.flat[0])          # one value for every sensor
        return out

    n = errors.n_sensors
    bases = {"ideal": SensorErrors.ideal(n=n)}
    if n == 4:
        bases["paper"] = SensorErrors.paper()

    def overrides(base: SensorErrors) -> list[tuple[str, str, float | str]]:
        return [(key, fname, factor) for key, (fname, factor) in ERROR_KEYS.items()
                if (not compact and not (key in _ONLY_NONZERO
                                         and not np.any(getattr(errors, fname))))
                or not np.array_equal(np.asarray(getattr(errors, fname)),
                                      np.asarray(getattr(base, fname)))]

    if compact:
        preset = min(bases, key=lambda b: (len(overrides(bases[b])), b != "paper"))
    else:
        preset = "ideal"
    err: dict[str, Any] = {"preset": preset}
    if not compact:  # the loader's default is standard gravity (core.units.G_UNIT_MPS2)
        err["g_unit_mps2"] = edge_float(g_unit)
    for key, fname, factor in overrides(bases[preset]):
        err[key] = edge(fname, factor, getattr(errors, fname))
    faults = [fault_to_toml(flt, g_unit) for flt in getattr(errors, "faults", ())]
    if faults:
        err["faults"] = faults
    return err
