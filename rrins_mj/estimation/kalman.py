"""Fine alignment on a moving base: a Kalman filter (docs/method.md §9.3). Arrays in, out.

The filter runs on the errors of a nominal strapdown solution started from the inertial-frame
coarse alignment (:mod:`.inertial`): the attitude ``C_bn`` from the fused gyro increments,
the velocity and the displacement of the IMU's reference point from the fused, lever-arm
compensated accelerometer increments (:func:`~.strapdown.body_increments`). Its state is

    x = [phi (3), dv_n (3), dr_n (3), b_a (n), b_g (n)  (, psi (3) with encoders)]

the small-angle attitude error (``C_nom = (I - [phi x]) C_true``), the velocity and
displacement errors in ENU, the zero bias of *every* accelerometer and gyro (per sensor: a
redundant layout has 2n bias states), and, when the gimbal's encoders are used, the error of
the base's attitude. Its error equations (n at a fixed site, Coriolis terms of the
disturbance velocity, < 1 µg, left out):

    phi' = -[omega_ie_n x] phi - C_bn H^+ b_g
    dv'  =  [f_n x] phi + C_bn H^+ b_a
    dr'  =  dv

Measurements (one set per block of ``1 / update_hz`` s):

* zero displacement (default) or zero velocity of the IMU: the nominal displacement (or
  velocity) is the error plus the base's own motion, whose 1-sigma (per ENU axis) is the
  measurement noise: given, or measured from the coarse solution (its residual after a
  polynomial trend of degree 4, resp. 3);
* with n > 3 sensors, the parity of each kind over the block, ``V y = V b + noise``
  (``V H = 0``): the part of the per-sensor biases that no attitude can hide;
* with encoders, the base attitude ``C_nom E(q)^T`` against its start value: ``phi - psi``,
  noise the encoder error and the base's own angular motion (measured likewise).

Speed: the propagation of a block is formed for all blocks at once from per-sample arrays
(sums over the samples of ``C_bn H^+ dt``, ``[dv_n x]`` and their time-weighted forms, the
second-order terms included), so the sequential part is one small matrix recursion per
block, not per sample (300 steps for 300 s at the default 1 Hz).

What is unobservable: on a base that does not turn (sway only tilts it by degrees) the
horizontal components of ``C_bn H^+ b_a`` are indistinguishable from tilt and the east
component of ``C_bn H^+ b_g`` from heading; the up component of the gyro bias shows only
through the slow heading drift. These are the accuracy limit (§6.1): the filter's attitude
error tends to it and its covariance says so. The parity combinations ``V b`` are observable
whatever the motion; the rest of the per-sensor biases only when the IMU turns (a gimbal
schedule). :attr:`MovingAlignment.extras` ``["unobservable"]`` lists the bias directions
the data left at more than 90 % of their prior 1-sigma.
"""

from __future__ import annotations

import math

import numpy as np

from .. import paper
from ..earth import Earth
from ..exceptions import ConfigurationError
from ..frames import orthonormalize, rot_x, rot_y, rot_z, skew
from ..units import DPH
from .alignment import alignment_sensitivity
from .inertial import _check_earth, inertial_fit
from .strapdown import (
    MovingAlignment,
    attitude_std,
    body_increments,
    earth_turn,
    rotate_increments,
    rotvec_to_dcm,
)

__all__ = ["DEFAULT_BIAS_STD", "MEASUREMENTS", "default_bias_std", "estimate_white_noise",
           "kalman_align"]

#: The zero-motion measurements of the filter.
MEASUREMENTS = ("displacement", "velocity")
#: Floors of the measured disturbance: m, m/s, rad.
_FLOOR = {"displacement": 1e-3, "velocity": 1e-4, "attitude": 1e-6}


def default_bias_std(gravity: float) -> tuple[float, float]:
    """Prior 1-sigma of the sensor biases when none is given: the RMS of the paper's biases.

    Returns
    -------
    (sigma_a, sigma_g) : m/s^2 (``2.74e-4 g``) and rad/s (``0.0274 deg/h``).
    """
    acc = math.sqrt(sum(a * a for a in paper.ACCEL_BIAS_1E4G) / len(paper.ACCEL_BIAS_1E4G))
    gyr = math.sqrt(sum(a * a for a in paper.GYRO_BIAS_DPH) / len(paper.GYRO_BIAS_DPH))
    return acc * 1e-4 * gravity, gyr * DPH


