"""Attitude conventions (docs/method.md §5) and small-angle attitude errors.

``C_bn`` maps body to navigation (ENU): ``v_n = C_bn @ v_b``.
``C_bn = Rz(-heading) @ Rx(pitch) @ Ry(roll)``: heading clockwise from north, pitch about body
x, roll about body y; the gimbal joints (outer, middle, inner) = (-heading, pitch, roll).
All functions broadcast over leading dimensions.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "ENU_AXES", "rot_x", "rot_y", "rot_z", "attitude_to_dcm", "joints_to_dcm",
    "dcm_to_attitude", "gimbal_angles", "JOINT_NAMES", "minimum_jerk", "rotate_nb_joints",
    "skew", "orthonormalize", "attitude_error",
]

#: Names of the navigation axes (East, North, Up), in the order of every ENU vector.
ENU_AXES = ("E", "N", "U")


def rot_x(angle: ArrayLike) -> np.ndarray:
    """Right-handed rotation matrix about x, shape (..., 3, 3)."""
    return _rot(angle, 0)


def rot_y(angle: ArrayLike) -> np.ndarray:
    """Right-handed rotation matrix about y, shape (..., 3, 3)."""
    return _rot(angle, 1)


def rot_z(angle: ArrayLike) -> np.ndarray:
    """Right-handed rotation matrix about z, shape (..., 3, 3)."""
    return _rot(angle, 2)


def _rot(angle: ArrayLike, axis: int) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def attitude_to_dcm(roll: ArrayLike, pitch: ArrayLike, heading: ArrayLike) -> np.ndarray:
    """Attitude angles to the body-to-ENU direction cosine matrix.

    Parameters
    ----------
    roll, pitch, heading : float or ndarray, shape (...)
        Roll (about body y), pitch (about body x), heading (clockwise from north), rad.

    Returns
    -------
    C_bn : ndarray, shape (..., 3, 3)
        ``Rz(-heading) Rx(pitch) Ry(roll)``.
    """
    return rot_z(-np.asarray(heading, dtype=float)) @ rot_x(pitch) @ rot_y(roll)


def joints_to_dcm(q0: float, q1: float, q2: float) -> np.ndarray:
    """``C_bn = Rz(q0) Rx(q1) Ry(q2)`` for one set of joint angles (outer, middle, inner), rad.

    The scalar form of :func:`attitude_to_dcm` with ``(q0, q1, q2) = (-heading, pitch, roll)``,
    written with :mod:`math` for callers that build one matrix at a time (the environment's
    model-mode step): ~10x less overhead than the array form. Floats in, (3, 3) array out.
    """
    ca, sa = math.cos(q0), math.sin(q0)
    ct, st = math.cos(q1), math.sin(q1)
    cg, sg = math.cos(q2), math.sin(q2)
    # X = Rx(q1) Ry(q2)
    x1 = (cg, 0.0, sg)
    x2 = (st * sg, ct, -st * cg)
    x3 = (-ct * sg, st, ct * cg)
    return np.array([
        [ca * x1[0] - sa * x2[0], ca * x1[1] - sa * x2[1], ca * x1[2] - sa * x2[2]],
        [sa * x1[0] + ca * x2[0], sa * x1[1] + ca * x2[1], sa * x1[2] + ca * x2[2]],
        x3,
    ])


def dcm_to_attitude(C_bn: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`attitude_to_dcm`.

    Parameters
    ----------
    C_bn : ndarray, shape (..., 3, 3)
        Body-to-ENU DCM.

    Returns
    -------
    roll, pitch, heading : ndarray, shape (...)
        rad; pitch in [-pi/2, pi/2], roll in (-pi, pi], heading in [0, 2 pi).
        At pitch = +-90 deg (gimbal lock) roll and heading are not separable; roll is set
        to 0 there.
    """
    C = np.asarray(C_bn, dtype=float)
    pitch = np.arcsin(np.clip(C[..., 2, 1], -1.0, 1.0))
    roll = np.arctan2(-C[..., 2, 0], C[..., 2, 2])
    heading = np.arctan2(C[..., 0, 1], C[..., 1, 1])
    # gimbal lock: cos(pitch) ~ 0 -> the third row is [0, +-1, 0]; take roll = 0 and read the
    # heading from the first two columns: C[:, 0] = Rz(-psi) [1, 0, 0]
    lock = np.hypot(C[..., 2, 0], C[..., 2, 2]) < 1e-9
    if np.any(lock):
        roll = np.where(lock, 0.0, roll)
        heading = np.where(lock, np.arctan2(-C[..., 1, 0], C[..., 0, 0]), heading)
    heading = np.mod(heading, 2.0 * np.pi)
    return roll, pitch, heading


