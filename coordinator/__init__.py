"""Team coordination schemes (docs/design.md §6): one object per scheme, one registry.

Each name is imported on first use (`__getattr__`), so importing one module of the
package does not import them all (`cloverleaf --help` stays light)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cloverleaf.kernel.lazy import exports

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

__getattr__ = exports(__name__, _WHERE)
