"""The command line every ``scripts/bench_<area>.py`` shares when run on its own."""

from __future__ import annotations

import argparse
import json
import sys
import time

from rrins_mj.cli.formatting import HelpFormatter


def bench_main(fn, doc: str, argv=None) -> int:
    """Parse ``--quick`` (``--help`` exits before anything runs), run ``fn(quick)``, print JSON."""
    p = argparse.ArgumentParser(description=doc, formatter_class=HelpFormatter)
    p.add_argument("--quick", action="store_true", help="smaller problem sizes: a smoke run")
    args = p.parse_args(argv)
    print(json.dumps(fn(args.quick), indent=2, default=float))
    return 0


def bare_step_rate(model, data, sim_s: float) -> float:
    """Simulated seconds per wall second of a bare Python loop of ``mujoco.mj_step`` over
    ``sim_s`` of simulated time, from a copy of ``data`` (the reference every physics-speed
    ratio is taken against)."""
    import mujoco

    d = mujoco.MjData(model)
    mujoco.mj_copyData(d, model, data)
    nstep = int(round(sim_s / model.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(nstep):
        mujoco.mj_step(model, d)
    return nstep * model.opt.timestep / (time.perf_counter() - t0)


def write_json(path, result: dict) -> None:
    """Write a benchmark's result dictionary as JSON (numpy numbers as floats)."""
    with open(path, "w") as fh:
        json.dump(result, fh, indent=2, default=float)


if __name__ == "__main__":  # pragma: no cover
    sys.exit("import bench_main from the bench_<area>.py scripts")
