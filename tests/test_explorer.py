import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backend_bases import KeyEvent, MouseEvent  # noqa: E402

import hinfpi  # noqa: E402
from hinfpi.margins import loop_response  # noqa: E402


@pytest.fixture
def ex(tmp_path):
    e = hinfpi.explore(hinfpi.examples.cstr(), settling_time=90, grid=60, out=tmp_path, show=False)
    yield e
    import matplotlib.pyplot as plt

    plt.close(e.fig)


def _click(ex, kp, ki):
    x, y = ex.ax_plane.transData.transform((kp, ki))
    ex.fig.canvas.callbacks.process(
        "button_press_event", MouseEvent("button_press_event", ex.fig.canvas, x, y, button=1)
    )


def _key(ex, key):
    ex.fig.canvas.callbacks.process(
        "key_press_event", KeyEvent("key_press_event", ex.fig.canvas, key)
    )


def test_map_shows_only_the_region(ex):
    assert ex.sigma == pytest.approx(np.log(50) / 90)
    mask = np.ma.getmaskarray(ex.mesh.get_array()).reshape(ex.sweep.J.shape)
    ref = hinfpi.sweep(ex.plant, ex.sweep.kp, ex.sweep.ki, sigma=ex.sigma)
    np.testing.assert_array_equal(mask, ~(ref.admissible & np.isfinite(ref.J)))
    # Iso-J curves are drawn, and lie on their level.
    assert ex.iso
    for m, curves in ex.iso.items():
        for c in curves:
            j = hinfpi.sensitivity_peak(ex.plant, c[:, 0], c[:, 1])[0]
            np.testing.assert_allclose(j, m, rtol=1e-8)


