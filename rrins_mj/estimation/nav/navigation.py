"""Strapdown navigation on WGS-84 from IMU increments (docs/method.md §10): arrays in, out.

The mechanisation, for any sensor layout (the redundant sensors fused by least squares with
:func:`~.strapdown.body_increments`, or with some of them left out, :func:`fuse_increments`):

1. **Attitude relative to inertial space, at the IMU rate.** Each sample's rotation vector
   carries the two-sample coning correction (as :func:`~.strapdown.integrate_attitude`). The
   samples are cut into blocks of ``M`` (default 1 s); inside every block the quaternions are
   composed by a sequential scan over the ``M`` positions, vectorised over all the blocks of a
   chunk; the block totals are composed by a parallel prefix product
   (:func:`~.strapdown.quat_prefix_product`). No Python loop runs over samples.
2. **Velocity increments, at the IMU rate, summed per block.** Each sample's velocity
   increment, with the rotation and sculling corrections (:func:`~.strapdown.sculling_increments`),
   is rotated into the body frame at the start of its block and summed: one increment per
   block, exact to the order of the two-sample algorithms.
3. **Velocity and position, at the block rate.** The block's increment goes to the Earth-fixed
   frame through the body attitude at the block start and the Earth's turn at the block's
   mid-time, then to the local level (ENU) frame at the mid-block position. Coriolis and
   transport rate (Heun predictor-corrector on the velocity), gravity (the site's g plus the
   WGS-84 normal gravity's change with latitude and height) and the position (latitude,
   longitude, height on the WGS-84 ellipsoid, trapezoidal) are integrated at the block rate.
   The navigation frame's attitude is not integrated: it follows from the position and the
   time, ``C_bn = C_en(L, lambda) C_ie(t) C_bi(t)``, so the transport rate and the Earth rate
   act on the attitude exactly.

Error of the scheme (beyond the two-sample coning and sculling algorithms): taking the local
level frame at the block's mid-time leaves ``O((omega T)^2 / 24)`` of the block's velocity
increment (``omega`` the navigation frame's turn rate, ``T`` the block): for ``T = 1 s`` on a
stationary base ``~2e-10`` of ``g T``; the block-rate integration of the Schuler loop errs by
``O((omega_s T)^2)`` per period (``~1e-6`` relative). ``scripts/bench_navigation.py`` measures
the end-to-end figure against a solution at a 10x shorter block.

The vertical channel of a free inertial system diverges (time constant ``sqrt(R / 2g)``,
~9.5 min). ``vertical="aided"`` (the default) ties it to a known height (a barometer, or the
known height of a base at rest) by a second-order loop: ``h' = v_U - k1 (h - h_ref)``,
``v_U' = a_U - k2 (h - h_ref)``, with ``k1 = 2 zeta w0``, ``k2 = w0^2 + 2 g / R`` (the loop's
natural period ``2 pi / w0``, default 100 s, damping ``zeta`` 0.707; the ``2 g / R`` term
cancels the gravity gradient). An up accelerometer bias ``b`` then leaves ``h`` off by
``b / w0^2``. ``vertical="free"`` leaves the channel unaided.

Sample k covers ``(t_{k-1}, t_k]`` as in :mod:`.strapdown`; the solution is given at the
block boundaries, the first the start of the first interval. A trailing part block is
dropped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from rrins_mj.core.earth import C_en, Earth, normal_gravity, radii
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import ENU_AXES, attitude_error, rot_z
from rrins_mj.core.tables import html_table, require_pandas
from rrins_mj.estimation.increments import Increments
from rrins_mj.estimation.nav.strapdown import (
    BodyIncrements,
    _qmul,
    _quat_to_dcm,
    _rotvec_to_quat,
    body_increments,
    coning_rotvec,
    cross3,
    quat_prefix_product,
    sample_intervals,
    sculling_increments,
)

__all__ = ["ERROR_STATES", "VERTICAL_MODES", "NavSolution", "VerticalMode", "block_increments",
           "fuse_increments", "navigate", "position_error_n", "schuler_north_error",
           "schuler_period_s", "stationary_error_model", "stationary_error_response"]

class VerticalMode(StrEnum):
    """The vertical channel: tied to a known height by a second-order loop, or free."""

    AIDED = "aided"
    FREE = "free"


#: Choices of the vertical channel (the values of :class:`VerticalMode`).
VERTICAL_MODES = tuple(m.value for m in VerticalMode)
#: Blocks processed together in :func:`block_increments` (bounded temporaries).
_CHUNK_BLOCKS = 2000


def fuse_increments(inc: Increments | np.ndarray, dtheta: np.ndarray | None = None,
                    dvel: np.ndarray | None = None, *, axes: object = None,
                    sites_b: np.ndarray | None = None,
                    exclude: Sequence[int] = ()) -> BodyIncrements:
    """Body increments of the sensors left after ``exclude``, fused by least squares.

    Parameters
    ----------
    inc : Increments
        The per-sensor increments with their layout and accelerometer sites. The arrays
        ``t`` (N,) s, ``dtheta``, ``dvel`` (N, n) rad, m/s with ``axes`` and ``sites_b`` are
        also accepted in their place.
    exclude : sequence of int
        Sensors (both the gyro and the accelerometer of that index) left out; at least 3
        must remain and span 3-D.

    Returns
    -------
    BodyIncrements
        Of the remaining sensors (:func:`~.strapdown.body_increments`).
    """
    if not isinstance(inc, Increments):
        inc = Increments(inc, dtheta, dvel, axes, sites_b)   # type: ignore[arg-type]
    t, dtheta, dvel, sites_b = inc.times, inc.dtheta, inc.dvel, inc.sites_b
    H = inc.layout.H
    n = H.shape[0]
    drop = sorted({int(i) for i in exclude})
    if any(i < 0 or i >= n for i in drop):
        raise ConfigurationError(f"exclude = {list(exclude)}: sensor indices must be in "
                                 f"0..{n - 1}")
    keep = [i for i in range(n) if i not in drop]
    if len(keep) < 3 or np.linalg.matrix_rank(H[keep]) < 3:
        raise ConfigurationError(f"excluding {drop} leaves sensors {keep}, whose axes do not "
                                 "span 3-D: keep at least 3 non-coplanar sensors")
    sites = None if sites_b is None else np.asarray(sites_b, float)[keep]
    dth, dv = np.asarray(dtheta, float), np.asarray(dvel, float)
    if drop:     # a C-ordered copy of the kept columns (fancy indexing would give F order)
        dth = np.ascontiguousarray(dth[:, keep])
        dv = np.ascontiguousarray(dv[:, keep])
    return body_increments(Increments(t, dth, dv, H[keep], sites))


def _qrotate(q, x):
    """``C(q) x`` for scalar-first unit quaternions q (..., 4) and vectors x (..., 3)."""
    w = q[..., 0:1]
    r = q[..., 1:]
    c = cross3(r, x)
    return x + 2.0 * (w * c + cross3(r, c))


def block_increments(dtheta_b: np.ndarray, dvel_b: np.ndarray,
                     block: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-block rotation and velocity increment in the body frame at the block start.

    Parameters
    ----------
    dtheta_b, dvel_b : ndarray, shape (N, 3)
        Body angle (rad) and velocity (m/s) increments.
    block : int
        Samples per block, >= 1.

    Returns
    -------
    q_block : ndarray, shape (B, 4)
        Scalar-first quaternion of each block's rotation, ``C_b(end)^b(start)``
        (``B = N // block``).
    dv_block : ndarray, shape (B, 3)
        Each block's velocity increment in the body frame at its start, rotation and sculling
        corrected, m/s.
    """
    d_all = np.asarray(dtheta_b, float)
    v_all = np.asarray(dvel_b, float)
    M = int(block)
    if M < 1:
        raise ConfigurationError(f"block = {block!r} samples: give at least 1")
    B = d_all.shape[0] // M
    q_block = np.empty((B, 4))
    dv_block = np.empty((B, 3))
    for c0 in range(0, B, _CHUNK_BLOCKS):
        c1 = min(B, c0 + _CHUNK_BLOCKS)
        nb = c1 - c0
        s0, s1 = c0 * M, c1 * M
        # one preceding sample for the coning and sculling terms across the chunk's seam
        prev = s0 - 1 if s0 > 0 else None
        d = d_all[s0:s1]
        v = v_all[s0:s1]
        dp = d_all[prev] if prev is not None else None
        vp = v_all[prev] if prev is not None else None
        q = _rotvec_to_quat(coning_rotvec(d, dp)).reshape(nb, M, 4)
        for m in range(1, M):                     # scan over the block, vectorised over blocks
            q[:, m] = _qmul(q[:, m - 1], q[:, m])
        u = sculling_increments(d, v, dp, vp).reshape(nb, M, 3)
        # rotate each u into the block-start frame by the quaternion before its sample
        acc = u[:, 0].copy()
        if M > 1:
            acc += _qrotate(q[:, :-1], u[:, 1:]).sum(axis=1)
        dv_block[c0:c1] = acc
        q_block[c0:c1] = q[:, -1]
    return q_block, dv_block


