"""One handle per CiA 402 drive, the bus injected (STYLE.md principle 4, DESIGN.md section 3).

`DriveHandle(bus, node_id, profile)` speaks to one node: an async SDO client, NMT, the start-up
sequence (reset communication, boot-up, identity, PDO mappings written by SDO from a `PdoLayout`,
heartbeat producer 0x1017 and consumer 0x1016 of the host, NMT start, the CiA 402 path to
Operation Enabled), the cycle's RPDOs built from a `DriveCommand`, and the feedback decoded from
its TPDOs into a `DriveFeedback`. Every command exists as a pure `make_*()` frame builder and as
an `async` sender. Heartbeats, EMCYs and boot-ups are counted and reported as `NodeEvent`s; the
cycle (controller/cycle.py) owns time and turns them into faults.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

from controller.bus import CanBus
from controller.config import HeartbeatConfig
from controller.errors import DriveError, DriveTimeout
from protocol import (
    EMCY_BASE,
    HEARTBEAT_BASE,
    SDO_RESPONSE_BASE,
    DecodeError,
    Emcy,
    EncodeError,
    Frame,
    Heartbeat,
    NmtCommand,
    NmtMessage,
    NmtState,
    PdoKind,
    PdoMapping,
)
from protocol.cia402 import (
    CONTROLWORD,
    STATUSWORD,
    Command,
    PowerState,
    plan,
    state_from_statusword,
)
from protocol.od import ObjectDictionary, ObjectEntry, Value, decode_value, encode_value
from protocol.pdo_config import PdoConfig, SdoWrite, mapping_of, pdo_disable
from protocol.pdo_config import pdo_configuration as pdo_config_writes
from protocol.sdo import SdoAbortCode, abort_text
from protocol.sdo_client import ClientState, SdoClient

__all__ = [
    "CONTROLWORD",
    "CURRENT_ACTUAL",
    "DEFAULT_LAYOUT",
    "MAX_CURRENT",
    "MODES_OF_OPERATION",
    "POSITION_ACTUAL",
    "STATUSWORD",
    "TARGET_POSITION",
    "TARGET_TORQUE",
    "TARGET_VELOCITY",
    "VELOCITY_ACTUAL",
    "DriveCommand",
    "DriveConfigError",
    "DriveFeedback",
    "DriveHandle",
    "DriveIdentity",
    "NodeEvent",
    "NodeEventKind",
    "OperationMode",
    "PdoLayout",
    "PdoSpec",
    "SdoAborted",
    "SdoChannel",
    "SdoError",
    "SdoTimeout",
    "next_controlword",
    "pdo_configuration",
    "state_or_none",
]

# CiA 402 objects the handle reads and writes by name.
MODES_OF_OPERATION = 0x6060
MODES_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
VELOCITY_ACTUAL = 0x606C
CURRENT_ACTUAL = 0x6078
TARGET_POSITION = 0x607A
TARGET_VELOCITY = 0x60FF
TARGET_TORQUE = 0x6071
MAX_CURRENT = 0x6073
RATED_CURRENT = 0x6075
DEVICE_TYPE = 0x1000
DEVICE_NAME = 0x1008
IDENTITY = 0x1018
CONSUMER_HEARTBEAT = 0x1016
PRODUCER_HEARTBEAT = 0x1017

_RPM = 2.0 * math.pi / 60.0
# One unit of a profile's velocity objects in rad/s (the motor shaft).
_VELOCITY_UNIT_RAD_S = {"rpm": _RPM, "rad/s": 1.0}


class DriveConfigError(DriveError, ValueError):
    """A PDO layout or drive profile the handle cannot work with; names the object."""


class SdoError(DriveError):
    """An SDO transfer failed."""


class SdoAborted(SdoError):
    """The transfer ended with an abort (CiA 301 Table 22); the message has the code's text."""

    def __init__(self, node_id: int, index: int, subindex: int, code: int, by_peer: bool) -> None:
        who = "drive" if by_peer else "host"
        super().__init__(
            f"node {node_id} 0x{index:04X}:{subindex}: SDO aborted by the {who}, "
            f"0x{code:08X} {abort_text(code)}"
        )
        self.code, self.by_peer = code, by_peer


class SdoTimeout(SdoError, DriveTimeout):
    """No answer to an SDO request after every retry."""


