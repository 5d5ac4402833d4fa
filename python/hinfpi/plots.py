"""Figures. Each function takes ``ax=None`` and returns the figure; matplotlib
is imported only when one is drawn."""

from __future__ import annotations

from typing import Any

import numpy as np

from .catalogue import Catalogue
from .identify import Fit
from .region import region
from .sweep import Sweep

__all__ = [
    "plot_sweep",
    "plot_region",
    "plot_reference",
    "plot_disturbance",
    "plot_criterion",
    "plot_bode",
    "plot_tradeoff",
    "plot_fit",
]


def _axes(ax: Any) -> tuple[Any, Any]:
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
        return fig, ax
    return ax.figure, ax


def mark_best(ax: Any, kp: float, ki: float, label: str | None = None) -> None:
    """The red star of the least-J controller, on every plane plot."""
    ax.plot(kp, ki, marker="*", ms=15, color="red", mec="white", ls="none", zorder=6, label=label)


def label_plane(ax: Any, window: tuple[float, float, float, float]) -> None:
    """Limits and axis names of a (kp, ki) plane."""
    ax.set_xlim(window[0], window[1])
    ax.set_ylim(window[2], window[3])
    ax.set_xlabel(r"$k_p$")
    ax.set_ylabel(r"$k_i$")


def plot_sweep(sweep: Sweep, ax: Any = None, *, levels: int = 10) -> Any:
    """Heat map of J over the admissible region of a sweep.

    Outside the region nothing is coloured. The region's exact boundary (from
    the D-decomposition, not from the grid), contour lines of J and the best
    point are drawn on top.
    """
    fig, ax = _axes(ax)
    shown = np.ma.masked_where(~(sweep.admissible & np.isfinite(sweep.J)), sweep.J)
    if shown.count():
        lo, hi = float(shown.min()), float(shown.max())
        mesh = ax.pcolormesh(sweep.kp, sweep.ki, shown, shading="nearest", cmap="viridis_r")
        fig.colorbar(mesh, ax=ax, label=r"$J = \sup_{\omega \leq \omega_1} |S(j\omega)|$")
        if shown.count() > 3 and hi > lo:
            marks = np.unique(np.round(np.geomspace(lo, hi, levels + 2)[1:-1], 3))
            cs = ax.contour(sweep.kp, sweep.ki, shown, levels=marks, colors="white", linewidths=0.7)
            ax.clabel(cs, fontsize=7, fmt="%.3g")
    window = (sweep.kp[0], sweep.kp[-1], sweep.ki[0], sweep.ki[-1])
    reg = region(sweep.plant, sweep.sigma, zeta=sweep.zeta, kp=window[:2], ki=window[2:])
    for k, poly in enumerate(reg.polygons):
        ax.plot(
            poly[:, 0],
            poly[:, 1],
            color="black",
            lw=1.2,
            label="region boundary" if k == 0 else None,
        )
    if sweep.best is not None:
        b = sweep.best
        mark_best(ax, b.kp, b.ki, f"best: kp={b.kp:.4g}, ki={b.ki:.4g}, J={b.J:.4g}")
    label_plane(ax, window)
    band = "" if np.isinf(sweep.w1) else rf", $\omega_1$ = {sweep.w1:.3g}"
    ax.set_title(rf"J over the region Re s < -{sweep.sigma:.3g}{band}")
    ax.legend(loc="upper right", fontsize=8)
    return fig


_CURVE_STYLE = {
    "complex": {"color": "tab:blue", "ls": "-", "label": "complex-root boundary"},
    "real": {"color": "tab:orange", "ls": "--", "label": "real-root boundary"},
    "infinite": {"color": "tab:purple", "ls": ":", "label": "infinite-root boundary"},
}


def _colors(n: int) -> list[Any]:
    import matplotlib.pyplot as plt

    return [plt.get_cmap("viridis")(x) for x in np.linspace(0.0, 0.85, n)]


