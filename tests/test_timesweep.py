"""time_sweep against independent simulations: python-control on delay-free
loops (exact), a numpy RK4 with a delay buffer written here, and
hinfpi.step_response at the same points."""

import control
import numpy as np
import pytest

import hinfpi
from hinfpi.errors import ArgumentError, ArgumentTypeError
from hinfpi.timesweep import measure_pairs

CSTR = hinfpi.examples.cstr()


def last_exit(t, y, fin, lim):
    out = np.flatnonzero(np.abs(y - fin) > lim)
    if len(out) == 0:
        return 0.0
    k = out[-1]
    assert k < len(t) - 1, "not settled within the reference's horizon"
    a, b = abs(y[k] - fin), abs(y[k + 1] - fin)
    return t[k] + (a - lim) * (t[k + 1] - t[k]) / (a - b)


def crossing(t, y, level):
    k = np.flatnonzero(y >= level)[0]
    return t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1])


def measures(t, yr, yd, band=0.02):
    """The metrics from fine-grid responses, by linear interpolation."""
    peak = np.abs(yd).max()
    return {
        "settling_time": last_exit(t, yr, 1.0, band),
        "overshoot": max(0.0, yr.max() - 1.0) * 100,
        "rise_time": crossing(t, yr, 0.9) - crossing(t, yr, 0.1),
        "iae": np.trapezoid(np.abs(1 - yr), t),
        "load_iae": np.trapezoid(np.abs(yd), t),
        "load_peak": peak,
        "load_recovery_time": last_exit(t, yd, 0.0, band * peak),
    }


def _delayed(v, k, theta, lag):
    """v(t_k + θh - delay), linear between samples; rest before the step."""
    j = k - lag
    if j < 0:
        return 0.0
    return v[j] + theta * (v[j + 1] - v[j]) if theta else v[j]


def rk4_delay(plant, kp, ki, horizon, per_delay=200):
    """Load and reference responses of the PI loop by RK4 on a grid dividing
    the delay, the delayed input linearly interpolated from its history."""
    a, b, c, _ = control.ssdata(control.tf2ss(plant.num, plant.den))
    b, c = b.ravel(), c.ravel()
    h = plant.delay / per_delay
    n = int(round(horizon / h))
    out = {}
    for name, (r, d) in {"reference": (1.0, 0.0), "load": (0.0, 1.0)}.items():
        x, z = np.zeros(len(b)), 0.0
        v = np.zeros(n + 1)  # the controller output plus the load, at t_k
        y = np.zeros(n + 1)
        for k in range(n + 1):
            y[k] = c @ x
            v[k] = kp * (r - y[k]) + ki * z + d
            if k == n:
                break
            w0, wm, w1 = (_delayed(v, k, th, per_delay) for th in (0.0, 0.5, 1.0))
            k1 = a @ x + b * w0
            k2 = a @ (x + h / 2 * k1) + b * wm
            k3 = a @ (x + h / 2 * k2) + b * wm
            k4 = a @ (x + h * k3) + b * w1
            # z' = r - y(t): y at the RK4 stages.
            l1, l2, l3, l4 = (r - c @ s for s in (x, x + h / 2 * k1, x + h / 2 * k2, x + h * k3))
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            z = z + h / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
        out[name] = y
    return np.arange(n + 1) * h, out["reference"], out["load"]


def control_loop(plant, kp, ki, horizon, n=200_001):
    """Exact responses of a delay-free loop by python-control."""
    g = control.tf(plant.num, plant.den)
    c = control.tf([kp, ki], [1, 0])
    t = np.linspace(0, horizon, n)
    yr = control.step_response(control.feedback(c * g, 1), t).outputs
    yd = control.step_response(control.feedback(g, c), t).outputs
    return t, np.squeeze(yr), np.squeeze(yd)


def check(got, want, rtol):
    for name, w in want.items():
        assert got[name] == pytest.approx(w, rel=rtol, abs=rtol), name


RATIONAL = {
    "lag3": (hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0])), [(0.8, 0.3), (1.5, 0.6)]),
    "nmp": (hinfpi.Plant([-1.0, 1.0], np.poly([-1.0, -2.0, -3.0])), [(1.0, 0.8), (2.0, 1.5)]),
    "integrating": (hinfpi.Plant([1.0], [1.0, 1.0, 0.0]), [(0.5, 0.05), (0.3, 0.02)]),
}


