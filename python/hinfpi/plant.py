"""The plant ``G(s) = num(s)/den(s) · exp(-delay·s)``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _native
from ._arrays import finite_array, real_array, real_number
from ._json import dumps
from .delays import DelayModel
from .errors import ArgumentTypeError, PlantError

__all__ = ["Plant"]


@dataclass(frozen=True, eq=False)
class Plant:
    """A SISO plant with an exact dead time.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients, highest power first. Leading zeros are
        dropped. The rational part must be proper; with ``delay > 0`` it
        must be strictly proper (a biproper part with a delay gives a
        neutral-type loop, which is refused).
    delay : float
        Dead time, ``>= 0``, treated exactly everywhere.

    Raises
    ------
    PlantError
        Empty, non-finite, improper or neutral-type plant.
    ArgumentError
        Negative or non-finite delay.
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    delay: float = 0.0

    def __init__(self, num: ArrayLike, den: ArrayLike, delay: float = 0.0) -> None:
        n = np.ascontiguousarray(np.atleast_1d(real_array(num, "num")))
        d = np.ascontiguousarray(np.atleast_1d(real_array(den, "den")))
        if n.ndim != 1 or d.ndim != 1:
            raise PlantError("num, den: must be 1-D coefficient sequences (SISO)")
        delay = real_number(delay, "delay", minimum=0.0)
        core = _native.CorePlant(n, d, delay)
        n, d = core.num, core.den
        n.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "num", n)
        object.__setattr__(self, "den", d)
        object.__setattr__(self, "delay", delay)
        # The core's copy, with the set-up every native call reuses; not a
        # field, so equality, hashing and pickling go by (num, den, delay).
        object.__setattr__(self, "_core", core)

    # Constructors -------------------------------------------------------

    @classmethod
    def fopdt(cls, k: float, T: float, L: float) -> Plant:
        """First order plus dead time ``k e^{-Ls} / (T s + 1)``."""
        return cls([k], [T, 1.0], L)

    @classmethod
    def sopdt(cls, k: float, T1: float, T2: float, L: float) -> Plant:
        """Second order plus dead time ``k e^{-Ls} / ((T1 s + 1)(T2 s + 1))``."""
        return cls([k], np.polymul([T1, 1.0], [T2, 1.0]), L)

    @classmethod
    def from_step_data(
        cls,
        t: ArrayLike,
        u: ArrayLike,
        y: ArrayLike,
        model: str = "fopdt",
        *,
        u0: float | None = None,
        y0: float | None = None,
    ) -> Plant:
        """The model identified from step-test data: ``hinfpi.identify(...).plant``
        (see :func:`hinfpi.identify` for the arguments and the errors)."""
        from .identify import identify  # identify builds Plants: import it late

        return identify(t, u, y, model, u0=u0, y0=y0).plant

    @classmethod
    def from_control(cls, sys: Any, delay: float = 0.0) -> Plant:
        """From a SISO continuous-time ``control.TransferFunction`` or ``StateSpace``."""
        import control

        if not isinstance(sys, (control.TransferFunction, control.StateSpace)):
            raise ArgumentTypeError(
                f"sys: must be a control.TransferFunction or StateSpace, got {type(sys).__name__}"
            )
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise PlantError(
                f"sys: must be SISO, got {sys.ninputs} inputs and {sys.noutputs} outputs"
            )
        if sys.dt not in (0, None):
            raise PlantError(f"sys: must be continuous-time, got dt={sys.dt}")
        tf = control.ss2tf(sys) if isinstance(sys, control.StateSpace) else sys
        num, den = control.tfdata(tf)
        return cls(np.asarray(num[0][0], float), np.asarray(den[0][0], float), delay)

    # Properties ---------------------------------------------------------

    @property
    def relative_degree(self) -> int:
        """``deg den - deg num``."""
        return len(self.den) - len(self.num)

    @property
    def has_delay(self) -> bool:
        return self.delay > 0.0

    def freqresp(self, w: ArrayLike) -> NDArray[np.complex128]:
        """``G(jω)`` with the exact delay, the shape of ``w``."""
        w = finite_array(w, "w")
        g = self._core.freqresp(np.ascontiguousarray(w.ravel()))
        return g.reshape(w.shape)

    def approximate(self, method: DelayModel) -> Plant:
        """The delay-free plant with ``exp(-delay·s)`` replaced by ``method``.

        Parameters
        ----------
        method : Pade, PadeCascade, Laguerre or Kautz
        """
        if not isinstance(method, DelayModel):
            raise ArgumentTypeError(
                f"method: must be Pade, PadeCascade, Laguerre or Kautz, got {method!r}"
            )
        num, den = self._core.approximate(method.method, method.order)
        return Plant(num, den, 0.0)

    def to_control(self) -> Any:
        """The rational part as a ``control.TransferFunction`` (the delay is dropped)."""
        import control

        return control.tf(self.num, self.den)

    def to_dict(self) -> dict[str, Any]:
        return {"num": self.num.tolist(), "den": self.den.tolist(), "delay": self.delay}

    def to_json(self) -> str:
        return dumps(self.to_dict())

    def __str__(self) -> str:
        """As engineers write it: ``1.308 e^{-4.896 s} / ((13.515 s + 1)(6.241 s + 1))``."""
        from .formatting import format_plant

        return format_plant(self)

    def __repr__(self) -> str:
        return f"Plant(num={self.num.tolist()}, den={self.den.tolist()}, delay={self.delay})"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Plant)
            and np.array_equal(self.num, other.num)
            and np.array_equal(self.den, other.den)
            and self.delay == other.delay
        )

    def __reduce__(self) -> tuple[Any, ...]:
        # Rebuild through __init__: unpickled buffers (pickle 5, Dask's
        # frames) can come back unaligned, which the core refuses.
        return (Plant, (self.num.tolist(), self.den.tolist(), self.delay))

    def __hash__(self) -> int:
        return hash((self.num.tobytes(), self.den.tobytes(), self.delay))


def plant_frequencies(plant: Plant) -> tuple[NDArray[np.complex128], list[float]]:
    """Poles and zeros, and the moduli that set the plant's frequency scales."""
    roots = np.concatenate([np.roots(plant.den), np.roots(plant.num)])
    scales = [abs(r) for r in roots if abs(r) > 0]
    if plant.has_delay:
        scales.append(1.0 / plant.delay)
    return roots, scales or [1.0]
