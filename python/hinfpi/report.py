"""The design report: figures (PNG and SVG), the catalogue as JSON and CSV,
and one self-contained HTML page; for a plant identified from step-test data,
the fit's figure and JSON, which the page opens with."""

from __future__ import annotations

import collections
import html
import io
import math
import re
import threading
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

from .catalogue import Catalogue
from .checks import check_executor
from .controller import TimeUnit, time_unit_scale
from .family import Family
from .identify import Fit
from .plots import (
    plot_bode,
    plot_criterion,
    plot_disturbance,
    plot_fit,
    plot_reference,
    plot_region,
    plot_tradeoff,
)

__all__ = ["write_report", "write_fit", "prepare", "FIGURES"]

#: File stem, function and caption of each figure, in report order.
FIGURES = (
    (
        "region",
        plot_region,
        "Parameter plane: the admissible region for the required decay, "
        "its boundary curves and the candidates.",
    ),
    (
        "reference",
        plot_reference,
        "Reference step responses, the 2 % band and the target "
        "settling time; the legend gives each measured settling time.",
    ),
    ("disturbance", plot_disturbance, "Responses to a unit load step at the plant input."),
    ("criterion", plot_criterion, "The criterion J for each candidate."),
    (
        "tradeoff",
        plot_tradeoff,
        "Robustness (J) against load rejection (IAE of a unit load step): the controllers "
        "that meet the specification as measured, their Pareto front and the candidates.",
    ),
    ("bode", plot_bode, "Bode diagram of the recommended loop with its gain and phase margins."),
)

#: The figures' resolution (PNG; the SVG's embedded images).
DPI = 130

_COLUMNS = (
    ("name", "", "{}"),
    ("kp", "kp", "{:.4g}"),
    ("ki", "ki", "{:.4g}"),
    ("Kc", "Kc", "{:.4g}"),
    ("Ti", "Ti [{unit}]", "{:.4g}"),
    ("J", "J", "{:.4f}"),
    ("Ms", "Ms", "{:.3f}"),
    ("Mt", "Mt", "{:.3f}"),
    ("gain_margin", "GM", "{:.3g}"),
    ("phase_margin_deg", "PM [°]", "{:.1f}"),
    ("delay_margin", "DM", "{:.3g}"),
    ("settling_time", "Ts measured", "{:.4g}"),
    ("meets", "meets spec", "{}"),
    ("overshoot_pct", "overshoot [%]", "{:.2f}"),
    ("load_iae", "load IAE", "{:.4g}"),
    ("load_peak", "load peak", "{:.3g}"),
)


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "∞"
    return html.escape(fmt.format(value))


def _svg_inline(path: Path, name: str) -> str:
    """The SVG's markup without its XML prologue, to embed in the page, with
    its ids prefixed by `name`: inline SVGs share one document."""
    text = path.read_text(encoding="utf-8")
    svg = re.sub(r'id="([^"]+)"', rf'id="{name}-\1"', text[text.index("<svg") :])
    svg = re.sub(r"url\(#([^)]+)\)", rf"url(#{name}-\1)", svg)
    return re.sub(r'xlink:href="#([^"]+)"', rf'xlink:href="#{name}-\1"', svg)


def _save(fig: Any, out: Path, name: str) -> None:
    """`fig` as ``name.png`` and ``name.svg`` in `out`, then closed.

    The constrained layout is solved once and then dropped for both files:
    with a layout engine, savefig solves it twice per file (a dry-run draw,
    then the draw), which costs more than drawing. It is solved at the PNG's
    dpi, so that the PNG's draw reuses the text measured for it."""
    import matplotlib.pyplot as plt

    fig.set_dpi(DPI)
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
        fig.set_layout_engine(None)  # no engine at all: "none" keeps the dry run
    for ext in ("png", "svg"):
        fig.savefig(out / f"{name}.{ext}", dpi=DPI)
    plt.close(fig)


#: The report's figures by name, and the order to draw them in: costliest
#: first (on the CSTR, bode 0.45 s, region 0.25, reference 0.23, disturbance
#: 0.18, tradeoff 0.17, criterion 0.13 for both files), so that a worker
#: sharing them takes the costly ones and this process, which may start
#: later, the cheap ones.
_DRAW = {name: draw for name, draw, _ in FIGURES}
_COSTLIEST_FIRST = ("bode", "region", "reference", "disturbance", "tradeoff", "criterion")


def _draw(cat: Catalogue, name: str, out: Path) -> None:
    """Draw the report's figure `name` and write its PNG and SVG into `out`
    (run here or on an executor)."""
    _save(_DRAW[name](cat), out, name)


