"""Argument checks: one rule each, in the words every refusal of that rule uses.

At the bottom of the package (it imports nothing of the project), so that every layer checks
its arguments by these rules. Each returns the value it accepted, converted where it says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np


def check_number(name: str, value: float) -> float:
    """``value`` as a float, or TypeError (not a number) / ValueError (NaN, inf) naming it.

    Python and numpy integers and floats are accepted alike; bools are not numbers here.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value}")
    return v


def check_int(
    name: str,
    value: object,
    low: int,
    high: int | None = None,
    *,
    error: type[Exception] | None = None,
) -> int:
    """``value`` as an int in [low, high] (``high`` None: no upper bound; numpy integers
    accepted, bools not). Otherwise TypeError (not an int) or ValueError (out of range), or
    with ``error`` that class for both, with one message (a CLI's one-line refusal)."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        number = int(value)
        if number >= low and (high is None or number <= high):
            return number
    elif error is None:
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if error is not None:
        what = (
            f"an integer in [{low}, {high}]"
            if high is not None
            else {0: "a non-negative integer", 1: "a positive integer"}.get(
                low, f"an integer >= {low}"
            )
        )
        raise error(f"{name} must be {what}, got {value!r}")
    bound = f"[{low}, {high}]" if high is not None else f"[{low}, inf)"
    raise ValueError(f"{name} must be in {bound}, got {value}")


def check_range(name: str, value: Any, low: float, high: float, unit: str = "") -> float:
    """``value`` as a float inside [low, high] (:func:`check_number`'s types), or
    TypeError/ValueError naming ``name``."""
    v = check_number(name, value)
    if not low <= v <= high:
        suffix = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be in [{low}, {high}]{suffix}, got {value}")
    return v


def check_positive(name: str, value: Any, high: float, unit: str = "") -> float:
    """``value`` as a float in (0, high] (:func:`check_number`'s types), or TypeError/ValueError
    naming ``name``; a whole ``high`` is written as an integer (``(0, 3] rad/s``)."""
    v = check_number(name, value)
    if not 0.0 < v <= high:
        bound = int(high) if float(high).is_integer() else high
        suffix = f" {unit}" if unit else ""
        raise ValueError(f"{name} must be in (0, {bound}]{suffix}, got {value}")
    return v


def check_plain_number(name: str, value: Any, low: float, high: float) -> float:
    """``value`` in [low, high], a Python int or float only (a numpy scalar is refused): the
    rule of a configuration recorded as JSON as it was given. TypeError or ValueError naming
    ``name``; NaN and inf are out of range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{name} must be in [{low}, {high}], got {value}")
    return float(value)


def check_plain_pair(
    name: str, value: tuple[float, float], low: float, high: float
) -> tuple[float, float]:
    """``value`` as a (min, max) pair with ``low <= min <= max <= high``, Python numbers only
    (:func:`check_plain_number`'s rule); TypeError or ValueError naming ``name``."""
    if len(value) != 2 or not all(isinstance(v, (int, float)) for v in value):
        raise TypeError(f"{name} must be a (min, max) pair of numbers, got {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi)) or not low <= lo <= hi <= high:
        raise ValueError(f"{name} must satisfy {low} <= min <= max <= {high}, got {value!r}")
    return lo, hi


def check_seconds(name: str, value: Any, error: Callable[[str], Exception] = ValueError) -> float:
    """``value`` as a float of seconds, finite and >= 0, or ``error`` naming ``name``."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise error(f"{name} must be a finite number of seconds >= 0, got {value!r}")
    return float(value)


def check_image_size(name: str, size: object) -> tuple[int, int]:
    """A (height, width) pair of ints in [8, 2048], or ValueError naming ``name``."""
    if (
        isinstance(size, (tuple, list))
        and len(size) == 2
        and all(
            isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 8 <= v <= 2048
            for v in size
        )
    ):
        return (int(size[0]), int(size[1]))
    raise ValueError(f"{name} must be two ints (height, width) in [8, 2048], got {size!r}")
