"""Benchmark: the cycle with three simulated drives, wall-clock paced, at 1 kHz and 500 Hz.

Also home of `SimulatedDrives`, the asyncio shell that puts `sim.drive` emulators on a bus
(the controller's tests use it too): every frame the bus receives goes to every emulator, their
answers are sent, and a timer calls `tick` for boot-up, heartbeats and the host-heartbeat
consumer. Time is SYNC time, as in `sim.node`: each SYNC advances it by one cycle period, and
after `sync_timeout_s` of wall-clock time without SYNC it runs on with the wall clock. The
drives turn `FreeShaft`s: the gripper's motors on an unloaded shaft.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import TracebackType
from typing import Any

from controller.bus import BusError, CanBus, Direction
from controller.config import CycleConfig, HeartbeatConfig, Pacing
from controller.cycle import Cycle
from controller.drive import DriveCommand as HostCommand
from controller.drive import DriveHandle
from controller.profile import load_drive_profile
from protocol import SYNC_COB_ID, Frame
from protocol.od import ObjectDictionary
from sim.drive.config import DriveConfig
from sim.drive.emulator import DriveEmulator
from sim.drive.plant_io import DriveCommand, MotorFeedback
from sim.plant import load_actuators
from sim.plant.motor import MotorParams, friction_torque_nm, quasi_static_current_a
from sim.unixcan import running_hub
from tools.bench import Result
from tools.bench.logs import DaemonRecording

SUPPLY_V = 12.0
LOAD_INERTIA_KG_M2 = 2e-7  # gearhead and worm reflected to the motor: about twice the rotor


def sim_profile() -> ObjectDictionary:
    """The shipped simulated drive's object dictionary."""
    return load_drive_profile()


@dataclass
class FreeShaft:
    """A `MotorPort`: a DC motor on an unloaded shaft, its current the drive's limited demand as
    a settled current loop holds it. `blocked` stalls it (a finger on an object)."""

    motor: MotorParams
    position_rad: float = 0.0
    velocity_rad_s: float = 0.0
    current_a: float = 0.0
    blocked: bool = False

    def feedback(self) -> MotorFeedback:
        return MotorFeedback(self.position_rad, self.velocity_rad_s, self.current_a, 25.0, SUPPLY_V)

    def apply(self, command: DriveCommand, dt_s: float) -> MotorFeedback:
        m = self.motor
        self.current_a = 0.0
        if command.enabled:
            self.current_a = quasi_static_current_a(
                m, command.current_demand_a, command.current_limit_a, SUPPLY_V,
                self.velocity_rad_s, 25.0,
            )  # fmt: skip
        if self.blocked:
            self.velocity_rad_s = 0.0
        else:
            torque_nm = m.torque_constant_nm_per_a * self.current_a - friction_torque_nm(
                m, self.velocity_rad_s
            )
            self.velocity_rad_s += dt_s * torque_nm / (m.rotor_inertia_kg_m2 + LOAD_INERTIA_KG_M2)
            self.position_rad += dt_s * self.velocity_rad_s
        return self.feedback()


def gripper_drives(
    node_ids: Sequence[int] = (1, 2, 3), *, cycle_period_s: float = 0.002
) -> list[tuple[DriveConfig, FreeShaft]]:
    """Configurations of the three drives: the close motor on node_ids[0], distal on the rest."""
    actuators, profile = load_actuators(), sim_profile()
    drives = []
    for n, node_id in enumerate(node_ids):
        train = actuators.close if n == 0 else actuators.distal
        config = DriveConfig.for_motor(
            node_id, profile, train.motor, train.encoder_counts_per_rev,
            load_inertia_kg_m2=LOAD_INERTIA_KG_M2,
        )  # fmt: skip
        drives.append((replace(config, cycle_period_s=cycle_period_s), FreeShaft(train.motor)))
    return drives


