"""Shared plants and independent reference computations (numpy, and scipy to refine)."""

from __future__ import annotations

import numpy as np
import pytest

import hinfpi

# Rational plants of every kind the region must handle.
RATIONAL = {
    "lag3": hinfpi.Plant([1.0], np.polymul(np.polymul([1, 1], [2, 1]), [0.5, 1])),
    "unstable": hinfpi.Plant([1.0, 2.0], np.polymul([1, -1], [1, 3])),
    "rhp_zero": hinfpi.Plant([-1.0, 1.0], np.polymul(np.polymul([1, 1], [1, 2]), [1, 3])),
    "integrator": hinfpi.Plant([1.0], [1.0, 1.0, 0.0]),
    "resonant": hinfpi.Plant([4.0], np.polymul([1, 0.2, 4], [1, 1])),
    "reldeg1": hinfpi.Plant([1.0, 3.0], np.polymul([1, 1], [1, 2])),
    "biproper": hinfpi.Plant([1.0, 2.0], [1.0, 1.0]),
    "biproper2": hinfpi.Plant([2.0, 1.0, 1.0], [1.0, 3.0, 2.0]),
}

DELAY_MODELS = [
    hinfpi.Pade(2),
    hinfpi.Pade(5),
    hinfpi.PadeCascade(2),
    hinfpi.Laguerre(3),
    hinfpi.Kautz(2),
]

# Plants with an exact delay.
DELAYED = {
    "cstr": hinfpi.examples.cstr(),
    "fopdt": hinfpi.Plant.fopdt(1.0, 2.0, 1.0),
    "integrating": hinfpi.Plant([1.0], [1.0, 0.0], 0.5),
    "unstable_fopdt": hinfpi.Plant([1.0], [1.0, -1.0], 0.3),
}


def closed_loop_poly(plant: hinfpi.Plant, kp: float, ki: float) -> np.ndarray:
    """s·den(s) + (kp s + ki)·num(s), by numpy."""
    return np.polyadd(np.polymul(plant.den, [1.0, 0.0]), np.polymul(plant.num, [kp, ki]))


def numpy_roots(plant: hinfpi.Plant, kp: float, ki: float) -> np.ndarray:
    return np.roots(np.trim_zeros(closed_loop_poly(plant, kp, ki), "f"))


def delta(plant: hinfpi.Plant, s: complex, kp: float, ki: float) -> complex:
    """The quasi-polynomial s·den + (kp s + ki)·num·exp(-delay s)."""
    return s * np.polyval(plant.den, s) + (kp * s + ki) * np.polyval(plant.num, s) * np.exp(
        -plant.delay * s
    )


def delta_scale(plant: hinfpi.Plant, s: complex, kp: float, ki: float) -> float:
    """Size of the two terms of Δ: the yardstick for 'Δ(s) = 0'."""
    return abs(s * np.polyval(plant.den, s)) + abs(
        (kp * s + ki) * np.polyval(plant.num, s) * np.exp(-plant.delay * s)
    )


def numpy_s(plant, kp, ki, w):
    """|S(jw)| from numpy alone."""
    s = 1j * np.asarray(w)
    g = np.polyval(plant.num, s) / np.polyval(plant.den, s) * np.exp(-plant.delay * s)
    return 1 / np.abs(1 + (kp + ki / s) * g)


def dense_j(plant, kp, ki, lo, hi, n=2_000_000):
    """sup |S| on [lo, hi]: numpy on n log-spaced points, then bounded Brent
    (scipy) between the neighbours of the best."""
    from scipy.optimize import minimize_scalar

    w = np.geomspace(lo, hi, n)
    s = numpy_s(plant, kp, ki, w)
    k = int(np.argmax(s))
    r = minimize_scalar(
        lambda x: -numpy_s(plant, kp, ki, [x])[0],
        bounds=(w[max(k - 1, 0)], w[min(k + 1, n - 1)]),
        method="bounded",
        options={"xatol": 1e-15},
    )
    return max(s[k], -r.fun)


@pytest.fixture(params=sorted(RATIONAL))
def rational(request: pytest.FixtureRequest) -> hinfpi.Plant:
    return RATIONAL[request.param]


@pytest.fixture(params=sorted(DELAYED))
def delayed(request: pytest.FixtureRequest) -> hinfpi.Plant:
    return DELAYED[request.param]
