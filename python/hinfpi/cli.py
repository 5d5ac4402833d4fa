"""Command line.

``hinfpi design`` runs the seed's procedure on a plant (given, or identified
from step-test data) or a family of plants (``--family``, ``--vary``) and
writes the report; ``hinfpi identify`` fits a model to
step-test data; ``hinfpi region`` prints the admissible region and the fastest
reachable decay.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import math
import os
import sys
from pathlib import Path
from typing import Any, NoReturn

from . import examples
from .catalogue import MAX_CANDIDATES, catalogue
from .checks import check_w1
from .controller import TIME_UNITS
from .delays import DelayModel, Kautz, Laguerre, Pade, PadeCascade
from .errors import ArgumentError, HinfpiError
from .family import VARY, Family, members
from .identify import MODELS, Fit, identify
from .plant import Plant
from .region import region
from .roots import max_decay
from .specification import SETTLING_RULE, STABILITY_MARGIN, specification

__all__ = ["main"]

_EXAMPLES = {"cstr": examples.cstr}
_DELAY_MODELS = {"pade": Pade, "pade-cascade": PadeCascade, "laguerre": Laguerre, "kautz": Kautz}


class _Parser(argparse.ArgumentParser):
    """argparse, with bad arguments reported on one line (and exit code 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None


def _vary(text: str) -> tuple[str, tuple[float, float]]:
    """``NAME=LO:HI`` as (NAME, (LO, HI))."""
    name, _, span = text.partition("=")
    lo, _, hi = span.partition(":")
    try:
        return name.strip(), (float(lo), float(hi))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: use NAME=LO:HI, e.g. k=0.85:1.15") from None


def _delay_model(text: str) -> DelayModel | None:
    if text == "exact":
        return None
    name, _, order = text.partition(":")
    if name not in _DELAY_MODELS or not order.isdigit():
        raise argparse.ArgumentTypeError(
            f"{text!r}: use exact, pade:N, pade-cascade:N, laguerre:N or kautz:N"
        )
    try:
        return _DELAY_MODELS[name](int(order))
    except HinfpiError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_columns(p: argparse.ArgumentParser) -> None:
    """The model and the CSV columns of step-test data."""
    p.add_argument(
        "--model",
        choices=tuple(MODELS),
        default="fopdt",
        help="model to identify (default fopdt)",
    )
    p.add_argument("--time", default="t", metavar="COLUMN", help="time column (default t)")
    p.add_argument("--input", default="u", metavar="COLUMN", help="input column (default u)")
    p.add_argument("--output", default="y", metavar="COLUMN", help="output column (default y)")


def _add_plant(
    p: argparse.ArgumentParser, *, step_data: bool = False, family: bool = False
) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--example", choices=sorted(_EXAMPLES), help="a plant from the literature")
    src.add_argument("--num", type=_floats, help="numerator coefficients, highest power first")
    if step_data:
        src.add_argument(
            "--step-data",
            metavar="CSV",
            help="identify the plant from step-test data (columns by --time, --input, --output)",
        )
        _add_columns(p)
    if family:
        src.add_argument(
            "--family",
            metavar="FILE",
            help="one controller for every plant of FILE (CSV name,num,den,delay or JSON, as "
            "for hinfpi batch); the first is the nominal",
        )
        p.add_argument(
            "--vary",
            type=_vary,
            action="append",
            metavar="NAME=LO:HI",
            help=f"one controller for the plant with a parameter over a range ({VARY}: k "
            "scales the gain, delay sets the dead time, tau scales every time constant, "
            "T1, T2 set the lags, largest first); repeat for several",
        )
        p.add_argument(
            "--n-vary",
            type=int,
            default=5,
            metavar="N",
            help="values per --vary range (default 5; N**ranges plants)",
        )
    p.add_argument("--den", type=_floats, help="denominator coefficients (with --num)")
    p.add_argument("--delay", type=float, default=0.0, help="dead time (with --num)")
    spec = p.add_mutually_exclusive_group()
    spec.add_argument("--settling-time", type=float, help="required 2 %% settling time Ts")
    spec.add_argument("--sigma", type=float, help="required decay rate sigma")
    p.add_argument("--zeta", type=float, help="minimum damping of the roots (rational loops)")
    p.add_argument(
        "--delay-model",
        type=_delay_model,
        default=None,
        metavar="MODEL",
        help="exact (default), pade:N, pade-cascade:N (the seed's eq. 5), laguerre:N, kautz:N",
    )


def _add_time_unit(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--time-unit",
        choices=sorted(TIME_UNITS),
        default="s",
        help="unit of the integral time Ti and the reset rate (the model's time is taken as "
        "seconds; default s)",
    )


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="hinfpi",
        description="Robust PI design for plants with dead time by D-decomposition: the region "
        "of (kp, ki) that meets a settling time, and the candidates in it with the least "
        "H-infinity criterion J = sup |S(jw)|.",
        epilog="example: hinfpi design --example cstr --settling-time 90 --out cstr-report",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    d = sub.add_parser(
        "design",
        help="the catalogue of candidate controllers and the report",
        description="Follow the seed's procedure: sigma from the settling time "
        f"({SETTLING_RULE}); the admissible region; n candidates; for each J, Ms, Mt, margins, "
        "and the measured reference and load responses; best, the candidate of least J "
        "that meets the measured specification, and beside them opt, the least J of every "
        "PI that meets it. With neither "
        "--settling-time nor --sigma (or with --sigma 0), stability with a margin: sigma = "
        f"{STABILITY_MARGIN:g} x the fastest decay any PI reaches. Writes PNG and SVG figures, "
        "catalogue.json, catalogue.csv and report.html into --out.",
        epilog="examples:\n  hinfpi design --example cstr --settling-time 90 --out cstr-report\n"
        "  hinfpi design --step-data bump.csv --model sopdt --settling-time 60 --out bump-report\n"
        "  hinfpi design --num 1 --den 10,1 --delay 2 --sigma 0.05 --placement interior\n"
        "  hinfpi design --example cstr --settling-time 90 --delay-model pade-cascade:2 "
        "--zeta 0.5\n"
        "  hinfpi design --example cstr --vary k=0.85:1.15 --vary delay=4:6 --n-vary 3 "
        "--settling-time 120\n"
        "  hinfpi design --family plants.csv --settling-time 120",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_plant(d, step_data=True, family=True)
    d.add_argument(
        "--overshoot",
        type=float,
        metavar="PCT",
        help="bound on the measured overshoot of the reference step, in %%",
    )
    d.add_argument("--n", type=int, default=6, help="number of candidates (default 6)")
    d.add_argument(
        "--w1", type=float, default=math.inf, help="upper edge of J's band (default inf)"
    )
    d.add_argument(
        "--placement",
        choices=("boundary", "interior", "pareto"),
        default="boundary",
        help="on the complex-root boundary (a root pair at -sigma +- jw; the seed's), on the "
        "region's mid-line, or along the front of J against load IAE among the controllers "
        "that meet the measured specification",
    )
    d.add_argument("--out", default="hinfpi-report", help="output folder (default hinfpi-report)")
    _add_time_unit(d)
    i = sub.add_parser(
        "identify",
        help="fit a dead-time model to step-test data",
        description="Fit an FOPDT, SOPDT, underdamped SOPDT or IPDT model to the samples of a "
        "bump test (any piecewise-constant input, held from each sample to the next; any "
        "sampling) by least squares, with the delay continuous. Prints the parameters with "
        "their standard errors and the fit (NRMSE %%, as MATLAB's compare), and writes fit.png, "
        "fit.svg and fit.json into --out.",
        epilog="example: hinfpi identify bump.csv --model sopdt --time time --input valve "
        "--output level --out bump-fit",
    )
    i.add_argument("file", help="CSV file with a header row")
    _add_columns(i)
    i.add_argument("--u0", type=float, help="input level before the test (default: u's first)")
    i.add_argument(
        "--y0", type=float, help="output level before the test (default: estimated and fitted)"
    )
    i.add_argument("--out", default="hinfpi-fit", help="output folder (default hinfpi-fit)")
    r = sub.add_parser(
        "region",
        help="the admissible region and the fastest reachable decay",
        description="Decompose the (kp, ki) plane: the region where every closed-loop root "
        "has Re s < -sigma, and the largest sigma any PI reaches.",
        epilog="example: hinfpi region --num 1.308 --den 84.347,19.756,1 --delay 4.896 "
        "--sigma 0.05",
    )
    _add_plant(r)
    e = sub.add_parser(
        "explore",
        help="the interactive explorer of the (kp, ki) plane",
        description="Open one window: J over the region with iso-J curves; click a point for "
        "its responses, Bode magnitude and metrics; the slider sets sigma; keys: a adds the "
        "point, c clears, s saves the report of the added points into --out.",
        epilog="example: hinfpi explore --example cstr --settling-time 90",
    )
    _add_plant(e)
    e.add_argument("--w1", type=float, default=math.inf, help="upper edge of J's band (inf: Ms)")
    e.add_argument("--out", default="hinfpi-explore", help="where 's' saves the report")
    _add_time_unit(e)
    b = sub.add_parser(
        "batch",
        help="designs for many plants from a CSV or JSON file",
        description="Run the design for every plant of FILE (CSV with columns name,num,den,delay, "
        "coefficients separated by spaces; or a JSON list of such objects) on a process pool, "
        "and write summary.csv and one catalogue JSON per plant into --out.",
        epilog="example: hinfpi batch plants.csv --settling-time 90 --jobs 2 --out batch-out",
    )
    b.add_argument("file", help="CSV or JSON file of plants")
    spec = b.add_mutually_exclusive_group()
    spec.add_argument("--settling-time", type=float, help="required 2 %% settling time Ts")
    spec.add_argument("--sigma", type=float, help="required decay rate sigma")
    b.add_argument("--zeta", type=float, help="minimum damping (rational plants only)")
    b.add_argument("--n", type=int, default=6, help="candidates per plant (default 6)")
    b.add_argument("--w1", type=float, default=math.inf, help="upper edge of J's band (inf: Ms)")
    b.add_argument("--jobs", type=int, default=0, help="worker processes (default: one per core)")
    b.add_argument("--out", default="hinfpi-batch", help="output folder (default hinfpi-batch)")
    _add_time_unit(b)
    return p


def _read_columns(path: str, columns: dict[str, str]) -> dict[str, list[float]]:
    """The named columns of a CSV file with a header row, as floats; an empty
    cell is a missing sample (NaN, skipped by the fit). `columns` maps each
    option (``--time``) to its column's name."""
    import csv

    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ArgumentError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ArgumentError(f"{path}: not a CSV text file ({exc})") from None
    if not rows:
        raise ArgumentError(f"{path}: empty file, expected a header row")
    header = [h.strip() for h in rows[0]]
    data: dict[str, list[float]] = {}
    for option, name in columns.items():
        if name not in header:
            sep = next((c for c in ";\t" if len(header) == 1 and c in header[0]), None)
            hint = f"; the file seems to use {sep!r} between fields, not ','" if sep else ""
            raise ArgumentError(
                f"{option}: no column {name!r} in {path} (columns: {', '.join(header)}){hint}"
            )
        k = header.index(name)
        values = []
        for line, row in enumerate(rows[1:], start=2):
            cell = row[k].strip() if k < len(row) else ""
            try:
                values.append(float(cell) if cell else math.nan)
            except ValueError:
                raise ArgumentError(
                    f"{option}: column {name!r} of {path}, line {line}: not a number: {cell!r}"
                ) from None
        data[option] = values
    return data


def _fit(path: str, args: argparse.Namespace, **baselines: float | None) -> Fit:
    cols = _read_columns(
        path, {"--time": args.time, "--input": args.input, "--output": args.output}
    )
    return identify(cols["--time"], cols["--input"], cols["--output"], args.model, **baselines)


def _print_fit(fit: Fit, source: str) -> None:
    skipped = f" ({fit.skipped} skipped: NaN or empty)" if fit.skipped else ""
    print(f"data    {source}: {len(fit.t)} samples{skipped}")
    print(f"model   {fit.model}, fit {fit.fit_percent:.2f} % (NRMSE, as MATLAB's compare)")
    for line in fit.describe():
        print(f"        {line}")
    print(f"        baselines u0 = {fit.u0:.6g}, y0 = {fit.y0:.6g}")


def _identify(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from .report import write_fit

    _out(parser, args.out, keep=False)  # a bad --out fails before the fit
    fit = _fit(args.file, args, u0=args.u0, y0=args.y0)
    files = write_fit(fit, _out(parser, args.out))  # made once there is a fit to write
    _print_fit(fit, args.file)
    print(f"plant   {fit.plant}")
    print(f"report  {', '.join(str(p) for p in files.values())}")
    return 0


def _plant(
    parser: argparse.ArgumentParser, args: argparse.Namespace, fit: Fit | None = None
) -> Plant:
    if fit is not None:
        plant = fit.plant
    elif args.example:
        plant = _EXAMPLES[args.example]()
    else:
        if args.den is None:
            parser.error("--den: required with --num")
        plant = Plant(args.num, args.den, args.delay)
    return plant if args.delay_model is None else plant.approximate(args.delay_model)


def _target(
    parser: argparse.ArgumentParser, args: argparse.Namespace, fit: Fit | None
) -> Plant | Family:
    """The plant, or the family of --family or --vary."""
    if args.family or args.vary:
        if args.delay_model is not None:
            parser.error("--delay-model: not with --family or --vary (give the members' models)")
    if args.family:
        from .batch import read_plants

        if args.vary:
            parser.error("--vary: not with --family (vary a single plant)")
        named = read_plants(args.family)
        return Family([p for _, p in named], names=[name for name, _ in named])
    plant = _plant(parser, args, fit)
    if not args.vary:
        return plant
    ranges = dict(args.vary)
    if len(ranges) != len(args.vary):
        parser.error("--vary: each parameter once")
    if args.n_vary < 2:
        parser.error(f"--n-vary: must be >= 2, got {args.n_vary}")
    return Family.vary(plant, n=args.n_vary, **ranges)


def _sigma(args: argparse.Namespace, plant: Plant) -> float:
    """sigma from --settling-time or --sigma (0 with neither), checked for
    `plant` before any computation: finite, >= 0 and within the plant's bound
    (``hinfpi.specification.specification``)."""
    return specification(plant, args.settling_time, args.sigma)[0]


def _out(parser: argparse.ArgumentParser, text: str, *, keep: bool = True) -> Path:
    """--out as a folder, made now so that a path that cannot be one fails
    before any computation; with ``keep=False`` (explore, which writes only
    on demand) the folders made for the check are removed again."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        parser.error(f"--out: {text!r} exists and is not a folder")
    made = [p for p in (out, *out.parents) if not p.exists()]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"--out: cannot create the folder {text!r} ({exc.strerror or exc})")
    if not os.access(out, os.W_OK | os.X_OK):
        parser.error(f"--out: cannot write into the folder {text!r}")
    if not keep:
        for p in made:
            p.rmdir()
    return out


def _n(parser: argparse.ArgumentParser, n: int) -> None:
    if not 1 <= n <= MAX_CANDIDATES:
        parser.error(f"--n: must be an integer in [1, {MAX_CANDIDATES}], got {n}")


def _ready_to_draw() -> None:
    """A drawing worker's start: Ctrl-C left to this process's parent (which
    stops the pool; the terminal sends it to the workers too), then
    :func:`~hinfpi.report.prepare`, and no final collection at exit (see
    :func:`run`)."""
    import signal

    from .report import prepare

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    prepare()
    gc.freeze()


def _drawing_workers() -> contextlib.AbstractContextManager[Any]:
    """Processes that draw the report's figures, one per core (up to the
    figures' share of two each), or a null context on one core, where
    this process draws them all.

    Forked, they start with what this process has loaded (numpy, hinfpi)
    and get ready to draw (matplotlib, fonts) while the catalogue is
    computed here; spawned ones paid 0.3 s more each for a fresh
    interpreter and its imports. This process then never imports
    matplotlib. The core's threads are not copied: each worker makes its
    own (see ``rust/pool.rs``)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if (cores or 1) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return contextlib.nullcontext()
    pool = ProcessPoolExecutor(
        min(cores or 2, 3),
        mp_context=multiprocessing.get_context("fork"),
        initializer=_ready_to_draw,
    )
    pool.submit(os.getpid)  # forks them now
    return pool


def _design(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .report import write_report

    _n(parser, args.n)
    if args.overshoot is not None and not args.overshoot >= 0:
        parser.error(f"--overshoot: must be >= 0 (%), got {args.overshoot}")
    fit = _fit(args.step_data, args) if args.step_data else None
    plant = _target(parser, args, fit)
    for p in members(plant):
        _sigma(args, p)
        check_w1(args.w1, p)
    out = _out(parser, args.out)
    bars: list[tqdm] = []

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(total=total, desc="candidates", file=sys.stderr, leave=False))
        bars[0].update(done - bars[0].n)

    with _drawing_workers() as pool:
        cat = catalogue(
            plant,
            settling_time=args.settling_time,
            sigma=args.sigma,
            overshoot=args.overshoot,
            zeta=args.zeta,
            n=args.n,
            w1=args.w1,
            placement=args.placement,
            progress=progress,
        )
        for bar in bars:
            bar.close()
        unit = args.time_unit
        files = write_report(cat, out, unit, fit=fit, executor=pool)
    if fit is not None:
        _print_fit(fit, args.step_data)
    print(f"{'family' if cat.family else 'plant':<8}{plant}")
    rule = cat.rule.split(":")[0]
    print(f"spec    sigma = {cat.sigma:.5g} ({rule})")
    if cat.placement_note():
        print(f"note    {cat.placement_note()}")
    measured = cat.measured
    print(
        f"{'':4}{'kp':>10}{'ki':>10}{'Kc':>9}{f'Ti [{unit}]':>10}{'J':>9}{'Ms':>7}{'PM':>7}"
        f"{'Ts meas':>9}{'overshoot':>10}" + ("  meets" if measured else "")
    )
    for c, rec in zip(cat.everything, cat.to_records(unit), strict=True):
        ts, ti = rec["settling_time"], rec[f"Ti_{unit}"]
        print(
            f"{rec['name']:<4}{rec['kp']:>10.4g}{rec['ki']:>10.4g}{rec['Kc']:>9.4g}"
            f"{(f'{ti:.4g}' if ti is not None else 'inf'):>10}{rec['J']:>9.4f}"
            f"{rec['Ms']:>7.3f}{rec['phase_margin_deg']:>7.1f}"
            f"{(f'{ts:.4g}' if ts is not None else 'inf'):>9}{rec['overshoot_pct']:>9.2f}%"
            + (("  yes" if c.meets else "  NO") if measured else "")
        )
    best = cat.best
    if measured:
        print(
            f"meets   {len(cat.meeting)} of {len(cat.candidates)} candidates "
            f"(the simulated reference step {cat.spec_words()})"
        )
        if not cat.best_meets:
            print("        none meets it: best is the least J of all")
    if cat.optimum_note:
        print(f"opt     {cat.optimum_note}")
    if cat.family is not None:
        print("        J is the worst plant's; Ts the slowest plant's")
        for c in cat.everything:
            if c.verification is not None:
                print(f"finer   {c.name}: {c.verification.summary()}")
    print(
        f"best    {best.name}: kp = {best.kp:.6g}, ki = {best.ki:.6g} (Kc = {best.kp:.6g}, "
        f"Ti = {best.pi.ti(unit):.5g} {unit}), J = {best.J:.6g}"
    )
    print(f"report  {files['report.html']}")
    return 0


def _region(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    plant = _plant(parser, args)
    sigma = _sigma(args, plant)
    best = max_decay(plant)
    reg = region(plant, sigma, zeta=args.zeta)
    print(f"plant      {plant}")
    print(f"sigma      {sigma:.6g}  (every root has Re s < -sigma)")
    if not best.attained:
        print(
            f"max decay  unbounded in the searched window: sigma* >= {best.sigma:.6g} at its "
            f"edge (kp = {best.kp:.6g}, ki = {best.ki:.6g}), no lower bound on the settling time"
        )
    elif best.sigma > 0:
        print(
            f"max decay  sigma* = {best.sigma:.6g} at kp = {best.kp:.6g}, ki = {best.ki:.6g}"
            f"  (the envelope rule's settling time ln(50)/sigma* = "
            f"{math.log(50.0) / best.sigma:.4g}; measured ones can be shorter)"
        )
    else:
        print(f"max decay  sigma* = {best.sigma:.6g}: no PI stabilises this plant")
    if reg.empty:
        print("region     empty: sigma exceeds what any PI can reach")
    else:
        kp0, kp1, ki0, ki1 = reg.bounds
        print(
            f"region     {len(reg.polygons)} cell(s), kp in [{kp0:.6g}, {kp1:.6g}], "
            f"ki in [{ki0:.6g}, {ki1:.6g}]"
        )
    return 0


def _batch(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    import csv
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from .batch import design_many, file_names, read_plants, summary

    _n(parser, args.n)
    if args.jobs < 0:
        parser.error(f"--jobs: must be >= 0, got {args.jobs}")
    named = read_plants(args.file)
    for name, plant in named:
        try:
            _sigma(args, plant)
            check_w1(args.w1, plant)
        except HinfpiError as exc:
            raise type(exc)(f"{exc} (plant {name!r})") from None
    out = _out(parser, args.out)
    names = [n for n, _ in named]
    jobs = args.jobs or os.cpu_count() or 1
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        cats = design_many(
            [p for _, p in named],
            executor=pool,
            settling_time=args.settling_time,
            sigma=args.sigma,
            zeta=args.zeta,
            n=args.n,
            w1=args.w1,
        )
    unit = args.time_unit
    rows = summary(names, cats, unit)
    with open(out / "summary.csv", "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    for stem, cat in zip(file_names(names), cats, strict=True):
        (out / f"{stem}.json").write_text(cat.to_json(unit), encoding="utf-8")
    for r in rows:
        ti = r[f"Ti_{unit}"]
        print(
            f"{r['plant']:<12} {r['best']:<4} kp = {r['kp']:<10.4g} ki = {r['ki']:<10.4g} "
            f"Ti = {(f'{ti:.4g}' if ti is not None else 'inf'):<8} {unit:<3} J = {r['J']:.4f}"
        )
    print(f"summary {out / 'summary.csv'}")
    return 0


def _explore(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    from .explorer import explore

    plant = _plant(parser, args)
    sigma = _sigma(args, plant)
    check_w1(args.w1, plant)
    explore(
        plant,
        sigma=sigma,
        zeta=args.zeta,
        w1=args.w1,
        out=_out(parser, args.out, keep=False),
        time_unit=args.time_unit,
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    sub = parser._subparsers._group_actions[0].choices[args.command]  # type: ignore[union-attr]
    try:
        run = {
            "design": _design,
            "identify": _identify,
            "region": _region,
            "batch": _batch,
            "explore": _explore,
        }
        return run[args.command](sub, args)
    except HinfpiError as exc:
        sub.error(str(exc))


def run() -> NoReturn:
    """The ``hinfpi`` program: :func:`main` on the process's arguments, then exit."""
    try:
        code = main()
    except KeyboardInterrupt:
        # One line, as for the other ways a run stops, not a traceback.
        print("hinfpi: interrupted", file=sys.stderr)
        sys.exit(130)
    # Exit without the final collection of every module's objects (about
    # 0.15 s once numpy, scipy and matplotlib are in): the OS takes them back.
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    run()
