"""Argument checks shared by the envs, pushes, terrains and randomisation: one rule for all.

Numbers are real numbers (``int``, ``float``, ``np.integer``, ``np.floating``; not ``bool``,
``str`` or ``complex``), finite, and inside the stated bounds; flags are bools (``np.bool_``
too). A wrong type raises :class:`ArgumentTypeError` (a ``TypeError`` that is also a
``ValueError``, so callers catching either see it), a bad value ``ValueError``; every message
names the argument, the value it got and what is valid.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["ArgumentTypeError", "choice", "flag", "integer", "pair", "real"]


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type (both a ``TypeError`` and a ``ValueError``: the envs
    raised ``ValueError`` for these before, and callers may catch either)."""


def _is_real(value: Any) -> bool:
    # bool is an int subclass and np.bool_ is not a Number: both are excluded explicitly.
    return (isinstance(value, numbers.Real | np.integer | np.floating)
            and not isinstance(value, bool | np.bool_))


def _bounds_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is None and high is None:
        return "finite"
    if high is None:
        return f"{'>' if low_open else '>='} {low:g}"
    if low is None:
        return f"{'<' if high_open else '<='} {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def real(name: str, value: Any, *, low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False, none: bool = False) -> float | None:
    """``value`` as a float, checked to be a finite real number within the bounds (``low`` /
    ``high`` inclusive unless ``low_open`` / ``high_open``); ``none=True`` lets ``None``
    through."""
    if value is None and none:
        return None
    valid = _bounds_text(low, high, low_open, high_open)
    if not _is_real(value):
        raise ArgumentTypeError(
            f"{name} must be a real number{' or None' if none else ''} ({valid}), got "
            f"{value!r} of type {type(value).__name__}")
    x = float(value)
    if (not math.isfinite(x)
            or (low is not None and (x <= low if low_open else x < low))
            or (high is not None and (x >= high if high_open else x > high))):
        raise ValueError(f"{name} must be a finite number {valid}, got {value!r}")
    return x


def integer(name: str, value: Any, *, low: int | None = None, high: int | None = None,
            none: bool = False) -> int | None:
    """``value`` as an int (``int`` or ``np.integer``, not bool, not a float such as 2.5 or
    2.0), within ``[low, high]``."""
    if value is None and none:
        return None
    valid = _bounds_text(low, high, False, False)
    if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_):
        raise ArgumentTypeError(
            f"{name} must be an integer{' or None' if none else ''} ({valid}), got {value!r} "
            f"of type {type(value).__name__}")
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        raise ValueError(f"{name} must be an integer {valid}, got {value!r}")
    return n


def flag(name: str, value: Any, *, none: bool = False) -> bool | None:
    """``value`` as a bool: only ``True``/``False`` (or ``np.bool_``), never a string or a
    number whose truth would be guessed (``"False"`` is truthy)."""
    if value is None and none:
        return None
    if not isinstance(value, bool | np.bool_):
        choices = "True, False or None" if none else "True or False"
        raise ArgumentTypeError(
            f"{name} must be {choices}, got {value!r} of type {type(value).__name__}")
    return bool(value)


def pair(name: str, value: Any, *, low: float | None = None, high: float | None = None,
         low_open: bool = False, equal: bool = False,
         none: bool = False) -> tuple[float, float] | None:
    """``value`` as ``(low, high)``: two real numbers within the bounds with low < high
    (``equal=True``: low <= high)."""
    if value is None and none:
        return None
    order = "low <= high" if equal else "low < high"
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise ArgumentTypeError(
            f"{name} must be (low, high) with {order}{' or None' if none else ''}, got "
            f"{value!r} of type {type(value).__name__}")
    if len(value) != 2:
        raise ValueError(f"{name} must be (low, high) with {order}: two numbers, got "
                         f"{len(value)}: {value!r}")
    lo = real(f"{name}[0] (low)", value[0], low=low, high=high, low_open=low_open)
    hi = real(f"{name}[1] (high)", value[1], low=low, high=high, low_open=low_open)
    assert lo is not None and hi is not None
    if not (lo <= hi if equal else lo < hi):
        raise ValueError(f"{name} must be (low, high) with {order}, got {value!r}")
    return lo, hi


def choice(name: str, value: Any, choices: Sequence[Any]) -> Any:
    """``value`` if it is one of ``choices`` (compared only against values of a type in
    ``choices``: an array or a list never reaches ``==``)."""
    types = tuple({type(c) for c in choices})
    if not isinstance(value, types) or value not in choices:
        raise ValueError(f"unknown {name} {value!r}; valid choices: {list(choices)}")
    return value
