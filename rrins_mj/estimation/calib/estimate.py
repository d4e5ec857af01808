"""The encoder-aided systematic calibration: Gauss-Newton maximum likelihood at the bound.

:func:`calibrate` fits every parameter of the calibration model
(:mod:`rrins_mj.estimation.calib.model`: per sensor scale factor, two misalignment angles,
bias, optionally the accelerometers' quadratic coefficient; and the base attitude unless it
is known) to the stop means and the slews' gyro increments of :class:`CalibData` by weighted
least squares. With Gaussian noise that is the maximum-likelihood estimate; its Fisher
information ``F = J^T Sigma^-1 J`` at the fit, inverted, is the Cramér-Rao bound (the
covariance it reports), and the chi-square ``r^T Sigma^-1 r`` of the residuals on ``Nz - P``
degrees of freedom gives the two-sided consistency verdict of
:mod:`rrins_mj.estimation.bias.verdict`.

Noise: white noise of the stop means (``std``) and of the increments (``slew_std``), and,
with ``CalibOptions.encoder_sigma`` > 0, the encoders' attitude errors, marginalised into the
full covariance of the readings (:mod:`rrins_mj.estimation.calib.noise`), whose inverse
enters through the Woodbury identity. The covariance is evaluated at the current base
attitude and the nominal axes (the parameters move it by parts per 10^4 of itself).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError, UnobservableScheduleWarning
from rrins_mj.core.frames import orthonormalize
from rrins_mj.core.tables import html_table, require_pandas
from rrins_mj.estimation.bias.model import coarse_dcm, jacobi_solve, rotvec_to_dcm
from rrins_mj.estimation.bias.verdict import CONSISTENCY_P_MIN, chi2_tails, quadratic_form_cdf
from rrins_mj.estimation.calib.data import CalibData
from rrins_mj.estimation.calib.model import (
    CalibGeometry,
    CalibParams,
    ParamLayout,
    calib_jacobian,
    calib_readings,
)
from rrins_mj.estimation.calib.noise import exact_encoder_weights, weighted_gram
from rrins_mj.estimation.calib.observability import check_calibration, weak_groups
from rrins_mj.estimation.information import sym_inverse

__all__ = ["CalibOptions", "Calibration", "calibrate", "initial_base"]


@dataclass(frozen=True)
class CalibOptions:
    """How :func:`calibrate` fits.

    Attributes
    ----------
    quadratic : bool
        Estimate the accelerometers' quadratic coefficients (needs three distinct inputs per
        accelerometer).
    lever : bool
        Estimate each accelerometer's lever arm and the accelerometers' time offset, from the
        accelerometer increments through the slews (:attr:`CalibData.slew_dvel`).
    base_dcm : ndarray, shape (3, 3), or None
        The base attitude when it is known (then it is not estimated).
    encoder_sigma : float
        Std of each stop's encoder attitude error per axis, rad (0: exact encoders).
    max_iter : int
        Gauss-Newton iterations at most.
    tol : float
        Converged when every step is below ``tol`` times the parameter's conditional
        standard deviation ``1 / sqrt(F_ii)``.
    check : bool
        Refuse a schedule that leaves parameters undetermined
        (:func:`~rrins_mj.estimation.calib.observability.check_calibration`), and warn
        (``UnobservableScheduleWarning``) when a group's bound exceeds its typical size
        (:func:`~rrins_mj.estimation.calib.observability.weak_groups`).
    null_tol : float
        Eigenvalue of the Jacobi-scaled Fisher information, relative to its largest, below
        which a direction is undetermined.
    p_min : float
        Size of the two-sided chi-square test (each tail at ``p_min / 2``).
    chunk : int
        Data sets fitted together (bounds the memory of the batch).
    fixed : tuple of str
        Parameter groups held at their nominal value (zero) instead of estimated, e.g.
        ``("accel scale", "accel misalignment", "gyro scale", "gyro misalignment")`` for a
        bias-only fit; their bound is reported as 0 and they take no degree of freedom.
    """

    quadratic: bool = False
    lever: bool = False
    base_dcm: np.ndarray | None = None
    encoder_sigma: float = 0.0
    max_iter: int = 20
    tol: float = 1e-6
    check: bool = True
    null_tol: float = 1e-10
    p_min: float = CONSISTENCY_P_MIN
    chunk: int = 32
    fixed: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not (np.isfinite(self.encoder_sigma) and self.encoder_sigma >= 0):
            raise ConfigurationError(f"CalibOptions.encoder_sigma={self.encoder_sigma!r} must "
                                     "be a finite angle >= 0 in rad")
        if self.max_iter < 1 or self.chunk < 1 or not 0 < self.p_min < 1:
            raise ConfigurationError("CalibOptions: max_iter and chunk must be >= 1 and p_min "
                                     "in (0, 1)")
        if self.base_dcm is not None and np.shape(self.base_dcm) != (3, 3):
            raise ConfigurationError("CalibOptions.base_dcm must be a (3, 3) rotation matrix")
        groups = ParamLayout(1, quadratic=self.quadratic, lever=self.lever).slices
        bad = [g for g in self.fixed if g not in groups or g == "base attitude"]
        if bad:
            raise ConfigurationError(f"CalibOptions.fixed: unknown group(s) {bad}; known: "
                                     f"{', '.join(g for g in groups if g != 'base attitude')}")

    def param_layout(self, n: int) -> ParamLayout:
        """The parameters these options estimate for n sensors of each kind."""
        return ParamLayout(n, quadratic=self.quadratic, base=self.base_dcm is None,
                           lever=self.lever)

    def free(self, layout: ParamLayout) -> np.ndarray:
        """Which parameters of ``layout`` are estimated (not :attr:`fixed`), bool (P,)."""
        out = np.ones(layout.size, bool)
        for g in self.fixed:
            out[layout.slices[g]] = False
        return out


@dataclass(frozen=True, eq=False)
class Calibration:
    """The result of :func:`calibrate` (leading dimensions: one entry per data set).

    Attributes
    ----------
    layout : ParamLayout
        What was estimated; ``layout.names()`` labels the parameter vector.
    x : ndarray, shape (..., P)
        The estimate, SI (its base-attitude entries are 0: the base is ``C_base``).
    C_base : ndarray, shape (..., 3, 3)
        The base attitude (estimated, or the known one).
    covariance : ndarray, shape (..., P, P)
        The Cramér-Rao bound at the estimate (inverse Fisher information); the base block is
        that of ``phi`` in ``C_base_est = Rot(-phi) C_base_true``.
    fisher : ndarray, shape (..., P, P)
    chi2 : ndarray, shape (...)
        Whitened residual sum of squares at the estimate.
    dof : int
        Readings minus parameters.
    p_value, p_lower : ndarray, shape (...)
        Upper and lower tail of the chi-square: the upper against ``chi2_dof`` (encoder errors
        of the stated ``encoder_sigma``, the worst case), the lower, with ``encoder_sigma``
        > 0, against the distribution with exact encoders
        (:func:`~rrins_mj.estimation.calib.noise.exact_encoder_weights`): the stated value is
        a bound, and better encoders pass.
    converged : ndarray of bool, shape (...)
    ok : ndarray of bool, shape (...)
        Converged and both tails at least ``p_min / 2``.
    iterations : int
    p_min : float
    fixed : tuple of str
        The groups held at zero (:attr:`CalibOptions.fixed`), their bound 0.
    """

    layout: ParamLayout
    x: np.ndarray
    C_base: np.ndarray
    covariance: np.ndarray
    fisher: np.ndarray
    chi2: np.ndarray
    dof: int
    p_value: np.ndarray
    p_lower: np.ndarray
    converged: np.ndarray
    ok: np.ndarray
    iterations: int
    p_min: float = CONSISTENCY_P_MIN
    fixed: tuple[str, ...] = ()

    @property
    def std(self) -> np.ndarray:
        """The bound's standard deviation of every parameter, SI, shape (..., P)."""
        return np.sqrt(np.diagonal(self.covariance, axis1=-2, axis2=-1))

    @property
    def params(self) -> CalibParams:
        """The sensor parameters of a single data set."""
        if self.x.ndim != 1:
            raise ConfigurationError("Calibration.params is for one data set; index x instead")
        return CalibParams.from_vector(self.x, self.layout)

    def reason(self) -> str:
        """Why a single data set's result is not to be trusted ("" when it is)."""
        tail = self.p_min / 2
        out = []
        if not bool(np.all(self.converged)):
            out.append("the Gauss-Newton iteration did not converge")
        if bool(np.any(self.p_value < tail)):
            out.append(f"the residuals are far larger than the noise (p < {tail:g}): the data "
                       "do not fit the model (an error term it lacks, base motion, a wrong "
                       "noise level or Earth model)")
        if bool(np.any(self.p_lower < tail)):
            out.append(f"the residuals are far smaller than the stated noise (P(chi2 <= "
                       f"{float(np.min(self.chi2)):.4g}) < {tail:g}, even with exact encoders): "
                       "the noise is overstated, and the bound with it")
        return "; ".join(out)

    def to_dict(self) -> dict:
        """One data set's result, JSON-ready, in edge units (ppm, arcsec, µg, °/h, µg/g²):
        per parameter its name, estimate and bound, then the base attitude and the verdict."""
        if self.x.ndim != 1:
            raise ConfigurationError("Calibration.to_dict is for one data set")
        u = self.layout.edge_units()
        return {"parameters": [{"name": name, "value": float(v), "std": float(sd)}
                               for name, v, sd in zip(self.layout.names(), self.x / u,
                                                      self.std / u, strict=True)],
                "units": {"scale": "ppm", "misalignment": "arcsec", "accel bias": "ug",
                          "gyro bias": "dph", "quadratic": "ug/g2", "base attitude": "arcsec"},
                "base_dcm": self.C_base.tolist(), "chi2": float(self.chi2), "dof": self.dof,
                "p_value": float(self.p_value), "p_lower": float(self.p_lower),
                "converged": bool(self.converged), "ok": bool(self.ok),
                "iterations": self.iterations, "reason": self.reason()}

    def unit_labels(self) -> list[str]:
        """Each parameter's edge unit as text (ppm, arcsec, µg, °/h, µg/g², mm, ms)."""
        label = {"scale": "ppm", "misalignment": "arcsec", "quadratic": "µg/g²",
                 "attitude": "arcsec", "arm": "mm", "offset": "ms"}
        out = []
        for name in self.layout.names():
            what = "misalignment" if "misalignment" in name else "arm" if "lever arm" in name \
                else name.split()[-1]
            out.append(("µg" if name.startswith("accel") else "°/h") if what == "bias" else
                       label.get(what, "arcsec"))
        return out

    def verdict(self) -> str:
        """One line on a single data set: the chi-square and whether to trust the result."""
        return (f"chi2 = {float(self.chi2):.4g} on {self.dof} dof, p = "
                f"{float(self.p_value):.3g}: " + ("consistent" if bool(self.ok) else
                                                   "NOT TO BE TRUSTED: " + self.reason()))

    def summary(self) -> str:
        """One line per parameter in edge units: estimate and bound (one data set)."""
        units = self.layout.edge_units()
        lines = [self.verdict()]
        std = self.std
        for i, (name, unit) in enumerate(zip(self.layout.names(), self.unit_labels(),
                                             strict=True)):
            lines.append(f"{name:28s} {self.x[i] / units[i]:12.4f} ± {std[i] / units[i]:.3g} "
                         f"{unit}")
        return "\n".join(lines)

    def to_dataframe(self) -> Any:
        """One row per parameter of a single data set (needs ``rrins-mj[pandas]``): ``name``,
        ``value`` and ``std`` (the bound's 1-sigma) in the row's edge ``unit``; ``attrs``
        holds ``chi2``, ``dof``, ``p_value``, ``p_lower``, ``ok`` and ``verdict``.

        Returns
        -------
        pandas.DataFrame, shape (P, 4)
        """
        if self.x.ndim != 1:
            raise ConfigurationError("Calibration.to_dataframe is for one data set; index x "
                                     "instead")
        pd = require_pandas()
        u = self.layout.edge_units()
        df = pd.DataFrame({"name": self.layout.names(), "value": self.x / u,
                           "std": self.std / u, "unit": self.unit_labels()})
        df.attrs.update({"chi2": float(self.chi2), "dof": self.dof,
                         "p_value": float(self.p_value), "p_lower": float(self.p_lower),
                         "ok": bool(self.ok), "verdict": self.verdict()})
        return df

    def _repr_html_(self) -> str:
        if self.x.ndim != 1:
            return html_table(("data sets", "parameters"), [(self.x.shape[:-1], self.x.shape[-1])],
                              caption="Calibration of several data sets (index one to see it)")
        u = self.layout.edge_units()
        rows = [(name, f"{v:.4f}", f"{sd:.3g}", unit) for name, v, sd, unit in
                zip(self.layout.names(), self.x / u, self.std / u, self.unit_labels(),
                    strict=True)]
        return html_table(("parameter", "estimate", "1σ (bound)", "unit"), rows,
                          caption=f"Systematic calibration: {self.verdict()}")


