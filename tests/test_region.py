import warnings

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import hinfpi

from conftest import DELAY_MODELS, RATIONAL, delta, delta_scale, numpy_roots

RNG = np.random.default_rng(7)


def _sample(reg, n):
    kp0, kp1, ki0, ki1 = reg.window
    w, h = kp1 - kp0, ki1 - ki0
    kp = RNG.uniform(kp0 - 0.5 * w, kp1 + 0.5 * w, n)
    ki = RNG.uniform(ki0 - 0.5 * h, ki1 + 0.5 * h, n)
    return kp, ki


def _reference(plant, kp, ki, sigma, zeta):
    """numpy roots: (inside the D-region, distance of the worst root to its edge)."""
    inside, margin = [], []
    for p, i in zip(kp, ki, strict=True):
        r = numpy_roots(plant, p, i)
        gap = -r.real - sigma
        if zeta is not None:
            gap = np.minimum(gap, -r.real - zeta * np.abs(r))
        inside.append(bool(np.all(gap > 0)))
        margin.append(np.min(np.abs(gap)))
    return np.array(inside), np.array(margin)


def _check_against_numpy(plant, sigma, zeta=None, n=300):
    reg = hinfpi.region(plant, sigma, zeta=zeta)
    kp, ki = _sample(reg, n)
    ref, margin = _reference(plant, kp, ki, sigma, zeta)
    clear = margin > 1e-6
    got = reg.contains(kp, ki)
    np.testing.assert_array_equal(got[clear], ref[clear])
    # The polygons are the cells where roots were counted: away from their
    # boundary, inside a polygon <=> admissible.
    kp0, kp1, ki0, ki1 = reg.window
    in_window = (kp > kp0) & (kp < kp1) & (ki > ki0) & (ki < ki1)
    pts = shapely.points(kp, ki)
    if reg.empty:
        inside, far = np.zeros(n, bool), np.ones(n, bool)
    else:
        inside = shapely.contains(reg.geometry, pts)
        far = shapely.distance(pts, reg.geometry.boundary) > 1e-3 * (kp1 - kp0)
    keep = in_window & far & clear
    assert keep.sum() > n / 10
    np.testing.assert_array_equal(inside[keep], ref[keep])
    return reg


@pytest.mark.parametrize("sigma", [0.0, 0.1])
def test_contains_and_cells_match_numpy_roots(rational, sigma):
    reg = _check_against_numpy(rational, sigma)
    assert not reg.empty


@pytest.mark.parametrize("name", ["lag3", "resonant", "reldeg1", "integrator"])
@pytest.mark.parametrize("sigma,zeta", [(0.0, 0.5), (0.1, 0.4)])
def test_sector_matches_numpy_roots(name, sigma, zeta):
    _check_against_numpy(RATIONAL[name], sigma, zeta)


@pytest.mark.parametrize("model", DELAY_MODELS, ids=lambda m: f"{m.method}{m.order}")
@pytest.mark.parametrize("sigma", [0.0, 0.03])
def test_every_delay_model_region_matches_numpy(model, sigma):
    plant = hinfpi.examples.cstr().approximate(model)
    reg = _check_against_numpy(plant, sigma, n=200)
    assert not reg.empty


def test_complex_root_boundary_puts_a_root_on_the_line(rational):
    for sigma in (0.0, 0.2):
        reg = hinfpi.region(rational, sigma)
        crb = reg.curves[0]
        assert crb.kind == "complex"
        np.testing.assert_allclose(crb.s.real, -sigma)
        for k in np.linspace(0, len(crb.kp) - 1, 40).astype(int):
            s, p, i = crb.s[k], crb.kp[k], crb.ki[k]
            assert abs(delta(rational, s, p, i)) <= 1e-9 * delta_scale(rational, s, p, i)


def test_exact_delay_boundary_puts_a_root_on_the_line(delayed):
    sigma = 0.05
    crb = hinfpi.region(delayed, sigma).curves[0]
    for k in np.linspace(0, len(crb.kp) - 1, 60).astype(int):
        s, p, i = crb.s[k], crb.kp[k], crb.ki[k]
        assert s.real == pytest.approx(-sigma)
        assert abs(delta(delayed, s, p, i)) <= 1e-9 * delta_scale(delayed, s, p, i)


def test_sector_boundary_lies_on_the_sector_edge():
    plant = RATIONAL["lag3"]
    reg = hinfpi.region(plant, 0.1, zeta=0.5)
    s = reg.curves[0].s
    on_line = np.isclose(s.real, -0.1)
    on_ray = np.isclose(-s.real, 0.5 * np.abs(s))
    assert np.all(on_line | on_ray) and on_line.any() and on_ray.any()


