"""Strict TOML input: errors that name the file and the field, unknown keys refused.

Every data file mitrack reads (bodies, scenes, stage plans, datasets) goes through
:func:`load_toml` and :class:`Table`, so that a typo is an error rather than a silently
ignored setting, and every message has the form ``FILE: FIELD: what is wrong``.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any, Iterable

from . import validate
from .errors import InputError


def scenes_dir() -> Path:
    """Folder of the shipped scene and body files, package data of :mod:`mitrack`
    (``MITRACK_SCENES`` overrides)."""
    env = os.environ.get("MITRACK_SCENES")
    if env:
        return Path(env)
    from importlib.resources import files

    return Path(str(files("mitrack") / "scenes"))


def resolve_path(path: str | os.PathLike, relative_to: str | os.PathLike | None = None) -> Path:
    """Resolve a path named by a data file or on the command line.

    Parameters
    ----------
    path : str or Path
        Absolute; ``scenes/...`` for the files shipped with mitrack (package data under
        :func:`scenes_dir`, whatever the working directory holds; ``./scenes/...`` is a
        folder of one's own); any other relative path is relative to the folder of
        ``relative_to``.
    relative_to : str or Path, optional
        The file that names ``path`` (e.g. a ``dataset.toml``). None: a command-line path,
        relative to the working directory.

    Returns
    -------
    Path
        The path (not checked to exist: the reader reports a missing file).
    """
    p = Path(path)
    if p.is_absolute():
        return p
    parts = p.parts
    if parts and parts[0] == "scenes" and not str(path).startswith(("./", ".\\")):
        return scenes_dir().joinpath(*parts[1:])
    out = Path(relative_to).parent / p if relative_to is not None else p
    if not out.is_absolute() and out.parts and out.parts[0] == "scenes":
        # a folder of one's own called scenes/: made absolute, so that no later reading of
        # this path takes it for the shipped scenes
        out = Path.cwd() / out
    return out


def portable_path(path: str | os.PathLike, root: str | os.PathLike) -> str:
    """How a dataset refers to a file: ``scenes/...`` for shipped files, relative inside
    the dataset folder, absolute otherwise (all readable by :func:`resolve_path`)."""
    path = Path(path).resolve()
    for base, prefix in ((Path(root).resolve(), ""), (scenes_dir().resolve(), "scenes/")):
        try:
            rel = prefix + path.relative_to(base).as_posix()
        except ValueError:
            continue
        # a folder called scenes/ inside the dataset must not read as the shipped scenes
        return "./" + rel if not prefix and rel.split("/", 1)[0] == "scenes" else rel
    return str(path)


def _is_under(path: Path, folder: Path) -> bool:
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except OSError:
        return False


def load_toml(path: str | os.PathLike) -> dict:
    """Read a TOML file; a missing or malformed file is an :class:`InputError`."""
    path = Path(path)
    if not path.is_file():
        hint = ""
        if _is_under(path, scenes_dir()):
            hint = (" (scenes/... names the files shipped with mitrack; write ./scenes/... "
                    "for a folder of your own)")  # fmt: skip
        raise InputError(f"{path}: file does not exist{hint}")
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

    def loc(self, key: str | None) -> str:
        """``FILE: FIELD``, the start of every message about ``key``."""
        return f"{self.file}: {self.field(key) if key else (self.where or 'top level')}"

    def error(self, key: str | None, message: str) -> InputError:
        return InputError(f"{self.loc(key)}: {message}")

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
        """A finite number (an integer or a float; booleans and strings refused), in range."""
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return float(default)
        return validate.number(self.data[key], self.loc(key), minimum, maximum, positive)

    def int(self, key: str, default: int | None = None, minimum: int | None = None) -> int:
        """An integer (booleans and floats refused), at least ``minimum``."""
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return int(default)
        return validate.integer(self.data[key], self.loc(key), minimum)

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
        """A flat list of finite numbers (length n when given) as a tuple of floats."""
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return tuple(float(v) for v in default)
        return validate.numbers(self.data[key], self.loc(key), n, positive)

    def matrix(self, key: str, rows: int, cols: int):
        """A ``rows`` x ``cols`` matrix (list of lists) of finite numbers."""
        return validate.matrix(self.data.get(key), self.loc(key), rows, cols)
