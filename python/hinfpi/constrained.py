"""The least J under measured constraints: the settling time and overshoot of
the simulated reference step (exact delay), not the decay rule.

The feasible set is ragged: the settling time jumps where an oscillation
peak crosses the band, so a local search from one point is not trusted. The
search is a coarse grid of the region, then nested grids around the best
feasible points and the near misses (a sliver of the feasible set may pass
between the coarse points), and the answer is checked by its own simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .criterion import sensitivity_peak
from .errors import SpecificationError
from .family import Family, members
from .plant import Plant
from .region import contains_quietly
from .responses import StepResponse, default_horizon, measured, simulated
from .sweep import grid_j, local_minima
from .timesweep import measure_pairs

__all__ = ["Spec", "measured_optimum", "ZOOM_LEVELS", "ZOOM_GRID"]

#: Nested grids around each start; each has ZOOM_GRID points per axis over
#: four cells of the grid before, so the cell shrinks 5-fold per level.
ZOOM_LEVELS = 6
ZOOM_GRID = 21
#: Most moves of a nested grid along the feasible set before it shrinks.
MAX_MOVES = 40
#: The simulations' horizon, in settling times asked for (see Spec.horizon).
HORIZON_FACTOR = 10.0
#: The answer meets the bounds with this relative margin (see Spec.meets).
MARGIN = 1e-6
#: Grid points, least J first, whose own simulation is tried in turn.
VERIFY_TRIES = 25
#: Starts of the search for the fastest settling time, and how often its
#: horizon may grow, tenfold at most each time (see _fastest).
FASTEST_STARTS = 3
FASTEST_ROUNDS = 6
#: Seeds that do not meet the specification yet start nested grids too, if
#: they miss it by at most this factor (see _objective): a feasible set
#: thinner than a cell shows on the coarse grid as near misses.
SLACK = 1.5


@dataclass(frozen=True)
class Spec:
    """A measured specification and the region it lives in."""

    settling_time: float | None
    overshoot: float | None
    sigma: float
    zeta: float | None
    w1: float
    band: float = 0.02

    @property
    def horizon(self) -> float | None:
        """The longest simulation: a loop still in the band at 10 times the
        settling time asked for (its fast modes long gone, the slow ones only
        decaying) is taken as settled; without a settling time, each loop's
        own horizon."""
        if self.settling_time is None:
            return None
        return HORIZON_FACTOR * self.settling_time

    def meets(self, settling: NDArray, overshoot: NDArray) -> NDArray[np.bool_]:
        """Within the bounds less a relative MARGIN: the answer sits on an
        edge of the feasible set, and another simulation of it (another time
        grid: the catalogue's, the user's) must measure it within them too."""
        ok = np.ones(np.shape(settling), dtype=bool)
        if self.settling_time is not None:
            ok &= settling <= self.settling_time * (1.0 - MARGIN)
        if self.overshoot is not None:
            ok &= overshoot <= self.overshoot * (1.0 - MARGIN)
        return ok


@dataclass(frozen=True)
class _Grid:
    """One grid's J, D-region mask and measures (inf off the region)."""

    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    J: NDArray[np.float64]
    settling: NDArray[np.float64]
    overshoot: NDArray[np.float64]
    feasible: NDArray[np.bool_]


def _evaluate(
    plant: Plant | Family, spec: Spec, kp: NDArray, ki: NDArray, horizon: float | None
) -> _Grid:
    """The grid's J, mask and measures over `horizon` at most (None: each
    loop's own); for a family the worst member's J, the joint mask, the
    slowest settling time and the largest overshoot."""
    j, admissible, _ = grid_j(plant, kp, ki, spec.sigma, spec.zeta, spec.w1)
    settling = np.full(j.shape, np.inf)
    overshoot = np.full(j.shape, np.inf)
    gp, gi = np.meshgrid(kp, ki)
    if admissible.any():
        # Only loops of the (joint) region are simulated.
        m = [
            measure_pairs(p, gp[admissible], gi[admissible], band=spec.band, max_horizon=horizon)
            for p in members(plant)
        ]
        settling[admissible] = np.maximum.reduce([x["settling_time"] for x in m])
        overshoot[admissible] = np.maximum.reduce([x["overshoot"] for x in m])
    feasible = admissible & np.isfinite(j) & spec.meets(settling, overshoot)
    return _Grid(kp, ki, j, settling, overshoot, feasible)


