"""One PI for a family of plants, checked against references computed here:
each member's own results, dense frequency grids in numpy, and closed-loop
roots of high-order Padé models by numpy (python-control's ``pade``)."""

from __future__ import annotations

import math
import multiprocessing
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor

import control
import numpy as np
import pytest
import shapely

import hinfpi
from hinfpi import Family, Plant
from hinfpi.errors import ArgumentError, ArgumentTypeError, SamplingWarning

CSTR = hinfpi.examples.cstr()
# Gain ±15 % and dead time 4–6 s: 9 members.
FAM = Family.vary(CSTR, k=(0.85, 1.15), delay=(4.0, 6.0), n=3)
# Its corners: 4 members, for the slower designs.
FAM4 = Family.vary(CSTR, k=(0.85, 1.15), delay=(4.0, 6.0), n=2)
SIGMA = math.log(50) / 120


def _resonant(L: float) -> Plant:
    """A lightly damped plant (ζ = 0.02, ω0 = 1) with dead time L."""
    return Plant([1.0], [1.0, 0.04, 1.0], L)


def pade_abscissa(plant: Plant, kp: float, ki: float, order: int = 16) -> float:
    """Rightmost closed-loop root of the loop with a Padé model of the delay."""
    num, den = np.array(plant.num), np.array(plant.den)
    if plant.has_delay:
        pn, pd = control.pade(plant.delay, order)
        num, den = np.polymul(num, pn), np.polymul(den, pd)
    char = np.polyadd(np.polymul([1.0, 0.0], den), np.polymul([kp, ki], num))
    return float(np.roots(char).real.max())


def dense_j(plant: Plant, kp: float, ki: float) -> float:
    """max |S(jω)| on a dense log grid, numpy only."""
    w = np.geomspace(1e-4, 20.0, 400_000)
    s = 1j * w
    g = np.polyval(plant.num, s) / np.polyval(plant.den, s) * np.exp(-plant.delay * s)
    return float(np.max(1.0 / np.abs(1.0 + (kp + ki / s) * g)))


# Construction ------------------------------------------------------------


def test_grid_holds_members_ranges_and_nominal():
    fam = Family.grid(lambda k, L: Plant.fopdt(k, 10.0, L), k=(0.8, 1.2), L=(1.0, 2.0), n=5)
    assert len(fam) == 25 and fam.ranges == {"k": (0.8, 1.2), "L": (1.0, 2.0)}
    assert fam.params[0] == {"k": 0.8, "L": 1.0} and fam.names[-1] == "k=1.2, L=2"
    assert fam.nominal == Plant.fopdt(1.0, 10.0, 1.5) and fam.nominal_name == "k=1, L=1.5"
    assert list(fam)[3] == fam[3] == Plant.fopdt(0.8, 10.0, 1.75)
    fine = fam.refine(4)
    assert len(fine) == 17**2 and set(fam.plants) <= set(fine.plants)
    explicit = Family([CSTR, Plant.fopdt(1, 2, 1)], names=["a", "b"])
    assert explicit.nominal == CSTR and not explicit.sampled
    with pytest.raises(ArgumentError, match="explicit"):
        explicit.refine()
    with pytest.raises(ArgumentError, match="distinct"):
        Family([CSTR, CSTR], names=["a", "a"])
    with pytest.raises(ArgumentError, match="cannot vary"):
        Family.vary(CSTR, gain=(1, 2))


def test_vary_scales_gain_time_constants_and_sets_delay():
    fam = Family.vary(CSTR, k=(0.5, 2.0), tau=(1.0, 2.0), n=2)
    p = fam[3]  # k = 2, tau = 2
    w = np.array([0.01, 0.1, 1.0])
    np.testing.assert_allclose(
        p.freqresp(w),
        2.0 * CSTR.freqresp(2.0 * w) * np.exp(-1j * w * CSTR.delay * (1 - 2.0)),
        rtol=1e-12,
    )
    lag = Family.vary(CSTR, T2=(3.0, 9.0), delay=(4.0, 6.0), n=2)[1]
    ref = Plant.sopdt(1.308, 13.515, 3.0, 6.0)
    np.testing.assert_allclose(lag.den, ref.den, rtol=1e-12)
    assert lag.delay == 6.0 and lag.num.tolist() == [1.308]


