"""Stop-schedule optimisation: which stops, in which order, with how long a dwell.

The bound minimised is the Cramér-Rao bound on the 2n zero biases (docs/method.md §6.4, the model of
:mod:`rrins_mj.estimation.observability`), with the time of every slew predicted by the
:class:`~rrins_mj.motion.slewtime.SlewTimeModel` fitted on the MuJoCo gimbal. A schedule of K stops
visited from ``start`` costs

    total_time = sum_k slew_k + sum_k dwell_k  <=  time_budget_s,

and stop k's mean has the per-sample white noise divided by ``sqrt(dwell_k * imu_rate_hz)``.

Criteria (all in units of a *normalised standard deviation*, smaller is better). The bound
``P`` (2n x 2n, [accel; gyro]) is normalised by a reference std per bias, ``P_norm = R^-1 P
R^-1`` with ``R = diag(ref)``, so that accelerometer and gyro biases are comparable:

* ``reference="noise"`` (default): ``ref_i = sigma_i / sqrt(60 s * imu_rate_hz)``, the
  noise-of-the-mean of sensor i over one of the paper's 60 s stops; a normalised std of 1
  means "as good as averaging that sensor's white noise for 60 s with no unknown attitude".
* ``reference="paper"``: the paper's smallest biases, 1e-4 g and 0.01 deg/h (a normalised
  std of 0.01 is 1 % of them).
* ``reference=(ref_accel, ref_gyro)``: SI values, scalars or (n,) arrays.

``"A"``: ``sqrt(trace(P_norm) / 2n)`` (RMS std); ``"D"``: ``det(P_norm)^(1/4n)`` (geometric
mean std; D-optimal design); ``"E"``: ``sqrt(lambda_max(P_norm))`` (worst linear combination);
``"max-std"``: ``max_i sqrt(P_norm_ii)`` (worst single bias).

The search
----------
Two stops: exhaustive over the second stop's attitude on a ``grid_deg`` grid (roll, pitch,
heading; ~181 000 candidates at 5 deg, batched closed-form Fisher matrices), the first stop at
``start``; then the best candidates are polished over both attitudes and the dwell split.
Putting the first stop at the start costs nothing in information for the rotation-invariant
criteria A, D and E and an isotropic layout (``H^T H`` proportional to I, equal noise, no
encoders): the bound depends only on the rotation between the stops, because a common body
rotation of all stops rotates the body-frame biases and leaves trace, determinant and
eigenvalues unchanged; it saves the first slew. Otherwise (``max-std``, non-isotropic layouts,
encoders) the polish moves the first stop too. More stops: :func:`scipy.optimize.
differential_evolution` (seeded, vectorised over the population) over every attitude and the
dwell split, with the same first-stop rule.

Findings (paper noise, 40 deg latitude, 130 s total; ``python scripts/bench_optimize.py``):

* The D-optimal two-stop pair has ``abs(D)/cos^3 L = 0.995`` (the paper's Group 3 family,
  ``abs(D) = 1``, is D-optimal at equal dwells; the optimum trades a little D for a shorter
  slew). The A/E/max-std optima are other pairs (near a 180 deg turn about a near-vertical
  axis): with two stops one accelerometer direction is known only through each stop's
  gyro-derived tilt, and that, not D, limits the worst std (normalised ~50-100: Group 3's
  sensors 3 and 4).
* Three stops make all eight biases observable at the noise level (largest normalised std
  1.16 against 99 for the best pair; D criterion 0.954 against 1.583), for the same total time.
  Confirmed end to end on MuJoCo data with the joint estimator (tests/test_optimize.py).
* Four and six stops buy nothing more: the search collapses them onto the three-stop schedule
  (repeated attitudes, no slew), because each distinct stop costs ~4.5 s of settling plus the
  move; forced >= 20 deg apart they are slightly worse (0.975, 1.014).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from rrins_mj.core.earth import Earth
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_to_dcm
from rrins_mj.core.paper import TAB2_GROUPS_DEG
from rrins_mj.core.units import DPH, G_UNIT_MPS2, unit_label
from rrins_mj.estimation.information import (
    schedule_information,
    schedule_information_arrays,
    stop_information,
    unit_stop_information,
)
from rrins_mj.estimation.observability import pair_observability
from rrins_mj.io.scenario import MAX_PITCH_DEG, Scenario, Stop
from rrins_mj.studies.optimize_problem import (
    INFEASIBLE,
    ScheduleProblem,
    bound_covariance,
    criterion_from_information,
    schedule_problem,
    search_criterion,
)

__all__ = [
    "ScheduleResult", "ScheduleSearch", "compare_stop_counts", "comparison_table",
    "evaluate_schedule", "optimize_schedule", "paper_group_results", "random_schedule",
    "schedule_information", "stop_information",
]

# ----------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class ScheduleResult:
    """An evaluated (or optimised) stop schedule.

    Attributes
    ----------
    stops : tuple of Stop
        Attitudes (deg) and dwells (s), in visiting order.
    start_deg : tuple of 3 float
        Attitude the schedule starts from, deg.
    crlb : ndarray, shape (2n, 2n)
        Bound on the bias covariance, [accel (m/s^2); gyro (rad/s)].
    stds : ndarray, shape (2n,)
        ``sqrt(diag(crlb))``, SI.
    normalized_stds : ndarray, shape (2n,)
        ``stds / reference``.
    reference : ndarray, shape (2n,)
        Normalisation std per bias, SI.
    criterion : str
    value : float
        Criterion value (normalised std; inf if unobservable).
    total_time_s : float
        Slews plus dwells, s.
    slew_times_s, dwell_times_s : ndarray, shape (K,)
        Predicted slew into each stop and its dwell, s.
    pair_d : float or None
        ``D / cos^3 L`` (docs/method.md §6.2) for two stops, else None.
    method : str
        "grid+polish", "differential_evolution", "evaluate", "random".
    evaluations : int
        Candidate schedules evaluated.
    wall_s : float
        Optimiser wall time, s.
    extra : dict
        Details (grid size, DE result message...).
    """
    stops: tuple
    start_deg: tuple
    crlb: np.ndarray
    stds: np.ndarray
    normalized_stds: np.ndarray
    reference: np.ndarray
    criterion: str
    value: float
    total_time_s: float
    slew_times_s: np.ndarray
    dwell_times_s: np.ndarray
    pair_d: float | None = None
    method: str = "evaluate"
    evaluations: int = 1
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def n_stops(self) -> int:
        return len(self.stops)

    @property
    def attitudes_deg(self) -> np.ndarray:
        """(K, 3) (roll, pitch, heading), deg."""
        return np.array([[s.roll_deg, s.pitch_deg, s.heading_deg] for s in self.stops])

    def to_scenario(self, base: Scenario | None = None) -> Scenario:
        """The schedule as a :class:`~rrins_mj.io.scenario.Scenario` (base's Earth, errors, rate).

        Parameters
        ----------
        base : Scenario, optional
            Supplies everything but the stops and the start (default: the paper's).
        """
        if base is None:
            base = Scenario.paper(3)
        return base.replace(stops=tuple(self.stops), start=tuple(self.start_deg),
                            name=f"optimized-{self.n_stops}-stops-{self.criterion}")

    def to_dict(self) -> dict:
        """Plain numbers (SI, plus deg for the stops) for JSON."""
        n = self.stds.size // 2
        return {"criterion": self.criterion, "value": float(self.value),
                "n_stops": self.n_stops, "stops": [s.to_dict() for s in self.stops],
                "start_deg": list(self.start_deg), "total_time_s": self.total_time_s,
                "slew_times_s": self.slew_times_s.tolist(),
                "dwell_times_s": self.dwell_times_s.tolist(),
                "accel_std_mps2": self.stds[:n].tolist(), "gyro_std_radps": self.stds[n:].tolist(),
                "normalized_stds": self.normalized_stds.tolist(),
                "pair_d_over_cos3L": self.pair_d, "method": self.method,
                "evaluations": self.evaluations, "wall_s": self.wall_s}

    def summary(self, g_unit: float = G_UNIT_MPS2) -> str:
        """A printable table of the schedule and its bound (accel in µg, gyro in °/h)."""
        n = self.stds.size // 2
        lines = [f"{self.n_stops} stops, criterion {self.criterion} = {self.value:.4g} "
                 f"(normalised std)"
                 + (f", D/cos^3 L = {self.pair_d:+.4f}" if self.pair_d is not None else ""),
                 f"total {self.total_time_s:.1f} s (slews {self.slew_times_s.sum():.1f} s + "
                 f"dwells {self.dwell_times_s.sum():.1f} s)",
                 f"{'stop':>4} {'roll':>8} {'pitch':>8} {'heading':>8} {'slew s':>7} "
                 f"{'dwell s':>8}"]
        for k, s in enumerate(self.stops):
            lines.append(f"{k + 1:>4} {s.roll_deg:8.2f} {s.pitch_deg:8.2f} {s.heading_deg:8.2f} "
                         f"{self.slew_times_s[k]:7.2f} {self.dwell_times_s[k]:8.2f}")
        acc = " ".join(f"{x / (1e-6 * g_unit):8.4f}" for x in self.stds[:n])
        gyr = " ".join(f"{x / DPH:8.2e}" for x in self.stds[n:])
        lines.append(f"CRLB std accel ({unit_label('ug')}):   {acc}")
        lines.append(f"CRLB std gyro ({unit_label('dph')}):   {gyr}")
        lines.append("normalised stds:       "
                     + " ".join(f"{x:.3g}" for x in self.normalized_stds))
        return "\n".join(lines)


def _result(prob: ScheduleProblem, att_rad, dwells, *, method, evaluations=1, wall_s=0.0,
            extra=None) -> ScheduleResult:
    att_rad = np.asarray(att_rad, float).reshape(-1, 3)
    dwells = np.asarray(dwells, float).reshape(-1)
    slews = np.asarray(prob.slew.schedule_times(att_rad, prob.start), float)
    C = attitude_to_dcm(att_rad[:, 0], att_rad[:, 1], att_rad[:, 2])
    S = schedule_information_arrays(C, dwells * prob.rate_hz, prob.earth, prob.H, prob.sigma,
                                    prob.encoder)
    value = float(criterion_from_information(S, prob.ref, prob.criterion))
    P = bound_covariance(S)
    stds = np.sqrt(np.diag(P))
    deg = np.degrees(att_rad)
    stops = tuple(Stop(float(_wrap180(r)), float(p), float(np.mod(h, 360.0)), float(d),
                       label=f"stop {k + 1}")
                  for k, ((r, p, h), d) in enumerate(zip(deg, dwells, strict=True)))
    pair_d = float(pair_observability(C[0], C[1])) if len(C) == 2 else None
    return ScheduleResult(stops=stops, start_deg=tuple(float(x) for x in np.degrees(prob.start)),
                          crlb=P, stds=stds, normalized_stds=stds / prob.ref,
                          reference=prob.ref, criterion=prob.criterion, value=value,
                          total_time_s=float(slews.sum() + dwells.sum()),
                          slew_times_s=slews, dwell_times_s=dwells, pair_d=pair_d,
                          method=method, evaluations=int(evaluations), wall_s=float(wall_s),
                          extra=dict(extra or {}))


def _wrap180(x):
    return np.mod(np.asarray(x) + 180.0, 360.0) - 180.0


# ----------------------------------------------------------------------------- objective
def _decode(prob: ScheduleProblem, X, K):
    """Decision vectors X (P, D) -> attitudes (P, K, 3) rad and dwells (P, K) s (or None)."""
    X = np.atleast_2d(X)
    P = X.shape[0]
    n_free = K - 1 if prob.fix_first else K
    att = X[:, : 3 * n_free].reshape(P, n_free, 3)
    if prob.fix_first:
        att = np.concatenate([np.broadcast_to(np.degrees(prob.start), (P, 1, 3)), att], axis=1)
    att = np.radians(att)
    u = X[:, 3 * n_free:]
    if u.shape[1] == K - 1:  # 2-stop polish: one split variable in [0, 1]
        u = np.concatenate([u, 1.0 - u], axis=1)
    u = np.clip(u, 0.0, None) + 1e-12
    w = u / u.sum(axis=1, keepdims=True)
    slews = prob.slew.schedule_times(att, prob.start)           # (P, K)
    free = prob.budget - slews.sum(axis=1) - K * prob.min_dwell   # (P,)
    dwells = prob.min_dwell + np.clip(free, 0.0, None)[:, None] * w
    return att, dwells, free


def _objective(prob: ScheduleProblem, X, K):
    att, dwells, free = _decode(prob, X, K)
    C = attitude_to_dcm(att[..., 0], att[..., 1], att[..., 2])
    S = schedule_information_arrays(C, dwells * prob.rate_hz, prob.earth, prob.H, prob.sigma,
                                    prob.encoder)
    val = search_criterion(S, prob.ref, prob.criterion)
    if prob.min_sep > 0:  # distinct stops: penalise pairs closer than min_sep
        i, j = np.triu_indices(K, 1)
        tr = np.einsum("pkab,pkab->pk", C[:, i], C[:, j])
        ang = np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
        deficit = np.clip(prob.min_sep - ang, 0.0, None).sum(axis=1)
        val = val * (1.0 + 100.0 * deficit)
    # infeasible (slews eat the budget): a penalty that still points the search back
    return np.where(free < 0, INFEASIBLE * (1.0 + np.clip(-free, 0, None)), val)


def _encode(prob: ScheduleProblem, result: ScheduleResult, K, bounds):
    """Decision vector of a schedule (padded/truncated to K stops), inside the bounds."""
    att = result.attitudes_deg
    dw = result.dwell_times_s
    if prob.fix_first:
        if np.max(np.abs(_wrap180(att[0] - np.degrees(prob.start)))) > 1e-6:
            att = np.vstack([np.degrees(prob.start), att])
            dw = np.r_[prob.min_dwell, dw]
    while len(att) < K:
        att = np.vstack([att, att[-1]])
        dw = np.r_[dw[:-1], dw[-1] / 2, dw[-1] / 2]
    att, dw = att[:K], dw[:K]
    free = att[1:] if prob.fix_first else att
    free = np.column_stack([_wrap180(free[:, 0]), free[:, 1], _wrap180(free[:, 2])])
    u = np.clip(dw - prob.min_dwell, 0.0, None)
    u = u / max(u.max(), 1e-12)
    x = np.r_[free.ravel(), u]
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    return np.clip(x, lo, hi)


def _bounds(prob: ScheduleProblem, K, split_vars):
    n_free = K - 1 if prob.fix_first else K
    b = [(-180.0, 180.0), (-prob.pitch_limit, prob.pitch_limit), (-180.0, 180.0)] * n_free
    return b + [(0.0, 1.0)] * split_vars


# ----------------------------------------------------------------------------- public API
def evaluate_schedule(attitudes_deg, dwells_s, *, earth: Earth, noise=None,
                      imu_rate_hz: float = 100.0, criterion: str = "D", axes=None,
                      encoder=None, slew_model=None, start=(0.0, 0.0, 0.0),
                      reference="noise") -> ScheduleResult:
    """Bound, criterion and time of a given schedule.

    Parameters
    ----------
    attitudes_deg : array_like, shape (K, 3)
        (roll, pitch, heading) of each stop, deg, in visiting order.
    dwells_s : float or array_like, shape (K,)
        Dwell of each stop, s.
    earth, noise, imu_rate_hz, criterion, axes, encoder, slew_model, start, reference
        As :func:`optimize_schedule`.

    Returns
    -------
    ScheduleResult
        ``total_time_s`` includes the predicted slews from ``start``.
    """
    att = np.radians(np.asarray(attitudes_deg, float).reshape(-1, 3))
    dw = np.broadcast_to(np.asarray(dwells_s, float), (att.shape[0],))
    prob = schedule_problem(earth=earth, noise=noise, imu_rate_hz=imu_rate_hz, time_budget_s=np.inf,
                    criterion=criterion, axes=axes, encoder=encoder, slew_model=slew_model,
                    start=start, reference=reference, min_dwell_s=1.0, fix_first=False)
    return _result(prob, att, dw, method="evaluate")


def paper_group_results(dwell_s: float = 60.0, *, time_budget_s: float | None = None,
                        **kw) -> dict:
    """:func:`evaluate_schedule` of the paper's Tab. 2 groups 1-3, ``{group: ScheduleResult}``.

    Parameters
    ----------
    dwell_s : float
        Dwell of each of the two positions, s.
    time_budget_s : float, optional
        Instead of ``dwell_s``: split what the predicted slew leaves of this total equally.
    **kw
        As :func:`evaluate_schedule`; ``start`` defaults to each group's first position (as
        in the paper's simulation, so only the slew between the two positions is counted).
    """
    out = {}
    for g, (p1, p2) in TAB2_GROUPS_DEG.items():
        kw_g = dict(kw)
        kw_g.setdefault("start", p1)
        dw = dwell_s
        if time_budget_s is not None:
            r = evaluate_schedule([p1, p2], 1.0, **kw_g)
            dw = (time_budget_s - r.slew_times_s.sum()) / 2.0
            if dw <= 0:
                raise ConfigurationError(f"time_budget_s={time_budget_s:g} s does not cover "
                                         f"group {g}'s slew")
        out[g] = evaluate_schedule([p1, p2], dw, **kw_g)
    return out


def random_schedule(n_stops: int, *, rng: np.random.Generator, earth: Earth,
                    time_budget_s: float, noise=None, imu_rate_hz: float = 100.0,
                    criterion: str = "D", axes=None, encoder=None, slew_model=None,
                    start=(0.0, 0.0, 0.0), reference="noise",
                    min_dwell_s: float = 1.0) -> ScheduleResult:
    """A random feasible schedule (uniform attitudes, equal dwells filling the budget).

    Redraws (up to 100 times) until the slews leave at least ``min_dwell_s`` per stop.
    """
    prob = schedule_problem(earth=earth, noise=noise, imu_rate_hz=imu_rate_hz,
                    time_budget_s=time_budget_s, criterion=criterion, axes=axes,
                    encoder=encoder, slew_model=slew_model, start=start, reference=reference,
                    min_dwell_s=min_dwell_s, fix_first=False)
    for _ in range(100):
        att = np.column_stack([rng.uniform(-180, 180, n_stops),
                               rng.uniform(-MAX_PITCH_DEG, MAX_PITCH_DEG, n_stops),
                               rng.uniform(0, 360, n_stops)])
        X = np.r_[att.ravel(), np.ones(n_stops)][None]
        a, d, free = _decode(prob, X, n_stops)
        if free[0] >= 0:
            return _result(prob, a[0], d[0], method="random")
    raise ConfigurationError(f"time_budget_s={time_budget_s:g} s leaves no time to dwell "
                             f"after the slews of {n_stops} random stops; raise it")


@dataclass(frozen=True)
class ScheduleSearch:
    """How :func:`optimize_schedule` searches, and which stops it may pick.

    Attributes
    ----------
    grid_deg : float
        Grid step of the two-stop exhaustive search, deg (5 deg: ~181 000 candidates).
    top_k : int
        Grid candidates polished (two stops).
    maxiter, popsize : int
        Differential-evolution settings (n_stops >= 3).
    init_from : ScheduleResult, optional
        A schedule put into the initial population (n_stops >= 3): its stops, padded by
        repeating the last one (or truncated), so the result is never worse than it.
    fix_first : bool or None
        Put the first stop at ``start``; None = when that loses nothing (A/D/E, isotropic
        layout, equal noise, no encoder).
    min_separation_deg : float
        Smallest rotation between any two stops, deg (n_stops >= 3; 0 = none). Without it the
        search may put two stops at one attitude (a free "stop", zero slew), which is how a
        schedule of K stops reduces to fewer when extra slews do not pay.
    pitch_limit_deg : float
        Largest abs(pitch) of any stop, deg (default the gimbal's 85 deg; the Gymnasium
        environment's actions stop at 80 deg).
    """

    grid_deg: float = 5.0
    top_k: int = 6
    maxiter: int = 300
    popsize: int = 15
    init_from: ScheduleResult | None = None
    fix_first: bool | None = None
    min_separation_deg: float = 0.0
    pitch_limit_deg: float = MAX_PITCH_DEG


def optimize_schedule(n_stops: int, *, earth: Earth, noise=None, time_budget_s: float,
                      criterion: str = "D", axes=None, encoder=None, slew_model=None,
                      start=(0.0, 0.0, 0.0), seed: int = 0, imu_rate_hz: float = 100.0,
                      reference="noise", min_dwell_s: float = 1.0,
                      search: ScheduleSearch | None = None) -> ScheduleResult:
    """Best schedule of ``n_stops`` stops for a total time (module docstring).

    Parameters
    ----------
    n_stops : int
        Number of stops (>= 2).
    earth : Earth
    noise : (sigma_f, sigma_w), SensorErrors or None
        Per-sample white-noise std at ``imu_rate_hz`` (m/s^2, rad/s; scalars or (n,)); None =
        the paper's 5e-6 g and 5e-3 deg/h.
    time_budget_s : float
        Slews plus dwells, s.
    criterion : {"A", "D", "E", "max-std"}
        Module docstring. Default "D" (the D-optimal pair is the paper's abs(D) = 1 family).
    axes : layout spec or None (tetrahedron)
    encoder : None, float (rad) or EncoderModel
        Encoder-aided bound (docs/method.md §6.4) instead of an unknown attitude per stop.
    slew_model : SlewTimeModel or None
        Default :meth:`SlewTimeModel.default` (fitted on the MuJoCo gimbal).
    start : (roll, pitch, heading), deg
        Where the gimbal is before the first slew.
    seed : int
        Seed of the differential evolution (and of nothing else: the grid is deterministic).
    imu_rate_hz : float
    reference : "noise", "paper" or (ref_accel, ref_gyro)
        Normalisation of the criterion (module docstring).
    min_dwell_s : float
        Smallest dwell of any stop, s.
    search : ScheduleSearch or None
        The search settings and the stops it may pick (grid step, differential-evolution
        size, warm start, first-stop rule, stop separation, pitch limit); None: the defaults.

    Returns
    -------
    ScheduleResult

    Raises
    ------
    ConfigurationError
        Bad arguments, or a budget too small for the slews plus ``min_dwell_s`` per stop.
    """
    from scipy.optimize import differential_evolution, minimize

    search = ScheduleSearch() if search is None else search
    grid_deg, top_k, init_from = search.grid_deg, search.top_k, search.init_from
    if isinstance(n_stops, bool) or int(n_stops) != n_stops or n_stops < 2:
        raise ConfigurationError(f"n_stops={n_stops!r} must be an integer >= 2 (one stop "
                                 "cannot separate biases from attitude)")
    K = int(n_stops)
    if not (np.isfinite(time_budget_s) and time_budget_s > K * min_dwell_s):
        raise ConfigurationError(f"time_budget_s={time_budget_s!r} must exceed n_stops * "
                                 f"min_dwell_s = {K * min_dwell_s:g} s plus the slews")
    if not (0 < grid_deg <= 90):
        raise ConfigurationError(f"grid_deg={grid_deg!r} must be in (0, 90] deg")
    prob = schedule_problem(earth=earth, noise=noise, imu_rate_hz=imu_rate_hz,
                    time_budget_s=time_budget_s, criterion=criterion, axes=axes,
                    encoder=encoder, slew_model=slew_model, start=start, reference=reference,
                    min_dwell_s=min_dwell_s, fix_first=search.fix_first,
                    min_separation_deg=search.min_separation_deg if K >= 3 else 0.0,
                    pitch_limit_deg=search.pitch_limit_deg)
    t0 = time.perf_counter()
    if K == 2:
        x, evals, extra = _two_stop(prob, grid_deg, top_k, minimize)
    else:
        n_free = K - 1 if prob.fix_first else K
        bounds = _bounds(prob, K, K)

        count = [0]

        def f(X):
            X = np.asarray(X, float)
            if X.ndim == 1:
                count[0] += 1
                return float(_objective(prob, X[None], K)[0])
            count[0] += X.shape[1]
            return _objective(prob, X.T, K)

        x0 = None if init_from is None else _encode(prob, init_from, K, bounds)
        res = differential_evolution(f, bounds, rng=np.random.default_rng(seed),
                                     maxiter=search.maxiter, popsize=search.popsize, tol=1e-8,
                                     mutation=(0.5, 1.0), recombination=0.9, polish=True,
                                     updating="deferred", vectorized=True, init="sobol",
                                     x0=x0)
        x, evals = res.x, count[0]
        extra = {"de_message": str(res.message), "de_nit": int(res.nit),
                 "n_free_stops": n_free}
    att, dw, free = _decode(prob, np.asarray(x)[None], K)
    if free[0] < 0:
        raise ConfigurationError(
            f"time_budget_s={time_budget_s:g} s is too small: the best schedule's slews leave "
            f"no dwell; raise the budget or lower n_stops / min_dwell_s")
    extra["fix_first"] = prob.fix_first
    return _result(prob, att[0], dw[0], method="grid+polish" if K == 2 else
                   "differential_evolution", evaluations=evals,
                   wall_s=time.perf_counter() - t0, extra=extra)


def _two_stop(prob: ScheduleProblem, grid_deg, top_k, minimize):
    """Exhaustive grid over the second stop (first at start), then local polish."""
    rolls = np.arange(-180.0, 180.0 - 1e-9, grid_deg)
    pitches = np.arange(0.0, prob.pitch_limit + 1e-9, grid_deg)
    pitches = np.unique(np.r_[-pitches, pitches])
    heads = np.arange(-180.0, 180.0 - 1e-9, grid_deg)
    R, P, Hh = np.meshgrid(rolls, pitches, heads, indexing="ij")
    cand = np.stack([R.ravel(), P.ravel(), Hh.ravel()], axis=-1)       # (G, 3) deg
    G = cand.shape[0]
    first = np.degrees(prob.start)
    vals = np.empty(G)
    chunk = 30000
    st = prob.start
    C0 = attitude_to_dcm(st[0], st[1], st[2])
    M0 = schedule_information_arrays(C0[None], np.ones(1), prob.earth, prob.H, prob.sigma, None) \
        if prob.encoder is None else None
    for i in range(0, G, chunk):
        c = np.radians(cand[i:i + chunk])
        att = np.concatenate([np.broadcast_to(st, (len(c), 1, 3)), c[:, None, :]], axis=1)
        slews = prob.slew.schedule_times(att, st)
        free = prob.budget - slews.sum(axis=1) - 2 * prob.min_dwell
        dw = prob.min_dwell + 0.5 * np.clip(free, 0.0, None)
        Nk = dw * prob.rate_hz
        Cc = attitude_to_dcm(c[:, 0], c[:, 1], c[:, 2])
        if M0 is not None:  # information is linear in the samples: reuse stop 1's
            S = Nk[:, None, None] * (M0 + unit_stop_information(Cc, prob.earth, prob.H, prob.sigma))
        else:
            CC = np.concatenate([np.broadcast_to(C0, (len(c), 1, 3, 3)), Cc[:, None]], axis=1)
            S = schedule_information_arrays(CC, np.column_stack([Nk, Nk]), prob.earth, prob.H,
                                            prob.sigma, prob.encoder)
        v = search_criterion(S, prob.ref, prob.criterion)
        vals[i:i + chunk] = np.where(free < 0, INFEASIBLE, v)
    order = np.argsort(vals, kind="stable")
    # distinct candidates (not grid neighbours of one another) for the polish
    picked: list[int] = []
    for j in order:
        if len(picked) >= top_k or vals[j] >= INFEASIBLE:
            break
        if all(np.max(np.abs(_wrap180(cand[j] - cand[p]))) > 2.5 * grid_deg for p in picked):
            picked.append(j)
    if not picked:
        raise ConfigurationError("no observable two-stop schedule fits the time budget; "
                                 "raise time_budget_s")
    evals = G
    best_x, best_v = None, np.inf
    bounds = _bounds(prob, 2, 1)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])

    def f(x):
        return float(_objective(prob, np.clip(x, lo, hi)[None], 2)[0])

    for j in picked:
        if prob.fix_first:
            x0 = np.r_[cand[j], 0.5]
        else:
            x0 = np.r_[first, cand[j], 0.5]

        simplex = np.array([x0] + [x0 + np.eye(x0.size)[i] * (0.6 * grid_deg if i < x0.size - 1
                                                              else 0.05)
                                   for i in range(x0.size)])
        res = minimize(f, x0, method="Nelder-Mead",
                       options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-10,
                                "maxiter": 1000, "maxfev": 1000})
        evals += int(res.nfev)
        xr = np.clip(res.x, lo, hi)
        v = f(xr)
        if v < best_v:
            best_v, best_x = v, xr
    return best_x, evals, {"grid_points": int(G), "grid_deg": float(grid_deg),
                           "grid_best": float(vals[order[0]]), "polished": len(picked)}


def compare_stop_counts(counts=(2, 3, 4, 6), *, time_budget_s: float, seed: int = 0,
                        search: ScheduleSearch | None = None, **kw) -> list[ScheduleResult]:
    """Optimise schedules of each stop count for the same total time (what more stops buy).

    Parameters
    ----------
    counts : sequence of int
    time_budget_s : float
        The common total time (slews + dwells), s.
    seed : int
    search : ScheduleSearch or None
        The search settings of every count (its ``init_from`` is replaced by the warm start).
    **kw
        Passed to :func:`optimize_schedule`.

    Returns
    -------
    list of ScheduleResult
        One per count, in order. Each search of 3 or more stops is warm-started with the best
        schedule found so far (padded by repeating its last stop), so a larger count is never
        reported worse than a smaller one merely because the search is harder (unless
        ``search.min_separation_deg`` forces distinct stops, when no warm start is used).
    """
    search = ScheduleSearch() if search is None else search
    out = []
    prev = None
    for k in counts:
        search_k = search
        if int(k) >= 3 and prev is not None and not search.min_separation_deg \
                and search.init_from is None:
            search_k = dataclasses.replace(search, init_from=prev)
        r = optimize_schedule(int(k), time_budget_s=time_budget_s, seed=seed, search=search_k,
                              **kw)
        out.append(r)
        if prev is None or r.value <= prev.value:
            prev = r
    return out


def comparison_table(results, baselines: dict | None = None) -> str:
    """Text table of optimised (and baseline) schedules: n, criterion, time split, worst stds."""
    rows = [f"{'schedule':<22} {'stops':>5} {'crit':>7} {'value':>9} {'total s':>8} "
            f"{'slews s':>8} {'max acc':>8} {'max gyro':>8} {'D/cos3L':>8}"]

    def row(name, r):
        n = r.normalized_stds.size // 2
        d = f"{r.pair_d:+.3f}" if r.pair_d is not None else ""
        return (f"{name:<22} {r.n_stops:>5} {r.criterion:>7} {r.value:9.4g} "
                f"{r.total_time_s:8.1f} {r.slew_times_s.sum():8.1f} "
                f"{r.normalized_stds[:n].max():8.3g} {r.normalized_stds[n:].max():8.3g} {d:>8}")

    for r in results:
        label = "optimised (grid)" if r.method.startswith("grid") else "optimised (DE)"
        rows.append(row(label, r))
    for name, r in (baselines or {}).items():
        rows.append(row(name, r))
    return "\n".join(rows)
