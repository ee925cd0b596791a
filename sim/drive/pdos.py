"""The emulated drive's PDOs as its object store configures them (CiA 301 7.2.2, 7.5.2.35-38).

Rebuilt from the store whenever the host writes a communication or mapping parameter, so a
mapping written by SDO is the one honoured. Transmission types: 1..240 on every n-th SYNC, 0 on
the SYNC after a change (acyclic synchronous), 254/255 on change (respecting the inhibit time
0x180x:3) and on the event timer 0x180x:5. RPDOs of type 0..240 take effect at the next SYNC,
254/255 at once.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from protocol.frame import Frame
from protocol.od import Value
from protocol.pdo import PdoKind, PdoMapping
from protocol.store import ObjectStore

PDO_PARAMETER_RANGE = range(0x1400, 0x1C00)  # communication and mapping parameters, RPDO + TPDO
EVENT_DRIVEN = (254, 255)


@dataclass(frozen=True, slots=True)
class Rpdo:
    kind: PdoKind
    mapping: PdoMapping
    keys: tuple[tuple[int, int], ...]
    synchronous: bool


@dataclass(slots=True)
class Tpdo:
    """A TPDO and its transmission memory (the only mutable part of the PDO tables)."""

    kind: PdoKind
    cob_id: int
    mapping: PdoMapping
    keys: tuple[tuple[int, int], ...]
    transmission_type: int
    inhibit_s: float
    event_s: float
    syncs: int = 0
    last_data: bytes | None = None
    last_sent_s: float = field(default=float("-inf"))
    # The mapped values as they are now, and one struct for them (None: not byte-aligned).
    _values: Callable[[], tuple[Value, ...]] | None = field(default=None, repr=False)
    _pack: Callable[..., bytes] | None = field(default=None, repr=False)

    def data(self, store: ObjectStore) -> bytes:
        """The mapped objects packed; EncodeError (or TypeError) as `PdoMapping.encode` has it.

        Each SYNC packs with one precompiled struct: a stored value is valid for its object,
        and the mapping's fields have its objects' sizes and signs (the store checked that when
        the mapping was written), so only a profile whose mapping disagrees can fail to pack;
        then the checked encoding below raises what it always did.
        """
        if self._pack is not None and self._values is not None:
            try:
                return self._pack(*self._values())
            except struct.error:
                pass
        return self.mapping.encode([store.get_int(*key) for key in self.keys])

    def frame_on_sync(self, store: ObjectStore, now: float) -> Frame | None:
        """The frame this SYNC owes, if any."""
        if self.transmission_type in EVENT_DRIVEN:
            return None
        data = self.data(store)
        if self.transmission_type == 0:
            due = data != self.last_data
        else:
            self.syncs += 1
            due = self.syncs >= self.transmission_type
        if not due:
            return None
        self.syncs = 0
        return self._sent(data, now)

    def frame_on_event(self, store: ObjectStore, now: float) -> Frame | None:
        """An event-driven TPDO's frame when its data changed or its event timer ran out."""
        if self.transmission_type not in EVENT_DRIVEN:
            return None
        data = self.data(store)
        elapsed = now - self.last_sent_s
        timer_due = self.event_s > 0.0 and elapsed >= self.event_s
        changed = data != self.last_data and elapsed >= self.inhibit_s
        return self._sent(data, now) if timer_due or changed else None

    def _sent(self, data: bytes, now: float) -> Frame:
        self.last_data, self.last_sent_s = data, now
        return Frame(self.cob_id, data)


_STRUCT_CODES = {(8, False): "B", (8, True): "b", (16, False): "H", (16, True): "h",
                 (32, False): "I", (32, True): "i", (64, False): "Q", (64, True): "q"}


def _packer(mapping: PdoMapping) -> Callable[..., bytes] | None:
    """One struct for the whole mapping, as `PdoMapping` packs it; None if not byte-aligned."""
    codes = [_STRUCT_CODES.get((e.bit_length, e.signed)) for e in mapping.entries]
    if not all(codes):
        return None
    return struct.Struct("<" + "".join(c for c in codes if c)).pack


def _keys(mapping: PdoMapping) -> tuple[tuple[int, int], ...]:
    return tuple((entry.index, entry.subindex) for entry in mapping.entries)


def _optional(store: ObjectStore, index: int, subindex: int) -> int:
    return store.get_int(index, subindex) if (index, subindex) in store.od else 0


def build_rpdos(store: ObjectStore) -> dict[int, Rpdo]:
    """The valid RPDOs by COB-ID."""
    routes: dict[int, Rpdo] = {}
    for kind in PdoKind:
        if kind.is_tpdo or (kind.communication_index, 1) not in store.od:
            continue
        mapping = store.pdo_mapping(kind)
        if store.pdo_valid(kind) and mapping.entries:
            synchronous = store.transmission_type(kind) <= 240
            routes[store.pdo_cob_id(kind)] = Rpdo(kind, mapping, _keys(mapping), synchronous)
    return routes


def build_tpdos(store: ObjectStore) -> list[Tpdo]:
    """The valid TPDOs, in PDO number order."""
    tpdos = []
    for kind in PdoKind:
        if not kind.is_tpdo or (kind.communication_index, 1) not in store.od:
            continue
        mapping = store.pdo_mapping(kind)
        if store.pdo_valid(kind) and mapping.entries:
            index = kind.communication_index
            keys = _keys(mapping)
            packer = _packer(mapping)
            tpdos.append(Tpdo(
                kind, store.pdo_cob_id(kind), mapping, keys,
                store.transmission_type(kind),
                inhibit_s=_optional(store, index, 3) * 100e-6,
                event_s=_optional(store, index, 5) * 1e-3,
                _values=store.reader(keys) if packer is not None else None, _pack=packer,
            ))
    return tpdos


class PdoTables:
    """One drive's PDOs as its store configures them now, and the synchronous RPDOs' values
    waiting for the next SYNC. `receive` raises PdoLengthError for a mapped RPDO of the wrong
    length; the other calls return the frames owed."""

    __slots__ = ("event_driven", "pending", "rpdos", "synchronous")

    def __init__(self) -> None:
        self.rpdos: dict[int, Rpdo] = {}
        self.synchronous: list[Tpdo] = []  # the TPDOs a SYNC may owe
        self.event_driven: list[Tpdo] = []
        self.pending: list[tuple[Rpdo, tuple[int, ...]]] = []

    def rebuild(self, store: ObjectStore) -> None:
        self.rpdos = build_rpdos(store)
        tpdos = build_tpdos(store)
        self.synchronous = [t for t in tpdos if t.transmission_type not in EVENT_DRIVEN]
        self.event_driven = [t for t in tpdos if t.transmission_type in EVENT_DRIVEN]

    def receive(self, frame: Frame) -> tuple[Rpdo, tuple[int, ...]] | None:
        """A mapped RPDO's values to apply now; None if none (not ours, or kept for SYNC)."""
        rpdo = self.rpdos.get(frame.cob_id)
        if rpdo is None:
            return None
        values = rpdo.mapping.decode(frame.data)
        if rpdo.synchronous:
            self.pending.append((rpdo, values))
            return None
        return rpdo, values

    def on_sync(self, store: ObjectStore, now: float) -> list[Frame]:
        out = []
        for tpdo in self.synchronous:
            frame = tpdo.frame_on_sync(store, now)
            if frame is not None:
                out.append(frame)
        return out

    def on_event(self, store: ObjectStore, now: float) -> list[Frame]:
        return [f for f in (t.frame_on_event(store, now) for t in self.event_driven) if f]
