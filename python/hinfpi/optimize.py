"""The PI of least J over the whole admissible region, and the PI of largest
ki under an Ms bound."""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import integer, real_number
from ._json import dumps
from .checks import check_plant, check_spec, check_w1
from .constrained import Spec, measured_optimum
from .criterion import frequency_grid, sensitivity_peak
from .errors import ArgumentError, SamplingWarning, UncertifiedWarning
from .family import Family, members
from .plant import Plant, plant_frequencies
from .region import contains_quietly, region
from .responses import worst_reference
from .roots import abscissa
from .specification import joint_specification, specification
from .sweep import Sweep, local_minima, sweep
from .verify import member_check, verify

__all__ = ["Optimum", "optimize", "MaxKi", "max_ki", "iso_j"]

#: Longest settling time accepted, in the plant's slowest time scales (delay
#: plus the slowest pole or zero's time constant).
MAX_SETTLING = 1e4
#: Most points per axis of the coarse sweeps of :func:`optimize` and
#: :func:`max_ki` (their cost grows with its square).
MAX_GRID = 1000


@dataclass(frozen=True)
class Optimum:
    """The PI of least J under the specification.

    Attributes
    ----------
    kp, ki, J, w_peak : float
    sigma : float
        The D-region's decay (0: stability only).
    settling_time, overshoot : float
        Of the answer's unit reference step, measured by
        :func:`hinfpi.step_response` (exact delay).
    active : tuple of str
        The constraints that bind at the answer: those a neighbour of lower J
        on the final grid violates (``"settling_time"``, ``"overshoot"``,
        ``"sigma"``; the settling time jumps where a peak crosses the band,
        so a bound can bind without equality), or for sigma alone ``"sigma"``
        when the slowest root lies on ``Re s = -sigma``.
    certificate : dict
        How it was found: how the specification was read (``rule``), the
        coarse grid, every local search (start, end, J), the resolution
        reached, and for measured constraints the answer's own simulation.
        For a family, also ``members``: the answer checked on every member
        (its own J, abscissa, settling time and overshoot); for a family
        sampled from ranges, ``verification`` (:func:`hinfpi.verify`).
    member : str or None
        For a family, the member whose J is the worst case.
    """

    kp: float
    ki: float
    J: float
    w_peak: float
    sigma: float
    settling_time: float = math.nan
    overshoot: float = math.nan
    active: tuple[str, ...] = ()
    certificate: dict[str, Any] = field(default_factory=dict)
    member: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return dumps(self.to_dict())


