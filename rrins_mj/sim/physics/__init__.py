"""The MuJoCo gimbal: the model and its imperfections, the platform (servo slews, settling,
dwells), joint-chain kinematics, the readout of rollout states as IMU samples, the base drive
and rendering. The only code of the package that imports MuJoCo.
"""

__all__: list[str] = []
