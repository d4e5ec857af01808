"""A calibration per sensor, in edge units: what the ``calibrate`` command prints and writes.

The models a calibration can fit (:data:`MODELS`, :func:`model_options`), and one data set's
result as a table per kind of sensor (:func:`sensor_entries`: scale factor in ppm,
misalignment angles in arcsec, bias in µg or °/h, the accelerometers' quadratic term in µg/g²
when fitted, each with its bound, and the true sensing axis in the body frame), in the forward
convention of the simulator (docs/method.md §11.1)::

    output = (1 + scale) (axis . input) + quadratic (axis . input)^2 + bias

with ``axis`` the unit sensing axis in the body frame (the gimbal's inner frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.units import ARCSEC, DPH, G0, PPM, UG
from rrins_mj.estimation.calib.estimate import CalibOptions, Calibration
from rrins_mj.estimation.calib.kf import KalmanCalibOptions, KalmanCalibration, in_accel_frame
from rrins_mj.estimation.calib.model import CalibParams, true_axes
from rrins_mj.io.calibration_file import SensorCalibration
from rrins_mj.sensors.errors import SensorErrors

__all__ = ["FORWARD_MODEL", "FRAME", "MODELS", "kalman_model_options", "model_options",
           "sensor_calibration", "sensor_entries", "simulator_terms", "time_offset_entry",
           "truth_z_scores"]

#: The models by name: what each estimates (the base attitude always, unless given).
MODELS = {
    "bias": "the biases only (scale factors and misalignments held at zero)",
    "scale-misalignment": "per sensor scale factor, two misalignment angles and bias",
    "full": "scale-misalignment, each accelerometer's quadratic term and lever arm (its "
            "position from the gyros' centre, mm) and the accelerometers' time offset (ms), "
            "the last two from the accelerometer increments through the slews",
}
#: The body frame the axes and misalignments refer to.
FRAME = "gimbal inner frame (body x right, y forward, z up at zero joint angles)"
#: The forward model, as a text the outputs carry.
FORWARD_MODEL = "output = (1 + scale) * (axis . input) + quadratic * (axis . input)^2 + bias"

_HELD = ("accel scale", "accel misalignment", "gyro scale", "gyro misalignment")


def _model_terms(model: str) -> dict[str, Any]:
    """What a model of :data:`MODELS` fits, as the options both methods share."""
    if model not in MODELS:
        raise ConfigurationError(f"unknown calibration model {model!r}; known: "
                                 f"{', '.join(MODELS)}")
    return {"quadratic": model == "full", "fixed": _HELD if model == "bias" else ()}


def model_options(model: str, **kw: Any) -> CalibOptions:
    """The :class:`CalibOptions` of a model of :data:`MODELS` (``kw``: further options)."""
    return CalibOptions(**_model_terms(model), lever=model == "full", **kw)


def kalman_model_options(model: str, **kw: Any) -> KalmanCalibOptions:
    """The :class:`~rrins_mj.estimation.calib.kf.KalmanCalibOptions` of a model of
    :data:`MODELS` (``kw``: further options; the filter fits no lever arms)."""
    return KalmanCalibOptions(**_model_terms(model), **kw)


def sensor_entries(result: Calibration, H: np.ndarray) -> dict[str, list[dict[str, Any]]]:
    """One data set's calibration per kind and sensor, edge units, JSON-ready.

    Parameters
    ----------
    result : Calibration
        One data set's result.
    H : ndarray, shape (n, 3)
        The nominal axes it was fitted with.

    Returns
    -------
    dict
        ``{"gyro": [...], "accel": [...]}``, one entry per sensor: ``sensor`` (1-based),
        ``scale_ppm``, ``misalignment_arcsec`` (a, c), ``bias_dph`` (gyros) or ``bias_ug``
        (accelerometers), ``quadratic_ug_per_g2`` and ``lever_arm_mm`` (x, y, z, body frame;
        accelerometers, when fitted), each with its ``_std`` (0 for a parameter held), and
        ``axis_b`` the true unit sensing axis in the body frame.
    """
    if result.x.ndim != 1:
        raise ConfigurationError("sensor_entries is for one data set")
    lay, x, sd = result.layout, result.x, result.std
    out: dict[str, list[dict[str, Any]]] = {}
    for kind, bias_key, bias_unit in (("gyro", "bias_dph", DPH), ("accel", "bias_ug", UG)):
        sl = lay.slices
        ang = x[sl[f"{kind} misalignment"]].reshape(lay.n, 2)
        ang_sd = sd[sl[f"{kind} misalignment"]].reshape(lay.n, 2)
        axes = true_axes(np.asarray(H, float), ang)
        rows = []
        for i in range(lay.n):
            s, b = sl[f"{kind} scale"].start + i, sl[f"{kind} bias"].start + i
            row: dict[str, Any] = {
                "sensor": i + 1,
                "scale_ppm": float(x[s] / PPM), "scale_ppm_std": float(sd[s] / PPM),
                "misalignment_arcsec": (ang[i] / ARCSEC).tolist(),
                "misalignment_arcsec_std": (ang_sd[i] / ARCSEC).tolist(),
                bias_key: float(x[b] / bias_unit), f"{bias_key}_std": float(sd[b] / bias_unit),
                "axis_b": axes[i].tolist()}
            if kind == "accel" and lay.quadratic:
                q = sl["accel quadratic"].start + i
                u = UG / G0**2
                row["quadratic_ug_per_g2"] = float(x[q] / u)
                row["quadratic_ug_per_g2_std"] = float(sd[q] / u)
            if kind == "accel" and lay.lever:
                arm = sl["accel lever arm"]
                row["lever_arm_mm"] = (x[arm].reshape(lay.n, 3)[i] / 1e-3).tolist()
                row["lever_arm_mm_std"] = (sd[arm].reshape(lay.n, 3)[i] / 1e-3).tolist()
            rows.append(row)
        out[kind] = rows
    return out


def time_offset_entry(result: Calibration) -> dict[str, float]:
    """``{"time_offset_ms": ..., "time_offset_ms_std": ...}`` of one data set's result (the
    accelerometers' lag behind the gyros), or {} when it was not estimated."""
    lay = result.layout
    if not lay.lever:
        return {}
    i = lay.slices["time offset"].start
    return {"time_offset_ms": float(result.x[i] / 1e-3),
            "time_offset_ms_std": float(result.std[i] / 1e-3)}


