"""How far the bias estimators' trust verdicts can be believed, measured by Monte Carlo.

A verdict can be wrong in two ways. A **false alarm** calls an estimate untrusted although
the data fit the estimator's model (still base, constant biases, white noise, no fault) and
the estimate is right (every error within ``bad_sigma`` of its stated 1-sigma): among those
runs the share called untrusted should be about the size of the consistency test.
A **missed alarm** calls an estimate trusted although it is wrong by more than
``bad_sigma`` of its own stated 1-sigma on some bias: that share should be zero on every
schedule, whether the model holds or not (a swaying base, a fault, a scale-factor error the
model lacks).

Each case is an ordinary Monte Carlo campaign through the normal pipeline
(:func:`rrins_mj.studies.campaign.run_campaign`: the simulator, the sensor error model, the
stop means and every registered estimator with its verdict, as ``rrins-mj montecarlo`` runs
it), so what is measured is what a user gets.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.estimation import registry
from rrins_mj.io.resources import examples_dir
from rrins_mj.io.scenario import Scenario, load_scenario
from rrins_mj.studies.campaign import run_campaign
from rrins_mj.studies.optimize import optimize_schedule

__all__ = ["VerdictCase", "VerdictCell", "default_cases", "format_table",
           "optimised_three_stop", "verdict_calibration"]

log = logging.getLogger(__name__)

#: An estimate off by more than this many of its own 1-sigma on some bias is "wrong".
BAD_SIGMA = 5.0


@dataclass(frozen=True)
class VerdictCase:
    """One schedule of the calibration table.

    Attributes
    ----------
    label : str
        Its name in the table.
    scenario : Scenario
        What each run simulates (its seed is the campaign seed).
    model_holds : bool
        The data fit the estimators' model (still base, constant biases, white noise, no
        fault): only then is an untrusted verdict a false alarm.
    """

    label: str
    scenario: Scenario
    model_holds: bool


@dataclass(frozen=True)
class VerdictCell:
    """The verdicts of one method on one case.

    Attributes
    ----------
    case, method : str
    model_holds : bool
    runs : int
        Runs in which the method returned an estimate (an unobservable schedule or a method
        that does not apply returns none).
    untrusted : int
        Of those, the runs called untrusted.
    right_untrusted : int
        Runs called untrusted although every error is within ``bad_sigma`` of its stated
        1-sigma (false alarms, where the model holds).
    wrong : int
        Runs whose largest ``|error|`` / stated 1-sigma over the biases exceeds ``bad_sigma``.
    wrong_trusted : int
        Of the wrong runs, those called trusted (missed alarms).
    worst_z : float
        The largest ``|error|`` / stated 1-sigma over runs and biases (NaN without runs).
    """

    case: str
    method: str
    model_holds: bool
    runs: int
    untrusted: int
    right_untrusted: int
    wrong: int
    wrong_trusted: int
    worst_z: float

    @property
    def false_alarm_rate(self) -> float | None:
        """Share of the right runs called untrusted where the model holds (None elsewhere)."""
        right = self.runs - self.wrong
        if not self.model_holds or right == 0:
            return None
        return self.right_untrusted / right

    @property
    def missed_alarm_rate(self) -> float | None:
        """Share of the wrong runs called trusted (None without wrong runs)."""
        return self.wrong_trusted / self.wrong if self.wrong else None


def optimised_three_stop(base: Scenario, *, time_budget_s: float = 130.0,
                         seed: int = 0) -> Scenario:
    """The three-stop schedule with the smallest D-criterion bound for ``time_budget_s``.

    Parameters
    ----------
    base : Scenario
        Supplies the Earth, the errors and the rate.
    time_budget_s : float
        Slews plus dwells, s.
    seed : int
        The optimiser's seed.

    Returns
    -------
    Scenario
    """
    res = optimize_schedule(3, earth=base.earth, time_budget_s=time_budget_s, seed=seed)
    return res.to_scenario(base)


def default_cases(*, seed: int = 0) -> list[VerdictCase]:
    """The table's schedules: the paper's three groups, six stops, the optimised three stops
    (model holds); a moored ship, a swaying base, a gyro step fault and the sensor-error
    example (scale factors, misalignments, correlated biases the model lacks).

    Parameters
    ----------
    seed : int
        The optimiser's seed.

    Returns
    -------
    list of VerdictCase
    """
    def ex(name: str) -> Scenario:
        return load_scenario(examples_dir() / name)

    cases = [VerdictCase(f"paper group {g}", ex(f"paper-group-{g}.toml"), True)
             for g in (1, 2, 3)]
    cases.append(VerdictCase("six-stop", ex("six-stop.toml"), True))
    cases.append(VerdictCase("optimised 3-stop", optimised_three_stop(
        ex("paper-group-3.toml"), seed=seed), True))
    cases.append(VerdictCase("moored ship", ex("moored-ship.toml"), False))
    cases.append(VerdictCase("sway", ex("sway.toml"), False))
    cases.append(VerdictCase("gyro step fault", ex("fault-gyro-step.toml"), False))
    cases.append(VerdictCase("scale factors etc.", ex("sensor-errors.toml"), False))
    return cases


def _cell(case: VerdictCase, method: str, values: dict[str, np.ndarray], n: int,
          bad_sigma: float) -> VerdictCell:
    trusted = np.asarray(values.get(f"{method}.trusted", np.array([])), float)
    z = []
    for kind, unit in (("accel", "ug"), ("gyro", "dph")):
        for i in range(1, n + 1):
            err = values.get(f"{method}.{kind}_err_{unit}.{i}")
            std = values.get(f"{method}.{kind}_std_{unit}.{i}")
            if err is None or std is None:
                continue
            with np.errstate(divide="ignore", invalid="ignore"):
                z.append(np.abs(np.asarray(err, float)) / np.asarray(std, float))
    has = np.isfinite(trusted)
    if not z or not has.any():
        return VerdictCell(case.label, method, case.model_holds, 0, 0, 0, 0, 0, math.nan)
    zmax = np.max(np.vstack(z), axis=0)
    zmax = np.where(np.isfinite(zmax), zmax, np.inf)[has]
    ok = trusted[has] > 0.5
    wrong = zmax > bad_sigma
    return VerdictCell(case.label, method, case.model_holds, int(has.sum()), int((~ok).sum()),
                       int((~ok & ~wrong).sum()), int(wrong.sum()), int((wrong & ok).sum()),
                       float(zmax.max()))


def verdict_calibration(cases: Sequence[VerdictCase], runs: int, *,
                        methods: Sequence[str] | None = None, jobs: int | None = None,
                        bad_sigma: float = BAD_SIGMA, progress: bool = False,
                        on_case: Callable[[str], None] | None = None) -> list[VerdictCell]:
    """Run ``runs`` seeded campaign runs of every case; tally each method's verdicts.

    Parameters
    ----------
    cases : sequence of VerdictCase
    runs : int
        Campaign runs per case (run i's draws come from the case's seed, as in
        ``rrins-mj montecarlo``).
    methods : sequence of str, optional
        Bias estimators (default every registered one).
    jobs : int, optional
        Worker processes (default all CPUs).
    bad_sigma : float
        An error above this many stated 1-sigma makes a run wrong.
    progress : bool
        A progress bar per campaign.
    on_case : callable, optional
        Called with each case's label before its campaign (for the command line's log).

    Returns
    -------
    list of VerdictCell
        Case by case, method by method.
    """
    if not (math.isfinite(bad_sigma) and bad_sigma > 0):
        raise ConfigurationError(f"bad_sigma must be a positive number, got {bad_sigma!r}")
    methods = tuple(registry.names() if methods is None else methods)
    for m in methods:
        registry.get(m)
    cells: list[VerdictCell] = []
    for case in cases:
        if on_case is not None:
            on_case(case.label)
        log.info("verdict calibration: %s, %d runs", case.label, runs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            camp = run_campaign(case.scenario, runs, jobs=jobs, progress=progress, plots=False)
        n = case.scenario.layout.n
        cells.extend(_cell(case, m, camp.values, n, bad_sigma) for m in methods)
    return cells


def _share(k: int, n: int) -> str:
    return f"{k}/{n}" if n else "–"


def format_table(cells: Sequence[VerdictCell], *, bad_sigma: float = BAD_SIGMA) -> str:
    """The calibration table as Markdown: one row per case, per method the false alarms
    (untrusted / right runs, where the model holds; in brackets, untrusted / runs where it does
    not) and the missed alarms (trusted / wrong runs).

    Parameters
    ----------
    cells : sequence of VerdictCell
    bad_sigma : float
        The threshold the cells were counted with (for the header).

    Returns
    -------
    str
    """
    methods = list(dict.fromkeys(c.method for c in cells))
    cases = list(dict.fromkeys(c.case for c in cells))
    by = {(c.case, c.method): c for c in cells}
    head = ["schedule"] + [f"{m}: untrusted | trusted, > {bad_sigma:g} σ" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * (1 + 2 * len(methods))]
    for case in cases:
        row = [case]
        for m in methods:
            c = by.get((case, m))
            if c is None or c.runs == 0:
                row.append("no estimate")
                continue
            fa = (_share(c.right_untrusted, c.runs - c.wrong) if c.model_holds
                  else f"({c.untrusted}/{c.runs})")
            row.append(f"{fa} | {_share(c.wrong_trusted, c.wrong)}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)
