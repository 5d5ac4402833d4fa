"""The seed's design procedure: a catalogue of candidate PI controllers for a
settling time, each with J, margins and its reference and load responses."""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from ._arrays import integer, real_number
from ._json import dumps
from .checks import check_plant, check_w1
from .controller import PI, TimeUnit
from .criterion import sensitivity_peak
from .errors import ArgumentError, ArgumentTypeError, SamplingWarning, SpecificationError
from .family import Family, members
from .margins import Margins, margins
from .optimize import optimize
from .plant import Plant
from .region import Region, region
from .responses import StepResponse, default_horizon, final_value, step_response
from .roots import abscissa
from .specification import SETTLING_RULE, joint_specification, settling_sigma
from .tradeoff import Tradeoff, spread, tradeoff
from .verify import Verification, verify

__all__ = ["Candidate", "Catalogue", "catalogue", "settling_sigma", "SETTLING_RULE"]

#: The placements by name.
PLACEMENTS = ("boundary", "interior", "pareto")
#: Most candidates a catalogue computes (each costs a J, margins and two
#: simulated responses).
MAX_CANDIDATES = 100
#: A candidate decaying at sigma * _EDGE or faster is in the sigma region
#: (boundary candidates sit on its edge, to rounding).
_EDGE = 1.0 - 1e-6


@dataclass(frozen=True, eq=False)
class Candidate:
    """One controller of the catalogue and everything measured on it.

    Attributes
    ----------
    name : str
        C1…Cn, in order of kp.
    kp, ki : float
    s : complex or None
        For boundary candidates, the closed-loop root placed on the
        D-region's edge (``-sigma + j omega``); None otherwise.
    J, w_J : float
        ``sup_{0<ω≤w1} |S|`` and its frequency.
    decay : float
        ``-abscissa``: the slowest closed-loop mode decays like ``exp(-decay t)``.
    margins : Margins
    reference, load : StepResponse
    meets_settling_time : bool or None
        Whether the measured reference step settles within the target
        (``reference.settling_time <= Ts``); None without a target.
    meets_overshoot : bool or None
        Whether its measured overshoot is within the bound; None without one.

    For a family, ``J`` and ``margins`` are the worst member's, ``decay`` the
    slowest member's, ``reference`` and ``load`` the nominal plant's, and:

    members, member_loads : tuple of StepResponse
        Every member's reference and load responses; "meets" holds for all.
    nominal_J : float or None
        J of the nominal plant.
    worst : str or None
        The member whose J is the worst case.
    verification : Verification or None
        For a family sampled from ranges, the check on a finer sample
        (:func:`hinfpi.verify`).
    """

    name: str
    kp: float
    ki: float
    s: complex | None
    J: float
    w_J: float
    decay: float
    margins: Margins
    reference: StepResponse
    load: StepResponse
    meets_settling_time: bool | None = None
    meets_overshoot: bool | None = None
    members: tuple[StepResponse, ...] = ()
    member_loads: tuple[StepResponse, ...] = ()
    nominal_J: float | None = None
    worst: str | None = None
    verification: Verification | None = None

    def worst_of(self, load: bool, metric: str) -> float:
        """A metric's worst (largest) value over the members, or the plant's."""
        rs = (self.member_loads if load else self.members) or (
            self.load if load else self.reference,
        )
        return max(getattr(r, metric) for r in rs)

    @property
    def settling_time(self) -> float:
        """The measured settling time; for a family the slowest member's."""
        return self.worst_of(False, "settling_time")

    @property
    def overshoot(self) -> float:
        """The measured overshoot in %; for a family the largest."""
        return self.worst_of(False, "overshoot")

    @property
    def meets(self) -> bool:
        """Meets every measured bound given (True when none is)."""
        return self.meets_settling_time is not False and self.meets_overshoot is not False

    @property
    def pi(self) -> PI:
        """The controller, to read in ideal form (Kc, Ti) or as PB and reset rate."""
        return PI(self.kp, self.ki)

    def record(self, target: float | None, time_unit: TimeUnit = "s") -> dict[str, Any]:
        """A flat row for tables: gains in parallel and ideal form (Ti and the
        reset rate in ``time_unit``), J, margins and response metrics."""
        m, pi = self.margins, self.pi

        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else float(x)

        family = {}
        if self.members:
            v = self.verification
            family = {
                "J_nominal": num(self.nominal_J),
                "worst_member": self.worst,
                "settling_time_nominal": num(self.reference.settling_time),
                "verified_finer": None if v is None else not v.flagged,
                "finer_worst_J": None if v is None else num(v.fine_J),
                "finer_worst_member": None if v is None else v.worst,
            }
        return {
            "name": self.name,
            "kp": self.kp,
            "ki": self.ki,
            "Kc": pi.Kc,
            f"Ti_{time_unit}": num(pi.ti(time_unit)),
            "PB_pct": num(pi.PB),
            f"reset_per_{time_unit}": num(pi.reset_rate(time_unit)),
            "omega": None if self.s is None else self.s.imag,
            "J": num(self.J),
            "w_J": num(self.w_J),
            "Ms": num(m.ms),
            "Mt": num(m.mt),
            "gain_margin": num(m.gain_margin),
            "phase_margin_deg": num(m.phase_margin),
            "delay_margin": num(m.delay_margin),
            "gain_crossover": num(m.gain_crossover),
            "decay": num(self.decay),
            "target_settling_time": target,
            "settling_time": num(self.settling_time),
            "meets_settling_time": self.meets_settling_time,
            "meets_overshoot": self.meets_overshoot,
            "overshoot_pct": num(self.overshoot),
            "rise_time": num(self.reference.rise_time),
            "load_iae": num(self.worst_of(True, "iae")),
            "load_peak": num(self.worst_of(True, "peak")),
            "load_recovery_time": num(self.worst_of(True, "recovery_time")),
            **family,
        }


