"""The least J under measured constraints, against dense grids built here and
an independent RK4 simulation of the answer."""

import math

import numpy as np
import pytest
from test_timesweep import control_loop, last_exit, rk4_delay

import hinfpi
from hinfpi.errors import SpecificationError

from conftest import dense_j

CSTR = hinfpi.examples.cstr()


def dense_best(plant, settling_time, overshoot=None, n=120):
    """The least J over a dense grid of the stability region's box among
    stable controllers that meet the measured bounds."""
    x0, x1, y0, y1 = hinfpi.region(plant, 0.0).bounds
    kp, ki = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    sw = hinfpi.sweep(plant, kp, ki)
    ts = hinfpi.time_sweep(plant, kp, ki, max_horizon=10 * settling_time)
    ok = sw.admissible & ts.meets(settling_time, overshoot)
    return float(np.min(np.where(ok, sw.J, np.inf))), ts


def check_answer(plant, opt, settling_time, overshoot=None):
    assert opt.settling_time <= settling_time
    if overshoot is not None:
        assert opt.overshoot <= overshoot
    assert hinfpi.contains(plant, opt.kp, opt.ki)
    j, _ = hinfpi.sensitivity_peak(plant, opt.kp, opt.ki)
    assert opt.J == pytest.approx(float(j), rel=1e-12)
    # The answer's own simulation, independent of the package: RK4 with a
    # delay buffer, to its accuracy (1e-4 of the settling time).
    t, yr, _ = rk4_delay(plant, opt.kp, opt.ki, 3 * settling_time)
    assert last_exit(t, yr, 1.0, 0.02) <= settling_time * (1 + 2e-4)
    if overshoot is not None:
        assert (yr.max() - 1) * 100 <= overshoot + 1e-3


def test_cstr_at_90_s_settles_in_time_and_beats_c1():
    opt = hinfpi.optimize(CSTR, settling_time=90.0)
    check_answer(CSTR, opt, 90.0)
    c1 = hinfpi.catalogue(CSTR, settling_time=90.0, optimum=False).candidates[0]
    assert c1.reference.settling_time <= 90.0 and opt.J < c1.J
    dense, _ = dense_best(CSTR, 90.0)
    assert opt.J <= dense * (1 + 1e-9)
    # The least J wants weaker control: the settling time binds.
    assert opt.active == ("settling_time",)
    cert = opt.certificate
    # Reported as step_response measures it; verified by another scheme.
    assert cert["step_response"]["settling_time"] <= 90.0
    assert cert["step_response"]["settling_time"] == pytest.approx(opt.settling_time, rel=1e-6)
    # Measured over the search's 10 Ts (the own horizon of a near-P answer
    # can be too long to simulate), so to the engine's accuracy.
    own = hinfpi.step_response(CSTR, opt.kp, opt.ki).settling_time
    assert opt.settling_time == pytest.approx(own, rel=1e-9)
    assert max(cert["final_cell"]) < 1e-4