def test_real_root_boundary_line():
    plant = RATIONAL["lag3"]
    sigma = 0.2
    rrb = [c for c in hinfpi.region(plant, sigma).curves if c.kind == "real"][0]
    for p, i in zip(rrb.kp, rrb.ki, strict=True):
        assert abs(delta(plant, -sigma, p, i)) < 1e-9 * delta_scale(plant, -sigma, p, i)


def test_infinite_root_boundary_for_biproper():
    plant = RATIONAL["biproper2"]
    irb = [c for c in hinfpi.region(plant, 0.0).curves if c.kind == "infinite"]
    assert len(irb) == 1 and np.allclose(irb[0].kp, -plant.den[0] / plant.num[0])
    assert not [c for c in hinfpi.region(RATIONAL["lag3"], 0.0).curves if c.kind == "infinite"]


def _fopdt_published(k, T, L):
    """Closed-form PI stabilising set of k e^{-Ls}/(Ts+1), k, T, L > 0 (Silva, Datta &
    Bhattacharyya, "PI stabilization of first-order systems with time delay", Automatica
    2001): with z = L w, -1/k < kp < (1/k)[(T/L) a1 sin a1 - cos a1], a1 the root of
    tan a = -(T/L) a in (pi/2, pi) (the ultimate gain); for such kp, 0 < ki < min ki(z) over
    the roots z in (0, a1) of k kp = (T/L) z sin z - cos z, ki(z) = z/(kL) [sin z + (T/L) z cos z].
    """
    a1 = brentq(lambda a: np.tan(a) + T / L * a, np.pi / 2 + 1e-12, np.pi - 1e-12)
    kp_u = (T / L * a1 * np.sin(a1) - np.cos(a1)) / k

    def ki_max(kp):
        f = lambda z: T / L * z * np.sin(z) - np.cos(z) - k * kp  # noqa: E731
        z = np.linspace(1e-12, a1, 20001)
        v = f(z)
        crossings = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))
        roots = [brentq(f, z[j], z[j + 1]) for j in crossings]
        return min(r / (k * L) * (np.sin(r) + T / L * r * np.cos(r)) for r in roots)

    return -1.0 / k, kp_u, ki_max


@pytest.mark.parametrize("k,T,L", [(1.0, 2.0, 1.0), (2.0, 1.0, 0.5), (0.5, 0.3, 1.0)])
def test_fopdt_exact_delay_matches_published_range(k, T, L):
    plant = hinfpi.Plant.fopdt(k, T, L)
    kp_lo, kp_hi, ki_max = _fopdt_published(k, T, L)
    reg = hinfpi.region(plant)
    x0, x1, y0, y1 = reg.bounds
    span = kp_hi - kp_lo
    assert x0 == pytest.approx(kp_lo, abs=2e-3 * span)
    assert x1 == pytest.approx(kp_hi, abs=2e-3 * span)
    assert y0 == pytest.approx(0.0, abs=1e-9)
    for kp in np.linspace(kp_lo + 0.02 * span, kp_hi - 0.02 * span, 9):
        top = ki_max(kp)
        got = reg.contains(kp, np.array([-0.01, 0.02, 0.97, 1.03]) * top)
        np.testing.assert_array_equal(got, [False, True, True, False])
    # The polygon's top edge follows the published bound.
    for kp in np.linspace(kp_lo + 0.05 * span, kp_hi - 0.05 * span, 7):
        cut = shapely.intersection(reg.geometry, shapely.LineString([(kp, -1e3), (kp, 1e3)]))
        assert cut.bounds[3] == pytest.approx(ki_max(kp), rel=2e-3)


@pytest.mark.parametrize("k", [1e-200, 1e-150, 1e-110, 1e110, 1e150, 1e200])
def test_extreme_gains_keep_the_published_range(k):
    # The region scales as 1/k. At |log10 k| >= 104 the cells were lost in
    # GEOS's noding (the bounds came out a window's), and at 1e±200 |num|²
    # left doubles (no boundary at all, or a builtin ValueError).
    plant = hinfpi.Plant.fopdt(k, 2.0, 1.0)
    kp_lo, kp_hi, ki_max = _fopdt_published(k, 2.0, 1.0)
    x0, x1, y0, y1 = hinfpi.region(plant).bounds
    span = kp_hi - kp_lo
    assert x0 == pytest.approx(kp_lo, abs=2e-3 * span)
    assert x1 == pytest.approx(kp_hi, abs=2e-3 * span)
    assert abs(y0) <= 1e-9 * span
    kp = kp_lo + 0.5 * span
    assert y1 >= ki_max(kp)
    got = hinfpi.region(plant).contains(kp, np.array([0.02, 0.97, 1.03]) * ki_max(kp))
    np.testing.assert_array_equal(got, [True, True, False])