def gimbal_angles(roll: ArrayLike, pitch: ArrayLike, heading: ArrayLike) -> np.ndarray:
    """Joint angles (outer, middle, inner) = (-heading, pitch, roll), rad, shape (..., 3).

    The outer joint angle is wrapped to (-pi, pi] so that the gimbal takes the short way.
    """
    outer = -np.asarray(heading, dtype=float)
    outer = np.mod(outer + np.pi, 2.0 * np.pi) - np.pi
    return np.stack(np.broadcast_arrays(outer, np.asarray(pitch, float), np.asarray(roll, float)),
                    axis=-1)


#: The gimbal's joints, outermost first (MuJoCo joint names of the model).
JOINT_NAMES = ("outer", "middle", "inner")


def minimum_jerk(s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-jerk profile on ``s`` in [0, 1] and its derivative ``dp/ds``.

    ``p = s^3 (10 - 15 s + 6 s^2)``, ``dp/ds = 30 s^2 (1 - s)^2``: rest to rest, zero rate and
    acceleration at both ends (the gimbal's slews and the modulation schedules' steps).
    """
    s = np.asarray(s, float)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s)), s**2 * (30.0 + s * (-60.0 + 30.0 * s))


def rotate_nb_joints(q: ArrayLike, v_n: ArrayLike) -> np.ndarray:
    """``C_nb v_n`` for ``C_bn = Rz(q0) Rx(q1) Ry(q2)``, element-wise (no stacks of matrices).

    Parameters
    ----------
    q : ndarray, shape (M, 3)
        Joint angles (outer, middle, inner), rad.
    v_n : ndarray, shape (3,) or (M, 3)
        Navigation-frame vectors.

    Returns
    -------
    ndarray, shape (M, 3)
        ``Ry(q2)^T Rx(q1)^T Rz(q0)^T v_n``.
    """
    q = np.asarray(q, float)
    v_n = np.asarray(v_n, float)
    c, s = np.cos(q), np.sin(q)
    x = c[:, 0] * v_n[..., 0] + s[:, 0] * v_n[..., 1]
    y = -s[:, 0] * v_n[..., 0] + c[:, 0] * v_n[..., 1]
    z = np.broadcast_to(v_n[..., 2], x.shape).astype(float)
    y, z = c[:, 1] * y + s[:, 1] * z, -s[:, 1] * y + c[:, 1] * z
    x, z = c[:, 2] * x - s[:, 2] * z, s[:, 2] * x + c[:, 2] * z
    return np.stack([x, y, z], axis=-1)


def skew(v: ArrayLike) -> np.ndarray:
    """Cross-product matrix ``[v x]``, shape (..., 3, 3), so that ``skew(a) @ b = a x b``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def orthonormalize(C: ArrayLike) -> np.ndarray:
    """Nearest rotation matrix (polar decomposition by SVD), shape (..., 3, 3)."""
    U, _, Vt = np.linalg.svd(np.asarray(C, dtype=float))
    R = U @ Vt
    det = np.linalg.det(R)
    if np.any(det < 0):
        U = U.copy()
        U[..., :, 2] *= np.sign(det)[..., None]
        R = U @ Vt
    return R


def attitude_error(dcm_est: ArrayLike, dcm_true: ArrayLike) -> np.ndarray:
    """Small-angle attitude error phi (E, N, U) in rad, defined by ``C_est = (I - [phi x]) C_true``.

    Parameters
    ----------
    dcm_est, dcm_true : ndarray, shape (..., 3, 3)
        Estimated and true ``C_bn``.

    Returns
    -------
    phi_n : ndarray, shape (..., 3)
        Rotation vector of ``(C_est C_true^T)^T``, rad, ENU; equals the small-angle phi to
        first order and is exact for any size.
    """
    from scipy.spatial.transform import Rotation  # scalar-last; only the rotvec is used

    E = np.asarray(dcm_est, float) @ np.swapaxes(np.asarray(dcm_true, float), -1, -2)
    Et = np.swapaxes(E, -1, -2)
    shape = Et.shape[:-2]
    rv = Rotation.from_matrix(orthonormalize(Et).reshape(-1, 3, 3)).as_rotvec()
    return rv.reshape(shape + (3,))
