import control
import numpy as np
import pytest

import hinfpi

from conftest import RATIONAL

LOOPS = [
    ("lag3", 1.0, 0.3),
    ("lag3", 2.0, 0.8),
    ("rhp_zero", 1.0, 1.0),
    ("integrator", 0.3, 0.02),
]


@pytest.mark.parametrize("name,kp,ki", LOOPS)
def test_margins_match_python_control(name, kp, ki):
    plant = RATIONAL[name]
    m = hinfpi.margins(plant, kp, ki)
    loop = control.tf([kp, ki], [1, 0]) * plant.to_control()
    gm, pm, sm, wpc, wgc, _ = control.stability_margins(loop)
    assert m.gain_margin == pytest.approx(gm, rel=1e-8)
    assert m.phase_margin == pytest.approx(pm, rel=1e-8)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-8, nan_ok=True)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-8)
    mt, _ = control.linfnorm(control.feedback(loop, 1), tol=1e-12)
    assert m.mt == pytest.approx(mt, rel=1e-7)
    # Ms = 1 / min |1 + L|, python-control's stability margin (slycot's norm of S
    # mishandles the double integrator of the last loop).
    assert m.ms == pytest.approx(1 / sm, rel=1e-7)


@pytest.mark.parametrize("name", ["lag3", "rhp_zero"])
def test_delay_margin_is_phase_margin_over_crossover(name):
    plant = RATIONAL[name]
    m = hinfpi.margins(plant, 1.0, 0.3)
    assert m.delay_margin == pytest.approx(np.radians(m.phase_margin) / m.gain_crossover, rel=1e-12)


@pytest.mark.parametrize("kp,ki", [(0.6, 0.04), (0.3, 0.02), (1.2, 0.06)])
def test_delay_margin_puts_the_exact_delay_loop_on_the_axis(kp, ki):
    # Adding exactly the delay margin gives a root pair at +-j w_gc: abscissa 0.
    plant = hinfpi.examples.cstr()
    m = hinfpi.margins(plant, kp, ki)
    assert m.delay_margin == pytest.approx(np.radians(m.phase_margin) / m.gain_crossover)
    longer = hinfpi.Plant(plant.num, plant.den, plant.delay + m.delay_margin)
    assert abs(hinfpi.abscissa(longer, kp, ki)) < 1e-8
    # And the exact-delay margins agree with a high-order Pade model's.
    pn, pd = control.pade(plant.delay, 16)
    loop = control.tf([kp, ki], [1, 0]) * plant.to_control() * control.tf(pn, pd)
    gm, pm, _, _, wgc, _ = control.stability_margins(loop)
    assert m.phase_margin == pytest.approx(pm, rel=1e-6)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)


def test_unstable_loop_margins():
    m = hinfpi.margins(hinfpi.examples.cstr(), 4.0, 0.1)
    assert m.ms == np.inf and m.mt == np.inf
    assert m.phase_margin < 0 and m.gain_margin < 1


def _pi(kp, ki):
    """The controller for python-control; ki = 0 is the P controller kp."""
    return control.tf([kp, ki], [1, 0]) if ki else control.tf([kp], [1])


@pytest.mark.parametrize(
    "plant,kp",
    [
        (RATIONAL["lag3"], 2.0),
        (RATIONAL["resonant"], 0.1),
        (hinfpi.Plant([1.0, 3.0], [1.0, 2.0, 0.5]), 1.5),
    ],
)
def test_p_loop_margins_match_python_control(plant, kp):
    m = hinfpi.margins(plant, kp, 0.0)
    loop = kp * plant.to_control()
    gm, pm, sm, wpc, wgc, _ = control.stability_margins(loop)
    assert m.gain_margin == pytest.approx(gm, rel=1e-8)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-8, nan_ok=True)
    assert m.phase_margin == pytest.approx(pm, rel=1e-8)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-8, nan_ok=True)
    assert m.ms == pytest.approx(1 / sm, rel=1e-7)
    mt, _ = control.linfnorm(control.feedback(loop, 1), tol=1e-12)
    assert m.mt == pytest.approx(mt, rel=1e-7)


@pytest.mark.parametrize(
    "plant,kp,gm",
    [
        # P control of a plant with G(0) < 0: L(0) = -0.7, the only phase crossover.
        (hinfpi.Plant([-1.0], np.polymul(np.polymul([1, 1], [1, 1]), [0.5, 1])), 0.7, 1 / 0.7),
        # ControlSystems.jl issue 1045: L(0) = -1.145 on an unstable plant; a lower gain margin.
        (hinfpi.Plant([1.145], [-1.0, 2.0, -1.0]), 1.0, 1 / 1.145),
    ],
)
def test_zero_frequency_is_a_phase_crossover_when_l0_is_negative(plant, kp, gm):
    m = hinfpi.margins(plant, kp, 0.0)
    assert m.gain_margin == pytest.approx(gm, rel=1e-12)
    assert m.phase_crossover == 0.0
    pc_gm, pc_pm, _, pc_wpc, _, _ = control.stability_margins(kp * plant.to_control())
    assert (pc_gm, pc_wpc) == (pytest.approx(gm, rel=1e-8), 0.0)
    assert m.phase_margin == pytest.approx(pc_pm, rel=1e-8)
    # With a delay L(0) is unchanged and still the crossover nearest to instability.
    delayed = hinfpi.Plant(plant.num, plant.den, 0.5)
    assert hinfpi.margins(delayed, kp, 0.0).gain_margin == pytest.approx(gm, rel=1e-12)