@dataclass(frozen=True, eq=False)
class Catalogue:
    """Candidates for one plant (or family) and specification.

    Attributes
    ----------
    plant : Plant or Family
        For a family: the region is the intersection, candidates are placed
        on its boundary, and each candidate carries every member's responses
        (see :class:`Candidate`); the settling time that "meets" is the
        slowest member's.
    sigma, zeta : float
        The D-region: roots with ``Re s < -sigma`` (and in the ζ sector).
    settling_time : float or None
        The target, when it was given (then ``sigma`` follows ``rule``).
    rule : str
        How sigma was obtained.
    w1 : float
        Band of J.
    placement : str
        ``"boundary"``, ``"interior"`` or ``"explicit"``.
    region : Region
    candidates : tuple of Candidate
    optimum : Candidate or None
        "opt": with a settling time (or an overshoot bound), the least J over
        every stabilising PI whose *measured* response meets it
        (:func:`hinfpi.optimize`); otherwise the least J over the region.
    overshoot : float or None
        The bound on the measured overshoot in %, when given.
    optimum_note : str
        Why there is no "opt" when there is none (no PI meets the
        specification), else empty.
    tradeoff : Tradeoff or None
        With a measured specification or ``placement="pareto"``: the
        measured map of the stabilising window, the feasible set and its
        J–load-IAE front (:mod:`hinfpi.tradeoff`).
    """

    plant: Plant | Family
    sigma: float
    zeta: float | None
    settling_time: float | None
    rule: str
    w1: float
    placement: str
    region: Region
    candidates: tuple[Candidate, ...]
    optimum: Candidate | None = None
    overshoot: float | None = None
    optimum_note: str = ""
    tradeoff: Tradeoff | None = None

    @property
    def family(self) -> Family | None:
        """The family designed for, or None for one plant."""
        return self.plant if isinstance(self.plant, Family) else None

    @property
    def meeting(self) -> tuple[Candidate, ...]:
        """The candidates C1…Cn whose measured responses meet the specification."""
        return tuple(c for c in self.candidates if c.meets)

    @property
    def everything(self) -> tuple[Candidate, ...]:
        """The candidates, then the optimum when there is one."""
        return self.candidates + (() if self.optimum is None else (self.optimum,))

    @property
    def best(self) -> Candidate:
        """The candidate of least J among C1…Cn that meet the specification as
        measured (:attr:`meeting`); if none does, the least J of all, as in
        the seed (then :attr:`best_meets` is False). Without a measured
        bound, the least J among those in the sigma region (explicit points
        may lie outside it), or of all if none is. Ties (J within a relative
        1e-9) go to the larger ki, the better load rejection, then to the
        smaller kp."""
        if self.measured:
            pool = list(self.meeting) or list(self.candidates)
        else:  # the sigma region is the specification: explicit points may lie outside
            inside = [c for c in self.candidates if c.decay > 0 and c.decay >= self.sigma * _EDGE]
            pool = inside or list(self.candidates)
        finite = [c for c in pool if math.isfinite(c.J)] or pool
        j_min = min(c.J for c in finite)
        tied = [c for c in finite if c.J <= j_min * (1 + 1e-9)]
        return max(tied, key=lambda c: (c.ki, -c.kp))

    @property
    def measured(self) -> bool:
        """Whether a measured bound (settling time, overshoot) was given."""
        return self.settling_time is not None or self.overshoot is not None

    def spec_words(self) -> str:
        """The measured bounds in words: "settles within 90 and overshoots by
        at most 5 %" (empty without any)."""
        parts = []
        if self.settling_time is not None:
            parts.append(f"settles within {self.settling_time:.4g}")
        if self.overshoot is not None:
            parts.append(f"overshoots by at most {self.overshoot:.4g} %")
        return " and ".join(parts)

    def placement_note(self) -> str:
        """Why the candidates are not the seed's, when its sigma region is
        empty (empty otherwise)."""
        if not self.region.empty:
            return ""
        return (
            f"No PI puts every root left of -{self.sigma:.4g} (the rule's sigma is past "
            "what any PI reaches), so the seed's candidates on the sigma boundary cannot "
            "be placed; they lie on the measured trade-off front instead, among the "
            f"controllers whose simulated reference step {self.spec_words()}."
        )

    @property
    def best_meets(self) -> bool:
        """Whether :attr:`best` meets the specification as measured."""
        return self.best.meets

    def to_records(self, time_unit: TimeUnit = "s") -> list[dict[str, Any]]:
        """One row per candidate, then the optimum's; Ti in ``time_unit``."""
        return [c.record(self.settling_time, time_unit) for c in self.everything]

    def to_dict(self, time_unit: TimeUnit = "s") -> dict[str, Any]:
        """Everything, JSON-ready; the plant's time unit is taken as seconds
        and Ti and the reset rates are given in ``time_unit``."""
        return {
            "plant": self.plant.to_dict(),
            "plant_text": str(self.plant),
            **({} if self.family is None else {"family": True}),
            "time_unit": time_unit,
            "sigma": self.sigma,
            "zeta": self.zeta,
            "settling_time": self.settling_time,
            "overshoot": self.overshoot,
            "rule": self.rule,
            "w1": None if math.isinf(self.w1) else self.w1,
            "placement": self.placement,
            "region_bounds": None if self.region.bounds is None else list(self.region.bounds),
            "best": self.best.name,
            "best_meets": self.best_meets,
            "meeting": [c.name for c in self.meeting],
            "optimum": None if self.optimum is None else self.optimum.name,
            "optimum_note": self.optimum_note,
            "placement_note": self.placement_note(),
            "tradeoff": None if self.tradeoff is None else self.tradeoff.to_dict(),
            "candidates": self.to_records(time_unit),
        }

    def to_json(self, time_unit: TimeUnit = "s") -> str:
        return dumps(self.to_dict(time_unit), indent=2)

    def to_csv(self, time_unit: TimeUnit = "s") -> str:
        rows = self.to_records(time_unit)
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
        return buf.getvalue()