def _vertical_gains(mode, period_s, damping, earth):
    if mode not in VERTICAL_MODES:
        raise ConfigurationError(f"vertical = {mode!r}; allowed: {VERTICAL_MODES}")
    if mode == "free":
        return 0.0, 0.0
    if not (np.isfinite(period_s) and period_s > 0 and np.isfinite(damping) and damping > 0):
        raise ConfigurationError(f"vertical_period_s = {period_s!r} and damping = "
                                 f"{damping!r} must be positive")
    w0 = 2.0 * math.pi / float(period_s)
    R_N, R_E = radii(earth.latitude)
    return 2.0 * damping * w0, w0 * w0 + 2.0 * earth.gravity / math.sqrt(R_N * R_E)


@dataclass(frozen=True, eq=False)
class NavSolution:
    """A navigation solution at the block boundaries.

    Attributes
    ----------
    t : ndarray, shape (B + 1,)
        Times, s (the log's clock; index 0 the start).
    latitude, longitude : ndarray, shape (B + 1,)
        Geodetic latitude and longitude, rad.
    height_m : ndarray, shape (B + 1,)
        Height above the WGS-84 ellipsoid, m.
    vel_n : ndarray, shape (B + 1, 3)
        Velocity over the Earth, ENU, m/s.
    C_bn : ndarray, shape (B + 1, 3, 3)
        Body to the local ENU frame at the computed position.
    block : int
        IMU samples per block.
    vertical : str
        The vertical channel's mode (:data:`VERTICAL_MODES`).
    """

    t: np.ndarray
    latitude: np.ndarray
    longitude: np.ndarray
    height_m: np.ndarray
    vel_n: np.ndarray
    C_bn: np.ndarray = field(repr=False)
    block: int = 1
    vertical: str = "aided"

    def position_error_n(self, latitude, longitude, height_m) -> np.ndarray:
        """(East, North, Up) position error against a true position, m, shape (B + 1, 3)."""
        return position_error_n(self.latitude, self.longitude, self.height_m,
                                latitude, longitude, height_m)

    def attitude_error(self, dcm_bn_true) -> np.ndarray:
        """phi (E, N, U) of the attitude against the true ``C_bn`` (B + 1, 3, 3), rad."""
        return attitude_error(self.C_bn, dcm_bn_true)

    def to_dataframe(self, position_true=None, vel_n_true=None) -> Any:
        """One row per block boundary (needs ``rrins-mj[pandas]``), and the errors against a
        truth when given.

        Parameters
        ----------
        position_true : (latitude rad, longitude rad, height m), optional
            The true position, each a float or shape (B + 1,); adds ``pos_err_n_E_m``,
            ``pos_err_n_N_m``, ``pos_err_n_U_m`` (:meth:`position_error_n`, ENU, m).
        vel_n_true : array_like, shape (3,) or (B + 1, 3), optional
            The true velocity over the Earth, ENU, m/s; adds ``vel_err_n_E_mps`` ..

        Returns
        -------
        pandas.DataFrame
            ``t_s``, ``latitude_rad``, ``longitude_rad``, ``height_m``, ``vel_n_E_mps``,
            ``vel_n_N_mps``, ``vel_n_U_mps`` (ENU), then the errors.
        """
        pd = require_pandas()
        cols: dict[str, np.ndarray] = {"t_s": self.t, "latitude_rad": self.latitude,
                                       "longitude_rad": self.longitude,
                                       "height_m": self.height_m}
        cols.update({f"vel_n_{a}_mps": self.vel_n[:, j] for j, a in enumerate(ENU_AXES)})
        if position_true is not None:
            lat, lon, h = position_true
            pe = self.position_error_n(lat, lon, h)
            cols.update({f"pos_err_n_{a}_m": pe[:, j] for j, a in enumerate(ENU_AXES)})
        if vel_n_true is not None:
            ve = self.vel_n - np.broadcast_to(np.asarray(vel_n_true, float), self.vel_n.shape)
            cols.update({f"vel_err_n_{a}_mps": ve[:, j] for j, a in enumerate(ENU_AXES)})
        df = pd.DataFrame(cols)
        df.attrs.update({"frame": "ENU", "vertical": self.vertical, "block": self.block})
        return df

    def _repr_html_(self) -> str:
        moved = self.position_error_n(self.latitude[0], self.longitude[0], self.height_m[0])[-1]
        rows = [("time", f"{self.t[0]:g} – {self.t[-1]:g}", "s"),
                ("latitude, start → end",
                 f"{math.degrees(self.latitude[0]):.7f} → {math.degrees(self.latitude[-1]):.7f}",
                 "°"),
                ("longitude, start → end",
                 f"{math.degrees(self.longitude[0]):.7f} → "
                 f"{math.degrees(self.longitude[-1]):.7f}", "°"),
                ("height, start → end", f"{self.height_m[0]:.3f} → {self.height_m[-1]:.3f}", "m"),
                ("end − start position (E, N, U)", ", ".join(f"{v:.4g}" for v in moved), "m"),
                ("end velocity (E, N, U)", ", ".join(f"{v:.4g}" for v in self.vel_n[-1]), "m/s")]
        return html_table(("quantity", "value", "unit"), rows, caption=(
            f"Navigation solution ({self.t.size - 1} blocks of {self.block} samples, vertical "
            f"{self.vertical}): no covariance, its errors are not estimated; position_error_n "
            "and attitude_error give them against a truth"))