def _spec(cat: Catalogue) -> str:
    ts = "" if cat.settling_time is None else f"$T_s$ = {cat.settling_time:.4g}, "
    zeta = "" if cat.zeta is None else rf", $\zeta \geq$ {cat.zeta:.3g}"
    return rf"{ts}$\sigma$ = {cat.sigma:.4g}{zeta}"


def plot_region(cat: Catalogue, ax: Any = None) -> Any:
    """The (kp, ki) plane: the admissible region, its boundary curves and the
    candidates C1…Cn, the one of least J marked. For a family, every
    member's boundary faint and their intersection filled."""
    fig, ax = _axes(ax)
    reg = cat.region
    fam = cat.family
    what = "admissible region" if fam is None else f"robust region (all {len(fam)} plants)"
    for k, poly in enumerate(reg.polygons):
        ax.fill(
            poly[:, 0],
            poly[:, 1],
            color="tab:green",
            alpha=0.18 if fam is None else 0.35,
            lw=0,
            label=what if k == 0 else None,
        )
    labelled: set[str] = set()
    for curve in reg.curves:
        style = dict(_CURVE_STYLE[curve.kind])
        if fam is not None:
            # One legend entry per kind, for all members.
            kind = style.pop("label", None)
            style["label"] = f"{kind}, each plant" if kind and kind not in labelled else None
            labelled.add(kind)
            style.update(alpha=0.35)
        ax.plot(curve.kp, curve.ki, lw=1.3 if fam is None else 0.7, **style)
    best = cat.best
    for c, col in zip(cat.candidates, _colors(len(cat.candidates)), strict=True):
        ax.plot(c.kp, c.ki, "o", color=col, mec="black", ms=7, zorder=5)
        ax.annotate(c.name, (c.kp, c.ki), textcoords="offset points", xytext=(6, 6), fontsize=9)
    mark_best(ax, best.kp, best.ki, f"least J of C1…C{len(cat.candidates)}: {best.name}")
    if cat.optimum is not None:
        o = cat.optimum
        ax.plot(
            o.kp,
            o.ki,
            marker="D",
            ms=9,
            color="black",
            mfc="gold",
            ls="none",
            zorder=7,
            label=(
                f"least J that meets the measured spec (kp={o.kp:.4g}, ki={o.ki:.4g}, J={o.J:.4g})"
                if cat.measured
                else f"optimum over the region (kp={o.kp:.4g}, ki={o.ki:.4g}, J={o.J:.4g})"
            ),
        )
    _measured_contour(cat, ax)
    for c in cat.candidates:
        if not c.meets:
            ax.plot(c.kp, c.ki, "x", color="tab:red", ms=11, mew=2, zorder=6)
    if any(not c.meets for c in cat.candidates):
        ax.plot([], [], "x", color="tab:red", ms=9, mew=2, label="misses the measured spec")
    label_plane(ax, reg.window)
    ax.axhline(0, color="grey", lw=0.6)
    every = "every root" if fam is None else "every root of every plant"
    ax.set_title(f"Parameter plane: {every} in Re s < -σ ({_spec(cat)})")
    ax.legend(loc="best", fontsize=8)
    return fig


def _measured_contour(cat: Catalogue, ax: Any) -> None:
    """The set whose simulated responses meet the measured specification
    (from the catalogue's time sweep), outlined and hatched."""
    tr = cat.tradeoff
    if tr is None or tr.plane is None or (tr.settling_time is None and tr.overshoot is None):
        return
    m = tr.plane
    inside = tr.plane_feasible().astype(float)
    if not inside.any():
        return
    ax.contourf(m.kp, m.ki, inside, levels=[0.5, 1.5], colors="none", hatches=["///"])
    ax.contour(m.kp, m.ki, inside, levels=[0.5], colors="tab:purple", linewidths=1.6)
    ax.plot([], [], color="tab:purple", lw=1.6, label=f"measured: {cat.spec_words()}")


