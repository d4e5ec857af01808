"""Data in and out: the IMU log and its stop means, recorded logs in CSV/HDF5, scenario and
calibration files, atomic file writing, the shipped resources and figure helpers.
"""

__all__: list[str] = []
