"""Strict TOML input: errors that name the file and the field, unknown keys refused.

Every data file mitrack reads (bodies, scenes, stage plans, datasets) goes through
:func:`load_toml` and :class:`Table`, so that a typo is an error rather than a silently
ignored setting, and every message has the form ``FILE: FIELD: what is wrong``.
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any, Iterable


class InputError(ValueError):
    """Bad user input: a file, a field or a value. The CLI prints it and exits with 2."""


def scenes_dir() -> Path:
    """Folder of the shipped scene and body files, package data of :mod:`mitrack`
    (``MITRACK_SCENES`` overrides)."""
    env = os.environ.get("MITRACK_SCENES")
    if env:
        return Path(env)
    from importlib.resources import files

    return Path(str(files("mitrack") / "scenes"))


def resolve_path(path: str | os.PathLike, relative_to: str | os.PathLike | None = None) -> Path:
    """Resolve a path from a data file: absolute, relative to the file, or to ``scenes/``.

    ``scenes/...`` and bare names that exist under :func:`scenes_dir` are found there, so
    the shipped files work from any working directory.
    """
    p = Path(path)
    if p.is_absolute():
        return p
    candidates = []
    if relative_to is not None:
        candidates.append(Path(relative_to).parent / p)
    candidates.append(Path.cwd() / p)
    parts = p.parts
    if parts and parts[0] == "scenes":
        candidates.append(scenes_dir().joinpath(*parts[1:]))
    candidates.append(scenes_dir() / p)
    for c in candidates:
        if c.exists():
            return c
    return candidates[0] if relative_to is not None else Path.cwd() / p


def load_toml(path: str | os.PathLike) -> dict:
    """Read a TOML file; a missing or malformed file is an :class:`InputError`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML: {exc}") from None


class Table:
    """A TOML table read with a record of where it came from.

    Parameters
    ----------
    data : dict
        The parsed table.
    file : str or Path
        File it was read from (for messages).
    where : str
        Dotted field path of this table inside the file, e.g. ``segment[3]``.
    """

    def __init__(self, data: Any, file: str | os.PathLike, where: str = ""):
        if not isinstance(data, dict):
            raise InputError(f"{file}: {where or 'top level'}: expected a table, got {data!r}")
        self.data = data
        self.file = str(file)
        self.where = where

    def field(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def error(self, key: str | None, message: str) -> InputError:
        loc = self.field(key) if key else (self.where or "top level")
        return InputError(f"{self.file}: {loc}: {message}")

    def check_keys(self, allowed: Iterable[str], required: Iterable[str] = ()) -> None:
        allowed = list(allowed)
        for key in self.data:
            if key not in allowed:
                raise self.error(key, f"unknown key (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in self.data:
                raise self.error(key, "missing required key")

    def has(self, key: str) -> bool:
        return key in self.data

    def sub(self, key: str, required: bool = True) -> "Table":
        if key not in self.data:
            if required:
                raise self.error(key, "missing required table")
            return Table({}, self.file, self.field(key))
        return Table(self.data[key], self.file, self.field(key))

    def subs(self, key: str) -> list["Table"]:
        """An array of tables (``[[key]]``)."""
        items = self.data.get(key, [])
        if not isinstance(items, list):
            raise self.error(key, "expected an array of tables")
        return [Table(item, self.file, f"{self.field(key)}[{i}]") for i, item in enumerate(items)]

    def get(self, key: str, default: Any = None) -> Any:
        return self.data.get(key, default)

    def str(self, key: str, default: str | None = None, choices: Iterable[str] | None = None):
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return default
        value = self.data[key]
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"{value!r} is not one of {', '.join(choices)}")
        return value

    def num(
        self,
        key: str,
        default: float | None = None,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> float:
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return float(default)
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be positive, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum}, got {value!r}")
        return value

    def int(self, key: str, default: int | None = None, minimum: int | None = None) -> int:
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return int(default)
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value!r}")
        return value

    def bool(self, key: str, default: bool | None = None) -> bool:
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def vec(self, key: str, n: int | None = None, default=None, positive: bool = False):
        """A flat list of numbers (length n when given) as a tuple of floats."""
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return tuple(float(v) for v in default)
        value = self.data[key]
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise self.error(key, f"expected a list of numbers, got {value!r}")
        if n is not None and len(value) != n:
            raise self.error(key, f"expected {n} numbers, got {len(value)}")
        out = tuple(float(v) for v in value)
        if not all(math.isfinite(v) for v in out):
            raise self.error(key, f"values must be finite, got {value!r}")
        if positive and any(v <= 0 for v in out):
            raise self.error(key, f"values must be positive, got {value!r}")
        return out

    def matrix(self, key: str, rows: int, cols: int):
        value = self.data.get(key)
        if value is None:
            raise self.error(key, "missing required key")
        if (
            not isinstance(value, list)
            or len(value) != rows
            or not all(isinstance(r, list) and len(r) == cols for r in value)
        ):
            raise self.error(key, f"expected a {rows}x{cols} matrix (list of lists)")
        try:
            out = [[float(v) for v in r] for r in value]
        except (TypeError, ValueError):
            raise self.error(key, "matrix entries must be numbers") from None
        return out