CASES = {
    "fopdt": (hinfpi.Plant.fopdt(1.0, 10.0, 2.0), 40.0, None),
    "lag_dead_time": (hinfpi.Plant([1.0], np.poly([-1.0, -0.5]), 1.0), 25.0, None),
    "fopdt_overshoot": (hinfpi.Plant.fopdt(1.0, 10.0, 2.0), 40.0, 0.3),
    "integrating_overshoot": (hinfpi.Plant([1.0], [1.0, 0.0], 0.5), 10.0, 1.0),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_more_plants_and_an_overshoot_bound(name):
    plant, ts, os_ = CASES[name]
    opt = hinfpi.optimize(plant, settling_time=ts, overshoot=os_)
    check_answer(plant, opt, ts, os_)
    dense, _ = dense_best(plant, ts, os_)
    assert opt.J <= dense * (1 + 1e-9)
    if os_ is not None:
        # Without the bound the optimum overshoots more: the bound costs J.
        free = hinfpi.optimize(plant, settling_time=ts)
        assert free.overshoot > os_ and opt.J > free.J
        assert opt.active


def test_no_controller_settles_that_fast():
    with pytest.raises(SpecificationError, match="^settling_time: no PI settles within 12") as e:
        hinfpi.optimize(CSTR, settling_time=12.0)
    err = e.value
    assert "fastest measured settling time" in str(err) and f"{err.fastest:.4g}" in str(err)
    # The fastest found is the controller's own settling time, and no point
    # of a dense grid settles faster.
    r = hinfpi.step_response(CSTR, err.kp, err.ki)
    assert r.settling_time == pytest.approx(err.fastest, rel=1e-5)
    # (PI controllers only: a P controller settles to an offset.)
    _, ts = dense_best(CSTR, 12.0)
    pi = ts.ki[:, None] > 0
    assert err.fastest <= np.min(np.where(pi, ts.settling_time, np.inf)) * (1 + 1e-6)
    assert isinstance(err, ValueError)


def test_the_catalogue_reports_an_unmeetable_specification():
    # A lightly damped plant with a delay: the sigma rule's region for 18 s is
    # not empty (sigma* = 0.227 > ln(50)/18), yet the fastest PI settles in
    # about 20.6 s as measured.
    plant = hinfpi.Plant([1.0], [1.0, 0.4, 1.0], 0.3)
    cat = hinfpi.catalogue(plant, settling_time=18.0, n=2)
    assert not cat.region.empty
    assert cat.optimum is None and cat.optimum_note.startswith("settling_time: no PI settles")
    assert cat.meeting == () and not cat.best_meets
    assert all(c.reference.settling_time > 18.0 for c in cat.candidates)


def test_sigma_and_a_settling_time_together_require_both():
    sigma = 0.05
    opt = hinfpi.optimize(CSTR, settling_time=90.0, sigma=sigma)
    assert float(hinfpi.abscissa(CSTR, opt.kp, opt.ki)) <= -sigma
    assert opt.settling_time <= 90.0 and opt.sigma == sigma
    alone = hinfpi.optimize(CSTR, settling_time=90.0)
    assert opt.J >= alone.J
    assert math.isfinite(opt.J)


@pytest.mark.parametrize(
    "kwargs,word",
    [
        ({"overshoot": 5.0}, "overshoot: give a settling_time"),
        ({"settling_time": 1e300}, "settling_time: at most"),
        ({"settling_time": 90.0, "overshoot": -1.0}, "overshoot"),
    ],
)
def test_degenerate_specifications_are_refused(kwargs, word):
    # Alone, an overshoot bound or a huge settling time is met best by the
    # zero controller (J -> 1, never settling): refused before any work.
    with pytest.raises(hinfpi.errors.ArgumentError, match=word):
        hinfpi.optimize(CSTR, **kwargs)


def test_no_overshoot_means_none_even_after_the_horizon():
    # A late bump of 0.01 % after the simulated horizon used to pass as 0.
    plant = hinfpi.Plant.fopdt(1.0, 1.0, 1.0)
    opt = hinfpi.optimize(plant, settling_time=6.0, overshoot=0.0)
    t, yr, _ = rk4_delay(plant, opt.kp, opt.ki, 60.0, per_delay=50)
    assert yr.max() <= 1.0 + 1e-9
    assert last_exit(t, yr, 1.0, 0.02) <= 6.0 * (1 + 2e-4)


@pytest.mark.parametrize(
    "plant, ts",
    [(hinfpi.Plant.sopdt(1.5, 4.0, 1.5, 2.2), 25.0), (hinfpi.examples.cstr(), 90.0)],
    ids=["sopdt", "cstr"],
)
def test_the_catalogues_own_simulation_of_opt_meets_the_spec(plant, ts):
    # Found by a hostile test: opt settled in 25.0000005 by the catalogue's
    # time grid, 25 by the optimizer's, and was marked as missing Ts = 25.
    cat = hinfpi.catalogue(plant, settling_time=ts, n=2)
    opt = cat.optimum
    assert opt.meets_settling_time is True and opt.reference.settling_time <= ts
    fine = hinfpi.step_response(plant, opt.kp, opt.ki, np.linspace(0, 3 * ts, 30001))
    assert fine.settling_time <= ts


RESONANT = hinfpi.Plant([1.0], [1.0, 0.1, 1.0], 0.2)


def test_a_sliver_between_the_coarse_points_is_found():
    # A lightly damped plant: at Ts = 60 the feasible set is two slivers
    # thinner than the coarse grid's cells, and the coarse grid saw only
    # the worse (J 12.1, hostile finding). A feasible controller found by a
    # 300 x 300 map, checked here by RK4 and dense |S|, bounds the answer.
    opt = hinfpi.optimize(RESONANT, settling_time=60.0)
    t, yr, _ = rk4_delay(RESONANT, opt.kp, opt.ki, 120.0, per_delay=20)
    assert last_exit(t, yr, 1.0, 0.02) <= 60.0 * (1 + 2e-4)
    kp, ki = -0.730894, 0.0235656
    t, yr, _ = rk4_delay(RESONANT, kp, ki, 120.0, per_delay=20)
    assert last_exit(t, yr, 1.0, 0.02) < 60.0
    known = dense_j(RESONANT, kp, ki, 1e-3, 1e2)
    assert known < 9.82
    assert opt.J <= known
    assert opt.J == pytest.approx(dense_j(RESONANT, opt.kp, opt.ki, 1e-3, 1e2), rel=1e-6)


@pytest.mark.parametrize(
    ("plant", "asked", "per_delay"),
    [(CSTR, (5.875, 14.7), 200), (RESONANT, (0.6, 20.0), 20)],
    ids=["cstr", "resonant"],
)
def test_the_fastest_reported_is_its_controllers_whatever_is_asked(plant, asked, per_delay):
    # The maps were cut at 10 Ts: for a small Ts the fastest came out where
    # a loop leaves the band after the cut (40.2 s for a controller settling
    # at 76.5 s on the CSTR), or not at all (hostile findings). The CSTR's
    # fastest is a knife edge (a later peak 3e-5 inside the band): the RK4
    # needs a fine step to see it.
    errs = []
    for ts in asked:
        with pytest.raises(SpecificationError) as e:
            hinfpi.optimize(plant, settling_time=ts)
        errs.append(e.value)
    assert errs[0].fastest == pytest.approx(errs[1].fastest, rel=1e-6)
    for err in errs:
        assert math.isfinite(err.fastest)
        t, yr, _ = rk4_delay(plant, err.kp, err.ki, 4 * err.fastest, per_delay=per_delay)
        assert last_exit(t, yr, 1.0, 0.02) == pytest.approx(err.fastest, rel=1e-3)


def test_a_near_p_answer_is_measured_over_the_searchs_horizon():
    # The least J at 42.8 s on a delay-free resonant plant is nearly a P
    # controller (ki ~ 1e-5): its own horizon follows a slow mode of tiny
    # residue (1.4e8 s), and measuring the answer there was refused
    # (hostile finding). Checked by python-control's exact response.
    plant = hinfpi.Plant([1.0], [1.0, 0.2, 1.0])
    opt = hinfpi.optimize(plant, settling_time=42.8018)
    assert opt.settling_time <= 42.8018
    t, yr, _ = control_loop(plant, opt.kp, opt.ki, 200.0, n=400_001)
    assert last_exit(t, yr, 1.0, 0.02) == pytest.approx(opt.settling_time, rel=1e-5)


def test_an_unbounded_region_says_where_it_was_searched():
    # 1/(s²+0.2s+1) is stable for any kp > -1: faster PIs lie past the window
    # (39.2 s at kp = 3000), so "no PI settles within 40" was false.
    with pytest.raises(SpecificationError, match=r"the window searched: the region runs past"):
        hinfpi.optimize(hinfpi.Plant([1.0], [1.0, 0.2, 1.0]), settling_time=40.0)
