"""The noise of the calibration readings: white noise and the encoders' attitude errors.

The reading vector (:func:`rrins_mj.estimation.calib.model.calib_readings`) carries white
noise of the stop means and of the slews' increments and, with encoders of error std
``sigma`` per axis (isotropic, independent between stops: ``E_measured = Rot(eps_k) E_k``),
the first-order effect of ``eps_k``: stop k's means move by ``-H E_k^T [(C_base^T f_n) x]
eps_k`` (the gyros' with ``omega_ie_n``), and the rotation vector of the slew from k to k + 1,
taken from the two encoder attitudes, by ``J_r^-1(r) E_{k+1}^T (eps_{k+1} - eps_k)`` (``J_r``
the right Jacobian of SO(3)), which correlates a slew's increments with its two stops. The
Earth-rate part of a slew's increment moves by ``omega_ie T eps`` (below 1e-8 rad) and is left
out. An accelerometer increment through a slew (the full model) moves with its start stop's
``eps_k`` as ``-H W_j E_k^T [(C_base^T f_n) x] eps_k`` (the stop-k specific force it
integrates, turned through the slew), its time-offset term by ``tau g eps`` (below 1e-7 m/s)
is left out; the encoder samples inside a slew enter through ``W_s`` and the centripetal
matrix and are taken as exact. :func:`readings_covariance` is the full covariance;
:func:`weighted_gram` the products ``B^T Sigma^-1 B`` the estimator needs, through the
Woodbury identity.

``sigma`` is a bound on the encoder errors, not a measurement of them: encoders better than
it (the simulator's joint angles are exact unless its gimbal table adds errors) leave the
chi-square below its degrees of freedom, distributed as ``sum_i lambda_i z_i^2`` with the
weights of :func:`exact_encoder_weights`; the verdict tests its lower tail against that, as
the bias estimator "encoder" does.
"""

from __future__ import annotations

import numpy as np

from rrins_mj.core.frames import skew
from rrins_mj.estimation.bias.verdict import residual_form_weights
from rrins_mj.estimation.calib.model import CalibGeometry

__all__ = ["encoder_factor", "exact_encoder_weights", "jr_inverse", "readings_covariance",
           "weighted_gram"]