def test_click_shows_that_point(ex):
    _click(ex, 0.6, 0.04)
    kp, ki = ex.selected
    assert kp == pytest.approx(0.6, rel=1e-6) and ki == pytest.approx(0.04, rel=1e-6)
    ref = hinfpi.step_response(ex.plant, kp, ki)
    line = ex.ax_ref.get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), ref.y, atol=1e-12)
    load = hinfpi.step_response(ex.plant, kp, ki, input="load")
    np.testing.assert_allclose(ex.ax_load.get_lines()[0].get_ydata(), load.y, atol=1e-12)
    assert f"{ref.settling_time:.3g}" in ex.ax_ref.get_title()
    marks = [ln for ln in ex.ax_plane.get_lines() if ln.get_marker() == "+"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(kp)
    # A click outside the plane changes nothing.
    before = ex.selected
    x, y = ex.ax_bode.transAxes.transform((0.5, 0.5))
    ex.fig.canvas.callbacks.process(
        "button_press_event", MouseEvent("button_press_event", ex.fig.canvas, x, y, button=1)
    )
    assert ex.selected == before


def test_slider_recomputes_the_region(ex):
    ex.slider.set_val(0.02)
    assert ex.sigma == pytest.approx(0.02)
    ref = hinfpi.sweep(ex.plant, ex.sweep.kp, ex.sweep.ki, sigma=0.02)
    mask = np.ma.getmaskarray(ex.mesh.get_array()).reshape(ref.J.shape)
    np.testing.assert_array_equal(mask, ~(ref.admissible & np.isfinite(ref.J)))
    assert "0.02" in ex.ax_plane.get_title()


def test_keys_add_and_save(ex, tmp_path):
    _click(ex, 0.6, 0.04)
    _key(ex, "a")
    _click(ex, 0.4, 0.03)
    _key(ex, "a")
    assert len(ex.added) == 2
    added = [ln for ln in ex.ax_plane.get_lines() if ln.get_marker() == "o"]
    assert len(added) == 2
    _key(ex, "s")
    assert (tmp_path / "report.html").is_file() and (tmp_path / "catalogue.json").is_file()
    import json

    data = json.loads((tmp_path / "catalogue.json").read_text())
    assert data["placement"] == "explicit"
    kps = sorted(c["kp"] for c in data["candidates"] if c["name"] != "opt")
    assert kps == pytest.approx(sorted(p for p, _ in ex.added))
    _key(ex, "c")
    assert ex.added == []


def test_measured_settling_contour_follows_the_slider(ex):
    import math

    def contour_paths():
        # The plane's outlines: the measured contour among them.
        sets = [c for c in ex.ax_plane.collections if c.get_edgecolor().size]
        return [p for c in sets for p in c.get_paths() if len(p.vertices) > 2]

    ts = math.log(50) / ex.sigma
    want = hinfpi.time_sweep(ex.plant, ex.measured.kp, ex.measured.ki, max_horizon=1e9)
    inside = want.meets(ts)
    # The explorer's map is cut at a long horizon: it agrees with the uncut
    # one wherever that one meets Ts (a cut can only miss a late exit).
    assert np.all(ex.measured.meets(ts)[inside])
    assert contour_paths() and "measured Ts" in ex.ax_plane.get_title()
    before = ex.measured.meets(ts).sum()
    ex.slider.set_val(0.5 * ex.sigma)
    assert ex.measured.meets(math.log(50) / ex.sigma).sum() > before
    assert f"{math.log(50) / ex.sigma:.3g}" in ex.ax_plane.get_title()


def _check_settling_map(ms, full, ts):
    """`ms` (a SettlingMap) against `full` (every point simulated) at `ts`:
    equal where simulated, and both sides of every step of its field
    simulated. Returns the number of points that differ."""
    got, want = ms.meets(ts), full.meets(ts)
    sim = ms.simulated
    np.testing.assert_array_equal(got[sim], want[sim])
    across = got[:, 1:] != got[:, :-1]
    along = got[1:] != got[:-1]
    assert sim[:, 1:][across].all() and sim[:, :-1][across].all()
    assert sim[1:][along].all() and sim[:-1][along].all()
    return int(np.sum(got != want))


def test_measured_map_is_simulated_wherever_the_contour_runs(ex):
    # Independently: every controller of the explorer's grid simulated.
    from hinfpi.explorer import SettlingMap

    ms = ex.measured
    full = hinfpi.time_sweep(ex.plant, ms.kp, ms.ki, max_horizon=ex.max_horizon)
    for ts in (70.0, 90.0, 130.0, 300.0):
        # What slipped between the half grid's points is a few points at most.
        assert _check_settling_map(ms, full, ts) <= 3
    # The point of the map: for one Ts, not every controller is simulated.
    fresh = SettlingMap(ex.plant, ms.kp, ms.ki, ex.max_horizon)
    fresh.meets(90.0)
    assert fresh.simulated.mean() < 0.6


@pytest.mark.parametrize("shape", [(3, 3), (4, 3), (61, 64), (97, 125)])
def test_settling_map_on_odd_and_even_grids(shape):
    # Lattice steps 1, 2 and 2, 3 and 4, odd and even sizes.
    from hinfpi.explorer import SettlingMap

    plant = hinfpi.examples.cstr()
    kp, ki = np.linspace(-0.2, 2.0, shape[1]), np.linspace(0.001, 0.1, shape[0])
    ms = SettlingMap(plant, kp, ki, max_horizon=1e4)
    full = hinfpi.time_sweep(plant, kp, ki, max_horizon=1e4)
    for ts in (70.0, 150.0, 400.0):
        assert _check_settling_map(ms, full, ts) <= 3
        assert ms.meets(ts).shape == shape


def test_settling_map_finds_a_set_smaller_than_its_lattice_cells():
    # Near the fastest settling any PI of the grid reaches, {Ts <= spec} is a
    # blob inside one lattice cell (7 points of 14400 here): no step between
    # lattice points showed it, and the map said nothing meets (hostile
    # finding). The full simulation is the reference; an isolated point
    # (a spike of the valley where Ts jumps) can still slip through.
    from hinfpi.explorer import SettlingMap

    plant = hinfpi.examples.cstr()
    kp, ki = np.linspace(-0.45, 2.9, 120), np.linspace(-0.01, 0.12, 120)
    full = hinfpi.time_sweep(plant, kp, ki, max_horizon=2000.0)
    fastest = float(np.min(np.where(full.meets(), full.settling_time, np.inf)))
    ms = SettlingMap(plant, kp, ki, max_horizon=2000.0)
    for ts in (1.05 * fastest, 1.1 * fastest):
        got, want = ms.meets(ts), full.meets(ts)
        # Never a point that does not meet; at most an isolated one missed.
        assert got.any() and not (got & ~want).any()
        assert want.sum() - got.sum() <= 1, (ts, want.sum(), got.sum())


def test_an_explorer_without_a_measured_map_says_so():
    # A lag 1e-6 of the delay needs steps the core cannot take over the
    # explorer's horizon: no magenta contour, and a warning says why.
    plant = hinfpi.Plant([1.0], np.polymul([1e-6, 1.0], [3.0, 1.0]), 1.0)
    with pytest.warns(UserWarning, match="no measured settling map"):
        ex = hinfpi.explore(plant, settling_time=15.0, grid=37, show=False)
    assert ex.measured.unavailable and not ex.measured.meets(15.0).any()
    assert "magenta" not in ex.ax_plane.get_title()


def _fill(ex):
    """The share of each axis of the view that the region's bounding box fills."""
    kp0, kp1, ki0, ki1 = ex.region.bounds
    (x0, x1), (y0, y1) = ex.ax_plane.get_xlim(), ex.ax_plane.get_ylim()
    return (kp1 - kp0) / (x1 - x0), (ki1 - ki0) / (y1 - y0)


def test_view_frames_the_region_and_follows_it(ex):
    # Independently: the region at this sigma, decomposed afresh.
    reg = hinfpi.region(ex.plant, ex.sigma)
    np.testing.assert_allclose(ex.region.bounds, reg.bounds, rtol=1e-9)
    assert min(_fill(ex)) >= 0.4, _fill(ex)
    # The view holds the whole region.
    (x0, x1), (y0, y1) = ex.ax_plane.get_xlim(), ex.ax_plane.get_ylim()
    kp0, kp1, ki0, ki1 = reg.bounds
    assert x0 < kp0 and kp1 < x1 and y0 < ki0 and ki1 < y1
    # A smaller sigma, a larger region: the view reframes to it.
    ex.slider.set_val(0.3 * ex.sigma)
    assert min(_fill(ex)) >= 0.4
    np.testing.assert_allclose(ex.region.bounds, hinfpi.region(ex.plant, ex.sigma).bounds)


def test_keys_zoom_out_and_fit(ex):
    framed = (*ex.ax_plane.get_xlim(), *ex.ax_plane.get_ylim())
    _key(ex, "z")
    stab = hinfpi.region(ex.plant, 0.0).window
    assert ex.ax_plane.get_xlim() == pytest.approx(stab[:2])
    assert ex.ax_plane.get_ylim() == pytest.approx(stab[2:])
    assert min(_fill(ex)) < 0.4  # the sliver of the Ts = 90 region, as the issue saw it
    _key(ex, "f")
    assert (*ex.ax_plane.get_xlim(), *ex.ax_plane.get_ylim()) == pytest.approx(framed)


def test_colour_bar_shows_the_map(ex):
    assert ex.cbar is not None and ex.cbar.mappable is ex.mesh
    shown = ex.mesh.get_array()
    assert ex.cbar.norm.vmin == pytest.approx(shown.min())
    assert ex.cbar.norm.vmax == pytest.approx(shown.max())


def test_settling_time_slider_drives_sigma(ex):
    ex.ts_slider.set_val(120.0)
    assert ex.sigma == pytest.approx(np.log(50) / 120.0)
    ex.slider.set_val(0.05)
    assert ex.ts_slider.val == pytest.approx(np.log(50) / 0.05)
    assert "78.2" in ex.ax_plane.get_title()  # ln(50)/0.05 = 78.24


def test_clicked_controller_table(ex):
    _click(ex, 0.3, 0.025)
    kp, ki = ex.selected
    m = hinfpi.margins(ex.plant, kp, ki)
    ref = hinfpi.step_response(ex.plant, kp, ki)
    load = hinfpi.step_response(ex.plant, kp, ki, input="load")
    want = {
        "Kc": kp,
        "Ti [s]": kp / ki,
        "J": hinfpi.sensitivity_peak(ex.plant, kp, ki)[0],
        "Ms": m.ms,
        "PM [°]": m.phase_margin,
        "DM": m.delay_margin,
        "Ts meas": ref.settling_time,
        "load IAE": load.iae,
    }
    for k, v in want.items():
        assert ex.info[k] == pytest.approx(v, rel=1e-9), k
    texts = [c.get_text().get_text() for c in ex.ax_table.tables[0].get_celld().values()]
    assert "Ti [s]" in texts and f"{kp / ki:.4g}" in texts


def test_what_was_asked_for_is_shown_or_said(tmp_path):
    # Found by a hostile test: Ts = 30 opened at 58.8 without a word, and
    # Ts = 2000 left the Ts slider at its end while sigma used 2000.
    import math

    import matplotlib.pyplot as plt

    plant = hinfpi.examples.cstr()
    with pytest.warns(UserWarning, match="sigma"):
        fast = hinfpi.explore(plant, settling_time=30, grid=20, out=tmp_path, show=False)
    reach = hinfpi.max_decay(plant).sigma
    assert fast.sigma == pytest.approx(0.98 * reach)
    slow = hinfpi.explore(plant, settling_time=2000, grid=20, out=tmp_path, show=False)
    assert slow.sigma == pytest.approx(math.log(50) / 2000)
    assert slow.ts_slider.val == pytest.approx(2000)
    # An unstable pick: its simulated figures are not shown as numbers.
    assert hinfpi.abscissa(plant, 3.0, 0.5) > 0
    slow.select(3.0, 0.5)
    texts = [c.get_text().get_text() for c in slow.ax_table.tables[0].get_celld().values()]
    assert texts.count("unstable") == 3 and math.isnan(slow.info["Ts meas"])
    for e in (fast, slow):
        plt.close(e.fig)


def _pixels(ex):
    return np.asarray(ex.fig.canvas.buffer_rgba()).copy()


def _blits_only(ex, action):
    """Run `action` and check that it redrew by blitting, not by a full draw."""
    canvas, full = ex.fig.canvas, []
    canvas.draw_idle = lambda *a, **k: full.append(1)
    try:
        action()
    finally:
        del canvas.draw_idle
    assert not full


def test_a_blitted_click_shows_what_a_full_draw_shows(ex):
    _click(ex, 0.6, 0.04)  # the first click sets the panels' limits: a full draw
    ex.fig.canvas.draw()
    _blits_only(ex, lambda: _click(ex, 0.62, 0.041))
    blitted = _pixels(ex)
    ex.fig.canvas.draw()
    np.testing.assert_array_equal(blitted, _pixels(ex))
    # And the blitted artists are the new point's.
    kp, ki = ex.selected
    ref = hinfpi.step_response(ex.plant, kp, ki)
    np.testing.assert_allclose(ex.ax_ref.get_lines()[0].get_ydata(), ref.y, atol=1e-12)
    w = ex.ax_bode.get_lines()[0].get_xdata()
    np.testing.assert_allclose(
        ex.ax_bode.get_lines()[0].get_ydata(), np.abs(loop_response(ex.plant, kp, ki, w))
    )
    texts = [c.get_text().get_text() for c in ex.ax_table.tables[0].get_celld().values()]
    assert f"{kp:.4g}" in texts and f"{ref.settling_time:.4g}" in texts


def test_a_blitted_slider_change_shows_what_a_full_draw_shows(ex):
    _click(ex, 0.6, 0.04)
    ex.fig.canvas.draw()
    for move in (lambda: ex.slider.set_val(0.95 * ex.sigma), lambda: ex.ts_slider.set_val(80)):
        _blits_only(ex, move)
        blitted = _pixels(ex)
        ex.fig.canvas.draw()
        np.testing.assert_array_equal(blitted, _pixels(ex))
    assert ex.sigma == pytest.approx(np.log(50) / 80)
    assert "80" in ex.ax_plane.get_title()
    # The table still shows the clicked point, over the new plane.
    assert ex.info["kp"] == pytest.approx(ex.selected[0])


def _counting_draws(artists):
    """Wrap each artist's draw to record its calls; returns the list they go to."""
    drawn = []
    for a in artists:

        def draw(renderer, _a=a, _draw=a.draw):
            drawn.append(_a)
            _draw(renderer)

        a.draw = draw
    return drawn


def test_a_slider_change_leaves_the_right_hand_panels_alone(ex):
    _click(ex, 0.6, 0.04)
    ex.fig.canvas.draw()
    right = [a for a in ex._point_layer() if a is not ex._mark]
    drawn = _counting_draws(right)
    split = int(ex._left.x1)
    before = _pixels(ex)
    _blits_only(ex, lambda: ex.slider.set_val(0.95 * ex.sigma))
    assert not drawn
    blitted = _pixels(ex)
    # Rows of the buffer run top down; the right-hand part is untouched.
    np.testing.assert_array_equal(blitted[:, split:], before[:, split:])
    assert not np.array_equal(blitted[:, :split], before[:, :split])
    ex.fig.canvas.draw()
    np.testing.assert_array_equal(blitted, _pixels(ex))
    # A click after it restores both parts under the point layer.
    _blits_only(ex, lambda: _click(ex, 0.62, 0.041))
    blitted = _pixels(ex)
    ex.fig.canvas.draw()
    np.testing.assert_array_equal(blitted, _pixels(ex))


def test_a_title_across_the_split_redraws_the_whole_figure(ex):
    _click(ex, 0.6, 0.04)
    ex.ax_ref.set_title("x" * 400, fontsize=9)  # wider than its panel, into the plane's part
    ex.fig.canvas.draw()
    assert ex.ax_ref.title.get_window_extent().x0 < ex._left.x1
    drawn = _counting_draws(ex.value_cells)
    _blits_only(ex, lambda: ex.slider.set_val(0.95 * ex.sigma))
    assert drawn  # the full blit, which redraws the point layer
    blitted = _pixels(ex)
    ex.fig.canvas.draw()
    np.testing.assert_array_equal(blitted, _pixels(ex))


def test_a_saved_explorer_shows_every_layer(ex, tmp_path):
    # The layers are animated artists, which a plain savefig skips; the
    # explorer draws them into every render (docs/screenshots.py saves one).
    from matplotlib.image import imread

    _click(ex, 0.6, 0.04)
    ex.fig.canvas.draw()
    ex.fig.savefig(tmp_path / "shot.png", dpi=ex.fig.dpi)
    saved = imread(tmp_path / "shot.png")
    np.testing.assert_allclose(saved, _pixels(ex) / 255.0, atol=1 / 255)


def test_iso_curves_follow_the_region_within_a_kept_view(ex):
    frame = ex.frame
    ex.slider.set_val(1.05 * ex.sigma)  # a smaller region that still fills the view
    assert ex.frame == frame
    reg = hinfpi.region(ex.plant, ex.sigma)
    kp0, kp1, ki0, ki1 = reg.bounds
    x0, x1, y0, y1 = frame
    assert x0 < kp0 and kp1 < x1 and y0 < ki0 and ki1 < y1
    assert ex.iso
    for m, curves in ex.iso.items():
        for c in curves:
            assert hinfpi.contains(ex.plant, c[:, 0], c[:, 1], sigma=ex.sigma).all()
            j = hinfpi.sensitivity_peak(ex.plant, c[:, 0], c[:, 1])[0]
            np.testing.assert_allclose(j, m, rtol=1e-8)
    # The map is the sweep at the new sigma, over the kept view.
    ref = hinfpi.sweep(ex.plant, ex.sweep.kp, ex.sweep.ki, sigma=ex.sigma)
    mask = np.ma.getmaskarray(ex.mesh.get_array()).reshape(ref.J.shape)
    np.testing.assert_array_equal(mask, ~(ref.admissible & np.isfinite(ref.J)))
