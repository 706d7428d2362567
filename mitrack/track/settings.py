"""Settings dataclasses whose fields carry their docs and bounds, and the one routine that
validates and reads them (:mod:`mitrack.track.config` uses it for :class:`TrackConfig`).

A field made by :func:`setting` holds in its metadata its ``doc`` (what it does, its unit),
its ``type`` (the default's) and its bounds (``minimum``, ``maximum``, ``above``: an exclusive
minimum; ``choices``); :func:`group` nests a settings table. :func:`check_settings` checks a
whole tree, :func:`read_table` reads a TOML table into one (unknown keys are errors), and
:func:`commented_toml` writes one as a commented example file.
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import field, fields, is_dataclass, replace

from ..io.toml import InputError

__all__ = ["setting", "group", "check_value", "check_settings", "read_table", "to_plain", "commented_toml"]


def setting(default, doc: str, *, minimum=None, maximum=None, above=None, choices=None):
    """A settings field: its default, its doc (what it does, its unit) and its bounds.

    The type is the default's (``bool``, ``int``, ``float``, ``str``, or ``tuple`` of
    ``str``); ``choices`` bound a string or each item of a tuple.
    """
    meta = {"doc": doc, "type": type(default), "minimum": minimum, "maximum": maximum, "above": above,
            "choices": choices}  # fmt: skip
    return field(default=default, metadata=meta)


def group(cls, doc: str):
    """A nested settings table (``[PARENT.NAME]`` in TOML) of type ``cls``."""
    return field(default_factory=cls, metadata={"doc": doc, "type": cls})


def check_value(value, meta, where: str):
    """``value`` checked against a field's metadata; returns it as stored (a TOML integer
    for a float setting becomes a float, a list for a tuple becomes a tuple).

    Raises :class:`InputError` ``WHERE: what is wrong``.
    """
    kind = meta["type"]
    if kind is bool and not isinstance(value, bool):
        raise InputError(f"{where}: expected true or false, got {value!r}")
    numeric = (int, float) if kind is float else int
    if kind in (int, float) and (isinstance(value, bool) or not isinstance(value, numeric)):
        raise InputError(f"{where}: expected {'a number' if kind is float else 'an integer'}, got {value!r}")
    if kind is str and not isinstance(value, str):
        raise InputError(f"{where}: expected a string, got {value!r}")
    if kind is tuple:
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise InputError(f"{where}: expected a list of names, got {value!r}")
        value = tuple(value)
    choices = meta["choices"]
    for v in value if kind is tuple else (value,) if kind is str else ():
        if choices is not None and v not in choices:
            raise InputError(f"{where}: {v!r} is not one of {', '.join(choices)}")
    if kind in (int, float):
        if kind is float:
            value = float(value)
        if meta["minimum"] is not None and not value >= meta["minimum"]:
            raise InputError(f"{where}: must be >= {meta['minimum']}, got {value}")
        if meta["above"] is not None and not value > meta["above"]:
            raise InputError(f"{where}: must be > {meta['above']}, got {value}")
        if meta["maximum"] is not None and not value <= meta["maximum"]:
            raise InputError(f"{where}: must be <= {meta['maximum']}, got {value}")
    return value


def check_settings(settings, where: str) -> None:
    """Validate a settings dataclass and its nested tables from their fields' metadata;
    errors name the dotted field (``WHERE.fine.iterations: ...``)."""
    for f in fields(settings):
        value = getattr(settings, f.name)
        kind = f.metadata["type"]
        if is_dataclass(kind):
            if not isinstance(value, kind):
                raise InputError(f"{where}.{f.name}: expected {kind.__name__}, got {value!r}")
            check_settings(value, f"{where}.{f.name}")
        else:
            check_value(value, f.metadata, f"{where}.{f.name}")


def read_table(cls, data, base, file: str, where: str, moved: dict | None = None):
    """``base`` (a ``cls``) with the keys of the TOML table ``data`` (at dotted ``where``)
    read into it, nested tables recursively; a key of ``moved`` raises its message (a key
    ``TABLE.KEY`` for a nested table's key), any other unknown key an "unknown key" error."""
    if not isinstance(data, dict):
        raise InputError(f"{file}: {where}: expected a table, got {data!r}")
    known = {f.name: f for f in fields(cls)}
    kw = {}
    for key, value in data.items():
        if key not in known:
            if moved and key in moved:
                raise InputError(f"{file}: {where}.{key}: {moved[key]}")
            raise InputError(f"{file}: {where}.{key}: unknown key (allowed: {', '.join(known)})")
        kind = known[key].metadata["type"]
        if is_dataclass(kind):
            inner = {k.partition(".")[2]: m for k, m in (moved or {}).items() if k.startswith(f"{key}.")}
            kw[key] = read_table(kind, value, getattr(base, key), file, f"{where}.{key}", inner)
        else:
            kw[key] = check_value(value, known[key].metadata, f"{file}: {where}.{key}")
    return replace(base, **kw)


def to_plain(x):
    """A settings dataclass as nested dicts, its tuples as lists (JSON-serialisable)."""
    if is_dataclass(x):
        return {f.name: to_plain(getattr(x, f.name)) for f in fields(x)}
    return list(x) if isinstance(x, tuple) else x


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(json.dumps(v) for v in value) + "]"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def commented_toml(settings, name: str, header=()) -> str:
    """TOML text of every setting of ``settings`` (table ``[name]``, nested tables
    ``[name.FIELD]``), each key after its doc as a comment, below the ``header`` lines."""
    lines = [*header]

    def table(settings, name: str) -> None:
        lines.append(f"[{name}]")
        nested = []
        for f in fields(settings):
            if is_dataclass(f.metadata["type"]):
                nested.append(f)
                continue
            lines.extend(
                textwrap.wrap(
                    f.metadata["doc"], 118, initial_indent="# ", subsequent_indent="# ", break_on_hyphens=False
                )
            )
            lines.append(f"{f.name} = {_toml(getattr(settings, f.name))}")
        for f in nested:
            lines.extend(["", f"# {f.metadata['doc']}"])
            table(getattr(settings, f.name), f"{name}.{f.name}")

    table(settings, name)
    return "\n".join(lines) + "\n"
