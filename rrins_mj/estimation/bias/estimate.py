"""Zero-bias estimation of a redundant IMU from a few stationary stops.

Four estimators behind one entry point, :func:`estimate_biases`:

``"paper"``
    The paper's method exactly (docs/method.md §2): per 3-sensor combination, the invariant
    equations linearised by dropping the terms quadratic in the biases, 3 equations per stop
    in the 6 unknowns ``[a_c; eps_c]``; columns scaled by g (accelerometer unknowns) and
    omega_ie (gyro unknowns) before solving; a 6x6 solve for two stops, least squares for
    more; then each sensor's bias is the mean of its estimates over the combinations that
    contain it. Its linear system is one Newton step from zero biases on the exact
    equations, so it keeps a deterministic linearisation error (§6.6), reported as
    ``BiasEstimate.extras["linearisation_gap"]`` (exact minus paper). The paper's groups are
    benign (worst bias 2 %, 1 %, 6.7 % noise-free); on random observable pairs the median
    worst-bias error is ~10 % and 1 pair in 10 exceeds 50 %. With more than two
    stops the rows are also scaled (by g^2, omega_ie^2 and g omega_ie): the paper does not say
    how it weights its least squares; for two stops the scaling changes nothing.
``"exact"``
    The same per-combination scheme on the exact quadratic equations (not linearised), then
    the same averaging (each sensor's bias is the mean of its estimates over the combinations
    that contain it). Two stops: Newton on the square 6 x 6 system, started from the paper's
    solution. More stops: noise-weighted Gauss-Newton from zero biases; stop k's three
    equations ``z_k`` get the weight ``(D_k R_k D_k^T)^-1``, ``D_k = dz_k/dm_k`` at the
    current estimate (the equations' sensitivity to the combination's six measured means,
    ``= -dz_k/dx``) and ``R_k`` the noise covariance of those means. Per combination this is
    the maximum-likelihood weighting of the invariant equations (the stop attitudes
    eliminated); for two stops weights cannot change the solution of a square system, so the
    2-stop estimates are the unweighted ones. Not efficient: the plain average ignores the
    correlations between the combinations (they share sensors) and the parity information.
    Measured (``scripts/bench_efficiency.py``, paper noise): first-order std / CRLB 1.00-1.13
    per bias on the paper's groups, two 3-stop and a 6-stop schedule, Monte-Carlo RMS error /
    CRLB 0.98-1.13; the worst bias of random schedules is at 1.07-1.15 (2 stops) and
    1.01-1.13 (3, 4 and 6 stops). ("joint" is at the bound. With the paper's row scaling
    instead of the weights, 3-6 stops cost 10-30x the bound on the accelerometers.) An
    optimal (GLS) combination of the combinations' estimates would reach the bound to first
    order, but their cross-covariance is singular (6 n_comb estimates that depend on only
    (2n - 3) K independent quantities) with a schedule-dependent rank, and weights computed
    at a noisy estimate amplify that; its well-posed form is "joint" with
    ``BiasOptions(formulation="invariant")``.
``"joint"``
    Maximum likelihood for all 2n biases together with every stop's attitude, for the model
    ``m_k = [H C_nb_k f_n; H C_nb_k omega_ie_n] + b + e_k`` with ``e_k ~ N(0, R_k)`` (the
    model of the Cramér-Rao bound, :func:`~rrins_mj.estimation.information.bias_crlb`).
    Gauss-Newton with each stop's attitude eliminated by a Schur complement (so the solve is
    2n x 2n whatever K), started from zero biases and a TRIAD coarse alignment of each stop's
    raw means. Eliminating the attitude of a stop leaves the three invariant equations of
    docs/method.md §6.3 on the least-squares body vectors plus the parity equations (8 means - 3
    attitude angles = 3 invariants + 2 parity). ``formulation="invariant"`` implements §6.3
    literally (those equations, noise-weighted, Gauss-Newton on the biases alone); its
    information matrix is identical to the ML's and the estimates agree to ~1e-8 of the noise
    (tested). Covariance: the inverse reduced Fisher matrix at the solution, i.e. the CRLB
    at the estimated attitudes. ``options=BiasOptions(max_iter=1)`` (or ``linearised=True``)
    gives the one-step linearised variant (one Gauss-Newton step from zero biases and the
    coarse attitudes).
``"encoder"``
    Like "joint" but the stops' attitudes are ``C_bn_k = C_base E(q_k)`` with the gimbal
    encoder angles ``q_k`` (outer, middle, inner) known up to Gaussian errors of std
    ``encoder_sigma`` (default 1 arcsec, per axis, independent) and one unknown base attitude
    ``C_base``. The encoder errors are marginalised into the noise of each stop (first order,
    exact for the linearised model), so the unknowns are the 2n biases and 3 angles.

Noise: ``noise = (sigma_f, sigma_w)`` are the standard deviations of one stop's *mean*.
Without it (and without a :class:`~rrins_mj.io.stopmeans.StopMeans` that carries sample stds)
the weights are equal over stops and over the sensors of a kind, and the accelerometer/gyro
ratio (which matters for "joint", "encoder" and "exact" with more than two stops) and the
reported covariance are those of the paper's noise (5e-6 g and 5e-3 deg/h per sample, 6000
samples); ``BiasEstimate.noise_source`` says which was used.

Observability: with ``check=True`` the estimators first run
:func:`~rrins_mj.estimation.observability.check_observability` on the attitudes of a coarse
alignment of each stop's raw means (for "encoder": ``C_base E(q_k)``), because the true
attitudes are unknown in real use.

Where they live: this module checks the input and calls the estimator registered under
``method`` (:mod:`rrins_mj.estimation.registry`); "paper" and "exact" are in
:mod:`~rrins_mj.estimation.bias.per_combination`, "joint" in
:mod:`~rrins_mj.estimation.bias.joint` (its solver in :mod:`~rrins_mj.estimation.bias.ml`),
"encoder" in :mod:`~rrins_mj.estimation.bias.encoder`; the measurement model in
:mod:`~rrins_mj.estimation.bias.model` and the verdict in
:mod:`~rrins_mj.estimation.bias.verdict`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import (
    ConfigurationError,
    InconsistentEstimateWarning,
    UnobservableScheduleError,
)
from rrins_mj.core.frames import orthonormalize
from rrins_mj.core.tables import html_table, require_pandas
from rrins_mj.core.units import DPH, UG
from rrins_mj.estimation import registry
from rrins_mj.estimation.bias.ml import attitudes_after_estimate
from rrins_mj.estimation.bias.model import coarse_dcm, encoder_dcm
from rrins_mj.estimation.bias.verdict import MIN_NOISE_SAMPLES, Consistency, judge
from rrins_mj.estimation.information import (
    DEFAULT_ENCODER_SIGMA,
    EncoderModel,
    _layout,
    noise_std,
    paper_noise,
)
from rrins_mj.estimation.observability import ObservabilityReport, check_observability
from rrins_mj.estimation.registry import StopData
from rrins_mj.io.stopmeans import StopMeans

__all__ = ["BiasEstimate", "BiasOptions", "Formulation", "estimate_biases",
           "estimate_biases_batch"]

#: The two forms of the "joint" estimator (see :class:`BiasOptions`).
Formulation = Literal["ml", "invariant"]


@dataclass(frozen=True)
class BiasOptions:
    """The rarely changed settings of the bias estimators (``options=`` of
    :func:`estimate_biases` and :func:`estimate_biases_batch`).

    Attributes
    ----------
    max_iter : int, optional
        Iteration cap ("exact", "joint", "encoder": default 30). ``max_iter=1`` with
        "joint"/"encoder" is the one-step linearised estimator.
    tol : float
        Convergence: largest step of (accel bias / g, gyro bias / omega_ie, attitude rad).
    linearised : bool
        Same as ``max_iter=1`` (one Gauss-Newton step from zero biases, coarse attitudes).
    formulation : {"ml", "invariant"}
        "joint" only. "ml": maximum likelihood over biases and stop attitudes. "invariant":
        docs/method.md §6.3 literally, the invariant equations on the least-squares body
        vectors plus the parity equations, noise-weighted, Gauss-Newton on the biases alone.
        Both have the same information matrix (the CRLB) and agree to ~1e-8 of the noise.
    fail_below, warn_below : float
        Thresholds of the observability index (see ``check_observability``;
        :func:`estimate_biases` only).

    Raises
    ------
    ConfigurationError
        ``tol`` not a positive number, ``max_iter`` not an integer >= 1, an unknown
        ``formulation``.
    """

    max_iter: int | None = None
    tol: float = 1e-13
    linearised: bool = False
    formulation: Formulation = "ml"
    fail_below: float = 0.01
    warn_below: float = 0.2

    def __post_init__(self) -> None:
        tol = self.tol
        if not (isinstance(tol, (int, float, np.floating)) and np.isfinite(tol) and tol > 0):
            raise ConfigurationError(f"tol={tol!r} must be a positive number (the convergence "
                                     "threshold of the iteration, relative)")
        m = self.max_iter
        if m is not None and not (isinstance(m, (int, np.integer)) and m >= 1):
            raise ConfigurationError(f"max_iter={m!r} must be an integer >= 1")
        if self.formulation not in get_args(Formulation):
            raise ConfigurationError(f"unknown formulation {self.formulation!r}; choose 'ml' or "
                                     "'invariant' (method 'joint')")

    def iterations(self, default: int) -> int:
        """The iteration cap: ``max_iter``, else 1 when ``linearised``, else ``default``."""
        if self.max_iter is not None:
            return int(self.max_iter)
        return 1 if self.linearised else int(default)


def _options(options: BiasOptions | None) -> BiasOptions:
    if options is None:
        return BiasOptions()
    if not isinstance(options, BiasOptions):
        raise ConfigurationError(f"options must be a BiasOptions, got {type(options).__name__}")
    return options


@dataclass(frozen=True, eq=False)
class BiasEstimate:
    """Zero-bias estimate of the n accelerometers and n gyros.

    Attributes
    ----------
    accel : ndarray, shape (n,)
        Accelerometer biases, m/s^2.
    gyro : ndarray, shape (n,)
        Gyro biases, rad/s.
    covariance : ndarray, shape (2n, 2n) or None
        Covariance of ``[accel; gyro]`` (m/s^2, rad/s). "joint"/"encoder": inverse Fisher
        matrix at the solution (the CRLB at the estimated attitudes). "paper"/"exact": first-
        order propagation of the noise through the estimator (numerical Jacobian), i.e. the
        method's own covariance, not the bound.
    method : str
    per_combination : ndarray, shape (n_comb, 6) or None
        "paper"/"exact": ``[a_c (3), eps_c (3)]`` of each combination, in the order of the
        combination's sensors (m/s^2, rad/s).
    combinations : tuple of tuple of int
        The combinations (sensor indices) of ``per_combination``.
    residuals : ndarray
        "joint"/"encoder": measurement residuals ``m - model``, shape (K, 2n) [accel |
        gyro]. "paper"/"exact": residuals of the exact invariant equations at the estimate,
        shape (n_comb, K, 3), divided by (g^2, omega_ie^2, g omega_ie) (dimensionless).
    iterations : int
    converged : bool
    observability : ObservabilityReport or None
        Figures of the schedule (index, pair D/cos^3 L, condition number, CRLB std).
    C_bn : ndarray, shape (K, 3, 3) or None
        Estimated attitude of every stop ("joint", "encoder"), or the coarse attitudes.
    noise_source : str
        Where the weights/covariance noise came from.
    chi2 : float or None
        Sum of squared normalised residuals ("joint"/"encoder").
    dof : int or None
        Degrees of freedom of ``chi2``.
    consistency : Consistency or None
        The verdict on the estimate, with the numbers it rests on (converged; the chi-square,
        its degrees of freedom, p-value and the threshold ``p_min`` it is tested at; how far
        the compensated means are from a still IMU); :attr:`trusted` is its ``ok``. Every
        estimate of :func:`estimate_biases` has one.
    extras : dict
        Method-specific figures. "paper": ``linearisation_gap`` (2n,), the solution of the
        exact equations of the same system (same combinations, same row scaling; for two
        stops the "exact" estimate) minus this one on the same data: an estimate of the
        paper's deterministic linearisation error (m/s^2, rad/s), large for many pairs
        (docs/method.md §6.6).
    """
    accel: np.ndarray
    gyro: np.ndarray
    covariance: np.ndarray | None = None
    method: str = "joint"
    per_combination: np.ndarray | None = None
    combinations: tuple = ()
    residuals: np.ndarray | None = field(default=None, repr=False)
    iterations: int = 0
    converged: bool = True
    observability: ObservabilityReport | None = field(default=None, repr=False)
    C_bn: np.ndarray | None = field(default=None, repr=False)
    noise_source: str = ""
    chi2: float | None = None
    dof: int | None = None
    extras: dict = field(default_factory=dict, repr=False)
    consistency: Consistency | None = None

    def __post_init__(self) -> None:
        a = np.asarray(self.accel, dtype=float).reshape(-1)
        g = np.asarray(self.gyro, dtype=float).reshape(-1)
        if a.shape != g.shape:
            raise ConfigurationError(f"BiasEstimate.accel {a.shape} and gyro {g.shape} must "
                                     "have the same shape (n,)")
        object.__setattr__(self, "accel", a)
        object.__setattr__(self, "gyro", g)
        if self.method not in registry.names():
            raise ConfigurationError(f"BiasEstimate.method={self.method!r}; allowed: "
                                     f"{registry.names()}")
        if self.covariance is not None:
            P = np.asarray(self.covariance, dtype=float)
            if P.shape != (2 * a.size, 2 * a.size):
                raise ConfigurationError(f"BiasEstimate.covariance must have shape "
                                         f"({2 * a.size}, {2 * a.size}), got {P.shape}")
            object.__setattr__(self, "covariance", P)

    @property
    def n(self) -> int:
        """Number of sensors of each kind."""
        return self.accel.size

    @property
    def trusted(self) -> bool:
        """The verdict: True unless :attr:`consistency` says the estimate is not to be trusted
        (its ``reason`` says why)."""
        return self.consistency is None or self.consistency.ok

    @property
    def stds(self) -> np.ndarray | None:
        """sqrt of the covariance diagonal, shape (2n,), [m/s^2; rad/s] (None without one)."""
        if self.covariance is None:
            return None
        return np.sqrt(np.diag(self.covariance))

    def as_vector(self) -> np.ndarray:
        """``[accel; gyro]``, shape (2n,), m/s^2 and rad/s."""
        return np.concatenate([self.accel, self.gyro])

    def to_dict(self, earth: Earth | None = None) -> dict:
        """JSON-able result; SI values plus µg (:data:`~rrins_mj.core.units.UG`, standard
        gravity: the same at every site, so ``earth`` no longer changes it) and °/h."""
        del earth
        out = {
            "method": self.method,
            "accel_mps2": self.accel.tolist(), "gyro_radps": self.gyro.tolist(),
            "accel_ug": (self.accel / UG).tolist(),
            "gyro_dph": (self.gyro / DPH).tolist(),
            "iterations": int(self.iterations), "converged": bool(self.converged),
            "noise_source": self.noise_source,
            "chi2": None if self.chi2 is None else float(self.chi2),
            "dof": None if self.dof is None else int(self.dof),
            "trusted": bool(self.trusted),
            "consistency": None if self.consistency is None else self.consistency.to_dict(),
        }
        if self.covariance is not None:
            s = np.sqrt(np.diag(self.covariance))
            out["covariance_si"] = self.covariance.tolist()
            out["std_accel_mps2"] = s[:self.n].tolist()
            out["std_gyro_radps"] = s[self.n:].tolist()
            out["std_accel_ug"] = (s[:self.n] / UG).tolist()
            out["std_gyro_dph"] = (s[self.n:] / DPH).tolist()
        if self.per_combination is not None:
            out["combinations"] = [list(c) for c in self.combinations]
            out["per_combination_accel_mps2"] = self.per_combination[:, :3].tolist()
            out["per_combination_gyro_radps"] = self.per_combination[:, 3:].tolist()
        if self.observability is not None:
            out["observability"] = self.observability.to_dict()
        for k, v in self.extras.items():
            out[k] = np.asarray(v).tolist()
        return out

    def verdict(self) -> str:
        """One line: whether the estimate is to be trusted, and why."""
        if self.consistency is None:
            return "no verdict (the estimate carries no consistency test)"
        return self.consistency.summary()

    def table_columns(self) -> dict[str, np.ndarray]:
        """Per sensor the estimate and its 1-sigma (NaN without a covariance), shape (n,) each:
        ``sensor`` (1-based), in µg and °/h, then SI."""
        s = self.stds if self.stds is not None else np.full(2 * self.n, np.nan)
        sa, sg = s[:self.n], s[self.n:]
        return {"sensor": np.arange(1, self.n + 1),
                "accel_ug": self.accel / UG, "std_accel_ug": sa / UG,
                "gyro_dph": self.gyro / DPH, "std_gyro_dph": sg / DPH,
                "accel_mps2": self.accel, "std_accel_mps2": sa,
                "gyro_radps": self.gyro, "std_gyro_radps": sg}

    def to_dataframe(self) -> Any:
        """One row per sensor: :meth:`table_columns` (needs ``rrins-mj[pandas]``); ``attrs``
        holds ``method``, ``trusted`` and ``verdict``.

        Returns
        -------
        pandas.DataFrame, shape (n, 9)
        """
        pd = require_pandas()
        df = pd.DataFrame(self.table_columns())
        df.attrs.update({"method": self.method, "trusted": self.trusted,
                         "verdict": self.verdict()})
        return df

    def _repr_html_(self) -> str:
        c = self.table_columns()

        def sd(v: float) -> str:                # no covariance: no 1-sigma to show
            return f"{v:.3g}" if np.isfinite(v) else "–"

        rows = [(int(c["sensor"][i]), f"{c['accel_ug'][i]:.3f}", sd(c["std_accel_ug"][i]),
                 f"{c['gyro_dph'][i]:.5f}", sd(c["std_gyro_dph"][i])) for i in range(self.n)]
        return html_table(("sensor", "accel bias, µg", "1σ, µg", "gyro bias, °/h", "1σ, °/h"),
                          rows, caption=f"Bias estimate ({self.method}): {self.verdict()}")


def _positive(value: object, name: str, unit: str) -> float:
    """``value`` as a finite float > 0, else a ConfigurationError naming ``name``."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not (math.isfinite(v) and v > 0):
        raise ConfigurationError(f"{name} = {value}: give a finite number of {unit} > 0")
    return v


