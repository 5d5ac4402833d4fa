"""Closed-loop roots: the spectral abscissa and the largest decay a PI can reach."""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import gain_pair
from ._json import dumps
from .checks import check_plant
from .controller import PI, gains
from .errors import ArgumentError, UncertifiedWarning
from .family import Family
from .plant import Plant
from .region import region

__all__ = ["abscissa", "max_decay", "MaxDecay"]


def abscissa(
    plant: Plant | Family, kp: ArrayLike | PI, ki: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Largest real part of the closed-loop roots at each (kp, ki), certified.

    Rational loops: all roots of ``s·den + (kp s + ki)·num`` (Aberth–Ehrlich,
    warm-started along the input), confirmed by a Routh test of the loop
    shifted just right of the rightmost root. Exact delay: Newton on the
    quasi-polynomial from the roots of a Padé model, confirmed by counting
    the roots right of a line with the argument principle (exact for any
    ratio of delay to time constants); when the count finds roots Newton
    missed, the abscissa is bracketed by counts alone. No root lies right of
    a value returned beyond ~1e-10 of the roots' scale (more where roots
    cluster, to what double precision can resolve). Warm starts only choose
    where Newton begins, so a point gives the same answer inside an array as
    alone. Vectorised; kp and ki broadcast (or give a :class:`~hinfpi.PI` as kp).

    The loop is the PI loop: with ``ki = 0`` it keeps the controller's root at
    ``s = 0`` (the D-decomposition's real-root boundary), so the abscissa is
    at least 0 there.

    For a :class:`~hinfpi.Family`, the largest over the members.

    Returns
    -------
    ndarray
        The broadcast shape of (kp, ki). NaN where no certificate could be had
        in double precision, with an :class:`~hinfpi.errors.UncertifiedWarning`
        (for a family, where any member's is NaN).
    """
    if isinstance(plant, Family):
        # np.maximum keeps NaN: an uncertified member leaves the worst case unknown.
        return np.maximum.reduce([abscissa(p, kp, ki) for p in plant])
    plant = check_plant(plant)
    p, i, shape = gain_pair(*gains(kp, ki))
    out = plant._core.abscissa(p, i, False).reshape(shape)
    bad = int(np.count_nonzero(np.isnan(out)))
    if bad:
        warnings.warn(
            f"abscissa: {bad} of {out.size} point(s) could not be certified in double "
            "precision and are NaN",
            UncertifiedWarning,
            stacklevel=2,
        )
    return out


@dataclass(frozen=True)
class MaxDecay:
    """The fastest decay any PI gives a plant.

    Attributes
    ----------
    sigma : float
        ``-min abscissa``: the region for any larger sigma is empty.
    kp, ki : float
        The controller that reaches it.
    attained : bool
        False when the best point lies on the edge of the largest window
        searched (the supremum may lie further out, or at infinity).
    """

    sigma: float
    kp: float
    ki: float
    attained: bool

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return dumps(self.to_dict())


def max_decay(plant: Plant, *, grid: int = 80, tol: float = 1e-8) -> MaxDecay:
    """The largest sigma for which some PI puts every root left of ``-sigma``.

    The spectral abscissa is minimised over (kp, ki): a grid over the
    stability region's window, then Nelder–Mead (it needs no gradient, and
    the abscissa is not smooth at its minimum, where roots collide) from the
    best grid points. The window is doubled while the best point sits on its
    edge.

    Parameters
    ----------
    plant : Plant
    grid : int
        Points per axis of the starting grid.
    tol : float
        Nelder–Mead tolerance, relative on the abscissa and absolute on the
        gains scaled to the window. The abscissa is only certified to about
        1e-10 of the roots' scale (less where roots collide, as they do at
        the optimum), so a tighter tolerance buys no accuracy, only
        iterations. The value returned is the certified abscissa at the
        controller returned.
    """
    plant = check_plant(plant)
    if isinstance(grid, bool) or not isinstance(grid, (int, np.integer)) or not 3 <= grid <= 2000:
        raise ArgumentError(f"grid: must be an integer in [3, 2000], got {grid!r}")
    if not (isinstance(tol, (int, float)) and 0.0 < tol < 1.0):
        raise ArgumentError(f"tol: must be a number in (0, 1), got {tol!r}")
    window = region(plant, 0.0).window
    for _ in range(5):
        value, kp, ki, on_edge = _minimise_abscissa(plant, window, grid, tol)
        if not on_edge:
            break
        kp0, kp1, ki0, ki1 = window
        w, h = kp1 - kp0, ki1 - ki0
        window = (kp0 - w / 2, kp1 + w / 2, ki0 - h / 2, ki1 + h / 2)
    return MaxDecay(sigma=-value, kp=kp, ki=ki, attained=not on_edge)


def _minimise_abscissa(
    plant: Plant, window: tuple[float, float, float, float], grid: int, tol: float
) -> tuple[float, float, float, bool]:
    """Least abscissa in the window: (value, kp, ki, whether it is on the edge)."""
    from scipy.optimize import minimize

    kp0, kp1, ki0, ki1 = window
    w, h = kp1 - kp0, ki1 - ki0
    gp, gi = np.meshgrid(np.linspace(kp0, kp1, grid), np.linspace(ki0, ki1, grid))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncertifiedWarning)
        a = np.nan_to_num(abscissa(plant, gp, gi).ravel(), nan=np.inf)

    def f(x: NDArray[np.float64]) -> float:
        # Scaled to the unit square so that one tolerance fits both gains; an
        # uncertified point (NaN) counts as no better than instability.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UncertifiedWarning)
            v = float(abscissa(plant, kp0 + x[0] * w, ki0 + x[1] * h))
        return v if math.isfinite(v) else math.inf

    scale = plant._core.frequency_scale()
    runs = [
        minimize(
            f,
            np.array([(gp.flat[k] - kp0) / w, (gi.flat[k] - ki0) / h]),
            method="Nelder-Mead",
            options={
                "xatol": tol,
                # Relative to the abscissa (its scale where it is near 0).
                "fatol": tol * max(abs(a[k]) if math.isfinite(a[k]) else 0.0, 1e-6 * scale),
                "maxiter": 1000,
            },
        )
        for k in np.argsort(a)[:4]
    ]
    best = min(runs, key=lambda r: r.fun)
    x, y = best.x
    return float(best.fun), float(kp0 + x * w), float(ki0 + y * h), min(x, y, 1 - x, 1 - y) < 0.02
