"""Reading TOML tables with messages that name the file, the key, the expectation and the value."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from tentacle_sim.errors import InputError

__all__ = ["read_toml", "read_toml_file", "TableReader", "dumps_toml", "MAX_FILE_BYTES"]

MAX_FILE_BYTES = 16 * 1024 * 1024
"""Largest input file read [bytes]: a design or scenario is a few kB; this stops /dev/zero and friends."""


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file; a missing, oversized or malformed file raises `InputError`."""
    return read_toml_file(path)[0]


def read_toml_file(path: str | Path, what: str = "TOML file") -> tuple[dict, bytes]:
    """Parse a TOML file and return (table, the file's bytes); every failure is an `InputError`.

    Only regular files are read (a FIFO or a device would block or never end), at most
    `MAX_FILE_BYTES`; a UTF-8 byte-order mark is allowed; nesting too deep for the parser is refused.
    """
    import os
    import stat

    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(path, "<file>", f"an existing {what}", "<no such file>") from None
    except OSError as exc:
        raise InputError(path, "<file>", f"a readable {what}", f"<{exc.strerror}>") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(path, "<file>", f"a {what}, not a folder", "<a folder>")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(path, "<file>", f"a regular {what}", "<a device, pipe or socket>")
    if info.st_size > MAX_FILE_BYTES:
        raise InputError(path, "<file>", f"a {what} of at most {MAX_FILE_BYTES // 2**20} MiB", f"<{info.st_size} bytes>")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(path, "<file>", f"a readable {what}", f"<{exc.strerror}>") from None
    if len(data) > MAX_FILE_BYTES:
        raise InputError(path, "<file>", f"a {what} of at most {MAX_FILE_BYTES // 2**20} MiB", "<more>")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(path, "<file>", "a UTF-8 text file", "<undecodable bytes>") from None
    try:
        return tomllib.loads(text), data
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, "<syntax>", "valid TOML", f"<{exc}>") from None
    except RecursionError:
        raise InputError(path, "<syntax>", "TOML nested to a sane depth", "<nesting too deep to parse>") from None


_INNER_ARRAY = re.compile(r"\[\n((?:[ ]*[^\[\]\n]+,\n)+)[ ]*\]")


def dumps_toml(table: dict) -> str:
    """`table` as TOML text (tomli_w), with every innermost array on one line: ``[t, x, y, z]``."""
    import tomli_w

    def one_line(match: re.Match) -> str:
        return "[" + ", ".join(item.strip().rstrip(",") for item in match.group(1).splitlines()) + "]"

    return _INNER_ARRAY.sub(one_line, tomli_w.dumps(table))


class TableReader:
    """Typed access to one TOML table; every failure is an `InputError` with a dotted key.

    Args:
        table: The parsed table.
        source: File name (or other origin) for messages.
        prefix: Dotted key of this table inside the file (``"segment[1]"``), or ``""``.
    """

    def __init__(self, table: Any, source: str, prefix: str = ""):
        if not isinstance(table, dict):
            raise InputError(source, prefix or "<root>", "a table", table)
        self.table = table
        self.source = str(source)
        self.prefix = prefix

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str, found: object) -> InputError:
        return InputError(self.source, self.key(name), expected, found)

    def check_keys(self, allowed: tuple[str, ...] | list[str]) -> None:
        """Reject keys outside `allowed`, naming the valid ones."""
        for name in self.table:
            if name not in allowed:
                raise self.error(name, "one of the keys " + ", ".join(allowed), "<unknown key>")

    def has(self, name: str) -> bool:
        return name in self.table

    def raw(self, name: str, default: Any = ...) -> Any:
        if name not in self.table:
            if default is ...:
                raise self.error(name, "a value", "<missing key>")
            return default
        return self.table[name]

    def sub(self, name: str, default: Any = ...) -> "TableReader | None":
        value = self.raw(name, default)
        if value is None:
            return None
        return TableReader(value, self.source, self.key(name))

    def string(self, name: str, default: Any = ...) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise self.error(name, "a string", value)
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, "true or false", value)
        return value

    def integer(self, name: str, default: Any = ..., *, minimum: int | None = None) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, "an integer", value)
        if minimum is not None and value < minimum:
            raise self.error(name, f"an integer >= {minimum}", value)
        return value

    def number(
        self,
        name: str,
        default: Any = ...,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        unit: str = "",
    ) -> float:
        value = self.raw(name, default)
        return check_number(value, self.source, self.key(name), positive=positive,
                            nonnegative=nonnegative, unit=unit)

    def vector(self, name: str, length: int = 3, default: Any = ..., *, nonzero: bool = False,
               unit: str = "") -> np.ndarray:
        value = self.raw(name, default)
        return check_vector(value, self.source, self.key(name), length, nonzero=nonzero, unit=unit)

    def tables(self, name: str) -> list["TableReader"]:
        """An array of tables (``[[name]]``); missing means empty."""
        value = self.raw(name, [])
        if isinstance(value, dict):
            value = [value]
        if not isinstance(value, list):
            raise self.error(name, "an array of tables", value)
        return [TableReader(item, self.source, f"{self.key(name)}[{i}]") for i, item in enumerate(value)]


def _unit_text(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def check_number(value: Any, source: str, key: str, *, positive: bool = False,
                 nonnegative: bool = False, unit: str = "") -> float:
    """`value` as a finite float, else `InputError`."""
    kind = "a positive number" if positive else "a non-negative number" if nonnegative else "a number"
    kind += _unit_text(unit)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, key, kind, value)
    try:
        value = float(value)
    except OverflowError:  # an integer literal beyond the float range
        raise InputError(source, key, kind, f"<an integer of {len(str(abs(value)))} digits>") from None
    if not math.isfinite(value) or (positive and value <= 0) or (nonnegative and value < 0):
        raise InputError(source, key, kind, value)
    return value


def check_vector(value: Any, source: str, key: str, length: int = 3, *, nonzero: bool = False,
                 unit: str = "") -> np.ndarray:
    """`value` as a finite float array of `length`, else `InputError`."""
    kind = f"a list of {length} finite numbers" + (" (not all zero)" if nonzero else "") + _unit_text(unit)
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise InputError(source, key, kind, value)
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
        raise InputError(source, key, kind, value)
    try:
        out = np.asarray(value, dtype=float)
    except OverflowError:
        raise InputError(source, key, kind, "<an integer beyond the float range>") from None
    if not np.all(np.isfinite(out)) or (nonzero and not np.any(out)):
        raise InputError(source, key, kind, value)
    return out
