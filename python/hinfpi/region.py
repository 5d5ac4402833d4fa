"""D-decomposition: the region of (kp, ki) whose closed loop has every root
in the D-region ``Re s < -sigma`` (and in the damping sector ``-Re s > zeta|s|``).

The boundary curves come from the Rust core; shapely nodes them into the
cells of the plane, and one root count per cell (the core's Routh test or
certified quasi-polynomial roots) says which cells are admissible. No shape
is assumed.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from ._arrays import gain_pair, interval
from ._json import dumps
from .checks import check_plant, check_spec
from .errors import ArgumentError, UncertifiedWarning
from .family import Family
from .plant import Plant

__all__ = ["Curve", "Region", "region", "contains"]

#: Curve sampling: consecutive points near the window are closer than this
#: fraction of the window's spans.
SAMPLING_TOL = 1e-3
_MAX_POINTS = 400_000
# Curve ends are pushed this fraction of the spans past where they stop, so
# that they cross the line they end on and close their cells.
_OVERSHOOT = 1e-6
# The chord giving that direction reaches this fraction of the spans.
_CHORD = 1e-6


@dataclass(frozen=True, eq=False)
class Curve:
    """One boundary curve of the D-decomposition.

    Attributes
    ----------
    kind : {"complex", "real", "infinite"}
        Complex-root, real-root or infinite-root boundary.
    kp, ki : ndarray
        Points of the curve.
    s : ndarray of complex
        The closed-loop root that sits on the D-region's edge at each point
        (``-sigma + j omega`` on the shifted line; on the sector's ray for
        ``zeta``); ``-sigma`` on the real-root boundary, ``inf`` on the
        infinite-root boundary.
    member : str or None
        The family member whose boundary it is (None for a single plant).
    """

    kind: str
    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    s: NDArray[np.complex128]
    member: str | None = None

    @property
    def omega(self) -> NDArray[np.float64]:
        """The curve's parameter: the imaginary part of the boundary root."""
        return self.s.imag

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "kp": self.kp.tolist(),
            "ki": self.ki.tolist(),
            "s_real": self.s.real.tolist(),
            "s_imag": self.s.imag.tolist(),
            **({} if self.member is None else {"member": self.member}),
        }


@dataclass(frozen=True, eq=False)
class Region:
    """The admissible region of PI gains for one plant and D-region.

    Attributes
    ----------
    plant : Plant
    sigma : float
        Required decay: every root has ``Re s < -sigma``.
    zeta : float or None
        Minimum damping of the sector, if any.
    window : (kp_lo, kp_hi, ki_lo, ki_hi)
        The part of the plane that was decomposed.
    curves : tuple of Curve
        Boundary curves, sampled in the window.
    polygons : tuple of ndarray
        One closed ``(k, 2)`` array of (kp, ki) vertices per admissible cell.
    """

    plant: Plant | Family
    sigma: float
    zeta: float | None
    window: tuple[float, float, float, float]
    curves: tuple[Curve, ...]
    polygons: tuple[NDArray[np.float64], ...]
    geometry: Any = field(repr=False)

    @property
    def empty(self) -> bool:
        """True when no cell of the window is admissible."""
        return len(self.polygons) == 0

    @property
    def clipped(self) -> bool:
        """Whether the region runs past its window (unbounded, as for some
        delay-free plants in kp): its bounds are then the window's."""
        return not self.empty and _touches_edge(self.geometry, self.window)

    @property
    def bounds(self) -> tuple[float, float, float, float] | None:
        """``(kp_min, kp_max, ki_min, ki_max)`` of the admissible cells, or None."""
        if self.empty:
            return None
        x0, y0, x1, y1 = self.geometry.bounds
        return (x0, x1, y0, y1)

    def contains(self, kp: ArrayLike, ki: ArrayLike) -> NDArray[np.bool_]:
        """Whether every closed-loop root at (kp, ki) lies in the D-region.

        Decided by counting roots at each point (not from the polygons), so
        it holds outside the window too. Vectorised; kp and ki broadcast.
        """
        return contains(self.plant, kp, ki, sigma=self.sigma, zeta=self.zeta)

    def to_dict(self) -> dict[str, Any]:
        return {
            "plant": self.plant.to_dict(),
            "sigma": self.sigma,
            "zeta": self.zeta,
            "window": list(self.window),
            "bounds": None if self.bounds is None else list(self.bounds),
            "curves": [c.to_dict() for c in self.curves],
            "polygons": [p.tolist() for p in self.polygons],
        }

    def to_json(self) -> str:
        return dumps(self.to_dict())


