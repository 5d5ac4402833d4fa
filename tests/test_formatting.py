"""The plant as engineers write it: hand-written strings, and the written
form evaluated back against the plant."""

import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import hinfpi
from hinfpi import Plant, format_plant
from hinfpi.formatting import format_polynomial


@pytest.mark.parametrize(
    "plant, text",
    [
        (hinfpi.examples.cstr(), "1.308 e^{-4.896 s} / ((13.515 s + 1)(6.241 s + 1))"),
        (Plant([1.0], [1.0, 0.0]), "1 / s"),
        (Plant([0.5], [2.0, 1.0, 0.0], 3.0), "0.5 e^{-3 s} / (s (2 s + 1))"),
        (Plant([1.0], [1.0, 0.2, 1.0]), "1 / (s^2 + 0.2 s + 1)"),
        (Plant([4.0], [1.0, 0.4, 4.0], 0.1), "e^{-0.1 s} / (0.25 s^2 + 0.1 s + 1)"),
        (Plant([-2.0, 1.0], np.polymul([1, 1], [5, 1])), "(-2 s + 1) / ((5 s + 1)(s + 1))"),
        (Plant([1.0], np.poly([-1, -1, -1, -1]), 0.5), "e^{-0.5 s} / (s + 1)^4"),
        (Plant([2.0], [10.0, -1.0], 1.0), "2 e^{-1 s} / (10 s - 1)"),
        (Plant([-2.0], [5.0, 1.0], 3.0), "-2 e^{-3 s} / (5 s + 1)"),
        (Plant([3.0, 0.0], [1.0, 3.0, 2.0]), "1.5 s / ((s + 1)(0.5 s + 1))"),
        # Found by a hostile test: written as three quadratics, in polynomial
        # form, and with a "- 0 s" term.
        (Plant([1.0], np.poly([-1.0] * 6)), "1 / (s + 1)^6"),
        (Plant([1.0], np.polymul([2000, 1], [1500, 1])), "1 / ((2000 s + 1)(1500 s + 1))"),
        (Plant([1.0], [1.0, 0.0, 1.0]), "1 / (s^2 + 1)"),
        (Plant([1.0], np.poly([-1e-3] * 3)), "1e+09 / (1000 s + 1)^3"),
    ],
    ids=[
        "cstr",
        "integrator",
        "integrating-lag",
        "resonant",
        "resonant-delay",
        "rhp-zero",
        "repeated",
        "unstable",
        "negative-gain",
        "zero-at-origin",
        "sixfold",
        "slow",
        "undamped",
        "slow-triple",
    ],
)
def test_hand_written(plant, text):
    assert format_plant(plant) == text == str(plant)


def test_polynomial_form():
    assert format_polynomial(np.array([84.347115, 19.756, 1.0])) == "84.347 s^2 + 19.756 s + 1"
    assert format_polynomial(np.array([-1.0, 0.0, 2.5, -3.0])) == "-s^3 + 2.5 s - 3"


def test_falls_back_to_polynomials_when_the_factors_cannot_be_written(monkeypatch):
    monkeypatch.setattr("hinfpi.formatting._factor", lambda poly, zeros: None)
    text = format_plant(hinfpi.examples.cstr())
    assert text == "1.308 e^{-4.896 s} / (84.347 s^2 + 19.756 s + 1)"


def _evaluate(text: str, s: complex) -> complex:
    """The written form as a Python expression, evaluated at s."""
    expr = re.sub(r"e\^\{(-[\d.e+-]+) s\}", r"exp(\1*s)", text)
    expr = expr.replace("^", "**")
    expr = re.sub(r"(?<=[\d)])\s+(?=[(se])", "*", expr)  # juxtaposition is a product
    expr = re.sub(r"(?<=s)\s+(?=\()", "*", expr)
    expr = re.sub(r"(?<=\))\s*(?=\()", "*", expr)
    return complex(eval(expr, {"exp": np.exp, "s": s}))  # noqa: S307 (our own output)


@settings(max_examples=60, deadline=None)
@given(
    k=st.floats(0.1, 10) | st.floats(-10, -0.1),
    poles=st.lists(st.floats(-5.0, -0.05) | st.floats(0.05, 5.0), min_size=1, max_size=4),
    zero=st.none() | st.floats(-3.0, -0.1) | st.floats(0.1, 3.0),
    delay=st.sampled_from([0.0, 0.7]),
)
def test_written_form_evaluates_to_the_plant(k, poles, zero, delay):
    # Keep the roots apart (clustering merges roots within 1e-3); with a
    # delay the plant must be strictly proper.
    roots = np.array(sorted(poles))
    assume(len(roots) == 1 or np.min(np.diff(roots)) >= 0.05)
    assume(delay == 0 or zero is None or len(roots) > 1)
    num = [k] if zero is None else k * np.poly([zero])
    plant = Plant(num, np.poly(roots), delay)
    text = format_plant(plant)
    for s in (0.3j, 1.1 + 0.7j, -0.02 + 2.0j):
        want = plant.freqresp(np.array([s.imag]))[0] if s.real == 0 else None
        got = _evaluate(text, s)
        direct = np.polyval(plant.num, s) / np.polyval(plant.den, s) * np.exp(-delay * s)
        assert got == pytest.approx(direct, rel=2e-4), text
        if want is not None:
            assert got == pytest.approx(want, rel=2e-4), text
