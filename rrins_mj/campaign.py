"""Monte Carlo campaigns: one scenario, many runs with fresh sensor errors, in parallel.

How a campaign runs
-------------------
1. The deterministic part (the MuJoCo slews and the error-free dwells,
   :func:`rrins_mj.simulate.simulate_ideal`) is computed **once**, in the calling process, and
   shipped to every worker once (process-pool initializer, or ``Client.scatter`` on Dask),
   where it is cached for the whole campaign.
2. Run ``i`` draws every random number from ``numpy.random.SeedSequence(scenario.seed,
   spawn_key=(i,))``: exactly the ``i``-th child of ``SeedSequence(scenario.seed).spawn(...)``,
   i.e. :func:`rrins_mj.simulate.scenario_rng` with ``run=i``. A run's numbers therefore do not
   depend on the number of workers, on the order in which runs finish, on the total number of
   runs, or on whether the campaign was interrupted and resumed.
3. Each run applies the sensor errors (:func:`rrins_mj.simulate.apply_errors`) and is reduced
   to a flat dictionary of numbers by :func:`evaluate_run` (bias estimates of every method and
   their errors against the truth, the CRLB, alignment errors with and without compensation).
4. With ``out``, each finished run is appended at once as one JSON line to ``out/runs.jsonl``;
   ``out/campaign.json`` is the manifest (scenario, runs, seed, package version), so an
   interrupted campaign keeps what it finished and ``resume=True`` continues it. At the end
   ``out/summary.json`` (mean, std, RMS of every quantity, the CRLB beside each bias error and
   the RMS/CRLB ratio) and PNG plots are written.

Names of the per-run quantities (sensors 1..n, stops 1..K, as in reports)
-------------------------------------------------------------------------
``truth.accel_bias_ug.i``, ``truth.gyro_bias_dph.i``
    True total bias (mean over the dwells), micro-g (1 g = the scenario's Earth gravity) and
    deg/h.
``<method>.accel_bias_ug.i`` / ``.gyro_bias_dph.i``
    Estimate; ``<method>.accel_err_ug.i`` / ``.gyro_err_dph.i`` estimate minus truth;
    ``<method>.accel_std_ug.i`` / ``.gyro_std_dph.i`` the 1-sigma the estimator reports;
    ``<method>.unobservable`` 1 when the estimator raised
    :class:`~rrins_mj.exceptions.UnobservableScheduleError` (then ``<method>.message``);
    ``<method>.warned`` 1 when its observability check found the schedule near-singular;
    ``<method>.trusted`` 1 when the estimate passed its consistency check (converged, residuals
    consistent with the noise), with ``<method>.chi2`` and its p-value ``<method>.chi2_p``.
``crlb.accel_std_ug.i`` / ``crlb.gyro_std_dph.i``
    Square root of the CRLB diagonal (stop attitudes unknown) at the true stop attitudes,
    with the noise of each stop's mean = per-sample noise / sqrt(samples).
    ``crlb_encoder.*``: the same with encoder-known relative rotations, with the 1 arcsec
    encoder error the ``encoder`` method assumes (its bound as configured; the RMS/CRLB of
    the encoder method refers to it). ``crlb_encoder_exact.*``: with exact encoders, which
    is what the simulation has (MuJoCo joint angles): the encoder method can beat
    ``crlb_encoder`` (its data are better than it assumes) but not this one.
``align.<comp>.stop<k>.E_arcsec`` (``N``, ``U``)
    Analytic alignment error at stop k (``rrins_mj.estimation.align``, small angles of
    ``rrins_mj.frames.attitude_error``), arcsec, with ``<comp>`` = ``none`` (uncompensated)
    or a method name (compensated with that method's biases).
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import os
import re
import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exceptions import (
    ConfigurationError,
    InconsistentEstimateWarning,
    RrinsError,
    UnobservableScheduleError,
    UnobservableScheduleWarning,
)
from .fileio import write_text_atomic
from .plotting import save_figure, subplots
from .resources import package_version
from .units import ARCSEC, DPH

__all__ = ["CampaignResult", "evaluate_run", "register_montecarlo", "run_campaign",
           "run_rng", "summarize"]

RUNS_FILE = "runs.jsonl"
#: Largest campaign run_campaign accepts (records are kept in memory and in runs.jsonl).
MAX_RUNS = 10_000_000
MANIFEST_FILE = "campaign.json"
SUMMARY_FILE = "summary.json"
_ENU = ("E", "N", "U")


# ------------------------------------------------------------------------------- seeds
def run_rng(scenario, run: int) -> np.random.Generator:
    """The generator of run ``run`` of a campaign on ``scenario``.

    ``SeedSequence(scenario.seed, spawn_key=(run,))`` is the ``run``-th child of
    ``SeedSequence(scenario.seed).spawn(...)`` (the same stream as
    ``rrins_mj.simulate.scenario_rng(scenario, run=run)``) without spawning ``run + 1``
    children first, so it costs the same for run 0 and run 10**6.
    """
    if run < 0:
        raise ConfigurationError(f"run index must be >= 0, got {run}")
    return np.random.default_rng(np.random.SeedSequence(int(scenario.seed),
                                                        spawn_key=(int(run),)))


# ------------------------------------------------------------------------------- evaluation
def _ug(earth) -> float:
    """One micro-g in m/s^2 (1 g = the site gravity, as the scenario TOML's default)."""
    return 1e-6 * float(earth.gravity)


_CRLB_CACHE: dict = {}


def _crlb_std(dcm, earth, layout, noise, encoder):
    """sqrt(diag(bias_crlb)), cached: the bound is the same for every run of a campaign."""
    from .estimation import bias_crlb

    key = (dcm.tobytes(), noise[0].tobytes(), noise[1].tobytes(), layout.H.tobytes(),
           float(earth.latitude), float(earth.gravity), float(earth.rate), repr(encoder))
    std = _CRLB_CACHE.get(key)
    if std is None:
        P = bias_crlb(dcm, earth=earth, axes=layout, noise=noise, encoder=encoder)
        std = np.sqrt(np.clip(np.diag(P), 0.0, None))
        if len(_CRLB_CACHE) > 64:
            _CRLB_CACHE.clear()
        _CRLB_CACHE[key] = std
    return std


def _put_vec(values: dict, prefix: str, vec):
    for i, v in enumerate(np.asarray(vec, dtype=float)):
        values[f"{prefix}.{i + 1}"] = float(v)


def _align_errors(values, comps, sm, earth, layout):
    """Alignment error at every stop for every compensation, in one vectorised call.

    ``comps`` maps a name to the (accel, gyro) biases subtracted from the means (zeros for
    "none"). The means are compensated here and aligned as one (C K, n) stack; should that
    fail (one compensation so wrong that the means no longer look stationary), each
    compensation is aligned on its own so that the others are still reported.
    """
    from .estimation import align
    from .frames import attitude_error

    names = list(comps)
    K = sm.n_stops
    f = np.concatenate([sm.accel - comps[c][0] for c in names])
    w = np.concatenate([sm.gyro - comps[c][1] for c in names])
    true = np.concatenate([sm.dcm_true] * len(names))
    try:
        phi = attitude_error(align(f, w, earth=earth, axes=layout).dcm, true) / ARCSEC
        blocks = {c: phi[i * K:(i + 1) * K] for i, c in enumerate(names)}
    except RrinsError:
        blocks = {}
        for i, c in enumerate(names):
            sl = slice(i * K, (i + 1) * K)
            try:
                al = align(f[sl], w[sl], earth=earth, axes=layout)
            except RrinsError as exc:
                values[f"align.{c}.message"] = str(exc)
                continue
            blocks[c] = attitude_error(al.dcm, sm.dcm_true) / ARCSEC
    for c, phi_c in blocks.items():
        for k in range(K):
            for j, axis in enumerate(_ENU):
                values[f"align.{c}.stop{k + 1}.{axis}_arcsec"] = float(phi_c[k, j])


def evaluate_run(log, scenario, *, methods=None) -> dict:
    """Reduce one run to flat JSON numbers (names in the module docstring).

    Parameters
    ----------
    log : ImuLog
        The run (with the true biases in its metadata or arrays).
    scenario : Scenario
        The scenario it came from (Earth, layout, per-sample noise).
    methods : sequence of str, optional
        Estimators to evaluate (default every one in ``rrins_mj.estimation.METHODS``).

    Returns
    -------
    dict
        ``name -> float`` (plus ``<method>.message`` strings when a method failed).
        Accelerometer quantities in micro-g, gyro quantities in deg/h, angles in arcsec.
    """
    from .estimation import METHODS, estimate_biases

    earth, layout = scenario.earth, scenario.layout
    n = layout.n
    ug = _ug(earth)
    sm = log.stop_means()
    if "accel_bias_true" not in sm.meta or "gyro_bias_true" not in sm.meta:
        raise ConfigurationError("evaluate_run needs a simulated log that carries the true "
                                 "biases (ImuLog from rrins_mj.simulate); for a recorded log "
                                 "use rrins_mj.estimation.estimate_biases directly")
    values: dict = {}
    truth_a = np.asarray(sm.meta["accel_bias_true"], dtype=float).mean(axis=0)
    truth_g = np.asarray(sm.meta["gyro_bias_true"], dtype=float).mean(axis=0)
    _put_vec(values, "truth.accel_bias_ug", truth_a / ug)
    _put_vec(values, "truth.gyro_bias_dph", truth_g / DPH)

    # CRLB at the true attitudes; the noise of a stop's mean from the per-sample noise.
    sqrt_n = np.sqrt(np.asarray(sm.count, dtype=float))[:, None]
    errors = scenario.errors
    noise = (np.broadcast_to(np.asarray(errors.accel_noise, float), (n,)) / sqrt_n,
             np.broadcast_to(np.asarray(errors.gyro_noise, float), (n,)) / sqrt_n)
    dcm_true = np.asarray(sm.dcm_true, dtype=float)
    methods = tuple(METHODS if methods is None else methods)
    bounds = {"crlb": None}
    if "encoder" in methods:
        from .estimation.observability import EncoderModel

        bounds["crlb_encoder"] = _encoder_spec(sm)
        bounds["crlb_encoder_exact"] = EncoderModel(sigma=0.0)
    for name, enc in bounds.items():
        try:
            std = _crlb_std(dcm_true, earth, layout, noise, enc)
        except RrinsError as exc:
            values[f"{name}.message"] = str(exc)
            continue
        _put_vec(values, f"{name}.accel_std_ug", std[:n] / ug)
        _put_vec(values, f"{name}.gyro_std_dph", std[n:] / DPH)

    zeros = np.zeros(n)
    comps = {"none": (zeros, zeros)}
    for m in methods:
        try:
            with warnings.catch_warnings():
                # near-singular schedules and failed consistency checks warn once per run;
                # the values below record them
                warnings.simplefilter("ignore", UnobservableScheduleWarning)
                warnings.simplefilter("ignore", InconsistentEstimateWarning)
                est = estimate_biases(sm, earth=earth, axes=layout, method=m)
        except UnobservableScheduleError as exc:
            values[f"{m}.unobservable"] = 1.0
            values[f"{m}.message"] = str(exc)
            continue
        except RrinsError as exc:  # method does not apply (layout, missing encoders...)
            values[f"{m}.message"] = f"{type(exc).__name__}: {exc}"
            continue
        values[f"{m}.unobservable"] = 0.0
        report = getattr(est, "observability", None)
        values[f"{m}.warned"] = float(getattr(report, "status", "ok") == "warn")
        values[f"{m}.trusted"] = float(est.trusted)
        if est.consistency is not None and est.consistency.p_value is not None:
            values[f"{m}.chi2"] = float(est.consistency.chi2)
            values[f"{m}.chi2_p"] = float(est.consistency.p_value)
        a, g = np.asarray(est.accel, float), np.asarray(est.gyro, float)
        _put_vec(values, f"{m}.accel_bias_ug", a / ug)
        _put_vec(values, f"{m}.gyro_bias_dph", g / DPH)
        _put_vec(values, f"{m}.accel_err_ug", (a - truth_a) / ug)
        _put_vec(values, f"{m}.gyro_err_dph", (g - truth_g) / DPH)
        if est.covariance is not None:
            s = np.sqrt(np.clip(np.diag(np.asarray(est.covariance, float)), 0.0, None))
            _put_vec(values, f"{m}.accel_std_ug", s[:n] / ug)
            _put_vec(values, f"{m}.gyro_std_dph", s[n:] / DPH)
        comps[m] = (a, g)
    _align_errors(values, comps, sm, earth, layout)
    return values


def _encoder_spec(sm):
    """The encoder error model of the ``encoder`` method's bound: the estimator's default
    (:class:`~rrins_mj.estimation.observability.EncoderModel`, 1 arcsec per axis), which is
    what ``estimate_biases(method="encoder")`` assumes when given a StopMeans."""
    from .estimation.observability import EncoderModel

    return EncoderModel()


# ------------------------------------------------------------------------------- workers
class _Broadcast:
    """A stride-0 (stationary) array in transit: one row and the full shape."""

    def __init__(self, row, shape):
        self.row, self.shape = row, tuple(shape)

    def restore(self):
        return np.broadcast_to(self.row, self.shape)


class _PackedSegment:
    """A Segment in transit: its attributes, stationary arrays packed as one row each."""

    def __init__(self, seg):
        self.cls = type(seg)
        self.attrs = {k: _Broadcast(np.array(v[0]), v.shape)
                      if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] > 1
                      and v.strides[0] == 0 else v for k, v in vars(seg).items()}

    def restore(self):
        obj = object.__new__(self.cls)  # the attributes were validated when first built
        obj.__dict__.update({k: v.restore() if isinstance(v, _Broadcast) else v
                             for k, v in self.attrs.items()})
        return obj


