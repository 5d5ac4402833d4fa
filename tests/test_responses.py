import control
import numpy as np
import pytest
from test_timesweep import last_exit, rk4_delay

import hinfpi
from hinfpi import _native
from hinfpi.errors import ArgumentError
from hinfpi.responses import default_horizon
from hinfpi.timesweep import measure_pairs

from conftest import DELAYED, RATIONAL


def _loops(plant, kp, ki):
    c = control.tf([kp, ki], [1, 0])
    g = plant.to_control()
    return control.feedback(c * g, 1), control.feedback(g, c)


def _pade_plant(plant, order):
    pn, pd = control.pade(plant.delay, order)
    return plant.to_control() * control.tf(pn, pd)


@pytest.mark.parametrize(
    "name,kp,ki", [("lag3", 1.0, 0.3), ("resonant", -0.05, 0.02), ("rhp_zero", 1.0, 1.0)]
)
def test_delay_free_responses_match_python_control(name, kp, ki):
    plant = RATIONAL[name]
    t = np.linspace(0, 60, 601)
    ref_loop, load_loop = _loops(plant, kp, ki)
    r = hinfpi.step_response(plant, kp, ki, t)
    d = hinfpi.step_response(plant, kp, ki, t, input="load")
    np.testing.assert_allclose(r.y, control.step_response(ref_loop, t).outputs, atol=1e-9)
    np.testing.assert_allclose(d.y, control.step_response(load_loop, t).outputs, atol=1e-9)
    # u = C (r - y)
    u_loop = control.feedback(control.tf([kp, ki], [1, 0]), plant.to_control())
    np.testing.assert_allclose(r.u, control.step_response(u_loop, t).outputs, atol=1e-8)


def test_biproper_delay_free_loop():
    plant = RATIONAL["biproper2"]
    t = np.linspace(0, 20, 401)
    ref_loop, _ = _loops(plant, 0.5, 0.4)
    r = hinfpi.step_response(plant, 0.5, 0.4, t)
    np.testing.assert_allclose(r.y, control.step_response(ref_loop, t).outputs, atol=1e-9)


