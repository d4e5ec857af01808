"""The systematic calibration without encoders: an iterated Kalman filter on the navigation.

:func:`calibrate_kf` calibrates a log whose rotation sequence is unknown (a lab's multi-position
table, another toolbox's log: no turntable angles) the way the systematic-calibration
literature does (e.g. the 19-position method of Xie Bo et al. 2011): the IMU navigates at rest
between turns, and what the navigation gets wrong tells the sensor errors (docs/method.md
§11.8). States: attitude error ``phi`` (3), velocity error ``dv`` (3), the initial attitude
error ``phi_0`` (3, constant: the smoothed start, for the next pass) and the per-sensor
parameters of the model (:class:`~rrins_mj.estimation.calib.model.ParamLayout` without base:
scale factor, two misalignment angles, bias; the accelerometers' quadratic term). Per filter
step (``step_s``, 1 s by default; the attitude and velocity integrated at full rate in NumPy
batches by :mod:`~rrins_mj.estimation.calib.kf_model`):

* in a hold (found in the data, :func:`~rrins_mj.estimation.calib.kf_model.detect_holds`):
  zero velocity; zero rotation: every gyro's mean reading is the Earth rate along its axis
  (the attitude is held, not integrated, there, so the gyros' noise enters once);
* always: the parity residuals of a redundant layout (the readings' components that no body
  vector explains), direct observations of the per-sensor errors that the least-squares
  triad, which alone reaches the navigation, cannot see.

The filter runs forward with a broad prior; its end state holds every parameter with all the
data (they are constant) and ``phi_0``. The data are corrected with the estimate, the start
attitude with ``phi_0``, and the filter run again until no parameter moves by more than
``tol`` of its 1-sigma. The body frame is the accelerometers' (:func:`frame_constraints`).
Verdict: the normalised innovations' chi-square on both tails, the convergence, and the
parameters whose posterior 1-sigma is not well below their prior (weak) or hardly below it
(unseen).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import skew
from rrins_mj.core.geometry import SensorLayout
from rrins_mj.core.units import DPH
from rrins_mj.estimation.bias.model import coarse_dcm
from rrins_mj.estimation.bias.verdict import CONSISTENCY_P_MIN, chi2_tails
from rrins_mj.estimation.calib.estimate import Calibration
from rrins_mj.estimation.calib.kf_model import (
    NAV,
    StepMatrices,
    check_inputs,
    correct,
    detect_holds,
    frame_constraints,
    mechanise,
    nominal_jacobians,
    run_bounds,
    step_bounds,
    step_matrices,
    weighted_pinv,
)
from rrins_mj.estimation.calib.model import CalibParams, ParamLayout, misalignment_basis
from rrins_mj.estimation.nav.strapdown import body_increments, rotvec_to_dcm

__all__ = ["KalmanCalibOptions", "KalmanCalibration", "FRAME_KF", "calibrate_kf",
           "in_accel_frame"]

#: The body frame of a Kalman calibration.
FRAME_KF = ("accelerometer frame: a triad's accelerometer 1 defines its axis and accelerometer "
            "2 lies in the plane of the nominal axes 1 and 2; a redundant layout's accelerometer "
            "axes have no least-squares common rotation from their nominal axes")


@dataclass(frozen=True)
class KalmanCalibOptions:
    """How :func:`calibrate_kf` filters (SI).

    Attributes
    ----------
    quadratic : bool
        Estimate the accelerometers' quadratic terms.
    fixed : tuple of str
        Parameter groups held at zero (e.g. the scale factors and misalignments for a bias
        model).
    step_s : float
        Filter step: the measurements are step means, s.
    max_iter : int
        Filter passes at most.
    tol : float
        Converged when no parameter changed by more than ``tol`` times its 1-sigma.
    noise : (sigma_f (n,), sigma_w (n,)) or None
        Per-sample white-noise std of the accelerometers (m/s^2) and gyros (rad/s); None: from
        the spread of the readings in the holds.
    prior_scale, prior_misalignment, prior_accel_bias, prior_gyro_bias, prior_quadratic : float
        1-sigma of the parameters before the data (dimensionless, rad, m/s^2, rad/s, s^2/m):
        broad, so that they hardly pull the estimate.
    prior_attitude : (float, float, float)
        1-sigma of the coarse start attitude's error (E, N, U), rad.
    zupt_sigma : float
        1-sigma of the zero-velocity measurement, m/s.
    hold_window_s, hold_margin_s, min_hold_s : float
        Hold detection (:func:`~rrins_mj.estimation.calib.kf_model.detect_holds`).
    weak_ratio, unseen_ratio : float
        Posterior over prior 1-sigma above which a parameter is weak, unseen.
    p_min : float
        Size of the two-sided chi-square test.
    """

    quadratic: bool = False
    fixed: tuple[str, ...] = ()
    step_s: float = 1.0
    max_iter: int = 8
    tol: float = 0.02
    noise: tuple[np.ndarray, np.ndarray] | None = None
    prior_scale: float = 1e-3
    prior_misalignment: float = 1e-3
    prior_accel_bias: float = 1e-2
    prior_gyro_bias: float = 1.0 * DPH
    prior_quadratic: float = 1e-4
    prior_attitude: tuple[float, float, float] = (1e-2, 1e-2, 5e-2)
    zupt_sigma: float = 1e-6
    hold_window_s: float = 0.2
    hold_margin_s: float = 0.5
    min_hold_s: float = 5.0
    weak_ratio: float = 0.1
    unseen_ratio: float = 0.5
    p_min: float = CONSISTENCY_P_MIN

    def __post_init__(self) -> None:
        pos = ("step_s", "tol", "prior_scale", "prior_misalignment", "prior_accel_bias",
               "prior_gyro_bias", "prior_quadratic", "zupt_sigma", "hold_window_s",
               "min_hold_s")
        bad = [k for k in pos if not (np.isfinite(getattr(self, k)) and getattr(self, k) > 0)]
        if bad or self.max_iter < 1 or not 0 < self.p_min < 1:
            raise ConfigurationError(f"KalmanCalibOptions: {', '.join(bad) or 'max_iter/p_min'}"
                                     " must be > 0 (max_iter >= 1, p_min in (0, 1))")
        groups = ParamLayout(1, quadratic=self.quadratic, base=False).slices
        unknown = [g for g in self.fixed if g not in groups]
        if unknown:
            raise ConfigurationError(f"KalmanCalibOptions.fixed: unknown group(s) {unknown}; "
                                     f"known: {', '.join(groups)}")

    def layout(self, n: int) -> ParamLayout:
        """The parameters estimated for n sensors of each kind."""
        return ParamLayout(n, quadratic=self.quadratic, base=False)

    def prior_std(self, layout: ParamLayout) -> np.ndarray:
        """The prior 1-sigma of every parameter (0 for a held group), SI, (P,)."""
        what = {"scale": self.prior_scale, "misalignment": self.prior_misalignment,
                "quadratic": self.prior_quadratic}
        out = np.zeros(layout.size)
        for g, sl in layout.slices.items():
            if g in self.fixed:
                continue
            last = g.split()[-1]
            out[sl] = what.get(last, self.prior_accel_bias if g == "accel bias"
                               else self.prior_gyro_bias)
        return out


@dataclass(frozen=True, eq=False)
class KalmanCalibration(Calibration):
    """The result of :func:`calibrate_kf`: a :class:`Calibration` (so the reports and the
    calibration file take it as they take the encoder method's), its ``covariance`` the
    filter's, ``chi2`` the normalised innovations' sum, ``C_base`` the start attitude
    (accelerometer frame to ENU), and:

    Attributes
    ----------
    last_change : float
        The last pass's largest parameter change in its 1-sigma.
    prior_std : ndarray, shape (P,)
        Prior 1-sigma, SI (0: held, or fixed by the frame convention).
    weak, unseen : tuple of str
        Parameters whose posterior over prior 1-sigma exceeds ``weak_ratio`` / ``unseen_ratio``.
    holds : int
        Holds found in the data.
    hold_s, start_s : float
        Their total time, and the time of the first hold's start (the filter's start), s.
    noise : ndarray, shape (2, n)
        Per-sample white-noise std used, accelerometers (m/s^2) and gyros (rad/s).
    """

    last_change: float = 0.0
    prior_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    weak: tuple[str, ...] = ()
    unseen: tuple[str, ...] = ()
    holds: int = 0
    hold_s: float = 0.0
    start_s: float = 0.0
    noise: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)))

    def reason(self) -> str:
        """Why the result is not to be trusted ("" when it is)."""
        tail = self.p_min / 2
        out = []
        if not bool(np.all(self.converged)):
            out.append(f"the filter passes did not converge (last change "
                       f"{self.last_change:.3g} sigma after {self.iterations})")
        if bool(np.any(self.p_value < tail)):
            out.append(f"the innovations are far larger than the filter predicts (p < "
                       f"{tail:g}): the data do not fit the model (an error term it lacks, a "
                       "moving base, a wrong noise level)")
        if bool(np.any(self.p_lower < tail)):
            out.append(f"the innovations are far smaller than predicted (p < {tail:g}): the "
                       "stated noise is too large")
        if self.unseen:
            out.append(f"the rotations do not show {', '.join(self.unseen)} (posterior 1-sigma "
                       "close to the prior)")
        return "; ".join(out)

    def to_dict(self) -> dict:
        """:meth:`Calibration.to_dict` and the filter's own fields."""
        out = super().to_dict()
        out.update({"method": "kf", "last_change_sigma": self.last_change,
                    "weak": list(self.weak), "unseen": list(self.unseen),
                    "holds": self.holds, "hold_s": self.hold_s, "start_s": self.start_s})
        return out


