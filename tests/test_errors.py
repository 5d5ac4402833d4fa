"""Every bad input gets a hinfpi.errors exception that names the argument."""

import control
import numpy as np
import pytest

import hinfpi
from hinfpi.errors import ArgumentError, ArgumentTypeError, HinfpiError, PlantError, ShapeError


@pytest.mark.parametrize(
    "num,den,delay,exc,word",
    [
        ([], [1, 1], 0.0, PlantError, "num"),
        ([1], [], 0.0, PlantError, "den"),
        ([0, 0], [1, 1], 0.0, PlantError, "num"),
        ([np.nan], [1, 1], 0.0, PlantError, "num"),
        ([1], [1, np.inf], 0.0, PlantError, "den"),
        ([1, 0, 0], [1, 1], 0.0, PlantError, "improper"),
        ([1], [1, 1], -1.0, ArgumentError, "delay"),
        ([1], [1, 1], np.nan, ArgumentError, "delay"),
        ([1, 2], [1, 1], 0.5, PlantError, "neutral"),
        (["a"], [1, 1], 0.0, ArgumentTypeError, "num"),
        ([1j], [1, 1], 0.0, ArgumentTypeError, "num"),
        # As a scalar bool is refused: True is no coefficient (hostile finding).
        ([True], [1, 1], 0.0, ArgumentTypeError, "num: must hold real numbers, got dtype bool"),
        ([[1, 2]], [1, 1, 1], 0.0, PlantError, "SISO"),
    ],
)
def test_bad_plants(num, den, delay, exc, word):
    with pytest.raises(exc, match=word):
        hinfpi.Plant(num, den, delay)


def test_errors_subclass_builtins():
    assert issubclass(PlantError, ValueError) and issubclass(ArgumentTypeError, TypeError)
    assert issubclass(ShapeError, ValueError) and issubclass(PlantError, HinfpiError)


def test_mimo_and_foreign_systems_are_refused():
    mimo = control.tf([[[1], [1]]], [[[1, 1], [1, 2]]])
    with pytest.raises(PlantError, match="SISO"):
        hinfpi.Plant.from_control(mimo)
    with pytest.raises(PlantError, match="continuous"):
        hinfpi.Plant.from_control(control.tf([1], [1, 0.5], dt=0.1))
    with pytest.raises(ArgumentTypeError, match="sys"):
        hinfpi.Plant.from_control("G(s)")


def test_bad_delay_models():
    p = hinfpi.examples.cstr()
    with pytest.raises(ArgumentError, match="order"):
        hinfpi.Pade(0)
    with pytest.raises(ArgumentTypeError, match="sections"):
        hinfpi.Laguerre(2.5)
    with pytest.raises(ArgumentTypeError, match="method"):
        p.approximate("pade")


def test_mismatched_gain_shapes():
    p = hinfpi.examples.cstr()
    with pytest.raises(ShapeError, match="kp, ki"):
        hinfpi.abscissa(p, np.zeros(3), np.zeros(4))
    with pytest.raises(ShapeError, match="kp, ki"):
        hinfpi.region(p).contains(np.zeros((2, 3)), np.zeros((3, 2)))
    # Broadcasting shapes are fine.
    assert hinfpi.abscissa(p, np.zeros((2, 1)), np.zeros(3)).shape == (2, 3)


def test_non_finite_gains():
    with pytest.raises(ArgumentError, match="kp"):
        hinfpi.abscissa(hinfpi.examples.cstr(), [np.nan], [0.1])
    with pytest.raises(ArgumentError, match="ki"):
        hinfpi.contains(hinfpi.examples.cstr(), [1.0], [np.inf])


@pytest.mark.parametrize(
    "kwargs,exc,word",
    [
        ({"sigma": -0.1}, ArgumentError, "sigma"),
        ({"sigma": np.nan}, ArgumentError, "sigma"),
        ({"sigma": "fast"}, ArgumentTypeError, "sigma"),
        ({"zeta": 1.5}, ArgumentError, "zeta"),
        ({"zeta": 0.0}, ArgumentError, "zeta"),
        ({"kp": (2.0, 1.0), "ki": (0, 1)}, ArgumentError, "kp"),
        ({"kp": (0.0, 1.0), "ki": 3}, ArgumentTypeError, "ki"),
    ],
)
def test_bad_region_arguments(kwargs, exc, word):
    with pytest.raises(exc, match=word):
        hinfpi.region(hinfpi.Plant([1], [1, 2, 1]), **kwargs)


