"""Team coordination schemes (docs/design.md §6): one object per scheme, one registry.

Each name is imported on first use (`__getattr__`), so importing one module of the
package does not import them all (`cloverleaf --help` stays light)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cloverleaf.coordinator.registry import make_scheme, scheme_names
    from cloverleaf.coordinator.scheme import Round, Scheme

__all__ = ["Round", "Scheme", "make_scheme", "scheme_names"]

_WHERE = {
    "Round": "cloverleaf.coordinator.scheme",
    "Scheme": "cloverleaf.coordinator.scheme",
    "make_scheme": "cloverleaf.coordinator.registry",
    "scheme_names": "cloverleaf.coordinator.registry",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        import importlib

        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
