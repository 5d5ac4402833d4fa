"""Time-domain maps: every controller of a (kp, ki) grid simulated with the
exact dead time, and what its reference and load responses measure."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import finite_array, integer, real_number
from ._json import dumps, jsonable
from .checks import check_grid, check_plant
from .errors import ArgumentError
from .plant import Plant

__all__ = ["TimeSweep", "time_sweep", "MEASURES"]

#: Bytes a controller of a time sweep takes at its peak (the maps, the
#: pairs, the core's results; 291 measured 1000 x 1000 on the CSTR), for the
#: size check.
TIME_SWEEP_BYTES = 320

#: The maps a time sweep holds, in the core's order.
MEASURES = (
    "settling_time",
    "overshoot",
    "rise_time",
    "iae",
    "load_iae",
    "load_peak",
    "load_recovery_time",
    "horizon",
    "step",
)

#: Default steps over each controller's horizon, at least: the plant's
#: transition over a step is exact and the delayed input a quintic Hermite
#: interpolant, and the step also resolves the fastest root that matters, so
#: the measured times lie within about 2e-9 of a solve 60 times finer over
#: the CSTR's stability region.
STEPS = 200


@dataclass(frozen=True, eq=False)
class TimeSweep:
    """Measured responses over a grid of controllers.

    Maps have shape ``(len(ki), len(kp))``: rows follow ki, columns kp.

    Attributes
    ----------
    kp, ki : ndarray
        The grid's axes.
    band : float
        Relative band of the settling and recovery times.
    stable : ndarray of bool
        Every closed-loop root in Re s < 0, by the certified count.
    settling_time : ndarray
        Unit reference step: the last exit from ``|y - y_final| <= band·|y_final|``,
        interpolated within a step; ``inf`` for an unstable loop, one that
        has not settled by the end of its horizon, or one without a nonzero
        final value to settle to (``kp = ki = 0``).
    overshoot : ndarray
        Reference step: ``max y / y_final - 1`` in %, ``>= 0``; ``inf`` when
        unstable, NaN without a nonzero final value.
    rise_time : ndarray
        Reference step: from 10 % to 90 % of ``y_final``; NaN when unstable,
        without a nonzero final value, or when 90 % is not reached within the
        horizon.
    iae : ndarray
        Reference step: ``∫|1 - y| dt`` over the horizon; ``inf`` when the
        error does not settle to 0 (unstable, or P control).
    load_iae, load_peak, load_recovery_time : ndarray
        Unit load step at the plant input: ``∫|y| dt``, ``max |y|`` and the last
        time ``|y - y_final| > band · max|y|``; ``inf`` when unstable (and the
        IAE also under P control, which leaves an offset).
    horizon, step : ndarray
        Each controller's simulated span and step (0 and NaN when unstable):
        by default ``delay + ln(50/band)/|abscissa|``, the time the slowest
        mode takes to fall to band/50, as :func:`hinfpi.step_response` uses.
    """

    plant: Plant
    kp: NDArray[np.float64]
    ki: NDArray[np.float64]
    band: float
    stable: NDArray[np.bool_]
    settling_time: NDArray[np.float64]
    overshoot: NDArray[np.float64]
    rise_time: NDArray[np.float64]
    iae: NDArray[np.float64]
    load_iae: NDArray[np.float64]
    load_peak: NDArray[np.float64]
    load_recovery_time: NDArray[np.float64]
    horizon: NDArray[np.float64]
    step: NDArray[np.float64]

    def meets(
        self, settling_time: float | None = None, overshoot: float | None = None
    ) -> NDArray[np.bool_]:
        """Where the loop is stable, its output settles to the setpoint, and
        the measured settling time is at most `settling_time` (and the
        overshoot at most `overshoot` %).

        A P controller (ki = 0) on a plant without an integrator settles to
        an offset: its settling time is measured against its own final
        value, but it does not meet a settling time for the setpoint."""
        ok = self.stable & to_setpoint(self.plant, self.ki[:, None])
        if settling_time is not None:
            ok &= self.settling_time <= real_number(settling_time, "settling_time")
        if overshoot is not None:
            ok &= self.overshoot <= real_number(overshoot, "overshoot", minimum=0.0)
        return ok

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "plant": self.plant.to_dict(),
                "band": self.band,
                "kp": self.kp,
                "ki": self.ki,
                "stable": self.stable,
                **{name: getattr(self, name) for name in MEASURES},
            }
        )

    def to_json(self) -> str:
        return dumps(self.to_dict())


def _horizon(value: Any, name: str) -> float | None:
    if value is None:
        return None
    v = real_number(value, name)
    if not v > 0:
        raise ArgumentError(f"{name}: the horizon must be > 0, got {v}")
    return v


def to_setpoint(plant: Plant, ki: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Where a stable loop's output settles to the setpoint: with integral
    action, or on a plant with an integrator (a P controller on any other
    settles to an offset)."""
    return np.asarray(ki != 0) | (plant.den[-1] == 0)