def test_pickles_with_its_builder():
    again = pickle.loads(pickle.dumps(FAM, protocol=5))
    assert again == FAM and again.build is not None
    assert again.refine(2).plants == FAM.refine(2).plants
    # A lambda cannot travel by plain pickle: the members do, without it.
    lam = pickle.loads(pickle.dumps(Family.grid(lambda k: Plant.fopdt(k, 1, 1), k=(1, 2), n=2)))
    assert len(lam) == 2 and lam.build is None
    assert "FAM" not in FAM.to_json() and len(FAM.to_dict()["members"]) == 9


# Region ------------------------------------------------------------------


def test_region_is_the_and_of_the_members():
    reg = hinfpi.region(FAM, SIGMA)
    assert not reg.empty and {c.member for c in reg.curves} == set(FAM.names)
    rng = np.random.default_rng(3)
    kp0, kp1, ki0, ki1 = reg.window
    kp, ki = rng.uniform(kp0, kp1, 400), rng.uniform(ki0, ki1, 400)
    each = np.array([hinfpi.region(p, SIGMA).contains(kp, ki) for p in FAM])
    got = reg.contains(kp, ki)
    np.testing.assert_array_equal(got, each.all(axis=0))
    assert 40 < got.sum() < 360  # both verdicts are exercised
    # Away from the boundary the polygons, and Padé roots, agree with it.
    pts = shapely.points(kp, ki)
    inside = shapely.contains(reg.geometry, pts)
    far = shapely.distance(pts, reg.geometry.boundary) > 0.01 * (kp1 - kp0)
    np.testing.assert_array_equal(inside[far], got[far])
    worst = np.array(
        [max(pade_abscissa(p, a, b) for p in FAM) for a, b in zip(kp, ki, strict=True)]
    )
    clear = np.abs(worst + SIGMA) > 2e-4
    np.testing.assert_array_equal((worst < -SIGMA)[clear], got[clear])


def test_abscissa_is_the_largest_and_margins_name_the_worst():
    kp, ki = np.array([0.15, 0.3, 0.6]), np.array([0.012, 0.02, 0.03])
    a = hinfpi.abscissa(FAM, kp, ki)
    np.testing.assert_array_equal(a, np.max([hinfpi.abscissa(p, kp, ki) for p in FAM], axis=0))
    m = hinfpi.margins(FAM, 0.25, 0.02)
    each = [hinfpi.margins(p, 0.25, 0.02) for p in FAM]
    k = int(np.argmax([e.ms for e in each]))
    assert m.member == FAM.names[k] == "k=1.15, delay=6" and m.ms == each[k].ms
    assert m.delay_margin == each[k].delay_margin
    rs = hinfpi.step_response(FAM, 0.25, 0.02)
    assert (
        len(rs) == 9
        and rs[4].settling_time == hinfpi.step_response(FAM[4], 0.25, 0.02).settling_time
    )


# Worst-case J ------------------------------------------------------------


def test_worst_case_j_is_the_largest_member_j():
    kp, ki = np.array([0.12, 0.25, 0.4]), np.array([0.01, 0.02, 0.025])
    peak = hinfpi.sensitivity_peak(FAM, kp, ki)
    for i in range(3):
        dense = [dense_j(p, kp[i], ki[i]) for p in FAM]
        assert peak.J[i] == pytest.approx(max(dense), rel=2e-5)
        assert peak.J[i] >= max(dense) * (1 - 1e-12)
        assert peak.member[i] == int(np.argmax(dense))