def _ship(ideal) -> bytes:
    """Serialise an IdealRun for the workers.

    Stationary dwells are ``np.broadcast_to`` views; plain pickling would materialise them,
    and numpy then sums the per-stop means in a different order (last-bit differences that
    the iterative estimators carry to ~1e-9 relative). Packing them as one row and
    re-broadcasting on arrival, and sending every run (in-process ones too) through the same
    round trip, gives every worker the same memory layout and so bit-identical results.
    """
    import dataclasses
    import pickle

    segs = tuple((k, _PackedSegment(seg) if hasattr(seg, "__dict__") else seg)
                 for k, seg in ideal.segments)
    return pickle.dumps(dataclasses.replace(ideal, segments=segs),
                        protocol=pickle.HIGHEST_PROTOCOL)


_UNSHIPPED: dict = {}


def _unship(blob: bytes, digest: str | None = None):
    """The IdealRun of :func:`_ship` (cached per process by ``digest``)."""
    import dataclasses
    import pickle

    if digest is not None and digest in _UNSHIPPED:
        return _UNSHIPPED[digest]
    packed = pickle.loads(blob)
    segs = tuple((k, seg.restore() if isinstance(seg, _PackedSegment) else seg)
                 for k, seg in packed.segments)
    ideal = dataclasses.replace(packed, segments=segs)
    if digest is not None:
        _UNSHIPPED.clear()  # one campaign per process at a time
        _UNSHIPPED[digest] = ideal
    return ideal


