"""A PI controller in the three forms a DCS takes.

* parallel: ``C(s) = kp + ki/s`` (the form of the whole package);
* ideal/ISA: ``C(s) = Kc (1 + 1/(Ti s))``, so ``Kc = kp`` and ``Ti = kp/ki``;
* proportional band and reset rate: ``PB = 100/Kc`` % and ``1/Ti`` repeats
  per time unit.

The plant model's time unit is taken as seconds; ``time_unit="min"`` reads
and writes Ti in minutes and reset rates in repeats per minute. ``ki = 0`` is
a P controller: ``Ti = inf``, reset rate 0. ``kp = 0`` with ``ki != 0`` (pure
integral action) has no ideal form: ``Ti = 0`` and ``PB = inf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ._arrays import real_number
from ._json import dumps
from .errors import ArgumentError, ArgumentTypeError

__all__ = ["PI", "gains", "time_unit_scale", "TIME_UNITS"]

#: Seconds per time unit.
TIME_UNITS = {"s": 1.0, "min": 60.0}

TimeUnit = Literal["s", "min"]


def time_unit_scale(time_unit: Any) -> float:
    """Seconds per ``time_unit``; a unit not in :data:`TIME_UNITS` is named."""
    if not isinstance(time_unit, str) or time_unit not in TIME_UNITS:
        raise ArgumentError(f"time_unit: must be one of {sorted(TIME_UNITS)}, got {time_unit!r}")
    return TIME_UNITS[time_unit]


@dataclass(frozen=True)
class PI:
    """A PI controller, stored in parallel form.

    Build it from any form: ``PI(kp, ki)``, :meth:`ideal` (Kc, Ti) or
    :meth:`from_band` (PB, reset rate). Every analysis function that takes
    ``kp, ki`` also takes a ``PI`` in place of ``kp`` (and no ``ki``).

    Examples
    --------
    >>> PI.ideal(0.25, 11.5).ki
    0.021739130434782608
    >>> PI(0.25, 0.0).Ti
    inf
    """

    kp: float
    ki: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", real_number(self.kp, "kp"))
        object.__setattr__(self, "ki", real_number(self.ki, "ki"))

    @classmethod
    def ideal(cls, Kc: float, Ti: float, *, time_unit: TimeUnit = "s") -> PI:
        """From the ideal (ISA) form ``Kc (1 + 1/(Ti s))``; ``Ti = inf`` is a P controller."""
        Kc, scale = real_number(Kc, "Kc"), time_unit_scale(time_unit)
        if isinstance(Ti, (bool, np.bool_)) or not isinstance(Ti, (int, float, np.number)):
            raise ArgumentTypeError(f"Ti: must be a real number, got {type(Ti).__name__}")
        Ti = float(Ti)  # inf is allowed: a P controller
        if not Ti > 0:
            raise ArgumentError(f"Ti: must be > 0 (inf for a P controller), got {Ti}")
        ki = 0.0 if math.isinf(Ti) else Kc / (Ti * scale)
        if not math.isfinite(ki):
            raise ArgumentError(f"Ti: {Ti:g} is too small, ki = Kc/Ti overflows")
        return cls(Kc, ki)

    @classmethod
    def from_band(cls, PB: float, reset_rate: float, *, time_unit: TimeUnit = "s") -> PI:
        """From a proportional band ``PB`` in % (``Kc = 100/PB``) and a reset
        rate in repeats per time unit (``1/Ti``; 0 for a P controller)."""
        PB = real_number(PB, "PB")
        if PB == 0:
            raise ArgumentError("PB: must be nonzero (Kc = 100/PB)")
        rate = real_number(reset_rate, "reset_rate", minimum=0.0)
        Kc = 100.0 / PB
        if not math.isfinite(Kc * rate):
            raise ArgumentError(f"PB: {PB:g} % is too small, Kc = 100/PB overflows")
        return cls(Kc, Kc * rate / time_unit_scale(time_unit))

    @property
    def Kc(self) -> float:
        """Controller gain of the ideal form (= kp)."""
        return self.kp

    @property
    def Ti(self) -> float:
        """Integral (reset) time in the model's time unit: kp/ki."""
        return self.ti()

    def ti(self, time_unit: TimeUnit = "s") -> float:
        """Integral time in ``time_unit``: inf for ki = 0, 0 for kp = 0."""
        scale = time_unit_scale(time_unit)
        if self.ki == 0:
            return math.inf
        return self.kp / self.ki / scale

    @property
    def PB(self) -> float:
        """Proportional band in %: 100/Kc (inf for Kc = 0)."""
        return math.inf if self.kp == 0 else 100.0 / self.kp

    def reset_rate(self, time_unit: TimeUnit = "s") -> float:
        """Repeats per ``time_unit``: 1/Ti (0 for a P controller, inf for kp = 0)."""
        ti = self.ti(time_unit)
        return math.inf if ti == 0 else 1.0 / ti

    def to_dict(self, time_unit: TimeUnit = "s") -> dict[str, float | str | None]:
        """Every form; infinities as None, as in the other results' JSON."""

        def num(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {
            "kp": self.kp,
            "ki": self.ki,
            "Kc": self.Kc,
            "Ti": num(self.ti(time_unit)),
            "PB_pct": num(self.PB),
            "reset_rate": num(self.reset_rate(time_unit)),
            "time_unit": time_unit,
        }

    def to_json(self, time_unit: TimeUnit = "s") -> str:
        return dumps(self.to_dict(time_unit))


def gains(kp: Any, ki: Any) -> tuple[Any, Any]:
    """``(kp, ki)`` from the pair, or from a :class:`PI` given as ``kp``
    (then ``ki`` must be None)."""
    if isinstance(kp, PI):
        if ki is not None:
            raise ArgumentError("ki: give either a PI controller or kp and ki, not both")
        return kp.kp, kp.ki
    if ki is None:
        raise ArgumentTypeError("ki: missing (give kp and ki, or a PI controller)")
    return kp, ki
