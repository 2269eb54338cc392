"""Strict reading of TOML tables: every value checked, every unknown key refused, and
each error naming the file, the field path and the problem."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the field and the problem."""


# Names that become file names and key-expression chunks (vehicle and target ids, mission
# names): no path separators, no wildcards, nothing a shell or Zenoh would read specially.
# \A...\Z, not ^...$: `$` also matches before a trailing newline ("uav1\n" would pass)
NAME_RE = re.compile(r"\A[A-Za-z0-9_-]{1,64}\Z")
NAME_RULE = "1-64 characters of [A-Za-z0-9_-]"




class Table:
    """A TOML table being read; remembers its path and which keys were used."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: {path or 'file'}: must be a table, got {type(data).__name__}")
        self.data, self.path, self.source = data, path, source
        self.used: set[str] = set()

    def _where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {self._where(key)}: {problem}")

    def num(self, key: str, default: float | None = None, check: Callable[[float], str | None] | None = None) -> float:
        self.used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "is required")
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {value!r}")
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value!r}")
        problem = check(float(value)) if check else None
        if problem:
            raise self.error(key, f"{problem}, got {value!r}")
        return float(value)

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        self.used.add(key)
        value = self.data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {value!r}")
        if not lo <= value <= hi:
            raise self.error(key, f"must be within [{lo}, {hi}], got {value!r}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        self.used.add(key)
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {value!r}")
        return value

    def text(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        self.used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "is required")
            return default
        value = self.data[key]
        if not isinstance(value, str) or not value:
            raise self.error(key, f"must be a non-empty string, got {value!r}")
        if not value.isprintable():  # NUL, control and bidirectional-override characters print as lies
            raise self.error(key, f"must be printable text, got {value!r}")
        if choices and value not in choices:
            raise self.error(key, f"must be one of {list(choices)}, got {value!r}")
        return value

    def name(self, key: str) -> str:
        """An identifier: a vehicle or target id (it names files and mesh keys)."""
        value = self.text(key)
        if not NAME_RE.match(value):
            raise self.error(key, f"must be {NAME_RULE}, got {value!r}")
        return value

    def points(self, key: str, at_least: int = 2, what: str = "[north_m, east_m]") -> list[tuple[float, float]] | None:
        """An array of at least `at_least` pairs, e.g. [north_m, east_m] (None if absent)."""
        self.used.add(key)
        if key not in self.data:
            return None
        value = self.data[key]
        ok = isinstance(value, list) and len(value) >= at_least and all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and math.isfinite(x) for x in p) for p in value)
        if not ok:
            raise self.error(key, f"must be an array of at least {'two' if at_least == 2 else at_least} {what} pairs, "
                                  f"got {value!r}")
        return [(float(p[0]), float(p[1])) for p in value]

    def table(self, key: str) -> Table:
        self.used.add(key)
        return Table(self.data.get(key, {}), self._where(key), self.source)

    def tables(self, key: str) -> list[Table]:
        self.used.add(key)
        items = self.data.get(key)
        if not isinstance(items, list) or not items:
            raise self.error(key, "must be a non-empty array of tables ([[" + key + "]])")
        return [Table(item, f"{self._where(key)}[{i}]", self.source) for i, item in enumerate(items)]

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise self.error(extra[0], f"unknown key (known here: {sorted(self.used)})")


def positive(v: float) -> str | None:
    return None if v > 0 else "must be > 0"


def non_negative(v: float) -> str | None:
    return None if v >= 0 else "must be >= 0"


def within(lo: float, hi: float) -> Callable[[float], str | None]:
    return lambda v: None if lo <= v <= hi else f"must be within [{lo:g}, {hi:g}]"