def simulator_terms(entries: dict[str, list[dict[str, Any]]],
                    offset: dict[str, float]) -> dict[str, Any]:
    """The full model's lever arms and time offset under the simulator's names and units:
    ``accel_sites_mm`` (n, 3; a scenario's ``[gimbal] accel_sites_mm``) and
    ``accel_time_offset_ms`` (``[errors] accel_time_offset_ms``), each with its ``_std``;
    {} for a model without them."""
    rows = entries["accel"]
    if not offset or "lever_arm_mm" not in rows[0]:
        return {}
    return {"accel_sites_mm": [r["lever_arm_mm"] for r in rows],
            "accel_sites_mm_std": [r["lever_arm_mm_std"] for r in rows],
            "accel_time_offset_ms": offset["time_offset_ms"],
            "accel_time_offset_ms_std": offset["time_offset_ms_std"]}


def sensor_calibration(result: Calibration, H: np.ndarray,
                       meta: dict[str, Any] | None = None) -> SensorCalibration:
    """One data set's calibration as the correction a calibration file holds, SI.

    What :func:`rrins_mj.io.calibration_file.read_calibration` returns for the file
    ``rrins-mj calibrate --out`` writes of the same result, without the round trip through
    edge units: for :func:`~rrins_mj.io.calibration_file.correct_readings`.

    Parameters
    ----------
    result : Calibration
        One data set's result.
    H : ndarray, shape (n, 3)
        The nominal axes it was fitted with.
    meta : dict, optional
        The ``meta`` of the returned calibration (the file's top-level fields).

    Returns
    -------
    SensorCalibration
        Scale factors, biases (m/s^2, rad/s), the accelerometers' quadratic terms (s^2/m,
        zero when not fitted) and the true sensing axes (n, 3), body frame.
    """
    if result.x.ndim != 1:
        raise ConfigurationError("sensor_calibration is for one data set")
    p = result.params
    H = np.asarray(H, float)
    return SensorCalibration(
        accel_scale=np.asarray(p.accel_scale, float), gyro_scale=np.asarray(p.gyro_scale, float),
        accel_bias=np.asarray(p.accel_bias, float), gyro_bias=np.asarray(p.gyro_bias, float),
        accel_quadratic=np.asarray(p.accel_quadratic, float),
        accel_axes=true_axes(H, p.accel_misalignment), gyro_axes=true_axes(H, p.gyro_misalignment),
        axes_nominal=H, meta=dict(meta or {}))


def truth_z_scores(result: Calibration, errors: SensorErrors, H: np.ndarray,
                   sites_m: np.ndarray | None = None) -> dict[str, float]:
    """Each estimated parameter's error against a simulation's truth, in bounds.

    Parameters
    ----------
    result : Calibration
        One data set's result.
    errors : SensorErrors
        The simulator's errors (their constant scale factors, misalignments, biases,
        quadratic terms and time offset).
    H : ndarray, shape (n, 3)
    sites_m : ndarray, shape (n, 3), optional
        The simulator's accelerometer sites, m (the true lever arms; default 0).

    Returns
    -------
    dict
        ``(estimate - truth) / 1-sigma`` by parameter name (:meth:`ParamLayout.names`), the
        parameters held or not estimated left out.
    """
    lay = result.layout
    params = CalibParams.from_sensor_errors(errors, np.asarray(H, float),
                                            np.asarray(errors.accel_quadratic, float), sites_m)
    if isinstance(result, KalmanCalibration):      # misalignments in the accelerometer frame
        params = in_accel_frame(params, H)
    truth = params.vector(lay)
    P = lay.sensor_size
    names = lay.names()[:P]
    sd = result.std[:P]
    return {name: float((result.x[i] - truth[i]) / sd[i])
            for i, name in enumerate(names) if sd[i] > 0}
