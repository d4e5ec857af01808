#!/usr/bin/env python3
"""How far the bias estimators' trust verdicts can be believed: a seeded Monte Carlo.

For each schedule (the paper's groups, six stops, the optimised three stops, a moored ship, a
swaying base, a gyro step fault, scale factors and misalignments the model lacks) and each
bias estimator, the share of right runs called untrusted where the model holds (false
alarms: want about the test's size) and the share of runs off by more than 5 stated sigma
called trusted (missed alarms: want 0). Each schedule is an ordinary campaign, as
``rrins-mj montecarlo`` runs it (:mod:`rrins_mj.studies.verdict_calibration`).

Usage::

    python3 scripts/verdict_calibration.py --runs 200 --out out/verdicts

Writes ``verdicts.json`` (every cell, the run counts) and ``table.md`` (the results table) in
``--out`` and prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rrins_mj.studies.verdict_calibration import (  # noqa: E402
    BAD_SIGMA,
    default_cases,
    format_table,
    verdict_calibration,
)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=200, help="campaign runs per schedule")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all)")
    p.add_argument("--out", type=Path, default=Path("out/verdicts"), help="output directory")
    p.add_argument("--cases", default=None,
                   help="comma-separated labels to run (default: every schedule)")
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs must be a positive integer, got {args.runs}")
    cases = default_cases()
    if args.cases:
        want = [c.strip() for c in args.cases.split(",") if c.strip()]
        labels = [c.label for c in cases]
        bad = [w for w in want if w not in labels]
        if bad:
            p.error(f"unknown case(s) {bad}; choose from: {', '.join(labels)}")
        cases = [c for c in cases if c.label in want]
    t0 = time.perf_counter()
    cells = verdict_calibration(cases, args.runs, jobs=args.jobs,
                                on_case=lambda label: print(f"  {label} ...", flush=True))
    wall = time.perf_counter() - t0
    table = format_table(cells)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(table + "\n")
    (args.out / "verdicts.json").write_text(json.dumps(
        {"runs_per_case": args.runs, "bad_sigma": BAD_SIGMA, "wall_s": wall,
         "cells": [asdict(c) for c in cells]}, indent=1))
    print(table)
    print(f"{args.runs} runs per schedule in {wall:.0f} s; wrote {args.out / 'table.md'}, "
          f"{args.out / 'verdicts.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