def in_accel_frame(params: CalibParams, H: np.ndarray) -> CalibParams:
    """The same sensors with the misalignments referred to the accelerometer frame of
    :func:`frame_constraints` (first order): the common rotation that the constraints take out
    of the accelerometers, taken out of every axis (for comparing a simulation's truth)."""
    H = np.asarray(H, float)
    n = H.shape[0]
    C = frame_constraints(H)
    G = misalignment_basis(H).reshape(2 * n, 3)
    rho = np.linalg.solve(C @ G, C @ params.accel_misalignment.reshape(-1))
    d = (G @ rho).reshape(n, 2)
    return CalibParams(params.accel_scale, params.accel_misalignment - d, params.accel_bias,
                       params.gyro_scale, params.gyro_misalignment - d, params.gyro_bias,
                       params.accel_quadratic)


def _hold_noise(u: np.ndarray, still: np.ndarray) -> np.ndarray:
    """Pooled per-sensor std of the readings about each hold's mean, (n,)."""
    a, b = run_bounds(still)
    keep = (b - a) >= 2
    a, b = a[keep], b[keep]
    idx = np.concatenate([np.arange(x, y) for x, y in zip(a, b, strict=True)])
    run = np.repeat(np.arange(a.size), b - a)
    sums = np.add.reduceat(u[idx], np.r_[0, np.cumsum(b - a)[:-1]], axis=0)
    r = u[idx] - (sums / (b - a)[:, None])[run]
    return np.sqrt(np.sum(r * r, axis=0) / (idx.size - a.size))