def measure_pairs(
    plant: Plant,
    kp: ArrayLike,
    ki: ArrayLike,
    *,
    t: float | None = None,
    band: float = 0.02,
    steps: int = STEPS,
    max_horizon: float | None = None,
) -> dict[str, NDArray[Any]]:
    """The measures of controllers given as pairs (kp and ki of one shape).

    Parameters are as for :func:`time_sweep`; the result maps each name of
    :data:`MEASURES` and ``"stable"`` to an array with one value per pair.
    """
    plant = check_plant(plant)
    p, i = (np.atleast_1d(finite_array(v, name)) for v, name in ((kp, "kp"), (ki, "ki")))
    # Pairs: arrays of (1, 2) and (2, 1) hold two values each but no pairs.
    if p.shape != i.shape:
        raise ArgumentError(f"kp, ki: need the same shape (pairs), got {p.shape} and {i.shape}")
    p, i = np.ascontiguousarray(p).ravel(), np.ascontiguousarray(i).ravel()
    band = real_number(band, "band")
    if not 0 < band < 1:
        raise ArgumentError(f"band: must lie in (0, 1), got {band}")
    t, max_horizon = (_horizon(v, name) for v, name in ((t, "t"), (max_horizon, "max_horizon")))
    steps = integer(steps, "steps", minimum=2, maximum=2_000_000)
    *maps, stable = plant._core.time_sweep(p, i, (band, t, steps, max_horizon))
    return {"stable": stable, **dict(zip(MEASURES, maps, strict=True))}


def time_sweep(
    plant: Plant,
    kp: ArrayLike,
    ki: ArrayLike,
    *,
    t: float | None = None,
    band: float = 0.02,
    steps: int = STEPS,
    max_horizon: float | None = None,
) -> TimeSweep:
    """Simulate every controller of the grid ``kp × ki`` and measure its
    reference and load step responses, with the exact dead time.

    Parameters
    ----------
    plant : Plant
    kp, ki : array_like
        Increasing 1-D axes of the grid.
    t : float, optional
        A common horizon. Default: each stable controller's own,
        ``delay + ln(50/band)/|abscissa|`` from its certified abscissa, long
        enough for its slowest mode to fall to band/50, so every stable
        controller is seen settling. A run ends at the first sample at or
        past `t`; a settling or recovery time past `t` is ``inf`` (not
        within it).
    band : float
        Relative band of the settling and recovery times, in (0, 1).
    steps : int
        Steps over each horizon, at least; the step also resolves the
        fastest closed-loop root with a residue that matters (0.5 rad per step
        for a unit residue, 1.6 with a delay, longer for smaller residues)
        and divides the delay. With a delay it also resolves the plant's
        own response after the corners the delay brings (a lag far faster
        than the delay needs steps near its time constant).
    max_horizon : float, optional
        Bound the own horizons: a controller whose slowest mode is slower
        (near the stability boundary) is simulated this long only, or as
        long as the core's most steps reach if that is shorter (its
        ``horizon`` says which), and one still out of the band then gets
        ``inf``. Each step costs the same for every controller, so this
        bounds the sweep's time.

    Returns
    -------
    TimeSweep
        Maps of shape ``(len(ki), len(kp))``.

    Raises
    ------
    ArgumentError
        When a horizon asked for (`t`), an own horizon without
        `max_horizon`, or one that the steps of a fast lag beside the delay
        must cover, needs more steps than the core allows: it is never cut
        short (the message gives the longest that fits).

    Notes
    -----
    One simulation per controller gives both responses: the load response
    ``y_d = G S`` is simulated, and the reference response is
    ``y_r = C y_d = kp y_d + ki ∫y_d``. With a delay the plant's transition
    over a step is exact and shared by every controller; the delayed
    controller output is a quintic Hermite interpolant of its stored
    samples, slopes and curvatures (sixth order, the kinks at multiples of
    the delay on grid points). Without one each loop is discretised exactly. Unstable loops
    (certified count) are not simulated.
    """
    kp_axis, ki_axis = check_grid(kp, ki, minimum=1, bytes_per_pair=TIME_SWEEP_BYTES)
    gp, gi = np.meshgrid(kp_axis, ki_axis)
    out = measure_pairs(plant, gp, gi, t=t, band=band, steps=steps, max_horizon=max_horizon)
    shape = gi.shape
    maps = {name: a.reshape(shape) for name, a in out.items()}
    for a in maps.values():
        a.setflags(write=False)
    for a in (kp_axis, ki_axis):
        a.setflags(write=False)
    return TimeSweep(check_plant(plant), kp_axis, ki_axis, float(band), **maps)