def _near(pts: NDArray[np.object_], reg: Region, tol: float) -> NDArray[np.bool_]:
    """Whether each point lies within `tol` of the region's boundary. The
    boundary is prepared (indexed) first: a plain distance to it costs a
    quarter of the catalogue's time on the CSTR."""
    edge = reg.geometry.boundary
    shapely.prepare(edge)
    return shapely.dwithin(pts, edge, tol)


def _boundary_points(reg: Region, n: int) -> list[tuple[float, float, complex]]:
    """n points of the complex-root boundary where it bounds the region,
    evenly spread in arc length (ends excluded: the corners)."""
    crb = reg.curves[0]
    kp0, kp1, ki0, ki1 = reg.window
    span = np.array([kp1 - kp0, ki1 - ki0])
    on = _near(shapely.points(crb.kp, crb.ki), reg, 1e-9 * float(span.max()))
    idx = np.flatnonzero(on)
    if len(idx) < 2:
        raise ArgumentError("placement: the region has no complex-root boundary to place on")
    xy = np.column_stack([crb.kp[idx], crb.ki[idx]]) / span
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    picks = [int(np.argmin(np.abs(arc - arc[-1] * (k + 0.5) / n))) for k in range(n)]
    return [(float(crb.kp[idx[p]]), float(crb.ki[idx[p]]), complex(crb.s[idx[p]])) for p in picks]