def _axes(center: tuple[float, float], cell: tuple[float, float]) -> tuple[NDArray, NDArray]:
    half = (ZOOM_GRID - 1) // 2
    return tuple(  # type: ignore[return-value]
        c + d * np.arange(-half, half + 1) * 4.0 / (ZOOM_GRID - 1)
        for c, d in zip(center, cell, strict=True)
    )


def _pick(g: _Grid, value: NDArray, mask: NDArray) -> tuple[float, float, float] | None:
    v = np.where(mask, value, np.inf)
    if not np.isfinite(v).any():
        return None
    r, c = np.unravel_index(np.argmin(v), v.shape)
    return float(g.kp[c]), float(g.ki[r]), float(v[r, c])


def _zoom(
    plant: Plant | Family,
    spec: Spec,
    start: tuple[float, float],
    cell: tuple[float, float],
    objective: Callable[[_Grid], tuple[NDArray, NDArray]],
    horizon: float | None,
) -> tuple[tuple[float, float, float], _Grid]:
    """Nested grids around `start`, each centred on the best point so far
    under `objective` (values and the mask where they count). A best point
    on a grid's edge moves the grid there at the same cell (a pattern
    search, to follow thin slivers of the feasible set); an inner one
    shrinks the cell 5-fold, ZOOM_LEVELS times."""
    best = (start[0], start[1], math.inf)
    levels = moves = 0
    while levels < ZOOM_LEVELS:
        g = _evaluate(plant, spec, *_axes(best[:2], cell), horizon)
        found = _pick(g, *objective(g))
        if found is not None and found[2] < best[2]:
            on_edge = found[0] in (g.kp[0], g.kp[-1]) or found[1] in (g.ki[0], g.ki[-1])
            best = found
            if on_edge and moves < MAX_MOVES:
                moves += 1
                continue
        cell = (cell[0] * 4.0 / (ZOOM_GRID - 1), cell[1] * 4.0 / (ZOOM_GRID - 1))
        levels += 1
    return best, g


def _starts(g: _Grid, value: NDArray, mask: NDArray, k: int) -> list[tuple[float, float]]:
    """Up to k feasible grid points no worse than their feasible neighbours."""
    idx = local_minima(np.where(mask, value, np.inf), k)
    return [(float(g.kp[c]), float(g.ki[r])) for r, c in idx]


def _own_response(plant: Plant, spec: Spec, kp: float, ki: float) -> StepResponse:
    """The reference step by :func:`hinfpi.step_response`'s RK4, measured on
    its samples (another scheme than the sweep's), over its own horizon, at
    most the spec's. With an overshoot bound, over twice those: the slowest
    mode is then down to (band/50)², so a late bump cannot hide beyond the
    end."""
    stretch = 1.0 if spec.overshoot is None else 2.0
    span = stretch * default_horizon(plant, kp, ki, spec.band)
    if spec.horizon is not None:
        span = min(span, stretch * spec.horizon)
    t = np.linspace(0.0, span, 2001)
    return simulated(plant, kp, ki, t, "reference", spec.band, engine=False)


def _verified(plant: Plant | Family, spec: Spec, kp: float, ki: float) -> dict[str, float] | None:
    """The point's own simulation (:func:`hinfpi.step_response`) and region
    test, of every member; None if one misses. The worst settling time and
    overshoot over the members."""
    if not contains_quietly(plant, kp, ki, sigma=spec.sigma, zeta=spec.zeta):
        return None
    worst = {"settling_time": -math.inf, "overshoot": -math.inf}
    for p in members(plant):
        r = _own_response(p, spec, kp, ki)
        if not spec.meets(np.array(r.settling_time), np.array(r.overshoot)):
            return None
        worst = {k: max(v, getattr(r, k)) for k, v in worst.items()}
    return worst