def contains(
    plant: Plant | Family,
    kp: ArrayLike,
    ki: ArrayLike,
    *,
    sigma: float = 0.0,
    zeta: float | None = None,
) -> NDArray[np.bool_]:
    """True where every closed-loop root at (kp, ki) lies in the D-region.

    Rational loops: Routh–Hurwitz on the shifted polynomial (exact sign
    logic). Exact delay: the certified rightmost root of the quasi-polynomial.
    For a :class:`~hinfpi.Family`, true where it is for every member.

    Warns
    -----
    UncertifiedWarning
        Where a delay loop's root count cannot be certified in double
        precision (a root within rounding of ``Re s = -sigma``, as for a
        ki of about 1e-16 of the region's span): such points are reported
        outside.
    """
    out, uncertified = _membership(plant, kp, ki, sigma, zeta)
    if uncertified:
        warnings.warn(
            UncertifiedWarning(
                f"{uncertified} root count(s) could not be certified in double precision (a "
                f"closed-loop root within rounding of Re s = {-sigma:g}): those points are "
                "reported outside the region"
            ),
            stacklevel=2,
        )
    return out


def contains_quietly(
    plant: Plant | Family,
    kp: ArrayLike,
    ki: ArrayLike,
    *,
    sigma: float = 0.0,
    zeta: float | None = None,
) -> NDArray[np.bool_]:
    """:func:`contains` without its warning, for searches that probe the
    region's edge and verify what they find: an uncertified count is
    outside, as there."""
    return _membership(plant, kp, ki, sigma, zeta)[0]


def _membership(
    plant: Plant | Family, kp: ArrayLike, ki: ArrayLike, sigma: float, zeta: float | None
) -> tuple[NDArray[np.bool_], int]:
    """The mask, and how many root counts could not be certified."""
    if isinstance(plant, Family):
        parts = [_membership(p, kp, ki, sigma, zeta) for p in plant]
        return np.logical_and.reduce([m for m, _ in parts]), sum(n for _, n in parts)
    plant = check_plant(plant)
    sigma, zeta = check_spec(sigma, zeta)
    p, i, shape = gain_pair(kp, ki)
    out, uncertified = plant._core.contains((sigma, zeta), p, i)
    return out.reshape(shape), uncertified


def _edge_points(kind: str, value: float, t: NDArray[np.float64]) -> NDArray[np.complex128]:
    if kind == "line":
        return -value + 1j * t
    return t * (-value + 1j * math.sqrt(1.0 - value * value))


def _complex_boundary(
    plant: Plant,
    sigma: float,
    zeta: float | None,
    window: tuple[float, float, float, float],
    tol: float,
) -> Curve:
    """The complex-root boundary along every edge, as one curve."""
    rows, roots = [], []
    for kind, value, start, stop in plant._core.edges((sigma, zeta)):
        r = plant._core.crb((kind, value), (start, stop), window, tol, _MAX_POINTS)
        rows.append(r[:, 1:])
        roots.append(_edge_points(kind, value, r[:, 0]))
    kpki = np.concatenate(rows)
    return Curve("complex", kpki[:, 0].copy(), kpki[:, 1].copy(), np.concatenate(roots))


