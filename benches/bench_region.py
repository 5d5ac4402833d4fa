"""contains and abscissa on a 1000 x 1000 (kp, ki) grid against the numpy a user would
write: batched companion-matrix eigenvalues, chunked. Both run here, now, on the same
grid; numpy is timed on a random subset of it (it is slow) and compared by throughput.

    python benches/bench_region.py [--n 1000] [--numpy-points 100000] [--delay-n 1000]

Large arrays of an exact-delay loop are judged by the cells of the D-decomposition (root
counts only near boundary crossings); the abscissa still costs a root search per point.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import hinfpi


def numpy_abscissa(plant: hinfpi.Plant, kp: np.ndarray, ki: np.ndarray, chunk: int = 20000):
    """max Re of the closed-loop roots by np.linalg.eigvals on companion matrices."""
    a = np.polymul(plant.den, [1.0, 0.0])
    b = np.concatenate([np.zeros(len(a) - len(plant.num) - 1), plant.num, [0.0]])
    c = np.concatenate([np.zeros(len(a) - len(plant.num)), plant.num])
    d = len(a) - 1
    out = np.empty(len(kp))
    for s in range(0, len(kp), chunk):
        p = a + kp[s : s + chunk, None] * b + ki[s : s + chunk, None] * c
        m = np.zeros((len(p), d, d))
        m[:, 0, :] = -p[:, 1:] / p[:, :1]
        m[:, np.arange(1, d), np.arange(d - 1)] = 1.0
        out[s : s + chunk] = np.linalg.eigvals(m).real.max(axis=1)
    return out


def side_by_side(ours, theirs, repeat=5):
    """Best times of two methods run by turns after a warm-up of each, so
    that a slow spell of a shared machine falls on both: (t_ours, r_ours,
    t_theirs, r_theirs)."""
    r_ours, r_theirs = ours(), theirs()
    t_ours, t_theirs = [], []
    for _ in range(repeat):
        for f, times in ((ours, t_ours), (theirs, t_theirs)):
            t = time.perf_counter()
            f()
            times.append(time.perf_counter() - t)
    return min(t_ours), r_ours, min(t_theirs), r_theirs


def best_of(f, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        r = f()
        times.append(time.perf_counter() - t)
    return min(times), r


def run(name, plant, sigma, n, n_numpy, rng):
    reg = hinfpi.region(plant, sigma)
    kp0, kp1, ki0, ki1 = reg.window
    gp, gi = np.meshgrid(np.linspace(kp0, kp1, n), np.linspace(ki0, ki1, n))
    t_c, inside = best_of(lambda: hinfpi.contains(plant, gp, gi, sigma=sigma))
    t_a, absc = best_of(lambda: hinfpi.abscissa(plant, gp, gi), repeat=1 if plant.has_delay else 3)
    pick = rng.choice(gp.size, n_numpy, replace=False)
    ref_plant = plant if not plant.has_delay else plant.approximate(hinfpi.Pade(8))
    t_np, ref = best_of(lambda: numpy_abscissa(ref_plant, gp.flat[pick], gi.flat[pick]), repeat=1)
    rate_np = n_numpy / t_np
    err = np.abs(absc.flat[pick] - ref)
    clear = np.abs(ref + sigma) > 1e-6
    agree = np.mean(inside.flat[pick][clear] == (ref[clear] < -sigma))
    kind = "(exact delay)" if plant.has_delay else ""
    print(f"\n{name}: closed-loop degree {len(plant.den)} {kind}")
    print(f"  grid {n} x {n} = {gp.size:,} points, {reg.window=}")
    print(
        f"  numpy eigvals ({n_numpy:,} points{', Pade(8) model' if plant.has_delay else ''}): "
        f"{rate_np:,.0f} points/s"
    )
    for what, t, extra in (
        ("contains", t_c, f"agreement with numpy {agree:.5f}"),
        ("abscissa", t_a, f"max |diff| vs numpy {err.max():.2e}"),
    ):
        rate = gp.size / t
        print(f"  {what} : {t:.3f} s  {rate:,.0f} points/s  ratio {rate / rate_np:,.1f}x  {extra}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--numpy-points", type=int, default=100_000)
    ap.add_argument("--delay-n", type=int, default=1000, help="grid side for exact-delay plants")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cstr = hinfpi.examples.cstr()
    print(f"hinfpi {hinfpi.__version__}, rayon threshold {hinfpi._native.PARALLEL_THRESHOLD}")
    run(
        "CSTR, seed's Pade cascade (n=2)",
        cstr.approximate(hinfpi.PadeCascade(2)),
        0.03,
        args.n,
        args.numpy_points,
        rng,
    )
    run(
        "third-order lag",
        hinfpi.Plant([1.0], np.poly([-1.0, -0.5, -2.0])),
        0.1,
        args.n,
        args.numpy_points,
        rng,
    )
    run("CSTR, exact delay", cstr, 0.03, args.delay_n, min(args.numpy_points, args.delay_n**2), rng)


if __name__ == "__main__":
    main()
