"""Gymnasium environments of rrins-mj.

``rrins_mj/StopSchedule-v0`` (:class:`~rrins_mj.envs.stop_schedule.StopScheduleEnv`): choose the
next stop of the gimbal (attitude and dwell) to calibrate the biases of a redundant rotating
INS as precisely as possible in as little time as possible.

Registration is idempotent: :func:`register_envs` is called on ``import rrins_mj``, so both
``gym.make("rrins_mj/StopSchedule-v0")`` (after ``import rrins_mj``) and
``gym.make("rrins_mj:rrins_mj/StopSchedule-v0")`` work. Importing this package does not import
MuJoCo; the environment module does so only when a physics slew or a render asks for it.
"""

from __future__ import annotations

#: Id of the stop-schedule environment.
STOP_SCHEDULE_ID = "rrins_mj/StopSchedule-v0"
_ENTRY_POINT = "rrins_mj.envs.stop_schedule:StopScheduleEnv"


def register_envs() -> None:
    """Register the package's environments with Gymnasium (safe to call more than once).

    Registers ``rrins_mj/StopSchedule-v0`` with ``max_episode_steps=None`` (the episode ends on
    its own time budget and stop limit) and the environment's default keyword arguments.
    """
    import gymnasium

    if STOP_SCHEDULE_ID in gymnasium.registry:
        return
    gymnasium.register(id=STOP_SCHEDULE_ID, entry_point=_ENTRY_POINT, max_episode_steps=None,
                       disable_env_checker=False)


def __getattr__(name):
    if name == "StopScheduleEnv":
        from .stop_schedule import StopScheduleEnv

        return StopScheduleEnv
    raise AttributeError(f"module 'rrins_mj.envs' has no attribute {name!r}")


__all__ = ["STOP_SCHEDULE_ID", "StopScheduleEnv", "register_envs"]
