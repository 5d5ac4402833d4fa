"""The argument checks that several public functions share: the plant, the
D-region (sigma, zeta) and the band of J, each error naming its argument."""

from __future__ import annotations

import math
from concurrent.futures import Executor
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import check_memory, finite_array, real_number
from .errors import ArgumentError, ArgumentTypeError
from .plant import Plant, plant_frequencies

__all__ = [
    "check_plant",
    "check_spec",
    "check_w1",
    "check_executor",
    "check_grid",
    "MIN_W1",
]

#: Lowest band edge accepted, as a fraction of the plant's slowest frequency
#: scale (its smallest pole or zero modulus, or 1/delay): a band that far
#: below the plant's dynamics says nothing about robustness, and further down
#: ``|ki G(jω)/ω|²`` overflows (J came out NaN for ``w1 = 1e-300``).
MIN_W1 = 1e-6


def check_plant(plant: Any) -> Plant:
    if not isinstance(plant, Plant):
        raise ArgumentTypeError(f"plant: must be a hinfpi.Plant, got {type(plant).__name__}")
    return plant


def _axis(values: ArrayLike, name: str, minimum: int) -> NDArray[np.float64]:
    a = np.ascontiguousarray(finite_array(values, name))
    if a.ndim != 1 or len(a) < minimum:
        plural = "s" if minimum > 1 else ""
        raise ArgumentError(
            f"{name}: must be a 1-D grid of at least {minimum} value{plural}, got shape {a.shape}"
        )
    if not np.all(np.diff(a) > 0):
        raise ArgumentError(f"{name}: grid values must be strictly increasing")
    return a


def check_grid(
    kp: ArrayLike, ki: ArrayLike, *, minimum: int, bytes_per_pair: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The grid's axes (1-D, strictly increasing, at least `minimum` values
    each), refused when its maps would take more than half the machine's
    memory: past that the core's allocation fails, and a failed allocation
    aborts the interpreter (a 100 000 x 100 000 sweep asked for 80 GB,
    hostile finding)."""
    # Sized before the axes are copied and checked: a 1e9-long axis alone
    # took 16 GB there (hostile finding).
    n_kp, n_ki = np.size(kp), np.size(ki)
    need = float(n_kp) * n_ki * bytes_per_pair
    check_memory(need, f"a {n_kp} x {n_ki} grid needs", "sweep it in tiles", " for its maps")
    return _axis(kp, "kp", minimum), _axis(ki, "ki", minimum)


def check_executor(executor: Any) -> Executor | None:
    """An executor to run work on, or None. A process pool may start its
    workers by any method: a forked worker makes its own native thread pool
    (see ``rust/pool.rs``)."""
    if executor is not None and not isinstance(executor, Executor):
        raise ArgumentTypeError(
            f"executor: must be a concurrent.futures.Executor, got {type(executor).__name__}"
        )
    return executor


def check_spec(sigma: Any, zeta: Any) -> tuple[float, float | None]:
    sigma = real_number(sigma, "sigma", minimum=0.0)
    if zeta is not None:
        zeta = real_number(zeta, "zeta")
        if not 0.0 < zeta < 1.0:
            raise ArgumentError(f"zeta: must lie in (0, 1), got {zeta}")
    return sigma, zeta


def check_w1(w1: object, plant: Plant) -> float:
    """The band edge: ``inf``, or finite and at least :data:`MIN_W1` times the
    plant's slowest frequency scale."""
    if isinstance(w1, (int, float, np.integer, np.floating)) and math.isinf(float(w1)):
        if float(w1) < 0:
            raise ArgumentError(f"w1: must be > 0, got {w1}")
        return math.inf
    w1 = real_number(w1, "w1")
    if w1 <= 0:
        raise ArgumentError(f"w1: must be > 0, got {w1}")
    floor = MIN_W1 * min(plant_frequencies(plant)[1])
    if w1 < floor:
        raise ArgumentError(
            f"w1: must be >= {floor:.3g} ({MIN_W1:g} times the plant's slowest frequency "
            f"scale), got {w1:g}"
        )
    return w1
