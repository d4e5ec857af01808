"""From a MuJoCo rollout's per-step states and sensor data to the IMU's samples (numpy only).

``sensordata[k]`` is computed at the start of step k (state ``k - 1``), ``state[k]`` at its
end; an IMU sample is the mean over ``substeps`` steps.

The gyros read the rotation that the simulated state makes in each step: MuJoCo moves every
joint linearly within a step (``q_k+1 = q_k + h v_k+1``), and the body rate of that path is
taken at the step's midpoint, ``sum_j (R_j+1..R_J)^T a_j dq_j / h`` over the joints of the
chain (base hinges, then gimbal joints; ``a_j`` their axes;
:func:`~rrins_mj.sim.physics.chain.path_rate`). Its integral over a step equals the step's
rotation to third order in h. MuJoCo's own gyro sensor gives the instantaneous rate at the
step's start, whose integral misses the rotation of a 90 deg two-axis slew by ~100 arcsec (a
first-order commutator of the joints' increments, summed over the slew). The accelerometers
are read at the steps' midpoints too (:func:`sample_means`). The Earth rate is added
analytically, in the body frame of each step's midpoint (and the base's there, on a moving
base), as the body rate is.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rrins_mj.sim.physics.chain import (
    Axes,
    base_dcm,
    base_state,
    chain_dcm,
    path_rate,
    rotate_nb,
)
from rrins_mj.sim.physics.model import ModelIndex

__all__ = ["Readout", "readout", "sample_means"]


class Readout(NamedTuple):
    """The IMU samples of a rollout (N samples of ``substeps`` steps, n sensors).

    Attributes
    ----------
    f_b, omega_b : ndarray, shape (N, n, 3)
        Mean specific force and inertial rate at each site, body axes, m/s^2 and rad/s.
    encoder : ndarray, shape (N, 3)
        Joint angles at the sample ends, rad.
    C_bn : ndarray, shape (N, 3, 3)
        True attitude at the sample ends (through the base on a moving base).
    q_seen : ndarray, shape (T, 3)
        The joint angles the sensors saw at each step (its start), rad.
    base : dict or None
        On a moving base, its true state at the sample ends
        (:func:`~rrins_mj.sim.physics.chain.base_state`).
    base_q_end : ndarray, shape (6,) or None
        The base joints at the end of the rollout (the next rollout's start).
    """

    f_b: np.ndarray
    omega_b: np.ndarray
    encoder: np.ndarray
    C_bn: np.ndarray
    q_seen: np.ndarray
    base: dict[str, np.ndarray] | None
    base_q_end: np.ndarray | None


def readout(ix: ModelIndex, state: np.ndarray, sensordata: np.ndarray, *, q_start: np.ndarray,
            base_q_start: np.ndarray | None, substeps: int, timestep: float, axes: Axes,
            omega_ie_n: np.ndarray) -> Readout:
    """Average a rollout's substep sensor data to IMU samples (module docstring).

    Parameters
    ----------
    ix : ModelIndex
        Of the model rolled out.
    state, sensordata : ndarray, shape (T, nstate), (T, nsensordata)
        The rollout's states (at the ends of the steps) and sensor data (at their starts).
    q_start : ndarray, shape (3,)
        Joint angles before the first step, rad.
    base_q_start : ndarray, shape (6,) or None
        Base joints before the first step (None: a still base).
    substeps : int
        Steps per IMU sample.
    timestep : float
        s.
    axes : three (3,) unit vectors or None
        The gimbal's joint axes (None: nominal).
    omega_ie_n : ndarray, shape (3,)
        Earth rate in n, rad/s.
    """
    k = substeps
    T = sensordata.shape[0]
    N = T // k
    q_after = state[:, ix.st_q]
    q_seen = np.empty_like(q_after)
    q_seen[0] = q_start
    q_seen[1:] = q_after[:-1]
    f_step = np.einsum("nij,tnj->tni", ix.R_bs, sensordata[:, ix.accel_idx])  # (T, n, 3)
    w_ie = omega_ie_n
    moving = base_q_start is not None and ix.st_base_q is not None
    b_seen = b_after = None
    if moving:   # the Earth rate in the base frame the base had at each step's midpoint
        b_after = state[:, ix.st_base_q]
        b_seen = np.empty_like(b_after)
        b_seen[0] = base_q_start
        b_seen[1:] = b_after[:-1]
        C_nm_mid = base_dcm(0.5 * (b_seen[: N * k] + b_after[: N * k]))
        w_ie = np.einsum("tji,j->ti", C_nm_mid, w_ie)
    # at the midpoint of each step's joint-linear path, where the body rate is taken: read at
    # the step's start, the Earth rate lags the rotation by h / 2, and a slew's increments
    # miss (h / 2) (I - R_end^T) C_nb omega_ie (~5e-8 rad per 90 deg turn at h = 1 ms)
    earth_b = rotate_nb(0.5 * (q_seen[: N * k] + q_after[: N * k]), w_ie, axes)
    rate_b = path_rate(q_seen[: N * k], q_after[: N * k], timestep, axes,
                       None if b_seen is None else b_seen[: N * k],
                       None if b_after is None else b_after[: N * k])
    f_b, omega_b = sample_means(f_step, rate_b, earth_b, k, N)
    enc = q_after[k - 1:: k][:N]
    C_bn = chain_dcm(enc, axes)
    base = None
    if moving and b_after is not None:
        ends = state[k - 1:: k][:N]
        base = base_state(ends[:, ix.st_base_q], ends[:, ix.st_base_v])
        C_bn = base["dcm_nm"] @ C_bn
    return Readout(f_b, omega_b, enc, C_bn, q_seen, base,
                   None if b_after is None else b_after[-1].copy())


def sample_means(f_step: np.ndarray, rate_b: np.ndarray, earth_b: np.ndarray, k: int,
                 N: int) -> tuple[np.ndarray, np.ndarray]:
    """IMU samples (means of ``k`` steps each) of per-step accelerometer and gyro readings.

    MuJoCo's acceleration of step k takes v_k to v_k+1, velocities that are the means of the
    position steps on either side: it is the acceleration at the step's start, in the frame
    the body had then, while the gyros read the step's rotation at its midpoint. The mean of
    two successive readings is the step's (its midpoint, second order; the last step of a
    chunk extrapolated): read at the start, a slew's turn of the specific force (g times the
    angle) left h / 2 of it, ~7 mm/s per 90 deg slew at h = 1 ms, in the integrated velocity.

    Parameters
    ----------
    f_step : ndarray, shape (T, n, 3)
        Specific force at each site at the start of each step, body axes, m/s^2.
    rate_b, earth_b : ndarray, shape (N k, 3)
        Body rate of each step (midpoint) relative to n, and the Earth rate in body axes,
        rad/s.
    k, N : int
        Steps per sample and samples (``N k <= T``).

    Returns
    -------
    f_b, omega_b : ndarray, shape (N, n, 3)
        Sample means, m/s^2 and rad/s (the same rate at every site).
    """
    T = f_step.shape[0]
    f_next = np.empty_like(f_step)
    f_next[:-1] = f_step[1:]
    f_next[-1] = 2.0 * f_step[-1] - f_step[-2] if T > 1 else f_step[-1]
    f_mid = 0.5 * (f_step + f_next)[: N * k]
    f_b = f_mid.reshape(N, k, *f_mid.shape[1:]).mean(axis=1)            # (N, n, 3)
    w = rate_b.reshape(N, k, 3).mean(axis=1) + earth_b.reshape(N, k, 3).mean(axis=1)
    return f_b, np.broadcast_to(w[:, None, :], (N, f_step.shape[1], 3)).copy()
