#!/usr/bin/env python3
"""Alignment on a moving base: static, inertial-frame and Kalman against the accuracy limit.

The study is :mod:`rrins_mj.studies.moving_align_study` (cases, seeds and what is reported are
described there); this prints its results table and, with ``--json``, writes its results.

Usage: ``python3 scripts/study_moving_align.py [--runs 8] [--seed 2024] [--quick]
[--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rrins_mj.studies.moving_align_study import study, table  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=8, help="Monte-Carlo runs per case")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--quick", action="store_true", help="fewer cases (a smoke run)")
    p.add_argument("--json", default=None, help="write the results as JSON")
    args = p.parse_args(argv)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    log = logging.getLogger("rrins_mj.studies.moving_align_study")
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    res = study(args.runs, args.seed, args.quick)
    print(table(res))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
