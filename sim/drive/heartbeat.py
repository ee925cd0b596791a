"""The heartbeat consumer of CiA 301 section 7.2.8.3.2.2, object 0x1016.

Each subindex 1..n holds a watched node (bits 16-22) and its time in ms (bits 0-15); 0 means
unused. A node is watched from its first heartbeat on; once silent past its time it is
reported lost once, and watched again from its next heartbeat.
"""

from __future__ import annotations

from protocol.store import ObjectStore

CONSUMER_HEARTBEAT = 0x1016


class HeartbeatConsumer:
    __slots__ = ("_seen", "_watched")

    def __init__(self) -> None:
        self._watched: dict[int, float] = {}
        self._seen: dict[int, float] = {}

    def configure(self, store: ObjectStore) -> None:
        """Read 0x1016 afresh (after a write or a reset); every watch starts over."""
        self._watched.clear()
        self._seen.clear()
        for index, subindex in store.od.entries:
            if index == CONSUMER_HEARTBEAT and subindex > 0:
                raw = store.get_int(index, subindex)
                node, time_ms = (raw >> 16) & 0x7F, raw & 0xFFFF
                if node and time_ms:
                    self._watched[node] = time_ms * 1e-3

    @property
    def watching(self) -> bool:
        """Whether 0x1016 names any node (if not, `lost` is always empty)."""
        return bool(self._watched)

    def heard(self, node_id: int, now: float) -> None:
        if node_id in self._watched:
            self._seen[node_id] = now

    def lost(self, now: float) -> list[int]:
        """The watched nodes that fell silent since the last call."""
        silent = [node for node, timeout_s in self._watched.items()
                  if node in self._seen and now - self._seen[node] > timeout_s]
        for node in silent:
            del self._seen[node]
        return silent