@pytest.mark.parametrize("name", sorted(RATIONAL))
def test_delay_free_loops_match_python_control(name):
    plant, pairs = RATIONAL[name]
    horizon = 120.0 if name != "integrating" else 600.0
    kp, ki = np.array(pairs).T
    got = measure_pairs(plant, kp, ki, t=horizon)
    for k, (p, i) in enumerate(pairs):
        want = measures(*control_loop(plant, p, i, horizon))
        check({n: got[n][k] for n in want}, want, 2e-4)


DELAY = {
    "cstr": (CSTR, [(0.6, 0.04), (1.0, 0.06), (0.3, 0.02)], 400.0),
    "fopdt": (hinfpi.Plant.fopdt(1.0, 2.0, 1.0), [(0.5, 0.3), (1.2, 0.5)], 60.0),
    "dead_time_dominant": (hinfpi.Plant.fopdt(1.0, 1.0, 5.0), [(0.2, 0.15)], 150.0),
    "sopdt_fast_lag": (hinfpi.Plant([20.0], np.poly([-1.0, -20.0]), 1.0), [(0.4, 0.3)], 60.0),
}


@pytest.mark.parametrize("name", sorted(DELAY))
def test_delay_loops_match_a_fine_rk4(name):
    plant, pairs, horizon = DELAY[name]
    kp, ki = np.array(pairs).T
    got = measure_pairs(plant, kp, ki, t=horizon)
    assert got["stable"].all()
    for k, (p, i) in enumerate(pairs):
        want = measures(*rk4_delay(plant, p, i, horizon))
        check({n: got[n][k] for n in want}, want, 5e-4)


def test_a_lightly_damped_loop_without_delay_holds_1e_6():
    # The samples are exact, the quintics between them are not: at 0.8 rad
    # a step the overshoot and rise time were 1.3e-5 and 1.7e-5 off
    # (hostile finding). python-control, densely sampled, is the reference.
    plant, kp, ki = hinfpi.Plant([1.0], [1.0, 0.4, 1.0]), 5.0, 2.0
    t, yr, yd = control_loop(plant, kp, ki, 20.0, n=2_000_001)
    want = {
        "overshoot": (yr.max() - 1.0) * 100.0,
        "rise_time": crossing(t, yr, 0.9) - crossing(t, yr, 0.1),
        "load_peak": np.abs(yd).max(),
    }
    got = measure_pairs(plant, [kp], [ki])  # its own horizon: steps set by the roots
    for name, value in want.items():
        assert got[name][0] == pytest.approx(value, rel=2e-6), name


def test_a_fast_lag_beside_the_delay_is_resolved():
    # A lag of 1e-3 s beside a 1 s delay: every delay the input turns a
    # corner, v'' takes up the lag's cAB = 100 there, and a step that only
    # resolved the loop's roots put a hump into the delayed input (overshoot
    # 21.725 % for 21.987 %, settling 12.2218 for 12.2130: hostile finding).
    # python-control on a Padé(14) model, densely sampled, is the reference.
    lag = np.polymul([0.001, 1.0], [10.0, 1.0])
    plant = hinfpi.Plant([1.0], lag, 1.0)
    kp, ki = 6.0, 1.0
    n, d = control.pade(1.0, 14)
    g, c = control.tf([1.0], lag) * control.tf(n, d), control.tf([kp, ki], [1.0, 0.0])
    t = np.linspace(0.0, 40.0, 800_001)
    want = measures(
        t,
        np.squeeze(control.step_response(control.feedback(c * g, 1), t).outputs),
        np.squeeze(control.step_response(control.feedback(g, c), t).outputs),
    )
    got = measure_pairs(plant, [kp], [ki])
    # Not the rise time: it falls just after t = τ, where Padé models ring.
    for name in ("settling_time", "overshoot", "load_peak", "load_recovery_time"):
        assert got[name][0] == pytest.approx(want[name], rel=1e-5), name


