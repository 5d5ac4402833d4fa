"""A family of plants: operating points, or uncertain gain, lags and dead time.

One PI controller is designed for every member at once: the family's region
is the intersection of the members' regions, its J the worst member's J, its
settling time the slowest member's. A family sampled from continuous ranges
keeps the ranges and the builder, so that a design can be checked on a finer
sample (:func:`hinfpi.verify`).
"""

from __future__ import annotations

import functools
import itertools
import pickle
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._arrays import integer, interval
from ._json import dumps
from .errors import ArgumentError, ArgumentTypeError
from .plant import Plant

__all__ = ["Family", "members", "varied", "VARY"]

#: What :meth:`Family.vary` can vary: ``k`` scales the gain, ``delay`` sets
#: the dead time, ``tau`` scales every time constant, ``T1``, ``T2``, ... set
#: the time constants of a denominator of real first-order lags, largest first.
VARY = "k, delay, tau, T1, T2, ..."

#: Most members a family may hold (each analysis costs one per member).
MAX_MEMBERS = 20_000


@dataclass(frozen=True, eq=False)
class Family:
    """Plants that one controller must serve.

    Parameters
    ----------
    plants : iterable of Plant
        The members, at least one.
    names : sequence of str, optional
        One distinct label per member; default ``P1, P2, ...``.
    nominal : Plant, optional
        The member the engineer thinks of as the plant (drawn bold, its J
        shown beside the worst case); default the first member.

    Attributes
    ----------
    plants : tuple of Plant
    names : tuple of str
    nominal : Plant
    ranges : dict of str to (lo, hi)
        For :meth:`grid` families, the parameter ranges the members sample;
        empty for explicit members.
    n : int
        Samples per range (0 for explicit members).
    params : tuple of dict
        Each member's parameters (empty dicts for explicit members).
    build : callable or None
        The builder of :meth:`grid`, kept to sample the ranges more finely.

    Examples
    --------
    >>> fam = Family.grid(lambda k, L: Plant.fopdt(k, 10.0, L), k=(0.8, 1.2), L=(1.0, 2.0), n=3)
    >>> len(fam), fam.names[0]
    (9, 'k=0.8, L=1')
    """

    plants: tuple[Plant, ...]
    names: tuple[str, ...]
    nominal: Plant
    ranges: dict[str, tuple[float, float]]
    n: int
    params: tuple[dict[str, float], ...]
    build: Callable[..., Plant] | None

    def __init__(
        self,
        plants: Iterable[Plant],
        names: Sequence[str] | None = None,
        *,
        nominal: Plant | None = None,
    ) -> None:
        self._set(plants, names, nominal, {}, 0, None, None)

    def _set(
        self,
        plants: Iterable[Plant],
        names: Sequence[str] | None,
        nominal: Plant | None,
        ranges: dict[str, tuple[float, float]],
        n: int,
        params: Sequence[dict[str, float]] | None,
        build: Callable[..., Plant] | None,
    ) -> None:
        if isinstance(plants, Plant) or not isinstance(plants, Iterable):
            raise ArgumentTypeError(
                f"plants: must be a sequence of hinfpi.Plant, got {type(plants).__name__}"
            )
        plants = tuple(plants)
        if not plants:
            raise ArgumentError("plants: a family needs at least one member")
        if len(plants) > MAX_MEMBERS:
            raise ArgumentError(f"plants: at most {MAX_MEMBERS} members, got {len(plants)}")
        for k, p in enumerate(plants):
            if not isinstance(p, Plant):
                raise ArgumentTypeError(
                    f"plants[{k}]: must be a hinfpi.Plant, got {type(p).__name__}"
                )
        if isinstance(names, str) or (
            names is not None and not all(isinstance(s, str) and s for s in names)
        ):
            raise ArgumentTypeError("names: must be non-empty strings, one per member")
        names = tuple(f"P{k + 1}" for k in range(len(plants))) if names is None else tuple(names)
        if len(names) != len(plants):
            raise ArgumentError(f"names: need {len(plants)} names, got {len(names)}")
        if len(set(names)) != len(names):
            raise ArgumentError("names: must be distinct")
        if nominal is not None and not isinstance(nominal, Plant):
            raise ArgumentTypeError(
                f"nominal: must be a hinfpi.Plant, got {type(nominal).__name__}"
            )
        params = tuple({} for _ in plants) if params is None else tuple(params)
        for key, value in (
            ("plants", plants),
            ("names", tuple(str(s) for s in names)),
            ("nominal", plants[0] if nominal is None else nominal),
            ("ranges", dict(ranges)),
            ("n", n),
            ("params", params),
            ("build", build),
        ):
            object.__setattr__(self, key, value)

    @classmethod
    def grid(
        cls,
        build: Callable[..., Plant],
        *,
        n: int = 5,
        nominal: Plant | None = None,
        **ranges: tuple[float, float],
    ) -> Family:
        """Members on the full grid of ``n`` evenly spaced values per range.

        Parameters
        ----------
        build : callable
            ``build(**params) -> Plant``, called with one value per range.
            Give a module-level function (or a ``functools.partial`` of one)
            for the family to travel to a process pool with its builder.
        n : int
            Values per range, from 2 (the end points) up; ``n**len(ranges)``
            members.
        nominal : Plant, optional
            Default ``build`` at the centre of the ranges.
        **ranges : (lo, hi)
            The parameters' ranges, by the builder's argument names.
        """
        if not callable(build):
            raise ArgumentTypeError(f"build: must be callable, got {type(build).__name__}")
        if not ranges:
            raise ArgumentError("ranges: give at least one parameter range, e.g. k=(0.8, 1.2)")
        n = integer(n, "n", minimum=2)
        checked = {name: interval(r, name) for name, r in ranges.items()}
        if n ** len(checked) > MAX_MEMBERS:
            raise ArgumentError(
                f"n: {n}**{len(checked)} members is more than {MAX_MEMBERS}; sample fewer"
            )
        axes = [np.linspace(lo, hi, n).tolist() for lo, hi in checked.values()]
        params = [dict(zip(checked, values, strict=True)) for values in itertools.product(*axes)]
        plants = [_built(build, p) for p in params]
        if nominal is None:
            nominal = _built(build, {k: 0.5 * (lo + hi) for k, (lo, hi) in checked.items()})
        fam = cls.__new__(cls)
        names = [", ".join(f"{k}={v:.4g}" for k, v in p.items()) for p in params]
        fam._set(plants, names, nominal, checked, n, params, build)
        return fam

    @classmethod
    def vary(cls, plant: Plant, *, n: int = 5, **ranges: tuple[float, float]) -> Family:
        """``plant`` with its gain, dead time or time constants over ranges.

        Parameters
        ----------
        plant : Plant
            The nominal model (kept as the family's nominal).
        n : int
            Values per range.
        **ranges : (lo, hi)
            ``k``: a factor on the gain (``k=(0.85, 1.15)`` is ±15 %);
            ``delay``: the dead time itself; ``tau``: a factor on every time
            constant (``G(tau·s)``, delay kept); ``T1``, ``T2``, ...: the
            time constants of a denominator of real first-order lags,
            largest first. The builder is :func:`varied`, so the family keeps
            it through pickling.
        """
        if not isinstance(plant, Plant):
            raise ArgumentTypeError(f"plant: must be a hinfpi.Plant, got {type(plant).__name__}")
        for name, r in ranges.items():
            if name not in ("k", "delay", "tau") and not re.fullmatch(r"T[1-9]", name):
                raise ArgumentError(f"ranges: cannot vary {name!r}; choose from {VARY}")
            lo, hi = interval(r, name)
            # Factors and time constants are positive; a delay may be 0.
            if name != "delay" and not lo > 0:
                raise ArgumentError(f"{name}: must be > 0 over the range, got ({lo:g}, {hi:g})")
        if any(re.fullmatch(r"T[1-9]", name) for name in ranges):
            lags = _lags(plant)
            for name in ranges:
                if name.startswith("T") and int(name[1:]) > len(lags):
                    raise ArgumentError(f"{name}: the plant has {len(lags)} lags")
        return cls.grid(functools.partial(varied, plant), n=n, nominal=plant, **ranges)

    # Sampling -----------------------------------------------------------

    @property
    def sampled(self) -> bool:
        """True for a family built from continuous ranges by :meth:`grid`."""
        return bool(self.ranges)

    def refine(self, factor: int = 4) -> Family:
        """The same ranges sampled ``factor`` times more finely:
        ``factor·(n - 1) + 1`` values per range, the old ones among them.

        Raises
        ------
        ArgumentError
            For explicit members, or a family whose builder was lost in
            pickling (a lambda cannot travel to a process pool).
        """
        factor = integer(factor, "factor", minimum=1)
        if not self.sampled:
            raise ArgumentError("family: explicit members have no ranges to sample more finely")
        if self.build is None:
            raise ArgumentError(
                "family: its builder did not survive pickling (give Family.grid a module-level "
                "function); it cannot be sampled more finely here"
            )
        return Family.grid(
            self.build, n=factor * (self.n - 1) + 1, nominal=self.nominal, **self.ranges
        )

    # Container ----------------------------------------------------------

    def __len__(self) -> int:
        return len(self.plants)

    def __iter__(self) -> Iterator[Plant]:
        return iter(self.plants)

    def __getitem__(self, k: int) -> Plant:
        return self.plants[k]

    @property
    def nominal_name(self) -> str:
        """The nominal's member name, or ``"nominal"`` when it is not a member."""
        for name, p in zip(self.names, self.plants, strict=True):
            if p == self.nominal:
                return name
        return "nominal"

    def to_dict(self) -> dict[str, Any]:
        return {
            "members": [
                {"name": name, **p.to_dict(), **({"params": q} if q else {})}
                for name, p, q in zip(self.names, self.plants, self.params, strict=True)
            ],
            "nominal": {"name": self.nominal_name, **self.nominal.to_dict()},
            "ranges": {k: list(v) for k, v in self.ranges.items()},
            "n": self.n,
        }

    def to_json(self) -> str:
        return dumps(self.to_dict())

    def __str__(self) -> str:
        if self.sampled:
            spans = ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in self.ranges.items())
            return f"{len(self)} plants, {spans} ({self.n} values each), nominal {self.nominal}"
        return f"{len(self)} plants ({', '.join(self.names)}), nominal {self.nominal}"

    def __repr__(self) -> str:
        return f"Family({list(self.plants)!r}, names={list(self.names)!r})"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Family)
            and self.plants == other.plants
            and self.names == other.names
            and self.nominal == other.nominal
            and self.ranges == other.ranges
        )

    def __hash__(self) -> int:
        return hash((self.plants, self.names))

    def __reduce__(self) -> tuple[Any, ...]:
        # The plants rebuild through Plant.__reduce__. A builder that plain
        # pickle cannot carry (a lambda; Dask's cloudpickle can) is dropped,
        # so that the members still travel to a process pool.
        build = self.build
        if build is not None:
            try:
                pickle.dumps(build)
            except (pickle.PicklingError, AttributeError, TypeError):
                build = None
        state = (self.plants, self.names, self.nominal, self.ranges, self.n, self.params, build)
        return (_rebuild, state)