def optimize(
    plant: Plant | Family,
    *,
    settling_time: float | None = None,
    overshoot: float | None = None,
    sigma: float | None = None,
    zeta: float | None = None,
    w1: float = math.inf,
    grid: int = 60,
    starts: int = 6,
    tol: float = 1e-9,
) -> Optimum:
    """Minimise J under the specification.

    With a settling time or an overshoot bound, the constraints are
    *measured*: the least J over the controllers (stable, and in the sigma
    region when sigma is given as well) whose simulated unit reference step
    settles within ``settling_time`` (2 % band) and overshoots by at most
    ``overshoot`` %. The feasible set is ragged (the settling time jumps where
    an oscillation peak crosses the band), so the search is a coarse grid of
    the region then nested grids around its best feasible points and around
    its near misses (a sliver of the feasible set can pass between the
    coarse points; :mod:`hinfpi.constrained`), and the answer is checked by
    its own simulation. When no controller meets the specification a
    :class:`hinfpi.errors.SpecificationError` says so, with the fastest
    settling time found (over horizons of at least ten times itself,
    whatever was asked) and its controller, as its own run measures it.

    With sigma alone, the seed's D-region: every root left of ``-sigma``.
    J is a supremum over ω (not smooth where two peaks tie) and the region
    need not be convex, so one local search is not trusted:

    1. a coarse sweep of the region's bounding box (``grid`` × ``grid``);
    2. Nelder–Mead (derivative-free, indifferent to kinks) from each of the
       ``starts`` best local minima of the grid, with J = inf outside the
       region, so that a search can close in on a boundary optimum;
    3. a minimax polish of the best: maximise t subject to
       ``|1 + L(jω_i)|² >= t`` at the active frequencies (the local minima of
       |1 + L| near the optimum; each constraint is an exact convex quadratic
       in (kp, ki)) and the D-region, by SLSQP; kept only if it lowers J.

    The certificate records each stage and the tolerance reached.

    For a :class:`~hinfpi.Family`: the least worst-case J over the joint
    region, the measured constraints holding for every member; the answer
    is checked on every member, and for a family sampled from ranges on a
    4 times finer sample (:func:`hinfpi.verify`; a
    :class:`~hinfpi.errors.SamplingWarning` when it fails there).

    Parameters
    ----------
    plant : Plant or Family
    settling_time : float, optional
        Measured 2 % settling time of the reference step, at most; longer
        than the delay (see :func:`hinfpi.specification.specification`).
    overshoot : float, optional
        Measured overshoot of the reference step in %, at most; >= 0.
    sigma : float, optional
        The D-region's decay. Without any specification, or with sigma = 0
        and no measured constraint, the decay is
        :data:`hinfpi.specification.STABILITY_MARGIN` times the fastest any PI
        reaches: over the bare stability region of a stable plant the
        infimum of J is 1, approached by the zero controller, which leaves a
        closed-loop root at s = 0 and stabilises nothing.
    zeta : float, optional
        Minimum damping of a sector as well (rational loops).
    w1 : float
        Band of J (``inf``: Ms).
    grid : int
        Points per axis of the coarse sweep, 3 to :data:`MAX_GRID`.
    starts : int
        Local searches, from the best local minima of the grid; at least 1.
    tol : float
        Nelder–Mead tolerance on the gains, relative to the region's span; > 0.
    """
    plants = [check_plant(p) for p in members(plant)]
    grid = integer(grid, "grid", minimum=3, maximum=MAX_GRID)
    starts = integer(starts, "starts", minimum=1)
    tol = real_number(tol, "tol")
    if not tol > 0:
        raise ArgumentError(f"tol: must be > 0, got {tol}")
    measured = settling_time is not None or overshoot is not None
    if settling_time is not None:
        settling_time = max(specification(p, settling_time, None)[1] for p in plants)
        longest = MAX_SETTLING * min(p.delay + 1.0 / min(plant_frequencies(p)[1]) for p in plants)
        if settling_time > longest:
            raise ArgumentError(
                f"settling_time: at most {longest:.4g} for this plant ({MAX_SETTLING:g} times "
                f"its slowest time scale; beyond, the least J is the zero controller), got "
                f"{settling_time:.4g}"
            )
    if overshoot is not None:
        overshoot = real_number(overshoot, "overshoot", minimum=0.0)
        if settling_time is None and sigma is None:
            raise ArgumentError(
                "overshoot: give a settling_time or a sigma with it (alone, the least J is "
                "the zero controller, which never settles)"
            )
    if measured:
        sig = 0.0 if sigma is None else min(specification(p, None, sigma)[0] for p in plants)
        rule = "measured: " + ", ".join(
            f"{name} <= {value:g}"
            for name, value in (("settling_time", settling_time), ("overshoot %", overshoot))
            if value is not None
        )
        if sig > 0:
            rule += f", and sigma = {sig:g} given directly"
    else:
        sig, _, rule = joint_specification(plants, None, sigma, design=True)
    sig, zeta = check_spec(sig, zeta)
    for p in plants:
        w1 = check_w1(w1, p)
    reg = region(plant, sig, zeta=zeta)
    if reg.empty:
        raise ArgumentError(f"sigma: no PI reaches sigma = {sig:.4g} (see hinfpi.max_decay)")
    x0, x1, y0, y1 = reg.bounds
    pad = 0.02
    box = (x0 - pad * (x1 - x0), x1 + pad * (x1 - x0), y0 - pad * (y1 - y0), y1 + pad * (y1 - y0))
    if measured:
        spec = Spec(settling_time, overshoot, sig, zeta, w1)
        kp, ki, j, wp, certificate = measured_optimum(
            plant, spec, box, grid, starts, clipped=reg.clipped
        )
    else:
        kp, ki, j, wp, certificate = _region_optimum(plant, sig, zeta, w1, box, grid, starts, tol)
    on_boundary = float(abscissa(plant, kp, ki)) > -sig - 1e-6 * max(sig, 1e-3)
    certificate = {"rule": rule, **certificate, "on_boundary": bool(on_boundary)}
    # As step_response measures it (the measured search's verification by
    # another scheme is in the certificate).
    # Over the horizon the search measured (10 Ts): a near-P answer's own
    # horizon follows its slowest mode, whose residue is tiny (1.4e8 s for
    # ki = 8.5e-6 on 1/(s²+0.2s+1), hostile finding), and was refused.
    own = worst_reference(plant, kp, ki, horizon=spec.horizon if measured else None)
    active = certificate.pop("active", ["sigma"] if on_boundary and sig > 0 else [])
    member = None
    if isinstance(plant, Family):
        certificate["members"] = member_check(plant, kp, ki, w1=w1)
        member = plant.names[int(sensitivity_peak(plant, kp, ki, w1=w1).member)]
        if plant.sampled:
            check = verify(plant, kp, ki, sigma=sig, zeta=zeta, w1=w1)
            if check.flagged:
                warnings.warn(f"optimize: {check.summary()}", SamplingWarning, stacklevel=2)
            certificate["verification"] = check.to_dict()
    return Optimum(
        kp=float(kp),
        ki=float(ki),
        J=float(j),
        w_peak=float(wp),
        sigma=sig,
        settling_time=float(own["settling_time"]),
        overshoot=float(own["overshoot"]),
        active=tuple(active),
        certificate=certificate,
        member=member,
    )