@dataclass(frozen=True, eq=False)
class _Pass:
    x: np.ndarray          # posterior state mean, SI (nx,)
    P: np.ndarray          # posterior covariance, SI (nx, nx)
    nis: float
    rows: int


_Block = tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray | None]]


def _measurements(sm: StepMatrices, hold: np.ndarray, Vg: np.ndarray, Va: np.ndarray,
                  axes_g: np.ndarray, sig: np.ndarray, layout: ParamLayout, earth: Earth,
                  nx: int) -> list[_Block]:
    """Per step the stacked measurement ``(z, H, R)`` (lists; empty for a triad's turns)."""
    n = layout.n
    ig = NAV + layout.slices["gyro scale"].start
    Pk_a = sm.Ja.shape[-1]
    Wx = skew(np.asarray(earth.omega_ie_n, float))
    w_b = np.einsum("mji,j->mi", sm.C_end, np.asarray(earth.omega_ie_n, float))
    sg2, sa2 = sig[1] ** 2, sig[0] ** 2
    out: list[_Block] = []
    for k in range(sm.count.size):          # per filter step (1 s), not per sample
        zs: list[np.ndarray] = []
        Hs: list[np.ndarray] = []
        Rs: list[np.ndarray | None] = []
        c = sm.count[k]
        if hold[k]:
            Hv = np.zeros((3, nx))
            Hv[:, 3:6] = np.eye(3)
            zs.append(sm.v_end[k])
            Hs.append(Hv)
            Rs.append(None)
            Hw = np.zeros((n, nx))
            Hw[:, 0:3] = axes_g @ sm.C_end[k].T @ Wx
            Hw[:, ig:ig + 4 * n] = sm.Jg[k]
            zs.append(sm.w_mean[k] - axes_g @ w_b[k])
            Hs.append(Hw)
            Rs.append(np.diag(sg2 / c))
        elif Vg.shape[0]:
            Hp = np.zeros((Vg.shape[0], nx))
            Hp[:, ig:ig + 4 * n] = Vg @ sm.Jg[k]
            zs.append(Vg @ sm.w_mean[k])
            Hs.append(Hp)
            Rs.append(Vg @ np.diag(sg2 / c) @ Vg.T)
        if Va.shape[0]:
            Hp = np.zeros((Va.shape[0], nx))
            Hp[:, NAV:NAV + Pk_a] = Va @ sm.Ja[k]
            zs.append(Va @ sm.f_mean[k])
            Hs.append(Hp)
            Rs.append(Va @ np.diag(sa2 / c) @ Va.T)
        out.append((zs, Hs, Rs))
    return out