def test_phase_is_unwrapped_past_minus_360():
    # L = 100/(s+1)^6: |L| = 1 at w = sqrt(100^(1/3) - 1), where arg L = -6 atan(w) < -360°.
    plant = hinfpi.Plant([100.0], np.poly([-1.0] * 6))
    m = hinfpi.margins(plant, 1.0, 0.0)
    w = np.sqrt(100 ** (1 / 3) - 1)
    assert m.gain_crossover == pytest.approx(w, rel=1e-10)
    assert m.phase_margin == pytest.approx(180 - 6 * np.degrees(np.arctan(w)), abs=1e-9)
    # python-control wraps it into [-180, 180).
    _, pm, _, _, _, _ = control.stability_margins(plant.to_control())
    assert m.phase_margin == pytest.approx(pm - 360, abs=1e-7)


def test_least_margin_over_two_gain_crossovers_with_delay():
    # L = kp e^{-τs}/(s² + 2ζs + 1): |L| = 1 where x = w² solves
    # x² - (2 - 4ζ²) x + 1 - kp² = 0; arg L = -atan2(2ζw, 1 - w²) - wτ.
    kp, zeta, tau = 0.5, 0.05, 5.0
    plant = hinfpi.Plant([1.0], [1.0, 2 * zeta, 1.0], tau)
    b = 1 - 2 * zeta**2
    w = np.sqrt(b + np.array([-1, 1]) * np.sqrt(b**2 - 1 + kp**2))
    pm = 180 + np.degrees(-np.arctan2(2 * zeta * w, 1 - w**2) - w * tau)
    assert pm[1] < -180 < pm[0]
    m = hinfpi.margins(plant, kp, 0.0)
    assert m.phase_margin == pytest.approx(pm.min(), abs=1e-8)
    assert m.gain_crossover == pytest.approx(w[np.argmin(pm)], rel=1e-10)
    assert m.delay_margin == pytest.approx(min(np.radians(pm) % (2 * np.pi) / w), rel=1e-9)


def test_least_margin_over_three_gain_crossovers_matches_python_control():
    # The resonance lifts |L| above 1 again: three crossovers, all PMs in (-180°, 180°),
    # where python-control's wrapped values are the unwrapped ones.
    plant = RATIONAL["resonant"]
    m = hinfpi.margins(plant, 0.3, 0.3)
    _, pms, _, _, wcs, _ = control.stability_margins(_pi(0.3, 0.3) * plant.to_control(), True)
    assert len(pms) == 3
    assert m.phase_margin == pytest.approx(pms.min(), rel=1e-8)
    assert m.gain_crossover == pytest.approx(wcs[np.argmin(pms)], rel=1e-8)


def _dense_phase_margin(plant, kp, ki):
    """Independent: arg L unwrapped numerically on a dense grid from w = 1e-5, and
    180° + it at every sign change of |L| - 1 (linear interpolation); the smallest."""
    w = np.geomspace(1e-5, 1e3, 400_001)
    s = 1j * w
    loop = (kp + ki / s) * np.polyval(plant.num, s) / np.polyval(plant.den, s)
    loop *= np.exp(-plant.delay * s)
    phase = np.degrees(np.unwrap(np.angle(loop)))
    d = np.abs(loop) - 1
    k = np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)
    f = d[k] / (d[k] - d[k + 1])
    pm = 180 + phase[k] + f * (phase[k + 1] - phase[k])
    return pm.min(), w[k][np.argmin(pm)], len(k)


def test_phase_margin_of_random_loops_matches_a_dense_unwrapping():
    # Lightly damped plants, some with a delay, under stabilising PI control (with a
    # positive low-frequency gain, so arg L starts at -90° as np.unwrap does).
    rng = np.random.default_rng(7)
    several = 0
    checked = 0
    while checked < 40:
        w0, zeta, lag = 10 ** rng.uniform(-1, 1), rng.uniform(0.02, 0.4), 10 ** rng.uniform(-1, 1)
        zeros = -(10 ** rng.uniform(-1, 1, size=rng.integers(0, 3)))
        num = np.atleast_1d(np.poly(zeros)) * 10 ** rng.uniform(-1, 1)
        den = np.polymul([1, 2 * zeta * w0, w0**2], [lag, 1])
        delay = rng.choice([0.0, 10 ** rng.uniform(-1, 0.5)])
        plant = hinfpi.Plant(num, den, delay)
        kp = rng.uniform(0.1, 2) * den[-1] / num[-1]
        ki = kp * 10 ** rng.uniform(-1.5, 0.5) / lag
        # Proper, stable, and crossing over well within the dense grid.
        tail = abs(kp * np.polyval(num, 1e3j) / np.polyval(den, 1e3j))
        if len(num) >= len(den) or tail > 0.5 or hinfpi.abscissa(plant, kp, ki) >= 0:
            continue
        checked += 1
        pm, w_gc, crossings = _dense_phase_margin(plant, kp, ki)
        m = hinfpi.margins(plant, kp, ki)
        assert m.phase_margin == pytest.approx(pm, abs=1e-3), (plant, kp, ki)
        assert m.gain_crossover == pytest.approx(w_gc, rel=1e-4)
        several += crossings > 1
    assert several >= 5
