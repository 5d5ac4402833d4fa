import math

import control
import numpy as np
import pytest

import hinfpi
from hinfpi.errors import ArgumentError

from conftest import dense_j, numpy_roots, numpy_s

LOOPS = [
    # (plant, controllers): ordinary lags, a resonance, an unstable pole, a RHP zero, a
    # Pade model of the CSTR, and controllers close to instability (sharp peaks).
    (hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0])), [(1.0, 0.3), (2.0, 0.8), (3.5, 1.2)]),
    (
        hinfpi.Plant([4.0], np.polymul([1, 0.04, 4], [1, 1])),
        [(0.0, 0.01), (-0.05, 0.02), (-0.1, 0.005)],
    ),
    (hinfpi.Plant([1.0, 2.0], np.polymul([1, -1], [1, 3])), [(3.0, 1.0), (6.0, 4.0)]),
    (hinfpi.Plant([-1.0, 1.0], np.poly([-1.0, -2.0, -3.0])), [(1.0, 1.0), (2.0, 2.5)]),
    (
        hinfpi.examples.cstr().approximate(hinfpi.PadeCascade(2)),
        [(0.5, 0.03), (1.5, 0.1), (2.6, 0.1)],
    ),
]


def _slycot_ms(plant, kp, ki):
    loop = control.tf([kp, ki], [1, 0]) * plant.to_control()
    value, w = control.linfnorm(control.feedback(1, loop), tol=1e-12)
    return value, w


@pytest.mark.parametrize("plant,controllers", LOOPS)
def test_ms_matches_slycot_hamiltonian_norm(plant, controllers):
    kp, ki = np.array(controllers).T
    j, wp = hinfpi.sensitivity_peak(plant, kp, ki)
    for k in range(len(kp)):
        assert numpy_roots(plant, kp[k], ki[k]).real.max() < 0, "test loops must be stable"
        ref, w_ref = _slycot_ms(plant, kp[k], ki[k])
        assert j[k] == pytest.approx(ref, rel=1e-8)
        assert wp[k] == pytest.approx(w_ref, rel=1e-4)


def _dense_ms(plant, kp, ki):
    """Independent: |S| on 400k log-spaced frequencies, its largest sample
    refined by scipy's bounded Brent between its neighbours."""
    from scipy.optimize import minimize_scalar

    w = np.geomspace(1e-7, 1e4, 400_000)

    def s(x):
        return np.abs(1 / (1 + (kp + ki / (1j * x)) * plant.freqresp(x)))

    k = int(np.argmax(s(w)))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]
    res = minimize_scalar(
        lambda x: -s(np.array([x]))[0],
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-12 * hi},
    )
    return max(-res.fun, s(w[k : k + 1])[0])


def test_detuned_loops_peak_in_the_tail():
    # Tiny gains: |L| < 1e-3 wherever its phase passes -180°, where |S|
    # peaks just above 1. The grid ended where |L| fell below 1e-3, and J
    # was 1.0 for slycot's 1.000158797 (kp = 5e-4, ki = 1e-4). (slycot at
    # tol=1e-12 fails on some of these, 1.000000000001 for 1.00053213178:
    # a dense evaluation is the reference, slycot's default tolerance the
    # second.)
    rng = np.random.default_rng(7)
    plants = [hinfpi.Plant([1.0], np.poly([-1.0, -1.0, -1.0])), LOOPS[3][0], LOOPS[1][0]]
    for plant in plants:
        kp = 10.0 ** rng.uniform(-5, -2, 8) * rng.choice([0.0, 1.0], 8)
        ki = 10.0 ** rng.uniform(-6, -3, 8)
        j, _ = hinfpi.sensitivity_peak(plant, kp, ki)
        sw = hinfpi.sweep(plant, np.unique(kp), np.unique(ki))
        for k in range(len(kp)):
            ref = _dense_ms(plant, kp[k], ki[k])
            assert j[k] == pytest.approx(ref, rel=1e-10), (plant, kp[k], ki[k])
            loop = control.tf([kp[k], ki[k]], [1, 0]) * plant.to_control()
            assert j[k] == pytest.approx(control.linfnorm(control.feedback(1, loop))[0], rel=1e-7)
        r, c = np.searchsorted(sw.ki, ki[0]), np.searchsorted(sw.kp, kp[0])
        assert sw.J[r, c] == pytest.approx(j[0], rel=1e-10)


