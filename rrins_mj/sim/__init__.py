"""Every producer of an IMU log: the MuJoCo simulation of a scenario, analytic kinematic logs,
modulation increments and calibration schedules. Only :mod:`rrins_mj.sim.physics` imports MuJoCo.
"""

__all__: list[str] = []