def _filter(sm: StepMatrices, meas: list[_Block], x0: np.ndarray, P0: np.ndarray,
            scale: np.ndarray, zupt2: float) -> _Pass:
    """One forward pass in normalised coordinates (states over ``scale``)."""
    s = scale
    Phi = sm.Phi / s[:, None] * s[None, :]
    Q = sm.Q / np.outer(s, s)
    x = x0 / s
    P = P0 / np.outer(s, s)
    nis, rows = 0.0, 0
    for k, (zs, Hs, Rs) in enumerate(meas):
        x = Phi[k] @ x
        P = Phi[k] @ P @ Phi[k].T + Q[k]
        if not zs:
            continue
        z = np.concatenate(zs)
        H = np.concatenate(Hs) * s[None, :]
        R = np.zeros((z.size, z.size))
        at = 0
        for Hb, Rb in zip(Hs, Rs, strict=True):
            m = Hb.shape[0]
            R[at:at + m, at:at + m] = zupt2 * np.eye(m) if Rb is None else Rb
            at += m
        S = H @ P @ H.T + R
        L = np.linalg.cholesky(S)
        nu = z - H @ x
        Linv_H = np.linalg.solve(L, H @ P)          # L^-1 H P
        e = np.linalg.solve(L, nu)
        x = x + Linv_H.T @ e
        P = P - Linv_H.T @ Linv_H
        P = 0.5 * (P + P.T)
        nis += float(e @ e)
        rows += z.size
    return _Pass(x * s, P * np.outer(s, s), nis, rows)