_WORKER: dict = {"ideal": None, "evaluate": None}


def _init_worker(blob: bytes, evaluate, parent_pid: int | None = None):
    """Process-pool initializer: unpack and cache the campaign's ideal run and evaluator.

    A worker ignores Ctrl-C (the campaign process handles it and stops the pool) and exits
    by itself when the campaign process is gone (killed, even by SIGKILL), so nothing is
    left running.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_pid is not None:
        _exit_with_parent(parent_pid)
    _WORKER["ideal"] = _unship(blob)
    _WORKER["evaluate"] = evaluate


def _exit_with_parent(pid: int, period_s: float = 0.5) -> None:
    """End this process when process ``pid`` no longer exists (checked every ``period_s``)."""
    import threading

    stat = Path(f"/proc/{pid}/stat")

    def gone() -> bool:
        try:
            os.kill(pid, 0)
        except (ProcessLookupError, PermissionError):  # gone, or the pid reused by another
            return True
        try:   # dead but not yet reaped (a zombie) counts as gone
            return stat.read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
        except (OSError, IndexError):
            return False

    def watch():
        while not gone():
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _one_run(ideal, index: int, evaluate) -> dict:
    from .simulate import apply_errors

    t0, c0 = time.perf_counter(), time.process_time()
    log = apply_errors(ideal, run_rng(ideal.scenario, index))
    values = evaluate(log, ideal.scenario)
    # JSON has no inf/nan (an unobservable direction has an infinite bound): store null
    values = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
              for k, v in values.items()}
    return {"run": int(index), "values": values, "elapsed_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0}


def _pool_run(index: int) -> dict:
    if _WORKER["ideal"] is None:  # pragma: no cover - initializer always runs first
        raise ConfigurationError("campaign worker started without its ideal run")
    return _one_run(_WORKER["ideal"], index, _WORKER["evaluate"])


def _dask_run(index: int, blob: bytes, digest: str, evaluate) -> dict:
    return _one_run(_unship(blob, digest), index, evaluate)


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    # never fork: MuJoCo / GL state is not fork-safe
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


# ------------------------------------------------------------------------------- files
def _canonical(obj):
    from .scenario import canonical_dict

    return canonical_dict(obj)


def _evaluate_name(evaluate) -> str:
    return f"{getattr(evaluate, '__module__', '?')}.{getattr(evaluate, '__qualname__', '?')}"


def _manifest(scenario, runs, evaluate) -> dict:
    return {"package": "rrins-mj", "version": package_version(), "scenario": scenario.to_dict(),
            "runs": int(runs), "seed": int(scenario.seed), "evaluate": _evaluate_name(evaluate),
            "seeding": "run i: numpy SeedSequence(seed, spawn_key=(i,)) = "
                       "SeedSequence(seed).spawn(...)[i]",
            "units": {"accel": "micro-g (1 g = earth gravity)", "gyro": "deg/h",
                      "angles": "arcsec"}}


def _no_constant(name):
    raise ValueError(f"{name} is not valid JSON")


def _read_runs(path: Path) -> dict[int, dict]:
    """Records of ``runs.jsonl`` by run index.

    A line that is not a valid record (a torn write, a corruption) costs only that run: it
    is moved to ``runs.jsonl.bad`` (kept for inspection, with its line number), a warning
    names it, and the campaign redoes that run on resume. Every valid line is kept, before
    and after the bad one.
    """
    records: dict[int, dict] = {}
    if not path.exists():
        return records
    good, bad = [], []
    with path.open("rb") as fh:
        lines = fh.readlines()
    torn = bool(lines) and not lines[-1].endswith(b"\n")
    if torn:   # the write of the last run was cut short (a kill): that run is redone
        lines = lines[:-1]
    for lineno, raw in enumerate(lines, start=1):
        try:
            rec = json.loads(raw, parse_constant=_no_constant)
            idx = int(rec["run"])
            if idx < 0 or not isinstance(rec["values"], dict):
                raise ValueError("not a run record")
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            bad.append((lineno, raw))
            continue
        records[idx] = rec
        good.append(raw)
    if torn and not bad:
        from .fileio import write_bytes_atomic

        write_bytes_atomic(path, b"".join(good))
    if bad:
        with (path.parent / (path.name + ".bad")).open("ab") as fh:
            for lineno, raw in bad:
                fh.write(f"# line {lineno}: ".encode() + raw.rstrip(b"\n") + b"\n")
        from .fileio import write_bytes_atomic

        write_bytes_atomic(path, b"".join(good))
        lines = ", ".join(str(n) for n, _ in bad[:10]) + (" ..." if len(bad) > 10 else "")
        warnings.warn(f"{path}: {len(bad)} line(s) were not valid run records (line {lines}); "
                      f"moved to {path.name}.bad, their runs will be redone; the other "
                      f"{len(good)} runs are kept", RuntimeWarning, stacklevel=3)
    return records


def _diff_keys(a: dict, b: dict, prefix="") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            out.append(prefix + k)
        elif isinstance(a[k], dict) and isinstance(b[k], dict):
            out += _diff_keys(a[k], b[k], prefix + k + ".")
        elif a[k] != b[k]:
            out.append(prefix + k)
    return out


def _prepare_out(out: Path, scenario, runs, evaluate, resume: bool) -> dict[int, dict]:
    out.mkdir(parents=True, exist_ok=True)
    man_path, runs_path = out / MANIFEST_FILE, out / RUNS_FILE
    manifest = _manifest(scenario, runs, evaluate)
    done: dict[int, dict] = {}
    if man_path.exists() or runs_path.exists():
        if not resume:
            raise ConfigurationError(
                f"{out} already holds a campaign ({MANIFEST_FILE}/{RUNS_FILE}); pass "
                "resume=True (--resume) to continue it, or choose another output directory")
        if not man_path.exists():
            raise ConfigurationError(f"{runs_path} exists but {man_path} is missing: cannot "
                                     "check it is the same campaign; use a new directory")
        try:
            old = json.loads(man_path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise ConfigurationError(f"cannot read {man_path}: {exc}") from None
        if not isinstance(old, dict) or not isinstance(old.get("scenario", {}), dict):
            raise ConfigurationError(f"{man_path} is not a campaign manifest; resume needs the "
                                     "campaign.json rrins-mj wrote, or use a new directory")
        diff = _diff_keys(_canonical(old.get("scenario", {})), _canonical(manifest["scenario"]))
        if diff:
            raise ConfigurationError(
                f"cannot resume the campaign in {out}: its scenario differs from this one in "
                f"{', '.join(diff[:6])}{' ...' if len(diff) > 6 else ''}; resume with the "
                f"same scenario (saved in {man_path}) or use another output directory")
        if old.get("evaluate", manifest["evaluate"]) != manifest["evaluate"]:
            raise ConfigurationError(
                f"cannot resume the campaign in {out}: it was evaluated with "
                f"{old.get('evaluate')}, not {manifest['evaluate']}")
        done = _read_runs(runs_path)
        manifest["runs"] = max(int(runs), int(old.get("runs", 0)))
        manifest["created"] = old.get("created")
    manifest.setdefault("created", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    manifest["updated"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    if manifest.get("created") is None:
        manifest["created"] = manifest["updated"]
    write_text_atomic(man_path, json.dumps(manifest, indent=2))
    return done


# ------------------------------------------------------------------------------- summary
def _crlb_key(name: str) -> str | None:
    """``<method>.accel_err_ug.i`` -> ``crlb.accel_std_ug.i`` (``crlb_encoder`` for encoder)."""
    parts = name.split(".")
    if len(parts) != 3 or parts[1] not in ("accel_err_ug", "gyro_err_dph"):
        return None
    kind = "accel_std_ug" if parts[1].startswith("accel") else "gyro_std_dph"
    bound = "crlb_encoder" if parts[0] == "encoder" else "crlb"
    return f"{bound}.{kind}.{parts[2]}"


def summarize(values: dict[str, np.ndarray]) -> dict:
    """Statistics of every numeric quantity over the runs.

    Parameters
    ----------
    values : dict of str -> ndarray, shape (runs,)
        NaN where a run lacks the quantity.

    Returns
    -------
    dict
        ``name -> {n, mean, std (ddof=1), rms, min, max}``; for bias errors also ``crlb``
        (the bound's 1-sigma) and ``rms_over_crlb``; for the encoder method also
        ``crlb_exact_encoders`` and ``rms_over_crlb_exact_encoders``.
    """
    stats = {}
    for name, x in values.items():
        x = np.asarray(x, dtype=float)
        x = x[np.isfinite(x)]
        if x.size == 0:
            continue
        stats[name] = {
            "n": int(x.size), "mean": float(x.mean()),
            "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
            "rms": float(np.sqrt(np.mean(x * x))), "min": float(x.min()), "max": float(x.max()),
        }
    for name, s in stats.items():
        ck = _crlb_key(name)
        if ck is not None and ck in stats:
            crlb = stats[ck]["mean"]
            s["crlb"] = crlb
            s["rms_over_crlb"] = s["rms"] / crlb if crlb > 0 else None
        if ck is not None and ck.startswith("crlb_encoder."):
            ex = ck.replace("crlb_encoder.", "crlb_encoder_exact.", 1)
            if ex in stats and stats[ex]["mean"] > 0:
                s["crlb_exact_encoders"] = stats[ex]["mean"]
                s["rms_over_crlb_exact_encoders"] = s["rms"] / stats[ex]["mean"]
    return stats


def _value_arrays(records: list[dict]) -> dict[str, np.ndarray]:
    keys: dict[str, None] = {}
    for r in records:
        for k, v in r["values"].items():
            if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)):
                keys.setdefault(k, None)
    out = {}
    for k in keys:
        out[k] = np.array([float(r["values"].get(k, math.nan))
                           if isinstance(r["values"].get(k), (int, float)) else math.nan
                           for r in records])
    return out


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Attributes
    ----------
    scenario : Scenario
    runs : int
        Runs requested (indices ``0 .. runs-1``).
    records : list of dict
        One per run, sorted by index: ``{"run", "values", "elapsed_s", "cpu_s"}`` (wall and
        CPU time of the run in its worker, s).
    values : dict of str -> ndarray, shape (runs,)
        Every numeric quantity by run (NaN where a run lacks it or it is not finite, e.g.
        the infinite bound of an unobservable direction, stored as JSON null).
    summary : dict
        :func:`summarize` of ``values``.
    out : Path or None
        Output directory.
    wall_s, ideal_s : float
        Wall time of the campaign and of its deterministic physics, s.
    resumed : int
        Runs taken over from an earlier, interrupted campaign.
    plots : list of Path
    """

    scenario: object
    runs: int
    records: list
    values: dict
    summary: dict
    out: Path | None = None
    wall_s: float = 0.0
    ideal_s: float = 0.0
    resumed: int = 0
    plots: list = field(default_factory=list)

    def run_values(self, run: int) -> dict:
        """The flat dictionary :func:`evaluate_run` returned for run ``run``."""
        for r in self.records:
            if r["run"] == run:
                return r["values"]
        raise KeyError(run)

    def methods(self) -> list[str]:
        """Estimators that appear in the results (in ``METHODS`` order)."""
        return _methods_in(self.values)

    def table(self) -> str:
        """The summary as text: bias errors with the CRLB, then alignment RMS."""
        return format_summary(self.summary, n_runs=len(self.records), scenario=self.scenario)

    def to_dict(self) -> dict:
        return {"runs": self.runs, "completed": len(self.records), "resumed": self.resumed,
                "wall_s": self.wall_s, "ideal_s": self.ideal_s, "seed": int(self.scenario.seed),
                "scenario": self.scenario.to_dict(), "version": package_version(),
                "summary": self.summary}


def _methods_in(keys) -> list[str]:
    from .estimation import METHODS

    found = {k.split(".")[0] for k in keys
             if k.endswith(".accel_err_ug.1") or k.endswith(".unobservable")}
    order = {m: i for i, m in enumerate(METHODS)}
    return sorted(found, key=lambda m: (order.get(m, len(order)), m))


def format_summary(summary: dict, *, n_runs: int | None = None, scenario=None) -> str:
    """Text tables of a campaign summary (see :meth:`CampaignResult.table`)."""
    lines = []
    head = "Monte Carlo"
    if scenario is not None:
        head += f" {scenario.name}: seed {scenario.seed}"
    if n_runs is not None:
        head += f", {n_runs} runs"
    lines.append(head)
    methods = _methods_in(summary)
    unobs = {m: summary.get(f"{m}.unobservable", {}).get("mean", 0.0) for m in methods}
    lines.append("Bias errors (estimate - truth): accel in micro-g, gyro in deg/h; "
                 "CRLB = 1-sigma bound")
    lines.append(f"  {'method':<8} {'sensor':<7} {'mean':>11} {'std':>11} {'RMS':>11} "
                 f"{'CRLB':>11} {'RMS/CRLB':>9}")
    for m in methods:
        for kind, label in (("accel_err_ug", "accel"), ("gyro_err_dph", "gyro")):
            i = 1
            while f"{m}.{kind}.{i}" in summary:
                s = summary[f"{m}.{kind}.{i}"]
                spec = ".4f" if kind.startswith("accel") else ".3e"
                crlb = s.get("crlb")
                ratio = s.get("rms_over_crlb")
                lines.append(
                    f"  {m:<8} {label + str(i):<7} {s['mean']:>+11{spec}} {s['std']:>11{spec}} "
                    f"{s['rms']:>11{spec}} "
                    f"{(format(crlb, spec) if crlb is not None else '-'):>11} "
                    f"{(format(ratio, '.3f') if ratio is not None else '-'):>9}")
                i += 1
        if unobs.get(m):
            lines.append(f"  {m:<8} unobservable in {100 * unobs[m]:.1f} % of the runs")
        if m == "encoder" and f"{m}.accel_err_ug.1" in summary:
            lines.append("  (encoder: CRLB with the 1 arcsec encoder error it assumes; the "
                         "simulated encoders are exact, see crlb_encoder_exact in summary.json)")
    comps = ["none"] + methods
    stops = sorted({int(k.split(".")[2][4:]) for k in summary
                    if k.startswith("align.") and k.count(".") == 3})
    if stops:
        lines.append("Alignment error RMS, arcsec (phi_E, phi_N, phi_U), per stop and "
                     "compensation")
        lines.append(f"  {'stop':>4} {'compensation':<12} {'E':>11} {'N':>11} {'U':>11}")
        for k in stops:
            for c in comps:
                row = [summary.get(f"align.{c}.stop{k}.{a}_arcsec", {}).get("rms")
                       for a in _ENU]
                if all(v is None for v in row):
                    continue
                cells = " ".join(f"{v:>11.4f}" if v is not None else f"{'-':>11}" for v in row)
                lines.append(f"  {k:>4} {c:<12} {cells}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------- plots
def _figure_legend(fig, ax):
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 8), fontsize=8,
                   frameon=False)


