#!/usr/bin/env python3
"""Speed of the alignment: one stop, K = 1000 stops vectorised, and the multi-stop fine
alignment over the 8 Tab. 4 stops. Also the accuracy figures the report quotes (noise-free,
paper's biases), so that they are measured, not copied.

Usage: ``python3 scripts/bench_alignment.py [--quick]``
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np


def _best_time(fn, repeats, inner=1):
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best


def bench_alignment(quick: bool = False) -> dict:
    """Measure alignment timings (best of several runs) and the headline accuracy figures.

    Returns
    -------
    dict
        ``align_single_us``: one stop, microseconds; ``align_vectorised_K``,
        ``align_vectorised_total_ms`` and ``align_vectorised_per_stop_us``;
        ``align_single_with_covariance_us``; ``fine_align_8stops_ms`` (GLS, 3 iterations);
        ``accuracy``: |phi| in arcsec at the Tab. 4 positions uncompensated / compensated with
        Tab. 3 group 1's estimates (all 4 sensors, and combination (0, 1, 2)).
    """
    import rrins_mj as rm
    from rrins_mj.earth import DEG_PER_HOUR
    from rrins_mj.estimation import alignment as A
    from rrins_mj.frames import attitude_to_dcm, gimbal_angles
    earth = rm.Earth.paper()
    H = rm.tetrahedron().H
    acc = np.array([1.0, 2.0, 3.0, 4.0]) * 1e-4 * 9.8
    gyr = np.array([0.01, 0.02, 0.03, 0.04]) * DEG_PER_HOUR
    rng = np.random.default_rng(0)
    K = 200 if quick else 1000
    repeats = 3 if quick else 7
    q = rng.uniform(-np.pi, np.pi, (K, 3))
    q[:, 1] /= 2.0
    C = attitude_to_dcm(q[:, 0], q[:, 1], q[:, 2])
    C_nb = np.swapaxes(C, -1, -2)
    f = H @ C_nb @ earth.f_n + acc
    w = H @ C_nb @ earth.omega_ie_n + gyr
    bias = (acc, gyr)
    cov = np.diag(np.r_[np.full(4, (2e-6 * 9.8) ** 2), np.full(4, (5e-4 * DEG_PER_HOUR) ** 2)])
    sig = (5e-6 * 9.8 / math.sqrt(6000), 5e-3 * DEG_PER_HOUR / math.sqrt(6000))

    t_single = _best_time(lambda: A.align(f[0], w[0], earth=earth, bias=bias), repeats, 200)
    t_cov = _best_time(lambda: A.align(f[0], w[0], earth=earth, bias=(acc, gyr, cov),
                                       noise=sig), repeats, 200)
    t_vec = _best_time(lambda: A.align(f, w, earth=earth, bias=bias), repeats, 3)

    pos = np.radians(A.TAB4_POSITIONS_DEG)
    E = attitude_to_dcm(*pos.T)
    f8 = H @ np.swapaxes(E, -1, -2) @ earth.f_n + acc
    w8 = H @ np.swapaxes(E, -1, -2) @ earth.omega_ie_n + gyr
    enc = gimbal_angles(*pos.T)
    t_fine = _best_time(lambda: A.fine_align(f8, w8, enc, earth=earth, bias=(acc, gyr, cov),
                                             noise=sig), repeats, 10)

    acc4 = A.compensation_improvement()
    acc3 = A.compensation_improvement(sensors=(0, 1, 2))
    return {
        "align_single_us": t_single * 1e6,
        "align_single_with_covariance_us": t_cov * 1e6,
        "align_vectorised_K": K,
        "align_vectorised_total_ms": t_vec * 1e3,
        "align_vectorised_per_stop_us": t_vec / K * 1e6,
        "fine_align_8stops_ms": t_fine * 1e3,
        "accuracy": {
            "all4_uncompensated_arcsec": acc4["uncompensated_norm_arcsec"],
            "all4_compensated_tab3g1_arcsec": acc4["compensated_norm_arcsec"],
            "combo012_uncompensated_arcsec": acc3["uncompensated_norm_arcsec"],
            "combo012_compensated_tab3g1_arcsec": acc3["compensated_norm_arcsec"],
        },
    }


if __name__ == "__main__":
    from benchutil import bench_main

    sys.exit(bench_main(bench_alignment, __doc__))
