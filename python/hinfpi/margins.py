"""Classical robustness margins of the PI loop, with the exact dead time."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np

from ._arrays import real_number
from ._json import dumps, jsonable
from .checks import check_plant
from .controller import PI, gains
from .criterion import frequency_grid, sensitivity_peak
from .family import Family
from .plant import Plant

__all__ = ["Margins", "WorstMargins", "margins", "loop_response"]


@dataclass(frozen=True)
class Margins:
    """Margins of ``L = (kp + ki/s) G``; ``ki = 0`` is the P loop ``kp G``.

    Attributes
    ----------
    gain_margin : float
        ``1/|L|`` at the phase crossover nearest to instability (the
        smallest ``|log|``); ``inf`` when the phase never crosses -180°.
        ω = 0 is a phase crossover when ``L(0)`` is finite and negative
        (no integrator in the loop).
    phase_crossover : float
        Its frequency (NaN without one).
    phase_margin : float
        Degrees: ``180° + arg L(jω)`` at each gain crossover ``|L| = 1``,
        the smallest. The phase is unwrapped continuously from ω → 0,
        where it is -90° per integrator in excess (``L ≈ c·(jω)^-m``), 180°
        less when ``c < 0``; with a delay it falls without bound.
    gain_crossover : float
        Frequency of that crossover (NaN without one).
    delay_margin : float
        The extra dead time the loop tolerates: min over gain crossovers of
        ``PM_i / w_i`` (PM in radians, in ``[0, 2π)``); ``inf`` without a crossover.
    ms, w_ms : float
        ``sup |S|`` and its frequency (inf, NaN for an unstable loop).
    mt, w_mt : float
        ``sup |T|`` and its frequency.
    """

    gain_margin: float
    phase_crossover: float
    phase_margin: float
    gain_crossover: float
    delay_margin: float
    ms: float
    w_ms: float
    mt: float
    w_mt: float

    def to_dict(self) -> dict[str, Any]:
        return jsonable(asdict(self))

    def to_json(self) -> str:
        return dumps(self.to_dict())


@dataclass(frozen=True)
class WorstMargins(Margins):
    """The margins of a family's worst member: the one of largest Ms (an
    unstable member, Ms = inf, first).

    Attributes
    ----------
    member : str
        Its name; ``index`` its position in the family.
    """

    member: str = ""
    index: int = 0


def loop_response(plant: Plant, kp: float, ki: float, w: Any) -> np.ndarray:
    """``L(jω) = (kp + ki/(jω)) G(jω)``, exact delay."""
    w = np.asarray(w, float)
    return (kp + ki / (1j * w)) * plant.freqresp(w)


def _t_limit(plant: Plant, kp: float, ki: float, w: float) -> float:
    """|T| as ω → 0 or ω → ∞."""
    if w == 0.0:
        if ki != 0.0:
            return 1.0
        g0 = kp * plant.num[-1] / plant.den[-1] if plant.den[-1] != 0 else math.inf
    else:
        if plant.relative_degree > 0:
            return 0.0
        g0 = kp * plant.num[0] / plant.den[0]
    return 1.0 if math.isinf(g0) else abs(g0 / (1.0 + g0))


def _roots_of(f: Any, w: np.ndarray, values: np.ndarray) -> list[float]:
    """Zeros of f on the grid's sign changes, refined by Brent."""
    # Imported here, as everywhere in the package: scipy.optimize is a third
    # of `import hinfpi` (0.4 s), and a process that only draws needs none.
    from scipy.optimize import brentq

    idx = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    return [brentq(f, w[k], w[k + 1], xtol=1e-14, rtol=1e-13) for k in idx]


class _Factors(NamedTuple):
    """``L(s) = c·s^-m·Π(1 - s/z)/Π(1 - s/p)·e^{-τs}``: the factors at the origin taken out."""

    m: int
    c: float
    zeros: np.ndarray
    poles: np.ndarray


def _factors(plant: Plant, kp: float, ki: float) -> _Factors | None:
    """The loop's factors; None for ``L = 0``."""
    num = np.trim_zeros(np.polymul([kp, ki], plant.num), "f")
    if len(num) == 0:
        return None
    den = np.polymul([1.0, 0.0], plant.den)
    lo_num, lo_den = np.trim_zeros(num, "b"), np.trim_zeros(den, "b")
    # Integrators in excess: the origin's poles less its zeros (ki = 0 cancels one).
    m = (len(den) - len(lo_den)) - (len(num) - len(lo_num))
    return _Factors(m, lo_num[-1] / lo_den[-1], np.roots(lo_num), np.roots(lo_den))


