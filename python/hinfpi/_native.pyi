"""Stubs for the Rust extension ``hinfpi._native`` (see rust/py.rs)."""

import numpy as np
from numpy.typing import NDArray

PARALLEL_THRESHOLD: int
__version__: str

def validate_plant(
    num: NDArray[np.float64], den: NDArray[np.float64], delay: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def freqresp(
    num: NDArray[np.float64], den: NDArray[np.float64], delay: float, w: NDArray[np.float64]
) -> NDArray[np.complex128]: ...
def approximate(
    num: NDArray[np.float64], den: NDArray[np.float64], delay: float, method: str, order: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def contains(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    sigma: float,
    zeta: float | None,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
) -> NDArray[np.bool_]: ...
def abscissa(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
) -> NDArray[np.float64]: ...
def crb(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    kind: str,
    value: float,
    start: float,
    stop: float | None,
    window: tuple[float, float, float, float],
    tol: float,
    max_points: int,
) -> NDArray[np.float64]: ...
def rrb(
    num: NDArray[np.float64], den: NDArray[np.float64], delay: float, sigma: float
) -> tuple[float, float, float]: ...
def frequency_scale(num: NDArray[np.float64], den: NDArray[np.float64], delay: float) -> float: ...
def sensitivity_peak(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    w: NDArray[np.float64],
    w1: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def sweep(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    w: NDArray[np.float64],
    w1: float,
    sigma: float,
    zeta: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]: ...
def step_response(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    kp: float,
    ki: float,
    load: bool,
    h: float,
    steps: int,
    at: NDArray[np.float64],
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]: ...
def time_sweep(
    num: NDArray[np.float64],
    den: NDArray[np.float64],
    delay: float,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    band: float,
    horizon: float | None,
    steps: int,
    cap: float | None,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
]: ...
