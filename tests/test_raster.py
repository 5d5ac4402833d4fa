"""Large arrays of an exact-delay (or sector) loop are judged by the cells of the
D-decomposition, row by row, with root counts only near boundary crossings. The verdicts
must equal a count at every point (small calls, below the threshold, count each point),
and numpy's roots of a high-order Padé model wherever the abscissa is clear of the line."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hinfpi
from hinfpi._native import PARALLEL_THRESHOLD

from conftest import DELAYED, RATIONAL, numpy_roots

N = 90  # 8100 points: above the threshold, so the cells decide
assert N * N > PARALLEL_THRESHOLD


def pointwise(plant, kp, ki, **spec):
    """The certified count at every point: calls below the threshold count each one."""
    kp, ki = np.ravel(kp), np.ravel(ki)
    step = PARALLEL_THRESHOLD - 1
    parts = [
        hinfpi.contains(plant, kp[s : s + step], ki[s : s + step], **spec)
        for s in range(0, len(kp), step)
    ]
    return np.concatenate(parts)


def grid(plant, sigma, pad=0.3):
    reg = hinfpi.region(plant, sigma)
    kp0, kp1, ki0, ki1 = reg.window
    w, h = kp1 - kp0, ki1 - ki0
    kp = np.linspace(kp0 - pad * w, kp1 + pad * w, N)
    ki = np.linspace(ki0 - pad * h, ki1 + pad * h, N)
    return np.meshgrid(kp, ki)


def pade_abscissa(plant, kp, ki, order=10):
    model = plant.approximate(hinfpi.Pade(order))
    return np.array([numpy_roots(model, p, i).real.max() for p, i in zip(kp, ki, strict=True)])


CASES = [
    ("cstr", 0.0),
    ("cstr", 0.03),
    ("fopdt", 0.2),
    ("integrating", 0.0),
    ("unstable_fopdt", 0.0),
]


@pytest.mark.parametrize("name,sigma", CASES)
def test_cells_equal_the_count_at_every_point(name, sigma):
    plant = DELAYED[name]
    gp, gi = grid(plant, sigma)
    mask = hinfpi.contains(plant, gp, gi, sigma=sigma)
    assert 0.05 < mask.mean() < 0.95, "the grid shows the boundary"
    np.testing.assert_array_equal(mask.ravel(), pointwise(plant, gp, gi, sigma=sigma))
    # Shuffled, the same verdicts.
    perm = np.random.default_rng(1).permutation(gp.size)
    shuffled = hinfpi.contains(plant, gp.ravel()[perm], gi.ravel()[perm], sigma=sigma)
    np.testing.assert_array_equal(shuffled, mask.ravel()[perm])


@pytest.mark.parametrize("name,sigma", CASES)
def test_cells_agree_with_numpy_pade_roots(name, sigma):
    plant = DELAYED[name]
    gp, gi = grid(plant, sigma)
    mask = hinfpi.contains(plant, gp, gi, sigma=sigma).ravel()
    pick = np.random.default_rng(2).choice(gp.size, 400, replace=False)
    a = pade_abscissa(plant, gp.ravel()[pick], gi.ravel()[pick])
    clear = np.abs(a + sigma) > 1e-3
    assert clear.sum() > 300
    np.testing.assert_array_equal(mask[pick][clear], (a < -sigma)[clear])


@pytest.mark.parametrize("sigma,zeta", [(0.0, 0.4), (0.1, 0.3)])
def test_sector_cells_equal_the_roots(sigma, zeta):
    plant = RATIONAL["rhp_zero"]
    gp, gi = grid(plant, sigma)
    mask = hinfpi.contains(plant, gp, gi, sigma=sigma, zeta=zeta).ravel()
    np.testing.assert_array_equal(mask, pointwise(plant, gp, gi, sigma=sigma, zeta=zeta))
    assert mask.any()


@pytest.mark.parametrize("name,sigma", [("cstr", 0.03), ("unstable_fopdt", 0.0)])
def test_sweep_masks_equal_the_counts(name, sigma):
    plant = DELAYED[name]
    gp, gi = grid(plant, sigma)
    s = hinfpi.sweep(plant, gp[0], gi[:, 0], sigma=sigma)
    np.testing.assert_array_equal(s.admissible.ravel(), pointwise(plant, gp, gi, sigma=sigma))
    # J is finite exactly where the loop is stable.
    stable = pointwise(plant, gp, gi).reshape(gp.shape)
    np.testing.assert_array_equal(np.isfinite(s.J), stable)
    # The abscissa, computed when asked, is the certified one.
    np.testing.assert_allclose(s.abscissa, hinfpi.abscissa(plant, gp, gi), atol=1e-10)


def test_a_single_row_and_a_single_column():
    plant = DELAYED["cstr"]
    kp = np.linspace(-0.5, 3.0, 5000)
    for ki in (0.02, 0.0):
        np.testing.assert_array_equal(
            hinfpi.contains(plant, kp, ki), pointwise(plant, kp, np.full_like(kp, ki))
        )
    ki = np.linspace(-0.05, 0.2, 5000)
    np.testing.assert_array_equal(
        hinfpi.contains(plant, 0.5, ki), pointwise(plant, np.full_like(ki, 0.5), ki)
    )


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    k=st.floats(-3.0, 3.0).filter(lambda x: abs(x) > 0.1),
    tau=st.floats(0.1, 20.0),
    zeta=st.floats(0.05, 2.0),
    delay=st.floats(0.05, 10.0),
    frac=st.floats(0.0, 0.9),
)
def test_random_second_order_plants(k, tau, zeta, delay, frac):
    plant = hinfpi.Plant([k], [tau * tau, 2 * zeta * tau, 1.0], delay)
    reach = hinfpi.max_decay(plant)
    sigma = frac * reach.sigma if reach.attained else 0.0
    gp, gi = grid(plant, sigma, pad=0.5)
    kp, ki = np.linspace(gp[0, 0], gp[0, -1], 70), np.linspace(gi[0, 0], gi[-1, 0], 70)
    gp, gi = np.meshgrid(kp, ki)
    mask = hinfpi.contains(plant, gp, gi, sigma=sigma).ravel()
    np.testing.assert_array_equal(mask, pointwise(plant, gp, gi, sigma=sigma))


@pytest.mark.parametrize("sigma", [1e-310, 1e-300, 1e-12])
def test_a_tiny_sigma_is_not_a_crash(sigma):
    # The real-root line is then all but horizontal: its crossings of a row overflow.
    plant = hinfpi.Plant([1.0], [1.0, 2.0, 1.0], 1.0)
    gp, gi = grid(plant, 0.0)
    mask = hinfpi.contains(plant, gp, gi, sigma=sigma).ravel()
    np.testing.assert_array_equal(mask, pointwise(plant, gp, gi, sigma=sigma))


def test_time_sweep_stability_equals_the_counts():
    # time_sweep judges many controllers' stability by the same cells.
    plant = DELAYED["cstr"]
    gp, gi = grid(plant, 0.0, pad=0.2)
    kp = np.linspace(gp[0, 0], gp[0, -1], 70)  # 4900 controllers: above the threshold
    ki = np.linspace(gi[0, 0], gi[-1, 0], 70)
    ts = hinfpi.time_sweep(plant, kp, ki, t=60.0)
    gp, gi = np.meshgrid(kp, ki)
    np.testing.assert_array_equal(ts.stable.ravel(), pointwise(plant, gp, gi))
    assert 0.2 < ts.stable.mean() < 0.9


@pytest.mark.parametrize("name", sorted(RATIONAL))
@pytest.mark.parametrize("sigma", [0.0, 0.1])
def test_rational_sweep_masks_equal_routh(name, sigma):
    # Large grids of rational loops are settled by the cells too; Routh at every
    # point (and numpy's roots, away from the line) is the reference.
    plant = RATIONAL[name]
    gp, gi = grid(plant, sigma)
    s = hinfpi.sweep(plant, gp[0], gi[:, 0], sigma=sigma)
    np.testing.assert_array_equal(s.admissible.ravel(), pointwise(plant, gp, gi, sigma=sigma))
    np.testing.assert_array_equal(np.isfinite(s.J).ravel(), pointwise(plant, gp, gi))
    pick = np.random.default_rng(4).choice(gp.size, 300, replace=False)
    pts = zip(gp.flat[pick], gi.flat[pick], strict=True)
    a = np.array([numpy_roots(plant, p, i).real.max() for p, i in pts])
    clear = np.abs(a + sigma) > 1e-6
    np.testing.assert_array_equal(s.admissible.flat[pick][clear], (a < -sigma)[clear])


def _near_edge(eps, zeta=None, delay=0.0):
    """A lightly damped zero pair eps inside the D-region's edge at |s| = 1, and a pole
    pair 2 eps from it: X = -s/G swings through infinity and back within ~eps of t = 1,
    between any two samples of an even grid (hostile finding)."""
    if zeta is None:
        edge, inward = 1j, -1.0
    else:
        edge = -zeta + 1j * np.sqrt(1 - zeta**2)
        inward = edge * 1j
    zero = edge + eps * inward
    pole = edge + (eps + 2 * eps * np.exp(1.833j)) * inward
    num = np.poly([zero, np.conj(zero)]).real
    den = np.polymul(np.poly([pole, np.conj(pole)]).real, [1, 2, 1])
    return hinfpi.Plant(num, den, delay)


@pytest.mark.parametrize(
    "eps,zeta,delay", [(1e-6, None, 0.1), (1e-8, 0.3, 0.0), (1e-9, None, 0.0), (1e-4, None, 1.0)]
)
def test_a_boundary_swing_between_samples_is_seen(eps, zeta, delay):
    plant = _near_edge(eps, zeta, delay)
    w = hinfpi.region(plant, zeta=zeta).window
    c, h = ((w[0] + w[1]) / 2, (w[2] + w[3]) / 2), (w[1] - w[0], w[3] - w[2])
    kp = np.linspace(c[0] - h[0], c[0] + h[0], 150)
    ki = np.linspace(c[1] - h[1], c[1] + h[1], 150)
    gp, gi = np.meshgrid(kp, ki)
    mask = hinfpi.contains(plant, gp, gi, zeta=zeta).ravel()
    np.testing.assert_array_equal(mask, pointwise(plant, gp, gi, zeta=zeta))


@pytest.mark.parametrize("span", [2.47e-320, 5e-324, 1e-300])
def test_a_subnormal_window_falls_back(span):
    # A window near rounding cannot be sampled to a fraction of itself: it hung.
    plant = hinfpi.Plant([1.0], [1.0, 1.0], 1.0)
    kp = np.linspace(0.0, span, 5000)
    np.testing.assert_array_equal(
        hinfpi.contains(plant, kp, kp.copy()), pointwise(plant, kp, kp.copy())
    )
