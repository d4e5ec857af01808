"""The schedule-design problem: the criteria and the checked settings of one search.

The bound is the Cramér-Rao bound on the 2n zero biases normalised by a reference std per
bias; :func:`criterion_from_information` gives the criteria ("A", "D", "E", "max-std",
:data:`CRITERIA`) in units of a normalised standard deviation. See
:mod:`rrins_mj.studies.optimize` for the criteria, the references and the search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.units import DPH
from rrins_mj.estimation.information import (
    EncoderModel,
)
from rrins_mj.io.scenario import MAX_PITCH_DEG
from rrins_mj.motion.slewtime import SlewTimeModel

__all__ = [
    "CRITERIA", "REFERENCE_DWELL_S", "INFEASIBLE", "ScheduleProblem", "schedule_problem",
    "criterion_from_information", "search_criterion", "bound_covariance",
]

#: The design criteria of the schedule search (described in :mod:`rrins_mj.studies.optimize`).
CRITERIA = ("A", "D", "E", "max-std")
#: Dwell that defines the "noise" reference, s (the paper's 1 min per position).
REFERENCE_DWELL_S = 60.0
#: Value returned for an unobservable or infeasible candidate inside the search.
INFEASIBLE = 1e9
_REL_EIG_TOL = 1e-10
_E_START = np.random.default_rng(20261213).uniform(0.5, 1.5, 64)


# ----------------------------------------------------------------------------- settings
@dataclass(frozen=True, eq=False)
class ScheduleProblem:
    """One checked schedule-design problem (SI inside): what every candidate is judged on."""

    earth: Earth
    H: np.ndarray            # (n, 3)
    sigma: np.ndarray        # (2n,) per-sample std [accel; gyro], SI
    rate_hz: float
    ref: np.ndarray          # (2n,) normalisation std, SI
    criterion: str
    encoder: EncoderModel | None
    slew: SlewTimeModel
    start: np.ndarray        # (3,) rad
    budget: float
    min_dwell: float
    fix_first: bool
    min_sep: float = 0.0     # rad, smallest rotation between any two stops (0: no constraint)
    pitch_limit: float = MAX_PITCH_DEG  # deg

    @property
    def n(self) -> int:
        """Number of sensors of each kind."""
        return self.H.shape[0]


def _per_sensor(value, n, what):
    a = np.asarray(value, dtype=float)
    try:
        a = np.broadcast_to(a, (n,)).astype(float)
    except ValueError:
        raise ConfigurationError(f"{what} has shape {a.shape}: give a scalar or one value per "
                                 f"sensor ({n},)") from None
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ConfigurationError(f"{what}={value!r} must be finite and > 0")
    return a


def _noise(noise, n, earth):
    if noise is None:
        noise = (paper.ACCEL_NOISE_G * earth.gravity, paper.GYRO_NOISE_DPH * DPH)
    elif hasattr(noise, "accel_noise") and hasattr(noise, "gyro_noise"):
        noise = (noise.accel_noise, noise.gyro_noise)
    if not isinstance(noise, (tuple, list)) or len(noise) != 2:
        raise ConfigurationError(
            f"noise={noise!r}: give (sigma_f m/s^2, sigma_w rad/s), the per-sample white-noise "
            "std at imu_rate_hz (scalars or one per sensor), a SensorErrors, or None (paper)")
    return np.r_[_per_sensor(noise[0], n, "noise sigma_f"),
                 _per_sensor(noise[1], n, "noise sigma_w")]


def _reference(reference, sigma, n, rate, earth):
    if isinstance(reference, str):
        if reference == "noise":
            return sigma / math.sqrt(REFERENCE_DWELL_S * rate)
        if reference == "paper":
            return np.r_[np.full(n, 1e-4 * earth.gravity), np.full(n, 0.01 * DPH)]
        raise ConfigurationError(f"reference={reference!r} is not 'noise', 'paper' or a pair "
                                 "(ref_accel m/s^2, ref_gyro rad/s)")
    if not isinstance(reference, (tuple, list)) or len(reference) != 2:
        raise ConfigurationError(f"reference={reference!r}: give 'noise', 'paper' or "
                                 "(ref_accel m/s^2, ref_gyro rad/s)")
    return np.r_[_per_sensor(reference[0], n, "reference accel"),
                 _per_sensor(reference[1], n, "reference gyro")]


def _isotropic(H, sigma, n):
    HtH = H.T @ H
    iso = np.allclose(HtH, np.trace(HtH) / 3.0 * np.eye(3), atol=1e-9 * np.trace(HtH))
    return bool(iso and np.allclose(sigma[:n], sigma[0]) and np.allclose(sigma[n:], sigma[n]))


def schedule_problem(*, earth, noise, imu_rate_hz, time_budget_s, criterion, axes, encoder,
                     slew_model, start, reference, min_dwell_s, fix_first,
                     min_separation_deg=0.0, pitch_limit_deg=MAX_PITCH_DEG) -> ScheduleProblem:
    """The :class:`ScheduleProblem` of the keywords of
    :func:`rrins_mj.studies.optimize.optimize_schedule` (deg and s in, SI out), checked.

    Raises
    ------
    ConfigurationError
        A bad Earth, criterion, rate, start, dwell or pitch limit.
    """
    if not isinstance(earth, Earth):
        raise ConfigurationError(f"earth must be an rrins_mj.Earth, got {type(earth).__name__}")
    if criterion not in CRITERIA:
        raise ConfigurationError(f"criterion={criterion!r} is not one of {CRITERIA}")
    layout = get_layout(axes)
    n = layout.n
    if not (np.isfinite(imu_rate_hz) and imu_rate_hz > 0):
        raise ConfigurationError(f"imu_rate_hz={imu_rate_hz!r} must be > 0")
    sigma = _noise(noise, n, earth)
    if slew_model is None:

        slew_model = SlewTimeModel.default()
    st = np.radians(np.asarray(start, dtype=float))
    if st.shape != (3,):
        raise ConfigurationError(f"start={start!r} must be (roll_deg, pitch_deg, heading_deg)")
    if abs(math.degrees(st[1])) > MAX_PITCH_DEG:
        raise ConfigurationError(f"start pitch {math.degrees(st[1]):g} deg is outside "
                                 f"+-{MAX_PITCH_DEG:g} deg")
    if not (np.isfinite(min_dwell_s) and min_dwell_s > 0):
        raise ConfigurationError(f"min_dwell_s={min_dwell_s!r} must be > 0")
    if not (0 < pitch_limit_deg <= MAX_PITCH_DEG):
        raise ConfigurationError(f"pitch_limit_deg={pitch_limit_deg!r} must be in (0, "
                                 f"{MAX_PITCH_DEG:g}] deg (the gimbal's middle joint range)")
    enc = EncoderModel.coerce(encoder)
    if fix_first is None:
        fix_first = enc is None and criterion != "max-std" and _isotropic(layout.H, sigma, n)
    return ScheduleProblem(earth=earth, H=layout.H, sigma=sigma, rate_hz=float(imu_rate_hz),
                    ref=_reference(reference, sigma, n, float(imu_rate_hz), earth),
                    criterion=criterion, encoder=enc, slew=slew_model, start=st,
                    budget=float(time_budget_s), min_dwell=float(min_dwell_s),
                    fix_first=bool(fix_first), min_sep=math.radians(float(min_separation_deg)),
                    pitch_limit=float(pitch_limit_deg))


# ----------------------------------------------------------------------------- criteria
def criterion_from_information(S, ref, criterion: str, *, bad=np.inf) -> np.ndarray:
    """Criterion value (normalised std, module docstring) of information matrices.

    Parameters
    ----------
    S : ndarray, shape (..., 2n, 2n)
        Reduced bias information, SI.
    ref : ndarray, shape (2n,)
        Normalisation std per bias, SI.
    criterion : {"A", "D", "E", "max-std"}
    bad : float
        Value for unobservable schedules (information singular to 1e-10 relative).

    Returns
    -------
    value : ndarray, shape (...)
    """
    ref = np.asarray(ref, float)
    Sn = S * ref[:, None] * ref[None, :]
    w, V = np.linalg.eigh(Sn)
    singular = w[..., 0] <= _REL_EIG_TOL * np.abs(w[..., -1])
    wpos = np.where(w > 0, w, 1.0)
    inv = 1.0 / wpos
    if criterion == "A":
        val = np.sqrt(np.mean(inv, axis=-1))
    elif criterion == "D":
        val = np.exp(0.5 * np.mean(np.log(inv), axis=-1))
    elif criterion == "E":
        val = np.sqrt(inv[..., 0])
    elif criterion == "max-std":
        val = np.sqrt(np.max(np.einsum("...ij,...j->...i", V**2, inv), axis=-1))
    else:
        raise ConfigurationError(f"criterion={criterion!r} is not one of {CRITERIA}")
    return np.where(singular, bad, val)


def search_criterion(S, ref, criterion) -> np.ndarray:
    """Fast criterion for the search: Cholesky-class factorisations of a ridged matrix.

    A relative ridge of 1e-10 keeps unobservable candidates factorisable (their value becomes
    huge instead of inf); the reported result is recomputed exactly
    (:func:`criterion_from_information`).
    """
    Sn = S * ref[:, None] * ref[None, :]
    m = Sn.shape[-1]
    tr = np.trace(Sn, axis1=-2, axis2=-1) / m
    Sr = Sn + (1e-10 * tr)[..., None, None] * np.eye(m)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if criterion == "D":
            sign, logdet = np.linalg.slogdet(Sr)
            val = np.exp(-logdet / (2.0 * m))
            bad = sign <= 0
        elif criterion == "E" and Sn[..., 0, 0].size < 2000:
            w = np.linalg.eigvalsh(Sr)[..., 0]
            val = 1.0 / np.sqrt(w)
            bad = ~(w > 0)
        elif criterion == "E":
            # largest eigenvalue of the inverse by power iteration (Rayleigh quotient; 5x
            # faster than eigvalsh on 8x8 batches, exact to 1e-8 relative here)
            Ci = np.linalg.inv(Sr)
            v = np.broadcast_to(_E_START[:m], Sn.shape[:-1]).copy()
            for _ in range(40):
                v = np.einsum("...ij,...j->...i", Ci, v)
                v /= np.linalg.norm(v, axis=-1, keepdims=True)
            lam = np.einsum("...i,...ij,...j->...", v, Ci, v)
            val = np.sqrt(lam)
            bad = ~(lam > 0)
        else:
            d = np.diagonal(np.linalg.inv(Sr), axis1=-2, axis2=-1)
            val = np.sqrt(np.mean(d, axis=-1) if criterion == "A" else np.max(d, axis=-1))
            bad = np.any(d <= 0, axis=-1)
    return np.where(bad | ~np.isfinite(val) | (tr <= 0), INFEASIBLE, np.minimum(val, INFEASIBLE))


def bound_covariance(S) -> np.ndarray:
    """The bound (inverse of the information ``S``, 2n x 2n), all inf when ``S`` is
    singular to a relative tolerance of 1e-10 (an unobservable schedule)."""
    d = np.sqrt(np.abs(np.diagonal(S)))
    d = np.where(d > 0, d, 1.0)
    w, V = np.linalg.eigh(S / d[:, None] / d[None, :])
    if w[0] <= _REL_EIG_TOL * abs(w[-1]):
        return np.full_like(S, np.inf)
    return (V / w) @ V.T / d[:, None] / d[None, :]