def _unpack(f, w, axes, noise, encoder, dcm_encoder):
    noise_source = "given"
    if isinstance(f, StopMeans):
        sm = f
        if w is not None:
            raise ConfigurationError("estimate_biases: give either a StopMeans or (f, w) "
                                     "arrays, not both (w must be None with a StopMeans)")
        f, w = sm.accel, sm.gyro
        if axes is None and sm.axes is not None:
            axes = sm.axes
        if encoder is None and dcm_encoder is None and sm.encoder is not None:
            encoder = sm.encoder
        if noise is None and sm.accel_std is not None and sm.gyro_std is not None:
            few = np.flatnonzero(np.asarray(sm.count) < MIN_NOISE_SAMPLES)
            if few.size:
                raise ConfigurationError(
                    f"stop(s) {(few + 1).tolist()} have fewer than {MIN_NOISE_SAMPLES} "
                    "samples: the noise of their means cannot be measured reliably from the "
                    "data; dwell longer, or pass noise=(sigma_f, sigma_w), the standard "
                    "deviation of each stop's mean")
            sf, sw = sm.accel_mean_noise, sm.gyro_mean_noise
            assert sf is not None and sw is not None          # the stds are there (above)
            if np.all(np.isfinite(sf)) and np.all(sf > 0) and np.all(np.isfinite(sw)) \
                    and np.all(sw > 0):
                noise = (sf, sw)
                noise_source = "StopMeans: sample std / sqrt(count)"
                corr = sm.correlated
                if corr is not None and np.any(corr):
                    stops = (np.flatnonzero(np.any(corr, axis=1)) + 1).tolist()
                    noise_source += (f"; block means where the samples are correlated "
                                     f"({int(np.count_nonzero(corr))} of {corr.size} means, "
                                     f"stop(s) {stops})")
    elif w is None:
        raise ConfigurationError("estimate_biases: w (gyro means, (K, n) rad/s) is missing; "
                                 "pass f, w arrays or a StopMeans")
    return f, w, axes, noise, encoder, dcm_encoder, noise_source


