import csv
import dataclasses
import io
import json
import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import hinfpi  # noqa: E402
from hinfpi.errors import ArgumentError, ArgumentTypeError, SpecificationError  # noqa: E402

from conftest import delta, delta_scale  # noqa: E402


@pytest.fixture(scope="module")
def cstr_catalogue():
    return hinfpi.catalogue(hinfpi.examples.cstr(), settling_time=90)


def test_settling_time_becomes_sigma(cstr_catalogue):
    assert cstr_catalogue.sigma == pytest.approx(math.log(50) / 90)
    assert "ln(1/band)/Ts" in cstr_catalogue.rule


def test_boundary_candidates_have_roots_on_the_line(cstr_catalogue):
    cat = cstr_catalogue
    plant = cat.plant
    kp = np.array([c.kp for c in cat.candidates])
    ki = np.array([c.ki for c in cat.candidates])
    np.testing.assert_allclose(hinfpi.abscissa(plant, kp, ki), -cat.sigma, atol=1e-9)
    for c in cat.candidates:
        assert c.s.real == pytest.approx(-cat.sigma)
        assert abs(delta(plant, c.s, c.kp, c.ki)) < 1e-9 * delta_scale(plant, c.s, c.kp, c.ki)
    assert [c.name for c in cat.candidates] == [f"C{k}" for k in range(1, 7)]
    assert list(kp) == sorted(kp)


def test_candidate_metrics_are_the_functions(cstr_catalogue):
    c = cstr_catalogue.candidates[2]
    plant = cstr_catalogue.plant
    assert c.J == pytest.approx(float(hinfpi.sensitivity_peak(plant, c.kp, c.ki)[0]), rel=1e-12)
    assert c.margins == hinfpi.margins(plant, c.kp, c.ki)
    r = hinfpi.step_response(plant, c.kp, c.ki, c.reference.t)
    assert c.reference.settling_time == pytest.approx(r.settling_time)


def test_best_is_least_j_with_documented_ties(cstr_catalogue):
    cat = cstr_catalogue
    assert cat.best.J == min(c.J for c in cat.meeting)
    # Tie C3 and C5 (both meet Ts) at the least J: the larger ki (C5) wins.
    cands = list(cat.candidates)
    assert cands[2].meets and cands[4].meets
    cands[2] = dataclasses.replace(cands[2], J=1.0)
    cands[4] = dataclasses.replace(cands[4], J=1.0 + 1e-12)
    tied = dataclasses.replace(cat, candidates=tuple(cands))
    assert cands[4].ki > cands[2].ki and tied.best.name == "C5"


def test_best_meets_the_measured_settling_time(cstr_catalogue):
    cat = cstr_catalogue
    # The flags are the measured responses against the target.
    for c in cat.everything:
        assert c.meets_settling_time == (c.reference.settling_time <= 90.0)
        assert c.meets_overshoot is None
    # The seed's C2, C4 and C6 settle in 92-96 s: they miss 90 s.
    assert [c.name for c in cat.meeting] == ["C1", "C3", "C5"]
    # A candidate that misses is never best while one meets, however low its J.
    cands = list(cat.candidates)
    cands[1] = dataclasses.replace(cands[1], J=1.0)
    assert dataclasses.replace(cat, candidates=tuple(cands)).best.name == "C1"
    # None meets: the least J of all, said so.
    missing = [dataclasses.replace(c, meets_settling_time=False) for c in cands]
    none = dataclasses.replace(cat, candidates=tuple(missing))
    assert none.best.name == "C2" and not none.best_meets and none.meeting == ()


def test_optimum_is_the_measured_constrained_optimum(cstr_catalogue):
    o = cstr_catalogue.optimum
    ref = hinfpi.optimize(cstr_catalogue.plant, settling_time=90.0)
    assert o.name == "opt" and (o.kp, o.ki) == (ref.kp, ref.ki)
    assert o.meets_settling_time and o.reference.settling_time <= 90.0
    # Better than every candidate that meets Ts (the issue: about 1.27 < C1's 1.288).
    assert o.J < cstr_catalogue.best.J
    assert o not in cstr_catalogue.candidates


