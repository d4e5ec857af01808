"""How a campaign's runs are run: the seed of each run, the deterministic part shipped once
to every worker (process pool or Dask) and one run reduced to its record.

Run ``i`` draws every random number from ``SeedSequence(scenario.seed, spawn_key=(i,))``
(:func:`run_rng`), so its numbers depend neither on the workers nor on the order in which
runs finish. See :mod:`rrins_mj.studies.campaign`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import multiprocessing
import os
import pickle
import re
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np

from rrins_mj.core.exceptions import ConfigurationError
from rrins_mj.sim.simulate import IdealRun, apply_errors, realise_motion, simulate_ideal

__all__ = [
    "run_rng", "pack_ideal", "unpack_ideal", "random_motion", "one_run", "dask_client",
    "run_pool", "run_dask",
]


def run_rng(scenario, run: int) -> np.random.Generator:
    """The generator of run ``run`` of a campaign on ``scenario``.

    ``SeedSequence(scenario.seed, spawn_key=(run,))`` is the ``run``-th child of
    ``SeedSequence(scenario.seed).spawn(...)`` (the same stream as
    ``rrins_mj.sim.simulate.scenario_rng(scenario, run=run)``) without spawning ``run + 1``
    children first, so it costs the same for run 0 and run 10**6.
    """
    if run < 0:
        raise ConfigurationError(f"run index must be >= 0, got {run}")
    return np.random.default_rng(np.random.SeedSequence(int(scenario.seed),
                                                        spawn_key=(int(run),)))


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


def pack_ideal(ideal) -> bytes:
    """Serialise an IdealRun for the workers.

    Stationary dwells are ``np.broadcast_to`` views; plain pickling would materialise them,
    and numpy then sums the per-stop means in a different order (last-bit differences that
    the iterative estimators carry to ~1e-9 relative). Packing them as one row and
    re-broadcasting on arrival, and sending every run (in-process ones too) through the same
    round trip, gives every worker the same memory layout and so bit-identical results.
    """
    segs = tuple((k, _PackedSegment(seg) if hasattr(seg, "__dict__") else seg)
                 for k, seg in ideal.segments)
    return pickle.dumps(dataclasses.replace(ideal, segments=segs),
                        protocol=pickle.HIGHEST_PROTOCOL)


_UNSHIPPED: dict = {}


def unpack_ideal(blob: bytes, digest: str | None = None) -> IdealRun:
    """The IdealRun of :func:`pack_ideal` (cached per process by ``digest``)."""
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
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_pid is not None:
        _exit_with_parent(parent_pid)
    _WORKER["ideal"] = unpack_ideal(blob)
    _WORKER["evaluate"] = evaluate


def _exit_with_parent(pid: int, period_s: float = 0.5) -> None:
    """End this process when process ``pid`` no longer exists (checked every ``period_s``)."""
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


def random_motion(scenario) -> bool:
    """True when each run draws its own base motion (then each run steps its own physics)."""
    return scenario.base_motion is not None and getattr(scenario.base_motion, "random", False)


def one_run(ideal, index: int, evaluate) -> dict:
    """Run ``index`` of a campaign: its sensor errors (and, on a random base, its motion)
    drawn from :func:`run_rng`, reduced by ``evaluate``; the record of ``runs.jsonl``
    (``run``, ``values`` with non-finite numbers as None, ``elapsed_s``, ``cpu_s``)."""
    t0, c0 = time.perf_counter(), time.process_time()
    rng = run_rng(ideal.scenario, index)
    if random_motion(ideal.scenario):   # the run's own motion, drawn first (as simulate does)
        ideal = simulate_ideal(realise_motion(ideal.scenario, rng))
    log = apply_errors(ideal, rng)
    values = evaluate(log, ideal.scenario)
    # JSON has no inf/nan (an unobservable direction has an infinite bound): store null
    values = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
              for k, v in values.items()}
    return {"run": int(index), "values": values, "elapsed_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0}


def _pool_run(index: int) -> dict:
    if _WORKER["ideal"] is None:  # pragma: no cover - initializer always runs first
        raise ConfigurationError("campaign worker started without its ideal run")
    return one_run(_WORKER["ideal"], index, _WORKER["evaluate"])


def _dask_run(index: int, blob: bytes, digest: str, evaluate) -> dict:
    return one_run(unpack_ideal(blob, digest), index, evaluate)


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    # never fork: MuJoCo / GL state is not fork-safe
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def dask_client(dask) -> tuple[Any, bool]:
    """(Dask client, whether this call made it): ``dask`` a ``distributed.Client`` or a
    scheduler address ``PROTOCOL://HOST:PORT``."""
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


def run_pool(jobs, blob, todo, evaluate, finished) -> None:
    """Run the indices ``todo`` in ``jobs`` worker processes (the packed ideal run ``blob``
    shipped once to each); ``finished(record)`` as each run finishes."""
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


def run_dask(dask, blob, todo, evaluate, finished) -> None:
    """Run the indices ``todo`` on a Dask cluster (``blob`` scattered once to every
    worker); ``finished(record)`` as each run finishes."""
    client, own = dask_client(dask)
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