def _family_boundary_points(reg: Region, n: int) -> list[tuple[float, float, complex]]:
    """n points where some member's complex-root boundary bounds the
    intersection, evenly spread in arc length along the intersection's
    outline (the outline runs over several members' curves)."""
    kp0, kp1, ki0, ki1 = reg.window
    span = np.array([kp1 - kp0, ki1 - ki0])
    outline = max(shapely.get_parts(reg.geometry), key=lambda g: g.area).exterior
    ring = shapely.LineString(np.asarray(outline.coords) / span)
    rows = [
        (c.kp[k], c.ki[k], c.s[k])
        for c in reg.curves
        if c.kind == "complex"
        for k in np.flatnonzero(_near(shapely.points(c.kp, c.ki), reg, 1e-9 * float(span.max())))
    ]
    if len(rows) < 2:
        raise ArgumentError("placement: the region has no complex-root boundary to place on")
    xy = np.array([(a, b) for a, b, _ in rows])
    at = shapely.line_locate_point(ring, shapely.points(xy / span))
    # The outline is closed: start the run after its widest gap (the part
    # bounded by real-root lines), so that the complex part is one stretch.
    order = np.argsort(at)
    gaps = np.diff(np.concatenate([at[order], [at[order[0]] + ring.length]]))
    start = at[order[(int(np.argmax(gaps)) + 1) % len(order)]]
    run = (at - start) % ring.length
    picks = [int(np.argmin(np.abs(run - run.max() * (k + 0.5) / n))) for k in range(n)]
    return [(float(xy[p, 0]), float(xy[p, 1]), complex(rows[p][2])) for p in picks]


def _interior_points(reg: Region, n: int) -> list[tuple[float, float, None]]:
    """The region's mid-line: at n kp spread evenly over its kp span, the
    midpoint in ki of its vertical section."""
    kp0, kp1, ki0, ki1 = reg.bounds
    out = []
    for k in range(n):
        kp = kp0 + (kp1 - kp0) * (k + 0.5) / n
        cut = shapely.intersection(reg.geometry, shapely.LineString([(kp, ki0 - 1), (kp, ki1 + 1)]))
        _, lo, _, hi = cut.bounds
        out.append((kp, 0.5 * (lo + hi), None))
    return out


