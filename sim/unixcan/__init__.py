"""`unixcan`: a multi-process CAN bus over Unix sockets for kernels without SocketCAN.

`wire` is the byte layout, `hub` the relay process (and `running_hub` for tests), `bus` the
python-can interface. `local` is its in-process sibling, `LocalCanBus` (interface `localcan`):
the same vcan semantics within one process, read by an asyncio Notifier without a thread.
`UnixCanBus` and `LocalCanBus` are imported on first use: the hub process never needs
python-can, and importing it would slow every hub's start.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sim.unixcan.hub import (
    ChannelBusyError,
    Hub,
    HubConfig,
    HubError,
    HubProcess,
    HubStartError,
    HubStatistics,
    running_hub,
    start_hub,
)
from sim.unixcan.wire import ChannelNameError, UnixCanError, WireFormatError, hub_address

if TYPE_CHECKING:
    from sim.unixcan.bus import UnixCanBus, UnixCanStatistics
    from sim.unixcan.local import LocalCanBus, LocalCanStatistics

__all__ = [
    "ChannelBusyError",
    "ChannelNameError",
    "Hub",
    "HubConfig",
    "HubError",
    "HubProcess",
    "HubStartError",
    "HubStatistics",
    "LocalCanBus",
    "LocalCanStatistics",
    "UnixCanBus",
    "UnixCanError",
    "UnixCanStatistics",
    "WireFormatError",
    "hub_address",
    "running_hub",
    "start_hub",
]


def __getattr__(name: str) -> Any:
    if name in ("UnixCanBus", "UnixCanStatistics"):
        from sim.unixcan import bus

        return getattr(bus, name)
    if name in ("LocalCanBus", "LocalCanStatistics"):
        from sim.unixcan import local

        return getattr(local, name)
    raise AttributeError(f"module 'sim.unixcan' has no attribute {name!r}")
