"""What the gimbal and its base do, without MuJoCo: base-motion terms, modulation schedules,
multi-position calibration schedules and the slew-time model.
"""

__all__: list[str] = []