def write_plots(result: CampaignResult, out: Path) -> list[Path]:
    """PNG figures of a campaign: bias-error histograms with the CRLB, RMS vs CRLB,
    alignment RMS. Returns the paths written."""

    out = Path(out)
    methods = result.methods()
    n = result.scenario.layout.n
    vals, summ = result.values, result.summary
    paths = []
    colors = {m: f"C{i}" for i, m in enumerate(methods)}
    # (error key, bound key, title, plot unit, factor from the stored unit to the plot unit)
    kinds = (("accel_err_ug", "accel_std_ug", "accelerometer", "µg", 1.0),
             ("gyro_err_dph", "gyro_std_dph", "gyro", "10⁻³ °/h", 1e3))
    n_runs = len(result.records)
    if methods:
        # 1. histograms per sensor, every method overlaid, CRLB marked
        fig, axes = subplots(2, n, figsize=(3.2 * n, 6.4), squeeze=False)
        for row, (kind, skind, title, unit, fac) in enumerate(kinds):
            for i in range(n):
                ax = axes[row, i]
                data = [None if vals.get(f"{m}.{kind}.{i + 1}") is None
                        else fac * vals[f"{m}.{kind}.{i + 1}"] for m in methods]
                finite = [d[np.isfinite(d)] for d in data if d is not None]
                allv = np.concatenate(finite) if finite else np.zeros(0)
                if allv.size:
                    lo, hi = np.percentile(allv, [0.5, 99.5])
                    crlb = fac * summ.get(f"crlb.{skind}.{i + 1}", {}).get("mean", 0.0)
                    span = max(hi - lo, 4 * crlb, 1e-30)
                    bins = np.linspace(min(lo, -2 * crlb) - 0.05 * span,
                                       max(hi, 2 * crlb) + 0.05 * span, 31)
                    for m, d in zip(methods, data, strict=True):
                        if d is None:
                            continue
                        d = d[np.isfinite(d)]
                        ax.hist(np.clip(d, bins[0], bins[-1]), bins=bins, histtype="step",
                                lw=1.4, color=colors[m], label=m)
                    for bname, style, blabel in (
                            ("crlb", "--", "±1σ CRLB"),
                            ("crlb_encoder", ":", "±1σ CRLB, encoders 1″"),
                            ("crlb_encoder_exact", "-.", "±1σ CRLB, exact encoders")):
                        c = summ.get(f"{bname}.{skind}.{i + 1}", {}).get("mean")
                        if c is not None and np.isfinite(c):
                            c = fac * c
                            for sgn in (-1, 1):
                                ax.axvline(sgn * c, color="k", ls=style, lw=1,
                                           label=blabel if sgn > 0 else None)
                ax.set_title(f"{title} {i + 1}")
                ax.set_xlabel(f"bias error ({unit})")
                ax.set_ylabel("runs")
                ax.grid(alpha=0.3)
        _figure_legend(fig, axes[0, 0])
        fig.suptitle(f"{result.scenario.name}: bias estimation errors, {n_runs} runs")
        fig.tight_layout(rect=(0, 0.06, 1, 1))
        p = out / "bias_error_hist.png"
        save_figure(fig, p, dpi=110)
        paths.append(p)

        # 2. mean +- std of the error per sensor and method, CRLB band
        fig, axes = subplots(1, 2, figsize=(11, 4.2), squeeze=False)
        x = np.arange(1, n + 1)
        width = 0.8 / max(len(methods), 1)
        for col, (kind, skind, title, unit, fac) in enumerate(kinds):
            ax = axes[0, col]
            crlb = fac * np.array([summ.get(f"crlb.{skind}.{i}", {}).get("mean", np.nan)
                                   for i in x])
            ax.bar(x, 2 * crlb, bottom=-crlb, width=0.9, color="0.85", label="±1σ CRLB")
            for j, m in enumerate(methods):
                mean = fac * np.array([summ.get(f"{m}.{kind}.{i}", {}).get("mean", np.nan)
                                       for i in x])
                std = fac * np.array([summ.get(f"{m}.{kind}.{i}", {}).get("std", np.nan)
                                      for i in x])
                ax.errorbar(x - 0.4 + width * (j + 0.5), mean, yerr=std, fmt="o", ms=4,
                            capsize=3, color=colors[m], label=f"{m} (mean ± std)")
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xticks(x, [str(i) for i in x])
            ax.set_xlabel(f"{title} (sensor number)")
            ax.set_ylabel(f"bias error ({unit})")
            ax.set_title(f"{title} bias error over {n_runs} runs")
            ax.grid(alpha=0.3, axis="y")
        _figure_legend(fig, axes[0, 0])
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        p = out / "bias_error_summary.png"
        save_figure(fig, p, dpi=110)
        paths.append(p)

    # 3. alignment RMS per stop, with and without compensation
    stops = sorted({int(k.split(".")[2][4:]) for k in summ
                    if k.startswith("align.") and k.count(".") == 3})
    if stops:
        comps = ["none"] + methods
        fig, axes = subplots(1, 3, figsize=(13, 4.2), squeeze=False)
        width = 0.8 / len(comps)
        for j, a in enumerate(_ENU):
            ax = axes[0, j]
            for ci, c in enumerate(comps):
                rms = np.array([summ.get(f"align.{c}.stop{k}.{a}_arcsec", {}).get("rms",
                                                                                  np.nan)
                                for k in stops])
                ax.bar(np.array(stops) - 0.4 + width * (ci + 0.5), rms, width=width,
                       color="0.5" if c == "none" else colors.get(c),
                       label="uncompensated" if c == "none" else f"compensated: {c}")
            ax.set_yscale("log")
            ax.set_xticks(stops, [str(k) for k in stops])
            ax.set_xlabel("stop")
            ax.set_ylabel(f"RMS φ_{a} (arcsec)")
            ax.set_title(f"alignment error φ_{a}")
            ax.grid(alpha=0.3, axis="y", which="both")
        _figure_legend(fig, axes[0, 0])
        fig.suptitle(f"{result.scenario.name}: alignment error RMS over {n_runs} runs")
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        p = out / "alignment_rms.png"
        save_figure(fig, p, dpi=110)
        paths.append(p)
    return paths