def _region_optimum(
    plant: Plant | Family,
    sig: float,
    zeta: float | None,
    w1: float,
    box: tuple[float, float, float, float],
    grid: int,
    starts: int,
    tol: float,
) -> tuple[float, float, float, float, dict[str, Any]]:
    """The least J in the D-region: coarse sweep, Nelder–Mead multistart,
    minimax polish (see :func:`optimize`)."""
    from scipy.optimize import minimize

    x0, x1, y0, y1 = box
    sw = sweep(
        plant, np.linspace(x0, x1, grid), np.linspace(y0, y1, grid), sigma=sig, zeta=zeta, w1=w1
    )
    w = sw.w
    jgrid = np.where(sw.admissible, sw.J, np.inf)
    span = np.array([x1 - x0, y1 - y0])

    def j_of(u: NDArray[np.float64]) -> float:
        kp, ki = x0 + u[0] * span[0], y0 + u[1] * span[1]
        if not contains_quietly(plant, kp, ki, sigma=sig, zeta=zeta):
            return math.inf
        return float(sensitivity_peak(plant, kp, ki, w1=w1, w=w)[0])

    step = 1.0 / (grid - 1)
    runs = []
    for r, c in local_minima(jgrid, starts):
        u0 = np.array([c * step, r * step])
        simplex = np.array([u0, u0 + [step, 0], u0 + [0, step]])
        res = minimize(
            j_of,
            u0,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "xatol": tol, "fatol": 1e-14, "maxiter": 2000},
        )
        sim = res.final_simplex
        runs.append(
            {
                "start": (float(x0 + u0[0] * span[0]), float(y0 + u0[1] * span[1])),
                "end": (float(x0 + res.x[0] * span[0]), float(y0 + res.x[1] * span[1])),
                "J": float(res.fun),
                "simplex_diameter": float(np.max(np.ptp(sim[0], axis=0))),
                "J_spread": float(np.ptp(sim[1][np.isfinite(sim[1])]))
                if np.isfinite(sim[1]).any()
                else math.inf,
            }
        )
    best = min(runs, key=lambda r: r["J"])
    kp, ki = best["end"]
    polished = _minimax_polish(plant, kp, ki, sig, zeta, w1, w, box)
    if polished is not None and polished[2] < best["J"]:
        kp, ki = polished[0], polished[1]
    peak = sensitivity_peak(plant, kp, ki, w1=w1, w=w)
    j, wp = peak[0], peak[1]
    certificate = {
        "method": "coarse sweep, Nelder-Mead multistart inside the region, minimax SLSQP polish",
        "grid": grid,
        "grid_best_J": float(np.min(jgrid)),
        "runs": runs,
        "polish_improved": polished is not None and polished[2] < best["J"],
        "tolerance_gains": best["simplex_diameter"],
        "tolerance_J": best["J_spread"],
    }
    return float(kp), float(ki), float(j), float(wp), certificate