def prepare() -> None:
    """Get this process ready to draw figures: import matplotlib (0.3 s) and
    draw one small figure to PNG and SVG with mathematical text, which loads
    the fonts and builds the mathtext parser (about 0.1 s the first figure
    would pay otherwise). The report's figures draw from the catalogue
    alone: nothing here imports scipy.optimize (0.35 s of the other core
    while the catalogue is computed).

    A worker that will draw the report's figures runs it while the catalogue
    is computed elsewhere (the command line does)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1, 1))
    ax.set_xlabel(r"$k_p$")
    for fmt in ("png", "svg"):
        fig.savefig(io.BytesIO(), format=fmt, dpi=DPI)
    plt.close(fig)


def _figures(
    cat: Catalogue, out: Path, names: list[str], executor: Executor | None, fit: Fit | None
) -> dict[str, Path]:
    """Draw the figures `names` (costliest first) and the `fit`'s, if any.

    A process pool of several workers draws every figure, as many at once
    as it has workers, while this process draws only the fit (it need not
    import matplotlib otherwise). Any other executor takes figures from the
    front one at a time, so that none waits in its queue; this process,
    which draws the fit first and may have matplotlib to import yet, takes
    them from the back, until they meet. Returns :func:`write_fit`'s files."""
    left = collections.deque(names)
    lock = threading.Lock()
    tasks: list[Future[None]] = []
    if isinstance(executor, ProcessPoolExecutor) and executor._max_workers > 1:
        tasks = [executor.submit(_draw, cat, name, out) for name in names]
        left.clear()

    def feed(_: object = None) -> None:
        # Called here first, then by whichever thread completes the last task.
        if executor is None:
            return
        with lock:
            if not left:
                return
            task = executor.submit(_draw, cat, left[0], out)
            left.popleft()  # only once submitted: else this process draws it
            tasks.append(task)
        task.add_done_callback(feed)

    feed()
    try:
        written = {} if fit is None else write_fit(fit, out)
        while True:
            with lock:
                if not left:
                    break
                name = left.pop()
            _draw(cat, name, out)
        for task in tasks:
            task.result()
    except BaseException:
        with lock:
            left.clear()  # the executor stops too
        for task in tasks:
            task.cancel()  # those not started
        raise
    return written


def write_fit(fit: Fit, out: str | Path) -> dict[str, Path]:
    """Write ``fit.png``, ``fit.svg`` (:func:`hinfpi.plot_fit`) and ``fit.json``
    into ``out`` (created if needed). Returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _save(plot_fit(fit), out, "fit")
    written = {f"fit.{ext}": out / f"fit.{ext}" for ext in ("png", "svg")}
    (out / "fit.json").write_text(fit.to_json(), encoding="utf-8")
    written["fit.json"] = out / "fit.json"
    return written


def _fit_html(fit: Fit, svg: str) -> str:
    """The section the report opens with when the plant was identified."""
    rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td>{value:.6g}</td>"
        f"<td>± {fit.stderr[name]:.3g}</td></tr>"
        for name, value in fit.params.items()
    )
    skipped = f", {fit.skipped} skipped (NaN or empty)" if fit.skipped else ""
    return f"""<h2>Identified model</h2>
