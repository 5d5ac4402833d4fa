"""Plants written as engineers write them.

``1.308 e^{-4.896 s} / ((13.515 s + 1)(6.241 s + 1))``: a gain, the dead time,
and time-constant factors, as in Skogestad & Postlethwaite:

* a stable real root gives ``(T s + 1)``, an unstable pole ``(T s - 1)``, a
  right-half-plane zero ``(-T s + 1)``;
* a complex pair gives ``(a s^2 + b s + 1)``;
* a root at the origin gives ``s`` (``1/s`` for an integrator);
* repeated factors get a power: ``(s + 1)^4``.

When the factors do not rebuild the polynomial to a relative 1e-9 (roots of
a badly conditioned polynomial), the polynomial is written out instead.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .plant import Plant

__all__ = ["format_plant", "format_polynomial"]

#: Significant digits of every number written.
DIGITS = 5
#: Roots closer than these (relative) are tried as one repeated root, the
#: widest first: a root of multiplicity m is perturbed by about eps^(1/m)
#: (2e-3 for m = 6), and a grouping is kept only if it rebuilds the
#: polynomial, which a grouping of distinct roots does not.
CLUSTERS = (3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-6, 0.0)
#: A complex pair with a damping ratio below this is written undamped.
UNDAMPED = 1e-9
#: Relative error allowed when the factors rebuild the polynomial.
REBUILD = 1e-9


def _num(x: float) -> str:
    return f"{x:.{DIGITS}g}"


def _coef(c: float, power: str) -> str:
    """``c`` times ``power`` with a unit coefficient left out: "s", "2.5 s^2"."""
    if not power:
        return _num(c)
    if np.isclose(c, 1.0, rtol=10.0**-DIGITS, atol=0.0):
        return power
    if np.isclose(c, -1.0, rtol=10.0**-DIGITS, atol=0.0):
        return f"-{power}"
    return f"{_num(c)} {power}"


def _power(k: int) -> str:
    return "" if k == 0 else "s" if k == 1 else f"s^{k}"


def format_polynomial(coefs: NDArray[np.float64]) -> str:
    """``84.347 s^2 + 19.756 s + 1`` from coefficients, highest power first."""
    deg = len(coefs) - 1
    terms = [(c, deg - i) for i, c in enumerate(coefs) if c != 0]
    if not terms:
        return "0"
    out = ""
    for j, (c, k) in enumerate(terms):
        text = _coef(abs(c), _power(k))
        if j == 0:
            out = ("-" if c < 0 else "") + text
        else:
            out += (" - " if c < 0 else " + ") + text
    return out


def _clusters(roots: NDArray[np.complex128], tol: float) -> list[tuple[complex, int]]:
    """Roots grouped into (mean, multiplicity), slowest first; the mean of a
    cluster is accurate where each perturbed multiple root is not."""
    left = sorted(roots, key=lambda r: (abs(r), r.real, abs(r.imag)))
    out: list[tuple[complex, int]] = []
    while left:
        r = left.pop(0)
        near = [x for x in left if abs(x - r) <= tol * abs(r)]
        for x in near:
            left.remove(x)
        out.append((complex(np.mean([r, *near])), 1 + len(near)))
    return out


def _factor(poly: NDArray[np.float64], zeros: bool) -> tuple[float, list[str], NDArray] | None:
    """Split ``poly`` into a gain and time-constant factors, with the widest
    grouping of near roots (:data:`CLUSTERS`) that rebuilds it.

    Returns the gain, the factors' text and gain × factors, or None when no
    grouping rebuilds ``poly`` to a relative :data:`REBUILD`. ``zeros``
    picks the right-half-plane convention of numerators.
    """
    poly = np.asarray(poly, dtype=float)
    nz = np.flatnonzero(poly)
    roots = np.roots(poly[: nz[-1] + 1])
    # Compared in s = rho x, rho the roots' geometric mean modulus, so that
    # every coefficient counts (those of (1000 s + 1)^3 span nine decades).
    rho = abs(poly[nz[-1]] / poly[nz[0]]) ** (1.0 / max(nz[-1] - nz[0], 1))
    weight = rho ** np.arange(len(poly) - 1, -1, -1, dtype=float)
    for tol in CLUSTERS:
        found = _grouped(poly, roots, tol, zeros)
        if found is not None:
            error = np.abs((found[2] - poly) * weight).max()
            if error <= REBUILD * np.abs(poly * weight).max():
                return found
    return None


def _grouped(
    poly: NDArray[np.float64], roots: NDArray[np.complex128], tol: float, zeros: bool
) -> tuple[float, list[str], NDArray] | None:
    nz = np.flatnonzero(poly)
    origin = len(poly) - 1 - nz[-1]  # trailing zeros: roots at s = 0
    texts: list[str] = []
    rebuilt = np.array([1.0])
    for r, m in _clusters(roots, tol):
        if abs(r.imag) <= 1e-3 * abs(r):
            T = 1.0 / abs(r.real)
            if r.real < 0:  # stable: (T s + 1)
                f, text = np.array([T, 1.0]), f"({_coef(T, 's')} + 1)"
            elif zeros:  # right-half-plane zero: (-T s + 1)
                f, text = np.array([-T, 1.0]), f"({_coef(-T, 's')} + 1)"
            else:  # unstable pole: (T s - 1)
                f, text = np.array([T, -1.0]), f"({_coef(T, 's')} - 1)"
        elif r.imag > 0:
            w2 = abs(r) ** 2
            a, b = 1.0 / w2, -2.0 * r.real / w2
            f = np.array([a, b, 1.0])
            zeta = b / (2.0 * np.sqrt(a))
            b_text = (
                ""
                if abs(zeta) < UNDAMPED
                else f" + {_coef(b, 's')}"
                if b > 0
                else f" - {_coef(-b, 's')}"
            )
            text = f"({_coef(a, 's^2')}{b_text} + 1)"
        else:
            continue  # the conjugate of a pair already written
        texts.append(text if m == 1 else f"{text}^{m}")
        for _ in range(m):
            rebuilt = np.polymul(rebuilt, f)
    if origin:
        texts.insert(0, _power(origin))
        rebuilt = np.polymul(rebuilt, np.r_[1.0, np.zeros(origin)])
    if len(rebuilt) != len(poly):
        return None
    gain = poly[nz[-1]] / rebuilt[nz[-1]]
    return gain, texts, gain * rebuilt


def _product(texts: list[str]) -> str:
    """``(T1 s + 1)(T2 s + 1)``; a lone ``s`` is spaced from what follows."""
    out = ""
    for t in texts:
        out += (" " if out and (out[-1] != ")" or not t.startswith("(")) else "") + t
    return out


def format_plant(plant: Plant) -> str:
    """The plant in gain / time-constant form, e.g.
    ``1.308 e^{-4.896 s} / ((13.515 s + 1)(6.241 s + 1))``.

    Falls back to the polynomial form ``(num) / (den)`` when the factors do
    not rebuild the polynomials to a relative 1e-9.
    """
    delay = f"e^{{-{_num(plant.delay)} s}}" if plant.has_delay else ""
    num, den = _factor(plant.num, True), _factor(plant.den, False)
    if num is None or den is None:
        top = format_polynomial(plant.num)
        top = f"({top})" if len(np.flatnonzero(plant.num)) > 1 else top
        top = f"{top} {delay}" if delay else top
        bottom = format_polynomial(plant.den)
        return f"{top} / ({bottom})" if len(np.flatnonzero(plant.den)) > 1 else f"{top} / {bottom}"
    gain, top_factors = num[0] / den[0], _product(num[1])
    rest = " ".join(x for x in (delay, top_factors) if x)
    if rest and np.isclose(abs(gain), 1.0, rtol=10.0**-DIGITS, atol=0.0):
        top = ("-" if gain < 0 else "") + rest
    else:
        top = " ".join(x for x in (_num(gain), rest) if x)
    if not den[1]:
        return top
    bottom = _product(den[1])
    return f"{top} / ({bottom})" if len(den[1]) > 1 else f"{top} / {bottom}"
