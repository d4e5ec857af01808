"""The accelerometer increments through the slews: readings and Jacobian of the full model.

Each slew is cut in two at its peak rate; over each half s (from stop k, duration ``T_s``)
accelerometer i at ``r_i`` (body frame, from the gyros' centre, which the gimbal holds still),
reporting the specific force of ``tau`` before the gyros' time, integrates (docs/method.md §11)

    dv_si = (1 + s_i) h'_i . u_si + k2_i h'_i^T (M_s : f_k f_k^T) h'_i + b_i T_s,
    u_si = (W_s - tau D_s) f_k + (L_s - tau O_s) r_i,

``f_k = E_k^T C_base^T f_n`` the specific force at stop k in its body frame, ``W_s =
integral R^T dt`` (R the rotation from stop k's body frame), ``L_s = integral [w x]^2 dt +-
[w_mid x]`` the centripetal and the tangential terms (the tangential ``dw/dt x r`` integrates
to ``+-w_mid x r`` over a half, to zero over the whole slew: that is why the slew is cut),
``D_s`` and ``O_s`` the changes of ``R^T`` and ``[w x]^2`` over the half (the lag takes ``tau``
times the change of the specific force off the integral, to first order), and ``M_s[a, b, c,
d] = integral R[c, a] R[d, b] dt`` (:func:`rrins_mj.motion.calib_schedule.slew_halves`; from
the encoders, :func:`rrins_mj.estimation.calib.log_data.slew_records`). The quadratic term
leaves out the lever arm's share of the input (below 3e-6 m/s per half for 20 µg/g² and
50 mm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError

__all__ = ["AccelSegments", "accel_slew_jacobian", "accel_slew_readings"]

_MATRICES = ("weight", "force_lag", "lever", "lever_lag")


@dataclass(frozen=True, eq=False)
class AccelSegments:
    """The halves of the measured slews an accelerometer increment is read over (S of them).

    Attributes
    ----------
    start : ndarray of int, shape (S,)
        The stop each half's slew leaves (its attitude is the frame of the matrices).
    weight : ndarray, shape (S, 3, 3)
        ``W_s = integral R^T dt``, s.
    force_lag : ndarray, shape (S, 3, 3)
        ``D_s = R_end^T - R_start^T``.
    lever : ndarray, shape (S, 3, 3)
        ``L_s = integral [w x]^2 dt + [w_end x] - [w_start x]``, rad^2/s and rad/s.
    lever_lag : ndarray, shape (S, 3, 3)
        ``O_s = [w_end x]^2 - [w_start x]^2``, rad^2/s^2.
    force_weight : ndarray, shape (S, 3, 3, 3, 3)
        ``M_s``, s.
    duration : ndarray, shape (S,)
        s.
    """

    start: np.ndarray
    weight: np.ndarray
    force_lag: np.ndarray
    lever: np.ndarray
    lever_lag: np.ndarray
    force_weight: np.ndarray
    duration: np.ndarray

    def __post_init__(self) -> None:
        S = np.shape(self.start)[0] if np.ndim(self.start) == 1 else -1
        want: dict[str, tuple[int, ...]] = {"force_weight": (S, 3, 3, 3, 3), "duration": (S,)}
        for name in ("start", *_MATRICES, "force_weight", "duration"):
            a = np.asarray(getattr(self, name), dtype=int if name == "start" else float)
            shape = (S,) if name == "start" else want.get(name, (S, 3, 3))
            if S < 0 or a.shape != shape or not np.all(np.isfinite(a)):
                raise ConfigurationError(f"AccelSegments.{name} must be finite with shape "
                                         f"{shape}, got {a.shape}")
            object.__setattr__(self, name, a)

    @property
    def S(self) -> int:
        """Number of halves."""
        return int(self.start.shape[0])

    @classmethod
    def of_halves(cls, start: np.ndarray, halves: dict[str, np.ndarray]) -> AccelSegments:
        """From :func:`~rrins_mj.motion.calib_schedule.slew_halves` of slews leaving the stops
        ``start`` (J,): the two halves of each slew in turn."""
        J = np.shape(start)[0]
        kw: dict[str, Any] = {k: np.asarray(v).reshape((2 * J,) + np.shape(v)[2:])
                              for k, v in halves.items()}
        return cls(np.repeat(np.asarray(start, int), 2), **kw)

    def concat(self, other: AccelSegments) -> AccelSegments:
        """These halves, then ``other``'s."""
        names = ("start", *_MATRICES, "force_weight", "duration")
        return AccelSegments(*(np.concatenate([getattr(self, k), getattr(other, k)])
                               for k in names))


