"""The result of a Monte Carlo campaign (:class:`CampaignResult`) and its text summary.

See :func:`rrins_mj.studies.campaign.run_campaign`, which returns it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rrins_mj.core.frames import ENU_AXES
from rrins_mj.core.tables import html_table, require_pandas
from rrins_mj.core.units import unit_label
from rrins_mj.estimation import registry
from rrins_mj.io.resources import package_version
from rrins_mj.io.scenario import Scenario

__all__ = ["CampaignResult", "format_summary"]


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Attributes
    ----------
    scenario : Scenario
    runs : int
        Runs requested (indices ``0 .. runs-1``).
    records : list of dict
        One per run, sorted by index: ``{"run", "values", "elapsed_s", "cpu_s"}`` (wall and
        CPU time of the run in its worker, s).
    values : dict of str -> ndarray, shape (runs,)
        Every numeric quantity by run (NaN where a run lacks it or it is not finite, e.g.
        the infinite bound of an unobservable direction, stored as JSON null).
    summary : dict
        :func:`summarize` of ``values``.
    out : Path or None
        Output directory.
    wall_s, ideal_s : float
        Wall time of the campaign and of its deterministic physics, s.
    resumed : int
        Runs taken over from an earlier, interrupted campaign.
    plots : list of Path
    """
    scenario: Scenario
    runs: int
    records: list
    values: dict
    summary: dict
    out: Path | None = None
    wall_s: float = 0.0
    ideal_s: float = 0.0
    resumed: int = 0
    plots: list = field(default_factory=list)

    def run_values(self, run: int) -> dict:
        """The flat dictionary :func:`evaluate_run` returned for run ``run``."""
        for r in self.records:
            if r["run"] == run:
                return r["values"]
        raise KeyError(run)

    def methods(self) -> list[str]:
        """Estimators that appear in the results (in registration order)."""
        return _methods_in(self.values)

    def table(self) -> str:
        """The summary as text: bias errors with the CRLB, then alignment RMS."""
        return format_summary(self.summary, n_runs=len(self.records), scenario=self.scenario)

    def to_dataframe(self) -> Any:
        """One row per completed run (needs ``rrins-mj[pandas]``): ``run``, ``elapsed_s``,
        ``cpu_s``, then every quantity of :attr:`values` under its own name (the unit and the
        method in it, e.g. ``joint.accel_err_ug.1``; NaN where a run lacks it).

        Returns
        -------
        pandas.DataFrame, shape (completed runs, 3 + len(values))
        """
        pd = require_pandas()
        cols: dict[str, Any] = {
            "run": [int(r["run"]) for r in self.records],
            "elapsed_s": [float(r.get("elapsed_s", float("nan"))) for r in self.records],
            "cpu_s": [float(r.get("cpu_s", float("nan"))) for r in self.records]}
        cols.update(self.values)
        df = pd.DataFrame(cols)
        df.attrs.update({"scenario": self.scenario.name, "seed": int(self.scenario.seed)})
        return df

    def _repr_html_(self) -> str:
        n = len(self.records)
        rows: list[tuple[object, ...]] = []
        for m, sensor, s, spec in _bias_rows(self.summary):
            crlb, ratio = s.get("crlb"), s.get("rms_over_crlb")
            rows.append((m, sensor, format(s["mean"], "+" + spec), format(s["std"], spec),
                         format(s["rms"], spec), "–" if crlb is None else format(crlb, spec),
                         "–" if ratio is None else f"{ratio:.3f}"))
        for m in _methods_in(self.summary):
            share = self.summary.get(f"{m}.unobservable", {}).get("mean", 0.0)
            if share:
                rows.append((m, "unobservable", f"{100 * share:.1f} % of the runs", "", "", "",
                             ""))
        spread = (f"each RMS known to ±{100 / math.sqrt(2 * n):.2g} % (1σ of an RMS of {n} "
                  "draws)") if n else "no completed runs: nothing to trust"
        return html_table(
            ("method", "sensor", "mean", "std", "RMS", "CRLB 1σ", "RMS/CRLB"), rows,
            caption=(f"Monte Carlo {self.scenario.name}: seed {self.scenario.seed}, {n} runs; "
                     f"bias errors in {unit_label('ug')} and {unit_label('dph')}; {spread}"))

    def to_dict(self) -> dict:
        return {"runs": self.runs, "completed": len(self.records), "resumed": self.resumed,
                "wall_s": self.wall_s, "ideal_s": self.ideal_s, "seed": int(self.scenario.seed),
                "scenario": self.scenario.to_dict(), "version": package_version(),
                "summary": self.summary}


