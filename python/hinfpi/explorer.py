"""The interactive explorer: one matplotlib window over the (kp, ki) plane.

* Left: J over the admissible region for the current σ, its boundary and
  exact iso-J curves.
* Click a point: its reference and load responses, its Bode magnitude and
  its metrics appear on the right.
* The slider sets σ.
* Keys: ``a`` adds the selected point to the catalogue, ``c`` clears it,
  ``s`` saves the report of the added points (``write_report``) into ``out``.

Everything goes through matplotlib's event system, so the explorer runs (and
is tested) headless on the Agg backend with synthetic events.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ._arrays import integer
from .catalogue import catalogue, specification
from .errors import ArgumentError
from .margins import loop_response, margins
from .optimize import MAX_GRID, iso_j
from .plant import Plant
from .plots import label_plane, mark_best
from .region import _check_plant, region
from .responses import step_response
from .roots import max_decay
from .sweep import sweep
from .timesweep import time_sweep

__all__ = ["Explorer", "explore"]

#: The iso-J levels drawn when they fall inside the map's range.
LEVELS = (1.1, 1.2, 1.3, 1.4, 1.6, 1.8, 2.0, 2.5, 3.0)


class Explorer:
    """See the module's docstring. Build it with :func:`explore`."""

    def __init__(
        self,
        plant: Plant,
        sigma: float,
        *,
        zeta: float | None = None,
        w1: float = math.inf,
        grid: int = 120,
        out: str | Path = "hinfpi-explore",
    ) -> None:
        import matplotlib.pyplot as plt
        from matplotlib.widgets import Slider

        grid = integer(grid, "grid", minimum=3, maximum=MAX_GRID)
        self.plant, self.zeta, self.w1, self.grid, self.out = plant, zeta, w1, grid, Path(out)
        self.added: list[tuple[float, float]] = []
        self.selected: tuple[float, float] | None = None
        self.saved: dict[str, Path] = {}
        reach = max_decay(plant).sigma
        if not reach > 0:
            raise ArgumentError("plant: no PI stabilises it, there is nothing to explore")
        self.window = region(plant, 0.0, zeta=zeta).window
        # The measured responses do not depend on sigma: one map, whose
        # contour at Ts = ln(50)/sigma follows the slider. Loops slower than
        # 10 times the longest Ts the slider offers are cut there.
        kp0, kp1, ki0, ki1 = self.window
        self.measured = time_sweep(
            plant,
            np.linspace(kp0, kp1, grid),
            np.linspace(ki0, ki1, grid),
            max_horizon=10.0 * math.log(50.0) / (0.05 * reach),
        )
        self.fig = plt.figure(figsize=(13, 7.5), layout="constrained")
        gs = self.fig.add_gridspec(3, 2, width_ratios=(1.35, 1.0))
        self.ax_plane = self.fig.add_subplot(gs[:, 0])
        self.ax_ref = self.fig.add_subplot(gs[0, 1])
        self.ax_load = self.fig.add_subplot(gs[1, 1])
        self.ax_bode = self.fig.add_subplot(gs[2, 1])
        self.ax_slider = self.fig.add_axes((0.06, 0.005, 0.4, 0.025))
        self.slider = Slider(
            self.ax_slider, "σ", 0.0, 0.98 * reach, valinit=min(sigma, 0.98 * reach)
        )
        self.slider.on_changed(self.set_sigma)
        self.fig.canvas.mpl_connect("button_press_event", self._on_click)
        self.fig.canvas.mpl_connect("key_press_event", self._on_key)
        self.set_sigma(self.slider.val)
        # The right panels' labels as they will be, so that the layout leaves room.
        for ax, label in (
            (self.ax_ref, "y (reference step)"),
            (self.ax_load, "y (load step)"),
            (self.ax_bode, "|L(jω)|"),
        ):
            ax.set_ylabel(label)
            ax.set_title("click a point of the plane", fontsize=9)
        self.ax_bode.set_xlabel("ω")
        # Lay out once, then freeze: re-solving the constrained layout on every
        # click costs more than everything else a click does.
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")

    @property
    def sigma(self) -> float:
        return float(self.slider.val)

    # The plane ------------------------------------------------------------

    def set_sigma(self, sigma: float) -> None:
        """Recompute the map, the region and the iso-J curves for σ."""
        kp0, kp1, ki0, ki1 = self.window
        kp, ki = np.linspace(kp0, kp1, self.grid), np.linspace(ki0, ki1, self.grid)
        self.sweep = sweep(self.plant, kp, ki, sigma=sigma, zeta=self.zeta, w1=self.w1)
        self.region = region(self.plant, sigma, zeta=self.zeta, kp=(kp0, kp1), ki=(ki0, ki1))
        self.shown = np.ma.masked_where(
            ~(self.sweep.admissible & np.isfinite(self.sweep.J)), self.sweep.J
        )
        self.iso = {}
        if self.shown.count():
            lo, hi = float(self.shown.min()), float(self.shown.max())
            for m in (x for x in LEVELS if lo < x < hi):
                self.iso[m] = iso_j(self.plant, m, kp, ki, sigma=sigma, zeta=self.zeta, w1=self.w1)
        self._draw_plane()

    def _draw_plane(self) -> None:
        ax = self.ax_plane
        ax.clear()
        sw = self.sweep
        self.mesh = ax.pcolormesh(sw.kp, sw.ki, self.shown, shading="nearest", cmap="viridis_r")
        for poly in self.region.polygons:
            ax.plot(poly[:, 0], poly[:, 1], color="black", lw=1.2)
        for m, curves in self.iso.items():
            for c in curves:
                ax.plot(c[:, 0], c[:, 1], color="white", lw=0.8)
            if curves:
                ax.annotate(f"{m:g}", curves[0][len(curves[0]) // 2], color="white", fontsize=8)
        sigma = self.sigma
        if sigma > 0:
            inside = self.measured.meets(math.log(50.0) / sigma).astype(float)
            if 0 < inside.sum() < inside.size:
                ax.contour(sw.kp, sw.ki, inside, levels=[0.5], colors="magenta", linewidths=1.5)
        if sw.best is not None:
            mark_best(ax, sw.best.kp, sw.best.ki)
        for p, i in self.added:
            ax.plot(p, i, "o", color="orange", mec="black")
        if self.selected is not None:
            ax.plot(*self.selected, "+", ms=16, mew=2, color="red")
        label_plane(ax, self.window)
        ax.set_title(
            f"J over Re s < -{sigma:.4g} (Ts ≈ {math.log(50) / sigma:.3g}); magenta: "
            f"measured Ts ≤ {math.log(50) / sigma:.3g}"
            if sigma > 0
            else "J over the stability region"
        )
        self.fig.canvas.draw_idle()

    # A point --------------------------------------------------------------

    def select(self, kp: float, ki: float) -> None:
        """Show the responses, the Bode magnitude and the metrics of (kp, ki)."""
        self.selected = (float(kp), float(ki))
        plant = self.plant
        self.reference = step_response(plant, kp, ki)
        self.load = step_response(plant, kp, ki, input="load")
        self.margins = margins(plant, kp, ki)
        for ax, r, what in (
            (self.ax_ref, self.reference, "reference"),
            (self.ax_load, self.load, "load"),
        ):
            ax.clear()
            ax.plot(r.t, r.y, color="tab:blue")
            ax.grid(alpha=0.3)
            ax.set_ylabel(f"y ({what} step)")
        self.ax_ref.axhspan(0.98, 1.02, color="tab:green", alpha=0.15)
        m = self.margins
        self.ax_ref.set_title(
            f"kp={kp:.4g} ki={ki:.4g}: Ts {self.reference.settling_time:.3g}, "
            f"overshoot {self.reference.overshoot:.2g} %, Ms {m.ms:.3g}, PM {m.phase_margin:.0f}°",
            fontsize=9,
        )
        self.ax_load.set_title(
            f"load: IAE {self.load.iae:.3g}, peak {self.load.peak:.3g}", fontsize=9
        )
        w = np.geomspace(1e-3, 10.0, 600) / max(plant.delay, 1e-3)
        self.ax_bode.clear()
        self.ax_bode.loglog(w, np.abs(loop_response(plant, kp, ki, w)), color="tab:blue")
        self.ax_bode.axhline(1.0, color="grey", lw=0.8)
        self.ax_bode.set_xlabel("ω")
        self.ax_bode.set_ylabel("|L(jω)|")
        self.ax_bode.set_title(
            f"GM {m.gain_margin:.3g}, delay margin {m.delay_margin:.3g}", fontsize=9
        )
        self._draw_plane()

    def add(self) -> None:
        """Add the selected point to the catalogue."""
        if self.selected is not None and self.selected not in self.added:
            self.added.append(self.selected)

    def save(self) -> dict[str, Path]:
        """Write the report of the added points (or of the boundary candidates
        if none was added) into ``out``."""
        from .report import write_report

        cat = catalogue(
            self.plant,
            sigma=self.sigma,
            zeta=self.zeta,
            w1=self.w1,
            placement=self.added or "boundary",
        )
        self.saved = write_report(cat, self.out)
        return self.saved

    # Events ---------------------------------------------------------------

    def _on_click(self, event: Any) -> None:
        if event.inaxes is self.ax_plane and event.button == 1 and event.xdata is not None:
            self.select(event.xdata, event.ydata)

    def _on_key(self, event: Any) -> None:
        actions = {"a": self.add, "s": self.save, "c": self.added.clear}
        if event.key in actions:
            actions[event.key]()
            self._draw_plane()


def explore(
    plant: Plant,
    *,
    settling_time: float | None = None,
    sigma: float | None = None,
    zeta: float | None = None,
    w1: float = math.inf,
    grid: int = 120,
    out: str | Path = "hinfpi-explore",
    show: bool = True,
) -> Explorer:
    """Open the explorer on a plant; σ starts from ``settling_time`` or ``sigma``.

    ``show=False`` builds it without entering the GUI loop (scripts, tests).
    """
    plant = _check_plant(plant)
    start = specification(plant, settling_time, sigma)[0]
    ex = Explorer(plant, start, zeta=zeta, w1=w1, grid=grid, out=out)
    if show:
        import matplotlib.pyplot as plt

        plt.show()
    return ex
