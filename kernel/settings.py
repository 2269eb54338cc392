"""A setting declared once: a dataclass field whose metadata carries its command-line
flag and help text (the application generates the flags from it), and the JSON form of
a settings dataclass (a process's configuration file), which round-trips exactly:
nested dataclasses, tuples, tuples of tuples and optional values come back as they went.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")
META = "cloverleaf.setting"


@dataclasses.dataclass(frozen=True)
class Flag:
    """How a setting appears on the command line (`flag`: None derives --field-name)."""

    help: str = ""
    flag: str | None = None
    metavar: str | None = None
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None
    parse: Callable[[str], Any] | None = None  # text -> value (default: the field's type)
    repeat: bool = False  # repeatable flag: each one adds an item to the tuple
    positional: bool = False
    hidden: bool = False  # not on the command line at all (set by a launcher or a file)


def setting(default: Any = dataclasses.MISSING, *, factory: Any = dataclasses.MISSING, **flag: Any) -> Any:
    """A dataclass field with its command-line form (see `Flag`)."""
    return dataclasses.field(default=default, default_factory=factory, metadata={META: Flag(**flag)})


def flag_of(f: dataclasses.Field[Any]) -> Flag | None:
    found = f.metadata.get(META)
    return found if isinstance(found, Flag) else None


def to_dict(obj: Any) -> dict[str, Any]:
    return dataclasses.asdict(obj)


def _decode(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, dict):
            raise ValueError(f"{where}: expected a table, got {value!r}")
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _decode(inner, value, where)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ValueError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_decode(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ValueError(f"{where}: expected {len(args)} items, got {value!r}")
        return tuple(_decode(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if tp is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if tp in (int, str, bool) and type(value) is tp:
        return value
    if tp is Any:
        return value
    raise ValueError(f"{where}: expected {getattr(tp, '__name__', tp)}, got {value!r}")


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """The dataclass `cls` from its `to_dict` form; missing keys take their defaults and
    an unknown key is an error (a misspelt setting must not pass unnoticed)."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{where or cls.__name__}: unknown setting(s) {', '.join(unknown)}")
    kw = {k: _decode(hints[k], v, f"{where}.{k}" if where else k) for k, v in data.items()}
    return cls(**kw)


def save(obj: Any, path: str | Path) -> Path:
    p = Path(path)
    p.write_text(json.dumps(to_dict(obj), indent=2) + "\n")
    return p


def load(cls: type[T], path: str | Path) -> T:
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not a JSON configuration: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{p}: a configuration is a JSON object")
    return from_dict(cls, data, str(p))
