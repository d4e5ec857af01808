"""The error model of the Kalman-filter calibration: holds, correction, mechanisation, steps.

What :mod:`rrins_mj.estimation.calib.kf` filters, built in NumPy batches over every sample
(docs/method.md §11.8):

* :func:`detect_holds`: the samples at rest, from the data alone (the windowed fused rate
  within a few noise levels of the Earth rate, widened by a margin, holds shorter than a
  minimum dropped);
* :func:`correct`: the per-sensor readings with a parameter estimate taken out (the inverse of
  the forward model of :mod:`~rrins_mj.estimation.calib.model`), and their fusion into body
  vectors by the noise-weighted least squares of the estimated true axes;
* :func:`mechanise`: the attitude ``C_bn`` at every sample (held constant through a hold: the
  table does not turn; through a turn integrated from the gyros with the coning correction,
  :func:`~rrins_mj.estimation.nav.strapdown.integrate_attitude`, and the Earth's turn,
  :func:`~rrins_mj.estimation.nav.strapdown.earth_turn`) and the velocity (sculling-corrected
  increments, :func:`~rrins_mj.estimation.nav.strapdown.sculling_increments`), which is zero
  in truth all along (the IMU at the table's rotation centre);
* :func:`step_matrices`: per filter step (a run of at most ``m`` samples, all hold or all
  turn) the transition of ``[phi, dv, phi_0, theta]`` and its process noise from sums over the
  samples, and the step's measurement sums (mean readings and their Jacobians).

Conventions: ``C_bn_est = (I - [phi x]) C_bn``; ``phi' = -omega_ie x phi - C_bn d_omega_b``,
``dv' = f_n x phi + C_bn d_f_b``; ``theta`` the parameters' residual in the order of
:class:`~rrins_mj.estimation.calib.model.ParamLayout` (``base=False``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import skew
from rrins_mj.estimation.calib.model import (
    ParamLayout,
    axis_jacobian,
    misalignment_basis,
    true_axes,
)
from rrins_mj.estimation.nav.strapdown import (
    earth_turn,
    integrate_attitude,
    sculling_increments,
)

__all__ = ["Mechanisation", "StepMatrices", "check_inputs", "correct", "detect_holds",
           "frame_constraints", "mechanise", "nominal_jacobians", "run_bounds",
           "sensor_jacobian", "step_bounds", "step_matrices", "weighted_pinv"]

#: The state's navigation part: attitude error (3), velocity error (3), initial attitude (3).
NAV = 9


def run_bounds(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and end index of every run of True in a bool array (vectorised), (R,), (R,)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def weighted_pinv(H: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``(H^T R^-1 H)^-1 H^T R^-1`` with ``R = diag(sigma^2)``, shape (3, n): the fusion whose
    estimate is uncorrelated with the parity residuals."""
    Wt = H.T / sigma**2
    return np.linalg.solve(Wt @ H, Wt)


def frame_constraints(H: np.ndarray) -> np.ndarray:
    """The three linear constraints on the accelerometers' misalignment angles that fix the
    body frame, shape (3, 2n) (acting on ``(a_1, c_1, a_2, ...)``).

    A triad: accelerometer 1 defines its axis (both angles zero) and accelerometer 2 lies in
    the plane of the nominal axes 1 and 2 (its angle out of that plane zero). A redundant
    layout: the accelerometer axes' least-squares common rotation is zero (``G^T m = 0`` with
    ``G`` (2n, 3) the rows ``u_i, w_i`` of :func:`misalignment_basis`: a common rotation
    ``rho`` changes the angles by ``G rho``).
    """
    H = np.asarray(H, float)
    n = H.shape[0]
    B = misalignment_basis(H)                                   # (n, 2, 3)
    if n == 3:
        C = np.zeros((3, 2 * n))
        C[0, 0] = C[1, 1] = 1.0
        nrm = np.cross(H[0], H[1])
        k = np.cross(H[1], nrm / np.linalg.norm(nrm))
        C[2, 2:4] = B[1] @ k
        return C
    return B.reshape(2 * n, 3).T