def position_error_n(lat, lon, h, lat_true, lon_true, h_true) -> np.ndarray:
    """(East, North, Up) metres of a position error on the WGS-84 ellipsoid.

    Parameters
    ----------
    lat, lon, h : ndarray, shape (M,)
        Computed latitude, longitude (rad) and height (m).
    lat_true, lon_true, h_true : float or ndarray, shape (M,)
        The truth.

    Returns
    -------
    ndarray, shape (M, 3)
        ``(dlon (R_E + h) cos L, dlat (R_N + h), dh)``, m.
    """
    lat = np.asarray(lat, float)
    lat_t = np.broadcast_to(np.asarray(lat_true, float), lat.shape)
    h_t = np.broadcast_to(np.asarray(h_true, float), lat.shape)
    r_n, r_e = radii(np.array(lat_t))
    dlon = np.mod(np.asarray(lon, float) - lon_true + np.pi, 2 * np.pi) - np.pi
    return np.stack([dlon * (r_e + h_t) * np.cos(lat_t), (lat - lat_t) * (r_n + h_t),
                     np.asarray(h, float) - h_t], axis=-1)


def navigate(t, dtheta_b, dvel_b, *, earth: Earth, dcm_bn0, vel_n0=(0.0, 0.0, 0.0),
             position0=None, block_s: float = 1.0,
             vertical: VerticalMode | str = VerticalMode.AIDED,
             height_ref_m: float | None = None, vertical_period_s: float = 100.0,
             damping: float = 0.707) -> NavSolution:
    """Strapdown navigation from body increments (module docstring).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Interval end times, s (uniform sampling assumed within a block).
    dtheta_b, dvel_b : ndarray, shape (N, 3)
        Body angle (rad) and velocity (m/s) increments (:func:`fuse_increments`).
    earth : Earth
        The site's gravity magnitude g (at ``position0``) and Earth rate.
    dcm_bn0 : ndarray, shape (3, 3)
        Initial attitude ``C_bn`` at the start of the first interval.
    vel_n0 : (3,)
        Initial velocity over the Earth, ENU, m/s.
    position0 : (latitude rad, longitude rad, height m), optional
        Initial position; default ``(earth.latitude, 0, earth.height_m or 0)``.
    block_s : float
        Length of a block (the velocity/position update), s; rounded to whole samples.
    vertical : {"aided", "free"}
        The vertical channel (module docstring).
    height_ref_m : float, optional
        The known height of the aided channel (default: the initial height).
    vertical_period_s, damping : float
        Natural period (s) and damping of the aiding loop.

    Returns
    -------
    NavSolution
    """
    if not isinstance(earth, Earth):
        raise ConfigurationError("earth must be an rrins_mj.Earth")
    d = np.asarray(dtheta_b, float)
    v = np.asarray(dvel_b, float)
    if d.ndim != 2 or d.shape[1] != 3 or d.shape != v.shape:
        raise ConfigurationError(f"dtheta_b {d.shape} and dvel_b {v.shape} must both be (N, 3)")
    dt = sample_intervals(t)
    if dt.size != d.shape[0]:
        raise ConfigurationError(f"t has {dt.size} samples, the increments {d.shape[0]}")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(v))):
        raise ConfigurationError("the increments hold NaN or inf: remove or fill those samples")
    C0 = np.asarray(dcm_bn0, float)
    if C0.shape != (3, 3) or not np.allclose(C0 @ C0.T, np.eye(3), atol=1e-6):
        raise ConfigurationError("dcm_bn0 must be a (3, 3) rotation matrix")
    M = max(1, int(round(float(block_s) / float(np.median(dt)))))
    B = d.shape[0] // M
    if B < 1:
        raise ConfigurationError(f"the log ({d.shape[0]} samples) is shorter than one block "
                                 f"({M} samples): shorten block_s")
    k1, k2 = _vertical_gains(vertical, vertical_period_s, damping, earth)
    lat0, lon0, h0 = ((earth.latitude, 0.0, earth.height_m or 0.0) if position0 is None
                      else (float(x) for x in position0))
    h_ref = h0 if height_ref_m is None else float(height_ref_m)
    t_start = float(np.asarray(t, float)[0] - dt[0])
    T = dt[: B * M].reshape(B, M).sum(axis=1)              # block lengths, s
    tau_end = np.cumsum(T)                                 # since the start, s
    tau_mid = tau_end - 0.5 * T

    q_blk, dv_blk = block_increments(d[: B * M], v[: B * M], M)
    Q = quat_prefix_product(q_blk.copy())                  # C_b(end of block j)^b0
    C_end = _quat_to_dcm(Q)
    C_start = np.concatenate([np.eye(3)[None], C_end[:-1]])
    C_b0_i = C_en(lat0, lon0).T @ C0                     # i = the Earth frame at the start
    W = earth.rate
    dv_i = np.einsum("ij,bjk,bk->bi", C_b0_i, C_start, dv_blk)
    dv_e = np.einsum("bji,bj->bi", rot_z(W * tau_mid), dv_i)   # C_ie(tau) = Rz(-W tau)

    lat, lon, h = lat0, lon0, h0
    vE, vN, vU = (float(x) for x in np.asarray(vel_n0, float).reshape(3))
    g_site = earth.gravity
    gamma0 = normal_gravity(lat0, h0)
    out = np.empty((B + 1, 6))
    out[0] = lat, lon, h, vE, vN, vU
    sin, cos = math.sin, math.cos
    for j, (Tj, (ex, ey, ez)) in enumerate(zip(T.tolist(), dv_e.tolist(), strict=True)):
        R_N, R_E = radii(lat)
        # mid-block position (predicted)
        lat_m = lat + 0.5 * Tj * vN / (R_N + h)
        lon_m = lon + 0.5 * Tj * vE / ((R_E + h) * cos(lat))
        h_m = h + 0.5 * Tj * vU
        sL, cL, sl, cl = sin(lat_m), cos(lat_m), sin(lon_m), cos(lon_m)
        dE = -sl * ex + cl * ey
        dN = -sL * cl * ex - sL * sl * ey + cL * ez
        dU = cL * cl * ex + cL * sl * ey + sL * ez
        R_N, R_E = radii(lat_m)
        rn, re = R_N + h_m, R_E + h_m
        dh = h_m - h_ref
        g = g_site + normal_gravity(lat_m, h_m) - gamma0
        aU = -g - k2 * dh
        tL = sL / cL
        # Heun: Coriolis and transport rate at the start velocity, then at the mid velocity
        mE, mN, mU = vE, vN, vU
        for _ in range(2):
            wE = -mN / rn
            wN = 2.0 * W * cL + mE / re
            wU = 2.0 * W * sL + mE * tL / re
            cE = -(wN * mU - wU * mN)
            cN = -(wU * mE - wE * mU)
            cU = -(wE * mN - wN * mE)
            nE = vE + dE + cE * Tj
            nN = vN + dN + cN * Tj
            nU = vU + dU + (cU + aU) * Tj
            mE, mN, mU = 0.5 * (vE + nE), 0.5 * (vN + nN), 0.5 * (vU + nU)
        lat += Tj * mN / rn
        lon += Tj * mE / (re * cL)
        h += Tj * (mU - k1 * dh)
        vE, vN, vU = nE, nN, nU
        out[j + 1] = lat, lon, h, vE, vN, vU
    dcm = (C_en(out[:, 0], out[:, 1]) @ rot_z(-W * np.r_[0.0, tau_end])
           @ C_b0_i @ np.concatenate([np.eye(3)[None], C_end]))
    return NavSolution(t=t_start + np.r_[0.0, tau_end], latitude=out[:, 0], longitude=out[:, 1],
                       height_m=out[:, 2], vel_n=out[:, 3:].copy(), C_bn=dcm, block=M,
                       vertical=VerticalMode(vertical).value)