# ------------------------------------------------------------------------------- campaign
def _dask_client(dask):
    try:
        import distributed
    except ImportError:
        raise ConfigurationError(
            "--dask needs the optional dependency dask[distributed]: "
            "pip install 'rrins-mj[dist]' (or pip install 'dask[distributed]')") from None
    if isinstance(dask, distributed.Client):
        return dask, False
    if not isinstance(dask, str) or not re.fullmatch(r"[a-z]+://\S+:\d+", dask.strip()):
        raise ConfigurationError(f"--dask {dask!r} is not a scheduler address; give "
                                 "PROTOCOL://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    try:
        return distributed.Client(dask.strip(), timeout="20s"), True
    except (OSError, ValueError, TypeError) as exc:
        raise ConfigurationError(f"cannot connect to the Dask scheduler at {dask!r}: "
                                 f"{' '.join(str(exc).split())}; check the address "
                                 "(tcp://host:8786) and that the scheduler runs") from None


def run_campaign(scenario, runs: int, *, jobs: int | None = None, out=None,
                 resume: bool = False, dask=None, progress: bool = True,
                 evaluate: Callable = evaluate_run, ideal=None,
                 plots: bool = True) -> CampaignResult:
    """Monte Carlo campaign: ``runs`` runs of ``scenario`` with fresh sensor errors.

    Parameters
    ----------
    scenario : Scenario or path
        What to simulate (a path is read with :func:`rrins_mj.scenario.load_scenario`);
        ``scenario.seed`` is the campaign seed.
    runs : int
        Number of runs (indices 0 .. runs-1; run i's draws come from :func:`run_rng`).
    jobs : int, optional
        Local worker processes (default ``os.cpu_count()``); 1 runs in this process.
    out : path, optional
        Directory for ``campaign.json``, ``runs.jsonl`` (appended per finished run),
        ``summary.json`` and the PNG plots; None keeps everything in memory.
    resume : bool
        Continue the campaign in ``out``: completed indices are skipped. Refused (
        :class:`~rrins_mj.exceptions.ConfigurationError`) if ``out`` holds a different
        scenario. Without ``resume`` an existing campaign in ``out`` is an error.
    dask : str or distributed.Client, optional
        Run on a Dask cluster (``"tcp://host:8786"``) instead of local processes
        (needs the ``[dist]`` extra).
    progress : bool
        tqdm progress bar.
    evaluate : callable ``(ImuLog, Scenario) -> dict``
        Per-run reduction (default :func:`evaluate_run`); must be importable by name in the
        workers (a module-level function).
    ideal : IdealRun, optional
        The deterministic physics, when already computed (else
        :func:`rrins_mj.simulate.simulate_ideal` is called once here).
    plots : bool
        Write PNG plots into ``out``.

    Returns
    -------
    CampaignResult
    """
    from .scenario import as_scenario

    scenario = as_scenario(scenario)
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ConfigurationError(f"runs must be a positive integer, got {runs!r}")
    if runs > MAX_RUNS:
        raise ConfigurationError(f"runs = {runs} is more than {MAX_RUNS:,} (every run's record "
                                 "is kept in memory and on disk): split the campaign into "
                                 "several --out directories")
    runs = int(runs)
    if jobs is None:
        jobs = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise ConfigurationError(f"jobs must be a positive integer, got {jobs!r}")
    t_start = time.perf_counter()
    client_owned = None
    if dask is not None:   # connect first: a bad address fails before any work or file
        dask, client_owned = _dask_client(dask)
    try:
        return _run_locked(scenario, runs, jobs, out, resume, dask, progress, evaluate, ideal,
                           plots, t_start)
    finally:
        if client_owned:
            dask.close()


def _run_locked(scenario, runs, jobs, out, resume, dask, progress, evaluate, ideal, plots,
                t_start) -> CampaignResult:
    out = None if out is None else Path(out)
    done: dict[int, dict] = {}
    lock = None
    if out is not None:
        lock = _lock(out)
        try:
            done = _prepare_out(out, scenario, runs, evaluate, resume)
        except BaseException:
            lock.close()
            raise
    try:
        return _campaign(scenario, runs, jobs, out, done, dask, progress, evaluate, ideal,
                         plots, t_start)
    finally:
        if lock is not None:
            lock.close()


class _DirectoryLock:
    """``out/.lock`` held (flock) for a campaign and removed when it ends.

    Two campaigns must not append to one ``runs.jsonl``. The lock file is deleted while it
    is still held, and a process that locked a file that has meanwhile been deleted (the
    path now names another inode) tries again, so removing it opens no race.
    """

    def __init__(self, out: Path):
        self.path = out / ".lock"
        out.mkdir(parents=True, exist_ok=True)
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            self._fh = None
            return
        while True:
            fh = self.path.open("a")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                raise ConfigurationError(
                    f"another campaign is running in {out} (its lock {self.path} is held); "
                    "wait for it to finish or use another output directory") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fh.fileno()).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fh = fh
                return
            fh.close()

    def close(self) -> None:
        if getattr(self, "_fh", None) is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            self._fh.close()
            self._fh = None