def _normal(z, x, C_base, geo, var, layout, sigma, free):
    """Fisher information, gradient ``J^T Sigma^-1 r`` and chi-square at (x, C_base); the
    rows and columns of the fixed parameters (``~free``) are those of the identity and 0."""
    r = z - calib_readings(x, C_base, geo, layout)
    Jac = calib_jacobian(x, C_base, geo, layout) * free
    M = weighted_gram(geo, C_base, var, sigma, np.concatenate([Jac, r[..., None]], axis=-1))
    F = M[..., :-1, :-1] + np.diag((~free).astype(float))
    return F, M[..., :-1, -1], M[..., -1, -1]


def initial_base(data: CalibData) -> np.ndarray:
    """The base attitude of the stops' coarse alignments, ``C_base ~ C_bn_k E_k^T`` averaged
    and orthonormalised, shape (..., 3, 3)."""
    Cc = coarse_dcm(data.f, data.w, data.earth, data.layout)
    return orthonormalize(np.sum(Cc @ np.swapaxes(data.encoder_dcm, -1, -2), axis=-3))


def _fit_chunk(z, geo, C0, var, layout, opts, free):
    x = np.zeros(z.shape[:-1] + (layout.size,))
    C_base = C0
    conv = np.zeros(z.shape[:-1], bool)
    it = 0
    cb = layout.slices.get("base attitude")
    for it in range(1, opts.max_iter + 1):  # noqa: B007 (it is returned)
        F, g, _ = _normal(z, x, C_base, geo, var, layout, opts.encoder_sigma, free)
        dx = jacobi_solve(F, g)
        dx = np.where(conv[..., None], 0.0, dx)
        step = np.max(np.abs(dx) * np.sqrt(np.diagonal(F, axis1=-2, axis2=-1)), axis=-1)
        x = x + dx
        if cb is not None:
            C_base = rotvec_to_dcm(-x[..., cb]) @ C_base
            x[..., cb] = 0.0
        conv = conv | (step < opts.tol)
        if np.all(conv):
            break
    F, _, chi2 = _normal(z, x, C_base, geo, var, layout, opts.encoder_sigma, free)
    return x, C_base, F, chi2, conv, it


