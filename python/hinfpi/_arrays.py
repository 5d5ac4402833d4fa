"""Argument checks shared by the public functions: numbers and arrays in,
contiguous float64 arrays out, with errors that name the argument."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ArgumentError, ArgumentTypeError, ShapeError


def real_array(value: Any, name: str) -> NDArray[np.float64]:
    """`value` as a float64 array, refusing complex, text, object and bool
    input (as `real_number` refuses a bool: True is no gain)."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged sequences and the like
        raise ArgumentTypeError(f"{name}: not an array of numbers ({exc})") from None
    if arr.dtype.kind not in "iuf":
        raise ArgumentTypeError(f"{name}: must hold real numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def finite_array(value: Any, name: str) -> NDArray[np.float64]:
    arr = real_array(value, name)
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{name}: must be finite, got {arr[~np.isfinite(arr)].flat[0]}")
    return arr


#: Bytes per (kp, ki) pair that a call on many pairs holds at its peak:
#: both gains as contiguous float64 and the core's sorting of them into rows.
PAIR_BYTES = 48


def machine_memory() -> float:
    """The machine's physical memory in bytes (8 GiB where it cannot be read)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 8.0 * 2**30


def check_memory(need: float, what: str, advice: str, purpose: str = "") -> None:
    """Refuse work on kp, ki that needs more than half the machine's memory
    (``need`` bytes): past that an allocation fails or the process is
    killed. The message reads "kp, ki: <what> about <n> GB<purpose>, more
    than half this machine's memory (...); <advice>"."""
    have = machine_memory()
    if need > have / 2:
        raise ArgumentError(
            f"kp, ki: {what} about {need / 1e9:.3g} GB{purpose}, more than half this "
            f"machine's memory ({have / 1e9:.3g} GB); {advice}"
        )


def gain_pair(kp: Any, ki: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[int, ...]]:
    """Broadcast kp and ki; return them flat and contiguous, and the shape.
    Refused before any copy when the pairs would take more than half the
    machine's memory (40000 x 40000 broadcast views were expanded to 24 GB
    and the process was killed, hostile finding)."""
    try:
        shape = np.broadcast_shapes(np.shape(kp), np.shape(ki))
    except Exception:  # the checks below say what is wrong
        shape = None
    if shape is not None:
        n = math.prod(shape)
        check_memory(float(n) * PAIR_BYTES, f"{n} pairs need", "pass them in parts")
    p, i = finite_array(kp, "kp"), finite_array(ki, "ki")
    try:
        p, i = np.broadcast_arrays(p, i)
    except ValueError:
        raise ShapeError(f"kp, ki: shapes {p.shape} and {i.shape} do not broadcast") from None
    shape = p.shape
    return np.ascontiguousarray(p.ravel()), np.ascontiguousarray(i.ravel()), shape


def real_number(value: Any, name: str, *, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ArgumentTypeError(f"{name}: must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ArgumentError(f"{name}: must be finite, got {v}")
    if minimum is not None and v < minimum:
        raise ArgumentError(f"{name}: must be >= {minimum}, got {v}")
    return v


def integer(value: Any, name: str, *, minimum: int, maximum: int | None = None) -> int:
    """`value` as an int in ``[minimum, maximum]``, refusing floats and bools."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ArgumentTypeError(f"{name}: must be an integer, got {type(value).__name__}")
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ArgumentError(f"{name}: must be an integer {bound}, got {v}")
    return v


def interval(value: Any, name: str) -> tuple[float, float]:
    """A (lo, hi) pair with lo < hi, both finite."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name}: must be a (lo, hi) pair, got {value!r}") from None
    lo, hi = real_number(lo, f"{name}[0]"), real_number(hi, f"{name}[1]")
    if not lo < hi:
        raise ArgumentError(f"{name}: needs lo < hi, got ({lo}, {hi})")
    return lo, hi