def test_sector_with_exact_delay_is_refused_clearly():
    with pytest.raises(ArgumentError, match="zeta.*delay"):
        hinfpi.region(hinfpi.examples.cstr(), 0.02, zeta=0.5)
    # With the delay approximated it is fine.
    approx = hinfpi.examples.cstr().approximate(hinfpi.PadeCascade(2))
    assert not hinfpi.region(approx, 0.02, zeta=0.5).empty


def test_plant_argument_type():
    with pytest.raises(ArgumentTypeError, match="plant"):
        hinfpi.region(([1], [1, 1]))
    with pytest.raises(ArgumentTypeError, match="plant"):
        hinfpi.abscissa("G", 1.0, 1.0)


def test_sigma_beyond_reach_is_empty_not_an_error():
    assert hinfpi.region(hinfpi.examples.cstr(), 5.0).empty


def test_native_errors_map_to_hinfpi_errors():
    from hinfpi import _native

    core = _native.CorePlant(np.ones(1), np.ones(2), 1.0)
    with pytest.raises(ArgumentError, match="method"):
        core.approximate("bessel", 2)
    with pytest.raises(ArgumentError, match="kp, ki"):
        core.abscissa(np.ones(2), np.ones(3), False)


def _module(name):
    import importlib

    return importlib.import_module(name)


def _boom(*args, **kwargs):
    raise AssertionError("computed before the arguments were checked")


P = hinfpi.examples.cstr()


@pytest.mark.parametrize(
    "call,exc,word",
    [
        (lambda: hinfpi.optimize(P, settling_time=1e-300), ArgumentError, "settling_time"),
        (lambda: hinfpi.optimize(P, sigma=1e300), ArgumentError, "sigma"),
        (lambda: hinfpi.optimize(P, starts=0), ArgumentError, "starts"),
        (lambda: hinfpi.optimize(P, grid=2), ArgumentError, "grid"),
        (lambda: hinfpi.optimize(P, grid=2.5), ArgumentTypeError, "grid"),
        (lambda: hinfpi.optimize(P, tol=0.0), ArgumentError, "tol"),
        (lambda: hinfpi.max_ki(P, grid=0), ArgumentError, "grid"),
        (lambda: hinfpi.frequency_grid(P, 1.0, 0.05, n=-1), ArgumentError, "n"),
        (lambda: hinfpi.frequency_grid(P, 1.0, 0.05, n=10**9), ArgumentError, "n"),
        (lambda: hinfpi.catalogue(P, progress=5), ArgumentTypeError, "progress"),
        (lambda: hinfpi.catalogue(P, n=10000), ArgumentError, "n"),
        (lambda: hinfpi.catalogue(P, settling_time=1e-300), ArgumentError, "settling_time"),
        (lambda: hinfpi.settling_sigma(0.0), ArgumentError, "settling_time"),
        (lambda: hinfpi.settling_sigma(90.0, band=2.0), ArgumentError, "band"),
        (lambda: hinfpi.explore(P, grid=1, show=False), ArgumentError, "grid"),
    ],
)
def test_bad_design_arguments_are_refused_up_front(call, exc, word, monkeypatch):
    # Nothing may be computed first: no region, no decay search, no sweep.
    for mod in ("hinfpi.optimize", "hinfpi.catalogue", "hinfpi.explorer"):
        for name in ("region", "max_decay", "sweep"):
            if hasattr(_module(mod), name):
                monkeypatch.setattr(_module(mod), name, _boom)
    with pytest.raises(exc, match=rf"^{word}: ") as info:
        call()
    assert "omega" not in str(info.value)


