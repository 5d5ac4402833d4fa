"""identify: models fitted to bump-test data.

The data come from hinfpi's exact-delay simulator (RK4 with the delayed
signal interpolated, ``hinfpi.step_response`` with the controller off, where
the load response y/d = G S is G itself), superposed for piecewise-constant
inputs, with offsets, non-uniform sampling and Gaussian noise of fixed seed;
identify evaluates its models in closed form, so the two share no code. The
answers are the true parameters, the noise's own statistics, Skogestad's half
rule and designs evaluated on the true plant.
"""

import json
import math

import numpy as np
import pytest

import hinfpi
from hinfpi.cli import main
from hinfpi.errors import ArgumentError, IdentificationError, ShapeError

U0, Y0 = 10.0, 3.0


def open_loop(plant, t, u, u0=U0):
    """y - y0 of `plant` at `t` for the input `u` held from each sample to the
    next, starting from steady state at u0: the superposed step responses of
    the exact-delay simulator, sampled exactly at t - (move time)."""
    levels = np.r_[u0, u]
    moved = np.flatnonzero(np.diff(levels))
    moves, steps = t[moved], np.diff(levels)[moved]
    taus = np.unique(np.concatenate([t[t > m] - m for m in moves] + [[0.0]]))
    step = hinfpi.step_response(plant, 0.0, 0.0, taus, input="load").y
    y = np.zeros_like(t)
    for m, d in zip(moves, steps, strict=True):
        after = t > m
        y[after] += d * step[np.searchsorted(taus, t[after] - m)]
    return y


def bump(plant, *, duration, n, moves, seed=0, noise=0.01, jitter=0.4):
    """A bump test: n samples over `duration`, each jittered by up to
    ``jitter`` of the mean sampling interval dt; the input starts at U0 and
    moves by du at each (time, du) of `moves`; noise of standard deviation
    `noise` times the largest excursion of the clean response.

    Returns t, u, y, the clean y, and dt."""
    rng = np.random.default_rng(seed)
    dt = duration / (n - 1)
    t = np.arange(n) * dt + rng.uniform(-jitter, jitter, n) * dt
    t[0] = 0.0
    u = np.full(n, U0)
    for at, du in moves:
        u[t >= at] += du
    clean = Y0 + open_loop(plant, t, u)
    y = clean + noise * np.max(np.abs(clean - Y0)) * rng.standard_normal(n)
    return t, u, y, clean, dt


def underdamped(k, wn, zeta, delay):
    return hinfpi.Plant([k * wn**2], [1.0, 2.0 * zeta * wn, wn**2], delay)


# name: (true plant, model, true parameters, bump-test arguments). At 1 %
# noise the errors are statistical, so the records are long enough that 2 %
# is at least 2.5 standard errors of every parameter: the second lag of an
# SOPDT needs the most data (with one step and 300 samples, T2's standard
# error is 6 %; here, four moves and 16001 samples, 0.8 %).
CASES = {
    "fopdt": (
        hinfpi.Plant.fopdt(2.0, 3.0, 1.3),
        "fopdt",
        {"k": 2.0, "T": 3.0, "L": 1.3},
        {"duration": 25.0, "n": 1000, "moves": [(2.0, 0.5)]},
    ),
    "sopdt": (
        hinfpi.Plant.sopdt(1.5, 4.0, 1.5, 2.2),
        "sopdt",
        {"k": 1.5, "T1": 4.0, "T2": 1.5, "L": 2.2},
        {
            "duration": 160.0,
            "n": 16001,
            "moves": [(3.0, 1.0), (43.0, -1.0), (83.0, 1.0), (123.0, -1.0)],
        },
    ),
    "underdamped": (
        underdamped(2.0, 0.5, 0.3, 1.0),
        "sopdt-underdamped",
        {"k": 2.0, "wn": 0.5, "zeta": 0.3, "L": 1.0},
        {"duration": 60.0, "n": 2000, "moves": [(2.0, 1.0)]},
    ),
    # A doublet: up, down through the start, back; never a clean step.
    "fopdt-doublet": (
        hinfpi.Plant.fopdt(2.0, 3.0, 1.3),
        "fopdt",
        {"k": 2.0, "T": 3.0, "L": 1.3},
        {"duration": 40.0, "n": 400, "moves": [(2.0, 0.5), (8.0, -1.0), (14.0, 0.5)]},
    ),
}


