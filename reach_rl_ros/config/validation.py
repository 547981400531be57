"""Validators every config shares: each names the field it refuses and says why.

Public so that every component config (here and in other layers) checks values the same way
and with the same messages.
"""

from __future__ import annotations

import math
import numbers
import os
from typing import Any

import numpy as np


class ConfigError(ValueError):
    """A configuration value is out of range, of the wrong type, or unknown."""


def finite(name: str, value: float) -> None:
    if (not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_))
            or not math.isfinite(value)):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")


def in_range(name: str, value: float, low: float, high: float, *, low_open: bool = False,
              high_open: bool = False) -> None:
    finite(name, value)
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ConfigError(f"{name} must be in {lo}{low}, {high}{hi}, got {value!r}")


def positive_int(name: str, value: int, minimum: int = 1, maximum: int | None = None) -> None:
    """An integer >= ``minimum`` (and <= ``maximum`` when given)."""
    if (not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_))
            or value < minimum or (maximum is not None and value > maximum)):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ConfigError(f"{name} must be an integer {bound}, got {value!r}")


def each_in_range(name: str, values: tuple[float, ...], low: float, high: float) -> None:
    """Every item of an already checked vector within [low, high] (``name[i]`` in the error)."""
    for i, v in enumerate(values):
        in_range(f"{name}[{i}]", v, low, high)


def choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(choices)}; got {value!r}")


def vector(name: str, value: Any, length: int) -> tuple[float, ...]:
    try:
        items = tuple(float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a list of {length} numbers, got {value!r}") from exc
    if len(items) != length:
        raise ConfigError(f"{name} must have {length} values, got {len(items)}")
    for i, v in enumerate(items):
        finite(f"{name}[{i}]", v)
    return items


MAX_FILE_NAME_CHARS = 255


def plain_name_problem(name: object) -> str | None:
    """Why ``name`` is not a plain file name (None if it is one): a string, not empty, no path
    separators, not ``.``, no ``..``, no NUL, at most 255 characters."""
    if not isinstance(name, str):
        return f"must be a string, got {name!r}"
    if not name:
        return "must not be empty"
    if "/" in name or "\\" in name or (os.altsep and os.altsep in name):
        return f"must be a plain file name without path separators, got {name!r}"
    if name == "." or ".." in name:
        return f"must be a plain file name without '..', got {name!r}"
    if "\0" in name:
        return "must not contain NUL"
    if len(name) > MAX_FILE_NAME_CHARS:
        return f"must be at most {MAX_FILE_NAME_CHARS} characters long"
    return None


def file_name(name: str, value: Any) -> None:
    """A plain file name (inside a folder given elsewhere): see :func:`plain_name_problem`."""
    problem = plain_name_problem(value)
    if problem is not None:
        raise ConfigError(f"{name} {problem}")