def test_interior_candidates_are_inside():
    plant = hinfpi.examples.cstr()
    cat = hinfpi.catalogue(plant, sigma=0.03, n=5, placement="interior")
    kp = [c.kp for c in cat.candidates]
    ki = [c.ki for c in cat.candidates]
    assert np.all(hinfpi.abscissa(plant, kp, ki) < -0.03)
    assert all(c.s is None for c in cat.candidates)


def test_sector_catalogue_on_a_rational_model():
    plant = hinfpi.examples.cstr().approximate(hinfpi.PadeCascade(2))
    cat = hinfpi.catalogue(plant, settling_time=90, zeta=0.6)
    for c in cat.candidates:
        roots = np.roots(
            np.polyadd(np.polymul(plant.den, [1, 0]), np.polymul(plant.num, [c.kp, c.ki]))
        )
        assert np.all(-roots.real >= 0.6 * np.abs(roots) - 1e-7)
        assert np.all(roots.real <= -cat.sigma + 1e-7)


def test_exports(cstr_catalogue):
    cat = cstr_catalogue
    recs = cat.to_records()
    assert len(recs) == 7 and recs[0]["target_settling_time"] == 90
    assert recs[-1]["name"] == "opt" and recs[-1]["J"] <= min(r["J"] for r in recs)
    data = json.loads(cat.to_json())
    assert data["best"] == cat.best.name and data["candidates"] == recs
    rows = list(csv.DictReader(io.StringIO(cat.to_csv())))
    assert float(rows[1]["J"]) == pytest.approx(recs[1]["J"])


@pytest.mark.parametrize(
    "kwargs,exc,word",
    [
        ({"settling_time": 90, "sigma": 0.1}, ArgumentError, "settling_time"),
        ({"settling_time": -1}, ArgumentError, "settling_time"),
        # Past the sigma rule and past what any PI settles in, as measured.
        ({"settling_time": 8.0}, SpecificationError, "^settling_time: no PI settles within 8 "),
        ({"settling_time": 1.0}, ArgumentError, "exceed the delay"),
        ({"placement": "middle"}, ArgumentError, "placement"),
        ({"placement": [(1.0,)]}, ArgumentTypeError, "placement"),
        ({"n": 0}, ArgumentError, "n"),
        ({"w1": -2.0}, ArgumentError, "w1"),
    ],
)
def test_catalogue_errors(kwargs, exc, word):
    with pytest.raises(exc, match=word):
        hinfpi.catalogue(hinfpi.examples.cstr(), **kwargs)


@pytest.mark.parametrize(
    "name",
    ["plot_region", "plot_reference", "plot_disturbance", "plot_criterion", "plot_tradeoff"],
)
def test_plots_take_an_axes_and_return_its_figure(cstr_catalogue, name):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    assert getattr(hinfpi, name)(cstr_catalogue, ax=ax) is fig
    assert ax.get_title()
    new = getattr(hinfpi, name)(cstr_catalogue)
    assert new is not fig
    plt.close("all")


def test_reference_plot_marks_target_and_band(cstr_catalogue):
    import matplotlib.pyplot as plt

    fig = hinfpi.plot_reference(cstr_catalogue)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("target" in s for s in labels) and any("band" in s for s in labels)
    assert len(ax.get_lines()) >= 8  # six responses, the optimum's and the target line
    plt.close("all")


def test_bode_plot(cstr_catalogue):
    import matplotlib.pyplot as plt

    fig = hinfpi.plot_bode(cstr_catalogue)
    assert len(fig.axes) == 2
    fig2, axes = plt.subplots(2, 1)
    assert hinfpi.plot_bode(cstr_catalogue, "C3", ax=axes) is fig2
    assert "C3" in axes[0].get_title()
    plt.close("all")