def _line_through(
    a: float, b: float, c: float, window: tuple[float, float, float, float]
) -> NDArray[np.float64] | None:
    """Two points of ``a kp + b ki + c = 0`` well beyond the window."""
    kp0, kp1, ki0, ki1 = window
    w, h = kp1 - kp0, ki1 - ki0
    if abs(b) * h > 1e-300 and abs(b) * h >= abs(a) * w * 1e-12:
        x = np.array([kp0 - w, kp1 + w])
        return np.column_stack([x, -(a * x + c) / b])
    if a != 0.0:
        y = np.array([ki0 - h, ki1 + h])
        return np.column_stack([np.full(2, -c / a), y])
    return None


def _linework(
    xy: NDArray, rrb: NDArray | None, irb: NDArray | None, window: tuple[float, float, float, float]
) -> list[Any]:
    """The window's edge and the curves (``xy`` the complex-root boundary's
    points, ``rrb`` and ``irb`` two points of each line), clipped to it."""
    kp0, kp1, ki0, ki1 = window
    w, h = kp1 - kp0, ki1 - ki0
    box = shapely.box(kp0, ki0, kp1, ki1)
    lines = [box.boundary]
    finite = np.all(np.isfinite(xy), axis=1)
    # Far points only matter through the direction of their segments; clamp
    # them so that GEOS sees moderate coordinates.
    lo, hi = np.array([kp0 - 10 * w, ki0 - 10 * h]), np.array([kp1 + 10 * w, ki1 + 10 * h])
    xy = np.clip(xy, lo, hi)
    breaks = np.flatnonzero(~finite)
    for run in np.split(np.arange(len(xy)), breaks):
        run = run[finite[run]]
        if len(run) >= 2:
            pts = xy[run]
            # Overshoot both ends so that curves that end on another line cross
            # it, along the chord to the first point clearly away from the end:
            # near omega = 0 the samples differ only by rounding, and their own
            # direction is noise (an open cell, an empty region).
            span = np.array([w, h])
            for end in (0, -1):
                rel = (pts[end] - (pts if end == 0 else pts[::-1])) / span
                far = np.flatnonzero(np.hypot(rel[:, 0], rel[:, 1]) > _CHORD)
                if len(far):
                    d = rel[far[0]]
                    step = d / np.hypot(*d) * span * _OVERSHOOT
                    pts = (
                        np.vstack([pts[0] + step, pts])
                        if end == 0
                        else np.vstack([pts, pts[-1] + step])
                    )
            lines.extend(_pieces_near(pts, window))
    for seg in (rrb, irb):
        if seg is not None:
            lines.append(shapely.LineString(seg))
    return list(shapely.intersection(np.array(lines, dtype=object), box))


