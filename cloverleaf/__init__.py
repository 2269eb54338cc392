"""The application: the `cloverleaf` command, the one-process run, the launcher of agent
processes, process entry points and test certificates."""

from __future__ import annotations

from typing import Any

__all__ = ["LaunchConfig", "launch", "main", "run_closed_loop"]

_WHERE = {"main": "cloverleaf.cli", "run_closed_loop": "cloverleaf.closed_loop",
          "LaunchConfig": "cloverleaf.mission_plan", "launch": "cloverleaf.launch"}


def __getattr__(name: str) -> Any:
    # imported on first use: `python -m cloverleaf.cli` must not find cloverleaf.cli imported
    # by the package already (runpy warns that this "may result in unpredictable behaviour")
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'cloverleaf' has no attribute {name!r}")
