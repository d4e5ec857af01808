"""The package's exceptions: one base class, specific subclasses for what a user can cause."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "RrinsError", "ConfigurationError", "ScenarioError", "ModelError", "SettlingError",
    "UnobservableScheduleError", "UnobservableScheduleWarning", "InconsistentEstimateWarning",
]


class RrinsError(Exception):
    """Base class of every error raised on purpose by rrins_mj."""


class ConfigurationError(RrinsError, ValueError):
    """A parameter, scenario field or file is invalid; the message names it and what is allowed."""


class ScenarioError(ConfigurationError):
    """A scenario (Python object or TOML file) is invalid.

    Attributes
    ----------
    field : str
        Dotted name of the offending field, e.g. ``"stops[2].pitch_deg"``.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class ModelError(RrinsError):
    """The MuJoCo model could not be built, compiled or driven as asked."""


class SettlingError(ModelError):
    """The gimbal did not settle within the allowed time after a slew."""


class UnobservableScheduleError(RrinsError):
    """A stop schedule cannot determine the biases (singular or badly conditioned).

    Attributes
    ----------
    stops : tuple of int
        Indices of the stops involved.
    reason : str
        Why the schedule is unobservable.
    suggestion : str
        A concrete stop (or change) that makes it observable.
    """

    def __init__(self, message: str, *, stops: Iterable[int] = (), reason: str = "",
                 suggestion: str = "") -> None:
        self.stops = tuple(stops)
        self.reason = reason
        self.suggestion = suggestion
        super().__init__(message)


class UnobservableScheduleWarning(UserWarning):
    """A schedule is observable but near-singular: precision is lost (the message says how much)."""


class InconsistentEstimateWarning(UserWarning):
    """An estimate failed its consistency check (did not converge, or its residuals are far
    larger than the noise): the numbers are not to be trusted (``BiasEstimate.consistency``
    says why)."""
