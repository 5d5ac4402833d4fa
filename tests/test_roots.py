import warnings

import control
import numpy as np
import pytest

import hinfpi
from hinfpi.errors import UncertifiedWarning

from conftest import DELAYED, delta, numpy_roots

RNG = np.random.default_rng(11)


def test_abscissa_matches_numpy_roots(rational):
    reg = hinfpi.region(rational, 0.0)
    kp0, kp1, ki0, ki1 = reg.window
    kp = RNG.uniform(kp0, kp1, (20, 15))
    ki = RNG.uniform(ki0, ki1, (20, 15))
    got = hinfpi.abscissa(rational, kp, ki)
    assert got.shape == (20, 15)
    ref = np.array(
        [
            [numpy_roots(rational, p, i).real.max() for p, i in zip(rp, ri, strict=True)]
            for rp, ri in zip(kp, ki, strict=True)
        ]
    )
    np.testing.assert_allclose(got, ref, atol=1e-9, rtol=1e-9)


def _newton_rightmost(plant, kp, ki, order=14):
    """Independent reference: roots of python-control's Padé model of the loop, each
    refined by Newton on the exact quasi-polynomial (derivative by finite differences
    of numpy's polyval), and the rightmost kept."""
    pn, pd = control.pade(plant.delay, order)
    char = np.polyadd(
        np.polymul(np.polymul(plant.den, [1.0, 0.0]), pd),
        np.polymul(np.polymul(plant.num, [kp, ki]), pn),
    )
    best = -np.inf
    for s in np.roots(char):
        if abs(s) * plant.delay > order:
            continue
        for _ in range(50):
            h = 1e-7 * (1 + abs(s))
            d = (delta(plant, s + h, kp, ki) - delta(plant, s - h, kp, ki)) / (2 * h)
            step = delta(plant, s, kp, ki) / d
            s -= step
            if abs(step) < 1e-14 * (1 + abs(s)):
                break
        best = max(best, s.real)
    return best


@pytest.mark.parametrize("name", sorted(DELAYED))
def test_exact_delay_abscissa_matches_newton_refined_roots(name):
    plant = DELAYED[name]
    reg = hinfpi.region(plant, 0.0)
    kp0, kp1, ki0, ki1 = reg.window
    kp = RNG.uniform(kp0, kp1, 25)
    ki = RNG.uniform(ki0, ki1, 25)
    got = hinfpi.abscissa(plant, kp, ki)
    ref = np.array([_newton_rightmost(plant, p, i) for p, i in zip(kp, ki, strict=True)])
    np.testing.assert_allclose(got, ref, atol=1e-8)


def test_exact_delay_abscissa_is_not_the_pade_one():
    plant = hinfpi.examples.cstr()
    approx = plant.approximate(hinfpi.Pade(1))
    a, b = hinfpi.abscissa(plant, 3.0, 0.2), hinfpi.abscissa(approx, 3.0, 0.2)
    assert abs(a - b) > 1e-3


def test_max_decay_closed_form():
    # 1/(s+1)^2: s^3 + 2 s^2 + (1+kp) s + ki has root sum -2, so the abscissa is at least
    # -2/3; it is reached wherever all three roots have Re s = -2/3, i.e. on
    # (s + 2/3)((s + 2/3)^2 + b^2): kp = 1/3 + b^2, ki = (2/3)(4/9 + b^2).
    best = hinfpi.max_decay(hinfpi.Plant([1.0], [1.0, 2.0, 1.0]))
    assert best.attained
    assert best.sigma == pytest.approx(2 / 3, abs=2e-4)
    b2 = best.kp - 1 / 3
    assert b2 >= -1e-6
    assert best.ki == pytest.approx(2 / 3 * (4 / 9 + b2), rel=1e-3)


def test_max_decay_bounds_the_region():
    plant = hinfpi.examples.cstr()
    best = hinfpi.max_decay(plant)
    assert hinfpi.abscissa(plant, best.kp, best.ki) == pytest.approx(-best.sigma)
    assert not hinfpi.region(plant, 0.98 * best.sigma).empty
    assert hinfpi.region(plant, 1.02 * best.sigma).empty
    # No point of a dense grid does better (independent: Newton-refined roots).
    kp = np.linspace(0.1, 0.6, 11)
    ki = np.linspace(0.01, 0.04, 11)
    ref = [_newton_rightmost(plant, p, i) for p in kp for i in ki]
    assert min(ref) >= -best.sigma - 1e-9


def test_max_decay_of_a_rational_plant_against_a_dense_numpy_grid():
    plant = hinfpi.Plant([1.0], np.polymul(np.polymul([1, 1], [2, 1]), [0.5, 1]))
    best = hinfpi.max_decay(plant)
    kp = np.linspace(best.kp - 0.5, best.kp + 0.5, 41)
    ki = np.linspace(max(best.ki - 0.5, 1e-3), best.ki + 0.5, 41)
    ref = min(numpy_roots(plant, p, i).real.max() for p in kp for i in ki)
    assert ref >= -best.sigma - 1e-9
    # Roots coalesce at the optimum: numpy's eigenvalues are good to about eps**(1/3).
    assert numpy_roots(plant, best.kp, best.ki).real.max() == pytest.approx(-best.sigma, abs=1e-6)


