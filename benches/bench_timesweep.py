"""time_sweep against what a user would write, measured side by side in one run.

    python benches/bench_timesweep.py [--n 100] [--control 12] [--big 0]

On the CSTR with the exact delay, over a 400 s horizon, reference and load steps:

* hinfpi.time_sweep on an n x n grid of the stability region (t = 400);
* a loop of python-control's step_response on a Pade(10) model of the delay,
  reference and load, per controller (timed on --control controllers);
* a numpy RK4 vectorised over all controllers at once (both steps stacked),
  a delay buffer with linear interpolation, step delay/16, taking the same
  seven measures as time_sweep as it goes: the strong baseline. It also
  runs taking only the settling time and the load peak (the comparison of
  earlier sessions).

Ratios are controllers per second against controllers per second; time_sweep
and the seven-measure RK4 are timed by turns, the best of three after a
warm-up of each (the machine is shared: a slow spell falls on both). Each
method's measures are compared with a fine solve (time_sweep, 20000 steps)
on a few controllers, so speed is not bought with accuracy (those settling
within one of our steps of the horizon's end are left out: the runs end up to
a step apart). Beside the fixed comparison, the numpy RK4 runs again with
its step refined --refine times (delay/(16·refine), settling and load peak
only): its rate and error there, and the ratio at that setting, where
time_sweep is still the more accurate. --big N also runs an N x N sweep in a
subprocess and reports its peak memory.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import control
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_region import side_by_side

import hinfpi
from hinfpi.timesweep import MEASURES, measure_pairs

HORIZON = 400.0
BAND = 0.02
#: The measures compared (time_sweep also gives each run's horizon and step).
SEVEN = MEASURES[:7]


def grid(plant, n):
    x0, x1, y0, y1 = hinfpi.region(plant, 0.0).bounds
    kp, ki = np.linspace(x0, x1, n + 2)[1:-1], np.linspace(y0, y1, n + 2)[1:-1]
    return kp, ki


def control_loop(plant, kp, ki):
    """Per controller: python-control on the Pade(10) model, both steps."""
    model = plant.approximate(hinfpi.Pade(10))
    g = control.tf(model.num, model.den)
    t = np.linspace(0.0, HORIZON, 4001)
    out = []
    for p, i in zip(kp, ki, strict=True):
        c = control.tf([p, i], [1.0, 0.0])
        yr = np.squeeze(control.step_response(control.feedback(c * g, 1), t).outputs)
        yd = np.squeeze(control.step_response(control.feedback(g, c), t).outputs)
        out.append((last_exit(np.abs(yr - 1.0)[:, None], BAND, t[1])[0], np.abs(yd).max()))
    return np.array(out)


def rk4_run(plant, kp, ki, per_delay, visit):
    """All controllers at once: reference and load stacked (the first and the
    second half of the columns), RK4 with the delayed input linearly
    interpolated from a ring buffer; visit(k, y) at every sample."""
    a, b, c, _ = control.ssdata(control.tf2ss(plant.num, plant.den))
    b, c = b.ravel(), c.ravel()
    p = np.concatenate([kp, kp])
    i = np.concatenate([ki, ki])
    r = np.concatenate([np.ones_like(kp), np.zeros_like(kp)])
    d = 1.0 - r
    m = len(p)
    h = plant.delay / per_delay
    n = int(round(HORIZON / h))
    x = np.zeros((len(b), m))
    z = np.zeros(m)
    ring = np.zeros((per_delay + 1, m))
    for k in range(n + 1):
        y = c @ x
        ring[k % (per_delay + 1)] = p * (r - y) + i * z + d
        visit(k, y)
        if k == n:
            break
        if k >= per_delay:
            w0 = ring[(k - per_delay) % (per_delay + 1)]
            w1 = ring[(k - per_delay + 1) % (per_delay + 1)]
        else:
            w0 = w1 = np.zeros(m)
        wm = 0.5 * (w0 + w1)
        k1 = a @ x + np.outer(b, w0)
        k2 = a @ (x + h / 2 * k1) + np.outer(b, wm)
        k3 = a @ (x + h / 2 * k2) + np.outer(b, wm)
        k4 = a @ (x + h * k3) + np.outer(b, w1)
        l1 = r - c @ x
        l2 = r - c @ (x + h / 2 * k1)
        l3 = r - c @ (x + h / 2 * k2)
        l4 = r - c @ (x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        z = z + h / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
    return h, n


def last_exit(dev, lim, h):
    """Per column of dev (samples down the rows): the last exit from
    dev <= lim, linearly interpolated; inf if out at the end, 0 if never out."""
    n = len(dev) - 1
    out = dev > lim
    last = np.where(out.any(axis=0), n - np.argmax(out[::-1], axis=0), -1)
    k, cols = np.clip(last, 0, n - 1), np.arange(dev.shape[1])
    a0, a1 = dev[k, cols], dev[k + 1, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(last < 0, 0.0, k * h + (a0 - lim) * h / (a0 - a1))
    return np.where(last == n, np.inf, t)


def numpy_rk4(plant, kp, ki, per_delay=16):
    """The seven measures of SEVEN from `rk4_run`, as a user would take them
    with numpy: tracked as the run goes (crossings linearly interpolated,
    trapezoidal IAE), but for the load's recovery, whose band follows its
    peak: its deviations are kept and read at the end. (Keeping every sample
    and measuring afterwards was slower: 3 500 controllers/s against 6 100.)"""
    half = len(kp)
    h = plant.delay / per_delay
    # Final values: 1 for the reference; the load's is 0 with integral action.
    g0 = plant.num[-1] / plant.den[-1]
    fin = np.concatenate([np.ones(half), np.where(ki != 0, 0.0, g0 / (1.0 + kp * g0))])
    s = {
        "last": np.zeros(half),
        "dev": np.zeros(half),
        "top": np.full(half, -np.inf),
        "rise": np.full((2, half), np.nan),
        "iae": np.zeros(2 * half),
        "e": np.abs(fin),
        "y": np.zeros(half),
        "rising": True,
    }
    load = []

    def visit(k, y):
        yr, e = y[:half], np.abs(y - fin)
        dev, prev = e[:half], s["dev"]
        out = dev > BAND
        with np.errstate(divide="ignore", invalid="ignore"):
            at = (k - 1) * h + (prev - BAND) * h / (prev - dev)
            s["last"] = np.where(out, np.inf, np.where(~out & (prev > BAND), at, s["last"]))
            # (Until every response has risen: most of the run skips this.)
            for j, level in enumerate((0.1, 0.9) if s["rising"] else ()):
                new = np.isnan(s["rise"][j]) & (yr >= level)
                at = (k - 1) * h + (level - s["y"]) * h / (yr - s["y"])
                s["rise"][j] = np.where(new, at, s["rise"][j])
            s["rising"] = bool(np.isnan(s["rise"][1]).any())
        s["top"] = np.maximum(s["top"], yr)
        if k:
            s["iae"] += 0.5 * h * (e + s["e"])
        s["dev"], s["e"], s["y"] = dev, e, yr
        load.append(e[half:])

    rk4_run(plant, kp, ki, per_delay, visit)
    load_dev = np.array(load)
    load_peak = load_dev.max(axis=0)
    return np.column_stack(
        [
            s["last"],
            np.maximum(s["top"] - 1.0, 0.0) * 100.0,
            s["rise"][1] - s["rise"][0],
            s["iae"][:half],
            s["iae"][half:],
            load_peak,
            last_exit(load_dev, BAND * load_peak, h),
        ]
    )


def numpy_rk4_online(plant, kp, ki, per_delay=16):
    """Settling time and load peak only, tracked as `rk4_run` goes (no
    samples kept, so a fine step fits in memory)."""
    half = len(kp)
    state = {"last": np.zeros(half), "prev": np.zeros(half), "peak": np.zeros(half)}
    h = plant.delay / per_delay

    def visit(k, y):
        dev = np.abs(y[:half] - 1.0)
        out, prev = dev > BAND, state["prev"]
        with np.errstate(divide="ignore", invalid="ignore"):
            at = (k - 1) * h + (prev - BAND) * h / (prev - dev)
        state["last"] = np.where(out, np.inf, np.where(~out & (prev > BAND), at, state["last"]))
        state["prev"] = dev
        state["peak"] = np.maximum(state["peak"], np.abs(y[half:]))

    rk4_run(plant, kp, ki, per_delay, visit)
    return np.column_stack([state["last"], state["peak"]])


def big(n):
    """Peak memory of an n x n time_sweep, in a fresh process."""
    script = (
        "import resource, time, numpy as np, hinfpi\n"
        "p = hinfpi.examples.cstr(); x0, x1, y0, y1 = hinfpi.region(p, 0.0).bounds\n"
        f"kp, ki = np.linspace(x0, x1, {n}), np.linspace(y0, y1, {n})\n"
        "t = time.perf_counter()\n"
        "ts = hinfpi.time_sweep(p, kp, ki, max_horizon=2000.0)\n"
        "dt = time.perf_counter() - t\n"
        "rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
        "print(dt, rss, int(ts.stable.sum()))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    dt, rss, stable = out.stdout.split()
    return float(dt), float(rss), int(stable)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100, help="grid side of the time_sweep")
    ap.add_argument("--control", type=int, default=12, help="controllers for python-control")
    ap.add_argument("--big", type=int, default=0, help="also an N x N sweep: time and memory")
    ap.add_argument("--refine", type=int, default=16, help="numpy RK4 again, step this much finer")
    args = ap.parse_args()
    plant = hinfpi.examples.cstr()
    kp, ki = grid(plant, args.n)
    gp, gi = np.meshgrid(kp, ki)
    stable = hinfpi.contains(plant, gp, gi)
    sp, si = gp[stable], gi[stable]

    # By turns, best of three after a warm-up of each: a slow spell of the
    # shared machine falls on both.
    t_ours, ts, t_numpy, rk = side_by_side(
        lambda: hinfpi.time_sweep(plant, kp, ki, t=HORIZON),
        lambda: numpy_rk4(plant, sp, si),
        repeat=3,
    )
    ours_rate = ts.stable.sum() / t_ours
    numpy_rate = len(sp) / t_numpy

    rng = np.random.default_rng(0)
    pick = rng.choice(len(sp), size=min(args.control, len(sp)), replace=False)
    t = time.perf_counter()
    ctrl = control_loop(plant, sp[pick], si[pick])
    control_rate = len(pick) / (time.perf_counter() - t)

    t = time.perf_counter()
    rk_few = numpy_rk4_online(plant, sp, si)
    numpy_few_rate = len(sp) / (time.perf_counter() - t)

    t = time.perf_counter()
    rk_fine = numpy_rk4_online(plant, sp, si, per_delay=16 * args.refine)
    numpy_fine_rate = len(sp) / (time.perf_counter() - t)

    # Accuracy against a fine solve on the controllers python-control ran.
    # Each run ends at the first sample at or past t = 400, ours up to a step
    # later, numpy's up to half a step either side: the IAE runs to there.
    # So each method is compared with a fine solve ending where its own run
    # ends (the fine step divides both).
    ours = measure_pairs(plant, sp[pick], si[pick], t=HORIZON)
    h_np = plant.delay / 16
    ends = {
        "time_sweep": np.ceil(HORIZON / ours["step"] - 1e-9) * ours["step"],
        "numpy_rk4": np.full(len(pick), round(HORIZON / h_np) * h_np),
    }

    def fine_to(end):
        runs = [
            measure_pairs(plant, sp[[j]], si[[j]], t=float(e), steps=20000)
            for j, e in zip(pick, end, strict=True)
        ]
        got = {name: np.concatenate([r[name] for r in runs]) for name in MEASURES}
        got["end"] = np.ceil(got["horizon"] / got["step"] - 1e-9) * got["step"]
        return got

    fine = {method: fine_to(end) for method, end in ends.items()}
    # A response still leaving the band near the end has two right answers
    # (the runs end up to a step apart): such controllers are left out, for
    # every method alike, and counted.
    settles = fine["time_sweep"]["settling_time"]
    finite = np.isfinite(settles) & (settles < HORIZON - ours["step"])

    def err(x, name="settling_time", method="time_sweep"):
        """Largest error against the fine solve: relative, in %-points for
        overshoot; inf where one of them is finite and the other not."""
        want, got = fine[method][name][finite], x[finite]
        both = np.isfinite(want) & np.isfinite(got)
        if np.any(np.isfinite(want) != np.isfinite(got)):
            return float("inf")
        scale = 100.0 if name == "overshoot" else np.abs(want[both])
        return float(np.max(np.abs(got[both] - want[both]) / scale, initial=0.0))

    ends_off = max(float(np.max(np.abs(fine[m]["end"] - e))) for m, e in ends.items())
    result = {
        "plant": "cstr, exact delay",
        "horizon": HORIZON,
        "controllers": int(ts.stable.sum()),
        "cores": os.cpu_count(),
        "time_sweep_controllers_per_s": round(ours_rate),
        "control_pade10_controllers_per_s": round(control_rate, 1),
        "numpy_rk4_controllers_per_s": round(numpy_rate),
        "ratio_vs_control": round(ours_rate / control_rate),
        "ratio_vs_numpy_rk4": round(ours_rate / numpy_rate, 1),
        "compared": f"{int(finite.sum())} of {len(pick)}",
        "rel_error": {
            name: {
                "time_sweep": err(ours[name], name),
                "numpy_rk4": err(rk[pick, j], name, "numpy_rk4"),
            }
            for j, name in enumerate(SEVEN)
        },
        "fine_solves_end_within_s": ends_off,
        "settling_rel_error_control_pade10": err(ctrl[:, 0]),
        "numpy_rk4_settling_and_load_peak_only": {
            "controllers_per_s": round(numpy_few_rate),
            "settling_rel_error": err(rk_few[pick, 0], method="numpy_rk4"),
            "ratio_time_sweep": round(ours_rate / numpy_few_rate, 1),
        },
        f"numpy_rk4_step_delay_over_{16 * args.refine}_settling_and_load_peak_only": {
            "controllers_per_s": round(numpy_fine_rate, 1),
            "settling_rel_error": err(rk_fine[pick, 0]),
            "ratio_time_sweep": round(ours_rate / numpy_fine_rate, 1),
        },
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if args.big:
        dt, rss, n_stable = big(args.big)
        result[f"big_{args.big}x{args.big}"] = {
            "seconds": round(dt, 1),
            "stable": n_stable,
            "controllers_per_s": round(n_stable / dt),
            "peak_rss_mb": round(rss),
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
