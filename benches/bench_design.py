"""Wall time of the whole design command, end to end as a user runs it:

    hinfpi design --example cstr --settling-time 90 --out DIR

in a fresh interpreter each run (imports included), then the in-process
breakdown of one run: import, catalogue and report. The command's CPU time
(user + system) is given beside the wall time: on a machine shared with
other work it moves less than the wall time does.

    python benches/bench_design.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ARGS = ["design", "--example", "cstr", "--settling-time", "90"]

#: One run in process, timing its parts (the CLI's own steps, by the public API:
#: a worker spawned first gets ready while the catalogue is computed, then
#: shares the figures).
BREAKDOWN = """
import time, sys, multiprocessing
from concurrent.futures import ProcessPoolExecutor
t0 = time.perf_counter()
import hinfpi
from hinfpi.report import prepare, write_report
t1 = time.perf_counter()
with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
    pool.submit(prepare)
    cat = hinfpi.catalogue(hinfpi.examples.cstr(), settling_time=90)
    t2 = time.perf_counter()
    write_report(cat, sys.argv[1], executor=pool)
    t3 = time.perf_counter()
print(f"{(t1 - t0) * 1e3:.0f} {(t2 - t1) * 1e3:.0f} {(t3 - t2) * 1e3:.0f}")
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    walls, cpus = [], []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "hinfpi", *ARGS, "--out", out],
                check=True,
                capture_output=True,
            )
            walls.append(time.perf_counter() - t)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    for what, xs in (("wall", walls), ("CPU", cpus)):
        print(f"design, {what}: median {statistics.median(xs):.2f} s, max {max(xs):.2f} s")
    with tempfile.TemporaryDirectory() as out:
        r = subprocess.run(
            [sys.executable, "-c", BREAKDOWN, out], check=True, capture_output=True, text=True
        )
    imp, cat, rep = r.stdout.split()
    print(f"in process: import {imp} ms, catalogue {cat} ms, write_report {rep} ms")


if __name__ == "__main__":
    main()
