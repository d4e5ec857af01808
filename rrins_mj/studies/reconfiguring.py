"""A schedule run while the fault detector watches: the gimbal makes the isolating stop.

Physics (the MuJoCo platform, through :mod:`rrins_mj.sim.simulate`) and estimation (the
reconfiguration chain) together, one stop at a time; not imported by ``import rrins_mj``.
"""

from __future__ import annotations

import copy
import math
from typing import cast

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.core.frames import attitude_to_dcm
from rrins_mj.core.progress import progress_bar
from rrins_mj.estimation.fdi.isolate import best_isolating_stop
from rrins_mj.estimation.fdi.reconfigure import reconfigure
from rrins_mj.io.scenario import Scenario, Stop, as_scenario
from rrins_mj.sensors.errors import SensorErrors
from rrins_mj.sim.simulate import (
    IdealRun,
    apply_errors,
    check_memory,
    make_platform,
    realise_motion,
    run_stop,
    scenario_rng,
)

__all__ = ["ISOLATING_HEADINGS_DEG", "ISOLATING_PITCHES_DEG", "ISOLATING_ROLLS_DEG",
           "simulate_reconfiguring"]


#: Attitudes (roll, pitch, heading), deg, among which :func:`simulate_reconfiguring` picks a
#: further stop: every combination of these rolls, pitches and headings.
ISOLATING_ROLLS_DEG = (0.0, 45.0, 90.0, -45.0)
#: Pitches of the candidate stops, deg.
ISOLATING_PITCHES_DEG = (0.0, 30.0, 60.0, -30.0, -60.0)
#: Headings of the candidate stops, deg.
ISOLATING_HEADINGS_DEG = (0.0, 90.0, 180.0, 270.0)


def simulate_reconfiguring(scenario: Scenario, *, rng: np.random.Generator | None = None,
                           candidates_deg=None, dwell_s: float | None = None,
                           max_extra_stops: int = 2, progress: bool = False) -> dict:
    """Simulate a schedule while watching for faults; add a stop when isolation needs one.

    The gimbal runs the scenario's stops one at a time. After each stop (from the second on)
    the log so far goes through :func:`~rrins_mj.estimation.fdi.reconfigure.reconfigure`. When a
    fault has been detected but not isolated (the tetrahedron's blind spot,
    docs/method.md §7.6), the gimbal turns to the attitude among ``candidates_deg`` that
    best separates the remaining candidates
    (:func:`~rrins_mj.estimation.fdi.isolate.best_isolating_stop`), dwells there, and the chain
    tests again; at most ``max_extra_stops`` such stops. The scheduled stops then go on. The
    sensor errors of the samples already made do not change when a stop is added (the
    error model's draws depend only on the sample count), so the final log is the one
    :func:`rrins_mj.sim.simulate.simulate` gives for the stops that were made.

    Parameters
    ----------
    scenario : Scenario or path
    rng : numpy.random.Generator, optional
        Overrides the scenario's seed.
    candidates_deg : array_like, shape (M, 3), optional
        (roll, pitch, heading) attitudes, deg, the further stop may take (default the grid
        of :data:`ISOLATING_ROLLS_DEG` x :data:`ISOLATING_PITCHES_DEG` x
        :data:`ISOLATING_HEADINGS_DEG`).
    dwell_s : float, optional
        Dwell of a further stop, s (default the last scheduled stop's).
    max_extra_stops : int
        Most further stops (>= 0).
    progress : bool
        A progress bar over the stops.

    Returns
    -------
    dict
        ``log`` (ImuLog of every stop made), ``reconfiguration`` and ``log_reduced`` (of
        :func:`~rrins_mj.estimation.fdi.reconfigure.reconfigure` on it), ``added_stops`` (list
        of (index of the stop in the log, 0-based; Stop)), ``scenario`` (with the stops that
        were made).
    """
    scenario = as_scenario(scenario)
    if not (isinstance(max_extra_stops, (int, np.integer)) and max_extra_stops >= 0):
        raise ConfigurationError(f"max_extra_stops={max_extra_stops!r} must be an integer >= 0")
    rng = scenario_rng(scenario) if rng is None else rng
    scenario = realise_motion(scenario, rng)
    rng0 = copy.deepcopy(rng)                    # every pass draws the same errors
    if candidates_deg is None:
        candidates_deg = [(r, p, h) for r in ISOLATING_ROLLS_DEG for p in ISOLATING_PITCHES_DEG
                          for h in ISOLATING_HEADINGS_DEG]
    cand = np.asarray(candidates_deg, dtype=float)
    if cand.ndim != 2 or cand.shape[1] != 3 or cand.shape[0] < 1 or \
            not np.all(np.isfinite(cand)):
        raise ConfigurationError("candidates_deg must be (M, 3) finite (roll, pitch, heading) "
                                 "attitudes in deg, M >= 1")
    dwell = float(scenario.stops[-1].dwell_s if dwell_s is None else dwell_s)
    mode = "physics" if scenario.moving_base else scenario.dwell_mode
    check_memory(scenario, dwell_mode=mode)
    platform = make_platform(scenario)
    stops = list(scenario.stops)
    segments: list[tuple] = []
    slew_t: list[float] = []
    settle_t: list[float] = []
    added: list[tuple[int, Stop]] = []
    e = cast(SensorErrors, scenario.errors)
    sem = (e.accel_noise / math.sqrt(dwell * scenario.imu_rate_hz),
           e.gyro_noise / math.sqrt(dwell * scenario.imu_rate_hz))
    bar = progress_bar(total=len(stops), desc=f"simulate {scenario.name}", unit="stop",
                       enabled=progress)

    def log_so_far(k):
        sc = scenario.replace(stops=tuple(stops[:k + 1]))
        ideal = IdealRun(scenario=sc, segments=tuple(segments),
                         slew_time_s=np.array(slew_t), settle_time_s=np.array(settle_t),
                         dwell_mode=mode)
        return apply_errors(ideal, copy.deepcopy(rng0)), sc

    last = None
    k = 0
    while k < len(stops):
        run_stop(platform, k, stops[k], mode, segments, slew_t, settle_t)
        bar.update()
        if k >= 1 and len(added) < max_extra_stops:
            log, sc = log_so_far(k)
            rec, red = reconfigure(log, earth=scenario.earth)
            last = (k, log, sc, rec, red)
            # a detected fault with several candidates left: make a stop that separates them
            open_kinds = [kd for kd in ("accel", "gyro")
                          if len(rec.candidates[kd]) > 1 and not rec.faulty[kd]]
            if open_kinds and not rec.trusted:
                kind = open_kinds[0]
                C = attitude_to_dcm(*np.radians(cand).T)
                best, merit = best_isolating_stop(C, rec.candidates[kind],
                                                  earth=scenario.earth,
                                                  layout=scenario.layout, noise=sem,
                                                  kind=kind)
                r, p, h = cand[best]
                new = Stop(float(r), float(p), float(h), dwell,
                           label=f"isolating stop ({kind} "
                                 f"{' or '.join(str(c + 1) for c in rec.candidates[kind])})")
                stops.insert(k + 1, new)
                added.append((k + 1, new))
                bar.total = len(stops)
        k += 1
    bar.close()
    if last is not None and last[0] == len(stops) - 1:   # the last stop was checked as it is
        _, log, sc, rec, red = last
    else:
        log, sc = log_so_far(len(stops) - 1)
        rec, red = reconfigure(log, earth=scenario.earth)
    return {"log": log, "reconfiguration": rec, "log_reduced": red, "added_stops": added,
            "scenario": sc}
