"""Robustness against load rejection: the measured map of a design's window
and the Pareto front of J against load IAE among the controllers that meet
the specification (the view of Garpinger, Hägglund and Åström, and of
Grimholt and Skogestad: the engineer picks a point on the front)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._json import dumps, jsonable
from .plant import Plant
from .sweep import grid_j
from .timesweep import TimeSweep, time_sweep

__all__ = ["Tradeoff", "tradeoff", "pareto_front", "GRID"]

#: Points per axis of the map.
GRID = 80


@dataclass(frozen=True, eq=False)
class Tradeoff:
    """The measured map of a window and its J–load-IAE front.

    Attributes
    ----------
    measured : TimeSweep
        The responses over the window's grid.
    J : ndarray
        J over the same grid (``inf`` off the D-region).
    feasible : ndarray of bool
        In the D-region (stable for sigma = 0) and meeting the measured
        bounds.
    settling_time, overshoot : float or None
        The bounds.
    front : ndarray, shape (m, 4)
        The non-dominated feasible controllers, rows (kp, ki, J, load IAE),
        by increasing J (and so decreasing load IAE); the extra controllers
        given (the optimum) take part.
    plane : TimeSweep or None
        The measured map of the plotted window, finer there.
    """

    measured: TimeSweep
    J: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    settling_time: float | None
    overshoot: float | None
    front: NDArray[np.float64]
    plane: TimeSweep | None = None

    def plane_feasible(self) -> NDArray[np.bool_] | None:
        """Where the plotted window's controllers meet the measured bounds."""
        if self.plane is None:
            return None
        return self.plane.meets(self.settling_time, self.overshoot)

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "settling_time": self.settling_time,
                "overshoot": self.overshoot,
                "front": {
                    name: self.front[:, k] for k, name in enumerate(("kp", "ki", "J", "load_iae"))
                },
            }
        )

    def to_json(self) -> str:
        return dumps(self.to_dict())


def pareto_front(
    kp: NDArray, ki: NDArray, j: NDArray, iae: NDArray, ok: NDArray
) -> NDArray[np.float64]:
    """Rows (kp, ki, J, IAE) of the points of `ok` that no other point beats
    in both J and IAE, by increasing J."""
    pts = np.column_stack([kp[ok], ki[ok], j[ok], iae[ok]])
    pts = pts[np.isfinite(pts[:, 2]) & np.isfinite(pts[:, 3])]
    pts = pts[np.lexsort((pts[:, 3], pts[:, 2]))]
    keep = []
    best = np.inf
    for k, row in enumerate(pts):
        if row[3] < best:
            keep.append(k)
            best = row[3]
    return pts[keep]


def tradeoff(
    plant: Plant,
    window: tuple[float, float, float, float],
    *,
    settling_time: float | None,
    overshoot: float | None,
    sigma: float,
    zeta: float | None,
    w1: float,
    n: int = GRID,
    plane: tuple[float, float, float, float] | None = None,
    extra: NDArray[np.float64] | None = None,
) -> Tradeoff:
    """The measured map over `window` (kp0, kp1, ki0, ki1) on an n x n grid,
    J, the feasible set and its front (with the `extra` rows (kp, ki, J,
    load IAE), feasible ones); and the measured map of `plane`."""
    kp = np.linspace(window[0], window[1], n)
    ki = np.linspace(window[2], window[3], n)
    j, admissible, _ = grid_j(plant, kp, ki, sigma, zeta, w1)
    horizon = None if settling_time is None else 10.0 * settling_time
    measured = time_sweep(plant, kp, ki, max_horizon=horizon)
    feasible = admissible & measured.meets(settling_time, overshoot)
    gp, gi = np.meshgrid(kp, ki)
    cols = [gp[feasible], gi[feasible], j[feasible], measured.load_iae[feasible]]
    if extra is not None and len(extra):
        cols = [np.concatenate([c, extra[:, k]]) for k, c in enumerate(cols)]
    front = pareto_front(*cols, np.ones(len(cols[0]), dtype=bool))
    fine = None
    if plane is not None:
        axes = (np.linspace(plane[0], plane[1], 2 * n), np.linspace(plane[2], plane[3], 2 * n))
        fine = time_sweep(plant, *axes, max_horizon=horizon)
    for a in (j, feasible, front):
        a.setflags(write=False)
    return Tradeoff(measured, j, feasible, settling_time, overshoot, front, fine)


def spread(front: NDArray[np.float64], n: int) -> list[tuple[float, float]]:
    """n points of the front evenly spread in J (ends included), distinct."""
    if len(front) == 0:
        return []
    targets = np.linspace(front[0, 2], front[-1, 2], n)
    picks = sorted({int(np.argmin(np.abs(front[:, 2] - t))) for t in targets})
    return [(float(front[k, 0]), float(front[k, 1])) for k in picks]
