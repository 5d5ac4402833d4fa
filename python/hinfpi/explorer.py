"""The interactive explorer: one matplotlib window over the (kp, ki) plane.

* Left: J over the admissible region for the current σ (with its colour
  bar), the region's boundary, exact iso-J curves and the measured region
  {settling time ≤ Ts} (simulated at the map's resolution along its edge:
  :class:`SettlingMap`). The view frames the admissible region, padded, and
  follows it when σ changes.
* Click a point: a table of its settings (kp, ki, Kc, Ti), J, margins and
  measured responses, its reference and load responses and its Bode
  magnitude appear on the right.
* Two linked sliders: the settling time Ts, and σ = ln(50)/Ts.
* Keys: ``a`` adds the selected point to the catalogue, ``c`` clears it,
  ``s`` saves the report of the added points (``write_report``) into ``out``,
  ``f`` fits the view to the region again, ``z`` zooms out to the stability
  region (σ = 0) until the next ``f``.

Everything goes through matplotlib's event system, so the explorer runs (and
is tested) headless on the Agg backend with synthetic events.

Drawing is layered so that the mouse is followed: a full draw renders the
static figure (the right-hand panels' frames, ticks and labels), then the
plane layer (the map, its colour bar and the sliders) and then the point layer
(the marker, the responses, the titles and the table), keeping a copy of the
pixels under each layer. A click redraws only the point layer over its copy,
a σ change the plane layer and the marker, in the figure's left part only
while the right-hand panels stay clear of it (blitting); a full draw happens
only when a response leaves its panel's limits.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import integer
from .catalogue import catalogue
from .checks import check_plant
from .controller import PI, TimeUnit, time_unit_scale
from .criterion import sensitivity_peak
from .errors import ArgumentError
from .margins import loop_response, margins
from .optimize import MAX_GRID, iso_curves
from .plant import Plant
from .plots import label_plane, mark_best
from .region import contains_quietly, region
from .responses import step_response
from .roots import abscissa, max_decay
from .specification import specification
from .sweep import sweep
from .timesweep import measure_pairs, to_setpoint

__all__ = ["Explorer", "SettlingMap", "explore"]

#: The iso-J levels drawn when they fall inside the map's range.
LEVELS = (1.1, 1.2, 1.3, 1.4, 1.6, 1.8, 2.0, 2.5, 3.0)
#: The view pads the region's bounding box by this fraction of its size per side.
PAD = 0.12
#: ln(1/band) for the 2 % band: Ts = SETTLE / σ.
SETTLE = math.log(50.0)
#: The measured map first simulates a lattice of every n // LATTICE-th point of
#: an axis of n (see SettlingMap): about 30 lines across the view, which at
#: the default grid of 120 costs a sixteenth of it, and the contour's
#: refinement about as much again.
LATTICE = 30
#: Lattice cells whose corners settle within this share of Ts are simulated
#: too (see SettlingMap): a set {settling time <= Ts} smaller than a cell, as
#: it is when Ts nears the fastest any PI reaches, has no step between
#: lattice points to show it.
NEAR = 0.15
#: A σ change keeps the view while the region fits in it and fills at least
#: this share of it on each axis, so that the maps made for it are reused.
KEEP = 0.5


class SettlingMap:
    """The measured settling time over a frame's grid, simulated where the
    contour {settling time <= Ts} needs it.

    A lattice is simulated at once: every ``n // LATTICE``-th point of an
    axis of n points (every point below 2 :data:`LATTICE`), and the last. A
    point not simulated takes the value (meets Ts or not) of the lattice
    point at the lower left of its lattice cell. :meth:`meets` simulates the
    closed lattice cells that hold a step of that field (between neighbours
    on the grid) until every step lies between simulated points: the contour
    then has the grid's full resolution wherever the lattice sees the
    boundary. A feature that slips between lattice points, narrower than a
    lattice cell (about a thirtieth of the view), is looked for in the cells
    whose corners settle within :data:`NEAR` of Ts, and can be missed
    elsewhere. Points simulated for one Ts serve every other. Where the
    core cannot simulate the grid within its steps (a lag far faster than
    the delay), ``unavailable`` says why and nothing meets.

    Attributes
    ----------
    kp, ki : ndarray
        The grid's axes.
    simulated : ndarray of bool
        Shape ``(len(ki), len(kp))``: the points simulated so far.
    unavailable : str or None
        Why the map could not be simulated, if so.
    """

    def __init__(
        self, plant: Plant, kp: NDArray[np.float64], ki: NDArray[np.float64], max_horizon: float
    ) -> None:
        self.plant, self.kp, self.ki, self.max_horizon = plant, kp, ki, max_horizon
        shape = (len(ki), len(kp))
        self.simulated = np.zeros(shape, dtype=bool)
        self._settling = np.full(shape, np.inf)
        self._ok = np.zeros(shape, dtype=bool)
        lines = [np.unique(np.r_[np.arange(0, n, max(1, n // LATTICE)), n - 1]) for n in shape]
        # Each grid line's lattice cell and the lattice line at its bottom;
        # and the cell below, which a lattice line closes (else its own).
        self._cell = [
            np.searchsorted(c, np.arange(n), "right") - 1 for c, n in zip(lines, shape, strict=True)
        ]
        self._lower = [c[k] for c, k in zip(lines, self._cell, strict=True)]
        self._below = [
            np.where((c[k] == np.arange(len(k))) & (k > 0), k - 1, k)
            for c, k in zip(lines, self._cell, strict=True)
        ]
        self.unavailable: str | None = None
        self._simulate(*(a.ravel() for a in np.meshgrid(*lines, indexing="ij")))

    def _simulate(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> None:
        """Simulate the grid points ``(rows[n], cols[n])``."""
        try:
            out = measure_pairs(
                self.plant, self.kp[cols], self.ki[rows], max_horizon=self.max_horizon
            )
        except ArgumentError as exc:  # more steps than the core allows
            self.unavailable = str(exc)
            return
        ok = out["stable"] & to_setpoint(self.plant, self.ki[rows])
        self._settling[rows, cols] = out["settling_time"]
        self._ok[rows, cols] = ok
        self.simulated[rows, cols] = True

    def meets(self, settling_time: float) -> NDArray[np.bool_]:
        """Where the loop is stable, settles to the setpoint and its measured
        settling time is at most `settling_time`, over the grid."""
        if self.unavailable is not None:
            return np.zeros_like(self.simulated)
        while True:
            met = self._ok & (self._settling <= settling_time)
            field = np.where(self.simulated, met, met[np.ix_(*self._lower)])
            across = field[:, 1:] != field[:, :-1]
            along = field[1:] != field[:-1]
            todo = np.zeros_like(field)
            todo[:, 1:] |= across
            todo[:, :-1] |= across
            todo[1:] |= along
            todo[:-1] |= along
            # Where a lattice corner nearly settles in time, a cell may hold
            # a few points that do.
            near = self._ok & ~met & (self._settling <= (1.0 + NEAR) * settling_time)
            todo |= np.where(self.simulated, near, near[np.ix_(*self._lower)])
            todo &= ~self.simulated
            if not todo.any():
                return field
            # Every point of the closed lattice cells (with the lines at their
            # top and right) that hold those points: a step in a cell says the
            # boundary crosses it, and the rest of it is as unknown.
            r, c = np.nonzero(todo)
            cells = np.zeros((self._cell[0][-1] + 1, self._cell[1][-1] + 1), dtype=bool)
            pairs = [
                (a, b)
                for a in (self._cell[0], self._below[0])
                for b in (self._cell[1], self._below[1])
            ]
            for a, b in pairs:
                cells[a[r], b[c]] = True
            closed = np.zeros_like(todo)
            for a, b in pairs:
                closed |= cells[np.ix_(a, b)]
            self._simulate(*np.nonzero(closed & ~self.simulated))
            if self.unavailable is not None:
                return np.zeros_like(self.simulated)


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
        time_unit: TimeUnit = "s",
    ) -> None:
        import matplotlib.pyplot as plt
        from matplotlib.widgets import Slider

        grid = integer(grid, "grid", minimum=3, maximum=MAX_GRID)
        time_unit_scale(time_unit)  # a bad unit fails here, not at the first click
        self.plant, self.zeta, self.w1, self.grid, self.out = plant, zeta, w1, grid, Path(out)
        self.time_unit = time_unit
        self.added: list[tuple[float, float]] = []
        self.selected: tuple[float, float] | None = None
        self.info: dict[str, float] = {}
        self.saved: dict[str, Path] = {}
        self.zoomed = False
        self._mark: Any = None
        self.frame: tuple[float, float, float, float] | None = None
        reach = max_decay(plant).sigma
        if not reach > 0:
            raise ArgumentError("plant: no PI stabilises it, there is nothing to explore")
        self.stability_window = region(plant, 0.0, zeta=zeta).window
        # Loops slower than 10 times the longest Ts the sliders offer are cut there.
        self.max_horizon = 10.0 * SETTLE / (0.05 * reach)
        # Per frame, maps that do not depend on σ: the measured responses, and
        # the iso-J curves over the stability region (clipped to each σ's).
        self._measured: dict[tuple[float, float, float, float], SettlingMap] = {}
        self._iso_all: dict[tuple[tuple[float, float, float, float], float], list[Any]] = {}
        # The pixels under the plane layer (all, and the figure's left part up
        # to the right-hand panels' axes) and under the point layer (regions
        # restored in turn), and the canvas size they were taken at (see
        # _on_draw).
        self._under_plane: Any = None
        self._under_plane_left: Any = None
        self._left: Any = None
        self._under_point: list[Any] = []
        self._size: tuple[int, int] | None = None
        self.fig = plt.figure(figsize=(13, 8), layout="constrained")
        # The bottom strip is the sliders': the layout keeps the axes above it.
        self.fig.get_layout_engine().set(rect=(0.0, 0.06, 1.0, 0.94))
        gs = self.fig.add_gridspec(4, 2, width_ratios=(1.35, 1.0), height_ratios=(0.8, 1, 1, 1))
        self.ax_plane = self.fig.add_subplot(gs[:, 0])
        self.ax_table = self.fig.add_subplot(gs[0, 1])
        self.ax_ref = self.fig.add_subplot(gs[1, 1])
        self.ax_load = self.fig.add_subplot(gs[2, 1])
        self.ax_bode = self.fig.add_subplot(gs[3, 1])
        self.ax_table.set_axis_off()
        self.ax_slider = self.fig.add_axes((0.06, 0.03, 0.36, 0.02))
        self.ax_ts = self.fig.add_axes((0.06, 0.005, 0.36, 0.02))
        top = 0.98 * reach
        if sigma > top:
            warnings.warn(
                f"sigma: {sigma:.4g} (Ts = {SETTLE / sigma:.4g}) is beyond what the explorer "
                f"shows, 98 % of the fastest decay any PI reaches ({reach:.4g}); it opens at "
                f"sigma = {top:.4g} (Ts = {SETTLE / top:.4g})",
                stacklevel=3,
            )
        # Plain value texts: the sliders' default format is mathtext, parsed
        # afresh for every new value (7 ms each).
        self.slider = Slider(self.ax_slider, "σ", 0.0, top, valinit=min(sigma, top), valfmt="%.4g")
        ts_min = SETTLE / top
        ts_max = max(20.0 * ts_min, 1.5 * SETTLE / sigma if sigma > 0 else 0.0)
        self.ts_slider = Slider(
            self.ax_ts,
            "Ts",
            ts_min,
            ts_max,
            valinit=SETTLE / self.slider.val if self.slider.val > 0 else ts_max,
            valfmt="%.4g",
        )
        for s in (self.slider, self.ts_slider):
            s.drawon = False  # the explorer redraws what a change touches, by blitting
        self.slider.on_changed(self.set_sigma)
        self.ts_slider.on_changed(self.set_settling_time)
        self.fig.canvas.mpl_connect("button_press_event", self._on_click)
        self.fig.canvas.mpl_connect("key_press_event", self._on_key)
        self.cbar = None
        self._build_point_panels()
        self.set_sigma(self.slider.val)
        self.cbar = self.fig.colorbar(self.mesh, ax=self.ax_plane, label="J", shrink=0.8)
        # Lay out once, then freeze: re-solving the constrained layout on every
        # click costs more than everything else a click does.
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")
        # From now on the full draw leaves out both layers and _on_draw adds them.
        for a in self._plane_layer():
            a.set_animated(True)
        self.fig.canvas.mpl_connect("draw_event", self._on_draw)
        self.fig.canvas.draw_idle()

    def _build_point_panels(self) -> None:
        """The right-hand panels' artists, made once; a click sets their data.
        The green 2 % band and the unity line are static, the rest animated."""
        self.lines = {}
        for ax, label, key in (
            (self.ax_ref, "y (reference step)", "reference"),
            (self.ax_load, "y (load step)", "load"),
            (self.ax_bode, "|L(jω)|", "bode"),
        ):
            (self.lines[key],) = ax.plot([], [], color="tab:blue", animated=True)
            ax.grid(alpha=0.3)
            ax.set_ylabel(label)
            ax.set_title("click a point of the plane", fontsize=9)
            ax.title.set_animated(True)
        self.ax_ref.axhspan(0.98, 1.02, color="tab:green", alpha=0.15)
        self.ax_bode.set_xscale("log")
        self.ax_bode.set_yscale("log")
        self.ax_bode.axhline(1.0, color="grey", lw=0.8)
        self.ax_bode.set_xlabel("ω")
        self.bode_w = np.geomspace(1e-3, 10.0, 600) / max(self.plant.delay, 1e-3)
        self.ax_bode.set_xlim(self.bode_w[0], self.bode_w[-1])
        self.table = self._make_table()

    def _make_table(self) -> Any:
        """The table of the clicked controller: names in bold, values blank
        until a click. The table is static and a click redraws only its value
        cells, so the columns have fixed widths, room for ``-0.0001234``."""
        names = [
            "kp",
            "ki",
            "Kc",
            f"Ti [{self.time_unit}]",
            "J",
            "Ms",
            "GM",
            "PM [°]",
            "DM",
            "Ts meas",
            "overshoot %",
            "load IAE",
        ]
        items = [(k, "") for k in names]
        rows = [sum(items[i : i + 3], ()) for i in range(0, len(items), 3)]
        table = self.ax_table.table(
            cellText=rows, loc="center", cellLoc="center", colWidths=(0.19, 0.143) * 3
        )
        table.auto_set_font_size(False)
        table.set_fontsize(8.5)
        table.scale(1.0, 1.25)
        self.value_cells = []
        for (_, col), cell in sorted(table.get_celld().items()):
            if col % 2 == 0:
                cell.set_text_props(weight="bold")
                cell.set_facecolor("#eeeeee")
            else:
                self.value_cells.append(cell)
        return table

    @property
    def sigma(self) -> float:
        return float(self.slider.val)

    @property
    def settling_time(self) -> float:
        """The Ts that σ stands for, ln(50)/σ (inf at σ = 0)."""
        return SETTLE / self.sigma if self.sigma > 0 else math.inf

    @property
    def window(self) -> tuple[float, float, float, float]:
        """The view: kp0, kp1, ki0, ki1."""
        assert self.frame is not None
        return self.frame

    # Drawing --------------------------------------------------------------

    def _plane_layer(self) -> list[Any]:
        """What a σ change redraws: the plane, its colour bar, the sliders."""
        cbar = [] if self.cbar is None else [self.cbar.ax]
        return [self.ax_plane, *cbar, self.ax_slider, self.ax_ts]

    def _point_layer(self) -> list[Any]:
        """What a click redraws."""
        mark = [] if self._mark is None else [self._mark]
        axes = (self.ax_ref, self.ax_load, self.ax_bode)
        # The value cells are opaque: drawn again, they cover the old values.
        return [*mark, *self.lines.values(), *(ax.title for ax in axes), *self.value_cells]

    def _on_draw(self, event: Any) -> None:
        """After a full draw (which skips animated artists): add the layers,
        keeping the pixels under each when the renderer can give them (Agg,
        and the Agg-based interactive backends; a vector savefig cannot)."""
        from matplotlib.transforms import Bbox

        r = event.renderer
        keep = hasattr(r, "copy_from_bbox")
        if keep:
            self._under_plane = r.copy_from_bbox(self.fig.bbox)
            right = (self.ax_table, self.ax_ref, self.ax_load, self.ax_bode)
            split = math.floor(min(ax.bbox.x0 for ax in right))
            self._left = Bbox.from_extents(0, 0, split, self.fig.bbox.height)
            self._under_plane_left = r.copy_from_bbox(self._left)
            self._size = (int(r.width), int(r.height))
        for a in self._plane_layer():
            a.draw(r)
        if keep:
            self._under_point = [r.copy_from_bbox(self.fig.bbox)]
        for a in self._point_layer():
            a.draw(r)

    def _blit(self, plane: bool) -> None:
        """Redraw the point layer (and the plane layer first if `plane`) over
        the pixels kept at the last full draw, and show them. A full draw
        instead when there are none yet or the canvas changed size."""
        canvas = self.fig.canvas
        r = canvas.get_renderer() if hasattr(canvas, "get_renderer") else None
        if r is None or self._size is None or self._size != (int(r.width), int(r.height)):
            canvas.draw_idle()
            return
        if plane and self._blit_left(r):
            return
        if plane:
            r.restore_region(self._under_plane)
            for a in self._plane_layer():
                a.draw(r)
            self._under_point = [r.copy_from_bbox(self.fig.bbox)]
        else:
            for under in self._under_point:
                r.restore_region(under)
        for a in self._point_layer():
            a.draw(r)
        canvas.blit(self.fig.bbox)

    def _blit_left(self, r: Any) -> bool:
        """The plane layer's blit in the figure's left part only, up to the
        right-hand panels' axes, with the point layer's one artist there (the
        marker): drawing those panels' titles and table costs as much as the
        plane. Returns False when a layer's text crosses into the other's
        part; the full blit then restores and redraws everything."""
        x = self._left.x1
        # The right-hand point artists keep to their axes, but for the titles.
        titles = [ax.title for ax in (self.ax_ref, self.ax_load, self.ax_bode)]
        if any(t.get_text() and t.get_window_extent(r).x0 < x for t in titles):
            return False
        r.restore_region(self._under_plane_left)
        for a in self._plane_layer():
            a.draw(r)
        # The layer's rightmost artists are the colour bar's labels; its title
        # and the sliders' values can stand out of their axes too. The rest
        # stays inside its axes, left of the colour bar.
        texts = [self.ax_plane.title, self.slider.valtext, self.ts_slider.valtext]
        if self.cbar is not None:
            texts += [self.cbar.ax.yaxis.label, *self.cbar.ax.get_yticklabels()]
        reach = [a.bbox.x1 for a in self._plane_layer()]
        reach += [t.get_window_extent(r).x1 for t in texts if t.get_visible() and t.get_text()]
        if max(reach) >= x - 1:
            return False
        self._under_point = [self._under_point[0], r.copy_from_bbox(self._left)]
        if self._mark is not None:
            self._mark.draw(r)
        self.fig.canvas.blit(self._left)
        return True

    # The plane ------------------------------------------------------------

    def set_settling_time(self, ts: float) -> None:
        """Set σ = ln(50)/Ts (the σ slider follows) and redraw."""
        self._move(self.slider, SETTLE / ts)
        self.set_sigma(self.sigma)

    def set_sigma(self, sigma: float) -> None:
        """Recompute the region for σ, frame it, and redraw the plane."""
        self._move(self.ts_slider, SETTLE / sigma if sigma > 0 else self.ts_slider.valmax)
        self.region = region(self.plant, sigma, zeta=self.zeta)
        self._reframe(keep=True)

    @staticmethod
    def _move(slider: Any, value: float) -> None:
        """Set a slider without firing its callbacks (the sliders drive each other)."""
        value = min(max(value, slider.valmin), slider.valmax)
        slider.eventson = False
        try:
            slider.set_val(value)
        finally:
            slider.eventson = True

    def fit(self) -> None:
        """Frame the admissible region again (key ``f``)."""
        self.zoomed = False
        self._reframe()

    def zoom_out(self) -> None:
        """Show the whole stability region (key ``z``) until the next :meth:`fit`."""
        self.zoomed = True
        self._reframe()

    def _reframe(self, keep: bool = False) -> None:
        """Frame the region, padded; with `keep`, the view stays while the
        region fits in it and fills :data:`KEEP` of it (a drag of a slider
        then reuses the maps of one frame)."""
        box = self.region.bounds
        if self.zoomed or box is None:
            self.frame = self.stability_window
        else:
            kp0, kp1, ki0, ki1 = box
            if not (keep and self.frame is not None and self._holds(self.frame, box)):
                dp, di = PAD * (kp1 - kp0), PAD * (ki1 - ki0)
                self.frame = (kp0 - dp, kp1 + dp, ki0 - di, ki1 + di)
        self._compute()

    @staticmethod
    def _holds(
        frame: tuple[float, float, float, float], box: tuple[float, float, float, float]
    ) -> bool:
        """Whether the view `frame` holds the region's `box` and shows it large enough."""
        x0, x1, y0, y1 = frame
        kp0, kp1, ki0, ki1 = box
        inside = x0 < kp0 and kp1 < x1 and y0 < ki0 and ki1 < y1
        return inside and kp1 - kp0 >= KEEP * (x1 - x0) and ki1 - ki0 >= KEEP * (y1 - y0)

    def _measured_map(self, kp: NDArray[np.float64], ki: NDArray[np.float64]) -> SettlingMap:
        """The measured responses over the frame's grid (a :class:`SettlingMap`).
        They do not depend on σ: one map per frame, its simulations kept for
        every Ts."""
        assert self.frame is not None
        if self.frame not in self._measured:
            ms = SettlingMap(self.plant, kp, ki, self.max_horizon)
            if ms.unavailable is not None:
                warnings.warn(f"no measured settling map: {ms.unavailable}", stacklevel=2)
            self._measured[self.frame] = ms
        return self._measured[self.frame]

    def _iso_level(self, m: float) -> list[NDArray[np.float64]]:
        """The iso-J curves at `m` inside the current D-region. J does not
        depend on σ: the curves are traced once per frame over the stability
        region, then kept where they lie in the region of this σ."""
        assert self.frame is not None
        key = (self.frame, m)
        if key not in self._iso_all:
            # The map's J is that of every stable loop, whatever the D-region:
            # it is the stability region's map with the stable points as its
            # mask (iso_curves applies the ζ sector, if any, to its points).
            sw = self.sweep
            stable = replace(sw, sigma=0.0, admissible=np.isfinite(sw.J), best=None)
            self._iso_all[key] = iso_curves(self.plant, stable, m)
        curves = self._iso_all[key]
        if not curves or self.sigma == 0:
            return list(curves)
        pts = np.concatenate(curves)
        ok = contains_quietly(self.plant, pts[:, 0], pts[:, 1], sigma=self.sigma, zeta=self.zeta)
        out = []
        splits = np.cumsum([len(c) for c in curves])[:-1]
        for c, inside in zip(curves, np.split(ok, splits), strict=True):
            for run in np.split(np.arange(len(c)), np.flatnonzero(~inside)):
                run = run[inside[run]]
                if len(run) >= 2:
                    out.append(c[run])
        return out

    def _compute(self) -> None:
        """The maps over the frame: J, the admissible mask, the measured
        responses (cached per frame; they do not depend on σ) and iso-J."""
        assert self.frame is not None
        sigma = self.sigma
        kp0, kp1, ki0, ki1 = self.frame
        kp, ki = np.linspace(kp0, kp1, self.grid), np.linspace(ki0, ki1, self.grid)
        self.sweep = sweep(self.plant, kp, ki, sigma=sigma, zeta=self.zeta, w1=self.w1)
        self.measured = self._measured_map(kp, ki)
        self.shown = np.ma.masked_where(
            ~(self.sweep.admissible & np.isfinite(self.sweep.J)), self.sweep.J
        )
        self.iso = {}
        if self.shown.count():
            lo, hi = float(self.shown.min()), float(self.shown.max())
            for m in (x for x in LEVELS if lo < x < hi):
                self.iso[m] = self._iso_level(m)
        self._draw_plane()

    def _draw_plane(self) -> None:
        ax = self.ax_plane
        # Only the drawn artists go: clearing the axes would rebuild its ticks
        # and labels, a third of the cost of a σ change.
        for a in [*ax.lines, *ax.collections, *ax.texts]:
            a.remove()
        sw = self.sweep
        self.mesh = ax.pcolormesh(sw.kp, sw.ki, self.shown, shading="nearest", cmap="viridis_r")
        if self.cbar is not None and self.shown.count():
            self.cbar.update_normal(self.mesh)
        for poly in self.region.polygons:
            ax.plot(poly[:, 0], poly[:, 1], color="black", lw=1.2)
        for m, curves in self.iso.items():
            for c in curves:
                ax.plot(c[:, 0], c[:, 1], color="white", lw=0.8)
            if curves:
                ax.annotate(f"{m:g}", curves[0][len(curves[0]) // 2], color="white", fontsize=8)
        sigma, ts = self.sigma, self.settling_time
        if sigma > 0:
            inside = self.measured.meets(ts).astype(float)
            if 0 < inside.sum() < inside.size:
                ax.contour(sw.kp, sw.ki, inside, levels=[0.5], colors="magenta", linewidths=1.5)
        if sw.best is not None:
            mark_best(ax, sw.best.kp, sw.best.ki)
        for p, i in self.added:
            ax.plot(p, i, "o", color="orange", mec="black")
        self._mark = None
        self._mark_selected()
        assert self.frame is not None
        label_plane(ax, self.frame)
        ax.set_title(
            f"J over Re s < -{sigma:.4g} (Ts ≈ {ts:.3g}); magenta: measured Ts ≤ {ts:.3g}"
            if sigma > 0 and self.measured.unavailable is None
            else f"J over Re s < -{sigma:.4g} (Ts ≈ {ts:.3g})"
            if sigma > 0
            else "J over the stability region"
        )
        self._blit(plane=True)

    # A point --------------------------------------------------------------

    def select(self, kp: float, ki: float) -> None:
        """Show the responses, the Bode magnitude and the metrics of (kp, ki)."""
        self.selected = (float(kp), float(ki))
        plant = self.plant
        self.reference = step_response(plant, kp, ki)
        self.load = step_response(plant, kp, ki, input="load")
        self.margins = margins(plant, kp, ki)
        m = self.margins
        self._table(kp, ki)
        bode = np.abs(loop_response(plant, kp, ki, self.bode_w))
        self.lines["reference"].set_data(self.reference.t, self.reference.y)
        self.lines["load"].set_data(self.load.t, self.load.y)
        self.lines["bode"].set_data(self.bode_w, bode)
        self.ax_ref.set_title(
            f"kp={kp:.4g} ki={ki:.4g}: Ts {self.reference.settling_time:.3g}, "
            f"overshoot {self.reference.overshoot:.2g} %, Ms {m.ms:.3g}, PM {m.phase_margin:.0f}°",
            fontsize=9,
        )
        self.ax_load.set_title(
            f"load: IAE {self.load.iae:.3g}, peak {self.load.peak:.3g}", fontsize=9
        )
        self.ax_bode.set_title(
            f"GM {m.gain_margin:.3g}, delay margin {m.delay_margin:.3g}", fontsize=9
        )
        # New limits change the static figure (ticks): a full draw; else only
        # the marker and the point's artists are redrawn.
        ref, load = self.reference, self.load
        moved = [
            _limits(self.ax_ref, "x", ref.t, (0.0, 0.0), origin=True),
            _limits(self.ax_ref, "y", ref.y, (0.0, 1.1)),
            _limits(self.ax_load, "x", load.t, (0.0, 0.0), origin=True),
            _limits(self.ax_load, "y", load.y, (0.0, 0.0)),
            _limits(self.ax_bode, "y", bode, (0.5, 2.0), log=True),
        ]
        self._mark_selected()
        if any(moved):
            self.fig.canvas.draw_idle()
        else:
            self._blit(plane=False)

    def _mark_selected(self) -> None:
        if self._mark is not None:
            self._mark.remove()
            self._mark = None
        if self.selected is not None:
            (self._mark,) = self.ax_plane.plot(
                *self.selected, "+", ms=16, mew=2, color="red", animated=True
            )

    def _table(self, kp: float, ki: float) -> None:
        """The clicked controller's settings and figures, into the table."""
        pi, m, unit = PI(kp, ki), self.margins, self.time_unit
        stable = bool(abscissa(self.plant, kp, ki) < 0)
        measured = {
            "Ts meas": self.reference.settling_time,
            "overshoot %": self.reference.overshoot,
            "load IAE": self.load.iae,
        }
        self.info = {
            "kp": pi.kp,
            "ki": pi.ki,
            "Kc": pi.Kc,
            f"Ti [{unit}]": pi.ti(unit),
            "J": float(sensitivity_peak(self.plant, kp, ki, w1=self.w1)[0]),
            "Ms": m.ms,
            "GM": m.gain_margin,
            "PM [°]": m.phase_margin,
            "DM": m.delay_margin,
            # An unstable loop's simulated figures are only how fast it diverges.
            **(measured if stable else dict.fromkeys(measured, math.nan)),
        }
        for cell, (k, v) in zip(self.value_cells, self.info.items(), strict=True):
            cell.get_text().set_text("unstable" if k in measured and not stable else f"{v:.4g}")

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
        self.saved = write_report(cat, self.out, self.time_unit)
        return self.saved

    # Events ---------------------------------------------------------------

    def _on_click(self, event: Any) -> None:
        if event.inaxes is self.ax_plane and event.button == 1 and event.xdata is not None:
            self.select(event.xdata, event.ydata)

    def _on_key(self, event: Any) -> None:
        # Each action with whether the plane's markers must be redrawn after
        # it (f and z reframe, and so redraw, themselves).
        actions = {
            "a": (self.add, True),
            "s": (self.save, False),
            "c": (self.added.clear, True),
            "f": (self.fit, False),
            "z": (self.zoom_out, False),
        }
        if event.key in actions:
            action, redraw = actions[event.key]
            action()
            if redraw:
                self._draw_plane()


def _limits(
    ax: Any,
    which: str,
    values: NDArray[np.float64],
    least: tuple[float, float],
    *,
    log: bool = False,
    origin: bool = False,
) -> bool:
    """Fit the `which` ("x" or "y") axis of `ax` to `values`, showing at least
    the span `least`, with room to spare; unless its limits already hold them
    and they fill at least :data:`KEEP` of it. Kept limits keep the ticks, so
    that a click can blit. With `origin` the axis starts at least[0] (time).
    Returns whether the limits changed."""
    v = values[np.isfinite(values)]
    if log:
        v = v[v > 0]
    lo, hi = least
    if v.size:
        lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    scale = math.log10 if log else float
    lo, hi = scale(lo), scale(hi)
    if hi <= lo:
        hi = lo + 1.0
    get, put = (ax.get_xlim, ax.set_xlim) if which == "x" else (ax.get_ylim, ax.set_ylim)
    c0, c1 = (scale(c) for c in get())
    if c0 <= lo and hi <= c1 and hi - lo >= KEEP * (c1 - c0):
        return False
    # The room lets the responses of nearby clicks fit as well.
    room = 0.5 if log else 0.15 * (hi - lo)
    lo, hi = (lo if origin else lo - room), hi + room
    put(*((10.0**lo, 10.0**hi) if log else (lo, hi)))
    return True


def explore(
    plant: Plant,
    *,
    settling_time: float | None = None,
    sigma: float | None = None,
    zeta: float | None = None,
    w1: float = math.inf,
    grid: int = 120,
    out: str | Path = "hinfpi-explore",
    time_unit: TimeUnit = "s",
    show: bool = True,
) -> Explorer:
    """Open the explorer on a plant; σ starts from ``settling_time`` or ``sigma``.

    ``show=False`` builds it without entering the GUI loop (scripts, tests).
    """
    plant = check_plant(plant)
    start = specification(plant, settling_time, sigma)[0]
    ex = Explorer(plant, start, zeta=zeta, w1=w1, grid=grid, out=out, time_unit=time_unit)
    if show:
        import matplotlib.pyplot as plt

        plt.show()
    return ex
