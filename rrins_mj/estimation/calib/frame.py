"""What a calibration tells whatever body frame is chosen.

Rotating every sensing axis together by one small rotation is a change of body frame, not a
property of the sensors: with encoders the body frame is the gimbal's inner frame and the
absolute misalignments are relative to it; without that frame (or to compare with another
calibration in another frame) only what does not depend on the choice means anything: the
scale factors, the biases, the angles between the sensing axes, and, for an accelerometer
and a gyro that share a nominal axis, the difference of their misalignment angles (frame-free
to first order: a common rotation moves both by its projection on the same basis).
:func:`frame_free` gives them with their bound (linear propagation of the covariance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrins_mj.core.units import ARCSEC, DPH, PPM, UG
from rrins_mj.estimation.calib.estimate import Calibration
from rrins_mj.estimation.calib.model import axis_jacobian, true_axes

__all__ = ["AxisAngle", "axis_report", "frame_free"]


@dataclass(frozen=True)
class AxisAngle:
    """The angle between two true sensing axes minus its nominal value.

    Attributes
    ----------
    label : str
        e.g. ``"accel 1 - gyro 2"``, or ``"gyro 1 - accel 1 (a, c)"`` for the misalignment
        difference of a pair that shares a nominal axis (then ``value`` and ``std`` are the
        two angles).
    value : ndarray, shape () or (2,)
        arcsec.
    std : ndarray, shape () or (2,)
        Its bound, arcsec.
    """

    label: str
    value: np.ndarray
    std: np.ndarray


def frame_free(result: Calibration, H: np.ndarray) -> list[AxisAngle]:
    """The angles between the sensing axes of one calibration, with their bound.

    Parameters
    ----------
    result : Calibration
        One data set's result.
    H : ndarray, shape (n, 3)
        The nominal axes it was fitted with.

    Returns
    -------
    list of AxisAngle
        Every pair of the 2n axes (accelerometers 1..n, then gyros 1..n) whose nominal
        axes differ, then per shared nominal axis the misalignment difference gyro - accel.
        The scale factors and biases, also frame-free, are ``result.x`` as they stand.
    """
    lay, x, C = result.layout, result.x, result.covariance
    n = lay.n
    cols = {k: np.arange(lay.slices[f"{k} misalignment"].start,
                         lay.slices[f"{k} misalignment"].stop).reshape(n, 2)
            for k in ("accel", "gyro")}
    axes, grads, idx, names = [], [], [], []
    for k in ("accel", "gyro"):
        ang = x[lay.slices[f"{k} misalignment"]].reshape(n, 2)
        axes.append(true_axes(H, ang))
        grads.append(axis_jacobian(H, ang))
        idx.append(cols[k])
        names += [f"{k} {i + 1}" for i in range(n)]
    A, D, I = np.concatenate(axes), np.concatenate(grads), np.concatenate(idx)
    H2 = np.concatenate([H, H])
    out = []
    for i in range(2 * n):
        for j in range(i + 1, 2 * n):
            c0 = float(H2[i] @ H2[j])
            if c0 > 1 - 1e-9:
                continue
            c = float(A[i] @ A[j])
            s = np.sqrt(max(1.0 - c * c, 1e-300))
            g = np.zeros(lay.size)
            g[I[i]] += -(A[j] @ D[i]) / s
            g[I[j]] += -(A[i] @ D[j]) / s
            dev = np.arccos(np.clip(c, -1, 1)) - np.arccos(np.clip(c0, -1, 1))
            out.append(AxisAngle(f"{names[i]} - {names[j]}", np.asarray(dev / ARCSEC),
                                 np.asarray(np.sqrt(g @ C @ g) / ARCSEC)))
    for i in range(n):
        diff = x[cols["gyro"][i]] - x[cols["accel"][i]]
        G = np.zeros((2, lay.size))
        G[:, cols["gyro"][i]] += np.eye(2)
        G[:, cols["accel"][i]] -= np.eye(2)
        out.append(AxisAngle(f"gyro {i + 1} - accel {i + 1} (a, c)", diff / ARCSEC,
                             np.sqrt(np.diag(G @ C @ G.T)) / ARCSEC))
    return out


def axis_report(result: Calibration, H: np.ndarray, frame: str = "the inner frame") -> str:
    """One data set's calibration as text, per sensor: scale factor and bias (frame-free),
    the misalignment angles (relative to the gimbal's inner frame) and, beside them, the
    frame-free angles to the other axes minus their nominal values, each with its bound.

    Parameters
    ----------
    result : Calibration
    H : ndarray, shape (n, 3)
        The nominal axes.
    frame : str
        What the misalignment angles are relative to, as the text names it.

    Returns
    -------
    str
        One block per sensor (accelerometers, then gyros).
    """
    lay, x, sd = result.layout, result.x, result.std
    angles = frame_free(result, H)
    lines = []
    for kind, bias_unit, bias_label in (("accel", UG, "µg"), ("gyro", DPH, "°/h")):
        for i in range(lay.n):
            s = lay.slices[f"{kind} scale"].start + i
            b = lay.slices[f"{kind} bias"].start + i
            m = lay.slices[f"{kind} misalignment"].start + 2 * i
            lines.append(
                f"{kind} {i + 1}: scale {x[s] / PPM:+.3f} ± {sd[s] / PPM:.2g} ppm, bias "
                f"{x[b] / bias_unit:+.4g} ± {sd[b] / bias_unit:.2g} {bias_label}, misalignment "
                f"(a, c) = ({x[m] / ARCSEC:+.3f}, {x[m + 1] / ARCSEC:+.3f}) ± "
                f"({sd[m] / ARCSEC:.2g}, {sd[m + 1] / ARCSEC:.2g}) arcsec in {frame}")
            me = f"{kind} {i + 1}"
            near = [(_other(a.label, me), a) for a in angles if me in _pair(a.label)]
            lines.append("    frame-free, angle minus nominal: " + ", ".join(
                f"{who} {_fmt(a.value)} ± {_fmt(a.std, sign=False)} arcsec" for who, a in near))
    return "\n".join(lines)


def _pair(label: str) -> tuple[str, str]:
    """The two sensors of an :class:`AxisAngle` label."""
    left, right = label.split(" (")[0].split(" - ")
    return left, right


def _other(label: str, me: str) -> str:
    """How the line of sensor ``me`` names the angle ``label``."""
    left, right = _pair(label)
    if "(a, c)" in label:
        return f"misalignment {left} minus {right} (a, c)"
    return f"to {right if left == me else left}"


def _fmt(v: np.ndarray, sign: bool = True) -> str:
    f = "{:+.3f}" if sign else "{:.2g}"
    a = np.atleast_1d(v)
    return f.format(float(a[0])) if a.size == 1 else "(" + ", ".join(
        f.format(float(t)) for t in a) + ")"