def _validate(f, w, layout, batch=False):
    try:
        f = np.asarray(f, dtype=float)
        w = np.asarray(w, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError("f and w must be numeric arrays of per-stop means (m/s^2, "
                                 "rad/s)") from None
    nd = 3 if batch else 2
    what = "(M, K, n)" if batch else "(K, n)"
    if f.ndim != nd or w.shape != f.shape:
        raise ConfigurationError(
            f"f and w must be {what} per-stop means (m/s^2, rad/s) of the same shape; got "
            f"f {f.shape}, w {w.shape}")
    if f.shape[-1] != layout.n:
        raise ConfigurationError(
            f"f and w have {f.shape[-1]} sensors per stop but the layout {layout.name!r} has "
            f"{layout.n}; pass axes= matching the data")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(w))):
        raise ConfigurationError("f or w contains non-finite values (NaN/inf)")
    if f.shape[-2] < 1:
        raise ConfigurationError("f and w have no stops (K = 0)")
    return f, w


def _check_units(f, w, layout, earth):
    """Refuse means that are clearly not m/s^2 and rad/s of a still IMU, naming the cause."""
    P = layout.pinv
    fn = np.linalg.norm(f @ P.T, axis=-1) / earth.gravity     # ~1 for a still IMU
    wn = np.linalg.norm(w @ P.T, axis=-1) / earth.rate        # ~1 (more with large biases)
    f_abs, w_abs = fn * earth.gravity, wn * earth.rate
    if np.all((f_abs < 10 * earth.rate) & (np.abs(w_abs / earth.gravity - 1.0) < 0.5)):
        raise ConfigurationError("the accelerometer means look like gyro data and the gyro "
                                 "means like accelerometer data: are f and w swapped?")
    if np.any((fn < 0.5) | (fn > 2.0)):
        k = int(np.argmax(np.abs(np.log(np.maximum(fn, 1e-300)))))
        hint = (" (in g? multiply by the gravity in m/s^2)" if abs(fn[k] * earth.gravity - 1)
                < 0.5 else "")
        raise ConfigurationError(
            f"the accelerometer means of stop {k + 1} have magnitude {fn[k] * earth.gravity:.4g} "
            f"m/s^2, not about g = {earth.gravity:.4g}: give the specific force of a still IMU in "
            f"m/s^2{hint}")
    if np.any(wn > 1e4):
        k = int(np.argmax(wn))
        hint = (" (in °/h? multiply by pi/180/3600)" if 0.2 < wn[k] * earth.rate /
                (earth.rate * 180 / np.pi * 3600) < 5 else "")
        raise ConfigurationError(
            f"the gyro means of stop {k + 1} have magnitude {wn[k] * earth.rate:.4g} rad/s, "
            f"{wn[k]:.3g} times the Earth rate: give angular rates of a still IMU in rad/s"
            f"{hint}")


