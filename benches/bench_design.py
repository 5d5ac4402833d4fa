"""Wall time of the whole design command, end to end as a user runs it:

    hinfpi design --example cstr --settling-time 90 --out DIR

in a fresh interpreter each run (imports included), then the in-process
breakdown of one run: import, the drawing workers, catalogue and report. The command's CPU time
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

#: One run in process, timing its parts (the CLI's own steps: the drawing
#: workers it forks, the catalogue, then the report, whose figures the
#: workers draw).
BREAKDOWN = """
import time, sys
t0 = time.perf_counter()
import hinfpi
from hinfpi.cli import _drawing_workers
from hinfpi.report import write_report
t1 = time.perf_counter()
with _drawing_workers() as pool:
    t2 = time.perf_counter()
    cat = hinfpi.catalogue(hinfpi.examples.cstr(), settling_time=90)
    t3 = time.perf_counter()
    write_report(cat, sys.argv[1], executor=pool)
    t4 = time.perf_counter()
ms = [(b - a) * 1e3 for a, b in ((t0, t1), (t1, t2), (t2, t3), (t3, t4))]
print(" ".join(f"{m:.0f}" for m in ms))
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
    imp, worker, cat, rep = r.stdout.split()
    print(
        f"in process: import {imp} ms, drawing workers {worker} ms, catalogue {cat} ms, "
        f"write_report {rep} ms"
    )


if __name__ == "__main__":
    main()
