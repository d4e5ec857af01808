#!/usr/bin/env python3
"""Speed of the parity fault detector on 8-channel data (4 accelerometers + 4 gyros of the
tetrahedron) and on the dodecahedron's 12 channels, plus the invariant isolation.

Usage: ``python3 scripts/bench_fdi.py [--quick] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np


def _best_time(fn, repeats):
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_fdi(quick: bool = False) -> dict:
    """Throughput of :func:`rrins_mj.estimation.fdi.detect_faults` (best of repeats).

    Returns
    -------
    dict
        ``samples``: samples per channel in each run; ``tetra_8ch_samples_per_s``:
        {"per_sample": ..., "window_1s": ...} samples per second (one sample = 8 readings)
        with the GLR test (d = 1); ``dodeca_12ch_samples_per_s`` likewise (GLR, d = 3, six
        hypotheses); ``threshold_glr_dodeca_ms`` the exact GLR threshold (cold, quadrature +
        root find); ``isolate_by_invariants_us`` one call on 2 stops of the tetrahedron.
    """
    from rrins_mj import Earth, attitude_to_dcm, dodecahedron, tetrahedron
    from rrins_mj.estimation import fdi
    from rrins_mj.estimation.bias import stationary_means

    N = 200_000 if quick else 1_000_000
    repeats = 2 if quick else 5
    rng = np.random.default_rng(0)
    out = {"samples": N}
    for name, layout in (("tetra_8ch", tetrahedron()), ("dodeca_12ch", dodecahedron())):
        a = 5e-5 * rng.standard_normal((N, layout.n))
        w = 2.4e-8 * rng.standard_normal((N, layout.n))
        a = fdi.inject_step_fault(a, 1, 1e-5, N // 2)
        kw = {"layout": layout, "noise": (5e-5, 2.4e-8), "rate_hz": 100.0}
        fdi.detect_faults(a, w, **kw)  # warm the threshold cache
        res = {}
        for label, ws in (("per_sample", None), ("window_1s", 1.0)):
            t = _best_time(lambda a=a, w=w, ws=ws, kw=kw: fdi.detect_faults(a, w, window_s=ws,
                                                                       **kw), repeats)
            res[label] = N / t
        out[f"{name}_samples_per_s"] = res
    fdi._H_CACHE.clear()
    fdi._QUAD_CACHE.clear()
    t0 = time.perf_counter()
    fdi.parity_threshold(1e-6, dodecahedron())
    out["threshold_glr_dodeca_ms"] = (time.perf_counter() - t0) * 1e3
    earth = Earth.paper()
    C = attitude_to_dcm(*np.radians([[30.0, 75.0, 90.0], [20.0, -65.0, 80.0]]).T)
    sem = (5e-6 * 9.8 / math.sqrt(6000), 2.4e-8 / math.sqrt(6000))
    f, wm = stationary_means(C, earth, tetrahedron(), noise=sem, rng=rng)
    T = tetrahedron()
    inner = 50
    t = _best_time(lambda: [fdi.isolate_by_invariants(f, wm, earth=earth, layout=T, noise=sem)
                            for _ in range(inner)], repeats)
    out["isolate_by_invariants_us"] = t / inner * 1e6
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    res = bench_fdi(args.quick)
    text = json.dumps(res, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
