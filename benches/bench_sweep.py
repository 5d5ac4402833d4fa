"""The sweep against a chunked numpy broadcasting baseline on the same grid and the same
frequencies, in the same run, and its memory on a 4000 x 4000 grid.

    python benches/bench_sweep.py [--n 1000] [--nw 1000] [--numpy-rows 40] [--big 4000]

(run from the repository root or benches/: it reuses bench_region's numpy baseline)

numpy is timed on a band of rows of the grid (it is slow) and compared by throughput in
(controller, frequency) pairs per second; both are the best of 5 runs taken by turns
after a warm-up of each (the machine is shared and noisy: a slow spell falls on both).
The abscissa map is computed on demand and timed on its own. numpy's J is the grid
maximum of |S| with no stability test and no refinement, which flatters it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_region import numpy_abscissa, side_by_side

import hinfpi

FLOPS_PER_PAIR = 5  # grid rows: (a kp + b) kp + c is 2 FMA (4 flops), plus the min


def numpy_j(plant, kp, ki, w, rows_per_chunk=4):
    """J on the grid by broadcasting, chunked so that temporaries stay ~100 MB."""
    g = plant.freqresp(w)
    out = np.empty((len(ki), len(kp)))
    for r in range(0, len(ki), rows_per_chunk):
        c = kp[None, :, None] + ki[r : r + rows_per_chunk, None, None] / (1j * w)
        out[r : r + rows_per_chunk] = 1.0 / np.abs(1.0 + c * g).min(axis=2)
    return out


def peak_flops():
    """Both cores' double-precision peak: GHz x SIMD lanes x 2 FMA units x 2."""
    info = open("/proc/cpuinfo").read()
    mhz = max(float(x) for x in re.findall(r"cpu MHz\s*:\s*([\d.]+)", info))
    lanes = 8 if " avx512f" in info else 4 if " avx2" in info else 2
    return os.cpu_count() * mhz * 1e6 * lanes * 2 * 2, mhz, lanes


def bench(name, plant, sigma, n, nw, numpy_rows):
    reg = hinfpi.region(plant, sigma)
    kp0, kp1, ki0, ki1 = reg.window
    kp, ki = np.linspace(kp0, kp1, n), np.linspace(ki0, ki1, n)
    w = np.geomspace(1e-3, 3.0, nw)
    rows = slice(n // 2 - numpy_rows // 2, n // 2 + numpy_rows // 2)
    t_sweep, s, t_np, ref = side_by_side(
        lambda: hinfpi.sweep(plant, kp, ki, sigma=sigma, w=w),
        lambda: numpy_j(plant, kp, ki[rows], w),
    )
    t = time.perf_counter()
    s.abscissa  # noqa: B018 -- computed on first use: timed on its own
    t_abs = time.perf_counter() - t
    # The same maps from numpy: the abscissa (and so stability) by eigenvalues too.
    model = plant if not plant.has_delay else plant.approximate(hinfpi.Pade(8))
    gp, gi = np.meshgrid(kp, ki[rows])
    t = time.perf_counter()
    numpy_abscissa(model, gp.ravel(), gi.ravel())
    t_eig = time.perf_counter() - t
    pairs, np_pairs = n * n * nw, numpy_rows * n * nw
    ours = s.J[rows]
    stable = np.isfinite(ours)
    rel = (ours[stable] - ref[stable]) / ours[stable]
    # Grid resolution of the baseline: how much |S| changes between neighbouring frequencies.
    spacing = np.log(w[1] / w[0])
    peak, mhz, lanes = peak_flops()
    rate = pairs / t_sweep
    print(f"\n{name}: grid {n} x {n}, {nw} frequencies ({pairs:.2e} pairs)")
    print(f"  hinfpi.sweep : {t_sweep:.3f} s  {rate:.3e} pairs/s (J refined, masks, best)")
    print(f"  numpy        : {t_np:.3f} s for {numpy_rows} rows  {np_pairs / t_np:.3e} pairs/s")
    print(f"  ratio        : {rate / (np_pairs / t_np):,.0f}x against numpy's J alone")
    both = pairs / (t_sweep + t_abs)
    print(
        f"  abscissa map : {t_abs:.3f} s on demand; sweep + abscissa "
        f"{both / (np_pairs / (t_np + t_eig)):,.0f}x numpy's J + abscissa "
        f"(eigvals{' of a Pade(8) model' if plant.has_delay else ''}: {t_eig:.2f} s)"
    )
    print(
        f"  J vs numpy's grid value: refined - grid in [{rel.min():.2e}, {rel.max():.2e}] "
        f"(relative; >= 0 as it must be; log-spacing of the grid {spacing:.2e})"
    )
    print(
        f"  {rate * FLOPS_PER_PAIR / 1e9:.1f} GFLOP/s over the whole sweep; peak {peak / 1e9:.0f} "
        f"GFLOP/s ({os.cpu_count()} cores x {mhz:.0f} MHz x {lanes} lanes x 2 FMA x 2)"
    )


def big(n, nw):
    """A separate process, so that its peak RSS is the sweep's own."""
    code = (
        "import time, resource, json, numpy as np, hinfpi\n"
        f"p = hinfpi.examples.cstr(); n = {n}\n"
        "kp, ki = np.linspace(-0.17, 2.02, n), np.linspace(0.002, 0.098, n)\n"
        f"w = np.geomspace(1e-3, 3.0, {nw})\n"
        "t = time.perf_counter(); s = hinfpi.sweep(p, kp, ki, sigma=0.03, w=w)\n"
        "dt = time.perf_counter() - t\n"
        "rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
        "print(json.dumps({'seconds': dt, 'peak_rss_mb': rss, 'best_J': s.best.J}))\n"
    )
    base = subprocess.run(
        [
            sys.executable,
            "-c",
            "import resource, numpy, hinfpi; "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    print(
        f"\nCSTR exact delay, {n} x {n} x {nw}: {out['seconds']:.2f} s, peak RSS "
        f"{out['peak_rss_mb']:.0f} MB (interpreter + imports alone: {float(base.stdout):.0f} MB), "
        f"best J {out['best_J']:.6f}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--nw", type=int, default=1000)
    ap.add_argument("--numpy-rows", type=int, default=40)
    ap.add_argument("--big", type=int, default=4000, help="side of the memory case; 0 skips it")
    args = ap.parse_args()
    cstr = hinfpi.examples.cstr()
    bench("CSTR, exact delay", cstr, 0.03, args.n, args.nw, args.numpy_rows)
    bench(
        "CSTR, Pade cascade (n=2)",
        cstr.approximate(hinfpi.PadeCascade(2)),
        0.03,
        args.n,
        args.nw,
        args.numpy_rows,
    )
    if args.big:
        big(args.big, args.nw)


if __name__ == "__main__":
    main()