def _rebuild(*state: Any) -> Family:
    fam = Family.__new__(Family)
    fam._set(*state)
    return fam


def _built(build: Callable[..., Plant], params: dict[str, float]) -> Plant:
    plant = build(**params)
    if not isinstance(plant, Plant):
        raise ArgumentTypeError(
            f"build: must return a hinfpi.Plant, got {type(plant).__name__} for {params}"
        )
    return plant


def members(target: Plant | Family) -> tuple[Plant, ...]:
    """The plants a design must serve: a plant is a family of one."""
    if isinstance(target, Family):
        return target.plants
    return (target,)


def _lags(plant: Plant) -> list[float]:
    """The time constants of a denominator of real first-order lags, largest first."""
    roots = np.roots(plant.den)
    if (
        len(roots) == 0
        or np.any(np.abs(roots.imag) > 1e-9 * np.abs(roots))
        or np.any(roots.real >= 0)
    ):
        raise ArgumentError(
            "T1: the plant's denominator is not a product of stable real first-order lags "
            "(vary tau, a factor on every time constant, instead)"
        )
    return sorted((-1.0 / r.real for r in roots), reverse=True)


def varied(plant: Plant, **params: float) -> Plant:
    """``plant`` with the parameters of :meth:`Family.vary` applied: ``k``
    scales the gain, ``tau`` every time constant, ``delay`` replaces the
    dead time, ``T1``, ``T2``, ... replace lags (largest first)."""
    num, den = np.array(plant.num), np.array(plant.den)
    lags = {k: v for k, v in params.items() if k.startswith("T")}
    if lags:
        taus = _lags(plant)
        for name, value in lags.items():
            taus[int(name[1:]) - 1] = value
        # Same static gain and leading coefficient convention: den(0) kept.
        scale = den[-1]
        den = scale * functools.reduce(np.polymul, [[t, 1.0] for t in taus], np.ones(1))
    tau = params.get("tau", 1.0)
    if tau != 1.0:
        num = num * tau ** np.arange(len(num) - 1, -1, -1)
        den = den * tau ** np.arange(len(den) - 1, -1, -1)
    return Plant(params.get("k", 1.0) * num, den, params.get("delay", plant.delay))