class SimulatedDrives:
    """`async with SimulatedDrives(bus, gripper_drives()) as sim:` the drives answer on `bus`."""

    def __init__(
        self,
        bus: CanBus,
        drives: Sequence[tuple[DriveConfig, FreeShaft]],
        *,
        tick_s: float = 0.005,
        sync_timeout_s: float = 0.05,
    ) -> None:
        self.bus, self.tick_s, self.sync_timeout_s = bus, tick_s, sync_timeout_s
        self.period_s = drives[0][0].cycle_period_s
        self.now_s = 0.0  # SYNC time
        self._last_sync_wall_s = self._last_wall_s = -float("inf")
        self.configs = {config.node_id: config for config, _ in drives}
        self.shafts = {config.node_id: shaft for config, shaft in drives}
        self.emulators = {n: DriveEmulator(c, self.shafts[n]) for n, c in self.configs.items()}
        self.silent = False
        self._task: asyncio.Task[None] | None = None
        self._unsubscribe: Callable[[], None] | None = None

    async def __aenter__(self) -> SimulatedDrives:
        self._last_wall_s = self.bus.now()
        self._unsubscribe = self.bus.add_monitor(self._on_frame)
        self._task = asyncio.get_running_loop().create_task(self._ticks())
        return self

    async def __aexit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def silence(self) -> None:
        """The simulator stops: no drive sends or receives anything any more."""
        self.silent = True

    def power_cycle(self, node_id: int) -> None:
        """Switch one drive off and on: a fresh emulator that will send its boot-up."""
        self.emulators[node_id] = DriveEmulator(self.configs[node_id], self.shafts[node_id])

    def _send(self, frames: list[Frame]) -> None:
        if frames:
            with contextlib.suppress(BusError):  # a real drive's frame lost on a full bus
                self.bus.send_many(frames)

    def _clock(self, wall_s: float, *, sync: bool = False) -> float:
        if sync:
            self.now_s += self.period_s
            self._last_sync_wall_s = wall_s
        elif wall_s - self._last_sync_wall_s > self.sync_timeout_s:
            self.now_s += wall_s - self._last_wall_s  # no SYNC: run on in real time
        self._last_wall_s = wall_s
        return self.now_s

    def _on_frame(self, frame: Frame, direction: Direction, wall_s: float) -> None:
        if direction is Direction.RX and not self.silent:
            now = self._clock(wall_s, sync=frame.cob_id == SYNC_COB_ID)
            for emulator in tuple(self.emulators.values()):
                self._send(emulator.handle(frame, now))

    async def _ticks(self) -> None:
        while True:
            if not self.silent:
                now = self._clock(self.bus.now())
                for emulator in tuple(self.emulators.values()):
                    self._send(emulator.tick(now))
            await asyncio.sleep(self.tick_s)


# -- the benchmark ----------------------------------------------------------------------------
#
# Three processes (the host here, the simulated drives, the unixcan hub) share the machine's
# two cores with whatever else runs. A wall-paced cycle that cannot get a CPU at its deadline
# loses slots: "host waiting for a CPU" (the kernel's run-queue time for this process) and the
# machine's load are reported beside the rate, and "host CPU per cycle / period" is what the
# host itself costs of the period's budget.

RATES_HZ = (1000, 500)
RUN_S = 8.0  # per rate and recorder setting, after start-up
P99_GOAL_S = 1e-3
RECORDING_CPU_GOAL = 1.10


@dataclass
class _HoldCore:
    """A stand-in for the core that costs what a light one does: hold every drive where it was
    first seen, enabled (the real core's own cost is not part of this figure)."""

    origin: dict[int, int] = field(default_factory=dict)

    def __call__(self, feedback: Mapping[int, Any], now_s: float) -> dict[int, HostCommand]:
        out = {}
        for node_id, fb in feedback.items():
            target = self.origin.setdefault(node_id, fb.position_counts)
            out[node_id] = HostCommand(target_position_counts=target, current_limit_a=0.2)
        return out


@dataclass(frozen=True, slots=True)
class _Run:
    rate_hz: float
    p50_s: float
    p99_s: float
    max_s: float
    lateness_p99_s: float
    overruns_per_min: float
    missed_feedback: int
    faults: int
    cpu: float  # this process's CPU time per second of wall time (1.0 = one core)
    cpu_per_cycle_s: float  # the same per cycle run: robust to a loaded machine's lost cycles
    sim_cpu: float  # the simulator process's, likewise
    hub_cpu: float  # the unixcan hub's, likewise
    cpu_wait: float  # this process's time runnable but waiting for a CPU, per second of wall
    load_1min: float  # the machine's load average at the end of the run
    recorded: int