def plot_tradeoff(cat: Catalogue, ax: Any = None) -> Any:
    """Robustness against load rejection: J and load IAE of the controllers
    that meet the specification (grey), their Pareto front, and the
    candidates."""
    fig, ax = _axes(ax)
    tr = cat.tradeoff
    if tr is not None:
        ok = tr.feasible & np.isfinite(tr.J) & np.isfinite(tr.measured.load_iae)
        ax.plot(
            tr.J[ok],
            tr.measured.load_iae[ok],
            ".",
            color="0.75",
            ms=3,
            label="controllers that meet the specification",
        )
        if len(tr.front):
            ax.plot(tr.front[:, 2], tr.front[:, 3], "-", color="black", lw=1.5, label="front")
    for c, col in zip(cat.candidates, _colors(len(cat.candidates)), strict=True):
        ax.plot(
            c.J,
            c.load.iae,
            "o" if c.meets else "x",
            color=col,
            mec="black",
            ms=8,
            mew=1 if c.meets else 2,
            zorder=5,
        )
        ax.annotate(c.name, (c.J, c.load.iae), textcoords="offset points", xytext=(6, 4))
    if cat.optimum is not None:
        o = cat.optimum
        ax.plot(o.J, o.load.iae, "D", color="black", mfc="gold", ms=9, zorder=6, label="opt")
    ax.set_xlabel("J (robustness: lower is better)")
    ax.set_ylabel("load IAE (unit load step: lower is better)")
    ax.set_title(f"Robustness against load rejection ({_spec(cat)})")
    ax.legend(fontsize=8)
    return fig


def _band(ax: Any, c: Any, load: bool, color: Any) -> None:
    """A family candidate's responses: the band of every member's output."""
    rs = c.member_loads if load else c.members
    if rs:
        y = np.array([r.y for r in rs])
        ax.fill_between(rs[0].t, y.min(axis=0), y.max(axis=0), color=color, alpha=0.15, lw=0)


def _response_label(c: Any, load: bool) -> str:
    """The measured figures; for a family the worst member's, the nominal's beside."""
    r = c.load if load else c.reference
    if load:
        if c.members:
            iae, peak = c.worst_of(True, "iae"), c.worst_of(True, "peak")
            return f"{c.name}: IAE ≤ {iae:.3g}, peak ≤ {peak:.3g}"
        return f"{c.name}: IAE {r.iae:.3g}, peak {r.peak:.3g}"
    if c.members:
        return (
            f"{c.name}: $T_s$ ≤ {c.settling_time:.3g} (nominal {r.settling_time:.3g}), "
            f"overshoot ≤ {c.overshoot:.2g} %"
        )
    return f"{c.name}: $T_s$ {r.settling_time:.3g}, overshoot {r.overshoot:.2g} %"


def _responses(cat: Catalogue, ax: Any, load: bool) -> Any:
    fig, ax = _axes(ax)
    best = cat.best
    for c, col in zip(cat.candidates, _colors(len(cat.candidates)), strict=True):
        r = c.load if load else c.reference
        _band(ax, c, load, col)
        bold = c is best or cat.family is not None  # a family's nominal is drawn bold
        ax.plot(r.t, r.y, color=col, lw=2.4 if bold else 1.3, label=_response_label(c, load))
    if cat.optimum is not None:
        o = cat.optimum
        r = o.load if load else o.reference
        _band(ax, o, load, "black")
        ax.plot(r.t, r.y, color="black", ls="--", lw=1.5, label=_response_label(o, load))
    if cat.family is not None:
        ax.fill_between([], [], color="grey", alpha=0.3, label="band: every plant of the family")
    band = cat.candidates[0].reference.band
    if load:
        ax.axhline(0, color="grey", lw=0.6)
        ax.set_ylabel("y (unit load step at the plant input)")
        ax.set_title(f"Load-disturbance responses{_nominal(cat)} ({_spec(cat)})")
    else:
        ax.axhspan(1 - band, 1 + band, color="tab:green", alpha=0.15, label=f"±{band:.0%} band")
        if cat.settling_time is not None:
            ax.axvline(
                cat.settling_time,
                color="tab:red",
                ls="--",
                lw=1.2,
                label=f"target $T_s$ = {cat.settling_time:.4g}",
            )
        ax.set_ylabel("y (unit reference step)")
        ax.set_title(f"Reference responses{_nominal(cat)} ({_spec(cat)})")
    ax.set_xlabel("t")
    ax.set_xlim(0, cat.candidates[0].reference.t[-1])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def _nominal(cat: Catalogue) -> str:
    return "" if cat.family is None else ", nominal plant bold"


