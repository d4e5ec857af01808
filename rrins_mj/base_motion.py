"""What the base under the gimbal does: the platform's seam for motion and disturbances.

:class:`~rrins_mj.gimbal.Platform` takes a ``base_motion`` object and asks it three things,
at three places only:

1. when it builds the MuJoCo model, :meth:`BaseMotion.attach` may add to the model spec what
   the motion needs (joints and actuators between the world and the gimbal's base);
2. before every stretch of stepping, :meth:`BaseMotion.controls` fills the setpoints of those
   actuators for the times of the steps (absolute simulated time, s);
3. :attr:`BaseMotion.still` says whether the base is at rest: only then does a dwell have the
   closed form (``Platform.dwell(mode="closed")``); on a moving base a dwell is stepped.

A scenario carries its base motion (``Scenario.base_motion``) and
:func:`rrins_mj.simulate.make_platform` passes it on, so the simulate, campaign and reproduce
paths do not change when a motion is added. :class:`BaseMotion` itself is the still base,
which changes nothing: the same model, the same numbers, the same speed.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BaseMotion"]


class BaseMotion:
    """A base at rest (the default). Subclasses describe how the base moves.

    A subclass that moves sets :attr:`still` to False and implements :meth:`attach` and
    :meth:`controls`; its description must round-trip through :meth:`to_dict` so that a
    scenario (and a log's metadata) can carry it.
    """

    #: True when the base does not move: a dwell is then an exact equilibrium.
    still: bool = True

    def attach(self, spec) -> None:
        """Add what the motion needs to the model before it is compiled.

        Parameters
        ----------
        spec : mujoco.MjSpec
            The gimbal model (:func:`rrins_mj.gimbal.build_spec`); modified in place.
        """

    def controls(self, model, ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The actuator inputs for steps at times ``t`` with the base's setpoints filled in.

        Parameters
        ----------
        model : mujoco.MjModel
            The compiled model (for the addresses of the base's actuators).
        ctrl : ndarray, shape (T, nu) or (1, nu)
            The gimbal's inputs for each step (one row: the same for every step).
        t : ndarray, shape (T,)
            Simulated time at the start of each step, s.

        Returns
        -------
        ndarray, shape (T, nu) or (1, nu)
            ``ctrl`` itself for a still base (nothing to fill).
        """
        return ctrl

    def to_dict(self) -> dict:
        """JSON-ready description (empty for a still base)."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other.to_dict() == self.to_dict()

    def __hash__(self) -> int:
        return hash((type(self).__name__, repr(sorted(self.to_dict().items()))))