def _lock(out: Path) -> _DirectoryLock:
    """Hold ``out/.lock`` for the campaign (see :class:`_DirectoryLock`)."""
    return _DirectoryLock(out)


def _campaign(scenario, runs, jobs, out, done, dask, progress, evaluate, ideal, plots,
              t_start) -> CampaignResult:
    from .simulate import simulate_ideal

    todo = [i for i in range(runs) if i not in done]
    resumed = sum(1 for i in done if i < runs)

    t0 = time.perf_counter()
    if todo and ideal is None:
        ideal = simulate_ideal(scenario)
    ideal_s = time.perf_counter() - t0
    blob = _ship(ideal) if todo else None

    records = {i: r for i, r in done.items() if i < runs}
    fh = (out / RUNS_FILE).open("a") if out is not None else contextlib.nullcontext()
    from tqdm.auto import tqdm

    bar = tqdm(total=runs, initial=resumed, desc=f"montecarlo {scenario.name}", unit="run",
               disable=not progress, dynamic_ncols=True)

    def finished(rec):
        records[rec["run"]] = rec
        if out is not None:
            fh.write(json.dumps(rec, sort_keys=True, allow_nan=False) + "\n")
            fh.flush()
        bar.update(1)

    try:
        with fh:
            if not todo:
                pass
            elif dask is not None:
                _run_dask(dask, blob, todo, evaluate, finished)
            elif jobs == 1 or len(todo) == 1:
                local = _unship(blob)
                for i in todo:
                    finished(_one_run(local, i, evaluate))
            else:
                _run_pool(min(jobs, len(todo)), blob, todo, evaluate, finished)
    finally:
        bar.close()

    recs = [records[i] for i in sorted(records)]
    values = _value_arrays(recs)
    summary = summarize(values)
    result = CampaignResult(scenario=scenario, runs=runs, records=recs, values=values,
                            summary=summary, out=out, ideal_s=ideal_s, resumed=resumed,
                            wall_s=time.perf_counter() - t_start)
    if out is not None:
        write_text_atomic(out / SUMMARY_FILE, json.dumps(
            {"runs": runs, "completed": len(recs), "seed": int(scenario.seed),
             "version": package_version(), "units": _manifest(scenario, runs, evaluate)["units"],
             "statistics": summary}, indent=1, allow_nan=False))
        if plots:
            result.plots.extend(write_plots(result, out))
    return result