@pytest.mark.parametrize("kp", [1e13, 1e14, 1e15])
def test_huge_gains_peak_past_the_plants_scales(kp):
    # |L| stays above 1e-3 far past 1e6 times the plant's scale, where the
    # probe of the grid's span ended: J was 1 (at w = inf) for 3.16e6 at
    # kp = 1e13 (hostile finding). Reference: |S| densely around the closed
    # loop's resonance sqrt(kp), and slycot.
    plant = hinfpi.Plant([1.0], [1.0, 1.0, 1.0], 0.0)
    ki = 1e-5 * kp
    j, _ = hinfpi.sensitivity_peak(plant, kp, ki)
    s = 1j * np.sqrt(kp) * (1 + np.linspace(-1e-3, 1e-3, 200001))
    dense = np.abs(1 / (1 + (kp + ki / s) / (s * s + s + 1))).max()
    assert j == pytest.approx(dense, rel=1e-9)
    loop = control.tf([kp, ki], [1, 0]) * plant.to_control()
    assert j == pytest.approx(control.linfnorm(control.feedback(1, loop))[0], rel=1e-8)


def _extended_peak(num, den, kp, ki, w0, width):
    """sup |S(jw)| near w0, evaluated in numpy's extended precision (80-bit on
    x86-64) on dense zooms: the reference where a loop sits so near its edge
    that double precision, slycot's included, loses digits."""
    num, den = (np.asarray(c, dtype=np.longdouble) for c in (num, den))
    kp, ki = np.longdouble(kp), np.longdouble(ki)
    lo, hi = np.longdouble(w0) * (1 - width), np.longdouble(w0) * (1 + width)
    for _ in range(12):
        w = np.linspace(lo, hi, 2001, dtype=np.longdouble)
        s = 1j * w.astype(np.clongdouble)
        d = np.polyval(den, s) * s
        m = np.abs(d / (d + (kp * s + ki) * np.polyval(num, s)))
        k = int(np.argmax(m))
        lo, hi = w[max(k - 2, 0)], w[min(k + 2, len(w) - 1)]
    return float(m[k])


@pytest.mark.parametrize("offset", [3e-2, 1e-6])
def test_sharp_peak_is_found(offset):
    # Almost unstable: the stability edge in ki found by bisection on numpy roots, then a
    # controller just inside it: Ms about 450 at 3e-2, 1.4e7 at 1e-6, with a peak about
    # 1e-7 wide. So near the edge slycot's Hamiltonian test is off by 1e-8 (against 50-digit
    # mpmath, 13596400.58170; ours 1.1e-9 off): it is checked to 1e-7 there, and the
    # extended-precision evaluation to 1e-8.
    plant = hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0]))
    kp, lo, hi = 8.0, 0.5, 3.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if numpy_roots(plant, kp, mid).real.max() < 0 else (lo, mid)
    ki = lo - offset
    j, w = hinfpi.sensitivity_peak(plant, kp, ki)
    ref, _ = _slycot_ms(plant, kp, ki)
    assert ref > 100
    assert j == pytest.approx(ref, rel=1e-8 if ref < 1e4 else 1e-7)
    extended = _extended_peak(plant.num, plant.den, kp, ki, float(w), 1e-3)
    assert j == pytest.approx(extended, rel=1e-8)


def _dense(plant, kp, ki, lo, hi, n=400_000):
    """Direct evaluation of |S| on a dense grid, then a dense zoom on the best point."""
    w = np.geomspace(lo, hi, n)
    s = 1 / np.abs(1 + (kp + ki / (1j * w)) * plant.freqresp(w))
    k = int(np.argmax(s))
    w2 = np.linspace(w[max(k - 1, 0)], w[min(k + 1, n - 1)], 200_001)
    s2 = 1 / np.abs(1 + (kp + ki / (1j * w2)) * plant.freqresp(w2))
    return max(s.max(), s2.max()), w2[np.argmax(s2)]