def _phase(f: _Factors, delay: float, w: float) -> float:
    """arg L(jω) in radians, continuous in ω > 0 from its value as ω → 0:
    -m·90°, 180° less for ``c < 0``.

    Each factor ``1 - jω/r`` moves along a ray from 1 as ω runs over
    (0, ∞), so it turns by less than π and its principal argument is
    continuous.
    """

    def turn(roots: np.ndarray) -> float:
        # A root on the imaginary axis counts as just left of it, so the
        # phase steps by +π (zero) or -π (pole) as ω passes it.
        on_axis = np.abs(roots.real) <= 1e-10 * np.abs(roots)
        roots = np.where(on_axis, -1e-10 * np.abs(roots) + 1j * roots.imag, roots)
        return float(np.angle(1 - 1j * w / roots).sum())

    start = -f.m * math.pi / 2 - (math.pi if f.c < 0 else 0.0)
    return start + turn(f.zeros) - turn(f.poles) - w * delay


def margins(plant: Plant | Family, kp: float | PI, ki: float | None = None) -> Margins:
    """Gain, phase and delay margins, Ms and Mt of the PI loop.

    Crossovers are located on the default frequency grid (made 8 times
    denser) and refined by Brent's method on the exact ``L(jω)``. The
    controller is ``kp, ki`` or a :class:`~hinfpi.PI` given as ``kp``.
    For a :class:`~hinfpi.Family`, the :class:`WorstMargins` of the member
    of largest Ms, which it names.
    """
    if isinstance(plant, Family):
        each = [margins(p, kp, ki) for p in plant]
        k = max(range(len(each)), key=lambda i: each[i].ms)
        return WorstMargins(**asdict(each[k]), member=plant.names[k], index=k)
    plant = check_plant(plant)
    kp, ki = gains(kp, ki)
    kp, ki = real_number(kp, "kp"), real_number(ki, "ki")
    base = frequency_grid(plant, kp, ki)
    w = np.geomspace(base[0], base[-1], 8 * len(base))
    w = np.unique(np.concatenate([w, base]))
    loop = loop_response(plant, kp, ki, w)
    factors = _factors(plant, kp, ki)

    def mag1(x: float) -> float:
        return float(abs(loop_response(plant, kp, ki, x))) - 1.0

    def imag(x: float) -> float:
        return float(loop_response(plant, kp, ki, x).imag)

    gm, w_pc = math.inf, math.nan
    crossings = [
        (x, complex(loop_response(plant, kp, ki, x))) for x in _roots_of(imag, w, loop.imag)
    ]
    if factors is not None and factors.m == 0:
        crossings.insert(0, (0.0, complex(factors.c)))  # L(0) = c is real
    for x, lx in crossings:
        if lx.real < 0:
            g = 1.0 / abs(lx)
            if abs(math.log(g)) < abs(math.log(gm)):
                gm, w_pc = g, x
    pm, w_gc, dm = math.inf, math.nan, math.inf
    for x in _roots_of(mag1, w, np.abs(loop) - 1.0) if factors is not None else []:
        lx = complex(loop_response(plant, kp, ki, x))
        # The exact argument, on the branch of the continuous phase.
        arg = math.atan2(lx.imag, lx.real)
        arg += 2 * math.pi * round((_phase(factors, plant.delay, x) - arg) / (2 * math.pi))
        margin = 180.0 + math.degrees(arg)
        if margin < pm:
            pm, w_gc = margin, x
        dm = min(dm, (math.radians(margin) % (2 * math.pi)) / x)
    ms, w_ms = sensitivity_peak(plant, kp, ki)
    ms, w_ms = float(ms), float(w_ms)
    if math.isinf(ms):
        mt, w_mt = math.inf, math.nan
    else:
        t = np.abs(loop / (1 + loop))
        k = int(np.argmax(t))
        lo, hi = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]

        def neg_t(x: float) -> float:
            lx = complex(loop_response(plant, kp, ki, x))
            return -abs(lx / (1 + lx))

        from scipy.optimize import minimize_scalar

        res = minimize_scalar(
            neg_t, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * hi}
        )
        better = -res.fun > t[k]
        mt, w_mt = (-float(res.fun), float(res.x)) if better else (float(t[k]), float(w[k]))
        # The ends of the band: T(0) = 1 with integral action; T(inf) is 0 unless biproper.
        for edge, at in (
            (_t_limit(plant, kp, ki, 0.0), 0.0),
            (_t_limit(plant, kp, ki, math.inf), math.inf),
        ):
            if edge >= mt:
                mt, w_mt = edge, at
    return Margins(gm, w_pc, pm, w_gc, dm, ms, w_ms, mt, w_mt)
