"""Strict JSON for every ``to_json``: JSON has no Infinity or NaN, so every
non-finite float becomes ``null``; numpy arrays and scalars become lists and
numbers, tuples become lists."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def jsonable(value: Any) -> Any:
    """`value` with numpy types unwrapped and non-finite floats as None.

    Parameters
    ----------
    value : Any
        Nested dicts, lists and tuples of numbers, strings, booleans, None,
        numpy arrays and numpy scalars.

    Returns
    -------
    Any
        The same structure built from JSON types only; ``inf``, ``-inf`` and
        ``nan`` are None (``null``).
    """
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`jsonable` (`value`), refusing anything non-standard.

    Parameters
    ----------
    value : Any
        See :func:`jsonable`.
    **kwargs
        Passed to ``json.dumps`` (``indent``, ...).

    Returns
    -------
    str
        Valid JSON (RFC 8259): non-finite floats are ``null``.
    """
    return json.dumps(jsonable(value), allow_nan=False, **kwargs)