def _evaluate(
    plant: Plant | Family,
    name: str,
    kp: float,
    ki: float,
    s: complex | None,
    w1: float,
    horizon: float,
    bounds: tuple[float | None, float | None],
    region_spec: tuple[float, float | None],
) -> Candidate:
    peak = sensitivity_peak(plant, kp, ki, w1=w1)
    t = np.linspace(0.0, horizon, 1500)
    fam = plant if isinstance(plant, Family) else None
    nominal = plant if fam is None else fam.nominal
    reference = step_response(nominal, kp, ki, t, input="reference")
    load = step_response(nominal, kp, ki, t, input="load")
    family: dict[str, Any] = {}
    if fam is not None:
        sig, zeta = region_spec
        family = {
            "members": step_response(fam, kp, ki, t, input="reference"),
            "member_loads": step_response(fam, kp, ki, t, input="load"),
            "nominal_J": float(sensitivity_peak(nominal, kp, ki, w1=w1)[0]),
            "worst": fam.names[int(peak.member)],
            "verification": verify(fam, kp, ki, sigma=sig, zeta=zeta, w1=w1)
            if fam.sampled
            else None,
        }
    target, overshoot = bounds
    # Every member's own response; a plant is a family of one here.
    responses = (
        list(zip(fam, family["members"], strict=True)) if fam is not None else [(plant, reference)]
    )
    largest = max(r.overshoot for _, r in responses)
    return Candidate(
        name=name,
        kp=kp,
        ki=ki,
        s=s,
        J=float(peak[0]),
        w_J=float(peak[1]),
        decay=-float(abscissa(plant, kp, ki)),
        margins=margins(plant, kp, ki),
        reference=reference,
        load=load,
        meets_settling_time=None
        if target is None
        else all(_settles(m, kp, ki, r, target) for m, r in responses),
        meets_overshoot=None if overshoot is None else bool(largest <= overshoot),
        **family,
    )


def _settles(plant: Plant, kp: float, ki: float, reference: StepResponse, target: float) -> bool:
    """The reference step settles within `target` *on the setpoint*: the
    measured settling time is taken about the final value, and a P
    controller on a plant without an integrator settles to an offset."""
    offset = abs(final_value(plant, kp, ki, "reference") - 1.0)
    return bool(offset <= reference.band and reference.settling_time <= target)


