"""Benchmark of the schedule optimiser: wall time of the two-stop grid search and of the
differential evolution for 3, 4 and 6 stops, and the best schedules with their bounds for the
same total time.

    python scripts/bench_optimize.py [--quick] [--criterion D] [--budget 130]

``bench_optimize(quick) -> dict`` returns plain numbers (wired into scripts/benchmark.py).
"""

from __future__ import annotations

import argparse
import json
import time

from rrins_mj.earth import Earth
from rrins_mj.optimize import compare_stop_counts, comparison_table, paper_group_results


def bench_optimize(quick: bool = True, *, criterion: str = "D", budget_s: float = 130.0,
                   counts=(2, 3, 4, 6), seed: int = 0, verbose: bool = False) -> dict:
    """Optimise 2/3/4/6-stop schedules for one total time; time each search.

    Parameters
    ----------
    quick : bool
        10 deg grid and 60 DE generations (about 15 s) instead of 5 deg and 300.
    criterion : {"A", "D", "E", "max-std"}
    budget_s : float
        Common total time (slews + dwells), s.

    Returns
    -------
    dict
        ``optimize_<K>stops_s`` (wall s), ``..._value`` (criterion, normalised std),
        ``..._evaluations``, ``..._slews_s``, ``..._max_norm_std_accel/gyro``, the schedules
        (deg, s), ``two_stop_pair_d``, the paper groups' values for the same total time, and
        ``optimize_<K>stops_distinct_*`` for 4+ stops forced >= 20 deg apart.
    """
    earth = Earth.paper()
    kw = dict(earth=earth, criterion=criterion, grid_deg=10.0 if quick else 5.0,
              maxiter=60 if quick else 300)
    t0 = time.perf_counter()
    results = compare_stop_counts(counts, time_budget_s=budget_s, seed=seed, **kw)
    total = time.perf_counter() - t0
    groups = paper_group_results(time_budget_s=budget_s, earth=earth, criterion=criterion)
    out = {"criterion": criterion, "budget_s": budget_s, "quick": bool(quick),
           "grid_deg": kw["grid_deg"], "de_maxiter": kw["maxiter"], "total_wall_s": total}
    for r in results:
        k = f"optimize_{r.n_stops}stops"
        n = r.normalized_stds.size // 2
        out[f"{k}_s"] = r.wall_s
        out[f"{k}_value"] = r.value
        out[f"{k}_evaluations"] = r.evaluations
        out[f"{k}_slews_s"] = float(r.slew_times_s.sum())
        out[f"{k}_max_norm_std_accel"] = float(r.normalized_stds[:n].max())
        out[f"{k}_max_norm_std_gyro"] = float(r.normalized_stds[n:].max())
        out[f"{k}_schedule"] = [[s.roll_deg, s.pitch_deg, s.heading_deg, s.dwell_s]
                                for s in r.stops]
        if r.pair_d is not None:
            out["two_stop_pair_d"] = r.pair_d
            out["two_stop_grid_points"] = r.extra.get("grid_points")
    # the same counts with distinct stops (>= 20 deg apart): what extra slews cost
    distinct = compare_stop_counts([k for k in counts if k >= 4], time_budget_s=budget_s,
                                   seed=seed, min_separation_deg=20.0, **kw)
    for r in distinct:
        k = f"optimize_{r.n_stops}stops_distinct"
        out[f"{k}_s"] = r.wall_s
        out[f"{k}_value"] = r.value
        out[f"{k}_slews_s"] = float(r.slew_times_s.sum())
    for g, r in groups.items():
        out[f"paper_group{g}_value"] = r.value
    if verbose:
        base = {f"paper group {g}": r for g, r in groups.items()}
        base.update({f"distinct ({r.n_stops} stops)": r for r in distinct})
        print(comparison_table(results, base))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--criterion", default="D")
    ap.add_argument("--budget", type=float, default=130.0)
    args = ap.parse_args(argv)
    res = bench_optimize(args.quick, criterion=args.criterion, budget_s=args.budget,
                         verbose=True)
    print(json.dumps({k: v for k, v in res.items() if not k.endswith("_schedule")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
