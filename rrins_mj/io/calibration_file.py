"""Calibration files: a sensor calibration as TOML, in edge units, written atomically.

Format (``rrins-mj calibrate --out``)::

    format = "rrins-mj calibration"
    version = 1
    frame = "gimbal inner frame (...)"   # the body frame of the axes
    forward_model = "output = (1 + scale) * (axis . input) + quadratic * (axis . input)^2 + bias"
    model = "scale-misalignment"          # what was estimated
    method = "encoder"
    trusted = true
    axes_nominal = [[...], ...]           # (n, 3) the layout's axes

    [gyro]                                # one array entry per sensor, in the layout's order
    scale_ppm = [...]                     # and scale_ppm_std, ...
    misalignment_arcsec = [[a, c], ...]   # about docs/method.md §11.1's basis
    bias_dph = [...]
    axis_b = [[...], ...]                 # the true unit sensing axes, body frame

    [accel]
    scale_ppm = [...]
    bias_ug = [...]                       # µg of 9.80665 m/s^2
    quadratic_ug_per_g2 = [...]           # when estimated
    ...

:func:`read_calibration` reads one back as SI arrays (:class:`SensorCalibration`), and
:func:`apply_calibration` corrects a log's readings with it: the inverse of the forward model
per sensor, ``u = (y - bias) / (1 + scale)`` (with the quadratic term solved by fixed-point
iteration), the projection of the input on the true axis; then the misalignment, ``y_nominal =
u + (h - axis) . v`` with ``v = pinv(A) u`` the input from the n true axes ``A``: a correction of
the size of the misalignment (1e-4), so each sensor keeps its own noise and the parity space
of a redundant layout is kept.

A calibration of the full model also carries the accelerometers' lever arms (``[accel]
lever_arm_mm``, and at the top level ``accel_sites_mm``, a scenario's ``[gimbal]
accel_sites_mm``) and their time offset (``accel_time_offset_ms``, the scenario's ``[errors]``
key), each with its ``_std``. These are reported, not applied: correcting the size effect
needs each sample's angular rate and acceleration, the offset a resampling of the
accelerometer series, and :func:`apply_calibration` leaves both in the readings (a still
dwell shows neither).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.units import DPH, G0, PPM, UG
from rrins_mj.io.files import PathArg, output_file, write_text_atomic
from rrins_mj.io.log import ImuLog
from rrins_mj.io.toml_writer import dumps

__all__ = ["FORMAT", "SensorCalibration", "apply_calibration", "calibration_toml",
           "correct_readings", "read_calibration", "write_calibration"]

#: The ``format`` field of a calibration file.
FORMAT = "rrins-mj calibration"
VERSION = 1


def calibration_toml(entries: dict[str, list[dict[str, Any]]], fields: dict[str, Any]) -> str:
    """The TOML text of a calibration.

    Parameters
    ----------
    entries : dict
        Per kind (``"gyro"``, ``"accel"``) the per-sensor entries of
        :func:`rrins_mj.estimation.calib.report.sensor_entries`.
    fields : dict
        The top-level fields (``frame``, ``forward_model``, ``model``, ``method``,
        ``trusted``, ``axes_nominal``, ...).
    """
    data: dict[str, Any] = {"format": FORMAT, "version": VERSION, **fields}
    for kind in ("gyro", "accel"):
        rows = entries[kind]
        keys = [k for k in rows[0] if k != "sensor"]
        data[kind] = {k: [r[k] for r in rows] for k in keys}
    return dumps(data, header="rrins-mj calibration: per sensor, in the layout's order; edge "
                              "units (ppm, arcsec, µg, °/h, µg/g²)")


def write_calibration(path: PathArg, entries: dict[str, list[dict[str, Any]]],
                      fields: dict[str, Any]) -> Path:
    """Write :func:`calibration_toml` to ``path`` atomically; returns the path."""
    output_file(path, option="--out")
    return write_text_atomic(path, calibration_toml(entries, fields))


@dataclass(frozen=True)
class SensorCalibration:
    """A calibration file's sensors, SI (per kind, n sensors).

    Attributes
    ----------
    accel_scale, gyro_scale : ndarray, shape (n,)
    accel_bias : ndarray, shape (n,)
        m/s^2.
    gyro_bias : ndarray, shape (n,)
        rad/s.
    accel_quadratic : ndarray, shape (n,)
        s^2/m (zero when not estimated).
    accel_axes, gyro_axes : ndarray, shape (n, 3)
        True unit sensing axes, body frame.
    axes_nominal : ndarray, shape (n, 3)
    meta : dict
        The file's other top-level fields.
    """

    accel_scale: np.ndarray
    gyro_scale: np.ndarray
    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    accel_quadratic: np.ndarray
    accel_axes: np.ndarray
    gyro_axes: np.ndarray
    axes_nominal: np.ndarray
    meta: dict[str, Any]


def read_calibration(path: PathArg) -> SensorCalibration:
    """Read a calibration file (module docstring).

    Raises
    ------
    ConfigurationError
        Missing, not TOML, not a calibration file, or fields of the wrong shape.
    """
    p = Path(path)
    try:
        d = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigurationError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigurationError(f"{p} is not a readable TOML calibration file "
                                 f"({' '.join(str(exc).split())})") from None
    if d.get("format") != FORMAT:
        raise ConfigurationError(f"{p} is not an rrins-mj calibration file (format field)")
    try:
        H = np.asarray(d["axes_nominal"], float)
        n = H.shape[0]
        g, a = d["gyro"], d["accel"]

        def vec(t: dict[str, Any], key: str, unit: float, shape: tuple[int, ...]) -> np.ndarray:
            v = np.asarray(t.get(key, np.zeros(shape)), float) * unit
            if v.shape != shape or not np.all(np.isfinite(v)):
                raise ValueError(f"{key} must be {shape} finite numbers")
            return v

        out = SensorCalibration(
            vec(a, "scale_ppm", PPM, (n,)), vec(g, "scale_ppm", PPM, (n,)),
            vec(a, "bias_ug", UG, (n,)), vec(g, "bias_dph", DPH, (n,)),
            vec(a, "quadratic_ug_per_g2", UG / G0**2, (n,)), vec(a, "axis_b", 1.0, (n, 3)),
            vec(g, "axis_b", 1.0, (n, 3)), H,
            {k: v for k, v in d.items() if k not in ("gyro", "accel")})
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ConfigurationError(f"{p}: a malformed calibration ({exc})") from None
    return out


def _unscale(y: np.ndarray, scale: np.ndarray, bias: np.ndarray,
             quadratic: np.ndarray) -> np.ndarray:
    """Solve ``y = (1 + scale) u + quadratic u^2 + bias`` for u (elementwise, (N, n))."""
    u = (y - bias) / (1.0 + scale)
    if np.any(quadratic != 0):
        for _ in range(3):          # k2 u^2 is 1e-5 of u: each step gains five digits
            u = (y - bias - quadratic * u**2) / (1.0 + scale)
    return u


def _nominal(u: np.ndarray, axes: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Readings on the true axes ``u`` (N, n) -> the readings of the nominal axes H."""
    v = u @ np.linalg.pinv(axes).T                              # (N, 3) input, body frame
    return u + v @ (H - axes).T


