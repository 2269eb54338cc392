"""Team coordination schemes (docs/design.md §6): one object per scheme, one registry."""

from cloverleaf.coordinator.registry import make_scheme, scheme_names
from cloverleaf.coordinator.scheme import Round, Scheme

__all__ = ["Round", "Scheme", "make_scheme", "scheme_names"]