def _run_pool(jobs, blob, todo, evaluate, finished):
    ctx = _mp_context()
    ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_worker,
                             initargs=(blob, evaluate, os.getpid()))
    pending = set()
    queue = iter(todo)
    limit = 8 * jobs  # in flight: keeps memory bounded and interruption prompt
    try:
        for i in queue:
            pending.add(ex.submit(_pool_run, i))
            if len(pending) >= limit:
                break
        while pending:
            finished_now, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished_now:
                finished(fut.result())
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(ex.submit(_pool_run, nxt))
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _run_dask(dask, blob, todo, evaluate, finished):
    import hashlib

    client, own = _dask_client(dask)
    import distributed

    digest = hashlib.sha256(blob).hexdigest()
    try:
        blob_f = client.scatter(blob, broadcast=True)
        futures = client.map(_dask_run, todo, blob=blob_f, digest=digest, evaluate=evaluate,
                             pure=False)
        try:
            for fut in distributed.as_completed(futures):
                finished(fut.result())
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        if own:
            client.close()


# ------------------------------------------------------------------------------- CLI
def _cmd_montecarlo(args) -> int:
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario = scenario.replace(seed=args.seed)
    out = Path(args.out) if args.out else Path("rrins-results") / time.strftime(
        "montecarlo-%Y%m%d-%H%M%S")
    import signal

    def terminate(signum, frame):
        raise _Terminated(signum)

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        res = run_campaign(scenario, args.runs, jobs=args.jobs, out=out, resume=args.resume,
                           dask=args.dask, progress=not args.quiet, plots=not args.no_plots)
    except (KeyboardInterrupt, _Terminated) as exc:
        kept = len(_read_runs(out / RUNS_FILE)) if (out / RUNS_FILE).exists() else 0
        seed = "" if args.seed is None else f" --seed {args.seed}"
        what = "terminated" if isinstance(exc, _Terminated) else "interrupted"
        print(f"\n{what}: {kept} of {args.runs} runs kept in {out / RUNS_FILE}; continue "
              f"with\n  rrins-mj montecarlo {args.scenario} --runs {args.runs}{seed} --out {out} "
              "--resume", file=sys.stderr)
        return 143 if isinstance(exc, _Terminated) else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(res.table())
    extra = f" ({res.resumed} resumed)" if res.resumed else ""
    print(f"{len(res.records)} runs{extra} in {res.wall_s:.1f} s (physics {res.ideal_s:.1f} s); "
          f"wrote {out / RUNS_FILE}, {out / SUMMARY_FILE}"
          + "".join(f", {p.name}" for p in res.plots))
    return 0