def test_sweep_maps_are_worst_and_joint():
    kp, ki = np.linspace(0.1, 0.5, 12), np.linspace(0.005, 0.03, 10)
    sw = hinfpi.sweep(FAM, kp, ki, sigma=SIGMA)
    each = [hinfpi.sweep(p, kp, ki, sigma=SIGMA) for p in FAM]
    np.testing.assert_array_equal(sw.J, np.max([e.J for e in each], axis=0))
    np.testing.assert_array_equal(sw.admissible, np.all([e.admissible for e in each], axis=0))
    assert sw.best is not None and sw.best.J <= np.min(sw.J[sw.admissible])
    assert sw.best.J == pytest.approx(float(hinfpi.sensitivity_peak(FAM, sw.best.kp, sw.best.ki).J))


# Optimum -----------------------------------------------------------------


def _dense_worst_grid(fam: Family, sigma: float, box: tuple, n: int) -> float:
    """The least worst-case J over an n × n grid: every member's |S| on a
    dense numpy frequency grid, admissibility by Padé roots."""
    kp, ki = np.meshgrid(np.linspace(box[0], box[1], n), np.linspace(box[2], box[3], n))
    kp, ki = kp.ravel(), ki.ravel()
    s = 1j * np.geomspace(1e-3, 2.0, 20_000)
    worst = np.zeros(len(kp))
    ok = np.ones(len(kp), dtype=bool)
    for p in fam:
        g = np.polyval(p.num, s) / np.polyval(p.den, s) * np.exp(-p.delay * s)
        ret = np.abs(1.0 + kp[:, None] * g + ki[:, None] * (g / s))
        worst = np.maximum(worst, 1.0 / ret.min(axis=1))
        ok &= np.array([pade_abscissa(p, a, b, 10) < -sigma for a, b in zip(kp, ki, strict=True)])
    return float(worst[ok].min())


def test_optimize_is_no_worse_than_a_dense_grid_and_stable_for_all():
    fam = FAM4
    opt = hinfpi.optimize(fam, sigma=SIGMA)
    b = hinfpi.region(fam, SIGMA).bounds
    grid_best = _dense_worst_grid(fam, SIGMA, b, 25)
    assert opt.J <= grid_best * (1 + 1e-6)
    assert opt.J == pytest.approx(max(dense_j(p, opt.kp, opt.ki) for p in fam), rel=2e-5)
    for p, row in zip(fam, opt.certificate["members"], strict=True):
        assert pade_abscissa(p, opt.kp, opt.ki) < -SIGMA + 1e-6
        assert row["J"] <= opt.J * (1 + 1e-12)
    assert opt.member in fam.names and not opt.certificate["verification"]["flagged"]


def test_measured_optimize_settles_for_every_member():
    opt = hinfpi.optimize(FAM4, settling_time=120)
    assert max(r["settling_time"] for r in opt.certificate["members"]) <= 120
    # The answer is measured over the search's 10 Ts, the members over their
    # own horizons: the same to the engine's accuracy.
    worst = max(r["settling_time"] for r in opt.certificate["members"])
    assert opt.settling_time == pytest.approx(worst, rel=1e-9)
    # Independently: each member's Padé loop simulated by python-control.
    t = np.linspace(0, 600, 6001)
    for p in FAM4:
        pn, pd = control.pade(p.delay, 12)
        loop = control.tf([opt.kp, opt.ki], [1, 0]) * control.tf(p.num, p.den) * control.tf(pn, pd)
        y = control.step_response(control.feedback(loop, 1), t).outputs
        out = np.flatnonzero(np.abs(y - 1) > 0.02)
        assert t[out[-1] + 1] <= 120 * 1.01


# Continuous ranges ---------------------------------------------------------