def plot_reference(cat: Catalogue, ax: Any = None) -> Any:
    """Reference step responses of the candidates, with the settling band and
    the target settling time; the legend gives the measured settling times."""
    return _responses(cat, ax, load=False)


def plot_disturbance(cat: Catalogue, ax: Any = None) -> Any:
    """Responses to a unit load step at the plant input."""
    return _responses(cat, ax, load=True)


def plot_criterion(cat: Catalogue, ax: Any = None) -> Any:
    """J of each candidate (and Ms when J is band-limited), least J marked;
    for a family the worst case, with the nominal plant's J beside it."""
    fig, ax = _axes(ax)
    every = cat.everything
    names = [c.name for c in every]
    j = np.array([c.J for c in every])
    cols = ["gold" if c is cat.optimum else "red" if c is cat.best else "tab:blue" for c in every]
    x = np.arange(len(names))
    fam = cat.family
    width = 0.6 if fam is None else 0.38
    shift = 0.0 if fam is None else -width / 2
    bars = ax.bar(
        x + shift, j, color=cols, width=width, label=None if fam is None else "worst case"
    )
    ax.bar_label(bars, fmt="%.4g", fontsize=8)
    if fam is not None:
        nominal = ax.bar(
            x - shift,
            [c.nominal_J for c in every],
            color=cols,
            alpha=0.4,
            width=width,
            label="nominal plant",
        )
        ax.bar_label(nominal, fmt="%.4g", fontsize=7)
        ax.legend(fontsize=8)
    if not np.isinf(cat.w1):
        ms = [c.margins.ms for c in every]
        ax.plot(x, ms, "k_", ms=20, mew=2, label="Ms (unbounded band)")
        ax.legend(fontsize=8)
    ax.set_xticks(x, names)
    ax.set_ylim(0, 1.15 * float(np.max(j[np.isfinite(j)], initial=1.0)))
    band = r"\infty" if np.isinf(cat.w1) else f"{cat.w1:.3g}"
    ax.set_ylabel(rf"$J = \sup_{{0<\omega\leq{band}}} |S(j\omega)|$")
    worst = "" if fam is None else f" over {len(fam)} plants"
    ax.set_title(f"Criterion per candidate{worst}; least: {cat.best.name} (J = {cat.best.J:.4g})")
    return fig


