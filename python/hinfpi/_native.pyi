"""Stubs for the Rust extension ``hinfpi._native`` (see rust/py.rs)."""

import numpy as np
from numpy.typing import NDArray

PARALLEL_THRESHOLD: int
__version__: str

Floats = NDArray[np.float64]
#: The D-region (sigma, zeta).
Region = tuple[float, float | None]
#: A frequency grid w and the band's upper edge w1 >= max(w).
Band = tuple[Floats, float]

class CorePlant:
    """A validated plant with its precomputed root-finding and frequency data."""

    def __init__(self, num: Floats, den: Floats, delay: float) -> None: ...
    @property
    def num(self) -> Floats: ...
    @property
    def den(self) -> Floats: ...
    def freqresp(self, w: Floats) -> NDArray[np.complex128]: ...
    def approximate(self, method: str, order: int) -> tuple[Floats, Floats]: ...
    def contains(self, region: Region, kp: Floats, ki: Floats) -> tuple[NDArray[np.bool_], int]: ...
    def abscissa(self, kp: Floats, ki: Floats, proportional: bool) -> Floats: ...
    def crb(
        self,
        edge: tuple[str, float],
        span: tuple[float, float | None],
        window: tuple[float, float, float, float],
        tol: float,
        max_points: int,
    ) -> Floats: ...
    def edges(self, region: Region) -> list[tuple[str, float, float, float | None]]: ...
    def rrb(self, sigma: float) -> tuple[float, float, float]: ...
    def frequency_scale(self) -> float: ...
    def sensitivity_peak(
        self, band: Band, kp: Floats, ki: Floats, cover: bool = True
    ) -> tuple[Floats, Floats]: ...
    def sweep(
        self, band: Band, region: Region, kp: Floats, ki: Floats, abscissa: bool
    ) -> tuple[Floats, Floats, Floats, NDArray[np.bool_]]: ...
    def step_response(
        self, pi: tuple[float, float], load: bool, h: float, steps: int, at: Floats
    ) -> tuple[Floats, Floats, Floats, Floats, Floats]: ...
    def time_sweep(
        self,
        kp: Floats,
        ki: Floats,
        timing: tuple[float, float | None, int, float | None],
    ) -> tuple[
        Floats, Floats, Floats, Floats, Floats, Floats, Floats, Floats, Floats, NDArray[np.bool_]
    ]: ...