def _prior(layout: ParamLayout, opts: KalmanCalibOptions, H: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Prior 1-sigma (P,) and covariance (P, P) of the parameters, the accelerometers'
    misalignments confined to the frame convention."""
    sd = opts.prior_std(layout)
    P0 = np.diag(sd**2)
    sl = layout.slices["accel misalignment"]
    if "accel misalignment" not in opts.fixed:
        C = frame_constraints(H)
        Pr = np.eye(C.shape[1]) - C.T @ np.linalg.solve(C @ C.T, C)
        P0[sl, sl] = opts.prior_misalignment**2 * Pr
        sd = sd.copy()
        sd[sl] = np.sqrt(np.clip(np.diag(P0[sl, sl]), 0.0, None))
    return sd, P0


def _residual_jac(x: np.ndarray, layout: ParamLayout) -> np.ndarray:
    """``d parameters / d filter residual`` at the estimate: (1 + s) for scale, bias and
    quadratic, 1 for the angles, diagonal (P,)."""
    J = np.ones(layout.size)
    sl = layout.slices
    for kind in ("accel", "gyro"):
        g = 1.0 + x[sl[f"{kind} scale"]]
        J[sl[f"{kind} scale"]] = g
        J[sl[f"{kind} bias"]] = g
    if layout.quadratic:
        J[sl["accel quadratic"]] = 1.0 + x[sl["accel scale"]]
    return J


def calibrate_kf(t: np.ndarray, gyro: np.ndarray, accel: np.ndarray, H: np.ndarray, *,
                 earth: Earth | None = None, latitude_deg: float | None = None,
                 height_m: float = 0.0, increments: bool = True,
                 sites_b: np.ndarray | None = None,
                 options: KalmanCalibOptions | None = None) -> KalmanCalibration:
    """Calibrate a log of holds and turns whose sequence is unknown (module docstring).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample end times, s.
    gyro, accel : ndarray, shape (N, n)
        Per-sensor angle (rad) and velocity (m/s) increments, or rates (rad/s, m/s^2) with
        ``increments=False``.
    H : ndarray, shape (n, 3)
        Nominal unit sensing axes (any layout of n >= 3).
    earth : Earth, optional
        The site; else ``Earth.wgs84(latitude_deg, height_m)``.
    sites_b : ndarray, shape (n, 3), optional
        The accelerometers' positions from the IMU's reference point (the table's rotation
        centre), body frame, m: their lever-arm terms are taken out first
        (:func:`~rrins_mj.estimation.nav.strapdown.body_increments`).
    options : KalmanCalibOptions, optional

    Returns
    -------
    KalmanCalibration

    Raises
    ------
    ConfigurationError
        Bad arrays, no hold long enough to align on, fewer than two holds, no noise.
    """
    opts = options or KalmanCalibOptions()
    if earth is None:
        if latitude_deg is None:
            raise ConfigurationError("calibrate_kf needs the site: earth or latitude_deg")
        earth = Earth.wgs84(latitude_deg, height_m)
    t, H = np.asarray(t, float), np.asarray(H, float)
    gyro, accel = np.asarray(gyro, float), np.asarray(accel, float)
    check_inputs(t, gyro, accel, H)
    dt = np.r_[t[1] - t[0], np.diff(t)]
    ug = gyro / dt[:, None] if increments else gyro
    ua = accel / dt[:, None] if increments else accel
    if sites_b is not None and np.any(np.asarray(sites_b) != 0):
        ua = body_increments(t, ug * dt[:, None], ua * dt[:, None], axes=H,
                             sites_b=np.asarray(sites_b, float)).accel_comp / dt[:, None]
    n = H.shape[0]
    layout = opts.layout(n)
    still = detect_holds(t, ug @ np.linalg.pinv(H).T, earth, window_s=opts.hold_window_s,
                         margin_s=opts.hold_margin_s, min_hold_s=opts.min_hold_s,
                         allowance=3.0 * opts.prior_gyro_bias)
    first, end = run_bounds(still)
    if first.size < 2:
        raise ConfigurationError(f"found {first.size} hold(s) of at least {opts.min_hold_s:g} s "
                                 "in the log: the calibration needs the IMU at rest between "
                                 "turns, two holds at least")
    if opts.noise is None:
        sig = np.stack([_hold_noise(ua, still), _hold_noise(ug, still)])
    else:
        sig = np.stack([np.broadcast_to(np.asarray(v, float), (n,)) for v in opts.noise])
    if not np.all(np.isfinite(sig) & (sig > 0)):
        raise ConfigurationError("the readings have no noise in the holds: give the sensors' "
                                 "white noise (KalmanCalibOptions.noise)")
    s0 = int(first[0])
    t, ug, ua, still, dt = t[s0:], ug[s0:], ua[s0:], still[s0:], dt[s0:]
    m = max(1, int(round(opts.step_s / float(np.median(dt)))))
    steps, hold = step_bounds(still, 0, m)
    sd_prior, P0_theta = _prior(layout, opts, H)
    P = layout.size
    nx = NAV + P
    scale = np.concatenate([np.full(3, 1e-3), np.full(3, 1e-3), np.full(3, 1e-3),
                            np.where(sd_prior > 0, sd_prior, 1.0)])
    P0 = np.zeros((nx, nx))
    att = np.diag(np.square(opts.prior_attitude))
    for i in (0, 6):
        for j in (0, 6):
            P0[i:i + 3, j:j + 3] = att
    P0[3:6, 3:6] = np.eye(3) * (1e-3 * opts.zupt_sigma) ** 2
    P0[NAV:, NAV:] = P0_theta
    x = np.zeros(P)
    C0: np.ndarray | None = None
    converged, change, it = False, np.inf, 0
    res: _Pass | None = None
    J = np.ones(P)
    for it in range(1, opts.max_iter + 1):       # noqa: B007 (it is reported)
        xg, Hg = correct(ug, x, layout, H, "gyro")
        xa, Ha = correct(ua, x, layout, H, "accel")
        Pg, Pa = weighted_pinv(Hg, sig[1]), weighted_pinv(Ha, sig[0])
        w_b, f_b = xg @ Pg.T, xa @ Pa.T
        if C0 is None:
            e0 = int(end[0] - s0)
            C0 = coarse_dcm(f_b[:e0].mean(axis=0), w_b[:e0].mean(axis=0), earth, np.eye(3))
        mech = mechanise(t, w_b * dt[:, None], f_b * dt[:, None], still, C0, earth)
        Dg, Da = nominal_jacobians(H, x, layout)
        sm = step_matrices(t, mech, xg, xa, still, steps, (Pg, Pa), (Hg, Ha), (Dg, Da),
                           (sig[1], sig[0]), layout, earth)
        meas = _measurements(sm, hold, SensorLayout(Hg).V, SensorLayout(Ha).V, Hg, sig,
                             layout, earth, nx)
        J = _residual_jac(x, layout)
        x0 = np.zeros(nx)
        x0[NAV:] = -x / J
        res = _filter(sm, meas, x0, P0, scale, opts.zupt_sigma**2)
        dx = J * res.x[NAV:]
        x = x + dx
        C0 = rotvec_to_dcm(res.x[6:9]) @ C0
        sd = np.sqrt(np.clip(np.diag(res.P[NAV:, NAV:]), 0.0, None)) * J
        free = sd > 0
        change = float(np.max(np.abs(dx[free]) / sd[free])) if free.any() else 0.0
        if change < opts.tol:
            converged = True
            break
    assert res is not None and C0 is not None
    return _result(layout, opts, x, J, res, C0, sd_prior, it, converged, change,
                   (first.size, float(np.sum(still) * np.median(dt)), float(t[0] - dt[0])),
                   sig)


def _result(layout: ParamLayout, opts: KalmanCalibOptions, x: np.ndarray, J: np.ndarray,
            res: _Pass, C0: np.ndarray, sd_prior: np.ndarray, it: int, converged: bool,
            change: float, holds: tuple[int, float, float], sig: np.ndarray
            ) -> KalmanCalibration:
    cov = res.P[NAV:, NAV:] * np.outer(J, J)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    free = sd_prior > 0
    n_free = int(np.count_nonzero(free))
    dof = max(res.rows - n_free - 3, 1)
    p_up, p_low = chi2_tails(res.nis, dof)
    ratio = np.where(free, sd / np.where(free, sd_prior, 1.0), 0.0)
    names = layout.names()
    unseen = tuple(nm for nm, r in zip(names, ratio, strict=True) if r > opts.unseen_ratio)
    weak = tuple(nm for nm, r in zip(names, ratio, strict=True)
                 if opts.weak_ratio < r <= opts.unseen_ratio)
    tail = opts.p_min / 2
    ok = bool(converged and p_up >= tail and p_low >= tail and not unseen)
    fisher = np.linalg.pinv(cov, hermitian=True)
    return KalmanCalibration(
        layout, x, C0, cov, fisher, np.asarray(res.nis), int(dof), np.asarray(p_up),
        np.asarray(p_low), np.asarray(converged), np.asarray(ok), int(it), opts.p_min,
        tuple(opts.fixed), last_change=float(change), prior_std=sd_prior, weak=weak,
        unseen=unseen, holds=int(holds[0]), hold_s=holds[1], start_s=holds[2], noise=sig)