<p>The plant below is a <b>{html.escape(fit.model)}</b> model fitted by least squares to
{len(fit.t)} samples of step-test data{skipped}: <b>fit {fit.fit_percent:.2f} %</b> (NRMSE,
100 (1 − ‖y − ŷ‖ / ‖y − mean y‖), as MATLAB's compare). Baselines u0 = {fit.u0:.6g},
y0 = {fit.y0:.6g}. Errors are standard errors from the Jacobian (white noise assumed).</p>
<table><thead><tr><th>parameter</th><th>value</th><th>standard error</th></tr></thead>
<tbody>{rows}</tbody></table>
<figure id="fit">{svg}<figcaption>The data, the model's response to the same input, and
the residual. The design below is for this model, not for the process itself.</figcaption>
</figure>
<p>Data: <a href="fit.json">fit.json</a>.</p>
"""


def _written(text: str) -> str:
    """The formatter's ``e^{-4.9 s}`` and ``s^2`` as HTML superscripts."""
    text = re.sub(r"e\^\{-(.*?)\}", r"e<sup>−\1</sup>", html.escape(text))
    return re.sub(r"\^(\d+)", r"<sup>\1</sup>", text)


def _optimum_note(cat: Catalogue) -> str:
    o = cat.optimum
    if o is None:
        return f" {html.escape(cat.optimum_note)}" if cat.optimum_note else ""
    where = (
        f"among all stabilising PI controllers whose simulated response {cat.spec_words()}"
        if cat.measured
        else "over the whole region"
    )
    return (
        f" The least J {where} is {o.J:.6g}, at kp = {o.kp:.6g}, ki = {o.ki:.6g}"
        f" (row “opt”; measured settling time {o.settling_time:.4g}, overshoot"
        f" {o.overshoot:.2f} %)."
    )


#: The family's extra columns: the nominal plant's J, the worst member, and
#: the check on the finer sample.
_FAMILY_COLUMNS = (
    ("J_nominal", "J nominal", "{:.4f}"),
    ("worst_member", "worst plant", "{}"),
    ("verified_finer", "finer sample", "{}"),
)


def _family_html(cat: Catalogue, fam: Family) -> str:
    """The family: its ranges or members, the nominal plant, and what the
    finer sample found."""
    rows = "".join(
        f"<tr><td>{html.escape(name)}</td><td>{_written(str(p))}</td></tr>"
        for name, p in zip(fam.names, fam, strict=True)
    )
    spans = (
        ", ".join(f"{html.escape(k)} ∈ [{lo:g}, {hi:g}]" for k, (lo, hi) in fam.ranges.items())
        + f", {fam.n} values each"
        if fam.sampled
        else "explicit members"
    )
    checks = [c for c in cat.everything if c.verification is not None]
    verified = ""
    if checks:
        lines = "".join(
            f"<li>{c.name}: {html.escape(c.verification.summary())}</li>" for c in checks
        )
        verified = (
            f"<p><b>Between the samples</b>: each candidate checked on "
            f"{checks[0].verification.samples} plants sampling the ranges 4 times more finely, "
            f"and every delay interval certified by the delay margin (a loop stable at delay L "
            f"stays stable up to L + DM):</p><ul>{lines}</ul>"
        )
    return f"""<p><b>Plant family</b>: {len(fam)} plants ({spans}); one controller for all of
them. J is the worst plant's, "meets" must hold for every plant, and the measured settling
time is the slowest plant's. Nominal plant (drawn bold): G(s) = {_written(str(fam.nominal))}.</p>
<details><summary>The {len(fam)} plants</summary><table><tbody>{rows}</tbody></table></details>
{verified}"""


def _meets_note(cat: Catalogue) -> str:
    """What "meets" means, and how many candidates do."""
    if not cat.measured:
        return ""
    missed = [c.name for c in cat.candidates if not c.meets]
    text = (
        f"<p><b>Meets the specification</b> means the simulated unit reference step (exact "
        f"dead time) {cat.spec_words()}: the measured value, not the σ rule, which bounds "
        f"only how fast the slowest mode decays. {len(cat.meeting)} of {len(cat.candidates)} "
        f"candidates meet it"
    )
    if missed:
        text += f"; {', '.join(missed)} miss it (marked ✗ in the table)"
    return text + ".</p>"


def _html(cat: Catalogue, svgs: dict[str, str], time_unit: TimeUnit, fit: Fit | None) -> str:
    best = cat.best
    columns = _COLUMNS + (_FAMILY_COLUMNS if cat.family is not None else ())
    rows = []
    for c, rec in zip(cat.everything, cat.to_records(time_unit), strict=True):
        marks = {best.name: ' class="best"', "opt": ' class="opt"'}
        cls = marks.get(rec["name"], "")
        rec = {
            **rec,
            "meets": ("✓" if c.meets else "✗") if cat.measured else "–",
            "Ti": rec[f"Ti_{time_unit}"],
        }
        if cat.family is not None:
            rec["verified_finer"] = {True: "✓", False: "✗ flagged", None: "–"}[
                rec["verified_finer"]
            ]
        cells = "".join(
            f"<td{' class=miss' if k == 'meets' and not c.meets else ''}>{_cell(rec[k], f)}</td>"
            for k, _, f in columns
        )
        rows.append(f"<tr{cls}>{cells}</tr>")
    head = "".join(f"<th>{html.escape(h.format(unit=time_unit))}</th>" for _, h, _ in columns)
    spec = (
        f"settling time T<sub>s</sub> = {cat.settling_time:.4g} → σ = {cat.sigma:.5g}"
        if cat.settling_time is not None
        else f"σ = {cat.sigma:.5g}"
    )
    if cat.overshoot is not None:
        spec += f", overshoot ≤ {cat.overshoot:.4g} %"
    zeta = "" if cat.zeta is None else f", minimum damping ζ = {cat.zeta:.3g}"
    band = "∞ (Ms)" if math.isinf(cat.w1) else f"{cat.w1:.4g}"
    if cat.family is None:
        plant = cat.plant
        num, den = (" ".join(f"{c:.6g}" for c in p) for p in (plant.num, plant.den))
        described = f"""<p><b>Plant</b>: G(s) = {_written(str(plant))}
(dead time treated exactly; coefficients, highest power first:
{html.escape(f"({num}) / ({den})")})."""
    else:
        described = _family_html(cat, cat.family) + "<p>Dead times are treated exactly."
    bti = best.pi.ti(time_unit)
    ts = best.settling_time
    verdict = f"Its measured settling time is {ts:.4g}" + (
        f" against the target {cat.settling_time:.4g}." if cat.settling_time is not None else "."
    )
    if cat.measured and not cat.best_meets:
        verdict += (
            " <b>No candidate meets the specification as measured</b>: this is the least J"
            " of them all."
        )
    figures = "".join(
        f'<figure id="{name}">{svgs[name]}<figcaption>{html.escape(caption)}</figcaption></figure>'
        for name, _, caption in FIGURES
        if name in svgs
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>hinfpi design report</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em;
       color: #222; }}
table {{ border-collapse: collapse; font-size: 0.9em; margin: 1em 0; }}
.scroll {{ overflow-x: auto; }}
th, td {{ border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: right; }}
tr.best td {{ background: #ffe9e9; font-weight: 600; }}
tr.opt td {{ background: #fff6d5; font-style: italic; }}
td.miss {{ color: #b00; font-weight: 700; }}
figure {{ margin: 2em 0; }} figure svg {{ max-width: 100%; height: auto; }}
figcaption {{ color: #555; font-size: 0.9em; }}
.rec {{ background: #f3f8f3; border-left: 4px solid #3a3; padding: 0.6em 1em; }}
</style></head><body>
<h1>Robust PI design</h1>
{"" if fit is None else _fit_html(fit, svgs["fit"])}
{described} Times are in the model's time unit, taken as seconds;
Ti is given in {"minutes" if time_unit == "min" else "seconds"}.</p>
<p><b>Specification</b>: {spec}{zeta}. Rule: {html.escape(cat.rule)}.</p>
<p><b>Criterion</b>: J = sup |S(jω)| over 0 &lt; ω ≤ {band}.
Candidates placed: {html.escape(cat.placement)}. {html.escape(cat.placement_note())}</p>
<p class="rec"><b>Recommended</b>: {best.name}, kp = {best.kp:.6g}, ki = {best.ki:.6g};
in ideal form Kc = {best.kp:.6g}, Ti = {bti:.5g} {time_unit} (least J = {best.J:.6g};
Ms = {best.margins.ms:.4g}, phase margin
{best.margins.phase_margin:.1f}°, gain margin {best.margins.gain_margin:.3g}, delay margin
{best.margins.delay_margin:.3g}). {verdict}{_optimum_note(cat)}</p>
{_meets_note(cat)}
<div class="scroll"><table><thead><tr>{head}</tr></thead>
<tbody>{"".join(rows)}</tbody></table></div>
{figures}
<p>Data: <a href="catalogue.json">catalogue.json</a>, <a href="catalogue.csv">catalogue.csv</a>.</p>
</body></html>
"""


def write_report(
    cat: Catalogue,
    out: str | Path,
    time_unit: TimeUnit = "s",
    fit: Fit | None = None,
    *,
    executor: Executor | None = None,
) -> dict[str, Path]:
    """Write the figures, ``catalogue.json``, ``catalogue.csv`` and
    ``report.html`` into a folder.

    Parameters
    ----------
    cat : Catalogue
        The design to report.
    out : str or Path
        The folder, created if needed.
    time_unit : {"s", "min"}
        The unit of Ti and of the reset rates.
    fit : Fit, optional
        The fit the plant was identified by: :func:`write_fit`'s files are
        written too, and the page opens with the fit.
    executor : concurrent.futures.Executor, optional
        A ``ProcessPoolExecutor`` of several workers draws every figure, as
        many at once as it has workers; any other executor draws them one at
        a time beside this process, which takes every figure it has not
        started. Its workers must be able to write into `out`; best made
        early and ready to draw (the command line forks its workers, each
        started by :func:`prepare`, before computing the catalogue). Each task carries the pickled
        catalogue. Drawing holds the interpreter: threads do not help. None
        draws every figure here.

    Returns
    -------
    dict of str to Path
        Every file written, by name.
    """
    time_unit_scale(time_unit)  # refuse a bad unit before any work
    executor = check_executor(executor)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # A family has no measured map to draw the trade-off from.
    names = [n for n in _COSTLIEST_FIRST if n != "tradeoff" or cat.family is None]
    written = _figures(cat, out, names, executor, fit)
    svgs = {} if fit is None else {"fit": _svg_inline(out / "fit.svg", "fit")}
    for name, _, _ in FIGURES:
        if name in names:
            written.update({f"{name}.{ext}": out / f"{name}.{ext}" for ext in ("png", "svg")})
            svgs[name] = _svg_inline(out / f"{name}.svg", name)
    for name, text in (
        ("catalogue.json", cat.to_json(time_unit)),
        ("catalogue.csv", cat.to_csv(time_unit)),
    ):
        (out / name).write_text(text, encoding="utf-8")
        written[name] = out / name
    (out / "report.html").write_text(_html(cat, svgs, time_unit, fit), encoding="utf-8")
    written["report.html"] = out / "report.html"
    return written