#: ``default_bias_std`` at the paper's gravity, (m/s^2, rad/s).
DEFAULT_BIAS_STD = default_bias_std(paper.GRAVITY_MPS2)


def estimate_white_noise(bi) -> tuple[np.ndarray, np.ndarray, str]:
    """Per-sample white-noise std of the accelerometers and gyros, measured from the log.

    With n > 3 sensors: from the parity residuals of the rates (``V y``: no motion in them,
    equal noise assumed), which see the noise alone. With 3: from the second differences of
    each sensor's rate (``var = 6 sigma^2`` for white noise; motion below a few Hz adds
    little, vibration near the Nyquist rate adds to it).

    Returns
    -------
    sigma_f : ndarray, shape (n,), m/s^2
    sigma_w : ndarray, shape (n,), rad/s
    source : str
    """
    n = bi.layout.n
    rate_a = bi.accel_comp / bi.dt[:, None]
    rate_g = bi.gyro / bi.dt[:, None]
    if n > 3:
        V = bi.layout.V
        pa, pg = rate_a @ V.T, rate_g @ V.T
        pa = pa - pa.mean(axis=0)
        pg = pg - pg.mean(axis=0)
        sf = math.sqrt(np.mean(pa**2))
        sw = math.sqrt(np.mean(pg**2))
        return np.full(n, sf), np.full(n, sw), "measured (parity residuals of the log)"
    sf = np.std(np.diff(rate_a, 2, axis=0), axis=0) / math.sqrt(6.0)
    sw = np.std(np.diff(rate_g, 2, axis=0), axis=0) / math.sqrt(6.0)
    return sf, sw, "measured (second differences of the log's rates; motion adds to it)"


def _poly_residual_std(tau, X, degree):
    """Per-column RMS of X (M, 3) about its least-squares polynomial in tau."""
    s = tau / max(tau[-1], 1e-300)
    A = np.vander(s, degree + 1)
    coef, *_ = np.linalg.lstsq(A, X, rcond=None)
    r = X - A @ coef
    return np.sqrt(np.mean(r**2, axis=0))


def _vee_small(C):
    """Small-angle vector of ``I - [z x]`` ≈ C: z = -vee(skew part), shape (..., 3)."""
    return -0.5 * np.stack([C[..., 2, 1] - C[..., 1, 2], C[..., 0, 2] - C[..., 2, 0],
                            C[..., 1, 0] - C[..., 0, 1]], axis=-1)


