"""``rrins-mj optimize``: the stop schedule with the smallest Cramér-Rao bound for a budget.

By default the bound on the zero biases over a number of stops; with ``--calibration
systematic`` the bound on every calibration parameter over a sequence of turns and holds
(:mod:`rrins_mj.studies.optimize_calibration`), beside the built-in tables.
"""

from __future__ import annotations

import argparse
import math
from typing import Any, cast

import numpy as np

from rrins_mj.cli.common import SubParsers, json_text
from rrins_mj.cli.formatting import HelpFormatter
from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.textfmt import sig
from rrins_mj.core.units import ARCSEC, DPH, UG
from rrins_mj.estimation.calib.observability import TYPICAL
from rrins_mj.io.files import output_file, write_text_atomic
from rrins_mj.io.scenario import Scenario, load_scenario
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sim.calibration import CalibNoise
from rrins_mj.studies.calib_design import CRITERIA as CALIB_CRITERIA
from rrins_mj.studies.calib_design import CalibDesign, gimbal_design
from rrins_mj.studies.calib_mujoco import schedule_stops
from rrins_mj.studies.optimize import (
    ScheduleSearch,
    compare_stop_counts,
    comparison_table,
    optimize_schedule,
    paper_group_results,
)
from rrins_mj.studies.optimize_calibration import (
    GROUP_UNITS,
    CalibScheduleResult,
    CalibSearch,
    compare_tables,
    edge_groups,
    optimize_calibration,
)
from rrins_mj.studies.optimize_problem import CRITERIA