def test_uncertified_counts_warn():
    # A PI zero at the origin to rounding: the loop's slowest root is
    # -ki G(0) / (1 + kp G(0)) to first order, -7.9e-17 for ki = 1e-16 on the
    # CSTR, within rounding of the axis. Such a point is reported outside,
    # and said to be uncertified; at ki = 1e-10 the root (-7.9e-11) is clear.
    plant = hinfpi.examples.cstr()
    g0 = plant.num[-1] / plant.den[-1]
    for ki in (1e-10, 1e-16):
        root = -ki * g0 / (1 + 0.5 * g0)
        assert hinfpi.abscissa(plant, 0.5, ki) == pytest.approx(root, rel=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error", hinfpi.errors.UncertifiedWarning)
        assert hinfpi.contains(plant, 0.5, 1e-10)
    with pytest.warns(hinfpi.errors.UncertifiedWarning, match="could not be certified"):
        assert not hinfpi.contains(plant, 0.5, 1e-16)
    # The same on an array judged by the cells (>= 4096 points).
    kp, ki = np.meshgrid(np.linspace(0.2, 1.5, 80), np.r_[1e-16, np.linspace(0.005, 0.05, 79)])
    with pytest.warns(hinfpi.errors.UncertifiedWarning):
        inside = hinfpi.contains(plant, kp, ki)
    assert not inside[0].any() and inside[1:].any()


def test_sigma_beyond_max_decay_gives_empty_region():
    plant = hinfpi.examples.cstr()
    best = hinfpi.max_decay(plant)
    reg = hinfpi.region(plant, 1.05 * best.sigma)
    assert reg.empty and reg.bounds is None and reg.polygons == ()


def test_explicit_window_is_used():
    plant = hinfpi.examples.cstr()
    reg = hinfpi.region(plant, 0.0, kp=(-2, 6), ki=(-0.1, 0.5))
    assert reg.window == (-2, 6, -0.1, 0.5)
    ref = hinfpi.region(plant, 0.0)
    assert reg.bounds == pytest.approx(ref.bounds, rel=1e-3, abs=1e-6)


def test_region_serialises():
    d = hinfpi.region(RATIONAL["lag3"], 0.1).to_dict()
    assert d["sigma"] == 0.1 and len(d["polygons"]) == 1 and d["curves"][0]["kind"] == "complex"


def test_pure_integrator_gets_a_usable_window():
    # 1/s: s^2 + kp s + ki is stable for kp, ki > 0; its complex-root boundary is the ki axis,
    # a degenerate arch that must not shrink the window to a sliver.
    reg = hinfpi.region(hinfpi.Plant([1.0], [1.0, 0.0]))
    kp0, kp1, ki0, ki1 = reg.window
    assert kp1 - kp0 >= 1.0 and ki1 - ki0 >= 1.0
    assert shapely.contains(reg.geometry, shapely.Point(1.0, 1.0))
    assert reg.bounds[0] == pytest.approx(0.0, abs=1e-9) and reg.bounds[2] == pytest.approx(0.0)


@pytest.mark.parametrize(
    "plant, sigma, point",
    [
        (hinfpi.Plant([1.0], [10.0, -1.0], 1.0), 0.4785582257224289, None),
        (hinfpi.Plant([1.0], [1.0, 0.0], 1.0), 0.55347, None),
        (hinfpi.Plant([2.0], [5.0, 1.0], 1.0), 0.66173, None),
        # s^2 + 6 s + 20: roots -3 +- 3.3j, left of -2.51.
        (hinfpi.Plant([1.0], [1.0, 1.0]), 2.5100085367530114, (5.0, 20.0)),
    ],
    ids=["unstable-lag", "integrator", "lag", "delay-free"],
)
def test_region_near_the_reach_is_not_lost(plant, sigma, point):
    # Found empty: the complex-root boundary starts at omega = 1e-7, where its
    # samples differ by rounding only, and its end was pushed in a noisy
    # direction that missed the real-root line, leaving the cell open.
    if point is None:
        best = hinfpi.max_decay(plant)
        point = (best.kp, best.ki)
    assert hinfpi.abscissa(plant, *point) < -sigma
    reg = hinfpi.region(plant, sigma)
    assert not reg.empty and reg.contains([point[0]], [point[1]])[0]
    cells = shapely.union_all([shapely.Polygon(p) for p in reg.polygons])
    assert cells.buffer(1e-9 * (reg.bounds[1] - reg.bounds[0])).contains(shapely.Point(*point))


@settings(max_examples=25, deadline=None)
@given(frac=st.floats(0.3, 0.97))
def test_region_holds_the_fastest_controller_up_to_the_reach(frac):
    plant = hinfpi.Plant([1.0], [10.0, -1.0], 1.0)
    best = hinfpi.max_decay(plant)
    reg = hinfpi.region(plant, frac * best.sigma)
    assert not reg.empty
    assert reg.contains([best.kp], [best.ki])[0]
    cells = shapely.union_all([shapely.Polygon(p) for p in reg.polygons])
    assert cells.buffer(1e-9).contains(shapely.Point(best.kp, best.ki))
