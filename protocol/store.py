"""One node's object values with the CiA 301 access rules: the SDO server's backend.

`get`/`set` are the device's own access (no access checks); `upload`/`download` are what an SDO
client may do, refused with the CiA 301 abort code: absent object or subindex, access, length,
limits, and the PDO rules of CiA 301 section 7.5.2.35-7.5.2.38 (a mapping changes only while its
PDO is invalid and its subindex 0 is 0; a COB-ID changes only while the PDO is invalid).
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence

from protocol.errors import DecodeError
from protocol.od import ObjectDictionary, ObjectEntry, Value, decode_value, encode_value
from protocol.pdo import MappingEntry, PdoKind, PdoMapping
from protocol.sdo import SdoAbortCode, SdoAbortError

PDO_INVALID = 1 << 31  # COB-ID bit 31: the PDO does not exist (CiA 301 Table 70)
_COMMUNICATION = {kind.communication_index: kind for kind in PdoKind}
_MAPPING = {kind.mapping_index: kind for kind in PdoKind}


class ObjectStore:
    """The current values of one node's objects, initialised from the profile's defaults."""

    __slots__ = ("_values", "node_id", "od")

    def __init__(self, od: ObjectDictionary, node_id: int) -> None:
        self.od = od
        self.node_id = node_id
        self._values: dict[tuple[int, int], Value] = {
            key: entry.default_for(node_id) for key, entry in od.entries.items()
        }

    def get(self, index: int, subindex: int = 0) -> Value:
        """The device's own read; KeyError if the profile has no such entry."""
        return self._values[(index, subindex)]

    def get_int(self, index: int, subindex: int = 0) -> int:
        value = self._values[(index, subindex)]
        if not isinstance(value, int):
            raise TypeError(f"0x{index:04X}:{subindex} holds {value!r}, not an integer")
        return value

    def set(self, index: int, subindex: int, value: Value) -> None:
        """The device's own write (measurements, state): type and limits checked, not access."""
        self.od.entries[(index, subindex)].check(value)
        self._values[(index, subindex)] = value

    def put(self, index: int, subindex: int, value: int) -> None:
        """The device's own write of a value it made to fit, unchecked: a cyclic measurement
        whose range the caller proved once with `ObjectEntry.accepts_all`. KeyError if the
        profile has no such entry."""
        key = (index, subindex)
        if key not in self._values:
            raise KeyError(key)
        self._values[key] = value

    def reader(self, keys: Sequence[tuple[int, int]]) -> Callable[[], tuple[Value, ...]]:
        """A function returning the values of `keys` now, in order (a PDO's data, each SYNC);
        KeyError from the call if an entry is missing."""
        values, keys = self._values, tuple(keys)
        if len(keys) == 1:
            key = keys[0]
            return lambda: (values[key],)
        getter = operator.itemgetter(*keys)
        return lambda: getter(values)

    def _entry(self, index: int, subindex: int) -> ObjectEntry:
        entry = self.od.entries.get((index, subindex))
        if entry is None:
            code = SdoAbortCode.NO_SUBINDEX if self.od.has_index(index) else SdoAbortCode.NO_OBJECT
            raise SdoAbortError(code, f"0x{index:04X}:{subindex}")
        return entry

    def upload(self, index: int, subindex: int) -> bytes:
        """An SDO client's read; SdoAbortError with the CiA 301 code if refused."""
        entry = self._entry(index, subindex)
        if not entry.access.readable:
            raise SdoAbortError(SdoAbortCode.READ_WRITE_ONLY, entry.name)
        return encode_value(entry.data_type, self._values[(index, subindex)])

    def download(self, index: int, subindex: int, data: bytes) -> Value:
        """An SDO client's write; returns the value stored, SdoAbortError if refused."""
        entry = self._entry(index, subindex)
        if not entry.access.writable:
            raise SdoAbortError(SdoAbortCode.WRITE_READ_ONLY, entry.name)
        value = _decode_for(entry, data)
        if isinstance(value, int | float):
            if entry.minimum is not None and value < entry.minimum:
                raise SdoAbortError(SdoAbortCode.VALUE_TOO_LOW, f"{entry.name} {value}")
            if entry.maximum is not None and value > entry.maximum:
                raise SdoAbortError(SdoAbortCode.VALUE_TOO_HIGH, f"{entry.name} {value}")
        self._check_pdo_rules(index, subindex, value)
        self._values[(index, subindex)] = value
        return value

    def _check_pdo_rules(self, index: int, subindex: int, value: Value) -> None:
        if index in _COMMUNICATION and subindex == 1 and isinstance(value, int):
            old = self.get_int(index, 1)
            if not old & PDO_INVALID and not value & PDO_INVALID and value != old:
                raise SdoAbortError(SdoAbortCode.INVALID_VALUE, "COB-ID of a valid PDO")
        kind = _MAPPING.get(index)
        if kind is None:
            return
        if self.pdo_valid(kind):
            raise SdoAbortError(SdoAbortCode.CANNOT_STORE_DEVICE_STATE, f"{kind.name} is valid")
        if subindex != 0 and self.get_int(index, 0) != 0:
            raise SdoAbortError(SdoAbortCode.CANNOT_STORE_DEVICE_STATE, "subindex 0 is not 0")
        if subindex == 0 and isinstance(value, int) and value:
            self._check_mapping(index, value)

    def _check_mapping(self, index: int, count: int) -> None:
        total = 0
        for sub in range(1, count + 1):
            raw = self.get_int(index, sub)
            target = self.od.entries.get(((raw >> 16), (raw >> 8) & 0xFF))
            bits = raw & 0xFF
            if target is None or not target.pdo_mappable or bits != target.data_type.size_bits:
                raise SdoAbortError(SdoAbortCode.NOT_MAPPABLE, f"mapping entry 0x{raw:08X}")
            total += bits
        if total > 64:
            raise SdoAbortError(SdoAbortCode.PDO_LENGTH_EXCEEDED, f"{total} bits")

    def pdo_cob_id(self, kind: PdoKind) -> int:
        """The PDO's 11-bit COB-ID from its communication parameter, subindex 1."""
        return self.get_int(kind.communication_index, 1) & 0x7FF

    def pdo_valid(self, kind: PdoKind) -> bool:
        return not self.get_int(kind.communication_index, 1) & PDO_INVALID

    def transmission_type(self, kind: PdoKind) -> int:
        return self.get_int(kind.communication_index, 2)

    def pdo_mapping(self, kind: PdoKind) -> PdoMapping:
        """The PDO's current mapping, each entry signed as its object's data type."""
        index = kind.mapping_index
        entries = []
        for sub in range(1, self.get_int(index, 0) + 1):
            raw = self.get_int(index, sub)
            target = self.od.entries.get((raw >> 16, (raw >> 8) & 0xFF))
            signed = target is not None and target.data_type.is_signed
            entries.append(MappingEntry.from_u32(raw, signed=signed))
        return PdoMapping(tuple(entries))


def _decode_for(entry: ObjectEntry, data: bytes) -> Value:
    size = entry.data_type.size_bits
    if size is not None and len(data) != size // 8:
        code = (
            SdoAbortCode.LENGTH_TOO_HIGH if len(data) > size // 8 else SdoAbortCode.LENGTH_TOO_LOW
        )
        raise SdoAbortError(code, f"{entry.name}: {len(data)} bytes")
    try:
        return decode_value(entry.data_type, data)
    except DecodeError as exc:
        raise SdoAbortError(SdoAbortCode.INVALID_VALUE, str(exc)) from None
