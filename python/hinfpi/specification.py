"""The specification: a settling time or a decay rate sigma, read for one
plant or a family, with the limits that keep the computation meaningful."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ._arrays import real_number
from .errors import ArgumentError
from .plant import Plant, plant_frequencies
from .roots import max_decay

__all__ = [
    "specification",
    "joint_specification",
    "settling_sigma",
    "SETTLING_RULE",
    "STABILITY_MARGIN",
    "MAX_SIGMA_DELAY",
    "MAX_SIGMA_SCALE",
]

#: How a settling time becomes a decay rate.
SETTLING_RULE = (
    "sigma = ln(1/band)/Ts with band = 0.02: every closed-loop mode decays at least like "
    "exp(-sigma t), which falls to 2 % at Ts (ln 50 = 3.91; textbooks round it to 4)"
)

#: Largest ``sigma * delay`` accepted. On the shifted line ``s = -sigma + jω``
#: the delay term of the quasi-polynomial carries ``exp(sigma * delay)``;
#: ``e^500 ≈ 1e217`` still leaves the products inside the float range, and no
#: PI reaches a decay of more than a few times ``1/delay`` anyway.
MAX_SIGMA_DELAY = 500.0
#: Largest sigma accepted, as a multiple of the plant's fastest frequency
#: scale (its largest pole or zero modulus, or 1/delay; 1 if it has none):
#: the shifted polynomial's coefficients grow like sigma**degree.
MAX_SIGMA_SCALE = 1e6
#: The default margin of a family is halved at most this many times until
#: one PI reaches it for every member (2^-30: a margin of nothing).
MAX_HALVINGS = 30
#: "Stability only" in a design: every root left of ``-STABILITY_MARGIN`` times
#: the fastest decay any PI reaches (see :func:`specification`).
STABILITY_MARGIN = 0.1


def settling_sigma(settling_time: float, band: float = 0.02) -> float:
    """The decay ``sigma = ln(1/band) / Ts`` that the envelope rule asks for.

    Parameters
    ----------
    settling_time : float
        ``Ts > 0``.
    band : float
        The relative band, in (0, 1).
    """
    settling_time = real_number(settling_time, "settling_time")
    if settling_time <= 0:
        raise ArgumentError(f"settling_time: must be > 0, got {settling_time}")
    band = real_number(band, "band")
    if not 0 < band < 1:
        raise ArgumentError(f"band: must lie in (0, 1), got {band}")
    return math.log(1.0 / band) / settling_time


def _sigma_limit(plant: Plant) -> tuple[float, str]:
    """The largest sigma accepted for `plant`, and why."""
    limit = MAX_SIGMA_SCALE * max(plant_frequencies(plant)[1])
    why = f"{MAX_SIGMA_SCALE:g} times its fastest frequency scale"
    if plant.has_delay and MAX_SIGMA_DELAY / plant.delay < limit:
        limit, why = MAX_SIGMA_DELAY / plant.delay, f"sigma * delay <= {MAX_SIGMA_DELAY:g}"
    return limit, why


def specification(
    plant: Plant, settling_time: Any, sigma: Any, *, design: bool = False
) -> tuple[float, float | None, str]:
    """(sigma, target settling time, rule) from one of the two, or sigma = 0.

    Parameters
    ----------
    plant : Plant
    settling_time, sigma : float or None
        At most one of them. sigma must be finite, ``>= 0`` and at most
        :func:`_sigma_limit` (``sigma * delay <= MAX_SIGMA_DELAY``, and
        ``MAX_SIGMA_SCALE`` times the plant's fastest frequency scale); a
        settling time must give such a sigma.
    design : bool
        For a design (catalogue, optimum), read sigma = 0, given or by
        default, as ``STABILITY_MARGIN`` times the fastest decay any PI
        reaches (:func:`hinfpi.max_decay`). J = sup |S| alone rewards weak
        control: over the stability region of a stable plant its infimum is
        J = 1, approached as kp, ki -> 0 (L -> 0), where the integrator
        leaves a closed-loop root at s = 0 -- not a stabilising controller;
        and the seed's boundary candidates would carry a root pair on the
        imaginary axis (undamped, never settling, with no finite simulation
        horizon). With the margin every candidate and the optimum decay, and
        the rule says by how much.
    """
    if settling_time is not None and sigma is not None:
        raise ArgumentError("settling_time, sigma: give one of them, not both")
    limit, why = _sigma_limit(plant)
    if settling_time is not None:
        sig, target, rule = settling_sigma(settling_time), float(settling_time), SETTLING_RULE
        if not target > plant.delay:
            # The output cannot move before the delay: nothing settles by then.
            raise ArgumentError(
                f"settling_time: must exceed the delay {plant.delay:.4g}, got {target:.4g}"
            )
        if sig > limit:
            raise ArgumentError(
                f"settling_time: must be >= {settling_sigma(limit):.4g} for this plant "
                f"(sigma = ln(50)/Ts <= {limit:.4g}: {why}), got {target:.4g}"
            )
        return sig, target, rule
    sig = 0.0 if sigma is None else real_number(sigma, "sigma", minimum=0.0)
    if sig > limit:
        raise ArgumentError(f"sigma: must be <= {limit:.4g} for this plant ({why}), got {sig:.4g}")
    if sig > 0:
        return sig, None, "sigma given directly"
    if not design:
        return 0.0, None, "sigma = 0 (stability only)"
    reach = max_decay(plant).sigma
    if not reach > 0:
        raise ArgumentError("plant: no PI stabilises it (see hinfpi.max_decay)")
    return (
        STABILITY_MARGIN * reach,
        None,
        f"stability with a margin: sigma = {STABILITY_MARGIN:g} x the fastest decay any PI "
        f"reaches ({reach:.4g})",
    )


def joint_specification(
    plants: Sequence[Plant], settling_time: Any, sigma: Any, *, design: bool = False
) -> tuple[float, float | None, str]:
    """:func:`specification` for every member of a family (each is checked);
    the least sigma. Only the default decay of a design differs between
    members: it is then the slowest member's margin."""
    specs = [specification(p, settling_time, sigma, design=design) for p in plants]
    sig, target, rule = min(specs, key=lambda s: s[0])
    if len(plants) > 1 and len({s[0] for s in specs}) > 1:
        rule += ", of the slowest plant"
    if design and len(plants) > 1 and settling_time is None and not sigma:
        # The default margin: one PI for every member may reach less than
        # the slowest member does alone.
        from .family import Family
        from .region import region

        family = Family(list(plants))
        if region(family, 0.0).empty:
            raise ArgumentError("plants: no PI stabilises every member of the family")
        halved = 0
        while region(family, sig).empty and halved < MAX_HALVINGS:
            sig, halved = 0.5 * sig, halved + 1
        if halved:
            rule += f", halved {halved} times until one PI reaches it for every member"
    return sig, target, rule