def test_default_specification_gives_a_design_that_settles():
    from hinfpi.specification import STABILITY_MARGIN

    plant = hinfpi.examples.cstr()
    cat = hinfpi.catalogue(plant, n=3)
    reach = hinfpi.max_decay(plant).sigma
    assert cat.sigma == pytest.approx(STABILITY_MARGIN * reach, rel=1e-12)
    assert cat.rule.startswith("stability with a margin") and cat.settling_time is None
    horizon = plant.delay + math.log(2500.0) / cat.sigma
    for c in cat.everything:
        assert c.decay >= cat.sigma * (1 - 1e-6)
        assert 0 < c.reference.t[-1] <= horizon * (1 + 1e-12)
        assert math.isfinite(c.reference.settling_time)
        assert c.reference.settling_time < c.reference.t[-1]
    assert cat.optimum.J < min(c.J for c in cat.candidates)
    explicit = hinfpi.catalogue(plant, sigma=0.0, n=3)
    assert explicit.to_records() == cat.to_records()


def test_pareto_candidates_lie_on_the_front_of_the_measured_set(cstr_catalogue):
    from hinfpi.tradeoff import pareto_front

    cat = hinfpi.catalogue(hinfpi.examples.cstr(), settling_time=90.0, placement="pareto", n=5)
    tr = cat.tradeoff
    front = tr.front
    # The front: no feasible grid point beats a front point in both J and load IAE.
    ok = tr.feasible
    j, iae = tr.J[ok], tr.measured.load_iae[ok]
    for row in front:
        assert not np.any((j < row[2]) & (iae < row[3]))
    assert np.all(np.diff(front[:, 2]) > 0) and np.all(np.diff(front[:, 3]) < 0)
    # Candidates are front points, meeting Ts as measured, spread from least J on.
    assert len(cat.candidates) >= 3
    for c in cat.candidates:
        assert c.meets_settling_time and c.reference.settling_time <= 90.0
        assert any(np.isclose(c.kp, front[:, 0]) & np.isclose(c.ki, front[:, 1]))
    assert min(c.J for c in cat.candidates) == pytest.approx(cat.optimum.J, rel=1e-9)
    # The helper itself, on a case worked by hand.
    pts = pareto_front(
        np.arange(4.0),
        np.zeros(4),
        np.array([1.0, 2.0, 1.5, 3.0]),
        np.array([5.0, 1.0, 4.0, 2.0]),
        np.ones(4, dtype=bool),
    )
    np.testing.assert_array_equal(pts[:, 0], [0.0, 2.0, 1.0])


def test_a_p_controller_with_an_offset_does_not_meet_a_settling_time():
    # Found by a hostile test: P control of the CSTR settles (about its own
    # final value kp G(0)/(1 + kp G(0)) = 0.3924/1.3924 = 0.2818) in 35 s,
    # and was recommended as meeting Ts = 90.
    plant = hinfpi.examples.cstr()
    cat = hinfpi.catalogue(
        plant, settling_time=90, placement=[hinfpi.PI(0.3, 0.0), (0.25, 0.25 / 12)], optimum=False
    )
    (p,) = [c for c in cat.candidates if c.ki == 0]  # candidates are in order of kp
    assert p.reference.y[-1] == pytest.approx(0.3924 / 1.3924, abs=1e-3)
    assert p.reference.settling_time < 90 and p.meets_settling_time is False
    # On an integrating plant the same P loop has no offset, and may meet it.
    integ = hinfpi.Plant([1.0], [10.0, 1.0, 0.0], 2.0)
    cat = hinfpi.catalogue(integ, settling_time=200, placement=[(0.05, 0.0)], optimum=False)
    (c,) = cat.candidates
    assert abs(c.reference.y[-1] - 1) < 1e-3 and c.meets_settling_time is True


def test_best_under_sigma_alone_is_in_the_region():
    plant = hinfpi.examples.cstr()
    points = [hinfpi.PI(0.3, 0.0), (0.25, 0.25 / 12)]  # the P point has a root at s = 0
    cat = hinfpi.catalogue(plant, sigma=0.03, placement=points, optimum=False)
    assert hinfpi.abscissa(plant, 0.25, 0.25 / 12) < -0.03
    (p,) = [c for c in cat.candidates if c.ki == 0]
    assert all(p.J < c.J for c in cat.candidates if c is not p)  # least J, but outside
    assert (cat.best.kp, cat.best.ki) == (0.25, 0.25 / 12)