def register(sub: SubParsers) -> None:
    """Add the command to an argparse sub-parser set."""
    p = sub.add_parser(
        "optimize", help="optimise the stop schedule (CRLB + MuJoCo slew-time model)",
        description="Find the stop schedule whose Cramér-Rao bound on the zero biases is "
                    "smallest for a total time (slews predicted by the slew-time model fitted "
                    "on the MuJoCo gimbal, plus dwells).",
        formatter_class=HelpFormatter)
    p.add_argument("--stops", type=int, default=2, metavar="K", help="number of stops")
    p.add_argument("--budget", type=float, default=130.0, metavar="S",
                   help="total time, slews + dwells, s")
    p.add_argument("--criterion", choices=CRITERIA, default="D",
                   help="what to minimise of the normalised bias covariance: A trace, "
                        "D determinant (log volume), E largest eigenvalue, max-std the largest "
                        "normalised standard deviation")
    p.add_argument("--reference", choices=("noise", "paper"), default="noise",
                   help="normalisation of accel vs gyro stds")
    p.add_argument("--grid-deg", type=float, default=5.0, help="two-stop grid step, deg")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the search (the differential evolution, or the calibration "
                        "search)")
    p.add_argument("--encoder-arcsec", type=float, default=None,
                   help="encoder-aided bound with this encoder angle error (arcsec)")
    p.add_argument("--start", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("ROLL", "PITCH", "HEADING"), help="initial attitude, deg")
    p.add_argument("--scenario", type=str, default=None,
                   help="take the Earth, noise, rate and layout from this scenario TOML")
    p.add_argument("--compare", type=str, default=None,
                   help="also optimise these stop counts for the same budget, e.g. 2,3,4,6")
    p.add_argument("--min-separation-deg", type=float, default=0.0,
                   help="3+ stops: smallest rotation between any two stops, deg")
    p.add_argument("--out", type=str, default=None, metavar="FILE",
                   help="write the schedule as a scenario TOML (Scenario.save_toml; with "
                        "--calibration, needs --gimbal: its positions as stops, the holds as "
                        "dwells)")
    p.add_argument("--calibration", choices=("systematic",), default=None,
                   help="optimise a systematic-calibration schedule instead (turns of 90 or "
                        "180 deg about body axes or the gimbal's outer axis, with holds) for "
                        "the bound on every scale factor, misalignment and bias")
    p.add_argument("--layout", type=str, default=None, metavar="L",
                   help="with --calibration: sensor layout (default the scenario's, or the "
                        "tetrahedron)")
    p.add_argument("--calib-criterion", choices=CALIB_CRITERIA, default="geomean",
                   help="with --calibration: how the groups' bounds over their typical sizes "
                        "combine")
    p.add_argument("--gimbal", action="store_true",
                   help="with --calibration: only turns the MuJoCo gimbal makes with one joint "
                        "(90 and 180 deg about body y and the outer axis, +-80 and +-160 deg "
                        "of the middle joint, every position within its +-85 deg), so that the "
                        "schedule runs on the gimbal as searched (--out writes it as a "
                        "scenario)")
    p.add_argument("--generations", type=int, default=CalibSearch().generations, metavar="N",
                   help="with --calibration: search effort, generations per number of turns")
    p.add_argument("--json", type=str, default=None, metavar="FILE",
                   help="write the schedule and its bound as JSON (with --calibration, the "
                        "table comparison too)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the command."""
    if args.calibration:
        return run_systematic(args)
    if args.layout is not None:
        raise ConfigurationError("--layout applies with --calibration systematic; the stop "
                                 "schedule takes its layout from --scenario")
    if args.json is not None:
        output_file(args.json, option="--json")
    base = load_scenario(args.scenario) if args.scenario else Scenario.paper(3)
    errors = cast(SensorErrors, base.errors)   # a Scenario's errors are SensorErrors
    kw: dict[str, Any] = dict(earth=base.earth, noise=(errors.accel_noise, errors.gyro_noise),
              imu_rate_hz=base.imu_rate_hz, axes=base.layout, criterion=args.criterion,
              reference=args.reference, start=tuple(args.start),
              encoder=None if args.encoder_arcsec is None else args.encoder_arcsec * ARCSEC,
              search=ScheduleSearch(grid_deg=args.grid_deg,
                                    min_separation_deg=args.min_separation_deg))
    if np.any(np.asarray(errors.accel_noise) <= 0) or \
            np.any(np.asarray(errors.gyro_noise) <= 0):
        raise ConfigurationError("the scenario's white noise is zero: the bound needs "
                                 "accel_noise_ug and gyro_noise_dph > 0")
    res = optimize_schedule(args.stops, time_budget_s=args.budget, seed=args.seed, **kw)
    print(res.summary())
    print(f"({res.method}, {res.evaluations} evaluations, {res.wall_s:.2f} s)")
    if args.compare:
        try:
            counts = [int(x) for x in args.compare.split(",") if x.strip()]
        except ValueError:
            raise ConfigurationError(f"--compare {args.compare!r}: give stop counts like "
                                     "2,3,4,6") from None
        results = compare_stop_counts(counts, time_budget_s=args.budget, seed=args.seed, **kw)
        kwp = {k: v for k, v in kw.items()
               if k not in ("start", "search")}
        base_rows = {f"paper group {g}": r for g, r in
                     paper_group_results(time_budget_s=args.budget, **kwp).items()}
        print()
        print(f"same total time {args.budget:g} s (paper groups: start at position 1, equal "
              "dwells):")
        print(comparison_table(results, base_rows))
    if args.out:
        path = res.to_scenario(base).save_toml(args.out)
        print(f"wrote {path}")
    if args.json is not None:
        write_text_atomic(args.json, json_text(res.to_dict()))
        print(f"wrote {args.json}")
    return 0


_COLUMNS = (("accel scale", "acc scale", "ppm"), ("accel misalignment", "acc misal", "arcsec"),
            ("accel bias", "acc bias", "µg"), ("gyro scale", "gyro scale", "ppm"),
            ("gyro misalignment", "gyro misal", "arcsec"), ("gyro bias", "gyro bias", "°/h"))


def _calib_design(args: argparse.Namespace) -> CalibDesign:
    """The layout, Earth, noise and encoders of the run (the scenario's, or the defaults)."""
    if args.encoder_arcsec is not None and not (math.isfinite(args.encoder_arcsec)
                                                and args.encoder_arcsec >= 0):
        raise ConfigurationError(f"--encoder-arcsec {args.encoder_arcsec!r}: give an angle "
                                 ">= 0 arcsec")
    enc = (1.0 if args.encoder_arcsec is None else args.encoder_arcsec) * ARCSEC
    make = gimbal_design if args.gimbal else CalibDesign
    if args.scenario:
        base = load_scenario(args.scenario)
        errors = cast(SensorErrors, base.errors)
        noise = CalibNoise(float(np.max(errors.accel_noise)), float(np.max(errors.gyro_noise)),
                           float(base.imu_rate_hz), enc)
        return make(layout=args.layout or base.layout, earth=base.earth, noise=noise,
                    criterion=args.calib_criterion)
    return make(layout=args.layout or "tetrahedron", noise=CalibNoise(encoder_sigma=enc),
                criterion=args.calib_criterion)


def _calib_scenario(args: argparse.Namespace, design: CalibDesign,
                    res: CalibScheduleResult) -> Scenario:
    """The optimised schedule as a scenario: the --scenario's (or the design's Earth, layout
    and white noise) with the schedule's positions as stops and its holds as dwells."""

    name = f"calibration-{design.sensors.name}-{args.budget:g}s"
    stops = schedule_stops(res.schedule(name))
    if args.scenario:
        return load_scenario(args.scenario).replace(stops=stops, start=None, name=name)
    n = design.sensors.n
    errors = SensorErrors(accel_noise=np.full(n, design.noise.accel_noise),
                          gyro_noise=np.full(n, design.noise.gyro_noise))
    return Scenario(earth=design.earth, errors=errors, stops=stops,
                    imu_rate_hz=design.noise.rate_hz, layout=design.sensors, name=name)


def _bound_cells(groups: dict[str, float]) -> str:
    return "".join(f"{sig(groups[g], 3):>11}" for g, _, _ in _COLUMNS)


def run_systematic(args: argparse.Namespace) -> int:
    """Optimise a calibration schedule, print it, its bound and the tables beside it."""
    if args.json is not None:
        output_file(args.json, option="--json")
    if args.out is not None:
        if not args.gimbal:
            raise ConfigurationError("--out with --calibration needs --gimbal: only a schedule "
                                     "of single-joint turns runs on the gimbal as searched")
        output_file(args.out, option="--out")
    design = _calib_design(args)
    if args.generations < 0:
        raise ConfigurationError(f"--generations {args.generations}: give 0 or more")
    search = CalibSearch(generations=args.generations)
    res = optimize_calibration(args.budget, design, rng=np.random.default_rng(args.seed),
                               search=search)
    nz = design.noise
    print(f"calibration schedule for {args.budget:g} s, {design.sensors.name} layout")
    print(f"white noise per sample at {nz.rate_hz:g} Hz: {sig(nz.accel_noise / UG)} µg, "
          f"{sig(nz.gyro_noise / DPH)} °/h; encoders {sig(nz.encoder_sigma / ARCSEC)} arcsec")
    print(f"criterion {design.criterion} = {sig(res.value, 4)} (each group's RMS bound over "
          f"its typical size); total {res.evaluation.total_s[0]:.1f} s")
    print(f"{'step':>4}  {'axis':<7} {'angle':>6} {'rate °/s':>9} {'turn s':>7} "
          f"{'settle s':>8} {'hold s':>7}")
    print(f"{0:>4}  {'(start)':<7} {'':>6} {'':>9} {'':>7} {'':>8} {res.first_hold_s:7.1f}")
    for j, st in enumerate(res.steps(), 1):
        print(f"{j:>4}  {st['axis']:<7} {st['angle_deg']:+6.0f} {st['rate_dps']:9.1f} "
              f"{st['turn_s']:7.2f} {st['settle_s']:8.2f} {st['hold_s']:7.1f}")
    groups = res.groups()
    print("bound, RMS per group (typical size):")
    for g, value in groups.items():
        unit = GROUP_UNITS[g][1]
        print(f"  {g:<20} {sig(value, 3):>9} {unit:<7} "
              f"({sig(TYPICAL[g] / GROUP_UNITS[g][0], 3)} {unit})")
    print(f"({res.evaluations} schedules evaluated, {res.wall_s:.1f} s)")
    print()
    print("beside the tables, each at its own duration (tables as written: their holds and "
          "9 s turns,")
    print("no settling; the optimised schedules pay the slew-time model's turn and settling;")
    print("capped: optimised with no group's bound allowed above the table's):")
    print(f"{'schedule':<19}{'time s':>7}{'crit.':>8}" + "".join(
        f"{head:>11}" for _, head, _ in _COLUMNS))
    print(f"{'':<19}{'':>7}{'':>8}" + "".join(f"{unit:>11}" for _, _, unit in _COLUMNS))
    rows = []
    missed = False
    for label, total, row in compare_tables(design, seed=args.seed,
                                            search=search, known=res):
        if isinstance(row, CalibScheduleResult):
            value, groups_row = row.value, row.groups()
            if not row.within_caps:
                label += " *"
                missed = True
        else:
            value, groups_row = float(row.value[0]), edge_groups(row, design)
        rows.append({"schedule": label, "total_s": total, "value": value,
                     "groups": groups_row})
        print(f"{label:<19}{total:7.0f}{sig(value, 3):>8}" + _bound_cells(groups_row))
    if missed:
        print("* above the table in some group: the search found no schedule within every cap")
    if args.out is not None:
        path = _calib_scenario(args, design, res).save_toml(args.out)
        print(f"wrote {path}")
    if args.json is not None:
        out = res.to_dict()
        out["comparison"] = rows
        write_text_atomic(args.json, json_text(out))
        print(f"wrote {args.json}")
    return 0
