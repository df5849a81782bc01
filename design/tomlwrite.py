"""A small TOML writer for the files the project generates (machine folders).

``tomllib`` reads TOML but does not write it. The files written here hold
only numbers, booleans, strings and flat lists of those, grouped in tables
(dotted names for nested ones), each value with an optional comment, so a
person can read what a number is and where it came from.

Floats are written with ``repr``: the shortest decimal that reads back as the
same double, so a value survives write and read bit for bit. :func:`render`
parses its own output again and refuses text that does not read back as the
data it was given.

Examples
--------
>>> text = render([Table(None, [Entry("name", "boom")]),
...                Table("cylinder", [Entry("stroke", 0.8, "[m]")])])
>>> print(text, end="")
name = "boom"
<BLANKLINE>
[cylinder]
stroke = 0.8  # [m]
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass, field

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


@dataclass(frozen=True)
class Entry:
    """One ``key = value  # comment`` line."""

    key: str
    value: object
    comment: str = ""


@dataclass(frozen=True)
class Table:
    """A ``[name]`` table (``None``: the top level, before any header)."""

    name: str | None
    entries: list[Entry] = field(default_factory=list)
    comment: str = ""       #: comment lines written above the header


def schema_tables(candidates: dict, keys, what: str, missing_hint: str) -> list[Table]:
    """The tables of a parameter file, in the schema's key order.

    ``candidates`` maps each dotted key (``"section.key"``) to ``(value,
    comment)``; ``keys`` are the schema's dotted keys. A schema key without a
    candidate raises RuntimeError naming ``what`` file and ``missing_hint``,
    so a key added to the schema cannot be silently left out of a written file.
    """
    keys = list(keys)
    unknown = [k for k in keys if k not in candidates]
    if unknown:
        raise RuntimeError(f"cannot fill {what} key(s) {', '.join(unknown)}: {missing_hint}")
    tables: dict[str, list[Entry]] = {}
    for dotted in keys:
        section, key = dotted.split(".")
        value, comment = candidates[dotted]
        tables.setdefault(section, []).append(Entry(key, value, comment))
    return [Table(section, entries) for section, entries in tables.items()]


def _key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"TOML value must be finite, got {value!r}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)   # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as TOML")


def _comment_lines(text: str) -> list[str]:
    return [("# " + line).rstrip() for line in text.splitlines()]


def _expected(tables: list[Table]) -> dict:
    data: dict = {}
    for table in tables:
        target = data
        if table.name is not None:
            for part in table.name.split("."):
                target = target.setdefault(part, {})
        for entry in table.entries:
            value = entry.value
            target[entry.key] = list(value) if isinstance(value, tuple) else value
    return data


def render(tables: list[Table], header: str = "") -> str:
    """The TOML text of ``tables`` (in order), with ``header`` as leading comment lines.

    Raises
    ------
    ValueError
        If the text does not parse back into exactly the given data (a
        duplicate key, a non-finite number, a table name that is not a
        dotted bare key).
    """
    lines = _comment_lines(header) if header else []
    for table in tables:
        if lines:
            lines.append("")
        lines += _comment_lines(table.comment) if table.comment else []
        if table.name is not None:
            if not all(_BARE_KEY.match(part) for part in table.name.split(".")):
                raise ValueError(f"table name must be dotted bare keys, got {table.name!r}")
            lines.append(f"[{table.name}]")
        for entry in table.entries:
            line = f"{_key(entry.key)} = {_value(entry.value)}"
            if entry.comment:
                line += "  # " + " ".join(entry.comment.split())
            lines.append(line)
    text = "\n".join(lines) + "\n"
    try:
        parsed = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"generated TOML does not parse ({exc})") from exc
    if parsed != _expected(tables):
        raise ValueError("generated TOML does not read back as the data it was written from")
    return text