def _pieces_near(pts: NDArray, window: tuple[float, float, float, float]) -> list[Any]:
    """The polyline ``pts`` as the runs of its segments whose bounding boxes
    meet the window: the others add nothing to its part in the window, and
    GEOS clips a long curve much faster without them."""
    kp0, kp1, ki0, ki1 = window
    a, b = pts[:-1], pts[1:]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keep = (hi[:, 0] >= kp0) & (lo[:, 0] <= kp1) & (hi[:, 1] >= ki0) & (lo[:, 1] <= ki1)
    edges = np.diff(np.concatenate([[0], keep.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [shapely.LineString(pts[i : j + 1]) for i, j in zip(starts, stops, strict=True)]


def _decompose(
    plant: Plant, sigma: float, zeta: float | None, window: tuple[float, float, float, float]
) -> tuple[tuple[Curve, ...], Any]:
    """Curves in the window, and the union of the admissible cells."""
    crb = _complex_boundary(plant, sigma, zeta, window, SAMPLING_TOL)
    a, b, c = plant._core.rrb(sigma)
    rrb = _line_through(a, b, c, window)
    curves = [crb]
    if rrb is not None:
        curves.append(Curve("real", rrb[:, 0], rrb[:, 1], np.full(2, -sigma + 0j)))
    irb = None
    if plant.relative_degree == 0:
        irb = _line_through(1.0, 0.0, plant.den[0] / plant.num[0], window)
        curves.append(Curve("infinite", irb[:, 0], irb[:, 1], np.full(2, complex(np.inf))))
    # GEOS works in the window's own units, the unit square, and the cells
    # are mapped back: its noding lost every cell at gains of 1e104 or
    # 1e-104 (the bounds came out those of a window; hostile finding).
    origin = np.array([window[0], window[2]])
    span = np.array([window[1] - window[0], window[3] - window[2]])

    def unit(xy: NDArray | None) -> NDArray | None:
        return None if xy is None else (xy - origin) / span

    crb_xy = unit(np.column_stack([crb.kp, crb.ki]))
    noded = shapely.union_all(_linework(crb_xy, unit(rrb), unit(irb), (0.0, 1.0, 0.0, 1.0)))
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
    faces = faces[shapely.area(faces) > 0]
    if len(faces) == 0:
        return tuple(curves), shapely.Polygon()
    reps = shapely.get_coordinates(shapely.point_on_surface(faces)) * span + origin
    ok = contains_quietly(plant, reps[:, 0], reps[:, 1], sigma=sigma, zeta=zeta)
    if not ok.any():
        return tuple(curves), shapely.Polygon()
    cells = shapely.transform(shapely.union_all(faces[ok]), lambda xy: xy * span + origin)
    return tuple(curves), cells


def _first_arch_window(
    plant: Plant, sigma: float, zeta: float | None
) -> tuple[float, float, float, float]:
    """A provisional window: the complex-root boundary from its start on the
    real-root boundary to where it first crosses that line again (the arch
    that bounds the usual stability region), padded."""
    scale = plant._core.frequency_scale()
    stop = 10.0 * scale
    if plant.has_delay:
        stop = max(stop, 8.0 * math.pi / plant.delay)
    pts = []
    for kind, value, start, end in plant._core.edges((sigma, zeta)):
        t1 = end if end is not None else max(stop, 2.0 * start)
        r = plant._core.crb((kind, value), (start, t1), (-1, 1, -1, 1), 1e300, 1)
        pts.append(r)
    rows = np.concatenate(pts)
    rows = rows[np.all(np.isfinite(rows), axis=1)]
    xy = rows[:, 1:]
    a, b, c = plant._core.rrb(sigma)
    res = a * xy[:, 0] + b * xy[:, 1] + c
    big = np.abs(res) > 1e-8 * (np.abs(a * xy[:, 0]) + np.abs(b * xy[:, 1]) + abs(c) + 1e-300)
    sign = np.sign(res)
    idx = np.flatnonzero(big)
    end = len(xy)
    if len(idx) > 1:
        change = np.flatnonzero(sign[idx][1:] != sign[idx][:-1])
        if len(change):
            end = idx[change[0] + 1] + 1
    arch = xy[:end]
    lo, hi = arch.min(axis=0), arch.max(axis=0)
    # A degenerate arch (an integrator's boundary is the ki axis) would give a
    # sliver: keep at least the plant's natural gains, 1/|G| and w/|G|, in
    # each direction, at its frequency scale, or lower when a dead time
    # longer than its fastest lag closes the arch below that scale: there
    # ki is ~1/delay, and the scale of the lag would pad it delay/T times over.
    w_nat = scale
    if plant.has_delay:
        w_nat = min(scale, max(float(rows[end - 1, 0]), 1.0 / plant.delay))
    g = abs(complex(plant.freqresp(w_nat)))
    natural = np.array([1.0, w_nat]) / g if g > 0 else np.ones(2)
    short = (hi - lo) < natural
    mid = 0.5 * (lo + hi)
    lo = np.where(short, np.minimum(lo, mid - natural / 2), lo)
    hi = np.where(short, np.maximum(hi, mid + natural / 2), hi)
    return _pad(lo, hi, 0.25)


def _pad(lo: NDArray, hi: NDArray, frac: float) -> tuple[float, float, float, float]:
    # The floor is relative: gains of a long dead time are ~1/delay, and an
    # absolute one would pad them by orders of magnitude.
    span = np.maximum(hi - lo, 1e-3 * (np.abs(lo) + np.abs(hi)))
    span = np.where(span > 0, span, 1e-3)
    lo, hi = lo - frac * span, hi + frac * span
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def _touches_edge(cells: Any, window: tuple[float, float, float, float]) -> bool:
    kp0, kp1, ki0, ki1 = window
    x0, y0, x1, y1 = cells.bounds
    eps_x, eps_y = 1e-9 * (kp1 - kp0), 1e-9 * (ki1 - ki0)
    return x0 <= kp0 + eps_x or x1 >= kp1 - eps_x or y0 <= ki0 + eps_y or y1 >= ki1 - eps_y


@functools.lru_cache(maxsize=128)
def _max_decay(num: bytes, den: bytes, delay: float) -> Any:
    """max_decay of the plant (num, den, delay), once per plant and process."""
    from .roots import max_decay

    return max_decay(Plant(np.frombuffer(num), np.frombuffer(den), delay))


def region(
    plant: Plant | Family,
    sigma: float = 0.0,
    *,
    zeta: float | None = None,
    kp: tuple[float, float] | None = None,
    ki: tuple[float, float] | None = None,
) -> Region:
    """The region of PI gains that put every closed-loop root in the D-region.

    Parameters
    ----------
    plant : Plant or Family
        For a family, the intersection of the members' regions (see
        :class:`Region`); an automatic window is fitted to the intersection,
        and every member is decomposed in it.
    sigma : float, default 0
        Every root must satisfy ``Re s < -sigma`` (``sigma = 0``: stability).
    zeta : float, optional
        Also require the damping sector ``-Re s > zeta |s|``. Rational loops
        only: a dead-time loop has infinitely many roots, and no sector holds
        them all (use ``plant.approximate(...)``).
    kp, ki : (lo, hi), optional
        The window of the plane to decompose. When either is missing the
        window is found: the boundary arch that closes the usual region,
        padded; grown if admissible cells reach its edge; then fitted to the
        admissible cells with a 10 % margin.

    Returns
    -------
    Region
        Empty at once, without curves, when sigma is at least the largest
        decay any PI reaches (:func:`~hinfpi.max_decay`).
    """
    if isinstance(plant, Family):
        return _family_region(plant, sigma, zeta, kp, ki)
    plant = check_plant(plant)
    sigma, zeta = check_spec(sigma, zeta)
    if zeta is not None and plant.has_delay:
        raise ArgumentError(
            "zeta: a damping sector cannot hold with an exact delay (the loop has infinitely "
            "many roots, ever less damped); use plant.approximate(...) or leave zeta unset"
        )
    reach = _max_decay(plant.num.tobytes(), plant.den.tobytes(), plant.delay) if sigma > 0 else None
    if reach is not None:
        if reach.attained and sigma >= reach.sigma:
            # No PI reaches this decay (max_decay): the region is empty, and
            # its curves, scaled by e^{sigma·delay}, need not be drawn.
            if kp is None or ki is None:
                guess = _first_arch_window(plant, 0.0, None)
                kp = interval(kp, "kp") if kp is not None else (guess[0], guess[1])
                ki = interval(ki, "ki") if ki is not None else (guess[2], guess[3])
            else:
                kp, ki = interval(kp, "kp"), interval(ki, "ki")
            window = (kp[0], kp[1], ki[0], ki[1])
            return Region(plant, sigma, zeta, window, (), (), shapely.Polygon())
    auto = kp is None or ki is None
    if auto:
        guess = _first_arch_window(plant, sigma, zeta)
        kp = interval(kp, "kp") if kp is not None else (guess[0], guess[1])
        ki = interval(ki, "ki") if ki is not None else (guess[2], guess[3])
    else:
        kp, ki = interval(kp, "kp"), interval(ki, "ki")
    window = (kp[0], kp[1], ki[0], ki[1])
    curves, cells = _decompose(plant, sigma, zeta, window)
    if auto and cells.is_empty and reach is not None and reach.attained:
        # Near the largest decay the region shrinks to a sliver round the
        # max_decay controller, finer than the curves' sampling of a wide
        # window: zoom in on that controller while it is admissible.
        x, y = reach.kp, reach.ki
        w, h = window[1] - window[0], window[3] - window[2]
        if contains_quietly(plant, x, y, sigma=sigma, zeta=zeta):
            for _ in range(6):
                w, h = w / 8, h / 8
                window = (x - w / 2, x + w / 2, y - h / 2, y + h / 2)
                curves, cells = _decompose(plant, sigma, zeta, window)
                if not cells.is_empty:
                    break
    if auto and not cells.is_empty:
        if _touches_edge(cells, window):
            cx, cy = (window[0] + window[1]) / 2, (window[2] + window[3]) / 2
            w, h = window[1] - window[0], window[3] - window[2]
            window = (cx - 1.5 * w, cx + 1.5 * w, cy - 1.5 * h, cy + 1.5 * h)
            curves, cells = _decompose(plant, sigma, zeta, window)
        if not cells.is_empty and not _touches_edge(cells, window):
            x0, y0, x1, y1 = cells.bounds
            window = _pad(np.array([x0, y0]), np.array([x1, y1]), 0.1)
            curves, cells = _decompose(plant, sigma, zeta, window)
    return Region(plant, sigma, zeta, window, curves, _polygons(cells), cells)


def _polygons(cells: Any) -> tuple[NDArray[np.float64], ...]:
    """One vertex array per cell; an empty geometry has none (it still has
    one empty part, which reads as a region with NaN bounds)."""
    return tuple(np.asarray(p.exterior.coords) for p in shapely.get_parts(cells) if not p.is_empty)


def _family_region(
    family: Family,
    sigma: float,
    zeta: float | None,
    kp: tuple[float, float] | None,
    ki: tuple[float, float] | None,
) -> Region:
    """The intersection of the members' regions, every member decomposed in
    one window, so that the curves and cells fit together."""
    if kp is None or ki is None:
        # Each member's own window first; the common one is then fitted to
        # their intersection (or spans their windows when it is empty).
        own = [region(p, sigma, zeta=zeta, kp=kp, ki=ki) for p in family]
        cells = shapely.intersection_all([r.geometry for r in own])
        cells = _areal(cells)
        if cells.is_empty:
            win = np.array([r.window for r in own])
            window = (win[:, 0].min(), win[:, 1].max(), win[:, 2].min(), win[:, 3].max())
        else:
            x0, y0, x1, y1 = cells.bounds
            window = _pad(np.array([x0, y0]), np.array([x1, y1]), 0.1)
        kp = kp if kp is not None else (window[0], window[1])
        ki = ki if ki is not None else (window[2], window[3])
    kp, ki = interval(kp, "kp"), interval(ki, "ki")
    regs = [region(p, sigma, zeta=zeta, kp=kp, ki=ki) for p in family]
    cells = _areal(shapely.intersection_all([r.geometry for r in regs]))
    curves = tuple(
        replace(c, member=name)
        for name, r in zip(family.names, regs, strict=True)
        for c in r.curves
    )
    sigma, zeta = regs[0].sigma, regs[0].zeta
    window = (kp[0], kp[1], ki[0], ki[1])
    return Region(family, sigma, zeta, window, curves, _polygons(cells), cells)


def _areal(geometry: Any) -> Any:
    """The polygons of an intersection, without the lines and points where
    cells only touch."""
    parts = [
        p
        for p in shapely.get_parts(shapely.get_parts(geometry))  # collections nest one deep
        if isinstance(p, shapely.Polygon) and not p.is_empty and p.area > 0
    ]
    return shapely.union_all(parts) if parts else shapely.Polygon()