@pytest.mark.parametrize("name", ["cstr", "fopdt", "integrating", "unstable_fopdt"])
def test_exact_delay_j_matches_dense_evaluation(name):
    from conftest import DELAYED

    plant = DELAYED[name]
    reg = hinfpi.region(plant, 0.0)
    rng = np.random.default_rng(3)
    pts = reg.geometry.representative_point()
    kps = [pts.x] + list(rng.uniform(*reg.bounds[:2], 6))
    kis = [pts.y] + list(rng.uniform(*reg.bounds[2:], 6))
    ok = reg.contains(kps, kis)
    assert ok.sum() >= 2
    j, wp = hinfpi.sensitivity_peak(plant, np.array(kps)[ok], np.array(kis)[ok])
    for jj, ww, kp, ki in zip(j, wp, np.array(kps)[ok], np.array(kis)[ok], strict=True):
        ref, w_ref = _dense(plant, kp, ki, 1e-4, 1e2)
        assert jj >= ref * (1 - 1e-12)
        assert jj == pytest.approx(ref, rel=1e-9)
        assert ww == pytest.approx(w_ref, rel=1e-5)


def test_band_limited_j():
    plant = hinfpi.examples.cstr()
    kp, ki = 0.8, 0.04
    ms, w_ms = hinfpi.sensitivity_peak(plant, kp, ki)
    for w1 in (0.3 * w_ms, 0.9 * w_ms, 3 * w_ms):
        j, wp = hinfpi.sensitivity_peak(plant, kp, ki, w1=w1)
        ref, w_ref = _dense(plant, kp, ki, 1e-5, w1)
        assert j == pytest.approx(ref, rel=1e-9)
        assert wp <= w1
    # Below the peak, the sup sits at the band's edge.
    j, wp = hinfpi.sensitivity_peak(plant, kp, ki, w1=0.3 * w_ms)
    assert wp == 0.3 * w_ms and j < ms


def test_unstable_loops_give_inf():
    plant = hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0]))
    kp = np.array([1.0, 15.0, 20.0, 0.5])
    ki = np.array([0.3, 3.0, 1.0, -0.1])
    unstable = np.array(
        [numpy_roots(plant, p, i).real.max() >= 0 for p, i in zip(kp, ki, strict=True)]
    )
    assert unstable.sum() == 3
    j, wp = hinfpi.sensitivity_peak(plant, kp, ki)
    assert np.all(np.isinf(j[unstable])) and np.all(np.isnan(wp[unstable]))
    assert np.all(np.isfinite(j[~unstable]))
    assert np.isinf(hinfpi.sensitivity_peak(hinfpi.examples.cstr(), 4.0, 0.1)[0])


def test_supremum_at_infinity_for_relative_degree_one():
    # (s+3)/((s+1)(s+2)) with a gentle PI: |S| < 1 everywhere and tends to 1.
    plant = hinfpi.Plant([1.0, 3.0], np.poly([-1.0, -2.0]))
    j, wp = hinfpi.sensitivity_peak(plant, 5.0, 1.0)
    ref, _ = _slycot_ms(plant, 5.0, 1.0)
    assert j == pytest.approx(ref, rel=1e-8)
    assert j == pytest.approx(1.0) and math.isinf(wp)


def test_frequency_grid_errors():
    p = hinfpi.examples.cstr()
    with pytest.raises(ArgumentError, match="w1"):
        hinfpi.sensitivity_peak(p, 1.0, 0.05, w1=-1.0)
    with pytest.raises(ArgumentError, match="w"):
        hinfpi.sensitivity_peak(p, 1.0, 0.05, w=[0.1, 0.05, 0.2])
    with pytest.raises(ArgumentError, match="w"):
        hinfpi.sensitivity_peak(p, 1.0, 0.05, w=[-0.1, 0.2])
    with pytest.raises(ArgumentError, match="w1"):
        hinfpi.sensitivity_peak(p, 1.0, 0.05, w1=0.1, w=[0.05, 0.2])
    # (ki/w)^2 beyond doubles: J was NaN.
    with pytest.raises(ArgumentError, match="^w: .*lie in"):
        hinfpi.sensitivity_peak(p, 0.5, 0.3, w=[1e-300, 1e-299])


