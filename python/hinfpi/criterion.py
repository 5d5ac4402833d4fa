"""The H∞ criterion ``J = sup_{0<ω≤ω1} |S(jω)|`` of a PI loop, with exact dead time."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import finite_array, gain_pair, integer
from .checks import check_plant, check_w1
from .controller import PI, gains
from .errors import ArgumentError
from .family import Family
from .plant import Plant, plant_frequencies

__all__ = ["sensitivity_peak", "frequency_grid", "FamilyPeak"]

#: |L| below which the default grid thins out to its tail: there |S| lies
#: within 0.1 % of 1.
TAIL_GAIN = 1e-3

#: |L| where the default grid's tail ends without a delay: |S| within 1e-9
#: of 1 beyond it.
TAIL_END = 1e-9

#: Points per decade of the tail.
TAIL_DENSITY = 16


#: Most points of the log-spaced part of the default frequency grid.
MAX_GRID = 10**6

#: The frequencies the core takes (``FREQUENCY_RANGE`` in ``rust/sweep.rs``).
W_RANGE = (1e-100, 1e100)


def frequency_grid(
    plant: Plant, kp: ArrayLike, ki: ArrayLike, *, w1: float = math.inf, n: int = 1000
) -> NDArray[np.float64]:
    """The default frequency grid for J over the controllers (kp, ki).

    * From ``w_lo`` = 1/100 of the smallest of the plant's pole and zero
      moduli, 1/delay and the PI zeros ``|ki/kp|`` (below it integral action
      keeps |S| near 0).
    * To ``w_hi`` = twice the largest ω at which the bound
      ``(max|kp| + max|ki|/ω)·|G(jω)|`` on |L| still exceeds 1e-3 (beyond it
      |S| stays within 0.1 % of 1), capped at ``w1``; ``w1`` itself is
      included when finite. Without a delay, a tail of 16 points a decade
      goes on to where the bound falls below 1e-9, so that a detuned loop's
      peak there (|S| = 1.00016 at 0.85 rad/s on 1/(s + 1)³ with kp = 5e-4,
      ki = 1e-4) is found and refined; with one, |S| there stays within
      1/(1 - 1e-3) of 1 (the turns of ``e^{-jωτ}`` are not followed).
    * ``n`` log-spaced points on that span (``2 <= n <= MAX_GRID``); with a
      delay, also a linear grid fine enough (``π/(8·delay)``) to follow the
      rotation of ``e^{-jωτ}`` where |L| > 5 %; and 101 points across each
      lightly damped (ζ < 0.3) pole or zero, ``ω_n (1 ± 6ζ)``, so that sharp
      resonances are never stepped over.

    The peak found on the grid is then refined on the exact
    ``|1 + L(jω)|²``, so J does not depend on the grid's resolution once the
    grid has found the right peak. Beside a delay, :func:`sensitivity_peak`
    also bounds ``|1 + L|`` between the grid's points and searches every
    interval where a deeper dip could hide (a sharp dip on one turn of
    ``e^{-jωτ}`` can be sampled above a shallower one); a :func:`sweep`
    map's cells refine every local minimum of their samples that lies
    within the bound on how far below its samples a dip can reach (from
    ``|G|``, ``|G'|``, ``|G''|`` at the grid's points), and are bounded
    interval by interval only where the grid does not follow the delay's
    turns.
    """
    plant = check_plant(plant)
    w1 = check_w1(w1, plant)
    n = integer(n, "n", minimum=2, maximum=MAX_GRID)
    p, i, _ = gain_pair(kp, ki)
    roots, scales = plant_frequencies(plant)
    pi_zeros = np.abs(i[p != 0] / p[p != 0])
    low = min(scales + [z for z in pi_zeros.tolist() if z > 0])
    # Far below the plant's scales integral action keeps |S| near 0: the grid
    # need not start under the frequencies the core takes (ki/kp = 1e-310
    # asked for 2e-312, and the error named w, which was not given).
    w_lo = max(1e-2 * low, 1e3 * W_RANGE[0])
    kmax = float(np.max(np.abs(p), initial=0.0))
    imax = float(np.max(np.abs(i), initial=0.0))
    top = 1e6 * max(scales)
    probe = np.geomspace(w_lo, top, 4000)
    bound = (kmax + imax / probe) * np.abs(plant.freqresp(probe))
    # A huge gain keeps |L| up far past the plant's scales (kp = 1e13 on
    # 1/(s² + s + 1) peaks at 3.2e6 rad/s, past the probe: J was 1): follow
    # it down, unless it levels off (a biproper plant).
    while bound[-1] > TAIL_END and top < 1e200:
        more = np.geomspace(top, 1e4 * top, 400)[1:]
        tail = (kmax + imax / more) * np.abs(plant.freqresp(more))
        probe, bound = np.concatenate([probe, more]), np.concatenate([bound, tail])
        if not tail[-1] < 0.5 * tail[0]:
            break
        top = more[-1]
    loud = np.flatnonzero(bound > TAIL_GAIN)
    w_hi = 2.0 * probe[loud[-1]] if len(loud) else 100.0 * max(scales)
    if w_hi > W_RANGE[1] and w1 > W_RANGE[1]:
        raise ArgumentError(
            f"kp, ki: |L| stays above {TAIL_GAIN:g} up to {w_hi / 2:.3g} rad/s, past the "
            f"{W_RANGE[1]:g} rad/s the core's frequencies reach: gains this large "
            f"(max |kp| = {kmax:.3g}, max |ki| = {imax:.3g}) are outside its range"
        )
    w_hi = max(min(w_hi, w1), 1.01 * w_lo) if w_lo < w1 else w1
    w_lo = min(w_lo, w_hi / 1.01)
    parts = [np.geomspace(w_lo, w_hi, n)]
    faint = np.flatnonzero(bound > TAIL_END)
    if not plant.has_delay and len(faint) and w_hi < w1:
        w_end = min(2.0 * probe[faint[-1]], w1)
        if w_end > w_hi:
            decades = math.log10(w_end / w_hi)
            parts.append(np.geomspace(w_hi, w_end, max(2, math.ceil(TAIL_DENSITY * decades))))
    if plant.has_delay:
        strong = probe[bound > 0.05]
        top = min(strong[-1] if len(strong) else w_hi, w_hi)
        step = math.pi / (8.0 * plant.delay)
        # Counted first: a huge gain puts top far out (kp = 1e9: a 379 GiB
        # arange before the cut; hostile finding).
        count = int(min(20000.0, top // step))
        parts.append(step * np.arange(1, count + 1))
    parts.extend(_resonances(roots, w_lo))
    if math.isfinite(w1):
        parts.append(np.array([w1]))
    w = np.unique(np.concatenate(parts))
    return np.ascontiguousarray(w[(w > 0) & (w <= w1)])


class FamilyPeak(NamedTuple):
    """The worst member's J of each controller.

    Attributes
    ----------
    J, w_peak : ndarray
        The largest J over the members, and its frequency.
    member : ndarray of int
        The index of the member that attains it (``family.names[member]``
        names it); the first such member on ties (every unstable one is inf).
    """

    J: NDArray[np.float64]
    w_peak: NDArray[np.float64]
    member: NDArray[np.intp]


def _resonances(roots: NDArray[np.complex128], low: float) -> list[NDArray[np.float64]]:
    """101 points across each lightly damped (ζ < 0.3) pole or zero,
    ``ω_n (1 ± 6ζ)`` (from ``low`` up), so that sharp resonances are never
    stepped over."""
    out = []
    for r in roots:
        wn = abs(r)
        if wn > 0 and -r.real < 0.3 * wn and r.imag != 0:
            zeta = -r.real / wn
            width = 6.0 * max(abs(zeta), 1e-4) * wn
            out.append(np.linspace(max(wn - width, low), wn + width, 101))
    return out


def given_grid(plant: Plant, w: ArrayLike, w1: float = math.inf) -> NDArray[np.float64]:
    """A grid the user gave, with :func:`frequency_grid`'s points across
    each lightly damped pole or zero inside its span added (the peak's
    refinement, and beside a delay the bounds between its points, take the
    grid to resolve the rational part: an 8-point grid stepped over a
    resonance at ζ = 0.0065, J 4.91 for 13.19, hostile finding), and the
    band's edge ``w1`` when finite (J = 0.94 for 1.72 at w1 on a grid that
    stopped short of it). A grid the core would refuse (not increasing,
    not finite, past ``w1``) is passed on as it is, for its error."""
    g = np.ascontiguousarray(finite_array(w, "w").ravel())
    if not (len(g) and g[0] > 0 and np.all(np.diff(g) > 0) and g[-1] <= w1):
        return g
    roots = plant_frequencies(plant)[0]
    extra = [x[(x > g[0]) & (x < g[-1])] for x in _resonances(roots, g[0])]
    if math.isfinite(w1) and g[-1] < w1:
        extra.append(np.array([w1]))
    return np.unique(np.concatenate([g, *extra])) if extra else g


def sensitivity_peak(
    plant: Plant | Family,
    kp: ArrayLike | PI,
    ki: ArrayLike | None = None,
    *,
    w1: float = math.inf,
    w: ArrayLike | Sequence[ArrayLike] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | FamilyPeak:
    """``J = sup_{0<ω≤w1} |S(jω)|`` and the frequency of the peak, per controller.

    Parameters
    ----------
    plant : Plant or Family
        With the exact delay, if it has one. For a :class:`~hinfpi.Family`,
        the worst member's J (a :class:`FamilyPeak`, which also names it).
    kp, ki : array_like
        Controllers; they broadcast. Or a :class:`~hinfpi.PI` as ``kp``
        and no ``ki``.
    w1 : float, default inf
        Upper edge of the band; ``inf`` gives Ms = ‖S‖∞.
    w : array_like, optional
        Frequency grid for locating the peak (increasing, ``<= w1``);
        default :func:`frequency_grid`. A given grid gets that function's
        points across each lightly damped pole or zero inside its span, and
        ``w1`` when finite; the peak is located over that span (a grid must
        reach where it may lie). For a family, one grid for every member or
        a sequence of grids, one per member.

    Returns
    -------
    J, w_peak : ndarray
        ``J`` is ``inf`` (and ``w_peak`` NaN) where the closed loop is
        unstable. ``w_peak`` is ``inf`` when the supremum is the limit at
        infinite frequency, and 0 when it is the limit at ω → 0 (P control,
        ``ki = 0``, where ``|S| → 1/|1 + kp·G(0)|``).
    """
    if isinstance(plant, Family):
        return _worst_peak(plant, *gains(kp, ki), w1=w1, w=w)
    plant = check_plant(plant)
    w1 = check_w1(w1, plant)
    p, i, shape = gain_pair(*gains(kp, ki))
    grid = frequency_grid(plant, p, i, w1=w1) if w is None else given_grid(plant, w, w1)
    j, wp = plant._core.sensitivity_peak((grid, w1), p, i)
    return j.reshape(shape), wp.reshape(shape)


def member_grids(family: Family, w: ArrayLike | Sequence[ArrayLike] | None) -> list[object]:
    """``w`` as one entry per member: None (each its default grid), a shared
    grid, or the per-member grids as given."""
    if w is None:
        return [None] * len(family)
    if isinstance(w, (list, tuple)) and len(w) == len(family) and np.ndim(w[0]) == 1:
        return list(w)
    return [w] * len(family)


def _worst_peak(
    family: Family,
    kp: ArrayLike,
    ki: ArrayLike,
    *,
    w1: float,
    w: ArrayLike | Sequence[ArrayLike] | None,
) -> FamilyPeak:
    peaks = [
        sensitivity_peak(p, kp, ki, w1=w1, w=g)
        for p, g in zip(family, member_grids(family, w), strict=True)
    ]
    j = np.stack([pk[0] for pk in peaks])
    wp = np.stack([pk[1] for pk in peaks])
    member = np.argmax(j, axis=0)
    pick = np.expand_dims(member, 0)
    return FamilyPeak(np.take_along_axis(j, pick, 0)[0], np.take_along_axis(wp, pick, 0)[0], member)
