import csv
import html
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_timesweep import last_exit, rk4_delay

import hinfpi
from hinfpi.cli import main
from hinfpi.specification import STABILITY_MARGIN


def test_region_of_the_cstr(capsys):
    assert main(["region", "--example", "cstr", "--settling-time", "90"]) == 0
    out = capsys.readouterr().out
    assert f"sigma      {math.log(50) / 90:.6g}" in out
    bounds = hinfpi.region(hinfpi.examples.cstr(), math.log(50) / 90).bounds
    assert f"kp in [{bounds[0]:.6g}, {bounds[1]:.6g}]" in out


def test_explicit_plant(capsys):
    assert main(["region", "--num", "1", "--den", "1,2,1", "--sigma", "0.1"]) == 0
    assert "1 cell(s)" in capsys.readouterr().out


FILES = [
    f"{n}.{e}"
    for n in ("region", "reference", "disturbance", "criterion", "tradeoff", "bode")
    for e in ("png", "svg")
] + ["catalogue.json", "catalogue.csv", "report.html"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hinfpi",
            "design",
            "--example",
            "cstr",
            "--settling-time",
            "90",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    return out, r.stdout


def test_design_writes_every_file(report):
    out, stdout = report
    for name in FILES:
        path = out / name
        assert path.is_file() and path.stat().st_size > 200, name
    assert (out / "region.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "report" in stdout and "best" in stdout


def test_figures_shared_with_a_worker_are_the_ones_drawn_here(report, tmp_path):
    # The command draws the figures in forked workers; written here
    # alone, every PNG and the tables are the same bytes (SVGs carry
    # matplotlib's random ids and the date).
    from hinfpi.report import write_report

    out, _ = report
    write_report(hinfpi.catalogue(hinfpi.examples.cstr(), settling_time=90), tmp_path)
    for name in FILES:
        if not name.endswith((".svg", ".html")):
            assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name


def test_design_catalogue_reads_back(report):
    out, stdout = report
    data = json.loads((out / "catalogue.json").read_text())
    ref = hinfpi.catalogue(hinfpi.examples.cstr(), settling_time=90)
    assert data["best"] == ref.best.name
    assert data["optimum"] == "opt"
    assert [c["kp"] for c in data["candidates"]] == pytest.approx([c.kp for c in ref.everything])
    assert [c["J"] for c in data["candidates"]] == pytest.approx([c.J for c in ref.everything])
    assert f"J = {ref.best.J:.6g}" in stdout


def test_report_is_self_contained(report):
    out, _ = report
    page = (out / "report.html").read_text()
    refs = re.findall(r'(?:src|href)="([^"#]+)"', page)
    for ref in refs:
        assert not ref.startswith(("http:", "https:", "//")), ref
        assert (out / ref).is_file(), ref
    assert page.count("<svg") == 6  # every figure embedded
    assert "among all stabilising PI controllers whose simulated response settles" in page
    ids = re.findall(r'\bid="([^"]+)"', page)
    assert len(ids) == len(set(ids))  # the inline SVGs do not clash
    assert "Recommended" in page and "C1" in page


@pytest.mark.parametrize(
    "argv,word",
    [
        (["region", "--num", "1"], "--den"),
        (["design", "--num", "1", "--den", "1,x"], "--den"),
        (["design", "--example", "cstr", "--settling-time", "-3"], "settling_time"),
        (["design", "--num", "1", "--den", "1,1", "--delay", "-1"], "delay"),
        (["design", "--example", "cstr", "--zeta", "0.5"], "zeta"),
        (["design", "--example", "cstr", "--delay-model", "bessel:3"], "--delay-model"),
        (["design", "--example", "cstr", "--delay-model", "pade:0"], "order"),
        (["design", "--example", "cstr", "--n", "0"], "--n"),
        (["design", "--example", "cstr", "--settling-time", "8"], "no PI settles within 8"),
        (["design", "--example", "cstr", "--settling-time", "1"], "exceed the delay"),
        (["design", "--example", "cstr", "--placement", "middle"], "--placement"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, word, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err


def test_help_explains_with_an_example():
    for argv in (["--help"], ["design", "--help"]):
        r = subprocess.run(
            [sys.executable, "-m", "hinfpi", *argv], capture_output=True, text=True, check=True
        )
        assert "example" in r.stdout and "cstr" in r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "hinfpi", "design", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    for flag in (
        "--settling-time",
        "--sigma",
        "--zeta",
        "--n",
        "--w1",
        "--placement",
        "--delay-model",
        "--out",
    ):
        assert flag in r.stdout


def test_delay_model_flag(tmp_path, capsys):
    assert (
        main(
            [
                "design",
                "--example",
                "cstr",
                "--settling-time",
                "90",
                "--delay-model",
                "pade-cascade:2",
                "--zeta",
                "0.6",
                "--n",
                "3",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    data = json.loads(Path(tmp_path, "catalogue.json").read_text())
    assert data["plant"]["delay"] == 0.0 and len(data["candidates"]) == 3 + 1  # and the optimum


def _no_computation(monkeypatch):
    """Make every computation the commands could start fail the test."""
    import hinfpi.batch
    import hinfpi.cli

    def boom(*args, **kwargs):
        raise AssertionError("computed before the arguments were checked")

    for name in ("catalogue", "region", "max_decay"):
        monkeypatch.setattr(hinfpi.cli, name, boom)
    monkeypatch.setattr(hinfpi.batch, "design_many", boom)


def _one_line_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_out_that_is_a_file_is_refused_up_front(tmp_path, capsys, monkeypatch):
    _no_computation(monkeypatch)
    target = tmp_path / "report"
    target.write_text("keep me")
    line = _one_line_exit_2(
        ["design", "--example", "cstr", "--settling-time", "90", "--out", str(target)], capsys
    )
    assert "--out" in line and "not a folder" in line
    assert target.read_text() == "keep me"


@pytest.mark.parametrize("where", ["under_a_file", "proc"])
def test_out_that_cannot_be_created_is_refused_up_front(where, tmp_path, capsys, monkeypatch):
    if where == "proc" and not Path("/proc/self").is_dir():
        pytest.skip("needs /proc")
    _no_computation(monkeypatch)
    (tmp_path / "f").write_text("")
    out = str(tmp_path / "f" / "sub") if where == "under_a_file" else "/proc/hinfpi-x"
    for argv in (
        ["design", "--example", "cstr", "--settling-time", "90", "--out", out],
        ["explore", "--example", "cstr", "--out", out],
    ):
        line = _one_line_exit_2(argv, capsys)
        assert "--out" in line and "cannot create" in line
    assert not Path(out).exists()


@pytest.mark.parametrize(
    "argv,word",
    [
        (["region", "--example", "cstr", "--sigma", "1e300"], "sigma"),
        (["region", "--example", "cstr", "--sigma", "inf"], "sigma"),
        (["region", "--example", "cstr", "--settling-time", "1e-300"], "settling_time"),
        (["region", "--num", "1", "--den", "1,2,1", "--sigma", "1e300"], "sigma"),
        (["design", "--example", "cstr", "--sigma", "1e300"], "sigma"),
        (["design", "--example", "cstr", "--w1", "1e-300"], "w1"),
        (["design", "--example", "cstr", "--n", "1000"], "--n"),
    ],
)
def test_absurd_specifications_are_refused_up_front(argv, word, capsys, monkeypatch):
    _no_computation(monkeypatch)
    line = _one_line_exit_2(argv, capsys)
    assert word in line and "omega" not in line


def test_batch_with_a_non_numeric_field_is_refused_up_front(tmp_path, capsys, monkeypatch):
    _no_computation(monkeypatch)
    for row, word in (("a,1,1 1,abc", "delay"), ("a,1,1 x,0", "den"), ("a,z,1 1,0", "num")):
        src = tmp_path / "plants.csv"
        src.write_text(f"name,num,den,delay\n{row}\n")
        out = tmp_path / "out"
        line = _one_line_exit_2(["batch", str(src), "--out", str(out)], capsys)
        assert "plant 1" in line and word in line, line
        assert not out.exists()


def test_design_without_a_settling_time(tmp_path, capsys):
    plant = hinfpi.examples.cstr()
    assert main(["design", "--example", "cstr", "--n", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    sigma = STABILITY_MARGIN * hinfpi.max_decay(plant).sigma
    assert f"sigma = {sigma:.5g} (stability with a margin)" in out
    data = json.loads((tmp_path / "catalogue.json").read_text())
    assert data["sigma"] == pytest.approx(sigma)
    assert all(c["settling_time"] is not None for c in data["candidates"])


def test_region_of_an_integrator_says_the_decay_is_unbounded(capsys):
    assert main(["region", "--num", "1", "--den", "1,0"]) == 0
    out = capsys.readouterr().out
    best = hinfpi.max_decay(hinfpi.Plant([1.0], [1.0, 0.0]))
    assert not best.attained
    assert "unbounded in the searched window" in out and f"{best.sigma:.6g}" in out
    assert "envelope rule" not in out
    # A plant whose fastest decay is attained gets the envelope rule's time,
    # not as a bound: measured settling times can be shorter.
    assert main(["region", "--example", "cstr"]) == 0
    out = capsys.readouterr().out
    assert "envelope rule's settling time ln(50)/sigma* = 57.59" in out
    assert "settling time >=" not in out


def test_design_with_an_overshoot_bound_and_the_pareto_placement(tmp_path, capsys):
    argv = ["design", "--example", "cstr", "--settling-time", "90", "--overshoot", "10"]
    assert main([*argv, "--placement", "pareto", "--n", "4", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "catalogue.json").read_text())
    assert data["overshoot"] == 10.0 and data["placement"] == "pareto"
    rows = data["candidates"]
    # Every Pareto candidate meets both bounds, measured; the terminal says how many.
    assert all(r["meets_settling_time"] and r["meets_overshoot"] for r in rows)
    assert all(r["settling_time"] <= 90 and r["overshoot_pct"] <= 10 for r in rows)
    assert f"meets   {len(rows) - 1} of {len(rows) - 1} candidates" in out
    page = (tmp_path / "report.html").read_text()
    assert "Meets the specification" in page and "overshoots by at most 10 %" in page


def test_design_marks_the_candidates_that_miss(report):
    out, stdout = report
    # The seed's C2, C4 and C6 settle in 92-96 s: they miss 90 s.
    lines = {line.split()[0]: line for line in stdout.splitlines() if line[:1] in "Co"}
    assert [n for n in ("C1", "C2", "C3", "C4", "C5", "C6") if lines[n].endswith("NO")] == [
        "C2",
        "C4",
        "C6",
    ]
    assert "meets   3 of 6 candidates" in stdout
    page = (out / "report.html").read_text()
    assert "C2, C4, C6 miss it" in page and page.count("class=miss") == 3


CSTR_TEXT = "1.308 e^{-4.896 s} / ((13.515 s + 1)(6.241 s + 1))"


def test_every_place_gives_the_ideal_form_and_the_written_plant(report):
    out, stdout = report
    data = json.loads((out / "catalogue.json").read_text())
    assert data["time_unit"] == "s" and data["plant_text"] == CSTR_TEXT
    for c in data["candidates"]:
        assert c["Kc"] == c["kp"] and c["Ti_s"] == pytest.approx(c["kp"] / c["ki"], rel=1e-12)
        assert c["PB_pct"] == pytest.approx(100 / c["kp"])
        assert c["reset_per_s"] == pytest.approx(c["ki"] / c["kp"])
    rows = list(csv.DictReader(io.StringIO((out / "catalogue.csv").read_text())))
    assert float(rows[0]["Ti_s"]) == pytest.approx(data["candidates"][0]["Ti_s"])
    assert "Ti [s]" in stdout and f"plant   {CSTR_TEXT}" in stdout
    page = (out / "report.html").read_text()
    written = "1.308 e<sup>−4.896 s</sup> / ((13.515 s + 1)(6.241 s + 1))"
    assert "<th>Kc</th><th>Ti [s]</th>" in page and written in page
    assert "Ti is given in seconds" in page


def test_time_unit_minutes(tmp_path, capsys):
    argv = ["design", "--example", "cstr", "--settling-time", "90", "--n", "2"]
    assert main([*argv, "--time-unit", "min", "--out", str(tmp_path)]) == 0
    stdout = capsys.readouterr().out
    data = json.loads((tmp_path / "catalogue.json").read_text())
    assert data["time_unit"] == "min"
    c = data["candidates"][0]
    assert c["Ti_min"] == pytest.approx(c["kp"] / c["ki"] / 60.0, rel=1e-12)
    assert c["reset_per_min"] == pytest.approx(60.0 * c["ki"] / c["kp"], rel=1e-12)
    assert "Ti [min]" in stdout and "Ti [min]" in (tmp_path / "report.html").read_text()
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--time-unit", "h", "--out", str(tmp_path)])
    assert stop.value.code == 2 and "--time-unit" in capsys.readouterr().err


#: Runs in the page once it has loaded: what a reader would see go wrong.
_CHECK = """<script>
window.addEventListener("load", async () => {
  const loads = (src) => new Promise((done) => {
    const im = new Image(); im.onload = () => done(im.naturalWidth > 0);
    im.onerror = () => done(false); im.src = src; });
  const figures = [...document.querySelectorAll("figure")].map((f) => {
    const g = f.querySelector("svg, img");
    const b = g ? g.getBoundingClientRect() : {width: 0, height: 0};
    return g !== null && b.width > 100 && b.height > 100; });
  const inner = [...document.querySelectorAll("svg image")].map(
    (i) => i.getAttribute("xlink:href") || i.getAttribute("href"));
  const r = {figures, images: await Promise.all([
      ...[...document.images].map((i) => i.complete && i.naturalWidth > 0),
      ...inner.map(loads)]),
    scroll: document.documentElement.scrollWidth, width: window.innerWidth,
    rows: document.querySelectorAll("tbody tr").length,
    rec: (document.querySelector(".rec") || {textContent: ""}).textContent};
  const pre = document.createElement("pre"); pre.id = "hinfpi-check";
  pre.textContent = JSON.stringify(r); document.body.appendChild(pre);
});
</script>"""


def test_report_in_a_real_browser(report):
    browser = next(
        (
            shutil.which(b)
            for b in ("chromium", "chromium-browser", "google-chrome")
            if shutil.which(b)
        ),
        None,
    )
    if browser is None:
        if os.environ.get("HINFPI_REQUIRE_BROWSER"):
            pytest.fail("HINFPI_REQUIRE_BROWSER is set and no Chromium is on PATH")
        pytest.skip("no Chromium on PATH (.ci/run installs Debian's chromium)")
    out, _ = report
    page = (out / "report.html").read_text()
    check = out / "browser-check.html"  # beside the page: the same relative links
    check.write_text(page.replace("</body>", _CHECK + "</body>"))
    for width in (1366, 1280):  # the common laptop screens
        r = subprocess.run(
            [
                browser,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                f"--window-size={width},800",
                "--virtual-time-budget=15000",
                "--dump-dom",
                check.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        dom = re.search(r'<pre id="hinfpi-check">(.*?)</pre>', r.stdout, re.S)
        assert dom, r.stderr[-2000:]
        seen = json.loads(html.unescape(dom.group(1)))
        assert len(seen["figures"]) == 6 and all(seen["figures"]), seen["figures"]
        assert all(seen["images"]), seen["images"]
        assert seen["scroll"] <= seen["width"], (width, seen["scroll"])
        assert seen["rows"] == 7  # C1…C6 and opt
        assert "Recommended" in seen["rec"] and "Kc" in seen["rec"]


def test_design_draws_in_forked_workers_and_never_imports_matplotlib_here(tmp_path):
    # The design's time: this process computes the catalogue while forked
    # workers get ready to draw, then draw every figure.
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: the figures are drawn here")
    script = (
        "import sys; from hinfpi.cli import main\n"
        f"code = main(['design', '--example', 'cstr', '--n', '2', '--out', {str(tmp_path)!r}])\n"
        "print(code, 'matplotlib' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert r.stdout.split()[-2:] == ["0", "False"]
    assert (tmp_path / "bode.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_settling_time_past_the_sigma_rule_is_still_designed(tmp_path, capsys):
    # Ts = 45 on the CSTR: the rule's sigma (0.0869) is past what any PI
    # reaches (0.0679), yet PIs settle in 45 s as measured; the design was
    # refused (hostile finding). The candidates lie on the measured front,
    # and the terminal says why. Each meets 45 s by an independent RK4.
    assert (
        main(["design", "--example", "cstr", "--settling-time", "45", "--out", str(tmp_path)]) == 0
    )
    out = capsys.readouterr().out
    assert "note    No PI puts every root left of -0.08693" in out
    data = json.loads((tmp_path / "catalogue.json").read_text())
    assert data["placement"] == "pareto" and data["placement_note"]
    cstr = hinfpi.examples.cstr()
    assert data["optimum"] == "opt"
    for c in data["candidates"]:
        assert c["meets_settling_time"]
        t, yr, _ = rk4_delay(cstr, c["kp"], c["ki"], 120.0, per_delay=200)
        assert last_exit(t, yr, 1.0, 0.02) <= 45.0 * (1 + 2e-4)
