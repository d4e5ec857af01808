"""Strapdown navigation: increments with coning and sculling corrections, the attitude,
velocity and position integration and its error summary.
"""

__all__: list[str] = []