def _window_mean(w: np.ndarray, k: int) -> np.ndarray:
    """Centred moving mean of ``w`` (N, 3) over ``k`` samples (shorter at the ends)."""
    N = len(w)
    c = np.concatenate([np.zeros((1, 3)), np.cumsum(w, axis=0)])
    lo = np.clip(np.arange(N) - k // 2, 0, N)
    hi = np.clip(lo + k, 0, N)
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


def _widen(moving: np.ndarray, r: int) -> np.ndarray:
    """Every moving sample marks its ``r`` neighbours either side moving."""
    if not r or not moving.any():
        return moving
    N = moving.size
    cm = np.concatenate([[0], np.cumsum(moving)])
    a, b = np.clip(np.arange(N) - r, 0, N), np.clip(np.arange(N) + r + 1, 0, N)
    return (cm[b] - cm[a]) > 0


def _drop_short(still: np.ndarray, t: np.ndarray, min_hold_s: float) -> np.ndarray:
    first, end = run_bounds(still)
    short = (t[np.maximum(end - 1, first)] - t[first]) < min_hold_s
    for a, b in zip(first[short], end[short], strict=True):     # per run, not per sample
        still[a:b] = False
    return still


def detect_holds(t: np.ndarray, w_b: np.ndarray, earth: Earth, *, window_s: float,
                 margin_s: float, min_hold_s: float, allowance: float,
                 refine_s: float = 1.0) -> np.ndarray:
    """Which samples are at rest, from the fused body rate alone, bool (N,).

    A sample is still when the mean fused rate over a centred window of ``window_s`` differs
    in size from the Earth rate by less than eight noise levels of that mean (the per-sample
    noise from the median absolute change between samples) plus ``allowance`` (rad/s: the
    gyro biases the prior allows). Then, per hold so found, the samples whose mean rate over
    ``refine_s`` departs from the hold's median by more than five noise levels of that mean on
    an axis are moving too (a table still settling: rates far below any bias allowance, but
    above the noise of the filter's step means). Every moving sample marks its ``margin_s``
    neighbourhood moving, and still runs shorter than ``min_hold_s`` count as moving.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample end times, s.
    w_b : ndarray, shape (N, 3)
        Fused body rate of each sample, rad/s.
    """
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(window_s / dt)))
    dw = np.diff(w_b, axis=0)
    sig = 1.4826 * np.median(np.abs(dw - np.median(dw, axis=0)), axis=0) / np.sqrt(2.0)
    thr = 8.0 * float(np.max(sig)) / np.sqrt(k) + allowance
    moving = np.abs(np.linalg.norm(_window_mean(w_b, k), axis=1) - earth.rate) > thr
    r = max(0, int(round(margin_s / dt)))
    still = _drop_short(~_widen(moving, r), t, min_hold_s)
    k1 = max(1, int(round(refine_s / dt)))
    m1 = _window_mean(w_b, k1)
    first, end = run_bounds(still)
    for a, b in zip(first, end, strict=True):                   # per hold, not per sample
        med = np.median(m1[a:b], axis=0)
        moving[a:b] |= np.any(np.abs(m1[a:b] - med) > 5.0 * sig / np.sqrt(k1), axis=1)
    return _drop_short(~_widen(moving | ~still, r), t, min_hold_s)