@pytest.mark.parametrize("input", ["reference", "load"])
def test_exact_delay_converges_to_high_order_pade(input):
    # Pade's error sits at the delayed step (Gibbs-like) and shrinks with its order; the
    # exact simulation is the limit.
    plant = hinfpi.examples.cstr()
    kp, ki = 0.6, 0.04
    t = np.linspace(0, 150, 1501)
    y = hinfpi.step_response(plant, kp, ki, t, input=input).y
    errors = []
    for order in (8, 16, 24):
        g = _pade_plant(plant, order)
        c = control.tf([kp, ki], [1, 0])
        loop = control.feedback(c * g, 1) if input == "reference" else control.feedback(g, c)
        errors.append(np.abs(control.step_response(loop, t).outputs - y).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 3e-5


def _measure_settling(t, y, band=0.02, final=1.0):
    """Independent: last sample outside the band, then linear interpolation."""
    limit = band * abs(final)
    out = np.nonzero(np.abs(y - final) > limit)[0]
    k = out[-1]
    a, b = abs(y[k] - final) - limit, abs(y[k + 1] - final) - limit
    return t[k] + a / (a - b) * (t[k + 1] - t[k])


@pytest.mark.parametrize("kp,ki", [(0.25, 0.022), (0.6, 0.04), (1.0, 0.06)])
def test_measured_settling_time_matches_reference_measurement(kp, ki):
    plant = hinfpi.examples.cstr()
    r = hinfpi.step_response(plant, kp, ki)
    t = np.linspace(0, r.t[-1], 200001)
    loop = control.feedback(control.tf([kp, ki], [1, 0]) * _pade_plant(plant, 24), 1)
    y = control.step_response(loop, t).outputs
    assert r.settling_time == pytest.approx(_measure_settling(t, y), abs=0.02)
    assert r.overshoot == pytest.approx(max(0, y.max() - 1) * 100, abs=1e-3)
    d = hinfpi.step_response(plant, kp, ki, input="load")
    loop_d = control.feedback(_pade_plant(plant, 24), control.tf([kp, ki], [1, 0]))
    yd = control.step_response(loop_d, t).outputs
    assert d.peak == pytest.approx(np.abs(yd).max(), rel=1e-4)
    assert d.iae == pytest.approx(np.trapezoid(np.abs(yd), t), rel=1e-4)


@pytest.mark.parametrize("kp,ki", [(0.5, 0.06), (0.1, 0.26)])
def test_a_last_peak_between_samples_is_measured(kp, ki):
    # A lightly damped loop whose last excursion out of the band peaks
    # between the internal grid's samples: measured on the samples, the
    # settling times were 211.55 and 408.91 (1.2 % and 0.7 % early).
    # Reference: python-control on a Pade(12) model, sampled every 4 ms.
    plant = hinfpi.Plant([1.0], [1.0, 0.3, 1.0], 0.5)
    r = hinfpi.step_response(plant, kp, ki)
    t = np.arange(0.0, r.t[-1], 4e-3)
    loop = control.feedback(control.tf([kp, ki], [1, 0]) * _pade_plant(plant, 12), 1)
    y = control.step_response(loop, t).outputs
    assert r.settling_time == pytest.approx(_measure_settling(t, y), rel=2e-6)
    assert r.overshoot == pytest.approx((y.max() - 1) * 100, rel=1e-5)
    # time_sweep and step_response measure alike (on their own steps).
    m = measure_pairs(plant, [kp], [ki], t=float(r.t[-1]))
    assert r.settling_time == pytest.approx(m["settling_time"][0], rel=1e-9)


def test_metrics_of_a_response_cut_short_stay_within_t():
    # The engine's run ends at its first step at or past t[-1] (1.22 s
    # steps on the CSTR): over t = 0..20 the overshoot was 19.6087 % for
    # 19.3022 (hostile finding). Its steps are now at most t[-1]/20000, and
    # the response rises by 5e-5 over 1 ms here. Reference: python-control
    # on Pade(24), every 1 ms, the samples within t.
    plant = hinfpi.examples.cstr()
    t = np.linspace(0.0, 20.0, 501)
    r = hinfpi.step_response(plant, 1.5, 0.1, t)
    d = hinfpi.step_response(plant, 1.5, 0.1, t, input="load")
    tt = np.arange(0.0, 20.0 + 5e-4, 1e-3)
    c = control.tf([1.5, 0.1], [1, 0])
    y = control.step_response(control.feedback(c * _pade_plant(plant, 24), 1), tt).outputs
    yd = control.step_response(control.feedback(_pade_plant(plant, 24), c), tt).outputs
    assert r.overshoot == pytest.approx((y.max() - 1) * 100, rel=5e-4)
    # IAE: |y| = 0.54 over at most 1 ms more, 1.4e-4 of it.
    assert d.peak == pytest.approx(np.abs(yd).max(), rel=1e-4)
    assert d.iae == pytest.approx(np.trapezoid(np.abs(yd), tt), rel=2e-4)


def test_default_horizon_lets_the_loop_settle():
    plant = hinfpi.examples.cstr()
    r = hinfpi.step_response(plant, 0.6, 0.04)
    alpha = hinfpi.abscissa(plant, 0.6, 0.04)
    assert r.t[-1] >= plant.delay + np.log(50 / 0.02) / -alpha - 1e-9
    assert np.isfinite(r.settling_time) and abs(r.y[-1] - 1) < 1e-3


def test_unsettled_response_reports_inf():
    plant = hinfpi.examples.cstr()
    r = hinfpi.step_response(plant, 0.6, 0.04, np.linspace(0, 30, 301))
    assert r.settling_time == np.inf


def test_response_errors():
    plant = hinfpi.examples.cstr()
    with pytest.raises(ArgumentError, match="input"):
        hinfpi.step_response(plant, 1, 0.1, input="noise")
    with pytest.raises(ArgumentError, match="t"):
        hinfpi.step_response(plant, 1, 0.1, [0, 2, 1])
    with pytest.raises(ArgumentError, match="band"):
        hinfpi.step_response(plant, 1, 0.1, band=2)
    with pytest.raises(ArgumentError, match="kp"):
        hinfpi.step_response(plant, np.nan, 0.1)


def _controller(kp, ki):
    """ki = 0 is the P controller kp, without the cancelled integrator."""
    return control.tf([kp, ki], [1, 0]) if ki else control.tf([kp], [1])


def _at(sys, times):
    """python-control's step response at each time by itself (its grids must be even)."""
    return np.array([control.step_response(sys, [0.0, t]).outputs[-1] for t in times[1:]])


@pytest.mark.parametrize(
    "name,kp,ki",
    [("lag3", 1.0, 0.3), ("rhp_zero", 1.0, 1.0), ("lag3", 2.0, 0.0), ("biproper2", 0.5, 0.4)],
)
def test_requested_times_are_exact_on_delay_free_loops(name, kp, ki):
    # Uneven times, off the internal grid (linear interpolation from it is off by ~1e-6).
    plant = RATIONAL[name]
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], np.sort(rng.uniform(0, 40, 25)), [40.0]])
    c, g = _controller(kp, ki), plant.to_control()
    for input, loop in (
        ("reference", control.feedback(c * g, 1)),
        ("load", control.feedback(g, c)),
    ):
        r = hinfpi.step_response(plant, kp, ki, t, input=input)
        np.testing.assert_array_equal(r.t, t)
        np.testing.assert_allclose(r.y[1:], _at(loop, t), rtol=0, atol=1e-10)
    u_loop = control.feedback(c, g)
    np.testing.assert_allclose(
        hinfpi.step_response(plant, kp, ki, t).u[1:], _at(u_loop, t), atol=1e-10
    )