def plot_bode(cat: Catalogue, candidate: str | None = None, ax: Any = None) -> Any:
    """Bode diagram of the open loop L = C G of one candidate (default: the
    least J), exact delay, with the gain and phase margins marked.

    ``ax`` is a pair (magnitude axes, phase axes), or None for a new figure.
    """
    import matplotlib.pyplot as plt

    from .criterion import frequency_grid
    from .margins import loop_response

    c = cat.best if candidate is None else next(x for x in cat.everything if x.name == candidate)
    if ax is None:
        fig, (am, ap) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6), layout="constrained")
    else:
        am, ap = ax
        fig = am.figure
    m = c.margins
    # A family's margins are its worst member's: that loop is drawn, the others faint.
    fam = cat.family
    plant = cat.plant if fam is None else fam[m.index]
    w = frequency_grid(plant, c.kp, c.ki)
    # Up to a decade past the crossovers: beyond, a delay's phase only spins.
    top = np.nanmax([m.gain_crossover, m.phase_crossover, c.w_J, w[0] * 10])
    w = np.geomspace(w[0], min(w[-1], 10.0 * top), 2000)

    def phase_of(loop: Any) -> Any:
        phase = np.degrees(np.unwrap(np.angle(loop)))
        # Show the phase near the usual branch: -90° at low frequency for a PI.
        return phase - 360.0 * np.round((phase[0] + 90.0) / 360.0)

    for other in () if fam is None else fam:
        loop = loop_response(other, c.kp, c.ki, w)
        am.loglog(w, np.abs(loop), color="0.6", lw=0.6, alpha=0.6)
        ap.semilogx(w, phase_of(loop), color="0.6", lw=0.6, alpha=0.6)
    loop = loop_response(plant, c.kp, c.ki, w)
    label = None if fam is None else f"worst plant: {m.member}"
    am.loglog(w, np.abs(loop), color="tab:blue", label=label)
    am.axhline(1.0, color="grey", lw=0.8)
    ap.semilogx(w, phase_of(loop), color="tab:blue")
    ap.axhline(-180.0, color="grey", lw=0.8)
    if np.isfinite(m.gain_crossover):
        am.axvline(m.gain_crossover, color="tab:green", ls="--", lw=1)
        ap.axvline(
            m.gain_crossover,
            color="tab:green",
            ls="--",
            lw=1,
            label=f"PM = {m.phase_margin:.1f}° at ω = {m.gain_crossover:.3g}",
        )
    if np.isfinite(m.phase_crossover):
        gain = 1.0 / m.gain_margin
        am.vlines(
            m.phase_crossover,
            gain,
            1.0,
            color="tab:red",
            lw=2,
            label=f"GM = {m.gain_margin:.3g} at ω = {m.phase_crossover:.3g}",
        )
        ap.axvline(m.phase_crossover, color="tab:red", ls="--", lw=1)
    am.set_ylabel("|L(jω)|")
    ap.set_ylabel("arg L(jω) [deg]")
    ap.set_xlabel("ω [rad/time]")
    am.set_title(
        f"Open loop of {c.name}: kp = {c.kp:.4g}, ki = {c.ki:.4g}, "
        f"delay margin {m.delay_margin:.3g}"
    )
    for a in (am, ap):
        a.grid(alpha=0.3, which="both")
    am.legend(fontsize=8, loc="lower left")
    ap.legend(fontsize=8, loc="lower left")
    return fig


def plot_fit(fit: Fit, ax: Any = None) -> Any:
    """A model identified from step-test data against the data: the measured
    output and the model's response to the same input above, the residual
    below.

    ``ax`` is a pair (response axes, residual axes), or None for a new figure.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, (ay, ar) = plt.subplots(
            2,
            1,
            sharex=True,
            figsize=(7.5, 6),
            layout="constrained",
            gridspec_kw={"height_ratios": (3, 1)},
        )
    else:
        ay, ar = ax
        fig = ay.figure
    ay.plot(fit.t, fit.y, ".", ms=3, color="grey", label="data")
    ay.plot(fit.t, fit.y_model, color="tab:blue", lw=1.5, label=f"{fit.model} model")
    ay.set_ylabel("output y")
    ay.set_title(
        f"{fit.model}: {', '.join(fit.describe())}; fit {fit.fit_percent:.1f} %", fontsize=9
    )
    ay.legend(fontsize=8, loc="best")
    ar.plot(fit.t, fit.residual, ".", ms=3, color="tab:red")
    ar.axhline(0.0, color="grey", lw=0.8)
    ar.set_ylabel("residual")
    ar.set_xlabel("time")
    for a in (ay, ar):
        a.grid(alpha=0.3)
    return fig
