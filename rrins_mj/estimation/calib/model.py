"""The calibration model of single-axis sensors on a gimbal: parameters, readings, Jacobian.

Sensor i of either kind (accelerometer or gyro) with nominal unit axis ``h_i`` reads
(docs/method.md §11)

    y_i = (1 + s_i) (h'_i . v) + k2_i (h'_i . v)^2 + b_i,      h'_i = Rot(p_i) h_i,

``v`` the specific force or the inertial rate in the body frame, ``s_i`` the scale-factor
error, ``b_i`` the bias, ``k2_i`` the quadratic coefficient (accelerometers only, optional)
and ``p_i = a_i u_i + c_i w_i`` the misalignment: a rotation vector perpendicular to
``h_i`` with the two angles ``(a_i, c_i)`` about the basis vectors of :func:`misalignment_basis`
(``u_i``: the body axis least aligned with ``h_i``, made perpendicular to it; ``w_i = h_i x
u_i``). This is the simulator's reading (:mod:`rrins_mj.sensors.errors`): its misalignment is
a 3-vector per sensor whose component along ``h_i`` does not move the axis, and
:func:`rrins_mj.sensors.errors.rotate_axes` turns the axes for both.

The readings the estimator fits are, per stop k with attitude ``C_bn_k = C_base E_k``, the
means of the 2n outputs, and per measured slew j (from stop k to k + 1) the gyro increments

    dtheta_ij = (1 + s_i) h'_i . (r_j + W_j E_k^T C_base^T omega_ie_n) + b_i T_j,

``r_j`` the rotation vector of the slew from the encoders (body frame), ``W_j`` its Earth-rate
weight (:func:`rrins_mj.motion.calib_schedule.slew_earth_weight`), ``T_j`` its duration; and,
with the lever arms and the time offset estimated (``ParamLayout.lever``, the full model),
the accelerometer increments through each slew (:mod:`rrins_mj.estimation.calib.accel_slew`),
which see each accelerometer's position ``r_i`` (centripetal) and the accelerometers' time
offset ``tau``. The unknown base attitude is the small angle ``phi`` of
``C_base <- Rot(-phi) C_base``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import skew
from rrins_mj.core.units import ARCSEC, DPH, G0, PPM, UG
from rrins_mj.estimation.calib.accel_slew import (
    AccelSegments,
    accel_slew_jacobian,
    accel_slew_readings,
)
from rrins_mj.sensors.errors import SensorErrors, rotate_axes

__all__ = ["AccelSegments", "CalibGeometry", "CalibParams", "ParamLayout", "axis_jacobian",
           "calib_jacobian", "calib_readings", "misalignment_basis", "rotation_vector", "true_axes"]

#: The parameter groups of one sensor kind, in the order of the parameter vector.
_KINDS = ("accel", "gyro")


def misalignment_basis(H: np.ndarray) -> np.ndarray:
    """The two axes ``(u_i, w_i)`` perpendicular to each nominal axis, shape (n, 2, 3).

    ``u_i`` is the body axis least aligned with ``h_i`` (the first such, after rounding to
    1e-12), made perpendicular to ``h_i`` and normalised; ``w_i = h_i x u_i``, so
    ``(h_i, u_i, w_i)`` is right-handed. A misalignment angle pair ``(a, c)`` is the rotation
    vector ``a u_i + c w_i``: ``a`` tilts the axis towards ``-w_i``, ``c`` towards ``+u_i``.
    """
    H = np.asarray(H, dtype=float)
    e = np.eye(3)[np.argmin(np.round(np.abs(H), 12), axis=-1)]
    u = e - np.sum(e * H, axis=-1, keepdims=True) * H
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    return np.stack([u, np.cross(H, u)], axis=-2)


def true_axes(H: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """The sensing axes after misalignment, shape (..., n, 3).

    Parameters
    ----------
    H : ndarray, shape (n, 3)
        Nominal unit axes.
    angles : ndarray, shape (..., n, 2)
        Misalignment angles about :func:`misalignment_basis`, rad.
    """
    B = misalignment_basis(H)
    p = np.einsum("...nl,nlj->...nj", angles, B)
    return rotate_axes(np.broadcast_to(H, p.shape), p)


def axis_jacobian(H: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``d h'_i / d (a_i, c_i)``, exact, shape (..., n, 3, 2).

    ``d(Rot(p) h) = -[(Rot(p) h) x] J_l(p) dp`` with the left Jacobian of SO(3)
    ``J_l(p) = I + (1 - cos t) / t^2 [p x] + (t - sin t) / t^3 [p x]^2``, ``t = |p|``.
    """
    B = misalignment_basis(H)
    p = np.einsum("...nl,nlj->...nj", angles, B)
    t = np.linalg.norm(p, axis=-1)[..., None, None]
    small = t < 1e-6
    ts = np.where(small, 1.0, t)
    c1 = np.where(small, 0.5 - t**2 / 24.0, (1.0 - np.cos(ts)) / ts**2)
    c2 = np.where(small, 1.0 / 6.0 - t**2 / 120.0, (ts - np.sin(ts)) / ts**3)
    P = skew(p)
    Jl = np.eye(3) + c1 * P + c2 * (P @ P)
    h = rotate_axes(np.broadcast_to(H, p.shape), p)
    return -skew(h) @ Jl @ np.swapaxes(B, -1, -2)


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector of rotation matrices ``R`` (..., 3, 3) with angles below 180 deg."""
    R = np.asarray(R, dtype=float)
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    t = np.arccos(c)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                  R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.sin(t)
    k = np.where(t < 1e-6, 0.5 + t**2 / 12.0, t / (2.0 * np.where(t < 1e-6, 1.0, s)))
    return k[..., None] * v


@dataclass(frozen=True)
class ParamLayout:
    """Which parameters are estimated and where each sits in the parameter vector.

    Order: accelerometers (scale n, misalignment 2n as (a_1, c_1, a_2, ...), bias n, then
    quadratic n when ``quadratic``, then the lever arms 3n as (x_1, y_1, z_1, x_2, ...) when
    ``lever``), gyros (scale n, misalignment 2n, bias n), the accelerometers' time offset (1,
    when ``lever``), then the base attitude (3, when ``base``). SI: scale dimensionless, angles
    rad, biases m/s^2 and rad/s, quadratic s^2/m, lever arms m, time offset s.
    """

    n: int
    quadratic: bool = False
    base: bool = True
    lever: bool = False
    slices: dict[str, slice] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n, at, out = self.n, 0, {}
        sizes = [("accel scale", n), ("accel misalignment", 2 * n), ("accel bias", n)]
        if self.quadratic:
            sizes.append(("accel quadratic", n))
        if self.lever:
            sizes.append(("accel lever arm", 3 * n))
        sizes += [("gyro scale", n), ("gyro misalignment", 2 * n), ("gyro bias", n)]
        if self.lever:
            sizes.append(("time offset", 1))
        if self.base:
            sizes.append(("base attitude", 3))
        for name, size in sizes:
            out[name] = slice(at, at + size)
            at += size
        object.__setattr__(self, "slices", out)

    @property
    def size(self) -> int:
        """Number of parameters P."""
        return max(s.stop for s in self.slices.values())

    @property
    def sensor_size(self) -> int:
        """Number of sensor parameters (all but the base attitude)."""
        return self.size - (3 if self.base else 0)

    def names(self) -> list[str]:
        """One label per parameter (1-based sensors), e.g. ``"gyro 2 misalignment c"``."""
        out: list[str] = []
        for group, sl in self.slices.items():
            if group == "base attitude":
                out += [f"base attitude {a}" for a in "ENU"]
            elif group.endswith("misalignment"):
                kind = group.split()[0]
                out += [f"{kind} {i + 1} misalignment {ab}" for i in range(self.n) for ab in "ac"]
            elif group == "accel lever arm":
                out += [f"accel {i + 1} lever arm {c}" for i in range(self.n) for c in "xyz"]
            elif group == "time offset":
                out.append("accel time offset")
            else:
                kind, what = group.split(" ", 1)
                out += [f"{kind} {i + 1} {what}" for i in range(sl.stop - sl.start)]
        return out

    def edge_units(self) -> np.ndarray:
        """SI value of one edge unit per parameter (ppm, arcsec, µg, °/h, µg/g^2, mm, ms,
        arcsec)."""
        unit = {"scale": PPM, "misalignment": ARCSEC, "quadratic": UG / G0**2,
                "attitude": ARCSEC, "arm": 1e-3, "offset": 1e-3}
        out = np.empty(self.size)
        for group, sl in self.slices.items():
            what = group.split()[-1]
            out[sl] = (UG if group == "accel bias" else DPH) if what == "bias" else unit[what]
        return out


@dataclass(frozen=True, eq=False)
class CalibParams:
    """The sensor parameters of the calibration model, SI (module docstring), n sensors.

    Attributes
    ----------
    accel_scale, gyro_scale : ndarray, shape (n,)
        Scale-factor errors (100e-6 = 100 ppm).
    accel_misalignment, gyro_misalignment : ndarray, shape (n, 2)
        Misalignment angles about :func:`misalignment_basis`, rad.
    accel_bias : ndarray, shape (n,)
        m/s^2.
    gyro_bias : ndarray, shape (n,)
        rad/s.
    accel_quadratic : ndarray, shape (n,)
        ``k2``, s^2/m (output += k2 (a . h')^2).
    accel_lever_arm : ndarray, shape (n, 3), optional
        Each accelerometer's position from the gyros' centre, body frame, m (default 0).
    time_offset : float
        The accelerometers' lag behind the gyros, s (they report the specific force of
        ``time_offset`` earlier; default 0).
    """

    accel_scale: np.ndarray
    accel_misalignment: np.ndarray
    accel_bias: np.ndarray
    gyro_scale: np.ndarray
    gyro_misalignment: np.ndarray
    gyro_bias: np.ndarray
    accel_quadratic: np.ndarray
    accel_lever_arm: np.ndarray = None  # type: ignore[assignment]  # None: zeros
    time_offset: float = 0.0

    def __post_init__(self) -> None:
        n = np.shape(self.accel_scale)[0] if np.ndim(self.accel_scale) == 1 else -1
        if self.accel_lever_arm is None:
            object.__setattr__(self, "accel_lever_arm", np.zeros((max(n, 0), 3)))
        shapes = {"accel_misalignment": (n, 2), "gyro_misalignment": (n, 2),
                  "accel_lever_arm": (n, 3), "time_offset": ()}
        for f in dataclasses.fields(self):
            a = np.array(getattr(self, f.name), dtype=float)
            want = shapes.get(f.name, (n,))
            if n < 1 or a.shape != want or not np.all(np.isfinite(a)):
                raise ConfigurationError(
                    f"CalibParams.{f.name} must be finite with shape {want} (n = "
                    f"{max(n, 0)} sensors, from accel_scale), got shape {a.shape}")
            object.__setattr__(self, f.name, float(a) if f.name == "time_offset" else a)

    @classmethod
    def zeros(cls, n: int) -> CalibParams:
        """An ideal set of n sensors of each kind."""
        z = np.zeros(n)
        return cls(z, np.zeros((n, 2)), z, z, np.zeros((n, 2)), z, z)

    @classmethod
    def from_sensor_errors(cls, errors: SensorErrors, H: np.ndarray,
                           accel_quadratic: np.ndarray | None = None,
                           sites_m: np.ndarray | None = None) -> CalibParams:
        """The simulator's constant errors in this model's terms (the misalignment 3-vector's
        components on :func:`misalignment_basis`; the component along the axis is dropped;
        the time offset ``errors.accel_time_offset_s``; the lever arms ``sites_m`` (n, 3), m,
        the simulator's accelerometer sites, default 0).
        """
        B = misalignment_basis(np.asarray(H, float))
        q = np.zeros(errors.n_sensors) if accel_quadratic is None else accel_quadratic
        return cls(np.array(errors.accel_scale), np.einsum("nj,nlj->nl",
                                                           errors.accel_misalignment, B),
                   np.array(errors.accel_bias), np.array(errors.gyro_scale),
                   np.einsum("nj,nlj->nl", errors.gyro_misalignment, B),
                   np.array(errors.gyro_bias), np.asarray(q, float),
                   np.zeros((errors.n_sensors, 3)) if sites_m is None
                   else np.asarray(sites_m, float),
                   float(errors.accel_time_offset_s))

    def sensor_errors(self, H: np.ndarray, **other: object) -> SensorErrors:
        """The simulator's :class:`SensorErrors` with these constant errors (and ``other``
        fields), the quadratic coefficient included (the same convention)."""
        B = misalignment_basis(np.asarray(H, float))
        return SensorErrors(accel_scale=self.accel_scale, gyro_scale=self.gyro_scale,
                            accel_quadratic=self.accel_quadratic,
                            accel_bias=self.accel_bias, gyro_bias=self.gyro_bias,
                            accel_misalignment=np.einsum("nl,nlj->nj", self.accel_misalignment,
                                                         B),
                            gyro_misalignment=np.einsum("nl,nlj->nj", self.gyro_misalignment, B),
                            **other)  # type: ignore[arg-type]

    def vector(self, layout: ParamLayout) -> np.ndarray:
        """The sensor part of the parameter vector, shape (layout.sensor_size,)."""
        x = np.zeros(layout.size)
        sl = layout.slices
        for kind in _KINDS:
            x[sl[f"{kind} scale"]] = getattr(self, f"{kind}_scale")
            x[sl[f"{kind} misalignment"]] = getattr(self, f"{kind}_misalignment").reshape(-1)
            x[sl[f"{kind} bias"]] = getattr(self, f"{kind}_bias")
        if layout.quadratic:
            x[sl["accel quadratic"]] = self.accel_quadratic
        if layout.lever:
            x[sl["accel lever arm"]] = self.accel_lever_arm.reshape(-1)
            x[sl["time offset"]] = self.time_offset
        return x[:layout.sensor_size]

    @classmethod
    def from_vector(cls, x: np.ndarray, layout: ParamLayout) -> CalibParams:
        """Inverse of :meth:`vector` (one data set; the base attitude entries are ignored)."""
        x = np.asarray(x, dtype=float)
        sl, n = layout.slices, layout.n
        q = x[sl["accel quadratic"]] if layout.quadratic else np.zeros(n)
        arm = x[sl["accel lever arm"]].reshape(n, 3) if layout.lever else np.zeros((n, 3))
        tau = float(x[sl["time offset"]][0]) if layout.lever else 0.0
        return cls(x[sl["accel scale"]], x[sl["accel misalignment"]].reshape(n, 2),
                   x[sl["accel bias"]], x[sl["gyro scale"]],
                   x[sl["gyro misalignment"]].reshape(n, 2), x[sl["gyro bias"]], q, arm, tau)

    def to_dict(self) -> dict[str, list]:
        """The parameters in edge units: ppm, arcsec, µg, °/h and µg/g^2 (JSON-ready)."""
        return {"accel_scale_ppm": (self.accel_scale / PPM).tolist(),
                "accel_misalignment_arcsec": (self.accel_misalignment / ARCSEC).tolist(),
                "accel_bias_ug": (self.accel_bias / UG).tolist(),
                "accel_quadratic_ug_per_g2": (self.accel_quadratic * G0**2 / UG).tolist(),
                "gyro_scale_ppm": (self.gyro_scale / PPM).tolist(),
                "gyro_misalignment_arcsec": (self.gyro_misalignment / ARCSEC).tolist(),
                "gyro_bias_dph": (self.gyro_bias / DPH).tolist(),
                "accel_lever_arm_mm": (self.accel_lever_arm / 1e-3).tolist(),
                "time_offset_ms": self.time_offset / 1e-3}


@dataclass(frozen=True, eq=False)
class CalibGeometry:
    """What the readings depend on besides the parameters (SI, body frame = inner frame).

    Attributes
    ----------
    H : ndarray, shape (n, 3)
        Nominal unit sensing axes.
    f_n, omega_n : ndarray, shape (3,)
        Specific force at rest and Earth rate in the navigation frame (ENU).
    E : ndarray, shape (..., K, 3, 3)
        Each stop's attitude relative to the base, from the encoders.
    start : ndarray of int, shape (J,)
        The stop each measured slew starts from (it ends at the next one).
    rotvec : ndarray, shape (..., J, 3)
        Each slew's rotation vector from the encoders, body frame, rad.
    weight : ndarray, shape (..., J, 3, 3)
        Each slew's Earth-rate weight ``W_j``, s.
    duration : ndarray, shape (..., J)
        Each slew's duration, s (leading dimensions: one schedule per candidate, as
        :func:`weighted_gram`'s variances).
    accel : AccelSegments or None
        The half slews whose accelerometer increments are readings (after the gyros'; None:
        not read).
    """

    H: np.ndarray
    f_n: np.ndarray
    omega_n: np.ndarray
    E: np.ndarray
    start: np.ndarray
    rotvec: np.ndarray
    weight: np.ndarray
    duration: np.ndarray
    accel: AccelSegments | None = None

    @property
    def K(self) -> int:
        """Number of stops."""
        return int(self.E.shape[-3])

    @property
    def J(self) -> int:
        """Number of measured slews."""
        return int(self.start.shape[0])

    @property
    def n_readings(self) -> int:
        """Length of the reading vector: K 2n stop means, J n gyro increments, then (with
        ``accel``) S n accelerometer increments."""
        n = self.H.shape[0]
        return self.K * 2 * n + self.J * n + (0 if self.accel is None else self.accel.S * n)


def _unpack(x: np.ndarray, layout: ParamLayout) -> dict[str, np.ndarray]:
    sl, n = layout.slices, layout.n
    out = {g: x[..., s] for g, s in sl.items() if not g.endswith("misalignment")}
    for kind in _KINDS:
        out[f"{kind} misalignment"] = x[..., sl[f"{kind} misalignment"]].reshape(
            x.shape[:-1] + (n, 2))
    if not layout.quadratic:
        out["accel quadratic"] = np.zeros(x.shape[:-1] + (n,))
    if layout.lever:
        out["accel lever arm"] = x[..., sl["accel lever arm"]].reshape(x.shape[:-1] + (n, 3))
        out["time offset"] = x[..., sl["time offset"]][..., 0]
    else:
        out["accel lever arm"] = np.zeros(x.shape[:-1] + (n, 3))
        out["time offset"] = np.zeros(x.shape[:-1])
    return out


def _inputs(C_base: np.ndarray, geo: CalibGeometry) -> tuple[np.ndarray, ...]:
    """Body-frame inputs: specific force and Earth rate per stop, integrated rate per slew."""
    fb = np.einsum("...ji,j->...i", C_base, geo.f_n)            # C_base^T f_n
    wb = np.einsum("...ji,j->...i", C_base, geo.omega_n)
    Et = np.swapaxes(geo.E, -1, -2)
    vf = np.einsum("...kij,...j->...ki", Et, fb)                # (..., K, 3)
    vw = np.einsum("...kij,...j->...ki", Et, wb)
    rho = geo.rotvec + np.einsum("...jab,...jb->...ja", geo.weight, vw[..., geo.start, :])
    return vf, vw, rho


def calib_readings(x: np.ndarray, C_base: np.ndarray, geo: CalibGeometry,
                   layout: ParamLayout) -> np.ndarray:
    """The noise-free readings of the model, shape (..., K 2n + J n).

    Parameters
    ----------
    x : ndarray, shape (..., P) or (..., layout.sensor_size)
        Parameters (SI); the base-attitude entries, if any, are not used (``C_base`` is).
    C_base : ndarray, shape (..., 3, 3)
        Base attitude (base to navigation frame).
    geo : CalibGeometry
    layout : ParamLayout

    Returns
    -------
    ndarray, shape (..., K 2n + J n)
        Per stop ``[f_k (n), w_k (n)]`` (m/s^2, rad/s), then per slew the n gyro increments
        (rad), then (``geo.accel``) per half slew the n accelerometer increments (m/s).
    """
    p = _unpack(x, layout)
    Ha = true_axes(geo.H, p["accel misalignment"])
    Hg = true_axes(geo.H, p["gyro misalignment"])
    vf, vw, rho = _inputs(C_base, geo)
    xa = np.einsum("...ni,...ki->...kn", Ha, vf)
    f = (1.0 + p["accel scale"][..., None, :]) * xa + p["accel quadratic"][..., None, :] * xa**2 \
        + p["accel bias"][..., None, :]
    gs = 1.0 + p["gyro scale"][..., None, :]
    w = gs * np.einsum("...ni,...ki->...kn", Hg, vw) + p["gyro bias"][..., None, :]
    d = gs * np.einsum("...ni,...ji->...jn", Hg, rho) \
        + p["gyro bias"][..., None, :] * geo.duration[..., None]
    stops = np.concatenate([f, w], axis=-1)
    parts = [stops.reshape(stops.shape[:-2] + (-1,)), d.reshape(d.shape[:-2] + (-1,))]
    if geo.accel is not None:
        a = accel_slew_readings(p, Ha, vf, geo.accel)
        parts.append(a.reshape(a.shape[:-2] + (-1,)))
    batch = np.broadcast_shapes(*(q.shape[:-1] for q in parts))
    return np.concatenate([np.broadcast_to(q, batch + q.shape[-1:]) for q in parts], axis=-1)


def calib_jacobian(x: np.ndarray, C_base: np.ndarray, geo: CalibGeometry,
                   layout: ParamLayout) -> np.ndarray:
    """``d readings / d parameters`` of :func:`calib_readings`, exact, (..., K 2n + J n, P).

    The base-attitude columns (when ``layout.base``) are the derivative with respect to
    ``phi`` in ``C_base <- Rot(-phi) C_base``.
    """
    p = _unpack(x, layout)
    n, K, Jn = layout.n, geo.K, geo.J
    sl = layout.slices
    Ha = true_axes(geo.H, p["accel misalignment"])
    Hg = true_axes(geo.H, p["gyro misalignment"])
    Da = axis_jacobian(geo.H, p["accel misalignment"])          # (..., n, 3, 2)
    Dg = axis_jacobian(geo.H, p["gyro misalignment"])
    vf, vw, rho = _inputs(C_base, geo)
    batch = np.broadcast_shapes(x.shape[:-1], C_base.shape[:-2], geo.E.shape[:-3],
                                geo.rotvec.shape[:-2], geo.duration.shape[:-1])
    Jac = np.zeros(batch + (geo.n_readings, layout.size))
    ia = (np.arange(K)[:, None] * 2 * n + np.arange(n))         # (K, n) accel rows
    ig = ia + n
    isl = K * 2 * n + np.arange(Jn)[:, None] * n + np.arange(n)  # (J, n) slew rows
    cols = {g: np.arange(s.start, s.stop) for g, s in sl.items()}
    cm = {k: cols[f"{k} misalignment"].reshape(n, 2) for k in _KINDS}

    xa = np.einsum("...ni,...ki->...kn", Ha, vf)
    ga = 1.0 + p["accel scale"][..., None, :] + 2.0 * p["accel quadratic"][..., None, :] * xa
    Jac[..., ia, cols["accel scale"]] = xa
    Jac[..., ia, cols["accel bias"]] = 1.0
    if layout.quadratic:
        Jac[..., ia, cols["accel quadratic"]] = xa**2
    Jac[..., ia[:, :, None], cm["accel"][None]] = ga[..., None] * np.einsum(
        "...nil,...ki->...knl", Da, vf)

    gs = 1.0 + p["gyro scale"]
    Jac[..., ig, cols["gyro scale"]] = np.einsum("...ni,...ki->...kn", Hg, vw)
    Jac[..., ig, cols["gyro bias"]] = 1.0
    Jac[..., ig[:, :, None], cm["gyro"][None]] = gs[..., None, :, None] * np.einsum(
        "...nil,...ki->...knl", Dg, vw)
    if Jn:
        Jac[..., isl, cols["gyro scale"]] = np.einsum("...ni,...ji->...jn", Hg, rho)
        Jac[..., isl, cols["gyro bias"]] = geo.duration[..., None]
        Jac[..., isl[:, :, None], cm["gyro"][None]] = gs[..., None, :, None] * np.einsum(
            "...nil,...ji->...jnl", Dg, rho)
    if layout.base:
        cb = cols["base attitude"]
        Et = np.swapaxes(geo.E, -1, -2)
        Ct = np.swapaxes(C_base, -1, -2)[..., None, :, :]
        Mf = -Et @ Ct @ skew(geo.f_n)                            # dv_f/dphi (..., K, 3, 3)
        Mw = -Et @ Ct @ skew(geo.omega_n)
        Jac[..., ia[:, :, None], cb] = ga[..., None] * np.einsum("...ni,...kij->...knj", Ha, Mf)
        Jac[..., ig[:, :, None], cb] = gs[..., None, :, None] * np.einsum(
            "...ni,...kij->...knj", Hg, Mw)
        if Jn:
            Ms = geo.weight @ Mw[..., geo.start, :, :]           # (..., J, 3, 3)
            Jac[..., isl[:, :, None], cb] = gs[..., None, :, None] * np.einsum(
                "...ni,...jik->...jnk", Hg, Ms)
    if geo.accel is not None and geo.accel.S:
        Mf_k = None
        if layout.base:
            Et = np.swapaxes(geo.E, -1, -2)
            Mf_k = -Et @ np.swapaxes(C_base, -1, -2)[..., None, :, :] @ skew(geo.f_n)
        rows = K * 2 * n + Jn * n + np.arange(geo.accel.S)[:, None] * n + np.arange(n)
        _accel_slew_columns(Jac, accel_slew_jacobian(p, Ha, Da, vf, Mf_k, geo.accel),
                            rows, cols, layout)
    return Jac


def _accel_slew_columns(Jac: np.ndarray, blocks: dict[str, np.ndarray], rows: np.ndarray,
                        cols: dict[str, np.ndarray], layout: ParamLayout) -> None:
    """Put the accelerometer-increment blocks (:func:`accel_slew_jacobian`) in their rows
    (S, n) and columns of the Jacobian, in place."""
    n = layout.n
    for g in ("accel scale", "accel bias"):
        Jac[..., rows, cols[g]] = blocks[g]
    if layout.quadratic:
        Jac[..., rows, cols["accel quadratic"]] = blocks["accel quadratic"]
    Jac[..., rows[:, :, None], cols["accel misalignment"].reshape(n, 2)[None]] = \
        blocks["accel misalignment"]
    if layout.lever:
        Jac[..., rows[:, :, None], cols["accel lever arm"].reshape(n, 3)[None]] = \
            blocks["accel lever arm"]
        Jac[..., rows, cols["time offset"][0]] = blocks["time offset"]
    if layout.base:
        Jac[..., rows[:, :, None], cols["base attitude"]] = blocks["base attitude"]
