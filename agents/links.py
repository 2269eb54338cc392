"""Every vehicle link, by name (see `agents.link` for the contract)."""

from __future__ import annotations

from typing import Callable

from agents import mavlink_bridge, mesh_link
from agents.link import LinkContext, VehicleLink

LINKS: dict[str, Callable[[LinkContext], VehicleLink]] = {
    "mesh": mesh_link.open_link,
    "mavlink": mavlink_bridge.open_link,
}


def open_link(name: str, ctx: LinkContext) -> VehicleLink:
    if name not in LINKS:
        raise ValueError(f"unknown vehicle link {name!r}; known: {', '.join(LINKS)}")
    return LINKS[name](ctx)
