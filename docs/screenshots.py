"""Regenerate the README's pictures: the CSTR report as Chromium renders it,
one frame of the explorer (Agg, with a controller clicked), and the figures
of the CSTR family's report (gain ±15 %, dead time 4–6 s).

    python docs/screenshots.py            # all of them
    python docs/screenshots.py family     # docs/family-*.png only

Needs Chromium on PATH (Debian's ``chromium``) for the report.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import hinfpi  # noqa: E402
from hinfpi.cli import main  # noqa: E402

HERE = Path(__file__).resolve().parent


def report(out: Path) -> None:
    browser = shutil.which("chromium") or shutil.which("google-chrome")
    if browser is None:
        sys.exit("screenshots: no Chromium on PATH")
    with tempfile.TemporaryDirectory() as tmp:
        main(["design", "--example", "cstr", "--settling-time", "90", "--out", tmp])
        page = Path(tmp) / "report.html"
        subprocess.run(
            [
                browser,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
                "--window-size=1280,2400",
                f"--screenshot={out}",
                page.as_uri(),
            ],
            check=True,
            capture_output=True,
        )


def explorer(out: Path) -> None:
    ex = hinfpi.explore(hinfpi.examples.cstr(), settling_time=90, show=False)
    ex.select(0.2546, 0.02103)  # the measured optimum for Ts = 90
    ex.fig.savefig(out, dpi=90)


#: The family report's figures the README shows.
FAMILY_FIGURES = ("region", "reference", "criterion")


def family(out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        main(
            [
                "design",
                "--example",
                "cstr",
                "--vary",
                "k=0.85:1.15",
                "--vary",
                "delay=4:6",
                "--n-vary",
                "3",
                "--settling-time",
                "90",
                "--out",
                tmp,
            ]
        )
        for name in FAMILY_FIGURES:
            shutil.copyfile(Path(tmp) / f"{name}.png", out / f"family-{name}.png")


if __name__ == "__main__":
    jobs = {
        "report": lambda: report(HERE / "report.png"),
        "explorer": lambda: explorer(HERE / "explorer.png"),
        "family": lambda: family(HERE),
    }
    for name in sys.argv[1:] or jobs:
        jobs[name]()
        print("wrote", name)
