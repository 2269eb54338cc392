"""The mesh-fed simulator link: the simulator publishes this vehicle's state on
`state/<id>` and flies whatever plan the agent publishes on `plan/<id>`. The published
plan is the command, so `fly` and `loiter` only note what is flown: the agent publishes
every plan it flies, the safe loiter's steady turn included."""

from __future__ import annotations

from cloverleaf.agents.link import LinkContext, LinkHealth
from cloverleaf.kernel.plan import Plan, VehicleState
from cloverleaf.protocol.door import Door
from cloverleaf.protocol.inbox import Inbox
from cloverleaf.protocol.messages import Message, StateMsg


class MeshLink:
    def __init__(self, ctx: LinkContext) -> None:
        self.vehicle_id = ctx.vehicle_id
        self._state: VehicleState | None = None
        self.flying: Plan | None = None
        self.loitering = False
        self.released = False
        door = Door(ctx.bounds, self._now) if ctx.bounds is not None else None
        self.inbox = Inbox(ctx.keys, self._on_message, maxsize=1000, door=door)
        self.inbox.listen(ctx.transport, ctx.keys.state(ctx.vehicle_id))

    def _now(self) -> float | None:
        return self._state.t_s if self._state is not None else None

    def _on_message(self, key: str, msg: Message) -> bool:
        if not isinstance(msg, StateMsg) or msg.vehicle != self.vehicle_id:
            return False
        if self._state is None or msg.t_s >= self._state.t_s:
            self._state = msg.to_state()
        return True

    def state(self) -> VehicleState | None:
        self.inbox.drain(0.0)
        return self._state

    def health(self) -> LinkHealth:
        return LinkHealth(engaged=self._state is not None and not self.released, dropped=self.inbox.dropped)

    def fly(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        self.flying, self.loitering = plan, False

    def loiter(self, plan: Plan, hold_ne_m: tuple[float, float] | None) -> None:
        self.flying, self.loitering = plan, True

    def release(self) -> None:
        self.released = True

    def close(self) -> None:
        self.release()


def open_link(ctx: LinkContext) -> MeshLink:
    return MeshLink(ctx)
