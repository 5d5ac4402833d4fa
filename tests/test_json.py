"""Every to_json is valid JSON (RFC 8259): non-finite floats are null."""

import dataclasses
import json
import math

import numpy as np
import pytest

import hinfpi
from hinfpi._json import dumps, jsonable

from conftest import RATIONAL

# (s+3)/((s+1)(s+2)): its least J is 1, the limit at infinite frequency (w_peak = inf).
FLAT = hinfpi.Plant([1.0, 3.0], np.poly([-1.0, -2.0]))


def strict(text):
    """json.loads that refuses Infinity, -Infinity and NaN."""

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_helper_maps_non_finite_to_null():
    value = {
        "a": math.inf,
        "b": [np.float64(-np.inf), np.nan, 1.5],
        "c": np.array([[1.0, np.inf], [np.nan, 2.0]]),
        "d": (np.int64(3), np.bool_(True), None, "x"),
    }
    assert jsonable(value) == {
        "a": None,
        "b": [None, None, 1.5],
        "c": [[1.0, None], [None, 2.0]],
        "d": [3, True, None, "x"],
    }
    assert strict(dumps(value, indent=2)) == jsonable(value)
    with pytest.raises(ValueError, match="Infinity"):
        strict(json.dumps(value["a"]))  # the parser used here does refuse


def test_region_with_an_infinite_root_boundary():
    reg = hinfpi.region(RATIONAL["biproper"])
    assert any(not np.all(np.isfinite(c.s)) for c in reg.curves)
    data = strict(reg.to_json())
    infinite = [c for c in data["curves"] if c["kind"] == "infinite"]
    assert infinite and all(v is None for v in infinite[0]["s_real"])
    assert data["bounds"] == pytest.approx(list(reg.bounds))
    np.testing.assert_array_equal(np.array(data["polygons"][0]), reg.polygons[0])


def test_optimum_with_a_peak_at_infinite_frequency():
    opt = hinfpi.optimize(FLAT, sigma=0.5)
    assert math.isinf(opt.w_peak)
    data = strict(opt.to_json())
    assert data["w_peak"] is None
    assert data["kp"] == opt.kp and data["J"] == opt.J
    assert data["certificate"]["runs"][0]["start"] == list(opt.certificate["runs"][0]["start"])


def test_max_decay():
    best = hinfpi.max_decay(RATIONAL["lag3"])
    assert strict(best.to_json()) == best.to_dict()
    unbounded = hinfpi.MaxDecay(sigma=math.inf, kp=1.0, ki=math.nan, attained=False)
    assert strict(unbounded.to_json()) == {"sigma": None, "kp": 1.0, "ki": None, "attained": False}


def test_plant():
    p = hinfpi.examples.cstr()
    data = strict(p.to_json())
    assert hinfpi.Plant(data["num"], data["den"], data["delay"]) == p


def test_sweep_with_unstable_points():
    sw = hinfpi.sweep(FLAT, np.linspace(-5.0, 5.0, 7), np.linspace(-2.0, 2.0, 5))
    assert not np.all(np.isfinite(sw.J))
    data = strict(sw.to_json())
    # null reads back as NaN in a float array: exactly where J is not finite.
    np.testing.assert_array_equal(
        np.array(data["J"], dtype=float), np.where(np.isfinite(sw.J), sw.J, np.nan)
    )
    assert data["best"]["J"] == sw.best.J


def test_catalogue_and_its_optimum():
    cat = hinfpi.catalogue(FLAT, sigma=0.5, n=2)
    data = strict(cat.to_json())
    assert data["candidates"] == cat.to_records()
    assert data["candidates"][-1]["name"] == "opt" and data["w1"] is None
    assert data["sigma"] == cat.sigma


def test_step_response_and_margins():
    # An unstable loop: the response's metrics are not finite.
    p = hinfpi.Plant.fopdt(1.0, 10.0, 2.0)
    r = hinfpi.step_response(p, 20.0, 20.0, t=np.linspace(0.0, 30.0, 61))
    assert not math.isfinite(r.settling_time)
    data = strict(r.to_json())
    assert data["settling_time"] is None
    np.testing.assert_array_equal(np.array(data["y"], dtype=float), r.y)
    m = hinfpi.margins(hinfpi.Plant([1.0, 3.0], np.poly([-1.0, -2.0])), 0.5, 0.2)
    data = strict(m.to_json())
    raw = dataclasses.asdict(m)
    assert data == {k: (v if math.isfinite(v) else None) for k, v in raw.items()}
    assert None in data.values()  # no phase crossover: GM is infinite
