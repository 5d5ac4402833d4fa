"""Certified roots with dead time, against an independent count.

The reference is the argument principle written here with numpy alone: the phase
of Δ(x + jω) sampled on a uniform grid, bisected until no sample-to-sample turn
exceeds half a radian, and the tail past the frequency
where s·den dominates for good read from numpy's roots of s·den. It shares no
code with the Rust walk (different steps, different tail, different bounds).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hinfpi

Plant = hinfpi.Plant


def reference_count(plant: Plant, kp: float, ki: float, x: float) -> int:
    """Roots of s·den + (kp s + ki)·num·exp(-delay s) with Re s > x (numpy)."""
    a = np.trim_zeros(np.polymul(plant.den, [1.0, 0.0]), "f")
    q = np.trim_zeros(np.polymul(plant.num, [kp, ki]), "f")
    tau, d = plant.delay, len(a) - 1
    m = math.exp(-tau * x)
    poles = np.roots(a)
    zeros = np.roots(q) if len(q) > 1 else np.array([])
    lead_q = abs(q[0]) if len(q) else 0.0
    reach = np.max(np.abs(poles)) + abs(x)

    def ratio(r):  # bound on m|Q|/|P| for |s| >= r > reach (decreasing in r)
        top = lead_q * np.prod(r + np.abs(zeros))
        return m * top / (abs(a[0]) * np.prod(r - np.abs(poles)))

    w_end = 2.0 * reach + 1e-9
    while ratio(w_end) > 0.25:
        w_end *= 1.5

    def f(w):
        s = x + 1j * w
        return np.polyval(a, s) + (np.polyval(q, s) if len(q) else 0.0) * np.exp(-tau * s)

    # Uniform grid, then midpoints inserted wherever a sample-to-sample turn
    # exceeds half a radian, until none does.
    w = np.linspace(0.0, w_end, 20_000)
    for _ in range(80):
        turn = np.abs(np.angle(f(w[1:]) / f(w[:-1])))
        wide = turn >= 0.5
        if not wide.any():
            break
        w = np.sort(np.concatenate([w, 0.5 * (w[:-1][wide] + w[1:][wide])]))
    else:
        raise AssertionError("reference grid does not resolve the phase")
    phase = np.unwrap(np.angle(f(w)))
    s_end = x + 1j * w_end
    tail = np.sum(np.pi / 2 - np.angle(s_end - poles)) - np.angle(
        1 + (np.polyval(q, s_end) if len(q) else 0.0) * np.exp(-tau * s_end) / np.polyval(a, s_end)
    )
    total = phase[-1] - phase[0] + tail
    count = d / 2 - total / np.pi
    assert abs(count - round(count)) < 1e-6, count
    return int(round(count))


HARD = {
    # FOPDT, L/T from 0.01 to 1000
    "fopdt_0.01": Plant.fopdt(1.0, 100.0, 1.0),
    "fopdt_1": Plant.fopdt(2.0, 1.0, 1.0),
    "fopdt_100": Plant.fopdt(1.0, 0.01, 1.0),
    "fopdt_1000": Plant.fopdt(0.5, 1e-3, 1.0),
    # a delay beside a lag 20 and 500 times faster
    "lag_20x": Plant([1.0], [0.05, 1.0], 1.0),
    "lag_500x": Plant([1.0], [0.002, 1.0], 1.0),
    # slow and fast lags together with a delay
    "slow_fast": Plant([1.0], np.polymul([100.0, 1.0], [0.01, 1.0]), 2.0),
    "cstr_sensor": Plant([1.308], np.polymul([84.3471, 19.756, 1.0], [0.1, 1.0]), 4.896),
    # an integrator with a fast lag and a delay
    "integrator_fast": Plant([1.0], np.polymul([1.0, 0.0], [0.01, 1.0]), 1.0),
    # non-minimum phase with a fast lag and a delay
    "nmp_fast": Plant([-2.0, 1.0], np.polymul([5.0, 1.0], [0.02, 1.0]), 1.0),
    # an unstable pole with a delay (and a fast lag)
    "unstable": Plant([1.0], np.polymul([1.0, -1.0], [0.05, 1.0]), 0.5),
    # lags 1e5 and 1e6 times faster than the delay (the stability region came
    # out empty: its boundary started at 1e-7 of the fast lag's frequency)
    "stiff_1e5": Plant([1.0], np.polymul([1e-5, 1.0], [3.0, 1.0]), 1.0),
    "stiff_1e6": Plant([1.0], np.polymul([1e-6, 1.0], [3.0, 1.0]), 1.0),
}


def _points(plant: Plant, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    kp0, kp1, ki0, ki1 = hinfpi.region(plant, 0.0).window
    rng = np.random.default_rng(seed)
    return rng.uniform(kp0, kp1, n), rng.uniform(ki0, ki1, n)


@pytest.mark.parametrize("name", sorted(HARD))
def test_abscissa_is_certified_by_an_independent_count(name):
    plant = HARD[name]
    kp, ki = _points(plant, 12, 1)
    alpha = hinfpi.abscissa(plant, kp, ki)
    assert np.all(np.isfinite(alpha)), alpha
    for p, i, a in zip(kp, ki, alpha, strict=True):
        delta = 1e-6 * (1.0 + abs(a))
        assert reference_count(plant, p, i, a + delta) == 0, (p, i, a)
        assert reference_count(plant, p, i, a - delta) >= 1, (p, i, a)


@pytest.mark.parametrize("name", sorted(HARD))
def test_contains_agrees_with_an_independent_count(name):
    plant = HARD[name]
    kp, ki = _points(plant, 25, 2)
    for sigma in (0.0, 0.3 * hinfpi.max_decay(plant).sigma):
        got = hinfpi.contains(plant, kp, ki, sigma=sigma)
        for p, i, g in zip(kp, ki, got, strict=True):
            lo = reference_count(plant, p, i, -sigma - 1e-5)
            hi = reference_count(plant, p, i, -sigma + 1e-5)
            if lo == hi:  # clear of the boundary
                assert g == (lo == 0), (p, i, sigma)


@pytest.mark.parametrize("name", sorted(HARD))
def test_region_is_not_empty_and_its_cells_are_stable(name):
    plant = HARD[name]
    reg = hinfpi.region(plant, 0.0)
    assert not reg.empty
    for poly in reg.polygons:
        c = np.asarray(poly).mean(axis=0)
        if reg.contains(c[0], c[1]):
            assert reference_count(plant, c[0], c[1], 0.0) == 0


@pytest.mark.parametrize("name", ["fopdt_100", "lag_500x", "cstr_sensor", "unstable"])
def test_shuffled_arrays_give_the_answers_of_single_points(name):
    plant = HARD[name]
    kp0, kp1, ki0, ki1 = hinfpi.region(plant, 0.0).window
    gp, gi = np.meshgrid(np.linspace(kp0, kp1, 40), np.linspace(ki0, ki1, 30))
    gp, gi = gp.ravel(), gi.ravel()
    order = np.random.default_rng(5).permutation(gp.size)
    grid = hinfpi.abscissa(plant, gp, gi)
    shuffled = hinfpi.abscissa(plant, gp[order], gi[order])
    np.testing.assert_allclose(shuffled, grid[order], rtol=1e-7, atol=1e-9)
    for k in order[:40]:
        np.testing.assert_allclose(hinfpi.abscissa(plant, gp[k], gi[k]), grid[k], rtol=1e-7)
    inside = hinfpi.contains(plant, gp, gi)
    np.testing.assert_array_equal(hinfpi.contains(plant, gp[order], gi[order]), inside[order])


def test_fopdt_stabilising_range_holds_up_to_l_over_t_1000():
    # kp in (-1/k, kp_max), kp_max = (T/L a1 sin a1 - cos a1)/k, a1 in (pi/2, pi)
    # solving tan a = -(T/L) a (Silva, Datta and Bhattacharyya).
    from scipy.optimize import brentq

    for ratio in (1.0, 10.0, 100.0, 1000.0):
        k, L = 1.5, 2.0
        T = L / ratio
        a1 = brentq(lambda a, r=T / L: np.tan(a) + r * a, np.pi / 2 + 1e-12, np.pi - 1e-12)
        kp_max = (T / L * a1 * np.sin(a1) - np.cos(a1)) / k
        reg = hinfpi.region(Plant.fopdt(k, T, L), 0.0)
        assert not reg.empty
        kp0, kp1, _, _ = reg.bounds
        span = kp_max + 1 / k
        assert abs(kp0 + 1 / k) < 5e-3 * span, (ratio, kp0)
        assert abs(kp1 - kp_max) < 5e-3 * span, (ratio, kp1, kp_max)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    t_slow=st.floats(0.5, 50.0),
    t_fast=st.floats(1e-3, 0.5),
    delay=st.floats(0.05, 5.0),
    # Gains of 1e-313 overflow the reference's companion matrix, not the package.
    kp=st.floats(-0.9, 3.0).filter(lambda v: v == 0 or abs(v) > 1e-12),
    ki=st.floats(-0.1, 1.0).filter(lambda v: v == 0 or abs(v) > 1e-12),
)
def test_property_abscissa_certified(t_slow, t_fast, delay, kp, ki):
    plant = Plant([1.0], np.polymul([t_slow, 1.0], [t_fast, 1.0]), delay)
    a = float(hinfpi.abscissa(plant, kp, ki))
    assert math.isfinite(a)
    delta = 1e-6 * (1.0 + abs(a))
    assert reference_count(plant, kp, ki, a + delta) == 0
    assert reference_count(plant, kp, ki, a - delta) >= 1


# Every reproducer of the truth issue.


def test_a_stiff_lag_leaves_the_region_of_the_plant_without_it():
    # As the lag's time constant goes to 0 the plant tends to the FOPDT
    # e^{-s}/(3s + 1): so do its stability region and the D-region of σ.
    fopdt = Plant.fopdt(1.0, 3.0, 1.0)
    for sigma in (0.0, 0.26):
        want = np.array(hinfpi.region(fopdt, sigma).bounds)
        for tf in (1e-5, 1e-6):
            plant = Plant([1.0], np.polymul([tf, 1.0], [3.0, 1.0]), 1.0)
            got = np.array(hinfpi.region(plant, sigma).bounds)
            span = np.repeat(want[1::2] - want[::2], 2)
            assert np.all(np.abs(got - want) <= 1e-3 * span), (tf, sigma, got, want)


def test_fast_lag_beside_a_delay():
    p = Plant([1.0], [0.05, 1.0], 1.0)
    assert not hinfpi.region(p, 0.0).empty
    assert abs(float(hinfpi.abscissa(p, 0.732, 0.268)) + 0.171) < 1e-3


def test_cstr_with_a_sensor_lag():
    p = HARD["cstr_sensor"]
    assert abs(float(hinfpi.abscissa(p, 0.3, 0.02)) + 0.0362) < 1e-4
    assert not hinfpi.region(p, math.log(50) / 90).empty
    m = hinfpi.margins(p, 0.3, 0.02)
    assert math.isfinite(m.ms) and m.ms > 1.0


def test_warm_starts_do_not_lose_a_root():
    p = Plant([1.0], np.polymul([1, 1], [0.2, 1]), 1e-4)
    kp = [-498.435875690627, 13175.13456494728]
    ki = [-1779.9838677592663, 7275.378214984071]
    a = hinfpi.abscissa(p, kp, ki)
    assert a[1] == pytest.approx(float(hinfpi.abscissa(p, kp[1], ki[1])), rel=1e-9)
    assert a[1] > 0.5
    assert not hinfpi.contains(p, kp, ki).any()
    assert reference_count(p, kp[1], ki[1], 0.0) == 2


@pytest.mark.parametrize("delay", [0.0, 1.0])
def test_double_root_at_the_origin_is_not_stable(delay):
    p = Plant([1.0], [1.0, 0.0], delay)
    assert not hinfpi.contains(p, 0.0, 0.0)
    assert abs(float(hinfpi.abscissa(p, 0.0, 0.0))) < 1e-6
    assert math.isinf(float(hinfpi.sensitivity_peak(p, 0.0, 0.0)[0]))


def test_roots_beyond_doubles_are_uncertified_not_minus_infinity():
    # s·(1e-308 s + 1) + (s + 1)·1e308: a root near -1, the other near -1e616.
    p = Plant([1e308], [1e-308, 1.0])
    with pytest.warns(hinfpi.errors.UncertifiedWarning):
        a = float(hinfpi.abscissa(p, 1.0, 1.0))
    assert math.isnan(a)


def test_huge_gains_agree_between_sweep_contains_and_abscissa():
    p = hinfpi.examples.cstr()
    kp, ki = np.array([1e15, 2e15]), np.array([0.1, 0.2])
    a = hinfpi.abscissa(p, kp, ki)
    assert np.all(a > 1.0)  # e^{-4.896 s}·1.3e15: roots far right
    assert not hinfpi.contains(p, kp, ki).any()
    sw = hinfpi.sweep(p, kp, ki)
    assert not sw.admissible.any()
    assert np.all(np.isinf(sw.J))


@pytest.mark.parametrize("k", [1e-250, 1e-170, 1e-161, 1e155, 1e200, 1e299, 1e300])
def test_extreme_gains_keep_j_and_g(k):
    # J(kp, ki) of k·G is J(k·kp, k·ki) of G: checked against a dense grid of
    # |S| of the unscaled loop. The sweep's row form squares |G|, which left
    # doubles at 1e155 and 1e-161 (J 1.07 for 56, hostile finding); G itself
    # came out NaN (1e299/(s+1) at 1e11 rad/s: a hang) or 0 (1/(s+1) at
    # 1e160 rad/s), where the complex quotient squared the denominator.
    w = np.geomspace(1e-4, 1e3, 200_001)
    g = np.exp(-1j * w) / (1j * w + 1.0)
    kp, ki = np.array([0.5, 1.0, 1.5]), np.array([0.2, 0.4])
    want = [[np.max(1 / np.abs(1 + (p + i / (1j * w)) * g)) for p in kp] for i in ki]
    sw = hinfpi.sweep(Plant([k], [1.0, 1.0], 1.0), kp / k, ki / k)
    np.testing.assert_allclose(sw.J, want, rtol=1e-7)
    # Without the delay the default grid reaches 1e9 rad/s, where G' of
    # 1e300/(s + 1) left doubles (J 1.22 for 1.56).
    # (|S| tends to 1 as w grows: the sup over an unbounded band is at least 1.)
    g = 1.0 / (1j * w + 1.0)
    kp, ki = np.array([0.05, 0.26]), np.array([1.386, 1.5])
    want = [[max(1.0, np.max(1 / np.abs(1 + (p + i / (1j * w)) * g))) for p in kp] for i in ki]
    sw = hinfpi.sweep(Plant([k], [1.0, 1.0], 0.0), kp / k, ki / k)
    np.testing.assert_allclose(sw.J, want, rtol=1e-7)
    for x in (1e11, 1e160):
        got = complex(Plant([k], [1.0, 1.0], 0.0).freqresp([x])[0])
        exact = k / (1j * x + 1.0) if abs(k / x) < 1e300 else None
        if exact is not None and np.isfinite(exact):
            assert got == pytest.approx(exact, rel=1e-12)


def test_p_controller_is_not_the_pi_boundary():
    # ki = 0: den + kp·num·e^{-τs}. For e^{-s}/s it is stable for 0 < kp < π/2, where
    # Ms = max |1 + kp e^{-jω}/(jω)|^{-1}, evaluated here on a dense grid.
    p = Plant([1.0], [1.0, 0.0], 1.0)
    w = np.linspace(1e-3, 50.0, 400_001)
    for kp in (0.3, 1.0):
        ms = np.max(1.0 / np.abs(1.0 + kp * np.exp(-1j * w) / (1j * w)))
        got = float(hinfpi.sensitivity_peak(p, kp, 0.0)[0])
        assert got == pytest.approx(ms, rel=1e-6)
    assert math.isinf(float(hinfpi.sensitivity_peak(p, 1.6, 0.0)[0]))


def test_stiff_default_horizon_names_the_plant():
    with pytest.raises(hinfpi.errors.ArgumentError, match="^plant: the default horizon"):
        hinfpi.step_response(Plant([1.0], [1e-6, 1.0], 1.0), 1.0, 0.5)


@pytest.mark.parametrize("plant", [Plant.fopdt(1.0, 10.0, 2.0), hinfpi.examples.cstr()])
def test_region_is_empty_exactly_beyond_max_decay(plant):
    best = hinfpi.max_decay(plant)
    assert best.attained
    assert not hinfpi.region(plant, 0.97 * best.sigma).empty
    assert hinfpi.contains(plant, best.kp, best.ki, sigma=0.999 * best.sigma)
    for sigma in (1.001 * best.sigma, 30.0, 1e300):
        assert hinfpi.region(plant, sigma).empty


def test_large_delays_get_their_closed_form_region():
    # L = 1e5 and 1e6 time units, L/T = 1, 10 and 1e4: kp in (-1/k, kp_max). At
    # L/T = 1e4 the boundary has thousands of branches in the window (this used
    # to take minutes).
    from scipy.optimize import brentq

    for T, L in ((1e5, 1e5), (1e5, 1e6), (10.0, 1e5), (100.0, 1e6)):
        a1 = brentq(lambda a, r=T / L: np.tan(a) + r * a, np.pi / 2 + 1e-12, np.pi - 1e-12)
        kp_max = T / L * a1 * np.sin(a1) - np.cos(a1)
        kp0, kp1, _, _ = hinfpi.region(Plant.fopdt(1.0, T, L), 0.0).bounds
        assert abs(kp0 + 1.0) < 5e-3 * (kp_max + 1.0)
        assert abs(kp1 - kp_max) < 5e-3 * (kp_max + 1.0)


@pytest.mark.parametrize("delay", [0.0, 0.1, 1.0])
def test_triple_integrator_answers(delay):
    # Used to hang: nalgebra's Schur iteration on the nilpotent companion of s^3.
    p = Plant([1.0], [1.0, 0.0, 0.0, 0.0], delay)
    a = float(hinfpi.abscissa(p, 1.0, 0.1))
    assert not hinfpi.contains(p, 1.0, 0.1)
    assert reference_count(p, 1.0, 0.1, a + 1e-6 * (1 + abs(a))) == 0
    assert reference_count(p, 1.0, 0.1, a - 1e-6 * (1 + abs(a))) >= 1
    if delay == 0.0:
        assert a == pytest.approx(np.roots([1.0, 0.0, 0.0, 1.0, 0.1]).real.max(), rel=1e-9)


def test_sweep_does_not_trust_an_abscissa_beyond_its_certificate():
    # A root cluster: the abscissa is certified only to ~1e-2 here (the
    # plant's scale is 100); the sweep used to call the point admissible
    # while two roots lie right of -1.98 (the independent count says so).
    p = hinfpi.Plant.fopdt(1.0, 0.01, 1.0)
    kp, ki = 0.13536252781047953, 0.5359820285607988
    assert reference_count(p, kp, ki, -1.98) >= 1
    sw = hinfpi.sweep(p, [kp, kp + 1e-9], [ki, ki + 1e-9], sigma=1.98)
    assert not sw.admissible[0, 0]
    assert not hinfpi.contains(p, kp, ki, sigma=1.98)
