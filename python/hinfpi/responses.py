"""Closed-loop step responses with the exact dead time, and what they measure."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import finite_array, real_number
from ._json import dumps, jsonable
from .checks import check_plant
from .controller import PI, gains
from .delays import Pade
from .errors import ArgumentError
from .family import Family
from .plant import Plant
from .roots import abscissa
from .timesweep import measure_pairs

__all__ = ["StepResponse", "step_response", "worst_reference"]

#: Internal samples per horizon when the caller gives no time grid.
SAMPLES = 6000


@dataclass(frozen=True, eq=False)
class StepResponse:
    """A unit step response of the PI loop.

    Attributes
    ----------
    input : {"reference", "load"}
        A step of the reference r, or of a load d at the plant input.
    t, y, u : ndarray
        Time, plant output and controller output.
    band : float
        Relative band of the settling and recovery times (0.02: 2 %).
    settling_time : float
        Reference: the last time ``|y - y_final| > band·|y_final|``; ``inf``
        if y has not settled by the end of the horizon, or the loop has no
        nonzero final value to settle to.
    overshoot : float
        Reference: ``max(y) - y_final`` as a percentage of ``y_final``, ``>= 0``.
    rise_time : float
        Reference: from 10 % to 90 % of ``y_final``.
    iae : float
        Load: integral of ``|y|``; ``inf`` when y settles to an offset
        (P control, ``ki = 0``).
    peak : float
        Load: largest ``|y|``.
    recovery_time : float
        Load: the last time ``|y - y_final| > band · peak``.

    ``y_final`` is the final value of a stable loop (:func:`final_value`):
    1 and 0 under integral action, an offset under P control.

    Metrics that do not apply to the input are NaN.
    """

    input: str
    kp: float
    ki: float
    t: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    band: float
    settling_time: float
    overshoot: float
    rise_time: float
    iae: float
    peak: float
    recovery_time: float

    def metrics(self) -> dict[str, float]:
        """The metrics that apply to this input."""
        names = (
            ("settling_time", "overshoot", "rise_time")
            if self.input == "reference"
            else ("iae", "peak", "recovery_time")
        )
        return {n: getattr(self, n) for n in names}

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "input": self.input,
                "kp": self.kp,
                "ki": self.ki,
                "band": self.band,
                "t": self.t,
                "y": self.y,
                "u": self.u,
                **self.metrics(),
            }
        )

    def to_json(self) -> str:
        return dumps(self.to_dict())


def _crossing(t: NDArray, y: NDArray, level: float) -> float:
    """First time y reaches `level` (linear interpolation), NaN if never."""
    above = np.flatnonzero(y >= level)
    if len(above) == 0:
        return math.nan
    k = int(above[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def _last_exit(t: NDArray, dev: NDArray, limit: float) -> float:
    """Last time |dev| > limit, interpolated; inf if it is still out at the end."""
    out = np.flatnonzero(np.abs(dev) > limit)
    if len(out) == 0:
        return 0.0
    k = int(out[-1])
    if k == len(t) - 1:
        return math.inf
    a, b = abs(dev[k]), abs(dev[k + 1])
    return float(t[k] + (a - limit) * (t[k + 1] - t[k]) / (a - b))


def final_value(
    plant: Plant, kp: float, ki: float, input: Literal["reference", "load"] = "reference"
) -> float:
    """``lim y(t)`` of the stable loop, by the final value theorem.

    ``y/r = C G/(1 + C G)`` and ``y/d = G/(1 + C G)`` at s = 0: 1 and 0 under
    integral action, ``kp G(0)/(1 + kp G(0))`` and ``G(0)/(1 + kp G(0))``
    under P control (``ki = 0``). NaN when the closed loop has a root at
    s = 0 (no final value).
    """
    # C = cn/cd; with ki = 0 the controller has no integrator to cancel.
    cn0, cd0 = (ki, 0.0) if ki != 0 else (kp, 1.0)
    n0, d0 = plant.num[-1], plant.den[-1]
    char0 = cd0 * d0 + cn0 * n0
    if char0 == 0:
        return math.nan
    return float((cn0 if input == "reference" else cd0) * n0 / char0)


def _decay(plant: Plant, kp: float, ki: float) -> float:
    """The closed loop's certified abscissa. For ki = 0, that of the P loop
    ``den + kp·num·e^{-τs}``, without the root at s = 0 of the PI
    characteristic function (a Padé model's was used once: a horizon of
    13.9 s for a loop settling in 23.4 s, hostile finding)."""
    if ki != 0:
        return float(abscissa(plant, kp, ki))
    alpha = float(plant._core.abscissa(np.array([kp], float), np.zeros(1), True)[0])
    if math.isnan(alpha):
        # No certificate (clustered roots): a Padé model gives the size.
        model = plant.approximate(Pade(10)) if plant.has_delay else plant
        alpha = float(np.roots(np.polyadd(model.den, kp * model.num)).real.max())
    return alpha


def default_horizon(plant: Plant, kp: float, ki: float, band: float = 0.02) -> float:
    """Long enough for the slowest closed-loop mode to fall to band/50:
    ``delay + ln(50/band)/|abscissa|``; for an unstable loop, 20 times the
    plant's slowest time scale."""
    alpha = _decay(plant, kp, ki)
    if alpha < 0:
        return plant.delay + math.log(50.0 / band) / -alpha
    scales = [abs(r) for r in np.roots(plant.den) if abs(r) > 0] + [1.0]
    return plant.delay + 20.0 / min(scales)