@pytest.mark.parametrize(
    "name,kp,ki", [("cstr", 0.6, 0.04), ("fopdt", 0.8, 0.5), ("cstr", 0.6, 0.0)]
)
def test_requested_times_on_a_delay_loop_match_a_finer_solve(name, kp, ki):
    # The same loop on a grid 8 times finer, read at its own grid points: times that lie
    # between the coarse grid's points (and across the kinks at multiples of the delay).
    plant = DELAYED[name]
    horizon = 12 * plant.delay
    coarse = plant.delay / 60
    fine = coarse / 8
    rng = np.random.default_rng(5)
    k = np.unique(np.concatenate([[0], rng.integers(1, round(horizon / fine), 60)]))
    k = k[k % 8 != 0]
    t = np.concatenate([[0.0], k * fine])
    for load in (False, True):
        core = _native.CorePlant(plant.num, plant.den, plant.delay)
        _, _, _, y, u = core.step_response((kp, ki), load, coarse, round(horizon / coarse), t)
        fine_run = core.step_response((kp, ki), load, fine, round(horizon / fine), t[:0])
        y_ref, u_ref = fine_run[1], fine_run[2]
        np.testing.assert_allclose(y[1:], y_ref[k], rtol=0, atol=3e-10)
        np.testing.assert_allclose(u[1:], u_ref[k], rtol=0, atol=3e-10)


def test_p_controller_steps_match_python_control():
    # ki = 0: no integrator, so y settles to kp G(0)/(1 + kp G(0)) and a load leaves an offset.
    plant, kp = RATIONAL["lag3"], 2.0
    g = plant.to_control()
    r = hinfpi.step_response(plant, kp, 0.0)
    t = np.linspace(0, r.t[-1], 100001)
    y = control.step_response(control.feedback(kp * g, 1), t).outputs
    final = control.dcgain(control.feedback(kp * g, 1))
    assert final == pytest.approx(2 / 3)
    assert r.y[-1] == pytest.approx(final, abs=1e-3)
    assert r.settling_time == pytest.approx(_measure_settling(t, y, final=final), abs=1e-3)
    assert r.overshoot == pytest.approx((y.max() / final - 1) * 100, abs=1e-4)
    rise = [t[np.argmax(y >= level * final)] for level in (0.1, 0.9)]
    assert r.rise_time == pytest.approx(rise[1] - rise[0], abs=1e-3)
    d = hinfpi.step_response(plant, kp, 0.0, input="load")
    yd = control.step_response(control.feedback(g, kp), t).outputs
    offset = control.dcgain(control.feedback(g, kp))
    assert d.peak == pytest.approx(np.abs(yd).max(), rel=1e-6)
    assert d.iae == np.inf
    assert d.recovery_time == pytest.approx(
        _measure_settling(t, yd, band=0.02 * d.peak / offset, final=offset), abs=1e-3
    )


def test_p_controller_with_delay_settles_to_its_offset():
    plant, kp = hinfpi.examples.cstr(), 0.6
    r = hinfpi.step_response(plant, kp, 0.0)
    final = kp * 1.308 / (1 + kp * 1.308)
    assert np.isfinite(r.settling_time) and abs(r.y[-1] - final) < 1e-3 * final
    t = np.linspace(0, r.t[-1], 200001)
    loop = control.feedback(kp * _pade_plant(plant, 24), 1)
    y = control.step_response(loop, t).outputs
    assert r.settling_time == pytest.approx(_measure_settling(t, y, final=final), abs=0.02)
    assert r.overshoot == pytest.approx((y.max() / final - 1) * 100, abs=1e-3)


def test_the_default_horizon_stretches_until_the_loop_settles():
    # The rule reads the slowest mode's decay, not its residue: with a
    # 4012 % overshoot this loop is still out of the band at the end of its
    # first horizon (125.8 s) and settles at 129.0 s (hostile finding:
    # step_response said inf where time_sweep, which stretches, did not).
    plant = hinfpi.Plant([1.0], [1.0, -1.0], 0.9)
    kp, ki = 1.0291273220649162, 0.0015554630859580913
    r = hinfpi.step_response(plant, kp, ki)
    assert r.t[-1] > 2 * default_horizon(plant, kp, ki)
    t, yr, _ = rk4_delay(plant, kp, ki, 600.0, per_delay=40)
    assert r.settling_time == pytest.approx(last_exit(t, yr, 1.0, 0.02), rel=2e-4)
    assert r.settling_time == pytest.approx(
        hinfpi.time_sweep(plant, [kp], [ki]).settling_time[0, 0], rel=1e-8
    )