class _Terminated(BaseException):
    """SIGTERM during a campaign: unwound like Ctrl-C so that the pool stops, the finished
    runs stay on disk and the lock is released."""


def register_montecarlo(subparsers) -> None:
    """Add ``rrins-mj montecarlo SCENARIO.toml --runs N --jobs J --out DIR [--resume]
    [--dask ADDR]`` to an argparse sub-parser set."""

    from .helpformat import HelpFormatter as fmt
    p = subparsers.add_parser(
        "montecarlo", formatter_class=fmt,
        help="Monte Carlo campaign of a scenario (parallel; resumable; optional Dask)",
        description="Run a scenario many times with fresh sensor errors. Run i's draws come "
                    "from SeedSequence(seed).spawn(...)[i], so results do not depend on the "
                    "number of workers. Each finished run is appended to DIR/runs.jsonl; "
                    "--resume continues an interrupted campaign. At the end: DIR/summary.json "
                    "(mean, std, RMS of every error, CRLB, RMS/CRLB) and PNG plots.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--runs", type=int, default=100, help="number of runs")
    p.add_argument("--jobs", type=int, default=None,
                   help="local worker processes (default: all CPUs)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default ./rrins-results/montecarlo-<timestamp>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the campaign already in --out (same scenario)")
    p.add_argument("--dask", default=None, metavar="ADDR",
                   help="Dask scheduler address, e.g. tcp://host:8786 (needs rrins-mj[dist])")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.set_defaults(func=_cmd_montecarlo)


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use `rrins-mj montecarlo` (rrins_mj.cli)")
