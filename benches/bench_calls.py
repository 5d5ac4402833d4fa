"""The cost of one call at one controller, where the per-call set-up shows: contains,
sensitivity_peak on a given grid (the pair optimize makes at every Nelder-Mead step) and
abscissa, then optimize itself.

    python benches/bench_calls.py [--repeat 2000]

Only the public API is timed, so the script runs unchanged against older builds.
"""

from __future__ import annotations

import argparse
import time
import timeit

import numpy as np

import hinfpi

PLANTS = {
    "CSTR (exact delay)": (hinfpi.examples.cstr(), np.log(50) / 90),
    "lag 1/((s+1)(s+0.5)(s+2))": (hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0])), 0.1),
}


def per_call(f, repeat):
    """Best of three runs of `repeat` calls, in microseconds a call."""
    return min(timeit.repeat(f, number=repeat, repeat=3)) / repeat * 1e6


def row(plant, sigma, repeat):
    """Per-call microseconds of Plant(), contains, J on a given grid and abscissa, and
    the best of five optimize runs in milliseconds."""
    kp, ki = 2.0, 0.1
    w = hinfpi.frequency_grid(plant, kp, ki)
    calls = [
        lambda: hinfpi.Plant(plant.num, plant.den, plant.delay),
        lambda: hinfpi.contains(plant, kp, ki, sigma=sigma),
        lambda: hinfpi.sensitivity_peak(plant, kp, ki, w=w),
        lambda: hinfpi.abscissa(plant, kp, ki),
    ]
    us = [per_call(f, repeat) for f in calls]
    hinfpi.region(plant, sigma)  # its cache is warm for optimize, as in a session
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        hinfpi.optimize(plant, sigma=sigma)
        best = min(best, time.perf_counter() - t)
    return us, best * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2000)
    args = ap.parse_args()
    heads = ["Plant()", "contains", "J (w)", "abscissa", "optimize"]
    print(f"{'plant':28}" + "".join(f"{h:>11}" for h in heads))
    for name, (plant, sigma) in PLANTS.items():
        us, ms = row(plant, sigma, args.repeat)
        print(f"{name:28}" + "".join(f"{u:>9.1f}us" for u in us) + f"{ms:>9.1f}ms")


if __name__ == "__main__":
    main()