class OperationMode(IntEnum):
    """Modes of operation 0x6060 (CiA 402): the host's choice per cycle."""

    NO_MODE = 0
    PROFILE_POSITION = 1
    PROFILE_VELOCITY = 3
    CYCLIC_SYNC_POSITION = 8
    CYCLIC_SYNC_VELOCITY = 9
    CYCLIC_SYNC_TORQUE = 10


@dataclass(frozen=True, slots=True)
class PdoSpec:
    """One PDO of a layout: which objects, in order, and its transmission type (0x1400/0x1800
    subindex 2; 1 = synchronous, every SYNC)."""

    kind: PdoKind
    objects: tuple[tuple[int, int], ...]
    transmission_type: int = 1

    def mapping(self, profile: ObjectDictionary) -> PdoMapping:
        """The mapping with each object's size and sign from the drive's profile."""
        try:
            return mapping_of(profile, self.objects)
        except EncodeError as exc:
            raise DriveConfigError(f"{self.kind.name}: {exc}") from None


@dataclass(frozen=True, slots=True)
class PdoLayout:
    """Which objects travel in which RPDO and TPDO; written to every drive at start-up.

    Feedback needs statusword, position, velocity and current in the TPDOs; commands need at
    least the controlword in an RPDO. PDOs of the drive not named here are disabled.
    """

    rpdos: tuple[PdoSpec, ...]
    tpdos: tuple[PdoSpec, ...]

    def __post_init__(self) -> None:
        if any(spec.kind.is_tpdo for spec in self.rpdos):
            raise DriveConfigError("a TPDO listed among the RPDOs")
        if any(not spec.kind.is_tpdo for spec in self.tpdos):
            raise DriveConfigError("an RPDO listed among the TPDOs")
        kinds = [spec.kind for spec in (*self.rpdos, *self.tpdos)]
        if len(set(kinds)) != len(kinds):
            raise DriveConfigError(f"a PDO listed twice in {[k.name for k in kinds]}")
        self._require(self.rpdos, (CONTROLWORD,))
        self._require(self.tpdos, (STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL, CURRENT_ACTUAL))

    @staticmethod
    def _require(specs: tuple[PdoSpec, ...], indices: tuple[int, ...]) -> None:
        mapped = {index for spec in specs for index, _ in spec.objects}
        missing = [f"0x{i:04X}" for i in indices if i not in mapped]
        if missing:
            raise DriveConfigError(f"the PDO layout does not map {', '.join(missing)}")

    def rpdo_objects(self) -> frozenset[int]:
        return frozenset(index for spec in self.rpdos for index, _ in spec.objects)


# 4 frames per drive: with SYNC and three drives 1345 bits a cycle, 67 % of 1 Mbit/s at 2 ms.
# Target velocity and torque are left out to stay under the 70 % budget; a layout for a
# velocity-controlled gripper maps 0x60FF instead of 0x607A.
DEFAULT_LAYOUT = PdoLayout(
    rpdos=(
        PdoSpec(PdoKind.RPDO1, ((CONTROLWORD, 0), (MAX_CURRENT, 0), (TARGET_POSITION, 0))),
        PdoSpec(PdoKind.RPDO2, ((MODES_OF_OPERATION, 0),)),
    ),
    tpdos=(
        PdoSpec(PdoKind.TPDO1, ((STATUSWORD, 0), (CURRENT_ACTUAL, 0), (POSITION_ACTUAL, 0))),
        PdoSpec(PdoKind.TPDO2, ((VELOCITY_ACTUAL, 0),)),
    ),
)