def kalman_align(t, dtheta, dvel, *, earth: Earth, axes=None, sites_b=None,
                 measurement: str = "displacement", update_hz: float = 1.0,
                 disturbance=None, noise=None, bias_std=None, bias_walk=(0.0, 0.0),
                 encoder=None, encoder_std: float = 1.0 * math.pi / 180 / 3600,
                 initial=None) -> MovingAlignment:
    """Kalman-filter alignment of a log that may move (module docstring).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample (interval end) times, s.
    dtheta, dvel : ndarray, shape (N, n)
        Gyro (rad) and accelerometer (m/s) increments per sensor.
    earth : Earth
    axes : SensorLayout, name, (n, 3) array or None (tetrahedron)
    sites_b : ndarray, shape (n, 3), optional
        Accelerometer sites from the IMU's reference point, body frame, m.
    measurement : {"displacement", "velocity"}
        Zero displacement (the IMU stays where it was, within the base's motion) or zero
        velocity.
    update_hz : float
        Rate of the propagation blocks and measurement updates, Hz (>= 0.01, at most the
        sample rate).
    disturbance : float, (3,) or None
        1-sigma of the base's own displacement (m) or velocity (m/s), per ENU axis: the
        measurement noise. None: measured from the coarse solution.
    noise : (sigma_f, sigma_w) or None
        Per-sample white-noise std of the accelerometers (m/s^2) and gyros (rad/s), scalars or
        (n,). None: :func:`estimate_white_noise`.
    bias_std : (sigma_a, sigma_g) or None
        Prior 1-sigma of each bias (m/s^2, rad/s). None: :data:`DEFAULT_BIAS_STD` scaled to
        the site's gravity (the RMS of the paper's biases), stated in the result.
    bias_walk : (q_a, q_g)
        Bias random walk, m/s^2/sqrt(s) and rad/s/sqrt(s) (default 0: constant biases).
    encoder : ndarray, shape (N, 3), optional
        Gimbal encoder angles (outer, middle, inner), rad, at the sample times: the filter
        then also measures the base attitude (``C_nom Rz(q0) Rx(q1) Ry(q2)^T``), which makes
        the rotations between stops known and the biases observable.
    encoder_std : float
        1-sigma of an encoder angle, rad (default 1 arcsec); the base's own angular motion,
        measured from the data, is added.
    initial : MovingAlignment-like or (3, 3) ndarray, optional
        ``C_bn`` at the start of the first sample to start from. None: the inertial-frame
        coarse alignment of the same log.

    Returns
    -------
    MovingAlignment
        ``method = "kf"``: the attitude at the end of the last block (the last sample), its
        covariance, the histories at the block ends, and in ``extras``: the bias estimates
        (``accel_bias_mps2``, ``gyro_bias_radps``) and their 1-sigma, ``nis`` (mean
        normalised innovation squared per measurement, 1 when the model fits), the
        disturbance and noise used and where they came from, ``unobservable``.
    """
    _check_earth(earth)
    if measurement not in MEASUREMENTS:
        raise ConfigurationError(f"measurement = {measurement!r}; allowed: {MEASUREMENTS}")
    bi = body_increments(t, dtheta, dvel, axes=axes, sites_b=sites_b)
    lay = bi.layout
    n = lay.n
    N = bi.dt.size
    dt_med = float(np.median(bi.dt))
    rate = 1.0 / dt_med
    if not (isinstance(update_hz, (int, float)) and 0.01 <= update_hz <= rate * (1 + 1e-9)):
        raise ConfigurationError(f"update_hz = {update_hz!r}: give a rate in [0.01, "
                                 f"{rate:g}] Hz (the sample rate)")
    m = max(1, int(round(rate / update_hz)))
    B = N // m
    if B < 5 or bi.t[-1] - bi.t[0] < 10.0:
        raise ConfigurationError(f"the log spans {bi.t[-1] - bi.t[0]:.3g} s ({B} updates at "
                                 f"{update_hz:g} Hz): the filter needs at least 10 s and 5 "
                                 "updates")
    s0 = N - B * m
    # ---------------------------------------------------------------- nominal solution
    fit = inertial_fit(bi, earth)
    Cb, tau = fit["C_b_ib0"], fit["tau"]
    if initial is None:
        C_start = fit["M"]
        cov0 = fit["cov_delta"]
        init_note = "inertial-frame coarse alignment"
    else:
        C_start = np.asarray(getattr(initial, "dcm_start", initial), float)
        if C_start.shape != (3, 3):
            raise ConfigurationError("initial must be a (3, 3) C_bn at the start of the log")
        C_start = orthonormalize(C_start)
        cov0 = np.zeros((3, 3))
        init_note = "given"
    R_e = earth_turn(earth, tau)                                  # C_n^i0 at the boundaries
    C_nom = np.swapaxes(R_e, -1, -2) @ (C_start @ Cb)     # (N + 1, 3, 3), orthonormal
    dv_n = rotate_increments(C_nom, bi.dtheta_b, bi.dvel_b)       # (N, 3)
    g_n = earth.g_n
    dt = bi.dt
    # velocity and displacement from boundary s0 on
    V = np.zeros((N + 1, 3))
    np.cumsum(dv_n[s0:] + g_n * dt[s0:, None], axis=0, out=V[s0 + 1:])
    Rr = np.zeros((N + 1, 3))
    np.cumsum(0.5 * (V[s0 + 1:] + V[s0:-1]) * dt[s0:, None], axis=0, out=Rr[s0 + 1:])
    ends = s0 + m * np.arange(1, B + 1)                           # boundary index of each block
    t_end = np.r_[bi.t[0] - bi.dt[0], bi.t][ends]
    # ---------------------------------------------------------------- noise and disturbance
    if noise is None:
        sf, sw, noise_src = estimate_white_noise(bi)
    else:
        sf, sw = (np.broadcast_to(np.asarray(x, float), (n,)).copy() for x in noise)
        noise_src = "given"
    if not (np.all(np.isfinite(sf)) and np.all(np.isfinite(sw)) and np.all(sf >= 0)
            and np.all(sw >= 0)):
        raise ConfigurationError("noise must hold finite per-sample stds >= 0")
    # floors (0.1 µg, 2e-5 deg/h per sample) keep an ideal, noise-free log well posed
    sf = np.maximum(sf, 1e-6)
    sw = np.maximum(sw, 1e-10)
    if bias_std is None:
        ba, bg = default_bias_std(earth.gravity)
        bias_src = (f"assumed: {ba / (1e-6 * earth.gravity):.0f} µg and {bg / DPH:.4g} deg/h "
                    "(RMS of the paper's biases)")
    else:
        ba, bg = bias_std
        bias_src = "given"
    ba = np.broadcast_to(np.asarray(ba, float), (n,))
    bg = np.broadcast_to(np.asarray(bg, float), (n,))
    if not (np.all(ba > 0) and np.all(bg > 0) and np.all(np.isfinite(ba))
            and np.all(np.isfinite(bg))):
        raise ConfigurationError("bias_std must hold finite stds > 0 (m/s^2, rad/s)")
    zsel = Rr if measurement == "displacement" else V
    tau_e = t_end - t_end[0]
    if disturbance is None:
        sd = _poly_residual_std(tau_e, zsel[ends], 4 if measurement == "displacement" else 3)
        sd = np.maximum(sd, _FLOOR[measurement])
        dist_src = "measured (coarse solution about its polynomial trend)"
    else:
        sd = np.broadcast_to(np.asarray(disturbance, float), (3,)).copy()
        if not (np.all(np.isfinite(sd)) and np.all(sd > 0)):
            raise ConfigurationError("disturbance must be > 0 (m or m/s per ENU axis)")
        dist_src = "given"
    if measurement == "displacement":
        sv = np.maximum(_poly_residual_std(tau_e, V[ends], 3), _FLOOR["velocity"])
        sr = sd
    else:
        sv, sr = sd, np.full(3, 1.0)
    use_enc = encoder is not None
    if use_enc:
        q = np.asarray(encoder, float)
        if q.shape != (N, 3) or not np.all(np.isfinite(q)):
            raise ConfigurationError(f"encoder must be ({N}, 3) finite angles in rad")
        q_end = q[ends - 1]
        E = rot_z(q_end[:, 0]) @ rot_x(q_end[:, 1]) @ rot_y(q_end[:, 2])
        base = C_nom[ends] @ np.swapaxes(E, -1, -2)
        z_att = _vee_small(base @ base[0].T)                     # phi - psi (psi vs block 0)
        s_base = np.maximum(_poly_residual_std(tau_e, z_att, 2), _FLOOR["attitude"])
        s_att = np.sqrt(s_base**2 + encoder_std**2)
    # ---------------------------------------------------------------- block matrices
    nb = 2 * n
    nx = 9 + nb + (3 if use_enc else 0)
    ia, ig = slice(9, 9 + n), slice(9 + n, 9 + nb)
    P = lay.pinv
    sl = slice(s0, N)
    Cm = 0.5 * (C_nom[s0:-1] + C_nom[s0 + 1:])                      # (Nk, 3, 3) mid-interval
    dts = dt[sl]
    CP = Cm @ P                                                    # (Nk, 3, n)
    Gs = (CP * dts[:, None, None]).reshape(B, m, 3, n)             # C H^+ dt
    Xs = skew(dv_n[sl]).reshape(B, m, 3, 3)                        # [dv_n x]
    dtb = dts.reshape(B, m)
    rho = np.cumsum(dtb[:, ::-1], axis=1)[:, ::-1] - 0.5 * dtb     # time left to block end
    Gc = np.cumsum(Gs, axis=1) - 0.5 * Gs                          # phi's bias response so far
    XG = Xs @ Gc
    Delta = dtb.sum(axis=1)
    Phi = np.zeros((B, nx, nx))
    Phi[:, range(nx), range(nx)] = 1.0
    Phi[:, 0:3, 0:3] = rotvec_to_dcm(-np.multiply.outer(Delta, earth.omega_ie_n))
    Phi[:, 0:3, ig] = -Gs.sum(axis=1)
    Phi[:, 3:6, 0:3] = Xs.sum(axis=1)
    Phi[:, 3:6, ia] = Gs.sum(axis=1)
    Phi[:, 3:6, ig] = -XG.sum(axis=1)
    Phi[:, 6:9, 0:3] = np.einsum("bm,bmij->bij", rho, Xs)
    Phi[:, 6:9, 3:6] = Delta[:, None, None] * np.eye(3)
    Phi[:, 6:9, ia] = np.einsum("bm,bmij->bij", rho, Gs)
    Phi[:, 6:9, ig] = -np.einsum("bm,bmij->bij", rho, XG)
    # process noise: white noise through C H^+ (sample by sample), bias random walk
    Ma = (P * sf**2) @ P.T
    Mg = (P * sw**2) @ P.T
    CmT = np.swapaxes(Cm, -1, -2)
    CMa = (Cm @ Ma @ CmT).reshape(B, m, 3, 3)
    CMg = (Cm @ Mg @ CmT).reshape(B, m, 3, 3)
    w2 = (dtb**2)[..., None, None]
    Qd = np.zeros((B, nx, nx))
    Qd[:, 0:3, 0:3] = (CMg * w2).sum(axis=1)
    Qv = CMa * w2
    Qd[:, 3:6, 3:6] = Qv.sum(axis=1)
    Qd[:, 6:9, 6:9] = np.einsum("bm,bmij->bij", rho**2, Qv)
    Qrv = np.einsum("bm,bmij->bij", rho, Qv)
    Qd[:, 6:9, 3:6] = Qrv
    Qd[:, 3:6, 6:9] = np.swapaxes(Qrv, -1, -2)
    qa, qg = bias_walk
    Qd[:, ia, ia] += np.eye(n) * (float(qa) ** 2) * Delta[:, None, None]
    Qd[:, ig, ig] += np.eye(n) * (float(qg) ** 2) * Delta[:, None, None]
    # ---------------------------------------------------------------- measurements
    rows, zs, Rs = [], [], []
    Hm = np.zeros((3, nx))
    if measurement == "displacement":
        Hm[:, 6:9] = np.eye(3)
    else:
        Hm[:, 3:6] = np.eye(3)
    rows.append(Hm)
    zs.append(zsel[ends])
    Rs.append(np.diag(sd**2))
    names = [f"{measurement} {a}" for a in "ENU"]
    if n > 3:
        Vp = lay.V
        acc_rate = (bi.accel_comp[sl] / dts[:, None]).reshape(B, m, n).mean(axis=1)
        gyr_rate = (bi.gyro[sl] / dts[:, None]).reshape(B, m, n).mean(axis=1)
        for kind, Y, s, cols in (("accel", acc_rate, sf, ia), ("gyro", gyr_rate, sw, ig)):
            Hp = np.zeros((n - 3, nx))
            Hp[:, cols] = Vp
            rows.append(Hp)
            zs.append(Y @ Vp.T)
            Rs.append((Vp * s**2) @ Vp.T / m + 1e-30 * np.eye(n - 3))
            names += [f"{kind} parity {i + 1}" for i in range(n - 3)]
    if use_enc:
        He = np.zeros((3, nx))
        He[:, 0:3] = np.eye(3)
        He[:, 9 + nb:] = -np.eye(3)
        rows.append(He)
        zs.append(z_att)
        Rs.append(np.diag(s_att**2))
        names += [f"base attitude {a}" for a in "ENU"]
    Hm = np.concatenate(rows)
    Z = np.concatenate(zs, axis=1)                                 # (B, nz)
    nz = Hm.shape[0]
    Rm = np.zeros((nz, nz))
    o = 0
    for Rb in Rs:
        k = Rb.shape[0]
        Rm[o:o + k, o:o + k] = Rb
        o += k
    # ---------------------------------------------------------------- prior
    # the coarse attitude's error is the disturbance part (its fit's covariance, 3x, floored)
    # plus the biases' part J b (docs/method.md §6.1), correlated with the bias states
    floor_phi = np.array([2e-5, 2e-5, 2e-4])                       # rad: 4", 4", 41"
    Pb0 = np.r_[ba**2, bg**2]
    P0m = np.zeros((nx, nx))
    P0m[0:3, 0:3] = np.diag(np.maximum(np.diag(cov0) * 9.0, floor_phi**2))
    if initial is None:
        J = alignment_sensitivity(C_start, earth=earth, axes=lay)  # (3, 2n)
        P0m[0:3, 0:3] += (J * Pb0) @ J.T
        P0m[0:3, 9:9 + nb] = J * Pb0
        P0m[9:9 + nb, 0:3] = (J * Pb0).T
    P0m[3:6, 3:6] = np.diag(sv**2)
    P0m[6:9, 6:9] = np.diag(sr**2)
    P0m[9:9 + nb, 9:9 + nb] = np.diag(Pb0)
    if use_enc:
        P0m[9 + nb:, :] = P0m[0:3, :]
        P0m[:, 9 + nb:] = P0m[:, 0:3]
    D = np.sqrt(np.diag(P0m))
    # scaled filter: x' = x / D (every state of order 1)
    Phi_s = Phi / D[None, :, None] * D[None, None, :]
    Q_s = Qd / D[None, :, None] / D[None, None, :]
    H_s = Hm * D[None, :]
    x = np.zeros(nx)
    Pm = P0m / D[:, None] / D[None, :]   # psi starts equal to phi (the base at block 0)
    X_hist = np.empty((B, nx))
    P_hist = np.empty((B, nx, nx))
    nis = 0.0
    Ht = H_s.T
    Inx = np.eye(nx)
    for b in range(B):
        F = Phi_s[b]
        x = F @ x
        Pm = F @ Pm @ F.T + Q_s[b]
        y = Z[b] - H_s @ x
        PHt = Pm @ Ht
        S = H_s @ PHt + Rm
        Si = np.linalg.inv(S)
        K = PHt @ Si
        x = x + K @ y
        IKH = Inx - K @ H_s
        Pm = IKH @ Pm @ IKH.T + K @ Rm @ K.T
        nis += float(y @ Si @ y)
        X_hist[b] = x
        P_hist[b] = Pm
    X_hist *= D
    P_hist *= D[:, None] * D[None, :]
    # ---------------------------------------------------------------- results
    phi = X_hist[:, 0:3]
    C_hist = orthonormalize(rotvec_to_dcm(phi) @ C_nom[ends])      # C_true = exp([phi x]) C_nom
    cov_hist = P_hist[:, 0:3, 0:3]
    std_hist = attitude_std(C_hist, cov_hist)
    Pb = P_hist[-1][9:9 + nb, 9:9 + nb]
    prior_b = np.sqrt(Pb0)
    Pn = Pb / prior_b[:, None] / prior_b[None, :]
    ev, evec = np.linalg.eigh(0.5 * (Pn + Pn.T))
    unobs = []
    labels = [f"accel{i + 1}" for i in range(n)] + [f"gyro{i + 1}" for i in range(n)]
    for lam, vec in zip(ev, evec.T, strict=True):
        if lam > 0.81:
            big = np.argsort(-np.abs(vec))[:4]
            unobs.append(" ".join(f"{vec[j]:+.2f} {labels[j]}" for j in big
                                  if abs(vec[j]) > 0.05))
    sb = np.sqrt(np.clip(np.diag(Pb), 0, None))
    extras = {
        "accel_bias_mps2": X_hist[-1, ia], "gyro_bias_radps": X_hist[-1, ig],
        "accel_bias_std_mps2": sb[:n], "gyro_bias_std_radps": sb[n:],
        "bias_history_mps2_radps": X_hist[:, 9:9 + nb],
        "bias_std_history": np.sqrt(np.clip(np.diagonal(P_hist[:, 9:9 + nb, 9:9 + nb],
                                                        axis1=1, axis2=2), 0, None)),
        "nis": nis / (B * nz), "updates": B, "update_hz": rate / m,
        "measurement": measurement, "measurements": names,
        "disturbance_si": sd.tolist(), "disturbance_source": dist_src,
        "noise_si": [sf.tolist(), sw.tolist()], "noise_source": noise_src,
        "bias_prior_si": [ba.tolist(), bg.tolist()], "bias_prior_source": bias_src,
        "initial": init_note, "unobservable": unobs,
        "dcm_start": C_start,
    }
    if use_enc:
        extras["base_attitude_std_rad"] = s_att.tolist()
    note = (f"filter covariance: white noise ({noise_src}), the base's {measurement} "
            f"({dist_src}), bias prior ({bias_src})")
    return MovingAlignment("kf", float(t_end[-1]), C_hist[-1], cov_hist[-1], t_end, C_hist,
                           std_hist, covariance_note=note, extras=extras)