def test_the_generator_is_the_closed_form():
    t = np.sort(np.random.default_rng(5).uniform(0.0, 20.0, 80))
    u = np.where(t >= 2.0, U0 + 0.5, U0)
    move = t[t >= 2.0][0]  # held: the input moves at the first sample from 2 on
    y = open_loop(hinfpi.Plant.fopdt(2.0, 3.0, 1.3), t, u)
    exact = np.where(t > move + 1.3, 0.5 * 2.0 * (1.0 - np.exp(-(t - move - 1.3) / 3.0)), 0.0)
    np.testing.assert_allclose(y, exact, atol=1e-10)


@pytest.mark.parametrize("name", sorted(CASES))
def test_parameters_within_2_percent_at_1_percent_noise(name):
    plant, model, truth, args = CASES[name]
    t, u, y, clean, _ = bump(plant, **args)
    fit = hinfpi.identify(t, u, y, model)
    assert list(fit.params) == list(truth)
    for key, value in truth.items():
        assert fit.params[key] == pytest.approx(value, rel=0.02), key
        # The Jacobian's standard errors account for the actual error.
        assert abs(fit.params[key] - value) < 4.0 * fit.stderr[key], key
    assert fit.u0 == U0 and fit.y0 == pytest.approx(Y0, abs=0.01 * np.ptp(clean))
    # A right model leaves the noise: fit % as compare computes it from the noise itself.
    expected = 100.0 * (1.0 - np.linalg.norm(y - clean) / np.linalg.norm(y - y.mean()))
    assert fit.fit_percent == pytest.approx(expected, abs=0.3)
    np.testing.assert_allclose(fit.residual, y - fit.y_model)
    assert fit.skipped == 0


def test_plant_is_the_named_model():
    plant, model, truth, args = CASES["underdamped"]
    t, u, y, _, _ = bump(plant, **args)
    fit = hinfpi.identify(t, u, y, model)
    p = fit.params
    w = np.array([0.1, 0.5, 2.0])
    s = 1j * w
    closed = p["k"] * p["wn"] ** 2 / (s**2 + 2 * p["zeta"] * p["wn"] * s + p["wn"] ** 2)
    np.testing.assert_allclose(fit.plant.freqresp(w), closed * np.exp(-p["L"] * s), rtol=1e-12)
    assert hinfpi.Plant.from_step_data(t, u, y, model) == fit.plant


@pytest.mark.parametrize(
    "plant, model, delay_key",
    [
        (hinfpi.Plant.fopdt(2.0, 3.0, 1.337), "fopdt", "L"),
        (hinfpi.Plant.sopdt(1.0, 3.0, 1.0, 2.71), "sopdt", "L"),
        (hinfpi.Plant([0.4], [1.0, 0.0], 1.737), "ipdt", "L"),
    ],
)
def test_delay_to_a_tenth_of_the_sample_time_without_noise(plant, model, delay_key):
    # Coarse, jittered sampling (dt = 0.5) and delays off any grid: a delay
    # rounded to the samples would miss by up to dt/2.
    moves = [(2.0, 1.0), (6.0, -1.0)] if model == "ipdt" else [(2.0, 1.0)]
    t, u, y, _, dt = bump(plant, duration=30.0, n=61, moves=moves, noise=0.0)
    fit = hinfpi.identify(t, u, y, model)
    assert abs(fit.params[delay_key] - plant.delay) < dt / 10