def _minimax_polish(
    plant: Plant | Family,
    kp: float,
    ki: float,
    sig: float,
    zeta: float | None,
    w1: float,
    w: Any,
    box: tuple[float, float, float, float],
) -> tuple[float, float, float] | None:
    """SLSQP on max t s.t. |1 + L(jω_i)|² >= t at the active frequencies,
    inside `box` (the padded region's bounds): SLSQP's first steps can land
    at gains of 1e16, where no count is certified and each try costs the
    whole step budget. For a family, the active frequencies of every
    member (``w`` one grid per member), each with its member's response."""
    from scipy.optimize import minimize

    grids = w if isinstance(plant, Family) else (w,)
    gs, qs = [], []
    for p, wm in zip(members(plant), grids, strict=True):
        gm = p.freqresp(wm)
        hm = gm / (1j * wm)
        qm = np.abs(1 + kp * gm + ki * hm) ** 2
        locmin = np.flatnonzero((qm[1:-1] <= qm[:-2]) & (qm[1:-1] <= qm[2:])) + 1
        gs.append((gm[locmin], hm[locmin]))
        qs.append(qm)
    floor = min(float(qm.min()) for qm in qs)
    g = np.concatenate([gm for gm, _ in gs])
    h = np.concatenate([hm for _, hm in gs])
    q = np.abs(1 + kp * g + ki * h) ** 2
    active = np.flatnonzero(q <= 1.5 * floor)
    if len(active) == 0:
        return None
    scale = np.array([abs(kp) + 1e-12, abs(ki) + 1e-12])

    def margins(z: NDArray[np.float64]) -> NDArray[np.float64]:
        p, i = z[0] * scale[0], z[1] * scale[1]
        return np.abs(1 + p * g[active] + i * h[active]) ** 2 - z[2]

    def inside(z: NDArray[np.float64]) -> float:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UncertifiedWarning)
            a = float(abscissa(plant, z[0] * scale[0], z[1] * scale[1]))
        # Uncertified (NaN) counts as outside.
        return -a - sig if math.isfinite(a) else -1.0

    cons = [{"type": "ineq", "fun": margins}]
    if zeta is None:
        cons.append({"type": "ineq", "fun": inside})
    res = minimize(
        lambda z: -z[2],
        np.array([1.0, 1.0, floor]),
        method="SLSQP",
        constraints=cons,
        bounds=[
            tuple(sorted((box[0] / scale[0], box[1] / scale[0]))),
            tuple(sorted((box[2] / scale[1], box[3] / scale[1]))),
            (None, None),
        ],
        options={"ftol": 1e-14, "maxiter": 200},
    )
    p, i = res.x[0] * scale[0], res.x[1] * scale[1]
    if not res.success or not contains_quietly(plant, p, i, sigma=sig, zeta=zeta):
        return None
    return float(p), float(i), float(sensitivity_peak(plant, p, i, w1=w1, w=w)[0])