# ------------------------------------------------------------------------------ error model
#: States of :func:`stationary_error_model`: attitude (E, N, U), horizontal velocity, position.
ERROR_STATES = ("phi_E", "phi_N", "phi_U", "dv_E", "dv_N", "dlat", "dlon")


def stationary_error_model(earth: Earth, latitude: float | None = None) -> np.ndarray:
    """The linear error dynamics of the navigation on a base at rest, height aided.

    ``x = (phi_E, phi_N, phi_U, dv_E, dv_N, dL, dlambda)`` (rad, m/s, rad), with ``phi``
    defined by ``C_est = (I - [phi x]) C_true``:
    ``phi' = -omega_ie x phi + delta omega_in - C_bn eps_b``,
    ``dv' = f_n x phi + C_bn nabla_b - 2 omega_ie x dv`` (horizontal),
    ``dL' = dv_N / R_N``, ``dlambda' = dv_E / (R_E cos L)``; ``delta omega_in`` the change of
    the Earth rate (``dL``) and the transport rate (``dv``) with the errors. It holds the
    Schuler (84 min), Foucault (``omega_ie sin L``) and Earth-rate (24 h) modes.

    Parameters
    ----------
    earth : Earth
    latitude : float, optional
        rad (default ``earth.latitude``).

    Returns
    -------
    F : ndarray, shape (7, 7)
        ``x' = F x + u``.
    """
    L = earth.latitude if latitude is None else float(latitude)
    R_N, R_E = radii(L)
    W, g = earth.rate, earth.gravity
    s, c, tL = math.sin(L), math.cos(L), math.tan(L)
    F = np.zeros((7, 7))
    # -omega_ie x phi, omega_ie = (0, W c, W s)
    F[0, 1], F[0, 2] = W * s, -W * c
    F[1, 0] = -W * s
    F[2, 0] = W * c
    # delta omega_ie (dL) and delta omega_en (dv)
    F[1, 5], F[2, 5] = -W * s, W * c
    F[0, 4] = -1.0 / R_N
    F[1, 3] = 1.0 / R_E
    F[2, 3] = tL / R_E
    # dv' = f x phi - 2 omega_ie x dv, f = (0, 0, g)
    F[3, 1], F[4, 0] = -g, g
    F[3, 4], F[4, 3] = 2 * W * s, -2 * W * s
    F[5, 4] = 1.0 / R_N
    F[6, 3] = 1.0 / (R_E * c)
    return F


