"""Sweeps of the (kp, ki) plane: J, the achieved decay and the D-region mask on a grid."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._json import dumps, jsonable
from .checks import check_grid, check_plant, check_spec, check_w1
from .criterion import frequency_grid, given_grid, member_grids, sensitivity_peak
from .family import Family, members
from .plant import Plant

#: Bytes a controller of a sweep takes at its peak (maps, masks, the core's
#: scratch; 37 measured 2000 x 2000 on the CSTR), for the size check.
SWEEP_BYTES = 64

__all__ = ["Sweep", "FamilySweep", "SweepBest", "sweep"]


@dataclass(frozen=True)
class SweepBest:
    """The admissible controller of least J near the best grid point.

    Attributes
    ----------
    kp, ki, J, w_peak : float
        Refined off the grid (Nelder–Mead on J, kept inside the D-region and
        within one grid step of the best grid point in kp and in ki).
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
        Frequency of the peak (NaN where unstable, inf for the limit at ∞, 0
        for the limit at ω → 0 of a P loop).
    abscissa : ndarray
        Largest real part of the closed-loop roots (the largest over the
        members of a family). Computed on first use: it costs a root search at
        every point, which J and the masks do not need.
    admissible : ndarray of bool
        Every root in the D-region (``Re s < -sigma``, and the ζ sector).
    best : SweepBest or None
        The least J over admissible points, refined; None if none is admissible.
    """

    plant: Plant | Family
    sigma: float
    zeta: float | None
    w1: float
    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    w: NDArray[np.float64] | tuple[NDArray[np.float64], ...]
    J: NDArray[np.float64]
    w_peak: NDArray[np.float64]
    admissible: NDArray[np.bool_]
    best: SweepBest | None

    @functools.cached_property
    def abscissa(self) -> NDArray[np.float64]:
        from .roots import abscissa

        a = abscissa(self.plant, self.kp[None, :], self.ki[:, None])
        a.setflags(write=False)
        return a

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


@dataclass(frozen=True, eq=False)
class FamilySweep(Sweep):
    """A sweep of a :class:`~hinfpi.Family`: ``J`` is the worst member's,
    ``abscissa`` the largest, ``admissible`` the joint mask, ``best`` the
    least worst-case J; ``w`` holds one frequency grid per member.

    Attributes
    ----------
    member : ndarray of int
        The index of the member that attains J at each point.
    """

    member: NDArray[np.intp]

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "member": self.member.tolist()}


def _refine_best(
    objective: Callable[[float, float], float], start: tuple, steps: tuple
) -> tuple[float, float]:
    """Nelder–Mead on ``objective(kp, ki)`` (J, inf off the D-region) from
    the best grid point, in grid-step units, kept within one step of it: J
    falls towards 1 as the gains fall to 0, and an unbounded search walked
    there (J = 1.0000000000016 at kp = 2e-12 for 1.955 on the grid)."""
    from scipy.optimize import minimize

    (kp0, ki0), (dkp, dki) = start, steps

    def near(x: NDArray[np.float64]) -> float:
        if max(abs(x[0]), abs(x[1])) > 1.0:
            return math.inf
        return objective(kp0 + x[0] * dkp, ki0 + x[1] * dki)

    simplex = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]])
    r = minimize(
        near,
        np.zeros(2),
        method="Nelder-Mead",
        options={"initial_simplex": simplex, "xatol": 1e-6, "fatol": 1e-12, "maxiter": 400},
    )
    return float(kp0 + r.x[0] * dkp), float(ki0 + r.x[1] * dki)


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


def grid_maps(
    plant: Plant | Family,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    sigma: float,
    zeta: float | None,
    w1: float,
    w: Any = None,
) -> tuple[NDArray, NDArray, NDArray[np.bool_], NDArray[np.intp] | None, Any]:
    """J, w_peak, the D-region mask and the worst member over ``kp × ki``
    (checked axes), without the refined best; and the frequency grid used.
    For a family: the worst member's J and its w_peak, the joint mask, and
    the grids as a tuple, one per member; each member's default grid is its
    own. A single plant has no member map (None)."""
    plants = members(plant)
    given = member_grids(plant, w) if isinstance(plant, Family) else [w]
    shape = (len(ki), len(kp))
    maps, grids = [], []
    for p, g in zip(plants, given, strict=True):
        if g is None:
            corners_p = np.array([kp[0], kp[-1], kp[0], kp[-1]])
            corners_i = np.array([ki[0], ki[0], ki[-1], ki[-1]])
            g = frequency_grid(p, corners_p, corners_i, w1=w1)
        else:
            g = given_grid(p, g, w1)
        j, wp, _, ok = p._core.sweep((g, w1), (sigma, zeta), kp, ki, False)
        maps.append([x.reshape(shape) for x in (j, wp, ok)])
        grids.append(g)
    if not isinstance(plant, Family):
        j, w_peak, ok = maps[0]
        return j, w_peak, ok, None, grids[0]
    j = np.stack([m[0] for m in maps])
    member = np.argmax(j, axis=0)
    pick = member[None]
    worst_j = np.take_along_axis(j, pick, 0)[0]
    w_peak = np.take_along_axis(np.stack([m[1] for m in maps]), pick, 0)[0]
    ok = np.logical_and.reduce([m[2] for m in maps])
    return worst_j, w_peak, ok, member, tuple(grids)


def grid_j(
    plant: Plant | Family,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    sigma: float,
    zeta: float | None,
    w1: float,
    w: Any = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], Any]:
    """J and the D-region mask over ``kp × ki`` (the worst member's J and the
    joint mask for a family), and the frequency grid used."""
    j, _, ok, _, w = grid_maps(plant, kp, ki, sigma, zeta, w1, w)
    return j, ok, w


def sweep(
    plant: Plant | Family,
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
    plant : Plant or Family
        For a :class:`~hinfpi.Family`, a :class:`FamilySweep`: the worst
        member's J at each point (and which member it is), the largest
        abscissa, the joint mask, and ``best`` the least worst-case J.
    kp, ki : array_like
        1-D increasing grids.
    sigma, zeta : float
        The D-region of ``admissible`` and of ``best``.
    w1 : float, default inf
        Band edge of J.
    w : array_like, optional
        Frequency grid; default :func:`hinfpi.frequency_grid` over the
        grid's controllers (see there for how it is chosen), per member. A
        given grid gets that function's points across each lightly damped
        pole or zero inside its span, and ``w1`` when finite (``Sweep.w`` is
        the grid used).

    Notes
    -----
    Memory is O(grid + frequencies): ``G(jω)`` is computed once per
    frequency; each (controller, frequency) pair costs four fused
    multiply-adds in the core, with no grid × frequency temporaries.
    """
    plants = [check_plant(p) for p in members(plant)]
    sigma, zeta = check_spec(sigma, zeta)
    for p in plants:
        w1 = check_w1(w1, p)
    kp, ki = check_grid(kp, ki, minimum=2, bytes_per_pair=SWEEP_BYTES)
    j, wp, ok, member, w = grid_maps(plant, kp, ki, sigma, zeta, w1, w)
    shape = j.shape

    # The arguments are checked: straight to the core, member by member (a
    # tenth of the public functions' cost, most of the refinement's time),
    # J as the map's cells have it (beside a delay, every grid minimum that
    # could hide a deeper dip refined: the same J to 1e-9 at a third of the
    # cover's cost); the point found is then covered.
    cores = [p._core for p in plants]
    grids = w if isinstance(plant, Family) else (w,)

    def objective(p: float, i: float) -> float:
        pair = (np.array([p]), np.array([i]))
        if not all(c.contains((sigma, zeta), *pair)[0][0] for c in cores):
            return math.inf
        return max(
            float(c.sensitivity_peak((g, w1), *pair, False)[0][0])
            for c, g in zip(cores, grids, strict=True)
        )

    best = None
    candidates = np.where(ok & np.isfinite(j), j, np.inf)
    if np.isfinite(candidates).any():
        r, c = np.unravel_index(np.argmin(candidates), shape)
        x, y = _refine_best(objective, (kp[c], ki[r]), (kp[1] - kp[0], ki[1] - ki[0]))
        peak = sensitivity_peak(plant, x, y, w1=w1, w=w)
        refined = (x, y, float(peak[0]), float(peak[1]))
        if refined[2] > j[r, c]:  # never worse than the grid
            refined = (float(kp[c]), float(ki[r]), float(j[r, c]), float(wp[r, c]))
        best = SweepBest(*refined, float(kp[c]), float(ki[r]), float(j[r, c]))
    for x_ in (j, wp, ok, member):
        if x_ is not None:
            x_.setflags(write=False)
    if isinstance(plant, Family):
        return FamilySweep(plant, sigma, zeta, w1, kp, ki, w, j, wp, ok, best, member)
    return Sweep(plant, sigma, zeta, w1, kp, ki, w, j, wp, ok, best)