@dataclass(frozen=True)
class MaxKi:
    """The largest integral gain with ``Ms <= ms`` in the D-region.

    Attributes
    ----------
    kp, ki : float
    ms : float
        The bound; ``achieved_ms`` is the controller's Ms (at the bound when
        it is active).
    """

    kp: float
    ki: float
    ms: float
    achieved_ms: float
    sigma: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def max_ki(
    plant: Plant, *, ms: float = 1.4, sigma: float = 0.0, zeta: float | None = None, grid: int = 80
) -> MaxKi:
    """Maximise ki subject to ``Ms <= ms`` and the D-region (Åström–Hägglund's
    load-disturbance criterion; ms = 1.4 and 2.0 are the usual bounds).

    For each kp of a grid over the region, the largest feasible ki is found by
    scanning and then bisecting the boundary of ``{Ms <= ms}``; the best kp is
    refined by a bounded scalar search on that top edge.

    Parameters
    ----------
    plant : Plant
    ms : float
        The bound on Ms, > 1.
    sigma, zeta : float
        The D-region.
    grid : int
        Points of the kp and ki scans, 3 to :data:`MAX_GRID`.
    """
    from scipy.optimize import minimize_scalar

    plant = check_plant(plant)
    grid = integer(grid, "grid", minimum=3, maximum=MAX_GRID)
    ms = real_number(ms, "ms")
    if ms <= 1.0:
        raise ArgumentError(f"ms: must be > 1 (Ms >= 1 for any loop), got {ms}")
    sigma, zeta = check_spec(sigma, zeta)
    reg = region(plant, sigma, zeta=zeta)
    if reg.empty:
        raise ArgumentError(f"sigma: no PI reaches sigma = {sigma:.4g}")
    x0, x1, y0, y1 = reg.bounds
    w = frequency_grid(plant, [x0, x1, x0, x1], [y0, y0, y1, y1])
    kis = np.linspace(max(y0, 0.0), y1, grid)

    def feasible(kp: float, ki: NDArray) -> NDArray[np.bool_]:
        ok = contains_quietly(plant, kp, ki, sigma=sigma, zeta=zeta)
        j = np.full(np.shape(ki), np.inf)
        if ok.any():
            j[ok] = sensitivity_peak(plant, kp, np.asarray(ki)[ok], w=w)[0]
        return ok & (j <= ms)

    def top(kp: float) -> float:
        ok = feasible(kp, kis)
        if not ok.any():
            return -math.inf
        k = int(np.flatnonzero(ok)[-1])
        lo, hi = kis[k], kis[min(k + 1, grid - 1)]
        if hi == lo:
            return float(lo)
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if feasible(kp, np.array([mid]))[0] else (lo, mid)
        return float(lo)

    kps = np.linspace(x0, x1, grid)
    tops = np.array([top(k) for k in kps])
    if not np.isfinite(tops).any():
        raise ArgumentError(f"ms: no controller in the region reaches Ms <= {ms}")
    k = int(np.argmax(tops))
    a, b = kps[max(k - 1, 0)], kps[min(k + 1, grid - 1)]
    res = minimize_scalar(
        lambda p: -top(p), bounds=(a, b), method="bounded", options={"xatol": 1e-10 * (x1 - x0)}
    )
    kp, ki = (float(res.x), -float(res.fun)) if -res.fun > tops[k] else (float(kps[k]), tops[k])
    achieved = float(sensitivity_peak(plant, kp, ki, w=w)[0])
    return MaxKi(kp, float(ki), ms, achieved, sigma)


def iso_j(
    plant: Plant,
    m: float,
    kp: Any,
    ki: Any,
    *,
    sigma: float = 0.0,
    zeta: float | None = None,
    w1: float = math.inf,
) -> list[NDArray[np.float64]]:
    """The curves ``J(kp, ki) = m`` inside the D-region, exact to 1e-8 in J.

    For one ω, ``|1 + L(jω)| >= 1/m`` is the outside of an ellipse in
    (kp, ki); ``{J <= m}`` is the intersection of those outsides over the
    band, and its boundary the envelope of the ellipses. It is traced here
    from the sweep over the grid ``kp × ki`` (contour of J at m), then every
    vertex is moved along the contour's normal onto ``J = m`` (to 1e-10) by
    a bracketed regula falsi on the exact J (all vertices at once); a vertex
    whose segment holds no such point of the region is dropped, splitting
    its curve.

    Returns a list of ``(k, 2)`` arrays of (kp, ki).
    """
    plant = check_plant(plant)
    m = real_number(m, "m")
    if m <= 0:
        raise ArgumentError(f"m: must be > 0, got {m}")
    return iso_curves(plant, sweep(plant, kp, ki, sigma=sigma, zeta=zeta, w1=w1), m)


def iso_curves(plant: Plant, sw: Sweep, m: float) -> list[NDArray[np.float64]]:
    """:func:`iso_j` from a sweep already made (its grid, D-region and band):
    several levels of one map need one sweep."""
    import contourpy

    big = 10.0 * m
    field = np.where(sw.admissible & np.isfinite(sw.J), sw.J, big)
    lines = [ln for ln in contourpy.contour_generator(sw.kp, sw.ki, field).lines(m) if len(ln) >= 2]
    if not lines:
        return []
    step = np.array([sw.kp[1] - sw.kp[0], sw.ki[1] - sw.ki[0]])
    # Normals from each polyline's tangents, in grid-step units; the vertices
    # of every line are then solved together.
    normals = []
    for line in lines:
        tang = np.gradient(line / step, axis=0)
        normals.append(np.column_stack([-tang[:, 1], tang[:, 0]]))
    normal = np.concatenate(normals)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True) + 1e-300
    mid = np.concatenate(lines)
    pts, j = _iso_points(plant, sw, m, big, mid - 1.5 * normal * step, mid + 1.5 * normal * step)
    # Where the contour ran along the region's edge (the field jumps to big
    # there), J does not reach m on the segment, or reaches it outside the
    # region: drop those points and split the curve at them.
    on = np.abs(j - m) <= 1e-8 * m
    on[on] = contains_quietly(plant, pts[on, 0], pts[on, 1], sigma=sw.sigma, zeta=sw.zeta)
    out = []
    splits = np.cumsum([len(ln) for ln in lines])[:-1]
    for p, ok in zip(np.split(pts, splits), np.split(on, splits), strict=True):
        for run in np.split(np.arange(len(p)), np.flatnonzero(~ok)):
            run = run[ok[run]]
            if len(run) >= 2:
                out.append(p[run])
    return out