def test_gains_past_the_core_frequencies_name_the_gains():
    # A PI zero ki/kp = 2e-150 put the default grid's low end at 2e-152 and a
    # gain of 1e98 on 1/(s + 1) its top at 1e101: the errors named w, which
    # was not given. Far below the plant's scales integral action keeps |S|
    # near 0, so the grid starts within the core's range; J against numpy.
    plant = hinfpi.Plant([1.0], [1.0, 2.0, 1.0])
    J, _ = hinfpi.sensitivity_peak(plant, 0.5, 1e-150)
    assert J == pytest.approx(dense_j(plant, 0.5, 1e-150, 1e-8, 1e3), rel=1e-9)
    sw = hinfpi.sweep(plant, [0.4, 0.5], [1e-150, 1e-149])
    for k, p in enumerate((0.4, 0.5)):
        assert sw.J[0, k] == pytest.approx(dense_j(plant, p, 1e-150, 1e-8, 1e3), rel=1e-9)
    with pytest.raises(ArgumentError, match="kp, ki: .*past the 1e\\+100 rad/s"):
        hinfpi.sensitivity_peak(hinfpi.Plant([1.0], [1.0, 1.0]), 1e98, 0.0)


def test_j_is_never_below_a_sample_of_its_own_grid():
    # Coarse grids beside a delay: Brent settled in a local minimum of |1 + L|
    # above the grid point's, and J came out below |S| at one of the grid's
    # frequencies (1.29622 for |S(j0.4)| = 1.33872; hostile finding).
    rng = np.random.default_rng(7)
    cases = [(hinfpi.Plant.fopdt(1.0, 0.5, 5.0), 0.3, 0.05, np.array([0.1, 0.4, 3.0]))]
    for _ in range(60):
        plant = hinfpi.Plant.fopdt(1.0, rng.uniform(0.1, 2.0), rng.uniform(1.0, 20.0))
        w = np.sort(rng.uniform(0.01, 3.0, 3))
        cases.append((plant, rng.uniform(0.05, 0.5), rng.uniform(0.0, 0.1), w))
    for plant, kp, ki, w in cases:
        j, _ = hinfpi.sensitivity_peak(plant, kp, ki, w=w)
        if np.isfinite(j):
            assert j >= numpy_s(plant, kp, ki, w).max() * (1 - 1e-12)


@pytest.mark.parametrize(
    "num, den, delay, kp, ki",
    [
        # The grid's least |1 + L| lay on a shallower dip than one it sampled
        # high: J 50.12 for 61.18, and 1.34506 for 1.34692 (hostile finding).
        ([5.942, 4.768], [1.0, 2.068, 0.3734], 500.0, 0.077069, 7.238e-7),
        ([-3.177, 1.627], [1.0, 2.918, 2.101], 50.0, 0.22129, 5.454e-5),
    ],
)
def test_a_dip_the_grid_samples_high_is_found(num, den, delay, kp, ki):
    plant = hinfpi.Plant(num, den, delay)
    w = hinfpi.frequency_grid(plant, kp, ki)
    j, _ = hinfpi.sensitivity_peak(plant, kp, ki)
    ref = dense_j(plant, kp, ki, w[0], w[-1])
    assert j == pytest.approx(ref, rel=1e-8)


def test_a_given_grid_does_not_step_over_a_resonance():
    # An 8-point grid stepped over a resonance (zeta = 0.0065 beside a delay
    # of 26 s): J 4.91 for 13.19, in sensitivity_peak and in sweep alike.
    den = np.polymul(np.polymul([5.5869, 1.0], [1.8593, 0.017843, 1.0]), [0.12737, 1.0])
    plant = hinfpi.Plant([4.3983e5], den, 26.026)
    kp, ki = -1.3596836575129396e-06, 2.638476218511312e-08
    w = np.geomspace(5.914762821235392e-4, 3.9417493104857777, 8)
    ref = dense_j(plant, kp, ki, w[0], w[-1])
    j, _ = hinfpi.sensitivity_peak(plant, kp, ki, w=w)
    assert j == pytest.approx(ref, rel=1e-8)
    s = hinfpi.sweep(plant, [kp, 0.9999 * kp], [ki, 1.0001 * ki], w=w)
    assert s.J[0, 0] == pytest.approx(ref, rel=1e-8)
    assert set(w) <= set(s.w) and len(s.w) > len(w)


def test_a_given_grid_reaches_the_band_edge():
    # The grid stopped short of w1, where |S| peaks: J = 0.94 for 1.7156.
    plant = hinfpi.Plant.fopdt(1.0, 1.0, 1.0)
    kp, ki, w = 1.12019, 1.47501, [0.56091, 0.80146]
    ref = numpy_s(plant, kp, ki, np.linspace(1e-3, 1.0, 200_001)).max()
    j, wp = hinfpi.sensitivity_peak(plant, kp, ki, w1=1.0, w=w)
    assert j == pytest.approx(ref, rel=1e-9) and wp == 1.0
    s = hinfpi.sweep(plant, [kp, 1.2], [1.4, ki], w1=1.0, w=w)
    assert s.J[1, 0] == pytest.approx(ref, rel=1e-9)