def _encoder_inputs(method: str, encoder, dcm_encoder, encoder_sigma,
                    K: int) -> tuple[np.ndarray, EncoderModel]:
    """The encoders' ``C`` (K, 3, 3) and error model for an estimator that needs them."""
    if encoder is None and dcm_encoder is None:
        raise ConfigurationError(f"method {method!r} needs the gimbal encoder angles "
                                 "(encoder=(K, 3) rad) or dcm_encoder=(K, 3, 3)")
    E = encoder_dcm(encoder, dcm_encoder, K)
    if not np.all(np.isfinite(E)):
        raise ConfigurationError(f"method {method!r} needs finite gimbal encoder angles; "
                                 "the log's are NaN or inf (a recorded log without "
                                 "encoders?): use method 'joint'")
    enc = EncoderModel.coerce(encoder_sigma)
    if enc is None:
        raise ConfigurationError("encoder_sigma must be a std in rad or an EncoderModel")
    # with only dcm_encoder, the per-axis error model takes the gimbal angles from the
    # DCMs (gimbal_axes_n; ambiguous only at gimbal lock, pitch = +-90 deg)
    return E, enc


def _observability(f, w, std, layout, earth: Earth, noise, method: str, E, enc, check: bool,
                   opts: BiasOptions) -> tuple[np.ndarray, ObservabilityReport]:
    """The observability of the schedule on measured data: on the coarse attitudes of the
    raw means (or base x encoders), raising or warning when ``check``; returns the attitudes
    judged and the report."""
    K = f.shape[0]
    aided = E is not None
    C_chk = coarse_dcm(f, w, earth, layout)
    if aided:
        C_base = orthonormalize(np.sum(C_chk @ np.swapaxes(E, -1, -2), axis=0))
        C_chk = C_base @ E
    kw = dict(earth=earth, axes=layout, noise=noise, method=method, fail_below=opts.fail_below,
              warn_below=opts.warn_below)
    report = check_observability(C_chk, encoder=enc, raise_error=False, warn=False, **kw)
    if check and report.status == "fail" and report.reason != "pole" and K >= 2 and \
            not aided:
        # the coarse attitudes of the raw means can be wrong by degrees when the gyro biases
        # are large (their heading comes from the gyros): judge the schedule again on the
        # attitudes of a joint estimate before refusing it
        C_est = attitudes_after_estimate(f, w, std, layout, earth, opts.tol)
        if C_est is not None:
            again = check_observability(C_est, raise_error=False, warn=False, **kw)
            if again.status != "fail":
                C_chk, report = C_est, again
    if check and report.status != "ok":   # raise or warn, with the full message
        report = check_observability(C_chk, encoder=enc, raise_error=True, warn=True,
                                     stacklevel=4, **kw)
    return C_chk, report


