"""The optimum against a dense grid (the reference) and scipy multistart."""

import numpy as np
import pytest
from scipy.optimize import minimize

import hinfpi
from hinfpi.errors import ArgumentError

PLANTS = {
    "lag": (hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0])), 0.1),
    "dead_time_dominant": (hinfpi.Plant.fopdt(1.0, 1.0, 3.0), 0.05),
    "integrating": (hinfpi.Plant([1.0], [1.0, 0.0], 0.5), 0.1),
    "non_minimum_phase": (hinfpi.Plant([-1.0, 1.0], np.poly([-1.0, -2.0, -3.0])), 0.1),
    "unstable": (hinfpi.Plant([1.0], [1.0, -0.5], 0.3), 0.05),
}


def _dense_best(plant, sigma, n=300):
    reg = hinfpi.region(plant, sigma)
    x0, x1, y0, y1 = reg.bounds
    kp, ki = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    sw = hinfpi.sweep(plant, kp, ki, sigma=sigma)
    return float(np.min(np.where(sw.admissible, sw.J, np.inf))), reg


def _scipy_multistart(plant, sigma, reg, starts=12, seed=0):
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = reg.bounds

    def f(x):
        if not hinfpi.contains(plant, x[0], x[1], sigma=sigma):
            return np.inf
        return float(hinfpi.sensitivity_peak(plant, x[0], x[1])[0])

    best = np.inf
    done = 0
    while done < starts:
        x = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if not np.isfinite(f(x)):
            continue
        done += 1
        best = min(
            best, minimize(f, x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12}).fun
        )
    return best


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_optimum_beats_dense_grid_and_scipy(name):
    plant, sigma = PLANTS[name]
    opt = hinfpi.optimize(plant, sigma=sigma)
    dense, reg = _dense_best(plant, sigma)
    assert hinfpi.contains(plant, opt.kp, opt.ki, sigma=sigma)
    assert opt.J <= dense * (1 + 1e-9)
    assert opt.J <= _scipy_multistart(plant, sigma, reg) * (1 + 1e-9)
    j, _ = hinfpi.sensitivity_peak(plant, opt.kp, opt.ki)
    assert opt.J == pytest.approx(float(j), rel=1e-9)
    cert = opt.certificate
    assert cert["grid_best_J"] >= opt.J and len(cert["runs"]) >= 1
    assert cert["tolerance_gains"] < 1e-6


def test_band_limited_optimum():
    plant = hinfpi.examples.cstr()
    opt = hinfpi.optimize(plant, settling_time=90, w1=0.08)
    assert opt.w_peak <= 0.08
    dense, _ = _dense_best(plant, opt.sigma)
    sw_j = hinfpi.sensitivity_peak(plant, opt.kp, opt.ki, w1=0.08)[0]
    assert opt.J == pytest.approx(float(sw_j), rel=1e-9)


def test_optimize_errors():
    with pytest.raises(ArgumentError, match="sigma"):
        hinfpi.optimize(hinfpi.examples.cstr(), sigma=1.0)
    with pytest.raises(ArgumentError, match="settling_time"):
        hinfpi.optimize(hinfpi.examples.cstr(), sigma=0.1, settling_time=3)


@pytest.mark.parametrize("ms", [1.4, 2.0])
@pytest.mark.parametrize("name", ["lag", "dead_time_dominant"])
def test_max_ki_against_brute_force(name, ms):
    plant, _ = PLANTS[name]
    best = hinfpi.max_ki(plant, ms=ms)
    assert best.achieved_ms <= ms * (1 + 1e-9)
    reg = hinfpi.region(plant)
    x0, x1, y0, y1 = reg.bounds
    ki_axis = np.linspace(max(y0, 0), y1, 250)
    kp, ki = np.meshgrid(np.linspace(x0, x1, 250), ki_axis)
    ok = reg.contains(kp, ki)
    ms_grid = np.full(kp.shape, np.inf)
    ms_grid[ok] = hinfpi.sensitivity_peak(plant, kp[ok], ki[ok])[0]
    brute = ki[ms_grid <= ms].max()
    assert best.ki >= brute * (1 - 1e-9)
    # No better than the grid by more than its ki step (with a margin for the kp step).
    assert best.ki <= brute + 2 * (ki_axis[1] - ki_axis[0])
    assert best.achieved_ms == pytest.approx(ms, rel=1e-6)  # the bound is active


