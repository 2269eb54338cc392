"""The wire: message types, the one codec, key expressions, the transport seam (Zenoh in
production, memory in unit tests) and the inbox every process reads its messages from."""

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
