#!/usr/bin/env python3
"""The navigation drift study: every calibration x every modulation x both error sets.

Horizontal position error (mean and 95th percentile over seeded runs) at 1 h and at the end,
for the calibrations none / paper / joint / encoder / kf / systematic and the modulations none /
single-axis / 4-position / dual-axis-8 / dual-axis-16, with the scenario's sensor errors and
with scale factors and misalignments added; plus the Schuler picture of an accelerometer bias
started from the true attitude against an alignment from the same sensors
(:mod:`rrins_mj.studies.navigation_study`).

Usage::

    python3 scripts/study_navigation.py --duration-s 86400 --runs 3 --out out/nav24h
    python3 scripts/study_navigation.py --duration-s 3600 --runs 10 --out out/nav1h
    python3 scripts/study_navigation.py --duration-s 3600 --runs 10 --out out/nav1h-sys \\
        --error-sets scale-misalignment --calibrations joint systematic

Writes ``drift.json`` (every figure, the run counts), ``table.md`` (the results table) and
``drift.png`` / ``schuler.png`` in ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rrins_mj.io.scenario import load_scenario  # noqa: E402
from rrins_mj.motion.modulation import schedule_names  # noqa: E402
from rrins_mj.studies.calibrations import CALIBRATIONS  # noqa: E402
from rrins_mj.studies.navigation_study import (  # noqa: E402
    ERROR_SETS,
    navigation_study,
    write_navigation_study,
)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "examples" / "paper-group-1.toml"))
    p.add_argument("--duration-s", type=float, default=3600.0)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/nav-drift")
    p.add_argument("--skip-schuler", action="store_true")
    p.add_argument("--modulations", nargs="+", default=list(schedule_names()),
                   choices=schedule_names(), metavar="M",
                   help=f"schedules to run (default all of {schedule_names()})")
    p.add_argument("--nav-rate-hz", type=float, default=None,
                   help="IMU rate of the navigation phase (noise densities kept)")
    p.add_argument("--calibrations", nargs="+", default=list(CALIBRATIONS),
                   choices=tuple(CALIBRATIONS), metavar="C",
                   help=f"calibrations to run (default all of {tuple(CALIBRATIONS)})")
    p.add_argument("--error-sets", nargs="+", default=list(ERROR_SETS), choices=ERROR_SETS,
                   metavar="E", help=f"error sets to run (default both of {ERROR_SETS})")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(args.scenario)
    study = navigation_study(sc, duration_s=args.duration_s, runs=args.runs, seed=args.seed,
                             modulations=args.modulations, nav_rate_hz=args.nav_rate_hz,
                             calibrations=args.calibrations, error_sets=args.error_sets)
    print(write_navigation_study(study, out, schuler=not args.skip_schuler))
    return 0


if __name__ == "__main__":
    sys.exit(main())