def jr_inverse(r: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian of SO(3) at rotation vectors r (..., 3), (..., 3, 3)."""
    t = np.linalg.norm(r, axis=-1)[..., None, None]
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    c = np.where(small, 1.0 / 12.0, 1.0 / ts**2 - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    R = skew(r)
    return np.eye(3) + 0.5 * R + c * (R @ R)


def _encoder_blocks(geo: CalibGeometry,
                    C_base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The non-zero blocks of :func:`encoder_factor`: per stop its 2n readings' sensitivity
    to its own ``eps_k`` (..., K, 2n, 3), per slew ``Q_j`` (..., J, n, 3), which enters with
    + at its start stop's ``eps`` and - at the next one's, and (``geo.accel``) per half slew
    its accelerometer increments' sensitivity to its start stop's ``eps`` (..., S, n, 3)."""
    H, J = geo.H, geo.J
    Et = np.swapaxes(geo.E, -1, -2)
    fb = np.einsum("...ji,j->...i", C_base, geo.f_n)
    wb = np.einsum("...ji,j->...i", C_base, geo.omega_n)
    S = -np.concatenate([np.einsum("ni,...kij->...knj", H, Et @ skew(fb)[..., None, :, :]),
                         np.einsum("ni,...kij->...knj", H, Et @ skew(wb)[..., None, :, :])],
                        axis=-2)
    Q = np.einsum("ni,...jil->...jnl", H, jr_inverse(geo.rotvec) @ Et[..., geo.start + 1, :, :]) \
        if J else np.zeros(geo.rotvec.shape[:-2] + (0, H.shape[0], 3))
    A = None
    if geo.accel is not None:
        A = -np.einsum("ni,...sil->...snl", H, geo.accel.weight @ (
            Et[..., geo.accel.start, :, :] @ skew(fb)[..., None, :, :]))
    return S, Q, A


def encoder_factor(geo: CalibGeometry, C_base: np.ndarray) -> np.ndarray:
    """``G = d readings / d eps``: the readings' sensitivity to the stops' encoder attitude
    errors (module docstring), shape (..., Nz, 3K), eps_k in columns 3k..3k+2.

    Parameters
    ----------
    geo : CalibGeometry
    C_base : ndarray, shape (..., 3, 3)
    """
    n, K, J = geo.H.shape[0], geo.K, geo.J
    S, Q, A = _encoder_blocks(geo, C_base)
    G = np.zeros(np.broadcast_shapes(S.shape[:-3], Q.shape[:-3]) + (geo.n_readings, 3 * K))
    rows = np.arange(K)[:, None] * 2 * n + np.arange(2 * n)
    ck = 3 * np.arange(K)[:, None] + np.arange(3)
    G[..., rows[:, :, None], ck[:, None, :]] = S
    if J:
        isl = K * 2 * n + np.arange(J)[:, None] * n + np.arange(n)
        G[..., isl[:, :, None], ck[geo.start + 1][:, None, :]] = -Q
        G[..., isl[:, :, None], ck[geo.start][:, None, :]] = Q
    if A is not None and geo.accel is not None:
        ia = K * 2 * n + J * n + np.arange(geo.accel.S)[:, None] * n + np.arange(n)
        G[..., ia[:, :, None], ck[geo.accel.start][:, None, :]] = A
    return G


def readings_covariance(geo: CalibGeometry, C_base: np.ndarray, var: np.ndarray,
                        encoder_sigma: float) -> np.ndarray:
    """The covariance of the reading vector ``D + sigma^2 G G^T``, shape (..., Nz, Nz).

    Parameters
    ----------
    geo : CalibGeometry
    C_base : ndarray, shape (..., 3, 3)
    var : ndarray, shape (Nz,)
        White-noise variance of each reading (the diagonal ``D``).
    encoder_sigma : float
        Std of each stop's encoder attitude error per axis, rad.
    """
    G = encoder_factor(geo, C_base)
    S = encoder_sigma**2 * (G @ np.swapaxes(G, -1, -2))
    idx = np.arange(geo.n_readings)
    S[..., idx, idx] += var
    return S


def weighted_gram(geo: CalibGeometry, C_base: np.ndarray, var: np.ndarray, sigma: float,
                  B: np.ndarray) -> np.ndarray:
    """``B^T Sigma^-1 B`` with ``Sigma`` the readings' covariance, shape (..., m, m).

    By the Woodbury identity, ``Sigma^-1 = D^-1 - D^-1 G (I / sigma^2 + G^T D^-1 G)^-1 G^T
    D^-1``: the encoder errors are 3K unknowns against Nz readings, so this solves a 3K system
    instead of factoring Sigma (Nz x Nz).

    Parameters
    ----------
    geo : CalibGeometry
    C_base : ndarray, shape (..., 3, 3)
    var : ndarray, shape (..., Nz)
        White-noise variance of each reading (leading dimensions: schedules whose holds and
        slews differ, evaluated together).
    sigma : float
        Encoder attitude error std per axis, rad.
    B : ndarray, shape (..., Nz, m)
        E.g. the Jacobian with the residuals as one more column.
    """
    Bd = B / var[..., :, None]
    out = np.swapaxes(B, -1, -2) @ Bd
    if sigma == 0:
        return out
    C, Y = _woodbury_terms(geo, C_base, var, Bd)
    idx = np.arange(C.shape[-1])
    C[..., idx, idx] += 1.0 / sigma**2
    return out - np.swapaxes(Y, -1, -2) @ np.linalg.solve(C, Y)


def _woodbury_terms(geo: CalibGeometry, C_base: np.ndarray, var: np.ndarray,
                    Bd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``G^T D^-1 G`` (..., 3K, 3K) and ``G^T Bd`` (..., 3K, m), block by block: a stop's
    readings touch only its own eps, a slew's only its two stops' (block tridiagonal)."""
    n, K = geo.H.shape[0], geo.K
    S, Q, A = _encoder_blocks(geo, C_base)
    batch = np.broadcast_shapes(S.shape[:-3], Q.shape[:-3], var.shape[:-1], Bd.shape[:-2])
    m = Bd.shape[-1]
    C = np.zeros(batch + (K, 3, K, 3))
    Y = np.zeros(batch + (K, 3, m))
    w = 1.0 / var[..., :K * 2 * n].reshape(var.shape[:-1] + (K, 2 * n))
    St = np.swapaxes(S, -1, -2)                                    # (..., K, 3, 2n)
    Cs = (St * w[..., None, :]) @ S
    Y[...] = St @ Bd[..., :K * 2 * n, :].reshape(Bd.shape[:-2] + (K, 2 * n, m))
    for k in range(K):
        C[..., k, :, k, :] = Cs[..., k, :, :]
    if geo.J:
        u = 1.0 / var[..., K * 2 * n:(K * 2 + geo.J) * n].reshape(var.shape[:-1] + (geo.J, n))
        Qt = np.swapaxes(Q, -1, -2)                                # (..., J, 3, n)
        M = (Qt * u[..., None, :]) @ Q
        Z = Qt @ Bd[..., K * 2 * n:(K * 2 + geo.J) * n, :].reshape(Bd.shape[:-2] + (geo.J, n, m))
        for j, a in enumerate(geo.start):
            b = a + 1
            C[..., a, :, a, :] += M[..., j, :, :]
            C[..., b, :, b, :] += M[..., j, :, :]
            C[..., a, :, b, :] -= M[..., j, :, :]
            C[..., b, :, a, :] -= M[..., j, :, :]
            Y[..., a, :, :] += Z[..., j, :, :]
            Y[..., b, :, :] -= Z[..., j, :, :]
    if A is not None and geo.accel is not None and geo.accel.S:
        off, ns = K * 2 * n + geo.J * n, geo.accel.S
        u = 1.0 / var[..., off:].reshape(var.shape[:-1] + (ns, n))
        At = np.swapaxes(A, -1, -2)                                # (..., S, 3, n)
        MA = (At * u[..., None, :]) @ A
        ZA = At @ Bd[..., off:, :].reshape(Bd.shape[:-2] + (ns, n, m))
        for j, a in enumerate(geo.accel.start):
            C[..., a, :, a, :] += MA[..., j, :, :]
            Y[..., a, :, :] += ZA[..., j, :, :]
    return C.reshape(batch + (3 * K, 3 * K)), Y.reshape(batch + (3 * K, m))


def exact_encoder_weights(geo: CalibGeometry, C_base: np.ndarray, J: np.ndarray,
                          var: np.ndarray, sigma: float) -> np.ndarray:
    """Weights of the fit's chi-square when the encoders are exact (first order).

    The fit weights the readings with ``Sigma^-1``, ``Sigma = D + sigma^2 G G^T``; with exact
    encoders their noise is ``D`` alone, and the chi-square ``r^T Sigma^-1 r`` is ``sum_i
    lambda_i z_i^2`` with ``lambda_i`` the eigenvalues of ``D^1/2 M D^1/2``, ``M = Sigma^-1 -
    Sigma^-1 J F^-1 J^T Sigma^-1`` the fit's residual form (``F = J^T Sigma^-1 J``). With
    ``sigma = 0`` they are ``Nz - P`` ones.

    Parameters
    ----------
    geo : CalibGeometry
        One data set's geometry.
    C_base : ndarray, shape (3, 3)
    J : ndarray, shape (Nz, P)
        The model's Jacobian at the fit.
    var : ndarray, shape (Nz,)
        White-noise variance of each reading.
    sigma : float
        The encoder error std the fit assumed, rad.

    Returns
    -------
    ndarray, shape (Nz,)
        The weights, largest first (``P`` of them zero).
    """
    G = encoder_factor(geo, C_base)
    Gd = G / var[:, None]
    C = G.T @ Gd
    C[np.diag_indices_from(C)] += 1.0 / sigma**2
    S_inv = np.diag(1.0 / var) - Gd @ np.linalg.solve(C, Gd.T)
    return residual_form_weights(S_inv, J, np.sqrt(var))