def correct_readings(rates: np.ndarray, cal: SensorCalibration, kind: str) -> np.ndarray:
    """One kind's readings corrected by a calibration (module docstring).

    Parameters
    ----------
    rates : ndarray, shape (N, n)
        Outputs as rates (m/s^2 or rad/s); an increment over ``dt`` corrects as
        ``correct_readings(d / dt, ...) * dt``.
    cal : SensorCalibration
    kind : {"accel", "gyro"}

    Returns
    -------
    ndarray, shape (N, n)
        The readings of ideal sensors on the nominal axes (``cal.axes_nominal``).
    """
    c = cal.accel_quadratic if kind == "accel" else np.zeros_like(cal.gyro_scale)
    u = _unscale(np.asarray(rates, float), getattr(cal, f"{kind}_scale"),
                 getattr(cal, f"{kind}_bias"), c)
    return _nominal(u, getattr(cal, f"{kind}_axes"), cal.axes_nominal)


def apply_calibration(log: ImuLog, cal: SensorCalibration) -> ImuLog:
    """The log with every reading corrected by a calibration (module docstring).

    The rates and the increments are corrected alike (an increment's bias is the rate's times
    the sample interval); a simulated log's true biases (metadata and series) become the
    residual ones, ``(b_true - b_cal) / (1 + scale_cal)``, so that the estimators' truth
    columns show what is left.

    Raises
    ------
    ConfigurationError
        When the calibration's nominal axes are not the log's.
    """
    H = log.axes
    if H is None or H.shape != cal.axes_nominal.shape or \
            not np.allclose(H, cal.axes_nominal, atol=1e-9):
        raise ConfigurationError("the calibration was made for other sensing axes than the "
                                 "log's (axes_nominal differs from the log's axes)")
    t = np.asarray(log.t, float)
    dt = np.diff(t, prepend=2 * t[0] - t[1] if t.size > 1 else t[0] - 1.0 / log.rate_hz)

    def fix(kind: str, rate: np.ndarray) -> np.ndarray:
        return correct_readings(rate, cal, kind)

    accel, gyro = fix("accel", log.accel), fix("gyro", log.gyro)
    dvel = fix("accel", log.dvel / dt[:, None]) * dt[:, None]
    dtheta = fix("gyro", log.dtheta / dt[:, None]) * dt[:, None]
    meta = dict(log.meta, calibration_applied=dict(cal.meta))
    errors = dict(meta.get("errors") or {})
    changes: dict[str, Any] = {}
    for kind in ("accel", "gyro"):
        b, s = getattr(cal, f"{kind}_bias"), getattr(cal, f"{kind}_scale")
        if f"{kind}_bias" in errors:
            errors[f"{kind}_bias"] = ((np.asarray(errors[f"{kind}_bias"], float) - b)
                                      / (1.0 + s)).tolist()
        series = getattr(log, f"{kind}_bias_true")
        changes[f"{kind}_bias_true"] = None if series is None else (series - b) / (1.0 + s)
    if errors:
        meta["errors"] = errors
    return dataclasses.replace(log, accel=accel, gyro=gyro, dvel=dvel, dtheta=dtheta, meta=meta,
                               **changes)
