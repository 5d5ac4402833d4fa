import control
import numpy as np
import pytest

import hinfpi


def test_cstr_is_the_seed_plant():
    p = hinfpi.examples.cstr()
    w = np.array([0.0, 0.05, 0.3, 2.0])
    s = 1j * w
    ref = 1.308 * np.exp(-4.896 * s) / ((13.515 * s + 1) * (6.241 * s + 1))
    np.testing.assert_allclose(p.freqresp(w), ref, rtol=1e-13)


def test_fopdt_sopdt():
    np.testing.assert_allclose(
        hinfpi.Plant.fopdt(2, 3, 1).freqresp(0.5), 2 * np.exp(-0.5j) / (1.5j + 1)
    )
    p = hinfpi.Plant.sopdt(2, 3, 4, 1)
    np.testing.assert_allclose(p.den, [12, 7, 1])
    assert p.delay == 1.0


def test_leading_zeros_are_dropped():
    p = hinfpi.Plant([0, 0, 1, 2], [1, 3, 2])
    np.testing.assert_array_equal(p.num, [1, 2])
    assert p.relative_degree == 1


def test_from_control_tf_and_ss():
    tf = control.tf([1, 2], [1, 3, 5])
    a = hinfpi.Plant.from_control(tf, delay=0.7)
    b = hinfpi.Plant.from_control(control.ss(tf), delay=0.7)
    w = np.logspace(-2, 2, 9)
    ref = np.polyval([1, 2], 1j * w) / np.polyval([1, 3, 5], 1j * w) * np.exp(-0.7j * w)
    np.testing.assert_allclose(a.freqresp(w), ref, rtol=1e-12)
    np.testing.assert_allclose(b.freqresp(w), ref, rtol=1e-9)


def _decimal_response(num, den, w):
    """num(jw)/den(jw) in decimal arithmetic, 40 digits and exponents far past
    a double's: the reference where w^degree overflows."""
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec, ctx.Emax, ctx.Emin = 40, 10**6, -(10**6)

        def at(p):
            re, im = Decimal(0), Decimal(0)
            x = Decimal(w)
            for c in p:  # (re + j im)(j x) + c
                re, im = -im * x + Decimal(c), re * x
            return re, im

        (a, b), (c, d) = at(num), at(den)
        n2 = c * c + d * d
        return complex(float((a * c + b * d) / n2), float((b * c - a * d) / n2))


@pytest.mark.parametrize(
    ("num", "den", "w"),
    [
        ([1e300], [1.0, 0.2, 1.0], 1e160),
        ([1.0], [1.0, 0.2, 1.0], 1e200),
        ([2.0, 1.0], [1.0, 3.0, 3.0, 1.0, 0.5, 1.0], 1e70),
        ([1.0, 0.0, 4.0], [3.0, 1.0, 2.0, 1.0], 1e110),
        ([1.0], [1.0, 1.0], 1e300),
    ],
)
def test_response_where_the_polynomials_overflow(num, den, w):
    # num(jw) or den(jw) beyond 1e308 gave NaN (the first: true -1e-20).
    got = hinfpi.Plant(num, den).freqresp([w])[0]
    want = _decimal_response(num, den, w)
    assert np.isfinite(got)
    assert got.real == pytest.approx(want.real, rel=1e-12, abs=1e-12 * abs(want))
    assert got.imag == pytest.approx(want.imag, rel=1e-12, abs=1e-12 * abs(want))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_pade_matches_python_control(n):
    p = hinfpi.Plant([1.0], [1.0, 1.0], 2.5).approximate(hinfpi.Pade(n))
    pn, pd = control.pade(2.5, n)
    ref = control.tf([1.0], [1.0, 1.0]) * control.tf(pn, pd)
    w = np.logspace(-2, 1.5, 20)
    np.testing.assert_allclose(p.freqresp(w), ref(1j * w), rtol=1e-10)


def _formula(kind, x):
    return {
        "pade-cascade": (1 - x + x**2 / 3) / (1 + x + x**2 / 3),
        "laguerre": (1 - x) / (1 + x),
        "kautz": (1 - x + x**2 / 2) / (1 + x + x**2 / 2),
    }[kind]


@pytest.mark.parametrize(
    "model", [hinfpi.PadeCascade(2), hinfpi.PadeCascade(3), hinfpi.Laguerre(4), hinfpi.Kautz(3)]
)
def test_section_models_follow_their_formulas(model):
    tau, n = 4.896, model.order
    plant = hinfpi.Plant([1.308], np.polymul([13.515, 1], [6.241, 1]), tau)
    approx = plant.approximate(model)
    assert approx.delay == 0.0
    w = np.logspace(-3, 1, 25)
    s = 1j * w
    ref = (
        1.308
        / ((13.515 * s + 1) * (6.241 * s + 1))
        * _formula(model.method, s * tau / (2 * n)) ** n
    )
    np.testing.assert_allclose(approx.freqresp(w), ref, rtol=1e-10)
    # All-pass: the magnitude is the rational part's.
    np.testing.assert_allclose(np.abs(approx.freqresp(w)), np.abs(plant.freqresp(w)), rtol=1e-10)


def test_seed_eq6_is_the_pade_cascade_with_positive_delay():
    # The seed's eq. 6 with the typo fixed: the cascade approximates exp(-4.896 s), so at low
    # frequency its phase lag is 4.896·w.
    approx = hinfpi.examples.cstr().approximate(hinfpi.PadeCascade(2))
    w = 1e-3
    s = 1j * w
    rational = 1.308 / ((13.515 * s + 1) * (6.241 * s + 1))
    assert np.angle(approx.freqresp(w) / rational) == pytest.approx(-4.896 * w, rel=1e-6)


def test_plant_serialises():
    p = hinfpi.examples.cstr()
    d = p.to_dict()
    assert hinfpi.Plant(d["num"], d["den"], d["delay"]) == p
    assert '"delay": 4.896' in p.to_json()