def test_a_lag_too_fast_for_any_step_is_refused():
    # A lag of 1e-6 s beside a 1 s delay needs steps of about 1e-5 s: the
    # horizon used to be cut at 2e6 of them (2.7 s) and the loop, which
    # settles in 20.6 s, reported as not settling within 30 s.
    plant = hinfpi.Plant([1.0], np.polymul([1e-6, 1.0], [3.0, 1.0]), 1.0)
    with pytest.raises(ArgumentError, match="faster than the delay"):
        hinfpi.time_sweep(plant, [1.8], [0.3])


def test_too_many_steps_asked_for_are_named_as_such():
    # 2e6 steps over a 25 s horizon: the message blamed the loop's fast
    # roots and offered only a shorter max_horizon (hostile finding).
    plant = hinfpi.Plant.fopdt(1.0, 1.0, 0.5)
    with pytest.raises(ArgumentError, match="the steps asked for.*or fewer steps"):
        measure_pairs(plant, [1.0], [0.5], steps=2_000_000)
    # A long horizon at the default steps is the loop's roots' doing.
    with pytest.raises(ArgumentError, match=r"fast roots.*pass t <= [0-9.e]+$"):
        measure_pairs(plant, [1.0], [0.5], t=1e6)


def test_an_own_horizon_past_the_steps_allowed_is_refused_not_cut():
    # A fast lag beside a delay under P control: the own horizon, 3898 s (an
    # abscissa of -0.00201), needs more than 2e6 steps. It was cut to 1726 s
    # and the loop, which settles at 1953 s, reported as never settling
    # (hostile finding). Under max_horizon the cut is the bound's, as its
    # documentation says, and the horizon reported shows it.
    plant = hinfpi.Plant.fopdt(1.0, 0.01, 5.0)
    with pytest.raises(ArgumentError, match=r"^max_horizon: .*pass max_horizon <= 1\.726"):
        measure_pairs(plant, [0.99], [0.0])
    out = measure_pairs(plant, [0.99], [0.0], max_horizon=5000.0)
    assert out["horizon"][0] == pytest.approx(1726.2, rel=1e-4)


def test_a_p_loop_beside_a_delay_gets_a_horizon_it_settles_in():
    # 1e4 e^{-s}/(s^2 + 0.4 s + 1e4) under kp = 0.01: step_response took its
    # horizon from a Pade model's abscissa (-0.607 for -0.167): 13.9 s, and the
    # loop, which settles in 23.4 s, was reported as not settling.
    plant = hinfpi.Plant([1e4], [1.0, 0.4, 1e4], 1.0)
    kp = 0.01
    r = hinfpi.step_response(plant, kp, 0.0)
    t, yr, _ = rk4_delay(plant, kp, 0.0, 30.0, per_delay=2000)
    final = hinfpi.responses.final_value(plant, kp, 0.0)
    want = last_exit(t, yr / final, 1.0, 0.02)
    assert 23.0 < want < 24.0
    # step_response measures on its output samples: within 1 %.
    assert r.settling_time == pytest.approx(want, rel=1e-2)
    assert r.t[-1] > want


def test_an_own_horizon_the_loop_does_not_settle_in_is_lengthened():
    # (-80 s + 1) e^{-s}/(s^2 + 0.3 s + 0.02) under kp = 2e-4: the final value
    # is 0.0099 and the zero gives the slow mode a residue far above it. The
    # rule's horizon (the slowest mode's decay alone), 57.2 s, ended before
    # the loop settles (60.54 s): reported as never settling (hostile finding).
    plant = hinfpi.Plant([-80.0, 1.0], [1.0, 0.3, 0.02], 1.0)
    kp = 2e-4
    got = measure_pairs(plant, [kp], [0.0])
    t, yr, _ = rk4_delay(plant, kp, 0.0, 80.0)
    final = hinfpi.responses.final_value(plant, kp, 0.0)
    want = last_exit(t, yr, final, 0.02 * final)
    assert 60.0 < want < 61.0
    assert got["settling_time"][0] == pytest.approx(want, rel=1e-6)


