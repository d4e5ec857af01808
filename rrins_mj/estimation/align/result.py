"""What an alignment of a log returns: :class:`MovingAlignment`, its verdict
(:class:`AlignmentVerdict`) and, for the Kalman filter, its typed figures
(:class:`KalmanDetails`).

The verdict is computed here, in the library, from the numbers it rests on: a log that turns
through gimbal stops is not for the static and inertial-frame alignments (their 1-sigma does
not hold there); the Kalman filter's mean normalised innovation squared (NIS) is held to a
range on both sides: the two-sided 99.9 % chi-square range when it used the gimbal's
encoders on a still base (the model is complete), else ``[1 / NIS_LIMIT, NIS_LIMIT]`` (on a
moving base, with or without encoders, the base's own motion, taken as white noise, is
coloured and only a gross misfit is flagged). Within it the model fits; above
it the data do not fit the model and the answer is not trusted; below it the filter assumed
more noise than the log shows: the answer stands (trusted) and its stated 1-sigma is
pessimistic, by up to the factor ``1 / sqrt(NIS)`` by which the innovations are smaller than
their predicted 1-sigma (:attr:`AlignmentVerdict.sigma_pessimism`). With a gravity-error
state, an estimate of the site's gravity far off its prior (:data:`GRAVITY_Z_LIMIT`) where the
log tells it from the biases says the site or its gravity model is wrong: not trusted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rrins_mj.core.frames import attitude_error, dcm_to_attitude
from rrins_mj.core.tables import html_table
from rrins_mj.core.units import UG
from rrins_mj.estimation.nav.strapdown import attitude_std

__all__ = ["GRAVITY_Z_LIMIT", "NIS_FITS", "NIS_LIMIT", "AlignmentVerdict", "KalmanDetails",
           "MovingAlignment"]

#: Mean normalised innovation squared above which the Kalman filter's answer is not trusted
#: on a log without a gimbal schedule (with one, the 99.9 % chi-square bound applies); below
#: ``1 / NIS_LIMIT`` its 1-sigma is called pessimistic.
NIS_LIMIT = 3.0

#: The values of :attr:`AlignmentVerdict.nis_fit`.
NIS_FITS = ("fits", "above", "below")

#: The Kalman filter's gravity-error estimate is held to this many 1-sigma of its prior (the
#: two-sided 99.9 % normal bound, on the estimate's own prior spread) when the log tells it
#: from the biases (its 1-sigma below half the prior's): beyond, the log's gravity contradicts
#: the site's model (a wrong site or gravity model) and the answer is not trusted.
GRAVITY_Z_LIMIT = 3.29


@dataclass(frozen=True)
class AlignmentVerdict:
    """Whether an alignment is to be trusted, and the numbers that say so.

    Attributes
    ----------
    trusted : bool
    gimbal_schedule : bool
        The log turns through gimbal stops (its encoder angles change); for the Kalman filter:
        it used the encoders, and on a still base the chi-square range of its NIS applies.
    base_moves : bool
        Kalman filter with encoders: the base's own turning it measured exceeds the encoder
        1-sigma (a moving base), so the NIS is held to ``[1 / NIS_LIMIT, NIS_LIMIT]``. Static
        alignment: the gyros' body-rate spread exceeds their noise by more than
        ``MOTION_RATIO`` (:func:`rrins_mj.estimation.bias.verdict.motion_ratio`): the motion
        enters the means it aligns from, and the answer is not trusted.
    motion_ratio : float or None
        Static alignment of a redundant layout: that spread's variance over the noise's
        (about 1 on a still base); None where it was not tested.
    nis : float or None
        Kalman filter: mean normalised innovation squared per measurement (1 when the model
        fits).
    nis_bounds : (float, float) or None
        Its two-sided 99.9 % range when the model fits.
    nis_dof : int or None
        The innovations behind it.
    nis_limit : float or None
        The upper limit the NIS was held to (``nis_bounds[1]`` on a gimbal schedule, else
        :data:`NIS_LIMIT`): above it the answer is not trusted.
    nis_lower : float or None
        The lower limit (``nis_bounds[0]`` on a gimbal schedule, else ``1 / NIS_LIMIT``):
        below it the stated 1-sigma is pessimistic (the answer is still trusted: its errors
        are smaller than stated, not larger).
    nis_groups : tuple of (str, float, int, float, float)
        Per group of measurement rows (the zero displacement or velocity, each kind's parity,
        the base attitude): its name, mean NIS, innovations and lower and upper limits (as
        ``nis_lower``, ``nis_limit``). A group below its lower limit makes the 1-sigma
        pessimistic even when the mean over all groups is within its range (a redundant
        layout's parity rows, which fit, hide a zero-displacement noise set 100x too high).
    gravity : (float, float, float) or None
        Kalman filter with a gravity-error state: the estimate of the log's gravity minus the
        model's, its 1-sigma and its prior 1-sigma, m/s^2.
    gravity_z : float or None
        That estimate over the spread the prior gives it, ``sqrt(prior^2 - 1sigma^2)``, when
        the log tells gravity from the biases (1-sigma below half the prior's); else None.
    """

    trusted: bool = True
    gimbal_schedule: bool = False
    base_moves: bool = False
    nis: float | None = None
    nis_bounds: tuple[float, float] | None = None
    nis_dof: int | None = None
    nis_limit: float | None = None
    nis_lower: float | None = None
    motion_ratio: float | None = None
    nis_groups: tuple[tuple[str, float, int, float, float], ...] = ()
    gravity: tuple[float, float, float] | None = None
    gravity_z: float | None = None

    @classmethod
    def of_method(cls, gimbal_schedule: bool, base_moves: bool = False,
                  motion_ratio: float | None = None) -> AlignmentVerdict:
        """A static or inertial-frame alignment: not trusted on a gimbal schedule, nor (the
        static one) on a base that moves."""
        return cls(trusted=not (gimbal_schedule or base_moves), gimbal_schedule=gimbal_schedule,
                   base_moves=base_moves, motion_ratio=motion_ratio)

    @classmethod
    def of_filter(cls, nis: float, nis_bounds: tuple[float, float], nis_dof: int,
                  gimbal_schedule: bool,
                  gravity: tuple[float, float, float] | None = None,
                  groups: Sequence[tuple[str, float, int, tuple[float, float]]] = (),
                  base_moves: bool = False) -> AlignmentVerdict:
        """The Kalman filter's: its NIS against the chi-square range or
        ``[1 / NIS_LIMIT, NIS_LIMIT]``, and its gravity-error estimate (``gravity``:
        estimate, 1-sigma, prior 1-sigma, m/s^2) against :data:`GRAVITY_Z_LIMIT`; trusted
        unless the NIS is above its range or the gravity off its prior. ``groups``: per group
        of measurement rows (name, mean NIS, innovations, its chi-square range);
        ``base_moves``: the chi-square range does not apply on a gimbal schedule either."""
        chi2 = gimbal_schedule and not base_moves
        lower, limit = nis_bounds if chi2 else (1.0 / NIS_LIMIT, NIS_LIMIT)
        grp = []
        for name, g_nis, g_dof, g_bounds in groups:
            lo_g, hi_g = g_bounds if chi2 else (1.0 / NIS_LIMIT, NIS_LIMIT)
            grp.append((str(name), float(g_nis), int(g_dof), float(lo_g), float(hi_g)))
        z = None
        if gravity is not None:
            dg, sd, sp = (float(x) for x in gravity)
            gravity = (dg, sd, sp)
            if sd < 0.5 * sp:
                z = dg / math.sqrt(sp * sp - sd * sd)
        off = z is not None and abs(z) > GRAVITY_Z_LIMIT
        return cls(trusted=bool(nis <= limit) and not off, gimbal_schedule=gimbal_schedule,
                   base_moves=bool(base_moves),
                   nis=float(nis), nis_bounds=(float(nis_bounds[0]), float(nis_bounds[1])),
                   nis_dof=int(nis_dof), nis_limit=float(limit), nis_lower=float(lower),
                   nis_groups=tuple(grp), gravity=gravity, gravity_z=z)

    @property
    def gravity_off(self) -> bool:
        """The log's gravity contradicts the model's (beyond :data:`GRAVITY_Z_LIMIT`)."""
        return self.gravity_z is not None and abs(self.gravity_z) > GRAVITY_Z_LIMIT

    def gravity_text(self) -> str:
        """One sentence on the gravity-error estimate (µg of standard gravity), or ""."""
        if self.gravity is None:
            return ""
        dg, sd, sp = (x / UG for x in self.gravity)
        head = (f"gravity: the log's minus the model's {dg:+.3g} ± {sd:.2g} µg (prior 1σ "
                f"{sp:.3g} µg)")
        if self.gravity_z is None:
            return (f"{head}; this log does not tell it from the vertical accelerometer bias, "
                    "whose 1σ includes it")
        if self.gravity_off:
            return (f"{head}: {abs(self.gravity_z):.3g}× its prior's spread, the log's gravity "
                    "contradicts the site's model (a wrong site or gravity model); the answer "
                    "is not to be trusted")
        return f"{head}: within its prior"

    @property
    def filter(self) -> bool:
        """True when the verdict rests on a filter's innovations."""
        return self.nis is not None

    @property
    def fits(self) -> bool:
        """The NIS is at most its upper limit (True when there is no NIS)."""
        return self.nis is None or self.nis_limit is None or self.nis <= self.nis_limit

    @property
    def nis_groups_below(self) -> tuple[tuple[str, float, int, float, float], ...]:
        """The groups of measurement rows whose NIS is below their lower limit."""
        return tuple(g for g in self.nis_groups if g[1] < g[3])

    @property
    def nis_below_range(self) -> bool:
        """The NIS, or one group's, below its lower limit: the stated 1-sigma is
        pessimistic (on the safe side)."""
        return self.nis is not None and self.nis_lower is not None and (
            self.nis < self.nis_lower or bool(self.nis_groups_below))

    @property
    def nis_fit(self) -> str | None:
        """``"fits"`` (within the range), ``"above"`` (the data do not fit the model: not
        trusted) or ``"below"`` (the 1-sigma is pessimistic); None without a NIS."""
        if self.nis is None:
            return None
        return "above" if not self.fits else "below" if self.nis_below_range else "fits"

    @property
    def sigma_pessimism(self) -> float | None:
        """Below the range: ``1 / sqrt(NIS)`` (> 1), the factor by which the innovations
        are smaller than their predicted 1-sigma, and the factor by which the stated 1-sigma
        is too large where the measurements limit it (less where the prior does); else None."""
        if not self.nis_below_range or self.nis is None:
            return None
        low = [g[1] for g in self.nis_groups_below]
        if self.nis_lower is not None and self.nis < self.nis_lower:
            low.append(self.nis)
        return 1.0 / math.sqrt(max(min(low), 1e-300))

    def nis_text(self) -> str:
        """One sentence: the NIS, its range and what it says, with the groups of measurement
        rows outside their own range (for reports)."""
        if self.nis is None or self.nis_limit is None or self.nis_lower is None:
            return ""
        if self.gimbal_schedule and not self.base_moves:
            rng = (f"the 99.9 % chi-square range for {self.nis_dof} innovations is "
                   f"{self.nis_lower:.3g}-{self.nis_limit:.3g}")
        else:
            why = ("on a moving base, whose motion is coloured" if self.gimbal_schedule
                   else "without a gimbal schedule")
            rng = f"range {self.nis_lower:.3g}-{self.nis_limit:g} {why}"
        head = f"mean normalised innovation² {self.nis:.3g} per measurement (1 expected; {rng})"

        def listed(groups) -> str:
            return "; ".join(f"{g[0]} {g[1]:.3g}, range {g[3]:.3g}-{g[4]:.3g}" for g in groups)

        fit = self.nis_fit
        if fit == "above":
            high = [g for g in self.nis_groups if g[1] > g[4]]
            where = f" ({listed(high)})" if high else ""
            return (f"{head}: above it{where}, the data do not fit the filter's model (more "
                    "motion or noise than assumed, a wrong site, or a fault); the answer is not "
                    "to be trusted")
        if fit == "below":
            assert self.sigma_pessimism is not None
            low = self.nis_groups_below
            where = f" ({listed(low)})" if low else ""
            side = ("below it" if self.nis < self.nis_lower
                    else "within it, but rows below their own range")
            return (f"{head}: {side}{where}: the filter assumes more noise than the log shows, "
                    f"its innovations are down to {1 / self.sigma_pessimism:.2g}× their "
                    f"predicted 1σ; its 1σ is pessimistic, too large by up to "
                    f"{self.sigma_pessimism:.3g}× (on the safe side: it does not make the "
                    "answer untrusted)")
        return f"{head}: the model fits"


@dataclass(frozen=True, eq=False)
class KalmanDetails:
    """The figures of a Kalman-filter alignment (SI; n sensors of each kind, B updates).

    Attributes
    ----------
    accel_bias_mps2, gyro_bias_radps : ndarray, shape (n,)
        Bias estimates, m/s^2 and rad/s.
    accel_bias_std_mps2, gyro_bias_std_radps : ndarray, shape (n,)
        Their 1-sigma.
    bias_covariance_si : ndarray, shape (2n, 2n)
        [accel; gyro] bias covariance.
    bias_history_mps2_radps, bias_std_history : ndarray, shape (B, 2n)
        The bias estimates and 1-sigma at the block ends.
    updates : int
    update_hz : float
    measurement : str
        ``"displacement"`` or ``"velocity"``.
    measurements : list of str
        The names of the measurement rows.
    disturbance_si : list of float
        1-sigma of the base's own displacement (m) or velocity (m/s) per ENU axis.
    disturbance_source, noise_source, bias_prior_source, initial : str
        Where the disturbance, the white noise, the bias prior and the start came from.
    noise_si : [sigma_f (n,), sigma_w (n,)]
        Per-sample white noise used, m/s^2 and rad/s.
    bias_prior_si : [sigma_a (n,), sigma_g (n,)]
        Prior 1-sigma of the biases.
    unobservable : list of str
        Bias directions left at more than 90 % of their prior 1-sigma.
    dcm_start : ndarray, shape (3, 3)
        ``C_bn`` the last pass started from.
    base_attitude_std_rad : list of float or None
        With encoders: 1-sigma of the base-attitude measurement, rad.
    moving_blocks : int or None
        With encoders: blocks propagated only (the gimbal turning).
    passes : int or None
        With encoders: passes made.
    gravity_std_mps2 : float
        Prior 1-sigma of the site's gravity magnitude about the model's, m/s^2 (0: taken as
        exact).
    gravity_error_mps2, gravity_error_std_mps2 : float or None
        The estimate of the true gravity minus the model's, and its 1-sigma, m/s^2 (None when
        gravity is taken as exact). On a still IMU it is not told from the vertical
        accelerometer bias, whose 1-sigma then includes ``gravity_std_mps2``.
    """

    accel_bias_mps2: np.ndarray
    gyro_bias_radps: np.ndarray
    accel_bias_std_mps2: np.ndarray
    gyro_bias_std_radps: np.ndarray
    bias_covariance_si: np.ndarray = field(repr=False)
    bias_history_mps2_radps: np.ndarray = field(repr=False)
    bias_std_history: np.ndarray = field(repr=False)
    updates: int = 0
    update_hz: float = 0.0
    measurement: str = "displacement"
    measurements: list[str] = field(default_factory=list)
    disturbance_si: list[float] = field(default_factory=list)
    disturbance_source: str = ""
    noise_si: list[list[float]] = field(default_factory=list)
    noise_source: str = ""
    bias_prior_si: list[list[float]] = field(default_factory=list)
    bias_prior_source: str = ""
    initial: str = ""
    unobservable: list[str] = field(default_factory=list)
    dcm_start: np.ndarray | None = field(default=None, repr=False)
    base_attitude_std_rad: list[float] | None = None
    moving_blocks: int | None = None
    passes: int | None = None
    gravity_std_mps2: float = 0.0
    gravity_error_mps2: float | None = None
    gravity_error_std_mps2: float | None = None


def _plain(v: Any) -> Any:
    return np.asarray(v).tolist() if isinstance(v, np.ndarray) else v


@dataclass(frozen=True, eq=False)
class MovingAlignment:
    """An alignment of a log that may move: the attitude at ``time_s`` and how it was reached.

    Attributes
    ----------
    method : str
        The alignment method's name (``"static"``, ``"inertial"``, ``"kf"``, ...).
    time_s : float
        The time the attitude refers to, s (the log's clock).
    dcm : ndarray, shape (3, 3)
        ``C_bn`` at ``time_s``.
    covariance : ndarray, shape (3, 3)
        Covariance of the error phi (E, N, U), rad^2 (what it includes: ``covariance_note``).
    history_t : ndarray, shape (M,)
        Times of the histories, s.
    history_dcm : ndarray, shape (M, 3, 3)
        The estimated ``C_bn`` at those times.
    history_std : ndarray, shape (M, 3)
        1-sigma of (roll, pitch, heading) there, rad.
    covariance_note : str
        What the covariance includes and assumes, for the report.
    verdict : AlignmentVerdict
        Whether to trust it, and why.
    kalman : KalmanDetails or None
        The Kalman filter's figures.
    window_s : (float, float) or None
        Static alignment: the span of the log's means, s.
    residual_rms_m : float or None
        Inertial-frame alignment: RMS of the fit's residuals, m.
    bias_std_si : [sigma_a (n,), sigma_g (n,)] or None
        Inertial-frame alignment: the bias 1-sigma added to the covariance.
    stops : Any
        A method on the log's gimbal stops: its own result (the CLI reports it).

    ``roll``, ``pitch``, ``heading`` (rad) and ``std`` (rad, (3,)) are derived.
    """

    method: str
    time_s: float
    dcm: np.ndarray
    covariance: np.ndarray
    history_t: np.ndarray = field(repr=False)
    history_dcm: np.ndarray = field(repr=False)
    history_std: np.ndarray = field(repr=False)
    covariance_note: str = ""
    verdict: AlignmentVerdict = field(default_factory=AlignmentVerdict)
    kalman: KalmanDetails | None = field(default=None, repr=False)
    window_s: tuple[float, float] | None = None
    residual_rms_m: float | None = None
    bias_std_si: list[list[float]] | None = field(default=None, repr=False)
    stops: Any = field(default=None, repr=False)

    @property
    def attitude(self) -> tuple[float, float, float]:
        """(roll, pitch, heading), rad."""
        r, p, h = dcm_to_attitude(self.dcm)
        return float(r), float(p), float(h)

    @property
    def roll(self) -> float:
        return self.attitude[0]

    @property
    def pitch(self) -> float:
        return self.attitude[1]

    @property
    def heading(self) -> float:
        return self.attitude[2]

    @property
    def std(self) -> np.ndarray:
        return attitude_std(self.dcm, self.covariance)

    @property
    def phi_std(self) -> np.ndarray:
        """1-sigma of phi (E, N, U), rad."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def error(self, dcm_true: np.ndarray) -> np.ndarray:
        """phi (E, N, U) of this attitude against the true ``C_bn`` at ``time_s``, rad."""
        return attitude_error(self.dcm, dcm_true)

    def details(self) -> dict[str, Any]:
        """The method's figures by their JSON names (SI; arrays as given)."""
        out: dict[str, Any] = {}
        if self.window_s is not None:
            out["window_s"] = list(self.window_s)
        if self.residual_rms_m is not None:
            out["residual_rms_m"] = self.residual_rms_m
        if self.bias_std_si is not None:
            out["bias_std_si"] = self.bias_std_si
        k = self.kalman
        if k is not None:
            v = self.verdict
            out.update({
                "accel_bias_mps2": k.accel_bias_mps2, "gyro_bias_radps": k.gyro_bias_radps,
                "accel_bias_std_mps2": k.accel_bias_std_mps2,
                "gyro_bias_std_radps": k.gyro_bias_std_radps,
                "bias_covariance_si": k.bias_covariance_si,
                "bias_history_mps2_radps": k.bias_history_mps2_radps,
                "bias_std_history": k.bias_std_history,
                "nis": v.nis, "nis_dof": v.nis_dof, "nis_bounds": v.nis_bounds,
                "nis_limits": [v.nis_lower, v.nis_limit], "nis_fit": v.nis_fit,
                "sigma_pessimism": v.sigma_pessimism,
                "nis_groups": [{"rows": g[0], "nis": g[1], "dof": g[2], "limits": [g[3], g[4]]}
                               for g in v.nis_groups],
                "updates": k.updates, "update_hz": k.update_hz,
                "measurement": k.measurement, "measurements": k.measurements,
                "disturbance_si": k.disturbance_si, "disturbance_source": k.disturbance_source,
                "noise_si": k.noise_si, "noise_source": k.noise_source,
                "bias_prior_si": k.bias_prior_si, "bias_prior_source": k.bias_prior_source,
                "initial": k.initial, "unobservable": k.unobservable,
                "dcm_start": k.dcm_start, "gravity_std_mps2": k.gravity_std_mps2,
                "gravity_error_mps2": k.gravity_error_mps2,
                "gravity_error_std_mps2": k.gravity_error_std_mps2,
                "gravity_z": v.gravity_z, "gravity_off": v.gravity_off})
            if k.moving_blocks is not None:
                out["base_attitude_std_rad"] = k.base_attitude_std_rad
                out["moving_blocks"] = k.moving_blocks
                out["passes"] = k.passes
        else:
            if self.verdict.gimbal_schedule:
                out["gimbal_schedule"] = True
            if self.verdict.motion_ratio is not None:
                out["motion_ratio"] = self.verdict.motion_ratio
                out["base_moves"] = self.verdict.base_moves
            if self.verdict.gimbal_schedule or self.verdict.motion_ratio is not None:
                out["trusted"] = self.verdict.trusted
        return out

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``rrins-mj align`` (degrees at this edge; unit in every name)."""
        r, p, h = self.attitude
        hd = math.degrees(h)
        if hd >= 360.0 - 5e-10:
            hd -= 360.0
        out = {"method": self.method, "time_s": float(self.time_s),
               "roll_deg": math.degrees(r), "pitch_deg": math.degrees(p), "heading_deg": hd,
               "std_deg": np.degrees(self.std).tolist(),
               "phi_std_deg": np.degrees(self.phi_std).tolist(),
               "dcm_bn": self.dcm.tolist(), "covariance_phi_rad2": self.covariance.tolist(),
               "covariance_note": self.covariance_note}
        for key, v in self.details().items():
            out[key] = _plain(v)
        return out

    def _repr_html_(self) -> str:
        d = self.to_dict()
        rows: list[tuple[object, ...]] = [
            (name, f"{d[f'{name}_deg']:.4f}", f"{s:.3g}", "°")
            for name, s in zip(("roll", "pitch", "heading"), d["std_deg"], strict=True)]
        rows += [(f"φ{a}", "", f"{s:.3g}", "°") for a, s in zip("ENU", d["phi_std_deg"],
                                                               strict=True)]
        v = self.verdict
        notes = [t for t in (v.nis_text(), v.gravity_text(), self.covariance_note) if t]
        rows += [("note", t, "", "") for t in notes]
        trust = "trusted" if v.trusted else "NOT TO BE TRUSTED"
        return html_table(("quantity", "estimate", "1σ", "unit"), rows,
                          caption=f"Alignment ({self.method}) at t = {self.time_s:g} s: {trust}")