def _fastest(plant: Plant | Family, spec: Spec, coarse: _Grid) -> tuple[float, float, float]:
    """The least measured settling time over the region (nested grids from
    the coarse grid's FASTEST_STARTS fastest local minima), of controllers
    within the overshoot bound if one is given (else of all): (settling
    time, kp, ki). Each candidate is measured again by its own run
    (:func:`hinfpi.step_response`'s engine, `responses.measured`), and the
    least of those is the answer: the infimum sits where a peak grazes the
    band, a knife edge, and what is reported holds for its controller.

    The maps' horizon is at least HORIZON_FACTOR times the fastest time
    found, whatever Ts was asked for: cut at 10 Ts for a small Ts, a loop
    may leave the band after the end, and the cut map had the CSTR's
    fastest at 40.2 s for a controller settling at 76.5 s (hostile finding)."""

    def mask(g: _Grid) -> NDArray[np.bool_]:
        ok = np.isfinite(g.settling)
        if spec.overshoot is not None and (ok & (g.overshoot <= spec.overshoot)).any():
            ok &= g.overshoot <= spec.overshoot
        return ok

    horizon, g = spec.horizon, coarse
    for _ in range(FASTEST_ROUNDS):
        found = _pick(g, g.settling, mask(g))
        if horizon is None or (
            found is not None and HORIZON_FACTOR * found[2] <= horizon * (1.0 + 1e-9)
        ):
            break
        # Nothing settles within the horizon: ten times as long.
        horizon = HORIZON_FACTOR * (horizon if found is None else found[2])
        g = _evaluate(plant, spec, g.kp, g.ki, horizon)
    best = (math.inf, math.nan, math.nan)
    for start in _starts(g, g.settling, mask(g), FASTEST_STARTS):
        _, last = _zoom(
            plant, spec, start, _cell(g, start), lambda x: (x.settling, mask(x)), horizon
        )
        ok = mask(last)
        order = np.argsort(np.where(ok, last.settling, np.inf), axis=None)[:VERIFY_TRIES]
        for flat in order:
            r, c = np.unravel_index(flat, last.settling.shape)
            if not ok[r, c]:
                break
            kp, ki = float(last.kp[c]), float(last.ki[r])
            own_runs = [measured(p, kp, ki, spec.band, max_horizon=horizon) for p in members(plant)]
            own = max(math.inf if m is None else m["settling_time"] for m in own_runs)
            if own < best[0]:
                best = (own, kp, ki)
    return best