def test_a_horizon_asked_for_is_neither_cut_nor_passed():
    # CSTR C2 of the design run (settles in 96.14 s). Steps of t/2e6, made
    # to divide the delay, were more than the core allows: the horizon was
    # cut to 88.8 s and the loop reported as not settling.
    kp, ki = 0.35819871591179236, 0.03246223427806865
    with pytest.raises(ArgumentError, match="^t: "):
        measure_pairs(CSTR, [kp], [ki], t=100.0, steps=2_000_000)
    # A run ends at the first sample at or past t; an exit after t does
    # not count as settling within it.
    long, short = (measure_pairs(CSTR, [1.0], [0.05], t=t) for t in (150.0, 75.0))
    assert 75.0 < long["settling_time"][0] < 75.2
    assert short["horizon"][0] >= 75.0 and short["settling_time"][0] == np.inf


@pytest.mark.parametrize("load", [False, True])
def test_the_highest_crest_is_found_between_samples(load):
    # Near the stability edge the peaks decay slowly and are each sampled at
    # their own phase: the largest sample lay on a later crest, and the
    # overshoot refined beside it came out 54.627 % for 54.690 % (hostile
    # finding). python-control on a dense grid is the reference; the
    # quintics between samples hold a few 1e-6 of it here.
    plant = hinfpi.Plant([1.0], [1.0, 0.4, 1.0])
    kp, ki = 1.0, 0.7976  # Routh's edge is ki = 0.8
    g, c = control.tf([1.0], [1.0, 0.4, 1.0]), control.tf([kp, ki], [1.0, 0.0])
    loop = control.feedback(g, c) if load else control.feedback(c * g, 1)
    t = np.linspace(0.0, 100.0, 1_000_001)
    y = np.squeeze(control.step_response(loop, t).outputs)
    got = measure_pairs(plant, [kp], [ki], t=100.0)
    if load:
        assert got["load_peak"][0] == pytest.approx(np.abs(y).max(), rel=1e-5)
    else:
        assert got["overshoot"][0] == pytest.approx((y.max() - 1.0) * 100.0, rel=1e-5)


@pytest.mark.parametrize("kp,ki", [(0.6, 0.04), (0.9, 0.07), (0.25, 0.01)])
def test_maps_agree_with_step_response(kp, ki):
    # The default horizons are the same: each controller's own.
    ts = hinfpi.time_sweep(CSTR, [kp], [ki])
    ref = hinfpi.step_response(CSTR, kp, ki)
    load = hinfpi.step_response(CSTR, kp, ki, input="load")
    assert ts.horizon[0, 0] == pytest.approx(ref.t[-1], rel=1e-2)
    assert ts.settling_time[0, 0] == pytest.approx(ref.settling_time, rel=1e-4)
    assert ts.overshoot[0, 0] == pytest.approx(ref.overshoot, abs=1e-3)
    assert ts.rise_time[0, 0] == pytest.approx(ref.rise_time, rel=1e-4)
    assert ts.load_peak[0, 0] == pytest.approx(load.peak, rel=1e-5)
    assert ts.load_recovery_time[0, 0] == pytest.approx(load.recovery_time, rel=1e-4)
    assert ts.load_iae[0, 0] == pytest.approx(load.iae, rel=1e-3)


def test_stability_matches_contains_and_unstable_loops_never_settle():
    kp, ki = np.linspace(-1.0, 3.0, 21), np.linspace(0.0, 0.3, 16)
    ts = hinfpi.time_sweep(CSTR, kp, ki, t=300.0)
    gp, gi = np.meshgrid(kp, ki)
    pi = gi != 0
    np.testing.assert_array_equal(ts.stable[pi], hinfpi.contains(CSTR, gp[pi], gi[pi]))
    assert ts.stable.any() and not ts.stable.all()
    bad = ~ts.stable
    assert np.all(np.isinf(ts.settling_time[bad])) and np.all(np.isinf(ts.load_iae[bad]))
    assert np.all(ts.horizon[bad] == 0) and np.all(np.isnan(ts.step[bad]))
    good = ts.stable & pi
    assert np.all(np.isfinite(ts.load_iae[good]))
    # ki = 0: P control leaves offsets, so the IAEs are infinite but the loop
    # settles, except at kp = 0 (nothing to settle to).
    p_row = ts.stable[0]
    assert p_row.any() and np.all(np.isinf(ts.iae[0][p_row]))
    assert np.isinf(ts.settling_time[0][kp == 0]).all()
    assert np.all(np.isfinite(ts.settling_time[0][p_row & (kp > 0)]))


