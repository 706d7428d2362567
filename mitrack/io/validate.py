"""The one place where numbers read from files are checked.

Every reader of user files (TOML tables through :class:`mitrack.io.toml.Table`, CSV tables
through :func:`mitrack.io.files.read_table_csv` and their callers, camera files, DLT
coefficient lines) turns a value into a number with these functions, so that every file
format refuses the same things with the same words: a boolean or a string where a number
belongs (TOML never coerces ``"1.5"``), a text that is not a number (CSV), NaN or infinity,
and a value outside its range. Each error is an :class:`~mitrack.io.toml.InputError` whose
text starts with ``where`` (the caller's ``FILE: FIELD`` or ``FILE: row N: COLUMN``) and
ends with the value as read.
"""

from __future__ import annotations

import math
from typing import Any

from .errors import InputError


def _check_range(value: float, where: str, shown: Any, minimum=None, maximum=None, positive=False) -> None:
    if positive and value <= 0:
        raise InputError(f"{where}: must be positive, got {shown!r}")
    if minimum is not None and value < minimum:
        raise InputError(f"{where}: must be >= {minimum}, got {shown!r}")
    if maximum is not None and value > maximum:
        raise InputError(f"{where}: must be <= {maximum}, got {shown!r}")


def number(value: Any, where: str, minimum: float | None = None, maximum: float | None = None,
           positive: bool = False) -> float:  # fmt: skip
    """A parsed value (TOML, JSON, OpenCV node) that must be a finite real number.

    Parameters
    ----------
    value : object
        As the parser produced it; ``int`` and ``float`` are accepted, ``bool`` and ``str``
        are not (no silent coercion).
    where : str
        ``FILE: FIELD`` prefix of the error message.
    minimum, maximum : float, optional
        Inclusive bounds.
    positive : bool
        Require ``value > 0``.

    Returns
    -------
    float
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: expected a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise InputError(f"{where}: must be a finite number, got {value!r}")
    _check_range(out, where, value, minimum, maximum, positive)
    return out


def integer(value: Any, where: str, minimum: int | None = None, maximum: int | None = None) -> int:
    """A parsed value that must be an integer (``bool`` and ``1.0`` refused)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{where}: expected an integer, got {value!r}")
    _check_range(value, where, value, minimum, maximum)
    return int(value)


def numbers(value: Any, where: str, n: int | None = None, positive: bool = False) -> tuple[float, ...]:
    """A flat list of finite numbers (length ``n`` when given)."""
    if not isinstance(value, list):
        raise InputError(f"{where}: expected a list of numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise InputError(f"{where}: expected {n} numbers, got {len(value)}: {value!r}")
    return tuple(number(v, f"{where}[{i}]", positive=positive) for i, v in enumerate(value))


def matrix(value: Any, where: str, rows: int, cols: int) -> list[list[float]]:
    """A ``rows`` x ``cols`` list of lists of finite numbers."""
    if value is None:
        raise InputError(f"{where}: missing required key")
    if (
        not isinstance(value, list)
        or len(value) != rows
        or not all(isinstance(r, list) and len(r) == cols for r in value)
    ):
        raise InputError(f"{where}: expected a {rows}x{cols} matrix (list of lists), got {value!r}")
    return [[number(v, f"{where}[{i}][{j}]") for j, v in enumerate(r)] for i, r in enumerate(value)]


def parse_number(text: Any, where: str, minimum: float | None = None, maximum: float | None = None,
                 positive: bool = False) -> float:  # fmt: skip
    """A number written as text (a CSV cell, a DLT coefficient): finite, in range.

    ``nan``, ``inf``, an empty cell and anything ``float()`` refuses are errors naming
    ``where`` and the text as read.
    """
    try:
        out = float(text.strip()) if isinstance(text, str) else math.nan
    except ValueError:
        raise InputError(f"{where}: expected a number, got {text!r}") from None
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{where}: expected a number, got an empty cell")
    if not math.isfinite(out):
        raise InputError(f"{where}: must be a finite number, got {text!r}")
    _check_range(out, where, text, minimum, maximum, positive)
    return out


def parse_integer(text: Any, where: str, minimum: int | None = None) -> int:
    """An integer written as text (a CSV ``frame`` cell); ``1.0`` and ``1e3`` are refused."""
    s = text.strip() if isinstance(text, str) else ""
    try:
        out = int(s)
    except ValueError:
        raise InputError(f"{where}: expected an integer, got {text!r}" if s else
                         f"{where}: expected an integer, got an empty cell") from None  # fmt: skip
    _check_range(out, where, text, minimum)
    return out
