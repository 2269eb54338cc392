"""The optional parts of the install, and the one-line error when one is missing.

A core install is what an agent on a companion computer needs: the planner, the mesh,
MAVLink and the target filter. The rest comes with extras; a module that needs one imports
its library inside `try` and raises `missing_extra(...)` instead of a traceback.
"""

from __future__ import annotations

# the library each extra brings (pyproject.toml's [project.optional-dependencies])
EXTRA_OF = {
    "jsbsim": "sim",
    "foxglove": "view",
    "matplotlib": "report",
    "simplekml": "report",
    "markdown": "report",
    "cryptography": "tls",
}


class MissingExtra(ImportError):
    """An optional library is not installed (one line: what needs it and what to install)."""


def missing_extra(library: str, needed_for: str) -> MissingExtra:
    extra = EXTRA_OF[library]
    return MissingExtra(f"{needed_for} needs {library}, which is not installed: pip install 'cloverleaf[{extra}]'")