def step_bounds(still: np.ndarray, start: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """The filter steps from sample ``start`` on: every run of hold or turn samples cut into
    pieces of at most ``m`` samples; their first indices (M,) and whether each is a hold."""
    s = np.asarray(still[start:], bool)
    change = np.flatnonzero(np.diff(s.astype(np.int8)) != 0) + 1
    edges = np.concatenate([[0], change, [s.size]])
    firsts = [np.arange(a, b, m) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    f = np.concatenate(firsts) + start
    return f, np.asarray(still, bool)[f]


def _quad_inverse(u: np.ndarray, s: np.ndarray, b: np.ndarray, k2: np.ndarray) -> np.ndarray:
    """Invert ``u = (1 + s) x + k2 x^2 + b`` for x (two fixed-point steps, exact to
    (k2 x)^3)."""
    x = (u - b) / (1.0 + s)
    for _ in range(2):
        x = (u - b - k2 * x * x) / (1.0 + s)
    return x


def correct(u: np.ndarray, x: np.ndarray, layout: ParamLayout, H: np.ndarray, kind: str
            ) -> tuple[np.ndarray, np.ndarray]:
    """One kind's readings with the estimate ``x`` taken out, and the true axes it implies.

    Parameters
    ----------
    u : ndarray, shape (N, n)
        Per-sensor rates (rad/s) or specific forces (m/s^2).
    x : ndarray, shape (P,)
        The parameter estimate, SI.
    kind : {"accel", "gyro"}

    Returns
    -------
    corrected : ndarray, shape (N, n)
        Each sensor's input along its true axis.
    axes : ndarray, shape (n, 3)
        The true axes of the estimate.
    """
    sl = layout.slices
    s, b = x[sl[f"{kind} scale"]], x[sl[f"{kind} bias"]]
    m = x[sl[f"{kind} misalignment"]].reshape(layout.n, 2)
    k2 = x[sl["accel quadratic"]] if kind == "accel" and layout.quadratic else 0.0 * s
    return _quad_inverse(u, s, b, k2), true_axes(H, m)


def sensor_jacobian(v: np.ndarray, axes: np.ndarray, D: np.ndarray, quadratic: bool,
                    scale: np.ndarray | float = 1.0) -> np.ndarray:
    """``d reading_i / d theta_kind`` of every sensor at inputs ``v`` (..., 3), block
    diagonal, shape (..., n, Pk): columns scale (n), misalignment (2n), bias (n), quadratic
    (n, when fitted); the bias column is ``scale`` (1 for rates, dt for increments)."""
    n = axes.shape[0]
    proj = v @ axes.T                                           # (..., n)
    mis = (v @ np.transpose(D, (1, 0, 2)).reshape(3, 2 * n)).reshape(v.shape[:-1] + (n, 2))
    Pk = (5 if quadratic else 4) * n
    out = np.zeros(v.shape[:-1] + (n, Pk))
    i = np.arange(n)
    out[..., i, i] = proj
    out[..., i, n + 2 * i] = mis[..., 0]
    out[..., i, n + 2 * i + 1] = mis[..., 1]
    out[..., i, 3 * n + i] = np.broadcast_to(np.asarray(scale, float)[..., None], proj.shape)
    if quadratic:
        out[..., i, 4 * n + i] = proj**2 / np.broadcast_to(
            np.asarray(scale, float)[..., None], proj.shape)
    return out


@dataclass(frozen=True, eq=False)
class Mechanisation:
    """The nominal trajectory of one filter pass (SI; N samples from the first hold).

    Attributes
    ----------
    C_mid : ndarray, shape (N, 3, 3)
        ``C_bn`` at each sample's midpoint (mean of its ends).
    v_n : ndarray, shape (N, 3)
        Velocity at each sample's end, ENU, m/s (zero in truth).
    C_end : ndarray, shape (N, 3, 3)
        ``C_bn`` at each sample's end.
    """

    C_mid: np.ndarray
    v_n: np.ndarray
    C_end: np.ndarray


def mechanise(t: np.ndarray, dth_b: np.ndarray, dv_b: np.ndarray, still: np.ndarray,
              C0: np.ndarray, earth: Earth) -> Mechanisation:
    """Attitude and velocity of every sample (module docstring): the attitude constant in
    holds, integrated through turns (one prefix product over the log, then one composition per
    turn, not per sample)."""
    N = len(t)
    d = np.where(still[:, None], 0.0, dth_b)
    R = integrate_attitude(d)                                    # (N + 1, 3, 3), body to b0
    dt = np.r_[t[1] - t[0], np.diff(t)]
    C_end = np.empty((N, 3, 3))
    C_cur = np.asarray(C0, float)
    edges = np.concatenate([[0], np.flatnonzero(np.diff(still.astype(np.int8))) + 1, [N]])
    for a, b in zip(edges[:-1], edges[1:], strict=True):         # one composition per run
        if still[a]:
            C_end[a:b] = C_cur
            continue
        tau = t[a:b] - (t[a] - dt[a])
        C_end[a:b] = np.swapaxes(earth_turn(earth, tau), -1, -2) @ C_cur @ R[a].T \
            @ R[a + 1:b + 1]
        C_cur = C_end[b - 1]
    C_beg = np.concatenate([np.asarray(C0, float)[None], C_end[:-1]])
    u = sculling_increments(dth_b, dv_b)
    dv_n = np.einsum("nij,nj->ni", C_beg, u) - np.asarray(earth.f_n, float) * dt[:, None]
    return Mechanisation(0.5 * (C_beg + C_end), np.cumsum(dv_n, axis=0), C_end)


@dataclass(frozen=True, eq=False)
class StepMatrices:
    """Per filter step k (M of them) the sums the filter needs, SI.

    Attributes
    ----------
    Phi : ndarray, shape (M, nx, nx)
        Transition of ``[phi, dv, phi_0, theta]`` over the step.
    Q : ndarray, shape (M, nx, nx)
        Process noise (the gyros' angle and the accelerometers' velocity random walk).
    v_end : ndarray, shape (M, 3)
        Nominal velocity at the step's end (the zero-velocity measurement in holds).
    w_mean, f_mean : ndarray, shape (M, n)
        Mean corrected gyro and accelerometer readings (the zero-rotation and parity
        measurements).
    Jg, Ja : ndarray, shape (M, n, Pk)
        Mean per-sensor Jacobians of the gyro and accelerometer readings over the step.
    C_end : ndarray, shape (M, 3, 3)
        ``C_bn`` at the step's end.
    count : ndarray of int, shape (M,)
        Samples in the step.
    """

    Phi: np.ndarray
    Q: np.ndarray
    v_end: np.ndarray
    w_mean: np.ndarray
    f_mean: np.ndarray
    Jg: np.ndarray
    Ja: np.ndarray
    C_end: np.ndarray
    count: np.ndarray


def _integrand(C_mid: np.ndarray, Pf: np.ndarray, inc: np.ndarray, axes: np.ndarray,
               D: np.ndarray, dt: np.ndarray, quadratic: bool, first: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample ``C_bn P d increment / d theta_kind`` (N, 3, Pk) for body increments ``inc``
    (N, 3), and its per-step sums (M, 3, Pk); built per column group
    (:func:`sensor_jacobian`'s order), never as a dense per-sample Jacobian."""
    n = axes.shape[0]
    G = C_mid @ Pf                                               # (N, 3, n)
    proj = inc @ axes.T                                          # (N, n)
    mis = (inc @ np.transpose(D, (1, 0, 2)).reshape(3, 2 * n)).reshape(-1, n, 2)
    a = np.empty((len(G), 3, (5 if quadratic else 4) * n))
    np.multiply(G, proj[:, None, :], out=a[..., :n])
    np.multiply(G, mis[:, None, :, 0], out=a[..., n:3 * n:2])
    np.multiply(G, mis[:, None, :, 1], out=a[..., n + 1:3 * n:2])
    np.multiply(G, dt[:, None, None], out=a[..., 3 * n:4 * n])
    if quadratic:
        np.multiply(G, (proj**2 / dt[:, None])[:, None, :], out=a[..., 4 * n:])
    return a, np.add.reduceat(a, first, axis=0)


def _noise_sum(C: np.ndarray, M: np.ndarray, w: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Per-step sums of ``w_j C_j M C_j^T``, shape (steps, 3, 3)."""
    q = (C @ M) @ np.swapaxes(C, -1, -2) * w[:, None, None]
    return np.add.reduceat(q, first, axis=0)


def step_matrices(t: np.ndarray, mech: Mechanisation, xg: np.ndarray, xa: np.ndarray,
                  still: np.ndarray, first: np.ndarray, fusion: tuple[np.ndarray, np.ndarray],
                  axes: tuple[np.ndarray, np.ndarray], D: tuple[np.ndarray, np.ndarray],
                  sigma: tuple[np.ndarray, np.ndarray], layout: ParamLayout,
                  earth: Earth) -> StepMatrices:
    """The per-step sums of the module docstring (``first``: each step's first sample index
    relative to ``t``'s start; ``fusion``, ``axes``, ``D``, ``sigma``: per kind (gyro,
    accel) the fusion (3, n), the true axes (n, 3), their angle Jacobian (n, 3, 2) and the
    per-sample noise std (n,))."""
    n = layout.n
    dt = np.r_[t[1] - t[0], np.diff(t)]
    Pg_f, Pa_f = fusion
    w_b = xg @ Pg_f.T                                            # fused rates (N, 3)
    f_b = xa @ Pa_f.T
    _, F = _integrand(mech.C_mid, Pa_f, f_b * dt[:, None], axes[1], D[1], dt,
                      layout.quadratic, first)
    M = first.size
    cnt = np.diff(np.r_[first, len(t)])
    Delta = np.add.reduceat(dt, first)
    hold = still[first]
    # the gyros enter the attitude in turns only: their sums over the turn samples alone
    turn = np.flatnonzero(~still)
    A = np.zeros((M, 3, 4 * n))
    B = np.zeros((M, 3, 4 * n))
    if turn.size:
        ft = np.searchsorted(turn, first[~hold])                 # steps' starts among them
        dtt = dt[turn]
        a_g, A[~hold] = _integrand(mech.C_mid[turn], Pg_f, w_b[turn] * dtt[:, None], axes[0],
                                   D[0], dtt, False, ft)
        # B_k = sum_j (A accumulated within the step before j + a_j / 2) dt_j
        CA = np.cumsum(a_g, axis=0)
        CA_before = np.concatenate([np.zeros((1,) + CA.shape[1:]), CA])[ft]
        B[~hold] = (np.add.reduceat(CA * dtt[:, None, None], ft, axis=0)
                    - CA_before * Delta[~hold][:, None, None]
                    - 0.5 * np.add.reduceat(a_g * dtt[:, None, None], ft, axis=0))
    fx = skew(np.asarray(earth.f_n, float))
    Pa = layout.sensor_size
    ia = slice(NAV, NAV + F.shape[-1])
    ig = slice(NAV + layout.slices["gyro scale"].start, NAV + Pa)
    nx = NAV + Pa
    Phi = np.broadcast_to(np.eye(nx), (M, nx, nx)).copy()
    Wx = skew(np.asarray(earth.omega_ie_n, float))
    Phi[:, 0:3, 0:3] -= np.where(hold[:, None, None], 0.0, Wx * Delta[:, None, None])
    Phi[:, 0:3, ig] = -A
    Phi[:, 3:6, 0:3] = fx * Delta[:, None, None]
    Phi[:, 3:6, ig] = -fx @ B
    Phi[:, 3:6, ia] = F
    Mg = Pg_f @ np.diag(sigma[0] ** 2) @ Pg_f.T
    Ma = Pa_f @ np.diag(sigma[1] ** 2) @ Pa_f.T
    dt2 = dt**2
    Qp = _noise_sum(mech.C_mid, Mg, np.where(still, 0.0, dt2), first)
    Qv = _noise_sum(mech.C_mid, Ma, dt2, first)
    Q = np.zeros((M, nx, nx))
    D2 = Delta[:, None, None]
    Q[:, 0:3, 0:3] = Qp
    Q[:, 3:6, 3:6] = Qv + fx @ Qp @ fx.T * D2**2 / 3.0
    Q[:, 3:6, 0:3] = fx @ Qp * D2 * 0.5
    Q[:, 0:3, 3:6] = np.swapaxes(Q[:, 3:6, 0:3], -1, -2)
    last = np.r_[first[1:], len(t)] - 1

    def mean(x: np.ndarray) -> np.ndarray:
        return np.add.reduceat(x, first, axis=0) / cnt.reshape((-1,) + (1,) * (x.ndim - 1))

    Jg_mean = sensor_jacobian(mean(w_b), axes[0], D[0], False)
    Ja_mean = sensor_jacobian(mean(f_b), axes[1], D[1], False)
    if layout.quadratic:
        q = (f_b @ axes[1].T) ** 2
        Ja_mean = np.concatenate([Ja_mean, np.zeros(Ja_mean.shape[:-1] + (n,))], axis=-1)
        Ja_mean[:, np.arange(n), 4 * n + np.arange(n)] = mean(q)
    return StepMatrices(Phi, Q, mech.v_n[last], mean(xg), mean(xa), Jg_mean, Ja_mean,
                        mech.C_end[last], cnt)


def check_inputs(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, H: np.ndarray) -> None:
    """Refuse arrays of the wrong shape, non-finite values or times that do not increase."""
    n = H.shape[0]
    if H.ndim != 2 or H.shape[1] != 3 or n < 3 or np.linalg.matrix_rank(H) < 3:
        raise ConfigurationError(f"the nominal axes must be (n, 3) with n >= 3 spanning 3-D, "
                                 f"got shape {H.shape}")
    if t.ndim != 1 or gyro.shape != (t.size, n) or accel.shape != (t.size, n):
        raise ConfigurationError(f"times (N,) and readings (N, {n}) expected, got {t.shape}, "
                                 f"{gyro.shape}, {accel.shape}")
    if not (np.all(np.isfinite(gyro)) and np.all(np.isfinite(accel))
            and np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ConfigurationError("the readings must be finite (no dropouts) and the times "
                                 "strictly increasing")


def nominal_jacobians(H: np.ndarray, x: np.ndarray, layout: ParamLayout
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The angle Jacobians of the true axes at the estimate, gyro and accel, (n, 3, 2) each."""
    n = layout.n
    sl = layout.slices
    return (axis_jacobian(H, x[sl["gyro misalignment"]].reshape(n, 2)),
            axis_jacobian(H, x[sl["accel misalignment"]].reshape(n, 2)))