def _warn_weak(std: np.ndarray, layout: ParamLayout, data: CalibData) -> None:
    """Warn of the groups the schedule sees too poorly to tell from zero."""
    weak = weak_groups(std, layout)
    if not weak:
        return
    units = layout.edge_units()
    label = {"scale": " ppm", "misalignment": " arcsec", "quadratic": " µg/g²", "arm": " mm",
             "offset": " ms"}
    parts = []
    for group, worst, typical in weak:
        u = units[layout.slices[group].start]
        what = group.split()[-1]
        unit = label.get(what, " µg" if group == "accel bias" else " °/h")
        parts.append(f"{group} only to {worst / u:.3g}{unit} (1 sigma; typically "
                     f"{typical / u:.3g}{unit})")
    hint = (": measure the gyro increments through the slews (slew_dtheta), which see the "
            "gyro scale factors and misalignments" if data.slew_start.size == 0
            and any(g.startswith("gyro") for g, _, _ in weak) else "")
    what = "these stops and slews" if data.slew_start.size else "these stops"
    warnings.warn(f"{what} determine {', '.join(parts)}{hint}",
                  UnobservableScheduleWarning, stacklevel=3)


def _chunk_geometry(geo: CalibGeometry, M: int, sl: slice | int) -> CalibGeometry:
    """Data sets ``sl`` of the geometry (an int: one, without leading dimensions)."""
    def part(a: np.ndarray, tail: int) -> np.ndarray:
        return np.broadcast_to(a, (M,) + a.shape[a.ndim - tail:])[sl]
    return dataclasses.replace(geo, E=part(geo.E, 3), rotvec=part(geo.rotvec, 2),
                               weight=part(geo.weight, 3))