def estimate_biases(f, w=None, *, earth: Earth, axes=None, method: str = "joint", noise=None,
                    encoder=None, dcm_encoder=None, encoder_sigma=DEFAULT_ENCODER_SIGMA,
                    check: bool = True, covariance: bool = True,
                    gyro_bias_bound: float | None = None,
                    options: BiasOptions | None = None) -> BiasEstimate:
    """Estimate the zero biases of n accelerometers and n gyros from K stationary stops.

    Parameters
    ----------
    f : ndarray, shape (K, n), or StopMeans
        Accelerometer means per stop, m/s^2; or a :class:`~rrins_mj.io.stopmeans.StopMeans`
        (then ``w`` is None and noise, axes and encoder angles default from it).
    w : ndarray, shape (K, n)
        Gyro means per stop, rad/s.
    earth : Earth
        The site's g, L and Earth rate (the invariant equations need the true ones, §6.5).
    axes : (n, 3) array, SensorLayout, layout name or None (tetrahedron)
    method : {"paper", "exact", "joint", "encoder"}
        See the module docstring.
    noise : (sigma_f, sigma_w), optional
        Std of one stop's mean (m/s^2, rad/s), each a scalar, (n,) or (K, n). None: from the
        StopMeans, else equal weights with the paper's noise (see the module docstring).
    encoder : ndarray, shape (K, 3), optional
        Gimbal encoder angles (outer, middle, inner), rad, for method "encoder".
    dcm_encoder : ndarray, shape (K, 3, 3), optional
        Or the encoders' ``Rz(q0) Rx(q1) Ry(q2)`` directly.
    encoder_sigma : float or EncoderModel
        Encoder angle error std, rad (default 1 arcsec), per axis, independent; the verdict
        takes it as a bound (better encoders pass its chi-square in both tails).
    check : bool
        Run :func:`~rrins_mj.estimation.observability.check_observability` first (raises
        :class:`~rrins_mj.core.exceptions.UnobservableScheduleError`, warns on near-singular).
    covariance : bool
        Compute the covariance (for "paper"/"exact" by a numerical Jacobian).
    gyro_bias_bound : float, optional
        The largest gyro bias the sensors can have, rad/s (e.g. from the data sheet). With
        gyro biases above 5 % of the Earth rate the invariant equations of a few stops can
        have several solutions; "joint" (and the cross-check of "exact") then restarts from
        other gyro biases within this bound (default: 3 times the estimate or twice the Earth
        rate, whichever is larger) and marks the estimate ambiguous, not to be trusted, when
        another solution within it fits as well.
    options : BiasOptions, optional
        The rarely changed settings: iteration cap and tolerance, the one-step linearised
        variant, the "joint" formulation, the observability thresholds.

    Returns
    -------
    BiasEstimate
        With its verdict (``consistency``, ``trusted``); an estimate not to be trusted also
        warns (:class:`~rrins_mj.core.exceptions.InconsistentEstimateWarning`).

    Raises
    ------
    ConfigurationError
        Bad shapes, unknown method, missing encoder data.
    UnobservableScheduleError
        The schedule cannot determine the biases (the message says which stops, why, and a
        stop to add).
    """
    spec = registry.get(method)
    opts = _options(options)
    if gyro_bias_bound is not None:
        gyro_bias_bound = _positive(gyro_bias_bound, "gyro_bias_bound", "rad/s")
    if not isinstance(earth, Earth):
        raise ConfigurationError("earth must be an rrins_mj.Earth (e.g. Earth.paper())")
    gyro_cov = f.gyro_cov if isinstance(f, StopMeans) else None
    f, w, axes, noise, encoder, dcm_encoder, noise_source = _unpack(
        f, w, axes, noise, encoder, dcm_encoder)
    layout = _layout(axes)
    f, w = _validate(f, w, layout)
    if not earth.rate > 0:
        raise ConfigurationError(f"Earth.rate = {earth.rate!r} rad/s: the bias estimators need "
                                 "a rotating Earth (the gyros see nothing else); give the "
                                 "site's Earth rate, 7.292e-5 rad/s")
    _check_units(f, w, layout, earth)
    K, n = f.shape
    if noise is None:
        noise_source = ("assumed: equal weights, the paper's noise (5e-6 g, 5e-3 °/h per "
                        "sample, 6000 samples); pass noise= for a real covariance")
        noise = paper_noise(earth)
    std = noise_std(noise, K, n, earth)
    E, enc = (_encoder_inputs(method, encoder, dcm_encoder, encoder_sigma, K)
              if spec.needs_encoder else (None, None))
    C_chk, report = _observability(f, w, std, layout, earth, noise, method, E, enc, check, opts)
    data = StopData(f, w, std, layout, earth, opts.iterations(spec.default_max_iter),
                    float(opts.tol), bool(covariance), E, enc,
                    {"formulation": opts.formulation, "gyro_bias_bound": gyro_bias_bound})
    try:
        fit = spec.fit(data)
    except np.linalg.LinAlgError as exc:
        raise UnobservableScheduleError(
            f"the {method!r} estimator hit a singular system ({exc}); the schedule does not "
            f"determine the biases: run check_observability() for the reason and a stop to add",
            stops=tuple(range(K)), reason="singular system") from None
    extras = dict(fit.extras)
    if fit.ambiguity is not None:
        extras.update(ambiguity_sigma=fit.ambiguity[0], ambiguous_solutions=fit.ambiguity[1])
    verdict = judge(fit, method, f, w, std, layout, earth, noise_source,
                    C_bn=C_chk if fit.C_bn is None else fit.C_bn, gyro_cov=gyro_cov)
    if not verdict.ok:
        warnings.warn(f"the {method!r} bias estimate is not to be trusted: {verdict.reason}",
                      InconsistentEstimateWarning, stacklevel=2)
    return BiasEstimate(fit.accel, fit.gyro, fit.covariance, method, fit.per_combination,
                        fit.combinations, fit.residuals, fit.iterations, bool(fit.converged),
                        report, C_chk if fit.C_bn is None else fit.C_bn, noise_source,
                        fit.chi2, fit.dof, extras=extras, consistency=verdict)


