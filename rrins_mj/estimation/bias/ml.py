"""Maximum likelihood over the biases and every stop's attitude: the solver of "joint".

Also what the other estimators and checks use it for: the restarts that find the best of
several minima and flag ambiguous bias sets (large gyro biases), the cross-check of the
per-combination estimates, and the stop attitudes that the observability check is repeated
on when the coarse attitudes of the raw means are off.
"""

from __future__ import annotations

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.frames import orthonormalize
from rrins_mj.core.geometry import SensorLayout
from rrins_mj.estimation.bias.model import (
    DEFAULT_MAX_ITER,
    coarse_dcm,
    jacobi_solve,
    measurement_model,
    rotvec_to_dcm,
)
from rrins_mj.estimation.information import attitude_jacobian, sym_inverse

__all__ = ["AMBIGUITY_GYRO_FRACTION", "AMBIGUITY_STARTS", "attitudes_after_estimate",
           "joint_ml", "joint_multistart"]


def joint_ml(f, w, std, layout: SensorLayout, earth: Earth, *, max_iter: int, tol: float,
             C0=None, b0=None) -> dict:
    """ML over [biases, per-stop attitude], batch over leading dims (start: b0, C0).

    ``f``, ``w`` (..., K, n) stop means, ``std`` (K, 2n) their noise; ``C0`` (..., K, 3, 3)
    and ``b0`` (..., 2n) the start (default: the coarse attitudes and zero biases). Returns
    ``accel``, ``gyro``, ``dcm``, ``residuals``, ``fisher`` (the reduced Fisher matrix of the
    biases), ``chi2``, ``iterations`` and ``converged``.
    """
    H, n = layout.H, layout.n
    m = np.concatenate([f, w], axis=-1)                         # (..., K, 2n)
    C = coarse_dcm(f, w, earth, layout) if C0 is None else np.array(C0, float)
    b = np.zeros(m.shape[:-2] + (2 * n,)) if b0 is None else np.array(b0, float)
    W = 1.0 / np.broadcast_to(std, m.shape) ** 2
    idx = np.arange(2 * n)
    scale = np.r_[np.full(n, earth.gravity), np.full(n, earth.rate)]
    converged = np.zeros(m.shape[:-2], bool)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (it is returned)
        r = m - measurement_model(C, earth, H) - b[..., None, :]
        A = attitude_jacobian(C, earth, H)                      # (..., K, 2n, 3)
        WA = W[..., None] * A
        N = np.swapaxes(A, -1, -2) @ WA                         # (..., K, 3, 3)
        X = np.linalg.solve(N, np.swapaxes(WA, -1, -2))         # (..., K, 3, 2n) = N^-1 (WA)^T
        Wr = W * r
        Sk = -WA @ X
        Sk[..., idx, idx] += W
        S = Sk.sum(-3)
        g = (Wr - (WA @ (X @ r[..., None]))[..., 0]).sum(-2)
        db = jacobi_solve(S, g)
        dphi = (X @ (r - db[..., None, :])[..., None])[..., 0]  # (..., K, 3)
        b = b + db
        C = rotvec_to_dcm(-dphi) @ C
        step = np.maximum(np.max(np.abs(db / scale), axis=-1),
                          np.max(np.abs(dphi), axis=(-2, -1)))
        converged = step < tol
        if np.all(converged):
            break
    r = m - measurement_model(C, earth, H) - b[..., None, :]
    A = attitude_jacobian(C, earth, H)
    WA = W[..., None] * A
    N = np.swapaxes(A, -1, -2) @ WA
    Sk = -WA @ np.linalg.solve(N, np.swapaxes(WA, -1, -2))
    Sk[..., idx, idx] += W
    S = Sk.sum(-3)
    return {"accel": b[..., :n], "gyro": b[..., n:], "dcm": C, "residuals": r, "fisher": S,
            "chi2": np.sum(W * r**2, axis=(-2, -1)), "iterations": it, "converged": converged}


