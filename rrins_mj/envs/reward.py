"""The budget reward the package's environments share: progress in log-bound per time spent.

Per quantity i (a bias, a calibration parameter) with bound ``u_i`` normalised by its target
and ``u0_i`` its prior value (> 1), the progress ``p_i = ln(u0_i / u_i) / ln(u0_i)`` clipped
to [0, 1] is 0 at the prior and 1 at the target; the schedule's progress ``P`` is their
minimum (``"worst"``) or mean (``"mean"``). A step's reward is its progress gain minus the
fraction of the time budget ``T`` it used, ``dP - (min(E_t, T) - min(E_{t-1}, T)) / T``, and the
episode's last step adds ``B`` (>= 1) if every ``u_i <= 1``, else ``min(0, w (-log10 rms u))``.
The return of any episode is then ``P_N - tau_N + terminal``, and every episode that reaches
the target returns more than every one that does not (the proof is in
:class:`~rrins_mj.envs.stop_schedule.StopScheduleEnv`'s docstring, Rewards).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["budget_reward_terms", "progress_of", "rms"]


def progress_of(log10_u: np.ndarray, neg_inv_log10_u0: np.ndarray, criterion: str) -> float:
    """Progress ``P`` in [0, 1] of normalised bounds whose log10 is ``log10_u`` (m,).

    Parameters
    ----------
    log10_u : ndarray, shape (m,)
        ``log10(u_i)``.
    neg_inv_log10_u0 : ndarray, shape (m,)
        ``-1 / log10(u0_i)`` (precomputed: the prior is fixed per environment).
    criterion : {"worst", "mean"}
    """
    p = log10_u * neg_inv_log10_u0                # -log u / log u0, per quantity
    if criterion == "worst":
        return min(1.0, max(0.0, 1.0 + float(p.min())))
    return float(np.clip(1.0 + p, 0.0, 1.0).mean())


def budget_reward_terms(gain: float, elapsed_before_s: float, elapsed_s: float,
                        time_budget_s: float, done: bool, reached: bool, norm_std: ArrayLike,
                        success_bonus: float, terminal_weight: float) -> tuple[float, float]:
    """``(reward_info, reward_terminal)`` of one step of the budget reward (module docstring).

    Parameters
    ----------
    gain : float
        ``dP``, the step's change of progress.
    elapsed_before_s, elapsed_s : float
        Episode time before and after the step, s.
    time_budget_s : float
        ``T``, s.
    done, reached : bool
        The episode ends with this step; every target is reached (implies ``done``).
    norm_std : array_like, shape (m,)
        ``u`` after the step (read only when ``done``).
    success_bonus, terminal_weight : float
        ``B`` (>= 1 for the guarantee) and ``w``.
    """
    T = time_budget_s
    reward_info = gain - (min(elapsed_s, T) - min(elapsed_before_s, T)) / T
    if not done:
        return reward_info, 0.0
    if reached:
        return reward_info, success_bonus
    return reward_info, min(0.0, terminal_weight * -math.log10(rms(norm_std)))


def rms(u: ArrayLike) -> float:
    """Root mean square of ``u`` (m,)."""
    a = np.asarray(u, dtype=float)
    return math.sqrt(float(a @ a) / a.shape[0])