def test_delay_to_a_tenth_of_the_sample_time_at_1_percent_noise():
    # At 1 % noise the delay's error is statistical, about its standard error,
    # which grows relative to dt as the sampling gets finer (dt/10 holds here,
    # T/dt = 6; at T/dt = 50 the error is a few tenths of dt).
    plant = hinfpi.Plant.fopdt(2.0, 3.0, 1.337)
    t, u, y, _, dt = bump(plant, duration=25.0, n=51, moves=[(2.0, 1.0)])
    fit = hinfpi.identify(t, u, y, "fopdt")
    assert abs(fit.params["L"] - plant.delay) < dt / 10


def test_standard_errors_match_the_scatter_over_noise_draws():
    plant = hinfpi.Plant.fopdt(2.0, 3.0, 1.3)
    fits = [
        hinfpi.identify(*bump(plant, duration=25.0, n=100, moves=[(2.0, 1.0)], seed=s)[:3])
        for s in range(30)
    ]
    for key in ("k", "T", "L"):
        scatter = np.std([f.params[key] for f in fits], ddof=1)
        reported = np.mean([f.stderr[key] for f in fits])
        assert reported == pytest.approx(scatter, rel=0.35), key


def test_ipdt_from_a_pulse_within_3_percent():
    plant = hinfpi.Plant([0.4], [1.0, 0.0], 1.7)
    t, u, y, _, _ = bump(plant, duration=20.0, n=200, moves=[(2.0, 1.0), (5.0, -1.0)])
    fit = hinfpi.identify(t, u, y, "ipdt")
    assert fit.params["k"] == pytest.approx(0.4, rel=0.03)
    assert fit.params["L"] == pytest.approx(1.7, rel=0.03)
    assert fit.plant == hinfpi.Plant([fit.params["k"]], [1.0, 0.0], fit.params["L"])


def test_given_baselines_and_a_record_that_starts_with_the_move():
    # u0 differs from u[0]: the input moved at t[0]; y0 held at the truth.
    plant = hinfpi.Plant.fopdt(2.0, 3.0, 1.3)
    t, u, y, _, _ = bump(plant, duration=25.0, n=250, moves=[(0.0, 0.5)])
    assert np.all(u == U0 + 0.5)
    fit = hinfpi.identify(t, u, y, "fopdt", u0=U0, y0=Y0)
    assert fit.y0 == Y0 and fit.u0 == U0
    for key, value in CASES["fopdt"][2].items():
        assert fit.params[key] == pytest.approx(value, rel=0.02), key


def test_nan_samples_are_skipped_and_counted():
    plant, model, truth, args = CASES["fopdt"]
    t, u, y, _, _ = bump(plant, **args)
    y, t = y.copy(), t.copy()
    y[[5, 60, 61]] = np.nan
    t[100] = np.nan
    fit = hinfpi.identify(t, u, y, model)
    assert fit.skipped == 4 and len(fit.t) == len(t) - 4
    keep = np.isfinite(t) & np.isfinite(y)
    again = hinfpi.identify(t[keep], u[keep], y[keep], model)
    assert fit.params == pytest.approx(again.params, rel=1e-6)


SKOGESTAD = {
    # Half rule for e^{-0.5 s}/(s+1)^4: half of the largest neglected lag to
    # the kept one, the rest (and its other half) to the delay.
    "fopdt": hinfpi.Plant.fopdt(1.0, 1.5, 0.5 + 0.5 + 1.0 + 1.0),
    "sopdt": hinfpi.Plant.sopdt(1.0, 1.0, 1.5, 0.5 + 0.5 + 1.0),
}
FOURTH = hinfpi.Plant([1.0], np.poly([-1.0] * 4), 0.5)


@pytest.fixture(scope="module")
def reduction_data():
    return bump(FOURTH, duration=20.0, n=300, moves=[(1.0, 1.0)])


