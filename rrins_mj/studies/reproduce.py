"""``rrins-mj reproduce``: the paper's simulation (docs/method.md §4), end to end, through MuJoCo.

What it does, with no arguments:

1. For each Tab. 2 group, the two-stop schedule of :meth:`Scenario.paper` is slewed on the
   MuJoCo gimbal (:func:`rrins_mj.sim.simulate.simulate_ideal`; the physics is deterministic on a
   quiet base, so it is computed once) and the paper's sensor errors are applied
   (:func:`rrins_mj.sim.simulate.apply_errors`): biases [100, 200, 300, 400] µg (the paper's
   [1, 2, 3, 4] 1e-4 g) and [0.01, 0.02, 0.03, 0.04] °/h, white noise 5 µg and 5e-3 °/h,
   60 s per stop.
2. The biases are estimated from the per-stop means with every method of
   :data:`rrins_mj.estimation.METHODS` ("paper" is the paper's linearised per-combination
   solve; "exact", "joint" and the encoder-aided "encoder" go beyond the paper), once with
   noise and once with the noise switched off (the paper method's error that remains is its
   deterministic linearisation error, docs/method.md §6.6). Every estimate is set beside the
   1-sigma Cramér-Rao bound (:func:`rrins_mj.estimation.bias_crlb`) and the paper's Tab. 3.
3. A Monte Carlo of the stop means (``mc_draws``, default 5000 per group): the per-stop means
   at the simulated stop attitudes are drawn from their exact distribution for constant
   biases and white noise (:func:`rrins_mj.estimation.bias.model.stationary_means`) and every
   method estimates from each draw
   (:func:`rrins_mj.estimation.bias.estimate.estimate_biases_batch`).
   Its RMS error over the CRLB, per bias, decides whether a method "sits at the bound"
   (:func:`bound_tolerance`), and its shares of draws decide the paper's percentage claims.
4. The gimbal is slewed through the eight Tab. 4 positions (one scenario, same sensor errors,
   its own noise draw) and the paper's analytic alignment (:func:`rrins_mj.estimation.align`)
   is run at each, without compensation and with each method's estimates of each group.

Units everywhere in the output: accelerometer biases in µg (1 g = the scenario's gravity,
9.8 m/s² for the paper), gyro biases in °/h, angles in arcsec; the keys of ``results.json``
say so (``accel_ug``, ``gyro_dph``, ``phi_arcsec``).

Assumptions stated in every report: the paper gives no IMU rate; we use 100 Hz and read its
noise figures as the per-sample standard deviation at that rate (so the mean of a 60 s stop
has a standard error of sigma / sqrt(6000)).

``--runs N`` repeats steps 1, 2 and 4 with N fresh noise draws of the whole pipeline (seeds
from ``SeedSequence(seed).spawn``), re-using the deterministic MuJoCo segments, and reports
the mean, the RMS error and the CRLB of every bias and the alignment factors over the runs.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from rrins_mj.core import paper
from rrins_mj.core.exceptions import ConfigurationError, RrinsError
from rrins_mj.core.frames import attitude_error
from rrins_mj.core.geometry import get_layout
from rrins_mj.core.paper import TAB2_GROUPS_DEG, TAB3_ESTIMATES_UG, TAB4_POSITIONS_DEG
from rrins_mj.core.progress import progress_bar
from rrins_mj.core.units import DPH
from rrins_mj.estimation import align, estimate_biases, registry
from rrins_mj.io.files import output_dir, write_text_atomic
from rrins_mj.io.scenario import Scenario, Stop
from rrins_mj.sim.simulate import apply_errors, simulate_ideal
from rrins_mj.studies.metrics import mean_noise, true_biases
from rrins_mj.studies.reproduce_claims import evaluate_claims
from rrins_mj.studies.reproduce_figures import write_figures
from rrins_mj.studies.reproduce_report import markdown_report
from rrins_mj.studies.reproduce_results import DEFAULT_MC_DRAWS, UG, assemble_results, report_g_unit

__all__ = [
    "paper_scenario", "alignment_scenario", "tab3_estimate", "reproduce", "dump_scenario",
]


# ---------------------------------------------------------------------------- scenarios
def paper_scenario(group: int = 3, *, dwell_s: float = 60.0, seed: int = 0,
                   imu_rate_hz: float = 100.0) -> Scenario:
    """The paper's simulation for one Tab. 2 group (docs/method.md §4).

    Parameters
    ----------
    group : {1, 2, 3}
        Tab. 2 group.
    dwell_s : float
        Data per position, s (paper: 60 s).
    seed : int
        Scenario seed.
    imu_rate_hz : float
        IMU output rate, Hz (our assumption: 100 Hz).
    """
    return Scenario.paper(group, dwell_s=dwell_s, seed=seed, imu_rate_hz=imu_rate_hz,
                          layout=get_layout(None))


def alignment_scenario(*, dwell_s: float = 60.0, seed: int = 0, imu_rate_hz: float = 100.0,
                       positions=TAB4_POSITIONS_DEG) -> Scenario:
    """One scenario that visits the Tab. 4 alignment positions, paper errors and Earth.

    Parameters
    ----------
    dwell_s : float
        Data per position, s.
    positions : sequence of (roll, pitch, heading), deg
        Default: the eight Tab. 4 positions.
    """
    stops = tuple(Stop(r, p, h, dwell_s=dwell_s, label=f"Tab. 4 position {i + 1}")
                  for i, (r, p, h) in enumerate(positions))
    return Scenario(stops=stops, seed=seed, imu_rate_hz=imu_rate_hz, layout=get_layout(None),
                    name="paper-tab4-alignment")


def _noise_free(errors):
    """The same sensor errors with the white noise switched off."""
    return dataclasses.replace(errors, accel_noise=np.zeros_like(errors.accel_noise),
                               gyro_noise=np.zeros_like(errors.gyro_noise))


# ---------------------------------------------------------------------------- estimation
def _estimate_all(sm, scenario, methods, noise):
    """{method: BiasEstimate or the error text} for one StopMeans."""
    out, notes = {}, {}
    for m in methods:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                out[m] = estimate_biases(sm, earth=scenario.earth, axes=scenario.layout.H,
                                         method=m, noise=noise)
            except RrinsError as exc:  # e.g. an unobservable pair for one method
                out[m] = f"{type(exc).__name__}: {exc}"
        if caught:
            notes[m] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    return out, notes


def _align_errors(sm, scenario, bias, sensors=None):
    """phi (P, 3) rad at every stop of ``sm`` (bias None = uncompensated).

    ``sensors`` None: body vectors from all sensors by least squares (H^+); otherwise the
    sensor subset (e.g. a 3-sensor combination, H_c^-1).
    """
    kw = {}
    if bias is not None:
        kw["bias"] = (np.asarray(bias.accel, float), np.asarray(bias.gyro, float))
    al = align(sm.accel, sm.gyro, earth=scenario.earth, axes=scenario.layout.H,
               sensors=sensors, **kw)
    return attitude_error(al.dcm, sm.dcm_true)


def _sensor_sets(layout, variants: bool) -> dict:
    """{"all": None} plus, with ``variants``, every 3-sensor combination ("123": (0, 1, 2))."""
    sets: dict[str, tuple[int, ...] | None] = {"all": None}
    if variants:
        for c in layout.combinations:
            sets["".join(str(i + 1) for i in c)] = tuple(int(i) for i in c)
    return sets


def tab3_estimate(group: int, g_unit: float = paper.GRAVITY_MPS2) -> SimpleNamespace:
    """The paper's published Tab. 3 estimates of a group as an object with .accel/.gyro (SI).

    Parameters
    ----------
    group : {1, 2, 3}
        Tab. 2 group.
    g_unit : float
        What 1 g is, m/s^2 (the paper: 9.8).
    """
    a, w = TAB3_ESTIMATES_UG[int(group)]
    return SimpleNamespace(accel=np.asarray(a) * UG * g_unit, gyro=np.asarray(w) * DPH,
                           method="tab3")


# ---------------------------------------------------------------------------- one run
def _run_once(ideals, align_ideal, rngs, methods, *, noise_free=False, variants=False):
    """Estimate in every group and align at every Tab. 4 position for one noise draw.

    Returns raw SI numbers: {"groups": {g: {"sm", "est", "truth", ...}}, "align": {"none":
    {sensors: phi}, "comp": {(group, method, sensors): phi}}}. With ``variants`` the
    alignment is also done with every 3-sensor combination and with the paper's published
    Tab. 3 estimates (source "tab3").
    """
    groups = {}
    for g, ideal in ideals.items():
        sc = ideal.scenario
        errors = _noise_free(sc.errors) if noise_free else None
        log = apply_errors(ideal, rngs[g], errors=errors)
        sm = log.stop_means()
        noise = mean_noise(sc.errors, sm.count, sc.layout.n)
        est, notes = _estimate_all(sm, sc, methods, noise)
        groups[g] = {"log": log, "sm": sm, "est": est, "notes": notes,
                     "truth": true_biases(sm, sc.errors), "noise": noise}
    al = None
    if align_ideal is not None:
        sc = align_ideal.scenario
        errors = _noise_free(sc.errors) if noise_free else None
        log = apply_errors(align_ideal, rngs["align"], errors=errors)
        sm = log.stop_means()
        sets = _sensor_sets(sc.layout, variants)
        none, comp = {}, {}
        for skey, sensors in sets.items():
            none[skey] = _align_errors(sm, sc, None, sensors)
            for g, gr in groups.items():
                sources = dict(gr["est"])
                if variants and g in TAB3_ESTIMATES_UG:
                    sources["tab3"] = tab3_estimate(g, report_g_unit(sc))
                for m, est in sources.items():
                    if not isinstance(est, str):
                        comp[(g, m, skey)] = _align_errors(sm, sc, est, sensors)
        al = {"log": log, "sm": sm, "none": none, "comp": comp, "sets": sets}
    return {"groups": groups, "align": al}


def _rngs_for(seed: int, runs: int, groups) -> list[dict]:
    """One independent generator per (run, group) and per run for the alignment stops."""
    children = np.random.SeedSequence(int(seed)).spawn(int(runs))
    out = []
    for child in children:
        sub = child.spawn(len(groups) + 1)
        d = {g: np.random.default_rng(sub[i]) for i, g in enumerate(groups)}
        d["align"] = np.random.default_rng(sub[-1])
        out.append(d)
    return out


# ---------------------------------------------------------------------------- main API
def reproduce(*, out=None, runs: int = 1, seed: int = 0, jobs: int | None = None,
              progress: bool = True, dwell_s: float = 60.0, imu_rate_hz: float = 100.0,
              groups=(1, 2, 3), methods=None, align_positions=TAB4_POSITIONS_DEG,
              figures: bool = True, write: bool = True,
              mc_draws: int = DEFAULT_MC_DRAWS) -> dict:
    """Reproduce the paper's simulation (Tab. 2-4) through the MuJoCo gimbal.

    Accelerometer biases are reported in µg (1 g = the scenario's gravity, 9.8 m/s^2 for the
    paper), gyro biases in °/h, alignment errors in arcsec.

    Parameters
    ----------
    out : path-like or None
        Output directory (created); default ``./rrins-results/<UTC timestamp>/``.
    runs : int
        Number of noise draws of the whole pipeline (>= 1). The first is the one tabulated;
        with ``runs > 1`` the report adds the mean, RMS error and CRLB of every bias and the
        alignment factors over the runs.
    seed : int
        Root seed (>= 0): run k, group g uses
        ``SeedSequence(seed).spawn(runs)[k].spawn(G + 1)[g]``; the Monte Carlo of the stop
        means of group g uses ``SeedSequence([MC_STREAM, seed, g])``. Same seed, same numbers.
    jobs : int or None
        Worker processes for the MuJoCo part (one per group and one for the alignment
        schedule); None or 1 = in this process.
    progress : bool
        Progress bars (stderr).
    dwell_s : float
        Data per position, s (paper: 60).
    imu_rate_hz : float
        IMU output rate, Hz (the paper states none; 100 Hz is our assumption).
    groups : sequence of int
        Tab. 2 groups to run.
    methods : sequence of str or None
        Estimators (names of :mod:`rrins_mj.estimation.registry`); None: every registered
        one, in registration order.
    align_positions : sequence of (roll, pitch, heading) deg or None
        Alignment test positions (default Tab. 4); None skips the alignment.
    figures : bool
        Write the PNG figures.
    write : bool
        Write results.json and report.md (False: only return the results).
    mc_draws : int
        Monte Carlo draws of the stop means per group (>= 0; default 5000). They decide
        whether a method's RMS error sits at the CRLB (:func:`bound_tolerance`) and give the
        share of draws behind the percentage claims; 0 switches it off and those claims read
        "untested". Cost: about 1 s per 5000 draws and group.

    Returns
    -------
    dict
        The content of ``results.json`` (every number with its unit in the key: ``_ug`` µg,
        ``_dph`` °/h, ``_arcsec`` arcsec, ``_s`` s; the scenarios as TOML-schema dictionaries;
        ``groups[g]["mc_stop_means"]`` the Monte Carlo), plus ``"out"`` (the directory, str)
        when written.

    Raises
    ------
    ConfigurationError
        ``runs < 1``, ``mc_draws < 0`` or an unknown group.
    """
    if int(runs) < 1:
        raise ConfigurationError(f"runs={runs!r} must be >= 1")
    if int(mc_draws) < 0:
        raise ConfigurationError(f"mc_draws={mc_draws!r} must be >= 0 (0: no Monte Carlo)")
    runs = int(runs)
    mc_draws = int(mc_draws)
    groups = tuple(int(g) for g in groups)
    methods = registry.names() if methods is None else tuple(methods)
    for m in methods:
        registry.get(m)          # an unknown name fails here, before any work
    for g in groups:
        if g not in TAB2_GROUPS_DEG:
            raise ConfigurationError(f"group {g!r} is not one of {sorted(TAB2_GROUPS_DEG)}")
    t_start = time.perf_counter()
    out_dir = None
    if write or figures:   # checked first: a bad --out fails before any work
        out_dir = output_dir(Path(out) if out is not None else Path("rrins-results") /
                             _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ"))
    scenarios = {g: paper_scenario(g, dwell_s=dwell_s, seed=seed, imu_rate_hz=imu_rate_hz)
                 for g in groups}
    al_sc = None
    if align_positions is not None and len(align_positions):
        al_sc = alignment_scenario(dwell_s=dwell_s, seed=seed, imu_rate_hz=imu_rate_hz,
                                   positions=align_positions)

    # ---- the MuJoCo part (deterministic): once per schedule
    todo = [(g, sc) for g, sc in scenarios.items()]
    if al_sc is not None:
        todo.append(("align", al_sc))
    t0 = time.perf_counter()
    ideals = _simulate_all(todo, jobs=jobs, progress=progress, simulate_ideal=simulate_ideal)
    t_physics = time.perf_counter() - t0
    align_ideal = ideals.pop("align", None)

    # ---- noise draws
    t0 = time.perf_counter()
    rng_sets = _rngs_for(seed, runs, groups)
    main = _run_once(ideals, align_ideal, rng_sets[0], methods, variants=True)
    clean = _run_once(ideals, align_ideal, _rngs_for(seed, 1, groups)[0], methods,
                      noise_free=True, variants=True)
    mc = [main]
    if runs > 1:
        it = progress_bar(range(1, runs), desc="noise draws", unit="run", enabled=progress)
        for k in it:
            r = _run_once(ideals, align_ideal, rng_sets[k], methods)
            for gr in r["groups"].values():  # keep the memory small
                gr.pop("log", None)
            if r["align"] is not None:
                r["align"].pop("log", None)
            mc.append(r)
    t_estimate = time.perf_counter() - t0

    t0 = time.perf_counter()
    results = assemble_results(scenarios, ideals, al_sc, main, clean, mc, methods, seed=seed,
                        runs=runs, dwell_s=dwell_s, imu_rate_hz=imu_rate_hz,
                        mc_draws=mc_draws)
    tassemble_results = time.perf_counter() - t0
    results["claims"] = evaluate_claims(results)
    results["meta"]["timing_s"] = {"physics": t_physics, "estimation_alignment": t_estimate,
                                   "monte_carlo_and_bounds": tassemble_results}

    if out_dir is not None:
        results["out"] = str(out_dir)
    if figures:
        t0 = time.perf_counter()
        logs = {g: main["groups"][g]["log"] for g in groups}
        al_log = main["align"]["log"] if main["align"] is not None else None
        results["figures"] = write_figures(results, out_dir, logs=logs, align_log=al_log)
        results["meta"]["timing_s"]["figures"] = time.perf_counter() - t0
    results["meta"]["wall_time_s"] = time.perf_counter() - t_start
    if write and out_dir is not None:   # out_dir: made above when writing
        write_text_atomic(out_dir / "results.json", json.dumps(results, indent=1, default=_json))
        write_text_atomic(out_dir / "report.md", markdown_report(results))
    return results


def _json(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return str(x)


def _simulate_one(item):
    key, sc = item

    return key, simulate_ideal(sc)


def _simulate_all(todo, *, jobs, progress, simulate_ideal):
    """{key: IdealRun} for every (key, scenario), optionally in worker processes."""
    if jobs is not None and int(jobs) > 1 and len(todo) > 1:

        with ProcessPoolExecutor(max_workers=min(int(jobs), len(todo))) as ex:
            return dict(ex.map(_simulate_one, todo))
    it = progress_bar(todo, desc="MuJoCo schedules", unit="schedule", enabled=progress)
    return {key: simulate_ideal(sc) for key, sc in it}


def dump_scenario(path, group: int = 3, *, seed: int = 0, dwell_s: float = 60.0,
                  imu_rate_hz: float = 100.0) -> Path:
    """Write the paper's scenario for a Tab. 2 group as TOML (Scenario.save_toml).

    The file is what ``rrins-mj simulate`` and ``rrins-mj montecarlo`` read
    (:func:`rrins_mj.io.scenario.load_scenario`).
    """
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    sc = paper_scenario(group, dwell_s=dwell_s, seed=seed, imu_rate_hz=imu_rate_hz)
    return sc.save_toml(path)