@pytest.mark.parametrize("m", [1.4, 2.0])
def test_iso_j_curves_are_on_the_ellipse_envelope(m):
    # Independent check: on the curve, min over a dense band of |1 + L(jw)| is 1/m, i.e. the
    # point lies on one ellipse |1 + kp G + ki G/jw| = 1/m and outside all the others.
    plant = hinfpi.examples.cstr()
    x0, x1, y0, y1 = hinfpi.region(plant).bounds
    curves = hinfpi.iso_j(plant, m, np.linspace(x0, x1, 100), np.linspace(y0, y1, 100))
    assert curves and sum(len(c) for c in curves) > 30
    w = np.geomspace(1e-4, 10, 200_000)
    g = plant.freqresp(w)
    for c in curves:
        for kp, ki in c[:: max(1, len(c) // 8)]:
            rd = np.abs(1 + (kp + ki / (1j * w)) * g).min()
            assert 1 / rd == pytest.approx(m, rel=1e-6)


@pytest.mark.parametrize("name", ["lag3", "resonant", "rhp_zero"])
@pytest.mark.parametrize("share", [0.0, 0.3])
def test_iso_j_points_have_slycots_norm(name, share):
    # Independent check on rational loops: ||S||inf by slycot's Hamiltonian
    # method at points of the curves, inside the D-region (numpy's roots); at
    # share > 0 the region's edge cuts through the levels' curves.
    import control

    from conftest import RATIONAL, numpy_roots

    plant = RATIONAL[name]
    sigma = share * hinfpi.max_decay(plant).sigma
    x0, x1, y0, y1 = hinfpi.region(plant, sigma).bounds
    kp, ki = np.linspace(x0, x1, 60), np.linspace(y0, y1, 60)
    for m in (1.4, 2.0):
        curves = hinfpi.iso_j(plant, m, kp, ki, sigma=sigma)
        assert sum(len(c) for c in curves) > 20
        pts = np.concatenate(curves)
        for p, i in pts[:: max(1, len(pts) // 6)]:
            assert numpy_roots(plant, p, i).real.max() < -sigma
            loop = control.tf([p, i], [1, 0]) * plant.to_control()
            ms, _ = control.linfnorm(control.feedback(1, loop), tol=1e-12)
            assert ms == pytest.approx(m, rel=1e-8)


def test_iso_j_covers_the_level_up_to_the_region_edge():
    # A dead-time plant whose levels meet the sigma region's edge: every point
    # returned is in the region with J = m (a dense numpy band), and every
    # crossing of m between neighbours of a 4 times finer admissible grid
    # lies within 1.5 coarse steps of a returned point.
    plant = hinfpi.Plant([1.0], [1.0, 0.0], 0.5)
    sigma = 0.2
    x0, x1, y0, y1 = hinfpi.region(plant, sigma).bounds
    kp, ki = np.linspace(x0, x1, 80), np.linspace(y0, y1, 80)
    step = np.array([kp[1] - kp[0], ki[1] - ki[0]])
    fine = hinfpi.sweep(plant, np.linspace(x0, x1, 320), np.linspace(y0, y1, 320), sigma=sigma)
    jf = np.where(fine.admissible, fine.J, np.nan)
    w = np.geomspace(1e-4, 100, 200_000)
    g = plant.freqresp(w)
    for m in (1.3, 1.6, 3.0):
        pts = np.concatenate(hinfpi.iso_j(plant, m, kp, ki, sigma=sigma))
        assert hinfpi.contains(plant, pts[:, 0], pts[:, 1], sigma=sigma).all()
        for p, i in pts[::3]:
            assert 1 / np.abs(1 + (p + i / (1j * w)) * g).min() == pytest.approx(m, rel=1e-7)
        r, c = np.nonzero((jf[:, 1:] - m) * (jf[:, :-1] - m) < 0)
        across = np.column_stack([0.5 * (fine.kp[c] + fine.kp[c + 1]), fine.ki[r]])
        r, c = np.nonzero((jf[1:] - m) * (jf[:-1] - m) < 0)
        along = np.column_stack([fine.kp[c], 0.5 * (fine.ki[r] + fine.ki[r + 1])])
        crossings = np.concatenate([across, along])
        gap = np.abs((crossings[:, None] - pts[None]) / step).max(axis=2).min(axis=1)
        assert len(crossings) > 20 and gap.max() < 1.5


def test_stability_only_is_a_real_controller_not_zero():
    # At sigma = 0 the infimum of J over a stable plant's stability region is
    # J = 1 at kp = ki = 0, which leaves a root at s = 0; the design reads
    # "stability only" as a decay of STABILITY_MARGIN times the fastest reachable.
    from hinfpi.specification import STABILITY_MARGIN

    plant, _ = PLANTS["lag"]
    margin = STABILITY_MARGIN * hinfpi.max_decay(plant).sigma
    opt = hinfpi.optimize(plant)
    assert opt.sigma == pytest.approx(margin, rel=1e-12)
    assert opt.certificate["rule"].startswith("stability with a margin")
    assert hinfpi.contains(plant, opt.kp, opt.ki, sigma=margin)
    assert float(hinfpi.abscissa(plant, opt.kp, opt.ki)) <= -margin * (1 - 1e-6)
    assert not hinfpi.contains(plant, 1e-9, 1e-9, sigma=margin)  # the zero controller is out
    dense, _ = _dense_best(plant, margin)
    assert 1.0 < opt.J <= dense * (1 + 1e-9)
    same = hinfpi.optimize(plant, sigma=0.0)
    assert (same.kp, same.ki, same.J) == (opt.kp, opt.ki, opt.J)