@dataclass(frozen=True, slots=True)
class DriveCommand:
    """What the host asks of one drive this cycle. Only the objects the layout maps are sent.

    `current_limit_a` becomes 0x6073 (per mille of the rated current 0x6075 read at start-up),
    clipped to 0..the profile's maximum: the force limit.
    """

    controlword: int = Command.ENABLE_OPERATION.controlword
    mode: OperationMode = OperationMode.CYCLIC_SYNC_POSITION
    target_position_counts: int = 0
    target_velocity_rad_s: float = 0.0
    target_torque_permille: int = 0
    current_limit_a: float = 0.0

    def quick_stopped(self) -> DriveCommand:
        """The same command with the CiA 402 quick stop controlword (transition 11)."""
        return DriveCommand(
            Command.QUICK_STOP.controlword, self.mode, self.target_position_counts, 0.0, 0,
            self.current_limit_a,
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class DriveFeedback:
    """One drive's TPDOs of one SYNC, decoded (motor shaft, SI)."""

    node_id: int
    statusword: int
    state: PowerState | None  # None: the statusword codes no CiA 402 state
    position_counts: int
    velocity_rad_s: float
    current_a: float
    received_s: float  # loop.time() when the last of the SYNC's TPDOs arrived


@dataclass(frozen=True, slots=True)
class DriveIdentity:
    """Identity 0x1018, device type 0x1000 and name 0x1008, read at start-up."""

    vendor_id: int
    product_code: int
    revision: int
    serial: int
    device_type: int
    device_name: str


def state_or_none(statusword: int) -> PowerState | None:
    """The CiA 402 state a statusword codes, None for a coding the standard does not define."""
    try:
        return state_from_statusword(statusword)
    except DecodeError:
        return None


def next_controlword(state: PowerState | None, target: PowerState) -> int | None:
    """The controlword of the next step on protocol's CiA 402 plan from `state` to `target`.

    For a core that re-enables drives through the cycle's RPDOs: send it until the statusword
    shows the step's target. None when the next step is the drive's own (fault reaction, power
    on) or the state is unknown: keep sending what was sent.
    """
    if state is None:
        return None
    if state is target:
        return None if target is not PowerState.OPERATION_ENABLED else ENABLE_OPERATION
    first = plan(state, target)[0]
    return first.trigger.controlword if isinstance(first.trigger, Command) else None


ENABLE_OPERATION = Command.ENABLE_OPERATION.controlword


class NodeEventKind(IntEnum):
    EMCY = 1  # an emergency message (also a fault when the drive stays out of Fault)
    BOOT_UP = 2  # a boot-up message: the node was reset and lost its configuration
    NMT_STATE = 3  # the heartbeat reports an NMT state other than the one we put it in
    GARBAGE = 4  # a frame on one of this node's COB-IDs that does not decode


@dataclass(frozen=True, slots=True)
class NodeEvent:
    kind: NodeEventKind
    node_id: int
    detail: str
    emcy: Emcy | None = None


NodeEventHandler = Callable[[NodeEvent], None]


class SdoChannel:
    """The asyncio shell of protocol's sans-I/O SDO client: one transfer at a time per node.

    Each response must come within `timeout_s` of the previous request (the timer restarts on
    every segment); a timed-out or host-aborted transfer is retried `retries` times, an abort by
    the drive is not (it refused: retrying would not change its mind).
    """

    def __init__(self, bus: CanBus, node_id: int, *, timeout_s: float, retries: int) -> None:
        self._bus, self.node_id = bus, node_id
        self._timeout_s, self._retries = timeout_s, retries
        self._client = SdoClient(node_id)
        self._lock = asyncio.Lock()
        self._progress: asyncio.Future[None] | None = None
        self.retried = 0

    def attach(self) -> Callable[[], None]:
        return self._bus.subscribe(SDO_RESPONSE_BASE + self.node_id, self._on_frame)

    async def upload(self, index: int, subindex: int) -> bytes:
        data = await self._transfer(index, subindex, lambda: self._client.upload(index, subindex))
        assert data is not None  # a finished upload always holds its data
        return data

    async def download(self, index: int, subindex: int, data: bytes) -> None:
        await self._transfer(index, subindex, lambda: self._client.download(index, subindex, data))

    async def _transfer(
        self, index: int, subindex: int, start: Callable[[], Frame]
    ) -> bytes | None:
        async with self._lock:
            for attempt in range(self._retries + 1):
                self.retried += attempt > 0
                if await self._attempt(start):
                    return self._client.data
                if self._client.aborted_by_peer:
                    break
            code = self._client.abort_code
            if code is None or code == SdoAbortCode.TIMED_OUT:
                raise SdoTimeout(
                    f"node {self.node_id} 0x{index:04X}:{subindex}: no SDO answer in "
                    f"{self._timeout_s} s, {self._retries + 1} attempts"
                )
            raise SdoAborted(self.node_id, index, subindex, code, self._client.aborted_by_peer)

    async def _attempt(self, start: Callable[[], Frame]) -> bool:
        """One try; True when it finished, False when it timed out or was aborted."""
        loop = asyncio.get_running_loop()
        self._bus.send(start())
        try:
            async with asyncio.timeout(self._timeout_s) as scope:
                while self._client.state.busy:
                    self._progress = loop.create_future()
                    await self._progress
                    scope.reschedule(loop.time() + self._timeout_s)
        except TimeoutError:
            abort = self._client.timeout()
            if abort is not None:
                self._bus.send(abort)
            return False
        finally:
            self._progress = None
        return self._client.state is ClientState.DONE

    def _on_frame(self, frame: Frame) -> None:
        reply = self._client.receive(frame)
        if reply is not None:
            self._bus.send(reply)
        if self._progress is not None and not self._progress.done():
            self._progress.set_result(None)


def pdo_configuration(layout: PdoLayout, profile: ObjectDictionary, node_id: int) -> list[SdoWrite]:
    """The SDO writes that give a drive `layout` (protocol's CiA 301 7.5.2.35-38 sequence).

    Every PDO of the predefined set the profile has is first made invalid, so a drive's
    default PDOs the layout does not name stay off; then each PDO of the layout is mapped.
    """
    writes = [pdo_disable(node_id, k) for k in PdoKind if (k.communication_index, 1) in profile]
    for spec in (*layout.rpdos, *layout.tpdos):
        config = PdoConfig(spec.kind, spec.mapping(profile), spec.transmission_type)
        writes += pdo_config_writes(node_id, config)
    return writes


class _FeedbackAssembler:
    """Collects one SYNC's TPDOs of a drive and builds its DriveFeedback when all arrived.

    A set is not cut at the host's cycle boundary: when the round trip is longer than the
    period, a SYNC's TPDOs straddle the next cycle's start and still make one feedback (a cycle
    older), where cutting them would lose every set.
    """

    __slots__ = ("_all", "_arrived", "_values", "routes")

    def __init__(self, layout: PdoLayout, profile: ObjectDictionary, node_id: int) -> None:
        order = (STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL, CURRENT_ACTUAL)
        self._values = [0, 0, 0, 0]
        self.routes: dict[int, tuple[Callable[[bytes], tuple[int, ...]], tuple[int, ...], int]] = {}
        for bit, spec in enumerate(layout.tpdos):
            mapping = spec.mapping(profile)
            slots = tuple(order.index(i) if i in order else -1 for i, _ in spec.objects)
            self.routes[spec.kind.cob_id(node_id)] = (mapping.decode, slots, 1 << bit)
        self._all = (1 << len(layout.tpdos)) - 1
        self._arrived = 0

    def accept(self, frame: Frame) -> bool:
        """Store a TPDO's values; True when it completes the set. PdoLengthError if malformed."""
        decode, slots, bit = self.routes[frame.cob_id]
        for slot, value in zip(slots, decode(frame.data), strict=True):
            if slot >= 0:
                self._values[slot] = value
        self._arrived |= bit
        return self._arrived == self._all

    def reset(self) -> None:
        self._arrived = 0

    @property
    def values(self) -> tuple[int, int, int, int]:
        sw, pos, vel, cur = self._values
        return sw, pos, vel, cur


class DriveHandle:
    """One CiA 402 drive on `bus` at `node_id`, described by its object dictionary `profile`."""

    def __init__(
        self,
        bus: CanBus,
        node_id: int,
        profile: ObjectDictionary,
        *,
        layout: PdoLayout = DEFAULT_LAYOUT,
        sdo_timeout_s: float = 0.3,
        sdo_retries: int = 2,
    ) -> None:
        if not 1 <= node_id <= 127:
            raise DriveConfigError(f"node id {node_id} outside 1..127")
        self.bus, self.node_id, self.profile, self.layout = bus, node_id, profile, layout
        self.sdo = SdoChannel(bus, node_id, timeout_s=sdo_timeout_s, retries=sdo_retries)
        self._rpdos = [(spec, spec.mapping(profile)) for spec in layout.rpdos]
        self._rpdo_encoders = [
            (spec.kind.cob_id(node_id), mapping.encode, tuple(i for i, _ in spec.objects))
            for spec, mapping in self._rpdos
        ]
        self._rpdo_command: DriveCommand | None = None  # the command _rpdo_frames carry
        self._rpdo_frames: list[Frame] = []
        self._assembler = _FeedbackAssembler(layout, profile, node_id)
        self._velocity_scale = self._unit_scale(VELOCITY_ACTUAL)
        self._target_velocity_scale = (
            self._unit_scale(TARGET_VELOCITY) if TARGET_VELOCITY in layout.rpdo_objects() else 1.0
        )
        max_current = profile.entries.get((MAX_CURRENT, 0))
        self._max_current_permille = int(max_current.maximum or 0xFFFF) if max_current else 0xFFFF
        self._rated_current_a = 1.0
        self.identity: DriveIdentity | None = None
        self.configured = False
        self.feedback: DriveFeedback | None = None
        self.heartbeats_received = 0
        self.nmt_state: NmtState | None = None
        self.garbage_frames = 0
        self._expected_nmt: NmtState | None = None
        self._on_event: list[NodeEventHandler] = []
        self._on_feedback: list[Callable[[DriveFeedback], None]] = []
        self._heartbeat_waiters: list[tuple[Callable[[Heartbeat], bool], asyncio.Future[None]]] = []
        self._unsubscribe: list[Callable[[], None]] = []

    @property
    def pdo_lengths(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Data bytes of each RPDO and each TPDO of the layout, for the bus-load check."""
        rpdos = tuple(mapping.byte_length for _, mapping in self._rpdos)
        return rpdos, tuple(spec.mapping(self.profile).byte_length for spec in self.layout.tpdos)

    # -- lifetime ---------------------------------------------------------------------------

    def attach(self) -> None:
        """Subscribe to this node's frames (heartbeat, EMCY, SDO responses, TPDOs)."""
        if self._unsubscribe:
            return
        subscriptions = [
            (HEARTBEAT_BASE + self.node_id, self._on_heartbeat),
            (EMCY_BASE + self.node_id, self._on_emcy),
            *((cob_id, self._on_tpdo) for cob_id in self._assembler.routes),
        ]
        self._unsubscribe = [self.bus.subscribe(c, h) for c, h in subscriptions]
        self._unsubscribe.append(self.sdo.attach())

    def detach(self) -> None:
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self._unsubscribe = []

    def on_event(self, handler: NodeEventHandler) -> Callable[[], None]:
        self._on_event.append(handler)
        return lambda: self._on_event.remove(handler)

    def on_feedback(self, handler: Callable[[DriveFeedback], None]) -> Callable[[], None]:
        """Call handler(feedback) each time one SYNC's TPDOs are complete."""
        self._on_feedback.append(handler)
        return lambda: self._on_feedback.remove(handler)

    # -- pure frame builders ----------------------------------------------------------------

    def make_nmt(self, command: NmtCommand) -> Frame:
        """NMT node control addressed to this node (CiA 301 7.2.8.3.1)."""
        return NmtMessage(command, self.node_id).encode()

    def make_rpdos(self, command: DriveCommand) -> list[Frame]:
        """The layout's RPDOs carrying `command` (CiA 301 7.2.2; objects per CiA 402)."""
        # the cycle sends every drive's command every period, mostly unchanged (holding,
        # standing still, quick-stopped): its frames are kept until the command changes
        if command != self._rpdo_command:
            values = self._rpdo_values(command)
            self._rpdo_frames = [
                Frame(cob_id, encode([values[i] for i in indices]))
                for cob_id, encode, indices in self._rpdo_encoders
            ]
            self._rpdo_command = command
        return list(self._rpdo_frames)

    def make_quick_stop(self, command: DriveCommand | None = None) -> list[Frame]:
        """RPDOs with the quick stop controlword (CiA 402 transition 11)."""
        return self.make_rpdos((command or DriveCommand()).quick_stopped())

    def _rpdo_values(self, command: DriveCommand) -> dict[int, int]:
        permille = round(command.current_limit_a / self._rated_current_a * 1000.0)
        return {
            CONTROLWORD: command.controlword,
            MODES_OF_OPERATION: int(command.mode),
            TARGET_POSITION: command.target_position_counts,
            TARGET_VELOCITY: round(command.target_velocity_rad_s / self._target_velocity_scale),
            TARGET_TORQUE: command.target_torque_permille,
            MAX_CURRENT: min(max(permille, 0), self._max_current_permille),
        }

    # -- async senders ----------------------------------------------------------------------

    async def nmt(self, command: NmtCommand) -> None:
        self.bus.send(self.make_nmt(command))

    async def send_command(self, command: DriveCommand) -> None:
        """Send the RPDOs now (outside the cycle: they act at the next SYNC if synchronous)."""
        self.bus.send_many(self.make_rpdos(command))

    async def quick_stop(self) -> None:
        self.bus.send_many(self.make_quick_stop())

    async def read(self, index: int, subindex: int = 0) -> Value:
        """An object's value by SDO upload, decoded as the profile types it."""
        data = await self.sdo.upload(index, subindex)
        try:
            return decode_value(self._entry(index, subindex).data_type, data)
        except DecodeError as exc:
            raise DriveError(f"node {self.node_id} 0x{index:04X}:{subindex}: {exc}") from None

    async def read_int(self, index: int, subindex: int = 0) -> int:
        value = await self.read(index, subindex)
        if not isinstance(value, int):
            raise DriveError(f"node {self.node_id} 0x{index:04X}:{subindex} is {value!r}")
        return value

    async def write(self, index: int, subindex: int, value: Value) -> None:
        """An object's value by SDO download, encoded as the profile types it."""
        await self.sdo.download(
            index, subindex, encode_value(self._entry(index, subindex).data_type, value)
        )

    def _entry(self, index: int, subindex: int) -> ObjectEntry:
        entry = self.profile.entries.get((index, subindex))
        if entry is None:
            raise DriveConfigError(f"{self.profile.name} has no object 0x{index:04X}:{subindex}")
        return entry

    def _unit_scale(self, index: int) -> float:
        unit = self._entry(index, 0).unit
        if unit not in _VELOCITY_UNIT_RAD_S:
            raise DriveConfigError(
                f"{self.profile.name}: 0x{index:04X} in {unit!r}, "
                f"not one of {sorted(_VELOCITY_UNIT_RAD_S)}"
            )
        return _VELOCITY_UNIT_RAD_S[unit]

    # -- start-up ---------------------------------------------------------------------------

    async def start_up(
        self, heartbeat: HeartbeatConfig, *, host_node_id: int, boot_timeout_s: float = 2.0
    ) -> DriveIdentity:
        """Reset communication, configure the PDOs and heartbeats, start, enable (CiA 301/402).

        The drive is usable (`configured`) only when this returns; a boot-up message later means
        it lost all of this and must go through `start_up` again before it is commanded.
        `boot_timeout_s` bounds both waits for the drive's heartbeat (boot-up, operational).
        """
        self.attach()
        self.configured = False
        self._expected_nmt = None
        booted = self._wait_heartbeat(lambda hb: hb.is_boot_up)
        await self.nmt(NmtCommand.RESET_COMMUNICATION)
        await self._wait(booted, boot_timeout_s, "boot-up after reset communication")
        self.identity = await self.read_identity()
        self._rated_current_a = await self.read_int(RATED_CURRENT) / 1000.0
        self._rpdo_command = None  # 0x6073 is per mille of this drive's rated current
        for write in pdo_configuration(self.layout, self.profile, self.node_id):
            await self.sdo.download(write.index, write.subindex, write.data)
        await self.write(PRODUCER_HEARTBEAT, 0, round(heartbeat.drive_producer_period_s * 1e3))
        consumer = host_node_id << 16 | round(heartbeat.host_timeout_s * 1000.0)
        await self.write(CONSUMER_HEARTBEAT, 1, consumer)
        operational = self._wait_heartbeat(lambda hb: hb.state is NmtState.OPERATIONAL)
        await self.nmt(NmtCommand.START)
        await self._wait(operational, boot_timeout_s, "heartbeat in operational")
        self._expected_nmt = NmtState.OPERATIONAL
        await self.enable()
        self.configured = True
        return self.identity

    async def read_identity(self) -> DriveIdentity:
        vendor, product, revision, serial = [await self.read_int(IDENTITY, n) for n in (1, 2, 3, 4)]
        device_type = await self.read_int(DEVICE_TYPE)
        name = await self.read(DEVICE_NAME)
        return DriveIdentity(vendor, product, revision, serial, device_type, str(name))

    async def read_state(self) -> PowerState:
        return state_from_statusword(await self.read_int(STATUSWORD))

    async def enable(self, *, step_timeout_s: float = 1.0) -> None:
        """Follow protocol's CiA 402 plan to Operation Enabled, each step confirmed by SDO.

        The target position is set to the actual one first, so that enabling a drive in a
        position mode does not make it jump to a stale target.
        """
        if (TARGET_POSITION, 0) in self.profile:
            await self.write(TARGET_POSITION, 0, await self.read_int(POSITION_ACTUAL))
        for row in plan(await self.read_state(), PowerState.OPERATION_ENABLED):
            if isinstance(row.trigger, Command):
                await self.write(CONTROLWORD, 0, row.trigger.controlword)
            await self._wait_state(row.target, step_timeout_s)

    async def _wait_state(self, target: PowerState, timeout_s: float) -> None:
        try:
            async with asyncio.timeout(timeout_s):
                # each read is one SDO round trip: the drive paces this loop; a statusword
                # that codes no state (mid-transition on some drives) is read again
                while state_or_none(await self.read_int(STATUSWORD)) is not target:
                    pass
        except TimeoutError:
            raise DriveTimeout(
                f"node {self.node_id} did not reach {target.name} in {timeout_s} s"
            ) from None

    def _wait_heartbeat(self, predicate: Callable[[Heartbeat], bool]) -> asyncio.Future[None]:
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._heartbeat_waiters.append((predicate, future))
        return future

    async def _wait(self, future: asyncio.Future[None], timeout_s: float, what: str) -> None:
        try:
            async with asyncio.timeout(timeout_s):
                await future
        except TimeoutError:
            raise DriveTimeout(f"node {self.node_id}: no {what} in {timeout_s} s") from None
        finally:
            self._heartbeat_waiters = [w for w in self._heartbeat_waiters if w[1] is not future]

    # -- received frames --------------------------------------------------------------------

    def _emit(self, kind: NodeEventKind, detail: str, emcy: Emcy | None = None) -> None:
        event = NodeEvent(kind, self.node_id, detail, emcy)
        for handler in tuple(self._on_event):
            handler(event)

    def _garbage(self, frame: Frame, exc: Exception) -> None:
        self.garbage_frames += 1
        self._emit(NodeEventKind.GARBAGE, f"0x{frame.cob_id:03X} {frame.data.hex()}: {exc}")

    def _on_heartbeat(self, frame: Frame) -> None:
        try:
            heartbeat = Heartbeat.decode(frame)
        except DecodeError as exc:
            self._garbage(frame, exc)
            return
        for predicate, future in self._heartbeat_waiters:
            if not future.done() and predicate(heartbeat):
                future.set_result(None)
        if heartbeat.is_boot_up:
            self._on_boot_up()
            return
        self.heartbeats_received += 1
        changed = heartbeat.state is not self.nmt_state
        self.nmt_state = heartbeat.state
        if changed and self._expected_nmt is not None and heartbeat.state is not self._expected_nmt:
            self._emit(NodeEventKind.NMT_STATE, f"node {self.node_id} in {heartbeat.state.name}")

    def _on_boot_up(self) -> None:
        self.nmt_state = NmtState.PRE_OPERATIONAL  # where a node goes after its boot-up
        if self.configured:
            self.configured, self._expected_nmt, self.feedback = False, None, None
            self._assembler.reset()
            self._emit(NodeEventKind.BOOT_UP, f"node {self.node_id} rebooted: reconfigure it")

    def _on_emcy(self, frame: Frame) -> None:
        try:
            emcy = Emcy.decode(frame)
        except DecodeError as exc:
            self._garbage(frame, exc)
            return
        detail = f"node {self.node_id} EMCY 0x{emcy.error_code:04X}: {emcy.text}"
        self._emit(NodeEventKind.EMCY, detail, emcy)

    def _on_tpdo(self, frame: Frame) -> None:
        if not self.configured:
            return  # a rebooted drive's default mapping would be misread
        try:
            complete = self._assembler.accept(frame)
        except DecodeError as exc:
            self._garbage(frame, exc)
            return
        if complete:
            self._assembler.reset()
            self.feedback = self._decode_feedback()
            for handler in tuple(self._on_feedback):
                handler(self.feedback)

    def _decode_feedback(self) -> DriveFeedback:
        statusword, position, velocity, current = self._assembler.values
        return DriveFeedback(
            node_id=self.node_id,
            statusword=statusword,
            state=state_or_none(statusword),
            position_counts=position,
            velocity_rad_s=velocity * self._velocity_scale,
            current_a=current * self._rated_current_a / 1000.0,
            received_s=self.bus.now(),
        )
