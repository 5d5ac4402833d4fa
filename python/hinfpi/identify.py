"""Identification from bump tests: FOPDT, SOPDT and integrating models fitted
to logged input and output samples by least squares on the simulated
response, with the dead time as a continuous parameter."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import real_array, real_number
from ._json import dumps, jsonable
from .errors import ArgumentError, IdentificationError, ShapeError
from .plant import Plant

__all__ = ["Fit", "identify", "MODELS"]

#: Parameter names of each model, in the order of ``Fit.params``.
MODELS: dict[str, tuple[str, ...]] = {
    "fopdt": ("k", "T", "L"),
    "sopdt": ("k", "T1", "T2", "L"),
    "sopdt-underdamped": ("k", "wn", "zeta", "L"),
    "ipdt": ("k", "L"),
}

#: Samples after the first move needed per fitted parameter: fewer leave the
#: residual's variance, hence the standard errors, without meaning.
SAMPLES_PER_PARAMETER = 3
#: A fitted response smaller than this many residual RMS is noise, not a model.
MIN_SIGNAL_TO_NOISE = 3.0
#: A model that explains less than this NRMSE fit (%) is the wrong model.
MIN_FIT = 50.0
#: SOPDT lags this close (relative) are one double lag, for the errors.
MERGED = 1e-3
#: Elements of the (samples x moves) superposition evaluated at once.
_CHUNK = 1 << 20


@dataclass(frozen=True, eq=False)
class Fit:
    """A model identified from step-test data.

    Attributes
    ----------
    model : str
        ``"fopdt"``, ``"sopdt"``, ``"sopdt-underdamped"`` or ``"ipdt"``.
    params : dict of str to float
        The model's parameters by name (:data:`MODELS`): gain ``k``, time
        constants ``T``, ``T1 >= T2``, natural frequency ``wn`` and damping
        ``zeta``, dead time ``L``.
    stderr : dict of str to float
        Their standard errors, from the Jacobian at the optimum
        (``s² (JᵀJ)⁻¹`` with ``s²`` the residual variance); they assume white
        noise and a correct model structure. When an SOPDT fit merges its
        lags (``T1 = T2`` within 0.1 %: the edge of real lags, where an
        underdamped model may fit better) both carry the common lag's error.
    plant : Plant
        The model as a transfer function with exact delay.
    u0, y0 : float
        The baselines: the input and output levels of the steady state the
        test started from.
    t, u, y : ndarray
        The samples used (non-finite samples removed).
    y_model : ndarray
        The model's response at ``t``.
    residual : ndarray
        ``y - y_model``.
    fit_percent : float
        NRMSE fit as MATLAB's ``compare`` reports it,
        ``100 (1 - ‖y - ŷ‖ / ‖y - mean(y)‖)``; 100 is a perfect fit.
    skipped : int
        Samples skipped because t, u or y was NaN (or infinite).
    """

    model: str
    params: dict[str, float]
    stderr: dict[str, float]
    plant: Plant
    u0: float
    y0: float
    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    y_model: NDArray[np.float64]
    residual: NDArray[np.float64]
    fit_percent: float
    skipped: int

    def describe(self) -> list[str]:
        """One line per parameter, ``"k = 2.001 ± 0.0031"``."""
        return [
            f"{name} = {value:.6g} ± {self.stderr[name]:.2g}" for name, value in self.params.items()
        ]

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "model": self.model,
                "params": self.params,
                "stderr": self.stderr,
                "plant": self.plant.to_dict(),
                "u0": self.u0,
                "y0": self.y0,
                "fit_percent": self.fit_percent,
                "skipped": self.skipped,
                "t": self.t,
                "u": self.u,
                "y": self.y,
                "y_model": self.y_model,
                "residual": self.residual,
            }
        )

    def to_json(self) -> str:
        return dumps(self.to_dict(), indent=2)


def _unit_step(model: str, shape: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray:
    """Unit-gain, delay-free step response of the model at ``tau >= 0``."""
    if model == "fopdt":
        return -np.expm1(-tau / shape[0])
    if model == "sopdt":
        # 1 - (T1 e^{-t/T1} - T2 e^{-t/T2})/(T1 - T2), written as
        # 1 - e^{-t/T1} (1 + t/T1 · (1 - e^{-x})/x), x = t (T1 - T2)/(T1 T2):
        # no cancellation as T2 -> T1 (the double lag is x = 0), and with
        # T1 >= T2 no overflow.
        a, b = max(shape), min(shape)
        x = tau * ((a - b) / (a * b))
        phi = np.ones_like(x)
        pos = x > 0
        phi[pos] = -np.expm1(-x[pos]) / x[pos]
        return 1.0 - np.exp(-tau / a) * (1.0 + tau / a * phi)
    if model == "sopdt-underdamped":
        wn, zeta = shape
        wd = wn * math.sqrt(max(1.0 - zeta * zeta, 0.0))
        # zeta/sqrt(1-zeta²) · sin(wd t) = zeta wn t · sinc: finite at zeta = 1.
        osc = np.cos(wd * tau) + zeta * wn * tau * np.sinc(wd * tau / math.pi)
        return 1.0 - np.exp(-zeta * wn * tau) * osc
    return tau  # ipdt


def _superpose(
    model: str,
    shape: NDArray[np.float64],
    delay: float,
    t: NDArray[np.float64],
    moves: NDArray[np.float64],
    steps: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``sum_j steps_j g(t - moves_j - delay)`` with ``g = 0`` before 0:
    the unit-gain response to the piecewise-constant input, exactly."""
    out = np.zeros_like(t)
    per = max(1, _CHUNK // max(len(t), 1))
    for j in range(0, len(moves), per):
        tau = np.maximum(t[:, None] - (moves[None, j : j + per] + delay), 0.0)
        g = _unit_step(model, shape, tau.ravel()).reshape(tau.shape)
        out += g @ steps[j : j + per]
    return out


def _plant(model: str, p: dict[str, float]) -> Plant:
    if model == "fopdt":
        return Plant.fopdt(p["k"], p["T"], p["L"])
    if model == "sopdt":
        return Plant.sopdt(p["k"], p["T1"], p["T2"], p["L"])
    if model == "sopdt-underdamped":
        w2 = p["wn"] ** 2
        return Plant([p["k"] * w2], [1.0, 2.0 * p["zeta"] * p["wn"], w2], p["L"])
    return Plant([p["k"]], [1.0, 0.0], p["L"])


def _samples(
    t: ArrayLike, u: ArrayLike, y: ArrayLike
) -> tuple[NDArray, NDArray, NDArray, NDArray, int]:
    """The checked samples: (t, u) where both are finite (they define the
    input), the mask of those that also have a finite y, and the count of
    samples not fitted."""
    arrays = [real_array(v, name) for v, name in ((t, "t"), (u, "u"), (y, "y"))]
    for a, name in zip(arrays, "tuy", strict=True):
        if a.ndim != 1:
            raise ShapeError(f"{name}: must be 1-D, got shape {a.shape}")
    if not len(arrays[0]) == len(arrays[1]) == len(arrays[2]):
        raise ShapeError(
            f"t, u, y: must have the same length, got {len(arrays[0])}, {len(arrays[1])}, "
            f"{len(arrays[2])}"
        )
    tt, uu, yy = arrays
    known = np.isfinite(tt) & np.isfinite(uu)
    # An unknown input where the input moves leaves the move's time unknown.
    ok = np.flatnonzero(known)
    for i in np.flatnonzero(np.isfinite(tt) & ~np.isfinite(uu)):
        k = np.searchsorted(ok, i)
        if 0 < k < len(ok) and uu[ok[k - 1]] != uu[ok[k]]:
            raise ArgumentError(
                f"u: not finite at t = {tt[i]:g}, where the input moves from {uu[ok[k - 1]]:g} "
                f"to {uu[ok[k]]:g}: the time of the move is unknown"
            )
    tt, uu, yy = tt[known], uu[known], yy[known]
    if len(tt) >= 2 and not np.all(np.diff(tt) > 0):
        k = int(np.flatnonzero(np.diff(tt) <= 0)[0])
        raise ArgumentError(
            f"t: must be strictly increasing, but t = {tt[k + 1]:g} follows t = {tt[k]:g}"
        )
    fitted = np.isfinite(yy)
    return tt, uu, yy, fitted, int(len(known) - fitted.sum())


def _crossing(tau: NDArray, w: NDArray, level: float) -> float | None:
    """First time w reaches `level`, interpolated; None if it never does."""
    above = np.flatnonzero(w >= level)
    if len(above) == 0 or above[0] == 0:
        return None
    k = int(above[0])
    return float(tau[k - 1] + (level - w[k - 1]) * (tau[k] - tau[k - 1]) / (w[k] - w[k - 1]))


def _classical(model: str, tau: NDArray, z: NDArray, span: float) -> tuple[NDArray, float] | None:
    """The textbook estimate (shape, delay) from the response ``z`` to the
    first move alone, normalised by that move: two-point 28.3 % / 63.2 %
    times for the lag models, the tangent (asymptote) of the ramp for the
    integrator. None where the segment does not show it."""
    if len(tau) < 4:
        return None
    if model == "ipdt":
        half = tau >= tau[len(tau) // 2]
        slope, intercept = np.polyfit(tau[half], z[half], 1)
        if slope == 0:
            return None
        return np.empty(0), float(np.clip(-intercept / slope, 0.0, span))
    gain = float(np.mean(z[-max(1, len(z) // 5) :]))
    if gain == 0:
        return None
    w = z / gain
    t28, t63 = _crossing(tau, w, 0.283), _crossing(tau, w, 0.632)
    if t28 is None or t63 is None or t63 <= t28:
        return None
    T = 1.5 * (t63 - t28)
    delay = max(t63 - T, 0.0)
    if model == "fopdt":
        return np.array([T]), delay
    if model == "sopdt":
        return np.array([0.7 * T, 0.3 * T]), delay
    return np.array([1.0 / T, 0.7]), delay


def _shape_grid(model: str, scale: float) -> list[NDArray]:
    """Shapes tried for the start, around the time scale `scale`."""
    ts = scale * np.geomspace(0.05, 2.0, 6)
    if model == "fopdt":
        return [np.array([T]) for T in ts]
    if model == "sopdt":
        return [np.array([T, r * T]) for T in ts for r in (0.05, 0.3, 1.0)]
    if model == "sopdt-underdamped":
        return [np.array([1.0 / T, z]) for T in ts for z in (0.2, 0.5, 0.8)]
    return [np.empty(0)]


def _shape_bounds(model: str, t_lo: float, t_hi: float) -> tuple[list[float], list[float]]:
    if model in ("fopdt", "sopdt"):
        n = 1 if model == "fopdt" else 2
        return [t_lo] * n, [t_hi] * n
    if model == "sopdt-underdamped":
        return [1.0 / t_hi, 1e-3], [1.0 / t_lo, 1.0]
    return [], []


def _edge(model: str, name: str, upper: bool, bound: float) -> str:
    """What a parameter at its bound means, and the model to try instead."""
    where = f"its {'upper' if upper else 'lower'} bound {bound:.4g}"
    hints = {
        ("T", True): "the response keeps rising over the record like an integrator; "
        "try model='ipdt', or log until it settles",
        ("T1", True): "the response keeps rising over the record like an integrator; "
        "try model='ipdt', or log until it settles",
        ("T", False): "the lag is faster than the sampling resolves; sample faster",
        ("T1", False): "the lags are faster than the sampling resolves; sample faster",
        ("T2", False): "the data show no second lag; try model='fopdt'",
        ("wn", True): "the dynamics are faster than the sampling resolves; sample faster",
        ("wn", False): "no oscillation shows within the record; try model='ipdt', or log longer",
        ("zeta", True): "the response is not underdamped; try model='sopdt'",
        ("zeta", False): "the oscillation does not decay within the record; log longer",
        ("L", True): "the response appears only at the end of the record; log longer",
    }
    return (
        f"fit: {name} ran to {where} (model={model!r}): "
        f"{hints.get((name, upper), 'the data do not determine it')}"
    )


def _standard_errors(model: str, p: dict[str, float], jac: NDArray, sse: float) -> dict[str, float]:
    """``sqrt(diag(s² (JᵀJ)⁻¹))`` for the parameters `p` (the Jacobian's
    first columns; a fitted baseline follows them), ``s² = sse / dof``."""
    names = list(p)
    merged = model == "sopdt" and abs(p["T1"] - p["T2"]) <= MERGED * max(p["T1"], p["T2"])
    if merged:
        # A double lag: the response depends on (T1 - T2)² only, so the two
        # columns coincide and the data determine the common lag alone.
        jac = np.column_stack([jac[:, :1], jac[:, 1] + jac[:, 2], jac[:, 3:]])
    dof = max(jac.shape[0] - jac.shape[1], 1)
    se = np.sqrt(np.clip(np.diag(np.linalg.pinv(jac.T @ jac)), 0.0, None) * (sse / dof))
    if merged:
        se = np.insert(se, 2, se[1])
    return {name: float(v) for name, v in zip(names, se[: len(names)], strict=True)}


def identify(
    t: ArrayLike,
    u: ArrayLike,
    y: ArrayLike,
    model: str = "fopdt",
    *,
    u0: float | None = None,
    y0: float | None = None,
) -> Fit:
    """Fit a dead-time model to step-test (bump-test) data.

    Parameters
    ----------
    t : array_like
        Sample times, strictly increasing; the sampling need not be uniform.
    u : array_like
        The input at each sample. It is taken as piecewise constant: ``u[i]``
        is held from ``t[i]`` until the next sample (zero-order hold), so
        every change of u is a step at the sample where it appears. One step,
        a doublet, a pulse or several moves all work; the model's response to
        such an input is a superposition of shifted step responses, which is
        exact. The cost grows with samples x moves, so pass the commanded
        input, not a noisy measured valve position.
    y : array_like
        The measured output at each sample.
    model : {"fopdt", "sopdt", "sopdt-underdamped", "ipdt"}
        ``k e^{-Ls}/(T s + 1)``; ``k e^{-Ls}/((T1 s + 1)(T2 s + 1))``;
        ``k wn² e^{-Ls}/(s² + 2 zeta wn s + wn²)`` with ``0 < zeta <= 1``;
        ``k e^{-Ls}/s`` for level loops and other integrating processes.
    u0 : float, optional
        The input's steady level before the record. Default: ``u`` before its
        first move. If it differs from ``u[0]``, the record starts with a move.
    y0 : float, optional
        The output's level in that steady state, held fixed if given.
        Default: the mean of ``y`` over the samples before the first move,
        refined by the fit (with a delay, samples after the move carry the
        baseline too, and a few noisy samples would bias the gain).

    Returns
    -------
    Fit

    Raises
    ------
    ShapeError
        t, u and y are not 1-D arrays of one length.
    ArgumentError
        Time not increasing, an input that never moves, too few samples
        after the first move, an unknown model.
    IdentificationError
        The response never leaves the noise, or a parameter ran to the edge
        of its range (the message suggests the model to try instead).

    Notes
    -----
    Samples where t, u or y is NaN (or infinite) are skipped and counted
    (``Fit.skipped``); where only y is missing, u still defines the input.
    Least squares (``scipy.optimize.least_squares``, trust-region reflective
    within bounds) on the simulated response, the delay a continuous
    parameter. Starts: the two-point (28.3 % / 63.2 %) or tangent estimate
    from the response to the first move, and the best points of a coarse
    grid of delays and time constants on which the gain and baseline are
    solved exactly (they enter linearly), so a doublet or a pulse, where the
    textbook estimate fails, starts well too. Time constants range from a
    tenth of the median sampling interval to ten times the record after the
    first move, the delay from 0 to that record.
    """
    from scipy.optimize import least_squares

    if not isinstance(model, str) or model not in MODELS:
        raise ArgumentError(f"model: must be one of {', '.join(map(repr, MODELS))}, got {model!r}")
    tt, uu, yy, fitted, skipped = _samples(t, u, y)
    if len(tt) == 0:
        raise ArgumentError("t, u: no sample has a finite time and input")
    u_start = float(uu[0]) if u0 is None else real_number(u0, "u0")
    levels = np.concatenate([[u_start], uu])
    changed = np.flatnonzero(np.diff(levels) != 0)
    if len(changed) == 0:
        raise ArgumentError(f"u: the input never moves (constant at {u_start:g}); nothing to fit")
    moves, steps = tt[changed], np.diff(levels)[changed]
    t_fit, y_fit = tt[fitted], yy[fitted]
    names = MODELS[model]
    free_y0 = y0 is None
    n_par = len(names) + free_y0
    after = int(np.count_nonzero(t_fit > moves[0]))
    if after < SAMPLES_PER_PARAMETER * n_par:
        raise ArgumentError(
            f"y: {after} samples after the first move (t = {moves[0]:g}); model {model!r} needs "
            f"at least {SAMPLES_PER_PARAMETER * n_par}"
        )
    before = t_fit <= moves[0]
    if not free_y0:
        base = real_number(y0, "y0")
    else:
        base = float(np.mean(y_fit[before])) if before.any() else float(y_fit[0])

    span = float(t_fit[-1] - moves[0])
    t_lo = float(np.median(np.diff(t_fit))) / 10.0
    t_hi = 10.0 * span
    s_lo, s_hi = _shape_bounds(model, t_lo, t_hi)
    n_shape = len(s_lo)
    lo = np.array([-np.inf, *s_lo, 0.0] + ([-np.inf] if free_y0 else []))
    hi = np.array([np.inf, *s_hi, span] + ([np.inf] if free_y0 else []))

    def predict(x: NDArray) -> NDArray:
        shape, delay = x[1 : 1 + n_shape], x[1 + n_shape]
        level = x[-1] if free_y0 else base
        return level + x[0] * _superpose(model, shape, delay, t_fit, moves, steps)

    def linear_start(shape: NDArray, delay: float) -> tuple[float, NDArray]:
        """Gain (and baseline) by linear least squares for this shape and delay."""
        g = _superpose(model, shape, delay, t_fit, moves, steps)
        if free_y0:
            a = np.column_stack([g, np.ones_like(g)])
            coef = np.linalg.lstsq(a, y_fit, rcond=None)[0]
            x = np.array([coef[0], *shape, delay, coef[1]])
        else:
            gg = float(g @ g)
            x = np.array([float(g @ (y_fit - base)) / gg if gg > 0 else 0.0, *shape, delay])
        return float(np.sum((predict(x) - y_fit) ** 2)), x

    seg = (t_fit >= moves[0]) & (t_fit < (moves[1] if len(moves) > 1 else np.inf))
    classical = _classical(model, t_fit[seg] - moves[0], (y_fit[seg] - base) / steps[0], span)
    scale = span / 5.0
    if classical is not None and len(classical[0]):
        scale = 1.0 / classical[0][0] if model == "sopdt-underdamped" else float(classical[0][0])
    delays = np.linspace(0.0, 0.8 * span, 9)
    grid = sorted(
        (
            linear_start(np.clip(s, s_lo, s_hi), d)
            for s in _shape_grid(model, scale)
            for d in delays
        ),
        key=lambda c: c[0],
    )
    starts = [x for _, x in grid[:3]]
    if classical is not None:
        starts.append(linear_start(np.clip(classical[0], s_lo, s_hi), classical[1])[1])
    # Solve in units of the record: x = offset + z * xs, residuals in units
    # of y's spread. scipy's finite-difference steps are relative to
    # max(1, |z|), far too coarse for time constants of 1e-6 in seconds, and
    # squared residuals of signals of 1e-170 underflow.
    y_unit = float(np.ptp(y_fit)) or 1.0  # no squares: they underflow first
    k_unit = y_unit / float(np.max(np.abs(steps))) / (span if model == "ipdt" else 1.0)
    shape_units = [1.0 / span if n == "wn" else 1.0 if n == "zeta" else span for n in names[1:-1]]
    xs = np.array([k_unit, *shape_units, span] + ([y_unit] if free_y0 else []))
    offset = np.zeros_like(xs)
    if free_y0:
        offset[-1] = base
    z_lo, z_hi = (lo - offset) / xs, (hi - offset) / xs
    # Strictly inside the bounds, as the trust-region method requires.
    inset = 1e-9 * np.where(np.isfinite(z_hi - z_lo), z_hi - z_lo, 0.0)
    best = min(
        (
            least_squares(
                lambda z: (predict(offset + z * xs) - y_fit) / y_unit,
                np.clip((x0 - offset) / xs, z_lo + inset, z_hi - inset),
                bounds=(z_lo, z_hi),
                jac="3-point",
                x_scale="jac",
            )
            for x0 in starts
        ),
        key=lambda res: res.cost,
    )
    x = offset + best.x * xs
    jac = best.jac * (y_unit / xs)
    if model == "sopdt" and x[2] > x[1]:
        # The model is symmetric in its lags (and they share their bounds):
        # the slower is T1 before the bounds are judged, whichever lag the
        # solver moved, so a lag at a bound is named for what it means.
        x[[1, 2]], jac[:, [1, 2]] = x[[2, 1]], jac[:, [2, 1]]
    y_model = predict(x)
    residual = y_fit - y_model
    rms = y_unit * float(np.sqrt(np.mean((residual / y_unit) ** 2)))
    level = float(x[-1]) if free_y0 else base
    amplitude = float(np.max(np.abs(y_model - level)))
    if not amplitude > MIN_SIGNAL_TO_NOISE * rms:
        raise IdentificationError(
            f"y: the response never leaves the noise (the fitted response moves by "
            f"{amplitude:.3g}, the residual RMS is {rms:.3g}); make a larger move or log longer"
        )
    checks = [(1 + n_shape, "L", True)] + [
        (1 + j, names[1 + j], upper) for j in range(n_shape) for upper in (False, True)
    ]
    for i, name, upper in checks:
        bound = hi[i] if upper else lo[i]
        # Relative to the bound for rates and times (they span decades);
        # zeta's upper bound 1 is the critical damping itself.
        if abs(x[i] - bound) <= (1e-3 if name == "zeta" else 1e-2) * abs(bound):
            raise IdentificationError(_edge(model, name, upper, float(bound)))

    p = {name: float(v) for name, v in zip(names, x, strict=False)}
    err = _standard_errors(model, p, jac, 2.0 * best.cost * y_unit**2)
    spread = float(np.linalg.norm((y_fit - np.mean(y_fit)) / y_unit))
    fit_percent = (
        100.0 * (1.0 - float(np.linalg.norm(residual / y_unit)) / spread) if spread else math.nan
    )
    if not fit_percent >= MIN_FIT:
        raise IdentificationError(
            f"fit: model {model!r} explains the data poorly (fit {fit_percent:.1f} %, below "
            f"{MIN_FIT:g} %); try another model ({', '.join(m for m in MODELS if m != model)})"
        )
    u_fit = uu[fitted]
    for a in (t_fit, u_fit, y_fit, y_model, residual):
        a.setflags(write=False)
    return Fit(
        model=model,
        params=p,
        stderr=err,
        plant=_plant(model, p),
        u0=u_start,
        y0=level,
        t=t_fit,
        u=u_fit,
        y=y_fit,
        y_model=y_model,
        residual=residual,
        fit_percent=fit_percent,
        skipped=skipped,
    )
