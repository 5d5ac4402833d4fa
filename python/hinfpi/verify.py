"""A design for a family checked beyond the samples it was made on.

A family sampled from continuous ranges is only its samples: between them
the region can be smaller and J larger, and as a dead time grows stability
can switch more than once, so the end members prove nothing about the
interval between them. :func:`verify` checks a controller on a finer sample
of the ranges, and certifies every uncertain delay interval exactly with the
delay margin: a loop stable at delay ``L0`` stays stable for every delay in
``[L0, L0 + DM)``, DM its delay margin, and at ``L0 + DM`` a root pair sits
on the imaginary axis (|L| = 1 there, and only the phase moves with the delay).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ._arrays import real_number
from ._json import dumps, jsonable
from .checks import check_spec
from .criterion import sensitivity_peak
from .errors import ArgumentTypeError
from .family import Family
from .margins import margins
from .region import contains_quietly
from .responses import step_response
from .roots import abscissa

__all__ = [
    "Verification",
    "DelayInterval",
    "verify",
    "member_check",
    "J_TOLERANCE",
    "FACTOR",
    "EDGE",
]

#: A controller whose worst J on the finer sample exceeds the design
#: sample's by more than this fraction is flagged.
J_TOLERANCE = 0.01
#: How much finer the verification samples the ranges.
FACTOR = 4
#: A root this far right of ``-sigma`` (relative to sigma, or to 1e-3 for
#: sigma = 0) still counts as on the edge: candidates placed on the boundary
#: have a root exactly there, to rounding.
EDGE = 1e-6


@dataclass(frozen=True)
class DelayInterval:
    """Stability over a delay interval, certified by the delay margin.

    Attributes
    ----------
    members : tuple of str
        The members that share one rational part and differ in delay.
    delays : (lo, hi)
        The delay interval they span.
    delay_margin : float
        The delay margin at ``lo`` (0 when the loop is unstable there).
    stable : bool
        True when the loop is stable for every delay in ``[lo, hi]``:
        stable at ``lo`` and ``lo + delay_margin > hi``.
    first_unstable : float or None
        Otherwise the least delay of the interval at which it is not stable
        (``lo``, or ``lo + delay_margin``, where a root is on the axis).
    """

    members: tuple[str, ...]
    delays: tuple[float, float]
    delay_margin: float
    stable: bool
    first_unstable: float | None


@dataclass(frozen=True)
class Verification:
    """One controller checked on a finer sample of a family's ranges.

    Attributes
    ----------
    kp, ki, sigma : float
    samples : int
        Members of the finer sample (the family itself for explicit members).
    J : float
        Worst-case J over the family's own members.
    fine_J : float
        Worst-case J over the finer sample; ``worst`` names the member that
        attains it and ``worst_params`` gives its parameters.
    outside : tuple of str
        Members of the finer sample for which a closed-loop root lies right
        of ``-sigma`` (by more than :data:`EDGE`; a root on the edge, as a
        boundary candidate has, counts as inside).
    delays : tuple of DelayInterval
        Every delay interval of the finer sample (members differing only in
        delay), certified for stability (sigma = 0) by the delay margin.
    """

    kp: float
    ki: float
    sigma: float
    samples: int
    J: float
    fine_J: float
    worst: str
    worst_params: dict[str, float]
    outside: tuple[str, ...]
    delays: tuple[DelayInterval, ...]

    @property
    def leaves_region(self) -> bool:
        """Outside the D-region for some member of the finer sample, or
        unstable somewhere in a delay interval."""
        return bool(self.outside) or not all(d.stable for d in self.delays)

    @property
    def j_worse(self) -> bool:
        """The finer sample's worst J exceeds the design sample's by more
        than :data:`J_TOLERANCE`."""
        return not self.fine_J <= (1.0 + J_TOLERANCE) * self.J

    @property
    def flagged(self) -> bool:
        return self.leaves_region or self.j_worse

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                **asdict(self),
                "leaves_region": self.leaves_region,
                "j_worse": self.j_worse,
                "flagged": self.flagged,
            }
        )

    def to_json(self) -> str:
        return dumps(self.to_dict())

    def summary(self) -> str:
        """One line for a terminal or a report."""
        head = (
            f"worst of {self.samples} sampled plants: {self.worst}, J = {self.fine_J:.4g} "
            f"(design sample {self.J:.4g})"
        )
        notes = []
        if self.outside:
            notes.append(f"leaves the region for {len(self.outside)} (e.g. {self.outside[0]})")
        for d in self.delays:
            if not d.stable:
                lo, hi = d.delays
                notes.append(f"unstable at delay {d.first_unstable:.4g} in [{lo:g}, {hi:g}]")
                break
        if self.j_worse:
            notes.append(f"J worse by more than {100 * J_TOLERANCE:g} %")
        return head + ("; FLAGGED: " + "; ".join(notes) if notes else "; verified")


def _delay_intervals(family: Family, kp: float, ki: float) -> tuple[DelayInterval, ...]:
    """The delay-margin certificate of each group of members that share a
    rational part and span more than one delay."""
    groups: dict[tuple[bytes, bytes], list[int]] = {}
    for k, p in enumerate(family):
        groups.setdefault((p.num.tobytes(), p.den.tobytes()), []).append(k)
    out = []
    for idx in groups.values():
        delays = [family[k].delay for k in idx]
        lo, hi = min(delays), max(delays)
        if not hi > lo:
            continue
        first = family[idx[int(np.argmin(delays))]]
        if not bool(contains_quietly(first, kp, ki)):
            dm, ok, at = 0.0, False, lo
        else:
            dm = margins(first, kp, ki).delay_margin
            ok = lo + dm > hi
            at = None if ok else lo + dm
        names = tuple(family.names[k] for k in idx)
        out.append(DelayInterval(names, (lo, hi), float(dm), bool(ok), at))
    return tuple(out)


def verify(
    family: Family,
    kp: float,
    ki: float,
    *,
    sigma: float = 0.0,
    zeta: float | None = None,
    w1: float = math.inf,
    factor: int = FACTOR,
) -> Verification:
    """Check one controller on a ``factor`` times finer sample of the ranges.

    Parameters
    ----------
    family : Family
        Sampled from ranges (:meth:`Family.grid`), it is sampled again with
        ``factor·(n - 1) + 1`` values per range (its own among them);
        explicit members are checked as they are (the delay certificate
        still applies to members that differ only in delay).
    kp, ki : float
    sigma, zeta : float
        The D-region the design asked for.
    w1 : float
        Band of J.
    factor : int
        How much finer to sample.

    Returns
    -------
    Verification
        Its ``flagged`` is true when the controller leaves the region
        somewhere on the finer sample or in a delay interval, or when its
        worst J there is more than :data:`J_TOLERANCE` above the design
        sample's.
    """
    if not isinstance(family, Family):
        raise ArgumentTypeError(f"family: must be a hinfpi.Family, got {type(family).__name__}")
    kp, ki = real_number(kp, "kp"), real_number(ki, "ki")
    sigma, zeta = check_spec(sigma, zeta)
    fine = family.refine(factor) if family.sampled else family
    coarse_j = float(sensitivity_peak(family, kp, ki, w1=w1).J)
    peak = sensitivity_peak(fine, kp, ki, w1=w1)
    k = int(peak.member)
    if zeta is None:
        # NaN (uncertified) fails the comparison: counted outside.
        edge = -sigma + EDGE * max(sigma, 1e-3)
        inside = [bool(abscissa(p, kp, ki) <= edge) for p in fine]
    else:
        inside = [bool(contains_quietly(p, kp, ki, sigma=sigma, zeta=zeta)) for p in fine]
    return Verification(
        kp=kp,
        ki=ki,
        sigma=sigma,
        samples=len(fine),
        J=coarse_j,
        fine_J=float(peak.J),
        worst=fine.names[k],
        worst_params=dict(fine.params[k]),
        outside=tuple(n for n, ok in zip(fine.names, inside, strict=True) if not ok),
        delays=_delay_intervals(fine, kp, ki),
    )


def member_check(family: Family, kp: float, ki: float, *, w1: float = math.inf) -> list[dict]:
    """The controller on each member, computed member by member: J, the
    abscissa, and the measured settling time and overshoot of its own
    reference step."""
    rows = []
    for name, p in zip(family.names, family, strict=True):
        r = step_response(p, kp, ki)
        rows.append(
            jsonable(
                {
                    "member": name,
                    "J": float(sensitivity_peak(p, kp, ki, w1=w1)[0]),
                    "abscissa": float(abscissa(p, kp, ki)),
                    "settling_time": r.settling_time,
                    "overshoot": r.overshoot,
                }
            )
        )
    return rows