def catalogue(
    plant: Plant | Family,
    *,
    settling_time: float | None = None,
    sigma: float | None = None,
    overshoot: float | None = None,
    zeta: float | None = None,
    n: int = 6,
    w1: float = math.inf,
    placement: str | Sequence[tuple[float, float]] = "boundary",
    optimum: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Catalogue:
    """The seed's steps 1–5: region, candidates, J, margins and responses.

    Parameters
    ----------
    plant : Plant or Family
        For a :class:`~hinfpi.Family`: the region is the intersection of
        the members', candidates are placed on its boundary, J is the worst
        member's (with the nominal's beside it), "meets" must hold for every
        member, and for a family sampled from ranges every candidate is
        checked on a 4 times finer sample (:func:`hinfpi.verify`; a
        :class:`~hinfpi.errors.SamplingWarning` names those that fail).
        ``placement="pareto"`` needs the measured map of one plant and is
        refused.
    settling_time, sigma : float
        The specification: one of them. A settling time becomes
        ``sigma = ln(50)/Ts`` (:data:`SETTLING_RULE`). With neither, or with
        sigma = 0, plain stability with a margin: sigma is
        :data:`STABILITY_MARGIN` times the fastest decay any PI reaches (see
        ``specification``: at sigma = 0 itself the boundary candidates would
        not decay, and the least J would be the zero controller). The seed's
        C1…Cn lie in that sigma region; "meets Ts" is always measured on
        the simulated response, and "opt" is the least J that meets it so.
        When the rule's sigma is past what any PI reaches, yet a settling
        time was asked for, the candidates lie on the measured trade-off
        front instead (``placement`` becomes ``"pareto"``, and
        :meth:`Catalogue.placement_note` says why).
    overshoot : float, optional
        A bound on the measured overshoot of the reference step, in %.
    zeta : float, optional
        Minimum damping: a sector as well (rational loops).
    n : int
        Number of candidates for ``"boundary"`` and ``"interior"``, 1 to
        :data:`MAX_CANDIDATES`.
    w1 : float
        Band of J (``inf``: Ms).
    placement : {"boundary", "interior", "pareto"} or sequence of (kp, ki) or PI
        ``"boundary"``: evenly along the complex-root boundary where it bounds
        the region, so each candidate has a root pair at ``-sigma ± jω`` (the
        seed's choice). ``"interior"``: along the region's mid-line (see
        ``_interior_points``). ``"pareto"``: evenly in J along the front of
        J against load IAE among the controllers that meet the measured
        specification (without one, those of the sigma region). Or explicit
        controllers: (kp, ki) pairs or :class:`~hinfpi.PI` objects.
    optimum : bool, default True
        Also add the marked extra candidate "opt": the least J over every
        stabilising PI whose measured response meets the settling time and
        overshoot asked for (:func:`hinfpi.optimize`); without either, the
        least J over the sigma region.
    progress : callable, optional
        Called as ``progress(done, total)`` after each candidate.

    Notes
    -----
    The responses are simulated over the longest default horizon of the
    candidates (:func:`hinfpi.responses.default_horizon`), at most
    ``delay + ln(2500)/sigma``: long enough for any loop of the D-region, so
    that a candidate outside it (explicit placement) cannot ask for more.
    """
    plants = [check_plant(p) for p in members(plant)]
    fam = plant if isinstance(plant, Family) else None
    if fam is not None and placement == "pareto":
        raise ArgumentError(
            "placement: 'pareto' is not available for a family (its front needs one plant's "
            "measured map); use 'boundary', 'interior' or explicit controllers"
        )
    if isinstance(placement, str):
        n = integer(n, "n", minimum=1, maximum=MAX_CANDIDATES)
        if placement not in PLACEMENTS:
            raise ArgumentError(
                "placement: must be 'boundary', 'interior', 'pareto' or (kp, ki) pairs, "
                f"got {placement!r}"
            )
    if progress is not None and not callable(progress):
        raise ArgumentTypeError(
            f"progress: must be callable as progress(done, total), got {type(progress).__name__}"
        )
    sig, target, rule = joint_specification(plants, settling_time, sigma, design=True)
    if overshoot is not None:
        overshoot = real_number(overshoot, "overshoot", minimum=0.0)
    for p in plants:
        w1 = check_w1(w1, p)
    reg = region(plant, sig, zeta=zeta)
    kind = placement if isinstance(placement, str) else "explicit"
    measured = target is not None or overshoot is not None
    if kind != "explicit" and reg.empty:
        if target is None or fam is not None:
            raise ArgumentError(
                f"sigma: no PI reaches sigma = {sig:.4g} for this plant (see hinfpi.max_decay)"
            )
        # The seed's candidates need the sigma region, the measured settling
        # time does not (Ts = 45 on the CSTR: the rule's sigma is past what
        # any PI reaches, yet PIs settle in 45 s; hostile finding): they are
        # placed on the measured trade-off front.
        kind = "pareto"
    note, opt = "", None
    if optimum and (target is not None or not reg.empty):
        # An overshoot bound alone keeps the sigma region (see optimize).
        opt, missed = _optimum(plant, target, overshoot, None if target else sig, zeta, w1)
        if missed is not None:
            if reg.empty:
                # Neither the seed's candidates nor the front: nothing meets it.
                raise missed
            note = str(missed)
    trade = None
    # A family's measured map would be every member's worst case; not drawn.
    if fam is None and (measured or kind == "pareto"):
        # Measured bounds: every stabilising PI; else the sigma region.
        base = region(plant, 0.0, zeta=zeta) if measured else reg
        extra = None if opt is None else np.array([[opt.kp, opt.ki, opt.J, opt.load_iae]])
        trade = tradeoff(
            plant,
            _padded(base.bounds if not base.empty else reg.window),
            settling_time=target,
            overshoot=overshoot,
            sigma=0.0 if measured else sig,
            zeta=zeta,
            w1=w1,
            plane=reg.window if measured else None,
            extra=extra,
        )
    pts = _placement(reg, kind, placement, n, trade)
    horizon = min(
        max(default_horizon(m, p[0], p[1]) for p in pts for m in plants),
        max(m.delay for m in plants) + math.log(50.0 / 0.02) / sig,
    )
    if target is not None:
        horizon = max(horizon, 1.5 * target)
    jobs = [(f"C{k + 1}", kp, ki, s) for k, (kp, ki, s) in enumerate(pts)]
    if opt is not None:
        jobs.append(("opt", opt.kp, opt.ki, None))
    done = []
    for name, kp, ki, s in jobs:
        done.append(
            _evaluate(plant, name, kp, ki, s, w1, horizon, (target, overshoot), (sig, zeta))
        )
        if progress is not None:
            progress(len(done), len(jobs))
    flagged = [c.name for c in done if c.verification is not None and c.verification.flagged]
    if flagged:
        warnings.warn(
            f"catalogue: {', '.join(flagged)} fail on a finer sample of the family's ranges "
            "(see each candidate's verification)",
            SamplingWarning,
            stacklevel=2,
        )
    best_of_all = done.pop() if opt is not None else None
    return Catalogue(
        plant,
        sig,
        zeta,
        target,
        rule,
        w1,
        kind,
        reg,
        tuple(done),
        best_of_all,
        overshoot,
        note,
        trade,
    )


def _optimum(
    plant: Plant | Family,
    target: float | None,
    overshoot: float | None,
    sigma: float | None,
    zeta: float | None,
    w1: float,
) -> tuple[Any, SpecificationError | None]:
    """(the optimum with its load IAE, None) or (None, why there is none)."""
    try:
        # The finer check of a family's optimum is the catalogue's (every
        # candidate, "opt" among them): one warning, not two.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            opt = optimize(
                plant, settling_time=target, overshoot=overshoot, sigma=sigma, zeta=zeta, w1=w1
            )
    except SpecificationError as exc:
        return None, exc
    iae = max(step_response(p, opt.kp, opt.ki, input="load").iae for p in members(plant))
    return _WithIae(opt.kp, opt.ki, opt.J, iae), None


