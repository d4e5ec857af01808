"""The verdict on a bias estimate: converged, and the data consistent with the model.

Every estimate of :func:`~rrins_mj.estimation.bias.estimate.estimate_biases` carries one
(:class:`Consistency`, ``BiasEstimate.consistency``; ``BiasEstimate.trusted`` is its ``ok``):
the chi-square of the residuals against its degrees of freedom, tested in both tails at
:data:`CONSISTENCY_P_MIN` / 2 each (too large: the data do not fit the model; too small: the
stated noise of the stop means is overstated), for an estimator that is not the
maximum-likelihood one the distance of its estimate from the best fit of the data in its own
covariance, plus the estimator's own warnings (ambiguous bias sets, a
per-combination estimate far from the maximum-likelihood one). The command line and the
studies print or record it; they do not judge the numbers again.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import UnobservableScheduleError
from rrins_mj.core.geometry import SensorLayout
from rrins_mj.core.units import DPH
from rrins_mj.estimation import registry
from rrins_mj.estimation.bias.model import invariant_system, jacobi_solve
from rrins_mj.estimation.information import attitude_jacobian, sym_inverse
from rrins_mj.estimation.registry import Fit

__all__ = ["CONSISTENCY_P_MIN", "GRAVITY_CAVEAT_REL", "MIN_NOISE_SAMPLES", "MOTION_RATIO",
           "Consistency", "check_information", "chi2_tails", "consistency", "gravity_caveat",
           "judge", "motion_ratio", "quadratic_form_cdf"]

#: Fewest samples a stop needs for the noise of its mean to be measured from its own spread
#: (the sample std of 10 samples is within about +-25 % of the truth).
MIN_NOISE_SAMPLES = 10
#: The size of the chi-square test: an estimate whose chi-square lies in either tail beyond
#: half of this (P(chi2_dof >= chi2) or P(chi2_dof <= chi2) below 5e-4) is flagged as not to
#: be trusted, so that consistent data are flagged at this rate in all.
CONSISTENCY_P_MIN = 1e-3
#: Body-rate variance of the gyros over their noise variance (seen in the parity space) above
#: which a stop is taken as moving: a still base gives about 1 (up to the spread of the
#: sensors' noise levels), a sway of 0.001 deg at 8 s about 1e5.
MOTION_RATIO = 100.0
#: 1-sigma of a site-gravity error, relative to g, that the stops can tell from the
#: accelerometer biases, above which the verdict carries the gravity caveat (1e-5: 10 µg).
GRAVITY_CAVEAT_REL = 1e-5


@dataclass(frozen=True)
class Consistency:
    """Whether an estimate can be trusted: converged, and the data consistent with the model.

    Attributes
    ----------
    ok : bool
        True when converged and every test that is possible passes (the chi-square in both
        tails, the estimate's offset from the best fit, the motion test): what
        ``BiasEstimate.trusted`` says.
    converged : bool
    chi2 : float or None
        How well the data fit the model (constant biases, still IMU, stated noise): the sum
        of squared noise-normalised residuals of the best fit. For "joint" and "encoder" that
        of their maximum-likelihood fit; for "paper" and "exact" the invariant and parity
        equations (docs/method.md §6.3) at their estimate with the part a bias change explains
        removed (one Gauss-Newton step to the best fit): their own estimate is not the best
        fit, and the equations' plain sum of squares there adds its distance to the best fit
        in the metric of the maximum-likelihood information, which is not chi-square on
        ``dof`` (on the paper's group 1 it is hundreds).
    dof : int
        Its degrees of freedom: measurements minus the attitude angles and biases fitted.
    p_value : float or None
        ``P(chi2_dof >= chi2)`` (the upper tail); None when ``dof <= 0`` (no test possible).
    p_lower : float or None
        ``P(chi2_dof <= chi2)`` (the lower tail: residuals far below the stated noise mean
        that noise is overstated). For "encoder" the probability under exact encoders,
        ``P(sum_i lambda_i z_i^2 <= chi2)`` (:func:`quadratic_form_cdf`): its
        ``encoder_sigma`` is a bound, and encoders better than it shrink the chi-square below
        ``chi2_dof`` without anything being wrong (the upper tail, on ``chi2_dof``, is then
        conservative).
    offset_chi2 : float or None
        "paper" and "exact": the step ``d`` from the estimate to the best fit of the data in
        the covariance of that difference, ``P - I^-1`` (the estimate's own covariance less
        the best fit's; :func:`offset_chi2`, a Hausman test). Without an error of the method
        it is chi-square on at most ``offset_dof``; it fails when the estimate carries an
        error of its own (a linearisation error, a wrong root); None for the
        maximum-likelihood estimators.
    offset_dof : int
        The degrees of freedom it is tested against: ``min(dof, 2n)``.
    f_norm_dev, w_norm_dev : float
        Largest ``| |H^+ (f_k - b_a)| - g |`` over the stops (m/s^2) and the same for the gyros
        against omega_ie (rad/s): how far the compensated means are from a still IMU.
    reason : str
        Empty when ok; else what failed and its likely causes.
    p_min : float
        The size of the test: each chi-square tail is tested at ``p_min / 2``
        (:data:`CONSISTENCY_P_MIN`).
    motion_ratio : float or None
        The largest over the stops of the gyros' body-rate variance over their noise variance
        seen in the parity space (:func:`motion_ratio`): about 1 on a still base; above
        :data:`MOTION_RATIO` the base moves and the verdict fails. None: not measured (no
        dwell covariance, or no parity with three sensors).
    caveats : tuple of str
        Standing limits of the schedule that do not fail the verdict (a site-gravity error
        the stops cannot tell from the accelerometer biases, :func:`gravity_caveat`).
    """
    ok: bool
    converged: bool
    chi2: float | None
    dof: int
    p_value: float | None
    f_norm_dev: float
    w_norm_dev: float
    reason: str = ""
    p_min: float = CONSISTENCY_P_MIN
    p_lower: float | None = None
    offset_chi2: float | None = None
    offset_dof: int = 0
    motion_ratio: float | None = None
    caveats: tuple[str, ...] = ()

    def summary(self) -> str:
        """One line: the verdict and its figures."""
        fit = ("no chi-square test (no redundant measurement)" if self.p_value is None else
               f"chi2 = {self.chi2:.4g} on {self.dof} dof, p = {self.p_value:.2g}")
        head = "consistent" if self.ok else "NOT TO BE TRUSTED"
        conv = "converged" if self.converged else "did not converge"
        tail = "" if self.ok else f": {self.reason}"
        notes = "".join(f"; caveat: {c}" for c in self.caveats)
        return f"{head} ({conv}; {fit}){tail}{notes}"

    def to_dict(self) -> dict:
        """JSON-able verdict (SI)."""
        def num(x: float | None) -> float | None:
            return None if x is None or not np.isfinite(x) else float(x)

        return {"ok": bool(self.ok), "converged": bool(self.converged),
                "chi2": num(self.chi2), "dof": int(self.dof),
                "p_value": None if self.p_value is None else float(self.p_value),
                "p_lower": None if self.p_lower is None else float(self.p_lower),
                "p_min": float(self.p_min), "offset_chi2": num(self.offset_chi2),
                "offset_dof": int(self.offset_dof),
                "motion_ratio": num(self.motion_ratio), "caveats": list(self.caveats),
                "f_norm_dev_mps2": float(self.f_norm_dev),
                "w_norm_dev_radps": float(self.w_norm_dev), "reason": self.reason}


def motion_ratio(gyro_cov, layout: SensorLayout, earth: Earth) -> np.ndarray | None:
    """How much the base moves at each stop, from the spread of the gyro samples.

    The parity space of the gyros (``V H = 0``) sees no rotation, only the sensors' noise;
    the body-rate space ``H^+`` sees both. Their variances per unit gain,
    ``tr(H^+ S H^+T) / tr(H^+ H^+T)`` over ``tr(V S V^T) / tr(V V^T)`` for the dwell's
    sample covariance ``S``, are about 1 on a still base whatever the noise level.

    Parameters
    ----------
    gyro_cov : ndarray, shape (K, n, n), or None
        Sample covariance of the gyro outputs over each dwell, (rad/s)^2.
    layout : SensorLayout
    earth : Earth
        For the floor below which a variance is rounding (1e-9 of the Earth rate).

    Returns
    -------
    ndarray, shape (K,), or None
        The ratio per stop; None without a covariance or without parity (n = 3).
    """
    if gyro_cov is None or layout.n < 4:
        return None
    S = np.asarray(gyro_cov, dtype=float)
    P, V = layout.pinv, layout.V
    body = np.trace(P @ S @ P.T, axis1=-2, axis2=-1) / np.trace(P @ P.T)
    noise = np.trace(V @ S @ V.T, axis1=-2, axis2=-1) / np.trace(V @ V.T)
    floor = (1e-9 * earth.rate) ** 2
    return np.where(body > floor, body / np.maximum(noise, floor), 0.0)


def gravity_caveat(C_bn, std, layout: SensorLayout, earth: Earth) -> str:
    """The caveat of a schedule that cannot tell a site-gravity error from the accelerometer
    biases, or "" when it can (to :data:`GRAVITY_CAVEAT_REL` of g, 1 sigma).

    A wrong g adds ``H C_nb_k f_n dg / g`` to the accelerometer means of stop k. Fitted with
    the biases and every stop's attitude free (the model of "joint"), the part of it those
    explain moves the accelerometer biases by ``s dg`` and leaves no residual; the rest is
    what the chi-square sees, with information ``I_gg|b`` (the Schur complement).

    Parameters
    ----------
    C_bn : ndarray, shape (K, 3, 3)
        The stops' attitudes (estimated).
    std : ndarray, shape (K, 2n)
        Noise of the stop means [accel | gyro].
    layout : SensorLayout
    earth : Earth
    """
    C = np.asarray(C_bn, dtype=float)
    K, n = C.shape[0], layout.n
    if not np.all(np.isfinite(C)):
        return ""
    H = layout.H
    W = (1.0 / np.broadcast_to(std, (K, 2 * n)) ** 2).reshape(-1)
    A = attitude_jacobian(C, earth, H)                            # (K, 2n, 3)
    J = np.zeros((K, 2 * n, 2 * n + 3 * K + 1))
    J[:, :, :2 * n] = np.eye(2 * n)
    for k in range(K):
        J[k, :, 2 * n + 3 * k:2 * n + 3 * k + 3] = A[k]
    J[:, :n, -1] = (H @ (C.swapaxes(-1, -2) @ earth.f_n)[..., None])[..., 0] / earth.gravity
    J = J.reshape(K * 2 * n, -1)
    d = np.sqrt(np.sum(W[:, None] * J**2, axis=0))
    Js = J / np.where(d > 0, d, 1.0)                              # Jacobi scaling
    F = Js.T @ (W[:, None] * Js)
    Ftt, Ftg, Fgg = F[:-1, :-1], F[:-1, -1], F[-1, -1]
    try:
        x = np.linalg.solve(Ftt, Ftg)
    except np.linalg.LinAlgError:
        return ""
    left = max(float(Fgg - Ftg @ x), 0.0)                         # share of g's information
    sigma_rel = np.inf if left < 1e-10 else 1.0 / (d[-1] * np.sqrt(left)) / earth.gravity
    if sigma_rel <= GRAVITY_CAVEAT_REL:
        return ""
    shift = x[:2 * n] * d[-1] / np.where(d[:2 * n] > 0, d[:2 * n], 1.0)   # bias per m/s^2
    gyro_per_100ug = np.max(np.abs(shift[n:])) * 1e-4 * earth.gravity / DPH
    where = ("these stops cannot tell a site-gravity error from the accelerometer biases"
             if not np.isfinite(sigma_rel) else
             f"these stops tell a site-gravity error from the accelerometer biases only to "
             f"{sigma_rel * 1e6:.3g} µg (1 sigma)")
    return (f"{where}: an error dg in g ({earth.gravity:.6g} m/s² here) moves them by up to "
            f"{np.max(np.abs(shift[:n])):.2g} dg (and the gyro biases by up to "
            f"{gyro_per_100ug:.2g} °/h per 100 µg), unseen by the chi-square; they are only as "
            "right as the site's g (Earth model, latitude, height)")


def residual_form_weights(W: np.ndarray, J: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Weights of a fit's chi-square when its readings' noise is ``std`` alone (first order).

    A weighted least-squares fit (weight ``W``, Jacobian ``J``) leaves the chi-square
    ``r^T W r = sum_i lambda_i z_i^2`` (``z_i`` standard normal) for readings of independent
    noise ``std``, ``lambda_i`` the eigenvalues of ``D M D``, ``D = diag(std)`` and
    ``M = W - W J (J^T W J)^-1 J^T W`` the fit's residual form. Where ``W`` is the inverse of
    ``D^2`` the weights are ``dof`` ones; where ``W`` also counts a noise that is only a
    bound (the encoders'), they are the chi-square's distribution with that noise absent.

    Parameters
    ----------
    W : ndarray, shape (N, N)
        The fit's weight of the readings.
    J : ndarray, shape (N, P)
        The model's Jacobian at the fit.
    std : ndarray, shape (N,)
        The readings' noise std, their unit.

    Returns
    -------
    ndarray, shape (N,)
        The weights, largest first (at least ``P`` of them zero).
    """
    WJ = W @ J
    F = J.T @ WJ
    d = np.sqrt(np.diagonal(F))
    d = np.where(d > 0, d, 1.0)
    Finv = sym_inverse(F / d[:, None] / d[None, :])      # Jacobi-scaled: units mixed
    Finv = np.where(np.isfinite(Finv), Finv, 0.0)
    V = WJ / d
    B = std[:, None] * (W - V @ Finv @ V.T) * std[None, :]
    return np.clip(np.linalg.eigvalsh(0.5 * (B + B.T))[::-1], 0.0, None)


def quadratic_form_cdf(x: float, weights) -> float:
    """``P(sum_i lambda_i z_i^2 <= x)`` for independent standard normal ``z_i``.

    The distribution of a chi-square whose residuals are weighted with a covariance other
    than theirs: each weight ``lambda_i >= 0`` is an eigenvalue of the residuals' true
    covariance in the metric the chi-square uses (all 1: ``chi2_dof``). Imhof's inversion of
    the characteristic function (Imhof 1961, Biometrika 48, 419), to about 1e-9 absolute,
    where the probability is below 2 %; above, where no test at the verdict's size is near,
    the saddlepoint approximation (a few % of ``min(p, 1 - p)``; Kuonen 1999, Biometrika 86,
    929), 20 times faster.

    Parameters
    ----------
    x : float
        The observed chi-square.
    weights : array_like, shape (m,)
        The ``lambda_i``; those below 1e-12 of the largest add nothing and are dropped.

    Returns
    -------
    float
    """
    import scipy.integrate
    import scipy.stats

    lam = np.asarray(weights, dtype=float).reshape(-1)
    lam = lam[lam > 1e-12 * max(float(np.max(lam, initial=0.0)), 0.0)]
    if not np.isfinite(x):
        return 1.0 if x > 0 else 0.0
    if lam.size == 0 or x <= 0:
        return float(x >= 0) if lam.size == 0 else 0.0
    scale = float(np.max(lam))
    if np.all(np.abs(lam / scale - 1.0) < 1e-9):                  # a scaled chi-square
        return float(scipy.stats.chi2.cdf(x / scale, lam.size))
    lam, x = lam / scale, float(x) / scale
    if scipy.stats.chi2.sf(x, lam.size) < 1e-15:   # each weight <= 1: Q <= chi2_m
        return 1.0

    rough = _saddlepoint_cdf(x, lam)
    if rough > _IMHOF_BELOW:             # far from the lower tail: a few % is enough
        return rough
    with warnings.catch_warnings():
        warnings.simplefilter("error", scipy.integrate.IntegrationWarning)
        try:
            return _imhof_cdf(x, lam)
        except scipy.integrate.IntegrationWarning:
            return rough


#: :func:`quadratic_form_cdf` integrates exactly below this probability (where the verdict's
#: lower tail is decided) and keeps the saddlepoint approximation above it.
_IMHOF_BELOW = 0.02


def _imhof_cdf(x: float, lam: np.ndarray) -> float:
    """:func:`quadratic_form_cdf` by Imhof's integral, weights scaled to at most 1."""
    import scipy.integrate

    def amp(u: float) -> tuple[float, float]:
        lu = lam * u
        phi = 0.5 * float(np.sum(np.arctan(lu)))
        # 1 / (u prod (1 + lu^2)^(1/4)), as one exponent: it underflows to 0 where the
        # product alone would overflow (QUADPACK reaches u ~ 1e19 for a chi-square near 0)
        r = math.exp(-math.log(u) - 0.25 * float(np.sum(np.log1p(lu * lu))))
        return math.sin(phi) * r, math.cos(phi) * r

    def whole(u: float) -> float:           # sin(phi(u) - x u / 2) / (u rho(u))
        if u <= 0:
            return 0.5 * (float(np.sum(lam)) - x)
        s_, c_ = amp(u)
        return s_ * math.cos(0.5 * x * u) - c_ * math.sin(0.5 * x * u)

    # [0, a] directly (at most one period); beyond, the two smooth amplitudes times cos and
    # sin of x u / 2 by QUADPACK's Fourier-integral rule (the integrand oscillates with
    # period 4 pi / x)
    a = min(1.0, 4.0 * math.pi / x)
    val = scipy.integrate.quad(whole, 0.0, a, limit=200, epsabs=1e-10)[0]
    for k, weight in ((0, "cos"), (1, "sin")):
        part = scipy.integrate.quad(lambda u, k=k: amp(u)[k], a, np.inf, weight=weight,
                                    wvar=0.5 * x, limlst=200, epsabs=1e-10)[0]
        val += part if k == 0 else -part
    return float(min(max(0.5 - val / math.pi, 0.0), 1.0))


def _saddlepoint_cdf(x: float, lam: np.ndarray) -> float:
    """:func:`quadratic_form_cdf` by the Lugannani-Rice saddlepoint approximation (a few %
    of the tail probability), weights at most 1: away from the lower tail, and where the
    integral does not converge (one weight far above the others and ``x`` near zero)."""
    import scipy.optimize
    import scipy.stats

    mean, var = float(np.sum(lam)), 2.0 * float(np.sum(lam * lam))

    def dK(t: float) -> float:
        return float(np.sum(lam / (1.0 - 2.0 * t * lam))) - x

    if abs(x - mean) < 1e-6 * math.sqrt(var):
        return float(scipy.stats.norm.cdf((x - mean) / math.sqrt(var)))
    lo, hi = (-lam.size / x, 0.0) if x < mean else (0.0, 0.5 * (1.0 - 1e-15))
    t = scipy.optimize.brentq(dK, lo, hi, xtol=1e-300, rtol=1e-14)
    c = 1.0 - 2.0 * t * lam
    K = -0.5 * float(np.sum(np.log(c)))
    w = math.copysign(math.sqrt(max(2.0 * (t * x - K), 0.0)), t)
    v = t * math.sqrt(2.0 * float(np.sum(lam * lam / (c * c))))
    if w == 0.0 or v == 0.0:
        return float(scipy.stats.norm.cdf((x - mean) / math.sqrt(var)))
    p = scipy.stats.norm.cdf(w) + scipy.stats.norm.pdf(w) * (1.0 / w - 1.0 / v)
    return float(min(max(p, 0.0), 1.0))


def chi2_tails(chi2: float | np.ndarray, dof: int) -> tuple[np.ndarray, np.ndarray]:
    """The two tails of the chi-square test: ``P(chi2_dof >= chi2)`` and ``P(chi2_dof <= chi2)``.

    Parameters
    ----------
    chi2 : float or ndarray, shape (...)
        Sums of squared noise-normalised residuals; a non-finite one gives (0, 1).
    dof : int
        Degrees of freedom, > 0.

    Returns
    -------
    p_upper, p_lower : ndarray, shape (...)
        Each tail is tested at ``p_min / 2`` (:data:`CONSISTENCY_P_MIN`).
    """
    import scipy.stats

    c = np.asarray(chi2, dtype=float)
    finite = np.isfinite(c)
    cf = np.where(finite, c, 0.0)
    return (np.where(finite, scipy.stats.chi2.sf(cf, dof), 0.0),
            np.where(finite, scipy.stats.chi2.cdf(cf, dof), 1.0))


def _best_fit(b, f, w, std, layout: SensorLayout, earth: Earth):
    """The data's chi-square at the best fit near ``b``, the step ``d`` to it (2n,) and the
    best fit's information ``I`` (2n, 2n).

    The invariant and parity equations at ``b``: ``chi2(b + d) = chi2(b) - g^T I^-1 g`` to
    second order, with ``d = I^-1 g`` (gradient ``g``).
    """
    K, n = f.shape[-2], layout.n
    var = np.broadcast_to(std, (K, 2 * n)) ** 2
    try:
        _, info, grad, chi2_b = invariant_system(b, f, w, var, layout, earth)
        d = jacobi_solve(info, grad)
    except np.linalg.LinAlgError:
        return float("inf"), None, None
    chi2 = float(chi2_b - grad @ d)
    return max(chi2, 0.0), d, info


#: The smallest share of an estimator's own variance, per direction, that the offset test
#: takes as the variance of its difference from the best fit (see :func:`offset_chi2`).
OFFSET_VARIANCE_FLOOR = 0.05


def offset_chi2(d: np.ndarray, covariance: np.ndarray, info: np.ndarray) -> float:
    """The estimate's offset ``d`` from the best fit in the covariance of that difference.

    For an unbiased estimate ``a`` of covariance ``P`` and the efficient (maximum-likelihood)
    fit of covariance ``I^-1`` of the same data, ``a - b_ML`` has covariance ``P - I^-1``
    (a Hausman test): in the directions where ``a`` is as good as the best fit the two
    differ by nothing, and an offset there is the method's own error. With ``P = L L^T`` and
    the eigenvalues ``lambda_i`` of ``L^-1 (P - I^-1) L^-T`` (each in [0, 1]: the share of
    the estimate's variance, per direction, that the best fit removes), the result is
    ``sum_i (u_i^T L^-1 d)^2 / max(lambda_i, OFFSET_VARIANCE_FLOOR)``: chi-square on 2n
    degrees of freedom where no share is below the floor, smaller (a conservative test)
    where the estimate is nearly efficient and rounding would dominate the difference.

    Parameters
    ----------
    d : ndarray, shape (2n,)
        Best fit minus the estimate (SI: m/s², rad/s).
    covariance : ndarray, shape (2n, 2n)
        The estimate's own covariance ``P``.
    info : ndarray, shape (2n, 2n)
        The best fit's Fisher information ``I``.

    Returns
    -------
    float
        The test statistic (``inf`` when ``P`` is not positive definite).
    """
    P = np.asarray(covariance, float)
    try:
        L = np.linalg.cholesky(0.5 * (P + P.T))
        Li = np.linalg.inv(L)
        M = Li @ np.linalg.inv(np.asarray(info, float)) @ Li.T
    except np.linalg.LinAlgError:
        return float("inf")
    lam, U = np.linalg.eigh(np.eye(len(d)) - 0.5 * (M + M.T))
    y = U.T @ (Li @ np.asarray(d, float))
    return float(np.sum(y**2 / np.maximum(lam, OFFSET_VARIANCE_FLOOR)))


def consistency(method: str, accel, gyro, f, w, std, layout: SensorLayout, earth: Earth,
                converged: bool, chi2: float | None = None, dof: int | None = None,
                covariance: np.ndarray | None = None,
                lower_weights: np.ndarray | None = None) -> Consistency:
    """The verdict of an estimate on the data it came from (see :class:`Consistency`).

    ``accel``, ``gyro`` (n,) the estimate; ``f``, ``w`` (K, n) the stop means and ``std``
    (K, 2n) their noise. ``chi2``/``dof`` None: the chi-square of the invariant and parity
    equations at the best fit next to the estimate, and (with the estimate's
    ``covariance``, (2n, 2n)) the estimate's offset from that best fit. ``lower_weights``:
    the weights of the chi-square's distribution when a bounded part of the modelled noise
    is absent (:attr:`~rrins_mj.estimation.registry.Fit.chi2_lower_weights`); the lower
    tail is then ``quadratic_form_cdf(chi2, lower_weights)``.
    """
    import scipy.stats

    n = layout.n
    K = f.shape[-2]
    b = np.concatenate([accel, gyro])
    offset = None
    offset_dof = 0
    if chi2 is None:
        dof = K * (2 * n - 3) - 2 * n
        chi2, d, info = _best_fit(b, f, w, std, layout, earth)
        offset_dof = max(min(dof, 2 * n), 0)
        if d is not None and info is not None and covariance is not None and offset_dof > 0:
            offset = offset_chi2(d, covariance, info)
    P = layout.pinv
    fn = np.linalg.norm((f - accel) @ P.T, axis=-1)
    wn = np.linalg.norm((w - gyro) @ P.T, axis=-1)
    f_dev = float(np.max(np.abs(fn - earth.gravity)))
    w_dev = float(np.max(np.abs(wn - earth.rate)))
    p = p_low = None
    tail = CONSISTENCY_P_MIN / 2
    if dof is not None and dof > 0:
        upper, lower = chi2_tails(chi2, dof)
        p = float(upper)
        p_low = (float(lower) if lower_weights is None or not np.isfinite(chi2) else
                 quadratic_form_cdf(chi2, lower_weights))
    hint = registry.get(method).hint if method in registry.names() else ""
    reasons = []
    if not converged:
        reasons.append(f"the {method!r} iteration did not converge"
                       + (f" ({hint})" if hint else ""))
    if p is not None and p < tail:
        reasons.append(f"the residuals are far larger than the noise (p < {tail:g}): the data "
                       "do not fit constant biases on a still IMU (a fault, base motion, "
                       "time-varying biases, a wrong Earth model or noise level)")
    if p_low is not None and p_low < tail:
        reasons.append(f"the residuals are far smaller than the stated noise of the stop means "
                       f"(P(chi2 <= {chi2:.3g}) = {p_low:.2g} < {tail:g}"
                       + (", even with the model's bounded errors (the encoders') at zero"
                          if lower_weights is not None else "") + "): that noise is "
                       "overstated and the 1-sigma figures with it (base motion or correlated "
                       "samples widen the samples' spread, or a wrong noise=)")
    if offset is not None and scipy.stats.chi2.sf(offset, offset_dof) < tail:
        reasons.append(f"the estimate lies farther from the best fit of the same data than its "
                       f"own covariance allows (offset chi2 = {offset:.4g} on {offset_dof} dof, "
                       f"p < {tail:g}): an error of the method"
                       + (f"; {hint}" if hint else ""))
    ok = not reasons
    return Consistency(ok, bool(converged), None if chi2 is None else float(chi2),
                       int(dof if dof is not None else 0), p, f_dev, w_dev, "; ".join(reasons),
                       p_lower=p_low, offset_chi2=offset, offset_dof=offset_dof)


def judge(fit: Fit, method: str, f, w, std, layout: SensorLayout, earth: Earth,
          noise_source: str, C_bn=None, gyro_cov=None) -> Consistency:
    """The verdict on an estimator's result ``fit`` from the stop means it came from.

    ``f``, ``w`` (K, n) the stop means, ``std`` (K, 2n) their noise, ``noise_source`` where
    that came from (an assumed noise disables the chi-square tests). A one-step estimate
    (``fit.iterated`` False) is not judged on convergence; ``fit.ambiguity`` (other bias sets
    fit as well) and ``fit.cross`` above 5 sigma (far from the maximum-likelihood estimate)
    make it untrusted. ``gyro_cov`` (K, n, n), the gyros' sample covariance over each dwell,
    gives the motion test (:func:`motion_ratio`): a moving base fails the verdict whatever
    the chi-square, because the stop means and their noise then hold the motion. ``C_bn``
    (K, 3, 3), the stops' estimated attitudes, gives the gravity caveat
    (:func:`gravity_caveat`; not for an estimator that takes its attitudes from encoders).
    """
    accel = np.asarray(fit.accel, dtype=float).reshape(-1)
    gyro = np.asarray(fit.gyro, dtype=float).reshape(-1)
    converged = bool(fit.converged)
    cov = fit.covariance if fit.covariance is not None else fit.verdict_covariance
    # a one-step (linearised) estimate is not iterated: only its residuals can be judged
    cons = consistency(method, accel, gyro, f, w, std, layout, earth,
                       converged or not fit.iterated, fit.chi2, fit.dof, cov,
                       fit.chi2_lower_weights)
    if noise_source.startswith("assumed") and cons.p_value is not None:
        # the noise is a guess: a chi-square against it proves nothing either way
        cons = dataclasses.replace(cons, p_value=None, p_lower=None, offset_chi2=None,
                                   ok=cons.converged,
                                   reason="" if cons.converged else cons.reason)
    ratio = motion_ratio(gyro_cov, layout, earth)
    if ratio is not None:
        cons = dataclasses.replace(cons, motion_ratio=float(np.max(ratio)))
        moving = np.flatnonzero(ratio > MOTION_RATIO)
        if moving.size:
            why = (f"the base moves during stop(s) {(moving + 1).tolist()} (the gyros' "
                   f"body-rate variance is {np.max(ratio):.3g} times their noise variance; "
                   "still: about 1): the stop means and their spread hold the motion, so this "
                   "schedule cannot calibrate on this base; the Kalman filter with the gimbal "
                   "encoders can (rrins-mj align LOG --method kf)")
            cons = dataclasses.replace(cons, ok=False,
                                       reason="; ".join(r for r in (cons.reason, why) if r))
    needs_encoder = method in registry.names() and registry.get(method).needs_encoder
    if C_bn is not None and not needs_encoder:
        note = gravity_caveat(C_bn, std, layout, earth)
        if note:
            cons = dataclasses.replace(cons, caveats=(*cons.caveats, note))
    ambiguity, cross = fit.ambiguity, fit.cross
    if ambiguity is not None:
        why = (f"ambiguous: {ambiguity[1]} other set(s) of biases fit the data as well and "
               f"differ by up to {ambiguity[0]:.3g} sigma; gyro biases of "
               f"{np.max(np.abs(gyro)) / DPH:.3g} °/h (the Earth rate is "
               f"{earth.rate / DPH:.4g} °/h) are too large for these stops to "
               "separate: add stops (three or more, well spread)")
        cons = dataclasses.replace(cons, ok=False,
                                   reason="; ".join(r for r in (cons.reason, why) if r))
    if cross is not None and cross > 5.0:
        why = (f"it differs from the maximum-likelihood (joint) estimate by {cross:.3g} sigma: "
               "with gyro biases this large the per-combination equations have several "
               "roots; use method 'joint'")
        cons = dataclasses.replace(cons, ok=False,
                                   reason="; ".join(r for r in (cons.reason, why) if r))
    return cons


def check_information(cov: np.ndarray | None, method: str, K: int) -> None:
    """Refuse a silent garbage estimate when the check was skipped on a singular schedule."""
    if cov is not None and not np.all(np.isfinite(np.diag(cov))):
        raise UnobservableScheduleError(
            f"the {method!r} estimate is undetermined: the information matrix is singular "
            "(check=False skipped the observability check); run check_observability() for "
            "the reason and a stop to add", stops=tuple(range(K)), reason="singular system")