def _methods_in(keys) -> list[str]:

    found = {k.split(".")[0] for k in keys
             if k.endswith(".accel_err_ug.1") or k.endswith(".unobservable")}
    order = {m: i for i, m in enumerate(registry.names())}
    return sorted(found, key=lambda m: (order.get(m, len(order)), m))


def _bias_rows(summary: dict) -> Iterator[tuple[str, str, dict, str]]:
    """(method, sensor label, its statistics, number format) of every bias-error entry."""
    for m in _methods_in(summary):
        for kind, label in (("accel_err_ug", "accel"), ("gyro_err_dph", "gyro")):
            i = 1
            while f"{m}.{kind}.{i}" in summary:
                yield m, f"{label}{i}", summary[f"{m}.{kind}.{i}"], (
                    ".4f" if kind.startswith("accel") else ".3e")
                i += 1


def format_summary(summary: dict, *, n_runs: int | None = None, scenario=None) -> str:
    """Text tables of a campaign summary (see :meth:`CampaignResult.table`)."""
    lines = []
    head = "Monte Carlo"
    if scenario is not None:
        head += f" {scenario.name}: seed {scenario.seed}"
    if n_runs is not None:
        head += f", {n_runs} runs"
    lines.append(head)
    methods = _methods_in(summary)
    unobs = {m: summary.get(f"{m}.unobservable", {}).get("mean", 0.0) for m in methods}
    lines.append(f"Bias errors (estimate - truth): accel in {unit_label('ug')}, gyro in "
                 f"{unit_label('dph')}; CRLB = 1-sigma bound")
    lines.append(f"  {'method':<8} {'sensor':<7} {'mean':>11} {'std':>11} {'RMS':>11} "
                 f"{'CRLB':>11} {'RMS/CRLB':>9}")
    rows = list(_bias_rows(summary))
    for m in methods:
        for _, sensor, s, spec in (r for r in rows if r[0] == m):
            crlb = s.get("crlb")
            ratio = s.get("rms_over_crlb")
            lines.append(
                f"  {m:<8} {sensor:<7} {s['mean']:>+11{spec}} {s['std']:>11{spec}} "
                f"{s['rms']:>11{spec}} "
                f"{(format(crlb, spec) if crlb is not None else '-'):>11} "
                f"{(format(ratio, '.3f') if ratio is not None else '-'):>9}")
        if unobs.get(m):
            lines.append(f"  {m:<8} unobservable in {100 * unobs[m]:.1f} % of the runs")
        if m == "encoder" and f"{m}.accel_err_ug.1" in summary:
            lines.append("  (encoder: CRLB with the 1 arcsec encoder error it assumes; the "
                         "simulated encoders are exact,")
            lines.append("  see crlb_encoder_exact in summary.json)")
    comps = ["none"] + methods
    stops = sorted({int(k.split(".")[2][4:]) for k in summary
                    if k.startswith("align.") and k.count(".") == 3})
    if stops:
        lines.append("Alignment error RMS, arcsec (phi_E, phi_N, phi_U), per stop and "
                     "compensation")
        lines.append(f"  {'stop':>4} {'compensation':<12} {'E':>11} {'N':>11} {'U':>11}")
        for k in stops:
            for c in comps:
                row = [summary.get(f"align.{c}.stop{k}.{a}_arcsec", {}).get("rms")
                       for a in ENU_AXES]
                if all(v is None for v in row):
                    continue
                cells = " ".join(f"{v:>11.4f}" if v is not None else f"{'-':>11}" for v in row)
                lines.append(f"  {k:>4} {c:<12} {cells}")
    return "\n".join(lines)