@pytest.mark.parametrize("model, tolerance", [("fopdt", 0.05), ("sopdt", 0.02)])
def test_model_reduction_beats_the_half_rule(model, tolerance, reduction_data):
    t, u, y, _, _ = reduction_data
    fit = hinfpi.identify(t, u, y, model)
    true = hinfpi.step_response(FOURTH, 0.0, 0.0, input="load")
    # Over the true step response's transient, until it is within 2 % for good.
    ts = true.t[np.flatnonzero(np.abs(true.y - 1.0) > 0.02)[-1]]
    grid = np.linspace(0.0, ts, 1001)
    ref = hinfpi.step_response(FOURTH, 0.0, 0.0, grid, input="load").y

    def deviation(plant):
        e = hinfpi.step_response(plant, 0.0, 0.0, grid, input="load").y - ref
        return math.sqrt(np.mean(e**2)), float(np.max(np.abs(e)))

    rms, peak = deviation(fit.plant)
    half_rms, half_peak = deviation(SKOGESTAD[model])
    # RMS over the transient, relative to the final value 1: FOPDT 3.6 %,
    # SOPDT 1.5 % (half rule 7.9 % and 3.4 %). Pointwise no FOPDT comes within
    # 5 % of this S-shaped response: the peak deviations are 11.5 % and 3.5 %
    # (half rule 24 % and 8.3 %). The SOPDT merges its lags (T1 = T2 = 1.51).
    assert rms < tolerance
    assert rms < half_rms and peak < half_peak


E2E = {
    # name: (true plant, model, bump-test arguments, settling time)
    "fopdt": (CASES["fopdt"][0], "fopdt", CASES["fopdt"][3], 12.0),
    "sopdt": (CASES["sopdt"][0], "sopdt", CASES["sopdt"][3], 25.0),
    "ipdt": (
        hinfpi.Plant([0.4], [1.0, 0.0], 1.7),
        "ipdt",
        {"duration": 20.0, "n": 200, "moves": [(2.0, 1.0), (5.0, -1.0)]},
        20.0,
    ),
    "fourth-as-fopdt": (FOURTH, "fopdt", {"duration": 20.0, "n": 300, "moves": [(1.0, 1.0)]}, 15.0),
    "fourth-as-sopdt": (FOURTH, "sopdt", {"duration": 20.0, "n": 300, "moves": [(1.0, 1.0)]}, 15.0),
}


@pytest.mark.parametrize("name", sorted(E2E))
def test_design_on_the_identified_model_holds_on_the_true_plant(name):
    plant, model, args, ts = E2E[name]
    t, u, y, _, _ = bump(plant, **args)
    design = hinfpi.optimize(hinfpi.identify(t, u, y, model).plant, settling_time=ts)
    true_ms = hinfpi.margins(plant, design.kp, design.ki).ms
    true_ts = hinfpi.step_response(plant, design.kp, design.ki).settling_time
    assert true_ms == pytest.approx(design.J, rel=0.10)  # J is Ms: w1 = inf
    # The optimum sits where the settling time is active; for the IPDT that
    # is a later peak grazing the band, so an error of the other sign in the
    # model moves the measured time to the next crossing (about 2.4 Ts): with
    # this seed it does not; over 8 seeds it did for 3.
    assert true_ts == pytest.approx(design.settling_time, rel=0.10)


# --- bad data ------------------------------------------------------------

T = np.linspace(0.0, 20.0, 200)
STEP = np.where(T >= 2.0, 1.0, 0.0)
NOISE = 0.01 * np.random.default_rng(3).standard_normal(200)
RAMP = 0.4 * np.maximum(T - 2.0 - 1.7, 0.0) + NOISE
LAG = 1.0 - np.exp(-np.maximum(T - 3.0, 0.0) / 3.0) + NOISE
TWICE = T.copy()
TWICE[5] = TWICE[4]


