"""Exceptions raised by hinfpi.

Every error names the argument that was wrong. They subclass the builtins
(``ValueError``, ``TypeError``) so that generic handlers keep working.
"""

from __future__ import annotations

__all__ = [
    "HinfpiError",
    "ArgumentError",
    "ArgumentTypeError",
    "PlantError",
    "ShapeError",
    "SpecificationError",
    "IdentificationError",
    "InternalError",
    "UncertifiedWarning",
    "SamplingWarning",
]


class HinfpiError(Exception):
    """Base class of every hinfpi error."""


class ArgumentError(HinfpiError, ValueError):
    """An argument has a value outside its domain."""


class ArgumentTypeError(HinfpiError, TypeError):
    """An argument has the wrong type."""


class PlantError(ArgumentError):
    """The plant is not a valid model (empty, non-finite, improper, neutral, MIMO)."""


class ShapeError(ArgumentError):
    """Array arguments have shapes that do not fit together."""


class SpecificationError(ArgumentError):
    """No controller meets the measured specification.

    Attributes
    ----------
    fastest : float
        The least measured settling time found over the search (``inf`` if
        no controller was stable there).
    kp, ki : float
        The controller that reaches it.
    """

    def __init__(self, message: str, fastest: float, kp: float, ki: float) -> None:
        super().__init__(message)
        self.fastest, self.kp, self.ki = fastest, kp, ki

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (type(self), (str(self), self.fastest, self.kp, self.ki))


class InternalError(HinfpiError, RuntimeError):
    """The numerical core failed; this is a bug, please report it."""


class UncertifiedWarning(HinfpiError, RuntimeWarning):
    """A result could not be certified in double precision (a root on the
    boundary to rounding, or a loop too large for doubles); it is reported as
    NaN, and verdicts built on it err towards instability."""


class IdentificationError(ArgumentError):
    """Step-test data do not determine the model: the response never leaves
    the noise, or a parameter runs to the edge of its range."""


class SamplingWarning(HinfpiError, UserWarning):
    """A controller designed on a family's samples fails on a finer sample
    of its ranges: it leaves the region there, or its J is worse by more
    than the tolerance (see :func:`hinfpi.verify`)."""