def test_abscissa_along_grid_rows_matches_numpy(rational):
    # Rows of a grid are where the core predicts roots from the two previous points.
    reg = hinfpi.region(rational, 0.0)
    kp0, kp1, ki0, ki1 = reg.window
    gp, gi = np.meshgrid(np.linspace(kp0, kp1, 40), np.linspace(ki0, ki1, 12))
    got = hinfpi.abscissa(rational, gp, gi)
    ref = np.vectorize(lambda p, i: numpy_roots(rational, p, i).real.max())(gp, gi)
    np.testing.assert_allclose(got, ref, atol=1e-7, rtol=1e-7)


@pytest.mark.parametrize("scale", [1e-150, 1e-120, 1e-100, 1e100, 1e150, 1e200, 1e300])
def test_extreme_time_scales_are_right_or_uncertified(scale):
    # T = L = scale is the T = L = 1 loop in units of `scale` (ki scaled
    # with it): its abscissa is that loop's over `scale`. Past what doubles
    # hold the counts fail, and the bisection took that as roots right of
    # every line: a positive abscissa for a stable loop (+2.3e-200 for
    # -7.9e-201 at 1e200, 3.5e149 for -7.9e149 at 1e-150).
    ref = float(hinfpi.abscissa(hinfpi.Plant([1.0], [1.0, 1.0], 1.0), 0.5, 0.5)) / scale
    p = hinfpi.Plant([1.0], [scale, 1.0], scale)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = float(hinfpi.abscissa(p, 0.5, 0.5 / scale))
    if np.isnan(a):
        assert any(issubclass(w.category, UncertifiedWarning) for w in caught)
    else:
        assert a == pytest.approx(ref, rel=1e-9)
    if 1e-100 <= scale <= 1e150:
        assert a == pytest.approx(ref, rel=1e-9)


def test_a_point_after_a_huge_gain_is_the_point_alone():
    # A root of 1e100 left by kp = -1e100 was a warm start the polish kept,
    # and the certificate, one-sided to the largest root's scale, passed it:
    # the second point came out 1e100 (hostile finding).
    p = hinfpi.Plant([1.0], [1.0, 1.0])
    got = hinfpi.abscissa(p, [-1e100, 0.5, -1e88, 0.5], [0.0, 0.3, 0.0, 0.3])
    want = numpy_roots(p, 0.5, 0.3).real.max()
    assert got[1] == pytest.approx(want, rel=1e-10)
    assert got[3] == pytest.approx(want, rel=1e-10)


def test_shuffled_points_of_a_spread_plant_keep_their_sign():
    # Poles from 1e-4 to 1e4: a warm start from a distant point lost the
    # small roots, and the one-sided check at 1e4 x 1e-10 x 1e4 passed
    # -0.0049 for an unstable +0.0027 (hostile finding: 37 of 1.44M points).
    den = np.poly([-1e-4, -1e-2, -1.0, -1e2, -1e4])
    p = hinfpi.Plant([1.0], den)
    kp = np.array([1.9, 2.05, 3.175])
    ki = np.array([1.76, 0.135, -0.104])
    got = hinfpi.abscissa(p, kp, ki)
    want = [numpy_roots(p, a, b).real.max() for a, b in zip(kp, ki, strict=True)]
    np.testing.assert_allclose(got, want, rtol=1e-8)
    assert got[2] > 0 and not hinfpi.contains(p, kp[2], ki[2])


def test_extreme_gains_are_right_or_uncertified():
    # s² + (1 + kp) s + ki at kp = 1e300, ki = 1e100: roots -1e300 and, by
    # their product, -ki/(1 + kp) = -1e-200. The loop's values overflowed
    # at a spurious root of 9.2e49, and the residual and Routh tests passed
    # it on infinities (hostile finding).
    p = hinfpi.Plant([1.0], [1.0, 1.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        a = float(hinfpi.abscissa(p, 1e300, 1e100))
    if np.isnan(a):
        assert any(issubclass(w.category, UncertifiedWarning) for w in caught)
    else:
        assert -1e-200 - 1e-10 <= a <= 1e-10
    # ki = 1e100 on a second-order num: the finite roots are num's to 1e-100
    # (-0.178609 ± 0.2136j), the third near -1e100 · 0.218. It came back 0.0
    # (old: 7.6e38); to 1e-10 of the plant's scale (its pole at -73).
    num = [0.2183326740041556, 0.07799236293920934, 0.01692983024899531]
    q = hinfpi.Plant(num, [1.0, 73.7988214031019, 48.44057413310293])
    assert float(hinfpi.abscissa(q, 0.0, 1e100)) == pytest.approx(
        np.roots(num).real.max(), abs=1e-8
    )


def test_response_is_zero_where_the_phase_leaves_doubles():
    # w·delay past 1e308: exp(-jw·delay) is NaN, but |G| = 1e-2464 is 0.
    p = hinfpi.Plant([1.0], np.poly([-1.0] * 8), 2.5)
    np.testing.assert_array_equal(p.freqresp([1e308, 1.7e308]), [0.0, 0.0])
