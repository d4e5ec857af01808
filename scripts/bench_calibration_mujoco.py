"""The systematic calibration through the MuJoCo gimbal: Monte Carlo and imperfection study.

Subcommands (``rrins_mj.studies.calib_mujoco``; every run its own MuJoCo simulation, seeded):

- ``montecarlo``: tetrahedron and triad on ``gimbal-19`` and on the schedule search's table
  (:func:`~rrins_mj.studies.calib_mujoco.optimised_schedule`: single-joint turns within the
  gimbal's pitch limit) for the same time; per case the MuJoCo runs and the kinematic
  counterpart (``schedule_data``, the same schedule);
- ``imperfections``: the tetrahedron on ``gimbal-19`` with the gimbal's axis tilts, encoder
  offsets, noise and quantisation at three levels each, and the base swaying at three
  amplitudes.

Both print and write JSON (``--out``): per group the RMS error and bound in edge units, the
RMS error over the bound, the mean chi-square per dof and the trusted share, with the run
counts; ``table FILE...`` prints their markdown tables. ``--runs`` per case, ``--jobs``
worker processes, ``--seed``.

Run: ``python3 scripts/bench_calibration_mujoco.py montecarlo --runs 200 --jobs 2
--out docs/calibration_mujoco_montecarlo.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rrins_mj.motion.calib_schedule import get_calib_schedule
from rrins_mj.motion.slewtime import SlewTimeModel
from rrins_mj.studies.calib_mujoco import (
    GimbalLevel,
    MujocoCalibCase,
    kinematic_summary,
    optimised_schedule,
    run_case,
    summarise,
)

#: The imperfection levels: (field, levels in arcsec).
LEVELS = {"tilt_arcsec": (0.5, 5.0, 60.0), "encoder_offset_arcsec": (0.5, 5.0, 60.0),
          "encoder_noise_arcsec": (0.5, 2.0, 5.0), "encoder_quantum_arcsec": (1.0, 5.0, 20.0)}
#: The base sway amplitudes, deg (period 8 s, as examples/sway.toml).
SWAY_DEG = (0.0002, 0.001, 0.01)


def montecarlo(runs: int, jobs: int, seed: int, schedules: tuple[str, ...]) -> dict:
    """The ``montecarlo`` figures by ``"layout/schedule"``."""
    out: dict = {}
    g19 = get_calib_schedule("gimbal-19")
    for layout in ("tetrahedron", "triad"):
        tables: list = []
        if "gimbal-19" in schedules:
            tables.append(("gimbal-19", g19))
        if "optimised" in schedules:
            # the search's table for gimbal-19's time on the gimbal: its holds and turns and
            # the slew-time model's settling after each turn (the search's budget counts it)
            settle = SlewTimeModel.default().settle_s
            tables.append(("optimised", optimised_schedule(
                layout, g19.duration_s() + len(g19.steps) * settle, seed=seed)))
        for name, sch in tables:
            case = MujocoCalibCase(f"{layout}/{name}", sch, layout)
            t0 = time.perf_counter()
            mj = summarise(run_case(case, runs, seed=seed, jobs=jobs), layout)
            mj["wall_s"] = time.perf_counter() - t0
            out[case.label] = {"schedule_s": sch.duration_s(), "positions": sch.n_positions,
                               "turns_deg": [round(float(a), 3) for a in
                                             np.degrees(sch.slew_angles())],
                               "stops_deg": np.round(sch.stop_attitudes_deg(), 3).tolist(),
                               "holds_s": np.round(sch.holds(), 3).tolist(),
                               "mujoco": mj,
                               "kinematic": kinematic_summary(sch, layout, runs, seed=seed)}
            print(json.dumps({case.label: out[case.label]}), flush=True)
    return out


def imperfections(runs: int, jobs: int, seed: int) -> dict:
    """The ``imperfections`` figures by condition."""
    g19 = get_calib_schedule("gimbal-19")
    cases = [MujocoCalibCase("nominal", g19)]
    for name, levels in LEVELS.items():
        cases += [MujocoCalibCase(f"{name}={v:g}", g19, gimbal=GimbalLevel(**{name: v}))
                  for v in levels]
    cases += [MujocoCalibCase(f"sway_deg={a:g}", g19, sway_deg=a) for a in SWAY_DEG]
    out: dict = {}
    for case in cases:
        t0 = time.perf_counter()
        out[case.label] = summarise(run_case(case, runs, seed=seed, jobs=jobs), case.layout)
        out[case.label]["wall_s"] = time.perf_counter() - t0
        print(json.dumps({case.label: out[case.label]}), flush=True)
    return out


_HEADS = (("accel scale", "acc scale"), ("accel misalignment", "acc misal"),
          ("accel bias", "acc bias"), ("gyro scale", "gyro scale"),
          ("gyro misalignment", "gyro misal"), ("gyro bias", "gyro bias"))


def _chi2(x: float) -> str:
    return f"{x:.3f}" if x < 10 else f"{x:.3g}"


def _row(label: str, s: dict, trusted_rms: bool = False) -> str:
    r = [s["groups"][g]["rms_over_bound"] for g, _ in _HEADS]
    cells = [label, str(s["runs"])] + [f"{x:.2f}" if x < 100 else f"{x:.0f}" for x in r]
    cells += [_chi2(s["chi2_per_dof"]), f"{100 * s['trusted']:.0f} %"]
    if trusted_rms:
        t = s["trusted_rms_over_bound"]
        cells.append("–" if t is None else f"{t:.2f}")
    return "| " + " | ".join(cells) + " |"


def units_table(doc: dict) -> str:
    """The Monte Carlo's RMS error and RMS bound per group in edge units (ppm, arcsec, µg,
    °/h), MuJoCo runs."""
    heads = ["case", "runs"] + [f"{h} ({u})" for (_, h), u in
                                zip(_HEADS, ("ppm", "″", "µg", "ppm", "″", "°/h"), strict=True)]
    rows = []
    for label, v in doc["results"].items():
        s = v["mujoco"]
        cells = [label, str(s["runs"])] + [
            f"{s['groups'][g]['rms_error']:.3g} / {s['groups'][g]['rms_bound']:.3g}"
            for g, _ in _HEADS]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)] + rows) + "\n"


def brief_table(doc: dict) -> str:
    """The imperfection study in brief: per condition the largest group's RMS error over
    bound, chi-square per dof, trusted share and the trusted runs' RMS error over bound."""
    rows = ["| condition | runs | largest RMS/CRLB | χ²/dof | trusted | trusted runs' RMS/CRLB |",
            "|---|---|---|---|---|---|"]
    for label, v in doc["results"].items():
        g, worst = max(((g, x["rms_over_bound"]) for g, x in v["groups"].items()),
                       key=lambda t: t[1])
        t = v.get("trusted_rms_over_bound")
        rows.append(f"| {label} | {v['runs']} | {worst:.3g} ({g}) | {v['chi2_per_dof']:.3g} | "
                    f"{100 * v['trusted']:.0f} % | {'–' if t is None else f'{t:.2f}'} |")
    return "\n".join(rows) + "\n"


