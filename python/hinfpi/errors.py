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
    "InternalError",
    "UncertifiedWarning",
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


class InternalError(HinfpiError, RuntimeError):
    """The numerical core failed; this is a bug, please report it."""


class UncertifiedWarning(HinfpiError, RuntimeWarning):
    """A result could not be certified in double precision (a root on the
    boundary to rounding, or a loop too large for doubles); it is reported as
    NaN, and verdicts built on it err towards instability."""