def stationary_error_response(t, *, earth: Earth, C_bn, accel_bias_b=(0.0, 0.0, 0.0),
                              gyro_bias_b=(0.0, 0.0, 0.0), phi0_n=(0.0, 0.0, 0.0),
                              vel0_n=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The closed-form solution of :func:`stationary_error_model` for constant sensor errors.

    ``x(t) = exp(F t) x0 + int_0^t exp(F s) ds u`` (the matrix exponential of the augmented
    system; at uniform times one exponential of the step, applied repeatedly), with ``u``
    the body-frame biases turned into the navigation frame.

    Parameters
    ----------
    t : ndarray, shape (M,)
        Times since the start, s.
    earth : Earth
    C_bn : ndarray, shape (3, 3)
        The IMU's (constant) attitude.
    accel_bias_b, gyro_bias_b : (3,)
        Body-frame accelerometer (m/s^2) and gyro (rad/s) biases.
    phi0_n : (3,)
        Initial attitude error, rad.
    vel0_n : (2,)
        Initial (East, North) velocity error, m/s.

    Returns
    -------
    pos_err_n : ndarray, shape (M, 2)
        (East, North) position error, m.
    x : ndarray, shape (M, 7)
        The states (:data:`ERROR_STATES`).
    """
    from scipy.linalg import expm

    F = stationary_error_model(earth)
    C = np.asarray(C_bn, float)
    u = np.zeros(7)
    u[:3] = -C @ np.asarray(gyro_bias_b, float)
    u[3:5] = (C @ np.asarray(accel_bias_b, float))[:2]
    A = np.zeros((8, 8))
    A[:7, :7] = F
    A[:7, 7] = u
    z0 = np.zeros(8)
    z0[:3] = phi0_n
    z0[3:5] = vel0_n
    z0[7] = 1.0
    tt = np.asarray(t, float)
    d = np.diff(tt)
    if tt.size > 2 and np.allclose(d, d[0], rtol=1e-9, atol=1e-9):
        # uniform times: one exponential of the step, then repeated products
        E = expm(A * d[0])
        z = np.empty((tt.size, 8))
        z[0] = expm(A * tt[0]) @ z0
        for k in range(1, tt.size):
            z[k] = E @ z[k - 1]
        x = z[:, :7]
    else:
        x = np.array([expm(A * ti) @ z0 for ti in tt])[:, :7]
    R_N, R_E = radii(earth.latitude)
    pos = np.stack([x[:, 6] * R_E * math.cos(earth.latitude), x[:, 5] * R_N], axis=-1)
    return pos, x


def schuler_north_error(t, accel_bias_north, earth: Earth) -> np.ndarray:
    """The textbook Schuler response to a north accelerometer bias, m (Foucault neglected).

    ``R_N dL = (nabla_N / omega_s^2) (1 - cos omega_s t)``, ``omega_s = sqrt(g / R_N)``
    (``dL = (nabla_N / g)(1 - cos omega_s t)``; period ``2 pi / omega_s`` = 84.4 min).
    """
    R_N, _ = radii(earth.latitude)
    ws = math.sqrt(earth.gravity / R_N)
    return accel_bias_north / ws**2 * (1.0 - np.cos(ws * np.asarray(t, float)))


def schuler_period_s(earth: Earth) -> float:
    """``2 pi sqrt(R_N / g)``, s."""
    R_N, _ = radii(earth.latitude)
    return 2.0 * math.pi * math.sqrt(R_N / earth.gravity)