def test_a_point_inside_a_shuffled_array_is_the_point_alone():
    rng = np.random.default_rng(3)
    kp, ki = rng.uniform(0.1, 1.2, 40), rng.uniform(0.005, 0.09, 40)
    together = measure_pairs(CSTR, kp, ki)
    perm = rng.permutation(40)
    shuffled = measure_pairs(CSTR, kp[perm], ki[perm])
    for name, a in together.items():
        np.testing.assert_array_equal(shuffled[name], a[perm])
    alone = measure_pairs(CSTR, kp[:1], ki[:1])
    for name, a in together.items():
        np.testing.assert_array_equal(alone[name], a[:1])


def test_meets_and_json():
    ts = hinfpi.time_sweep(CSTR, np.linspace(0.2, 1.0, 5), np.linspace(0.01, 0.08, 4))
    ok = ts.meets(90.0, overshoot=10.0)
    np.testing.assert_array_equal(
        ok, ts.stable & (ts.settling_time <= 90.0) & (ts.overshoot <= 10.0)
    )
    import json

    data = json.loads(ts.to_json(), parse_constant=lambda c: pytest.fail(c))
    assert np.array(data["settling_time"], dtype=float).shape == (4, 5)


def test_bad_arguments():
    with pytest.raises(ArgumentError, match="^kp: "):
        hinfpi.time_sweep(CSTR, [1.0, 0.5], [0.1])
    with pytest.raises(ArgumentError, match="^ki: "):
        hinfpi.time_sweep(CSTR, [1.0], [np.nan])
    with pytest.raises(ArgumentError, match="^band: "):
        hinfpi.time_sweep(CSTR, [1.0], [0.1], band=0.0)
    with pytest.raises(ArgumentError, match="^t: "):
        hinfpi.time_sweep(CSTR, [1.0], [0.1], t=-5.0)
    with pytest.raises(ArgumentError, match="^steps: "):
        hinfpi.time_sweep(CSTR, [1.0], [0.1], steps=1)
    with pytest.raises(ArgumentTypeError, match="^steps: "):
        hinfpi.time_sweep(CSTR, [1.0], [0.1], steps=2.5)
    with pytest.raises(ArgumentTypeError, match="^kp: "):
        hinfpi.time_sweep(CSTR, ["a"], [0.1])
    # Pairs of two shapes holding as many values were paired silently
    # (hostile finding).
    with pytest.raises(ArgumentError, match="^kp, ki: .*same shape"):
        measure_pairs(CSTR, [[1.0, 0.5]], [[0.1], [0.05]])
    with pytest.raises(ArgumentError, match="^kp, ki: "):
        measure_pairs(CSTR, [1.0, 0.5], [0.1])


def test_dead_time_dominant_loops_resolve_the_chain_of_delay_roots():
    # L/T = 100: the delay roots beyond the Pade model decay as slowly as the
    # dominant ones. Reference: the method of steps with solve_ivp (DOP853,
    # rtol 1e-11), settling 21742.59 and 8969.60, overshoot 197.107 % and
    # 102.24 % (the hostile test of this issue; 158 % came out before).
    plant = hinfpi.Plant.fopdt(1.0, 1.0, 100.0)
    m = measure_pairs(plant, [-0.862036, -0.41653], [0.00186419, 0.0090103])
    np.testing.assert_allclose(m["settling_time"], [21742.59, 8969.60], rtol=2e-6)
    np.testing.assert_allclose(m["overshoot"], [197.107, 102.24], atol=2e-3)


@pytest.mark.parametrize("kwargs", [{"t": 1e-9}, {"max_horizon": 1e-9}, {"t": 1e-300}])
def test_horizons_far_below_the_delay_do_not_crash(kwargs):
    # They used to size the history from delay/step: a 1.8 TB allocation.
    m = measure_pairs(hinfpi.Plant([1.0], [1.0, 1.0], 1.0), [0.5], [0.3], **kwargs)
    assert m["stable"][0] and np.isinf(m["settling_time"][0])


