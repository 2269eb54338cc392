"""Every coordination scheme, found by name: each module of this package that defines a
`Scheme` subclass with a `name` registers it by being there."""

from __future__ import annotations

import importlib
import pkgutil
from functools import cache
from pathlib import Path

from cloverleaf.coordinator.scheme import Scheme


@cache
def _schemes() -> dict[str, type[Scheme]]:
    for info in pkgutil.iter_modules([str(Path(__file__).parent)]):
        importlib.import_module(f"{__package__}.{info.name}")
    found: dict[str, type[Scheme]] = {}
    stack = list(Scheme.__subclasses__())
    while stack:
        cls = stack.pop()
        stack += cls.__subclasses__()
        name = getattr(cls, "name", None)
        if isinstance(name, str):
            if name in found and found[name] is not cls:
                raise RuntimeError(f"two schemes are called {name!r}: {found[name]} and {cls}")
            found[name] = cls
    order = ("sequential", "consensus", "central")  # the documented order first, then any others
    return {n: found[n] for n in sorted(found, key=lambda n: (order.index(n) if n in order else len(order), n))}


def scheme_names(distributed_only: bool = False) -> tuple[str, ...]:
    return tuple(n for n, cls in _schemes().items() if cls.distributed or not distributed_only)


def make_scheme(name: str, rounds: int = 2) -> Scheme:
    """The scheme called `name`, with `rounds` rounds per cycle where it has a choice."""
    schemes = _schemes()
    if name not in schemes:
        raise ValueError(f"unknown scheme {name!r}; known: {', '.join(schemes)}")
    return schemes[name](rounds)