def test_uncertain_delay_the_finer_check_catches_what_the_ends_miss():
    a, b = 1 + np.pi, 1 + 3 * np.pi  # the resonance turns the loop by 2π over [a, b]
    ends = Family.grid(_resonant, L=(a, b), n=2)
    reg = hinfpi.region(ends, 0.0)
    rng = np.random.default_rng(7)
    kp0, kp1, ki0, ki1 = reg.bounds
    kp, ki = rng.uniform(kp0, kp1, 300), rng.uniform(ki0, ki1, 300)
    ok = reg.contains(kp, ki)
    kp, ki = kp[ok][:40], ki[ok][:40]
    delays = np.linspace(a, b, 121)
    missed = 0
    for x, y in zip(kp, ki, strict=True):
        scan = np.array([pade_abscissa(_resonant(L), x, y) for L in delays])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            v = hinfpi.verify(ends, x, y)
        (cert,) = v.delays
        if (scan > 1e-6).any():
            missed += 1
            assert v.leaves_region and v.flagged and not cert.stable
            # The certificate's first unstable delay: a root on the axis there.
            assert abs(pade_abscissa(_resonant(cert.first_unstable), x, y)) < 1e-5
            assert (scan[delays < cert.first_unstable - 1e-3] < 0).all()
        elif (scan < -1e-3).all():
            assert cert.stable
    # The end members' intersection is wrong over the interval for most of it.
    assert missed >= 20
    # The sampled check alone sees it too: at the middle delay.
    v = hinfpi.verify(ends, 0.05, 0.01)
    assert v.outside == ("L=7.283",) and v.j_worse and math.isinf(v.fine_J)


def test_optimize_warns_when_the_finer_sample_fails():
    ends = Family.grid(_resonant, L=(1 + np.pi, 1 + 3 * np.pi), n=2)
    with pytest.warns(SamplingWarning, match="FLAGGED"):
        opt = hinfpi.optimize(ends, sigma=0.002)
    assert opt.certificate["verification"]["flagged"]


# Catalogue, report, command line ---------------------------------------------


@pytest.fixture(scope="module")
def cat4():
    return hinfpi.catalogue(FAM4, sigma=SIGMA, n=3)


def test_catalogue_places_on_the_robust_boundary_and_takes_the_worst(cat4):
    assert cat4.family is FAM4 and len(cat4.candidates) == 3
    for c in cat4.everything:
        each = [float(hinfpi.sensitivity_peak(p, c.kp, c.ki)[0]) for p in FAM4]
        assert c.J == max(each) and c.worst == FAM4.names[int(np.argmax(each))]
        assert c.nominal_J == float(hinfpi.sensitivity_peak(CSTR, c.kp, c.ki)[0])
        assert len(c.members) == len(c.member_loads) == 4
        assert c.settling_time == max(r.settling_time for r in c.members)
        assert not c.verification.flagged and c.verification.samples == 25
    for c in cat4.candidates:
        a = [float(hinfpi.abscissa(p, c.kp, c.ki)) for p in FAM4]
        # A root pair on -sigma + jω for one member, every other root left of it.
        assert max(a) == pytest.approx(-SIGMA, abs=1e-6 * SIGMA + 1e-9)
        assert c.s is not None and c.s.real == pytest.approx(-SIGMA)
    assert (
        cat4.to_dict()["family"]
        and cat4.to_records()[0]["J_nominal"] == cat4.candidates[0].nominal_J
    )


def test_report_shows_the_family(cat4, tmp_path):
    from hinfpi.report import write_report

    files = write_report(cat4, tmp_path)
    page = files["report.html"].read_text()
    assert "Plant family" in page and "k=1.15, delay=6" in page and "J nominal" in page
    assert "tradeoff.png" not in {p.name for p in files.values()}
    for name in ("region", "reference", "disturbance", "criterion", "bode"):
        assert files[f"{name}.png"].stat().st_size > 10_000