def estimate_biases_batch(f, w, *, earth: Earth, axes=None, method: str = "joint", noise=None,
                          encoder=None, dcm_encoder=None,
                          encoder_sigma=DEFAULT_ENCODER_SIGMA,
                          options: BiasOptions | None = None) -> dict:
    """Vectorised estimates for M independent data sets (Monte Carlo); no checks.

    Parameters
    ----------
    f, w : ndarray, shape (M, K, n)
        Per-stop means of M runs, m/s^2 and rad/s.
    earth, axes, method, noise, encoder, dcm_encoder, encoder_sigma, options
        As in :func:`estimate_biases` (``noise`` None: the paper's; encoder arrays are shared
        by every run; the observability thresholds of ``options`` are not used).

    Returns
    -------
    dict
        ``accel`` (M, n) m/s^2, ``gyro`` (M, n) rad/s, ``converged`` (M,) bool,
        ``iterations`` int.
    """
    spec = registry.get(method)
    opts = _options(options)
    layout = _layout(axes)
    f, w = _validate(f, w, layout, batch=True)
    M, K, n = f.shape
    std = noise_std(paper_noise(earth) if noise is None else noise, K, n, earth)
    E, enc = (_encoder_inputs(method, encoder, dcm_encoder, encoder_sigma, K)
              if spec.needs_encoder else (None, None))
    data = StopData(f, w, std, layout, earth, opts.iterations(spec.default_max_iter),
                    float(opts.tol), False, E, enc, {"formulation": opts.formulation})
    out = spec.fit_batch(data)
    return {"accel": out["accel"], "gyro": out["gyro"],
            "converged": np.asarray(out["converged"]), "iterations": int(out["iterations"])}
