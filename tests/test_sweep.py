import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import hinfpi  # noqa: E402
from hinfpi.errors import ArgumentError  # noqa: E402

from conftest import RATIONAL, dense_j  # noqa: E402

CASES = {
    "cstr": (hinfpi.examples.cstr(), 0.03),
    "cstr_pade": (hinfpi.examples.cstr().approximate(hinfpi.PadeCascade(2)), 0.03),
    "lag3": (RATIONAL["lag3"], 0.1),
    "unstable": (RATIONAL["unstable"], 0.0),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def swept(request):
    plant, sigma = CASES[request.param]
    reg = hinfpi.region(plant, sigma)
    kp0, kp1, ki0, ki1 = reg.window
    kp, ki = np.linspace(kp0, kp1, 41), np.linspace(ki0, ki1, 37)
    return plant, sigma, hinfpi.sweep(plant, kp, ki, sigma=sigma)


def test_shapes(swept):
    _, _, s = swept
    for a in (s.J, s.w_peak, s.abscissa, s.admissible):
        assert a.shape == (37, 41)


def test_j_equals_sensitivity_peak(swept):
    plant, _, s = swept
    gp, gi = np.meshgrid(s.kp, s.ki)
    j, wp = hinfpi.sensitivity_peak(plant, gp, gi, w=s.w)
    np.testing.assert_array_equal(np.isinf(s.J), np.isinf(j))
    fin = np.isfinite(j)
    np.testing.assert_allclose(s.J[fin], j[fin], rtol=1e-12)
    # With its own default grid too: refined values do not depend on the grid.
    j2, _ = hinfpi.sensitivity_peak(plant, gp[fin][:50], gi[fin][:50])
    np.testing.assert_allclose(s.J[fin][:50], j2, rtol=1e-9)


@pytest.mark.parametrize(
    "num, den, delay",
    [
        # Map cells took the grid's least sample, refined: 224 of 2671 cells
        # low by more than 1e-4, up to 25 % (22.57 for 29.88), and 2.896 for
        # 2.951 at kp = -0.927, ki = 0.026 (a deeper dip sampled high).
        ([-2.0, 1.0], [1.0, 3.0, 2.0], 20.0),
        # Up to 85 % low on 15 of 7291 cells of a 100 x 100 map.
        ([1.0], [1.0, 0.1, 1.0], 8.0),
    ],
)
def test_map_cells_refine_every_dip_that_could_be_deeper(num, den, delay):
    plant = hinfpi.Plant(num, den, delay)
    x0, x1, y0, y1 = hinfpi.region(plant, 0.0).bounds
    s = hinfpi.sweep(plant, np.linspace(x0, x1, 100), np.linspace(y0, y1, 100))
    gp, gi = np.meshgrid(s.kp, s.ki)
    # Beside the stability boundary |1 + L| falls to rounding (J ~ 1e9).
    fin = s.J < 1e6
    assert fin.sum() > 5000
    # Against every interval of the same grid bounded (peak::cover) ...
    j, _ = hinfpi.sensitivity_peak(plant, gp[fin], gi[fin], w=s.w)
    np.testing.assert_allclose(s.J[fin], j, rtol=1e-9)
    # ... and against numpy on two million frequencies, at cells of J < 4.
    rng = np.random.default_rng(5)
    for n in rng.choice(np.flatnonzero(s.J < 4), 4, replace=False):
        kp, ki = gp.flat[n], gi.flat[n]
        assert s.J.flat[n] == pytest.approx(dense_j(plant, kp, ki, s.w[0], s.w[-1]), rel=1e-8)


def test_abscissa_and_mask_match_the_region(swept):
    plant, sigma, s = swept
    gp, gi = np.meshgrid(s.kp, s.ki)
    np.testing.assert_allclose(s.abscissa, hinfpi.abscissa(plant, gp, gi), atol=1e-10)
    clear = np.abs(s.abscissa + sigma) > 1e-9
    np.testing.assert_array_equal(
        s.admissible[clear], hinfpi.contains(plant, gp, gi, sigma=sigma)[clear]
    )
    # ki = 0 is a P controller: its loop has no root at s = 0, so J may be finite.
    assert np.all(np.isinf(s.J[(s.abscissa >= 0) & (gi != 0)]))


def test_best_is_admissible_and_beats_the_grid(swept):
    plant, sigma, s = swept
    b = s.best
    assert b is not None
    assert b.grid_J == np.min(s.J[s.admissible])
    assert b.J <= b.grid_J
    assert hinfpi.contains(plant, b.kp, b.ki, sigma=sigma)
    assert hinfpi.sensitivity_peak(plant, b.kp, b.ki, w=s.w)[0] == pytest.approx(b.J, rel=1e-12)


def test_best_stays_beside_its_grid_point():
    # Nelder-Mead walked from the grid's best to kp = 2e-12, ki = 1e-13
    # (J = 1.0000000000016 for 1.955 on the grid) on 26 of 40 such grids.
    plant = hinfpi.examples.cstr()
    x0, x1, y0, y1 = hinfpi.region(plant, 0.0).bounds
    rng = np.random.default_rng(1)
    for _ in range(12):
        kp, ki = np.sort(rng.uniform(x0, x1, 2)), np.sort(rng.uniform(y0, y1, 2))
        b = hinfpi.sweep(plant, kp, ki).best
        if b is None:
            continue
        assert abs(b.kp - b.grid_kp) <= np.diff(kp)[0] * (1 + 1e-9)
        assert abs(b.ki - b.grid_ki) <= np.diff(ki)[0] * (1 + 1e-9)
        assert b.J <= b.grid_J
        w = hinfpi.frequency_grid(plant, b.kp, b.ki)
        assert b.J == pytest.approx(dense_j(plant, b.kp, b.ki, w[0], w[-1], n=200_000), rel=1e-8)


def test_band_limited_sweep():
    plant = hinfpi.examples.cstr()
    kp, ki = np.linspace(0.2, 1.0, 9), np.linspace(0.01, 0.05, 7)
    s = hinfpi.sweep(plant, kp, ki, w1=0.05)
    assert np.all(s.w <= 0.05)
    gp, gi = np.meshgrid(kp, ki)
    j, _ = hinfpi.sensitivity_peak(plant, gp, gi, w1=0.05)
    np.testing.assert_allclose(s.J, j, rtol=1e-9)


def test_empty_region_has_no_best():
    s = hinfpi.sweep(
        hinfpi.examples.cstr(), np.linspace(0.1, 1, 5), np.linspace(0.01, 0.05, 5), sigma=1.0
    )
    assert not s.admissible.any() and s.best is None


def test_sweep_serialises():
    s = hinfpi.sweep(hinfpi.examples.cstr(), np.linspace(0.1, 3, 6), np.linspace(0.01, 0.1, 5))
    d = s.to_dict()
    assert len(d["J"]) == 5 and None in sum(d["J"], [])  # inf becomes null
    import json

    assert json.loads(s.to_json())["best"]["J"] == pytest.approx(s.best.J)


@pytest.mark.parametrize(
    "kwargs,word",
    [
        ({"kp": [1.0], "ki": [0.1, 0.2]}, "kp"),
        ({"kp": [1.0, 0.5], "ki": [0.1, 0.2]}, "kp"),
        ({"kp": [[1.0, 2.0]], "ki": [0.1, 0.2]}, "kp"),
        ({"kp": [1.0, 2.0], "ki": [0.1, np.nan]}, "ki"),
        ({"kp": [1.0, 2.0], "ki": [0.1, 0.2], "w1": 0.0}, "w1"),
        ({"kp": [1.0, 2.0], "ki": [0.1, 0.2], "w": [0.3, 0.1]}, "w"),
        ({"kp": [1.0, 2.0], "ki": [0.1, 0.2], "sigma": -1}, "sigma"),
    ],
)
def test_bad_sweep_arguments(kwargs, word):
    with pytest.raises(ArgumentError, match=word):
        hinfpi.sweep(hinfpi.examples.cstr(), **kwargs)


def test_plot_sweep_draws_only_the_region(swept):
    import matplotlib.pyplot as plt

    _, _, s = swept
    fig = hinfpi.plot_sweep(s)
    ax = fig.axes[0]
    mesh = [c for c in ax.collections if c.__class__.__name__ == "QuadMesh"][0]
    shown = np.ma.getmaskarray(mesh.get_array()).reshape(s.J.shape)
    np.testing.assert_array_equal(shown, ~(s.admissible & np.isfinite(s.J)))
    assert any("best" in t.get_text() for t in ax.get_legend().get_texts())
    assert len(fig.axes) == 2  # the colour bar
    fig2, ax2 = plt.subplots()
    assert hinfpi.plot_sweep(s, ax=ax2) is fig2
    plt.close("all")