def table(doc: dict) -> str:
    """The markdown table of a result file: per case RMS error over bound per group, mean
    chi-square per dof, trusted share (and, for the imperfection study, the trusted runs'
    RMS error over bound)."""
    res = doc["results"]
    heads = ["case", "runs"] + [h for _, h in _HEADS] + ["χ²/dof", "trusted"]
    rows = []
    if all("mujoco" in v for v in res.values()):
        for label, v in res.items():
            rows.append(_row(f"{label} MuJoCo", v["mujoco"]))
            rows.append(_row(f"{label} kinematic", v["kinematic"]))
    else:
        heads.append("trusted runs' RMS/CRLB")
        rows = [_row(label, v, trusted_rms=True) for label, v in res.items()]
    return "\n".join(["| " + " | ".join(heads) + " |",
                      "|" + "---|" * len(heads)] + rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("montecarlo", "imperfections", "table"),
                    help="table: print the markdown table of the --out files given as FILES")
    ap.add_argument("files", nargs="*", type=Path, help="table: result JSON files")
    ap.add_argument("--runs", type=int, default=200, help="runs per case")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--schedules", default="gimbal-19,optimised",
                    help="montecarlo: comma-separated, of gimbal-19 and optimised (the schedule "
                         "search's table for gimbal-19's time)")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = ap.parse_args()
    if args.what == "table":
        for f in args.files:
            doc = json.loads(f.read_text())
            print(table(doc))
            if all("mujoco" in v for v in doc["results"].values()):
                print(units_table(doc))
            else:
                print(brief_table(doc))
        return
    if args.what == "montecarlo":
        res = montecarlo(args.runs, args.jobs, args.seed, tuple(args.schedules.split(",")))
    else:
        res = imperfections(args.runs, args.jobs, args.seed)
    res = {"command": f"python3 scripts/bench_calibration_mujoco.py {args.what} --runs "
                      f"{args.runs} --jobs {args.jobs} --seed {args.seed}"
                      + (f" --schedules {args.schedules}" if args.what == "montecarlo" else ""),
           "model": "scale-misalignment", "results": res}
    if args.out:
        args.out.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