def test_p_controllers_with_an_offset_do_not_meet_a_settling_time():
    ki = np.array([0.0, 0.02])
    ts = hinfpi.time_sweep(CSTR, [0.0102, 0.3], ki)
    # The P row settles (to its offset) yet tracks nothing: not "meets".
    assert np.isfinite(ts.settling_time[0]).all() and not ts.meets(90.0)[0].any()
    assert ts.meets(200.0)[1].all()
    # On an integrating plant P control has no offset and may meet it.
    integ = hinfpi.time_sweep(hinfpi.Plant([1.0], [1.0, 1.0, 0.0]), [0.3], [0.0])
    assert integ.meets(60.0).all()


def test_a_lightly_damped_mode_beside_a_delay_is_seen_settling():
    """A mode at 3.3 rad/s decaying at 1.03e-3 beside a 1.5 s delay: the
    Padé model put it at -8.9e-3, the horizon came out 879.5 s, and the loop
    was reported as never settling; its step was 0.75 rad of the mode, the
    overshoot 1.8e-5 off (hostile findings). Against python-control on a
    Padé(14) model, which settles in about 1970 s."""
    lag = np.polymul([1.0, 0.05, 9.0], [1.0, 1.0])
    plant = hinfpi.Plant([1.0], lag, 1.5)
    kp, ki = 7.030678982963063, 2.344535400396568
    got = measure_pairs(plant, [kp], [ki])
    num, den = control.pade(1.5, 14)
    loop = control.tf([kp, ki], [1.0, 0.0]) * control.tf([1.0], lag) * control.tf(num, den)
    closed = control.feedback(loop, 1)
    t = np.linspace(0.0, 2500.0, 250001)
    y = np.squeeze(control.step_response(closed, t).outputs)
    k = np.flatnonzero(np.abs(y - 1.0) > 0.02)[-1]
    a, b = abs(y[k] - 1.0), abs(y[k + 1] - 1.0)
    settling = t[k] + (a - 0.02) * (t[k + 1] - t[k]) / (a - b)
    assert got["settling_time"][0] == pytest.approx(settling, rel=1e-5)
    fine = np.linspace(0.0, t[np.argmax(y)] + 0.02, 200001)
    peak = np.squeeze(control.step_response(closed, fine).outputs).max()
    assert got["overshoot"][0] == pytest.approx((peak - 1.0) * 100.0, rel=1e-5)


@pytest.mark.parametrize(
    "plant, kp, ki",
    [
        # A P loop on the CSTR: the certified abscissa for ki = 0 gave a
        # horizon of 110.6 s to a loop that settles in 391 s.
        (CSTR, -0.5869, 0.0),
        # The lightly damped mode beside a delay (see above): 879.5 s for 1970.
        (hinfpi.Plant([1.0], np.polymul([1.0, 0.05, 9.0], [1.0, 1.0]), 1.5), 7.0307, 2.3445),
        # A P loop on an integrator: every one took the grid's longest horizon.
        (hinfpi.Plant([0.5], [1.0, 0.0], 1.5), 0.5027, 0.0),
    ],
)
def test_the_default_horizon_sees_the_loop_settle(plant, kp, ki):
    """Its own horizon must show what a far longer common one shows."""
    own = measure_pairs(plant, [kp], [ki])
    assert np.isfinite(own["settling_time"][0])
    long = measure_pairs(plant, [kp], [ki], t=3.0 * own["horizon"][0])
    assert own["settling_time"][0] == pytest.approx(long["settling_time"][0], rel=1e-7)
    assert own["overshoot"][0] == pytest.approx(long["overshoot"][0], abs=1e-3)
    # Under P control the load settles to an offset, its peak: approached by
    # the horizon's rule to band/50 of the slowest mode's amplitude (1.2e-3
    # of the way on the integrator, whose mode starts above 1).
    for name in ("load_peak", "load_recovery_time"):
        assert own[name][0] == pytest.approx(long[name][0], rel=3e-3), name
    assert own["horizon"][0] < 60.0 * own["settling_time"][0]