def _process_cpu_s(pid: int) -> float:
    """CPU time (user + system) of another process so far, from /proc (Linux)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _run_queue_wait_s() -> float:
    """How long this process has been runnable but not running, from /proc (Linux schedstat);
    0 where the kernel does not keep it."""
    try:
        return int(Path("/proc/self/schedstat").read_text().split()[1]) / 1e9
    except (OSError, IndexError, ValueError):
        return 0.0


@dataclass(frozen=True, slots=True)
class _Counters:
    """The clocks a run is measured with: a 1 kHz cycle on two shared cores competes with the
    simulator, the hub and everything else the machine runs."""

    wall_s: float
    cpu_s: float
    sim_cpu_s: float
    hub_cpu_s: float
    cpu_wait_s: float

    @classmethod
    def read(cls, sim_pid: int, hub_pid: int) -> _Counters:
        return cls(time.perf_counter(), time.process_time(), _process_cpu_s(sim_pid),
                   _process_cpu_s(hub_pid), _run_queue_wait_s())  # fmt: skip

    def __sub__(self, before: _Counters) -> _Counters:
        return _Counters(*(a - b for a, b in zip(self._values(), before._values(), strict=True)))

    def _values(self) -> tuple[float, ...]:
        return self.wall_s, self.cpu_s, self.sim_cpu_s, self.hub_cpu_s, self.cpu_wait_s


async def _measure(
    channel: str, period_s: float, record_to: Path | None, peers: tuple[int, int]
) -> _Run:
    """One run; `peers` are the simulator's and the hub's process ids."""
    # recording: what the daemon records (frames, core input and output, states), its way
    recording = None if record_to is None else DaemonRecording(record_to, period_s)
    step: Any = _HoldCore() if recording is None else recording.step(_HoldCore())
    async with CanBus(interface="unixcan", channel=channel) as bus:
        if recording is not None:
            bus.add_monitor(recording.monitor)
        handles = [DriveHandle(bus, n, sim_profile(), sdo_timeout_s=1.0) for n in (1, 2, 3)]
        config = CycleConfig(period_s, Pacing.WALL, 1.0, 1_000_000)  # measure, never fault out
        heartbeat = HeartbeatConfig(0.1, 0.1, 3.0)
        # no physical bus here; on a real 1 Mbit/s bus this layout at 1 kHz is 135 % and refused
        async with Cycle(bus, handles, step, cycle=config, heartbeat=heartbeat,
                         bit_rate_bps=None) as cycle:  # fmt: skip
            await cycle.start_up()
            cycle.start()
            await cycle.wait_cycles(round(0.5 / period_s))  # settle
            cycle.restart_statistics()
            before, stats0 = _Counters.read(*peers), cycle.statistics()
            await cycle.wait_cycles(round(RUN_S / period_s))
            used, stats = _Counters.read(*peers) - before, cycle.statistics()
    recorded = 0 if recording is None else recording.close()
    wall, cycles = used.wall_s, stats.cycles - stats0.cycles
    return _Run(
        rate_hz=cycles / wall,
        p50_s=stats.cycle_time_p50_s,
        p99_s=stats.cycle_time_p99_s,
        max_s=stats.cycle_time_max_s,
        lateness_p99_s=stats.lateness_p99_s,
        overruns_per_min=(stats.overruns - stats0.overruns) / wall * 60.0,
        missed_feedback=stats.missed_feedback - stats0.missed_feedback,
        faults=stats.faults,
        cpu=used.cpu_s / wall,
        cpu_per_cycle_s=used.cpu_s / max(1, cycles),
        sim_cpu=used.sim_cpu_s / wall,
        hub_cpu=used.hub_cpu_s / wall,
        cpu_wait=used.cpu_wait_s / wall,
        load_1min=os.getloadavg()[0],
        recorded=recorded,
    )


class _EchoDrives(SimulatedDrives):
    """The emulated drives for start-up, then a cheap peer: once every drive has answered a
    SYNC, each SYNC is answered with those same TPDOs and the RPDOs are not processed. Only
    the host's cost is then measured, not the emulators' (which share this 2-core machine)."""

    _PDO_IDS = range(0x180, 0x580)

    def __init__(self, bus: CanBus, drives: Sequence[tuple[DriveConfig, FreeShaft]]) -> None:
        super().__init__(bus, drives)
        self._answer: list[Frame] | None = None

    def _on_frame(self, frame: Frame, direction: Direction, wall_s: float) -> None:
        if direction is not Direction.RX or self.silent:
            return
        if self._answer is not None and frame.cob_id in self._PDO_IDS:
            return
        if self._answer is not None and frame.cob_id == SYNC_COB_ID:
            self._send(self._answer)
            return
        now = self._clock(wall_s, sync=frame.cob_id == SYNC_COB_ID)
        answers = [f for e in tuple(self.emulators.values()) for f in e.handle(frame, now)]
        self._send(answers)
        tpdos = [f for f in answers if f.cob_id in self._PDO_IDS]
        if frame.cob_id == SYNC_COB_ID and len(tpdos) == 2 * len(self.emulators):
            self._answer = tpdos


def _serve_command(channel: str, period_s: float, echo: bool) -> list[str]:
    mode = "--echo" if echo else "--emulate"
    return [sys.executable, "-m", "tools.bench.cycle", "--serve", channel, str(period_s), mode]


async def _serve(channel: str, period_s: float, echo: bool) -> None:
    """The simulator side, in its own process: three drives on the hub until SIGTERM."""
    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    peer = _EchoDrives if echo else SimulatedDrives
    async with (
        CanBus(interface="unixcan", channel=channel) as bus,
        peer(bus, gripper_drives(cycle_period_s=period_s)),
    ):
        print("ready", flush=True)
        await stop.wait()


def _one(channel: str, hub_pid: int, rate_hz: int, record_to: Path | None, *, echo: bool) -> _Run:
    period_s = 1.0 / rate_hz
    command = _serve_command(channel, period_s, echo)
    sim = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        assert sim.stdout is not None
        if sim.stdout.readline().strip() != "ready":
            raise RuntimeError("the simulator process did not start")
        return asyncio.run(_measure(channel, period_s, record_to, (sim.pid, hub_pid)))
    finally:
        sim.terminate()
        sim.wait(timeout=10)


def run() -> list[Result]:
    results: list[Result] = []
    channel = f"bench-cycle-{os.getpid()}"
    with running_hub(channel, log_level="warning") as hub, tempfile.TemporaryDirectory() as tmp:
        for rate_hz in RATES_HZ:
            plain = _one(channel, hub.pid, rate_hz, None, echo=True)
            recording = _one(channel, hub.pid, rate_hz, Path(tmp) / f"bench-{rate_hz}.mcap",
                             echo=True)  # fmt: skip
            emulated = _one(channel, hub.pid, rate_hz, None, echo=False)
            results += _results(rate_hz, plain, recording, emulated)
    return results


def _results(rate_hz: int, plain: _Run, recording: _Run, emulated: _Run) -> list[Result]:
    name = f"cycle {rate_hz} Hz"
    goals = rate_hz == 1000
    ratio = recording.cpu_per_cycle_s / plain.cpu_per_cycle_s
    return [
        Result(f"{name}, echo peer: achieved rate", plain.rate_hz, "Hz", f">= {0.99 * rate_hz:g}",
               plain.rate_hz >= 0.99 * rate_hz if goals else None),
        Result(f"{name}, echo peer: cycle time p50", plain.p50_s * 1e3, "ms"),
        Result(f"{name}, echo peer: cycle time p99", plain.p99_s * 1e3, "ms", "< 1 ms",
               plain.p99_s < P99_GOAL_S if goals else None),
        Result(f"{name}, echo peer: cycle time max", plain.max_s * 1e3, "ms"),
        Result(f"{name}, echo peer: start lateness p99", plain.lateness_p99_s * 1e3, "ms"),
        Result(f"{name}, echo peer: overruns", plain.overruns_per_min, "per min"),
        Result(f"{name}, echo peer: host CPU", plain.cpu * 100, "% core"),
        Result(f"{name}, echo peer: host CPU per cycle", plain.cpu_per_cycle_s * 1e6, "us"),
        Result(f"{name}, echo peer: host CPU per cycle / period",
               plain.cpu_per_cycle_s * rate_hz * 100, "%"),
        Result(f"{name}, echo peer: host waiting for a CPU", plain.cpu_wait * 100, "% wall"),
        Result(f"{name}, echo peer: echo peer CPU", plain.sim_cpu * 100, "% core"),
        Result(f"{name}, echo peer: hub CPU", plain.hub_cpu * 100, "% core"),
        Result(f"{name}, echo peer: machine load (1 min)", plain.load_1min, "of 2 cpus"),
        Result(f"{name}, echo peer: host CPU per cycle, recording",
               recording.cpu_per_cycle_s * 1e6, "us"),
        Result(f"{name}, echo peer: recording CPU cost", ratio, "x", "< 1.10",
               ratio < RECORDING_CPU_GOAL if goals else None),
        Result(f"{name}, echo peer: cycle time p99, recording", recording.p99_s * 1e3, "ms"),
        Result(f"{name}, echo peer: messages recorded", recording.recorded, "msgs"),
        Result(f"{name}, emulated drives: achieved rate", emulated.rate_hz, "Hz"),
        Result(f"{name}, emulated drives: cycle time p99", emulated.p99_s * 1e3, "ms"),
        Result(f"{name}, emulated drives: overruns", emulated.overruns_per_min, "per min"),
        Result(f"{name}, emulated drives: missed feedback", emulated.missed_feedback,
               "drive-cycles"),
        Result(f"{name}, emulated drives: host CPU", emulated.cpu * 100, "% core"),
        Result(f"{name}, emulated drives: simulator CPU", emulated.sim_cpu * 100, "% core"),
        Result(f"{name}, emulated drives: hub CPU", emulated.hub_cpu * 100, "% core"),
        Result(f"{name}, emulated drives: host waiting for a CPU", emulated.cpu_wait * 100,
               "% wall"),
    ]  # fmt: skip


if __name__ == "__main__":
    if sys.argv[1:2] == ["--serve"]:
        asyncio.run(_serve(sys.argv[2], float(sys.argv[3]), sys.argv[4] == "--echo"))
    else:
        for result in run():
            print(f"{result.name:<64} {result.value:>10.4g} {result.unit:<12} {result.goal}")