@pytest.mark.parametrize(
    "args, kwargs, error, words",
    [
        ((T, np.ones(200), LAG), {}, ArgumentError, ["u:", "never moves"]),
        ((T, STEP, NOISE), {}, IdentificationError, ["y:", "never leaves the noise"]),
        ((T[:25], STEP[:25], LAG[:25]), {}, ArgumentError, ["y:", "4 samples after", "12"]),
        ((TWICE, STEP, LAG), {}, ArgumentError, ["t:", "strictly increasing"]),
        ((T, STEP[:-1], LAG), {}, ShapeError, ["t, u, y", "200, 199, 200"]),
        ((T, STEP, LAG), {"model": "arx"}, ArgumentError, ["model:", "'fopdt'"]),
        ((T, STEP, RAMP), {"model": "fopdt"}, IdentificationError, ["T ran", "upper", "'ipdt'"]),
        ((T, STEP, RAMP), {"model": "sopdt"}, IdentificationError, ["T1 ran", "'ipdt'"]),
        ((T, STEP, LAG), {"model": "sopdt"}, IdentificationError, ["T2 ran", "lower", "'fopdt'"]),
        (
            (T, STEP, LAG),
            {"model": "sopdt-underdamped"},
            IdentificationError,
            ["zeta ran", "'sopdt'"],
        ),
    ],
)
def test_bad_data_is_refused_with_a_clear_error(args, kwargs, error, words):
    with pytest.raises(error) as e:
        hinfpi.identify(*args, **kwargs)
    for word in words:
        assert word in str(e.value)


def test_text_is_refused_as_a_type_error():
    with pytest.raises(TypeError, match="y:"):
        hinfpi.identify(T, STEP, ["a"] * 200)


# --- output --------------------------------------------------------------


def test_json_and_figure():
    t, u, y, _, _ = bump(CASES["sopdt"][0], duration=40.0, n=300, moves=[(3.0, 1.0)])
    fit = hinfpi.identify(t, u, y, "sopdt")
    data = json.loads(fit.to_json())
    assert data["model"] == "sopdt" and data["params"] == pytest.approx(fit.params)
    assert data["stderr"] == pytest.approx(fit.stderr)
    assert data["plant"] == fit.plant.to_dict() and len(data["residual"]) == len(t)
    fig = hinfpi.plot_fit(fit)
    top, bottom = fig.axes
    np.testing.assert_array_equal(top.lines[1].get_ydata(), fit.y_model)
    np.testing.assert_array_equal(bottom.lines[0].get_ydata(), fit.residual)
    import matplotlib.pyplot as plt

    plt.close(fig)


# --- command line --------------------------------------------------------


@pytest.fixture(scope="module")
def csv_file(tmp_path_factory):
    plant = CASES["sopdt"][0]
    t, u, y, _, _ = bump(plant, duration=40.0, n=300, moves=[(3.0, 1.0)])
    path = tmp_path_factory.mktemp("data") / "bump.csv"
    lines = ["time,valve,level,note"] + [
        f"{a:.17g},{b:.17g},{c:.17g},x" for a, b, c in zip(t, u, y, strict=True)
    ]
    lines[10] = f"{t[9]:.17g},{u[9]:.17g},,x"  # sample 9 has no output
    path.write_text("\n".join(lines) + "\n")
    return path, hinfpi.identify(np.delete(t, 9), np.delete(u, 9), np.delete(y, 9), "sopdt")


COLUMNS = ["--time", "time", "--input", "valve", "--output", "level", "--model", "sopdt"]


def test_cli_identify_prints_the_fit_and_writes_it(csv_file, tmp_path, capsys):
    path, fit = csv_file
    assert main(["identify", str(path), *COLUMNS, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "1 skipped" in out and f"fit {fit.fit_percent:.2f} %" in out
    for line in fit.describe():
        assert line in out
    for name in ("fit.png", "fit.svg", "fit.json"):
        assert (tmp_path / name).stat().st_size > 0
    saved = json.loads((tmp_path / "fit.json").read_text())
    assert saved["params"] == pytest.approx(fit.params) and saved["skipped"] == 1


def test_cli_design_from_step_data_opens_with_the_fit(csv_file, tmp_path, capsys):
    path, fit = csv_file
    argv = ["design", "--step-data", str(path), *COLUMNS, "--settling-time", "25"]
    assert main([*argv, "--n", "2", "--out", str(tmp_path)]) == 0
    page = (tmp_path / "report.html").read_text()
    fit_at, plant_at = page.index("Identified model"), page.index("<b>Plant</b>")
    assert fit_at < plant_at and '<figure id="fit">' in page[fit_at:plant_at]
    assert f"fit {fit.fit_percent:.2f} %" in page
    for name, value in fit.params.items():
        assert f"<td>{value:.6g}</td><td>± {fit.stderr[name]:.3g}</td>" in page
    cat = json.loads((tmp_path / "catalogue.json").read_text())
    assert cat["plant"]["delay"] == pytest.approx(fit.params["L"])
    assert (tmp_path / "fit.png").is_file()


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--output", "flow"], ["--output", "no column 'flow'", "time, valve, level, note"]),
        (["--output", "note"], ["--output", "'note'", "line 2", "not a number: 'x'"]),
        (["--time", "t"], ["--time", "no column 't'"]),
    ],
)
def test_cli_bad_columns_exit_2_with_one_line(csv_file, tmp_path, extra, words, capsys):
    path, _ = csv_file
    out = tmp_path / "fit-out"
    argv = ["identify", str(path), *COLUMNS, *extra, "--out", str(out)]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for word in words:
        assert word in err[0], err
    assert not out.exists()  # a failed fit leaves no empty folder behind