def _ki_axis(y0: float, y1: float, n: int) -> NDArray[np.float64]:
    """n even values over [y0, y1], and, when the box reaches ki = 0, n/3
    geometric ones down to y1/1e4: weak integral action is where slow but
    well-damped controllers live, often a sliver thinner than a cell."""
    even = np.linspace(y0, y1, n)
    if not (y1 > 0 and y0 < 1e-4 * y1):
        return even
    return np.unique(np.concatenate([even, np.geomspace(1e-4 * y1, y1, max(n // 3, 3))]))


def _cell(g: _Grid, at: tuple[float, float]) -> tuple[float, float]:
    """The grid's spacing around the point `at` (the axes may be uneven)."""

    def gap(axis: NDArray, value: float) -> float:
        k = int(np.clip(np.searchsorted(axis, value), 1, len(axis) - 1))
        return float(axis[k] - axis[k - 1])

    return gap(g.kp, at[0]), gap(g.ki, at[1])


def _objective(spec: Spec, g: _Grid) -> tuple[NDArray, NDArray[np.bool_]]:
    """One value to minimise over a grid, and where it is defined: -1/J
    where the specification is met (J >= 1: in [-1, 0), least for the least
    J), else by how much it is missed, the larger of settling/Ts and
    (overshoot + 1)/(bound + 1) in %, at least about 1. Nested grids from a
    near miss so close in on the feasible set, then on its least J."""
    miss = np.zeros(g.J.shape)
    if spec.settling_time is not None:
        miss = np.maximum(miss, g.settling / spec.settling_time)
    if spec.overshoot is not None:
        miss = np.maximum(miss, (g.overshoot + 1.0) / (spec.overshoot + 1.0))
    with np.errstate(divide="ignore"):
        value = np.where(g.feasible, -1.0 / g.J, miss)
    return value, np.isfinite(value)


def _seeds(spec: Spec, g: _Grid, k: int) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Grid indices (row, column) of up to k feasible local minima of J (as
    `_objective` orders them), and of up to k near misses, local minima of
    the miss within SLACK: each lies apart from the feasible points (a
    feasible neighbour would be lower), so it may hide a sliver of the
    feasible set the grid passes between (two slivers of
    1/(s²+0.1s+1) e^{-0.2s} at Ts = 60, J 12.1 and 9.8: the coarse grid saw
    only the worse, hostile finding)."""
    value, ok = _objective(spec, g)
    minima = local_minima(np.where(ok, value, np.inf), value.size)
    met = [(r, c) for r, c in minima if value[r, c] < 0][:k]
    near = [(r, c) for r, c in minima if 0 <= value[r, c] <= SLACK][:k]
    return met, near


def _around(g: _Grid, r: int, c: int) -> float:
    """The least J of a grid point and its 8 neighbours: J is smooth, so a
    sliver of the feasible set between them has no less, about."""
    return float(np.min(g.J[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2]))


def measured_optimum(
    plant: Plant | Family,
    spec: Spec,
    bounds: tuple[float, float, float, float],
    grid: int,
    starts: int,
    *,
    clipped: bool = False,
) -> tuple[float, float, float, float, dict[str, Any]]:
    """(kp, ki, J, w_peak, certificate): the least J over the region's
    controllers whose measured response meets `spec`, searched in `bounds`.
    For a family: the least worst-case J over the controllers of the joint
    region whose response meets `spec` for every member.

    Raises
    ------
    SpecificationError
        When no controller of the region meets it; the error carries the
        fastest settling time found and its controller.
    """
    x0, x1, y0, y1 = bounds
    coarse = _evaluate(plant, spec, np.linspace(x0, x1, grid), _ki_axis(y0, y1, grid), spec.horizon)
    feasible = coarse.feasible
    met, near = _seeds(spec, coarse, starts)
    runs: list[dict[str, Any]] = []

    def run(start: tuple[float, float]) -> None:
        cell = _cell(coarse, start)
        best, last = _zoom(plant, spec, start, cell, lambda g: _objective(spec, g), spec.horizon)
        # A near miss whose nested grids found nothing feasible is no run.
        if best[2] < 0:
            runs.append({"start": start, "end": best[:2], "grid_J": -1.0 / best[2], "last": last})

    for r, c in met:
        run((float(coarse.kp[c]), float(coarse.ki[r])))
    for r, c in near:
        # Only where a sliver could beat the best so far.
        if not runs or _around(coarse, r, c) < min(x["grid_J"] for x in runs):
            run((float(coarse.kp[c]), float(coarse.ki[r])))
    if not runs:
        # The feasible set may be thinner than a cell: close in on the
        # fastest controller, and start there if it meets the specification.
        ts, kp, ki = _fastest(plant, spec, coarse)
        if math.isfinite(ts) and _verified(plant, spec, kp, ki) is not None:
            run((kp, ki))
        if not runs:
            raise _infeasible(spec, ts, kp, ki, bounds if clipped else None)
    runs.sort(key=lambda r: r["grid_J"])
    # The nested grids' best points, then the coarse grid's: a point whose
    # own simulation misses (a late bump, a grazing peak) passes the turn.
    tries = [(run["last"], VERIFY_TRIES) for run in runs] + [(coarse, 4 * VERIFY_TRIES)]
    for last, count in tries:
        order = np.argsort(np.where(last.feasible, last.J, np.inf), axis=None)[:count]
        for flat in order:
            r, c = np.unravel_index(flat, last.J.shape)
            if not last.feasible[r, c]:
                break
            kp, ki = float(last.kp[c]), float(last.ki[r])
            check = _verified(plant, spec, kp, ki)
            if check is None:
                continue
            peak = sensitivity_peak(plant, kp, ki, w1=spec.w1)
            j, wp = peak[0], peak[1]
            certificate = {
                "active": _active(spec, last, r, c),
                "method": "coarse grid of the region, nested grids around the best feasible "
                "points and the near misses, verified by the answer's own simulation",
                "grid": grid,
                "grid_feasible": int(feasible.sum()),
                "zoom_levels": ZOOM_LEVELS,
                "zoom_grid": ZOOM_GRID,
                "final_cell": (
                    float(last.kp[1] - last.kp[0]),
                    float(last.ki[1] - last.ki[0]),
                ),
                "runs": [
                    {"start": r_["start"], "end": r_["end"], "J": r_["grid_J"]} for r_ in runs
                ],
                "time_sweep": {
                    "settling_time": float(last.settling[r, c]),
                    "overshoot": float(last.overshoot[r, c]),
                },
                "step_response": check,
            }
            return kp, ki, float(j), float(wp), certificate
    ts, kp, ki = _fastest(plant, spec, coarse)
    raise _infeasible(spec, ts, kp, ki, bounds if clipped else None)


def _active(spec: Spec, g: _Grid, r: int, c: int) -> list[str]:
    """The constraints that bind at grid point (r, c): those that the
    neighbours of lower J violate. With the settling time's jumps a bound can
    bind without being met with equality."""
    rows, cols = g.J.shape
    better = [
        (i, k)
        for i in range(max(r - 1, 0), min(r + 2, rows))
        for k in range(max(c - 1, 0), min(c + 2, cols))
        if (i, k) != (r, c) and g.J[i, k] < g.J[r, c]
    ]
    active = []
    if spec.settling_time is not None and any(
        g.settling[i, k] > spec.settling_time for i, k in better
    ):
        active.append("settling_time")
    if spec.overshoot is not None and any(g.overshoot[i, k] > spec.overshoot for i, k in better):
        active.append("overshoot")
    # Off the region the measures are inf; with sigma > 0 that is the sigma bound.
    if spec.sigma > 0 and any(np.isinf(g.settling[i, k]) for i, k in better):
        active.append("sigma")
    return active


def _infeasible(
    spec: Spec,
    ts: float,
    kp: float,
    ki: float,
    window: tuple[float, float, float, float] | None,
) -> SpecificationError:
    """The error saying nothing meets `spec`, and the fastest found; with the
    window searched when the region runs past it (faster PIs may lie beyond:
    1/(s²+0.2s+1) settles in 39.2 s at kp = 3000, past a window to kp = 274,
    hostile finding)."""
    what = []
    if spec.settling_time is not None:
        what.append(f"settles within {spec.settling_time:.4g}")
    if spec.overshoot is not None:
        what.append(f"overshoots by at most {spec.overshoot:.4g} %")
    name = "settling_time" if spec.settling_time is not None else "overshoot"
    where = f"with every root left of -{spec.sigma:.4g}" if spec.sigma > 0 else "stabilising"
    if math.isfinite(ts):
        reach = (
            f"the fastest measured settling time of a {where} PI is {ts:.4g}, "
            f"at kp = {kp:.6g}, ki = {ki:.6g}"
        )
    else:
        cut = "" if spec.horizon is None else f" within {spec.horizon:.4g} of simulation"
        reach = f"no {where} PI was found to settle at all{cut}"
    where = "for this plant"
    if window is not None:
        where = (
            f"with kp in [{window[0]:.4g}, {window[1]:.4g}] and ki in "
            f"[{window[2]:.4g}, {window[3]:.4g}] (the window searched: the region runs past "
            "it, and faster PIs may lie beyond)"
        )
    return SpecificationError(f"{name}: no PI {' and '.join(what)} {where}; {reach}", ts, kp, ki)