@dataclass(frozen=True)
class _WithIae:
    kp: float
    ki: float
    J: float
    load_iae: float


def _placement(
    reg: Region,
    kind: str,
    placement: Any,
    n: int,
    trade: Tradeoff | None,
) -> list[tuple[float, float, complex | None]]:
    """The candidates' (kp, ki, root on the edge or None), by kp."""
    if kind == "boundary":
        family = isinstance(reg.plant, Family)
        pts = _family_boundary_points(reg, n) if family else _boundary_points(reg, n)
    elif kind == "interior":
        pts = _interior_points(reg, n)
    elif kind == "pareto":
        pts = [] if trade is None else [(a, b, None) for a, b in spread(trade.front, n)]
        if not pts:
            raise SpecificationError(
                "placement: no controller of the map meets the specification, there is no "
                "front to place on",
                math.inf,
                math.nan,
                math.nan,
            )
    else:
        try:
            pairs = [
                (real_number(a, "kp"), real_number(b, "ki"))
                for a, b in ((c.kp, c.ki) if isinstance(c, PI) else c for c in placement)
            ]
        except (TypeError, ValueError):
            raise ArgumentTypeError(
                "placement: explicit controllers must be (kp, ki) pairs"
            ) from None
        if not pairs:
            raise ArgumentError("placement: needs at least one (kp, ki) pair")
        pts = [(a, b, None) for a, b in pairs]
    return sorted(pts, key=lambda p: p[0])


def _padded(bounds: tuple[float, float, float, float], pad: float = 0.02) -> tuple[float, ...]:
    x0, x1, y0, y1 = bounds
    return (x0 - pad * (x1 - x0), x1 + pad * (x1 - x0), y0 - pad * (y1 - y0), y1 + pad * (y1 - y0))
