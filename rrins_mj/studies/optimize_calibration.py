"""Calibration-schedule optimisation: which turns, in which order, with how long a hold.

For a time budget, the noise and encoder figures of a scenario and a sensor layout, the search
picks a sequence of turns (90 or 180 degrees about a body axis or the gimbal's outer axis,
each in the time the slew-time model gives, or slowed to a listed rate) with the holds
between them, minimising the criterion of :mod:`rrins_mj.studies.calib_design` (every
parameter group's Cramér-Rao bound over its typical size, combined).

Search (:func:`optimize_calibration`): for each number of turns J in
:attr:`CalibSearch.turns` (the counts the budget can hold, in increasing order until one does
no better than the count before), an evolutionary search over the
step codes, seeded by a NumPy generator: a population of random sequences (with the built-in
tables' sequences among them when J matches, so the search starts no worse than they do at
the gimbal's own slew times), each generation one child per member by one or two point
changes and a swap, and the best of parents and children survive. The holds share the time
equally; the best sequence's shares are then refined by multiplicative random steps. Same
seed, same schedule.

:func:`compare_tables` puts the 19- and 12-position tables (as written: their holds and 9 s
rotations, no settling) beside the optimised schedule for the same total time, and beside the
one optimised with the table's group bounds as caps (no group worse than the table's).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.progress import progress_bar
from rrins_mj.core.units import ARCSEC, DPH, G0, PPM, UG
from rrins_mj.estimation.calib.observability import TYPICAL
from rrins_mj.motion.calib_schedule import CALIB_SCHEDULES, CalibSchedule, TurnCalibSchedule
from rrins_mj.studies.calib_design import (
    CalibDesign,
    DesignEval,
    criterion_value,
    evaluate_table,
    evaluate_turns,
    group_bounds,
    turn_label,
    turn_schedule,
)

__all__ = ["CalibSearch", "CalibScheduleResult", "GROUP_UNITS", "compare_tables", "edge_groups",
           "minimum_budget", "optimize_calibration", "table_caps", "table_codes"]

#: Edge unit (SI value, label) of each judged group.
GROUP_UNITS = {"accel scale": (PPM, "ppm"), "accel misalignment": (ARCSEC, "arcsec"),
               "accel bias": (UG, "µg"), "accel quadratic": (UG / G0**2, "µg/g²"),
               "gyro scale": (PPM, "ppm"), "gyro misalignment": (ARCSEC, "arcsec"),
               "gyro bias": (DPH, "°/h")}
#: Turn counts tried by default (those the budget can hold).
DEFAULT_TURNS = (4, 6, 8, 11, 14, 18, 22, 26, 30, 36, 44)


@dataclass(frozen=True)
class CalibSearch:
    """How :func:`optimize_calibration` searches.

    Attributes
    ----------
    turns : tuple of int
        Numbers of turns tried (each >= 1), in increasing order; those the budget cannot hold
        are skipped, and the search stops at the first count that does no better than the
        one before.
    population : int
        Sequences kept per generation.
    generations : int
        Generations per turn count.
    hold_rounds : int
        Rounds of the hold-share refinement (0: equal holds).
    seed_tables : bool
        Put the built-in tables' sequences into the first population when J matches.
    progress : bool
        Draw a progress bar (on a terminal only).
    """

    turns: tuple[int, ...] = DEFAULT_TURNS
    population: int = 48
    generations: int = 40
    hold_rounds: int = 20
    seed_tables: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        if not self.turns or any(int(j) != j or j < 1 for j in self.turns):
            raise ConfigurationError(f"CalibSearch.turns={self.turns!r} must be counts >= 1")
        if self.population < 2 or self.generations < 0 or self.hold_rounds < 0:
            raise ConfigurationError("CalibSearch: population >= 2, generations and "
                                     "hold_rounds >= 0")


@dataclass(frozen=True, eq=False)
class CalibScheduleResult:
    """An optimised calibration schedule and its bound.

    Attributes
    ----------
    design : CalibDesign
    budget_s : float
        The time budget, s.
    codes : ndarray of int, shape (J,)
        The step codes (:func:`~rrins_mj.studies.calib_design.turn_label`).
    weights : ndarray, shape (J + 1,)
        The holds' shares.
    evaluation : DesignEval
        The schedule evaluated with the exact inverse (one candidate).
    evaluations : int
        Candidates evaluated by the search.
    wall_s : float
        Search wall time, s.
    """

    design: CalibDesign
    budget_s: float
    codes: np.ndarray
    weights: np.ndarray
    evaluation: DesignEval
    evaluations: int
    wall_s: float

    @property
    def value(self) -> float:
        """The criterion (without the caps' penalty)."""
        return float(criterion_value(self.evaluation.std, self.design.params,
                                     self.design.criterion)[0])

    @property
    def within_caps(self) -> bool:
        """No group's bound above its cap (``design.caps``; True without caps)."""
        groups = group_bounds(self.evaluation.std, self.design.params)
        return all(float(groups[g][0]) * TYPICAL[g] <= cap * (1 + 1e-12)
                   for g, cap in self.design.caps)

    def groups(self) -> dict[str, float]:
        """Each group's RMS bound in its edge unit (:data:`GROUP_UNITS`)."""
        return edge_groups(self.evaluation, self.design)

    def steps(self) -> list[dict]:
        """One entry per turn: axis, angle (deg), mean rate (deg/s), turn and settling time
        (s), and the hold after it (s); the first hold is ``first_hold_s``."""
        ev = self.evaluation
        out = []
        for j, code in enumerate(self.codes):
            axis, angle, _ = turn_label(int(code), self.design)
            T = float(ev.slew_s[0, j])
            out.append({"axis": axis, "angle_deg": angle, "rate_dps": abs(angle) / T,
                        "turn_s": T, "settle_s": float(ev.cost_s[0, j]) - T,
                        "hold_s": float(ev.holds[0, j + 1])})
        return out

    def schedule(self, name: str = "optimised") -> TurnCalibSchedule:
        """The schedule as a table :func:`rrins_mj.sim.calibration.schedule_data` and the
        MuJoCo gimbal run (its positions as stops: search with ``design.pitch_limit_deg``
        at the gimbal's 85 deg for every position to be reachable)."""
        return turn_schedule(self.design, self.codes, self.evaluation.holds[0], name)

    @property
    def first_hold_s(self) -> float:
        """The hold at the start position, s."""
        return float(self.evaluation.holds[0, 0])

    def to_dict(self) -> dict:
        """JSON-ready: budget, criterion, steps, groups in edge units, search figures."""
        return {"budget_s": self.budget_s, "total_s": float(self.evaluation.total_s[0]),
                "criterion": self.design.criterion, "value": self.value,
                "within_caps": self.within_caps,
                "first_hold_s": self.first_hold_s, "steps": self.steps(),
                "groups": self.groups(),
                "units": {k: u for k, (_, u) in GROUP_UNITS.items()},
                "evaluations": self.evaluations, "wall_s": self.wall_s}


def edge_groups(ev: DesignEval, design: CalibDesign, i: int = 0) -> dict[str, float]:
    """Candidate i's RMS bound of each judged group in its edge unit (:data:`GROUP_UNITS`:
    ppm, arcsec, µg, °/h, µg/g²)."""
    g = group_bounds(ev.std[i], design.params)
    return {k: float(v * TYPICAL[k] / GROUP_UNITS[k][0]) for k, v in g.items()}


def table_codes(schedule: CalibSchedule, design: CalibDesign) -> np.ndarray | None:
    """The step codes of a table's turns at the gimbal's own time, (J,), or None when a turn
    is not one of :data:`~rrins_mj.studies.calib_design.TURNS`."""
    nr = 1 + len(design.rates_dps)
    out = []
    for s in schedule.steps:
        key = (s.axis, float(s.angle_deg))
        if key not in design.turns:
            return None
        out.append(design.turns.index(key) * nr)
    return np.array(out, dtype=int)


def _check_budget(budget_s: float) -> float:
    if isinstance(budget_s, bool) or not isinstance(budget_s, (int, float, np.floating)) \
            or not np.isfinite(budget_s) or budget_s <= 0:
        raise ConfigurationError(f"budget={budget_s!r}: give a finite total time > 0 s")
    return float(budget_s)


def _fewest_turns(design: CalibDesign) -> int:
    """Fewest turns whose stops give the accelerometers enough readings (K n >= n (4 + q) +
    2: scale, two angles, bias, the quadratic term if estimated, and the base's tilt)."""
    n, q = design.sensors.n, int(design.quadratic)
    return max(1, -(-(n * (4 + q) + 2) // n) - 1)


def minimum_budget(design: CalibDesign, samples: int = 20000) -> tuple[float, np.ndarray]:
    """The shortest total time of a schedule that determines every parameter, s, and its
    step codes (holds at ``min_hold_s``, turns at the gimbal's own time).

    The accelerometers need ``K n >= n (4 + quadratic) + 2`` stop readings (scale, two
    angles, bias per sensor and the base's tilt), so no schedule of fewer turns qualifies;
    the first count that can is searched exhaustively, the next two (if needed) on
    ``samples`` sequences drawn from a fixed seed. Returns inf and no codes if none qualifies.
    """
    nr = 1 + len(design.rates_dps)
    J0 = _fewest_turns(design)
    rng = np.random.default_rng(0)
    nt = len(design.turns)
    for J in (J0, J0 + 1, J0 + 2):
        if nt ** J <= samples:
            grids = np.meshgrid(*[np.arange(nt)] * J, indexing="ij")
            turns = np.stack([g.ravel() for g in grids], axis=-1)
        else:
            turns = rng.integers(0, nt, (samples, J))
        codes = turns * nr
        ev = evaluate_turns(design, codes, 1e7)
        t = np.where(np.isfinite(ev.value), ev.cost_s.sum(-1) + (J + 1) * design.min_hold_s,
                     np.inf)
        i = int(np.argmin(t))
        if np.isfinite(t[i]):
            return float(t[i]), codes[i]
    return np.inf, np.zeros(0, dtype=int)


def _mutate(codes: np.ndarray, rng: np.random.Generator, n_codes: int) -> np.ndarray:
    P, J = codes.shape
    out = codes.copy()
    rows = np.arange(P)
    out[rows, rng.integers(0, J, P)] = rng.integers(0, n_codes, P)
    two = np.asarray(rng.random(P) < 0.5)
    m = int(two.sum())
    out[rows[two], rng.integers(0, J, m)] = rng.integers(0, n_codes, m)
    sw = np.asarray(rng.random(P) < 0.3)
    m = int(sw.sum())
    i, k = rng.integers(0, J, m), rng.integers(0, J, m)
    r = rows[sw]
    out[r, i], out[r, k] = out[r, k], out[r, i]
    return out


def _survivors(codes: np.ndarray, values: np.ndarray, P: int) -> tuple[np.ndarray, np.ndarray]:
    """The best P distinct sequences (ties broken by the order given: deterministic)."""
    _, first = np.unique(codes, axis=0, return_index=True)
    keep = np.sort(first)
    order = keep[np.argsort(values[keep], kind="stable")][:P]
    return codes[order], values[order]


def _search_turns(design: CalibDesign, J: int, budget: float, search: CalibSearch,
                  rng: np.random.Generator, seeds: list[np.ndarray], bar) -> tuple:
    P = search.population
    pop = rng.integers(0, design.n_codes, (P, J))
    for i, s in enumerate(seeds[:P]):
        pop[i] = s
    vals = evaluate_turns(design, pop, budget).value
    evals = P
    for _ in range(search.generations):
        kids = _mutate(pop, rng, design.n_codes)
        kv = evaluate_turns(design, kids, budget).value
        evals += P
        pop, vals = _survivors(np.concatenate([pop, kids]), np.concatenate([vals, kv]), P)
        bar.update(1)
    return pop[0], float(vals[0]), evals


def _refine_holds(design: CalibDesign, codes: np.ndarray, budget: float, rounds: int,
                  rng: np.random.Generator, batch: int = 32) -> tuple[np.ndarray, float, int]:
    """Multiplicative random steps on the holds' shares, the step shrinking when none helps."""
    K = codes.size + 1
    w = np.ones(K)
    best = float(evaluate_turns(design, codes[None], budget, w[None]).value[0])
    step, evals = 0.4, 1
    for _ in range(rounds):
        cand = w * np.exp(step * rng.standard_normal((batch, K)))
        v = evaluate_turns(design, np.broadcast_to(codes, (batch, codes.size)), budget,
                           cand).value
        evals += batch
        i = int(np.argmin(v))
        if v[i] < best:
            best, w = float(v[i]), cand[i] / cand[i].mean()
        else:
            step *= 0.6
    return w, best, evals


def optimize_calibration(budget_s: float, design: CalibDesign | None = None, *,
                         rng: np.random.Generator, search: CalibSearch | None = None
                         ) -> CalibScheduleResult:
    """The calibration schedule with the smallest criterion for a time budget.

    Parameters
    ----------
    budget_s : float
        Total time: turns, settling and holds, s (finite, > 0).
    design : CalibDesign, optional
        Layout, Earth, noise, encoders, slew-time model and criterion (default
        :class:`CalibDesign`).
    rng : numpy.random.Generator
        The source of every random choice (same seed, same schedule).
    search : CalibSearch, optional

    Returns
    -------
    CalibScheduleResult

    Raises
    ------
    ConfigurationError
        A budget that is not a finite time > 0, or too short for any schedule that determines
        every parameter (the message gives the shortest that does).
    """
    budget = _check_budget(budget_s)
    design = CalibDesign() if design is None else design
    search = CalibSearch() if search is None else search
    t0 = time.perf_counter()
    cheapest = float(evaluate_turns(design, np.arange(0, design.n_codes, 1 + len(
        design.rates_dps))[:, None], 1e7).cost_s.min())
    turns = [int(J) for J in sorted(search.turns) if J >= _fewest_turns(design)
             and J * cheapest + (J + 1) * design.min_hold_s <= budget]
    seeds: dict[int, list[np.ndarray]] = {}
    if search.seed_tables:
        for table in CALIB_SCHEDULES.values():
            c = table_codes(table, design)
            if c is not None:
                seeds.setdefault(c.size, []).append(c)
    best: tuple | None = None
    evals = 0
    with progress_bar(desc="calibration schedule", unit="gen", enabled=search.progress,
                      total=len(turns) * search.generations) as bar:
        for J in turns:
            codes, value, n = _search_turns(design, J, budget, search, rng, seeds.get(J, []),
                                            bar)
            evals += n
            if np.isfinite(value) and (best is None or value < best[1]):
                best = (codes, value)
            elif best is not None:
                break                   # a count no better than a smaller one: more do not pay
    if best is None:
        need, _ = minimum_budget(design)
        what = (f"at least {need:.1f} s (the shortest schedule that determines every "
                "parameter)") if np.isfinite(need) else "a longer one"
        raise ConfigurationError(f"budget={budget:g} s is too short for a calibration schedule "
                                 f"that determines every parameter: give {what}")
    codes = best[0]
    w, _, n = _refine_holds(design, codes, budget, search.hold_rounds, rng)
    ev = evaluate_turns(design, codes[None], budget, w[None], exact=True)
    return CalibScheduleResult(design, budget, codes, w, ev, evals + n,
                               time.perf_counter() - t0)


def table_caps(ev: DesignEval, design: CalibDesign) -> tuple[tuple[str, float], ...]:
    """Each judged group's RMS bound of candidate 0, SI: caps (``CalibDesign.caps``) that
    keep every group at least as good as that schedule's."""
    return tuple((g, float(v[0] * TYPICAL[g]))
                 for g, v in group_bounds(ev.std, design.params).items())


def compare_tables(design: CalibDesign | None = None, *, seed: int = 0,
                   search: CalibSearch | None = None,
                   tables: tuple[str, ...] = ("19-position", "12-position"),
                   known: CalibScheduleResult | None = None, capped: bool = True
                   ) -> list[tuple[str, float, DesignEval | CalibScheduleResult]]:
    """Each table as written and the schedule optimised for its duration.

    ``known``, a result of the same design optimised with the same seed and search for one
    of the tables' durations, is used instead of searching again. With ``capped``, also the
    schedule optimised with the table's group bounds as caps (:func:`table_caps`): no group
    worse than the table's.

    Returns
    -------
    list of (label, total time s, DesignEval or CalibScheduleResult)
        Per table: the table's row, the optimised one (seeded ``seed``), then the capped one
        ("optimised, capped").
    """
    design = CalibDesign() if design is None else design
    rows: list[tuple[str, float, DesignEval | CalibScheduleResult]] = []
    for name in tables:
        table = CALIB_SCHEDULES[name]
        S = table.duration_s()
        ev = evaluate_table(design, table)
        rows.append((name, S, ev))
        if known is not None and known.budget_s == S:
            opt = known
        else:
            opt = optimize_calibration(S, design, rng=np.random.default_rng(seed),
                                       search=search)
        rows.append(("optimised", S, opt))
        if capped:
            dc = dataclasses.replace(design, caps=table_caps(ev, design))
            rows.append(("optimised, capped", S, optimize_calibration(
                S, dc, rng=np.random.default_rng(seed), search=search)))
    return rows
