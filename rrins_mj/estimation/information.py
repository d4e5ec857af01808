"""Fisher information and the Cramér-Rao bound of the zero biases: the one home of this math.

Model (docs/method.md §6.4): at stop k the mean of the 2n sensor outputs is

    m_k = [H C_nb_k f_n; H C_nb_k omega_ie_n] + [b_a; b_g] + e_k,   e_k ~ N(0, R_k),

with ``R_k = diag(sigma_f,k^2, sigma_w,k^2)`` the variance of one stop's *mean* (per-sample
variance / N_k for white noise). The unknowns are the 2n biases and the attitude of every
stop (three small angles phi_k with ``C_est = (I - [phi x]) C``), so

    dm/dphi_k = -[H C_nb_k [f_n x]; H C_nb_k [omega_ie_n x]]          (2n, 3)

and the bound on the biases is the bias block of the inverse Fisher matrix
``J = sum_k G_k^T R_k^-1 G_k``, ``G_k = [I_2n | dm/dphi_k]``. Eliminating each phi_k (Schur
complement) gives the *reduced* bias information ``S = sum_k W_k - W_k A_k (A_k^T W_k A_k)^-1
A_k^T W_k`` (``W_k = R_k^-1``), whose inverse is the bound; it is additive over stops.

With gimbal encoders (``encoder=`` an :class:`EncoderModel` or its sigma in rad) the stop
attitudes are ``C_bn_k = C_base E(q_k + d_k)``: one common unknown attitude (three angles) plus
encoder angle errors ``d_k ~ N(0, sigma^2 I_3)`` per stop, independent between stops and axes.
The errors enter as extra measurement noise ``A_k U_k sigma^2 U_k^T A_k^T`` where ``U_k``
holds the three gimbal axes in n (outer about n z, middle about ``Rz(q0) x``, inner about
``Rz(q0) Rx(q1) y``); the bound then keeps the common attitude as the only nuisance.
The gimbal angles are taken from ``C_bn`` with ``C_base = I`` (:func:`rrins_mj.core.frames.
gimbal_angles`).

Three forms of the same matrices, for three kinds of caller:

- :func:`bias_fisher` / :func:`bias_crlb`: checked inputs, any noise per stop (the estimators,
  :mod:`~rrins_mj.estimation.observability`, the reports);
- :func:`stop_information` / :func:`schedule_information`: per-sample information, so that any
  split of a time budget is a weighted sum (the schedule optimiser);
- :class:`BiasInformation`: accumulated one stop at a time on normalised biases with a prior
  (the reinforcement-learning environment, where each step adds one stop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from rrins_mj.core import paper
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import dcm_to_attitude, gimbal_angles, rot_x, rot_z, skew
from rrins_mj.core.geometry import SensorLayout, get_layout
from rrins_mj.core.units import ARCSEC, DPH

__all__ = [
    "DEFAULT_ENCODER_SIGMA", "BiasInformation", "EncoderModel", "attitude_jacobian",
    "bias_crlb", "bias_fisher", "gimbal_axes_n", "inverse_diagonal", "noise_std", "paper_noise",
    "reduced_information", "schedule_information", "stop_information", "sym_inverse",
]

_POTRF, _POTRI = lapack.dpotrf, lapack.dpotri

#: Default standard deviation of one gimbal encoder angle error, rad (1 arcsec).
DEFAULT_ENCODER_SIGMA = ARCSEC


# --------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class EncoderModel:
    """Error model of the gimbal encoders.

    Parameters
    ----------
    sigma : float
        Standard deviation of each encoder angle error, rad (>= 0). Errors are Gaussian,
        independent between stops and between the three gimbal axes. Default 1 arcsec. The
        bounds and the "encoder" fit take it as stated; its verdict takes it as a bound
        (encoders as good as exact pass, :mod:`rrins_mj.estimation.bias.encoder`).
    per_axis : bool
        True: the error acts about the three gimbal axes (outer, middle, inner) of each stop.
        False: an isotropic attitude error of std ``sigma`` about each nav axis (use this when
        only the encoder DCMs, not the angles, are known).
    """

    sigma: float = DEFAULT_ENCODER_SIGMA
    per_axis: bool = True

    def __post_init__(self):
        if not (np.isfinite(self.sigma) and self.sigma >= 0):
            raise ConfigurationError(
                f"EncoderModel.sigma={self.sigma!r} must be a finite angle >= 0 in rad "
                f"(1 arcsec = {ARCSEC:.3e} rad)")

    @classmethod
    def coerce(cls, spec) -> EncoderModel | None:
        """None -> None, a number -> EncoderModel(sigma), an EncoderModel -> itself."""
        if spec is None or isinstance(spec, EncoderModel):
            return spec
        if isinstance(spec, bool):
            return cls() if spec else None
        if isinstance(spec, (int, float, np.integer, np.floating)):
            return cls(sigma=float(spec))
        raise ConfigurationError(
            f"encoder={spec!r} must be None, an encoder error std in rad or an EncoderModel")


def paper_noise(earth: Earth, n_samples: int = 6000, sigma_f_g: float = paper.ACCEL_NOISE_G,
                sigma_w_dph: float = paper.GYRO_NOISE_DPH) -> tuple[float, float]:
    """Standard deviation of one stop's mean for the paper's white noise (docs/method.md §4).

    Parameters
    ----------
    earth : Earth
        Supplies g for the 'g' unit.
    n_samples : int
        Samples per stop (default 6000 = 60 s at 100 Hz).
    sigma_f_g, sigma_w_dph : float
        Per-sample std: accelerometer in g, gyro in deg/h.

    Returns
    -------
    sigma_f : float
        m/s^2.
    sigma_w : float
        rad/s.
    """
    r = 1.0 / math.sqrt(n_samples)
    return sigma_f_g * earth.gravity * r, sigma_w_dph * DPH * r


def _as_dcm(C_bn, name="C_bn") -> np.ndarray:
    C = np.asarray(C_bn, dtype=float)
    if C.ndim < 3 or C.shape[-2:] != (3, 3):
        raise ConfigurationError(f"{name} must have shape (K, 3, 3) (one C_bn per stop), "
                                 f"got {C.shape}")
    if C.shape[-3] == 0:
        raise ConfigurationError(f"{name} has no stops (K = 0); give the C_bn of at least "
                                 "two stops")
    if not np.all(np.isfinite(C)):
        raise ConfigurationError(f"{name} contains non-finite values")
    err = np.abs(C @ np.swapaxes(C, -1, -2) - np.eye(3)).max()
    if err > 1e-6:
        raise ConfigurationError(f"{name} is not a set of rotation matrices "
                                 f"(max |C C^T - I| = {err:.2e})")
    return C


def _earth(earth) -> Earth:
    if not isinstance(earth, Earth):
        raise ConfigurationError(f"earth must be an rrins_mj.Earth (e.g. Earth.paper()), "
                                 f"got {type(earth).__name__}")
    if not earth.rate > 0:
        raise ConfigurationError(f"Earth.rate = {earth.rate!r} rad/s: the bias estimators and "
                                 "the bound need a rotating Earth (the gyros see nothing "
                                 "else); give the site's Earth rate, 7.292e-5 rad/s")
    return earth


_DEFAULT_LAYOUT = None


def _layout(axes) -> SensorLayout:
    """get_layout with the default tetrahedron cached (it is immutable)."""
    global _DEFAULT_LAYOUT
    if axes is None:
        if _DEFAULT_LAYOUT is None:
            _DEFAULT_LAYOUT = get_layout(None)
        return _DEFAULT_LAYOUT
    return get_layout(axes)


def noise_std(noise, K: int, n: int, earth: Earth) -> np.ndarray:
    """Per-stop, per-sensor std of one stop's mean as a (K, 2n) array [accel | gyro].

    Parameters
    ----------
    noise : tuple (sigma_f, sigma_w) or None
        Each a scalar, an (n,) or a (K, n) array (m/s^2, rad/s). None: the paper's noise
        (:func:`paper_noise`).
    """
    if noise is None:
        noise = paper_noise(earth)
    if not isinstance(noise, (tuple, list)) or len(noise) != 2:
        raise ConfigurationError(
            f"noise must be a pair (sigma_f, sigma_w) of stds of one stop's mean "
            f"(m/s^2, rad/s), each a scalar, (n,) or (K, n) array; got {noise!r}")
    out = []
    for label, s in zip(("sigma_f", "sigma_w"), noise, strict=True):
        a = np.asarray(s, dtype=float)
        try:
            a = np.broadcast_to(a, (K, n))
        except ValueError:
            raise ConfigurationError(
                f"noise {label} has shape {a.shape}; allowed: scalar, ({n},) or ({K}, {n})"
            ) from None
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ConfigurationError(f"noise {label} must be finite and > 0, got {s!r}")
        out.append(a)
    return np.concatenate(out, axis=-1)


# --------------------------------------------------------------------------- model pieces
def attitude_jacobian(C_bn, earth: Earth, H) -> np.ndarray:
    """Derivative of the stationary means with respect to each stop's attitude error.

    Parameters
    ----------
    C_bn : ndarray, shape (..., 3, 3)
        ``C_bn`` of each stop.
    earth : Earth
    H : ndarray, shape (n, 3)

    Returns
    -------
    A : ndarray, shape (..., 2n, 3)
        ``[-H C_nb [f_n x]; -H C_nb [omega_ie_n x]]`` (m/s^2 per rad; rad/s per rad).
    """
    C_nb = np.swapaxes(np.asarray(C_bn, float), -1, -2)
    HC = np.asarray(H, float) @ C_nb
    return -np.concatenate([HC @ skew(earth.f_n), HC @ skew(earth.omega_ie_n)], axis=-2)


def gimbal_axes_n(C_bn) -> np.ndarray:
    """The three gimbal axes in n for attitudes ``C_bn`` (base frame = n), shape (..., 3, 3).

    Columns: outer (n z), middle (``Rz(q0) x``), inner (``Rz(q0) Rx(q1) y``), with
    (q0, q1, q2) = :func:`rrins_mj.core.frames.gimbal_angles` of the attitude.
    """
    q = gimbal_angles(*dcm_to_attitude(C_bn))
    Rz = rot_z(q[..., 0])
    u0 = np.broadcast_to(np.array([0.0, 0.0, 1.0]), q.shape)
    u1 = Rz[..., :, 0]
    u2 = (Rz @ rot_x(q[..., 1]))[..., :, 1]
    return np.stack([u0, u1, u2], axis=-1)


def sym_inverse(S) -> np.ndarray:
    """Inverse of symmetric positive (semi)definite matrices with Jacobi scaling, (..., m, m).

    Singular input gives inf on the diagonal of the unobservable directions' entries.
    """
    d = np.sqrt(np.abs(np.diagonal(S, axis1=-2, axis2=-1)))
    d = np.where(d > 0, d, 1.0)
    Ss = S / d[..., :, None] / d[..., None, :]
    w, V = np.linalg.eigh(Ss)
    tol = 1e-14 * np.max(np.abs(w), axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        winv = np.where(w > tol, 1.0 / w, np.inf)
        # singular directions -> inf variance on every bias that has a component in them
        bad = ~np.isfinite(winv)
        winv_f = np.where(bad, 0.0, winv)
        inv = (V * winv_f[..., None, :]) @ np.swapaxes(V, -1, -2)
        inf_diag = np.any(bad[..., None, :] & (np.abs(V) > 1e-8), axis=-1)
        inv = inv / d[..., :, None] / d[..., None, :]
        idx = np.arange(S.shape[-1])
        diag = inv[..., idx, idx]
        inv[..., idx, idx] = np.where(inf_diag, np.inf, diag)
    return inv


def inverse_diagonal(S: np.ndarray) -> np.ndarray:
    """The diagonal of the inverse of one symmetric positive definite matrix, (m,).

    By its Cholesky factor (LAPACK ``potrf``/``potri``: several times faster than the eigen-
    decomposition of :func:`sym_inverse`, and as accurate for a positive definite matrix, the
    accuracy of Cholesky depending only on the condition of the Jacobi-scaled matrix). A
    matrix that is not numerically positive definite falls back to :func:`sym_inverse` (inf
    for the unobservable directions).

    Parameters
    ----------
    S : ndarray, shape (m, m)

    Returns
    -------
    ndarray, shape (m,)
    """
    c, info = _POTRF(S, lower=0, clean=0)
    if info == 0:
        inv, info = _POTRI(c)
    if info != 0:
        return np.diagonal(sym_inverse(S)).copy()
    return np.asarray(inv.diagonal()).copy()


def _schur_attitude(A, W):
    """``W - W A (A^T W A)^-1 A^T W``: one stop's information with its attitude eliminated.

    A (..., 2n, 3) is the attitude Jacobian, W (..., 2n) the inverse variances; (..., 2n, 2n).
    """
    WA = W[..., :, None] * A                                # (..., 2n, 3)
    N = np.swapaxes(A, -1, -2) @ WA                         # (..., 3, 3)
    X = np.linalg.solve(N, np.swapaxes(WA, -1, -2))         # (..., 3, 2n)
    Sk = -WA @ X
    idx = np.arange(W.shape[-1])
    Sk[..., idx, idx] += W
    return Sk


def _encoder_information(A, AU, var, sigma_e):
    """Reduced information with one common attitude and encoder errors (module docstring).

    A (..., K, 2n, 3): attitude Jacobians; AU: the same times the axes the encoder errors act
    about; var (..., K, 2n): variances of the stop means; sigma_e: encoder error std, rad.
    """
    Sig = sigma_e**2 * AU @ np.swapaxes(AU, -1, -2)
    idx = np.arange(var.shape[-1])
    Sig[..., idx, idx] += var
    Wk = np.linalg.inv(Sig)                                 # (..., K, 2n, 2n)
    Jbb = Wk.sum(axis=-3)
    WA = Wk @ A
    Jbp = WA.sum(axis=-3)                                   # (..., 2n, 3)
    Jpp = (np.swapaxes(A, -1, -2) @ WA).sum(axis=-3)        # (..., 3, 3)
    return Jbb - Jbp @ np.linalg.solve(Jpp, np.swapaxes(Jbp, -1, -2))


def reduced_information(C, H, earth, std, enc: EncoderModel | None) -> np.ndarray:
    """Reduced bias information (..., 2n, 2n) from C (..., K, 3, 3) and std (..., K, 2n).

    The validated-input core of :func:`bias_fisher` (no checks: for callers that have them).
    """
    A = attitude_jacobian(C, earth, H)                      # (..., K, 2n, 3)
    var = std**2
    if enc is None:
        return _schur_attitude(A, 1.0 / var).sum(axis=-3)
    AU = A @ gimbal_axes_n(C) if enc.per_axis else A
    return _encoder_information(A, AU, var, enc.sigma)


def bias_fisher(C_bn, *, earth: Earth, axes=None, noise=None, encoder=None) -> np.ndarray:
    """Reduced Fisher information of the 2n biases (attitudes eliminated), docs/method.md §6.4.

    Parameters
    ----------
    C_bn : ndarray, shape (..., K, 3, 3)
        True ``C_bn`` of the K stops (leading dims batch).
    earth : Earth
    axes : (n, 3) array, SensorLayout, layout name or None (tetrahedron)
    noise : (sigma_f, sigma_w) or None
        Std of one stop's mean (m/s^2, rad/s), each scalar, (n,) or (K, n); None = paper.
    encoder : None, float (rad) or EncoderModel
        None: an independent unknown attitude per stop. Otherwise one common unknown attitude
        plus encoder errors of that std.

    Returns
    -------
    S : ndarray, shape (..., 2n, 2n)
        Units 1/(m/s^2)^2 (accel block), 1/(rad/s)^2 (gyro block). Order [accel; gyro].
    """
    earth = _earth(earth)
    C = _as_dcm(C_bn)
    layout = _layout(axes)
    K, n = C.shape[-3], layout.n
    std = noise_std(noise, K, n, earth)
    return reduced_information(C, layout.H, earth, std, EncoderModel.coerce(encoder))


def bias_crlb(C_bn, *, earth: Earth, axes=None, noise=None, encoder=None) -> np.ndarray:
    """Cramér-Rao lower bound on the covariance of the 2n zero biases (docs/method.md §6.4).

    Parameters
    ----------
    C_bn : ndarray, shape (..., K, 3, 3)
        True ``C_bn`` at the K stops.
    earth : Earth
    axes : (n, 3) array, SensorLayout, layout name or None (tetrahedron)
    noise : (sigma_f, sigma_w) or None
        Standard deviation of one stop's *mean* (m/s^2, rad/s), each a scalar, (n,) or (K, n)
        array. None: the paper's noise, 5e-6 g and 5e-3 deg/h per sample over 6000 samples.
    encoder : None, float or EncoderModel
        None: attitude of every stop unknown. A std (rad) or an :class:`EncoderModel`: one
        common unknown attitude, relative rotations from encoders with that error.

    Returns
    -------
    P : ndarray, shape (..., 2n, 2n)
        Bound, ordered [accel (m/s^2); gyro (rad/s)]. Unobservable directions give inf on the
        diagonal (see :func:`check_observability`).
    """
    return sym_inverse(bias_fisher(C_bn, earth=earth, axes=axes, noise=noise, encoder=encoder))


# ---------------------------------------------------------------- per sample, per schedule
def stop_information(C_bn, *, earth: Earth, axes=None, sigma) -> np.ndarray:
    """Reduced bias information of one *sample* at each attitude (its attitude unknown).

    For white noise and an unknown attitude per stop, the information of a stop of N samples
    is exactly ``N`` times this (the Schur complement is linear in the weight), so the
    information of any dwell split is a weighted sum of these matrices.

    Parameters
    ----------
    C_bn : ndarray, shape (..., 3, 3)
        ``C_bn`` of each candidate stop.
    earth : Earth
    axes : (n, 3) array, SensorLayout, layout name or None (tetrahedron)
    sigma : ndarray, shape (2n,)
        Per-sample white-noise std [accel m/s^2; gyro rad/s].

    Returns
    -------
    M : ndarray, shape (..., 2n, 2n)
        ``W - W A (A^T W A)^-1 A^T W`` with ``W = diag(sigma^-2)`` and ``A`` the attitude
        Jacobian (docs/method.md §6.4); units 1/(m/s^2)^2 and 1/(rad/s)^2.
    """
    return unit_stop_information(np.asarray(C_bn, float), earth, get_layout(axes).H, sigma)


def unit_stop_information(C_bn, earth, H, sigma) -> np.ndarray:
    """:func:`stop_information` on validated arrays (H (n, 3), sigma (2n,)), symmetrised."""
    A = attitude_jacobian(C_bn, earth, H)                 # (..., 2n, 3)
    M = _schur_attitude(A, 1.0 / np.asarray(sigma, float) ** 2)
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def schedule_information(C_bn, n_samples, *, earth: Earth, axes=None, sigma,
                         encoder=None) -> np.ndarray:
    """Reduced bias information of schedules, batched over candidates.

    Parameters
    ----------
    C_bn : ndarray, shape (..., K, 3, 3)
        ``C_bn`` of the K stops of each candidate.
    n_samples : ndarray, shape (..., K)
        Samples averaged at each stop (dwell_s * imu_rate_hz; need not be integers).
    earth : Earth
    axes : layout spec or None
    sigma : ndarray, shape (2n,)
        Per-sample white-noise std [accel; gyro], SI.
    encoder : None, float (rad) or EncoderModel
        As :func:`bias_fisher`: None = an unknown attitude per stop; otherwise one common
        unknown attitude plus encoder errors of that std.

    Returns
    -------
    S : ndarray, shape (..., 2n, 2n)
        Equal to ``bias_fisher(C_bn, noise=(sigma_f/sqrt(N_k), sigma_w/sqrt(N_k)))``; its
        inverse is the CRLB.
    """
    return schedule_information_arrays(np.asarray(C_bn, float), np.asarray(n_samples, float),
                                       earth, get_layout(axes).H, np.asarray(sigma, float),
                                       EncoderModel.coerce(encoder))


def schedule_information_arrays(C, Nk, earth, H, sigma, enc) -> np.ndarray:
    """:func:`schedule_information` on validated arrays (the optimiser's inner loop)."""
    if enc is None:
        M = unit_stop_information(C, earth, H, sigma)                  # (..., K, m, m)
        return np.einsum("...k,...kij->...ij", Nk, M)
    A = attitude_jacobian(C, earth, H)                                 # (..., K, m, 3)
    AU = A @ gimbal_axes_n(C) if enc.per_axis else A
    S = _encoder_information(A, AU, sigma**2 / Nk[..., None], enc.sigma)
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def _inv3(M, ridge: float) -> np.ndarray:
    """Inverse of the symmetric 3x3 ``M + ridge I`` by the adjugate (no LAPACK call)."""
    (a, b, c), (_, e, f), (_, _, i) = M.tolist()
    a += ridge
    e += ridge
    i += ridge
    A, B, C = e * i - f * f, c * f - b * i, b * f - c * e
    E, F, I_ = a * i - c * c, b * c - a * f, a * e - b * b
    det = a * A + b * B + c * C
    return np.array([[A, B, C], [B, E, F], [C, F, I_]]) / det


# ------------------------------------------------------------------ incremental, normalised
class BiasInformation:
    """Fisher information on the normalised biases, accumulated one stop at a time.

    Unknowns ``u = [b_a / t_a; b_g / t_g]`` (2n), each bias divided by its target std so that
    the matrix is well scaled, plus one unknown small attitude error per stop (docs/method.md §6.4).
    In joint mode the per-stop attitudes are independent and each stop's contribution is the
    Schur complement of its own attitude block; in encoder mode ``phi_k = phi_c + delta_k``
    with one common unknown ``phi_c`` and the encoder's error ``delta_k ~ N(0, sigma_e^2 I)``
    (the stops' contributions are then added on ``[u, phi_c]`` and ``phi_c`` is eliminated at
    the end).

    Parameters
    ----------
    H : ndarray, shape (n, 3)
        Sensor axes in b.
    earth : Earth
        Gives ``f_n`` and ``omega_ie_n``.
    target_std : ndarray, shape (2n,)
        Normalisation of each bias (accelerometers m/s^2, then gyros rad/s).
    prior_std : ndarray, shape (2n,)
        Prior std of each bias, same units: keeps an under-determined schedule finite.
    encoder_std : float or None
        Encoder (relative attitude) error, rad per axis; None = joint mode (no encoder aid).
    attitude_prior_std : float
        Prior std of every attitude unknown, rad (1 rad: negligible information).
    """
    def __init__(self, H, earth: Earth, target_std, prior_std, encoder_std=None,
                 attitude_prior_std: float = 1.0):
        self.H = np.asarray(H, dtype=float)
        n = self.H.shape[0]
        self.n = n
        self.t = np.asarray(target_std, dtype=float)
        self.prior_info = (self.t / np.asarray(prior_std, dtype=float)) ** 2
        self.encoder = encoder_std is not None
        self._att_info = 1.0 / attitude_prior_std**2
        self._delta_info = 1.0 / encoder_std**2 if self.encoder else self._att_info
        self._f_n = np.asarray(earth.f_n, dtype=float)
        self._w_n = np.asarray(earth.omega_ie_n, dtype=float)
        self._F2 = np.column_stack((-skew(self._f_n), -skew(self._w_n), self._f_n, self._w_n))
        self.p = 2 * n + (3 if self.encoder else 0)
        self._t2 = self.t * self.t
        self._Hblk = np.zeros((2 * n, 6))                       # blockdiag(H, H)
        self._Hblk[:n, :3] = self.H
        self._Hblk[n:, 3:] = self.H
        self.reset()

    def reset(self) -> None:
        """Back to the prior (zero mean)."""
        if not hasattr(self, "_J0"):
            J0 = np.zeros((self.p, self.p))
            m = 2 * self.n
            J0[np.arange(m), np.arange(m)] = self.prior_info
            if self.encoder:
                J0[m:, m:] = np.eye(3) * self._att_info
            self._J0 = J0
        self.g = np.zeros(self.p)
        if not hasattr(self, "J"):
            self.J = self._J0.copy()
            # writable view of J[i, i], i < 2n (J is only ever updated in place)
            self._J_diag_u = np.lib.stride_tricks.as_strided(
                self.J, shape=(2 * self.n,), strides=((self.p + 1) * self.J.itemsize,))
        else:
            self.J[...] = self._J0
        self.n_stops = 0

    def add_stop(self, C_bn, inv_var, means=None) -> None:
        """Add one stop.

        Parameters
        ----------
        C_bn : ndarray, shape (3, 3)
            Attitude the information is evaluated at (the encoder's, in the environment).
        inv_var : ndarray, shape (2n,)
            Inverse variance of each stop mean, accelerometers (s^4/m^2) then gyros (s^2/rad^2).
        means : ndarray, shape (2n,), optional
            The stop's means [accel (m/s^2); gyro (rad/s)]: their residual from the stationary
            model at ``C_bn`` feeds the linearised estimate (:meth:`estimate`).
        """
        # (``a.dot(b)`` rather than ``a @ b``: half the call overhead on these tiny arrays)
        n2 = 2 * self.n
        Y = C_bn.T.dot(self._F2)                                # (3, 8): C_nb [Ff Fw f w]
        D = self._Hblk.dot(np.concatenate((Y[:, 0:3], Y[:, 3:6])))  # d m / d phi, (2n, 3)
        w = inv_var
        tw = self.t * w
        Dt = D.T
        M = (Dt * w).dot(D)                                     # (3, 3) (+ prior on delta_k)
        Mi = _inv3(M, self._delta_info)
        Bu = tw[:, None] * D                                    # (2n, 3): u x delta_k
        J = self.J
        if self.encoder:                                        # [u | phi_c] x delta_k
            B = np.concatenate((Bu, M))                         # (p, 3)
            MiBt = Mi.dot(B.T)                                  # (3, p)
            J -= B.dot(MiBt)
            J[:n2, n2:] += Bu
            J[n2:, :n2] += Bu.T
            J[n2:, n2:] += M
        else:
            MiBt = Mi.dot(Bu.T)
            J -= Bu.dot(MiBt)
        self._J_diag_u += tw * self.t
        if means is not None:
            r = means - self._Hblk.dot(Y[:, 6:8].T.ravel())
            DtWr = Dt.dot(w * r)
            g = self.g
            g[:n2] += tw * r
            if self.encoder:
                g[n2:] += DtWr
            g -= MiBt.T.dot(DtWr)
        self.n_stops += 1

    def covariance(self) -> np.ndarray:
        """Covariance bound of the normalised biases, shape (2n, 2n) (dimensionless)."""
        J = self.J
        if self.encoder:
            m = 2 * self.n
            J = J[:m, :m] - J[:m, m:] @ np.linalg.solve(J[m:, m:], J[m:, :m])
        return np.linalg.inv(0.5 * (J + J.T))

    def estimate(self) -> np.ndarray:
        """Linearised joint ML (MAP with the prior) estimate of the normalised biases, (2n,).

        One Gauss-Newton step from zero biases and the ``C_bn`` given to :meth:`add_stop`:
        the exact ML estimate of the model linearised there, whose covariance is
        :meth:`covariance`. Multiply by ``target_std`` for SI units.
        """
        return (np.linalg.inv(self.J) @ self.g)[: 2 * self.n]

    def normalised_std(self) -> np.ndarray:
        """Bound on each bias' std divided by its target std, shape (2n,)."""
        if self.encoder:
            return np.sqrt(np.maximum(np.diag(self.covariance()), 0.0))
        # J is symmetric positive definite (the prior): Cholesky, then the inverse's diagonal
        # (the per-step cost of the environment)
        return np.sqrt(inverse_diagonal(self.J))
