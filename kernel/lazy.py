"""A package's names imported on first use: its `__init__` says where each lives and sets
`__getattr__ = exports(__name__, WHERE)`, so importing one module of the package does not
import them all (`cloverleaf --help` imports no CasADi)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def exports(package: str, where: dict[str, str]) -> Callable[[str], Any]:
    """The module `__getattr__` of `package`: each name of `where` from its module, once."""

    def getattr_(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(where[name]), name)
        setattr(sys.modules[package], name, value)  # the next lookup finds it without us
        return value

    return getattr_
