"""Gymnasium environments of rrins-mj.

:class:`~rrins_mj.envs.stop_schedule.StopScheduleEnv`: choose the next stop of the gimbal
(attitude and dwell) to calibrate the biases of a redundant rotating INS as precisely as possible
in as little time as possible. Registered ids (the class docstring has the version history):

- ``rrins_mj/StopSchedule-v1`` (:data:`STOP_SCHEDULE_ID`): slew-time-model slews, the
  ``"budget"`` reward (every episode that reaches the target returns more than every one that
  does not), 16 stops: the class's defaults. ``gym.make("rrins_mj/StopSchedule")`` gives it.
- ``rrins_mj/StopSchedulePhysics-v1`` (:data:`STOP_SCHEDULE_PHYSICS_ID`): the same task with
  MuJoCo physics slews.
- ``rrins_mj/Calibration-v0`` (:data:`CALIBRATION_ID`) and ``rrins_mj/CalibrationPhysics-v0``
  (:data:`CALIBRATION_PHYSICS_ID`): :class:`~rrins_mj.envs.calibration.CalibrationEnv`, choose
  the gimbal's next rotation and hold to calibrate every scale factor, misalignment and bias
  (slew-time model rotations, or the MuJoCo gimbal performing each).
- ``rrins_mj/StopSchedule-v0`` (:data:`STOP_SCHEDULE_V0_ID`): the initial configuration
  (physics slews, ``"rate"`` reward, 8 stops), kept so that old results can be reproduced;
  Gymnasium warns that it is out of date.

Registration is idempotent: :func:`register_envs` is called on ``import rrins_mj``, so both
``gym.make("rrins_mj/StopSchedule-v1")`` (after ``import rrins_mj``) and
``gym.make("rrins_mj:rrins_mj/StopSchedule-v1")`` work. Importing this package does not import
MuJoCo; the environment module does so only when a physics slew or a render asks for it.
"""

from __future__ import annotations

from typing import Any

#: Id of the current stop-schedule environment (slew-time model, budget reward, 16 stops).
STOP_SCHEDULE_ID = "rrins_mj/StopSchedule-v1"
#: Id of the current stop-schedule environment with MuJoCo physics slews.
STOP_SCHEDULE_PHYSICS_ID = "rrins_mj/StopSchedulePhysics-v1"
#: Id of the initial stop-schedule environment (physics slews, rate reward, 8 stops).
STOP_SCHEDULE_V0_ID = "rrins_mj/StopSchedule-v0"
#: The unversioned id: ``gym.make`` resolves it to the latest version (v1).
STOP_SCHEDULE_LATEST_ID = "rrins_mj/StopSchedule"
_ENTRY_POINT = "rrins_mj.envs.stop_schedule:StopScheduleEnv"
#: Id of the calibration-schedule environment (slew-time model rotations).
CALIBRATION_ID = "rrins_mj/Calibration-v0"
#: Id of the calibration-schedule environment with the MuJoCo gimbal performing each rotation.
CALIBRATION_PHYSICS_ID = "rrins_mj/CalibrationPhysics-v0"
_CALIBRATION_ENTRY_POINT = "rrins_mj.envs.calibration:CalibrationEnv"

#: Every stop-schedule id and its keyword arguments. Each configuration is spelled out in full
#: (not left to the constructor's defaults) so that a later change of the defaults cannot
#: change a registered version.
ENV_CONFIGS: dict[str, dict[str, Any]] = {
    STOP_SCHEDULE_V0_ID: {"slew_mode": "physics", "reward_mode": "rate", "max_stops": 8},
    STOP_SCHEDULE_ID: {"slew_mode": "model", "reward_mode": "budget", "max_stops": 16},
    STOP_SCHEDULE_PHYSICS_ID: {"slew_mode": "physics", "reward_mode": "budget",
                               "max_stops": 16},
}
#: The registered stop-schedule ids, oldest first.
ENV_IDS = tuple(ENV_CONFIGS)
#: The calibration-schedule ids and their keyword arguments (the rest: the defaults of
#: :class:`~rrins_mj.envs.calibration_config.CalibrationConfig`).
CALIBRATION_CONFIGS: dict[str, dict[str, Any]] = {
    CALIBRATION_ID: {"slew_mode": "model", "time_budget_s": 600.0, "max_steps": 40},
    CALIBRATION_PHYSICS_ID: {"slew_mode": "physics", "time_budget_s": 600.0, "max_steps": 40},
}


def register_envs() -> None:
    """Register the package's environments with Gymnasium (safe to call more than once).

    Registers every id of :data:`ENV_CONFIGS` and :data:`CALIBRATION_CONFIGS` with its keyword
    arguments and ``max_episode_steps=None`` (an episode ends on its own time budget and stop
    or step limit).
    """
    import gymnasium

    entries = [(ENV_CONFIGS, _ENTRY_POINT), (CALIBRATION_CONFIGS, _CALIBRATION_ENTRY_POINT)]
    for env_id, kwargs, entry_point in ((i, k, e) for configs, e in entries
                                        for i, k in configs.items()):
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=None,
                           disable_env_checker=False, kwargs=dict(kwargs))


def __getattr__(name: str) -> Any:
    if name == "CalibrationEnv":
        from rrins_mj.envs.calibration import CalibrationEnv

        return CalibrationEnv
    if name == "StopScheduleEnv":
        from rrins_mj.envs.stop_schedule import StopScheduleEnv

        return StopScheduleEnv
    raise AttributeError(f"module 'rrins_mj.envs' has no attribute {name!r}")


__all__ = ["CALIBRATION_CONFIGS", "CALIBRATION_ID", "CALIBRATION_PHYSICS_ID", "CalibrationEnv",
           "ENV_CONFIGS",
           "ENV_IDS", "STOP_SCHEDULE_ID", "STOP_SCHEDULE_LATEST_ID",
           "STOP_SCHEDULE_PHYSICS_ID", "STOP_SCHEDULE_V0_ID", "StopScheduleEnv",
           "register_envs"]
