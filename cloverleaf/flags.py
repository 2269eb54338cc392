"""Command-line flags generated from settings dataclasses (`kernel.settings.setting`), and
the settings object built back from the parsed flags: a setting is declared once.

Generated flags have no argparse default, so a process started with `--config FILE`
takes every setting from the file (or the dataclass default) and exactly the flags given
override it.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from cloverleaf.kernel.settings import flag_of

T = TypeVar("T")


class LazyChoices:
    """Choices found when first asked for (e.g. the coordination schemes, which import
    the models): building the parser, and `cloverleaf --help`, import nothing. Give the
    flag a metavar, or argparse asks at once."""

    def __init__(self, find: Callable[[], tuple[str, ...]]) -> None:
        self._find = find
        self._found: tuple[str, ...] | None = None

    def _all(self) -> tuple[str, ...]:
        if self._found is None:
            self._found = self._find()
        return self._found

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())

    def __contains__(self, value: object) -> bool:
        return value in self._all()

    def __len__(self) -> int:
        return len(self._all())


def _dest(prefix: str, name: str) -> str:
    return f"{prefix}{name}"


def _scalar(tp: Any) -> Any:
    """The type a flag's text converts to (X for `X | None`)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        (tp,) = [a for a in typing.get_args(tp) if a is not type(None)]
    return tp


def add_settings(parser: Any, cls: type[Any], prefix: str = "", *, title: str | None = None,
                 groups: dict[str, str] | None = None) -> None:
    """Add a flag for every setting of `cls` (nested settings dataclasses: theirs too, in
    an argument group titled by `groups[field name]` where given)."""
    hints = typing.get_type_hints(cls)
    target = parser.add_argument_group(title) if title else parser
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            add_settings(parser, tp, f"{prefix}{f.name}__", title=(groups or {}).get(f.name), groups=groups)
            continue
        fl = flag_of(f)
        if fl is None or fl.hidden:
            continue
        kw: dict[str, Any] = {"help": fl.help or None, "default": argparse.SUPPRESS}
        if fl.metavar or not (fl.positional or isinstance(fl.choices, tuple)):  # fixed choices show as {a,b}
            kw["metavar"] = fl.metavar or f.name.upper()
        if callable(fl.choices):
            kw["choices"] = LazyChoices(fl.choices)
            kw.setdefault("metavar", f.name.upper())
            kw["help"] = f"{fl.help} (%(choices)s)"
        elif fl.choices is not None:
            kw["choices"] = fl.choices
        if fl.positional:
            target.add_argument(_dest(prefix, f.name), nargs="?", **kw)
            continue
        flag = fl.flag or "--" + f.name.replace("_", "-")
        item = typing.get_args(tp)[0] if fl.repeat else _scalar(tp)
        if item is bool and not fl.parse:
            kw["action"] = "store_true"
            kw.pop("metavar", None)
        else:
            kw["type"] = fl.parse or item
            if fl.repeat:
                kw["action"] = "append"
        target.add_argument(flag, dest=_dest(prefix, f.name), **kw)


def overrides(cls: type[T], args: argparse.Namespace, base: T | None = None, prefix: str = "") -> T:
    """`base` (default: the dataclass's defaults, which must then cover every field not
    given) with every setting given on the command line replaced."""
    hints = typing.get_type_hints(cls)
    given: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        tp = hints[f.name]
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            inner = getattr(base, f.name) if base is not None else None
            given[f.name] = overrides(tp, args, inner, f"{prefix}{f.name}__")
        elif hasattr(args, _dest(prefix, f.name)):
            value = getattr(args, _dest(prefix, f.name))
            fl = flag_of(f)
            given[f.name] = tuple(value) if fl is not None and fl.repeat else value
    if base is None:
        return cls(**given)
    return dataclasses.replace(base, **given)  # type: ignore[type-var]


def settings_from_args(cls: type[T], args: argparse.Namespace) -> T:
    """A process's settings: its `--config` file (or the defaults), overridden by the flags given."""
    from cloverleaf.kernel.settings import load
    from cloverleaf.kernel.tables import ScenarioError

    try:
        base = load(cls, args.config) if args.config else None
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return overrides(cls, args, base)