def _inputs(p: dict[str, np.ndarray], vf: np.ndarray,
            seg: AccelSegments) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u`` (..., S, n, 3), ``f_k`` (..., S, 3) and ``M_s : f_k f_k^T`` (..., S, 3, 3)."""
    fk = vf[..., seg.start, :]
    tau = p["time offset"][..., None, None, None]
    Wf = np.einsum("...sab,...sb->...sa", seg.weight - tau * seg.force_lag, fk)
    Lr = np.einsum("...sab,...nb->...sna", seg.lever - tau * seg.lever_lag,
                   p["accel lever arm"])
    N = np.einsum("sabcd,...sc,...sd->...sab", seg.force_weight, fk, fk)
    return Wf[..., :, None, :] + Lr, fk, N


def accel_slew_readings(p: dict[str, np.ndarray], Ha: np.ndarray, vf: np.ndarray,
                        seg: AccelSegments) -> np.ndarray:
    """The accelerometer increments of every half slew, m/s, shape (..., S, n).

    Parameters
    ----------
    p : dict
        The unpacked parameters (:func:`rrins_mj.estimation.calib.model.calib_readings`).
    Ha : ndarray, shape (..., n, 3)
        The accelerometers' true axes.
    vf : ndarray, shape (..., K, 3)
        The specific force at each stop, its body frame, m/s^2.
    seg : AccelSegments
    """
    u, _, N = _inputs(p, vf, seg)
    lin = np.einsum("...ni,...sni->...sn", Ha, u)
    quad = np.einsum("...na,...nb,...sab->...sn", Ha, Ha, N)
    return (1.0 + p["accel scale"][..., None, :]) * lin \
        + p["accel quadratic"][..., None, :] * quad \
        + p["accel bias"][..., None, :] * seg.duration[:, None]


def accel_slew_jacobian(p: dict[str, np.ndarray], Ha: np.ndarray, Da: np.ndarray,
                        vf: np.ndarray, Mf: np.ndarray | None,
                        seg: AccelSegments) -> dict[str, np.ndarray]:
    """The derivatives of :func:`accel_slew_readings` by parameter group, exact.

    Parameters
    ----------
    p, Ha, vf, seg
        As :func:`accel_slew_readings`.
    Da : ndarray, shape (..., n, 3, 2)
        ``d h'_i / d (a_i, c_i)`` (:func:`~rrins_mj.estimation.calib.model.axis_jacobian`).
    Mf : ndarray, shape (..., K, 3, 3) or None
        ``d f_k / d phi`` of the base attitude (None: not estimated).

    Returns
    -------
    dict
        Group -> block: ``"accel scale"``, ``"accel bias"``, ``"accel quadratic"``, ``"time
        offset"`` (..., S, n); ``"accel misalignment"`` (..., S, n, 2); ``"accel lever arm"``
        (..., S, n, 3) (by the row's own sensor's lever arm); ``"base attitude"`` (..., S, n,
        3) when ``Mf`` is given.
    """
    u, fk, N = _inputs(p, vf, seg)
    s = 1.0 + p["accel scale"][..., None, :]                               # (..., 1, n)
    k2 = p["accel quadratic"][..., None, :]
    tau = p["time offset"][..., None, None, None]
    Nh = np.einsum("...sab,...nb->...sna", N, Ha)
    out = {"accel scale": np.einsum("...ni,...sni->...sn", Ha, u),
           "accel bias": np.broadcast_to(seg.duration[:, None], u.shape[:-1]),
           "accel quadratic": np.einsum("...na,...sna->...sn", Ha, Nh)}
    out["accel misalignment"] = np.einsum("...sni,...nil->...snl",
                                          s[..., None] * u + 2.0 * k2[..., None] * Nh, Da)
    Leff = seg.lever - tau * seg.lever_lag                                 # (..., S, 3, 3)
    out["accel lever arm"] = s[..., None] * np.einsum("...sba,...nb->...sna", Leff, Ha)
    lag = np.einsum("sab,...sb->...sa", seg.force_lag, fk)[..., :, None, :] \
        + np.einsum("sab,...nb->...sna", seg.lever_lag, p["accel lever arm"])
    out["time offset"] = -s * np.einsum("...ni,...sni->...sn", Ha, lag)
    if Mf is not None:
        Mk = Mf[..., seg.start, :, :]                                      # (..., S, 3, 3)
        lin = np.einsum("...ni,...sie->...sne", Ha, (seg.weight - tau * seg.force_lag) @ Mk)
        # d (h'^T (M : f f^T) h') / d f = 2 (h' h'^T : M) f (M symmetric in (a, c) <-> (b, d))
        hMh = np.einsum("...na,...nb,sabcd,...sd->...snc", Ha, Ha, seg.force_weight, fk)
        out["base attitude"] = s[..., None] * lin + 2.0 * k2[..., None] * np.einsum(
            "...snc,...sce->...sne", hMh, Mk)
    return out
