"""Attitude alignment: analytic and fine alignment from stops, inertial and Kalman-filter
alignment on a moving base, the alignment-method registry and the results with their verdicts.
"""

__all__: list[str] = []