def test_sigma_bound_follows_the_delay_and_the_plant_scale():
    from hinfpi.specification import MAX_SIGMA_DELAY, MAX_SIGMA_SCALE, specification

    fast = hinfpi.Plant([1.0], np.poly([-1.0, -50.0]))  # fastest scale 50
    for plant, limit in ((P, MAX_SIGMA_DELAY / P.delay), (fast, MAX_SIGMA_SCALE * 50.0)):
        assert specification(plant, None, 0.99 * limit)[0] == 0.99 * limit
        with pytest.raises(ArgumentError, match="^sigma: "):
            specification(plant, None, 1.01 * limit)
        # A settling time gives such a sigma, and exceeds the delay.
        ts = max(np.log(50) / limit, plant.delay)
        assert specification(plant, 1.01 * ts, None)[1] == 1.01 * ts
        with pytest.raises(ArgumentError, match="^settling_time: "):
            specification(plant, 0.99 * ts, None)


def test_frequency_grid_bounds_are_inclusive():
    from hinfpi.criterion import MAX_GRID

    assert len(hinfpi.frequency_grid(P, 1.0, 0.05, n=2)) >= 2
    assert len(hinfpi.frequency_grid(P, 1.0, 0.05, n=MAX_GRID)) >= MAX_GRID


def test_max_ki_grid_blames_grid_not_ms():
    with pytest.raises(ArgumentError, match="grid") as info:
        hinfpi.max_ki(P, grid=0)
    assert "ms" not in str(info.value)


def test_absurd_band_is_refused_and_a_tiny_one_is_right():
    kp, ki = 0.5, 0.02
    with pytest.raises(ArgumentError, match="w1"):
        hinfpi.sensitivity_peak(P, kp, ki, w1=1e-300)
    # Just above the floor J is still exact: |S| rises with w there, so J = |S(j w1)|.
    w1 = 1e-7
    j, wp = hinfpi.sensitivity_peak(P, kp, ki, w1=w1)
    s = 1j * w1
    g = np.polyval(P.num, s) / np.polyval(P.den, s) * np.exp(-P.delay * s)
    assert float(j) == pytest.approx(abs(1 / (1 + (kp + ki / s) * g)), rel=1e-9)
    assert float(wp) == pytest.approx(w1)


def test_explorer_refuses_a_plant_no_pi_stabilises():
    with pytest.raises(ArgumentError, match="^plant: "):
        hinfpi.explore(hinfpi.Plant([1.0], [1.0, -1.0], 3.0), show=False)


@pytest.mark.parametrize("run", [hinfpi.sweep, hinfpi.time_sweep], ids=["sweep", "time_sweep"])
def test_a_grid_beyond_the_machines_memory_is_refused(run):
    # 100 000 x 100 000: the core's allocation of 80 GB failed and aborted
    # the interpreter (hostile finding); refused before anything is made.
    axis = np.linspace(0.01, 1.0, 100_000)
    with pytest.raises(ArgumentError, match=r"^kp, ki: a 100000 x 100000 grid needs about .* GB"):
        run(P, axis, 0.1 * axis)
    # Sized before an axis is copied: one of 1e9 took 16 GB there. A
    # broadcast view holds 1e9 values in 8 bytes.
    huge = np.broadcast_to(np.float64(0.01), (10**9,))
    with pytest.raises(ArgumentError, match=r"^kp, ki: a 1 x 1000000000 grid"):
        run(P, [0.2], huge)


@pytest.mark.parametrize("run", [hinfpi.contains, hinfpi.abscissa], ids=["contains", "abscissa"])
def test_pairs_beyond_the_machines_memory_are_refused(run):
    # Broadcast views of 40000 x 40000 were expanded to 24 GB and the
    # process was killed (hostile finding): sized before any copy.
    big = np.broadcast_to(np.float64(0.5), (40_000, 40_000))
    with pytest.raises(ArgumentError, match=r"^kp, ki: 1600000000 pairs need about .* GB"):
        run(P, big, 0.02)


def test_bool_gain_arrays_are_refused_as_bool_gains_are():
    with pytest.raises(ArgumentTypeError, match="^kp: must hold real numbers, got dtype bool"):
        hinfpi.contains(P, [True, False], [0.01, 0.02])
    with pytest.raises(ArgumentTypeError, match="^kp: must hold real numbers, got dtype bool"):
        hinfpi.sensitivity_peak(P, True, 0.01)
