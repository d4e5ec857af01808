"""What a calibration schedule can see: the Fisher information and its null space.

The Fisher information of the calibration parameters (:func:`fisher_information`,
``F = J^T Sigma^-1 J`` with the model's Jacobian and the readings' covariance) depends on the
stops' attitudes, the slews and the noise, not on the readings. A direction of the
parameter space with no information (an eigenvalue of the Jacobi-scaled ``F`` below
``null_tol`` of its largest) is undetermined: :func:`undetermined` names the parameters that
have a component in such a direction, and :func:`check_calibration` refuses the schedule
with those names and a 90-degree rotation from the last stop that would show them
(:func:`suggest_rotation`: up to three turns about the body axes, each the one of the six
that leaves the fewest undetermined).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rrins_mj.core.exceptions import UnobservableScheduleError
from rrins_mj.core.units import ARCSEC, DPH, G0, PPM, UG
from rrins_mj.estimation.calib.accel_slew import AccelSegments
from rrins_mj.estimation.calib.data import CalibData
from rrins_mj.estimation.calib.model import CalibGeometry, ParamLayout, calib_jacobian
from rrins_mj.estimation.calib.noise import weighted_gram
from rrins_mj.motion.calib_schedule import axis_rotation, slew_earth_weight, slew_halves

__all__ = ["TYPICAL", "check_calibration", "fisher_information", "suggest_rotation",
           "undetermined", "weak_groups"]

#: Squared share of a parameter in the undetermined subspace above which it is named.
_SHARE = 1e-6
#: Typical size of each parameter group, SI (the errors the simulator's examples inject):
#: a bound above it means the schedule cannot tell the parameter from zero.
TYPICAL = {"accel scale": 100 * PPM, "accel misalignment": 20 * ARCSEC,
           "accel bias": 100 * UG, "accel quadratic": 10 * UG / G0**2,
           "accel lever arm": 10e-3, "time offset": 1e-3,
           "gyro scale": 100 * PPM, "gyro misalignment": 20 * ARCSEC, "gyro bias": 0.01 * DPH}


def fisher_information(geo: CalibGeometry, C_base: np.ndarray, var: np.ndarray,
                       layout: ParamLayout, encoder_sigma: float = 0.0,
                       x: np.ndarray | None = None) -> np.ndarray:
    """The Fisher information of the calibration parameters, shape (..., P, P).

    Parameters
    ----------
    geo : CalibGeometry
    C_base : ndarray, shape (..., 3, 3)
    var : ndarray, shape (..., Nz)
        White-noise variance of each reading.
    layout : ParamLayout
    encoder_sigma : float
        Encoder attitude error std per axis, rad.
    x : ndarray, shape (..., P), optional
        Where to linearise (default the ideal sensors; the information hardly depends on it).
    """
    x = np.zeros(layout.size) if x is None else x
    return weighted_gram(geo, C_base, var, encoder_sigma, calib_jacobian(x, C_base, geo, layout))


def undetermined(F: np.ndarray, names: list[str], null_tol: float = 1e-10) -> list[str]:
    """The parameters with a component in the null space of ``F`` (P, P), in order."""
    d = np.sqrt(np.abs(np.diag(F)))
    d = np.where(d > 0, d, 1.0)
    w, V = np.linalg.eigh(F / d[:, None] / d[None, :])
    null = V[:, w < null_tol * max(float(w[-1]), 1e-300)]
    share = np.sum(null**2, axis=1)
    return [name for name, s in zip(names, share, strict=True) if s > _SHARE]


def weak_groups(std: np.ndarray, layout: ParamLayout,
                typical: dict[str, float] | None = None) -> list[tuple[str, float, float]]:
    """The parameter groups whose largest bound exceeds their typical size.

    Parameters
    ----------
    std : ndarray, shape (P,)
        The bound's standard deviations, SI.
    layout : ParamLayout
    typical : dict, optional
        Group name -> typical size, SI (default :data:`TYPICAL`; the base attitude is not
        judged).

    Returns
    -------
    list of (group, largest bound, typical size)
        In the layout's order, SI.
    """
    typical = TYPICAL if typical is None else typical
    out = []
    for group, sl in layout.slices.items():
        worst = float(np.max(std[sl]))
        if group in typical and not worst <= typical[group]:
            out.append((group, worst, typical[group]))
    return out


def _first(a: np.ndarray, tail: int) -> np.ndarray:
    """The first data set's entry of a (..., *tail) array."""
    return a.reshape((-1,) + a.shape[a.ndim - tail:])[0] if a.ndim > tail else a


