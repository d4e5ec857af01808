"""The sensors' errors: the error parameters, the stateful error model that corrupts ideal
readings, the fault types, the Allan deviation and the gimbal's imperfections.
"""

__all__: list[str] = []
