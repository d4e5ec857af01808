"""Benchmark of the physics path: bare ``mj_step`` loop vs ``Platform.dwell(mode="physics")``.

Run ``python scripts/bench_physics.py [--quick]``; prints a JSON dict of plain numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import mujoco


def bench_physics(quick: bool = False) -> dict:
    """Measure simulated-seconds per wall-second of the physics path.

    Parameters
    ----------
    quick : bool
        Shorter runs (for CI smoke tests).

    Returns
    -------
    dict
        ``bare_step_sim_per_wall`` (Python ``mj_step`` loop on the Platform's compiled model),
        ``dwell_physics_sim_per_wall`` (``Platform.dwell(mode="physics")`` including the numpy
        post-processing), ``ratio`` (dwell / bare; target >= 0.7), ``slew90_wall_s`` (wall
        time of a 90 deg heading ``slew_to`` including settling), ``slew90_slew_time_s`` and
        ``slew90_settle_time_s`` (simulated), ``timestep_s``, ``imu_rate_hz``.
    """
    from rrins_mj.platform import Platform

    sim_s = 5.0 if quick else 30.0
    repeats = 2 if quick else 3
    platform = Platform()
    platform.slew_to(*(math.degrees(a) for a in (0.3, 0.4, 0.5)))
    model, data = platform.model, platform.data

    # bare Python loop of mj_step on a copy of the settled state, interleaved with the
    # physics dwell so that a change of machine load hits both alike; best of each
    bare, dwell = [], []
    nstep = int(round(sim_s / model.opt.timestep))
    for _ in range(repeats):
        d = mujoco.MjData(model)
        mujoco.mj_copyData(d, model, data)
        t0 = time.perf_counter()
        for _ in range(nstep):
            mujoco.mj_step(model, d)
        bare.append(sim_s / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        platform.dwell(sim_s, mode="physics")
        dwell.append(sim_s / (time.perf_counter() - t0))

    platform.reset(0.0, 0.0, 0.0)
    t0 = time.perf_counter()
    seg = platform.slew_to(0.0, 0.0, 90.0)
    slew_wall = time.perf_counter() - t0
    platform.close()
    bare_best, dwell_best = max(bare), max(dwell)
    return {
        "bare_step_sim_per_wall": bare_best,
        "dwell_physics_sim_per_wall": dwell_best,
        "ratio": dwell_best / bare_best,
        "slew90_wall_s": slew_wall,
        "slew90_slew_time_s": seg.slew_time_s,
        "slew90_settle_time_s": seg.settle_time_s,
        "timestep_s": float(model.opt.timestep),
        "imu_rate_hz": platform.imu_rate_hz,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    print(json.dumps(bench_physics(parser.parse_args().quick), indent=2))