def test_a_huge_gain_does_not_build_a_huge_grid():
    # np.arange over the delay's turns up to a top set by kp = 1e9: 379 GiB
    # asked for before the cut (kp = 1e7: 13 s and 3.9 GB for a 2 x 2 map).
    plant = hinfpi.Plant.fopdt(1.0, 1.0, 1.0)
    w = hinfpi.frequency_grid(plant, [0.0, 1e9], [0.0, 1.0])
    assert len(w) < 30_000
    s = hinfpi.sweep(plant, [0.0, 1e9], [0.0, 1.0])
    j, _ = hinfpi.sensitivity_peak(plant, 0.0, 1.0)
    assert s.J[1, 0] == pytest.approx(float(j), rel=1e-12)


def test_a_coarse_grid_beside_a_delay_still_gives_the_sup():
    plant = hinfpi.Plant.fopdt(1.0, 0.5, 5.0)
    j, _ = hinfpi.sensitivity_peak(plant, 0.3, 0.05, w=[0.1, 0.4, 3.0])
    assert j == pytest.approx(dense_j(plant, 0.3, 0.05, 0.1, 3.0), rel=1e-8)


def test_a_p_loop_peaks_at_zero_frequency():
    # (2s + 1)/(s + 1) under kp = 30: |S| = |s + 1|/|61 s + 31| falls from 1/31
    # at w = 0 to 1/61: the sup is the limit at 0, which a grid starting above
    # 0 only approaches (0.0322569 for 1/31; hostile finding).
    plant = hinfpi.Plant([2.0, 1.0], [1.0, 1.0])
    j, wp = hinfpi.sensitivity_peak(plant, 30.0, 0.0)
    assert j == pytest.approx(1 / 31, rel=1e-12) and wp == 0.0
    # With integral action |S(0)| = 0: the limit plays no part.
    j, wp = hinfpi.sensitivity_peak(plant, 30.0, 1.0)
    assert wp > 0 and j == pytest.approx(numpy_s(plant, 30.0, 1.0, [wp])[0], rel=1e-12)


@pytest.mark.parametrize("case", range(len(LOOPS)))
def test_sweep_peaks_match_slycot_across_a_grid(case):
    # The sweep's refinement (Newton from the vertex of the grid parabola) at grid
    # points all over the stable set, against the Hamiltonian norm.
    plant, controllers = LOOPS[case]
    kp, ki = np.array(controllers).T
    kp_axis = np.linspace(kp.min() - 0.5 * abs(kp.min()) - 0.1, 1.2 * kp.max() + 0.1, 70)
    ki_axis = np.linspace(0.2 * ki.min(), 1.5 * ki.max(), 70)
    s = hinfpi.sweep(plant, kp_axis, ki_axis)
    r, c = np.nonzero(np.isfinite(s.J))
    assert len(r) > 100
    pick = np.random.default_rng(case).choice(len(r), 12, replace=False)
    for k in pick:
        ref, _ = _slycot_ms(plant, kp_axis[c[k]], ki_axis[r[k]])
        assert s.J[r[k], c[k]] == pytest.approx(ref, rel=1e-8)


def test_exact_delay_sweep_peaks_match_dense_evaluation():
    plant = hinfpi.examples.cstr()
    reg = hinfpi.region(plant, 0.0)
    kp0, kp1, ki0, ki1 = reg.window
    kp_axis, ki_axis = np.linspace(kp0, kp1, 80), np.linspace(ki0, ki1, 80)
    s = hinfpi.sweep(plant, kp_axis, ki_axis)
    r, c = np.nonzero(np.isfinite(s.J))
    for k in np.random.default_rng(5).choice(len(r), 6, replace=False):
        ref, _ = _dense(plant, kp_axis[c[k]], ki_axis[r[k]], 1e-4, 1e2)
        assert s.J[r[k], c[k]] >= ref * (1 - 1e-12)
        assert s.J[r[k], c[k]] == pytest.approx(ref, rel=1e-9)