# The core's limit on simulation steps.
MAX_STEPS = 50_000_000


def _grid(plant: Plant, horizon: float) -> tuple[float, int]:
    """An internal step that divides the delay and resolves the plant's poles."""
    fast = max([abs(r) for r in np.roots(plant.den)] + [1e-300])
    h = min(horizon / SAMPLES, 0.2 / fast)
    if plant.has_delay:
        h = plant.delay / math.ceil(plant.delay / h)
    return h, math.ceil(horizon / h - 1e-9)


#: Steps of time_sweep's engine over a response's horizon, at least, for
#: its metrics: its run ends at the first step at or past the horizon, so
#: they take in at most 1/20000 of it beyond (its own steps, about 1.2 s on
#: the CSTR, put 0.3 % more overshoot into a response cut short at 20 s).
ENGINE_STEPS = 20_000

#: The metrics of the other input.
_NOT_MEASURED = (math.nan, math.nan, math.nan)


def measured(
    plant: Plant,
    kp: float,
    ki: float,
    band: float,
    *,
    horizon: float | None = None,
    max_horizon: float | None = None,
) -> dict[str, float] | None:
    """:func:`~hinfpi.time_sweep`'s measures of a stable loop over `horizon`,
    or over its own (None, at most `max_horizon`), stretched as time_sweep
    stretches it while the loop has not settled: peaks and exits found
    between the steps, on their quintics (a last peak out of the band
    between two samples in it, missed on the samples, put a settling time
    1.2 % early). None for a loop it does not measure (unstable), or whose
    steps it cannot take (see ``time_sweep``)."""
    try:
        m = measure_pairs(
            plant, [kp], [ki], t=horizon, band=band, steps=ENGINE_STEPS, max_horizon=max_horizon
        )
    except ArgumentError:
        return None
    return {k: float(v[0]) for k, v in m.items()} if m["stable"][0] else None


