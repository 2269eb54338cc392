"""The wire: message types, the one codec, key expressions, the transport seam (Zenoh in
production, memory in unit tests) and the inbox every process reads its messages from.

Each name is imported on first use (`__getattr__`), so importing one module of the
package does not import them all (`cloverleaf --help` stays light)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from cloverleaf.kernel.lazy import exports

if TYPE_CHECKING:
    from cloverleaf.protocol.codec import VERSION, ProtocolError, decode, encode
    from cloverleaf.protocol.inbox import Inbox
    from cloverleaf.protocol.keys import Keys, check_name
    from cloverleaf.protocol.messages import Message, PlanMsg, StateMsg, StatusMsg, TargetMsg, TickMsg
    from cloverleaf.protocol.transport import MemoryBus, MemoryTransport, Transport
    from cloverleaf.protocol.zenoh_transport import ZenohSettings, ZenohTransport

__all__ = [
    "VERSION",
    "Inbox",
    "Keys",
    "MemoryBus",
    "MemoryTransport",
    "Message",
    "PlanMsg",
    "ProtocolError",
    "StateMsg",
    "StatusMsg",
    "TargetMsg",
    "TickMsg",
    "Transport",
    "ZenohSettings",
    "ZenohTransport",
    "check_name",
    "decode",
    "encode",
]

_WHERE = {
    "Inbox": "cloverleaf.protocol.inbox",
    "Keys": "cloverleaf.protocol.keys",
    "MemoryBus": "cloverleaf.protocol.transport",
    "MemoryTransport": "cloverleaf.protocol.transport",
    "Message": "cloverleaf.protocol.messages",
    "PlanMsg": "cloverleaf.protocol.messages",
    "ProtocolError": "cloverleaf.protocol.codec",
    "StateMsg": "cloverleaf.protocol.messages",
    "StatusMsg": "cloverleaf.protocol.messages",
    "TargetMsg": "cloverleaf.protocol.messages",
    "TickMsg": "cloverleaf.protocol.messages",
    "Transport": "cloverleaf.protocol.transport",
    "VERSION": "cloverleaf.protocol.codec",
    "ZenohSettings": "cloverleaf.protocol.zenoh_transport",
    "ZenohTransport": "cloverleaf.protocol.zenoh_transport",
    "check_name": "cloverleaf.protocol.keys",
    "decode": "cloverleaf.protocol.codec",
    "encode": "cloverleaf.protocol.codec",
}

__getattr__ = exports(__name__, _WHERE)
