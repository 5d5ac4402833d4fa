"""Sweeps of the (kp, ki) plane: J, the achieved decay and the D-region mask on a grid."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _native
from ._arrays import finite_array
from ._json import dumps, jsonable
from .criterion import _check_w1, frequency_grid, sensitivity_peak
from .errors import ArgumentError
from .plant import Plant
from .region import _check_plant, _check_spec, contains

__all__ = ["Sweep", "SweepBest", "sweep"]


@dataclass(frozen=True)
class SweepBest:
    """The admissible controller of least J near the best grid point.

    Attributes
    ----------
    kp, ki, J, w_peak : float
        Refined off the grid (Nelder–Mead on J, kept inside the D-region).
    grid_kp, grid_ki, grid_J : float
        The best grid point it started from.
    """

    kp: float
    ki: float
    J: float
    w_peak: float
    grid_kp: float
    grid_ki: float
    grid_J: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class Sweep:
    """J and the achieved decay over a rectangular grid of controllers.

    Arrays have shape ``(len(ki), len(kp))``: rows follow ki, columns kp.

    Attributes
    ----------
    kp, ki : ndarray
        The grid's axes.
    w : ndarray
        The frequency grid on which the peaks were located.
    J : ndarray
        ``sup_{0<ω≤w1} |S(jω)|``, refined off the frequency grid; ``inf``
        where the loop is unstable.
    w_peak : ndarray
        Frequency of the peak (NaN where unstable, inf for the limit at ∞).
    abscissa : ndarray
        Largest real part of the closed-loop roots.
    admissible : ndarray of bool
        Every root in the D-region (``Re s < -sigma``, and the ζ sector).
    best : SweepBest or None
        The least J over admissible points, refined; None if none is admissible.
    """

    plant: Plant
    sigma: float
    zeta: float | None
    w1: float
    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    w: NDArray[np.float64]
    J: NDArray[np.float64]
    w_peak: NDArray[np.float64]
    abscissa: NDArray[np.float64]
    admissible: NDArray[np.bool_]
    best: SweepBest | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "plant": self.plant.to_dict(),
            "sigma": self.sigma,
            "zeta": self.zeta,
            "w1": None if math.isinf(self.w1) else self.w1,
            "kp": self.kp.tolist(),
            "ki": self.ki.tolist(),
            "J": jsonable(self.J),
            "w_peak": jsonable(self.w_peak),
            "abscissa": jsonable(self.abscissa),
            "admissible": self.admissible.tolist(),
            "best": None if self.best is None else self.best.to_dict(),
        }

    def to_json(self) -> str:
        return dumps(self.to_dict())


def _axis(values: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.ascontiguousarray(finite_array(values, name))
    if a.ndim != 1 or len(a) < 2:
        raise ArgumentError(f"{name}: must be a 1-D grid of at least 2 values, got shape {a.shape}")
    if not np.all(np.diff(a) > 0):
        raise ArgumentError(f"{name}: grid values must be strictly increasing")
    return a


def _refine_best(
    plant: Plant,
    sigma: float,
    zeta: float | None,
    w1: float,
    w: NDArray,
    start: tuple,
    steps: tuple,
) -> tuple[float, float, float, float]:
    """Nelder–Mead on J from the best grid point, inside the D-region."""
    from scipy.optimize import minimize

    (kp0, ki0), (dkp, dki) = start, steps

    def f(x: NDArray[np.float64]) -> float:
        kp, ki = kp0 + x[0] * dkp, ki0 + x[1] * dki
        if not contains(plant, kp, ki, sigma=sigma, zeta=zeta):
            return math.inf
        return float(sensitivity_peak(plant, kp, ki, w1=w1, w=w)[0])

    simplex = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]])
    r = minimize(
        f,
        np.zeros(2),
        method="Nelder-Mead",
        options={"initial_simplex": simplex, "xatol": 1e-6, "fatol": 1e-12, "maxiter": 400},
    )
    kp, ki = kp0 + r.x[0] * dkp, ki0 + r.x[1] * dki
    j, wp = sensitivity_peak(plant, kp, ki, w1=w1, w=w)
    return float(kp), float(ki), float(j), float(wp)


def local_minima(j: NDArray[np.float64], k: int) -> list[tuple[int, int]]:
    """Up to k grid points no higher than their 8 neighbours, least J first."""
    pad = np.pad(j, 1, constant_values=np.inf)
    rows, cols = j.shape
    is_min = np.isfinite(j)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                is_min &= j <= pad[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
    idx = np.argwhere(is_min)
    order = np.argsort(j[is_min])
    return [tuple(idx[o]) for o in order[:k]]


def grid_j(
    plant: Plant,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    sigma: float,
    zeta: float | None,
    w1: float,
    w: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """J and the D-region mask over ``kp × ki`` (checked axes), without the
    refined best; and the frequency grid used."""
    if w is None:
        corners_p = np.array([kp[0], kp[-1], kp[0], kp[-1]])
        corners_i = np.array([ki[0], ki[0], ki[-1], ki[-1]])
        w = frequency_grid(plant, corners_p, corners_i, w1=w1)
    j, _, _, ok = _native.sweep(plant.num, plant.den, plant.delay, kp, ki, w, w1, sigma, zeta)
    shape = (len(ki), len(kp))
    return j.reshape(shape), ok.reshape(shape), w


def sweep(
    plant: Plant,
    kp: ArrayLike,
    ki: ArrayLike,
    *,
    sigma: float = 0.0,
    zeta: float | None = None,
    w1: float = math.inf,
    w: ArrayLike | None = None,
) -> Sweep:
    """J, the abscissa and the D-region mask over the grid ``kp × ki``.

    Parameters
    ----------
    plant : Plant
    kp, ki : array_like
        1-D increasing grids.
    sigma, zeta : float
        The D-region of ``admissible`` and of ``best``.
    w1 : float, default inf
        Band edge of J.
    w : array_like, optional
        Frequency grid; default :func:`hinfpi.frequency_grid` over the
        grid's controllers (see there for how it is chosen).

    Notes
    -----
    Memory is O(grid + frequencies): ``G(jω)`` is computed once per
    frequency; each (controller, frequency) pair costs four fused
    multiply-adds in the core, with no grid × frequency temporaries.
    """
    plant = _check_plant(plant)
    sigma, zeta = _check_spec(sigma, zeta)
    w1 = _check_w1(w1, plant)
    kp, ki = _axis(kp, "kp"), _axis(ki, "ki")
    if w is None:
        corners_p = np.array([kp[0], kp[-1], kp[0], kp[-1]])
        corners_i = np.array([ki[0], ki[0], ki[-1], ki[-1]])
        w = frequency_grid(plant, corners_p, corners_i, w1=w1)
    else:
        w = np.ascontiguousarray(finite_array(w, "w").ravel())
    j, wp, a, ok = _native.sweep(plant.num, plant.den, plant.delay, kp, ki, w, w1, sigma, zeta)
    shape = (len(ki), len(kp))
    j, wp, a, ok = (x.reshape(shape) for x in (j, wp, a, ok))
    best = None
    candidates = np.where(ok & np.isfinite(j), j, np.inf)
    if np.isfinite(candidates).any():
        r, c = np.unravel_index(np.argmin(candidates), shape)
        steps = (kp[1] - kp[0], ki[1] - ki[0])
        refined = _refine_best(plant, sigma, zeta, w1, w, (kp[c], ki[r]), steps)
        if refined[2] > j[r, c]:  # never worse than the grid
            refined = (float(kp[c]), float(ki[r]), float(j[r, c]), float(wp[r, c]))
        best = SweepBest(*refined, float(kp[c]), float(ki[r]), float(j[r, c]))
    for x in (j, wp, a, ok):
        x.setflags(write=False)
    return Sweep(plant, sigma, zeta, w1, kp, ki, w, j, wp, a, ok, best)