def test_cli_unreadable_file_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["identify", str(tmp_path / "missing.csv"), "--out", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read" in err[0], err


@pytest.mark.parametrize("scale", [1e-9, 1e-6, 1e6])
@pytest.mark.parametrize("model", ["fopdt", "sopdt"])
def test_the_time_unit_does_not_matter(model, scale):
    # Found by a hostile test: in units where the lags are 1e-6, scipy's
    # finite-difference steps (relative to max(1, |x|)) were coarser than
    # the parameters, and SOPDT came back 40 % off with no error.
    plant, _, true, args = CASES[model]
    args = {**args, "n": 400} if model == "sopdt" else args
    t, u, _, clean, dt = bump(plant, **args, noise=0.0)
    ref = hinfpi.identify(t, u, clean, model)
    fit = hinfpi.identify(scale * t, u, clean, model)
    for name, value in ref.params.items():
        got = fit.params[name] / (1.0 if name == "k" else scale)
        assert got == pytest.approx(true[name], rel=1e-6), name
        assert got == pytest.approx(value, rel=1e-6), name
    assert fit.fit_percent == pytest.approx(ref.fit_percent, abs=1e-6)


def test_tiny_signals_are_fitted_like_any_other():
    plant, model, true, args = CASES["fopdt"]
    t, u, _, clean, _ = bump(plant, **args, noise=0.0)
    fit = hinfpi.identify(t, u, 1e-175 * clean, model)  # squares underflow at 1e-170
    assert fit.params["k"] / 1e-175 == pytest.approx(true["k"], rel=1e-6)
    assert fit.params["T"] == pytest.approx(true["T"], rel=1e-6)
    assert math.isfinite(fit.fit_percent) and fit.fit_percent > 99.9


def test_a_model_that_explains_little_is_refused():
    # A settling response fitted as an integrator: L ran to its (legitimate)
    # lower bound 0 and the 31 % fit was returned without complaint.
    plant, _, _, args = CASES["fopdt"]
    t, u, y, _, _ = bump(plant, **args)
    with pytest.raises(IdentificationError, match="fopdt"):
        hinfpi.identify(t, u, y, "ipdt")


def test_an_unknown_input_at_the_move_is_refused():
    plant, model, _, args = CASES["fopdt"]
    t, u, y, _, _ = bump(plant, **args)
    k = int(np.flatnonzero(np.diff(u))[0]) + 1  # the first sample at the new level
    u[k] = np.nan
    with pytest.raises(ArgumentError, match="u: not finite"):
        hinfpi.identify(t, u, y, model)
    u[k] = u[k + 1]
    u[k + 5] = np.nan  # away from a move: skipped and counted
    assert hinfpi.identify(t, u, y, model).skipped == 1


def test_cli_semicolon_csv_is_named(tmp_path, capsys):
    path = tmp_path / "semi.csv"
    path.write_text("t;u;y\n0;1;2\n1;2;3\n")
    with pytest.raises(SystemExit) as e:
        main(["identify", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "';' between fields" in err[0]