#: Most iterations of the iso-J root search (bisection reaches
#: :data:`ISO_BRACKET` in 47).
ISO_ITERATIONS = 100
#: The iso-J search stops when the bracket, as a share of its segment, is below this.
ISO_BRACKET = 1e-14
#: ... or below this with an end still capped: J would have to climb from m to
#: the cap (10 m) within this share of the segment; it is a jump (an unstable
#: side), with no point of J = m.
ISO_JUMP = 1e-6


def _iso_points(
    plant: Plant, sw: Sweep, m: float, big: float, lo: NDArray, hi: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The point of ``J = m`` on each segment ``lo → hi`` and J there (NaN
    where J - m does not change sign over the segment).

    J is that of the stable loop, whatever the D-region, capped at `big`
    (inf where unstable): the D-region's edge, where the contoured field
    jumps, is no edge for it, so a segment across that edge has no sign change
    unless J = m there. Regula falsi with the Illinois rule on J - m in the
    segment's parameter, all segments at once, each dropping out when
    ``|J - m| <= 1e-10 m`` or its bracket is below :data:`ISO_BRACKET` of the
    segment. J is smooth in the stability region, so a search converges
    superlinearly, in about ten evaluations where bisection took 40. While an
    end of the bracket is capped the step is a bisection, as a secant through
    the flat cap says nothing; so a segment whose sign change is a jump (to
    an unstable loop, across a real root at s = 0) bisects onto it, until
    :data:`ISO_JUMP`, where J stays off m."""
    n = len(lo)
    both = _j_capped(plant, np.concatenate([lo, hi]), sw.w1, sw.w, big) - m
    fa, fb = both[:n], both[n:]
    cap = big - m
    a, b = np.zeros(n), np.ones(n)
    pts, f = np.full((n, 2), np.nan), np.full(n, np.nan)
    live = np.flatnonzero(fa * fb < 0)
    for _ in range(ISO_ITERATIONS):
        if not len(live):
            break
        al, bl, fal, fbl = a[live], b[live], fa[live], fb[live]
        bisect = (fal == cap) | (fbl == cap)
        c = np.where(bisect, 0.5 * (al + bl), (al * fbl - bl * fal) / (fbl - fal))
        # Rounding can put the secant's root on or past an end: bisect then.
        c = np.where((c - al) * (c - bl) < 0, c, 0.5 * (al + bl))
        xc = lo[live] + c[:, None] * (hi[live] - lo[live])
        fc = _j_capped(plant, xc, sw.w1, sw.w, big) - m
        pts[live], f[live] = xc, fc
        # The bracket is [a, b], b the newest point. Illinois: an end kept by
        # a secant step has its value halved, so that the next secant does
        # not creep in from one side.
        swap = fc * fbl < 0
        a[live] = np.where(swap, bl, al)
        fa[live] = np.where(swap, fbl, np.where(bisect, fal, 0.5 * fal))
        b[live], fb[live] = c, fc
        width = np.abs(c - a[live])
        capped = (fc == cap) | (fa[live] == cap)
        live = live[(np.abs(fc) > 1e-10 * m) & (width > np.where(capped, ISO_JUMP, ISO_BRACKET))]
    return pts, f + m


def _j_capped(plant: Plant, xy: NDArray, w1: float, w: NDArray, big: float) -> NDArray[np.float64]:
    """J at each point, capped at `big` (`big` where the loop is unstable),
    on the map's grid `w` and as its cells take it (beside a delay, the
    screen of rival dips rather than the cover of every interval: a
    twentieth of the cost, and the contour's J is the map's)."""
    kp, ki = (np.ascontiguousarray(xy[:, k], dtype=float) for k in (0, 1))
    return np.minimum(plant._core.sensitivity_peak((w, w1), kp, ki, False)[0], big)
