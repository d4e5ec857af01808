"""Observability of the zero biases from a stop schedule: D, the observability index, checks.

The model and the bound are in :mod:`rrins_mj.estimation.information`; this module asks
whether a schedule separates the biases from the attitudes, and by how much.

Observability index (our definition, used by :func:`check_observability`). Let
``S_norm = T S T`` be the reduced information computed with *unit relative noise*
(``sigma_f = g``, ``sigma_w = omega_ie``, so it depends on the geometry only) and
``T = diag(g I_n, omega_ie I_n)``. The geometric index is

    eta = sqrt(lambda_min(S_norm) / lambda_min(S_norm of the best pair)),

the best pair being the paper's Group 3 ([0, 0, 0] and [90, 0, 90] deg, D/cos^3 L = -1). For
two stops eta tracks abs(D / cos^3 L) (eta ~ 1.2 abs(D) for small D; Group 1: D = -0.39, eta = 0.52;
Group 2: D = 0.087 in magnitude, eta = 0.106), and it generalises D to any number of stops
(three level stops at 0/120/240 deg: every pair has D = 0, eta = 2.05). With encoders the
geometric index is meaningless (the encoders add attitude information in rad, not in relative
units), so the *statistical* index is used: the same ratio computed on
``Sigma^1/2 S Sigma^1/2`` with the actual noise and encoder model (``Sigma`` the per-stop mean
noise variances), against the best pair without encoders.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import (
    ConfigurationError,
    UnobservableScheduleError,
    UnobservableScheduleWarning,
)
from rrins_mj.core.frames import attitude_to_dcm, dcm_to_attitude
from rrins_mj.estimation import registry
from rrins_mj.estimation.information import (
    EncoderModel,
    _as_dcm,
    _earth,
    _layout,
    noise_std,
    reduced_information,
    sym_inverse,
)

__all__ = [
    "BEST_PAIR_DEG", "ObservabilityReport", "check_observability", "observability_index",
    "pair_observability", "pair_reason", "pair_rotation",
]

#: The reference pair of the observability index: paper Tab. 2 Group 3, (roll, pitch, heading)
#: in deg; D/cos^3 L = -1, the best possible pair (docs/method.md §6.2).
BEST_PAIR_DEG = ((0.0, 0.0, 0.0), (90.0, 0.0, 90.0))
#: Within this of the poles (|cos L| below it, ~0.06 deg of latitude) no stationary schedule
#: separates heading from the gyro biases: the Earth rate is parallel to gravity.
POLE_COS_LAT = 1e-3
#: Candidate extra stops searched for a suggestion, (roll, pitch, heading) deg.
CANDIDATES_DEG = np.array(list(itertools.product(
    (0.0, 30.0, 60.0, 90.0, 180.0, -30.0, -60.0, -90.0),
    (0.0, 30.0, 60.0, -30.0, -60.0),
    (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0))))


# --------------------------------------------------------------------------- pairs
def pair_rotation(dcm1, dcm2) -> tuple[np.ndarray, np.ndarray]:
    """Axis (n frame) and angle of the rotation between two stops, as used in §6.2.

    The rotation is ``R = C_bn1 C_nb2`` (the nav-frame reference vectors of stop 2 seen from
    the body of stop 1: ``C_nb2 v = C_nb1 R v``). It is this orientation that gives the
    signs of docs/method.md (Group 3: D/cos^3 L = -1, Group 2: -0.09).

    Returns
    -------
    k_n : ndarray, shape (..., 3)
        Unit axis (arbitrary [1, 0, 0] when theta = 0).
    theta : ndarray, shape (...)
        Angle in [0, pi], rad.
    """
    C1 = np.asarray(dcm1, float)
    C2 = np.asarray(dcm2, float)
    R = C1 @ np.swapaxes(C2, -1, -2)
    shape = R.shape[:-2]
    rv = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(shape + (3,))
    theta = np.linalg.norm(rv, axis=-1)
    safe = np.where(theta > 1e-15, theta, 1.0)
    k = np.where((theta > 1e-15)[..., None], rv / safe[..., None], np.array([1.0, 0.0, 0.0]))
    return k, theta


def pair_observability(dcm1, dcm2, earth: Earth | None = None) -> float | np.ndarray:
    """``D / cos^3 L`` (docs/method.md §6.2) for two stops: ``2 k_E (1 - k_E^2) sin t
    (1 - cos t)``.

    Parameters
    ----------
    dcm1, dcm2 : ndarray, shape (..., 3, 3)
        ``C_bn`` of the two stops (broadcast).
    earth : Earth, optional
        Not needed (the ratio does not depend on latitude); accepted for symmetry.

    Returns
    -------
    float or ndarray, shape (...)
        In [-1, 1]; 0 for singular pairs (no rotation, 180 deg flips, axis in the meridian
        plane, axis east-west), -1 for the best pair (Group 3).
    """
    if earth is not None:
        _earth(earth)
    k, t = pair_rotation(dcm1, dcm2)
    kE = k[..., 0]
    d = 2.0 * kE * (1.0 - kE**2) * np.sin(t) * (1.0 - np.cos(t))
    return float(d) if np.ndim(d) == 0 else d


def _deg(C):
    r, p, h = dcm_to_attitude(C)
    return np.degrees([r, p, h])


def pair_reason(dcm1, dcm2) -> str:
    """Plain-words reason why a pair is (near-)singular, from its rotation (§6.2)."""
    k, theta = pair_rotation(dcm1, dcm2)
    kE = float(k[0])
    t = float(theta)
    f_theta = abs(math.sin(t) * (1.0 - math.cos(t))) / (1.5 * math.sin(2 * math.pi / 3))
    f_axis = abs(kE * (1.0 - kE**2)) / (2.0 / (3.0 * math.sqrt(3.0)))
    tdeg = math.degrees(t)
    theta_reason = (f"no rotation between the stops ({tdeg:.3g} deg apart)" if tdeg < 90.0
                    else f"180° flip (rotation of {tdeg:.1f} deg)")
    if abs(kE) < 1.0 / math.sqrt(3.0):
        if abs(k[2]) > 0.99:
            axis_reason = ("pure heading rotation: axis in the meridian plane (vertical axis, "
                           f"{tdeg:.1f} deg)")
        else:
            axis_reason = (f"rotation axis in the meridian plane (k_E = {kE:.3f}: about north, "
                           "up or the Earth's axis)")
    else:
        axis_reason = f"rotation axis east-west (k_E = {kE:.3f})"
    # every factor of D that (nearly) vanishes is a reason; else the smaller one
    reasons = [r for r, v in ((theta_reason, f_theta), (axis_reason, f_axis)) if v < 0.05]
    if t < 1e-6:
        reasons = [theta_reason]                 # no rotation: the axis is meaningless
    if not reasons:
        reasons = [theta_reason if f_theta <= f_axis else axis_reason]
    return " and ".join(reasons)


# --------------------------------------------------------------------------- index and check
def _unit_std(K, n, earth):
    return np.concatenate([np.full((K, n), earth.gravity), np.full((K, n), earth.rate)], axis=-1)


def _best_pair(earth):
    return attitude_to_dcm(*np.radians(np.array(BEST_PAIR_DEG)).T)


def _lam_min(S):
    return np.linalg.eigvalsh(S)[..., 0]


def _index_geometric(C, H, earth, S_extra=None):
    n = H.shape[0]
    T = np.r_[np.full(n, earth.gravity), np.full(n, earth.rate)]
    Tm = T[:, None] * T[None, :]
    S = reduced_information(C, H, earth, _unit_std(C.shape[-3], n, earth), None) * Tm
    ref = reduced_information(_best_pair(earth), H, earth, _unit_std(2, n, earth), None) * Tm
    lam = np.clip(_lam_min(S), 0.0, None)
    return np.sqrt(lam / _lam_min(ref))


def _index_statistical(C, H, earth, std, enc):
    var = np.mean(std**2, axis=-2)                           # (..., 2n)
    s = np.sqrt(var)
    Sm = s[..., :, None] * s[..., None, :]
    S = reduced_information(C, H, earth, std, enc) * Sm
    ref_std = np.broadcast_to(s[..., None, :], s.shape[:-1] + (2, s.shape[-1]))
    ref = reduced_information(_best_pair(earth), H, earth, ref_std, None) * Sm
    return np.sqrt(np.clip(_lam_min(S), 0.0, None) / _lam_min(ref))


def observability_index(C_bn, *, earth: Earth, axes=None, noise=None,
                        encoder=None) -> float | np.ndarray:
    """Observability index eta of a schedule (module docstring); 1 = the best pair.

    Geometric (noise-free, relative units) without encoders; statistical (actual ``noise``,
    default the paper's) with encoders.

    Returns
    -------
    float or ndarray, shape (...)
    """
    earth = _earth(earth)
    C = _as_dcm(C_bn)
    layout = _layout(axes)
    enc = EncoderModel.coerce(encoder)
    if enc is None:
        out = _index_geometric(C, layout.H, earth)
    else:
        std = noise_std(noise, C.shape[-3], layout.n, earth)
        out = _index_statistical(C, layout.H, earth, std, enc)
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True, eq=False)
class ObservabilityReport:
    """What :func:`check_observability` found.

    Attributes
    ----------
    n_stops : int
    pair_d : ndarray, shape (K, K)
        D/cos^3 L for every ordered pair (i, j) (antisymmetric).
    best_pair_d : float
        The pair value of largest magnitude (nan for one stop).
    index : float
        Observability index eta (1 = as good as the best pair).
    index_kind : str
        "geometric" or "statistical".
    condition : float
        Condition number of the Jacobi-scaled bias information with the actual noise.
    crlb_std : ndarray, shape (2n,)
        sqrt of the CRLB diagonal with the actual (or the paper's) noise, [m/s^2; rad/s].
    reference_std : ndarray, shape (2n,)
        The same for the best pair (Group 3 attitudes, no encoders, same mean noise).
    status : str
        "ok", "warn" or "fail".
    reason, suggestion, message : str
    stops : tuple of int
        Stops involved in the problem (empty when ok).
    """

    n_stops: int
    pair_d: np.ndarray
    best_pair_d: float
    index: float
    index_kind: str
    condition: float
    crlb_std: np.ndarray
    reference_std: np.ndarray
    status: str
    reason: str = ""
    suggestion: str = ""
    message: str = ""
    stops: tuple = field(default=())
    suggested_stop_deg: np.ndarray | None = None

    @property
    def min_pair_d(self) -> float:
        """The pair value of smallest magnitude (nan for one stop)."""
        K = self.n_stops
        if K < 2:
            return float("nan")
        vals = np.asarray(self.pair_d)[np.triu_indices(K, 1)]
        return float(vals[np.argmin(np.abs(vals))])

    @property
    def loss(self) -> np.ndarray:
        """crlb_std / reference_std per bias, shape (2n,)."""
        return self.crlb_std / self.reference_std

    def to_dict(self) -> dict:
        """JSON-able summary (stds in m/s^2 and rad/s)."""
        return {"n_stops": self.n_stops, "pair_d": np.asarray(self.pair_d).tolist(),
                "best_pair_d": self.best_pair_d, "min_pair_d": self.min_pair_d,
                "index": self.index,
                "index_kind": self.index_kind, "condition": float(self.condition),
                "crlb_std": self.crlb_std.tolist(), "reference_std": self.reference_std.tolist(),
                "status": self.status, "reason": self.reason, "suggestion": self.suggestion,
                "message": self.message, "stops": [int(s) for s in self.stops],
                "suggested_stop_deg": None if self.suggested_stop_deg is None
                else self.suggested_stop_deg.tolist()}


def _fmt_att(deg):
    return "[" + ", ".join(f"{v:g}" for v in np.round(deg, 1) + 0.0) + "]"


def _suggest(C, H, earth, std, enc, warn_below):
    """Best extra stop from CANDIDATES_DEG; returns (text, index_after, candidate_deg)."""
    cand_deg = CANDIDATES_DEG
    Cc = attitude_to_dcm(*np.radians(cand_deg).T)                  # (M, 3, 3)
    M = Cc.shape[0]
    Ca = np.concatenate([np.broadcast_to(C, (M,) + C.shape), Cc[:, None]], axis=1)
    if enc is None:
        eta = _index_geometric(Ca, H, earth)
    else:
        s_new = np.sqrt(np.mean(std**2, axis=0))
        std_a = np.concatenate([np.broadcast_to(std, (M,) + std.shape),
                                np.broadcast_to(s_new, (M, 1, std.shape[1]))], axis=1)
        eta = _index_statistical(Ca, H, earth, std_a, enc)
    eta = np.nan_to_num(eta)
    # prefer simple attitudes among near-best ones (fewest non-zero angles, then smallest)
    simplicity = np.count_nonzero(cand_deg, axis=1) + np.abs(cand_deg).sum(axis=1) / 1e3
    good = eta >= 0.9 * eta.max()
    j = int(np.flatnonzero(good)[np.argmin(simplicity[good])])
    # verify on the augmented schedule
    eta_after = float(eta[j])
    text = (f"add a stop at [roll, pitch, heading] = {_fmt_att(cand_deg[j])} deg "
            f"(observability index -> {eta_after:.3g})")
    if eta_after < warn_below:
        text += "; one extra stop is not enough here: add several stops"
    return text, eta_after, cand_deg[j]


def _pole_report(earth, K, n, raise_error):
    """At the poles the Earth rate is parallel to gravity: no schedule separates heading."""
    msg = (f"no stop schedule can determine the biases at latitude "
           f"{earth.latitude_deg:.4g} deg: there the Earth rate is (nearly) parallel to "
           "gravity, so the heading and the gyro biases along it cannot be separated on a "
           "stationary base (gyrocompassing fails at the poles); align with an external "
           "heading reference or a moving-base method")
    rep = ObservabilityReport(K, np.zeros((K, K)), float("nan"), 0.0, "geometric",
                              float("inf"), np.full(2 * n, np.inf), np.full(2 * n, np.inf),
                              "fail", "pole", "", msg, tuple(range(K)))
    if raise_error:
        exc = UnobservableScheduleError(msg, stops=rep.stops, reason="pole")
        exc.suggested_stop_deg = None
        exc.report = rep
        raise exc
    return rep


def _pair_figures(C):
    """``D / cos^3 L`` of every pair (K, K) (antisymmetric) and the largest in magnitude."""
    K = C.shape[0]
    pair_d = np.zeros((K, K))
    for i, j in itertools.combinations(range(K), 2):
        pair_d[i, j] = pair_observability(C[i], C[j])
        pair_d[j, i] = -pair_d[i, j]
    if K < 2:
        return pair_d, float("nan")
    vals = pair_d[np.triu_indices(K, 1)]
    return pair_d, float(vals[np.argmax(np.abs(vals))])


def _schedule_figures(C, H, earth, std, enc):
    """Condition number, CRLB std (2n,) and observability index of a schedule."""
    if C.shape[0] < 2 and enc is None:
        return float("inf"), np.full(H.shape[0] * 2, np.inf), 0.0
    S = reduced_information(C, H, earth, std, enc)
    d = np.sqrt(np.abs(np.diag(S)))
    cond = float(np.linalg.cond(S / d[:, None] / d[None, :]))
    crlb_std = np.sqrt(np.diag(sym_inverse(S)))
    if enc is None:
        index = float(_index_geometric(C, H, earth))
    else:
        index = float(_index_statistical(C, H, earth, std, enc))
    return cond, crlb_std, index


def check_observability(C_bn, *, earth: Earth, axes=None, noise=None, encoder=None,
                        method: str = "joint", fail_below: float = 0.01,
                        warn_below: float = 0.2, cond_max: float = 1e12,
                        raise_error: bool = True, warn: bool = True,
                        stacklevel: int = 2) -> ObservabilityReport:
    """Check that a stop schedule determines all 2n biases; explain and fix it if not.

    Parameters
    ----------
    C_bn : ndarray, shape (K, 3, 3)
        ``C_bn`` of the stops. Estimators pass attitudes from a coarse alignment of each stop's
        raw (uncompensated) means, or from the encoders for method "encoder", since the true
        attitudes are unknown in real use; the bias-induced attitude error (~1e-3 rad) leaves
        an exactly singular pair at index ~1e-3, far below ``fail_below``.
    earth : Earth
    axes : (n, 3) array, SensorLayout, layout name or None
    noise : (sigma_f, sigma_w) or None
        Std of one stop's mean; None: the paper's. Used for the CRLB figures (and for the
        index with encoders).
    encoder : None, float or EncoderModel
        Encoder error model for method "encoder".
    method : str
        The estimator the check is for (a name of :mod:`~rrins_mj.estimation.registry`):
        geometric index, or for an estimator that needs the encoders ("encoder") the
        statistical index with the encoder model.
    fail_below : float
        Raise :class:`UnobservableScheduleError` when the index is below this (default 0.01:
        two stops with abs(D / cos^3 L) < ~0.008).
    warn_below : float
        Emit :class:`UnobservableScheduleWarning` when the index is below this (default 0.2:
        Group 2, index 0.106, warns; Group 1, 0.52, does not).
    cond_max : float
        Also fail when the condition number of the Jacobi-scaled information exceeds this.
    raise_error, warn : bool
        Set False to get the report without raising / warning.

    Notes
    -----
    The raised error's ``stops`` are code indices (0-based); its message numbers stops from 1.
    It also carries ``suggested_stop_deg`` ((3,) roll, pitch, heading of the suggested extra
    stop, chosen from a catalogue of 320 attitudes as the simplest one within 10 % of the
    best index; the index after adding it is computed, i.e. verified, and quoted) and
    ``report`` (the :class:`ObservabilityReport`).

    Returns
    -------
    ObservabilityReport
    """
    earth = _earth(earth)
    if method not in registry.names():
        raise ConfigurationError(f"check_observability: unknown method {method!r}; choose "
                                 f"one of {registry.names()}")
    aided = registry.get(method).needs_encoder
    for label, v in (("fail_below", fail_below), ("warn_below", warn_below),
                     ("cond_max", cond_max)):
        if not (np.isfinite(v) and v > 0):
            raise ConfigurationError(f"check_observability: {label}={v!r} must be > 0")
    C = _as_dcm(C_bn)
    if C.ndim != 3:
        raise ConfigurationError(f"dcm_bn must have shape (K, 3, 3), got {C.shape}")
    layout = _layout(axes)
    H, n, K = layout.H, layout.n, C.shape[0]
    if K == 0:
        raise ConfigurationError("check_observability: the schedule has no stops (K = 0); "
                                 "give the C_bn of at least two stops")
    if abs(math.cos(earth.latitude)) < POLE_COS_LAT:
        return _pole_report(earth, K, n, raise_error)
    enc = EncoderModel.coerce(encoder) if aided else None
    if aided and enc is None:
        enc = EncoderModel()
    std = noise_std(noise, K, n, earth)
    pair_d, best_pair_d = _pair_figures(C)
    s_mean = np.sqrt(np.mean(std**2, axis=0))
    ref_std = np.sqrt(np.diag(sym_inverse(reduced_information(
        _best_pair(earth), H, earth, np.broadcast_to(s_mean, (2, 2 * n)), None))))
    cond, crlb_std, index = _schedule_figures(C, H, earth, std, enc)
    kind = "geometric" if enc is None else "statistical"
    names = [f"acc{i + 1}" for i in range(n)] + [f"gyro{i + 1}" for i in range(n)]

    def report(status, reason="", suggestion="", message="", stops=(), cand=None):
        return ObservabilityReport(K, pair_d, best_pair_d, index, kind, cond, crlb_std,
                                   ref_std, status, reason, suggestion, message, tuple(stops),
                                   None if cand is None else np.asarray(cand, float))

    def fail(rep):
        exc = UnobservableScheduleError(rep.message, stops=rep.stops, reason=rep.reason,
                                        suggestion=rep.suggestion)
        exc.suggested_stop_deg = rep.suggested_stop_deg
        exc.report = rep
        return exc

    if K < 2 and enc is None:
        sugg, _, cand = _suggest(C, H, earth, std, enc, warn_below)
        msg = (f"only one stop (K = {K}): the biases cannot be separated from the attitude; "
               f"at least two stops related by a rotation are needed; {sugg}")
        rep = report("fail", "only one stop", sugg, msg, tuple(range(K)), cand)
        if raise_error:
            raise fail(rep)
        return rep
    if not np.isfinite(index) or index < fail_below or cond > cond_max:
        bad = []
        for i, j in itertools.combinations(range(K), 2):
            if enc is not None or abs(pair_d[i, j]) < 0.05 or K == 2:
                bad.append((i, j))
        reasons = "; ".join(f"stops {i + 1} {_fmt_att(_deg(C[i]))} and {j + 1} "
                            f"{_fmt_att(_deg(C[j]))}: {pair_reason(C[i], C[j])} "
                            f"(D/cos^3 L = {pair_d[i, j]:.2g})" for i, j in bad)
        reason = reasons if K == 2 else (
            "every pair is (near-)singular and the stack does not recover: " + reasons)
        sugg, eta_after, cand = _suggest(C, H, earth, std, enc, warn_below)
        stops = sorted({s for p in bad for s in p})
        why = (f"{kind} observability index {max(index, 0.0):.2g} < fail_below "
               f"{fail_below:g}" if not (np.isfinite(index) and index >= fail_below) else
               f"condition number {cond:.2g} > cond_max {cond_max:g}")
        msg = (f"unobservable stop schedule for method {method!r} ({why}): {reason}. "
               f"To fix it: {sugg}.")
        rep = report("fail", reason, sugg, msg, stops, cand)
        if raise_error:
            raise fail(rep)
        return rep
    if index < warn_below:
        loss = crlb_std / ref_std
        w = int(np.argmax(loss))
        sugg, _, cand = _suggest(C, H, earth, std, enc, warn_below)
        msg = (f"near-singular stop schedule for method {method!r}: {kind} observability index "
               f"{index:.3g} < warn_below {warn_below:g} (best pair D/cos^3 L = "
               f"{best_pair_d:.3g}); the weakest combination of biases is {1 / index:.3g}x "
               f"less precise than with the best pair (Group 3) at equal relative noise; with "
               f"the stated noise the CRLB std of {names[w]} is {loss[w]:.3g}x the best "
               f"pair's (median over biases {np.median(loss):.3g}x). To improve: {sugg}.")
        rep = report("warn", "near-singular", sugg, msg, tuple(range(K)), cand)
        if warn:
            warnings.warn(msg, UnobservableScheduleWarning, stacklevel=stacklevel)
        return rep
    return report("ok")
