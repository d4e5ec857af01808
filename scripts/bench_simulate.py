"""End-to-end simulation benchmark: a whole two-stop paper scenario, and how it grows."""

from __future__ import annotations

import time

import rrins_mj as rm


def _time(fn, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_simulate(quick: bool = False) -> dict:
    """Wall time of rm.simulate for the paper's two-stop scenario (60 s/stop, 100 Hz) and its
    growth with dwell length and number of stops (closed-form dwells)."""
    out = {}
    base = rm.Scenario.paper(3, dwell_s=60.0)
    rm.simulate(base)  # warm-up: model compile, imports
    out["paper_two_stop_60s_wall_s"] = _time(lambda: rm.simulate(base))
    out["paper_two_stop_60s_physics_dwell_wall_s"] = _time(
        lambda: rm.simulate(base, dwell_mode="physics"), repeat=1)
    dwell = {}
    for d in ((10.0, 60.0) if quick else (10.0, 60.0, 600.0, 3600.0)):
        sc = rm.Scenario.paper(3, dwell_s=d)
        dwell[f"{d:g}s"] = _time(lambda sc=sc: rm.simulate(sc), repeat=1 if d > 600 else 3)
    out["wall_s_vs_dwell_per_stop"] = dwell
    atts = [(0, 0, 0), (90, 0, 90), (30, 60, 200), (-40, -30, 45), (180, 10, 300),
            (0, 45, 135)]
    grow = {}
    for k in ((2, 4) if quick else (2, 3, 4, 6)):
        sc = rm.Scenario(stops=tuple(rm.Stop(*a, dwell_s=60.0) for a in atts[:k]))
        grow[f"{k}_stops"] = _time(lambda sc=sc: rm.simulate(sc), repeat=1)
    out["wall_s_vs_stops_60s_each"] = grow
    return out


if __name__ == "__main__":
    import sys

    from benchutil import bench_main

    sys.exit(bench_main(bench_simulate, __doc__))
