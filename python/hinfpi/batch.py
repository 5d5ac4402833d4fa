"""Designs for many plants at once: a model family over operating points or
uncertain parameters, serially or on any ``concurrent.futures.Executor``."""

from __future__ import annotations

import csv
import functools
import json
import math
import re
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from .catalogue import Catalogue, catalogue
from .checks import check_executor
from .controller import TimeUnit
from .errors import ArgumentError, ArgumentTypeError, HinfpiError
from .family import Family
from .plant import Plant

__all__ = ["design_many", "read_plants", "summary", "file_names"]

#: Longest file stem :func:`file_names` gives.
MAX_STEM = 100


def design_many(
    plants: Iterable[Plant | Family], *, executor: Executor | None = None, **kwargs: Any
) -> list[Catalogue]:
    """:func:`hinfpi.catalogue` for each plant, in order.

    Parameters
    ----------
    plants : iterable of Plant or Family
        A :class:`~hinfpi.Family` is one design (one controller for all its
        members), and travels to the executor whole.
    executor : concurrent.futures.Executor, optional
        Where to run the designs: a ``ProcessPoolExecutor`` (by any start
        method: a forked worker makes its own core thread pool), a
        ``ThreadPoolExecutor`` (the core releases the interpreter), or a Dask
        client's ``get_executor()``. None runs
        them here, one after the other.
    **kwargs
        Passed to :func:`hinfpi.catalogue` (settling_time, sigma, zeta, n, w1,
        placement, optimum).
    """
    plants = list(plants)
    for k, p in enumerate(plants):
        if not isinstance(p, (Plant, Family)):
            raise ArgumentTypeError(
                f"plants[{k}]: must be a hinfpi.Plant or Family, got {type(p).__name__}"
            )
    executor = check_executor(executor)
    design = functools.partial(catalogue, **kwargs)
    if executor is None:
        return [design(p) for p in plants]
    return list(executor.map(design, plants))


def _coefficients(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in str(text).replace(",", " ").split()]
    except ValueError:
        raise ArgumentError(f"{what}: not a list of numbers: {text!r}") from None


def _number(value: Any, what: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{what}: not a number: {value!r}") from None


def read_plants(path: str | Path) -> list[tuple[str, Plant]]:
    """Named plants from a CSV or JSON file.

    CSV: a header with ``name,num,den,delay``; ``num`` and ``den`` hold
    coefficients separated by spaces, highest power first. JSON: a list of
    objects with the same keys (``num`` and ``den`` as lists). ``name`` and
    ``delay`` may be left out.
    """
    path = Path(path)
    if not path.is_file():
        if path.is_dir():
            raise ArgumentError(f"file: {str(path)!r} is a folder, not a file")
        raise ArgumentError(f"file: no such file {str(path)!r}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ArgumentError(f"file: {str(path)!r} is not UTF-8 text ({exc.reason})") from None
    if path.suffix.lower() == ".json":
        try:
            rows = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ArgumentError(f"file: not valid JSON ({exc})") from None
        if not isinstance(rows, list):
            raise ArgumentError("file: the JSON must be a list of plants")
    else:
        rows = list(csv.DictReader(text.splitlines()))
    plants = []
    for k, row in enumerate(rows):
        if not isinstance(row, dict) or "num" not in row or "den" not in row:
            raise ArgumentError(f"file: plant {k + 1} needs 'num' and 'den'")
        where = f"file: plant {k + 1}"
        num, den = (
            row[key] if isinstance(row[key], list) else _coefficients(row[key], f"{where}: {key}")
            for key in ("num", "den")
        )
        delay = _number(row.get("delay") or 0.0, f"{where}: delay")
        try:
            plant = Plant(num, den, delay)
        except HinfpiError as exc:
            raise type(exc)(f"{where}: {exc}") from None
        plants.append((str(row.get("name") or f"P{k + 1}"), plant))
    if not plants:
        raise ArgumentError("file: holds no plants")
    return plants


def file_names(names: Sequence[str]) -> list[str]:
    """Safe and distinct file stems for the plants' names, in order.

    A name is a label, not a path: every run of characters other than
    letters, digits, ``_``, ``.`` and ``-`` (path separators among them)
    becomes ``-``; leading dots and dashes (``..``, hidden files, options) and
    trailing dots are dropped, the stem is cut to :data:`MAX_STEM` characters,
    and an empty one becomes ``plant``. Stems that then clash, ignoring case
    (case-insensitive file systems), get ``-2``, ``-3``, ... in order.

    Parameters
    ----------
    names : sequence of str

    Returns
    -------
    list of str
        One stem per name, none equal to another up to case.
    """
    stems: list[str] = []
    taken: set[str] = set()
    for name in names:
        stem = re.sub(r"[^\w.-]+", "-", str(name)).lstrip(".-")[:MAX_STEM].rstrip(".")
        stem = stem or "plant"
        unique, k = stem, 1
        while unique.lower() in taken:
            k += 1
            unique = f"{stem}-{k}"
        taken.add(unique.lower())
        stems.append(unique)
    return stems


def summary(
    names: list[str], cats: list[Catalogue], time_unit: TimeUnit = "s"
) -> list[dict[str, Any]]:
    """One row per plant: the best candidate (parallel and ideal form, Ti in
    ``time_unit``) and the optimum; the same columns in every row (None where
    a plant has no optimum)."""
    rows = []
    for name, cat in zip(names, cats, strict=True):
        best, opt = cat.best, cat.optimum
        ti = best.pi.ti(time_unit)
        rows.append(
            {
                "plant": name,
                "sigma": cat.sigma,
                "best": best.name,
                "kp": best.kp,
                "ki": best.ki,
                "Kc": best.pi.Kc,
                f"Ti_{time_unit}": ti if math.isfinite(ti) else None,
                "J": best.J,
                "settling_time": best.settling_time,
                "opt_kp": None if opt is None else opt.kp,
                "opt_ki": None if opt is None else opt.ki,
                "opt_J": None if opt is None else opt.J,
            }
        )
    return rows
