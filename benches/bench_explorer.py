"""Latency of the explorer, headless on Agg, on the CSTR at Ts = 90: what a
user waits for after a click on the plane, a σ slider change and a Ts slider
change, up to the pixels being updated (the event's handler, then the drawing
the interactive backend would do: the pending full draw, or the blit).

    python benches/bench_explorer.py [--repeat 10] [--grid 120]

Only the explorer's public attributes and matplotlib's event system are used,
so the script runs unchanged against older versions of the explorer.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.backend_bases import MouseEvent  # noqa: E402

import hinfpi  # noqa: E402


class IdleCanvas:
    """Agg's draw_idle draws at once, at every call; a GUI backend draws once,
    when control returns to its event loop. This wrapper records the request
    and :meth:`settle` does the one full draw, so that an action is timed with
    the drawing a user would wait for. A blit path's pixels are already in the
    buffer when its handler returns."""

    def __init__(self, canvas: Any) -> None:
        self.canvas, self.pending = canvas, False
        canvas.draw_idle = self.request

    def request(self, *args: Any, **kwargs: Any) -> None:
        self.pending = True

    def settle(self) -> None:
        if self.pending:
            self.pending = False
            self.canvas.draw()


def timed(action: Callable[[], None], idle: IdleCanvas, repeat: int) -> list[float]:
    """Milliseconds of `repeat` runs of `action` followed by the redraw."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        action()
        idle.settle()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=10)
    p.add_argument("--grid", type=int, default=120, help="the explorer's map grid")
    args = p.parse_args()

    t = time.perf_counter()
    ex = hinfpi.explore(hinfpi.examples.cstr(), settling_time=90, grid=args.grid, show=False)
    canvas = ex.fig.canvas
    idle = IdleCanvas(canvas)
    print(f"open: {(time.perf_counter() - t) * 1e3:.0f} ms (grid {args.grid})")
    # Clicks on the coloured map: grid points of the admissible region.
    rng = np.random.default_rng(1)
    rows, cols = np.nonzero(ex.sweep.admissible)
    kps, kis = ex.sweep.kp[cols], ex.sweep.ki[rows]

    def click() -> None:
        n = rng.integers(len(kps))
        kp, ki = kps[n], kis[n]
        x, y = ex.ax_plane.transData.transform((kp, ki))
        event = MouseEvent("button_press_event", canvas, x, y, button=1)
        canvas.callbacks.process("button_press_event", event)

    # σ and Ts values that revisit the same frames, as a drag does.
    sigma0 = ex.sigma
    sigmas = iter(sigma0 * f for f in np.tile([0.8, 0.9, 1.0, 0.7, 0.95], 10_000))
    tss = iter(90.0 * f for f in np.tile([1.1, 1.2, 1.0, 1.3, 0.95], 10_000))
    rows = [
        ("click", click),
        ("sigma slider", lambda: ex.slider.set_val(next(sigmas))),
        ("Ts slider", lambda: ex.ts_slider.set_val(next(tss))),
    ]
    click()  # the first click lays out the right-hand panels
    idle.settle()
    print(f"{'action':<14}{'median ms':>11}{'max ms':>9}")
    for name, action in rows:
        ms = timed(action, idle, args.repeat)
        print(f"{name:<14}{statistics.median(ms):>11.0f}{max(ms):>9.0f}")


if __name__ == "__main__":
    main()