def test_cli_designs_for_a_varied_plant_and_a_family_file(tmp_path, capsys):
    from hinfpi.cli import main

    out = tmp_path / "vary"
    args = ["design", "--example", "cstr", "--vary", "k=0.85:1.15", "--vary", "delay=4:6"]
    assert main([*args, "--n-vary", "2", "--sigma", "0.0326", "--n", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("family  4 plants") and "finer   C1: worst of 25 sampled plants" in text
    assert '"family": true' in (out / "catalogue.json").read_text()
    csv = tmp_path / "plants.csv"
    csv.write_text("name,num,den,delay\nlow,1.1,84.347 19.756 1,4\nhigh,1.5,84.347 19.756 1,6\n")
    assert (
        main(["design", "--family", str(csv), "--sigma", "0.03", "--n", "2", "--out", str(out)])
        == 0
    )
    assert "family  2 plants (low, high)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["design", "--family", str(csv), "--vary", "k=1:2", "--out", str(out)])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):
        main(["design", "--example", "cstr", "--vary", "gain=1:2", "--out", str(out)])
    assert "cannot vary 'gain'" in capsys.readouterr().err


# Batches -------------------------------------------------------------------


def test_process_pool_and_dask_give_the_serial_answer(cat4):
    kw = {"sigma": SIGMA, "n": 3}
    serial = cat4.to_records()
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
        (pooled,) = hinfpi.design_many([FAM4], executor=pool, **kw)
    # The records hold every candidate's figures and "opt", the optimum.
    assert pooled.to_records() == serial and pooled.plant == FAM4
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        (dasked,) = hinfpi.design_many([FAM4], executor=client.get_executor(), **kw)
    assert dasked.to_records() == serial


# Found by a hostile test ----------------------------------------------------


def test_members_with_no_common_controller():
    unstable, slow = hinfpi.Plant([1], [10, -1], 0.5), hinfpi.Plant([5], [10, 1], 10.0)
    fam = hinfpi.Family([unstable, slow])
    reg = hinfpi.region(fam)
    # It read as a region with NaN bounds, and optimize failed on "kp: nan".
    assert reg.empty and reg.bounds is None and reg.polygons == ()
    with pytest.raises(ArgumentError, match="no PI stabilises every member"):
        hinfpi.optimize(fam)


def test_the_default_margin_is_one_every_member_can_have():
    # Each member alone reaches a decay the three together do not: the least
    # member margin left the joint region empty.
    P = hinfpi.Plant
    fam = hinfpi.Family([P([1], [5, 1, 0], 1.0), P([1], [10, -1], 1.0), P([2], [10, 1], 1.0)])
    opt = hinfpi.optimize(fam)
    assert "halved" in opt.certificate["rule"]
    for member in fam:
        assert hinfpi.abscissa(member, opt.kp, opt.ki) < 0


@pytest.mark.parametrize(
    "build, exc, word",
    [
        (lambda: hinfpi.Family(hinfpi.examples.cstr()), ArgumentTypeError, "plants"),
        (lambda: hinfpi.Family([CSTR, CSTR], names=[1, "1"]), ArgumentTypeError, "names"),
        (lambda: hinfpi.Family([CSTR, CSTR], names="ab"), ArgumentTypeError, "names"),
        (lambda: hinfpi.Family.vary(3, k=(1, 2)), ArgumentTypeError, "plant"),
        (lambda: hinfpi.Family.vary(CSTR, tau=(-2, -1)), ArgumentError, "tau"),
        (lambda: hinfpi.Family.vary(CSTR, T1=(0, 1)), ArgumentError, "T1"),
        (lambda: hinfpi.Family.vary(CSTR, k=(-1, 1), n=3), ArgumentError, "k"),
    ],
)
def test_bad_families_are_named(build, exc, word):
    with pytest.raises(exc, match=word):
        build()


def test_a_forking_pool_designs_as_here_and_a_binary_file_is_named(tmp_path):
    from hinfpi.batch import design_many, read_plants

    # This process has run the core's threads: the forked worker makes its own.
    here = design_many([CSTR], settling_time=90.0, optimum=False)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
        there = design_many([CSTR], settling_time=90.0, optimum=False, executor=pool)
    assert [c.to_json() for c in there] == [c.to_json() for c in here]
    junk = tmp_path / "b.csv"
    junk.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ArgumentError, match="UTF-8"):
        read_plants(junk)
    with pytest.raises(ArgumentError, match="folder"):
        read_plants(tmp_path)