def _one(geo: CalibGeometry, M: int, i: int) -> CalibGeometry:
    """Data set i's geometry, without leading dimensions."""
    return _chunk_geometry(geo, M, i)


def _exact_encoder_lower_tail(chi2, x, C_base, geo, var, layout, sigma, free) -> np.ndarray:
    """``P(chi2 <= observed)`` of each data set (M,) with exact encoders (the noise module's
    docstring); the weights are computed once for data sets whose stops agree with the
    first's to 1e-4 rad (copies of one schedule) and afresh for the others."""
    M = chi2.shape[0]
    E = np.broadcast_to(geo.E, (M,) + geo.E.shape[-3:])
    same = np.max(np.abs(E - E[0]), axis=(-3, -2, -1)) < 1e-4
    out = np.empty(M)
    lam0 = None
    for i in range(M):
        lam = lam0 if same[i] else None
        if lam is None:
            g = _one(geo, M, i)
            Jac = calib_jacobian(x[i], C_base[i], g, layout)[..., free]
            lam = exact_encoder_weights(g, C_base[i], Jac, var, sigma)
            lam0 = lam if same[i] else lam0
        out[i] = quadratic_form_cdf(float(chi2[i]), lam)
    return out


def calibrate(data: CalibData, options: CalibOptions | None = None) -> Calibration:
    """Estimate every calibration parameter from the stops and slews (module docstring).

    Parameters
    ----------
    data : CalibData
        One data set or M (leading dimensions of the readings and encoder attitudes).
    options : CalibOptions, optional

    Returns
    -------
    Calibration
        With the leading dimensions of the data.

    Raises
    ------
    UnobservableScheduleError
        With ``options.check``: the schedule leaves parameters undetermined; the message names
        them and a rotation that would show them.
    """
    opts = options or CalibOptions()
    layout = opts.param_layout(data.layout.n)
    shape = data.batch_shape
    M = int(np.prod(shape)) if shape else 1
    accel = layout.lever and data.slew_start.size > 0
    if accel and not data.has_accel_slews:
        raise ConfigurationError("the lever arms and the time offset are seen through the "
                                 "accelerometer increments of the slews, and these data have "
                                 "none (slew_dvel): fit a model without them")
    z = data.readings(accel).reshape(M, -1)
    var = data.variance(accel)
    geo = data.geometry(accel)
    if opts.base_dcm is not None:
        C0 = np.broadcast_to(np.asarray(opts.base_dcm, float), (M, 3, 3))
    else:
        C0 = np.broadcast_to(initial_base(data), shape + (3, 3)).reshape(M, 3, 3)
    free = opts.free(layout)
    if opts.check:
        check_calibration(data, layout, C0[0], encoder_sigma=opts.encoder_sigma,
                          null_tol=opts.null_tol, free=free, accel_slews=accel)
    parts = []
    for a in range(0, M, opts.chunk):
        sl = slice(a, min(a + opts.chunk, M))
        parts.append(_fit_chunk(z[sl], _chunk_geometry(geo, M, sl), C0[sl], var, layout, opts,
                                free))
    x, C_base, F, chi2 = (np.concatenate([p[i] for p in parts]) for i in range(4))
    conv = np.concatenate([p[4] for p in parts])
    iterations = max(p[5] for p in parts)
    dof = z.shape[-1] - int(np.count_nonzero(free))
    p_up, p_low = chi2_tails(chi2, dof) if dof > 0 else (np.ones(M), np.ones(M))
    if dof > 0 and opts.encoder_sigma > 0:
        p_low = _exact_encoder_lower_tail(chi2, x, C_base, geo, var, layout, opts.encoder_sigma,
                                          free)
    tail = opts.p_min / 2
    ok = conv & (p_up >= tail) & (p_low >= tail)

    def back(a: np.ndarray, tail_shape: tuple[int, ...] = ()) -> np.ndarray:
        return a.reshape(shape + tail_shape)

    P = layout.size
    cov = sym_inverse(F) * np.outer(free, free)     # a fixed parameter: no spread
    if opts.check:
        _warn_weak(np.sqrt(np.diagonal(cov[0])), layout, data)
    return Calibration(layout, back(x, (P,)), back(C_base, (3, 3)), back(cov, (P, P)),
                       back(F, (P, P)), back(chi2), int(dof), back(p_up), back(p_low),
                       back(conv), back(ok), int(iterations), opts.p_min, tuple(opts.fixed))