def _sampled(
    plant: Plant,
    kp: float,
    ki: float,
    input: Literal["reference", "load"],
    band: float,
    tt: NDArray,
    y: NDArray,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The measures of (tt, y) on its samples: (settling time, overshoot,
    rise time) and (IAE, peak, recovery time), NaN where not the input's."""
    final = final_value(plant, kp, ki, input)
    if input == "reference":
        if final != 0 and math.isfinite(final):
            rel = y / final
            ts = _last_exit(tt, rel - 1.0, band)
            over = max(0.0, float(rel.max()) - 1.0) * 100.0
            rise = _crossing(tt, rel, 0.9) - _crossing(tt, rel, 0.1)
            return (ts, over, rise), _NOT_MEASURED
        return (math.inf, math.nan, math.nan), _NOT_MEASURED
    peak = float(np.max(np.abs(y)))
    iae = float(np.trapezoid(np.abs(y), tt)) if final == 0 else math.inf
    recovery = _last_exit(tt, y - final, band * peak) if math.isfinite(final) else math.inf
    return _NOT_MEASURED, (iae, peak, recovery)


def step_response(
    plant: Plant | Family,
    kp: float | PI,
    ki: float | None = None,
    t: ArrayLike | None = None,
    *,
    input: Literal["reference", "load"] = "reference",
    band: float = 0.02,
) -> StepResponse | tuple[StepResponse, ...]:
    """Unit step response of the PI loop, with the exact dead time.

    Parameters
    ----------
    plant : Plant or Family
        For a :class:`~hinfpi.Family`, a tuple of responses, one per member
        in order (each over its own horizon unless ``t`` is given).
    kp, ki : float
        The controller; or a :class:`~hinfpi.PI` as ``kp`` and no ``ki``.
    t : array_like, optional
        Increasing times from 0 at which to return y and u. Default: the
        internal grid over a horizon from the loop's dynamics
        (:func:`default_horizon`), stretched fourfold, up to three times,
        while a stable loop has not settled (as :func:`~hinfpi.time_sweep`'s).
    input : {"reference", "load"}
        Step of the reference, or of a load at the plant input (``y/d = G S``).
    band : float
        Relative band for the settling and recovery times.

    Notes
    -----
    ``ki = 0`` is a P controller. The delay is simulated exactly, on an
    internal grid whose step divides it (RK4 with Hermite interpolation of
    the delayed input, fourth order; the delay-free loop is discretised
    exactly); y and u at ``t`` are the solution at those times, to the same
    accuracy, not interpolated. The metrics of a stable loop are
    :func:`~hinfpi.time_sweep`'s over the same horizon, in steps of at most
    1/20000 of it (sixth order, peaks and exits found between steps; the
    run ends at the first step at or past the horizon), so the two agree to
    their accuracy; those of an unstable
    loop, or of one whose steps time_sweep cannot take, are measured on the
    internal grid.
    """
    if isinstance(plant, Family):
        return tuple(step_response(p, kp, ki, t, input=input, band=band) for p in plant)
    return simulated(plant, kp, ki, t, input, band, engine=True)


def simulated(
    plant: Plant,
    kp: float | PI,
    ki: float | None,
    t: ArrayLike | None,
    input: Literal["reference", "load"],
    band: float,
    *,
    engine: bool,
) -> StepResponse:
    """:func:`step_response` of one plant, its metrics from time_sweep's
    engine (`engine`) or, for a check by another scheme, on the samples of
    its own RK4 grid (the measured optimum's verification)."""
    plant = check_plant(plant)
    kp, ki = gains(kp, ki)
    kp, ki = real_number(kp, "kp"), real_number(ki, "ki")
    band = real_number(band, "band")
    if not 0 < band < 1:
        raise ArgumentError(f"band: must lie in (0, 1), got {band}")
    if input not in ("reference", "load"):
        raise ArgumentError(f"input: must be 'reference' or 'load', got {input!r}")
    metrics = None
    if t is None:
        times = np.empty(0)
        horizon = default_horizon(plant, kp, ki, band)
        if engine:
            # The loop's own horizon, as time_sweep takes it: stretched while
            # a stable loop has not settled (the rule reads the slowest
            # mode's decay, not its residue: a 4012 % overshoot of
            # 1/(s - 1) e^{-0.9 s} settles at 129.0 s after a horizon of
            # 125.8 s, and was reported inf; hostile finding).
            metrics = measured(plant, kp, ki, band)
            if metrics is not None:
                horizon = metrics["horizon"]
    else:
        times = finite_array(t, "t")
        if times.ndim != 1 or len(times) < 2 or times[0] < 0 or np.any(np.diff(times) <= 0):
            raise ArgumentError("t: must be a 1-D increasing grid of times >= 0")
        horizon = float(times[-1])
        if engine:
            metrics = measured(plant, kp, ki, band, horizon=horizon)
    h, steps = _grid(plant, horizon)
    if steps > MAX_STEPS:
        # Explicit RK4 must resolve the fastest pole over the whole horizon.
        what = "the default horizon" if t is None else "t"
        raise ArgumentError(
            f"{'plant' if t is None else 't'}: {what} of {horizon:.4g} with a step of {h:.3g} "
            f"(the fastest pole) needs {steps:.3g} steps, more than {MAX_STEPS:.0e}; pass a "
            "shorter t, or drop poles far faster than the loop from the model"
        )
    tt, y, u, y_at, u_at = plant._core.step_response(
        (kp, ki), input == "load", h, steps, np.ascontiguousarray(times)
    )
    if metrics is None:
        ref, load = _sampled(plant, kp, ki, input, band, tt, y)
    elif input == "reference":
        ref = tuple(metrics[k] for k in ("settling_time", "overshoot", "rise_time"))
        load = _NOT_MEASURED
    else:
        ref = _NOT_MEASURED
        load = tuple(metrics[k] for k in ("load_iae", "load_peak", "load_recovery_time"))
    if t is not None:
        tt, y, u = times, y_at, u_at
    for a in (tt, y, u):
        a.setflags(write=False)
    return StepResponse(input, kp, ki, tt, y, u, band, *ref, *load)


def worst_reference(
    plant: Plant | Family,
    kp: float,
    ki: float,
    *,
    band: float = 0.02,
    horizon: float | None = None,
) -> dict[str, float]:
    """The reference step's metrics, or for a family the slowest settling
    time and the largest overshoot over its members, each over its own
    horizon or over `horizon`."""
    t = None if horizon is None else np.linspace(0.0, horizon, 2001)
    rs = step_response(plant, kp, ki, t, band=band)
    rs = rs if isinstance(rs, tuple) else (rs,)
    return {
        "settling_time": max(r.settling_time for r in rs),
        "overshoot": max(r.overshoot for r in rs),
    }