def _extended(geo: CalibGeometry, var: np.ndarray, n: int, axis: int, sign: float
              ) -> tuple[CalibGeometry, np.ndarray]:
    """One data set's geometry and variance with one more 90-degree turn and stop (the new
    stop's noise that of the last, the new slew's that of the last slew)."""
    E = geo.E
    a = np.eye(3)[axis]
    R = axis_rotation(a, sign * np.pi / 2)
    K, J = geo.K, geo.J
    out = dataclasses.replace(geo, E=np.concatenate([E, (E[-1] @ R)[None]]))
    stops, slews = var[:K * 2 * n], var[K * 2 * n:K * 2 * n + J * n]
    accel = var[K * 2 * n + J * n:]
    stops = np.concatenate([stops, stops[-2 * n:]])
    if J:
        T = float(geo.duration[-1])
        args = (a[None], np.array([sign * np.pi / 2]), np.array([T]))
        out = dataclasses.replace(
            out, start=np.append(geo.start, K - 1),
            rotvec=np.concatenate([geo.rotvec, sign * np.pi / 2 * a[None]]),
            weight=np.concatenate([geo.weight, slew_earth_weight(*args)]),
            duration=np.append(geo.duration, T))
        slews = np.concatenate([slews, slews[-n:]])
        if geo.accel is not None:
            more = AccelSegments.of_halves(np.array([K - 1]), slew_halves(*args))
            out = dataclasses.replace(out, accel=geo.accel.concat(more))
            accel = np.concatenate([accel, accel[-2 * n:]])
    return out, np.concatenate([stops, slews, accel])


def suggest_rotation(geo: CalibGeometry, var: np.ndarray, layout: ParamLayout,
                     C_base: np.ndarray, *, encoder_sigma: float = 0.0,
                     null_tol: float = 1e-10, max_turns: int = 3) -> tuple[str, int]:
    """Up to ``max_turns`` 90-degree turns about body axes after the last stop, chosen one
    at a time to leave the fewest parameters undetermined: their description and how many
    remain.

    Parameters
    ----------
    geo : CalibGeometry
        One data set's stops and slews.
    var : ndarray, shape (Nz,)
        Their white-noise variance.
    layout : ParamLayout
    C_base : ndarray, shape (3, 3)
    encoder_sigma, null_tol : float
    max_turns : int
    """
    names = layout.names()
    turns: list[str] = []
    left = len(names)
    for _ in range(max_turns):
        best: tuple[int, str, CalibGeometry, np.ndarray] | None = None
        for axis in range(3):
            for sign in (1.0, -1.0):
                g, v = _extended(geo, var, layout.n, axis, sign)
                F = fisher_information(g, C_base, v, layout, encoder_sigma)
                count = len(undetermined(F, names, null_tol))
                if best is None or count < best[0]:
                    best = (count, f"{'+' if sign > 0 else '-'}90° about body {'xyz'[axis]}",
                            g, v)
        assert best is not None
        left, text, geo, var = best
        turns.append(text)
        if left == 0:
            break
    how = " (with their gyro increments measured)" if geo.J else ""
    return f"turns of {', then '.join(turns)} after the last stop{how}, each with a hold", left


def check_calibration(data: CalibData, layout: ParamLayout, C_base: np.ndarray, *,
                      encoder_sigma: float = 0.0, null_tol: float = 1e-10,
                      free: np.ndarray | None = None, accel_slews: bool = False) -> None:
    """Refuse a schedule that leaves calibration parameters undetermined.

    Parameters
    ----------
    data : CalibData
        Its first data set's stops, slews and noise are checked.
    layout : ParamLayout
        The parameters to be estimated.
    C_base : ndarray, shape (3, 3)
        The (approximate) base attitude.
    encoder_sigma, null_tol : float
        As in :class:`~rrins_mj.estimation.calib.estimate.CalibOptions`.
    free : ndarray of bool, shape (P,), optional
        The parameters estimated (default all); the others are held and not checked.
    accel_slews : bool
        Whether the accelerometer increments of the slews are readings.

    Raises
    ------
    UnobservableScheduleError
        Naming the undetermined parameters and the rotation that would show them.
    """
    geo = data.geometry(accel_slews)
    var = data.variance(accel_slews)
    geo1 = dataclasses.replace(geo, E=_first(geo.E, 3), rotvec=_first(geo.rotvec, 2),
                               weight=_first(geo.weight, 3))
    F = fisher_information(geo1, C_base, var, layout, encoder_sigma)
    keep = np.ones(layout.size, bool) if free is None else np.asarray(free, bool)
    names = [m for m, k in zip(layout.names(), keep, strict=True) if k]
    missing = undetermined(F[np.ix_(keep, keep)], names, null_tol)
    if not missing:
        return
    turn, left = suggest_rotation(geo1, var, layout, C_base,
                                  encoder_sigma=encoder_sigma, null_tol=null_tol)
    shows = "all of them" if left == 0 else f"all but {left} of them"
    hint = "" if geo.J or not any(m.startswith("gyro") for m in missing) else (
        "; gyro scale factors and misalignments are seen mainly through slews: give the "
        "gyro increments of the rotations (slew_dtheta)")
    if not geo.J and any("lever arm" in m or "time offset" in m for m in missing):
        hint += ("; the accelerometers' lever arms and time offset are seen only through the "
                 "slews: give the accelerometer increments of the rotations (slew_dvel), or "
                 "fit a model without them")
    raise UnobservableScheduleError(
        f"these {geo.K} stops and {geo.J} measured slew(s) ({data.layout.n} sensors of each "
        f"kind) cannot determine {len(missing)} calibration parameter(s): "
        f"{', '.join(missing)}; {turn} would show {shows}{hint}", stops=tuple(range(geo.K)),
        reason="singular Fisher information", suggestion=turn)
