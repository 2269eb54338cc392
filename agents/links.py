"""Every vehicle link, by name (see `agents.link` for the contract)."""

from __future__ import annotations

from collections.abc import Callable

from cloverleaf.agents.link import LinkContext, VehicleLink
from cloverleaf.agents.mavlink_bridge import open_link as open_mavlink
from cloverleaf.agents.mesh_link import open_link as open_mesh

LINKS: dict[str, Callable[[LinkContext], VehicleLink]] = {
    "mesh": open_mesh,
    "mavlink": open_mavlink,
}


def open_link(name: str, ctx: LinkContext) -> VehicleLink:
    if name not in LINKS:
        raise ValueError(f"unknown vehicle link {name!r}; known: {', '.join(LINKS)}")
    return LINKS[name](ctx)
