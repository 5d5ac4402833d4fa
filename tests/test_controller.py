"""PI forms: parallel, ideal (Kc, Ti), proportional band and reset rate."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hinfpi
from hinfpi import PI
from hinfpi.errors import ArgumentError, ArgumentTypeError


def test_hand_values():
    # Kc = 2, Ti = 10 s: ki = Kc/Ti = 0.2; PB = 100/2 = 50 %; 0.1 repeats/s = 6 repeats/min.
    c = PI.ideal(2.0, 10.0)
    assert (c.kp, c.ki) == (2.0, pytest.approx(0.2))
    assert c.Kc == 2.0 and c.Ti == pytest.approx(10.0) and c.ti("min") == pytest.approx(1 / 6)
    assert c.PB == pytest.approx(50.0)
    assert c.reset_rate() == pytest.approx(0.1) and c.reset_rate("min") == pytest.approx(6.0)
    # Ti = 10 min is 600 s: ki = 2/600.
    assert PI.ideal(2.0, 10.0, time_unit="min").ki == pytest.approx(2.0 / 600.0)
    # PB 50 %, 6 repeats per minute: the same controller as above.
    b = PI.from_band(50.0, 6.0, time_unit="min")
    assert b.kp == pytest.approx(2.0) and b.ki == pytest.approx(0.2)
    # The CSTR's optimum as a DCS takes it: Kc = 0.2546, Ti = 0.2546/0.02103 = 12.107 s.
    assert PI(0.2546, 0.02103).Ti == pytest.approx(12.1065, abs=1e-4)


def test_numpy_numbers_are_numbers():
    assert PI.ideal(np.int64(2), np.int64(10)).ki == pytest.approx(0.2)
    assert PI.ideal(2.0, np.float32(10.0)).ki == pytest.approx(0.2)


def test_p_and_pure_integral_controllers():
    p = PI(1.5, 0.0)
    assert p.Ti == math.inf and p.reset_rate() == 0.0
    assert PI.ideal(1.5, math.inf) == p and PI.from_band(100 / 1.5, 0.0) == PI(1.5, 0.0)
    d = p.to_dict("min")
    assert d["Ti"] is None and d["reset_rate"] == 0.0 and d["time_unit"] == "min"
    assert '"Ti": null' in p.to_json()
    i = PI(0.0, 0.1)  # integral action only: no ideal form
    assert i.Ti == 0.0 and i.PB == math.inf and i.reset_rate() == math.inf


@given(
    kc=st.floats(1e-3, 1e3) | st.floats(-1e3, -1e-3),
    ti=st.floats(1e-2, 1e4),
    unit=st.sampled_from(["s", "min"]),
)
def test_round_trips(kc, ti, unit):
    c = PI.ideal(kc, ti, time_unit=unit)
    assert c.Kc == kc and c.ti(unit) == pytest.approx(ti, rel=1e-12)
    back = PI.from_band(c.PB, c.reset_rate(unit), time_unit=unit) if kc > 0 else c
    assert back.kp == pytest.approx(c.kp, rel=1e-12) and back.ki == pytest.approx(c.ki, rel=1e-12)


@pytest.mark.parametrize(
    "build, exc, word",
    [
        (lambda: PI.ideal(1.0, 0.0), ArgumentError, "Ti"),
        (lambda: PI.ideal(1.0, -3.0), ArgumentError, "Ti"),
        (lambda: PI.ideal(1.0, "10"), ArgumentTypeError, "Ti"),
        (lambda: PI.ideal(math.nan, 1.0), ArgumentError, "Kc"),
        (lambda: PI.ideal(1.0, 1.0, time_unit="h"), ArgumentError, "time_unit"),
        (lambda: PI.from_band(0.0, 1.0), ArgumentError, "PB"),
        (lambda: PI.from_band(50.0, -1.0), ArgumentError, "reset_rate"),
        (lambda: PI(True, 1.0), ArgumentTypeError, "kp"),
        (lambda: PI(1.0, math.inf), ArgumentError, "ki"),
        (lambda: PI.ideal(2.0, 1e-320), ArgumentError, "Ti"),
        (lambda: PI.from_band(1e-320, 1.0), ArgumentError, "PB"),
        (lambda: PI.ideal(2.0, 10.0, time_unit=["s"]), ArgumentError, "time_unit"),
        (lambda: PI(1.0, 1.0).ti("h"), ArgumentError, "time_unit"),
    ],
)
def test_bad_settings_are_named(build, exc, word):
    with pytest.raises(exc, match=word):
        build()


def test_analysis_functions_take_a_controller_in_ideal_form():
    plant = hinfpi.examples.cstr()
    c = PI.ideal(0.2546, 12.1065)
    kp, ki = c.kp, c.ki
    assert hinfpi.margins(plant, c) == hinfpi.margins(plant, kp, ki)
    np.testing.assert_array_equal(
        hinfpi.step_response(plant, c).y, hinfpi.step_response(plant, kp, ki).y
    )
    assert hinfpi.sensitivity_peak(plant, c)[0] == hinfpi.sensitivity_peak(plant, kp, ki)[0]
    assert hinfpi.abscissa(plant, c) == hinfpi.abscissa(plant, kp, ki)
    with pytest.raises(ArgumentError, match="ki"):
        hinfpi.margins(plant, c, 0.1)
    with pytest.raises(ArgumentTypeError, match="ki"):
        hinfpi.margins(plant, 0.25)


def test_catalogue_takes_controllers_in_ideal_form():
    plant = hinfpi.examples.cstr()
    ideal = [PI.ideal(0.3, 12.0), PI.ideal(0.5, 11.0, time_unit="s")]
    cat = hinfpi.catalogue(plant, sigma=0.03, placement=ideal, optimum=False)
    pairs = hinfpi.catalogue(
        plant, sigma=0.03, placement=[(0.3, 0.025), (0.5, 0.5 / 11.0)], optimum=False
    )
    assert [c.kp for c in cat.candidates] == [c.kp for c in pairs.candidates]
    assert [c.ki for c in cat.candidates] == pytest.approx([c.ki for c in pairs.candidates])
    assert [c.J for c in cat.candidates] == pytest.approx([c.J for c in pairs.candidates])
    assert cat.candidates[0].pi.Ti == pytest.approx(12.0)