#: Gyro biases above this fraction of the Earth rate make the invariant equations of a few
#: stops ambiguous (several bias sets can fit): the joint estimate is then checked by
#: restarting it from other starting points.
AMBIGUITY_GYRO_FRACTION = 0.05
#: Starting points the joint estimate is restarted from when the stops are ambiguous.
AMBIGUITY_STARTS = 32


def joint_multistart(f, w, std, layout: SensorLayout, earth: Earth, out: dict, *, max_iter: int,
                    tol: float, bound: float | None = None) -> tuple[dict, tuple | None]:
    """Restart the joint ML from other gyro biases when the biases are large.

    Returns ``(out, ambiguity)``: ``out`` replaced by a restart whose chi-square is lower (the
    first solve found a local minimum), and ``ambiguity`` None or ``(max_sigma, n_alt)`` when
    other solutions fit as well (chi-square within 9 of the best) yet differ by more than 3
    of their sigmas: the stops cannot tell such biases apart.
    """
    n = layout.n
    bg = np.asarray(out["gyro"])
    if np.max(np.abs(bg)) <= AMBIGUITY_GYRO_FRACTION * earth.rate:
        return out, None
    rng = np.random.default_rng(20261215)           # fixed: the estimator is deterministic
    S = AMBIGUITY_STARTS
    span = max(3.0 * np.max(np.abs(bg)), 2.0 * earth.rate) if bound is None else float(bound)
    b0 = np.zeros((S, 2 * n))
    b0[:, :n] = out["accel"]
    b0[:, n:] = rng.uniform(-span, span, (S, n))
    ff = np.broadcast_to(f, (S,) + f.shape)
    ww = np.broadcast_to(w, (S,) + w.shape)
    C0 = coarse_dcm(ff - b0[:, None, :n], ww - b0[:, None, n:], earth, layout)
    alt = joint_ml(ff, ww, std, layout, earth, max_iter=max_iter, tol=tol, C0=C0, b0=b0)
    chi2 = np.where(alt["converged"] & np.isfinite(alt["chi2"]), alt["chi2"], np.inf)
    best = int(np.argmin(chi2))
    if chi2[best] < float(out["chi2"]) - 1e-6 * max(1.0, float(out["chi2"])):
        out = {k: (v[best] if isinstance(v, np.ndarray) and v.shape[:1] == (S,) else v)
               for k, v in alt.items()}
    b_best = np.r_[out["accel"], out["gyro"]]
    sd = np.sqrt(np.clip(np.diag(sym_inverse(out["fisher"])), 0.0, None))
    fits = chi2 <= float(out["chi2"]) + 9.0
    if bound is not None:    # solutions outside the user's bound on the gyro biases do not count
        fits &= np.all(np.abs(alt["gyro"]) <= bound, axis=-1)
    if not np.any(fits):
        return out, None
    b_alt = np.concatenate([alt["accel"], alt["gyro"]], axis=-1)[fits]
    dev = np.max(np.abs(b_alt - b_best) / np.maximum(sd, 1e-300), axis=-1)
    far = dev > 3.0
    if np.any(far):
        return out, (float(dev.max()), int(np.count_nonzero(far)))
    return out, None


def attitudes_after_estimate(f, w, std, layout: SensorLayout, earth: Earth,
                             tol: float) -> np.ndarray | None:
    """Stop attitudes of a (restarted) joint estimate, or None when it does not converge."""
    try:
        j = joint_ml(f, w, std, layout, earth, max_iter=DEFAULT_MAX_ITER, tol=tol)
        j, _ = joint_multistart(f, w, std, layout, earth, j,
                                max_iter=DEFAULT_MAX_ITER, tol=tol)
    except np.linalg.LinAlgError:
        return None
    if not np.all(j["converged"]) or not np.all(np.isfinite(j["dcm"])):
        return None
    return orthonormalize(j["dcm"])
