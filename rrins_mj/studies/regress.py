"""Regression simulations: reference scenarios re-run under their seeds against golden results.

Each reference scenario is a TOML file in ``rrins_mj/data/regress/`` (paper groups 1-3, a
six-stop schedule, one with bias instability, misalignment and quantisation, the dodecahedron
layout, and one with the MuJoCo-stepped dwell). Its golden results ``<name>.golden.json`` hold,
per quantity, the value, the unit and the tolerance; they are written by
``rrins-mj regress --update`` (review the change table first) and stored in the repository.

A run is deterministic under the scenario's seed: the same code on the same machine gives the
same bits. The tolerances therefore only allow for rounding differences between platforms
(BLAS, CPU, compiler): a quantity is within tolerance when
``|value - golden| <= atol + rtol * |golden|`` with ``rtol = 1e-9`` and an absolute floor per
unit (:data:`DEFAULT_ATOL`) far below anything physical (1e-6 micro-g, 1e-9 deg/h, 1e-6
arcsec). A bias *error* is the difference of two nearly equal numbers, so its relative change
under rounding is large; the absolute floor covers it. A chi-square statistic (``chi2``,
``chi2_p``) is a sum of squared residuals of an iterative fit, which moves by ~1e-9 with the
platform's rounding; its floor is 1e-6, far below anything a chi-square test resolves. Flags
and sample counts must match exactly. A golden file may state a looser tolerance for one
quantity (never a tighter one); ``--update`` keeps it.

Quantities per scenario (names as in :mod:`rrins_mj.studies.metrics`, plus the physics):

``physics.stop<k>.slew_time_s`` / ``settle_time_s`` / ``samples``
    MuJoCo slew and settling time, s, and dwell samples of stop k.
``physics.stop<k>.attitude_E_arcsec`` (``N``, ``U``)
    True attitude at the stop minus the commanded one (small angles), arcsec.
``means.stop<k>.accel_mps2.<i>`` / ``means.stop<k>.gyro_dph.<i>``
    Mean outputs of sensor i over the dwell of stop k, m/s^2 and deg/h.
everything :func:`rrins_mj.studies.metrics.evaluate_run` returns
    Bias estimates and errors of every method, the CRLB, alignment errors.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError, RrinsError
from rrins_mj.core.frames import attitude_error
from rrins_mj.core.units import ARCSEC, DPH, unit_label
from rrins_mj.io.files import output_dir, write_text_atomic
from rrins_mj.io.resources import inside_installed_package, package_version, regress_dir
from rrins_mj.io.scenario import canonical_dict, load_scenario
from rrins_mj.sim.simulate import simulate
from rrins_mj.studies.metrics import evaluate_run

__all__ = ["DEFAULT_ATOL", "DEFAULT_RTOL", "REGRESS_DIR", "Check", "RegressionReport",
           "compare", "reference_names", "reference_quantities",
           "run_regression", "tolerance_for"]

_log = logging.getLogger(__name__)

#: Where the reference scenarios and their golden files live.
REGRESS_DIR = regress_dir()
GOLDEN_SUFFIX = ".golden.json"

#: Relative tolerance of every real-valued quantity.
DEFAULT_RTOL = 1e-9
#: Absolute tolerance floor per unit (see the module docstring).
DEFAULT_ATOL = {"ug": 1e-6, "dph": 1e-9, "arcsec": 1e-6, "s": 1e-9, "mps2": 1e-12,
                "chi2": 1e-6, "flag": 0.0, "count": 0.0}
_UNIT_SUFFIX = (("_ug", "ug"), ("_dph", "dph"), ("_arcsec", "arcsec"), ("_mps2", "mps2"),
                ("_s", "s"))

OK, OUT, MISSING, NEW = "ok", "out of tolerance", "missing", "new"


def unit_of(name: str) -> str:
    """The unit of a quantity from its name (``...accel_err_ug.3`` -> ``"ug"``)."""
    parts = name.split(".")
    if parts[-1] in ("unobservable", "warned"):
        return "flag"
    if parts[-1] == "samples":
        return "count"
    if parts[-1] in ("chi2", "chi2_p"):
        return "chi2"
    for part in reversed(parts):
        for suffix, unit in _UNIT_SUFFIX:
            if part.endswith(suffix):
                return unit
    return "1"


def tolerance_for(name: str) -> tuple[float, float]:
    """(rtol, atol) of a quantity by its unit."""
    unit = unit_of(name)
    if unit in ("flag", "count"):
        return 0.0, 0.0
    return DEFAULT_RTOL, DEFAULT_ATOL.get(unit, 1e-12)


# ------------------------------------------------------------------------------- quantities
def reference_quantities(scenario, *, log=None) -> dict[str, float]:
    """Simulate ``scenario`` under its seed and reduce it to named numbers.

    Parameters
    ----------
    scenario : Scenario
    log : ImuLog, optional
        An already simulated run (``rrins_mj.sim.simulate.simulate(scenario)``).

    Returns
    -------
    dict of str -> float
        See the module docstring.
    """
    if log is None:
        log = simulate(scenario)
    sm = log.stop_means()
    q: dict[str, float] = {}
    cmd = np.stack([s.dcm for s in scenario.stops])
    dev = np.atleast_2d(attitude_error(sm.dcm_true, cmd)) / ARCSEC
    for k in range(sm.n_stops):
        p = f"physics.stop{k + 1}"
        q[f"{p}.slew_time_s"] = float(log.slew_time_s[k])
        q[f"{p}.settle_time_s"] = float(log.settle_time_s[k])
        q[f"{p}.samples"] = float(sm.count[k])
        for j, axis in enumerate("ENU"):
            q[f"{p}.attitude_{axis}_arcsec"] = float(dev[k, j])
        for i in range(sm.n_sensors):
            q[f"means.stop{k + 1}.accel_mps2.{i + 1}"] = float(sm.accel[k, i])
            q[f"means.stop{k + 1}.gyro_dph.{i + 1}"] = float(sm.gyro[k, i] / DPH)
    for name, v in evaluate_run(log, scenario).items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            q[name] = float(v)
    return q


# ------------------------------------------------------------------------------- compare
@dataclass(frozen=True)
class Check:
    """One quantity of one reference scenario against its golden value."""
    scenario: str
    quantity: str
    unit: str
    golden: float | None
    value: float | None
    rtol: float
    atol: float
    status: str

    @property
    def change(self) -> float | None:
        """value - golden (in the quantity's unit)."""
        if self.golden is None or self.value is None:
            return None
        return self.value - self.golden

    @property
    def rel_change(self) -> float | None:
        c = self.change
        if c is None:
            return None
        return c / abs(self.golden) if self.golden else (0.0 if c == 0 else math.inf)

    @property
    def tolerance(self) -> float | None:
        """The allowed ``|change|``: ``atol + rtol |golden|``."""
        if self.golden is None:
            return None
        return self.atol + self.rtol * abs(self.golden)

    @property
    def ok(self) -> bool:
        return self.status in (OK, NEW)

    def to_dict(self) -> dict:
        return {"scenario": self.scenario, "quantity": self.quantity, "unit": self.unit,
                "golden": self.golden, "value": self.value, "change": self.change,
                "rel_change": _finite_or_none(self.rel_change), "rtol": self.rtol,
                "atol": self.atol, "tolerance": self.tolerance, "status": self.status}


def _finite_or_none(x):
    return None if x is None or not math.isfinite(x) else x


def compare(name: str, quantities: dict[str, float], golden: dict) -> list[Check]:
    """Check every quantity against a golden file's ``quantities`` table.

    Parameters
    ----------
    name : str
        Scenario name (for the report).
    quantities : dict of str -> float
        Fresh values (:func:`reference_quantities`).
    golden : dict
        The golden file's content (its ``"quantities"``: name -> {value, unit, rtol, atol}).

    Returns
    -------
    list of Check
        Sorted by quantity; golden quantities that are not produced any more are
        ``"missing"`` (a failure), new ones ``"new"`` (reported, not a failure).
    """
    table = golden.get("quantities", {})
    checks = []
    for q in sorted(set(table) | set(quantities)):
        g = table.get(q)
        v = quantities.get(q)
        unit = g.get("unit", unit_of(q)) if g else unit_of(q)
        rtol, atol = tolerance_for(q)
        if g is not None:
            # a golden file may loosen a tolerance, never tighten the default
            rtol = max(float(g.get("rtol", rtol)), rtol)
            atol = max(float(g.get("atol", atol)), atol)
        if g is None:
            checks.append(Check(name, q, unit, None, v, rtol, atol, NEW))
            continue
        gv = g.get("value")
        gv = None if gv is None else float(gv)
        if v is None:
            checks.append(Check(name, q, unit, gv, None, rtol, atol, MISSING))
            continue
        if gv is None or not math.isfinite(v):
            ok = gv is None and not math.isfinite(v)
        else:
            ok = abs(v - gv) <= atol + rtol * abs(gv)
        checks.append(Check(name, q, unit, gv, v, rtol, atol, OK if ok else OUT))
    return checks


# ------------------------------------------------------------------------------- report
@dataclass(frozen=True)
class ScenarioOutcome:
    """How one reference scenario went."""
    name: str
    status: str  # "ok", "failed", "no golden", "scenario changed", "error", "updated"
    message: str = ""
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class RegressionReport:
    """Outcome of :func:`run_regression`.

    Attributes
    ----------
    checks : tuple of Check
        Every quantity of every scenario.
    outcomes : tuple of ScenarioOutcome
        One per scenario.
    updated : tuple of Path
        Golden files written (``update=True``).
    directory : Path
    """
    checks: tuple
    outcomes: tuple
    updated: tuple = ()
    directory: Path = REGRESS_DIR
    update: bool = False

    @property
    def ok(self) -> bool:
        """True when every scenario ran and every quantity is within tolerance (after an
        update: when every scenario ran)."""
        if self.update:
            return all(o.status != "error" for o in self.outcomes)
        return all(o.status == "ok" for o in self.outcomes) and all(c.ok for c in self.checks)

    @property
    def exit_status(self) -> int:
        return 0 if self.ok else 1

    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def to_dict(self) -> dict:
        return {"ok": self.ok, "version": package_version(), "directory": str(self.directory),
                "update": self.update,
                "scenarios": [o.__dict__ for o in self.outcomes],
                "updated": [str(p) for p in self.updated],
                "checks": [c.to_dict() for c in self.checks]}

    def table(self, *, verbose: bool = False, worst: int = 3) -> str:
        """Text report: one line per scenario, then per quantity (every one with ``verbose``;
        otherwise the failing ones and the ``worst`` closest to their tolerance)."""
        lines = [f"Regression against the golden results in {self.directory}",
                 "  within tolerance: |value - golden| <= atol + rtol |golden|"]
        lines.append(f"  {'scenario':<26} {'status':<17} {'quant.':>6} {'out':>4} {'miss':>4} "
                     f"{'new':>4} {'max |chg|/tol':>13} {'time s':>7}")
        by: dict[str, list[Check]] = {}
        for c in self.checks:
            by.setdefault(c.scenario, []).append(c)
        for o in self.outcomes:
            cs = by.get(o.name, [])
            ratios = [abs(c.change) / c.tolerance if c.tolerance else
                      (0.0 if c.change == 0 else math.inf)
                      for c in cs if c.change is not None]
            mx = max(ratios) if ratios else 0.0
            lines.append(
                f"  {o.name:<26} {o.status:<17} {len(cs):>6} "
                f"{sum(c.status == OUT for c in cs):>4} {sum(c.status == MISSING for c in cs):>4} "
                f"{sum(c.status == NEW for c in cs):>4} {mx:>13.3g} {o.elapsed_s:>7.2f}")
            if o.message:
                lines.append(textwrap.fill(o.message, 98, initial_indent="      ",
                                           subsequent_indent="        ",
                                           break_on_hyphens=False))
        rows = []
        for o in self.outcomes:
            cs = by.get(o.name, [])
            if verbose:
                rows += cs
                continue
            bad = [c for c in cs if not c.ok]
            rest = sorted((c for c in cs if c.ok and c.change and c.tolerance),
                          key=lambda c: -abs(c.change or 0.0) / (c.tolerance or 1.0))[:worst]
            rows += bad + rest
        if rows:
            lines.append("Per quantity" + (": every one" if verbose else
                                           f": the failures and the {worst} changed quantities "
                                           "closest to tolerance per scenario"))
            lines.append("  (" + ("" if verbose else "--verbose: every quantity; ")
                         + "OUT: outside the tolerance; the relative changes are in --json)")
            lines.append(f"  {'quantity':<33} {'unit':<6} {'golden':>14} {'value':>14} "
                         f"{'change':>9} {'tol':>7}  status")

            def f(x, spec):
                return f"{x:{spec}}" if x is not None else f"{'-':>{spec.split('.')[0]}}"

            scenario = None
            for c in rows:
                if c.scenario != scenario:
                    scenario = c.scenario
                    lines.append(f" {scenario}")
                lines.append(
                    f"  {c.quantity:<33} {_unit_text(c.unit):<6} {f(c.golden, '14.8g')} "
                    f"{f(c.value, '14.8g')} {f(c.change, '9.2e')} {f(c.tolerance, '7.1e')}  "
                    f"{'OUT' if c.status == OUT else c.status}")
        if self.updated:
            lines.append(textwrap.fill("Updated: " + ", ".join(p.name for p in self.updated),
                                       98, subsequent_indent="  "))
        n_bad = sum(o.status not in ("ok", "updated") for o in self.outcomes)
        lines.append("RESULT: " + ("ok" if self.ok else
                                   f"FAILED ({len(self.failures())} quantities out of "
                                   f"tolerance or missing, {n_bad} scenarios not ok)"))
        return "\n".join(lines)


def _unit_text(unit: str) -> str:
    """A quantity's unit as tables print it (µg, °/h, ...; "-" for a pure number)."""
    return "-" if unit in ("1", "", "chi2") else unit_label(unit)


# ------------------------------------------------------------------------------- run
def reference_names(directory=None) -> list[str]:
    """Names of the reference scenarios (``<name>.toml``) in ``directory``."""
    d = Path(directory) if directory is not None else REGRESS_DIR
    return sorted(p.stem for p in d.glob("*.toml"))


def _golden_path(directory: Path, name: str) -> Path:
    return directory / f"{name}{GOLDEN_SUFFIX}"


_canonical = canonical_dict


def _write_golden(path: Path, name: str, scenario, quantities: dict, old: dict | None,
                  note: str | None):
    old_q = (old or {}).get("quantities", {})
    table = {}
    for q in sorted(quantities):
        rtol, atol = tolerance_for(q)
        prev = old_q.get(q, {})
        rtol = float(prev.get("rtol", rtol))  # a reviewer's looser tolerance survives
        atol = float(prev.get("atol", atol))
        v = quantities[q]
        table[q] = {"value": v if math.isfinite(v) else None,  # JSON has no inf: null
                    "unit": unit_of(q), "rtol": rtol, "atol": atol}
    doc = {
        "name": name, "scenario_file": f"{name}.toml", "package": "rrins-mj",
        "package_version": package_version(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "python": sys.version.split()[0], "numpy": np.__version__,
        "note": note or ("Written by `rrins-mj regress --update`. Deterministic under the "
                         "scenario's seed; tolerances allow rounding differences between "
                         "platforms only. Regenerate after a reviewed change of the physics, "
                         "the error model or the estimators."),
        "tolerance_rule": "within when |value - golden| <= atol + rtol * |golden|",
        "scenario": scenario.to_dict(),
        "quantities": table,
    }
    write_text_atomic(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def run_regression(names=None, *, update: bool = False, directory=None, note: str | None = None,
                   progress: bool = False, update_dir=None) -> RegressionReport:
    """Re-run reference scenarios and compare every quantity with its golden value.

    Parameters
    ----------
    names : sequence of str, optional
        Scenario names (file stems); default every ``*.toml`` in ``directory``.
    update : bool
        Write new golden files (after comparing with the old ones, so the report still shows
        what changed). Tolerances edited into the old files are kept.
    directory : path, optional
        Where the TOMLs and goldens are (default :data:`REGRESS_DIR`).
    note : str, optional
        Note stored in updated golden files.
    progress : bool
        Log each scenario's name as it runs (``logging``, INFO, logger of this module).
    update_dir : path, optional
        Where ``update`` writes the new goldens, each with a copy of its scenario TOML (so
        the folder serves as ``directory`` later); default ``directory``. Given, it implies
        ``update``.

    Returns
    -------
    RegressionReport
        ``.ok`` / ``.exit_status`` / ``.table()``.

    Raises
    ------
    ConfigurationError
        Unknown names, no scenarios, or an update that would rewrite the files of an
        installed package (``site-packages``, or the package's own data outside a source
        checkout), before any simulation.
    """
    directory = Path(directory) if directory is not None else REGRESS_DIR
    update = update or update_dir is not None
    target = Path(update_dir) if update_dir is not None else directory
    if update and inside_installed_package(target):
        raise ConfigurationError(
            f"regress --update would rewrite the installed package's goldens in {target}; "
            "write them elsewhere with --update-dir DIR (or update in a source checkout)")
    if update_dir is not None:
        output_dir(target, option="--update-dir")
    available = reference_names(directory)
    if names:
        unknown = [n for n in names if n not in available]
        if unknown:
            raise ConfigurationError(
                f"unknown reference scenario(s) {unknown}; available in {directory}: "
                f"{', '.join(available) or '(none)'}")
        names = list(dict.fromkeys(names))
    else:
        names = available
    if not names:
        raise ConfigurationError(f"no reference scenarios (*.toml) in {directory}")
    checks, outcomes, updated = [], [], []
    for name in names:
        if progress:
            _log.info("regress: %s ...", name)
        t0 = time.perf_counter()
        gpath = _golden_path(directory, name)
        old = None
        if gpath.exists():
            try:
                old = json.loads(gpath.read_text())
            except ValueError as exc:
                if not update:
                    outcomes.append(ScenarioOutcome(name, "error", f"cannot read {gpath}: {exc}"))
                    continue
        try:
            scenario = load_scenario(directory / f"{name}.toml")
            quantities = reference_quantities(scenario)
        except RrinsError as exc:
            outcomes.append(ScenarioOutcome(name, "error", f"{type(exc).__name__}: {exc}",
                                            time.perf_counter() - t0))
            continue
        elapsed = time.perf_counter() - t0
        if old is not None:
            checks += compare(name, quantities, old)
        if update:
            out = _golden_path(target, name)
            if target != directory:
                write_text_atomic(target / f"{name}.toml",
                                  (directory / f"{name}.toml").read_text(encoding="utf-8"))
            _write_golden(out, name, scenario, quantities, old, note)
            updated.append(out)
            outcomes.append(ScenarioOutcome(name, "updated", "", elapsed))
            continue
        if old is None:
            outcomes.append(ScenarioOutcome(
                name, "no golden", f"{gpath.name} missing: review the scenario, then run "
                f"`rrins-mj regress --update {name}`", elapsed))
            checks += compare(name, quantities, {})
            continue
        diff = _canonical(old.get("scenario")) != _canonical(scenario.to_dict())
        cs = [c for c in checks if c.scenario == name]
        if diff:
            outcomes.append(ScenarioOutcome(
                name, "scenario changed", f"{name}.toml differs from the scenario its golden "
                f"was made with: review, then `rrins-mj regress --update {name}`", elapsed))
        else:
            outcomes.append(ScenarioOutcome(name, "ok" if all(c.ok for c in cs) else "failed",
                                            "", elapsed))
    return RegressionReport(checks=tuple(checks), outcomes=tuple(outcomes),
                            updated=tuple(updated), directory=directory, update=update)
