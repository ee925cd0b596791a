"""The simulator's ground truth: a snapshot after every cycle, and its own MCAP file.

The truth is what the drives cannot report (theta4 of each finger, every contact force, the
objects' poses, the motors' winding temperatures): tests compare the controller's beliefs with
it, so it never travels on the drives' frames. Coordinates are the world frame, which is the palm
frame at time 0 (`sim.scene`); the palm's own offset along +y is part of the snapshot.

The file has one topic, `/sim/truth`, JSON with its JSON Schema (any MCAP reader, Foxglove
included, opens it), zstd chunks; `close()` writes the index and is idempotent.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from sim.model.kinematics import Side

__all__ = [
    "TRUTH_TOPIC",
    "ContactTruth",
    "ObjectTruth",
    "Truth",
    "TruthWriter",
    "finger_part",
    "read_truth",
]

TRUTH_TOPIC = "/sim/truth"
_CHUNK_BYTES = 256 * 1024

_PAIR = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
_TRIPLE = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_SCHEMA: dict[str, Any] = {
    "title": "linkgrip.SimTruth",
    "description": "Simulator ground truth, SI units, world frame = palm frame at time 0",
    "type": "object",
    "properties": {
        "time_s": {"type": "number"},
        "palm_offset_m": {"type": "number"},
        "theta1_rad": {"type": "number"},
        "theta3_rad": {**_PAIR, "description": "left, right"},
        "theta4_rad": {**_PAIR, "description": "left, right"},
        "contacts": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "on": {"type": "string", "description": "left.AB, right.KHI, an object"},
                    "against": {"type": "string", "description": "a phalanx, object, table"},
                    "point_m": _PAIR,
                    "force_n": {**_PAIR, "description": "on `on`; `against` feels -force_n"},
                },
            },
        },
        "objects": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "name": {"type": "string"},
                    "x_m": {"type": "number"},
                    "y_m": {"type": "number"},
                    "angle_rad": {"type": "number"},
                },
            },
        },
        "motor_currents_a": {**_TRIPLE, "description": "close, left distal, right distal"},
        "motor_temperatures_c": {**_TRIPLE, "description": "winding, same order"},
        "supply_v": {"type": "number"},
    },
}


def finger_part(finger: Side, phalanx: str) -> str:
    """A phalanx's name in the truth: `left.AB`, `right.KHI` (AB proximal, BCK intermediate,
    KHI distal with its pad)."""
    return f"{finger.name.lower()}.{phalanx}"


@dataclass(frozen=True, slots=True)
class ContactTruth:
    """One contact: `on` feels `force_n`, `against` its opposite. Parties are phalanges
    (`finger_part`), objects and fixtures by their scene names, and `table`."""

    on: str
    against: str
    point_m: tuple[float, float]
    force_n: tuple[float, float]

    @property
    def magnitude_n(self) -> float:
        return math.hypot(*self.force_n)


@dataclass(frozen=True, slots=True)
class ObjectTruth:
    name: str
    x_m: float
    y_m: float
    angle_rad: float


@dataclass(frozen=True, slots=True)
class Truth:
    time_s: float
    palm_offset_m: float
    theta1_rad: float  # both fingers
    theta3_rad: tuple[float, float]  # left, right
    theta4_rad: tuple[float, float]  # left, right
    contacts: tuple[ContactTruth, ...]
    objects: tuple[ObjectTruth, ...]
    motor_currents_a: tuple[float, float, float]  # close, left distal, right distal
    motor_temperatures_c: tuple[float, float, float]
    supply_v: float

    def force_on(self, finger: Side, phalanx: str) -> float:
        """The magnitude of the total contact force on one phalanx of one finger."""
        part = finger_part(finger, phalanx)
        fx = fy = 0.0
        for c in self.contacts:
            sign = 1.0 if c.on == part else -1.0 if c.against == part else 0.0
            fx += sign * c.force_n[0]
            fy += sign * c.force_n[1]
        return math.hypot(fx, fy)

    def force_between(self, part: str, other: str) -> tuple[float, float]:
        """The total contact force on `part` from `other` (world frame, N)."""
        fx = fy = 0.0
        for c in self.contacts:
            if (c.on, c.against) == (part, other):
                fx, fy = fx + c.force_n[0], fy + c.force_n[1]
            elif (c.on, c.against) == (other, part):  # the same contact seen from `other`
                fx, fy = fx - c.force_n[0], fy - c.force_n[1]
        return fx, fy

    def touching(self, name: str) -> set[str]:
        """Every party in contact with `name`."""
        return ({c.against for c in self.contacts if c.on == name}
                | {c.on for c in self.contacts if c.against == name})

    def to_json(self) -> dict[str, Any]:
        return {
            "time_s": self.time_s,
            "palm_offset_m": self.palm_offset_m,
            "theta1_rad": self.theta1_rad,
            "theta3_rad": list(self.theta3_rad),
            "theta4_rad": list(self.theta4_rad),
            "contacts": [
                {"on": c.on, "against": c.against, "point_m": list(c.point_m),
                 "force_n": list(c.force_n)}
                for c in self.contacts
            ],
            "objects": [
                {"name": o.name, "x_m": o.x_m, "y_m": o.y_m, "angle_rad": o.angle_rad}
                for o in self.objects
            ],
            "motor_currents_a": list(self.motor_currents_a),
            "motor_temperatures_c": list(self.motor_temperatures_c),
            "supply_v": self.supply_v,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Truth:
        def pair(v: list[float]) -> tuple[float, float]:
            return (float(v[0]), float(v[1]))

        def triple(v: list[float]) -> tuple[float, float, float]:
            return (float(v[0]), float(v[1]), float(v[2]))

        return cls(
            time_s=data["time_s"], palm_offset_m=data["palm_offset_m"],
            theta1_rad=data["theta1_rad"], theta3_rad=pair(data["theta3_rad"]),
            theta4_rad=pair(data["theta4_rad"]),
            contacts=tuple(ContactTruth(c["on"], c["against"], pair(c["point_m"]),
                                        pair(c["force_n"])) for c in data["contacts"]),
            objects=tuple(ObjectTruth(o["name"], o["x_m"], o["y_m"], o["angle_rad"])
                          for o in data["objects"]),
            motor_currents_a=triple(data["motor_currents_a"]),
            motor_temperatures_c=triple(data["motor_temperatures_c"]),
            supply_v=data["supply_v"],
        )  # fmt: skip


class TruthWriter:
    """Appends truth snapshots to an MCAP file; `close()` finishes it (safe to call twice)."""

    def __init__(self, path: str | Path, metadata: dict[str, str] | None = None) -> None:
        self._file: IO[bytes] | None = open(path, "wb")  # noqa: SIM115 (closed by close())
        self._writer = Writer(self._file, chunk_size=_CHUNK_BYTES,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="linkgrip-sim")
        schema = self._writer.register_schema(
            "linkgrip.SimTruth", "jsonschema", json.dumps(_SCHEMA).encode()
        )
        self._channel = self._writer.register_channel(TRUTH_TOPIC, "json", schema)
        if metadata:
            self._writer.add_metadata("linkgrip.sim", metadata)
        self._count = 0

    @property
    def count(self) -> int:
        return self._count

    def write(self, truth: Truth) -> None:
        if self._file is None:
            raise ValueError("the truth file is closed")
        t_ns = round(truth.time_s * 1e9)
        data = json.dumps(truth.to_json(), separators=(",", ":")).encode()
        self._writer.add_message(self._channel, log_time=t_ns, data=data, publish_time=t_ns,
                                 sequence=self._count)
        self._count += 1

    def close(self) -> None:
        if self._file is None:
            return
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()
        self._file = None


def read_truth(path: str | Path) -> list[Truth]:
    """Every snapshot of a truth file, in time order."""
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        return [Truth.from_json(json.loads(message.data))
                for _, _, message in reader.iter_messages(topics=[TRUTH_TOPIC])]
